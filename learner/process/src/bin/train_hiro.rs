//! `devvfs-train-hiro`: trains the thesis's HIRO-PPO baseline (learner/src/hiro.rs) in one
//! process, writing one JSON progress line per update and a final checkpoint.
//!
//! ```text
//! devvfs-train-hiro --env ID --out DIR [--steps N] [--seed S] [--preset lunar_lander|humanoid]
//!                   [--hiro-json HIRO_CONFIG] [--run-json RUN_CONFIG]
//!                   [--eval-episodes K] [--eval-seed S0] [--eval-seed-step D]
//! ```
//!
//! - Writes `DIR/progress.jsonl` (update, steps, episodes, mean_return, low/high statistics),
//!   `DIR/metrics/` (every update's metrics; names in docs/spec.md) and `DIR/checkpoint/`
//!   (both levels, in one checkpoint) at the end, then K deterministic evaluation episodes
//!   (both levels' means, `HiroPpo::evaluate`) seeded S0, S0 + D, ..., each recorded to
//!   `DIR/recordings/eval-seed-S.mcap` (kind "hiro") and listed with its return and end in
//!   `DIR/summary.json` (as devvfs-train-selector's). An interrupted run starts over
//!   (progress.jsonl is truncated at start, the metrics start empty).
//! - Flags: [`Cli`] (`devvfs-train-hiro --help`).

use std::io::Write;
use std::process::ExitCode;
use std::time::Instant;

use anyhow::Context;
use clap::builder::PossibleValuesParser;
use clap::Parser;
use devvfs_envs::cli::EnvArg;
use devvfs_envs::{registry, EnvError};
use devvfs_telemetry::record::{RecordingMeta, TaskRecording};
use devvfs_learner::cli::{count, positive_seconds, run_main, write_eval_summary, EvalSeedArgs, OutArg, RunOverrides, SeedArg};
use devvfs_sampling::RunConfig;
use devvfs_algos::train_loop::Reported;
use devvfs_algos::{with_overrides, HiroConfig, HiroPpo};

/// Trains the thesis's HIRO-PPO baseline in one process: one JSON progress line per update
/// (stdout and DIR/progress.jsonl), a final checkpoint in DIR/checkpoint/. The run is
/// one-environment RunConfig (--run-json overrides it).
#[derive(Parser)]
#[command(name = "devvfs-train-hiro", version)]
struct Cli {
    #[command(flatten)]
    env: EnvArg,
    #[command(flatten)]
    out: OutArg,
    /// The run's budget of environment steps (default: the RunConfig's total_timesteps)
    #[arg(long, value_name = "N", value_parser = count)]
    steps: Option<u64>,
    #[command(flatten)]
    seed: SeedArg,
    /// The HiroConfig preset: Table C.6 (lunar_lander) or E.6 (humanoid)
    #[arg(long, value_name = "NAME", default_value = "lunar_lander", value_parser = PossibleValuesParser::new(["lunar_lander", "humanoid"]))]
    preset: String,
    /// Fields of the preset's HiroConfig to override, as a JSON object (the orchestrator passes a whole one): reproposal_period (C), goal_dim (d), goal_low, goal_high, rollout_length, low and high (each level's PpoConfig)
    #[arg(long = "hiro-json", value_name = "JSON")]
    hiro_json: Option<String>,
    #[command(flatten)]
    run: RunOverrides,
    /// Deterministic evaluation episodes after training, each recorded (at most 10000)
    #[arg(long = "eval-episodes", value_name = "K", default_value_t = 5)]
    eval_episodes: usize,
    #[command(flatten)]
    eval_seeds: EvalSeedArgs,
    /// Seconds between checkpoints (DIR/checkpoint, and one at the end)
    #[arg(long = "checkpoint-every-s", value_name = "SECONDS", default_value_t = 600.0, value_parser = positive_seconds)]
    checkpoint_every_s: f64,
    /// Continue from DIR/checkpoint where it exists (both levels, the normaliser, the environments and the random stream, exactly where it stopped; progress lines and metrics from there on), else start fresh; --steps may extend the budget
    #[arg(long)]
    resume: bool,
}

struct Args {
    env: String,
    out: std::path::PathBuf,
    steps: Option<u64>,
    seed: u64,
    hiro: HiroConfig,
    run: RunConfig,
    eval_episodes: usize,
    eval_seed: u64,
    eval_seed_step: u64,
    checkpoint_every_s: f64,
    resume: bool,
}

