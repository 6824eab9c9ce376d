//! End to end over the real binaries on 127.0.0.1: a learner and two actor processes train
//! CartPole-v1 with PPO over gRPC in synchronous rounds; one actor is killed with SIGKILL and
//! the learner carries on with the other, then takes it back when it is restarted; SIGTERM
//! checkpoints and `--resume` continues. Every wait is bounded; processes die with the test.

use std::time::Duration;

use devvfs_e2e::{learner_url, progress, test_dir, wait_until, Proc, StatusClient};

const S: Duration = Duration::from_secs(1);

#[test]
fn two_actors_train_over_grpc_and_survive_a_kill() {
    let t0 = std::time::Instant::now();
    let out = test_dir("kill");
    let o = out.to_str().unwrap();
    // 512 steps per update with both actors (8 envs x 32 steps each): at least 60 updates.
    let mut learner = Proc::spawn(
        "learner",
        "learner",
        &["--env", "CartPole-v1", "--seed", "1", "--steps", "30720", "--out", o, "--listen", "127.0.0.1:0", "--actor-timeout-s", "1.5", "--min-actors", "2", "--checkpoint-every", "10"],
        &out,
    );
    let url = learner_url(&out, 20 * S);
    let mut a = Proc::spawn("actor", "actor-a", &["--learner", &url, "--transport", "grpc", "--name", "a"], &out);
    let _b = Proc::spawn("actor", "actor-b", &["--learner", &url, "--transport", "grpc", "--name", "b"], &out);
    let mut st = StatusClient::new(&url);
    let v0 = wait_until(60 * S, "5 updates with both actors", || st.get().ok().filter(|s| s.policy_version >= 5 && s.last_round_actors == 2).map(|s| s.policy_version));
    let s = st.get().unwrap();
    assert!(s.rollouts_grpc >= 10 && s.rollouts_shm == 0, "rollouts by carrier: grpc {} shm {}", s.rollouts_grpc, s.rollouts_shm);
    a.kill();
    let v1 = wait_until(30 * S, "the learner to drop the killed actor and carry on", || {
        st.get().ok().filter(|s| s.live_actors == 1 && s.actors_timed_out >= 1 && s.policy_version >= v0 + 3 && s.last_round_actors == 1).map(|s| s.policy_version)
    });
    let _a2 = Proc::spawn("actor", "actor-a2", &["--learner", &url, "--transport", "grpc", "--name", "a2"], &out);
    wait_until(30 * S, "the restarted actor to be taken back", || st.get().ok().filter(|s| s.live_actors == 2 && s.last_round_actors == 2 && s.policy_version > v1))
        .policy_version;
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
    eprintln!("gRPC CartPole: {} updates, mean return {mean:.1}, rounds {rounds:?}, {:.1}s", lines.len(), t0.elapsed().as_secs_f64());
    // A random policy averages about 22 on CartPole-v1.
    assert!(mean > 60.0, "mean return {mean}");
    assert!(out.join("checkpoints").read_dir().unwrap().count() >= 1);
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn sigterm_checkpoints_and_resume_continues() {
    let out = test_dir("resume");
    let o = out.to_str().unwrap();
    let mut learner = Proc::spawn("learner", "learner", &["--env", "CartPole-v1", "--seed", "2", "--steps", "10000000", "--out", o, "--listen", "127.0.0.1:0", "--checkpoint-every", "1000"], &out);
    let url = learner_url(&out, 20 * S);
    let mut actor = Proc::spawn("actor", "actor", &["--learner", &url, "--transport", "grpc"], &out);
    let mut st = StatusClient::new(&url);
    wait_until(60 * S, "3 updates", || st.get().ok().filter(|s| s.policy_version >= 3));
    learner.terminate();
    let status = learner.wait_exit(30 * S).expect("the learner stops on SIGTERM");
    assert!(status.success(), "learner exit {status:?}");
    actor.kill();
    let lines = progress(&out);
    let (updates, steps) = (lines.len() as u64, lines.last().unwrap()["steps"].as_u64().unwrap());
    assert!(out.join("checkpoints").join(format!("update-{updates:08}")).join("meta.json").exists(), "checkpoint of update {updates}");
    std::fs::remove_file(out.join("learner.addr")).unwrap();
    // Three more updates of one actor's 256 steps.
    let budget = (steps + 3 * 256).to_string();
    let mut learner = Proc::spawn("learner", "learner-resumed", &["--resume", "--out", o, "--steps", &budget, "--listen", "127.0.0.1:0"], &out);
    let url = learner_url(&out, 20 * S);
    let mut actor = Proc::spawn("actor", "actor-resumed", &["--learner", &url, "--transport", "grpc"], &out);
    let status = learner.wait_exit(60 * S).expect("the resumed learner finishes");
    assert!(status.success(), "resumed learner exit {status:?}");
    let lines = progress(&out);
    let versions: Vec<u64> = lines.iter().map(|l| l["policy_version"].as_u64().unwrap()).collect();
    assert_eq!(versions, (1..=updates + 3).collect::<Vec<_>>(), "the resumed run continues the version count");
    assert!(out.join("checkpoints").join(format!("update-{:08}", updates + 3)).exists());
    let s = actor.wait_exit(20 * S).expect("the actor stops when the run ends");
    assert!(s.success(), "actor exit {s:?}");
    let _ = std::fs::remove_dir_all(&out);
}
