//! Launchers: how a planned run becomes running processes. One trait ([`Launcher`]: check a
//! run, start it into its run folder, get a [`RunHandle`] to poll, cancel and find logs), so a
//! cluster launcher plugs in beside [`LocalLauncher`] without the planner or the job loop
//! changing: [`crate::slurm::SlurmLauncher`] (`launcher: {kind: slurm}`) submits each run as one
//! Slurm batch job running the very command lines built here ([`LocalLauncher::prepare`],
//! [`main_argv`], [`actor_argv`]); [`for_spec`] picks the launcher a spec names.
//!
//! [`LocalLauncher`] maps [`RunWork`] to this workspace's binaries (found in one folder, by
//! default the orchestrator's own):
//! - PPO, with RND or without (observation and reward normalisation included: the learner keeps
//!   their statistics, devvfs_learner::norm; RND's predictor and normalisers live on the
//!   learner, which computes the intrinsic rewards from what actors send), on a Gymnasium environment (its runner preset) or a
//!   thesis task (hard LunarLander, BipedalWalker variants, Humanoid: its skill table; keyword
//!   arguments and a calibrated hand-off go as `--env-json` and reach every actor in its
//!   assignment): the distributed runtime, `learner` (gRPC on 127.0.0.1:0) and
//!   `resources.actors` `actor` processes of `resources.envs_per_actor` environments each; an
//!   interrupted run restarts with `learner --resume` from its newest checkpoint.
//! - A skill with a hand-off (`handoff_from`) first runs `devvfs-calibrate` on its
//!   predecessor's final checkpoint (to its end, seconds), saves `handoff.json` in its run
//!   folder and trains with those start-noise `ranges`; where the calibration fails it trains
//!   from its task's own start noise and its note says why.
//! - DDQN selectors (the thesis's VFS selector): the distributed runtime too, `learner --algo
//!   ddqn --skill NAME=CHECKPOINT ...` over the final checkpoints of the skill runs it depends on
//!   (it serves their files to its actors, which step option environments and push SMDP
//!   transitions) and `resources.actors` actors; it records its greedy evaluation episodes as
//!   devvfs-train-selector does and resumes from its newest checkpoint (replay included).
//! - PPO selectors: in-process `devvfs-train-selector`, which checkpoints every 10 minutes;
//!   an interrupted run continues with `--resume` from its newest checkpoint.
//! - HIRO-PPO baselines: in-process `devvfs-train-hiro`, which records its own evaluation
//!   episodes like a selector and checkpoints every 10 minutes; an interrupted run continues
//!   with `--resume` from that checkpoint.
//! - Environments with keyword arguments other than the defaults have no binary yet:
//!   [`Launcher::check`] refuses them before anything starts.
//!
//! Children die with the orchestrator (PR_SET_PDEATHSIG = SIGKILL, set in the child before
//! exec, so even a kill -9 of the orchestrator takes them along) and on cancel (SIGTERM, then
//! SIGKILL after a grace period; the learner checkpoints on SIGTERM).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use devvfs_algos::presets;

use crate::plan::{Handoff, RunPlan, RunWork, SelectorLearner};

/// Why a run cannot be launched or watched.
#[derive(Debug, thiserror::Error)]
pub enum LaunchError {
    #[error("run {run}: {reason}")]
    Unsupported { run: String, reason: String },
    #[error("run {run}: binary {} is missing (build it: cargo build --release --bins)", path.display())]
    MissingBinary { run: String, path: PathBuf },
    #[error("run {run}: dependency {dep} has no checkpoint under {}", dir.display())]
    NoCheckpoint { run: String, dep: String, dir: PathBuf },
    #[error("run {run}: starting {what}: {source}")]
    Spawn { run: String, what: String, source: std::io::Error },
    #[error("{}: {source}", path.display())]
    Io { path: PathBuf, source: std::io::Error },
    #[error("run {run}: {what}")]
    Encode { run: String, what: String },
    #[error("run {run}: slurm: {what}")]
    Slurm { run: String, what: String },
}

/// Everything a launcher needs besides the run itself.
#[derive(Clone, Debug)]
pub struct RunContext {
    /// The run's folder: the training's `--out`, `logs/` inside it; its trainer writes
    /// `metrics/metrics.csv` there, which the job loop follows for the run's status.
    pub run_dir: PathBuf,
    /// The run folders of the runs this one depends on, by run id.
    pub dep_dirs: BTreeMap<String, PathBuf>,
}

