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
use crate::registry::lunar_lander_entry;
use crate::spec::{typed, Build, EnvSpec, Success};
use crate::task::{bit, flags, task_kwargs, TaskLayer, TaskReward};
use crate::{Env, EnvError, Step, TimeLimit};
use devvfs_core::canvas::Canvas;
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
    /// Default 1.0: trained at 0.5, center hovered about a unit from its goal and reached it in
    /// 0 of 20 evaluation episodes (0.8M steps, seed 1); trained at 1.0 it reached even the
    /// 0.5 circle in 20 of 20.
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
            goal_radius: 1.0,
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
    /// Potential shaping: this much per unit of distance closed toward the goal (see
    /// [`approach`]).
    pub approach_weight: f64,
    /// Paid once, on the step the goal is first reached.
    pub goal_reward: f64,
    /// Whether reaching the goal ends the episode (see [`END_ON_GOAL`]).
    pub end_on_goal: bool,
    /// Training's wider start: the height above resting drawn from [0, `start_lift`] (zero
    /// velocity, upright), except that a `rest_fraction` share of the starts rest on the ground;
    /// 0 (the default): the thesis's resting start itself. See [`TAKEOFF_START_LIFT`].
    pub start_lift: f64,
    /// The share of starts at rest when `start_lift` > 0 (in [0, 1)).
    pub rest_fraction: f64,
    /// Resting starts begin at the first reset after this many steps of the environment
    /// (lifted starts only before). See [`TAKEOFF_REST_AFTER_STEPS`].
    pub rest_after_steps: u64,
}

impl Default for TakeoffReward {
    fn default() -> Self {
        TakeoffReward {
            proximity_weight: 1.0,
            vx_penalty: 0.5,
            approach_weight: APPROACH_WEIGHT,
            goal_reward: GOAL_REWARD,
            end_on_goal: END_ON_GOAL,
            start_lift: 0.0,
            rest_fraction: TAKEOFF_REST_FRACTION,
            rest_after_steps: TAKEOFF_REST_AFTER_STEPS,
        }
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
    /// Potential shaping toward the goal (see [`approach`]).
    pub approach_weight: f64,
    /// Paid once, on the step the goal is first reached.
    pub goal_reward: f64,
    /// Whether reaching the goal ends the episode (see [`END_ON_GOAL`]).
    pub end_on_goal: bool,
    pub start_noise: f64,
}

impl Default for CenterReward {
    fn default() -> Self {
        CenterReward { proximity_weight: 1.0, vy_penalty: 0.5, approach_weight: APPROACH_WEIGHT, goal_reward: GOAL_REWARD, end_on_goal: END_ON_GOAL, start_noise: 0.5 }
    }
}

/// Land's start (above the pad at the cruise height, ± `start_noise` in x and y, velocity
/// ± `start_vx_noise`, ± `start_vy_noise`: zero by default) and reward:
/// `proximity_weight / (1 + d)` each step, d the distance to the pad's landing point (the
/// observation's origin), `legs_bonus` on each step both legs touch, and `success_reward` on
/// the safe landing, which ends the episode.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct LandReward {
    pub proximity_weight: f64,
    /// Potential shaping toward the landing point (see [`approach`]).
    pub approach_weight: f64,
    pub legs_bonus: f64,
    pub success_reward: f64,
    pub start_noise: f64,
    /// The start's horizontal and vertical velocity noise (world units per second): the
    /// programme trains land from moving starts like those center hands over
    /// (configs/lunarlander-devvfs.yaml `train_config`; docs/DECISIONS.md).
    pub start_vx_noise: f64,
    pub start_vy_noise: f64,
}

