//! Rollouts and policy weights as `devvfs.v1` messages: tensors packed as little-endian bytes
//! with dtype and shape, rollouts cut into time slices ([`rollout_to_chunks`]) and put back
//! together with every check ([`ChunkAssembler`]), weights cut into byte pieces
//! ([`weights_to_chunks`], [`WeightsAssembler`]).

use devvfs_core::{IntrinsicStream, Rollout};
use devvfs_core::{ActionSpec, Actions, ParamInfo};
use devvfs_proto::v1::{Dtype, ParamSpec, Tensor, TrajectoryChunk, WeightsChunk};
use prost::bytes::Bytes;
use prost::Message;

use crate::error::{RejectKind, Rejection, TransportError};

/// What the learner expects of every rollout of a run.
#[derive(Clone, Debug, PartialEq)]
pub struct RolloutSpec {
    pub num_envs: usize,
    pub num_steps: usize,
    pub obs_dim: usize,
    pub action: ActionSpec,
    /// Largest encoded chunk accepted, bytes.
    pub max_chunk_bytes: usize,
    /// Every rollout carries the intrinsic stream (an RND run: a critic with an intrinsic
    /// value head), and none does otherwise.
    pub intrinsic: bool,
}

impl RolloutSpec {
    fn action_width(&self) -> usize {
        match self.action {
            ActionSpec::Discrete { .. } => 1,
            ActionSpec::Gaussian { dim } => dim,
        }
    }
}

// ---- tensors ----

fn shape_u64(shape: &[usize]) -> Vec<u64> {
    shape.iter().map(|&s| s as u64).collect()
}

pub fn f32_tensor(shape: &[usize], v: &[f32]) -> Tensor {
    let mut b = Vec::with_capacity(v.len() * 4);
    for x in v {
        b.extend_from_slice(&x.to_le_bytes());
    }
    Tensor { dtype: Dtype::F32 as i32, shape: shape_u64(shape), data: Bytes::from(b) }
}

pub fn u32_tensor(shape: &[usize], v: &[u32]) -> Tensor {
    let mut b = Vec::with_capacity(v.len() * 4);
    for x in v {
        b.extend_from_slice(&x.to_le_bytes());
    }
    Tensor { dtype: Dtype::U32 as i32, shape: shape_u64(shape), data: Bytes::from(b) }
}

pub fn bool_tensor(shape: &[usize], v: &[bool]) -> Tensor {
    Tensor { dtype: Dtype::Bool as i32, shape: shape_u64(shape), data: Bytes::from(v.iter().map(|&x| x as u8).collect::<Vec<u8>>()) }
}

fn reject(kind: RejectKind, detail: String) -> Rejection {
    Rejection::new(kind, detail)
}

/// Checks dtype and shape; returns the raw bytes.
fn tensor_bytes<'a>(t: Option<&'a Tensor>, field: &str, dtype: Dtype, shape: &[usize]) -> Result<&'a [u8], Rejection> {
    let t = t.ok_or_else(|| reject(RejectKind::BadShape, format!("{field} is missing")))?;
    if t.dtype != dtype as i32 {
        let got = Dtype::try_from(t.dtype).map(|d| d.as_str_name().to_string()).unwrap_or_else(|_| t.dtype.to_string());
        return Err(reject(RejectKind::BadDtype, format!("{field} has dtype {got}, expected {}", dtype.as_str_name())));
    }
    if t.shape != shape_u64(shape) {
        return Err(reject(RejectKind::BadShape, format!("{field} has shape {:?}, expected {shape:?}", t.shape)));
    }
    let width = match dtype {
        Dtype::Bool => 1,
        Dtype::F64 => 8,
        _ => 4,
    };
    let want = shape.iter().product::<usize>() * width;
    if t.data.len() != want {
        return Err(reject(RejectKind::BadShape, format!("{field} has {} bytes, its shape {shape:?} needs {want}", t.data.len())));
    }
    Ok(&t.data)
}

