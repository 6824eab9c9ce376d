#!/usr/bin/env bash
# Environment benchmark for docs/BENCHMARKS.md: devvfs (single, batched, engine alone) beside
# Gymnasium 1.4.0 and EnvPool 1.2.5, all pinned to the same core, in one run.
# EnvPool goes into its own virtual environment (.venv-bench), never into CI's.
# usage: scripts/bench/envs.sh [SECONDS] [CORE]      (prints a markdown table; raw JSON in out/bench/)
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/../.."
seconds="${1:-3}"; core="${2:-1}"
./scripts/setup.sh
if [ ! -x .venv-bench/bin/python ] || ! .venv-bench/bin/python -c 'import envpool' 2>/dev/null; then
  python3 -m venv .venv-bench
  .venv-bench/bin/pip install -q --disable-pip-version-check envpool==1.2.5 gymnasium==1.4.0 box2d==2.3.10 pygame==2.6.1
fi
cargo build --release -q -p devvfs-envs --bin devvfs-bench-envs
mkdir -p out/bench
raw=out/bench/envs.jsonl
: > "$raw"
ids=(CartPole-v1 LunarLander-v3 LunarLanderContinuous-v3 BipedalWalker-v3 Humanoid-v4 Humanoid-v5)
echo "[bench] devvfs" >&2
taskset -c "$core" target/release/devvfs-bench-envs --seconds "$seconds" "${ids[@]}" | tee -a "$raw" >&2
echo "[bench] Gymnasium" >&2
taskset -c "$core" .venv/bin/python scripts/bench/python_envs.py gymnasium "$seconds" "${ids[@]}" | tee -a "$raw" >&2
echo "[bench] EnvPool" >&2
taskset -c "$core" .venv-bench/bin/python scripts/bench/python_envs.py envpool "$seconds" "${ids[@]}" | tee -a "$raw" >&2
python3 scripts/bench/envs_table.py "$raw"
