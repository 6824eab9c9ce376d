//! Off-policy transitions (DDQN's one-step transitions, a selector's SMDP option transitions
//! with their tau) on the wire and into the learner: [`TransitionBatch`] (owned, what an actor
//! collects), its validated `TransitionChunk` codec ([`transitions_to_chunks`],
//! [`chunk_to_transitions`], the same [`check_transitions`] for every carrier), and the bounded
//! ingestion queue ([`TransitionQueue`]) between the carriers and the learner's replay: when it
//! is full, pushes wait (backpressure), so memory stays bounded.

use std::collections::{BTreeMap, VecDeque};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Condvar, Mutex, MutexGuard};
use std::time::{Duration, Instant};

use devvfs_core::TransitionBatch;
use devvfs_core::NetConfig;
use devvfs_proto::v1::{Dtype, Tensor, TransitionChunk};
use prost::Message;

use crate::codec::{bool_tensor, f32_tensor, u32_tensor};
use crate::error::{RejectKind, Rejection};

/// What the learner expects of every transition of a run.
#[derive(Clone, Debug, PartialEq)]
pub struct TransitionSpec {
    pub obs_dim: usize,
    pub n_actions: usize,
    /// Largest encoded chunk accepted, bytes.
    pub max_chunk_bytes: usize,
}

fn reject(kind: RejectKind, detail: String) -> Rejection {
    Rejection::new(kind, detail)
}

/// The same checks whichever carrier brought the batch: widths, action range, tau >= 1,
/// finite numbers, plausible episode returns.
pub fn check_transitions(spec: &TransitionSpec, b: &TransitionBatch) -> Result<(), Rejection> {
    let (k, d) = (b.len(), spec.obs_dim);
    if b.obs_dim != d {
        return Err(reject(RejectKind::BadShape, format!("obs_dim {}, the run's is {d}", b.obs_dim)));
    }
    if k == 0 {
        return Err(reject(RejectKind::BadShape, "no transitions".into()));
    }
    let lens = [b.rewards.len(), b.terminated.len(), b.truncated.len(), b.taus.len()];
    if b.obs.len() != k * d || b.next_obs.len() != k * d || lens.iter().any(|&l| l != k) {
        return Err(reject(RejectKind::BadShape, format!("arrays of {} / {} / {lens:?} values for {k} transitions of width {d}", b.obs.len(), b.next_obs.len())));
    }
    if let Some(i) = b.actions.iter().position(|&a| a as usize >= spec.n_actions) {
        return Err(reject(RejectKind::BadShape, format!("actions[{i}] = {} is outside 0..{}", b.actions[i], spec.n_actions)));
    }
    if let Some(i) = b.taus.iter().position(|&t| t == 0) {
        return Err(reject(RejectKind::BadShape, format!("tau[{i}] is 0 (at least 1)")));
    }
    for (name, v) in [("obs", &b.obs), ("rewards", &b.rewards), ("next_obs", &b.next_obs)] {
        if let Some(i) = v.iter().position(|x| !x.is_finite()) {
            return Err(reject(RejectKind::NonFinite, format!("{name}[{i}] is {}", v[i])));
        }
    }
    if b.episode_returns.len() > k {
        return Err(reject(RejectKind::BadShape, format!("{} episode returns for {k} transitions", b.episode_returns.len())));
    }
    if let Some(i) = b.episode_returns.iter().position(|x| !x.is_finite()) {
        return Err(reject(RejectKind::NonFinite, format!("episode_returns[{i}] is {}", b.episode_returns[i])));
    }
    Ok(())
}

