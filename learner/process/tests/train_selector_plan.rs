//! `devvfs-train-selector --plan`: the scripted selector runs the named skills in order (the
//! last for the rest of the episode), trains nothing, and is summarised and recorded like a
//! trained selector; a plan naming no --skill is refused with the skills' names.

use std::path::Path;
use std::process::{Command, Output};

fn train_skill(out: &Path, seed: &str) {
    let o = Command::new(env!("CARGO_BIN_EXE_devvfs-train-ppo"))
        .args(["--env", "CartPole-v1", "--seed", seed, "--steps", "256", "--eval-episodes", "0", "--out"])
        .arg(out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}

fn selector(dir: &Path, plan: &str) -> Output {
    let skill = |name: &str| format!("{name}={}", dir.join(name).join("checkpoint").display());
    Command::new(env!("CARGO_BIN_EXE_devvfs-train-selector"))
        .args(["--env", "CartPole-v1", "--skill", &skill("a"), "--skill", &skill("b"), "--t-option", "3", "--plan", plan, "--eval-episodes", "2", "--out"])
        .arg(dir.join("plan"))
        .output()
        .unwrap()
}

#[test]
fn a_scripted_plan_runs_its_skills_in_order_and_trains_nothing() {
    let dir = std::env::temp_dir().join(format!("devvfs-train-selector-plan-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    train_skill(&dir.join("a"), "1");
    train_skill(&dir.join("b"), "2");

    let o = selector(&dir, "b,a,b");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let s: serde_json::Value = serde_json::from_slice(&std::fs::read(dir.join("plan").join("summary.json")).unwrap()).unwrap();
    assert_eq!(s["algorithm"], "plan");
    assert_eq!(s["plan"], serde_json::json!(["b", "a", "b"]));
    assert_eq!((s["decisions"].as_u64(), s["updates"].as_u64()), (Some(0), Some(0)), "{s}");
    let episodes = s["eval_episodes"].as_array().unwrap();
    assert_eq!(episodes.len(), 2);
    for e in episodes {
        let skills: Vec<u64> = e["skills"].as_array().unwrap().iter().map(|k| k.as_u64().unwrap()).collect();
        // Skill indices follow the --skill order: a = 0, b = 1; after the plan, its last skill.
        let expected: Vec<u64> = (0..skills.len()).map(|d| [1, 0, 1][d.min(2)]).collect();
        assert_eq!(skills, expected, "{e}");
    }
    assert_eq!(s["recordings"].as_array().map(Vec::len), Some(2));
    assert!(!dir.join("plan").join("checkpoints").exists(), "a scripted plan saves no checkpoint");

    let o = selector(&dir, "a,c");
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("\"c\"") && err.contains("a, b"), "{err}");
    let _ = std::fs::remove_dir_all(&dir);
}
