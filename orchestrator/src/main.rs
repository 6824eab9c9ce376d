//! `orchestrator`: submit, watch, cancel, replay and report devvfs jobs; `serve` runs the daemon.
//!
//! Commands and flags: [`Cli`] (`orchestrator --help`, `orchestrator COMMAND --help`).
//!
//! `submit` checks the spec here first (nothing starts on a bad one), then sends it to the
//! daemon at `--server` (default `$DEVVFS_ORCHESTRATOR` or http://127.0.0.1:50061) and
//! watches it, or, when no daemon answers (or with `--foreground`), runs the job in this
//! process with one progress line per run on stderr (redrawn on a terminal, plain lines
//! otherwise). Ctrl-C / SIGTERM cancels the foreground job (learners checkpoint); submitting
//! the same spec again resumes it. Binaries are taken from the orchestrator's own folder (or
//! `$DEVVFS_BIN_DIR`). Exit status: 0 job done, 1 failed or cancelled, 2 bad spec or usage.

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use anyhow::{bail, Context};
use devvfs_orchestrator::job::{run_job, JobFolder, JobOptions, JobState};
use devvfs_orchestrator::launcher::LocalLauncher;
use devvfs_orchestrator::service::{job_state_name, plan_from_text, run_state_name, serve, to_proto, Daemon};
use devvfs_proto::v1 as pb;
use devvfs_proto::v1::orchestrator_client::OrchestratorClient;
use clap::{Args, Parser, Subcommand};
use devvfs_telemetry::cli::ReplayArgs;
use devvfs_transport::cli::{init_tracing, ServerAuthArgs, TokenArgs};
use devvfs_transport::ClientAuth;

/// Submits, watches, cancels, replays and reports devvfs jobs; `serve` runs the daemon. Exit status: 0
/// job done, 1 failed or cancelled, 2 bad spec, usage or error.
#[derive(Parser)]
#[command(name = "orchestrator", version, arg_required_else_help = true)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Checks a job spec, then runs it: on the daemon (watching it), or here when no daemon answers (or with --foreground)
    Submit(SubmitArgs),
    /// Runs the daemon: jobs submitted to it run on this host
    Serve(ServeArgs),
    /// A job's status (from a job folder's status.json, or the daemon), or every job on the daemon
    Status(StatusArgs),
    /// Cancels a job on the daemon (a foreground job stops with Ctrl-C)
    Cancel(CancelArgs),
    /// The last lines of a job's run logs
    Logs(LogsArgs),
    /// Re-simulates a recording (FILE.mcap), checks it matches, draws its filmstrip and plots
    Replay(ReplayArgs),
    /// Writes a job folder's report (REPORT.md: the thesis's tables beside ours; the figures as PNGs), finished or not
    Report(ReportArgs),
    /// Renders a job spec's runs as Kubernetes manifests (deploy/README.md), one file per run under DIR/level-N/
    K8s(K8sArgs),
}

#[derive(Args)]
struct K8sArgs {
    /// The job spec (YAML)
    #[arg(value_name = "FILE")]
    file: PathBuf,
    /// Where to write the manifests (DIR/level-N/RUN.yaml); `-` prints them all to stdout
    #[arg(long, value_name = "DIR")]
    out: PathBuf,
    /// The container image (deploy/Containerfile)
    #[arg(long, value_name = "IMAGE", default_value = "devvfs:0.1.0")]
    image: String,
    /// The namespace of every object
    #[arg(long, value_name = "NAME", default_value = "devvfs")]
    namespace: String,
    /// The PersistentVolumeClaim with the job folders, mounted at /data in every pod
    #[arg(long, value_name = "NAME", default_value = "devvfs-jobs")]
    claim: String,
    /// The Secret holding the shared token (key `token`)
    #[arg(long, value_name = "NAME", default_value = "devvfs-token")]
    token_secret: String,
    /// Memory request and limit of every pod
    #[arg(long, value_name = "QUANTITY", default_value = "2Gi")]
    memory: String,
    /// CPU request and limit of each actor pod (learners and trainers: the run's resources.cores)
    #[arg(long, value_name = "QUANTITY", default_value = "1")]
    actor_cpu: String,
    /// The job folder as seen here (e.g. /data/out/jobs/NAME in the orchestrator's pod): runs
    /// with checkpoints there resume, and runs whose dependencies have checkpoints there are
    /// rendered (without it: fresh starts, and runs with dependencies wait)
    #[arg(long, value_name = "DIR")]
    job_folder: Option<PathBuf>,
    /// Only the runs of this level of the plan (0: those without dependencies)
    #[arg(long, value_name = "N")]
    level: Option<usize>,
}

