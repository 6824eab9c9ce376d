//! devvfs-e2e: helpers for the end-to-end tests in tests/tests/ and orchestrator/tests/: the
//! real binaries spawned as [`Proc`]s (killed when dropped, so a failing test leaves no
//! processes behind), a learner with its actors as one [`Cluster`], bounded waits, and
//! [`Picture`] for the PNGs runs leave behind.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

pub use devvfs_core::fixtures::{assert_png, Picture};
use devvfs_transport::{ClientAuth, GrpcCarrier};
pub use devvfs_transport::grpc::LearnerStatus;
pub use devvfs_transport::TransportError;

/// One second, the unit of the tests' bounded waits (`20 * S`).
pub const S: Duration = Duration::from_secs(1);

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
        Proc::spawn_cmd(&bin(name), label, args, log_dir)
    }

    /// Spawns `program args` (any program, e.g. `ip netns exec NS <binary>`), stdout and
    /// stderr into `log_dir/<label>.{out,err}`; killed when dropped like [`Proc::spawn`].
    pub fn spawn_cmd(program: &Path, label: &str, args: &[&str], log_dir: &Path) -> Proc {
        let out = std::fs::File::create(log_dir.join(format!("{label}.out"))).unwrap();
        let err = std::fs::File::create(log_dir.join(format!("{label}.err"))).unwrap();
        let child = Command::new(program).args(args).stdin(Stdio::null()).stdout(out).stderr(err).spawn().unwrap();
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
        self.signal("TERM");
    }

    /// Sends signal `sig` (a name kill(1) knows: TERM, STOP, CONT, ...).
    pub fn signal(&self, sig: &str) {
        let _ = Command::new("kill").args([&format!("-{sig}"), &self.pid().to_string()]).status();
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

    /// Waits up to `timeout` for the process to exit with status 0 (`what`: what it was
    /// doing, for the message).
    pub fn expect_success(&mut self, timeout: Duration, what: &str) {
        let status = self.wait_exit(timeout).unwrap_or_else(|| panic!("{}: {what} within {timeout:?}", self.name));
        assert!(status.success(), "{}: {what}: exit {status:?}", self.name);
    }

    /// True while the process has not exited.
    pub fn running(&mut self) -> bool {
        match self.child.as_mut() {
            Some(c) => matches!(c.try_wait(), Ok(None)),
            None => false,
        }
    }

    /// True once it was killed or seen to exit.
    fn gone(&self) -> bool {
        self.child.is_none()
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

/// `SCHEME://HOST:PORT` of a server once it wrote `HOST:PORT` to `addr_file` (within 20 s);
/// a server bound on every interface (0.0.0.0, [::]) is called on 127.0.0.1.
pub fn server_url(addr_file: &Path, scheme: &str) -> String {
    let addr = wait_until(20 * S, &addr_file.display().to_string(), || std::fs::read_to_string(addr_file).ok().filter(|s| !s.is_empty()));
    let (host, port) = addr.trim().rsplit_once(':').unwrap_or_else(|| panic!("{}: {addr:?} is not HOST:PORT", addr_file.display()));
    let host = if host == "0.0.0.0" || host == "[::]" { "127.0.0.1" } else { host };
    format!("{scheme}://{host}:{port}")
}

/// How actors move rollouts and weights to and from the learner (registration and heartbeats
/// always go over gRPC).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Carrier {
    /// gRPC only: `actor --transport grpc`.
    Grpc,
    /// iceoryx2 shared memory only: `actor --transport shm`.
    Shm,
    /// The actor's own choice (no `--transport`): shared memory where the learner offers it
    /// on this host, gRPC otherwise.
    Auto,
}

impl Carrier {
    /// The actor's flags for this carrier.
    pub fn actor_args(self) -> &'static [&'static str] {
        match self {
            Carrier::Grpc => &["--transport", "grpc"],
            Carrier::Shm => &["--transport", "shm"],
            Carrier::Auto => &[],
        }
    }

    /// Rollouts the learner took over this carrier (Auto: over any).
    pub fn rollouts(self, s: &LearnerStatus) -> u64 {
        match self {
            Carrier::Grpc => s.rollouts_grpc,
            Carrier::Shm => s.rollouts_shm,
            Carrier::Auto => s.rollouts_grpc + s.rollouts_shm + s.rollouts_inproc,
        }
    }

    /// Rollouts the learner took over any other carrier.
    pub fn other_rollouts(self, s: &LearnerStatus) -> u64 {
        Carrier::Auto.rollouts(s) - self.rollouts(s)
    }
}

/// A learner's command line: its flags (a [`Cluster`] adds `--out`, and `--listen` with
/// 127.0.0.1:0 unless [`LearnerArgs::listen`] names another address) and the credentials the
/// cluster's status client needs.
#[derive(Clone)]
pub struct LearnerArgs {
    args: Vec<String>,
    listen: String,
    auth: ClientAuth,
}

impl LearnerArgs {
    pub fn new(args: &[&str]) -> LearnerArgs {
        LearnerArgs { args: args.iter().map(|s| s.to_string()).collect(), listen: "127.0.0.1:0".into(), auth: ClientAuth::None }
    }

    pub fn listen(mut self, addr: &str) -> LearnerArgs {
        self.listen = addr.to_string();
        self
    }

    /// Credentials for the status client (the learner's own flags, `--token-file` or
    /// `--tls-*`, go in the arguments); mutual TLS makes the URL `https://`.
    pub fn auth(mut self, auth: ClientAuth) -> LearnerArgs {
        self.auth = auth;
        self
    }
}

