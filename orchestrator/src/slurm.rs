//! The Slurm launcher (`launcher: {kind: slurm}`): each run becomes one Slurm batch job whose
//! script (`RUN/slurm-job.sh`) runs exactly the processes [`LocalLauncher`] would run, followed
//! with `scontrol show job` (`sacct` once slurmctld forgot the job), cancelled with `scancel`,
//! and submitted again (resuming from its checkpoints) after a node failure.
//!
//! - One node per run: the script starts the main process (learner or trainer) and, for a
//!   distributed PPO run, its actors beside the learner on that node (loopback gRPC, as
//!   locally), with `--cpus-per-task = resources.cores`. Its processes' logs go to the run
//!   folder's `logs/` as locally; the script's own output to `logs/slurm-JOBID.out`.
//! - The job folder and the binaries must be on a filesystem the compute nodes share with the
//!   submitting host (the job loop follows `metrics/metrics.csv` and the checkpoints there). A
//!   skill's hand-off calibration (seconds) runs on the submitting host before `sbatch`.
//! - A job that ends in NODE_FAIL, BOOT_FAIL or PREEMPTED is submitted again, up to
//!   `launcher.max_requeues` times, with the command lines built anew (`learner --resume` from
//!   what the lost job checkpointed); the jobs are submitted
//!   with `--no-requeue`, so Slurm never reruns a script whose arguments are stale.
//! - `RUN/slurm-job.json` names the run's current job: an orchestrator started again while that
//!   job is still pending or running follows it instead of submitting a second one.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

use serde::{Deserialize, Serialize};

use crate::launcher::{actor_argv, err_tail, main_argv, distributed, LaunchError, Launcher, LocalLauncher, RunContext, RunHandle, RunPoll, ACTOR_BIN};
use crate::plan::RunPlan;
use crate::spec::SlurmSpec;

/// The batch script in the run folder.
pub const SCRIPT_FILE: &str = "slurm-job.sh";
/// The run's current Slurm job and the earlier ones ([`JobRecord`]), in the run folder.
pub const JOB_FILE: &str = "slurm-job.json";

/// `RUN/slurm-job.json`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct JobRecord {
    /// The current job's id.
    pub job_id: String,
    /// Submissions after node failures so far.
    pub requeues: u32,
    /// Earlier jobs of this start: "JOBID STATE".
    pub earlier: Vec<String>,
    /// The main process's log label (`logs/LABEL.err`).
    pub label: String,
}

/// Submits every run as one Slurm batch job; see the module docs.
#[derive(Clone, Debug)]
pub struct SlurmLauncher {
    /// Where the binaries are and how their command lines are built.
    pub local: LocalLauncher,
    pub spec: SlurmSpec,
    /// How often a run's job state is asked of slurmctld (the job loop polls more often).
    pub poll_every: Duration,
}

impl SlurmLauncher {
    pub fn new(local: LocalLauncher, spec: SlurmSpec) -> Self {
        SlurmLauncher { local, spec, poll_every: Duration::from_secs(1) }
    }

    /// Builds `run`'s command lines now (resuming from what its folder holds) and writes its
    /// batch script, `RUN/slurm-job.sh`; returns the script, the run's note and the main
    /// process's log label.
    pub fn write_script(&self, run: &RunPlan, ctx: &RunContext) -> Result<(PathBuf, String, &'static str), LaunchError> {
        let id = run.id.as_str();
        if ctx.run_dir.to_string_lossy().chars().any(|c| c.is_whitespace() || c == '%' || c == '"') {
            return Err(LaunchError::Slurm { run: id.into(), what: format!("the run folder {} has whitespace, `%` or `\"` in its path, which #SBATCH --output/--chdir cannot carry: choose another `output`", ctx.run_dir.display()) });
        }
        let logs = ctx.run_dir.join("logs");
        std::fs::create_dir_all(&logs).map_err(|source| LaunchError::Io { path: logs.clone(), source })?;
        let (cx, note) = self.local.prepare(run, ctx)?;
        let main = main_argv(run, &cx)?;
        let main_bin = self.local.bin_path(id, main.bin)?;
        let actors = if distributed(run) { Some((self.local.bin_path(id, ACTOR_BIN)?, run.resources.actors.max(1))) } else { None };
        let script = batch_script(run, &ctx.run_dir, &self.spec, (&main_bin, main.label, &main.args), actors.as_ref().map(|(b, n)| (b.as_path(), *n)));
        let path = ctx.run_dir.join(SCRIPT_FILE);
        crate::job::write_atomic(&path, script.as_bytes()).map_err(|e| LaunchError::Slurm { run: id.into(), what: format!("writing {}: {e}", path.display()) })?;
        Ok((path, note, main.label))
    }

