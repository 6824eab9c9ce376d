//! Every named learner configuration, and the one place that maps names to them: the thesis's
//! PPO tables (C.1 to E.4) by table id, RL Zoo's tuned presets by environment id and name, the
//! DDQN presets by name, and per thesis domain the option horizons and the selector, RND and
//! HIRO tables (DDQN C.3/D.3/E.3, RND C.5/D.5/E.5 and HIRO C.6/E.6 are defined beside their
//! configs). Which preset a task starts from by default is its `EnvSpec::presets`
//! (devvfs_envs::registry); the job spec, the runner and the binaries all look presets up here.

use devvfs_envs::spec::{Domain, EnvSpec};
use devvfs_nets::{Activation, GoalConfig};
use devvfs_sampling::options::OptionConfig;
use devvfs_sampling::RunConfig;

use crate::config::{NetworkConfig, PpoConfig};
use crate::ddqn::{DdqnConfig, DdqnLoss, QInit, QNetworkConfig, TargetSyncUnit};
use crate::error::{LearnerError, Result};
use crate::hiro::HiroConfig;
use crate::rnd::RndConfig;

// ---- The thesis's PPO tables ----

/// A tanh MLP of `hidden` sizes, the tables' network.
fn net(hidden: &[usize]) -> NetworkConfig {
    NetworkConfig { hidden: hidden.to_vec(), critic_hidden: None, activation: Activation::Tanh, goal: None, log_std_init: 0.0 }
}

impl PpoConfig {
    /// Table C.1: LunarLander PPO skills.
    pub fn lunar_lander_skill() -> Self {
        PpoConfig {
            network: net(&[32, 32]),
            actor_learning_rate: 3e-4,
            critic_learning_rate: 1e-3,
            rollout_length: 1024,
            ppo_epochs: 5,
            minibatch_size: 64,
            clip_epsilon: 0.2,
            gamma: 0.999,
            gae_lambda: 0.98,
            entropy_coef: 1e-4,
            value_coef: 0.5,
            max_grad_norm: 1.0,
            clip_value_loss: None,
            normalize_advantages: true,
            anneal_lr: false,
            target_kl: None,
            max_consecutive_bad_updates: 10,
            adam_beta1: 0.9,
            adam_beta2: 0.999,
            adam_eps: 1e-5,
            rnd: None,
        }
    }
    /// Table C.2: LunarLander PPO selector.
    pub fn lunar_lander_selector() -> Self {
        PpoConfig { network: net(&[16, 16]), actor_learning_rate: 1e-3, critic_learning_rate: 1e-4, rollout_length: 128, gae_lambda: 0.95, entropy_coef: 0.01, ..Self::lunar_lander_skill() }
    }
    /// Table C.4: LunarLander PPO baselines (entropy 1e-3 or 1e-4; 1e-3 here).
    pub fn lunar_lander_baseline() -> Self {
        PpoConfig { network: net(&[16, 16]), entropy_coef: 1e-3, ..Self::lunar_lander_skill() }
    }
    /// Table D.1 (and D.4): BipedalWalker PPO skills and baselines.
    pub fn bipedal_walker_skill() -> Self {
        PpoConfig { network: net(&[64, 64]), critic_learning_rate: 3e-3, rollout_length: 256, gamma: 0.99, gae_lambda: 0.95, entropy_coef: 0.01, ..Self::lunar_lander_skill() }
    }
    /// Table D.2 / E.2: BipedalWalker and Humanoid PPO selectors.
    pub fn bipedal_walker_selector() -> Self {
        PpoConfig { network: net(&[16, 16]), actor_learning_rate: 1e-3, critic_learning_rate: 1e-4, rollout_length: 128, gamma: 0.999, gae_lambda: 0.95, entropy_coef: 0.01, ..Self::lunar_lander_skill() }
    }
    /// Table E.1: Humanoid PPO skills: base MLP [256] over the observation, goal MLP [32]
    /// over a goal vector of `goal_dim` values.
    pub fn humanoid_skill(goal_dim: usize) -> Self {
        let mut network = net(&[256]);
        network.goal = Some(GoalConfig { dim: goal_dim, hidden: vec![32] });
        PpoConfig { network, actor_learning_rate: 1e-4, critic_learning_rate: 1e-3, rollout_length: 1024, gamma: 0.99, gae_lambda: 0.95, entropy_coef: 1e-3, ..Self::lunar_lander_skill() }
    }
    /// Table E.4: Humanoid PPO baselines.
    pub fn humanoid_baseline() -> Self {
        PpoConfig { network: net(&[256, 256]), ..Self::humanoid_skill(1) }
    }
}

