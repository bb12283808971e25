#!/usr/bin/env bash
# scripts/check-packages.sh passes on this tree and fails, naming the
# package, when a package the build needs is dropped from setup.sh's list.
# Usage: check_packages_test.sh BUILD_DIR
set -uo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
build="$1"
tmp="$(mktemp -d)"
trap 'rm -rf "$tmp"' EXIT
fail=0
if ! "$root/scripts/check-packages.sh" --build "$build" >"$tmp/out" 2>&1; then
  echo "FAIL: the check fails on the real setup list:"; cat "$tmp/out"; fail=1
fi
# Each of these provides files only it installs (no listed package depends on it).
for pkg in libyaml-cpp-dev libdnnl-dev libhdf5-dev python3-h5py; do
  grep -vE "^\s*#" "$root/scripts/setup.sh" | sed -E "s/(^|[[:space:]])${pkg}([[:space:]]|$)/\1\2/" >"$tmp/setup.sh"
  if grep -qE "(^|[[:space:]])${pkg}([[:space:]]|$)" "$tmp/setup.sh"; then
    echo "FAIL: could not drop $pkg from the copy of setup.sh"; fail=1; continue
  fi
  if "$root/scripts/check-packages.sh" --build "$build" --setup "$tmp/setup.sh" >"$tmp/out" 2>&1; then
    echo "FAIL: the check passes with $pkg dropped from the setup list"; fail=1
  elif ! grep -q "$pkg" "$tmp/out"; then
    echo "FAIL: with $pkg dropped the check fails without naming it:"; cat "$tmp/out"; fail=1
  else
    echo "ok: dropping $pkg is caught"
  fi
done
exit $fail
