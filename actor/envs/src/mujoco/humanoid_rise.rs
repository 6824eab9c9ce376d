//! The Humanoid selector's task and the flat baselines' (thesis 7.1.3-7.1.4): from the crawl
//! posture (with the chain skills' start noise), rise to a torso height of 1.2 m and walk. Each
//! entry is Humanoid-v4's physics and 376-dim observation with its own reward:
//!
//! - `Humanoid-Rise-Selector-v0` and `-Sparse-v0`: `upright_reward + forward_weight v_x`, paid
//!   only while the torso is at `target_height` or above (the selector's reward and the sparse
//!   baseline's, and RND's extrinsic reward);
//! - `-IntermediateGoals-v0`: the same, plus `goal_reward` the first time each of the kneel,
//!   lunge and stand postures is reached, the observation followed by the joint error to the
//!   crawl, kneel, lunge and stand postures (380 values);
//! - `-Distance-v0`: HumanoidStandup-v4's reward, `height_weight z / timestep - ctrl_cost_weight
//!   ||u||^2 - impact_weight min(5e-7 ||cfrc_ext||^2, 10) + alive_reward` (the thesis's "original
//!   environment reward ... proportional to torso height (z/dt)"; HIRO-PPO's best reward).
//!
//! No episode ends early but on a divergence (a fall is not an end: a crawl start lies lower
//! than any floor would be); the limit is Humanoid-v4's 1000 steps. `info` carries the thesis's
//! evaluation (4.3, 7.1.4): whether the target height was reached (`success`), forward motion,
//! torso height, energy `sum u^2`, the COM stability margin. Defaults and reasons:
//! docs/DECISIONS.md ("Humanoid rise tasks").
//!
//! # State layout
//!
//! `SimState::data` is Humanoid-v4's state followed by [`TASK_TAIL`] values: the target height
//! reached (1 or 0), the COM's x when it was first reached (0 before), forward motion, the kneel,
//! lunge and stand goals reached, diverged (each 1 or 0).

use super::humanoid::Humanoid;
use super::humanoid_tasks::{check_ranges_kwarg, load_posture, ObsTail, PosturalHumanoid, StartNoise};
use crate::registry::humanoid_task_entry;
use crate::spec::{typed, Build, EnvSpec, Success};
use crate::task::{bit, flags, task_kwargs, TaskLayer, TaskReward};
use crate::{EnvError, Step};
use serde::{Deserialize, Serialize};
use serde_json::{Map, Value};

/// Values the task appends to Humanoid-v4's state (see the module documentation).
pub const TASK_TAIL: usize = 7;
/// The rise tasks' episode limit: Humanoid-v4's (6.7 options of T_option = 150).
pub const RISE_MAX_EPISODE_STEPS: u64 = 1000;
/// Where every rise task starts.
pub const START_POSTURE: &str = "crawl";
/// The intermediate-goals baseline's sub-postures: the joint error to each follows the
/// observation; reaching each after the first pays `goal_reward` once.
pub const SUB_POSTURES: [&str; 4] = ["crawl", "kneel", "lunge", "stand"];

/// What every rise task shares: the target height, forward motion, and the start noise.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct RiseRules {
    /// z* (m): the target-height rate's threshold and where the upright reward begins.
    pub target_height: f64,
    /// Forward motion: the COM this far (m) ahead of its x when the torso first reached
    /// `target_height`, with the torso at `walk_height` or above at that step.
    pub forward_distance: f64,
    pub walk_height: f64,
    #[serde(flatten)]
    pub noise: StartNoise,
}

impl Default for RiseRules {
    fn default() -> Self {
        RiseRules { target_height: 1.2, forward_distance: 1.0, walk_height: 0.8, noise: StartNoise::default() }
    }
}

/// The selector's and the sparse baseline's reward: `upright_reward + forward_weight v_x` while
/// the torso is at the target height or above, else 0.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct UprightReward {
    pub upright_reward: f64,
    pub forward_weight: f64,
}

impl Default for UprightReward {
    fn default() -> Self {
        UprightReward { upright_reward: 1.0, forward_weight: 1.0 }
    }
}

/// The intermediate-goals baseline's reward: [`UprightReward`]'s, and `goal_reward` the first time
/// each of kneel, lunge and stand is reached: the torso within `goal_height_tolerance` of the
/// posture's height and the joint error to it at most `goal_error`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct GoalsReward {
    pub upright_reward: f64,
    pub forward_weight: f64,
    pub goal_reward: f64,
    pub goal_height_tolerance: f64,
    pub goal_error: f64,
}

