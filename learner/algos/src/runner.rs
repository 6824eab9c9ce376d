//! The in-process PPO trainer: one process, deterministic for a seed, steps a `VecEnv` with the
//! current policy (devvfs-sampling's [`Collector`], which produces `Rollout`s) and hands each
//! rollout to [`Ppo::update`]. A distributed runtime replaces the collector, not the update.


use devvfs_envs::{Env, EnvError};
use devvfs_nets::{ActorCritic, Actions, Checkpoint, RunningMeanStd, Rng};
use serde::Serialize;

use crate::config::PpoConfig;
use crate::error::{LearnerError, Result};
use crate::ppo::{Ppo, UpdateStats};
use devvfs_sampling::collector::clip_to;
use devvfs_sampling::{Collector, CollectorState, RunConfig};


/// One line of progress.
#[derive(Clone, Debug, Serialize)]
pub struct Progress {
    pub update: u64,
    pub steps: u64,
    pub episodes: u64,
    pub mean_return: Option<f64>,
    pub stats: UpdateStats,
}

/// PPO over a collector, in one process.
pub struct Trainer {
    pub ppo: Ppo,
    pub collector: Collector,
    pub run: RunConfig,
}

impl Trainer {
    pub fn new(make: impl FnMut() -> std::result::Result<Box<dyn Env>, EnvError>, ppo: PpoConfig, run: RunConfig) -> Result<Self> {
        ppo.validate()?;
        let collector = Collector::new(make, run.clone(), ppo.gamma)?;
        let ppo = Ppo::new(ppo, collector.observation_space(), collector.action_space(), run.seed)?;
        Ok(Trainer { ppo, collector, run })
    }

    fn steps_per_update(&self) -> u64 {
        (self.ppo.config.rollout_length * self.run.num_envs) as u64
    }

    pub fn total_updates(&self) -> u64 {
        self.run.total_timesteps.div_ceil(self.steps_per_update())
    }

    pub fn done(&self) -> bool {
        self.ppo.state().updates >= self.total_updates()
    }

    /// Collects one rollout and updates on it.
    pub fn step(&mut self) -> Result<Progress> {
        if self.ppo.config.anneal_lr {
            let frac = 1.0 - self.ppo.state().updates as f64 / self.total_updates() as f64;
            self.ppo.set_lr_scale(frac);
        }
        let policy = self.ppo.policy();
        let (rollout, intrinsic) = self.collector.collect_with_intrinsic(&policy, self.ppo.config.rollout_length, self.ppo.state().policy_version)?;
        let stats = match &intrinsic {
            Some(s) => self.ppo.update_with_intrinsic(&rollout, s)?,
            None => self.ppo.update(&rollout)?,
        };
        Ok(Progress {
            update: self.ppo.state().updates,
            steps: self.collector.steps(),
            episodes: self.collector.episodes(),
            mean_return: self.collector.mean_recent_return(),
            stats,
        })
    }

    /// Trains until `total_timesteps`, reporting progress every `report_every` updates.
    pub fn run(&mut self, report_every: u64, mut report: impl FnMut(&Progress)) -> Result<()> {
        while !self.done() {
            let p = self.step()?;
            if report_every > 0 && (p.update % report_every == 0 || self.done()) {
                tracing::info!(update = p.update, steps = p.steps, mean_return = ?p.mean_return, "ppo progress");
                report(&p);
            }
        }
        Ok(())
    }

    /// Learner and collector state, ready to save.
    pub fn checkpoint(&self) -> Result<Checkpoint> {
        let json = |v: &dyn erased::ToJson| v.to_json().map_err(|e| LearnerError::Checkpoint(format!("runner state: {e}")));
        let mut runner = serde_json::Map::new();
        runner.insert("run".into(), json(&self.run)?);
        runner.insert("collector".into(), json(&self.collector.state())?);
        let mut ck = self.ppo.checkpoint(serde_json::Value::Object(runner))?;
        if let Some(n) = self.collector.obs_norm() {
            ck.add_normalizer("obs_norm.", n);
            ck.meta["obs_norm"] = serde_json::Value::Object(
                [("clip".to_string(), serde_json::Value::from(n.clip)), ("eps".to_string(), serde_json::Value::from(n.eps))].into_iter().collect(),
            );
        }
        Ok(ck)
    }

    /// A trainer continuing exactly where the checkpoint stopped.
    pub fn resume(make: impl FnMut() -> std::result::Result<Box<dyn Env>, EnvError>, ck: &Checkpoint) -> Result<Self> {
        let (ppo, runner) = Ppo::from_checkpoint(ck)?;
        let run: RunConfig = serde_json::from_value(runner["run"].clone()).map_err(|e| LearnerError::Checkpoint(format!("runner.run: {e}")))?;
        let state: CollectorState =
            serde_json::from_value(runner["collector"].clone()).map_err(|e| LearnerError::Checkpoint(format!("runner.collector: {e}")))?;
        let mut collector = Collector::new(make, run.clone(), ppo.config.gamma)?;
        collector.restore(&state)?;
        if let Some(n) = collector.obs_norm_mut() {
            // The tensors are authoritative (exact); the JSON copy is for readers.
            ck.load_normalizer("obs_norm.", n)?;
        }
        Ok(Trainer { ppo, collector, run })
    }
}

