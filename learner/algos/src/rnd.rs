//! Random Network Distillation (thesis appendix A; Burda et al. 2018): a fixed random target
//! net and a trained predictor over normalised observations; the intrinsic reward is the
//! prediction error, scaled by a running std of non-episodic intrinsic returns that
//! remembers the last [`RndConfig::return_norm_memory`] rollouts.
//!
//! RND is a part of [`crate::Ppo`], switched on by [`crate::PpoConfig::rnd`]: the critic
//! gets a second (intrinsic) value head, the collector (in-process or in an actor) fills the
//! rollout's [`IntrinsicStream`] (`Rollout::intrinsic`), and [`crate::Ppo::update`] computes the intrinsic rewards,
//! the two GAEs, the combined advantage `extrinsic_coef * A_ext + intrinsic_coef * A_int`,
//! and, as a step of its own after the PPO epochs, trains the predictor on
//! `predictor_update_fraction` of each of their minibatches (as CleanRL's `ppo_rnd_envpool.py`
//! does within its PPO loop).

use burn::module::Module;
use burn::tensor::{Device, Tensor, TensorData};
use devvfs_nets::checkpoint::export_params;
use devvfs_nets::optim::clip_global_norm;
use devvfs_nets::{burn, param_grads, param_infos, param_values, set_param_values, Activation, Adam, AdamConfig, Checkpoint, Net, NetConfig, ParamInfo, Rng, RunningMeanStd};
use serde::{Deserialize, Serialize};

use crate::error::{LearnerError, Result};

/// RND hyperparameters, named as in the thesis's Tables C.5, D.5 and E.5; the default is
/// Table C.5 (LunarLander).
///
/// The thesis gives one "hidden size" per network; we read it as two hidden layers of that
/// width (as the RND paper's and CleanRL's MLPs). It does not give the intrinsic discount,
/// the observation clip or the activation: those follow Burda et al. (0.99, 5, ReLU).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RndConfig {
    /// "RND embedding dimension": the target's and predictor's output width k.
    pub embedding_dim: usize,
    /// "RND target hidden size": hidden layers of the fixed target network.
    pub target_hidden: Vec<usize>,
    /// "RND predictor hidden size": hidden layers of the trained predictor.
    pub predictor_hidden: Vec<usize>,
    pub activation: Activation,
    /// "RND learning rate" (Adam) of the predictor.
    pub learning_rate: f64,
    /// "Predictor update fraction": share of each PPO minibatch the predictor trains on.
    pub predictor_update_fraction: f64,
    /// "Intrinsic coefficient": weight of the intrinsic advantage.
    pub intrinsic_coef: f64,
    /// "Extrinsic coefficient": weight of the extrinsic advantage.
    pub extrinsic_coef: f64,
    /// Discount of the non-episodic intrinsic return (Burda et al.: 0.99).
    pub intrinsic_gamma: f64,
    /// Normalised observations are clipped to [-obs_clip, obs_clip] (Burda et al.: 5).
    pub obs_clip: f64,
    /// How many recent rollouts the running std of intrinsic returns remembers: before a
    /// rollout's returns are merged, the statistics' count is capped at this many rollouts'
    /// worth, so older rollouts fade geometrically (weight `m / (m + 1)` per rollout).
    /// Burda et al. say only "a running estimate"; CleanRL keeps all history (0 here). All
    /// history lets the untrained predictor's errors of the first updates (1000x the later
    /// ones on MountainCar) set the scale for good and shrink every later bonus to nothing;
    /// see docs/DECISIONS.md "RND intrinsic reward scale".
    pub return_norm_memory: f64,
}

impl Default for RndConfig {
    fn default() -> Self {
        RndConfig::lunar_lander()
    }
}

