//! Adam (as `torch.optim.Adam`) and global-norm gradient clipping (as
//! `torch.nn.utils.clip_grad_norm_`), deterministic and libm-free.

use crate::tanh::MulAdd;
use crate::NnError;

/// Adam with bias correction, exactly the `torch.optim.Adam` update
/// (no weight decay, no amsgrad):
///
/// ```text
/// m = b1 m + (1 - b1) g;   v = b2 v + (1 - b2) g²;   t += 1   (m via lerp)
/// p -= (lr / (1 - b1^t)) · m / (sqrt(v) / sqrt(1 - b2^t) + eps)
/// ```
///
/// As in torch, the hyperparameters are `f64` scalars: `beta`, `1 - beta`,
/// `eps` and the bias-corrected step size are computed in `f64` (powers by
/// repeated squaring; `sqrt` is correctly rounded) and rounded to `f32` for
/// the elementwise update, which runs in `f32`.
/// Adam is elementwise, so one instance over a concatenation equals one
/// instance per piece (same step count).
#[derive(Clone, Debug, PartialEq)]
pub struct Adam {
    /// First-moment decay (0.9).
    pub beta1: f64,
    /// Second-moment decay (0.999).
    pub beta2: f64,
    /// Denominator epsilon (1e-5, as CleanRL's `Adam(eps=1e-5)`).
    pub eps: f64,
    m: Vec<f32>,
    v: Vec<f32>,
    step: u64,
}

/// `base^e` by repeated squaring (deterministic, no libm).
fn powu(base: f64, mut e: u64) -> f64 {
    let (mut acc, mut b) = (1.0f64, base);
    while e > 0 {
        if e & 1 == 1 {
            acc *= b;
        }
        b *= b;
        e >>= 1;
    }
    acc
}

impl Adam {
    /// Zero moments for `n` parameters, betas (0.9, 0.999), eps 1e-5.
    pub fn new(n: usize) -> Adam {
        Adam {
            beta1: 0.9,
            beta2: 0.999,
            eps: 1e-5,
            m: vec![0.0; n],
            v: vec![0.0; n],
            step: 0,
        }
    }

    /// Restores a saved state (from [`Adam::m`], [`Adam::v`], [`Adam::step_count`]).
    pub fn from_state(m: Vec<f32>, v: Vec<f32>, step: u64) -> Result<Adam, NnError> {
        if m.len() != v.len() {
            return Err(NnError::Length {
                what: "Adam second moment",
                expected: m.len(),
                got: v.len(),
            });
        }
        Ok(Adam {
            m,
            v,
            step,
            ..Adam::new(0)
        })
    }

    /// Number of parameters this optimiser tracks.
    pub fn len(&self) -> usize {
        self.m.len()
    }

    /// True when tracking no parameters.
    pub fn is_empty(&self) -> bool {
        self.m.is_empty()
    }

    /// First moments.
    pub fn m(&self) -> &[f32] {
        &self.m
    }

    /// Second moments.
    pub fn v(&self) -> &[f32] {
        &self.v
    }

    /// Number of steps taken.
    pub fn step_count(&self) -> u64 {
        self.step
    }

    /// One Adam step with learning rate `lr` (may change between steps, as
    /// with a linearly annealed rate).
    pub fn step(&mut self, params: &mut [f32], grad: &[f32], lr: f32) -> Result<(), NnError> {
        let n = self.m.len();
        if params.len() != n {
            return Err(NnError::Length {
                what: "Adam parameters",
                expected: n,
                got: params.len(),
            });
        }
        if grad.len() != n {
            return Err(NnError::Length {
                what: "Adam gradient",
                expected: n,
                got: grad.len(),
            });
        }
        self.step += 1;
        let bc1 = 1.0 - powu(self.beta1, self.step);
        let bc2 = 1.0 - powu(self.beta2, self.step);
        let step_size = (lr as f64 / bc1) as f32;
        let bc2_sqrt = bc2.sqrt() as f32;
        let c = [
            self.beta2 as f32,
            (1.0 - self.beta1) as f32,
            (1.0 - self.beta2) as f32,
            self.eps as f32,
            step_size,
            bc2_sqrt,
        ];
        adam_update(params, grad, &mut self.m, &mut self.v, c);
        Ok(())
    }
}

/// The elementwise update in torch's operation order: `m.lerp_(g, 1 - b1)`,
/// `v.mul_(b2).addcmul_(g, g, 1 - b2)`,
/// `p.addcdiv_(m, sqrt(v) / sqrt(bc2) + eps, -step_size)`.
#[inline(always)]
fn adam_update_body<M: MulAdd>(
    p: &mut [f32],
    g: &[f32],
    m: &mut [f32],
    v: &mut [f32],
    c: [f32; 6],
) {
    let [b2, omb1, omb2, eps, step_size, bc2_sqrt] = c;
    for (((p, &g), m), v) in p.iter_mut().zip(g).zip(m.iter_mut()).zip(v.iter_mut()) {
        *m += omb1 * (g - *m);
        *v = *v * b2 + omb2 * g * g;
        let denom = v.sqrt() / bc2_sqrt + eps;
        *p -= step_size * (*m / denom);
    }
}
crate::simd::multiversion! {
    fn adam_update => adam_update_body(p: &mut [f32], g: &[f32], m: &mut [f32], v: &mut [f32], c: [f32; 6])
}

