//! The job spec: a YAML file (schema in docs/spec.md) checked against what exists (environment
//! ids and kwargs, the learner's configs and presets, skill names, dependencies) into a
//! [`JobSpec`]; every problem is reported as `file:line:column: field path: message`.

mod entries;
pub mod envs;
pub mod yaml;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use devvfs_envs::registry;
use devvfs_envs::spec::{DefaultPresets, Domain};
use devvfs_algos::presets;
use devvfs_algos::{DdqnConfig, HiroConfig, LearnerError, PpoConfig};
use devvfs_sampling::options::SelectorObservation;
use devvfs_sampling::RunConfig;
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};

pub use envs::make_env;
use yaml::{Key, Mark, Node, Value};

use crate::plan::Resources;

/// One problem in a spec.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("{file}:{line}:{column}: {path}: {message}")]
pub struct SpecError {
    pub file: String,
    pub line: usize,
    pub column: usize,
    /// Dotted field path, e.g. `skills.balance.ppo.gamma` (`(file)` for the whole file).
    pub path: String,
    pub message: String,
}

/// Every problem found in a spec (at least one), in file order.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct SpecErrors(pub Vec<SpecError>);

impl std::fmt::Display for SpecErrors {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        for e in &self.0 {
            writeln!(f, "{e}")?;
        }
        write!(f, "{} error{} in the job spec; nothing was started", self.0.len(), if self.0.len() == 1 { "" } else { "s" })
    }
}

impl std::error::Error for SpecErrors {}

/// A selector's algorithm.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SelectorAlgorithm {
    Ddqn,
    Ppo,
}

impl SelectorAlgorithm {
    pub fn as_str(self) -> &'static str {
        match self {
            SelectorAlgorithm::Ddqn => "ddqn",
            SelectorAlgorithm::Ppo => "ppo",
        }
    }
}

/// Where runs are started: local processes, or one Slurm batch job per run.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LauncherKind {
    Local,
    Slurm,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct LauncherSpec {
    pub kind: LauncherKind,
    /// Cores the launcher may use at once (the sum of running runs' `resources.cores`; for
    /// Slurm, of the runs submitted at once).
    pub max_cores: u32,
    /// Kind `slurm`: how each run's batch job is submitted.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub slurm: Option<SlurmSpec>,
}

/// `launcher: {kind: slurm, ...}`: the `sbatch` options of every run's batch job
/// (crate::slurm).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct SlurmSpec {
    /// `--partition` (default: the cluster's default partition).
    pub partition: Option<String>,
    /// `--account`.
    pub account: Option<String>,
    /// `--time`, in one of Slurm's formats (`MM`, `MM:SS`, `HH:MM:SS`, `D-HH`, `D-HH:MM`,
    /// `D-HH:MM:SS`; default: the partition's).
    pub time_limit: Option<String>,
    /// More options, each one `#SBATCH` line (e.g. `--mem=4G`, `--qos=long`).
    pub sbatch_args: Vec<String>,
    /// How often a run whose job ended by a node failure (NODE_FAIL, BOOT_FAIL) or preemption
    /// is submitted again (resuming from its checkpoints).
    pub max_requeues: u32,
}

/// `launcher.max_requeues` when the spec gives none.
pub const DEFAULT_MAX_REQUEUES: u32 = 3;
/// `launcher.max_cores` of kind `slurm` when the spec gives none: Slurm queues what its
/// partition cannot run yet.
pub const DEFAULT_SLURM_MAX_CORES: u32 = 256;

/// `sbatch` options the Slurm launcher sets itself (refused in `launcher.sbatch_args`).
pub const SBATCH_OWN_OPTIONS: [&str; 13] =
    ["--job-name", "--output", "--error", "--chdir", "--nodes", "--ntasks", "--cpus-per-task", "--requeue", "--no-requeue", "--parsable", "--wrap", "--array", "--export"];

/// Whether `t` is a Slurm `--time`: `MM`, `MM:SS`, `HH:MM:SS`, `D-HH`, `D-HH:MM`,
/// `D-HH:MM:SS`, `UNLIMITED` or `INFINITE`.
pub fn is_slurm_time(t: &str) -> bool {
    if t == "UNLIMITED" || t == "INFINITE" {
        return true;
    }
    let num = |s: &str| !s.is_empty() && s.len() <= 6 && s.bytes().all(|b| b.is_ascii_digit());
    match t.split_once('-') {
        Some((days, rest)) => num(days) && (1..=3).contains(&rest.split(':').count()) && rest.split(':').all(num),
        None => (1..=3).contains(&t.split(':').count()) && t.split(':').all(num),
    }
}

/// What a thesis number measures: the success rate of the evaluation episodes, the mean
/// sequence progress (the final x over the course's length, BipedalWalker's Table 6.3), or a
/// Humanoid skill's terminal joint error or joint velocity (the last step's `joint_error` and
/// `joint_velocity_l1` info, Tables 7.1-7.2), the Humanoid rise tasks' forward-motion rate (the
/// last step's `forward_motion` info, Table 7.4) or average torso height (the mean of the
/// episode's `torso_height` info, 7.2.4).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Metric {
    #[default]
    Success,
    Progress,
    JointError,
    JointVelocity,
    ForwardMotion,
    TorsoHeight,
}

