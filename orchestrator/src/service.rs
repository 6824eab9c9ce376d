//! `orchestrator serve`: a daemon that runs submitted jobs (each on its own thread, through
//! the job loop of [`crate::job`]) and answers the gRPC `devvfs.v1.Orchestrator` status API
//! (SubmitJob, ListJobs, GetJob, WatchJob, CancelJob). Loopback by default; token or mutual TLS
//! elsewhere ([`devvfs_transport::AuthConfig`], the learner's rule).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use devvfs_proto::v1 as pb;
use devvfs_proto::v1::orchestrator_server::{Orchestrator, OrchestratorServer};
use devvfs_transport::AuthConfig;
use tonic::{Request, Response, Status};

use crate::job::{run_job, JobOptions, JobState, JobStatus, RunState};
use crate::launcher::{Launcher, LocalLauncher};
use crate::plan::Plan;
use crate::spec::{LauncherKind, LauncherSpec};

/// A spec's text made into a plan: parsed and checked (E1's spec module), expanded, and a
/// relative output folder taken from `working_dir`. Also returns the spec's `launcher`.
pub fn plan_from_text(text: &str, file: &str, working_dir: &Path) -> Result<(Plan, LauncherSpec), String> {
    let spec = crate::spec::parse_str(text, file).map_err(|e| e.to_string())?;
    let mut plan = Plan::from_spec(&spec);
    if plan.out_dir.is_relative() {
        plan.out_dir = working_dir.join(&plan.out_dir);
    }
    Ok((plan, spec.launcher))
}

fn run_state(s: RunState) -> pb::RunStateKind {
    match s {
        RunState::Pending => pb::RunStateKind::RunStatePending,
        RunState::Running => pb::RunStateKind::RunStateRunning,
        RunState::Done => pb::RunStateKind::RunStateDone,
        RunState::Failed => pb::RunStateKind::RunStateFailed,
        RunState::Cancelled => pb::RunStateKind::RunStateCancelled,
        RunState::Skipped => pb::RunStateKind::RunStateSkipped,
    }
}

fn job_state(s: JobState) -> pb::JobStateKind {
    match s {
        JobState::Running => pb::JobStateKind::JobStateRunning,
        JobState::Done => pb::JobStateKind::JobStateDone,
        JobState::Failed => pb::JobStateKind::JobStateFailed,
        JobState::Cancelled => pb::JobStateKind::JobStateCancelled,
    }
}

/// The wire form of a job's status.
pub fn to_proto(s: &JobStatus) -> pb::JobStatus {
    pb::JobStatus {
        name: s.name.clone(),
        state: job_state(s.state) as i32,
        out_dir: s.out_dir.display().to_string(),
        wall_s: s.wall_s,
        message: s.message.clone(),
        runs: s
            .runs
            .iter()
            .map(|r| pb::RunStatus {
                id: r.id.clone(),
                kind: r.kind.clone(),
                state: run_state(r.state) as i32,
                steps: r.steps,
                budget_steps: r.budget_steps,
                has_mean_return: r.mean_return.is_some(),
                mean_return: r.mean_return.unwrap_or(0.0),
                has_success_rate: r.success_rate.is_some(),
                success_rate: r.success_rate.unwrap_or(0.0),
                has_eta: r.eta_s.is_some(),
                eta_s: r.eta_s.unwrap_or(0.0),
                wall_s: r.wall_s,
                message: r.message.clone(),
                depends_on: r.depends_on.clone(),
                updates: r.updates,
            })
            .collect(),
    }
}

/// A run state's name, as `status` prints it.
pub fn run_state_name(k: i32) -> &'static str {
    match pb::RunStateKind::try_from(k).unwrap_or(pb::RunStateKind::RunStateUnspecified) {
        pb::RunStateKind::RunStatePending => "pending",
        pb::RunStateKind::RunStateRunning => "running",
        pb::RunStateKind::RunStateDone => "done",
        pb::RunStateKind::RunStateFailed => "failed",
        pb::RunStateKind::RunStateCancelled => "cancelled",
        pb::RunStateKind::RunStateSkipped => "skipped",
        pb::RunStateKind::RunStateUnspecified => "?",
    }
}

