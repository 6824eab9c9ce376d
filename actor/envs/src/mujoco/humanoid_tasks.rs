//! The thesis's Humanoid postural-transition tasks (7.1.2, Tables 7.1-7.2): each starts from a
//! posture of configs/postures with uniform noise, aims at the next posture, and is
//! Humanoid-v4's physics and 376-dim observation followed by the goal vector (the target's 12
//! relevant values, `postures::RELEVANT_QPOS`), for Table E.1's goal-conditioned skill.
//!
//! Reward (costs positive, weights the kwargs below):
//! `r = -height_weight |z - z*| - joint_weight |q - q*|_1 - velocity_weight ||qvel||_2
//!      - ctrl_cost_weight ||u||^2 + healthy_reward + x_velocity_weight v_x + y_velocity_weight v_y`,
//! with z the torso height `qpos[2]`, q the 11 relevant hinges (no arms, no root orientation),
//! qvel all 23 velocities, u the (unclipped) action, v_x and v_y the COM velocity as
//! Humanoid-v4's forward reward computes it. The chain and prone skills leave the last three at 0;
//! stand-to-walk sets 5, 1, 1 and drops the velocity term. An episode ends when the torso falls
//! below `min_torso_height` (that step adds `fall_horizon` times the posture part of its reward,
//! as if the body lay there that many steps more; by default only stand-to-walk has a floor,
//! the others run to their horizon) or the physics diverges. The defaults and
//! their reasons: docs/DECISIONS.md ("Humanoid postural tasks").
//!
//! # State layout
//!
//! `SimState::data` is Humanoid-v4's state (see `humanoid.rs`) followed by [`TASK_TAIL`]
//! values, each 1 or 0: fallen, diverged. `SimState::rng` is the start-noise stream.

use super::humanoid::{Humanoid, HumanoidConfig};
use super::postures::{self, Posture, PostureNoise, RELEVANT_JOINTS, RELEVANT_QPOS};
use crate::registry::humanoid_task_entry;
use crate::rng::NumpyRng;
use crate::spec::{defaults_of, typed, Build, EnvSpec, KwargsSchema, Success};
use crate::task::{bit, flags, TaskLayer};
use crate::{begin_reset, check_obs_buffer, Action, Env, EnvError, PhysicsClock, SimState, Space, Step};
use devvfs_core::canvas::Canvas;
use serde::{Deserialize, Serialize};
use serde_json::{Map, Value};
use std::collections::BTreeMap;

/// Values the task appends to Humanoid-v4's state (see the module documentation).
pub const TASK_TAIL: usize = 2;
/// Humanoid-v4's observation, which the goal vector follows.
pub const HUMANOID_OBS_DIM: usize = 376;
/// The goal vector: the target posture's [`RELEVANT_QPOS`] values.
pub const GOAL_DIM: usize = RELEVANT_QPOS.len();
/// A chain or prone-family skill's episode limit: twice T_option (150), so a skill learns to
/// reach its target within the option and to stay there for as long again.
pub const SKILL_MAX_EPISODE_STEPS: u64 = 300;
/// Stand-to-walk's episode limit: Humanoid-v4's (a walk long enough for the gait metrics).
pub const WALK_MAX_EPISODE_STEPS: u64 = 1000;

/// humanoid.xml's arm hinges, which follow the [`RELEVANT_JOINTS`] in `qpos`.
pub const ARM_JOINTS: [&str; 6] = ["right_shoulder1", "right_shoulder2", "right_elbow", "left_shoulder1", "left_shoulder2", "left_elbow"];

/// humanoid.xml's 17 hinges in `qpos` order (`qpos[7..24]`, `qvel[6..23]`): the relevant joints,
/// then the arms.
pub const HINGES: [&str; 17] = {
    let mut hinges = [""; 17];
    let mut i = 0;
    while i < hinges.len() {
        hinges[i] = if i < RELEVANT_JOINTS.len() { RELEVANT_JOINTS[i] } else { ARM_JOINTS[i - RELEVANT_JOINTS.len()] };
        i += 1;
    }
    hinges
};

/// The root's coordinates a start range may perturb: `qpos[0..3]`, a rotation about the world's
/// x, y, z axes applied to the root quaternion, and `qvel[0..6]` (linear, then angular in the
/// torso's frame, as MuJoCo's free joint keeps them).
const ROOT_POSITIONS: [&str; 3] = ["root_x", "root_y", "root_z"];
const ROOT_ROTATIONS: [&str; 3] = ["root_roll", "root_pitch", "root_yaw"];
const ROOT_VELOCITIES: [&str; 6] = ["root_vx", "root_vy", "root_vz", "root_wx", "root_wy", "root_wz"];
/// The suffix naming a hinge's velocity in [`StartNoise::ranges`] (`left_knee_vel`).
const VELOCITY_SUFFIX: &str = "_vel";

