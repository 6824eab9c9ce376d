//! PPO hyperparameters, named as in the thesis's appendix tables (C.1-E.4) and defaulting to
//! Table C.1 (LunarLander skills), with presets for the other tables and validation that
//! names the offending field and its allowed range.

use devvfs_nets::{Activation, GoalConfig};
use serde::{Deserialize, Serialize};

use crate::error::{LearnerError, Result};
use crate::rnd::RndConfig;

/// The actor-critic's shape (observation and action sizes come from the environment).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NetworkConfig {
    /// "Network architecture": hidden sizes of the actor's base MLP.
    pub hidden: Vec<usize>,
    /// Critic hidden sizes; the actor's when absent.
    #[serde(default)]
    pub critic_hidden: Option<Vec<usize>>,
    pub activation: Activation,
    /// "Network architecture (goal)": goal branch for goal-conditioned skills (Table E.1).
    #[serde(default)]
    pub goal: Option<GoalConfig>,
    #[serde(default)]
    pub log_std_init: f64,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PpoConfig {
    pub network: NetworkConfig,
    pub actor_learning_rate: f64,
    pub critic_learning_rate: f64,
    /// Steps per environment per rollout (thesis "rollout length"; SB3 `n_steps`).
    pub rollout_length: usize,
    pub ppo_epochs: usize,
    /// Samples per gradient step (SB3 `batch_size`, default 64).
    pub minibatch_size: usize,
    pub clip_epsilon: f64,
    pub gamma: f64,
    pub gae_lambda: f64,
    pub entropy_coef: f64,
    pub value_coef: f64,
    pub max_grad_norm: f64,
    /// Clip the value prediction to within this of the old value (SB3 `clip_range_vf`);
    /// `None`: unclipped.
    pub clip_value_loss: Option<f64>,
    pub normalize_advantages: bool,
    /// Anneal both learning rates linearly to 0 over the run (CleanRL `anneal_lr`).
    pub anneal_lr: bool,
    /// Stop an update's epochs early when the approximate KL exceeds this.
    pub target_kl: Option<f64>,
    /// The run fails after this many consecutive gradient steps with a NaN or infinite loss
    /// or gradient (each is skipped).
    pub max_consecutive_bad_updates: u32,
    pub adam_beta1: f64,
    pub adam_beta2: f64,
    pub adam_eps: f64,
    /// Random Network Distillation (the thesis's RND baseline, appendix A; Tables C.5, D.5,
    /// E.5): adds an intrinsic value head and the intrinsic advantage. `None`: plain PPO.
    #[serde(default)]
    pub rnd: Option<RndConfig>,
}

