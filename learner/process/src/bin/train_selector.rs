//! `devvfs-train-selector`: trains a VFS selector (DDQN or PPO over the frozen skills' value
//! functions, [`DdqnSelector`] / [`PpoSelector`]) in one process, for the orchestrator's
//! selector runs.
//!
//! ```text
//! devvfs-train-selector --env ID --skill NAME=DIR [--skill NAME=DIR ...] --out DIR
//!                       [--algorithm ddqn|ppo] [--domain lunar_lander|bipedal_walker|humanoid]
//!                       [--t-option N] [--steps N] [--seed S] [--config-json JSON] [--run-json JSON]
//!                       [--options-json JSON] [--eval-episodes K] [--eval-seed S] [--report-every-s SECONDS]
//! ```
//!
//! - Skill k is action k; DIR is a PPO checkpoint directory (`model.safetensors` + `meta.json`,
//!   e.g. a learner's `checkpoints/update-N/`).
//! - Hyperparameters: the domain's selector table (default lunar_lander, Table C.2/C.3),
//!   fields overridden by `--config-json` (the DdqnConfig or PpoConfig); `--t-option` defaults
//!   to the domain's representative horizon; `--options-json` overrides fields of the option
//!   layer's `OptionConfig` (gamma, deterministic, seed). `--steps` counts decisions (options).
//! - Writes into DIR: `progress.jsonl` (one JSON line per report: update, steps = decisions,
//!   task_steps, episodes, mean_return, wall_s; also printed on stdout), the final checkpoint
//!   `checkpoints/update-NNNNNNNN/`, `summary.json` (greedy evaluation episodes: task
//!   returns, skills chosen; `recording`: the path below) and, with `--eval-episodes` > 0,
//!   `recordings/eval-seed-S.mcap` (S = `--eval-seed`): the first evaluation episode per task
//!   step with the active skill and Z(s) (devvfs-telemetry's `SelectorRecording`). There is no
//!   `--resume`: an interrupted selector run starts over.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

use devvfs_envs::{registry, EnvError};
use devvfs_sampling::options::{OptionConfig, OptionEnv, Skill};
use devvfs_sampling::RunConfig;
use devvfs_algos::selector::{evaluate_selector, greedy_q, ppo_mode, DdqnSelector, Domain, PpoSelector, SelectorEpisode};
use devvfs_algos::{with_overrides, DdqnConfig, PpoConfig};
use devvfs_telemetry::record::{RecordingMeta, SelectorRecording};

const USAGE: &str = "usage: devvfs-train-selector --env ID --skill NAME=DIR [--skill NAME=DIR ...] --out DIR
                             [--algorithm ddqn|ppo] [--domain lunar_lander|bipedal_walker|humanoid]
                             [--t-option N] [--steps N] [--seed S] [--config-json JSON] [--run-json JSON]
                             [--options-json JSON] [--eval-episodes K] [--eval-seed S] [--report-every-s SECONDS]";

#[derive(Debug)]
struct Args {
    env: String,
    skills: Vec<(String, PathBuf)>,
    out: PathBuf,
    ppo: bool,
    domain: Domain,
    t_option: Option<u32>,
    steps: Option<u64>,
    seed: u64,
    config_json: Option<String>,
    run_json: Option<String>,
    options_json: Option<String>,
    eval_episodes: usize,
    eval_seed: u64,
    report_every_s: f64,
}