/// The seven tasks, in developmental order: the prone family, then the chain.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PosturalSkill {
    ProneToCrawl,
    ProneToPushup,
    PushupToCrawl,
    CrawlToKneel,
    KneelToLunge,
    LungeToStand,
    StandToWalk,
}

impl PosturalSkill {
    pub const ALL: [PosturalSkill; 7] = [
        PosturalSkill::ProneToCrawl,
        PosturalSkill::ProneToPushup,
        PosturalSkill::PushupToCrawl,
        PosturalSkill::CrawlToKneel,
        PosturalSkill::KneelToLunge,
        PosturalSkill::LungeToStand,
        PosturalSkill::StandToWalk,
    ];

    pub const fn id(self) -> &'static str {
        match self {
            PosturalSkill::ProneToCrawl => "Humanoid-ProneToCrawl-v0",
            PosturalSkill::ProneToPushup => "Humanoid-ProneToPushup-v0",
            PosturalSkill::PushupToCrawl => "Humanoid-PushupToCrawl-v0",
            PosturalSkill::CrawlToKneel => "Humanoid-CrawlToKneel-v0",
            PosturalSkill::KneelToLunge => "Humanoid-KneelToLunge-v0",
            PosturalSkill::LungeToStand => "Humanoid-LungeToStand-v0",
            PosturalSkill::StandToWalk => "Humanoid-StandToWalk-v0",
        }
    }

    pub fn from_id(id: &str) -> Option<PosturalSkill> {
        PosturalSkill::ALL.into_iter().find(|s| s.id() == id)
    }

    /// The start and target postures' names (stand-to-walk walks in the stand posture).
    pub const fn postures(self) -> (&'static str, &'static str) {
        match self {
            PosturalSkill::ProneToCrawl => ("prone", "crawl"),
            PosturalSkill::ProneToPushup => ("prone", "pushup"),
            PosturalSkill::PushupToCrawl => ("pushup", "crawl"),
            PosturalSkill::CrawlToKneel => ("crawl", "kneel"),
            PosturalSkill::KneelToLunge => ("kneel", "lunge"),
            PosturalSkill::LungeToStand => ("lunge", "stand"),
            PosturalSkill::StandToWalk => ("stand", "stand"),
        }
    }

    pub const fn max_episode_steps(self) -> u64 {
        match self {
            PosturalSkill::StandToWalk => WALK_MAX_EPISODE_STEPS,
            _ => SKILL_MAX_EPISODE_STEPS,
        }
    }

    /// The task's defaults (docs/DECISIONS.md gives the reasons).
    pub fn default_config(self) -> PosturalTaskConfig {
        let chain = PosturalTaskConfig {
            height_weight: 5.0,
            joint_weight: 1.0,
            velocity_weight: 0.1,
            ctrl_cost_weight: 0.1,
            healthy_reward: 0.0,
            x_velocity_weight: 0.0,
            y_velocity_weight: 0.0,
            min_torso_height: 0.0,
            fall_horizon: 100.0,
            success_error: Some(0.5),
            success_distance: None,
            noise: StartNoise::default(),
        };
        // c_vel: 0.1 where the thesis's trained skill ends nearly still (terminal joint
        // velocity 0.99-4.99), 0.03 where it ends moving (30-51): a weaker penalty there.
        // No fall termination but for stand-to-walk: a fall costs what lying there costs, to
        // the horizon (with the floor on, crawl-to-kneel learned to fall; docs/DECISIONS.md).
        match self {
            PosturalSkill::ProneToCrawl | PosturalSkill::PushupToCrawl | PosturalSkill::LungeToStand => PosturalTaskConfig { velocity_weight: 0.03, ..chain },
            PosturalSkill::ProneToPushup | PosturalSkill::CrawlToKneel | PosturalSkill::KneelToLunge => chain,
            PosturalSkill::StandToWalk => PosturalTaskConfig {
                velocity_weight: 0.0,
                healthy_reward: 5.0,
                x_velocity_weight: 1.0,
                y_velocity_weight: 1.0,
                min_torso_height: 0.8,
                success_error: None,
                success_distance: Some(1.0),
                noise: StartNoise { joint_noise: 0.15, height_noise: 0.02, velocity_noise: 0.5, ..StartNoise::default() },
                ..chain
            },
        }
    }
}

