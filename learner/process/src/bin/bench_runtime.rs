//! `devvfs-bench-runtime`: speed of the distributed runtime in one run. End-to-end env steps/s
//! of LunarLander-v3 PPO with the thesis's skill settings (Table C.1, 1 env per actor) for 1
//! and 2 actors over the in-process, iceoryx2 and gRPC (loopback) carriers, the actors being
//! threads of this process running the real `run_actor` over each carrier; the weight
//! broadcast of the Humanoid skill net (Table E.1) to 2 actors over gRPC and iceoryx2
//! (publish until both hold the new weights; median); trajectory MB/s over gRPC.
//! `devvfs-bench-runtime ingest`: the learner's ingest ceiling with synthetic actors.
//!
//! Flags: [`Cli`] (`devvfs-bench-runtime --help`).

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use anyhow::{bail, Context};
use clap::builder::RangedU64ValueParser;
use clap::Parser;
use devvfs_actor::{run_actor, ActorOptions};
use devvfs_sampling::RunConfig;
use devvfs_algos::{Ppo, PpoConfig};
use devvfs_core::Rollout;
use devvfs_learner::synthetic::synthetic_rollout;
use devvfs_learner::{hub_init, run_rounds, snapshot, RunState};
use devvfs_nets::{Actions, Rng};
use devvfs_transport::codec::{rollout_to_chunks, ChunkHeader};
use devvfs_transport::{serve, serve_shm, ActorCarrier, Delivery, GrpcCarrier, HubConfig, InProcCarrier, LearnerHub, PolicySnapshot, ShmCarrier, ShmMode, WeightsReply};
use prost::Message;

#[derive(Clone, Copy, Debug, PartialEq)]
enum Kind {
    InProc,
    Shm,
    Grpc,
}

/// A learner's hub served over gRPC (and iceoryx2) from a small runtime of its own.
struct Served {
    hub: Arc<LearnerHub>,
    url: String,
    rt: tokio::runtime::Runtime,
    shutdown: Option<tokio::sync::oneshot::Sender<()>>,
    shm: Option<devvfs_transport::ShmServer>,
}

impl Served {
    fn new(hub: Arc<LearnerHub>, with_shm: bool) -> anyhow::Result<Self> {
        let rt = tokio::runtime::Builder::new_multi_thread().worker_threads(2).enable_all().build()?;
        let listener = rt.block_on(tokio::net::TcpListener::bind("127.0.0.1:0"))?;
        let url = format!("http://{}", listener.local_addr()?);
        let shm = if with_shm { Some(serve_shm(hub.clone())?) } else { None };
        let (tx, rx) = tokio::sync::oneshot::channel::<()>();
        rt.spawn(serve(hub.clone(), listener, async move {
            let _ = rx.await;
        }));
        Ok(Served { hub, url, rt, shutdown: Some(tx), shm })
    }
}

impl Drop for Served {
    fn drop(&mut self) {
        self.shm.take();
        if let Some(tx) = self.shutdown.take() {
            let _ = tx.send(());
        }
        let _ = &self.hub;
        let _ = &self.rt;
    }
}

fn hub_config(run_id: &str, env_id: &str, ppo: &Ppo, num_envs: usize, min_actors: usize) -> HubConfig {
    HubConfig {
        run_id: run_id.into(),
        env_id: env_id.into(),
        env_config_json: String::new(),
        num_envs,
        rollout_length: ppo.config.rollout_length,
        seed: 0,
        net: ppo.net_config().clone(),
        max_chunk_bytes: 1 << 20,
        heartbeat_interval: Duration::from_millis(500),
        actor_timeout: Duration::from_secs(30),
        max_actors: 8,
        min_actors,
    }
}

fn make_carrier(kind: Kind, hub: &Arc<LearnerHub>, url: &str) -> anyhow::Result<Box<dyn ActorCarrier>> {
    Ok(match kind {
        Kind::InProc => Box::new(InProcCarrier::new(hub.clone())),
        Kind::Grpc => Box::new(GrpcCarrier::new(url)?),
        Kind::Shm => Box::new(ShmCarrier::new(GrpcCarrier::new(url)?, ShmMode::Require)),
    })
}

