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
//! update, that packing was 13.5% of the time. The kernel below reads `B`
//! in place, keeps a tile of `C` in registers over all of `k` (6 x 64 with
//! AVX-512, 6 x 16 with AVX2), and applies the bias and `tanh` to the tile
//! while it is in L1. CPUs without AVX2 run the same arithmetic row by row
//! through the compiler's vectoriser (NEON FMA on aarch64) or an exact
//! software FMA (baseline x86-64), bit for bit.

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

/// [`crate::kernels`]'s narrow head with AVX2 vectors (same bits).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
pub(crate) unsafe fn head_small_avx2(hin: &[f32], wt: &[f32], b: &[f32], out: &mut [f32]) {
    // SAFETY: AVX2 is enabled here.
    unsafe { tiled::head_small::<tiled::Avx2, 2>(hin, wt, b, out) }
}

/// [`crate::kernels`]'s narrow head backward with AVX2 vectors (same
/// bits); the caller has checked the lengths.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
pub(crate) unsafe fn head_back_small_avx2(
    h2: &[f32],
    d_out: &[f32],
    wt: &[f32],
    dz: &mut [f32],
    dwt: &mut [f32],
    db3: &mut [f32],
    db2: &mut [f32],
) {
    // SAFETY: AVX2 is enabled here; lengths checked by the caller.
    unsafe { tiled::head_back_small_n::<tiled::Avx2>(h2, d_out, wt, dz, dwt, db3, db2) }
}

/// [`crate::kernels`]'s narrow head backward with AVX-512 vectors (same
/// bits); the caller has checked the lengths.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,fma")]
pub(crate) unsafe fn head_back_small_avx512(
    h2: &[f32],
    d_out: &[f32],
    wt: &[f32],
    dz: &mut [f32],
    dwt: &mut [f32],
    db3: &mut [f32],
    db2: &mut [f32],
) {
    // SAFETY: AVX-512F is enabled here; lengths checked by the caller.
    unsafe { tiled::head_back_small_n::<tiled::Avx512>(h2, d_out, wt, dz, dwt, db3, db2) }
}

