#!/usr/bin/env bash
# Proof outside CI for issue 11, item 1: PPO with observation and reward normalisation (the RL
# Zoo Pendulum-v1 preset) trained by the distributed learner (2 actor processes x 2 envs, over
# iceoryx2 on this host) and by the in-process trainer (4 envs), same budget, per seed; prints one
# table row per run: mean training return of the last 100 episodes and wall time.
#
# usage: SEEDS="1 2 3" STEPS=400000 scripts/results/pendulum_norm.sh
# Each run writes out/results/pendulum_norm/{dist,inproc}-seed<S>/.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/../.."
seeds="${SEEDS:-1 2 3}"
steps="${STEPS:-400000}"
cargo build --release -q -p devvfs-learner -p devvfs-actor --bins
root=out/results/pendulum_norm
mkdir -p "$root"
for seed in $seeds; do
  d="$root/dist-seed$seed"; rm -rf "$d"; mkdir -p "$d"
  t0=$(date +%s.%N)
  target/release/learner --env Pendulum-v1 --preset zoo --seed "$seed" --steps "$steps" --out "$d" \
      --listen 127.0.0.1:0 --min-actors 2 --checkpoint-every 1000 --run-json '{"num_envs": 2}' > "$d/learner.log" 2>&1 &
  lp=$!
  for _ in $(seq 100); do [ -s "$d/learner.addr" ] && break; sleep 0.1; done
  for i in 0 1; do target/release/actor --learner "http://$(cat "$d/learner.addr")" > "$d/actor-$i.log" 2>&1 & done
  wait "$lp"; wait
  t1=$(date +%s.%N)
  mean=$(tail -n 1 "$d/progress.jsonl" | python3 -c 'import json,sys; print(round(json.load(sys.stdin)["mean_return"], 1))')
  echo "dist   seed $seed: mean return (last 100) $mean, wall $(python3 -c "print(round($t1-$t0,1))") s"
  i="$root/inproc-seed$seed"; rm -rf "$i"
  t0=$(date +%s.%N)
  target/release/devvfs-train-ppo --env Pendulum-v1 --preset zoo --seed "$seed" --steps "$steps" --out "$i" --eval-episodes 0 > "$i.log" 2>&1
  t1=$(date +%s.%N)
  mean=$(python3 -c 'import json,sys; s=json.load(open(sys.argv[1])); print(round(s["train_mean_return_last_100"], 1))' "$i/summary.json")
  echo "inproc seed $seed: mean return (last 100) $mean, wall $(python3 -c "print(round($t1-$t0,1))") s"
done
