#!/usr/bin/env bash
# The paper's evaluation repeated on real data (issue 4): TOPKIDS dev ordered pairs with
# topomatch at its defaults, the paper's method as published (--refine none), and the geodesic
# and biharmonic baselines (each refined, as the defaults are), and the qualitative cases
# (SHREC'07 Watertight women and teapots, the human with a shortcut) with pictures; and the
# same pairs made consistent over the collection of the 16 kids (batch --consistent).
#   tools/experiments.sh DATA_DIR OUT_DIR [-j N]
# DATA_DIR is ../shared/data (read, never copied). Results: OUT_DIR/{method,paper,geodesic,
# biharmonic,consistent}/summary.{tsv,json}, OUT_DIR/cases/*, then tools/experiments_report.py writes
# the tables and the curve plot that EXPERIMENTS.md quotes. Resumable: rerun to continue.
# TOPKIDS maps are scored on every k-th vertex, 1000 per pair (the full score of a bad map
# costs ~17 s of fast marching; on the six dev pairs the two agree within 0.002).
set -euo pipefail
data=$(readlink -f "${1:?usage: experiments.sh DATA_DIR OUT_DIR [-j N]}")
out=${2:?usage: experiments.sh DATA_DIR OUT_DIR [-j N]}
jobs=2
[[ ${3:-} == -j ]] && jobs=${4:?-j needs a number}
here=$(cd "$(dirname "$0")" && pwd)
bin=${TOPOMATCH:-$here/../build/topomatch}
mkdir -p "$out"
out=$(readlink -f "$out")
kids="$data/topkids-dev"

# Ordered pairs among kid01-kid15, and kid00 to and from each of them.
pairs="$out/topkids-pairs.tsv"
{
  echo "# SOURCE TARGET NAME TRUTH"
  for i in $(seq -w 0 15); do
    for j in $(seq -w 0 15); do
      [[ $i == "$j" ]] && continue
      echo "$kids/kid$i.off $kids/kid$j.off kid$i-kid$j topkids:$kids"
    done
  done
} > "$pairs"

mkdir -p "$out/cache"
run() { # name, extra options
  local name=$1; shift
  mkdir -p "$out/$name"
  echo "== $name: $(grep -vc '^#' "$pairs") pairs"
  "$bin" batch "$pairs" --out-dir "$out/$name" --cache "$out/cache" -j "$jobs" --eval-vertices 1000 "$@" || true
}
run method
run paper --refine none
run geodesic --side none
run biharmonic --side none --distance biharmonic
run consistent --consistent

# The qualitative cases of the paper.
cases="$out/cases"
mkdir -p "$cases"
w="$data/watertight/meshes" l="$data/watertight/landmarks" h="$data/human-shortcut"
qual() { # name source target truth views
  local name=$1 s=$2 t=$3 gt=$4 views=$5
  mkdir -p "$cases/$name"
  # auto: the defaults; none: the geodesic baseline, refined; paper: the paper's method as
  # published (--refine none).
  for side in auto none paper; do
    local pics=() opts=(--side "$side")
    [[ $side == auto ]] && pics=(--out-dir "$cases/$name")
    [[ $side == paper ]] && opts=(--side auto --refine none)
    "$bin" match "$s" "$t" -o "$cases/$name/$side.txt" "${opts[@]}" --cache "$out/cache" \
      --json "$cases/$name/$side.match.json" -q "${pics[@]}"
    if [[ -n $gt ]]; then
      "$bin" eval --source "$s" --target "$t" --map "$cases/$name/$side.txt" --gt "$gt" \
        --json "$cases/$name/$side.eval.json" -q
    fi
    [[ $side == paper ]] ||
      python3 "$here/render_pair.py" "$s" "$t" "$cases/$name/$side.txt" "$cases/$name/$side.png" --size 240 \
        --views "$views"
  done
  for f in source_level target_level; do
    [[ -f $cases/$name/$f.ply ]] &&
      "$here/../build/render_mesh" "$cases/$name/$f.ply" "$cases/$name/$f.png" --size 240 --view "${views%%,*}" &&
      python3 "$here/render_pair.py" --recompress "$cases/$name/$f.png"
  done
  return 0
}
qual women "$w/3.off" "$w/16.off" "vts:$l/3.vts,$l/16.vts,$l/1.sym.info" front,right
qual teapots "$w/367.off" "$w/379.off" "" diagonal
qual shortcut "$h/human.off" "$h/human_with_shortcut.off" identity front,right
python3 "$here/experiments_report.py" "$out"
