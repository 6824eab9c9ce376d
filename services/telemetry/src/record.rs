//! MCAP recordings of evaluation episodes, one message per environment step, JSON-encoded with
//! `jsonschema` schemas (Foxglove opens them; zstd chunks).
//!
//! # Topics
//! | topic | schema | messages |
//! |---|---|---|
//! | `/episode/meta` | `devvfs.EpisodeMeta` | one: [`RecordingMeta`] (env id and config, seed, policy checkpoint, devvfs version, spaces) |
//! | `/episode/reset` | `devvfs.EpisodeReset` | one: the first observation and simulator state ([`ResetRecord`]) |
//! | `/episode/step` | `devvfs.EpisodeStep` | per step t = 1, 2, ...: action, reward, terminated/truncated, the observation and state after the step, `info()`, and for selector episodes the active skill and the VFS values Z(s) before the step ([`StepRecord`]) |
//! | `/episode/summary` | `devvfs.EpisodeSummary` | one, last: steps, return, how it ended; a recording without it did not finish |
//!
//! The metadata also goes into an MCAP `Metadata` record named `devvfs.recording` (string
//! values). Log times are the episode's simulated time (`t * dt`) after the recording's start
//! on the wall clock. Floats that are not finite are the strings `"NaN"`, `"inf"`, `"-inf"`
//! (see the json module); random-stream words, 128-bit, are decimal strings.
//!
//! [`record_episode`] runs one deterministic evaluation episode of a PPO checkpoint (the
//! actor's mode: argmax, or the Gaussian mean clipped to the action bounds, through
//! `devvfs_sampling::options::Skill`, the loader the option layer uses) and records it. Selector
//! episodes, whose loop belongs to the option layer, record per task step with the active
//! skill and Z(s) through [`TaskRecording`] (a task environment that records itself inside
//! the `OptionEnv`), or through [`EpisodeRecorder`] directly. [`read_recording`] reads a file back, with typed
//! errors for a corrupt, truncated or foreign file.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use devvfs_envs::{registry, Action, Env, SimState, Space, Step};
use devvfs_sampling::options::Skill;
use devvfs_nets::Rng;
use serde::{Deserialize, Serialize};

use crate::error::{io, Result, TelemetryError};
use crate::json;

pub const FORMAT: &str = "devvfs.episode";
pub const FORMAT_VERSION: u32 = 1;
pub const TOPIC_META: &str = "/episode/meta";
pub const TOPIC_RESET: &str = "/episode/reset";
pub const TOPIC_STEP: &str = "/episode/step";
pub const TOPIC_SUMMARY: &str = "/episode/summary";
/// Name of the MCAP metadata record.
pub const METADATA_NAME: &str = "devvfs.recording";

/// What a recording is of.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RecordingMeta {
    pub format: String,
    pub format_version: u32,
    pub devvfs_version: String,
    /// The task environment's Gymnasium id (for selectors too: steps are task steps).
    pub env_id: String,
    /// How the environment was configured (`null`: `gym.make(env_id)` defaults).
    #[serde(default)]
    pub env_config: serde_json::Value,
    /// `Some(s)`: the episode began with `reset(seed = s)` (and nothing after it); `None`: it
    /// began from a state set by the caller (the reset message holds it).
    pub reset_seed: Option<u64>,
    /// The policy's checkpoint directory (the selector's, for selector episodes).
    pub policy: Option<String>,
    /// `"policy"` (one PPO policy), `"selector"` (skills chosen by a selector) or `"hiro"`
    /// (HIRO-PPO's two levels).
    pub kind: String,
    /// Actions were the policy's mode (argmax / mean), not samples.
    pub deterministic: bool,
    /// Skill names, in index order (selector episodes).
    #[serde(default)]
    pub skills: Vec<String>,
    #[serde(default)]
    pub t_option: Option<u32>,
    pub observation_space: Space,
    pub action_space: Space,
    /// Simulated seconds per step.
    pub dt: f64,
    /// Every how many steps the simulator state is recorded (1: every step).
    pub state_every: u32,
    /// Unix time the recording started.
    pub started_unix_s: f64,
}