/// The thesis's appendix tables that are PPO configs, by id.
pub const PPO_TABLES: [(&str, &str); 9] = [
    ("C.1", "LunarLander skill"),
    ("C.2", "LunarLander selector"),
    ("C.4", "LunarLander baseline"),
    ("D.1", "BipedalWalker skill"),
    ("D.2", "BipedalWalker selector"),
    ("D.4", "BipedalWalker baseline"),
    ("E.1", "Humanoid goal-conditioned skill"),
    ("E.2", "Humanoid selector"),
    ("E.4", "Humanoid baseline"),
];

/// The PPO config of thesis table `id` (one of [`PPO_TABLES`]); E.1's goal branch takes
/// `goal_dim` values (at least 1).
pub fn ppo_table(id: &str, goal_dim: usize) -> Option<PpoConfig> {
    Some(match id {
        "C.1" => PpoConfig::lunar_lander_skill(),
        "C.2" => PpoConfig::lunar_lander_selector(),
        "C.4" => PpoConfig::lunar_lander_baseline(),
        "D.1" | "D.4" => PpoConfig::bipedal_walker_skill(),
        "D.2" | "E.2" => PpoConfig::bipedal_walker_selector(),
        "E.1" => PpoConfig::humanoid_skill(goal_dim.max(1)),
        "E.4" => PpoConfig::humanoid_baseline(),
        _ => return None,
    })
}

// ---- Runner presets by environment id: RL Zoo's tuned PPO and the thesis's baselines ----
//
// Known-good settings for the classic-control proofs (from the RL Baselines3 Zoo's tuned PPO
// hyperparameters, `hyperparams/ppo.yml`), used by the CI tests, and for the standard Box2D
// tasks (Zoo settings, and the thesis's flat-baseline tables for comparison), used by
// `devvfs-train-ppo` and `scripts/results/ppo_standard.sh`; [`named`] looks them up by
// environment id and name.

/// CartPole-v1 (Zoo: 8 envs, n_steps 32, batch 256, 20 epochs, gamma 0.98, lambda 0.8,
/// lr 1e-3 annealed linearly, entropy 0, 1e5 steps; [64, 64] tanh).
pub fn cartpole(seed: u64) -> (PpoConfig, RunConfig) {
    let ppo = PpoConfig {
        network: NetworkConfig { hidden: vec![64, 64], critic_hidden: None, activation: Activation::Tanh, goal: None, log_std_init: 0.0 },
        actor_learning_rate: 1e-3,
        critic_learning_rate: 1e-3,
        rollout_length: 32,
        ppo_epochs: 20,
        minibatch_size: 256,
        clip_epsilon: 0.2,
        gamma: 0.98,
        gae_lambda: 0.8,
        entropy_coef: 0.0,
        anneal_lr: true,
        ..PpoConfig::default()
    };
    let run = RunConfig { num_envs: 8, total_timesteps: 100_000, seed, ..RunConfig::default() };
    (ppo, run)
}

