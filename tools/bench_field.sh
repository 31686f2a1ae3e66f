#!/usr/bin/env bash
# The whole `topomatch field` command against the bare reference solver of the benchmark folder
# (shared/bench/fieldbench.cpp: a dense-array assembly plus Jacobi-CG of a 492K-voxel ball, no
# voxelization), run alternately in one run, as a ratio: machines here are noisy, and only a
# ratio measured in one run compares. Prints a Markdown table: per case the best of ROUNDS
# wall times of the command (/usr/bin/time), its stage split (the --json report), its peak
# memory, the best reference time of the same rounds, and the ratio of the two bests.
#   tools/bench_field.sh BENCH_DIR [ROUNDS] [MESH VOXELS]...
#   e.g. tools/bench_field.sh ../shared/bench 3 ball 500000 ../shared/data/watertight/meshes/16.off 500000
# "ball" is an icosphere of 20,480 triangles made here (make_shapes --sphere 5).
set -euo pipefail
here=$(cd "$(dirname "$0")/.." && pwd)
bench=${1:?usage: bench_field.sh BENCH_DIR [ROUNDS] [MESH VOXELS]...}
rounds=${2:-3}
shift $(( $# >= 2 ? 2 : 1 ))
[ $# -eq 0 ] && set -- ball 500000
bin=${TOPOMATCH:-$here/build/topomatch}
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
[ -x /usr/bin/time ] || { echo "bench_field.sh: needs /usr/bin/time (apt-get install time)" >&2; exit 2; }
g++ -O2 -march=native -fopenmp -I/usr/include/eigen3 -I/usr/include/suitesparse "$bench/fieldbench.cpp" \
  -o "$work/fieldbench" -lcholmod
"$here/build/make_shapes" --sphere 5 "$work/ball.off"

wall() { # file: the elapsed seconds /usr/bin/time wrote
  awk 'END { print $1 }' "$1"
}

echo "| case | voxels | best field wall s | read | voxelize | solve | write | field MiB | best reference s | ratio |"
echo "|---|---|---|---|---|---|---|---|---|---|"
while [ $# -ge 2 ]; do
  mesh=$1 voxels=$2
  shift 2
  [ "$mesh" = ball ] && mesh=$work/ball.off
  best="" bestref="" split="" mib=""
  for ((k = 0; k < rounds; k++)); do
    /usr/bin/time -f "%e %M" -o "$work/tf" "$bin" field "$mesh" --voxels "$voxels" -q -o "$work/f.vdb" \
      --json "$work/f.json"
    /usr/bin/time -f "%e %M" -o "$work/tr" "$work/fieldbench" 49 j > /dev/null
    t=$(wall "$work/tf") r=$(wall "$work/tr")
    if [ -z "$best" ] || awk -v a="$t" -v b="$best" 'BEGIN { exit !(a < b) }'; then
      best=$t
      mib=$(awk 'END { printf "%.0f", $2 / 1024 }' "$work/tf")
      split=$(python3 -c "
import json; s = json.load(open('$work/f.json'))['seconds']
print(' | '.join(f'{s[k]:.2f}' for k in ('read', 'voxelize', 'solve', 'write')))")
      vox=$(python3 -c "import json; print(json.load(open('$work/f.json'))['interior_voxels'])")
    fi
    if [ -z "$bestref" ] || awk -v a="$r" -v b="$bestref" 'BEGIN { exit !(a < b) }'; then bestref=$r; fi
  done
  ratio=$(awk -v a="$best" -v b="$bestref" 'BEGIN { printf "%.2f", a / b }')
  echo "| $(basename "$mesh") | $vox | $best | $split | $mib | $bestref | **$ratio** |"
done
