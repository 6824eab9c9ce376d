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
use devvfs_learner::cli::{positive_count, positive_seconds, run_main, EvalSeedArgs, OutArg, RunOverrides, SeedArg, SelectorArgs};
use devvfs_learner::selector_eval::{record_selector_eval, SelectorEval, SelectorSummary};
use devvfs_envs::{registry, EnvError};
use devvfs_sampling::options::{load_skills, OptionConfig, OptionEnv, Skill, SkillSpec};
use devvfs_sampling::RunConfig;
use devvfs_algos::presets::DomainPresets;
use devvfs_algos::selector::{greedy_q, ppo_mode, DdqnSelector, Domain, PpoSelector, SelectorEpisode};
use devvfs_algos::{with_overrides, DdqnConfig, PpoConfig};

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
    /// Greedy evaluation episodes after training (at most 10000; each is recorded)
    #[arg(long, value_name = "K", default_value_t = 5)]
    eval_episodes: usize,
    #[command(flatten)]
    eval_seeds: EvalSeedArgs,
    /// Train nothing: evaluate the scripted plan NAME,NAME,... (decision k runs the k-th skill named, the last one for the rest of the episode) on the --eval-episodes episodes, recorded and summarised as a trained selector is
    #[arg(long, value_name = "NAMES", value_delimiter = ',')]
    plan: Vec<String>,
    /// Seconds between progress lines (and one after the last update)
    #[arg(long = "report-every-s", value_name = "SECONDS", default_value_t = 2.0, value_parser = positive_seconds)]
    report_every_s: f64,
    /// PPO: seconds between checkpoints (DIR/checkpoints/update-N, and one at the end)
    #[arg(long = "checkpoint-every-s", value_name = "SECONDS", default_value_t = 600.0, value_parser = positive_seconds)]
    checkpoint_every_s: f64,
    /// PPO: continue from the newest checkpoint in DIR where there is one (the selector, its option environments and normaliser, exactly where it stopped; progress lines and metrics from there on), else start fresh; --steps may extend the budget
    #[arg(long)]
    resume: bool,
}

#[derive(Clone, Copy, Debug, PartialEq, ValueEnum)]
enum Algorithm {
    Ddqn,
    Ppo,
}

#[derive(Debug)]
struct Args {
    env: String,
    skills: Vec<SkillSpec>,
    out: PathBuf,
    ppo: bool,
    domain: Domain,
    /// The option layer (domain, --options-json, --t-option).
    options: OptionConfig,
    steps: Option<u64>,
    seed: u64,
    config_json: Option<String>,
    run_json: Option<String>,
    eval_episodes: usize,
    eval_seeds: (u64, u64),
    /// The scripted plan as skill indices (empty: train).
    plan: Vec<u32>,
    report_every_s: f64,
    checkpoint_every_s: f64,
    resume: bool,
}

/// At least one skill; every --plan entry names one.
fn check(c: Cli) -> anyhow::Result<Args> {
    if c.selector.skills.is_empty() {
        anyhow::bail!("missing --skill NAME=DIR (at least one skill)");
    }
    if c.resume && c.algorithm != Algorithm::Ppo {
        anyhow::bail!("--resume continues PPO selectors; a DDQN selector resumes over the learner (learner --algo ddqn --resume)");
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
        options: c.selector.options()?,
        skills: c.selector.skill_specs()?,
        out: c.out.out,
        ppo: c.algorithm == Algorithm::Ppo,
        domain: c.selector.domain,
        steps: c.steps,
        seed: c.seed.seed,
        config_json: c.config_json,
        run_json: c.run.run_json,
        eval_episodes: c.eval_episodes.min(10_000),
        eval_seeds: c.eval_seeds.seeds(),
        plan,
        report_every_s: c.report_every_s,
        checkpoint_every_s: c.checkpoint_every_s,
        resume: c.resume,
    })
}

/// One progress line, to stdout and the progress file.
fn write_line(progress: &mut std::fs::File, line: &serde_json::Value) {
    println!("{line}");
    let _ = writeln!(progress, "{line}");
}

