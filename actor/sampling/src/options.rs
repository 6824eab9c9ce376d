//! The VFS option layer: frozen PPO skills (actor + critic + observation normaliser, loaded from
//! their checkpoints) turn a task environment into an SMDP environment whose observation is
//! Z(s) = [V_1(s) .. V_K(s)] and whose action is the index of the skill to run for T_option steps.
//!
//! # Semantics of [`OptionEnv`] (an [`Env`], so any runner can step it)
//! - Observation: `Box(K)` (unbounded), `Z(s)[k]` = skill k's critic on the task observation,
//!   after appending skill k's goal vector (goal-conditioned skills) and normalising with skill
//!   k's own statistics, exactly as the skill saw observations in training.
//! - Action: `Discrete(K)`, the skill to execute. The skill's actor then acts (the mode of its
//!   policy by default; sampled with [`OptionConfig::deterministic`] = false) for
//!   `t_option` task steps, or until the task episode terminates or is truncated.
//! - Reward: the option's discounted return `R = sum_{k < tau} gamma^k r_{t+k}`; `tau` (the
//!   option's length, 1..=t_option) is [`OptionEnv::last_tau`] and the `"tau"` entry of
//!   `info()` ([`option_tau`] reads it through `&dyn Env`), so a learner bootstraps with
//!   `gamma^tau`. `terminated` / `truncated` are the task episode's.
//! - A runner that steps option environments through `VecEnv` (and so cannot reach
//!   `last_tau`) can give each one a [`TauLog`]: every option appends its tau there, in step
//!   order.
//! - `state()` / `set_state()` carry the task environment's state plus the skills' sampling
//!   stream, so a restored option environment continues exactly.
//!
//! Per task step the layer allocates only what burn needs for one forward pass (the input
//! tensor's buffer and the output it reads back); observation, input and action buffers are
//! owned and reused.

use std::path::{Path, PathBuf};

use devvfs_nets::burn::tensor::{Device, Tensor, TensorData};
use devvfs_nets::policy::sample_categorical;
use devvfs_nets::{param_infos, set_param_values, ActionSpec, ActorCritic, ActorCriticConfig, Checkpoint, NetsError, Rng, RunningMeanStd};
use serde::{Deserialize, Serialize};

use devvfs_envs::{check_action, check_obs_buffer, Action, Env, EnvError, SimState, Space, Step};

/// The `info()` key under which an [`OptionEnv`] reports the last option's length.
pub const TAU_INFO: &str = "tau";
/// The `info()` key of the last option's skill index.
pub const SKILL_INFO: &str = "skill";
/// The `info()` key of the last option's undiscounted task return.
pub const OPTION_RETURN_INFO: &str = "option_return";

/// The length of the last step of `env` in task steps: the `"tau"` entry of its `info()` (an
/// [`OptionEnv`]'s option length), 1 for environments that report none (primitive steps).
pub fn option_tau(env: &dyn Env) -> u32 {
    env.info().iter().find(|(k, _)| *k == TAU_INFO).map_or(1, |&(_, v)| if v.is_finite() && v >= 1.0 { v.min(u32::MAX as f64) as u32 } else { 1 })
}

/// A shared, append-only record of option lengths (one entry per `step`), for runners that hold
/// option environments only as `dyn Env`.
pub type TauLog = std::sync::Arc<std::sync::Mutex<Vec<u32>>>;

/// Loads every skill of a job spec, in order (skill k is action k).
pub fn load_skills(specs: &[SkillSpec]) -> Result<Vec<Skill>, OptionError> {
    specs.iter().map(Skill::load).collect()
}

