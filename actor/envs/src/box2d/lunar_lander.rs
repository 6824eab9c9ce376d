//! Gymnasium 1.4.0's `LunarLander-v3` (discrete) and its continuous variant, on Box2D through
//! `wrapped2d`: the rocket-landing task, step for step as Gymnasium computes it.
//!
//! # Fidelity notes
//!
//! * Same random draws, in Gymnasium's order: on `reset`, 12 terrain heights, the initial force
//!   (x then y), with wind the two wind/torque offsets, then the reset's internal no-op step;
//!   on every step 2 dispersion draws before anything else, whatever the action.
//! * Same Box2D world: a fresh world per reset (as Gymnasium since v3), bodies, fixtures and joints
//!   created in Gymnasium's order with the same parameters, `Step(1/50, 180, 60)`.
//! * Python's float64 arithmetic is reproduced operation for operation (the same association
//!   order), and values are rounded to f32 exactly where pybox2d hands them to Box2D. The
//!   observation is computed in f64 from Box2D's f32 values and then cast to f32; the reward
//!   stays f64. Trigonometry (`sin`, `cos`, `tanh`) goes to the same C library Python uses.
//! * pybox2d's `revoluteJointDef(bodyA=.., bodyB=..)` sets `referenceAngle` to the bodies' angle
//!   difference at creation (the legs' ±0.05), which plain Box2D leaves at 0; we do the same.
//! * Gymnasium's particles are not simulated. Gymnasium creates them only when a `render_mode` is
//!   set (`gym.make` without one, as in training and in the reference rollouts, makes none), and
//!   even then they cannot reach the lander: their filter collides with the ground only, islands
//!   do not propagate through the static ground, and a particle's time-of-impact sub-step moves
//!   only the particle; the lander's island is solved with the same bodies, constraints and order.
//! * Box2D: crates.io's `wrapped2d` 0.4.2 bundles Box2D 2.3.1, Gymnasium's pybox2d 2.3.10 bundles
//!   2.3.0. On LunarLander's code paths they differ in one line, `b2Sweep::Advance` (continuous
//!   collision: `c0 += beta * (c - c0)` against 2.3.0's `c0 = (1 - beta) * c0 + beta * c`, the same
//!   for the angle), so every time-of-impact event (a leg or the hull hitting the ground fast)
//!   left an f32-rounding difference that contacts amplified. The workspace builds the copy in
//!   `third_party/wrapped2d`, altered to 2.3.0's formula (see its PYBOX2D.md); with it the
//!   fidelity test's rollouts match Gymnasium bit for bit.
//!
//! # State layout (`SimState::data`, all f64)
//!
//! The physical snapshot, indices 0..36 ([`STATE_LEN`]):
//!
//! | index  | value                                                                   |
//! |--------|-------------------------------------------------------------------------|
//! | 0..11  | terrain: smoothed heights `smooth_y[0..11]` at x = 0, 2, ..., 20        |
//! | 11..17 | lander: position x, y (body origin), angle, velocity x, y (centre of mass), angular velocity |
//! | 17..23 | leg 0 (Gymnasium's `legs[0]`, the one at +x): the same six values       |
//! | 23..29 | leg 1: the same six values                                              |
//! | 29     | awake (1 or 0; lander and legs are one island and sleep together)       |
//! | 30     | game_over (1 or 0)                                                      |
//! | 31, 32 | ground contact of leg 0, leg 1 (1 or 0)                                 |
//! | 33     | prev_shaping                                                            |
//! | 34, 35 | wind_idx, torque_idx (wind offsets; 0 without wind)                     |
//!
//! then, for an episode that started with `reset` (and has run at most 1000 steps), the replay
//! section:
//!
//! | index   | value                                                                  |
//! |---------|------------------------------------------------------------------------|
//! | 36..40  | the random stream as the episode's reset found it (after seeding): PCG64 state, four 32-bit words, least significant first |
//! | 40..44  | its increment, the same way                                            |
//! | 44, 45  | its buffered 32-bit half: present (1 or 0), value                      |
//! | 46      | n, the number of steps taken since the reset                           |
//! | 47..    | n actions, two values each: (main, lateral) after clipping, or (discrete action, 0) |
//!
//! The current random stream goes in `SimState::rng`. `state()` before the first reset has empty
//! `data`, which `set_state` refuses.
//!
//! # Restoring
//!
//! Box2D keeps more than the snapshot: the contacts' and joints' warm-start impulses, the
//! broad-phase tree and contact order, each body's sleep timer. None of it can be read or written
//! through `wrapped2d`, so `set_state` rebuilds the episode instead: it replays the reset and the
//! logged actions (at most 1000 steps, about 15 ms), and keeps the result if it arrives bit for bit
//! at the snapshot and the random stream; the restored environment then continues exactly as the
//! original would. Otherwise (a state without the replay section, edited values, another
//! configuration) it builds a fresh world from the snapshot alone: positions and angles exact,
//! each body's centre of mass recomputed from its origin (within an f32 rounding), warm starts and
//! sleep timers from zero; the state round-trip test measures how far that drifts.
//!
//! # Scenes
//!
//! [`LunarLander::with_scene`] builds the same environment in another [`Scene`]: flat ground,
//! a static platform whose top is the helipad, another start. The physics, the action's effect,
//! the observation (relative to the helipad, now the platform's top) and Gymnasium's reward and
//! termination are the same code; [`Scene::GYMNASIUM`] is Gymnasium's own scene. The hard
//! variant and its tasks (`lunar_lander_hard.rs`, `lunar_lander_tasks.rs`) are built on it.

use crate::rng::{NumpyRng, RngState};
use devvfs_core::canvas::Canvas;
use crate::{check_action, check_obs_buffer, Action, Env, EnvError, SimState, Space, Step, TimeLimit};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use wrapped2d::b2;
use wrapped2d::dynamics::world::callbacks::ContactAccess;
use wrapped2d::user_data::NoUserData;

// Gymnasium's constants, with its types (Python floats or ints; all exact in f64).
pub const FPS: f64 = 50.0;
/// World units per pixel of Gymnasium's 600x400 viewport.
pub const SCALE: f64 = 30.0;
const MAIN_ENGINE_POWER: f64 = 13.0;
const SIDE_ENGINE_POWER: f64 = 0.6;
const INITIAL_RANDOM: f64 = 1000.0;
const LANDER_POLY: [(f64, f64); 6] =
    [(-14.0, 17.0), (-17.0, 0.0), (-17.0, -10.0), (17.0, -10.0), (17.0, 0.0), (14.0, 17.0)];
const LEG_AWAY: f64 = 20.0;
const LEG_DOWN: f64 = 18.0;
const LEG_W: f64 = 2.0;
const LEG_H: f64 = 8.0;
const LEG_SPRING_TORQUE: f64 = 40.0;
const SIDE_ENGINE_HEIGHT: f64 = 14.0;
const SIDE_ENGINE_AWAY: f64 = 12.0;
const MAIN_ENGINE_Y_LOCATION: f64 = 4.0;
/// Gymnasium's viewport, in pixels.
pub const VIEWPORT_W: f64 = 600.0;
pub const VIEWPORT_H: f64 = 400.0;
/// Number of terrain points (Gymnasium's `CHUNKS`).
pub const CHUNKS: usize = 11;
const MAX_EPISODE_STEPS: u64 = 1000;
/// Actions kept per episode for an exact restore (a `make` episode never exceeds it).
const LOG_CAPACITY: usize = MAX_EPISODE_STEPS as usize;
/// Values before the logged actions in the replay section (see the module documentation).
const REPLAY_HEADER: usize = 11;

