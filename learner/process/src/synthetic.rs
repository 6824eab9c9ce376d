//! Made-up rollouts for the benchmarks (`devvfs-bench-learning-core`, `devvfs-bench-runtime
//! ingest`): the right shapes and value ranges for a PPO update, no environment behind them.

use devvfs_core::{Rollout, Space};
use devvfs_nets::{Actions, Rng};

/// One environment's rollout of `n` steps for `obs_dim` observations and `action`'s space:
/// normal observations, values and rewards, an episode end every 200 steps.
pub fn synthetic_rollout(obs_dim: usize, action: &Space, n: usize, rng: &mut Rng) -> Rollout {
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
        intrinsic: None,
    }
}