impl Default for GoalsReward {
    fn default() -> Self {
        GoalsReward { upright_reward: 1.0, forward_weight: 1.0, goal_reward: 50.0, goal_height_tolerance: 0.1, goal_error: 1.0 }
    }
}

/// The distance baseline's reward: HumanoidStandup-v4's (see the module documentation).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct DistanceReward {
    pub height_weight: f64,
    pub ctrl_cost_weight: f64,
    pub impact_weight: f64,
    pub alive_reward: f64,
}

impl Default for DistanceReward {
    fn default() -> Self {
        DistanceReward { height_weight: 1.0, ctrl_cost_weight: 0.1, impact_weight: 1.0, alive_reward: 1.0 }
    }
}

/// One rise task and its reward's parameters.
#[derive(Clone, Debug, PartialEq)]
pub enum RiseTask {
    Selector(UprightReward),
    Sparse(UprightReward),
    IntermediateGoals(GoalsReward),
    Distance(DistanceReward),
}

impl RiseTask {
    /// Every task, with its default reward, in [`RISE_TASK_SPECS`]' order.
    pub fn all() -> [RiseTask; 4] {
        [
            RiseTask::Selector(UprightReward::default()),
            RiseTask::Sparse(UprightReward::default()),
            RiseTask::IntermediateGoals(GoalsReward::default()),
            RiseTask::Distance(DistanceReward::default()),
        ]
    }

    pub fn id(&self) -> &'static str {
        match self {
            RiseTask::Selector(_) => "Humanoid-Rise-Selector-v0",
            RiseTask::Sparse(_) => "Humanoid-Rise-Sparse-v0",
            RiseTask::IntermediateGoals(_) => "Humanoid-Rise-IntermediateGoals-v0",
            RiseTask::Distance(_) => "Humanoid-Rise-Distance-v0",
        }
    }

    /// The reward's weights by name, for the error messages.
    fn values(&self) -> Vec<(&'static str, f64)> {
        match self {
            RiseTask::Selector(r) | RiseTask::Sparse(r) => vec![("upright_reward", r.upright_reward), ("forward_weight", r.forward_weight)],
            RiseTask::IntermediateGoals(r) => vec![
                ("upright_reward", r.upright_reward),
                ("forward_weight", r.forward_weight),
                ("goal_reward", r.goal_reward),
                ("goal_height_tolerance", r.goal_height_tolerance),
                ("goal_error", r.goal_error),
            ],
            RiseTask::Distance(r) => vec![
                ("height_weight", r.height_weight),
                ("ctrl_cost_weight", r.ctrl_cost_weight),
                ("impact_weight", r.impact_weight),
                ("alive_reward", r.alive_reward),
            ],
        }
    }

    /// Checks the rules and the reward; the error names the bad value.
    pub fn check(&self, rules: &RiseRules) -> Result<(), EnvError> {
        rules.noise.validate()?;
        for (name, v) in [("target_height", rules.target_height), ("forward_distance", rules.forward_distance), ("walk_height", rules.walk_height)] {
            if !(v.is_finite() && v > 0.0) {
                return Err(EnvError::Config(format!("{name} is {v}; it must be a finite number > 0")));
            }
        }
        let nonnegative = ["goal_height_tolerance", "goal_error", "ctrl_cost_weight", "impact_weight"];
        for (name, v) in self.values() {
            if !v.is_finite() || (nonnegative.contains(&name) && v < 0.0) {
                let bound = if nonnegative.contains(&name) { " >= 0" } else { "" };
                return Err(EnvError::Config(format!("{name} is {v}; it must be a finite number{bound}")));
            }
        }
        Ok(())
    }
}

/// What the episode has reached so far (exported with the state).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct RiseProgress {
    /// The COM's x at the first step with the torso at the target height.
    target_x: Option<f64>,
    forward: bool,
    /// Kneel, lunge, stand.
    goals: [bool; 3],
    diverged: bool,
}

/// A rise task (see the module documentation).
pub struct HumanoidRise {
    task: RiseTask,
    rules: RiseRules,
    env: PosturalHumanoid,
    /// The sub-postures after the start (kneel, lunge, stand), for the goals.
    goal_postures: Vec<super::postures::Posture>,
    progress: RiseProgress,
}

