#!/usr/bin/env bash
# The main job: `orchestrator submit configs/cartpole-vfs.yaml`, a small VFS curriculum (two
# CartPole PPO skills over the distributed runtime, a DDQN selector over their value
# functions, a flat-PPO baseline) that finishes in a few minutes on 2 cores, leaving the job
# folder out/jobs/cartpole-vfs/ (resolved spec, plan, per run: checkpoints, metrics.csv and a
# TensorBoard events file, logs, an MCAP evaluation recording); then `orchestrator replay` of
# one recording (re-simulated and checked, filmstrip and plots in out/jobs/cartpole-vfs/replay/).
# Submitting again resumes: finished runs are skipped. Extra arguments go to `submit`
# (e.g. --dry-run).
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
./scripts/setup.sh
cargo build --release --locked --bins
target/release/orchestrator submit configs/cartpole-vfs.yaml "$@"
for arg in "$@"; do [ "$arg" = "--dry-run" ] && exit 0; done
recording=$(ls out/jobs/cartpole-vfs/runs/skill/balance/seed-1/recordings/*.mcap | head -1)
target/release/orchestrator replay "$recording" --out out/jobs/cartpole-vfs/replay