impl Metric {
    pub const ALL: [Metric; 6] = [Metric::Success, Metric::Progress, Metric::JointError, Metric::JointVelocity, Metric::ForwardMotion, Metric::TorsoHeight];

    pub fn as_str(self) -> &'static str {
        match self {
            Metric::Success => "success",
            Metric::Progress => "progress",
            Metric::JointError => "joint_error",
            Metric::JointVelocity => "joint_velocity",
            Metric::ForwardMotion => "forward_motion",
            Metric::TorsoHeight => "torso_height",
        }
    }
}

/// The thesis's number an entry is compared with in `orchestrator report` (an entry's
/// `reference`, one or a list): a row of one of its tables.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Reference {
    /// The thesis's table, e.g. `5.1`.
    pub table: String,
    /// The row's name in that table, e.g. `Takeoff`.
    pub row: String,
    /// The thesis's training steps for the row.
    #[serde(default)]
    pub steps: Option<u64>,
    /// The thesis's value (success rate or sequence progress) and its standard deviation.
    #[serde(default)]
    pub value: Option<f64>,
    #[serde(default)]
    pub sd: Option<f64>,
    #[serde(default)]
    pub metric: Metric,
    /// The thesis's steps count the selector's skills' training too (Tables 5.3, 6.3): ours
    /// are then the skills' steps plus the selector's task steps.
    #[serde(default)]
    pub total_steps: bool,
    /// Free text shown under the table (e.g. the thesis's footnote).
    #[serde(default)]
    pub note: Option<String>,
}

/// A task: an environment id with its kwargs.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TaskSpec {
    pub name: String,
    pub env_id: String,
    /// All the environment's kwargs (defaults filled in).
    pub env_config: serde_json::Value,
}

/// A PPO skill, resolved (seed and budget are set per run by the planner).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SkillEntry {
    pub name: String,
    pub task: String,
    pub env_id: String,
    /// The task's kwargs with the skill's reward weights and initial-state noise applied
    /// (what evaluation uses).
    pub env_config: serde_json::Value,
    /// `env_config` with the skill's `train_config` applied, where it has one: the kwargs
    /// training uses (a wider start distribution than the task's, for instance).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub train_env_config: Option<serde_json::Value>,
    /// Skills (same seed) that must finish before this one.
    pub after: Vec<String>,
    /// The skill (one of `after`) whose hand-off is calibrated into this skill's training
    /// start-noise `ranges` before it starts (Humanoid postural tasks; docs/spec.md).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub handoff_from: Option<String>,
    pub steps: u64,
    pub resources: Resources,
    pub ppo: PpoConfig,
    pub run: RunConfig,
    /// The goal vector the skill's networks read after the observation (its task's,
    /// `registry::goal_vector`: a Humanoid postural task's target), appended when it runs as a
    /// selector's option; none for other tasks.
    pub goal: Option<Vec<f32>>,
    /// Trained checkpoints to use instead of training, by seed (`pretrained: {1: DIR}`): the
    /// skill run of such a seed evaluates DIR and is done, without its `after` runs.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub pretrained: BTreeMap<u64, PathBuf>,
    /// The thesis's numbers for this entry's runs (`orchestrator report`).
    pub reference: Vec<Reference>,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SelectorEntry {
    pub name: String,
    pub task: String,
    pub env_id: String,
    pub env_config: serde_json::Value,
    pub skills: Vec<String>,
    pub algorithms: Vec<SelectorAlgorithm>,
    pub t_options: Vec<u32>,
    /// Decisions (options) per run.
    pub steps: u64,
    pub resources: Resources,
    pub ddqn: DdqnConfig,
    pub ppo: PpoConfig,
    pub run: RunConfig,
    pub deterministic_skills: bool,
    /// What the selector observes: Z(s) (`vfs`, the thesis's) or the task's state (`state`,
    /// the ablation without Value Function Spaces).
    pub observation: SelectorObservation,
    /// Selector seeds trained over each skill set (the thesis's 3 x 3, L692); `None`: one
    /// selector per skill set, seeded as its skills (run ids `.../seed-S`; else `.../seed-S-sel-Q`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub selector_seeds: Option<Vec<u64>>,
    /// The thesis's numbers for this entry's runs (`orchestrator report`).
    pub reference: Vec<Reference>,
}

/// A baseline's learner.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum BaselineAlgo {
    /// Flat PPO; with `rnd` set, the RND baseline.
    Ppo(PpoConfig),
    Hiro(HiroConfig),
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct BaselineEntry {
    pub name: String,
    pub task: String,
    pub env_id: String,
    pub env_config: serde_json::Value,
    pub steps: u64,
    pub resources: Resources,
    pub algo: BaselineAlgo,
    pub run: RunConfig,
    /// The thesis's numbers for this entry's runs (`orchestrator report`).
    pub reference: Vec<Reference>,
}

/// A valid job spec, every default resolved.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct JobSpec {
    pub name: String,
    /// Folder under which the job folder `output/name` is made.
    pub output: PathBuf,
    pub seeds: Vec<u64>,
    /// Deterministic evaluation episodes per finished run (distinct seeds, each recorded).
    pub eval_episodes: u32,
    pub launcher: LauncherSpec,
    pub tasks: BTreeMap<String, TaskSpec>,
    /// In file order.
    pub skills: Vec<SkillEntry>,
    pub selectors: Vec<SelectorEntry>,
    pub baselines: Vec<BaselineEntry>,
}