/// The uniform noise on a start posture. Each range is scaled by `noise_scale` (the skill's
/// `init_noise`): each of the 11 relevant hinges gets `+- joint_noise` rad, the torso height
/// `+- height_noise` m, the root's 6 velocities and the relevant hinges' velocities
/// `+- velocity_noise`; arms and root orientation none. `ranges` replaces that for the
/// coordinates it names by an offset drawn from `[low, high]` (for calibrated hand-offs):
/// `root_x`, `root_y`, `root_z`, `root_roll`, `root_pitch`, `root_yaw` (rad, about the world
/// axes), `root_vx` .. `root_vz`, `root_wx` .. `root_wz`, a hinge's name ([`HINGES`]) for its
/// angle and the name with `_vel` for its velocity.
///
/// `bridge_fraction` (0 by default: the thesis's start) is the share of resets that start on
/// the bridge to the target instead: the start posture blended `alpha ~ U(0, 1)` of the way to
/// the target ([`Posture::blended`]), the same noise around that, lifted out of the floor where
/// a limb would sink into it. A reverse curriculum for training only (evaluate with 0); the
/// reason: docs/DECISIONS.md ("Bridge starts").
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct StartNoise {
    pub joint_noise: f64,
    pub height_noise: f64,
    pub velocity_noise: f64,
    pub noise_scale: f64,
    pub ranges: BTreeMap<String, [f64; 2]>,
    pub bridge_fraction: f64,
}

impl Default for StartNoise {
    fn default() -> Self {
        StartNoise { joint_noise: 0.05, height_noise: 0.01, velocity_noise: 0.1, noise_scale: 1.0, ranges: BTreeMap::new(), bridge_fraction: 0.0 }
    }
}

/// A coordinate of the start state, as [`StartNoise::ranges`] names it.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Coordinate {
    Qpos(usize),
    /// A rotation about world axis 0, 1 or 2.
    Rotation(usize),
    Qvel(usize),
}

fn coordinate(name: &str) -> Option<Coordinate> {
    let position = |list: &[&str]| list.iter().position(|n| *n == name);
    if let Some(i) = position(&ROOT_POSITIONS) {
        return Some(Coordinate::Qpos(i));
    }
    if let Some(i) = position(&ROOT_ROTATIONS) {
        return Some(Coordinate::Rotation(i));
    }
    if let Some(i) = position(&ROOT_VELOCITIES) {
        return Some(Coordinate::Qvel(i));
    }
    if let Some(i) = position(&HINGES) {
        return Some(Coordinate::Qpos(7 + i));
    }
    let hinge = name.strip_suffix(VELOCITY_SUFFIX)?;
    HINGES.iter().position(|n| *n == hinge).map(|i| Coordinate::Qvel(6 + i))
}

/// `q` (w, x, y, z) turned by `angle` about world axis `axis`: `r(angle) * q`, renormalised.
fn rotate(q: &mut [f64], axis: usize, angle: f64) {
    let (s, c) = (angle / 2.0).sin_cos();
    let mut r = [c, 0.0, 0.0, 0.0];
    r[1 + axis] = s;
    let p = [
        r[0] * q[0] - r[1] * q[1] - r[2] * q[2] - r[3] * q[3],
        r[0] * q[1] + r[1] * q[0] + r[2] * q[3] - r[3] * q[2],
        r[0] * q[2] - r[1] * q[3] + r[2] * q[0] + r[3] * q[1],
        r[0] * q[3] + r[1] * q[2] - r[2] * q[1] + r[3] * q[0],
    ];
    let n = p.iter().map(|v| v * v).sum::<f64>().sqrt();
    for (q, p) in q.iter_mut().zip(p) {
        *q = p / n;
    }
}

