//! Epsilon-greedy acting with a Q-network, and the one-step transitions it yields: the
//! in-process DDQN trainer and the distributed actor both act through these.

use devvfs_core::Transition;
use devvfs_envs::VecEnv;
use devvfs_nets::burn::tensor::{Device, Tensor, TensorData};
use devvfs_nets::{tensor_to_vec, Net, Rng};

use crate::error::Result;

/// Index of the largest value (the first of ties; NaN never wins).
pub fn argmax(row: &[f32]) -> usize {
    let mut best = 0;
    for (i, &v) in row.iter().enumerate() {
        if v > row[best] || row[best].is_nan() {
            best = i;
        }
    }
    best
}

/// Q-values of a batch of `obs.len() / input_dim` rows: `rows * n_actions`.
pub fn q_values(net: &Net, obs: &[f32], device: &Device) -> Result<Vec<f32>> {
    let d = net.input_dim();
    if obs.is_empty() || !obs.len().is_multiple_of(d) {
        return Err(devvfs_nets::NetsError::Shape { what: "observation batch".into(), expected: format!("a non-zero multiple of {d}"), got: obs.len().to_string() }.into());
    }
    Ok(tensor_to_vec(net.forward(Tensor::from_data(TensorData::new(obs.to_vec(), [obs.len() / d, d]), device)))?)
}

/// Epsilon-greedy actions for rows of Q-values: per row one uniform draw decides, and with
/// probability `epsilon` a second draw picks a uniform action; otherwise the argmax.
pub fn epsilon_greedy(q: &[f32], n_actions: usize, epsilon: f64, rng: &mut Rng, out: &mut Vec<u32>) {
    out.clear();
    for row in q.chunks_exact(n_actions) {
        let a = if rng.uniform() < epsilon { rng.below(n_actions) } else { argmax(row) };
        out.push(a as u32);
    }
}

/// Environment `i`'s one-step transition after `env.step(actions)` from the observations
/// `obs` (all environments' rows, taken before the step): on an episode's end `next_obs` is
/// its final observation (not the next episode's first). The distributed actor builds its
/// transitions with this too.
pub fn step_transition<'a>(env: &'a VecEnv, obs: &'a [f32], actions: &[u32], i: usize) -> Transition<'a> {
    let d = env.obs_dim();
    let (term, trunc) = (env.terminated()[i], env.truncated()[i]);
    let next = if term || trunc { &env.final_obs()[i * d..(i + 1) * d] } else { &env.obs()[i * d..(i + 1) * d] };
    Transition { obs: &obs[i * d..(i + 1) * d], action: actions[i], reward: env.rewards()[i] as f32, next_obs: next, terminated: term, tau: 1 }
}

/// Epsilon-greedy actions for a batch of observations (rows of `q_net.input_dim()`): with
/// epsilon >= 1 uniform actions without a forward pass (the same draws [`epsilon_greedy`]
/// makes). The in-process trainer and the distributed actor both act through this.
pub fn act_epsilon_greedy(
    q_net: &Net,
    obs: &[f32],
    n_actions: usize,
    epsilon: f64,
    rng: &mut Rng,
    device: &Device,
    out: &mut Vec<u32>,
) -> Result<()> {
    if epsilon >= 1.0 {
        out.clear();
        for _ in 0..obs.len() / q_net.input_dim().max(1) {
            let _ = rng.uniform();
            out.push(rng.below(n_actions) as u32);
        }
        return Ok(());
    }
    let q = q_values(q_net, obs, device)?;
    epsilon_greedy(&q, n_actions, epsilon, rng, out);
    Ok(())
}
