//! Kubernetes: `orchestrator k8s` renders configs/cartpole-vfs.yaml's runs (kinds, replicas =
//! actors, CPU = cores, the launchers' command lines, the learner's address, the token
//! Secret), selectors once their skills have checkpoints, refuses bad input; and every manifest
//! of deploy/k8s and of the renderer passes `kubernetes-validate --strict` offline against the
//! Kubernetes OpenAPI schemas (installed into .venv by scripts/setup.sh).

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use devvfs_orchestrator::launcher::{main_argv, ArgvContext, LocalLauncher};
use devvfs_orchestrator::plan::Plan;
use devvfs_orchestrator::spec::{parse_str, yaml};
use serde_json::Value;

fn root() -> PathBuf {
    PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/.."))
}

fn test_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("devvfs-k8s-test-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Runs `program` from the repository root with a bounded wait: (exit code, stdout, stderr).
fn run(program: &Path, args: &[&str]) -> (i32, String, String) {
    let mut child = Command::new(program).args(args).current_dir(root()).stdout(Stdio::piped()).stderr(Stdio::piped()).spawn().unwrap_or_else(|e| panic!("starting {}: {e}", program.display()));
    let deadline = Instant::now() + Duration::from_secs(120);
    while child.try_wait().unwrap().is_none() {
        if Instant::now() > deadline {
            let _ = child.kill();
            panic!("{} {args:?} did not finish within 120 s", program.display());
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    let out = child.wait_with_output().unwrap();
    (out.status.code().unwrap_or(-1), String::from_utf8_lossy(&out.stdout).into_owned(), String::from_utf8_lossy(&out.stderr).into_owned())
}

fn orchestrator(args: &[&str]) -> (i32, String, String) {
    run(Path::new(env!("CARGO_BIN_EXE_orchestrator")), args)
}

/// The YAML documents of a file, through the spec's YAML 1.2 parser (not the renderer's code).
fn documents(path: &Path) -> Vec<Value> {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    text.split("\n---\n")
        .filter_map(|d| yaml::parse(d).unwrap_or_else(|e| panic!("{}: {e:?}", path.display())))
        .map(|n| n.to_json().unwrap())
        .collect()
}

fn strs(v: &Value) -> Vec<String> {
    v.as_array().unwrap_or_else(|| panic!("not a list: {v}")).iter().map(|s| s.as_str().unwrap().to_string()).collect()
}

fn container(obj: &Value) -> &Value {
    &obj["spec"]["template"]["spec"]["containers"][0]
}

/// cartpole-vfs.yaml with 3 actors of 8 environments and 2 cores per run.
fn three_actors(dir: &Path) -> (PathBuf, String) {
    let text = std::fs::read_to_string(root().join("configs/cartpole-vfs.yaml")).unwrap();
    let text = text.replace("  actors: 1\n", "  actors: 3\n  envs_per_actor: 8\n").replace("  cores: 1\n", "  cores: 2\n");
    assert!(text.contains("actors: 3") && text.contains("cores: 2"), "configs/cartpole-vfs.yaml changed its resources block");
    let p = dir.join("cartpole-vfs-3.yaml");
    std::fs::write(&p, &text).unwrap();
    (p, text)
}

/// What the local launcher's argv builder gives `run_id` of `text` for the cluster's folder.
fn expected_main_args(text: &str, run_id: &str, cx_edit: impl FnOnce(&mut ArgvContext)) -> Vec<String> {
    let plan = Plan::from_spec(&parse_str(text, "spec").unwrap());
    let run = plan.runs.iter().find(|r| r.id == run_id).unwrap();
    let mut cx = ArgvContext::new(format!("/data/out/jobs/cartpole-vfs/runs/{run_id}"), "0.0.0.0:50051", LocalLauncher::new(PathBuf::new()).checkpoint_every);
    cx_edit(&mut cx);
    main_argv(run, &cx).unwrap().args
}

#[test]
fn cartpole_vfs_renders_a_learner_its_actors_and_a_job_per_run() {
    let dir = test_dir("render");
    let (spec, text) = three_actors(&dir);
    let out = dir.join("manifests");
    let (code, stdout, stderr) = orchestrator(&["k8s", spec.to_str().unwrap(), "--out", out.to_str().unwrap(), "--image", "registry.example/devvfs:test"]);
    assert_eq!(code, 0, "{stdout}\n{stderr}");
    // The selector needs its skills' checkpoints: it waits.
    assert!(stderr.contains("waiting: selector/vfs/ddqn-t25/seed-1: skill/balance"), "{stderr}");
    assert!(!out.join("level-1").exists());
    let mut files: Vec<String> = std::fs::read_dir(out.join("level-0")).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
    files.sort();
    assert_eq!(files, ["cartpole-vfs-baseline-flat-ppo-seed-1.yaml", "cartpole-vfs-skill-balance-myopic-seed-1.yaml", "cartpole-vfs-skill-balance-seed-1.yaml"]);

    let docs = documents(&out.join("level-0/cartpole-vfs-skill-balance-seed-1.yaml"));
    let kinds: Vec<&str> = docs.iter().map(|d| d["kind"].as_str().unwrap()).collect();
    assert_eq!(kinds, ["Service", "Job", "Job"]);
    let (svc, learner, actors) = (&docs[0], &docs[1], &docs[2]);
    for d in &docs {
        assert_eq!(d["metadata"]["namespace"], "devvfs");
        assert_eq!(d["metadata"]["annotations"]["devvfs.io/run-id"], "skill/balance/seed-1");
        assert_eq!(d["metadata"]["labels"]["app.kubernetes.io/part-of"], "devvfs");
    }
    // The learner: a Job that is not retried, CPU = cores, the launchers' argv for the cluster.
    assert_eq!(learner["metadata"]["name"], "cartpole-vfs-skill-balance-seed-1-learner");
    assert_eq!(learner["spec"]["backoffLimit"], 0);
    let lc = container(learner);
    assert_eq!(lc["image"], "registry.example/devvfs:test");
    assert_eq!(lc["command"], serde_json::json!(["/usr/local/bin/learner"]));
    assert_eq!(lc["resources"]["requests"]["cpu"], "2");
    assert_eq!(lc["resources"]["limits"]["cpu"], "2");
    let mut want = expected_main_args(&text, "skill/balance/seed-1", |_| {});
    want.extend(["--token-file", "/etc/devvfs/token/token", "--no-shm"].map(String::from));
    let largs = strs(&lc["args"]);
    assert_eq!(largs, want);
    for pair in [["--listen", "0.0.0.0:50051"], ["--min-actors", "3"], ["--out", "/data/out/jobs/cartpole-vfs/runs/skill/balance/seed-1"], ["--env", "CartPole-v1"]] {
        assert!(largs.windows(2).any(|w| w == pair), "learner args lack {pair:?}: {largs:?}");
    }
    // Its headless Service selects the learner's pod.
    assert_eq!(svc["metadata"]["name"], learner["metadata"]["name"]);
    assert_eq!(svc["spec"]["clusterIP"], "None");
    assert_eq!(svc["spec"]["ports"][0]["port"], 50051);
    let pod_labels = &learner["spec"]["template"]["metadata"]["labels"];
    for (k, v) in svc["spec"]["selector"].as_object().unwrap() {
        assert_eq!(&pod_labels[k], v, "selector {k}");
    }
    // The actors: resources.actors pods, each pointed at the Service's DNS name.
    assert_eq!(actors["spec"]["parallelism"], 3);
    assert_eq!(actors["spec"]["completions"], 3);
    let ac = container(actors);
    assert_eq!(ac["command"], serde_json::json!(["/usr/local/bin/actor"]));
    assert_eq!(ac["resources"]["requests"]["cpu"], "1");
    let aargs = strs(&ac["args"]);
    let url = "http://cartpole-vfs-skill-balance-seed-1-learner.devvfs.svc.cluster.local:50051";
    for pair in [["--learner", url], ["--name", "$(POD_NAME)"], ["--transport", "grpc"], ["--token-file", "/etc/devvfs/token/token"]] {
        assert!(aargs.windows(2).any(|w| w == pair), "actor args lack {pair:?}: {aargs:?}");
    }
    assert_eq!(ac["env"][0]["valueFrom"]["fieldRef"]["fieldPath"], "metadata.name");
    // Both read the token from the Secret's file, mounted where --token-file points.
    for pod in [learner, actors] {
        let spec = &pod["spec"]["template"]["spec"];
        let vols = spec["volumes"].as_array().unwrap();
        let token = vols.iter().find(|v| v["name"] == "token").expect("a token volume");
        assert_eq!(token["secret"]["secretName"], "devvfs-token");
        let mounts = spec["containers"][0]["volumeMounts"].as_array().unwrap();
        assert!(mounts.iter().any(|m| m["name"] == "token" && m["mountPath"] == "/etc/devvfs/token"));
        let data = vols.iter().find(|v| v["name"] == "data").unwrap();
        assert_eq!(data["persistentVolumeClaim"]["claimName"], "devvfs-jobs");
        assert_eq!(spec["securityContext"]["runAsNonRoot"], true);
    }

    // The baseline is distributed too; the myopic skill's argv carries its own gamma.
    let myopic = documents(&out.join("level-0/cartpole-vfs-skill-balance-myopic-seed-1.yaml"));
    let margs = strs(&container(&myopic[1])["args"]);
    let ppo_json = &margs[margs.iter().position(|a| a == "--ppo-json").unwrap() + 1];
    assert_eq!(serde_json::from_str::<Value>(ppo_json).unwrap()["gamma"], 0.9);

    validate(&[out.join("level-0/cartpole-vfs-skill-balance-seed-1.yaml"), out.join("level-0/cartpole-vfs-skill-balance-myopic-seed-1.yaml"), out.join("level-0/cartpole-vfs-baseline-flat-ppo-seed-1.yaml")], 9);
    let _ = std::fs::remove_dir_all(&dir);
}

/// Checkpoint folders as a finished learner leaves them (`final_checkpoint` looks for meta.json).
fn fake_checkpoint(job_folder: &Path, run_id: &str, update: u64) -> PathBuf {
    let ck = job_folder.join("runs").join(run_id).join("checkpoints").join(format!("update-{update:08}"));
    std::fs::create_dir_all(&ck).unwrap();
    std::fs::write(ck.join("meta.json"), "{}").unwrap();
    ck
}

#[test]
fn a_selector_is_rendered_once_its_skills_have_checkpoints_and_a_learner_resumes() {
    let dir = test_dir("levels");
    let (spec, text) = three_actors(&dir);
    let jf = dir.join("job");
    fake_checkpoint(&jf, "skill/balance/seed-1", 7);
    fake_checkpoint(&jf, "skill/balance_myopic/seed-1", 9);
    let out = dir.join("manifests");
    let (code, stdout, stderr) = orchestrator(&["k8s", spec.to_str().unwrap(), "--out", "-", "--job-folder", jf.to_str().unwrap(), "--level", "1"]);
    assert_eq!(code, 0, "{stdout}\n{stderr}");
    assert!(!stderr.contains("waiting"), "{stderr}");
    let p = dir.join("level-1.yaml");
    std::fs::write(&p, &stdout).unwrap();
    let docs = documents(&p);
    // A DDQN selector is distributed: its learner's Service, the learner, its actors.
    assert_eq!(docs.iter().map(|d| d["kind"].as_str().unwrap()).collect::<Vec<_>>(), ["Service", "Job", "Job"], "{stdout}");
    let job = &docs[1];
    assert_eq!(job["metadata"]["name"], "cartpole-vfs-selector-vfs-ddqn-t25-seed-1-learner");
    assert_eq!(job["metadata"]["labels"]["devvfs.io/level"], "1");
    assert_eq!(job["metadata"]["annotations"]["devvfs.io/depends-on"], "skill/balance/seed-1,skill/balance_myopic/seed-1");
    let c = container(job);
    assert_eq!(c["command"], serde_json::json!(["/usr/local/bin/learner"]));
    assert_eq!(c["resources"]["requests"]["cpu"], "2");
    let cluster = "/data/out/jobs/cartpole-vfs/runs";
    let mut want = expected_main_args(&text, "selector/vfs/ddqn-t25/seed-1", |cx| {
        cx.skill_checkpoints.insert("skill/balance/seed-1".into(), format!("{cluster}/skill/balance/seed-1/checkpoints/update-00000007").into());
        cx.skill_checkpoints.insert("skill/balance_myopic/seed-1".into(), format!("{cluster}/skill/balance_myopic/seed-1/checkpoints/update-00000009").into());
    });
    assert!(want.contains(&format!("balance={cluster}/skill/balance/seed-1/checkpoints/update-00000007")), "{want:?}");
    assert!(want.windows(2).any(|w| w == ["--algo", "ddqn"]), "{want:?}");
    want.extend(["--token-file".into(), "/etc/devvfs/token/token".into(), "--no-shm".into()]);
    assert_eq!(strs(&c["args"]), want);
    // Only the learner reads the skills' checkpoints (it serves their files to the actors).
    let actors = container(&docs[2]);
    assert_eq!(actors["command"], serde_json::json!(["/usr/local/bin/actor"]));
    assert!(strs(&actors["args"]).iter().all(|a| !a.contains("checkpoints")), "{actors}");
    // An interrupted selector (a checkpoint of its own) resumes with its skills and options.
    fake_checkpoint(&jf, "selector/vfs/ddqn-t25/seed-1", 250);
    let (code, stdout, stderr) = orchestrator(&["k8s", spec.to_str().unwrap(), "--out", "-", "--job-folder", jf.to_str().unwrap(), "--level", "1"]);
    assert_eq!(code, 0, "{stdout}\n{stderr}");
    std::fs::write(&p, &stdout).unwrap();
    let args = strs(&container(&documents(&p)[1])["args"]);
    assert_eq!(args[0], "--resume", "{args:?}");
    assert!(!args.iter().any(|a| a == "--skill" || a == "--options-json"), "{args:?}");
    assert!(args.windows(2).any(|w| w == ["--eval-episodes", "5"]), "{args:?}");
    let _ = std::fs::remove_dir_all(jf.join("runs/selector"));
    let (_, stdout, _) = orchestrator(&["k8s", spec.to_str().unwrap(), "--out", "-", "--job-folder", jf.to_str().unwrap(), "--level", "1"]);
    std::fs::write(&p, &stdout).unwrap();

    // Level 0 again: the skill learners have checkpoints in the job folder, so they resume.
    let (code, _, stderr) = orchestrator(&["k8s", spec.to_str().unwrap(), "--out", out.to_str().unwrap(), "--job-folder", jf.to_str().unwrap(), "--level", "0"]);
    assert_eq!(code, 0, "{stderr}");
    let learner = &documents(&out.join("level-0/cartpole-vfs-skill-balance-seed-1.yaml"))[1];
    let args = strs(&container(learner)["args"]);
    assert_eq!(args[0], "--resume", "{args:?}");
    assert!(!args.contains(&"--env".to_string()), "{args:?}");
    let baseline = &documents(&out.join("level-0/cartpole-vfs-baseline-flat-ppo-seed-1.yaml"))[1];
    assert_ne!(strs(&container(baseline)["args"])[0], "--resume");

    validate(&[p, out.join("level-0/cartpole-vfs-skill-balance-seed-1.yaml")], 6);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn bad_flags_and_specs_off_the_job_volume_are_refused() {
    let dir = test_dir("bad");
    let spec = root().join("configs/cartpole-vfs.yaml");
    let out = dir.join("m");
    let o = out.to_str().unwrap();
    let missing = dir.join("no-such-job");
    for (args, want) in [
        (vec!["--memory", "lots"], "--memory \"lots\" is not a positive Kubernetes quantity"),
        (vec!["--actor-cpu", "0"], "--actor-cpu \"0\" is not a positive Kubernetes quantity"),
        (vec!["--namespace", "Dev_VFS"], "--namespace \"Dev_VFS\" is not a DNS label"),
        (vec!["--image", ""], "--image \"\" is not an image name"),
        (vec!["--job-folder", missing.to_str().unwrap()], "is not a folder"),
    ] {
        let mut a = vec!["k8s", spec.to_str().unwrap(), "--out", o];
        a.extend(args);
        let (code, _, stderr) = orchestrator(&a);
        assert_eq!(code, 2, "{a:?}: {stderr}");
        assert!(stderr.contains(want), "{a:?}: {stderr}");
    }
    let text = std::fs::read_to_string(&spec).unwrap().replace("output: out/jobs", "output: /elsewhere/jobs");
    let abs = dir.join("abs.yaml");
    std::fs::write(&abs, text).unwrap();
    let (code, _, stderr) = orchestrator(&["k8s", abs.to_str().unwrap(), "--out", o]);
    assert_eq!(code, 2, "{stderr}");
    assert!(stderr.contains("the job folder /elsewhere/jobs/cartpole-vfs is not on the job volume"), "{stderr}");
    let bad = dir.join("bad.yaml");
    std::fs::write(&bad, "name: x\nseeds: []\n").unwrap();
    let (code, _, stderr) = orchestrator(&["k8s", bad.to_str().unwrap(), "--out", o]);
    assert_eq!(code, 2, "{stderr}");
    assert!(stderr.contains("seeds"), "{stderr}");
    assert!(!out.exists() && !missing.exists(), "nothing is written for refused input");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn the_static_manifests_hang_together() {
    let k = root().join("deploy/k8s");
    let kust = documents(&k.join("kustomization.yaml")).remove(0);
    let resources = strs(&kust["resources"]);
    let mut files: Vec<String> = std::fs::read_dir(&k).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).filter(|f| f.ends_with(".yaml") && f != "kustomization.yaml").collect();
    files.sort();
    let mut listed = resources.clone();
    listed.sort();
    assert_eq!(listed, files, "kustomization.yaml lists every manifest");
    assert_eq!(kust["secretGenerator"][0]["name"], "devvfs-token");
    let all: Vec<Value> = resources.iter().flat_map(|f| documents(&k.join(f))).collect();
    let find = |kind: &str, name: &str| all.iter().find(|d| d["kind"] == kind && d["metadata"]["name"] == name).unwrap_or_else(|| panic!("no {kind} {name}"));
    find("Namespace", "devvfs");
    let sts = find("StatefulSet", "devvfs-learner");
    assert_eq!(sts["spec"]["serviceName"], "devvfs-learner");
    assert_eq!(sts["spec"]["volumeClaimTemplates"][0]["metadata"]["name"], "data");
    let lsvc = find("Service", "devvfs-learner");
    assert_eq!(lsvc["spec"]["clusterIP"], "None");
    let actors = find("Deployment", "devvfs-actor");
    let aargs = strs(&container(actors)["args"]);
    assert!(aargs.windows(2).any(|w| w == ["--learner", "http://devvfs-learner.devvfs.svc.cluster.local:50051"]), "{aargs:?}");
    let orch = find("Deployment", "devvfs-orchestrator");
    let oargs = strs(&container(orch)["args"]);
    assert_eq!(oargs[..3], ["serve", "--listen", "0.0.0.0:50061"]);
    assert_eq!(find("Service", "devvfs-orchestrator")["spec"]["ports"][0]["port"], 50061);
    // Every pod that serves or calls gRPC off loopback has the token file it names.
    for pod in [sts, actors, orch] {
        let args = strs(&container(pod)["args"]);
        let file = &args[args.iter().position(|a| a == "--token-file").expect("--token-file") + 1];
        let spec = &pod["spec"]["template"]["spec"];
        let vol = spec["volumes"].as_array().unwrap().iter().find(|v| v["secret"]["secretName"] == "devvfs-token").expect("the token Secret");
        let mount = spec["containers"][0]["volumeMounts"].as_array().unwrap().iter().find(|m| m["name"] == vol["name"]).unwrap();
        assert_eq!(*file, format!("{}/token", mount["mountPath"].as_str().unwrap()));
        assert!(container(pod)["resources"]["requests"]["cpu"].is_string() && container(pod)["resources"]["limits"]["memory"].is_string());
    }
    validate(&resources.iter().map(|f| k.join(f)).collect::<Vec<_>>(), all.len());
}

/// `.venv/bin/kubernetes-validate --strict` on `files`: each of their `objects` resources must
/// pass. Without .venv (scripts/setup.sh not run) it says so and checks nothing; with .venv the
/// validator must be there (setup.sh installs it).
fn validate(files: &[PathBuf], objects: usize) {
    let venv = root().join(".venv");
    if !venv.join("bin/python").exists() {
        eprintln!("NOTE: no .venv (run scripts/setup.sh): the manifests were not validated against the Kubernetes schemas");
        return;
    }
    let kv = venv.join("bin/kubernetes-validate");
    assert!(kv.exists(), "{} is missing: scripts/setup.sh installs it (scripts/requirements-deploy.txt)", kv.display());
    // The validator rejects what is wrong (it is not a no-op).
    let bad = std::env::temp_dir().join(format!("devvfs-k8s-bad-{}.yaml", std::process::id()));
    std::fs::write(&bad, "apiVersion: batch/v1\nkind: Job\nmetadata: {name: x}\nspec:\n  parallelism: \"three\"\n  template:\n    spec:\n      restartPolicy: Never\n      containers: [{name: x, image: x}]\n").unwrap();
    let (code, out, err) = run(&kv, &["--strict", bad.to_str().unwrap()]);
    let _ = std::fs::remove_file(&bad);
    assert_ne!(code, 0, "kubernetes-validate passed a Job with parallelism \"three\": {out}{err}");
    let mut args = vec!["--strict".to_string()];
    args.extend(files.iter().map(|f| f.display().to_string()));
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    let (code, out, err) = run(&kv, &args);
    assert_eq!(code, 0, "kubernetes-validate failed:\n{out}{err}");
    let passed = format!("{out}{err}").lines().filter(|l| l.contains(" passed for resource ")).count();
    assert_eq!(passed, objects, "every object validated:\n{out}{err}");
}
