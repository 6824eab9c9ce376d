//! Benchmark of the learning core (not a test): PPO update throughput and policy inference
//! latency for the thesis's network sizes, fast tanh vs burn's tanh, and, for the LunarLander
//! skill configuration, one PPO update vs collecting its rollout; `humanoid-ceiling`: a
//! Humanoid skill's speed limit on this machine (physics, acting, the update's FLOPs at a
//! plain SGEMM's rate) beside its measured training loop. Run on one core:
//! `taskset -c 0 cargo run --release -p devvfs-learner --bin devvfs-bench-learning-core`.
//! Flags: [`Cli`] (`devvfs-bench-learning-core --help`).

use std::time::Instant;

use anyhow::Context;
use clap::{Parser, ValueEnum};
use devvfs_envs::registry;
use devvfs_sampling::{Collector, RunConfig};
use devvfs_algos::{Ppo, PpoConfig};
use devvfs_learner::synthetic::synthetic_rollout;
use devvfs_nets::burn::tensor::{activation, Tensor, TensorData};
use devvfs_nets::{activation::fast_tanh, Actions, Rng};
use devvfs_core::Space;

fn median(mut xs: Vec<f64>) -> f64 {
    xs.sort_by(|a, b| a.partial_cmp(b).unwrap());
    xs[xs.len() / 2]
}

/// Benchmark of the learning core: PPO update throughput and inference latency for the
/// thesis's network sizes, fast tanh vs burn's, and one LunarLander skill update vs collecting
/// its rollout. Prints Markdown tables.
#[derive(Parser)]
#[command(name = "devvfs-bench-learning-core", version)]
struct Cli {
    /// Run only this section (lunar-only: the LunarLander update vs collection, for profiling; humanoid-ceiling: the Humanoid skill's speed limit and its training loop)
    #[arg(value_enum)]
    only: Option<Section>,
    /// Timed LunarLander update-and-collect repetitions (the first is a warm-up)
    #[arg(long, value_name = "N", env = "LUNAR_REPS", default_value_t = 6)]
    lunar_reps: u64,
    /// humanoid-ceiling: also give the ceiling at this SGEMM rate (GFLOP/s; e.g. numpy/OpenBLAS's on the same shape, scripts/bench/humanoid_ceiling.sh measures it)
    #[arg(long, value_name = "GFLOPS")]
    peak_gflops: Option<f64>,
}

#[derive(Clone, Copy, Debug, PartialEq, ValueEnum)]
enum Section {
    LunarOnly,
    HumanoidCeiling,
}

