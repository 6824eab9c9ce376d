//! DDQN's hyperparameters ([`DdqnConfig`], the thesis's Tables C.3 / D.3 / E.3) and the
//! settings they are made of: the Q-network's shape and initialisation, the regression loss,
//! what the target-sync period counts. Validation names the offending field and its range;
//! the table presets are `DdqnConfig::lunar_lander_selector` and its siblings.

use devvfs_nets::Activation;
use serde::{Deserialize, Serialize};

use crate::error::{LearnerError, Result};

/// The regression loss on the TD error `Q(s, a) - y`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum DdqnLoss {
    /// Smooth L1 with delta 1: `0.5 d^2` for `|d| <= 1`, `|d| - 0.5` beyond (SB3's DQN).
    #[default]
    Huber,
    /// `d^2`, the thesis's `L_DDQN` (CleanRL's `dqn.py`).
    Mse,
}

/// The Q-network's shape: an MLP over the observation with one output per action.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct QNetworkConfig {
    /// "Network architecture": hidden sizes, e.g. [16, 16].
    pub hidden: Vec<usize>,
    /// The hidden layers' activation (ReLU in the tables).
    pub activation: Activation,
    /// Weight initialisation.
    #[serde(default)]
    pub init: QInit,
}

/// How a Q-network's weights are drawn.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum QInit {
    /// PyTorch's `nn.Linear` default (uniform in ±1/sqrt(fan_in), biases too), as SB3's and
    /// CleanRL's DQN.
    #[default]
    Torch,
    /// Orthogonal (gain sqrt 2 hidden, 1 head), zero biases: `Net::new`'s init, as PPO.
    Orthogonal,
}

/// What [`DdqnConfig::target_sync_period`] counts.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum TargetSyncUnit {
    /// Transitions observed (SB3's `target_update_interval`, the thesis's tables). When
    /// `train_frequency` transitions pass between updates, a period shorter than that syncs
    /// at most once per update: the target only moves between updates.
    #[default]
    Transitions,
    /// Gradient steps taken (skipped steps not counted): the target also moves within an
    /// update of many gradient steps.
    GradientSteps,
}

/// DDQN hyperparameters, named as in the thesis's Tables C.3 / D.3 / E.3 and defaulting to
/// Table C.3 (LunarLander selector). Settings the tables do not list take SB3's DQN
/// defaults, noted per field; symbols as in van Hasselt et al. (2016).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DdqnConfig {
    /// The online (theta) and target (theta^-) Q-networks' shape ("network architecture").
    pub network: QNetworkConfig,
    /// "Learning rate": Adam's step size alpha.
    pub learning_rate: f64,
    /// Anneal the learning rate linearly to 0 over the run's transition budget (as
    /// [`crate::PpoConfig::anneal_lr`]; not in the tables, off).
    pub anneal_lr: bool,
    /// "Batch size": transitions per gradient step, sampled uniformly with replacement.
    pub batch_size: usize,
    /// "Replay buffer size": the newest transitions kept (SB3 `buffer_size`).
    pub replay_buffer_size: usize,
    /// Discount factor gamma; an SMDP transition of `tau` steps is discounted by gamma^tau.
    pub gamma: f64,
    /// "Updates per option": gradient steps per update (SB3 `gradient_steps`).
    pub updates_per_option: usize,
    /// Transitions between updates (SB3 `train_freq`; not in the tables, 1: an update after
    /// every option).
    pub train_frequency: usize,
    /// Transitions before the first update, acted on uniformly at random (not in the
    /// tables; SB3's default 100).
    pub learning_starts: u64,
    /// epsilon at the start of the linear schedule ("epsilon start"; SB3
    /// `exploration_initial_eps`).
    pub epsilon_start: f64,
    /// epsilon once the schedule ends ("epsilon end"; SB3 `exploration_final_eps`).
    pub epsilon_end: f64,
    /// Fraction of the run's transition budget over which epsilon decays linearly.
    pub epsilon_decay_fraction: f64,
    /// Transitions (or gradient steps, see `target_sync_unit`) between syncs of the target
    /// network to the online one (Tables D.3 / E.3: 1000; Table C.3 lists none: 25, see
    /// docs/DECISIONS.md).
    pub target_sync_period: u64,
    /// What `target_sync_period` counts (default transitions, as SB3 and the tables).
    pub target_sync_unit: TargetSyncUnit,
    /// Each sync sets `target <- tau * online + (1 - tau) * target`: 1 is the hard copy (the
    /// tables, SB3's default); below 1 Polyak averaging (SB3 `tau`).
    pub target_update_tau: f64,
    /// The regression loss on the TD error Q(s, a) - y (default Huber, as SB3).
    pub loss: DdqnLoss,
    /// Global gradient-norm clip (SB3's default 10); `None`: unclipped.
    pub max_grad_norm: Option<f64>,
    /// The run fails after this many consecutive gradient steps with a NaN or infinite loss
    /// or gradient (each is skipped).
    pub max_consecutive_bad_updates: u32,
    /// beta_1, Adam's decay rate of the gradient's first moment (0.9, PyTorch's default).
    pub adam_beta1: f64,
    /// beta_2, Adam's decay rate of the gradient's second moment (0.999, PyTorch's default).
    pub adam_beta2: f64,
    /// 1e-8: PyTorch's Adam default, which SB3's DQN uses.
    pub adam_eps: f64,
}

