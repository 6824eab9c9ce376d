//! Experience replay for DDQN: a preallocated fixed-capacity ring of transitions (one-step
//! environment transitions, or a selector's SMDP option transitions with a discount exponent
//! tau), sampled uniformly with replacement from a seeded [`Rng`] and checkpointable exactly.

use devvfs_nets::safetensors::{NamedTensor, Values};
use devvfs_core::{Transition, TransitionBatch};
use devvfs_nets::{Checkpoint, Rng};
use serde::{Deserialize, Serialize};

use crate::error::{LearnerError, Result};

/// Largest number of values one of the buffer's arrays may hold (2^30 f32, 4 GiB).
pub const MAX_VALUES: usize = 1 << 30;


/// Position and random state of a buffer, for checkpoint metadata (the contents go into
/// tensors `{prefix}obs`, `actions`, `rewards`, `next_obs`, `terminated`, `tau`).
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct ReplayState {
    pub capacity: usize,
    pub obs_dim: usize,
    pub len: usize,
    /// Next slot to write (the oldest transition once the buffer is full).
    pub pos: usize,
    pub rng: [u64; 4],
    /// Transitions ever pushed.
    pub pushed: u64,
}

/// The ring. Arrays are allocated to full capacity at construction.
#[derive(Clone, Debug, PartialEq)]
pub struct ReplayBuffer {
    capacity: usize,
    obs_dim: usize,
    obs: Vec<f32>,
    next_obs: Vec<f32>,
    actions: Vec<u32>,
    rewards: Vec<f32>,
    terminated: Vec<bool>,
    taus: Vec<u32>,
    pos: usize,
    len: usize,
    pushed: u64,
    rng: Rng,
}

fn malformed(msg: String) -> LearnerError {
    LearnerError::Rollout(format!("replay transition: {msg}"))
}

impl ReplayBuffer {
    /// An empty buffer of `capacity` transitions of `obs_dim` values, sampling from `rng`.
    pub fn new(capacity: usize, obs_dim: usize, rng: Rng) -> Result<Self> {
        if capacity == 0 || capacity > MAX_VALUES {
            return Err(LearnerError::Config { field: "replay_buffer_size", value: capacity.to_string(), allowed: "1..=2^30" });
        }
        match capacity.checked_mul(obs_dim) {
            Some(n) if obs_dim > 0 && n <= MAX_VALUES => {}
            _ => {
                return Err(LearnerError::Config {
                    field: "replay_buffer_size",
                    value: format!("{capacity} x {obs_dim} observation values"),
                    allowed: "capacity * observation width in 1..=2^30",
                })
            }
        }
        Ok(ReplayBuffer {
            capacity,
            obs_dim,
            obs: vec![0.0; capacity * obs_dim],
            next_obs: vec![0.0; capacity * obs_dim],
            actions: vec![0; capacity],
            rewards: vec![0.0; capacity],
            terminated: vec![false; capacity],
            taus: vec![1; capacity],
            pos: 0,
            len: 0,
            pushed: 0,
            rng,
        })
    }

