//! devvfs-proto: the wire contract between learner and actors (package `devvfs.v1`, see
//! `proto/devvfs/v1/runtime.proto`; the orchestrator's status API in `orchestrator.proto`), generated with prost (messages) and tonic (service).

/// Generated types of `devvfs.v1`.
pub mod v1 {
    tonic::include_proto!("devvfs.v1");
}

/// Revision of the v1 wire protocol this build speaks; a learner refuses other revisions.
/// 2: actors keep an `Attach` stream open (liveness by connection, not only by heartbeat).
/// 3: assignments carry an artifact manifest (`GetArtifact`): a selector's skill checkpoints
/// travel from the learner instead of being read at the learner's paths.
/// 4: a run that normalises observations publishes its normaliser after the network's
/// parameters (`obs_norm.mean`, `.var`, `.clip_eps`); actors act under it and send raw
/// observations and rewards, which the learner normalises and scales.
/// 5: rollouts of RND runs carry the intrinsic stream (`TrajectoryChunk.intrinsic_*`).
pub const PROTOCOL_VERSION: u32 = 5;