impl RecordingMeta {
    /// Metadata for an episode of `env` (spaces and dt from it; kind "policy", deterministic,
    /// state every step, started now).
    pub fn new(env: &dyn Env, reset_seed: Option<u64>, policy: Option<&Path>) -> Self {
        RecordingMeta {
            format: FORMAT.into(),
            format_version: FORMAT_VERSION,
            devvfs_version: env!("CARGO_PKG_VERSION").into(),
            env_id: env.id().into(),
            env_config: serde_json::Value::Null,
            reset_seed,
            policy: policy.map(|p| p.display().to_string()),
            kind: "policy".into(),
            deterministic: true,
            skills: Vec::new(),
            t_option: None,
            observation_space: env.observation_space().clone(),
            action_space: env.action_space().clone(),
            dt: env_dt(env.id()),
            state_every: 1,
            started_unix_s: std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map(|d| d.as_secs_f64()).unwrap_or(0.0),
        }
    }
}

/// Simulated seconds per step of a registered environment (its `EnvSpec::dt`; 0.02 for an
/// environment the registry does not know).
pub fn env_dt(env_id: &str) -> f64 {
    registry::spec(env_id).map_or(0.02, |s| s.dt)
}

/// A simulator state (`Env::state()`) as JSON: the one form checkpoints use too.
pub use devvfs_envs::SimStateJson as StateRecord;

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ResetRecord {
    #[serde(with = "json::f32s")]
    pub obs: Vec<f32>,
    pub state: StateRecord,
    #[serde(with = "json::f64_map")]
    pub info: BTreeMap<String, f64>,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct StepRecord {
    /// 1 for the first step.
    pub t: u64,
    /// Discrete: `[index]`; Box: the values given to the environment.
    #[serde(with = "json::f32s")]
    pub action: Vec<f32>,
    #[serde(with = "json::f64_one")]
    pub reward: f64,
    pub terminated: bool,
    pub truncated: bool,
    /// The observation after the step.
    #[serde(with = "json::f32s")]
    pub obs: Vec<f32>,
    /// The state after the step (every `state_every` steps and at the last step).
    pub state: Option<StateRecord>,
    #[serde(with = "json::f64_map")]
    pub info: BTreeMap<String, f64>,
    /// Return so far, this step's reward included.
    #[serde(with = "json::f64_one")]
    pub episode_return: f64,
    /// The skill acting at this step (selector episodes).
    #[serde(default)]
    pub skill: Option<u32>,
    /// Z(s) = [V_1(s) .. V_K(s)] before the step (selector episodes; empty otherwise).
    #[serde(default, with = "json::f32s")]
    pub vfs: Vec<f32>,
    /// The policy's own value V(s) before the step, when known.
    #[serde(default)]
    pub value: Option<f64>,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SummaryRecord {
    pub steps: u64,
    #[serde(with = "json::f64_one")]
    pub episode_return: f64,
    pub terminated: bool,
    pub truncated: bool,
}

/// A whole recording in memory.
#[derive(Clone, Debug, PartialEq)]
pub struct Recording {
    pub meta: RecordingMeta,
    pub reset: ResetRecord,
    pub steps: Vec<StepRecord>,
    pub summary: SummaryRecord,
}

/// What a finished recording holds.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct RecordingSummary {
    pub path: PathBuf,
    pub steps: u64,
    pub episode_return: f64,
    pub terminated: bool,
    pub truncated: bool,
}

const SCHEMA_META: &str = r#"{"title":"devvfs.EpisodeMeta","type":"object","properties":{"format":{"type":"string"},"format_version":{"type":"integer"},"devvfs_version":{"type":"string"},"env_id":{"type":"string"},"env_config":{},"reset_seed":{"type":["integer","null"]},"policy":{"type":["string","null"]},"kind":{"type":"string"},"deterministic":{"type":"boolean"},"skills":{"type":"array","items":{"type":"string"}},"t_option":{"type":["integer","null"]},"observation_space":{"type":"object"},"action_space":{"type":"object"},"dt":{"type":"number"},"state_every":{"type":"integer"},"started_unix_s":{"type":"number"}}}"#;
const NUM: &str = r#"{"type":["number","string"]}"#;

fn state_schema() -> String {
    format!(
        r#"{{"type":["object","null"],"properties":{{"env_id":{{"type":"string"}},"data":{{"type":"array","items":{NUM}}},"rng_state":{{"type":"string"}},"rng_inc":{{"type":"string"}},"rng_buffered_u32":{{"type":["integer","null"]}},"elapsed_steps":{{"type":"integer"}}}}}}"#
    )
}

fn reset_schema() -> String {
    format!(
        r#"{{"title":"devvfs.EpisodeReset","type":"object","properties":{{"obs":{{"type":"array","items":{NUM}}},"state":{},"info":{{"type":"object","additionalProperties":{NUM}}}}}}}"#,
        state_schema()
    )
}

fn step_schema() -> String {
    format!(
        r#"{{"title":"devvfs.EpisodeStep","type":"object","properties":{{"t":{{"type":"integer"}},"action":{{"type":"array","items":{NUM}}},"reward":{NUM},"terminated":{{"type":"boolean"}},"truncated":{{"type":"boolean"}},"obs":{{"type":"array","items":{NUM}}},"state":{},"info":{{"type":"object","additionalProperties":{NUM}}},"episode_return":{NUM},"skill":{{"type":["integer","null"]}},"vfs":{{"type":"array","items":{NUM}}},"value":{{"type":["number","null"]}}}}}}"#,
        state_schema()
    )
}

const SCHEMA_SUMMARY: &str = r#"{"title":"devvfs.EpisodeSummary","type":"object","properties":{"steps":{"type":"integer"},"episode_return":{"type":["number","string"]},"terminated":{"type":"boolean"},"truncated":{"type":"boolean"}}}"#;

/// Writes one episode, message by message (see the module docs for the topics).
pub struct EpisodeRecorder {
    path: PathBuf,
    writer: mcap::Writer<BufWriter<File>>,
    channels: [u16; 4],
    meta: RecordingMeta,
    sequence: u32,
    start_ns: u64,
    dt_ns: u64,
    reset_done: bool,
    steps: u64,
    episode_return: f64,
    last: Option<(bool, bool)>,
}

fn mcap_err(path: &Path) -> impl Fn(mcap::McapError) -> TelemetryError + '_ {
    move |source| TelemetryError::Mcap { path: path.into(), source }
}

