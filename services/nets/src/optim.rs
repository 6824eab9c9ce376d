//! Adam on plain `f32` vectors (PyTorch's update rule, bias-corrected), with a learning rate
//! per parameter group (the thesis uses separate actor and critic learning rates), and global
//! gradient-norm clipping. Its whole state (moments, step count) is checkpointed.

use serde::{Deserialize, Serialize};

use crate::error::{NetsError, Result};

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct AdamConfig {
    pub beta1: f64,
    pub beta2: f64,
    /// 1e-5 as in CleanRL's and SB3's PPO (PyTorch's default is 1e-8).
    pub eps: f64,
}

impl Default for AdamConfig {
    fn default() -> Self {
        AdamConfig { beta1: 0.9, beta2: 0.999, eps: 1e-5 }
    }
}

#[derive(Clone, Debug, PartialEq)]
pub struct Adam {
    pub config: AdamConfig,
    /// First and second moments, one vector per parameter.
    pub m: Vec<Vec<f32>>,
    pub v: Vec<Vec<f32>>,
    /// Steps taken (PyTorch's `state['step']`, shared by all parameters here).
    pub t: u64,
}

impl Adam {
    pub fn new(config: AdamConfig, sizes: &[usize]) -> Self {
        Adam {
            config,
            m: sizes.iter().map(|&n| vec![0.0; n]).collect(),
            v: sizes.iter().map(|&n| vec![0.0; n]).collect(),
            t: 0,
        }
    }

    /// One step: `params[i] -= lr[i] * m_hat / (sqrt(v_hat) + eps)`.
    pub fn step(&mut self, params: &mut [Vec<f32>], grads: &[Vec<f32>], lr: &[f64]) -> Result<()> {
        let n = self.m.len();
        if params.len() != n || grads.len() != n || lr.len() != n {
            return Err(NetsError::shape("Adam step", n, format!("{} / {} / {}", params.len(), grads.len(), lr.len())));
        }
        self.t += 1;
        let (b1, b2, eps) = (self.config.beta1, self.config.beta2, self.config.eps);
        let bc1 = 1.0 - b1.powf(self.t as f64);
        let bc2_sqrt = (1.0 - b2.powf(self.t as f64)).sqrt();
        for i in 0..n {
            let (p, g, m, v) = (&mut params[i], &grads[i], &mut self.m[i], &mut self.v[i]);
            if p.len() != g.len() || p.len() != m.len() {
                return Err(NetsError::shape("Adam parameter", m.len(), g.len()));
            }
            let step = (lr[i] / bc1) as f32;
            let (b1f, b2f, inv_bc2, epsf) = (b1 as f32, b2 as f32, (1.0 / bc2_sqrt) as f32, eps as f32);
            // Zipped iterators: no bounds checks, so the loop vectorises.
            for (((pk, &gk), mk), vk) in p.iter_mut().zip(g.iter()).zip(m.iter_mut()).zip(v.iter_mut()) {
                *mk = b1f * *mk + (1.0 - b1f) * gk;
                *vk = b2f * *vk + (1.0 - b2f) * gk * gk;
                let denom = vk.sqrt() * inv_bc2 + epsf;
                *pk -= step * *mk / denom;
            }
        }
        Ok(())
    }
}

/// The global L2 norm of all gradients, computed in f64 (non-finite if any entry is).
pub fn global_norm(grads: &[Vec<f32>]) -> f64 {
    // f32 partial sums per chunk of 8 (vectorises), accumulated in f64.
    let mut total = 0.0f64;
    for g in grads {
        let mut acc = [0.0f32; 8];
        let chunks = g.chunks_exact(8);
        let rest = chunks.remainder();
        for c in chunks {
            for j in 0..8 {
                acc[j] += c[j] * c[j];
            }
        }
        total += acc.iter().map(|&a| a as f64).sum::<f64>() + rest.iter().map(|&x| (x as f64) * (x as f64)).sum::<f64>();
    }
    total.sqrt()
}

/// Scales all gradients so their global norm is at most `max_norm` (PyTorch's
/// `clip_grad_norm_`: factor max_norm / (norm + 1e-6) when norm > max_norm). Returns the norm
/// before clipping.
pub fn clip_global_norm(grads: &mut [Vec<f32>], max_norm: f64) -> f64 {
    let norm = global_norm(grads);
    if norm.is_finite() && norm > max_norm {
        let scale = (max_norm / (norm + 1e-6)) as f32;
        grads.iter_mut().flat_map(|g| g.iter_mut()).for_each(|x| *x *= scale);
    }
    norm
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn adam_matches_hand_computation() {
        // PyTorch: p=1, g=0.5, lr=0.1 -> after one step p = 1 - 0.1 * 0.5/(0.5+eps) ≈ 0.9
        let mut adam = Adam::new(AdamConfig { beta1: 0.9, beta2: 0.999, eps: 1e-8 }, &[1]);
        let mut p = vec![vec![1.0f32]];
        adam.step(&mut p, &[vec![0.5]], &[0.1]).unwrap();
        assert!((p[0][0] - 0.9).abs() < 1e-6);
        adam.step(&mut p, &[vec![0.5]], &[0.1]).unwrap();
        assert!((p[0][0] - 0.8).abs() < 1e-5, "{}", p[0][0]); // f32 rounding of m, v
    }

    #[test]
    fn clipping() {
        let mut g = vec![vec![3.0f32], vec![4.0]];
        let n = clip_global_norm(&mut g, 1.0);
        assert_eq!(n, 5.0);
        assert!((global_norm(&g) - 1.0).abs() < 1e-5);
    }
}