/// The batch as chunks of at most about `max_chunk_bytes` each (at least one transition per
/// chunk), numbered from `first_seq`; the last carries the episode returns.
pub fn transitions_to_chunks(b: &TransitionBatch, run_id: &str, actor_id: u64, first_seq: u64, max_chunk_bytes: usize) -> Vec<TransitionChunk> {
    let (k, d) = (b.len(), b.obs_dim);
    let per = 8 * d + 4 + 4 + 4 + 2 + 16;
    let reserve = 1024 + 9 * b.episode_returns.len();
    let per_chunk = (max_chunk_bytes.saturating_sub(reserve) / per).clamp(1, k.max(1));
    let n = k.div_ceil(per_chunk).max(1);
    (0..n)
        .map(|c| {
            let (s, e) = (c * per_chunk, ((c + 1) * per_chunk).min(k));
            let m = e - s;
            let rows = |v: &[f32]| f32_tensor(&[m, d], v.get(s * d..e * d).unwrap_or(&[]));
            TransitionChunk {
                run_id: run_id.to_string(),
                actor_id,
                policy_version: b.policy_version,
                chunk_seq: first_seq + c as u64,
                num_transitions: m as u32,
                obs_dim: d as u32,
                obs: Some(rows(&b.obs)),
                actions: Some(u32_tensor(&[m], b.actions.get(s..e).unwrap_or(&[]))),
                rewards: Some(f32_tensor(&[m], b.rewards.get(s..e).unwrap_or(&[]))),
                next_obs: Some(rows(&b.next_obs)),
                terminated: Some(bool_tensor(&[m], b.terminated.get(s..e).unwrap_or(&[]))),
                truncated: Some(bool_tensor(&[m], b.truncated.get(s..e).unwrap_or(&[]))),
                tau: Some(u32_tensor(&[m], b.taus.get(s..e).unwrap_or(&[]))),
                episode_returns: if c + 1 == n { b.episode_returns.clone() } else { Vec::new() },
            }
        })
        .collect()
}

/// Checks dtype, shape and byte count of a tensor; returns its bytes.
fn bytes<'a>(t: Option<&'a Tensor>, field: &str, dtype: Dtype, shape: &[usize]) -> Result<&'a [u8], Rejection> {
    let t = t.ok_or_else(|| reject(RejectKind::BadShape, format!("{field} is missing")))?;
    if t.dtype != dtype as i32 {
        let got = Dtype::try_from(t.dtype).map(|d| d.as_str_name().to_string()).unwrap_or_else(|_| t.dtype.to_string());
        return Err(reject(RejectKind::BadDtype, format!("{field} has dtype {got}, expected {}", dtype.as_str_name())));
    }
    let want: Vec<u64> = shape.iter().map(|&s| s as u64).collect();
    if t.shape != want {
        return Err(reject(RejectKind::BadShape, format!("{field} has shape {:?}, expected {shape:?}", t.shape)));
    }
    let width = if dtype == Dtype::Bool { 1 } else { 4 };
    let n = shape.iter().product::<usize>() * width;
    if t.data.len() != n {
        return Err(reject(RejectKind::BadShape, format!("{field} has {} bytes, its shape {shape:?} needs {n}", t.data.len())));
    }
    Ok(&t.data)
}

fn f32s(t: Option<&Tensor>, field: &str, shape: &[usize]) -> Result<Vec<f32>, Rejection> {
    Ok(bytes(t, field, Dtype::F32, shape)?.chunks_exact(4).map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]])).collect())
}

fn u32s(t: Option<&Tensor>, field: &str, shape: &[usize]) -> Result<Vec<u32>, Rejection> {
    Ok(bytes(t, field, Dtype::U32, shape)?.chunks_exact(4).map(|c| u32::from_le_bytes([c[0], c[1], c[2], c[3]])).collect())
}

fn bools(t: Option<&Tensor>, field: &str, shape: &[usize]) -> Result<Vec<bool>, Rejection> {
    let b = bytes(t, field, Dtype::Bool, shape)?;
    if let Some(i) = b.iter().position(|&x| x > 1) {
        return Err(reject(RejectKind::BadDtype, format!("{field}[{i}] is {}, not a bool (0 or 1)", b[i])));
    }
    Ok(b.iter().map(|&x| x == 1).collect())
}

