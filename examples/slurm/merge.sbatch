#!/bin/bash
# Merge the shards of a bonefrac array run into BASE/full:
#
#   sbatch --dependency=afterok:$ARRAY_JOB_ID examples/slurm/merge.sbatch BASE N
#
# N is the array's task count: the merge names BASE/shard-0 … BASE/shard-(N-1)
# explicitly, so a shard whose task never published is named as missing. When
# cases are missing the merge publishes nothing and exits with 2 (a FAILED job
# with ExitCode 2:0 in sacct), listing the shards; BASE/full keeps its previous
# version. A complete merge publishes a new version of BASE/full atomically.
#SBATCH --job-name=bonefrac-merge
#SBATCH --cpus-per-task=1
#SBATCH --mem=2G
#SBATCH --time=01:00:00
#SBATCH --output=bonefrac-merge-%j.out
set -uo pipefail
base=${1:?usage: sbatch merge.sbatch BASE N}
n=${2:?usage: sbatch merge.sbatch BASE N}
bonefrac=${BONEFRAC:-bonefrac}
shards=()
for ((i = 0; i < n; i++)); do shards+=("$base/shard-$i"); done
echo "bonefrac-merge: job $SLURM_JOB_ID: ${#shards[@]} shards into $base/full"
"$bonefrac" merge "${shards[@]}" --out "$base/full" || exit $?
"$bonefrac" stats "$base/full"
