#!/usr/bin/env bash
# Runs the front half (field + levels) on real meshes and prints, per mesh: side, voxels, rho,
# vmax, solver iterations, field seconds, and the topology of the first level above t = 0
# and of the level where the genus first changes.
#   tools/front_checks.sh DATA_DIR [OUT_DIR]      (DATA_DIR: e.g. ../shared/data)
set -euo pipefail
data=${1:?usage: front_checks.sh DATA_DIR [OUT_DIR]}
out=${2:-$(mktemp -d)}
bin=${TOPOMATCH:-$(dirname "$0")/../build/topomatch}
mkdir -p "$out"

run() { # name mesh side
  local name=$1 mesh=$2 side=$3
  # --padding 0.25: the field command's default when the tables of docs/benchmarks/log.md's
  # "Front half" were made (now 0.1, the method's); kept so that the outer table stays comparable.
  "$bin" field "$data/$mesh" --side "$side" --padding 0.25 -q -o "$out/$name.vdb" --json "$out/$name.field.json"
  "$bin" levels "$out/$name.vdb" -q --json "$out/$name.levels.json"
  python3 - "$name" "$side" "$out/$name.field.json" "$out/$name.levels.json" <<'PY'
import json, sys
name, side, fj, lj = sys.argv[1:]
f = json.load(open(fj)); L = json.load(open(lj))["levels"]
first = L[1]
g0 = L[0]["genus"]
change = next((l for l in L[1:] if l["manifold"] and l["genus"] != g0), None)
nonman = sum(1 for l in L if not l["manifold"])
print(f"{name:14s} {side:5s} {f['active_voxels']:9d} rho={f['rho']:.4g} vmax={f['vmax']:.4f} it={f['iterations']:4d} "
      f"field={f['seconds']['total']:.2f}s holes={f['capped_holes']} | t0: genus {g0} | t=0.01: "
      f"{'manifold' if first['manifold'] else 'NOT manifold'} genus {first['genus']} comps {first['components']} | "
      + (f"first genus change: t={change['t']:.2f} -> {change['genus']}" if change else "genus never changes")
      + f" | non-manifold levels: {nonman}")
PY
}

run sphere models/sphere.obj inner
run rocker-arm models/rocker-arm.obj inner
run 3holes models/3holes.off inner
run fertility models/fertility.off inner
run armadillo models/armadillo.obj inner
run woman16 watertight/meshes/16.off inner
run teapot367 watertight/meshes/367.off inner
run teapot379 watertight/meshes/379.off outer
for k in $(seq -w 0 15); do run kid$k topkids-dev/kid$k.off inner; done