struct Dyn(Box<dyn ActorCarrier>);
impl ActorCarrier for Dyn {
    fn register(&mut self, name: &str) -> Result<devvfs_transport::Assignment, devvfs_transport::TransportError> {
        self.0.register(name)
    }
    fn weights(&mut self, v: u64) -> Result<WeightsReply, devvfs_transport::TransportError> {
        self.0.weights(v)
    }
    fn deliver(&mut self, r: &Rollout, e: &[f64]) -> Result<Delivery, devvfs_transport::TransportError> {
        self.0.deliver(r, e)
    }
    fn known(&self) -> bool {
        self.0.known()
    }
}

/// End-to-end PPO env steps per second (all actors), and how many steps.
fn e2e(kind: Kind, actors: usize, steps: u64) -> anyhow::Result<(f64, u64)> {
    let env_id = "LunarLander-v3";
    let env = devvfs_envs::registry::make(env_id)?;
    let mut ppo = Ppo::new(PpoConfig::lunar_lander_skill(), env.observation_space().clone(), env.action_space().clone(), 0)?;
    let run_id = format!("bench-{kind:?}-{actors}-{}", std::process::id());
    let run = RunConfig { num_envs: 1, total_timesteps: steps, seed: 0, ..RunConfig::default() };
    let mut state = RunState { run_id: run_id.clone(), env_id: env_id.into(), env_config: Default::default(), run, steps: 0, episodes: 0, recent_returns: Vec::new(), next_actor_id: 0, norm: Default::default() };
    let hub = LearnerHub::new(hub_config(&run_id, env_id, &ppo, 1, actors), snapshot(&ppo, &Default::default()), hub_init(&ppo, &state));
    let served = if kind == Kind::InProc { None } else { Some(Served::new(hub.clone(), kind == Kind::Shm)?) };
    let url = served.as_ref().map(|s| s.url.clone()).unwrap_or_default();
    let stop = Arc::new(AtomicBool::new(false));
    let mut threads = Vec::new();
    for i in 0..actors {
        let (stop, hub, url) = (stop.clone(), hub.clone(), url.clone());
        threads.push(std::thread::spawn(move || -> anyhow::Result<u64> {
            let mut c = Dyn(make_carrier(kind, &hub, &url)?);
            let opts = ActorOptions { name: format!("bench-{i}"), ..ActorOptions::default() };
            Ok(run_actor(&mut c, &opts, &stop)?.delivered)
        }));
    }
    let learner_stop = AtomicBool::new(false);
    let t0 = Instant::now();
    run_rounds(&mut ppo, &mut state, &hub, None, 0, &learner_stop, |_| {})?;
    let wall = t0.elapsed().as_secs_f64();
    hub.finish();
    let t = Instant::now();
    while t.elapsed() < Duration::from_secs(3) && hub.untold_actors() > 0 {
        std::thread::sleep(Duration::from_millis(10));
    }
    stop.store(true, Ordering::SeqCst);
    for t in threads {
        match t.join() {
            Ok(Ok(_)) => {}
            Ok(Err(e)) => eprintln!("an actor failed: {e}"),
            Err(_) => bail!("an actor thread panicked"),
        }
    }
    if kind == Kind::Shm && hub.rollouts_via(devvfs_transport::Via::Shm) == 0 {
        bail!("no rollout came over shared memory");
    }
    drop(served);
    Ok((state.steps as f64 / wall, state.steps))
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(|a, b| a.total_cmp(b));
    v[v.len() / 2]
}