    /// Writes `run`'s batch script ([`SlurmLauncher::write_script`]) and submits it; returns
    /// the job id, the run's note and the main process's log label.
    fn submit(&self, run: &RunPlan, ctx: &RunContext) -> Result<(String, String, String), LaunchError> {
        let id = run.id.as_str();
        let (path, note, label) = self.write_script(run, ctx)?;
        let out = Command::new("sbatch")
            .arg("--parsable")
            .arg(&path)
            .current_dir(&ctx.run_dir)
            .output()
            .map_err(|source| LaunchError::Spawn { run: id.into(), what: "sbatch".into(), source })?;
        let stdout = String::from_utf8_lossy(&out.stdout);
        // --parsable: "JOBID" or "JOBID;CLUSTER"
        let job: String = stdout.trim().split(';').next().unwrap_or("").to_string();
        if !out.status.success() || job.is_empty() || !job.bytes().all(|b| b.is_ascii_digit()) {
            return Err(LaunchError::Slurm { run: id.into(), what: format!("sbatch {} failed ({}): {}{}", path.display(), out.status, String::from_utf8_lossy(&out.stderr).trim(), stdout.trim()) });
        }
        Ok((job, note, label.to_string()))
    }
}

/// `s` as one word for bash (single quotes).
pub fn sh_quote(s: &str) -> String {
    if !s.is_empty() && s.bytes().all(|b| b.is_ascii_alphanumeric() || b"-_./=:,+@%".contains(&b)) {
        return s.to_string();
    }
    format!("'{}'", s.replace('\'', r"'\''"))
}

/// Stands for the learner's URL in the actors' command lines; the script puts its own
/// `$learner_url` there (the learner picks its port when it starts).
const LEARNER_URL: &str = "\u{0}learner-url";

fn command_line(bin: &Path, args: &[String]) -> String {
    let mut words = vec![sh_quote(&bin.to_string_lossy())];
    words.extend(args.iter().map(|a| if a == LEARNER_URL { "\"$learner_url\"".to_string() } else { sh_quote(a) }));
    words.join(" ")
}

