//! Shared by the orchestrator's tests: job specs in a fresh folder, the processes of a job
//! folder, their logs (the process helpers themselves are devvfs-e2e's).

#![allow(dead_code, unused_imports)]

use std::path::{Path, PathBuf};

pub use devvfs_e2e::{server_url, test_dir, wait_until, Proc, S};

/// Writes `yaml` (with `OUTPUT` replaced by `out`) to `dir/NAME.yaml`.
pub fn spec(dir: &Path, name: &str, yaml: &str, out: &Path) -> PathBuf {
    let p = dir.join(format!("{name}.yaml"));
    std::fs::write(&p, yaml.replace("OUTPUT", &out.display().to_string())).unwrap();
    p
}

/// A skill's resources: one actor of 8 environments on one core.
pub const ONE_ACTOR: &str = "resources: { actors: 1, envs_per_actor: 8, cores: 1 }";

/// The YAML of job `name` (output `OUTPUT`, see [`spec`]): CartPole-v1 skills on the local
/// launcher with `max_cores`, one seed; each skill is `(name, steps, more)`, `more` a line of
/// its other fields (e.g. [`ONE_ACTOR`]) or empty.
pub fn cartpole_job(name: &str, seed: u64, max_cores: u32, skills: &[(&str, u64, &str)]) -> String {
    let mut y = format!("name: {name}\noutput: OUTPUT\nseeds: [{seed}]\nlauncher: {{ kind: local, max_cores: {max_cores} }}\ntasks:\n  cartpole: {{ env: CartPole-v1 }}\nskills:\n");
    for (skill, steps, more) in skills {
        y.push_str(&format!("  {skill}:\n    task: cartpole\n    steps: {steps}\n"));
        if !more.is_empty() {
            y.push_str(&format!("    {more}\n"));
        }
    }
    y
}

/// Pids of live processes whose command line mentions `needle` (a job folder).
pub fn procs_mentioning(needle: &str) -> Vec<u32> {
    let mut v = Vec::new();
    for e in std::fs::read_dir("/proc").unwrap().flatten() {
        let Some(pid) = e.file_name().to_str().and_then(|s| s.parse::<u32>().ok()) else { continue };
        let Ok(cmd) = std::fs::read(e.path().join("cmdline")) else { continue };
        let stat = std::fs::read_to_string(e.path().join("stat")).unwrap_or_default();
        // Zombies (state Z) are gone for our purpose.
        if stat.rsplit(')').next().is_some_and(|s| s.trim_start().starts_with('Z')) {
            continue;
        }
        if String::from_utf8_lossy(&cmd).contains(needle) {
            v.push(pid);
        }
    }
    v
}

pub fn read_json(p: &Path) -> Option<serde_json::Value> {
    serde_json::from_slice(&std::fs::read(p).ok()?).ok()
}

/// The `orchestrator` binary's stdout+stderr of a finished run, for assertion messages.
pub fn logs(dir: &Path, label: &str) -> String {
    format!("{}{}", std::fs::read_to_string(dir.join(format!("{label}.out"))).unwrap_or_default(), std::fs::read_to_string(dir.join(format!("{label}.err"))).unwrap_or_default())
}

/// Live (non-zombie) children of `pid`.
pub fn children(pid: u32) -> Vec<u32> {
    let mut v = Vec::new();
    for e in std::fs::read_dir("/proc").unwrap().flatten() {
        let Some(p) = e.file_name().to_str().and_then(|s| s.parse::<u32>().ok()) else { continue };
        let stat = std::fs::read_to_string(e.path().join("stat")).unwrap_or_default();
        // pid (comm) state ppid ...
        let mut rest = stat.rsplit(')').next().unwrap_or("").split_whitespace();
        let (state, ppid) = (rest.next().unwrap_or("Z"), rest.next().and_then(|x| x.parse::<u32>().ok()));
        if ppid == Some(pid) && state != "Z" {
            v.push(p);
        }
    }
    v
}

/// Whether `pid` is a live (non-zombie) process.
pub fn alive(pid: u32) -> bool {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).unwrap_or_default();
    !stat.is_empty() && !stat.rsplit(')').next().unwrap_or("").trim_start().starts_with('Z')
}
