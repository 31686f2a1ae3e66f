#!/usr/bin/env bash
# The wider dev evaluation of issue 13, with its pair list fixed before any result was seen:
# 40 ordered FAUST_r pairs among tr_reg_000-019 (each i to i+1 and to i+10, mod 20) and the
# consecutive within-class TOSCA_r pairs (cat0->cat1, ..., in numeric order, both directions),
# run with `topomatch batch` at the defaults (or the given options) and scored on every vertex
# with the .vts ground truth; prints each pair, the mean, and the pairs above 0.15.
# --held-out instead: a second list, fixed on 2026-12-24 before any result of it was seen, of
# pairs that no choice was made on: 40 FAUST_r pairs (each i to i+3 and to i+5, mod 20) and the
# within-class TOSCA_r pairs two apart in numeric order, both directions.
# --watertight instead: the SHREC'07 Watertight humans 1-20, each i to i+1 and i+1 to i (38
# pairs, fixed on 2026-12-24 before any result of it was seen), scored at their 36 landmarks
# (the Princeton error there, the mirror from 1.sym.info).
#   tools/wide_eval.sh DATA_DIR OUT_DIR [--held-out|--watertight] [-j N] [batch options...]
set -euo pipefail
data=$(readlink -f "${1:?usage: wide_eval.sh DATA_DIR OUT_DIR [--held-out|--watertight] [-j N] [options]}")
out=${2:?usage: wide_eval.sh DATA_DIR OUT_DIR [--held-out|--watertight] [-j N] [options]}
shift 2
# FAUST_r steps i -> i+d (mod 20), and how far apart in numeric order the TOSCA_r pairs are.
steps="1 10" gap=1 list=wide
if [[ ${1:-} == --held-out ]]; then steps="3 5" gap=2; shift; fi
if [[ ${1:-} == --watertight ]]; then list=watertight; shift; fi
jobs=2
if [[ ${1:-} == -j ]]; then jobs=${2:?-j needs a number}; shift 2; fi
here=$(cd "$(dirname "$0")" && pwd)
bin=${TOPOMATCH:-$here/../build/topomatch}
mkdir -p "$out"
out=$(readlink -f "$out")
pairs="$out/pairs.tsv"
f="$data/faust-r-dev" t="$data/tosca-r-dev" w="$data/watertight"
if [[ $list == watertight ]]; then
  {
    echo "# SOURCE TARGET NAME TRUTH"
    for i in $(seq 1 19); do
      for p in "$i $(( i + 1 ))" "$(( i + 1 )) $i"; do
        read -r a b <<< "$p"
        echo "$w/meshes/$a.off $w/meshes/$b.off wt$a-wt$b vts:$w/landmarks/$a.vts,$w/landmarks/$b.vts,$w/landmarks/1.sym.info"
      done
    done
  } > "$pairs"
else
  {
    echo "# SOURCE TARGET NAME TRUTH"
    for i in $(seq 0 19); do
      for d in $steps; do
        a=$(printf 'tr_reg_%03d' "$i") b=$(printf 'tr_reg_%03d' $(( (i + d) % 20 )))
        echo "$f/$a.off $f/$b.off $a-$b vts:$f/corres/$a.vts,$f/corres/$b.vts"
      done
    done
    for class in cat centaur horse; do
      shapes=$(ls "$t" | sed -n "s/^\($class[0-9]*\)\.off$/\1/p" | sort -V)
      read -ra all <<< "$(echo $shapes)"
      for ((i = 0; i + gap < ${#all[@]}; i++)); do
        prev=${all[i]} s=${all[i + gap]}
        echo "$t/$prev.off $t/$s.off $prev-$s vts:$t/corres/$prev.vts,$t/corres/$s.vts"
        echo "$t/$s.off $t/$prev.off $s-$prev vts:$t/corres/$s.vts,$t/corres/$prev.vts"
      done
    done
  } > "$pairs"
fi
"$bin" batch "$pairs" --out-dir "$out" --cache "$out/cache" -j "$jobs" -q "$@" || true
python3 - "$out/summary.tsv" <<'PY'
import csv, sys
rows = list(csv.DictReader(open(sys.argv[1]), delimiter='\t'))
ok = [r for r in rows if r['mean_error'] not in ('-', '')]
for r in rows:
    flag = '  uncertain' if r.get('refine_uncertain') == '1' else ''
    print(f"{r['name']:24s} {r['status']:4s} {r['side']:6s} {r['mean_error']:>9s} {r['mean_error_sym']:>9s} {r.get('refine_start', '-')}{flag}")
if ok:
    e = [float(r['mean_error']) for r in ok]
    print(f"{len(ok)} of {len(rows)} pairs scored: mean error {sum(e) / len(e):.4f}, "
          f"{sum(x > 0.15 for x in e)} above 0.15, worst {max(e):.4f}; "
          f"{sum(r.get('refine_uncertain') == '1' for r in rows)} with an uncertain global choice")
PY
