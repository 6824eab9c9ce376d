//! Double DQN (thesis section 2.1.1, van Hasselt et al. 2016), the thesis's discrete selector
//! over Value Function Spaces (Tables C.3, D.3, E.3): online and target Q-networks, replay,
//! epsilon-greedy with a linear schedule, SMDP targets `R + gamma^tau * Q'(s', argmax Q(s'))`.
//!
//! One implementation for every runtime: whoever steps the environment (the in-process
//! [`crate::ddqn_runner`], or a selector's option executor) hands transitions to
//! [`Ddqn::observe`], and calls [`Ddqn::update`] whenever `observe` says one is due.
//!
//! # Semantics (as Stable-Baselines3's `DQN`, which the thesis's "Default" column matches)
//! - Counting is per transition (an environment step, or for a selector one option).
//! - Epsilon falls linearly from `epsilon_start` to `epsilon_end` over the first
//!   `epsilon_decay_fraction` of the run's transition budget, then stays; before
//!   `learning_starts` transitions, actions are uniform at random ([`Ddqn::acting_epsilon`] = 1).
//! - Every `train_frequency` transitions, once more than `learning_starts` were seen, an
//!   update runs `updates_per_option` gradient steps on minibatches sampled uniformly with
//!   replacement.
//! - The target network is a hard copy of the online one, taken every `target_sync_period`
//!   transitions (SB3 `target_update_interval`, tau = 1). Options, off by default: count the
//!   period in gradient steps instead ([`TargetSyncUnit::GradientSteps`]), and blend instead
//!   of copy (Polyak, `target_update_tau` < 1).
//! - Loss: Huber (smooth L1, delta 1) by default, as SB3 and the original DQN's error clipping;
//!   the thesis writes the squared error, which is [`DdqnLoss::Mse`] (CleanRL's choice). Both
//!   average over the batch.
//! - A gradient step whose loss or gradient norm is NaN or infinite is skipped, counted and
//!   logged; `max_consecutive_bad_updates` in a row fail the run ([`LearnerError::Diverged`]),
//!   as in [`crate::ppo`].

use burn::module::Module;
use burn::tensor::{Device, Int, Tensor, TensorData};
use devvfs_nets::checkpoint::export_params;
use devvfs_nets::optim::clip_global_norm;
use devvfs_nets::{
    burn, param_grads, param_infos, param_values, set_param_values, Activation, Adam, AdamConfig, Checkpoint, Net, NetConfig, ParamInfo, Rng,
    };
use devvfs_core::Space;
use devvfs_sampling::argmax;
use serde::{Deserialize, Serialize};

pub use crate::ddqn_config::{DdqnConfig, DdqnLoss, QInit, QNetworkConfig, TargetSyncUnit};
use crate::error::{LearnerError, Result};
use crate::replay::{ReplayBuffer, ReplayState};
use devvfs_core::{Transition, TransitionBatch};

fn qnet(hidden: &[usize]) -> QNetworkConfig {
    QNetworkConfig { hidden: hidden.to_vec(), activation: Activation::Relu, init: QInit::Torch }
}

impl DdqnConfig {
    /// Table C.3: LunarLander DDQN selector.
    pub fn lunar_lander_selector() -> Self {
        DdqnConfig {
            network: qnet(&[16, 16]),
            learning_rate: 1e-3,
            anneal_lr: false,
            batch_size: 256,
            replay_buffer_size: 2000,
            gamma: 0.999,
            updates_per_option: 2,
            train_frequency: 1,
            learning_starts: 100,
            epsilon_start: 1.0,
            epsilon_end: 0.0,
            epsilon_decay_fraction: 0.5,
            // Table C.3 lists none; D.3 / E.3's 1000 syncs 3 times in the 3,334 decisions of
            // Table 5.2's T=75 budget, and the selector had not learned (docs/DECISIONS.md).
            target_sync_period: 25,
            target_sync_unit: TargetSyncUnit::Transitions,
            target_update_tau: 1.0,
            loss: DdqnLoss::Huber,
            max_grad_norm: Some(10.0),
            max_consecutive_bad_updates: 10,
            adam_beta1: 0.9,
            adam_beta2: 0.999,
            adam_eps: 1e-8,
        }
    }
    /// Table D.3: BipedalWalker DDQN selector.
    pub fn bipedal_walker_selector() -> Self {
        DdqnConfig { batch_size: 128, epsilon_decay_fraction: 0.75, target_sync_period: 1000, ..Self::lunar_lander_selector() }
    }
    /// Table E.3: Humanoid DDQN selector.
    pub fn humanoid_selector() -> Self {
        DdqnConfig { batch_size: 128, updates_per_option: 1, epsilon_decay_fraction: 0.75, target_sync_period: 1000, ..Self::lunar_lander_selector() }
    }
}

