//! The `actor` binary's command line and its bounded retry (this test also makes `cargo test`
//! build the binary that tests/ runs end to end).

use std::process::Command;
use std::time::{Duration, Instant};

#[test]
fn bad_command_lines_exit_2_and_an_absent_learner_is_given_up_on() {
    let exe = env!("CARGO_BIN_EXE_actor");
    for args in [&[][..], &["--bogus"], &["--learner"], &["--learner", "http://127.0.0.1:1", "--give-up-after-s", "-3"]] {
        let out = Command::new(exe).args(args).output().unwrap();
        assert_eq!(out.status.code(), Some(2), "{args:?}");
    }
    let out = Command::new(exe).args(["--learner", "not a url"]).output().unwrap();
    assert_eq!(out.status.code(), Some(1));
    // Nothing listens on port 1: retries with backoff, then gives up.
    let t = Instant::now();
    let out = Command::new(exe).args(["--learner", "http://127.0.0.1:1", "--give-up-after-s", "1", "--max-backoff-s", "0.2"]).output().unwrap();
    assert_eq!(out.status.code(), Some(1), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(t.elapsed() < Duration::from_secs(20));
    assert!(String::from_utf8_lossy(&out.stderr).contains("could not reach the learner"));
}
