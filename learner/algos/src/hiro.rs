//! HIRO-PPO (thesis section 4.2.2 and appendix A; Nachum et al. 2018, trained on-policy): a
//! high-level PPO proposes a displacement goal in the first `d` observation dimensions every
//! C steps, a goal-conditioned low-level PPO pursues it for an intrinsic reward.
//!
//! Per step, with g carried between proposals by h(s, g, s') = s[:d] + g - s'[:d], the low
//! level sees [obs, g] (its network's goal branch takes g) and gets
//! r_lo = -||s[:d] + g - s'[:d]||. The high level sees obs, acts a goal (a Gaussian sample,
//! clipped to the goal bounds) and gets the sum of environment rewards over its segment. Both
//! levels are [`Ppo`]s, updated once per rollout of `rollout_length` steps per environment.
//! The high level is always Gaussian over goals; the low level follows the environment's
//! action space: Gaussian on a Box (sample clipped to the bounds), categorical on a Discrete.
//!
//! Segments end after C steps, when an episode ends, or at the end of a rollout (so every
//! high-level transition is on-policy; the last segment of a rollout may be shorter than C).
//! For the low level a segment end is a truncation: it bootstraps from V_lo(s', h(s, g, s')),
//! the value of still pursuing the same absolute target. The high level's batch concatenates
//! each environment's segments into one stream (`num_envs = 1`), whose last segment per
//! environment is marked truncated and bootstraps from V_hi of the state reached.

use devvfs_envs::{Env, EnvError, Space, VecEnv};
use devvfs_nets::checkpoint::FORMAT_VERSION;
use devvfs_nets::{burn, ActorCritic, Actions, Checkpoint, GoalConfig, Rng, RunningMeanStd};
use serde::{Deserialize, Serialize};

use crate::config::{NetworkConfig, PpoConfig};
use crate::error::{LearnerError, Result};
use crate::metrics::{self, names, Row, RunMetrics};
use crate::ppo::{Ppo, UpdateStats};
use crate::train_loop::{run_loop, updates_in, Reported};
use devvfs_core::Rollout;
use devvfs_sampling::collector::{clip_to, record_and_step};
use devvfs_sampling::{EnvStateJson, EpisodeWindow, RunConfig};

/// HIRO-PPO hyperparameters (thesis Tables C.6 and E.6); the default is Table C.6
/// (LunarLander).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct HiroConfig {
    /// "High-level re-proposal period C": environment steps between goal proposals.
    pub reproposal_period: usize,
    /// d: goals are displacements of the first `goal_dim` observation dimensions.
    pub goal_dim: usize,
    /// Bounds a proposed goal is clipped to, `goal_dim` each (the high level's action space).
    pub goal_low: Vec<f32>,
    pub goal_high: Vec<f32>,
    /// "Rollout length": environment steps per environment between updates of both levels
    /// (the levels' own `rollout_length` fields are not used).
    pub rollout_length: usize,
    /// Whether an episode's termination (a crash, a landing) ends the low level's return. Its
    /// rewards -||h|| are never positive, so a low level that may end them learns to end the
    /// episode; off, the low level bootstraps through terminations from V_lo(s', h), as
    /// through segment ends. The high level always sees terminations as terminal.
    pub low_terminal_on_termination: bool,
    /// The low level's PPO; `network.goal` must be set with `dim = goal_dim`.
    pub low: PpoConfig,
    /// The high level's PPO (a plain MLP over the observation).
    pub high: PpoConfig,
}

impl Default for HiroConfig {
    fn default() -> Self {
        HiroConfig::lunar_lander()
    }
}

fn level(base: PpoConfig, hidden: &[usize], entropy_coef: f64, goal: Option<GoalConfig>) -> PpoConfig {
    PpoConfig {
        network: NetworkConfig { hidden: hidden.to_vec(), critic_hidden: None, activation: base.network.activation, goal, log_std_init: 0.0 },
        entropy_coef,
        rollout_length: 2048,
        ..base
    }
}

impl HiroConfig {
    /// Table C.6 (LunarLander): low level [32, 32], high level [16, 16], tanh, entropy 1e-4,
    /// rollout 2048, C = 100; the rest of both levels from Table C.4. The thesis does not give
    /// d, the goal bounds or the goal branch: d = 2 (the lander's x, y), goals within ±0.5,
    /// goal branch [32] (Table E.1's goal MLP) are ours.
    pub fn lunar_lander() -> Self {
        let goal = GoalConfig { dim: 2, hidden: vec![32] };
        HiroConfig {
            reproposal_period: 100,
            goal_dim: 2,
            goal_low: vec![-0.5; 2],
            goal_high: vec![0.5; 2],
            rollout_length: 2048,
            low_terminal_on_termination: true,
            low: level(PpoConfig::lunar_lander_baseline(), &[32, 32], 1e-4, Some(goal)),
            high: level(PpoConfig::lunar_lander_baseline(), &[16, 16], 1e-4, None),
        }
    }