impl RndConfig {
    /// Table C.5: LunarLander (embedding 256, target 256, predictor 32, lr 1e-4, fraction
    /// 0.25, intrinsic 1, extrinsic 1).
    pub fn lunar_lander() -> Self {
        RndConfig {
            embedding_dim: 256,
            target_hidden: vec![256, 256],
            predictor_hidden: vec![32, 32],
            activation: Activation::Relu,
            learning_rate: 1e-4,
            predictor_update_fraction: 0.25,
            intrinsic_coef: 1.0,
            extrinsic_coef: 1.0,
            intrinsic_gamma: 0.99,
            obs_clip: 5.0,
            return_norm_memory: 10.0,
        }
    }
    /// Table D.5: BipedalWalker (embedding, target and predictor 256; intrinsic 10).
    pub fn bipedal_walker() -> Self {
        RndConfig { predictor_hidden: vec![256, 256], intrinsic_coef: 10.0, ..Self::lunar_lander() }
    }
    /// Table E.5: Humanoid (embedding 256, target and predictor 128; intrinsic 10).
    pub fn humanoid() -> Self {
        RndConfig { target_hidden: vec![128, 128], predictor_hidden: vec![128, 128], intrinsic_coef: 10.0, ..Self::lunar_lander() }
    }

    /// Checks every field; the error names the field (as `rnd.<name>`) and its allowed range.
    pub fn validate(&self) -> Result<()> {
        fn bad(field: &'static str, value: impl std::fmt::Display, allowed: &'static str) -> LearnerError {
            LearnerError::Config { field, value: value.to_string(), allowed }
        }
        if self.embedding_dim == 0 || self.embedding_dim > 1 << 16 {
            return Err(bad("rnd.embedding_dim", self.embedding_dim, "1..=65536"));
        }
        if self.target_hidden.iter().any(|&h| h == 0 || h > 1 << 16) {
            return Err(bad("rnd.target_hidden", format!("{:?}", self.target_hidden), "sizes in 1..=65536"));
        }
        if self.predictor_hidden.iter().any(|&h| h == 0 || h > 1 << 16) {
            return Err(bad("rnd.predictor_hidden", format!("{:?}", self.predictor_hidden), "sizes in 1..=65536"));
        }
        if !(self.learning_rate.is_finite() && self.learning_rate > 0.0 && self.learning_rate <= 1.0) {
            return Err(bad("rnd.learning_rate", self.learning_rate, "0 < value <= 1"));
        }
        if !(self.predictor_update_fraction > 0.0 && self.predictor_update_fraction <= 1.0) {
            return Err(bad("rnd.predictor_update_fraction", self.predictor_update_fraction, "0 < value <= 1"));
        }
        if !(self.intrinsic_coef.is_finite() && self.intrinsic_coef >= 0.0) {
            return Err(bad("rnd.intrinsic_coef", self.intrinsic_coef, "a finite number >= 0"));
        }
        if !(self.extrinsic_coef.is_finite() && self.extrinsic_coef >= 0.0) {
            return Err(bad("rnd.extrinsic_coef", self.extrinsic_coef, "a finite number >= 0"));
        }
        if self.intrinsic_coef == 0.0 && self.extrinsic_coef == 0.0 {
            return Err(bad("rnd.intrinsic_coef", 0, "> 0 when rnd.extrinsic_coef is 0 (some advantage must remain)"));
        }
        if !(self.intrinsic_gamma > 0.0 && self.intrinsic_gamma < 1.0) {
            return Err(bad("rnd.intrinsic_gamma", self.intrinsic_gamma, "0 < value < 1 (the intrinsic return never ends)"));
        }
        if !(self.obs_clip.is_finite() && self.obs_clip > 0.0) {
            return Err(bad("rnd.obs_clip", self.obs_clip, "a finite number > 0"));
        }
        if !(self.return_norm_memory.is_finite() && self.return_norm_memory >= 0.0) {
            return Err(bad("rnd.return_norm_memory", self.return_norm_memory, "a finite number >= 0 (0: all history)"));
        }
        Ok(())
    }
}

