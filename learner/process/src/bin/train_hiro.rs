//! `devvfs-train-hiro`: trains the thesis's HIRO-PPO baseline (learner/src/hiro.rs) in one
//! process, writing one JSON progress line per update and a final checkpoint.
//!
//! ```text
//! devvfs-train-hiro --env ID --out DIR [--steps N] [--seed S] [--preset lunar_lander|humanoid]
//!                   [--hiro-json HIRO_CONFIG] [--run-json RUN_CONFIG]
//! ```
//!
//! - `--hiro-json` / `--run-json` are whole `HiroConfig` / `RunConfig` objects (what the
//!   orchestrator passes); without them the preset (Table C.6 or E.6) and a one-environment run.
//! - Writes `DIR/progress.jsonl` (update, steps, episodes, mean_return, low/high statistics) and
//!   `DIR/checkpoint/` (both levels, in one checkpoint) at the end. An interrupted run starts
//!   over (progress.jsonl is truncated at start).

use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{bail, Context};
use devvfs_envs::registry;
use devvfs_sampling::RunConfig;
use devvfs_algos::{HiroConfig, HiroPpo};

const USAGE: &str = "usage: devvfs-train-hiro --env ID --out DIR [--steps N] [--seed S] [--preset lunar_lander|humanoid] [--hiro-json JSON] [--run-json JSON]";

struct Args {
    env: String,
    out: PathBuf,
    steps: Option<u64>,
    seed: u64,
    hiro: HiroConfig,
    run: Option<RunConfig>,
}

fn parse(argv: &[String]) -> anyhow::Result<Args> {
    let (mut env, mut out, mut steps, mut seed, mut preset, mut hiro_json, mut run_json) = (None, None, None, 0u64, "lunar_lander".to_string(), None, None);
    let mut it = argv.iter();
    while let Some(flag) = it.next() {
        let v = it.next().with_context(|| format!("{flag} needs a value"))?;
        match flag.as_str() {
            "--env" => env = Some(v.clone()),
            "--out" => out = Some(PathBuf::from(v)),
            "--steps" => steps = Some(v.parse().with_context(|| format!("--steps: {v:?} is not a number of steps"))?),
            "--seed" => seed = v.parse().with_context(|| format!("--seed: {v:?} is not an integer"))?,
            "--preset" => preset = v.clone(),
            "--hiro-json" => hiro_json = Some(v.clone()),
            "--run-json" => run_json = Some(v.clone()),
            other => bail!("unknown argument {other:?}"),
        }
    }
    let hiro = match (hiro_json, preset.as_str()) {
        (Some(j), _) => serde_json::from_str(&j).context("--hiro-json: not a HiroConfig")?,
        (None, "lunar_lander") => HiroConfig::lunar_lander(),
        (None, "humanoid") => HiroConfig::humanoid(),
        (None, other) => bail!("--preset {other:?}: expected lunar_lander or humanoid"),
    };
    let run = run_json.map(|j| serde_json::from_str(&j).context("--run-json: not a RunConfig")).transpose()?;
    Ok(Args { env: env.context("missing --env ID")?, out: out.context("missing --out DIR")?, steps, seed, hiro, run })
}

fn run(a: Args) -> anyhow::Result<()> {
    std::fs::create_dir_all(&a.out).with_context(|| format!("creating {}", a.out.display()))?;
    let mut run = a.run.unwrap_or(RunConfig { num_envs: 1, ..RunConfig::default() });
    run.seed = a.seed;
    if let Some(s) = a.steps {
        run.total_timesteps = s;
    }
    let env_id = a.env.clone();
    let mut hiro = HiroPpo::new(|| registry::make(&env_id), a.hiro, run)?;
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
    let argv: Vec<String> = std::env::args().skip(1).collect();
    if argv.iter().any(|a| a == "-h" || a == "--help") {
        println!("{USAGE}");
        return ExitCode::SUCCESS;
    }
    let args = match parse(&argv) {
        Ok(a) => a,
        Err(e) => {
            eprintln!("devvfs-train-hiro: {e:#}\n{USAGE}");
            return ExitCode::from(2);
        }
    };
    match run(args) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("devvfs-train-hiro: {e:#}");
            ExitCode::FAILURE
        }
    }
}
