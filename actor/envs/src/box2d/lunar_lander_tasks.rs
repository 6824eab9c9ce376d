//! The thesis's LunarLander tasks on the hard variant (sections 5.1.2-5.1.4): the three skills
//! (takeoff, center, land) with their own starts, rewards and terminations, the selector's task,
//! and the flat baselines' (sparse, intermediate goals, distance). Each is the hard variant's
//! physics and observation with the task's reward, termination and success in place of
//! Gymnasium's (which are computed and ignored).
//!
//! Lengths are world units (the viewport is 20 x 13.33), velocities world units per second. The
//! thesis gives no coefficient; the defaults and their reasons are in docs/DECISIONS.md
//! ("LunarLander hard variant").
//!
//! # State layout
//!
//! `SimState::data` is the hard variant's state (see `lunar_lander.rs`) followed by
//! [`TASK_TAIL`] values, each 1 or 0: success reached, the takeoff goal reached, the center goal
//! reached, crashed, out of bounds.

use super::lunar_lander::{LanderStatus, LunarLander, Scene, Start};
use super::lunar_lander_hard::{HardLanderConfig, WORLD_W};
use crate::spec::{defaults_of, typed, Build, DefaultPresets, Domain, Engine, EnvSpec, KwargsSchema, Success};
use crate::{Action, Env, EnvError, SimState, Space, Step, TimeLimit};
use devvfs_core::canvas::Canvas;
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};
use serde_json::{Map, Value};

/// Values the task appends to the hard variant's state (see the module documentation).
pub const TASK_TAIL: usize = 5;
/// A skill's episode limit: the thesis's T_option = 50 is "one fourth of the skill training
/// horizon" (section 5.3).
pub const SKILL_MAX_EPISODE_STEPS: u64 = 200;
/// The selector's and the flat baselines' episode limit: LunarLander-v3's.
pub const TASK_MAX_EPISODE_STEPS: u64 = 1000;

/// What every task shares: the goals' places and the rules of success and failure.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct TaskRules {
    /// The height takeoff climbs to and center flies at: the takeoff goal is (`start_x`,
    /// `cruise_y`), the center goal (`platform_x`, `cruise_y`), where land starts.
    pub cruise_y: f64,
    /// A goal is reached when the hull's origin is within this distance of it.
    pub goal_radius: f64,
    /// A safe landing: both legs touching, the hull's origin within this of the pad's centre x,
    /// slower than `landing_speed`, not crashed.
    pub landing_tolerance: f64,
    pub landing_speed: f64,
    /// Out of bounds: past the viewport's sides (Gymnasium's rule) or the hull's origin above this.
    pub ceiling: f64,
    /// The reward of the step that crashes or leaves the bounds (it ends the episode).
    pub crash_reward: f64,
}

impl Default for TaskRules {
    fn default() -> Self {
        TaskRules {
            cruise_y: 9.0,
            goal_radius: 0.5,
            landing_tolerance: 1.0,
            landing_speed: 0.5,
            ceiling: 13.0,
            crash_reward: -100.0,
        }
    }
}

/// Takeoff's reward: `proximity_weight / (1 + d)` each step, d the distance to the goal above the
/// start, less `vx_penalty * |vx|`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct TakeoffReward {
    pub proximity_weight: f64,
    pub vx_penalty: f64,
}

impl Default for TakeoffReward {
    fn default() -> Self {
        TakeoffReward { proximity_weight: 1.0, vx_penalty: 0.5 }
    }
}

/// Center's start (in the air above the takeoff goal, ± `start_noise` in x and y) and reward:
/// `proximity_weight / (1 + d)` each step, d the distance to the goal above the pad, less
/// `vy_penalty * |vy|`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct CenterReward {
    pub proximity_weight: f64,
    pub vy_penalty: f64,
    pub start_noise: f64,
}

impl Default for CenterReward {
    fn default() -> Self {
        CenterReward { proximity_weight: 1.0, vy_penalty: 0.5, start_noise: 0.5 }
    }
}