/// A job state's name.
pub fn job_state_name(k: i32) -> &'static str {
    match pb::JobStateKind::try_from(k).unwrap_or(pb::JobStateKind::JobStateUnspecified) {
        pb::JobStateKind::JobStateRunning => "running",
        pb::JobStateKind::JobStateDone => "done",
        pb::JobStateKind::JobStateFailed => "failed",
        pb::JobStateKind::JobStateCancelled => "cancelled",
        pb::JobStateKind::JobStateUnspecified => "?",
    }
}

struct Entry {
    status: tokio::sync::watch::Sender<JobStatus>,
    cancel: Arc<AtomicBool>,
    thread: Option<std::thread::JoinHandle<()>>,
}

/// The daemon's jobs.
pub struct Daemon {
    /// Runs the jobs whose spec names the local launcher; a Slurm spec's get a
    /// [`crate::slurm::SlurmLauncher`] over the binaries beside the daemon.
    launcher: Arc<dyn Launcher>,
    jobs: Mutex<BTreeMap<String, Entry>>,
    opts: JobOptions,
}

impl Daemon {
    pub fn new(launcher: Arc<dyn Launcher>, opts: JobOptions) -> Arc<Self> {
        Arc::new(Daemon { launcher, jobs: Mutex::new(BTreeMap::new()), opts })
    }

    /// Starts a job on its own thread; refuses a name that is running.
    pub fn submit(&self, text: &str, file: &str, working_dir: &Path) -> Result<pb::SubmitJobResponse, Status> {
        let (plan, launcher_spec) = plan_from_text(text, file, working_dir).map_err(Status::invalid_argument)?;
        let launcher = match launcher_spec.kind {
            LauncherKind::Local => self.launcher.clone(),
            _ => crate::launcher::for_spec(&launcher_spec, LocalLauncher::beside_current_exe()),
        };
        crate::job::check(&plan, launcher.as_ref()).map_err(|e| Status::failed_precondition(e.to_string()))?;
        let mut jobs = self.jobs.lock().map_err(|_| Status::internal("job table poisoned"))?;
        if let Some(e) = jobs.get(&plan.job_name) {
            if e.status.borrow().state == JobState::Running {
                return Err(Status::already_exists(format!("job {} is running", plan.job_name)));
            }
        }
        let folder = crate::job::JobFolder::new(plan.out_dir.clone());
        let skipped: Vec<String> = plan.runs.iter().filter(|r| folder.done_marker(r).is_some()).map(|r| r.id.clone()).collect();
        let initial = JobStatus { name: plan.job_name.clone(), state: JobState::Running, out_dir: plan.out_dir.clone(), runs: Vec::new(), wall_s: 0.0, message: "starting".into() };
        let (tx, _) = tokio::sync::watch::channel(initial);
        let cancel = Arc::new(AtomicBool::new(false));
        let (tx2, cancel2, text2) = (tx.clone(), cancel.clone(), text.to_string());
        let opts = JobOptions { max_cores: launcher_spec.max_cores, ..self.opts.clone() };
        let name = plan.job_name.clone();
        let out_dir = plan.out_dir.display().to_string();
        let thread = std::thread::Builder::new()
            .name(format!("job-{name}"))
            .spawn(move || {
                let res = run_job(&plan, &text2, launcher.as_ref(), &opts, &cancel2, |s| {
                    tx2.send_replace(s.clone());
                });
                if let Err(e) = res {
                    tracing::error!(job = %plan.job_name, error = %e, "job failed to run");
                    tx2.send_modify(|s| {
                        s.state = JobState::Failed;
                        s.message = e.to_string();
                    });
                }
            })
            .map_err(|e| Status::internal(format!("starting the job thread: {e}")))?;
        if let Some(mut old) = jobs.insert(name.clone(), Entry { status: tx, cancel, thread: Some(thread) }) {
            if let Some(t) = old.thread.take() {
                let _ = t.join();
            }
        }
        Ok(pb::SubmitJobResponse { name, out_dir, skipped })
    }

    pub fn status(&self, name: &str) -> Option<JobStatus> {
        self.jobs.lock().ok()?.get(name).map(|e| e.status.borrow().clone())
    }

    pub fn list(&self) -> Vec<JobStatus> {
        self.jobs.lock().map(|j| j.values().map(|e| e.status.borrow().clone()).collect()).unwrap_or_default()
    }

    fn watch(&self, name: &str) -> Option<tokio::sync::watch::Receiver<JobStatus>> {
        self.jobs.lock().ok()?.get(name).map(|e| e.status.subscribe())
    }