/// Errors building skills and option environments.
#[derive(Debug, thiserror::Error)]
pub enum OptionError {
    /// A skill's network or checkpoint could not be used.
    #[error("skill {skill:?}: {source}")]
    Nets { skill: String, source: NetsError },
    /// A skill's checkpoint is not a usable PPO checkpoint.
    #[error("skill {skill:?}: checkpoint {reason}")]
    Checkpoint { skill: String, reason: String },
    /// A skill's spaces do not fit the task environment.
    #[error("skill {skill:?} does not fit task environment {env}: the skill's {what} is {skill_space}, the environment's is {env_space}")]
    Mismatch { skill: String, env: String, what: &'static str, skill_space: String, env_space: String },
    /// An option-layer setting is out of range.
    #[error("invalid option configuration `{field}`: {reason}")]
    Config { field: &'static str, reason: String },
    #[error("environment: {0}")]
    Env(#[from] EnvError),
}

impl From<OptionError> for EnvError {
    fn from(e: OptionError) -> Self {
        match e {
            OptionError::Env(e) => e,
            other => EnvError::Config(other.to_string()),
        }
    }
}

/// Where one skill comes from (a job spec's entry).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SkillSpec {
    pub name: String,
    /// Directory of the skill's PPO checkpoint (`model.safetensors` + `meta.json`).
    pub checkpoint: PathBuf,
    /// Goal vector appended to the task observation for a goal-conditioned skill.
    #[serde(default)]
    pub goal: Option<Vec<f32>>,
}

/// Option-layer settings.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OptionConfig {
    /// Task steps per option (thesis T_option: LunarLander 50/75/100, BipedalWalker
    /// 100/200/250, Humanoid 150).
    pub t_option: u32,
    /// Discount of the option's reward sum (the selector's gamma, per task step).
    pub gamma: f64,
    /// Skills act with the mode of their policy (argmax / Gaussian mean); false: sampled.
    #[serde(default = "yes")]
    pub deterministic: bool,
    /// Seed of the skills' sampling stream (used only when not deterministic).
    #[serde(default)]
    pub seed: u64,
    /// What the selector observes: Z(s) (the thesis's), or the task's own state (the ablation
    /// issue 13 asks for: the same selector without Value Function Spaces).
    #[serde(default, skip_serializing_if = "SelectorObservation::is_vfs")]
    pub observation: SelectorObservation,
}

/// The selector's observation (see [`OptionConfig::observation`]).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SelectorObservation {
    /// Z(s): each skill's value of the task state.
    #[default]
    Vfs,
    /// The task environment's observation s itself.
    State,
}

impl SelectorObservation {
    pub fn is_vfs(&self) -> bool {
        *self == SelectorObservation::Vfs
    }
}

fn yes() -> bool {
    true
}

impl OptionConfig {
    /// Deterministic skills, seed 0.
    pub fn new(t_option: u32, gamma: f64) -> Self {
        OptionConfig { t_option, gamma, deterministic: true, seed: 0, observation: SelectorObservation::Vfs }
    }

    pub fn validate(&self) -> Result<(), OptionError> {
        if self.t_option == 0 || self.t_option > 1 << 24 {
            return Err(OptionError::Config { field: "t_option", reason: format!("{} is outside 1..=16777216", self.t_option) });
        }
        if !(self.gamma > 0.0 && self.gamma <= 1.0) {
            return Err(OptionError::Config { field: "gamma", reason: format!("{} is outside 0 < gamma <= 1", self.gamma) });
        }
        Ok(())
    }
}

/// The part of a PPO checkpoint's `meta.json` a frozen skill needs (the learner's `PpoMeta`
/// and `Trainer::checkpoint` write it).
#[derive(Deserialize)]
struct SkillMeta {
    algorithm: String,
    format_version: u32,
    observation_space: Space,
    action_space: Space,
    net: ActorCriticConfig,
    #[serde(default)]
    obs_norm: Option<NormMeta>,
}

#[derive(Deserialize)]
struct NormMeta {
    clip: f64,
    eps: f64,
}

/// Tensor-name prefix of the observation normaliser in a PPO checkpoint.
pub const OBS_NORM_PREFIX: &str = "obs_norm.";

/// One frozen skill: actor, critic, observation normaliser and goal, on the inference device.
#[derive(Clone, Debug)]
pub struct Skill {
    name: String,
    model: ActorCritic,
    observation_space: Space,
    action_space: Space,
    obs_norm: Option<RunningMeanStd>,
    /// Leading input columns the normaliser covers (the observation, or observation and goal).
    norm_cols: usize,
    goal: Vec<f32>,
    /// Task-observation width (the input without the goal).
    obs_dim: usize,
    log_std: Vec<f32>,
    /// Bounds actions are clipped to (the task environment's Box), once bound to one.
    clip: Option<(Vec<f32>, Vec<f32>)>,
    device: Device,
    input: Vec<f32>,
    action: Vec<f32>,
}

