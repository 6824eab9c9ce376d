//! Network shapes as data: what checkpoints' meta.json and the weight broadcast say about a
//! network, validated here without burn (devvfs-nets builds the modules from them).

use serde::{Deserialize, Serialize};

use crate::actions::ActionSpec;
use crate::error::ConfigError;

type Result<T> = std::result::Result<T, ConfigError>;

/// Hidden-layer activations (devvfs-nets computes them; tanh as `2 sigmoid(2x) - 1`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum Activation {
    #[default]
    Tanh,
    Relu,
}

impl Activation {
    /// The gain CleanRL / SB3 give orthogonal initialisation of hidden layers (sqrt 2 for both
    /// activations, as they do).
    pub fn hidden_gain(self) -> f64 {
        std::f64::consts::SQRT_2
    }
}

/// Name and shape of one parameter, as burn holds it (a Linear weight is `[d_in, d_out]`).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ParamInfo {
    pub name: String,
    pub shape: Vec<usize>,
}

impl ParamInfo {
    pub fn numel(&self) -> usize {
        self.shape.iter().product()
    }
}

/// The goal branch of a goal-conditioned network (thesis Table E.1: a goal MLP [32] over the
/// goal vector). The goal is the last `dim` columns of the network input.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct GoalConfig {
    pub dim: usize,
    pub hidden: Vec<usize>,
}

/// The shape of one [`Net`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct NetConfig {
    /// Width of the whole input (observation, then goal if any).
    pub input_dim: usize,
    /// Hidden sizes of the base MLP over the observation part, e.g. [32, 32] or [256].
    pub hidden: Vec<usize>,
    pub activation: Activation,
    /// Goal branch; `None` for a plain MLP.
    #[serde(default)]
    pub goal: Option<GoalConfig>,
    pub output_dim: usize,
    /// Orthogonal-init gain of the head (0.01 for a policy, 1 for a value, as CleanRL).
    pub output_gain: f64,
}

impl NetConfig {
    /// A plain MLP.
    pub fn mlp(input_dim: usize, hidden: &[usize], activation: Activation, output_dim: usize, output_gain: f64) -> Self {
        NetConfig { input_dim, hidden: hidden.to_vec(), activation, goal: None, output_dim, output_gain }
    }

    pub fn validate(&self, field: &str) -> Result<()> {
        if self.input_dim == 0 {
            return Err(ConfigError::new(format!("{field}.input_dim"), "must be at least 1"));
        }
        if self.output_dim == 0 {
            return Err(ConfigError::new(format!("{field}.output_dim"), "must be at least 1"));
        }
        if let Some(i) = self.hidden.iter().position(|&h| h == 0) {
            return Err(ConfigError::new(format!("{field}.hidden[{i}]"), "hidden sizes must be at least 1"));
        }
        if !(self.output_gain.is_finite() && self.output_gain > 0.0) {
            return Err(ConfigError::new(format!("{field}.output_gain"), "must be a finite number > 0"));
        }
        if let Some(g) = &self.goal {
            if g.dim == 0 || g.dim >= self.input_dim {
                return Err(ConfigError::new(
                    format!("{field}.goal.dim"),
                    format!("must be in 1..{} (the input has {} columns)", self.input_dim, self.input_dim),
                ));
            }
            if let Some(i) = g.hidden.iter().position(|&h| h == 0) {
                return Err(ConfigError::new(format!("{field}.goal.hidden[{i}]"), "hidden sizes must be at least 1"));
            }
        }
        Ok(())
    }

    /// Width of the observation part of the input (the input minus the goal).
    pub fn obs_dim(&self) -> usize {
        self.input_dim - self.goal.as_ref().map_or(0, |g| g.dim)
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ActorCriticConfig {
    /// Network input width: the observation, then the goal if `goal` is set.
    pub obs_dim: usize,
    #[serde(default)]
    pub goal: Option<GoalConfig>,
    pub actor_hidden: Vec<usize>,
    pub critic_hidden: Vec<usize>,
    pub activation: Activation,
    pub action: ActionSpec,
    /// Initial log standard deviation of the Gaussian (0 as CleanRL / SB3).
    #[serde(default)]
    pub log_std_init: f64,
    /// Critic outputs: 1 (extrinsic value); 2 adds an intrinsic value head (RND).
    #[serde(default = "one")]
    pub value_heads: usize,
}

fn one() -> usize {
    1
}

impl ActorCriticConfig {
    /// A plain-MLP actor-critic with the same hidden sizes for actor and critic.
    pub fn mlp(obs_dim: usize, hidden: &[usize], activation: Activation, action: ActionSpec) -> Self {
        ActorCriticConfig {
            obs_dim,
            goal: None,
            actor_hidden: hidden.to_vec(),
            critic_hidden: hidden.to_vec(),
            activation,
            action,
            log_std_init: 0.0,
            value_heads: 1,
        }
    }

    pub fn actor_net(&self) -> NetConfig {
        NetConfig {
            input_dim: self.obs_dim,
            hidden: self.actor_hidden.clone(),
            activation: self.activation,
            goal: self.goal.clone(),
            output_dim: self.action.param_dim(),
            output_gain: 0.01,
        }
    }

    pub fn critic_net(&self) -> NetConfig {
        NetConfig {
            input_dim: self.obs_dim,
            hidden: self.critic_hidden.clone(),
            activation: self.activation,
            goal: self.goal.clone(),
            output_dim: self.value_heads,
            output_gain: 1.0,
        }
    }

    pub fn validate(&self) -> Result<()> {
        if self.action.param_dim() == 0 {
            return Err(ConfigError::new("action", "needs at least one action (n or dim >= 1)"));
        }
        if !(1..=8).contains(&self.value_heads) {
            return Err(ConfigError::new("value_heads", "must be in 1..=8"));
        }
        if !self.log_std_init.is_finite() || self.log_std_init.abs() > 20.0 {
            return Err(ConfigError::new("log_std_init", "must be a finite number in [-20, 20]"));
        }
        self.actor_net().validate("actor")?;
        self.critic_net().validate("critic")
    }
}

