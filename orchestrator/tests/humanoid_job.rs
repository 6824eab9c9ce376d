//! Two Humanoid postural skills through `orchestrator submit` and the real binaries: the second
//! runs after the first's hand-off calibration (`handoff_from`: devvfs-calibrate, its
//! `handoff.json` saved in the run folder and used as the training start noise), and
//! `orchestrator report` shows Table 7.2's joint error and velocity beside the thesis's; a DDQN
//! selector runs both (goal-conditioned) skills as options on the rise task, and the report shows
//! its target-height and forward-motion rates (Table 7.4) and a baseline's average torso height;
//! a `pretrained` skill takes the repository's trained checkpoint instead of training.

mod common;

use common::*;

// The crawl task never ends on a fall (min_torso_height 0), so an untrained skill still hands
// over at T_option and the calibration has states to measure.
const SPEC: &str = "name: humanoid-handoff
output: OUTPUT
seeds: [1]
eval_episodes: 1
launcher: {kind: local, max_cores: 1}
tasks:
  crawl_to_kneel: {env: Humanoid-CrawlToKneel-v0, config: {min_torso_height: 0}}
  kneel_to_lunge: {env: Humanoid-KneelToLunge-v0}
  stand_to_walk: {env: Humanoid-StandToWalk-v0}
  rise: {env: Humanoid-Rise-Selector-v0}
  rise_sparse: {env: Humanoid-Rise-Sparse-v0}
  rise_distance: {env: Humanoid-Rise-Distance-v0}
