//! The PPO actor-critic: separate actor and critic [`Net`]s, a categorical head for Discrete
//! actions or a diagonal Gaussian with a state-independent log-std for Box actions; log-probs
//! and entropies as tensors for training, and seeded sampling on plain slices for acting.

use burn::module::{Module, Param};
use burn::tensor::{activation::log_softmax, Device, Int, Tensor, TensorData};
use devvfs_core::{ActionSpec, Actions, ActorCriticConfig};

use crate::error::{NetsError, Result};
use crate::mlp::Net;
use crate::rng::Rng;

const LN_2PI: f64 = 1.837_877_066_409_345_3;

/// Actor and critic. Parameter names: `actor.*` and `critic.*` (see [`Net`]), and `log_std`
/// (`[dim]`) for Gaussian policies.
#[derive(Module, Debug)]
pub struct ActorCritic {
    pub actor: Net,
    pub critic: Net,
    pub log_std: Option<Param<Tensor<1>>>,
    #[module(skip)]
    pub action: ActionSpec,
}

/// Actions of a batch, as tensors for the loss.
pub enum ActionTensor {
    /// `[batch, 1]` indices.
    Discrete(Tensor<2, Int>),
    /// `[batch, dim]`.
    Continuous(Tensor<2>),
}

/// The loss-side view of a batch under the current parameters.
pub struct Evaluated {
    pub log_prob: Tensor<1>,
    pub entropy: Tensor<1>,
    /// `[batch, value_heads]`.
    pub values: Tensor<2>,
}

/// Actions of a batch on plain memory.
/// What acting on a batch returns.
#[derive(Clone, Debug, PartialEq)]
pub struct ActOutput {
    pub actions: Actions,
    pub log_probs: Vec<f32>,
    /// `batch * value_heads` (empty when values were not asked for).
    pub values: Vec<f32>,
}

/// A tensor's values as f32, row-major (the one host read-back every crate uses).
pub fn tensor_to_vec<const D: usize>(t: Tensor<D>) -> Result<Vec<f32>> {
    t.try_into_data()
        .map_err(|e| NetsError::Backend(format!("{e:?}")))?
        .convert::<f32>()
        .try_into_vec::<f32>()
        .map_err(|e| NetsError::Backend(format!("{e:?}")))
}

use tensor_to_vec as to_vec;

impl ActorCritic {
    /// Freshly initialised (orthogonal, gains sqrt 2 / 0.01 / 1 as CleanRL) from `seed`.
    pub fn new(config: &ActorCriticConfig, seed: u64, device: &Device) -> Result<Self> {
        config.validate()?;
        let mut rng = Rng::derive(seed, 0x4e45_5453);
        let actor = Net::new(&config.actor_net(), &mut rng, device)?;
        let critic = Net::new(&config.critic_net(), &mut rng, device)?;
        let log_std = match config.action {
            ActionSpec::Gaussian { dim } => Some(Param::from_data(TensorData::new(vec![config.log_std_init as f32; dim], [dim]), device)),
            ActionSpec::Discrete { .. } => None,
        };
        Ok(ActorCritic { actor, critic, log_std, action: config.action.clone() })
    }

    pub fn obs_dim(&self) -> usize {
        self.actor.input_dim()
    }

    /// Log-probabilities of `actions`, entropies and values, differentiable.
    pub fn evaluate(&self, obs: Tensor<2>, actions: &ActionTensor) -> Result<Evaluated> {
        let out = self.actor.forward(obs.clone());
        let values = self.critic.forward(obs);
        let (log_prob, entropy) = match (&self.action, actions, &self.log_std) {
            (ActionSpec::Discrete { .. }, ActionTensor::Discrete(a), _) => {
                let logp_all = log_softmax(out, 1);
                let logp = logp_all.clone().gather(1, a.clone()).squeeze_dim::<1>(1);
                let ent = (logp_all.clone().exp() * logp_all).sum_dim(1).squeeze_dim::<1>(1).neg();
                (logp, ent)
            }
            (ActionSpec::Gaussian { dim }, ActionTensor::Continuous(a), Some(log_std)) => {
                let batch = a.dims()[0];
                let log_std = log_std.val().unsqueeze_dim::<2>(0);
                let z = (a.clone() - out) * log_std.clone().neg().exp();
                let logp = (z.square().mul_scalar(-0.5) - log_std.clone()).sum_dim(1).squeeze_dim::<1>(1).sub_scalar(0.5 * LN_2PI * *dim as f64);
                let ent = log_std.sum().add_scalar(0.5 * (1.0 + LN_2PI) * *dim as f64).expand([batch]);
                (logp, ent)
            }
            _ => return Err(NetsError::config("actions", "the action batch does not match the policy's action space")),
        };
        Ok(Evaluated { log_prob, entropy, values })
    }

