//! Checking the spec's entries: skills (with their `after` dependencies and cycles),
//! selectors and baselines, each resolved onto the learner's presets.

use std::collections::{BTreeMap, HashSet};

use devvfs_algos::presets::{self, DomainPresets};
use devvfs_algos::PpoConfig;
use devvfs_sampling::options::SelectorObservation;
use devvfs_sampling::RunConfig;

use super::yaml::{Key, Mark, Node, Value};
use super::*;

const SKILL_KEYS: [&str; 16] =
    ["task", "description", "after", "handoff_from", "algorithm", "preset", "steps", "ppo", "run", "reward_weights", "init_noise", "train_config", "goal", "pretrained", "resources", "reference"];
const SELECTOR_KEYS: [&str; 17] =
    ["task", "description", "skills", "algorithm", "algorithms", "t_option", "t_options", "steps", "domain", "ddqn", "ppo", "run", "deterministic_skills", "observation", "selector_seeds", "resources", "reference"];
const BASELINE_KEYS: [&str; 10] = ["kind", "task", "description", "preset", "steps", "ppo", "hiro", "run", "resources", "reference"];

fn resolve_resources(own: PartialResources, top: &PartialResources, default_envs: usize) -> Resources {
    let actors = own.actors.or(top.actors).unwrap_or(1);
    let envs_per_actor = own.envs_per_actor.or(top.envs_per_actor).unwrap_or_else(|| (default_envs / actors as usize).max(1) as u32);
    Resources { actors, envs_per_actor, cores: own.cores.or(top.cores).unwrap_or(1) }
}

/// Whether a skill trained on `skill`'s task can act in `selector`'s: the same observation and
/// action spaces (read from the environments the registry builds), a goal-conditioned skill's
/// observation without its goal vector (the option layer appends it to the selector task's);
/// else why not.
fn same_spaces(skill: &TaskSpec, selector: &TaskSpec) -> Result<(), String> {
    let spaces = |t: &TaskSpec| make_env(&t.env_id, &t.env_config).map(|e| (e.observation_space().clone(), e.action_space().clone())).map_err(|e| e.to_string());
    let ((so, sa), (to, ta)) = (spaces(skill)?, spaces(selector)?);
    let so = match (so, registry::goal_dim(&skill.env_id)) {
        (devvfs_core::Space::Box { low, high }, goal) if goal > 0 && goal < low.len() => {
            let n = low.len() - goal;
            devvfs_core::Space::Box { low: low[..n].to_vec(), high: high[..n].to_vec() }
        }
        (so, _) => so,
    };
    for (what, a, b) in [("observation", &so, &to), ("action", &sa, &ta)] {
        if a != b {
            let (da, db) = (describe(a), describe(b));
            let bounds = if da == db { ", other bounds" } else { "" };
            return Err(format!("their {what} spaces differ ({da} vs {db}{bounds})"));
        }
    }
    Ok(())
}

/// A space in a few words: `Discrete(4)`, `Box(8)`.
fn describe(s: &devvfs_core::Space) -> String {
    match s {
        devvfs_core::Space::Discrete { n } => format!("Discrete({n})"),
        devvfs_core::Space::Box { low, .. } => format!("Box({})", low.len()),
    }
}

impl Ck {
    /// The task an entry names (`None` after reporting, or silently when that task itself
    /// had errors).
    fn task_ref(&mut self, f: &Fields, tasks: &Option<BTreeMap<String, TaskSpec>>) -> Option<TaskSpec> {
        let Some(n) = f.get("task") else {
            self.missing(f, "task", " (a name from `tasks`)");
            return None;
        };
        let name = self.string(n, &f.p("task"))?;
        let tasks = tasks.as_ref()?;
        match tasks.get(&name) {
            Some(t) if t.env_id.is_empty() => None,
            Some(t) => Some(t.clone()),
            None => {
                let names: Vec<&str> = tasks.keys().map(String::as_str).collect();
                let hint = did_you_mean(&name, names.iter().copied());
                self.err(n.mark, &f.p("task"), format!("unknown task `{name}`{hint} (tasks: {})", quoted(&names)));
                None
            }
        }
    }

