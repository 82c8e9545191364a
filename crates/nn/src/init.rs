//! Orthogonal initialisation (as `jax.nn.initializers.orthogonal`, flax's).

use horde_rng::Key;

/// An orthogonal `[fan_in, fan_out]` weight matrix (row-major), scaled by `gain`.
///
/// Follows `jax.nn.initializers.orthogonal` on a flax `Dense` kernel of shape
/// `(fan_in, fan_out)`: a standard-normal f32 matrix of shape `(fan_in,
/// fan_out)`, or `(fan_out, fan_in)` if `fan_in < fan_out`, entry `(r, c)`
/// drawn as JAX's `normal(key, shape)` draws it (`key.normal_f32(r * cols + c)`);
/// its QR decomposition with the signs of `diag(R)` folded into `Q` (so the
/// factorisation is the unique one with positive diagonal); `Q`, transposed
/// in the wide case, times `gain`. So the same key gives the same matrix as
/// JAX up to the rounding of the QR, and `W^T W = gain² I` when `fan_in >=
/// fan_out`, `W W^T = gain² I` otherwise.
pub fn orthogonal(fan_in: usize, fan_out: usize, gain: f64, key: Key) -> Vec<f32> {
    // Tall working matrix a: [m, n] with m >= n, column-major for Gram-Schmidt.
    let transpose = fan_in < fan_out;
    let (m, n) = if transpose {
        (fan_out, fan_in)
    } else {
        (fan_in, fan_out)
    };
    let mut a = vec![0.0f64; m * n]; // a[j * m + i] = column j, row i
    for i in 0..m {
        for j in 0..n {
            a[j * m + i] = key.normal_f32((i * n + j) as u64) as f64;
        }
    }
    // Modified Gram-Schmidt with one re-orthogonalisation pass: Q with
    // orthonormal columns and R with a positive diagonal, i.e. exactly the
    // sign-corrected Householder Q that JAX computes.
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
    // W = gain * Q ([fan_in, fan_out] = [m, n]) or gain * Q^T ([n, m]).
    let mut w = vec![0.0f32; fan_in * fan_out];
    for i in 0..m {
        for j in 0..n {
            let q = (gain * a[j * m + i]) as f32;
            if transpose {
                w[j * fan_out + i] = q;
            } else {
                w[i * fan_out + j] = q;
            }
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
        // W = Q (not transposed for a square kernel); G[r][c] = normal_f32(r*n + c).
        for i in 0..n {
            for j in 0..n {
                let rij: f64 = (0..n)
                    .map(|r| w[r * n + i] as f64 * key.normal_f32((r * n + j) as u64) as f64)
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
