#!/usr/bin/env bash
# The whole test suite: installs what it needs (scripts/setup.sh), then every crate's tests in
# release mode (the same artifacts the main job and the benchmarks use), including the fidelity
# tests that run Gymnasium itself from .venv.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
./scripts/setup.sh
cargo test --release --workspace --locked --no-fail-fast "$@"