const W: f64 = VIEWPORT_W / SCALE;
const H: f64 = VIEWPORT_H / SCALE;

/// The state vector's length (see the module documentation).
pub const STATE_LEN: usize = 36;

type World = b2::World<NoUserData>;

/// Gymnasium's `LunarLander` constructor arguments (rendering aside), with its defaults.
#[derive(Clone, Debug, PartialEq)]
pub struct LunarLanderConfig {
    /// `Box(-1, 1, (2,))` actions (main throttle, lateral throttle) instead of `Discrete(4)`.
    pub continuous: bool,
    /// Gravity along y; Gymnasium requires -12 < gravity < 0.
    pub gravity: f64,
    pub enable_wind: bool,
    /// Largest wind force; Gymnasium recommends 0..=20 (it only warns outside).
    pub wind_power: f64,
    /// Largest turbulence torque; Gymnasium recommends 0..=2 (it only warns outside).
    pub turbulence_power: f64,
}

impl Default for LunarLanderConfig {
    fn default() -> Self {
        LunarLanderConfig {
            continuous: false,
            gravity: -10.0,
            enable_wind: false,
            wind_power: 15.0,
            turbulence_power: 1.5,
        }
    }
}

impl LunarLanderConfig {
    /// Gymnasium's checks: `gravity` in (-12, 0) is required (Gymnasium asserts it). Wind and
    /// turbulence powers outside their recommended ranges are accepted as Gymnasium accepts them
    /// (with a warning there); only non-finite values are refused, since they would turn the
    /// physics into NaN.
    pub fn validate(&self) -> Result<(), EnvError> {
        if !(-12.0 < self.gravity && self.gravity < 0.0) {
            return Err(EnvError::Config(format!("gravity is {}; LunarLander needs -12 < gravity < 0", self.gravity)));
        }
        if !self.wind_power.is_finite() {
            return Err(EnvError::Config(format!(
                "wind_power is {}; it must be finite (recommended 0..=20)",
                self.wind_power
            )));
        }
        if !self.turbulence_power.is_finite() {
            return Err(EnvError::Config(format!(
                "turbulence_power is {}; it must be finite (recommended 0..=2)",
                self.turbulence_power
            )));
        }
        Ok(())
    }
}

/// Where an episode's world and start differ from Gymnasium's (see the module documentation).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Scene {
    /// Every terrain point at this height instead of Gymnasium's hills (Gymnasium flattens the
    /// five under its helipad); the 12 height draws are made all the same, so the random stream
    /// runs as Gymnasium's does.
    pub flat_ground: Option<f64>,
    /// A static box standing on the ground, which the lander can land on, collide with and crash
    /// into; its top is then the helipad (flags, observation reference, Gymnasium's shaping).
    pub platform: Option<Platform>,
    pub start: Start,
}

impl Scene {
    /// Gymnasium's scene: random terrain, the helipad on it, the lander dropped from the top.
    pub const GYMNASIUM: Scene = Scene { flat_ground: None, platform: None, start: Start::Gymnasium };

    /// Finite coordinates, a platform of positive size inside the viewport.
    pub fn validate(&self) -> Result<(), EnvError> {
        let bad = |what: &str, v: f64| Err(EnvError::Config(format!("{what} is {v}")));
        if let Some(y) = self.flat_ground {
            if !(y.is_finite() && 0.0 < y && y < H) {
                return bad("the ground's height (must be inside the viewport, 0..13.33)", y);
            }
        }
        if let Some(p) = self.platform {
            if !(p.width.is_finite() && p.width > 0.0) {
                return bad("the platform's width (must be positive)", p.width);
            }
            if !(p.center_x.is_finite() && p.center_x - p.width / 2.0 >= 0.0 && p.center_x + p.width / 2.0 <= W) {
                return bad("the platform's centre x (the platform must fit in the viewport, 0..20)", p.center_x);
            }
            if !(p.top_y.is_finite() && 0.0 < p.top_y && p.top_y < H) {
                return bad("the platform's top (must be inside the viewport, 0..13.33)", p.top_y);
            }
        }
        match self.start {
            Start::Gymnasium => Ok(()),
            Start::Resting { x } => {
                if x.is_finite() && 0.0 < x && x < W {
                    Ok(())
                } else {
                    bad("the resting start's x (must be inside the viewport, 0..20)", x)
                }
            }
            Start::Airborne { x, y, noise_x, noise_y, noise_vx, noise_vy } => {
                for (what, v) in [
                    ("the airborne start's noise_x", noise_x),
                    ("the airborne start's noise_y", noise_y),
                    ("the airborne start's noise_vx", noise_vx),
                    ("the airborne start's noise_vy", noise_vy),
                ] {
                    if !(v.is_finite() && v >= 0.0) {
                        return bad(&format!("{what} (must be finite and >= 0)"), v);
                    }
                }
                if !(x.is_finite() && 0.0 < x - noise_x && x + noise_x < W) {
                    return bad("the airborne start's x (x +- noise_x must be inside the viewport, 0..20)", x);
                }
                // Below the surface is allowed: such a draw starts at rest (see `Start::Airborne`).
                if !(y.is_finite() && y + noise_y < H) {
                    return bad("the airborne start's y (y + noise_y must be below the viewport's top, 13.33)", y);
                }
                Ok(())
            }
        }
    }

    /// Where the observation's x and y are 0 (world units): the viewport's centre line, and
    /// `LEG_DOWN / SCALE` above the helipad (a lander resting on the pad is close to it).
    pub fn observation_origin(&self) -> (f64, f64) {
        (VIEWPORT_W / SCALE / 2.0, self.helipad().2 + LEG_DOWN / SCALE)
    }

    /// The helipad: (x1, x2, y) of its surface (the platform's top, else Gymnasium's).
    pub fn helipad(&self) -> (f64, f64, f64) {
        match self.platform {
            Some(p) => (p.center_x - p.width / 2.0, p.center_x + p.width / 2.0, p.top_y),
            None => (chunk_x(CHUNKS / 2 - 1), chunk_x(CHUNKS / 2 + 1), H / 4.0),
        }
    }
}

/// A platform: a static box from y = 0 up to `top_y`, `width` wide around `center_x` (world units).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Platform {
    pub center_x: f64,
    pub width: f64,
    pub top_y: f64,
}

/// How an episode starts.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Start {
    /// Gymnasium's: at the top centre with the legs beside the hull, pushed by a random force.
    Gymnasium,
    /// At rest on whatever is below `x` (ground or platform): placed upright, the legs in their
    /// landed pose (at their joint limits) on the surface, at zero velocity, then left to settle
    /// for a few steps before the reset's own step; no random draw.
    Resting { x: f64 },
    /// In the air, upright, the legs in their landed pose, the hull's origin drawn uniformly from
    /// `x ± noise_x` then `y ± noise_y` (two draws, where Gymnasium draws its force); a height
    /// below resting on the surface there is raised to it (the draw starts at rest). The
    /// velocity (world units per second, hull and legs alike) is zero, or where `noise_vx` or
    /// `noise_vy` is above 0 drawn from `± noise_vx` then `± noise_vy` (two more draws).
    Airborne { x: f64, y: f64, noise_x: f64, noise_y: f64, noise_vx: f64, noise_vy: f64 },
}

