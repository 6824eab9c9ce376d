//! Every environment, declared once ([`ENVS`], one [`EnvSpec`] each): `make(id)` and
//! `make_with(id, kwargs)` build them as `gym.make` does, and the job spec, success rates,
//! recordings and replay read the same entries. Adding an environment is adding an entry.

use serde::{Deserialize, Serialize};
use serde_json::{Map, Value};

use crate::bipedal_walker::{BipedalWalker, BipedalWalkerConfig};
use crate::classic_control::{CartPole, Pendulum};
use crate::humanoid::{Humanoid, HumanoidConfig, HumanoidVersion};
use crate::lunar_lander::{LunarLander, LunarLanderConfig};
use crate::mountain_car::{MountainCar, MountainCarConfig};
use crate::spec::{defaults_of, typed, Build, DefaultPresets, Domain, Engine, EnvSpec, KwargsSchema, Success};
use crate::{Env, EnvError};

/// An entry's `configure`.
type Configure = fn(&Map<String, Value>) -> Result<Build, EnvError>;

/// An entry of the thesis's LunarLander domain (chapter 5): Box2D, 0.02 s steps, drawn, learner
/// presets C.1 (skills) and C.4 (baselines).
pub const fn lunar_lander_entry(
    id: &'static str,
    max_episode_steps: u64,
    success: Option<Success>,
    kwargs: KwargsSchema,
    configure: Configure,
) -> EnvSpec {
    let presets = DefaultPresets::new("C.1", "C.4");
    EnvSpec { id, engine: Engine::Box2d, domain: Some(Domain::LunarLander), max_episode_steps, dt: 0.02, success, renders: true, presets, kwargs, configure }
}

/// An entry of the BipedalWalker domain (chapter 6): Box2D, 0.02 s steps, drawn, presets D.1 and
/// D.4. Success: terminating other than by a fall (-100), i.e. at the end of the terrain.
pub const fn bipedal_walker_entry(id: &'static str, max_episode_steps: u64, kwargs: KwargsSchema, configure: Configure) -> EnvSpec {
    let success = Some(Success::TerminatesWithoutReward(-100.0));
    let presets = DefaultPresets::new("D.1", "D.4");
    EnvSpec { id, engine: Engine::Box2d, domain: Some(Domain::BipedalWalker), max_episode_steps, dt: 0.02, success, renders: true, presets, kwargs, configure }
}

/// An entry of the Humanoid domain (chapter 7): MuJoCo, steps of 0.015 s, drawn, presets E.1
/// and E.4.
pub const fn humanoid_task_entry(
    id: &'static str,
    max_episode_steps: u64,
    success: Option<Success>,
    kwargs: KwargsSchema,
    configure: Configure,
) -> EnvSpec {
    let presets = DefaultPresets::new("E.1", "E.4");
    EnvSpec { id, engine: Engine::Mujoco, domain: Some(Domain::Humanoid), max_episode_steps, dt: 0.015, success, renders: true, presets, kwargs, configure }
}

/// Humanoid-v4/v5: 1000 steps, no success rule (the postural tasks have theirs).
const fn humanoid_entry(id: &'static str, kwargs: KwargsSchema, configure: Configure) -> EnvSpec {
    humanoid_task_entry(id, 1000, None, kwargs, configure)
}

