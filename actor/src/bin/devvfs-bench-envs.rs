//! Benchmark (not a test): environment steps per second on one core, single and batched, and
//! the physics engine alone with the same settings. Prints one JSON line per measurement; run
//! through scripts/bench/envs.sh, which pins it to one core beside Gymnasium and EnvPool.
//!
//! usage: devvfs-bench-envs [--seconds S] [--batch N] [ENV_ID ...]

use anyhow::{bail, Context, Result};
use devvfs_actor::envs::registry::{self, ENV_IDS};
use devvfs_actor::envs::rng::NumpyRng;
use devvfs_actor::envs::{Action, BatchActions, Space, VecEnv};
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

/// One environment, random actions; returns the mean episode length.
fn single(env_id: &str, seconds: f64) -> Result<f64> {
    let mut env = registry::make(env_id)?;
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
    let mean_len = steps as f64 / episodes.max(1) as f64;
    report(env_id, "single", steps, t0.elapsed().as_secs_f64(), &format!(", \"mean_episode_len\": {mean_len:.1}"));
    Ok(mean_len)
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

/// The engine alone: the same world/model stepped exactly as one env step does, with no
/// actions, observations or rewards; reset every `episode_len` steps (the random policy's mean
/// episode length) so it sees the same mix of flight and contact as the env benchmark.
fn engine_alone(env_id: &str, episode_len: f64, seconds: f64) -> Result<()> {
    let episode_len = episode_len.round().max(1.0) as u64;
    let Some(mut physics) = registry::physics_only(env_id)? else { return Ok(()) };
    let mut steps = 0u64;
    let mut seed = 0u64;
    let t0 = Instant::now();
    while t0.elapsed().as_secs_f64() < seconds {
        physics.reset(seed)?;
        seed += 1;
        for _ in 0..episode_len {
            physics.step();
        }
        steps += episode_len;
    }
    report(env_id, "engine alone", steps, t0.elapsed().as_secs_f64(), "");
    Ok(())
}

fn main() -> Result<()> {
    let mut args = std::env::args().skip(1);
    let (mut seconds, mut batch, mut ids) = (3.0f64, 64usize, Vec::new());
    while let Some(a) = args.next() {
        match a.as_str() {
            "--seconds" => seconds = args.next().context("--seconds needs a value")?.parse().context("--seconds")?,
            "--batch" => batch = args.next().context("--batch needs a value")?.parse().context("--batch")?,
            "-h" | "--help" => {
                println!("usage: devvfs-bench-envs [--seconds S] [--batch N] [ENV_ID ...]\nknown: {}", ENV_IDS.join(" "));
                return Ok(());
            }
            id if id.starts_with('-') => bail!("unknown option {id}"),
            id => ids.push(id.to_string()),
        }
    }
    if ids.is_empty() {
        ids = ENV_IDS.iter().map(|s| s.to_string()).collect();
    }
    for id in &ids {
        let mean_len = single(id, seconds)?;
        batched(id, batch, seconds)?;
        engine_alone(id, mean_len, seconds)?;
    }
    Ok(())
}
