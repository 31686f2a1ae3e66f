#!/usr/bin/env bash
# The merge after a sharded batch: summary.tsv and summary.json from every pair's record in
# OUT_DIR; the job fails (exit 1) if a pair is missing or failed, and its output lists them.
#   sbatch --dependency=afterany:ARRAY_JOB tools/slurm/merge.sbatch PAIRS.tsv OUT_DIR [batch options]
# Give it the same batch options as the array: a record made under other options is not merged.
#SBATCH --job-name=topomatch-merge
#SBATCH --cpus-per-task=1
#SBATCH --output=topomatch-%j-merge.out
set -euo pipefail
if [ $# -lt 2 ]; then
  echo "usage: sbatch merge.sbatch PAIRS.tsv OUT_DIR [topomatch batch options]" >&2
  exit 2
fi
pairs=$1 out=$2
shift 2
exec "${TOPOMATCH:-topomatch}" batch "$pairs" --out-dir "$out" --merge "$@"
