#!/usr/bin/env bash
# Proof outside CI: PPO (RL Zoo presets) on LunarLander-v3 (1M steps, target mean return >= 200)
# and BipedalWalker-v3 (5M steps, target >= 250), one run per task and seed, LunarLander first;
# then a PNG learning curve per task into docs/results/. Figures go to docs/RESULTS.md by hand.
#
# usage: scripts/results/ppo_standard.sh                 (foreground)
#        nohup scripts/results/ppo_standard.sh > out/results/ppo_standard.log 2>&1 &
# settings (environment variables):
#   SEEDS="0"                                   seeds, space-separated
#   TASKS="LunarLander-v3 BipedalWalker-v3"     tasks, in order
#   PRESET=zoo                                  runner preset (zoo | thesis)
#   EVAL_EPISODES=20                            deterministic evaluation episodes at the end
# Each run writes out/results/ppo_standard/<task>-<preset>-seed<S>/{command.txt,train.log,metrics/,summary.json,checkpoint/}
# (metrics/: metrics.csv and a TensorBoard events file, names in docs/spec.md) and copies
# metrics.csv and summary.json to docs/results/ppo_standard/<task>-<preset>-seed<S>/.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/../.."
seeds="${SEEDS:-0}"
tasks="${TASKS:-LunarLander-v3 BipedalWalker-v3}"
preset="${PRESET:-zoo}"
eval_episodes="${EVAL_EPISODES:-20}"
cargo build --release -q -p devvfs-learner --bin devvfs-train-ppo --bin devvfs-plot-curve
root=out/results/ppo_standard
mkdir -p "$root" docs/results
declare -A steps=([LunarLander-v3]=1000000 [BipedalWalker-v3]=5000000)
declare -A target=([LunarLander-v3]=200 [BipedalWalker-v3]=250)
for task in $tasks; do
  for seed in $seeds; do
    dir="$root/$task-$preset-seed$seed"
    mkdir -p "$dir"
    echo "[ppo_standard] $(date -u +%FT%TZ) $task preset $preset seed $seed -> $dir" >&2
    cmd=(target/release/devvfs-train-ppo --env "$task" --preset "$preset" --steps "${steps[$task]:-1000000}"
         --seed "$seed" --out "$dir" --eval-episodes "$eval_episodes")
    echo "${cmd[*]}" > "$dir/command.txt"
    "${cmd[@]}" 2>&1 | tee "$dir/train.log"
    # The small records go beside the pictures (out/ is not committed).
    mkdir -p "docs/results/ppo_standard/$(basename "$dir")"
    cp "$dir/metrics/metrics.csv" "$dir/summary.json" "docs/results/ppo_standard/$(basename "$dir")/"
  done
  # Every seed run so far for this task and preset (sorted: seed0, seed1, ...), one line each.
  target/release/devvfs-plot-curve --out "docs/results/ppo_${task}_${preset}.png" --target "${target[$task]:-0}" \
    "$root/$task-$preset"-seed*/metrics/metrics.csv
done
# One line per run: task, seed, steps, wall time, first step where the training mean reached the
# target, last-100 training mean, evaluation mean +- std.
python3 - "$root" <<'PY'
import csv, json, pathlib, sys
targets = {"LunarLander-v3": 200, "BipedalWalker-v3": 250}
print("| task | preset | seed | steps | train wall s | training mean first >= target at step | train mean return (last 100) | eval episodes | eval mean +- std |")
print("|---|---|---|---|---|---|---|---|---|")
for p in sorted(pathlib.Path(sys.argv[1]).glob("*/summary.json")):
    s = json.loads(p.read_text())
    t = targets.get(s["env"])
    first = "-"
    with open(p.parent / "metrics" / "metrics.csv") as f:
        for row in csv.DictReader(f):
            ret = row.get("charts/episodic_return")
            if t is not None and ret and float(ret) >= t:
                first = row["step"]
                break
    print(f"| {s['env']} | {s['preset']} | {s['seed']} | {s['steps']} | {s['train_wall_s']:.0f} | {first} | "
          f"{s['train_mean_return_last_100']:.1f} | {s['eval_episodes']} | {s['eval_mean']:.1f} +- {s['eval_std']:.1f} |")
PY
