//! A fast, vectorisable `tanh` built only from IEEE-754 arithmetic (no libm).
//!
//! The polynomials use fused multiply-add, an exactly rounded IEEE
//! operation: in the crate's kernels it is the CPU's FMA instruction where
//! the CPU has one, and otherwise an exact software emulation ([`Soft`]), so
//! the bits are the same on every machine either way.

/// How a kernel computes `a * b + c` with a single rounding.
pub(crate) trait MulAdd {
    /// `a * b + c`, rounded once.
    fn fma(a: f32, b: f32, c: f32) -> f32;
}

/// Hardware FMA (`f32::mul_add`; only used in code compiled with the `fma`
/// target feature).
pub(crate) struct Hw;

impl MulAdd for Hw {
    #[inline(always)]
    fn fma(a: f32, b: f32, c: f32) -> f32 {
        a.mul_add(b, c)
    }
}

/// The FMA of a build without run-time dispatch: the hardware instruction on
/// aarch64 (where FMA is part of the base instruction set), the exact
/// software emulation elsewhere. Same bits either way.
#[cfg(target_arch = "aarch64")]
pub(crate) type Baseline = Hw;
/// The FMA of a build without run-time dispatch: the hardware instruction on
/// aarch64 (where FMA is part of the base instruction set), the exact
/// software emulation elsewhere. Same bits either way.
#[cfg(not(target_arch = "aarch64"))]
pub(crate) type Baseline = Soft;

/// Exact FMA from `f64` arithmetic: the product is exact in `f64`, the sum
/// is rounded to odd (TwoSum error term), and a round-to-odd result in 53
/// bits rounds correctly to 24 bits (Boldo and Melquiond, 2008).
#[cfg_attr(target_arch = "aarch64", allow(dead_code))]
pub(crate) struct Soft;

impl MulAdd for Soft {
    #[inline(always)]
    fn fma(a: f32, b: f32, c: f32) -> f32 {
        let p = a as f64 * b as f64;
        let c = c as f64;
        let s = p + c;
        let bv = s - p;
        let err = (p - (s - bv)) + (c - bv);
        let bits = s.to_bits();
        let odd = if err != 0.0 && bits & 1 == 0 {
            if (err > 0.0) == (s > 0.0) {
                bits + 1
            } else {
                bits - 1
            }
        } else {
            bits
        };
        f64::from_bits(odd) as f32
    }
}

/// Inputs at or beyond this magnitude return exactly `±1`
/// (`1 - tanh(9) ≈ 3.0e-8`, half an `f32` ulp below 1).
pub const TANH_SATURATION: f32 = 9.0;

/// Below this magnitude the odd polynomial is used, above it `1 - 2/(e^2x + 1)`.
const SWITCH: f32 = 0.625;
// tanh(a) ≈ a + a³ (S1 + S2 a² + ... + S5 a⁸) on [0, 0.625]: minimax-fitted
// (Lawson iterations on the relative error; about 6e-9 in exact arithmetic).
const S1: f32 = -0.333_332_48;
const S2: f32 = 0.133_309_25;
const S3: f32 = -5.370_857_4e-2;
const S4: f32 = 2.055_791_3e-2;
const S5: f32 = -5.628_489_4e-3;
/// `1.5 · 2^23`: adding it rounds a small float to an integer (ties to even).
const ROUND_MAGIC: f32 = 12_582_912.0;
const LOG2E: f32 = std::f32::consts::LOG2_E;
/// `ln 2` split for Cody-Waite reduction: the high part has 12 trailing zero
/// bits, so `n · LN2_HI` is exact for the `n <= 26` used here.
const LN2_HI: f32 = 0.693_145_75;
const LN2_LO: f32 = 1.428_606_8e-6;