/// The batch script of `run` in `run_dir`: `#SBATCH` options, then the main process
/// `(binary, log label, arguments)` and, for a distributed PPO run, `(actor binary, count)`
/// actors started once the learner wrote `learner.addr`.
pub fn batch_script(run: &RunPlan, run_dir: &Path, spec: &SlurmSpec, main: (&Path, &str, &[String]), actors: Option<(&Path, u32)>) -> String {
    let dir = run_dir.to_string_lossy();
    let mut s = String::from("#!/bin/bash\n");
    s.push_str(&format!("# devvfs run {}: written by the orchestrator's Slurm launcher (orchestrator/src/slurm.rs); it runs\n# the processes the local launcher would run. By hand: sbatch {}\n", run.id, sh_quote(&run_dir.join(SCRIPT_FILE).to_string_lossy())));
    let mut opt = |o: String| s.push_str(&format!("#SBATCH {o}\n"));
    opt(format!("--job-name=devvfs-{}", run.id.replace('/', ".")));
    opt(format!("--output={dir}/logs/slurm-%j.out"));
    opt(format!("--chdir={dir}"));
    opt("--nodes=1".into());
    opt("--ntasks=1".into());
    opt(format!("--cpus-per-task={}", run.resources.cores.max(1)));
    opt("--no-requeue".into());
    if let Some(p) = &spec.partition {
        opt(format!("--partition={p}"));
    }
    if let Some(a) = &spec.account {
        opt(format!("--account={a}"));
    }
    if let Some(t) = &spec.time_limit {
        opt(format!("--time={t}"));
    }
    for a in &spec.sbatch_args {
        opt(a.clone());
    }
    let (bin, label, args) = main;
    let log = |l: &str| format!(">>{} 2>>{}", sh_quote(&format!("logs/{l}.out")), sh_quote(&format!("logs/{l}.err")));
    s.push_str(&format!("set -u\ncd {} || exit 1\n", sh_quote(&dir)));
    s.push_str(&format!("echo \"devvfs: run {} as slurm job ${{SLURM_JOB_ID:-?}} on $(hostname) at $(date -u +%FT%TZ)\"\n", run.id));
    let Some((actor_bin, n)) = actors else {
        s.push_str(&format!("exec {} {}\n", command_line(bin, args), log(label)));
        return s;
    };
    // A distributed PPO run: the learner, then its actors once it wrote its address; the
    // script stops the learner when every actor failed (it would wait for them for good),
    // passes SIGTERM (scancel, a node failure) on, and exits with the learner's status.
    s.push_str("rm -f learner.addr\n");
    s.push_str(&format!("{} {} &\nmain=$!\npids=()\n", command_line(bin, args), log(label)));
    s.push_str("trap 'kill -TERM $main \"${pids[@]}\" 2>/dev/null' TERM INT\n");
    s.push_str("while [ ! -s learner.addr ] && kill -0 $main 2>/dev/null; do sleep 0.2; done\n");
    s.push_str("if [ -s learner.addr ]; then\n  learner_url=\"http://$(cat learner.addr)\"\n");
    for i in 0..n {
        let name = format!("actor-{i}");
        s.push_str(&format!("  {} {} &\n  pids+=($!)\n", command_line(actor_bin, &actor_argv(LEARNER_URL, &name)), log(&name)));
    }
    s.push_str("fi\n");
    s.push_str(concat!(
        "while kill -0 $main 2>/dev/null; do\n",
        "  alive=0; for p in \"${pids[@]}\"; do kill -0 $p 2>/dev/null && alive=1; done\n",
        "  if [ ${#pids[@]} -gt 0 ] && [ $alive = 0 ]; then\n",
        "    failed=0; for p in \"${pids[@]}\"; do wait $p || failed=1; done\n",
        "    if [ $failed = 1 ] && kill -0 $main 2>/dev/null; then\n",
        "      echo \"devvfs: every actor failed before the learner ended; see logs/actor-*.err\" >&2\n",
        "      kill -TERM $main; for _ in $(seq 100); do kill -0 $main 2>/dev/null || break; sleep 0.1; done; kill -KILL $main 2>/dev/null\n",
        "      wait $main; exit 1\n",
        "    fi\n",
        "    pids=()\n",
        "  fi\n",
        "  sleep 1\n",
        "done\n",
        "rc=0; wait $main || rc=$?\n",
        "# Actors end by themselves once the learner ends the run; give them a moment.\n",
        "for _ in $(seq 50); do alive=0; for p in \"${pids[@]}\"; do kill -0 $p 2>/dev/null && alive=1; done; [ $alive = 0 ] && break; sleep 0.1; done\n",
        "for p in \"${pids[@]}\"; do kill -KILL $p 2>/dev/null; done\n",
        "echo \"devvfs: learner exited with $rc\"\n",
        "exit $rc\n",
    ));
    s
}

/// What slurmctld (or the accounting database) says of a job.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct JobInfo {
    /// JobState, e.g. PENDING, RUNNING, COMPLETED, FAILED, CANCELLED, NODE_FAIL.
    pub state: String,
    /// Reason (pending or failed), `None` when Slurm gives none.
    pub reason: Option<String>,
    /// `EXIT:SIGNAL`.
    pub exit_code: Option<String>,
    pub nodes: Option<String>,
}

