//! The in-process PPO trainer: one process, deterministic for a seed, steps a `VecEnv` with the
//! current policy (devvfs-sampling's [`Collector`], which produces `Rollout`s) and hands each
//! rollout to [`Ppo::update`]. A distributed runtime replaces the collector, not the update.

use devvfs_envs::{Env, EnvError};
use devvfs_nets::{ActorCritic, Actions, Checkpoint, RunningMeanStd, Rng};
use serde::Serialize;

use crate::config::PpoConfig;
use crate::error::{LearnerError, Result};
use crate::metrics::{Row, RunMetrics};
use crate::ppo::{Ppo, UpdateStats};
use crate::train_loop::{anneal_by_updates, run_loop, updates_in, Reported};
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

impl Progress {
    /// After `ppo`'s update on a rollout `collector` collected.
    pub(crate) fn after_update(ppo: &Ppo, collector: &Collector, stats: UpdateStats) -> Self {
        Progress { update: ppo.state().updates, steps: collector.steps(), episodes: collector.episodes(), mean_return: collector.mean_recent_return(), stats }
    }

    /// Its metrics row: the episodes and the update's statistics (with RND's when `rnd`).
    pub fn metrics(&self, rnd: bool) -> Row {
        let mut row = Row::new();
        row.episodes(self.mean_return, self.episodes).ppo("", &self.stats);
        if rnd {
            row.rnd(&self.stats);
        }
        row
    }
}

impl Reported for Progress {
    fn update(&self) -> u64 {
        self.update
    }
    fn log(&self, trainer: &str) {
        tracing::info!(trainer, update = self.update, steps = self.steps, mean_return = ?self.mean_return, "progress");
    }
}

/// PPO over a collector, in one process.
pub struct Trainer {
    pub ppo: Ppo,
    pub collector: Collector,
    pub run: RunConfig,
    /// Where each step's metrics go, once [`Trainer::record_metrics`] was called.
    metrics: Option<RunMetrics>,
}

impl Trainer {
    pub fn new(make: impl FnMut() -> std::result::Result<Box<dyn Env>, EnvError>, ppo: PpoConfig, run: RunConfig) -> Result<Self> {
        ppo.validate()?;
        let collector = Collector::new(make, run.clone(), ppo.gamma)?;
        let ppo = Ppo::new(ppo, collector.observation_space(), collector.action_space(), run.seed)?;
        Ok(Trainer { ppo, collector, run, metrics: None })
    }

    /// From now on every [`step`](Self::step) writes its metrics row into `out/metrics/`
    /// (what it holds beyond the current step is dropped).
    pub fn record_metrics(&mut self, out: &std::path::Path) -> Result<()> {
        self.metrics = Some(RunMetrics::open(out, self.collector.steps(), self.ppo.state().updates)?);
        Ok(())
    }

    pub fn total_updates(&self) -> u64 {
        updates_in(self.run.total_timesteps, self.ppo.config.rollout_length, self.run.num_envs)
    }

    pub fn done(&self) -> bool {
        self.ppo.state().updates >= self.total_updates()
    }

    /// Collects one rollout and updates on it.
    pub fn step(&mut self) -> Result<Progress> {
        let total = self.total_updates();
        anneal_by_updates(&mut self.ppo, total);
        let policy = self.ppo.policy();
        let rollout = self.collector.collect(&policy, self.ppo.config.rollout_length, self.ppo.state().policy_version)?;
        let stats = self.ppo.update(&rollout)?;
        let p = Progress::after_update(&self.ppo, &self.collector, stats);
        if let Some(m) = self.metrics.as_mut() {
            m.write(p.steps, p.update, &p.metrics(self.ppo.rnd().is_some()))?;
        }
        Ok(p)
    }

    /// Trains until `total_timesteps`, reporting progress every `report_every` updates.
    pub fn run(&mut self, report_every: u64, report: impl FnMut(&Progress)) -> Result<()> {
        run_loop(self, "ppo", Self::done, Self::step, report_every, report)
    }

    /// Learner and collector state, ready to save.
    pub fn checkpoint(&self) -> Result<Checkpoint> {
        let json = |v: &dyn erased::ToJson| v.to_json().map_err(|e| LearnerError::Checkpoint(format!("runner state: {e}")));
        let mut runner = serde_json::Map::new();
        runner.insert("run".into(), json(&self.run)?);
        runner.insert("collector".into(), json(&self.collector.state())?);
        let mut ck = self.ppo.checkpoint(serde_json::Value::Object(runner))?;
        if let Some(n) = self.collector.obs_norm() {
            attach_obs_norm(&mut ck, n);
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
        Ok(Trainer { ppo, collector, run, metrics: None })
    }
}

/// Puts a PPO policy's observation normaliser into its checkpoint: the statistics as
/// tensors `obs_norm.{mean,var,count}` (exact) and clip and eps in `meta.obs_norm`, where
/// skills and evaluations read them.
pub fn attach_obs_norm(ck: &mut Checkpoint, n: &RunningMeanStd) {
    ck.add_normalizer("obs_norm.", n);
    ck.meta["obs_norm"] = serde_json::Value::Object(
        [("clip".to_string(), serde_json::Value::from(n.clip)), ("eps".to_string(), serde_json::Value::from(n.eps))].into_iter().collect(),
    );
}

/// One evaluation episode: its return, length and how it ended (for the task's success rule).
#[derive(Clone, Debug)]
pub struct EvalEpisode {
    pub total_reward: f64,
    pub length: u64,
    pub end: devvfs_envs::spec::EpisodeEnd,
}

/// Mean-action (deterministic) evaluation: `episodes` episodes on fresh environments seeded
/// `seed, seed + 1, ...`, observations normalised with frozen `obs_norm`.
pub fn evaluate(
    policy: &ActorCritic,
    obs_norm: Option<&RunningMeanStd>,
    mut make: impl FnMut() -> std::result::Result<Box<dyn Env>, EnvError>,
    episodes: usize,
    seed: u64,
) -> Result<Vec<EvalEpisode>> {
    let device = devvfs_nets::inference_device();
    let mut rng = Rng::new(seed);
    let mut returns = Vec::with_capacity(episodes);
    for e in 0..episodes {
        let mut env = make()?;
        let d = env.observation_space().flat_dim();
        let space = env.action_space().clone();
        let mut raw = vec![0.0f32; d];
        env.reset(Some(seed + e as u64), &mut raw)?;
        let (mut total, mut length) = (0.0, 0u64);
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
            length += 1;
            if step.terminated || step.truncated {
                let end = devvfs_envs::spec::EpisodeEnd::of_step(env.as_ref(), &step);
                returns.push(EvalEpisode { total_reward: total, length, end });
                break;
            }
        }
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
