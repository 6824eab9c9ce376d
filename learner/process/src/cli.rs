//! The flag groups the learner crate's binaries share (`learner`, `devvfs-train-ppo`,
//! `devvfs-train-selector`, `devvfs-train-hiro`), each declared and documented once as a clap
//! argument group, and their value parsers. The binaries' one `main()` shape is [`run_main`].

use std::path::PathBuf;

use clap::builder::{PossibleValuesParser, TypedValueParser};
use clap::Args;
use devvfs_algos::presets::DomainPresets;
use devvfs_algos::selector::Domain;
use devvfs_sampling::options::{OptionConfig, SkillSpec};

pub use devvfs_transport::cli::{positive_seconds, run_main};

/// `--out DIR`: where a run writes.
#[derive(Args, Clone, Debug)]
pub struct OutArg {
    /// The run's folder (created if missing): progress, checkpoints, summary
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
}

/// `--seed S`: the run's seed.
#[derive(Args, Clone, Debug)]
pub struct SeedArg {
    /// The run's seed (the RunConfig's seed: environment resets, network initialisation, sampling)
    #[arg(long, value_name = "S", default_value_t = 0, value_parser = count)]
    pub seed: u64,
}

/// `--run-json JSON`: fields of the run's `RunConfig` to override.
#[derive(Args, Clone, Debug, Default)]
pub struct RunOverrides {
    /// Fields of the run's RunConfig to override, as a JSON object (num_envs, total_timesteps, normalize_obs, normalize_reward, reward_clip), e.g. '{"num_envs": 8}'
    #[arg(long = "run-json", value_name = "JSON")]
    pub run_json: Option<String>,
}

/// `--ppo-json JSON --run-json JSON`: fields of a PPO preset's `PpoConfig` and `RunConfig` to
/// override (tuning; the orchestrator passes whole objects).
#[derive(Args, Clone, Debug, Default)]
pub struct PpoOverrides {
    /// Fields of the preset's PpoConfig to override, as a JSON object (the thesis's names: gamma, gae_lambda (lambda), clip_epsilon (epsilon), rollout_length (T), ppo_epochs (K), minibatch_size (M), entropy_coef (c_2), value_coef (c_1), actor_learning_rate, critic_learning_rate, ...), e.g. '{"entropy_coef": 0.001}'
    #[arg(long = "ppo-json", value_name = "JSON")]
    pub ppo_json: Option<String>,
    #[command(flatten)]
    pub run: RunOverrides,
}

/// One frozen skill of a selector run: `NAME=DIR`.
#[derive(Clone, Debug, PartialEq)]
pub struct SkillArg {
    pub name: String,
    /// A PPO checkpoint directory (`model.safetensors` + `meta.json`).
    pub dir: PathBuf,
}

/// A goal-conditioned skill's goal vector: `NAME=[v1, v2, ...]`.
#[derive(Clone, Debug, PartialEq)]
pub struct SkillGoalArg {
    pub name: String,
    pub goal: Vec<f32>,
}

/// `--skill NAME=DIR ... [--t-option N] [--domain D]`: a VFS selector over frozen skills.
#[derive(Args, Clone, Debug)]
pub struct SelectorArgs {
    /// A frozen skill, NAME=DIR with DIR a PPO checkpoint directory (model.safetensors + meta.json, e.g. a learner's checkpoints/update-N/); repeat for each skill: skill k (in the order given) is the selector's action k
    #[arg(long = "skill", value_name = "NAME=DIR", value_parser = skill)]
    pub skills: Vec<SkillArg>,
    /// The goal vector of a goal-conditioned skill, NAME=[v1, v2, ...] (a JSON array), appended to the task observation before the skill's networks read it (a Humanoid postural skill's: its target posture's 12 relevant values, the orchestrator passes them); once per such skill
    #[arg(long = "skill-goal", value_name = "NAME=JSON", value_parser = skill_goal)]
    pub skill_goals: Vec<SkillGoalArg>,
    /// T_option: task steps a chosen skill acts before the selector chooses again (default: the domain's representative horizon: lunar_lander 100, bipedal_walker 200, humanoid 150)
    #[arg(long, value_name = "N")]
    pub t_option: Option<u32>,
    /// The thesis's domain whose selector hyperparameters (Tables C.2/C.3, D.2/D.3, E.2/E.3) and option layer (gamma) the run takes
    #[arg(long, value_name = "DOMAIN", default_value = "lunar_lander", value_parser = domain())]
    pub domain: Domain,
    /// Fields of the option layer's OptionConfig to override, as a JSON object: t_option (--t-option wins), gamma (the selector's discount per task step), deterministic, seed
    #[arg(long = "options-json", value_name = "JSON")]
    pub options_json: Option<String>,
}

