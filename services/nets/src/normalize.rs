//! Running observation normalisation (mean and variance with a count, merged batch by batch
//! with Chan's parallel formula, as Stable-Baselines3's `RunningMeanStd` and CleanRL's
//! `NormalizeObservation`), saved with the model.

use serde::{Deserialize, Serialize};

use crate::error::{NetsError, Result};

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RunningMeanStd {
    pub mean: Vec<f64>,
    pub var: Vec<f64>,
    pub count: f64,
    /// Normalised values are clipped to [-clip, clip] (SB3 default 10).
    pub clip: f64,
    /// Added to the variance before the square root (SB3 default 1e-8).
    pub eps: f64,
}

impl RunningMeanStd {
    /// Mean 0, variance 1, count 1e-4 (SB3's starting point).
    pub fn new(dim: usize) -> Self {
        RunningMeanStd { mean: vec![0.0; dim], var: vec![1.0; dim], count: 1e-4, clip: 10.0, eps: 1e-8 }
    }

    pub fn dim(&self) -> usize {
        self.mean.len()
    }

    /// Merges a batch of `rows.len() / dim` rows.
    pub fn update(&mut self, rows: &[f32]) -> Result<()> {
        let d = self.dim();
        if d == 0 || rows.len() % d != 0 {
            return Err(NetsError::shape("normaliser batch", format!("a multiple of {d}"), rows.len()));
        }
        let n = (rows.len() / d) as f64;
        if n == 0.0 {
            return Ok(());
        }
        if rows.iter().any(|x| !x.is_finite()) {
            return Err(NetsError::shape("normaliser batch", "finite values", "a NaN or infinite value"));
        }
        let mut bmean = vec![0.0f64; d];
        for row in rows.chunks_exact(d) {
            for (m, &x) in bmean.iter_mut().zip(row) {
                *m += x as f64;
            }
        }
        bmean.iter_mut().for_each(|m| *m /= n);
        let mut bvar = vec![0.0f64; d];
        for row in rows.chunks_exact(d) {
            for j in 0..d {
                let e = row[j] as f64 - bmean[j];
                bvar[j] += e * e;
            }
        }
        bvar.iter_mut().for_each(|v| *v /= n);
        let tot = self.count + n;
        for j in 0..d {
            let delta = bmean[j] - self.mean[j];
            let m2 = self.var[j] * self.count + bvar[j] * n + delta * delta * self.count * n / tot;
            self.mean[j] += delta * n / tot;
            self.var[j] = m2 / tot;
        }
        self.count = tot;
        Ok(())
    }

    /// Normalises rows in place: clip((x - mean) / sqrt(var + eps), -clip, clip).
    pub fn normalize(&self, rows: &mut [f32]) {
        let d = self.dim();
        if d == 0 {
            return;
        }
        for row in rows.chunks_exact_mut(d) {
            for j in 0..d {
                let z = (row[j] as f64 - self.mean[j]) / (self.var[j] + self.eps).sqrt();
                row[j] = z.clamp(-self.clip, self.clip) as f32;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn merged_batches_equal_one_batch() {
        let data: Vec<f32> = (0..60).map(|i| ((i * 37) % 11) as f32 - 3.0).collect();
        let mut a = RunningMeanStd::new(3);
        a.update(&data).unwrap();
        let mut b = RunningMeanStd::new(3);
        b.update(&data[..21]).unwrap();
        b.update(&data[21..]).unwrap();
        for j in 0..3 {
            assert!((a.mean[j] - b.mean[j]).abs() < 1e-9);
            assert!((a.var[j] - b.var[j]).abs() < 1e-9);
        }
        let col: Vec<f64> = data.chunks(3).map(|r| r[1] as f64).collect();
        let mean = col.iter().sum::<f64>() / 20.0;
        assert!((a.mean[1] - mean).abs() < 1e-4);
        assert!(a.update(&data[..4]).is_err());
    }
}
