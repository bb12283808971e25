#!/usr/bin/env bash
# Installs the Debian packages HSURE needs (only the missing ones; apt-get
# update at most once) and builds the project into build/ (Release).
# Idempotent; run as root on Debian 12. HSURE_BUILD_DIR overrides build/.
set -euo pipefail
cd "$(dirname "$0")/.."

PACKAGES=(
  cmake ninja-build g++ ccache pkg-config
  libtorch-dev libopencv-dev libopencv-contrib-dev libeigen3-dev libhdf5-dev
  libspdlog-dev libyaml-cpp-dev libcli11-dev nlohmann-json3-dev
  libgloo-dev libdnnl-dev libgtest-dev
  # Meshes in the simulator (src/data/mesh.h): ray casting and mesh files.
  libembree-dev libassimp-dev
  # The executables' allocator (src/util/malloc_tuning.h).
  libjemalloc-dev
  # GTestConfig.cmake includes the GMock targets when they are there: listed so
  # that a bare machine configures exactly as one that has them.
  libgmock-dev
  # The format check of the suite (.clang-format) and CI's clang-tidy (.clang-tidy).
  clang-format-14 clang-tidy-14
  # Reference scripts, plots and the independent readers used by the tests.
  python3-torch python3-h5py python3-numpy python3-matplotlib python3-tifffile
)

missing=()
for p in "${PACKAGES[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if ((${#missing[@]})); then
  echo "setup: installing ${missing[*]}"
  if [ "$(id -u)" -ne 0 ]; then
    echo "setup: missing packages and not root; run as root or install: ${missing[*]}" >&2
    exit 1
  fi
  export DEBIAN_FRONTEND=noninteractive
  apt-get update -qq
  apt-get install -y -qq --no-install-recommends "${missing[@]}"
fi

BUILD_DIR=${HSURE_BUILD_DIR:-build}
if [ ! -f "$BUILD_DIR/build.ninja" ]; then
  cmake -S . -B "$BUILD_DIR" -G Ninja -DCMAKE_BUILD_TYPE=Release
fi
cmake --build "$BUILD_DIR" -j "$(nproc)"
