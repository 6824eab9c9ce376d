//! Gymnasium 1.4.0's BipedalWalker-v3 and BipedalWalkerHardcore-v3 (`hardcore=True`): a 4-joint
//! walker with 10 lidar rays on Box2D, the locomotion task of the thesis's hierarchical agents.
//!
//! # Fidelity
//!
//! Step for step, bit for bit, the episode Gymnasium makes (`actor/envs/tests/fidelity_bipedal_walker.rs`
//! compares every observation value, reward and flag with Gymnasium's; the largest difference
//! seen is 0):
//! * The engine is the Box2D pybox2d 2.3.10 compiles (Gymnasium's `box2d` package): wrapped2d's
//!   bundled Box2D 2.3.1 with the two pieces where that differs from pybox2d's 2.3.0 and
//!   changes numbers here put back (`b2Sweep::Advance`, used by every time-of-impact sub-step,
//!   and `b2CollidePolygons`, hardcore's obstacles), in `third_party/wrapped2d`
//!   (see PYBOX2D.md there). With stock 2.3.1 the walker drifts past 1e-4 within ~60 steps.
//! * `reset(seed)` makes Gymnasium's very terrain: the same `np_random` draws in the same order
//!   (terrain, then the 110 cosmetic cloud draws, then the hull's initial push), then Gymnasium's
//!   internal `step([0, 0, 0, 0])`.
//! * Python floats are float64 and pybox2d rounds them to float32 where they enter Box2D; this
//!   module computes the same float64 values and rounds them at the same places, including
//!   pybox2d's `revoluteJointDef(bodyA=..., bodyB=...)` setting `referenceAngle =
//!   bodyB.angle - bodyA.angle`. Observations are computed in float64 from Box2D's float32
//!   values, then cast to float32; the reward follows numpy 2's promotion (the shaping
//!   difference is float64; subtracting the float32 action cost makes it float32).
//! * Box2D's results depend on the order of its contact list, which follows broad-phase proxy
//!   ids, which depend on the world's whole history (in Gymnasium itself a fresh world and a
//!   reused one differ by up to 0.3 rad within one step). So, like Gymnasium, one `b2World`
//!   lives as long as the environment; `reset` destroys the bodies in Gymnasium's order
//!   (`self.terrain`, which is reversed, then hull, then legs) and creates them in its order
//!   (obstacles, terrain edges, hull, then per leg: leg, hip joint, lower leg, knee joint).
//! * Lidar: `world.RayCast` with Gymnasium's callback (skip fixtures without category bit 1,
//!   record and clip to every other hit), so the result is the closest hit.
//! * `step` clips as Gymnasium does: `motorSpeed = SPEED * sign(a)`, `maxMotorTorque =
//!   80 * clip(|a|, 0, 1)` in float32, as numpy computes it for a float32 action.
//!
//! Not reproduced: the unseeded first reset (Gymnasium seeds from the OS; here the stream
//! starts as `default_rng(0)`), and rendering (see [`BipedalWalker::geometry`] for what a
//! renderer needs). `info()` is empty, as Gymnasium's is.
//!
//! # State
//!
//! `SimState::data` layout (all f64; booleans are 0/1; `None` is NaN):
//! ```text
//! [0]        layout version (1)
//! [1]        hardcore
//! [2]        episode running (0 before the first reset; then nothing else follows)
//! [3]        game_over
//! [4], [5]   ground_contact of legs[1] and legs[3] (the lower legs)
//! [6]        prev_shaping
//! [7]        scroll
//! [8..12]    motorSpeed of joints 0..4 (hip, knee, hip, knee)
//! [12..16]   maxMotorTorque of joints 0..4
//! [16..26]   lidar fractions
//! [26..56]   bodies hull, legs[0], legs[1], legs[2], legs[3]: x, y, angle, vx, vy, omega each
//!            (x, y: Box2D's body origin; angle: its sweep angle)
//! [56..61]   awake flags of those bodies
//! [61..261]  terrain_y (200 points; terrain_x[i] = i * TERRAIN_STEP)
//! [261..361] clouds: 10 polygons of 5 (x, y) points
//! [361]      number of terrain obstacles n (hardcore: stumps, stairs, pits)
//! [362..]    n obstacles of 4 (x, y) points, in creation order
//! then       number of lower-leg contacts m, then m triples (lower leg 0 or 1, terrain index:
//!            obstacles 0..n in creation order, then the edges; touching), in Box2D's
//!            contact-list order (see `Restore`)
//! ```
//! The rng goes in `SimState::rng`. Restoring builds a fresh Box2D world from these values in
//! Gymnasium's creation order: positions, angles, velocities, motors, flags and lidar are
//! exact, so the restored observation is the original's bit for bit, and restoring one state
//! in two environments gives the same trajectory bit for bit. Continuing from a restore agrees
//! with the original only approximately: Box2D's contact cache (which body pairs have contacts,
//! from fat AABBs with their own history; it decides time-of-impact sub-steps and the contact
//! order), its warm-start impulses and the broad-phase ids are not restorable through
//! wrapped2d. The round-trip test prints how close: typically 1e-7 to 1e-3 after one step,
//! now and then 1e-2 or more, diverging chaotically after that; the ground-contact flags can
//! disagree for a step or a few (about 1 restore in 10 while a leg is landing or lifting).
//!
//! # Scenes
//!
//! [`BipedalWalker::with_scene`] builds the same environment on other terrain ([`Scene`]): flat
//! ground, and static polygons (the thesis's overhang and stairs) that the walker collides with
//! and the lidar sees exactly as Gymnasium's hardcore obstacles. They are created after
//! Gymnasium's obstacles and before its edges, and exported as obstacles, so `state` and
//! `set_state` carry them. [`Scene::GYMNASIUM`] is Gymnasium's own terrain. The thesis's
//! variants and tasks (`bipedal_walker_course.rs`, `bipedal_walker_tasks.rs`) are built on it.

use std::sync::atomic::{AtomicBool, AtomicU8, Ordering};
use std::sync::{Arc, Mutex};

use wrapped2d::b2;
use wrapped2d::dynamics::world::callbacks::ContactAccess;
use wrapped2d::user_data::{UserData, UserDataTypes};

use super::util::{vec2, ClosestRayCast};
use crate::rng::NumpyRng;
use devvfs_core::canvas::Canvas;
use crate::{begin_reset, check_action, check_obs_buffer, Action, Env, EnvError, SimState, Space, Step, TimeLimit};

const FPS: f64 = 50.0;
const SCALE: f64 = 30.0;
const MOTORS_TORQUE: f64 = 80.0;
const SPEED_HIP: f64 = 4.0;
const SPEED_KNEE: f64 = 6.0;
const LIDAR_RANGE: f64 = 160.0 / SCALE;
const INITIAL_RANDOM: f64 = 5.0;
const HULL_POLY: [(f64, f64); 5] = [(-30.0, 9.0), (6.0, 9.0), (34.0, 1.0), (34.0, -8.0), (-30.0, -8.0)];
const LEG_DOWN: f64 = -8.0 / SCALE;
const LEG_W: f64 = 8.0 / SCALE;
const LEG_H: f64 = 34.0 / SCALE;
const VIEWPORT_W: f64 = 600.0;
const VIEWPORT_H: f64 = 400.0;
/// Horizontal distance between terrain points, in world units.
pub const TERRAIN_STEP: f64 = 14.0 / SCALE;
/// Number of terrain points.
pub const TERRAIN_LENGTH: usize = 200;
/// Height of the flat start, in world units.
pub const TERRAIN_HEIGHT: f64 = VIEWPORT_H / SCALE / 4.0;
const TERRAIN_GRASS: i64 = 10;
const TERRAIN_STARTPAD: i64 = 20;
const FRICTION: f32 = 2.5;
/// The hull's start x (Gymnasium's `init_x`), world units.
pub const INIT_X: f64 = TERRAIN_STEP * TERRAIN_STARTPAD as f64 / 2.0;
/// How far the hull reaches behind and ahead of its origin (Gymnasium's `HULL_POLY`).
pub const HULL_BEHIND: f64 = -HULL_POLY[0].0 / SCALE;
pub const HULL_AHEAD: f64 = HULL_POLY[2].0 / SCALE;
/// Gymnasium ends the episode once the hull's origin is past this x (the terrain's end less its
/// last `TERRAIN_GRASS` points).
pub const TERRAIN_END_X: f64 = (TERRAIN_LENGTH as f64 - TERRAIN_GRASS as f64) * TERRAIN_STEP;
/// World units to Gymnasium's pixels.
pub const RENDER_SCALE: f64 = SCALE;