#[derive(Args)]
struct ReportArgs {
    /// The job folder (OUTPUT/NAME, with plan.json)
    #[arg(value_name = "JOB_FOLDER")]
    job: PathBuf,
    /// Where to write REPORT.md and the PNGs (default: JOB_FOLDER/report)
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
}

/// `--server URL` and its token: how a command reaches the daemon.
#[derive(Args)]
struct DaemonArgs {
    /// The daemon's URL
    #[arg(long, value_name = "URL", env = "DEVVFS_ORCHESTRATOR", default_value = "http://127.0.0.1:50061")]
    server: String,
    #[command(flatten)]
    token: TokenArgs,
}

#[derive(Args)]
struct SubmitArgs {
    /// The job spec (YAML)
    #[arg(value_name = "FILE")]
    file: String,
    /// Print the plan (its runs, their order and budgets) and exit
    #[arg(long)]
    dry_run: bool,
    /// Run the job in this process even when a daemon answers
    #[arg(long)]
    foreground: bool,
    /// Return once the daemon took the job (do not watch it)
    #[arg(long)]
    detach: bool,
    /// Only the runs of these training seeds (comma-separated; runs here, not on the daemon)
    #[arg(long, value_name = "S,...", value_delimiter = ',')]
    seeds: Option<Vec<u64>>,
    /// Only these skills, selectors or baselines (comma-separated names) and the runs they
    /// depend on (runs here, not on the daemon); a later submission of the whole spec skips
    /// what they finished
    #[arg(long, value_name = "NAME,...", value_delimiter = ',')]
    only: Option<Vec<String>>,
    #[command(flatten)]
    daemon: DaemonArgs,
}

#[derive(Args)]
struct ServeArgs {
    /// Address to serve on; any but a loopback one needs credentials (--token-file or mutual TLS)
    #[arg(long, value_name = "HOST:PORT", default_value = "127.0.0.1:50061")]
    listen: std::net::SocketAddr,
    /// Write the bound address (HOST:PORT) to FILE once listening
    #[arg(long, value_name = "FILE")]
    addr_file: Option<PathBuf>,
    #[command(flatten)]
    auth: ServerAuthArgs,
}

#[derive(Args)]
struct StatusArgs {
    /// A job's name on the daemon, or a job folder (default: every job on the daemon)
    #[arg(value_name = "JOB | JOB_FOLDER")]
    job: Option<String>,
    #[command(flatten)]
    daemon: DaemonArgs,
}

#[derive(Args)]
struct CancelArgs {
    /// The job's name on the daemon
    #[arg(value_name = "JOB")]
    job: String,
    #[command(flatten)]
    daemon: DaemonArgs,
}

#[derive(Args)]
struct LogsArgs {
    /// A job's name on the daemon, or a job folder
    #[arg(value_name = "JOB | JOB_FOLDER")]
    job: String,
    /// Only this run's logs, e.g. skill/balance/seed-1 (default: every run's)
    #[arg(value_name = "RUN")]
    run: Option<String>,
    /// Lines shown from the end of each log
    #[arg(long, value_name = "N", default_value_t = 20)]
    lines: usize,
    #[command(flatten)]
    daemon: DaemonArgs,
}

fn runtime() -> anyhow::Result<tokio::runtime::Runtime> {
    Ok(tokio::runtime::Builder::new_multi_thread().worker_threads(1).enable_all().thread_name("orchestrator-io").build()?)
}

type Client = OrchestratorClient<devvfs_transport::auth::AuthChannel>;

/// A client for the daemon at `--server`, if one answers within a second.
async fn connect(d: &DaemonArgs) -> anyhow::Result<Option<Client>> {
    let auth = d.token.token()?.map_or(ClientAuth::None, ClientAuth::Token);
    let endpoint = auth.endpoint(&d.server)?.connect_timeout(Duration::from_secs(1)).timeout(Duration::from_secs(30));
    match tokio::time::timeout(Duration::from_secs(2), endpoint.connect()).await {
        Ok(Ok(ch)) => Ok(Some(OrchestratorClient::new(auth.wrap(ch)))),
        _ => Ok(None),
    }
}

fn fmt_secs(s: f64) -> String {
    if s >= 3600.0 {
        format!("{:.1}h", s / 3600.0)
    } else if s >= 60.0 {
        format!("{:.0}m{:02.0}s", (s / 60.0).floor(), s % 60.0)
    } else {
        format!("{s:.0}s")
    }
}

