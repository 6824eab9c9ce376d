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
//! - `--algo ddqn` (default `ppo`): an off-policy run. Actors step epsilon-greedily with the
//!   newest Q-network and push transitions (PushTransitions) into a bounded ingestion queue
//!   (`--queue-transitions`, default 256; a full queue makes pushes wait, so the queue's length
//!   bounds how old the ingested transitions are: 8192 let CartPole's DDQN learn from
//!   32-version-old behaviour and stall near 100, 256 solves it); the learner feeds
//!   them to DDQN's replay and trains on the preset's schedule (`--preset cartpole|default`,
//!   `--ddqn-json` overrides), publishing weights every `--publish-every` updates (default 1)
//!   and telling actors the epsilon of its global transition count in every ack. Actors push
//!   every `--push-steps` env steps (default 32); transitions of a policy more than
//!   `--max-policy-lag` versions old are refused (counted). `--eval-episodes N` writes the
//!   final greedy policy's returns to `DIR/eval.json`. gRPC only (no shared memory). `--resume`
//!   recognises a DDQN checkpoint (which holds the replay buffer).
//! - A DDQN selector run (`--algo ddqn --skill NAME=DIR [--skill ...] [--t-option N]
//!   [--domain lunar_lander|bipedal_walker|humanoid]`): skill k is action k; the actors' envs
//!   are option environments over `--env` and the frozen skills (observation Z(s), the skills'
//!   values), so each transition is one option with its tau and discounted option reward. DIR
//!   is a PPO checkpoint directory that must exist at the same path on the learner's and every
//!   actor's filesystem (the assignment carries the paths, not the weights). Hyperparameters:
//!   the domain's selector DdqnConfig (default lunar_lander, `--ddqn-json` overrides), option
//!   gamma 0.999, `--t-option` defaulting to the domain's horizon. As in
//!   `devvfs-train-selector`, `--steps` counts decisions (options), all actors together
//!   (default 10000); the progress lines' `steps` count task steps. `--eval-episodes N`
//!   evaluates the greedy selector (task returns, the skills it chose) into `DIR/eval.json`.
//! - `--resume` after a crash drops the progress lines of updates after the checkpoint (they
//!   were lost), so `progress.jsonl` has one line per update of the run that counts.
//! - `--update-delay-ms N` (fault injection, for tests and experiments): sleep N ms after each
//!   update, i.e. a slow learner; actors are held back by the synchronous rounds.
//! - `learner --status-of URL` prints the status of a running learner as one JSON object
//!   (counters, env steps/s and updates/s over ~10 s, queue depths, policy lag, bytes).
//! - Same host: the learner also serves weights and rollouts over iceoryx2 shared memory and
//!   advertises it (service prefix, boot id) in every assignment; actors on this host switch
//!   their data path to it (devvfs_transport::shm). `--no-shm`: gRPC only.
//! - Security: `--listen` binds loopback by default; any other address needs credentials, else
//!   the learner refuses to start (exit 2): a shared token (`--token-file F`, or the
//!   environment variable DEVVFS_TOKEN) or mutual TLS (`--tls-cert F --tls-key F
//!   --tls-client-ca F`, PEM). Calls without them get UNAUTHENTICATED
//!   (devvfs_transport::auth).

use std::io::Write;
use std::net::SocketAddr;
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use anyhow::{bail, Context};
use devvfs_learner::{hub_init, load_newest, new_run, run_rounds, save_checkpoint, snapshot, status_json, trim_progress, RoundsEnd};
use devvfs_learner::ddqn;
use devvfs_sampling::options::SkillSpec;
use devvfs_algos::selector::{evaluate_selector, greedy_q, Domain};
use devvfs_sampling::SelectorSpec;
use devvfs_transport::grpc::serve_with_auth;
use devvfs_transport::{AuthConfig, HubConfig, LearnerHub, ServerTls, Token};