const OBS_DIM: usize = 24;
const ACT_DIM: usize = 4;
const N_LIDAR: usize = 10;
const N_CLOUDS: usize = TERRAIN_LENGTH / 20;

/// Body user data: terrain bodies carry their creation index (obstacles, then edges), the
/// walker's parts values above any terrain index.
const PART_HULL: u32 = 1 << 20;
const PART_UPPER: u32 = PART_HULL + 1;
/// legs[1] and legs[3], the lower legs whose ground contact the observation reports.
const PART_LOWER: [u32; 2] = [PART_HULL + 2, PART_HULL + 3];

const STATE_VERSION: f64 = 1.0;
/// Largest magnitude `set_state` accepts for any value (world units, m/s, rad...).
const MAX_STATE_VALUE: f64 = 1e6;
const S_BODIES: usize = 26;
const S_AWAKE: usize = 56;
const S_TERRAIN: usize = 61;
const S_CLOUDS: usize = S_TERRAIN + TERRAIN_LENGTH;
const S_N_OBSTACLES: usize = S_CLOUDS + N_CLOUDS * 10;
const S_OBSTACLES: usize = S_N_OBSTACLES + 1;

/// Body user data: which part of the scene a body is (for the contact listener).
struct Tags;
impl UserDataTypes for Tags {
    type BodyData = u32;
    type JointData = ();
    type FixtureData = ();
}

type World = b2::World<Tags>;

/// What Gymnasium's ContactDetector records, shared with the listener the world owns.
#[derive(Default)]
struct ContactFlags {
    game_over: AtomicBool,
    /// ground_contact of legs[1] and legs[3].
    ground: [AtomicBool; 2],
    /// The phase of a restore (`set_state`): RESTORE_NONE, RESTORE_FIRST_STEP (until the rebuilt
    /// world's first step is over), RESTORE_SECOND_STEP (until the second begins).
    restore_phase: AtomicU8,
    restore: Mutex<Restore>,
}

const RESTORE_NONE: u8 = 0;
const RESTORE_FIRST_STEP: u8 = 1;
const RESTORE_SECOND_STEP: u8 = 2;

/// Gymnasium's ground_contact flags follow Box2D's contact events, and those depend on Box2D's
/// contact cache, which a rebuilt world does not have. To read the rebuilt world's first events
/// as Gymnasium's world would have produced them, the state lists the original's lower-leg
/// contacts in its contact-list order (the order Box2D updates them in) with their touching
/// flags; the first step's events for those contacts are collected and then replayed in that
/// order as the changes of touching they amount to. Contacts the rebuilt world has and the
/// original did not yet have (Box2D creates contacts at the end of a step and first updates
/// them in the next one, newest first) begin at the start of the second step.
#[derive(Default)]
struct Restore {
    /// (lower leg, terrain index, touching) of the original's contacts, in its list order.
    contacts: Vec<(usize, u32, bool)>,
    /// (lower leg, terrain index, touching after the last event) seen in the first step.
    events: Vec<(usize, u32, bool)>,
    /// Lower legs whose new contacts begin at the start of the second step.
    delayed: Vec<usize>,
}

impl ContactFlags {
    fn clear(&self) {
        self.game_over.store(false, Ordering::Relaxed);
        self.ground[0].store(false, Ordering::Relaxed);
        self.ground[1].store(false, Ordering::Relaxed);
        self.restore_phase.store(RESTORE_NONE, Ordering::Relaxed);
        if let Ok(mut r) = self.restore.lock() {
            *r = Restore::default();
        }
    }

    /// A lower leg's contact began (`touching`) or ended.
    fn leg_event(&self, leg: usize, terrain: u32, touching: bool) {
        if self.restore_phase.load(Ordering::Relaxed) == RESTORE_FIRST_STEP {
            if let Ok(mut r) = self.restore.lock() {
                match r.events.iter_mut().find(|(l, t, _)| *l == leg && *t == terrain) {
                    Some(e) => e.2 = touching,
                    None => r.events.push((leg, terrain, touching)),
                }
                return;
            }
        }
        self.ground[leg].store(touching, Ordering::Relaxed);
    }

    /// Before a world step.
    fn before_step(&self) {
        if self.restore_phase.load(Ordering::Relaxed) != RESTORE_SECOND_STEP {
            return;
        }
        self.restore_phase.store(RESTORE_NONE, Ordering::Relaxed);
        if let Ok(mut r) = self.restore.lock() {
            for &leg in &r.delayed {
                self.ground[leg].store(true, Ordering::Relaxed);
            }
            *r = Restore::default();
        }
    }

    /// After a world step: at the end of a restore's first step, replays its events.
    fn after_step(&self) {
        if self.restore_phase.load(Ordering::Relaxed) != RESTORE_FIRST_STEP {
            return;
        }
        let Ok(mut r) = self.restore.lock() else {
            self.restore_phase.store(RESTORE_NONE, Ordering::Relaxed);
            return;
        };
        for &(leg, terrain, was) in &r.contacts {
            let now = r.events.iter().find(|(l, t, _)| *l == leg && *t == terrain).is_some_and(|e| e.2);
            if now != was {
                self.ground[leg].store(now, Ordering::Relaxed);
            }
        }
        let mut delayed: Vec<usize> = Vec::new();
        for &(leg, terrain, now) in &r.events {
            if now && !r.contacts.iter().any(|(l, t, _)| *l == leg && *t == terrain) && !delayed.contains(&leg) {
                delayed.push(leg);
            }
        }
        let phase = if delayed.is_empty() { RESTORE_NONE } else { RESTORE_SECOND_STEP };
        *r = Restore { delayed, ..Restore::default() };
        self.restore_phase.store(phase, Ordering::Relaxed);
    }
}

/// Gymnasium's ContactDetector: hull contact ends the game; lower-leg contacts set and clear
/// that leg's ground_contact.
struct ContactDetector {
    flags: Arc<ContactFlags>,
}

impl ContactDetector {
    fn leg_contact(&self, a: u32, b: u32, touching: bool) {
        for (leg, &part) in PART_LOWER.iter().enumerate() {
            if a == part || b == part {
                self.flags.leg_event(leg, if a == part { b } else { a }, touching);
            }
        }
    }
}

impl b2::ContactListener<Tags> for ContactDetector {
    fn begin_contact(&mut self, c: ContactAccess<Tags>) {
        let (a, b) = (*c.body_a.user_data(), *c.body_b.user_data());
        if a == PART_HULL || b == PART_HULL {
            self.flags.game_over.store(true, Ordering::Relaxed);
        }
        self.leg_contact(a, b, true);
    }

    fn end_contact(&mut self, c: ContactAccess<Tags>) {
        let (a, b) = (*c.body_a.user_data(), *c.body_b.user_data());
        self.leg_contact(a, b, false);
    }
}

/// `gym.make("BipedalWalker-v3", hardcore=...)`'s keyword.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct BipedalWalkerConfig {
    pub hardcore: bool,
}

/// Where an episode's terrain differs from Gymnasium's (see the module documentation).
#[derive(Clone, Debug, PartialEq)]
pub struct Scene {
    /// Every terrain point at Gymnasium's start height ([`TERRAIN_HEIGHT`]) instead of its
    /// hills; the hills' random draws are still made, so the stream (clouds, the hull's initial
    /// push, later episodes) runs as Gymnasium's does.
    pub flat_ground: bool,
    /// Static polygons added to the terrain.
    pub bodies: Vec<SceneBody>,
}

impl Scene {
    /// Gymnasium's terrain.
    pub const GYMNASIUM: Scene = Scene { flat_ground: false, bodies: Vec::new() };

    /// Every body a proper quadrilateral of finite coordinates within the terrain's extent.
    pub fn validate(&self) -> Result<(), EnvError> {
        let width = (TERRAIN_LENGTH - 1) as f64 * TERRAIN_STEP;
        for (i, b) in self.bodies.iter().enumerate() {
            let inside = b.polygon.iter().all(|p| {
                p.iter().all(|v| v.is_finite()) && (0.0..=width).contains(&p[0]) && (0.0..=VIEWPORT_H / SCALE * 2.0).contains(&p[1])
            });
            if !inside {
                return Err(EnvError::Config(format!(
                    "scene body {i} has a corner outside the terrain (x 0..{width:.2}, y 0..{:.2}): {:?}",
                    VIEWPORT_H / SCALE * 2.0,
                    b.polygon
                )));
            }
            if degenerate(&b.polygon) {
                return Err(EnvError::Config(format!("scene body {i} is a degenerate polygon: {:?}", b.polygon)));
            }
        }
        Ok(())
    }
}