/// The lander as a task sees it after a step: Box2D's values (world units, centre-of-mass velocity).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LanderStatus {
    /// The hull's origin.
    pub x: f64,
    pub y: f64,
    pub angle: f64,
    pub vx: f64,
    pub vy: f64,
    pub leg_contact: [bool; 2],
    /// The hull touched something (Gymnasium's crash).
    pub game_over: bool,
    pub awake: bool,
}

/// Contact flags written by the Box2D contact listener (Gymnasium's `ContactDetector`).
#[derive(Default)]
struct ContactFlags {
    game_over: AtomicBool,
    leg_contact: [AtomicBool; 2],
}

struct ContactDetector {
    lander: b2::BodyHandle,
    legs: [b2::BodyHandle; 2],
    flags: Arc<ContactFlags>,
}

impl b2::ContactListener<NoUserData> for ContactDetector {
    fn begin_contact(&mut self, c: ContactAccess<NoUserData>) {
        let (a, b) = (c.body_a.handle(), c.body_b.handle());
        if self.lander == a || self.lander == b {
            self.flags.game_over.store(true, Ordering::Relaxed);
        }
        for i in 0..2 {
            if self.legs[i] == a || self.legs[i] == b {
                self.flags.leg_contact[i].store(true, Ordering::Relaxed);
            }
        }
    }

    fn end_contact(&mut self, c: ContactAccess<NoUserData>) {
        let (a, b) = (c.body_a.handle(), c.body_b.handle());
        for i in 0..2 {
            if self.legs[i] == a || self.legs[i] == b {
                self.flags.leg_contact[i].store(false, Ordering::Relaxed);
            }
        }
    }
}

/// One body's exported state: origin position, angle, centre-of-mass velocity, angular velocity.
#[derive(Clone, Copy, Debug, PartialEq)]
struct BodyState {
    x: f32,
    y: f32,
    angle: f32,
    vx: f32,
    vy: f32,
    omega: f32,
}

/// The live episode: the Box2D world and Gymnasium's episode variables.
struct Sim {
    world: World,
    lander: b2::BodyHandle,
    legs: [b2::BodyHandle; 2],
    flags: Arc<ContactFlags>,
    smooth_y: [f64; CHUNKS],
    /// The observation's height reference: the helipad's surface (`Scene::helipad`).
    helipad_y: f64,
    prev_shaping: Option<f64>,
    wind_idx: i64,
    torque_idx: i64,
    /// The random stream as this episode's reset found it, and the (clipped) actions stepped
    /// since: enough to rebuild the episode exactly (see `set_state`).
    start_rng: RngState,
    log: Vec<[f32; 2]>,
    /// False once the episode outgrew `LOG_CAPACITY` (the log then stops, to keep steps free of
    /// allocation, and `state()` exports the physical snapshot alone).
    log_complete: bool,
}

impl Sim {
    /// Gymnasium's state vector (f64, from Box2D's f32 values); writes its f32 cast into `obs`.
    fn observe(&self, obs: &mut [f32]) -> [f64; 8] {
        let lander = self.world.body(self.lander);
        let pos = *lander.position();
        let vel = *lander.linear_velocity();
        let helipad_y = self.helipad_y;
        let state = [
            (pos.x as f64 - VIEWPORT_W / SCALE / 2.0) / (VIEWPORT_W / SCALE / 2.0),
            (pos.y as f64 - (helipad_y + LEG_DOWN / SCALE)) / (VIEWPORT_H / SCALE / 2.0),
            vel.x as f64 * (VIEWPORT_W / SCALE / 2.0) / FPS,
            vel.y as f64 * (VIEWPORT_H / SCALE / 2.0) / FPS,
            lander.angle() as f64,
            20.0 * lander.angular_velocity() as f64 / FPS,
            if self.flags.leg_contact[0].load(Ordering::Relaxed) { 1.0 } else { 0.0 },
            if self.flags.leg_contact[1].load(Ordering::Relaxed) { 1.0 } else { 0.0 },
        ];
        for (o, s) in obs.iter_mut().zip(state.iter()) {
            *o = *s as f32;
        }
        state
    }
}

/// World-space shapes for a renderer (Box2D's f32 coordinates; multiply by [`SCALE`] for
/// Gymnasium's pixels, y up).
#[derive(Clone, Debug, PartialEq)]
pub struct LunarLanderGeometry {
    /// The terrain surface `(x, y)` at the chunk boundaries, left to right; the moon is the
    /// region below it (down to y = 0), the sky above (Gymnasium's `sky_polys`).
    pub terrain: [[f32; 2]; CHUNKS],
    /// The lander's hull, counter-clockwise.
    pub lander: [[f32; 2]; 6],
    /// The two legs' boxes, counter-clockwise.
    pub legs: [[[f32; 2]; 4]; 2],
    pub leg_contact: [bool; 2],
    /// The helipad spans `helipad_x1..helipad_x2` at height `helipad_y`; Gymnasium draws a flag
    /// at each end, a pole `flag_height` tall.
    pub helipad_x1: f32,
    pub helipad_x2: f32,
    pub helipad_y: f32,
    pub flag_height: f32,
    /// The platform's box (counter-clockwise from bottom left), in scenes that have one.
    pub platform: Option<[[f32; 2]; 4]>,
}

/// Gymnasium's `LunarLander` (see the module documentation).
pub struct LunarLander {
    config: LunarLanderConfig,
    scene: Scene,
    /// The id of a scene other than Gymnasium's (`None`: Gymnasium's id).
    scene_id: Option<&'static str>,
    physics_clock: crate::PhysicsClock,
    observation_space: Space,
    action_space: Space,
    rng: NumpyRng,
    seeded: bool,
    sim: Option<Sim>,
}

// SAFETY: the Box2D world (raw pointers into C++ memory) and its contact listener are owned by this
// value alone and reached only through `&mut self` / `&self`; nothing is shared with another value
// or tied to a thread (Box2D has no thread-local or global mutable state), so moving the whole
// environment to another thread is sound.
unsafe impl Send for LunarLander {}

/// The action after Gymnasium's checks and clipping.
#[derive(Clone, Copy)]
enum Act {
    Discrete(u32),
    /// `np.clip(action, -1, 1).astype(np.float64)`.
    Continuous([f64; 2]),
}

#[inline]
fn v2(x: f64, y: f64) -> b2::Vec2 {
    b2::Vec2 { x: x as f32, y: y as f32 }
}

impl LunarLander {
    pub fn new(config: LunarLanderConfig) -> Result<Self, EnvError> {
        Self::build_env(config, Scene::GYMNASIUM, None)
    }

    /// The environment in another scene (see the module documentation), under its own id.
    pub fn with_scene(config: LunarLanderConfig, scene: Scene, id: &'static str) -> Result<Self, EnvError> {
        scene.validate()?;
        Self::build_env(config, scene, Some(id))
    }

    pub fn scene(&self) -> &Scene {
        &self.scene
    }