/// Counters and the running intrinsic returns, saved in checkpoints (meta.json `rnd`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RndState {
    pub seed: u64,
    pub grad_steps: u64,
    pub skipped_steps: u64,
    pub adam_step: u64,
    /// Per environment, the discounted intrinsic return so far (never reset).
    pub int_returns: Vec<f64>,
}

/// Intrinsic rewards of one rollout.
#[derive(Clone, Debug, PartialEq)]
pub struct IntrinsicRewards {
    /// Prediction error over the running std of intrinsic returns, `T * N`.
    pub rewards: Vec<f32>,
    /// Raw prediction errors ||f_hat(s') - f(s')||^2, `T * N`.
    pub errors: Vec<f32>,
    /// The normalised next observations (what the predictor trains on), `T * N * obs_dim`.
    pub normalized_obs: Vec<f32>,
}

/// The RND networks and normalisers.
pub struct Rnd {
    pub config: RndConfig,
    obs_dim: usize,
    infer: Device,
    device: Device,
    target: Net,
    target_infos: Vec<ParamInfo>,
    target_params: Vec<Vec<f32>>,
    predictor: Net,
    infos: Vec<ParamInfo>,
    params: Vec<Vec<f32>>,
    adam: Adam,
    /// Running statistics of the raw observations; `clip` is `obs_clip`.
    pub obs_norm: RunningMeanStd,
    /// Running statistics of the discounted intrinsic return (one column).
    pub return_norm: RunningMeanStd,
    state: RndState,
}

/// Checkpoint tensor prefixes under the owner's (`rnd.` in a PPO checkpoint).
const TARGET: &str = "target.";
const PREDICTOR: &str = "predictor.";
const OPTIM: &str = "optim.";
const OBS_NORM: &str = "obs_norm.";
const RETURN_NORM: &str = "return_norm.";

fn to_vec<const D: usize>(t: Tensor<D>) -> Result<Vec<f32>> {
    Ok(devvfs_nets::tensor_to_vec(t)?)
}

fn prefixed(prefix: &str, infos: &[ParamInfo]) -> Vec<ParamInfo> {
    infos.iter().map(|i| ParamInfo { name: format!("{prefix}{}", i.name), shape: i.shape.clone() }).collect()
}

impl Rnd {
    /// Fresh networks over `obs_dim`-wide observations, drawn from `seed` (target first).
    pub fn new(config: RndConfig, obs_dim: usize, seed: u64) -> Result<Self> {
        config.validate()?;
        if obs_dim == 0 {
            return Err(LearnerError::Config { field: "observation_space", value: "0 columns".into(), allowed: "at least one observation column for RND" });
        }
        let infer = devvfs_nets::inference_device();
        let device = devvfs_nets::training_device();
        let mut rng = Rng::derive(seed, 0x0052_4e44);
        let tc = NetConfig::mlp(obs_dim, &config.target_hidden, config.activation, config.embedding_dim, 1.0);
        let pc = NetConfig::mlp(obs_dim, &config.predictor_hidden, config.activation, config.embedding_dim, 1.0);
        let target = Net::new(&tc, &mut rng, &infer)?;
        let predictor = Net::new(&pc, &mut rng, &device)?;
        let (target_infos, target_params) = param_values(&target)?;
        let (infos, params) = param_values(&predictor)?;
        let adam = Adam::new(AdamConfig::default(), &infos.iter().map(|i| i.numel()).collect::<Vec<_>>());
        let mut obs_norm = RunningMeanStd::new(obs_dim);
        obs_norm.clip = config.obs_clip;
        let state = RndState { seed, grad_steps: 0, skipped_steps: 0, adam_step: 0, int_returns: Vec::new() };
        Ok(Rnd { config, obs_dim, infer, device, target, target_infos, target_params, predictor, infos, params, adam, obs_norm, return_norm: RunningMeanStd::new(1), state })
    }

