//! PPO (thesis section 2.1.2; CleanRL's `ppo.py` / `ppo_continuous_action.py`): clipped
//! surrogate, optionally clipped value loss, entropy bonus, separate actor and critic
//! learning rates, global gradient-norm clipping, epochs x shuffled minibatches. One
//! implementation for every runtime: `Ppo::update(&Rollout)` never knows who collected it.

use burn::module::Module;
use burn::tensor::{Device, Tensor, TensorData};
use devvfs_nets::checkpoint::export_params;
use devvfs_nets::optim::clip_global_norm;
use devvfs_nets::policy::{categorical_backward, categorical_logp_entropy, gaussian_backward, gaussian_entropy, gaussian_logp};
use devvfs_nets::{
    burn, param_grads, param_infos, param_values, set_param_values, ActionSpec, Actions, ActorCritic, ActorCriticConfig,
    Adam, AdamConfig, Checkpoint, ParamInfo, Rng, };
use devvfs_core::Space;
use serde::{Deserialize, Serialize};

use crate::config::PpoConfig;
use crate::error::{LearnerError, Result};
use crate::rnd::{Rnd, RndState};
use devvfs_sampling::IntrinsicStream;
use devvfs_core::Rollout;

/// Statistics of one `update`: means over the gradient steps it took, with r the probability
/// ratio pi(a|s) / pi_old(a|s). [`crate::metrics`] names them for metrics files.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct UpdateStats {
    /// The clipped surrogate loss L^CLIP = -mean(min(r A, clip(r, 1 - eps, 1 + eps) A)).
    pub policy_loss: f64,
    /// 0.5 mean((V - R)^2) (clipped by `clip_value_loss`), summed over the value heads.
    pub value_loss: f64,
    /// Mean entropy of the policy on the minibatch.
    pub entropy: f64,
    /// mean((r - 1) - log r): the unbiased low-variance KL(pi_old || pi) estimator
    /// (CleanRL's `approx_kl`); what `target_kl` compares against.
    pub approx_kl: f64,
    /// mean(-log r): the older, naive estimator (CleanRL's `old_approx_kl`).
    #[serde(default)]
    pub old_approx_kl: f64,
    /// Fraction of samples with |r - 1| > clip_epsilon.
    pub clip_fraction: f64,
    /// 1 - Var(R - V_old) / Var(R) of the rollout (extrinsic head); NaN when Var(R) = 0.
    pub explained_variance: f64,
    /// Global gradient norm before clipping.
    pub grad_norm: f64,
    pub grad_steps: u64,
    /// Gradient steps skipped in this update for a non-finite loss or gradient.
    pub skipped_steps: u64,
    /// Epochs run (fewer than `ppo_epochs` when `target_kl` stopped the update).
    pub epochs_run: usize,
    /// The actor's learning rate in this update (after annealing).
    #[serde(default)]
    pub actor_learning_rate: f64,
    /// The critic's learning rate in this update (after annealing).
    #[serde(default)]
    pub critic_learning_rate: f64,
    /// RND only: mean normalised intrinsic reward of the rollout.
    #[serde(default)]
    pub intrinsic_reward: f64,
    /// RND only: mean raw prediction error ||f_hat(s') - f(s')||^2 of the rollout.
    #[serde(default)]
    pub prediction_error: f64,
    /// RND only: mean predictor loss over its steps in this update.
    #[serde(default)]
    pub predictor_loss: f64,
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
    pub observation_space: Space,
    pub action_space: Space,
    pub net: ActorCriticConfig,
    pub ppo: PpoConfig,
    pub adam: AdamConfig,
    pub state: PpoState,
    /// Whatever the runner keeps (normalisation settings, counters, environment states).
    #[serde(default)]
    pub runner: serde_json::Value,
    /// RND counters and running intrinsic returns (when `ppo.rnd` is set; its networks and
    /// normalisers are the `rnd.*` tensors).
    #[serde(default)]
    pub rnd: Option<RndState>,
}

pub struct Ppo {
    pub config: PpoConfig,
    net_config: ActorCriticConfig,
    observation_space: Space,
    action_space: Space,
    device: Device,
    model: ActorCritic,
    infos: Vec<ParamInfo>,
    params: Vec<Vec<f32>>,
    /// 0 for actor parameters (and log_std), 1 for critic parameters.
    group: Vec<usize>,
    adam: Adam,
    rng: Rng,
    state: PpoState,
    /// Random Network Distillation, when `config.rnd` is set.
    rnd: Option<Rnd>,
    /// Position of `log_std` among the parameters (Gaussian policies).
    log_std_index: Option<usize>,
}