/// How the run's job stands, by its state.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Phase {
    /// Still queued, starting, running, suspended or ending.
    Active,
    Completed,
    /// Ended because its node failed or it was preempted: submitted again.
    NodeLost,
    /// Failed, cancelled, timed out, out of memory, ...
    Ended,
}

/// The [`Phase`] of a Slurm job state.
pub fn phase(state: &str) -> Phase {
    match state {
        "COMPLETED" => Phase::Completed,
        "NODE_FAIL" | "BOOT_FAIL" | "PREEMPTED" => Phase::NodeLost,
        "PENDING" | "CONFIGURING" | "RUNNING" | "COMPLETING" | "SUSPENDED" | "REQUEUED" | "REQUEUE_HOLD" | "REQUEUE_FED" | "RESIZING" | "SIGNALING" | "STAGE_OUT" | "STOPPED" | "RESV_DEL_HOLD" => {
            Phase::Active
        }
        _ => Phase::Ended,
    }
}

/// `scontrol show job -o ID` parsed; `Ok(None)` when slurmctld no longer knows the job.
fn scontrol_job(job: &str) -> Result<Option<JobInfo>, String> {
    let out = Command::new("scontrol").args(["show", "job", "-o", job]).output().map_err(|e| format!("scontrol: {e}"))?;
    let text = String::from_utf8_lossy(&out.stdout);
    if !out.status.success() {
        let err = String::from_utf8_lossy(&out.stderr);
        if err.contains("Invalid job id") {
            return Ok(None);
        }
        return Err(format!("scontrol show job {job}: {}", err.trim()));
    }
    let field = |k: &str| text.split_whitespace().find_map(|w| w.strip_prefix(k).and_then(|v| v.strip_prefix('='))).map(str::to_string);
    let state = field("JobState").ok_or_else(|| format!("scontrol show job {job}: no JobState in {:?}", text.trim()))?;
    Ok(Some(JobInfo {
        state,
        reason: field("Reason").filter(|r| r != "None"),
        exit_code: field("ExitCode"),
        nodes: field("NodeList").filter(|n| n != "(null)"),
    }))
}

/// `sacct` of a job slurmctld forgot (needs accounting); `Ok(None)` when it knows none either.
fn sacct_job(job: &str) -> Result<Option<JobInfo>, String> {
    let out = Command::new("sacct").args(["-n", "-X", "-P", "-j", job, "-o", "State,ExitCode,NodeList"]).output().map_err(|e| format!("sacct: {e}"))?;
    if !out.status.success() {
        return Err(format!("sacct -j {job}: {}", String::from_utf8_lossy(&out.stderr).trim()));
    }
    let text = String::from_utf8_lossy(&out.stdout);
    let Some(line) = text.lines().find(|l| !l.trim().is_empty()) else { return Ok(None) };
    let mut f = line.split('|');
    // "CANCELLED by 0" -> CANCELLED
    let state = f.next().unwrap_or("").split_whitespace().next().unwrap_or("").to_string();
    Ok(Some(JobInfo { state, reason: None, exit_code: f.next().map(str::to_string), nodes: f.next().map(str::to_string).filter(|n| !n.is_empty()) }))
}

/// The job's state: slurmctld's, else the accounting database's.
pub fn job_info(job: &str) -> Result<JobInfo, String> {
    if let Some(i) = scontrol_job(job)? {
        return Ok(i);
    }
    match sacct_job(job) {
        Ok(Some(i)) => Ok(i),
        Ok(None) => Err(format!("slurm job {job} is unknown to slurmctld and sacct")),
        Err(e) => Err(format!("slurm job {job} is no longer known to slurmctld, and {e}")),
    }
}

fn command_on_path(name: &str) -> bool {
    std::env::var_os("PATH").is_some_and(|p| std::env::split_paths(&p).any(|d| d.join(name).is_file()))
}

impl Launcher for SlurmLauncher {
    fn name(&self) -> &str {
        "slurm"
    }