/// Pendulum-v1 (Zoo: 4 envs, n_steps 1024, batch 64, 10 epochs, gamma 0.9, lambda 0.95,
/// entropy 0, observation and reward normalisation; [64, 64] tanh). The Zoo uses lr 1e-3
/// with gSDE and 1e5 steps; with a state-independent log-std that was unstable (KL up to
/// 1), so the actor lr is 3e-4 (critic 1e-3), annealed, over 4e5 steps.
pub fn pendulum(seed: u64) -> (PpoConfig, RunConfig) {
    let ppo = PpoConfig {
        network: NetworkConfig { hidden: vec![64, 64], critic_hidden: None, activation: Activation::Tanh, goal: None, log_std_init: 0.0 },
        actor_learning_rate: 3e-4,
        critic_learning_rate: 1e-3,
        rollout_length: 1024,
        ppo_epochs: 10,
        minibatch_size: 64,
        clip_epsilon: 0.2,
        gamma: 0.9,
        gae_lambda: 0.95,
        entropy_coef: 0.0,
        anneal_lr: true,
        ..PpoConfig::default()
    };
    let run = RunConfig { num_envs: 4, total_timesteps: 400_000, seed, normalize_obs: true, normalize_reward: true, ..RunConfig::default() };
    (ppo, run)
}

/// MountainCar-v0 (Zoo: 16 envs, n_steps 16, batch 64, 4 epochs, gamma 0.99, lambda 0.98,
/// entropy 0, lr 3e-4 constant, `VecNormalize` of observations and rewards, 1e6 steps; SB3
/// `MlpPolicy` [64, 64] tanh). The flat side of the RND proof (docs/RESULTS.md): the same
/// with `rnd` set is PPO + RND.
pub fn mountain_car(seed: u64) -> (PpoConfig, RunConfig) {
    let ppo = PpoConfig { rollout_length: 16, ppo_epochs: 4, minibatch_size: 64, gamma: 0.99, gae_lambda: 0.98, entropy_coef: 0.0, ..sb3_ppo(3e-4) };
    let run = RunConfig { num_envs: 16, total_timesteps: 1_000_000, seed, normalize_obs: true, normalize_reward: true, ..RunConfig::default() };
    (ppo, run)
}

/// SB3's `MlpPolicy` for PPO: [64, 64] tanh for actor and critic, one Adam rate for both,
/// value coefficient 0.5, gradient-norm clip 0.5, clip 0.2, state-independent log-std from 0.
/// SB3's value loss is `mse` (no 1/2) times `vf_coef`; ours is `0.5 * mse` times
/// `value_coef`, so SB3's 0.5 is our 1.0.
fn sb3_ppo(lr: f64) -> PpoConfig {
    PpoConfig {
        network: NetworkConfig { hidden: vec![64, 64], critic_hidden: None, activation: Activation::Tanh, goal: None, log_std_init: 0.0 },
        actor_learning_rate: lr,
        critic_learning_rate: lr,
        clip_epsilon: 0.2,
        value_coef: 1.0,
        max_grad_norm: 0.5,
        clip_value_loss: None,
        normalize_advantages: true,
        anneal_lr: false,
        target_kl: None,
        adam_eps: 1e-5,
        ..PpoConfig::default()
    }
}

/// LunarLander-v3, standard reward (Zoo `LunarLander-v2`; v3 changed only the wind: 16 envs,
/// n_steps 1024, batch 64, 4 epochs, gamma 0.999, lambda 0.98, entropy 0.01, lr 3e-4
/// constant, 1e6 steps; SB3 `MlpPolicy` [64, 64] tanh).
pub fn lunar_lander(seed: u64) -> (PpoConfig, RunConfig) {
    let ppo = PpoConfig { rollout_length: 1024, ppo_epochs: 4, minibatch_size: 64, gamma: 0.999, gae_lambda: 0.98, entropy_coef: 0.01, ..sb3_ppo(3e-4) };
    let run = RunConfig { num_envs: 16, total_timesteps: 1_000_000, seed, ..RunConfig::default() };
    (ppo, run)
}

/// BipedalWalker-v3, standard reward (Zoo `BipedalWalker-v3`: 32 envs, n_steps 2048,
/// batch 64, 10 epochs, gamma 0.999, lambda 0.95, entropy 0, lr 2.5e-4 constant, clip
/// 0.18, `VecNormalize` of observations and rewards (reward gamma = gamma), 5e6 steps;
/// SB3 `MlpPolicy` [64, 64] tanh).
pub fn bipedal_walker(seed: u64) -> (PpoConfig, RunConfig) {
    let ppo = PpoConfig {
        rollout_length: 2048,
        ppo_epochs: 10,
        minibatch_size: 64,
        gamma: 0.999,
        gae_lambda: 0.95,
        entropy_coef: 0.0,
        clip_epsilon: 0.18,
        ..sb3_ppo(2.5e-4)
    };
    let run = RunConfig { num_envs: 32, total_timesteps: 5_000_000, seed, normalize_obs: true, normalize_reward: true, ..RunConfig::default() };
    (ppo, run)
}

