#!/bin/bash
# One shard of a bonefrac dataset per Slurm array task:
#
#   sbatch --array=0-15 examples/slurm/generate.sbatch CONFIG BASE
#
# writes BASE/shard-$SLURM_ARRAY_TASK_ID, shard I of N with I and N from the
# array (SLURM_ARRAY_TASK_ID, SLURM_ARRAY_TASK_COUNT; the array must be 0-(N-1)).
# --resume makes a requeued task (preempted, node failure, `scontrol requeue`,
# or killed by a signal: see below) continue from its journal: the cases it completed are kept, the rest are
# generated, and the shard is published only when complete. bonefrac must be
# on PATH (or BONEFRAC=/path/to/bonefrac in the submitting environment).
#SBATCH --job-name=bonefrac-generate
#SBATCH --cpus-per-task=1
#SBATCH --mem=2G
#SBATCH --time=04:00:00
#SBATCH --requeue
#SBATCH --open-mode=append
#SBATCH --output=bonefrac-generate-%A_%a.out
set -uo pipefail
config=${1:?usage: sbatch --array=0-N generate.sbatch CONFIG BASE}
base=${2:?usage: sbatch --array=0-N generate.sbatch CONFIG BASE}
bonefrac=${BONEFRAC:-bonefrac}
: "${SLURM_ARRAY_TASK_ID:?submit as an array: sbatch --array=0-N}"
if [ "${SLURM_ARRAY_TASK_MIN:-0}" != 0 ] || [ $((SLURM_ARRAY_TASK_MAX + 1)) != "$SLURM_ARRAY_TASK_COUNT" ]; then
  echo "the array must be 0-(N-1) without a step (got $SLURM_ARRAY_TASK_MIN-$SLURM_ARRAY_TASK_MAX, $SLURM_ARRAY_TASK_COUNT tasks)" >&2
  exit 1
fi
echo "bonefrac-generate: job ${SLURM_ARRAY_JOB_ID}_${SLURM_ARRAY_TASK_ID} (restart ${SLURM_RESTART_COUNT:-0}) on $(hostname -s): shard $SLURM_ARRAY_TASK_ID/$SLURM_ARRAY_TASK_COUNT"
"$bonefrac" generate --config "$config" --out "$base/shard-$SLURM_ARRAY_TASK_ID" \
  --shard-count "$SLURM_ARRAY_TASK_COUNT" --threads "${SLURM_CPUS_PER_TASK:-1}" --resume
rc=$?
# Killed by a signal (the OOM killer, a crash, SIGKILL): requeue this task, up
# to BONEFRAC_MAX_REQUEUE times (default 3): it resumes from its journal.
# Requeued, the task never enters a failed state, so the merge's afterok
# dependency still holds.
if [ $rc -gt 128 ] && [ "${SLURM_RESTART_COUNT:-0}" -lt "${BONEFRAC_MAX_REQUEUE:-3}" ]; then
  echo "bonefrac-generate: job ${SLURM_ARRAY_JOB_ID}_${SLURM_ARRAY_TASK_ID}: bonefrac killed by signal $((rc - 128)); requeueing" >&2
  scontrol requeue "$SLURM_JOB_ID"
  sleep 60 # slurmctld ends this run of the script
  exit $rc
fi
# Exit 2: the shard is complete and some cases failed every attempt (recorded
# in the manifests with their reasons): the task is done.
if [ $rc -eq 2 ]; then exit 0; fi
exit $rc
