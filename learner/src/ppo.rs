//! PPO (thesis section 2.1.2; CleanRL's `ppo.py` / `ppo_continuous_action.py`): clipped
//! surrogate, optionally clipped value loss, entropy bonus, separate actor and critic
//! learning rates, global gradient-norm clipping, epochs x shuffled minibatches. One
//! implementation for every runtime: `Ppo::update(&Rollout)` never knows who collected it.

use burn::module::Module;
use burn::tensor::{Device, Int, Tensor, TensorData};
use devvfs_nets::checkpoint::export_params;
use devvfs_nets::optim::clip_global_norm;
use devvfs_nets::{
    burn, param_grads, param_infos, param_values, set_param_values, ActionSpec, ActionTensor, Actions, ActorCritic, ActorCriticConfig,
    Adam, AdamConfig, Checkpoint, ParamInfo, Rng, SpaceSpec,
};
use serde::{Deserialize, Serialize};

use crate::config::PpoConfig;
use crate::error::{LearnerError, Result};
use crate::rollout::Rollout;

/// Statistics of one `update`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct UpdateStats {
    pub policy_loss: f64,
    pub value_loss: f64,
    pub entropy: f64,
    pub approx_kl: f64,
    pub clip_fraction: f64,
    pub explained_variance: f64,
    pub grad_norm: f64,
    pub grad_steps: u64,
    /// Gradient steps skipped in this update for a non-finite loss or gradient.
    pub skipped_steps: u64,
    pub epochs_run: usize,
}

/// Counters and random state that make a resumed learner continue exactly.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PpoState {
    pub seed: u64,
    pub updates: u64,
    pub grad_steps: u64,
    pub skipped_steps: u64,
    pub consecutive_bad: u32,
    pub adam_step: u64,
    pub rng: [u64; 4],
    /// Multiplies both learning rates (linear annealing sets it from the progress).
    pub lr_scale: f64,
    pub policy_version: u64,
}

/// The metadata a PPO checkpoint's `meta.json` holds.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct PpoMeta {
    pub format: String,
    pub format_version: u32,
    pub algorithm: String,
    pub observation_space: SpaceSpec,
    pub action_space: SpaceSpec,
    pub net: ActorCriticConfig,
    pub ppo: PpoConfig,
    pub adam: AdamConfig,
    pub state: PpoState,
    /// Whatever the runner keeps (normalisation settings, counters, environment states).
    #[serde(default)]
    pub runner: serde_json::Value,
}

pub struct Ppo {
    pub config: PpoConfig,
    net_config: ActorCriticConfig,
    observation_space: SpaceSpec,
    action_space: SpaceSpec,
    device: Device,
    model: ActorCritic,
    infos: Vec<ParamInfo>,
    params: Vec<Vec<f32>>,
    /// 0 for actor parameters (and log_std), 1 for critic parameters.
    group: Vec<usize>,
    adam: Adam,
    rng: Rng,
    state: PpoState,
}

/// Builds the actor-critic shape for a pair of spaces.
pub fn net_config(config: &PpoConfig, observation_space: &SpaceSpec, action_space: &SpaceSpec) -> Result<ActorCriticConfig> {
    let action = match action_space {
        SpaceSpec::Discrete { n } => ActionSpec::Discrete { n: *n as usize },
        SpaceSpec::Box { low, .. } => ActionSpec::Gaussian { dim: low.len() },
    };
    let net = ActorCriticConfig {
        obs_dim: observation_space.flat_dim(),
        goal: config.network.goal.clone(),
        actor_hidden: config.network.hidden.clone(),
        critic_hidden: config.network.critic_hidden.clone().unwrap_or_else(|| config.network.hidden.clone()),
        activation: config.network.activation,
        action,
        log_std_init: config.network.log_std_init,
        value_heads: 1,
    };
    net.validate()?;
    Ok(net)
}

fn mean(xs: &[f64]) -> f64 {
    if xs.is_empty() {
        0.0
    } else {
        xs.iter().sum::<f64>() / xs.len() as f64
    }
}

fn scalar(t: Tensor<1>) -> Result<Vec<f64>> {
    let d = t.try_into_data().map_err(|e| LearnerError::Checkpoint(format!("tensor read: {e:?}")))?;
    Ok(d.convert::<f64>().try_into_vec::<f64>().map_err(|e| LearnerError::Checkpoint(format!("tensor read: {e:?}")))?)
}

