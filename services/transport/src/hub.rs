//! The learner's side of every carrier: registered actors and their liveness, the published
//! policy, the bounded inbox of rollouts for the policy version being collected, counters,
//! the run's artifacts (files served to actors), and the synchronous round
//! ([`LearnerHub::wait_round`]) the PPO loop waits on.

use std::collections::{BTreeMap, BTreeSet, VecDeque};
use std::sync::atomic::{AtomicBool, AtomicU32, AtomicU64, Ordering};
use std::sync::{Arc, Condvar, Mutex, MutexGuard};
use std::time::{Duration, Instant};

use devvfs_core::Rollout;
use devvfs_core::ActorCriticConfig;
use devvfs_proto::v1::{LearnerStatus, RejectionCount, WeightsChunk};
use tokio::sync::watch;

use crate::artifacts::{Artifact, ArtifactInfo};
use crate::carrier::{Assignment, TransitionAck};
use crate::codec::{check_rollout, weights_to_chunks, PolicySnapshot, RolloutSpec};
use crate::error::{RejectKind, Rejection, TransportError};
use crate::transitions::{check_transitions, Ingested, OffPolicyConfig, OffPolicyIngest, QueueError};
use devvfs_core::TransitionBatch;

/// The run a hub serves.
#[derive(Clone, Debug)]
pub struct HubConfig {
    pub run_id: String,
    pub env_id: String,
    /// The environment's keyword arguments as a JSON object; empty: the entry's defaults.
    pub env_config_json: String,
    /// Environments per actor.
    pub num_envs: usize,
    pub rollout_length: usize,
    /// Actor k acts with seed `seed + 1000 * k`.
    pub seed: u64,
    pub net: ActorCriticConfig,
    pub max_chunk_bytes: usize,
    pub heartbeat_interval: Duration,
    /// An actor silent for this long is dropped (its partial work with it).
    pub actor_timeout: Duration,
    pub max_actors: usize,
    /// The first update waits for rollouts of this many actors.
    pub min_actors: usize,
}

impl HubConfig {
    pub fn spec(&self) -> RolloutSpec {
        RolloutSpec {
            num_envs: self.num_envs,
            num_steps: self.rollout_length,
            obs_dim: self.net.obs_dim,
            action: self.net.action.clone(),
            max_chunk_bytes: self.max_chunk_bytes,
            intrinsic: self.net.value_heads > 1,
        }
    }
}

/// Counters a resumed learner continues from.
#[derive(Clone, Debug, Default)]
pub struct HubInit {
    pub next_actor_id: u64,
    pub updates: u64,
    pub steps: u64,
    pub episodes: u64,
    pub recent_returns: Vec<f64>,
}

struct ActorEntry {
    name: String,
    last_seen: Instant,
    delivered: Option<u64>,
    /// Told that the run is over.
    told: bool,
}

struct State {
    next_actor_id: u64,
    actors: BTreeMap<u64, ActorEntry>,
    policy: Arc<PolicySnapshot>,
    encoded: Arc<Vec<WeightsChunk>>,
    inbox: Vec<(u64, Rollout)>,
    recent: VecDeque<f64>,
    episodes: u64,
    rejections: BTreeMap<RejectKind, u64>,
    timed_out: u64,
    /// Actors dropped because their liveness stream broke or ended ([`LearnerHub::disconnect`]).
    disconnected: u64,
    updates: u64,
    steps: u64,
    last_round_actors: u32,
    finished: bool,
    mean_return: Option<f64>,
    /// Actors with a rollout stream open (being assembled by a carrier): at most one each.
    assembling: BTreeSet<u64>,
    metrics: Metrics,
}

/// Window of the rates in the status.
const RATE_WINDOW: Duration = Duration::from_secs(10);

/// Synchronous rounds accept only rollouts of the version being collected for (off-policy
/// runs: their `max_policy_lag`).
pub const ALLOWED_POLICY_LAG: u64 = 0;

