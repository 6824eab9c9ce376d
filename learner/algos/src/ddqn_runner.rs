//! The in-process DDQN runner, shaped like [`crate::runner::Trainer`] (same [`RunConfig`],
//! `step` / `run` / `checkpoint` / `resume`): one process, deterministic for a seed, stepping a
//! `VecEnv` epsilon-greedily with the online Q-network and feeding every transition to
//! [`Ddqn::observe`], updating whenever it says so.

use std::collections::VecDeque;

use devvfs_envs::{Action, BatchActions, Env, EnvError, Space, VecEnv};
use devvfs_nets::{Checkpoint, Net, Rng};
use serde::{Deserialize, Serialize};

use crate::ddqn::{Ddqn, DdqnConfig, DdqnStats};
use devvfs_sampling::{act_epsilon_greedy, argmax, q_values, step_transition};
use crate::error::{LearnerError, Result};
use devvfs_sampling::{EnvStateJson, RunConfig};

/// Environment-side state written into checkpoints so a resumed run continues exactly.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DdqnCollectorState {
    /// Simulator states (128-bit random words as strings, see [`EnvStateJson`]).
    pub env_states: Vec<EnvStateJson>,
    pub raw_obs: Vec<f32>,
    /// The exploration generator.
    pub rng: [u64; 4],
    pub episode_returns: Vec<f64>,
    pub episode_lengths: Vec<u64>,
    pub recent_returns: Vec<f64>,
    pub episodes: u64,
    pub steps: u64,
}

/// One line of progress: after an update (or at the end of the budget).
#[derive(Clone, Debug, Serialize)]
pub struct DdqnProgress {
    pub update: u64,
    pub steps: u64,
    pub episodes: u64,
    /// Mean return of the last (up to) 100 finished training episodes.
    pub mean_return: Option<f64>,
    pub epsilon: f64,
    pub stats: DdqnStats,
}

/// DDQN over a vector of environments, in one process.
pub struct DdqnTrainer {
    pub ddqn: Ddqn,
    pub run: RunConfig,
    env: VecEnv,
    raw_obs: Vec<f32>,
    rng: Rng,
    ep_return: Vec<f64>,
    ep_len: Vec<u64>,
    recent: VecDeque<f64>,
    episodes: u64,
    steps: u64,
    /// Inference copy of the online network and the version it was taken at.
    policy: Net,
    policy_version: u64,
    actions: Vec<u32>,
    device: devvfs_nets::burn::tensor::Device,
}

fn check_run(run: &RunConfig) -> Result<()> {
    run.validate()?;
    if run.normalize_obs {
        return Err(LearnerError::Config { field: "normalize_obs", value: "true".into(), allowed: "false (DDQN trains on raw observations)" });
    }
    if run.normalize_reward {
        return Err(LearnerError::Config { field: "normalize_reward", value: "true".into(), allowed: "false (DDQN trains on raw rewards)" });
    }
    Ok(())
}

impl DdqnTrainer {
    /// `run.num_envs` environments from `make`, reset with seeds `run.seed + i`; the learner's
    /// epsilon schedule spans `run.total_timesteps` transitions.
    pub fn new(mut make: impl FnMut() -> std::result::Result<Box<dyn Env>, EnvError>, config: DdqnConfig, run: RunConfig) -> Result<Self> {
        check_run(&run)?;
        config.validate()?;
        let mut env = VecEnv::from_fn(run.num_envs, &mut make)?;
        let raw_obs = env.reset(Some(run.seed))?.to_vec();
        let ddqn = Ddqn::new(config, env.observation_space().clone(), env.action_space().clone(), run.total_timesteps, run.seed)?;
        Ok(Self::assemble(ddqn, run, env, raw_obs))
    }

    fn assemble(ddqn: Ddqn, run: RunConfig, env: VecEnv, raw_obs: Vec<f32>) -> Self {
        let n = run.num_envs;
        DdqnTrainer {
            policy: ddqn.policy(),
            policy_version: ddqn.state().policy_version,
            ddqn,
            rng: Rng::derive(run.seed, 0x0045_514e),
            ep_return: vec![0.0; n],
            ep_len: vec![0; n],
            recent: VecDeque::new(),
            episodes: 0,
            steps: 0,
            env,
            run,
            raw_obs,
            actions: Vec::with_capacity(n),
            device: devvfs_nets::inference_device(),
        }
    }

