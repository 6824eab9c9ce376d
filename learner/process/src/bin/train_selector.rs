//! `devvfs-train-selector`: trains a VFS selector (DDQN or PPO over the frozen skills' value
//! functions, [`DdqnSelector`] / [`PpoSelector`]) in one process, for the orchestrator's
//! selector runs.
//!
//! Flags: [`Cli`] (`devvfs-train-selector --help`).
//!
//! - Writes into DIR: `progress.jsonl` (one JSON line per report: update, steps = decisions,
//!   task_steps, episodes, mean_return, wall_s; also printed on stdout), `metrics/` (every
//!   update's metrics, step = decisions; names in docs/spec.md), the final checkpoint
//!   `checkpoints/update-NNNNNNNN/`, `summary.json` (greedy evaluation episodes: task
//!   returns, skills chosen; `recordings`: the paths below, `recording`: the first) and per
//!   evaluation episode k `recordings/eval-seed-S.mcap` (S = `--eval-seed` + k
//!   `--eval-seed-step`): the episode per task step with the active skill and Z(s)
//!   (devvfs-telemetry's `TaskRecording`). There is no `--resume`: an interrupted selector
//!   run starts over.
//! - With `--plan A,B,C` nothing trains: the scripted selector (decision k runs the plan's k-th
//!   skill, the last one for the rest of the episode) is evaluated the same way, to check that
//!   the skills chain at all (the ceiling a learned selector can reach with that plan).

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

use clap::{Parser, ValueEnum};
use devvfs_envs::cli::EnvArg;
use devvfs_learner::cli::{positive_count, positive_seconds, run_main, write_eval_summary, OutArg, RunOverrides, SeedArg, SelectorArgs};
use devvfs_envs::{registry, EnvError};
use devvfs_sampling::options::{OptionConfig, OptionEnv, Skill};
use devvfs_sampling::RunConfig;
use devvfs_algos::presets::DomainPresets;
use devvfs_algos::selector::{evaluate_selector, greedy_q, ppo_mode, DdqnSelector, Domain, PpoSelector, SelectorEpisode};
use devvfs_algos::{with_overrides, DdqnConfig, PpoConfig};
use devvfs_telemetry::record::{RecordingMeta, TaskRecording};

/// Trains a VFS selector (DDQN or PPO over the frozen skills' value functions; at least one
/// --skill) in one process; writes progress.jsonl, the final checkpoint, summary.json and the
/// evaluation episodes' recordings into DIR.
#[derive(Parser)]
#[command(name = "devvfs-train-selector", version)]
struct Cli {
    #[command(flatten)]
    env: EnvArg,
    #[command(flatten)]
    selector: SelectorArgs,
    #[command(flatten)]
    out: OutArg,
    /// The selector's learner: DDQN (the thesis's VFS selector) or PPO
    #[arg(long, value_enum, default_value_t = Algorithm::Ddqn)]
    algorithm: Algorithm,
    /// Decisions (options) to train for, the RunConfig's total_timesteps (default: --run-json's total_timesteps, else 10000)
    #[arg(long, value_name = "N", value_parser = positive_count)]
    steps: Option<u64>,
    #[command(flatten)]
    seed: SeedArg,
    /// Fields of the domain's selector DdqnConfig (PpoConfig with --algorithm ppo) to override, as a JSON object, e.g. '{"epsilon_end": 0.05}'
    #[arg(long = "config-json", value_name = "JSON")]
    config_json: Option<String>,
    #[command(flatten)]
    run: RunOverrides,
    /// Fields of the option layer's OptionConfig to override, as a JSON object: t_option, gamma (the selector's discount per task step), deterministic, seed
    #[arg(long = "options-json", value_name = "JSON")]
    options_json: Option<String>,
    /// Greedy evaluation episodes after training (at most 10000; each is recorded)
    #[arg(long, value_name = "K", default_value_t = 5)]
    eval_episodes: usize,
    /// Seed of the first evaluation episode (the next ones: + --eval-seed-step, + 2 x it, ...)
    #[arg(long, value_name = "S", default_value_t = 1_000_000)]
    eval_seed: u64,
    /// How far apart the evaluation episodes' seeds are
    #[arg(long, value_name = "N", default_value_t = 1)]
    eval_seed_step: u64,
    /// Train nothing: evaluate the scripted plan NAME,NAME,... (decision k runs the k-th skill named, the last one for the rest of the episode) on the --eval-episodes episodes, recorded and summarised as a trained selector is
    #[arg(long, value_name = "NAMES", value_delimiter = ',')]
    plan: Vec<String>,
    /// Seconds between progress lines (and one after the last update)
    #[arg(long = "report-every-s", value_name = "SECONDS", default_value_t = 2.0, value_parser = positive_seconds)]
    report_every_s: f64,
}

#[derive(Clone, Copy, Debug, PartialEq, ValueEnum)]
enum Algorithm {
    Ddqn,
    Ppo,
}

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
    eval_seed_step: u64,
    /// The scripted plan as skill indices (empty: train).
    plan: Vec<u32>,
    report_every_s: f64,
}

