#!/usr/bin/env bash
# The merge job after a drillstring job array: every shard under SHARD_ROOT into OUT.
#
#   sbatch --dependency=afterok:ARRAY_JOB_ID scripts/slurm/merge.sbatch SHARD_ROOT OUT [DRILLSTRING]
#
# afterok: the merge starts only when every task of the array succeeded; `drillstring merge`
# checks again that the shards are one run, complete and disjoint. 2 GiB holds the merge of 10⁵
# samples with --envelope-sketch.
#SBATCH --job-name=drillstring-merge
#SBATCH --cpus-per-task=1
#SBATCH --mem=2G
#SBATCH --output=drillstring-merge-%j.out
set -euo pipefail
[ $# -ge 2 ] || { echo "usage: sbatch --dependency=afterok:JOB $0 SHARD_ROOT OUT [DRILLSTRING]" >&2; exit 2; }
root=$1 out=$2 bin=${3:-drillstring}
exec "$bin" merge --quiet "$root"/shard-* --out "$out"