/// The Euclidean norm of all `parts` taken together, as `f32`. Squares are
/// summed in `f64` over 8 interleaved lanes in a fixed order, so the result
/// is deterministic and independent of the ISA.
pub fn global_norm(parts: &[&[f32]]) -> f32 {
    let mut lanes = [0.0f64; 8];
    for part in parts {
        sum_squares(part, &mut lanes);
    }
    finish_norm(lanes)
}

fn finish_norm(l: [f64; 8]) -> f32 {
    let s = ((l[0] + l[4]) + (l[2] + l[6])) + ((l[1] + l[5]) + (l[3] + l[7]));
    s.sqrt() as f32
}

#[inline(always)]
fn sum_squares_body<M: MulAdd>(x: &[f32], lanes: &mut [f64; 8]) {
    let mut acc = *lanes;
    let body = x.len() / 8 * 8;
    for c in x[..body].chunks_exact(8) {
        for l in 0..8 {
            let v = c[l] as f64;
            acc[l] += v * v;
        }
    }
    for (l, &v) in x[body..].iter().enumerate() {
        acc[l] += v as f64 * v as f64;
    }
    *lanes = acc;
}
crate::simd::multiversion! {
    fn sum_squares => sum_squares_body(x: &[f32], lanes: &mut [f64; 8])
}

/// The factor `clip_grad_norm_` multiplies the gradients by:
/// `min(1, max_norm / (norm + 1e-6))`.
pub fn clip_scale(norm: f32, max_norm: f32) -> f32 {
    let s = max_norm / (norm + 1e-6);
    if s < 1.0 {
        s
    } else {
        1.0
    }
}

/// `torch.nn.utils.clip_grad_norm_` over several gradient vectors together:
/// computes their [`global_norm`], scales them all by [`clip_scale`] if that
/// is below 1, and returns the norm before clipping.
pub fn clip_grad_norm(parts: &mut [&mut [f32]], max_norm: f32) -> f32 {
    let mut lanes = [0.0f64; 8];
    for part in parts.iter() {
        sum_squares(part, &mut lanes);
    }
    let norm = finish_norm(lanes);
    let s = clip_scale(norm, max_norm);
    if s < 1.0 {
        for p in parts.iter_mut() {
            scale(p, s);
        }
    }
    norm
}

#[inline(always)]
fn scale_body<M: MulAdd>(x: &mut [f32], s: f32) {
    for v in x.iter_mut() {
        *v *= s;
    }
}
crate::simd::multiversion! {
    /// `x *= s`.
    fn scale => scale_body(x: &mut [f32], s: f32)
}

#[cfg(test)]
mod tests {
    use super::*;
    use horde_rng::Key;

    fn randn(key: Key, n: usize, scale: f64) -> Vec<f32> {
        (0..n as u64)
            .map(|i| (scale * key.normal(i)) as f32)
            .collect()
    }

    /// Straightforward f64 torch.optim.Adam (no weight decay, no amsgrad).
    fn reference_adam(p: &mut [f64], m: &mut [f64], v: &mut [f64], g: &[f64], t: i32, lr: f64) {
        let (b1, b2, eps) = (0.9f64, 0.999f64, 1e-5f64);
        for i in 0..p.len() {
            m[i] = b1 * m[i] + (1.0 - b1) * g[i];
            v[i] = b2 * v[i] + (1.0 - b2) * g[i] * g[i];
            let bc1 = 1.0 - b1.powi(t);
            let bc2 = 1.0 - b2.powi(t);
            p[i] -= lr / bc1 * m[i] / (v[i].sqrt() / bc2.sqrt() + eps);
        }
    }