/// A static polygon of a [`Scene`], with its colours in pictures.
#[derive(Clone, Debug, PartialEq)]
pub struct SceneBody {
    /// Corners in world units (any order Box2D's convex hull accepts; counter-clockwise here).
    pub polygon: [[f64; 2]; 4],
    pub fill: [u8; 3],
    pub outline: [u8; 3],
}

/// Whether a quadrilateral is too thin or has coinciding corners for Box2D's polygon code.
fn degenerate(poly: &[[f64; 2]; 4]) -> bool {
    let area2: f64 = (0..4)
        .map(|i| {
            let (a, b) = (poly[i], poly[(i + 1) % 4]);
            a[0] * b[1] - b[0] * a[1]
        })
        .sum();
    let distinct =
        (0..4).all(|i| (i + 1..4).all(|j| (poly[i][0] - poly[j][0]).hypot(poly[i][1] - poly[j][1]) > 0.01));
    area2.abs() < 1e-3 || !distinct
}

/// The walker as a task sees it after a step: Box2D's values for the hull (world units; the
/// linear velocity is the centre of mass's).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WalkerStatus {
    /// The hull's origin.
    pub x: f64,
    pub y: f64,
    pub angle: f64,
    pub vx: f64,
    pub vy: f64,
    /// Something touched the hull (Gymnasium's `game_over`).
    pub game_over: bool,
    /// The last step's reward before its energy cost: Gymnasium's `shaping - prev_shaping`
    /// (0 on the reset's step), in float64.
    pub shaping_reward: f64,
}

/// One body's kinematic state, as exported.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
struct BodyState {
    x: f32,
    y: f32,
    angle: f32,
    vx: f32,
    vy: f32,
    omega: f32,
    awake: bool,
}

/// Everything an episode adds to the world.
struct Episode {
    /// Gymnasium's `self.terrain`: obstacles then edges, reversed (its destruction order).
    terrain: Vec<b2::BodyHandle>,
    terrain_y: Vec<f64>,
    /// Obstacle polygons (as given to Box2D, before float32 rounding), in creation order.
    obstacles: Vec<[[f64; 2]; 4]>,
    clouds: Vec<[[f64; 2]; 5]>,
    hull: b2::BodyHandle,
    /// legs[0], legs[1] (lower), legs[2], legs[3] (lower), as Gymnasium's `self.legs`.
    legs: [b2::BodyHandle; 4],
    /// hip, knee, hip, knee, as Gymnasium's `self.joints`.
    joints: [b2::JointHandle; 4],
    motor_speed: [f32; 4],
    max_motor_torque: [f32; 4],
    prev_shaping: Option<f64>,
    scroll: f64,
    lidar_fraction: [f32; N_LIDAR],
    lidar_p1: [b2::Vec2; N_LIDAR],
    lidar_p2: [b2::Vec2; N_LIDAR],
    /// The last step's `shaping - prev_shaping` (0 before a step; not exported: a step's output).
    shaping_reward: f64,
}

/// A polygon or (two points) a line, in world coordinates, with Gymnasium's colours.
#[derive(Clone, Debug, PartialEq)]
pub struct ColoredShape {
    pub points: Vec<[f64; 2]>,
    /// Gymnasium's `color1` (fill; the line colour for edges).
    pub fill: [u8; 3],
    /// Gymnasium's `color2` (outline).
    pub outline: [u8; 3],
}

/// What a renderer needs, in world coordinates (multiply by [`RENDER_SCALE`] for Gymnasium's
/// pixels, y up).
#[derive(Clone, Debug, PartialEq)]
pub struct Geometry {
    /// `self.scroll`: the left edge of the view is at `scroll` (clouds move at half speed).
    pub scroll: f64,
    /// Gymnasium's `terrain_poly`: the ground under each terrain edge, down to y = 0, with its
    /// colour.
    pub terrain_fill: Vec<([[f64; 2]; 4], [u8; 3])>,
    /// Cloud polygons (drawn at x + scroll / 2 in Gymnasium).
    pub clouds: Vec<[[f64; 2]; 5]>,
    /// Gymnasium's drawlist: terrain bodies (obstacle polygons and edge lines), the legs, the
    /// hull, in drawing order.
    pub bodies: Vec<ColoredShape>,
    /// The 10 lidar rays: start and end (the closest hit, or the full range).
    pub lidar: Vec<([f64; 2], [f64; 2])>,
    /// The flag pole: x, bottom y, top y.
    pub flag: (f64, f64, f64),
}

/// BipedalWalker-v3 (normal or hardcore).
pub struct BipedalWalker {
    config: BipedalWalkerConfig,
    scene: Scene,
    /// The id of a scene other than Gymnasium's (`None`: Gymnasium's id).
    scene_id: Option<&'static str>,
    physics_clock: crate::PhysicsClock,
    world: World,
    flags: Arc<ContactFlags>,
    rng: NumpyRng,
    ray: ClosestRayCast,
    lidar_dx: [f64; N_LIDAR],
    lidar_dy: [f64; N_LIDAR],
    episode: Option<Episode>,
    observation_space: Space,
    action_space: Space,
}

// SAFETY: the Box2D world, its bodies, the ray-cast shim and the listener (which holds only an
// `Arc` of atomics and a mutex) are owned by this struct alone and only reached through
// `&self`/`&mut self`; Box2D keeps no thread-local state. Moving the whole environment to
// another thread is sound.
unsafe impl Send for BipedalWalker {}

fn np_sign(x: f64) -> f64 {
    if x > 0.0 {
        1.0
    } else if x < 0.0 {
        -1.0
    } else {
        0.0
    }
}

fn new_world(flags: &Arc<ContactFlags>) -> World {
    let mut world = World::new(&b2::Vec2 { x: 0.0, y: -10.0 });
    world.set_sleeping_allowed(true);
    world.set_contact_listener(Box::new(ContactDetector { flags: flags.clone() }));
    world
}

impl BipedalWalker {
    pub fn new(config: BipedalWalkerConfig) -> Result<Self, EnvError> {
        Self::build_env(config, Scene::GYMNASIUM, None)
    }

    /// The environment on another terrain (see the module documentation), under its own id.
    pub fn with_scene(config: BipedalWalkerConfig, scene: Scene, id: &'static str) -> Result<Self, EnvError> {
        scene.validate()?;
        Self::build_env(config, scene, Some(id))
    }

    pub fn scene(&self) -> &Scene {
        &self.scene
    }

    /// The hull's position, velocity and contact, and the last step's shaping reward; `None`
    /// before the first reset.
    pub fn walker_status(&self) -> Option<WalkerStatus> {
        let ep = self.episode.as_ref()?;
        let b = self.body_state(ep.hull);
        Some(WalkerStatus {
            x: b.x as f64,
            y: b.y as f64,
            angle: b.angle as f64,
            vx: b.vx as f64,
            vy: b.vy as f64,
            game_over: self.flags.game_over.load(Ordering::Relaxed),
            shaping_reward: ep.shaping_reward,
        })
    }

    /// The height of the first surface a ray straight down at `x` hits, cast from two viewport
    /// heights up with the lidar's filter (category bit 1: terrain, obstacles and scene bodies,
    /// not the walker); `None` before the first reset or where nothing is hit.
    pub fn surface_height(&mut self, x: f64) -> Option<f64> {
        self.episode.as_ref()?;
        let top = VIEWPORT_H / SCALE * 2.0;
        let (fraction, point) = self.ray.cast(&self.world, vec2(x, top), vec2(x, -1.0), 0x0001);
        (fraction < 1.0).then_some(point.y as f64)
    }

