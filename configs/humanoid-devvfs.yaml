# The thesis's Humanoid curriculum (chapter 7) in the job-spec schema (docs/spec.md).
# It does NOT validate yet, on purpose: the postural start states (crawl, kneel, lunge, stand),
# the posture/walk/sparse-height rewards and goal-conditioned skill training are not built in
# actor/src/envs; `orchestrator submit configs/humanoid-devvfs.yaml --dry-run` names each
# missing piece (file:line:column) and starts nothing. Everything else here resolves.
name: humanoid-devvfs
description: developmental skills (crawl-to-kneel .. stand-to-walk), DDQN/PPO selectors, baselines
output: out/jobs
seeds: [1, 2, 3]            # Table 7.2: three skill seeds

resources:
  actors: 1
  envs_per_actor: 1
  cores: 1

tasks:
  # Skill k starts in posture k (Figure 7.1) and is rewarded for reaching posture k+1:
  # r = -5 L_height - L_joint - c_vel L_qvel - 0.1 L_ctrl (section 7.1.2).
  crawl_to_kneel:
    env: Humanoid-v5
    initial_state: crawl
    reward: posture_kneel
  kneel_to_lunge:
    env: Humanoid-v5
    initial_state: kneel
    reward: posture_lunge
  lunge_to_stand:
    env: Humanoid-v5
    initial_state: lunge
    reward: posture_stand
  stand_to_walk:            # no velocity penalty; healthy reward 5 and v_x + v_y bonus
    env: Humanoid-v5
    initial_state: stand
    reward: walk
  # The selector's task: start crawling, reward only when the torso is at z >= 1.2 m.
  get_up:
    env: Humanoid-v5
    initial_state: crawl
    reward: sparse_height
  get_up_goals:             # the intermediate-goals baseline's reward
    env: Humanoid-v5
    initial_state: crawl
    reward: intermediate_goals
  get_up_distance:          # the distance baseline uses the environment's own reward
    env: Humanoid-v5
    initial_state: crawl

skills:                     # Table E.1 (preset E.1: [256] base, [32] goal branch), 10M steps (Table 7.2)
  crawl_to_kneel:
    task: crawl_to_kneel
    goal: [0.0]             # the target joint configuration (q*) goes here
    steps: 10000000
  kneel_to_lunge:
    task: kneel_to_lunge
    goal: [0.0]
    steps: 10000000
  lunge_to_stand:
    task: lunge_to_stand
    goal: [0.0]
    steps: 10000000
  stand_to_walk:
    task: stand_to_walk
    goal: [0.0]
    steps: 10000000

selectors:                  # Table 7.4, T_option = 150
  vfs_ddqn:
    task: get_up
    skills: [crawl_to_kneel, kneel_to_lunge, lunge_to_stand, stand_to_walk]
    algorithm: ddqn         # Table E.3
    t_option: 150
    steps: 1250000
  vfs_ppo:
    task: get_up
    skills: [crawl_to_kneel, kneel_to_lunge, lunge_to_stand, stand_to_walk]
    algorithm: ppo          # Table E.2
    t_option: 150
    steps: 2500000

baselines:                  # section 7.1.4; Tables E.4 (PPO), E.5 (RND), E.6 (HIRO-PPO)
  sparse:
    kind: ppo
    task: get_up
    steps: 10000000
  intermediate_goals:
    kind: ppo
    task: get_up_goals
    steps: 10000000
  distance:
    kind: ppo
    task: get_up_distance
    steps: 10000000
  rnd:
    kind: rnd
    task: get_up
    steps: 10000000
  hiro:
    kind: hiro
    task: get_up_distance
    steps: 10000000