/// The greedy evaluation (`--eval-episodes`, recorded: devvfs_learner::selector_eval).
fn evaluate(
    a: &Args,
    skills: &[Skill],
    policy_dir: Option<&Path>,
    choose: impl FnMut(&[f32], usize) -> devvfs_algos::Result<u32>,
) -> anyhow::Result<(Vec<SelectorEpisode>, Vec<PathBuf>)> {
    let e = SelectorEval { out: &a.out, env_id: &a.env, skills, options: &a.options, policy_dir, episodes: a.eval_episodes, seeds: a.eval_seeds };
    record_selector_eval(&e, choose)
}

fn run(a: Args, argv: &[String]) -> anyhow::Result<()> {
    use anyhow::Context;
    std::fs::create_dir_all(&a.out).with_context(|| format!("creating {}", a.out.display()))?;
    let skills = load_skills(&a.skills)?;
    let options = a.options.clone();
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
        println!("scripted plan: {} (no training)", a.plan.iter().map(|&k| a.skills[k as usize].name.as_str()).collect::<Vec<_>>().join(", "));
        (episodes, recordings) = evaluate(&a, &skills, None, |_, d| Ok(plan[d.min(plan.len() - 1)]))?;
    } else if a.ppo {
        let cfg: PpoConfig = with_overrides(a.domain.ppo(), a.config_json.as_deref(), "--config-json")?;
        let newest = a.resume.then(|| devvfs_learner::load_newest_checkpoint(&a.out).ok()).flatten();
        let mut sel = match newest {
            Some((ck, dir)) => {
                let mut sel = PpoSelector::resume(make, &ck)?;
                sel.run.total_timesteps = run.total_timesteps;
                let dropped = devvfs_learner::trim_progress(&progress_path, sel.ppo.state().updates)?;
                println!("resumed from {} at decision {} (update {}; {dropped} later progress lines dropped)", dir.display(), sel.collector.steps(), sel.ppo.state().updates);
                sel
            }
            None => {
                progress.set_len(0).with_context(|| format!("truncating {}", progress_path.display()))?;
                PpoSelector::new(make, cfg, run.clone())?
            }
        };
        sel.record_metrics(&a.out)?;
        let mut last_checkpoint = Instant::now();
        while !sel.done() {
            let p = sel.step()?;
            let wall = t0.elapsed().as_secs_f64();
            if wall - last >= a.report_every_s || sel.done() {
                last = wall;
                let line = serde_json::json!({ "update": p.update, "steps": p.steps, "task_steps": sel.task_steps(), "episodes": p.episodes, "mean_return": p.mean_return, "wall_s": wall, "stats": p.stats });
                write_line(&mut progress, &line);
            }
            if last_checkpoint.elapsed().as_secs_f64() >= a.checkpoint_every_s && !sel.done() {
                devvfs_learner::save_checkpoint_dir(&a.out, sel.ppo.state().updates, &sel.checkpoint()?)?;
                last_checkpoint = Instant::now();
            }
        }
        updates = sel.ppo.state().updates;
        let dir = devvfs_learner::save_checkpoint_dir(&a.out, updates, &sel.checkpoint()?)?;
        println!("checkpoint: {}", dir.display());
        let policy = sel.ppo.policy();
        (episodes, recordings) = {
            let mut mode = ppo_mode(&policy, sel.collector.obs_norm());
            evaluate(&a, &skills, Some(&dir), |z, _| mode(z))?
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
        let dir = devvfs_learner::save_checkpoint_dir(&a.out, updates, &sel.checkpoint(false)?)?;
        println!("checkpoint: {}", dir.display());
        let q = sel.ddqn.policy();
        (episodes, recordings) = {
            let mut greedy = greedy_q(&q);
            evaluate(&a, &skills, Some(&dir), |z, _| greedy(z))?
        };
    }
    let summary = SelectorSummary {
        command: argv,
        env_id: &a.env,
        algorithm: if !a.plan.is_empty() { "plan" } else if a.ppo { "ppo" } else { "ddqn" },
        plan: a.plan.iter().map(|&k| a.skills[k as usize].name.clone()).collect(),
        t_option: options.t_option,
        skills: &a.skills.iter().map(|k| (k.name.clone(), k.checkpoint.clone())).collect::<Vec<_>>(),
        seed: a.seed,
        decisions: run.total_timesteps,
        updates,
        train_wall_s: t0.elapsed().as_secs_f64(),
    };
    summary.write(&a.out, &episodes, a.eval_seeds, &recordings)
}

fn main() -> ExitCode {
    run_main(check, |a| run(a, &std::env::args().collect::<Vec<_>>()))
}
