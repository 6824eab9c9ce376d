//! The job folder and the job loop: a [`Plan`] runs through a [`Launcher`] into
//! `OUT/JOB/` and leaves, per run, what people and resumption need.
//!
//! ```text
//! OUT/JOB/spec.yaml            the spec as submitted          OUT/JOB/plan.json   the resolved plan
//! OUT/JOB/status.json          the job's status (atomic)      OUT/JOB/.lock       held while a job runs
//! OUT/JOB/curves.png           mean return of the skills and baselines against env steps (selector-curves.png: selectors)
//! OUT/JOB/runs/RUN_ID/         the run folder (the binary's --out):
//!     run.json                 the resolved run (with its fingerprint)
//!     state.json               the run's state (atomic: tmp + rename)
//!     checkpoints/update-N/    (learner, selector) or checkpoint/ (devvfs-train-ppo)
//!     progress.jsonl           the learner's and selector's own progress lines
//!     metrics/metrics.csv + metrics/events.out.tfevents.*   every update's metrics, written by
//!                              the trainer (devvfs_algos::metrics; names: docs/spec.md); the
//!                              job's status follows metrics.csv
//!     logs/PROC.out, logs/PROC.err
//!     recordings/eval-seed-S.mcap   the deterministic evaluation episodes, one file each (S =
//!                              plan::eval_seed(seed, k); PPO runs: recorded here; selector and
//!                              HIRO runs: by their trainer, named in summary.json)
//!     done.json                written last, atomically, with the run's fingerprint and the
//!                              evaluation's success rate (crate::success)
//! ```
//!
//! Resuming: submitting the same spec again skips runs whose `done.json` carries their
//! fingerprint; other runs start again in their folder (the launcher resumes from their
//! checkpoints where the binary can). A run folder left by a different fingerprint (the spec
//! changed what the run learns) is moved aside to `RUN_ID.stale-UNIXTIME` first. Every file
//! the loop writes is written whole (tmp + rename), so a kill -9 at any moment loses nothing
//! finished.

use std::collections::{BTreeMap, HashSet, VecDeque};
use std::io::{Read, Seek, SeekFrom};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use serde::{Deserialize, Serialize};

use crate::launcher::{final_checkpoint, LaunchError, Launcher, RunContext, RunHandle, RunPoll};
use crate::plan::{Plan, RunKind, RunPlan, RunWork};

/// Why a job could not run.
#[derive(Debug, thiserror::Error)]
pub enum JobError {
    #[error(transparent)]
    Launch(#[from] LaunchError),
    #[error("{}: {source}", path.display())]
    Io { path: PathBuf, source: std::io::Error },
    #[error("job folder {} is in use by another orchestrator (its .lock is held)", path.display())]
    Busy { path: PathBuf },
    #[error("{0}")]
    Encode(String),
}

fn io_err(path: &Path) -> impl FnOnce(std::io::Error) -> JobError + '_ {
    move |source| JobError::Io { path: path.to_path_buf(), source }
}

/// Writes `bytes` to `path` whole: a temporary file beside it, synced, then renamed over it.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), JobError> {
    use std::io::Write;
    if let Some(d) = path.parent() {
        std::fs::create_dir_all(d).map_err(io_err(d))?;
    }
    let name = path.file_name().map(|n| n.to_string_lossy().to_string()).unwrap_or_default();
    let tmp = path.with_file_name(format!(".{name}.tmp"));
    let mut f = std::fs::File::create(&tmp).map_err(io_err(&tmp))?;
    f.write_all(bytes).and_then(|_| f.sync_all()).map_err(io_err(&tmp))?;
    std::fs::rename(&tmp, path).map_err(io_err(path))
}

fn write_json(path: &Path, v: &impl Serialize) -> Result<(), JobError> {
    let bytes = serde_json::to_vec_pretty(v).map_err(|e| JobError::Encode(e.to_string()))?;
    write_atomic(path, &bytes)
}

fn unix_now() -> f64 {
    SystemTime::now().duration_since(UNIX_EPOCH).map(|d| d.as_secs_f64()).unwrap_or(0.0)
}

