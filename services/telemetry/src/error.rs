//! The crate's typed errors: every bad input (a file, a name, a recording) is one of these,
//! never a panic.

use std::path::PathBuf;

#[derive(Debug, thiserror::Error)]
pub enum TelemetryError {
    #[error("{path}: {source}")]
    Io { path: PathBuf, source: std::io::Error },
    /// A metric name that cannot be a CSV column or a TensorBoard tag.
    #[error("metric name {name:?}: {reason}")]
    MetricName { name: String, reason: &'static str },
    /// A metrics or event file that does not read back (bad framing, CRC, header).
    #[error("{path}: {what}")]
    Format { path: PathBuf, what: String },
    /// The MCAP container itself is unreadable (truncated, corrupt, wrong magic).
    #[error("{path}: not a readable MCAP file: {source}")]
    Mcap { path: PathBuf, source: mcap::McapError },
    /// The MCAP file reads, but is not a complete devvfs episode recording.
    #[error("{path}: not a devvfs episode recording: {what}")]
    Recording { path: PathBuf, what: String },
    #[error("environment: {0}")]
    Env(#[from] devvfs_envs::EnvError),
    #[error("policy: {0}")]
    Policy(#[from] devvfs_sampling::options::OptionError),
    #[error("policy network: {0}")]
    Nets(#[from] devvfs_nets::NetsError),
    #[error("recording: {0}")]
    Usage(String),
}

pub type Result<T> = std::result::Result<T, TelemetryError>;

pub(crate) fn io(path: impl Into<PathBuf>) -> impl FnOnce(std::io::Error) -> TelemetryError {
    let path = path.into();
    move |source| TelemetryError::Io { path, source }
}
