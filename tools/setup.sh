#!/usr/bin/env bash
# Fresh Debian 12: install the packages topomatch needs, build it into build/, install the
# `topomatch` command, and run the main job on the shapes shipped in data/.
#   bash tools/setup.sh                 # everything; packages through sudo when not root
#   bash tools/setup.sh --no-install    # build, install the command and run only (no packages)
#   PREFIX=DIR bash tools/setup.sh      # install the command into DIR/bin (default: /usr/local
#                                       # as root or with sudo, else ~/.local)
set -euo pipefail
cd "$(dirname "$0")/.."

PACKAGES="cmake ninja-build g++ libopenvdb-dev libboost-iostreams-dev libtbb-dev libeigen3-dev
          libopenmesh-dev libcli11-dev doctest-dev nlohmann-json3-dev libspectra-dev libnanoflann-dev
          pybind11-dev python3-dev python3-numpy python3-pytest python3-imath libjs-three"
# libjs-three: three.js, inlined into the pages of `topomatch view` (and match --view, batch --report).
# python3-imath: not used, but Imath's CMake files name its library, and without it CMake prints a
# ten-line warning that looks like a failure.

# Runs a command as root: directly when we are root, through sudo when it is there.
as_root() {
  if [ "$(id -u)" -eq 0 ]; then
    "$@"
  elif command -v sudo > /dev/null; then
    sudo "$@"
  else
    echo "setup.sh: installing packages needs root: run this as root, install sudo, or pass --no-install" >&2
    exit 2
  fi
}

install_packages=1
[ "${1:-}" = "--no-install" ] && install_packages=0
if [ "$install_packages" = 1 ]; then
  as_root env DEBIAN_FRONTEND=noninteractive apt-get update -qq
  # shellcheck disable=SC2086
  as_root env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends $PACKAGES
fi

cmake -S . -B build -G Ninja -DCMAKE_BUILD_TYPE=Release
cmake --build build -j "$(nproc)"

# The command on PATH: /usr/local/bin when we may write there, ~/.local/bin otherwise.
if [ -z "${PREFIX:-}" ]; then
  if [ -w /usr/local/bin ]; then PREFIX=/usr/local; else PREFIX="$HOME/.local"; fi
fi
mkdir -p "$PREFIX/bin"
cmake --install build --prefix "$PREFIX" > /dev/null
tm="$PREFIX/bin/topomatch"
echo "installed $tm"
case ":$PATH:" in
  *":$PREFIX/bin:"*) ;;
  *) echo "note: $PREFIX/bin is not on PATH; add it (export PATH=\"$PREFIX/bin:\$PATH\") to type 'topomatch'" ;;
esac

# The main job: the glued figure deflated, its level surfaces listed (the arms come free of the
# hips, genus 2 -> 0), then matched to the figure with free arms.
demo=build/demo
rm -rf "$demo"
mkdir -p "$demo"
"$tm" field data/figure_glued.off -o "$demo/figure_glued.vdb" --json "$demo/field.json"
"$tm" levels "$demo/figure_glued.vdb" --step 0.05 --out-dir "$demo/levels" --json "$demo/levels.json"
"$tm" match data/figure_glued.off data/figure_free.off -o "$demo/map.txt" --out-dir "$demo/pictures" \
  --view "$demo/pair.html" --json "$demo/match.json"
# Scored against the pair's ground truth by construction (data/figure_*.vts).
"$tm" eval --source data/figure_glued.off --target data/figure_free.off --map "$demo/map.txt" \
  --gt vts:data/figure_glued.vts,data/figure_free.vts --json "$demo/eval.json"
echo
echo "demo outputs, in $(pwd)/$demo:"
echo "  figure_glued.vdb    the deflation field (grids 'sdf' and 'density'; Blender, Houdini)"
echo "  levels/level_T.ply  its level surfaces, every 0.05 in t (MeshLab, Blender)"
echo "  map.txt             the dense map figure_glued -> figure_free (map.sparse.txt: the samples)"
echo "  pair.html           the map in a browser: both shapes, click a point to see its image (offline)"
echo "  pictures/           both meshes coloured by the map, the matched level surfaces, matches.ply"
echo "  *.json              the reports of the four commands (eval.json: the map's error against the truth)"