fn read_f32(t: Option<&Tensor>, field: &str, shape: &[usize], out: &mut Vec<f32>) -> Result<(), Rejection> {
    let b = tensor_bytes(t, field, Dtype::F32, shape)?;
    let start = out.len();
    out.extend(b.chunks_exact(4).map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]])));
    if let Some(k) = out[start..].iter().position(|x| !x.is_finite()) {
        return Err(reject(RejectKind::NonFinite, format!("{field}[{k}] is {}", out[start + k])));
    }
    Ok(())
}

fn read_u32(t: Option<&Tensor>, field: &str, shape: &[usize], out: &mut Vec<u32>) -> Result<(), Rejection> {
    let b = tensor_bytes(t, field, Dtype::U32, shape)?;
    out.extend(b.chunks_exact(4).map(|c| u32::from_le_bytes([c[0], c[1], c[2], c[3]])));
    Ok(())
}

fn read_bool(t: Option<&Tensor>, field: &str, shape: &[usize], out: &mut Vec<bool>) -> Result<(), Rejection> {
    let b = tensor_bytes(t, field, Dtype::Bool, shape)?;
    if let Some(k) = b.iter().position(|&x| x > 1) {
        return Err(reject(RejectKind::BadDtype, format!("{field}[{k}] is {}, not a bool (0 or 1)", b[k])));
    }
    out.extend(b.iter().map(|&x| x == 1));
    Ok(())
}

// ---- rollouts ----

/// Identity of a rollout on the wire.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ChunkHeader {
    pub run_id: String,
    pub actor_id: u64,
    pub rollout_seq: u64,
}

/// A rollout as time slices of at most about `max_chunk_bytes` each (at least one step per
/// chunk); the last chunk carries `last_values` and `episode_returns`.
pub fn rollout_to_chunks(r: &Rollout, episode_returns: &[f64], h: &ChunkHeader, max_chunk_bytes: usize) -> Vec<TrajectoryChunk> {
    let (n, t_len, d) = (r.num_envs, r.num_steps, r.obs_dim);
    let width = match &r.actions {
        Actions::Discrete(_) => 1,
        Actions::Continuous(a) => a.len() / r.len().max(1),
    };
    let per_step = n * (4 * d + 4 * width + 4 * 4 + 2) + 64 + if r.intrinsic.is_some() { n * (4 * d + 4) + 32 } else { 0 };
    let reserve = 1024 + 8 * n + 9 * episode_returns.len();
    let steps_per_chunk = (max_chunk_bytes.saturating_sub(reserve) / per_step.max(1)).clamp(1, t_len.max(1));
    let num_chunks = t_len.div_ceil(steps_per_chunk).max(1);
    let mut out = Vec::with_capacity(num_chunks);
    for c in 0..num_chunks {
        let t0 = c * steps_per_chunk;
        let t1 = ((c + 1) * steps_per_chunk).min(t_len);
        let (a, b) = (t0 * n, t1 * n);
        let tt = t1 - t0;
        let last = c + 1 == num_chunks;
        out.push(TrajectoryChunk {
            run_id: h.run_id.clone(),
            actor_id: h.actor_id,
            policy_version: r.policy_version,
            rollout_seq: h.rollout_seq,
            chunk_index: c as u32,
            num_chunks: num_chunks as u32,
            num_envs: n as u32,
            num_steps: t_len as u32,
            t_start: t0 as u32,
            obs: Some(f32_tensor(&[tt, n, d], r.obs.get(a * d..b * d).unwrap_or(&[]))),
            actions: Some(match &r.actions {
                Actions::Discrete(x) => u32_tensor(&[tt, n], x.get(a..b).unwrap_or(&[])),
                Actions::Continuous(x) => f32_tensor(&[tt, n, width], x.get(a * width..b * width).unwrap_or(&[])),
            }),
            log_probs: Some(f32_tensor(&[tt, n], r.log_probs.get(a..b).unwrap_or(&[]))),
            values: Some(f32_tensor(&[tt, n], r.values.get(a..b).unwrap_or(&[]))),
            rewards: Some(f32_tensor(&[tt, n], r.rewards.get(a..b).unwrap_or(&[]))),
            terminated: Some(bool_tensor(&[tt, n], r.terminated.get(a..b).unwrap_or(&[]))),
            truncated: Some(bool_tensor(&[tt, n], r.truncated.get(a..b).unwrap_or(&[]))),
            truncation_values: Some(f32_tensor(&[tt, n], r.truncation_values.get(a..b).unwrap_or(&[]))),
            last_values: last.then(|| f32_tensor(&[n], &r.last_values)),
            episode_returns: if last { episode_returns.to_vec() } else { Vec::new() },
            intrinsic_values: r.intrinsic.as_ref().map(|i| f32_tensor(&[tt, n], i.values.get(a..b).unwrap_or(&[]))),
            intrinsic_next_obs: r.intrinsic.as_ref().map(|i| f32_tensor(&[tt, n, d], i.next_obs.get(a * d..b * d).unwrap_or(&[]))),
            intrinsic_last_values: r.intrinsic.as_ref().filter(|_| last).map(|i| f32_tensor(&[n], &i.last_values)),
        });
    }
    out
}

