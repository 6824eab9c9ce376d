//! devvfs-e2e: helpers for the end-to-end tests in tests/tests/: finding and spawning the real
//! `learner` and `actor` binaries (killed when dropped, so a failing test leaves no
//! processes behind), bounded waits, and the learner's status over gRPC.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

use devvfs_transport::GrpcCarrier;
pub use devvfs_transport::TransportError;

/// A binary of this workspace, next to the test executable's folder (`target/<profile>/`).
/// `cargo test --workspace` builds them (the runtime crates' own CLI tests need them).
pub fn bin(name: &str) -> PathBuf {
    let exe = std::env::current_exe().expect("test executable path");
    let dir = exe.parent().and_then(|d| if d.ends_with("deps") { d.parent() } else { Some(d) }).expect("target folder");
    let p = dir.join(name);
    assert!(p.exists(), "{} is missing: build it first (cargo build --release --bins, or cargo test --release --workspace)", p.display());
    p
}

/// A child process, killed (SIGKILL) and reaped when dropped.
pub struct Proc {
    pub name: String,
    child: Option<Child>,
}

impl Proc {
    /// Spawns `bin(name) args`, stdout and stderr into `log_dir/<label>.{out,err}`.
    pub fn spawn(name: &str, label: &str, args: &[&str], log_dir: &Path) -> Proc {
        let out = std::fs::File::create(log_dir.join(format!("{label}.out"))).unwrap();
        let err = std::fs::File::create(log_dir.join(format!("{label}.err"))).unwrap();
        let child = Command::new(bin(name)).args(args).stdin(Stdio::null()).stdout(out).stderr(err).spawn().unwrap();
        Proc { name: label.to_string(), child: Some(child) }
    }

    pub fn pid(&self) -> u32 {
        self.child.as_ref().map(|c| c.id()).unwrap_or(0)
    }

    /// kill -9.
    pub fn kill(&mut self) {
        if let Some(mut c) = self.child.take() {
            let _ = c.kill();
            let _ = c.wait();
        }
    }

    /// Sends SIGTERM.
    pub fn terminate(&self) {
        let _ = Command::new("kill").args(["-TERM", &self.pid().to_string()]).status();
    }

    /// Waits up to `timeout` for the process to exit.
    pub fn wait_exit(&mut self, timeout: Duration) -> Option<ExitStatus> {
        let t = Instant::now();
        while t.elapsed() < timeout {
            if let Some(c) = self.child.as_mut() {
                if let Ok(Some(s)) = c.try_wait() {
                    self.child = None;
                    return Some(s);
                }
            }
            std::thread::sleep(Duration::from_millis(50));
        }
        None
    }
}

impl Drop for Proc {
    fn drop(&mut self) {
        self.kill();
    }
}

/// Polls `f` every 100 ms until it returns `Some`, panicking after `timeout` with `what`.
pub fn wait_until<T>(timeout: Duration, what: &str, mut f: impl FnMut() -> Option<T>) -> T {
    let t = Instant::now();
    loop {
        if let Some(v) = f() {
            return v;
        }
        assert!(t.elapsed() < timeout, "timed out after {timeout:?} waiting for {what}");
        std::thread::sleep(Duration::from_millis(100));
    }
}

/// A fresh, empty folder for one test's outputs.
pub fn test_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("devvfs-e2e-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// The learner's URL once it wrote `out/learner.addr`.
pub fn learner_url(out: &Path, timeout: Duration) -> String {
    let addr = wait_until(timeout, "learner.addr", || std::fs::read_to_string(out.join("learner.addr")).ok().filter(|s| !s.is_empty()));
    format!("http://{}", addr.trim())
}

/// A status client for the learner at `url`.
pub struct StatusClient(GrpcCarrier);

impl StatusClient {
    pub fn new(url: &str) -> StatusClient {
        StatusClient(GrpcCarrier::new(url).unwrap())
    }
    pub fn get(&mut self) -> Result<devvfs_transport::grpc::LearnerStatus, TransportError> {
        self.0.status()
    }
}

/// The JSON lines of `out/progress.jsonl`.
pub fn progress(out: &Path) -> Vec<serde_json::Value> {
    std::fs::read_to_string(out.join("progress.jsonl")).unwrap_or_default().lines().filter_map(|l| serde_json::from_str(l).ok()).collect()
}