/// What [`RunHandle::poll`] sees.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum RunPoll {
    Running,
    /// The run's main process ended (its helpers are ended too).
    Exited { success: bool, detail: String },
}

/// One started run.
pub trait RunHandle: Send {
    /// Non-blocking: whether the run is still going. Also starts helpers that wait for the
    /// main process (actors wait for the learner's address).
    fn poll(&mut self) -> Result<RunPoll, LaunchError>;
    /// Asks every process to stop (SIGTERM), waits up to `grace`, then kills what is left;
    /// returns when all are gone.
    fn cancel(&mut self, grace: Duration);
    /// Log files (stdout / stderr per process).
    fn logs(&self) -> Vec<PathBuf>;
    /// How the run was started (for status messages): e.g. "resumed from update-00000010".
    fn note(&self) -> String;
}

/// Starts runs; see the module docs.
pub trait Launcher: Send + Sync {
    fn name(&self) -> &str;
    /// Whether this launcher can run `run` at all (checked for every run before a job starts).
    fn check(&self, run: &RunPlan) -> Result<(), LaunchError>;
    /// Starts `run` in `ctx.run_dir` (resuming from what an interrupted earlier start left
    /// there, where the run's binary can).
    fn start(&self, run: &RunPlan, ctx: &RunContext) -> Result<Box<dyn RunHandle>, LaunchError>;
}

/// Whether `run` trains over the distributed runtime (`learner` + `actor` processes over gRPC)
/// rather than in one in-process trainer (see the module docs): PPO (RND included) and DDQN
/// selectors do; PPO selectors and HIRO-PPO do not yet.
pub fn distributed(run: &RunPlan) -> bool {
    match &run.work {
        RunWork::Ppo { .. } => true,
        RunWork::Selector { learner, .. } => matches!(learner, SelectorLearner::Ddqn(_)),
        RunWork::Hiro { .. } => false,
    }
}

/// `env_id`'s default runner preset (`presets::NAMES`), which the learner builds on.
fn runner_preset(env_id: &str) -> Option<&'static str> {
    presets::NAMES.iter().find(|(e, _)| *e == env_id).map(|(_, n)| n[0])
}

/// The preset the learner starts from for `env_id` (the run's `--ppo-json` and `--run-json`
/// then set every field): its runner preset, else its skill table.
fn ppo_preset(env_id: &str) -> Option<&'static str> {
    runner_preset(env_id).or_else(|| devvfs_envs::registry::spec(env_id).ok().and_then(|s| s.presets.skill))
}

/// The newest `checkpoints/update-N` folder under `dir`, else `checkpoint/` (devvfs-train-ppo's,
/// e.g. of a job folder written before every PPO run went over the learner).
pub fn final_checkpoint(dir: &Path) -> Option<PathBuf> {
    let mut best: Option<(u64, PathBuf)> = None;
    if let Ok(rd) = std::fs::read_dir(dir.join("checkpoints")) {
        for e in rd.flatten() {
            let name = e.file_name().to_string_lossy().to_string();
            if let Some(n) = name.strip_prefix("update-").and_then(|n| n.parse::<u64>().ok()) {
                if e.path().join("meta.json").exists() && best.as_ref().is_none_or(|(b, _)| n > *b) {
                    best = Some((n, e.path()));
                }
            }
        }
    }
    best.map(|(_, p)| p).or_else(|| Some(dir.join("checkpoint")).filter(|p| p.join("meta.json").exists()))
}

/// The hand-off calibration's binary (learner/process/src/bin/calibrate.rs).
const CALIBRATE_BIN: &str = "devvfs-calibrate";
/// The calibrated kwargs file in a skill's run folder (and `handoff.calibration.json` beside it).
pub const HANDOFF_FILE: &str = "handoff.json";

/// Local processes (the default launcher).
#[derive(Clone, Debug)]
pub struct LocalLauncher {
    pub bin_dir: PathBuf,
    /// The learner's `--checkpoint-every` (updates).
    pub checkpoint_every: u64,
}

impl LocalLauncher {
    /// Binaries from `bin_dir`.
    pub fn new(bin_dir: PathBuf) -> Self {
        LocalLauncher { bin_dir, checkpoint_every: 5 }
    }