/// The same checks for a rollout whichever carrier brought it: sizes as the run promises,
/// action kind and range, finite numbers, plausible episode returns.
pub fn check_rollout(spec: &RolloutSpec, r: &Rollout, episode_returns: &[f64]) -> Result<(), Rejection> {
    if r.num_envs != spec.num_envs || r.num_steps != spec.num_steps || r.obs_dim != spec.obs_dim {
        return Err(reject(
            RejectKind::BadShape,
            format!(
                "rollout of {} envs x {} steps x obs_dim {}, the run expects {} x {} x {}",
                r.num_envs, r.num_steps, r.obs_dim, spec.num_envs, spec.num_steps, spec.obs_dim
            ),
        ));
    }
    if r.intrinsic.is_some() != spec.intrinsic {
        let want = if spec.intrinsic { "an RND run: every rollout needs its intrinsic stream" } else { "the run has no RND: a rollout carries no intrinsic stream" };
        return Err(reject(RejectKind::BadShape, want.into()));
    }
    let discrete = matches!(spec.action, ActionSpec::Discrete { .. });
    r.validate(spec.action_width(), discrete).map_err(|e| reject(RejectKind::BadShape, e.to_string()))?;
    if let (Actions::Discrete(a), ActionSpec::Discrete { n }) = (&r.actions, &spec.action) {
        if let Some(k) = a.iter().position(|&x| x as usize >= *n) {
            return Err(reject(RejectKind::BadShape, format!("actions[{k}] = {} is outside 0..{n}", a[k])));
        }
    }
    let floats: [(&str, &[f32]); 6] = [
        ("obs", &r.obs),
        ("log_probs", &r.log_probs),
        ("values", &r.values),
        ("rewards", &r.rewards),
        ("truncation_values", &r.truncation_values),
        ("last_values", &r.last_values),
    ];
    let intrinsic: Vec<(&str, &[f32])> = match &r.intrinsic {
        Some(i) => vec![("intrinsic_values", &i.values), ("intrinsic_next_obs", &i.next_obs), ("intrinsic_last_values", &i.last_values)],
        None => Vec::new(),
    };
    for (name, v) in floats.into_iter().chain(intrinsic) {
        if let Some(k) = v.iter().position(|x| !x.is_finite()) {
            return Err(reject(RejectKind::NonFinite, format!("{name}[{k}] is {}", v[k])));
        }
    }
    if let Actions::Continuous(a) = &r.actions {
        if let Some(k) = a.iter().position(|x| !x.is_finite()) {
            return Err(reject(RejectKind::NonFinite, format!("actions[{k}] is {}", a[k])));
        }
    }
    if episode_returns.len() > r.len() {
        return Err(reject(RejectKind::BadShape, format!("{} episode returns for {} transitions", episode_returns.len(), r.len())));
    }
    if let Some(k) = episode_returns.iter().position(|x| !x.is_finite()) {
        return Err(reject(RejectKind::NonFinite, format!("episode_returns[{k}] is {}", episode_returns[k])));
    }
    Ok(())
}

