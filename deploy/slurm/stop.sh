#!/usr/bin/env bash
# Stops the cluster start.sh started: cancels its jobs, then ends exactly the PIDs it recorded,
# newest first, with SIGTERM and after 20 s SIGKILL (a slurmd that lost slurmctld ignores TERM).
set -uo pipefail
run="${CRUSH_SLURM_RUN:-/tmp/crush-slurm}"
[ -f "$run/pids" ] || { echo "deploy/slurm/stop.sh: nothing recorded in $run/pids"; exit 0; }
export SLURM_CONF="$run/etc/slurm.conf"
timeout 10 scancel --state=PENDING,RUNNING --user="$(id -un)" 2>/dev/null || true
for _ in $(seq 1 50); do
  [ -z "$(timeout 5 squeue -h -t R,CG 2>/dev/null)" ] && break
  sleep 0.2
done
tac "$run/pids" | while read -r name pid; do
  kill -0 "$pid" 2>/dev/null || { echo "deploy/slurm/stop.sh: $name ($pid) had exited"; continue; }
  kill -TERM "$pid"
  for _ in $(seq 1 200); do kill -0 "$pid" 2>/dev/null || break; sleep 0.1; done
  if kill -0 "$pid" 2>/dev/null; then
    echo "deploy/slurm/stop.sh: $name ($pid) ignored SIGTERM; SIGKILL"
    kill -KILL "$pid"
  fi
  echo "deploy/slurm/stop.sh: stopped $name ($pid)"
done
rm -f "$run/pids"