    fn names_list(&mut self, n: &Node, path: &str) -> Option<Vec<(String, Mark)>> {
        let items = self.seq(n, path, "a list of names")?;
        let mut out = Vec::new();
        for (i, it) in items.iter().enumerate() {
            let s = self.string(it, &format!("{path}[{i}]"))?;
            out.push((s, it.mark));
        }
        Some(out)
    }

    /// The PPO preset of an entry (`preset`, or the task's `default`), its runner config if it
    /// has one.
    fn preset(&mut self, f: &Fields, env_id: &str, default: Option<&str>, goal_dim: usize) -> Option<(String, PpoConfig, Option<RunConfig>)> {
        let names = presets::ppo_names(env_id);
        let name = match (f.get("preset"), default) {
            (Some(n), _) => self.choice(n, &f.p("preset"), &names)?,
            (None, Some(d)) => d.to_string(),
            (None, None) => {
                self.missing(f, "preset", &format!(" ({env_id} has no default preset; one of {})", quoted(&names)));
                return None;
            }
        };
        let (ppo, run) = presets::ppo(env_id, &name, goal_dim)?;
        Some((name, ppo, run))
    }

    fn steps(&mut self, f: &Fields, default: Option<u64>, why: &str) -> Option<u64> {
        match (f.get("steps"), default) {
            (Some(n), _) => self.uint(n, &f.p("steps"), 1, 1_000_000_000_000),
            (None, Some(d)) => Some(d),
            (None, None) => {
                self.missing(f, "steps", why);
                None
            }
        }
    }

    fn ppo_config(&mut self, f: &Fields, base: &PpoConfig, entry: Mark) -> Option<PpoConfig> {
        let n = f.get("ppo");
        let ppo = self.overlay(base, n, &f.p("ppo"), &[])?;
        if let Err(e) = ppo.validate() {
            self.learner_error(e, n, n.map_or(entry, |n| n.mark), &f.p("ppo"));
            return None;
        }
        Some(ppo)
    }

    fn run_config(&mut self, f: &Fields, base: &RunConfig, resources: &Resources, entry: Mark) -> Option<RunConfig> {
        let n = f.get("run");
        let run = self.overlay(base, n, &f.p("run"), &RUN_SET_ELSEWHERE)?;
        if let Err(e) = (RunConfig { num_envs: resources.num_envs(), ..run.clone() }).validate() {
            self.learner_error(e.into(), n, n.map_or(entry, |n| n.mark), &f.p("run"));
            return None;
        }
        Some(run)
    }

    /// A skill's `handoff_from`: a skill it runs `after`, both on Humanoid postural tasks
    /// (`Some(None)` never; `None` after reporting).
    /// A skill's `pretrained`: a mapping from seeds to checkpoint directories (a relative one
    /// from the spec file's folder), each holding a PPO checkpoint's files; kept absolute.
    fn pretrained(&mut self, n: &Node, path: &str) -> Option<BTreeMap<u64, PathBuf>> {
        let Value::Map(items) = &n.value else {
            self.expected(n, path, "a mapping from seeds to checkpoint directories (e.g. {1: results/skill/checkpoint})");
            return None;
        };
        let mut out = BTreeMap::new();
        let mut ok = true;
        for (k, v) in items {
            let here = format!("{path}.{}", k.name);
            let Ok(seed) = k.name.parse::<u64>() else {
                self.err(k.mark, &here, format!("expected a seed (an integer), got {:?}", k.name));
                ok = false;
                continue;
            };
            let Some(written) = self.string(v, &here).map(PathBuf::from) else {
                ok = false;
                continue;
            };
            let base = Path::new(&self.file).parent().unwrap_or(Path::new(""));
            let dir = std::fs::canonicalize(base.join(&written)).unwrap_or_else(|_| base.join(&written));
            let missing: Vec<&str> = ["model.safetensors", "meta.json"].into_iter().filter(|f| !dir.join(f).is_file()).collect();
            if !missing.is_empty() {
                self.err(v.mark, &here, format!("{} holds no checkpoint (missing {})", dir.display(), missing.join(", ")));
                ok = false;
                continue;
            }
            out.insert(seed, dir);
        }
        ok.then_some(out)
    }

