//! Orthogonal initialisation (as `torch.nn.init.orthogonal_`).

use horde_rng::Key;

/// An orthogonal `[fan_in, fan_out]` weight matrix (row-major), scaled by `gain`.
///
/// Follows `torch.nn.init.orthogonal_` on the torch weight of shape
/// `[rows = fan_out, cols = fan_in]`: a standard-normal matrix (entry
/// `(r, c)` drawn as `key.normal(r * cols + c)`), transposed if it is wide,
/// QR-decomposed with the signs of `diag(R)` folded into `Q` (so the
/// factorisation is the unique one with positive diagonal), transposed back
/// and multiplied by `gain`. The result is stored transposed, as our layers
/// compute `y = x W + b` with `W: [fan_in, fan_out]`. Consequently
/// `W^T W = gain² I` when `fan_in >= fan_out`, and `W W^T = gain² I` otherwise.
pub fn orthogonal(fan_in: usize, fan_out: usize, gain: f64, key: Key) -> Vec<f32> {
    let (rows, cols) = (fan_out, fan_in);
    // Tall working matrix a: [m, n] with m >= n, column-major for Gram-Schmidt.
    let transpose = rows < cols;
    let (m, n) = if transpose {
        (cols, rows)
    } else {
        (rows, cols)
    };
    let mut a = vec![0.0f64; m * n]; // a[j * m + i] = column j, row i
    for r in 0..rows {
        for c in 0..cols {
            let g = key.normal((r * cols + c) as u64);
            let (i, j) = if transpose { (c, r) } else { (r, c) };
            a[j * m + i] = g;
        }
    }
    // Modified Gram-Schmidt with one re-orthogonalisation pass: Q with
    // orthonormal columns and R with a positive diagonal, i.e. exactly the
    // sign-corrected Householder Q torch computes.
    for j in 0..n {
        for _pass in 0..2 {
            for p in 0..j {
                let (done, rest) = a.split_at_mut(j * m);
                let qp = &done[p * m..(p + 1) * m];
                let aj = &mut rest[..m];
                let dot: f64 = qp.iter().zip(aj.iter()).map(|(x, y)| x * y).sum();
                for (y, x) in aj.iter_mut().zip(qp) {
                    *y -= dot * x;
                }
            }
        }
        let aj = &mut a[j * m..(j + 1) * m];
        let norm = aj.iter().map(|x| x * x).sum::<f64>().sqrt();
        // A Gaussian matrix is rank-deficient with probability zero; guard anyway.
        let inv = if norm > 0.0 { 1.0 / norm } else { 0.0 };
        for y in aj.iter_mut() {
            *y *= inv;
        }
    }
    // Torch weight w_t[r][c] = gain * (transpose ? a[c][r] : a[r][c]); we store
    // W[c][r] = w_t[r][c] (row-major [fan_in, fan_out]).
    let mut w = vec![0.0f32; fan_in * fan_out];
    for r in 0..rows {
        for c in 0..cols {
            let (i, j) = if transpose { (c, r) } else { (r, c) };
            w[c * fan_out + r] = (gain * a[j * m + i]) as f32;
        }
    }
    w
}

#[cfg(test)]
mod tests {
    use super::*;

    fn gram(w: &[f32], fan_in: usize, fan_out: usize) -> (Vec<f64>, usize) {
        // Gram matrix of the short side: W^T W if fan_in >= fan_out, else W W^T.
        if fan_in >= fan_out {
            let mut g = vec![0.0; fan_out * fan_out];
            for a in 0..fan_out {
                for b in 0..fan_out {
                    g[a * fan_out + b] = (0..fan_in)
                        .map(|i| w[i * fan_out + a] as f64 * w[i * fan_out + b] as f64)
                        .sum();
                }
            }
            (g, fan_out)
        } else {
            let mut g = vec![0.0; fan_in * fan_in];
            for a in 0..fan_in {
                for b in 0..fan_in {
                    g[a * fan_in + b] = (0..fan_out)
                        .map(|o| w[a * fan_out + o] as f64 * w[b * fan_out + o] as f64)
                        .sum();
                }
            }
            (g, fan_in)
        }
    }

    #[test]
    fn orthogonal_for_all_shapes() {
        for (fan_in, fan_out, gain) in [
            (5, 64, 2f64.sqrt()),
            (64, 64, 2f64.sqrt()),
            (64, 1, 1.0),
            (64, 3, 0.01),
            (1, 1, 1.0),
        ] {
            let w = orthogonal(fan_in, fan_out, gain, Key::from_seed(7));
            let (g, k) = gram(&w, fan_in, fan_out);
            for a in 0..k {
                for b in 0..k {
                    let want = if a == b { gain * gain } else { 0.0 };
                    let got = g[a * k + b];
                    assert!(
                        (got - want).abs() < 1e-6 * gain * gain.max(1.0),
                        "{fan_in}x{fan_out} ({a},{b}): {got} vs {want}"
                    );
                }
            }
        }
    }

    #[test]
    fn deterministic_and_key_dependent() {
        let a = orthogonal(64, 64, 1.0, Key::from_seed(1));
        let b = orthogonal(64, 64, 1.0, Key::from_seed(1));
        let c = orthogonal(64, 64, 1.0, Key::from_seed(2));
        assert_eq!(a, b);
        assert_ne!(a, c);
    }

    #[test]
    fn matches_qr_of_the_gaussian_draw() {
        // For a square matrix Q = G R^{-1} with R upper-triangular and positive
        // diagonal, so Q^T G = R must be upper triangular with positive diagonal.
        let n = 6;
        let key = Key::from_seed(3);
        let w = orthogonal(n, n, 1.0, key);
        // torch weight w_t[r][c] = W[c][r]; G[r][c] = normal(r*n + c).
        for i in 0..n {
            for j in 0..n {
                let rij: f64 = (0..n)
                    .map(|r| w[i * n + r] as f64 * key.normal((r * n + j) as u64))
                    .sum();
                if i > j {
                    assert!(rij.abs() < 1e-5, "R[{i}][{j}] = {rij}");
                } else if i == j {
                    assert!(rij > 0.0, "R[{i}][{i}] = {rij}");
                }
            }
        }
    }
}
