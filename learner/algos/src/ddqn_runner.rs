//! The in-process DDQN runner, shaped like [`crate::runner::Trainer`] (same [`RunConfig`],
//! `step` / `run` / `checkpoint` / `resume`): one process, deterministic for a seed, stepping a
//! `VecEnv` epsilon-greedily with the online Q-network and feeding every transition to
//! [`Ddqn::observe`], updating whenever it says so. [`EpsilonGreedyEnvs`] is that stepping,
//! shared with the DDQN selector ([`crate::selector::DdqnSelector`]).

use devvfs_envs::{Action, BatchActions, Env, EnvError, Space, VecEnv};
use devvfs_nets::{Checkpoint, Net, Rng};
use serde::{Deserialize, Serialize};

use crate::ddqn::{Ddqn, DdqnConfig, DdqnStats};
use crate::error::{LearnerError, Result};
use crate::metrics::{names, Row, RunMetrics};
use crate::train_loop::{run_loop, Reported};
use devvfs_sampling::{act_epsilon_greedy, argmax, q_values, step_transition};
use devvfs_sampling::{EnvStateJson, EpisodeWindow, RunConfig};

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

impl DdqnProgress {
    /// Its metrics row: the episodes, epsilon and the update's statistics.
    pub fn metrics(&self) -> Row {
        let mut row = Row::new();
        row.episodes(self.mean_return, self.episodes).put(names::EPSILON, self.epsilon).ddqn(&self.stats);
        row
    }
}

impl Reported for DdqnProgress {
    fn update(&self) -> u64 {
        self.update
    }
    fn log(&self, trainer: &str) {
        tracing::info!(trainer, update = self.update, steps = self.steps, mean_return = ?self.mean_return, epsilon = self.epsilon, "progress");
    }
}

/// A `VecEnv` stepped epsilon-greedily for a DDQN learner: acts with an inference copy of the
/// online network (refreshed when the learner's version moved), hands every environment's
/// transition to [`Ddqn::observe`], runs the updates that fall due, and keeps the episodes.
pub struct EpsilonGreedyEnvs {
    pub env: VecEnv,
    /// The observations acted on (raw: DDQN does not normalise).
    pub obs: Vec<f32>,
    /// The exploration generator.
    pub rng: Rng,
    pub episodes: EpisodeWindow,
    /// Transitions taken (every environment's steps together).
    pub steps: u64,
    /// Inference copy of the online network and the version it was taken at.
    policy: Net,
    policy_version: u64,
    actions: Vec<u32>,
    device: devvfs_nets::burn::tensor::Device,
}

impl EpsilonGreedyEnvs {
    /// Over `env` (already reset to `obs`) for `ddqn`, exploring with `rng`.
    pub fn new(env: VecEnv, obs: Vec<f32>, ddqn: &Ddqn, rng: Rng) -> Self {
        let n = env.num_envs();
        EpsilonGreedyEnvs {
            policy: ddqn.policy(),
            policy_version: ddqn.state().policy_version,
            episodes: EpisodeWindow::new(n),
            steps: 0,
            actions: Vec::with_capacity(n),
            device: devvfs_nets::inference_device(),
            env,
            obs,
            rng,
        }
    }

    /// Steps every environment once, feeding the transitions to `ddqn` and running the
    /// updates that fall due; `tau(env, i)` is environment `i`'s transition length in task
    /// steps (1 for a plain environment, the option's for an option environment). Returns the
    /// last update's statistics, if one ran.
    pub fn step(&mut self, ddqn: &mut Ddqn, mut tau: impl FnMut(&VecEnv, usize) -> u32) -> Result<Option<DdqnStats>> {
        let eps = ddqn.acting_epsilon();
        if eps < 1.0 && self.policy_version != ddqn.state().policy_version {
            self.policy = ddqn.policy();
            self.policy_version = ddqn.state().policy_version;
        }
        act_epsilon_greedy(&self.policy, &self.obs, ddqn.n_actions(), eps, &mut self.rng, &self.device, &mut self.actions)?;
        self.env.step(BatchActions::Discrete(&self.actions))?;
        let n = self.env.num_envs();
        self.steps += n as u64;
        let mut last = None;
        for i in 0..n {
            let mut t = step_transition(&self.env, &self.obs, &self.actions, i);
            t.tau = tau(&self.env, i);
            if ddqn.observe(&t)? {
                last = Some(ddqn.update()?);
            }
            let done = self.env.terminated()[i] || self.env.truncated()[i];
            self.episodes.step(i, self.env.rewards()[i], done);
        }
        self.obs.copy_from_slice(self.env.obs());
        Ok(last)
    }