    /// Binaries next to the running executable (`target/release/` in a build; for a test
    /// executable in `target/release/deps/`, its parent).
    pub fn beside_current_exe() -> Self {
        let exe = std::env::current_exe().unwrap_or_default();
        let dir = exe.parent().map(|d| if d.ends_with("deps") { d.parent().unwrap_or(d) } else { d }).unwrap_or(Path::new(".")).to_path_buf();
        Self::new(std::env::var_os("DEVVFS_BIN_DIR").map(PathBuf::from).unwrap_or(dir))
    }

    fn bin(&self, run: &str, name: &str) -> Result<PathBuf, LaunchError> {
        let p = self.bin_dir.join(name);
        if p.is_file() {
            Ok(p)
        } else {
            Err(LaunchError::MissingBinary { run: run.into(), path: p })
        }
    }

    /// Calibrates `h`'s hand-off into `run`'s folder ([`HANDOFF_FILE`]) and returns `kwargs`
    /// with its `ranges`, and a note; a calibration that fails leaves `kwargs` as they are
    /// (the note and `logs/calibrate.err` say why).
    fn calibrated_kwargs(&self, run: &RunPlan, h: &Handoff, ctx: &RunContext, kwargs: &serde_json::Value) -> Result<(serde_json::Value, String), LaunchError> {
        let id = run.id.as_str();
        let dir = ctx.dep_dirs.get(&h.run_id).cloned().unwrap_or_default();
        let ck = final_checkpoint(&dir).ok_or_else(|| LaunchError::NoCheckpoint { run: id.into(), dep: h.run_id.clone(), dir: dir.clone() })?;
        let out = ctx.run_dir.join(HANDOFF_FILE);
        let _ = std::fs::remove_file(&out);
        let log = |ext: &str| {
            let p = ctx.run_dir.join("logs").join(format!("calibrate.{ext}"));
            std::fs::File::create(&p).map_err(|source| LaunchError::Io { path: p, source })
        };
        let args = [
            "--checkpoint".into(), ck.display().to_string(), "--env".into(), h.env_id.clone(), "--env-json".into(), json(id, &h.env_config)?,
            "--next".into(), run.work.env_id().to_string(), "--out".into(), out.display().to_string(), "--seed".into(), run.seed.to_string(),
        ];
        let mut cmd = Command::new(self.bin(id, CALIBRATE_BIN)?);
        cmd.args(args).stdin(Stdio::null()).stdout(log("out")?).stderr(log("err")?);
        tie_to_parent(&mut cmd);
        let status = cmd.status().map_err(|source| LaunchError::Spawn { run: id.into(), what: CALIBRATE_BIN.into(), source })?;
        let ranges = std::fs::read(&out).ok().and_then(|b| serde_json::from_slice::<serde_json::Value>(&b).ok()).and_then(|v| v.get("ranges").cloned());
        match ranges.filter(|_| status.success()) {
            Some(r) => {
                let mut k = kwargs.clone();
                k["ranges"] = r;
                Ok((k, format!("start noise calibrated from {}'s hand-off ({HANDOFF_FILE})", h.run_id)))
            }
            None => Ok((kwargs.clone(), format!("hand-off calibration from {} failed ({status}; logs/calibrate.err): the task's own start noise", h.run_id))),
        }
    }
}

fn default_kwargs(env_id: &str, cfg: &serde_json::Value) -> bool {
    match cfg {
        serde_json::Value::Null => true,
        serde_json::Value::Object(m) => m.is_empty() || *m == crate::spec::envs::kwargs_defaults(env_id),
        _ => false,
    }
}

fn json(run: &str, v: &impl serde::Serialize) -> Result<String, LaunchError> {
    serde_json::to_string(v).map_err(|e| LaunchError::Encode { run: run.into(), what: e.to_string() })
}

impl Launcher for LocalLauncher {
    fn name(&self) -> &str {
        "local"
    }

