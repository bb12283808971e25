#!/usr/bin/env bash
# Fails when the build or the tests use a file from a Debian package that
# scripts/setup.sh does not install (listed, or a hard dependency of a listed
# one). Needs a configured and built tree (default build/); see
# scripts/check_packages.py for what is checked and how.
set -euo pipefail
exec /usr/bin/python3 "$(dirname "$0")/check_packages.py" "$@"