/// Statistics of one [`Ddqn::update`] (means over its gradient steps that were taken).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct DdqnStats {
    pub loss: f64,
    /// Mean Q(s, a) of the sampled transitions.
    pub q_mean: f64,
    /// Mean TD target y.
    pub target_mean: f64,
    /// Gradient norm before clipping.
    pub grad_norm: f64,
    pub grad_steps: u64,
    /// Gradient steps skipped in this update for a non-finite loss or gradient.
    pub skipped_steps: u64,
    /// Epsilon on the schedule when the update ran.
    pub epsilon: f64,
    /// The learning rate of the update's steps (after annealing).
    #[serde(default)]
    pub learning_rate: f64,
}

/// Counters that make a resumed learner continue exactly.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DdqnState {
    pub seed: u64,
    /// The run's transition budget (the epsilon schedule's length is a fraction of it).
    pub total_steps: u64,
    /// Transitions observed: the epsilon schedule's position.
    pub steps: u64,
    /// Transitions since the last update was due.
    pub since_update: u64,
    pub updates: u64,
    pub grad_steps: u64,
    pub skipped_steps: u64,
    pub consecutive_bad: u32,
    pub target_syncs: u64,
    pub adam_step: u64,
    /// Bumped whenever the online weights change (what actors compare against).
    pub policy_version: u64,
}

/// The metadata a DDQN checkpoint's `meta.json` holds.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct DdqnMeta {
    pub format: String,
    pub format_version: u32,
    pub algorithm: String,
    pub observation_space: Space,
    pub action_space: Space,
    /// The online and target networks' shape.
    pub net: NetConfig,
    pub ddqn: DdqnConfig,
    pub adam: AdamConfig,
    pub state: DdqnState,
    /// Position and random state of the replay buffer (always written); its contents are in
    /// the `replay.*` tensors when `replay_included`.
    pub replay: ReplayState,
    pub replay_included: bool,
    /// Whatever the runner keeps (environment states, episode counters, exploration rng).
    #[serde(default)]
    pub runner: serde_json::Value,
}

/// Tensor-name prefixes in a DDQN checkpoint.
pub const ONLINE_PREFIX: &str = "q.";
pub const TARGET_PREFIX: &str = "q_target.";
pub const OPTIM_PREFIX: &str = "optim.";
pub const REPLAY_PREFIX: &str = "replay.";

#[derive(Debug)]
pub struct Ddqn {
    pub config: DdqnConfig,
    net_config: NetConfig,
    observation_space: Space,
    action_space: Space,
    n_actions: usize,
    device: Device,
    infer_device: Device,
    online: Net,
    target: Net,
    infos: Vec<ParamInfo>,
    params: Vec<Vec<f32>>,
    target_params: Vec<Vec<f32>>,
    adam: Adam,
    replay: ReplayBuffer,
    batch: TransitionBatch,
    state: DdqnState,
}

/// One DDQN gradient step's loss, mean Q(s, a), mean TD target and gradient norm (before
/// clipping).
struct StepDiagnostics {
    loss: f64,
    q_mean: f64,
    target_mean: f64,
    grad_norm: f64,
}

fn to_vec<const D: usize>(t: Tensor<D>) -> Result<Vec<f32>> {
    Ok(devvfs_nets::tensor_to_vec(t)?)
}

/// Sets subnormal values (|x| < 2^-126, about 1.2e-38) to zero.
///
/// Adam's first moment of a parameter whose gradient is zero (a dead ReLU unit's weights)
/// decays by beta1 every step into the subnormal range and then stays there: round-to-nearest
/// maps `0.9 * k * 2^-149` back to `k * 2^-149` for small k, so it never reaches 0. On x86
/// every arithmetic operation on a subnormal takes a microcode assist (~100x slower); on
/// CartPole's [256, 256] Q-network about 45% of the moments ended up so, and Adam took 45% of
/// the whole training's time. Values this small move no weight (the step is `lr * m / (sqrt(v)
/// + eps)` with eps >= 1e-8), so flushing them changes nothing but the speed.
fn flush_subnormals(vs: &mut [Vec<f32>]) {
    for v in vs {
        for x in v.iter_mut() {
            // Branch-free (vectorises): keep x where |x| >= MIN_POSITIVE or x is 0.
            *x = if x.abs() < f32::MIN_POSITIVE { 0.0 } else { *x };
        }
    }
}

