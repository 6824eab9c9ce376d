//! The learner's side of every carrier: registered actors and their liveness, the published
//! policy, the bounded inbox of rollouts for the policy version being collected, counters,
//! and the synchronous round ([`LearnerHub::wait_round`]) the PPO loop waits on.

use std::collections::{BTreeMap, VecDeque};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Condvar, Mutex, MutexGuard};
use std::time::{Duration, Instant};

use devvfs_learner::Rollout;
use devvfs_nets::ActorCriticConfig;
use devvfs_proto::v1::{LearnerStatus, RejectionCount, WeightsChunk};
use tokio::sync::watch;

use crate::carrier::Assignment;
use crate::codec::{check_rollout, weights_to_chunks, PolicySnapshot, RolloutSpec};
use crate::error::{RejectKind, Rejection, TransportError};

/// The run a hub serves.
#[derive(Clone, Debug)]
pub struct HubConfig {
    pub run_id: String,
    pub env_id: String,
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
    updates: u64,
    steps: u64,
    last_round_actors: u32,
    finished: bool,
    mean_return: Option<f64>,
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
            updates: init.updates,
            steps: init.steps,
            last_round_actors: 0,
            finished: false,
        };
        let (watch, _) = watch::channel((version, false));
        Arc::new(LearnerHub { spec: config.spec(), config, state: Mutex::new(state), changed: Condvar::new(), watch, returns_pending: Mutex::new(Vec::new()) })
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
            num_envs: c.num_envs,
            rollout_length: c.rollout_length,
            seed: c.seed.wrapping_add(1000u64.wrapping_mul(id)),
            net: c.net.clone(),
            max_chunk_bytes: c.max_chunk_bytes,
            heartbeat_interval: c.heartbeat_interval,
            policy_version: s.policy.version,
        };
        drop(s);
        self.changed.notify_all();
        Ok(a)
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

    /// Takes a complete rollout (every check again, whichever carrier brought it); returns
    /// the policy version being collected for.
    pub fn accept(&self, run_id: &str, actor_id: u64, rollout: Rollout, episode_returns: Vec<f64>) -> Result<u64, Rejection> {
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
        s.inbox.push((actor_id, rollout));
        let v = s.policy.version;
        drop(s);
        self.returns_pending.lock().unwrap_or_else(|e| e.into_inner()).extend(episode_returns);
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
            rejections: s.rejections.iter().map(|(k, &count)| RejectionCount { reason: k.to_proto() as i32, count }).collect(),
            finished: s.finished,
        }
    }
}

fn mean(xs: &VecDeque<f64>) -> Option<f64> {
    (!xs.is_empty()).then(|| xs.iter().sum::<f64>() / xs.len() as f64)
}