    /// Table E.6 (Humanoid): both levels [256, 256] tanh, entropy 1e-3 (low) and 1e-2 (high),
    /// rollout 2048, C = 100; the rest from Table E.4. d = 1 (Humanoid-v5's first observation
    /// is the torso height), goals within ±0.5 m and the goal branch [32] are ours.
    pub fn humanoid() -> Self {
        let goal = GoalConfig { dim: 1, hidden: vec![32] };
        HiroConfig {
            reproposal_period: 100,
            goal_dim: 1,
            goal_low: vec![-0.5],
            goal_high: vec![0.5],
            rollout_length: 2048,
            low_terminal_on_termination: true,
            low: level(PpoConfig::humanoid_baseline(), &[256, 256], 1e-3, Some(goal)),
            high: level(PpoConfig::humanoid_baseline(), &[256, 256], 1e-2, None),
        }
    }

    /// Checks every field; the error names the field and its allowed range (for a level's
    /// PPO field, `low` or `high` with the inner error).
    pub fn validate(&self) -> Result<()> {
        fn bad(field: &'static str, value: impl std::fmt::Display, allowed: &'static str) -> LearnerError {
            LearnerError::Config { field, value: value.to_string(), allowed }
        }
        if self.reproposal_period == 0 || self.reproposal_period > 1 << 24 {
            return Err(bad("reproposal_period", self.reproposal_period, "1..=16777216"));
        }
        if self.goal_dim == 0 || self.goal_dim > 1 << 16 {
            return Err(bad("goal_dim", self.goal_dim, "1..=65536 (and at most the observation width)"));
        }
        if self.goal_low.len() != self.goal_dim {
            return Err(bad("goal_low", format!("{} values", self.goal_low.len()), "exactly goal_dim values"));
        }
        if self.goal_high.len() != self.goal_dim {
            return Err(bad("goal_high", format!("{} values", self.goal_high.len()), "exactly goal_dim values"));
        }
        for (l, h) in self.goal_low.iter().zip(&self.goal_high) {
            if !(l.is_finite() && h.is_finite() && l < h) {
                return Err(bad("goal_high", format!("{l} .. {h}"), "finite bounds with goal_low < goal_high in every dimension"));
            }
        }
        if self.rollout_length == 0 || self.rollout_length > 1 << 24 {
            return Err(bad("rollout_length", self.rollout_length, "1..=16777216"));
        }
        self.low.validate().map_err(|e| bad("low", e, "a valid PPO config"))?;
        self.high.validate().map_err(|e| bad("high", e, "a valid PPO config"))?;
        match &self.low.network.goal {
            Some(g) if g.dim == self.goal_dim => {}
            other => return Err(bad("low.network.goal", format!("{other:?}"), "a goal branch with dim = goal_dim")),
        }
        if self.high.network.goal.is_some() {
            return Err(bad("high.network.goal", "a goal branch", "none (the high level sees the observation only)"));
        }
        if self.low.rnd.is_some() || self.high.rnd.is_some() {
            return Err(bad("low.rnd", "set", "none (HIRO-PPO does not combine with RND)"));
        }
        Ok(())
    }
}

/// One line of progress.
#[derive(Clone, Debug, Serialize)]
pub struct HiroProgress {
    pub update: u64,
    pub steps: u64,
    pub episodes: u64,
    /// Mean extrinsic return of the last (up to) 100 finished episodes.
    pub mean_return: Option<f64>,
    /// Mean low-level (intrinsic) reward of the rollout.
    pub mean_low_reward: f64,
    /// High-level transitions (goal proposals) in the rollout.
    pub proposals: usize,
    /// Humanoid runs: the rollout's mean torso height ([`names::TORSO_HEIGHT`]).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub torso_height: Option<f64>,
    pub low: UpdateStats,
    pub high: UpdateStats,
}

impl HiroProgress {
    /// Its metrics row: the episodes, the levels' statistics (under `low/` and `high/`), the
    /// low-level reward and the proposals.
    pub fn metrics(&self) -> Row {
        let mut row = Row::new();
        row.episodes(self.mean_return, self.episodes).ppo("low/", &self.low).ppo("high/", &self.high);
        row.put(names::LOW_REWARD, self.mean_low_reward).put(names::PROPOSALS, self.proposals as f64);
        if let Some(z) = self.torso_height {
            row.put(names::TORSO_HEIGHT, z);
        }
        row
    }
}

