//! devvfs core: the types every layer of the stack shares, with no burn, no physics and no
//! networking, so that transport, environments, samplers and algorithms agree on one shape.
//!
//! - [`Space`]: a Gymnasium space (one type for environments, checkpoints and recordings).
//! - [`ActionSpec`], [`Actions`]: an action distribution's family and a batch of actions.
//! - [`NetConfig`], [`ActorCriticConfig`], [`Activation`], [`ParamInfo`]: network shapes as
//!   checkpoints and the weight broadcast describe them (the burn modules are in devvfs-nets).
//! - [`Rollout`]: the on-policy batch (with GAE); [`TransitionBatch`] / [`Transition`]: the
//!   off-policy one (DDQN steps, SMDP option transitions).
//! - [`json`]: floats that survive JSON (NaN and infinities); [`canvas`]: the PNG rasteriser.

pub mod actions;
pub mod canvas;
pub mod error;
#[cfg(any(test, feature = "fixtures"))]
pub mod fixtures;
pub mod json;
pub mod net_config;
pub mod rollout;
pub mod space;
pub mod transitions;

pub use actions::{ActionSpec, Actions};
pub use canvas::{Canvas, Rgb};
pub use error::{ConfigError, RolloutError};
pub use net_config::{Activation, ActorCriticConfig, GoalConfig, NetConfig, ParamInfo};
pub use rollout::{IntrinsicStream, Rollout};
pub use space::Space;
pub use transitions::{Transition, TransitionBatch};
