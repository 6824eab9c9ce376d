//! Proof that PPO learns: seeded runs that must solve CartPole-v1 (discrete) and Pendulum-v1
//! (continuous) to Gymnasium's / the usual thresholds, with the presets in `devvfs_algos::presets`.

use devvfs_envs::classic_control::{CartPole, Pendulum};
use devvfs_envs::{Env, EnvError};
use devvfs_algos::presets;
use devvfs_algos::runner::{evaluate, Trainer};

fn cartpole() -> Result<Box<dyn Env>, EnvError> {
    Ok(Box::new(CartPole::make()))
}
fn pendulum() -> Result<Box<dyn Env>, EnvError> {
    Ok(Box::new(Pendulum::make()))
}

#[test]
fn ppo_discrete_solves_cartpole() {
    let t0 = std::time::Instant::now();
    let (ppo, run) = presets::cartpole(1);
    let mut trainer = Trainer::new(cartpole, ppo, run).unwrap();
    trainer.run(0, |_| {}).unwrap();
    let returns = evaluate(&trainer.ppo.policy(), trainer.collector.obs_norm(), cartpole, 20, 10_000).unwrap();
    let mean = returns.iter().sum::<f64>() / returns.len() as f64;
    eprintln!("CartPole-v1: mean return {mean:.1} over {} evaluation episodes after {:.1}s", returns.len(), t0.elapsed().as_secs_f64());
    assert!(mean >= 475.0, "mean return {mean} < 475: {returns:?}");
}

#[test]
fn ppo_continuous_solves_pendulum() {
    let t0 = std::time::Instant::now();
    let (ppo, run) = presets::pendulum(1);
    let mut trainer = Trainer::new(pendulum, ppo, run).unwrap();
    trainer.run(0, |_| {}).unwrap();
    let returns = evaluate(&trainer.ppo.policy(), trainer.collector.obs_norm(), pendulum, 20, 10_000).unwrap();
    let mean = returns.iter().sum::<f64>() / returns.len() as f64;
    eprintln!("Pendulum-v1: mean return {mean:.1} over {} evaluation episodes after {:.1}s", returns.len(), t0.elapsed().as_secs_f64());
    assert!(mean >= -200.0, "mean return {mean} < -200: {returns:?}");
}