    fn handoff_from(&mut self, n: &Node, path: &str, after: &[String], tasks: &Option<BTreeMap<String, TaskSpec>>, skills: Option<&Node>, own: Option<&TaskSpec>) -> Option<Option<String>> {
        let name = self.string(n, path)?;
        if !after.contains(&name) {
            self.err(n.mark, path, format!("`{name}` must also be in this skill's `after` (its checkpoint is calibrated before this skill starts)"));
            return None;
        }
        let postural = |env: &str| devvfs_envs::mujoco::humanoid_tasks::PosturalSkill::from_id(env).is_some();
        let theirs = skills.and_then(|s| s.get(&name)).and_then(|s| s.get("task")).and_then(|t| match &t.value {
            Value::Str(s) => tasks.as_ref().and_then(|ts| ts.get(s)),
            _ => None,
        });
        for (whose, t) in [("this skill's", own), (&*format!("`{name}`'s"), theirs)] {
            if let Some(t) = t.filter(|t| !t.env_id.is_empty() && !postural(&t.env_id)) {
                self.err(n.mark, path, format!("hand-off calibration measures Humanoid postures: {whose} task is {}, not a Humanoid postural task", t.env_id));
                return None;
            }
        }
        Some(Some(name))
    }

    pub(super) fn skill(&mut self, k: &Key, v: &Node, tasks: &Option<BTreeMap<String, TaskSpec>>, top: &PartialResources, skills_node: Option<&Node>) -> Option<SkillEntry> {
        let path = join("skills", &k.name);
        let f = self.map(v, &path, &SKILL_KEYS)?;
        let task = self.task_ref(&f, tasks);
        if let Some(a) = f.get("algorithm") {
            self.choice(a, &f.p("algorithm"), &["ppo"]);
        }
        let mut ok = true;
        let after: Vec<String> = match f.get("after") {
            Some(n) => self.names_list(n, &f.p("after")).unwrap_or_default().into_iter().map(|(s, _)| s).collect(),
            None => Vec::new(),
        };
        let handoff_from = match f.get("handoff_from") {
            Some(n) => self.handoff_from(n, &f.p("handoff_from"), &after, tasks, skills_node, task.as_ref()),
            None => Some(None),
        };
        let own_res = self.resources(f.get("resources"), &f.p("resources"));
        let task = task?;
        let env_id = task.env_id.clone();
        // A goal-conditioned skill trains on an environment whose observation already ends in
        // its goal vector (the Humanoid postural tasks); a `goal:` cannot add one elsewhere.
        let env_goal_dim = registry::goal_dim(&env_id);
        if let Some(g) = f.get("goal") {
            let why = if env_goal_dim > 0 {
                format!("{env_id}'s observation already ends in its {env_goal_dim}-value goal vector; remove `goal`")
            } else {
                format!("{env_id}'s observation has no goal vector and a skill's `goal` cannot add one; goal-conditioned skills train on the Humanoid postural tasks (e.g. Humanoid-CrawlToKneel-v0), whose observation ends in theirs")
            };
            self.err(g.mark, &f.p("goal"), why);
            ok = false;
        }
        let (preset_name, ppo_base, run_base) = self.preset(&f, &env_id, default_presets(&env_id).skill, env_goal_dim)?;
        if preset_name == "E.1" && env_goal_dim == 0 {
            self.err(
                f.get("preset").map_or(v.mark, |n| n.mark),
                &f.p("preset"),
                format!("preset E.1 is the goal-conditioned Humanoid skill: {env_id}'s observation has no goal vector (train it on a Humanoid postural task, or choose E.4)"),
            );
            ok = false;
        }
        let steps = self.steps(&f, run_base.as_ref().map(|r| r.total_timesteps), &format!(" (preset {preset_name} gives no step budget)"));
        let run_base = run_base.unwrap_or_default();
        let resources = resolve_resources(own_res, top, run_base.num_envs);
        let ppo = self.ppo_config(&f, &ppo_base, v.mark);
        let run = self.run_config(&f, &run_base, &resources, v.mark);
        let env_config = self.skill_env_config(&f, &task);
        // Training-only kwargs over the evaluation's (checked like a task's `config`).
        let train_env_config = match (f.get("train_config"), &env_config) {
            (Some(n), Some(base)) => Some(self.kwargs(&env_id, Some(n), &f.p("train_config"), base.clone())),
            _ => None,
        };
        let reference = self.references(f.get("reference"), &f.p("reference"));
        let pretrained = match f.get("pretrained") {
            Some(n) => self.pretrained(n, &f.p("pretrained")),
            None => Some(BTreeMap::new()),
        };
        // What the skill needs appended when it runs as an option on a selector's task.
        let goal = registry::goal_vector(&env_id).unwrap_or_else(|e| {
            self.err(v.mark, &path, format!("{env_id}'s goal vector: {e}"));
            ok = false;
            None
        });
        (ok).then_some(())?;
        let train_env_config = match train_env_config {
            Some(c) => Some(c?),
            None => None,
        };
        Some(SkillEntry { name: k.name.clone(), task: task.name.clone(), env_id, env_config: env_config?, train_env_config, after, handoff_from: handoff_from?, steps: steps?, resources, ppo: ppo?, run: run?, goal, pretrained: pretrained?, reference: reference? })
    }