fn action_values(action: Action<'_>) -> Vec<f32> {
    match action {
        Action::Discrete(k) => vec![k as f32],
        Action::Continuous(v) => v.to_vec(),
    }
}

fn info_map(env: &dyn Env) -> BTreeMap<String, f64> {
    env.info().into_iter().map(|(k, v)| (k.to_string(), v)).collect()
}

/// What one task step adds besides what the environment reports.
#[derive(Clone, Copy, Debug, Default)]
pub struct StepExtra<'a> {
    pub skill: Option<u32>,
    pub vfs: &'a [f32],
    pub value: Option<f64>,
}

impl EpisodeRecorder {
    /// Creates `path` (and its folder) and writes the metadata.
    pub fn create(path: &Path, meta: RecordingMeta) -> Result<Self> {
        if meta.state_every == 0 {
            return Err(TelemetryError::Usage("state_every must be at least 1".into()));
        }
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(io(dir))?;
        }
        let file = File::create(path).map_err(io(path))?;
        let e = mcap_err(path);
        let mut writer = mcap::WriteOptions::new()
            .compression(Some(mcap::Compression::Zstd))
            .profile("")
            .library(concat!("devvfs-telemetry/", env!("CARGO_PKG_VERSION")))
            .create(BufWriter::new(file))
            .map_err(&e)?;
        let mut channels = [0u16; 4];
        let schemas = [
            ("devvfs.EpisodeMeta", SCHEMA_META.to_string(), TOPIC_META),
            ("devvfs.EpisodeReset", reset_schema(), TOPIC_RESET),
            ("devvfs.EpisodeStep", step_schema(), TOPIC_STEP),
            ("devvfs.EpisodeSummary", SCHEMA_SUMMARY.to_string(), TOPIC_SUMMARY),
        ];
        for (i, (name, schema, topic)) in schemas.iter().enumerate() {
            let sid = writer.add_schema(name, "jsonschema", schema.as_bytes()).map_err(&e)?;
            channels[i] = writer.add_channel(sid, topic, "json", &BTreeMap::new()).map_err(&e)?;
        }
        let meta_json = serde_json::to_value(&meta).map_err(|x| TelemetryError::Usage(format!("metadata: {x}")))?;
        let strings: BTreeMap<String, String> = match &meta_json {
            serde_json::Value::Object(m) => m.iter().map(|(k, v)| (k.clone(), v.as_str().map(str::to_string).unwrap_or_else(|| v.to_string()))).collect(),
            _ => BTreeMap::new(),
        };
        writer.write_metadata(&mcap::records::Metadata { name: METADATA_NAME.into(), metadata: strings }).map_err(&e)?;
        let start_ns = (meta.started_unix_s.max(0.0) * 1e9) as u64;
        let dt_ns = (meta.dt.max(0.0) * 1e9) as u64;
        let mut r = EpisodeRecorder {
            path: path.into(),
            writer,
            channels,
            meta,
            sequence: 0,
            start_ns,
            dt_ns,
            reset_done: false,
            steps: 0,
            episode_return: 0.0,
            last: None,
        };
        let bytes = serde_json::to_vec(&r.meta).map_err(|x| TelemetryError::Usage(format!("metadata: {x}")))?;
        r.put(0, 0, &bytes)?;
        Ok(r)
    }

    pub fn meta(&self) -> &RecordingMeta {
        &self.meta
    }

    fn put(&mut self, channel: usize, t: u64, data: &[u8]) -> Result<()> {
        let time = self.start_ns.saturating_add(t.saturating_mul(self.dt_ns));
        let header = mcap::records::MessageHeader { channel_id: self.channels[channel], sequence: self.sequence, log_time: time, publish_time: time };
        self.sequence = self.sequence.wrapping_add(1);
        self.writer.write_to_known_channel(&header, data).map_err(mcap_err(&self.path))
    }

    fn json<T: Serialize>(&self, v: &T) -> Result<Vec<u8>> {
        serde_json::to_vec(v).map_err(|x| TelemetryError::Usage(format!("{}: {x}", self.path.display())))
    }

    /// Records the episode's start: `env` right after its reset (or set_state) and the
    /// observation it gave.
    pub fn reset(&mut self, env: &dyn Env, obs: &[f32]) -> Result<()> {
        let rec = ResetRecord { obs: obs.to_vec(), state: StateRecord::from(&env.state()), info: info_map(env) };
        self.write_reset(&rec)
    }

    /// Records one step of `env` (called right after `env.step(action)` returned `step` and
    /// wrote `obs`).
    pub fn step(&mut self, env: &dyn Env, action: Action<'_>, step: Step, obs: &[f32], extra: StepExtra<'_>) -> Result<()> {
        let t = self.steps + 1;
        let end = step.terminated || step.truncated;
        let state = (t % self.meta.state_every as u64 == 0 || end).then(|| StateRecord::from(&env.state()));
        let rec = StepRecord {
            t,
            action: action_values(action),
            reward: step.reward,
            terminated: step.terminated,
            truncated: step.truncated,
            obs: obs.to_vec(),
            state,
            info: info_map(env),
            episode_return: self.episode_return + step.reward,
            skill: extra.skill,
            vfs: extra.vfs.to_vec(),
            value: extra.value,
        };
        self.write_step(&rec)
    }

    /// Writes a reset message as given.
    pub fn write_reset(&mut self, rec: &ResetRecord) -> Result<()> {
        if self.reset_done {
            return Err(TelemetryError::Usage("an episode recording has one reset".into()));
        }
        let bytes = self.json(rec)?;
        self.put(1, 0, &bytes)?;
        self.reset_done = true;
        Ok(())
    }

    /// Writes a step message as given (its `t` must be the next step).
    pub fn write_step(&mut self, rec: &StepRecord) -> Result<()> {
        if !self.reset_done {
            return Err(TelemetryError::Usage("record the reset before the first step".into()));
        }
        if rec.t != self.steps + 1 {
            return Err(TelemetryError::Usage(format!("step {} recorded after step {}", rec.t, self.steps)));
        }
        let bytes = self.json(rec)?;
        self.put(2, rec.t, &bytes)?;
        self.steps = rec.t;
        self.episode_return = rec.episode_return;
        self.last = Some((rec.terminated, rec.truncated));
        Ok(())
    }

    /// Writes the summary and closes the file.
    pub fn finish(mut self) -> Result<RecordingSummary> {
        let (terminated, truncated) = self.last.unwrap_or((false, false));
        let s = SummaryRecord { steps: self.steps, episode_return: self.episode_return, terminated, truncated };
        let bytes = self.json(&s)?;
        self.put(3, self.steps, &bytes)?;
        self.writer.finish().map_err(mcap_err(&self.path))?;
        Ok(RecordingSummary { path: self.path.clone(), steps: s.steps, episode_return: s.episode_return, terminated, truncated })
    }
}