impl Default for LandReward {
    fn default() -> Self {
        LandReward {
            proximity_weight: 1.0,
            approach_weight: APPROACH_WEIGHT,
            legs_bonus: 1.0,
            success_reward: LAND_SUCCESS_REWARD,
            start_noise: 0.5,
            start_vx_noise: 0.0,
            start_vy_noise: 0.0,
        }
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

    /// Whether reaching success ends the episode (a safe landing does; takeoff and center by
    /// their `end_on_goal`).
    fn ends_on_success(&self) -> bool {
        match self {
            Task::Takeoff(r) => r.end_on_goal,
            Task::Center(r) => r.end_on_goal,
            _ => true,
        }
    }

    fn check(&self) -> Result<(), EnvError> {
        let values: Vec<(&str, f64)> = match self {
            Task::Takeoff(r) => {
                if !(r.start_lift >= 0.0 && r.start_lift.is_finite()) {
                    return Err(EnvError::Config(format!("start_lift is {}; it must be finite and >= 0", r.start_lift)));
                }
                if !(0.0..1.0).contains(&r.rest_fraction) {
                    return Err(EnvError::Config(format!("rest_fraction is {}; it must lie in [0, 1)", r.rest_fraction)));
                }
                vec![("proximity_weight", r.proximity_weight), ("vx_penalty", r.vx_penalty)]
            }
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
                ("start_vx_noise", r.start_vx_noise),
                ("start_vy_noise", r.start_vy_noise),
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
            if name.starts_with("start_") && v < 0.0 {
                return Err(EnvError::Config(format!("{name} is {v}; it must be >= 0")));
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
pub struct Progress {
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
    /// Steps taken so far, and the start the resets after takeoff's `rest_after_steps` switch
    /// to (`None` once switched, or where the start never changes).
    steps: u64,
    later_start: Option<(u64, Start)>,
}

/// Default of the skills' `approach_weight`: 10 per unit of distance closed. With the
/// per-step proximity term alone (about 0.14 a step on the ground, 1 at the goal) PPO with
/// Table C.1 settles, within 0.3M steps, on resting where it starts (takeoff: every action
/// risks the -100 crash, resting earns 28 per episode for sure); the approach term pays at
/// once for moving toward the goal, as Gymnasium's own LunarLander shaping does.
pub const APPROACH_WEIGHT: f64 = 10.0;

/// Default of takeoff's and center's `goal_reward`: 300, more than hovering near the goal can
/// collect from the proximity term for the rest of the horizon (below `proximity_weight` x 200
/// steps). At 100, takeoff (seed 1, lifted starts, 0.8M steps) learned to hover 1.09 from its
/// goal, just outside the 1.0 radius, collecting about 0.48 a step, in 20 of 20 episodes; at
/// 300 it reached the goal in 20 of 20.
pub const GOAL_REWARD: f64 = 300.0;

/// Default of takeoff's and center's `end_on_goal`: true. The thesis ends them only on crash or
/// leaving the bounds (L366-368) and counts success as reaching the target (L397). Run that way
/// (goal not ending the episode), PPO with Table C.1 on takeoff settled on resting where it
/// starts, in every seed tried: full throttle reaches the goal and then leaves through the
/// ceiling (-100), random actions earn less than resting, and the policy's entropy went to 0
/// (return 31.4, the resting return, after 0.8M steps). Ending the episode on the goal, with
/// `goal_reward`, makes reaching it the best outcome; inside a selector an option runs its
/// T_option steps whatever the skill's own episode would have done.
pub const END_ON_GOAL: bool = true;

/// Height of the resting lander's hull origin above the ground (measured: 0.63 world units).
const REST_HEIGHT: f64 = 0.63;

/// Default of takeoff's `rest_fraction`: 0.5. Takeoff trains from a wider start than the
/// thesis's (configs/lunarlander-devvfs.yaml: `train_config: {start_lift: 5.0}`) and is
/// evaluated from the thesis's resting start. From the resting start alone PPO never leaves the
/// ground: a quarter of the steps on the main engine (a uniform policy) does not lift the lander
/// at all, so every policy near the uniform one earns the resting return and the gradient is
/// flat; half the steps hop it and the side drift costs more than the height gains; only three
/// quarters or more climb (measured with fixed-mix policies: resting 31.4, 25% main 26.2, 50%
/// -69.9, 75% 60.1, 100% 157.4). Lifted up to 2.0 above rest it still rested (0/20); lifted
/// anywhere up to 5.0 (the goal's height) it learned to climb in the air, but a policy that
/// never sees its legs on the ground need not fire from there (seed 2: 20/20 from lifted
/// starts, 0/20 from rest). Half the starts at rest show it the resting state with the climb
/// already learned around it.
pub const TAKEOFF_REST_FRACTION: f64 = 0.5;

/// Default of takeoff's `rest_after_steps`: 300,000. With resting starts from the first
/// episode, whether PPO learns to fire from the ground depended on the seed (0.8M steps, 20
/// evaluation episodes from rest: seeds 1, 3, 4, 5 20/20, seed 2 0/20; with 0.8 of the starts
/// at rest seeds 3 and 4 failed instead; without the proximity term seed 1): early on, exploring
/// from the ground earns less than resting (a uniform policy: 26.2 against 31.4), the policy
/// settles on resting there before it can climb, and a near-deterministic policy never fires
/// the few consecutive main-engine steps that lift the lander. Lifted starts only, the climb is
/// learned within about 2000 episodes (seed 2: return 329 after 2081 episodes, 0.1M steps);
/// after that, from the ground the policy fires as it does just above it. Measured as two
/// phases (0.3M steps without resting starts, then resumed with half of them: 20/20 in each of
/// seeds 1-5); resting starts after 3000 episodes (0.13M steps) instead gave seed 2 9/20
/// (docs/RESULTS.md).
pub const TAKEOFF_REST_AFTER_STEPS: u64 = 300_000;

/// Default of land's `success_reward`: 500. At 200 (what hovering over the pad for the whole
/// 200-step horizon collects from the proximity term) PPO with Table C.1 learned to hover and
/// landed safely in 1 of 20 evaluation episodes after 0.8M steps (seed 1): landing ended the
/// episode for no more than hovering paid. 500 makes the landing worth more than any hover.
pub const LAND_SUCCESS_REWARD: f64 = 500.0;

/// Takeoff's lifted start: heights uniform over [rest - below, rest + `lift`], the part below
/// rest raised to it (see `Start::Airborne`), so that `rest_fraction` of the starts rest.
fn takeoff_start(lander: &HardLanderConfig, lift: f64, rest_fraction: f64) -> Start {
    let below = lift * rest_fraction / (1.0 - rest_fraction);
    Start::Airborne { x: lander.start_x, y: lander.ground_y + REST_HEIGHT + (lift - below) / 2.0, noise_x: 0.0, noise_y: (lift + below) / 2.0, noise_vx: 0.0, noise_vy: 0.0 }
}

/// The potential-shaping term `weight * d/dt(-distance to p) * dt`: summed over an
/// episode it is `weight` times the distance closed (no reward for standing still, so it
/// cannot be farmed), computed from the hull's velocity, so no state is kept.
fn approach(weight: f64, s: &LanderStatus, p: (f64, f64)) -> f64 {
    let (dx, dy) = (p.0 - s.x, p.1 - s.y);
    let d = (dx * dx + dy * dy).sqrt();
    if d < 1e-9 {
        return 0.0;
    }
    weight * (dx * s.vx + dy * s.vy) / d / super::lunar_lander::FPS
}

fn distance(s: &LanderStatus, p: (f64, f64)) -> f64 {
    ((s.x - p.0).powi(2) + (s.y - p.1).powi(2)).sqrt()
}

impl LunarLanderTask {
    pub fn new(lander: &HardLanderConfig, rules: TaskRules, task: Task) -> Result<Self, EnvError> {
        let scene = Self::check(lander, &rules, &task)?;
        let env = LunarLander::with_scene(lander.gymnasium(), scene, task.id())?;
        let origin = env.scene().observation_origin();
        let later_start = match &task {
            Task::Takeoff(r) if r.start_lift > 0.0 && r.rest_fraction > 0.0 && r.rest_after_steps > 0 => {
                Some((r.rest_after_steps, takeoff_start(lander, r.start_lift, r.rest_fraction)))
            }
            _ => None,
        };
        Ok(LunarLanderTask {
            goals: [(lander.start_x, rules.cruise_y), (lander.platform_x, rules.cruise_y)],
            landing_point: (lander.platform_x, origin.1),
            pad_x: lander.platform_x,
            task,
            rules,
            env,
            progress: Progress::default(),
            steps: 0,
            later_start,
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
            Task::Takeoff(r) if r.start_lift > 0.0 => {
                takeoff_start(lander, r.start_lift, if r.rest_after_steps > 0 { 0.0 } else { r.rest_fraction })
            }
            Task::Center(r) => {
                Start::Airborne { x: lander.start_x, y: rules.cruise_y, noise_x: r.start_noise, noise_y: r.start_noise, noise_vx: 0.0, noise_vy: 0.0 }
            }
            Task::Land(r) => {
                Start::Airborne {
                    x: lander.platform_x,
                    y: rules.cruise_y,
                    noise_x: r.start_noise,
                    noise_y: r.start_noise,
                    noise_vx: r.start_vx_noise,
                    noise_vy: r.start_vy_noise,
                }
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
            Task::Takeoff(r) => (
                proximity(r.proximity_weight, self.goals[0]) + approach(r.approach_weight, s, self.goals[0]) - r.vx_penalty * s.vx.abs()
                    + if new_goals[0] { r.goal_reward } else { 0.0 },
                reached[0],
            ),
            Task::Center(r) => (
                proximity(r.proximity_weight, self.goals[1]) + approach(r.approach_weight, s, self.goals[1]) - r.vy_penalty * s.vy.abs()
                    + if new_goals[1] { r.goal_reward } else { 0.0 },
                reached[1],
            ),
            Task::Land(r) => {
                let mut reward = proximity(r.proximity_weight, self.landing_point) + approach(r.approach_weight, s, self.landing_point);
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

impl TaskLayer for LunarLanderTask {
    type Inner = LunarLander;
    type Progress = Progress;
    const TAIL: usize = TASK_TAIL;

    fn inner_env(&self) -> &LunarLander {
        &self.env
    }

    fn inner_env_mut(&mut self) -> &mut LunarLander {
        &mut self.env
    }

    fn before_reset(&mut self) -> Result<(), EnvError> {
        if let Some((after, start)) = self.later_start {
            if self.steps >= after {
                self.env.set_start(start)?;
                self.later_start = None;
            }
        }
        Ok(())
    }

    fn progress_mut(&mut self) -> &mut Progress {
        &mut self.progress
    }

    /// Gymnasium's reward and termination (`_gymnasium`) are computed and left unused.
    fn judge_step(&mut self, _gymnasium: &Step, _obs: &[f32]) -> Result<(f64, bool), EnvError> {
        let status = self.env.lander_status().ok_or(EnvError::NotReset)?;
        self.steps += 1;
        Ok(self.judge(&status))
    }

    /// `success` (the task's target reached in this episode: its goal for takeoff and center, a
    /// safe landing otherwise), `crashed`, `out_of_bounds`, and `goals_reached` (how many of the
    /// takeoff and center goals the episode has passed through).
    fn task_info(&self) -> Vec<(&'static str, f64)> {
        let p = &self.progress;
        vec![
            ("success", bit(p.success)),
            ("crashed", bit(p.crashed)),
            ("out_of_bounds", bit(p.out_of_bounds)),
            ("goals_reached", p.goals.iter().filter(|&&g| g).count() as f64),
        ]
    }

    /// The hard variant's picture, with the task's goals ringed (`goal_radius`) in green.
    fn task_render(&self) -> Option<Canvas> {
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

    fn progress_values(&self) -> Vec<f64> {
        let p = &self.progress;
        [p.success, p.goals[0], p.goals[1], p.crashed, p.out_of_bounds].map(bit).to_vec()
    }

    fn read_progress(&self, tail: &[f64]) -> Result<Progress, String> {
        let names = ["success", "the takeoff goal reached", "the center goal reached", "crashed", "out_of_bounds"];
        let [success, takeoff, center, crashed, out_of_bounds] = flags(tail, names)?;
        Ok(Progress { success, goals: [takeoff, center], crashed, out_of_bounds })
    }
}

// ---- Registry entries (`crate::registry` lists them) ----

impl TaskReward for TakeoffReward {
    const REWARD_WEIGHTS: &'static [&'static str] = &["proximity_weight", "approach_weight", "goal_reward", "vx_penalty", "crash_reward"];
}
impl TaskReward for CenterReward {
    const REWARD_WEIGHTS: &'static [&'static str] = &["proximity_weight", "approach_weight", "goal_reward", "vy_penalty", "crash_reward"];
    const INIT_NOISE: Option<&'static str> = Some("start_noise");
}
impl TaskReward for LandReward {
    const REWARD_WEIGHTS: &'static [&'static str] = &["proximity_weight", "approach_weight", "legs_bonus", "success_reward", "crash_reward"];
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
    lunar_lander_entry(id, max_episode_steps, success, task_kwargs::<TaskConfig<R>, R>(), configure)
}

/// Every task's success is its `success` info at the episode's last step: takeoff's and
/// center's goal reached at some step (the task keeps it set; how the episode ends does not
/// show it), land's, the selector's and the baselines' safe landing (whatever `crash_reward` is).
const TASK_SUCCESS: Option<Success> = Some(Success::InfoFlag("success"));

/// The seven task entries, in [`Task::all`]'s order.
pub const TASK_SPECS: [EnvSpec; 7] = [
    entry::<TakeoffReward>("LunarLanderHard-Takeoff-v0", SKILL_MAX_EPISODE_STEPS, TASK_SUCCESS, |k| configure(k, Task::Takeoff)),
    entry::<CenterReward>("LunarLanderHard-Center-v0", SKILL_MAX_EPISODE_STEPS, TASK_SUCCESS, |k| configure(k, Task::Center)),
    entry::<LandReward>("LunarLanderHard-Land-v0", SKILL_MAX_EPISODE_STEPS, TASK_SUCCESS, |k| configure(k, Task::Land)),
    entry::<SparseReward>("LunarLanderHard-Selector-v0", TASK_MAX_EPISODE_STEPS, TASK_SUCCESS, |k| configure(k, Task::Selector)),
    entry::<SparseReward>("LunarLanderHard-Sparse-v0", TASK_MAX_EPISODE_STEPS, TASK_SUCCESS, |k| configure(k, Task::Sparse)),
    entry::<GoalsReward>("LunarLanderHard-IntermediateGoals-v0", TASK_MAX_EPISODE_STEPS, TASK_SUCCESS, |k| {
        configure(k, Task::IntermediateGoals)
    }),
    entry::<DistanceReward>("LunarLanderHard-Distance-v0", TASK_MAX_EPISODE_STEPS, TASK_SUCCESS, |k| configure(k, Task::Distance)),
];
