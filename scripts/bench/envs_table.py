"""Turns out/bench/envs.jsonl (from scripts/bench/envs.sh) into the markdown table of docs/BENCHMARKS.md."""
import json
import sys

rows = [json.loads(line) for line in open(sys.argv[1]) if line.strip()]
by = {}
for r in rows:
    by.setdefault(r["env_id"], {})[(r["impl"], r["mode"])] = r["steps_per_s"]

print("| environment | devvfs single | devvfs batched (64) | engine alone | devvfs / engine | Gymnasium | EnvPool (16 envs, 1 thread) | devvfs / Gymnasium | devvfs / EnvPool |")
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
    print(f"| {env_id} | {f(single)} | {f(batch)} | {f(engine)} | {ratio(single, engine)} | {f(gym)} | {f(pool)} | {ratio(best, gym)} | {ratio(best, pool)} |")