/// The thesis's flat-PPO baseline settings for LunarLander (Table C.4: [16, 16] tanh,
/// actor 3e-4, critic 1e-3, rollout 1024, 5 epochs, gamma 0.999, lambda 0.98, entropy
/// 1e-3, grad norm 1.0). The thesis trains them on its modified (sparse, goal or
/// distance) rewards for 3M steps; the number of environments and the minibatch are not
/// given (1 environment and SB3's 64 here), nor any normalisation (none here).
pub fn lunar_lander_thesis(seed: u64) -> (PpoConfig, RunConfig) {
    let run = RunConfig { num_envs: 1, total_timesteps: 1_000_000, seed, ..RunConfig::default() };
    (PpoConfig::lunar_lander_baseline(), run)
}

/// The thesis's flat-PPO baseline settings for BipedalWalker (Table D.4: [64, 64] tanh,
/// actor 3e-4, critic 3e-3, rollout 256, 5 epochs, gamma 0.99, lambda 0.95, entropy 0.01,
/// grad norm 1.0), for its modified obstacle course; 1 environment, minibatch 64 and no
/// normalisation assumed as for [`lunar_lander_thesis`].
pub fn bipedal_walker_thesis(seed: u64) -> (PpoConfig, RunConfig) {
    let run = RunConfig { num_envs: 1, total_timesteps: 5_000_000, seed, ..RunConfig::default() };
    (PpoConfig::bipedal_walker_skill(), run)
}

/// Preset names per environment id, the first being each one's default.
pub const NAMES: [(&str, &[&str]); 5] = [
    ("CartPole-v1", &["zoo"]),
    ("Pendulum-v1", &["zoo"]),
    ("MountainCar-v0", &["zoo"]),
    ("LunarLander-v3", &["zoo", "thesis"]),
    ("BipedalWalker-v3", &["zoo", "thesis"]),
];

/// The preset `name` (`zoo`: RL Zoo's tuned PPO; `thesis`: the thesis's baseline table)
/// for environment `env_id`, or a config error naming what exists.
pub fn named(env_id: &str, name: &str, seed: u64) -> Result<(PpoConfig, RunConfig)> {
    Ok(match (env_id, name) {
        ("CartPole-v1", "zoo") => cartpole(seed),
        ("Pendulum-v1", "zoo") => pendulum(seed),
        ("MountainCar-v0", "zoo") => mountain_car(seed),
        ("LunarLander-v3", "zoo") => lunar_lander(seed),
        ("LunarLander-v3", "thesis") => lunar_lander_thesis(seed),
        ("BipedalWalker-v3", "zoo") => bipedal_walker(seed),
        ("BipedalWalker-v3", "thesis") => bipedal_walker_thesis(seed),
        _ => {
            return Err(LearnerError::Config {
                field: "preset",
                value: format!("{name:?} for {env_id:?}"),
                allowed: "zoo for CartPole-v1, Pendulum-v1 and MountainCar-v0; zoo or thesis for LunarLander-v3 and BipedalWalker-v3",
            })
        }
    })
}

/// `env_id`'s default runner preset (the first of its [`NAMES`]; `zoo` where it has none).
pub fn default_named(env_id: &str) -> &'static str {
    NAMES.iter().find(|(e, _)| *e == env_id).map_or("zoo", |(_, n)| n[0])
}

