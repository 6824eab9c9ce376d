//! `actor`: joins a learner's run over gRPC and streams rollouts until the run ends.
//!
//! ```text
//! actor --learner URL [--name NAME] [--give-up-after-s S] [--max-backoff-s S]
//! ```
//!
//! Exit status: 0 when the learner ended the run, 1 on an error (learner unreachable for
//! `--give-up-after-s`, default 120; refused), 2 on a bad command line. SIGTERM simply ends the
//! process: the learner drops the actor after its timeout.
//!
//! Credentials (devvfs_transport::auth), when the learner asks for them: `--token-file F` (or
//! the environment variable DEVVFS_TOKEN), or mutual TLS with an `https://` URL: `--tls-ca F`
//! (the CA of the learner's certificate) `--tls-cert F --tls-key F` (the actor's, PEM)
//! `[--tls-domain NAME]` (the name in the learner's certificate; default the URL's host).
//! Refused credentials end the actor (exit 1).
//!
//! `--transport auto|grpc|shm` (default auto): with auto, an actor on the learner's host (same
//! boot id, the learner serving iceoryx2) moves weights and rollouts through shared memory and
//! keeps only register/heartbeats on gRPC; elsewhere it uses gRPC. `shm` insists (refused
//! otherwise), `grpc` never uses shared memory.

use std::process::ExitCode;
use std::sync::atomic::AtomicBool;
use std::time::Duration;

use anyhow::{bail, Context};
use devvfs_actor::{run_actor, ActorOptions};
use devvfs_transport::{ClientAuth, ClientTls, GrpcCarrier, ShmCarrier, ShmMode, Token};

/// Takes `--transport auto|grpc|shm` out of `args`: `None` for gRPC only.
fn take_transport(args: &mut Vec<String>) -> anyhow::Result<Option<ShmMode>> {
    let Some(i) = args.iter().position(|a| a == "--transport") else { return Ok(Some(ShmMode::Auto)) };
    let v = args.get(i + 1).cloned().context("--transport needs a value (auto, grpc or shm)")?;
    args.drain(i..i + 2);
    match v.as_str() {
        "auto" => Ok(Some(ShmMode::Auto)),
        "shm" => Ok(Some(ShmMode::Require)),
        "grpc" => Ok(None),
        other => bail!("--transport {other:?}: expected auto, grpc or shm"),
    }
}

const USAGE: &str = "usage: actor --learner URL [--name NAME] [--give-up-after-s S] [--max-backoff-s S]
             [--token-file F | --tls-ca F --tls-cert F --tls-key F [--tls-domain NAME]]
             [--transport auto|grpc|shm]";

/// Takes the credential flags out of `args`.
fn take_auth(args: &mut Vec<String>) -> anyhow::Result<ClientAuth> {
    let mut rest = Vec::new();
    let (mut token, mut ca, mut cert, mut key, mut domain) = (None, None, None, None, None);
    let mut it = std::mem::take(args).into_iter();
    while let Some(a) = it.next() {
        let slot = match a.as_str() {
            "--token-file" => &mut token,
            "--tls-ca" => &mut ca,
            "--tls-cert" => &mut cert,
            "--tls-key" => &mut key,
            "--tls-domain" => &mut domain,
            _ => {
                rest.push(a);
                continue;
            }
        };
        *slot = Some(it.next().with_context(|| format!("{a} needs a value"))?);
    }
    *args = rest;
    Ok(match (ca, cert, key) {
        (None, None, None) => {
            if domain.is_some() {
                bail!("--tls-domain needs --tls-ca, --tls-cert and --tls-key");
            }
            match Token::from_file_or_env(token.as_deref().map(std::path::Path::new))? {
                Some(t) => ClientAuth::Token(t),
                None => ClientAuth::None,
            }
        }
        (Some(ca), Some(cert), Some(key)) if token.is_none() => {
            let mut t = ClientTls::from_files(ca.as_ref(), cert.as_ref(), key.as_ref())?;
            t.domain = domain;
            ClientAuth::MutualTls(t)
        }
        (Some(_), Some(_), Some(_)) => bail!("choose one of --token-file and mutual TLS (--tls-ca, --tls-cert, --tls-key)"),
        _ => bail!("--tls-ca, --tls-cert and --tls-key go together"),
    })
}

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
    use std::io::IsTerminal;
    tracing_subscriber::fmt()
        .with_env_filter(tracing_subscriber::EnvFilter::try_from_default_env().unwrap_or_else(|_| "info".into()))
        .with_writer(std::io::stderr)
        .with_ansi(std::io::stderr().is_terminal())
        .init();
    let mut args: Vec<String> = std::env::args().skip(1).collect();
    if args.iter().any(|a| a == "--help" || a == "-h") {
        println!("{USAGE}");
        return ExitCode::SUCCESS;
    }
    let auth = match take_auth(&mut args) {
        Ok(a) => a,
        Err(e) => {
            eprintln!("actor: {e:#}\n{USAGE}");
            return ExitCode::from(2);
        }
    };
    let transport = match take_transport(&mut args) {
        Ok(t) => t,
        Err(e) => {
            eprintln!("actor: {e:#}\n{USAGE}");
            return ExitCode::from(2);
        }
    };
    let (url, opts) = match parse(&args) {
        Ok(x) => x,
        Err(e) => {
            eprintln!("actor: {e:#}\n{USAGE}");
            return ExitCode::from(2);
        }
    };
    let run = || -> anyhow::Result<()> {
        let carrier = GrpcCarrier::with_auth(&url, &auth)?;
        let stop = AtomicBool::new(false);
        let s = match transport {
            None => run_actor(&mut { carrier }, &opts, &stop),
            Some(mode) => run_actor(&mut ShmCarrier::new(carrier, mode), &opts, &stop),
        }
        .with_context(|| format!("actor for learner {url}"))?;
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