    pub fn capacity(&self) -> usize {
        self.capacity
    }
    pub fn obs_dim(&self) -> usize {
        self.obs_dim
    }
    pub fn len(&self) -> usize {
        self.len
    }
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }
    /// Transitions ever pushed (including those since overwritten).
    pub fn pushed(&self) -> u64 {
        self.pushed
    }

    /// Stores a transition, overwriting the oldest once full. Wrong widths, a non-finite
    /// value or `tau == 0` are errors and store nothing.
    pub fn push(&mut self, t: &Transition<'_>) -> Result<()> {
        let d = self.obs_dim;
        if t.obs.len() != d || t.next_obs.len() != d {
            return Err(malformed(format!("obs / next_obs have {} / {} values, expected {d}", t.obs.len(), t.next_obs.len())));
        }
        if !t.reward.is_finite() {
            return Err(malformed(format!("reward {} is not finite", t.reward)));
        }
        if let Some(i) = t.obs.iter().chain(t.next_obs).position(|x| !x.is_finite()) {
            return Err(malformed(format!("observation value {i} is not finite")));
        }
        if t.tau == 0 {
            return Err(malformed("tau must be at least 1".into()));
        }
        let p = self.pos;
        self.obs[p * d..(p + 1) * d].copy_from_slice(t.obs);
        self.next_obs[p * d..(p + 1) * d].copy_from_slice(t.next_obs);
        self.actions[p] = t.action;
        self.rewards[p] = t.reward;
        self.terminated[p] = t.terminated;
        self.taus[p] = t.tau;
        self.pos = (p + 1) % self.capacity;
        self.len = (self.len + 1).min(self.capacity);
        self.pushed += 1;
        Ok(())
    }

    /// The transition in slot `i` (0..len; slot order, not age order).
    pub fn get(&self, i: usize) -> Option<Transition<'_>> {
        (i < self.len).then(|| {
            let d = self.obs_dim;
            Transition {
                obs: &self.obs[i * d..(i + 1) * d],
                action: self.actions[i],
                reward: self.rewards[i],
                next_obs: &self.next_obs[i * d..(i + 1) * d],
                terminated: self.terminated[i],
                tau: self.taus[i],
            }
        })
    }

    /// Fills `out` (reused between samples, so sampling allocates nothing) with `size`
    /// transitions drawn uniformly with replacement (as SB3's `ReplayBuffer.sample`), so a
    /// buffer smaller than the batch still samples. `truncated` is all false: the replay keeps
    /// only what the target needs (truncation bootstraps, as no termination does).
    pub fn sample(&mut self, size: usize, out: &mut TransitionBatch) -> Result<()> {
        if self.len == 0 {
            return Err(malformed("cannot sample from an empty replay buffer".into()));
        }
        let d = self.obs_dim;
        out.obs_dim = d;
        out.obs.resize(size * d, 0.0);
        out.next_obs.resize(size * d, 0.0);
        out.actions.resize(size, 0);
        out.rewards.resize(size, 0.0);
        out.terminated.resize(size, false);
        out.truncated.clear();
        out.truncated.resize(size, false);
        out.taus.resize(size, 1);
        for k in 0..size {
            let i = self.rng.below(self.len);
            out.obs[k * d..(k + 1) * d].copy_from_slice(&self.obs[i * d..(i + 1) * d]);
            out.next_obs[k * d..(k + 1) * d].copy_from_slice(&self.next_obs[i * d..(i + 1) * d]);
            out.actions[k] = self.actions[i];
            out.rewards[k] = self.rewards[i];
            out.terminated[k] = self.terminated[i];
            out.taus[k] = self.taus[i];
        }
        Ok(())
    }

    pub fn state(&self) -> ReplayState {
        ReplayState { capacity: self.capacity, obs_dim: self.obs_dim, len: self.len, pos: self.pos, rng: self.rng.state(), pushed: self.pushed }
    }

    /// Adds the stored rows (slots `0..len`) as tensors named `{prefix}obs` `[len, obs_dim]`
    /// F32, `{prefix}next_obs` F32, `{prefix}actions` I64, `{prefix}rewards` F32,
    /// `{prefix}terminated` I64 (0/1) and `{prefix}tau` I64.
    pub fn add_to_checkpoint(&self, ck: &mut Checkpoint, prefix: &str) {
        let (n, d) = (self.len, self.obs_dim);
        let i64s = |name: &str, v: Vec<i64>| NamedTensor { name: format!("{prefix}{name}"), shape: vec![n], values: Values::I64(v) };
        ck.tensors.push(NamedTensor::f32(format!("{prefix}obs"), vec![n, d], self.obs[..n * d].to_vec()));
        ck.tensors.push(NamedTensor::f32(format!("{prefix}next_obs"), vec![n, d], self.next_obs[..n * d].to_vec()));
        ck.tensors.push(i64s("actions", self.actions[..n].iter().map(|&a| a as i64).collect()));
        ck.tensors.push(NamedTensor::f32(format!("{prefix}rewards"), vec![n], self.rewards[..n].to_vec()));
        ck.tensors.push(i64s("terminated", self.terminated[..n].iter().map(|&t| t as i64).collect()));
        ck.tensors.push(i64s("tau", self.taus[..n].iter().map(|&t| t as i64).collect()));
    }

    /// A buffer restored from [`ReplayBuffer::add_to_checkpoint`]'s tensors and `state`.
    pub fn from_checkpoint(ck: &Checkpoint, prefix: &str, state: &ReplayState) -> Result<Self> {
        let bad = |msg: String| LearnerError::Checkpoint(format!("replay buffer: {msg}"));
        let mut b = ReplayBuffer::new(state.capacity, state.obs_dim, Rng::from_state(state.rng))?;
        let (n, d) = (state.len, state.obs_dim);
        if n > state.capacity || state.pos >= state.capacity || (n < state.capacity && state.pos != n) {
            return Err(bad(format!("len {n} / pos {} do not fit capacity {}", state.pos, state.capacity)));
        }
        let get = |name: &str, len: usize| -> Result<&Values> {
            let t = ck.tensor(&format!("{prefix}{name}"))?;
            if t.values.len() != len {
                return Err(bad(format!("{prefix}{name} has {} values, expected {len}", t.values.len())));
            }
            Ok(&t.values)
        };
        let f32s = |name: &str, len: usize| -> Result<&Vec<f32>> {
            match get(name, len)? {
                Values::F32(v) => Ok(v),
                _ => Err(bad(format!("{prefix}{name} must be F32"))),
            }
        };
        let i64s = |name: &str| -> Result<&Vec<i64>> {
            match get(name, n)? {
                Values::I64(v) => Ok(v),
                _ => Err(bad(format!("{prefix}{name} must be I64"))),
            }
        };
        b.obs[..n * d].copy_from_slice(f32s("obs", n * d)?);
        b.next_obs[..n * d].copy_from_slice(f32s("next_obs", n * d)?);
        b.rewards[..n].copy_from_slice(f32s("rewards", n)?);
        for (slot, &a) in b.actions.iter_mut().zip(i64s("actions")?) {
            *slot = u32::try_from(a).map_err(|_| bad(format!("action {a} out of range")))?;
        }
        for (slot, &t) in b.terminated.iter_mut().zip(i64s("terminated")?) {
            *slot = t != 0;
        }
        for (slot, &t) in b.taus.iter_mut().zip(i64s("tau")?) {
            *slot = u32::try_from(t).ok().filter(|&t| t > 0).ok_or_else(|| bad(format!("tau {t} out of range")))?;
        }
        b.len = n;
        b.pos = state.pos;
        b.pushed = state.pushed;
        Ok(b)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn t(x: f32, a: u32) -> ([f32; 2], [f32; 2], u32) {
        ([x, -x], [x + 1.0, 0.0], a)
    }

    #[test]
    fn ring_overwrites_oldest_and_samples_only_stored_rows() {
        let mut b = ReplayBuffer::new(3, 2, Rng::new(1)).unwrap();
        for i in 0..5 {
            let (o, n, a) = t(i as f32, i);
            b.push(&Transition { obs: &o, action: a, reward: i as f32, next_obs: &n, terminated: i == 4, tau: 1 + i }).unwrap();
        }
        assert_eq!((b.len(), b.pushed()), (3, 5));
        // Slots hold transitions 3, 4, 2.
        let rewards: Vec<f32> = (0..3).map(|i| b.get(i).unwrap().reward).collect();
        assert_eq!(rewards, vec![3.0, 4.0, 2.0]);
        let mut batch = TransitionBatch::default();
        b.sample(300, &mut batch).unwrap();
        let mut seen = [0usize; 5];
        for k in 0..300 {
            let r = batch.rewards[k] as usize;
            seen[r] += 1;
            // Rows stay together.
            assert_eq!(batch.obs[2 * k], r as f32);
            assert_eq!(batch.next_obs[2 * k], r as f32 + 1.0);
            assert_eq!(batch.actions[k], r as u32);
            assert_eq!(batch.taus[k], 1 + r as u32);
            assert_eq!(batch.terminated[k], r == 4);
        }
        assert_eq!(seen[0] + seen[1], 0);
        assert!(seen[2] > 60 && seen[3] > 60 && seen[4] > 60, "{seen:?}");
    }

    #[test]
    fn bad_transitions_are_errors_and_store_nothing() {
        let mut b = ReplayBuffer::new(4, 2, Rng::new(1)).unwrap();
        let ok = [0.0f32; 2];
        assert!(b.push(&Transition { obs: &[0.0; 3], action: 0, reward: 0.0, next_obs: &ok, terminated: false, tau: 1 }).is_err());
        assert!(b.push(&Transition { obs: &ok, action: 0, reward: f32::NAN, next_obs: &ok, terminated: false, tau: 1 }).is_err());
        assert!(b.push(&Transition { obs: &ok, action: 0, reward: 0.0, next_obs: &[f32::INFINITY, 0.0], terminated: false, tau: 1 }).is_err());
        assert!(b.push(&Transition { obs: &ok, action: 0, reward: 0.0, next_obs: &ok, terminated: false, tau: 0 }).is_err());
        assert!(b.is_empty());
        assert!(b.sample(4, &mut TransitionBatch::default()).is_err());
        assert!(ReplayBuffer::new(0, 2, Rng::new(0)).unwrap_err().to_string().contains("replay_buffer_size"));
        assert!(ReplayBuffer::new(1 << 29, 4, Rng::new(0)).is_err());
    }

    #[test]
    fn checkpoint_round_trip_is_exact() {
        let mut b = ReplayBuffer::new(5, 2, Rng::new(9)).unwrap();
        for i in 0..7 {
            let (o, n, a) = t(i as f32 * 0.3, i % 2);
            b.push(&Transition { obs: &o, action: a, reward: -(i as f32), next_obs: &n, terminated: i % 3 == 0, tau: 1 + i % 4 }).unwrap();
        }
        let mut ck = Checkpoint::default();
        b.add_to_checkpoint(&mut ck, "replay.");
        let dir = std::env::temp_dir().join(format!("devvfs-replay-ck-{}", std::process::id()));
        ck.meta = serde_json::to_value(b.state()).unwrap();
        ck.save(&dir).unwrap();
        let back = Checkpoint::load(&dir).unwrap();
        let state: ReplayState = serde_json::from_value(back.meta.clone()).unwrap();
        let mut c = ReplayBuffer::from_checkpoint(&back, "replay.", &state).unwrap();
        assert_eq!(c, b);
        let (mut x, mut y) = (TransitionBatch::default(), TransitionBatch::default());
        b.sample(16, &mut x).unwrap();
        c.sample(16, &mut y).unwrap();
        assert_eq!(x, y);
        // A partly filled buffer too.
        let mut p = ReplayBuffer::new(5, 2, Rng::new(2)).unwrap();
        p.push(&Transition { obs: &[1.0, 2.0], action: 1, reward: 0.5, next_obs: &[3.0, 4.0], terminated: true, tau: 3 }).unwrap();
        let mut ck = Checkpoint::default();
        p.add_to_checkpoint(&mut ck, "r.");
        assert_eq!(ReplayBuffer::from_checkpoint(&ck, "r.", &p.state()).unwrap(), p);
        let _ = std::fs::remove_dir_all(&dir);
    }
}
