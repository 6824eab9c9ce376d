//! The thesis's BipedalWalker tasks (sections 6.1.2-6.1.4): the two skills (grass, on the grass
//! terrain; stairs, on the stairs terrain), the selector's task on the course, and the flat
//! baselines' on the course (sparse, intermediate goals, distance; RND trains on sparse). Each is
//! the terrain's physics and observation with the task's reward, termination and success in
//! place of Gymnasium's (which are computed and, but for the shaping, ignored).
//!
//! Every task ends when the walker falls (Gymnasium's rule: the hull touches anything, the
//! overhang included, or leaves the terrain's left end), with `fall_reward`, and when it has
//! completed its terrain (the hull's origin at the terrain's `finish_x`: all of the hull past the
//! last obstacle), its success. `info()` reports `success`, `fell`, `progress` (the hull's x over
//! `finish_x`, in [0, 1]: the thesis's "mean final x position divided by the total sequence
//! length", L601) and `waypoints_reached`. Lengths are world units, velocities world units per
//! second; the thesis gives no coefficient: the defaults and their reasons are in
//! docs/DECISIONS.md ("BipedalWalker variants").
//!
//! # State layout
//!
//! `SimState::data` is the terrain's BipedalWalker state (see `bipedal_walker.rs`; the overhang
//! and the steps are among its obstacles) followed by [`TASK_TAIL`] values: success reached
//! (0/1), fallen (0/1), waypoints passed (a count).

use super::bipedal_walker::{BipedalWalker, WalkerStatus, INIT_X};
use super::bipedal_walker_course::{CourseConfig, Layout, Terrain};
use crate::registry::bipedal_walker_entry;
use crate::spec::{defaults_of, typed, Build, EnvSpec, KwargsSchema};
use crate::task::{bit, flags, task_kwargs, TaskLayer, TaskReward};
use crate::{EnvError, Step, TimeLimit};
use serde::{Deserialize, Serialize};
use serde_json::{Map, Value};

/// Values the task appends to the terrain's state (see the module documentation).
pub const TASK_TAIL: usize = 3;
/// Every task's episode limit: BipedalWalker-v3's (see docs/DECISIONS.md).
pub const TASK_MAX_EPISODE_STEPS: u64 = 1600;

/// What every task shares.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct TaskRules {
    /// The reward of the step that falls (it ends the episode): Gymnasium's -100.
    pub fall_reward: f64,
}

impl Default for TaskRules {
    fn default() -> Self {
        TaskRules { fall_reward: -100.0 }
    }
}

/// The grass skill: Gymnasium's reward, plus `velocity_weight * vx` each step (vx the hull's
/// forward velocity), plus `success_reward` on clearing the overhang's far edge, which ends it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct GrassReward {
    pub velocity_weight: f64,
    pub success_reward: f64,
}

impl Default for GrassReward {
    fn default() -> Self {
        GrassReward { velocity_weight: 0.1, success_reward: 100.0 }
    }
}

/// The stairs skill: Gymnasium's reward, plus `velocity_weight * vx`, less `hip_penalty` times
/// how far the angle between the thighs (|hip joint 1 - hip joint 2|) exceeds
/// `hip_spread_limit` (radians), each step; plus `success_reward` on completing the stairs,
/// which ends it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct StairsReward {
    pub velocity_weight: f64,
    pub hip_spread_limit: f64,
    pub hip_penalty: f64,
    pub success_reward: f64,
}

impl Default for StairsReward {
    fn default() -> Self {
        StairsReward { velocity_weight: 0.1, hip_spread_limit: 1.0, hip_penalty: 0.5, success_reward: 100.0 }
    }
}

/// The selector's task and the sparse baseline: `success_reward` on completing the course,
/// nothing else (the fall aside).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct SparseReward {
    pub success_reward: f64,
}

impl Default for SparseReward {
    fn default() -> Self {
        SparseReward { success_reward: 1000.0 }
    }
}