/// Puts one rollout back together from its chunks, in order, checking each as it comes.
pub struct ChunkAssembler {
    spec: RolloutSpec,
    header: Option<(String, u64, u64, u64, u32)>,
    next_index: u32,
    next_t: usize,
    rollout: Option<Rollout>,
    returns: Vec<f64>,
    done: bool,
}

impl ChunkAssembler {
    pub fn new(spec: RolloutSpec) -> Self {
        ChunkAssembler { spec, header: None, next_index: 0, next_t: 0, rollout: None, returns: Vec::new(), done: false }
    }

    /// (run id, actor id, policy version) of the rollout, once the first chunk came.
    pub fn identity(&self) -> Option<(&str, u64, u64)> {
        self.header.as_ref().map(|(run, actor, version, _, _)| (run.as_str(), *actor, *version))
    }

    /// Takes the next chunk; the complete rollout and its episode returns after the last.
    pub fn push(&mut self, c: TrajectoryChunk) -> Result<Option<(Rollout, Vec<f64>)>, Rejection> {
        let size = c.encoded_len();
        if size > self.spec.max_chunk_bytes {
            return Err(reject(RejectKind::Oversized, format!("chunk of {size} bytes, the limit is {}", self.spec.max_chunk_bytes)));
        }
        if self.done {
            return Err(reject(RejectKind::OutOfOrder, "a chunk after the last one".into()));
        }
        let (n, t_len, d) = (self.spec.num_envs, self.spec.num_steps, self.spec.obs_dim);
        match &self.header {
            None => {
                if c.chunk_index != 0 {
                    return Err(reject(RejectKind::OutOfOrder, format!("first chunk has index {}", c.chunk_index)));
                }
                if c.num_envs as usize != n || c.num_steps as usize != t_len {
                    return Err(reject(RejectKind::BadShape, format!("rollout of {} envs x {} steps, the run expects {n} x {t_len}", c.num_envs, c.num_steps)));
                }
                if c.num_chunks == 0 || c.num_chunks as usize > t_len {
                    return Err(reject(RejectKind::BadShape, format!("{} chunks for {t_len} steps", c.num_chunks)));
                }
                self.header = Some((c.run_id.clone(), c.actor_id, c.policy_version, c.rollout_seq, c.num_chunks));
                let total = n * t_len;
                let w = self.spec.action_width();
                self.rollout = Some(Rollout {
                    num_envs: n,
                    num_steps: t_len,
                    obs_dim: d,
                    obs: Vec::with_capacity(total * d),
                    actions: match self.spec.action {
                        ActionSpec::Discrete { .. } => Actions::Discrete(Vec::with_capacity(total)),
                        ActionSpec::Gaussian { .. } => Actions::Continuous(Vec::with_capacity(total * w)),
                    },
                    log_probs: Vec::with_capacity(total),
                    values: Vec::with_capacity(total),
                    rewards: Vec::with_capacity(total),
                    terminated: Vec::with_capacity(total),
                    truncated: Vec::with_capacity(total),
                    truncation_values: Vec::with_capacity(total),
                    last_values: Vec::new(),
                    policy_version: c.policy_version,
                    intrinsic: self.spec.intrinsic.then(|| IntrinsicStream { values: Vec::with_capacity(total), last_values: Vec::new(), next_obs: Vec::with_capacity(total * d) }),
                });
            }
            Some((run, actor, version, seq, num_chunks)) => {
                if c.run_id != *run || c.actor_id != *actor || c.policy_version != *version || c.rollout_seq != *seq || c.num_chunks != *num_chunks {
                    return Err(reject(RejectKind::OutOfOrder, "a chunk of another rollout in the same stream".into()));
                }
                if c.num_envs as usize != n || c.num_steps as usize != t_len {
                    return Err(reject(RejectKind::BadShape, "chunk sizes differ from the first chunk's".into()));
                }
                if c.chunk_index != self.next_index {
                    return Err(reject(RejectKind::OutOfOrder, format!("chunk {} where {} was due", c.chunk_index, self.next_index)));
                }
            }
        }
        if c.t_start as usize != self.next_t {
            return Err(reject(RejectKind::OutOfOrder, format!("chunk starts at step {}, expected {}", c.t_start, self.next_t)));
        }
        let tt = c.obs.as_ref().and_then(|o| o.shape.first()).copied().unwrap_or(0) as usize;
        if tt == 0 || self.next_t + tt > t_len {
            return Err(reject(RejectKind::BadShape, format!("chunk of {tt} steps from step {} in a rollout of {t_len}", self.next_t)));
        }
        let w = self.spec.action_width();
        let Some(r) = self.rollout.as_mut() else {
            return Err(reject(RejectKind::OutOfOrder, "no rollout under assembly".into()));
        };
        read_f32(c.obs.as_ref(), "obs", &[tt, n, d], &mut r.obs)?;
        match (&mut r.actions, &self.spec.action) {
            (Actions::Discrete(a), ActionSpec::Discrete { n: k }) => {
                let start = a.len();
                read_u32(c.actions.as_ref(), "actions", &[tt, n], a)?;
                if let Some(j) = a[start..].iter().position(|&x| x as usize >= *k) {
                    return Err(reject(RejectKind::BadShape, format!("action {} is outside 0..{k}", a[start + j])));
                }
            }
            (Actions::Continuous(a), _) => read_f32(c.actions.as_ref(), "actions", &[tt, n, w], a)?,
            _ => return Err(reject(RejectKind::BadDtype, "action kind does not match the run".into())),
        }
        read_f32(c.log_probs.as_ref(), "log_probs", &[tt, n], &mut r.log_probs)?;
        read_f32(c.values.as_ref(), "values", &[tt, n], &mut r.values)?;
        read_f32(c.rewards.as_ref(), "rewards", &[tt, n], &mut r.rewards)?;
        read_bool(c.terminated.as_ref(), "terminated", &[tt, n], &mut r.terminated)?;
        read_bool(c.truncated.as_ref(), "truncated", &[tt, n], &mut r.truncated)?;
        read_f32(c.truncation_values.as_ref(), "truncation_values", &[tt, n], &mut r.truncation_values)?;
        match r.intrinsic.as_mut() {
            Some(i) => {
                read_f32(c.intrinsic_values.as_ref(), "intrinsic_values", &[tt, n], &mut i.values)?;
                read_f32(c.intrinsic_next_obs.as_ref(), "intrinsic_next_obs", &[tt, n, d], &mut i.next_obs)?;
            }
            None if c.intrinsic_values.is_some() || c.intrinsic_next_obs.is_some() || c.intrinsic_last_values.is_some() => {
                return Err(reject(RejectKind::BadShape, "the run has no RND: a rollout carries no intrinsic stream".into()));
            }
            None => {}
        }
        self.next_t += tt;
        self.next_index += 1;
        let num_chunks = self.header.as_ref().map(|h| h.4).unwrap_or(1);
        if self.next_index < num_chunks {
            return Ok(None);
        }
        if self.next_t != t_len {
            return Err(reject(RejectKind::Incomplete, format!("the last chunk ends at step {} of {t_len}", self.next_t)));
        }
        read_f32(c.last_values.as_ref(), "last_values", &[n], &mut r.last_values)?;
        if let Some(i) = r.intrinsic.as_mut() {
            read_f32(c.intrinsic_last_values.as_ref(), "intrinsic_last_values", &[n], &mut i.last_values)?;
        }
        if c.episode_returns.len() > n * t_len {
            return Err(reject(RejectKind::BadShape, format!("{} episode returns for {} transitions", c.episode_returns.len(), n * t_len)));
        }
        self.returns = c.episode_returns;
        self.done = true;
        let r = self.rollout.take().ok_or_else(|| reject(RejectKind::Incomplete, "no rollout".into()))?;
        check_rollout(&self.spec, &r, &self.returns)?;
        Ok(Some((r, std::mem::take(&mut self.returns))))
    }

