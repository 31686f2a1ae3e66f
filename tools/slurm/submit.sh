#!/usr/bin/env bash
# Submits a topomatch batch to Slurm: an array of N tasks (one shard each) and a merge job that
# runs when they have all ended, however they ended.
#   tools/slurm/submit.sh PAIRS.tsv OUT_DIR [-n SHARDS] [-c CPUS] [-t TIME] [-- batch options]
#   -n SHARDS   array tasks, one part of the list each (default 4)
#   -c CPUS     cores per task, the threads of each (default 2)
#   -t TIME     time limit per task, as sbatch --time takes it (default: the partition's)
# Other sbatch settings come from the environment as sbatch reads them (SBATCH_PARTITION,
# SBATCH_ACCOUNT, ...). OUT_DIR must be on a file system every node sees; so must PAIRS.tsv and
# its meshes. Prints the two job ids; the merged summary is OUT_DIR/summary.tsv.
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
usage() { echo "usage: submit.sh PAIRS.tsv OUT_DIR [-n SHARDS] [-c CPUS] [-t TIME] [-- batch options]" >&2; exit 2; }
[ $# -ge 2 ] || usage
pairs=$1 out=$2
shift 2
shards=4 cpus=2 limit=()
while [ $# -gt 0 ]; do
  case $1 in
    -n) shards=${2:?}; shift 2 ;;
    -c) cpus=${2:?}; shift 2 ;;
    -t) limit=(--time "${2:?}"); shift 2 ;;
    --) shift; break ;;
    *) usage ;;
  esac
done
case $shards in ''|*[!0-9]*|0) echo "submit.sh: -n $shards: a number of shards, at least 1" >&2; exit 2 ;; esac
[ -f "$pairs" ] || { echo "submit.sh: $pairs: no such pairs file" >&2; exit 2; }
command -v sbatch > /dev/null || { echo "submit.sh: sbatch not found: run this where Slurm's commands are" >&2; exit 2; }
# The list is checked here, before anything is queued (a bad list fails now, not in every task).
"${TOPOMATCH:-topomatch}" batch "$pairs" --out-dir "$out" --shards "$shards" --shard 0/"$shards" --list "$@" > /dev/null
pairs=$(realpath "$pairs")
mkdir -p "$out"
out=$(realpath "$out")
array=$(sbatch --parsable --array=0-$((shards - 1)) --cpus-per-task="$cpus" "${limit[@]}" \
  --output="$out/slurm-%A_%a.out" "$here/batch.sbatch" "$pairs" "$out" "$shards" "$@")
array=${array%%;*}
merge=$(sbatch --parsable --dependency=afterany:"$array" --output="$out/slurm-%j-merge.out" \
  "$here/merge.sbatch" "$pairs" "$out" "$@")
merge=${merge%%;*}
echo "submitted: array job $array ($shards tasks x $cpus cores), merge job $merge"
echo "summary when done: $out/summary.tsv (squeue -j $array,$merge to follow)"