fn read(t: Tensor<2>) -> Result<Vec<f32>, NetsError> {
    t.try_into_data()
        .map_err(|e| NetsError::Backend(format!("{e:?}")))?
        .convert::<f32>()
        .try_into_vec::<f32>()
        .map_err(|e| NetsError::Backend(format!("{e:?}")))
}

/// Parameters of a [`devvfs_nets::Net`] of this shape (weights and biases), in u128 so a
/// hostile config cannot overflow it.
fn net_params(c: &devvfs_nets::NetConfig) -> u128 {
    let layers = |d_in: usize, hidden: &[usize]| -> (u128, u128) {
        let (mut n, mut d) = (0u128, d_in as u128);
        for &h in hidden {
            n += d * h as u128 + h as u128;
            d = h as u128;
        }
        (n, d)
    };
    let goal_dim = c.goal.as_ref().map_or(0, |g| g.dim);
    let (mut n, mut width) = layers(c.input_dim.saturating_sub(goal_dim), &c.hidden);
    if let Some(g) = &c.goal {
        let (gn, gw) = layers(g.dim, &g.hidden);
        n += gn;
        width += gw;
    }
    n + width * c.output_dim as u128 + c.output_dim as u128
}

fn describe(space: &Space) -> String {
    match space {
        Space::Discrete { n } => format!("Discrete({n})"),
        Space::Box { low, .. } => format!("Box({})", low.len()),
    }
}

fn describe_env(space: &Space) -> String {
    match space {
        Space::Discrete { n } => format!("Discrete({n})"),
        Space::Box { low, .. } => format!("Box({})", low.len()),
    }
}

impl Skill {
    /// Loads `spec.checkpoint` (a PPO checkpoint directory).
    pub fn load(spec: &SkillSpec) -> Result<Self, OptionError> {
        Self::load_dir(&spec.name, &spec.checkpoint, spec.goal.clone())
    }

    pub fn load_dir(name: &str, dir: &Path, goal: Option<Vec<f32>>) -> Result<Self, OptionError> {
        let ck = Checkpoint::load(dir).map_err(|source| OptionError::Nets { skill: name.into(), source })?;
        Self::from_checkpoint(name, &ck, goal)
    }