    /// The task's kwargs with the skill's `reward_weights` and `init_noise` applied.
    fn skill_env_config(&mut self, f: &Fields, task: &TaskSpec) -> Option<serde_json::Value> {
        let env = task.env_id.as_str();
        let mut cfg = task.env_config.clone();
        let mut ok = true;
        if let Some(n) = f.get("reward_weights") {
            let keys = envs::reward_weight_keys(env);
            if keys.is_empty() {
                self.err(n.mark, &f.p("reward_weights"), format!("{env}'s reward has no weights to set (weights exist for Humanoid-v4/v5: forward_reward_weight, ctrl_cost_weight, ...)"));
                ok = false;
            } else if let Some(wf) = self.map(n, &f.p("reward_weights"), keys) {
                for (k, x) in wf.items {
                    if keys.contains(&k.name.as_str()) {
                        match self.number(x, &wf.p(&k.name), "a finite number", |_| true) {
                            Some(w) => {
                                cfg[k.name.as_str()] = serde_json::json!(w);
                            }
                            None => ok = false,
                        }
                    } else {
                        ok = false;
                    }
                }
            } else {
                ok = false;
            }
        }
        if let Some(n) = f.get("init_noise") {
            match envs::init_noise_key(env) {
                None => {
                    self.err(n.mark, &f.p("init_noise"), format!("{env} has no initial-state noise setting (Humanoid-v4/v5 have reset_noise_scale)"));
                    ok = false;
                }
                Some(key) => match self.number(n, &f.p("init_noise"), "a finite number >= 0", |x| x >= 0.0) {
                    Some(x) => cfg[key] = serde_json::json!(x),
                    None => ok = false,
                },
            }
        }
        if ok {
            if let Err(e) = envs::check_kwargs(env, &cfg) {
                self.err(f.node.mark, &f.path, e.to_string());
                ok = false;
            }
        }
        ok.then_some(cfg)
    }