fn parse(argv: &[String]) -> anyhow::Result<Args> {
    use anyhow::{bail, Context};
    let mut a = Args {
        env: String::new(),
        skills: Vec::new(),
        out: PathBuf::new(),
        ppo: false,
        domain: Domain::LunarLander,
        t_option: None,
        steps: None,
        seed: 0,
        config_json: None,
        run_json: None,
        options_json: None,
        eval_episodes: 5,
        eval_seed: 1_000_000,
        report_every_s: 2.0,
    };
    let (mut env, mut out) = (None, None);
    let mut it = argv.iter();
    while let Some(flag) = it.next() {
        let v = it.next().with_context(|| format!("{flag} needs a value"))?;
        let num = |what: &str| -> anyhow::Result<u64> { v.replace('_', "").parse().with_context(|| format!("{flag}: {v:?} is not {what}")) };
        match flag.as_str() {
            "--env" => env = Some(v.clone()),
            "--skill" => {
                let (name, dir) = v.split_once('=').with_context(|| format!("--skill {v:?}: expected NAME=DIR"))?;
                if name.is_empty() || dir.is_empty() {
                    bail!("--skill {v:?}: expected NAME=DIR");
                }
                a.skills.push((name.to_string(), PathBuf::from(dir)));
            }
            "--out" => out = Some(PathBuf::from(v)),
            "--algorithm" => {
                a.ppo = match v.as_str() {
                    "ddqn" => false,
                    "ppo" => true,
                    _ => bail!("--algorithm {v:?}: expected ddqn or ppo"),
                }
            }
            "--domain" => {
                a.domain = serde_json::from_value(serde_json::Value::String(v.clone())).map_err(|_| anyhow::anyhow!("--domain {v:?}: expected lunar_lander, bipedal_walker or humanoid"))?
            }
            "--t-option" => a.t_option = Some(u32::try_from(num("a number of task steps")?).context("--t-option is too large")?),
            "--steps" => {
                let s = num("a number of decisions")?;
                if s == 0 {
                    bail!("--steps must be > 0");
                }
                a.steps = Some(s);
            }
            "--seed" => a.seed = num("a whole number")?,
            "--config-json" => a.config_json = Some(v.clone()),
            "--run-json" => a.run_json = Some(v.clone()),
            "--options-json" => a.options_json = Some(v.clone()),
            "--eval-episodes" => a.eval_episodes = num("a number of episodes")?.min(10_000) as usize,
            "--eval-seed" => a.eval_seed = num("a whole number")?,
            "--report-every-s" => {
                let s: f64 = v.parse().with_context(|| format!("{flag}: {v:?} is not a number"))?;
                if !(s.is_finite() && s > 0.0) {
                    bail!("--report-every-s must be > 0");
                }
                a.report_every_s = s;
            }
            other => bail!("unknown argument {other:?}"),
        }
    }
    a.env = env.context("missing --env ID")?;
    if !registry::ENV_IDS.contains(&a.env.as_str()) {
        bail!("unknown environment {:?} (known: {})", a.env, registry::ENV_IDS.join(", "));
    }
    a.out = out.context("missing --out DIR")?;
    if a.skills.is_empty() {
        bail!("missing --skill NAME=DIR (at least one skill)");
    }
    Ok(a)
}

/// One progress line, to stdout and the progress file.
fn write_line(progress: &mut std::fs::File, line: &serde_json::Value) {
    println!("{line}");
    let _ = writeln!(progress, "{line}");
}

fn save(out: &Path, updates: u64, ck: devvfs_nets::Checkpoint) -> anyhow::Result<PathBuf> {
    let root = out.join("checkpoints");
    let name = format!("update-{updates:08}");
    let (tmp, dir) = (root.join(format!(".{name}.tmp")), root.join(&name));
    let _ = std::fs::remove_dir_all(&tmp);
    ck.save(&tmp)?;
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::rename(&tmp, &dir)?;
    Ok(dir)
}

/// The greedy evaluation: `--eval-episodes` episodes seeded `--eval-seed`, +1, ...; the first
/// recorded to `OUT/recordings/eval-seed-S.mcap` (returned) through the option layer's own loop.
fn evaluate(
    a: &Args,
    skills: &[Skill],
    options: &OptionConfig,
    policy_dir: &Path,
    mut choose: impl FnMut(&[f32]) -> devvfs_algos::Result<u32>,
) -> anyhow::Result<(Vec<SelectorEpisode>, Option<PathBuf>)> {
    if a.eval_episodes == 0 {
        return Ok((Vec::new(), None));
    }
    let path = a.out.join("recordings").join(format!("eval-seed-{}.mcap", a.eval_seed));
    let mut meta = RecordingMeta::new(registry::make(&a.env)?.as_ref(), Some(a.eval_seed), Some(policy_dir));
    meta.deterministic = options.deterministic;
    let rec = SelectorRecording::create(&path, meta, skills, options.t_option)?;
    let recorded = || -> Result<OptionEnv, EnvError> {
        let inner = rec.wrap(registry::make(&a.env)?, skills).map_err(|e| EnvError::State(e.to_string()))?;
        Ok(OptionEnv::new(inner, skills.to_vec(), options.clone())?)
    };
    let mut episodes = evaluate_selector(
        recorded,
        |z| {
            let k = choose(z)?;
            rec.choose(k);
            Ok(k)
        },
        1,
        a.eval_seed,
    )?;
    let summary = rec.finish()?;
    println!("recording: {} ({} task steps, return {:.1})", summary.path.display(), summary.steps, summary.episode_return);
    let make = || -> Result<OptionEnv, EnvError> { Ok(OptionEnv::new(registry::make(&a.env)?, skills.to_vec(), options.clone())?) };
    episodes.extend(evaluate_selector(make, &mut choose, a.eval_episodes - 1, a.eval_seed + 1)?);
    Ok((episodes, Some(summary.path)))
}

