//! The small, fixed-shape matrix products of the MLP, written out.
//!
//! Every product here is `C = init + A B` with `B` and `C` row-major and
//! `A` read through two strides (so `A^T` costs nothing). Each element of
//! `C` is one chain of fused multiply-adds over `p = 0..k` in increasing
//! order, starting from its `init` value (zero, a bias, or the old `C`): the
//! bits are therefore the same on every ISA, for any row split and any
//! blocking of `k` into consecutive calls.
//!
//! Why not a GEMM crate: these matrices are tiny (`k` of 5 or 64, `n` of 64,
//! a few hundred rows) and the weights fit in L1. matrixmultiply packs both
//! operands on every call and has no AVX-512 kernel; measured here on the PPO
//! update, that packing was 13.5% of the time. The AVX-512 kernel below
//! reads `B` in place, keeps a 6 x 64 tile of `C` in 24 registers, and
//! applies the bias and `tanh` to the tile while it is in L1. Other CPUs run
//! the same arithmetic through the compiler's vectoriser (AVX2 with FMA on
//! x86-64, NEON FMA on aarch64) or an exact software FMA (baseline x86-64),
//! bit for bit.

use crate::tanh::{tanh_with, MulAdd};

/// Where each element of `C` starts its multiply-add chain.
#[derive(Clone, Copy, Debug)]
pub(crate) enum Init<'a> {
    /// From zero (`C = A B`; `C` is not read).
    Zero,
    /// From `bias[j]` (`C = bias + A B`; `C` is not read).
    Bias(&'a [f32]),
    /// From the current `C` (`C += A B`).
    Acc,
}

/// `C[i][j] = init + sum_p A(i, p) B[p][j]`, then `C = tanh(C)` if `tanh`.
///
/// `A(i, p) = a[i * rsa + p * csa]`, `B[p][j] = b[p * ldb + j]`,
/// `C[i][j] = c[i * ldc + j]`, for `i < m`, `p < k`, `j < n`.
///
/// # Panics
/// If a slice is too short for the shape and strides (a caller bug).
#[allow(clippy::too_many_arguments)]
pub(crate) fn gemm(
    m: usize,
    k: usize,
    n: usize,
    a: &[f32],
    rsa: usize,
    csa: usize,
    b: &[f32],
    ldb: usize,
    c: &mut [f32],
    ldc: usize,
    init: Init<'_>,
    tanh: bool,
) {
    if m == 0 || n == 0 {
        return;
    }
    if k > 0 {
        assert!((m - 1) * rsa + (k - 1) * csa < a.len(), "gemm: A too short");
        assert!((k - 1) * ldb + n <= b.len(), "gemm: B too short");
    }
    assert!((m - 1) * ldc + n <= c.len(), "gemm: C too short");
    assert!(n <= ldc && (k == 0 || n <= ldb), "gemm: row stride below n");
    if let Init::Bias(bias) = init {
        assert!(bias.len() >= n, "gemm: bias too short");
    }
    let p = Product {
        m,
        k,
        n,
        a,
        rsa,
        csa,
        b,
        ldb,
        ldc,
        init,
        tanh,
    };
    #[cfg(target_arch = "x86_64")]
    {
        use crate::simd::{level, Level};
        match level() {
            // SAFETY: AVX-512F and FMA were detected on this CPU; the bounds
            // of every access were checked above.
            Level::Avx512 => return unsafe { avx512::gemm(p, c) },
            // SAFETY: AVX2 and FMA were detected on this CPU.
            Level::Avx2 => return unsafe { gemm_avx2(p, c) },
            Level::Base => {}
        }
    }
    gemm_body::<crate::tanh::Baseline>(p, c)
}

/// The operands, shape and strides of one [`gemm`] call (everything but `C`).
#[derive(Clone, Copy)]
struct Product<'a> {
    m: usize,
    k: usize,
    n: usize,
    a: &'a [f32],
    rsa: usize,
    csa: usize,
    b: &'a [f32],
    ldb: usize,
    ldc: usize,
    init: Init<'a>,
    tanh: bool,
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn gemm_avx2(p: Product<'_>, c: &mut [f32]) {
    gemm_body::<crate::tanh::Hw>(p, c)
}

/// The portable version: row by row, one vectorisable pass over `j` per `p`.
#[inline(always)]
fn gemm_body<M: MulAdd>(g: Product<'_>, c: &mut [f32]) {
    let n = g.n;
    for i in 0..g.m {
        let crow = &mut c[i * g.ldc..i * g.ldc + n];
        match g.init {
            Init::Zero => crow.fill(0.0),
            Init::Bias(bias) => crow.copy_from_slice(&bias[..n]),
            Init::Acc => {}
        }
        for p in 0..g.k {
            let aip = g.a[i * g.rsa + p * g.csa];
            let brow = &g.b[p * g.ldb..p * g.ldb + n];
            for (cv, &bv) in crow.iter_mut().zip(brow) {
                *cv = M::fma(aip, bv, *cv);
            }
        }
        if g.tanh {
            crow.iter_mut().for_each(|v| *v = tanh_with::<M>(*v));
        }
    }
}