skills:
  stand_to_walk:
    task: stand_to_walk
    steps: 1024
  lunge_pretrained:
    task: kneel_to_lunge
    steps: 10000000
    after: [crawl_to_kneel]
    handoff_from: crawl_to_kneel
    pretrained: {1: RESULTS/humanoid/kneel_to_lunge_bridge_s1/checkpoints/update-00002097}
  crawl_to_kneel:
    task: crawl_to_kneel
    steps: 1024
    run: {normalize_obs: true, normalize_reward: true}
    reference:
      - {table: \"7.2\", row: Crawl to kneel, steps: 10000000, metric: joint_error, value: 0.43, sd: 0.09}
      - {table: \"7.2\", row: Crawl to kneel, steps: 10000000, metric: joint_velocity, value: 0.99, sd: 2.13}
  kneel_to_lunge:
    task: kneel_to_lunge
    steps: 1024
    after: [crawl_to_kneel]
    handoff_from: crawl_to_kneel
    reference: {table: \"7.2\", row: Kneel to lunge, steps: 10000000, metric: joint_error, value: 0.24, sd: 0.03}
selectors:
  vfs:
    task: rise
    skills: [crawl_to_kneel, kneel_to_lunge]
    algorithm: ddqn
    t_option: 150
    steps: 14
    reference:
      - {table: \"7.4\", row: DDQN, steps: 1250000, value: 0.933, sd: 0.094}
      - {table: \"7.4\", row: DDQN, steps: 1250000, metric: forward_motion, value: 0.86, sd: 0.02}
baselines:
  sparse:
    kind: ppo
    task: rise_sparse
    steps: 1024
    reference: {table: \"7.2.4\", row: Flat PPO + sparse reward, steps: 40000000, metric: torso_height, value: 0.2}
  hiro:
    kind: hiro
    task: rise_distance
    steps: 2048
";

#[test]
fn a_calibrated_hand_off_feeds_the_next_skill_and_the_report_shows_the_skill_metrics() {
    let dir = test_dir("orch-humanoid");
    let out = dir.join("jobs");
    let results = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../results");
    let s = spec(&dir, "humanoid", &SPEC.replace("RESULTS", &results.display().to_string()), &out);
    let mut orch = Proc::spawn("orchestrator", "submit", &["submit", s.to_str().unwrap(), "--foreground"], &dir);
    let st = orch.wait_exit(300 * S).expect("the Humanoid job finishes");
    assert!(st.success(), "submit: {st:?}\n{}", logs(&dir, "submit"));
    let job = out.join("humanoid-handoff");
    let status = read_json(&job.join("status.json")).unwrap();
    assert!(status["runs"].as_array().unwrap().iter().all(|r| r["state"] == "done"), "{status}");
    let next = job.join("runs/skill/kneel_to_lunge/seed-1");
    let handoff = read_json(&next.join("handoff.json")).unwrap();
    let ranges = handoff["ranges"].as_object().unwrap();
    assert_eq!(ranges.len(), 10 + 2 * 11, "height, orientation, root velocities, 11 hinges and their velocities: {handoff}");
    for (name, r) in ranges {
        let (lo, hi) = (r[0].as_f64().unwrap(), r[1].as_f64().unwrap());
        assert!(lo <= 0.0 && 0.0 <= hi, "{name}: the band contains the posture");
    }
    assert!(next.join("handoff.calibration.json").is_file());
    // A pretrained skill (the repository's kneel-to-lunge) trains nothing, waits for nothing,
    // and is evaluated from its task's start: it reaches the lunge.
    let pre = job.join("runs/skill/lunge_pretrained/seed-1");
    let done = read_json(&pre.join("done.json")).unwrap();
    assert!(done["checkpoint"].as_str().unwrap().ends_with("update-00002097"), "{done}");
    assert_eq!((done["steps"].as_u64(), done["success_rate"].as_f64()), (Some(2_147_328), Some(1.0)), "{done}");
    assert!(!pre.join("handoff.json").exists() && !pre.join("metrics").exists(), "no calibration, no training");
    let report = dir.join("report");
    let summary = devvfs_orchestrator::report::write_report(&job, &report).unwrap();
    let md = std::fs::read_to_string(&summary.markdown).unwrap();
    assert!(md.contains("### Table 7.2: Humanoid chain skills (terminal joint error"), "{md}");
    assert!(md.contains("### Table 7.2: Humanoid chain skills (terminal joint velocity"), "{md}");
    let row = md.lines().find(|l| l.starts_with("| Kneel to lunge |")).unwrap_or_else(|| panic!("{md}"));
    assert!(row.contains("(n=1)") && row.contains("0.24 ± 0.03"), "{row}");
    // The selector ran the goal-conditioned skills as options on the rise task (its learner
    // and actor append each skill's goal), and Table 7.4 shows both of its rates.
    let sel = job.join("runs/selector/vfs/ddqn-t150/seed-1");
    let sel_summary = read_json(&sel.join("summary.json")).unwrap();
    let taus: u64 = sel_summary["eval_episodes"][0]["taus"].as_array().unwrap().iter().map(|t| t.as_u64().unwrap()).sum();
    assert_eq!(taus, 1000, "a whole rise episode of options: {sel_summary}");
    assert!(md.contains("### Table 7.4") && md.contains("forward-motion rate"), "{md}");
    let ddqn = md.lines().filter(|l| l.starts_with("| DDQN |")).count();
    assert_eq!(ddqn, 2, "target-height and forward-motion rows: {md}");
    let sparse = md.lines().find(|l| l.starts_with("| Flat PPO + sparse reward |")).unwrap_or_else(|| panic!("{md}"));
    assert!(sparse.contains("(n=1)") && sparse.contains("0.20"), "average torso height beside the thesis's 0.2 m: {sparse}");
    // Table 7.3 from stand-to-walk's foot contacts, beside the thesis's.
    let contact = md.lines().find(|l| l.starts_with("| contact fraction |")).unwrap_or_else(|| panic!("{md}"));
    assert!(contact.contains("(n=1)") && contact.contains("0.49 ± 0.03"), "{contact}");
    // Humanoid runs log their mean torso height over training (the raw first observation).
    for baseline in ["sparse", "hiro"] {
        let (cols, rows) = devvfs_telemetry::metrics::read_csv(&job.join(format!("runs/baseline/{baseline}/seed-1/metrics/metrics.csv"))).unwrap();
        let z = cols.iter().position(|c| c == "charts/torso_height").unwrap_or_else(|| panic!("{baseline}: {cols:?}"));
        assert!(!rows.is_empty() && rows.iter().all(|r| r[z].is_some_and(|z| (0.05..1.5).contains(&z))), "{baseline}: {:?}", rows.iter().map(|r| r[z]).collect::<Vec<_>>());
    }
    // The rise figures: torso height by active skill (7.5), and per method the torso height,
    // the COM margin and the energy (7.8-7.12, B.1).
    for file in ["figure-7.5.png", "figure-7.6.png", "figure-7.7.png", "humanoid-torso.png", "humanoid-com-margin.png", "figure-B.1.png"] {
        assert!(report.join(file).is_file() && md.contains(&format!("]({file})")), "{file}: {md}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}
