//! Explicit, splittable, counter-based random keys (JAX's `PRNGKey`
//! discipline) on the Threefry-2x32 block cipher (Salmon et al., "Parallel
//! random numbers: as easy as 1, 2, 3", SC'11; the generator JAX uses).
//!
//! A [`Key`] is a value, never shared state: `split` and `fold_in` derive new,
//! independent keys, and [`Key::bits`] maps a counter to random bits without
//! mutating anything. So every random number in horde is a pure function of
//! (seed, the path of splits/fold-ins, counter): results cannot depend on the
//! number of threads or on the order in which work is scheduled.

/// Rotation constants of Threefry-2x32 (Random123).
const ROTATIONS: [[u32; 4]; 2] = [[13, 15, 26, 6], [17, 29, 16, 24]];
/// Key-schedule parity constant of Threefish.
const PARITY: u32 = 0x1BD1_1BDA;

/// Threefry-2x32 with 20 rounds: encrypts the 64-bit counter `ctr` under `key`.
#[inline(always)]
pub fn threefry2x32(key: [u32; 2], ctr: [u32; 2]) -> [u32; 2] {
    let ks = [key[0], key[1], key[0] ^ key[1] ^ PARITY];
    let mut x0 = ctr[0].wrapping_add(ks[0]);
    let mut x1 = ctr[1].wrapping_add(ks[1]);
    for i in 0..5usize {
        for r in ROTATIONS[i % 2] {
            x0 = x0.wrapping_add(x1);
            x1 = x1.rotate_left(r);
            x1 ^= x0;
        }
        x0 = x0.wrapping_add(ks[(i + 1) % 3]);
        x1 = x1.wrapping_add(ks[(i + 2) % 3]).wrapping_add(i as u32 + 1);
    }
    [x0, x1]
}

/// A random key: 64 bits that name an independent random stream.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct Key(pub [u32; 2]);

impl Key {
    /// The root key of a seed (as `jax.random.PRNGKey(seed)`).
    pub fn from_seed(seed: u64) -> Key {
        Key([(seed >> 32) as u32, seed as u32])
    }

    /// Random bits for `counter` in this key's stream.
    #[inline(always)]
    pub fn bits(self, counter: u64) -> [u32; 2] {
        threefry2x32(self.0, [(counter >> 32) as u32, counter as u32])
    }

    /// Two independent child keys; the parent must not be used again.
    pub fn split(self) -> (Key, Key) {
        (Key(self.bits(0)), Key(self.bits(1)))
    }

    /// `n` independent child keys.
    pub fn split_n(self, n: usize) -> Vec<Key> {
        (0..n as u64).map(|i| Key(self.bits(i))).collect()
    }

    /// The child key named by `data` (as `jax.random.fold_in`): the same
    /// (key, data) always gives the same child, different data give
    /// independent children. Used to derive per-env, per-episode streams.
    #[inline(always)]
    pub fn fold_in(self, data: u64) -> Key {
        // Domain-separated from `bits`/`split` by hashing twice.
        let once = threefry2x32(self.0, [(data >> 32) as u32, data as u32]);
        Key(threefry2x32(once, [0x9E37_79B9, 0x7F4A_7C15]))
    }

    /// A uniform `f64` in `[0, 1)` with 53 random bits.
    #[inline(always)]
    pub fn uniform(self, counter: u64) -> f64 {
        let [a, b] = self.bits(counter);
        let x = ((a as u64) << 32 | b as u64) >> 11;
        x as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// A uniform `f32` in `[0, 1)` with 24 random bits.
    #[inline(always)]
    pub fn uniform_f32(self, counter: u64) -> f32 {
        let [a, _] = self.bits(counter);
        (a >> 8) as f32 * (1.0 / (1u32 << 24) as f32)
    }

    /// A uniform `f64` in `[lo, hi)`.
    #[inline(always)]
    pub fn uniform_range(self, counter: u64, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.uniform(counter)
    }

    /// A standard normal `f64`: Box-Muller (the cosine branch) on the two
    /// 32-bit halves of one block, `u1` in (0, 1] so the log is finite.
    #[inline]
    pub fn normal(self, counter: u64) -> f64 {
        const INV_2_32: f64 = 1.0 / 4_294_967_296.0;
        let [a, b] = self.bits(counter);
        let u1 = (a as f64 + 1.0) * INV_2_32;
        let u2 = b as f64 * INV_2_32;
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    }

    /// A uniformly random permutation of `0..n` (Fisher-Yates), written into `out`.
    pub fn permutation(self, out: &mut Vec<usize>, n: usize) {
        out.clear();
        out.extend(0..n);
        for i in (1..n).rev() {
            let [a, b] = self.bits(i as u64);
            let r = ((a as u64) << 32 | b as u64) % (i as u64 + 1);
            out.swap(i, r as usize);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Known-answer tests from the Random123 distribution (kat_vectors,
    /// threefry2x32_20).
    #[test]
    fn threefry_known_answers() {
        assert_eq!(threefry2x32([0, 0], [0, 0]), [0x6b200159, 0x99ba4efe]);
        assert_eq!(
            threefry2x32([0xffffffff, 0xffffffff], [0xffffffff, 0xffffffff]),
            [0x1cb996fc, 0xbb002be7]
        );
        assert_eq!(
            threefry2x32([0x13198a2e, 0x03707344], [0x243f6a88, 0x85a308d3]),
            [0xc4923a9c, 0x483df7a0]
        );
    }

    #[test]
    fn split_and_fold_in_give_distinct_streams() {
        let k = Key::from_seed(0);
        let (a, b) = k.split();
        assert_ne!(a, b);
        assert_ne!(a, k);
        assert_eq!(k.fold_in(3), k.fold_in(3));
        assert_ne!(k.fold_in(3), k.fold_in(4));
        assert_ne!(Key::from_seed(1).fold_in(0), k.fold_in(0));
        assert_eq!(k.split_n(4)[1], b);
    }

    #[test]
    fn uniform_moments() {
        let k = Key::from_seed(42);
        let n = 200_000;
        let (mut s, mut s2) = (0.0, 0.0);
        for i in 0..n {
            let u = k.uniform(i);
            assert!((0.0..1.0).contains(&u));
            s += u;
            s2 += u * u;
        }
        let mean = s / n as f64;
        let var = s2 / n as f64 - mean * mean;
        assert!((mean - 0.5).abs() < 0.005, "{mean}");
        assert!((var - 1.0 / 12.0).abs() < 0.002, "{var}");
    }

    #[test]
    fn normal_moments() {
        let k = Key::from_seed(7);
        let n = 200_000;
        let (mut s, mut s2) = (0.0, 0.0);
        for i in 0..n {
            let z = k.normal(i);
            s += z;
            s2 += z * z;
        }
        let mean = s / n as f64;
        let var = s2 / n as f64 - mean * mean;
        assert!(mean.abs() < 0.01, "{mean}");
        assert!((var - 1.0).abs() < 0.01, "{var}");
    }

    #[test]
    fn permutation_is_a_permutation() {
        let mut p = Vec::new();
        Key::from_seed(3).permutation(&mut p, 1000);
        let mut q = p.clone();
        q.sort();
        assert_eq!(q, (0..1000).collect::<Vec<_>>());
        assert_ne!(p, q);
    }
}
