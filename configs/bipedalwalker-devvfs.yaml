# The thesis's BipedalWalker programme (chapter 6, appendix D) as one job: two PPO skills (grass
# on the overhang terrain, stairs on the stairs terrain), DDQN and PPO selectors over their value
# functions at T_option 100, 200 and 250 on the course (the overhang, then the stairs), and the
# flat baselines (sparse, intermediate goals, distance, RND; the thesis ran no HIRO-PPO here,
# L531), for 5 seeds, each run evaluated on 5 deterministic episodes (L533). The skills chain
# into the selectors through the DAG (a selector run loads its seed's skill checkpoints).
# `orchestrator report out/jobs/bipedalwalker-devvfs` writes Tables 6.1-6.3 beside the thesis's
# numbers (`reference`) and the figures 6.2-6.6.
#   orchestrator submit configs/bipedalwalker-devvfs.yaml --dry-run    # the plan
#   orchestrator submit configs/bipedalwalker-devvfs.yaml              # everything (hours on 2 cores)
#   orchestrator submit configs/bipedalwalker-devvfs.yaml --seeds 1 --only ddqn_t200
#                          # Table 6.3's VFS row for one seed: its two skills, one DDQN selector
# Terrains, tasks, rewards: actor/envs/src/box2d/bipedal_walker_course.rs and
# bipedal_walker_tasks.rs, docs/DECISIONS.md ("BipedalWalker variants"). Schema: docs/spec.md.
name: bipedalwalker-devvfs
description: the thesis's BipedalWalker programme (Tables 6.1-6.3, D.1-D.5)
output: out/jobs
seeds: [1, 2, 3, 4, 5]
eval_episodes: 5

# One environment per run (the thesis's tables give one rollout of 256 / 128, no vectorisation);
# two runs side by side on the 2 cores.
resources:
  actors: 1
  cores: 1
launcher:
  kind: local
  max_cores: 2

# Every task with its default kwargs (geometry and reward weights: DECISIONS, "BipedalWalker
# variants"). The skills train on their own terrain (the obstacle alone, 9.0 ahead of
# Gymnasium's start); the selector and the baselines on the course (overhang, 4.0 of flat, the
# stairs; finish at x 29.33). All share the 24-dim observation and 4 torques, so the skills'
# critics read the course's states.
tasks:
  grass: {env: BipedalWalkerCourse-Grass-v0}         # Gymnasium's reward + 0.1 vx, +100 past the overhang
  stairs: {env: BipedalWalkerCourse-Stairs-v0}       # + 0.1 vx - 0.5 x (hip spread - 1.0)+, +100 over the stairs
  selector: {env: BipedalWalkerCourse-Selector-v0}   # +1000 on completing the course, -100 on a fall
  sparse: {env: BipedalWalkerCourse-Sparse-v0}       # the selector's reward, for flat PPO and RND
  goals: {env: BipedalWalkerCourse-IntermediateGoals-v0}   # + 10 per waypoint (every 2.0), closed-hip bonus on the stairs
  distance: {env: BipedalWalkerCourse-Distance-v0}   # Gymnasium's shaping without energy cost + 0.1 vx + 1000

# Table D.1 (MLP [64, 64] tanh, actor 3e-4, critic 3e-3, rollout 256, 5 epochs, clip 0.2, gamma
# 0.99, lambda 0.95, entropy 0.01, grad norm 1.0); budgets of Table 6.1. Success = the skill's
# obstacle completed (the hull past its far edge).
skills:
  grass:
    task: grass
    preset: D.1
    steps: 1000000
    reference: {table: "6.1", row: Grass, steps: 1000000, value: 1.0}
  stairs:
    task: stairs
    preset: D.1
    steps: 1500000
    reference: {table: "6.1", row: Stairs, steps: 1500000, value: 1.0}
  # T_option = 100 "requires extended training time for the stairs skill by 0.5M steps" (Table
  # 6.2's footnote, L566), included in its 1.1M: the stairs skill at 2.0M for both T = 100
  # selectors, 0.6M for each selector itself.
  stairs_long:
    task: stairs
    preset: D.1
    steps: 2000000

