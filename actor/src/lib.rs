//! devvfs actor: environments with Gymnasium's semantics and the batched rollout the actor runs.
pub mod envs;
pub mod json;
pub mod options;
pub mod render;
