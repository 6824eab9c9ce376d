//! A selector's recorded greedy evaluation, the one used by `devvfs-train-selector` and by the
//! learner's DDQN selector runs: episode k is seeded `seed + k seed_step`, runs through the
//! option layer's own loop and is recorded to `OUT/recordings/eval-seed-S.mcap` with the active
//! skill and Z(s) per task step (devvfs-telemetry's `TaskRecording`).

use std::path::{Path, PathBuf};

use devvfs_algos::selector::{evaluate_selector, SelectorEpisode};
use devvfs_envs::{registry, EnvError};
use devvfs_sampling::options::{OptionConfig, OptionEnv, Skill};
use devvfs_telemetry::record::{RecordingMeta, TaskRecording};

/// What a recorded selector evaluation runs on.
pub struct SelectorEval<'a> {
    /// The run folder (`recordings/` goes in it).
    pub out: &'a Path,
    pub env_id: &'a str,
    pub skills: &'a [Skill],
    pub options: &'a OptionConfig,
    /// The selector's checkpoint, named in each recording's metadata.
    pub policy_dir: Option<&'a Path>,
    pub episodes: usize,
    /// `(first seed, step)`.
    pub seeds: (u64, u64),
}

/// Runs and records the evaluation episodes; `choose` sees Z(s) and the decision's index within
/// its episode. Returns the episodes and their recordings, in order.
pub fn record_selector_eval(
    e: &SelectorEval<'_>,
    mut choose: impl FnMut(&[f32], usize) -> devvfs_algos::Result<u32>,
) -> anyhow::Result<(Vec<SelectorEpisode>, Vec<PathBuf>)> {
    let (mut episodes, mut recordings) = (Vec::with_capacity(e.episodes), Vec::with_capacity(e.episodes));
    for k in 0..e.episodes as u64 {
        let seed = e.seeds.0 + k * e.seeds.1;
        let path = e.out.join("recordings").join(format!("eval-seed-{seed}.mcap"));
        let mut meta = RecordingMeta::new(registry::make(e.env_id)?.as_ref(), Some(seed), e.policy_dir);
        meta.deterministic = e.options.deterministic;
        let rec = TaskRecording::create_selector(&path, meta, e.skills, e.options.t_option)?;
        let recorded = || -> Result<OptionEnv, EnvError> {
            let inner = rec.wrap(registry::make(e.env_id)?, e.skills).map_err(|err| EnvError::State(err.to_string()))?;
            Ok(OptionEnv::new(inner, e.skills.to_vec(), e.options.clone())?)
        };
        let mut decision = 0;
        let chosen = |z: &[f32]| {
            let k = choose(z, decision)?;
            decision += 1;
            rec.choose(k);
            Ok(k)
        };
        episodes.extend(evaluate_selector(recorded, chosen, 1, seed)?);
        let summary = rec.finish()?;
        println!("recording: {} ({} task steps, return {:.1})", summary.path.display(), summary.steps, summary.episode_return);
        recordings.push(summary.path);
    }
    Ok((episodes, recordings))
}

/// What a selector run's `summary.json` says besides the evaluation
/// ([`crate::cli::write_eval_summary`] adds the episodes, seeds and recordings).
pub struct SelectorSummary<'a> {
    pub command: &'a [String],
    pub env_id: &'a str,
    /// `ddqn`, `ppo` or `plan`.
    pub algorithm: &'a str,
    /// The scripted plan's skill names (empty when trained).
    pub plan: Vec<String>,
    pub t_option: u32,
    /// (name, checkpoint directory) per skill, in action order.
    pub skills: &'a [(String, PathBuf)],
    pub seed: u64,
    pub decisions: u64,
    pub updates: u64,
    pub train_wall_s: f64,
}

impl SelectorSummary<'_> {
    /// Prints the evaluation's mean task return and writes `out/summary.json`: these fields, the
    /// evaluation's returns and mean (null without episodes), its episodes, seeds and recordings.
    pub fn write(&self, out: &Path, episodes: &[SelectorEpisode], seeds: (u64, u64), recordings: &[PathBuf]) -> anyhow::Result<()> {
        let returns: Vec<f64> = episodes.iter().map(|e| e.task_return).collect();
        let mean = (!returns.is_empty()).then(|| returns.iter().sum::<f64>() / returns.len() as f64);
        println!("evaluation: {} greedy episodes, mean task return {}", returns.len(), mean.map_or("nan".into(), |m| format!("{m:.1}")));
        let fields = serde_json::json!({
            "command": self.command,
            "env": self.env_id,
            "algorithm": self.algorithm,
            "plan": self.plan,
            "t_option": self.t_option,
            "skills": self.skills.iter().map(|(n, d)| serde_json::json!({"name": n, "checkpoint": d})).collect::<Vec<_>>(),
            "seed": self.seed,
            "decisions": self.decisions,
            "updates": self.updates,
            "train_wall_s": self.train_wall_s,
            "eval_returns": returns,
            "eval_mean": mean,
        });
        crate::cli::write_eval_summary(out, fields, &episodes, seeds, recordings)
    }
}