    pub fn obs_dim(&self) -> usize {
        self.obs_dim
    }
    pub fn state(&self) -> RndState {
        RndState { adam_step: self.adam.t, ..self.state.clone() }
    }
    /// Predictor parameters (burn layout, visiting order).
    pub fn predictor_params(&self) -> &[Vec<f32>] {
        &self.params
    }
    /// Target parameters (fixed after initialisation).
    pub fn target_params(&self) -> &[Vec<f32>] {
        &self.target_params
    }

    fn check_rows(&self, what: &str, rows: &[f32]) -> Result<usize> {
        let d = self.obs_dim;
        if rows.is_empty() || !rows.len().is_multiple_of(d) {
            return Err(LearnerError::Rollout(format!("{what}: {} values is not a non-zero multiple of the observation width {d}", rows.len())));
        }
        if rows.iter().any(|x| !x.is_finite()) {
            return Err(LearnerError::Rollout(format!("{what}: a NaN or infinite observation")));
        }
        Ok(rows.len() / d)
    }

    /// Merges raw observations into the observation statistics.
    pub fn update_obs_norm(&mut self, raw: &[f32]) -> Result<()> {
        self.check_rows("RND observations", raw)?;
        self.obs_norm.update(raw)?;
        Ok(())
    }

    /// clip((x - mean) / sqrt(var + eps), ±obs_clip) under the current statistics.
    pub fn normalize(&self, raw: &[f32]) -> Result<Vec<f32>> {
        self.check_rows("RND observations", raw)?;
        let mut x = raw.to_vec();
        self.obs_norm.normalize(&mut x);
        Ok(x)
    }

    fn embed(&self, net: &Net, normalized: &[f32], device: &Device) -> Result<Tensor<2>> {
        let b = normalized.len() / self.obs_dim;
        Ok(net.forward(Tensor::from_data(TensorData::new(normalized.to_vec(), [b, self.obs_dim]), device)))
    }

    /// ||f_hat(x) - f(x)||^2 per row of already-normalised observations.
    pub fn prediction_errors(&self, normalized: &[f32]) -> Result<Vec<f32>> {
        self.check_rows("RND observations", normalized)?;
        let t = self.embed(&self.target, normalized, &self.infer)?;
        let p = self.embed(&self.predictor.valid(), normalized, &self.infer)?;
        to_vec((p - t).square().sum_dim(1).squeeze_dim::<1>(1))
    }

    /// Prediction errors of raw observations under the current statistics (no update).
    pub fn errors_of_raw(&self, raw: &[f32]) -> Result<Vec<f32>> {
        self.prediction_errors(&self.normalize(raw)?)
    }

    /// The intrinsic rewards of a time-major batch of next observations from `num_envs`
    /// environments: merges them into the observation statistics, takes the prediction
    /// errors, runs each environment's discounted intrinsic return on (never reset), merges
    /// those returns into their statistics (forgetting beyond `return_norm_memory`
    /// rollouts) and divides the errors by their std.
    ///
    /// The observations are merged before they are normalised, so the first rollout (of the
    /// untrained, near-uniform policy) is normalised by its own statistics: it plays the part
    /// of CleanRL's `num_iterations_obs_norm_init` random-policy steps, and no reward is ever
    /// computed under the empty statistics (mean 0, variance 1).
    pub fn intrinsic_rewards(&mut self, next_obs: &[f32], num_envs: usize) -> Result<IntrinsicRewards> {
        let rows = self.check_rows("RND next observations", next_obs)?;
        if num_envs == 0 || !rows.is_multiple_of(num_envs) {
            return Err(LearnerError::Rollout(format!("{rows} RND observations do not split into {num_envs} environments")));
        }
        if self.state.int_returns.len() != num_envs {
            if !self.state.int_returns.is_empty() {
                tracing::warn!(was = self.state.int_returns.len(), now = num_envs, "RND: the number of environments changed; intrinsic returns restart");
            }
            self.state.int_returns = vec![0.0; num_envs];
        }
        self.obs_norm.update(next_obs)?;
        let mut normalized_obs = next_obs.to_vec();
        self.obs_norm.normalize(&mut normalized_obs);
        let errors = self.prediction_errors(&normalized_obs)?;
        let mut returns = Vec::with_capacity(rows);
        for (k, &e) in errors.iter().enumerate() {
            let i = k % num_envs;
            self.state.int_returns[i] = self.state.int_returns[i] * self.config.intrinsic_gamma + e as f64;
            returns.push(self.state.int_returns[i] as f32);
        }
        if self.config.return_norm_memory > 0.0 {
            self.return_norm.count = self.return_norm.count.min(self.config.return_norm_memory * rows as f64);
        }
        self.return_norm.update(&returns)?;
        let std = (self.return_norm.var[0] + self.return_norm.eps).sqrt();
        let rewards = errors.iter().map(|&e| (e as f64 / std) as f32).collect();
        Ok(IntrinsicRewards { rewards, errors, normalized_obs })
    }

