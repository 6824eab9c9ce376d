//! `devvfs-train-ppo`: trains PPO on one Gymnasium environment with the in-process runner
//! ([`Trainer`]), for the proofs outside CI (`scripts/results/ppo_standard.sh`,
//! docs/RESULTS.md).
//!
//! Flags: [`Cli`] (`devvfs-train-ppo --help`).
//!
//! - Trains whole rollouts (`num_envs x rollout_length` steps each) while the next one still
//!   fits in `--steps` (default: the preset's budget), so the step count never exceeds it.
//! - Prints a progress line (steps, steps/s, mean return of the last 100 training episodes,
//!   elapsed) at most every `--report-every-s` seconds and after the last update.
//! - Writes into DIR: `metrics/` (every update's metrics, `metrics.csv` and a TensorBoard
//!   events file; names in docs/spec.md), `checkpoint/` (weights, Adam state, normalisers and collector state; every
//!   `--checkpoint-every-s` seconds and at the end), and `summary.json` (settings, steps, wall
//!   time, evaluation returns).
//! - Ends with `K` deterministic (mean-action) evaluation episodes on fresh environments seeded
//!   `--eval-seed, --eval-seed + 1, ...`, observations normalised with the frozen training
//!   statistics, and prints their mean and (population) standard deviation.

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

use clap::Parser;
use devvfs_envs::cli::EnvArg;
use devvfs_learner::cli::{env_kwargs, positive_count, positive_seconds, run_main, OutArg, PpoOverrides, SeedArg};
use devvfs_envs::{registry, Env, EnvError};
use devvfs_algos::presets;
use devvfs_algos::runner::{evaluate, Trainer};
use devvfs_sampling::RunConfig;
use devvfs_algos::{with_overrides, LearnerError, PpoConfig};

/// Trains PPO on one environment with the in-process runner: metrics/, checkpoint/ and
/// summary.json in DIR, then deterministic evaluation episodes.
#[derive(Parser)]
#[command(name = "devvfs-train-ppo", version)]
struct Cli {
    #[command(flatten)]
    env: EnvArg,
    /// The PPO preset: zoo (CartPole-v1, Pendulum-v1, LunarLander-v3, BipedalWalker-v3), thesis (LunarLander-v3, BipedalWalker-v3), or a thesis table id (C.1, C.4, D.1, D.4, E.1, E.4; one env, budget from --steps); default: the environment's first runner preset, else its EnvSpec's skill table
    #[arg(long, value_name = "NAME")]
    preset: Option<String>,
    /// Environment steps to train for, in whole rollouts of num_envs x rollout_length (default: the preset's total_timesteps)
    #[arg(long, value_name = "N", value_parser = positive_count)]
    steps: Option<u64>,
    #[command(flatten)]
    seed: SeedArg,
    #[command(flatten)]
    out: OutArg,
    /// Deterministic (mean-action) evaluation episodes after training
    #[arg(long, value_name = "K", default_value_t = 10)]
    eval_episodes: usize,
    /// Seed of the first evaluation episode's fresh environment (the next ones: +1, +2, ...)
    #[arg(long, value_name = "S", default_value_t = 1_000_000)]
    eval_seed: u64,
    /// Seconds between progress lines (and one after the last update)
    #[arg(long = "report-every-s", value_name = "SECONDS", default_value_t = 5.0, value_parser = positive_seconds)]
    report_every_s: f64,
    /// Seconds between checkpoints (and one at the end)
    #[arg(long = "checkpoint-every-s", value_name = "SECONDS", default_value_t = 600.0, value_parser = positive_seconds)]
    checkpoint_every_s: f64,
    #[command(flatten)]
    overrides: PpoOverrides,
    /// The environment's keyword arguments (gym.make kwargs; the task's reward weights, start noise, geometry), as a JSON object checked by its EnvSpec, e.g. '{"vx_penalty": 0.1}'
    #[arg(long = "env-json", value_name = "JSON")]
    env_json: Option<String>,
    /// The evaluation environment's keyword arguments, if they differ from training's (e.g. a skill trained from a wider start distribution, evaluated from the thesis's start: '{"start_lift": 0}')
    #[arg(long = "eval-env-json", value_name = "JSON")]
    eval_env_json: Option<String>,
    /// Continue from DIR/checkpoint where it exists (its learner, normaliser and collector state, exactly where it stopped; the metrics from there on), else start fresh: a long run stopped at any time picks up with the same command plus --resume. --steps may extend the budget.
    #[arg(long)]
    resume: bool,
}

/// Why a run failed.
#[derive(Debug, thiserror::Error)]
enum TrainError {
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
    env_json: Option<String>,
    eval_env_json: Option<String>,
    resume: bool,
}