impl Ddqn {
    /// A fresh learner for these spaces (Box observations, Discrete actions) whose epsilon
    /// schedule spans `total_steps` transitions.
    pub fn new(config: DdqnConfig, observation_space: Space, action_space: Space, total_steps: u64, seed: u64) -> Result<Self> {
        config.validate()?;
        let n_actions = match action_space {
            Space::Discrete { n } if n >= 1 => n as usize,
            _ => return Err(LearnerError::Config { field: "action_space", value: format!("{action_space:?}"), allowed: "Discrete with at least 1 action" }),
        };
        let obs_dim = match &observation_space {
            Space::Box { low, .. } if !low.is_empty() => low.len(),
            _ => return Err(LearnerError::Config { field: "observation_space", value: format!("{observation_space:?}"), allowed: "a non-empty Box" }),
        };
        let net_config = NetConfig::mlp(obs_dim, &config.network.hidden, config.network.activation, n_actions, 1.0);
        let device = devvfs_nets::training_device();
        let infer_device = devvfs_nets::inference_device();
        let mut rng = Rng::derive(seed, 0x0051_444e);
        let mut online = Net::new(&net_config, &mut rng, &device)?;
        if config.network.init == QInit::Torch {
            let values = devvfs_nets::torch_init::torch_default_values(&param_infos(&online), &mut rng)?;
            online = set_param_values(online, &values, &device)?;
        }
        let (infos, params) = param_values(&online)?;
        let target = online.valid();
        let adam = Adam::new(
            AdamConfig { beta1: config.adam_beta1, beta2: config.adam_beta2, eps: config.adam_eps },
            &infos.iter().map(|i| i.numel()).collect::<Vec<_>>(),
        );
        let replay = ReplayBuffer::new(config.replay_buffer_size, obs_dim, Rng::derive(seed, 0x5245_504c))?;
        let state = DdqnState {
            seed,
            total_steps,
            steps: 0,
            since_update: 0,
            updates: 0,
            grad_steps: 0,
            skipped_steps: 0,
            consecutive_bad: 0,
            target_syncs: 0,
            adam_step: 0,
            policy_version: 0,
        };
        Ok(Ddqn {
            config,
            net_config,
            observation_space,
            action_space,
            n_actions,
            device,
            infer_device,
            online,
            target,
            infos,
            target_params: params.clone(),
            params,
            adam,
            replay,
            batch: TransitionBatch::default(),
            state,
        })
    }

    pub fn state(&self) -> &DdqnState {
        &self.state
    }
    pub fn net_config(&self) -> &NetConfig {
        &self.net_config
    }
    pub fn n_actions(&self) -> usize {
        self.n_actions
    }
    pub fn observation_space(&self) -> &Space {
        &self.observation_space
    }
    pub fn action_space(&self) -> &Space {
        &self.action_space
    }
    pub fn replay(&self) -> &ReplayBuffer {
        &self.replay
    }
    pub fn param_infos(&self) -> &[ParamInfo] {
        &self.infos
    }
    /// Online parameter values (burn layout, visiting order): what a broadcast to actors sends.
    pub fn params(&self) -> &[Vec<f32>] {
        &self.params
    }
    pub fn target_params(&self) -> &[Vec<f32>] {
        &self.target_params
    }

    /// The online network on the inference device, for acting.
    pub fn policy(&self) -> Net {
        self.online.valid()
    }

    /// The learning rate at the current position (annealed if `anneal_lr`).
    pub fn learning_rate(&self) -> f64 {
        if self.config.anneal_lr && self.state.total_steps > 0 {
            self.config.learning_rate * (1.0 - self.state.steps as f64 / self.state.total_steps as f64).max(0.0)
        } else {
            self.config.learning_rate
        }
    }

    /// Sets the run's length in transitions, which the epsilon and learning-rate schedules
    /// span (a learner given a new step budget, fresh or resumed).
    pub fn set_total_steps(&mut self, total_steps: u64) {
        self.state.total_steps = total_steps;
    }

    /// Epsilon on the schedule at the current position.
    pub fn epsilon(&self) -> f64 {
        self.config.epsilon_at(self.state.steps, self.state.total_steps)
    }

    /// The epsilon to act with now: 1 (uniform actions) before `learning_starts`
    /// transitions, the schedule's value after.
    pub fn acting_epsilon(&self) -> f64 {
        if self.state.steps < self.config.learning_starts {
            1.0
        } else {
            self.epsilon()
        }
    }

