//! PPO hyperparameters, named as in the thesis's appendix tables (C.1-E.4) and defaulting to
//! Table C.1 (LunarLander skills; the tables themselves are in [`crate::presets`]), with
//! validation that names the offending field and its allowed range.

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
    /// The hidden layers' activation (the tables' "activation"; tanh in all of them).
    pub activation: Activation,
    /// "Network architecture (goal)": goal branch for goal-conditioned skills (Table E.1).
    #[serde(default)]
    pub goal: Option<GoalConfig>,
    /// Initial log sigma of the Gaussian policy's state-independent standard deviation.
    #[serde(default)]
    pub log_std_init: f64,
}

/// PPO hyperparameters (thesis section 2.1.2; Schulman et al. 2017, whose symbols the field
/// docs give), named as the thesis's tables name them, with SB3's name where it differs.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PpoConfig {
    /// The actor-critic's shape ("network architecture", activation, goal branch).
    pub network: NetworkConfig,
    /// "Actor learning rate": Adam's step size alpha for the policy (and its log sigma).
    pub actor_learning_rate: f64,
    /// "Critic learning rate": Adam's step size alpha for the value function.
    pub critic_learning_rate: f64,
    /// T, steps per environment per rollout (thesis "rollout length"; SB3 `n_steps`).
    pub rollout_length: usize,
    /// K, passes over each rollout ("PPO epochs"; SB3 `n_epochs`).
    pub ppo_epochs: usize,
    /// M, samples per gradient step (SB3 `batch_size`, default 64).
    pub minibatch_size: usize,
    /// epsilon, the clip range of the probability ratio r in L^CLIP (SB3 `clip_range`).
    pub clip_epsilon: f64,
    /// gamma, the discount factor.
    pub gamma: f64,
    /// lambda of generalised advantage estimation (SB3 `gae_lambda`).
    pub gae_lambda: f64,
    /// c_2, the weight of the entropy bonus S[pi] (SB3 `ent_coef`).
    pub entropy_coef: f64,
    /// c_1, the weight of the value loss L^VF = 0.5 (V - R)^2 (SB3's `vf_coef` weighs
    /// (V - R)^2 without the 0.5, so SB3's 0.5 is 1 here).
    pub value_coef: f64,
    /// The global L2 norm the gradient is clipped to ("max gradient norm").
    pub max_grad_norm: f64,
    /// Clip the value prediction to within this of the old value (SB3 `clip_range_vf`);
    /// `None`: unclipped.
    pub clip_value_loss: Option<f64>,
    /// Normalise the advantages A within each minibatch to mean 0 and (sample) std 1.
    pub normalize_advantages: bool,
    /// Anneal both learning rates linearly to 0 over the run (CleanRL `anneal_lr`).
    pub anneal_lr: bool,
    /// Early stopping (SB3 `target_kl`): after an epoch whose mean approx_kl over its
    /// gradient steps ([`crate::UpdateStats::approx_kl`]) exceeds this, the update's remaining
    /// epochs are skipped (SB3 checks every minibatch against 1.5 x this, CleanRL the last
    /// minibatch's KL after each epoch). `None`: every update runs `ppo_epochs` epochs.
    pub target_kl: Option<f64>,
    /// The run fails after this many consecutive gradient steps with a NaN or infinite loss
    /// or gradient (each is skipped).
    pub max_consecutive_bad_updates: u32,
    /// beta_1, Adam's decay rate of the gradient's first moment.
    pub adam_beta1: f64,
    /// beta_2, Adam's decay rate of the gradient's second moment.
    pub adam_beta2: f64,
    /// Adam's epsilon in the denominator (1e-5, as SB3 and CleanRL set it for PPO).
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

impl PpoConfig {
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
