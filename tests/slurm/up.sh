#!/usr/bin/env bash
# A real one-node Slurm cluster on this machine, for the test suite (and for trying
# `orchestrator sweep --slurm` on a laptop):
#
#   eval "$(tests/slurm/up.sh)"     # installs slurm-wlm and munge if missing, starts munged,
#                                   # slurmctld and slurmd, waits until the node is idle, and
#                                   # prints `export SLURM_CONF=...` for sbatch, squeue, sinfo
#   tests/slurm/down.sh             # stops them all and removes the state
#
# The configuration is written for this machine (one node with its CPUs and memory,
# select/cons_tres) into a temporary state directory, never into /etc/slurm. Needs root (the
# daemons run as root, as on a test node). Everything it says goes to stderr but the export.
set -euo pipefail
STATE=${MDB_SLURM_DIR:-/tmp/mdb-slurm}
say() { echo "slurm: $*" >&2; }

if ! command -v slurmctld >/dev/null || ! command -v munged >/dev/null; then
  say "installing slurm-wlm and munge (Debian packages)"
  export DEBIAN_FRONTEND=noninteractive
  # Services are started below, by hand: no init system starts them at install.
  printf '#!/bin/sh\nexit 101\n' > /usr/sbin/policy-rc.d && chmod +x /usr/sbin/policy-rc.d
  { apt-get update -qq && apt-get install -y -qq --no-install-recommends slurm-wlm munge; } >&2
  rm -f /usr/sbin/policy-rc.d
fi

"$(dirname "$0")/down.sh" 2>/dev/null || true
mkdir -p "$STATE/ctld" "$STATE/d"
HOST=$(hostname -s)
CPUS=$(nproc)
MEM=$(( $(awk '/MemTotal/ {print $2}' /proc/meminfo) / 1024 - 1024 ))
cat > "$STATE/slurm.conf" <<CONF
# Written by tests/slurm/up.sh for $HOST.
ClusterName=mdb-test
SlurmctldHost=$HOST
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
CredType=cred/munge
StateSaveLocation=$STATE/ctld
SlurmdSpoolDir=$STATE/d
SlurmctldPidFile=$STATE/slurmctld.pid
SlurmdPidFile=$STATE/slurmd.pid
SlurmctldLogFile=$STATE/slurmctld.log
SlurmdLogFile=$STATE/slurmd.log
SlurmctldPort=${MDB_SLURM_PORT:-6817}
SlurmdPort=$(( ${MDB_SLURM_PORT:-6817} + 1 ))
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
SchedulerType=sched/backfill
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
MpiDefault=none
ReturnToService=2
SlurmdTimeout=30
SlurmctldTimeout=30
InactiveLimit=0
KillWait=5
MinJobAge=600
DependencyParameters=kill_invalid_depend
JobRequeue=1
NodeName=$HOST CPUs=$CPUS RealMemory=$MEM State=UNKNOWN
PartitionName=debug Nodes=ALL Default=YES MaxTime=INFINITE State=UP
CONF
export SLURM_CONF=$STATE/slurm.conf

# munge: a key if the package left none, and its daemon as its own user.
if [ ! -s /etc/munge/munge.key ]; then
  mkdir -p /etc/munge
  if command -v mungekey >/dev/null; then mungekey --create --force >&2
  else dd if=/dev/urandom of=/etc/munge/munge.key bs=1 count=1024 2>/dev/null; fi
fi
mkdir -p /run/munge /var/lib/munge /var/log/munge
chown -R munge:munge /etc/munge /run/munge /var/lib/munge /var/log/munge 2>/dev/null || true
chmod 0700 /etc/munge; chmod 0400 /etc/munge/munge.key
if ! pgrep -x munged >/dev/null; then
  runuser -u munge -- munged >&2
  touch "$STATE/munged-ours"
fi

for _ in $(seq 40); do munge -n 2>/dev/null | unmunge >/dev/null 2>&1 && break; sleep 0.25; done
munge -n | unmunge >/dev/null || { say "munge does not answer"; exit 1; }

slurmctld -f "$SLURM_CONF" >&2
slurmd -f "$SLURM_CONF" >&2
for _ in $(seq 60); do
  if sinfo -h -N -o '%t' 2>/dev/null | grep -qx idle; then
    say "up: node $HOST idle, $CPUS CPUs (state in $STATE)"
    echo "export SLURM_CONF=$SLURM_CONF"
    exit 0
  fi
  sleep 1
done
say "the node did not become idle in 60 s:"; sinfo -N >&2 || true; tail -20 "$STATE"/*.log >&2 || true
exit 1
