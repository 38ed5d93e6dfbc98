#!/usr/bin/env bash
# A one-node Slurm on this machine for tests/suite/slurm.rs: Debian's munge, slurmctld and slurmd,
# a slurm.conf for this host, the three daemons started. Idempotent: where the node already
# answers under this slurm.conf, it returns at once. Run as root (as CI is).
set -euo pipefail
export DEBIAN_FRONTEND=noninteractive

if ! command -v sbatch >/dev/null || ! command -v slurmctld >/dev/null || ! command -v slurmd >/dev/null \
    || ! command -v munged >/dev/null; then
    apt-get update -qq
    apt-get install -y -qq --no-install-recommends slurmctld slurmd slurm-client munge >/dev/null
fi

up() { sinfo -h -o %T 2>/dev/null | grep -qE '^(idle|mixed|allocated|completing)'; }

host=$(hostname -s)
cpus=$(nproc)
mem=$(free -m | awk '/^Mem:/ {print $2}')
conf=/etc/slurm/slurm.conf
mkdir -p /etc/slurm /var/spool/slurmctld /var/spool/slurmd /var/log/slurm
cat >"$conf.new" <<EOF
# One node, this host, for cumulearn's tests (written by .ci/slurm-setup.sh).
ClusterName=cumulearn
SlurmctldHost=$host
SlurmUser=root
AuthType=auth/munge
# A requeued job waits out its old credential's lifetime before it starts again (Slurm's default
# 120 s): a start forced earlier fails with "Job credential revoked". 10 s keeps the requeue test
# short without forcing anything.
AuthInfo=cred_expire=10
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
SchedulerType=sched/backfill
MpiDefault=none
ReturnToService=2
StateSaveLocation=/var/spool/slurmctld
SlurmdSpoolDir=/var/spool/slurmd
SlurmctldPidFile=/run/slurmctld.pid
SlurmdPidFile=/run/slurmd.pid
SlurmctldLogFile=/var/log/slurm/slurmctld.log
SlurmdLogFile=/var/log/slurm/slurmd.log
AccountingStorageType=accounting_storage/none
JobAcctGatherType=jobacct_gather/none
JobCompType=jobcomp/none
# Ended jobs stay in squeue a while, so tests and "cumulearn slurm status" see their state.
MinJobAge=600
KillWait=30
NodeName=$host CPUs=$cpus RealMemory=$mem State=UNKNOWN
PartitionName=debug Nodes=ALL Default=YES MaxTime=INFINITE State=UP
EOF
if up && cmp -s "$conf.new" "$conf"; then
    rm "$conf.new"
    echo "slurm: up ($(sinfo -h -o '%N %c CPUs %m MB %T'))"
    exit 0
fi
mv "$conf.new" "$conf"

# munge: a key, then the daemon (as root; Debian's package makes the key on install).
if [ ! -s /etc/munge/munge.key ]; then
    mkdir -p /etc/munge
    dd if=/dev/urandom bs=1 count=1024 of=/etc/munge/munge.key 2>/dev/null
fi
chown munge:munge /etc/munge/munge.key 2>/dev/null || true
chmod 400 /etc/munge/munge.key
mkdir -p /run/munge /var/log/munge /var/lib/munge
chown munge:munge /run/munge /var/log/munge /var/lib/munge 2>/dev/null || true
if ! munge -n >/dev/null 2>&1; then
    if id munge >/dev/null 2>&1; then
        runuser -u munge -- munged
    else
        munged --force
    fi
fi

# A fresh controller state: no jobs from an earlier machine.
# A daemon left from before (its pid file names it, and the pid is still that daemon).
stop_daemon() {
    local pid
    pid=$(cat "/run/$1.pid" 2>/dev/null || true)
    if [ -n "$pid" ] && [ "$(cat "/proc/$pid/comm" 2>/dev/null)" = "$1" ]; then
        kill "$pid"
        while kill -0 "$pid" 2>/dev/null; do sleep 0.2; done
    fi
    rm -f "/run/$1.pid"
}
stop_daemon slurmd
stop_daemon slurmctld
slurmctld -c
slurmd
for _ in $(seq 1 60); do
    if up; then
        echo "slurm: up ($(sinfo -h -o '%N %c CPUs %m MB %T'))"
        exit 0
    fi
    scontrol update nodename="$host" state=resume >/dev/null 2>&1 || true
    sleep 1
done
echo "slurm: the node did not come up; the logs:" >&2
tail -n 30 /var/log/slurm/slurmctld.log /var/log/slurm/slurmd.log >&2 || true
sinfo -R >&2 || true
exit 1
