#!/usr/bin/env bash
# Scale figures (issue 11, item 7): env steps/s of PPO training with 1, 2, 4, 8 actor processes,
# each in its own network namespace (a veth pair into a bridge, as tests/tests/multi_host.rs),
# talking gRPC with token auth to one learner bound on the bridge (--no-shm: separate hosts
# cannot share memory). Needs root and iproute2. Per task and actor count it trains UPDATES
# synchronous PPO updates (1 env per actor) and reports the steady rate: steps between the
# first and the last update over the wall time between them (start-up excluded).
#
# usage: scripts/bench/scale.sh                 (prints a Markdown table)
# settings: ACTORS="1 2 4 8"  UPDATES=12
#   TASKS="LunarLanderHard-Takeoff-v0:C.1:1024 Humanoid-KneelToLunge-v0:E.1:1024"  (env:preset:rollout)
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/../.."
actors_list="${ACTORS:-1 2 4 8}"
updates="${UPDATES:-12}"
tasks="${TASKS:-LunarLanderHard-Takeoff-v0:C.1:1024 Humanoid-KneelToLunge-v0:E.1:1024}"
[ "$(id -u)" = 0 ] || { echo "scale.sh: needs root (network namespaces)" >&2; exit 2; }
command -v ip > /dev/null || { echo "scale.sh: needs iproute2 (ip)" >&2; exit 2; }
export LD_LIBRARY_PATH="$PWD/.deps/mujoco/lib${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}"
cargo build --release -q -p devvfs-learner -p devvfs-actor --bins
root=out/bench/scale
mkdir -p "$root"
tag="dvs$$"
prefix="10.214.$(( $$ % 250 + 1 ))"
max=0; for n in $actors_list; do [ "$n" -gt "$max" ] && max=$n; done
cleanup() {
  for i in $(seq 0 $((max - 1))); do ip netns del "${tag}n$i" 2> /dev/null || true; ip link del "${tag}v$i" 2> /dev/null || true; done
  ip link del "${tag}br" 2> /dev/null || true
}
trap cleanup EXIT
ip link add "${tag}br" type bridge
ip addr add "$prefix.1/24" dev "${tag}br"
ip link set "${tag}br" up
for i in $(seq 0 $((max - 1))); do
  ip netns add "${tag}n$i"
  ip link add "${tag}v$i" type veth peer name "${tag}p$i"
  ip link set "${tag}v$i" master "${tag}br"; ip link set "${tag}v$i" up
  ip link set "${tag}p$i" netns "${tag}n$i"
  ip -n "${tag}n$i" addr add "$prefix.$((10 + i))/24" dev "${tag}p$i"
  ip -n "${tag}n$i" link set "${tag}p$i" up; ip -n "${tag}n$i" link set lo up
done
head -c 32 /dev/urandom | od -An -tx1 | tr -d ' \n' > "$root/token"
echo "| task (preset) | actors | updates | env steps/s | per actor |"
echo "|---|---|---|---|---|"
for t in $tasks; do
  IFS=: read -r env preset rollout <<< "$t"
  for n in $actors_list; do
    d="$root/$env-a$n"; rm -rf "$d"; mkdir -p "$d"
    steps=$((n * rollout * updates))
    target/release/learner --env "$env" --preset "$preset" --seed 1 --steps "$steps" --out "$d" --listen "$prefix.1:0" \
      --no-shm --token-file "$root/token" --min-actors "$n" --checkpoint-every 100000 \
      --run-json '{"num_envs": 1, "normalize_obs": true, "normalize_reward": true}' > "$d/learner.log" 2>&1 &
    lp=$!
    for _ in $(seq 200); do [ -s "$d/learner.addr" ] && break; sleep 0.1; done
    for i in $(seq 0 $((n - 1))); do
      ip netns exec "${tag}n$i" target/release/actor --learner "http://$(cat "$d/learner.addr")" --token-file "$root/token" --name "host$i" > "$d/actor-$i.log" 2>&1 &
    done
    wait "$lp"; wait
    python3 - "$d/progress.jsonl" "$env ($preset)" "$n" << 'PY'
import json, sys
lines = [json.loads(l) for l in open(sys.argv[1])]
a, b = lines[0], lines[-1]
rate = (b["steps"] - a["steps"]) / (b["wall_s"] - a["wall_s"])
print(f"| {sys.argv[2]} | {sys.argv[3]} | {len(lines)} | {rate:,.0f} | {rate / int(sys.argv[3]):,.0f} |")
PY
  done
done