impl HumanoidRise {
    /// Loads the postures (configs/postures, or `$DEVVFS_POSTURES_DIR`).
    pub fn new(task: RiseTask, rules: RiseRules) -> Result<Self, EnvError> {
        task.check(&rules)?;
        let start = load_posture(START_POSTURE)?;
        let subs = SUB_POSTURES.iter().map(|name| load_posture(name)).collect::<Result<Vec<_>, _>>()?;
        let tail = match task {
            RiseTask::IntermediateGoals(_) => ObsTail::JointErrors(subs.clone()),
            _ => ObsTail::Nothing,
        };
        let stand = subs[SUB_POSTURES.len() - 1].clone();
        let ctrl_cost_weight = match &task {
            RiseTask::Distance(r) => r.ctrl_cost_weight,
            _ => 0.0,
        };
        let env = PosturalHumanoid::new(task.id(), start, &stand, tail, rules.noise.clone(), ctrl_cost_weight)?;
        Ok(HumanoidRise { task, rules, env, goal_postures: subs[1..].to_vec(), progress: RiseProgress::default() })
    }

    pub fn task(&self) -> &RiseTask {
        &self.task
    }

    pub fn rules(&self) -> &RiseRules {
        &self.rules
    }

    /// The environment underneath.
    pub fn postural_humanoid(&self) -> &PosturalHumanoid {
        &self.env
    }

    fn humanoid(&self) -> &Humanoid {
        self.env.humanoid()
    }

    /// Whether the torso has reached the target height in this episode.
    pub fn target_reached(&self) -> bool {
        self.progress.target_x.is_some()
    }

    /// Whether the episode has moved forward after reaching the target height (see
    /// [`RiseRules::forward_distance`]).
    pub fn forward_motion(&self) -> bool {
        self.progress.forward
    }

    /// How far (m) the COM is ahead of where the torso first reached the target height (0
    /// before).
    pub fn distance_forward(&self) -> f64 {
        self.progress.target_x.map_or(0.0, |x| self.humanoid().mass_center_xy()[0] - x)
    }

    /// Updates the progress at the state just reached; returns the goals newly reached.
    fn update_progress(&mut self) -> usize {
        let h = self.env.humanoid();
        let (z, x) = (h.torso_height(), h.mass_center_xy()[0]);
        if self.progress.target_x.is_none() && z >= self.rules.target_height {
            self.progress.target_x = Some(x);
        }
        if let Some(x0) = self.progress.target_x {
            self.progress.forward |= x - x0 >= self.rules.forward_distance && z >= self.rules.walk_height;
        }
        let RiseTask::IntermediateGoals(r) = &self.task else { return 0 };
        let mut new = 0;
        for (reached, p) in self.progress.goals.iter_mut().zip(&self.goal_postures) {
            if !*reached && (z - p.qpos[2]).abs() <= r.goal_height_tolerance && p.relevant_distance(h.qpos()) <= r.goal_error {
                *reached = true;
                new += 1;
            }
        }
        new
    }

    /// The step's reward at the state just reached (`new_goals` reached at this step).
    fn reward(&self, new_goals: usize) -> f64 {
        let h = self.humanoid();
        let upright = h.torso_height() >= self.rules.target_height;
        let v_x = h.last_terms().map_or(0.0, |t| t.x_velocity);
        let upright_reward = |reward: f64, weight: f64| if upright { reward + weight * v_x } else { 0.0 };
        match &self.task {
            RiseTask::Selector(r) | RiseTask::Sparse(r) => upright_reward(r.upright_reward, r.forward_weight),
            RiseTask::IntermediateGoals(r) => upright_reward(r.upright_reward, r.forward_weight) + r.goal_reward * new_goals as f64,
            RiseTask::Distance(r) => {
                let timestep = h.model().opt().timestep;
                // The Humanoid's control cost is weighted with `ctrl_cost_weight` (see `new`).
                r.height_weight * h.torso_height() / timestep - h.control_cost() - r.impact_weight * h.contact_cost() + r.alive_reward
            }
        }
    }
}

impl TaskLayer for HumanoidRise {
    type Inner = PosturalHumanoid;
    type Progress = RiseProgress;
    const TAIL: usize = TASK_TAIL;

    fn inner_env(&self) -> &PosturalHumanoid {
        &self.env
    }

    fn inner_env_mut(&mut self) -> &mut PosturalHumanoid {
        &mut self.env
    }

    fn progress_mut(&mut self) -> &mut RiseProgress {
        &mut self.progress
    }

    /// Humanoid-v4's reward and termination (`_gymnasium`) are computed and left unused; a
    /// diverged step is paid 0 and ends the episode.
    fn judge_step(&mut self, _gymnasium: &Step, _obs: &[f32]) -> Result<(f64, bool), EnvError> {
        if self.env.diverged() {
            self.progress.diverged = true;
            return Ok((0.0, true));
        }
        let new_goals = self.update_progress();
        Ok((self.reward(new_goals), false))
    }