impl StartNoise {
    /// Checks every value; the error names the bad one.
    pub fn validate(&self) -> Result<(), EnvError> {
        for (name, v) in [
            ("joint_noise", self.joint_noise),
            ("height_noise", self.height_noise),
            ("velocity_noise", self.velocity_noise),
            ("noise_scale", self.noise_scale),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(EnvError::Config(format!("{name} is {v}; it must be a finite number >= 0")));
            }
        }
        if !(0.0..=1.0).contains(&self.bridge_fraction) {
            return Err(EnvError::Config(format!("bridge_fraction is {}; it must be a probability in [0, 1]", self.bridge_fraction)));
        }
        for (name, &[low, high]) in &self.ranges {
            if coordinate(name).is_none() {
                let root = ROOT_POSITIONS.iter().chain(&ROOT_ROTATIONS).chain(&ROOT_VELOCITIES);
                let known: Vec<&str> = root.chain(&HINGES).copied().collect();
                return Err(EnvError::Config(format!(
                    "ranges: no start coordinate `{name}` (known: {}, and a hinge's name with {VELOCITY_SUFFIX})",
                    known.join(", ")
                )));
            }
            if !(low.is_finite() && high.is_finite() && low <= high) {
                return Err(EnvError::Config(format!("ranges.{name} is [{low}, {high}]; it must be finite with low <= high")));
            }
        }
        Ok(())
    }

    /// A start state around `posture`: the hinge noise ([`Posture::perturbed_state`]'s draws),
    /// then the torso height, then the root's velocities, then `ranges` in name order.
    pub fn sample(&self, posture: &Posture, rng: &mut NumpyRng) -> (Vec<f64>, Vec<f64>) {
        let s = self.noise_scale;
        let hinges = PostureNoise { joint_angle_rad: s * self.joint_noise, joint_velocity: s * self.velocity_noise };
        let (mut qpos, mut qvel) = posture.perturbed_state(&hinges, rng);
        qpos[2] += rng.uniform(-s * self.height_noise, s * self.height_noise);
        for v in &mut qvel[..ROOT_VELOCITIES.len()] {
            *v += rng.uniform(-s * self.velocity_noise, s * self.velocity_noise);
        }
        for (name, &[low, high]) in &self.ranges {
            let offset = rng.uniform(s * low, s * high);
            match coordinate(name) {
                Some(Coordinate::Qpos(i)) => qpos[i] = posture.qpos[i] + offset,
                Some(Coordinate::Qvel(i)) => qvel[i] = posture.qvel[i] + offset,
                Some(Coordinate::Rotation(axis)) => rotate(&mut qpos[3..7], axis, offset),
                None => {}
            }
        }
        (qpos, qvel)
    }
}

/// A task's keyword arguments (one flat JSON object): the reward's weights, the termination,
/// the success rule and the start noise. Defaults per task: [`PosturalSkill::default_config`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PosturalTaskConfig {
    /// w_h, on `|z - z*|`.
    pub height_weight: f64,
    /// w_q, on `|q - q*|_1` over the 11 relevant hinges.
    pub joint_weight: f64,
    /// c_vel, on `||qvel||_2`.
    pub velocity_weight: f64,
    /// w_u, on `||u||^2` (Humanoid-v4's control cost).
    pub ctrl_cost_weight: f64,
    /// Paid every step (stand-to-walk's healthy reward).
    pub healthy_reward: f64,
    pub x_velocity_weight: f64,
    pub y_velocity_weight: f64,
    /// The episode ends when the torso height falls below this (0: never).
    pub min_torso_height: f64,
    /// The step that falls adds this many times the posture part of its reward.
    pub fall_horizon: f64,
    /// Success needs the relevant-joint error ([`Posture::relevant_distance`]) at most this at
    /// the episode's end (null: not required).
    pub success_error: Option<f64>,
    /// Success needs the torso this far (m) ahead of the start posture's x at the end (null: not
    /// required).
    pub success_distance: Option<f64>,
    #[serde(flatten)]
    pub noise: StartNoise,
}

impl PosturalTaskConfig {
    /// Checks every value; the error names the bad one.
    pub fn validate(&self) -> Result<(), EnvError> {
        let weights = [
            ("height_weight", self.height_weight),
            ("joint_weight", self.joint_weight),
            ("velocity_weight", self.velocity_weight),
            ("ctrl_cost_weight", self.ctrl_cost_weight),
            ("min_torso_height", self.min_torso_height),
            ("fall_horizon", self.fall_horizon),
        ];
        for (name, v) in weights.into_iter().chain(self.success_error.map(|v| ("success_error", v))) {
            if !(v.is_finite() && v >= 0.0) {
                return Err(EnvError::Config(format!("{name} is {v}; it must be a finite number >= 0")));
            }
        }
        let signed = [
            ("healthy_reward", self.healthy_reward),
            ("x_velocity_weight", self.x_velocity_weight),
            ("y_velocity_weight", self.y_velocity_weight),
        ];
        for (name, v) in signed.into_iter().chain(self.success_distance.map(|v| ("success_distance", v))) {
            if !v.is_finite() {
                return Err(EnvError::Config(format!("{name} is {v}; it must be finite")));
            }
        }
        self.noise.validate()
    }
}

