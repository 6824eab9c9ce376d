#!/usr/bin/env bash
# The main job. For now: random-policy rollouts on every environment, printing steps/s and
# writing one picture per environment into out/demo/ (later: `orchestrator submit`).
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
./scripts/setup.sh
cargo run --release -p devvfs-actor --bin devvfs-demo -- --out out/demo "$@"
