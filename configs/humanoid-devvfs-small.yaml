# configs/humanoid-devvfs.yaml at a budget that finishes within an hour on 2 cores: the same
# skills, seeds, evaluation, normalisation and hand-off calibrations, at 200k steps per chain skill
# and 160k per prone-family skill (the thesis's 10M : 8M). Measured here: 850-950 env steps/s per
# run (Table E.1, normalised, one environment, 2 cores busy), so 3 x (4 x 200k + 3 x 160k) = 3.84M
# steps on 2 runs at a time take about 36 minutes, plus evaluation and calibration (seconds each).
# The skills will not reach the thesis's errors at this budget; the job shows the whole pipeline.
# The selectors (100 decisions each) and baselines (50k steps each) after them are a check of the
# pipeline to the report, not yet timed as a whole.
#   orchestrator submit configs/humanoid-devvfs-small.yaml && orchestrator report out/jobs/humanoid-devvfs-small
name: humanoid-devvfs-small
description: Humanoid developmental skills (Tables 7.1-7.2, E.1) at a small budget
output: out/jobs
seeds: [1, 2, 3]            # Table 7.2: three skill seeds
eval_episodes: 5            # 7.1.4: five evaluation episodes per seed

resources:
  actors: 1
  envs_per_actor: 1
  cores: 1
launcher:
  kind: local
  max_cores: 2

tasks:
  prone_to_crawl: {env: Humanoid-ProneToCrawl-v0}
  prone_to_pushup: {env: Humanoid-ProneToPushup-v0}
  pushup_to_crawl: {env: Humanoid-PushupToCrawl-v0}
  crawl_to_kneel: {env: Humanoid-CrawlToKneel-v0}
  kneel_to_lunge: {env: Humanoid-KneelToLunge-v0}
  lunge_to_stand: {env: Humanoid-LungeToStand-v0}
  stand_to_walk: {env: Humanoid-StandToWalk-v0}
  # The selector's task and the baselines' (section 7.1.3-7.1.4; actor/envs/src/mujoco/humanoid_rise.rs,
  # docs/DECISIONS.md "Humanoid rise tasks"): start crawling, reward only at torso z >= 1.2 m
  # (plus a forward-velocity bonus there), 1000 steps. `success` is the target-height rate.
  rise: {env: Humanoid-Rise-Selector-v0}
  rise_sparse: {env: Humanoid-Rise-Sparse-v0}
  rise_goals: {env: Humanoid-Rise-IntermediateGoals-v0}
  rise_distance: {env: Humanoid-Rise-Distance-v0}

# Table E.1 (the tasks' default preset): base MLP [256] + goal MLP [32], tanh, actor 1e-4,
# critic 1e-3, rollout 1024, 5 epochs. Observation and reward normalisation on, a KL stop
# (target_kl 0.03) and, for training only, half the starts on the bridge to the target
# (bridge_fraction 0.5: the recipe that trained kneel-to-lunge, docs/RESULTS.md; the thesis is
# silent on all three, docs/DECISIONS.md).
# Each entry's `reference`s are the thesis's terminal joint error (over the 12 relevant values:
# torso height and the 11 abdomen and leg hinges) and terminal joint velocity (L1 of the 17
# hinge velocities), mean +- sd.
skills:
  prone_to_crawl:
    task: prone_to_crawl
    steps: 160000
    run: {normalize_obs: true, normalize_reward: true}
    ppo: {target_kl: 0.03}
    train_config: {bridge_fraction: 0.5}
    reference:
      - {table: "7.1", row: Prone to crawl, steps: 8000000, metric: joint_error, value: 1.46, sd: 0.57}
      - {table: "7.1", row: Prone to crawl, steps: 8000000, metric: joint_velocity, value: 50.58, sd: 12.44}
  prone_to_pushup:
    task: prone_to_pushup
    steps: 160000
    run: {normalize_obs: true, normalize_reward: true}
    ppo: {target_kl: 0.03}
    train_config: {bridge_fraction: 0.5}
    reference:
      - {table: "7.1", row: Prone to pushup, steps: 8000000, metric: joint_error, value: 0.37, sd: 0.05}
      - {table: "7.1", row: Prone to pushup, steps: 8000000, metric: joint_velocity, value: 2.84, sd: 0.9}
  pushup_to_crawl:
    task: pushup_to_crawl
    steps: 160000
    run: {normalize_obs: true, normalize_reward: true}
    ppo: {target_kl: 0.03}
    train_config: {bridge_fraction: 0.5}
    after: [prone_to_pushup]
    handoff_from: prone_to_pushup
    reference:
      - {table: "7.1", row: Pushup to crawl, steps: 8000000, metric: joint_error, value: 0.51, sd: 0.03}
      - {table: "7.1", row: Pushup to crawl, steps: 8000000, metric: joint_velocity, value: 30.61, sd: 6.79}
  crawl_to_kneel:
    task: crawl_to_kneel
    steps: 200000
    run: {normalize_obs: true, normalize_reward: true}
    ppo: {target_kl: 0.03}
    train_config: {bridge_fraction: 0.5}
    reference:
      - {table: "7.2", row: Crawl to kneel, steps: 10000000, metric: joint_error, value: 0.43, sd: 0.09}
      - {table: "7.2", row: Crawl to kneel, steps: 10000000, metric: joint_velocity, value: 0.99, sd: 2.13}
  kneel_to_lunge:
    task: kneel_to_lunge
    steps: 200000
    run: {normalize_obs: true, normalize_reward: true}
    ppo: {target_kl: 0.03}
    train_config: {bridge_fraction: 0.5}
    after: [crawl_to_kneel]
    handoff_from: crawl_to_kneel
    reference:
      - {table: "7.2", row: Kneel to lunge, steps: 10000000, metric: joint_error, value: 0.24, sd: 0.03}
      - {table: "7.2", row: Kneel to lunge, steps: 10000000, metric: joint_velocity, value: 4.99, sd: 8.3}
  lunge_to_stand:
    task: lunge_to_stand
    steps: 200000
    run: {normalize_obs: true, normalize_reward: true}
    ppo: {target_kl: 0.03}
    train_config: {bridge_fraction: 0.5}
    after: [kneel_to_lunge]
    handoff_from: kneel_to_lunge
    reference:
      - {table: "7.2", row: Lunge to stand, steps: 10000000, metric: joint_error, value: 0.39, sd: 0.09}
      - {table: "7.2", row: Lunge to stand, steps: 10000000, metric: joint_velocity, value: 38.05, sd: 14.5}
  stand_to_walk:
    task: stand_to_walk
    steps: 200000
    run: {normalize_obs: true, normalize_reward: true}
    ppo: {target_kl: 0.03}
    train_config: {bridge_fraction: 0.5}
    after: [lunge_to_stand]
    handoff_from: lunge_to_stand
    reference:
      - {table: "7.2", row: Stand to walk, steps: 10000000, metric: joint_error, value: 0.42, sd: 0.03}
      - {table: "7.2", row: Stand to walk, steps: 10000000, metric: joint_velocity, value: 26.78, sd: 4.41}

