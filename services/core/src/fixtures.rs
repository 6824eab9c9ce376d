//! Synthetic data for tests (feature `fixtures`; every crate's tests share these instead of
//! building their own).

use crate::actions::Actions;
use crate::rollout::Rollout;

/// A one-environment rollout of the given rewards, values and ends (a test fixture, also
/// used by the selector's SMDP GAE tests).
pub fn one_env(rewards: &[f32], values: &[f32], term: &[bool], trunc: &[bool], tv: &[f32], last: f32) -> Rollout {
    let t = rewards.len();
    Rollout {
        num_envs: 1,
        num_steps: t,
        obs_dim: 1,
        obs: vec![0.0; t],
        actions: Actions::Discrete(vec![0; t]),
        log_probs: vec![0.0; t],
        values: values.to_vec(),
        rewards: rewards.to_vec(),
        terminated: term.to_vec(),
        truncated: trunc.to_vec(),
        truncation_values: tv.to_vec(),
        last_values: vec![last],
        policy_version: 0,
    }
}