/// Writes a whole recording (e.g. an edited copy) to `path`.
pub fn write_recording(path: &Path, rec: &Recording) -> Result<RecordingSummary> {
    let mut w = EpisodeRecorder::create(path, rec.meta.clone())?;
    w.write_reset(&rec.reset)?;
    for s in &rec.steps {
        w.write_step(s)?;
    }
    w.finish()
}

/// What [`record_episode`] records.
#[derive(Clone, Debug)]
pub struct RecordEpisode {
    /// A PPO checkpoint directory (`model.safetensors` + `meta.json`).
    pub checkpoint: PathBuf,
    pub env_id: String,
    pub seed: u64,
    /// The `.mcap` file to write.
    pub out: PathBuf,
    /// Stop after this many steps (the environment's time limit applies anyway).
    pub max_steps: Option<u64>,
    /// Goal vector for a goal-conditioned policy.
    pub goal: Option<Vec<f32>>,
}

/// Runs one deterministic evaluation episode of the checkpoint's policy on
/// `registry::make(env_id)`, reset with `seed`, and records it to `out`.
pub fn record_episode(opts: &RecordEpisode) -> Result<RecordingSummary> {
    let mut env = registry::make(&opts.env_id)?;
    record_episode_with_env(env.as_mut(), serde_json::Value::Null, opts)
}

