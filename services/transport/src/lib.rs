//! devvfs transport: how rollouts reach the learner and weights reach the actors. One
//! actor-side interface ([`ActorCarrier`]) with an in-process and a gRPC carrier, one
//! learner-side state ([`LearnerHub`]) behind both, and the validated conversion between
//! devvfs-core's `Rollout` / policy weights and the `devvfs.v1` messages.
//!
//! Every rollout, whichever carrier brought it, passes the same checks (run, actor, policy
//! version, shapes, dtypes, finiteness, size); a refusal is a typed [`Rejection`], counted by
//! kind in the learner's status. Queues are bounded: a learner holds at most one rollout per
//! live actor for the policy version it collects for, and at most `max_actors` actors.

pub mod artifacts;
pub mod auth;
pub mod carrier;
#[cfg(feature = "cli")]
pub mod cli;
pub mod codec;
pub mod error;
pub mod grpc;
pub mod hub;
pub mod shm;
pub mod transitions;

pub use artifacts::{Artifact, ArtifactCache, ArtifactInfo};
pub use auth::{AuthConfig, AuthError, ClientAuth, ClientTls, ServerTls, Token};
pub use carrier::{ActorCarrier, Assignment, Delivery, InProcCarrier, WeightsReply};
pub use codec::{PolicySnapshot, RolloutSpec};
pub use error::{RejectKind, Rejection, TransportError};
pub use grpc::{serve, GrpcCarrier};
pub use hub::{HubConfig, HubInit, LearnerHub, Round};
pub use hub::Via;
pub use shm::{serve_shm, ShmCarrier, ShmMode, ShmServer};
pub use carrier::TransitionAck;
pub use transitions::{OffPolicyAssignment, OffPolicyConfig};
pub use devvfs_core::TransitionBatch;
