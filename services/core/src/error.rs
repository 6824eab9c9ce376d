//! The two ways core data can be wrong: a configuration field out of range, or a batch whose
//! arrays do not have the lengths its sizes promise.

/// An invalid configuration; `field` names the setting (e.g. `actor.hidden[0]`).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("invalid configuration `{field}`: {reason}")]
pub struct ConfigError {
    pub field: String,
    pub reason: String,
}

impl ConfigError {
    pub fn new(field: impl Into<String>, reason: impl Into<String>) -> Self {
        ConfigError { field: field.into(), reason: reason.into() }
    }
}

/// A malformed rollout (empty, arrays of the wrong length, mixed action kinds).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{0}")]
pub struct RolloutError(pub String);
