"""Stable-Baselines3 PPO on LunarLander-v3 with the thesis's skill settings (Table C.1: [32, 32]
tanh, 1 env, n_steps 1024, 5 epochs, batch 64, gamma 0.999, lambda 0.98, entropy 1e-4,
grad norm 1.0; SB3 has one learning rate: the actor's 3e-4), one torch thread: whole-training
env steps per second, the figure devvfs-bench-runtime's end-to-end rows are compared with.

usage: .venv-sb3/bin/python scripts/bench/sb3_ppo.py [STEPS]   (prints one JSON line)
"""
import json
import sys
import time

import gymnasium as gym
import torch
from stable_baselines3 import PPO

steps = int(sys.argv[1]) if len(sys.argv) > 1 else 32768
torch.set_num_threads(1)
env = gym.make("LunarLander-v3")
model = PPO(
    "MlpPolicy",
    env,
    n_steps=1024,
    batch_size=64,
    n_epochs=5,
    gamma=0.999,
    gae_lambda=0.98,
    ent_coef=1e-4,
    learning_rate=3e-4,
    max_grad_norm=1.0,
    clip_range=0.2,
    policy_kwargs=dict(net_arch=[32, 32], activation_fn=torch.nn.Tanh),
    seed=1,
    device="cpu",
    verbose=0,
)
t0 = time.perf_counter()
model.learn(total_timesteps=steps)
wall = time.perf_counter() - t0
print(json.dumps({"bench": "sb3_ppo", "env": "LunarLander-v3", "steps": steps, "wall_s": round(wall, 3), "steps_per_s": round(steps / wall, 1)}))