impl Default for DdqnConfig {
    fn default() -> Self {
        DdqnConfig::lunar_lander_selector()
    }
}


impl DdqnConfig {
    /// Checks every field; the error names the first bad one and its allowed range.
    pub fn validate(&self) -> Result<()> {
        fn bad(field: &'static str, value: impl std::fmt::Display, allowed: &'static str) -> LearnerError {
            LearnerError::Config { field, value: value.to_string(), allowed }
        }
        let unit = |field: &'static str, v: f64| if (0.0..=1.0).contains(&v) { Ok(()) } else { Err(bad(field, v, "0 <= value <= 1")) };
        if self.network.hidden.iter().any(|&h| h == 0 || h > 1 << 16) {
            return Err(bad("network.hidden", format!("{:?}", self.network.hidden), "sizes in 1..=65536"));
        }
        if !(self.learning_rate.is_finite() && self.learning_rate > 0.0 && self.learning_rate <= 1.0) {
            return Err(bad("learning_rate", self.learning_rate, "0 < value <= 1"));
        }
        if self.batch_size == 0 || self.batch_size > 1 << 20 {
            return Err(bad("batch_size", self.batch_size, "1..=1048576"));
        }
        if self.replay_buffer_size == 0 || self.replay_buffer_size > crate::replay::MAX_VALUES {
            return Err(bad("replay_buffer_size", self.replay_buffer_size, "1..=1073741824"));
        }
        if !(self.gamma > 0.0 && self.gamma <= 1.0) {
            return Err(bad("gamma", self.gamma, "0 < value <= 1"));
        }
        if self.updates_per_option == 0 || self.updates_per_option > 1 << 16 {
            return Err(bad("updates_per_option", self.updates_per_option, "1..=65536"));
        }
        if self.train_frequency == 0 || self.train_frequency > 1 << 24 {
            return Err(bad("train_frequency", self.train_frequency, "1..=16777216"));
        }
        unit("epsilon_start", self.epsilon_start)?;
        unit("epsilon_end", self.epsilon_end)?;
        unit("epsilon_decay_fraction", self.epsilon_decay_fraction)?;
        if self.target_sync_period == 0 {
            return Err(bad("target_sync_period", 0, "at least 1"));
        }
        if !(self.target_update_tau > 0.0 && self.target_update_tau <= 1.0) {
            return Err(bad("target_update_tau", self.target_update_tau, "0 < value <= 1"));
        }
        if let Some(c) = self.max_grad_norm {
            if !(c.is_finite() && c > 0.0) {
                return Err(bad("max_grad_norm", c, "a finite number > 0, or null for no clipping"));
            }
        }
        if self.max_consecutive_bad_updates == 0 {
            return Err(bad("max_consecutive_bad_updates", 0, "at least 1"));
        }
        if !(0.0..1.0).contains(&self.adam_beta1) {
            return Err(bad("adam_beta1", self.adam_beta1, "0 <= value < 1"));
        }
        if !(self.adam_beta2 > 0.0 && self.adam_beta2 < 1.0) {
            return Err(bad("adam_beta2", self.adam_beta2, "0 < value < 1"));
        }
        if !(self.adam_eps.is_finite() && self.adam_eps > 0.0) {
            return Err(bad("adam_eps", self.adam_eps, "a finite number > 0"));
        }
        Ok(())
    }

    /// Epsilon after `step` of `total_steps` transitions (SB3's `get_linear_fn`).
    pub fn epsilon_at(&self, step: u64, total_steps: u64) -> f64 {
        let decay = self.epsilon_decay_fraction * total_steps as f64;
        if decay <= 0.0 {
            return self.epsilon_end;
        }
        let progress = (step as f64 / decay).min(1.0);
        self.epsilon_start + (self.epsilon_end - self.epsilon_start) * progress
    }
}


#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn epsilon_schedule_is_linear_then_flat() {
        let c = DdqnConfig { epsilon_start: 1.0, epsilon_end: 0.1, epsilon_decay_fraction: 0.5, ..Default::default() };
        assert_eq!(c.epsilon_at(0, 1000), 1.0);
        assert!((c.epsilon_at(250, 1000) - 0.55).abs() < 1e-12);
        assert!((c.epsilon_at(500, 1000) - 0.1).abs() < 1e-12);
        assert!((c.epsilon_at(900, 1000) - 0.1).abs() < 1e-12);
        let c = DdqnConfig { epsilon_decay_fraction: 0.0, epsilon_end: 0.2, ..Default::default() };
        assert_eq!(c.epsilon_at(0, 1000), 0.2);
    }
}