/// The preset with `--hiro-json`, the one-environment run with `--run-json`.
fn check(c: Cli) -> anyhow::Result<Args> {
    let preset = if c.preset == "humanoid" { HiroConfig::humanoid() } else { HiroConfig::lunar_lander() };
    let hiro = with_overrides(preset, c.hiro_json.as_deref(), "--hiro-json")?;
    let run = with_overrides(RunConfig { num_envs: 1, ..RunConfig::default() }, c.run.run_json.as_deref(), "--run-json")?;
    let (eval_episodes, (eval_seed, eval_seed_step)) = (c.eval_episodes.min(10_000), c.eval_seeds.seeds());
    Ok(Args { env: c.env.env, out: c.out.out, steps: c.steps, seed: c.seed.seed, hiro, run, eval_episodes, eval_seed, eval_seed_step, checkpoint_every_s: c.checkpoint_every_s, resume: c.resume })
}

fn run(a: Args) -> anyhow::Result<()> {
    std::fs::create_dir_all(&a.out).with_context(|| format!("creating {}", a.out.display()))?;
    let mut run = a.run.clone();
    run.seed = a.seed;
    if let Some(s) = a.steps {
        run.total_timesteps = s;
    }
    let env_id = a.env.clone();
    let dir = a.out.join("checkpoint");
    let progress_path = a.out.join("progress.jsonl");
    let mut hiro = if a.resume && dir.join("meta.json").is_file() {
        let mut h = HiroPpo::resume(|| registry::make(&env_id), &devvfs_nets::Checkpoint::load(&dir)?)?;
        h.run.total_timesteps = run.total_timesteps;
        let dropped = devvfs_learner::trim_progress(&progress_path, h.updates())?;
        eprintln!("devvfs-train-hiro: resumed from {} at step {} (update {}; {dropped} later progress lines dropped)", dir.display(), h.steps(), h.updates());
        h
    } else {
        HiroPpo::new(|| registry::make(&env_id), a.hiro.clone(), run)?
    };
    hiro.record_metrics(&a.out)?;
    let mut progress = std::fs::OpenOptions::new().create(true).append(true).open(&progress_path).with_context(|| format!("opening {}", progress_path.display()))?;
    if hiro.updates() == 0 {
        progress.set_len(0).with_context(|| format!("truncating {}", progress_path.display()))?;
    }
    let mut last_checkpoint = Instant::now();
    while !hiro.done() {
        let p = hiro.step()?;
        p.log("hiro-ppo");
        let line = serde_json::to_string(&p)?;
        println!("{line}");
        writeln!(progress, "{line}").with_context(|| format!("writing {}", progress_path.display()))?;
        if last_checkpoint.elapsed().as_secs_f64() >= a.checkpoint_every_s && !hiro.done() {
            hiro.checkpoint()?.save(&dir)?;
            last_checkpoint = Instant::now();
        }
    }
    hiro.checkpoint()?.save(&dir)?;
    eprintln!("devvfs-train-hiro: {} steps, {} updates; checkpoint {}", hiro.steps(), hiro.updates(), dir.display());
    let (episodes, recordings) = evaluate(&a, &hiro, &dir)?;
    let summary = serde_json::json!({
        "env": a.env,
        "algorithm": "hiro",
        "seed": a.seed,
        "steps": hiro.steps(),
        "updates": hiro.updates(),
    });
    write_eval_summary(&a.out, summary, &episodes, (a.eval_seed, a.eval_seed_step), &recordings)
}

/// The deterministic evaluation: `--eval-episodes` episodes, each through HIRO's own loop on a
/// task environment that records itself; returns each episode's return and end (the fields
/// the orchestrator's success rule reads, as in a selector's summary) and the recordings.
fn evaluate(a: &Args, hiro: &HiroPpo, checkpoint: &std::path::Path) -> anyhow::Result<(Vec<serde_json::Value>, Vec<std::path::PathBuf>)> {
    let (mut episodes, mut recordings) = (Vec::new(), Vec::new());
    for k in 0..a.eval_episodes as u64 {
        let seed = a.eval_seed + k * a.eval_seed_step;
        let path = a.out.join("recordings").join(format!("eval-seed-{seed}.mcap"));
        let mut meta = RecordingMeta::new(registry::make(&a.env)?.as_ref(), Some(seed), Some(checkpoint));
        meta.kind = "hiro".into();
        let rec = TaskRecording::create(&path, meta)?;
        let recorded = || rec.wrap(registry::make(&a.env)?, &[]).map_err(|e| EnvError::State(e.to_string()));
        for e in hiro.evaluate(recorded, 1, seed)? {
            episodes.push(serde_json::json!({ "task_return": e.total_reward, "length": e.length, "terminated": e.end.terminated, "truncated": e.end.truncated }));
        }
        let summary = rec.finish()?;
        println!("recording: {} ({} steps, return {:.1})", summary.path.display(), summary.steps, summary.episode_return);
        recordings.push(summary.path);
    }
    Ok((episodes, recordings))
}

fn main() -> ExitCode {
    run_main(check, run)
}