impl Reported for HiroProgress {
    fn update(&self) -> u64 {
        self.update
    }
    fn log(&self, trainer: &str) {
        tracing::info!(trainer, update = self.update, steps = self.steps, mean_return = ?self.mean_return, low_reward = self.mean_low_reward, "progress");
    }
}

/// Runner state written into checkpoints so a resumed run continues exactly.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct HiroRunnerState {
    pub env_states: Vec<EnvStateJson>,
    pub raw_obs: Vec<f32>,
    pub rng: [u64; 4],
    pub episode_returns: Vec<f64>,
    pub recent_returns: Vec<f64>,
    pub episodes: u64,
    pub steps: u64,
    pub updates: u64,
}

/// A HIRO-PPO checkpoint's `meta.json`; the tensors are each level's PPO tensors under
/// `high.` and `low.`, and `obs_norm.*` when observations are normalised.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct HiroMeta {
    pub format: String,
    pub format_version: u32,
    pub algorithm: String,
    pub hiro: HiroConfig,
    pub run: RunConfig,
    pub high: serde_json::Value,
    pub low: serde_json::Value,
    pub runner: HiroRunnerState,
}

/// One high-level transition being built or finished.
#[derive(Clone, Debug, Default)]
struct Segment {
    obs: Vec<f32>,
    action: Vec<f32>,
    log_prob: f32,
    value: f32,
    reward: f64,
    len: usize,
    terminated: bool,
    truncated: bool,
    truncation_value: f32,
}

/// Both levels over a `VecEnv`, in one process, deterministic for a seed.
pub struct HiroPpo {
    /// Whether its environment is the Humanoid's, whose progress carries the torso height.
    logs_torso_height: bool,
    pub config: HiroConfig,
    pub run: RunConfig,
    pub high: Ppo,
    pub low: Ppo,
    env: VecEnv,
    goal_space: Space,
    obs_norm: Option<RunningMeanStd>,
    raw_obs: Vec<f32>,
    rng: Rng,
    episodes: EpisodeWindow,
    steps: u64,
    updates: u64,
    device: burn::tensor::Device,
    /// Where each step's metrics go, once [`HiroPpo::record_metrics`] was called.
    metrics: Option<RunMetrics>,
}

const HIGH: &str = "high.";
const LOW: &str = "low.";

fn sub_checkpoint(ck: &Checkpoint, prefix: &str, meta: serde_json::Value) -> Checkpoint {
    let tensors = ck
        .tensors
        .iter()
        .filter_map(|t| t.name.strip_prefix(prefix).map(|n| devvfs_nets::safetensors::NamedTensor { name: n.to_string(), ..t.clone() }))
        .collect();
    Checkpoint { tensors, meta }
}

impl HiroPpo {
    /// `run.num_envs` environments from `make`, reset with seeds `run.seed + i`. Observation
    /// normalisation (`run.normalize_obs`) applies to the observation part of both levels'
    /// inputs, not to goals, which stay in raw units; reward scaling is not supported.
    pub fn new(make: impl FnMut() -> std::result::Result<Box<dyn Env>, EnvError>, config: HiroConfig, run: RunConfig) -> Result<Self> {
        config.validate()?;
        run.validate()?;
        if run.normalize_reward {
            return Err(LearnerError::Config { field: "normalize_reward", value: "true".into(), allowed: "false (HIRO-PPO trains on raw rewards)" });
        }
        let mut env = VecEnv::from_fn(run.num_envs, make)?;
        let obs_space = env.observation_space().clone();
        let d = env.obs_dim();
        if !matches!(obs_space, Space::Box { .. }) || config.goal_dim > d {
            return Err(LearnerError::Config { field: "goal_dim", value: config.goal_dim.to_string(), allowed: "at most the width of a Box observation space" });
        }
        let raw_obs = env.reset(Some(run.seed))?.to_vec();
        let goal_space = Space::Box { low: config.goal_low.clone(), high: config.goal_high.clone() };
        let Space::Box { low: ol, high: oh } = &obs_space else { unreachable!("checked above") };
        let (mut ll, mut lh) = (ol.clone(), oh.clone());
        ll.extend(std::iter::repeat_n(f32::NEG_INFINITY, config.goal_dim));
        lh.extend(std::iter::repeat_n(f32::INFINITY, config.goal_dim));
        let low = Ppo::new(config.low.clone(), Space::Box { low: ll, high: lh }, env.action_space().clone(), run.seed)?;
        let high = Ppo::new(config.high.clone(), obs_space.clone(), goal_space.clone(), run.seed.wrapping_add(0x4849_524f))?;
        let mut obs_norm = run.normalize_obs.then(|| RunningMeanStd::new(d));
        if let Some(n) = obs_norm.as_mut() {
            n.update(&raw_obs)?;
        }
        Ok(HiroPpo {
            logs_torso_height: metrics::logs_torso_height(env.env(0).id()),
            rng: Rng::derive(run.seed, 0x4849_524f),
            episodes: EpisodeWindow::new(run.num_envs),
            steps: 0,
            updates: 0,
            config,
            run,
            high,
            low,
            env,
            goal_space,
            obs_norm,
            raw_obs,
            device: devvfs_nets::inference_device(),
            metrics: None,
        })
    }

