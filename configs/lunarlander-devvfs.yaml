# The thesis's LunarLander programme (chapter 5, appendix C) as one job: three PPO skills on the
# hard variant's skill tasks, DDQN and PPO selectors over their value functions at T_option 50,
# 75 and 100 on the selector task, and the flat baselines, for 5 seeds, each run evaluated on 5
# deterministic episodes (sections 5.1.4, 5.2). The skills chain into the selectors through
# the DAG (a selector run loads its seed's skill checkpoints). `orchestrator report
# out/jobs/lunarlander-devvfs` writes the tables 5.1-5.3 beside the thesis's numbers
# (`reference`) and the figures 5.2-5.5.
#   orchestrator submit configs/lunarlander-devvfs.yaml --dry-run     # the plan
#   orchestrator submit configs/lunarlander-devvfs.yaml               # everything (hours on 2 cores)
#   orchestrator submit configs/lunarlander-devvfs.yaml --seeds 1 --only ddqn_t75
#                                     # the README's job: seed 1's three skills and one selector
# Tasks, rewards and geometry: actor/envs/src/box2d/lunar_lander_tasks.rs, docs/DECISIONS.md.
# Schema: docs/spec.md.
name: lunarlander-devvfs
description: the thesis's LunarLander programme (Tables 5.1-5.3, C.1-C.6)
output: out/jobs
seeds: [1, 2, 3, 4, 5]
eval_episodes: 5

resources:
  actors: 1
  cores: 1
launcher:
  kind: local
  max_cores: 2

tasks:
  takeoff: {env: LunarLanderHard-Takeoff-v0}
  center: {env: LunarLanderHard-Center-v0}
  land: {env: LunarLanderHard-Land-v0}
  selector: {env: LunarLanderHard-Selector-v0}      # resting start, +1000 safe landing, -100 crash/out
  sparse: {env: LunarLanderHard-Sparse-v0}
  goals: {env: LunarLanderHard-IntermediateGoals-v0}
  distance: {env: LunarLanderHard-Distance-v0}

# Table C.1 (MLP [32, 32] tanh, actor 3e-4, critic 1e-3, rollout 1024, ...); budgets of Table 5.1.
# Takeoff trains from a wider start than the thesis's (`train_config`: lifted up to 5.0, half
# the starts at rest; from rest alone PPO never leaves the ground) and is evaluated from the
# thesis's resting start (docs/DECISIONS.md). Takeoff and center train without ending on their
# goal (the thesis's design, L366-368), so they hover there for the rest of an option instead
# of running past it (takeoff with goal_reward 50: at 300 it rushed past its goal into the
# ceiling), and land trains from moving starts like those center hands over: only so do the
# skills chain (`devvfs-train-selector --plan takeoff,center,land`; docs/RESULTS.md). Every
# skill is evaluated from the task's own start (`train_config` is training-only).
skills:
  takeoff:
    task: takeoff
    preset: C.1
    steps: 800000
    train_config: {start_lift: 5.0, end_on_goal: false, goal_reward: 50.0}
    reference: {table: "5.1", row: Takeoff, steps: 800000, value: 1.0}
  center:
    task: center
    preset: C.1
    steps: 800000
    train_config: {end_on_goal: false}
    reference: {table: "5.1", row: Center, steps: 800000, value: 1.0}
  land:
    task: land
    preset: C.1
    steps: 400000
    train_config: {start_noise: 1.0, start_vx_noise: 2.0, start_vy_noise: 1.0}
    reference: {table: "5.1", row: Land, steps: 400000, value: 1.0}
  # PPO at T_option = 50 "required extended skill training (0.2M additional steps for takeoff
  # and center)" (Table 5.2's footnote, L414): read as 0.1M more for each, 0.2M in all.
  takeoff_long:
    task: takeoff
    preset: C.1
    steps: 900000
    train_config: {start_lift: 5.0, end_on_goal: false, goal_reward: 50.0}
  center_long:
    task: center
    preset: C.1
    steps: 900000
    train_config: {end_on_goal: false}

