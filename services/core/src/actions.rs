//! Action distributions' families and batches of actions, shared by the networks that produce
//! them, the rollouts that store them and the carriers that ship them.

use serde::{Deserialize, Serialize};

/// The action distribution's family and size.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub enum ActionSpec {
    /// Categorical over 0..n.
    Discrete { n: usize },
    /// Diagonal Gaussian over R^dim (the environment clips to its bounds).
    Gaussian { dim: usize },
}

impl ActionSpec {
    /// Columns of the actor's output: logits or means.
    pub fn param_dim(&self) -> usize {
        match *self {
            ActionSpec::Discrete { n } => n,
            ActionSpec::Gaussian { dim } => dim,
        }
    }
}

/// A batch of actions: indices (Discrete) or `batch * dim` values, row-major (Gaussian).
#[derive(Clone, Debug, PartialEq)]
pub enum Actions {
    Discrete(Vec<u32>),
    /// `batch * dim`, row-major.
    Continuous(Vec<f32>),
}