    fn check(&self, run: &RunPlan) -> Result<(), LaunchError> {
        self.local.check(run)?;
        for c in ["sbatch", "scontrol", "scancel"] {
            if !command_on_path(c) {
                return Err(LaunchError::Unsupported { run: run.id.clone(), reason: format!("`{c}` is not on PATH: the slurm launcher needs Slurm's client commands (sbatch, scontrol, scancel) on this host") });
            }
        }
        Ok(())
    }

    fn start(&self, run: &RunPlan, ctx: &RunContext) -> Result<Box<dyn RunHandle>, LaunchError> {
        self.check(run)?;
        let record_path = ctx.run_dir.join(JOB_FILE);
        let earlier: Option<JobRecord> = std::fs::read(&record_path).ok().and_then(|b| serde_json::from_slice(&b).ok());
        let mut h = SlurmRun {
            launcher: self.clone(),
            run: run.clone(),
            ctx: ctx.clone(),
            record: JobRecord::default(),
            info: None,
            note: String::new(),
            last_query: None,
            query_errors: 0,
            started: Instant::now(),
        };
        // A job of an earlier orchestrator that is still queued or running: follow it.
        if let Some(rec) = earlier {
            if let Ok(info) = job_info(&rec.job_id) {
                if phase(&info.state) == Phase::Active {
                    h.note = format!("following slurm job {} of an earlier submission", rec.job_id);
                    h.record = rec;
                    h.info = Some(info);
                    h.last_query = Some(Instant::now());
                    return Ok(Box::new(h));
                }
            }
        }
        let (job, note, label) = self.submit(run, ctx)?;
        h.record.job_id = job;
        h.record.label = label;
        h.note = note;
        h.save()?;
        Ok(Box::new(h))
    }
}

/// One run's Slurm job (and those submitted again after node failures).
struct SlurmRun {
    launcher: SlurmLauncher,
    run: RunPlan,
    ctx: RunContext,
    record: JobRecord,
    /// The current job's last known state.
    info: Option<JobInfo>,
    /// How the command lines were built (resumed, calibrated).
    note: String,
    last_query: Option<Instant>,
    /// Failed state queries in a row (slurmctld restarting, say).
    query_errors: u32,
    started: Instant,
}

/// Failed state queries in a row after which a run is given up.
const MAX_QUERY_ERRORS: u32 = 60;

impl SlurmRun {
    fn save(&self) -> Result<(), LaunchError> {
        let p = self.ctx.run_dir.join(JOB_FILE);
        let bytes = serde_json::to_vec_pretty(&self.record).map_err(|e| LaunchError::Encode { run: self.run.id.clone(), what: e.to_string() })?;
        crate::job::write_atomic(&p, &bytes).map_err(|e| LaunchError::Slurm { run: self.run.id.clone(), what: e.to_string() })
    }

    fn refresh(&mut self) -> Result<(), String> {
        let info = job_info(&self.record.job_id)?;
        self.info = Some(info);
        self.last_query = Some(Instant::now());
        Ok(())
    }

    fn state(&self) -> &str {
        self.info.as_ref().map_or("SUBMITTED", |i| i.state.as_str())
    }

    /// The job is still queued, running or ending.
    fn active(&self) -> bool {
        phase(self.state()) == Phase::Active || self.info.is_none()
    }

    fn main_label(&self) -> &str {
        &self.record.label
    }
}

