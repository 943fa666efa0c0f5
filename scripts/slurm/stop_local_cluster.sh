#!/usr/bin/env bash
# Stop the single-node cluster of start_local_cluster.sh: cancel its jobs, stop slurmd and
# slurmctld by their pid files, the munged that the start script began (by its pid file),
# and remove the /etc/slurm/slurm.conf it installed.
# Leaves $PP_SLURM_DIR (logs) unless --purge is given.
set -uo pipefail

DIR=${PP_SLURM_DIR:-/tmp/pp-slurm}
ETC=/etc/slurm/slurm.conf
MARK="# single-node cluster of scripts/slurm/start_local_cluster.sh"

if [ -f "$DIR/slurm.conf" ]; then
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
if [ -f "$DIR/munged.ours" ]; then   # only a munged that start_local_cluster.sh started
    stop_pid munged /run/munge/munged.pid
    rm -f "$DIR/munged.ours"
fi
if [ -f "$ETC" ] && head -1 "$ETC" | grep -qF "$MARK ($DIR,"; then
    rm -f "$ETC"
fi
if [ "${1:-}" = "--purge" ]; then
    rm -rf "$DIR"
fi
exit 0