impl From<Cli> for Args {
    fn from(c: Cli) -> Args {
        Args {
            env: c.env.env,
            preset: c.preset,
            steps: c.steps,
            seed: c.seed.seed,
            out: c.out.out,
            eval_episodes: c.eval_episodes,
            eval_seed: c.eval_seed,
            report_every_s: c.report_every_s,
            checkpoint_every_s: c.checkpoint_every_s,
            ppo_json: c.overrides.ppo_json,
            run_json: c.overrides.run.run_json,
            env_json: c.env_json,
            eval_env_json: c.eval_env_json,
            resume: c.resume,
        }
    }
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
        None => presets::default_ppo(&args.env).to_string(),
    };
    let (ppo, run) = presets::ppo_with_run(&args.env, &preset, args.seed)?;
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
    let kwargs = serde_json::Value::Object(env_kwargs(args.env_json.as_deref(), "--env-json")?);
    let eval_kwargs = match args.eval_env_json.as_deref() {
        Some(text) => serde_json::Value::Object(env_kwargs(Some(text), "--eval-env-json")?),
        None => kwargs.clone(),
    };
    let make = move || -> Result<Box<dyn Env>, EnvError> { registry::make_with(&env_id, &kwargs) };
    let eval_env_id = args.env.clone();
    let make_eval = move || -> Result<Box<dyn Env>, EnvError> { registry::make_with(&eval_env_id, &eval_kwargs) };
    // Fail early, with the environment's own error, if it cannot be built.
    drop(make()?);
    drop(make_eval()?);

    println!("devvfs-train-ppo: {} preset {preset} seed {} for {} steps ({updates} updates of {per_update}: {} envs x {})", args.env, args.seed, run.total_timesteps, run.num_envs, ppo.rollout_length);
    println!("ppo: {}", serde_json::to_string(&ppo).map_err(|source| TrainError::Json { flag: "ppo-json", source })?);
    println!("run: {}", serde_json::to_string(&run).map_err(|source| TrainError::Json { flag: "run-json", source })?);

    let ck_dir = args.out.join("checkpoint");

    let t0 = Instant::now();
    let mut trainer = if args.resume && ck_dir.join("meta.json").is_file() {
        let ck = devvfs_nets::Checkpoint::load(&ck_dir)?;
        let mut t = Trainer::resume(make.clone(), &ck)?;
        t.run.total_timesteps = run.total_timesteps;
        println!("resumed from {} at step {} (update {})", ck_dir.display(), t.collector.steps(), t.ppo.state().updates);
        t
    } else {
        Trainer::new(make.clone(), ppo.clone(), run.clone())?
    };
    trainer.record_metrics(&args.out)?;
    let (mut last_print, mut last_print_steps, mut last_ck) = (0.0f64, trainer.collector.steps(), 0.0f64);
    while trainer.collector.steps() + per_update <= run.total_timesteps {
        let p = trainer.step()?;
        let wall = t0.elapsed().as_secs_f64();
        let last = trainer.collector.steps() + per_update > run.total_timesteps;
        if wall - last_print >= args.report_every_s || last {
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
    let train_s = t0.elapsed().as_secs_f64();
    trainer.checkpoint()?.save(&ck_dir)?;
    let train_mean = trainer.collector.mean_recent_return();
    println!("trained {} steps in {train_s:.1}s ({:.0} steps/s); mean return of the last 100 training episodes {}", trainer.collector.steps(), trainer.collector.steps() as f64 / train_s, fmt_opt(train_mean));
    println!("checkpoint: {}", ck_dir.display());

    let t1 = Instant::now();
    let episodes = if args.eval_episodes > 0 { evaluate(&trainer.ppo.policy(), trainer.collector.obs_norm(), make_eval, args.eval_episodes, args.eval_seed)? } else { vec![] };
    let returns: Vec<f64> = episodes.iter().map(|e| e.total_reward).collect();
    let (m, s) = mean_std(&returns);
    let eval_s = t1.elapsed().as_secs_f64();
    // The task's own success rule (its EnvSpec's), where it has one.
    let successes: Option<Vec<bool>> = registry::spec(&args.env)
        .ok()
        .and_then(|spec| spec.success)
        .map(|rule| episodes.iter().map(|e| rule.judge(&e.end) == Some(true)).collect());
    if !returns.is_empty() {
        let success = successes.as_ref().map_or(String::new(), |ok| format!("; success {}/{}", ok.iter().filter(|&&s| s).count(), ok.len()));
        println!(
            "evaluation: {} deterministic episodes (seeds {}..{}): mean return {m:.1} +- {s:.1} (min {:.1}, max {:.1}){success} in {eval_s:.1}s",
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
        "eval_lengths": episodes.iter().map(|e| e.length).collect::<Vec<_>>(),
        "eval_success": successes,
        "eval_env_json": args.eval_env_json,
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
    run_main(|c: Cli| Ok::<_, TrainError>(Args::from(c)), |a| run(a, &std::env::args().collect::<Vec<_>>()))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(s: &str) -> Result<Args, clap::Error> {
        Cli::try_parse_from(std::iter::once("devvfs-train-ppo").chain(s.split_whitespace())).map(Args::from)
    }

    #[test]
    fn parses_and_refuses_clearly() {
        use clap::CommandFactory;
        Cli::command().debug_assert();
        let a = parse("--env LunarLander-v3 --steps 1_000_000 --seed 3 --out /tmp/x --eval-episodes=5").unwrap();
        assert_eq!((a.steps, a.seed, a.eval_episodes), (Some(1_000_000), 3, 5));
        let e = |s: &str| parse(s).err().expect(s).to_string();
        assert!(e("--steps 10 --out x").contains("--env"));
        assert!(e("--env LunarLander-v3").contains("--out"));
        assert!(e("--env Lunar --out x").contains("LunarLander-v3"), "names the known environments");
        assert!(e("--env LunarLander-v3 --out x --steps ten").contains("--steps"));
        assert!(e("--env LunarLander-v3 --out x --steps 0").contains("--steps"));
        assert!(e("--env LunarLander-v3 --out x --steps").contains("--steps"));
        assert!(e("--env LunarLander-v3 --out x --speed 3").contains("--speed"));
        assert!(e("--env LunarLander-v3 --out x --seed 1 --seed 2").contains("--seed"));
    }
}
