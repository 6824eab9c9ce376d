//! End to end over the real binaries on one host, data over iceoryx2 shared memory (the
//! kill -9 of an actor over each carrier is in ppo_runtime.rs): a learner killed with SIGKILL
//! and resumed does not wedge its actor; and without shared memory (`--no-shm`) an auto actor
//! falls back to gRPC while a `--transport shm` actor is refused. Every wait is bounded;
//! processes die with the test.

use std::time::Duration;

use devvfs_e2e::{test_dir, Carrier, Cluster, LearnerArgs, S};

#[test]
fn a_killed_learner_does_not_wedge_its_shm_actor_and_no_shm_falls_back_to_grpc() {
    let out = test_dir("shm-learner-kill");
    let mut c = Cluster::start(&out, LearnerArgs::new(&["--env", "CartPole-v1", "--seed", "3", "--steps", "10000000", "--checkpoint-every", "2"]), &[], Carrier::Shm);
    c.add_actor("a", Carrier::Shm, &["--max-backoff-s", "0.5"]);
    c.wait_status(60 * S, "4 updates over shared memory", |s| s.policy_version >= 4 && s.rollouts_shm >= 4);
    c.learner.kill();
    // The same run resumes (same run id, so the same iceoryx2 services, left behind by a dead
    // process) on the same port; the actor, never restarted, carries on over shared memory.
    let addr = format!("127.0.0.1:{}", c.port());
    c.resume(LearnerArgs::new(&["--checkpoint-every", "1000"]).listen(&addr), &[], Carrier::Shm);
    let s = c.wait_status(60 * S, "the same actor to deliver over shared memory to the resumed learner", |s| s.rollouts_shm >= 3 && s.live_actors == 1);
    assert_eq!(s.rollouts_grpc, 0);
    assert!(c.actor("a").wait_exit(Duration::ZERO).is_none(), "the actor is still running");
    drop(c);

    // No shared memory offered: auto falls back to gRPC, shm is refused.
    let out2 = test_dir("no-shm");
    let mut c = Cluster::start(&out2, LearnerArgs::new(&["--env", "CartPole-v1", "--seed", "4", "--steps", "10000000", "--no-shm"]), &["shm"], Carrier::Shm);
    c.add_actor("auto", Carrier::Auto, &[]);
    let s = c.wait_status(60 * S, "3 updates over gRPC", |s| s.policy_version >= 3);
    assert!(s.rollouts_grpc >= 3 && s.rollouts_shm == 0, "rollouts by carrier: shm {} grpc {}", s.rollouts_shm, s.rollouts_grpc);
    let code = c.actor("shm").wait_exit(30 * S).expect("the shm-only actor stops");
    assert_eq!(code.code(), Some(1), "refused: exit 1");
    let err = c.stderr("actor-shm");
    assert!(err.contains("shared memory required"), "{err}");
    let _ = std::fs::remove_dir_all(&out);
    let _ = std::fs::remove_dir_all(&out2);
}
