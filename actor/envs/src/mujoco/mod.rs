//! The MuJoCo environments (MuJoCo 3.17.0 through mujoco-rs): Humanoid-v4 and -v5, and the
//! Humanoid's developmental postures and postural-transition tasks.

pub mod humanoid;
pub mod humanoid_tasks;
pub mod postures;