    /// A skill from a PPO checkpoint (weights `actor.*`, `critic.*`, `log_std`; normaliser
    /// `obs_norm.*` when the run normalised observations). `goal` is appended to every task
    /// observation; the network's input is `[observation, goal]`.
    pub fn from_checkpoint(name: &str, ck: &Checkpoint, goal: Option<Vec<f32>>) -> Result<Self, OptionError> {
        let bad = |reason: String| OptionError::Checkpoint { skill: name.into(), reason };
        let nets = |source: NetsError| OptionError::Nets { skill: name.into(), source };
        let meta: SkillMeta = serde_json::from_value(ck.meta.clone()).map_err(|e| bad(format!("meta.json: {e}")))?;
        if meta.algorithm != "ppo" {
            return Err(bad(format!("algorithm is {:?}; a skill is a \"ppo\" checkpoint", meta.algorithm)));
        }
        if meta.format_version != devvfs_nets::checkpoint::FORMAT_VERSION {
            return Err(bad(format!("format version {} (this build reads {})", meta.format_version, devvfs_nets::checkpoint::FORMAT_VERSION)));
        }
        meta.net.validate().map_err(|e| nets(e.into()))?;
        let input_dim = meta.net.obs_dim;
        if meta.observation_space.flat_dim() != input_dim {
            return Err(bad(format!("observation space {} but the network takes {input_dim} inputs", describe(&meta.observation_space))));
        }
        let action_ok = match (&meta.action_space, &meta.net.action) {
            (Space::Discrete { n }, ActionSpec::Discrete { n: m }) => *n as usize == *m,
            (Space::Box { low, .. }, ActionSpec::Gaussian { dim }) => low.len() == *dim,
            _ => false,
        };
        if !action_ok {
            return Err(bad(format!("action space {} does not match the policy head {:?}", describe(&meta.action_space), meta.net.action)));
        }
        let goal = goal.unwrap_or_default();
        if let Some(i) = goal.iter().position(|g| !g.is_finite()) {
            return Err(bad(format!("goal value {i} is {}, not a finite number", goal[i])));
        }
        if let (Some(g), false) = (&meta.net.goal, goal.is_empty()) {
            if g.dim != goal.len() {
                return Err(bad(format!("goal has {} values, the network's goal branch takes {}", goal.len(), g.dim)));
            }
        }
        if goal.len() >= input_dim {
            return Err(bad(format!("goal has {} values, the network takes only {input_dim} inputs in all", goal.len())));
        }
        let obs_dim = input_dim - goal.len();
        // Refuse a config larger than the weights the file holds before allocating it.
        // Only a Gaussian head has parameters besides the nets (its log_std); a Discrete one has none.
        let log_std_params = match meta.net.action {
            ActionSpec::Gaussian { dim } => dim as u128,
            ActionSpec::Discrete { .. } => 0,
        };
        let needed = net_params(&meta.net.actor_net()) + net_params(&meta.net.critic_net()) + log_std_params;
        let held: u128 = ck.tensors.iter().filter(|t| !t.name.starts_with("optim.")).map(|t| t.shape.iter().map(|&d| d as u128).product::<u128>()).sum();
        if needed > held {
            return Err(bad(format!("the network config needs {needed} parameters, the weights hold {held} values")));
        }
        let device = devvfs_nets::inference_device();
        let model = ActorCritic::new(&meta.net, 0, &device).map_err(nets)?;
        let values = ck.import_params("", &param_infos(&model)).map_err(nets)?;
        let model = set_param_values(model, &values, &device).map_err(nets)?;
        let log_std = match &model.log_std {
            Some(p) => {
                let v = p.val();
                read(v.unsqueeze_dim::<2>(0)).map_err(nets)?
            }
            None => Vec::new(),
        };
        let (obs_norm, norm_cols) = if ck.tensors.iter().any(|t| t.name == format!("{OBS_NORM_PREFIX}mean")) {
            let len = ck.tensor(&format!("{OBS_NORM_PREFIX}mean")).map_err(nets)?.shape.iter().product::<usize>();
            if len != input_dim && len != obs_dim {
                return Err(bad(format!("normaliser covers {len} columns; the network takes {input_dim} ({obs_dim} observation + {} goal)", goal.len())));
            }
            let mut n = RunningMeanStd::new(len);
            if let Some(m) = &meta.obs_norm {
                if !(m.clip.is_finite() && m.clip > 0.0 && m.eps.is_finite() && m.eps >= 0.0) {
                    return Err(bad(format!("obs_norm clip {} / eps {} are not usable", m.clip, m.eps)));
                }
                n.clip = m.clip;
                n.eps = m.eps;
            }
            ck.load_normalizer(OBS_NORM_PREFIX, &mut n).map_err(nets)?;
            if n.mean.iter().chain(&n.var).any(|x| !x.is_finite()) || n.var.iter().any(|&v| v < 0.0) {
                return Err(bad("normaliser statistics are not finite, non-negative variances".into()));
            }
            (Some(n), len)
        } else {
            (None, 0)
        };
        let action_width = meta.net.action.param_dim();
        let mut input = vec![0.0; input_dim];
        input[obs_dim..].copy_from_slice(&goal);
        Ok(Skill {
            name: name.into(),
            model,
            observation_space: meta.observation_space,
            action_space: meta.action_space,
            obs_norm,
            norm_cols,
            goal,
            obs_dim,
            log_std,
            clip: None,
            device,
            input,
            action: vec![0.0; action_width],
        })
    }

    pub fn name(&self) -> &str {
        &self.name
    }
    /// Width of the task observation this skill reads (its input without the goal).
    pub fn obs_dim(&self) -> usize {
        self.obs_dim
    }
    pub fn goal(&self) -> &[f32] {
        &self.goal
    }
    pub fn obs_norm(&self) -> Option<&RunningMeanStd> {
        self.obs_norm.as_ref()
    }
    /// The network (inference device).
    pub fn model(&self) -> &ActorCritic {
        &self.model
    }
    /// The network's input space as the checkpoint recorded it.
    pub fn observation_space(&self) -> &Space {
        &self.observation_space
    }
    pub fn action_space(&self) -> &Space {
        &self.action_space
    }