    /// `after` references: unknown skills (missing dependencies) and cycles.
    pub(super) fn skill_dependencies(&mut self, skills: &Node, declared: &[String]) {
        let Value::Map(items) = &skills.value else { return };
        let mut graph: BTreeMap<&str, (Vec<&str>, Mark)> = BTreeMap::new();
        for (k, v) in items {
            let Some(Value::Seq(after)) = v.get("after").map(|a| &a.value) else { continue };
            let amark = v.get("after").map_or(k.mark, |a| a.mark);
            let mut deps = Vec::new();
            for (i, a) in after.iter().enumerate() {
                let Value::Str(name) = &a.value else { continue };
                if declared.iter().any(|d| d == name) {
                    deps.push(name.as_str());
                } else {
                    let hint = did_you_mean(name, declared.iter().map(String::as_str));
                    self.err(a.mark, &format!("skills.{}.after[{i}]", k.name), format!("unknown skill `{name}` (missing dependency){hint}"));
                }
            }
            graph.insert(k.name.as_str(), (deps, amark));
        }
        // depth-first search; a back edge closes a cycle, reported once per set of skills
        let mut state: BTreeMap<&str, u8> = BTreeMap::new();
        let mut reported: HashSet<Vec<&str>> = HashSet::new();
        fn visit<'a>(
            n: &'a str,
            graph: &BTreeMap<&'a str, (Vec<&'a str>, Mark)>,
            state: &mut BTreeMap<&'a str, u8>,
            stack: &mut Vec<&'a str>,
            cycles: &mut Vec<Vec<&'a str>>,
        ) {
            state.insert(n, 1);
            stack.push(n);
            for &d in graph.get(n).map(|g| g.0.as_slice()).unwrap_or(&[]) {
                match state.get(d).copied().unwrap_or(0) {
                    0 => visit(d, graph, state, stack, cycles),
                    1 => {
                        let start = stack.iter().position(|&s| s == d).unwrap_or(0);
                        cycles.push(stack[start..].to_vec());
                    }
                    _ => {}
                }
            }
            stack.pop();
            state.insert(n, 2);
        }
        let mut cycles = Vec::new();
        for (k, _) in items {
            if state.get(k.name.as_str()).copied().unwrap_or(0) == 0 {
                visit(k.name.as_str(), &graph, &mut state, &mut Vec::new(), &mut cycles);
            }
        }
        for c in cycles {
            let mut key = c.clone();
            key.sort();
            if !reported.insert(key) {
                continue;
            }
            // the cycle as "needs" arrows: a runs after b ...
            let mut text: Vec<&str> = c.clone();
            text.push(c[0]);
            let mark = graph.get(c[c.len() - 1]).map_or(skills.mark, |g| g.1);
            self.err(mark, &format!("skills.{}.after", c[c.len() - 1]), format!("dependency cycle: {} (each skill runs after the next)", text.join(" -> ")));
        }
    }

    pub(super) fn selector(
        &mut self,
        k: &Key,
        v: &Node,
        tasks: &Option<BTreeMap<String, TaskSpec>>,
        top: &PartialResources,
        declared: &[String],
        skills_node: Option<&Node>,
    ) -> Option<SelectorEntry> {
        let path = join("selectors", &k.name);
        let f = self.map(v, &path, &SELECTOR_KEYS)?;
        let task = self.task_ref(&f, tasks);
        let mut ok = true;
        // skills
        let mut skills = Vec::new();
        match f.get("skills") {
            None => {
                self.missing(&f, "skills", " (the names of the skills it selects among)");
                ok = false;
            }
            Some(n) => match self.names_list(n, &f.p("skills")) {
                Some(list) if list.is_empty() => {
                    self.err(n.mark, &f.p("skills"), "expected at least one skill (got an empty list)");
                    ok = false;
                }
                Some(list) => {
                    for (i, (name, mark)) in list.into_iter().enumerate() {
                        let p = format!("{}[{i}]", f.p("skills"));
                        if !declared.contains(&name) {
                            let hint = did_you_mean(&name, declared.iter().map(String::as_str));
                            let known = if declared.is_empty() { "no skills are defined".to_string() } else { format!("skills: {}", declared.join(", ")) };
                            self.err(mark, &p, format!("unknown skill `{name}`{hint} ({known})"));
                            ok = false;
                        } else if skills.contains(&name) {
                            self.err(mark, &p, format!("skill `{name}` is listed twice"));
                            ok = false;
                        } else {
                            if let (Some(t), Some(tasks)) = (&task, tasks) {
                                let skill_task = skills_node.and_then(|s| s.get(&name)).and_then(|s| s.get("task")).and_then(|t| match &t.value {
                                    Value::Str(s) => tasks.get(s),
                                    _ => None,
                                });
                                if let Some(st) = skill_task.filter(|st| !st.env_id.is_empty() && st.env_id != t.env_id) {
                                    if let Err(why) = same_spaces(st, t) {
                                        self.err(mark, &p, format!("skill `{name}` trains on {} but this selector's task is {}: {why}; a skill's critic must see the selector's observations and its actions must fit", st.env_id, t.env_id));
                                        ok = false;
                                    }
                                }
                            }
                            skills.push(name);
                        }
                    }
                }
                None => ok = false,
            },
        }
        // algorithms
        let algorithms = match (f.get("algorithm"), f.get("algorithms")) {
            (Some(a), Some(_)) => {
                self.err(a.mark, &f.p("algorithm"), "give `algorithm` or `algorithms`, not both");
                None
            }
            (Some(a), None) => self.choice(a, &f.p("algorithm"), &["ddqn", "ppo"]).map(|s| vec![s]),
            (None, Some(n)) => self.seq(n, &f.p("algorithms"), "a list of `ddqn` / `ppo`").and_then(|items| {
                if items.is_empty() {
                    self.err(n.mark, &f.p("algorithms"), "expected at least one of `ddqn`, `ppo` (got an empty list)");
                    return None;
                }
                items.iter().enumerate().map(|(i, x)| self.choice(x, &format!("{}[{i}]", f.p("algorithms")), &["ddqn", "ppo"])).collect::<Option<Vec<_>>>()
            }),
            (None, None) => Some(vec!["ddqn".into(), "ppo".into()]),
        };
        let algorithms: Option<Vec<SelectorAlgorithm>> = algorithms.map(|v| {
            let mut out = Vec::new();
            for a in v {
                let a = if a == "ddqn" { SelectorAlgorithm::Ddqn } else { SelectorAlgorithm::Ppo };
                if !out.contains(&a) {
                    out.push(a);
                }
            }
            out
        });
        let domain = match f.get("domain") {
            Some(n) => match self.choice(n, &f.p("domain"), &["lunar_lander", "bipedal_walker", "humanoid"]).as_deref() {
                Some("lunar_lander") => Some(Domain::LunarLander),
                Some("bipedal_walker") => Some(Domain::BipedalWalker),
                Some("humanoid") => Some(Domain::Humanoid),
                _ => None,
            },
            None => task.as_ref().map(|t| domain_of(&t.env_id)),
        };
        let t_options = match (f.get("t_option"), f.get("t_options")) {
            (Some(a), Some(_)) => {
                self.err(a.mark, &f.p("t_option"), "give `t_option` or `t_options`, not both");
                None
            }
            (Some(a), None) => self.uint(a, &f.p("t_option"), 1, 1_000_000).map(|t| vec![t as u32]),
            (None, Some(n)) => self.seq(n, &f.p("t_options"), "a list of option lengths (task steps)").and_then(|items| {
                if items.is_empty() {
                    self.err(n.mark, &f.p("t_options"), "expected at least one option length (got an empty list)");
                    return None;
                }
                let mut out: Vec<u32> = Vec::new();
                for (i, x) in items.iter().enumerate() {
                    let t = self.uint(x, &format!("{}[{i}]", f.p("t_options")), 1, 1_000_000)? as u32;
                    if out.contains(&t) {
                        self.err(x.mark, &format!("{}[{i}]", f.p("t_options")), format!("T_option {t} is listed twice"));
                        return None;
                    }
                    out.push(t);
                }
                Some(out)
            }),
            (None, None) => domain.map(|d| vec![d.default_t_option()]),
        };
        let steps = self.steps(&f, None, " (decisions, i.e. options, per selector run)");
        let own_res = self.resources(f.get("resources"), &f.p("resources"));
        let resources = resolve_resources(own_res, top, 1);
        let deterministic_skills = match f.get("deterministic_skills") {
            Some(n) => self.boolean(n, &f.p("deterministic_skills")),
            None => Some(true),
        };
        let observation = match f.get("observation") {
            Some(n) => self.choice(n, &f.p("observation"), &["vfs", "state"]).map(|o| if o == "state" { SelectorObservation::State } else { SelectorObservation::Vfs }),
            None => Some(SelectorObservation::Vfs),
        };
        let selector_seeds = match f.get("selector_seeds") {
            Some(n) => self.seed_list(n, &f.p("selector_seeds")).map(Some),
            None => Some(None),
        };
        let run = self.run_config(&f, &RunConfig::default(), &resources, v.mark);
        let (domain, algorithms) = (domain?, algorithms?);
        for (key, algo) in [("ddqn", SelectorAlgorithm::Ddqn), ("ppo", SelectorAlgorithm::Ppo)] {
            if let Some(n) = f.get(key) {
                if !algorithms.contains(&algo) {
                    self.err(n.mark, &f.p(key), format!("`{key}` settings are given but `{key}` is not among this selector's algorithms"));
                    ok = false;
                }
            }
        }
        let ddqn = {
            let n = f.get("ddqn");
            self.overlay(&domain.ddqn(), n, &f.p("ddqn"), &[]).and_then(|d| match d.validate() {
                Ok(()) => Some(d),
                Err(e) => {
                    self.learner_error(e, n, n.map_or(v.mark, |n| n.mark), &f.p("ddqn"));
                    None
                }
            })
        };
        let ppo = self.ppo_config(&f, &domain.ppo(), v.mark);
        let reference = self.references(f.get("reference"), &f.p("reference"));
        let task = task?;
        ok.then_some(())?;
        Some(SelectorEntry {
            name: k.name.clone(),
            task: task.name.clone(),
            env_id: task.env_id.clone(),
            env_config: task.env_config.clone(),
            skills,
            algorithms,
            t_options: t_options?,
            steps: steps?,
            resources,
            ddqn: ddqn?,
            ppo: ppo?,
            run: run?,
            deterministic_skills: deterministic_skills?,
            observation: observation?,
            selector_seeds: selector_seeds?,
            reference: reference?,
        })
    }

    pub(super) fn baseline(&mut self, k: &Key, v: &Node, tasks: &Option<BTreeMap<String, TaskSpec>>, top: &PartialResources) -> Option<BaselineEntry> {
        let path = join("baselines", &k.name);
        let f = self.map(v, &path, &BASELINE_KEYS)?;
        let kind = match f.get("kind") {
            Some(n) => self.choice(n, &f.p("kind"), &["ppo", "rnd", "hiro"]),
            None => {
                self.missing(&f, "kind", " (`ppo`: flat PPO, `rnd`: PPO with RND, `hiro`: HIRO-PPO)");
                None
            }
        };
        let task = self.task_ref(&f, tasks);
        let own_res = self.resources(f.get("resources"), &f.p("resources"));
        let (kind, task) = (kind?, task?);
        let env_id = task.env_id.clone();
        let domain = domain_of(&env_id);
        let (algo, run_base, steps) = if kind == "hiro" {
            for key in ["preset", "ppo"] {
                if let Some(n) = f.get(key) {
                    self.err(n.mark, &f.p(key), format!("a HIRO-PPO baseline takes no `{key}`: its settings are `hiro` (Tables C.6 / E.6, with `low` and `high` PPO levels)"));
                }
            }
            let base = domain.hiro();
            let n = f.get("hiro");
            let hiro = self.overlay(&base, n, &f.p("hiro"), &[]).and_then(|h| match h.validate() {
                Ok(()) => Some(h),
                Err(e) => {
                    self.learner_error(e, n, n.map_or(v.mark, |n| n.mark), &f.p("hiro"));
                    None
                }
            });
            let steps = self.steps(&f, None, " (HIRO-PPO has no preset step budget)");
            (hiro.map(BaselineAlgo::Hiro), RunConfig::default(), steps)
        } else {
            if let Some(n) = f.get("hiro") {
                self.err(n.mark, &f.p("hiro"), "`hiro` settings belong to a baseline of kind `hiro`");
            }
            let (preset_name, mut base, run_base) = self.preset(&f, &env_id, default_presets(&env_id).baseline, 0)?;
            if kind == "rnd" {
                base.rnd = Some(domain.rnd());
            }
            let ppo = self.ppo_config(&f, &base, v.mark);
            let steps = self.steps(&f, run_base.as_ref().map(|r| r.total_timesteps), &format!(" (preset {preset_name} gives no step budget)"));
            (ppo.map(BaselineAlgo::Ppo), run_base.unwrap_or_default(), steps)
        };
        let resources = resolve_resources(own_res, top, run_base.num_envs);
        let run = self.run_config(&f, &run_base, &resources, v.mark);
        let reference = self.references(f.get("reference"), &f.p("reference"));
        Some(BaselineEntry { name: k.name.clone(), task: task.name.clone(), env_id, env_config: task.env_config.clone(), steps: steps?, resources, algo: algo?, run: run?, reference: reference? })
    }
}