impl Ppo {
    /// A fresh learner for an environment with these spaces (`observation_space` is the
    /// network's input: observation and goal).
    pub fn new(config: PpoConfig, observation_space: SpaceSpec, action_space: SpaceSpec, seed: u64) -> Result<Self> {
        config.validate()?;
        let net = net_config(&config, &observation_space, &action_space)?;
        let device = devvfs_nets::training_device();
        let model = ActorCritic::new(&net, seed, &device)?;
        let (infos, params) = param_values(&model)?;
        let group = infos.iter().map(|i| usize::from(i.name.starts_with("critic."))).collect();
        let adam = Adam::new(
            AdamConfig { beta1: config.adam_beta1, beta2: config.adam_beta2, eps: config.adam_eps },
            &infos.iter().map(|i| i.numel()).collect::<Vec<_>>(),
        );
        let rng = Rng::derive(seed, 0x5050_4f);
        let state = PpoState {
            seed,
            updates: 0,
            grad_steps: 0,
            skipped_steps: 0,
            consecutive_bad: 0,
            adam_step: 0,
            rng: rng.state(),
            lr_scale: 1.0,
            policy_version: 0,
        };
        Ok(Ppo { config, net_config: net, observation_space, action_space, device, model, infos, params, group, adam, rng, state })
    }

    pub fn state(&self) -> &PpoState {
        &self.state
    }
    pub fn net_config(&self) -> &ActorCriticConfig {
        &self.net_config
    }
    pub fn param_infos(&self) -> &[ParamInfo] {
        &self.infos
    }
    /// Current parameter values (burn layout, visiting order) — what a broadcast to actors sends.
    pub fn params(&self) -> &[Vec<f32>] {
        &self.params
    }

    /// Sets the learning-rate multiplier (1 = the configured rates).
    pub fn set_lr_scale(&mut self, scale: f64) {
        self.state.lr_scale = scale.clamp(0.0, 1.0);
    }

    /// The current policy on the inference device (no autodiff), for acting.
    pub fn policy(&self) -> ActorCritic {
        self.model.valid()
    }

    fn lrs(&self) -> Vec<f64> {
        let s = self.state.lr_scale;
        self.group.iter().map(|&g| s * if g == 0 { self.config.actor_learning_rate } else { self.config.critic_learning_rate }).collect()
    }

