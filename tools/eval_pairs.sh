#!/usr/bin/env bash
# Matches and scores the development pairs (issue 3's acceptance set) and prints one line per
# pair: D_iso, mean Princeton error plain and with symmetry allowed, D_grd/r, seconds.
#   tools/eval_pairs.sh DATA_DIR [OUT_DIR] [extra topomatch match options...]
# DATA_DIR is ../shared/data (FAUST_r, TOSCA_r); the meshes are read, never copied.
set -euo pipefail
data=${1:?usage: eval_pairs.sh DATA_DIR [OUT_DIR] [match options]}
out=${2:-/tmp/topomatch-pairs}
shift $(( $# >= 2 ? 2 : 1 ))
bin=${TOPOMATCH:-$(dirname "$0")/../build/topomatch}
mkdir -p "$out"
pairs=(
  "faust-r-dev tr_reg_000 tr_reg_011" "faust-r-dev tr_reg_003 tr_reg_015" "faust-r-dev tr_reg_007 tr_reg_019"
  "tosca-r-dev cat0 cat5" "tosca-r-dev horse0 horse6" "tosca-r-dev centaur0 centaur3"
)
[[ -n "${PAIRS:-}" ]] && IFS=';' read -r -a pairs <<< "$PAIRS"
printf '%-26s %8s %8s %8s %7s %7s %7s\n' pair D_iso error err_sym D_grd/r match_s eval_s
sum=0; sumsym=0; n=0
for p in "${pairs[@]}"; do
  read -r set a b <<< "$p"
  d="$data/$set"
  t0=$(date +%s.%N)
  "$bin" match "$d/$a.off" "$d/$b.off" -o "$out/$a-$b.txt" --side none --json "$out/$a-$b.match.json" -q "$@"
  t1=$(date +%s.%N)
  "$bin" eval --source "$d/$a.off" --target "$d/$b.off" --map "$out/$a-$b.txt" \
    --gt "vts:$d/corres/$a.vts,$d/corres/$b.vts" --json "$out/$a-$b.eval.json" -q
  t2=$(date +%s.%N)
  read -r diso err sym grd < <(python3 -c "
import json,sys
m=json.load(open('$out/$a-$b.match.json')); e=json.load(open('$out/$a-$b.eval.json'))
print(m['D_iso'], e['mean_error'], e['mean_error_sym'], e['D_grd_normalized'])")
  printf '%-26s %8.4f %8.4f %8.4f %7.3f %7.2f %7.2f\n' "$a->$b" "$diso" "$err" "$sym" "$grd" \
    "$(echo "$t1 - $t0" | bc)" "$(echo "$t2 - $t1" | bc)"
  sum=$(echo "$sum + $err" | bc -l); sumsym=$(echo "$sumsym + $sym" | bc -l); n=$((n + 1))
done
printf 'mean over %d pairs: error %.4f, with symmetry %.4f\n' "$n" "$(echo "$sum / $n" | bc -l)" "$(echo "$sumsym / $n" | bc -l)"