const TABLE: &[EnvSpec] = &[
    EnvSpec {
        id: "CartPole-v1",
        engine: Engine::Classic,
        domain: None,
        max_episode_steps: 500,
        dt: 0.02,
        success: Some(Success::ReachesTimeLimit),
        renders: true,
        presets: DefaultPresets::new("zoo", "zoo"),
        kwargs: KwargsSchema::NONE,
        configure: |_| Ok(Build::new(|| Ok(CartPole::new()))),
    },
    EnvSpec {
        id: "Pendulum-v1",
        engine: Engine::Classic,
        domain: None,
        max_episode_steps: 200,
        dt: 0.05,
        success: None,
        renders: true,
        presets: DefaultPresets::new("zoo", "zoo"),
        kwargs: KwargsSchema::NONE,
        configure: |_| Ok(Build::new(|| Pendulum::new(10.0))),
    },
    // Success: coming to rest (+100); crashing or leaving the screen is -100.
    lunar_lander_entry("LunarLander-v3", 1000, LUNAR_SUCCESS, LUNAR_KWARGS, |k| lunar_lander(false, k)),
    lunar_lander_entry("LunarLanderContinuous-v3", 1000, LUNAR_SUCCESS, LUNAR_KWARGS, |k| lunar_lander(true, k)),
    bipedal_walker_entry("BipedalWalker-v3", 1600, KwargsSchema::NONE, |_| {
        Ok(Build::new(|| BipedalWalker::new(BipedalWalkerConfig { hardcore: false })))
    }),
    bipedal_walker_entry("BipedalWalkerHardcore-v3", 2000, KwargsSchema::NONE, |_| {
        Ok(Build::new(|| BipedalWalker::new(BipedalWalkerConfig { hardcore: true })))
    }),
    humanoid_entry(
        "Humanoid-v4",
        KwargsSchema {
            defaults: || defaults_of(&HumanoidConfig::v4(), &["version"]),
            reward_weights: &["forward_reward_weight", "ctrl_cost_weight", "healthy_reward"],
            init_noise: Some("reset_noise_scale"),
        },
        |k| humanoid(HumanoidVersion::V4, k),
    ),
    humanoid_entry(
        "Humanoid-v5",
        KwargsSchema {
            defaults: || defaults_of(&HumanoidConfig::v5(), &["version"]),
            reward_weights: &["forward_reward_weight", "ctrl_cost_weight", "contact_cost_weight", "healthy_reward"],
            init_noise: Some("reset_noise_scale"),
        },
        |k| humanoid(HumanoidVersion::V5, k),
    ),
    EnvSpec {
        id: "MountainCar-v0",
        engine: Engine::Classic,
        domain: None,
        max_episode_steps: 200,
        dt: 1.0 / 30.0,
        success: Some(Success::Terminates),
        renders: true,
        presets: DefaultPresets::NONE,
        kwargs: KwargsSchema { defaults: || defaults_of(&MountainCarConfig::default(), &[]), ..KwargsSchema::NONE },
        configure: |k| {
            let config: MountainCarConfig = typed(k)?;
            config.validate()?;
            Ok(Build::new(move || MountainCar::new(config)))
        },
    },
    // The thesis's hard LunarLander and its tasks (box2d/lunar_lander_hard.rs, lunar_lander_tasks.rs).
    crate::box2d::lunar_lander_hard::HARD_SPEC,
    crate::box2d::lunar_lander_tasks::TASK_SPECS[0],
    crate::box2d::lunar_lander_tasks::TASK_SPECS[1],
    crate::box2d::lunar_lander_tasks::TASK_SPECS[2],
    crate::box2d::lunar_lander_tasks::TASK_SPECS[3],
    crate::box2d::lunar_lander_tasks::TASK_SPECS[4],
    crate::box2d::lunar_lander_tasks::TASK_SPECS[5],
    crate::box2d::lunar_lander_tasks::TASK_SPECS[6],
    // The thesis's BipedalWalker terrains and tasks (box2d/bipedal_walker_course.rs, bipedal_walker_tasks.rs).
    crate::box2d::bipedal_walker_tasks::BIPEDAL_WALKER_SPECS[0],
    crate::box2d::bipedal_walker_tasks::BIPEDAL_WALKER_SPECS[1],
    crate::box2d::bipedal_walker_tasks::BIPEDAL_WALKER_SPECS[2],
    crate::box2d::bipedal_walker_tasks::BIPEDAL_WALKER_SPECS[3],
    crate::box2d::bipedal_walker_tasks::BIPEDAL_WALKER_SPECS[4],
    crate::box2d::bipedal_walker_tasks::BIPEDAL_WALKER_SPECS[5],
    crate::box2d::bipedal_walker_tasks::BIPEDAL_WALKER_SPECS[6],
    crate::box2d::bipedal_walker_tasks::BIPEDAL_WALKER_SPECS[7],
    crate::box2d::bipedal_walker_tasks::BIPEDAL_WALKER_SPECS[8],
    // The thesis's Humanoid postural-transition tasks (mujoco/humanoid_tasks.rs).
    crate::mujoco::humanoid_tasks::POSTURAL_TASK_SPECS[0],
    crate::mujoco::humanoid_tasks::POSTURAL_TASK_SPECS[1],
    crate::mujoco::humanoid_tasks::POSTURAL_TASK_SPECS[2],
    crate::mujoco::humanoid_tasks::POSTURAL_TASK_SPECS[3],
    crate::mujoco::humanoid_tasks::POSTURAL_TASK_SPECS[4],
    crate::mujoco::humanoid_tasks::POSTURAL_TASK_SPECS[5],
    crate::mujoco::humanoid_tasks::POSTURAL_TASK_SPECS[6],
    // The Humanoid selector's and baselines' rise tasks (mujoco/humanoid_rise.rs).
    crate::mujoco::humanoid_rise::RISE_TASK_SPECS[0],
    crate::mujoco::humanoid_rise::RISE_TASK_SPECS[1],
    crate::mujoco::humanoid_rise::RISE_TASK_SPECS[2],
    crate::mujoco::humanoid_rise::RISE_TASK_SPECS[3],
];

