//! The Slurm launcher on a real one-node Slurm cluster that the test starts itself (Debian's
//! slurm-wlm 22.05 and munge; scripts/setup.sh installs them as root): munged with a fresh
//! key, slurmctld and slurmd on a slurm.conf in a temporary folder. configs/cartpole-vfs.yaml
//! with `launcher.kind: slurm` runs end to end through `orchestrator submit` (every run a
//! batch job that COMPLETED, with its checkpoints and evaluation); then a long run whose
//! node is set DOWN mid-run (NODE_FAIL) is submitted again and resumes from its checkpoint,
//! and cancelling the orchestrator (SIGTERM) cancels its Slurm job; a small Slurm job goes
//! through `orchestrator serve` (the daemon picks the launcher per spec). Without root or the Slurm
//! binaries it prints `SKIPPED: <reason>` and passes. Every daemon is stopped at the end, also
//! when an assertion fails (a Drop guard).

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

use common::*;

/// `name` in /usr/sbin, /usr/bin, /sbin or /bin.
fn system_bin(name: &str) -> Option<PathBuf> {
    ["/usr/sbin", "/usr/bin", "/sbin", "/bin"].iter().map(|d| Path::new(d).join(name)).find(|p| p.is_file())
}

fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port()
}

fn hostname() -> String {
    let out = Command::new("hostname").arg("-s").output().expect("hostname");
    String::from_utf8_lossy(&out.stdout).trim().to_string()
}

/// Runs a Slurm client command against the test cluster (SLURM_CONF is set process-wide).
fn slurm(cmd: &str, args: &[&str]) -> (bool, String) {
    let out = Command::new(cmd).args(args).output().unwrap_or_else(|e| panic!("{cmd}: {e}"));
    (out.status.success(), format!("{}{}", String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr)))
}

/// `JobState` of job `id` per `scontrol show job`.
fn job_state(id: &str) -> String {
    let (_, out) = slurm("scontrol", &["show", "job", "-o", id]);
    out.split_whitespace().find_map(|w| w.strip_prefix("JobState=")).unwrap_or("?").to_string()
}

/// The cluster's daemons; dropping it cancels every job and stops them.
struct Cluster {
    dir: PathBuf,
    node: String,
    daemons: Vec<Proc>,
}

impl Cluster {
    fn start(dir: &Path) -> Cluster {
        let node = hostname();
        let (conf_dir, state, spool, logs) = (dir.join("slurm"), dir.join("slurm/state"), dir.join("slurm/spool"), dir.join("slurm/log"));
        for d in [&conf_dir, &state, &spool, &logs] {
            std::fs::create_dir_all(d).unwrap();
        }
        // munged refuses a key others may read.
        let key = conf_dir.join("munge.key");
        let mut f = std::fs::File::open("/dev/urandom").unwrap();
        let mut k = vec![0u8; 1024];
        std::io::Read::read_exact(&mut f, &mut k).unwrap();
        std::fs::write(&key, &k).unwrap();
        std::fs::set_permissions(&key, std::os::unix::fs::PermissionsExt::from_mode(0o400)).unwrap();
        let sock = conf_dir.join("munge.sock");
        let mut daemons = Vec::new();
        let munged = system_bin("munged").unwrap();
        let args = [
            "-F".to_string(),
            "-f".into(),
            format!("--key-file={}", key.display()),
            format!("--socket={}", sock.display()),
            format!("--pid-file={}", conf_dir.join("munged.pid").display()),
            format!("--seed-file={}", conf_dir.join("munged.seed").display()),
        ];
        let a: Vec<&str> = args.iter().map(String::as_str).collect();
        daemons.push(Proc::spawn_cmd(&munged, "munged", &a, &logs));
        wait_until(10 * S, "munged's socket", || sock.exists().then_some(()));
        // This machine as slurmd sees it (CPUs, sockets, memory).
        let hw = Command::new(system_bin("slurmd").unwrap()).arg("-C").output().unwrap();
        let hw = String::from_utf8_lossy(&hw.stdout);
        let node_line = hw.lines().find(|l| l.starts_with("NodeName=")).expect("slurmd -C names the node").to_string();
        let node_line = node_line.replacen(&format!("NodeName={}", node_line.split_whitespace().next().unwrap().trim_start_matches("NodeName=")), &format!("NodeName={node}"), 1);
        let conf = format!(
            "ClusterName=devvfstest\nSlurmctldHost={node}\nSlurmctldPort={}\nSlurmdPort={}\nSlurmUser=root\nSlurmdUser=root\n\
             AuthType=auth/munge\nAuthInfo=socket={sock}\nStateSaveLocation={state}\nSlurmdSpoolDir={spool}\n\
             SlurmctldPidFile={d}/slurmctld.pid\nSlurmdPidFile={d}/slurmd.pid\nSlurmctldLogFile={l}/slurmctld.log\nSlurmdLogFile={l}/slurmd.log\n\
             ProctrackType=proctrack/linuxproc\nTaskPlugin=task/none\nSelectType=select/cons_tres\nSelectTypeParameters=CR_Core\n\
             ReturnToService=2\nMpiDefault=none\nJobAcctGatherType=jobacct_gather/none\nAccountingStorageType=accounting_storage/none\n\
             JobCompType=jobcomp/none\nSwitchType=switch/none\nMinJobAge=600\nKillWait=10\nSlurmdTimeout=30\n\
             {node_line} State=UNKNOWN\nPartitionName=devvfs Nodes={node} Default=YES MaxTime=INFINITE State=UP\n",
            free_port(),
            free_port(),
            sock = sock.display(),
            state = state.display(),
            spool = spool.display(),
            d = conf_dir.display(),
            l = logs.display(),
        );
        let conf_path = conf_dir.join("slurm.conf");
        std::fs::write(&conf_path, conf).unwrap();
        // Every Slurm command of this test and of the orchestrator it starts uses this cluster.
        std::env::set_var("SLURM_CONF", &conf_path);
        daemons.push(Proc::spawn_cmd(&system_bin("slurmctld").unwrap(), "slurmctld", &["-D", "-i"], &logs));
        daemons.push(Proc::spawn_cmd(&system_bin("slurmd").unwrap(), "slurmd", &["-D"], &logs));
        let c = Cluster { dir: dir.to_path_buf(), node, daemons };
        wait_until(60 * S, "sinfo to show the node idle", || {
            let (_, out) = slurm("sinfo", &["-h", "-N", "-o", "%N %T"]);
            out.lines().any(|l| l.trim() == format!("{} idle", c.node)).then_some(())
        });
        c
    }

