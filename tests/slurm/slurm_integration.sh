#!/usr/bin/env bash
# A real single-node Slurm (Debian's slurm-wlm and munge) on this machine:
# a 4-task datagen array into one directory, one task killed with SIGKILL
# while it runs and requeued, then the directory must equal a single-process
# run chunk by chunk. Everything started here is stopped by process id.
# Exit 77 (CTest: skipped) where the machine cannot run Slurm.
set -euo pipefail

STRIDE=${1:?usage: slurm_integration.sh STRIDE_EXE SOURCE_DIR}
SOURCE=${2:?usage: slurm_integration.sh STRIDE_EXE SOURCE_DIR}
STRIDE=$(readlink -f "$STRIDE")
skip() { echo "SKIP: $*"; exit 77; }

[[ $(id -u) -eq 0 ]] || skip "needs root to install and run slurmctld, slurmd and munged"
if ! command -v slurmctld >/dev/null || ! command -v slurmd >/dev/null || ! command -v munged >/dev/null; then
  command -v apt-get >/dev/null || skip "no apt-get to install slurm-wlm and munge"
  echo "installing slurm-wlm and munge from Debian"
  export DEBIAN_FRONTEND=noninteractive
  if ! apt-get install -y --no-install-recommends slurm-wlm munge >/tmp/stride-slurm-apt.log 2>&1; then
    apt-get update -qq >/dev/null 2>&1 || true
    apt-get install -y --no-install-recommends slurm-wlm munge >/tmp/stride-slurm-apt.log 2>&1 ||
      skip "could not install slurm-wlm and munge (no package archive?): see /tmp/stride-slurm-apt.log"
  fi
fi

scratch=$(mktemp -d /tmp/stride-slurm.XXXXXX)
chmod 755 "$scratch"
pids=()
cleanup() {
  set +e
  if [[ -n ${job:-} ]]; then
    scancel "$job" 2>/dev/null
    # Let the job steps end before their daemon goes.
    for _ in $(seq 100); do [[ -z $(squeue -h 2>/dev/null) ]] && break; sleep 0.1; done
  fi
  for pid in "${pids[@]}"; do kill "$pid" 2>/dev/null; done
  [[ -f $scratch/munge/munged.pid ]] && kill "$(cat "$scratch/munge/munged.pid")" 2>/dev/null
  for pid in "${pids[@]}"; do
    for _ in $(seq 50); do kill -0 "$pid" 2>/dev/null || break; sleep 0.1; done
    kill -9 "$pid" 2>/dev/null
  done
  if [[ -f $scratch/munge/munged.pid ]]; then
    mpid=$(cat "$scratch/munge/munged.pid")
    for _ in $(seq 50); do kill -0 "$mpid" 2>/dev/null || break; sleep 0.1; done
  fi
  rm -rf "$scratch"
}
trap cleanup EXIT

# munge: key from the package (or a new one), its own socket and pid file.
mkdir -p "$scratch/munge"
chown munge:munge "$scratch/munge"
[[ -f /etc/munge/munge.key ]] || mungekey --create >/dev/null 2>&1 || /usr/sbin/mungekey --create
runuser -u munge -- /usr/sbin/munged --socket="$scratch/munge/munge.socket" --pid-file="$scratch/munge/munged.pid" \
  --log-file="$scratch/munge/munged.log" --seed-file="$scratch/munge/munged.seed" --force
export MUNGE_SOCKET="$scratch/munge/munge.socket"
munge -n --socket="$MUNGE_SOCKET" | unmunge --socket="$MUNGE_SOCKET" >/dev/null || { echo "munge does not work"; exit 1; }

# slurm.conf: one controller and one node on this host, state in the scratch dir.
host=$(hostname -s)
node_line=$(slurmd -C | head -n 1)
mkdir -p "$scratch/state" "$scratch/spool" "$scratch/log"
cat >"$scratch/slurm.conf" <<CONF
ClusterName=stride-test
SlurmctldHost=$host
SlurmUser=root
AuthType=auth/munge
AuthInfo=socket=$scratch/munge/munge.socket
CredType=cred/munge
StateSaveLocation=$scratch/state
SlurmdSpoolDir=$scratch/spool
SlurmctldPidFile=$scratch/slurmctld.pid
SlurmdPidFile=$scratch/slurmd.pid
SlurmctldLogFile=$scratch/log/slurmctld.log
SlurmdLogFile=$scratch/log/slurmd.log
SlurmctldPort=$((20000 + RANDOM % 20000))
SlurmdPort=$((40000 + RANDOM % 20000))
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
MpiDefault=none
MailProg=/bin/true
ReturnToService=2
SchedulerType=sched/backfill
$node_line State=UNKNOWN
PartitionName=main Nodes=$host Default=YES MaxTime=INFINITE State=UP
CONF
export SLURM_CONF="$scratch/slurm.conf"
slurmctld -D -i -f "$SLURM_CONF" >"$scratch/log/slurmctld.out" 2>&1 &
pids+=($!)
slurmd -D -f "$SLURM_CONF" >"$scratch/log/slurmd.out" 2>&1 &
pids+=($!)
for _ in $(seq 100); do
  [[ $(sinfo -h -o %t 2>/dev/null | head -n 1) == idle ]] && break
  sleep 0.2