impl JobSpec {
    pub fn skill(&self, name: &str) -> Option<&SkillEntry> {
        self.skills.iter().find(|s| s.name == name)
    }

    /// Skill indices with every skill after those in its `after` (file order otherwise).
    pub fn skill_order(&self) -> Vec<usize> {
        let mut done: Vec<bool> = vec![false; self.skills.len()];
        let mut order = Vec::with_capacity(self.skills.len());
        while order.len() < self.skills.len() {
            let before = order.len();
            for (i, s) in self.skills.iter().enumerate() {
                if !done[i] && s.after.iter().all(|a| self.skills.iter().position(|x| &x.name == a).is_none_or(|j| done[j])) {
                    done[i] = true;
                    order.push(i);
                }
            }
            if order.len() == before {
                // a cycle (refused by validation); keep the rest in file order
                order.extend((0..self.skills.len()).filter(|&i| !done[i]));
                break;
            }
        }
        order
    }
}

/// Reads and checks the spec at `path`.
pub fn load(path: &Path) -> Result<JobSpec, SpecErrors> {
    let file = path.display().to_string();
    match std::fs::read_to_string(path) {
        Ok(text) => parse_str(&text, &file),
        Err(e) => Err(SpecErrors(vec![SpecError { file, line: 0, column: 0, path: "(file)".into(), message: format!("cannot read the spec: {e}") }])),
    }
}

/// Checks the spec text `text`; `file` names it in errors.
pub fn parse_str(text: &str, file: &str) -> Result<JobSpec, SpecErrors> {
    let mut ck = Ck { file: file.to_string(), errors: Vec::new() };
    let root = match yaml::parse(text) {
        Ok(Some(n)) => n,
        Ok(None) => {
            ck.err(Mark { line: 1, column: 1 }, "(file)", "the spec is empty (expected a mapping with `name`, `seeds`, `tasks`, ...)");
            return Err(SpecErrors(ck.errors));
        }
        Err(e) => {
            ck.err(e.mark, "(file)", format!("YAML syntax: {}", e.message));
            return Err(SpecErrors(ck.errors));
        }
    };
    let spec = ck.job(&root);
    match spec {
        Some(s) if ck.errors.is_empty() => Ok(s),
        _ => {
            ck.errors.sort_by_key(|e| (e.line, e.column));
            ck.errors.dedup();
            Err(SpecErrors(ck.errors))
        }
    }
}

/// Levenshtein distance (for "did you mean").
fn edit_distance(a: &str, b: &str) -> usize {
    let b: Vec<char> = b.chars().collect();
    let mut prev: Vec<usize> = (0..=b.len()).collect();
    for (i, ca) in a.chars().enumerate() {
        let mut cur = vec![i + 1; b.len() + 1];
        for (j, &cb) in b.iter().enumerate() {
            cur[j + 1] = (prev[j] + usize::from(ca != cb)).min(prev[j + 1] + 1).min(cur[j] + 1);
        }
        prev = cur;
    }
    prev[b.len()]
}

/// The closest of `options` to `word`, if close enough to be a likely misspelling.
pub fn suggest<'a>(word: &str, options: impl IntoIterator<Item = &'a str>) -> Option<&'a str> {
    let lw = word.to_lowercase();
    options
        .into_iter()
        .map(|o| (edit_distance(&lw, &o.to_lowercase()), o))
        .filter(|&(d, o)| d <= (o.chars().count().max(word.chars().count()) / 3).max(1))
        .min_by_key(|&(d, _)| d)
        .map(|(_, o)| o)
}

fn did_you_mean<'a>(word: &str, options: impl IntoIterator<Item = &'a str>) -> String {
    suggest(word, options).map(|s| format!("; did you mean `{s}`?")).unwrap_or_default()
}

fn join(path: &str, key: &str) -> String {
    if path.is_empty() {
        key.to_string()
    } else {
        format!("{path}.{key}")
    }
}

fn quoted(names: &[&str]) -> String {
    names.iter().map(|n| format!("`{n}`")).collect::<Vec<_>>().join(", ")
}

/// A mapping's entries, with its path.
struct Fields<'n> {
    node: &'n Node,
    path: String,
    items: &'n [(Key, Node)],
}

impl<'n> Fields<'n> {
    fn get(&self, key: &str) -> Option<&'n Node> {
        self.items.iter().find(|(k, _)| k.name == key).map(|(_, v)| v)
    }
    fn p(&self, key: &str) -> String {
        join(&self.path, key)
    }
}

/// Resources as written (any field may be left to the defaults).
#[derive(Clone, Copy, Default)]
struct PartialResources {
    actors: Option<u32>,
    envs_per_actor: Option<u32>,
    cores: Option<u32>,
}

/// The thesis domain whose selector, RND and HIRO presets `env_id` uses.
fn domain_of(env_id: &str) -> Domain {
    registry::spec(env_id).map_or(Domain::LunarLander, presets::domain_of)
}

/// The presets runs on `env_id` start from when their entry names none (its `EnvSpec::presets`).
fn default_presets(env_id: &str) -> DefaultPresets {
    registry::spec(env_id).map_or(DefaultPresets::NONE, |s| s.presets)
}

