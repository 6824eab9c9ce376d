//! The README's curriculum, configs/cartpole-vfs.yaml (two CartPole skills, a DDQN selector over
//! their values, a flat PPO baseline), through `orchestrator submit` and the real binaries:
//! every run finishes and leaves checkpoints, metrics.csv, a TensorBoard events file, and (PPO
//! runs) an evaluation recording; submitting again skips everything.

mod common;

use common::*;

#[test]
fn cartpole_vfs_curriculum_end_to_end() {
    let t0 = std::time::Instant::now();
    let dir = test_dir("orch-e2e");
    let text = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../configs/cartpole-vfs.yaml")).unwrap();
    let out = dir.join("jobs");
    let text: String = text.lines().map(|l| if l.starts_with("output:") { format!("output: {}", out.display()) } else { l.to_string() }).collect::<Vec<_>>().join("\n");
    let spec = dir.join("cartpole-vfs.yaml");
    std::fs::write(&spec, text).unwrap();
    let s = spec.to_str().unwrap();
    let mut orch = Proc::spawn("orchestrator", "submit", &["submit", s, "--foreground"], &dir);
    let st = orch.wait_exit(300 * S).expect("the curriculum finishes");
    assert!(st.success(), "submit: {st:?}\n{}", logs(&dir, "submit"));
    let job = out.join("cartpole-vfs");
    let status = read_json(&job.join("status.json")).unwrap();
    assert_eq!(status["state"], "done");
    let runs = status["runs"].as_array().unwrap();
    let ids: Vec<&str> = runs.iter().map(|r| r["id"].as_str().unwrap()).collect();
    assert_eq!(ids, ["skill/balance/seed-1", "skill/balance_myopic/seed-1", "selector/vfs/ddqn-t25/seed-1", "baseline/flat_ppo/seed-1"]);
    for r in runs {
        let id = r["id"].as_str().unwrap();
        let d = job.join("runs").join(id);
        assert_eq!(r["state"], "done", "{id}: {r}");
        // Whole rounds: the learner may pass its budget by less than one round.
        assert!(r["steps"].as_u64().unwrap() >= r["budget_steps"].as_u64().unwrap(), "{id}: {r}");
        let done = read_json(&d.join("done.json")).unwrap();
        assert!(std::path::Path::new(done["checkpoint"].as_str().unwrap()).join("model.safetensors").exists(), "{id}");
        let (cols, rows) = devvfs_telemetry::metrics::read_csv(&d.join("metrics/metrics.csv")).unwrap();
        assert!(cols.iter().any(|c| c == "mean_return") && !rows.is_empty(), "{id}: {cols:?}");
        let events: Vec<_> = std::fs::read_dir(d.join("metrics")).unwrap().flatten().filter(|e| e.file_name().to_string_lossy().starts_with("events.out.tfevents.")).collect();
        assert_eq!(events.len(), 1, "{id}");
        let ev = devvfs_telemetry::metrics::read_events(&events[0].path()).unwrap();
        assert!(ev.len() > rows.len(), "{id}: the events file holds the rows (and its version record)");
        if !id.starts_with("selector/") {
            let rec = done["recording"].as_str().unwrap_or_else(|| panic!("{id}: no recording"));
            assert!(std::fs::metadata(rec).unwrap().len() > 0, "{id}");
        }
    }
    // The skills learnt something (random play averages about 22 on CartPole-v1).
    assert!(runs[0]["mean_return"].as_f64().unwrap() > 60.0, "{}", runs[0]);
    let summary = read_json(&job.join("runs/selector/vfs/ddqn-t25/seed-1/summary.json")).unwrap();
    assert_eq!(summary["skills"].as_array().unwrap().len(), 2);
    eprintln!("cartpole-vfs: {:.1}s; selector greedy return {}", t0.elapsed().as_secs_f64(), summary["eval_mean"]);
    // The recording replays through `orchestrator replay`: same trajectory, a filmstrip, plots.
    let rec = read_json(&job.join("runs/skill/balance/seed-1/done.json")).unwrap()["recording"].as_str().unwrap().to_string();
    let replay_dir = dir.join("replay");
    let mut replay = Proc::spawn("orchestrator", "replay", &["replay", &rec, "--out", replay_dir.to_str().unwrap(), "--no-video"], &dir);
    let st = replay.wait_exit(60 * S).expect("the replay finishes");
    assert!(st.success(), "replay: {st:?}\n{}", logs(&dir, "replay"));
    assert!(std::fs::read_to_string(dir.join("replay.err")).unwrap().contains("matches the recording"), "{}", logs(&dir, "replay"));
    for png in ["filmstrip.png", "reward.png", "return.png"] {
        assert!(std::fs::metadata(replay_dir.join(png)).map(|m| m.len() > 1000).unwrap_or(false), "{png}");
    }
    // Submitting again skips every finished run.
    let mut again = Proc::spawn("orchestrator", "submit-again", &["submit", s, "--foreground"], &dir);
    assert!(again.wait_exit(60 * S).expect("the second submit returns").success());
    let status = read_json(&job.join("status.json")).unwrap();
    assert!(status["runs"].as_array().unwrap().iter().all(|r| r["state"] == "skipped"), "{status}");
    let _ = std::fs::remove_dir_all(&dir);
}