    /// Checks that the skill reads `env`'s observations and acts in its action space, and
    /// binds its actions to that space's bounds.
    pub fn bind(&mut self, env: &dyn Env) -> Result<(), OptionError> {
        let mismatch = |what, skill_space: String, env_space: String| OptionError::Mismatch {
            skill: self.name.clone(),
            env: env.id().to_string(),
            what,
            skill_space,
            env_space,
        };
        let env_obs = env.observation_space();
        if !matches!(env_obs, Space::Box { .. }) || env_obs.flat_dim() != self.obs_dim {
            let skill_space = if self.goal.is_empty() {
                describe(&self.observation_space)
            } else {
                format!("{} ({} observation + {} goal)", describe(&self.observation_space), self.obs_dim, self.goal.len())
            };
            return Err(mismatch("observation space", skill_space, describe_env(env_obs)));
        }
        let fits = match (&self.action_space, env.action_space()) {
            (Space::Discrete { n }, Space::Discrete { n: m }) => n == m,
            (Space::Box { low, .. }, Space::Box { low: l2, .. }) => low.len() == l2.len(),
            _ => false,
        };
        if !fits {
            return Err(mismatch("action space", describe(&self.action_space), describe_env(env.action_space())));
        }
        self.clip = match env.action_space() {
            Space::Box { low, high } => Some((low.clone(), high.clone())),
            Space::Discrete { .. } => None,
        };
        Ok(())
    }

    /// The network input for task observation `raw`: `[raw, goal]`, normalised with the
    /// skill's statistics (what its actor and critic see).
    pub fn network_input(&mut self, raw: &[f32]) -> Result<&[f32], NetsError> {
        if raw.len() != self.obs_dim {
            return Err(NetsError::Shape { what: format!("skill {:?} observation", self.name), expected: self.obs_dim.to_string(), got: raw.len().to_string() });
        }
        self.input[..self.obs_dim].copy_from_slice(raw);
        self.input[self.obs_dim..].copy_from_slice(&self.goal);
        if let Some(n) = &self.obs_norm {
            n.normalize(&mut self.input[..self.norm_cols]);
        }
        Ok(&self.input)
    }

    fn input_tensor(&mut self, raw: &[f32]) -> Result<Tensor<2>, NetsError> {
        let d = self.input.len();
        let x = self.network_input(raw)?.to_vec();
        Ok(Tensor::from_data(TensorData::new(x, [1, d]), &self.device))
    }

    /// V(s): the critic's (first) output for task observation `raw`.
    pub fn value(&mut self, raw: &[f32]) -> Result<f32, NetsError> {
        let x = self.input_tensor(raw)?;
        let v = read(self.model.critic.forward(x))?;
        v.first().copied().ok_or_else(|| NetsError::Backend("critic returned no value".into()))
    }

    /// The skill's action for task observation `raw`: the policy's mode when `deterministic`,
    /// else a sample from `rng`; Box actions clipped to the bound environment's bounds.
    pub fn act<'s>(&'s mut self, raw: &[f32], rng: &mut Rng, deterministic: bool) -> Result<Action<'s>, NetsError> {
        let x = self.input_tensor(raw)?;
        let out = read(self.model.actor.forward(x))?;
        match self.model.action {
            ActionSpec::Discrete { n } => {
                let row = out.get(..n).ok_or_else(|| NetsError::Backend("actor returned too few logits".into()))?;
                Ok(Action::Discrete(sample_categorical(row, rng, deterministic).0 as u32))
            }
            ActionSpec::Gaussian { dim } => {
                if out.len() < dim || self.log_std.len() != dim {
                    return Err(NetsError::Backend("actor returned too few means".into()));
                }
                for j in 0..dim {
                    let eps = if deterministic { 0.0 } else { rng.normal() };
                    let mut a = (out[j] as f64 + (self.log_std[j] as f64).exp() * eps) as f32;
                    if let Some((low, high)) = &self.clip {
                        a = a.clamp(low[j], high[j]);
                    }
                    self.action[j] = a;
                }
                Ok(Action::Continuous(&self.action))
            }
        }
    }
}

/// What the last option did.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct OptionOutcome {
    pub skill: u32,
    /// Task steps the option ran (0 before the first option).
    pub tau: u32,
    /// `sum_{k < tau} gamma^k r_{t+k}`.
    pub reward: f64,
    /// `sum_{k < tau} r_{t+k}` (undiscounted, for episode returns).
    pub task_return: f64,
    pub terminated: bool,
    pub truncated: bool,
}