    /// Starts the next resets from `start` instead (the geometry stays); checked like a scene's.
    pub fn set_start(&mut self, start: Start) -> Result<(), EnvError> {
        let scene = Scene { start, ..self.scene };
        scene.validate()?;
        self.scene = scene;
        Ok(())
    }

    /// The lander's position, velocity and contacts; `None` before the first reset.
    pub fn lander_status(&self) -> Option<LanderStatus> {
        let sim = self.sim.as_ref()?;
        let b = Self::body_state(&sim.world, sim.lander);
        Some(LanderStatus {
            x: b.x as f64,
            y: b.y as f64,
            angle: b.angle as f64,
            vx: b.vx as f64,
            vy: b.vy as f64,
            leg_contact: [0, 1].map(|i| sim.flags.leg_contact[i].load(Ordering::Relaxed)),
            game_over: sim.flags.game_over.load(Ordering::Relaxed),
            awake: sim.world.body(sim.lander).is_awake(),
        })
    }

    fn build_env(config: LunarLanderConfig, scene: Scene, scene_id: Option<&'static str>) -> Result<Self, EnvError> {
        config.validate()?;
        let low = vec![-2.5, -2.5, -10.0, -10.0, (-2.0 * std::f64::consts::PI) as f32, -10.0, -0.0, -0.0];
        let high = vec![2.5, 2.5, 10.0, 10.0, (2.0 * std::f64::consts::PI) as f32, 10.0, 1.0, 1.0];
        let action_space = if config.continuous { Space::uniform_box(2, -1.0, 1.0) } else { Space::Discrete { n: 4 } };
        Ok(LunarLander {
            physics_clock: crate::PhysicsClock::default(),
            config,
            scene,
            scene_id,
            observation_space: Space::Box { low, high },
            action_space,
            rng: NumpyRng::from_seed(0),
            seeded: false,
            sim: None,
        })
    }

    /// `gym.make("LunarLander-v3", ...)`: the environment in a 1000-step `TimeLimit`.
    pub fn make(config: LunarLanderConfig) -> Result<TimeLimit<LunarLander>, EnvError> {
        Ok(TimeLimit::new(LunarLander::new(config)?, MAX_EPISODE_STEPS))
    }

    pub fn config(&self) -> &LunarLanderConfig {
        &self.config
    }

    /// Advances the Box2D world as one `step` does (`Step(1/50, 180, 60)`, contact flags updated),
    /// with no wind, no engine impulse, no random draw and no observation: Box2D's cost alone, for
    /// benchmarks. Does nothing before the first reset.
    pub fn step_physics_only(&mut self) {
        if let Some(sim) = self.sim.as_mut() {
            sim.world.step((1.0 / FPS) as f32, 6 * 30, 2 * 30);
        }
    }

    /// The shapes a renderer draws, in world coordinates; `None` before the first reset.
    pub fn geometry(&self) -> Option<LunarLanderGeometry> {
        let sim = self.sim.as_ref()?;
        let mut terrain = [[0f32; 2]; CHUNKS];
        for (i, p) in terrain.iter_mut().enumerate() {
            *p = [chunk_x(i) as f32, sim.smooth_y[i] as f32];
        }
        let lander_xf = sim.world.body(sim.lander).transform().clone();
        let mut lander = [[0f32; 2]; 6];
        for (p, &(x, y)) in lander.iter_mut().zip(LANDER_POLY.iter()) {
            let v = &lander_xf * v2(x / SCALE, y / SCALE);
            *p = [v.x, v.y];
        }
        let mut legs = [[[0f32; 2]; 4]; 2];
        let helipad = self.scene.helipad();
        let (hw, hh) = (LEG_W / SCALE, LEG_H / SCALE);
        for (leg, &handle) in legs.iter_mut().zip(sim.legs.iter()) {
            let xf = sim.world.body(handle).transform().clone();
            for (p, (sx, sy)) in leg.iter_mut().zip([(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)]) {
                let v = &xf * v2(sx * hw, sy * hh);
                *p = [v.x, v.y];
            }
        }
        Some(LunarLanderGeometry {
            terrain,
            lander,
            legs,
            leg_contact: [0, 1].map(|i| sim.flags.leg_contact[i].load(Ordering::Relaxed)),
            helipad_x1: helipad.0 as f32,
            helipad_x2: helipad.1 as f32,
            helipad_y: helipad.2 as f32,
            flag_height: (50.0 / SCALE) as f32,
            platform: self.scene.platform.map(|p| {
                let (x1, x2) = (p.center_x - p.width / 2.0, p.center_x + p.width / 2.0);
                [[x1, 0.0], [x2, 0.0], [x2, p.top_y], [x1, p.top_y]].map(|q| q.map(|v| v as f32))
            }),
        })
    }