# DDQN: Table D.3 ([16, 16] relu, lr 1e-3, batch 128, replay 2000, gamma 0.999, 2 updates per
# option, epsilon 1 -> 0 over 0.75 of the run, target sync 1000); PPO: Table D.2 ([16, 16] tanh,
# 1e-3 / 1e-4, rollout 128, gamma 0.999) (the domain's defaults, from the env id). A selector's
# `steps` counts decisions (options): Table 6.2's environment steps over T_option, an upper
# bound on the task steps it takes (an option ends early with its episode); the report shows
# the task steps measured. Table 6.2's value is the success rate (the course completed, L556);
# Table 6.3's is mean sequence progress (final x / finish x, L601), given for DDQN at T = 200
# only: 3.1M = 1.0 grass + 1.5 stairs + 0.6 selector.
selectors:
  ddqn_t100:
    task: selector
    skills: [grass, stairs_long]
    algorithm: ddqn
    t_option: 100
    steps: 6000              # 0.6M task steps: the 1.1M less the 0.5M extra stairs training
    reference: {table: "6.2", row: DDQN T=100, steps: 1100000, value: 1.0, sd: 0.0, note: "the thesis's 1.1M includes 0.5M additional stairs training (skill stairs_long here); ours are the selector's own steps"}
  ddqn_t200:
    task: selector
    skills: [grass, stairs]
    algorithm: ddqn
    t_option: 200
    steps: 3000
    reference:
      - {table: "6.2", row: DDQN T=200, steps: 600000, value: 0.92, sd: 0.109}
      - {table: "6.3", row: VFS + DDQN Selector (T=200), steps: 3100000, value: 0.95, sd: 0.09, metric: progress, total_steps: true}
  ddqn_t250:
    task: selector
    skills: [grass, stairs]
    algorithm: ddqn
    t_option: 250
    steps: 2400
    reference: {table: "6.2", row: DDQN T=250, steps: 600000, value: 0.96, sd: 0.089}
  ppo_t100:
    task: selector
    skills: [grass, stairs_long]
    algorithm: ppo
    t_option: 100
    steps: 6000              # as ddqn_t100
    reference: {table: "6.2", row: PPO T=100, steps: 1100000, value: 0.92, sd: 0.109, note: "the thesis's 1.1M includes 0.5M additional stairs training (skill stairs_long here); ours are the selector's own steps"}
  ppo_t200:
    task: selector
    skills: [grass, stairs]
    algorithm: ppo
    t_option: 200
    steps: 3000
    reference: {table: "6.2", row: PPO T=200, steps: 600000, value: 0.92, sd: 0.109}
  ppo_t250:
    task: selector
    skills: [grass, stairs]
    algorithm: ppo
    t_option: 250
    steps: 2000
    reference: {table: "6.2", row: PPO T=250, steps: 500000, value: 1.0, sd: 0.0}

# Flat PPO: Table D.4 (= D.1's settings); RND: D.4's PPO with Table D.5 (embedding 256, predictor
# and target hidden 256, lr 1e-4, predictor update fraction 0.25, intrinsic 10.0, extrinsic 1.0)
# on the sparse task; budgets of Table 6.3 (4M each). Metric: mean sequence progress.
baselines:
  sparse:
    kind: ppo
    task: sparse
    preset: D.4
    steps: 4000000
    reference: {table: "6.3", row: Sparse Reward, steps: 4000000, value: 0.13, sd: 0.001, metric: progress}
  goals:
    kind: ppo
    task: goals
    preset: D.4
    steps: 4000000
    reference: {table: "6.3", row: Intermediate Goal Rewards, steps: 4000000, value: 0.63, sd: 0.26, metric: progress}
  distance:
    kind: ppo
    task: distance
    preset: D.4
    steps: 4000000
    reference: {table: "6.3", row: Distance Reward, steps: 4000000, value: 0.82, sd: 0.28, metric: progress}
  rnd:
    kind: rnd
    task: sparse
    preset: D.4
    steps: 4000000
    reference: {table: "6.3", row: Random Network Distillation, steps: 4000000, value: 0.15, sd: 0.02, metric: progress}
  # No HIRO-PPO: the thesis did not run it in this domain (L531, "due to time limitations").
