//! `learner`: serves a PPO run to actors over gRPC (loopback by default) and trains in
//! synchronous rounds.
//!
//! ```text
//! learner --env ID [--preset NAME] [--seed S] [--steps N] --out DIR [--listen ADDR]
//!         [--checkpoint-every N] [--actor-timeout-s S] [--min-actors K] [--max-actors K]
//!         [--ppo-json JSON] [--run-json JSON]
//! learner --resume --out DIR [--steps N] [--listen ADDR] [...]
//! ```
//!
//! - Writes `DIR/learner.addr` (the bound address, for `actor --learner http://ADDR`), one
//!   JSON line per update to stdout and `DIR/progress.jsonl`, and checkpoints to
//!   `DIR/checkpoints/update-NNNNNNNN/` every `--checkpoint-every` updates (default 10), at the
//!   end of the run, and on SIGTERM / SIGINT (then exits 0).
//! - `--resume` continues from the newest checkpoint in DIR (its env, preset and counters).
//! - `--steps` is the whole run's budget of environment steps, all actors together.

use std::io::Write;
use std::net::SocketAddr;
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use anyhow::{bail, Context};
use devvfs_learner_runtime::{hub_init, load_newest, new_run, run_rounds, save_checkpoint, snapshot, RoundsEnd};
use devvfs_transport::{serve, HubConfig, LearnerHub};

const USAGE: &str = "usage: learner --env ID [--preset NAME] [--seed S] [--steps N] --out DIR [--listen ADDR]
               [--checkpoint-every N] [--actor-timeout-s S] [--min-actors K] [--max-actors K]
               [--ppo-json JSON] [--run-json JSON]
       learner --resume --out DIR [--steps N] [--listen ADDR] [...]";

struct Args {
    env: Option<String>,
    preset: String,
    seed: u64,
    steps: Option<u64>,
    out: PathBuf,
    listen: SocketAddr,
    checkpoint_every: u64,
    actor_timeout: Duration,
    min_actors: usize,
    max_actors: usize,
    resume: bool,
    ppo_json: Option<String>,
    run_json: Option<String>,
}

fn parse(argv: &[String]) -> anyhow::Result<Args> {
    let mut a = Args {
        env: None,
        preset: "zoo".into(),
        seed: 0,
        steps: None,
        out: PathBuf::new(),
        listen: "127.0.0.1:50051".parse()?,
        checkpoint_every: 10,
        actor_timeout: Duration::from_secs(10),
        min_actors: 1,
        max_actors: 64,
        resume: false,
        ppo_json: None,
        run_json: None,
    };
    let mut out = None;
    let mut it = argv.iter();
    while let Some(flag) = it.next() {
        if flag == "--resume" {
            a.resume = true;
            continue;
        }
        let v = it.next().with_context(|| format!("{flag} needs a value"))?;
        let num = |what: &str| -> anyhow::Result<u64> { v.parse().with_context(|| format!("{flag}: {v:?} is not {what}")) };
        match flag.as_str() {
            "--env" => a.env = Some(v.clone()),
            "--preset" => a.preset = v.clone(),
            "--seed" => a.seed = num("an integer")?,
            "--steps" => a.steps = Some(num("a number of steps")?),
            "--out" => out = Some(PathBuf::from(v)),
            "--listen" => a.listen = v.parse().with_context(|| format!("--listen: {v:?} is not HOST:PORT"))?,
            "--checkpoint-every" => a.checkpoint_every = num("a number of updates")?,
            "--actor-timeout-s" => {
                let s: f64 = v.parse().with_context(|| format!("{flag}: {v:?} is not a number"))?;
                if !(s.is_finite() && (0.1..=3600.0).contains(&s)) {
                    bail!("--actor-timeout-s must be in 0.1..=3600");
                }
                a.actor_timeout = Duration::from_secs_f64(s);
            }
            "--min-actors" => a.min_actors = num("a count")?.clamp(1, 4096) as usize,
            "--max-actors" => a.max_actors = num("a count")?.clamp(1, 4096) as usize,
            "--ppo-json" => a.ppo_json = Some(v.clone()),
            "--run-json" => a.run_json = Some(v.clone()),
            other => bail!("unknown argument {other:?}"),
        }
    }
    a.out = out.context("missing --out DIR")?;
    if !a.resume && a.env.is_none() {
        bail!("missing --env ID (or --resume)");
    }
    Ok(a)
}

