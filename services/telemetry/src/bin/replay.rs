//! `devvfs-replay`: records an evaluation episode of a PPO checkpoint to MCAP, or replays a
//! recording (re-simulates, checks, draws a filmstrip, plots and, with ffmpeg, a video).
//!
//! ```text
//! devvfs-replay record --checkpoint DIR --env ID [--seed N] [--max-steps N] --out FILE.mcap
//! devvfs-replay replay FILE.mcap [--out DIR] [--frames N] [--tolerance X] [--no-video]
//! ```
//!
//! `replay` prints the report as JSON and exits 0 when the replay matches, 1 when it does not,
//! 2 on an error.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Args, Parser, Subcommand};
use devvfs_envs::cli::EnvArg;
use devvfs_telemetry::cli::ReplayArgs;
use devvfs_telemetry::record::{record_episode, RecordEpisode};
use devvfs_telemetry::replay::replay;

/// Records an evaluation episode of a PPO checkpoint to MCAP, or replays a recording. Exit
/// status: 0 done (replay: it matches), 1 the replay does not match, 2 an error.
#[derive(Parser)]
#[command(name = "devvfs-replay", version)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Records one deterministic evaluation episode of a PPO checkpoint; prints its summary as JSON
    Record(RecordArgs),
    /// Re-simulates a recording, checks it matches, draws its filmstrip and plots; prints the report as JSON
    Replay(ReplayArgs),
}

#[derive(Args)]
struct RecordArgs {
    /// A PPO checkpoint directory (model.safetensors + meta.json)
    #[arg(long, value_name = "DIR")]
    checkpoint: PathBuf,
    #[command(flatten)]
    env: EnvArg,
    /// Seed of the episode's reset
    #[arg(long, value_name = "N", default_value_t = 0)]
    seed: u64,
    /// Stop after this many steps (default: the environment's time limit only)
    #[arg(long, value_name = "N")]
    max_steps: Option<u64>,
    /// The recording to write
    #[arg(long, value_name = "FILE.mcap")]
    out: PathBuf,
}

/// Whether the replay matched (a recording always "matches").
fn run(command: Command) -> Result<bool, String> {
    match command {
        Command::Record(a) => {
            let opts = RecordEpisode { checkpoint: a.checkpoint, env_id: a.env.env, seed: a.seed, out: a.out, max_steps: a.max_steps, goal: None };
            let s = record_episode(&opts).map_err(|e| e.to_string())?;
            println!("{}", serde_json::to_string_pretty(&s).map_err(|e| e.to_string())?);
            Ok(true)
        }
        Command::Replay(a) => {
            let report = replay(&a.file, &a.out_dir(), a.options()).map_err(|e| e.to_string())?;
            println!("{}", serde_json::to_string_pretty(&report).map_err(|e| e.to_string())?);
            Ok(report.matches)
        }
    }
}

fn main() -> ExitCode {
    match run(Cli::parse().command) {
        Ok(true) => ExitCode::SUCCESS,
        Ok(false) => ExitCode::from(1),
        Err(e) => {
            eprintln!("devvfs-replay: {e}");
            ExitCode::from(2)
        }
    }
}