/// A task environment seen through K frozen skills (see the module docs).
pub struct OptionEnv {
    id: String,
    inner: Box<dyn Env>,
    skills: Vec<Skill>,
    config: OptionConfig,
    observation_space: Space,
    action_space: Space,
    raw: Vec<f32>,
    rng: Rng,
    last: OptionOutcome,
    ready: bool,
    tau_log: Option<TauLog>,
}

/// Values `OptionEnv::state` appends to the task environment's state data: the skills'
/// sampling stream (4 words as 8 exact 32-bit halves) and the last option's tau.
const STATE_TAIL: usize = 9;

fn skill_error(skill: &Skill, e: NetsError) -> EnvError {
    EnvError::State(format!("skill {:?}: {e}", skill.name))
}

impl OptionEnv {
    /// `inner` (the task environment, with its time limit) seen through `skills`; every skill
    /// must read `inner`'s observations and act in its action space.
    pub fn new(inner: Box<dyn Env>, mut skills: Vec<Skill>, config: OptionConfig) -> Result<Self, OptionError> {
        config.validate()?;
        if skills.is_empty() || skills.len() > u32::MAX as usize {
            return Err(OptionError::Config { field: "skills", reason: "an option layer needs at least one skill".into() });
        }
        for s in &mut skills {
            s.bind(inner.as_ref())?;
        }
        let k = skills.len();
        let raw = vec![0.0; inner.observation_space().flat_dim()];
        let observation_space = match config.observation {
            SelectorObservation::Vfs => Space::uniform_box(k, f32::NEG_INFINITY, f32::INFINITY),
            SelectorObservation::State => inner.observation_space().clone(),
        };
        Ok(OptionEnv {
            id: format!("Options({})", inner.id()),
            rng: Rng::derive(config.seed, 0x4f50_5449),
            inner,
            skills,
            config,
            observation_space,
            action_space: Space::Discrete { n: k as u32 },
            raw,
            last: OptionOutcome::default(),
            ready: false,
            tau_log: None,
        })
    }

    pub fn num_skills(&self) -> usize {
        self.skills.len()
    }
    pub fn skills(&self) -> &[Skill] {
        &self.skills
    }
    pub fn config(&self) -> &OptionConfig {
        &self.config
    }
    /// The task environment.
    pub fn inner(&self) -> &dyn Env {
        self.inner.as_ref()
    }
    /// The task environment's current observation (s, of which the observation is Z(s)).
    pub fn task_obs(&self) -> &[f32] {
        &self.raw
    }
    /// Length in task steps of the last option (0 before the first).
    pub fn last_tau(&self) -> u32 {
        self.last.tau
    }
    pub fn last_option(&self) -> &OptionOutcome {
        &self.last
    }
    /// From now on every option appends its tau to `log`.
    pub fn log_taus_to(&mut self, log: TauLog) {
        self.tau_log = Some(log);
    }

    /// Z(s) for an arbitrary task observation `task_obs`, into `out` (K values).
    pub fn values(&mut self, task_obs: &[f32], out: &mut [f32]) -> Result<(), EnvError> {
        if out.len() != self.skills.len() {
            return Err(EnvError::State(format!("Z(s) has {} values, the buffer {}", self.skills.len(), out.len())));
        }
        for (z, s) in out.iter_mut().zip(&mut self.skills) {
            *z = s.value(task_obs).map_err(|e| skill_error(s, e))?;
        }
        Ok(())
    }

    /// The selector's observation of the current task state: Z(s), or s itself.
    fn write_values(&mut self, out: &mut [f32]) -> Result<(), EnvError> {
        if self.config.observation == SelectorObservation::State {
            out.copy_from_slice(&self.raw);
            return Ok(());
        }
        for (z, s) in out.iter_mut().zip(&mut self.skills) {
            *z = s.value(&self.raw).map_err(|e| skill_error(s, e))?;
        }
        Ok(())
    }
}

impl Env for OptionEnv {
    fn id(&self) -> &str {
        &self.id
    }
    fn observation_space(&self) -> &Space {
        &self.observation_space
    }
    fn action_space(&self) -> &Space {
        &self.action_space
    }

    fn reset(&mut self, seed: Option<u64>, obs: &mut [f32]) -> Result<(), EnvError> {
        check_obs_buffer(&self.observation_space, obs)?;
        self.inner.reset(seed, &mut self.raw)?;
        self.ready = true;
        self.write_values(obs)
    }

