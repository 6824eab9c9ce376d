//! devvfs-proto: the wire contract between learner and actors (package `devvfs.v1`, see
//! `proto/devvfs/v1/runtime.proto`; the orchestrator's status API in `orchestrator.proto`), generated with prost (messages) and tonic (service).

/// Generated types of `devvfs.v1`.
pub mod v1 {
    tonic::include_proto!("devvfs.v1");
}

/// Revision of the v1 wire protocol this build speaks; a learner refuses other revisions.
pub const PROTOCOL_VERSION: u32 = 1;