/// The intermediate-goals baseline: the sparse reward; `waypoint_reward` the first time the hull
/// passes each waypoint (every `waypoint_spacing` from the start, before the finish); and
/// `hip_bonus` on each step the hull is over the stairs with the thighs at most
/// `hip_spread_limit` apart.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct GoalsReward {
    pub success_reward: f64,
    pub waypoint_spacing: f64,
    pub waypoint_reward: f64,
    pub hip_spread_limit: f64,
    pub hip_bonus: f64,
}

impl Default for GoalsReward {
    fn default() -> Self {
        GoalsReward {
            success_reward: 1000.0,
            waypoint_spacing: 2.0,
            waypoint_reward: 10.0,
            hip_spread_limit: 1.0,
            hip_bonus: 0.1,
        }
    }
}

/// The distance baseline: Gymnasium's reward without its energy cost (the shaping: forward
/// progress and hull angle), plus `velocity_weight * vx` each step, plus the sparse reward.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct DistanceReward {
    pub success_reward: f64,
    pub velocity_weight: f64,
}

impl Default for DistanceReward {
    fn default() -> Self {
        DistanceReward { success_reward: 1000.0, velocity_weight: 0.1 }
    }
}

/// One task and its reward's parameters.
#[derive(Clone, Debug, PartialEq)]
pub enum Task {
    Grass(GrassReward),
    Stairs(StairsReward),
    Selector(SparseReward),
    Sparse(SparseReward),
    IntermediateGoals(GoalsReward),
    Distance(DistanceReward),
}

impl Task {
    /// Every task, with its default reward.
    pub fn all() -> [Task; 6] {
        [
            Task::Grass(GrassReward::default()),
            Task::Stairs(StairsReward::default()),
            Task::Selector(SparseReward::default()),
            Task::Sparse(SparseReward::default()),
            Task::IntermediateGoals(GoalsReward::default()),
            Task::Distance(DistanceReward::default()),
        ]
    }

    pub fn id(&self) -> &'static str {
        match self {
            Task::Grass(_) => "BipedalWalkerCourse-Grass-v0",
            Task::Stairs(_) => "BipedalWalkerCourse-Stairs-v0",
            Task::Selector(_) => "BipedalWalkerCourse-Selector-v0",
            Task::Sparse(_) => "BipedalWalkerCourse-Sparse-v0",
            Task::IntermediateGoals(_) => "BipedalWalkerCourse-IntermediateGoals-v0",
            Task::Distance(_) => "BipedalWalkerCourse-Distance-v0",
        }
    }

    /// The terrain it runs on: a skill's own, else the course.
    pub fn terrain(&self) -> Terrain {
        match self {
            Task::Grass(_) => Terrain::Grass,
            Task::Stairs(_) => Terrain::Stairs,
            _ => Terrain::Course,
        }
    }

    fn check(&self) -> Result<(), EnvError> {
        let values: Vec<(&str, f64)> = match self {
            Task::Grass(r) => vec![("velocity_weight", r.velocity_weight), ("success_reward", r.success_reward)],
            Task::Stairs(r) => vec![
                ("velocity_weight", r.velocity_weight),
                ("hip_spread_limit", r.hip_spread_limit),
                ("hip_penalty", r.hip_penalty),
                ("success_reward", r.success_reward),
            ],
            Task::Selector(r) | Task::Sparse(r) => vec![("success_reward", r.success_reward)],
            Task::IntermediateGoals(r) => vec![
                ("success_reward", r.success_reward),
                ("waypoint_spacing", r.waypoint_spacing),
                ("waypoint_reward", r.waypoint_reward),
                ("hip_spread_limit", r.hip_spread_limit),
                ("hip_bonus", r.hip_bonus),
            ],
            Task::Distance(r) => vec![("success_reward", r.success_reward), ("velocity_weight", r.velocity_weight)],
        };
        for (name, v) in values {
            if !v.is_finite() {
                return Err(EnvError::Config(format!("{name} is {v}; it must be finite")));
            }
            let least = match name {
                "hip_spread_limit" => 0.0,
                "waypoint_spacing" => 0.1,
                _ => f64::NEG_INFINITY,
            };
            if v < least {
                return Err(EnvError::Config(format!("{name} is {v}; it must be at least {least}")));
            }
        }
        Ok(())
    }
}

