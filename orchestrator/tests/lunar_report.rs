//! A tiny LunarLander programme (configs/lunarlander-devvfs.yaml's shape at small budgets, one
//! seed: the three skills on their own hard tasks, a DDQN selector over them on the selector
//! task, one baseline) through `orchestrator submit` and `orchestrator report`: every run is
//! evaluated on `eval_episodes` recorded episodes with distinct seeds, the report holds Tables
//! 5.1-5.3 with the thesis's numbers beside ours, and its figures are pictures (decoded: drawn,
//! with the skills' and outcomes' colours). Then the report of a job cut short says what is
//! missing. Learning is not asserted (the budgets are far too small).

mod common;

use std::path::Path;

use common::*;
use devvfs_e2e::Picture;

const SPEC: &str = "name: tiny-lunar
output: OUTPUT
seeds: [1]
eval_episodes: 3
launcher: {kind: local, max_cores: 2}
tasks:
  takeoff: {env: LunarLanderHard-Takeoff-v0}
  center: {env: LunarLanderHard-Center-v0}
  land: {env: LunarLanderHard-Land-v0}
  selector: {env: LunarLanderHard-Selector-v0}
  distance: {env: LunarLanderHard-Distance-v0}
skills:
  takeoff: {task: takeoff, preset: C.1, steps: 8192, reference: {table: \"5.1\", row: Takeoff, steps: 800000, value: 1.0}}
  center: {task: center, preset: C.1, steps: 8192, reference: {table: \"5.1\", row: Center, steps: 800000, value: 1.0}}
  land: {task: land, preset: C.1, steps: 4096, reference: {table: \"5.1\", row: Land, steps: 400000, value: 1.0}}
selectors:
  ddqn_t75:
    task: selector
    skills: [takeoff, center, land]
    algorithm: ddqn
    t_option: 75
    steps: 100
    reference:
      - {table: \"5.2\", row: DDQN T=75, steps: 250000, value: 1.0}
      - {table: \"5.3\", row: VFS + DDQN Selector, steps: 2300000, value: 1.0, total_steps: true}
baselines:
  distance:
    kind: ppo
    task: distance
    preset: C.4
    steps: 8192
    reference: {table: \"5.3\", row: Flat PPO + Distance Reward, steps: 3000000, value: 0.72, sd: 0.3}
";

/// A figure that shows something: decodes, more than 2% drawn, many colours.
fn assert_figure(path: &Path) -> Picture {
    let p = Picture::read_png(path);
    assert!(p.size().0 >= 300 && p.size().1 >= 200, "{}: {p:?}", path.display());
    assert!(p.colours() >= 8 && p.drawn() > 0.02, "{}: {p:?}", path.display());
    p
}

#[test]
fn a_tiny_lunarlander_programme_reports_the_thesis_tables_and_figures() {
    let t0 = std::time::Instant::now();
    let dir = test_dir("orch-lunar-report");
    let out = dir.join("jobs");
    let s = spec(&dir, "tiny-lunar", SPEC, &out);
    let mut orch = Proc::spawn("orchestrator", "submit", &["submit", s.to_str().unwrap(), "--foreground"], &dir);
    let st = orch.wait_exit(120 * S).expect("the programme finishes");
    assert!(st.success(), "submit: {st:?}\n{}", logs(&dir, "submit"));
    let job = out.join("tiny-lunar");
    let status = read_json(&job.join("status.json")).unwrap();
    let runs = status["runs"].as_array().unwrap();
    let ids: Vec<&str> = runs.iter().map(|r| r["id"].as_str().unwrap()).collect();
    assert_eq!(ids, ["skill/takeoff/seed-1", "skill/center/seed-1", "skill/land/seed-1", "selector/ddqn_t75/ddqn-t75/seed-1", "baseline/distance/seed-1"]);
    // Each run: three recorded evaluation episodes, seeds 1000001 + 1000 k, judged by the
    // tasks' `success` info (a success rate of 3 episodes).
    for id in &ids {
        let done = read_json(&job.join("runs").join(id).join("done.json")).unwrap();
        let recs: Vec<&str> = done["recordings"].as_array().unwrap().iter().map(|r| r.as_str().unwrap()).collect();
        assert_eq!(recs.len(), 3, "{id}: {done}");
        for (k, rec) in recs.iter().enumerate() {
            assert!(rec.ends_with(&format!("{id}/recordings/eval-seed-{}.mcap", 1_000_001 + 1000 * k)), "{id}: {rec}");
            let back = devvfs_telemetry::record::read_recording(Path::new(rec)).unwrap();
            assert!(back.steps.last().is_some_and(|s| s.info.contains_key("success")), "{id}: the task's info is recorded");
            if id.starts_with("selector/") {
                assert!(back.steps.iter().all(|s| s.skill.is_some() && s.vfs.len() == 3), "{id}: skill and Z(s) per task step");
            }
        }
        assert_eq!(done["success_episodes"].as_u64(), Some(3), "{id}: {done}");
        assert!(done["success_rate"].as_f64().is_some(), "{id}: {done}");
    }
    // The report.
    let mut report = Proc::spawn("orchestrator", "report", &["report", job.to_str().unwrap()], &dir);
    let st = report.wait_exit(60 * S).expect("the report is written");
    assert!(st.success(), "report: {st:?}\n{}", logs(&dir, "report"));
    let md = std::fs::read_to_string(job.join("report/REPORT.md")).unwrap();
    for want in [
        "### Table 5.1: LunarLander skills",
        "| Takeoff | `skill/takeoff` | 1/1 |",
        "| Land | `skill/land` | 1/1 |",
        "### Table 5.2: LunarLander selectors",
        "| DDQN T=75 | `selector/ddqn_t75/ddqn-t75` | 1/1 |",
        "### Table 5.3",
        "| VFS + DDQN Selector |",
        "| Flat PPO + Distance Reward | `baseline/distance` | 1/1 |",
        "0.72 ± 0.30",
        "(n=3)",
        "![Figure 5.2 (ours): skill filmstrips](figure-5.2.png)",
    ] {
        assert!(md.contains(want), "REPORT.md lacks {want:?}:\n{md}");
    }
    assert!(!md.contains("Not finished yet"), "{md}");
    // Table 5.3's VFS row counts the skills' steps too: more than the selector's own.
    let steps_of = |row: &str| md.lines().find(|l| l.starts_with(row)).and_then(|l| l.split('|').nth(4)).map(|c| c.trim().to_string()).unwrap();
    assert_ne!(steps_of("| VFS + DDQN Selector |"), steps_of("| DDQN T=75 |"), "{md}");
    let (blue, green, red) = ([31, 119, 180], [44, 160, 44], [214, 39, 40]);
    for n in ["5.2", "5.3", "5.4", "5.5"] {
        let p = assert_figure(&job.join(format!("report/figure-{n}.png")));
        match n {
            "5.3" | "5.4" => assert!(p.count(blue) > 50 && p.count(green) + p.count(red) > 0, "figure {n}: the skills' colours: {p:?}"),
            "5.5" => assert!(p.count(green) + p.count(red) + p.count([255, 127, 14]) > 50, "figure 5.5: the outcomes' colours: {p:?}"),
            _ => {}
        }
    }
    // A job cut short: without the selector's and the baseline's results the report says so.
    for id in ["selector/ddqn_t75/ddqn-t75/seed-1", "baseline/distance/seed-1"] {
        std::fs::remove_file(job.join("runs").join(id).join("done.json")).unwrap();
    }
    let partial = dir.join("partial");
    let mut report = Proc::spawn("orchestrator", "report-partial", &["report", job.to_str().unwrap(), "--out", partial.to_str().unwrap()], &dir);
    assert!(report.wait_exit(60 * S).expect("the partial report is written").success(), "{}", logs(&dir, "report-partial"));
    let md = std::fs::read_to_string(partial.join("REPORT.md")).unwrap();
    assert!(md.contains("Not finished yet (2): `selector/ddqn_t75/ddqn-t75/seed-1`, `baseline/distance/seed-1`"), "{md}");
    assert!(md.contains("| DDQN T=75 | `selector/ddqn_t75/ddqn-t75` | 0/1 |"), "{md}");
    assert!(md.contains("`selector/ddqn_t75/ddqn-t75/seed-1` has no evaluation yet"), "{md}");
    assert_figure(&partial.join("figure-5.2.png"));
    eprintln!("tiny LunarLander programme and its reports: {:.1}s", t0.elapsed().as_secs_f64());
    let _ = std::fs::remove_dir_all(&dir);
}
