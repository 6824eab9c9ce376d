//! Every binary's `--help` (clap): exit 0, and the help line of each key flag shows its default
//! (or, where the default is computed, says what it is) and the thesis's name where it has one.

use std::process::Command;

use devvfs_e2e::bin;

/// `NAME ARGS... --help` exits 0, and for each `(flag, text)` the help line of `flag` contains
/// `text`.
fn assert_help(name: &str, args: &[&str], flags: &[(&str, &str)]) {
    let out = Command::new(bin(name)).args(args).arg("--help").output().unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{name} {args:?} --help: {:?}\n{}", out.status, String::from_utf8_lossy(&out.stderr));
    for (flag, want) in flags {
        let line = text.lines().find(|l| l.trim_start().starts_with(&format!("{flag} "))).unwrap_or_else(|| panic!("{name} {args:?} --help names no {flag}:\n{text}"));
        assert!(line.contains(want), "{name} {args:?} --help: the line of {flag} says no {want:?}:\n{line}");
    }
}

#[test]
fn learner_and_actor() {
    assert_help(
        "learner",
        &[],
        &[
            ("--steps", "default: the preset's total_timesteps"),
            ("--seed", "[default: 0]"),
            ("--listen", "[default: 127.0.0.1:50051]"),
            ("--checkpoint-every", "[default: 10]"),
            ("--actor-timeout-s", "[default: 10]"),
            ("--min-actors", "[default: 1]"),
            ("--max-actors", "[default: 64]"),
            ("--algo", "[default: ppo]"),
            ("--ppo-json", "gamma"),
            ("--queue-transitions", "[default: 256]"),
            ("--push-steps", "[default: 32]"),
            ("--t-option", "T_option"),
            ("--domain", "[default: lunar_lander]"),
            ("--token-file", "DEVVFS_TOKEN"),
            ("--tls-client-ca", "--client-ca"),
        ],
    );
    assert_help(
        "actor",
        &[],
        &[
            ("--learner", "URL"),
            ("--give-up-after-s", "[default: 120]"),
            ("--max-backoff-s", "[default: 5]"),
            ("--transport", "[default: auto]"),
            ("--cache-dir", "default: $XDG_CACHE_HOME/devvfs"),
            ("--token-file", "DEVVFS_TOKEN"),
            ("--tls-ca", "PEM"),
            ("--tls-domain", "default: the URL's host"),
        ],
    );
}

#[test]
fn training_binaries() {
    assert_help(
        "devvfs-train-ppo",
        &[],
        &[
            ("--env", "LunarLander-v3"),
            ("--preset", "default: the environment's first"),
            ("--steps", "default: the preset's total_timesteps"),
            ("--seed", "[default: 0]"),
            ("--eval-episodes", "[default: 10]"),
            ("--eval-seed", "[default: 1000000]"),
            ("--report-every-s", "[default: 5]"),
            ("--checkpoint-every-s", "[default: 600]"),
            ("--ppo-json", "clip_epsilon (epsilon)"),
            ("--run-json", "RunConfig"),
        ],
    );
    assert_help(
        "devvfs-train-selector",
        &[],
        &[
            ("--skill", "NAME=DIR"),
            ("--t-option", "T_option"),
            ("--domain", "[default: lunar_lander]"),
            ("--algorithm", "[default: ddqn]"),
            ("--steps", "else 10000"),
            ("--eval-episodes", "[default: 5]"),
            ("--report-every-s", "[default: 2]"),
            ("--options-json", "gamma"),
        ],
    );
    assert_help(
        "devvfs-train-hiro",
        &[],
        &[("--preset", "[default: lunar_lander]"), ("--steps", "default: the RunConfig's total_timesteps"), ("--seed", "[default: 0]"), ("--hiro-json", "reproposal_period (C)")],
    );
}

#[test]
fn tools_and_benchmarks() {
    assert_help("devvfs-plot-curve", &[], &[("--out", "PNG"), ("--target", "dashed")]);
    assert_help("devvfs-bench-runtime", &[], &[("--steps", "[default: 16384]"), ("--broadcasts", "[default: 50]"), ("--pushes", "[default: 20]")]);
    assert_help("devvfs-bench-learning-core", &[], &[("--lunar-reps", "[env: LUNAR_REPS"), ("--lunar-reps", "[default: 6]")]);
    assert_help("devvfs-demo", &[], &[("--out", "[default: out/demo]"), ("--steps", "[default: 20000]")]);
    assert_help("devvfs-bench-envs", &[], &[("--seconds", "[default: 3]"), ("--batch", "[default: 64]")]);
    assert_help("devvfs-replay", &["record"], &[("--env", "CartPole-v1"), ("--seed", "[default: 0]"), ("--max-steps", "default")]);
    assert_help("devvfs-replay", &["replay"], &[("--frames", "[default: 8]"), ("--tolerance", "[default: 0.00001]"), ("--out", "default: FILE.replay")]);
}

#[test]
fn orchestrator() {
    assert_help("orchestrator", &[], &[("submit", "Checks a job spec"), ("serve", "daemon"), ("replay", "recording")]);
    assert_help("orchestrator", &["submit"], &[("--server", "[default: http://127.0.0.1:50061]"), ("--server", "DEVVFS_ORCHESTRATOR"), ("--token-file", "DEVVFS_TOKEN")]);
    assert_help("orchestrator", &["serve"], &[("--listen", "[default: 127.0.0.1:50061]"), ("--tls-client-ca", "--client-ca")]);
    assert_help("orchestrator", &["logs"], &[("--lines", "[default: 20]")]);
    assert_help("orchestrator", &["replay"], &[("--frames", "[default: 8]"), ("--no-video", "ffmpeg")]);
}