/// A task's keyword arguments: the terrains' geometry, the shared rules, the task's own (one flat
/// JSON object, as `gym.make` takes them).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct TaskConfig<R> {
    #[serde(flatten)]
    pub course: CourseConfig,
    #[serde(flatten)]
    pub rules: TaskRules,
    #[serde(flatten)]
    pub reward: R,
}

/// What the episode has reached so far (exported with the state).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Progress {
    success: bool,
    fell: bool,
    /// Waypoints passed (every task counts them; the intermediate-goals baseline is paid for them).
    waypoints: u32,
}

/// A BipedalWalker task (see the module documentation).
pub struct BipedalWalkerTask {
    task: Task,
    rules: TaskRules,
    env: BipedalWalker,
    layout: Layout,
    /// Waypoints before the finish, every `waypoint_spacing` (2 by default for tasks without one).
    waypoint_spacing: f64,
    waypoint_count: u32,
    progress: Progress,
}

/// The angle between the thighs: |hip joint 1 - hip joint 2| (observation values 4 and 9).
fn hip_spread(obs: &[f32]) -> f64 {
    (obs[4] as f64 - obs[9] as f64).abs()
}

impl BipedalWalkerTask {
    /// Checks the configuration without building anything.
    pub fn check(course: &CourseConfig, rules: &TaskRules, task: &Task) -> Result<(), EnvError> {
        task.check()?;
        course.validate()?;
        if !rules.fall_reward.is_finite() {
            return Err(EnvError::Config(format!("fall_reward is {}; it must be finite", rules.fall_reward)));
        }
        Ok(())
    }

    pub fn new(course: &CourseConfig, rules: TaskRules, task: Task) -> Result<Self, EnvError> {
        Self::check(course, &rules, &task)?;
        let terrain = task.terrain();
        let env = course.build(terrain, task.id())?;
        let layout = course.layout(terrain);
        let waypoint_spacing = match &task {
            Task::IntermediateGoals(r) => r.waypoint_spacing,
            _ => GoalsReward::default().waypoint_spacing,
        };
        let waypoint_count = (((layout.finish_x - INIT_X) / waypoint_spacing).ceil() as u32).saturating_sub(1);
        Ok(BipedalWalkerTask { task, rules, env, layout, waypoint_spacing, waypoint_count, progress: Progress::default() })
    }

    /// The task as `make` builds it, in its `TimeLimit`.
    pub fn make(course: &CourseConfig, rules: TaskRules, task: Task) -> Result<TimeLimit<Self>, EnvError> {
        Ok(TimeLimit::new(Self::new(course, rules, task)?, TASK_MAX_EPISODE_STEPS))
    }

    pub fn task(&self) -> &Task {
        &self.task
    }

    /// The terrain underneath (its physics, bodies and picture).
    pub fn walker(&self) -> &BipedalWalker {
        &self.env
    }

    pub fn walker_mut(&mut self) -> &mut BipedalWalker {
        &mut self.env
    }

    /// Where the task's obstacles and finish line are.
    pub fn layout(&self) -> &Layout {
        &self.layout
    }

    /// The waypoints' x (the intermediate-goals baseline's; every task counts them).
    pub fn waypoints(&self) -> Vec<f64> {
        (1..=self.waypoint_count).map(|k| INIT_X + k as f64 * self.waypoint_spacing).collect()
    }

    /// The hull's x over the finish line's, in [0, 1].
    fn progress_of(&self, s: &WalkerStatus) -> f64 {
        (s.x / self.layout.finish_x).clamp(0.0, 1.0)
    }