/// Builds the actor-critic shape for a pair of spaces.
pub fn net_config(config: &PpoConfig, observation_space: &Space, action_space: &Space) -> Result<ActorCriticConfig> {
    let action = match action_space {
        Space::Discrete { n } => ActionSpec::Discrete { n: *n as usize },
        Space::Box { low, .. } => ActionSpec::Gaussian { dim: low.len() },
    };
    let net = ActorCriticConfig {
        obs_dim: observation_space.flat_dim(),
        goal: config.network.goal.clone(),
        actor_hidden: config.network.hidden.clone(),
        critic_hidden: config.network.critic_hidden.clone().unwrap_or_else(|| config.network.hidden.clone()),
        activation: config.network.activation,
        action,
        log_std_init: config.network.log_std_init,
        // RND adds the intrinsic value head.
        value_heads: if config.rnd.is_some() { 2 } else { 1 },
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

fn to_f32<const D: usize>(t: Tensor<D>) -> Result<Vec<f32>> {
    let d = t.try_into_data().map_err(|e| LearnerError::Checkpoint(format!("tensor read: {e:?}")))?;
    d.convert::<f32>().try_into_vec::<f32>().map_err(|e| LearnerError::Checkpoint(format!("tensor read: {e:?}")))
}

/// A minibatch's actions: indices or `batch * dim` values.
enum MbActions {
    Discrete(Vec<usize>),
    Continuous(Vec<f32>),
}

/// One minibatch's loss, its parts, diagnostics, and the loss's gradient with respect to the
/// actor outputs (`[batch, param_dim]`), critic outputs (`[batch, value_heads]`) and log_std.
struct MbLoss {
    loss: f64,
    policy_loss: f64,
    value_loss: f64,
    entropy: f64,
    approx_kl: f64,
    old_approx_kl: f64,
    clip_fraction: f64,
    g_out: Vec<f32>,
    g_values: Vec<f32>,
    g_log_std: Option<Vec<f32>>,
}

/// The PPO loss of a minibatch (clipped surrogate, optionally clipped value loss per head
/// summed, entropy bonus) from the networks' outputs, in f64, with its gradient with respect to
/// those outputs. Tie-breaking follows the tensor formulation (burn's `min_pair`, `max_pair`,
/// `clamp`): the clipped surrogate is taken only where strictly smaller, the clipped value
/// error only where strictly larger, and a clamp passes gradient on its closed interval.
#[allow(clippy::too_many_arguments)]
fn minibatch_loss(c: &PpoConfig, action: &ActionSpec, out: &[f32], values: &[f32], log_std: Option<&[f32]>, actions: &MbActions, old_lp: &[f32], adv: &[f32], rets: &[Vec<f32>], old_values: &[Vec<f32>]) -> Result<MbLoss> {
    let b = old_lp.len();
    let bf = b as f64;
    let heads = rets.len();
    if heads == 0 {
        return Err(LearnerError::Rollout("no value head to train".into()));
    }
    let pd = action.param_dim();
    let mut logp = vec![0.0f64; b];
    let mut ent = vec![0.0f64; b];
    let mut z = vec![];
    match (action, actions) {
        (ActionSpec::Discrete { .. }, MbActions::Discrete(a)) => {
            for i in 0..b {
                (logp[i], ent[i]) = categorical_logp_entropy(&out[i * pd..(i + 1) * pd], a[i]);
            }
        }
        (ActionSpec::Gaussian { dim }, MbActions::Continuous(a)) => {
            let ls = log_std.ok_or_else(|| LearnerError::Checkpoint("Gaussian policy without log_std".into()))?;
            let h = gaussian_entropy(ls);
            z = vec![0.0f64; b * dim];
            for i in 0..b {
                let r = i * dim..(i + 1) * dim;
                logp[i] = gaussian_logp(&out[r.clone()], ls, &a[r.clone()], &mut z[r]);
                ent[i] = h;
            }
        }
        _ => return Err(LearnerError::Rollout("the action batch does not match the policy's action space".into())),
    }
    // Clipped surrogate: pg = -mean(min(r A, clip(r) A)); d pg / d log p_i.
    let (lo, hi) = (1.0 - c.clip_epsilon, 1.0 + c.clip_epsilon);
    let (mut pg, mut kl, mut old_kl, mut cf) = (0.0f64, 0.0f64, 0.0f64, 0.0f64);
    let mut dlogp = vec![0.0f64; b];
    for i in 0..b {
        let lr = logp[i] - old_lp[i] as f64;
        let r = lr.exp();
        let a = adv[i] as f64;
        let (s1, s2) = (r * a, r.clamp(lo, hi) * a);
        if s2 < s1 {
            pg += s2;
            dlogp[i] = if (lo..=hi).contains(&r) { -a * r / bf } else { 0.0 };
        } else {
            pg += s1;
            dlogp[i] = -a * r / bf;
        }
        kl += (r - 1.0) - lr;
        old_kl -= lr;
        cf += f64::from(u8::from((r - 1.0).abs() > c.clip_epsilon));
    }
    let pg = -pg / bf;
    // Value loss per head: 0.5 mean((v - R)^2), or with clipping 0.5 mean(max((v - R)^2, (v_clip - R)^2)).
    let mut vl = 0.0f64;
    let mut g_values = vec![0.0f32; b * heads];
    for h in 0..heads {
        let mut lh = 0.0f64;
        for i in 0..b {
            let v = values[i * heads + h] as f64;
            let ret = rets[h][i] as f64;
            let d = v - ret;
            let g = match c.clip_value_loss {
                None => {
                    lh += d * d;
                    d
                }
                Some(cv) => {
                    let ov = old_values[h][i] as f64;
                    let diff = v - ov;
                    let dc = ov + diff.clamp(-cv, cv) - ret;
                    if d * d < dc * dc {
                        lh += dc * dc;
                        if (-cv..=cv).contains(&diff) { dc } else { 0.0 }
                    } else {
                        lh += d * d;
                        d
                    }
                }
            };
            g_values[i * heads + h] = (c.value_coef * g / bf) as f32;
        }
        vl += 0.5 * lh / bf;
    }
    let entropy = ent.iter().sum::<f64>() / bf;
    let loss = pg + c.value_coef * vl - c.entropy_coef * entropy;
    // Back through the distribution to its parameters.
    let de = -c.entropy_coef / bf;
    let mut g_out = vec![0.0f32; b * pd];
    let mut g_log_std = None;
    match actions {
        MbActions::Discrete(a) => {
            for i in 0..b {
                categorical_backward(&out[i * pd..(i + 1) * pd], a[i], dlogp[i], de, &mut g_out[i * pd..(i + 1) * pd]);
            }
        }
        MbActions::Continuous(_) => {
            let ls = log_std.unwrap_or_default();
            // The entropy term: d H_i / d log_std_j = 1 for every sample.
            let mut gl = vec![de * bf; pd];
            for i in 0..b {
                let r = i * pd..(i + 1) * pd;
                gaussian_backward(ls, &z[r.clone()], dlogp[i], &mut g_out[r], &mut gl);
            }
            g_log_std = Some(gl.into_iter().map(|x| x as f32).collect());
        }
    }
    Ok(MbLoss { loss, policy_loss: pg, value_loss: vl, entropy, approx_kl: kl / bf, old_approx_kl: old_kl / bf, clip_fraction: cf / bf, g_out, g_values, g_log_std })
}

/// Values per action in a batch: 1 (an index) or the Gaussian's dimension.
fn action_width(action: &ActionSpec) -> usize {
    match *action {
        ActionSpec::Discrete { .. } => 1,
        ActionSpec::Gaussian { dim } => dim,
    }
}

/// An epoch's minibatches: consecutive chunks of its shuffled sample order, of
/// `minibatch_size` samples (the whole rollout if smaller). A trailing chunk of one sample is
/// left out: it cannot normalise advantages (SB3 would drop it too with its fixed batches).
fn minibatches(order: &[usize], minibatch_size: usize) -> impl Iterator<Item = &[usize]> {
    order.chunks(minibatch_size.min(order.len()).max(1)).filter(|chunk| chunk.len() >= 2)
}

/// One minibatch: the rows `chunk` of a rollout's per-sample arrays, per value head for
/// returns and old values.
struct Minibatch {
    obs: Vec<f32>,
    actions: MbActions,
    old_log_probs: Vec<f32>,
    advantages: Vec<f32>,
    returns: Vec<Vec<f32>>,
    old_values: Vec<Vec<f32>>,
}

impl Minibatch {
    /// Gathers the rows; with `normalize_advantages` the advantages become
    /// (A - mean) / (std + 1e-8) within the minibatch (sample std, as SB3 and CleanRL).
    fn gather(rollout: &Rollout, chunk: &[usize], width: usize, adv: &[f32], rets: &[&[f32]], old_values: &[&[f32]], normalize_advantages: bool) -> Self {
        let (b, od, heads) = (chunk.len(), rollout.obs_dim, rets.len());
        let mut obs = Vec::with_capacity(b * od);
        let (mut old_log_probs, mut advantages) = (Vec::with_capacity(b), Vec::with_capacity(b));
        let mut returns: Vec<Vec<f32>> = (0..heads).map(|_| Vec::with_capacity(b)).collect();
        let mut olds: Vec<Vec<f32>> = (0..heads).map(|_| Vec::with_capacity(b)).collect();
        for &k in chunk {
            obs.extend_from_slice(&rollout.obs[k * od..(k + 1) * od]);
            old_log_probs.push(rollout.log_probs[k]);
            advantages.push(adv[k]);
            for h in 0..heads {
                returns[h].push(rets[h][k]);
                olds[h].push(old_values[h][k]);
            }
        }
        if normalize_advantages {
            let m = advantages.iter().map(|&x| x as f64).sum::<f64>() / b as f64;
            let var = advantages.iter().map(|&x| (x as f64 - m).powi(2)).sum::<f64>() / (b as f64 - 1.0);
            let s = var.sqrt() + 1e-8;
            advantages.iter_mut().for_each(|x| *x = ((*x as f64 - m) / s) as f32);
        }
        let actions = match &rollout.actions {
            Actions::Discrete(a) => MbActions::Discrete(chunk.iter().map(|&k| a[k] as usize).collect()),
            Actions::Continuous(a) => {
                let mut v = Vec::with_capacity(b * width);
                for &k in chunk {
                    v.extend_from_slice(&a[k * width..(k + 1) * width]);
                }
                MbActions::Continuous(v)
            }
        };
        Minibatch { obs, actions, old_log_probs, advantages, returns, old_values: olds }
    }
}

/// The diagnostics of an update's gradient steps, averaged into its [`UpdateStats`].
#[derive(Default)]
struct StepLog {
    policy_loss: Vec<f64>,
    value_loss: Vec<f64>,
    entropy: Vec<f64>,
    approx_kl: Vec<f64>,
    old_approx_kl: Vec<f64>,
    clip_fraction: Vec<f64>,
    grad_norm: Vec<f64>,
}

impl StepLog {
    fn push(&mut self, l: &MbLoss, grad_norm: f64) {
        self.policy_loss.push(l.policy_loss);
        self.value_loss.push(l.value_loss);
        self.entropy.push(l.entropy);
        self.approx_kl.push(l.approx_kl);
        self.old_approx_kl.push(l.old_approx_kl);
        self.clip_fraction.push(l.clip_fraction);
        self.grad_norm.push(grad_norm);
    }

    fn means_into(&self, stats: &mut UpdateStats) {
        stats.policy_loss = mean(&self.policy_loss);
        stats.value_loss = mean(&self.value_loss);
        stats.entropy = mean(&self.entropy);
        stats.approx_kl = mean(&self.approx_kl);
        stats.old_approx_kl = mean(&self.old_approx_kl);
        stats.clip_fraction = mean(&self.clip_fraction);
        stats.grad_norm = mean(&self.grad_norm);
    }
}

impl Ppo {
    /// A fresh learner for an environment with these spaces (`observation_space` is the
    /// network's input: observation and goal).
    pub fn new(config: PpoConfig, observation_space: Space, action_space: Space, seed: u64) -> Result<Self> {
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
        let rnd = match &config.rnd {
            Some(rc) => Some(Rnd::new(rc.clone(), observation_space.flat_dim(), seed)?),
            None => None,
        };
        let log_std_index = infos.iter().position(|i| i.name == "log_std");
        Ok(Ppo { config, net_config: net, observation_space, action_space, device, model, infos, params, group, adam, rng, state, rnd, log_std_index })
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

    /// The RND part, when `config.rnd` is set.
    pub fn rnd(&self) -> Option<&Rnd> {
        self.rnd.as_ref()
    }

    fn check_rollout(&self, rollout: &Rollout) -> Result<()> {
        let discrete = matches!(self.net_config.action, ActionSpec::Discrete { .. });
        let width = action_width(&self.net_config.action);
        if rollout.obs_dim != self.net_config.obs_dim {
            return Err(LearnerError::Rollout(format!("obs_dim {} but the network takes {}", rollout.obs_dim, self.net_config.obs_dim)));
        }
        Ok(rollout.validate(width, discrete)?)
    }

    /// One PPO update on a rollout: `ppo_epochs` passes of shuffled minibatches. A learner
    /// with RND takes the rollout's intrinsic stream (see `update_with_intrinsic`).
    pub fn update(&mut self, rollout: &Rollout) -> Result<UpdateStats> {
        match (&self.rnd, &rollout.intrinsic) {
            (Some(_), Some(intrinsic)) => return self.update_with_intrinsic(rollout, intrinsic),
            (Some(_), None) => return Err(LearnerError::Rollout("this learner uses RND: the rollout needs its intrinsic stream (a collector acting with the RND learner's two-headed critic fills it)".into())),
            (None, Some(_)) => return Err(LearnerError::Rollout("a rollout with an intrinsic stream for a learner without RND (set `rnd` in the PPO config)".into())),
            (None, None) => {}
        }
        self.check_rollout(rollout)?;
        let (adv, ret) = rollout.gae(self.config.gamma, self.config.gae_lambda);
        Ok(self.update_on(rollout, &adv, &[&ret], &[&rollout.values])?.0)
    }

    /// As [`Ppo::update`], with advantages and returns (`rollout.len()` each) computed by the
    /// caller, e.g. the VFS selector's SMDP GAE (`crate::selector::smdp_gae`).
    pub fn update_with_advantages(&mut self, rollout: &Rollout, adv: &[f32], ret: &[f32]) -> Result<UpdateStats> {
        if self.rnd.is_some() {
            return Err(LearnerError::Rollout("this learner uses RND: its updates take the rollout's own advantages (intrinsic and extrinsic), through `update`".into()));
        }
        self.check_rollout(rollout)?;
        if adv.len() != rollout.len() || ret.len() != rollout.len() {
            return Err(LearnerError::Rollout(format!("{} advantages and {} returns for {} transitions", adv.len(), ret.len(), rollout.len())));
        }
        Ok(self.update_on(rollout, adv, &[ret], &[&rollout.values])?.0)
    }

    /// One PPO update with RND (thesis appendix A): intrinsic rewards from the stream's next
    /// observations, extrinsic GAE (episodic) and intrinsic GAE (non-episodic, discount
    /// `rnd.intrinsic_gamma`), advantage `extrinsic_coef * A_ext + intrinsic_coef * A_int`,
    /// each value head regressed on its own return, and the predictor trained on
    /// `predictor_update_fraction` of every minibatch.
    fn update_with_intrinsic(&mut self, rollout: &Rollout, intrinsic: &IntrinsicStream) -> Result<UpdateStats> {
        self.check_rollout(rollout)?;
        intrinsic.validate(rollout)?;
        let Some(mut rnd) = self.rnd.take() else {
            return Err(LearnerError::Rollout("an intrinsic stream was given to a learner without RND (set `rnd` in the PPO config)".into()));
        };
        let out = self.update_rnd(rollout, intrinsic, &mut rnd);
        self.rnd = Some(rnd);
        out
    }

    fn update_rnd(&mut self, rollout: &Rollout, intrinsic: &IntrinsicStream, rnd: &mut Rnd) -> Result<UpdateStats> {
        let ir = rnd.intrinsic_rewards(&intrinsic.next_obs, rollout.num_envs)?;
        let (c, rc) = (&self.config, &rnd.config);
        let (adv_e, ret_e) = rollout.gae(c.gamma, c.gae_lambda);
        let (adv_i, ret_i) = intrinsic.gae(&ir.rewards, rollout.num_envs, rollout.num_steps, rc.intrinsic_gamma, c.gae_lambda);
        let (ce, ci) = (rc.extrinsic_coef as f32, rc.intrinsic_coef as f32);
        let adv: Vec<f32> = adv_e.iter().zip(&adv_i).map(|(e, i)| ce * e + ci * i).collect();
        let (mut stats, epoch_orders) = self.update_on(rollout, &adv, &[&ret_e, &ret_i], &[&rollout.values, &intrinsic.values])?;
        stats.predictor_loss = self.train_predictor(rnd, &ir.normalized_obs, &epoch_orders)?;
        let m = |xs: &[f32]| xs.iter().map(|&x| x as f64).sum::<f64>() / xs.len().max(1) as f64;
        stats.intrinsic_reward = m(&ir.rewards);
        stats.prediction_error = m(&ir.errors);
        Ok(stats)
    }

    /// RND's predictor step: one Adam step on the first `predictor_update_fraction` of every
    /// minibatch the PPO epochs took (their normalised next observations), in the same order,
    /// as CleanRL's `ppo_rnd_envpool.py` trains it on a share of each PPO minibatch. The
    /// predictor and the policy share nothing, so training it after the epochs gives exactly
    /// what interleaving the two did. Returns the mean predictor loss.
    fn train_predictor(&self, rnd: &mut Rnd, normalized_obs: &[f32], epoch_orders: &[Vec<usize>]) -> Result<f64> {
        let d = rnd.obs_dim();
        let mut losses = vec![];
        for order in epoch_orders {
            for chunk in minibatches(order, self.config.minibatch_size) {
                let b = chunk.len();
                let m = ((b as f64 * rnd.config.predictor_update_fraction).ceil() as usize).clamp(1, b);
                let mut rows = Vec::with_capacity(m * d);
                for &k in &chunk[..m] {
                    rows.extend_from_slice(&normalized_obs[k * d..(k + 1) * d]);
                }
                if let Some(l) = rnd.train_step(&rows, self.config.max_grad_norm)? {
                    losses.push(l);
                }
            }
        }
        Ok(mean(&losses))
    }

    /// The PPO epochs over given advantages and, per value head, returns and old values
    /// (CleanRL's `ppo_continuous_action.py` loop): each epoch shuffles the samples; each of
    /// its [`minibatches`] is gathered (advantages normalised), its loss and gradient taken,
    /// the gradient clipped to `max_grad_norm` (global norm), and one Adam step made unless
    /// the loss or the norm is not finite (then the step is skipped and counted). The
    /// `target_kl` rule: after an epoch whose mean approx_kl (over the steps it took) exceeds
    /// `target_kl`, the remaining epochs are skipped. Returns the statistics and each epoch's
    /// sample order (RND's predictor trains on the same minibatches).
    fn update_on(&mut self, rollout: &Rollout, adv: &[f32], rets: &[&[f32]], old_values: &[&[f32]]) -> Result<(UpdateStats, Vec<Vec<usize>>)> {
        if rets.len() != self.net_config.value_heads || old_values.len() != rets.len() {
            return Err(LearnerError::Rollout(format!("{} return streams for a critic with {} value heads", rets.len(), self.net_config.value_heads)));
        }
        let width = action_width(&self.net_config.action);
        let lrs = self.lrs();
        let mut stats = UpdateStats {
            actor_learning_rate: self.state.lr_scale * self.config.actor_learning_rate,
            critic_learning_rate: self.state.lr_scale * self.config.critic_learning_rate,
            ..UpdateStats::default()
        };
        let mut steps = StepLog::default();
        let mut order: Vec<usize> = (0..rollout.len()).collect();
        let mut epoch_orders = Vec::with_capacity(self.config.ppo_epochs);
        for _epoch in 0..self.config.ppo_epochs {
            stats.epochs_run += 1;
            self.rng.shuffle(&mut order);
            epoch_orders.push(order.clone());
            let mut epoch_kl = vec![];
            for chunk in minibatches(&order, self.config.minibatch_size) {
                let mb = Minibatch::gather(rollout, chunk, width, adv, rets, old_values, self.config.normalize_advantages);
                let (loss, mut grads) = self.minibatch_grads(mb.obs, &mb.actions, &mb.old_log_probs, &mb.advantages, &mb.returns, &mb.old_values)?;
                let grad_norm = clip_global_norm(&mut grads, self.config.max_grad_norm);
                if !loss.loss.is_finite() || !grad_norm.is_finite() {
                    stats.skipped_steps += 1;
                    self.skip_bad_step(loss.loss, grad_norm)?;
                    continue;
                }
                self.apply_gradient(&grads, &lrs)?;
                stats.grad_steps += 1;
                epoch_kl.push(loss.approx_kl);
                steps.push(&loss, grad_norm);
            }
            if self.config.target_kl.is_some_and(|target| mean(&epoch_kl) > target) {
                break;
            }
        }
        self.state.updates += 1;
        self.state.policy_version += 1;
        self.state.adam_step = self.adam.t;
        self.state.rng = self.rng.state();
        let ret = rets[0];
        let var_y = variance(ret);
        let resid: Vec<f32> = ret.iter().zip(&rollout.values).map(|(r, v)| r - v).collect();
        stats.explained_variance = if var_y == 0.0 { f64::NAN } else { 1.0 - variance(&resid) / var_y };
        steps.means_into(&mut stats);
        Ok((stats, epoch_orders))
    }

    /// Counts a gradient step skipped for a non-finite loss or gradient norm; the run fails
    /// (`Diverged`) after `max_consecutive_bad_updates` in a row.
    fn skip_bad_step(&mut self, loss: f64, grad_norm: f64) -> Result<()> {
        self.state.skipped_steps += 1;
        self.state.consecutive_bad += 1;
        tracing::warn!(loss, grad_norm, consecutive = self.state.consecutive_bad, "skipping a PPO gradient step with a non-finite loss or gradient");
        let limit = self.config.max_consecutive_bad_updates;
        if self.state.consecutive_bad >= limit {
            return Err(LearnerError::Diverged { count: self.state.consecutive_bad, limit });
        }
        Ok(())
    }

    /// One Adam step with the (clipped) gradient, per-parameter learning rates `lrs`.
    fn apply_gradient(&mut self, grads: &[Vec<f32>], lrs: &[f64]) -> Result<()> {
        self.state.consecutive_bad = 0;
        self.adam.step(&mut self.params, grads, lrs)?;
        self.model = set_param_values(self.model.clone(), &self.params, &self.device)?;
        self.state.grad_steps += 1;
        Ok(())
    }

    /// The loss of one minibatch and its gradient with respect to every parameter (unclipped).
    ///
    /// The networks run forward once as tensors (actor and critic outputs); the PPO loss and its
    /// derivatives with respect to those outputs are computed row by row on plain memory, in
    /// f64 ([`minibatch_loss`]); one backward pass of `sum(out * dL/dout) + sum(values *
    /// dL/dvalues)` through both networks then yields exactly the loss's parameter gradients
    /// (the chain rule), and log_std's gradient (a leaf) is the host's. The loss is the same
    /// as when written in tensor ops (`tests::tensor_loss`, compared in
    /// `host_loss_gradients_match_the_tensor_formulation`), at a fraction of the operations.
    fn minibatch_grads(&self, obs: Vec<f32>, actions: &MbActions, old_lp: &[f32], adv: &[f32], rets: &[Vec<f32>], old_values: &[Vec<f32>]) -> Result<(MbLoss, Vec<Vec<f32>>)> {
        let dev = &self.device;
        let b = old_lp.len();
        let od = self.net_config.obs_dim;
        let heads = rets.len();
        let pd = self.net_config.action.param_dim();
        let obs_t = Tensor::<2>::from_data(TensorData::new(obs, [b, od]), dev);
        let (out_t, values_t) = self.model.forward_heads(obs_t);
        let out = to_f32(out_t.clone())?;
        let values = to_f32(values_t.clone())?;
        let log_std = self.log_std_index.map(|i| &self.params[i][..]);
        let l = minibatch_loss(&self.config, &self.net_config.action, &out, &values, log_std, actions, old_lp, adv, rets, old_values)?;
        let g_out = Tensor::<2>::from_data(TensorData::new(l.g_out.clone(), [b, pd]), dev);
        let g_values = Tensor::<2>::from_data(TensorData::new(l.g_values.clone(), [b, heads]), dev);
        let surrogate = (out_t * g_out).sum() + (values_t * g_values).sum();
        let grads = surrogate.backward();
        let g = param_grads(&self.model, &grads)?;
        let mut g: Vec<Vec<f32>> = g.into_iter().zip(&self.infos).map(|(g, i)| g.unwrap_or_else(|| vec![0.0; i.numel()])).collect();
        if let (Some(i), Some(gl)) = (self.log_std_index, &l.g_log_std) {
            g[i] = gl.clone();
        }
        Ok((l, g))
    }

    /// Everything needed to continue: weights, Adam moments (tensors) and config, spaces,
    /// counters and random state (meta). `runner` is stored as given.
    pub fn checkpoint(&self, runner: serde_json::Value) -> Result<Checkpoint> {
        let mut ck = Checkpoint { tensors: export_params("", &self.infos, &self.params), meta: serde_json::Value::Null };
        ck.add_adam("optim.", &self.infos, &self.adam);
        if let Some(rnd) = &self.rnd {
            rnd.add_to_checkpoint(&mut ck, RND_PREFIX);
        }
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
            rnd: self.rnd.as_ref().map(|r| r.state()),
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
        if let Some(rc) = &meta.ppo.rnd {
            let Some(state) = &meta.rnd else {
                return Err(LearnerError::Checkpoint("the PPO config has `rnd` but meta.json has no RND state".into()));
            };
            ppo.rnd = Some(Rnd::from_checkpoint(rc.clone(), meta.observation_space.flat_dim(), ck, RND_PREFIX, state)?);
        }
        Ok((ppo, meta.runner))
    }
}

/// Prefix of the RND tensors in a PPO checkpoint.
pub const RND_PREFIX: &str = "rnd.";

fn variance(xs: &[f32]) -> f64 {
    let n = xs.len() as f64;
    if n == 0.0 {
        return 0.0;
    }
    let m = xs.iter().map(|&x| x as f64).sum::<f64>() / n;
    xs.iter().map(|&x| (x as f64 - m).powi(2)).sum::<f64>() / n
}

#[cfg(test)]
mod tests {
    use super::*;
    use burn::tensor::Int;
    use devvfs_nets::ActionTensor;

    /// The minibatch loss written in tensor operations (the formulation before the host loss;
    /// CleanRL's), differentiated by burn.
    #[allow(clippy::too_many_arguments)]
    fn tensor_loss(ppo: &Ppo, obs: &[f32], actions: &MbActions, old_lp: &[f32], adv: &[f32], rets: &[Vec<f32>], old_values: &[Vec<f32>]) -> (f64, Vec<Vec<f32>>) {
        let c = &ppo.config;
        let dev = &ppo.device;
        let b = old_lp.len();
        let t1 = |v: &[f32]| Tensor::<1>::from_data(TensorData::new(v.to_vec(), [b]), dev);
        let at = match actions {
            MbActions::Discrete(a) => ActionTensor::Discrete(Tensor::<2, Int>::from_data(TensorData::new(a.iter().map(|&x| x as i64).collect::<Vec<_>>(), [b, 1]), dev)),
            MbActions::Continuous(a) => ActionTensor::Continuous(Tensor::from_data(TensorData::new(a.clone(), [b, a.len() / b]), dev)),
        };
        let obs_t = Tensor::<2>::from_data(TensorData::new(obs.to_vec(), [b, ppo.net_config.obs_dim]), dev);
        let ev = ppo.model.evaluate(obs_t, &at).unwrap();
        let ratio = (ev.log_prob - t1(old_lp)).exp();
        let adv_t = t1(adv);
        let surr1 = ratio.clone() * adv_t.clone();
        let surr2 = ratio.clamp(1.0 - c.clip_epsilon, 1.0 + c.clip_epsilon) * adv_t;
        let pg_loss = surr1.min_pair(surr2).mean().neg();
        let mut v_loss: Option<Tensor<1>> = None;
        for h in 0..rets.len() {
            let v = ev.values.clone().narrow(1, h, 1).squeeze_dim::<1>(1);
            let ret_t = t1(&rets[h]);
            let l = match c.clip_value_loss {
                None => (v - ret_t).square().mean().mul_scalar(0.5),
                Some(cv) => {
                    let old_v = t1(&old_values[h]);
                    let clipped = old_v.clone() + (v.clone() - old_v).clamp(-cv, cv);
                    (v - ret_t.clone()).square().max_pair((clipped - ret_t).square()).mean().mul_scalar(0.5)
                }
            };
            v_loss = Some(match v_loss {
                None => l,
                Some(acc) => acc + l,
            });
        }
        let loss = pg_loss + v_loss.unwrap().mul_scalar(c.value_coef) - ev.entropy.mean().mul_scalar(c.entropy_coef);
        let value = to_f32(loss.clone().detach()).unwrap()[0] as f64;
        let grads = loss.backward();
        let g = param_grads(&ppo.model, &grads).unwrap();
        (value, g.into_iter().zip(&ppo.infos).map(|(g, i)| g.unwrap_or_else(|| vec![0.0; i.numel()])).collect())
    }

    #[test]
    fn host_loss_gradients_match_the_tensor_formulation() {
        let b = 48;
        let obs_dim = 5;
        let boxed = |d: usize, lim: f32| Space::Box { low: vec![-lim; d], high: vec![lim; d] };
        let cases: Vec<(Space, Option<f64>, bool)> = vec![
            (Space::Discrete { n: 4 }, None, false),
            (Space::Discrete { n: 3 }, Some(0.2), false),
            (boxed(2, 1.0), None, false),
            (boxed(3, 1.0), Some(0.1), false),
            (Space::Discrete { n: 4 }, Some(0.2), true),
        ];
        for (action_space, clip_v, with_rnd) in cases {
            let mut cfg = PpoConfig::lunar_lander_skill();
            cfg.network.hidden = vec![16, 8];
            cfg.clip_value_loss = clip_v;
            cfg.entropy_coef = 0.05; // large enough to matter in the comparison
            if with_rnd {
                cfg.rnd = Some(Default::default());
            }
            let mut ppo = Ppo::new(cfg, boxed(obs_dim, f32::INFINITY), action_space.clone(), 3).unwrap();
            // Move log_std off zero so its gradient is not trivially symmetric.
            if let Some(i) = ppo.log_std_index {
                ppo.params[i].iter_mut().enumerate().for_each(|(j, v)| *v = -0.3 + 0.2 * j as f32);
                ppo.model = set_param_values(ppo.model.clone(), &ppo.params, &ppo.device).unwrap();
            }
            let mut rng = Rng::new(11);
            let obs: Vec<f32> = (0..b * obs_dim).map(|_| rng.normal() as f32).collect();
            let actions = match &action_space {
                Space::Discrete { n } => MbActions::Discrete((0..b).map(|_| rng.below(*n as usize)).collect()),
                Space::Box { low, .. } => MbActions::Continuous((0..b * low.len()).map(|_| rng.normal() as f32).collect()),
            };
            // Old log-probs spread so that ratios fall on both sides of the clip range.
            let policy = ppo.policy();
            let heads = ppo.net_config.value_heads;
            let values = policy.values(&obs, &devvfs_nets::inference_device()).unwrap();
            let (lp_now, _) = tensor_logp(&ppo, &obs, &actions);
            let old_lp: Vec<f32> = lp_now.iter().map(|&l| l + 0.4 * rng.normal() as f32).collect();
            let adv: Vec<f32> = (0..b).map(|_| rng.normal() as f32).collect();
            let rets: Vec<Vec<f32>> = (0..heads).map(|_| (0..b).map(|_| rng.normal() as f32).collect()).collect();
            let old_values: Vec<Vec<f32>> = (0..heads).map(|h| (0..b).map(|i| values[i * heads + h] + 0.3 * rng.normal() as f32).collect()).collect();
            let (want_loss, want) = tensor_loss(&ppo, &obs, &actions, &old_lp, &adv, &rets, &old_values);
            let (l, got) = ppo.minibatch_grads(obs.clone(), &actions, &old_lp, &adv, &rets, &old_values).unwrap();
            assert!(l.clip_fraction > 0.0 && l.clip_fraction < 1.0, "test data should clip some ratios: {}", l.clip_fraction);
            assert!((l.loss - want_loss).abs() < 1e-5 * (1.0 + want_loss.abs()), "{action_space:?}: loss {} vs {}", l.loss, want_loss);
            for ((g, w), info) in got.iter().zip(&want).zip(&ppo.infos) {
                let scale = w.iter().fold(1e-3f32, |m, x| m.max(x.abs()));
                for (a, b) in g.iter().zip(w) {
                    assert!((a - b).abs() <= 1e-4 * scale, "{action_space:?} clip_v {clip_v:?}: {} {a} vs {b}", info.name);
                }
            }
        }
    }

    fn tensor_logp(ppo: &Ppo, obs: &[f32], actions: &MbActions) -> (Vec<f32>, Vec<f32>) {
        let dev = &ppo.device;
        let b = obs.len() / ppo.net_config.obs_dim;
        let at = match actions {
            MbActions::Discrete(a) => ActionTensor::Discrete(Tensor::<2, Int>::from_data(TensorData::new(a.iter().map(|&x| x as i64).collect::<Vec<_>>(), [b, 1]), dev)),
            MbActions::Continuous(a) => ActionTensor::Continuous(Tensor::from_data(TensorData::new(a.clone(), [b, a.len() / b]), dev)),
        };
        let ev = ppo.model.evaluate(Tensor::<2>::from_data(TensorData::new(obs.to_vec(), [b, ppo.net_config.obs_dim]), dev), &at).unwrap();
        (to_f32(ev.log_prob).unwrap(), to_f32(ev.entropy).unwrap())
    }
}