    /// One Adam step of the predictor on rows of normalised observations, the loss being the
    /// mean over rows and embedding columns of (f_hat - f)^2, gradients clipped to
    /// `max_grad_norm`. Returns the loss, or `None` when the step was skipped for a
    /// non-finite loss or gradient.
    pub fn train_step(&mut self, normalized: &[f32], max_grad_norm: f64) -> Result<Option<f64>> {
        self.check_rows("RND training batch", normalized)?;
        let target = to_vec(self.embed(&self.target, normalized, &self.infer)?)?;
        let b = normalized.len() / self.obs_dim;
        let k = self.config.embedding_dim;
        let target = Tensor::<2>::from_data(TensorData::new(target, [b, k]), &self.device);
        let pred = self.embed(&self.predictor, normalized, &self.device)?;
        let loss = (pred - target).square().mean();
        let loss_v = to_vec(loss.clone().detach())?[0] as f64;
        let grads = loss.backward();
        let g = param_grads(&self.predictor, &grads)?;
        let mut g: Vec<Vec<f32>> = g.into_iter().zip(&self.infos).map(|(g, i)| g.unwrap_or_else(|| vec![0.0; i.numel()])).collect();
        let norm = clip_global_norm(&mut g, max_grad_norm);
        if !loss_v.is_finite() || !norm.is_finite() {
            self.state.skipped_steps += 1;
            tracing::warn!(loss = loss_v, grad_norm = norm, "skipping an RND predictor step with a non-finite loss or gradient");
            return Ok(None);
        }
        let lrs = vec![self.config.learning_rate; self.params.len()];
        self.adam.step(&mut self.params, &g, &lrs)?;
        self.predictor = set_param_values(self.predictor.clone(), &self.params, &self.device)?;
        self.state.grad_steps += 1;
        Ok(Some(loss_v))
    }

    /// Adds target, predictor, the predictor's Adam moments and both normalisers as tensors
    /// named `{prefix}target.*`, `{prefix}predictor.*`, `{prefix}optim.{m,v}.predictor.*`,
    /// `{prefix}obs_norm.*`, `{prefix}return_norm.*`; the rest is [`Rnd::state`].
    pub fn add_to_checkpoint(&self, ck: &mut Checkpoint, prefix: &str) {
        ck.tensors.extend(export_params("", &prefixed(&format!("{prefix}{TARGET}"), &self.target_infos), &self.target_params));
        let pred = prefixed(&format!("{prefix}{PREDICTOR}"), &self.infos);
        ck.tensors.extend(export_params("", &pred, &self.params));
        ck.add_adam(&format!("{prefix}{OPTIM}"), &prefixed(PREDICTOR, &self.infos), &self.adam);
        ck.add_normalizer(&format!("{prefix}{OBS_NORM}"), &self.obs_norm);
        ck.add_normalizer(&format!("{prefix}{RETURN_NORM}"), &self.return_norm);
    }

