#!/usr/bin/env bash
# Stop the single-node cluster of start_local_cluster.sh: cancel its jobs, stop slurmd and
# slurmctld by their pid files, and the munged this script's start began (by its pid).
# Leaves $PP_SLURM_DIR (logs) unless --purge is given.
set -uo pipefail

DIR=${PP_SLURM_DIR:-/tmp/pp-slurm}
export SLURM_CONF=$DIR/slurm.conf

if [ -f "$SLURM_CONF" ]; then
    scancel --user="$(id -un)" >/dev/null 2>&1 || true
fi
stop_pid() {  # stop_pid NAME PIDFILE
    local pidfile=$2 pid
    [ -f "$pidfile" ] || return 0
    pid=$(cat "$pidfile")
    if kill -0 "$pid" 2>/dev/null; then
        kill "$pid"
        for _ in $(seq 50); do kill -0 "$pid" 2>/dev/null || break; sleep 0.1; done
        kill -0 "$pid" 2>/dev/null && kill -9 "$pid"
        echo "stop_local_cluster: stopped $1 (pid $pid)"
    fi
    rm -f "$pidfile"
}
stop_pid slurmd "$DIR/slurmd.pid"
stop_pid slurmctld "$DIR/slurmctld.pid"
stop_pid munged /run/munge/munged.pid
if [ "${1:-}" = "--purge" ]; then
    rm -rf "$DIR"
fi
exit 0
