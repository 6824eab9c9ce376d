//! The main job for now: random-policy rollouts on every environment, printing steps per second
//! and writing one filmstrip picture per environment (frames of its first episode).
//!
//! usage: devvfs-demo [--out DIR] [--steps N] [ENV_ID ...]

use anyhow::{Context, Result};
use clap::Parser;
use devvfs_envs::registry::{self, ENV_IDS};
use devvfs_envs::rng::NumpyRng;
use devvfs_envs::{Action, Space};
use devvfs_core::canvas::Canvas;
use std::path::PathBuf;
use std::time::Instant;

/// Frames in each filmstrip.
const FRAMES: usize = 8;

fn random_action<'a>(space: &Space, rng: &mut NumpyRng, buf: &'a mut Vec<f32>) -> Action<'a> {
    match space {
        Space::Discrete { n } => Action::Discrete(rng.integers(0, *n as i64) as u32),
        Space::Box { low, high } => {
            buf.clear();
            buf.extend(low.iter().zip(high).map(|(&l, &h)| rng.uniform(l as f64, h as f64) as f32));
            Action::Continuous(buf)
        }
    }
}

/// Random-policy rollouts on every environment (or those named): steps per second, and one
/// filmstrip picture per environment (frames of its first episode).
#[derive(Parser)]
#[command(name = "devvfs-demo", version)]
struct Cli {
    /// Folder for the pictures (ENV_ID.png)
    #[arg(long, value_name = "DIR", default_value = "out/demo")]
    out: PathBuf,
    /// Timed random-policy steps per environment
    #[arg(long, value_name = "N", default_value_t = 20_000)]
    steps: u64,
    /// The environments (default: all)
    #[arg(value_name = "ENV_ID", value_parser = devvfs_envs::cli::env_id())]
    ids: Vec<String>,
}

fn main() -> Result<()> {
    let Cli { out, steps, mut ids } = Cli::parse();
    if ids.is_empty() {
        ids = ENV_IDS.iter().map(|s| s.to_string()).collect();
    }
    std::fs::create_dir_all(&out).with_context(|| format!("creating {}", out.display()))?;
    println!("{:<28} {:>8} {:>9} {:>12} {:>12}  picture", "environment", "steps", "episodes", "mean return", "steps/s");
    for id in &ids {
        let mut env = registry::make(id)?;
        let mut rng = NumpyRng::from_seed(0);
        let mut obs = vec![0f32; env.observation_space().flat_dim()];
        let mut action_buf = Vec::new();
        let space = env.action_space().clone();

        // First episode: record frames, evenly spread over its length (not timed).
        env.reset(Some(0), &mut obs)?;
        let mut frames: Vec<Canvas> = env.render().into_iter().collect();
        let mut snapshots = vec![env.state()];
        loop {
            let s = env.step(random_action(&space, &mut rng, &mut action_buf), &mut obs)?;
            snapshots.push(env.state());
            if s.terminated || s.truncated || snapshots.len() > 2000 {
                break;
            }
        }
        if !frames.is_empty() {
            frames.clear();
            for k in 0..FRAMES {
                let state = &snapshots[k * (snapshots.len() - 1) / (FRAMES - 1)];
                env.set_state(state, &mut obs)?;
                frames.extend(env.render());
            }
        }
        let picture = out.join(format!("{id}.png"));
        let picture_note = if frames.is_empty() {
            "(no drawing)".to_string()
        } else {
            Canvas::filmstrip(&frames, 4, 4).save_png(&picture).with_context(|| format!("writing {}", picture.display()))?;
            picture.display().to_string()
        };

        // Timed random-policy rollouts.
        env.reset(Some(1), &mut obs)?;
        let (mut episodes, mut returns, mut current) = (0u64, 0f64, 0f64);
        let t0 = Instant::now();
        for _ in 0..steps {
            let s = env.step(random_action(&space, &mut rng, &mut action_buf), &mut obs)?;
            current += s.reward;
            if s.terminated || s.truncated {
                episodes += 1;
                returns += current;
                current = 0.0;
                env.reset(None, &mut obs)?;
            }
        }
        let rate = steps as f64 / t0.elapsed().as_secs_f64();
        let mean = if episodes > 0 { format!("{:.1}", returns / episodes as f64) } else { "-".into() };
        println!("{id:<28} {steps:>8} {episodes:>9} {mean:>12} {rate:>12.0}  {picture_note}");
    }
    Ok(())
}
