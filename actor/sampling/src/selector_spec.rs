//! A selector run's option layer as data ([`SelectorSpec`]), and the one maker of its option
//! environments, shared by the in-process selector trainers and the distributed actor.

use devvfs_envs::EnvError;
use serde::{Deserialize, Serialize};

use crate::error::{Result, SamplingError};
use crate::options::{load_skills, OptionConfig, OptionEnv, SkillSpec};

/// A selector run's option layer as the distributed runtime ships it (RunAssignment
/// `selector_json`): the skills (checkpoint directories of the learner's filesystem; their
/// files travel as run artifacts named by [`SelectorSpec::artifact_name`], and an actor points
/// `checkpoint` at its cached copy) and the option settings. [`SelectorSpec::maker`] builds the
/// option environments exactly as `devvfs-train-selector` does.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SelectorSpec {
    pub skills: Vec<SkillSpec>,
    pub options: OptionConfig,
}

/// The files of a skill's checkpoint directory that [`crate::options::Skill::load`] reads.
pub const SKILL_FILES: [&str; 2] = [devvfs_nets::checkpoint::WEIGHTS_FILE, devvfs_nets::checkpoint::META_FILE];

impl SelectorSpec {
    /// The run-artifact name of file `file` of skill `skill`: `skills/<skill>/<file>`.
    pub fn artifact_name(skill: &str, file: &str) -> String {
        format!("skills/{skill}/{file}")
    }

    /// Every skill's checkpoint files as (artifact name, path on this filesystem).
    pub fn skill_files(&self) -> Vec<(String, std::path::PathBuf)> {
        self.skills.iter().flat_map(|k| SKILL_FILES.iter().map(move |f| (Self::artifact_name(&k.name, f), k.checkpoint.join(f)))).collect()
    }

    /// Parses the assignment's `selector_json`.
    pub fn from_json(json: &str) -> Result<Self> {
        serde_json::from_str(json).map_err(|e| SamplingError::Config { field: "selector_json", value: e.to_string(), allowed: "{\"skills\": [{\"name\", \"checkpoint\"}], \"options\": OptionConfig}" })
    }
    /// Loads the skills once and returns a maker of option environments over `env_id`.
    pub fn maker(&self, env_id: &str) -> Result<impl FnMut() -> std::result::Result<OptionEnv, EnvError> + Clone> {
        self.options.validate().map_err(EnvError::from)?;
        if self.skills.is_empty() {
            return Err(SamplingError::Config { field: "skills", value: "none".into(), allowed: "at least one skill" });
        }
        let skills = load_skills(&self.skills).map_err(EnvError::from)?;
        let (options, env_id) = (self.options.clone(), env_id.to_string());
        Ok(move || -> std::result::Result<OptionEnv, EnvError> { Ok(OptionEnv::new(devvfs_envs::registry::make(&env_id)?, skills.clone(), options.clone())?) })
    }
}