    /// From now on every [`step`](Self::step) writes its metrics row into `out/metrics/`
    /// (what it holds beyond the current step is dropped).
    pub fn record_metrics(&mut self, out: &std::path::Path) -> Result<()> {
        self.metrics = Some(RunMetrics::open(out, self.steps, self.updates)?);
        Ok(())
    }

    pub fn obs_norm(&self) -> Option<&RunningMeanStd> {
        self.obs_norm.as_ref()
    }
    pub fn steps(&self) -> u64 {
        self.steps
    }
    pub fn updates(&self) -> u64 {
        self.updates
    }
    pub fn total_updates(&self) -> u64 {
        updates_in(self.run.total_timesteps, self.config.rollout_length, self.run.num_envs)
    }
    pub fn done(&self) -> bool {
        self.updates >= self.total_updates()
    }
    /// Mean extrinsic return of the last (up to) 100 finished episodes.
    pub fn mean_recent_return(&self) -> Option<f64> {
        self.episodes.mean_recent_return()
    }

    fn normalized(&self, raw: &[f32]) -> Vec<f32> {
        let mut x = raw.to_vec();
        if let Some(n) = &self.obs_norm {
            n.normalize(&mut x);
        }
        x
    }

    /// Collects one rollout of both levels and updates each once.
    pub fn step(&mut self) -> Result<HiroProgress> {
        let (lo, hi, mean_low_reward, (z_sum, z_n)) = self.collect()?;
        let low = self.low.update(&lo)?;
        let high = self.high.update(&hi)?;
        self.updates += 1;
        let p = HiroProgress {
            update: self.updates,
            steps: self.steps,
            episodes: self.episodes.episodes,
            mean_return: self.mean_recent_return(),
            mean_low_reward,
            proposals: hi.num_steps,
            torso_height: (self.logs_torso_height && z_n > 0).then(|| z_sum / z_n as f64),
            low,
            high,
        };
        if let Some(m) = self.metrics.as_mut() {
            m.write(p.steps, p.update, &p.metrics())?;
        }
        Ok(p)
    }

    /// Trains until `run.total_timesteps`, reporting every `report_every` updates.
    pub fn run(&mut self, report_every: u64, report: impl FnMut(&HiroProgress)) -> Result<()> {
        run_loop(self, "hiro-ppo", Self::done, Self::step, report_every, report)
    }

