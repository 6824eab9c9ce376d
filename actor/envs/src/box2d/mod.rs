//! The Box2D environments (Box2D 2.3.1 through the vendored wrapped2d, computing as Gymnasium's
//! pybox2d 2.3.10 does): LunarLander and BipedalWalker, and the helpers they share; the thesis's
//! hard LunarLander and its tasks; the BipedalWalker terrains and tasks.

pub mod bipedal_walker;
pub mod bipedal_walker_course;
pub mod bipedal_walker_tasks;
pub mod lunar_lander;
pub mod lunar_lander_hard;
pub mod lunar_lander_tasks;
pub mod util;