fn main() -> anyhow::Result<()> {
    let cli = Cli::parse();
    if cli.only == Some(Section::HumanoidCeiling) {
        return humanoid_ceiling(cli.lunar_reps, cli.peak_gflops);
    }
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

/// Mean seconds per call of `f` over `reps` calls, after `reps / 10` warm-up calls.
fn per_call(reps: usize, mut f: impl FnMut() -> anyhow::Result<()>) -> anyhow::Result<f64> {
    for _ in 0..reps / 10 {
        f()?;
    }
    let t = Instant::now();
    for _ in 0..reps {
        f()?;
    }
    Ok(t.elapsed().as_secs_f64() / reps as f64)
}

/// Issue 12, item 7: what bounds a Humanoid skill's training here, all in one run on one
/// thread. The real task (kneel-to-lunge, Table E.1, normalisation as trained) runs `reps`
/// rollouts of 1024 steps and updates (the first a warm-up): the in-process training loop's
/// rate. Then, separately, the environment alone (the last rollout's actions, clipped), batch-1
/// acting, and a plain matmul of the first layer's shape (64 x 376 @ 376 x 256) on the same
/// backend; the update's FLOPs are counted as 6 per weight per sample-epoch (forward 2,
/// backward 4). Ceiling = 1 / (env step + act + update FLOPs at the matmul's rate).
fn humanoid_ceiling(reps: u64, peak_gflops: Option<f64>) -> anyhow::Result<()> {
    let env_id = "Humanoid-KneelToLunge-v0";
    println!("## Humanoid skill speed limit ({env_id}, Table E.1, 1 env)\n");
    let cfg = devvfs_algos::presets::ppo_table("E.1", registry::goal_dim(env_id)).context("Table E.1")?;
    let run = RunConfig { num_envs: 1, seed: 0, normalize_obs: true, normalize_reward: true, ..RunConfig::default() };
    let mut collector = Collector::new(|| registry::make(env_id), run, cfg.gamma)?;
    let mut ppo = Ppo::new(cfg.clone(), collector.observation_space(), collector.action_space(), 0)?;
    let n = cfg.rollout_length;
    let (mut collect_t, mut update_t, mut last) = (vec![], vec![], None);
    for i in 0..reps.max(2) {
        let policy = ppo.policy();
        let t = Instant::now();
        let rollout = collector.collect(&policy, n, i)?;
        let c = t.elapsed().as_secs_f64();
        let t = Instant::now();
        ppo.update(&rollout)?;
        let u = t.elapsed().as_secs_f64();
        if i > 0 {
            collect_t.push(c / n as f64);
            update_t.push(u / n as f64);
        }
        last = Some(rollout);
    }
    let (collect, update) = (median(collect_t), median(update_t));
    let rollout = last.context("no rollout")?;

    // The environment alone, on the policy's own action distribution.
    let mut env = registry::make(env_id)?;
    let (low, high) = match env.action_space() {
        Space::Box { low, high } => (low.clone(), high.clone()),
        other => anyhow::bail!("{env_id}: continuous actions expected, got {other:?}"),
    };
    let Actions::Continuous(actions) = &rollout.actions else { anyhow::bail!("continuous actions expected") };
    let dim = low.len();
    let mut obs = vec![0.0f32; env.observation_space().flat_dim()];
    env.reset(Some(0), &mut obs)?;
    let mut a = vec![0.0f32; dim];
    let mut k = 0usize;
    let physics = per_call(3 * n, || {
        for j in 0..dim {
            a[j] = actions[(k % n) * dim + j].clamp(low[j], high[j]);
        }
        k += 1;
        let s = env.step(devvfs_envs::Action::Continuous(&a), &mut obs)?;
        if s.terminated || s.truncated {
            env.reset(None, &mut obs)?;
        }
        Ok(())
    })?;

    // Batch-1 acting, as the collector does it.
    let policy = ppo.policy();
    let dev = devvfs_nets::inference_device();
    let mut rng = Rng::new(2);
    let act_obs: Vec<f32> = rollout.obs[..rollout.obs_dim].to_vec();
    let act = per_call(5000, || {
        policy.act(&act_obs, &mut rng, false, true, &dev)?;
        Ok(())
    })?;

    // The update's arithmetic and a plain SGEMM of the first layer's shape.
    let weights: usize = ppo.param_infos().iter().filter(|i| i.shape.len() == 2).map(|i| i.shape.iter().product::<usize>()).sum();
    let flops_per_step = 6.0 * weights as f64 * cfg.ppo_epochs as f64;
    let tdev = devvfs_nets::training_device();
    let (m, kk, nn) = (64usize, 376usize, 256usize);
    let x = Tensor::<2>::from_data(TensorData::new((0..m * kk).map(|i| (i as f32 * 0.37).sin()).collect::<Vec<f32>>(), [m, kk]), &tdev);
    let w = Tensor::<2>::from_data(TensorData::new((0..kk * nn).map(|i| (i as f32 * 0.11).cos() * 0.05).collect::<Vec<f32>>(), [kk, nn]), &tdev);
    let gemm = per_call(2000, || {
        let _ = x.clone().matmul(w.clone()).into_data();
        Ok(())
    })?;
    let gemm_flops = 2.0 * (m * kk * nn) as f64 / gemm;
    let learn_at_peak = flops_per_step / gemm_flops;
    let ceiling = 1.0 / (physics + act + learn_at_peak);
    let measured = 1.0 / (collect + update);

    println!("| per env step | time | note |");
    println!("|---|---|---|");
    println!("| environment alone (the policy's actions) | {:.0} µs | {:.0} env steps/s |", physics * 1e6, 1.0 / physics);
    println!("| acting (batch 1: actor + critic forward, sampling) | {:.0} µs | |", act * 1e6);
    println!("| collection as trained (env + acting + normalisation + bookkeeping) | {:.0} µs | overhead over env + act: {:.0} µs |", collect * 1e6, (collect - physics - act) * 1e6);
    println!("| PPO update ({} epochs, minibatch {}) | {:.0} µs | {:.2} MFLOP per env step at {:.1} GFLOP/s sustained |", cfg.ppo_epochs, cfg.minibatch_size, update * 1e6, flops_per_step / 1e6, flops_per_step / update / 1e9);
    println!("| the update's FLOPs at the plain SGEMM's rate | {:.0} µs | SGEMM {m}x{kk} @ {kk}x{nn}: {:.1} GFLOP/s |", learn_at_peak * 1e6, gemm_flops / 1e9);
    println!();
    println!("- ceiling (one thread: env + act + update FLOPs at SGEMM rate): {:.0} env steps/s", ceiling);
    println!("- ceiling with collection and learning overlapped on 2 cores: {:.0} env steps/s", 1.0 / (physics + act).max(learn_at_peak));
    println!("- measured training loop (collect + update, one thread): {:.0} env steps/s = {:.2} x the one-thread ceiling", measured, measured / ceiling);
    if let Some(g) = peak_gflops.filter(|g| *g > 0.0) {
        let at = 1.0 / (physics + act + flops_per_step / (g * 1e9));
        println!("- at {g:.1} GFLOP/s (given): update {:.0} µs per env step, ceiling {at:.0} env steps/s; the loop = {:.2} x it", flops_per_step / (g * 1e9) * 1e6, measured / at);
    }
    println!("- weights: {weights} ({} tensors)", ppo.param_infos().len());
    Ok(())
}
