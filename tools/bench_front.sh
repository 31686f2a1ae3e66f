#!/usr/bin/env bash
# Benchmark of the front half: per-stage seconds and peak memory of `topomatch field` and
# `topomatch levels` for the unit ball (data/sphere.off) and a real mesh, at 500K and 8M
# interior voxels, inner and outer. Each case runs in its own process; wall time and peak RSS
# come from /usr/bin/time, stage seconds from the --json reports. Prints a Markdown table.
#   tools/bench_front.sh [REAL_MESH] [REPEATS]
#   e.g. tools/bench_front.sh ../shared/data/watertight/meshes/16.off 3
set -euo pipefail
here=$(cd "$(dirname "$0")/.." && pwd)
bin=$here/build/topomatch
real=${1:-}
reps=${2:-3}
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
[ -x /usr/bin/time ] || { echo "bench_front.sh: needs /usr/bin/time (apt-get install time)" >&2; exit 2; }

row() { # label, repeats, field args...
  local label=$1 n=$2; shift 2
  local best="" line
  for ((k = 0; k < n; k++)); do
    /usr/bin/time -f "%e %M" -o "$work/tf" "$bin" field "$@" -q -o "$work/f.vdb" --json "$work/f.json"
    /usr/bin/time -f "%e %M" -o "$work/tl" "$bin" levels "$work/f.vdb" -q --json "$work/l.json"
    line=$(python3 - "$work" <<'PY'
import json, sys
w = sys.argv[1]
f = json.load(open(w + "/f.json")); l = json.load(open(w + "/l.json"))
fw, fm = open(w + "/tf").read().split()[-2:]; lw, lm = open(w + "/tl").read().split()[-2:]
s = f["seconds"]
man = sum(1 for x in l["levels"] if x["manifold"])
print(f"{float(fw):.2f}|{f['active_voxels']}|{f['iterations']}|{s['voxelize']:.2f}|{s['solve']:.2f}|{s['write']:.2f}|"
      f"{int(fm)/1024:.0f}|{float(lw):.2f}|{l['seconds']['levels']:.2f}|{int(lm)/1024:.0f}|{man}/{len(l['levels'])}")
PY
)
    # keep the run with the smallest field wall time
    if [ -z "$best" ] || python3 -c "import sys; sys.exit(0 if float('${line%%|*}') < float('${best%%|*}') else 1)"; then best=$line; fi
  done
  IFS='|' read -r fw vox it tv ts tw fm lw tlev lm man <<<"$best"
  echo "| $label | $vox | $it | $tv | $ts | $tw | **$fw** | $fm | $tlev | **$lw** | $lm | $man |"
}

h500=$("$bin" field "$here/data/sphere.off" -q -o "$work/h.vdb" --json "$work/h.json" && python3 -c "import json; print(json.load(open('$work/h.json'))['voxel_size'])")
echo "| case | voxels | CG its | voxelize s | solve s | write s | field wall s | field MiB | levels s | levels wall s | levels MiB | manifold levels |"
echo "|---|---|---|---|---|---|---|---|---|---|---|---|"
row "ball, inner, 500K" "$reps" "$here/data/sphere.off" --voxels 500000
row "ball, inner, 500K, Jacobi-PCG" "$reps" "$here/data/sphere.off" --voxels 500000 --solver jacobi
row "ball, outer, h of 500K" "$reps" "$here/data/sphere.off" --side outer --voxel-size "$h500"
row "ball, outer, h of 500K, Jacobi-PCG" 1 "$here/data/sphere.off" --side outer --voxel-size "$h500" --solver jacobi
row "ball, inner, 8M" 1 "$here/data/sphere.off" --voxels 8000000
if [ -n "$real" ]; then
  name=$(basename "$real")
  row "$name, inner, 500K" "$reps" "$real" --voxels 500000
  row "$name, outer, 500K" 1 "$real" --side outer --voxels 500000
  row "$name, inner, 8M" 1 "$real" --voxels 8000000
fi