/// Land's start (above the pad at the cruise height, ± `start_noise` in x and y) and reward:
/// `proximity_weight / (1 + d)` each step, d the distance to the pad's landing point (the
/// observation's origin), `legs_bonus` on each step both legs touch, and `success_reward` on
/// the safe landing, which ends the episode.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct LandReward {
    pub proximity_weight: f64,
    pub legs_bonus: f64,
    pub success_reward: f64,
    pub start_noise: f64,
}

impl Default for LandReward {
    fn default() -> Self {
        LandReward { proximity_weight: 1.0, legs_bonus: 1.0, success_reward: 200.0, start_noise: 0.5 }
    }
}

/// The selector's task and the sparse baseline: `success_reward` on a safe landing on the pad,
/// nothing else (the crash reward aside).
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

/// The intermediate-goals baseline: the sparse reward, and `goal_reward` the first time the
/// takeoff goal and the center goal are reached (once each).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct GoalsReward {
    pub success_reward: f64,
    pub goal_reward: f64,
}

impl Default for GoalsReward {
    fn default() -> Self {
        GoalsReward { success_reward: 1000.0, goal_reward: 100.0 }
    }
}

/// The distance baseline (and HIRO-PPO's task): the sparse reward, and `proximity_weight /
/// (1 + d)` each step, d the distance to the pad's landing point.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct DistanceReward {
    pub success_reward: f64,
    pub proximity_weight: f64,
}

impl Default for DistanceReward {
    fn default() -> Self {
        DistanceReward { success_reward: 1000.0, proximity_weight: 0.1 }
    }
}

/// One task and its reward's parameters.
#[derive(Clone, Debug, PartialEq)]
pub enum Task {
    Takeoff(TakeoffReward),
    Center(CenterReward),
    Land(LandReward),
    Selector(SparseReward),
    Sparse(SparseReward),
    IntermediateGoals(GoalsReward),
    Distance(DistanceReward),
}

impl Task {
    /// Every task, with its default reward.
    pub fn all() -> [Task; 7] {
        [
            Task::Takeoff(TakeoffReward::default()),
            Task::Center(CenterReward::default()),
            Task::Land(LandReward::default()),
            Task::Selector(SparseReward::default()),
            Task::Sparse(SparseReward::default()),
            Task::IntermediateGoals(GoalsReward::default()),
            Task::Distance(DistanceReward::default()),
        ]
    }

    pub fn id(&self) -> &'static str {
        match self {
            Task::Takeoff(_) => "LunarLanderHard-Takeoff-v0",
            Task::Center(_) => "LunarLanderHard-Center-v0",
            Task::Land(_) => "LunarLanderHard-Land-v0",
            Task::Selector(_) => "LunarLanderHard-Selector-v0",
            Task::Sparse(_) => "LunarLanderHard-Sparse-v0",
            Task::IntermediateGoals(_) => "LunarLanderHard-IntermediateGoals-v0",
            Task::Distance(_) => "LunarLanderHard-Distance-v0",
        }
    }

    /// The `TimeLimit` `make` puts around it.
    pub fn max_episode_steps(&self) -> u64 {
        match self {
            Task::Takeoff(_) | Task::Center(_) | Task::Land(_) => SKILL_MAX_EPISODE_STEPS,
            _ => TASK_MAX_EPISODE_STEPS,
        }
    }

    /// Whether reaching success ends the episode (a safe landing does; takeoff and center go on
    /// holding their goal until the horizon, as the thesis ends them only on crash or leaving).
    fn ends_on_success(&self) -> bool {
        !matches!(self, Task::Takeoff(_) | Task::Center(_))
    }

    fn check(&self) -> Result<(), EnvError> {
        let values: Vec<(&str, f64)> = match self {
            Task::Takeoff(r) => vec![("proximity_weight", r.proximity_weight), ("vx_penalty", r.vx_penalty)],
            Task::Center(r) => vec![
                ("proximity_weight", r.proximity_weight),
                ("vy_penalty", r.vy_penalty),
                ("start_noise", r.start_noise),
            ],
            Task::Land(r) => vec![
                ("proximity_weight", r.proximity_weight),
                ("legs_bonus", r.legs_bonus),
                ("success_reward", r.success_reward),
                ("start_noise", r.start_noise),
            ],
            Task::Selector(r) | Task::Sparse(r) => vec![("success_reward", r.success_reward)],
            Task::IntermediateGoals(r) => vec![("success_reward", r.success_reward), ("goal_reward", r.goal_reward)],
            Task::Distance(r) => {
                vec![("success_reward", r.success_reward), ("proximity_weight", r.proximity_weight)]
            }
        };
        for (name, v) in values {
            if !v.is_finite() {
                return Err(EnvError::Config(format!("{name} is {v}; it must be finite")));
            }
            if name == "start_noise" && v < 0.0 {
                return Err(EnvError::Config(format!("start_noise is {v}; it must be >= 0")));
            }
        }
        Ok(())
    }
}