impl SelectorArgs {
    /// The skills in `--skill` order, each with its `--skill-goal` if given; a goal for no
    /// skill, or two for one, is an error.
    pub fn skill_specs(&self) -> anyhow::Result<Vec<SkillSpec>> {
        for (i, g) in self.skill_goals.iter().enumerate() {
            if !self.skills.iter().any(|k| k.name == g.name) {
                let names: Vec<&str> = self.skills.iter().map(|k| k.name.as_str()).collect();
                anyhow::bail!("--skill-goal {}: no --skill of that name (the skills: {})", g.name, names.join(", "));
            }
            if self.skill_goals[..i].iter().any(|h| h.name == g.name) {
                anyhow::bail!("--skill-goal {} is given twice", g.name);
            }
        }
        let goal = |name: &str| self.skill_goals.iter().find(|g| g.name == name).map(|g| g.goal.clone());
        Ok(self.skills.iter().map(|k| SkillSpec { name: k.name.clone(), checkpoint: k.dir.clone(), goal: goal(&k.name) }).collect())
    }

    /// `--t-option`, else the domain's representative horizon.
    pub fn t_option(&self) -> u32 {
        self.t_option.unwrap_or(self.domain.default_t_option())
    }

    /// The option layer: the domain's (`Domain::options` at [`SelectorArgs::t_option`]), then
    /// `--options-json`'s fields, then `--t-option` if given; checked.
    pub fn options(&self) -> anyhow::Result<OptionConfig> {
        let mut options: OptionConfig = devvfs_algos::with_overrides(self.domain.options(self.t_option()), self.options_json.as_deref(), "--options-json")?;
        if let Some(t) = self.t_option {
            options.t_option = t;
        }
        options.validate()?;
        Ok(options)
    }
}

/// `--eval-seed S --eval-seed-step D`: the seeds of a run's recorded evaluation episodes
/// (episode k: `S + k D`), the same for every binary that records its own (selectors, HIRO-PPO).
#[derive(Args, Clone, Copy, Debug)]
pub struct EvalSeedArgs {
    /// Seed of the first evaluation episode (the next ones: + --eval-seed-step, + 2 x it, ...)
    #[arg(long = "eval-seed", value_name = "S", default_value_t = 1_000_000)]
    pub eval_seed: u64,
    /// How far apart the evaluation episodes' seeds are
    #[arg(long = "eval-seed-step", value_name = "D", default_value_t = 1)]
    pub eval_seed_step: u64,
}

impl EvalSeedArgs {
    /// `(first seed, step)`.
    pub fn seeds(&self) -> (u64, u64) {
        (self.eval_seed, self.eval_seed_step)
    }
}

/// A value parser for `NAME=DIR`.
pub fn skill(s: &str) -> Result<SkillArg, String> {
    match s.split_once('=') {
        Some((name, dir)) if !name.is_empty() && !dir.is_empty() => Ok(SkillArg { name: name.into(), dir: dir.into() }),
        _ => Err(format!("{s:?}: expected NAME=DIR")),
    }
}

/// A value parser for `NAME=[v1, v2, ...]`: finite values, at least one.
pub fn skill_goal(s: &str) -> Result<SkillGoalArg, String> {
    let (name, json) = s.split_once('=').filter(|(n, _)| !n.is_empty()).ok_or_else(|| format!("{s:?}: expected NAME=[v1, v2, ...]"))?;
    let goal: Vec<f32> = serde_json::from_str(json).map_err(|e| format!("{s:?}: the goal must be a JSON array of numbers ({e})"))?;
    if goal.is_empty() || goal.iter().any(|v| !v.is_finite()) {
        return Err(format!("{s:?}: the goal must hold at least one value, each finite"));
    }
    Ok(SkillGoalArg { name: name.into(), goal })
}

