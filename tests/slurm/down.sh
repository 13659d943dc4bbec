#!/usr/bin/env bash
# Stops what tests/slurm/up.sh started (slurmd, slurmctld, and the munged it started) and
# removes its state directory. Leaves nothing running.
STATE=${MDB_SLURM_DIR:-/tmp/mdb-slurm}
for d in slurmd slurmctld; do
  if [ -f "$STATE/$d.pid" ]; then kill "$(cat "$STATE/$d.pid")" 2>/dev/null || true; fi
done
for _ in $(seq 20); do
  pgrep -x slurmd >/dev/null || pgrep -x slurmctld >/dev/null || break
  sleep 0.5
done
pkill -x slurmd 2>/dev/null; pkill -x slurmctld 2>/dev/null; pkill -x slurmstepd 2>/dev/null
if [ -f "$STATE/munged-ours" ]; then
  pkill -x munged 2>/dev/null
  for _ in $(seq 20); do pgrep -x munged >/dev/null || break; sleep 0.25; done
fi
rm -rf "$STATE"
exit 0
