//! What declaring an environment says ([`EnvSpec`]): its Gymnasium id, keyword arguments, how it
//! is built, its time limit, success rule, step length, engine, thesis domain, picture and
//! default learner presets. The table of entries is [`crate::registry::ENVS`].

use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};
use serde_json::{Map, Value};

use crate::{Env, EnvError, TimeLimit};

/// The physics behind an environment.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Engine {
    /// Box2D (LunarLander, BipedalWalker): `reset(seed)` rebuilds the whole world from the
    /// seed, so a recording can be replayed from its reset seed alone.
    Box2d,
    Mujoco,
    /// Closed-form dynamics (CartPole, Pendulum, MountainCar).
    Classic,
}

/// The thesis's three domains (chapters 5 to 7), which pick the option horizons and the
/// selector, RND and HIRO presets (`devvfs_algos::presets`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Domain {
    LunarLander,
    BipedalWalker,
    Humanoid,
}

/// What success means for an evaluation episode: the thesis's "the agent achieves the target
/// behaviour within the episode horizon", made concrete per task. A truncated episode is a
/// failure under every rule but [`Success::ReachesTimeLimit`] and [`Success::InfoFlag`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Success {
    /// Reaches the time limit without terminating (CartPole: the pole stays up throughout).
    ReachesTimeLimit,
    /// Terminates before the time limit (MountainCar: the car reaches the flag).
    Terminates,
    /// Terminates with a last reward of at least this (LunarLander: +100 for coming to rest;
    /// crashing or leaving the screen is -100).
    FinalRewardAtLeast(f64),
    /// Terminates with a last reward other than this (BipedalWalker: -100 is a fall, any other
    /// termination is the end of the terrain).
    TerminatesWithoutReward(f64),
    /// The episode's last `info()` has this key at 1, however it ended (the hard LunarLander
    /// tasks' `success`: a goal reached at some step, which the task keeps set, or a safe
    /// landing).
    InfoFlag(&'static str),
}

/// How an evaluation episode ended: what [`Success::judge`] reads.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct EpisodeEnd {
    pub terminated: bool,
    pub truncated: bool,
    /// The reward of the last task step, where known.
    pub last_reward: Option<f64>,
    /// The last task step's `info()`, where known.
    pub last_info: Option<std::collections::BTreeMap<String, f64>>,
}

impl EpisodeEnd {
    /// The end of an episode that `env` just finished with `last` (its last step).
    pub fn of_step(env: &dyn Env, last: &crate::Step) -> Self {
        EpisodeEnd {
            terminated: last.terminated,
            truncated: last.truncated,
            last_reward: Some(last.reward),
            last_info: Some(env.info().into_iter().map(|(k, v)| (k.to_string(), v)).collect()),
        }
    }
}

impl Success {
    /// Whether `e` succeeded under this rule; `None` where the episode does not say (a reward-
    /// or info-based rule without the last reward or info, or an episode that neither
    /// terminated nor was truncated).
    pub fn judge(self, e: &EpisodeEnd) -> Option<bool> {
        match self {
            Success::ReachesTimeLimit => (e.terminated || e.truncated).then_some(e.truncated && !e.terminated),
            Success::InfoFlag(key) => e.last_info.as_ref().map(|info| info.get(key) == Some(&1.0)),
            _ if !e.terminated => e.truncated.then_some(false),
            Success::Terminates => Some(true),
            Success::FinalRewardAtLeast(r) => e.last_reward.map(|last| last >= r),
            Success::TerminatesWithoutReward(r) => e.last_reward.map(|last| last != r),
        }
    }
}

/// The learner presets (names in `devvfs_algos::presets`) that a job spec's runs on this task
/// start from when they name none; `None`: the spec must name one.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct DefaultPresets {
    /// A PPO skill's.
    pub skill: Option<&'static str>,
    /// A flat PPO or RND baseline's.
    pub baseline: Option<&'static str>,
}

impl DefaultPresets {
    pub const NONE: DefaultPresets = DefaultPresets { skill: None, baseline: None };

    pub const fn new(skill: &'static str, baseline: &'static str) -> Self {
        DefaultPresets { skill: Some(skill), baseline: Some(baseline) }
    }
}

/// The keyword arguments of `gym.make(id, **kwargs)` an environment takes.
#[derive(Clone, Copy, Debug)]
pub struct KwargsSchema {
    /// Gymnasium's names and defaults as a JSON object (empty: it takes none). Callers may set
    /// exactly these names; types and ranges are checked by the entry's `configure`.
    pub defaults: fn() -> Map<String, Value>,
    /// The names that weight terms of the reward (a skill's `reward_weights`).
    pub reward_weights: &'static [&'static str],
    /// The name that scales the initial-state noise (a skill's `init_noise`).
    pub init_noise: Option<&'static str>,
}

