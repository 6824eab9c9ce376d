#!/usr/bin/env bash
# The main job: the thesis's first experiment (chapter 5) for one seed at its budget. Submits
# configs/lunarlander-devvfs.yaml's seed-1 part for the README (`--seeds 1 --only ddqn_t75`:
# the three LunarLander skills and one DDQN selector at T_option 75, chained through the DAG,
# each run evaluated on 5 recorded episodes), with the orchestrator's progress lines (one per
# run, one for the job; redrawn in place on a terminal), then writes its report:
# out/jobs/lunarlander-devvfs/report/REPORT.md (Tables 5.1, 5.2 beside the thesis's numbers)
# and the figures' PNGs. Submitting again resumes: finished runs are skipped. Extra arguments go
# to `submit` (e.g. --dry-run). The quick CI job is configs/cartpole-vfs.yaml.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
./scripts/setup.sh
cargo build --release --locked --bins
job=out/jobs/lunarlander-devvfs
status=0
target/release/orchestrator submit configs/lunarlander-devvfs.yaml --seeds 1 --only ddqn_t75 "$@" || status=$?
for arg in "$@"; do [ "$arg" = "--dry-run" ] && exit "$status"; done
# The report says what a failed or cancelled job is missing.
[ -f "$job/plan.json" ] && target/release/orchestrator report "$job"
exit "$status"
