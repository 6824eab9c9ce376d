//! The orchestrator over the real binaries: `serve` reports a running job over gRPC and
//! `cancel` ends its processes; a kill -9 of a foreground `submit` loses no finished run and
//! the next `submit` resumes the interrupted one from its checkpoint. Every wait is bounded;
//! processes die with the test (Proc) and with the orchestrator (PR_SET_PDEATHSIG).

mod common;

use common::*;
use devvfs_proto::v1 as pb;
use devvfs_proto::v1::orchestrator_client::OrchestratorClient;

#[test]
fn serve_reports_status_and_cancel_ends_the_processes() {
    let dir = test_dir("orch-cancel");
    let out = dir.join("jobs");
    let spec = spec(&dir, "long", &cartpole_job("long", 3, 2, &[("endless", 50_000_000, ONE_ACTOR)]), &out);
    let addr_file = dir.join("serve.addr");
    let serve = Proc::spawn("orchestrator", "serve", &["serve", "--listen", "127.0.0.1:0", "--addr-file", addr_file.to_str().unwrap()], &dir);
    let url = server_url(&addr_file, "http");
    let mut submit = Proc::spawn("orchestrator", "submit", &["submit", spec.to_str().unwrap(), "--server", &url, "--detach"], &dir);
    let st = submit.wait_exit(30 * S).expect("submit --detach returns");
    assert!(st.success(), "submit: {st:?}\n{}", logs(&dir, "submit"));

    let rt = tokio::runtime::Builder::new_current_thread().enable_all().build().unwrap();
    let mut client = rt.block_on(OrchestratorClient::connect(url.clone())).unwrap();
    let job = wait_until(60 * S, "the run to report steps over gRPC", || {
        let j = rt.block_on(client.get_job(pb::GetJobRequest { name: "long".into() })).ok()?.into_inner();
        j.runs.first().filter(|r| r.state == pb::RunStateKind::RunStateRunning as i32 && r.steps >= 1024 && r.has_mean_return).map(|_| j.clone())
    });
    assert_eq!(job.state, pb::JobStateKind::JobStateRunning as i32);
    assert_eq!(job.runs[0].id, "skill/endless/seed-3");
    assert_eq!(job.runs[0].budget_steps, 50_000_000);
    let listed = rt.block_on(client.list_jobs(pb::ListJobsRequest {})).unwrap().into_inner().jobs;
    assert_eq!(listed.iter().map(|j| j.name.as_str()).collect::<Vec<_>>(), ["long"]);
    // WatchJob streams the status.
    let mut stream = rt.block_on(client.watch_job(pb::WatchJobRequest { name: "long".into() })).unwrap().into_inner();
    let first = rt.block_on(async { tokio::time::timeout(10 * S, stream.message()).await }).expect("a watch message in time").unwrap().expect("a status");
    assert_eq!(first.name, "long");
    let missing = rt.block_on(client.get_job(pb::GetJobRequest { name: "nope".into() })).unwrap_err();
    assert_eq!(missing.code(), tonic::Code::NotFound);

    let job_dir = out.join("long");
    let needle = job_dir.display().to_string();
    let pids = wait_until(20 * S, "a learner and an actor under serve", || Some(children(serve.pid())).filter(|c| c.len() >= 2));
    assert!(!procs_mentioning(&needle).is_empty(), "the learner writes into the job folder");
    let mut cancel = Proc::spawn("orchestrator", "cancel", &["cancel", "long", "--server", &url], &dir);
    assert!(cancel.wait_exit(30 * S).expect("cancel returns").success(), "{}", logs(&dir, "cancel"));
    let job = wait_until(60 * S, "the job to be cancelled", || {
        let j = rt.block_on(client.get_job(pb::GetJobRequest { name: "long".into() })).ok()?.into_inner();
        (j.state == pb::JobStateKind::JobStateCancelled as i32).then_some(j)
    });
    assert_eq!(job.runs[0].state, pb::RunStateKind::RunStateCancelled as i32);
    wait_until(20 * S, "the job's processes to end", || (procs_mentioning(&needle).is_empty() && !pids.iter().any(|&p| alive(p))).then_some(()));
    let run_dir = job_dir.join("runs/skill/endless/seed-3");
    assert_eq!(read_json(&run_dir.join("state.json")).unwrap()["state"], "cancelled");
    assert!(!run_dir.join("done.json").exists());
    // The learner checkpointed on SIGTERM.
    assert!(run_dir.join("checkpoints").read_dir().unwrap().count() >= 1);
    let _ = std::fs::remove_dir_all(&dir);
}

