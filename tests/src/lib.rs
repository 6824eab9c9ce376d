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

/// A status client for a learner that wants credentials.
impl StatusClient {
    pub fn with_auth(url: &str, auth: &devvfs_transport::ClientAuth) -> StatusClient {
        StatusClient(GrpcCarrier::with_auth(url, auth).unwrap())
    }
}

impl Proc {
    /// Spawns `program args` (any program, e.g. `ip netns exec NS <binary>`), stdout and
    /// stderr into `log_dir/<label>.{out,err}`; killed when dropped like [`Proc::spawn`].
    pub fn spawn_cmd(program: &Path, label: &str, args: &[&str], log_dir: &Path) -> Proc {
        let out = std::fs::File::create(log_dir.join(format!("{label}.out"))).unwrap();
        let err = std::fs::File::create(log_dir.join(format!("{label}.err"))).unwrap();
        let child = Command::new(program).args(args).stdin(Stdio::null()).stdout(out).stderr(err).spawn().unwrap();
        Proc { name: label.to_string(), child: Some(child) }
    }
}

/// Writes a fresh random token (hex, 32 characters) to `dir/token`, readable by the owner
/// only; returns the file and the token.
pub fn write_token(dir: &Path) -> (PathBuf, String) {
    use std::hash::{BuildHasher, Hasher};
    let mut token = String::new();
    for i in 0..2u64 {
        let mut h = std::collections::hash_map::RandomState::new().build_hasher();
        h.write_u64(i ^ std::process::id() as u64);
        token.push_str(&format!("{:016x}", h.finish()));
    }
    let path = dir.join("token");
    std::fs::write(&path, format!("{token}\n")).unwrap();
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        std::fs::set_permissions(&path, std::fs::Permissions::from_mode(0o600)).unwrap();
    }
    (path, token)
}

/// Resident memory of process `pid` in KiB (VmRSS in /proc/PID/status); `None` once it is gone.
pub fn vm_rss_kib(pid: u32) -> Option<u64> {
    let s = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    s.lines().find_map(|l| l.strip_prefix("VmRSS:")).and_then(|v| v.trim().trim_end_matches("kB").trim().parse().ok())
}

/// A TCP port on 127.0.0.1 that was free a moment ago (for a learner that must come back on
/// the same address after a crash).
pub fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0").and_then(|l| l.local_addr()).map(|a| a.port()).expect("a free port")
}

/// What a process spawned with label `label` wrote to stderr so far.
pub fn stderr_of(log_dir: &Path, label: &str) -> String {
    std::fs::read_to_string(log_dir.join(format!("{label}.err"))).unwrap_or_default()
}

/// The unsigned number after `key` (e.g. `"seed="`) in a log line.
pub fn log_field(line: &str, key: &str) -> Option<u64> {
    let rest = &line[line.find(key)? + key.len()..];
    rest[..rest.find(|c: char| !c.is_ascii_digit()).unwrap_or(rest.len())].parse().ok()
}

impl Proc {
    /// True while the process has not exited.
    pub fn running(&mut self) -> bool {
        match self.child.as_mut() {
            Some(c) => matches!(c.try_wait(), Ok(None)),
            None => false,
        }
    }
}