/// Mean-action (deterministic) evaluation: returns of `episodes` episodes on fresh
/// environments seeded `seed, seed + 1, ...`, observations normalised with frozen `obs_norm`.
pub fn evaluate(
    policy: &ActorCritic,
    obs_norm: Option<&RunningMeanStd>,
    mut make: impl FnMut() -> std::result::Result<Box<dyn Env>, EnvError>,
    episodes: usize,
    seed: u64,
) -> Result<Vec<f64>> {
    let device = devvfs_nets::inference_device();
    let mut rng = Rng::new(seed);
    let mut returns = Vec::with_capacity(episodes);
    for e in 0..episodes {
        let mut env = make()?;
        let d = env.observation_space().flat_dim();
        let space = env.action_space().clone();
        let mut raw = vec![0.0f32; d];
        env.reset(Some(seed + e as u64), &mut raw)?;
        let mut total = 0.0;
        let mut clipped = Vec::new();
        loop {
            let mut x = raw.clone();
            if let Some(n) = obs_norm {
                n.normalize(&mut x);
            }
            let out = policy.act(&x, &mut rng, true, false, &device)?;
            let step = match &out.actions {
                Actions::Discrete(a) => env.step(devvfs_envs::Action::Discrete(a[0]), &mut raw)?,
                Actions::Continuous(a) => {
                    clip_to(&space, a, &mut clipped);
                    env.step(devvfs_envs::Action::Continuous(&clipped), &mut raw)?
                }
            };
            total += step.reward;
            if step.terminated || step.truncated {
                break;
            }
        }
        returns.push(total);
    }
    Ok(returns)
}

mod erased {
    pub trait ToJson {
        fn to_json(&self) -> serde_json::Result<serde_json::Value>;
    }
    impl<T: serde::Serialize> ToJson for T {
        fn to_json(&self) -> serde_json::Result<serde_json::Value> {
            serde_json::to_value(self)
        }
    }
}

/// Known-good settings for the classic-control proofs (from the RL Baselines3 Zoo's tuned
/// PPO hyperparameters, `hyperparams/ppo.yml`), used by the CI tests, and for the standard
/// Box2D tasks (Zoo settings, and the thesis's flat-baseline tables for comparison), used by
/// `devvfs-train-ppo` and `scripts/results/ppo_standard.sh`. [`named`](presets::named) looks
/// them up by environment id and name.
pub mod presets {
    use devvfs_sampling::RunConfig;
    use crate::config::{NetworkConfig, PpoConfig};
    use devvfs_nets::Activation;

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
    pub const NAMES: [(&str, &[&str]); 4] = [
        ("CartPole-v1", &["zoo"]),
        ("Pendulum-v1", &["zoo"]),
        ("LunarLander-v3", &["zoo", "thesis"]),
        ("BipedalWalker-v3", &["zoo", "thesis"]),
    ];

    /// The preset `name` (`zoo`: RL Zoo's tuned PPO; `thesis`: the thesis's baseline table)
    /// for environment `env_id`, or a config error naming what exists.
    pub fn named(env_id: &str, name: &str, seed: u64) -> crate::error::Result<(PpoConfig, RunConfig)> {
        Ok(match (env_id, name) {
            ("CartPole-v1", "zoo") => cartpole(seed),
            ("Pendulum-v1", "zoo") => pendulum(seed),
            ("LunarLander-v3", "zoo") => lunar_lander(seed),
            ("LunarLander-v3", "thesis") => lunar_lander_thesis(seed),
            ("BipedalWalker-v3", "zoo") => bipedal_walker(seed),
            ("BipedalWalker-v3", "thesis") => bipedal_walker_thesis(seed),
            _ => {
                return Err(crate::error::LearnerError::Config {
                    field: "preset",
                    value: format!("{name:?} for {env_id:?}"),
                    allowed: "zoo for CartPole-v1 and Pendulum-v1; zoo or thesis for LunarLander-v3 and BipedalWalker-v3",
                })
            }
        })
    }

    #[cfg(test)]
    mod tests {
        #[test]
        fn every_named_preset_is_valid_and_unknown_ones_are_refused() {
            for (env, names) in super::NAMES {
                for name in names {
                    let (ppo, run) = super::named(env, name, 3).unwrap();
                    ppo.validate().unwrap();
                    run.validate().unwrap();
                    assert_eq!(run.seed, 3);
                }
            }
            let e = super::named("LunarLander-v3", "fast", 0).unwrap_err().to_string();
            assert!(e.contains("preset") && e.contains("thesis"), "{e}");
            assert!(super::named("Humanoid-v4", "zoo", 0).is_err());
        }
    }
}
