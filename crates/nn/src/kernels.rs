//! Fused, allocation-free row kernels around the GEMMs. Each public kernel is
//! compiled for several ISAs (see [`crate::simd`]); all use plain IEEE
//! arithmetic in a fixed order, so results do not depend on the ISA.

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
fn head_small_body<M: MulAdd>(hin: &[f32], wt: &[f32], b: &[f32], out: &mut [f32]) {
    let n_out = b.len();
    let h = wt.len() / n_out;
    for (hr, orow) in hin.chunks_exact(h).zip(out.chunks_exact_mut(n_out)) {
        for (o, ov) in orow.iter_mut().enumerate() {
            *ov = dot(hr, &wt[o * h..(o + 1) * h]) + b[o];
        }
    }
}
multiversion! {
    /// Linear head for a narrow output: `out[r][o] = <hin[r], wt[o]> + b[o]`,
    /// with `wt: [n_out, h]` the transposed weight.
    fn head_small => head_small_body(hin: &[f32], wt: &[f32], b: &[f32], out: &mut [f32])
}

#[inline(always)]
fn head_back_small_body<M: MulAdd>(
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
multiversion! {
    /// Backward through a narrow linear head and the tanh below it, one pass:
    /// `dwt += d_out^T h2` (as `[n_out, h]`), `db3 += colsum(d_out)`,
    /// `dz = (d_out wt) * (1 - h2²)`, `db2 += colsum(dz)`.
    fn head_back_small => head_back_small_body(
        h2: &[f32],
        d_out: &[f32],
        wt: &[f32],
        dz: &mut [f32],
        dwt: &mut [f32],
        db3: &mut [f32],
        db2: &mut [f32],
    )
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
    }
}
