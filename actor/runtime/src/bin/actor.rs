//! `actor`: joins a learner's run over gRPC and streams rollouts until the run ends.
//!
//! ```text
//! actor --learner URL [--name NAME] [--give-up-after-s S] [--max-backoff-s S]
//! ```
//!
//! Exit status: 0 when the learner ended the run, 1 on an error (learner unreachable for
//! `--give-up-after-s`, default 120; refused), 2 on a bad command line. SIGTERM simply ends the
//! process: the learner drops the actor after its timeout.

use std::process::ExitCode;
use std::sync::atomic::AtomicBool;
use std::time::Duration;

use anyhow::{bail, Context};
use devvfs_actor_runtime::{run_actor, ActorOptions};
use devvfs_transport::GrpcCarrier;

const USAGE: &str = "usage: actor --learner URL [--name NAME] [--give-up-after-s S] [--max-backoff-s S]";

fn parse(args: &[String]) -> anyhow::Result<(String, ActorOptions)> {
    let mut url = None;
    let mut o = ActorOptions::default();
    let mut it = args.iter();
    while let Some(a) = it.next() {
        let mut value = || it.next().with_context(|| format!("{a} needs a value"));
        let secs = |v: &String| -> anyhow::Result<Duration> {
            let s: f64 = v.parse().with_context(|| format!("{a}: {v:?} is not a number of seconds"))?;
            if !(s.is_finite() && s > 0.0 && s < 1e7) {
                bail!("{a}: {v:?} is not a positive number of seconds");
            }
            Ok(Duration::from_secs_f64(s))
        };
        match a.as_str() {
            "--learner" => url = Some(value()?.clone()),
            "--name" => o.name = value()?.clone(),
            "--give-up-after-s" => o.give_up_after = secs(value()?)?,
            "--max-backoff-s" => o.max_backoff = secs(value()?)?,
            other => bail!("unknown argument {other:?}"),
        }
    }
    Ok((url.context("missing --learner URL (e.g. http://127.0.0.1:50051)")?, o))
}

fn main() -> ExitCode {
    tracing_subscriber::fmt().with_env_filter(tracing_subscriber::EnvFilter::try_from_default_env().unwrap_or_else(|_| "info".into())).with_writer(std::io::stderr).init();
    let args: Vec<String> = std::env::args().skip(1).collect();
    if args.iter().any(|a| a == "--help" || a == "-h") {
        println!("{USAGE}");
        return ExitCode::SUCCESS;
    }
    let (url, opts) = match parse(&args) {
        Ok(x) => x,
        Err(e) => {
            eprintln!("actor: {e:#}\n{USAGE}");
            return ExitCode::from(2);
        }
    };
    let run = || -> anyhow::Result<()> {
        let mut carrier = GrpcCarrier::new(&url)?;
        let stop = AtomicBool::new(false);
        let s = run_actor(&mut carrier, &opts, &stop).with_context(|| format!("actor for learner {url}"))?;
        tracing::info!(delivered = s.delivered, stale = s.stale, registrations = s.registrations, finished = s.finished, "actor done");
        Ok(())
    };
    match run() {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("actor: {e:#}");
            ExitCode::FAILURE
        }
    }
}
