"""Turns out/bench/envs.jsonl (from scripts/bench/envs.sh) into the markdown table of docs/BENCHMARKS.md."""
import json
import sys

rows = [json.loads(line) for line in open(sys.argv[1]) if line.strip()]
by, share = {}, {}
for r in rows:
    by.setdefault(r["env_id"], {})[(r["impl"], r["mode"])] = r["steps_per_s"]
    if "engine_share" in r:
        share[r["env_id"]] = r["engine_share"]

# "env / engine" is measured within one run: the share of a step's time spent inside the engine
# call on the same trajectory (1.0 would mean the environment adds nothing to the engine).
print("| environment | devvfs single | devvfs batched (64) | engine alone | env / engine (same run) | Gymnasium | EnvPool (16 envs, 1 thread) | devvfs / Gymnasium | devvfs / EnvPool |")
print("|---|---|---|---|---|---|---|---|---|")
for env_id, m in by.items():
    single = m.get(("devvfs", "single"))
    batch = m.get(("devvfs", "64 envs"))
    engine = m.get(("devvfs", "engine alone"))
    gym = m.get(("gymnasium", "single"))
    pool = m.get(("envpool", "16 envs"))
    best = max(x for x in (single, batch) if x is not None) if (single or batch) else None
    f = lambda x: f"{x:,.0f}" if x else "-"
    ratio = lambda a, b: f"{a / b:.2f}" if a and b else "-"
    engine_share = f"{share[env_id]:.2f}" if env_id in share else "-"
    print(f"| {env_id} | {f(single)} | {f(batch)} | {f(engine)} | {engine_share} | {f(gym)} | {f(pool)} | {ratio(best, gym)} | {ratio(best, pool)} |")