    pub fn steps(&self) -> u64 {
        self.steps
    }
    pub fn episodes(&self) -> u64 {
        self.episodes
    }
    /// Mean return of the last (up to) 100 finished episodes.
    pub fn mean_recent_return(&self) -> Option<f64> {
        (!self.recent.is_empty()).then(|| self.recent.iter().sum::<f64>() / self.recent.len() as f64)
    }

    pub fn done(&self) -> bool {
        self.steps >= self.run.total_timesteps
    }

    /// Steps every environment once, feeding the transitions to the learner and running the
    /// updates that fall due; returns the last update's statistics, if any ran.
    fn env_step(&mut self) -> Result<Option<DdqnStats>> {
        let n = self.env.num_envs();
        let na = self.ddqn.n_actions();
        let eps = self.ddqn.acting_epsilon();
        if eps < 1.0 && self.policy_version != self.ddqn.state().policy_version {
            self.policy = self.ddqn.policy();
            self.policy_version = self.ddqn.state().policy_version;
        }
        act_epsilon_greedy(&self.policy, &self.raw_obs, na, eps, &mut self.rng, &self.device, &mut self.actions)?;
        self.env.step(BatchActions::Discrete(&self.actions))?;
        self.steps += n as u64;
        let mut last = None;
        for i in 0..n {
            let (rew, term, trunc) = (self.env.rewards()[i], self.env.terminated()[i], self.env.truncated()[i]);
            let done = term || trunc;
            let t = step_transition(&self.env, &self.raw_obs, &self.actions, i);
            if self.ddqn.observe(&t)? {
                last = Some(self.ddqn.update()?);
            }
            self.ep_return[i] += rew;
            self.ep_len[i] += 1;
            if done {
                self.episodes += 1;
                self.recent.push_back(self.ep_return[i]);
                if self.recent.len() > 100 {
                    self.recent.pop_front();
                }
                self.ep_return[i] = 0.0;
                self.ep_len[i] = 0;
            }
        }
        self.raw_obs.copy_from_slice(self.env.obs());
        Ok(last)
    }

    /// Steps the environments until an update has run (or the budget is spent).
    pub fn step(&mut self) -> Result<DdqnProgress> {
        let mut stats = None;
        while stats.is_none() && !self.done() {
            stats = self.env_step()?;
        }
        Ok(DdqnProgress {
            update: self.ddqn.state().updates,
            steps: self.steps,
            episodes: self.episodes,
            mean_return: self.mean_recent_return(),
            epsilon: self.ddqn.epsilon(),
            stats: stats.unwrap_or_default(),
        })
    }

    /// Trains until `total_timesteps`, reporting progress every `report_every` updates (and
    /// at the end).
    pub fn run(&mut self, report_every: u64, mut report: impl FnMut(&DdqnProgress)) -> Result<()> {
        while !self.done() {
            let p = self.step()?;
            if report_every > 0 && (p.update % report_every == 0 || self.done()) {
                tracing::info!(update = p.update, steps = p.steps, mean_return = ?p.mean_return, epsilon = p.epsilon, "ddqn progress");
                report(&p);
            }
        }
        Ok(())
    }

    pub fn collector_state(&self) -> DdqnCollectorState {
        DdqnCollectorState {
            env_states: (0..self.env.num_envs()).map(|i| EnvStateJson::from(&self.env.env(i).state())).collect(),
            raw_obs: self.raw_obs.clone(),
            rng: self.rng.state(),
            episode_returns: self.ep_return.clone(),
            episode_lengths: self.ep_len.clone(),
            recent_returns: self.recent.iter().cloned().collect(),
            episodes: self.episodes,
            steps: self.steps,
        }
    }