    /// Runs skill `action` for up to `t_option` task steps.
    fn step(&mut self, action: Action<'_>, obs: &mut [f32]) -> Result<Step, EnvError> {
        check_action(&self.action_space, action)?;
        check_obs_buffer(&self.observation_space, obs)?;
        if !self.ready {
            return Err(EnvError::NotReset);
        }
        let Action::Discrete(k) = action else {
            return Err(EnvError::ActionKind { expected: "discrete", got: "continuous" });
        };
        let gamma = self.config.gamma;
        let mut out = OptionOutcome { skill: k, ..OptionOutcome::default() };
        let mut discount = 1.0;
        while out.tau < self.config.t_option {
            let skill = &mut self.skills[k as usize];
            let a = match skill.act(&self.raw, &mut self.rng, self.config.deterministic) {
                Ok(a) => a,
                Err(e) => return Err(EnvError::State(format!("skill {:?}: {e}", self.skills[k as usize].name))),
            };
            let step = self.inner.step(a, &mut self.raw)?;
            out.reward += discount * step.reward;
            out.task_return += step.reward;
            discount *= gamma;
            out.tau += 1;
            if step.terminated || step.truncated {
                out.terminated = step.terminated;
                out.truncated = step.truncated;
                break;
            }
        }
        self.last = out;
        if let Some(log) = &self.tau_log {
            log.lock().map_err(|_| EnvError::State("the tau log's lock is poisoned".into()))?.push(out.tau);
        }
        self.write_values(obs)?;
        Ok(Step { reward: out.reward, terminated: out.terminated, truncated: out.truncated })
    }

    /// `tau`, `skill` and `option_return` (undiscounted) of the last option.
    fn info(&self) -> Vec<(&'static str, f64)> {
        vec![(TAU_INFO, self.last.tau as f64), (SKILL_INFO, self.last.skill as f64), (OPTION_RETURN_INFO, self.last.task_return)]
    }

    fn render(&self) -> Option<devvfs_core::canvas::Canvas> {
        self.inner.render()
    }

    /// The task environment's state, its id replaced by this layer's, with [`STATE_TAIL`]
    /// values appended (the skills' sampling stream and the last tau).
    fn state(&self) -> SimState {
        let inner = self.inner.state();
        let mut data = inner.data;
        for w in self.rng.state() {
            data.push((w >> 32) as f64);
            data.push((w & 0xffff_ffff) as f64);
        }
        data.push(self.last.tau as f64);
        SimState { env_id: self.id.clone(), data, rng: inner.rng, elapsed_steps: inner.elapsed_steps }
    }

    fn set_state(&mut self, state: &SimState, obs: &mut [f32]) -> Result<(), EnvError> {
        check_obs_buffer(&self.observation_space, obs)?;
        if state.env_id != self.id {
            return Err(EnvError::State(format!("state is of {:?}, this environment is {:?}", state.env_id, self.id)));
        }
        let n = state.data.len();
        if n < STATE_TAIL {
            return Err(EnvError::State(format!("option-layer state has {n} values, fewer than its {STATE_TAIL} own")));
        }
        let (head, tail) = state.data.split_at(n - STATE_TAIL);
        let mut words = [0u64; 4];
        for (i, w) in words.iter_mut().enumerate() {
            let (hi, lo) = (tail[2 * i], tail[2 * i + 1]);
            let ok = |x: f64| x.is_finite() && x >= 0.0 && x <= u32::MAX as f64 && x.fract() == 0.0;
            if !ok(hi) || !ok(lo) {
                return Err(EnvError::State("option-layer rng words are not 32-bit integers".into()));
            }
            *w = ((hi as u64) << 32) | lo as u64;
        }
        let tau = tail[8];
        if !(tau.is_finite() && tau >= 0.0 && tau <= self.config.t_option as f64) {
            return Err(EnvError::State(format!("option-layer tau {tau} is outside 0..={}", self.config.t_option)));
        }
        let inner = SimState { env_id: self.inner.id().to_string(), data: head.to_vec(), rng: state.rng, elapsed_steps: state.elapsed_steps };
        self.inner.set_state(&inner, &mut self.raw)?;
        self.rng = Rng::from_state(words);
        self.last = OptionOutcome { tau: tau as u32, ..OptionOutcome::default() };
        self.ready = true;
        self.write_values(obs)
    }
}
