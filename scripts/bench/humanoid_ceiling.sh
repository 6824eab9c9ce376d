#!/usr/bin/env bash
# Issue 12, item 7: a Humanoid skill's speed limit on this machine, in one run on core 0:
# numpy/OpenBLAS SGEMM (one thread) on the first layer's shape, then
# `devvfs-bench-learning-core humanoid-ceiling` (environment alone, acting, the update's
# sustained GFLOP/s beside burn's matmul of the same shape, the ceiling at either rate, and the
# measured one-thread training loop). Stop other work on the machine first.
# usage: scripts/bench/humanoid_ceiling.sh [REPS]   (rollout+update repetitions, default 8)
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/../.."
./scripts/setup.sh > /dev/null
cargo build --release -q -p devvfs-learner --bin devvfs-bench-learning-core
export LD_LIBRARY_PATH="$PWD/.deps/mujoco/lib${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}"
gflops=$(OPENBLAS_NUM_THREADS=1 OMP_NUM_THREADS=1 taskset -c 0 .venv/bin/python - << 'PY'
import time, numpy as np
a = np.random.rand(64, 376).astype(np.float32); b = np.random.rand(376, 256).astype(np.float32)
for _ in range(200): a @ b
n = 5000; t = time.perf_counter()
for _ in range(n): a @ b
print(f"{2 * 64 * 376 * 256 * n / (time.perf_counter() - t) / 1e9:.1f}")
PY
)
echo "numpy/OpenBLAS SGEMM 64x376 @ 376x256, one thread: $gflops GFLOP/s"
taskset -c 0 target/release/devvfs-bench-learning-core humanoid-ceiling --lunar-reps "${1:-8}" --peak-gflops "$gflops"