/// A task's keyword arguments: the hard variant's, the shared rules, the task's own (one flat
/// JSON object, as `gym.make` takes them).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct TaskConfig<R> {
    #[serde(flatten)]
    pub lander: HardLanderConfig,
    #[serde(flatten)]
    pub rules: TaskRules,
    #[serde(flatten)]
    pub reward: R,
}

/// What the episode has reached so far (exported with the state).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
struct Progress {
    success: bool,
    /// The takeoff goal, the center goal.
    goals: [bool; 2],
    crashed: bool,
    out_of_bounds: bool,
}

/// A hard-LunarLander task (see the module documentation).
pub struct LunarLanderTask {
    task: Task,
    rules: TaskRules,
    env: LunarLander,
    /// The takeoff goal, the center goal, the pad's landing point; the pad's centre x.
    goals: [(f64, f64); 2],
    landing_point: (f64, f64),
    pad_x: f64,
    progress: Progress,
}

fn distance(s: &LanderStatus, p: (f64, f64)) -> f64 {
    ((s.x - p.0).powi(2) + (s.y - p.1).powi(2)).sqrt()
}

impl LunarLanderTask {
    pub fn new(lander: &HardLanderConfig, rules: TaskRules, task: Task) -> Result<Self, EnvError> {
        let scene = Self::check(lander, &rules, &task)?;
        let env = LunarLander::with_scene(lander.gymnasium(), scene, task.id())?;
        let origin = env.scene().observation_origin();
        Ok(LunarLanderTask {
            goals: [(lander.start_x, rules.cruise_y), (lander.platform_x, rules.cruise_y)],
            landing_point: (lander.platform_x, origin.1),
            pad_x: lander.platform_x,
            task,
            rules,
            env,
            progress: Progress::default(),
        })
    }

    /// Checks the arguments (the typed error names the bad one); returns the task's scene.
    pub fn check(lander: &HardLanderConfig, rules: &TaskRules, task: &Task) -> Result<Scene, EnvError> {
        task.check()?;
        let pad_y = lander.pad_y();
        for (name, v) in [
            ("cruise_y", rules.cruise_y),
            ("goal_radius", rules.goal_radius),
            ("landing_tolerance", rules.landing_tolerance),
            ("landing_speed", rules.landing_speed),
            ("ceiling", rules.ceiling),
            ("crash_reward", rules.crash_reward),
        ] {
            if !v.is_finite() {
                return Err(EnvError::Config(format!("{name} is {v}; it must be finite")));
            }
        }
        for (name, v) in
            [("goal_radius", rules.goal_radius), ("landing_tolerance", rules.landing_tolerance), ("landing_speed", rules.landing_speed)]
        {
            if v <= 0.0 {
                return Err(EnvError::Config(format!("{name} is {v}; it must be positive")));
            }
        }
        if !(pad_y < rules.cruise_y && rules.cruise_y < rules.ceiling) {
            return Err(EnvError::Config(format!(
                "cruise_y is {}; it must lie between the platform's top ({pad_y}) and the ceiling ({})",
                rules.cruise_y, rules.ceiling
            )));
        }
        let start = match task {
            Task::Center(r) => {
                Start::Airborne { x: lander.start_x, y: rules.cruise_y, noise_x: r.start_noise, noise_y: r.start_noise }
            }
            Task::Land(r) => {
                Start::Airborne { x: lander.platform_x, y: rules.cruise_y, noise_x: r.start_noise, noise_y: r.start_noise }
            }
            _ => lander.resting_start(),
        };
        lander.scene(start)
    }

