//! Benchmark (not a test): environment steps per second on one core, single and batched, and
//! the physics engine alone with the same settings (timed at the engine call on the same
//! random-policy trajectory). Prints one JSON line per measurement; run
//! through scripts/bench/envs.sh, which pins it to one core beside Gymnasium and EnvPool.
//!
//! usage: devvfs-bench-envs [--seconds S] [--batch N] [ENV_ID ...]

use anyhow::Result;
use clap::Parser;
use devvfs_envs::registry::{self, ENV_IDS};
use devvfs_envs::rng::NumpyRng;
use devvfs_envs::{Action, BatchActions, Space, VecEnv};
use std::time::Instant;

/// Random actions drawn up front (uniform within the action space), reused cyclically.
enum ActionPool {
    Discrete(Vec<u32>),
    Continuous { values: Vec<f32>, dim: usize },
}

impl ActionPool {
    fn new(space: &Space, count: usize, seed: u64) -> Self {
        let mut rng = NumpyRng::from_seed(seed);
        match space {
            Space::Discrete { n } => ActionPool::Discrete((0..count).map(|_| rng.integers(0, *n as i64) as u32).collect()),
            Space::Box { low, high } => ActionPool::Continuous {
                values: (0..count)
                    .flat_map(|_| low.iter().zip(high).map(|(&l, &h)| rng.uniform(l as f64, h as f64) as f32).collect::<Vec<_>>())
                    .collect(),
                dim: low.len(),
            },
        }
    }
    fn len(&self) -> usize {
        match self {
            ActionPool::Discrete(a) => a.len(),
            ActionPool::Continuous { values, dim } => values.len() / dim,
        }
    }
    fn get(&self, i: usize) -> Action<'_> {
        match self {
            ActionPool::Discrete(a) => Action::Discrete(a[i]),
            ActionPool::Continuous { values, dim } => Action::Continuous(&values[i * dim..(i + 1) * dim]),
        }
    }
    /// `n` consecutive actions starting at `i` (which must leave room for them).
    fn batch(&self, i: usize, n: usize) -> BatchActions<'_> {
        match self {
            ActionPool::Discrete(a) => BatchActions::Discrete(&a[i..i + n]),
            ActionPool::Continuous { values, dim } => BatchActions::Continuous(&values[i * dim..(i + n) * dim]),
        }
    }
}

fn report(env_id: &str, mode: &str, steps: u64, seconds: f64, extra: &str) {
    println!(
        "{{\"impl\": \"devvfs\", \"env_id\": \"{env_id}\", \"mode\": \"{mode}\", \"steps_per_s\": {:.1}, \"steps\": {steps}{extra}}}",
        steps as f64 / seconds
    );
}

/// One environment, random actions, auto-reset. With `time_physics`, the engine call inside
/// each step is timed as well, and the engine-alone rate is steps / time inside the engine:
/// the same trajectory, the same world, Gymnasium's iteration counts.
fn single(env_id: &str, seconds: f64, time_physics: bool) -> Result<()> {
    let mut env = registry::make(env_id)?;
    if time_physics {
        match env.physics_clock() {
            Some(clock) => clock.enable(),
            None => return Ok(()),
        }
    }
    let pool = ActionPool::new(env.action_space(), 4096, 0);
    let mut obs = vec![0f32; env.observation_space().flat_dim()];
    env.reset(Some(0), &mut obs)?;
    let (mut steps, mut episodes) = (0u64, 0u64);
    let t0 = Instant::now();
    loop {
        for i in 0..pool.len() {
            let s = env.step(pool.get(i), &mut obs)?;
            if s.terminated || s.truncated {
                env.reset(None, &mut obs)?;
                episodes += 1;
            }
        }
        steps += pool.len() as u64;
        if t0.elapsed().as_secs_f64() >= seconds {
            break;
        }
    }
    let elapsed = t0.elapsed().as_secs_f64();
    if time_physics {
        let inside = env.physics_clock().map(|c| c.total().as_secs_f64()).unwrap_or(elapsed);
        report(env_id, "engine alone", steps, inside, &format!(", \"engine_share\": {:.3}", inside / elapsed));
    } else {
        let mean_len = steps as f64 / episodes.max(1) as f64;
        report(env_id, "single", steps, elapsed, &format!(", \"mean_episode_len\": {mean_len:.1}"));
    }
    Ok(())
}

fn batched(env_id: &str, n: usize, seconds: f64) -> Result<()> {
    let mut venv = VecEnv::from_fn(n, || registry::make(env_id))?;
    let pool = ActionPool::new(venv.action_space(), n * 64, 1);
    venv.reset(Some(0))?;
    let mut steps = 0u64;
    let t0 = Instant::now();
    loop {
        for chunk in 0..64 {
            venv.step(pool.batch(chunk * n, n))?;
        }
        steps += 64 * n as u64;
        if t0.elapsed().as_secs_f64() >= seconds {
            break;
        }
    }
    report(env_id, &format!("{n} envs"), steps, t0.elapsed().as_secs_f64(), "");
    Ok(())
}

/// Environment steps per second on one core, single and batched, and the physics engine alone;
/// one JSON line per measurement.
#[derive(Parser)]
#[command(name = "devvfs-bench-envs", version)]
struct Cli {
    /// Seconds each measurement runs
    #[arg(long, value_name = "S", default_value_t = 3.0)]
    seconds: f64,
    /// Environments stepped together in the batched measurement
    #[arg(long, value_name = "N", default_value_t = 64)]
    batch: usize,
    /// The environments (default: all)
    #[arg(value_name = "ENV_ID", value_parser = devvfs_envs::cli::env_id())]
    ids: Vec<String>,
}

fn main() -> Result<()> {
    let Cli { seconds, batch, mut ids } = Cli::parse();
    if ids.is_empty() {
        ids = ENV_IDS.iter().map(|s| s.to_string()).collect();
    }
    for id in &ids {
        single(id, seconds, false)?;
        batched(id, batch, seconds)?;
        single(id, seconds, true)?;
    }
    Ok(())
}
