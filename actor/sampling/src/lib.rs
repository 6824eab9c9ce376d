//! devvfs sampling: what steps environments with a policy, shared by the in-process trainers
//! and the distributed actor (which links no trainer).
//!
//! - [`collector::Collector`]: PPO rollouts from a `VecEnv` (normalisation, reward scaling,
//!   RND's intrinsic values), with [`collector::RunConfig`] and a checkpointable state.
//! - [`episodes::EpisodeWindow`]: training episodes' returns and the window of the last 100.
//! - [`epsilon_greedy`]: Q-network acting and one-step transitions (DDQN).
//! - [`options`]: the VFS option layer: frozen skills as options, Z(s) from their critics.
//! - [`selector_spec::SelectorSpec`]: a selector's skills and option settings as data, and the
//!   one maker of its option environments.

pub mod collector;
pub mod episodes;
pub mod epsilon_greedy;
pub mod error;
pub mod options;
pub mod selector_spec;

pub use collector::{Collector, CollectorState, EnvStateJson, ReturnNormalizer, RunConfig};
pub use devvfs_core::IntrinsicStream;
pub use episodes::EpisodeWindow;
pub use epsilon_greedy::{act_epsilon_greedy, argmax, epsilon_greedy, q_values, step_transition};
pub use error::{Result, SamplingError};
pub use selector_spec::SelectorSpec;