/// Evaluation episodes per run when the spec gives none: the thesis's 5 (sections 5.1.4, 6.1.4).
pub const DEFAULT_EVAL_EPISODES: u32 = 5;
/// The most evaluation episodes a run may have (each one is a recording).
pub const MAX_EVAL_EPISODES: u32 = 1000;

/// `RunConfig` fields the planner sets from the spec's other keys.
const RUN_SET_ELSEWHERE: [(&str, &str); 3] =
    [("num_envs", "resources.actors x resources.envs_per_actor"), ("total_timesteps", "`steps`"), ("seed", "the job's `seeds`")];

struct Ck {
    file: String,
    errors: Vec<SpecError>,
}

impl Ck {
    fn err(&mut self, mark: Mark, path: &str, message: impl Into<String>) {
        self.errors.push(SpecError { file: self.file.clone(), line: mark.line, column: mark.column, path: path.to_string(), message: message.into() });
    }
    fn expected(&mut self, n: &Node, path: &str, what: &str) {
        self.err(n.mark, path, format!("expected {what} (got {})", n.describe()));
    }
    fn missing(&mut self, f: &Fields, key: &str, why: &str) {
        self.err(f.node.mark, &f.path, format!("missing field `{key}`{why}"));
    }

    /// The mapping at `n`; unknown keys are reported with a suggestion. `null` is an empty mapping.
    fn map<'n>(&mut self, n: &'n Node, path: &str, known: &[&str]) -> Option<Fields<'n>> {
        match &n.value {
            Value::Map(items) => {
                for (k, _) in items {
                    if !known.contains(&k.name.as_str()) {
                        self.unknown_key(k, path, known);
                    }
                }
                Some(Fields { node: n, path: path.to_string(), items })
            }
            Value::Null => Some(Fields { node: n, path: path.to_string(), items: &[] }),
            _ => {
                self.expected(n, path, "a mapping");
                None
            }
        }
    }
    fn unknown_key(&mut self, k: &Key, path: &str, known: &[&str]) {
        let hint = did_you_mean(&k.name, known.iter().copied());
        let expected = if known.is_empty() { "no fields here".to_string() } else { format!("expected one of {}", quoted(known)) };
        self.err(k.mark, &join(path, &k.name), format!("unknown field `{}`{hint} ({expected})", k.name));
    }
    fn string(&mut self, n: &Node, path: &str) -> Option<String> {
        match &n.value {
            Value::Str(s) => Some(s.clone()),
            _ => {
                self.expected(n, path, "a string");
                None
            }
        }
    }
    /// A name usable in run ids and paths: `[A-Za-z0-9_-]`, 1 to 64 characters.
    fn check_name(&mut self, name: &str, mark: Mark, path: &str, what: &str) -> bool {
        let ok = !name.is_empty() && name.len() <= 64 && name.chars().all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-');
        if !ok {
            self.err(mark, path, format!("expected a {what} name of 1 to 64 letters, digits, `_` or `-` (it becomes part of run ids and paths) (got {name:?})"));
        }
        ok
    }
    fn uint(&mut self, n: &Node, path: &str, min: u64, max: u64) -> Option<u64> {
        match n.value {
            Value::Int(i) if i >= 0 && (i as u64) >= min && (i as u64) <= max => Some(i as u64),
            _ => {
                self.expected(n, path, &format!("an integer in {min}..={max}"));
                None
            }
        }
    }
    fn number(&mut self, n: &Node, path: &str, what: &str, ok: impl Fn(f64) -> bool) -> Option<f64> {
        let v = match n.value {
            Value::Int(i) => Some(i as f64),
            Value::Float(f) => Some(f),
            _ => None,
        };
        match v {
            Some(v) if v.is_finite() && ok(v) => Some(v),
            _ => {
                self.expected(n, path, what);
                None
            }
        }
    }
    fn boolean(&mut self, n: &Node, path: &str) -> Option<bool> {
        match n.value {
            Value::Bool(b) => Some(b),
            _ => {
                self.expected(n, path, "true or false");
                None
            }
        }
    }
    fn seq<'n>(&mut self, n: &'n Node, path: &str, what: &str) -> Option<&'n [Node]> {
        match &n.value {
            Value::Seq(v) => Some(v),
            _ => {
                self.expected(n, path, what);
                None
            }
        }
    }
    /// One of `options` (a misspelling gets a suggestion).
    fn choice(&mut self, n: &Node, path: &str, options: &[&str]) -> Option<String> {
        let s = self.string(n, path)?;
        if options.contains(&s.as_str()) {
            return Some(s);
        }
        let hint = did_you_mean(&s, options.iter().copied());
        self.err(n.mark, path, format!("expected one of {} (got {s:?}){hint}", quoted(options)));
        None
    }

    /// `base` with the fields of the mapping `n` merged in (nested mappings merge field by
    /// field); `check` deserializes a candidate and returns serde's complaint. Each override is
    /// tried alone on `base`, so each bad one is reported at its own line.
    fn overlay_json(
        &mut self,
        base: serde_json::Value,
        n: &Node,
        path: &str,
        forbidden: &[(&str, &str)],
        check: &dyn Fn(&serde_json::Value) -> Option<String>,
    ) -> Option<serde_json::Value> {
        match &n.value {
            Value::Null => return Some(base),
            Value::Map(_) => {}
            _ => {
                self.expected(n, path, "a mapping of field overrides");
                return None;
            }
        }
        let before = self.errors.len();
        let mut merged = base.clone();
        self.merge(&mut merged, &base, n, path, &mut Vec::new(), forbidden, check);
        if self.errors.len() > before {
            return None;
        }
        if let Some(msg) = check(&merged) {
            self.err(n.mark, path, msg);
            return None;
        }
        Some(merged)
    }

    #[allow(clippy::too_many_arguments)]
    fn merge(
        &mut self,
        target: &mut serde_json::Value,
        base: &serde_json::Value,
        n: &Node,
        path: &str,
        rel: &mut Vec<String>,
        forbidden: &[(&str, &str)],
        check: &dyn Fn(&serde_json::Value) -> Option<String>,
    ) {
        let Value::Map(items) = &n.value else { return };
        for (k, v) in items {
            let kpath = join(path, &k.name);
            if rel.is_empty() {
                if let Some((_, by)) = forbidden.iter().find(|(f, _)| *f == k.name) {
                    self.err(k.mark, &kpath, format!("`{}` is set by {by}, not here", k.name));
                    continue;
                }
            }
            let Some(obj) = target.as_object_mut() else { return };
            let Some(slot) = obj.get_mut(&k.name) else {
                let known: Vec<String> = obj.keys().cloned().collect();
                let known: Vec<&str> = known.iter().map(String::as_str).collect();
                self.unknown_key(k, path, &known);
                continue;
            };
            rel.push(k.name.clone());
            if slot.is_object() && matches!(v.value, Value::Map(_)) {
                self.merge(slot, base, v, &kpath, rel, forbidden, check);
            } else {
                match v.to_json() {
                    Err(msg) => self.err(v.mark, &kpath, msg),
                    Ok(json) => {
                        let mut trial = base.clone();
                        let mut at = &mut trial;
                        for part in rel.iter() {
                            at = &mut at[part.as_str()];
                        }
                        *at = json.clone();
                        if let Some(msg) = check(&trial) {
                            self.err(v.mark, &kpath, nicer_serde(&msg, v));
                        } else {
                            *slot = json;
                        }
                    }
                }
            }
            rel.pop();
        }
    }

    /// `base` with the overrides at `n` (if any), deserialized as `T`.
    fn overlay<T: Serialize + DeserializeOwned>(&mut self, base: &T, n: Option<&Node>, path: &str, forbidden: &[(&str, &str)]) -> Option<T> {
        let base_json = serde_json::to_value(base).ok()?;
        let Some(n) = n else { return serde_json::from_value(base_json).ok() };
        let check = |v: &serde_json::Value| serde_json::from_value::<T>(v.clone()).err().map(|e| e.to_string());
        let merged = self.overlay_json(base_json, n, path, forbidden, &check)?;
        serde_json::from_value(merged).ok()
    }

    /// Reports a learner config's validation error at the override that caused it (or at
    /// `fallback` when the offending value came from a preset).
    fn learner_error(&mut self, e: LearnerError, overrides: Option<&Node>, fallback: Mark, path: &str) {
        match e {
            LearnerError::Config { field, value, allowed } => {
                let mark = match overrides.map(|o| o.locate(field)) {
                    Some((n, true)) => n.mark,
                    _ => fallback,
                };
                self.err(mark, &join(path, field), format!("expected {allowed} (got {value})"));
            }
            other => self.err(fallback, path, other.to_string()),
        }
    }

    fn resources(&mut self, n: Option<&Node>, path: &str) -> PartialResources {
        let Some(n) = n else { return PartialResources::default() };
        let Some(f) = self.map(n, path, &["actors", "envs_per_actor", "cores"]) else { return PartialResources::default() };
        let mut r = PartialResources::default();
        if let Some(v) = f.get("actors") {
            r.actors = self.uint(v, &f.p("actors"), 1, 256).map(|x| x as u32);
        }
        if let Some(v) = f.get("envs_per_actor") {
            r.envs_per_actor = self.uint(v, &f.p("envs_per_actor"), 1, 4096).map(|x| x as u32);
        }
        if let Some(v) = f.get("cores") {
            r.cores = self.uint(v, &f.p("cores"), 1, 1024).map(|x| x as u32);
        }
        r
    }

    /// An entry's `reference`: one mapping or a list of them ([`Reference`]).
    fn references(&mut self, n: Option<&Node>, path: &str) -> Option<Vec<Reference>> {
        let Some(n) = n else { return Some(Vec::new()) };
        match &n.value {
            Value::Seq(items) => {
                // every item is checked (each error reported) before any is given up
                let all: Vec<Option<Reference>> = items.iter().enumerate().map(|(i, it)| self.reference(it, &format!("{path}[{i}]"))).collect();
                all.into_iter().collect()
            }
            _ => self.reference(n, path).map(|r| vec![r]),
        }
    }

    fn reference(&mut self, n: &Node, path: &str) -> Option<Reference> {
        let f = self.map(n, path, &["table", "row", "steps", "value", "sd", "metric", "total_steps", "note"])?;
        let text = |ck: &mut Ck, key: &str, what: &str| match f.get(key) {
            Some(v) => ck.string(v, &f.p(key)).map(Some),
            None if what.is_empty() => Some(None),
            None => {
                ck.missing(&f, key, what);
                None
            }
        };
        let table = text(self, "table", " (the thesis's table, e.g. \"5.1\")");
        let row = text(self, "row", " (the row's name in the thesis's table)");
        let note = text(self, "note", "");
        // absent: Some(None); given: Some(Some(v)); invalid (reported): None
        let steps = f.get("steps").map_or(Some(None), |v| self.uint(v, &f.p("steps"), 0, 1_000_000_000_000).map(Some));
        let value = f.get("value").map_or(Some(None), |v| self.number(v, &f.p("value"), "a finite number", |_| true).map(Some));
        let sd = f.get("sd").map_or(Some(None), |v| self.number(v, &f.p("sd"), "a finite number >= 0", |x| x >= 0.0).map(Some));
        let metric = f.get("metric").map_or(Some(Metric::Success), |v| {
            let names = Metric::ALL.map(Metric::as_str);
            self.choice(v, &f.p("metric"), &names).and_then(|m| Metric::ALL.into_iter().find(|x| x.as_str() == m))
        });
        let total_steps = f.get("total_steps").map_or(Some(false), |v| self.boolean(v, &f.p("total_steps")));
        Some(Reference { table: table??, row: row??, steps: steps?, value: value?, sd: sd?, metric: metric?, total_steps: total_steps?, note: note? })
    }

    fn job(&mut self, root: &Node) -> Option<JobSpec> {
        const TOP: [&str; 11] = ["name", "description", "output", "seeds", "eval_episodes", "resources", "launcher", "tasks", "skills", "selectors", "baselines"];
        let f = self.map(root, "", &TOP)?;
        let name = match f.get("name") {
            Some(n) => self.string(n, "name").filter(|s| self.check_name(s, n.mark, "name", "job")),
            None => {
                self.err(root.mark, "name", "missing field `name` (the job's name, also its folder's)");
                None
            }
        };
        let output = match f.get("output") {
            Some(n) => self.string(n, "output").map(PathBuf::from),
            None => Some(PathBuf::from("out/jobs")),
        };
        let seeds = match f.get("seeds") {
            Some(n) => self.seeds(n),
            None => {
                self.err(root.mark, "seeds", "missing field `seeds` (a list of training seeds, e.g. [1, 2, 3])");
                None
            }
        };
        let eval_episodes = match f.get("eval_episodes") {
            Some(n) => self.uint(n, "eval_episodes", 0, MAX_EVAL_EPISODES as u64).map(|e| e as u32),
            None => Some(DEFAULT_EVAL_EPISODES),
        };
        let top_res = self.resources(f.get("resources"), "resources");
        let launcher = self.launcher(f.get("launcher"));
        let tasks = self.tasks(f.get("tasks"));
        let mut skills = Vec::new();
        let mut selectors = Vec::new();
        let mut baselines = Vec::new();
        let mut core_checks: Vec<(String, u32, Mark)> = Vec::new();
        let skills_node = f.get("skills");
        if let Some(n) = skills_node {
            if let Some(sf) = self.named_entries(n, "skills") {
                for (k, v) in sf {
                    if let Some(s) = self.skill(k, v, &tasks, &top_res, skills_node) {
                        core_checks.push((format!("skills.{}", s.name), s.resources.cores, v.mark));
                        skills.push(s);
                    }
                }
            }
        }
        // names of all declared skills (also those with errors), for reference checks
        let declared: Vec<String> = match skills_node.map(|n| &n.value) {
            Some(Value::Map(items)) => items.iter().map(|(k, _)| k.name.clone()).collect(),
            _ => Vec::new(),
        };
        if let Some(n) = skills_node {
            self.skill_dependencies(n, &declared);
        }
        if let Some(n) = f.get("selectors") {
            if let Some(sf) = self.named_entries(n, "selectors") {
                for (k, v) in sf {
                    if let Some(s) = self.selector(k, v, &tasks, &top_res, &declared, skills_node) {
                        core_checks.push((format!("selectors.{}", s.name), s.resources.cores, v.mark));
                        selectors.push(s);
                    }
                }
            }
        }
        if let Some(n) = f.get("baselines") {
            if let Some(sf) = self.named_entries(n, "baselines") {
                for (k, v) in sf {
                    if let Some(b) = self.baseline(k, v, &tasks, &top_res) {
                        core_checks.push((format!("baselines.{}", b.name), b.resources.cores, v.mark));
                        baselines.push(b);
                    }
                }
            }
        }
        if f.get("skills").is_none() && f.get("selectors").is_none() && f.get("baselines").is_none() {
            self.err(root.mark, "(file)", "the job has no runs: expected `skills`, `selectors` or `baselines`");
        }
        if let Some(l) = &launcher {
            for (path, cores, mark) in core_checks {
                if cores > l.max_cores {
                    self.err(mark, &join(&path, "resources.cores"), format!("expected at most launcher.max_cores = {} cores (got {cores}): the run could never start", l.max_cores));
                }
            }
        }
        Some(JobSpec { name: name?, output: output?, seeds: seeds?, eval_episodes: eval_episodes?, launcher: launcher?, tasks: tasks?, skills, selectors, baselines })
    }

    fn seeds(&mut self, n: &Node) -> Option<Vec<u64>> {
        self.seed_list(n, "seeds")
    }

    /// A non-empty list of distinct seeds at `path`.
    fn seed_list(&mut self, n: &Node, path: &str) -> Option<Vec<u64>> {
        let items = self.seq(n, path, "a list of seeds (integers >= 0)")?;
        if items.is_empty() {
            self.err(n.mark, path, "expected at least one seed (got an empty list)");
            return None;
        }
        let mut out = Vec::new();
        let mut ok = true;
        for (i, s) in items.iter().enumerate() {
            match self.uint(s, &format!("{path}[{i}]"), 0, u32::MAX as u64) {
                Some(v) if out.contains(&v) => {
                    self.err(s.mark, &format!("{path}[{i}]"), format!("seed {v} is listed twice"));
                    ok = false;
                }
                Some(v) => out.push(v),
                None => ok = false,
            }
        }
        ok.then_some(out)
    }

    fn launcher(&mut self, n: Option<&Node>) -> Option<LauncherSpec> {
        let machine = std::thread::available_parallelism().map(|c| c.get() as u32).unwrap_or(1);
        let Some(n) = n else { return Some(LauncherSpec { kind: LauncherKind::Local, max_cores: machine, slurm: None }) };
        const SLURM: [&str; 5] = ["partition", "account", "time_limit", "sbatch_args", "max_requeues"];
        let f = self.map(n, "launcher", &["kind", "max_cores", "partition", "account", "time_limit", "sbatch_args", "max_requeues"])?;
        let kind = match f.get("kind") {
            None => Some(LauncherKind::Local),
            Some(k) => match self.string(k, "launcher.kind")?.as_str() {
                "local" => Some(LauncherKind::Local),
                "slurm" => Some(LauncherKind::Slurm),
                "kubernetes" => {
                    self.err(k.mark, "launcher.kind", "the `kubernetes` launcher does not exist yet (`local` and `slurm` are built)");
                    None
                }
                s => {
                    let hint = did_you_mean(s, ["local", "slurm", "kubernetes"]);
                    self.err(k.mark, "launcher.kind", format!("expected `local` or `slurm` (got {s:?}){hint}"));
                    None
                }
            },
        };
        let slurm = match kind {
            Some(LauncherKind::Slurm) => self.slurm(&f).map(Some),
            _ => {
                for key in SLURM {
                    if let Some(v) = f.get(key) {
                        self.err(v.mark, &f.p(key), format!("`{key}` is an option of the `slurm` launcher (this one is `local`)"));
                    }
                }
                Some(None)
            }
        };
        let default_cores = if kind == Some(LauncherKind::Slurm) { DEFAULT_SLURM_MAX_CORES } else { machine };
        let max_cores = match f.get("max_cores") {
            Some(v) => self.uint(v, "launcher.max_cores", 1, 4096).map(|x| x as u32),
            None => Some(default_cores),
        };
        Some(LauncherSpec { kind: kind?, max_cores: max_cores?, slurm: slurm? })
    }

    /// The `slurm` launcher's fields of `launcher` ([`SlurmSpec`]).
    fn slurm(&mut self, f: &Fields) -> Option<SlurmSpec> {
        // One #SBATCH line each: a value with whitespace or a quote would be split or mangled.
        let plain = |s: &str| !s.is_empty() && !s.chars().any(|c| c.is_whitespace() || c == '"' || c == '\'' || c == '\\');
        let mut ok = true;
        let mut word = |ck: &mut Ck, key: &str, what: &str, valid: &dyn Fn(&str) -> bool| -> Option<String> {
            let v = f.get(key)?;
            let s = ck.string(v, &f.p(key));
            match s {
                Some(s) if plain(&s) && valid(&s) => Some(s),
                Some(s) => {
                    ck.err(v.mark, &f.p(key), format!("expected {what} (got {s:?})"));
                    ok = false;
                    None
                }
                None => {
                    ok = false;
                    None
                }
            }
        };
        let partition = word(self, "partition", "a Slurm partition name (no whitespace or quotes)", &|_| true);
        let account = word(self, "account", "a Slurm account name (no whitespace or quotes)", &|_| true);
        // A bare integer is minutes, as in sbatch's --time=30.
        let minutes = match f.get("time_limit").map(|v| &v.value) {
            Some(Value::Int(m)) if *m > 0 => Some(m.to_string()),
            _ => None,
        };
        let time_limit = if minutes.is_some() { minutes } else { word(self, "time_limit", "a Slurm time limit: MM, MM:SS, HH:MM:SS, D-HH, D-HH:MM, D-HH:MM:SS or UNLIMITED (e.g. \"2:00:00\"), or whole minutes", &is_slurm_time) };
        let mut sbatch_args = Vec::new();
        if let Some(v) = f.get("sbatch_args") {
            match self.seq(v, &f.p("sbatch_args"), "a list of sbatch options, e.g. [--mem=4G, --qos=long]") {
                Some(items) => {
                    for (i, it) in items.iter().enumerate() {
                        let path = format!("{}[{i}]", f.p("sbatch_args"));
                        let Some(a) = self.string(it, &path) else {
                            ok = false;
                            continue;
                        };
                        let name = a.split('=').next().unwrap_or("");
                        if !a.starts_with('-') || !plain(&a) {
                            self.err(it.mark, &path, format!("expected one sbatch option without whitespace or quotes, e.g. --mem=4G (got {a:?})"));
                            ok = false;
                        } else if let Some(own) = SBATCH_OWN_OPTIONS.iter().find(|o| **o == name) {
                            self.err(it.mark, &path, format!("`{own}` is set by the Slurm launcher itself (one job per run, one node, logs in the run folder); remove it"));
                            ok = false;
                        } else {
                            sbatch_args.push(a);
                        }
                    }
                }
                None => ok = false,
            }
        }
        let max_requeues = match f.get("max_requeues") {
            Some(v) => self.uint(v, &f.p("max_requeues"), 0, 100).map(|x| x as u32),
            None => Some(DEFAULT_MAX_REQUEUES),
        };
        let max_requeues = max_requeues?;
        ok.then_some(SlurmSpec { partition, account, time_limit, sbatch_args, max_requeues })
    }

    /// A mapping of named entries (skills, selectors, ...), names checked.
    fn named_entries<'n>(&mut self, n: &'n Node, path: &str) -> Option<Vec<(&'n Key, &'n Node)>> {
        match &n.value {
            Value::Map(items) => {
                let mut out = Vec::new();
                for (k, v) in items {
                    if self.check_name(&k.name, k.mark, &join(path, &k.name), path.trim_end_matches('s')) {
                        out.push((k, v));
                    }
                }
                Some(out)
            }
            Value::Null => Some(Vec::new()),
            _ => {
                self.expected(n, path, "a mapping of names to entries");
                None
            }
        }
    }

    fn tasks(&mut self, n: Option<&Node>) -> Option<BTreeMap<String, TaskSpec>> {
        let Some(n) = n else {
            self.err(Mark { line: 1, column: 1 }, "tasks", "missing field `tasks` (the environments the runs train on)");
            return None;
        };
        let mut out = BTreeMap::new();
        let mut ok = true;
        for (k, v) in self.named_entries(n, "tasks")? {
            let path = join("tasks", &k.name);
            match self.task(&k.name, v, &path) {
                Some(t) => {
                    out.insert(k.name.clone(), t);
                }
                None => ok = false,
            }
        }
        // a task with errors is still known by name (with an empty env id), so references to
        // it are not reported again
        if !ok {
            if let Value::Map(items) = &n.value {
                for (k, _) in items {
                    out.entry(k.name.clone()).or_insert(TaskSpec { name: k.name.clone(), env_id: String::new(), env_config: serde_json::Value::Null });
                }
            }
        }
        Some(out)
    }

    fn task(&mut self, name: &str, n: &Node, path: &str) -> Option<TaskSpec> {
        let f = self.map(n, path, &["env", "description", "config", "initial_state", "reward"])?;
        let env_id = match f.get("env") {
            Some(e) => self.choice(e, &f.p("env"), &registry::ENV_IDS),
            None => {
                self.missing(&f, "env", &format!(" (one of {})", quoted(&registry::ENV_IDS)));
                None
            }
        };
        let mut ok = true;
        for (key, what) in [("initial_state", "initial-state distribution"), ("reward", "reward")] {
            if let Some(v) = f.get(key) {
                if let Some(s) = self.string(v, &f.p(key)) {
                    if s != "default" {
                        self.err(
                            v.mark,
                            &f.p(key),
                            format!(
                                "task `{name}`: {key} `{s}` does not exist yet: only `default` (the environment's own {what}) is built in actor/src/envs; the thesis's custom skill tasks are not implemented"
                            ),
                        );
                        ok = false;
                    }
                } else {
                    ok = false;
                }
            }
        }
        let env_id = env_id?;
        let env_config = self.kwargs(&env_id, f.get("config"), &f.p("config"), serde_json::Value::Object(envs::kwargs_defaults(&env_id)))?;
        ok.then(|| TaskSpec { name: name.to_string(), env_id, env_config })
    }

    /// `base` kwargs with the overrides at `n`, checked against the environment's own rules.
    fn kwargs(&mut self, env_id: &str, n: Option<&Node>, path: &str, base: serde_json::Value) -> Option<serde_json::Value> {
        let Some(n) = n else { return Some(base) };
        if base.as_object().is_some_and(|m| m.is_empty()) && !matches!(&n.value, Value::Null) {
            if let Value::Map(items) = &n.value {
                if let Some((k, _)) = items.first() {
                    self.err(k.mark, &join(path, &k.name), format!("{env_id} takes no keyword arguments"));
                    return None;
                }
                return Some(base);
            }
        }
        let id = env_id.to_string();
        let check = move |v: &serde_json::Value| envs::check_kwargs(&id, v).err().map(|e| e.to_string());
        self.overlay_json(base, n, path, &[], &check)
    }
}

/// "invalid type: string "x", expected f64" -> "expected f64 (got string "x")".
fn nicer_serde(msg: &str, n: &Node) -> String {
    for prefix in ["invalid type: ", "invalid value: "] {
        if let Some(rest) = msg.strip_prefix(prefix) {
            if let Some((got, exp)) = rest.split_once(", expected ") {
                return format!("expected {exp} (got {got})");
            }
        }
    }
    format!("{msg} (got {})", n.describe())
}
