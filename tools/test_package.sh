#!/usr/bin/env bash
# The CMake package as another project sees it: installs the build into a fresh prefix, builds
# tests/consumer against it with find_package(topomatch), and runs it.
#   bash tools/test_package.sh [BUILD_DIR]        (ctest runs it on build/)
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
build=$(realpath "${1:-$here/../build}")
work=$(mktemp -d /tmp/topomatch-package-XXXXXX)
trap 'rm -rf "$work"' EXIT
cmake --install "$build" --prefix "$work/prefix" > /dev/null
test -f "$work/prefix/lib/cmake/topomatch/topomatchConfig.cmake"
generator=()
command -v ninja > /dev/null && generator=(-G Ninja)
cmake -S "$here/../tests/consumer" -B "$work/b" "${generator[@]}" -DCMAKE_BUILD_TYPE=Release \
  -DCMAKE_PREFIX_PATH="$work/prefix" > "$work/configure.log" 2>&1 || { cat "$work/configure.log"; exit 1; }
cmake --build "$work/b" > "$work/build.log" || { cat "$work/build.log"; exit 1; }
"$work/b/consumer"
# method.h (the whole method) and batch.h need no OpenVDB header: only field.h and voxelize.h do.
# The compile must succeed on its own (a header that does not compile fails here, not as a count
# of 0); -H lists every header it opened, on stderr.
printf '#include <topomatch/method.h>\n#include <topomatch/batch.h>\n' |
  c++ -std=c++17 -fsyntax-only -H -x c++ -I "$work/prefix/include" -I /usr/include/eigen3 - 2> "$work/headers.log" ||
  { grep -v '^\.\+ ' "$work/headers.log" | head -20 >&2 # the errors, without -H's list of headers
    echo "test_package: method.h and batch.h do not compile from the install" >&2; exit 1; }
grep -q 'topomatch/method.h' "$work/headers.log" ||
  { echo "test_package: the compiler listed no header (-H gave no list): cannot check OpenVDB's absence" >&2; exit 1; }
includes=$(grep -c 'openvdb/' "$work/headers.log" || true) # grep -c prints 0 and exits 1 on no match
[ "$includes" = 0 ] || { echo "test_package: method.h or batch.h pulls in $includes OpenVDB headers" >&2; exit 1; }
echo "test_package: find_package(topomatch) works from a fresh install; method.h and batch.h include no OpenVDB header"