/// A run's life in a job.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RunState {
    Pending,
    Running,
    Done,
    Failed,
    Cancelled,
    /// Found done (same fingerprint) from an earlier submission.
    Skipped,
}

impl RunState {
    pub fn finished(self) -> bool {
        matches!(self, RunState::Done | RunState::Skipped)
    }
    pub fn terminal(self) -> bool {
        !matches!(self, RunState::Pending | RunState::Running)
    }
}

/// What `status` shows of a run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RunStatus {
    pub id: String,
    pub kind: String,
    pub state: RunState,
    pub steps: u64,
    pub budget_steps: u64,
    pub updates: u64,
    pub mean_return: Option<f64>,
    /// Fraction of the finished run's evaluation episodes that reached the task's goal
    /// (crate::success; PPO runs: their recorded episodes, selectors: their greedy evaluation);
    /// `None` while running or where the task defines no success.
    pub success_rate: Option<f64>,
    pub eta_s: Option<f64>,
    pub wall_s: f64,
    pub message: String,
    pub depends_on: Vec<String>,
}

/// A job's life.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum JobState {
    Running,
    Done,
    Failed,
    Cancelled,
}

/// What `status` shows of a job (also `OUT/JOB/status.json`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct JobStatus {
    pub name: String,
    pub state: JobState,
    pub out_dir: PathBuf,
    pub runs: Vec<RunStatus>,
    pub wall_s: f64,
    pub message: String,
}

/// `done.json`: the run finished with this fingerprint.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DoneMarker {
    pub fingerprint: String,
    pub steps: u64,
    pub checkpoint: PathBuf,
    /// The first evaluation episode's recording (`recordings[0]`).
    pub recording: Option<PathBuf>,
    /// Every evaluation episode's recording, in episode order.
    #[serde(default)]
    pub recordings: Vec<PathBuf>,
    pub finished_unix_s: f64,
    /// Success rate of the evaluation episodes and how many it counts (crate::success).
    #[serde(default)]
    pub success_rate: Option<f64>,
    #[serde(default)]
    pub success_episodes: usize,
}

/// The layout of a job folder.
#[derive(Clone, Debug)]
pub struct JobFolder {
    pub root: PathBuf,
}

impl JobFolder {
    pub fn new(root: PathBuf) -> Self {
        JobFolder { root }
    }
    pub fn run_dir(&self, run_id: &str) -> PathBuf {
        self.root.join("runs").join(run_id)
    }
    pub fn status_path(&self) -> PathBuf {
        self.root.join("status.json")
    }
    /// The run's `done.json`, when it carries `fingerprint`.
    pub fn done_marker(&self, run: &RunPlan) -> Option<DoneMarker> {
        let text = std::fs::read(self.run_dir(&run.id).join("done.json")).ok()?;
        serde_json::from_slice::<DoneMarker>(&text).ok().filter(|m| m.fingerprint == run.fingerprint)
    }
    /// The job's last written status.
    pub fn read_status(&self) -> Option<JobStatus> {
        serde_json::from_slice(&std::fs::read(self.status_path()).ok()?).ok()
    }
}

