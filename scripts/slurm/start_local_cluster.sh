#!/usr/bin/env bash
# Start a single-node SLURM cluster on this machine: munged, slurmctld and one slurmd.
#
#   sudo scripts/slurm/start_local_cluster.sh
#   snakemake --profile workflow/profiles/slurm sweep --configfile config/quick.yaml \
#       --slurm-status-command squeue --slurm-no-account
#   sudo scripts/slurm/stop_local_cluster.sh
#
# Needs root and Debian's packages: apt-get update && apt-get install -y slurm-wlm munge.
# The cluster: this host's name, CPUs = nproc, RealMemory = free -m total, no cgroups
# (proctrack/linuxproc, task/none), select/cons_tres with CR_Core_Memory, and no
# accounting database (accounting_storage/none): `sacct` has nothing to ask, so the
# Snakemake SLURM executor must query job states with `squeue` (--slurm-status-command
# squeue); MinJobAge=600 keeps finished jobs visible to squeue for 10 minutes.
# State, logs and pid files live in $PP_SLURM_DIR (default /tmp/pp-slurm). The config is
# also installed as /etc/slurm/slurm.conf, where every SLURM command looks (the jobs' own
# srun does not see the submitter's SLURM_CONF); an /etc/slurm/slurm.conf that this script
# did not write is never replaced. A missing /etc/munge/munge.key is created.
set -euo pipefail

DIR=${PP_SLURM_DIR:-/tmp/pp-slurm}
HOST=$(hostname -s)
CPUS=$(nproc)
MEM=$(free -m | awk '/^Mem:/ {print $2}')

for tool in slurmctld slurmd munged sinfo; do
    command -v "$tool" >/dev/null || { echo "start_local_cluster: $tool not found (apt-get install -y slurm-wlm munge)" >&2; exit 3; }
done
[ "$(id -u)" -eq 0 ] || { echo "start_local_cluster: run as root (slurmd starts jobs as their user)" >&2; exit 3; }

mkdir -p "$DIR"/state "$DIR"/spool "$DIR"/munge
chmod 755 "$DIR"

# munge: the key of the slurm-wlm/munge packages, or a new one
if [ ! -s /etc/munge/munge.key ]; then
    mkdir -p /etc/munge
    dd if=/dev/urandom bs=1 count=1024 of=/etc/munge/munge.key status=none
    chown munge:munge /etc/munge/munge.key 2>/dev/null || true
    chmod 400 /etc/munge/munge.key
fi
mkdir -p /run/munge /var/log/munge /var/lib/munge
chown munge:munge /run/munge /var/log/munge /var/lib/munge 2>/dev/null || true
if ! munge -n >/dev/null 2>&1; then   # no munged answering (a defunct one does not count)
    if id munge >/dev/null 2>&1; then
        su -s /bin/sh munge -c "munged" || munged --force
    else
        munged --force
    fi
    touch "$DIR/munged.ours"
fi
for _ in $(seq 50); do munge -n >/dev/null 2>&1 && break; sleep 0.1; done
munge -n | unmunge >/dev/null || { echo "start_local_cluster: munge does not answer" >&2; exit 4; }

MARK="# single-node cluster of scripts/slurm/start_local_cluster.sh"
ETC=/etc/slurm/slurm.conf
if [ -e "$ETC" ] && ! head -1 "$ETC" | grep -qF "$MARK"; then
    echo "start_local_cluster: $ETC exists and was not written by this script; not replacing it" >&2
    exit 3
fi
cat > "$DIR/slurm.conf" <<CONF
$MARK ($DIR, $(date -u +%FT%TZ))
ClusterName=pplocal
SlurmctldHost=$HOST(127.0.0.1)
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
CredType=cred/munge
SlurmctldPort=6817
SlurmdPort=6818
StateSaveLocation=$DIR/state
SlurmdSpoolDir=$DIR/spool
SlurmctldPidFile=$DIR/slurmctld.pid
SlurmdPidFile=$DIR/slurmd.pid
SlurmctldLogFile=$DIR/slurmctld.log
SlurmdLogFile=$DIR/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
MpiDefault=none
SchedulerType=sched/backfill
SelectType=select/cons_tres
SelectTypeParameters=CR_Core_Memory
ReturnToService=2
JobAcctGatherType=jobacct_gather/linux
AccountingStorageType=accounting_storage/none
JobCompType=jobcomp/none
MinJobAge=600
KillWait=5
InactiveLimit=0
SlurmctldTimeout=30
SlurmdTimeout=30
NodeName=$HOST NodeAddr=127.0.0.1 CPUs=$CPUS RealMemory=$MEM State=UNKNOWN
PartitionName=local Nodes=$HOST Default=YES MaxTime=INFINITE State=UP
CONF
mkdir -p /etc/slurm
cp "$DIR/slurm.conf" "$ETC"
export SLURM_CONF=$ETC

if [ -f "$DIR/slurmctld.pid" ] && kill -0 "$(cat "$DIR/slurmctld.pid")" 2>/dev/null; then
    echo "start_local_cluster: slurmctld already running (pid $(cat "$DIR/slurmctld.pid"))"
else
    slurmctld -c -f "$SLURM_CONF"      # -c: clean start, no saved jobs
fi
if [ -f "$DIR/slurmd.pid" ] && kill -0 "$(cat "$DIR/slurmd.pid")" 2>/dev/null; then
    echo "start_local_cluster: slurmd already running (pid $(cat "$DIR/slurmd.pid"))"
else
    slurmd -f "$SLURM_CONF"
fi

# wait until the node is idle (ReturnToService=2 brings it up once slurmd registers)
for _ in $(seq 60); do
    state=$(sinfo -h -N -o '%T' 2>/dev/null | head -1 || true)
    case "$state" in
        idle*|mixed*|allocated*) break ;;
        down*|drain*) scontrol update NodeName="$HOST" State=RESUME >/dev/null 2>&1 || true ;;
    esac
    sleep 0.5
done
state=$(sinfo -h -N -o '%T' 2>/dev/null | head -1 || true)
case "$state" in
    idle*|mixed*|allocated*) ;;
    *) echo "start_local_cluster: node $HOST is '${state:-unknown}' (see $DIR/slurmctld.log, $DIR/slurmd.log)" >&2; exit 5 ;;
esac
sinfo