/// One line per run.
fn run_lines(s: &pb::JobStatus) -> Vec<String> {
    let w = s.runs.iter().map(|r| r.id.len()).max().unwrap_or(0);
    s.runs
        .iter()
        .map(|r| {
            let pct = if r.budget_steps > 0 { 100.0 * r.steps as f64 / r.budget_steps as f64 } else { 0.0 };
            let bar_w = 20usize;
            let filled = ((pct / 100.0) * bar_w as f64).round().clamp(0.0, bar_w as f64) as usize;
            let bar: String = "#".repeat(filled) + &"-".repeat(bar_w - filled);
            let mut line = format!("{:<w$}  {:<9} [{bar}] {:>5.1}% {:>9}/{}", r.id, run_state_name(r.state), pct.min(100.0), r.steps, r.budget_steps);
            if r.has_mean_return {
                line.push_str(&format!("  return {:.1}", r.mean_return));
            }
            if r.has_success_rate {
                line.push_str(&format!("  success {:.0}%", 100.0 * r.success_rate));
            }
            if r.has_eta {
                line.push_str(&format!("  eta {}", fmt_secs(r.eta_s)));
            }
            if !r.message.is_empty() {
                line.push_str(&format!("  ({})", r.message));
            }
            line
        })
        .collect()
}

/// The job in one line: runs finished, running and failed of all, elapsed time, and the
/// longest ETA of the running ones.
fn job_line(s: &pb::JobStatus) -> String {
    let count = |states: &[pb::RunStateKind]| s.runs.iter().filter(|r| states.iter().any(|&k| r.state == k as i32)).count();
    let finished = count(&[pb::RunStateKind::RunStateDone, pb::RunStateKind::RunStateSkipped]);
    let running = count(&[pb::RunStateKind::RunStateRunning]);
    let failed = count(&[pb::RunStateKind::RunStateFailed]);
    let eta = s.runs.iter().filter(|r| r.has_eta).map(|r| r.eta_s).fold(None, |m: Option<f64>, e| Some(m.map_or(e, |m| m.max(e))));
    let mut line = format!("job {}: {finished}/{} runs finished, {running} running", s.name, s.runs.len());
    if failed > 0 {
        line.push_str(&format!(", {failed} failed"));
    }
    line.push_str(&format!(", {} elapsed", fmt_secs(s.wall_s)));
    if let Some(e) = eta {
        line.push_str(&format!(", running ones done in {}", fmt_secs(e)));
    }
    line
}

/// Progress on stderr: redrawn in place on a terminal (the job's line, then a line per run),
/// else a line per run when it changes state (and every 10 s while it runs), with the job's
/// line after each such batch.
struct Progress {
    tty: bool,
    drawn: usize,
    last_plain: std::collections::HashMap<String, (i32, Instant)>,
}

impl Progress {
    fn new() -> Self {
        // SAFETY: isatty on fd 2.
        Progress { tty: unsafe { libc::isatty(2) } == 1, drawn: 0, last_plain: Default::default() }
    }
    fn show(&mut self, s: &pb::JobStatus) {
        let mut lines = run_lines(s);
        if self.tty {
            lines.insert(0, job_line(s));
            let mut out = String::new();
            if self.drawn > 0 {
                out.push_str(&format!("\x1b[{}A", self.drawn));
            }
            for l in &lines {
                out.push_str("\x1b[2K");
                out.push_str(l);
                out.push('\n');
            }
            eprint!("{out}");
            self.drawn = lines.len();
        } else {
            let mut printed = false;
            for (r, l) in s.runs.iter().zip(&lines) {
                let due = match self.last_plain.get(&r.id) {
                    None => true,
                    Some((st, t)) => *st != r.state || (r.state == pb::RunStateKind::RunStateRunning as i32 && t.elapsed() > Duration::from_secs(10)),
                };
                if due {
                    eprintln!("{l}");
                    self.last_plain.insert(r.id.clone(), (r.state, Instant::now()));
                    printed = true;
                }
            }
            if printed {
                eprintln!("{}", job_line(s));
            }
        }
    }
}

fn on_signal(flag: Arc<AtomicBool>) {
    std::thread::spawn(move || {
        let Ok(rt) = tokio::runtime::Builder::new_current_thread().enable_all().build() else { return };
        rt.block_on(async {
            use tokio::signal::unix::{signal, SignalKind};
            let (Ok(mut term), Ok(mut int)) = (signal(SignalKind::terminate()), signal(SignalKind::interrupt())) else { return };
            tokio::select! { _ = term.recv() => {}, _ = int.recv() => {} }
        });
        flag.store(true, Ordering::SeqCst);
    });
}