/// The PPO preset `name` for `env_id`: a thesis table id, or a runner preset of the
/// environment (which also gives a `RunConfig` with a step budget, seed 0).
pub fn ppo(env_id: &str, name: &str, goal_dim: usize) -> Option<(PpoConfig, Option<RunConfig>)> {
    match ppo_table(name, goal_dim) {
        Some(table) => Some((table, None)),
        None => named(env_id, name, 0).ok().map(|(p, r)| (p, Some(r))),
    }
}

/// `env_id`'s default PPO preset for a stand-alone run: its first runner preset, else the
/// skill table its `EnvSpec` names (e.g. `C.1` for the LunarLanderHard tasks), else `zoo`.
pub fn default_ppo(env_id: &str) -> &'static str {
    if let Some((_, n)) = NAMES.iter().find(|(e, _)| *e == env_id) {
        return n[0];
    }
    devvfs_envs::registry::spec(env_id).ok().and_then(|s| s.presets.skill).unwrap_or("zoo")
}

/// The PPO preset `name` for `env_id` with a run config: a runner preset's own, or for a thesis
/// table (which gives no run settings) one environment and the table's rollout as budget (the
/// caller sets the budget), seeded `seed`. E.1's goal branch takes the environment's goal
/// vector (`registry::goal_dim`).
pub fn ppo_with_run(env_id: &str, name: &str, seed: u64) -> Result<(PpoConfig, RunConfig)> {
    if let Some(table) = ppo_table(name, devvfs_envs::registry::goal_dim(env_id)) {
        return Ok((table, RunConfig { seed, ..RunConfig::default() }));
    }
    named(env_id, name, seed)
}

/// The PPO preset names `env_id` accepts: its runner presets, then the thesis's tables.
pub fn ppo_names(env_id: &str) -> Vec<&'static str> {
    let mut v: Vec<&'static str> = NAMES.iter().filter(|(e, _)| *e == env_id).flat_map(|(_, n)| n.iter().copied()).collect();
    v.extend(PPO_TABLES.iter().map(|(t, _)| *t));
    v
}

// ---- DDQN presets by name ----

/// CartPole-v1 with the RL Baselines3 Zoo's tuned DQN settings (`hyperparams/dqn.yml`):
/// lr 2.3e-3, buffer 1e5, learning_starts 1000, gamma 0.99, train_freq 256 with 128 gradient steps, exploration over 16% of the
/// run to 0.04, [256, 256] ReLU, 5e4 steps; SB3's DQN defaults elsewhere (Huber loss,
/// max_grad_norm 10, Adam eps 1e-8). Double-DQN targets instead of SB3's plain max.
///
/// Deliberate departures ((1)-(3) found by evaluating the greedy policy every few
/// updates, (4) by five-seed sweeps of the final policy): (1) PyTorch's default Linear init rather than our orthogonal / zero-bias one:
/// with the orthogonal init the greedy policy plateaued at ~100 steps for seeds 1 and 2
/// (zero biases make the net positively homogeneous at the start, and its first-layer
/// weights are 3x smaller than torch's on CartPole's small inputs); (2) the learning rate
/// annealed linearly to 0. At a constant 2.3e-3 every round of 128 Adam steps refits Q
/// with noise larger than CartPole's small action gaps, so the greedy policy swings
/// between ~20 and 500 from one update to the next right up to the end (seed 4 ended at
/// 36, seed 1 at 500 by luck); annealed, the late updates settle. (3) Batch 128 instead
/// of the Zoo's 64 (CleanRL's size): at 64 with annealing seed 3 still fell from 500 to
/// 191 in its last ten updates; at 128 (half the gradient noise) seeds 3 and 5 end at 500.
/// (4) A Polyak target, `target <- 0.01 * online + 0.99 * target` after every gradient
/// step, instead of the Zoo's hard copy every 10 transitions. With updates every 256
/// transitions that copy lands once per update, so each update of 128 steps fits one
/// Bellman backup: Q (whose ceiling is 1 / (1 - gamma) = 100) was still climbing ~0.3 per
/// update at the end (seed 2: q_mean 82 at 5e4 steps), and seed 2's greedy policy fell
/// from 500 to 175 over the last 20 updates. Faster hard copies do not help: every 16, 32
/// or 64 gradient steps Q overshoots 100 (105-117, and diverges to ~1000 for period 16 seed
/// 2 and period 32 seed 4; period 64 ends seed 1 at 302, seed 2 at 115); 1e5 steps with
/// the per-update copy overshoots once Q reaches 100 (seed 2 ended at 104, q 166). So the
/// slow backup is not the whole story: the hard copy's jumps (right after one, the
/// Double-DQN target's selecting and evaluating nets are the same) are what overshoots.
/// The soft target moves about as fast on average (time constant 100 gradient steps; Q
/// ends at 89-92 and still rising in every seed) but smoothly, and the late greedy policy
/// holds. tau 0.02 overshoots again (seed 1 q 180, seed 2 ended at 157). Seed results:
/// `tests/ddqn_cartpole.rs`.
pub fn ddqn_cartpole(seed: u64) -> (DdqnConfig, RunConfig) {
    let ddqn = DdqnConfig {
        network: QNetworkConfig { hidden: vec![256, 256], activation: Activation::Relu, init: QInit::Torch },
        learning_rate: 2.3e-3,
        anneal_lr: true,
        batch_size: 128,
        replay_buffer_size: 100_000,
        gamma: 0.99,
        updates_per_option: 128,
        train_frequency: 256,
        learning_starts: 1000,
        epsilon_start: 1.0,
        epsilon_end: 0.04,
        epsilon_decay_fraction: 0.16,
        target_sync_period: 1,
        target_sync_unit: TargetSyncUnit::GradientSteps,
        target_update_tau: 0.01,
        loss: DdqnLoss::Huber,
        max_grad_norm: Some(10.0),
        ..DdqnConfig::default()
    };
    let run = RunConfig { num_envs: 1, total_timesteps: 50_000, seed, ..RunConfig::default() };
    (ddqn, run)
}