    /// The stream ended: an error unless the last chunk came.
    pub fn finish(&self) -> Result<(), Rejection> {
        if self.done {
            Ok(())
        } else {
            Err(reject(RejectKind::Incomplete, format!("the stream ended after {} chunk(s), {} of {} steps", self.next_index, self.next_t, self.spec.num_steps)))
        }
    }
}

// ---- weights ----

/// One published policy: its version and parameters (burn layout, visiting order).
#[derive(Clone, Debug, PartialEq)]
pub struct PolicySnapshot {
    pub version: u64,
    pub infos: Vec<ParamInfo>,
    pub params: Vec<Vec<f32>>,
}

/// Largest policy snapshot an actor accepts (bytes of f32 values).
pub const MAX_POLICY_BYTES: usize = 1 << 30;

/// A snapshot as WeightsChunks of at most `max_chunk_bytes` of values each.
pub fn weights_to_chunks(run_id: &str, s: &PolicySnapshot, max_chunk_bytes: usize) -> Vec<WeightsChunk> {
    let total: usize = s.params.iter().map(|p| p.len() * 4).sum();
    let mut bytes = Vec::with_capacity(total);
    for p in &s.params {
        for x in p {
            bytes.extend_from_slice(&x.to_le_bytes());
        }
    }
    let bytes = Bytes::from(bytes);
    let piece = max_chunk_bytes.saturating_sub(64 * 1024).max(4096);
    let num_chunks = total.div_ceil(piece).max(1);
    (0..num_chunks)
        .map(|i| WeightsChunk {
            run_id: run_id.to_string(),
            policy_version: s.version,
            chunk_index: i as u32,
            num_chunks: num_chunks as u32,
            manifest: if i == 0 { s.infos.iter().map(|p| ParamSpec { name: p.name.clone(), shape: shape_u64(&p.shape) }).collect() } else { Vec::new() },
            data: bytes.slice((i * piece).min(total)..((i + 1) * piece).min(total)),
            finished: false,
        })
        .collect()
}

