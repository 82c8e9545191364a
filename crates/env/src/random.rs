//! Uniform-random actions (the `random` policy of `horde env rollout` and the
//! action source of `horde bench env`), from counter-based keys.
//!
//! Element `k` of the actions of control step `step` is
//! `2 * u - 1`, `u` = 24 random bits of
//! `threefry(key.fold_in(step), k / 2)` (word `k % 2`) scaled to `[0, 1)`: a
//! value in `[-1, 1)` that depends only on (key, step, env, action index),
//! never on threads or chunking. The loop is plain 32-bit integer arithmetic
//! over independent counters, which LLVM vectorises (one threefry per lane).

use horde_rng::{threefry2x32, Key};
use rayon::prelude::*;

/// Elements per parallel task (fixed, independent of the thread count).
const CHUNK: usize = 8192;

/// Fills `out` with uniform-random actions in `[-1, 1)` for control step
/// `step` (see the module docs for the exact stream).
pub fn uniform_actions(key: Key, step: u64, out: &mut [f32]) {
    let k = key.fold_in(step).0;
    if out.len() <= CHUNK {
        fill(k, 0, out);
    } else {
        out.par_chunks_mut(CHUNK)
            .enumerate()
            .for_each(|(c, chunk)| fill(k, c * CHUNK, chunk));
    }
}

/// `out[i]` = element `first + i` of the stream of key `k`; `first` is even.
#[inline]
fn fill(k: [u32; 2], first: usize, out: &mut [f32]) {
    debug_assert!(first & 1 == 0);
    const SCALE: f32 = 2.0 / (1u32 << 24) as f32;
    let base = (first / 2) as u64;
    let npairs = (out.len() / 2) as u64;
    let mut pairs = out.chunks_exact_mut(2);
    for (i, pair) in (&mut pairs).enumerate() {
        let c = base + i as u64;
        let [a, b] = threefry2x32(k, [(c >> 32) as u32, c as u32]);
        pair[0] = (a >> 8) as f32 * SCALE - 1.0;
        pair[1] = (b >> 8) as f32 * SCALE - 1.0;
    }
    let rest = pairs.into_remainder();
    if let Some(x) = rest.first_mut() {
        let c = base + npairs;
        let [a, _] = threefry2x32(k, [(c >> 32) as u32, c as u32]);
        *x = (a >> 8) as f32 * SCALE - 1.0;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn in_range_and_roughly_uniform() {
        let mut a = vec![0.0f32; 100_001];
        uniform_actions(Key::from_seed(1), 3, &mut a);
        assert!(a.iter().all(|&x| (-1.0..1.0).contains(&x)));
        let mean = a.iter().map(|&x| x as f64).sum::<f64>() / a.len() as f64;
        let var = a.iter().map(|&x| (x as f64 - mean).powi(2)).sum::<f64>() / a.len() as f64;
        // mean 0 +- 3 * sqrt(1/3 / n); variance 1/3
        assert!(
            mean.abs() < 3.0 * (1.0f64 / 3.0 / a.len() as f64).sqrt(),
            "{mean}"
        );
        assert!((var - 1.0 / 3.0).abs() < 0.01, "{var}");
    }

    #[test]
    fn prefix_stable_and_step_dependent() {
        // Element k does not depend on the buffer length (so not on num_envs
        // or chunking); different steps give different actions.
        let mut long = vec![0.0f32; 3 * CHUNK + 5];
        let mut short = vec![0.0f32; 7];
        uniform_actions(Key::from_seed(2), 9, &mut long);
        uniform_actions(Key::from_seed(2), 9, &mut short);
        assert_eq!(&long[..7], &short[..]);
        let mut other = vec![0.0f32; 7];
        uniform_actions(Key::from_seed(2), 10, &mut other);
        assert_ne!(other, short);
        // An element past the first chunk matches a direct computation.
        let k = Key::from_seed(2).fold_in(9);
        let i = 2 * CHUNK + 3;
        let [_, b] = k.bits((i / 2) as u64);
        assert_eq!(long[i], (b >> 8) as f32 * (2.0 / (1u32 << 24) as f32) - 1.0);
    }
}