fn exit_for(state: i32) -> ExitCode {
    if state == pb::JobStateKind::JobStateDone as i32 {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    }
}

fn submit(c: SubmitArgs) -> anyhow::Result<ExitCode> {
    let file = &c.file;
    let path = PathBuf::from(file);
    let text = std::fs::read_to_string(&path).with_context(|| format!("reading {}", path.display()))?;
    let cwd = std::env::current_dir()?;
    let (plan, launcher_spec) = match plan_from_text(&text, file, &cwd) {
        Ok(p) => p,
        Err(e) => {
            eprintln!("{e}");
            return Ok(ExitCode::from(2));
        }
    };
    let plan = if c.seeds.is_some() || c.only.is_some() {
        match plan.select(c.seeds.as_deref(), c.only.as_deref()) {
            Ok(p) => p,
            Err(e) => {
                eprintln!("orchestrator: {file}: {e}; nothing was started");
                return Ok(ExitCode::from(2));
            }
        }
    } else {
        plan
    };
    if c.dry_run {
        print!("{}", plan.render_table());
        return Ok(ExitCode::SUCCESS);
    }
    let launcher = devvfs_orchestrator::launcher::for_spec(&launcher_spec, LocalLauncher::beside_current_exe());
    if let Err(e) = devvfs_orchestrator::job::check(&plan, launcher.as_ref()) {
        eprintln!("orchestrator: {e}; nothing was started");
        return Ok(ExitCode::from(2));
    }
    // The daemon takes whole specs: a part of one runs here.
    if !c.foreground && c.seeds.is_none() && c.only.is_none() {
        let rt = runtime()?;
        let url = &c.daemon.server;
        if let Some(mut client) = rt.block_on(connect(&c.daemon))? {
            let abs = std::fs::canonicalize(&path).unwrap_or(path.clone());
            let r = rt
                .block_on(client.submit_job(pb::SubmitJobRequest { spec_yaml: text, spec_path: abs.display().to_string(), working_dir: cwd.display().to_string() }))
                .map_err(|s| anyhow::anyhow!("{}", s.message()))?
                .into_inner();
            eprintln!("submitted job {} to {url} (folder {}){}", r.name, r.out_dir, if r.skipped.is_empty() { String::new() } else { format!("; {} runs already done", r.skipped.len()) });
            if c.detach {
                return Ok(ExitCode::SUCCESS);
            }
            return watch(&rt, &mut client, &r.name);
        }
        eprintln!("no orchestrator daemon at {url}: running the job here");
    }
    let cancel = Arc::new(AtomicBool::new(false));
    on_signal(cancel.clone());
    let mut progress = Progress::new();
    let opts = JobOptions { max_cores: launcher_spec.max_cores, ..JobOptions::default() };
    let mut last = Instant::now() - Duration::from_secs(10);
    let st = run_job(&plan, &text, launcher.as_ref(), &opts, &cancel, |s| {
        if last.elapsed() > Duration::from_millis(500) || s.state != JobState::Running {
            progress.show(&to_proto(s));
            last = Instant::now();
        }
    })?;
    progress.show(&to_proto(&st));
    eprintln!("job {}: {} ({}) in {}; folder {}", st.name, job_state_name(to_proto(&st).state), st.message, fmt_secs(st.wall_s), st.out_dir.display());
    Ok(if st.state == JobState::Done { ExitCode::SUCCESS } else { ExitCode::FAILURE })
}

fn watch(rt: &tokio::runtime::Runtime, client: &mut Client, name: &str) -> anyhow::Result<ExitCode> {
    let mut stream = rt.block_on(client.watch_job(pb::WatchJobRequest { name: name.into() })).map_err(|s| anyhow::anyhow!("{}", s.message()))?.into_inner();
    let mut progress = Progress::new();
    let mut last: Option<pb::JobStatus> = None;
    while let Some(s) = rt.block_on(stream.message()).map_err(|s| anyhow::anyhow!("{}", s.message()))? {
        progress.show(&s);
        last = Some(s);
    }
    let Some(s) = last else { bail!("the daemon sent no status for {name}") };
    eprintln!("job {}: {} ({}) in {}; folder {}", s.name, job_state_name(s.state), s.message, fmt_secs(s.wall_s), s.out_dir);
    Ok(exit_for(s.state))
}

