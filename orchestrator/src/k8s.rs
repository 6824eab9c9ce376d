//! Kubernetes manifests from a job spec (`orchestrator k8s`): for every run of the plan, the
//! objects that run it on a cluster, with the command lines every launcher uses ([`main_argv`]).
//!
//! - A distributed run (PPO, DDQN selectors): the learner as a Job (`backoffLimit: 0`, so a failed learner is
//!   not started over into its own folder), a headless Service for its gRPC port, and its
//!   actors as a Job of `resources.actors` pods (`parallelism = completions`), each pointed
//!   at the Service's DNS name; learner and actors authenticate with the shared token of the
//!   Secret (mounted as a file, `--token-file`).
//! - Every other run (in-process `devvfs-train-selector` for PPO selectors, `-hiro`): one Job.
//! - Every pod mounts the job volume (a PersistentVolumeClaim, `devvfs-jobs` by default, the
//!   orchestrator's of deploy/k8s) at `/data`: the job folder is the spec's `output`/NAME
//!   under it, as for `orchestrator serve` in its pod. Runs of a later level read the
//!   checkpoints of earlier ones there, so a multi-node cluster needs a ReadWriteMany volume.
//! - CPU requests and limits are the run's `resources.cores` (the learner's or trainer's
//!   pod) and `--actor-cpu` per actor; memory is `--memory` per pod.
//!
//! What a run's command line depends on besides the plan (resume or not, a selector's skill
//! checkpoints, a calibrated hand-off) is decided by [`LocalLauncher::prepare`] over a view of
//! the job folder (`--job-folder`, e.g. inside the orchestrator's pod, where it is the real
//! one): a run whose dependencies have no checkpoint there yet is not rendered but listed as
//! waiting, to be rendered once they finished.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde_json::{json, Value};

use crate::job::JobFolder;
use crate::launcher::{actor_argv, distributed, main_argv, ArgvContext, LaunchError, Launcher, LocalLauncher, RunContext, ACTOR_BIN};
use crate::plan::{Plan, RunPlan};

/// The learner's gRPC port in the pod (and its Service's).
pub const LEARNER_PORT: u16 = 50051;
/// Where pods mount the job volume; their working directory.
pub const DATA_ROOT: &str = "/data";
/// Where pods mount the token Secret; the token is its key `token`.
pub const TOKEN_DIR: &str = "/etc/devvfs/token";
/// Where the image keeps the binaries (deploy/Containerfile).
pub const BIN_DIR: &str = "/usr/local/bin";

