//! `devvfs-train-ppo` end to end: a stopped run resumes from its checkpoint where it stopped,
//! and the evaluation reports the task's success rule.

use std::path::Path;
use std::process::Command;

fn train(out: &Path, steps: &str, extra: &[&str]) -> String {
    let exe = env!("CARGO_BIN_EXE_devvfs-train-ppo");
    let o = Command::new(exe)
        .args(["--env", "CartPole-v1", "--seed", "3", "--steps", steps, "--eval-episodes", "2", "--out"])
        .arg(out)
        .args(extra)
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&o.stdout).to_string();
    assert!(o.status.success(), "{text}{}", String::from_utf8_lossy(&o.stderr));
    text
}

fn summary(out: &Path) -> serde_json::Value {
    serde_json::from_slice(&std::fs::read(out.join("summary.json")).unwrap()).unwrap()
}

#[test]
fn a_resumed_run_continues_from_its_checkpoint_and_evaluation_counts_success() {
    let dir = std::env::temp_dir().join(format!("devvfs-train-ppo-cli-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    // CartPole's zoo preset: 8 envs x 32 steps = 256 steps per update.
    let first = train(&dir, "2560", &[]);
    assert!(first.contains("success ") && first.contains("/2"), "the evaluation line names the success rate: {first}");
    let s = summary(&dir);
    assert_eq!(s["steps"], 2560);
    assert_eq!(s["eval_success"].as_array().map(Vec::len), Some(2));
    let resumed = train(&dir, "5120", &["--resume"]);
    assert!(resumed.contains("resumed from") && resumed.contains("at step 2560 (update 10)"), "{resumed}");
    let s = summary(&dir);
    assert_eq!((s["steps"].as_u64(), s["updates"].as_u64()), (Some(5120), Some(20)), "{s}");
    // The metrics go on from the checkpoint: one row per update, none repeated.
    let csv = std::fs::read_to_string(dir.join("metrics").join("metrics.csv")).unwrap();
    let steps: Vec<u64> = csv.lines().skip(1).map(|l| l.split(',').next().unwrap().parse().unwrap()).collect();
    assert_eq!(steps, (1..=20).map(|u| u * 256).collect::<Vec<_>>());
    // --resume with no checkpoint starts fresh.
    let fresh = dir.join("fresh");
    let out = train(&fresh, "256", &["--resume"]);
    assert!(!out.contains("resumed from"), "{out}");
    let _ = std::fs::remove_dir_all(&dir);
}