    fn check(&self, run: &RunPlan) -> Result<(), LaunchError> {
        let unsupported = |reason: String| Err(LaunchError::Unsupported { run: run.id.clone(), reason });
        let (env_id, env_config) = match &run.work {
            RunWork::Ppo { env_id, env_config, train_env_config, .. } => (env_id, train_env_config.as_ref().unwrap_or(env_config)),
            RunWork::Selector { env_id, env_config, .. } | RunWork::Hiro { env_id, env_config, .. } => (env_id, env_config),
        };
        // The learner's PPO runs take the training kwargs (--env-json); the others take none yet.
        let takes_kwargs = matches!(run.work, RunWork::Ppo { .. });
        if !takes_kwargs && !default_kwargs(env_id, env_config) {
            return unsupported(format!("environment keyword arguments {env_config} are not passed to this run's training binaries yet (only {env_id}'s defaults; PPO runs take them)"));
        }
        match &run.work {
            RunWork::Ppo { .. } => {
                if ppo_preset(env_id).is_none() {
                    return unsupported(format!(
                        "the PPO binaries build on a preset and {env_id} has none (runner presets exist for {}; skill tables for the thesis's tasks)",
                        presets::NAMES.iter().map(|(e, _)| *e).collect::<Vec<_>>().join(", ")
                    ));
                }
                self.bin(&run.id, "learner")?;
                self.bin(&run.id, ACTOR_BIN)?;
                if matches!(run.work, RunWork::Ppo { handoff: Some(_), .. }) {
                    self.bin(&run.id, CALIBRATE_BIN)?;
                }
            }
            RunWork::Selector { .. } => {
                if distributed(run) {
                    self.bin(&run.id, "learner")?;
                    self.bin(&run.id, ACTOR_BIN)?;
                } else {
                    self.bin(&run.id, "devvfs-train-selector")?;
                }
            }
            RunWork::Hiro { .. } => {
                self.bin(&run.id, "devvfs-train-hiro")?;
            }
        }
        Ok(())
    }

    fn start(&self, run: &RunPlan, ctx: &RunContext) -> Result<Box<dyn RunHandle>, LaunchError> {
        self.check(run)?;
        let logs = ctx.run_dir.join("logs");
        std::fs::create_dir_all(&logs).map_err(|source| LaunchError::Io { path: logs.clone(), source })?;
        let id = run.id.as_str();
        let (cx, note) = self.prepare(run, ctx)?;
        let mut h = LocalRun { run: run.id.clone(), procs: Vec::new(), logs: logs.clone(), pending_actors: None, note, started: Instant::now() };
        let main = main_argv(run, &cx)?;
        h.spawn(self.bin(id, main.bin)?, main.label, &main.args)?;
        if distributed(run) {
            h.pending_actors = Some((self.bin(id, ACTOR_BIN)?, run.resources.actors.max(1), ctx.run_dir.join("learner.addr")));
        }
        Ok(Box::new(h))
    }
}

impl LocalLauncher {
    /// What `run`'s command lines ([`main_argv`]) depend on when it starts in `ctx.run_dir`
    /// now, and the run's note: whether the learner resumes (a checkpoint in the folder), a
    /// skill's hand-off calibrated here (to its end), the selector's skill checkpoints. Every
    /// launcher that runs this workspace's binaries on a filesystem the runs share starts
    /// from it (local processes; Slurm).
    pub fn prepare(&self, run: &RunPlan, ctx: &RunContext) -> Result<(ArgvContext, String), LaunchError> {
        let id = run.id.as_str();
        let mut note = String::new();
        let mut cx = ArgvContext::new(ctx.run_dir.to_string_lossy().to_string(), "127.0.0.1:0", self.checkpoint_every);
        let join = |a: &str, b: &str| [a, b].into_iter().filter(|s| !s.is_empty()).collect::<Vec<_>>().join("; ");
        if distributed(run) {
            // A learner's newest checkpoint in the run folder (an interrupted start): resume.
            let _ = std::fs::remove_file(ctx.run_dir.join("learner.addr"));
            if let Some(ck) = final_checkpoint(&ctx.run_dir).filter(|p| p.parent().is_some_and(|d| d.ends_with("checkpoints"))) {
                cx.resume = true;
                note = format!("resumed from {}", ck.file_name().unwrap_or_default().to_string_lossy());
            }
        }
        match &run.work {
            RunWork::Ppo { env_config, train_env_config, handoff, .. } => {
                if let Some(from) = handoff {
                    let kwargs = train_env_config.as_ref().unwrap_or(env_config);
                    let (calibrated, n) = self.calibrated_kwargs(run, from, ctx, kwargs)?;
                    cx.train_kwargs = Some(calibrated);
                    note = join(&n, &note);
                }
            }
            RunWork::Hiro { .. } => {
                // devvfs-train-hiro continues from its periodic checkpoint (run/checkpoint).
                if ctx.run_dir.join("checkpoint").join("meta.json").is_file() {
                    cx.resume = true;
                    note = "resumed from its checkpoint".into();
                }
            }
            RunWork::Selector { skills, learner, .. } => {
                // devvfs-train-selector continues a PPO selector from its newest checkpoint.
                if matches!(learner, SelectorLearner::Ppo(_)) && final_checkpoint(&ctx.run_dir).is_some_and(|p| p.parent().is_some_and(|d| d.ends_with("checkpoints"))) {
                    cx.resume = true;
                    note = "resumed from its checkpoint".into();
                }
                if !cx.resume {
                    // devvfs-train-selector starts over (a learner resuming trims its own).
                    let _ = std::fs::remove_file(ctx.run_dir.join("progress.jsonl"));
                }
                for s in skills {
                    let dir = ctx.dep_dirs.get(&s.run_id).cloned().unwrap_or_default();
                    let ck = final_checkpoint(&dir).ok_or_else(|| LaunchError::NoCheckpoint { run: id.into(), dep: s.run_id.clone(), dir: dir.clone() })?;
                    cx.skill_checkpoints.insert(s.run_id.clone(), ck);
                }
            }
        }
        Ok((cx, note))
    }