/// Holds `.lock` (flock) for the job's lifetime; the kernel drops it when the process dies.
struct JobLock(#[allow(dead_code)] std::fs::File);

fn lock(root: &Path) -> Result<JobLock, JobError> {
    use std::os::unix::io::AsRawFd;
    let p = root.join(".lock");
    let f = std::fs::OpenOptions::new().create(true).truncate(false).write(true).open(&p).map_err(io_err(&p))?;
    // SAFETY: flock on a descriptor we own.
    if unsafe { libc::flock(f.as_raw_fd(), libc::LOCK_EX | libc::LOCK_NB) } != 0 {
        return Err(JobError::Busy { path: root.to_path_buf() });
    }
    Ok(JobLock(f))
}

/// How the loop runs.
#[derive(Clone, Debug)]
pub struct JobOptions {
    /// Cores the runs may use together (a run wider than this still runs, alone).
    pub max_cores: u32,
    pub poll: Duration,
    /// How long cancelled processes get to stop (SIGTERM) before they are killed.
    pub cancel_grace: Duration,
    /// Record the evaluation episodes of finished PPO runs (`RunPlan::eval_episodes`).
    pub record_eval: bool,
}

impl Default for JobOptions {
    fn default() -> Self {
        JobOptions { max_cores: 2, poll: Duration::from_millis(200), cancel_grace: Duration::from_secs(10), record_eval: true }
    }
}

/// Checks every run with the launcher (nothing starts when one cannot run).
pub fn check(plan: &Plan, launcher: &dyn Launcher) -> Result<(), JobError> {
    for r in &plan.runs {
        launcher.check(r)?;
    }
    Ok(())
}

/// Follows a run's `metrics/metrics.csv` (its trainer writes it) for the run's status: steps,
/// updates, mean return and an ETA. Reads what was appended since the last call; a file
/// replaced by another (new columns, or a restarted run trimming it) is read again from the
/// start.
struct Tracker {
    path: PathBuf,
    /// The file last read (device, inode): another one is read from the start.
    file: Option<(u64, u64)>,
    /// Bytes of it read so far.
    offset: u64,
    /// Its header (empty until read).
    columns: Vec<String>,
    /// An incomplete last line, completed by the next read.
    partial: String,
    /// (time, steps) of recent rows, for the ETA.
    samples: VecDeque<(Instant, u64)>,
}

/// The status fields of one metrics row.
struct Line {
    steps: u64,
    update: u64,
    mean_return: Option<f64>,
}

impl Tracker {
    fn new(run_dir: &Path) -> Self {
        let path = run_dir.join(devvfs_algos::metrics::METRICS_DIR).join(devvfs_telemetry::metrics::CSV_FILE);
        Tracker { path, file: None, offset: 0, columns: Vec::new(), partial: String::new(), samples: VecDeque::new() }
    }

    /// New complete rows since the last call.
    fn read_new(&mut self) -> Vec<Line> {
        use std::os::unix::fs::MetadataExt;
        let Ok(mut f) = std::fs::File::open(&self.path) else { return Vec::new() };
        let Ok(meta) = f.metadata() else { return Vec::new() };
        let file = Some((meta.dev(), meta.ino()));
        if file != self.file || meta.len() < self.offset {
            (self.file, self.offset) = (file, 0);
            self.columns.clear();
            self.partial.clear();
        }
        if f.seek(SeekFrom::Start(self.offset)).is_err() {
            return Vec::new();
        }
        let mut buf = String::new();
        let Ok(n) = f.read_to_string(&mut buf) else { return Vec::new() };
        self.offset += n as u64;
        self.partial.push_str(&buf);
        let mut out = Vec::new();
        while let Some(i) = self.partial.find('\n') {
            let line: String = self.partial.drain(..=i).collect();
            let fields: Vec<&str> = line.trim_end().split(',').collect();
            if self.columns.is_empty() {
                self.columns = fields.iter().map(|c| c.to_string()).collect();
                continue;
            }
            let col = |name: &str| self.columns.iter().position(|c| c == name).and_then(|k| fields.get(k)).and_then(|v| v.parse::<f64>().ok());
            let Some(steps) = fields.first().and_then(|s| s.parse::<u64>().ok()) else { continue };
            out.push(Line {
                steps,
                update: col(devvfs_algos::metrics::names::UPDATES).map_or(0, |u| u as u64),
                mean_return: col(devvfs_algos::metrics::names::EPISODIC_RETURN),
            });
        }
        out
    }

    fn update(&mut self, st: &mut RunStatus) -> bool {
        let lines = self.read_new();
        let Some(last) = lines.last() else { return false };
        st.steps = last.steps;
        st.updates = last.update;
        st.mean_return = last.mean_return.or(st.mean_return);
        let now = Instant::now();
        self.samples.push_back((now, last.steps));
        while self.samples.len() > 2 && self.samples.front().is_some_and(|(t, _)| now.duration_since(*t) > Duration::from_secs(30)) {
            self.samples.pop_front();
        }
        if let (Some(&(t0, s0)), Some(&(t1, s1))) = (self.samples.front(), self.samples.back()) {
            let dt = t1.duration_since(t0).as_secs_f64();
            if dt > 0.5 && s1 > s0 {
                st.eta_s = Some(st.budget_steps.saturating_sub(s1) as f64 / ((s1 - s0) as f64 / dt));
            }
        }
        true
    }
}

struct Active {
    index: usize,
    handle: Box<dyn RunHandle>,
    tracker: Tracker,
    started: Instant,
}

/// The finished run's evaluation: its recordings, one per evaluation episode (PPO runs:
/// `run.eval_episodes` deterministic episodes recorded here; selector and HIRO-PPO runs: those
/// their trainer recorded, named in its summary.json), and the success rate with the number of
/// episodes it counts.
fn evaluation(run: &RunPlan, checkpoint: &Path, run_dir: &Path, record: bool) -> (Vec<PathBuf>, Option<(f64, usize)>) {
    let env_id = run.work.env_id();
    if matches!(run.work, RunWork::Selector { .. } | RunWork::Hiro { .. }) {
        let summary = run_dir.join("summary.json");
        let recordings = std::fs::read(&summary)
            .ok()
            .and_then(|b| serde_json::from_slice::<serde_json::Value>(&b).ok())
            .map(|v| crate::success::selector_recordings(&v).into_iter().flatten().filter(|p| p.is_file()).collect())
            .unwrap_or_default();
        return (recordings, crate::success::rate(env_id, &crate::success::selector_ends(&summary)));
    }
    let recordings: Vec<PathBuf> = if record { (0..run.eval_episodes).map_while(|k| record_eval(run, checkpoint, run_dir, k)).collect() } else { Vec::new() };
    let ends: Vec<crate::success::EpisodeEnd> = recordings.iter().filter_map(|p| crate::success::recording_end(p)).collect();
    (recordings, crate::success::rate(env_id, &ends))
}

/// The environment steps a checkpoint was trained for, from its meta.json (a learner's
/// `runner.distributed.steps` or an in-process trainer's `runner.collector.steps`); 0 when it
/// says none.
fn checkpoint_steps(dir: &Path) -> u64 {
    let meta: Option<serde_json::Value> = std::fs::read(dir.join("meta.json")).ok().and_then(|b| serde_json::from_slice(&b).ok());
    let runner = meta.as_ref().map(|m| &m["runner"]);
    runner.and_then(|r| r["distributed"]["steps"].as_u64().or_else(|| r["collector"]["steps"].as_u64())).unwrap_or(0)
}

impl DoneMarker {
    /// The marker of `run` finished now: its steps, final checkpoint, evaluation recordings and
    /// success (rate, episodes judged).
    fn new(run: &RunPlan, steps: u64, checkpoint: PathBuf, recordings: Vec<PathBuf>, success: Option<(f64, usize)>) -> Self {
        DoneMarker {
            fingerprint: run.fingerprint.clone(),
            steps,
            checkpoint,
            recording: recordings.first().cloned(),
            recordings,
            finished_unix_s: unix_now(),
            success_rate: success.map(|s| s.0),
            success_episodes: success.map_or(0, |s| s.1),
        }
    }
}

/// Records deterministic evaluation episode `episode` of a finished PPO run's policy
/// (`recordings/eval-seed-S.mcap`, S = [`crate::plan::eval_seed`]).
fn record_eval(run: &RunPlan, checkpoint: &Path, run_dir: &Path, episode: u32) -> Option<PathBuf> {
    let RunWork::Ppo { env_id, env_config, .. } = &run.work else { return None };
    let seed = crate::plan::eval_seed(run.seed, episode);
    let out = run_dir.join("recordings").join(format!("eval-seed-{seed}.mcap"));
    if let Some(d) = out.parent() {
        std::fs::create_dir_all(d).ok()?;
    }
    let opts = devvfs_telemetry::record::RecordEpisode { checkpoint: checkpoint.to_path_buf(), env_id: env_id.clone(), seed, out: out.clone(), max_steps: None, goal: None };
    let res = match crate::spec::make_env(env_id, env_config) {
        Ok(mut env) => devvfs_telemetry::record::record_episode_with_env(env.as_mut(), env_config.clone(), &opts),
        Err(e) => {
            tracing::warn!(run = %run.id, error = %e, "evaluation environment");
            return None;
        }
    };
    match res {
        Ok(s) => Some(s.path),
        Err(e) => {
            tracing::warn!(run = %run.id, error = %e, "evaluation recording");
            None
        }
    }
}

/// The plan.json of a submission: `plan`'s runs, then those of the folder's earlier plan.json
/// that `plan` does not have (a `--seeds`/`--only` submission keeps what earlier ones planned,
/// so `orchestrator report` still sees their runs). Both lists are in dependency order and an
/// earlier run depends only on runs of its own plan, so the union is too.
pub fn with_earlier_runs(plan: &Plan, earlier: Option<&Plan>) -> Plan {
    let mut merged = plan.clone();
    if let Some(e) = earlier.filter(|e| e.job_name == plan.job_name) {
        let have: HashSet<&str> = plan.runs.iter().map(|r| r.id.as_str()).collect();
        merged.runs.extend(e.runs.iter().filter(|r| !have.contains(r.id.as_str())).cloned());
    }
    merged
}

/// Prepares the folder (spec, plan, lock), then runs every run of `plan` that is not done,
/// dependencies first, as cores allow, until all ended or `cancel` is set. `on_change` sees
/// the status after every change. Returns the final status.
pub fn run_job(plan: &Plan, spec_text: &str, launcher: &dyn Launcher, opts: &JobOptions, cancel: &AtomicBool, mut on_change: impl FnMut(&JobStatus)) -> Result<JobStatus, JobError> {
    check(plan, launcher)?;
    let folder = JobFolder::new(plan.out_dir.clone());
    std::fs::create_dir_all(&folder.root).map_err(io_err(&folder.root))?;
    let _lock = lock(&folder.root)?;
    write_atomic(&folder.root.join("spec.yaml"), spec_text.as_bytes())?;
    let plan_path = folder.root.join("plan.json");
    let earlier: Option<Plan> = std::fs::read(&plan_path).ok().and_then(|b| serde_json::from_slice(&b).ok());
    write_json(&plan_path, &with_earlier_runs(plan, earlier.as_ref()))?;
    let t0 = Instant::now();
    let mut status = JobStatus {
        name: plan.job_name.clone(),
        state: JobState::Running,
        out_dir: folder.root.clone(),
        runs: plan
            .runs
            .iter()
            .map(|r| RunStatus {
                id: r.id.clone(),
                kind: r.kind.as_str().into(),
                state: RunState::Pending,
                steps: 0,
                budget_steps: r.budget_steps,
                updates: 0,
                mean_return: None,
                success_rate: None,
                eta_s: None,
                wall_s: 0.0,
                message: String::new(),
                depends_on: r.depends_on.clone(),
            })
            .collect(),
        wall_s: 0.0,
        message: String::new(),
    };
    let mut finished: HashSet<String> = HashSet::new();
    for (i, r) in plan.runs.iter().enumerate() {
        let dir = folder.run_dir(&r.id);
        if let Some(m) = folder.done_marker(r) {
            let st = &mut status.runs[i];
            st.state = RunState::Skipped;
            st.steps = m.steps;
            st.success_rate = m.success_rate;
            st.message = "done in an earlier submission".into();
            finished.insert(r.id.clone());
            continue;
        }
        // A folder from another fingerprint is moved aside, never mixed with this run.
        let old: Option<RunPlan> = std::fs::read(dir.join("run.json")).ok().and_then(|b| serde_json::from_slice(&b).ok());
        if old.is_some_and(|o| o.fingerprint != r.fingerprint) {
            let aside = dir.with_file_name(format!("{}.stale-{}", dir.file_name().unwrap_or_default().to_string_lossy(), unix_now() as u64));
            std::fs::rename(&dir, &aside).map_err(io_err(&dir))?;
            tracing::info!(run = %r.id, to = %aside.display(), "the spec changed this run: old folder moved aside");
        }
    }
    let write_status = |s: &JobStatus| {
        if let Err(e) = write_json(&folder.status_path(), s) {
            tracing::warn!(error = %e, "status.json");
        }
    };
    let set_state = |plan_run: &RunPlan, st: &RunStatus| {
        let _ = write_json(&folder.run_dir(&plan_run.id).join("state.json"), &serde_json::json!({ "state": st.state, "steps": st.steps, "message": st.message, "updated_unix_s": unix_now() }));
    };
    on_change(&status);
    write_status(&status);
    let mut active: Vec<Active> = Vec::new();
    let mut last_write = Instant::now();
    let mut cancelled = false;
    loop {
        let mut changed = false;
        if cancel.load(Ordering::SeqCst) && !cancelled {
            cancelled = true;
            for a in active.iter_mut() {
                a.handle.cancel(opts.cancel_grace);
                let st = &mut status.runs[a.index];
                a.tracker.update(st);
                st.state = RunState::Cancelled;
                st.message = "cancelled".into();
                st.eta_s = None;
                set_state(&plan.runs[a.index], st);
            }
            active.clear();
            for st in status.runs.iter_mut().filter(|s| s.state == RunState::Pending) {
                st.state = RunState::Cancelled;
                st.message = "cancelled before it started".into();
            }
            changed = true;
        }
        // Poll the running ones.
        let mut i = 0;
        while i < active.len() {
            let a = &mut active[i];
            let st = &mut status.runs[a.index];
            changed |= a.tracker.update(st);
            st.wall_s = a.started.elapsed().as_secs_f64();
            let poll = match a.handle.poll() {
                Ok(p) => p,
                Err(e) => RunPoll::Exited { success: false, detail: e.to_string() },
            };
            if let RunPoll::Exited { success, detail } = poll {
                let r = &plan.runs[a.index];
                let dir = folder.run_dir(&r.id);
                a.tracker.update(st);
                st.eta_s = None;
                let ck = final_checkpoint(&dir);
                match (success, ck) {
                    (true, Some(ck)) => {
                        let (recordings, success) = evaluation(r, &ck, &dir, opts.record_eval);
                        st.success_rate = success.map(|s| s.0);
                        let marker = DoneMarker::new(r, st.steps, ck, recordings, success);
                        match write_json(&dir.join("done.json"), &marker) {
                            Ok(()) => {
                                st.state = RunState::Done;
                                st.message = detail;
                                finished.insert(r.id.clone());
                            }
                            Err(e) => {
                                st.state = RunState::Failed;
                                st.message = format!("writing done.json: {e}");
                            }
                        }
                    }
                    (true, None) => {
                        st.state = RunState::Failed;
                        st.message = format!("{detail}, but left no checkpoint in {}", dir.display());
                    }
                    (false, _) => {
                        st.state = RunState::Failed;
                        st.message = detail;
                    }
                }
                set_state(r, st);
                active.swap_remove(i);
                changed = true;
            } else {
                // The launcher's note may change while the run runs (a Slurm job's state).
                let note = a.handle.note();
                if note != st.message {
                    st.message = note;
                    set_state(&plan.runs[a.index], st);
                    changed = true;
                }
                i += 1;
            }
        }
        // Runs whose dependencies failed or were cancelled cannot start.
        for k in 0..plan.runs.len() {
            if status.runs[k].state != RunState::Pending {
                continue;
            }
            let blocked = plan.runs[k].depends_on.iter().find(|d| status.runs.iter().any(|s| &s.id == *d && s.state.terminal() && !s.state.finished()));
            if let Some(d) = blocked {
                status.runs[k].state = RunState::Failed;
                status.runs[k].message = format!("dependency {d} did not finish");
                changed = true;
            }
        }
        // Start what is ready, as cores allow.
        if !cancelled {
            let used: u32 = active.iter().map(|a| plan.runs[a.index].resources.cores).sum();
            let mut used = used;
            for r in plan.ready(&finished) {
                let k = plan.runs.iter().position(|x| x.id == r.id).unwrap_or(0);
                if status.runs[k].state != RunState::Pending {
                    continue;
                }
                if !active.is_empty() && used + r.resources.cores > opts.max_cores {
                    break;
                }
                let dir = folder.run_dir(&r.id);
                std::fs::create_dir_all(&dir).map_err(io_err(&dir))?;
                write_json(&dir.join("run.json"), r)?;
                if let RunWork::Ppo { pretrained: Some(ck), .. } = &r.work {
                    // Nothing to train: evaluate the given checkpoint and mark the run done.
                    let st = &mut status.runs[k];
                    let (recordings, success) = evaluation(r, ck, &dir, opts.record_eval);
                    let steps = checkpoint_steps(ck);
                    let marker = DoneMarker::new(r, steps, ck.clone(), recordings, success);
                    match write_json(&dir.join("done.json"), &marker) {
                        Ok(()) => {
                            (st.state, st.steps, st.success_rate) = (RunState::Done, steps, marker.success_rate);
                            st.message = format!("pretrained: {} ({steps} steps)", ck.display());
                            finished.insert(r.id.clone());
                        }
                        Err(e) => {
                            st.state = RunState::Failed;
                            st.message = format!("writing done.json: {e}");
                        }
                    }
                    set_state(r, st);
                    changed = true;
                    continue;
                }
                let dep_dirs: BTreeMap<String, PathBuf> = r.depends_on.iter().map(|d| (d.clone(), folder.run_dir(d))).collect();
                let ctx = RunContext { run_dir: dir.clone(), dep_dirs };
                let st = &mut status.runs[k];
                match launcher.start(r, &ctx) {
                    Ok(handle) => {
                        st.state = RunState::Running;
                        st.message = handle.note();
                        let tracker = Tracker::new(&dir);
                        active.push(Active { index: k, handle, tracker, started: Instant::now() });
                        used += r.resources.cores;
                        tracing::info!(run = %r.id, note = %st.message, "run started");
                    }
                    Err(e) => {
                        st.state = RunState::Failed;
                        st.message = e.to_string();
                    }
                }
                set_state(r, st);
                changed = true;
            }
        }
        status.wall_s = t0.elapsed().as_secs_f64();
        if active.is_empty() && !status.runs.iter().any(|s| s.state == RunState::Pending && !cancelled) {
            break;
        }
        if changed {
            on_change(&status);
        }
        if changed || last_write.elapsed() > Duration::from_secs(1) {
            write_status(&status);
            last_write = Instant::now();
        }
        std::thread::sleep(opts.poll);
    }
    let failed = status.runs.iter().filter(|s| s.state == RunState::Failed).count();
    status.state = if cancelled {
        JobState::Cancelled
    } else if failed > 0 {
        JobState::Failed
    } else {
        JobState::Done
    };
    let done = status.runs.iter().filter(|s| s.state.finished()).count();
    status.message = format!("{done} of {} runs finished, {failed} failed", status.runs.len());
    status.wall_s = t0.elapsed().as_secs_f64();
    draw_curves(plan, &plan.out_dir);
    write_status(&status);
    on_change(&status);
    Ok(status)
}

/// The job's learning curves, for people: `curves.png` (mean return of the skill and baseline
/// runs against environment steps) and `selector-curves.png` (selectors, against decisions).
fn draw_curves(plan: &Plan, root: &Path) {
    let csvs = |kinds: &[RunKind]| -> Vec<(String, PathBuf)> {
        plan.runs.iter().filter(|r| kinds.contains(&r.kind)).map(|r| (r.id.clone(), root.join("runs").join(&r.id).join("metrics/metrics.csv"))).collect()
    };
    for (kinds, file, title) in [
        (&[RunKind::Skill, RunKind::Baseline][..], "curves.png", "mean return - env steps"),
        (&[RunKind::Selector][..], "selector-curves.png", "selector mean return - decisions"),
    ] {
        if let Err(e) = devvfs_telemetry::metrics::plot_metric(&csvs(kinds), devvfs_algos::metrics::names::EPISODIC_RETURN, title, &root.join(file)) {
            tracing::warn!(error = %e, file, "could not draw the learning curves");
        }
    }
}

/// The runs of `kind` in `plan` (for tests and tables).
pub fn runs_of(plan: &Plan, kind: RunKind) -> Vec<&RunPlan> {
    plan.runs.iter().filter(|r| r.kind == kind).collect()
}
