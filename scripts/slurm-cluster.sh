#!/usr/bin/env bash
# A one-node Slurm cluster on loopback, for the farm tests and for trying `farm slurm` (docs/farm.md).
#
#   scripts/slurm-cluster.sh start DIR   install (Debian, as root) and start munged, slurmctld, slurmd
#   scripts/slurm-cluster.sh stop DIR    stop them by the PIDs recorded in DIR/pids
#   scripts/slurm-cluster.sh env DIR     print `export SLURM_CONF=DIR/slurm.conf` (every client needs it)
#
# No systemd: the daemons run in the foreground under this script's control, with a generated
# slurm.conf, and every file they write stays in DIR. DIR and all its parents must be
# world-executable (munged refuses a socket below e.g. /root); the default ports are 16817/16818
# ($SAT_SLURM_PORT and the one after it). Facts found on Debian 12's Slurm 22.05 are noted below.
set -euo pipefail
cmd=${1:-}
dir=${2:-}
if [ -z "$cmd" ] || [ -z "$dir" ]; then
  echo "usage: $0 start|stop|env DIR" >&2
  exit 2
fi
mkdir -p "$dir"
dir=$(cd "$dir" && pwd)
conf="$dir/slurm.conf"
port=${SAT_SLURM_PORT:-16817}

stop() {
  [ -f "$dir/pids" ] || return 0
  # slurmd first (it runs the jobs), munged last (the others talk through it)
  for name in slurmd slurmctld munged; do
    pid=$(awk -v n="$name" '$1 == n {print $2}' "$dir/pids")
    [ -n "$pid" ] || continue
    kill "$pid" 2>/dev/null || continue
    for _ in $(seq 50); do kill -0 "$pid" 2>/dev/null || break; sleep 0.1; done
    kill -9 "$pid" 2>/dev/null || true
  done
  rm -f "$dir/pids"
}

case "$cmd" in
  env)
    echo "export SLURM_CONF=$conf"
    exit 0 ;;
  stop)
    stop
    exit 0 ;;
  start) ;;
  *)
    echo "$0: unknown command '$cmd' (start, stop or env)" >&2
    exit 2 ;;
esac

"$(dirname "$0")/ensure-deps.sh" slurm
if [ "$(id -u)" != 0 ]; then
  echo "$0: the daemons run as root here (SlurmUser=root); run this as root" >&2
  exit 1
fi
p=$dir
while [ "$p" != / ]; do
  if [ "$(( 0$(stat -c %a "$p") & 01 ))" = 0 ]; then
    echo "$0: $p is not world-executable; munged refuses a socket below it (use e.g. /tmp/...)" >&2
    exit 1
  fi
  p=$(dirname "$p")
done
stop
mkdir -p "$dir/munge" "$dir/state" "$dir/spool" "$dir/log"
chmod 0755 "$dir" "$dir/munge"
[ -f "$dir/munge/munge.key" ] || mungekey --create --keyfile="$dir/munge/munge.key" >/dev/null
chmod 0600 "$dir/munge/munge.key"
socket="$dir/munge/munge.socket.2"
node=$(hostname -s)

# DependencyParameters=kill_invalid_depend: a merge whose array task failed is cancelled (the same
#   word under SchedulerParameters is ignored in 22.05, and the merge pends forever).
# batch_sched_delay=0: a small array starts in about 3 s instead of 7.
# jobcomp/filetxt: a completion log without slurmdbd.
cat >"$conf" <<EOF
ClusterName=sketchtransfer
SlurmctldHost=$node(127.0.0.1)
SlurmctldPort=$port
SlurmdPort=$((port + 1))
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
AuthInfo=socket=$socket
CredType=cred/munge
StateSaveLocation=$dir/state
SlurmdSpoolDir=$dir/spool
SlurmctldPidFile=$dir/slurmctld.pid
SlurmdPidFile=$dir/slurmd.pid
SlurmctldLogFile=$dir/log/slurmctld.log
SlurmdLogFile=$dir/log/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
MpiDefault=none
SchedulerType=sched/backfill
SchedulerParameters=batch_sched_delay=0
DependencyParameters=kill_invalid_depend
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
JobCompType=jobcomp/filetxt
JobCompLoc=$dir/log/jobcomp.txt
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
ReturnToService=2
SlurmdTimeout=60
NodeName=$node NodeAddr=127.0.0.1 NodeHostname=$node CPUs=$(nproc) State=UNKNOWN
PartitionName=farm Nodes=$node Default=YES MaxTime=INFINITE State=UP
EOF
export SLURM_CONF="$conf"

munged --foreground --force --socket="$socket" --key-file="$dir/munge/munge.key" \
  --pid-file="$dir/munge/munged.pid" --log-file="$dir/log/munged.log" --seed-file="$dir/munge/seed" \
  </dev/null >>"$dir/log/munged.out" 2>&1 &
echo "munged $!" >>"$dir/pids"
for _ in $(seq 50); do [ -S "$socket" ] && break; sleep 0.1; done
if ! munge --socket="$socket" -n </dev/null | unmunge --socket="$socket" >/dev/null 2>&1; then
  echo "$0: munged did not start: $(tail -n 3 "$dir/log/munged.log" "$dir/log/munged.out" 2>/dev/null | tr '\n' ' ')" >&2
  stop
  exit 1
fi
slurmctld -D -f "$conf" </dev/null >>"$dir/log/slurmctld.out" 2>&1 &
echo "slurmctld $!" >>"$dir/pids"
slurmd -D -f "$conf" -N "$node" </dev/null >>"$dir/log/slurmd.out" 2>&1 &
echo "slurmd $!" >>"$dir/pids"
for _ in $(seq 300); do
  state=$(sinfo -h -N -o %T 2>/dev/null | head -n 1 || true)
  case "$state" in
    idle*|mixed*|allocated*) echo "slurm-cluster: up in $dir ($node, $(nproc) CPUs, port $port); $("$0" env "$dir")"
                             exit 0 ;;
  esac
  sleep 0.1
done
echo "$0: the node did not come up (state '${state:-none}'): $(tail -n 3 "$dir/log/slurmctld.log" "$dir/log/slurmd.log" 2>/dev/null | tr '\n' ' ')" >&2
stop
exit 1
