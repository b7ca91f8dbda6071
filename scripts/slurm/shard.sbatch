#!/usr/bin/env bash
# One task of a drillstring job array: shard $SLURM_ARRAY_TASK_ID of N of a run.
#
#   sbatch --array=0-$((N-1)) scripts/slurm/shard.sbatch N SHARD_ROOT drillstring mc --samples 100000 ...
#
# runs `drillstring mc ... --shard K/N --out SHARD_ROOT/shard-K` in task K (mc, map and sweep
# take --shard alike). A shard streams its samples: 1 GiB is enough for any number of them
# (with --envelope-sketch for large ensembles); one core per task, as the shards are the
# parallelism.
#SBATCH --job-name=drillstring-shard
#SBATCH --cpus-per-task=1
#SBATCH --mem=1G
#SBATCH --output=drillstring-shard-%A_%a.out
set -euo pipefail
[ $# -ge 3 ] || { echo "usage: sbatch --array=0-(N-1) $0 N SHARD_ROOT COMMAND..." >&2; exit 2; }
n=$1 root=$2
shift 2
k=${SLURM_ARRAY_TASK_ID:?"run as a job array: sbatch --array=0-$((n - 1)) ..."}
mkdir -p "$root"
# One thread per task: Slurm gives each task its own core.
export RAYON_NUM_THREADS=${SLURM_CPUS_PER_TASK:-1}
exec "$@" --quiet --shard "$k/$n" --out "$root/shard-$k"