    /// Builds Gymnasium's world: moon, lander (and the initial force, drawn here), legs, joints.
    /// `bodies` gives the lander's and legs' states for a restore; `None` makes a new episode
    /// (drawing the initial force and, with wind, the wind offsets, as Gymnasium's reset does).
    fn build(&mut self, smooth_y: [f64; CHUNKS], bodies: Option<&[BodyState; 3]>) -> Sim {
        let mut world = World::new(&v2(0.0, self.config.gravity));

        // The moon: a static body with the y = 0 edge (default fixture: friction 0.2), then the ten
        // terrain edges (friction 0.1), in this order.
        let moon = world.create_body(&b2::BodyDef { body_type: b2::BodyType::Static, ..b2::BodyDef::new() });
        {
            let mut moon = world.body_mut(moon);
            let edge = b2::EdgeShape::new_with(&v2(0.0, 0.0), &v2(W, 0.0));
            moon.create_fixture(&edge, &mut b2::FixtureDef::new());
            for i in 0..CHUNKS - 1 {
                let edge = b2::EdgeShape::new_with(&v2(chunk_x(i), smooth_y[i]), &v2(chunk_x(i + 1), smooth_y[i + 1]));
                moon.create_fixture(
                    &edge,
                    &mut b2::FixtureDef { density: 0.0, friction: 0.1, ..b2::FixtureDef::new() },
                );
            }
        }

        if let Some(p) = self.scene.platform {
            // After the moon (Gymnasium's bodies keep their order), before the lander.
            let platform = world.create_body(&b2::BodyDef { body_type: b2::BodyType::Static, ..b2::BodyDef::new() });
            let (x1, x2) = (p.center_x - p.width / 2.0, p.center_x + p.width / 2.0);
            let shape = b2::PolygonShape::new_with(&[v2(x1, 0.0), v2(x2, 0.0), v2(x2, p.top_y), v2(x1, p.top_y)]);
            let mut def = b2::FixtureDef { density: 0.0, friction: 0.1, ..b2::FixtureDef::new() };
            world.body_mut(platform).create_fixture(&shape, &mut def);
        }

        // Gymnasium's start, or the scene's (drawn here, where Gymnasium draws nothing).
        let landed_legs = bodies.is_none() && self.scene.start != Start::Gymnasium;
        let mut initial_velocity = None;
        let (initial_x, initial_y) = match (bodies, self.scene.start) {
            (None, Start::Resting { x }) => (x, self.resting_y(x, &smooth_y)),
            (None, Start::Airborne { x, y, noise_x, noise_y, noise_vx, noise_vy }) => {
                let x = x + self.rng.uniform(-noise_x, noise_x);
                let y = (y + self.rng.uniform(-noise_y, noise_y)).max(self.resting_y(x, &smooth_y));
                if noise_vx > 0.0 || noise_vy > 0.0 {
                    let vx = self.rng.uniform(-noise_vx, noise_vx);
                    initial_velocity = Some(v2(vx, self.rng.uniform(-noise_vy, noise_vy)));
                }
                (x, y)
            }
            _ => (VIEWPORT_W / SCALE / 2.0, VIEWPORT_H / SCALE),
        };
        let start = |i: usize, x: f64, y: f64, angle: f64| match bodies {
            Some(b) => (b[i].x, b[i].y, b[i].angle),
            None => (x as f32, y as f32, angle as f32),
        };

        let (x, y, angle) = start(0, initial_x, initial_y, 0.0);
        let lander = world.create_body(&b2::BodyDef {
            body_type: b2::BodyType::Dynamic,
            position: b2::Vec2 { x, y },
            angle,
            ..b2::BodyDef::new()
        });
        {
            let verts: Vec<b2::Vec2> = LANDER_POLY.iter().map(|&(x, y)| v2(x / SCALE, y / SCALE)).collect();
            let shape = b2::PolygonShape::new_with(&verts);
            let mut def = b2::FixtureDef {
                density: 5.0,
                friction: 0.1,
                restitution: 0.0,
                filter: b2::Filter { category_bits: 0x0010, mask_bits: 0x001, group_index: 0 },
                ..b2::FixtureDef::new()
            };
            world.body_mut(lander).create_fixture(&shape, &mut def);
        }

        let (mut wind_idx, mut torque_idx) = (0, 0);
        if bodies.is_none() {
            if self.scene.start == Start::Gymnasium {
                let fx = self.rng.uniform(-INITIAL_RANDOM, INITIAL_RANDOM);
                let fy = self.rng.uniform(-INITIAL_RANDOM, INITIAL_RANDOM);
                world.body_mut(lander).apply_force_to_center(&v2(fx, fy), true);
            }
            if self.config.enable_wind {
                wind_idx = self.rng.integers(-9999, 9999);
                torque_idx = self.rng.integers(-9999, 9999);
            }
        }

        let mut legs = [lander; 2];
        for (k, i) in [-1.0f64, 1.0].into_iter().enumerate() {
            let (x, y, angle) = if landed_legs {
                let (dx, dy, angle) = landed_leg(i);
                start(1 + k, initial_x + dx, initial_y + dy, angle)
            } else {
                start(1 + k, initial_x - i * LEG_AWAY / SCALE, initial_y, i * 0.05)
            };
            let leg = world.create_body(&b2::BodyDef {
                body_type: b2::BodyType::Dynamic,
                position: b2::Vec2 { x, y },
                angle,
                ..b2::BodyDef::new()
            });
            let shape = b2::PolygonShape::new_box((LEG_W / SCALE) as f32, (LEG_H / SCALE) as f32);
            let mut def = b2::FixtureDef {
                density: 1.0,
                restitution: 0.0,
                filter: b2::Filter { category_bits: 0x0020, mask_bits: 0x001, group_index: 0 },
                ..b2::FixtureDef::new()
            };
            world.body_mut(leg).create_fixture(&shape, &mut def);
            let mut rjd = b2::RevoluteJointDef::new(lander, leg);
            // pybox2d's revoluteJointDef(bodyA=.., bodyB=..) sets referenceAngle to
            // bodyB.angle - bodyA.angle at creation: the leg's initial angle (the lander starts at 0).
            // A restore keeps that creation-time value, not the current angles.
            rjd.reference_angle = ((i * 0.05) as f32 as f64 - 0.0f32 as f64) as f32;
            rjd.local_anchor_a = v2(0.0, 0.0);
            rjd.local_anchor_b = v2(i * LEG_AWAY / SCALE, LEG_DOWN / SCALE);
            rjd.enable_motor = true;
            rjd.enable_limit = true;
            rjd.max_motor_torque = LEG_SPRING_TORQUE as f32;
            rjd.motor_speed = (0.3 * i) as f32;
            if i < 0.0 {
                rjd.lower_angle = (0.9 - 0.5) as f32;
                rjd.upper_angle = 0.9f64 as f32;
            } else {
                rjd.lower_angle = -0.9f64 as f32;
                rjd.upper_angle = (-0.9 + 0.5) as f32;
            }
            world.create_joint(&rjd);
            legs[k] = leg;
        }

        // Velocities after the fixtures: Box2D shifts a body's linear velocity when a fixture moves
        // its centre of mass while it spins.
        if let Some(v) = initial_velocity {
            for handle in [lander, legs[0], legs[1]] {
                world.body_mut(handle).set_linear_velocity(&v);
            }
        }
        if let Some(b) = bodies {
            for (handle, s) in [lander, legs[0], legs[1]].into_iter().zip(b.iter()) {
                let mut body = world.body_mut(handle);
                body.set_linear_velocity(&b2::Vec2 { x: s.vx, y: s.vy });
                body.set_angular_velocity(s.omega);
            }
        }

        let flags = Arc::new(ContactFlags::default());
        // Gymnasium installs its listener before creating the bodies; contacts only begin inside
        // Step, so installing it now is the same.
        world.set_contact_listener(Box::new(ContactDetector { lander, legs, flags: flags.clone() }));
        Sim {
            world,
            lander,
            legs,
            flags,
            smooth_y,
            helipad_y: self.scene.helipad().2,
            prev_shaping: None,
            wind_idx,
            torque_idx,
            start_rng: self.rng.state(),
            log: Vec::with_capacity(LOG_CAPACITY),
            log_complete: true,
        }
    }

