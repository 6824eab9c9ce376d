//! Trains PPO on CartPole-v1 or Pendulum-v1 with the CI presets and evaluates it:
//! `cargo run --release -p devvfs-learner --example classic -- cartpole|pendulum [seed] [timesteps]`.

use devvfs_envs::classic_control::{CartPole, Pendulum};
use devvfs_envs::Env;
use devvfs_algos::presets;
use devvfs_algos::runner::{evaluate, Trainer};

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().collect();
    let which = args.get(1).map(String::as_str).unwrap_or("cartpole");
    let seed: u64 = args.get(2).map(|s| s.parse()).transpose()?.unwrap_or(1);
    let make: fn() -> Result<Box<dyn Env>, _> = match which {
        "cartpole" => || Ok(Box::new(CartPole::make()) as Box<dyn Env>),
        _ => || Ok(Box::new(Pendulum::make()) as Box<dyn Env>),
    };
    let (ppo, mut run) = if which == "cartpole" { presets::cartpole(seed) } else { presets::pendulum(seed) };
    // Overrides for tuning: PPO_JSON='{"actor_learning_rate": 3e-4}' RUN_JSON='{"num_envs": 8}'.
    let merge = |base: serde_json::Value, var: &str| -> anyhow::Result<serde_json::Value> {
        let mut base = base;
        if let Ok(s) = std::env::var(var) {
            let over: serde_json::Value = serde_json::from_str(&s)?;
            for (k, v) in over.as_object().into_iter().flatten() {
                base[k] = v.clone();
            }
        }
        Ok(base)
    };
    let ppo = serde_json::from_value(merge(serde_json::to_value(&ppo)?, "PPO_JSON")?)?;
    run = serde_json::from_value(merge(serde_json::to_value(&run)?, "RUN_JSON")?)?;
    if let Some(t) = args.get(3) {
        run.total_timesteps = t.parse()?;
    }
    let t0 = std::time::Instant::now();
    let mut trainer = Trainer::new(make, ppo, run)?;
    let every = (trainer.total_updates() / 20).max(1);
    trainer.run(every, |p| {
        println!(
            "{:7.2}s update {:4} steps {:7} mean_return {:8.1} kl {:.4} ent {:.3} vloss {:.3} ev {:.2}",
            t0.elapsed().as_secs_f64(), p.update, p.steps, p.mean_return.unwrap_or(f64::NAN), p.stats.approx_kl, p.stats.entropy, p.stats.value_loss, p.stats.explained_variance
        )
    })?;
    let returns: Vec<f64> = evaluate(&trainer.ppo.policy(), trainer.collector.obs_norm(), make, 20, 10_000)?.iter().map(|e| e.total_reward).collect();
    let mean = returns.iter().sum::<f64>() / returns.len() as f64;
    println!("train {:.1}s; eval mean {mean:.1} over {} episodes: {returns:?}", t0.elapsed().as_secs_f64(), returns.len());
    Ok(())
}