impl Default for PpoConfig {
    fn default() -> Self {
        PpoConfig::lunar_lander_skill()
    }
}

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

    /// Checks every field; the error names the first bad one and its allowed range.
    pub fn validate(&self) -> Result<()> {
        fn bad(field: &'static str, value: impl std::fmt::Display, allowed: &'static str) -> LearnerError {
            LearnerError::Config { field, value: value.to_string(), allowed }
        }
        let pos = |field: &'static str, v: f64, allowed: &'static str| if v.is_finite() && v > 0.0 { Ok(()) } else { Err(bad(field, v, allowed)) };
        let nonneg = |field: &'static str, v: f64| if v.is_finite() && v >= 0.0 { Ok(()) } else { Err(bad(field, v, "a finite number >= 0")) };
        let unit_open = |field: &'static str, v: f64| if v > 0.0 && v < 1.0 { Ok(()) } else { Err(bad(field, v, "0 < value < 1")) };
        if self.network.hidden.is_empty() && self.network.goal.is_none() {
            // a linear policy is allowed; nothing to check
        }
        if let Some(i) = self.network.hidden.iter().position(|&h| h == 0 || h > 1 << 16) {
            return Err(bad("network.hidden", format!("{:?} (entry {i})", self.network.hidden), "sizes in 1..=65536"));
        }
        if let Some(c) = &self.network.critic_hidden {
            if c.iter().any(|&h| h == 0 || h > 1 << 16) {
                return Err(bad("network.critic_hidden", format!("{c:?}"), "sizes in 1..=65536"));
            }
        }
        if let Some(g) = &self.network.goal {
            if g.dim == 0 {
                return Err(bad("network.goal.dim", g.dim, "at least 1 (and less than the observation width)"));
            }
            if g.hidden.iter().any(|&h| h == 0 || h > 1 << 16) {
                return Err(bad("network.goal.hidden", format!("{:?}", g.hidden), "sizes in 1..=65536"));
            }
        }
        if !self.network.log_std_init.is_finite() || self.network.log_std_init.abs() > 20.0 {
            return Err(bad("network.log_std_init", self.network.log_std_init, "a finite number in [-20, 20]"));
        }
        pos("actor_learning_rate", self.actor_learning_rate, "a finite number > 0")?;
        pos("critic_learning_rate", self.critic_learning_rate, "a finite number > 0")?;
        if self.actor_learning_rate > 1.0 {
            return Err(bad("actor_learning_rate", self.actor_learning_rate, "0 < value <= 1"));
        }
        if self.critic_learning_rate > 1.0 {
            return Err(bad("critic_learning_rate", self.critic_learning_rate, "0 < value <= 1"));
        }
        if self.rollout_length == 0 || self.rollout_length > 1 << 24 {
            return Err(bad("rollout_length", self.rollout_length, "1..=16777216"));
        }
        if self.ppo_epochs == 0 || self.ppo_epochs > 1000 {
            return Err(bad("ppo_epochs", self.ppo_epochs, "1..=1000"));
        }
        if self.minibatch_size < 2 {
            return Err(bad("minibatch_size", self.minibatch_size, "at least 2 (advantage normalisation needs two samples)"));
        }
        pos("clip_epsilon", self.clip_epsilon, "a finite number > 0")?;
        if self.clip_epsilon >= 1.0 {
            return Err(bad("clip_epsilon", self.clip_epsilon, "0 < value < 1"));
        }
        if !(self.gamma > 0.0 && self.gamma <= 1.0) {
            return Err(bad("gamma", self.gamma, "0 < value <= 1"));
        }
        if !(self.gae_lambda >= 0.0 && self.gae_lambda <= 1.0) {
            return Err(bad("gae_lambda", self.gae_lambda, "0 <= value <= 1"));
        }
        nonneg("entropy_coef", self.entropy_coef)?;
        pos("value_coef", self.value_coef, "a finite number > 0")?;
        pos("max_grad_norm", self.max_grad_norm, "a finite number > 0")?;
        if let Some(c) = self.clip_value_loss {
            pos("clip_value_loss", c, "a finite number > 0, or null for no clipping")?;
        }
        if let Some(k) = self.target_kl {
            pos("target_kl", k, "a finite number > 0, or null")?;
        }
        if self.max_consecutive_bad_updates == 0 {
            return Err(bad("max_consecutive_bad_updates", 0, "at least 1"));
        }
        unit_open("adam_beta1", self.adam_beta1).or_else(|e| if self.adam_beta1 == 0.0 { Ok(()) } else { Err(e) })?;
        unit_open("adam_beta2", self.adam_beta2)?;
        pos("adam_eps", self.adam_eps, "a finite number > 0")?;
        if let Some(r) = &self.rnd {
            r.validate()?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn presets_are_valid_and_bad_values_name_their_field() {
        for c in [
            PpoConfig::lunar_lander_skill(),
            PpoConfig::lunar_lander_selector(),
            PpoConfig::lunar_lander_baseline(),
            PpoConfig::bipedal_walker_skill(),
            PpoConfig::bipedal_walker_selector(),
            PpoConfig::humanoid_skill(3),
            PpoConfig::humanoid_baseline(),
        ] {
            c.validate().unwrap();
        }
        let c = PpoConfig { gamma: 1.5, ..Default::default() };
        let e = c.validate().unwrap_err().to_string();
        assert!(e.contains("`gamma`") && e.contains("0 < value <= 1"), "{e}");
        let c = PpoConfig { clip_epsilon: f64::NAN, ..Default::default() };
        assert!(c.validate().unwrap_err().to_string().contains("clip_epsilon"));
        // JSON with defaults and unknown fields
        let c: PpoConfig = serde_json::from_str(r#"{"gamma": 0.98}"#).unwrap();
        assert_eq!(c.gamma, 0.98);
        assert_eq!(c.rollout_length, 1024);
        assert!(serde_json::from_str::<PpoConfig>(r#"{"gama": 0.98}"#).is_err());
    }
}

/// `base` with the top-level fields of the JSON object `patch` replaced — the one way a
/// command-line override (`--ppo-json`, `--run-json`, `--ddqn-json`, ...) reaches a config.
/// Unknown fields are refused by the configs' `deny_unknown_fields`; `flag` names the source
/// in the error. `None` returns `base` unchanged.
pub fn with_overrides<T: serde::Serialize + serde::de::DeserializeOwned>(base: T, patch: Option<&str>, flag: &'static str) -> Result<T> {
    let Some(patch) = patch else { return Ok(base) };
    let bad = |value: String| LearnerError::Config { field: flag, value, allowed: "a JSON object of the config's fields" };
    let mut v = serde_json::to_value(&base).map_err(|e| bad(e.to_string()))?;
    let patch: serde_json::Value = serde_json::from_str(patch).map_err(|e| bad(format!("{patch:?}: {e}")))?;
    let serde_json::Value::Object(fields) = patch else { return Err(bad(patch.to_string())) };
    for (k, x) in fields {
        v[k] = x;
    }
    serde_json::from_value(v).map_err(|e| bad(e.to_string()))
}