/// [`record_episode`] on an environment the caller built (a task with its own configuration,
/// described by `env_config` in the metadata; `opts.env_id` is ignored).
pub fn record_episode_with_env(env: &mut dyn Env, env_config: serde_json::Value, opts: &RecordEpisode) -> Result<RecordingSummary> {
    let mut policy = Skill::load_dir("policy", &opts.checkpoint, opts.goal.clone())?;
    policy.bind(env)?;
    let mut meta = RecordingMeta::new(env, Some(opts.seed), Some(&opts.checkpoint));
    meta.env_config = env_config;
    let mut rec = EpisodeRecorder::create(&opts.out, meta)?;
    let mut obs = vec![0.0f32; env.observation_space().flat_dim()];
    env.reset(Some(opts.seed), &mut obs)?;
    rec.reset(env, &obs)?;
    let mut rng = Rng::new(opts.seed);
    let max = opts.max_steps.unwrap_or(u64::MAX);
    let mut t = 0;
    while t < max {
        let value = policy.value(&obs)? as f64;
        let action = policy.act(&obs, &mut rng, true)?;
        let owned = action_values(action);
        let action = match action {
            Action::Discrete(k) => Action::Discrete(k),
            Action::Continuous(_) => Action::Continuous(&owned),
        };
        let step = env.step(action, &mut obs)?;
        rec.step(env, action, step, &obs, StepExtra { value: Some(value), ..StepExtra::default() })?;
        t += 1;
        if step.terminated || step.truncated {
            break;
        }
    }
    rec.finish()
}

/// An episode's recording fed per task step by [`TaskRecording::wrap`]'s environment, whatever
/// drives it: a selector (put the wrapped task inside the `OptionEnv`, call
/// [`TaskRecording::choose`] with each skill picked, and the option layer's own loop records
/// every task step with the active skill and Z(s) before the step: no second copy of the
/// option loop), or any other agent's own evaluation loop (HIRO-PPO's two levels: no skills).
#[derive(Clone)]
pub struct TaskRecording {
    rec: std::sync::Arc<std::sync::Mutex<Option<EpisodeRecorder>>>,
    active: std::sync::Arc<std::sync::atomic::AtomicU32>,
}

/// The task environment of a [`TaskRecording`] (inside a recorded option layer, or driven by
/// an agent's own loop).
struct RecordingTaskEnv {
    inner: Box<dyn Env>,
    skills: Vec<Skill>,
    share: TaskRecording,
    obs: Vec<f32>,
    z: Vec<f32>,
}

const NO_SKILL: u32 = u32::MAX;

impl TaskRecording {
    /// Creates the recording at `path` with `meta` as it is (an agent without skills: wrap
    /// the environment with no skills).
    pub fn create(path: &Path, meta: RecordingMeta) -> Result<Self> {
        let rec = EpisodeRecorder::create(path, meta)?;
        Ok(TaskRecording { rec: std::sync::Arc::new(std::sync::Mutex::new(Some(rec))), active: std::sync::Arc::new(std::sync::atomic::AtomicU32::new(NO_SKILL)) })
    }