/// A value parser for the thesis's domains (`lunar_lander`, `bipedal_walker`, `humanoid`).
pub fn domain() -> impl TypedValueParser<Value = Domain> {
    PossibleValuesParser::new(["lunar_lander", "bipedal_walker", "humanoid"]).map(|s| match s.as_str() {
        "bipedal_walker" => Domain::BipedalWalker,
        "humanoid" => Domain::Humanoid,
        _ => Domain::LunarLander,
    })
}

/// A value parser for whole numbers, `_` allowed as a digit separator (`1_000_000`).
pub fn count(s: &str) -> Result<u64, String> {
    s.replace('_', "").parse().map_err(|_| format!("{s:?} is not a whole number"))
}

/// [`count`], above 0.
pub fn positive_count(s: &str) -> Result<u64, String> {
    match count(s)? {
        0 => Err("must be > 0".into()),
        n => Ok(n),
    }
}

/// Writes `out/summary.json`: `fields` (an object) plus what the orchestrator reads of an
/// evaluation: `eval_episodes`, `eval_seeds` (`seed + k * seed_step` for episode k),
/// `recordings` and `recording` (the first), as devvfs-train-selector and -hiro write them.
pub fn write_eval_summary(
    out: &std::path::Path,
    mut fields: serde_json::Value,
    episodes: &impl serde::Serialize,
    (seed, seed_step): (u64, u64),
    recordings: &[PathBuf],
) -> anyhow::Result<()> {
    use anyhow::Context;
    let episodes = serde_json::to_value(episodes)?;
    let n = episodes.as_array().map_or(0, |e| e.len()) as u64;
    let extra = serde_json::json!({
        "eval_episodes": episodes,
        "eval_seeds": (0..n).map(|k| seed + k * seed_step).collect::<Vec<_>>(),
        "recordings": recordings,
        "recording": recordings.first(),
    });
    let (Some(obj), serde_json::Value::Object(extra)) = (fields.as_object_mut(), extra) else { anyhow::bail!("summary fields must be a JSON object") };
    obj.extend(extra);
    let path = out.join("summary.json");
    std::fs::write(&path, serde_json::to_vec_pretty(&fields)?).with_context(|| format!("writing {}", path.display()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::{CommandFactory, Parser};

    #[derive(Parser)]
    struct Selector {
        #[command(flatten)]
        sel: SelectorArgs,
    }

    #[test]
    fn parses_skills_domains_and_counts() {
        Selector::command().debug_assert();
        let s = Selector::try_parse_from(["s", "--skill", "a=/x", "--skill", "b=y", "--domain", "humanoid"]).unwrap().sel;
        assert_eq!(s.skills.iter().map(|k| k.name.as_str()).collect::<Vec<_>>(), ["a", "b"]);
        assert_eq!((s.domain, s.t_option()), (Domain::Humanoid, 150));
        assert_eq!(Selector::try_parse_from(["s"]).unwrap().sel.domain, Domain::LunarLander);
        for bad in [&["s", "--skill", "a"][..], &["s", "--skill", "=x"], &["s", "--domain", "moon"], &["s", "--t-option", "-1"]] {
            assert!(Selector::try_parse_from(bad).is_err(), "{bad:?}");
        }
        assert_eq!(count("1_000_000"), Ok(1_000_000));
        assert!(positive_count("0").is_err() && count("ten").is_err());
    }
}

/// The environment keyword arguments of a `--env-json`-style flag (`flag`, for the error): a
/// JSON object, or no arguments when the flag is absent. The one parser of such flags in the
/// learner's binaries (`learner`, `devvfs-train-ppo`, `devvfs-calibrate`).
pub fn env_kwargs(text: Option<&str>, flag: &'static str) -> Result<serde_json::Map<String, serde_json::Value>, devvfs_algos::LearnerError> {
    const ALLOWED: &str = "a JSON object of the environment's keyword arguments";
    let Some(text) = text else { return Ok(serde_json::Map::new()) };
    match serde_json::from_str(text) {
        Ok(serde_json::Value::Object(kwargs)) => Ok(kwargs),
        Ok(other) => Err(devvfs_algos::LearnerError::Config { field: flag, value: other.to_string(), allowed: ALLOWED }),
        Err(e) => Err(devvfs_algos::LearnerError::Config { field: flag, value: format!("{text:?}: {e}"), allowed: ALLOWED }),
    }
}