    /// One rollout: the low level's batch, the high level's (one concatenated stream) and
    /// the mean low-level reward.
    /// One rollout of both levels, the low level's mean reward, and the sum and count of the
    /// raw observations' first values over its steps ([`metrics::first_column`]).
    fn collect(&mut self) -> Result<(Rollout, Rollout, f64, (f64, usize))> {
        let mut first = (0.0, 0usize);
        let (n, d, gd, c) = (self.env.num_envs(), self.env.obs_dim(), self.config.goal_dim, self.config.reproposal_period);
        let t_len = self.config.rollout_length;
        let ld = d + gd;
        let total = n * t_len;
        let lo_policy = self.low.policy();
        let hi_policy = self.high.policy();
        let mut lo = Rollout {
            num_envs: n,
            num_steps: t_len,
            obs_dim: ld,
            obs: Vec::with_capacity(total * ld),
            actions: Actions::Continuous(Vec::new()),
            log_probs: Vec::with_capacity(total),
            values: Vec::with_capacity(total),
            rewards: Vec::with_capacity(total),
            terminated: Vec::with_capacity(total),
            truncated: Vec::with_capacity(total),
            truncation_values: vec![0.0; total],
            last_values: Vec::new(),
            policy_version: self.low.state().policy_version,
            intrinsic: None,
        };
        // A Box action space: a Gaussian low level (its sample clipped to the bounds); a
        // Discrete one: a categorical low level over the actions.
        let mut lo_actions = match self.env.action_space() {
            Space::Discrete { .. } => Actions::Discrete(Vec::with_capacity(total)),
            Space::Box { .. } => Actions::Continuous(Vec::with_capacity(total * self.env.action_space().flat_dim())),
        };
        let mut goals = vec![0.0f32; n * gd];
        let mut open: Vec<Option<Segment>> = vec![None; n];
        let mut done_segments: Vec<Vec<Segment>> = vec![Vec::new(); n];
        let mut clipped = Vec::new();
        let mut low_reward_sum = 0.0f64;
        for t in 0..t_len {
            let obs = self.normalized(&self.raw_obs);
            // New proposals where a segment is due.
            let due: Vec<usize> = (0..n).filter(|&i| open[i].is_none()).collect();
            if !due.is_empty() {
                let mut x = Vec::with_capacity(due.len() * d);
                for &i in &due {
                    x.extend_from_slice(&obs[i * d..(i + 1) * d]);
                }
                let out = hi_policy.act(&x, &mut self.rng, false, true, &self.device)?;
                let Actions::Continuous(a) = &out.actions else {
                    return Err(LearnerError::Rollout("the high level must act goals (a Box action)".into()));
                };
                clip_to(&self.goal_space, a, &mut clipped);
                for (j, &i) in due.iter().enumerate() {
                    goals[i * gd..(i + 1) * gd].copy_from_slice(&clipped[j * gd..(j + 1) * gd]);
                    open[i] = Some(Segment {
                        obs: x[j * d..(j + 1) * d].to_vec(),
                        action: a[j * gd..(j + 1) * gd].to_vec(),
                        log_prob: out.log_probs[j],
                        value: out.values[j],
                        ..Default::default()
                    });
                }
            }
            // The low level acts on [obs, goal].
            let mut x = Vec::with_capacity(n * ld);
            for i in 0..n {
                x.extend_from_slice(&obs[i * d..(i + 1) * d]);
                x.extend_from_slice(&goals[i * gd..(i + 1) * gd]);
            }
            let out = lo_policy.act(&x, &mut self.rng, false, true, &self.device)?;
            lo.obs.extend_from_slice(&x);
            lo.log_probs.extend_from_slice(&out.log_probs);
            lo.values.extend_from_slice(&out.values);
            let before = self.raw_obs.clone();
            record_and_step(&mut self.env, &out.actions, &mut lo_actions, &mut clipped)?;
            self.steps += n as u64;
            let (rew, term, trunc) = (self.env.rewards().to_vec(), self.env.terminated().to_vec(), self.env.truncated().to_vec());
            let last = t + 1 == t_len;
            // Inputs whose values bootstrap a cut: (env, low-level input) and (env, high-level input).
            let mut lo_boot: Vec<(usize, Vec<f32>)> = Vec::new();
            let mut hi_boot: Vec<(usize, Vec<f32>)> = Vec::new();
            for i in 0..n {
                let done = term[i] || trunc[i];
                let next_raw = if done { &self.env.final_obs()[i * d..(i + 1) * d] } else { &self.env.obs()[i * d..(i + 1) * d] };
                // h(s, g, s') = s[:d] + g - s'[:d]; r_lo = -||h||.
                let mut dist2 = 0.0f64;
                for j in 0..gd {
                    let h = before[i * d + j] + goals[i * gd + j] - next_raw[j];
                    goals[i * gd + j] = h;
                    dist2 += (h as f64) * (h as f64);
                }
                let r_lo = -dist2.sqrt();
                low_reward_sum += r_lo;
                lo.rewards.push(r_lo as f32);
                let seg = open[i].as_mut().ok_or_else(|| LearnerError::Rollout("internal: no open segment".into()))?;
                seg.reward += rew[i];
                seg.len += 1;
                let seg_end = done || seg.len >= c || last;
                // With `low_terminal_on_termination` off, an episode's termination is only the
                // low level's truncation (goal pursuit has no terminal state).
                let lo_term = term[i] && self.config.low_terminal_on_termination;
                lo.terminated.push(lo_term);
                // A segment's end is the low level's truncation (the last step of the rollout
                // bootstraps through `last_values` instead).
                let lo_trunc = !lo_term && (done || (seg_end && !last));
                lo.truncated.push(lo_trunc);
                if lo_trunc {
                    let mut inp = self.normalized(next_raw);
                    inp.extend_from_slice(&goals[i * gd..(i + 1) * gd]);
                    lo_boot.push((i, inp));
                }
                self.episodes.step(i, rew[i], done);
                if seg_end {
                    let mut seg = open[i].take().ok_or_else(|| LearnerError::Rollout("internal: no open segment".into()))?;
                    seg.terminated = term[i];
                    // Bootstrap where the episode was truncated or the stream of this
                    // environment ends with the rollout.
                    seg.truncated = !term[i] && (trunc[i] || last);
                    if seg.truncated {
                        hi_boot.push((i, self.normalized(next_raw)));
                    }
                    done_segments[i].push(seg);
                }
            }
            if !lo_boot.is_empty() {
                let x: Vec<f32> = lo_boot.iter().flat_map(|(_, v)| v.iter().copied()).collect();
                let v = lo_policy.values(&x, &self.device)?;
                for (j, (i, _)) in lo_boot.iter().enumerate() {
                    lo.truncation_values[t * n + i] = v[j];
                }
            }
            if !hi_boot.is_empty() {
                let x: Vec<f32> = hi_boot.iter().flat_map(|(_, v)| v.iter().copied()).collect();
                let v = hi_policy.values(&x, &self.device)?;
                for (j, (i, _)) in hi_boot.iter().enumerate() {
                    if let Some(seg) = done_segments[*i].last_mut() {
                        seg.truncation_value = v[j];
                    }
                }
            }
            self.raw_obs.copy_from_slice(self.env.obs());
            let (sum, count) = metrics::first_column(&self.raw_obs, d);
            first = (first.0 + sum, first.1 + count);
            if let Some(nm) = self.obs_norm.as_mut() {
                nm.update(&self.raw_obs)?;
            }
        }
        // The low level's last step bootstraps from V_lo(s_T, g carried).
        let obs = self.normalized(&self.raw_obs);
        let mut x = Vec::with_capacity(n * ld);
        for i in 0..n {
            x.extend_from_slice(&obs[i * d..(i + 1) * d]);
            x.extend_from_slice(&goals[i * gd..(i + 1) * gd]);
        }
        lo.last_values = lo_policy.values(&x, &self.device)?;
        lo.actions = lo_actions;
        // The high level's batch: each environment's segments in order, one stream.
        let segs: Vec<Segment> = done_segments.into_iter().flatten().collect();
        let m = segs.len();
        let hi = Rollout {
            num_envs: 1,
            num_steps: m,
            obs_dim: d,
            obs: segs.iter().flat_map(|s| s.obs.iter().copied()).collect(),
            actions: Actions::Continuous(segs.iter().flat_map(|s| s.action.iter().copied()).collect()),
            log_probs: segs.iter().map(|s| s.log_prob).collect(),
            values: segs.iter().map(|s| s.value).collect(),
            rewards: segs.iter().map(|s| s.reward as f32).collect(),
            terminated: segs.iter().map(|s| s.terminated).collect(),
            truncated: segs.iter().map(|s| s.truncated).collect(),
            truncation_values: segs.iter().map(|s| s.truncation_value).collect(),
            last_values: vec![0.0],
            policy_version: self.high.state().policy_version,
            intrinsic: None,
        };
        Ok((lo, hi, low_reward_sum / total as f64, first))
    }