/// Hyperbolic tangent from IEEE `+ - * /`, fused multiply-add and bit moves (no libm), so
/// its bits are the same on every machine and every SIMD width.
///
/// Checked exhaustively over every `f32` in `[0, 9.5]`: max absolute error
/// 8.2e-8 and max relative error 1.47e-7 against the exact value, and
/// monotone non-decreasing from each input to the next. Exact `±1` for
/// `|x| >= 9`, odd (`tanh_fast(-x) == -tanh_fast(x)`), NaN gives NaN.
/// For `|x| >= 0.625` it computes `1 - 2/(e^{2|x|} + 1)`, so near saturation
/// the rounding error is relative to `1 - |tanh x|`.
/// Both paths are computed and one is selected (no branches), so loops
/// over it auto-vectorise.
/// Built without the `fma` target feature, this function emulates FMA
/// exactly (same bits, slower); the crate's own kernels pick the CPU's FMA at
/// run time.
#[inline(always)]
pub fn tanh_fast(x: f32) -> f32 {
    if cfg!(any(target_feature = "fma", target_arch = "aarch64")) {
        tanh_with::<Hw>(x)
    } else {
        tanh_with::<Soft>(x)
    }
}

/// [`tanh_fast`] with an explicit FMA implementation (same bits for both).
#[inline(always)]
pub(crate) fn tanh_with<M: MulAdd>(x: f32) -> f32 {
    let xa = x.abs();
    // (Not `min`: a NaN must stay NaN.)
    let a = if xa > TANH_SATURATION {
        TANH_SATURATION
    } else {
        xa
    };
    // Small |x|: odd polynomial with an exact leading term.
    let s = a * a;
    let ps = M::fma(M::fma(M::fma(M::fma(S5, s, S4), s, S3), s, S2), s, S1);
    let small = M::fma(a * s, ps, a);
    // Large |x|: e^{2a} = 2^n e^r with |r| <= ln2 / 2.
    let z = a + a;
    let t = M::fma(z, LOG2E, ROUND_MAGIC);
    let n = t - ROUND_MAGIC;
    let r = M::fma(-n, LN2_LO, M::fma(-n, LN2_HI, z));
    // Taylor series of e^r to degree 7 (truncation error < 5e-9 for |r| <= 0.35).
    let mut er = 1.0 / 5040.0;
    for c in [
        1.0 / 720.0,
        1.0 / 120.0,
        1.0 / 24.0,
        1.0 / 6.0,
        0.5,
        1.0,
        1.0,
    ] {
        er = M::fma(er, r, c);
    }
    // 2^n from its bits: n (0..=26) is the integer in t's low mantissa bits.
    let ni = t.to_bits().wrapping_sub(ROUND_MAGIC.to_bits());
    let pow2n = f32::from_bits((ni.wrapping_add(127)) << 23);
    let big = 1.0 - 2.0 / M::fma(er, pow2n, 1.0);
    let y = if a < SWITCH { small } else { big };
    let y = if a >= TANH_SATURATION { 1.0 } else { y };
    y.copysign(x)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn soft_fma_is_exact() {
        let key = horde_rng::Key::from_seed(5);
        let mut c = 0u64;
        let mut next = || {
            c += 1;
            let [a, _] = key.bits(c);
            // Random signs, exponents in a wide range, random mantissas.
            let e = (a >> 24) % 40;
            f32::from_bits((a & 0x807f_ffff) | ((107 + e) << 23))
        };
        for _ in 0..200_000 {
            let (a, b, c) = (next(), next(), next());
            assert_eq!(
                Soft::fma(a, b, c).to_bits(),
                a.mul_add(b, c).to_bits(),
                "{a:e} {b:e} {c:e}"
            );
        }
        // Cancellation cases: c = -round(a*b).
        for _ in 0..100_000 {
            let (a, b) = (next(), next());
            let c = -(a * b);
            assert_eq!(Soft::fma(a, b, c).to_bits(), a.mul_add(b, c).to_bits());
        }
    }

    #[test]
    fn soft_and_hardware_fma_give_the_same_tanh() {
        for i in 0..=400_000 {
            let x = -10.0 + i as f32 * 5e-5;
            assert_eq!(
                tanh_with::<Soft>(x).to_bits(),
                tanh_with::<Hw>(x).to_bits(),
                "x={x}"
            );
        }
    }

    #[test]
    fn accuracy_on_dense_grid() {
        let mut max_err = 0.0f64;
        let n = 2_000_000;
        for i in 0..=n {
            let x = -12.0 + 24.0 * i as f64 / n as f64;
            let xf = x as f32;
            let err = (tanh_fast(xf) as f64 - (xf as f64).tanh()).abs();
            max_err = max_err.max(err);
        }
        assert!(max_err <= 1e-7, "max abs error {max_err:e}");
    }

    #[test]
    fn small_inputs_relative_accuracy() {
        // Near zero the result must track x itself, not only absolutely.
        let mut x = 1e-30f32;
        while x < 1.0 {
            let rel = ((tanh_fast(x) as f64 - (x as f64).tanh()) / (x as f64).tanh()).abs();
            assert!(rel < 1e-6, "x={x:e} rel={rel:e}");
            x *= 1.01;
        }
        assert_eq!(tanh_fast(0.0), 0.0);
    }

    #[test]
    fn saturation_and_symmetry() {
        for x in [9.0f32, 9.5, 10.0, 20.0, 1e4, 3e38, f32::INFINITY] {
            assert_eq!(tanh_fast(x), 1.0);
            assert_eq!(tanh_fast(-x), -1.0);
        }
        assert!(tanh_fast(f32::NAN).is_nan());
        for i in 0..10_000 {
            let x = i as f32 * 1e-3;
            assert_eq!(tanh_fast(-x).to_bits(), (-tanh_fast(x)).to_bits());
            assert!(tanh_fast(x).abs() <= 1.0);
        }
    }

    #[test]
    fn monotone_on_dense_grid() {
        // Grid spacing 1e-4: well above the f32 ulp of the inputs, so the
        // true increments dominate rounding in the evaluation.
        let mut prev = tanh_fast(-10.0);
        for i in 1..=200_000 {
            let x = -10.0 + i as f32 * 1e-4;
            let y = tanh_fast(x);
            assert!(y >= prev, "not monotone at x={x}: {y} < {prev}");
            prev = y;
        }
    }

    /// Every non-negative f32 up to 9.5 (about 1.1e9 inputs; run with
    /// `cargo test --release -p horde-nn -- --ignored exhaustive`): max
    /// absolute and relative error and the number of adjacent-input
    /// decreases (ulp-level rounding jitter).
    #[test]
    #[ignore]
    fn exhaustive_nonnegative() {
        let end = 9.5f32.to_bits();
        let (mut max_abs, mut max_rel, mut decreases, mut worst_drop) =
            (0.0f64, 0.0f64, 0u64, 0.0f32);
        let mut prev = 0.0f32;
        // Through the dispatched GEMM epilogue (the code path the networks
        // use), in chunks: C = tanh(1 * x) with 1 * x = x exactly.
        let mut xs = vec![0.0f32; 1 << 20];
        let mut buf = vec![0.0f32; 1 << 20];
        let mut start = 0u32;
        while start <= end {
            let n = ((end - start) as usize + 1).min(buf.len());
            for (i, v) in xs[..n].iter_mut().enumerate() {
                *v = f32::from_bits(start + i as u32);
            }
            let zero = crate::gemm::Init::Zero;
            crate::gemm::gemm(1, 1, n, &[1.0], 1, 1, &xs, n, &mut buf, n, zero, true);
            for (i, &y) in buf[..n].iter().enumerate() {
                let x = f32::from_bits(start + i as u32);
                assert_eq!(
                    y.to_bits(),
                    tanh_fast(x).to_bits(),
                    "kernel vs scalar at {x:e}"
                );
                let want = (x as f64).tanh();
                let err = (y as f64 - want).abs();
                max_abs = max_abs.max(err);
                if want > 0.0 {
                    max_rel = max_rel.max(err / want);
                }
                if y < prev {
                    decreases += 1;
                    worst_drop = worst_drop.max(prev - y);
                }
                prev = y;
            }
            start += n as u32;
        }
        println!("max abs {max_abs:e}, max rel {max_rel:e}, decreases {decreases}, worst drop {worst_drop:e}");
        assert!(max_abs < 1e-7 && max_rel < 2e-7);
        assert_eq!(decreases, 0, "worst drop {worst_drop:e}");
    }
}
