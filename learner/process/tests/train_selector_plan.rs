//! `devvfs-train-selector --plan`: the scripted selector runs the named skills in order (the
//! last for the rest of the episode), trains nothing, and is summarised and recorded like a
//! trained selector; a plan naming no --skill is refused with the skills' names; goal-conditioned
//! Humanoid skills (the committed checkpoints) run as options on the rise task with their goals
//! appended (`--skill-goal`); a PPO selector stopped and resumed continues exactly.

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

/// The repository's committed Humanoid skills (results/humanoid): crawl-to-kneel (in-process
/// checkpoint) and kneel-to-lunge (a learner's), each goal-conditioned (Table E.1).
#[test]
fn goal_conditioned_humanoid_skills_run_as_options_with_their_goals() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let skills = [
        ("c2k", "Humanoid-CrawlToKneel-v0", root.join("results/humanoid/crawl_to_kneel_noterm_s1/checkpoint")),
        ("k2l", "Humanoid-KneelToLunge-v0", root.join("results/humanoid/kneel_to_lunge_s1/checkpoints/update-00009766")),
    ];
    let dir = std::env::temp_dir().join(format!("devvfs-train-selector-goals-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let run = |with_goals: bool| {
        let mut c = Command::new(env!("CARGO_BIN_EXE_devvfs-train-selector"));
        c.args(["--env", "Humanoid-Rise-Selector-v0", "--domain", "humanoid", "--t-option", "150", "--plan", "c2k,k2l", "--eval-episodes", "1", "--out"]).arg(&dir);
        for (name, env, ck) in &skills {
            c.arg("--skill").arg(format!("{name}={}", ck.display()));
            if with_goals {
                let goal = devvfs_envs::registry::goal_vector(env).unwrap().unwrap();
                c.arg("--skill-goal").arg(format!("{name}={}", serde_json::to_string(&goal).unwrap()));
            }
        }
        c.output().unwrap()
    };
    let o = run(true);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let s: serde_json::Value = serde_json::from_slice(&std::fs::read(dir.join("summary.json")).unwrap()).unwrap();
    let e = &s["eval_episodes"][0];
    let chosen: Vec<u64> = e["skills"].as_array().unwrap().iter().map(|k| k.as_u64().unwrap()).collect();
    // 1000 task steps: 7 decisions of T_option 150, crawl-to-kneel first, then kneel-to-lunge.
    assert_eq!(chosen, vec![0, 1, 1, 1, 1, 1, 1], "{e}");
    let taus: Vec<u64> = e["taus"].as_array().unwrap().iter().map(|t| t.as_u64().unwrap()).collect();
    assert_eq!((taus.iter().sum::<u64>(), e["truncated"].as_bool()), (1000, Some(true)), "{e}");
    // Without its goal the skill's network gets the rise task's 376 values, not its 388.
    let o = run(false);
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("388") && err.contains("376"), "{err}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// `--resume`: a PPO selector stopped after its checkpoint and resumed with a larger budget
/// writes the progress of one never stopped (wall times aside).
#[test]
fn a_resumed_ppo_selector_continues_exactly() {
    let dir = std::env::temp_dir().join(format!("devvfs-train-selector-resume-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    train_skill(&dir.join("a"), "1");
    train_skill(&dir.join("b"), "2");
    let run = |out: &str, steps: &str, resume: bool| {
        let skill = |name: &str| format!("{name}={}", dir.join(name).join("checkpoint").display());
        let mut c = Command::new(env!("CARGO_BIN_EXE_devvfs-train-selector"));
        c.args(["--env", "CartPole-v1", "--skill", &skill("a"), "--skill", &skill("b"), "--t-option", "3", "--algorithm", "ppo"]);
        c.args(["--config-json", r#"{"rollout_length": 8, "minibatch_size": 4}"#, "--steps", steps, "--eval-episodes", "0", "--report-every-s", "0.000001", "--out"]).arg(dir.join(out));
        if resume {
            c.arg("--resume");
        }
        let o = c.output().unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let text = std::fs::read_to_string(dir.join(out).join("progress.jsonl")).unwrap();
        text.lines()
            .map(|l| {
                let mut v: serde_json::Value = serde_json::from_str(l).unwrap();
                v.as_object_mut().unwrap().remove("wall_s");
                v
            })
            .collect::<Vec<_>>()
    };
    let whole = run("whole", "32", false);
    assert_eq!(whole.len(), 4, "{whole:?}");
    assert_eq!(run("parts", "16", false).len(), 2);
    let parts = run("parts", "32", true);
    assert_eq!(parts, whole, "the resumed selector's progress is the uninterrupted one's");
    assert_eq!(run("whole", "32", false), whole, "without --resume a run starts over");
    let e = Command::new(env!("CARGO_BIN_EXE_devvfs-train-selector")).args(["--env", "CartPole-v1", "--skill", "a=x", "--resume", "--out"]).arg(dir.join("d")).output().unwrap();
    assert!(String::from_utf8_lossy(&e.stderr).contains("--resume continues PPO selectors"), "{}", String::from_utf8_lossy(&e.stderr));
    let _ = std::fs::remove_dir_all(&dir);
}