    /// The task's reward and termination for the step just taken; updates the progress.
    fn judge(&mut self, s: &WalkerStatus, obs: &[f32], gymnasium: &Step) -> (f64, bool) {
        let passed = (((s.x - INIT_X) / self.waypoint_spacing).floor().max(0.0) as u32).min(self.waypoint_count);
        let new_waypoints = passed.saturating_sub(self.progress.waypoints);
        self.progress.waypoints = self.progress.waypoints.max(passed);
        let success = s.x >= self.layout.finish_x;
        let bonus = |r: f64| if success { r } else { 0.0 };
        let reward = match &self.task {
            Task::Grass(r) => gymnasium.reward + r.velocity_weight * s.vx + bonus(r.success_reward),
            Task::Stairs(r) => {
                let excess = (hip_spread(obs) - r.hip_spread_limit).max(0.0);
                gymnasium.reward + r.velocity_weight * s.vx - r.hip_penalty * excess + bonus(r.success_reward)
            }
            Task::Selector(r) | Task::Sparse(r) => bonus(r.success_reward),
            Task::IntermediateGoals(r) => {
                let on_stairs = self.layout.stairs.is_some_and(|(x0, x1)| (x0..=x1).contains(&s.x));
                let hips = if on_stairs && hip_spread(obs) <= r.hip_spread_limit { r.hip_bonus } else { 0.0 };
                new_waypoints as f64 * r.waypoint_reward + hips + bonus(r.success_reward)
            }
            Task::Distance(r) => s.shaping_reward + r.velocity_weight * s.vx + bonus(r.success_reward),
        };
        if s.game_over || s.x < 0.0 {
            self.progress.fell = true;
            return (self.rules.fall_reward, true);
        }
        self.progress.success |= success;
        (reward, success || gymnasium.terminated)
    }
}

impl TaskLayer for BipedalWalkerTask {
    type Inner = BipedalWalker;
    type Progress = Progress;
    const TAIL: usize = TASK_TAIL;

    /// The terrain underneath; its picture is the task's (the overhang and the stairs in their
    /// colours).
    fn inner_env(&self) -> &BipedalWalker {
        &self.env
    }

    fn inner_env_mut(&mut self) -> &mut BipedalWalker {
        &mut self.env
    }

    fn progress_mut(&mut self) -> &mut Progress {
        &mut self.progress
    }

    fn judge_step(&mut self, gymnasium: &Step, obs: &[f32]) -> Result<(f64, bool), EnvError> {
        let status = self.env.walker_status().ok_or(EnvError::NotReset)?;
        Ok(self.judge(&status, obs, gymnasium))
    }

    /// `success` (the terrain completed in this episode), `fell`, `progress` (the hull's x over
    /// the finish line's, in [0, 1]) and `waypoints_reached`.
    fn task_info(&self) -> Vec<(&'static str, f64)> {
        let p = &self.progress;
        let progress = self.env.walker_status().map_or(0.0, |s| self.progress_of(&s));
        vec![
            ("success", bit(p.success)),
            ("fell", bit(p.fell)),
            ("progress", progress),
            ("waypoints_reached", p.waypoints as f64),
        ]
    }

    fn progress_values(&self) -> Vec<f64> {
        let p = &self.progress;
        vec![bit(p.success), bit(p.fell), p.waypoints as f64]
    }

    fn read_progress(&self, tail: &[f64]) -> Result<Progress, String> {
        let [success, fell] = flags(&tail[..2], ["success", "fell"])?;
        let waypoints = tail[2];
        if !(waypoints >= 0.0 && waypoints.fract() == 0.0 && waypoints <= self.waypoint_count as f64) {
            return Err(format!("waypoints passed is {waypoints}; it must be a count up to {}", self.waypoint_count));
        }
        Ok(Progress { success, fell, waypoints: waypoints as u32 })
    }
}

// ---- Registry entries (`crate::registry` lists them) ----

/// `configure` of a bare variant's entry.
fn configure_terrain(kwargs: &Map<String, Value>, terrain: Terrain) -> Result<Build, EnvError> {
    let course: CourseConfig = typed(kwargs)?;
    course.scene(terrain)?;
    Ok(Build::new(move || course.build(terrain, terrain.id())))
}

