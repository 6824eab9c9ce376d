//! `learner`: serves a PPO or DDQN run to actors over gRPC (loopback by default) and trains
//! it. Flags, defaults and exit statuses are documented once, on [`Cli`] (`learner --help`).
//!
//! - `--steps` is the whole run's budget, all actors together; a resumed run (`--resume`)
//!   keeps the checkpoint's env, preset and counters, and after a crash drops the progress
//!   lines of updates after the checkpoint (they were lost), so `progress.jsonl` has one line
//!   per update of the run that counts.
//! - `--algo ddqn`: actors step epsilon-greedily with the newest Q-network and push
//!   transitions (PushTransitions) into a bounded ingestion queue; the learner feeds them to
//!   DDQN's replay, trains on the preset's schedule and tells actors the epsilon of its global
//!   transition count in every ack. gRPC only (no shared memory).
//! - A DDQN selector run (`--skill NAME=DIR ...`): the actors' envs are option environments
//!   over `--env` and the frozen skills (observation Z(s), the skills' values), so each
//!   transition is one option with its tau and discounted option reward (option gamma 0.999).
//!   The learner reads each DIR's checkpoint files at start (a resumed run: the paths in its
//!   checkpoint) and serves them as run artifacts (name, size, SHA-256 in every assignment;
//!   `GetArtifact`), so actors need no copy of DIR: they fetch the files into their cache.
//!   The progress lines' `steps` count task steps.
//! - Same host: the learner also serves weights and rollouts over iceoryx2 shared memory and
//!   advertises it (service prefix, boot id) in every assignment; actors on this host switch
//!   their data path to it (devvfs_transport::shm).
//! - Security: see devvfs_transport::auth; calls without the credentials get UNAUTHENTICATED.

use std::io::Write;
use std::net::SocketAddr;
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use anyhow::{bail, Context};
use devvfs_learner::{
    hub_config, hub_init, load_newest, new_run, run_rounds, save_checkpoint, snapshot, status_json, trim_progress, ActorLimits, RoundsEnd,
};
use devvfs_learner::ddqn;
use devvfs_sampling::options::{load_skills, OptionConfig, SkillSpec};
use devvfs_algos::selector::{greedy_q, Domain};
use devvfs_sampling::SelectorSpec;
use devvfs_transport::grpc::serve_with_auth;
use devvfs_transport::{AuthConfig, LearnerHub, Token};
use clap::{Args as ClapArgs, Parser, ValueEnum};
use devvfs_learner::cli::{count, positive_seconds, run_main, EvalSeedArgs, OutArg, PpoOverrides, SeedArg, SelectorArgs};
use devvfs_learner::selector_eval::{record_selector_eval, SelectorEval, SelectorSummary};
use devvfs_transport::cli::ServerAuthArgs;