/// The height (m) of the body's lowest point: the minimum over its geoms (the floor plane
/// excluded) of a sphere's or capsule's bottom; other shapes count by their largest size.
pub fn lowest_geom_point(humanoid: &Humanoid) -> f64 {
    const CAPSULE: i32 = 3;
    let (types, sizes, xpos, xmat) = (humanoid.geom_types(), humanoid.geom_sizes(), humanoid.geom_xpos(), humanoid.geom_xmat());
    let bottom = |g: usize| match types[g] {
        CAPSULE => xpos[g][2] - sizes[g][1] * xmat[g][8].abs() - sizes[g][0],
        _ => xpos[g][2] - sizes[g].iter().fold(0.0f64, |m, v| m.max(*v)),
    };
    (0..types.len()).filter(|&g| !humanoid.is_plane(g as i32)).map(bottom).fold(f64::INFINITY, f64::min)
}

/// `postures::load`'s error as the environment's.
pub(crate) fn load_posture(name: &str) -> Result<Posture, EnvError> {
    postures::load(name).map_err(|e| EnvError::Config(e.to_string()))
}

/// What follows Humanoid-v4's 376 values in a task's observation.
#[derive(Clone, Debug, PartialEq)]
pub enum ObsTail {
    /// Nothing (the rise tasks' selector and baselines).
    Nothing,
    /// A fixed goal vector (a skill's target, for Table E.1's goal branch).
    Goal(Vec<f32>),
    /// The joint error ([`Posture::relevant_distance`]) to each posture, at every step (the
    /// intermediate-goals baseline's augmented observation).
    JointErrors(Vec<Posture>),
}

impl ObsTail {
    pub fn len(&self) -> usize {
        match self {
            ObsTail::Nothing => 0,
            ObsTail::Goal(goal) => goal.len(),
            ObsTail::JointErrors(postures) => postures.len(),
        }
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Writes the tail at `qpos` into `out` ([`ObsTail::len`] values).
    fn write(&self, qpos: &[f64], out: &mut [f32]) {
        match self {
            ObsTail::Nothing => {}
            ObsTail::Goal(goal) => out.copy_from_slice(goal),
            ObsTail::JointErrors(postures) => {
                for (o, p) in out.iter_mut().zip(postures) {
                    *o = p.relevant_distance(qpos) as f32;
                }
            }
        }
    }
}

/// Humanoid-v4 under a task's id, reset to a noisy start posture, its observation followed by
/// an [`ObsTail`] (the environment underneath a [`PosturalTask`] and the rise tasks).
pub struct PosturalHumanoid {
    id: &'static str,
    humanoid: Humanoid,
    start: Posture,
    /// The target posture, for bridge starts ([`StartNoise::bridge_fraction`]).
    target: Posture,
    tail: ObsTail,
    noise: StartNoise,
    rng: NumpyRng,
    observation_space: Space,
    /// Whether the last step diverged (MuJoCo reset the simulation, or a value is not finite).
    diverged: bool,
}

impl PosturalHumanoid {
    /// `ctrl_cost_weight` is w_u (Humanoid-v4's control cost is the task's).
    pub fn new(id: &'static str, start: Posture, target: &Posture, tail: ObsTail, noise: StartNoise, ctrl_cost_weight: f64) -> Result<Self, EnvError> {
        noise.validate()?;
        let humanoid = Humanoid::new(HumanoidConfig { ctrl_cost_weight, terminate_when_unhealthy: false, ..HumanoidConfig::v4() })?;
        let observation_space = Space::uniform_box(HUMANOID_OBS_DIM + tail.len(), f32::NEG_INFINITY, f32::INFINITY);
        let target = target.clone();
        Ok(PosturalHumanoid { id, humanoid, start, target, tail, noise, rng: NumpyRng::from_seed(0), observation_space, diverged: false })
    }

    pub fn humanoid(&self) -> &Humanoid {
        &self.humanoid
    }

    pub fn start(&self) -> &Posture {
        &self.start
    }

    pub fn tail(&self) -> &ObsTail {
        &self.tail
    }

    /// Whether the last step diverged (see the field).
    pub fn diverged(&self) -> bool {
        self.diverged
    }

    fn write_tail(&self, obs: &mut [f32]) {
        self.tail.write(self.humanoid.qpos(), &mut obs[HUMANOID_OBS_DIM..]);
    }
}

impl Env for PosturalHumanoid {
    fn id(&self) -> &str {
        self.id
    }

    fn observation_space(&self) -> &Space {
        &self.observation_space
    }

    fn action_space(&self) -> &Space {
        self.humanoid.action_space()
    }