impl KwargsSchema {
    /// An environment without keyword arguments.
    pub const NONE: KwargsSchema = KwargsSchema { defaults: Map::new, reward_weights: &[], init_noise: None };
}

/// An environment whose keyword arguments were checked, not built yet (building may load a
/// model; checking must not).
pub struct Build(Box<dyn FnOnce(u64) -> Result<Box<dyn Env>, EnvError> + Send>);

impl Build {
    /// Builds with `new` (the bare environment: [`EnvSpec::make`] adds the `TimeLimit`).
    pub fn new<E: Env + 'static>(new: impl FnOnce() -> Result<E, EnvError> + Send + 'static) -> Build {
        Build(Box::new(move |max_episode_steps| Ok(Box::new(TimeLimit::new(new()?, max_episode_steps)) as Box<dyn Env>)))
    }
}

/// One environment (a Gymnasium id, or a task variant of one), declared once.
#[derive(Clone, Copy, Debug)]
pub struct EnvSpec {
    pub id: &'static str,
    pub engine: Engine,
    /// The thesis domain it belongs to, if any.
    pub domain: Option<Domain>,
    /// `TimeLimit`'s `max_episode_steps`, as Gymnasium registers the id.
    pub max_episode_steps: u64,
    /// Simulated seconds per step (Gymnasium's `dt`, else 1 / `render_fps`): recordings'
    /// timing and videos' frame rate.
    pub dt: f64,
    /// `None`: the task has no goal to reach (Pendulum) or none defined yet (Humanoid: the
    /// thesis's postures need their targets).
    pub success: Option<Success>,
    /// Whether `render()` draws a picture.
    pub renders: bool,
    pub presets: DefaultPresets,
    pub kwargs: KwargsSchema,
    /// Checks a complete kwargs object (the defaults with the caller's values): types and
    /// ranges, by the environment's own validation.
    pub configure: fn(&Map<String, Value>) -> Result<Build, EnvError>,
}

impl EnvSpec {
    /// The keyword arguments and their defaults (an empty object: none).
    pub fn kwargs_defaults(&self) -> Map<String, Value> {
        (self.kwargs.defaults)()
    }

    /// `kwargs` (a JSON object, or null for none) over the defaults, names checked.
    fn complete_kwargs(&self, kwargs: &Value) -> Result<Map<String, Value>, EnvError> {
        let mut all = self.kwargs_defaults();
        let given = match kwargs {
            Value::Null => return Ok(all),
            Value::Object(m) => m,
            other => return Err(EnvError::Config(format!("{} keyword arguments must be a JSON object (got {other})", self.id))),
        };
        for (k, v) in given {
            if !all.contains_key(k) {
                return Err(EnvError::Config(if all.is_empty() {
                    format!("{} takes no keyword arguments (got {kwargs})", self.id)
                } else {
                    let known: Vec<&str> = all.keys().map(String::as_str).collect();
                    format!("{} has no keyword argument `{k}` (known: {})", self.id, known.join(", "))
                }));
            }
            all.insert(k.clone(), v.clone());
        }
        Ok(all)
    }

    /// Checks `kwargs` (missing names keep their defaults) without building anything; the
    /// error names the offending argument.
    pub fn check(&self, kwargs: &Value) -> Result<(), EnvError> {
        (self.configure)(&self.complete_kwargs(kwargs)?).map(drop)
    }

    /// `gym.make(id, **kwargs)`: the environment in its `TimeLimit`.
    pub fn make(&self, kwargs: &Value) -> Result<Box<dyn Env>, EnvError> {
        let in_context = |e: EnvError| match e {
            EnvError::Config(m) => EnvError::Config(format!("{} kwargs: {m}", self.id)),
            other => other,
        };
        let build = (self.configure)(&self.complete_kwargs(kwargs)?).map_err(in_context)?;
        (build.0)(self.max_episode_steps)
    }
}

/// The typed config `C` of a complete kwargs object (serde checks names and types; the
/// message is serde's, e.g. "invalid type: string \"x\", expected f64").
pub fn typed<C: DeserializeOwned>(kwargs: &Map<String, Value>) -> Result<C, EnvError> {
    serde_json::from_value(Value::Object(kwargs.clone())).map_err(|e| EnvError::Config(e.to_string()))
}

/// `config` as a kwargs object, without `fixed` (the fields the id sets, e.g. `version`).
pub fn defaults_of<C: Serialize>(config: &C, fixed: &[&str]) -> Map<String, Value> {
    let mut m = match serde_json::to_value(config) {
        Ok(Value::Object(m)) => m,
        _ => Map::new(),
    };
    for f in fixed {
        m.remove(*f);
    }
    m
}
