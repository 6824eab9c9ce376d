//! Trains DDQN on CartPole-v1 with the CI preset and evaluates it greedily:
//! `cargo run --release -p devvfs-learner --example ddqn_cartpole -- [seed] [timesteps]`;
//! overrides for tuning: `DDQN_JSON='{"learning_rate": 1e-3}' RUN_JSON='{"num_envs": 1}'`.

use devvfs_envs::classic_control::CartPole;
use devvfs_envs::Env;
use devvfs_algos::ddqn_runner::{evaluate_greedy, DdqnTrainer};
use devvfs_algos::presets;

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().collect();
    let seed: u64 = args.get(1).map(|s| s.parse()).transpose()?.unwrap_or(1);
    let make = || Ok(Box::new(CartPole::make()) as Box<dyn Env>);
    let (ddqn, run) = presets::ddqn_cartpole(seed);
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
    let ddqn = serde_json::from_value(merge(serde_json::to_value(&ddqn)?, "DDQN_JSON")?)?;
    let mut run: devvfs_sampling::RunConfig = serde_json::from_value(merge(serde_json::to_value(&run)?, "RUN_JSON")?)?;
    if let Some(t) = args.get(2) {
        run.total_timesteps = t.parse()?;
    }
    let t0 = std::time::Instant::now();
    let mut trainer = DdqnTrainer::new(make, ddqn, run)?;
    let eval_every: u64 = std::env::var("EVAL_EVERY").ok().and_then(|s| s.parse().ok()).unwrap_or(0);
    let mut last_eval = 0;
    while !trainer.done() {
        let p = trainer.step()?;
        if eval_every > 0 && p.update >= last_eval + eval_every {
            last_eval = p.update;
            let r = evaluate_greedy(&trainer.ddqn.policy(), make, 5, 20_000 + p.update)?;
            println!("  eval at update {} (steps {}): {:.1} {:?}", p.update, p.steps, r.iter().sum::<f64>() / r.len() as f64, r);
        }
        if p.update % 10 != 0 && !trainer.done() {
            continue;
        }
        println!(
            "{:7.2}s update {:4} steps {:7} eps {:.3} mean_return {:7.1} loss {:.4} q {:.2} y {:.2} gn {:.2} skipped {}",
            t0.elapsed().as_secs_f64(), p.update, p.steps, p.epsilon, p.mean_return.unwrap_or(f64::NAN), p.stats.loss, p.stats.q_mean, p.stats.target_mean, p.stats.grad_norm, p.stats.skipped_steps
        );
    }
    let train_s = t0.elapsed().as_secs_f64();
    let returns = evaluate_greedy(&trainer.ddqn.policy(), make, 20, 10_000)?;
    let mean = returns.iter().sum::<f64>() / returns.len() as f64;
    println!(
        "train {train_s:.1}s ({:.0} steps/s, {} grad steps); eval mean {mean:.1} over {} episodes: {returns:?}",
        trainer.steps() as f64 / train_s,
        trainer.ddqn.state().grad_steps,
        returns.len()
    );
    Ok(())
}