/// A spec or flag the renderer refuses; each says what to change.
#[derive(Debug, thiserror::Error)]
pub enum K8sError {
    #[error("{0}")]
    Bad(String),
    #[error(transparent)]
    Launch(#[from] LaunchError),
    #[error("{}: {source}", path.display())]
    Io { path: PathBuf, source: std::io::Error },
}

/// The renderer's settings (the `orchestrator k8s` flags).
#[derive(Clone, Debug)]
pub struct K8sOptions {
    /// The container image (deploy/Containerfile), e.g. `registry.example/devvfs:0.1.0`.
    pub image: String,
    /// The namespace of every object.
    pub namespace: String,
    /// The PersistentVolumeClaim holding the job folders, mounted at [`DATA_ROOT`].
    pub claim: String,
    /// The Secret with the shared token (key `token`).
    pub token_secret: String,
    /// Memory request and limit of every pod (a Kubernetes quantity).
    pub memory: String,
    /// CPU request and limit of each actor pod (a Kubernetes quantity).
    pub actor_cpu: String,
    /// The job folder as this process sees it (for resuming and for the checkpoints later
    /// levels need); None: a fresh start of every run, and runs with dependencies wait.
    pub job_folder: Option<PathBuf>,
    /// Only the runs of this level (0: runs without dependencies).
    pub level: Option<usize>,
}

/// One run's manifests.
#[derive(Clone, Debug)]
pub struct RenderedRun {
    pub run_id: String,
    pub level: usize,
    /// Its objects' common name prefix (a DNS label).
    pub name: String,
    pub objects: Vec<Value>,
}

/// The renderer's output: the runs rendered, and those waiting for dependencies.
#[derive(Clone, Debug, Default)]
pub struct Rendered {
    pub runs: Vec<RenderedRun>,
    /// (run id, why it is not rendered yet).
    pub waiting: Vec<(String, String)>,
}

/// A DNS-1123 label (lowercase letters, digits, `-`; at most `max` characters, starting with a
/// letter) from `s`: other characters become `-`; a name cut short ends in a hash of `s`, so
/// two long names stay apart.
pub fn dns_label(s: &str, max: usize) -> String {
    let mut out = String::new();
    for c in s.chars() {
        let c = c.to_ascii_lowercase();
        let c = if c.is_ascii_lowercase() || c.is_ascii_digit() { c } else { '-' };
        if !(c == '-' && (out.is_empty() || out.ends_with('-'))) {
            out.push(c);
        }
    }
    while out.ends_with('-') {
        out.pop();
    }
    if !out.starts_with(|c: char| c.is_ascii_lowercase()) {
        out.insert_str(0, "r-");
    }
    if out.len() > max {
        let hash = s.bytes().fold(0xcbf29ce484222325u64, |h, b| (h ^ b as u64).wrapping_mul(0x100000001b3));
        let tag = format!("-{:08x}", hash as u32);
        out.truncate(max - tag.len());
        while out.ends_with('-') {
            out.pop();
        }
        out.push_str(&tag);
    }
    out
}

/// The job folder in the pods: the plan's (its spec's `output` taken from [`DATA_ROOT`]).
fn cluster_job_folder(plan: &Plan) -> Result<PathBuf, K8sError> {
    let root = Path::new(DATA_ROOT);
    let dir = if plan.out_dir.is_relative() { root.join(&plan.out_dir) } else { plan.out_dir.clone() };
    if !dir.starts_with(root) {
        return Err(K8sError::Bad(format!(
            "the job folder {} is not on the job volume: a spec's `output` must be relative (to {DATA_ROOT}) or under {DATA_ROOT} to run on Kubernetes",
            dir.display()
        )));
    }
    Ok(dir)
}

/// A path under `local` as the pods see it (under `cluster`).
fn to_cluster(p: &Path, local: &Path, cluster: &Path) -> PathBuf {
    p.strip_prefix(local).map(|rest| cluster.join(rest)).unwrap_or_else(|_| p.to_path_buf())
}

fn check_quantity(flag: &str, q: &str) -> Result<(), K8sError> {
    let digits = q.trim_end_matches(|c: char| c.is_ascii_alphabetic());
    let unit = &q[digits.len()..];
    let ok = !digits.is_empty() && digits.parse::<f64>().is_ok_and(|v| v > 0.0) && ["", "m", "k", "M", "G", "T", "Ki", "Mi", "Gi", "Ti"].contains(&unit);
    if ok {
        Ok(())
    } else {
        Err(K8sError::Bad(format!("{flag} {q:?} is not a positive Kubernetes quantity (e.g. 500m, 2, 4Gi)")))
    }
}

/// Renders every run of `plan` (see the module docs); `launcher` checks the runs and finds
/// their binaries (the image has the same ones).
pub fn render(plan: &Plan, launcher: &LocalLauncher, opts: &K8sOptions) -> Result<Rendered, K8sError> {
    check_quantity("--memory", &opts.memory)?;
    check_quantity("--actor-cpu", &opts.actor_cpu)?;
    for (flag, v) in [("--namespace", &opts.namespace), ("--claim", &opts.claim), ("--token-secret", &opts.token_secret)] {
        if dns_label(v, 63) != *v {
            return Err(K8sError::Bad(format!("{flag} {v:?} is not a DNS label (lowercase letters, digits and '-', starting with a letter)")));
        }
    }
    if opts.image.trim().is_empty() || opts.image.contains(char::is_whitespace) {
        return Err(K8sError::Bad(format!("--image {:?} is not an image name", opts.image)));
    }
    if let Some(j) = opts.job_folder.as_ref().filter(|j| !j.is_dir()) {
        return Err(K8sError::Bad(format!("--job-folder {} is not a folder", j.display())));
    }
    let cluster_root = cluster_job_folder(plan)?;
    let cluster = JobFolder::new(cluster_root.clone());
    // Without a job folder, a fresh one that only this rendering sees.
    let scratch = std::env::temp_dir().join(format!("devvfs-k8s-{}", std::process::id()));
    let local_root = opts.job_folder.clone().unwrap_or_else(|| scratch.join(&plan.job_name));
    let local = JobFolder::new(local_root.clone());
    let levels = plan.levels();
    let job = dns_label(&plan.job_name, 63);
    let mut out = Rendered::default();
    let mut names: BTreeMap<String, String> = BTreeMap::new();
    let result = (|| {
        for run in &plan.runs {
            let level = levels.get(&run.id).copied().unwrap_or(0);
            if opts.level.is_some_and(|l| l != level) {
                continue;
            }
            // "-learner" / "-actors" follow; a Job's pods carry its name in a 63-character label.
            let name = dns_label(&format!("{}-{}", plan.job_name, run.id), 52);
            if let Some(other) = names.insert(name.clone(), run.id.clone()) {
                return Err(K8sError::Bad(format!("runs {other} and {} get the same Kubernetes name {name}; rename one of their entries", run.id)));
            }
            let ctx = RunContext { run_dir: local.run_dir(&run.id), dep_dirs: run.depends_on.iter().map(|d| (d.clone(), local.run_dir(d))).collect() };
            launcher.check(run)?;
            std::fs::create_dir_all(ctx.run_dir.join("logs")).map_err(|source| K8sError::Io { path: ctx.run_dir.clone(), source })?;
            let mut cx = match launcher.prepare(run, &ctx) {
                Ok((cx, _note)) => cx,
                Err(LaunchError::NoCheckpoint { dep, dir, .. }) => {
                    let why = match &opts.job_folder {
                        Some(_) => format!("{dep} has no checkpoint under {} yet", dir.display()),
                        None => format!("{dep} has no checkpoint yet (no --job-folder given)"),
                    };
                    out.waiting.push((run.id.clone(), why));
                    continue;
                }
                Err(e) => return Err(e.into()),
            };
            cx.out = cluster.run_dir(&run.id).display().to_string();
            cx.listen = format!("0.0.0.0:{LEARNER_PORT}");
            for ck in cx.skill_checkpoints.values_mut() {
                *ck = to_cluster(ck, &local_root, &cluster_root);
            }
            let objects = run_objects(plan, run, level, &job, &name, &cx, opts)?;
            out.runs.push(RenderedRun { run_id: run.id.clone(), level, name, objects });
        }
        Ok(())
    })();
    if opts.job_folder.is_none() {
        let _ = std::fs::remove_dir_all(&scratch);
    }
    result.map(|()| out)
}

/// The objects of one run.
fn run_objects(plan: &Plan, run: &RunPlan, level: usize, job: &str, name: &str, cx: &ArgvContext, opts: &K8sOptions) -> Result<Vec<Value>, K8sError> {
    let main = main_argv(run, cx)?;
    let labels = |component: &str| {
        json!({
            "app.kubernetes.io/name": "devvfs",
            "app.kubernetes.io/part-of": "devvfs",
            "app.kubernetes.io/component": component,
            "app.kubernetes.io/managed-by": "devvfs-orchestrator",
            "devvfs.io/job": job,
            "devvfs.io/run": name,
            "devvfs.io/level": level.to_string(),
        })
    };
    let annotations = json!({
        "devvfs.io/run-id": run.id,
        "devvfs.io/job-name": plan.job_name,
        "devvfs.io/depends-on": run.depends_on.join(","),
        "devvfs.io/fingerprint": run.fingerprint,
    });
    let meta = |obj_name: &str, component: &str| json!({"name": obj_name, "namespace": opts.namespace, "labels": labels(component), "annotations": annotations});
    let resources = |cpu: &str| json!({"requests": {"cpu": cpu, "memory": opts.memory}, "limits": {"cpu": cpu, "memory": opts.memory}});
    let cores = run.resources.cores.max(1).to_string();
    let token_file = format!("{TOKEN_DIR}/token");
    let distributed = distributed(run);
    let mut volumes = vec![json!({"name": "data", "persistentVolumeClaim": {"claimName": opts.claim}}), json!({"name": "tmp", "emptyDir": {}})];
    let mut mounts = vec![json!({"name": "data", "mountPath": DATA_ROOT}), json!({"name": "tmp", "mountPath": "/tmp"})];
    if distributed {
        volumes.push(json!({"name": "token", "secret": {"secretName": opts.token_secret, "defaultMode": 0o400}}));
        mounts.push(json!({"name": "token", "mountPath": TOKEN_DIR, "readOnly": true}));
    }
    let container = |cname: &str, bin: &str, args: &[String], cpu: &str, extra: Value| {
        let mut c = json!({
            "name": cname,
            "image": opts.image,
            "command": [format!("{BIN_DIR}/{bin}")],
            "args": args,
            "workingDir": DATA_ROOT,
            "resources": resources(cpu),
            "volumeMounts": mounts,
            "securityContext": {"allowPrivilegeEscalation": false, "readOnlyRootFilesystem": true, "capabilities": {"drop": ["ALL"]}},
        });
        if let (Value::Object(c), Value::Object(e)) = (&mut c, extra) {
            c.extend(e);
        }
        c
    };
    let pod = |component: &str, restart: &str, containers: Value| {
        json!({
            "metadata": {"labels": labels(component), "annotations": annotations},
            "spec": {
                "restartPolicy": restart,
                "securityContext": {"runAsNonRoot": true, "runAsUser": 65532, "runAsGroup": 65532, "fsGroup": 65532},
                // The learner checkpoints on SIGTERM (a deleted Job).
                "terminationGracePeriodSeconds": 60,
                "containers": containers,
                "volumes": volumes,
            }
        })
    };
    let job_obj = |obj_name: &str, component: &str, spec: Value| json!({"apiVersion": "batch/v1", "kind": "Job", "metadata": meta(obj_name, component), "spec": spec});
    if !distributed {
        let c = container(main.label, main.bin, &main.args, &cores, json!({}));
        return Ok(vec![job_obj(name, "trainer", json!({"backoffLimit": 0, "template": pod("trainer", "Never", json!([c]))}))]);
    }
    // The learner serves the cluster (the token is needed off loopback) and only gRPC: its
    // actors are in other pods, whose /dev/shm it does not share.
    let mut largs = main.args.clone();
    largs.extend(["--token-file".into(), token_file.clone(), "--no-shm".into()]);
    let learner = format!("{name}-learner");
    let port = json!([{"name": "grpc", "containerPort": LEARNER_PORT}]);
    let probe = json!({"tcpSocket": {"port": "grpc"}, "periodSeconds": 5});
    let lc = container("learner", main.bin, &largs, &cores, json!({"ports": port, "readinessProbe": probe}));
    let mut sel = labels("learner");
    if let Value::Object(m) = &mut sel {
        m.retain(|k, _| k == "devvfs.io/run" || k == "app.kubernetes.io/component");
    }
    let service = json!({
        "apiVersion": "v1",
        "kind": "Service",
        "metadata": meta(&learner, "learner"),
        "spec": {
            "clusterIP": "None",
            "publishNotReadyAddresses": true,
            "selector": sel,
            "ports": [{"name": "grpc", "port": LEARNER_PORT, "targetPort": "grpc", "appProtocol": "grpc"}],
        }
    });
    let url = format!("http://{learner}.{}.svc.cluster.local:{LEARNER_PORT}", opts.namespace);
    // Each pod names itself; the learner may come up after its actors (image pulls), so they
    // wait longer than on one host; the token; gRPC only.
    let mut aargs = actor_argv(&url, "$(POD_NAME)");
    if let Some(i) = aargs.iter().position(|a| a == "--give-up-after-s") {
        aargs[i + 1] = "600".into();
    }
    aargs.extend(["--transport".into(), "grpc".into(), "--token-file".into(), token_file]);
    let env = json!({"env": [{"name": "POD_NAME", "valueFrom": {"fieldRef": {"fieldPath": "metadata.name"}}}]});
    let ac = container("actor", ACTOR_BIN, &aargs, &opts.actor_cpu, env);
    let n = run.resources.actors.max(1);
    Ok(vec![
        service,
        job_obj(&learner, "learner", json!({"backoffLimit": 0, "template": pod("learner", "Never", json!([lc]))})),
        // An actor that fails is restarted in its pod and registers anew (it joins the next round).
        job_obj(&format!("{name}-actors"), "actor", json!({"parallelism": n, "completions": n, "backoffLimit": 10 * n, "template": pod("actor", "OnFailure", json!([ac]))})),
    ])
}

/// `v` as block-style YAML (strings JSON-quoted, which YAML reads as they are).
pub fn to_yaml(v: &Value) -> String {
    let mut out = String::new();
    emit(v, 0, &mut out);
    out
}

fn scalar(v: &Value) -> Option<String> {
    match v {
        Value::Object(m) if m.is_empty() => Some("{}".into()),
        Value::Array(a) if a.is_empty() => Some("[]".into()),
        Value::Object(_) | Value::Array(_) => None,
        other => Some(other.to_string()),
    }
}

fn key(k: &str) -> String {
    if !k.is_empty() && k.chars().all(|c| c.is_ascii_alphanumeric() || "._/-".contains(c)) && k.starts_with(|c: char| c.is_ascii_alphabetic()) {
        k.to_string()
    } else {
        Value::String(k.into()).to_string()
    }
}

fn emit(v: &Value, indent: usize, out: &mut String) {
    let pad = " ".repeat(indent);
    match v {
        Value::Object(m) if !m.is_empty() => {
            for (k, v) in m {
                match scalar(v) {
                    Some(s) => out.push_str(&format!("{pad}{}: {s}\n", key(k))),
                    None => {
                        out.push_str(&format!("{pad}{}:\n", key(k)));
                        emit(v, indent + 2, out);
                    }
                }
            }
        }
        Value::Array(a) if !a.is_empty() => {
            for item in a {
                match scalar(item) {
                    Some(s) => out.push_str(&format!("{pad}- {s}\n")),
                    None => {
                        let mut inner = String::new();
                        emit(item, indent + 2, &mut inner);
                        out.push_str(&pad);
                        out.push_str("- ");
                        out.push_str(&inner[indent + 2..]);
                    }
                }
            }
        }
        other => out.push_str(&format!("{pad}{}\n", scalar(other).unwrap_or_default())),
    }
}

/// One run's file: a comment naming the run, then its objects as YAML documents.
pub fn run_file(r: &RenderedRun) -> String {
    let mut s = format!("# run {} (level {})\n", r.run_id, r.level);
    for o in &r.objects {
        s.push_str("---\n");
        s.push_str(&to_yaml(o));
    }
    s
}

/// Writes each run's file to `DIR/level-N/NAME.yaml` (returns their paths).
pub fn write(rendered: &Rendered, dir: &Path) -> Result<Vec<PathBuf>, K8sError> {
    let mut paths = Vec::new();
    for r in &rendered.runs {
        let d = dir.join(format!("level-{}", r.level));
        std::fs::create_dir_all(&d).map_err(|source| K8sError::Io { path: d.clone(), source })?;
        let p = d.join(format!("{}.yaml", r.name));
        std::fs::write(&p, run_file(r)).map_err(|source| K8sError::Io { path: p.clone(), source })?;
        paths.push(p);
    }
    Ok(paths)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dns_labels_are_lowercase_bounded_and_distinct() {
        assert_eq!(dns_label("cartpole-vfs-skill/balance_myopic/seed-1", 52), "cartpole-vfs-skill-balance-myopic-seed-1");
        assert_eq!(dns_label("1job", 63), "r-1job");
        let a = dns_label(&format!("{}-a", "x".repeat(80)), 52);
        let b = dns_label(&format!("{}-b", "x".repeat(80)), 52);
        assert!(a.len() <= 52 && b.len() <= 52 && a != b, "{a} {b}");
    }

    #[test]
    fn yaml_is_block_style_with_quoted_strings() {
        let v = json!({"a": {"b": [1, "2", {"c": true, "d": []}]}, "weird key": {}});
        assert_eq!(to_yaml(&v), "a:\n  b:\n    - 1\n    - \"2\"\n    - c: true\n      d: []\n\"weird key\": {}\n");
    }

    #[test]
    fn quantities_are_checked() {
        assert!(check_quantity("--memory", "4Gi").is_ok());
        assert!(check_quantity("--actor-cpu", "500m").is_ok());
        assert!(check_quantity("--memory", "lots").is_err());
        assert!(check_quantity("--memory", "-1Gi").is_err());
    }
}
