//! The MuJoCo environments (MuJoCo 3.17.0 through mujoco-rs): Humanoid-v4 and -v5, and the
//! Humanoid's developmental postures, postural-transition tasks, and the rise tasks of its
//! selector and baselines.

pub mod humanoid;
pub mod humanoid_rise;
pub mod humanoid_tasks;
pub mod postures;