    /// Steps until an update ran or `total_steps` transitions were taken; the progress's
    /// `steps` are the transitions.
    pub fn until_update(&mut self, ddqn: &mut Ddqn, total_steps: u64, mut tau: impl FnMut(&VecEnv, usize) -> u32) -> Result<DdqnProgress> {
        let mut stats = None;
        while stats.is_none() && self.steps < total_steps {
            stats = self.step(ddqn, &mut tau)?;
        }
        Ok(DdqnProgress {
            update: ddqn.state().updates,
            steps: self.steps,
            episodes: self.episodes.episodes,
            mean_return: self.episodes.mean_recent_return(),
            epsilon: ddqn.epsilon(),
            stats: stats.unwrap_or_default(),
        })
    }
}

/// DDQN over a vector of environments, in one process.
pub struct DdqnTrainer {
    pub ddqn: Ddqn,
    pub run: RunConfig,
    envs: EpsilonGreedyEnvs,
    /// Where each step's metrics go, once [`DdqnTrainer::record_metrics`] was called.
    metrics: Option<RunMetrics>,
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

/// The exploration generator's stream for a run's seed.
fn exploration_rng(seed: u64) -> Rng {
    Rng::derive(seed, 0x0045_514e)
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
        let envs = EpsilonGreedyEnvs::new(env, raw_obs, &ddqn, exploration_rng(run.seed));
        Ok(DdqnTrainer { ddqn, run, envs, metrics: None })
    }

    /// From now on every [`step`](Self::step) writes its metrics row into `out/metrics/`
    /// (what it holds beyond the current step is dropped).
    pub fn record_metrics(&mut self, out: &std::path::Path) -> Result<()> {
        self.metrics = Some(RunMetrics::open(out, self.steps(), self.ddqn.state().updates)?);
        Ok(())
    }

    pub fn steps(&self) -> u64 {
        self.envs.steps
    }
    pub fn episodes(&self) -> u64 {
        self.envs.episodes.episodes
    }
    /// Mean return of the last (up to) 100 finished episodes.
    pub fn mean_recent_return(&self) -> Option<f64> {
        self.envs.episodes.mean_recent_return()
    }

    pub fn done(&self) -> bool {
        self.steps() >= self.run.total_timesteps
    }

    /// Steps the environments until an update has run (or the budget is spent).
    pub fn step(&mut self) -> Result<DdqnProgress> {
        let p = self.envs.until_update(&mut self.ddqn, self.run.total_timesteps, |_, _| 1)?;
        if let Some(m) = self.metrics.as_mut() {
            m.write(p.steps, p.update, &p.metrics())?;
        }
        Ok(p)
    }

    /// Trains until `total_timesteps`, reporting progress every `report_every` updates (and
    /// at the end).
    pub fn run(&mut self, report_every: u64, report: impl FnMut(&DdqnProgress)) -> Result<()> {
        run_loop(self, "ddqn", Self::done, Self::step, report_every, report)
    }

    pub fn collector_state(&self) -> DdqnCollectorState {
        let e = &self.envs;
        DdqnCollectorState {
            env_states: (0..e.env.num_envs()).map(|i| EnvStateJson::from(&e.env.env(i).state())).collect(),
            raw_obs: e.obs.clone(),
            rng: e.rng.state(),
            episode_returns: e.episodes.returns.clone(),
            episode_lengths: e.episodes.lengths.clone(),
            recent_returns: e.episodes.recent.iter().cloned().collect(),
            episodes: e.episodes.episodes,
            steps: e.steps,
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
        let mut envs = EpsilonGreedyEnvs::new(env, s.raw_obs, &ddqn, Rng::from_state(s.rng));
        envs.episodes = EpisodeWindow { returns: s.episode_returns, lengths: s.episode_lengths, recent: s.recent_returns.into_iter().collect(), episodes: s.episodes };
        envs.steps = s.steps;
        Ok(DdqnTrainer { ddqn, run, envs, metrics: None })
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
