//! The in-process collector: steps a `VecEnv` with the current policy and produces the
//! [`Rollout`]s PPO trains on (with observation normalisation, reward scaling, and the intrinsic
//! values RND needs); the distributed actor runs this same collector. Also the run settings
//! that are not hyperparameters ([`RunConfig`]) and the checkpointable collector state.

use devvfs_core::{Actions, IntrinsicStream, Rollout, Space};
use devvfs_envs::{BatchActions, Env, EnvError, VecEnv};
use devvfs_nets::{ActorCritic, RunningMeanStd, Rng};
use serde::{Deserialize, Serialize};

use crate::episodes::EpisodeWindow;
use crate::error::{Result, SamplingError};

/// Run settings that are not PPO hyperparameters.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RunConfig {
    pub num_envs: usize,
    pub total_timesteps: u64,
    pub seed: u64,
    /// Normalise observations with running statistics (saved with the model).
    pub normalize_obs: bool,
    /// Scale rewards by the running std of the discounted return (SB3 `VecNormalize`).
    pub normalize_reward: bool,
    /// Clip of scaled rewards.
    pub reward_clip: f64,
}

impl Default for RunConfig {
    fn default() -> Self {
        RunConfig { num_envs: 1, total_timesteps: 1_000_000, seed: 0, normalize_obs: false, normalize_reward: false, reward_clip: 10.0 }
    }
}

impl RunConfig {
    pub fn validate(&self) -> Result<()> {
        let bad = |field, value: String, allowed| Err(SamplingError::Config { field, value, allowed });
        if self.num_envs == 0 || self.num_envs > 65536 {
            return bad("num_envs", self.num_envs.to_string(), "1..=65536");
        }
        if !(self.reward_clip.is_finite() && self.reward_clip > 0.0) {
            return bad("reward_clip", self.reward_clip.to_string(), "a finite number > 0");
        }
        Ok(())
    }
}

/// Scales rewards by the running standard deviation of the discounted return.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ReturnNormalizer {
    pub rms: RunningMeanStd,
    pub returns: Vec<f64>,
    pub gamma: f64,
}

impl ReturnNormalizer {
    /// One step of `rewards.len()` environments: updates each environment's discounted return
    /// and the statistics, writes the scaled, clipped rewards into `out`, and restarts the
    /// returns of the environments whose episode ended (`dones`).
    pub fn scale(&mut self, rewards: &[f64], dones: &[bool], clip: f64, out: &mut [f32]) -> Result<()> {
        for i in 0..rewards.len() {
            self.returns[i] = self.returns[i] * self.gamma + rewards[i];
        }
        let r: Vec<f32> = self.returns.iter().map(|&x| x as f32).collect();
        self.rms.update(&r)?;
        let std = (self.rms.var[0] + 1e-8).sqrt();
        for i in 0..rewards.len() {
            out[i] = (rewards[i] / std).clamp(-clip, clip) as f32;
            if dones[i] {
                self.returns[i] = 0.0;
            }
        }
        Ok(())
    }
}

/// An environment's [`SimState`] in checkpoints (the JSON form recordings use too).
pub use devvfs_envs::SimStateJson as EnvStateJson;

/// Collector state written into checkpoints so a resumed run continues exactly.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct CollectorState {
    pub env_states: Vec<EnvStateJson>,
    pub raw_obs: Vec<f32>,
    pub obs_norm: Option<RunningMeanStd>,
    pub reward_norm: Option<ReturnNormalizer>,
    pub rng: [u64; 4],
    pub episode_returns: Vec<f64>,
    pub episode_lengths: Vec<u64>,
    pub recent_returns: Vec<f64>,
    pub episodes: u64,
    pub steps: u64,
}

/// Steps a `VecEnv` with a policy and produces rollouts.
pub struct Collector {
    env: VecEnv,
    run: RunConfig,
    obs_norm: Option<RunningMeanStd>,
    /// The normaliser is the learner's published one: not updated here, and rollouts carry
    /// the raw observations ([`Collector::act_with_published_norm`]).
    published_norm: bool,
    reward_norm: Option<ReturnNormalizer>,
    raw_obs: Vec<f32>,
    rng: Rng,
    episodes: EpisodeWindow,
    steps: u64,
    device: devvfs_nets::burn::tensor::Device,
}

pub fn clip_to(space: &Space, actions: &[f32], out: &mut Vec<f32>) {
    out.clear();
    out.extend_from_slice(actions);
    if let Space::Box { low, high } = space {
        let d = low.len();
        for (k, a) in out.iter_mut().enumerate() {
            *a = a.clamp(low[k % d], high[k % d]);
        }
    }
}

