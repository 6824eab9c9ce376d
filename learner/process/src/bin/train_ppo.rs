//! `devvfs-train-ppo`: trains PPO on one Gymnasium environment with the in-process runner
//! ([`Trainer`]), for the proofs outside CI (`scripts/results/ppo_standard.sh`,
//! docs/RESULTS.md).
//!
//! ```text
//! devvfs-train-ppo --env ID [--preset NAME] [--steps N] [--seed S] --out DIR [--eval-episodes K]
//!                  [--eval-seed S] [--report-every-s SECONDS] [--checkpoint-every-s SECONDS]
//!                  [--ppo-json JSON] [--run-json JSON]
//! ```
//!
//! - Trains whole rollouts (`num_envs x rollout_length` steps each) while the next one still
//!   fits in `--steps` (default: the preset's budget), so the step count never exceeds it.
//! - Prints a progress line (steps, steps/s, mean return of the last 100 training episodes,
//!   elapsed) at most every `--report-every-s` seconds and after the last update.
//! - Writes into DIR: `curve.csv` (one row per update: `steps,wall_s,mean_return,...`),
//!   `checkpoint/` (weights, Adam state, normalisers and collector state; every
//!   `--checkpoint-every-s` seconds and at the end), and `summary.json` (settings, steps, wall
//!   time, evaluation returns).
//! - Ends with `K` deterministic (mean-action) evaluation episodes on fresh environments seeded
//!   `--eval-seed, --eval-seed + 1, ...`, observations normalised with the frozen training
//!   statistics, and prints their mean and (population) standard deviation.
//!
//! `--ppo-json` / `--run-json` override fields of the preset's `PpoConfig` / `RunConfig`
//! (for tuning), e.g. `--ppo-json '{"entropy_coef": 0.001}'`.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

use devvfs_envs::{registry, Env, EnvError};
use devvfs_algos::runner::{evaluate, presets, Trainer};
use devvfs_sampling::RunConfig;
use devvfs_algos::{with_overrides, LearnerError, PpoConfig};

const USAGE: &str = "usage: devvfs-train-ppo --env ID [--preset NAME] [--steps N] [--seed S] --out DIR [--eval-episodes K]
                        [--eval-seed S] [--report-every-s SECONDS] [--checkpoint-every-s SECONDS]
                        [--ppo-json JSON] [--run-json JSON]
presets: zoo (CartPole-v1, Pendulum-v1, LunarLander-v3, BipedalWalker-v3), thesis (LunarLander-v3, BipedalWalker-v3)";