    /// The task as `make` builds it, in its `TimeLimit`.
    pub fn make(lander: &HardLanderConfig, rules: TaskRules, task: Task) -> Result<TimeLimit<Self>, EnvError> {
        let limit = task.max_episode_steps();
        Ok(TimeLimit::new(Self::new(lander, rules, task)?, limit))
    }

    pub fn task(&self) -> &Task {
        &self.task
    }

    /// The hard variant underneath (its physics, geometry and picture).
    pub fn lander(&self) -> &LunarLander {
        &self.env
    }

    /// The task's goal points: takeoff's and center's goals, the pad's landing point.
    pub fn goal_points(&self) -> [(f64, f64); 3] {
        [self.goals[0], self.goals[1], self.landing_point]
    }

    /// Both legs down on the pad, near its centre, slow, not crashed.
    pub fn safe_landing(&self, s: &LanderStatus) -> bool {
        s.leg_contact[0]
            && s.leg_contact[1]
            && !s.game_over
            && (s.x - self.pad_x).abs() <= self.rules.landing_tolerance
            && (s.vx * s.vx + s.vy * s.vy).sqrt() <= self.rules.landing_speed
    }

    /// The task's reward and termination for the state just reached; updates the progress.
    fn judge(&mut self, s: &LanderStatus) -> (f64, bool) {
        let reached = [0, 1].map(|k| distance(s, self.goals[k]) <= self.rules.goal_radius);
        let new_goals = [0, 1].map(|k| reached[k] && !self.progress.goals[k]);
        for (goal, reached) in self.progress.goals.iter_mut().zip(reached) {
            *goal |= reached;
        }
        let landed = self.safe_landing(s);
        let both_legs = s.leg_contact[0] && s.leg_contact[1];
        let proximity = |w: f64, p: (f64, f64)| w / (1.0 + distance(s, p));
        let (reward, success) = match &self.task {
            Task::Takeoff(r) => (proximity(r.proximity_weight, self.goals[0]) - r.vx_penalty * s.vx.abs(), reached[0]),
            Task::Center(r) => (proximity(r.proximity_weight, self.goals[1]) - r.vy_penalty * s.vy.abs(), reached[1]),
            Task::Land(r) => {
                let mut reward = proximity(r.proximity_weight, self.landing_point);
                if both_legs {
                    reward += r.legs_bonus;
                }
                if landed {
                    reward += r.success_reward;
                }
                (reward, landed)
            }
            Task::Selector(r) | Task::Sparse(r) => (if landed { r.success_reward } else { 0.0 }, landed),
            Task::IntermediateGoals(r) => {
                let goals = new_goals.iter().filter(|&&g| g).count() as f64 * r.goal_reward;
                (goals + if landed { r.success_reward } else { 0.0 }, landed)
            }
            Task::Distance(r) => {
                let landing = if landed { r.success_reward } else { 0.0 };
                (proximity(r.proximity_weight, self.landing_point) + landing, landed)
            }
        };
        self.progress.success |= success;
        let out_of_bounds = ((s.x - WORLD_W / 2.0) / (WORLD_W / 2.0)).abs() >= 1.0 || s.y > self.rules.ceiling;
        if s.game_over || out_of_bounds {
            self.progress.crashed = s.game_over;
            self.progress.out_of_bounds = out_of_bounds;
            return (self.rules.crash_reward, true);
        }
        (reward, success && self.task.ends_on_success())
    }
}

fn bit(b: bool) -> f64 {
    if b {
        1.0
    } else {
        0.0
    }
}

impl Env for LunarLanderTask {
    fn id(&self) -> &str {
        self.task.id()
    }

    fn observation_space(&self) -> &Space {
        self.env.observation_space()
    }

    fn action_space(&self) -> &Space {
        self.env.action_space()
    }

    fn reset(&mut self, seed: Option<u64>, obs: &mut [f32]) -> Result<(), EnvError> {
        self.env.reset(seed, obs)?;
        self.progress = Progress::default();
        Ok(())
    }

