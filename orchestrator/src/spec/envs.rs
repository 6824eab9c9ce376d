//! What a spec may say about environments, read from their declarations in
//! devvfs_envs::registry: each one's keyword arguments (Gymnasium's names and defaults), which of
//! them are reward weights and which is the initial-state noise; and [`make_env`], which builds
//! one from id and kwargs. An id the registry does not know has no kwargs here.

use devvfs_envs::{registry, EnvError};

pub use devvfs_envs::registry::make_with as make_env;

/// The keyword arguments `env_id` takes, with their defaults (an empty object: none).
pub fn kwargs_defaults(env_id: &str) -> serde_json::Map<String, serde_json::Value> {
    registry::spec(env_id).map(|s| s.kwargs_defaults()).unwrap_or_default()
}

/// The kwargs of `env_id` that weight terms of its reward (a skill's `reward_weights`).
pub fn reward_weight_keys(env_id: &str) -> &'static [&'static str] {
    registry::spec(env_id).map_or(&[], |s| s.kwargs.reward_weights)
}

/// The kwarg of `env_id` that scales its initial-state noise (a skill's `init_noise`).
pub fn init_noise_key(env_id: &str) -> Option<&'static str> {
    registry::spec(env_id).ok()?.kwargs.init_noise
}

/// Checks kwargs without building the environment (no MuJoCo model is loaded): the error
/// names the field.
pub fn check_kwargs(env_id: &str, kwargs: &serde_json::Value) -> Result<(), EnvError> {
    registry::spec(env_id)?.check(kwargs)
}

#[cfg(test)]
mod tests {
    /// An environment added to the registry is known to the spec with no change here: its
    /// kwargs, its (absent) default presets and its success rule.
    #[test]
    fn a_registered_environment_is_all_the_spec_needs() {
        let text = "name: m\nseeds: [0]\ntasks:\n  hill:\n    env: MountainCar-v0\n    config: {goal_velocity: 0.01}\nskills:\n  climb:\n    task: hill\n    steps: 1000\n";
        let e = super::super::parse_str(text, "m.yaml").unwrap_err().to_string();
        assert!(e.contains("m.yaml:9:5: skills.climb: missing field `preset` (MountainCar-v0 has no default preset; one of `zoo`, `C.1`"), "{e}");
        let s = super::super::parse_str(&text.replace("steps: 1000", "steps: 1000\n    preset: C.4"), "m.yaml").unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(s.skills[0].run.num_envs, 1, "a thesis table: one environment");
        assert_eq!(s.tasks["hill"].env_config, serde_json::json!({ "goal_velocity": 0.01 }));
        let bad = super::super::parse_str(&text.replace("0.01", "fast"), "m.yaml").unwrap_err().to_string();
        assert!(bad.contains("m.yaml:6:29: tasks.hill.config.goal_velocity: expected f64 (got string \"fast\")"), "{bad}");
        assert_eq!(crate::success::criterion("MountainCar-v0"), Some(devvfs_envs::spec::Success::Terminates));
        super::make_env("MountainCar-v0", &s.tasks["hill"].env_config).unwrap();
    }
}