const LUNAR_SUCCESS: Option<Success> = Some(Success::FinalRewardAtLeast(100.0));

/// Every environment `make` knows, in the order listings show them.
pub static ENVS: &[EnvSpec] = TABLE;

/// Every id `make` knows.
pub const ENV_IDS: [&str; TABLE.len()] = {
    let mut ids = [""; TABLE.len()];
    let mut i = 0;
    while i < ids.len() {
        ids[i] = TABLE[i].id;
        i += 1;
    }
    ids
};

/// The entry of `id`, or an error listing the known ids.
pub fn spec(id: &str) -> Result<&'static EnvSpec, EnvError> {
    ENVS.iter().find(|s| s.id == id).ok_or_else(|| EnvError::UnknownEnv(id.into(), ENV_IDS.join(", ")))
}

/// How many of `id`'s observation columns, at the end, are a goal vector (a goal-conditioned
/// skill's goal branch, Table E.1): the Humanoid postural tasks' 12, else 0.
pub fn goal_dim(id: &str) -> usize {
    crate::mujoco::humanoid_tasks::goal_dim(id)
}

/// The goal vector at the end of `id`'s observations ([`goal_dim`] values: a Humanoid postural
/// task's target posture), which a skill trained there needs appended when it runs as an
/// option on another task; `None` for an environment without one.
pub fn goal_vector(id: &str) -> Result<Option<Vec<f32>>, EnvError> {
    crate::mujoco::humanoid_tasks::goal_vector(id)
}

/// `gym.make(id)` with Gymnasium's default arguments.
pub fn make(id: &str) -> Result<Box<dyn Env>, EnvError> {
    spec(id)?.make(&Value::Null)
}

/// `gym.make(id, **kwargs)`: `kwargs` a JSON object of the entry's keyword arguments (missing
/// ones keep their defaults), checked by the environment's own validation.
pub fn make_with(id: &str, kwargs: &Value) -> Result<Box<dyn Env>, EnvError> {
    spec(id)?.make(kwargs)
}

/// LunarLander's `gym.make` kwargs (`continuous` comes from the id), as [`LunarLanderConfig`].
#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
struct LunarKwargs {
    gravity: f64,
    enable_wind: bool,
    wind_power: f64,
    turbulence_power: f64,
}

