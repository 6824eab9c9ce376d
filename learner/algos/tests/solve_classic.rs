//! Proof that PPO learns: seeded runs that must solve CartPole-v1 (discrete) and Pendulum-v1
//! (continuous) to Gymnasium's / the usual thresholds, with the presets in `devvfs_algos::presets`.

use devvfs_envs::classic_control::{CartPole, Pendulum};
use devvfs_envs::{Env, EnvError};
use devvfs_algos::presets;
use devvfs_algos::runner::{evaluate, Trainer};
use devvfs_algos::PpoConfig;
use devvfs_sampling::RunConfig;

fn cartpole() -> Result<Box<dyn Env>, EnvError> {
    Ok(Box::new(CartPole::make()))
}
fn pendulum() -> Result<Box<dyn Env>, EnvError> {
    Ok(Box::new(Pendulum::make()))
}

/// Trains PPO with `preset` on `make`'s environment (`id`), then checks that the mean return of
/// 20 evaluation episodes reaches `threshold`.
fn assert_ppo_solves(id: &str, make: fn() -> Result<Box<dyn Env>, EnvError>, (ppo, run): (PpoConfig, RunConfig), threshold: f64) {
    let t0 = std::time::Instant::now();
    let mut trainer = Trainer::new(make, ppo, run).unwrap();
    trainer.run(0, |_| {}).unwrap();
    let returns: Vec<f64> = evaluate(&trainer.ppo.policy(), trainer.collector.obs_norm(), make, 20, 10_000).unwrap().iter().map(|e| e.total_reward).collect();
    let mean = returns.iter().sum::<f64>() / returns.len() as f64;
    eprintln!("{id}: mean return {mean:.1} over {} evaluation episodes after {:.1}s", returns.len(), t0.elapsed().as_secs_f64());
    assert!(mean >= threshold, "mean return {mean} < {threshold}: {returns:?}");
}

#[test]
fn ppo_discrete_solves_cartpole() {
    assert_ppo_solves("CartPole-v1", cartpole, presets::cartpole(1), 475.0);
}

#[test]
fn ppo_continuous_solves_pendulum() {
    assert_ppo_solves("Pendulum-v1", pendulum, presets::pendulum(1), -200.0);
}
