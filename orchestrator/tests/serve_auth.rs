//! `orchestrator serve` off loopback: refused without credentials; with `--token-file`, calls
//! without the token (or with another) are UNAUTHENTICATED, and `orchestrator status` works
//! with the token from `--token-file` or `DEVVFS_TOKEN` (services/transport/src/auth.rs).
//! A tiny CartPole job submitted through the token-guarded daemon then reports its success
//! rate over GetJob.

mod common;

use std::path::Path;

use common::*;
use devvfs_e2e::{bin, write_token};
use devvfs_proto::v1 as pb;
use devvfs_proto::v1::orchestrator_client::OrchestratorClient;

/// `orchestrator ARGS` under `env` with `vars` set and DEVVFS_TOKEN otherwise unset.
fn orchestrator_env(label: &str, vars: &[(&str, &str)], args: &[&str], dir: &Path) -> Proc {
    let exe = bin("orchestrator");
    let mut argv: Vec<String> = vec!["-u".into(), "DEVVFS_TOKEN".into()];
    argv.extend(vars.iter().map(|(k, v)| format!("{k}={v}")));
    argv.push(exe.display().to_string());
    argv.extend(args.iter().map(|s| s.to_string()));
    let argv: Vec<&str> = argv.iter().map(String::as_str).collect();
    Proc::spawn_cmd(Path::new("/usr/bin/env"), label, &argv, dir)
}

#[test]
fn serve_off_loopback_needs_a_token_and_checks_it() {
    let dir = test_dir("orch-auth");
    // No credentials on a non-loopback address: refused before binding.
    let mut open = orchestrator_env("open", &[], &["serve", "--listen", "0.0.0.0:0"], &dir);
    let st = open.wait_exit(20 * S).expect("serve without credentials exits");
    assert_eq!(st.code(), Some(2), "{}", logs(&dir, "open"));
    let err = std::fs::read_to_string(dir.join("open.err")).unwrap();
    assert!(err.contains("refusing to serve on 0.0.0.0:0 without credentials"), "{err}");

    // With a token file.
    let (token_file, token) = write_token(&dir);
    let tf = token_file.to_str().unwrap();
    let addr_file = dir.join("serve.addr");
    let _serve = orchestrator_env("serve", &[], &["serve", "--listen", "0.0.0.0:0", "--token-file", tf, "--addr-file", addr_file.to_str().unwrap()], &dir);
    // Bound on 0.0.0.0, called on 127.0.0.1.
    let url = server_url(&addr_file, "http");

    let rt = tokio::runtime::Builder::new_current_thread().enable_all().build().unwrap();
    let mut bare = rt.block_on(OrchestratorClient::connect(url.clone())).unwrap();
    let e = rt.block_on(bare.list_jobs(pb::ListJobsRequest {})).unwrap_err();
    assert_eq!(e.code(), tonic::Code::Unauthenticated, "{e:?}");
    let e = rt.block_on(bare.get_job(pb::GetJobRequest { name: "tiny".into() })).unwrap_err();
    assert_eq!(e.code(), tonic::Code::Unauthenticated, "{e:?}");
    let with = |t: String| {
        move |mut req: tonic::Request<()>| {
            req.metadata_mut().insert("authorization", format!("Bearer {t}").parse().unwrap());
            Ok(req)
        }
    };
    let ch = rt.block_on(tonic::transport::Endpoint::from_shared(url.clone()).unwrap().connect()).unwrap();
    let mut wrong = OrchestratorClient::with_interceptor(ch.clone(), with("0123456789abcdef0123456789abcdef".into()));
    assert_eq!(rt.block_on(wrong.list_jobs(pb::ListJobsRequest {})).unwrap_err().code(), tonic::Code::Unauthenticated);
    let mut client = OrchestratorClient::with_interceptor(ch, with(token.clone()));
    assert!(rt.block_on(client.list_jobs(pb::ListJobsRequest {})).unwrap().into_inner().jobs.is_empty());

    // The CLI: without a token it fails; with --token-file or DEVVFS_TOKEN it answers.
    let mut no = orchestrator_env("status-none", &[], &["status", "--server", &url], &dir);
    let st = no.wait_exit(20 * S).expect("status returns");
    assert_eq!(st.code(), Some(2), "{}", logs(&dir, "status-none"));
    assert!(logs(&dir, "status-none").to_lowercase().contains("token"), "{}", logs(&dir, "status-none"));
    let mut by_file = orchestrator_env("status-file", &[], &["status", "--server", &url, "--token-file", tf], &dir);
    assert!(by_file.wait_exit(20 * S).expect("status returns").success(), "{}", logs(&dir, "status-file"));
    assert!(std::fs::read_to_string(dir.join("status-file.out")).unwrap().contains("no jobs"));
    let mut by_env = orchestrator_env("status-env", &[("DEVVFS_TOKEN", &token)], &["status", "--server", &url], &dir);
    assert!(by_env.wait_exit(20 * S).expect("status returns").success(), "{}", logs(&dir, "status-env"));

    // A job through the guarded daemon reports its success rate (CartPole: the fraction of
    // its 5 recorded evaluation episodes that reached the 500-step limit) in GetJob and `status`.
    let out = dir.join("jobs");
    let spec = spec(&dir, "tiny", &cartpole_job("tiny", 2, 1, &[("balance", 2048, "preset: zoo")]), &out);
    let mut submit = orchestrator_env("submit", &[("DEVVFS_TOKEN", &token)], &["submit", spec.to_str().unwrap(), "--server", &url, "--detach"], &dir);
    assert!(submit.wait_exit(30 * S).expect("submit --detach returns").success(), "{}", logs(&dir, "submit"));
    let job = wait_until(120 * S, "the tiny job to finish", || {
        let j = rt.block_on(client.get_job(pb::GetJobRequest { name: "tiny".into() })).ok()?.into_inner();
        (j.state != pb::JobStateKind::JobStateRunning as i32).then_some(j)
    });
    assert_eq!(job.state, pb::JobStateKind::JobStateDone as i32, "{job:?}");
    let run = &job.runs[0];
    assert!(run.has_success_rate, "{run:?}");
    let done = read_json(&out.join("tiny/runs/skill/balance/seed-2/done.json")).unwrap();
    let ends: Vec<bool> = done["recordings"]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| devvfs_telemetry::record::read_recording(Path::new(r.as_str().unwrap())).unwrap().summary)
        .map(|s| s.truncated && !s.terminated)
        .collect();
    assert_eq!(ends.len(), 5, "{done}");
    assert_eq!(run.success_rate, ends.iter().filter(|&&r| r).count() as f64 / 5.0, "{run:?} vs {ends:?}");
    assert_eq!(done["success_rate"].as_f64(), Some(run.success_rate));
    assert_eq!(done["success_episodes"], 5);
    let mut shown = orchestrator_env("status-job", &[], &["status", "tiny", "--server", &url, "--token-file", tf], &dir);
    assert!(shown.wait_exit(20 * S).expect("status returns").success(), "{}", logs(&dir, "status-job"));
    let text = std::fs::read_to_string(dir.join("status-job.out")).unwrap();
    assert!(text.contains(&format!("success {:.0}%", 100.0 * run.success_rate)), "{text}");
    let _ = std::fs::remove_dir_all(&dir);
}
