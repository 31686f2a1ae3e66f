#!/usr/bin/env bash
# Submits a topomatch batch to Slurm: an array of N tasks (one shard each) and a merge job that
# runs when they have all ended, however they ended.
#   tools/slurm/submit.sh PAIRS.tsv OUT_DIR [-n SHARDS] [-c CPUS] [-t TIME] [-- batch options]
#   -n SHARDS   array tasks, one part of the list each (default 4)
#   -c CPUS     cores per task, the threads of each (default 2)
#   -t TIME     time limit per task, as sbatch --time takes it (default: the partition's)
#   -C          a consistent batch (topomatch batch --consistent): an array for the collection's
#               graph (--stage graph), one for its pairs with the hub (--stage star), one for the
#               asked pairs (--stage maps), each after the last, then the merge (the cycle errors)
# Other sbatch settings come from the environment as sbatch reads them (SBATCH_PARTITION,
# SBATCH_ACCOUNT, ...). OUT_DIR must be on a file system every node sees; so must PAIRS.tsv and
# its meshes. Prints the two job ids; the merged summary is OUT_DIR/summary.tsv.
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
usage() { echo "usage: submit.sh PAIRS.tsv OUT_DIR [-n SHARDS] [-c CPUS] [-t TIME] [-C] [-- batch options]" >&2; exit 2; }
[ $# -ge 2 ] || usage
pairs=$1 out=$2
shift 2
shards=4 cpus=2 limit=() consistent=0
while [ $# -gt 0 ]; do
  case $1 in
    -n) shards=${2:?}; shift 2 ;;
    -c) cpus=${2:?}; shift 2 ;;
    -t) limit=(--time "${2:?}"); shift 2 ;;
    -C) consistent=1; shift ;;
    --) shift; break ;;
    *) usage ;;
  esac
done
case $shards in ''|*[!0-9]*|0) echo "submit.sh: -n $shards: a number of shards, at least 1" >&2; exit 2 ;; esac
[ -f "$pairs" ] || { echo "submit.sh: $pairs: no such pairs file" >&2; exit 2; }
command -v sbatch > /dev/null || { echo "submit.sh: sbatch not found: run this where Slurm's commands are" >&2; exit 2; }
# The list is checked here, before anything is queued (a bad list fails now, not in every task).
extra=() merge_extra=()
if [ "$consistent" = 1 ]; then extra=(--consistent) merge_extra=(--consistent); fi
"${TOPOMATCH:-topomatch}" batch "$pairs" --out-dir "$out" --shards "$shards" --shard 0/"$shards" --list "$@" > /dev/null
pairs=$(realpath "$pairs")
mkdir -p "$out"
out=$(realpath "$out")
after=
if [ "$consistent" = 1 ]; then
  graph=$(sbatch --parsable --array=0-$((shards - 1)) --cpus-per-task="$cpus" "${limit[@]}" \
    --output="$out/slurm-%A_%a-graph.out" "$here/batch.sbatch" "$pairs" "$out" "$shards" --consistent --stage graph "$@")
  graph=${graph%%;*}
  star=$(sbatch --parsable --array=0-$((shards - 1)) --cpus-per-task="$cpus" "${limit[@]}" \
    --dependency=afterany:"$graph" --output="$out/slurm-%A_%a-star.out" "$here/batch.sbatch" "$pairs" "$out" \
    "$shards" --consistent --stage star "$@")
  star=${star%%;*}
  after="--dependency=afterany:$star"
  extra+=(--stage maps)
fi
array=$(sbatch --parsable --array=0-$((shards - 1)) --cpus-per-task="$cpus" "${limit[@]}" ${after:+"$after"} \
  --output="$out/slurm-%A_%a.out" "$here/batch.sbatch" "$pairs" "$out" "$shards" "${extra[@]}" "$@")
array=${array%%;*}
merge=$(sbatch --parsable --dependency=afterany:"$array" --output="$out/slurm-%j-merge.out" \
  "$here/merge.sbatch" "$pairs" "$out" "${merge_extra[@]}" "$@")
merge=${merge%%;*}
echo "submitted: array job $array ($shards tasks x $cpus cores), merge job $merge"
if [ "$consistent" = 1 ]; then echo "after the collection's graph: array jobs $graph, then $star (hub)"; fi
echo "summary when done: $out/summary.tsv (squeue -j $array,$merge to follow)"