/// Decodes and checks one chunk (size, dtypes, shapes, then [`check_transitions`]).
pub fn chunk_to_transitions(spec: &TransitionSpec, c: &TransitionChunk) -> Result<TransitionBatch, Rejection> {
    let size = c.encoded_len();
    if size > spec.max_chunk_bytes {
        return Err(reject(RejectKind::Oversized, format!("chunk of {size} bytes, the limit is {}", spec.max_chunk_bytes)));
    }
    let (k, d) = (c.num_transitions as usize, spec.obs_dim);
    if c.obs_dim as usize != d {
        return Err(reject(RejectKind::BadShape, format!("obs_dim {}, the run's is {d}", c.obs_dim)));
    }
    if k == 0 {
        return Err(reject(RejectKind::BadShape, "a chunk of no transitions".into()));
    }
    let b = TransitionBatch {
        obs_dim: d,
        policy_version: c.policy_version,
        obs: f32s(c.obs.as_ref(), "obs", &[k, d])?,
        actions: u32s(c.actions.as_ref(), "actions", &[k])?,
        rewards: f32s(c.rewards.as_ref(), "rewards", &[k])?,
        next_obs: f32s(c.next_obs.as_ref(), "next_obs", &[k, d])?,
        terminated: bools(c.terminated.as_ref(), "terminated", &[k])?,
        truncated: bools(c.truncated.as_ref(), "truncated", &[k])?,
        taus: u32s(c.tau.as_ref(), "tau", &[k])?,
        episode_returns: c.episode_returns.clone(),
    };
    check_transitions(spec, &b)?;
    Ok(b)
}

// ---- the learner's side ----

/// What an actor of an off-policy run is told at registration.
#[derive(Clone, Debug, PartialEq)]
pub struct OffPolicyAssignment {
    /// The Q-network the published weights are for.
    pub q_net: NetConfig,
    /// Epsilon to act with now.
    pub epsilon: f64,
    /// Environment steps per environment between two deliveries.
    pub push_steps: usize,
    /// Transitions of a policy older than `published - max_policy_lag` are refused.
    pub max_policy_lag: u64,
    /// A selector run's skills and option layer as JSON (empty: a flat run); opaque here.
    pub selector_json: String,
}

/// An off-policy run's settings on the hub.
#[derive(Clone, Debug, PartialEq)]
pub struct OffPolicyConfig {
    pub q_net: NetConfig,
    pub n_actions: usize,
    pub push_steps: usize,
    pub max_policy_lag: u64,
    /// Transitions the ingestion queue holds at most.
    pub queue_capacity: usize,
    /// How long a push waits for room in a full queue before the carrier answers "busy".
    pub push_wait: Duration,
    /// A selector run's skills and option layer as JSON (empty: a flat run), told to actors.
    pub selector_json: String,
}

/// One delivery in the ingestion queue.
#[derive(Debug)]
pub struct Ingested {
    pub actor_id: u64,
    pub batch: TransitionBatch,
}

/// Why a push did not make it into the queue (not a rejection of the data).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum QueueError {
    /// Still full after the wait: try again later.
    Full,
    Closed,
}

struct QState {
    items: VecDeque<Ingested>,
    held: usize,
    closed: bool,
}

/// A bounded FIFO of transition batches, counted in transitions. Producers wait while it is
/// full; a batch larger than the capacity still goes into an empty queue (so none starves).
pub struct TransitionQueue {
    capacity: usize,
    state: Mutex<QState>,
    not_full: Condvar,
    not_empty: Condvar,
}

impl TransitionQueue {
    pub fn new(capacity: usize) -> Self {
        TransitionQueue { capacity: capacity.max(1), state: Mutex::new(QState { items: VecDeque::new(), held: 0, closed: false }), not_full: Condvar::new(), not_empty: Condvar::new() }
    }

    fn lock(&self) -> MutexGuard<'_, QState> {
        self.state.lock().unwrap_or_else(|e| e.into_inner())
    }

    pub fn capacity(&self) -> usize {
        self.capacity
    }

    /// Transitions waiting.
    pub fn held(&self) -> usize {
        self.lock().held
    }

    /// Adds a batch, waiting up to `wait` for room.
    pub fn push(&self, item: Ingested, wait: Duration) -> Result<(), QueueError> {
        let deadline = Instant::now() + wait;
        let k = item.batch.len();
        let mut s = self.lock();
        loop {
            if s.closed {
                return Err(QueueError::Closed);
            }
            if s.held == 0 || s.held + k <= self.capacity {
                s.held += k;
                s.items.push_back(item);
                drop(s);
                self.not_empty.notify_one();
                return Ok(());
            }
            let now = Instant::now();
            if now >= deadline {
                return Err(QueueError::Full);
            }
            s = self.not_full.wait_timeout(s, deadline - now).map(|(g, _)| g).unwrap_or_else(|e| e.into_inner().0);
        }
    }

    /// The oldest batch, waiting up to `wait` for one.
    pub fn pop(&self, wait: Duration) -> Option<Ingested> {
        let deadline = Instant::now() + wait;
        let mut s = self.lock();
        loop {
            if let Some(it) = s.items.pop_front() {
                s.held -= it.batch.len();
                drop(s);
                self.not_full.notify_all();
                return Some(it);
            }
            let now = Instant::now();
            if s.closed || now >= deadline {
                return None;
            }
            s = self.not_empty.wait_timeout(s, deadline - now).map(|(g, _)| g).unwrap_or_else(|e| e.into_inner().0);
        }
    }

    /// Refuses further pushes and wakes every waiter.
    pub fn close(&self) {
        self.lock().closed = true;
        self.not_full.notify_all();
        self.not_empty.notify_all();
    }
}