fn print_status(s: &pb::JobStatus) {
    println!("job {}: {} ({}), {}, folder {}", s.name, job_state_name(s.state), s.message, fmt_secs(s.wall_s), s.out_dir);
    for l in run_lines(s) {
        println!("  {l}");
    }
}

/// A job folder given on the command line (or None).
fn as_folder(arg: &str) -> Option<JobFolder> {
    let p = PathBuf::from(arg);
    p.join("plan.json").exists().then(|| JobFolder::new(p))
}

fn status(c: StatusArgs) -> anyhow::Result<ExitCode> {
    if let Some(f) = c.job.as_deref().and_then(as_folder) {
        let s = f.read_status().with_context(|| format!("{} has no status.json yet", f.root.display()))?;
        print_status(&to_proto(&s));
        return Ok(ExitCode::SUCCESS);
    }
    let rt = runtime()?;
    let url = &c.daemon.server;
    let Some(mut client) = rt.block_on(connect(&c.daemon))? else { bail!("no orchestrator daemon at {url} (give a job folder to read its status.json)") };
    match &c.job {
        Some(job) => print_status(&rt.block_on(client.get_job(pb::GetJobRequest { name: job.clone() })).map_err(|s| anyhow::anyhow!("{}", s.message()))?.into_inner()),
        None => {
            let jobs = rt.block_on(client.list_jobs(pb::ListJobsRequest {})).map_err(|s| anyhow::anyhow!("{}", s.message()))?.into_inner().jobs;
            if jobs.is_empty() {
                println!("no jobs");
            }
            for j in &jobs {
                print_status(j);
            }
        }
    }
    Ok(ExitCode::SUCCESS)
}

fn cancel(c: CancelArgs) -> anyhow::Result<ExitCode> {
    let job = &c.job;
    let rt = runtime()?;
    let url = &c.daemon.server;
    let Some(mut client) = rt.block_on(connect(&c.daemon))? else { bail!("no orchestrator daemon at {url} (a foreground job stops with Ctrl-C)") };
    rt.block_on(client.cancel_job(pb::CancelJobRequest { name: job.clone() })).map_err(|s| anyhow::anyhow!("{}", s.message()))?;
    eprintln!("cancelling job {job}");
    Ok(ExitCode::SUCCESS)
}

fn logs(c: LogsArgs) -> anyhow::Result<ExitCode> {
    let (job, lines) = (&c.job, c.lines);
    let folder = match as_folder(job) {
        Some(f) => f,
        None => {
            let rt = runtime()?;
            let url = &c.daemon.server;
            let Some(mut client) = rt.block_on(connect(&c.daemon))? else { bail!("no orchestrator daemon at {url}; give the job folder instead") };
            let s = rt.block_on(client.get_job(pb::GetJobRequest { name: job.clone() })).map_err(|s| anyhow::anyhow!("{}", s.message()))?.into_inner();
            JobFolder::new(PathBuf::from(s.out_dir))
        }
    };
    let runs_root = folder.root.join("runs");
    let mut dirs = Vec::new();
    fn find_logs(d: &Path, out: &mut Vec<PathBuf>) {
        if d.join("logs").is_dir() {
            out.push(d.join("logs"));
        }
        if let Ok(rd) = std::fs::read_dir(d) {
            let mut v: Vec<PathBuf> = rd.flatten().map(|e| e.path()).filter(|p| p.is_dir() && !p.ends_with("logs") && !p.ends_with("checkpoints")).collect();
            v.sort();
            for p in v {
                find_logs(&p, out);
            }
        }
    }
    match &c.run {
        Some(run) => dirs.push(folder.run_dir(run).join("logs")),
        None => find_logs(&runs_root, &mut dirs),
    }
    for d in dirs {
        let Ok(rd) = std::fs::read_dir(&d) else { bail!("no logs in {}", d.display()) };
        let mut files: Vec<PathBuf> = rd.flatten().map(|e| e.path()).collect();
        files.sort();
        for f in files {
            let text = std::fs::read_to_string(&f).unwrap_or_default();
            let all: Vec<&str> = text.lines().collect();
            println!("==> {} ({} lines) <==", f.display(), all.len());
            for l in &all[all.len().saturating_sub(lines)..] {
                println!("{l}");
            }
        }
    }
    Ok(ExitCode::SUCCESS)
}