    /// Gymnasium's `step` body, after the action's checks. Returns (reward, terminated).
    fn advance(&mut self, act: Act, obs: &mut [f32]) -> (f64, bool) {
        let config = &self.config;
        let rng = &mut self.rng;
        let sim = self.sim.as_mut().expect("advance is only called on a live episode");
        let legs_touch =
            sim.flags.leg_contact[0].load(Ordering::Relaxed) || sim.flags.leg_contact[1].load(Ordering::Relaxed);
        let mut lander = sim.world.body_mut(sim.lander);

        if config.enable_wind && !legs_touch {
            // tanh(sin(2 k x) + sin(pi k x)), k = 0.01, as Gymnasium evaluates it.
            let w = sim.wind_idx as f64;
            let wind_mag = ((0.02 * w).sin() + (std::f64::consts::PI * 0.01 * w).sin()).tanh() * config.wind_power;
            sim.wind_idx += 1;
            lander.apply_force_to_center(&v2(wind_mag, 0.0), true);
            let t = sim.torque_idx as f64;
            let torque_mag =
                ((0.02 * t).sin() + (std::f64::consts::PI * 0.01 * t).sin()).tanh() * config.turbulence_power;
            sim.torque_idx += 1;
            lander.apply_torque(torque_mag as f32, true);
        }

        let angle = lander.angle() as f64;
        let tip = (angle.sin(), angle.cos());
        let side = (-tip.1, tip.0);
        let dispersion = [rng.uniform(-1.0, 1.0) / SCALE, rng.uniform(-1.0, 1.0) / SCALE];
        let pos = *lander.position();
        let (px, py) = (pos.x as f64, pos.y as f64);

        let main = match act {
            Act::Continuous(a) if a[0] > 0.0 => Some((a[0].clamp(0.0, 1.0) + 1.0) * 0.5),
            Act::Discrete(2) => Some(1.0),
            _ => None,
        };
        let mut m_power = 0.0;
        if let Some(power) = main {
            m_power = power;
            let ox = tip.0 * (MAIN_ENGINE_Y_LOCATION / SCALE + 2.0 * dispersion[0]) + side.0 * dispersion[1];
            let oy = -tip.1 * (MAIN_ENGINE_Y_LOCATION / SCALE + 2.0 * dispersion[0]) - side.1 * dispersion[1];
            let impulse_pos = v2(px + ox, py + oy);
            lander.apply_linear_impulse(
                &v2(-ox * MAIN_ENGINE_POWER * m_power, -oy * MAIN_ENGINE_POWER * m_power),
                &impulse_pos,
                true,
            );
        }

        let lateral = match act {
            // np.sign(a) is ±1 here since |a| > 0.5; np.clip(|a|, 0.5, 1).
            Act::Continuous(a) if a[1].abs() > 0.5 => Some((a[1].signum(), a[1].abs().clamp(0.5, 1.0))),
            Act::Discrete(a @ (1 | 3)) => Some((a as f64 - 2.0, 1.0)),
            _ => None,
        };
        let mut s_power = 0.0;
        if let Some((direction, power)) = lateral {
            s_power = power;
            let ox = tip.0 * dispersion[0] + side.0 * (3.0 * dispersion[1] + direction * SIDE_ENGINE_AWAY / SCALE);
            let oy = -tip.1 * dispersion[0] - side.1 * (3.0 * dispersion[1] + direction * SIDE_ENGINE_AWAY / SCALE);
            let impulse_pos = v2(px + ox - tip.0 * 17.0 / SCALE, py + oy + tip.1 * SIDE_ENGINE_HEIGHT / SCALE);
            lander.apply_linear_impulse(
                &v2(-ox * SIDE_ENGINE_POWER * s_power, -oy * SIDE_ENGINE_POWER * s_power),
                &impulse_pos,
                true,
            );
        }
        drop(lander);

        self.physics_clock.time(|| sim.world.step((1.0 / FPS) as f32, 6 * 30, 2 * 30));

        let state = sim.observe(obs);

        let shaping = -100.0 * (state[0] * state[0] + state[1] * state[1]).sqrt()
            - 100.0 * (state[2] * state[2] + state[3] * state[3]).sqrt()
            - 100.0 * state[4].abs()
            + 10.0 * state[6]
            + 10.0 * state[7];
        let mut reward = match sim.prev_shaping {
            Some(prev) => shaping - prev,
            None => 0.0,
        };
        sim.prev_shaping = Some(shaping);
        reward -= m_power * 0.30;
        reward -= s_power * 0.03;

        let mut terminated = false;
        if sim.flags.game_over.load(Ordering::Relaxed) || state[0].abs() >= 1.0 {
            terminated = true;
            reward = -100.0;
        }
        if !sim.world.body(sim.lander).is_awake() {
            terminated = true;
            reward = 100.0;
        }
        (reward, terminated)
    }

    /// Gymnasium's reset after the seeding: terrain, world, the internal no-op step.
    fn begin_episode(&mut self, obs: &mut [f32]) {
        let start_rng = self.rng.state();
        // Terrain: 12 heights drawn (the helipad's five then overwritten), smoothed with
        // Python's wrap-around at i = 0 (height[-1] is height[11]).
        let mut height = [0f64; CHUNKS + 1];
        for h in height.iter_mut() {
            *h = self.rng.uniform(0.0, H / 2.0);
        }
        let helipad_y = H / 4.0;
        for h in &mut height[CHUNKS / 2 - 2..=CHUNKS / 2 + 2] {
            *h = helipad_y;
        }
        let mut smooth_y = [0f64; CHUNKS];
        for (i, s) in smooth_y.iter_mut().enumerate() {
            let prev = height[(i + CHUNKS) % (CHUNKS + 1)];
            *s = 0.33 * (prev + height[i] + height[i + 1]);
        }
        if let Some(y) = self.scene.flat_ground {
            smooth_y = [y; CHUNKS];
        }
        let mut sim = self.build(smooth_y, None);
        if let Start::Resting { .. } = self.scene.start {
            // Let the weight settle onto the legs (no engine, no random draw), so the episode
            // starts at rest rather than in the contacts' first-step transient.
            for _ in 0..SETTLE_STEPS {
                sim.world.step((1.0 / FPS) as f32, 6 * 30, 2 * 30);
            }
        }
        sim.start_rng = start_rng;
        self.sim = Some(sim);
        self.advance(Act::Discrete(0), obs);
    }

    fn act(&self, a: [f32; 2]) -> Act {
        if self.config.continuous {
            Act::Continuous([a[0].clamp(-1.0, 1.0) as f64, a[1].clamp(-1.0, 1.0) as f64])
        } else {
            Act::Discrete(a[0] as u32)
        }
    }

    /// The physical part of `state()` (indices 0..STATE_LEN).
    fn snapshot(sim: &Sim, data: &mut Vec<f64>) {
        data.extend_from_slice(&sim.smooth_y);
        for handle in [sim.lander, sim.legs[0], sim.legs[1]] {
            let b = Self::body_state(&sim.world, handle);
            data.extend([b.x, b.y, b.angle, b.vx, b.vy, b.omega].map(f64::from));
        }
        let bit = |b: bool| if b { 1.0 } else { 0.0 };
        data.push(bit(sim.world.body(sim.lander).is_awake()));
        data.push(bit(sim.flags.game_over.load(Ordering::Relaxed)));
        data.push(bit(sim.flags.leg_contact[0].load(Ordering::Relaxed)));
        data.push(bit(sim.flags.leg_contact[1].load(Ordering::Relaxed)));
        data.push(sim.prev_shaping.unwrap_or(0.0));
        data.push(sim.wind_idx as f64);
        data.push(sim.torque_idx as f64);
    }

    /// Rebuilds the episode from its reset's random stream and its actions. Returns whether it
    /// arrived at exactly `snapshot` and `rng` (the environment is rebuilt either way).
    fn replay(
        &mut self,
        start_rng: RngState,
        actions: &[[f32; 2]],
        snapshot: &[f64],
        rng: RngState,
        obs: &mut [f32],
    ) -> bool {
        self.rng = NumpyRng::from_state(start_rng);
        self.begin_episode(obs);
        for &a in actions {
            let act = self.act(a);
            self.advance(act, obs);
            let sim = self.sim.as_mut().expect("begin_episode made an episode");
            sim.log.push(a);
        }
        let sim = self.sim.as_ref().expect("begin_episode made an episode");
        let mut replayed = Vec::with_capacity(STATE_LEN);
        Self::snapshot(sim, &mut replayed);
        // Bit for bit (`to_bits`, so that -0.0 and 0.0 differ as they would in Box2D).
        replayed.len() == snapshot.len()
            && replayed.iter().zip(snapshot).all(|(a, b)| a.to_bits() == b.to_bits())
            && self.rng.state() == rng
    }

