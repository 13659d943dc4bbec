#!/bin/bash
# Does a change keep every lock-step life byte for byte? Runs nine recorded lives (the default,
# the turn, the inclinometer, the paper's mechanism, damage, the long-term memory, the design)
# in-process with the orchestrator of BINDIR and prints one hash per life of its
# iterations.csv and trajectory.csv. Run it with the build before and the build after a change
# (copy target/release/{orchestrator,environment,*-evolver} aside first) and compare the lines.
#
#     tools/same-lives.sh /tmp/before /tmp/lives-before > before.txt
#     tools/same-lives.sh target/release /tmp/lives-after > after.txt && diff before.txt after.txt
set -u
if [ $# -ne 2 ]; then
  echo "usage: $0 BINDIR OUTDIR (BINDIR holds the orchestrator; OUTDIR is replaced)" >&2
  exit 2
fi
bin=$1 out=$2
[ -x "$bin/orchestrator" ] || { echo "$0: no orchestrator in $bin" >&2; exit 2; }
cd "$(dirname "$0")/.." || exit 2
rm -rf "$out" && mkdir -p "$out" || exit 2
lives=(
  "walk1 --seed 1 --iterations 300"
  "walk7 --seed 7 --iterations 120"
  "turn3 --config experiments/turn.toml --seed 3 --iterations 80"
  "tilt2 --config experiments/walk-tilt-mirror-poor.toml --seed 2 --iterations 240"
  "paper4 --config experiments/walk-2002.toml --seed 4 --iterations 80"
  "damage5 --config experiments/damage.toml --seed 5 --iterations 200"
  "memory3 --config experiments/walk-memory.toml --seed 3 --iterations 200"
  "lockL1-2 --config experiments/damage-memory/lock-L1.toml --seed 2 --iterations 240"
  "design6 --config experiments/walk-design.toml --seed 6 --iterations 120"
)
status=0
for life in "${lives[@]}"; do
  set -- $life
  name=$1
  shift
  if "$bin/orchestrator" up --in-process --run-dir "$out/$name" "$@" > "$out/$name.log" 2>&1; then
    echo "$name $(cat "$out/$name/iterations.csv" "$out/$name/trajectory.csv" | sha256sum | cut -c1-16)"
  else
    echo "$name FAILED (see $out/$name.log)"
    status=1
  fi
done
exit $status