    fn build_env(config: BipedalWalkerConfig, scene: Scene, scene_id: Option<&'static str>) -> Result<Self, EnvError> {
        let pi = std::f32::consts::PI;
        let mut high = vec![pi, 5.0, 5.0, 5.0, pi, 5.0, pi, 5.0, 5.0, pi, 5.0, pi, 5.0, 5.0];
        let mut low = vec![-pi, -5.0, -5.0, -5.0, -pi, -5.0, -pi, -5.0, -0.0, -pi, -5.0, -pi, -5.0, -0.0];
        high.extend([1.0; N_LIDAR]);
        low.extend([-1.0; N_LIDAR]);
        let mut lidar_dx = [0.0; N_LIDAR];
        let mut lidar_dy = [0.0; N_LIDAR];
        for i in 0..N_LIDAR {
            let a = 1.5 * i as f64 / 10.0;
            lidar_dx[i] = a.sin() * LIDAR_RANGE;
            lidar_dy[i] = a.cos() * LIDAR_RANGE;
        }
        let flags = Arc::new(ContactFlags::default());
        Ok(BipedalWalker {
            physics_clock: crate::PhysicsClock::default(),
            config,
            scene,
            scene_id,
            world: new_world(&flags),
            flags,
            rng: NumpyRng::from_seed(0),
            ray: ClosestRayCast::new(),
            lidar_dx,
            lidar_dy,
            episode: None,
            observation_space: Space::Box { low, high },
            action_space: Space::uniform_box(ACT_DIM, -1.0, 1.0),
        })
    }

    /// `gym.make("BipedalWalker-v3")` or, hardcore, `gym.make("BipedalWalkerHardcore-v3")`:
    /// truncated after 1600 steps, 2000 in hardcore (as registered; note that
    /// `gym.make("BipedalWalker-v3", hardcore=True)` keeps v3's 1600).
    pub fn make(config: BipedalWalkerConfig) -> Result<TimeLimit<BipedalWalker>, EnvError> {
        let steps = if config.hardcore { 2000 } else { 1600 };
        Ok(TimeLimit::new(BipedalWalker::new(config)?, steps))
    }

    pub fn config(&self) -> BipedalWalkerConfig {
        self.config
    }

    /// Advances the Box2D world exactly as one `step` does (the same `world.Step` call),
    /// keeping the current motor commands and computing no lidar, observation or reward: the
    /// engine alone, for benchmarks.
    pub fn step_physics_only(&mut self) {
        self.flags.before_step();
        self.world.step((1.0 / FPS) as f32, 6 * 30, 2 * 30);
        self.flags.after_step();
    }

    /// Gymnasium's `_destroy`.
    fn destroy(&mut self) {
        if let Some(ep) = self.episode.take() {
            for &t in &ep.terrain {
                self.world.destroy_body(t);
            }
            self.world.destroy_body(ep.hull);
            for &leg in &ep.legs {
                self.world.destroy_body(leg);
            }
        }
        // Gymnasium detaches its listener while destroying; ours may have seen EndContacts.
        self.flags.clear();
    }

    fn create_polygon(world: &mut World, poly: &[[f64; 2]; 4], index: u32) -> b2::BodyHandle {
        let h = world.create_body_with(&b2::BodyDef::new(), index);
        let verts: Vec<b2::Vec2> = poly.iter().map(|p| vec2(p[0], p[1])).collect();
        let shape = b2::PolygonShape::new_with(&verts);
        let mut fd = b2::FixtureDef { friction: FRICTION, ..b2::FixtureDef::new() };
        world.body_mut(h).create_fixture(&shape, &mut fd);
        h
    }

    fn create_edge(world: &mut World, a: [f64; 2], b: [f64; 2], index: u32) -> b2::BodyHandle {
        let h = world.create_body_with(&b2::BodyDef::new(), index);
        let shape = b2::EdgeShape::new_with(&vec2(a[0], a[1]), &vec2(b[0], b[1]));
        let mut fd = b2::FixtureDef { friction: FRICTION, ..b2::FixtureDef::new() };
        fd.filter.category_bits = 0x0001;
        world.body_mut(h).create_fixture(&shape, &mut fd);
        h
    }

    /// Gymnasium's `_generate_terrain`: returns (terrain_y, obstacle polygons), creating the
    /// obstacle bodies as it goes, as Gymnasium does.
    fn generate_terrain(&mut self) -> (Vec<f64>, Vec<[[f64; 2]; 4]>, Vec<b2::BodyHandle>) {
        const GRASS: i64 = 0;
        const STUMP: i64 = 1;
        const STAIRS: i64 = 2;
        const PIT: i64 = 3;
        const STATES: i64 = 4; // Gymnasium's _STATES_ (GRASS, STUMP, STAIRS, PIT, _STATES_ = range(5))
        let hardcore = self.config.hardcore;
        let ts = TERRAIN_STEP;
        let mut state = GRASS;
        let mut velocity = 0.0f64;
        let mut y = TERRAIN_HEIGHT;
        let mut counter: i64 = TERRAIN_STARTPAD;
        let mut oneshot = false;
        let mut terrain_y = Vec::with_capacity(TERRAIN_LENGTH);
        let mut obstacles: Vec<[[f64; 2]; 4]> = Vec::new();
        let mut bodies = Vec::new();
        let (mut stair_steps, mut stair_width, mut stair_height): (i64, i64, i64) = (0, 0, 0);
        let mut original_y = 0.0f64;
        for i in 0..TERRAIN_LENGTH {
            let x = i as f64 * ts;
            if state == GRASS && !oneshot {
                velocity = 0.8 * velocity + 0.01 * np_sign(TERRAIN_HEIGHT - y);
                if i as i64 > TERRAIN_STARTPAD {
                    velocity += self.rng.uniform(-1.0, 1.0) / SCALE;
                }
                if !self.scene.flat_ground {
                    y += velocity;
                }
            } else if state == PIT && oneshot {
                counter = self.rng.integers(3, 5);
                let poly = [[x, y], [x + ts, y], [x + ts, y - 4.0 * ts], [x, y - 4.0 * ts]];
                obstacles.push(poly);
                let shifted = poly.map(|p| [p[0] + ts * counter as f64, p[1]]);
                obstacles.push(shifted);
                counter += 2;
                original_y = y;
            } else if state == PIT && !oneshot {
                y = original_y;
                if counter > 1 {
                    y -= 4.0 * ts;
                }
            } else if state == STUMP && oneshot {
                counter = self.rng.integers(1, 3);
                let c = counter as f64;
                obstacles.push([[x, y], [x + c * ts, y], [x + c * ts, y + c * ts], [x, y + c * ts]]);
            } else if state == STAIRS && oneshot {
                stair_height = if self.rng.random() > 0.5 { 1 } else { -1 };
                stair_width = self.rng.integers(4, 5);
                stair_steps = self.rng.integers(3, 5);
                original_y = y;
                for s in 0..stair_steps {
                    let x0 = x + (s * stair_width) as f64 * ts;
                    let x1 = x + ((1 + s) * stair_width) as f64 * ts;
                    let y0 = y + (s * stair_height) as f64 * ts;
                    let y1 = y + (-1 + s * stair_height) as f64 * ts;
                    obstacles.push([[x0, y0], [x1, y0], [x1, y1], [x0, y1]]);
                }
                counter = stair_steps * stair_width;
            } else if state == STAIRS && !oneshot {
                let s = stair_steps * stair_width - counter - stair_height;
                let n = s as f64 / stair_width as f64;
                y = original_y + (n * stair_height as f64) * ts;
            }
            // Bodies for the obstacles pushed this iteration, in order.
            while bodies.len() < obstacles.len() {
                let poly = obstacles[bodies.len()];
                let index = bodies.len() as u32;
                bodies.push(Self::create_polygon(&mut self.world, &poly, index));
            }
            oneshot = false;
            terrain_y.push(y);
            counter -= 1;
            if counter == 0 {
                counter = self.rng.integers(TERRAIN_GRASS / 2, TERRAIN_GRASS);
                if state == GRASS && hardcore {
                    state = self.rng.integers(1, STATES);
                } else {
                    state = GRASS;
                }
                oneshot = true;
            }
        }
        (terrain_y, obstacles, bodies)
    }

    /// The terrain edges (after the obstacles), then Gymnasium's `self.terrain.reverse()`.
    fn create_edges(world: &mut World, terrain_y: &[f64], mut bodies: Vec<b2::BodyHandle>) -> Vec<b2::BodyHandle> {
        for i in 0..TERRAIN_LENGTH - 1 {
            let a = [i as f64 * TERRAIN_STEP, terrain_y[i]];
            let b = [(i + 1) as f64 * TERRAIN_STEP, terrain_y[i + 1]];
            let index = bodies.len() as u32;
            bodies.push(Self::create_edge(world, a, b, index));
        }
        bodies.reverse();
        bodies
    }

