//! PPO end to end over the real binaries on 127.0.0.1: a learner and two actor processes train
//! CartPole-v1 in synchronous rounds, once per carrier (gRPC; iceoryx2 shared memory, with
//! register and heartbeats on gRPC). One actor is killed with SIGKILL, the learner drops it at
//! once (its Attach stream breaks; the 60 s silence timeout never comes into it) and carries on
//! with the other, then takes a restarted actor back over the same carrier (over shared memory
//! the restarted actor, transport auto, picks it by itself). A stopped actor (SIGSTOP: silent,
//! connection open) is dropped by the silence timeout and rejoins on SIGCONT. SIGTERM
//! checkpoints and `--resume` continues. Every wait is bounded; processes die with the test.

use devvfs_e2e::{test_dir, Carrier, Cluster, LearnerArgs, S};

/// Two actors over `carrier`; one is killed and restarted; every rollout comes over `carrier`.
fn two_actors_train_and_survive_a_kill(carrier: Carrier) {
    let t0 = std::time::Instant::now();
    let out = test_dir(&format!("{carrier:?}-kill"));
    // 512 steps per update with both actors (8 envs x 32 steps each): at least 60 updates.
    let learner = LearnerArgs::new(&["--env", "CartPole-v1", "--seed", "1", "--steps", "30720", "--actor-timeout-s", "60", "--min-actors", "2", "--checkpoint-every", "10"]);
    let mut c = Cluster::start(&out, learner, &["a", "b"], carrier);
    let s = c.wait_status(60 * S, "5 updates with both actors", |s| s.policy_version >= 5 && s.last_round_actors == 2);
    let by_carrier = |s: &devvfs_e2e::LearnerStatus| format!("grpc {} shm {} inproc {}", s.rollouts_grpc, s.rollouts_shm, s.rollouts_inproc);
    assert!(carrier.rollouts(&s) >= 10 && carrier.other_rollouts(&s) == 0, "rollouts by carrier: {}", by_carrier(&s));
    let v0 = s.policy_version;
    let killed = std::time::Instant::now();
    c.actor("a").kill();
    // Within 30 s, half the silence timeout: only the broken stream can have dropped it.
    let s = c.wait_status(30 * S, "the learner to drop the killed actor at once", |s| s.live_actors == 1);
    assert_eq!((s.actors_disconnected, s.actors_timed_out), (1, 0), "dropped by its broken stream, not by the timeout");
    let dropped = killed.elapsed();
    let s = c.wait_status(30 * S, "an update with the one actor left", |s| s.policy_version > v0 + 1 && s.last_round_actors == 1);
    eprintln!("{carrier:?}: kill -9 -> dropped after {:.0} ms, next one-actor update (version {}) after {:.0} ms", dropped.as_secs_f64() * 1e3, s.policy_version, killed.elapsed().as_secs_f64() * 1e3);
    let v1 = c.wait_status(30 * S, "the learner to carry on", |s| s.policy_version >= v0 + 3 && s.last_round_actors == 1).policy_version;
    // The restarted actor picks shared memory by itself (same host).
    c.add_actor("a2", if carrier == Carrier::Shm { Carrier::Auto } else { carrier }, &[]);
    let s = c.wait_status(30 * S, "the restarted actor to be taken back", |s| s.live_actors == 2 && s.last_round_actors == 2 && s.policy_version > v1 + 1);
    assert_eq!(carrier.other_rollouts(&s), 0, "every rollout came over {carrier:?}: {}", by_carrier(&s));
    // Two rollouts per update but for the rounds with one actor (after the kill, and the round
    // the restarted actor joined).
    assert!(carrier.rollouts(&s) >= 2 * s.policy_version - 2 - (v1 - v0), "{carrier:?} rollouts {} by version {}", carrier.rollouts(&s), s.policy_version);
    c.learner_finishes(120 * S);
    let lines = c.progress();
    let last = lines.last().expect("progress lines");
    assert!(last["steps"].as_u64().unwrap() >= 30720);
    let rounds: Vec<usize> = lines.iter().map(|l| l["actors"].as_array().map(|a| a.len()).unwrap_or(0)).collect();
    let first_single = rounds.iter().position(|&n| n == 1).expect("rounds with one actor after the kill");
    assert!(rounds[first_single..].contains(&2), "two actors again after the restart: {rounds:?}");
    let versions: Vec<u64> = lines.iter().map(|l| l["policy_version"].as_u64().unwrap()).collect();
    assert!(versions.windows(2).all(|w| w[1] == w[0] + 1), "one version per update: {versions:?}");
    let mean = last["mean_return"].as_f64().expect("episodes were reported");
    eprintln!("{carrier:?} CartPole: {} updates, mean return {mean:.1}, rounds {rounds:?}, {:.1}s", lines.len(), t0.elapsed().as_secs_f64());
    // A random policy averages about 22 on CartPole-v1.
    assert!(mean > 60.0, "mean return {mean}");
    assert!(out.join("checkpoints").read_dir().unwrap().count() >= 1);
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn two_actors_train_over_grpc_and_survive_a_kill() {
    two_actors_train_and_survive_a_kill(Carrier::Grpc);
}

#[test]
fn two_actors_train_over_shm_and_survive_a_kill() {
    two_actors_train_and_survive_a_kill(Carrier::Shm);
}

/// A stopped actor keeps its connection open but sends nothing: the silence timeout drops it,
/// and after SIGCONT it finds itself unknown, registers again and is taken back.
#[test]
fn a_silent_actor_times_out_and_rejoins() {
    let out = test_dir("silent");
    let learner = LearnerArgs::new(&["--env", "CartPole-v1", "--seed", "3", "--steps", "10000000", "--actor-timeout-s", "1.5", "--no-shm"]);
    let mut c = Cluster::start(&out, learner, &["a", "b"], Carrier::Grpc);
    let s = c.wait_status(60 * S, "3 updates with both actors", |s| s.policy_version >= 3 && s.last_round_actors == 2);
    c.actor("b").signal("STOP");
    let s = c.wait_status(30 * S, "the learner to time the silent actor out and carry on", |st| {
        st.live_actors == 1 && st.last_round_actors == 1 && st.policy_version > s.policy_version + 1
    });
    assert_eq!((s.actors_timed_out, s.actors_disconnected), (1, 0), "its connection stayed open: the timeout dropped it");
    c.actor("b").signal("CONT");
    c.wait_status(30 * S, "the resumed actor to register again and be taken back", |s| s.live_actors == 2 && s.last_round_actors == 2);
    c.stop_learner();
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn sigterm_checkpoints_and_resume_continues() {
    let out = test_dir("resume");
    let learner = LearnerArgs::new(&["--env", "CartPole-v1", "--seed", "2", "--steps", "10000000", "--checkpoint-every", "1000"]);
    let mut c = Cluster::start(&out, learner, &["a"], Carrier::Grpc);
    let lines = c.stop_when(60 * S, "3 updates", |s| s.policy_version >= 3);
    let (updates, steps) = (lines.len() as u64, lines.last().unwrap()["steps"].as_u64().unwrap());
    assert!(out.join("checkpoints").join(format!("update-{updates:08}")).join("meta.json").exists(), "checkpoint of update {updates}");
    // Three more updates of one actor's 256 steps.
    let budget = (steps + 3 * 256).to_string();
    c.resume(LearnerArgs::new(&["--steps", &budget]), &["resumed"], Carrier::Grpc);
    c.learner_finishes(60 * S);
    let versions: Vec<u64> = c.progress().iter().map(|l| l["policy_version"].as_u64().unwrap()).collect();
    assert_eq!(versions, (1..=updates + 3).collect::<Vec<_>>(), "the resumed run continues the version count");
    assert!(out.join("checkpoints").join(format!("update-{:08}", updates + 3)).exists());
    c.actors_finish(20 * S);
    let _ = std::fs::remove_dir_all(&out);
}