impl Default for LunarKwargs {
    fn default() -> Self {
        let d = LunarLanderConfig::default();
        LunarKwargs { gravity: d.gravity, enable_wind: d.enable_wind, wind_power: d.wind_power, turbulence_power: d.turbulence_power }
    }
}

const LUNAR_KWARGS: KwargsSchema = KwargsSchema { defaults: || defaults_of(&LunarKwargs::default(), &[]), ..KwargsSchema::NONE };

fn lunar_lander(continuous: bool, kwargs: &Map<String, Value>) -> Result<Build, EnvError> {
    let k: LunarKwargs = typed(kwargs)?;
    let config = LunarLanderConfig { continuous, gravity: k.gravity, enable_wind: k.enable_wind, wind_power: k.wind_power, turbulence_power: k.turbulence_power };
    config.validate()?;
    Ok(Build::new(move || LunarLander::new(config)))
}

fn humanoid(version: HumanoidVersion, kwargs: &Map<String, Value>) -> Result<Build, EnvError> {
    let config = HumanoidConfig { version, ..typed(kwargs)? };
    config.validate()?;
    Ok(Build::new(move || Humanoid::new(config)))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// (That every entry builds, steps and draws as declared: tests/vec_env_and_registry.rs.)
    #[test]
    fn every_entry_is_declared_once_and_its_kwargs_defaults_pass_its_own_check() {
        for (i, s) in ENVS.iter().enumerate() {
            assert!(ENVS[..i].iter().all(|o| o.id != s.id), "{} is declared twice", s.id);
            let defaults = Value::Object(s.kwargs_defaults());
            s.check(&defaults).unwrap_or_else(|e| panic!("{}: its defaults fail its own check: {e}", s.id));
            for key in s.kwargs.reward_weights.iter().chain(&s.kwargs.init_noise) {
                assert!(defaults.get(*key).is_some_and(Value::is_number), "{}: `{key}` is no numeric kwarg", s.id);
            }
            assert!(s.dt > 0.0 && s.max_episode_steps > 0, "{}", s.id);
            assert!(matches!(s.check(&serde_json::json!({ "no_such_argument": 1 })), Err(EnvError::Config(_))), "{}", s.id);
        }
    }

    #[test]
    fn kwargs_are_checked_by_the_environment_and_unknown_ids_list_the_known() {
        let lunar = spec("LunarLander-v3").unwrap();
        lunar.check(&serde_json::json!({ "gravity": -5.0, "enable_wind": true })).unwrap();
        let e = lunar.check(&serde_json::json!({ "gravity": 3.0 })).unwrap_err().to_string();
        assert!(e.contains("-12 < gravity < 0"), "{e}");
        let e = lunar.check(&serde_json::json!({ "wind_power": "fast" })).unwrap_err().to_string();
        assert!(e.starts_with("invalid type: string \"fast\", expected f64"), "{e}");
        let e = make_with("LunarLander-v3", &serde_json::json!({ "gravty": -5.0 })).err().unwrap().to_string();
        assert!(e.contains("no keyword argument `gravty`") && e.contains("gravity"), "{e}");
        let e = make_with("CartPole-v1", &serde_json::json!({ "length": 2 })).err().unwrap().to_string();
        assert!(e.contains("CartPole-v1 takes no keyword arguments"), "{e}");
        let v4 = spec("Humanoid-v4").unwrap();
        assert!(!v4.kwargs_defaults().contains_key("version"), "the id gives the version");
        assert!(v4.check(&serde_json::json!({ "version": "v5" })).is_err());
        let e = v4.check(&serde_json::json!({ "contact_cost_weight": 1.0 })).unwrap_err().to_string();
        assert!(e.contains("Humanoid-v5 argument"), "{e}");
        let e = make("Nope-v0").err().unwrap();
        assert_eq!(e, EnvError::UnknownEnv("Nope-v0".into(), ENV_IDS.join(", ")));
        assert!(e.to_string().contains("CartPole-v1, Pendulum-v1"), "{e}");
    }
}