# The VFS selectors over the four chain skills (Table 7.4, T_option = 150; Tables E.3 / E.2),
# three selector seeds over each of the three skill sets, as the thesis evaluates them.
# Budgets in decisions: 100 here (15,000 task steps; the full job's 8,334 and 16,667 are the thesis's
# 1.25M and 2.5M selector steps over 150 steps per option). The
# option layer appends each skill's goal vector to the task's observation before its critic and
# actor read it.
selectors:
  vfs_ddqn:
    task: rise
    skills: [crawl_to_kneel, kneel_to_lunge, lunge_to_stand, stand_to_walk]
    algorithm: ddqn
    t_option: 150
    selector_seeds: [1, 2, 3]   # 3 selectors per skill set (L692)
    steps: 100
    reference:
      - {table: "7.4", row: DDQN, steps: 1250000, value: 0.933, sd: 0.094}
      - {table: "7.4", row: DDQN, steps: 1250000, metric: forward_motion, value: 0.86, sd: 0.02}
  vfs_ppo:
    task: rise
    skills: [crawl_to_kneel, kneel_to_lunge, lunge_to_stand, stand_to_walk]
    algorithm: ppo
    t_option: 150
    selector_seeds: [1, 2, 3]   # 3 selectors per skill set (L692)
    steps: 100
    reference:
      - {table: "7.4", row: PPO, steps: 2500000, value: 0.911, sd: 0.12}
      - {table: "7.4", row: PPO, steps: 2500000, metric: forward_motion, value: 0.81, sd: 0.03}
  # Beyond the thesis (issue 13): the DDQN selector on the rise task's 376-value state instead
  # of Z(s), the same skills and budget: what Value Function Spaces buy.
  state_ddqn:
    task: rise
    skills: [crawl_to_kneel, kneel_to_lunge, lunge_to_stand, stand_to_walk]
    algorithm: ddqn
    t_option: 150
    selector_seeds: [1, 2, 3]   # 3 selectors per skill set (L692)
    steps: 100
    observation: state

# The baselines of section 7.1.4 from the crawl: flat PPO (Table E.4, the rise tasks' default
# preset) on the sparse, intermediate-goals and distance rewards, RND (E.5) on the sparse reward,
# HIRO-PPO (E.6) on the distance reward (the thesis's best of the three). The thesis's curves run
# to 40M steps; 10M each here (about 2 h per run at 1,400 env steps/s on 2 cores, 15 runs with 3
# seeds; the small job runs 50k each). The thesis reports their average torso height (7.2.4, text only).
baselines:
  sparse:
    kind: ppo
    task: rise_sparse
    steps: 50000
    run: {normalize_obs: true}
    reference: {table: "7.2.4", row: Flat PPO + sparse reward, steps: 40000000, metric: torso_height, value: 0.2}
  goals:
    kind: ppo
    task: rise_goals
    steps: 50000
    run: {normalize_obs: true}
    reference: {table: "7.2.4", row: Flat PPO + intermediate goals, steps: 40000000, metric: torso_height, value: 0.6}
  distance:
    kind: ppo
    task: rise_distance
    steps: 50000
    run: {normalize_obs: true, normalize_reward: true}
    reference: {table: "7.2.4", row: Flat PPO + distance reward, steps: 40000000, metric: torso_height, value: 0.6}
  rnd:
    kind: rnd
    task: rise_sparse
    steps: 50000
    run: {normalize_obs: true}
    reference: {table: "7.2.4", row: Flat PPO + RND, steps: 40000000, metric: torso_height, value: 0.3}
  hiro:
    kind: hiro
    task: rise_distance
    steps: 50000
    reference: {table: "7.2.4", row: HIRO-PPO (distance), steps: 40000000, metric: torso_height, value: 0.6}