    /// A binary's path in the binary folder (refused when missing).
    pub fn bin_path(&self, run: &str, name: &str) -> Result<PathBuf, LaunchError> {
        self.bin(run, name)
    }
}

/// A distributed DDQN selector's `--checkpoint-every` (updates: about one per decision once
/// replay has `learning_starts` transitions; each checkpoint holds the replay buffer).
pub const DDQN_CHECKPOINT_EVERY: u64 = 250;

/// The binary a distributed run's actors run ([`actor_argv`]).
pub const ACTOR_BIN: &str = "actor";

/// What a run's command lines depend on besides its plan: decisions a launcher takes where
/// and when it starts the run (its folder as the processes see it, the learner's address,
/// whether to resume, a calibrated hand-off, where the skills' checkpoints are).
#[derive(Clone, Debug)]
pub struct ArgvContext {
    /// The run's folder as the run's processes see it (their `--out`).
    pub out: String,
    /// A distributed run: the learner's `--listen`.
    pub listen: String,
    /// Distributed PPO: the learner's `--checkpoint-every` (updates; a DDQN selector takes
    /// [`DDQN_CHECKPOINT_EVERY`]).
    pub checkpoint_every: u64,
    /// A distributed run: `learner --resume` from the newest checkpoint in `out` instead of a
    /// fresh start.
    pub resume: bool,
    /// PPO: the environment kwargs to train with instead of the run's training kwargs (a
    /// calibrated hand-off's).
    pub train_kwargs: Option<serde_json::Value>,
    /// Selectors: each skill run's checkpoint folder (as the processes see it), by run id.
    pub skill_checkpoints: BTreeMap<String, PathBuf>,
}

impl ArgvContext {
    /// A fresh start into `out`, the learner (if any) on `listen`.
    pub fn new(out: impl Into<String>, listen: impl Into<String>, checkpoint_every: u64) -> Self {
        ArgvContext { out: out.into(), listen: listen.into(), checkpoint_every, resume: false, train_kwargs: None, skill_checkpoints: BTreeMap::new() }
    }
}

/// A run's main process: its binary's file name (in the launcher's binary folder), its log
/// label and its arguments.
#[derive(Clone, Debug, PartialEq)]
pub struct MainArgv {
    pub bin: &'static str,
    pub label: &'static str,
    pub args: Vec<String>,
}

