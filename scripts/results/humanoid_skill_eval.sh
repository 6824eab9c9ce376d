#!/bin/bash
# Deterministic evaluation episodes of a Humanoid postural skill from its task's own start
# distribution (the task's defaults: no bridge starts), each recorded with devvfs-replay, and per
# episode the joint error (the 12 relevant values' distance to the target) and torso height at
# steps 18, 37, 75, 150 (T_option) and 300, the lowest error with its step, and the terminal joint
# velocity (L1 of the 17 hinge velocities) at step 150 and at the end.
#   scripts/results/humanoid_skill_eval.sh CHECKPOINT_DIR ENV_ID [EPISODES]   (seeds 1000000, 1000001, ...)
# Needs target/release/devvfs-replay and .venv (./scripts/setup.sh); recordings go to $TMPDIR.
set -euo pipefail
ck=$1; env_id=$2; n=${3:-5}
root=$(cd "$(dirname "$0")/../.." && pwd)
export LD_LIBRARY_PATH="$root/.deps/mujoco/lib${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}"
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
for k in $(seq 0 $((n - 1))); do
  "$root/target/release/devvfs-replay" record --checkpoint "$ck" --env "$env_id" --seed $((1000000 + k)) --out "$tmp/ep$k.mcap" > /dev/null
done
"$root/.venv/bin/python" - "$tmp" "$n" <<'PY'
import json, sys
from mcap.reader import make_reader
tmp, n = sys.argv[1], int(sys.argv[2])
marks = [18, 37, 75, 150, 300]
for k in range(n):
    with open(f"{tmp}/ep{k}.mcap", "rb") as f:
        steps = [json.loads(m.data) for _, _, m in make_reader(f).iter_messages(topics=["/episode/step"])]
    err = [s["info"]["joint_error"] for s in steps]
    z = [s["info"]["torso_height"] for s in steps]
    vel = [s["info"]["joint_velocity_l1"] for s in steps]
    at = lambda v: " ".join(f"{v[t - 1]:.2f}" for t in marks if t <= len(v))
    best = min(range(len(err)), key=err.__getitem__)
    print(f"seed {1000000 + k}: joint error at {marks}: {at(err)}; lowest {err[best]:.2f} at step {best + 1}; torso (m): {at(z)}; joint velocity (L1) at 150 / the end: {vel[min(150, len(vel)) - 1]:.2f} / {vel[-1]:.2f}")
PY
