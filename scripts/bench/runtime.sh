#!/usr/bin/env bash
# Runtime benchmarks (issue 4), in one run: end-to-end PPO steps/s over the in-process, iceoryx2
# and gRPC carriers with 1 and 2 actors, weight broadcast of the Humanoid skill net, gRPC
# trajectory MB/s (devvfs-bench-runtime), then Stable-Baselines3's PPO on the same LunarLander
# configuration (scripts/bench/sb3_ppo.py) in its own virtual environment .venv-sb3, installed
# here from PyPI on first use (about 5 GB with torch; not part of CI).
#
# usage: scripts/bench/runtime.sh [--steps N --broadcasts K --pushes K]   (arguments go to the
#        Rust binary; SB3_STEPS=N sets SB3's training steps, default 32768)
set -euo pipefail
cd "$(dirname "$0")/../.."
./scripts/setup.sh
if [ ! -f .venv-sb3/.installed ] || ! cmp -s scripts/bench/requirements-sb3.txt .venv-sb3/.installed; then
  python3 -m venv .venv-sb3
  .venv-sb3/bin/pip install -q -r scripts/bench/requirements-sb3.txt
  cp scripts/bench/requirements-sb3.txt .venv-sb3/.installed
fi
cargo build --release --locked -p devvfs-learner --bin devvfs-bench-runtime
target/release/devvfs-bench-runtime "$@"
.venv-sb3/bin/python scripts/bench/sb3_ppo.py "${SB3_STEPS:-32768}"