/// Median milliseconds from publishing a Humanoid skill policy until 2 actors hold it.
fn broadcast(kind: Kind, count: usize) -> anyhow::Result<(f64, f64, usize)> {
    // Humanoid-v4 observation (376) plus a goal (Table E.1's goal branch).
    let goal = 3;
    let obs = devvfs_core::Space::Box { low: vec![f32::NEG_INFINITY; 376 + goal], high: vec![f32::INFINITY; 376 + goal] };
    let act = devvfs_core::Space::Box { low: vec![-0.4; 17], high: vec![0.4; 17] };
    let ppo = Ppo::new(PpoConfig::humanoid_skill(goal), obs, act, 0)?;
    let policy = snapshot(&ppo, &Default::default());
    let floats: usize = policy.params.iter().map(|p| p.len()).sum();
    let run_id = format!("bench-bcast-{kind:?}-{}", std::process::id());
    let hub = LearnerHub::new(hub_config(&run_id, "Humanoid-v4", &ppo, 1, 1), policy.clone(), Default::default());
    let served = Served::new(hub.clone(), kind == Kind::Shm)?;
    let got: Arc<Mutex<Vec<(u64, Instant)>>> = Arc::new(Mutex::new(Vec::new()));
    let stop = Arc::new(AtomicBool::new(false));
    let mut threads = Vec::new();
    for i in 0..2 {
        let (got, stop, hub, url) = (got.clone(), stop.clone(), hub.clone(), served.url.clone());
        threads.push(std::thread::spawn(move || -> anyhow::Result<()> {
            let mut c = make_carrier(kind, &hub, &url)?;
            c.register(&format!("bcast-{i}"))?;
            let mut want = 1;
            while !stop.load(Ordering::SeqCst) {
                match c.weights(want)? {
                    WeightsReply::Policy(p) => {
                        got.lock().unwrap().push((p.version, Instant::now()));
                        want = p.version + 1;
                    }
                    WeightsReply::NotYet => {}
                    WeightsReply::Finished => break,
                }
            }
            Ok(())
        }));
    }
    // Let both register and settle.
    std::thread::sleep(Duration::from_millis(500));
    let mut lat = Vec::new();
    for v in 1..=count as u64 {
        let p = PolicySnapshot { version: v, ..policy.clone() };
        let t = Instant::now();
        hub.publish(p, v, 0, &[]);
        let deadline = Instant::now() + Duration::from_secs(10);
        loop {
            let done: Vec<Instant> = got.lock().unwrap().iter().filter(|(x, _)| *x == v).map(|(_, t)| *t).collect();
            if done.len() == 2 {
                lat.push(done.iter().map(|d| d.duration_since(t).as_secs_f64() * 1e3).fold(0.0, f64::max));
                break;
            }
            if Instant::now() > deadline {
                bail!("{kind:?}: version {v} did not reach both actors within 10 s");
            }
            std::thread::sleep(Duration::from_micros(50));
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    hub.finish();
    stop.store(true, Ordering::SeqCst);
    for t in threads {
        let _ = t.join();
    }
    drop(served);
    let p90 = {
        let mut v = lat.clone();
        v.sort_by(|a, b| a.total_cmp(b));
        v[(v.len() * 9) / 10 - 1]
    };
    Ok((median(lat), p90, floats))
}

/// gRPC trajectory throughput: MB/s of encoded chunks while pushing Humanoid-sized rollouts.
fn trajectory_mbps(pushes: usize) -> anyhow::Result<(f64, usize)> {
    let (n, t, d, w) = (8usize, 1024usize, 376usize, 17usize);
    let obs = devvfs_core::Space::Box { low: vec![-1e9; d], high: vec![1e9; d] };
    let act = devvfs_core::Space::Box { low: vec![-0.4; w], high: vec![0.4; w] };
    let mut cfg = PpoConfig::lunar_lander_skill();
    cfg.rollout_length = t;
    let ppo = Ppo::new(cfg, obs, act, 0)?;
    let run_id = format!("bench-traj-{}", std::process::id());
    let hub = LearnerHub::new(hub_config(&run_id, "Humanoid-v4", &ppo, n, 1), snapshot(&ppo, &Default::default()), Default::default());
    let served = Served::new(hub.clone(), false)?;
    let mut c = GrpcCarrier::new(&served.url)?;
    let a = c.register("traj")?;
    let k = n * t;
    let mut r = Rollout {
        num_envs: n,
        num_steps: t,
        obs_dim: d,
        obs: (0..k * d).map(|x| (x % 1000) as f32 * 1e-3).collect(),
        actions: Actions::Continuous(vec![0.1; k * w]),
        log_probs: vec![-1.0; k],
        values: vec![0.5; k],
        rewards: vec![1.0; k],
        terminated: vec![false; k],
        truncated: vec![false; k],
        truncation_values: vec![0.0; k],
        last_values: vec![0.0; n],
        policy_version: 0,
        intrinsic: None,
    };
    let bytes: usize = rollout_to_chunks(&r, &[], &ChunkHeader { run_id: run_id.clone(), actor_id: a.actor_id, rollout_seq: 0 }, a.max_chunk_bytes).iter().map(|c| c.encoded_len()).sum();
    let stop = AtomicBool::new(false);
    let mut secs = 0.0;
    for v in 0..pushes as u64 {
        r.policy_version = v;
        let t0 = Instant::now();
        match c.deliver(&r, &[])? {
            Delivery::Accepted { .. } => {}
            other => bail!("trajectory push refused: {other:?}"),
        }
        secs += t0.elapsed().as_secs_f64();
        hub.wait_round(&stop).context("round")?;
        hub.publish(PolicySnapshot { version: v + 1, ..snapshot(&ppo, &Default::default()) }, v + 1, 0, &[]);
    }
    drop(served);
    Ok((bytes as f64 * pushes as f64 / secs / 1e6, bytes))
}

/// The learner's ingest ceiling: `actors` synthetic actors (threads over gRPC, 1 env each)
/// deliver a ready-made rollout for every policy version the moment it is published, with no
/// environment and no inference, so only the learner (carrier, checks, PPO update) limits the
/// rate. Returns the env steps/s it accepted and trained on, and the wall time per update.
fn ingest(cfg: PpoConfig, obs_dim: usize, action: devvfs_core::Space, actors: usize, updates: u64) -> anyhow::Result<(f64, f64)> {
    let obs = devvfs_core::Space::Box { low: vec![-1e9; obs_dim], high: vec![1e9; obs_dim] };
    let t = cfg.rollout_length;
    let mut ppo = Ppo::new(cfg, obs, action.clone(), 0)?;
    let run_id = format!("bench-ingest-{actors}-{}", std::process::id());
    let run = RunConfig { num_envs: 1, total_timesteps: updates * (actors * t) as u64, seed: 0, ..RunConfig::default() };
    let mut state = RunState { run_id: run_id.clone(), env_id: "synthetic".into(), env_config: Default::default(), run, steps: 0, episodes: 0, recent_returns: Vec::new(), next_actor_id: 0, norm: Default::default() };
    let hub = LearnerHub::new(hub_config(&run_id, "synthetic", &ppo, 1, actors), snapshot(&ppo, &Default::default()), hub_init(&ppo, &state));
    let served = Served::new(hub.clone(), false)?;
    let mut threads = Vec::new();
    for i in 0..actors {
        let (url, action) = (served.url.clone(), action.clone());
        threads.push(std::thread::spawn(move || -> anyhow::Result<()> {
            let mut c = GrpcCarrier::new(&url)?;
            c.register(&format!("synthetic-{i}"))?;
            let mut r = synthetic_rollout(obs_dim, &action, t, &mut Rng::new(i as u64));
            loop {
                match c.weights(r.policy_version)? {
                    WeightsReply::Policy(p) => {
                        r.policy_version = p.version;
                        if let Delivery::Rejected { rejection, .. } = c.deliver(&r, &[])? {
                            anyhow::bail!("a synthetic rollout was refused: {rejection:?}");
                        }
                        r.policy_version += 1;
                    }
                    WeightsReply::NotYet => {}
                    WeightsReply::Finished => return Ok(()),
                }
            }
        }));
    }
    let stop = AtomicBool::new(false);
    let t0 = Instant::now();
    run_rounds(&mut ppo, &mut state, &hub, None, 0, &stop, |_| {})?;
    let wall = t0.elapsed().as_secs_f64();
    hub.finish();
    for th in threads {
        th.join().map_err(|_| anyhow::anyhow!("a synthetic actor panicked"))??;
    }
    drop(served);
    Ok((state.steps as f64 / wall, wall / updates as f64))
}

/// The ingest table: Tables C.1 and E.1 (goal dim 12), 1, 2 and 4 synthetic actors.
fn ingest_table(updates: u64) -> anyhow::Result<()> {
    println!("# Learner ingest ceiling: synthetic actors over gRPC (1 env x 1024 steps each), {updates} updates per row\n");
    println!("| network (table) | actors | env steps/s trained | wall per update |");
    println!("|---|---|---|---|");
    let cases = [
        ("LunarLander skill [32,32] (C.1)", PpoConfig::lunar_lander_skill(), 8usize, devvfs_core::Space::Discrete { n: 4 }),
        ("Humanoid skill [256] + goal [32] (E.1)", PpoConfig::humanoid_skill(12), 376 + 12, devvfs_core::Space::Box { low: vec![-0.4; 17], high: vec![0.4; 17] }),
    ];
    for (name, cfg, obs_dim, action) in cases {
        for actors in [1usize, 2, 4] {
            let (sps, per_update) = ingest(cfg.clone(), obs_dim, action.clone(), actors, updates)?;
            println!("| {name} | {actors} | {sps:.0} | {:.0} ms |", per_update * 1e3);
        }
    }
    Ok(())
}

/// Speed of the distributed runtime: end-to-end LunarLander-v3 PPO env steps/s for 1 and 2
/// actors over the in-process, iceoryx2 and gRPC carriers; the Humanoid skill net's weight
/// broadcast to 2 actors; trajectory MB/s over gRPC. Prints a table and one JSON line.
#[derive(Parser)]
#[command(name = "devvfs-bench-runtime", version)]
struct Cli {
    /// Environment steps per end-to-end run (at least 2048)
    #[arg(long, value_name = "N", default_value_t = 16_384, value_parser = clap::value_parser!(u64).range(2048..))]
    steps: u64,
    /// Weight broadcasts timed per carrier (at least 10)
    #[arg(long, value_name = "K", default_value_t = 50, value_parser = RangedU64ValueParser::<usize>::new().range(10..))]
    broadcasts: usize,
    /// Rollout pushes timed for the trajectory rate (at least 1)
    #[arg(long, value_name = "K", default_value_t = 20, value_parser = RangedU64ValueParser::<usize>::new().range(1..))]
    pushes: usize,
    /// ingest: only the learner's ingest ceiling with synthetic actors (--ingest-updates per row)
    #[arg(value_parser = ["ingest"])]
    only: Option<String>,
    /// Updates per row of the ingest table (at least 3)
    #[arg(long, value_name = "N", default_value_t = 12, value_parser = clap::value_parser!(u64).range(3..))]
    ingest_updates: u64,
}

fn main() -> anyhow::Result<()> {
    let Cli { steps, broadcasts, pushes, only, ingest_updates } = Cli::parse();
    if only.is_some() {
        return ingest_table(ingest_updates);
    }
    println!("# LunarLander-v3 PPO (Table C.1: [32,32] tanh, rollout 1024, 1 env per actor), {steps} steps per run; actors are threads running run_actor");
    let mut results = serde_json::Map::new();
    for actors in [1, 2] {
        let mut base = 0.0;
        for kind in [Kind::InProc, Kind::Shm, Kind::Grpc] {
            let (sps, n) = e2e(kind, actors, steps)?;
            if kind == Kind::InProc {
                base = sps;
            }
            println!("e2e {kind:?} actors={actors}: {sps:.0} env steps/s ({n} steps; {:.3}x in-process)", sps / base);
            results.insert(format!("e2e_{kind:?}_{actors}").to_lowercase(), serde_json::json!(sps));
        }
    }
    for kind in [Kind::Grpc, Kind::Shm] {
        let (med, p90, floats) = broadcast(kind, broadcasts)?;
        println!("broadcast {kind:?} Humanoid skill net ({floats} floats, {:.2} MB) to 2 actors: median {med:.3} ms, p90 {p90:.3} ms over {broadcasts}", floats as f64 * 4e-6);
        results.insert(format!("broadcast_ms_{kind:?}").to_lowercase(), serde_json::json!(med));
    }
    let (mbps, bytes) = trajectory_mbps(pushes)?;
    println!("trajectory gRPC: {mbps:.0} MB/s ({:.1} MB rollouts of 8 envs x 1024 steps x obs 376, {pushes} pushes)", bytes as f64 / 1e6);
    results.insert("trajectory_grpc_mb_s".into(), serde_json::json!(mbps));
    println!("{}", serde_json::Value::Object(results));
    Ok(())
}