/// Puts a policy snapshot back together from its chunks.
#[derive(Default)]
pub struct WeightsAssembler {
    version: Option<u64>,
    num_chunks: u32,
    next: u32,
    infos: Vec<ParamInfo>,
    total: usize,
    bytes: Vec<u8>,
}

fn protocol(s: String) -> TransportError {
    TransportError::Protocol(s)
}

impl WeightsAssembler {
    /// Takes the next chunk; the snapshot after the last.
    pub fn push(&mut self, c: WeightsChunk) -> Result<Option<PolicySnapshot>, TransportError> {
        match self.version {
            None => {
                if c.chunk_index != 0 || c.num_chunks == 0 {
                    return Err(protocol(format!("weights start with chunk {} of {}", c.chunk_index, c.num_chunks)));
                }
                let mut total = 0usize;
                for p in &c.manifest {
                    let mut numel = 1usize;
                    for &s in &p.shape {
                        numel = usize::try_from(s).ok().and_then(|s| numel.checked_mul(s)).ok_or_else(|| protocol(format!("parameter {} is too large", p.name)))?;
                    }
                    total = numel.checked_mul(4).and_then(|b| total.checked_add(b)).ok_or_else(|| protocol("policy too large".into()))?;
                    self.infos.push(ParamInfo { name: p.name.clone(), shape: p.shape.iter().map(|&s| s as usize).collect() });
                }
                if total > MAX_POLICY_BYTES {
                    return Err(protocol(format!("a policy of {total} bytes (limit {MAX_POLICY_BYTES})")));
                }
                self.version = Some(c.policy_version);
                self.num_chunks = c.num_chunks;
                self.total = total;
                self.bytes.reserve_exact(total);
            }
            Some(v) => {
                if c.policy_version != v || c.num_chunks != self.num_chunks || c.chunk_index != self.next {
                    return Err(protocol(format!("weights chunk {} of version {} where chunk {} of version {v} was due", c.chunk_index, c.policy_version, self.next)));
                }
            }
        }
        if self.bytes.len() + c.data.len() > self.total {
            return Err(protocol(format!("more weight bytes than the manifest's {}", self.total)));
        }
        self.bytes.extend_from_slice(&c.data);
        self.next += 1;
        if self.next < self.num_chunks {
            return Ok(None);
        }
        if self.bytes.len() != self.total {
            return Err(protocol(format!("{} weight bytes, the manifest needs {}", self.bytes.len(), self.total)));
        }
        let mut params = Vec::with_capacity(self.infos.len());
        let mut off = 0;
        for info in &self.infos {
            let b = &self.bytes[off..off + info.numel() * 4];
            off += b.len();
            params.push(b.chunks_exact(4).map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]])).collect::<Vec<f32>>());
        }
        if params.iter().flatten().any(|x| !x.is_finite()) {
            return Err(protocol("non-finite weights".into()));
        }
        Ok(Some(PolicySnapshot { version: self.version.unwrap_or(0), infos: std::mem::take(&mut self.infos), params }))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spec(n: usize, t: usize, d: usize) -> RolloutSpec {
        RolloutSpec { num_envs: n, num_steps: t, obs_dim: d, action: ActionSpec::Discrete { n: 2 }, max_chunk_bytes: 1 << 20, intrinsic: false }
    }

    fn rollout(n: usize, t: usize, d: usize) -> Rollout {
        devvfs_core::fixtures::rollout(n, t, d, 4)
    }

    fn header() -> ChunkHeader {
        ChunkHeader { run_id: "r".into(), actor_id: 1, rollout_seq: 0 }
    }

    fn assemble(s: &RolloutSpec, chunks: Vec<TrajectoryChunk>) -> Result<Option<(Rollout, Vec<f64>)>, Rejection> {
        let mut a = ChunkAssembler::new(s.clone());
        let mut out = None;
        for c in chunks {
            out = a.push(c)?;
        }
        a.finish()?;
        Ok(out)
    }

    #[test]
    fn rollout_round_trips_through_many_chunks() {
        let r = rollout(3, 50, 4);
        let chunks = rollout_to_chunks(&r, &[12.0, 30.5], &header(), 2048);
        assert!(chunks.len() > 3, "{} chunks", chunks.len());
        assert!(chunks.iter().all(|c| c.encoded_len() <= 2048));
        let (back, returns) = assemble(&spec(3, 50, 4), chunks).unwrap().unwrap();
        assert_eq!(back, r);
        assert_eq!(returns, vec![12.0, 30.5]);
    }

    /// `rollout(n, t, d)` with an RND intrinsic stream of distinct values.
    fn with_intrinsic(mut r: Rollout) -> Rollout {
        let (k, n, d) = (r.len(), r.num_envs, r.obs_dim);
        r.intrinsic = Some(IntrinsicStream {
            values: (0..k).map(|i| i as f32 * 0.5).collect(),
            last_values: (0..n).map(|i| -(i as f32)).collect(),
            next_obs: (0..k * d).map(|i| i as f32 * 0.25).collect(),
        });
        r
    }

    #[test]
    fn intrinsic_streams_round_trip_and_must_match_the_run() {
        let r = with_intrinsic(rollout(3, 50, 4));
        let chunks = rollout_to_chunks(&r, &[1.0], &header(), 2048);
        assert!(chunks.len() > 3 && chunks.iter().all(|c| c.encoded_len() <= 2048), "{} chunks", chunks.len());
        let rnd = RolloutSpec { intrinsic: true, ..spec(3, 50, 4) };
        let (back, _) = assemble(&rnd, chunks.clone()).unwrap().unwrap();
        assert_eq!(back, r);
        // A run without RND refuses the stream; an RND run refuses a rollout without it.
        assert_eq!(assemble(&spec(3, 50, 4), chunks.clone()).unwrap_err().kind, RejectKind::BadShape);
        assert_eq!(assemble(&rnd, rollout_to_chunks(&rollout(3, 50, 4), &[], &header(), 2048)).unwrap_err().kind, RejectKind::BadShape);
        assert_eq!(check_rollout(&rnd, &rollout(3, 50, 4), &[]).unwrap_err().kind, RejectKind::BadShape);
        // A missing last-values tensor, a NaN next observation.
        let mut c = chunks.clone();
        c.last_mut().unwrap().intrinsic_last_values = None;
        assert!(assemble(&rnd, c).is_err());
        let mut bad = r.clone();
        bad.intrinsic.as_mut().unwrap().next_obs[3] = f32::NAN;
        assert_eq!(check_rollout(&rnd, &bad, &[]).unwrap_err().kind, RejectKind::NonFinite);
    }

    #[test]
    fn malformed_chunks_are_typed_rejections() {
        let s = spec(2, 8, 3);
        let r = rollout(2, 8, 3);
        let chunks = || rollout_to_chunks(&r, &[], &header(), 300);
        let kind = |c: Vec<TrajectoryChunk>| assemble(&s, c).unwrap_err().kind;
        // NaN in an observation.
        let mut c = chunks();
        let mut bad = r.clone();
        bad.obs[5] = f32::NAN;
        c[0].obs = Some(f32_tensor(&[c[0].obs.as_ref().unwrap().shape[0] as usize, 2, 3], &bad.obs[..c[0].obs.as_ref().unwrap().data.len() / 4]));
        assert_eq!(kind(c), RejectKind::NonFinite);
        // Wrong dtype and wrong shape.
        let mut c = chunks();
        c[0].rewards.as_mut().unwrap().dtype = Dtype::F64 as i32;
        assert_eq!(kind(c), RejectKind::BadDtype);
        let mut c = chunks();
        c[0].values.as_mut().unwrap().shape = vec![1, 1];
        assert_eq!(kind(c), RejectKind::BadShape);
        // Another number of environments than the run's.
        assert_eq!(assemble(&spec(3, 8, 3), chunks()).unwrap_err().kind, RejectKind::BadShape);
        // Out of order, missing the last chunk, oversized, action out of range.
        let mut c = chunks();
        c.swap(0, 1);
        assert_eq!(kind(c), RejectKind::OutOfOrder);
        let mut c = chunks();
        c.pop();
        assert_eq!(kind(c), RejectKind::Incomplete);
        let big = rollout_to_chunks(&r, &[], &header(), 1 << 20);
        assert_eq!(assemble(&RolloutSpec { max_chunk_bytes: 100, ..s.clone() }, big).unwrap_err().kind, RejectKind::Oversized);
        let mut c = chunks();
        c[0].actions = Some(u32_tensor(&[c[0].obs.as_ref().unwrap().shape[0] as usize, 2], &vec![5; 2 * c[0].obs.as_ref().unwrap().shape[0] as usize]));
        assert_eq!(kind(c), RejectKind::BadShape);
        // A bool that is not 0 or 1.
        let mut c = chunks();
        let t = c[0].terminated.as_mut().unwrap();
        let mut b = t.data.to_vec();
        b[0] = 7;
        t.data = Bytes::from(b);
        assert_eq!(kind(c), RejectKind::BadDtype);
    }

    #[test]
    fn weights_round_trip_and_refuse_garbage() {
        let s = PolicySnapshot {
            version: 9,
            infos: vec![ParamInfo { name: "a".into(), shape: vec![3, 1000] }, ParamInfo { name: "b".into(), shape: vec![7] }],
            params: vec![(0..3000).map(|x| x as f32).collect(), vec![-1.5; 7]],
        };
        let chunks = weights_to_chunks("r", &s, 200 * 1024);
        assert!(chunks.len() == 1);
        let chunks = weights_to_chunks("r", &s, 0);
        assert!(chunks.len() > 1);
        let mut a = WeightsAssembler::default();
        let mut out = None;
        for c in chunks.clone() {
            out = a.push(c).unwrap();
        }
        assert_eq!(out.unwrap(), s);
        let mut a = WeightsAssembler::default();
        assert!(a.push(chunks[1].clone()).is_err());
        let mut huge = chunks[0].clone();
        huge.manifest = vec![ParamSpec { name: "x".into(), shape: vec![u64::MAX, 2] }];
        assert!(WeightsAssembler::default().push(huge).is_err());
    }
}