fn run(a: Args) -> anyhow::Result<()> {
    std::fs::create_dir_all(&a.out).with_context(|| format!("creating {}", a.out.display()))?;
    let (mut ppo, mut state) = if a.resume {
        let (ppo, state, dir) = load_newest(&a.out)?;
        if let Some(env) = &a.env {
            if *env != state.env_id {
                bail!("--env {env} but the checkpoint is of {}", state.env_id);
            }
        }
        tracing::info!(path = %dir.display(), update = ppo.state().updates, steps = state.steps, "resuming");
        (ppo, state)
    } else {
        let env = a.env.as_deref().unwrap_or_default();
        new_run(env, &a.preset, a.seed, a.ppo_json.as_deref(), a.run_json.as_deref())?
    };
    if let Some(s) = a.steps {
        state.run.total_timesteps = s;
    }
    let heartbeat = (a.actor_timeout / 4).clamp(Duration::from_millis(50), Duration::from_secs(2));
    let cfg = HubConfig {
        run_id: state.run_id.clone(),
        env_id: state.env_id.clone(),
        num_envs: state.run.num_envs,
        rollout_length: ppo.config.rollout_length,
        seed: state.run.seed,
        net: ppo.net_config().clone(),
        max_chunk_bytes: 1 << 20,
        heartbeat_interval: heartbeat,
        actor_timeout: a.actor_timeout,
        max_actors: a.max_actors,
        min_actors: a.min_actors,
    };
    let hub = LearnerHub::new(cfg, snapshot(&ppo), hub_init(&ppo, &state));
    let rt = tokio::runtime::Builder::new_multi_thread().worker_threads(2).enable_all().thread_name("devvfs-learner-io").build()?;
    let listener = rt.block_on(tokio::net::TcpListener::bind(a.listen)).with_context(|| format!("binding {}", a.listen))?;
    let addr = listener.local_addr()?;
    let addr_file = a.out.join("learner.addr");
    std::fs::write(addr_file.with_extension("addr.tmp"), addr.to_string()).and_then(|_| std::fs::rename(addr_file.with_extension("addr.tmp"), &addr_file))?;
    tracing::info!(%addr, run = %state.run_id, env = %state.env_id, "learner listening");
    let stop = Arc::new(AtomicBool::new(false));
    let (shutdown_tx, shutdown_rx) = tokio::sync::oneshot::channel::<()>();
    let server = rt.spawn(serve(hub.clone(), listener, async move {
        let _ = shutdown_rx.await;
    }));
    {
        let (stop, hub) = (stop.clone(), hub.clone());
        rt.spawn(async move {
            use tokio::signal::unix::{signal, SignalKind};
            let (Ok(mut term), Ok(mut int)) = (signal(SignalKind::terminate()), signal(SignalKind::interrupt())) else {
                tracing::error!("cannot install signal handlers");
                return;
            };
            tokio::select! { _ = term.recv() => {}, _ = int.recv() => {} }
            tracing::info!("signal received: checkpointing and stopping");
            stop.store(true, Ordering::SeqCst);
            hub.wake();
        });
    }
    let progress_path = a.out.join("progress.jsonl");
    let mut progress = std::fs::OpenOptions::new().create(true).append(true).open(&progress_path).with_context(|| format!("opening {}", progress_path.display()))?;
    let end = run_rounds(&mut ppo, &mut state, &hub, Some(&a.out), a.checkpoint_every, &stop, |r| {
        if let Ok(line) = serde_json::to_string(r) {
            println!("{line}");
            let _ = writeln!(progress, "{line}");
        }
    })?;
    let dir = save_checkpoint(&a.out, &ppo, &state)?;
    tracing::info!(path = %dir.display(), ?end, update = ppo.state().updates, steps = state.steps, "final checkpoint");
    if end == RoundsEnd::Done {
        // Tell the actors; give them a moment to hear it.
        hub.finish();
        let t = Instant::now();
        while t.elapsed() < Duration::from_secs(3) && hub.untold_actors() > 0 {
            std::thread::sleep(Duration::from_millis(50));
        }
    }
    let _ = shutdown_tx.send(());
    let _ = rt.block_on(async { tokio::time::timeout(Duration::from_secs(3), server).await });
    rt.shutdown_timeout(Duration::from_secs(1));
    Ok(())
}

fn main() -> ExitCode {
    tracing_subscriber::fmt().with_env_filter(tracing_subscriber::EnvFilter::try_from_default_env().unwrap_or_else(|_| "info".into())).with_writer(std::io::stderr).init();
    let argv: Vec<String> = std::env::args().skip(1).collect();
    if argv.iter().any(|a| a == "--help" || a == "-h") {
        println!("{USAGE}");
        return ExitCode::SUCCESS;
    }
    let args = match parse(&argv) {
        Ok(a) => a,
        Err(e) => {
            eprintln!("learner: {e:#}\n{USAGE}");
            return ExitCode::from(2);
        }
    };
    match run(args) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("learner: {e:#}");
            ExitCode::FAILURE
        }
    }
}
