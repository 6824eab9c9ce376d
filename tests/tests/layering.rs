//! The crate stack of docs/ARCHITECTURE.md, enforced: every workspace crate depends (normal and
//! build dependencies) only on workspace crates below it, every member has a place in the
//! stack, and the promises the stack makes hold on the resolved graph: the networking crate
//! and the core compile neither burn nor a physics engine, the environments no burn, and the
//! actor process links no trainer. Reads `cargo metadata` (offline, from Cargo.lock).

use std::collections::{BTreeMap, BTreeSet};
use std::process::Command;

/// Bottom up. A crate may depend only on crates earlier in this list.
const STACK: &[&str] = &[
    "devvfs-proto",
    "devvfs-core",
    "devvfs-nets",
    "devvfs-transport",
    "devvfs-envs",
    "devvfs-sampling",
    "devvfs-telemetry",
    "devvfs-actor",
    "devvfs-algos",
    "devvfs-learner",
    "devvfs-orchestrator",
    "devvfs-e2e",
];

/// Packages a crate must never have in its resolved (normal + build) dependency closure.
const NEVER: &[(&str, &[&str])] = &[
    ("devvfs-core", &["burn", "mujoco-rs", "wrapped2d", "tonic", "iceoryx2"]),
    ("devvfs-transport", &["burn", "mujoco-rs", "wrapped2d", "devvfs-nets", "devvfs-envs"]),
    ("devvfs-envs", &["burn", "tonic", "iceoryx2"]),
    ("devvfs-actor", &["devvfs-algos", "devvfs-telemetry"]),
];

struct Graph {
    /// Package name -> (its workspace dependencies, kinds normal/build only).
    workspace_deps: BTreeMap<String, BTreeSet<String>>,
    /// Package id -> name, and resolved normal/build edges by id.
    names: BTreeMap<String, String>,
    edges: BTreeMap<String, Vec<String>>,
    members: BTreeMap<String, String>,
}

fn metadata() -> Graph {
    let root = concat!(env!("CARGO_MANIFEST_DIR"), "/..");
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let out = Command::new(cargo).args(["metadata", "--format-version", "1", "--offline", "--locked"]).current_dir(root).output().expect("run cargo metadata");
    assert!(out.status.success(), "cargo metadata failed: {}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("cargo metadata JSON");
    let members: BTreeSet<&str> = v["workspace_members"].as_array().unwrap().iter().map(|m| m.as_str().unwrap()).collect();
    let mut g = Graph { workspace_deps: BTreeMap::new(), names: BTreeMap::new(), edges: BTreeMap::new(), members: BTreeMap::new() };
    for p in v["packages"].as_array().unwrap() {
        let (id, name) = (p["id"].as_str().unwrap(), p["name"].as_str().unwrap());
        g.names.insert(id.to_string(), name.to_string());
        if !members.contains(id) {
            continue;
        }
        g.members.insert(name.to_string(), id.to_string());
        let deps = p["dependencies"]
            .as_array()
            .unwrap()
            .iter()
            .filter(|d| d["kind"].as_str() != Some("dev") && d["path"].is_string())
            .map(|d| d["name"].as_str().unwrap().to_string())
            .collect();
        g.workspace_deps.insert(name.to_string(), deps);
    }
    for n in v["resolve"]["nodes"].as_array().unwrap() {
        let to: Vec<String> = n["deps"]
            .as_array()
            .unwrap()
            .iter()
            .filter(|d| d["dep_kinds"].as_array().unwrap().iter().any(|k| k["kind"].as_str() != Some("dev")))
            .map(|d| d["pkg"].as_str().unwrap().to_string())
            .collect();
        g.edges.insert(n["id"].as_str().unwrap().to_string(), to);
    }
    g
}

fn closure(g: &Graph, id: &str) -> BTreeSet<String> {
    let (mut seen, mut todo) = (BTreeSet::new(), vec![id.to_string()]);
    while let Some(x) = todo.pop() {
        for y in g.edges.get(&x).into_iter().flatten() {
            if seen.insert(y.clone()) {
                todo.push(y.clone());
            }
        }
    }
    seen.iter().map(|i| g.names[i].clone()).collect()
}

#[test]
fn every_crate_depends_only_on_crates_below_it() {
    let g = metadata();
    let place: BTreeMap<&str, usize> = STACK.iter().enumerate().map(|(i, n)| (*n, i)).collect();
    let mut wrong = Vec::new();
    for name in g.members.keys() {
        let Some(&level) = place.get(name.as_str()) else {
            wrong.push(format!("{name} is a workspace member but has no place in the stack (tests/tests/layering.rs STACK, docs/ARCHITECTURE.md)"));
            continue;
        };
        for dep in &g.workspace_deps[name] {
            match place.get(dep.as_str()) {
                Some(&l) if l < level => {}
                Some(_) => wrong.push(format!("{name} depends on {dep}, which is not below it in the stack")),
                None => wrong.push(format!("{name} depends on {dep}, which has no place in the stack")),
            }
        }
    }
    assert!(wrong.is_empty(), "the crate stack is broken:\n  {}", wrong.join("\n  "));
    assert_eq!(g.members.len(), STACK.len(), "every crate of the stack is a workspace member");
}

#[test]
fn the_stack_keeps_its_promises_on_the_resolved_graph() {
    let g = metadata();
    let mut wrong = Vec::new();
    for (name, never) in NEVER {
        let all = closure(&g, &g.members[*name]);
        for bad in *never {
            if all.contains(*bad) {
                wrong.push(format!("{name} pulls in {bad}"));
            }
        }
    }
    assert!(wrong.is_empty(), "{}", wrong.join("\n"));
}
