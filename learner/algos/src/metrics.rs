//! The one metrics path of every trainer: the names its statistics are written under (those a
//! CleanRL or Stable-Baselines3 user looks for; docs/spec.md lists them), and [`RunMetrics`],
//! which writes them into a run's `metrics/` folder (`metrics.csv` and a TensorBoard events
//! file, through devvfs-telemetry's `MetricsWriter`) with the run's throughput.
//!
//! A row's step is the run's step count: environment steps, or decisions (options) for the
//! selectors, whose budgets count decisions.

use std::path::{Path, PathBuf};
use std::time::Instant;

use devvfs_telemetry::MetricsWriter;

use crate::ddqn::DdqnStats;
use crate::error::Result;
use crate::ppo::UpdateStats;

/// The metrics folder inside a run's output folder.
pub const METRICS_DIR: &str = "metrics";

/// The metrics' names.
pub mod names {
    /// Mean return of the last (up to) 100 finished training episodes (SB3's
    /// `rollout/ep_rew_mean`); written once an episode finished.
    pub const EPISODIC_RETURN: &str = "charts/episodic_return";
    /// Training episodes finished so far.
    pub const EPISODES: &str = "charts/episodes";
    /// Humanoid runs: the mean torso height (m) over the update's steps (Humanoid-v4's first
    /// observation value, raw): the thesis's "average torso height over training" (7.2.4).
    pub const TORSO_HEIGHT: &str = "charts/torso_height";
    /// Updates so far.
    pub const UPDATES: &str = "charts/updates";
    /// Steps per second since the writer opened (CleanRL's `charts/SPS`).
    pub const SPS: &str = "charts/SPS";
    /// Updates per second since the writer opened.
    pub const UPDATES_PER_S: &str = "charts/updates_per_s";
    /// The (actor's) learning rate of the last update, after annealing.
    pub const LEARNING_RATE: &str = "charts/learning_rate";
    /// PPO's critic learning rate of the last update, after annealing.
    pub const CRITIC_LEARNING_RATE: &str = "charts/critic_learning_rate";
    /// DDQN's epsilon at the row's step.
    pub const EPSILON: &str = "charts/epsilon";
    /// Selectors: task-environment steps (the options' lengths summed).
    pub const TASK_STEPS: &str = "charts/task_steps";
    /// The distributed PPO learner: actors whose rollouts made up the update.
    pub const ACTORS: &str = "charts/actors";
    /// The distributed DDQN learner: transitions taken into replay.
    pub const TRANSITIONS: &str = "charts/transitions";
    /// The distributed DDQN learner: transitions waiting in the ingestion queue.
    pub const QUEUED: &str = "charts/queued";
    pub const POLICY_LOSS: &str = "losses/policy_loss";
    pub const VALUE_LOSS: &str = "losses/value_loss";
    pub const ENTROPY: &str = "losses/entropy";
    pub const APPROX_KL: &str = "losses/approx_kl";
    pub const OLD_APPROX_KL: &str = "losses/old_approx_kl";
    pub const CLIPFRAC: &str = "losses/clipfrac";
    pub const EXPLAINED_VARIANCE: &str = "losses/explained_variance";
    /// Gradient norm before clipping (PPO, DDQN).
    pub const GRAD_NORM: &str = "losses/grad_norm";
    /// Gradient steps taken in the update (PPO, DDQN).
    pub const GRAD_STEPS: &str = "losses/grad_steps";
    /// Gradient steps skipped in the update for a non-finite loss or gradient (PPO, DDQN).
    pub const SKIPPED_STEPS: &str = "losses/skipped_steps";
    /// PPO epochs the update ran (fewer than `ppo_epochs` when `target_kl` stopped it).
    pub const EPOCHS: &str = "losses/epochs";
    /// DDQN's TD loss (CleanRL's `losses/td_loss`).
    pub const TD_LOSS: &str = "losses/td_loss";
    /// DDQN's mean Q(s, a) of the sampled transitions (CleanRL's `losses/q_values`).
    pub const Q_VALUES: &str = "losses/q_values";
    /// DDQN's mean TD target y.
    pub const TARGET_Q: &str = "losses/target_q";
    pub const INTRINSIC_REWARD: &str = "rnd/intrinsic_reward";
    pub const PREDICTION_ERROR: &str = "rnd/prediction_error";
    pub const PREDICTOR_LOSS: &str = "rnd/predictor_loss";
    /// HIRO-PPO: the low level's mean (intrinsic) reward of the rollout.
    pub const LOW_REWARD: &str = "hiro/low_reward";
    /// HIRO-PPO: goal proposals (high-level transitions) in the rollout.
    pub const PROPOSALS: &str = "hiro/proposals";
}