    /// Learner and environment state, ready to save; with `include_replay` the buffer's
    /// contents too (needed for an exact resume).
    pub fn checkpoint(&self, include_replay: bool) -> Result<Checkpoint> {
        let json = |v: serde_json::Result<serde_json::Value>| v.map_err(|e| LearnerError::Checkpoint(format!("runner state: {e}")));
        let mut runner = serde_json::Map::new();
        runner.insert("run".into(), json(serde_json::to_value(&self.run))?);
        runner.insert("collector".into(), json(serde_json::to_value(self.collector_state()))?);
        self.ddqn.checkpoint(include_replay, serde_json::Value::Object(runner))
    }

    /// A trainer continuing where the checkpoint stopped (exactly, if it holds the buffer).
    pub fn resume(mut make: impl FnMut() -> std::result::Result<Box<dyn Env>, EnvError>, ck: &Checkpoint) -> Result<Self> {
        let (ddqn, runner) = Ddqn::from_checkpoint(ck)?;
        let run: RunConfig = serde_json::from_value(runner["run"].clone()).map_err(|e| LearnerError::Checkpoint(format!("runner.run: {e}")))?;
        let s: DdqnCollectorState =
            serde_json::from_value(runner["collector"].clone()).map_err(|e| LearnerError::Checkpoint(format!("runner.collector: {e}")))?;
        check_run(&run)?;
        let mut env = VecEnv::from_fn(run.num_envs, &mut make)?;
        let n = env.num_envs();
        let d = env.obs_dim();
        if s.env_states.len() != n || s.raw_obs.len() != n * d || s.episode_returns.len() != n || s.episode_lengths.len() != n {
            return Err(LearnerError::Checkpoint(format!("collector state is for another number of environments (this run has {n})")));
        }
        if env.observation_space().clone() != *ddqn.observation_space() || env.action_space().clone() != *ddqn.action_space() {
            return Err(LearnerError::Checkpoint("the environment's spaces differ from the checkpoint's".into()));
        }
        env.reset(None)?;
        let mut scratch = vec![0.0f32; d];
        for (i, st) in s.env_states.iter().enumerate() {
            env.env_mut(i).set_state(&st.to_sim().map_err(crate::LearnerError::Checkpoint)?, &mut scratch)?;
        }
        let mut t = Self::assemble(ddqn, run, env, s.raw_obs.clone());
        t.rng = Rng::from_state(s.rng);
        t.ep_return = s.episode_returns;
        t.ep_len = s.episode_lengths;
        t.recent = s.recent_returns.into_iter().collect();
        t.episodes = s.episodes;
        t.steps = s.steps;
        Ok(t)
    }
}

/// Greedy (epsilon 0) evaluation: returns of `episodes` episodes on fresh environments
/// seeded `seed, seed + 1, ...`.
pub fn evaluate_greedy(q: &Net, mut make: impl FnMut() -> std::result::Result<Box<dyn Env>, EnvError>, episodes: usize, seed: u64) -> Result<Vec<f64>> {
    let device = devvfs_nets::inference_device();
    let mut returns = Vec::with_capacity(episodes);
    for e in 0..episodes {
        let mut env = make()?;
        if !matches!(env.action_space(), Space::Discrete { .. }) {
            return Err(LearnerError::Config { field: "action_space", value: format!("{:?}", env.action_space()), allowed: "Discrete" });
        }
        let mut obs = vec![0.0f32; env.observation_space().flat_dim()];
        env.reset(Some(seed + e as u64), &mut obs)?;
        let mut total = 0.0;
        loop {
            let a = argmax(&q_values(q, &obs, &device)?) as u32;
            let step = env.step(Action::Discrete(a), &mut obs)?;
            total += step.reward;
            if step.terminated || step.truncated {
                break;
            }
        }
        returns.push(total);
    }
    Ok(returns)
}

/// Known-good settings for the classic-control proof, used by the CI test.
pub mod presets {
    use crate::ddqn::{DdqnConfig, DdqnLoss, QInit, QNetworkConfig, TargetSyncUnit};
    use devvfs_sampling::RunConfig;
    use devvfs_nets::Activation;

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
    pub fn cartpole(seed: u64) -> (DdqnConfig, RunConfig) {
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
}