    /// Actor outputs (logits or means, `[batch, param_dim]`) and critic outputs
    /// (`[batch, value_heads]`), differentiable: the training loss takes these two tensors.
    pub fn forward_heads(&self, obs: Tensor<2>) -> (Tensor<2>, Tensor<2>) {
        (self.actor.forward(obs.clone()), self.critic.forward(obs))
    }

    /// Critic outputs for a batch of `obs.len() / obs_dim` rows: `batch * value_heads`.
    pub fn values(&self, obs: &[f32], device: &Device) -> Result<Vec<f32>> {
        let x = self.input(obs, device)?;
        to_vec(self.critic.forward(x))
    }

    fn input(&self, obs: &[f32], device: &Device) -> Result<Tensor<2>> {
        let d = self.obs_dim();
        if obs.is_empty() || obs.len() % d != 0 {
            return Err(NetsError::shape("observation batch", format!("a non-zero multiple of {d}"), obs.len()));
        }
        Ok(Tensor::from_data(TensorData::new(obs.to_vec(), [obs.len() / d, d]), device))
    }

    /// Samples (or, with `deterministic`, takes the mode of) an action per row, with its
    /// log-probability under the policy; values too when `with_values`.
    pub fn act(&self, obs: &[f32], rng: &mut Rng, deterministic: bool, with_values: bool, device: &Device) -> Result<ActOutput> {
        let x = self.input(obs, device)?;
        let batch = x.dims()[0];
        let values = if with_values { to_vec(self.critic.forward(x.clone()))? } else { Vec::new() };
        let out = to_vec(self.actor.forward(x))?;
        let mut log_probs = Vec::with_capacity(batch);
        let actions = match self.action {
            ActionSpec::Discrete { n } => {
                let mut acts = Vec::with_capacity(batch);
                for row in out.chunks_exact(n) {
                    let (a, lp) = sample_categorical(row, rng, deterministic);
                    acts.push(a as u32);
                    log_probs.push(lp as f32);
                }
                Actions::Discrete(acts)
            }
            ActionSpec::Gaussian { dim } => {
                let log_std = match &self.log_std {
                    Some(p) => to_vec(p.val())?,
                    None => return Err(NetsError::Checkpoint("Gaussian policy without log_std".into())),
                };
                let mut acts = Vec::with_capacity(batch * dim);
                for row in out.chunks_exact(dim) {
                    let mut lp = 0.0f64;
                    for j in 0..dim {
                        let std = (log_std[j] as f64).exp();
                        let eps = if deterministic { 0.0 } else { rng.normal() };
                        let a = (row[j] as f64 + std * eps) as f32;
                        let z = (a as f64 - row[j] as f64) / std;
                        lp += -0.5 * z * z - log_std[j] as f64 - 0.5 * LN_2PI;
                        acts.push(a);
                    }
                    log_probs.push(lp as f32);
                }
                Actions::Continuous(acts)
            }
        };
        Ok(ActOutput { actions, log_probs, values })
    }
}