use names::*;

/// Whether runs on `env_id` log [`TORSO_HEIGHT`]: the Humanoid's (every Humanoid environment's
/// first observation value is the torso's height).
pub fn logs_torso_height(env_id: &str) -> bool {
    devvfs_envs::registry::spec(env_id).is_ok_and(|s| s.domain == Some(devvfs_envs::spec::Domain::Humanoid))
}

/// The sum and the count of the first values of `obs`'s `dim`-wide rows (the torso heights of a
/// batch of raw Humanoid observations).
pub fn first_column(obs: &[f32], dim: usize) -> (f64, usize) {
    obs.chunks_exact(dim.max(1)).fold((0.0, 0), |(s, n), row| (s + row[0] as f64, n + 1))
}

/// One row of metrics: values by name, in the order written.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Row(pub Vec<(String, f64)>);

impl Row {
    pub fn new() -> Self {
        Row::default()
    }

    pub fn put(&mut self, name: &str, value: f64) -> &mut Self {
        self.0.push((name.to_string(), value));
        self
    }

    /// The value written under `name`, if any.
    pub fn get(&self, name: &str) -> Option<f64> {
        self.0.iter().find(|(n, _)| n == name).map(|(_, v)| *v)
    }

    /// The training episodes: their recent mean return (once one finished) and count.
    pub fn episodes(&mut self, mean_return: Option<f64>, episodes: u64) -> &mut Self {
        if let Some(m) = mean_return {
            self.put(EPISODIC_RETURN, m);
        }
        self.put(EPISODES, episodes as f64)
    }

    /// A PPO update's statistics (the losses only when it took a gradient step), each name
    /// prefixed with `prefix` (empty, or a HIRO level's `low/` and `high/`).
    pub fn ppo(&mut self, prefix: &str, s: &UpdateStats) -> &mut Self {
        let mut put = |name: &str, v: f64| {
            self.0.push((format!("{prefix}{name}"), v));
        };
        if s.grad_steps > 0 {
            put(POLICY_LOSS, s.policy_loss);
            put(VALUE_LOSS, s.value_loss);
            put(ENTROPY, s.entropy);
            put(APPROX_KL, s.approx_kl);
            put(OLD_APPROX_KL, s.old_approx_kl);
            put(CLIPFRAC, s.clip_fraction);
            put(GRAD_NORM, s.grad_norm);
        }
        put(EXPLAINED_VARIANCE, s.explained_variance);
        put(GRAD_STEPS, s.grad_steps as f64);
        put(SKIPPED_STEPS, s.skipped_steps as f64);
        put(EPOCHS, s.epochs_run as f64);
        put(LEARNING_RATE, s.actor_learning_rate);
        put(CRITIC_LEARNING_RATE, s.critic_learning_rate);
        self
    }

    /// RND's part of a PPO update's statistics.
    pub fn rnd(&mut self, s: &UpdateStats) -> &mut Self {
        self.put(INTRINSIC_REWARD, s.intrinsic_reward).put(PREDICTION_ERROR, s.prediction_error).put(PREDICTOR_LOSS, s.predictor_loss)
    }