/// The hub's off-policy part: settings, the ingestion queue, the epsilon actors act with, and
/// transitions ingested per actor.
pub struct OffPolicyIngest {
    pub config: OffPolicyConfig,
    pub spec: TransitionSpec,
    pub queue: TransitionQueue,
    epsilon_bits: AtomicU64,
    per_actor: Mutex<BTreeMap<u64, u64>>,
}

impl OffPolicyIngest {
    pub fn new(config: OffPolicyConfig, obs_dim: usize, max_chunk_bytes: usize, epsilon: f64) -> Self {
        OffPolicyIngest {
            spec: TransitionSpec { obs_dim, n_actions: config.n_actions, max_chunk_bytes },
            queue: TransitionQueue::new(config.queue_capacity),
            config,
            epsilon_bits: AtomicU64::new(epsilon.to_bits()),
            per_actor: Mutex::new(BTreeMap::new()),
        }
    }

    pub fn epsilon(&self) -> f64 {
        f64::from_bits(self.epsilon_bits.load(Ordering::Relaxed))
    }

    /// Sets the epsilon actors are told from now on (the learner's schedule).
    pub fn set_epsilon(&self, e: f64) {
        self.epsilon_bits.store(e.to_bits(), Ordering::Relaxed);
    }

    /// Counts transitions the learner took from `actor_id` (called by the learner's loop).
    pub fn note_ingested(&self, actor_id: u64, n: u64) {
        *self.per_actor.lock().unwrap_or_else(|e| e.into_inner()).entry(actor_id).or_insert(0) += n;
    }

    /// Transitions ingested per actor id so far.
    pub fn ingested(&self) -> BTreeMap<u64, u64> {
        self.per_actor.lock().unwrap_or_else(|e| e.into_inner()).clone()
    }

