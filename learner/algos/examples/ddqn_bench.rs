//! DDQN gradient steps per second for a [256, 256] ReLU Q-network on CartPole-sized inputs
//! (4 observations, 2 actions) at batch 64 and 128:
//! `cargo run --release -p devvfs-learner --example ddqn_bench -- [steps]`.

use devvfs_core::Space;
use devvfs_algos::ddqn::{Ddqn, DdqnConfig, QNetworkConfig};
use devvfs_core::Transition;
use devvfs_nets::{Activation, Rng};

fn main() -> anyhow::Result<()> {
    let steps: usize = std::env::args().nth(1).map(|s| s.parse()).transpose()?.unwrap_or(2000);
    for batch in [64usize, 128] {
        let cfg = DdqnConfig {
            network: QNetworkConfig { hidden: vec![256, 256], activation: Activation::Relu, init: Default::default() },
            batch_size: batch,
            replay_buffer_size: 10_000,
            learning_starts: 0,
            train_frequency: 1_000_000,
            updates_per_option: steps,
            learning_rate: 1e-4,
            ..DdqnConfig::default()
        };
        let obs = Space::Box { low: vec![-1.0; 4], high: vec![1.0; 4] };
        let mut q = Ddqn::new(cfg, obs, Space::Discrete { n: 2 }, 1_000_000, 0)?;
        let mut rng = Rng::new(1);
        for _ in 0..10_000 {
            let o: Vec<f32> = (0..4).map(|_| rng.normal() as f32).collect();
            let n: Vec<f32> = (0..4).map(|_| rng.normal() as f32).collect();
            q.observe(&Transition { obs: &o, action: rng.below(2) as u32, reward: 1.0, next_obs: &n, terminated: rng.uniform() < 0.05, tau: 1 })?;
        }
        // Warm-up, then timed.
        q.config.updates_per_option = 50;
        q.update()?;
        q.config.updates_per_option = steps;
        let t0 = std::time::Instant::now();
        let s = q.update()?;
        let dt = t0.elapsed().as_secs_f64();
        println!("batch {batch:4}: {:.0} gradient steps/s ({:.0} us each, {} steps, loss {:.4})", steps as f64 / dt, dt * 1e6 / steps as f64, s.grad_steps, s.loss);
    }
    Ok(())
}