/// The command line of `run`'s main process (the learner of a distributed run, else its
/// in-process trainer), the one every launcher uses; see the module docs for the routes.
pub fn main_argv(run: &RunPlan, cx: &ArgvContext) -> Result<MainArgv, LaunchError> {
    let id = run.id.as_str();
    let out = cx.out.as_str();
    let steps = run.budget_steps.to_string();
    let seed = run.seed.to_string();
    let to = |v: &[&str]| v.iter().map(|s| s.to_string()).collect::<Vec<String>>();
    Ok(match &run.work {
        RunWork::Ppo { pretrained: Some(dir), .. } => {
            return Err(LaunchError::Unsupported { run: id.into(), reason: format!("it is pretrained ({}): nothing to launch, the job evaluates the checkpoint and marks it done", dir.display()) });
        }
        RunWork::Ppo { env_id, env_config, train_env_config, ppo, run: rc, .. } => {
            // The learner starts from the preset, which the run's --ppo-json and --run-json then
            // set field by field.
            let preset = ppo_preset(env_id).ok_or_else(|| LaunchError::Unsupported { run: id.into(), reason: format!("{env_id} has no preset") })?;
            let kwargs = cx.train_kwargs.as_ref().unwrap_or(train_env_config.as_ref().unwrap_or(env_config));
            let env_json = if default_kwargs(env_id, kwargs) { Vec::new() } else { vec!["--env-json".to_string(), json(id, kwargs)?] };
            let mut fresh = to(&["--env", env_id, "--preset", preset, "--seed", &seed]);
            fresh.extend(["--ppo-json".into(), json(id, ppo)?, "--run-json".into(), json(id, &per_actor(run, rc))?]);
            fresh.extend(env_json);
            learner_argv(run, cx, fresh, cx.checkpoint_every, Vec::new())
        }
        RunWork::Selector { env_id, skills, learner, run: rc, options, t_option, .. } => {
            // The selector's own seed (its `selector_seeds` entry), not its skills'.
            let seed = rc.seed.to_string();
            let mut skill_args = Vec::new();
            for s in skills {
                let ck = cx.skill_checkpoints.get(&s.run_id).ok_or_else(|| LaunchError::Unsupported { run: id.into(), reason: format!("no checkpoint given for skill run {}", s.run_id) })?;
                skill_args.extend(["--skill".into(), format!("{}={}", s.name, ck.display())]);
                if let Some(goal) = &s.goal {
                    skill_args.extend(["--skill-goal".into(), format!("{}={}", s.name, json(id, goal)?)]);
                }
            }
            match learner {
                SelectorLearner::Ddqn(c) => {
                    // The learner serves the skills' files to its actors (run artifacts), so
                    // only it reads the skill runs' checkpoints.
                    let mut fresh = to(&["--algo", "ddqn", "--env", env_id, "--seed", &seed, "--t-option", &t_option.to_string()]);
                    fresh.extend(skill_args);
                    fresh.extend(["--ddqn-json".into(), json(id, c)?, "--run-json".into(), json(id, &per_actor(run, rc))?, "--options-json".into(), json(id, options)?]);
                    learner_argv(run, cx, fresh, DDQN_CHECKPOINT_EVERY, eval_args(run))
                }
                SelectorLearner::Ppo(c) => {
                    let mut args = to(&["--env", env_id, "--out", out]);
                    args.extend(skill_args);
                    args.extend(["--algorithm".into(), "ppo".into(), "--config-json".into(), json(id, c)?, "--run-json".into(), json(id, rc)?, "--options-json".into(), json(id, options)?]);
                    args.extend(to(&["--t-option", &t_option.to_string(), "--steps", &steps, "--seed", &seed]));
                    if cx.resume {
                        args.push("--resume".into());
                    }
                    args.extend(eval_args(run));
                    MainArgv { bin: "devvfs-train-selector", label: "train-selector", args }
                }
            }
        }
        RunWork::Hiro { env_id, hiro, run: rc, .. } => {
            // Continues from its checkpoint when an interrupted start left one (--resume).
            let mut args = to(&["--env", env_id, "--out", out, "--steps", &steps, "--seed", &seed]);
            if cx.resume {
                args.push("--resume".into());
            }
            args.extend(["--hiro-json".into(), json(id, hiro)?, "--run-json".into(), json(id, rc)?]);
            args.extend(eval_args(run));
            MainArgv { bin: "devvfs-train-hiro", label: "train-hiro", args }
        }
    })
}

