//! The thesis's hard LunarLander (section 5.1.1): the helipad on an elevated platform, the lander
//! resting on the ground to its left at reset. It is LunarLander-v3's own code in another
//! [`Scene`] (Gymnasium's physics, 4 discrete actions, the 8-dim observation relative to the
//! platform's top); the thesis used LunarLander-v2, which Gymnasium 1.4 no longer has.
//!
//! `LunarLanderHard-v0` keeps Gymnasium's reward and termination as they are (its shaping now
//! pulls toward the platform's top, and coming to rest anywhere, the start included, ends it
//! with +100): it is the geometry alone. The tasks trained on it are in `lunar_lander_tasks.rs`.
//! Lengths are Box2D's world units (the viewport is 20 x 13.33; 30 pixels each).

use super::lunar_lander::{LunarLander, LunarLanderConfig, Platform, Scene, Start, SCALE, VIEWPORT_H, VIEWPORT_W};
use crate::registry::lunar_lander_entry;
use crate::spec::{defaults_of, typed, Build, EnvSpec, KwargsSchema};
use crate::{EnvError, TimeLimit};
use serde::{Deserialize, Serialize};

/// The bare variant's id.
pub const HARD_ID: &str = "LunarLanderHard-v0";
/// The bare variant's episode limit: LunarLander-v3's.
pub const HARD_MAX_EPISODE_STEPS: u64 = 1000;

/// The viewport's width and height in world units (Gymnasium's `W`, `H`).
pub const WORLD_W: f64 = VIEWPORT_W / SCALE;
pub const WORLD_H: f64 = VIEWPORT_H / SCALE;

/// The hard variant's physics and geometry (the keyword arguments every hard id takes). The
/// thesis gives no geometry; the defaults are docs/DECISIONS.md's ("LunarLander hard variant").
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct HardLanderConfig {
    /// Gymnasium's `gravity`, `enable_wind`, `wind_power`, `turbulence_power`.
    pub gravity: f64,
    pub enable_wind: bool,
    pub wind_power: f64,
    pub turbulence_power: f64,
    /// The flat ground's height.
    pub ground_y: f64,
    /// The platform's centre x, width, and height above the ground (its top is the helipad).
    pub platform_x: f64,
    pub platform_width: f64,
    pub platform_height: f64,
    /// Where the lander rests on the ground at reset (its hull's centre x).
    pub start_x: f64,
}

impl Default for HardLanderConfig {
    fn default() -> Self {
        let gym = LunarLanderConfig::default();
        HardLanderConfig {
            gravity: gym.gravity,
            enable_wind: gym.enable_wind,
            wind_power: gym.wind_power,
            turbulence_power: gym.turbulence_power,
            ground_y: 3.0,
            platform_x: WORLD_W / 2.0,
            platform_width: 4.0,
            platform_height: 3.0,
            start_x: 3.0,
        }
    }
}

impl HardLanderConfig {
    /// Gymnasium's arguments (discrete actions: the thesis's 4).
    pub fn gymnasium(&self) -> LunarLanderConfig {
        LunarLanderConfig {
            continuous: false,
            gravity: self.gravity,
            enable_wind: self.enable_wind,
            wind_power: self.wind_power,
            turbulence_power: self.turbulence_power,
        }
    }

    /// The platform's top: the helipad's height.
    pub fn pad_y(&self) -> f64 {
        self.ground_y + self.platform_height
    }

    /// The scene with `start` (the bare variant's is [`Start::Resting`] at `start_x`).
    pub fn scene(&self, start: Start) -> Result<Scene, EnvError> {
        if !(self.platform_height.is_finite() && self.platform_height > 0.0) {
            return Err(EnvError::Config(format!("platform_height is {}; it must be positive", self.platform_height)));
        }
        let scene = Scene {
            flat_ground: Some(self.ground_y),
            platform: Some(Platform { center_x: self.platform_x, width: self.platform_width, top_y: self.pad_y() }),
            start,
        };
        scene.validate()?;
        self.gymnasium().validate()?;
        Ok(scene)
    }

    /// The bare variant's start: resting on the ground at `start_x`.
    pub fn resting_start(&self) -> Start {
        Start::Resting { x: self.start_x }
    }

    /// `LunarLanderHard-v0` without its time limit.
    pub fn build(&self) -> Result<LunarLander, EnvError> {
        LunarLander::with_scene(self.gymnasium(), self.scene(self.resting_start())?, HARD_ID)
    }

    /// `LunarLanderHard-v0` as `make` builds it: in LunarLander-v3's 1000-step `TimeLimit`.
    pub fn make(&self) -> Result<TimeLimit<LunarLander>, EnvError> {
        Ok(TimeLimit::new(self.build()?, HARD_MAX_EPISODE_STEPS))
    }
}

/// The bare variant's entry: Gymnasium's reward and termination on the new geometry, so no
/// success rule (coming to rest on the ground at the start already earns Gymnasium's +100).
pub const HARD_SPEC: EnvSpec = lunar_lander_entry(
    HARD_ID,
    HARD_MAX_EPISODE_STEPS,
    None,
    KwargsSchema { defaults: || defaults_of(&HardLanderConfig::default(), &[]), ..KwargsSchema::NONE },
    |k| {
        let c: HardLanderConfig = typed(k)?;
        c.scene(c.resting_start())?;
        Ok(Build::new(move || c.build()))
    },
);