    fn logs(&self) -> String {
        let d = self.dir.join("slurm/log");
        ["slurmctld.log", "slurmd.log"].iter().map(|f| format!("== {f}\n{}", std::fs::read_to_string(d.join(f)).unwrap_or_default())).collect()
    }
}

impl Drop for Cluster {
    fn drop(&mut self) {
        // Cancel what is left (its processes are slurmstepd's, not slurmd's), then stop the daemons.
        let _ = Command::new("scancel").args(["--full", "-u", "root"]).status();
        let t = Instant::now();
        while t.elapsed() < Duration::from_secs(20) {
            let out = Command::new("squeue").args(["-h", "-o", "%i"]).output();
            if out.map(|o| o.stdout.is_empty()).unwrap_or(true) {
                break;
            }
            std::thread::sleep(Duration::from_millis(200));
        }
        for mut d in self.daemons.drain(..).rev() {
            d.terminate();
            if d.wait_exit(5 * S).is_none() {
                d.kill();
            }
        }
        for pid in procs_mentioning(&self.dir.display().to_string()) {
            let _ = Command::new("kill").args(["-KILL", &pid.to_string()]).status();
        }
    }
}

/// Why this machine cannot run the test, if it cannot.
fn skip_reason() -> Option<String> {
    // SAFETY: geteuid has no preconditions.
    if unsafe { libc::geteuid() } != 0 {
        return Some("not root (slurmctld and slurmd run as SlurmUser=root here)".into());
    }
    for b in ["munged", "slurmctld", "slurmd", "sbatch", "scontrol", "scancel", "sinfo", "squeue"] {
        if system_bin(b).is_none() {
            return Some(format!("{b} is missing (scripts/setup.sh installs slurm-wlm and munge as root)"));
        }
    }
    None
}

fn slurm_spec(text: &str, out: &Path) -> String {
    text.lines()
        .map(|l| match l {
            _ if l.starts_with("output:") => format!("output: {}", out.display()),
            "  kind: local" => "  kind: slurm\n  time_limit: \"10:00\"\n  sbatch_args: [--mem=2G]".to_string(),
            _ => l.to_string(),
        })
        .collect::<Vec<_>>()
        .join("\n")
}

fn record(run_dir: &Path) -> serde_json::Value {
    read_json(&run_dir.join("slurm-job.json")).unwrap_or_else(|| panic!("{}/slurm-job.json", run_dir.display()))
}