    fn reset(&mut self, seed: Option<u64>, obs: &mut [f32]) -> Result<(), EnvError> {
        begin_reset(&self.observation_space, obs, &mut self.rng, seed)?;
        // The bridge's draws only where it is on, so the thesis's starts keep their stream.
        let on_bridge = self.noise.bridge_fraction > 0.0 && self.rng.uniform(0.0, 1.0) < self.noise.bridge_fraction;
        let bridge = on_bridge.then(|| {
            let alpha = self.rng.uniform(0.0, 1.0);
            self.start.blended(&self.target, alpha)
        });
        let (mut qpos, qvel) = self.noise.sample(bridge.as_ref().unwrap_or(&self.start), &mut self.rng);
        self.humanoid.reset_to(&qpos, &qvel, &mut obs[..HUMANOID_OBS_DIM])?;
        let sunk = if bridge.is_some() { -lowest_geom_point(&self.humanoid) } else { 0.0 };
        if sunk > 0.0 {
            qpos[2] += sunk;
            self.humanoid.reset_to(&qpos, &qvel, &mut obs[..HUMANOID_OBS_DIM])?;
        }
        self.write_tail(obs);
        self.diverged = false;
        Ok(())
    }

    /// Humanoid-v4's step; a divergence shows as simulated time not advancing by one step
    /// (MuJoCo resets the simulation when its accelerations or state blow up).
    fn step(&mut self, action: Action<'_>, obs: &mut [f32]) -> Result<Step, EnvError> {
        check_obs_buffer(&self.observation_space, obs)?;
        let before = self.humanoid.data().time();
        let step = self.humanoid.step(action, &mut obs[..HUMANOID_OBS_DIM])?;
        let advanced = self.humanoid.data().time() - before;
        let timestep = self.humanoid.model().opt().timestep;
        let finite = self.humanoid.qpos().iter().chain(self.humanoid.qvel()).all(|v| v.is_finite());
        self.diverged = !finite || (advanced - self.humanoid.dt()).abs() > timestep / 2.0;
        self.write_tail(obs);
        Ok(step)
    }

    fn render(&self) -> Option<Canvas> {
        self.humanoid.render()
    }

    fn physics_clock(&mut self) -> Option<&mut PhysicsClock> {
        self.humanoid.physics_clock()
    }

    /// Humanoid-v4's state under the task's id, with the start-noise stream.
    fn state(&self) -> SimState {
        SimState { env_id: self.id.to_string(), rng: self.rng.state(), ..self.humanoid.state() }
    }

    fn set_state(&mut self, state: &SimState, obs: &mut [f32]) -> Result<(), EnvError> {
        check_obs_buffer(&self.observation_space, obs)?;
        if state.env_id != self.id {
            return Err(EnvError::State(format!("a {} state given to {}", state.env_id, self.id)));
        }
        let inner = SimState { env_id: self.humanoid.id().to_string(), ..state.clone() };
        self.humanoid.set_state(&inner, &mut obs[..HUMANOID_OBS_DIM])?;
        self.rng = NumpyRng::from_state(state.rng);
        self.write_tail(obs);
        self.diverged = false;
        Ok(())
    }
}

/// What the episode has reached (exported with the state).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Progress {
    fell: bool,
    diverged: bool,
}

/// One step's reward terms at the current state (costs positive; the weights applied).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PosturalTerms {
    /// `|z - z*|`, unweighted.
    pub height_error: f64,
    /// `|q - q*|_1` over the 11 relevant hinges, unweighted.
    pub hinge_error_l1: f64,
    /// `||qvel||_2` over all 23 velocities, unweighted.
    pub speed: f64,
    /// `w_h |z - z*| + w_q |q - q*|_1`.
    pub posture_cost: f64,
    pub velocity_cost: f64,
    pub ctrl_cost: f64,
    pub healthy_reward: f64,
    /// The COM velocity over the last step (0 right after a reset).
    pub x_velocity: f64,
    pub y_velocity: f64,
    /// `x_velocity_weight v_x + y_velocity_weight v_y`.
    pub forward_reward: f64,
}

impl PosturalTerms {
    pub fn reward(&self) -> f64 {
        -self.posture_cost - self.velocity_cost - self.ctrl_cost + self.healthy_reward + self.forward_reward
    }
}

/// A postural-transition task (see the module documentation).
pub struct PosturalTask {
    skill: PosturalSkill,
    config: PosturalTaskConfig,
    env: PosturalHumanoid,
    target: Posture,
    progress: Progress,
}

impl PosturalTask {
    /// Loads the skill's postures (configs/postures, or `$DEVVFS_POSTURES_DIR`).
    pub fn new(skill: PosturalSkill, config: PosturalTaskConfig) -> Result<Self, EnvError> {
        config.validate()?;
        let (start, target) = skill.postures();
        let (start, target) = (load_posture(start)?, load_posture(target)?);
        let goal = ObsTail::Goal(goal_of(&target));
        let env = PosturalHumanoid::new(skill.id(), start, &target, goal, config.noise.clone(), config.ctrl_cost_weight)?;
        Ok(PosturalTask { skill, config, env, target, progress: Progress::default() })
    }