impl RunHandle for SlurmRun {
    fn poll(&mut self) -> Result<RunPoll, LaunchError> {
        if self.last_query.is_some_and(|t| t.elapsed() < self.launcher.poll_every) {
            return Ok(RunPoll::Running);
        }
        if let Err(e) = self.refresh() {
            self.query_errors += 1;
            self.last_query = Some(Instant::now());
            tracing::warn!(run = %self.run.id, error = %e, "slurm job state");
            if self.query_errors >= MAX_QUERY_ERRORS {
                return Ok(RunPoll::Exited { success: false, detail: format!("the state of slurm job {} could not be read {MAX_QUERY_ERRORS} times in a row: {e}", self.record.job_id) });
            }
            return Ok(RunPoll::Running);
        }
        self.query_errors = 0;
        let info = self.info.clone().unwrap_or_else(|| JobInfo { state: String::new(), reason: None, exit_code: None, nodes: None });
        let job = self.record.job_id.clone();
        match phase(&info.state) {
            Phase::Active => Ok(RunPoll::Running),
            Phase::Completed => Ok(RunPoll::Exited { success: true, detail: format!("slurm job {job} COMPLETED ({} finished in {:.1}s)", self.main_label(), self.started.elapsed().as_secs_f64()) }),
            Phase::NodeLost if self.record.requeues < self.launcher.spec.max_requeues => {
                let lost = format!("{job} {}", info.state);
                tracing::warn!(run = %self.run.id, job = %job, state = %info.state, "slurm job lost its node: submitting the run again");
                let (new_job, note, _) = self.launcher.submit(&self.run, &self.ctx)?;
                self.record.earlier.push(lost);
                self.record.requeues += 1;
                self.record.job_id = new_job;
                self.note = note;
                self.info = None;
                self.save()?;
                Ok(RunPoll::Running)
            }
            Phase::NodeLost => Ok(RunPoll::Exited {
                success: false,
                detail: format!("slurm job {job} {} after {} submissions again (launcher.max_requeues)", info.state, self.record.requeues),
            }),
            Phase::Ended => {
                let label = self.main_label().to_string();
                let reason = info.reason.as_deref().map(|r| format!(", {r}")).unwrap_or_default();
                let exit = info.exit_code.as_deref().unwrap_or("?");
                Ok(RunPoll::Exited {
                    success: false,
                    detail: format!("slurm job {job} {} (exit {exit}{reason}): {}", info.state, err_tail(&self.ctx.run_dir.join("logs"), &label)),
                })
            }
        }
    }

    fn cancel(&mut self, grace: Duration) {
        let job = self.record.job_id.clone();
        // scancel: SIGTERM to every process of the job (the learner checkpoints), SIGKILL
        // after the cluster's KillWait.
        if let Err(e) = Command::new("scancel").arg(&job).status() {
            tracing::warn!(run = %self.run.id, error = %e, "scancel");
        }
        let wait = |h: &mut SlurmRun, d: Duration| {
            let t = Instant::now();
            loop {
                let _ = h.refresh();
                if !h.active() || t.elapsed() >= d {
                    return;
                }
                std::thread::sleep(Duration::from_millis(250));
            }
        };
        wait(self, grace);
        if self.active() {
            let _ = Command::new("scancel").args(["--signal=KILL", "--full", &job]).status();
            wait(self, Duration::from_secs(10));
        }
    }

    fn logs(&self) -> Vec<PathBuf> {
        let logs = self.ctx.run_dir.join("logs");
        let mut v: Vec<PathBuf> = self.record.earlier.iter().filter_map(|e| e.split_whitespace().next()).chain([self.record.job_id.as_str()]).map(|j| logs.join(format!("slurm-{j}.out"))).collect();
        let mut labels = vec![self.main_label().to_string()];
        if distributed(&self.run) {
            labels.extend((0..self.run.resources.actors.max(1)).map(|i| format!("actor-{i}")));
        }
        for l in labels {
            v.push(logs.join(format!("{l}.out")));
            v.push(logs.join(format!("{l}.err")));
        }
        v
    }

    fn note(&self) -> String {
        let mut parts = vec![format!("slurm job {} {}", self.record.job_id, self.state())];
        if let Some(i) = &self.info {
            if let Some(r) = i.reason.as_deref().filter(|_| i.state == "PENDING") {
                parts[0].push_str(&format!(" ({r})"));
            }
            if let Some(n) = i.nodes.as_deref().filter(|_| i.state == "RUNNING") {
                parts[0].push_str(&format!(" on {n}"));
            }
        }
        if !self.record.earlier.is_empty() {
            parts.push(format!("submitted again after {} ({}/{})", self.record.earlier.join(", "), self.record.requeues, self.launcher.spec.max_requeues));
        }
        if !self.note.is_empty() {
            parts.push(self.note.clone());
        }
        parts.join("; ")
    }
}
