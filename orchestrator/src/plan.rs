//! The planner: a validated [`JobSpec`] becomes a [`Plan`], a DAG of runs in topological
//! order (skill runs per seed; selector runs per algorithm x T_option x seed, after that seed's
//! skill runs; baseline runs on their own), each with a stable fingerprint for resuming.

use std::collections::{BTreeMap, HashMap, HashSet};
use std::path::PathBuf;

use devvfs_sampling::options::OptionConfig;
use devvfs_algos::{DdqnConfig, HiroConfig, PpoConfig};
use devvfs_sampling::RunConfig;
use serde::{Deserialize, Serialize};

use crate::spec::{BaselineAlgo, JobSpec, Reference, SelectorAlgorithm};

/// The whole job: every run, in an order where each run comes after all it depends on.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Plan {
    pub job_name: String,
    /// The job folder (the spec's `output` joined with the job's name).
    pub out_dir: PathBuf,
    /// Topological order: a run's `depends_on` are all earlier in the list.
    pub runs: Vec<RunPlan>,
}

/// What a run is in the curriculum.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RunKind {
    Skill,
    Selector,
    Baseline,
}

impl RunKind {
    pub fn as_str(self) -> &'static str {
        match self {
            RunKind::Skill => "skill",
            RunKind::Selector => "selector",
            RunKind::Baseline => "baseline",
        }
    }
}

/// What one run may use: `actors` actor processes of `envs_per_actor` environments each, and
/// `cores` CPU cores (what the launcher counts against its `max_cores`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Resources {
    pub actors: u32,
    pub envs_per_actor: u32,
    pub cores: u32,
}

impl Resources {
    /// Environments stepped by the whole run (`actors * envs_per_actor`), i.e. `RunConfig::num_envs`.
    pub fn num_envs(&self) -> usize {
        self.actors as usize * self.envs_per_actor as usize
    }
}

/// One frozen skill a selector run uses: the skill run whose final checkpoint it loads.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SelectorSkill {
    /// The skill's name in the spec (the option's name).
    pub name: String,
    /// The skill run (same seed) whose checkpoint is loaded.
    pub run_id: String,
    /// Goal vector appended to the task observation (goal-conditioned skills).
    pub goal: Option<Vec<f32>>,
}

/// A selector's learner: DDQN (thesis Tables C.3/D.3/E.3) or PPO with SMDP GAE (C.2/D.2/E.2).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SelectorLearner {
    Ddqn(DdqnConfig),
    Ppo(PpoConfig),
}

impl SelectorLearner {
    pub fn algorithm(&self) -> SelectorAlgorithm {
        match self {
            SelectorLearner::Ddqn(_) => SelectorAlgorithm::Ddqn,
            SelectorLearner::Ppo(_) => SelectorAlgorithm::Ppo,
        }
    }
}

/// What a run trains, fully resolved (presets applied, overrides merged, seed and budget set).
/// `env_config` is the environment's keyword arguments as JSON ([`crate::spec::make_env`]
/// builds the environment from `env_id` and it).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "snake_case")]
pub enum RunWork {
    /// PPO on one environment: a skill, or a flat PPO / RND baseline (`ppo.rnd` set).
    /// `train_env_config`: the kwargs training uses where they differ from `env_config`
    /// (which evaluation uses): a skill's `train_config`.
    Ppo {
        env_id: String,
        env_config: serde_json::Value,
        #[serde(default, skip_serializing_if = "Option::is_none")]
        train_env_config: Option<serde_json::Value>,
        ppo: PpoConfig,
        run: RunConfig,
        /// The predecessor whose hand-off is calibrated into the training start noise first
        /// (a skill's `handoff_from`).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        handoff: Option<Handoff>,
        /// A trained checkpoint to evaluate instead of training (a skill's `pretrained` for
        /// this seed): the run trains nothing and depends on nothing.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        pretrained: Option<std::path::PathBuf>,
    },
    /// HIRO-PPO baseline.
    Hiro { env_id: String, env_config: serde_json::Value, hiro: HiroConfig, run: RunConfig },
    /// A VFS selector over frozen skills (actor/src/options.rs `OptionEnv`): `run`'s budget and
    /// environments count decisions (options), `options.t_option` task steps each.
    Selector {
        env_id: String,
        env_config: serde_json::Value,
        t_option: u32,
        skills: Vec<SelectorSkill>,
        learner: SelectorLearner,
        run: RunConfig,
        options: OptionConfig,
    },
}