    /// The replay section of a state (after the physical snapshot): `None` if there is none.
    #[allow(clippy::type_complexity)]
    fn parse_replay(&self, r: &[f64]) -> Result<Option<(RngState, Vec<[f32; 2]>)>, EnvError> {
        if r.is_empty() {
            return Ok(None);
        }
        if r.len() < REPLAY_HEADER {
            return Err(EnvError::State(format!(
                "replay section has {} values, needs {REPLAY_HEADER} or more",
                r.len()
            )));
        }
        let word = |v: f64, what: &str| -> Result<u128, EnvError> {
            if v.is_finite() && v.fract() == 0.0 && (0.0..=u32::MAX as f64).contains(&v) {
                Ok(v as u128)
            } else {
                Err(EnvError::State(format!("{what} is {v}, not a 32-bit word")))
            }
        };
        let (mut st, mut inc) = (0u128, 0u128);
        for k in 0..4 {
            st |= word(r[k], "start rng state word")? << (32 * k);
            inc |= word(r[4 + k], "start rng increment word")? << (32 * k);
        }
        let buffered =
            if flag(r[8], "start rng buffer flag")? { Some(word(r[9], "start rng buffer")? as u32) } else { None };
        let n = as_index(r[10], "logged action count")?;
        if n < 0 || n as usize > LOG_CAPACITY || r.len() != REPLAY_HEADER + 2 * n as usize {
            return Err(EnvError::State(format!(
                "replay section claims {n} actions but holds {} values",
                r.len() - REPLAY_HEADER
            )));
        }
        let mut actions = Vec::with_capacity(n as usize);
        for pair in r[REPLAY_HEADER..].chunks_exact(2) {
            let a = [pair[0] as f32, pair[1] as f32];
            let valid = if self.config.continuous {
                a.iter().all(|v| (-1.0..=1.0).contains(v)) && a.iter().zip(pair).all(|(&v, &p)| v as f64 == p)
            } else {
                pair[0].fract() == 0.0 && (0.0..4.0).contains(&pair[0]) && pair[1] == 0.0
            };
            if !valid {
                return Err(EnvError::State(format!("logged action {pair:?} is not a valid clipped action")));
            }
            actions.push(a);
        }
        Ok(Some((RngState { state: st, inc, buffered_u32: buffered }, actions)))
    }

    /// The hull origin's height at which a lander at `x` in its landed pose stands on the
    /// surface below (terrain or platform top, whichever its feet meet first).
    fn resting_y(&self, x: f64, smooth_y: &[f64; CHUNKS]) -> f64 {
        let terrain = |x: f64| {
            let i = ((x / chunk_x(1)).floor().max(0.0) as usize).min(CHUNKS - 2);
            let t = ((x - chunk_x(i)) / chunk_x(1)).clamp(0.0, 1.0);
            smooth_y[i] + t * (smooth_y[i + 1] - smooth_y[i])
        };
        let surface = |x: f64| match self.scene.platform {
            Some(p) if (x - p.center_x).abs() <= p.width / 2.0 => terrain(x).max(p.top_y),
            _ => terrain(x),
        };
        let mut y = f64::NEG_INFINITY;
        for i in [-1.0, 1.0] {
            let (dx, dy, angle) = landed_leg(i);
            let (sin, cos) = angle.sin_cos();
            for (cx, cy) in [(-1.0, -1.0), (1.0, -1.0)].map(|(a, b)| (a * LEG_W / SCALE, b * LEG_H / SCALE)) {
                let foot = (dx + cos * cx - sin * cy, dy + sin * cx + cos * cy);
                y = y.max(surface(x + foot.0) - foot.1);
            }
        }
        y + REST_GAP
    }

    fn body_state(world: &World, handle: b2::BodyHandle) -> BodyState {
        let b = world.body(handle);
        let (p, v) = (*b.position(), *b.linear_velocity());
        BodyState { x: p.x, y: p.y, angle: b.angle(), vx: v.x, vy: v.y, omega: b.angular_velocity() }
    }
}

/// A leg in its landed pose, relative to an upright hull: offset of its origin, its angle. The
/// joint holds it at its limit (joint angle ±0.4 past the ±0.05 reference, where the motor drives
/// it), the hull's weight pressing it [`LEG_SAG`] beyond: the pose Gymnasium's legs take within a
/// few steps and keep on the ground.
fn landed_leg(i: f64) -> (f64, f64, f64) {
    let angle = i * 0.05 - i * 0.4 + i * LEG_SAG;
    let (sin, cos) = angle.sin_cos();
    // The joint's anchor on the leg, (i * LEG_AWAY, LEG_DOWN) in its frame, sits on the hull's origin.
    let (ax, ay) = (i * LEG_AWAY / SCALE, LEG_DOWN / SCALE);
    (-(cos * ax - sin * ay), -(sin * ax + cos * ay), angle)
}

/// How far a landed leg's joint sits past its limit under the hull's weight, and the gap Box2D
/// leaves under its lowest corner (two 0.01 polygon skins, less the position solver's slop):
/// both measured on a lander settled on flat ground at Gymnasium's gravity, so that a resting
/// start begins where the lander comes to rest (other gravities settle within a few steps).
const LEG_SAG: f64 = 0.004155;
const REST_GAP: f64 = 0.01676;
/// Steps a resting start is left to settle before the reset's own step (its speed is then
/// below 1e-6; it would fall asleep after 25 more).
const SETTLE_STEPS: usize = 15;

/// Gymnasium's `chunk_x[i] = W / (CHUNKS - 1) * i`.
fn chunk_x(i: usize) -> f64 {
    W / (CHUNKS - 1) as f64 * i as f64
}

/// A seed for `reset(None)` on a never-seeded environment (Gymnasium draws fresh OS entropy).
fn entropy_seed() -> u64 {
    use std::hash::{BuildHasher, Hasher};
    let mut h = std::collections::hash_map::RandomState::new().build_hasher();
    h.write_u64(std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0, |d| d.as_nanos() as u64));
    h.finish()
}

fn flag(v: f64, what: &str) -> Result<bool, EnvError> {
    if v == 0.0 {
        Ok(false)
    } else if v == 1.0 {
        Ok(true)
    } else {
        Err(EnvError::State(format!("{what} is {v}, not 0 or 1")))
    }
}

fn as_f32(v: f64, what: &str) -> Result<f32, EnvError> {
    let f = v as f32;
    if f.is_finite() {
        Ok(f)
    } else {
        Err(EnvError::State(format!("{what} is {v}, not a finite f32")))
    }
}

fn as_index(v: f64, what: &str) -> Result<i64, EnvError> {
    if v.is_finite() && v.fract() == 0.0 && v.abs() < 9.0e15 {
        Ok(v as i64)
    } else {
        Err(EnvError::State(format!("{what} is {v}, not an integer")))
    }
}

impl Env for LunarLander {
    fn physics_clock(&mut self) -> Option<&mut crate::PhysicsClock> {
        Some(&mut self.physics_clock)
    }

