#!/usr/bin/env bash
# Concurrent shards on one field cache, without Slurm: 4 processes started at once on pairs that
# share shapes, then the merge, checked against the same batch run in one process.
#   bash tools/test_shards.sh [TOPOMATCH]          (ctest runs it with the built program)
# Checks: every field solved by exactly one process (the solved counts of the 4 shard summaries
# add up to the number of fields in the cache), every cached field readable, no lock or
# temporary file left, the merged summary equal to the one-process summary (but for timing,
# field-count and resumed columns) and every map byte for byte the same.
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
tm=${1:-topomatch}
data=$here/../data
work=$(mktemp -d /tmp/topomatch-shards-XXXXXX)
trap 'rm -rf "$work"' EXIT

# 8 pairs over 4 shapes; each shape is in several pairs, so shards need the same fields at once.
cat > "$work/pairs.tsv" <<LIST
$data/figure_glued.off $data/figure_free.off glued-free
$data/figure_free.off $data/figure_glued.off free-glued
$data/figure_glued.off $data/figure_glued.off glued-glued identity
$data/figure_free.off $data/figure_free.off free-free identity
$data/torus.off $data/double_torus.off torus-double
$data/double_torus.off $data/torus.off double-torus
$data/torus.off $data/torus.off torus-torus identity
$data/double_torus.off $data/double_torus.off double-double identity
LIST
opts=(--voxels 60000 --outer-voxels 120000 --samples 60 --refine none --threads 1 -q)

pids=()
for i in 0 1 2 3; do
  "$tm" batch "$work/pairs.tsv" --out-dir "$work/shards" --shard "$i/4" "${opts[@]}" &
  pids+=($!)
done
status=0
for p in "${pids[@]}"; do wait "$p" || status=$((status == 0 ? $? : status)); done
# Exit 1 means some pair had no comparable levels (a result: the pairs in $expect below);
# 2 or a signal is a failure.
[ "$status" -le 1 ] || { echo "test_shards: a shard failed with exit $status" >&2; exit 1; }
# The pairs that end otherwise than ok, with their status; every other pair must succeed, and the
# merge and the one-process batch exit 1 exactly when some pair is listed here.
# None today: the torus and the double torus, which deflation never makes comparable, are
# inflated (each like: --expect "torus-double=no comparable levels").
expect=()
want=$(( ${#expect[@]} > 0 ? 1 : 0 )) # the exit code of a batch with those pairs
code=0
"$tm" batch "$work/pairs.tsv" --out-dir "$work/shards" --merge "${opts[@]}" || code=$?
[ "$code" = "$want" ] || { echo "test_shards: the merge exited $code, expected $want" >&2; exit 1; }
code=0
"$tm" batch "$work/pairs.tsv" --out-dir "$work/one" "${opts[@]}" || code=$?
[ "$code" = "$want" ] || { echo "test_shards: the one-process batch exited $code, expected $want" >&2; exit 1; }

py=python3
[ -x /usr/bin/python3 ] && py=/usr/bin/python3
"$py" "$here/check_shards.py" "$work/shards" "$work/one" --shards 4 --solved-once "${expect[@]}"
# Every cached field reads back as a field (the levels command parses it whole).
n=0
for f in "$work/shards/cache/"*.vdb; do
  "$tm" levels "$f" --step 0.5 -q --out-dir "$work/check" > /dev/null
  n=$((n + 1))
done
echo "test_shards: 4 concurrent shards: $n cached fields, each solved once and readable; merge equals one process"