const USAGE: &str = "usage: learner --env ID [--preset NAME] [--seed S] [--steps N] --out DIR [--listen ADDR]
               [--checkpoint-every N] [--actor-timeout-s S] [--min-actors K] [--max-actors K]
               [--ppo-json JSON] [--run-json JSON] [--no-shm] [--update-delay-ms N]
               [--token-file F | --tls-cert F --tls-key F --tls-client-ca F]
       learner --algo ddqn --env ID [--preset cartpole|default] [--ddqn-json JSON] [--publish-every N]
               [--push-steps N] [--max-policy-lag N] [--queue-transitions N] [--eval-episodes N] [...]
       learner --algo ddqn --env ID --skill NAME=DIR [--skill NAME=DIR ...] [--t-option N]
               [--domain lunar_lander|bipedal_walker|humanoid] [...]
       learner --resume --out DIR [--steps N] [--listen ADDR] [...]
       learner --status-of URL";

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
    /// Fault injection (tests, experiments): sleep this long after each update.
    update_delay: Duration,
    auth: AuthConfig,
    no_shm: bool,
    /// `ppo` (synchronous rounds) or `ddqn` (asynchronous transitions into replay).
    algo: String,
    ddqn: DdqnArgs,
}

/// The off-policy (`--algo ddqn`) settings.
struct DdqnArgs {
    json: Option<String>,
    publish_every: u64,
    push_steps: usize,
    max_policy_lag: u64,
    queue_transitions: usize,
    eval_episodes: usize,
    /// A selector run: `--skill NAME=DIR` (in order), `--t-option`, `--domain`.
    skills: Vec<(String, PathBuf)>,
    t_option: Option<u32>,
    domain: Domain,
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
        update_delay: Duration::ZERO,
        auth: AuthConfig::None,
        no_shm: false,
        algo: "ppo".into(),
        ddqn: DdqnArgs { json: None, publish_every: 1, push_steps: 32, max_policy_lag: 1000, queue_transitions: 256, eval_episodes: 0, skills: Vec::new(), t_option: None, domain: Domain::LunarLander },
    };
    let mut out = None;
    let (mut token_file, mut tls_cert, mut tls_key, mut tls_client_ca) = (None, None, None, None);
    let mut it = argv.iter();
    while let Some(flag) = it.next() {
        if flag == "--resume" {
            a.resume = true;
            continue;
        }
        if flag == "--no-shm" {
            a.no_shm = true;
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
            "--algo" => match v.as_str() {
                "ppo" | "ddqn" => a.algo = v.clone(),
                other => bail!("--algo {other:?}: expected ppo or ddqn"),
            },
            "--ddqn-json" => a.ddqn.json = Some(v.clone()),
            "--publish-every" => a.ddqn.publish_every = num("a number of updates")?.clamp(1, 1 << 20),
            "--push-steps" => a.ddqn.push_steps = num("a number of steps")?.clamp(1, 1 << 16) as usize,
            "--max-policy-lag" => a.ddqn.max_policy_lag = num("a number of versions")?,
            "--queue-transitions" => a.ddqn.queue_transitions = num("a number of transitions")?.clamp(1, 1 << 24) as usize,
            "--eval-episodes" => a.ddqn.eval_episodes = num("a number of episodes")?.min(10_000) as usize,
            "--skill" => {
                let (name, dir) = v.split_once('=').with_context(|| format!("--skill {v:?}: expected NAME=DIR"))?;
                if name.is_empty() || dir.is_empty() {
                    bail!("--skill {v:?}: expected NAME=DIR");
                }
                a.ddqn.skills.push((name.to_string(), PathBuf::from(dir)));
            }
            "--t-option" => a.ddqn.t_option = Some(u32::try_from(num("a number of task steps")?).context("--t-option is too large")?),
            "--domain" => {
                a.ddqn.domain = serde_json::from_value(serde_json::Value::String(v.clone())).map_err(|_| anyhow::anyhow!("--domain {v:?}: expected lunar_lander, bipedal_walker or humanoid"))?
            }
            "--update-delay-ms" => a.update_delay = Duration::from_millis(num("a number of milliseconds")?.min(600_000)),
            "--token-file" => token_file = Some(PathBuf::from(v)),
            "--tls-cert" => tls_cert = Some(PathBuf::from(v)),
            "--tls-key" => tls_key = Some(PathBuf::from(v)),
            "--tls-client-ca" => tls_client_ca = Some(PathBuf::from(v)),
            other => bail!("unknown argument {other:?}"),
        }
    }
    a.out = out.context("missing --out DIR")?;
    if !a.resume && a.env.is_none() {
        bail!("missing --env ID (or --resume)");
    }
    if a.algo != "ddqn" && (!a.ddqn.skills.is_empty() || a.ddqn.t_option.is_some()) {
        bail!("--skill and --t-option make a DDQN selector run: add --algo ddqn");
    }
    if a.ddqn.skills.is_empty() && a.ddqn.t_option.is_some() {
        bail!("--t-option needs --skill NAME=DIR (a selector run)");
    }
    if a.resume && !a.ddqn.skills.is_empty() {
        bail!("--resume takes the skills from the checkpoint: drop --skill");
    }
    a.auth = match (tls_cert, tls_key, tls_client_ca) {
        (None, None, None) => match Token::from_file_or_env(token_file.as_deref())? {
            Some(t) => AuthConfig::Token(t),
            None => AuthConfig::None,
        },
        (Some(c), Some(k), Some(ca)) if token_file.is_none() => AuthConfig::MutualTls(ServerTls::from_files(&c, &k, &ca)?),
        (Some(_), Some(_), Some(_)) => bail!("choose one of --token-file and mutual TLS (--tls-cert, --tls-key, --tls-client-ca)"),
        _ => bail!("--tls-cert, --tls-key and --tls-client-ca go together"),
    };
    // Bad certificates or keys stop the learner here, before it trains.
    a.auth.server()?;
    a.auth.check_bind(&a.listen).map_err(|e| {
        anyhow::anyhow!("{e}: pass --token-file FILE (or set DEVVFS_TOKEN), or --tls-cert FILE --tls-key FILE --tls-client-ca FILE")
    })?;
    Ok(a)
}

