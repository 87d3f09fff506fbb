#!/usr/bin/env bash
# A single-node Slurm cluster on localhost, for testing `--slurm` for real:
# munged and slurmctld + slurmd from Debian's munge and slurm-wlm, every
# file (key, sockets, state, logs) under one directory. Needs root (slurmd
# starts jobs as their user). Nothing outside DIR is touched.
#   eval "$(bash scripts/slurm-local.sh start DIR)"   # exports SLURM_CONF
#   sbatch ... ; squeue ...
#   bash scripts/slurm-local.sh stop DIR
set -euo pipefail
CMD=${1:?usage: slurm-local.sh start|stop DIR}
D=${2:?usage: slurm-local.sh start|stop DIR}
mkdir -p "$D"
D=$(cd "$D" && pwd)

stop() {
  for p in slurmd slurmctld munged; do
    [ -f "$D/$p.pid" ] && kill "$(cat "$D/$p.pid" 2>/dev/null)" 2>/dev/null || true
  done
  for _ in $(seq 50); do
    alive=0
    for p in slurmd slurmctld munged; do
      [ -f "$D/$p.pid" ] && kill -0 "$(cat "$D/$p.pid" 2>/dev/null)" 2>/dev/null && alive=1
    done
    [ $alive = 0 ] && break
    sleep 0.1
  done
  rm -f "$D"/*.pid
}

case $CMD in
  stop) stop; exit 0 ;;
  start) ;;
  *) echo "usage: slurm-local.sh start|stop DIR" >&2; exit 2 ;;
esac

for exe in munged mungekey slurmctld slurmd sbatch scontrol; do
  command -v "$exe" > /dev/null || PATH=$PATH:/usr/sbin
  command -v "$exe" > /dev/null || { echo "slurm-local: $exe not found (apt-get install munge slurm-wlm)" >&2; exit 2; }
done
[ "$(id -u)" -eq 0 ] || { echo "slurm-local: slurmd needs root" >&2; exit 2; }

chmod 700 "$D"
mkdir -p "$D/munge" "$D/state" "$D/spool"
chmod 700 "$D/munge"
[ -f "$D/munge/munge.key" ] || mungekey --create --keyfile="$D/munge/munge.key" 2> /dev/null
chmod 600 "$D/munge/munge.key"
munged --key-file="$D/munge/munge.key" --socket="$D/munge/munge.socket" --pid-file="$D/munged.pid" \
  --log-file="$D/munge/munged.log" --seed-file="$D/munge/munge.seed" --force

# Free ports near a pseudo-random base, so parallel clusters do not clash.
port() { python3 -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1",0)); print(s.getsockname()[1])'; }
HOST=$(hostname -s)
cat > "$D/slurm.conf" <<CONF
ClusterName=iaknn-local
SlurmctldHost=$HOST(127.0.0.1)
SlurmctldPort=$(port)
SlurmdPort=$(port)
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
CredType=cred/munge
AuthInfo=socket=$D/munge/munge.socket
StateSaveLocation=$D/state
SlurmdSpoolDir=$D/spool
SlurmctldPidFile=$D/slurmctld.pid
SlurmdPidFile=$D/slurmd.pid
SlurmctldLogFile=$D/slurmctld.log
SlurmdLogFile=$D/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SchedulerType=sched/builtin
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
MpiDefault=none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
ReturnToService=2
MinJobAge=3600
NodeName=$HOST NodeAddr=127.0.0.1 CPUs=$(nproc) RealMemory=1024 State=UNKNOWN
PartitionName=local Nodes=ALL Default=YES MaxTime=INFINITE State=UP
CONF
export SLURM_CONF=$D/slurm.conf
slurmctld -i
slurmd
for _ in $(seq 100); do
  if scontrol show node "$HOST" 2> /dev/null | grep -q "State=IDLE"; then
    echo "export SLURM_CONF=$D/slurm.conf"
    exit 0
  fi
  sleep 0.2
done
echo "slurm-local: the node did not come up; logs: $D/slurmctld.log $D/slurmd.log" >&2
tail -5 "$D/slurmctld.log" "$D/slurmd.log" >&2 || true
stop
exit 3