    /// Gymnasium's 600x400 picture: black sky over the white moon, the purple lander and legs,
    /// yellow flags on white poles at the helipad.
    fn render(&self) -> Option<Canvas> {
        let g = self.geometry()?;
        let px = |p: [f32; 2]| (p[0] as f64 * SCALE, VIEWPORT_H - p[1] as f64 * SCALE);
        let mut c = Canvas::new(VIEWPORT_W as usize, VIEWPORT_H as usize, [255, 255, 255]);
        for w in g.terrain.windows(2) {
            let (a, b) = (px(w[0]), px(w[1]));
            c.fill_polygon(&[a, b, (b.0, 0.0), (a.0, 0.0)], [0, 0, 0]);
        }
        if let Some(platform) = g.platform {
            // Moon-coloured, as Gymnasium draws the ground it stands on.
            c.fill_polygon(&platform.map(px), [255, 255, 255]);
        }
        let (fill, edge) = ([128, 102, 230], [77, 77, 128]);
        for poly in g.legs.iter().map(|l| l.map(px).to_vec()).chain([g.lander.map(px).to_vec()]) {
            c.fill_polygon(&poly, fill);
            c.stroke_polygon(&poly, edge, 1.5);
        }
        for x in [g.helipad_x1, g.helipad_x2] {
            let (x, y1) = (x as f64 * SCALE, VIEWPORT_H - g.helipad_y as f64 * SCALE);
            let y2 = y1 - 50.0;
            c.line((x, y1), (x, y2), [255, 255, 255], 1.0);
            c.fill_polygon(&[(x, y2), (x, y2 + 10.0), (x + 25.0, y2 + 5.0)], [204, 204, 0]);
        }
        Some(c)
    }

    fn id(&self) -> &str {
        if let Some(id) = self.scene_id {
            id
        } else if self.config.continuous {
            "LunarLanderContinuous-v3"
        } else {
            "LunarLander-v3"
        }
    }

    fn observation_space(&self) -> &Space {
        &self.observation_space
    }

    fn action_space(&self) -> &Space {
        &self.action_space
    }

    fn reset(&mut self, seed: Option<u64>, obs: &mut [f32]) -> Result<(), EnvError> {
        check_obs_buffer(&self.observation_space, obs)?;
        match seed {
            Some(seed) => self.rng = NumpyRng::from_seed(seed),
            None if !self.seeded => self.rng = NumpyRng::from_seed(entropy_seed()),
            None => {}
        }
        self.seeded = true;
        self.sim = None;
        self.begin_episode(obs);
        Ok(())
    }

    fn step(&mut self, action: Action<'_>, obs: &mut [f32]) -> Result<Step, EnvError> {
        if self.sim.is_none() {
            return Err(EnvError::NotReset);
        }
        check_action(&self.action_space, action)?;
        check_obs_buffer(&self.observation_space, obs)?;
        let logged = match action {
            Action::Discrete(a) => [a as f32, 0.0],
            Action::Continuous(a) => [a[0].clamp(-1.0, 1.0), a[1].clamp(-1.0, 1.0)],
        };
        let (reward, terminated) = self.advance(self.act(logged), obs);
        let sim = self.sim.as_mut().expect("checked above");
        if sim.log_complete && sim.log.len() < LOG_CAPACITY {
            sim.log.push(logged);
        } else {
            sim.log_complete = false;
        }
        Ok(Step { reward, terminated, truncated: false })
    }

    fn state(&self) -> SimState {
        let mut data = Vec::new();
        if let Some(sim) = &self.sim {
            let logged = if sim.log_complete { REPLAY_HEADER + 2 * sim.log.len() } else { 0 };
            data.reserve(STATE_LEN + logged);
            Self::snapshot(sim, &mut data);
            if sim.log_complete {
                let r = sim.start_rng;
                for word in 0..4 {
                    data.push(((r.state >> (32 * word)) as u32) as f64);
                }
                for word in 0..4 {
                    data.push(((r.inc >> (32 * word)) as u32) as f64);
                }
                data.push(if r.buffered_u32.is_some() { 1.0 } else { 0.0 });
                data.push(r.buffered_u32.unwrap_or(0) as f64);
                data.push(sim.log.len() as f64);
                for a in &sim.log {
                    data.extend([a[0] as f64, a[1] as f64]);
                }
            }
        }
        SimState { env_id: self.id().to_string(), data, rng: self.rng.state(), elapsed_steps: 0 }
    }

    fn set_state(&mut self, state: &SimState, obs: &mut [f32]) -> Result<(), EnvError> {
        check_obs_buffer(&self.observation_space, obs)?;
        if state.env_id != self.id() {
            return Err(EnvError::State(format!("a state of {:?} given to {:?}", state.env_id, self.id())));
        }
        let d = &state.data;
        if d.len() < STATE_LEN {
            return Err(EnvError::State(format!(
                "{} needs at least {STATE_LEN} state values, got {}",
                self.id(),
                d.len()
            )));
        }
        let mut smooth_y = [0f64; CHUNKS];
        for (i, s) in smooth_y.iter_mut().enumerate() {
            if !d[i].is_finite() {
                return Err(EnvError::State(format!("terrain height {i} is {}", d[i])));
            }
            *s = d[i];
        }
        let mut bodies = [BodyState { x: 0.0, y: 0.0, angle: 0.0, vx: 0.0, vy: 0.0, omega: 0.0 }; 3];
        for (k, b) in bodies.iter_mut().enumerate() {
            let o = CHUNKS + 6 * k;
            let name = ["lander", "leg 0", "leg 1"][k];
            *b = BodyState {
                x: as_f32(d[o], &format!("{name} x"))?,
                y: as_f32(d[o + 1], &format!("{name} y"))?,
                angle: as_f32(d[o + 2], &format!("{name} angle"))?,
                vx: as_f32(d[o + 3], &format!("{name} vx"))?,
                vy: as_f32(d[o + 4], &format!("{name} vy"))?,
                omega: as_f32(d[o + 5], &format!("{name} angular velocity"))?,
            };
        }
        let awake = flag(d[29], "awake")?;
        let game_over = flag(d[30], "game_over")?;
        let contacts = [flag(d[31], "leg 0 contact")?, flag(d[32], "leg 1 contact")?];
        if !d[33].is_finite() {
            return Err(EnvError::State(format!("prev_shaping is {}", d[33])));
        }
        let wind_idx = as_index(d[34], "wind_idx")?;
        let torque_idx = as_index(d[35], "torque_idx")?;
        let replay = self.parse_replay(&d[STATE_LEN..])?;

        if let Some((start_rng, actions)) = replay {
            if self.replay(start_rng, &actions, &d[..STATE_LEN], state.rng, obs) {
                self.seeded = true;
                return Ok(());
            }
            // The episode did not replay to this snapshot (edited values, or another
            // configuration): restore the snapshot itself.
        }

        let mut sim = self.build(smooth_y, Some(&bodies));
        sim.prev_shaping = Some(d[33]);
        sim.wind_idx = wind_idx;
        sim.torque_idx = torque_idx;
        // This world did not come from a reset: no replay can rebuild it.
        sim.log_complete = false;
        sim.flags.game_over.store(game_over, Ordering::Relaxed);
        for (flag, &contact) in sim.flags.leg_contact.iter().zip(contacts.iter()) {
            flag.store(contact, Ordering::Relaxed);
        }
        if !awake {
            for handle in [sim.lander, sim.legs[0], sim.legs[1]] {
                sim.world.body_mut(handle).set_awake(false);
            }
        }
        self.rng = NumpyRng::from_state(state.rng);
        self.seeded = true;

        sim.observe(obs);
        self.sim = Some(sim);
        Ok(())
    }
}