    #[test]
    fn adam_matches_reference_over_steps() {
        let n = 1000;
        let mut p = randn(Key::from_seed(1), n, 1.0);
        let mut opt = Adam::new(n);
        for t in 1..=6 {
            // Gradients spanning many magnitudes, including exact zeros.
            let mut g = randn(Key::from_seed(100 + t as u64), n, 10f64.powi(t - 3));
            g[0] = 0.0;
            let g64: Vec<f64> = g.iter().map(|&x| x as f64).collect();
            // The reference starts from the optimiser's current f32 state, so
            // each step is compared on its own, to f32 precision.
            let mut p64: Vec<f64> = p.iter().map(|&x| x as f64).collect();
            let mut m64: Vec<f64> = opt.m().iter().map(|&x| x as f64).collect();
            let mut v64: Vec<f64> = opt.v().iter().map(|&x| x as f64).collect();
            let before = p64.clone();
            let lr = 3e-4 * t as f32;
            opt.step(&mut p, &g, lr).unwrap();
            reference_adam(&mut p64, &mut m64, &mut v64, &g64, t, lr as f64);
            for i in 0..n {
                let ulp = f32::EPSILON as f64 * p64[i].abs();
                let delta = (p64[i] - before[i]).abs();
                assert!(
                    (p[i] as f64 - p64[i]).abs() <= ulp + 1e-5 * delta,
                    "step {t} i {i}: {} vs {}",
                    p[i],
                    p64[i]
                );
                let tol = |want: f64| 1e-6 * want.abs() + 1e-38;
                assert!((opt.m()[i] as f64 - m64[i]).abs() <= tol(m64[i]) + 1e-7 * g64[i].abs());
                assert!((opt.v()[i] as f64 - v64[i]).abs() <= tol(v64[i]));
            }
        }
        assert_eq!(opt.step_count(), 6);
    }

    #[test]
    fn adam_first_step_moves_by_lr() {
        // With bias correction the first step is lr * g / (|g| + eps).
        let mut p = vec![1.0f32, 1.0, 1.0];
        let mut opt = Adam::new(3);
        opt.step(&mut p, &[2.0, -0.5, 0.0], 0.1).unwrap();
        let want = [
            1.0 - 0.1 * 2.0 / (2.0 + 1e-5),
            1.0 + 0.1 * 0.5 / (0.5 + 1e-5),
            1.0,
        ];
        for (g, w) in p.iter().zip(want) {
            assert!((*g as f64 - w).abs() < 1e-7, "{p:?}");
        }
    }

    #[test]
    fn adam_state_round_trip_continues_identically() {
        let n = 37;
        let mut pa = randn(Key::from_seed(2), n, 1.0);
        let mut pb = pa.clone();
        let grads: Vec<Vec<f32>> = (0..6)
            .map(|s| randn(Key::from_seed(10 + s), n, 1.0))
            .collect();
        let mut a = Adam::new(n);
        let mut b = Adam::new(n);
        for g in &grads[..3] {
            a.step(&mut pa, g, 1e-3).unwrap();
            b.step(&mut pb, g, 1e-3).unwrap();
        }
        let mut b = Adam::from_state(b.m().to_vec(), b.v().to_vec(), b.step_count()).unwrap();
        for g in &grads[3..] {
            a.step(&mut pa, g, 1e-3).unwrap();
            b.step(&mut pb, g, 1e-3).unwrap();
        }
        assert_eq!(pa, pb);
        assert_eq!(a, b);
    }

    #[test]
    fn adam_rejects_wrong_lengths() {
        let mut opt = Adam::new(3);
        assert!(opt.step(&mut [0.0; 2], &[0.0; 3], 0.1).is_err());
        assert!(opt.step(&mut [0.0; 3], &[0.0; 4], 0.1).is_err());
        assert!(Adam::from_state(vec![0.0; 2], vec![0.0; 3], 0).is_err());
        assert_eq!(opt.step_count(), 0);
    }

    #[test]
    fn global_norm_matches_naive() {
        let a = randn(Key::from_seed(3), 4481, 1.0);
        let b = randn(Key::from_seed(4), 1, 3.0);
        let c = randn(Key::from_seed(5), 4417, 0.1);
        let want: f64 = [&a, &b, &c]
            .iter()
            .flat_map(|p| p.iter())
            .map(|&x| x as f64 * x as f64)
            .sum::<f64>()
            .sqrt();
        let got = global_norm(&[&a, &b, &c]);
        assert!((got as f64 - want).abs() <= 1e-6 * want, "{got} vs {want}");
        assert_eq!(global_norm(&[]), 0.0);
        assert_eq!(global_norm(&[&[3.0, 4.0]]), 5.0);
    }

    #[test]
    fn clip_scales_only_when_above_max() {
        let mut a = vec![3.0f32, 0.0];
        let mut b = vec![4.0f32];
        let norm = clip_grad_norm(&mut [&mut a, &mut b], 0.5);
        assert_eq!(norm, 5.0);
        let s = 0.5 / (5.0 + 1e-6);
        assert_eq!(a, vec![3.0 * s, 0.0]);
        assert_eq!(b, vec![4.0 * s]);
        assert!((global_norm(&[&a, &b]) - 0.5).abs() < 1e-6);
        let mut c = vec![0.3f32, 0.1];
        let before = c.clone();
        assert!(clip_grad_norm(&mut [&mut c], 0.5) < 0.5);
        assert_eq!(c, before);
        assert_eq!(clip_scale(0.0, 0.5), 1.0);
    }
}