/// Serves a PPO (or DDQN) run to actors over gRPC, loopback by default, and iceoryx2 shared
/// memory on this host; trains in synchronous rounds (DDQN: asynchronously on pushed
/// transitions). Writes DIR/learner.addr, one JSON line per update to stdout and
/// DIR/progress.jsonl, and checkpoints (every --checkpoint-every updates, at the end, and on
/// SIGTERM / SIGINT, then exit 0). Exit status: 0 done, 1 an error, 2 a bad command line.
#[derive(Parser)]
#[command(name = "learner", version)]
struct Cli {
    /// Print the status of the learner at URL as one JSON object (counters, env steps/s and updates/s over ~10 s, queue depths, policy lag, bytes) and exit; with the token in DEVVFS_TOKEN, if set
    #[arg(long, value_name = "URL", exclusive = true)]
    status_of: Option<String>,
    /// The environment (Gymnasium id); with --resume, the checkpoint's (if given, it must match)
    #[arg(long, value_name = "ID")]
    env: Option<String>,
    /// The environment's keyword arguments (gym.make(ENV, **kwargs)) as a JSON object, sent to every actor in its assignment (PPO only; --resume keeps the checkpoint's), e.g. a skill's calibrated hand-off
    #[arg(long = "env-json", value_name = "JSON")]
    env_json: Option<String>,
    /// The preset: a PPO preset (zoo, thesis: see devvfs-train-ppo; a thesis table such as E.1); with --algo ddqn, cartpole (taken for zoo) or default
    #[arg(long, value_name = "NAME", default_value = "zoo")]
    preset: String,
    #[command(flatten)]
    seed: SeedArg,
    /// The whole run's budget of environment steps, all actors together (a DDQN selector run: decisions, default 10000; otherwise default: the preset's total_timesteps)
    #[arg(long, value_name = "N", value_parser = count)]
    steps: Option<u64>,
    // None only with --status-of (which goes alone); clap requires --out otherwise.
    #[command(flatten)]
    out: Option<OutArg>,
    /// Continue from the newest checkpoint in DIR (its env, preset, counters and, for DDQN, replay buffer and skills); progress lines of updates after it are dropped
    #[arg(long)]
    resume: bool,
    /// Address to serve gRPC on; any but a loopback one needs credentials (--token-file or mutual TLS), else the learner refuses to start (exit 2)
    #[arg(long, value_name = "HOST:PORT", default_value = "127.0.0.1:50051")]
    listen: SocketAddr,
    /// Checkpoint to DIR/checkpoints/update-NNNNNNNN/ every N updates
    #[arg(long, value_name = "N", default_value_t = 10)]
    checkpoint_every: u64,
    /// Drop an actor silent for this long (0.1 to 3600)
    #[arg(long = "actor-timeout-s", value_name = "S", default_value_t = 10.0, value_parser = positive_seconds)]
    actor_timeout_s: f64,
    /// Actors the first round waits for (1 to 4096)
    #[arg(long, value_name = "K", default_value_t = 1)]
    min_actors: u64,
    /// Most actors at once (1 to 4096)
    #[arg(long, value_name = "K", default_value_t = 64)]
    max_actors: u64,
    #[command(flatten)]
    overrides: PpoOverrides,
    /// gRPC only: no iceoryx2 shared memory for actors on this host
    #[arg(long)]
    no_shm: bool,
    /// Fault injection (tests, experiments): sleep N ms after each update, a slow learner (at most 600000)
    #[arg(long, value_name = "N", default_value_t = 0)]
    update_delay_ms: u64,
    /// The learning algorithm: ppo (synchronous rounds of rollouts) or ddqn (off-policy: actors act epsilon-greedily with the newest Q-network and push transitions)
    #[arg(long, value_enum, default_value_t = Algo::Ppo)]
    algo: Algo,
    #[command(flatten, next_help_heading = "DDQN (--algo ddqn)")]
    ddqn: DdqnCli,
    #[command(flatten, next_help_heading = "DDQN selector (--algo ddqn --skill NAME=DIR ...; actors' environments are option environments over --env)")]
    selector: SelectorArgs,
    #[command(flatten, next_help_heading = "Credentials (see devvfs_transport::auth)")]
    auth: ServerAuthArgs,
}

#[derive(Clone, Copy, Debug, PartialEq, ValueEnum)]
enum Algo {
    Ppo,
    Ddqn,
}

/// The off-policy flags.
#[derive(ClapArgs)]
struct DdqnCli {
    /// Fields of the preset's (a selector run: the domain's) DdqnConfig to override, as a JSON object (gamma, learning_rate, batch_size, replay_buffer_size, epsilon_start, epsilon_end, epsilon_decay_fraction, target_sync_period, ...)
    #[arg(long = "ddqn-json", value_name = "JSON")]
    ddqn_json: Option<String>,
    /// Publish the Q-network's weights every N updates
    #[arg(long, value_name = "N", default_value_t = 1)]
    publish_every: u64,
    /// Actors push their transitions every N env steps
    #[arg(long, value_name = "N", default_value_t = 32)]
    push_steps: u64,
    /// Refuse (and count) transitions of a policy more than N versions old
    #[arg(long, value_name = "N", default_value_t = 1000)]
    max_policy_lag: u64,
    /// Length of the bounded ingestion queue; a full queue makes pushes wait, so it bounds how old the ingested transitions are (8192 let CartPole's DDQN stall near 100, 256 solves it)
    #[arg(long, value_name = "N", default_value_t = 256)]
    queue_transitions: u64,
    /// Greedy evaluation episodes of the final policy: a selector's are recorded (DIR/recordings/eval-seed-S.mcap) and summarised in DIR/summary.json as devvfs-train-selector does; a flat run's returns go to DIR/eval.json
    #[arg(long, value_name = "N", default_value_t = 0)]
    eval_episodes: u64,
    #[command(flatten)]
    eval_seeds: EvalSeedArgs,
}

