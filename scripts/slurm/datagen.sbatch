#!/bin/bash
# stride datagen as a Slurm job array: task i of n fills shard i of n of one
# dataset directory on a shared file system. A requeued or resubmitted task
# resumes: chunks already complete are verified and kept, a chunk that was in
# flight when the task died is made again.
#
#   sbatch --array=0-15 --cpus-per-task=8 scripts/slurm/datagen.sbatch configs/datagen.yaml /shared/dataset
#
# Run sbatch from the stride checkout (or set STRIDE to the binary). Extra
# arguments after the directory go to `stride datagen` (e.g. --samples 100000).
#SBATCH --job-name=stride-datagen
#SBATCH --requeue
#SBATCH --output=stride-datagen-%A_%a.out
#SBATCH --open-mode=append
set -euo pipefail

if [[ $# -lt 2 ]]; then
  echo "usage: sbatch --array=0-(N-1) $0 CONFIG DATASET_DIR [stride datagen options]" >&2
  exit 2
fi
if [[ -z ${SLURM_ARRAY_TASK_ID:-} ]]; then
  echo "datagen.sbatch: submit it as an array job (sbatch --array=0-N ...)" >&2
  exit 2
fi
cd "${SLURM_SUBMIT_DIR:-.}"
stride=${STRIDE:-build/apps/stride}
config=$1
out=$2
shift 2
# Shards are numbered from the array's first index, so --array=1-4 works too.
shard=$((SLURM_ARRAY_TASK_ID - ${SLURM_ARRAY_TASK_MIN:-0}))
shards=${SLURM_ARRAY_TASK_COUNT:-$((${SLURM_ARRAY_TASK_MAX:-0} - ${SLURM_ARRAY_TASK_MIN:-0} + 1))}
threads=${SLURM_CPUS_PER_TASK:-1}
echo "stride datagen: task ${SLURM_ARRAY_JOB_ID:-?}_${SLURM_ARRAY_TASK_ID} on $(hostname -s), shard $shard of $shards," \
  "$threads thread(s), restart count ${SLURM_RESTART_COUNT:-0}"
exec "$stride" datagen --config "$config" --out "$out" --shard "$shard" --num-shards "$shards" \
  --threads "$threads" "$@"