# DDQN: Table C.3; PPO: Table C.2 (the domain's defaults, from the task's env id). A selector's
# `steps` counts decisions (options): Table 5.2's environment steps over T_option, an upper
# bound on the task steps it takes (an option ends early with its episode); the report shows
# the task steps measured. Table 5.3's VFS rows (2.3M = 0.8 + 0.8 + 0.4 skills + 0.3 selector)
# are read as T_option = 100 for both algorithms, the only T whose selector steps sum to 2.3M
# for both.
selectors:
  ddqn_t50:
    task: selector
    skills: [takeoff, center, land]
    algorithm: ddqn
    t_option: 50
    steps: 6000
    reference: {table: "5.2", row: DDQN T=50, steps: 300000, value: 1.0}
  ddqn_t75:
    task: selector
    skills: [takeoff, center, land]
    algorithm: ddqn
    t_option: 75
    steps: 3334
    reference: {table: "5.2", row: DDQN T=75, steps: 250000, value: 1.0}
  ddqn_t100:
    task: selector
    skills: [takeoff, center, land]
    algorithm: ddqn
    t_option: 100
    steps: 3000
    reference:
      - {table: "5.2", row: DDQN T=100, steps: 300000, value: 1.0}
      - {table: "5.3", row: VFS + DDQN Selector, steps: 2300000, value: 1.0, total_steps: true}
  ppo_t50:
    task: selector
    skills: [takeoff_long, center_long, land]
    algorithm: ppo
    t_option: 50
    steps: 12000             # 0.6M task steps: the 0.8M less the 0.2M extra skill training
    reference: {table: "5.2", row: PPO T=50, steps: 800000, value: 1.0, note: "the thesis's 0.8M includes 0.2M additional takeoff and center training (skills takeoff_long, center_long here); ours are the selector's own steps"}
  ppo_t75:
    task: selector
    skills: [takeoff, center, land]
    algorithm: ppo
    t_option: 75
    steps: 5334
    reference: {table: "5.2", row: PPO T=75, steps: 400000, value: 1.0}
  ppo_t100:
    task: selector
    skills: [takeoff, center, land]
    algorithm: ppo
    t_option: 100
    steps: 3000
    reference:
      - {table: "5.2", row: PPO T=100, steps: 300000, value: 1.0}
      - {table: "5.3", row: VFS + PPO Selector, steps: 2300000, value: 1.0, total_steps: true}

# Flat PPO: Table C.4 (entropy 1e-3 of its {1e-3, 1e-4}); RND: C.5 on the sparse task; budgets
# of Table 5.3 (sparse 5M, the others 3M).
baselines:
  sparse:
    kind: ppo
    task: sparse
    preset: C.4
    steps: 5000000
    reference: {table: "5.3", row: Flat PPO + Sparse Reward, steps: 5000000, value: 0.0}
  goals:
    kind: ppo
    task: goals
    preset: C.4
    steps: 3000000
    reference: {table: "5.3", row: Flat PPO + Intermediate Goal Rewards, steps: 3000000, value: 0.4, sd: 0.49}
  distance:
    kind: ppo
    task: distance
    preset: C.4
    steps: 3000000
    reference: {table: "5.3", row: Flat PPO + Distance Reward, steps: 3000000, value: 0.72, sd: 0.3}
  rnd:
    kind: rnd
    task: sparse
    preset: C.4
    steps: 3000000
    reference: {table: "5.3", row: Flat PPO + Random Network Distillation, steps: 3000000, value: 0.48, sd: 0.45}
  # HIRO-PPO on the distance reward (Table C.6; the hard LunarLander's 4 discrete actions get a
  # categorical low level, learner/algos/src/hiro.rs). A crash does not end the low level's
  # return (docs/DECISIONS.md): with it terminal the low level learns to crash.
  hiro:
    kind: hiro
    task: distance
    steps: 5000000
    hiro: {low_terminal_on_termination: false}
    reference: {table: "5.3", row: HIRO-PPO, steps: 5000000, value: 0.44, sd: 0.49}