/// What the command line asks for.
enum Plan {
    /// `--status-of URL`.
    Status(String),
    Serve(Box<Args>),
}

struct Args {
    env: Option<String>,
    preset: String,
    seed: u64,
    steps: Option<u64>,
    out: PathBuf,
    listen: SocketAddr,
    checkpoint_every: u64,
    actors: ActorLimits,
    resume: bool,
    ppo_json: Option<String>,
    run_json: Option<String>,
    env_json: Option<String>,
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
    eval_seeds: (u64, u64),
    /// A selector run: `--skill NAME=DIR` (in order), the option layer (`--t-option`,
    /// `--options-json`, the domain's), `--domain` (its DdqnConfig).
    skills: Vec<SkillSpec>,
    options: OptionConfig,
    domain: Domain,
}

/// The learner's settings; credentials read and checked (bad ones stop it here, before it trains).
fn check(c: Cli) -> anyhow::Result<Plan> {
    if let Some(url) = c.status_of {
        return Ok(Plan::Status(url));
    }
    let Some(OutArg { out }) = c.out else { bail!("missing --out DIR") };
    if !c.resume && c.env.is_none() {
        bail!("missing --env ID (or --resume)");
    }
    let ddqn = c.algo == Algo::Ddqn;
    if !ddqn && (!c.selector.skills.is_empty() || c.selector.t_option.is_some()) {
        bail!("--skill and --t-option make a DDQN selector run: add --algo ddqn");
    }
    if c.selector.skills.is_empty() && (c.selector.t_option.is_some() || c.selector.options_json.is_some()) {
        bail!("--t-option and --options-json need --skill NAME=DIR (a selector run)");
    }
    if c.env_json.is_some() && (ddqn || c.resume) {
        bail!("--env-json is for a new PPO run (a resumed run keeps its checkpoint's keyword arguments; DDQN runs take none yet)");
    }
    if c.resume && (!c.selector.skills.is_empty() || c.selector.options_json.is_some()) {
        bail!("--resume takes the skills and options from the checkpoint: drop --skill and --options-json");
    }
    if !(0.1..=3600.0).contains(&c.actor_timeout_s) {
        bail!("--actor-timeout-s must be in 0.1..=3600");
    }
    let auth = c.auth.config()?;
    auth.server()?;
    auth.check_bind(&c.listen).map_err(|e| {
        anyhow::anyhow!("{e}: pass --token-file FILE (or set DEVVFS_TOKEN), or --tls-cert FILE --tls-key FILE --tls-client-ca FILE")
    })?;
    let d = c.ddqn;
    let options = c.selector.options()?;
    Ok(Plan::Serve(Box::new(Args {
        env: c.env,
        preset: c.preset,
        seed: c.seed.seed,
        steps: c.steps,
        out,
        listen: c.listen,
        checkpoint_every: c.checkpoint_every,
        actors: ActorLimits::with_timeout(
            Duration::from_secs_f64(c.actor_timeout_s),
            c.max_actors.clamp(1, 4096) as usize,
            c.min_actors.clamp(1, 4096) as usize,
        ),
        resume: c.resume,
        ppo_json: c.overrides.ppo_json,
        run_json: c.overrides.run.run_json,
        env_json: c.env_json,
        update_delay: Duration::from_millis(c.update_delay_ms.min(600_000)),
        auth,
        no_shm: c.no_shm,
        algo: if ddqn { "ddqn" } else { "ppo" }.into(),
        ddqn: DdqnArgs {
            json: d.ddqn_json,
            publish_every: d.publish_every.clamp(1, 1 << 20),
            push_steps: d.push_steps.clamp(1, 1 << 16) as usize,
            max_policy_lag: d.max_policy_lag,
            queue_transitions: d.queue_transitions.clamp(1, 1 << 24) as usize,
            eval_episodes: d.eval_episodes.min(10_000) as usize,
            eval_seeds: d.eval_seeds.seeds(),
            skills: c.selector.skill_specs()?,
            options,
            domain: c.selector.domain,
        },
    })))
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
        new_run(env, &a.preset, a.seed, a.ppo_json.as_deref(), a.run_json.as_deref(), a.env_json.as_deref())?
    };
    if let Some(s) = a.steps {
        state.run.total_timesteps = s;
    }
    let cfg = hub_config(&state, ppo.config.rollout_length, ppo.net_config().clone(), a.actors);
    let hub = LearnerHub::new(cfg, snapshot(&ppo, &state.norm), hub_init(&ppo, &state));
    // Shared memory before gRPC answers anyone, so that every assignment carries the offer.
    // Not for RND runs: the iceoryx2 layout carries no intrinsic stream (their actors push
    // over gRPC).
    let shm = !a.no_shm && ppo.rnd().is_none();
    let serving = Serving::start(&a, &hub, shm, &state.run_id, &state.env_id)?;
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
    let t0 = Instant::now();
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
        let skills = a.ddqn.skills.iter().map(|k| {
            // Absolute, so that actors started elsewhere on this filesystem find them.
            let checkpoint = std::fs::canonicalize(&k.checkpoint).with_context(|| format!("--skill {}={}", k.name, k.checkpoint.display()))?;
            Ok(SkillSpec { checkpoint, ..k.clone() })
        });
        let spec = SelectorSpec { skills: skills.collect::<anyhow::Result<_>>()?, options: a.ddqn.options.clone() };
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
    let cfg = hub_config(&state, a.ddqn.push_steps, ddqn::spaces_config(&d), a.actors);
    let hub = LearnerHub::new(cfg, ddqn::ddqn_snapshot(&d), ddqn::ddqn_hub_init(&d, &state));
    let mut off = ddqn::off_policy_config(&d, a.ddqn.push_steps, a.ddqn.max_policy_lag, a.ddqn.queue_transitions);
    if let Some(spec) = &selector {
        off.selector_json = serde_json::to_string(spec)?;
        serve_skills(&hub, spec)?;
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
            let skills = load_skills(&spec.skills)?;
            let q = d.policy();
            let mut greedy = greedy_q(&q);
            let e = SelectorEval { out: &a.out, env_id: &state.env_id, skills: &skills, options: &spec.options, policy_dir: Some(&dir), episodes: a.ddqn.eval_episodes, seeds: a.ddqn.eval_seeds };
            let (episodes, recordings) = record_selector_eval(&e, |z, _| greedy(z))?;
            let names: Vec<(String, PathBuf)> = spec.skills.iter().map(|k| (k.name.clone(), k.checkpoint.clone())).collect();
            let summary = SelectorSummary {
                command: &std::env::args().collect::<Vec<_>>(),
                env_id: &state.env_id,
                algorithm: "ddqn",
                plan: Vec::new(),
                t_option: spec.options.t_option,
                skills: &names,
                seed: state.run.seed,
                decisions: d.state().steps,
                updates: d.state().updates,
                train_wall_s: t0.elapsed().as_secs_f64(),
            };
            summary.write(&a.out, &episodes, a.ddqn.eval_seeds, &recordings)?;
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

/// Reads every skill checkpoint file of `spec` and serves it to actors as a run artifact
/// (before serving, so every assignment lists them).
fn serve_skills(hub: &LearnerHub, spec: &SelectorSpec) -> anyhow::Result<()> {
    for (name, path) in spec.skill_files() {
        let data = std::fs::read(&path).with_context(|| format!("reading skill file {} (artifact {name})", path.display()))?;
        let info = hub.add_artifact(&name, data.into())?;
        tracing::info!(artifact = %info.name, bytes = info.size, sha256 = %info.sha256, "serving a skill file");
    }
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
    run_main(check, |plan| match plan {
        Plan::Status(url) => print_status(&url),
        Plan::Serve(a) => run(*a),
    })
}
