//! Distributed PPO with observation and reward normalisation over the real binaries: a learner
//! and two actor processes (one on gRPC, one on iceoryx2 shared memory) train Pendulum-v1 with
//! its Zoo preset (`VecNormalize` of observations and rewards). The learner keeps the one set
//! of statistics (devvfs_learner::norm): every observation of every actor is merged exactly
//! once, each actor's environments keep their own discounted returns, the checkpoint carries
//! the normaliser where a skill loader reads it, and `--resume` goes on merging from it.

use devvfs_e2e::{test_dir, Carrier, Cluster, LearnerArgs, S};
use devvfs_sampling::options::Skill;

/// The newest checkpoint folder of a learner's output.
fn newest_checkpoint(out: &std::path::Path) -> std::path::PathBuf {
    let mut dirs: Vec<_> = std::fs::read_dir(out.join("checkpoints")).unwrap().flatten().map(|e| e.path()).filter(|p| p.join("meta.json").is_file()).collect();
    dirs.sort();
    dirs.pop().expect("a checkpoint")
}

fn meta(dir: &std::path::Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("meta.json")).unwrap()).unwrap()
}

#[test]
fn normalised_ppo_trains_over_two_carriers_and_resumes_with_its_statistics() {
    let out = test_dir("normalized");
    // 2 actors x 2 envs x 256 steps = 1024 steps per update; Pendulum episodes are 200 steps,
    // so rollouts cross truncations (bootstrapped under the published normaliser).
    let learner = LearnerArgs::new(&[
        "--env", "Pendulum-v1", "--seed", "1", "--steps", "10000000", "--min-actors", "2", "--checkpoint-every", "1000",
        "--run-json", r#"{"num_envs": 2}"#, "--ppo-json", r#"{"rollout_length": 256}"#,
    ]);
    let mut c = Cluster::start(&out, learner, &["a"], Carrier::Grpc);
    c.add_actor("b", Carrier::Shm, &[]);
    let lines = c.stop_when(120 * S, "4 updates with both actors", |s| s.policy_version >= 4 && s.last_round_actors == 2 && s.rollouts_shm >= 2);
    assert!(lines.iter().all(|l| l["actors"].as_array().unwrap().len() == 2), "every round had both actors (--min-actors 2)");
    let ck = newest_checkpoint(&out);
    let m = meta(&ck);
    let run = &m["runner"]["distributed"];
    let steps = run["steps"].as_f64().unwrap();
    assert_eq!(steps, lines.len() as f64 * 1024.0);
    let obs = &run["norm"]["obs"];
    assert_eq!(obs["mean"].as_array().unwrap().len(), 3, "Pendulum's 3 observation columns: {obs}");
    // SB3's starting count 1e-4, then each of the run's observations once.
    assert!((obs["count"].as_f64().unwrap() - (1e-4 + steps)).abs() < 1e-6, "count {} after {steps} steps", obs["count"]);
    let returns = run["norm"]["reward"]["returns"].as_object().expect("per-actor returns");
    assert_eq!(returns.len(), 2, "one set of returns per actor: {returns:?}");
    assert!(returns.values().all(|r| r.as_array().unwrap().len() == 2), "{returns:?}");
    let var = run["norm"]["reward"]["rms"]["var"][0].as_f64().unwrap();
    assert!(var.is_finite() && var > 0.0 && var != 1.0, "the return statistics moved: {var}");
    // Pendulum's cos and sin columns have means in [-1, 1]; the statistics are those of the
    // observations, not of anything normalised.
    let mean: Vec<f64> = obs["mean"].as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).collect();
    assert!(mean[..2].iter().all(|m| m.abs() <= 1.0), "{mean:?}");
    let var_obs: Vec<f64> = obs["var"].as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).collect();
    assert!(var_obs[2] > 0.5, "angular velocity spreads over [-8, 8]: {var_obs:?}");

    // The checkpoint is a skill with this normaliser (tensors exact, clip and eps in meta).
    let skill = Skill::load_dir("pendulum", &ck, None).unwrap_or_else(|e| panic!("{e}"));
    let n = skill.obs_norm().expect("the skill normalises its observations");
    assert_eq!(n.mean, mean);
    assert_eq!(n.count, obs["count"].as_f64().unwrap());

    // Resume with one actor: the statistics go on from the checkpoint's.
    let budget = (steps as u64 + 3 * 512).to_string();
    c.resume(LearnerArgs::new(&["--steps", &budget]), &["c"], Carrier::Grpc);
    c.learner_finishes(120 * S);
    let after = meta(&newest_checkpoint(&out));
    let run2 = &after["runner"]["distributed"];
    let steps2 = run2["steps"].as_f64().unwrap();
    assert_eq!(steps2, steps + 3.0 * 512.0, "three one-actor updates");
    assert!((run2["norm"]["obs"]["count"].as_f64().unwrap() - (1e-4 + steps2)).abs() < 1e-6, "{}", run2["norm"]["obs"]);
    let returns2 = run2["norm"]["reward"]["returns"].as_object().unwrap();
    assert_eq!(returns2.len(), 1, "the old actors' returns went with them: {returns2:?}");
    c.actors_finish(20 * S);
    let _ = std::fs::remove_dir_all(&out);
}