/// Steps `env` with a policy's batch `actions` (continuous ones clipped to the action space
/// through `clipped`), appending them unclipped to `all`; refuses actions of another kind.
pub fn record_and_step(env: &mut VecEnv, actions: &Actions, all: &mut Actions, clipped: &mut Vec<f32>) -> Result<()> {
    match (actions, all) {
        (Actions::Discrete(a), Actions::Discrete(all)) => {
            all.extend_from_slice(a);
            env.step(BatchActions::Discrete(a))?;
        }
        (Actions::Continuous(a), Actions::Continuous(all)) => {
            all.extend_from_slice(a);
            clip_to(env.action_space(), a, clipped);
            env.step(BatchActions::Continuous(clipped))?;
        }
        _ => return Err(SamplingError::Rollout("the policy's action kind does not match the environment's action space".into())),
    }
    Ok(())
}

impl Collector {
    /// `run.num_envs` environments from `make`, reset with seeds `run.seed + i`.
    pub fn new(mut make: impl FnMut() -> std::result::Result<Box<dyn Env>, EnvError>, run: RunConfig, gamma: f64) -> Result<Self> {
        run.validate()?;
        let mut env = VecEnv::from_fn(run.num_envs, &mut make)?;
        let raw_obs = env.reset(Some(run.seed))?.to_vec();
        let d = env.obs_dim();
        let mut obs_norm = run.normalize_obs.then(|| RunningMeanStd::new(d));
        if let Some(n) = obs_norm.as_mut() {
            n.update(&raw_obs)?;
        }
        let reward_norm = run.normalize_reward.then(|| ReturnNormalizer { rms: RunningMeanStd::new(1), returns: vec![0.0; run.num_envs], gamma });
        Ok(Collector {
            rng: Rng::derive(run.seed, 0x4143_54),
            episodes: EpisodeWindow::new(run.num_envs),
            steps: 0,
            env,
            run,
            obs_norm,
            published_norm: false,
            reward_norm,
            raw_obs,
            device: devvfs_nets::inference_device(),
        })
    }

    pub fn observation_space(&self) -> Space {
        self.env.observation_space().clone()
    }
    pub fn action_space(&self) -> Space {
        self.env.action_space().clone()
    }
    /// The observation statistics, for a resume to load their exact tensors into.
    pub fn obs_norm_mut(&mut self) -> Option<&mut RunningMeanStd> {
        self.obs_norm.as_mut()
    }
    pub fn obs_norm(&self) -> Option<&RunningMeanStd> {
        self.obs_norm.as_ref()
    }
    /// Distributed acting under a learner's normaliser: observations are normalised with `n`
    /// (its published statistics, never updated here) and rollouts carry the *raw*
    /// observations, which the learner normalises with the same `n` and merges into its
    /// statistics. `None`: act on raw observations.
    pub fn act_with_published_norm(&mut self, n: Option<RunningMeanStd>) {
        self.published_norm = n.is_some();
        self.obs_norm = n;
    }
    /// Mean return of the last (up to) 100 finished episodes.
    pub fn mean_recent_return(&self) -> Option<f64> {
        self.episodes.mean_recent_return()
    }
    pub fn episodes(&self) -> u64 {
        self.episodes.episodes
    }
    pub fn steps(&self) -> u64 {
        self.steps
    }

    fn normalized(&self, raw: &[f32]) -> Vec<f32> {
        let mut x = raw.to_vec();
        if let Some(n) = &self.obs_norm {
            n.normalize(&mut x);
        }
        x
    }