    /// Both levels, the normaliser and the runner state, ready to save.
    pub fn checkpoint(&self) -> Result<Checkpoint> {
        let hc = self.high.checkpoint(serde_json::Value::Null)?;
        let lc = self.low.checkpoint(serde_json::Value::Null)?;
        let mut tensors = Vec::new();
        for (prefix, ck) in [(HIGH, &hc), (LOW, &lc)] {
            tensors.extend(ck.tensors.iter().map(|t| devvfs_nets::safetensors::NamedTensor { name: format!("{prefix}{}", t.name), ..t.clone() }));
        }
        let mut ck = Checkpoint { tensors, meta: serde_json::Value::Null };
        if let Some(n) = &self.obs_norm {
            ck.add_normalizer("obs_norm.", n);
        }
        let runner = HiroRunnerState {
            env_states: (0..self.env.num_envs()).map(|i| EnvStateJson::from(&self.env.env(i).state())).collect(),
            raw_obs: self.raw_obs.clone(),
            rng: self.rng.state(),
            episode_returns: self.episodes.returns.clone(),
            recent_returns: self.episodes.recent.iter().copied().collect(),
            episodes: self.episodes.episodes,
            steps: self.steps,
            updates: self.updates,
        };
        let meta = HiroMeta {
            format: "devvfs".into(),
            format_version: FORMAT_VERSION,
            algorithm: "hiro_ppo".into(),
            hiro: self.config.clone(),
            run: self.run.clone(),
            high: hc.meta,
            low: lc.meta,
            runner,
        };
        ck.meta = serde_json::to_value(meta).map_err(|e| LearnerError::Checkpoint(e.to_string()))?;
        Ok(ck)
    }