    pub fn assignment(&self) -> OffPolicyAssignment {
        OffPolicyAssignment { q_net: self.config.q_net.clone(), epsilon: self.epsilon(), push_steps: self.config.push_steps, max_policy_lag: self.config.max_policy_lag, selector_json: self.config.selector_json.clone() }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use prost::bytes::Bytes;

    /// `k` transitions of the run `spec(d)` describes (3 actions), with two episode returns.
    fn batch(k: usize, d: usize) -> TransitionBatch {
        let mut b = devvfs_core::fixtures::transitions(k, d, 3, 7);
        b.episode_returns = vec![12.5, 3.0];
        b
    }

    fn spec(d: usize) -> TransitionSpec {
        TransitionSpec { obs_dim: d, n_actions: 3, max_chunk_bytes: 1 << 20 }
    }

    fn decode_all(s: &TransitionSpec, chunks: &[TransitionChunk]) -> Result<TransitionBatch, Rejection> {
        let mut out = TransitionBatch::new(s.obs_dim, chunks[0].policy_version);
        for c in chunks {
            let b = chunk_to_transitions(s, c)?;
            for i in 0..b.len() {
                out.push(&b.get(i).unwrap(), b.truncated[i]);
            }
            out.episode_returns.extend(b.episode_returns);
        }
        Ok(out)
    }

    #[test]
    fn transitions_round_trip_through_many_chunks() {
        let b = batch(100, 4);
        let chunks = transitions_to_chunks(&b, "r", 3, 10, 1500);
        assert!(chunks.len() > 3, "{} chunks", chunks.len());
        assert!(chunks.iter().all(|c| c.encoded_len() <= 1500), "{:?}", chunks.iter().map(|c| c.encoded_len()).collect::<Vec<_>>());
        assert_eq!(chunks.iter().map(|c| c.chunk_seq).collect::<Vec<_>>(), (10..10 + chunks.len() as u64).collect::<Vec<_>>());
        assert!(chunks.iter().all(|c| c.actor_id == 3 && c.run_id == "r" && c.policy_version == 7));
        let back = decode_all(&spec(4), &chunks).unwrap();
        assert_eq!(back, b);
        assert_eq!(back.env_steps(), b.taus.iter().map(|&t| t as u64).sum::<u64>());
        // One chunk when it fits.
        assert_eq!(transitions_to_chunks(&b, "r", 3, 0, 1 << 20).len(), 1);
    }

    #[test]
    fn malformed_transition_chunks_are_typed_rejections() {
        let s = spec(4);
        let good = || transitions_to_chunks(&batch(10, 4), "r", 1, 0, 1 << 20).remove(0);
        let kind = |c: TransitionChunk| chunk_to_transitions(&s, &c).unwrap_err().kind;
        let mut c = good();
        let mut b = batch(10, 4);
        b.next_obs[7] = f32::INFINITY;
        c.next_obs = Some(f32_tensor(&[10, 4], &b.next_obs));
        assert_eq!(kind(c), RejectKind::NonFinite);
        let mut c = good();
        c.rewards.as_mut().unwrap().dtype = Dtype::F64 as i32;
        assert_eq!(kind(c), RejectKind::BadDtype);
        let mut c = good();
        c.obs.as_mut().unwrap().shape = vec![10, 3];
        assert_eq!(kind(c), RejectKind::BadShape);
        let mut c = good();
        c.obs_dim = 5;
        assert_eq!(kind(c), RejectKind::BadShape);
        let mut c = good();
        c.actions = Some(u32_tensor(&[10], &[3; 10]));
        assert_eq!(kind(c), RejectKind::BadShape);
        let mut c = good();
        c.tau = Some(u32_tensor(&[10], &[0; 10]));
        assert_eq!(kind(c), RejectKind::BadShape);
        let mut c = good();
        c.num_transitions = 11;
        assert_eq!(kind(c), RejectKind::BadShape);
        let mut c = good();
        let t = c.terminated.as_mut().unwrap();
        let mut raw = t.data.to_vec();
        raw[2] = 9;
        t.data = Bytes::from(raw);
        assert_eq!(kind(c), RejectKind::BadDtype);
        let mut c = good();
        c.episode_returns = vec![f64::NAN];
        assert_eq!(kind(c), RejectKind::NonFinite);
        assert_eq!(chunk_to_transitions(&TransitionSpec { max_chunk_bytes: 100, ..s.clone() }, &good()).unwrap_err().kind, RejectKind::Oversized);
    }

    #[test]
    fn the_queue_is_bounded_and_a_full_queue_makes_pushes_wait() {
        let q = std::sync::Arc::new(TransitionQueue::new(20));
        let item = |k| Ingested { actor_id: 0, batch: batch(k, 2) };
        q.push(item(15), Duration::ZERO).unwrap();
        assert_eq!(q.push(item(10), Duration::from_millis(20)), Err(QueueError::Full));
        assert_eq!(q.held(), 15);
        // A consumer frees room: the waiting producer gets in.
        let q2 = q.clone();
        let producer = std::thread::spawn(move || q2.push(Ingested { actor_id: 1, batch: batch(10, 2) }, Duration::from_secs(20)));
        let first = q.pop(Duration::from_secs(5)).unwrap();
        assert_eq!(first.batch.len(), 15);
        assert_eq!(producer.join().unwrap(), Ok(()));
        assert_eq!(q.pop(Duration::from_secs(5)).unwrap().actor_id, 1);
        assert!(q.pop(Duration::from_millis(10)).is_none());
        // Larger than the capacity: admitted into an empty queue only.
        q.push(item(30), Duration::ZERO).unwrap();
        q.close();
        assert_eq!(q.push(item(1), Duration::ZERO), Err(QueueError::Closed));
        assert_eq!(q.pop(Duration::ZERO).unwrap().batch.len(), 30);
    }
}
