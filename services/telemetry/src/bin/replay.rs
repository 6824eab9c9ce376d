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

use devvfs_telemetry::record::{record_episode, RecordEpisode};
use devvfs_telemetry::replay::{replay, ReplayOptions};

const USAGE: &str = "usage: devvfs-replay record --checkpoint DIR --env ID [--seed N] [--max-steps N] --out FILE.mcap\n       devvfs-replay replay FILE.mcap [--out DIR] [--frames N] [--tolerance X] [--no-video]";

fn value<'a>(it: &mut impl Iterator<Item = &'a String>, flag: &str) -> Result<&'a String, String> {
    it.next().ok_or_else(|| format!("{flag} needs a value"))
}

fn number<T: std::str::FromStr>(s: &str, flag: &str) -> Result<T, String> {
    s.parse().map_err(|_| format!("{flag} {s:?} is not a valid number"))
}

fn run(argv: &[String]) -> Result<bool, String> {
    let Some((cmd, rest)) = argv.split_first() else { return Err("no command".into()) };
    let mut it = rest.iter();
    match cmd.as_str() {
        "record" => {
            let (mut checkpoint, mut env, mut seed, mut max_steps, mut out) = (None, None, 0u64, None, None);
            while let Some(a) = it.next() {
                match a.as_str() {
                    "--checkpoint" => checkpoint = Some(PathBuf::from(value(&mut it, a)?)),
                    "--env" => env = Some(value(&mut it, a)?.clone()),
                    "--seed" => seed = number(value(&mut it, a)?, a)?,
                    "--max-steps" => max_steps = Some(number(value(&mut it, a)?, a)?),
                    "--out" => out = Some(PathBuf::from(value(&mut it, a)?)),
                    other => return Err(format!("unknown option {other:?}")),
                }
            }
            let opts = RecordEpisode {
                checkpoint: checkpoint.ok_or("--checkpoint is required")?,
                env_id: env.ok_or("--env is required")?,
                seed,
                out: out.ok_or("--out is required")?,
                max_steps,
                goal: None,
            };
            let s = record_episode(&opts).map_err(|e| e.to_string())?;
            println!("{}", serde_json::to_string_pretty(&s).map_err(|e| e.to_string())?);
            Ok(true)
        }
        "replay" => {
            let (mut file, mut out, mut opts) = (None, None, ReplayOptions::default());
            while let Some(a) = it.next() {
                match a.as_str() {
                    "--out" => out = Some(PathBuf::from(value(&mut it, a)?)),
                    "--frames" => opts.filmstrip_frames = number(value(&mut it, a)?, a)?,
                    "--tolerance" => opts.tolerance = number(value(&mut it, a)?, a)?,
                    "--no-video" => opts.video = false,
                    s if s.starts_with("--") => return Err(format!("unknown option {s:?}")),
                    s => file = Some(PathBuf::from(s)),
                }
            }
            let file = file.ok_or("give the recording (FILE.mcap)")?;
            let out = out.unwrap_or_else(|| file.with_extension("replay"));
            let report = replay(&file, &out, opts).map_err(|e| e.to_string())?;
            println!("{}", serde_json::to_string_pretty(&report).map_err(|e| e.to_string())?);
            Ok(report.matches)
        }
        other => Err(format!("unknown command {other:?}")),
    }
}

fn main() -> ExitCode {
    let argv: Vec<String> = std::env::args().skip(1).collect();
    match run(&argv) {
        Ok(true) => ExitCode::SUCCESS,
        Ok(false) => ExitCode::from(1),
        Err(e) => {
            eprintln!("devvfs-replay: {e}\n{USAGE}");
            ExitCode::from(2)
        }
    }
}
