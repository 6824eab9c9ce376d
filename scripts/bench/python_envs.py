"""Steps per second of Gymnasium's and EnvPool's environments on this core, for
docs/BENCHMARKS.md (run by scripts/bench/envs.sh, which pins everything to one core).

usage: python_envs.py gymnasium|envpool SECONDS ENV_ID...
Prints one JSON line per environment: {"impl", "env_id", "mode", "steps_per_s", "steps"}.
Random actions are drawn up front (uniform within the action space), so only stepping is timed.
"""
import json
import sys
import time
import warnings

import numpy as np

warnings.filterwarnings("ignore")


def gymnasium_rate(env_id, seconds):
    import gymnasium as gym

    env = gym.make(env_id)
    env.action_space.seed(0)
    actions = [env.action_space.sample() for _ in range(4096)]
    env.reset(seed=0)
    steps, t0 = 0, time.perf_counter()
    while True:
        for a in actions:
            _, _, terminated, truncated, _ = env.step(a)
            if terminated or truncated:
                env.reset()
        steps += len(actions)
        elapsed = time.perf_counter() - t0
        if elapsed >= seconds:
            return steps / elapsed, steps


def envpool_rate(env_id, seconds, num_envs=16):
    import envpool

    env = envpool.make(env_id, env_type="gymnasium", num_envs=num_envs, batch_size=num_envs,
                       num_threads=1, thread_affinity_offset=-1, seed=0)
    space = env.action_space
    rng = np.random.default_rng(0)
    if hasattr(space, "n"):
        actions = [rng.integers(0, space.n, size=num_envs) for _ in range(256)]
    else:
        actions = [rng.uniform(space.low, space.high, size=(num_envs,) + space.shape).astype(space.dtype)
                   for _ in range(256)]
    env.reset()
    steps, t0 = 0, time.perf_counter()
    while True:
        for a in actions:
            env.step(a)
        steps += len(actions) * num_envs
        elapsed = time.perf_counter() - t0
        if elapsed >= seconds:
            return steps / elapsed, steps


def main():
    impl, seconds, env_ids = sys.argv[1], float(sys.argv[2]), sys.argv[3:]
    for env_id in env_ids:
        if impl == "gymnasium":
            rate, steps = gymnasium_rate(env_id, seconds)
            mode = "single"
        else:
            rate, steps = envpool_rate(env_id, seconds)
            mode = "16 envs"
        print(json.dumps({"impl": impl, "env_id": env_id, "mode": mode, "steps_per_s": rate, "steps": steps}),
              flush=True)


if __name__ == "__main__":
    main()