done
[[ $(sinfo -h -o %t | head -n 1) == idle ]] || { echo "the node did not come up"; cat "$scratch"/log/*; exit 1; }

# A small dataset: 24 chunks, 4 shards of 6.
cat >"$scratch/datagen.yaml" <<YAML
datagen:
  seed: 3
  samples: 48
  chunk_size: 2
  trials: 2
  robot: $SOURCE/configs/robots/anymal_c.yaml
  rollout: $SOURCE/configs/rollout.yaml
  terrain:
    config: $SOURCE/configs/terrain.yaml
    samples_per_terrain: 4
    mix: {flat: 1, rough: 1, steps: 1}
YAML
mkdir -p "$scratch/logs" && chmod 777 "$scratch/logs"
cd "$SOURCE"
job=$(STRIDE="$STRIDE" sbatch --parsable --array=0-3 --cpus-per-task=1 --output="$scratch/logs/task-%A_%a.out" \
  scripts/slurm/datagen.sbatch "$scratch/datagen.yaml" "$scratch/dataset")
echo "submitted array job $job"

state_of() { scontrol -o show job "${job}_$1" 2>/dev/null | grep -o 'JobState=[A-Z_]*' | head -n 1 | cut -d= -f2; }
# Kill task 1 (shard 1: chunks 1, 5, 9, ...) mid-run, once its first chunk is
# complete and before its last, then requeue it.
for _ in $(seq 1200); do
  [[ $(state_of 1) == RUNNING && -f $scratch/dataset/chunks/chunk-0000001.json ]] && break
  sleep 0.05
done
[[ ! -f $scratch/dataset/chunks/chunk-0000021.json ]] || { echo "task 1 finished before it could be killed"; exit 1; }
scancel --signal=KILL "${job}_1"
for _ in $(seq 200); do [[ $(state_of 1) != RUNNING ]] && break; sleep 0.1; done
echo "task 1 after SIGKILL: $(state_of 1), $(ls "$scratch"/dataset/chunks | grep -c '^chunk-00000[0-9][159]\.json\|^chunk-000000[159]\.json' || true) of its chunks done"
scontrol requeue "${job}_1"
# Slurm holds a requeued job back for a while (BeginTime); start it now.
scontrol update JobId="${job}_1" StartTime=now >/dev/null 2>&1 || true
echo "task 1 requeued: $(state_of 1)"

for _ in $(seq 1800); do
  [[ -z $(squeue -h -j "$job" 2>/dev/null) ]] && break
  sleep 0.2
done
[[ -z $(squeue -h -j "$job") ]] || { echo "the array did not finish"; squeue; exit 1; }
for t in 0 1 2 3; do
  s=$(state_of $t)
  [[ $s == COMPLETED ]] || { echo "task $t ended $s"; cat "$scratch"/logs/task-*_$t.out; exit 1; }
done
grep -q "restart count 1" "$scratch"/logs/task-*_1.out || { echo "task 1 was not rerun"; cat "$scratch"/logs/task-*_1.out; exit 1; }

"$STRIDE" dataset info "$scratch/dataset" --num-shards 4
"$STRIDE" datagen --config "$scratch/datagen.yaml" --out "$scratch/reference" --threads 1 --quiet >/dev/null
n=0
for f in "$scratch/reference"/chunks/*.npz; do
  cmp "$f" "$scratch/dataset/chunks/$(basename "$f")" || { echo "chunk $(basename "$f") differs"; exit 1; }
  n=$((n + 1))
done
[[ $n -eq 24 ]] || { echo "expected 24 chunks, found $n"; exit 1; }
cmp "$scratch/reference/manifest.json" "$scratch/dataset/manifest.json" || { echo "manifests differ"; exit 1; }
echo "slurm integration: 4-task array with one task killed and requeued equals a single-process run (24 chunks)"
