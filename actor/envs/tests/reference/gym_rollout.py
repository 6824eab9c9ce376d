"""Records a Gymnasium 1.4.0 rollout as JSON, for devvfs's fidelity tests to replay.

usage: gym_rollout.py ENV_ID SEED STEPS MODE [KWARGS_JSON]

MODE is "random" (seeded uniform actions, for Box spaces drawn 25% beyond the bounds on each
side so clipping is exercised) or "scripted" (Gymnasium's own heuristic where it has one, a
balancing rule for CartPole, energy pumping for MountainCar, otherwise a fixed sinusoid). Continuous actions are float32, so both sides step the very same
numbers. After an episode ends the rollout resets without a seed (the stream carries on), as a
training loop would. Output on stdout:
  {"env_id", "seed", "records": [{"reset": seed|null, "obs": [...]} |
                                 {"action": a, "obs", "reward", "terminated", "truncated"}]}
"""
import json
import sys
import warnings

import numpy as np

warnings.filterwarnings("ignore")
import gymnasium as gym  # noqa: E402


def scripted_policy(env_id, env):
    base = env.unwrapped
    if env_id.startswith("LunarLander"):
        from gymnasium.envs.box2d.lunar_lander import heuristic

        def act(obs, t):
            a = heuristic(base, obs)
            return np.asarray(a, dtype=np.float32) if base.continuous else int(a)

        return act
    if env_id.startswith("BipedalWalker"):
        from gymnasium.envs.box2d.bipedal_walker import BipedalWalkerHeuristics

        h = BipedalWalkerHeuristics()
        return lambda obs, t: np.asarray(h.step_heuristic(obs), dtype=np.float32)
    if env_id.startswith("MountainCar"):
        # Pump energy: push along the velocity (the car reaches the flag in about 100 steps).
        return lambda obs, t: 2 if obs[1] >= 0 else 0
    if env_id.startswith("CartPole"):
        # A balancing rule: push toward the side the pole falls to (episodes reach the time limit).
        return lambda obs, t: int(obs[2] + 0.3 * obs[3] > 0)
    space = env.action_space
    if isinstance(space, gym.spaces.Discrete):
        return lambda obs, t: t % space.n
    dim = space.shape[0]
    high = space.high.astype(np.float64)
    return lambda obs, t: (high * np.sin(0.05 * t + np.arange(dim))).astype(np.float32)


def random_policy(env, seed):
    space = env.action_space
    rng = np.random.default_rng(10_000 + seed)
    if isinstance(space, gym.spaces.Discrete):
        return lambda obs, t: int(rng.integers(0, space.n))
    low, high = space.low.astype(np.float64), space.high.astype(np.float64)
    span = high - low
    return lambda obs, t: rng.uniform(low - 0.25 * span, high + 0.25 * span).astype(np.float32)


def to_json_action(a):
    return a.tolist() if isinstance(a, np.ndarray) else a


def main():
    env_id, seed, steps, mode = sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), sys.argv[4]
    kwargs = json.loads(sys.argv[5]) if len(sys.argv) > 5 else {}
    env = gym.make(env_id, **kwargs)
    policy = scripted_policy(env_id, env) if mode == "scripted" else random_policy(env, seed)
    obs, _ = env.reset(seed=seed)
    records = [{"reset": seed, "obs": np.asarray(obs, dtype=np.float64).tolist()}]
    for t in range(steps):
        a = policy(obs, t)
        obs, reward, terminated, truncated, _ = env.step(a)
        records.append({
            "action": to_json_action(a),
            "obs": np.asarray(obs, dtype=np.float64).tolist(),
            "reward": float(reward),
            "terminated": bool(terminated),
            "truncated": bool(truncated),
        })
        if terminated or truncated:
            obs, _ = env.reset()
            records.append({"reset": None, "obs": np.asarray(obs, dtype=np.float64).tolist()})
    json.dump({"env_id": env_id, "seed": seed, "records": records}, sys.stdout)


if __name__ == "__main__":
    main()
