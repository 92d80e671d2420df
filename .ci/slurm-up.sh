#!/usr/bin/env bash
# Starts a private single-node Slurm on this machine, for the tests of `--executor slurm`:
# munged, slurmctld and slurmd, as root, with every file (configuration, key, state, spool,
# logs, pid files, sockets) under one directory. Prints that directory's `slurm.conf` path;
# export it as SLURM_CONF. `.ci/slurm-down.sh DIR` stops it.
#
#   conf=$(bash .ci/slurm-up.sh [DIR])
#
# Installs Debian's `slurm-wlm` and `munge` first when `sbatch` is missing. What is known to
# work in a container as root: SlurmUser=root, proctrack/linuxproc, task/none,
# select/cons_tres, and no accounting (so `sacct` is unavailable and job states come from
# `squeue`/`scontrol`). KillWait and OverTimeLimit are small so a time-limit test is short.
set -euo pipefail

dir=${1:-$(mktemp -d /tmp/dossier-slurm.XXXXXX)}
mkdir -p "$dir"
chmod 0700 "$dir"
dir=$(cd "$dir" && pwd)

sudo_=""
[ "$(id -u)" -eq 0 ] || sudo_="sudo"
if ! command -v sbatch >/dev/null || ! command -v slurmctld >/dev/null \
  || ! command -v slurmd >/dev/null || ! command -v munged >/dev/null; then
  echo "slurm-up: installing slurm-wlm and munge" >&2
  $sudo_ apt-get update -qq >&2
  DEBIAN_FRONTEND=noninteractive $sudo_ apt-get install -y -qq --no-install-recommends \
    slurm-wlm munge >&2
fi

# The daemons run as root; so must this script (or sudo does it for them).
run() { $sudo_ "$@"; }

mkdir -p "$dir/munge" "$dir/state" "$dir/spool" "$dir/log"
chmod 0700 "$dir/munge"
# A key of its own, so nothing depends on /etc/munge.
if [ ! -s "$dir/munge/munge.key" ]; then
  head -c 1024 /dev/urandom > "$dir/munge/munge.key"
  chmod 0400 "$dir/munge/munge.key"
fi

host=$(hostname -s)
ctld_port=${DOSSIER_SLURMCTLD_PORT:-16817}
slurmd_port=${DOSSIER_SLURMD_PORT:-16818}
# The node as slurmd sees it (CPUs, sockets, memory), so slurmctld does not drain it.
node=$(slurmd -C | head -n 1)
case $node in
  NodeName=*) ;;
  *) echo "slurm-up: \`slurmd -C\` printed no node line: $node" >&2; exit 1 ;;
esac

cat > "$dir/slurm.conf" <<EOF
# Written by dossier's .ci/slurm-up.sh: a private single-node cluster for tests.
ClusterName=dossier-test
SlurmctldHost=$host(127.0.0.1)
SlurmctldPort=$ctld_port
SlurmdPort=$slurmd_port
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
AuthInfo=socket=$dir/munge/munge.socket
CredType=cred/munge
StateSaveLocation=$dir/state
SlurmdSpoolDir=$dir/spool
SlurmctldPidFile=$dir/slurmctld.pid
SlurmdPidFile=$dir/slurmd.pid
SlurmctldLogFile=$dir/log/slurmctld.log
SlurmdLogFile=$dir/log/slurmd.log
SlurmctldDebug=info
SlurmdDebug=info
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
AccountingStorageType=accounting_storage/none
JobAcctGatherType=jobacct_gather/none
JobCompType=jobcomp/none
MpiDefault=none
SchedulerType=sched/backfill
ReturnToService=2
# Short waits: a time limit is enforced within seconds of expiring, and a cancelled or timed
# out job is killed (SIGTERM, then SIGKILL) two seconds later.
KillWait=2
OverTimeLimit=0
InactiveLimit=0
MessageTimeout=20
# Finished jobs stay visible to squeue/scontrol for five minutes.
MinJobAge=300
SchedulerParameters=sched_interval=1
$node NodeAddr=127.0.0.1 State=UNKNOWN
PartitionName=debug Nodes=ALL Default=YES MaxTime=INFINITE State=UP
PartitionName=other Nodes=ALL Default=NO MaxTime=INFINITE State=UP
EOF

export SLURM_CONF=$dir/slurm.conf

run munged --force --socket="$dir/munge/munge.socket" --key-file="$dir/munge/munge.key" \
  --pid-file="$dir/munge/munged.pid" --log-file="$dir/log/munged.log" \
  --seed-file="$dir/munge/munged.seed" >&2
run slurmctld -f "$SLURM_CONF" >&2
run slurmd -f "$SLURM_CONF" >&2

# Wait until the node is up and idle (at most 30 s).
for _ in $(seq 1 60); do
  state=$(sinfo -h -o '%t' 2>/dev/null | head -n 1 || true)
  case $state in
    idle | mix | alloc) echo "$SLURM_CONF"; exit 0 ;;
  esac
  sleep 0.5
done
echo "slurm-up: the node did not come up (state: ${state:-none}); logs in $dir/log" >&2
tail -n 20 "$dir/log/slurmctld.log" "$dir/log/slurmd.log" >&2 || true
bash "$(dirname "$0")/slurm-down.sh" "$dir" >&2 || true
exit 1