    /// Creates the recording at `path`: `meta` is marked a selector episode of `skills`
    /// (their names, in index order) with `t_option` task steps per option.
    pub fn create_selector(path: &Path, mut meta: RecordingMeta, skills: &[Skill], t_option: u32) -> Result<Self> {
        meta.kind = "selector".into();
        meta.skills = skills.iter().map(|s| s.name().to_string()).collect();
        meta.t_option = Some(t_option);
        Self::create(path, meta)
    }

    /// `inner` (the task environment) recording its reset and every step into this recording;
    /// Z(s) comes from copies of `skills` (the option layer's skills).
    pub fn wrap(&self, inner: Box<dyn Env>, skills: &[Skill]) -> Result<Box<dyn Env>> {
        let mut skills = skills.to_vec();
        for s in &mut skills {
            s.bind(inner.as_ref())?;
        }
        let obs = vec![0.0; inner.observation_space().flat_dim()];
        let z = vec![0.0; skills.len()];
        Ok(Box::new(RecordingTaskEnv { inner, skills, share: self.clone(), obs, z }))
    }

    /// The selector chose skill `k`: the task steps until the next choice run it.
    pub fn choose(&self, k: u32) {
        self.active.store(k, std::sync::atomic::Ordering::SeqCst);
    }

    /// Writes the summary and closes the file (the wrapped environment records nothing after).
    pub fn finish(self) -> Result<RecordingSummary> {
        let rec = self.rec.lock().map_err(|_| TelemetryError::Usage("the recording's lock is poisoned".into()))?.take();
        rec.ok_or_else(|| TelemetryError::Usage("the recording was already finished".into()))?.finish()
    }

    fn with(&self, f: impl FnOnce(&mut EpisodeRecorder) -> Result<()>) -> std::result::Result<(), devvfs_envs::EnvError> {
        let mut g = self.rec.lock().map_err(|_| devvfs_envs::EnvError::State("the recording's lock is poisoned".into()))?;
        match g.as_mut() {
            Some(r) => f(r).map_err(|e| devvfs_envs::EnvError::State(format!("recording: {e}"))),
            None => Ok(()),
        }
    }
}

impl Env for RecordingTaskEnv {
    fn id(&self) -> &str {
        self.inner.id()
    }
    fn observation_space(&self) -> &Space {
        self.inner.observation_space()
    }
    fn action_space(&self) -> &Space {
        self.inner.action_space()
    }
    fn reset(&mut self, seed: Option<u64>, obs: &mut [f32]) -> std::result::Result<(), devvfs_envs::EnvError> {
        self.inner.reset(seed, obs)?;
        self.obs.copy_from_slice(obs);
        let inner = self.inner.as_ref();
        self.share.with(|r| r.reset(inner, obs))
    }
    fn step(&mut self, action: Action<'_>, obs: &mut [f32]) -> std::result::Result<Step, devvfs_envs::EnvError> {
        for (z, s) in self.z.iter_mut().zip(&mut self.skills) {
            *z = s.value(&self.obs).map_err(|e| devvfs_envs::EnvError::State(format!("skill {:?}: {e}", s.name())))?;
        }
        let step = self.inner.step(action, obs)?;
        self.obs.copy_from_slice(obs);
        let k = self.share.active.load(std::sync::atomic::Ordering::SeqCst);
        let extra = StepExtra { skill: (k != NO_SKILL).then_some(k), vfs: &self.z, value: None };
        let inner = self.inner.as_ref();
        self.share.with(|r| r.step(inner, action, step, obs, extra))?;
        Ok(step)
    }
    fn info(&self) -> Vec<(&'static str, f64)> {
        self.inner.info()
    }
    fn render(&self) -> Option<devvfs_core::canvas::Canvas> {
        self.inner.render()
    }
    fn state(&self) -> SimState {
        self.inner.state()
    }
    fn set_state(&mut self, state: &SimState, obs: &mut [f32]) -> std::result::Result<(), devvfs_envs::EnvError> {
        self.inner.set_state(state, obs)?;
        self.obs.copy_from_slice(obs);
        Ok(())
    }
}

/// Largest record (or decompressed chunk) a recording may hold: a corrupt length field is an
/// error, not an allocation of that size.
pub const RECORD_LIMIT: usize = 256 << 20;