    /// Gymnasium's `_generate_clouds` (cosmetic, but its draws advance the stream).
    fn generate_clouds(&mut self) -> Vec<[[f64; 2]; 5]> {
        let mut clouds = Vec::with_capacity(N_CLOUDS);
        for _ in 0..N_CLOUDS {
            let x = self.rng.uniform(0.0, TERRAIN_LENGTH as f64) * TERRAIN_STEP;
            let y = VIEWPORT_H / SCALE * 3.0 / 4.0;
            let mut poly = [[0.0; 2]; 5];
            for (a, p) in poly.iter_mut().enumerate() {
                // Gymnasium's literal 3.14, not pi.
                #[allow(clippy::approx_constant)]
                let t = 3.14 * 2.0 * a as f64 / 5.0;
                p[0] = x + 15.0 * TERRAIN_STEP * t.sin() + self.rng.uniform(0.0, 5.0 * TERRAIN_STEP);
                p[1] = y + 5.0 * TERRAIN_STEP * t.cos() + self.rng.uniform(0.0, 5.0 * TERRAIN_STEP);
            }
            clouds.push(poly);
        }
        clouds
    }

    /// Creates the hull, legs and joints in Gymnasium's order, with the given body states
    /// (None: Gymnasium's initial pose at rest) and joint motor settings. `hull_force` is
    /// applied to the hull right after it is created.
    fn create_walker(
        world: &mut World,
        bodies: Option<&[BodyState; 5]>,
        motor_speed: [f32; 4],
        max_motor_torque: [f32; 4],
        hull_force: Option<f64>,
    ) -> (b2::BodyHandle, [b2::BodyHandle; 4], [b2::JointHandle; 4]) {
        let init_x = INIT_X;
        let init_y = TERRAIN_HEIGHT + 2.0 * LEG_H;
        let def = |x: f64, y: f64, angle: f64, which: usize| -> b2::BodyDef {
            let mut d = b2::BodyDef {
                body_type: b2::BodyType::Dynamic,
                position: vec2(x, y),
                angle: angle as f32,
                ..b2::BodyDef::new()
            };
            if let Some(bs) = bodies {
                d.position = b2::Vec2 { x: bs[which].x, y: bs[which].y };
                d.angle = bs[which].angle;
            }
            d
        };
        // Velocities go in after the fixture: creating it moves the centre of mass, and Box2D
        // then adjusts the linear velocity by omega x (new centre - old).
        let set_motion = |world: &mut World, h: b2::BodyHandle, which: usize| {
            if let Some(bs) = bodies {
                let s = bs[which];
                let mut b = world.body_mut(h);
                b.set_linear_velocity(&b2::Vec2 { x: s.vx, y: s.vy });
                b.set_angular_velocity(s.omega);
                if !s.awake {
                    b.set_awake(false);
                }
            }
        };

        let hull = world.create_body_with(&def(init_x, init_y, 0.0, 0), PART_HULL);
        {
            let verts: Vec<b2::Vec2> = HULL_POLY.iter().map(|&(x, y)| vec2(x / SCALE, y / SCALE)).collect();
            let shape = b2::PolygonShape::new_with(&verts);
            let mut fd = b2::FixtureDef {
                density: 5.0,
                friction: 0.1,
                restitution: 0.0,
                ..b2::FixtureDef::new()
            };
            fd.filter.category_bits = 0x0020;
            fd.filter.mask_bits = 0x001;
            let mut body = world.body_mut(hull);
            body.create_fixture(&shape, &mut fd);
            if let Some(f) = hull_force {
                body.apply_force_to_center(&vec2(f, 0.0), true);
            }
        }
        set_motion(world, hull, 0);

        let leg_shape = b2::PolygonShape::new_box((LEG_W / 2.0) as f32, (LEG_H / 2.0) as f32);
        let lower_shape = b2::PolygonShape::new_box((0.8 * LEG_W / 2.0) as f32, (LEG_H / 2.0) as f32);
        let leg_fd = || {
            let mut fd = b2::FixtureDef { density: 1.0, restitution: 0.0, ..b2::FixtureDef::new() };
            fd.filter.category_bits = 0x0020;
            fd.filter.mask_bits = 0x001;
            fd
        };
        let mut legs = Vec::with_capacity(4);
        let mut joints = Vec::with_capacity(4);
        for (side, i) in [-1.0f64, 1.0].into_iter().enumerate() {
            // pybox2d's revoluteJointDef(bodyA=..., bodyB=...) sets referenceAngle =
            // bodyB.angle - bodyA.angle (Python floats from the float32 angles at creation).
            let (hull_angle, leg_angle) = (0.0f32 as f64, (i * 0.05) as f32 as f64);
            let lower_angle = leg_angle;
            let hip_reference = (leg_angle - hull_angle) as f32;
            let knee_reference = (lower_angle - leg_angle) as f32;
            let leg = world.create_body_with(
                &def(init_x, init_y - LEG_H / 2.0 - LEG_DOWN, i * 0.05, 1 + 2 * side),
                PART_UPPER,
            );
            world.body_mut(leg).create_fixture(&leg_shape, &mut leg_fd());
            set_motion(world, leg, 1 + 2 * side);
            let mut rjd = b2::RevoluteJointDef::new(hull, leg);
            rjd.local_anchor_a = vec2(0.0, LEG_DOWN);
            rjd.local_anchor_b = vec2(0.0, LEG_H / 2.0);
            rjd.reference_angle = hip_reference;
            rjd.enable_motor = true;
            rjd.enable_limit = true;
            rjd.max_motor_torque = MOTORS_TORQUE as f32;
            rjd.motor_speed = i as f32;
            rjd.lower_angle = -0.8;
            rjd.upper_angle = 1.1;
            if bodies.is_some() {
                rjd.motor_speed = motor_speed[2 * side];
                rjd.max_motor_torque = max_motor_torque[2 * side];
            }
            legs.push(leg);
            joints.push(world.create_joint(&rjd));

            let lower = world.create_body_with(
                &def(init_x, init_y - LEG_H * 3.0 / 2.0 - LEG_DOWN, i * 0.05, 2 + 2 * side),
                PART_LOWER[side],
            );
            world.body_mut(lower).create_fixture(&lower_shape, &mut leg_fd());
            set_motion(world, lower, 2 + 2 * side);
            let mut rjd = b2::RevoluteJointDef::new(leg, lower);
            rjd.local_anchor_a = vec2(0.0, -LEG_H / 2.0);
            rjd.local_anchor_b = vec2(0.0, LEG_H / 2.0);
            rjd.reference_angle = knee_reference;
            rjd.enable_motor = true;
            rjd.enable_limit = true;
            rjd.max_motor_torque = MOTORS_TORQUE as f32;
            rjd.motor_speed = 1.0;
            rjd.lower_angle = -1.6;
            rjd.upper_angle = -0.1;
            if bodies.is_some() {
                rjd.motor_speed = motor_speed[2 * side + 1];
                rjd.max_motor_torque = max_motor_torque[2 * side + 1];
            }
            legs.push(lower);
            joints.push(world.create_joint(&rjd));
        }
        (hull, [legs[0], legs[1], legs[2], legs[3]], [joints[0], joints[1], joints[2], joints[3]])
    }

    fn revolute<R>(world: &World, h: b2::JointHandle, f: impl FnOnce(&b2::RevoluteJoint) -> R) -> Option<R> {
        match &**world.joint(h) {
            b2::UnknownJoint::Revolute(j) => Some(f(j)),
            _ => None,
        }
    }

    /// Casts the 10 lidar rays from the hull's position (Gymnasium's loop in `step`).
    fn cast_lidar(&mut self) {
        let Some(ep) = self.episode.as_mut() else { return };
        let pos = *self.world.body(ep.hull).position();
        for i in 0..N_LIDAR {
            let p2 = vec2(pos.x as f64 + self.lidar_dx[i], pos.y as f64 - self.lidar_dy[i]);
            let (fraction, point) = self.ray.cast(&self.world, pos, p2, 0x0001);
            ep.lidar_fraction[i] = fraction;
            ep.lidar_p1[i] = pos;
            ep.lidar_p2[i] = point;
        }
    }