/// A learner process and the actor processes attached to it, logging into one folder
/// (`OUT/<label>.{out,err}`: `learner`, `learner-resumed`, `actor-NAME`), with a status client.
/// Every process is killed when the cluster is dropped.
pub struct Cluster {
    pub out: PathBuf,
    pub learner: Proc,
    pub actors: Vec<Proc>,
    /// The learner's URL, as actors are given it.
    pub url: String,
    /// Status calls (GetStatus over gRPC, with the learner's credentials).
    status: GrpcCarrier,
    auth: ClientAuth,
}

impl Cluster {
    /// Starts `learner --out OUT --listen ADDR ARGS`, waits for its address, then one actor
    /// per name in `actors` over `carrier`.
    pub fn start(out: &Path, learner: LearnerArgs, actors: &[&str], carrier: Carrier) -> Cluster {
        let (proc, url, status) = Cluster::spawn_learner(out, "learner", &[], &learner);
        let mut c = Cluster { out: out.to_path_buf(), learner: proc, actors: Vec::new(), url, status, auth: learner.auth };
        for name in actors {
            c.add_actor(name, carrier, &[]);
        }
        c
    }

    fn spawn_learner(out: &Path, label: &str, first: &[&str], l: &LearnerArgs) -> (Proc, String, GrpcCarrier) {
        let o = out.to_str().unwrap();
        let mut args: Vec<&str> = first.to_vec();
        args.extend(["--out", o, "--listen", &l.listen]);
        args.extend(l.args.iter().map(String::as_str));
        let proc = Proc::spawn("learner", label, &args, out);
        let scheme = if matches!(l.auth, ClientAuth::MutualTls(_)) { "https" } else { "http" };
        let url = server_url(&out.join("learner.addr"), scheme);
        let status = GrpcCarrier::with_auth(&url, &l.auth).unwrap();
        (proc, url, status)
    }

    /// Starts `actor --learner URL --name NAME` with `carrier`'s flags and `args` (label
    /// `actor-NAME`).
    pub fn add_actor(&mut self, name: &str, carrier: Carrier, args: &[&str]) -> &mut Proc {
        let mut argv = vec!["--learner", self.url.as_str(), "--name", name];
        argv.extend(carrier.actor_args());
        argv.extend(args);
        let p = Proc::spawn("actor", &format!("actor-{name}"), &argv, &self.out);
        self.actors.push(p);
        self.actors.last_mut().unwrap()
    }

    /// The actor started with `name`.
    pub fn actor(&mut self, name: &str) -> &mut Proc {
        let label = format!("actor-{name}");
        self.actors.iter_mut().find(|a| a.name == label).unwrap_or_else(|| panic!("no actor {name}"))
    }

    /// The learner's port (from its URL).
    pub fn port(&self) -> u16 {
        self.url.rsplit(':').next().and_then(|p| p.parse().ok()).expect("a port in the URL")
    }

    /// The learner's credentials, as the cluster's status client uses them.
    pub fn auth(&self) -> &ClientAuth {
        &self.auth
    }

    /// The learner's status now.
    pub fn status(&mut self) -> Result<LearnerStatus, TransportError> {
        self.status.status()
    }

    /// Polls the learner's status until `ok` holds (panics after `timeout`, naming `what`).
    pub fn wait_status(&mut self, timeout: Duration, what: &str, mut ok: impl FnMut(&LearnerStatus) -> bool) -> LearnerStatus {
        wait_until(timeout, what, || self.status.status().ok().filter(&mut ok))
    }

    /// The learner exits 0 within `timeout` (it finished its budget).
    pub fn learner_finishes(&mut self, timeout: Duration) {
        self.learner.expect_success(timeout, "the learner finishes its budget");
    }

    /// Every actor not killed exits 0 within `timeout` (the run is over).
    pub fn actors_finish(&mut self, timeout: Duration) {
        for a in self.actors.iter_mut().filter(|a| !a.gone()) {
            a.expect_success(timeout, "the actor stops when the run ends");
        }
    }

    /// SIGTERM to the learner, which checkpoints and exits 0 within 30 s.
    pub fn stop_learner(&mut self) {
        self.learner.terminate();
        self.learner.expect_success(30 * S, "the learner stops on SIGTERM");
    }

    /// Once the status satisfies `ok`: SIGTERM to the learner (which must checkpoint and exit
    /// 0), then kill -9 to every actor. Returns the run's progress lines.
    pub fn stop_when(&mut self, timeout: Duration, what: &str, ok: impl FnMut(&LearnerStatus) -> bool) -> Vec<serde_json::Value> {
        self.wait_status(timeout, what, ok);
        self.stop_learner();
        for a in &mut self.actors {
            a.kill();
        }
        self.progress()
    }

    /// After the learner ended (or was killed): `learner --resume --out OUT --listen ADDR
    /// ARGS` (label `learner-resumed`), a new URL and status client, then one actor per name
    /// in `actors` over `carrier`. Actors still running stay attached.
    pub fn resume(&mut self, learner: LearnerArgs, actors: &[&str], carrier: Carrier) {
        assert!(!self.learner.running(), "resume after the learner ended");
        std::fs::remove_file(self.out.join("learner.addr")).unwrap();
        let (proc, url, status) = Cluster::spawn_learner(&self.out, "learner-resumed", &["--resume"], &learner);
        (self.learner, self.url, self.status, self.auth) = (proc, url, status, learner.auth);
        for name in actors {
            self.add_actor(name, carrier, &[]);
        }
    }

    /// The JSON lines of `OUT/progress.jsonl` (one per update).
    pub fn progress(&self) -> Vec<serde_json::Value> {
        std::fs::read_to_string(self.out.join("progress.jsonl")).unwrap_or_default().lines().filter_map(|l| serde_json::from_str(l).ok()).collect()
    }

    /// What the process labelled `label` wrote to stderr so far.
    pub fn stderr(&self, label: &str) -> String {
        stderr_of(&self.out, label)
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
