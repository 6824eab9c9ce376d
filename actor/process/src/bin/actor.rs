//! `actor`: joins a learner's run over gRPC and streams rollouts until the run ends. Its flags
//! (the learner, retries, credentials of devvfs_transport::auth, the shared-memory data path)
//! and exit statuses are documented once, on [`Cli`] (`actor --help`). SIGTERM simply ends the
//! process: the learner drops the actor after its timeout.

use std::process::ExitCode;
use std::sync::atomic::AtomicBool;
use std::time::Duration;

use anyhow::Context;
use clap::{Parser, ValueEnum};
use devvfs_actor::{run_actor, ActorOptions};
use devvfs_transport::cli::{positive_seconds, run_main, ClientAuthArgs};
use devvfs_transport::{ClientAuth, GrpcCarrier, ShmCarrier, ShmMode};

/// Joins a learner's run over gRPC and streams rollouts (or transitions) until the run ends.
/// Exit status: 0 the learner ended the run, 1 an error (learner unreachable for
/// --give-up-after-s, refused credentials), 2 a bad command line.
#[derive(Parser)]
#[command(name = "actor", version)]
struct Cli {
    /// The learner's URL (http://HOST:PORT; https:// for mutual TLS), e.g. http://127.0.0.1:50051
    #[arg(long, value_name = "URL")]
    learner: String,
    /// Name in the learner's logs (default: actor-PID)
    #[arg(long, value_name = "NAME")]
    name: Option<String>,
    /// Give up (exit 1) after failing to reach the learner for this long without a break
    #[arg(long = "give-up-after-s", value_name = "S", default_value_t = 120.0, value_parser = positive_seconds, allow_negative_numbers = true)]
    give_up_after_s: f64,
    /// Longest retry delay (retries start at 0.1 s and double)
    #[arg(long = "max-backoff-s", value_name = "S", default_value_t = 5.0, value_parser = positive_seconds, allow_negative_numbers = true)]
    max_backoff_s: f64,
    /// The data path: auto moves weights and rollouts through iceoryx2 shared memory when on the learner's host (same boot id, the learner serving it), else gRPC; shm insists (refused otherwise); grpc never uses shared memory
    #[arg(long, value_enum, default_value_t = Transport::Auto)]
    transport: Transport,
    /// Cache of the files the learner serves (a selector's skill checkpoints), as DIR/<sha256>/<file>, verified by SHA-256 and reused across runs (default: $XDG_CACHE_HOME/devvfs, else $HOME/.cache/devvfs, else /tmp/devvfs-cache)
    #[arg(long = "cache-dir", value_name = "DIR")]
    cache_dir: Option<std::path::PathBuf>,
    #[command(flatten)]
    auth: ClientAuthArgs,
}

#[derive(Clone, Copy, Debug, PartialEq, ValueEnum)]
enum Transport {
    Auto,
    Grpc,
    Shm,
}

/// What an actor runs: the learner, its credentials, its data path (`None`: gRPC only).
struct Plan {
    url: String,
    auth: ClientAuth,
    shm: Option<ShmMode>,
    opts: ActorOptions,
}

/// Reads the credentials (unreadable or bad ones are a bad command line).
fn check(cli: Cli) -> anyhow::Result<Plan> {
    let mut opts = ActorOptions { give_up_after: Duration::from_secs_f64(cli.give_up_after_s), max_backoff: Duration::from_secs_f64(cli.max_backoff_s), ..ActorOptions::default() };
    if let Some(name) = cli.name {
        opts.name = name;
    }
    if let Some(dir) = cli.cache_dir {
        opts.cache_dir = dir;
    }
    let shm = match cli.transport {
        Transport::Auto => Some(ShmMode::Auto),
        Transport::Shm => Some(ShmMode::Require),
        Transport::Grpc => None,
    };
    Ok(Plan { url: cli.learner, auth: cli.auth.config()?, shm, opts })
}

fn run(p: Plan) -> anyhow::Result<()> {
    let carrier = GrpcCarrier::with_auth(&p.url, &p.auth)?;
    let stop = AtomicBool::new(false);
    let s = match p.shm {
        None => run_actor(&mut { carrier }, &p.opts, &stop),
        Some(mode) => run_actor(&mut ShmCarrier::new(carrier, mode), &p.opts, &stop),
    }
    .with_context(|| format!("actor for learner {}", p.url))?;
    tracing::info!(delivered = s.delivered, stale = s.stale, registrations = s.registrations, finished = s.finished, "actor done");
    Ok(())
}

fn main() -> ExitCode {
    run_main(check, run)
}