/// The DDQN presets by name: `cartpole` ([`ddqn_cartpole`], the in-process CI preset) and
/// `default` (the thesis's DDQN defaults, Table C.3, one env).
pub const DDQN_NAMES: [&str; 2] = ["cartpole", "default"];

/// The DDQN preset `name` (one of [`DDQN_NAMES`]) for `seed`.
pub fn ddqn_named(name: &str, seed: u64) -> Option<(DdqnConfig, RunConfig)> {
    match name {
        "cartpole" => Some(ddqn_cartpole(seed)),
        "default" => Some((DdqnConfig::default(), RunConfig { num_envs: 1, seed, ..RunConfig::default() })),
        _ => None,
    }
}

// ---- Per thesis domain ----

/// The domain whose selector, RND and HIRO presets a task uses: its `EnvSpec::domain`, and
/// LunarLander's (the thesis's first domain) for tasks outside the three.
pub fn domain_of(spec: &EnvSpec) -> Domain {
    spec.domain.unwrap_or(Domain::LunarLander)
}

/// A thesis domain's presets.
pub trait DomainPresets {
    /// The option horizons the thesis evaluates (Tables 5.2, 6.2, 7.4).
    fn t_options(self) -> &'static [u32];
    /// The representative horizon: LunarLander 100 (every condition succeeds), BipedalWalker
    /// 200 (the baseline-comparison configuration, section 6.2), Humanoid 150.
    fn default_t_option(self) -> u32;
    /// The option layer for horizon `t_option` with the selector tables' gamma (0.999),
    /// deterministic skills.
    fn options(self, t_option: u32) -> OptionConfig;
    /// Tables C.3 / D.3 / E.3.
    fn ddqn(self) -> DdqnConfig;
    /// Tables C.2 / D.2 / E.2.
    fn ppo(self) -> PpoConfig;
    /// Tables C.5 / D.5 / E.5.
    fn rnd(self) -> RndConfig;
    /// Tables C.6 / E.6 (BipedalWalker has no HIRO table; it takes LunarLander's).
    fn hiro(self) -> HiroConfig;
}

