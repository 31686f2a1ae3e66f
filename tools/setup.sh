#!/usr/bin/env bash
# Fresh Debian 12: install the packages topomatch needs, build it into build/, and run the
# main job on a shape shipped in data/ (a capsule figure whose hands are glued to its hips).
#   sudo bash tools/setup.sh            # everything
#   bash tools/setup.sh --no-install    # build and run only
set -euo pipefail
cd "$(dirname "$0")/.."

PACKAGES="cmake ninja-build g++ libopenvdb-dev libboost-iostreams-dev libtbb-dev libeigen3-dev
          libopenmesh-dev libcli11-dev doctest-dev nlohmann-json3-dev libspectra-dev"

if [ "${1:-}" != "--no-install" ]; then
  if [ "$(id -u)" -ne 0 ]; then
    echo "setup.sh: run as root (sudo) to install packages, or pass --no-install" >&2
    exit 2
  fi
  export DEBIAN_FRONTEND=noninteractive
  apt-get update -qq
  # shellcheck disable=SC2086
  apt-get install -y -qq --no-install-recommends $PACKAGES
fi

cmake -S . -B build -G Ninja -DCMAKE_BUILD_TYPE=Release
cmake --build build -j "$(nproc)"

# The main job: deflate the glued figure and list the topology of its level surfaces.
mkdir -p build/demo
./build/topomatch field data/figure_glued.off -o build/demo/figure_glued.vdb --json build/demo/field.json
./build/topomatch levels build/demo/figure_glued.vdb --step 0.05 --out-dir build/demo --json build/demo/levels.json
