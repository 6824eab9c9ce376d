//! A HIRO-PPO baseline (Table C.6) through `orchestrator submit` and the real
//! `devvfs-train-hiro` binary: the run finishes, leaves its checkpoint (both levels), metrics
//! and progress, its recorded evaluation episodes (the job's seeds, read back as HIRO
//! episodes), and the job's status counts its steps and success.

mod common;

use common::*;

const SPEC: &str = "name: hiro-baseline
output: OUTPUT
seeds: [2]
eval_episodes: 2
tasks:
  lander:
    env: LunarLanderContinuous-v3
baselines:
  hiro:
    kind: hiro
    task: lander
    steps: 4096
";

#[test]
fn a_hiro_baseline_trains_through_the_local_launcher() {
    let dir = test_dir("orch-hiro");
    let out = dir.join("jobs");
    let s = spec(&dir, "hiro", SPEC, &out);
    let mut orch = Proc::spawn("orchestrator", "submit", &["submit", s.to_str().unwrap(), "--foreground"], &dir);
    let st = orch.wait_exit(120 * S).expect("the HIRO job finishes");
    assert!(st.success(), "submit: {st:?}\n{}", logs(&dir, "submit"));
    let job = out.join("hiro-baseline");
    let status = read_json(&job.join("status.json")).unwrap();
    let run = &status["runs"][0];
    assert_eq!((run["id"].as_str(), run["state"].as_str()), (Some("baseline/hiro/seed-2"), Some("done")), "{status}");
    assert!(run["steps"].as_u64().unwrap() >= 4096, "{run}");
    let d = job.join("runs/baseline/hiro/seed-2");
    let done = read_json(&d.join("done.json")).unwrap();
    let ck = std::path::PathBuf::from(done["checkpoint"].as_str().unwrap());
    assert!(ck.join("model.safetensors").exists() && ck.join("meta.json").exists(), "{done}");
    let meta = std::fs::read_to_string(ck.join("meta.json")).unwrap();
    assert!(meta.contains("high") && meta.contains("low"), "both levels in the checkpoint");
    let (cols, rows) = devvfs_telemetry::metrics::read_csv(&d.join("metrics/metrics.csv")).unwrap();
    for name in ["charts/episodic_return", "charts/SPS", "low/losses/approx_kl", "high/losses/approx_kl"] {
        assert!(cols.iter().any(|c| c == name), "{name} not in {cols:?}");
    }
    assert!(rows.len() >= 2, "{cols:?} {} rows", rows.len());
    // Its evaluation: one recording per episode, on the seeds the PPO runs use, in done.json.
    let recordings = done["recordings"].as_array().unwrap_or_else(|| panic!("{done}"));
    assert_eq!(recordings.len(), 2, "{done}");
    assert_eq!(done["success_episodes"].as_u64(), Some(2), "{done}");
    let summary = read_json(&d.join("summary.json")).unwrap();
    for (k, path) in recordings.iter().enumerate() {
        let rec = devvfs_telemetry::read_recording(std::path::Path::new(path.as_str().unwrap())).unwrap();
        assert_eq!(rec.meta.kind, "hiro");
        assert_eq!(rec.meta.reset_seed, Some(devvfs_orchestrator::plan::eval_seed(2, k as u32)));
        assert!(!rec.steps.is_empty());
        let ret = summary["eval_episodes"][k]["task_return"].as_f64().unwrap();
        assert!((rec.summary.episode_return - ret).abs() < 1e-6, "recorded {} vs summary {ret}", rec.summary.episode_return);
    }
    let _ = std::fs::remove_dir_all(&dir);
}