    /// One PPO update on a rollout: `ppo_epochs` passes of shuffled minibatches.
    pub fn update(&mut self, rollout: &Rollout) -> Result<UpdateStats> {
        let (discrete, width) = match self.net_config.action {
            ActionSpec::Discrete { .. } => (true, 1),
            ActionSpec::Gaussian { dim } => (false, dim),
        };
        if rollout.obs_dim != self.net_config.obs_dim {
            return Err(LearnerError::Rollout(format!("obs_dim {} but the network takes {}", rollout.obs_dim, self.net_config.obs_dim)));
        }
        rollout.validate(width, discrete)?;
        let c = self.config.clone();
        let (adv, ret) = rollout.gae(c.gamma, c.gae_lambda);
        let n = rollout.len();
        let od = rollout.obs_dim;
        let mb = c.minibatch_size.min(n);
        let mut order: Vec<usize> = (0..n).collect();
        let mut stats = UpdateStats::default();
        let (mut pl, mut vl, mut en, mut kl, mut cf, mut gn) = (vec![], vec![], vec![], vec![], vec![], vec![]);
        let lrs = self.lrs();
        'epochs: for _epoch in 0..c.ppo_epochs {
            stats.epochs_run += 1;
            self.rng.shuffle(&mut order);
            let mut epoch_kl = vec![];
            for chunk in order.chunks(mb) {
                // A trailing minibatch of one sample cannot normalise advantages; skip it (SB3 would too with its fixed batches).
                if chunk.len() < 2 {
                    continue;
                }
                let b = chunk.len();
                let mut obs = Vec::with_capacity(b * od);
                let (mut old_lp, mut a_mb, mut r_mb, mut v_mb) = (Vec::with_capacity(b), Vec::with_capacity(b), Vec::with_capacity(b), Vec::with_capacity(b));
                for &k in chunk {
                    obs.extend_from_slice(&rollout.obs[k * od..(k + 1) * od]);
                    old_lp.push(rollout.log_probs[k]);
                    a_mb.push(adv[k]);
                    r_mb.push(ret[k]);
                    v_mb.push(rollout.values[k]);
                }
                if c.normalize_advantages {
                    let m = a_mb.iter().map(|&x| x as f64).sum::<f64>() / b as f64;
                    let var = a_mb.iter().map(|&x| (x as f64 - m).powi(2)).sum::<f64>() / (b as f64 - 1.0);
                    let s = var.sqrt() + 1e-8;
                    a_mb.iter_mut().for_each(|x| *x = ((*x as f64 - m) / s) as f32);
                }
                let dev = &self.device;
                let actions = match &rollout.actions {
                    Actions::Discrete(a) => ActionTensor::Discrete(Tensor::<2, Int>::from_data(
                        TensorData::new(chunk.iter().map(|&k| a[k] as i64).collect::<Vec<_>>(), [b, 1]),
                        dev,
                    )),
                    Actions::Continuous(a) => {
                        let mut v = Vec::with_capacity(b * width);
                        for &k in chunk {
                            v.extend_from_slice(&a[k * width..(k + 1) * width]);
                        }
                        ActionTensor::Continuous(Tensor::from_data(TensorData::new(v, [b, width]), dev))
                    }
                };
                let t1 = |v: Vec<f32>| Tensor::<1>::from_data(TensorData::new(v, [b]), dev);
                let obs_t = Tensor::<2>::from_data(TensorData::new(obs, [b, od]), dev);
                let ev = self.model.evaluate(obs_t, &actions)?;
                let logratio = ev.log_prob - t1(old_lp);
                let ratio = logratio.clone().exp();
                let adv_t = t1(a_mb);
                let surr1 = ratio.clone() * adv_t.clone();
                let surr2 = ratio.clone().clamp(1.0 - c.clip_epsilon, 1.0 + c.clip_epsilon) * adv_t;
                let pg_loss = surr1.min_pair(surr2).mean().neg();
                let v = ev.values.narrow(1, 0, 1).squeeze_dim::<1>(1);
                let ret_t = t1(r_mb);
                let v_loss = match c.clip_value_loss {
                    None => (v - ret_t).square().mean().mul_scalar(0.5),
                    Some(cv) => {
                        let old_v = t1(v_mb);
                        let clipped = old_v.clone() + (v.clone() - old_v).clamp(-cv, cv);
                        (v - ret_t.clone()).square().max_pair((clipped - ret_t).square()).mean().mul_scalar(0.5)
                    }
                };
                let entropy = ev.entropy.mean();
                let loss = pg_loss.clone() + v_loss.clone().mul_scalar(c.value_coef) - entropy.clone().mul_scalar(c.entropy_coef);
                // Diagnostics, read once: losses, entropy, KL estimate ((r - 1) - log r), clip fraction.
                let lr_d = logratio.detach();
                let kl_t = (lr_d.clone().exp().sub_scalar(1.0) - lr_d.clone()).mean();
                let cf_t = lr_d.exp().sub_scalar(1.0).abs().greater_elem(c.clip_epsilon).float().mean();
                let diag = scalar(Tensor::cat(vec![loss.clone().detach(), pg_loss.detach(), v_loss.detach(), entropy.detach(), kl_t, cf_t], 0))?;
                let grads = loss.backward();
                let g = param_grads(&self.model, &grads)?;
                let mut g: Vec<Vec<f32>> = g.into_iter().zip(&self.infos).map(|(g, i)| g.unwrap_or_else(|| vec![0.0; i.numel()])).collect();
                let norm = clip_global_norm(&mut g, c.max_grad_norm);
                if !diag[0].is_finite() || !norm.is_finite() {
                    self.state.skipped_steps += 1;
                    self.state.consecutive_bad += 1;
                    stats.skipped_steps += 1;
                    tracing::warn!(loss = diag[0], grad_norm = norm, consecutive = self.state.consecutive_bad, "skipping a PPO gradient step with a non-finite loss or gradient");
                    if self.state.consecutive_bad >= c.max_consecutive_bad_updates {
                        return Err(LearnerError::Diverged { count: self.state.consecutive_bad, limit: c.max_consecutive_bad_updates });
                    }
                    continue;
                }
                self.state.consecutive_bad = 0;
                self.adam.step(&mut self.params, &g, &lrs)?;
                self.model = set_param_values(self.model.clone(), &self.params, &self.device)?;
                self.state.grad_steps += 1;
                stats.grad_steps += 1;
                pl.push(diag[1]);
                vl.push(diag[2]);
                en.push(diag[3]);
                kl.push(diag[4]);
                epoch_kl.push(diag[4]);
                cf.push(diag[5]);
                gn.push(norm);
            }
            if let Some(target) = c.target_kl {
                if mean(&epoch_kl) > target {
                    break 'epochs;
                }
            }
        }
        self.state.updates += 1;
        self.state.policy_version += 1;
        self.state.adam_step = self.adam.t;
        self.state.rng = self.rng.state();
        let var_y = variance(&ret);
        let resid: Vec<f32> = ret.iter().zip(&rollout.values).map(|(r, v)| r - v).collect();
        stats.explained_variance = if var_y == 0.0 { f64::NAN } else { 1.0 - variance(&resid) / var_y };
        stats.policy_loss = mean(&pl);
        stats.value_loss = mean(&vl);
        stats.entropy = mean(&en);
        stats.approx_kl = mean(&kl);
        stats.clip_fraction = mean(&cf);
        stats.grad_norm = mean(&gn);
        Ok(stats)
    }

    /// Everything needed to continue: weights, Adam moments (tensors) and config, spaces,
    /// counters and random state (meta). `runner` is stored as given.
    pub fn checkpoint(&self, runner: serde_json::Value) -> Result<Checkpoint> {
        let mut ck = Checkpoint { tensors: export_params("", &self.infos, &self.params), meta: serde_json::Value::Null };
        ck.add_adam("optim.", &self.infos, &self.adam);
        let meta = PpoMeta {
            format: "devvfs".into(),
            format_version: devvfs_nets::checkpoint::FORMAT_VERSION,
            algorithm: "ppo".into(),
            observation_space: self.observation_space.clone(),
            action_space: self.action_space.clone(),
            net: self.net_config.clone(),
            ppo: self.config.clone(),
            adam: self.adam.config.clone(),
            state: PpoState { adam_step: self.adam.t, rng: self.rng.state(), ..self.state.clone() },
            runner,
        };
        ck.meta = serde_json::to_value(meta).map_err(|e| LearnerError::Checkpoint(e.to_string()))?;
        Ok(ck)
    }

    /// A learner continuing exactly where `checkpoint` left off.
    pub fn from_checkpoint(ck: &Checkpoint) -> Result<(Self, serde_json::Value)> {
        let meta: PpoMeta = serde_json::from_value(ck.meta.clone()).map_err(|e| LearnerError::Checkpoint(format!("meta.json: {e}")))?;
        if meta.algorithm != "ppo" {
            return Err(LearnerError::Checkpoint(format!("algorithm is {:?}, not \"ppo\"", meta.algorithm)));
        }
        if meta.format_version != devvfs_nets::checkpoint::FORMAT_VERSION {
            return Err(LearnerError::Checkpoint(format!("format version {} (this build reads {})", meta.format_version, devvfs_nets::checkpoint::FORMAT_VERSION)));
        }
        let mut ppo = Ppo::new(meta.ppo.clone(), meta.observation_space.clone(), meta.action_space.clone(), meta.state.seed)?;
        if ppo.net_config != meta.net {
            return Err(LearnerError::Checkpoint("the network config does not match the PPO config and spaces".into()));
        }
        ppo.adam.config = meta.adam.clone();
        let infos = param_infos(&ppo.model);
        ppo.params = ck.import_params("", &infos)?;
        ck.load_adam("optim.", &infos, &mut ppo.adam)?;
        ppo.adam.t = meta.state.adam_step;
        ppo.rng = Rng::from_state(meta.state.rng);
        ppo.state = meta.state.clone();
        ppo.model = set_param_values(ppo.model, &ppo.params, &ppo.device)?;
        Ok((ppo, meta.runner))
    }
}

fn variance(xs: &[f32]) -> f64 {
    let n = xs.len() as f64;
    if n == 0.0 {
        return 0.0;
    }
    let m = xs.iter().map(|&x| x as f64).sum::<f64>() / n;
    xs.iter().map(|&x| (x as f64 - m).powi(2)).sum::<f64>() / n
}