fn replay(a: ReplayArgs) -> anyhow::Result<ExitCode> {
    let path = &a.file;
    let r = devvfs_telemetry::replay::replay(path, &a.out_dir(), a.options())?;
    println!("{}", serde_json::to_string_pretty(&r)?);
    eprintln!("replay of {}: {} steps, {}; filmstrip {}", path.display(), r.steps, if r.matches { "matches the recording" } else { "DOES NOT match the recording" }, r.filmstrip.display());
    Ok(if r.matches { ExitCode::SUCCESS } else { ExitCode::FAILURE })
}

fn report(a: ReportArgs) -> anyhow::Result<ExitCode> {
    let out = a.out.clone().unwrap_or_else(|| a.job.join("report"));
    let r = devvfs_orchestrator::report::write_report(&a.job, &out)?;
    for w in &r.warnings {
        eprintln!("orchestrator report: {w}");
    }
    let missing = if r.missing.is_empty() { String::new() } else { format!("; {} runs not finished yet", r.missing.len()) };
    eprintln!("report: {} and {} figures{missing}", r.markdown.display(), r.figures.len());
    Ok(ExitCode::SUCCESS)
}

fn serve_cmd(c: ServeArgs) -> anyhow::Result<ExitCode> {
    let listen = c.listen;
    let auth = c.auth.config()?;
    auth.check_bind(&listen)?;
    let daemon = Daemon::new(Arc::new(LocalLauncher::beside_current_exe()), JobOptions::default());
    let rt = runtime()?;
    let listener = rt.block_on(tokio::net::TcpListener::bind(listen)).with_context(|| format!("binding {listen}"))?;
    let addr = listener.local_addr()?;
    if let Some(f) = &c.addr_file {
        devvfs_orchestrator::job::write_atomic(f, addr.to_string().as_bytes())?;
    }
    eprintln!("orchestrator serving on {addr}");
    let stop = Arc::new(AtomicBool::new(false));
    on_signal(stop.clone());
    let shutdown = {
        let stop = stop.clone();
        async move {
            while !stop.load(Ordering::SeqCst) {
                tokio::time::sleep(Duration::from_millis(100)).await;
            }
        }
    };
    let d = daemon.clone();
    rt.block_on(serve(d, listener, &auth, shutdown))?;
    eprintln!("orchestrator: stopping (cancelling running jobs)");
    daemon.shutdown();
    rt.shutdown_timeout(Duration::from_secs(1));
    Ok(ExitCode::SUCCESS)
}

fn k8s(a: K8sArgs) -> anyhow::Result<ExitCode> {
    use devvfs_orchestrator::k8s;
    let file = a.file.display().to_string();
    let text = std::fs::read_to_string(&a.file).with_context(|| format!("reading {file}"))?;
    let (plan, _) = match plan_from_text(&text, &file, Path::new(k8s::DATA_ROOT)) {
        Ok(p) => p,
        Err(e) => {
            eprintln!("{e}");
            return Ok(ExitCode::from(2));
        }
    };
    let opts = k8s::K8sOptions { image: a.image, namespace: a.namespace, claim: a.claim, token_secret: a.token_secret, memory: a.memory, actor_cpu: a.actor_cpu, job_folder: a.job_folder, level: a.level };
    let r = match k8s::render(&plan, &LocalLauncher::beside_current_exe(), &opts) {
        Ok(r) => r,
        Err(e) => {
            eprintln!("orchestrator k8s: {file}: {e}");
            return Ok(ExitCode::from(2));
        }
    };
    if a.out.as_os_str() == "-" {
        for run in &r.runs {
            print!("{}", k8s::run_file(run));
        }
    } else {
        for p in k8s::write(&r, &a.out)? {
            eprintln!("wrote {}", p.display());
        }
    }
    for (run, why) in &r.waiting {
        eprintln!("waiting: {run}: {why} (render it once they finished, with --job-folder)");
    }
    Ok(ExitCode::SUCCESS)
}

fn main() -> ExitCode {
    init_tracing("warn");
    let res = match Cli::parse().command {
        Command::Submit(a) => submit(a),
        Command::Serve(a) => serve_cmd(a),
        Command::Status(a) => status(a),
        Command::Cancel(a) => cancel(a),
        Command::Logs(a) => logs(a),
        Command::Replay(a) => replay(a),
        Command::Report(a) => report(a),
        Command::K8s(a) => k8s(a),
    };
    match res {
        Ok(c) => c,
        Err(e) => {
            eprintln!("orchestrator: {}", devvfs_transport::cli::chain(&e));
            ExitCode::from(2)
        }
    }
}
