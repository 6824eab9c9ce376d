//! The `learner` binary's command line (this test also makes `cargo test` build the binary
//! that tests/ runs end to end).

use std::process::Command;

#[test]
fn bad_command_lines_exit_2_without_panicking() {
    let exe = env!("CARGO_BIN_EXE_learner");
    for args in [&["--bogus"][..], &["--env", "CartPole-v1"], &["--out", "/tmp/x"], &["--env", "CartPole-v1", "--out", "/tmp/x", "--listen", "nowhere"]] {
        let out = Command::new(exe).args(args).output().unwrap();
        assert_eq!(out.status.code(), Some(2), "{args:?}: {}", String::from_utf8_lossy(&out.stderr));
    }
    let dir = std::env::temp_dir().join(format!("devvfs-learner-cli-{}", std::process::id()));
    let out = Command::new(exe).args(["--resume", "--out"]).arg(&dir).output().unwrap();
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stderr).contains("no checkpoint"));
    // Refused before anything is served (each would otherwise wait for actors forever).
    let out = Command::new(exe).args(["--env", "MountainCar-v0", "--ppo-json", r#"{"rnd": {"learning_rate": -1}}"#, "--out"]).arg(&dir).output().unwrap();
    assert_eq!(out.status.code(), Some(1), "a bad RND config is refused: {}", String::from_utf8_lossy(&out.stderr));
    assert!(String::from_utf8_lossy(&out.stderr).contains("rnd.learning_rate"), "{}", String::from_utf8_lossy(&out.stderr));
    let out = Command::new(exe).args(["--env", "Pendulum-v1", "--env-json", "[1]", "--out"]).arg(&dir).output().unwrap();
    assert_eq!(out.status.code(), Some(1), "kwargs must be an object: {}", String::from_utf8_lossy(&out.stderr));
    assert!(String::from_utf8_lossy(&out.stderr).contains("--env-json"), "{}", String::from_utf8_lossy(&out.stderr));
    let out = Command::new(exe).args(["--env", "Pendulum-v1", "--env-json", r#"{"no_such_kwarg": 1}"#, "--out"]).arg(&dir).output().unwrap();
    assert_eq!(out.status.code(), Some(1), "the environment checks its kwargs: {}", String::from_utf8_lossy(&out.stderr));
    let out = Command::new(exe).args(["--resume", "--env-json", "{}", "--out"]).arg(&dir).output().unwrap();
    assert_eq!(out.status.code(), Some(2), "--env-json with --resume: {}", String::from_utf8_lossy(&out.stderr));
    // A skill's goal must be a JSON array of finite numbers, and name a --skill.
    let selector = ["--algo", "ddqn", "--env", "CartPole-v1", "--skill", "a=/nowhere"];
    let out = Command::new(exe).args(selector).args(["--skill-goal", "a=[1, \"x\"]", "--out"]).arg(&dir).output().unwrap();
    assert_eq!(out.status.code(), Some(2), "a goal that is not numbers: {}", String::from_utf8_lossy(&out.stderr));
    assert!(String::from_utf8_lossy(&out.stderr).contains("JSON array of numbers"), "{}", String::from_utf8_lossy(&out.stderr));
    let out = Command::new(exe).args(selector).args(["--skill-goal", "b=[1]", "--out"]).arg(&dir).output().unwrap();
    assert_ne!(out.status.code(), Some(0));
    assert!(String::from_utf8_lossy(&out.stderr).contains("--skill-goal b: no --skill of that name (the skills: a)"), "{}", String::from_utf8_lossy(&out.stderr));
    let _ = std::fs::remove_dir_all(&dir);
}