    pub fn skill(&self) -> PosturalSkill {
        self.skill
    }

    pub fn config(&self) -> &PosturalTaskConfig {
        &self.config
    }

    pub fn target(&self) -> &Posture {
        &self.target
    }

    /// The environment underneath (its Humanoid, start posture and goal).
    pub fn postural_humanoid(&self) -> &PosturalHumanoid {
        &self.env
    }

    /// The reward's terms at the current state.
    pub fn terms(&self) -> PosturalTerms {
        let (c, h) = (&self.config, self.env.humanoid());
        let (q, qvel, target) = (h.qpos(), h.qvel(), &self.target.qpos);
        let height_error = (q[2] - target[2]).abs();
        let hinge_error_l1: f64 = RELEVANT_QPOS[1..].iter().map(|&i| (q[i] - target[i]).abs()).sum();
        let speed = qvel.iter().map(|v| v * v).sum::<f64>().sqrt();
        let (x_velocity, y_velocity) = h.last_terms().map_or((0.0, 0.0), |t| (t.x_velocity, t.y_velocity));
        PosturalTerms {
            height_error,
            hinge_error_l1,
            speed,
            posture_cost: c.height_weight * height_error + c.joint_weight * hinge_error_l1,
            velocity_cost: c.velocity_weight * speed,
            ctrl_cost: h.control_cost(),
            healthy_reward: c.healthy_reward,
            x_velocity,
            y_velocity,
            forward_reward: c.x_velocity_weight * x_velocity + c.y_velocity_weight * y_velocity,
        }
    }

    /// The distance to the target over the 12 relevant values ([`Posture::relevant_distance`]).
    pub fn joint_error(&self) -> f64 {
        self.target.relevant_distance(self.env.humanoid().qpos())
    }

    /// How far (m) the torso is ahead of the start posture's x.
    pub fn distance_walked(&self) -> f64 {
        self.env.humanoid().qpos()[0] - self.env.start().qpos[0]
    }

    /// Whether the state now meets the success rule (not fallen, nor diverged).
    pub fn succeeds(&self) -> bool {
        let c = &self.config;
        !self.progress.fell
            && !self.progress.diverged
            && c.success_error.is_none_or(|e| self.joint_error() <= e)
            && c.success_distance.is_none_or(|d| self.distance_walked() >= d)
    }

    /// The reward of a step that diverged: `fall_horizon` times the posture cost's bound (the
    /// torso on the floor, each hinge pi from its target), since the state MuJoCo reset to says
    /// nothing.
    fn divergence_reward(&self) -> f64 {
        let c = &self.config;
        let bound = c.height_weight * self.target.qpos[2] + c.joint_weight * std::f64::consts::PI * (RELEVANT_QPOS.len() - 1) as f64;
        -c.fall_horizon * bound
    }
}

impl TaskLayer for PosturalTask {
    type Inner = PosturalHumanoid;
    type Progress = Progress;
    const TAIL: usize = TASK_TAIL;

    fn inner_env(&self) -> &PosturalHumanoid {
        &self.env
    }

    fn inner_env_mut(&mut self) -> &mut PosturalHumanoid {
        &mut self.env
    }

    fn progress_mut(&mut self) -> &mut Progress {
        &mut self.progress
    }

    /// Humanoid-v4's reward and termination (`_gymnasium`) are computed and left unused.
    fn judge_step(&mut self, _gymnasium: &Step, _obs: &[f32]) -> Result<(f64, bool), EnvError> {
        if self.env.diverged() {
            self.progress.diverged = true;
            return Ok((self.divergence_reward(), true));
        }
        let terms = self.terms();
        if self.env.humanoid().torso_height() < self.config.min_torso_height {
            self.progress.fell = true;
            return Ok((terms.reward() - self.config.fall_horizon * terms.posture_cost, true));
        }
        Ok((terms.reward(), false))
    }

