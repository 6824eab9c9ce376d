//! Weight initialisation: orthogonal matrices with a gain (as `torch.nn.init.orthogonal_`,
//! which CleanRL and Stable-Baselines3 use for PPO), drawn from our seeded [`Rng`].

use crate::rng::Rng;

/// An orthogonal `rows x cols` matrix (row-major) times `gain`: Q of the QR decomposition of
/// a Gaussian matrix, with columns sign-corrected by diag(R) so the distribution is uniform
/// (Haar). For rows < cols the transpose of a `cols x rows` one.
pub fn orthogonal(rows: usize, cols: usize, gain: f64, rng: &mut Rng) -> Vec<f32> {
    if rows == 0 || cols == 0 {
        return Vec::new();
    }
    let (r, c) = if rows >= cols { (rows, cols) } else { (cols, rows) };
    // Gaussian r x c, column-major columns for Gram-Schmidt.
    let mut q: Vec<Vec<f64>> = (0..c).map(|_| (0..r).map(|_| rng.normal()).collect()).collect();
    for j in 0..c {
        // Modified Gram-Schmidt, twice for numerical orthogonality.
        for _ in 0..2 {
            for k in 0..j {
                let dot: f64 = (0..r).map(|i| q[j][i] * q[k][i]).sum();
                for i in 0..r {
                    q[j][i] -= dot * q[k][i];
                }
            }
        }
        let norm: f64 = q[j].iter().map(|x| x * x).sum::<f64>().sqrt();
        let norm = if norm > 0.0 { norm } else { 1.0 };
        for x in q[j].iter_mut() {
            *x /= norm;
        }
    }
    // q[j] is column j of an r x c matrix with orthonormal columns.
    let mut out = vec![0.0f32; rows * cols];
    for i in 0..rows {
        for j in 0..cols {
            let v = if rows >= cols { q[j][i] } else { q[i][j] };
            out[i * cols + j] = (gain * v) as f32;
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rows_or_columns_are_orthonormal() {
        let mut rng = Rng::new(3);
        for (rows, cols) in [(8, 3), (3, 8), (5, 5)] {
            let m = orthogonal(rows, cols, 1.0, &mut rng);
            let (small, long) = if rows >= cols { (cols, rows) } else { (rows, cols) };
            for a in 0..small {
                for b in 0..small {
                    let dot: f64 = (0..long)
                        .map(|k| {
                            let (x, y) = if rows >= cols {
                                (m[k * cols + a], m[k * cols + b])
                            } else {
                                (m[a * cols + k], m[b * cols + k])
                            };
                            x as f64 * y as f64
                        })
                        .sum();
                    let want = if a == b { 1.0 } else { 0.0 };
                    assert!((dot - want).abs() < 1e-5, "{rows}x{cols} {a},{b}: {dot}");
                }
            }
        }
    }
}