    /// `num_steps` steps of every environment under `policy` (version `version`); a policy
    /// whose critic has a second (intrinsic, RND) value head also fills the rollout's
    /// `intrinsic` stream: that head's values and the raw next observations.
    pub fn collect(&mut self, policy: &ActorCritic, num_steps: usize, version: u64) -> Result<Rollout> {
        let n = self.env.num_envs();
        let d = self.env.obs_dim();
        let discrete = matches!(self.env.action_space(), Space::Discrete { .. });
        let total = n * num_steps;
        let mut r = Rollout {
            num_envs: n,
            num_steps,
            obs_dim: d,
            obs: Vec::with_capacity(total * d),
            actions: if discrete { Actions::Discrete(Vec::with_capacity(total)) } else { Actions::Continuous(Vec::new()) },
            log_probs: Vec::with_capacity(total),
            values: Vec::with_capacity(total),
            rewards: vec![0.0; total],
            terminated: Vec::with_capacity(total),
            truncated: Vec::with_capacity(total),
            truncation_values: vec![0.0; total],
            last_values: Vec::new(),
            policy_version: version,
            intrinsic: None,
        };
        let mut obs = self.normalized(&self.raw_obs);
        let mut clipped = Vec::new();
        let mut intrinsic: Option<IntrinsicStream> = None;
        let mut heads = 1;
        for t in 0..num_steps {
            let out = policy.act(&obs, &mut self.rng, false, true, &self.device)?;
            r.obs.extend_from_slice(if self.published_norm { &self.raw_obs } else { &obs });
            r.log_probs.extend_from_slice(&out.log_probs);
            heads = (out.values.len() / n).max(1);
            if heads == 1 {
                r.values.extend_from_slice(&out.values);
            } else {
                let s = intrinsic.get_or_insert_with(|| IntrinsicStream { values: Vec::with_capacity(total), last_values: Vec::new(), next_obs: Vec::with_capacity(total * d) });
                r.values.extend(out.values.chunks_exact(heads).map(|v| v[0]));
                s.values.extend(out.values.chunks_exact(heads).map(|v| v[1]));
            }
            record_and_step(&mut self.env, &out.actions, &mut r.actions, &mut clipped)?;
            self.steps += n as u64;
            let (rew, term, trunc) = (self.env.rewards(), self.env.terminated(), self.env.truncated());
            let dones: Vec<bool> = (0..n).map(|i| term[i] || trunc[i]).collect();
            let row = &mut r.rewards[t * n..(t + 1) * n];
            match self.reward_norm.as_mut() {
                Some(rn) => rn.scale(rew, &dones, self.run.reward_clip, row)?,
                None => row.iter_mut().zip(rew).for_each(|(o, &x)| *o = x as f32),
            }
            r.terminated.extend_from_slice(term);
            r.truncated.extend_from_slice(trunc);
            for i in 0..n {
                self.episodes.step(i, rew[i], dones[i]);
            }
            // Bootstrap truncated episodes from their final observation, under the statistics
            // the policy acted with.
            let truncated_envs: Vec<usize> = (0..n).filter(|&i| trunc[i] && !term[i]).collect();
            if !truncated_envs.is_empty() {
                let mut fin = Vec::with_capacity(truncated_envs.len() * d);
                for &i in &truncated_envs {
                    fin.extend_from_slice(&self.env.final_obs()[i * d..(i + 1) * d]);
                }
                let fin = self.normalized(&fin);
                let v = policy.values(&fin, &self.device)?;
                for (j, &i) in truncated_envs.iter().enumerate() {
                    r.truncation_values[t * n + i] = v[j * heads];
                }
            }
            if let Some(s) = intrinsic.as_mut() {
                for i in 0..n {
                    let src = if dones[i] { self.env.final_obs() } else { self.env.obs() };
                    s.next_obs.extend_from_slice(&src[i * d..(i + 1) * d]);
                }
            }
            self.raw_obs.copy_from_slice(self.env.obs());
            if let (Some(nm), false) = (self.obs_norm.as_mut(), self.published_norm) {
                nm.update(&self.raw_obs)?;
            }
            obs = self.normalized(&self.raw_obs);
        }
        let last = policy.values(&obs, &self.device)?;
        if let Some(s) = intrinsic.as_mut() {
            r.last_values = last.chunks_exact(heads).map(|v| v[0]).collect();
            s.last_values = last.chunks_exact(heads).map(|v| v[1]).collect();
        } else {
            r.last_values = last;
        }
        r.intrinsic = intrinsic;
        Ok(r)
    }

    pub fn state(&self) -> CollectorState {
        CollectorState {
            env_states: (0..self.env.num_envs()).map(|i| EnvStateJson::from(&self.env.env(i).state())).collect(),
            raw_obs: self.raw_obs.clone(),
            obs_norm: self.obs_norm.clone(),
            reward_norm: self.reward_norm.clone(),
            rng: self.rng.state(),
            episode_returns: self.episodes.returns.clone(),
            episode_lengths: self.episodes.lengths.clone(),
            recent_returns: self.episodes.recent.iter().cloned().collect(),
            episodes: self.episodes.episodes,
            steps: self.steps,
        }
    }

    pub fn restore(&mut self, s: &CollectorState) -> Result<()> {
        let n = self.env.num_envs();
        if s.env_states.len() != n || s.raw_obs.len() != self.raw_obs.len() || s.episode_returns.len() != n || s.episode_lengths.len() != n {
            return Err(SamplingError::Checkpoint(format!("collector state is for another number of environments (this run has {n})")));
        }
        let d = self.env.obs_dim();
        let mut scratch = vec![0.0f32; d];
        for (i, st) in s.env_states.iter().enumerate() {
            self.env.env_mut(i).set_state(&st.to_sim().map_err(SamplingError::Checkpoint)?, &mut scratch)?;
        }
        self.raw_obs = s.raw_obs.clone();
        if s.obs_norm.as_ref().map(|n| n.dim()) != self.obs_norm.as_ref().map(|n| n.dim()) {
            return Err(SamplingError::Checkpoint("observation normalisation setting differs from the checkpoint".into()));
        }
        self.obs_norm = s.obs_norm.clone();
        self.reward_norm = s.reward_norm.clone();
        self.rng = Rng::from_state(s.rng);
        self.episodes = EpisodeWindow { returns: s.episode_returns.clone(), lengths: s.episode_lengths.clone(), recent: s.recent_returns.iter().cloned().collect(), episodes: s.episodes };
        self.steps = s.steps;
        Ok(())
    }
}