    /// Gymnasium's `state` list (float64) from the current world.
    fn observe(&self, ep: &Episode) -> [f64; OBS_DIM] {
        let mut s = [0.0f64; OBS_DIM];
        {
            let hull = self.world.body(ep.hull);
            let vel = *hull.linear_velocity();
            s[0] = hull.angle() as f64;
            s[1] = 2.0 * hull.angular_velocity() as f64 / FPS;
            s[2] = 0.3 * vel.x as f64 * (VIEWPORT_W / SCALE) / FPS;
            s[3] = 0.3 * vel.y as f64 * (VIEWPORT_H / SCALE) / FPS;
        }
        let joint = |j: usize| {
            Self::revolute(&self.world, ep.joints[j], |r| (r.joint_angle() as f64, r.joint_speed() as f64))
                .unwrap_or((0.0, 0.0))
        };
        let ground = |k: usize| if self.flags.ground[k].load(Ordering::Relaxed) { 1.0 } else { 0.0 };
        for side in 0..2 {
            let (hip_angle, hip_speed) = joint(2 * side);
            let (knee_angle, knee_speed) = joint(2 * side + 1);
            let b = 4 + 5 * side;
            s[b] = hip_angle;
            s[b + 1] = hip_speed / SPEED_HIP;
            s[b + 2] = knee_angle + 1.0;
            s[b + 3] = knee_speed / SPEED_KNEE;
            s[b + 4] = ground(side);
        }
        for i in 0..N_LIDAR {
            s[14 + i] = ep.lidar_fraction[i] as f64;
        }
        s
    }

    /// Gymnasium's `step` once the action is known to be valid: `a` are its float32 values.
    fn step_valid(&mut self, a: [f32; ACT_DIM], obs: &mut [f32]) -> Step {
        let Some(ep) = self.episode.as_mut() else {
            return Step { reward: 0.0, terminated: false, truncated: false };
        };
        let mut clipped = [0f32; ACT_DIM];
        for j in 0..ACT_DIM {
            let speed = if j % 2 == 0 { SPEED_HIP } else { SPEED_KNEE } as f32;
            // np.sign(float32), np.clip(np.abs(float32), 0, 1): float32 throughout.
            let sign = if a[j] > 0.0 { 1.0 } else if a[j] < 0.0 { -1.0 } else { 0.0 };
            clipped[j] = a[j].abs().clamp(0.0, 1.0);
            ep.motor_speed[j] = speed * sign;
            ep.max_motor_torque[j] = MOTORS_TORQUE as f32 * clipped[j];
        }
        for j in 0..ACT_DIM {
            let mut joint = self.world.joint_mut(ep.joints[j]);
            if let b2::UnknownJoint::Revolute(r) = &mut **joint {
                r.set_motor_speed(ep.motor_speed[j]);
                r.set_max_motor_torque(ep.max_motor_torque[j]);
            }
        }

        self.flags.before_step();
        let world = &mut self.world;
        self.physics_clock.time(|| world.step((1.0 / FPS) as f32, 6 * 30, 2 * 30));
        self.flags.after_step();
        self.cast_lidar();

        let Some(ep) = self.episode.as_ref() else {
            return Step { reward: 0.0, terminated: false, truncated: false };
        };
        let s = self.observe(ep);
        let pos_x = self.world.body(ep.hull).position().x as f64;
        let scroll = pos_x - VIEWPORT_W / SCALE / 5.0;

        let mut shaping = 130.0 * pos_x / SCALE;
        shaping -= 5.0 * s[0].abs();
        // reward = shaping - prev_shaping (float64), then `reward -= 0.028 * np.float32(...)`
        // turns it into float32 (numpy 2 promotion), as does `0 - np.float32(...)`.
        let shaping_reward = ep.prev_shaping.map_or(0.0, |prev| shaping - prev);
        let mut reward32 = shaping_reward as f32;
        let cost = (0.00035 * MOTORS_TORQUE) as f32;
        for c in clipped {
            reward32 -= cost * c;
        }
        let mut reward = reward32 as f64;
        let mut terminated = false;
        if self.flags.game_over.load(Ordering::Relaxed) || pos_x < 0.0 {
            reward = -100.0;
            terminated = true;
        }
        if pos_x > TERRAIN_END_X {
            terminated = true;
        }
        for (o, v) in obs.iter_mut().zip(s) {
            *o = v as f32;
        }
        if let Some(ep) = self.episode.as_mut() {
            ep.prev_shaping = Some(shaping);
            ep.scroll = scroll;
            ep.shaping_reward = shaping_reward;
        }
        Step { reward, terminated, truncated: false }
    }

    /// (lower leg, terrain index, touching) of every lower-leg contact, in Box2D's contact-list
    /// order; right after `set_state`, before the rebuilt world has stepped, the restored ones.
    fn lower_leg_contacts(&self) -> Vec<(usize, u32, bool)> {
        if self.flags.restore_phase.load(Ordering::Relaxed) == RESTORE_FIRST_STEP {
            if let Ok(r) = self.flags.restore.lock() {
                return r.contacts.clone();
            }
        }
        let mut out = Vec::new();
        for c in self.world.contacts() {
            let (a, b) = (*self.world.body(c.fixture_a().0).user_data(), *self.world.body(c.fixture_b().0).user_data());
            for (leg, &part) in PART_LOWER.iter().enumerate() {
                if a == part && b < PART_HULL {
                    out.push((leg, b, c.is_touching()));
                } else if b == part && a < PART_HULL {
                    out.push((leg, a, c.is_touching()));
                }
            }
        }
        out
    }

    fn body_state(&self, h: b2::BodyHandle) -> BodyState {
        let b = self.world.body(h);
        let p = *b.position();
        let v = *b.linear_velocity();
        BodyState {
            x: p.x,
            y: p.y,
            angle: b.angle(),
            vx: v.x,
            vy: v.y,
            omega: b.angular_velocity(),
            awake: b.is_awake(),
        }
    }

    /// World-space polygons and lines of the scene, lidar rays and scroll, for a renderer.
    /// Empty before the first reset.
    pub fn geometry(&self) -> Geometry {
        let mut g = Geometry {
            scroll: 0.0,
            terrain_fill: Vec::new(),
            clouds: Vec::new(),
            bodies: Vec::new(),
            lidar: Vec::new(),
            flag: (TERRAIN_STEP * 3.0, TERRAIN_HEIGHT, TERRAIN_HEIGHT + 50.0 / SCALE),
        };
        let Some(ep) = self.episode.as_ref() else { return g };
        g.scroll = ep.scroll;
        g.clouds = ep.clouds.clone();
        for i in 0..TERRAIN_LENGTH - 1 {
            let (x0, x1) = (i as f64 * TERRAIN_STEP, (i + 1) as f64 * TERRAIN_STEP);
            g.terrain_fill.push(([[x0, ep.terrain_y[i]], [x1, ep.terrain_y[i + 1]], [x1, 0.0], [x0, 0.0]], [102, 153, 76]));
        }
        // Drawlist: self.terrain (reversed creation order: edges last-first, then obstacles).
        let n_edges = TERRAIN_LENGTH - 1;
        for k in (0..n_edges).rev() {
            let color = [76, if k % 2 == 0 { 255 } else { 204 }, 76];
            let a = [k as f64 * TERRAIN_STEP, ep.terrain_y[k] as f32 as f64];
            let b = [(k + 1) as f64 * TERRAIN_STEP, ep.terrain_y[k + 1] as f32 as f64];
            g.bodies.push(ColoredShape { points: vec![a, b], fill: color, outline: color });
        }
        // The last obstacles are the scene's bodies, in their own colours.
        let first_scene_body = ep.obstacles.len().saturating_sub(self.scene.bodies.len());
        for (k, poly) in ep.obstacles.iter().enumerate().rev() {
            let (fill, outline) = match k.checked_sub(first_scene_body).and_then(|i| self.scene.bodies.get(i)) {
                Some(b) => (b.fill, b.outline),
                None => ([255, 255, 255], [153, 153, 153]),
            };
            g.bodies.push(ColoredShape {
                points: poly.iter().map(|p| [p[0] as f32 as f64, p[1] as f32 as f64]).collect(),
                fill,
                outline,
            });
        }
        let transformed = |h: b2::BodyHandle, local: &[[f64; 2]]| -> Vec<[f64; 2]> {
            let b = self.world.body(h);
            let xf = b.transform();
            let (px, py, s, c) = (xf.pos.x as f64, xf.pos.y as f64, xf.rot.sin as f64, xf.rot.cos as f64);
            local.iter().map(|v| [px + c * v[0] - s * v[1], py + s * v[0] + c * v[1]]).collect()
        };
        let (hw, hh, lw) = (LEG_W / 2.0, LEG_H / 2.0, 0.8 * LEG_W / 2.0);
        let upper = [[-hw, -hh], [hw, -hh], [hw, hh], [-hw, hh]];
        let lower = [[-lw, -hh], [lw, -hh], [lw, hh], [-lw, hh]];
        for (k, &leg) in ep.legs.iter().enumerate() {
            let i = if k < 2 { -1i32 } else { 1 };
            let fill = [(153 - i * 25) as u8, (76 - i * 25) as u8, (127 - i * 25) as u8];
            let outline = [(102 - i * 25) as u8, (51 - i * 25) as u8, (76 - i * 25) as u8];
            let local: &[[f64; 2]] = if k % 2 == 0 { &upper } else { &lower };
            g.bodies.push(ColoredShape { points: transformed(leg, local), fill, outline });
        }
        let hull_local: Vec<[f64; 2]> = HULL_POLY.iter().map(|&(x, y)| [x / SCALE, y / SCALE]).collect();
        g.bodies.push(ColoredShape { points: transformed(ep.hull, &hull_local), fill: [127, 51, 229], outline: [76, 76, 127] });
        for i in 0..N_LIDAR {
            let (p1, p2) = (ep.lidar_p1[i], ep.lidar_p2[i]);
            g.lidar.push(([p1.x as f64, p1.y as f64], [p2.x as f64, p2.y as f64]));
        }
        g
    }
}

