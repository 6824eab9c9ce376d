//! End to end over the real binaries on one host, data over iceoryx2 shared memory: a learner
//! and two actor processes train CartPole-v1 with PPO, weights and rollouts in shared memory
//! (register and heartbeats on gRPC); one actor is killed with SIGKILL, the learner drops it and
//! carries on, a restarted actor (transport auto) is taken back over shared memory. Then a
//! learner killed with SIGKILL and resumed does not wedge its actor; and without shared memory
//! (`--no-shm`) an auto actor falls back to gRPC while a `--transport shm` actor is refused.
//! Every wait is bounded; processes die with the test.

use std::time::Duration;

use devvfs_e2e::{learner_url, progress, test_dir, wait_until, Proc, StatusClient};

const S: Duration = Duration::from_secs(1);

#[test]
fn two_actors_train_over_shm_and_survive_a_kill() {
    let t0 = std::time::Instant::now();
    let out = test_dir("shm-kill");
    let o = out.to_str().unwrap();
    // 512 steps per update with both actors (8 envs x 32 steps each): at least 60 updates.
    let mut learner = Proc::spawn(
        "learner",
        "learner",
        &["--env", "CartPole-v1", "--seed", "1", "--steps", "30720", "--out", o, "--listen", "127.0.0.1:0", "--actor-timeout-s", "1.5", "--min-actors", "2", "--checkpoint-every", "10"],
        &out,
    );
    let url = learner_url(&out, 20 * S);
    let mut a = Proc::spawn("actor", "actor-a", &["--learner", &url, "--name", "a", "--transport", "shm"], &out);
    let _b = Proc::spawn("actor", "actor-b", &["--learner", &url, "--name", "b", "--transport", "shm"], &out);
    let mut st = StatusClient::new(&url);
    let s = wait_until(60 * S, "5 updates with both actors", || st.get().ok().filter(|s| s.policy_version >= 5 && s.last_round_actors == 2));
    assert!(s.rollouts_shm >= 10 && s.rollouts_grpc == 0 && s.rollouts_inproc == 0, "rollouts by carrier: shm {} grpc {} inproc {}", s.rollouts_shm, s.rollouts_grpc, s.rollouts_inproc);
    let v0 = s.policy_version;
    a.kill();
    let v1 = wait_until(30 * S, "the learner to drop the killed actor and carry on", || {
        st.get().ok().filter(|s| s.live_actors == 1 && s.actors_timed_out >= 1 && s.policy_version >= v0 + 3 && s.last_round_actors == 1).map(|s| s.policy_version)
    });
    // The restarted actor picks shared memory by itself (same host).
    let _a2 = Proc::spawn("actor", "actor-a2", &["--learner", &url, "--name", "a2"], &out);
    let s = wait_until(30 * S, "the restarted actor to be taken back", || st.get().ok().filter(|s| s.live_actors == 2 && s.last_round_actors == 2 && s.policy_version > v1 + 1));
    assert_eq!(s.rollouts_grpc, 0, "every rollout came over shared memory");
    assert!(s.rollouts_shm >= 2 * s.policy_version - 2 - (v1 - v0), "shm rollouts {} by version {}", s.rollouts_shm, s.policy_version);
    let status = learner.wait_exit(120 * S).expect("the learner finishes its step budget");
    assert!(status.success(), "learner exit {status:?}");
    let lines = progress(&out);
    let last = lines.last().expect("progress lines");
    assert!(last["steps"].as_u64().unwrap() >= 30720);
    let rounds: Vec<usize> = lines.iter().map(|l| l["actors"].as_array().map(|a| a.len()).unwrap_or(0)).collect();
    let first_single = rounds.iter().position(|&n| n == 1).expect("rounds with one actor after the kill");
    assert!(rounds[first_single..].contains(&2), "two actors again after the restart: {rounds:?}");
    let versions: Vec<u64> = lines.iter().map(|l| l["policy_version"].as_u64().unwrap()).collect();
    assert!(versions.windows(2).all(|w| w[1] == w[0] + 1), "one version per update: {versions:?}");
    let mean = last["mean_return"].as_f64().expect("episodes were reported");
    eprintln!("shm CartPole: {} updates, mean return {mean:.1}, rounds {rounds:?}, {:.1}s", lines.len(), t0.elapsed().as_secs_f64());
    // A random policy averages about 22 on CartPole-v1.
    assert!(mean > 60.0, "mean return {mean}");
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn a_killed_learner_does_not_wedge_its_shm_actor_and_no_shm_falls_back_to_grpc() {
    let out = test_dir("shm-learner-kill");
    let o = out.to_str().unwrap();
    let mut learner = Proc::spawn("learner", "learner", &["--env", "CartPole-v1", "--seed", "3", "--steps", "10000000", "--out", o, "--listen", "127.0.0.1:0", "--checkpoint-every", "2"], &out);
    let url = learner_url(&out, 20 * S);
    let mut actor = Proc::spawn("actor", "actor", &["--learner", &url, "--transport", "shm", "--max-backoff-s", "0.5"], &out);
    let mut st = StatusClient::new(&url);
    wait_until(60 * S, "4 updates over shared memory", || st.get().ok().filter(|s| s.policy_version >= 4 && s.rollouts_shm >= 4));
    learner.kill();
    // The same run resumes (same run id, so the same iceoryx2 services, left behind by a dead
    // process) on the same port; the actor, never restarted, carries on over shared memory.
    let addr = url.trim_start_matches("http://").to_string();
    std::fs::remove_file(out.join("learner.addr")).unwrap();
    let mut learner = Proc::spawn("learner", "learner-resumed", &["--resume", "--out", o, "--listen", &addr, "--checkpoint-every", "1000"], &out);
    learner_url(&out, 20 * S);
    let mut st = StatusClient::new(&url);
    let s = wait_until(60 * S, "the same actor to deliver over shared memory to the resumed learner", || st.get().ok().filter(|s| s.rollouts_shm >= 3 && s.live_actors == 1));
    assert_eq!(s.rollouts_grpc, 0);
    assert!(actor.wait_exit(Duration::ZERO).is_none(), "the actor is still running");
    learner.kill();
    actor.kill();

    // No shared memory offered: auto falls back to gRPC, shm is refused.
    let out2 = test_dir("no-shm");
    let o2 = out2.to_str().unwrap();
    let _learner = Proc::spawn("learner", "learner", &["--env", "CartPole-v1", "--seed", "4", "--steps", "10000000", "--out", o2, "--listen", "127.0.0.1:0", "--no-shm"], &out2);
    let url = learner_url(&out2, 20 * S);
    let mut refused = Proc::spawn("actor", "actor-shm", &["--learner", &url, "--transport", "shm"], &out2);
    let _auto = Proc::spawn("actor", "actor-auto", &["--learner", &url], &out2);
    let mut st = StatusClient::new(&url);
    let s = wait_until(60 * S, "3 updates over gRPC", || st.get().ok().filter(|s| s.policy_version >= 3));
    assert!(s.rollouts_grpc >= 3 && s.rollouts_shm == 0, "rollouts by carrier: shm {} grpc {}", s.rollouts_shm, s.rollouts_grpc);
    let code = refused.wait_exit(30 * S).expect("the shm-only actor stops");
    assert_eq!(code.code(), Some(1), "refused: exit 1");
    let err = std::fs::read_to_string(out2.join("actor-shm.err")).unwrap();
    assert!(err.contains("shared memory required"), "{err}");
    let _ = std::fs::remove_dir_all(&out);
    let _ = std::fs::remove_dir_all(&out2);
}