/// A command line that cannot be run.
#[derive(Debug, thiserror::Error)]
enum ArgError {
    #[error("missing required option --{0}")]
    Missing(&'static str),
    #[error("option {0} needs a value")]
    NoValue(String),
    #[error("unknown argument {0:?}")]
    Unknown(String),
    #[error("option {0} given twice")]
    Repeated(String),
    #[error("--{flag}: {value:?} is not {expected}")]
    Bad { flag: &'static str, value: String, expected: &'static str },
    #[error("unknown environment {0:?} (known: {1})")]
    UnknownEnv(String, String),
}

/// Why a run failed.
#[derive(Debug, thiserror::Error)]
enum TrainError {
    #[error(transparent)]
    Args(#[from] ArgError),
    #[error(transparent)]
    Learner(#[from] LearnerError),
    #[error("environment: {0}")]
    Env(#[from] EnvError),
    #[error(transparent)]
    Nets(#[from] devvfs_nets::NetsError),
    #[error("{path}: {source}")]
    Io { path: PathBuf, source: std::io::Error },
    #[error("--{flag}: {source}")]
    Json { flag: &'static str, source: serde_json::Error },
    #[error("--steps {steps} is less than one rollout ({per_update} steps: {num_envs} envs x {rollout_length})")]
    TooFewSteps { steps: u64, per_update: u64, num_envs: usize, rollout_length: usize },
}

fn io_err(path: &Path) -> impl FnOnce(std::io::Error) -> TrainError + '_ {
    move |source| TrainError::Io { path: path.to_path_buf(), source }
}

#[derive(Debug)]
struct Args {
    env: String,
    preset: Option<String>,
    steps: Option<u64>,
    seed: u64,
    out: PathBuf,
    eval_episodes: usize,
    eval_seed: u64,
    report_every_s: f64,
    checkpoint_every_s: f64,
    ppo_json: Option<String>,
    run_json: Option<String>,
}

fn parse_args(argv: &[String]) -> Result<Args, ArgError> {
    let mut values: std::collections::BTreeMap<&'static str, String> = Default::default();
    const FLAGS: [&str; 11] =
        ["env", "preset", "steps", "seed", "out", "eval-episodes", "eval-seed", "report-every-s", "checkpoint-every-s", "ppo-json", "run-json"];
    let mut it = argv.iter();
    while let Some(a) = it.next() {
        let (name, inline) = match a.strip_prefix("--") {
            Some(rest) => match rest.split_once('=') {
                Some((n, v)) => (n, Some(v.to_string())),
                None => (rest, None),
            },
            None => return Err(ArgError::Unknown(a.clone())),
        };
        let Some(&flag) = FLAGS.iter().find(|&&f| f == name) else { return Err(ArgError::Unknown(a.clone())) };
        let v = match inline {
            Some(v) => v,
            None => it.next().filter(|v| !v.starts_with("--")).cloned().ok_or_else(|| ArgError::NoValue(format!("--{flag}")))?,
        };
        if values.insert(flag, v).is_some() {
            return Err(ArgError::Repeated(format!("--{flag}")));
        }
    }
    fn num<T: std::str::FromStr>(values: &std::collections::BTreeMap<&'static str, String>, flag: &'static str, expected: &'static str) -> Result<Option<T>, ArgError> {
        values.get(flag).map(|v| v.replace('_', "").parse::<T>().map_err(|_| ArgError::Bad { flag, value: v.clone(), expected })).transpose()
    }
    let env = values.get("env").cloned().ok_or(ArgError::Missing("env"))?;
    if !registry::ENV_IDS.contains(&env.as_str()) {
        return Err(ArgError::UnknownEnv(env, registry::ENV_IDS.join(", ")));
    }
    let out = values.get("out").map(PathBuf::from).ok_or(ArgError::Missing("out"))?;
    let steps: Option<u64> = num(&values, "steps", "a whole number of environment steps")?;
    if steps == Some(0) {
        return Err(ArgError::Bad { flag: "steps", value: "0".into(), expected: "a positive number of steps" });
    }
    let eval_episodes = num(&values, "eval-episodes", "a whole number of episodes")?.unwrap_or(10);
    let secs = |flag: &'static str, default: f64| -> Result<f64, ArgError> {
        let v: f64 = num(&values, flag, "a number of seconds > 0")?.unwrap_or(default);
        if v.is_finite() && v > 0.0 {
            Ok(v)
        } else {
            Err(ArgError::Bad { flag, value: v.to_string(), expected: "a number of seconds > 0" })
        }
    };
    Ok(Args {
        preset: values.get("preset").cloned(),
        steps,
        seed: num(&values, "seed", "a whole number >= 0")?.unwrap_or(0),
        eval_episodes,
        eval_seed: num(&values, "eval-seed", "a whole number >= 0")?.unwrap_or(1_000_000),
        report_every_s: secs("report-every-s", 5.0)?,
        checkpoint_every_s: secs("checkpoint-every-s", 600.0)?,
        ppo_json: values.get("ppo-json").cloned(),
        run_json: values.get("run-json").cloned(),
        env,
        out,
    })
}

fn mean_std(xs: &[f64]) -> (f64, f64) {
    if xs.is_empty() {
        return (f64::NAN, f64::NAN);
    }
    let m = xs.iter().sum::<f64>() / xs.len() as f64;
    (m, (xs.iter().map(|x| (x - m).powi(2)).sum::<f64>() / xs.len() as f64).sqrt())
}

fn fmt_opt(x: Option<f64>) -> String {
    x.map_or_else(|| "nan".to_string(), |v| format!("{v:.1}"))
}

fn run(args: Args, argv: &[String]) -> Result<(), TrainError> {
    let preset = match &args.preset {
        Some(p) => p.clone(),
        None => presets::NAMES.iter().find(|(e, _)| *e == args.env).map(|(_, n)| n[0].to_string()).unwrap_or_else(|| "zoo".into()),
    };
    let (ppo, run) = presets::named(&args.env, &preset, args.seed)?;
    let ppo: PpoConfig = with_overrides(ppo, args.ppo_json.as_deref(), "ppo-json")?;
    let mut run: RunConfig = with_overrides(run, args.run_json.as_deref(), "run-json")?;
    run.seed = args.seed;
    ppo.validate()?;
    run.validate().map_err(devvfs_algos::LearnerError::from)?;
    let budget = args.steps.unwrap_or(run.total_timesteps);
    let per_update = (run.num_envs * ppo.rollout_length) as u64;
    let updates = budget / per_update;
    if updates == 0 {
        return Err(TrainError::TooFewSteps { steps: budget, per_update, num_envs: run.num_envs, rollout_length: ppo.rollout_length });
    }
    // Whole rollouts only; the trainer's own schedule (learning-rate annealing) sees the same total.
    run.total_timesteps = updates * per_update;

    std::fs::create_dir_all(&args.out).map_err(io_err(&args.out))?;
    let env_id = args.env.clone();
    let make = move || -> Result<Box<dyn Env>, EnvError> { registry::make(&env_id) };
    // Fail early, with the environment's own error, if it cannot be built.
    drop(make()?);

    println!("devvfs-train-ppo: {} preset {preset} seed {} for {} steps ({updates} updates of {per_update}: {} envs x {})", args.env, args.seed, run.total_timesteps, run.num_envs, ppo.rollout_length);
    println!("ppo: {}", serde_json::to_string(&ppo).map_err(|source| TrainError::Json { flag: "ppo-json", source })?);
    println!("run: {}", serde_json::to_string(&run).map_err(|source| TrainError::Json { flag: "run-json", source })?);

    let csv_path = args.out.join("curve.csv");
    let mut csv = std::io::BufWriter::new(std::fs::File::create(&csv_path).map_err(io_err(&csv_path))?);
    writeln!(csv, "steps,wall_s,mean_return,update,episodes,approx_kl,entropy,explained_variance,clip_fraction").map_err(io_err(&csv_path))?;
    let ck_dir = args.out.join("checkpoint");

    let t0 = Instant::now();
    let mut trainer = Trainer::new(make.clone(), ppo.clone(), run.clone())?;
    let (mut last_print, mut last_print_steps, mut last_ck) = (0.0f64, 0u64, 0.0f64);
    while trainer.collector.steps() + per_update <= run.total_timesteps {
        let p = trainer.step()?;
        let wall = t0.elapsed().as_secs_f64();
        writeln!(
            csv,
            "{},{:.3},{},{},{},{:.6},{:.4},{:.4},{:.4}",
            p.steps,
            wall,
            p.mean_return.map_or(String::new(), |m| format!("{m:.3}")),
            p.update,
            p.episodes,
            p.stats.approx_kl,
            p.stats.entropy,
            p.stats.explained_variance,
            p.stats.clip_fraction
        )
        .map_err(io_err(&csv_path))?;
        let last = trainer.collector.steps() + per_update > run.total_timesteps;
        if wall - last_print >= args.report_every_s || last {
            csv.flush().map_err(io_err(&csv_path))?;
            let rate = (p.steps - last_print_steps) as f64 / (wall - last_print).max(1e-9);
            println!(
                "steps {:>9}/{} | {:>6.0} steps/s | mean return (last 100 episodes) {:>7} | episodes {:>6} | elapsed {:>7.1}s | kl {:.4} ent {:.3} ev {:.2}",
                p.steps,
                run.total_timesteps,
                rate,
                fmt_opt(p.mean_return),
                p.episodes,
                wall,
                p.stats.approx_kl,
                p.stats.entropy,
                p.stats.explained_variance
            );
            last_print = wall;
            last_print_steps = p.steps;
        }
        if wall - last_ck >= args.checkpoint_every_s && !last {
            trainer.checkpoint()?.save(&ck_dir)?;
            last_ck = wall;
        }
    }
    csv.flush().map_err(io_err(&csv_path))?;
    let train_s = t0.elapsed().as_secs_f64();
    trainer.checkpoint()?.save(&ck_dir)?;
    let train_mean = trainer.collector.mean_recent_return();
    println!("trained {} steps in {train_s:.1}s ({:.0} steps/s); mean return of the last 100 training episodes {}", trainer.collector.steps(), trainer.collector.steps() as f64 / train_s, fmt_opt(train_mean));
    println!("checkpoint: {}", ck_dir.display());

    let t1 = Instant::now();
    let returns = if args.eval_episodes > 0 { evaluate(&trainer.ppo.policy(), trainer.collector.obs_norm(), make, args.eval_episodes, args.eval_seed)? } else { vec![] };
    let (m, s) = mean_std(&returns);
    let eval_s = t1.elapsed().as_secs_f64();
    if !returns.is_empty() {
        println!(
            "evaluation: {} deterministic episodes (seeds {}..{}): mean return {m:.1} +- {s:.1} (min {:.1}, max {:.1}) in {eval_s:.1}s",
            returns.len(),
            args.eval_seed,
            args.eval_seed + returns.len() as u64 - 1,
            returns.iter().cloned().fold(f64::INFINITY, f64::min),
            returns.iter().cloned().fold(f64::NEG_INFINITY, f64::max)
        );
    }
    let summary = serde_json::json!({
        "command": argv,
        "env": args.env,
        "preset": preset,
        "seed": args.seed,
        "steps": trainer.collector.steps(),
        "updates": trainer.ppo.state().updates,
        "episodes": trainer.collector.episodes(),
        "train_wall_s": train_s,
        "train_mean_return_last_100": train_mean,
        "eval_episodes": returns.len(),
        "eval_seed": args.eval_seed,
        "eval_returns": returns,
        "eval_mean": if returns.is_empty() { None } else { Some(m) },
        "eval_std": if returns.is_empty() { None } else { Some(s) },
        "eval_wall_s": eval_s,
        "ppo": ppo,
        "run": run,
    });
    let path = args.out.join("summary.json");
    std::fs::write(&path, serde_json::to_vec_pretty(&summary).map_err(|source| TrainError::Json { flag: "out", source })?).map_err(io_err(&path))?;
    println!("summary: {}", path.display());
    Ok(())
}

fn main() -> ExitCode {
    let argv: Vec<String> = std::env::args().collect();
    let rest = &argv[1..];
    if rest.iter().any(|a| a == "-h" || a == "--help") {
        println!("{USAGE}");
        return ExitCode::SUCCESS;
    }
    let args = match parse_args(rest) {
        Ok(a) => a,
        Err(e) => {
            eprintln!("devvfs-train-ppo: {e}\n{USAGE}");
            return ExitCode::from(2);
        }
    };
    match run(args, &argv) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("devvfs-train-ppo: {e}");
            ExitCode::FAILURE
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn argv(s: &str) -> Vec<String> {
        s.split_whitespace().map(String::from).collect()
    }

    #[test]
    fn parses_and_refuses_clearly() {
        let a = parse_args(&argv("--env LunarLander-v3 --steps 1_000_000 --seed 3 --out /tmp/x --eval-episodes=5")).unwrap();
        assert_eq!((a.steps, a.seed, a.eval_episodes), (Some(1_000_000), 3, 5));
        let e = |s: &str| parse_args(&argv(s)).unwrap_err().to_string();
        assert!(e("--steps 10 --out x").contains("--env"));
        assert!(e("--env LunarLander-v3").contains("--out"));
        assert!(e("--env Lunar --out x").contains("unknown environment"));
        assert!(e("--env LunarLander-v3 --out x --steps ten").contains("--steps"));
        assert!(e("--env LunarLander-v3 --out x --steps").contains("needs a value"));
        assert!(e("--env LunarLander-v3 --out x --speed 3").contains("unknown argument"));
        assert!(e("--env LunarLander-v3 --out x --seed 1 --seed 2").contains("twice"));
    }
}