#[cfg(target_arch = "x86_64")]
mod avx512 {
    use super::{Init, Product};
    use crate::tanh::{tanh_with, Hw};
    use std::arch::x86_64::*;

    /// Rows per register tile.
    const MR: usize = 6;
    /// Columns per register tile (four 16-lane vectors).
    const NR: usize = 64;

    /// See [`super::gemm`]; the caller has checked the bounds.
    #[target_feature(enable = "avx512f,fma")]
    pub(super) unsafe fn gemm(p: Product<'_>, c: &mut [f32]) {
        let c = c.as_mut_ptr();
        let mut j0 = 0;
        while j0 < p.n {
            let w = (p.n - j0).min(NR);
            let nv = w.div_ceil(16);
            let tail = w - (nv - 1) * 16;
            let mask: __mmask16 = if tail == 16 {
                0xffff
            } else {
                (1u16 << tail) - 1
            };
            // SAFETY (every arm): columns j0..j0 + w lie within the checked shape.
            unsafe {
                match nv {
                    4 => panel::<4>(&p, c, j0, mask),
                    3 => panel::<3>(&p, c, j0, mask),
                    2 => panel::<2>(&p, c, j0, mask),
                    _ => panel::<1>(&p, c, j0, mask),
                }
            }
            j0 += NR;
        }
    }

    /// Every row tile of the column panel `j0..j0 + 16 NV` (the last vector
    /// masked by `last`).
    #[inline(always)]
    unsafe fn panel<const NV: usize>(p: &Product<'_>, c: *mut f32, j0: usize, last: __mmask16) {
        let mut i0 = 0;
        while i0 < p.m {
            let mr = (p.m - i0).min(MR);
            // SAFETY (every arm): rows i0..i0 + mr lie within the checked shape.
            unsafe {
                match mr {
                    6 => tile::<6, NV>(p, c, i0, j0, last),
                    5 => tile::<5, NV>(p, c, i0, j0, last),
                    4 => tile::<4, NV>(p, c, i0, j0, last),
                    3 => tile::<3, NV>(p, c, i0, j0, last),
                    2 => tile::<2, NV>(p, c, i0, j0, last),
                    _ => tile::<1, NV>(p, c, i0, j0, last),
                }
            }
            i0 += mr;
        }
    }

    /// Mask of vector `v` of `NV` (only the last one can be partial).
    #[inline(always)]
    fn lane_mask<const NV: usize>(v: usize, last: __mmask16) -> __mmask16 {
        if v + 1 == NV {
            last
        } else {
            0xffff
        }
    }

