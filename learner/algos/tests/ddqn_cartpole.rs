//! DDQN on CartPole-v1: the CI proof that the learner solves it (greedy mean return >= 475
//! over 20 episodes after 5e4 steps with the SB3-Zoo-derived preset), and that a trainer
//! resumed from a checkpoint continues exactly as the uninterrupted one.

use devvfs_envs::classic_control::CartPole;
use devvfs_envs::Env;
use devvfs_algos::ddqn::{DdqnConfig, QInit, QNetworkConfig};
use devvfs_algos::ddqn_runner::{evaluate_greedy, DdqnTrainer};
use devvfs_algos::presets;
use devvfs_sampling::RunConfig;
use devvfs_nets::{Activation, Checkpoint};

/// The seed the CI test trains.
const CI_SEED: u64 = 2;

fn make() -> Result<Box<dyn Env>, devvfs_envs::EnvError> {
    Ok(Box::new(CartPole::make()))
}

/// Trains the CI preset for `seed` and evaluates the final greedy policy on 20 episodes
/// (seeds 10000..): (mean return, returns, training seconds).
fn train_and_evaluate(seed: u64) -> (f64, Vec<f64>, f64) {
    let t0 = std::time::Instant::now();
    let (config, run) = presets::ddqn_cartpole(seed);
    let total = run.total_timesteps;
    let mut trainer = DdqnTrainer::new(make, config, run).unwrap();
    trainer.run(0, |_| {}).unwrap();
    let train_s = t0.elapsed().as_secs_f64();
    assert_eq!(trainer.steps(), total);
    assert_eq!(trainer.ddqn.state().skipped_steps, 0);
    let returns = evaluate_greedy(&trainer.ddqn.policy(), make, 20, 10_000).unwrap();
    let mean = returns.iter().sum::<f64>() / returns.len() as f64;
    eprintln!(
        "ddqn cartpole seed {seed}: trained in {train_s:.1}s ({:.0} steps/s); greedy mean {mean:.1} over {} episodes: {returns:?}",
        total as f64 / train_s,
        returns.len()
    );
    (mean, returns, train_s)
}

/// The preset (`presets::ddqn_cartpole`, Polyak target tau 0.01 per gradient step) at one fixed
/// seed. Measured greedy means of the final policy (20 episodes, seeds 10000.., 5e4 steps),
/// seeds 1-5: 488.4, 500.0, 500.0, 475.8, 500.0 (seed 1 had one 363-step episode; seed 4
/// four of 301-456). The margin is thin for seed 4, and the preset is tuned to this budget:
/// the same preset at 7.5e4 steps ended seed 4 at 88 (Q overshot 1 / (1 - gamma) = 100 while
/// the learning rate, annealed over the longer run, was still high). With the previous hard
/// target copy (every 10 transitions, so once per 128-step update) seeds 1-5 ended at 500,
/// 175, 500, 500, 500 (1 and 2 remeasured). Rerun all five with
/// `ddqn_solves_cartpole_seeds_1_to_5` (about 35 s a seed on the 2 shared cores; this test
/// about 40 s).
#[test]
fn ddqn_solves_cartpole() {
    let (mean, returns, _) = train_and_evaluate(CI_SEED);
    assert!(mean >= 475.0, "greedy mean return {mean} < 475: {returns:?}");
}

/// Seeds 1-5 (a few minutes on two cores): `cargo test --release -p devvfs-learner --test
/// ddqn_cartpole -- --ignored --nocapture`.
#[test]
#[ignore]
fn ddqn_solves_cartpole_seeds_1_to_5() {
    let means: Vec<(u64, f64)> = (1..=5).map(|seed| (seed, train_and_evaluate(seed).0)).collect();
    eprintln!("ddqn cartpole greedy means by seed: {means:?}");
    assert!(means.iter().all(|&(_, m)| m >= 475.0), "{means:?}");
}

#[test]
fn ddqn_trainer_resume_continues_exactly() {
    let config = DdqnConfig {
        network: QNetworkConfig { hidden: vec![32], activation: Activation::Relu, init: QInit::Torch },
        batch_size: 32,
        replay_buffer_size: 5_000,
        learning_starts: 200,
        train_frequency: 16,
        updates_per_option: 4,
        target_sync_period: 100,
        ..DdqnConfig::default()
    };
    let run = RunConfig { num_envs: 2, total_timesteps: 3_000, seed: 7, ..RunConfig::default() };
    let mut a = DdqnTrainer::new(make, config, run).unwrap();
    while a.steps() < 1_500 {
        a.step().unwrap();
    }
    let dir = std::env::temp_dir().join(format!("devvfs-ddqn-trainer-ck-{}", std::process::id()));
    a.checkpoint(true).unwrap().save(&dir).unwrap();
    let mut b = DdqnTrainer::resume(make, &Checkpoint::load(&dir).unwrap()).unwrap();
    assert_eq!(b.collector_state(), a.collector_state());
    assert_eq!(b.ddqn.epsilon(), a.ddqn.epsilon());
    a.run(0, |_| {}).unwrap();
    b.run(0, |_| {}).unwrap();
    assert_eq!(a.ddqn.params(), b.ddqn.params());
    assert_eq!(a.ddqn.target_params(), b.ddqn.target_params());
    assert_eq!(a.ddqn.state(), b.ddqn.state());
    assert_eq!(a.collector_state(), b.collector_state());
    assert!(a.ddqn.state().grad_steps > 0 && a.episodes() > 0);
    let _ = std::fs::remove_dir_all(&dir);
}