    /// An RND continuing exactly from what [`Rnd::add_to_checkpoint`] wrote and `state`.
    pub fn from_checkpoint(config: RndConfig, obs_dim: usize, ck: &Checkpoint, prefix: &str, state: &RndState) -> Result<Self> {
        let mut rnd = Rnd::new(config, obs_dim, state.seed)?;
        let ti = param_infos(&rnd.target);
        rnd.target_params = ck.import_params("", &prefixed(&format!("{prefix}{TARGET}"), &ti))?;
        let pi = param_infos(&rnd.predictor);
        rnd.params = ck.import_params("", &prefixed(&format!("{prefix}{PREDICTOR}"), &pi))?;
        ck.load_adam(&format!("{prefix}{OPTIM}"), &prefixed(PREDICTOR, &pi), &mut rnd.adam)?;
        rnd.adam.t = state.adam_step;
        ck.load_normalizer(&format!("{prefix}{OBS_NORM}"), &mut rnd.obs_norm)?;
        ck.load_normalizer(&format!("{prefix}{RETURN_NORM}"), &mut rnd.return_norm)?;
        rnd.state = state.clone();
        rnd.target = set_param_values(rnd.target, &rnd.target_params, &rnd.infer)?;
        rnd.predictor = set_param_values(rnd.predictor, &rnd.params, &rnd.device)?;
        Ok(rnd)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use devvfs_sampling::IntrinsicStream;

    #[test]
    fn presets_are_valid_and_bad_values_name_their_field() {
        for c in [RndConfig::lunar_lander(), RndConfig::bipedal_walker(), RndConfig::humanoid()] {
            c.validate().unwrap();
        }
        let e = RndConfig { predictor_update_fraction: 1.5, ..Default::default() }.validate().unwrap_err().to_string();
        assert!(e.contains("`rnd.predictor_update_fraction`") && e.contains("0 < value <= 1"), "{e}");
        let e = RndConfig { intrinsic_gamma: 1.0, ..Default::default() }.validate().unwrap_err().to_string();
        assert!(e.contains("rnd.intrinsic_gamma"), "{e}");
        let e = RndConfig { return_norm_memory: -1.0, ..Default::default() }.validate().unwrap_err().to_string();
        assert!(e.contains("rnd.return_norm_memory"), "{e}");
        let c: RndConfig = serde_json::from_str(r#"{"intrinsic_coef": 5}"#).unwrap();
        assert_eq!((c.intrinsic_coef, c.embedding_dim), (5.0, 256));
        assert!(serde_json::from_str::<RndConfig>(r#"{"intrinsic_coeff": 5}"#).is_err());
    }

    #[test]
    fn intrinsic_gae_runs_through_episode_ends() {
        let s = IntrinsicStream { values: vec![0.5, 0.25], last_values: vec![2.0], next_obs: vec![0.0; 2] };
        let (g, l) = (0.9, 0.8);
        let (adv, ret) = s.gae(&[1.0, 3.0], 1, 2, g, l);
        let d1 = 3.0 + g * 2.0 - 0.25;
        let d0 = 1.0 + g * 0.25 - 0.5;
        assert!((adv[1] as f64 - d1).abs() < 1e-5);
        assert!((adv[0] as f64 - (d0 + g * l * d1)).abs() < 1e-5);
        assert!((ret[0] - (adv[0] + 0.5)).abs() < 1e-6);
    }

    #[test]
    fn bad_observations_are_errors() {
        let mut rnd = Rnd::new(RndConfig { target_hidden: vec![8], predictor_hidden: vec![8], embedding_dim: 4, ..Default::default() }, 3, 0).unwrap();
        assert!(rnd.intrinsic_rewards(&[0.0; 5], 1).is_err());
        assert!(rnd.intrinsic_rewards(&[0.0; 6], 4).is_err());
        assert!(rnd.intrinsic_rewards(&[f32::NAN, 0.0, 0.0], 1).is_err());
        let r = rnd.intrinsic_rewards(&[0.1, 0.2, 0.3, 0.4, 0.5, 0.6], 2).unwrap();
        assert_eq!(r.rewards.len(), 2);
        assert!(r.rewards.iter().all(|x| x.is_finite() && *x >= 0.0));
    }
}
