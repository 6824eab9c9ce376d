//! The learner's errors: bad configuration, malformed batches, diverged training, and the
//! errors of the networks, environments and metrics files underneath.

#[derive(Debug, thiserror::Error)]
pub enum LearnerError {
    /// A hyperparameter is out of range; `field` is its name in the config.
    #[error("invalid value for `{field}`: {value} (allowed: {allowed})")]
    Config { field: &'static str, value: String, allowed: &'static str },
    /// A rollout batch is inconsistent (lengths, action kind).
    #[error("malformed rollout: {0}")]
    Rollout(String),
    /// Too many consecutive updates had a NaN or infinite loss or gradient.
    #[error("training diverged: {count} consecutive updates had a non-finite loss or gradient (limit {limit})")]
    Diverged { count: u32, limit: u32 },
    /// A checkpoint does not fit this learner.
    #[error("checkpoint: {0}")]
    Checkpoint(String),
    #[error(transparent)]
    Nets(#[from] devvfs_nets::NetsError),
    #[error(transparent)]
    Sampling(#[from] devvfs_sampling::SamplingError),
    #[error("environment: {0}")]
    Env(#[from] devvfs_envs::EnvError),
    /// The run's metrics files could not be written.
    #[error("metrics: {0}")]
    Metrics(#[from] devvfs_telemetry::TelemetryError),
}

pub type Result<T, E = LearnerError> = std::result::Result<T, E>;

impl From<devvfs_core::ConfigError> for LearnerError {
    fn from(e: devvfs_core::ConfigError) -> Self {
        LearnerError::Nets(e.into())
    }
}

impl From<devvfs_core::RolloutError> for LearnerError {
    fn from(e: devvfs_core::RolloutError) -> Self {
        LearnerError::Rollout(e.0)
    }
}