impl Env for BipedalWalker {
    fn physics_clock(&mut self) -> Option<&mut crate::PhysicsClock> {
        Some(&mut self.physics_clock)
    }

    /// Gymnasium's 600x400 picture, scrolled with the walker: lilac sky, white clouds (half
    /// parallax), green terrain, the purple hull and legs, the lidar rays in red, the start flag.
    fn render(&self) -> Option<Canvas> {
        if self.episode.is_none() {
            return None;
        }
        let g = self.geometry();
        let (w, h) = (VIEWPORT_W, VIEWPORT_H);
        let px = |p: [f64; 2]| ((p[0] - g.scroll) * SCALE, h - p[1] * SCALE);
        let mut c = Canvas::new(w as usize, h as usize, [215, 215, 255]);
        for cloud in &g.clouds {
            let poly: Vec<_> = cloud.iter().map(|p| ((p[0] - g.scroll / 2.0) * SCALE, h - p[1] * SCALE)).collect();
            c.fill_polygon(&poly, [255, 255, 255]);
        }
        for (poly, color) in &g.terrain_fill {
            c.fill_polygon(&poly.map(px), *color);
        }
        for (a, b) in &g.lidar {
            c.line(px(*a), px(*b), [255, 0, 0], 1.0);
        }
        for shape in &g.bodies {
            let poly: Vec<_> = shape.points.iter().map(|p| px(*p)).collect();
            if poly.len() > 2 {
                c.fill_polygon(&poly, shape.fill);
                c.stroke_polygon(&poly, shape.outline, 1.0);
            } else if poly.len() == 2 {
                c.line(poly[0], poly[1], shape.fill, 1.0);
            }
        }
        let (x, y1, y2) = (g.flag.0, g.flag.1, g.flag.2);
        let (top, bottom) = (px([x, y2]), px([x, y1]));
        c.line(bottom, top, [0, 0, 0], 1.0);
        let flag = [top, (top.0, top.1 + 10.0), (top.0 + 25.0, top.1 + 5.0)];
        c.fill_polygon(&flag, [230, 51, 0]);
        c.stroke_polygon(&flag, [0, 0, 0], 1.0);
        Some(c)
    }

    fn id(&self) -> &str {
        if let Some(id) = self.scene_id {
            id
        } else if self.config.hardcore {
            "BipedalWalkerHardcore-v3"
        } else {
            "BipedalWalker-v3"
        }
    }

    fn observation_space(&self) -> &Space {
        &self.observation_space
    }

    fn action_space(&self) -> &Space {
        &self.action_space
    }

    fn reset(&mut self, seed: Option<u64>, obs: &mut [f32]) -> Result<(), EnvError> {
        begin_reset(&self.observation_space, obs, &mut self.rng, seed)?;
        self.destroy();
        let (terrain_y, mut obstacles, mut bodies) = self.generate_terrain();
        for b in &self.scene.bodies {
            bodies.push(Self::create_polygon(&mut self.world, &b.polygon, obstacles.len() as u32));
            obstacles.push(b.polygon);
        }
        let terrain = Self::create_edges(&mut self.world, &terrain_y, bodies);
        let clouds = self.generate_clouds();
        let force = self.rng.uniform(-INITIAL_RANDOM, INITIAL_RANDOM);
        let (hull, legs, joints) = Self::create_walker(&mut self.world, None, [0.0; 4], [0.0; 4], Some(force));
        let mut motor_speed = [0f32; 4];
        let mut max_motor_torque = [MOTORS_TORQUE as f32; 4];
        for (j, &h) in joints.iter().enumerate() {
            if let Some((speed, torque)) = Self::revolute(&self.world, h, |r| (r.motor_speed(), r.max_motor_torque())) {
                motor_speed[j] = speed;
                max_motor_torque[j] = torque;
            }
        }
        self.episode = Some(Episode {
            terrain,
            terrain_y,
            obstacles,
            clouds,
            hull,
            legs,
            joints,
            motor_speed,
            max_motor_torque,
            prev_shaping: None,
            scroll: 0.0,
            lidar_fraction: [1.0; N_LIDAR],
            lidar_p1: [b2::Vec2 { x: 0.0, y: 0.0 }; N_LIDAR],
            lidar_p2: [b2::Vec2 { x: 0.0, y: 0.0 }; N_LIDAR],
            shaping_reward: 0.0,
        });
        // Gymnasium returns self.step(np.array([0, 0, 0, 0]))[0].
        self.step_valid([0.0; ACT_DIM], obs);
        Ok(())
    }

    fn step(&mut self, action: Action<'_>, obs: &mut [f32]) -> Result<Step, EnvError> {
        check_action(&self.action_space, action)?;
        check_obs_buffer(&self.observation_space, obs)?;
        if self.episode.is_none() {
            return Err(EnvError::NotReset);
        }
        let Action::Continuous(values) = action else {
            return Err(EnvError::ActionKind { expected: "continuous", got: "discrete" });
        };
        let mut a = [0f32; ACT_DIM];
        a.copy_from_slice(values);
        Ok(self.step_valid(a, obs))
    }

    fn state(&self) -> SimState {
        let mut data = vec![STATE_VERSION, self.config.hardcore as u8 as f64];
        if let Some(ep) = self.episode.as_ref() {
            data.reserve(S_OBSTACLES + 8 * ep.obstacles.len());
            data.push(1.0);
            data.push(self.flags.game_over.load(Ordering::Relaxed) as u8 as f64);
            data.push(self.flags.ground[0].load(Ordering::Relaxed) as u8 as f64);
            data.push(self.flags.ground[1].load(Ordering::Relaxed) as u8 as f64);
            data.push(ep.prev_shaping.unwrap_or(f64::NAN));
            data.push(ep.scroll);
            data.extend(ep.motor_speed.iter().map(|&v| v as f64));
            data.extend(ep.max_motor_torque.iter().map(|&v| v as f64));
            data.extend(ep.lidar_fraction.iter().map(|&v| v as f64));
            let bodies: Vec<BodyState> =
                [ep.hull, ep.legs[0], ep.legs[1], ep.legs[2], ep.legs[3]].iter().map(|&h| self.body_state(h)).collect();
            for b in &bodies {
                data.extend([b.x, b.y, b.angle, b.vx, b.vy, b.omega].map(|v| v as f64));
            }
            data.extend(bodies.iter().map(|b| b.awake as u8 as f64));
            data.extend_from_slice(&ep.terrain_y);
            for c in &ep.clouds {
                for p in c {
                    data.extend_from_slice(p);
                }
            }
            data.push(ep.obstacles.len() as f64);
            for poly in &ep.obstacles {
                for p in poly {
                    data.extend_from_slice(p);
                }
            }
            let contacts = self.lower_leg_contacts();
            data.push(contacts.len() as f64);
            for (leg, terrain, touching) in contacts {
                data.extend([leg as f64, terrain as f64, touching as u8 as f64]);
            }
        } else {
            data.push(0.0);
        }
        SimState { env_id: self.id().into(), data, rng: self.rng.state(), elapsed_steps: 0 }
    }

