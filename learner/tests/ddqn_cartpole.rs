//! DDQN on CartPole-v1: the CI proof that the learner solves it (greedy mean return >= 475
//! over 20 episodes after 5e4 steps with the SB3-Zoo-derived preset), and that a trainer
//! resumed from a checkpoint continues exactly as the uninterrupted one.

use devvfs_actor::envs::classic_control::CartPole;
use devvfs_actor::envs::Env;
use devvfs_learner::ddqn::{DdqnConfig, QInit, QNetworkConfig};
use devvfs_learner::ddqn_runner::{evaluate_greedy, presets, DdqnTrainer};
use devvfs_learner::RunConfig;
use devvfs_nets::{Activation, Checkpoint};

fn make() -> Result<Box<dyn Env>, devvfs_actor::envs::EnvError> {
    Ok(Box::new(CartPole::make()))
}

#[test]
fn ddqn_solves_cartpole() {
    let t0 = std::time::Instant::now();
    let (config, run) = presets::cartpole(1);
    let mut trainer = DdqnTrainer::new(make, config, run).unwrap();
    trainer.run(0, |_| {}).unwrap();
    let train_s = t0.elapsed().as_secs_f64();
    assert_eq!(trainer.steps(), 50_000);
    assert_eq!(trainer.ddqn.state().skipped_steps, 0);
    let returns = evaluate_greedy(&trainer.ddqn.policy(), make, 20, 10_000).unwrap();
    let mean = returns.iter().sum::<f64>() / returns.len() as f64;
    eprintln!("ddqn cartpole: trained in {train_s:.1}s ({:.0} steps/s); greedy mean {mean:.1} over {} episodes: {returns:?}", 50_000.0 / train_s, returns.len());
    assert!(mean >= 475.0, "greedy mean return {mean} < 475: {returns:?}");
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
