//! `devvfs-train-hiro`: trains the thesis's HIRO-PPO baseline (learner/src/hiro.rs) in one
//! process, writing one JSON progress line per update and a final checkpoint.
//!
//! ```text
//! devvfs-train-hiro --env ID --out DIR [--steps N] [--seed S] [--preset lunar_lander|humanoid]
//!                   [--hiro-json HIRO_CONFIG] [--run-json RUN_CONFIG]
//! ```
//!
//! - Writes `DIR/progress.jsonl` (update, steps, episodes, mean_return, low/high statistics),
//!   `DIR/metrics/` (every update's metrics; names in docs/spec.md) and `DIR/checkpoint/`
//!   (both levels, in one checkpoint) at the end. An interrupted run starts over
//!   (progress.jsonl is truncated at start, the metrics start empty).
//! - Flags: [`Cli`] (`devvfs-train-hiro --help`).

use std::io::Write;
use std::process::ExitCode;

use anyhow::Context;
use clap::builder::PossibleValuesParser;
use clap::Parser;
use devvfs_envs::cli::EnvArg;
use devvfs_envs::registry;
use devvfs_learner::cli::{count, run_main, OutArg, RunOverrides, SeedArg};
use devvfs_sampling::RunConfig;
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
}

struct Args {
    env: String,
    out: std::path::PathBuf,
    steps: Option<u64>,
    seed: u64,
    hiro: HiroConfig,
    run: RunConfig,
}

/// The preset with `--hiro-json`, the one-environment run with `--run-json`.
fn check(c: Cli) -> anyhow::Result<Args> {
    let preset = if c.preset == "humanoid" { HiroConfig::humanoid() } else { HiroConfig::lunar_lander() };
    let hiro = with_overrides(preset, c.hiro_json.as_deref(), "--hiro-json")?;
    let run = with_overrides(RunConfig { num_envs: 1, ..RunConfig::default() }, c.run.run_json.as_deref(), "--run-json")?;
    Ok(Args { env: c.env.env, out: c.out.out, steps: c.steps, seed: c.seed.seed, hiro, run })
}

fn run(a: Args) -> anyhow::Result<()> {
    std::fs::create_dir_all(&a.out).with_context(|| format!("creating {}", a.out.display()))?;
    let mut run = a.run;
    run.seed = a.seed;
    if let Some(s) = a.steps {
        run.total_timesteps = s;
    }
    let env_id = a.env.clone();
    let mut hiro = HiroPpo::new(|| registry::make(&env_id), a.hiro, run)?;
    hiro.record_metrics(&a.out)?;
    let progress_path = a.out.join("progress.jsonl");
    let mut progress = std::fs::File::create(&progress_path).with_context(|| format!("creating {}", progress_path.display()))?;
    let mut write_err = None;
    hiro.run(1, |p| {
        if let Ok(line) = serde_json::to_string(p) {
            println!("{line}");
            if let Err(e) = writeln!(progress, "{line}") {
                write_err.get_or_insert(e);
            }
        }
    })?;
    if let Some(e) = write_err {
        return Err(e).with_context(|| format!("writing {}", progress_path.display()));
    }
    let dir = a.out.join("checkpoint");
    hiro.checkpoint()?.save(&dir)?;
    eprintln!("devvfs-train-hiro: {} steps, {} updates; checkpoint {}", hiro.steps(), hiro.updates(), dir.display());
    Ok(())
}

fn main() -> ExitCode {
    run_main(check, run)
}
