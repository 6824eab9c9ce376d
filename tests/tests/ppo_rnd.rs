//! Distributed PPO with RND over the real binaries: a learner and two actor processes train
//! MountainCar-v0 with RND (thesis appendix A). The actors act with the two-headed critic and
//! send each rollout's intrinsic stream (V_int, the raw next observations) over gRPC; the
//! learner keeps the predictor, the target and both normalisers, computes the intrinsic rewards
//! and trains the predictor (devvfs-algos `Ppo::update`, the in-process trainer's call). An
//! actor that asks for shared memory gets gRPC (the iceoryx2 layout carries no intrinsic
//! stream), and `--resume` continues with the predictor it checkpointed.

use devvfs_e2e::{test_dir, Carrier, Cluster, LearnerArgs, S};

fn newest_checkpoint(out: &std::path::Path) -> std::path::PathBuf {
    let mut dirs: Vec<_> = std::fs::read_dir(out.join("checkpoints")).unwrap().flatten().map(|e| e.path()).filter(|p| p.join("meta.json").is_file()).collect();
    dirs.sort();
    dirs.pop().expect("a checkpoint")
}

fn stat(line: &serde_json::Value, name: &str) -> f64 {
    line["stats"][name].as_f64().unwrap_or_else(|| panic!("no stats.{name} in {line}"))
}

#[test]
fn rnd_trains_over_grpc_actors_and_resumes_with_its_predictor() {
    let out = test_dir("rnd");
    // 2 actors x 2 envs x 128 steps = 512 steps per update.
    let learner = LearnerArgs::new(&[
        "--env", "MountainCar-v0", "--seed", "1", "--steps", "8192", "--min-actors", "2", "--checkpoint-every", "1000",
        "--run-json", r#"{"num_envs": 2}"#, "--ppo-json", r#"{"rollout_length": 128, "rnd": {}}"#,
    ]);
    let mut c = Cluster::start(&out, learner, &["a"], Carrier::Grpc);
    c.add_actor("b", Carrier::Auto, &[]);
    let status = c.wait_status(60 * S, "2 updates", |s| s.policy_version >= 2);
    assert!(status.rollouts_shm == 0 && status.rollouts_grpc >= 4, "no rollout of an RND run over shared memory: {status:?}");
    c.learner_finishes(120 * S);
    c.actors_finish(20 * S);
    let lines = c.progress();
    assert_eq!(lines.len(), 16, "8192 steps in updates of 512");
    assert!(lines.iter().all(|l| l["actors"].as_array().unwrap().len() == 2), "every round had both actors (--min-actors 2)");
    for l in &lines {
        let (ir, err, loss) = (stat(l, "intrinsic_reward"), stat(l, "prediction_error"), stat(l, "predictor_loss"));
        assert!(ir.is_finite() && ir > 0.0 && err > 0.0 && loss > 0.0 && loss.is_finite(), "RND statistics of every update: {l}");
        assert_eq!(l["rnd"], true, "{l}");
    }
    // The predictor learns the target on what the actors visit: its error falls (measured,
    // the same every run: 3.94, 3.66, 3.09 over the first three updates, 1.71, 0.56, 0.99
    // over the last three).
    let errors: Vec<f64> = lines.iter().map(|l| stat(l, "prediction_error")).collect();
    let mean3 = |e: &[f64]| e.iter().sum::<f64>() / e.len() as f64;
    let (first, last) = (mean3(&errors[..3]), mean3(&errors[errors.len() - 3..]));
    eprintln!("prediction errors {errors:?}");
    assert!(last < 0.8 * first, "prediction error {errors:?}");
    // The metrics carry RND's columns.
    let csv = std::fs::read_to_string(out.join("metrics/metrics.csv")).unwrap();
    let cols: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
    assert_eq!(csv.lines().count(), lines.len() + 1, "one metrics row per update");
    for name in ["rnd/intrinsic_reward", "rnd/prediction_error", "rnd/predictor_loss"] {
        assert!(cols.contains(&name), "{name} not in {cols:?}");
    }
    // The checkpoint holds RND's networks and normalisers, and its counters.
    let ck = newest_checkpoint(&out);
    let loaded = devvfs_nets::Checkpoint::load(&ck).unwrap();
    let names: Vec<&str> = loaded.tensors.iter().map(|t| t.name.as_str()).collect();
    assert!(names.iter().any(|n| n.starts_with("rnd.predictor")) && names.iter().any(|n| n.starts_with("rnd.target")), "{names:?}");
    let grad_steps = |meta: &serde_json::Value| meta["rnd"]["grad_steps"].as_u64().unwrap_or_else(|| panic!("no rnd.grad_steps in {meta}"));
    let before = grad_steps(&loaded.meta);
    assert!(before > 0);

    // Resume with one actor: the predictor goes on from the checkpoint's.
    let budget = (8192 + 3 * 256).to_string();
    c.resume(LearnerArgs::new(&["--steps", &budget]), &["c"], Carrier::Grpc);
    c.learner_finishes(120 * S);
    c.actors_finish(20 * S);
    let after = c.progress();
    let resumed = &after[lines.len()..];
    assert_eq!(resumed.len(), 3, "three one-actor updates after the resume: {after:?}");
    let after_steps = grad_steps(&devvfs_nets::Checkpoint::load(&newest_checkpoint(&out)).unwrap().meta);
    assert!(after_steps > before, "the predictor's steps go on from the checkpoint's {before}: {after_steps}");
    assert!(resumed.iter().all(|l| stat(l, "predictor_loss") > 0.0), "{resumed:?}");
    let _ = std::fs::remove_dir_all(&out);
}
