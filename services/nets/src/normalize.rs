//! Running observation normalisation (mean and variance with a count, merged batch by batch
//! with Chan's parallel formula, as Stable-Baselines3's `RunningMeanStd` and CleanRL's
//! `NormalizeObservation`), saved with the model; and its published form, the f32 tensors
//! that travel with a policy's weights so that actors and the learner normalise alike.

use serde::{Deserialize, Serialize};

use crate::error::{NetsError, Result};
use crate::params::ParamInfo;

/// Name prefix of the observation normaliser's tensors in a published policy (after the
/// network's own parameters: `obs_norm.mean` [d], `obs_norm.var` [d], `obs_norm.clip_eps` [2]).
pub const PUBLISHED_OBS_NORM: &str = "obs_norm.";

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

    /// The statistics as they travel: mean, variance, clip and eps rounded to f32 (the count
    /// stays). Whoever normalises with a published normaliser uses this very value, so the
    /// learner reproduces bit for bit what an actor fed its policy.
    pub fn published(&self) -> RunningMeanStd {
        let r = |v: &f64| *v as f32 as f64;
        RunningMeanStd { mean: self.mean.iter().map(r).collect(), var: self.var.iter().map(r).collect(), count: self.count, clip: r(&self.clip), eps: r(&self.eps) }
    }

    /// [`Self::published`] as named tensors, to append to a policy's parameters.
    pub fn to_tensors(&self) -> Vec<(ParamInfo, Vec<f32>)> {
        let d = self.dim();
        let info = |name: &str, n: usize| ParamInfo { name: format!("{PUBLISHED_OBS_NORM}{name}"), shape: vec![n] };
        vec![
            (info("mean", d), self.mean.iter().map(|&x| x as f32).collect()),
            (info("var", d), self.var.iter().map(|&x| x as f32).collect()),
            (info("clip_eps", 2), vec![self.clip as f32, self.eps as f32]),
        ]
    }

    /// Splits a published policy into the network's parameters (the first `net_params`
    /// entries) and the normaliser after them, if any; refuses anything else after them.
    pub fn split_published(infos: &[ParamInfo], params: &[Vec<f32>], net_params: usize) -> Result<Option<RunningMeanStd>> {
        let bad = |what: String| NetsError::shape("published policy", "the network's parameters, then obs_norm.mean, .var, .clip_eps", what);
        if infos.len() != params.len() || infos.len() < net_params {
            return Err(bad(format!("{} parameter infos, {} values, {net_params} expected at least", infos.len(), params.len())));
        }
        let extra = &infos[net_params..];
        if extra.is_empty() {
            return Ok(None);
        }
        let names: Vec<&str> = extra.iter().map(|i| i.name.as_str()).collect();
        let want = [format!("{PUBLISHED_OBS_NORM}mean"), format!("{PUBLISHED_OBS_NORM}var"), format!("{PUBLISHED_OBS_NORM}clip_eps")];
        if names != want.iter().map(String::as_str).collect::<Vec<_>>() {
            return Err(bad(format!("extra entries {names:?}")));
        }
        let (mean, var, ce) = (&params[net_params], &params[net_params + 1], &params[net_params + 2]);
        if mean.len() != var.len() || ce.len() != 2 || mean.is_empty() {
            return Err(bad(format!("mean {}, var {}, clip_eps {} values", mean.len(), var.len(), ce.len())));
        }
        if var.iter().any(|&v| !(v >= 0.0)) || !(ce[0] > 0.0) || !(ce[1] >= 0.0) {
            return Err(bad("a negative variance, clip or eps".into()));
        }
        let f = |v: &[f32]| v.iter().map(|&x| x as f64).collect::<Vec<f64>>();
        Ok(Some(RunningMeanStd { mean: f(mean), var: f(var), count: 0.0, clip: ce[0] as f64, eps: ce[1] as f64 }))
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

    #[test]
    fn published_statistics_round_trip_and_normalise_alike() {
        let mut a = RunningMeanStd::new(3);
        a.update(&[0.1, 7.3, -2.0, 0.4, 9.1, -1.0, 0.25, 8.0, 3.0]).unwrap();
        let net = vec![ParamInfo { name: "w".into(), shape: vec![2] }];
        let (mut infos, mut params) = (net.clone(), vec![vec![1.0f32, 2.0]]);
        for (i, v) in a.to_tensors() {
            infos.push(i);
            params.push(v);
        }
        let got = RunningMeanStd::split_published(&infos, &params, 1).unwrap().unwrap();
        let p = a.published();
        assert_eq!((got.mean.clone(), got.var.clone(), got.clip, got.eps), (p.mean.clone(), p.var.clone(), p.clip, p.eps));
        let (mut x, mut y) = (vec![0.3f32, 8.8, 1.5], vec![0.3f32, 8.8, 1.5]);
        got.normalize(&mut x);
        p.normalize(&mut y);
        assert_eq!(x, y, "actor and learner normalise bit for bit alike");
        assert_eq!(RunningMeanStd::split_published(&net, &params[..1], 1).unwrap(), None);
        let mut wrong = infos.clone();
        wrong[2].name = "something.else".into();
        assert!(RunningMeanStd::split_published(&wrong, &params, 1).is_err());
        let mut negative = params.clone();
        negative[2][0] = -1.0;
        assert!(RunningMeanStd::split_published(&infos, &negative, 1).is_err());
    }
}
