//! Resuming from a checkpoint continues exactly; a run is deterministic for its seed; bad
//! batches are skipped, counted, and end the run after the configured number in a row.

use devvfs_envs::classic_control::{CartPole, Pendulum};
use devvfs_envs::{Env, EnvError};
use devvfs_algos::presets;
use devvfs_algos::runner::Trainer;
use devvfs_algos::{LearnerError, PpoConfig};
use devvfs_nets::Checkpoint;

fn cartpole() -> Result<Box<dyn Env>, EnvError> {
    Ok(Box::new(CartPole::make()))
}
fn pendulum() -> Result<Box<dyn Env>, EnvError> {
    Ok(Box::new(Pendulum::make()))
}

fn small(which: &str) -> (PpoConfig, devvfs_sampling::RunConfig) {
    let (mut ppo, mut run) = if which == "cartpole" { presets::cartpole(3) } else { presets::pendulum(3) };
    ppo.rollout_length = 64;
    ppo.ppo_epochs = 2;
    ppo.minibatch_size = 32;
    run.total_timesteps = 64 * run.num_envs as u64 * 10;
    (ppo, run)
}

fn check_resume(which: &str, make: fn() -> Result<Box<dyn Env>, EnvError>) {
    let (ppo, run) = small(which);
    let mut a = Trainer::new(make, ppo, run).unwrap();
    for _ in 0..3 {
        a.step().unwrap();
    }
    let dir = std::env::temp_dir().join(format!("devvfs-resume-{which}-{}", std::process::id()));
    a.checkpoint().unwrap().save(&dir).unwrap();
    let mut b = Trainer::resume(make, &Checkpoint::load(&dir).unwrap()).unwrap();
    assert_eq!(a.ppo.params(), b.ppo.params());
    for _ in 0..2 {
        let pa = a.step().unwrap();
        let pb = b.step().unwrap();
        assert_eq!(pa.stats, pb.stats);
        assert_eq!(pa.steps, pb.steps);
        assert_eq!(a.ppo.params(), b.ppo.params(), "{which}: parameters differ after resuming");
    }
    assert_eq!(a.ppo.state(), b.ppo.state());
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn resume_continues_exactly_discrete() {
    check_resume("cartpole", cartpole);
}

#[test]
fn resume_continues_exactly_continuous_with_normalisation() {
    check_resume("pendulum", pendulum);
}

#[test]
fn same_seed_same_run() {
    let run = |seed| {
        let (ppo, mut run) = small("cartpole");
        run.seed = seed;
        let mut t = Trainer::new(cartpole, ppo, run).unwrap();
        t.step().unwrap();
        t.step().unwrap();
        t.ppo.params().to_vec()
    };
    assert_eq!(run(5), run(5));
    assert_ne!(run(5), run(6));
}

#[test]
fn non_finite_batches_are_skipped_then_fail_the_run() {
    let (mut ppo, run) = small("cartpole");
    ppo.max_consecutive_bad_updates = 3;
    let mut t = Trainer::new(cartpole, ppo, run).unwrap();
    let policy = t.ppo.policy();
    let good = t.collector.collect(&policy, 64, 0).unwrap();
    let before = t.ppo.params().to_vec();
    // NaN rewards everywhere: every gradient step is bad.
    let mut all_bad = good.clone();
    all_bad.rewards.iter_mut().for_each(|r| *r = f32::NAN);
    let err = t.ppo.update(&all_bad).unwrap_err();
    assert!(matches!(err, LearnerError::Diverged { count: 3, limit: 3 }), "{err}");
    assert_eq!(t.ppo.params(), &before[..], "a skipped step must not change the parameters");
    assert_eq!(t.ppo.state().skipped_steps, 3);
    // One NaN reward poisons the minibatches holding that episode's advantages (advantage
    // normalisation spreads it); with a high limit the update completes, skipping them.
    let mut bad = good.clone();
    bad.rewards[5] = f32::NAN;
    let mut t2 = {
        let (mut ppo, run) = small("cartpole");
        ppo.max_consecutive_bad_updates = 1000;
        Trainer::new(cartpole, ppo, run).unwrap()
    };
    let stats = t2.ppo.update(&bad).unwrap();
    assert!(stats.skipped_steps > 0);
    assert!(stats.policy_loss.is_finite());
    // A good batch afterwards trains normally and resets the consecutive count.
    let stats = t2.ppo.update(&good).unwrap();
    assert!(stats.grad_steps > 0);
    assert_eq!(t2.ppo.state().consecutive_bad, 0);
    // Malformed batches are errors, not panics.
    let mut short = good.clone();
    short.rewards.pop();
    assert!(matches!(t2.ppo.update(&short), Err(LearnerError::Rollout(_))));
}
