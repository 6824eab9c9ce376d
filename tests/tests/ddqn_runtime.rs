//! End to end over the real binaries on 127.0.0.1: a DDQN learner (`learner --algo ddqn`) and
//! two actor processes train CartPole-v1 over gRPC asynchronously (actors push transitions
//! into the learner's bounded ingestion queue while it trains on its own schedule); a
//! malformed transition batch is refused and counted; SIGTERM checkpoints (with the replay
//! buffer) and `--resume` continues the run. Every wait is bounded; processes die with the test.

use devvfs_e2e::{test_dir, Carrier, Cluster, LearnerArgs, LearnerStatus, S};
use devvfs_proto::v1::RejectReason;
use devvfs_transport::{ActorCarrier, GrpcCarrier, RejectKind};

/// The learner's CartPole preset as it is (`presets::ddqn_cartpole`, [256, 256]: the network
/// its in-process seeds were tuned with). A [64, 64] network here (9 s instead of 25 s) learned
/// and then collapsed in half of eight runs of seed 1 (training returns 140 -> 16, greedy
/// 17-50), while the preset's reached greedy 139-500 in six of six (2026-12-17).
const DDQN_JSON: &str = r#"{}"#;

fn ingested(line: &serde_json::Value) -> Vec<(String, u64)> {
    line["ingested"].as_object().map(|m| m.iter().map(|(k, v)| (k.clone(), v.as_u64().unwrap_or(0))).collect()).unwrap_or_default()
}

#[test]
fn two_actors_train_ddqn_asynchronously_over_grpc() {
    let t0 = std::time::Instant::now();
    let out = test_dir("ddqn");
    let learner = LearnerArgs::new(&["--algo", "ddqn", "--env", "CartPole-v1", "--seed", "1", "--steps", "30000", "--ddqn-json", DDQN_JSON, "--eval-episodes", "10", "--checkpoint-every", "1000"]);
    let mut c = Cluster::start(&out, learner, &[], Carrier::Grpc);
    // A malformed batch (a NaN observation) from a registered client: refused, typed, counted.
    let mut bad = GrpcCarrier::new(&c.url).unwrap();
    let a = bad.register("malformed").unwrap();
    assert!(a.off_policy.is_some(), "the assignment says DDQN: {a:?}");
    let mut b = devvfs_core::fixtures::transitions(1, 4, 2, 0);
    b.obs[1] = f32::NAN;
    let ack = bad.deliver_transitions(&b).unwrap();
    assert_eq!(ack.result.unwrap_err().kind, RejectKind::NonFinite);
    b.obs[1] = 0.0;
    b.actions = vec![7];
    assert_eq!(bad.deliver_transitions(&b).unwrap().result.unwrap_err().kind, RejectKind::BadShape);
    let count = |s: &LearnerStatus, r: RejectReason| s.rejections.iter().find(|c| c.reason == r as i32).map_or(0, |c| c.count);
    let s = c.status().unwrap();
    assert_eq!((count(&s, RejectReason::NonFinite), count(&s, RejectReason::BadShape)), (1, 1), "{s:?}");
    drop(bad);

    for name in ["a", "b"] {
        c.add_actor(name, Carrier::Grpc, &[]);
    }
    c.learner_finishes(120 * S);
    c.actors_finish(20 * S);
    let lines = c.progress();
    assert!(lines.len() >= 20, "{} progress lines", lines.len());
    let (first, last) = (&lines[0], lines.last().unwrap());
    // An update every 256 transitions: the last one within 256 of the budget.
    assert!(last["transitions"].as_u64().unwrap() > 30000 - 256, "{last}");
    // Both actors' transitions went into replay ...
    let (i0, i1) = (ingested(first), ingested(last));
    assert_eq!(i1.len(), 2, "two actors ingested: {i1:?}");
    assert!(i1.iter().all(|(_, n)| *n > 1000), "{i1:?}");
    // ... and kept arriving after the first update: updates and ingestion interleave.
    for (id, n) in &i1 {
        let before = i0.iter().find(|(k, _)| k == id).map_or(0, |(_, n)| *n);
        assert!(*n > before + 1000, "actor {id}: {before} ingested at update {}, {n} at the end", first["update"]);
    }
    let updates: Vec<u64> = lines.iter().map(|l| l["update"].as_u64().unwrap()).collect();
    assert!(updates.windows(2).all(|w| w[1] > w[0]), "{updates:?}");
    let eps: Vec<f64> = lines.iter().map(|l| l["epsilon"].as_f64().unwrap()).collect();
    assert!(eps[0] > 0.5 && *eps.last().unwrap() < 0.05, "epsilon follows the learner's schedule: {eps:?}");
    let eval: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out.join("eval.json")).unwrap()).unwrap();
    let mean = eval["greedy_mean_return"].as_f64().unwrap();
    eprintln!("gRPC DDQN CartPole: {} updates, greedy mean {mean:.1} ({}), ingested {i1:?}, {:.1}s", updates.last().unwrap(), eval["returns"], t0.elapsed().as_secs_f64());
    // A random policy averages about 22 on CartPole-v1. Measured with this test's settings
    // (30000 transitions, the default 256-transition ingestion queue), seed 1: greedy means
    // 500, 500, 139, 500, 226.7, 500 in six runs (the async interleaving of the two actors
    // varies runs of one seed); with a [64, 64] network seeds 1-4 once gave 500, 500, 309.5,
    // 105.4, and seed 1 later 17-50 in four of eight runs. With an 8192-transition queue the actors ran 32
    // versions ahead of what was ingested and 50000 transitions ended at 108.
    assert!(mean > 75.0, "greedy mean return {mean}");
    assert!(out.join("checkpoints").read_dir().unwrap().count() >= 1);
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn ddqn_sigterm_checkpoints_and_resume_continues() {
    let out = test_dir("ddqn-resume");
    let learner = LearnerArgs::new(&["--algo", "ddqn", "--env", "CartPole-v1", "--seed", "3", "--steps", "10000000", "--ddqn-json", DDQN_JSON, "--checkpoint-every", "100000"]);
    let mut c = Cluster::start(&out, learner, &["a"], Carrier::Grpc);
    let lines = c.stop_when(60 * S, "3 updates", |s| s.updates >= 3);
    let last = lines.last().expect("progress lines");
    let (updates, transitions) = (last["update"].as_u64().unwrap(), last["transitions"].as_u64().unwrap());
    let ck = std::fs::read_dir(out.join("checkpoints")).unwrap().filter_map(|e| e.ok()).map(|e| e.file_name().to_string_lossy().to_string()).max().unwrap();
    let saved: u64 = ck.trim_start_matches("update-").parse().unwrap();
    assert!(saved >= updates, "checkpoint {ck} after update {updates}");
    // About four more updates (256 transitions each) after the checkpoint.
    let budget = (transitions + (saved - updates + 4) * 256).to_string();
    c.resume(LearnerArgs::new(&["--steps", &budget]), &["resumed"], Carrier::Grpc);
    c.learner_finishes(60 * S);
    let updates_after: Vec<u64> = c.progress().iter().map(|l| l["update"].as_u64().unwrap()).collect();
    assert!(updates_after.windows(2).all(|w| w[1] > w[0]), "the resumed run continues the update count: {updates_after:?}");
    assert!(*updates_after.last().unwrap() > saved, "{updates_after:?}");
    c.actors_finish(20 * S);
    let _ = std::fs::remove_dir_all(&out);
}
