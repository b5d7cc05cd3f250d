#!/usr/bin/env bash
# Starts a private one-node Slurm on loopback for crush: munged, slurmctld and slurmd, each in
# the foreground of its own background process, their PIDs in $CRUSH_SLURM_RUN/pids.
#   sudo deploy/slurm/start.sh && export SLURM_CONF=$CRUSH_SLURM_RUN/etc/slurm.conf
#   ... sbatch, squeue, crushd serve --executor slurm ...
#   sudo deploy/slurm/stop.sh
# Needs root and Debian 12's slurm-wlm and munge (deploy/bootstrap.sh installs them).
# CRUSH_SLURM_RUN: the run directory (default /tmp/crush-slurm), emptied first.
# Exit status: 0 the node is idle; 1 a daemon did not come up (its log is named).
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
run="${CRUSH_SLURM_RUN:-/tmp/crush-slurm}"

say() { echo "deploy/slurm/start.sh: $*"; }
fail() { say "$*" >&2; exit 1; }

[ "$(id -u)" = 0 ] || fail "must run as root (slurmd starts jobs as their users)"
for tool in munged munge slurmctld slurmd sinfo; do
  command -v "$tool" >/dev/null || [ -x "/usr/sbin/$tool" ] ||
    fail "$tool is not installed (apt-get install slurm-wlm munge)"
done
[ -e "$run/pids" ] && fail "$run/pids exists: a cluster runs there; stop it with stop.sh first"
rm -rf "$run"
mkdir -p "$run"/{etc,state,spool,run,log,munge,jobs}
chown munge:munge "$run/munge"
touch "$run/pids"

cpus=$(nproc)
memory=$(( $(awk '/MemTotal/ {print $2}' /proc/meminfo) / 1024 / 2 ))  # MiB: half the machine
sed -e "s#@RUN@#$run#g" -e "s#@CPUS@#$cpus#g" -e "s#@MEMORY@#$memory#g" \
  "$here/slurm.conf.in" > "$run/etc/slurm.conf"
export SLURM_CONF="$run/etc/slurm.conf"

# Waits up to $1 s for the command after $2 to succeed; gives up early when a started daemon
# has exited (a daemon that died does not come back).
await() {
  local deadline=$(( $(date +%s) + $1 )) what=$2
  shift 2
  while [ "$(date +%s)" -le "$deadline" ]; do
    timeout 5 "$@" >/dev/null 2>&1 && return 0
    while read -r name pid; do
      kill -0 "$pid" 2>/dev/null || fail "$name (pid $pid) exited while waiting for $what; see $run/log"
    done < "$run/pids"
    sleep 0.1
  done
  fail "no $what after $1 s; see $run/log"
}

socket="$run/munge/munge.socket.2"
setpriv --reuid=munge --regid=munge --init-groups /usr/sbin/munged --foreground \
  --socket="$socket" --pid-file="$run/munge/munged.pid" --log-file="$run/log/munged.log" \
  --seed-file="$run/munge/munged.seed" > "$run/log/munged.out" 2>&1 &
echo "munged $!" >> "$run/pids"
await 10 "munge socket" test -S "$socket"
munge -n -S "$socket" | unmunge -S "$socket" > /dev/null || fail "munge cannot encode and decode"

/usr/sbin/slurmctld -D -c -f "$SLURM_CONF" > "$run/log/slurmctld.out" 2>&1 &
echo "slurmctld $!" >> "$run/pids"
/usr/sbin/slurmd -D -N localhost -f "$SLURM_CONF" > "$run/log/slurmd.out" 2>&1 &
echo "slurmd $!" >> "$run/pids"
await 60 "idle node" bash -c '[ "$(sinfo -h -n localhost -o %T)" = idle ]'
say "node localhost idle with $cpus CPUs; export SLURM_CONF=$SLURM_CONF"
