//! Fused, allocation-free row kernels around the GEMMs. Each public kernel is
//! compiled for several ISAs (see [`crate::simd`]; the narrow heads have
//! explicit AVX2/AVX-512 versions beside the GEMM's tile, in
//! [`crate::gemm`]); all use plain IEEE arithmetic in a fixed order, so
//! results do not depend on the ISA.

use crate::simd::multiversion;
use crate::tanh::MulAdd;

/// Dot product with 16 independent lanes and a fixed reduction tree.
#[inline(always)]
pub(crate) fn dot(a: &[f32], b: &[f32]) -> f32 {
    const L: usize = 16;
    let n = a.len().min(b.len());
    let body = n / L * L;
    let mut acc = [0.0f32; L];
    for (ca, cb) in a[..body].chunks_exact(L).zip(b[..body].chunks_exact(L)) {
        for l in 0..L {
            acc[l] += ca[l] * cb[l];
        }
    }
    let mut w = L / 2;
    while w > 0 {
        for l in 0..w {
            acc[l] += acc[l + w];
        }
        w /= 2;
    }
    let mut s = acc[0];
    for i in body..n {
        s += a[i] * b[i];
    }
    s
}

#[inline(always)]
fn head_small_body(hin: &[f32], wt: &[f32], b: &[f32], out: &mut [f32]) {
    let n_out = b.len();
    let h = wt.len() / n_out;
    for (hr, orow) in hin.chunks_exact(h).zip(out.chunks_exact_mut(n_out)) {
        for (o, ov) in orow.iter_mut().enumerate() {
            *ov = dot(hr, &wt[o * h..(o + 1) * h]) + b[o];
        }
    }
}
/// Linear head for a narrow output: `out[r][o] = <hin[r], wt[o]> + b[o]`,
/// with `wt: [n_out, h]` the transposed weight. With AVX2 or AVX-512 the
/// same operations in explicit vectors (the compiler vectorised the
/// portable body two lanes wide), the same bits.
pub(crate) fn head_small(hin: &[f32], wt: &[f32], b: &[f32], out: &mut [f32]) {
    #[cfg(target_arch = "x86_64")]
    {
        use crate::simd::{level, Level};
        match level() {
            // SAFETY: AVX-512F was detected on this CPU.
            Level::Avx512 => return unsafe { crate::gemm::head_small_avx512(hin, wt, b, out) },
            // SAFETY: AVX2 was detected on this CPU.
            Level::Avx2 => return unsafe { crate::gemm::head_small_avx2(hin, wt, b, out) },
            Level::Base => {}
        }
    }
    head_small_body(hin, wt, b, out)
}

#[inline(always)]
fn head_back_small_body(
    h2: &[f32],
    d_out: &[f32],
    wt: &[f32],
    dz: &mut [f32],
    dwt: &mut [f32],
    db3: &mut [f32],
    db2: &mut [f32],
) {
    let n_out = db3.len();
    let h = db2.len();
    for ((hr, gr), dzr) in h2
        .chunks_exact(h)
        .zip(d_out.chunks_exact(n_out))
        .zip(dz.chunks_exact_mut(h))
    {
        for (o, &g) in gr.iter().enumerate() {
            db3[o] += g;
            let dw = &mut dwt[o * h..(o + 1) * h];
            for (d, &hv) in dw.iter_mut().zip(hr) {
                *d += g * hv;
            }
            let w = &wt[o * h..(o + 1) * h];
            if o == 0 {
                for (d, &wv) in dzr.iter_mut().zip(w) {
                    *d = g * wv;
                }
            } else {
                for (d, &wv) in dzr.iter_mut().zip(w) {
                    *d += g * wv;
                }
            }
        }
        for ((d, &hv), db) in dzr.iter_mut().zip(hr).zip(db2.iter_mut()) {
            *d *= 1.0 - hv * hv;
            *db += *d;
        }
    }
}
/// Backward through a narrow linear head and the tanh below it, one pass:
/// `dwt += d_out^T h2` (as `[n_out, h]`), `db3 += colsum(d_out)`,
/// `dz = (d_out wt) * (1 - h2²)`, `db2 += colsum(dz)`. With AVX2 or
/// AVX-512 (and at most 8 outputs) the same operations in explicit vectors,
/// the same bits.
pub(crate) fn head_back_small(
    h2: &[f32],
    d_out: &[f32],
    wt: &[f32],
    dz: &mut [f32],
    dwt: &mut [f32],
    db3: &mut [f32],
    db2: &mut [f32],
) {
    #[cfg(target_arch = "x86_64")]
    {
        use crate::simd::{level, Level};
        let (n, h) = (db3.len(), db2.len());
        let rows = h2.len().checked_div(h).unwrap_or(0);
        let fits = (1..=8).contains(&n)
            && h > 0
            && h2.len() == rows * h
            && d_out.len() >= rows * n
            && dz.len() >= rows * h
            && wt.len() >= n * h
            && dwt.len() >= n * h;
        if fits {
            match level() {
                // SAFETY: AVX-512F was detected on this CPU; lengths checked.
                Level::Avx512 => {
                    return unsafe {
                        crate::gemm::head_back_small_avx512(h2, d_out, wt, dz, dwt, db3, db2)
                    }
                }
                // SAFETY: AVX2 was detected on this CPU; lengths checked.
                Level::Avx2 => {
                    return unsafe {
                        crate::gemm::head_back_small_avx2(h2, d_out, wt, dz, dwt, db3, db2)
                    }
                }
                Level::Base => {}
            }
        }
    }
    head_back_small_body(h2, d_out, wt, dz, dwt, db3, db2)
}

