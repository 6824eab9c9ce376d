//! Errors of the transport: typed rejections of what a peer sent (counted by the learner) and
//! failures of the carriers themselves.

use devvfs_proto::v1::RejectReason;

/// Why the learner refused a rollout.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum RejectKind {
    UnknownRun,
    UnknownActor,
    /// Collected under a policy version other than the one the learner collects for now.
    StaleVersion,
    BadShape,
    BadDtype,
    NonFinite,
    Oversized,
    OutOfOrder,
    /// A second rollout of one actor for one policy version.
    Duplicate,
    Incomplete,
}

impl RejectKind {
    pub const ALL: [RejectKind; 10] = [
        RejectKind::UnknownRun,
        RejectKind::UnknownActor,
        RejectKind::StaleVersion,
        RejectKind::BadShape,
        RejectKind::BadDtype,
        RejectKind::NonFinite,
        RejectKind::Oversized,
        RejectKind::OutOfOrder,
        RejectKind::Duplicate,
        RejectKind::Incomplete,
    ];

    pub fn to_proto(self) -> RejectReason {
        match self {
            RejectKind::UnknownRun => RejectReason::UnknownRun,
            RejectKind::UnknownActor => RejectReason::UnknownActor,
            RejectKind::StaleVersion => RejectReason::StaleVersion,
            RejectKind::BadShape => RejectReason::BadShape,
            RejectKind::BadDtype => RejectReason::BadDtype,
            RejectKind::NonFinite => RejectReason::NonFinite,
            RejectKind::Oversized => RejectReason::Oversized,
            RejectKind::OutOfOrder => RejectReason::OutOfOrder,
            RejectKind::Duplicate => RejectReason::Duplicate,
            RejectKind::Incomplete => RejectReason::Incomplete,
        }
    }

    pub fn from_proto(r: RejectReason) -> Option<RejectKind> {
        RejectKind::ALL.into_iter().find(|k| k.to_proto() == r)
    }
}

/// A refused rollout: the kind (counted) and a human-readable detail.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("rollout rejected ({kind:?}): {detail}")]
pub struct Rejection {
    pub kind: RejectKind,
    pub detail: String,
}

impl Rejection {
    pub fn new(kind: RejectKind, detail: impl Into<String>) -> Self {
        Rejection { kind, detail: detail.into() }
    }
}

/// Failures of a carrier.
#[derive(Debug, thiserror::Error)]
pub enum TransportError {
    /// The learner cannot be reached now (connection refused, reset, timed out): retry with
    /// backoff.
    #[error("learner unavailable: {0}")]
    Unavailable(String),
    /// The learner no longer knows this actor (it timed out): register again.
    #[error("the learner does not know this actor (register again)")]
    UnknownActor,
    /// The learner refused a request for good (wrong run, protocol revision, config).
    #[error("learner refused: {0}")]
    Refused(String),
    /// The peer sent something that breaks the protocol.
    #[error("protocol violation: {0}")]
    Protocol(String),
    /// A call was made before `register`.
    #[error("not registered with a learner")]
    NotRegistered,
    #[error("invalid learner address {url:?}: {detail}")]
    BadAddress { url: String, detail: String },
    #[error("server: {0}")]
    Server(String),
    /// A run artifact that could not be fetched, verified or cached (not retried: a wrong
    /// SHA-256 stays wrong).
    #[error("artifact {name:?}: {detail}")]
    Artifact { name: String, detail: String },
    #[error("i/o: {0}")]
    Io(#[from] std::io::Error),
}

impl TransportError {
    /// Whether retrying the same call later may succeed.
    pub fn is_retryable(&self) -> bool {
        matches!(self, TransportError::Unavailable(_))
    }

    pub(crate) fn from_status(s: &tonic::Status) -> Self {
        use tonic::Code;
        match s.code() {
            Code::NotFound => TransportError::UnknownActor,
            // Unauthenticated: wrong or missing credentials, which retrying will not fix.
            Code::InvalidArgument | Code::FailedPrecondition | Code::PermissionDenied | Code::Unauthenticated | Code::Unimplemented | Code::OutOfRange => {
                TransportError::Refused(format!("{:?}: {}", s.code(), s.message()))
            }
            _ => TransportError::Unavailable(format!("{:?}: {}", s.code(), s.message())),
        }
    }
}
