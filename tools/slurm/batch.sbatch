#!/usr/bin/env bash
# One shard of a topomatch batch per task of a Slurm job array (tools/slurm/submit.sh submits it
# with the merge job after it). By hand:
#   sbatch --array=0-7 --cpus-per-task=4 tools/slurm/batch.sbatch PAIRS.tsv OUT_DIR 8 [batch options]
# Task I runs part I of 8 of the list (`topomatch batch --shards 8`: the index is the task id, so
# one task resubmitted alone, --array=5, runs the same part). Every task writes into OUT_DIR and
# shares the field cache OUT_DIR/cache, both on a file system all nodes see. Pairs already
# recorded in OUT_DIR are not run again. TOPOMATCH names the program if it is not on PATH.
#SBATCH --job-name=topomatch
#SBATCH --cpus-per-task=2
#SBATCH --output=topomatch-%A_%a.out
set -euo pipefail
if [ $# -lt 3 ]; then
  echo "usage: sbatch --array=0-(N-1) batch.sbatch PAIRS.tsv OUT_DIR N [topomatch batch options]" >&2
  exit 2
fi
pairs=$1 out=$2 shards=$3
shift 3
exec "${TOPOMATCH:-topomatch}" batch "$pairs" --out-dir "$out" --shards "$shards" \
  --threads "${SLURM_CPUS_PER_TASK:-1}" "$@"