    /// A learner continuing exactly where the checkpoint stopped.
    pub fn resume(make: impl FnMut() -> std::result::Result<Box<dyn Env>, EnvError>, ck: &Checkpoint) -> Result<Self> {
        let meta: HiroMeta = serde_json::from_value(ck.meta.clone()).map_err(|e| LearnerError::Checkpoint(format!("meta.json: {e}")))?;
        if meta.algorithm != "hiro_ppo" {
            return Err(LearnerError::Checkpoint(format!("algorithm is {:?}, not \"hiro_ppo\"", meta.algorithm)));
        }
        if meta.format_version != FORMAT_VERSION {
            return Err(LearnerError::Checkpoint(format!("format version {} (this build reads {FORMAT_VERSION})", meta.format_version)));
        }
        let mut h = HiroPpo::new(make, meta.hiro.clone(), meta.run.clone())?;
        let (high, _) = Ppo::from_checkpoint(&sub_checkpoint(ck, HIGH, meta.high.clone()))?;
        let (low, _) = Ppo::from_checkpoint(&sub_checkpoint(ck, LOW, meta.low.clone()))?;
        if high.net_config() != h.high.net_config() || low.net_config() != h.low.net_config() {
            return Err(LearnerError::Checkpoint("the levels' networks do not match the HIRO config and spaces".into()));
        }
        (h.high, h.low) = (high, low);
        let s = &meta.runner;
        let n = h.env.num_envs();
        if s.env_states.len() != n || s.raw_obs.len() != h.raw_obs.len() || s.episode_returns.len() != n {
            return Err(LearnerError::Checkpoint(format!("runner state is for another number of environments (this run has {n})")));
        }
        let mut scratch = vec![0.0f32; h.env.obs_dim()];
        for (i, st) in s.env_states.iter().enumerate() {
            h.env.env_mut(i).set_state(&st.to_sim().map_err(crate::LearnerError::Checkpoint)?, &mut scratch)?;
        }
        h.raw_obs = s.raw_obs.clone();
        if let Some(nm) = h.obs_norm.as_mut() {
            ck.load_normalizer("obs_norm.", nm)?;
        }
        h.rng = Rng::from_state(s.rng);
        h.episodes.returns = s.episode_returns.clone();
        h.episodes.recent = s.recent_returns.iter().copied().collect();
        h.episodes.episodes = s.episodes;
        (h.steps, h.updates) = (s.steps, s.updates);
        Ok(h)
    }
}

/// Steps one environment with a one-row batch of actions: a Discrete index as is, a
/// continuous action clipped to `space` (through the `clipped` scratch buffer).
fn step_one(env: &mut dyn Env, actions: &Actions, space: &Space, clipped: &mut Vec<f32>, obs: &mut [f32]) -> Result<devvfs_envs::Step> {
    Ok(match actions {
        Actions::Discrete(a) => {
            let k = a.first().copied().ok_or_else(|| LearnerError::Rollout("the low level returned no action".into()))?;
            env.step(devvfs_envs::Action::Discrete(k), obs)?
        }
        Actions::Continuous(a) => {
            clip_to(space, a, clipped);
            env.step(devvfs_envs::Action::Continuous(clipped), obs)?
        }
    })
}