/// A distributed run's learner: `--resume` (an interrupted run: everything else comes from its
/// checkpoint) or the new run's flags `fresh`, then the serving flags every run's learner
/// takes (folder, budget, address, checkpoints, actors) and `extra`.
fn learner_argv(run: &RunPlan, cx: &ArgvContext, fresh: Vec<String>, checkpoint_every: u64, extra: Vec<String>) -> MainArgv {
    let mut args = if cx.resume { vec!["--resume".to_string()] } else { fresh };
    let (steps, every, actors) = (run.budget_steps.to_string(), checkpoint_every.to_string(), run.resources.actors.max(1).to_string());
    args.extend(["--out", cx.out.as_str(), "--steps", &steps, "--listen", &cx.listen, "--checkpoint-every", &every, "--min-actors", &actors].map(String::from));
    args.extend(extra);
    MainArgv { bin: "learner", label: "learner", args }
}

/// The run's RunConfig as each of its actors runs it: `resources.envs_per_actor` environments.
fn per_actor(run: &RunPlan, rc: &devvfs_sampling::RunConfig) -> devvfs_sampling::RunConfig {
    devvfs_sampling::RunConfig { num_envs: run.resources.envs_per_actor.max(1) as usize, ..rc.clone() }
}

/// The evaluation flags of the trainers that record their own evaluation episodes (selectors,
/// HIRO-PPO): the same seeds as the PPO runs' recordings (job.rs).
fn eval_args(run: &RunPlan) -> Vec<String> {
    let (first, step) = (crate::plan::eval_seed(run.seed, 0), crate::plan::EVAL_SEED_STEP);
    ["--eval-episodes".into(), run.eval_episodes.to_string(), "--eval-seed".into(), first.to_string(), "--eval-seed-step".into(), step.to_string()].into()
}

/// The command line of actor `name` of a distributed PPO run whose learner is at `learner_url`.
pub fn actor_argv(learner_url: &str, name: &str) -> Vec<String> {
    ["--learner", learner_url, "--name", name, "--give-up-after-s", "30"].map(String::from).into()
}

/// The last (up to) three lines of `logs/LABEL.err`, joined with ` | ` (for failure messages).
pub fn err_tail(logs: &Path, label: &str) -> String {
    let tail = std::fs::read_to_string(logs.join(format!("{label}.err"))).unwrap_or_default();
    let last: Vec<&str> = tail.lines().rev().take(3).collect();
    last.into_iter().rev().collect::<Vec<_>>().join(" | ")
}

struct Proc {
    label: String,
    child: Child,
    done: bool,
}

/// A run of local processes: the first is the main one (learner or trainer).
struct LocalRun {
    run: String,
    procs: Vec<Proc>,
    logs: PathBuf,
    /// Actors still to start once the learner wrote its address: (binary, count, addr file).
    pending_actors: Option<(PathBuf, u32, PathBuf)>,
    note: String,
    started: Instant,
}

/// Makes the child die with this process's thread (PR_SET_PDEATHSIG) and gives it its own
/// process group (so a terminal's Ctrl-C reaches the orchestrator, which then stops it).
fn tie_to_parent(cmd: &mut Command) {
    use std::os::unix::process::CommandExt;
    let parent = std::process::id() as libc::pid_t;
    // SAFETY: only async-signal-safe calls (prctl, getppid, _exit) between fork and exec.
    unsafe {
        cmd.pre_exec(move || {
            if libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGKILL as libc::c_ulong, 0, 0, 0) != 0 {
                return Err(std::io::Error::last_os_error());
            }
            // The parent may have died before prctl took effect.
            if libc::getppid() != parent {
                libc::_exit(1);
            }
            Ok(())
        });
    }
    cmd.process_group(0);
}

impl LocalRun {
    fn spawn(&mut self, bin: PathBuf, label: &str, args: &[String]) -> Result<(), LaunchError> {
        let file = |ext: &str| {
            let p = self.logs.join(format!("{label}.{ext}"));
            std::fs::OpenOptions::new().create(true).append(true).open(&p).map_err(|source| LaunchError::Io { path: p, source })
        };
        let (out, err) = (file("out")?, file("err")?);
        let mut cmd = Command::new(&bin);
        cmd.args(args).stdin(Stdio::null()).stdout(out).stderr(err);
        tie_to_parent(&mut cmd);
        let child = cmd.spawn().map_err(|source| LaunchError::Spawn { run: self.run.clone(), what: bin.display().to_string(), source })?;
        self.procs.push(Proc { label: label.into(), child, done: false });
        Ok(())
    }

