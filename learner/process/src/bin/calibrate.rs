//! `devvfs-calibrate`: the hand-off calibration of a trained Humanoid postural skill
//! (`devvfs_learner::calibrate`): runs it for T_option steps from its task's start
//! distribution and writes the next skill's start-noise `ranges` as a kwargs file.
//!
//! ```text
//! devvfs-calibrate --checkpoint DIR --env Humanoid-CrawlToKneel-v0 --next Humanoid-KneelToLunge-v0
//!                  --out handoff.json [--episodes 20] [--t-option 150] [--seed 0] [--margin 0.25]
//!                  [--env-json KWARGS] [--stochastic]
//! devvfs-train-ppo --env Humanoid-KneelToLunge-v0 --env-json "$(cat handoff.json)" ...
//! ```
//!
//! Writes `OUT` (`{"ranges": {...}}`) and `OUT`'s stem + `.calibration.json` (per coordinate:
//! percentiles, mean, sd, the range; episodes that fell before T_option).

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use clap::Parser;
use devvfs_learner::calibrate::{self, CalibrateOptions, DEFAULT_EPISODES, DEFAULT_MARGIN, T_OPTION};
use devvfs_learner::cli::{count, env_kwargs, positive_count};

/// Runs a trained postural skill for T_option steps over N seeded episodes and writes the next
/// skill's start-noise ranges (the 5th-95th percentile of the handed-over offsets, widened by
/// --margin, containing the posture) as a kwargs JSON file.
#[derive(Parser)]
#[command(name = "devvfs-calibrate", version)]
struct Cli {
    /// The trained skill's checkpoint directory (model.safetensors + meta.json)
    #[arg(long, value_name = "DIR")]
    checkpoint: PathBuf,
    /// The skill's task (a Humanoid postural task id)
    #[arg(long, value_name = "ID")]
    env: String,
    /// The skill's task kwargs (its start distribution), as a JSON object
    #[arg(long = "env-json", value_name = "JSON")]
    env_json: Option<String>,
    /// The next skill's task, whose start posture the offsets are measured from
    #[arg(long, value_name = "ID")]
    next: String,
    /// The kwargs file to write
    #[arg(long, value_name = "FILE")]
    out: PathBuf,
    /// Episodes to run (seeds SEED, SEED+1, ...)
    #[arg(long, value_name = "N", default_value_t = DEFAULT_EPISODES as u64, value_parser = positive_count)]
    episodes: u64,
    /// Steps the skill runs before it hands over
    #[arg(long = "t-option", value_name = "T", default_value_t = T_OPTION as u64, value_parser = positive_count)]
    t_option: u64,
    #[arg(long, value_name = "S", default_value_t = 0, value_parser = count)]
    seed: u64,
    /// Each side of the percentile band grows by this fraction of its width
    #[arg(long, value_name = "F", default_value_t = DEFAULT_MARGIN)]
    margin: f64,
    /// Sample actions instead of taking the policy's mean
    #[arg(long)]
    stochastic: bool,
}

/// The calibration to run and the kwargs file to write.
fn check(c: Cli) -> anyhow::Result<(CalibrateOptions, PathBuf)> {
    let env_kwargs = env_kwargs(c.env_json.as_deref(), "--env-json")?;
    let small = |n: u64, what: &str| u32::try_from(n).with_context(|| format!("--{what} {n} is too large"));
    let options = CalibrateOptions {
        checkpoint: c.checkpoint,
        env_id: c.env,
        env_kwargs,
        next_env_id: c.next,
        episodes: small(c.episodes, "episodes")?,
        t_option: small(c.t_option, "t-option")?,
        seed: c.seed,
        margin: c.margin,
        stochastic: c.stochastic,
    };
    Ok((options, c.out))
}

fn run((o, out): (CalibrateOptions, PathBuf)) -> anyhow::Result<()> {
    let c = calibrate::calibrate(&o)?;
    let details = calibrate::write(&c, &out)?;
    println!(
        "calibrated {} -> {}: {} of {} episodes handed over at step {} ({} fell first); ranges {}, details {}",
        c.env_id,
        c.next_env_id,
        c.episodes - c.ended_early,
        c.episodes,
        c.t_option,
        c.ended_early,
        out.display(),
        details.display()
    );
    Ok(())
}

fn main() -> ExitCode {
    devvfs_transport::cli::run_main(check, run)
}
