#!/usr/bin/env bash
# slurm-local.sh start|stop|status: a one-node Slurm cluster on this machine,
# for relume-bake's tests (tools/slurm/relume-bake, docs/distributed.md).
#
# start writes a munge key and a slurm.conf for this host into $RELUME_SLURM_DIR
# (default /tmp/relume-slurm), starts munged, slurmctld and slurmd without
# systemd (as root: slurmd runs jobs as their users), and waits until sinfo
# shows the node idle. Use the cluster with
#   export SLURM_CONF=$RELUME_SLURM_DIR/slurm.conf
# (start prints the line). stop stops exactly the daemons start started (their
# pid files) and removes the directory. Nothing is installed: the Debian
# packages slurmctld, slurmd, slurm-client and munge (scripts/install-deps.sh).
set -euo pipefail
dir=${RELUME_SLURM_DIR:-/tmp/relume-slurm}
conf=$dir/slurm.conf
die() { echo "slurm-local: $*" >&2; exit 1; }

stop_pidfile() {  # stop_pidfile FILE NAME: TERM, then KILL after 10 s
  local file=$1 name=$2 pid
  [ -f "$file" ] || return 0
  pid=$(cat "$file" 2>/dev/null || true)
  if [ -n "$pid" ] && kill -0 "$pid" 2>/dev/null; then
    kill "$pid" 2>/dev/null || true
    for _ in $(seq 1 100); do kill -0 "$pid" 2>/dev/null || break; sleep 0.1; done
    kill -0 "$pid" 2>/dev/null && kill -KILL "$pid" 2>/dev/null || true
    echo "slurm-local: stopped $name (pid $pid)"
  fi
  rm -f "$file"
}

case "${1:-}" in
start)
  [ "$(id -u)" -eq 0 ] || die "start needs root (slurmd runs jobs as their users)"
  for p in munged slurmctld slurmd sinfo sbatch; do
    command -v "$p" > /dev/null || die "$p not found: run scripts/install-deps.sh (slurmctld slurmd slurm-client munge)"
  done
  if [ -f "$dir/slurmctld.pid" ] && kill -0 "$(cat "$dir/slurmctld.pid")" 2>/dev/null; then
    die "a cluster is already running from $dir (scripts/slurm-local.sh stop first)"
  fi
  # A Unix socket's path has at most 107 bytes.
  [ ${#dir} -le 80 ] || die "$dir: too long a path for munge's socket (RELUME_SLURM_DIR, at most 80 characters)"
  rm -rf "$dir"
  mkdir -p "$dir/state" "$dir/spool" "$dir/log" "$dir/munge"
  chmod 700 "$dir/munge"
  # munge: a fresh key of our own, its socket in $dir (no /etc/munge, no /run/munge).
  dd if=/dev/urandom of="$dir/munge/munge.key" bs=1024 count=1 status=none
  chmod 400 "$dir/munge/munge.key"
  munged --force --key-file="$dir/munge/munge.key" --socket="$dir/munge/munge.socket" \
    --pid-file="$dir/munged.pid" --log-file="$dir/log/munged.log" --seed-file="$dir/munge/seed" \
    || die "munged did not start: $(tail -3 "$dir/log/munged.log" 2>/dev/null)"
  host=$(hostname -s)
  cpus=$(nproc)
  memory=$(awk '/MemTotal/ {printf "%d", $2 / 1024 * 0.9}' /proc/meminfo)
  cat > "$conf" <<CONF
# Written by relume's scripts/slurm-local.sh: one node, this host.
ClusterName=relume-local
SlurmctldHost=$host
AuthType=auth/munge
CredType=cred/munge
AuthInfo=socket=$dir/munge/munge.socket
SlurmUser=root
SlurmdUser=root
SlurmctldPort=${RELUME_SLURM_PORT:-6817}
SlurmdPort=$(( ${RELUME_SLURM_PORT:-6817} + 1 ))
StateSaveLocation=$dir/state
SlurmdSpoolDir=$dir/spool
SlurmctldPidFile=$dir/slurmctld.pid
SlurmdPidFile=$dir/slurmd.pid
SlurmctldLogFile=$dir/log/slurmctld.log
SlurmdLogFile=$dir/log/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SwitchType=switch/none
MpiDefault=none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
SchedulerType=sched/builtin
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
ReturnToService=2
MinJobAge=600
SlurmctldTimeout=30
SlurmdTimeout=30
NodeName=$host CPUs=$cpus RealMemory=$memory State=UNKNOWN
PartitionName=relume Nodes=$host Default=YES MaxTime=INFINITE State=UP
CONF
  export SLURM_CONF=$conf
  slurmctld -f "$conf" || die "slurmctld did not start: $(tail -3 "$dir/log/slurmctld.log" 2>/dev/null)"
  slurmd -f "$conf" || die "slurmd did not start: $(tail -3 "$dir/log/slurmd.log" 2>/dev/null)"
  for _ in $(seq 1 120); do
    state=$(sinfo -h -o %T 2>/dev/null | head -1 || true)
    [ "$state" = idle ] && break
    sleep 0.5
  done
  [ "${state:-}" = idle ] || die "the node is not idle after 60 s (state '${state:-none}'); logs in $dir/log"
  echo "slurm-local: one-node cluster '$host' ($cpus CPUs) is up; use it with"
  echo "export SLURM_CONF=$conf"
  ;;
stop)
  stop_pidfile "$dir/slurmd.pid" slurmd
  stop_pidfile "$dir/slurmctld.pid" slurmctld
  stop_pidfile "$dir/munged.pid" munged
  rm -rf "$dir"
  ;;
status)
  [ -f "$conf" ] || die "no cluster in $dir"
  SLURM_CONF=$conf sinfo
  ;;
*)
  echo "usage: scripts/slurm-local.sh start|stop|status   (directory: \$RELUME_SLURM_DIR, default /tmp/relume-slurm)" >&2
  exit 2
  ;;
esac