fn updates(progress: &std::path::Path) -> Vec<u64> {
    std::fs::read_to_string(progress).unwrap_or_default().lines().filter_map(|l| serde_json::from_str::<serde_json::Value>(l).ok()?["update"].as_u64()).collect()
}

#[test]
fn kill_9_loses_no_finished_run_and_submit_resumes_the_interrupted_one() {
    let dir = test_dir("orch-resume");
    let out = dir.join("jobs");
    let spec = spec(&dir, "two", &cartpole_job("two", 2, 1, &[("short", 2560, ONE_ACTOR), ("long", 51200, ONE_ACTOR)]), &out);
    let job_dir = out.join("two");
    let (short, long) = (job_dir.join("runs/skill/short/seed-2"), job_dir.join("runs/skill/long/seed-2"));
    let s = spec.to_str().unwrap();
    let mut orch = Proc::spawn("orchestrator", "submit-1", &["submit", s, "--foreground"], &dir);
    // max_cores 1: `short` runs first, then `long`, which checkpoints every 5 updates.
    wait_until(90 * S, "short done and long past its first checkpoint", || {
        (short.join("done.json").exists() && long.join("checkpoints/update-00000005/meta.json").exists()).then_some(())
    });
    let short_done = std::fs::read(short.join("done.json")).unwrap();
    let kids = children(orch.pid());
    assert!(kids.len() >= 2, "learner and actor of `long` run: {kids:?}");
    orch.kill();
    let needle = job_dir.display().to_string();
    wait_until(20 * S, "the learner and actors to die with the orchestrator", || (procs_mentioning(&needle).is_empty() && !kids.iter().any(|&p| alive(p))).then_some(()));
    let newest = std::fs::read_dir(long.join("checkpoints"))
        .unwrap()
        .flatten()
        .filter_map(|e| e.file_name().to_str()?.strip_prefix("update-")?.parse::<u64>().ok())
        .max()
        .unwrap();
    assert!(!long.join("done.json").exists(), "long was interrupted");

    let mut orch = Proc::spawn("orchestrator", "submit-2", &["submit", s, "--foreground"], &dir);
    let st = orch.wait_exit(120 * S).expect("the resumed job finishes");
    assert!(st.success(), "resumed submit: {st:?}\n{}", logs(&dir, "submit-2"));
    let status = read_json(&job_dir.join("status.json")).unwrap();
    let state = |id: &str| status["runs"].as_array().unwrap().iter().find(|r| r["id"] == id).unwrap()["state"].clone();
    assert_eq!(state("skill/short/seed-2"), "skipped");
    assert_eq!(state("skill/long/seed-2"), "done");
    assert_eq!(std::fs::read(short.join("done.json")).unwrap(), short_done, "the finished run was not touched");
    // The resumed learner continued from its newest checkpoint (it drops the progress lines of
    // updates lost since then): one line per update, 1..=200.
    let u = updates(&long.join("progress.jsonl"));
    assert_eq!(u, (1..=200).collect::<Vec<u64>>());
    let err = std::fs::read_to_string(long.join("logs/learner.err")).unwrap();
    let resumed = err.lines().find(|l| l.contains("resuming")).expect("the learner resumed");
    assert!(resumed.contains(&format!("update-{newest:08}")) && resumed.contains(&format!("update={newest}")), "{resumed}");
    let done = read_json(&long.join("done.json")).unwrap();
    assert_eq!(done["steps"], 51200);
    // Metrics rows are not repeated across the restart.
    let (_, rows) = devvfs_telemetry::metrics::read_csv(&long.join("metrics/metrics.csv")).unwrap();
    let steps: Vec<u64> = rows.iter().map(|r| r[0].unwrap() as u64).collect();
    assert!(steps.windows(2).all(|w| w[1] > w[0]) && *steps.last().unwrap() == 51200, "{steps:?}");
    let _ = std::fs::remove_dir_all(&dir);
}