    /// A DDQN update's statistics (the losses only when it took a gradient step); nothing
    /// when no update ran (`s` is the default).
    pub fn ddqn(&mut self, s: &DdqnStats) -> &mut Self {
        if s.grad_steps + s.skipped_steps == 0 {
            return self;
        }
        if s.grad_steps > 0 {
            self.put(TD_LOSS, s.loss).put(Q_VALUES, s.q_mean).put(TARGET_Q, s.target_mean).put(GRAD_NORM, s.grad_norm);
        }
        self.put(GRAD_STEPS, s.grad_steps as f64).put(SKIPPED_STEPS, s.skipped_steps as f64).put(LEARNING_RATE, s.learning_rate)
    }
}

/// Writes a run's metrics into `OUT/metrics/`, adding to every row the update count and the
/// throughput since it opened (steps and updates per second).
pub struct RunMetrics {
    writer: MetricsWriter,
    opened: Instant,
    step0: u64,
    updates0: u64,
}

impl RunMetrics {
    /// The metrics of a run in `out` that stands at `step` steps and `updates` updates (both
    /// 0 when fresh): what the folder holds after `step` is dropped first (a resumed run
    /// writes it again; a fresh one starts empty).
    pub fn open(out: &Path, step: u64, updates: u64) -> Result<Self> {
        let writer = MetricsWriter::continue_from(&out.join(METRICS_DIR), step)?;
        Ok(RunMetrics { writer, opened: Instant::now(), step0: step, updates0: updates })
    }

    /// The folder written to.
    pub fn dir(&self) -> PathBuf {
        self.writer.dir().to_path_buf()
    }

    /// One row at `step` after `updates` updates, with [`names::UPDATES`], [`names::SPS`] and
    /// [`names::UPDATES_PER_S`] added; flushed to both files.
    pub fn write(&mut self, step: u64, updates: u64, row: &Row) -> Result<()> {
        let secs = self.opened.elapsed().as_secs_f64().max(1e-9);
        let mut values: Vec<(&str, f64)> = row.0.iter().map(|(n, v)| (n.as_str(), *v)).collect();
        values.push((UPDATES, updates as f64));
        values.push((SPS, step.saturating_sub(self.step0) as f64 / secs));
        values.push((UPDATES_PER_S, updates.saturating_sub(self.updates0) as f64 / secs));
        self.writer.write(step, &values)?;
        self.writer.flush()?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rows_name_the_statistics_and_the_writer_adds_throughput() {
        let stats = UpdateStats { approx_kl: 0.01, clip_fraction: 0.1, grad_steps: 4, actor_learning_rate: 3e-4, ..Default::default() };
        let mut row = Row::new();
        row.episodes(Some(20.0), 3).ppo("", &stats);
        assert_eq!((row.get(EPISODIC_RETURN), row.get(APPROX_KL), row.get(CLIPFRAC), row.get(LEARNING_RATE)), (Some(20.0), Some(0.01), Some(0.1), Some(3e-4)));
        let mut high = Row::new();
        high.ppo("high/", &UpdateStats::default());
        assert!(high.get("high/losses/explained_variance").is_some() && high.get("high/losses/approx_kl").is_none(), "no losses without a gradient step");
        assert!(Row::new().ddqn(&DdqnStats::default()).0.is_empty(), "no update, no DDQN statistics");
        let dir = std::env::temp_dir().join(format!("devvfs-run-metrics-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let mut m = RunMetrics::open(&dir, 0, 0).unwrap();
        m.write(256, 1, &row).unwrap();
        let (cols, rows) = devvfs_telemetry::metrics::read_csv(&dir.join(METRICS_DIR).join(devvfs_telemetry::metrics::CSV_FILE)).unwrap();
        for name in [APPROX_KL, SPS, UPDATES_PER_S, UPDATES] {
            assert!(cols.iter().any(|c| c == name), "{name} in {cols:?}");
        }
        assert_eq!(rows.len(), 1);
        let _ = std::fs::remove_dir_all(&dir);
    }
}