    /// `success` (the target height reached in this episode: the target-height rate's
    /// episodes), `forward_motion`, `distance_forward`, `goals_reached` (of kneel, lunge, stand),
    /// `diverged`, `torso_height`, `com_x`, `energy` (`sum u^2` of this step's action),
    /// `com_margin` (m; 0 when `airborne` is 1: no ground contact; from the contacts of
    /// MuJoCo's last collision pass, i.e. the last substep's start).
    fn task_info(&self) -> Vec<(&'static str, f64)> {
        let h = self.humanoid();
        let margin = h.com_margin();
        vec![
            ("success", bit(self.target_reached())),
            ("forward_motion", bit(self.forward_motion())),
            ("distance_forward", self.distance_forward()),
            ("goals_reached", self.progress.goals.iter().filter(|&&g| g).count() as f64),
            ("diverged", bit(self.progress.diverged)),
            ("torso_height", h.torso_height()),
            ("com_x", h.mass_center_xy()[0]),
            ("energy", h.energy()),
            ("com_margin", margin.unwrap_or(0.0)),
            ("airborne", bit(margin.is_none())),
        ]
    }

    fn progress_values(&self) -> Vec<f64> {
        let p = &self.progress;
        let mut v = vec![bit(p.target_x.is_some()), p.target_x.unwrap_or(0.0), bit(p.forward)];
        v.extend(p.goals.map(bit));
        v.push(bit(p.diverged));
        v
    }

    fn read_progress(&self, tail: &[f64]) -> Result<RiseProgress, String> {
        let [reached] = flags(&tail[..1], ["the target height reached"])?;
        let x = tail[1];
        if !x.is_finite() {
            return Err(format!("the COM's x at the target height is {x}; it must be finite"));
        }
        let [forward, kneel, lunge, stand, diverged] = flags(&tail[2..], ["forward motion", "kneel reached", "lunge reached", "stand reached", "diverged"])?;
        Ok(RiseProgress { target_x: reached.then_some(x), forward, goals: [kneel, lunge, stand], diverged })
    }
}

// ---- Registry entries (`crate::registry` lists them) ----

/// A rise task's keyword arguments: the shared rules and the task's reward (one flat object).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct RiseConfig<R> {
    #[serde(flatten)]
    pub rules: RiseRules,
    #[serde(flatten)]
    pub reward: R,
}

impl TaskReward for UprightReward {
    const REWARD_WEIGHTS: &'static [&'static str] = &["upright_reward", "forward_weight"];
    const INIT_NOISE: Option<&'static str> = Some("noise_scale");
}
impl TaskReward for GoalsReward {
    const REWARD_WEIGHTS: &'static [&'static str] = &["upright_reward", "forward_weight", "goal_reward"];
    const INIT_NOISE: Option<&'static str> = Some("noise_scale");
}
impl TaskReward for DistanceReward {
    const REWARD_WEIGHTS: &'static [&'static str] = &["height_weight", "ctrl_cost_weight", "impact_weight", "alive_reward"];
    const INIT_NOISE: Option<&'static str> = Some("noise_scale");
}

/// `configure` of a rise task's entry: the kwargs as [`RiseConfig<R>`], checked; the postures
/// load when it is built.
fn configure<R: TaskReward>(kwargs: &Map<String, Value>, task: fn(R) -> RiseTask) -> Result<Build, EnvError> {
    check_ranges_kwarg(kwargs)?;
    let c: RiseConfig<R> = typed(kwargs)?;
    let task = task(c.reward);
    task.check(&c.rules)?;
    let rules = c.rules;
    Ok(Build::new(move || HumanoidRise::new(task, rules)))
}

const fn entry<R: TaskReward>(id: &'static str, configure: fn(&Map<String, Value>) -> Result<Build, EnvError>) -> EnvSpec {
    humanoid_task_entry(id, RISE_MAX_EPISODE_STEPS, Some(Success::InfoFlag("success")), task_kwargs::<RiseConfig<R>, R>(), configure)
}

/// The four rise entries, in [`RiseTask::all`]'s order.
pub const RISE_TASK_SPECS: [EnvSpec; 4] = [
    entry::<UprightReward>("Humanoid-Rise-Selector-v0", |k| configure(k, RiseTask::Selector)),
    entry::<UprightReward>("Humanoid-Rise-Sparse-v0", |k| configure(k, RiseTask::Sparse)),
    entry::<GoalsReward>("Humanoid-Rise-IntermediateGoals-v0", |k| configure(k, RiseTask::IntermediateGoals)),
    entry::<DistanceReward>("Humanoid-Rise-Distance-v0", |k| configure(k, RiseTask::Distance)),
];