fn run(a: Args, argv: &[String]) -> anyhow::Result<()> {
    use anyhow::Context;
    std::fs::create_dir_all(&a.out).with_context(|| format!("creating {}", a.out.display()))?;
    let skills: Vec<Skill> = a.skills.iter().map(|(n, d)| Skill::load_dir(n, d, None)).collect::<Result<_, _>>()?;
    let t_option = a.t_option.unwrap_or(a.domain.default_t_option());
    let mut options: OptionConfig = with_overrides(a.domain.options(t_option), a.options_json.as_deref(), "--options-json")?;
    if a.t_option.is_some() {
        options.t_option = t_option;
    }
    options.validate()?;
    let env_id = a.env.clone();
    let make = || -> Result<OptionEnv, EnvError> { Ok(OptionEnv::new(registry::make(&env_id)?, skills.clone(), options.clone())?) };
    drop(make()?);
    let mut run: RunConfig = with_overrides(RunConfig { total_timesteps: a.steps.unwrap_or(10_000), seed: a.seed, ..RunConfig::default() }, a.run_json.as_deref(), "--run-json")?;
    run.seed = a.seed;
    if let Some(s) = a.steps {
        run.total_timesteps = s;
    }
    let progress_path = a.out.join("progress.jsonl");
    let mut progress = std::fs::OpenOptions::new().create(true).append(true).open(&progress_path).with_context(|| format!("opening {}", progress_path.display()))?;
    let t0 = Instant::now();
    let mut last = f64::NEG_INFINITY;
    let episodes: Vec<SelectorEpisode>;
    let recording: Option<PathBuf>;
    let updates;
    if a.ppo {
        let cfg: PpoConfig = with_overrides(a.domain.ppo(), a.config_json.as_deref(), "--config-json")?;
        let mut sel = PpoSelector::new(make, cfg, run.clone())?;
        while !sel.done() {
            let p = sel.step()?;
            let wall = t0.elapsed().as_secs_f64();
            if wall - last >= a.report_every_s || sel.done() {
                last = wall;
                let line = serde_json::json!({ "update": p.update, "steps": p.steps, "task_steps": sel.task_steps(), "episodes": p.episodes, "mean_return": p.mean_return, "wall_s": wall, "stats": p.stats });
                write_line(&mut progress, &line);
            }
        }
        updates = sel.ppo.state().updates;
        let dir = save(&a.out, updates, sel.checkpoint()?)?;
        println!("checkpoint: {}", dir.display());
        let policy = sel.ppo.policy();
        (episodes, recording) = evaluate(&a, &skills, &options, &dir, ppo_mode(&policy, sel.collector.obs_norm()))?;
    } else {
        let cfg: DdqnConfig = with_overrides(a.domain.ddqn(), a.config_json.as_deref(), "--config-json")?;
        let mut sel = DdqnSelector::new(make, cfg, run.clone())?;
        while !sel.done() {
            let p = sel.step()?;
            let wall = t0.elapsed().as_secs_f64();
            if wall - last >= a.report_every_s || sel.done() {
                last = wall;
                let line = serde_json::json!({ "update": p.update, "steps": p.steps, "task_steps": sel.task_steps(), "episodes": p.episodes, "mean_return": p.mean_return, "epsilon": p.epsilon, "wall_s": wall, "stats": p.stats });
                write_line(&mut progress, &line);
            }
        }
        updates = sel.ddqn.state().updates;
        let dir = save(&a.out, updates, sel.checkpoint(false)?)?;
        println!("checkpoint: {}", dir.display());
        let q = sel.ddqn.policy();
        (episodes, recording) = evaluate(&a, &skills, &options, &dir, greedy_q(&q))?;
    }
    let returns: Vec<f64> = episodes.iter().map(|e| e.task_return).collect();
    let mean = (!returns.is_empty()).then(|| returns.iter().sum::<f64>() / returns.len() as f64);
    println!("evaluation: {} greedy episodes, mean task return {}", returns.len(), mean.map_or("nan".into(), |m| format!("{m:.1}")));
    let summary = serde_json::json!({
        "command": argv,
        "env": a.env,
        "algorithm": if a.ppo { "ppo" } else { "ddqn" },
        "t_option": options.t_option,
        "skills": a.skills.iter().map(|(n, d)| serde_json::json!({"name": n, "checkpoint": d})).collect::<Vec<_>>(),
        "seed": a.seed,
        "decisions": run.total_timesteps,
        "updates": updates,
        "train_wall_s": t0.elapsed().as_secs_f64(),
        "eval_returns": returns,
        "eval_mean": mean,
        "eval_episodes": episodes,
        "recording": recording,
    });
    let path = a.out.join("summary.json");
    std::fs::write(&path, serde_json::to_vec_pretty(&summary)?).with_context(|| format!("writing {}", path.display()))?;
    Ok(())
}

fn main() -> ExitCode {
    let argv: Vec<String> = std::env::args().collect();
    let rest = &argv[1..];
    if rest.iter().any(|a| a == "-h" || a == "--help") {
        println!("{USAGE}");
        return ExitCode::SUCCESS;
    }
    let args = match parse(rest) {
        Ok(a) => a,
        Err(e) => {
            eprintln!("devvfs-train-selector: {e:#}\n{USAGE}");
            return ExitCode::from(2);
        }
    };
    match run(args, &argv) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("devvfs-train-selector: {e:#}");
            ExitCode::FAILURE
        }
    }
}