    /// Stores a transition, advances the schedule and syncs the target network when due.
    /// Returns true when an update is due now (call [`Ddqn::update`]).
    pub fn observe(&mut self, t: &Transition<'_>) -> Result<bool> {
        if t.action as usize >= self.n_actions {
            return Err(LearnerError::Rollout(format!("replay transition: action {} outside 0..{}", t.action, self.n_actions)));
        }
        self.replay.push(t)?;
        self.state.steps += 1;
        self.state.since_update += 1;
        if self.config.target_sync_unit == TargetSyncUnit::Transitions && self.state.steps.is_multiple_of(self.config.target_sync_period) {
            self.sync_target()?;
        }
        if self.state.since_update >= self.config.train_frequency as u64 {
            self.state.since_update = 0;
            return Ok(self.state.steps > self.config.learning_starts);
        }
        Ok(false)
    }

    /// Copies the online weights into the target network (or with `target_update_tau` < 1
    /// blends them in).
    pub fn sync_target(&mut self) -> Result<()> {
        let tau = self.config.target_update_tau;
        if tau >= 1.0 {
            self.target_params.clone_from(&self.params);
        } else {
            let tau = tau as f32;
            for (t, p) in self.target_params.iter_mut().zip(&self.params) {
                for (t, &p) in t.iter_mut().zip(p) {
                    *t += tau * (p - *t);
                }
            }
        }
        self.target = set_param_values(self.target.clone(), &self.target_params, &self.infer_device)?;
        self.state.target_syncs += 1;
        Ok(())
    }

    /// One update: `updates_per_option` gradient steps on sampled minibatches.
    pub fn update(&mut self) -> Result<DdqnStats> {
        let mut stats = DdqnStats { epsilon: self.epsilon(), learning_rate: self.learning_rate(), ..Default::default() };
        let (mut loss, mut q, mut y, mut gn) = (0.0, 0.0, 0.0, 0.0);
        for _ in 0..self.config.updates_per_option {
            match self.gradient_step()? {
                Some(step) => {
                    loss += step.loss;
                    q += step.q_mean;
                    y += step.target_mean;
                    gn += step.grad_norm;
                    stats.grad_steps += 1;
                }
                None => stats.skipped_steps += 1,
            }
        }
        if stats.grad_steps > 0 {
            let n = stats.grad_steps as f64;
            (stats.loss, stats.q_mean, stats.target_mean, stats.grad_norm) = (loss / n, q / n, y / n, gn / n);
            self.state.policy_version += 1;
        }
        self.state.updates += 1;
        self.state.adam_step = self.adam.t;
        Ok(stats)
    }

    /// One gradient step; `None` when it was skipped for a non-finite loss or gradient.
    fn gradient_step(&mut self) -> Result<Option<StepDiagnostics>> {
        let (bs, d, na) = (self.config.batch_size, self.replay.obs_dim(), self.n_actions);
        self.replay.sample(bs, &mut self.batch)?;
        let b = &self.batch;
        // Targets, without gradients: the online net picks a', the target net evaluates it.
        let next = Tensor::<2>::from_data(TensorData::new(b.next_obs.clone(), [bs, d]), &self.infer_device);
        let q_next_online = to_vec(self.online.valid().forward(next.clone()))?;
        let q_next_target = to_vec(self.target.forward(next))?;
        let gamma = self.config.gamma;
        let mut y = vec![0.0f32; bs];
        let mut y_sum = 0.0f64;
        for k in 0..bs {
            let mut target = b.rewards[k] as f64;
            if !b.terminated[k] {
                let a = argmax(&q_next_online[k * na..(k + 1) * na]);
                target += gamma.powi(b.taus[k].min(i32::MAX as u32) as i32) * q_next_target[k * na + a] as f64;
            }
            y[k] = target as f32;
            y_sum += target;
        }
        let dev = &self.device;
        let obs = Tensor::<2>::from_data(TensorData::new(b.obs.clone(), [bs, d]), dev);
        let actions = Tensor::<2, Int>::from_data(TensorData::new(b.actions.iter().map(|&a| a as i64).collect::<Vec<_>>(), [bs, 1]), dev);
        let q_sa = self.online.forward(obs).gather(1, actions).squeeze_dim::<1>(1);
        let diff = q_sa.clone() - Tensor::<1>::from_data(TensorData::new(y, [bs]), dev);
        let loss = match self.config.loss {
            DdqnLoss::Huber => {
                let abs = diff.abs();
                let quad = abs.clone().clamp_max(1.0);
                (quad.clone().square().mul_scalar(0.5) + (abs - quad)).mean()
            }
            DdqnLoss::Mse => diff.square().mean(),
        };
        let loss_and_q = to_vec(Tensor::cat(vec![loss.clone().detach(), q_sa.detach().mean()], 0))?;
        let grads = loss.backward();
        let g = param_grads(&self.online, &grads)?;
        let mut g: Vec<Vec<f32>> = g.into_iter().zip(&self.infos).map(|(g, i)| g.unwrap_or_else(|| vec![0.0; i.numel()])).collect();
        let norm = match self.config.max_grad_norm {
            Some(c) => clip_global_norm(&mut g, c),
            None => devvfs_nets::optim::global_norm(&g),
        };
        let loss_v = loss_and_q[0] as f64;
        if !loss_v.is_finite() || !norm.is_finite() {
            self.state.skipped_steps += 1;
            self.state.consecutive_bad += 1;
            tracing::warn!(loss = loss_v, grad_norm = norm, consecutive = self.state.consecutive_bad, "skipping a DDQN gradient step with a non-finite loss or gradient");
            if self.state.consecutive_bad >= self.config.max_consecutive_bad_updates {
                return Err(LearnerError::Diverged { count: self.state.consecutive_bad, limit: self.config.max_consecutive_bad_updates });
            }
            return Ok(None);
        }
        self.state.consecutive_bad = 0;
        let lrs = vec![self.learning_rate(); self.params.len()];
        self.adam.step(&mut self.params, &g, &lrs)?;
        flush_subnormals(&mut self.adam.m);
        flush_subnormals(&mut self.adam.v);
        self.online = set_param_values(self.online.clone(), &self.params, &self.device)?;
        self.state.grad_steps += 1;
        if self.config.target_sync_unit == TargetSyncUnit::GradientSteps && self.state.grad_steps.is_multiple_of(self.config.target_sync_period) {
            self.sync_target()?;
        }
        Ok(Some(StepDiagnostics { loss: loss_v, q_mean: loss_and_q[1] as f64, target_mean: y_sum / bs as f64, grad_norm: norm }))
    }

