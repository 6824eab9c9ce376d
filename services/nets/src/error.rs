//! The errors of this crate: bad shapes, bad configurations and unreadable checkpoints are
//! reported, never panicked on.

use std::path::PathBuf;

/// Everything that can go wrong in devvfs-nets.
#[derive(Debug, thiserror::Error)]
pub enum NetsError {
    /// A network or distribution configuration is invalid; `field` names the setting.
    #[error("invalid configuration `{field}`: {reason}")]
    Config { field: String, reason: String },
    /// Input data does not have the shape the network needs.
    #[error("shape mismatch in {what}: expected {expected}, got {got}")]
    Shape { what: String, expected: String, got: String },
    /// A checkpoint does not fit the network it is loaded into, or is malformed.
    #[error("checkpoint: {0}")]
    Checkpoint(String),
    /// A safetensors file is malformed.
    #[error("safetensors: {0}")]
    SafeTensors(String),
    /// Reading or writing a file failed.
    #[error("{path}: {source}")]
    Io { path: PathBuf, source: std::io::Error },
    /// JSON metadata could not be read or written.
    #[error("{path}: {source}")]
    Json { path: PathBuf, source: serde_json::Error },
    /// The tensor backend failed to produce data.
    #[error("tensor backend: {0}")]
    Backend(String),
}

impl NetsError {
    pub(crate) fn config(field: impl Into<String>, reason: impl Into<String>) -> Self {
        NetsError::Config { field: field.into(), reason: reason.into() }
    }
    pub(crate) fn shape(what: impl Into<String>, expected: impl ToString, got: impl ToString) -> Self {
        NetsError::Shape { what: what.into(), expected: expected.to_string(), got: got.to_string() }
    }
}

pub type Result<T, E = NetsError> = std::result::Result<T, E>;

impl From<devvfs_core::ConfigError> for NetsError {
    fn from(e: devvfs_core::ConfigError) -> Self {
        NetsError::Config { field: e.field, reason: e.reason }
    }
}