impl DomainPresets for Domain {
    fn t_options(self) -> &'static [u32] {
        match self {
            Domain::LunarLander => &[50, 75, 100],
            Domain::BipedalWalker => &[100, 200, 250],
            Domain::Humanoid => &[150],
        }
    }
    fn default_t_option(self) -> u32 {
        match self {
            Domain::LunarLander => 100,
            Domain::BipedalWalker => 200,
            Domain::Humanoid => 150,
        }
    }
    fn options(self, t_option: u32) -> OptionConfig {
        OptionConfig::new(t_option, 0.999)
    }
    fn ddqn(self) -> DdqnConfig {
        match self {
            Domain::LunarLander => DdqnConfig::lunar_lander_selector(),
            Domain::BipedalWalker => DdqnConfig::bipedal_walker_selector(),
            Domain::Humanoid => DdqnConfig::humanoid_selector(),
        }
    }
    fn ppo(self) -> PpoConfig {
        match self {
            Domain::LunarLander => PpoConfig::lunar_lander_selector(),
            Domain::BipedalWalker | Domain::Humanoid => PpoConfig::bipedal_walker_selector(),
        }
    }
    fn rnd(self) -> RndConfig {
        match self {
            Domain::LunarLander => RndConfig::lunar_lander(),
            Domain::BipedalWalker => RndConfig::bipedal_walker(),
            Domain::Humanoid => RndConfig::humanoid(),
        }
    }
    fn hiro(self) -> HiroConfig {
        match self {
            Domain::Humanoid => HiroConfig::humanoid(),
            Domain::LunarLander | Domain::BipedalWalker => HiroConfig::lunar_lander(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_named_preset_is_valid_and_unknown_ones_are_refused() {
        for (env, names) in NAMES {
            devvfs_envs::registry::spec(env).unwrap();
            for name in names {
                let (ppo, run) = named(env, name, 3).unwrap();
                ppo.validate().unwrap();
                run.validate().unwrap();
                assert_eq!(run.seed, 3);
            }
        }
        let e = named("LunarLander-v3", "fast", 0).unwrap_err().to_string();
        assert!(e.contains("preset") && e.contains("thesis"), "{e}");
        assert!(named("Humanoid-v4", "zoo", 0).is_err());
        for name in DDQN_NAMES {
            let (ddqn, run) = ddqn_named(name, 4).unwrap();
            ddqn.validate().unwrap();
            run.validate().unwrap();
        }
        assert!(ddqn_named("fast", 0).is_none());
    }

    #[test]
    fn every_environment_s_default_presets_exist() {
        for s in devvfs_envs::registry::ENVS {
            for name in [s.presets.skill, s.presets.baseline].into_iter().flatten() {
                let (ppo, _) = ppo(s.id, name, 1).unwrap_or_else(|| panic!("{}: no preset {name}", s.id));
                ppo.validate().unwrap();
                assert!(ppo_names(s.id).contains(&name), "{}", s.id);
            }
        }
        for (id, _) in PPO_TABLES {
            ppo_table(id, 3).unwrap().validate().unwrap();
        }
    }

    #[test]
    fn domain_presets_follow_the_tables() {
        for d in [Domain::LunarLander, Domain::BipedalWalker, Domain::Humanoid] {
            d.ddqn().validate().unwrap();
            d.ppo().validate().unwrap();
            d.rnd().validate().unwrap();
            d.hiro().validate().unwrap();
            d.options(d.default_t_option()).validate().unwrap();
            assert!(d.t_options().contains(&d.default_t_option()));
            assert_eq!(d.ddqn().gamma, d.options(1).gamma);
            assert_eq!(d.ppo().gamma, d.options(1).gamma);
        }
        assert_eq!(Domain::LunarLander.ddqn().updates_per_option, 2);
        assert_eq!(Domain::Humanoid.ddqn().updates_per_option, 1);
        assert_eq!(Domain::LunarLander.ppo().rollout_length, 128);
        assert_eq!(domain_of(devvfs_envs::registry::spec("CartPole-v1").unwrap()), Domain::LunarLander);
        assert_eq!(domain_of(devvfs_envs::registry::spec("BipedalWalkerHardcore-v3").unwrap()), Domain::BipedalWalker);
    }
}