/// Observability counters kept under the state lock (updated where the state changes anyway).
struct Metrics {
    /// (when, steps, updates): the hub's start and every publish within [`RATE_WINDOW`].
    samples: VecDeque<(Instant, u64, u64)>,
    accepted: u64,
    last_lag: u64,
    max_lag: u64,
    max_inbox: u32,
    max_assembling: u32,
}

/// Lock-free counters of the carriers' I/O.
#[derive(Default)]
struct IoMetrics {
    bytes_received: AtomicU64,
    inflight_pushes: AtomicU32,
    max_inflight_pushes: AtomicU32,
}

/// One push (a PushRollout call) in progress at a carrier, counted in the status while it
/// lives; [`PushGuard::open_stream`] claims the sending actor's single assembly slot.
pub struct PushGuard<'a> {
    hub: &'a LearnerHub,
    stream_of: Option<u64>,
}

impl PushGuard<'_> {
    /// The checks of [`LearnerHub::precheck`], then claims the actor's one rollout stream: a
    /// second concurrent stream of the same actor is refused (`Duplicate`) before its data is
    /// read, so at most one rollout per registered actor is ever under assembly.
    pub fn open_stream(&mut self, run_id: &str, actor_id: u64, version: u64) -> Result<(), Rejection> {
        if self.stream_of.is_some() {
            return Err(self.hub.record_rejection(Rejection::new(RejectKind::OutOfOrder, "a second rollout in one stream")));
        }
        self.hub.precheck(run_id, actor_id, version)?;
        let mut s = self.hub.lock();
        if !s.assembling.insert(actor_id) {
            let r = Rejection::new(RejectKind::Duplicate, format!("actor {actor_id} already has a rollout stream open"));
            return Err(self.hub.count(&mut s, r));
        }
        s.metrics.max_assembling = s.metrics.max_assembling.max(s.assembling.len() as u32);
        self.stream_of = Some(actor_id);
        Ok(())
    }
}

impl Drop for PushGuard<'_> {
    fn drop(&mut self) {
        self.hub.io.inflight_pushes.fetch_sub(1, Ordering::Relaxed);
        if let Some(id) = self.stream_of.take() {
            self.hub.lock().assembling.remove(&id);
        }
    }
}

/// The rollouts of one synchronous round.
#[derive(Debug)]
pub struct Round {
    /// (actor id, rollout), by actor id.
    pub rollouts: Vec<(u64, Rollout)>,
    /// Returns of the episodes that ended in these rollouts.
    pub episode_returns: Vec<f64>,
}

/// Liveness answer to a heartbeat.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Beat {
    pub policy_version: u64,
    pub known: bool,
    pub finished: bool,
}

pub struct LearnerHub {
    config: HubConfig,
    spec: RolloutSpec,
    state: Mutex<State>,
    changed: Condvar,
    /// (published version, finished) for async waiters.
    watch: watch::Sender<(u64, bool)>,
    returns_pending: Mutex<Vec<f64>>,
    io: IoMetrics,
    /// Accepted rollouts by carrier, indexed by [`Via`].
    via: [AtomicU64; 3],
    /// The same-host shared-memory offer advertised in assignments (service prefix, host id).
    shm_offer: Mutex<Option<(String, String)>>,
    /// Set (once, before serving) for off-policy runs: transitions instead of rollouts.
    off_policy: std::sync::OnceLock<OffPolicyIngest>,
    /// Files served to actors by name (in every assignment's manifest), e.g. skill checkpoints.
    artifacts: Mutex<BTreeMap<String, Artifact>>,
}

/// Which carrier brought a rollout (counted per carrier in the status).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Via {
    InProc = 0,
    Grpc = 1,
    Shm = 2,
}