fn run(a: Args) -> anyhow::Result<()> {
    std::fs::create_dir_all(&a.out).with_context(|| format!("creating {}", a.out.display()))?;
    if a.algo == "ddqn" || (a.resume && ddqn::newest_is_ddqn(&a.out)) {
        return run_ddqn(a);
    }
    let (mut ppo, mut state) = if a.resume {
        let (ppo, state, dir) = load_newest(&a.out)?;
        if let Some(env) = &a.env {
            if *env != state.env_id {
                bail!("--env {env} but the checkpoint is of {}", state.env_id);
            }
        }
        tracing::info!(path = %dir.display(), update = ppo.state().updates, steps = state.steps, "resuming");
        // Progress lines after the checkpoint describe updates the crash lost: drop them.
        let dropped = trim_progress(&a.out.join("progress.jsonl"), ppo.state().updates)?;
        if dropped > 0 {
            tracing::warn!(dropped, checkpoint_update = ppo.state().updates, "dropped progress lines of updates lost since the checkpoint");
        }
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
    // Shared memory before gRPC answers anyone, so that every assignment carries the offer.
    let serving = Serving::start(&a, &hub, !a.no_shm, &state.run_id, &state.env_id)?;
    let mut progress = open_progress(&a.out)?;
    let end = run_rounds(&mut ppo, &mut state, &hub, Some(&a.out), a.checkpoint_every, &serving.stop, |r| {
        write_progress(&mut progress, r);
        if !a.update_delay.is_zero() {
            std::thread::sleep(a.update_delay);
        }
    })?;
    let dir = save_checkpoint(&a.out, &ppo, &state)?;
    tracing::info!(path = %dir.display(), ?end, update = ppo.state().updates, steps = state.steps, "final checkpoint");
    if end == RoundsEnd::Done {
        hub.finish();
    }
    serving.stop(&hub, end == RoundsEnd::Done);
    Ok(())
}

/// `--algo ddqn`: serves an off-policy run over gRPC (no shared memory: the iceoryx2 carrier
/// carries rollouts only) and trains asynchronously on the transitions actors push.
fn run_ddqn(a: Args) -> anyhow::Result<()> {
    let mut selector: Option<SelectorSpec> = None;
    let (mut d, mut state) = if a.resume {
        selector = ddqn::newest_selector(&a.out)?;
        let (d, state, dir) = ddqn::load_newest_ddqn(&a.out)?;
        if a.env.as_ref().is_some_and(|env| *env != state.env_id) {
            bail!("--env {} but the checkpoint is of {}", a.env.as_deref().unwrap_or_default(), state.env_id);
        }
        tracing::info!(path = %dir.display(), update = d.state().updates, transitions = d.state().steps, "resuming");
        let dropped = trim_progress(&a.out.join("progress.jsonl"), d.state().updates)?;
        if dropped > 0 {
            tracing::warn!(dropped, "dropped progress lines of updates lost since the checkpoint");
        }
        (d, state)
    } else if !a.ddqn.skills.is_empty() {
        let skills = a.ddqn.skills.iter().map(|(name, dir)| {
            // Absolute, so that actors started elsewhere on this filesystem find them.
            let checkpoint = std::fs::canonicalize(dir).with_context(|| format!("--skill {name}={}", dir.display()))?;
            Ok(SkillSpec { name: name.clone(), checkpoint, goal: None })
        });
        let t_option = a.ddqn.t_option.unwrap_or(a.ddqn.domain.default_t_option());
        let spec = SelectorSpec { skills: skills.collect::<anyhow::Result<_>>()?, options: a.ddqn.domain.options(t_option) };
        let run = ddqn::new_selector_run(a.env.as_deref().unwrap_or_default(), &spec, a.ddqn.domain, a.seed, a.ddqn.json.as_deref(), a.run_json.as_deref())?;
        selector = Some(spec);
        run
    } else {
        let preset = if a.preset == "zoo" { "cartpole" } else { a.preset.as_str() };
        ddqn::new_ddqn_run(a.env.as_deref().unwrap_or_default(), preset, a.seed, a.ddqn.json.as_deref(), a.run_json.as_deref())?
    };
    if let Some(s) = a.steps {
        state.run.total_timesteps = s;
        d.set_total_steps(s);
    }
    let heartbeat = (a.actor_timeout / 4).clamp(Duration::from_millis(50), Duration::from_secs(2));
    let cfg = HubConfig {
        run_id: state.run_id.clone(),
        env_id: state.env_id.clone(),
        num_envs: state.run.num_envs,
        rollout_length: a.ddqn.push_steps,
        seed: state.run.seed,
        net: ddqn::spaces_config(&d),
        max_chunk_bytes: 1 << 20,
        heartbeat_interval: heartbeat,
        actor_timeout: a.actor_timeout,
        max_actors: a.max_actors,
        min_actors: a.min_actors,
    };
    let hub = LearnerHub::new(cfg, ddqn::ddqn_snapshot(&d), ddqn::ddqn_hub_init(&d, &state));
    let mut off = ddqn::off_policy_config(&d, a.ddqn.push_steps, a.ddqn.max_policy_lag, a.ddqn.queue_transitions);
    if let Some(spec) = &selector {
        off.selector_json = serde_json::to_string(spec)?;
    }
    hub.set_off_policy(off, d.acting_epsilon())?;
    // gRPC only: the iceoryx2 carrier carries rollouts, not transitions.
    let serving = Serving::start(&a, &hub, false, &state.run_id, &state.env_id)?;
    let mut progress = open_progress(&a.out)?;
    let schedule = ddqn::DdqnSchedule { publish_every: a.ddqn.publish_every, checkpoint_every: a.checkpoint_every, selector: selector.as_ref() };
    let end = ddqn::run_ddqn(&mut d, &mut state, &hub, Some(&a.out), schedule, &serving.stop, |r| write_progress(&mut progress, r))?;
    if let Some(o) = hub.off_policy() {
        o.queue.close();
    }
    let dir = ddqn::save_ddqn_checkpoint_with(&a.out, &d, &state, selector.as_ref())?;
    tracing::info!(path = %dir.display(), ?end, update = d.state().updates, transitions = d.state().steps, "final checkpoint");
    if end == RoundsEnd::Done {
        hub.finish();
        if let (Some(spec), true) = (&selector, a.ddqn.eval_episodes > 0) {
            let q = d.policy();
            let episodes = evaluate_selector(spec.maker(&state.env_id)?, greedy_q(&q), a.ddqn.eval_episodes, 1_000_000)?;
            let returns: Vec<f64> = episodes.iter().map(|e| e.task_return).collect();
            let mean = returns.iter().sum::<f64>() / returns.len() as f64;
            tracing::info!(mean, episodes = returns.len(), "greedy selector evaluation (task returns)");
            std::fs::write(a.out.join("eval.json"), serde_json::json!({ "greedy_mean_return": mean, "returns": returns, "episodes": episodes }).to_string())?;
        } else if a.ddqn.eval_episodes > 0 {
            let env_id = state.env_id.clone();
            let returns = devvfs_algos::evaluate_greedy(&d.policy(), || devvfs_envs::registry::make(&env_id), a.ddqn.eval_episodes, 10_000)?;
            let mean = returns.iter().sum::<f64>() / returns.len() as f64;
            tracing::info!(mean, episodes = returns.len(), "greedy evaluation");
            std::fs::write(a.out.join("eval.json"), serde_json::json!({ "greedy_mean_return": mean, "returns": returns }).to_string())?;
        }
    }
    serving.stop(&hub, end == RoundsEnd::Done);
    Ok(())
}

/// What serves a run while it trains: gRPC (with its credentials), iceoryx2 shared memory when
/// asked, and the SIGTERM / SIGINT watch that sets `stop` (the training loops checkpoint then).
struct Serving {
    rt: tokio::runtime::Runtime,
    server: tokio::task::JoinHandle<Result<(), devvfs_transport::TransportError>>,
    shutdown: tokio::sync::oneshot::Sender<()>,
    shm: Option<devvfs_transport::shm::ShmServer>,
    stop: Arc<AtomicBool>,
}

impl Serving {
    /// Binds `--listen`, writes `DIR/learner.addr` (atomically), starts the services.
    fn start(a: &Args, hub: &Arc<LearnerHub>, with_shm: bool, run_id: &str, env_id: &str) -> anyhow::Result<Serving> {
        let rt = tokio::runtime::Builder::new_multi_thread().worker_threads(2).enable_all().thread_name("devvfs-learner-io").build()?;
        let listener = rt.block_on(tokio::net::TcpListener::bind(a.listen)).with_context(|| format!("binding {}", a.listen))?;
        let addr = listener.local_addr()?;
        let addr_file = a.out.join("learner.addr");
        std::fs::write(addr_file.with_extension("addr.tmp"), addr.to_string()).and_then(|_| std::fs::rename(addr_file.with_extension("addr.tmp"), &addr_file))?;
        tracing::info!(%addr, run = %run_id, env = %env_id, algo = %a.algo, "learner listening");
        let shm = if with_shm {
            match devvfs_transport::serve_shm(hub.clone()) {
                Ok(s) => Some(s),
                Err(e) => {
                    tracing::warn!(error = %e, "no iceoryx2 shared memory; actors use gRPC");
                    None
                }
            }
        } else {
            None
        };
        let (shutdown, shutdown_rx) = tokio::sync::oneshot::channel::<()>();
        let server = rt.spawn(serve_with_auth(hub.clone(), listener, a.auth.clone(), async move {
            let _ = shutdown_rx.await;
        }));
        let stop = Arc::new(AtomicBool::new(false));
        let (stop2, hub2) = (stop.clone(), hub.clone());
        rt.spawn(async move {
            use tokio::signal::unix::{signal, SignalKind};
            let (Ok(mut term), Ok(mut int)) = (signal(SignalKind::terminate()), signal(SignalKind::interrupt())) else {
                tracing::error!("cannot install signal handlers");
                return;
            };
            tokio::select! { _ = term.recv() => {}, _ = int.recv() => {} }
            tracing::info!("signal received: checkpointing and stopping");
            stop2.store(true, Ordering::SeqCst);
            hub2.wake();
        });
        Ok(Serving { rt, server, shutdown, shm, stop })
    }

    /// After the final checkpoint: when the run is over, gives the actors up to 3 s to hear
    /// it (the caller said `hub.finish()`), then stops every service.
    fn stop(self, hub: &LearnerHub, run_over: bool) {
        if run_over {
            let t = Instant::now();
            while t.elapsed() < Duration::from_secs(3) && hub.untold_actors() > 0 {
                std::thread::sleep(Duration::from_millis(50));
            }
        }
        drop(self.shm);
        let _ = self.shutdown.send(());
        let server = self.server;
        let _ = self.rt.block_on(async { tokio::time::timeout(Duration::from_secs(3), server).await });
        self.rt.shutdown_timeout(Duration::from_secs(1));
    }
}

/// `DIR/progress.jsonl`, appended to (one JSON line per update).
fn open_progress(out: &std::path::Path) -> anyhow::Result<std::fs::File> {
    let path = out.join("progress.jsonl");
    std::fs::OpenOptions::new().create(true).append(true).open(&path).with_context(|| format!("opening {}", path.display()))
}

/// One progress line, to stdout and the progress file.
fn write_progress(file: &mut std::fs::File, report: &impl serde::Serialize) {
    if let Ok(line) = serde_json::to_string(report) {
        println!("{line}");
        let _ = writeln!(file, "{line}");
    }
}

/// `learner --status-of URL`: the status of the learner at URL as one JSON object on stdout
/// (with the token in DEVVFS_TOKEN, if set, for a learner that wants one).
fn print_status(url: &str) -> anyhow::Result<()> {
    let auth = match Token::from_file_or_env(None)? {
        Some(t) => devvfs_transport::ClientAuth::Token(t),
        None => devvfs_transport::ClientAuth::None,
    };
    let status = devvfs_transport::GrpcCarrier::with_auth(url, &auth)?.status().with_context(|| format!("status of {url}"))?;
    println!("{}", status_json(&status));
    Ok(())
}

fn main() -> ExitCode {
    use std::io::IsTerminal;
    tracing_subscriber::fmt()
        .with_env_filter(tracing_subscriber::EnvFilter::try_from_default_env().unwrap_or_else(|_| "info".into()))
        .with_writer(std::io::stderr)
        .with_ansi(std::io::stderr().is_terminal())
        .init();
    let argv: Vec<String> = std::env::args().skip(1).collect();
    if argv.iter().any(|a| a == "--help" || a == "-h") {
        println!("{USAGE}");
        return ExitCode::SUCCESS;
    }
    if let [flag, url] = argv.as_slice() {
        if flag == "--status-of" {
            return match print_status(url) {
                Ok(()) => ExitCode::SUCCESS,
                Err(e) => {
                    eprintln!("learner: {e:#}");
                    ExitCode::FAILURE
                }
            };
        }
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