#[test]
fn slurm_launcher_on_a_real_cluster() {
    if let Some(why) = skip_reason() {
        println!("SKIPPED: {why}");
        return;
    }
    let t0 = Instant::now();
    let dir = test_dir("slurm");
    let cluster = Cluster::start(&dir);
    println!("cluster up in {:.1}s", t0.elapsed().as_secs_f64());

    // 1. The CI curriculum, every run one batch job.
    let text = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../configs/cartpole-vfs.yaml")).unwrap();
    let out = dir.join("jobs");
    let spec = dir.join("cartpole-vfs-slurm.yaml");
    let yaml = slurm_spec(&text, &out);
    assert!(yaml.contains("kind: slurm"), "{yaml}");
    std::fs::write(&spec, yaml).unwrap();
    let t1 = Instant::now();
    let mut orch = Proc::spawn("orchestrator", "submit", &["submit", spec.to_str().unwrap(), "--foreground"], &dir);
    let st = orch.wait_exit(240 * S).expect("the curriculum finishes on Slurm within 240 s");
    let curriculum_s = t1.elapsed().as_secs_f64();
    assert!(st.success(), "submit: {st:?}\n{}\n{}", logs(&dir, "submit"), cluster.logs());
    let job = out.join("cartpole-vfs");
    let status = read_json(&job.join("status.json")).unwrap();
    assert_eq!(status["state"], "done", "{status}");
    let runs = status["runs"].as_array().unwrap();
    assert_eq!(runs.len(), 4, "{status}");
    for r in runs {
        let id = r["id"].as_str().unwrap();
        let d = job.join("runs").join(id);
        assert_eq!(r["state"], "done", "{id}: {r}");
        assert!(r["message"].as_str().unwrap().starts_with("slurm job "), "{id}: {r}");
        assert!(r["steps"].as_u64().unwrap() >= r["budget_steps"].as_u64().unwrap(), "{id}: {r}");
        let done = read_json(&d.join("done.json")).unwrap();
        assert!(Path::new(done["checkpoint"].as_str().unwrap()).join("model.safetensors").exists(), "{id}: {done}");
        assert_eq!(done["recordings"].as_array().unwrap().len(), 5, "{id}: {done}");
        assert!(d.join("metrics/metrics.csv").is_file(), "{id}");
        let script = std::fs::read_to_string(d.join("slurm-job.sh")).unwrap();
        assert!(script.contains("#SBATCH --time=10:00") && script.contains("#SBATCH --mem=2G") && script.contains("#SBATCH --no-requeue"), "{id}: {script}");
        let rec = record(&d);
        let jid = rec["job_id"].as_str().unwrap();
        assert_eq!(job_state(jid), "COMPLETED", "{id}: job {jid}");
        let slurm_out = std::fs::read_to_string(d.join("logs").join(format!("slurm-{jid}.out"))).unwrap();
        assert!(slurm_out.contains(&format!("as slurm job {jid} on {}", cluster.node)), "{id}: {slurm_out}");
        // CartPole's evaluation episodes reach the time limit (as with the local launcher).
        println!("{id}: job {jid}, {} steps, success {}", r["steps"], r["success_rate"]);
    }
    // The skills and the DDQN selector ran learner + actor in the job.
    assert!(job.join("runs/skill/balance/seed-1/logs/actor-0.out").exists());
    assert!(job.join("runs/selector/vfs/ddqn-t25/seed-1/logs/actor-0.out").exists());
    println!("curriculum on slurm: {curriculum_s:.1}s");

    // 2. A node failure mid-run: the run is submitted again and resumes; then a cancel.
    let long = common::spec(&dir, "long", &cartpole_job("long", 1, 2, &[("long", 5_000_000, ONE_ACTOR)]).replace("kind: local", "kind: slurm"), &out);
    let mut orch = Proc::spawn("orchestrator", "submit-long", &["submit", long.to_str().unwrap(), "--foreground"], &dir);
    let run_dir = out.join("long/runs/skill/long/seed-1");
    let first = wait_until(60 * S, "the long run's job RUNNING with a checkpoint", || {
        let rec = read_json(&run_dir.join("slurm-job.json"))?;
        let jid = rec["job_id"].as_str()?.to_string();
        (job_state(&jid) == "RUNNING" && devvfs_orchestrator::launcher::final_checkpoint(&run_dir).is_some()).then_some(jid)
    });
    let (ok, msg) = slurm("scontrol", &["update", &format!("nodename={}", cluster.node), "state=down", "reason=devvfs-test-node-failure"]);
    assert!(ok, "scontrol update state=down: {msg}");
    wait_until(30 * S, "NODE_FAIL of the first job", || (job_state(&first) == "NODE_FAIL").then_some(()));
    // Back to service (ReturnToService may have done it already).
    let _ = slurm("scontrol", &["update", &format!("nodename={}", cluster.node), "state=resume"]);
    let second = wait_until(60 * S, "the run's second job RUNNING", || {
        let rec = read_json(&run_dir.join("slurm-job.json"))?;
        let jid = rec["job_id"].as_str()?.to_string();
        (jid != first && job_state(&jid) == "RUNNING").then_some(jid)
    });
    let rec = record(&run_dir);
    assert_eq!(rec["requeues"], 1, "{rec}");
    assert_eq!(rec["earlier"][0], format!("{first} NODE_FAIL"), "{rec}");
    // The second job's learner resumed from what the first one checkpointed.
    let script = std::fs::read_to_string(run_dir.join("slurm-job.sh")).unwrap();
    assert!(script.contains(" --resume "), "{script}");
    let state = wait_until(20 * S, "the run's note to name the second job", || {
        let s = read_json(&run_dir.join("state.json"))?;
        s["message"].as_str()?.contains(&format!("slurm job {second} RUNNING")).then_some(s)
    });
    let msg = state["message"].as_str().unwrap();
    assert!(msg.contains(&format!("submitted again after {first} NODE_FAIL (1/3)")) && msg.contains("resumed from update-"), "{msg}");
    // `orchestrator status` shows the job and its state in the run's line (status.json is
    // rewritten on the orchestrator's next poll, so it may lag state.json by a moment).
    let status_of = || String::from_utf8_lossy(&Command::new(devvfs_e2e::bin("orchestrator")).args(["status", out.join("long").to_str().unwrap()]).output().unwrap().stdout).into_owned();
    let running = format!("slurm job {second} RUNNING");
    wait_until(20 * S, "`orchestrator status` to show the second job RUNNING", || status_of().contains(&running).then_some(()));

    // Cancel: SIGTERM to the foreground orchestrator scancels the job.
    orch.terminate();
    let st = orch.wait_exit(60 * S).expect("the cancelled orchestrator exits");
    assert!(!st.success(), "a cancelled job exits 1: {st:?}");
    assert_eq!(job_state(&second), "CANCELLED", "{}", cluster.logs());
    let (_, queued) = slurm("squeue", &["-h", "-j", &second, "-o", "%i %T"]);
    assert!(queued.trim().is_empty() || queued.contains("Invalid job id"), "job {second} still queued: {queued}");
    let status = read_json(&out.join("long/status.json")).unwrap();
    assert_eq!(status["state"], "cancelled", "{status}");
    assert_eq!(status["runs"][0]["state"], "cancelled", "{status}");
    wait_until(15 * S, "no process of the cancelled run left", || procs_mentioning(&run_dir.display().to_string()).is_empty().then_some(()));

    // 3. The daemon takes a Slurm spec too (its launcher is picked per spec).
    let addr = dir.join("serve.addr");
    let _serve = Proc::spawn("orchestrator", "serve", &["serve", "--listen", "127.0.0.1:0", "--addr-file", addr.to_str().unwrap()], &dir);
    let url = server_url(&addr, "http");
    let small = common::spec(&dir, "small", &cartpole_job("small", 1, 2, &[("small", 4096, ONE_ACTOR)]).replace("kind: local", "kind: slurm"), &out);
    let mut sub = Proc::spawn("orchestrator", "submit-daemon", &["submit", small.to_str().unwrap(), "--server", &url], &dir);
    let st = sub.wait_exit(120 * S).expect("the daemon's Slurm job finishes");
    assert!(st.success(), "submit to the daemon: {st:?}\n{}\n{}", logs(&dir, "submit-daemon"), logs(&dir, "serve"));
    let status = read_json(&out.join("small/status.json")).unwrap();
    assert_eq!(status["runs"][0]["state"], "done", "{status}");
    assert!(status["runs"][0]["message"].as_str().unwrap().starts_with("slurm job "), "{status}");
    assert!(logs(&dir, "submit-daemon").contains(&format!("submitted job small to {url}")), "{}", logs(&dir, "submit-daemon"));
    drop(cluster);
    println!("slurm live test: {:.1}s in all", t0.elapsed().as_secs_f64());
}
