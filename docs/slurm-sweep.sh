#!/usr/bin/env bash
# A sweep across a Slurm cluster by hand: one array task per shard, then one job that merges
# them. `orchestrator sweep --slurm 8 --dir runs/sweep-11-30` submits the same two jobs for you;
# this script is for a site that wants its own #SBATCH lines.
#
#   sbatch --array=1-8 docs/slurm-sweep.sh          # 8 shards of seeds 11..30
#   sbatch --dependency=afterok:<array job id> --kill-on-invalid-dep=yes --wrap \
#     './target/release/orchestrator sweep --merge runs/shard-{1..8} --dir runs/sweep-11-30'
#
# Every shard takes the sweep's options (--seeds, --modes, --config, --task, --iterations,
# --cycle) and records them in its shard.json; the merge reads them there, checks that the
# shards are one sweep and that every life is the life it would have run, then writes the
# aggregate (sweep.md, sweep.json, lives.csv, figures) exactly as `sweep` in one go would
# (lock-step lives are deterministic: the same on any node). A merge that fails leaves nothing
# half-copied. A task requeued or resubmitted resumes its lives from their checkpoints.
#
#SBATCH --job-name=mdb-sweep
#SBATCH --cpus-per-task=2
#SBATCH --time=01:00:00
#SBATCH --output=runs/slurm-%A_%a.out
set -euo pipefail
SEEDS=${SEEDS:-11..30}
CONFIG=${CONFIG:-experiments/walk.toml}
# --shard auto: this task's shard from SLURM_ARRAY_TASK_ID, _MIN and _COUNT.
exec ./target/release/orchestrator sweep --seeds "$SEEDS" --config "$CONFIG" \
  --jobs "${SLURM_CPUS_PER_TASK:-2}" --shard auto \
  --dir "runs/shard-${SLURM_ARRAY_TASK_ID}"
