# A small VFS curriculum on CartPole-v1, built only from what exists, that finishes in a few
# minutes on 2 cores (the CI job, and the README's main command):
#   two PPO skills (RL Zoo preset; one far-sighted, one myopic), then a DDQN selector whose
#   observation is the two skills' values, then a flat-PPO baseline for comparison.
# Check it without running anything:  orchestrator submit configs/cartpole-vfs.yaml --dry-run
# Schema: docs/spec.md.
name: cartpole-vfs
description: two CartPole skills, a DDQN selector over their value functions, a flat PPO baseline
output: out/jobs            # the job folder is out/jobs/cartpole-vfs
seeds: [1]

resources:                  # defaults for every run
  actors: 1
  cores: 1
launcher:
  kind: local
  max_cores: 2

tasks:
  cartpole:
    env: CartPole-v1

skills:
  balance:                  # RL Zoo's tuned CartPole PPO (8 envs, [64, 64] tanh)
    task: cartpole
    preset: zoo
    steps: 40000
  balance_myopic:           # the same with a short horizon: a different value function
    task: cartpole
    preset: zoo
    steps: 40000
    ppo:
      gamma: 0.9

selectors:
  vfs:
    task: cartpole
    skills: [balance, balance_myopic]
    algorithm: ddqn         # Table C.3 (the CartPole task has no table; LunarLander's is used)
    t_option: 25
    steps: 1500             # decisions: 1500 options of up to 25 CartPole steps
    ddqn:
      learning_starts: 100

baselines:
  flat_ppo:
    kind: ppo
    task: cartpole
    preset: zoo
    steps: 40000