    /// `success` (the rule, at this state), `fell`, `diverged`, `joint_error` (the 12 relevant
    /// values' distance to the target: Tables 7.1-7.2's terminal joint error at the last step),
    /// `joint_velocity_l1` (L1 of the 17 hinge velocities: their terminal joint velocity),
    /// `distance_walked`, `torso_height`, `left_foot_contact` and `right_foot_contact` (1 when
    /// the foot touches the floor: Table 7.3's gait), and the reward's terms.
    fn task_info(&self) -> Vec<(&'static str, f64)> {
        let t = self.terms();
        let h = self.env.humanoid();
        let feet = h.foot_contacts();
        vec![
            ("success", bit(self.succeeds())),
            ("fell", bit(self.progress.fell)),
            ("diverged", bit(self.progress.diverged)),
            ("joint_error", self.joint_error()),
            ("joint_velocity_l1", h.qvel()[ROOT_VELOCITIES.len()..].iter().map(|v| v.abs()).sum()),
            ("distance_walked", self.distance_walked()),
            ("torso_height", h.torso_height()),
            ("left_foot_contact", bit(feet[0])),
            ("right_foot_contact", bit(feet[1])),
            ("height_error", t.height_error),
            ("hinge_error_l1", t.hinge_error_l1),
            ("speed", t.speed),
            ("x_velocity", t.x_velocity),
            ("y_velocity", t.y_velocity),
            ("reward_posture", -t.posture_cost),
            ("reward_velocity", -t.velocity_cost),
            ("reward_ctrl", -t.ctrl_cost),
            ("reward_healthy", t.healthy_reward),
            ("reward_forward", t.forward_reward),
        ]
    }

    fn progress_values(&self) -> Vec<f64> {
        vec![bit(self.progress.fell), bit(self.progress.diverged)]
    }

    fn read_progress(&self, tail: &[f64]) -> Result<Progress, String> {
        let [fell, diverged] = flags(tail, ["fell", "diverged"])?;
        Ok(Progress { fell, diverged })
    }
}

// ---- Registry entries (`crate::registry` lists them) ----

/// The goal vector's length in `env_id`'s observation (its last columns): [`GOAL_DIM`] for
/// these tasks, else 0.
pub fn goal_dim(env_id: &str) -> usize {
    if PosturalSkill::from_id(env_id).is_some() {
        GOAL_DIM
    } else {
        0
    }
}

/// The goal vector of `env_id`'s observations: its target posture's [`RELEVANT_QPOS`] values
/// ([`Posture::goal_vector`]) for these tasks, else `None`.
pub fn goal_vector(env_id: &str) -> Result<Option<Vec<f32>>, EnvError> {
    match PosturalSkill::from_id(env_id) {
        Some(skill) => Ok(Some(goal_of(&load_posture(skill.postures().1)?))),
        None => Ok(None),
    }
}

fn goal_of(target: &Posture) -> Vec<f32> {
    target.goal_vector().map(|v| v as f32).to_vec()
}

/// The `ranges` kwarg read on its own first, so a malformed map's message names it (the
/// flattened config's would not); every task with [`StartNoise`] calls it.
pub(crate) fn check_ranges_kwarg(kwargs: &Map<String, Value>) -> Result<(), EnvError> {
    if let Some(ranges) = kwargs.get("ranges") {
        serde_json::from_value::<BTreeMap<String, [f64; 2]>>(ranges.clone()).map_err(|e| EnvError::Config(format!("ranges: {e}")))?;
    }
    Ok(())
}

/// The kwargs that weight the reward (a skill's `reward_weights`).
const REWARD_WEIGHTS: &[&str] =
    &["height_weight", "joint_weight", "velocity_weight", "ctrl_cost_weight", "healthy_reward", "x_velocity_weight", "y_velocity_weight"];

/// Every task's success is its `success` info at the episode's last step.
const SUCCESS: Option<Success> = Some(Success::InfoFlag("success"));

fn kwargs_defaults<const K: usize>() -> Map<String, Value> {
    defaults_of(&PosturalSkill::ALL[K].default_config(), &[])
}

/// `configure` of task `K`'s entry: the kwargs as [`PosturalTaskConfig`], checked; the postures
/// load when it is built.
fn configure<const K: usize>(kwargs: &Map<String, Value>) -> Result<Build, EnvError> {
    check_ranges_kwarg(kwargs)?;
    let config: PosturalTaskConfig = typed(kwargs)?;
    config.validate()?;
    Ok(Build::new(move || PosturalTask::new(PosturalSkill::ALL[K], config)))
}

const fn entry<const K: usize>() -> EnvSpec {
    let skill = PosturalSkill::ALL[K];
    let kwargs = KwargsSchema { defaults: kwargs_defaults::<K>, reward_weights: REWARD_WEIGHTS, init_noise: Some("noise_scale") };
    humanoid_task_entry(skill.id(), skill.max_episode_steps(), SUCCESS, kwargs, configure::<K>)
}

/// The seven tasks' entries, in [`PosturalSkill::ALL`]'s order.
pub const POSTURAL_TASK_SPECS: [EnvSpec; 7] = [entry::<0>(), entry::<1>(), entry::<2>(), entry::<3>(), entry::<4>(), entry::<5>(), entry::<6>()];