    /// Everything needed to continue: both networks, Adam moments (tensors), config, spaces,
    /// counters, schedule position and random state (meta), and with `include_replay` the
    /// buffer's contents (without, a resumed learner starts from an empty buffer). `runner`
    /// is stored as given.
    pub fn checkpoint(&self, include_replay: bool, runner: serde_json::Value) -> Result<Checkpoint> {
        let prefixed = |p: &str| -> Vec<ParamInfo> { self.infos.iter().map(|i| ParamInfo { name: format!("{p}{}", i.name), shape: i.shape.clone() }).collect() };
        let online = prefixed(ONLINE_PREFIX);
        let mut ck = Checkpoint { tensors: export_params("", &online, &self.params), meta: serde_json::Value::Null };
        ck.tensors.extend(export_params("", &prefixed(TARGET_PREFIX), &self.target_params));
        ck.add_adam(OPTIM_PREFIX, &online, &self.adam);
        if include_replay {
            self.replay.add_to_checkpoint(&mut ck, REPLAY_PREFIX);
        }
        let meta = DdqnMeta {
            format: "devvfs".into(),
            format_version: devvfs_nets::checkpoint::FORMAT_VERSION,
            algorithm: "ddqn".into(),
            observation_space: self.observation_space.clone(),
            action_space: self.action_space.clone(),
            net: self.net_config.clone(),
            ddqn: self.config.clone(),
            adam: self.adam.config.clone(),
            state: DdqnState { adam_step: self.adam.t, ..self.state.clone() },
            replay: self.replay.state(),
            replay_included: include_replay,
            runner,
        };
        ck.meta = serde_json::to_value(meta).map_err(|e| LearnerError::Checkpoint(e.to_string()))?;
        Ok(ck)
    }