/// The messages of an MCAP file as (topic, bytes), reading every record with its magic at both
/// ends, every chunk's CRC and the data and summary sections' CRCs checked.
fn mcap_messages(bytes: &[u8]) -> mcap::McapResult<Vec<(String, Vec<u8>)>> {
    use mcap::records::Record;
    use mcap::sans_io::{LinearReadEvent, LinearReader, LinearReaderOptions};
    let opts = LinearReaderOptions::default()
        .with_validate_chunk_crcs(true)
        .with_validate_data_section_crc(true)
        .with_validate_summary_section_crc(true)
        .with_check_finishes_after_end_magic(true)
        .with_record_length_limit(RECORD_LIMIT);
    let mut reader = LinearReader::new_with_options(opts);
    let mut topics: BTreeMap<u16, String> = BTreeMap::new();
    let mut out = Vec::new();
    let mut at = 0usize;
    while let Some(event) = reader.next_event() {
        match event? {
            LinearReadEvent::ReadRequest(need) => {
                let n = need.min(bytes.len() - at);
                reader.insert(n).copy_from_slice(&bytes[at..at + n]);
                reader.notify_read(n);
                at += n;
            }
            LinearReadEvent::Record { opcode, data } => match mcap::parse_record(opcode, data)? {
                Record::Channel(c) => {
                    topics.insert(c.id, c.topic);
                }
                Record::Message { header, data } => {
                    let topic = topics.get(&header.channel_id).ok_or(mcap::McapError::UnknownChannel(header.sequence, header.channel_id))?;
                    out.push((topic.clone(), data.into_owned()));
                }
                _ => {}
            },
        }
    }
    Ok(out)
}

/// Reads a recording written by [`EpisodeRecorder`]: a clear error for a file that is not
/// MCAP, is truncated or corrupt (CRCs), lacks a part, or is of another format.
pub fn read_recording(path: &Path) -> Result<Recording> {
    let bytes = std::fs::read(path).map_err(io(path))?;
    let bad = |what: String| TelemetryError::Recording { path: path.into(), what };
    let messages = mcap_messages(&bytes).map_err(mcap_err(path))?;
    let (mut meta, mut reset, mut summary) = (None, None, None);
    let mut steps: Vec<StepRecord> = Vec::new();
    for (topic, data) in &messages {
        let topic = topic.as_str();
        let parse_err = |e: serde_json::Error| bad(format!("a {topic} message does not parse: {e}"));
        match topic {
            TOPIC_META => {
                let v: RecordingMeta = serde_json::from_slice(data).map_err(parse_err)?;
                if meta.replace(v).is_some() {
                    return Err(bad("two /episode/meta messages".into()));
                }
            }
            TOPIC_RESET => {
                let v: ResetRecord = serde_json::from_slice(data).map_err(parse_err)?;
                if reset.replace(v).is_some() {
                    return Err(bad("two /episode/reset messages".into()));
                }
            }
            TOPIC_STEP => {
                let v: StepRecord = serde_json::from_slice(data).map_err(parse_err)?;
                if v.t != steps.len() as u64 + 1 {
                    return Err(bad(format!("step {} follows step {}", v.t, steps.len())));
                }
                steps.push(v);
            }
            TOPIC_SUMMARY => {
                let v: SummaryRecord = serde_json::from_slice(data).map_err(parse_err)?;
                if summary.replace(v).is_some() {
                    return Err(bad("two /episode/summary messages".into()));
                }
            }
            _ => {}
        }
    }
    let meta = meta.ok_or_else(|| bad("no /episode/meta message".into()))?;
    if meta.format != FORMAT || meta.format_version != FORMAT_VERSION {
        return Err(bad(format!("format {:?} version {} (this build reads {FORMAT:?} version {FORMAT_VERSION})", meta.format, meta.format_version)));
    }
    let reset = reset.ok_or_else(|| bad("no /episode/reset message".into()))?;
    let summary = summary.ok_or_else(|| bad("no /episode/summary message: the recording did not finish".into()))?;
    if summary.steps != steps.len() as u64 {
        return Err(bad(format!("the summary counts {} steps, the file holds {}", summary.steps, steps.len())));
    }
    let (od, ad) = (meta.observation_space.flat_dim(), meta.action_space.flat_dim());
    if reset.obs.len() != od {
        return Err(bad(format!("the reset observation has {} values, the observation space {od}", reset.obs.len())));
    }
    for s in &steps {
        if s.obs.len() != od || s.action.len() != ad {
            return Err(bad(format!("step {}: observation of {} values and action of {} (spaces: {od}, {ad})", s.t, s.obs.len(), s.action.len())));
        }
    }
    Ok(Recording { meta, reset, steps, summary })
}