/// Log-probability of `action` and entropy of a categorical over `logits`, in f64. With
/// [`categorical_backward`], [`gaussian_logp`] and friends, this is the loss side of the action
/// distributions on plain memory: PPO's update computes its loss and the loss's gradient with
/// respect to the network outputs row by row with these, instead of as tensor operations
/// (what [`ActorCritic::evaluate`] builds), which at these sizes cost mostly per-operation
/// overhead.
pub fn categorical_logp_entropy(logits: &[f32], action: usize) -> (f64, f64) {
    let max = logits.iter().cloned().fold(f32::NEG_INFINITY, f32::max) as f64;
    let sum: f64 = logits.iter().map(|&l| (l as f64 - max).exp()).sum();
    let lse = max + sum.ln();
    let ent = -logits.iter().map(|&l| { let lp = l as f64 - lse; lp.exp() * lp }).sum::<f64>();
    (logits[action] as f64 - lse, ent)
}

/// Adds `dl * d log p(a)/d logits + de * d H/d logits` to `g_out` for a categorical over
/// `logits` (d log p(a)/d l_j = [j = a] - p_j; d H/d l_j = -p_j (log p_j + H)).
pub fn categorical_backward(logits: &[f32], action: usize, dl: f64, de: f64, g_out: &mut [f32]) {
    let max = logits.iter().cloned().fold(f32::NEG_INFINITY, f32::max) as f64;
    let sum: f64 = logits.iter().map(|&l| (l as f64 - max).exp()).sum();
    let lse = max + sum.ln();
    let ent = -logits.iter().map(|&l| { let lp = l as f64 - lse; lp.exp() * lp }).sum::<f64>();
    for (j, (&l, g)) in logits.iter().zip(g_out.iter_mut()).enumerate() {
        let lp = l as f64 - lse;
        let p = lp.exp();
        let dlogp = if j == action { 1.0 - p } else { -p };
        *g += (dl * dlogp - de * p * (lp + ent)) as f32;
    }
}

/// Log-probability of one sample under a diagonal Gaussian (`mean`, `log_std`), with the
/// standardised residuals `z` written out (for [`gaussian_backward`]).
pub fn gaussian_logp(mean: &[f32], log_std: &[f32], action: &[f32], z: &mut [f64]) -> f64 {
    let mut lp = -0.5 * LN_2PI * mean.len() as f64;
    for j in 0..mean.len() {
        let zj = (action[j] as f64 - mean[j] as f64) * (-(log_std[j] as f64)).exp();
        z[j] = zj;
        lp += -0.5 * zj * zj - log_std[j] as f64;
    }
    lp
}

/// Entropy of a diagonal Gaussian (the same for every sample; d H / d log_std_j = 1).
pub fn gaussian_entropy(log_std: &[f32]) -> f64 {
    log_std.iter().map(|&s| s as f64).sum::<f64>() + 0.5 * (1.0 + LN_2PI) * log_std.len() as f64
}

/// Adds `dl * d log p(a)/d mean` to `g_mean` and `dl * d log p(a)/d log_std` to `g_log_std`
/// (d/d mean_j = z_j / std_j, d/d log_std_j = z_j² - 1).
pub fn gaussian_backward(log_std: &[f32], z: &[f64], dl: f64, g_mean: &mut [f32], g_log_std: &mut [f64]) {
    for j in 0..z.len() {
        g_mean[j] += (dl * z[j] * (-(log_std[j] as f64)).exp()) as f32;
        g_log_std[j] += dl * (z[j] * z[j] - 1.0);
    }
}

/// Draws from softmax(logits) by inverse CDF (argmax when deterministic); returns the index
/// and its log-probability.
pub fn sample_categorical(logits: &[f32], rng: &mut Rng, deterministic: bool) -> (usize, f64) {
    let max = logits.iter().cloned().fold(f32::NEG_INFINITY, f32::max) as f64;
    let sum: f64 = logits.iter().map(|&l| (l as f64 - max).exp()).sum();
    let lse = max + sum.ln();
    let idx = if deterministic {
        let mut best = 0;
        for (i, &l) in logits.iter().enumerate() {
            if l > logits[best] {
                best = i;
            }
        }
        best
    } else {
        let u = rng.uniform() * sum;
        let mut acc = 0.0;
        let mut pick = logits.len() - 1;
        for (i, &l) in logits.iter().enumerate() {
            acc += (l as f64 - max).exp();
            if u < acc {
                pick = i;
                break;
            }
        }
        pick
    };
    (idx, logits[idx] as f64 - lse)
}

