#!/usr/bin/env bash
# A single-node Slurm on this machine, for the sharding round trip (issue 20):
#   scripts/local-slurm.sh install   # Debian packages: slurmctld slurmd slurm-client munge
#   scripts/local-slurm.sh start     # munged, slurmctld, slurmd on localhost; prints SLURM_CONF
#   scripts/local-slurm.sh stop
# Everything lives in $STAR_SLURM_DIR (default /tmp/star-slurm): the config, state, spool and
# logs. Jobs run as the calling user, on all of this machine's cores, with no cgroups
# (proctrack/linuxproc, task/none), so it runs in containers too.
set -euo pipefail
D=${STAR_SLURM_DIR:-/tmp/star-slurm}
export SLURM_CONF=$D/slurm.conf
# The daemons live in /usr/sbin, which a non-root PATH may lack.
export PATH=$PATH:/usr/sbin:/sbin

sudo_if() { if [ "$(id -u)" = 0 ]; then "$@"; else sudo "$@"; fi; }

case "${1:-}" in
install)
  pkgs=(slurmctld slurmd slurm-client munge)
  if ! sudo_if env DEBIAN_FRONTEND=noninteractive apt-get install -y -q --no-install-recommends "${pkgs[@]}"; then
    sudo_if apt-get update -q
    sudo_if env DEBIAN_FRONTEND=noninteractive apt-get install -y -q --no-install-recommends "${pkgs[@]}"
  fi
  ;;
start)
  mkdir -p "$D/state" "$D/spool" "$D/munge"
  host=$(hostname -s)
  cpus=$(nproc)
  user=$(id -un)
  cat > "$SLURM_CONF" <<CONF
ClusterName=starsim
SlurmctldHost=$host
SlurmUser=$user
SlurmdUser=root
AuthType=auth/munge
StateSaveLocation=$D/state
SlurmdSpoolDir=$D/spool
SlurmctldPidFile=$D/slurmctld.pid
SlurmdPidFile=$D/slurmd.pid
SlurmctldLogFile=$D/slurmctld.log
SlurmdLogFile=$D/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
MpiDefault=none
SchedulerType=sched/builtin
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
ReturnToService=2
SlurmctldTimeout=30
SlurmdTimeout=30
NodeName=$host CPUs=$cpus State=UNKNOWN
PartitionName=local Nodes=$host Default=YES MaxTime=INFINITE State=UP
CONF
  # munge: its own key and socket in $D, so no system service is needed.
  [ -f "$D/munge/munge.key" ] || dd if=/dev/urandom of="$D/munge/munge.key" bs=1024 count=1 status=none
  chmod 700 "$D/munge"; chmod 400 "$D/munge/munge.key"
  munged --force --key-file="$D/munge/munge.key" --socket="$D/munge/munge.socket" \
    --pid-file="$D/munge/munged.pid" --log-file="$D/munge/munged.log" --seed-file="$D/munge/seed"
  # Slurm finds munge's socket through its AuthInfo.
  echo "AuthInfo=socket=$D/munge/munge.socket" >> "$SLURM_CONF"
  slurmctld -f "$SLURM_CONF"
  sudo_if env SLURM_CONF="$SLURM_CONF" slurmd -f "$SLURM_CONF"
  for _ in $(seq 60); do
    if sinfo -h -o '%T' 2>/dev/null | grep -qE '^(idle|mixed|allocated)$'; then
      echo "SLURM_CONF=$SLURM_CONF"
      exit 0
    fi
    sleep 1
  done
  echo "Slurm did not come up; logs in $D:" >&2
  tail -n 20 "$D"/slurmctld.log "$D"/slurmd.log >&2 || true
  exit 1
  ;;
stop)
  for f in slurmd slurmctld munge/munged; do
    if [ -f "$D/$f.pid" ]; then sudo_if kill "$(cat "$D/$f.pid")" 2>/dev/null || true; fi
  done
  sleep 1
  ;;
*)
  echo "usage: $0 install|start|stop" >&2
  exit 2
  ;;
esac
