#!/usr/bin/env bash
# A single-node Slurm cluster on localhost, for the campaign's Slurm test:
#
#   tests/slurm/cluster.sh start DIR   # slurm.conf, state and logs in DIR
#   tests/slurm/cluster.sh stop DIR
#
# Needs Debian's slurm-wlm and munge, and root (munged runs as the munge
# user, slurmctld and slurmd as root). The node offers every CPU of this
# machine and most of its memory; one partition, `test`, is the default.
set -euo pipefail

action=${1:?start or stop}
dir=${2:?a folder for the configuration, state and logs of the cluster}

stop() {
    for daemon in slurmd slurmctld munged; do
        if [ -f "$dir/$daemon.pid" ]; then
            pid=$(cat "$dir/$daemon.pid")
            kill "$pid" 2>/dev/null || true
            for _ in $(seq 50); do
                kill -0 "$pid" 2>/dev/null || break
                sleep 0.1
            done
            kill -KILL "$pid" 2>/dev/null || true
            rm -f "$dir/$daemon.pid"
        fi
    done
}

if [ "$action" = stop ]; then
    stop
    exit 0
fi
[ "$action" = start ] || { echo "usage: $0 start|stop DIR" >&2; exit 2; }

mkdir -p "$dir"/{state,spool,munge}
dir=$(cd "$dir" && pwd)
# munged runs as the munge user: DIR and its parents must let it through.
chmod 755 "$dir"
node=$(hostname -s)
cpus=$(nproc)
memory_kb=$(awk '/^MemTotal:/ {print $2}' /proc/meminfo)
memory_mb=$((memory_kb / 1024 * 3 / 4))

# munge: a fresh key for this cluster alone, its socket in DIR.
chown munge:munge "$dir/munge"
chmod 755 "$dir/munge"
runuser -u munge -- mungekey --create --force --keyfile "$dir/munge/munge.key" >/dev/null
runuser -u munge -- /usr/sbin/munged --key-file "$dir/munge/munge.key" \
    --socket "$dir/munge/munge.socket" --pid-file "$dir/munge/munged.pid" \
    --log-file "$dir/munge/munged.log" --seed-file "$dir/munge/munged.seed"
cp "$dir/munge/munged.pid" "$dir/munged.pid"

cat >"$dir/slurm.conf" <<EOF
ClusterName=pamrig-test
SlurmctldHost=$node(127.0.0.1)
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
CredType=cred/munge
AuthInfo=socket=$dir/munge/munge.socket
StateSaveLocation=$dir/state
SlurmdSpoolDir=$dir/spool
SlurmctldPidFile=$dir/slurmctld.pid
SlurmdPidFile=$dir/slurmd.pid
SlurmctldLogFile=$dir/slurmctld.log
SlurmdLogFile=$dir/slurmd.log
SlurmctldPort=16817
SlurmdPort=16818
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core_Memory
SchedulerType=sched/backfill
ReturnToService=2
JobRequeue=1
MpiDefault=none
SwitchType=switch/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
MinJobAge=300
NodeName=$node NodeAddr=127.0.0.1 CPUs=$cpus RealMemory=$memory_mb State=UNKNOWN
PartitionName=test Nodes=$node Default=YES MaxTime=INFINITE State=UP
EOF

export SLURM_CONF="$dir/slurm.conf"
/usr/sbin/slurmctld -c -f "$SLURM_CONF"
/usr/sbin/slurmd -f "$SLURM_CONF"
# Ready when the node is idle.
for _ in $(seq 100); do
    if sinfo -h -N -o '%T' 2>/dev/null | grep -qx idle; then
        echo "Slurm up: node $node, $cpus CPUs, $memory_mb MB; SLURM_CONF=$SLURM_CONF"
        exit 0
    fi
    sleep 0.2
done
echo "Slurm did not come up; its logs:" >&2
tail -n 20 "$dir/slurmctld.log" "$dir/slurmd.log" >&2 || true
stop
exit 1
