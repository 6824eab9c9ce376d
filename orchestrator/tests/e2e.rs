//! The README's curriculum, configs/cartpole-vfs.yaml (two CartPole skills, a DDQN selector over
//! their values, a flat PPO baseline), through `orchestrator submit` and the real binaries:
//! every run finishes and leaves checkpoints, metrics.csv, a TensorBoard events file, five
//! evaluation recordings (the selector's with its skill and Z(s) per task step) that replay,
//! and a CartPole success rate (the episodes reached the 500-step limit); submitting again
//! skips everything and keeps the success rates.

mod common;

use std::path::Path;

use common::*;
use devvfs_e2e::Picture;
use devvfs_telemetry::plot::COLORS;
use devvfs_telemetry::replay::{filmstrip_size, ReplayOptions};

/// A line plot of devvfs_telemetry::plot: 800x450, white at the corner, grid, axes, labels and
/// the first series' colour on it.
fn assert_plot(path: &Path) -> Picture {
    let p = devvfs_e2e::assert_png(path, (800, 450), 4, &[((0, 0), [255; 3])]);
    assert!(p.count(COLORS[0]) > 0, "{}: {p:?}", path.display());
    p
}

/// The filmstrip `orchestrator replay` draws of a CartPole episode of `steps` steps (frames
/// of 600x400, four to a row): the first frame's time label (dark on white), white sky and
/// the black track along row 299; black cart, brown pole, blue axle.
fn assert_cartpole_filmstrip(path: &Path, steps: usize) {
    let o = ReplayOptions::default();
    let size = filmstrip_size(o.filmstrip_frames.clamp(1, steps + 1), o.per_row, 600, 400);
    devvfs_e2e::assert_png(path, size, 4, &[((3, 3), [255; 3]), ((6, 6), [20; 3]), ((599, 0), [255; 3]), ((0, 299), [0; 3]), ((599, 299), [0; 3])]);
}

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
        assert!(!rows.is_empty(), "{id}: {cols:?}");
        let events: Vec<_> = std::fs::read_dir(d.join("metrics")).unwrap().flatten().filter(|e| e.file_name().to_string_lossy().starts_with("events.out.tfevents.")).collect();
        assert_eq!(events.len(), 1, "{id}");
        let ev = devvfs_telemetry::metrics::read_events(&events[0].path()).unwrap();
        assert!(ev.len() > rows.len(), "{id}: the events file holds the rows (and its version record)");
        // The trainer's own metrics, under CleanRL's names, in both files (docs/spec.md): PPO's
        // losses for the PPO runs (distributed learner), DDQN's for the selector.
        let tags: std::collections::HashSet<&str> = ev.iter().flat_map(|e| e.values.iter().map(|(t, _)| t.as_str())).collect();
        let algo: &[&str] = if id.starts_with("selector/") {
            &["charts/epsilon", "charts/task_steps", "losses/td_loss", "losses/q_values", "losses/grad_norm"]
        } else {
            &["losses/approx_kl", "losses/old_approx_kl", "losses/clipfrac", "losses/explained_variance", "losses/policy_loss", "losses/value_loss", "losses/entropy", "charts/learning_rate"]
        };
        for name in algo.iter().chain(&["charts/SPS", "charts/updates_per_s", "charts/episodic_return", "charts/updates"]) {
            assert!(cols.iter().any(|c| c == name), "{id}: {name} not in metrics.csv {cols:?}");
            assert!(tags.contains(name), "{id}: {name} not in the events file {tags:?}");
        }
        let rec = done["recording"].as_str().unwrap_or_else(|| panic!("{id}: no recording"));
        assert!(rec.contains(&format!("{id}/recordings/eval-seed-1000001.mcap")), "{id}: {rec}");
        // The job's 5 evaluation episodes (the default), one recording each, seeds 1000 apart.
        let recs: Vec<&str> = done["recordings"].as_array().unwrap().iter().map(|r| r.as_str().unwrap()).collect();
        assert_eq!(recs.len(), 5, "{id}: {done}");
        assert_eq!(recs[0], rec, "{id}");
        for (k, r) in recs.iter().enumerate() {
            assert!(r.ends_with(&format!("{id}/recordings/eval-seed-{}.mcap", 1_000_001 + 1000 * k)), "{id}: {r}");
        }
        // Success on CartPole-v1: the episode reached the time limit. PPO runs count their
        // recorded episodes; the selector its greedy evaluation episodes (summary.json), which
        // are its recordings too.
        let ends: Vec<bool> = if id.starts_with("selector/") {
            let summary = read_json(&d.join("summary.json")).unwrap();
            summary["eval_episodes"].as_array().unwrap().iter().map(|e| e["truncated"] == true && e["terminated"] == false).collect()
        } else {
            recs.iter().map(|r| devvfs_telemetry::record::read_recording(std::path::Path::new(r)).unwrap().summary).map(|s| s.truncated && !s.terminated).collect()
        };
        let want = ends.iter().filter(|&&x| x).count() as f64 / ends.len() as f64;
        assert_eq!(r["success_rate"].as_f64(), Some(want), "{id}: {r}");
        assert_eq!(done["success_episodes"].as_u64(), Some(ends.len() as u64), "{id}: {done}");
    }
    // The job's learning curves: one line per run (the skills and the baseline; the selector).
    assert!(assert_plot(&job.join("curves.png")).count(COLORS[2]) > 0, "three runs' curves");
    assert_plot(&job.join("selector-curves.png"));
    // The skills learnt something (random play averages about 22 on CartPole-v1).
    assert!(runs[0]["mean_return"].as_f64().unwrap() > 60.0, "{}", runs[0]);
    let summary = read_json(&job.join("runs/selector/vfs/ddqn-t25/seed-1/summary.json")).unwrap();
    assert_eq!(summary["skills"].as_array().unwrap().len(), 2);
    // The selector's recording is its first greedy evaluation episode, per task step, with the
    // active skill (the one it chose at each decision) and Z(s) of both skills.
    let sel_rec = job.join("runs/selector/vfs/ddqn-t25/seed-1/recordings/eval-seed-1000001.mcap");
    let back = devvfs_telemetry::record::read_recording(&sel_rec).unwrap();
    let first = &summary["eval_episodes"][0];
    assert_eq!(back.meta.kind, "selector");
    assert_eq!(back.meta.skills, ["balance", "balance_myopic"]);
    assert_eq!(back.meta.t_option, Some(25));
    assert_eq!(back.meta.reset_seed, Some(1_000_001));
    let taus: Vec<u64> = first["taus"].as_array().unwrap().iter().map(|t| t.as_u64().unwrap()).collect();
    let chosen: Vec<u64> = first["skills"].as_array().unwrap().iter().map(|t| t.as_u64().unwrap()).collect();
    assert_eq!(back.steps.len() as u64, taus.iter().sum::<u64>());
    let mut t = 0;
    for (k, tau) in chosen.iter().zip(&taus) {
        for s in &back.steps[t..t + *tau as usize] {
            assert_eq!(s.skill, Some(*k as u32), "step {}", s.t);
            assert!(s.vfs.len() == 2 && s.vfs.iter().all(|z| z.is_finite()), "step {}: {:?}", s.t, s.vfs);
        }
        t += *tau as usize;
    }
    assert!((back.summary.episode_return - first["task_return"].as_f64().unwrap()).abs() < 1e-9);
    eprintln!("cartpole-vfs: {:.1}s; selector greedy return {}", t0.elapsed().as_secs_f64(), summary["eval_mean"]);
    // The recording replays through `orchestrator replay`: same trajectory, a filmstrip, plots.
    let rec = read_json(&job.join("runs/skill/balance/seed-1/done.json")).unwrap()["recording"].as_str().unwrap().to_string();
    let replay_dir = dir.join("replay");
    let mut replay = Proc::spawn("orchestrator", "replay", &["replay", &rec, "--out", replay_dir.to_str().unwrap(), "--no-video"], &dir);
    let st = replay.wait_exit(60 * S).expect("the replay finishes");
    assert!(st.success(), "replay: {st:?}\n{}", logs(&dir, "replay"));
    assert!(std::fs::read_to_string(dir.join("replay.err")).unwrap().contains("matches the recording"), "{}", logs(&dir, "replay"));
    assert_cartpole_filmstrip(&replay_dir.join("filmstrip.png"), devvfs_telemetry::record::read_recording(Path::new(&rec)).unwrap().steps.len());
    for png in ["reward.png", "return.png"] {
        assert_plot(&replay_dir.join(png));
    }
    // The selector's recording replays too, with its Z(s) and skill plots.
    let sel_replay = dir.join("replay-selector");
    let mut replay = Proc::spawn("orchestrator", "replay-selector", &["replay", sel_rec.to_str().unwrap(), "--out", sel_replay.to_str().unwrap(), "--no-video"], &dir);
    let st = replay.wait_exit(60 * S).expect("the selector replay finishes");
    assert!(st.success(), "replay: {st:?}\n{}", logs(&dir, "replay-selector"));
    assert!(std::fs::read_to_string(dir.join("replay-selector.err")).unwrap().contains("matches the recording"), "{}", logs(&dir, "replay-selector"));
    assert_cartpole_filmstrip(&sel_replay.join("filmstrip.png"), back.steps.len());
    for png in ["vfs.png", "skill.png"] {
        assert_plot(&sel_replay.join(png));
    }
    // Submitting again skips every finished run.
    let mut again = Proc::spawn("orchestrator", "submit-again", &["submit", s, "--foreground"], &dir);
    assert!(again.wait_exit(60 * S).expect("the second submit returns").success());
    let status = read_json(&job.join("status.json")).unwrap();
    assert!(status["runs"].as_array().unwrap().iter().all(|r| r["state"] == "skipped"), "{status}");
    assert!(status["runs"].as_array().unwrap().iter().zip(runs).all(|(a, b)| a["success_rate"] == b["success_rate"]), "{status}");
    let _ = std::fs::remove_dir_all(&dir);
}