#[inline(always)]
fn tanh_back_colsum_body<M: MulAdd>(dh: &mut [f32], y: &[f32], db: &mut [f32]) {
    let h = db.len();
    for (dr, yr) in dh.chunks_exact_mut(h).zip(y.chunks_exact(h)) {
        for ((d, &yv), s) in dr.iter_mut().zip(yr).zip(db.iter_mut()) {
            *d *= 1.0 - yv * yv;
            *s += *d;
        }
    }
}
multiversion! {
    /// `dh *= 1 - y²` in place and `db += colsum(dh)` (after the product).
    fn tanh_back_colsum => tanh_back_colsum_body(dh: &mut [f32], y: &[f32], db: &mut [f32])
}

#[inline(always)]
fn colsum_body<M: MulAdd>(g: &[f32], db: &mut [f32]) {
    for gr in g.chunks_exact(db.len()) {
        for (s, &v) in db.iter_mut().zip(gr) {
            *s += v;
        }
    }
}
multiversion! {
    /// `db += colsum(g)` in row order.
    fn colsum => colsum_body(g: &[f32], db: &mut [f32])
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::tanh::Soft;

    fn bits(v: &[f32]) -> Vec<u32> {
        v.iter().map(|x| x.to_bits()).collect()
    }

    #[test]
    fn every_isa_level_gives_the_same_bits() {
        // The dispatched kernels (the best level of this CPU, hardware FMA)
        // against the baseline bodies with software FMA.
        let key = horde_rng::Key::from_seed(9);
        let (rows, h) = (37, 64);
        let randn = |off: u64, n: usize, s: f64| -> Vec<f32> {
            (0..n)
                .map(|i| (s * key.normal(off + i as u64)) as f32)
                .collect()
        };
        let z1: Vec<f32> = randn(1000, rows * h, 4.0)
            .into_iter()
            .map(crate::tanh_fast)
            .collect();
        let mut g1 = randn(9000, rows * h, 1.0);
        let mut g2 = g1.clone();
        let (mut e1, mut e2) = (vec![0.0; h], vec![0.0; h]);
        tanh_back_colsum(&mut g1, &z1, &mut e1);
        tanh_back_colsum_body::<Soft>(&mut g2, &z1, &mut e2);
        assert_eq!(bits(&g1), bits(&g2));
        assert_eq!(bits(&e1), bits(&e2));
        // the narrow head's vectors against its portable body, widths with
        // and without a tail past the 16 lanes and below them
        for (n_out, hh) in [(1, 64), (6, 64), (8, 64), (3, 37), (2, 7)] {
            let hin = &z1[..rows * hh];
            let wt = randn(20000, n_out * hh, 0.3);
            let b = randn(30000, n_out, 0.1);
            let (mut o1, mut o2) = (vec![0.0; rows * n_out], vec![0.0; rows * n_out]);
            head_small(hin, &wt, &b, &mut o1);
            head_small_body(hin, &wt, &b, &mut o2);
            assert_eq!(bits(&o1), bits(&o2), "head_small {n_out} x {hh}");
            // one row of d_out more than h2 has: both read h2's rows only
            let d_out = randn(40000, (rows + 1) * n_out, 1.0);
            let mut dz = [vec![0.0; rows * hh], vec![0.0; rows * hh]];
            let dw0 = randn(50000, n_out * hh, 0.1);
            let mut dwt = [dw0.clone(), dw0];
            let mut db3 = [vec![0.5; n_out], vec![0.5; n_out]];
            let mut db2 = [vec![0.25; hh], vec![0.25; hh]];
            let ([dz1, dz2], [w1, w2]) = (&mut dz, &mut dwt);
            let ([b31, b32], [b21, b22]) = (&mut db3, &mut db2);
            head_back_small(hin, &d_out, &wt, dz1, w1, b31, b21);
            head_back_small_body(hin, &d_out, &wt, dz2, w2, b32, b22);
            assert_eq!(bits(dz1), bits(dz2), "head_back_small dz {n_out} x {hh}");
            assert_eq!(bits(w1), bits(w2), "head_back_small dwt {n_out} x {hh}");
            assert_eq!(bits(b31), bits(b32), "head_back_small db3 {n_out} x {hh}");
            assert_eq!(bits(b21), bits(b22), "head_back_small db2 {n_out} x {hh}");
        }
    }
}