    /// One `R x (16 NV)` tile of `C` at rows `i0..`, columns `j0..`.
    #[inline(always)]
    unsafe fn tile<const R: usize, const NV: usize>(
        g: &Product<'_>,
        c: *mut f32,
        i0: usize,
        j0: usize,
        last: __mmask16,
    ) {
        // SAFETY: the caller guarantees every touched index is in bounds;
        // masked lanes are neither read nor written.
        unsafe {
            let mut acc = [[_mm512_setzero_ps(); NV]; R];
            match g.init {
                Init::Bias(bias) => {
                    for v in 0..NV {
                        let m = lane_mask::<NV>(v, last);
                        let bv = _mm512_maskz_loadu_ps(m, bias.as_ptr().add(j0 + 16 * v));
                        for row in acc.iter_mut() {
                            row[v] = bv;
                        }
                    }
                }
                Init::Acc => {
                    for (r, row) in acc.iter_mut().enumerate() {
                        let cp = c.add((i0 + r) * g.ldc + j0);
                        for (v, x) in row.iter_mut().enumerate() {
                            let m = lane_mask::<NV>(v, last);
                            *x = _mm512_maskz_loadu_ps(m, cp.add(16 * v));
                        }
                    }
                }
                Init::Zero => {}
            }
            let mut ap = g.a.as_ptr().add(i0 * g.rsa);
            let mut bp = g.b.as_ptr().add(j0);
            for _ in 0..g.k {
                let mut bv = [_mm512_setzero_ps(); NV];
                for (v, x) in bv.iter_mut().enumerate() {
                    let m = lane_mask::<NV>(v, last);
                    *x = _mm512_maskz_loadu_ps(m, bp.add(16 * v));
                }
                for (r, row) in acc.iter_mut().enumerate() {
                    let av = _mm512_set1_ps(*ap.add(r * g.rsa));
                    for (x, &bvv) in row.iter_mut().zip(&bv) {
                        *x = _mm512_fmadd_ps(av, bvv, *x);
                    }
                }
                ap = ap.add(g.csa);
                bp = bp.add(g.ldb);
            }
            for (r, row) in acc.iter().enumerate() {
                let cp = c.add((i0 + r) * g.ldc + j0);
                for (v, &x) in row.iter().enumerate() {
                    _mm512_mask_storeu_ps(cp.add(16 * v), lane_mask::<NV>(v, last), x);
                }
            }
            // tanh once the whole tile is stored (and its registers free),
            // while it is in L1.
            if g.tanh {
                let w = (NV - 1) * 16 + last.count_ones() as usize;
                for r in 0..R {
                    let cp = c.add((i0 + r) * g.ldc + j0);
                    let crow = std::slice::from_raw_parts_mut(cp, w);
                    crow.iter_mut().for_each(|x| *x = tanh_with::<Hw>(*x));
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::tanh::Soft;
    use horde_rng::Key;

    fn randn(seed: u64, n: usize) -> Vec<f32> {
        let key = Key::from_seed(seed);
        (0..n).map(|i| key.normal(i as u64) as f32).collect()
    }

    fn bits(v: &[f32]) -> Vec<u32> {
        v.iter().map(|x| x.to_bits()).collect()
    }

    /// Shapes around every tile edge: rows 1..=13, columns 1..=70, and the
    /// transposed-A access.
    #[test]
    fn matches_f64_reference_and_the_software_fma_bits() {
        let mut checked = 0;
        for &(m, k, n) in &[
            (1, 1, 1),
            (5, 3, 16),
            (6, 5, 64),
            (7, 64, 64),
            (13, 9, 70),
            (12, 17, 33),
            (4, 64, 130),
            (256, 64, 64),
        ] {
            for transposed in [false, true] {
                let (rsa, csa) = if transposed { (1, m + 2) } else { (k + 1, 1) };
                let a = randn(1, (m - 1) * rsa + (k - 1) * csa + 1);
                let ldb = n + 3;
                let b = randn(2, k * ldb);
                let bias = randn(3, n);
                let ldc = n + 1;
                let c0 = randn(4, m * ldc);
                for (mode, init) in [(0, Init::Zero), (1, Init::Bias(&bias)), (2, Init::Acc)] {
                    for tanh in [false, true] {
                        let mut c = c0.clone();
                        gemm(m, k, n, &a, rsa, csa, &b, ldb, &mut c, ldc, init, tanh);
                        let prod = Product {
                            m,
                            k,
                            n,
                            a: &a,
                            rsa,
                            csa,
                            b: &b,
                            ldb,
                            ldc,
                            init,
                            tanh,
                        };
                        let mut soft = c0.clone();
                        gemm_body::<Soft>(prod, &mut soft);
                        assert_eq!(bits(&c), bits(&soft), "{m}x{k}x{n} mode {mode}");
                        #[cfg(target_arch = "x86_64")]
                        if is_x86_feature_detected!("avx2") && is_x86_feature_detected!("fma") {
                            // The AVX2 path too, whatever this CPU dispatches to.
                            let mut c2 = c0.clone();
                            // SAFETY: AVX2 and FMA were just detected.
                            unsafe { gemm_avx2(prod, &mut c2) };
                            assert_eq!(bits(&c2), bits(&soft), "avx2 {m}x{k}x{n} mode {mode}");
                        }
                        for i in 0..m {
                            for j in 0..ldc {
                                let got = c[i * ldc + j];
                                if j >= n {
                                    assert_eq!(got.to_bits(), c0[i * ldc + j].to_bits());
                                    continue;
                                }
                                let mut s = match mode {
                                    0 => 0.0,
                                    1 => bias[j] as f64,
                                    _ => c0[i * ldc + j] as f64,
                                };
                                for p in 0..k {
                                    s += a[i * rsa + p * csa] as f64 * b[p * ldb + j] as f64;
                                }
                                let want = if tanh { s.tanh() } else { s };
                                let tol = 1e-5 * (1.0 + (k as f64).sqrt() * 4.0);
                                assert!(
                                    (got as f64 - want).abs() < tol,
                                    "{m}x{k}x{n} ({i},{j}): {got} vs {want}"
                                );
                                checked += 1;
                            }
                        }
                    }
                }
            }
        }
        assert!(checked > 100_000);
    }

    #[test]
    fn splitting_k_into_accumulating_calls_gives_the_same_bits() {
        let (m, k, n) = (9, 40, 64);
        let a = randn(5, m * k);
        let b = randn(6, k * n);
        let mut whole = vec![0.0; m * n];
        gemm(m, k, n, &a, k, 1, &b, n, &mut whole, n, Init::Zero, false);
        let mut split = vec![0.0; m * n];
        gemm(m, 15, n, &a, k, 1, &b, n, &mut split, n, Init::Zero, false);
        gemm(
            m,
            k - 15,
            n,
            &a[15..],
            k,
            1,
            &b[15 * n..],
            n,
            &mut split,
            n,
            Init::Acc,
            false,
        );
        assert_eq!(bits(&whole), bits(&split));
    }
}