/// A skill run's predecessor, to calibrate the hand-off from (`devvfs-calibrate`): its run (a
/// dependency, same seed) and the task it ran on, whose start distribution the calibration
/// starts from.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Handoff {
    pub run_id: String,
    pub env_id: String,
    pub env_config: serde_json::Value,
}

impl RunWork {
    pub fn env_id(&self) -> &str {
        match self {
            RunWork::Ppo { env_id, .. } | RunWork::Hiro { env_id, .. } | RunWork::Selector { env_id, .. } => env_id,
        }
    }
    pub fn run_config(&self) -> &RunConfig {
        match self {
            RunWork::Ppo { run, .. } | RunWork::Hiro { run, .. } | RunWork::Selector { run, .. } => run,
        }
    }
    /// A short name of the algorithm, for tables: `ppo`, `ppo+rnd`, `hiro-ppo`, `ddqn`, `ppo`.
    pub fn algorithm(&self) -> &'static str {
        match self {
            RunWork::Ppo { ppo, .. } if ppo.rnd.is_some() => "ppo+rnd",
            RunWork::Ppo { .. } => "ppo",
            RunWork::Hiro { .. } => "hiro-ppo",
            RunWork::Selector { learner: SelectorLearner::Ddqn(_), .. } => "ddqn",
            RunWork::Selector { learner: SelectorLearner::Ppo(_), .. } => "ppo",
        }
    }
}

/// One run of the DAG: one learner with its actors.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RunPlan {
    /// Stable and path-safe: `skill/NAME/seed-S`, `selector/NAME/ALGO-tT/seed-S`,
    /// `baseline/NAME/seed-S` (names are `[A-Za-z0-9_-]`).
    pub id: String,
    pub kind: RunKind,
    /// Run ids that must finish first (for a selector: its skills' runs of the same seed).
    pub depends_on: Vec<String>,
    pub resources: Resources,
    pub seed: u64,
    /// Environment steps (selectors: decisions) the run trains for (`work`'s `total_timesteps`).
    pub budget_steps: u64,
    pub work: RunWork,
    /// Hash of everything that decides what the run learns (id, kind, seed, budget, work, and
    /// the fingerprints of the runs it depends on); resources, evaluation and references are
    /// left out. An unchanged spec gives the same fingerprint; a finished run with the same
    /// fingerprint can be skipped.
    pub fingerprint: String,
    /// Deterministic evaluation episodes once it finished, seeded [`eval_seed`]`(seed, k)`.
    #[serde(default = "default_eval_episodes")]
    pub eval_episodes: u32,
    /// The thesis's numbers for its entry (`orchestrator report`).
    #[serde(default)]
    pub reference: Vec<Reference>,
}

fn default_eval_episodes() -> u32 {
    crate::spec::DEFAULT_EVAL_EPISODES
}

/// Evaluation seeds of one run step by this much: episode k of training seed s is seeded
/// `1000000 + s + 1000 k`, distinct within the run and, for seeds below 1000, across seeds;
/// a selector and a baseline of the same seed meet the same starts.
pub const EVAL_SEED_STEP: u64 = 1000;

/// The reset seed of evaluation episode `episode` (from 0) of a run of training seed `seed`.
pub fn eval_seed(seed: u64, episode: u32) -> u64 {
    1_000_000 + seed + EVAL_SEED_STEP * episode as u64
}

impl RunPlan {
    /// The spec entry the run belongs to (the skill's, selector's or baseline's name).
    pub fn entry(&self) -> &str {
        self.id.split('/').nth(1).unwrap_or("")
    }

    /// The runs of one entry and condition across seeds share this: the id without its seed
    /// (`selector/vfs/ddqn-t75`).
    pub fn condition(&self) -> &str {
        self.id.rsplit_once('/').map_or(self.id.as_str(), |(c, _)| c)
    }

    /// The fingerprint of this run given its dependencies' fingerprints (see the field).
    pub fn compute_fingerprint(&self, dep_fingerprints: &[&str]) -> String {
        let v = serde_json::json!({
            "id": self.id,
            "kind": self.kind,
            "seed": self.seed,
            "budget_steps": self.budget_steps,
            "work": self.work,
            "depends_on": self.depends_on.iter().zip(dep_fingerprints).map(|(d, f)| format!("{d}@{f}")).collect::<Vec<_>>(),
        });
        let mut text = String::new();
        canonical_json(&v, &mut text);
        format!("{:016x}", fnv1a64(text.as_bytes()))
    }
}

