//! Benchmark of the learning core (not a test): PPO update throughput and policy inference
//! latency for the thesis's network sizes, fast tanh vs burn's tanh, and, for the LunarLander
//! skill configuration, one PPO update vs collecting its rollout. Run on one core:
//! `taskset -c 0 cargo run --release -p devvfs-learner --bin devvfs-bench-learning-core`.
//! Flags: [`Cli`] (`devvfs-bench-learning-core --help`).

use std::time::Instant;

use clap::{Parser, ValueEnum};
use devvfs_envs::registry;
use devvfs_sampling::{Collector, RunConfig};
use devvfs_algos::{Ppo, PpoConfig};
use devvfs_core::Rollout;
use devvfs_nets::burn::tensor::{activation, Tensor, TensorData};
use devvfs_nets::{activation::fast_tanh, Actions, Rng};
use devvfs_core::Space;

fn median(mut xs: Vec<f64>) -> f64 {
    xs.sort_by(|a, b| a.partial_cmp(b).unwrap());
    xs[xs.len() / 2]
}

fn synthetic_rollout(obs_dim: usize, action: &Space, n: usize, rng: &mut Rng) -> Rollout {
    let f = |rng: &mut Rng, k: usize| (0..k).map(|_| rng.normal() as f32).collect::<Vec<_>>();
    let actions = match action {
        Space::Discrete { n: na } => Actions::Discrete((0..n).map(|_| rng.below(*na as usize) as u32).collect()),
        Space::Box { low, .. } => Actions::Continuous(f(rng, n * low.len())),
    };
    Rollout {
        num_envs: 1,
        num_steps: n,
        obs_dim,
        obs: f(rng, n * obs_dim),
        actions,
        log_probs: (0..n).map(|_| -1.0 - rng.uniform() as f32).collect(),
        values: f(rng, n),
        rewards: f(rng, n),
        terminated: (0..n).map(|i| i % 200 == 199).collect(),
        truncated: vec![false; n],
        truncation_values: vec![0.0; n],
        last_values: vec![0.0],
        policy_version: 0,
    }
}

/// Benchmark of the learning core: PPO update throughput and inference latency for the
/// thesis's network sizes, fast tanh vs burn's, and one LunarLander skill update vs collecting
/// its rollout. Prints Markdown tables.
#[derive(Parser)]
#[command(name = "devvfs-bench-learning-core", version)]
struct Cli {
    /// Run only this section (lunar-only: the LunarLander update vs collection, for profiling)
    #[arg(value_enum)]
    only: Option<Section>,
    /// Timed LunarLander update-and-collect repetitions (the first is a warm-up)
    #[arg(long, value_name = "N", env = "LUNAR_REPS", default_value_t = 6)]
    lunar_reps: u64,
}

#[derive(Clone, Copy, Debug, PartialEq, ValueEnum)]
enum Section {
    LunarOnly,
}

fn main() -> anyhow::Result<()> {
    let cli = Cli::parse();
    if cli.only != Some(Section::LunarOnly) {
        networks()?;
    }
    lunar(cli.lunar_reps)
}

