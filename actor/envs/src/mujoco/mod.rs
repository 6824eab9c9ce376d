//! The MuJoCo environments (MuJoCo 3.17.0 through mujoco-rs): Humanoid-v4 and -v5, and the
//! Humanoid's developmental postures.

pub mod humanoid;
pub mod postures;