impl LearnerHub {
    pub fn new(config: HubConfig, policy: PolicySnapshot, init: HubInit) -> Arc<Self> {
        let encoded = Arc::new(weights_to_chunks(&config.run_id, &policy, config.max_chunk_bytes));
        let version = policy.version;
        let mut recent: VecDeque<f64> = init.recent_returns.into_iter().collect();
        while recent.len() > 100 {
            recent.pop_front();
        }
        let state = State {
            next_actor_id: init.next_actor_id,
            actors: BTreeMap::new(),
            policy: Arc::new(policy),
            encoded,
            inbox: Vec::new(),
            mean_return: mean(&recent),
            recent,
            episodes: init.episodes,
            rejections: BTreeMap::new(),
            timed_out: 0,
            disconnected: 0,
            updates: init.updates,
            steps: init.steps,
            last_round_actors: 0,
            finished: false,
            assembling: BTreeSet::new(),
            metrics: Metrics {
                samples: VecDeque::from([(Instant::now(), init.steps, init.updates)]),
                accepted: 0,
                last_lag: 0,
                max_lag: 0,
                max_inbox: 0,
                max_assembling: 0,
            },
        };
        let (watch, _) = watch::channel((version, false));
        Arc::new(LearnerHub {
            spec: config.spec(),
            config,
            state: Mutex::new(state),
            changed: Condvar::new(),
            watch,
            returns_pending: Mutex::new(Vec::new()),
            io: IoMetrics::default(),
            via: Default::default(),
            shm_offer: Mutex::new(None),
            off_policy: std::sync::OnceLock::new(),
            artifacts: Mutex::new(BTreeMap::new()),
        })
    }

    pub fn config(&self) -> &HubConfig {
        &self.config
    }

