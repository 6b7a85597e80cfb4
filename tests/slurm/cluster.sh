#!/bin/sh
# A single-node Slurm cluster on this machine, for the sweep's Slurm test
# (plugins/app/tests/slurm.rs): this host is the controller and the one compute node.
# Needs root and Debian's slurm-wlm and munge (.ci/run installs them). The daemons talk over
# 127.0.0.1, so the host name need not resolve.
#   tests/slurm/cluster.sh start DIR   # state, spool, logs and pid files under DIR
#   tests/slurm/cluster.sh stop DIR
set -eu
cmd=$1
dir=$(mkdir -p "$2" && cd "$2" && pwd)
host=$(hostname -s)
case "$cmd" in
start)
    mkdir -p "$dir/state" "$dir/spool" "$dir/log" /etc/munge /run/munge /var/lib/munge /var/log/munge
    if [ ! -s /etc/munge/munge.key ]; then
        dd if=/dev/urandom of=/etc/munge/munge.key bs=1024 count=1 2>/dev/null
    fi
    chown -R munge:munge /etc/munge /run/munge /var/lib/munge /var/log/munge
    chmod 400 /etc/munge/munge.key
    chmod 711 /run/munge
    if ! pgrep -x munged >/dev/null; then
        su -s /bin/sh munge -c munged
    fi
    cpus=$(nproc)
    mem=$(awk '/MemTotal/ { printf "%d", $2 / 1024 * 0.8 }' /proc/meminfo)
    cat > "$dir/slurm.conf" <<CONF
ClusterName=proppant-test
SlurmctldHost=$host(127.0.0.1)
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
SchedulerType=sched/backfill
ReturnToService=2
StateSaveLocation=$dir/state
SlurmdSpoolDir=$dir/spool
SlurmctldPidFile=$dir/slurmctld.pid
SlurmdPidFile=$dir/slurmd.pid
SlurmctldLogFile=$dir/log/slurmctld.log
SlurmdLogFile=$dir/log/slurmd.log
SlurmctldPort=6817
SlurmdPort=6818
MpiDefault=none
NodeName=$host NodeAddr=127.0.0.1 CPUs=$cpus RealMemory=$mem State=UNKNOWN
PartitionName=test Nodes=$host Default=YES MaxTime=INFINITE State=UP
CONF
    export SLURM_CONF="$dir/slurm.conf"
    slurmctld -f "$dir/slurm.conf"
    slurmd -f "$dir/slurm.conf"
    # The node is idle within a few seconds.
    for _ in $(seq 1 60); do
        if sinfo -h -o %t 2>/dev/null | grep -q idle; then
            echo "slurm up: $SLURM_CONF"
            exit 0
        fi
        sleep 1
    done
    echo "slurm did not come up; logs in $dir/log" >&2
    sinfo >&2 || true
    exit 1
    ;;
stop)
    for d in slurmd slurmctld; do
        if [ -s "$dir/$d.pid" ]; then
            kill "$(cat "$dir/$d.pid")" 2>/dev/null || true
        fi
    done
    # Whatever still runs on this cluster's configuration.
    pkill -f "$dir/slurm.conf" 2>/dev/null || true
    ;;
*)
    echo "usage: $0 start|stop DIR" >&2
    exit 2
    ;;
esac
