//! Explicit, splittable, counter-based random keys (JAX's `PRNGKey`
//! discipline) on the Threefry-2x32 block cipher (Salmon et al., "Parallel
//! random numbers: as easy as 1, 2, 3", SC'11; the generator JAX uses).
//!
//! A [`Key`] is a value, never shared state: `split` and `fold_in` derive new,
//! independent keys, and [`Key::bits`] maps a counter to random bits without
//! mutating anything. So every random number in horde is a pure function of
//! (seed, the path of splits/fold-ins, counter): results cannot depend on the
//! number of threads or on the order in which work is scheduled.
//!
//! The keys are JAX's own (`jax.random` with the default partitionable
//! Threefry): `Key::from_seed`, `split`, `split3`, `split_n`, `fold_in`,
//! `bits32`, `uniform_f32` and `permutation` give JAX's bits exactly and
//! `normal_f32` agrees to a few ulp (tested against `jax.random` in
//! `tests/jax.rs`), so a horde run can draw the very random numbers a JAX
//! program draws from the same seed. `uniform`, `uniform_range` and `normal`
//! are horde's own `f64` draws for tests and tools.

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

    /// The child key named by `data`, exactly `jax.random.fold_in(key, data)`
    /// (partitionable Threefry: the block of counter `data`, so `fold_in(i)`
    /// is also the `i`-th key of `jax.random.split(key, n)` for any `n > i`).
    /// The same (key, data) always gives the same child, different data give
    /// independent children. Used to derive per-env streams.
    #[inline(always)]
    pub fn fold_in(self, data: u64) -> Key {
        Key(self.bits(data))
    }

    /// `[split(key, 3)]` as `jax.random.split(key, 3)`.
    #[inline]
    pub fn split3(self) -> (Key, Key, Key) {
        (Key(self.bits(0)), Key(self.bits(1)), Key(self.bits(2)))
    }

    /// 32 random bits for `counter`: element `counter` of
    /// `jax.random.bits(key, shape, uint32)` (the XOR of the block's halves).
    #[inline(always)]
    pub fn bits32(self, counter: u64) -> u32 {
        let [a, b] = self.bits(counter);
        a ^ b
    }

    /// A uniform `f64` in `[0, 1)` with 53 random bits.
    #[inline(always)]
    pub fn uniform(self, counter: u64) -> f64 {
        let [a, b] = self.bits(counter);
        let x = ((a as u64) << 32 | b as u64) >> 11;
        x as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// A uniform `f32` in `[lo, hi)`: element `counter` of
    /// `jax.random.uniform(key, shape, float32, lo, hi)`, bit for bit (23
    /// random mantissa bits give a float in `[1, 2)`, minus 1, then one fused
    /// multiply-add to scale and shift, as XLA's CPU code computes it).
    #[inline(always)]
    pub fn uniform_f32(self, counter: u64, lo: f32, hi: f32) -> f32 {
        let unit = f32::from_bits((self.bits32(counter) >> 9) | 0x3F80_0000) - 1.0;
        lo.max(unit.mul_add(hi - lo, lo))
    }

    /// A standard normal `f32`: element `counter` of
    /// `jax.random.normal(key, shape, float32)`, i.e. `sqrt(2) erfinv(u)` with
    /// `u` uniform in `(-1, 1)`. Agrees with JAX to a few ulp: the
    /// logarithm inside [`erf_inv_f32`] is correctly rounded here and XLA's
    /// differs from that by an ulp on a few percent of inputs.
    #[inline]
    pub fn normal_f32(self, counter: u64) -> f32 {
        // np.nextafter(-1, 0) in f32
        const LO: f32 = -(1.0 - f32::EPSILON / 2.0);
        std::f32::consts::SQRT_2 * erf_inv_f32(self.uniform_f32(counter, LO, 1.0))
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

    /// A uniformly random permutation of `0..n` written into `out`, exactly
    /// `jax.random.permutation(key, n)`: a few rounds (3 log n / log(2^32 - 1),
    /// rounded up: 1 round below about 1600 elements, 2 up to 2.6 million)
    /// of a stable sort by fresh 32-bit random keys, each round's keys from
    /// the second half of a split. `scratch` is reused between calls.
    ///
    /// # Panics
    /// If `n` exceeds `u32::MAX` (JAX's sort keys would not be unique-able either).
    pub fn permutation(self, n: usize, out: &mut Vec<usize>, scratch: &mut Vec<u64>) {
        assert!(n <= u32::MAX as usize, "permutation of {n} elements");
        out.clear();
        out.extend(0..n);
        let rounds = (3.0 * (n.max(1) as f64).ln() / (u32::MAX as f64).ln()).ceil() as usize;
        scratch.clear();
        scratch.resize(2 * n, 0);
        let (a, b) = scratch.split_at_mut(n);
        let mut key = self;
        for _ in 0..rounds {
            let (next, sub) = key.split();
            key = next;
            // (sort key << 32 | position), stably sorted by the sort key.
            for (i, x) in a.iter_mut().enumerate() {
                *x = (sub.bits32(i as u64) as u64) << 32 | i as u64;
            }
            radix_sort_by_high_half(a, b);
            for (o, x) in b.iter_mut().zip(a.iter()) {
                *o = out[(x & 0xFFFF_FFFF) as usize] as u64;
            }
            for (o, &x) in out.iter_mut().zip(b.iter()) {
                *o = x as usize;
            }
        }
    }
}

/// Stable LSD radix sort of `a` by the upper 32 bits of each element (four
/// counting passes over its bytes, through `tmp`, of the same length); the
/// result is left in `a`. Stable like JAX's `sort_key_val`, and a few times
/// faster than a comparison sort at PPO batch sizes.
fn radix_sort_by_high_half(a: &mut [u64], tmp: &mut [u64]) {
    let mut counts = [[0usize; 256]; 4];
    for &x in a.iter() {
        for (d, c) in counts.iter_mut().enumerate() {
            c[((x >> (32 + 8 * d)) & 0xFF) as usize] += 1;
        }
    }
    for c in counts.iter_mut() {
        let mut sum = 0;
        for v in c.iter_mut() {
            let n = *v;
            *v = sum;
            sum += n;
        }
    }
    fn pass(src: &[u64], dst: &mut [u64], next: &mut [usize; 256], shift: u32) {
        for &x in src {
            let k = ((x >> shift) & 0xFF) as usize;
            dst[next[k]] = x;
            next[k] += 1;
        }
    }
    let [c0, c1, c2, c3] = &mut counts;
    pass(a, tmp, c0, 32);
    pass(tmp, a, c1, 40);
    pass(a, tmp, c2, 48);
    pass(tmp, a, c3, 56);
}

/// Coefficients of Giles' single-precision inverse error function ("Approximating
/// the erfinv function", GPU Computing Gems, 2011), the form XLA evaluates
/// `erf_inv` in: a degree-8 polynomial in `w - 2.5` where `w = -log(1 - x^2) < 5`,
/// and in `sqrt(w) - 3` beyond (highest degree first).
const ERF_INV_CENTRAL: [f32; 9] = [
    2.810_226_4e-8,
    3.432_739_4e-7,
    -3.523_387_7e-6,
    -4.391_506_5e-6,
    2.185_808_7e-4,
    -1.253_725e-3,
    -4.177_681_6e-3,
    2.466_407_3e-1,
    1.501_409_4,
];
const ERF_INV_TAIL: [f32; 9] = [
    -2.002_142_6e-4,
    1.009_505_6e-4,
    1.349_343_2e-3,
    -3.673_428_4e-3,
    5.739_507_7e-3,
    -7.622_461_3e-3,
    9.438_870_5e-3,
    1.001_674,
    2.832_976_8,
];

/// The inverse error function in `f32` for `x` in `[-1, 1]` (Giles), with
/// fused multiply-adds (as XLA's CPU code) and `log1p` evaluated in `f64`
/// and rounded, so the bits do not depend on the platform's libm.
#[inline]
pub fn erf_inv_f32(x: f32) -> f32 {
    if x.abs() == 1.0 {
        return x * f32::INFINITY;
    }
    let w = -((-(x * x)) as f64).ln_1p() as f32;
    let (t, c) = if w < 5.0 {
        (w - 2.5, &ERF_INV_CENTRAL)
    } else {
        (w.sqrt() - 3.0, &ERF_INV_TAIL)
    };
    let mut p = c[0];
    for &ci in &c[1..] {
        p = p.mul_add(t, ci);
    }
    p * x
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
        let (mut p, mut scratch) = (Vec::new(), Vec::new());
        Key::from_seed(3).permutation(1000, &mut p, &mut scratch);
        let mut q = p.clone();
        q.sort();
        assert_eq!(q, (0..1000).collect::<Vec<_>>());
        assert_ne!(p, q);
    }
}