    fn lock(&self) -> MutexGuard<'_, State> {
        // A panic while holding the lock cannot leave State half-updated in a way that matters
        // more than stopping; take the data either way.
        self.state.lock().unwrap_or_else(|e| e.into_inner())
    }

    fn reap(&self, s: &mut State) {
        let now = Instant::now();
        let timeout = self.config.actor_timeout;
        let dead: Vec<u64> = s.actors.iter().filter(|(_, a)| now.duration_since(a.last_seen) > timeout).map(|(&id, _)| id).collect();
        for id in dead {
            if let Some(a) = s.actors.remove(&id) {
                s.timed_out += 1;
                tracing::warn!(actor = id, name = %a.name, timeout_s = timeout.as_secs_f64(), "actor timed out; carrying on without it");
            }
        }
    }

    fn count(&self, s: &mut State, r: Rejection) -> Rejection {
        *s.rejections.entry(r.kind).or_insert(0) += 1;
        tracing::warn!(kind = ?r.kind, detail = %r.detail, "rejected a rollout");
        r
    }

    /// Starts counting one push in progress (until the guard drops).
    pub fn push_started(&self) -> PushGuard<'_> {
        let n = self.io.inflight_pushes.fetch_add(1, Ordering::Relaxed) + 1;
        self.io.max_inflight_pushes.fetch_max(n, Ordering::Relaxed);
        PushGuard { hub: self, stream_of: None }
    }

    /// Counts bytes a carrier received (encoded chunks, refused ones included).
    pub fn note_bytes(&self, n: usize) {
        self.io.bytes_received.fetch_add(n as u64, Ordering::Relaxed);
    }

    /// The name a registered actor gave (for logs).
    pub fn actor_name(&self, actor_id: u64) -> Option<String> {
        self.lock().actors.get(&actor_id).map(|a| a.name.clone())
    }

    /// Counts a rejection found outside the hub (by a carrier's decoder).
    pub fn record_rejection(&self, r: Rejection) -> Rejection {
        let mut s = self.lock();
        self.count(&mut s, r)
    }

    pub fn register(&self, run_id: &str, name: &str, protocol_version: u32) -> Result<Assignment, TransportError> {
        if !run_id.is_empty() && run_id != self.config.run_id {
            return Err(TransportError::Refused(format!("this learner serves run {:?}, not {run_id:?}", self.config.run_id)));
        }
        if protocol_version != devvfs_proto::PROTOCOL_VERSION {
            return Err(TransportError::Refused(format!("protocol revision {protocol_version}, this learner speaks {}", devvfs_proto::PROTOCOL_VERSION)));
        }
        let mut s = self.lock();
        self.reap(&mut s);
        if s.actors.len() >= self.config.max_actors {
            return Err(TransportError::Unavailable(format!("the learner has its maximum of {} actors", self.config.max_actors)));
        }
        let id = s.next_actor_id;
        s.next_actor_id += 1;
        s.actors.insert(id, ActorEntry { name: name.chars().take(128).collect(), last_seen: Instant::now(), delivered: None, told: false });
        tracing::info!(actor = id, name, live = s.actors.len(), "actor registered");
        let c = &self.config;
        let a = Assignment {
            run_id: c.run_id.clone(),
            actor_id: id,
            env_id: c.env_id.clone(),
            env_config_json: c.env_config_json.clone(),
            num_envs: c.num_envs,
            rollout_length: c.rollout_length,
            seed: c.seed.wrapping_add(1000u64.wrapping_mul(id)),
            net: c.net.clone(),
            max_chunk_bytes: c.max_chunk_bytes,
            heartbeat_interval: c.heartbeat_interval,
            policy_version: s.policy.version,
            off_policy: self.off_policy.get().map(|o| o.assignment()),
            artifacts: self.artifacts(),
        };
        drop(s);
        self.changed.notify_all();
        Ok(a)
    }

    /// Drops `actor_id` from the run at once (its carrier saw its liveness stream break or
    /// end: the process or its connection is gone), so a synchronous round no longer waits
    /// for it (a rollout it delivered in full still counts, as after a timeout). False if the
    /// hub no longer knew it.
    pub fn disconnect(&self, actor_id: u64, why: &str) -> bool {
        let mut s = self.lock();
        let Some(a) = s.actors.remove(&actor_id) else { return false };
        s.disconnected += 1;
        let (live, finished) = (s.actors.len(), s.finished);
        drop(s);
        if finished {
            tracing::debug!(actor = actor_id, name = %a.name, why, "actor left after the run's end");
        } else {
            tracing::warn!(actor = actor_id, name = %a.name, live, why, "actor disconnected; carrying on without it");
        }
        self.changed.notify_all();
        true
    }

    /// Marks an actor alive; false if the hub does not know it.
    pub fn touch(&self, actor_id: u64) -> bool {
        let mut s = self.lock();
        match s.actors.get_mut(&actor_id) {
            Some(a) => {
                a.last_seen = Instant::now();
                true
            }
            None => false,
        }
    }

    pub fn heartbeat(&self, run_id: &str, actor_id: u64) -> Beat {
        let known = run_id == self.config.run_id && self.touch(actor_id);
        let s = self.lock();
        Beat { policy_version: s.policy.version, known, finished: s.finished }
    }

    /// The published policy and its encoded chunks.
    pub fn policy(&self) -> (Arc<PolicySnapshot>, Arc<Vec<WeightsChunk>>) {
        let s = self.lock();
        (s.policy.clone(), s.encoded.clone())
    }

    pub fn finished(&self) -> bool {
        self.lock().finished
    }

    /// (published version, finished), updated on every publish and at the end.
    pub fn subscribe(&self) -> watch::Receiver<(u64, bool)> {
        self.watch.subscribe()
    }

    /// Waits (blocking) up to `timeout` for a policy of at least `min_version`; `Ok(None)` on
    /// timeout, `Err(())` when the run is over.
    pub fn wait_policy(&self, min_version: u64, timeout: Duration) -> Result<Option<Arc<PolicySnapshot>>, ()> {
        let deadline = Instant::now() + timeout;
        let mut s = self.lock();
        loop {
            if s.finished {
                return Err(());
            }
            if s.policy.version >= min_version {
                return Ok(Some(s.policy.clone()));
            }
            let now = Instant::now();
            if now >= deadline {
                return Ok(None);
            }
            s = self.changed.wait_timeout(s, deadline - now).map(|(g, _)| g).unwrap_or_else(|e| e.into_inner().0);
        }
    }

    /// Cheap checks before a rollout's data is read: run, actor, policy version.
    pub fn precheck(&self, run_id: &str, actor_id: u64, version: u64) -> Result<(), Rejection> {
        let mut s = self.lock();
        let r = if run_id != self.config.run_id {
            Rejection::new(RejectKind::UnknownRun, format!("run {run_id:?}; this learner serves {:?}", self.config.run_id))
        } else if let Some(a) = s.actors.get_mut(&actor_id) {
            a.last_seen = Instant::now();
            let delivered = a.delivered;
            if version != s.policy.version {
                Rejection::new(RejectKind::StaleVersion, format!("collected under policy {version}, the learner collects for {}", s.policy.version))
            } else if delivered == Some(version) {
                Rejection::new(RejectKind::Duplicate, format!("actor {actor_id} already delivered for policy {version}"))
            } else {
                return Ok(());
            }
        } else {
            Rejection::new(RejectKind::UnknownActor, format!("actor {actor_id} is not registered (timed out?)"))
        };
        Err(self.count(&mut s, r))
    }

    /// [`LearnerHub::accept_via`] for the in-process carrier.
    pub fn accept(&self, run_id: &str, actor_id: u64, rollout: Rollout, episode_returns: Vec<f64>) -> Result<u64, Rejection> {
        self.accept_via(Via::InProc, run_id, actor_id, rollout, episode_returns)
    }

    /// Advertises (or, with `None`, withdraws) same-host shared memory: (service prefix, host id).
    pub fn set_shm_offer(&self, offer: Option<(String, String)>) {
        *self.shm_offer.lock().unwrap_or_else(|e| e.into_inner()) = offer;
    }

    /// Makes this an off-policy run's hub (DDQN): actors deliver transitions into a bounded
    /// ingestion queue instead of rollouts. Call once, before serving; `epsilon` is the first
    /// one actors are told.
    pub fn set_off_policy(&self, config: OffPolicyConfig, epsilon: f64) -> Result<(), TransportError> {
        let ingest = OffPolicyIngest::new(config, self.config.net.obs_dim, self.config.max_chunk_bytes, epsilon);
        self.off_policy.set(ingest).map_err(|_| TransportError::Refused("the hub is already an off-policy hub".into()))
    }

    /// The off-policy part (queue, epsilon, counts), if this is an off-policy run.
    pub fn off_policy(&self) -> Option<&OffPolicyIngest> {
        self.off_policy.get()
    }

    /// Cheap checks before transitions are read: run, actor, policy lag.
    pub fn precheck_transitions(&self, run_id: &str, actor_id: u64, version: u64) -> Result<(), Rejection> {
        let max_lag = self.off_policy.get().map(|o| o.config.max_policy_lag).unwrap_or(0);
        let mut s = self.lock();
        let current = s.policy.version;
        let r = if run_id != self.config.run_id {
            Rejection::new(RejectKind::UnknownRun, format!("run {run_id:?}; this learner serves {:?}", self.config.run_id))
        } else if let Some(a) = s.actors.get_mut(&actor_id) {
            a.last_seen = Instant::now();
            if version > current {
                Rejection::new(RejectKind::StaleVersion, format!("policy {version} was never published (newest {current})"))
            } else if current - version > max_lag {
                Rejection::new(RejectKind::StaleVersion, format!("collected under policy {version}, {} behind the newest {current} (limit {max_lag})", current - version))
            } else {
                return Ok(());
            }
        } else {
            Rejection::new(RejectKind::UnknownActor, format!("actor {actor_id} is not registered (timed out?)"))
        };
        Err(self.count(&mut s, r))
    }

    /// Takes transitions into the ingestion queue (every check, whichever carrier brought
    /// them), waiting up to the configured time while it is full ([`TransportError::Unavailable`]
    /// after that: retry later).
    pub fn accept_transitions(&self, run_id: &str, actor_id: u64, batch: TransitionBatch) -> Result<TransitionAck, TransportError> {
        let o = self.off_policy.get().ok_or_else(|| TransportError::Refused("this learner's run takes rollouts, not transitions".into()))?;
        let ack = |result: Result<(), Rejection>, finished: bool| TransitionAck { result, current_version: self.policy().0.version, epsilon: o.epsilon(), finished };
        if self.finished() {
            return Ok(ack(Ok(()), true));
        }
        if let Err(r) = self.precheck_transitions(run_id, actor_id, batch.policy_version) {
            return Ok(ack(Err(r), false));
        }
        if let Err(r) = check_transitions(&o.spec, &batch) {
            return Ok(ack(Err(self.record_rejection(r)), false));
        }
        match o.queue.push(Ingested { actor_id, batch }, o.config.push_wait) {
            Ok(()) => Ok(ack(Ok(()), false)),
            Err(QueueError::Closed) => Ok(ack(Ok(()), true)),
            Err(QueueError::Full) => Err(TransportError::Unavailable(format!("the learner's ingestion queue stayed full for {:?}", o.config.push_wait))),
        }
    }

    /// Serves `data` to actors as artifact `name` (in the manifest of every assignment made
    /// from now on: add them before serving); a name may be added once.
    pub fn add_artifact(&self, name: &str, data: prost::bytes::Bytes) -> Result<ArtifactInfo, TransportError> {
        let a = Artifact::new(name, data)?;
        let info = a.info.clone();
        let mut all = self.artifacts.lock().unwrap_or_else(|e| e.into_inner());
        if all.contains_key(name) {
            return Err(TransportError::Refused(format!("artifact {name:?} is already served (two skills of one name?)")));
        }
        all.insert(name.to_string(), a);
        Ok(info)
    }

    /// The manifest of the artifacts served, by name.
    pub fn artifacts(&self) -> Vec<ArtifactInfo> {
        self.artifacts.lock().unwrap_or_else(|e| e.into_inner()).values().map(|a| a.info.clone()).collect()
    }

    /// Artifact `name` for a registered actor of this run (and marks it alive):
    /// [`TransportError::UnknownActor`] for another run or an unregistered actor,
    /// [`TransportError::Refused`] for a name not served.
    pub fn artifact(&self, run_id: &str, actor_id: u64, name: &str) -> Result<Artifact, TransportError> {
        if run_id != self.config.run_id || !self.touch(actor_id) {
            return Err(TransportError::UnknownActor);
        }
        let all = self.artifacts.lock().unwrap_or_else(|e| e.into_inner());
        all.get(name).cloned().ok_or_else(|| {
            let served: Vec<&str> = all.keys().map(String::as_str).collect();
            TransportError::Refused(format!("no artifact named {name:?}; this run serves {served:?}"))
        })
    }

    /// The shared-memory offer for assignments, if any.
    pub fn shm_offer(&self) -> Option<(String, String)> {
        self.shm_offer.lock().unwrap_or_else(|e| e.into_inner()).clone()
    }

    /// Accepted rollouts brought by `via`.
    pub fn rollouts_via(&self, via: Via) -> u64 {
        self.via[via as usize].load(Ordering::Relaxed)
    }

    /// Takes a complete rollout (every check again, whichever carrier brought it); returns
    /// the policy version being collected for. Counted for carrier `via` when accepted.
    pub fn accept_via(&self, via: Via, run_id: &str, actor_id: u64, rollout: Rollout, episode_returns: Vec<f64>) -> Result<u64, Rejection> {
        self.precheck(run_id, actor_id, rollout.policy_version)?;
        if let Err(r) = check_rollout(&self.spec, &rollout, &episode_returns) {
            return Err(self.record_rejection(r));
        }
        let mut s = self.lock();
        // The version may have moved while the data was checked.
        if rollout.policy_version != s.policy.version {
            let r = Rejection::new(RejectKind::StaleVersion, format!("collected under policy {}, the learner collects for {}", rollout.policy_version, s.policy.version));
            return Err(self.count(&mut s, r));
        }
        let Some(a) = s.actors.get_mut(&actor_id) else {
            let r = Rejection::new(RejectKind::UnknownActor, format!("actor {actor_id} timed out"));
            return Err(self.count(&mut s, r));
        };
        if a.delivered == Some(rollout.policy_version) {
            let r = Rejection::new(RejectKind::Duplicate, format!("actor {actor_id} already delivered for policy {}", rollout.policy_version));
            return Err(self.count(&mut s, r));
        }
        a.delivered = Some(rollout.policy_version);
        let lag = s.policy.version.saturating_sub(rollout.policy_version);
        tracing::debug!(actor = actor_id, version = rollout.policy_version, lag, "accepted a rollout");
        s.inbox.push((actor_id, rollout));
        let (v, depth) = (s.policy.version, s.inbox.len() as u32);
        let m = &mut s.metrics;
        m.accepted += 1;
        m.last_lag = lag;
        m.max_lag = m.max_lag.max(lag);
        m.max_inbox = m.max_inbox.max(depth);
        drop(s);
        self.returns_pending.lock().unwrap_or_else(|e| e.into_inner()).extend(episode_returns);
        self.via[via as usize].fetch_add(1, Ordering::Relaxed);
        self.changed.notify_all();
        Ok(v)
    }

    /// Waits for the round of the current policy version: complete when every live actor has
    /// delivered (actors silent for `actor_timeout` are dropped meanwhile) and, before the first
    /// update, at least `min_actors` did. `None` once `stop` is set.
    pub fn wait_round(&self, stop: &AtomicBool) -> Option<Round> {
        let mut s = self.lock();
        let mut last_log = Instant::now();
        loop {
            if stop.load(Ordering::SeqCst) {
                return None;
            }
            self.reap(&mut s);
            let v = s.policy.version;
            let all_in = s.actors.values().all(|a| a.delivered == Some(v));
            let enough = s.updates > 0 || s.inbox.len() >= self.config.min_actors.max(1);
            if !s.inbox.is_empty() && all_in && enough {
                let mut rollouts = std::mem::take(&mut s.inbox);
                rollouts.sort_by_key(|(id, _)| *id);
                s.last_round_actors = rollouts.len() as u32;
                drop(s);
                let episode_returns = std::mem::take(&mut *self.returns_pending.lock().unwrap_or_else(|e| e.into_inner()));
                return Some(Round { rollouts, episode_returns });
            }
            if last_log.elapsed() > Duration::from_secs(10) {
                last_log = Instant::now();
                tracing::info!(version = v, live = s.actors.len(), delivered = s.inbox.len(), "waiting for rollouts");
            }
            s = self.changed.wait_timeout(s, Duration::from_millis(50)).map(|(g, _)| g).unwrap_or_else(|e| e.into_inner().0);
        }
    }

    /// Publishes the policy after an update (and the counters that go with it).
    pub fn publish(&self, policy: PolicySnapshot, updates: u64, steps: u64, episode_returns: &[f64]) {
        let encoded = Arc::new(weights_to_chunks(&self.config.run_id, &policy, self.config.max_chunk_bytes));
        let v = policy.version;
        let mut s = self.lock();
        s.policy = Arc::new(policy);
        s.encoded = encoded;
        s.inbox.clear();
        s.updates = updates;
        s.steps = steps;
        s.episodes += episode_returns.len() as u64;
        for &r in episode_returns {
            s.recent.push_back(r);
            if s.recent.len() > 100 {
                s.recent.pop_front();
            }
        }
        s.mean_return = mean(&s.recent);
        let now = Instant::now();
        let samples = &mut s.metrics.samples;
        samples.push_back((now, steps, updates));
        while samples.len() > 2 && (now.duration_since(samples[1].0) > RATE_WINDOW || samples.len() > 4096) {
            samples.pop_front();
        }
        drop(s);
        self.watch.send_replace((v, false));
        self.changed.notify_all();
    }

    /// Ends the run: actors asking for weights are told to stop.
    pub fn finish(&self) {
        let mut s = self.lock();
        s.finished = true;
        let v = s.policy.version;
        drop(s);
        self.watch.send_replace((v, true));
        self.changed.notify_all();
    }

    /// Wakes `wait_round` and `wait_policy` (after setting a stop flag).
    pub fn wake(&self) {
        self.changed.notify_all();
    }

    /// Notes that an actor heard the run is over.
    pub fn mark_told(&self, actor_id: u64) {
        if let Some(a) = self.lock().actors.get_mut(&actor_id) {
            a.told = true;
        }
    }

    /// Live actors not yet told that the run is over.
    pub fn untold_actors(&self) -> usize {
        let mut s = self.lock();
        self.reap(&mut s);
        s.actors.values().filter(|a| !a.told).count()
    }

    pub fn live_actors(&self) -> usize {
        let mut s = self.lock();
        self.reap(&mut s);
        s.actors.len()
    }

    /// Mean return of the last (up to) 100 reported episodes, and their total count.
    pub fn returns(&self) -> (Option<f64>, u64, Vec<f64>) {
        let s = self.lock();
        (s.mean_return, s.episodes, s.recent.iter().copied().collect())
    }

    pub fn next_actor_id(&self) -> u64 {
        self.lock().next_actor_id
    }

    pub fn rejections(&self) -> BTreeMap<RejectKind, u64> {
        self.lock().rejections.clone()
    }

    pub fn status(&self) -> LearnerStatus {
        let mut s = self.lock();
        self.reap(&mut s);
        LearnerStatus {
            run_id: self.config.run_id.clone(),
            env_id: self.config.env_id.clone(),
            policy_version: s.policy.version,
            updates: s.updates,
            steps: s.steps,
            live_actors: s.actors.len() as u32,
            mean_return: s.mean_return.unwrap_or(f64::NAN),
            episodes: s.episodes,
            last_round_actors: s.last_round_actors,
            actors_timed_out: s.timed_out,
            actors_disconnected: s.disconnected,
            rejections: s.rejections.iter().map(|(k, &count)| RejectionCount { reason: k.to_proto() as i32, count }).collect(),
            finished: s.finished,
            env_steps_per_s: rate(s.steps, s.metrics.samples.front().map(|x| (x.0, x.1))),
            updates_per_s: rate(s.updates, s.metrics.samples.front().map(|x| (x.0, x.2))),
            inbox_depth: s.inbox.len() as u32,
            assembling_streams: s.assembling.len() as u32,
            inflight_pushes: self.io.inflight_pushes.load(Ordering::Relaxed),
            last_policy_lag: s.metrics.last_lag,
            max_policy_lag: s.metrics.max_lag,
            allowed_policy_lag: self.off_policy.get().map_or(ALLOWED_POLICY_LAG, |o| o.config.max_policy_lag),
            bytes_received: self.io.bytes_received.load(Ordering::Relaxed),
            rollouts_accepted: s.metrics.accepted,
            max_inbox_depth: s.metrics.max_inbox,
            max_assembling_streams: s.metrics.max_assembling,
            max_inflight_pushes: self.io.max_inflight_pushes.load(Ordering::Relaxed),
            rollouts_inproc: self.rollouts_via(Via::InProc),
            rollouts_grpc: self.rollouts_via(Via::Grpc),
            rollouts_shm: self.rollouts_via(Via::Shm),
            ..Default::default()
        }
    }
}

/// Per second from `base` (when, count) until now; 0 without a base or time.
fn rate(now_count: u64, base: Option<(Instant, u64)>) -> f64 {
    let Some((t, c)) = base else { return 0.0 };
    let dt = t.elapsed().as_secs_f64();
    if dt <= 0.0 {
        return 0.0;
    }
    now_count.saturating_sub(c) as f64 / dt
}

fn mean(xs: &VecDeque<f64>) -> Option<f64> {
    (!xs.is_empty()).then(|| xs.iter().sum::<f64>() / xs.len() as f64)
}