    /// Sets the job's cancel flag (its thread stops the runs).
    pub fn cancel(&self, name: &str) -> bool {
        match self.jobs.lock().ok().and_then(|j| j.get(name).map(|e| e.cancel.clone())) {
            Some(c) => {
                c.store(true, Ordering::SeqCst);
                true
            }
            None => false,
        }
    }

    /// Cancels every job and waits for their threads (their learners checkpoint on SIGTERM).
    pub fn shutdown(&self) {
        let threads: Vec<std::thread::JoinHandle<()>> = match self.jobs.lock() {
            Ok(mut j) => j
                .values_mut()
                .filter_map(|e| {
                    e.cancel.store(true, Ordering::SeqCst);
                    e.thread.take()
                })
                .collect(),
            Err(_) => Vec::new(),
        };
        for t in threads {
            let _ = t.join();
        }
    }
}

struct Service(Arc<Daemon>);

#[tonic::async_trait]
impl Orchestrator for Service {
    async fn submit_job(&self, req: Request<pb::SubmitJobRequest>) -> Result<Response<pb::SubmitJobResponse>, Status> {
        let r = req.into_inner();
        if r.spec_yaml.len() > 4 << 20 {
            return Err(Status::invalid_argument("the spec is larger than 4 MiB"));
        }
        let wd = if r.working_dir.is_empty() { std::env::current_dir().unwrap_or_default() } else { PathBuf::from(&r.working_dir) };
        let file = if r.spec_path.is_empty() { "(submitted spec)".to_string() } else { r.spec_path.clone() };
        let d = self.0.clone();
        tokio::task::spawn_blocking(move || d.submit(&r.spec_yaml, &file, &wd)).await.map_err(|e| Status::internal(e.to_string()))?.map(Response::new)
    }

    async fn list_jobs(&self, _req: Request<pb::ListJobsRequest>) -> Result<Response<pb::ListJobsResponse>, Status> {
        Ok(Response::new(pb::ListJobsResponse { jobs: self.0.list().iter().map(to_proto).collect() }))
    }

    async fn get_job(&self, req: Request<pb::GetJobRequest>) -> Result<Response<pb::JobStatus>, Status> {
        let name = req.into_inner().name;
        self.0.status(&name).map(|s| Response::new(to_proto(&s))).ok_or_else(|| Status::not_found(format!("no job {name:?}")))
    }

    type WatchJobStream = tokio_stream::wrappers::ReceiverStream<Result<pb::JobStatus, Status>>;

    async fn watch_job(&self, req: Request<pb::WatchJobRequest>) -> Result<Response<Self::WatchJobStream>, Status> {
        let name = req.into_inner().name;
        let mut rx = self.0.watch(&name).ok_or_else(|| Status::not_found(format!("no job {name:?}")))?;
        let (tx, out) = tokio::sync::mpsc::channel(4);
        tokio::spawn(async move {
            loop {
                let s = rx.borrow_and_update().clone();
                let end = s.state != JobState::Running;
                if tx.send(Ok(to_proto(&s))).await.is_err() || end {
                    return;
                }
                // At most a few updates per second.
                tokio::time::sleep(Duration::from_millis(250)).await;
                if rx.changed().await.is_err() {
                    return;
                }
            }
        });
        Ok(Response::new(tokio_stream::wrappers::ReceiverStream::new(out)))
    }

    async fn cancel_job(&self, req: Request<pb::CancelJobRequest>) -> Result<Response<pb::CancelJobResponse>, Status> {
        let name = req.into_inner().name;
        if !self.0.cancel(&name) {
            return Err(Status::not_found(format!("no job {name:?}")));
        }
        let s = self.0.status(&name).map(|s| to_proto(&s));
        Ok(Response::new(pb::CancelJobResponse { job: s }))
    }
}

/// Serves the daemon's API on `listener` with `auth` until `shutdown` resolves.
pub async fn serve(daemon: Arc<Daemon>, listener: tokio::net::TcpListener, auth: &AuthConfig, shutdown: impl std::future::Future<Output = ()> + Send) -> anyhow::Result<()> {
    let addr = listener.local_addr()?;
    auth.check_bind(&addr)?;
    auth.server()?
        .concurrency_limit_per_connection(16)
        .add_service(OrchestratorServer::new(Service(daemon)))
        .serve_with_incoming_shutdown(tokio_stream::wrappers::TcpListenerStream::new(listener), shutdown)
        .await?;
    Ok(())
}