/// At least one skill; every --plan entry names one.
fn check(c: Cli) -> anyhow::Result<Args> {
    if c.selector.skills.is_empty() {
        anyhow::bail!("missing --skill NAME=DIR (at least one skill)");
    }
    let names: Vec<&str> = c.selector.skills.iter().map(|k| k.name.as_str()).collect();
    let plan = c
        .plan
        .iter()
        .map(|p| match names.iter().position(|n| n == p) {
            Some(k) => Ok(k as u32),
            None => Err(anyhow::anyhow!("--plan names {p:?}, which is not a --skill (the skills: {})", names.join(", "))),
        })
        .collect::<anyhow::Result<Vec<u32>>>()?;
    Ok(Args {
        env: c.env.env,
        skills: c.selector.skills.into_iter().map(|k| (k.name, k.dir)).collect(),
        out: c.out.out,
        ppo: c.algorithm == Algorithm::Ppo,
        domain: c.selector.domain,
        t_option: c.selector.t_option,
        steps: c.steps,
        seed: c.seed.seed,
        config_json: c.config_json,
        run_json: c.run.run_json,
        options_json: c.options_json,
        eval_episodes: c.eval_episodes.min(10_000),
        eval_seed: c.eval_seed,
        eval_seed_step: c.eval_seed_step,
        plan,
        report_every_s: c.report_every_s,
    })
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

/// The greedy evaluation: `--eval-episodes` episodes seeded `--eval-seed` + k `--eval-seed-step`,
/// each recorded to `OUT/recordings/eval-seed-S.mcap` (returned, in order) through the option
/// layer's own loop. `choose` sees Z(s) and the decision's index within its episode.
fn evaluate(
    a: &Args,
    skills: &[Skill],
    options: &OptionConfig,
    policy_dir: Option<&Path>,
    mut choose: impl FnMut(&[f32], usize) -> devvfs_algos::Result<u32>,
) -> anyhow::Result<(Vec<SelectorEpisode>, Vec<PathBuf>)> {
    let mut episodes = Vec::with_capacity(a.eval_episodes);
    let mut recordings = Vec::with_capacity(a.eval_episodes);
    for k in 0..a.eval_episodes as u64 {
        let seed = a.eval_seed + k * a.eval_seed_step;
        let path = a.out.join("recordings").join(format!("eval-seed-{seed}.mcap"));
        let mut meta = RecordingMeta::new(registry::make(&a.env)?.as_ref(), Some(seed), policy_dir);
        meta.deterministic = options.deterministic;
        let rec = TaskRecording::create_selector(&path, meta, skills, options.t_option)?;
        let recorded = || -> Result<OptionEnv, EnvError> {
            let inner = rec.wrap(registry::make(&a.env)?, skills).map_err(|e| EnvError::State(e.to_string()))?;
            Ok(OptionEnv::new(inner, skills.to_vec(), options.clone())?)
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
    let recordings: Vec<PathBuf>;
    let updates;
    if !a.plan.is_empty() {
        updates = 0;
        run.total_timesteps = 0;
        let plan = a.plan.clone();
        println!("scripted plan: {} (no training)", a.plan.iter().map(|&k| a.skills[k as usize].0.as_str()).collect::<Vec<_>>().join(", "));
        (episodes, recordings) = evaluate(&a, &skills, &options, None, |_, d| Ok(plan[d.min(plan.len() - 1)]))?;
    } else if a.ppo {
        let cfg: PpoConfig = with_overrides(a.domain.ppo(), a.config_json.as_deref(), "--config-json")?;
        let mut sel = PpoSelector::new(make, cfg, run.clone())?;
        sel.record_metrics(&a.out)?;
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
        (episodes, recordings) = {
            let mut mode = ppo_mode(&policy, sel.collector.obs_norm());
            evaluate(&a, &skills, &options, Some(&dir), |z, _| mode(z))?
        };
    } else {
        let cfg: DdqnConfig = with_overrides(a.domain.ddqn(), a.config_json.as_deref(), "--config-json")?;
        let mut sel = DdqnSelector::new(make, cfg, run.clone())?;
        sel.record_metrics(&a.out)?;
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
        (episodes, recordings) = {
            let mut greedy = greedy_q(&q);
            evaluate(&a, &skills, &options, Some(&dir), |z, _| greedy(z))?
        };
    }
    let returns: Vec<f64> = episodes.iter().map(|e| e.task_return).collect();
    let mean = (!returns.is_empty()).then(|| returns.iter().sum::<f64>() / returns.len() as f64);
    println!("evaluation: {} greedy episodes, mean task return {}", returns.len(), mean.map_or("nan".into(), |m| format!("{m:.1}")));
    let summary = serde_json::json!({
        "command": argv,
        "env": a.env,
        "algorithm": if !a.plan.is_empty() { "plan" } else if a.ppo { "ppo" } else { "ddqn" },
        "plan": a.plan.iter().map(|&k| a.skills[k as usize].0.clone()).collect::<Vec<_>>(),
        "t_option": options.t_option,
        "skills": a.skills.iter().map(|(n, d)| serde_json::json!({"name": n, "checkpoint": d})).collect::<Vec<_>>(),
        "seed": a.seed,
        "decisions": run.total_timesteps,
        "updates": updates,
        "train_wall_s": t0.elapsed().as_secs_f64(),
        "eval_returns": returns,
        "eval_mean": mean,
    });
    write_eval_summary(&a.out, summary, &episodes, (a.eval_seed, a.eval_seed_step), &recordings)
}

fn main() -> ExitCode {
    run_main(check, |a| run(a, &std::env::args().collect::<Vec<_>>()))
}