    fn set_state(&mut self, state: &SimState, obs: &mut [f32]) -> Result<(), EnvError> {
        check_obs_buffer(&self.observation_space, obs)?;
        let id = self.id().to_string();
        let bad = |why: String| Err(EnvError::State(format!("{id} state: {why}")));
        if state.env_id != self.id() {
            return bad(format!("it is a state of {:?}", state.env_id));
        }
        let d = &state.data;
        if d.len() < 3 || d[0] != STATE_VERSION {
            return bad("unknown layout (expected version 1)".into());
        }
        if d[1] != self.config.hardcore as u8 as f64 {
            return bad("hardcore flag differs".into());
        }
        let flag = |v: f64| -> Option<bool> {
            if v == 0.0 {
                Some(false)
            } else if v == 1.0 {
                Some(true)
            } else {
                None
            }
        };
        match flag(d[2]) {
            None => return bad("episode flag is not 0 or 1".into()),
            Some(false) => {
                if d.len() != 3 {
                    return bad("no episode, yet more values follow".into());
                }
                self.episode = None;
                self.flags = Arc::new(ContactFlags::default());
                self.world = new_world(&self.flags);
                self.rng = NumpyRng::from_state(state.rng);
                obs.fill(0.0);
                return Ok(());
            }
            Some(true) => {}
        }
        if d.len() < S_OBSTACLES {
            return bad(format!("{} values, at least {S_OBSTACLES} expected", d.len()));
        }
        let n_obstacles = d[S_N_OBSTACLES];
        if !(n_obstacles >= 0.0 && n_obstacles.fract() == 0.0 && n_obstacles <= TERRAIN_LENGTH as f64 * 2.0) {
            return bad("bad obstacle count".into());
        }
        let n_obstacles = n_obstacles as usize;
        let s_touching = S_OBSTACLES + 8 * n_obstacles;
        if d.len() <= s_touching {
            return bad(format!("{} values, more than {s_touching} expected", d.len()));
        }
        let n_contacts = d[s_touching];
        if !(n_contacts >= 0.0 && n_contacts.fract() == 0.0 && n_contacts <= 1000.0) {
            return bad("bad lower-leg contact count".into());
        }
        let n_contacts = n_contacts as usize;
        if d.len() != s_touching + 1 + 3 * n_contacts {
            return bad(format!("{} values, {} expected", d.len(), s_touching + 1 + 3 * n_contacts));
        }
        let n_terrain = n_obstacles + TERRAIN_LENGTH - 1;
        let mut leg_contacts = Vec::with_capacity(n_contacts);
        for i in 0..n_contacts {
            let at = s_touching + 1 + 3 * i;
            let (leg, terrain, touching) = (d[at], d[at + 1], flag(d[at + 2]));
            let Some(touching) = touching else {
                return bad(format!("lower-leg contact {i}: touching is not 0 or 1"));
            };
            if !(leg == 0.0 || leg == 1.0) || !(terrain >= 0.0 && terrain.fract() == 0.0 && terrain < n_terrain as f64) {
                return bad(format!("lower-leg contact {i} is not (0 or 1, terrain index, touching)"));
            }
            leg_contacts.push((leg as usize, terrain as u32, touching));
        }
        // Everything but prev_shaping (NaN = None) must be finite, and of a size Box2D's float32
        // geometry can take.
        if let Some(i) = (0..d.len()).find(|&i| i != 6 && !(d[i].is_finite() && d[i].abs() <= MAX_STATE_VALUE)) {
            return bad(format!("value {i} is {}, not a finite number within +-{MAX_STATE_VALUE:e}", d[i]));
        }
        if !(d[6].is_nan() || d[6].abs() <= MAX_STATE_VALUE) {
            return bad("prev_shaping is neither NaN (None) nor a finite number".into());
        }
        let (Some(game_over), Some(g0), Some(g1)) = (flag(d[3]), flag(d[4]), flag(d[5])) else {
            return bad("contact flags are not 0 or 1".into());
        };
        let mut bodies = [BodyState::default(); 5];
        for (k, b) in bodies.iter_mut().enumerate() {
            let v = &d[S_BODIES + 6 * k..S_BODIES + 6 * k + 6];
            let Some(awake) = flag(d[S_AWAKE + k]) else {
                return bad("awake flags are not 0 or 1".into());
            };
            *b = BodyState {
                x: v[0] as f32,
                y: v[1] as f32,
                angle: v[2] as f32,
                vx: v[3] as f32,
                vy: v[4] as f32,
                omega: v[5] as f32,
                awake,
            };
        }
        let mut motor_speed = [0f32; 4];
        let mut max_motor_torque = [0f32; 4];
        for j in 0..4 {
            motor_speed[j] = d[8 + j] as f32;
            max_motor_torque[j] = d[12 + j] as f32;
            if max_motor_torque[j] < 0.0 {
                return bad("negative motor torque".into());
            }
        }
        let mut lidar_fraction = [1f32; N_LIDAR];
        for (i, f) in lidar_fraction.iter_mut().enumerate() {
            *f = d[16 + i] as f32;
        }
        let terrain_y = d[S_TERRAIN..S_TERRAIN + TERRAIN_LENGTH].to_vec();
        let mut clouds = vec![[[0.0; 2]; 5]; N_CLOUDS];
        for (c, cloud) in clouds.iter_mut().enumerate() {
            for (p, point) in cloud.iter_mut().enumerate() {
                let at = S_CLOUDS + 10 * c + 2 * p;
                *point = [d[at], d[at + 1]];
            }
        }
        let mut obstacles = vec![[[0.0; 2]; 4]; n_obstacles];
        for (o, poly) in obstacles.iter_mut().enumerate() {
            for (p, point) in poly.iter_mut().enumerate() {
                let at = S_OBSTACLES + 8 * o + 2 * p;
                *point = [d[at], d[at + 1]];
            }
        }
        // Box2D's polygon hull code assumes proper polygons: require each obstacle to be a
        // non-degenerate quadrilateral with distinct corners, as the terrain generator makes them.
        for (o, poly) in obstacles.iter().enumerate() {
            if degenerate(poly) {
                return bad(format!("obstacle {o} is a degenerate polygon"));
            }
        }

        // A fresh world, built in Gymnasium's creation order.
        let flags = Arc::new(ContactFlags::default());
        let mut world = new_world(&flags);
        let mut terrain_bodies = Vec::with_capacity(n_obstacles + TERRAIN_LENGTH);
        for (i, poly) in obstacles.iter().enumerate() {
            terrain_bodies.push(Self::create_polygon(&mut world, poly, i as u32));
        }
        let terrain = Self::create_edges(&mut world, &terrain_y, terrain_bodies);
        let (hull, legs, joints) = Self::create_walker(&mut world, Some(&bodies), motor_speed, max_motor_torque, None);
        flags.game_over.store(game_over, Ordering::Relaxed);
        flags.ground[0].store(g0, Ordering::Relaxed);
        flags.ground[1].store(g1, Ordering::Relaxed);
        if let Ok(mut r) = flags.restore.lock() {
            r.contacts = leg_contacts;
        }
        flags.restore_phase.store(RESTORE_FIRST_STEP, Ordering::Relaxed);
        self.world = world;
        self.flags = flags;
        self.rng = NumpyRng::from_state(state.rng);
        let prev_shaping = if d[6].is_nan() { None } else { Some(d[6]) };
        self.episode = Some(Episode {
            terrain,
            terrain_y,
            obstacles,
            clouds,
            hull,
            legs,
            joints,
            motor_speed,
            max_motor_torque,
            prev_shaping,
            scroll: d[7],
            lidar_fraction,
            lidar_p1: [b2::Vec2 { x: 0.0, y: 0.0 }; N_LIDAR],
            lidar_p2: [b2::Vec2 { x: 0.0, y: 0.0 }; N_LIDAR],
            shaping_reward: 0.0,
        });
        // Lidar end points for `geometry` (the fractions stay the exported ones).
        self.cast_lidar();
        if let Some(ep) = self.episode.as_mut() {
            ep.lidar_fraction = lidar_fraction;
        }
        if let Some(ep) = self.episode.as_ref() {
            let s = self.observe(ep);
            for (o, v) in obs.iter_mut().zip(s) {
                *o = v as f32;
            }
        }
        Ok(())
    }
}