    fn step(&mut self, action: Action<'_>, obs: &mut [f32]) -> Result<Step, EnvError> {
        // Gymnasium's reward and termination are computed and left unused.
        self.env.step(action, obs)?;
        let status = self.env.lander_status().ok_or(EnvError::NotReset)?;
        let (reward, terminated) = self.judge(&status);
        Ok(Step { reward, terminated, truncated: false })
    }

    /// `success` (the task's target reached in this episode: its goal for takeoff and center, a
    /// safe landing otherwise), `crashed`, `out_of_bounds`, and `goals_reached` (how many of the
    /// takeoff and center goals the episode has passed through).
    fn info(&self) -> Vec<(&'static str, f64)> {
        let p = &self.progress;
        vec![
            ("success", bit(p.success)),
            ("crashed", bit(p.crashed)),
            ("out_of_bounds", bit(p.out_of_bounds)),
            ("goals_reached", p.goals.iter().filter(|&&g| g).count() as f64),
        ]
    }

    /// The hard variant's picture, with the task's goals ringed (`goal_radius`) in green.
    fn render(&self) -> Option<Canvas> {
        let mut c = self.env.render()?;
        let goals: &[(f64, f64)] = match self.task {
            Task::Takeoff(_) => &self.goals[..1],
            Task::Center(_) => &self.goals[1..],
            Task::IntermediateGoals(_) => &self.goals[..],
            _ => &[],
        };
        let scale = super::lunar_lander::SCALE;
        let r = self.rules.goal_radius * scale;
        for &(x, y) in goals {
            let (cx, cy) = (x * scale, c.height as f64 - y * scale);
            let ring: Vec<(f64, f64)> = (0..32)
                .map(|k| {
                    let a = k as f64 * std::f64::consts::TAU / 32.0;
                    (cx + r * a.cos(), cy + r * a.sin())
                })
                .collect();
            c.stroke_polygon(&ring, [0, 200, 0], 1.5);
        }
        Some(c)
    }

    fn physics_clock(&mut self) -> Option<&mut crate::PhysicsClock> {
        self.env.physics_clock()
    }

    fn state(&self) -> SimState {
        let mut state = self.env.state();
        if !state.data.is_empty() {
            let p = &self.progress;
            state.data.extend([p.success, p.goals[0], p.goals[1], p.crashed, p.out_of_bounds].map(bit));
        }
        state
    }

    fn set_state(&mut self, state: &SimState, obs: &mut [f32]) -> Result<(), EnvError> {
        if state.env_id != self.id() {
            return Err(EnvError::State(format!("a state of {:?} given to {:?}", state.env_id, self.id())));
        }
        let n = state.data.len();
        if n < TASK_TAIL {
            return Err(EnvError::State(format!("{} needs its {TASK_TAIL} task values, got {n} values", self.id())));
        }
        let tail = &state.data[n - TASK_TAIL..];
        let mut flags = [false; TASK_TAIL];
        for (f, &v) in flags.iter_mut().zip(tail) {
            *f = if v == 1.0 {
                true
            } else if v == 0.0 {
                false
            } else {
                return Err(EnvError::State(format!("task value {v} is not 0 or 1")));
            };
        }
        let inner = SimState { data: state.data[..n - TASK_TAIL].to_vec(), ..state.clone() };
        self.env.set_state(&inner, obs)?;
        self.progress =
            Progress { success: flags[0], goals: [flags[1], flags[2]], crashed: flags[3], out_of_bounds: flags[4] };
        Ok(())
    }
}

// ---- Registry entries (`crate::registry` lists them) ----

/// A task's reward parameters as its registry entry declares them.
pub trait TaskReward: Serialize + DeserializeOwned + Default {
    /// The kwargs weighting the reward's terms (`KwargsSchema::reward_weights`).
    const REWARD_WEIGHTS: &'static [&'static str];
    /// The kwarg scaling the start's noise, if the start has any.
    const INIT_NOISE: Option<&'static str> = None;
}

