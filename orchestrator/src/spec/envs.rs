//! What a spec may say about environments: the ids of actor/src/envs/registry.rs, each one's
//! keyword arguments (Gymnasium's names and defaults), which of them are reward weights and
//! which is the initial-state noise; and [`make_env`], which builds one from id and kwargs.

use devvfs_envs::humanoid::{self, HumanoidConfig};
use devvfs_envs::lunar_lander::{LunarLander, LunarLanderConfig};
use devvfs_envs::{registry, Env, EnvError};
use serde::{Deserialize, Serialize};

/// LunarLander's `gym.make` kwargs (`continuous` comes from the id), as [`LunarLanderConfig`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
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

impl LunarKwargs {
    fn config(&self, continuous: bool) -> LunarLanderConfig {
        LunarLanderConfig { continuous, gravity: self.gravity, enable_wind: self.enable_wind, wind_power: self.wind_power, turbulence_power: self.turbulence_power }
    }
}

fn humanoid_defaults(env_id: &str) -> HumanoidConfig {
    if env_id == "Humanoid-v4" {
        HumanoidConfig::v4()
    } else {
        HumanoidConfig::v5()
    }
}

/// The keyword arguments `env_id` takes, with their defaults (an empty object: none).
pub fn kwargs_defaults(env_id: &str) -> serde_json::Map<String, serde_json::Value> {
    let v = match env_id {
        "LunarLander-v3" | "LunarLanderContinuous-v3" => serde_json::to_value(LunarKwargs::default()),
        "Humanoid-v4" | "Humanoid-v5" => serde_json::to_value(humanoid_defaults(env_id)),
        _ => Ok(serde_json::Value::Object(Default::default())),
    };
    let mut m = match v {
        Ok(serde_json::Value::Object(m)) => m,
        _ => Default::default(),
    };
    m.remove("version"); // given by the id
    m
}

/// The kwargs of `env_id` that weight terms of its reward (a skill's `reward_weights`).
pub fn reward_weight_keys(env_id: &str) -> &'static [&'static str] {
    match env_id {
        "Humanoid-v4" => &["forward_reward_weight", "ctrl_cost_weight", "healthy_reward"],
        "Humanoid-v5" => &["forward_reward_weight", "ctrl_cost_weight", "contact_cost_weight", "healthy_reward"],
        _ => &[],
    }
}

/// The kwarg of `env_id` that scales its initial-state noise (a skill's `init_noise`).
pub fn init_noise_key(env_id: &str) -> Option<&'static str> {
    match env_id {
        "Humanoid-v4" | "Humanoid-v5" => Some("reset_noise_scale"),
        _ => None,
    }
}

/// `gym.make(env_id, **kwargs)`: the environment with its `TimeLimit`; `kwargs` a JSON object
/// of [`kwargs_defaults`]' names (missing ones keep their defaults), checked by the
/// environment's own validation.
pub fn make_env(env_id: &str, kwargs: &serde_json::Value) -> Result<Box<dyn Env>, EnvError> {
    let empty = matches!(kwargs, serde_json::Value::Null) || kwargs.as_object().is_some_and(|m| m.is_empty());
    let bad = |e: serde_json::Error| EnvError::Config(format!("{env_id} kwargs: {e}"));
    match env_id {
        "LunarLander-v3" | "LunarLanderContinuous-v3" => {
            let k: LunarKwargs = if empty { LunarKwargs::default() } else { serde_json::from_value(kwargs.clone()).map_err(bad)? };
            Ok(Box::new(LunarLander::make(k.config(env_id == "LunarLanderContinuous-v3"))?))
        }
        "Humanoid-v4" | "Humanoid-v5" => {
            let mut v = serde_json::to_value(humanoid_defaults(env_id)).map_err(bad)?;
            if let (Some(obj), Some(over)) = (v.as_object_mut(), kwargs.as_object()) {
                for (k, x) in over {
                    if k == "version" {
                        return Err(EnvError::Config(format!("{env_id} kwargs: `version` is given by the environment id")));
                    }
                    obj.insert(k.clone(), x.clone());
                }
            }
            let c: HumanoidConfig = serde_json::from_value(v).map_err(bad)?;
            c.validate()?;
            Ok(Box::new(humanoid::make(c)?))
        }
        _ if empty => registry::make(env_id),
        _ => Err(EnvError::Config(format!("{env_id} takes no keyword arguments (got {kwargs})"))),
    }
}

/// Checks kwargs without building the environment (no MuJoCo model is loaded): the error
/// names the field.
pub fn check_kwargs(env_id: &str, kwargs: &serde_json::Value) -> Result<(), EnvError> {
    let bad = |e: serde_json::Error| EnvError::Config(format!("{e}"));
    match env_id {
        "LunarLander-v3" | "LunarLanderContinuous-v3" => {
            let k: LunarKwargs = serde_json::from_value(kwargs.clone()).map_err(bad)?;
            k.config(false).validate()
        }
        "Humanoid-v4" | "Humanoid-v5" => {
            let mut v = serde_json::to_value(humanoid_defaults(env_id)).map_err(bad)?;
            if let (Some(obj), Some(over)) = (v.as_object_mut(), kwargs.as_object()) {
                obj.extend(over.clone());
            }
            let c: HumanoidConfig = serde_json::from_value(v).map_err(bad)?;
            c.validate()
        }
        _ => Ok(()),
    }
}