/// [`crate::kernels`]'s narrow head with AVX-512 vectors (same bits).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,fma")]
pub(crate) unsafe fn head_small_avx512(hin: &[f32], wt: &[f32], b: &[f32], out: &mut [f32]) {
    // SAFETY: AVX-512F is enabled here.
    unsafe { tiled::head_small::<tiled::Avx512, 1>(hin, wt, b, out) }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn gemm_avx2(p: Product<'_>, c: &mut [f32]) {
    // SAFETY: AVX2 and FMA are enabled here; the caller checked the bounds.
    unsafe { tiled::gemm::<tiled::Avx2, 2>(p, c) }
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
    use super::{tiled, Product};

    /// See [`super::gemm`]; the caller has checked the bounds.
    #[target_feature(enable = "avx512f,fma")]
    pub(super) unsafe fn gemm(p: Product<'_>, c: &mut [f32]) {
        // SAFETY: AVX-512F and FMA are enabled here; bounds checked by the caller.
        unsafe { tiled::gemm::<tiled::Avx512, 4>(p, c) }
    }
}

/// The register-tiled kernel, one body for AVX-512 (a 6 x 64 tile of `C` in
/// 24 of its 32 registers) and AVX2 (a 6 x 16 tile in 12 of its 16): `B` is
/// read in place, a tile's accumulators stay in registers over all of `k`,
/// and the bias and `tanh` are applied while the tile is in L1.
///
/// Measured on the default cartpole run (2-core AMD EPYC, AVX2): the
/// row-by-row [`gemm_body`], which loads and stores each row of `C` once per
/// `p`, was 90% of the run's samples; see the README's wall-clock table for
/// the run after this kernel.
#[cfg(target_arch = "x86_64")]
mod tiled {
    use super::{Init, Product};
    use crate::tanh::{tanh_with, Hw};
    use std::arch::x86_64::*;

    /// Rows per register tile.
    const MR: usize = 6;

    /// One vector register of `f32` lanes and its masked loads and stores.
    /// Every method is an intrinsic of the ISA; callers run with it enabled.
    pub(super) trait Lanes: Copy {
        /// Lanes per register.
        const W: usize;
        /// A lane mask.
        type Mask: Copy;
        /// The mask of lanes `0..n` (`1 <= n <= W`).
        unsafe fn first(n: usize) -> Self::Mask;
        unsafe fn zero() -> Self;
        unsafe fn splat(x: f32) -> Self;
        /// Loads all lanes.
        unsafe fn loadu(p: *const f32) -> Self;
        /// Stores all lanes.
        unsafe fn storeu(p: *mut f32, v: Self);
        /// Loads the masked lanes (the others are zero and not read).
        unsafe fn load(m: Self::Mask, p: *const f32) -> Self;
        /// Stores the masked lanes (the others are not written).
        unsafe fn store(p: *mut f32, m: Self::Mask, v: Self);
        /// `a * b + c`, rounded once.
        unsafe fn fma(a: Self, b: Self, c: Self) -> Self;
        /// `a * b`.
        unsafe fn mul(a: Self, b: Self) -> Self;
        /// `a + b`.
        unsafe fn add(a: Self, b: Self) -> Self;
        /// `a - b`.
        unsafe fn sub(a: Self, b: Self) -> Self;
        /// The sum of a 16-lane accumulator held in `16 / W` registers, by
        /// [`crate::kernels`]'s `dot` tree: lane `l` plus lane `l + 8`, then
        /// `+ 4`, `+ 2`, `+ 1`.
        unsafe fn tree16(acc: &[Self]) -> f32;
    }

    #[derive(Clone, Copy)]
    pub(super) struct Avx512(__m512);

    impl Lanes for Avx512 {
        const W: usize = 16;
        type Mask = __mmask16;
        #[inline(always)]
        unsafe fn first(n: usize) -> __mmask16 {
            if n >= 16 {
                0xffff
            } else {
                (1u16 << n) - 1
            }
        }
        #[inline(always)]
        unsafe fn zero() -> Self {
            Self(unsafe { _mm512_setzero_ps() })
        }
        #[inline(always)]
        unsafe fn splat(x: f32) -> Self {
            Self(unsafe { _mm512_set1_ps(x) })
        }
        #[inline(always)]
        unsafe fn loadu(p: *const f32) -> Self {
            // SAFETY: the lanes are in bounds (caller).
            Self(unsafe { _mm512_loadu_ps(p) })
        }
        #[inline(always)]
        unsafe fn storeu(p: *mut f32, v: Self) {
            // SAFETY: the lanes are in bounds (caller).
            unsafe { _mm512_storeu_ps(p, v.0) }
        }
        #[inline(always)]
        unsafe fn load(m: __mmask16, p: *const f32) -> Self {
            // SAFETY: the masked lanes are in bounds (caller).
            Self(unsafe { _mm512_maskz_loadu_ps(m, p) })
        }
        #[inline(always)]
        unsafe fn store(p: *mut f32, m: __mmask16, v: Self) {
            // SAFETY: the masked lanes are in bounds (caller).
            unsafe { _mm512_mask_storeu_ps(p, m, v.0) }
        }
        #[inline(always)]
        unsafe fn fma(a: Self, b: Self, c: Self) -> Self {
            Self(unsafe { _mm512_fmadd_ps(a.0, b.0, c.0) })
        }
        #[inline(always)]
        unsafe fn mul(a: Self, b: Self) -> Self {
            Self(unsafe { _mm512_mul_ps(a.0, b.0) })
        }
        #[inline(always)]
        unsafe fn add(a: Self, b: Self) -> Self {
            Self(unsafe { _mm512_add_ps(a.0, b.0) })
        }
        #[inline(always)]
        unsafe fn sub(a: Self, b: Self) -> Self {
            Self(unsafe { _mm512_sub_ps(a.0, b.0) })
        }
        #[inline(always)]
        unsafe fn tree16(acc: &[Self]) -> f32 {
            // SAFETY: AVX-512F is enabled (caller); one register of 16 lanes.
            unsafe {
                let v = acc[0].0;
                let lo = _mm512_castps512_ps256(v);
                let hi = _mm256_castpd_ps(_mm512_extractf64x4_pd(_mm512_castps_pd(v), 1));
                tree8(_mm256_add_ps(lo, hi))
            }
        }
    }

    /// Lane 0 of the tree `l + (l + 4)`, `+ 2`, `+ 1` over eight lanes.
    #[inline(always)]
    unsafe fn tree8(t: __m256) -> f32 {
        // SAFETY: AVX is enabled (every caller's ISA includes it).
        unsafe {
            let s4 = _mm_add_ps(_mm256_castps256_ps128(t), _mm256_extractf128_ps(t, 1));
            let s2 = _mm_add_ps(s4, _mm_movehl_ps(s4, s4));
            let s1 = _mm_add_ss(s2, _mm_shuffle_ps(s2, s2, 1));
            _mm_cvtss_f32(s1)
        }
    }

    #[derive(Clone, Copy)]
    pub(super) struct Avx2(__m256);

    impl Lanes for Avx2 {
        const W: usize = 8;
        type Mask = __m256i;
        #[inline(always)]
        unsafe fn first(n: usize) -> __m256i {
            // Lane l is on when its sign bit is set: l < n.
            unsafe {
                let lanes = _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7);
                _mm256_cmpgt_epi32(_mm256_set1_epi32(n as i32), lanes)
            }
        }
        #[inline(always)]
        unsafe fn zero() -> Self {
            Self(unsafe { _mm256_setzero_ps() })
        }
        #[inline(always)]
        unsafe fn splat(x: f32) -> Self {
            Self(unsafe { _mm256_set1_ps(x) })
        }
        #[inline(always)]
        unsafe fn loadu(p: *const f32) -> Self {
            // SAFETY: the lanes are in bounds (caller).
            Self(unsafe { _mm256_loadu_ps(p) })
        }
        #[inline(always)]
        unsafe fn storeu(p: *mut f32, v: Self) {
            // SAFETY: the lanes are in bounds (caller).
            unsafe { _mm256_storeu_ps(p, v.0) }
        }
        #[inline(always)]
        unsafe fn load(m: __m256i, p: *const f32) -> Self {
            // SAFETY: the masked lanes are in bounds (caller); masked-off
            // lanes are not accessed.
            Self(unsafe { _mm256_maskload_ps(p, m) })
        }
        #[inline(always)]
        unsafe fn store(p: *mut f32, m: __m256i, v: Self) {
            // SAFETY: as for `load`.
            unsafe { _mm256_maskstore_ps(p, m, v.0) }
        }
        #[inline(always)]
        unsafe fn fma(a: Self, b: Self, c: Self) -> Self {
            Self(unsafe { _mm256_fmadd_ps(a.0, b.0, c.0) })
        }
        #[inline(always)]
        unsafe fn mul(a: Self, b: Self) -> Self {
            Self(unsafe { _mm256_mul_ps(a.0, b.0) })
        }
        #[inline(always)]
        unsafe fn add(a: Self, b: Self) -> Self {
            Self(unsafe { _mm256_add_ps(a.0, b.0) })
        }
        #[inline(always)]
        unsafe fn sub(a: Self, b: Self) -> Self {
            Self(unsafe { _mm256_sub_ps(a.0, b.0) })
        }
        #[inline(always)]
        unsafe fn tree16(acc: &[Self]) -> f32 {
            // SAFETY: AVX2 is enabled (caller); two registers of 8 lanes.
            unsafe { tree8(_mm256_add_ps(acc[0].0, acc[1].0)) }
        }
    }

    /// [`crate::kernels`]'s narrow head backward with `N` outputs, the
    /// same operations on every element in the same order, vectorised
    /// over the hidden units: each `W`-wide slice of `dwt` and `db2`
    /// stays in registers over all rows (the portable body loads and
    /// stores `dwt` once per row and output). The caller has enabled
    /// `V`'s ISA and checked the lengths.
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    pub(super) unsafe fn head_back_small<V: Lanes, const N: usize>(
        h2: &[f32],
        d_out: &[f32],
        wt: &[f32],
        dz: &mut [f32],
        dwt: &mut [f32],
        db3: &mut [f32],
        db2: &mut [f32],
    ) {
        let h = db2.len();
        let rows = h2.len() / h;
        for gr in d_out[..rows * N].chunks_exact(N) {
            for (d, &g) in db3.iter_mut().zip(gr) {
                *d += g;
            }
        }
        let body = h / V::W * V::W;
        let mut k0 = 0;
        // SAFETY: every vector touched lies at `k0..k0 + W <= body <= h`
        // within a row of `h2`, `dz` (`rows` rows of `h`), `wt` and `dwt`
        // (`N` rows of `h`) and in `db2`; `d_out` has `rows` rows of `N`.
        unsafe {
            let one = V::splat(1.0);
            while k0 < body {
                let mut acc = [V::zero(); N];
                let mut w = [V::zero(); N];
                for o in 0..N {
                    acc[o] = V::loadu(dwt.as_ptr().add(o * h + k0));
                    w[o] = V::loadu(wt.as_ptr().add(o * h + k0));
                }
                let mut db = V::loadu(db2.as_ptr().add(k0));
                for r in 0..rows {
                    let x = V::loadu(h2.as_ptr().add(r * h + k0));
                    let mut t = V::zero();
                    for o in 0..N {
                        let g = V::splat(*d_out.get_unchecked(r * N + o));
                        acc[o] = V::add(acc[o], V::mul(g, x));
                        let gw = V::mul(g, w[o]);
                        t = if o == 0 { gw } else { V::add(t, gw) };
                    }
                    t = V::mul(t, V::sub(one, V::mul(x, x)));
                    V::storeu(dz.as_mut_ptr().add(r * h + k0), t);
                    db = V::add(db, t);
                }
                for (o, a) in acc.iter().enumerate() {
                    V::storeu(dwt.as_mut_ptr().add(o * h + k0), *a);
                }
                V::storeu(db2.as_mut_ptr().add(k0), db);
                k0 += V::W;
            }
        }
        // the hidden units past the last whole vector, element by element
        for k in body..h {
            for r in 0..rows {
                let hv = h2[r * h + k];
                let mut d = 0.0;
                for o in 0..N {
                    let g = d_out[r * N + o];
                    dwt[o * h + k] += g * hv;
                    let gw = g * wt[o * h + k];
                    d = if o == 0 { gw } else { d + gw };
                }
                d *= 1.0 - hv * hv;
                dz[r * h + k] = d;
                db2[k] += d;
            }
        }
    }

    /// [`head_back_small`] for `1 <= n <= 8` outputs.
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    pub(super) unsafe fn head_back_small_n<V: Lanes>(
        h2: &[f32],
        d_out: &[f32],
        wt: &[f32],
        dz: &mut [f32],
        dwt: &mut [f32],
        db3: &mut [f32],
        db2: &mut [f32],
    ) {
        // SAFETY (every arm): as for `head_back_small` (the caller).
        unsafe {
            match db3.len() {
                1 => head_back_small::<V, 1>(h2, d_out, wt, dz, dwt, db3, db2),
                2 => head_back_small::<V, 2>(h2, d_out, wt, dz, dwt, db3, db2),
                3 => head_back_small::<V, 3>(h2, d_out, wt, dz, dwt, db3, db2),
                4 => head_back_small::<V, 4>(h2, d_out, wt, dz, dwt, db3, db2),
                5 => head_back_small::<V, 5>(h2, d_out, wt, dz, dwt, db3, db2),
                6 => head_back_small::<V, 6>(h2, d_out, wt, dz, dwt, db3, db2),
                7 => head_back_small::<V, 7>(h2, d_out, wt, dz, dwt, db3, db2),
                _ => head_back_small::<V, 8>(h2, d_out, wt, dz, dwt, db3, db2),
            }
        }
    }

    /// [`crate::kernels`]'s narrow head (`out[r][o] = <hin[r], wt[o]> +
    /// b[o]`, each dot product in 16 lanes of multiplies and adds, then the
    /// tree of [`Lanes::tree16`], then the tail in order): the same
    /// operations, one vector per `W` lanes. `NV * W = 16`; the caller has
    /// enabled `V`'s ISA.
    #[inline(always)]
    pub(super) unsafe fn head_small<V: Lanes, const NV: usize>(
        hin: &[f32],
        wt: &[f32],
        b: &[f32],
        out: &mut [f32],
    ) {
        debug_assert_eq!(NV * V::W, 16);
        let n_out = b.len();
        let h = wt.len() / n_out;
        let body = h / 16 * 16;
        for (hr, orow) in hin.chunks_exact(h).zip(out.chunks_exact_mut(n_out)) {
            for (o, ov) in orow.iter_mut().enumerate() {
                let w = &wt[o * h..(o + 1) * h];
                // SAFETY: every vector read lies in `hr[..body]` and
                // `w[..body]` (`body <= h`, both of length `h`).
                let mut s = unsafe {
                    let mut acc = [V::zero(); NV];
                    let mut c = 0;
                    while c < body {
                        for (v, a) in acc.iter_mut().enumerate() {
                            let x = V::loadu(hr.as_ptr().add(c + v * V::W));
                            let y = V::loadu(w.as_ptr().add(c + v * V::W));
                            *a = V::add(*a, V::mul(x, y));
                        }
                        c += 16;
                    }
                    V::tree16(&acc)
                };
                for i in body..h {
                    s += hr[i] * w[i];
                }
                *ov = s + b[o];
            }
        }
    }

    /// See [`super::gemm`]: column panels of `NVMAX` vectors, row tiles of
    /// [`MR`]. The caller has checked the bounds and enabled `V`'s ISA.
    #[inline(always)]
    pub(super) unsafe fn gemm<V: Lanes, const NVMAX: usize>(p: Product<'_>, c: &mut [f32]) {
        let c = c.as_mut_ptr();
        let nr = NVMAX * V::W;
        let mut j0 = 0;
        while j0 < p.n {
            let w = (p.n - j0).min(nr);
            let nv = w.div_ceil(V::W);
            let tail = w - (nv - 1) * V::W;
            // SAFETY (every arm): columns j0..j0 + w lie within the checked shape.
            unsafe {
                match nv.min(NVMAX) {
                    4 => panel::<V, 4>(&p, c, j0, tail),
                    3 => panel::<V, 3>(&p, c, j0, tail),
                    2 => panel::<V, 2>(&p, c, j0, tail),
                    _ => panel::<V, 1>(&p, c, j0, tail),
                }
            }
            j0 += nr;
        }
    }

    /// Every row tile of the column panel `j0..j0 + W (NV - 1) + tail`.
    #[inline(always)]
    unsafe fn panel<V: Lanes, const NV: usize>(
        p: &Product<'_>,
        c: *mut f32,
        j0: usize,
        tail: usize,
    ) {
        if tail == V::W {
            // SAFETY: as for `panel_of`.
            unsafe { panel_of::<V, NV, false>(p, c, j0, tail) }
        } else {
            // SAFETY: as for `panel_of`.
            unsafe { panel_of::<V, NV, true>(p, c, j0, tail) }
        }
    }

    /// [`panel`], its last vector masked (to `tail` lanes) when `PART`.
    #[inline(always)]
    unsafe fn panel_of<V: Lanes, const NV: usize, const PART: bool>(
        p: &Product<'_>,
        c: *mut f32,
        j0: usize,
        tail: usize,
    ) {
        // SAFETY: the ISA of `V` is enabled (caller).
        let last = unsafe { V::first(tail) };
        let w = (NV - 1) * V::W + tail;
        let mut i0 = 0;
        while i0 < p.m {
            let mr = (p.m - i0).min(MR);
            // SAFETY (every arm): rows i0..i0 + mr lie within the checked shape.
            unsafe {
                match mr {
                    6 => tile::<V, 6, NV, PART>(p, c, i0, j0, last, w),
                    5 => tile::<V, 5, NV, PART>(p, c, i0, j0, last, w),
                    4 => tile::<V, 4, NV, PART>(p, c, i0, j0, last, w),
                    3 => tile::<V, 3, NV, PART>(p, c, i0, j0, last, w),
                    2 => tile::<V, 2, NV, PART>(p, c, i0, j0, last, w),
                    _ => tile::<V, 1, NV, PART>(p, c, i0, j0, last, w),
                }
            }
            i0 += mr;
        }
    }

    /// Loads vector `v` of `NV` at `p`: masked by `last` if it is the last
    /// and `PART`, whole otherwise.
    #[inline(always)]
    unsafe fn load<V: Lanes, const NV: usize, const PART: bool>(
        v: usize,
        last: V::Mask,
        p: *const f32,
    ) -> V {
        // SAFETY: the lanes read are in bounds (caller).
        unsafe {
            if PART && v + 1 == NV {
                V::load(last, p)
            } else {
                V::loadu(p)
            }
        }
    }

    /// Stores vector `v` of `NV` at `p`, masked as [`load`] reads it.
    #[inline(always)]
    unsafe fn store<V: Lanes, const NV: usize, const PART: bool>(
        v: usize,
        last: V::Mask,
        p: *mut f32,
        x: V,
    ) {
        // SAFETY: the lanes written are in bounds (caller).
        unsafe {
            if PART && v + 1 == NV {
                V::store(p, last, x)
            } else {
                V::storeu(p, x)
            }
        }
    }

    /// One `R x w` tile of `C` at rows `i0..`, columns `j0..` (`NV` vectors,
    /// the last masked by `last` when `PART`).
    #[inline(always)]
    unsafe fn tile<V: Lanes, const R: usize, const NV: usize, const PART: bool>(
        g: &Product<'_>,
        c: *mut f32,
        i0: usize,
        j0: usize,
        last: V::Mask,
        w: usize,
    ) {
        // SAFETY: the caller guarantees every touched index is in bounds;
        // masked lanes are neither read nor written.
        unsafe {
            let mut acc = [[V::zero(); NV]; R];
            match g.init {
                Init::Bias(bias) => {
                    for v in 0..NV {
                        let bv = load::<V, NV, PART>(v, last, bias.as_ptr().add(j0 + V::W * v));
                        for row in acc.iter_mut() {
                            row[v] = bv;
                        }
                    }
                }
                Init::Acc => {
                    for (r, row) in acc.iter_mut().enumerate() {
                        let cp = c.add((i0 + r) * g.ldc + j0);
                        for (v, x) in row.iter_mut().enumerate() {
                            *x = load::<V, NV, PART>(v, last, cp.add(V::W * v));
                        }
                    }
                }
                Init::Zero => {}
            }
            let mut ap = g.a.as_ptr().add(i0 * g.rsa);
            let mut bp = g.b.as_ptr().add(j0);
            for _ in 0..g.k {
                let mut bv = [V::zero(); NV];
                for (v, x) in bv.iter_mut().enumerate() {
                    *x = load::<V, NV, PART>(v, last, bp.add(V::W * v));
                }
                for (r, row) in acc.iter_mut().enumerate() {
                    let av = V::splat(*ap.add(r * g.rsa));
                    for (x, &bvv) in row.iter_mut().zip(&bv) {
                        *x = V::fma(av, bvv, *x);
                    }
                }
                ap = ap.add(g.csa);
                bp = bp.add(g.ldb);
            }
            for (r, row) in acc.iter().enumerate() {
                let cp = c.add((i0 + r) * g.ldc + j0);
                for (v, &x) in row.iter().enumerate() {
                    store::<V, NV, PART>(v, last, cp.add(V::W * v), x);
                }
            }
            // tanh once the whole tile is stored (and its registers free),
            // while it is in L1.
            if g.tanh {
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
