#!/usr/bin/env bash
# The whole test suite: installs what it needs (scripts/setup.sh), then every crate's tests in
# release mode (the same artifacts the main job and the benchmarks use), including the fidelity
# tests that run Gymnasium itself from .venv.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
./scripts/setup.sh
# Every platform's crates, not only this one's: tests/tests/layering.rs reads the whole resolved
# graph with `cargo metadata --offline`, which a fresh machine's cache cannot answer otherwise.
cargo fetch --locked
cargo test --release --workspace --locked --no-fail-fast "$@"