impl TaskReward for TakeoffReward {
    const REWARD_WEIGHTS: &'static [&'static str] = &["proximity_weight", "vx_penalty", "crash_reward"];
}
impl TaskReward for CenterReward {
    const REWARD_WEIGHTS: &'static [&'static str] = &["proximity_weight", "vy_penalty", "crash_reward"];
    const INIT_NOISE: Option<&'static str> = Some("start_noise");
}
impl TaskReward for LandReward {
    const REWARD_WEIGHTS: &'static [&'static str] = &["proximity_weight", "legs_bonus", "success_reward", "crash_reward"];
    const INIT_NOISE: Option<&'static str> = Some("start_noise");
}
impl TaskReward for SparseReward {
    const REWARD_WEIGHTS: &'static [&'static str] = &["success_reward", "crash_reward"];
}
impl TaskReward for GoalsReward {
    const REWARD_WEIGHTS: &'static [&'static str] = &["success_reward", "goal_reward", "crash_reward"];
}
impl TaskReward for DistanceReward {
    const REWARD_WEIGHTS: &'static [&'static str] = &["success_reward", "proximity_weight", "crash_reward"];
}

fn kwargs_defaults<R: TaskReward>() -> Map<String, Value> {
    defaults_of(&TaskConfig::<R>::default(), &[])
}

/// `configure` of a task's entry: the kwargs as [`TaskConfig<R>`], checked, built on demand.
fn configure<R: TaskReward>(kwargs: &Map<String, Value>, task: fn(R) -> Task) -> Result<Build, EnvError> {
    let c: TaskConfig<R> = typed(kwargs)?;
    let task = task(c.reward);
    LunarLanderTask::check(&c.lander, &c.rules, &task)?;
    let (lander, rules) = (c.lander, c.rules);
    Ok(Build::new(move || LunarLanderTask::new(&lander, rules, task)))
}

/// A task's entry, its kwargs those of [`TaskConfig<R>`].
const fn entry<R: TaskReward>(
    id: &'static str,
    max_episode_steps: u64,
    success: Option<Success>,
    configure: fn(&Map<String, Value>) -> Result<Build, EnvError>,
) -> EnvSpec {
    EnvSpec {
        id,
        engine: Engine::Box2d,
        domain: Some(Domain::LunarLander),
        max_episode_steps,
        dt: 0.02,
        success,
        renders: true,
        presets: DefaultPresets::new("C.1", "C.4"),
        kwargs: KwargsSchema { defaults: kwargs_defaults::<R>, reward_weights: R::REWARD_WEIGHTS, init_noise: R::INIT_NOISE },
        configure,
    }
}

/// Land, the selector's task and the baselines end only on their safe landing or with
/// `crash_reward` (-100 by default). Takeoff's and center's success (their goal reached at some
/// step, the `success` info) cannot be read from how an episode ends: `None` for now.
const LANDS: Option<Success> = Some(Success::TerminatesWithoutReward(-100.0));

/// The seven task entries, in [`Task::all`]'s order.
pub const TASK_SPECS: [EnvSpec; 7] = [
    entry::<TakeoffReward>("LunarLanderHard-Takeoff-v0", SKILL_MAX_EPISODE_STEPS, None, |k| configure(k, Task::Takeoff)),
    entry::<CenterReward>("LunarLanderHard-Center-v0", SKILL_MAX_EPISODE_STEPS, None, |k| configure(k, Task::Center)),
    entry::<LandReward>("LunarLanderHard-Land-v0", SKILL_MAX_EPISODE_STEPS, LANDS, |k| configure(k, Task::Land)),
    entry::<SparseReward>("LunarLanderHard-Selector-v0", TASK_MAX_EPISODE_STEPS, LANDS, |k| configure(k, Task::Selector)),
    entry::<SparseReward>("LunarLanderHard-Sparse-v0", TASK_MAX_EPISODE_STEPS, LANDS, |k| configure(k, Task::Sparse)),
    entry::<GoalsReward>("LunarLanderHard-IntermediateGoals-v0", TASK_MAX_EPISODE_STEPS, LANDS, |k| {
        configure(k, Task::IntermediateGoals)
    }),
    entry::<DistanceReward>("LunarLanderHard-Distance-v0", TASK_MAX_EPISODE_STEPS, LANDS, |k| configure(k, Task::Distance)),
];