    fn signal_all(&mut self, sig: libc::c_int) {
        for p in self.procs.iter_mut().filter(|p| !p.done) {
            // SAFETY: kill(2) on our own child's pid.
            unsafe {
                libc::kill(p.child.id() as libc::pid_t, sig);
            }
        }
    }

    fn reap(&mut self) {
        for p in self.procs.iter_mut().filter(|p| !p.done) {
            if let Ok(Some(_)) = p.child.try_wait() {
                p.done = true;
            }
        }
    }

    fn stop_helpers(&mut self, grace: Duration) {
        // Actors end by themselves when the learner ends the run; give them a moment.
        let t = Instant::now();
        loop {
            self.reap();
            if self.procs.iter().all(|p| p.done) || t.elapsed() >= grace {
                break;
            }
            std::thread::sleep(Duration::from_millis(50));
        }
        self.signal_all(libc::SIGKILL);
        for p in self.procs.iter_mut().filter(|p| !p.done) {
            let _ = p.child.wait();
            p.done = true;
        }
    }
}

impl RunHandle for LocalRun {
    fn poll(&mut self) -> Result<RunPoll, LaunchError> {
        self.reap();
        if let Some((bin, n, addr_file)) = self.pending_actors.clone() {
            if let Some(addr) = std::fs::read_to_string(&addr_file).ok().map(|s| s.trim().to_string()).filter(|s| !s.is_empty()) {
                self.pending_actors = None;
                for i in 0..n {
                    let label = format!("actor-{i}");
                    let args = ["--learner".to_string(), format!("http://{addr}"), "--name".into(), label.clone(), "--give-up-after-s".into(), "30".into()];
                    self.spawn(bin.clone(), &label, &args)?;
                }
            }
        }
        let main = &mut self.procs[0];
        if !main.done {
            // Actors that die early (before the learner's end) leave the learner waiting: say so.
            let dead_actors: Vec<String> = self.procs[1..].iter_mut().filter_map(|p| p.child.try_wait().ok().flatten().filter(|s| !s.success()).map(|_| p.label.clone())).collect();
            if !dead_actors.is_empty() && self.procs[1..].iter().all(|p| p.done) {
                self.signal_all(libc::SIGTERM);
                self.stop_helpers(Duration::from_secs(10));
                return Ok(RunPoll::Exited { success: false, detail: format!("every actor failed ({}); see logs/", dead_actors.join(", ")) });
            }
            return Ok(RunPoll::Running);
        }
        let status = self.procs[0].child.wait().map_err(|source| LaunchError::Io { path: self.logs.clone(), source })?;
        let label = self.procs[0].label.clone();
        self.stop_helpers(Duration::from_secs(5));
        let success = status.success();
        let detail = if success {
            format!("{label} finished in {:.1}s", self.started.elapsed().as_secs_f64())
        } else {
            format!("{label} exited with {status}: {}", err_tail(&self.logs, &label))
        };
        Ok(RunPoll::Exited { success, detail })
    }

    fn cancel(&mut self, grace: Duration) {
        self.pending_actors = None;
        self.reap();
        self.signal_all(libc::SIGTERM);
        self.stop_helpers(grace);
    }

    fn logs(&self) -> Vec<PathBuf> {
        let mut v = Vec::new();
        for p in &self.procs {
            v.push(self.logs.join(format!("{}.out", p.label)));
            v.push(self.logs.join(format!("{}.err", p.label)));
        }
        v
    }

    fn note(&self) -> String {
        self.note.clone()
    }
}

impl Drop for LocalRun {
    fn drop(&mut self) {
        self.reap();
        self.signal_all(libc::SIGKILL);
        for p in self.procs.iter_mut().filter(|p| !p.done) {
            let _ = p.child.wait();
        }
    }
}

/// The launcher a spec's `launcher:` names, over `local`'s binaries and command lines.
pub fn for_spec(spec: &crate::spec::LauncherSpec, local: LocalLauncher) -> std::sync::Arc<dyn Launcher> {
    match spec.kind {
        crate::spec::LauncherKind::Local => std::sync::Arc::new(local),
        crate::spec::LauncherKind::Slurm => std::sync::Arc::new(crate::slurm::SlurmLauncher::new(local, spec.slurm.clone().unwrap_or_default())),
    }
}