/// `configure` of a task's entry: the kwargs as [`TaskConfig<R>`], checked, built on demand.
fn configure<R: TaskReward>(kwargs: &Map<String, Value>, task: fn(R) -> Task) -> Result<Build, EnvError> {
    let c: TaskConfig<R> = typed(kwargs)?;
    let task = task(c.reward);
    BipedalWalkerTask::check(&c.course, &c.rules, &task)?;
    let (course, rules) = (c.course, c.rules);
    Ok(Build::new(move || BipedalWalkerTask::new(&course, rules, task)))
}

impl TaskReward for GrassReward {
    const REWARD_WEIGHTS: &'static [&'static str] = &["velocity_weight", "success_reward", "fall_reward"];
}
impl TaskReward for StairsReward {
    const REWARD_WEIGHTS: &'static [&'static str] = &["velocity_weight", "hip_penalty", "success_reward", "fall_reward"];
}
impl TaskReward for SparseReward {
    const REWARD_WEIGHTS: &'static [&'static str] = &["success_reward", "fall_reward"];
}
impl TaskReward for GoalsReward {
    const REWARD_WEIGHTS: &'static [&'static str] = &["success_reward", "waypoint_reward", "hip_bonus", "fall_reward"];
}
impl TaskReward for DistanceReward {
    const REWARD_WEIGHTS: &'static [&'static str] = &["success_reward", "velocity_weight", "fall_reward"];
}

/// A task entry's kwargs: those of [`TaskConfig<R>`].
const fn kwargs<R: TaskReward>() -> KwargsSchema {
    task_kwargs::<TaskConfig<R>, R>()
}

/// A BipedalWalker-domain entry of 1600 steps. Success: the bare variants as BipedalWalker-v3
/// (terminating other than by a fall: reaching Gymnasium's end of the terrain); the tasks end
/// only on completing their terrain or with `fall_reward` (-100 by default).
const fn entry(id: &'static str, kwargs: KwargsSchema, configure: fn(&Map<String, Value>) -> Result<Build, EnvError>) -> EnvSpec {
    bipedal_walker_entry(id, TASK_MAX_EPISODE_STEPS, kwargs, configure)
}

const TERRAIN_KWARGS: KwargsSchema = KwargsSchema { defaults: || defaults_of(&CourseConfig::default(), &[]), ..KwargsSchema::NONE };

/// The three bare variants and the six tasks, in [`Terrain::ALL`]'s then [`Task::all`]'s order.
pub const BIPEDAL_WALKER_SPECS: [EnvSpec; 9] = [
    entry("BipedalWalkerGrass-v0", TERRAIN_KWARGS, |k| configure_terrain(k, Terrain::Grass)),
    entry("BipedalWalkerStairs-v0", TERRAIN_KWARGS, |k| configure_terrain(k, Terrain::Stairs)),
    entry("BipedalWalkerCourse-v0", TERRAIN_KWARGS, |k| configure_terrain(k, Terrain::Course)),
    entry("BipedalWalkerCourse-Grass-v0", kwargs::<GrassReward>(), |k| configure(k, Task::Grass)),
    entry("BipedalWalkerCourse-Stairs-v0", kwargs::<StairsReward>(), |k| configure(k, Task::Stairs)),
    entry("BipedalWalkerCourse-Selector-v0", kwargs::<SparseReward>(), |k| configure(k, Task::Selector)),
    entry("BipedalWalkerCourse-Sparse-v0", kwargs::<SparseReward>(), |k| configure(k, Task::Sparse)),
    entry("BipedalWalkerCourse-IntermediateGoals-v0", kwargs::<GoalsReward>(), |k| configure(k, Task::IntermediateGoals)),
    entry("BipedalWalkerCourse-Distance-v0", kwargs::<DistanceReward>(), |k| configure(k, Task::Distance)),
];
