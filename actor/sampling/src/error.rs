//! What can go wrong while sampling: a bad run setting, a malformed batch, an unreadable
//! collector state, and the errors of the networks and environments underneath.

#[derive(Debug, thiserror::Error)]
pub enum SamplingError {
    /// A run setting is out of range; `field` is its name in the config.
    #[error("invalid value for `{field}`: {value} (allowed: {allowed})")]
    Config { field: &'static str, value: String, allowed: &'static str },
    /// A batch is inconsistent (lengths, action kind).
    #[error("malformed rollout: {0}")]
    Rollout(String),
    /// A checkpointed collector state does not fit this collector.
    #[error("checkpoint: {0}")]
    Checkpoint(String),
    #[error(transparent)]
    Nets(#[from] devvfs_nets::NetsError),
    #[error("environment: {0}")]
    Env(#[from] EnvError),
}

use devvfs_envs::EnvError;

impl From<devvfs_core::RolloutError> for SamplingError {
    fn from(e: devvfs_core::RolloutError) -> Self {
        SamplingError::Rollout(e.0)
    }
}

pub type Result<T, E = SamplingError> = std::result::Result<T, E>;
