//! The Box2D environments (Box2D 2.3.1 through the vendored wrapped2d, computing as Gymnasium's
//! pybox2d 2.3.10 does): LunarLander and BipedalWalker, and the helpers they share.

pub mod bipedal_walker;
pub mod lunar_lander;
pub mod util;