#[cfg(test)]
mod tests {
    use super::*;
    use devvfs_core::{Activation, GoalConfig};

    fn check_logp(config: ActorCriticConfig) {
        let device = Device::flex();
        let ac = ActorCritic::new(&config, 5, &device).unwrap();
        let obs: Vec<f32> = (0..4 * config.obs_dim).map(|i| (i as f32 * 0.37).sin()).collect();
        let mut rng = Rng::new(1);
        let out = ac.act(&obs, &mut rng, false, true, &device).unwrap();
        assert_eq!(out.values.len(), 4);
        let x = Tensor::from_data(TensorData::new(obs.clone(), [4, config.obs_dim]), &device);
        let at = match &out.actions {
            Actions::Discrete(a) => ActionTensor::Discrete(Tensor::from_data(TensorData::new(a.iter().map(|&v| v as i64).collect::<Vec<_>>(), [4, 1]), &device)),
            Actions::Continuous(a) => ActionTensor::Continuous(Tensor::from_data(TensorData::new(a.clone(), [4, a.len() / 4]), &device)),
        };
        let ev = ac.evaluate(x, &at).unwrap();
        let lp = to_vec(ev.log_prob).unwrap();
        for i in 0..4 {
            assert!((lp[i] - out.log_probs[i]).abs() < 1e-5, "{} vs {}", lp[i], out.log_probs[i]);
        }
        let ent = to_vec(ev.entropy).unwrap();
        match config.action {
            ActionSpec::Discrete { n } => assert!(ent.iter().all(|&e| e > 0.0 && e <= (n as f32).ln() + 1e-5)),
            ActionSpec::Gaussian { dim } => assert!((ent[0] as f64 - 0.5 * (1.0 + LN_2PI) * dim as f64).abs() < 1e-5),
        }
    }

    #[test]
    fn tensor_and_sampled_log_probs_agree() {
        check_logp(ActorCriticConfig::mlp(4, &[16, 16], Activation::Tanh, ActionSpec::Discrete { n: 3 }));
        check_logp(ActorCriticConfig::mlp(3, &[8], Activation::Relu, ActionSpec::Gaussian { dim: 2 }));
        let mut goal = ActorCriticConfig::mlp(7, &[16], Activation::Tanh, ActionSpec::Gaussian { dim: 2 });
        goal.goal = Some(GoalConfig { dim: 3, hidden: vec![4] });
        check_logp(goal);
    }

    #[test]
    fn sampling_is_seeded_and_matches_probabilities() {
        let logits = [0.0f32, 1.0, -1.0];
        let mut rng = Rng::new(9);
        let mut counts = [0usize; 3];
        for _ in 0..30_000 {
            counts[sample_categorical(&logits, &mut rng, false).0] += 1;
        }
        let z: f64 = logits.iter().map(|&l| (l as f64).exp()).sum();
        for i in 0..3 {
            let p = (logits[i] as f64).exp() / z;
            assert!((counts[i] as f64 / 30_000.0 - p).abs() < 0.01);
        }
        let a: Vec<usize> = { let mut r = Rng::new(4); (0..10).map(|_| sample_categorical(&logits, &mut r, false).0).collect() };
        let b: Vec<usize> = { let mut r = Rng::new(4); (0..10).map(|_| sample_categorical(&logits, &mut r, false).0).collect() };
        assert_eq!(a, b);
        assert_eq!(sample_categorical(&logits, &mut rng, true).0, 1);
    }

    #[test]
    fn bad_input_is_an_error() {
        let device = Device::flex();
        let ac = ActorCritic::new(&ActorCriticConfig::mlp(4, &[8], Activation::Tanh, ActionSpec::Discrete { n: 2 }), 0, &device).unwrap();
        assert!(ac.act(&[0.0; 5], &mut Rng::new(0), false, false, &device).is_err());
        assert!(ActorCritic::new(&ActorCriticConfig::mlp(4, &[0], Activation::Tanh, ActionSpec::Discrete { n: 2 }), 0, &device).is_err());
    }
}