/// JSON with object keys sorted, so the text (and the hash) does not depend on map order.
fn canonical_json(v: &serde_json::Value, out: &mut String) {
    match v {
        serde_json::Value::Object(m) => {
            let mut keys: Vec<&String> = m.keys().collect();
            keys.sort();
            out.push('{');
            for (i, k) in keys.iter().enumerate() {
                if i > 0 {
                    out.push(',');
                }
                out.push_str(&serde_json::Value::String((*k).clone()).to_string());
                out.push(':');
                canonical_json(&m[*k], out);
            }
            out.push('}');
        }
        serde_json::Value::Array(a) => {
            out.push('[');
            for (i, x) in a.iter().enumerate() {
                if i > 0 {
                    out.push(',');
                }
                canonical_json(x, out);
            }
            out.push(']');
        }
        other => out.push_str(&other.to_string()),
    }
}

/// FNV-1a, 64 bits: stable across platforms and Rust versions (std's hasher is not).
fn fnv1a64(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for &b in bytes {
        h ^= b as u64;
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

pub fn skill_run_id(skill: &str, seed: u64) -> String {
    format!("skill/{skill}/seed-{seed}")
}
pub fn selector_run_id(selector: &str, algorithm: SelectorAlgorithm, t_option: u32, seed: u64) -> String {
    format!("selector/{selector}/{}-t{t_option}/seed-{seed}", algorithm.as_str())
}
/// A selector entry's selector seeds per skill set: its `selector_seeds`, else one selector
/// seeded like its skills (`None`).
fn selector_seeds(sel: &crate::spec::SelectorEntry) -> Vec<Option<u64>> {
    match &sel.selector_seeds {
        Some(q) => q.iter().map(|&q| Some(q)).collect(),
        None => vec![None],
    }
}

pub fn baseline_run_id(baseline: &str, seed: u64) -> String {
    format!("baseline/{baseline}/seed-{seed}")
}

impl Plan {
    /// Expands a validated spec. Skills come in dependency order (the spec checked for
    /// cycles), then selectors, then baselines; within each, seed by seed.
    pub fn from_spec(spec: &JobSpec) -> Plan {
        let mut runs = Vec::new();
        let order = spec.skill_order();
        for &seed in &spec.seeds {
            for &i in &order {
                let s = &spec.skills[i];
                let run = RunConfig { seed, total_timesteps: s.steps, num_envs: s.resources.num_envs(), ..s.run.clone() };
                let pretrained = s.pretrained.get(&seed).cloned();
                let trains = pretrained.is_none();
                runs.push(RunPlan {
                    id: skill_run_id(&s.name, seed),
                    kind: RunKind::Skill,
                    depends_on: if trains { s.after.iter().map(|d| skill_run_id(d, seed)).collect() } else { Vec::new() },
                    resources: s.resources,
                    seed,
                    budget_steps: s.steps,
                    work: RunWork::Ppo {
                        env_id: s.env_id.clone(),
                        env_config: s.env_config.clone(),
                        train_env_config: s.train_env_config.clone(),
                        ppo: s.ppo.clone(),
                        run,
                        handoff: s.handoff_from.as_deref().filter(|_| trains).and_then(|h| spec.skill(h)).map(|h| Handoff { run_id: skill_run_id(&h.name, seed), env_id: h.env_id.clone(), env_config: h.env_config.clone() }),
                        pretrained,
                    },
                    fingerprint: String::new(),
                    eval_episodes: spec.eval_episodes,
                    reference: s.reference.clone(),
                });
            }
        }
        for sel in &spec.selectors {
            for &algorithm in &sel.algorithms {
                for &t_option in &sel.t_options {
                    for (&seed, selector_seed) in spec.seeds.iter().flat_map(|s| selector_seeds(sel).into_iter().map(move |q| (s, q))) {
                        let learner = match algorithm {
                            SelectorAlgorithm::Ddqn => SelectorLearner::Ddqn(sel.ddqn.clone()),
                            SelectorAlgorithm::Ppo => SelectorLearner::Ppo(sel.ppo.clone()),
                        };
                        let gamma = match &learner {
                            SelectorLearner::Ddqn(d) => d.gamma,
                            SelectorLearner::Ppo(p) => p.gamma,
                        };
                        let skills: Vec<SelectorSkill> = sel
                            .skills
                            .iter()
                            .map(|name| SelectorSkill { name: name.clone(), run_id: skill_run_id(name, seed), goal: spec.skill(name).and_then(|s| s.goal.clone()) })
                            .collect();
                        // The selector's own seed: its `selector_seeds` entry, else the skills'.
                        let own = selector_seed.unwrap_or(seed);
                        let run = RunConfig { seed: own, total_timesteps: sel.steps, num_envs: sel.resources.num_envs(), ..sel.run.clone() };
                        let options = OptionConfig { t_option, gamma, deterministic: sel.deterministic_skills, seed: own, observation: sel.observation };
                        let id = selector_run_id(&sel.name, algorithm, t_option, seed);
                        runs.push(RunPlan {
                            id: selector_seed.map_or(id.clone(), |q| format!("{id}-sel-{q}")),
                            kind: RunKind::Selector,
                            depends_on: skills.iter().map(|s| s.run_id.clone()).collect(),
                            resources: sel.resources,
                            seed,
                            budget_steps: sel.steps,
                            work: RunWork::Selector { env_id: sel.env_id.clone(), env_config: sel.env_config.clone(), t_option, skills, learner, run, options },
                            fingerprint: String::new(),
                            eval_episodes: spec.eval_episodes,
                            reference: sel.reference.clone(),
                        });
                    }
                }
            }
        }
        for b in &spec.baselines {
            for &seed in &spec.seeds {
                let run = RunConfig { seed, total_timesteps: b.steps, num_envs: b.resources.num_envs(), ..b.run.clone() };
                let work = match &b.algo {
                    BaselineAlgo::Ppo(ppo) => RunWork::Ppo { env_id: b.env_id.clone(), env_config: b.env_config.clone(), train_env_config: None, ppo: ppo.clone(), run, handoff: None, pretrained: None },
                    BaselineAlgo::Hiro(hiro) => RunWork::Hiro { env_id: b.env_id.clone(), env_config: b.env_config.clone(), hiro: hiro.clone(), run },
                };
                runs.push(RunPlan {
                    id: baseline_run_id(&b.name, seed),
                    kind: RunKind::Baseline,
                    depends_on: Vec::new(),
                    resources: b.resources,
                    seed,
                    budget_steps: b.steps,
                    work,
                    fingerprint: String::new(),
                    eval_episodes: spec.eval_episodes,
                    reference: b.reference.clone(),
                });
            }
        }
        let mut fps: HashMap<String, String> = HashMap::new();
        for r in &mut runs {
            let deps: Vec<&str> = r.depends_on.iter().map(|d| fps.get(d).map(String::as_str).unwrap_or("")).collect();
            r.fingerprint = r.compute_fingerprint(&deps);
            fps.insert(r.id.clone(), r.fingerprint.clone());
        }
        Plan { job_name: spec.name.clone(), out_dir: spec.output.join(&spec.name), runs }
    }

    /// The part of the plan for `seeds` (all when `None`) and the entries named in `only`
    /// (all when `None`: skills, selectors or baselines by name) with every run they depend
    /// on; fingerprints stay those of the whole plan, so a later submission of the whole spec
    /// skips what this part finished. An error names a seed or entry the plan does not have.
    pub fn select(&self, seeds: Option<&[u64]>, only: Option<&[String]>) -> Result<Plan, String> {
        if let Some(seeds) = seeds {
            let have: Vec<u64> = self.runs.iter().map(|r| r.seed).collect();
            if let Some(s) = seeds.iter().find(|s| !have.contains(s)) {
                let mut all = have.clone();
                all.sort_unstable();
                all.dedup();
                return Err(format!("seed {s} is not among the job's seeds {all:?}"));
            }
        }
        if let Some(only) = only {
            let names: Vec<&str> = self.runs.iter().map(RunPlan::entry).collect();
            if let Some(n) = only.iter().find(|n| !names.contains(&n.as_str())) {
                let mut known: Vec<&str> = Vec::new();
                for name in names {
                    if !known.contains(&name) {
                        known.push(name);
                    }
                }
                let hint = crate::spec::suggest(n, known.iter().copied()).map(|s| format!("; did you mean `{s}`?")).unwrap_or_default();
                return Err(format!("no entry named `{n}`{hint} (entries: {})", known.join(", ")));
            }
        }
        let wanted = |r: &RunPlan| seeds.is_none_or(|s| s.contains(&r.seed)) && only.is_none_or(|o| o.iter().any(|n| n == r.entry()));
        let mut keep: HashSet<&str> = self.runs.iter().filter(|r| wanted(r)).map(|r| r.id.as_str()).collect();
        // dependencies come earlier in the list: one pass from the end closes over them
        for r in self.runs.iter().rev() {
            if keep.contains(r.id.as_str()) {
                keep.extend(r.depends_on.iter().map(String::as_str));
            }
        }
        let runs: Vec<RunPlan> = self.runs.iter().filter(|r| keep.contains(r.id.as_str())).cloned().collect();
        Ok(Plan { job_name: self.job_name.clone(), out_dir: self.out_dir.clone(), runs })
    }

    pub fn get(&self, id: &str) -> Option<&RunPlan> {
        self.runs.iter().find(|r| r.id == id)
    }

    /// Runs not in `done` whose dependencies are all in `done`, in plan order.
    pub fn ready<'a>(&'a self, done: &HashSet<String>) -> Vec<&'a RunPlan> {
        self.runs.iter().filter(|r| !done.contains(&r.id) && r.depends_on.iter().all(|d| done.contains(d))).collect()
    }

    /// Each run's level: 0 without dependencies, else one more than its deepest dependency.
    /// Runs of one level may all run at once.
    pub fn levels(&self) -> BTreeMap<String, usize> {
        let mut level: BTreeMap<String, usize> = BTreeMap::new();
        for r in &self.runs {
            let l = r.depends_on.iter().filter_map(|d| level.get(d)).map(|l| l + 1).max().unwrap_or(0);
            level.insert(r.id.clone(), l);
        }
        level
    }

    /// The `--dry-run` table: one line per run (order, level, id, kind, algorithm, env,
    /// budget, resources, dependencies), then the levels.
    pub fn render_table(&self) -> String {
        use std::fmt::Write;
        let levels = self.levels();
        let mut rows: Vec<[String; 9]> = vec![[
            "#".into(),
            "level".into(),
            "run".into(),
            "kind".into(),
            "algorithm".into(),
            "env".into(),
            "budget".into(),
            "resources".into(),
            "depends on".into(),
        ]];
        for (i, r) in self.runs.iter().enumerate() {
            let algo = match &r.work {
                RunWork::Selector { t_option, .. } => format!("{} T={t_option}", r.work.algorithm()),
                w => w.algorithm().to_string(),
            };
            rows.push([
                (i + 1).to_string(),
                levels[&r.id].to_string(),
                r.id.clone(),
                r.kind.as_str().into(),
                algo,
                r.work.env_id().into(),
                format!("{} {}", r.budget_steps, if r.kind == RunKind::Selector { "decisions" } else { "steps" }),
                format!("{}x{} envs, {} cores", r.resources.actors, r.resources.envs_per_actor, r.resources.cores),
                if r.depends_on.is_empty() { "-".into() } else { r.depends_on.join(", ") },
            ]);
        }
        let widths: Vec<usize> = (0..9).map(|c| rows.iter().map(|r| r[c].chars().count()).max().unwrap_or(0)).collect();
        let mut out = String::new();
        let _ = writeln!(out, "job {}: {} runs, folder {}", self.job_name, self.runs.len(), self.out_dir.display());
        for row in &rows {
            let mut line = String::new();
            for (c, cell) in row.iter().enumerate() {
                if c + 1 < row.len() {
                    let _ = write!(line, "{cell:<w$}  ", w = widths[c]);
                } else {
                    line.push_str(cell);
                }
            }
            let _ = writeln!(out, "{}", line.trim_end());
        }
        let max = levels.values().copied().max();
        if let Some(max) = max {
            for l in 0..=max {
                let ids: Vec<&str> = self.runs.iter().filter(|r| levels[&r.id] == l).map(|r| r.id.as_str()).collect();
                let _ = writeln!(out, "level {l} ({} runs, may run together): {}", ids.len(), ids.join(", "));
            }
        }
        out
    }
}