impl HiroPpo {
    /// Deterministic evaluation of both levels: `episodes` episodes on fresh environments
    /// seeded `seed, seed + 1, ...`; the high level proposes its mean goal (clipped to the
    /// bounds) every C steps, h carries it between proposals, the low level acts its mean
    /// (Box) or most likely (Discrete) action; observations normalised with the frozen
    /// statistics.
    pub fn evaluate(&self, mut make: impl FnMut() -> std::result::Result<Box<dyn Env>, EnvError>, episodes: usize, seed: u64) -> Result<Vec<crate::runner::EvalEpisode>> {
        let (high, low) = (self.high.policy(), self.low.policy());
        let mut rng = Rng::new(seed);
        let gd = self.config.goal_dim;
        let mut out = Vec::with_capacity(episodes);
        let (mut clipped, mut goal) = (Vec::new(), Vec::new());
        for e in 0..episodes {
            let mut env = make()?;
            let d = env.observation_space().flat_dim();
            if d != self.env.obs_dim() {
                return Err(LearnerError::Config { field: "observation_space", value: format!("{d} values"), allowed: "as wide as the training environment's observations" });
            }
            let space = env.action_space().clone();
            let mut raw = vec![0.0f32; d];
            env.reset(Some(seed + e as u64), &mut raw)?;
            let (mut total, mut length) = (0.0, 0u64);
            loop {
                let x = self.normalized(&raw);
                if length % self.config.reproposal_period as u64 == 0 {
                    let g = high.act(&x, &mut rng, true, false, &self.device)?;
                    let Actions::Continuous(a) = &g.actions else {
                        return Err(LearnerError::Rollout("the high level must act goals (a Box action)".into()));
                    };
                    clip_to(&self.goal_space, a, &mut goal);
                }
                let mut input = x;
                input.extend_from_slice(&goal);
                let act = low.act(&input, &mut rng, true, false, &self.device)?;
                let before = raw.clone();
                let step = step_one(env.as_mut(), &act.actions, &space, &mut clipped, &mut raw)?;
                for j in 0..gd {
                    goal[j] = before[j] + goal[j] - raw[j];
                }
                total += step.reward;
                length += 1;
                if step.terminated || step.truncated {
                    let end = devvfs_envs::spec::EpisodeEnd::of_step(env.as_ref(), &step);
                    out.push(crate::runner::EvalEpisode { total_reward: total, length, end });
                    break;
                }
            }
        }
        Ok(out)
    }
}

/// How well a low level reaches goals: per episode (fresh environment seeded `seed + e`), a
/// goal drawn uniformly from the bounds is pursued deterministically for up to `steps` steps
/// with h carrying it; returns the final distances ||s_0[:d] + g - s_end[:d]||.
pub fn goal_reaching_distances(
    low: &ActorCritic,
    obs_norm: Option<&RunningMeanStd>,
    mut make: impl FnMut() -> std::result::Result<Box<dyn Env>, EnvError>,
    config: &HiroConfig,
    steps: usize,
    episodes: usize,
    seed: u64,
) -> Result<Vec<f64>> {
    config.validate()?;
    let device = devvfs_nets::inference_device();
    let mut rng = Rng::new(seed);
    let gd = config.goal_dim;
    let mut out = Vec::with_capacity(episodes);
    let mut clipped = Vec::new();
    for e in 0..episodes {
        let mut env = make()?;
        let d = env.observation_space().flat_dim();
        if gd > d || low.obs_dim() != d + gd {
            return Err(LearnerError::Config { field: "goal_dim", value: gd.to_string(), allowed: "the low level's goal width, at most the observation width" });
        }
        let space = env.action_space().clone();
        let mut raw = vec![0.0f32; d];
        env.reset(Some(seed + e as u64), &mut raw)?;
        let mut goal: Vec<f32> = (0..gd).map(|j| (config.goal_low[j] as f64 + rng.uniform() * (config.goal_high[j] - config.goal_low[j]) as f64) as f32).collect();
        for _ in 0..steps {
            let mut x = raw.clone();
            if let Some(n) = obs_norm {
                n.normalize(&mut x);
            }
            x.extend_from_slice(&goal);
            let act = low.act(&x, &mut rng, true, false, &device)?;
            let before = raw.clone();
            let st = step_one(env.as_mut(), &act.actions, &space, &mut clipped, &mut raw)?;
            for j in 0..gd {
                goal[j] = before[j] + goal[j] - raw[j];
            }
            if st.terminated || st.truncated {
                break;
            }
        }
        out.push(goal.iter().map(|&g| (g as f64) * (g as f64)).sum::<f64>().sqrt());
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn presets_are_valid_and_bad_values_name_their_field() {
        HiroConfig::lunar_lander().validate().unwrap();
        HiroConfig::humanoid().validate().unwrap();
        let e = HiroConfig { reproposal_period: 0, ..Default::default() }.validate().unwrap_err().to_string();
        assert!(e.contains("`reproposal_period`") && e.contains("1..="), "{e}");
        let e = HiroConfig { goal_low: vec![0.0], ..Default::default() }.validate().unwrap_err().to_string();
        assert!(e.contains("`goal_low`"), "{e}");
        let mut c = HiroConfig::default();
        c.low.network.goal = None;
        assert!(c.validate().unwrap_err().to_string().contains("low.network.goal"));
        let mut c = HiroConfig::default();
        c.high.gamma = 2.0;
        let e = c.validate().unwrap_err().to_string();
        assert!(e.contains("`high`") && e.contains("gamma"), "{e}");
        let c: HiroConfig = serde_json::from_str(r#"{"reproposal_period": 50}"#).unwrap();
        assert_eq!((c.reproposal_period, c.rollout_length), (50, 2048));
    }
}