fn networks() -> anyhow::Result<()> {
    println!("## Network sizes (thesis Tables C.1, D.1, E.1, E.4)\n");
    println!("| network | obs | action | PPO update samples/s (1024 x 5 epochs, minibatch 64) | per gradient step | act batch 1 | act batch 64 | act batch 1024 |");
    println!("|---|---|---|---|---|---|---|---|");
    let cases: Vec<(&str, usize, Space, PpoConfig)> = vec![
        ("LunarLander skill [32,32] tanh", 8, Space::Discrete { n: 4 }, PpoConfig::lunar_lander_skill()),
        ("BipedalWalker skill [64,64] tanh", 24, Space::Box { low: vec![-1.0; 4], high: vec![1.0; 4] }, PpoConfig::bipedal_walker_skill()),
        ("Humanoid skill base [256] + goal [32] tanh", 376 + 3, Space::Box { low: vec![-0.4; 17], high: vec![0.4; 17] }, PpoConfig::humanoid_skill(3)),
        ("Humanoid baseline [256,256] tanh", 376, Space::Box { low: vec![-0.4; 17], high: vec![0.4; 17] }, PpoConfig::humanoid_baseline()),
    ];
    for (name, obs_dim, action, mut cfg) in cases {
        cfg.rollout_length = 1024;
        cfg.ppo_epochs = 5;
        cfg.minibatch_size = 64;
        let obs_space = Space::Box { low: vec![f32::NEG_INFINITY; obs_dim], high: vec![f32::INFINITY; obs_dim] };
        let mut ppo = Ppo::new(cfg, obs_space, action.clone(), 0)?;
        let mut rng = Rng::new(1);
        let rollout = synthetic_rollout(obs_dim, &action, 1024, &mut rng);
        ppo.update(&rollout)?; // warm-up
        let mut times = vec![];
        for _ in 0..3 {
            let t = Instant::now();
            let s = ppo.update(&rollout)?;
            times.push(t.elapsed().as_secs_f64() / s.grad_steps as f64 * 80.0);
        }
        let upd = median(times);
        let policy = ppo.policy();
        let dev = devvfs_nets::inference_device();
        let mut act = vec![];
        for rows in [1usize, 64, 1024] {
            let obs: Vec<f32> = (0..rows * obs_dim).map(|_| rng.normal() as f32).collect();
            let reps = (20_000 / rows).clamp(20, 5000);
            for _ in 0..reps / 10 {
                policy.act(&obs, &mut rng, false, true, &dev)?;
            }
            let t = Instant::now();
            for _ in 0..reps {
                policy.act(&obs, &mut rng, false, true, &dev)?;
            }
            act.push(t.elapsed().as_secs_f64() / reps as f64 * 1e6);
        }
        println!(
            "| {name} | {obs_dim} | {} | {:.0} | {:.0} µs | {:.1} µs | {:.1} µs | {:.0} µs |",
            match &action { Space::Discrete { n } => format!("Discrete({n})"), Space::Box { low, .. } => format!("Box({})", low.len()) },
            1024.0 * 5.0 / upd,
            upd / 80.0 * 1e6,
            act[0],
            act[1],
            act[2]
        );
    }

    println!("\n## tanh on flex (forward + backward, autodiff, 64 x 64 elements)\n");
    let dev = devvfs_nets::training_device();
    let xs: Vec<f32> = (0..4096).map(|i| (i as f32 * 0.01).sin() * 3.0).collect();
    for (label, fast) in [("burn tanh", false), ("2*sigmoid(2x)-1", true)] {
        let reps = 2000;
        let t = Instant::now();
        for _ in 0..reps {
            let x = Tensor::<2>::from_data(TensorData::new(xs.clone(), [64, 64]), &dev).require_grad();
            let y = if fast { fast_tanh(x.clone()) } else { activation::tanh(x.clone()) };
            let g = y.sum().backward();
            let _ = x.grad(&g);
        }
        println!("- {label}: {:.2} µs per 4096-element forward+backward", t.elapsed().as_secs_f64() / reps as f64 * 1e6);
    }
    Ok(())
}

fn lunar(reps: u64) -> anyhow::Result<()> {
    println!("\n## LunarLander skill configuration (Table C.1): one update vs collecting its rollout\n");
    let cfg = PpoConfig::lunar_lander_skill();
    let run = RunConfig { num_envs: 1, seed: 0, ..RunConfig::default() };
    let mut collector = Collector::new(|| registry::make("LunarLander-v3"), run, cfg.gamma)?;
    let mut ppo = Ppo::new(cfg.clone(), collector.observation_space(), collector.action_space(), 0)?;
    let (mut collect_t, mut update_t) = (vec![], vec![]);
    for i in 0..reps {
        let policy = ppo.policy();
        let t = Instant::now();
        let rollout = collector.collect(&policy, cfg.rollout_length, i)?;
        let c = t.elapsed().as_secs_f64();
        let t = Instant::now();
        ppo.update(&rollout)?;
        let u = t.elapsed().as_secs_f64();
        if i > 0 {
            collect_t.push(c);
            update_t.push(u);
        }
    }
    let (c, u) = (median(collect_t), median(update_t));
    println!("- collect 1024 steps (1 env, batch-1 inference of actor and critic, env stepping): {:.1} ms", c * 1e3);
    println!("- one PPO update (5 epochs x 16 minibatches of 64): {:.1} ms", u * 1e3);
    println!("- update / collection: {:.2} ({})", u / c, if u < c { "update faster" } else { "update SLOWER" });
    println!("- whole training loop: {:.0} env steps/s", 1024.0 / (c + u));
    Ok(())
}
