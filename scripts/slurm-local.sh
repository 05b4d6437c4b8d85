#!/usr/bin/env bash
# Starts a one-node Slurm cluster on this machine, for `cdacn grid --backend slurm` and its
# tests (docs/cluster.md): installs Debian's slurmctld, slurmd, slurm-client and munge if
# missing, writes /etc/slurm/slurm.conf for this host (all its CPUs and 90% of its memory,
# one default partition, requeue allowed, no cgroups: proctrack/linuxproc, task/none) and
# starts munged, slurmctld and slurmd unless they already run. Prints "slurm-local: ready" when
# the node is idle. Needs root (it starts system daemons): as another user it says so and
# exits 0, and the cluster tests skip saying the same. Safe to run again.
set -euo pipefail

if [ "$(id -u)" -ne 0 ]; then
  echo "slurm-local: not started: needs root (it installs packages and starts munged," \
       "slurmctld and slurmd); the Slurm tests will skip" >&2
  exit 0
fi

PACKAGES=(slurmctld slurmd slurm-client munge)
missing=()
for p in "${PACKAGES[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if ((${#missing[@]})); then
  echo "slurm-local: installing ${missing[*]}" >&2
  apt-get update -qq
  DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends "${missing[@]}" >&2
fi

host=$(hostname -s)
cpus=$(nproc)
mem_mb=$(awk '/MemTotal/ {print int($2 / 1024 * 0.9)}' /proc/meminfo)
conf=/etc/slurm/slurm.conf
state=/var/lib/slurm
mkdir -p "$state/slurmctld" "$state/slurmd" /var/log/slurm /run/munge
new_conf=$(cat <<CONF
# Written by cdacn's scripts/slurm-local.sh: a one-node cluster on $host.
ClusterName=cdacn-local
SlurmctldHost=$host
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU_Memory
SchedulerType=sched/builtin
JobRequeue=1
ReturnToService=2
KillWait=30
MinJobAge=600
AccountingStorageType=accounting_storage/none
JobAcctGatherType=jobacct_gather/none
StateSaveLocation=$state/slurmctld
SlurmdSpoolDir=$state/slurmd
SlurmctldPidFile=/run/slurmctld.pid
SlurmdPidFile=/run/slurmd.pid
SlurmctldLogFile=/var/log/slurm/slurmctld.log
SlurmdLogFile=/var/log/slurm/slurmd.log
NodeName=$host CPUs=$cpus RealMemory=$mem_mb State=UNKNOWN
PartitionName=main Nodes=$host Default=YES MaxTime=INFINITE State=UP
CONF
)
# A daemon counts as running when a live (not zombie) process of that name exists.
running() { pgrep -x -r R,S,D "$1" >/dev/null; }

restart=0
if [ ! -f "$conf" ] || [ "$(cat "$conf")" != "$new_conf" ]; then
  printf '%s\n' "$new_conf" > "$conf"
  restart=1
fi

chown munge:munge /run/munge
if ! running munged; then
  [ -f /etc/munge/munge.key ] || { mungekey --create --keyfile /etc/munge/munge.key; chown munge:munge /etc/munge/munge.key; }
  runuser -u munge -- /usr/sbin/munged
fi
if ((restart)); then
  pkill -x slurmctld 2>/dev/null || true
  pkill -x slurmd 2>/dev/null || true
  sleep 1
fi
# -c: a cold start, without the jobs of an earlier session (their processes are gone).
running slurmctld || /usr/sbin/slurmctld -c
running slurmd || /usr/sbin/slurmd

for _ in $(seq 1 60); do
  st=$(sinfo -h -n "$host" -o %T 2>/dev/null || true)
  case "$st" in
    idle*|mixed*|allocated*) echo "slurm-local: ready ($host, $cpus CPUs, ${mem_mb} MB, partition main)"; exit 0 ;;
    down*|drain*|fail*) scontrol update nodename="$host" state=resume >/dev/null 2>&1 || true ;;
  esac
  sleep 1
done
echo "slurm-local: the node did not become idle in 60 s (state: '${st:-no answer}'); see /var/log/slurm/" >&2
exit 2