    /// A learner continuing exactly where `ck` left off (exactly, if the replay buffer was
    /// included), and the runner's part of the metadata.
    pub fn from_checkpoint(ck: &Checkpoint) -> Result<(Self, serde_json::Value)> {
        let meta: DdqnMeta = serde_json::from_value(ck.meta.clone()).map_err(|e| LearnerError::Checkpoint(format!("meta.json: {e}")))?;
        if meta.algorithm != "ddqn" {
            return Err(LearnerError::Checkpoint(format!("algorithm is {:?}, not \"ddqn\"", meta.algorithm)));
        }
        if meta.format_version != devvfs_nets::checkpoint::FORMAT_VERSION {
            return Err(LearnerError::Checkpoint(format!("format version {} (this build reads {})", meta.format_version, devvfs_nets::checkpoint::FORMAT_VERSION)));
        }
        let mut q = Ddqn::new(meta.ddqn.clone(), meta.observation_space.clone(), meta.action_space.clone(), meta.state.total_steps, meta.state.seed)?;
        if q.net_config != meta.net {
            return Err(LearnerError::Checkpoint("the network config does not match the DDQN config and spaces".into()));
        }
        let infos = param_infos(&q.online);
        let prefixed = |p: &str| -> Vec<ParamInfo> { infos.iter().map(|i| ParamInfo { name: format!("{p}{}", i.name), shape: i.shape.clone() }).collect() };
        let online = prefixed(ONLINE_PREFIX);
        q.params = ck.import_params("", &online)?;
        q.target_params = ck.import_params("", &prefixed(TARGET_PREFIX))?;
        q.adam.config = meta.adam.clone();
        ck.load_adam(OPTIM_PREFIX, &online, &mut q.adam)?;
        q.adam.t = meta.state.adam_step;
        if meta.replay.obs_dim != q.replay.obs_dim() || meta.replay.capacity != q.replay.capacity() {
            return Err(LearnerError::Checkpoint("the replay buffer's shape does not match the DDQN config".into()));
        }
        q.replay = if meta.replay_included {
            ReplayBuffer::from_checkpoint(ck, REPLAY_PREFIX, &meta.replay)?
        } else {
            ReplayBuffer::new(meta.replay.capacity, meta.replay.obs_dim, Rng::from_state(meta.replay.rng))?
        };
        q.state = meta.state.clone();
        q.online = set_param_values(q.online, &q.params, &q.device)?;
        q.target = set_param_values(q.target, &q.target_params, &q.infer_device)?;
        Ok((q, meta.runner))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use devvfs_sampling::{epsilon_greedy, q_values};

    fn boxed(d: usize) -> Space {
        Space::Box { low: vec![-1.0; d], high: vec![1.0; d] }
    }

    #[test]
    fn presets_are_valid_and_bad_values_name_their_field() {
        for c in [DdqnConfig::lunar_lander_selector(), DdqnConfig::bipedal_walker_selector(), DdqnConfig::humanoid_selector()] {
            c.validate().unwrap();
        }
        for (c, field, allowed) in [
            (DdqnConfig { gamma: 0.0, ..Default::default() }, "`gamma`", "0 < value <= 1"),
            (DdqnConfig { epsilon_end: 1.5, ..Default::default() }, "`epsilon_end`", "0 <= value <= 1"),
            (DdqnConfig { batch_size: 0, ..Default::default() }, "`batch_size`", "1..="),
            (DdqnConfig { learning_rate: f64::NAN, ..Default::default() }, "`learning_rate`", "0 < value <= 1"),
            (DdqnConfig { target_sync_period: 0, ..Default::default() }, "`target_sync_period`", "at least 1"),
            (DdqnConfig { target_update_tau: 0.0, ..Default::default() }, "`target_update_tau`", "0 < value <= 1"),
            (DdqnConfig { max_grad_norm: Some(-1.0), ..Default::default() }, "`max_grad_norm`", "> 0"),
        ] {
            let e = c.validate().unwrap_err().to_string();
            assert!(e.contains(field) && e.contains(allowed), "{e}");
        }
        let c: DdqnConfig = serde_json::from_str(r#"{"batch_size": 64, "loss": "mse"}"#).unwrap();
        assert_eq!((c.batch_size, c.loss, c.replay_buffer_size), (64, DdqnLoss::Mse, 2000));
        assert!(serde_json::from_str::<DdqnConfig>(r#"{"batchsize": 64}"#).is_err());
        assert!(Ddqn::new(DdqnConfig::default(), boxed(3), boxed(2), 100, 0).unwrap_err().to_string().contains("action_space"));
    }

    #[test]
    fn argmax_and_epsilon_greedy() {
        assert_eq!(argmax(&[0.0, 2.0, 2.0, -1.0]), 1);
        assert_eq!(argmax(&[f32::NAN, 1.0]), 1);
        let q = [0.0f32, 1.0, 5.0, 0.0];
        let mut out = Vec::new();
        epsilon_greedy(&q, 2, 0.0, &mut Rng::new(1), &mut out);
        assert_eq!(out, vec![1, 0]);
        let mut counts = [0usize; 2];
        let mut rng = Rng::new(2);
        for _ in 0..10_000 {
            epsilon_greedy(&q[..2], 2, 0.5, &mut rng, &mut out);
            counts[out[0] as usize] += 1;
        }
        // P(action 0) = 0.5 * 0.5.
        assert!((counts[0] as f64 / 10_000.0 - 0.25).abs() < 0.02, "{counts:?}");
    }

    /// A two-state chain: from state A, action 1 gives reward 1 and ends; action 0 gives 0
    /// and moves to B over `tau` steps, where any action gives 2 and ends. With gamma 0.9 and
    /// tau 2, Q(A, 0) = 0.81 * 2 = 1.62 > Q(A, 1) = 1; with tau 5 Q(A, 0) = 0.9^5 * 2 = 1.18.
    #[test]
    fn learns_smdp_discounting_and_termination() {
        for (tau, want_q0) in [(2u32, 1.62f64), (5, 0.9f64.powi(5) * 2.0)] {
            let cfg = DdqnConfig {
                network: qnet(&[16]),
                learning_rate: 1e-2,
                batch_size: 32,
                gamma: 0.9,
                learning_starts: 0,
                target_sync_period: 20,
                loss: DdqnLoss::Mse,
                ..Default::default()
            };
            let mut q = Ddqn::new(cfg, boxed(2), Space::Discrete { n: 2 }, 10_000, 3).unwrap();
            let (a, b) = ([1.0f32, 0.0], [0.0f32, 1.0]);
            for i in 0..3000u32 {
                let t = match i % 3 {
                    0 => Transition { obs: &a, action: 1, reward: 1.0, next_obs: &a, terminated: true, tau: 1 },
                    1 => Transition { obs: &a, action: 0, reward: 0.0, next_obs: &b, terminated: false, tau },
                    _ => Transition { obs: &b, action: i % 2, reward: 2.0, next_obs: &b, terminated: true, tau: 1 },
                };
                if q.observe(&t).unwrap() {
                    q.update().unwrap();
                }
            }
            let v = q_values(&q.policy(), &[1.0, 0.0, 0.0, 1.0], &devvfs_nets::inference_device()).unwrap();
            assert!((v[0] as f64 - want_q0).abs() < 0.1, "tau {tau}: Q(A) = {:?}", &v[..2]);
            assert!((v[1] - 1.0).abs() < 0.1, "{v:?}");
            assert!((v[2] - 2.0).abs() < 0.1 && (v[3] - 2.0).abs() < 0.1, "{v:?}");
            assert_eq!(q.state().target_syncs, 3000 / 20);
        }
    }

    #[test]
    fn target_sync_counts_gradient_steps_and_blends_with_tau() {
        let o = [0.5f32, -0.5];
        let t = Transition { obs: &o, action: 1, reward: 1.0, next_obs: &o, terminated: false, tau: 1 };
        // Transitions (the default): a period of 1 syncs on every observe, never inside an update.
        let cfg = DdqnConfig { network: qnet(&[8]), batch_size: 4, learning_starts: 0, train_frequency: 1, updates_per_option: 4, target_sync_period: 1, ..Default::default() };
        let mut q = Ddqn::new(cfg.clone(), boxed(2), Space::Discrete { n: 2 }, 100, 0).unwrap();
        assert!(q.observe(&t).unwrap());
        assert_eq!(q.state().target_syncs, 1);
        q.update().unwrap();
        assert_eq!(q.state().target_syncs, 1);
        assert_ne!(q.target_params(), q.params(), "the target does not move during an update");
        // Gradient steps, period 2: two syncs in an update of four steps, the last after it.
        let cfg = DdqnConfig { target_sync_unit: TargetSyncUnit::GradientSteps, target_sync_period: 2, ..cfg };
        let mut q = Ddqn::new(cfg.clone(), boxed(2), Space::Discrete { n: 2 }, 100, 0).unwrap();
        assert!(q.observe(&t).unwrap());
        assert_eq!(q.state().target_syncs, 0);
        q.update().unwrap();
        assert_eq!(q.state().target_syncs, 2);
        assert_eq!(q.target_params(), q.params());
        // Polyak: tau 0.25 moves the target a quarter of the way.
        let mut q = Ddqn::new(DdqnConfig { target_update_tau: 0.25, target_sync_period: 1000, ..cfg }, boxed(2), Space::Discrete { n: 2 }, 100, 0).unwrap();
        assert!(q.observe(&t).unwrap());
        q.update().unwrap();
        let (before, online) = (q.target_params().to_vec(), q.params().to_vec());
        q.sync_target().unwrap();
        for ((a, b), c) in before.iter().flatten().zip(online.iter().flatten()).zip(q.target_params().iter().flatten()) {
            assert!((c - (a + 0.25 * (b - a))).abs() <= 1e-6, "{a} {b} {c}");
        }
        assert!(before != online);
    }

    #[test]
    fn flush_subnormals_zeroes_only_subnormals() {
        let mut v = vec![vec![1e-39f32, -1e-40, f32::MIN_POSITIVE, -2e-38, 0.0, 1.0, -3.5, 1e-45]];
        flush_subnormals(&mut v);
        assert_eq!(v[0], vec![0.0, 0.0, f32::MIN_POSITIVE, -2e-38, 0.0, 1.0, -3.5, 0.0]);
    }

    #[test]
    fn non_finite_steps_are_skipped_then_fail_the_run() {
        let cfg = DdqnConfig { network: qnet(&[8]), batch_size: 8, learning_starts: 0, max_consecutive_bad_updates: 3, updates_per_option: 2, ..Default::default() };
        let mut q = Ddqn::new(cfg, boxed(2), Space::Discrete { n: 2 }, 100, 0).unwrap();
        let o = [0.5f32, 0.5];
        assert!(q.observe(&Transition { obs: &o, action: 0, reward: 1.0, next_obs: &o, terminated: true, tau: 1 }).unwrap());
        let good = q.update().unwrap();
        assert_eq!((good.grad_steps, good.skipped_steps), (2, 0));
        // Poison the online weights: every loss is NaN from now on. The head's bias for the
        // stored action, so no activation stands between it and the loss (a NaN hidden
        // pre-activation reaches the loss only through a ReLU that propagates NaN).
        let head_bias = q.params.len() - 1;
        q.params[head_bias][0] = f32::NAN;
        q.online = set_param_values(q.online.clone(), &q.params, &q.device).unwrap();
        let s = q.update().unwrap();
        assert_eq!((s.grad_steps, s.skipped_steps), (0, 2));
        assert_eq!(q.state().skipped_steps, 2);
        let before = q.params.clone();
        let e = q.update().unwrap_err();
        assert!(matches!(e, LearnerError::Diverged { count: 3, limit: 3 }), "{e}");
        assert_eq!(q.params[1], before[1], "skipped steps leave the weights alone");
    }

    #[test]
    fn save_then_load_is_exact_and_resume_continues() {
        let cfg = DdqnConfig { network: qnet(&[8, 8]), batch_size: 16, learning_starts: 10, target_sync_period: 7, replay_buffer_size: 50, ..Default::default() };
        let mut q = Ddqn::new(cfg, boxed(3), Space::Discrete { n: 3 }, 500, 5).unwrap();
        let feed = |q: &mut Ddqn, from: u32, to: u32| -> Vec<DdqnStats> {
            let mut out = Vec::new();
            for i in from..to {
                let x = (i as f32 * 0.37).sin();
                let o = [x, -x, 0.5 * x];
                let n = [x * 0.9, 0.1, -x];
                if q.observe(&Transition { obs: &o, action: i % 3, reward: x, next_obs: &n, terminated: i % 11 == 0, tau: 1 + i % 3 }).unwrap() {
                    out.push(q.update().unwrap());
                }
            }
            out
        };
        feed(&mut q, 0, 40);
        let dir = std::env::temp_dir().join(format!("devvfs-ddqn-ck-{}", std::process::id()));
        q.checkpoint(true, serde_json::json!({"k": 1})).unwrap().save(&dir).unwrap();
        let (mut r, runner) = Ddqn::from_checkpoint(&Checkpoint::load(&dir).unwrap()).unwrap();
        assert_eq!(runner["k"], 1);
        assert_eq!(r.params, q.params);
        assert_eq!(r.target_params, q.target_params);
        assert_eq!((&r.adam.m, &r.adam.v, r.adam.t), (&q.adam.m, &q.adam.v, q.adam.t));
        assert_eq!(r.state, q.state);
        assert_eq!(r.replay, q.replay);
        assert_eq!(r.epsilon(), q.epsilon());
        let a = feed(&mut q, 40, 90);
        let b = feed(&mut r, 40, 90);
        assert_eq!(a, b);
        assert_eq!(r.params, q.params);
        // Without the buffer: weights and counters come back, the buffer starts empty.
        let ck = q.checkpoint(false, serde_json::Value::Null).unwrap();
        assert!(ck.tensors.iter().all(|t| !t.name.starts_with(REPLAY_PREFIX)));
        let (s, _) = Ddqn::from_checkpoint(&ck).unwrap();
        assert!(s.replay.is_empty());
        assert_eq!(s.params, q.params);
        assert_eq!(s.state, q.state);
        // Tensor names.
        let names: Vec<&str> = ck.tensors.iter().map(|t| t.name.as_str()).collect();
        for n in ["q.base.0.weight", "q.head.bias", "q_target.base.1.weight", "optim.m.q.head.weight", "optim.v.q.base.0.bias"] {
            assert!(names.contains(&n), "{n} missing from {names:?}");
        }
        let _ = std::fs::remove_dir_all(&dir);
    }
}
