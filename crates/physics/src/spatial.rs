//! Small fixed-size spatial algebra (MuJoCo's `engine_util_spatial.c`
//! conventions): quaternions `(w, x, y, z)`, row-major 3x3 matrices,
//! spatial vectors `[angular; linear]`, 10-vector inertias
//! `[I00 I11 I22 I01 I02 I12, m c, m]`. All `#[inline(always)]`.

use crate::real::Real;

/// `a + b`
#[inline(always)]
pub fn add3<R: Real>(a: [R; 3], b: [R; 3]) -> [R; 3] {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}

/// `a - b`
#[inline(always)]
pub fn sub3<R: Real>(a: [R; 3], b: [R; 3]) -> [R; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

/// `a * s`
#[inline(always)]
pub fn scl3<R: Real>(a: [R; 3], s: R) -> [R; 3] {
    [a[0] * s, a[1] * s, a[2] * s]
}

/// `a x b`
#[inline(always)]
pub fn cross3<R: Real>(a: [R; 3], b: [R; 3]) -> [R; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

/// `mat * v` (mju_mulMatVec3)
#[inline(always)]
pub fn mat_vec3<R: Real>(m: &[R; 9], v: [R; 3]) -> [R; 3] {
    [
        m[0] * v[0] + m[1] * v[1] + m[2] * v[2],
        m[3] * v[0] + m[4] * v[1] + m[5] * v[2],
        m[6] * v[0] + m[7] * v[1] + m[8] * v[2],
    ]
}

/// `q1 * q2` (mju_mulQuat)
#[inline(always)]
pub fn quat_mul<R: Real>(a: [R; 4], b: [R; 4]) -> [R; 4] {
    [
        a[0] * b[0] - a[1] * b[1] - a[2] * b[2] - a[3] * b[3],
        a[0] * b[1] + a[1] * b[0] + a[2] * b[3] - a[3] * b[2],
        a[0] * b[2] - a[1] * b[3] + a[2] * b[0] + a[3] * b[1],
        a[0] * b[3] + a[1] * b[2] - a[2] * b[1] + a[3] * b[0],
    ]
}

/// Rotates `v` by the unit quaternion `q` (mju_rotVecQuat):
/// `t = w v + q_xyz x v`, `v + 2 q_xyz x t`.
#[inline(always)]
pub fn rot_vec_quat<R: Real>(v: [R; 3], q: [R; 4]) -> [R; 3] {
    let u = [q[1], q[2], q[3]];
    let t = add3(scl3(v, q[0]), cross3(u, v));
    let c = cross3(u, t);
    let two = R::splat(2.0);
    [v[0] + two * c[0], v[1] + two * c[1], v[2] + two * c[2]]
}

/// A body's `(xquat, xmat, ximat)` from its normalised `xquat` and its
/// `body_iquat` (mj_kinematics' last lines for a body; `iquat_identity`:
/// `iquat` is exactly the identity, `ximat = xmat`).
#[inline(always)]
pub fn body_rotation<R: Real>(
    xquat: [R; 4],
    iquat: [R; 4],
    iquat_identity: bool,
) -> ([R; 4], [R; 9], [R; 9]) {
    let xmat = quat2mat(xquat);
    let ximat = if iquat_identity {
        xmat
    } else {
        quat2mat(quat_mul(xquat, iquat))
    };
    (xquat, xmat, ximat)
}

/// Rotation matrix of a unit quaternion (mju_quat2Mat).
#[inline(always)]
pub fn quat2mat<R: Real>(q: [R; 4]) -> [R; 9] {
    let q00 = q[0] * q[0];
    let q01 = q[0] * q[1];
    let q02 = q[0] * q[2];
    let q03 = q[0] * q[3];
    let q11 = q[1] * q[1];
    let q12 = q[1] * q[2];
    let q13 = q[1] * q[3];
    let q22 = q[2] * q[2];
    let q23 = q[2] * q[3];
    let q33 = q[3] * q[3];
    let two = R::splat(2.0);
    [
        q00 + q11 - q22 - q33,
        two * (q12 - q03),
        two * (q13 + q02),
        two * (q12 + q03),
        q00 - q11 + q22 - q33,
        two * (q23 - q01),
        two * (q13 - q02),
        two * (q23 + q01),
        q00 - q11 - q22 + q33,
    ]
}

/// Normalises a quaternion as mju_normalize4 does: unchanged if its norm is
/// within mjMINVAL of 1, (1,0,0,0) if the norm is below mjMINVAL.
#[inline(always)]
pub fn normalize4<R: Real>(q: [R; 4]) -> [R; 4] {
    let n = (q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]).sqrt();
    let one = R::splat(1.0);
    let z = R::default();
    let minval = R::splat(crate::consts::MINVAL);
    let inv = one / n;
    let close = (n - one).abs();
    #[inline(always)]
    fn f<R: Real>(n: R, close: R, minval: R, inv: R, x: R, dflt: R) -> R {
        n.select_lt(minval, dflt, close.select_gt(minval, x * inv, x))
    }
    [
        f(n, close, minval, inv, q[0], one),
        f(n, close, minval, inv, q[1], z),
        f(n, close, minval, inv, q[2], z),
        f(n, close, minval, inv, q[3], z),
    ]
}

/// [`rot_vec_quat`] of the unit vector `e_k`, without the products by its
/// zeros: the same value (an exact zero may differ in sign).
#[inline(always)]
pub fn rot_unit_quat<R: Real>(k: usize, q: [R; 4]) -> [R; 3] {
    let u = [q[1], q[2], q[3]];
    // t = q0 e_k + u x e_k
    let t = match k {
        0 => [q[0], u[2], -u[1]],
        1 => [-u[2], q[0], u[0]],
        _ => [u[1], -u[0], q[0]],
    };
    let c = cross3(u, t);
    let two = R::splat(2.0);
    let mut r = [two * c[0], two * c[1], two * c[2]];
    r[k] = R::splat(1.0) + r[k];
    r
}

/// `quat_mul(a, (c, s e_k))`: a quaternion times the rotation about the
/// unit axis `e_k` with `cos(angle/2) = c`, `sin(angle/2) = s` (what
/// [`axis_angle_quat`] gives), without the products by its zeros: the
/// same value (an exact zero may differ in sign).
#[inline(always)]
pub fn quat_mul_unit<R: Real>(a: [R; 4], k: usize, c: R, s: R) -> [R; 4] {
    match k {
        0 => [
            a[0] * c - a[1] * s,
            a[0] * s + a[1] * c,
            a[2] * c + a[3] * s,
            a[3] * c - a[2] * s,
        ],
        1 => [
            a[0] * c - a[2] * s,
            a[1] * c - a[3] * s,
            a[0] * s + a[2] * c,
            a[1] * s + a[3] * c,
        ],
        _ => [
            a[0] * c - a[3] * s,
            a[1] * c + a[2] * s,
            a[2] * c - a[1] * s,
            a[0] * s + a[3] * c,
        ],
    }
}

/// `(cos(a/2), axis sin(a/2))` (mju_axisAngle2Quat)
#[inline(always)]
pub fn axis_angle_quat<R: Real>(axis: [R; 3], angle: R) -> [R; 4] {
    let (s, c) = (angle * R::splat(0.5)).sin_cos();
    [c, axis[0] * s, axis[1] * s, axis[2] * s]
}

/// `dexp^-1(theta) w = w + theta x w / 2 + c(|theta|) theta x (theta x w)`,
/// `c(t) = (1 - (t/2) cot(t/2)) / t^2`: the rate of the exponential
/// coordinates `theta` of a rotation `q0 exp(theta)` turning at body-frame
/// angular velocity `w` (Bortz's equation). Below `t = 0.1`, `c` is its
/// series to `t^6` (the closed form loses digits to cancellation there;
/// the series' first omitted term is below 3e-17 of `c`).
#[inline(always)]
pub fn dexp_inv<R: Real>(theta: [R; 3], w: [R; 3]) -> [R; 3] {
    let t2 = theta[0] * theta[0] + theta[1] * theta[1] + theta[2] * theta[2];
    let t = t2.sqrt();
    let series = R::splat(1.0 / 12.0)
        + t2 * (R::splat(1.0 / 720.0)
            + t2 * (R::splat(1.0 / 30240.0) + t2 * R::splat(1.0 / 1209600.0)));
    let small = t.lt_mask(R::splat(0.1));
    // the closed form, on a safe angle where the series is used
    let x = R::blend(small, R::splat(1.0), t * R::splat(0.5));
    let (s, co) = x.sin_cos();
    let closed = (R::splat(1.0) - x * co / s) / (x * x * R::splat(4.0));
    let k = R::blend(small, series, closed);
    let tw = cross3(theta, w);
    let ttw = cross3(theta, tw);
    let half = R::splat(0.5);
    [
        w[0] + tw[0] * half + ttw[0] * k,
        w[1] + tw[1] * half + ttw[1] * k,
        w[2] + tw[2] * half + ttw[2] * k,
    ]
}

/// `dot(a, b)` of 6-vectors, summed left to right.
#[inline(always)]
pub fn dot6<R: Real>(a: &[R; 6], b: &[R; 6]) -> R {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2] + a[3] * b[3] + a[4] * b[4] + a[5] * b[5]
}

/// `inertia * v` for a 10-vector inertia and a 6-vector motion
/// (mju_mulInertVec).
#[inline(always)]
pub fn mul_inert_vec<R: Real>(i: &[R; 10], v: &[R; 6]) -> [R; 6] {
    [
        i[0] * v[0] + i[3] * v[1] + i[4] * v[2] - i[8] * v[4] + i[7] * v[5],
        i[3] * v[0] + i[1] * v[1] + i[5] * v[2] + i[8] * v[3] - i[6] * v[5],
        i[4] * v[0] + i[5] * v[1] + i[2] * v[2] - i[7] * v[3] + i[6] * v[4],
        i[8] * v[1] - i[7] * v[2] + i[9] * v[3],
        i[6] * v[2] - i[8] * v[0] + i[9] * v[4],
        i[7] * v[0] - i[6] * v[1] + i[9] * v[5],
    ]
}

/// Spatial motion cross product `vel x v` (mju_crossMotion).
#[inline(always)]
pub fn cross_motion<R: Real>(vel: &[R; 6], v: &[R; 6]) -> [R; 6] {
    [
        -vel[2] * v[1] + vel[1] * v[2],
        vel[2] * v[0] - vel[0] * v[2],
        -vel[1] * v[0] + vel[0] * v[1],
        (-vel[2] * v[4] + vel[1] * v[5]) + (-vel[5] * v[1] + vel[4] * v[2]),
        (vel[2] * v[3] - vel[0] * v[5]) + (vel[5] * v[0] - vel[3] * v[2]),
        (-vel[1] * v[3] + vel[0] * v[4]) + (-vel[4] * v[0] + vel[3] * v[1]),
    ]
}

/// Spatial force cross product `vel x* f` (mju_crossForce).
#[inline(always)]
pub fn cross_force<R: Real>(vel: &[R; 6], f: &[R; 6]) -> [R; 6] {
    [
        (-vel[2] * f[1] + vel[1] * f[2]) + (-vel[5] * f[4] + vel[4] * f[5]),
        (vel[2] * f[0] - vel[0] * f[2]) + (vel[5] * f[3] - vel[3] * f[5]),
        (-vel[1] * f[0] + vel[0] * f[1]) + (-vel[4] * f[3] + vel[3] * f[4]),
        -vel[2] * f[4] + vel[1] * f[5],
        vel[2] * f[3] - vel[0] * f[5],
        -vel[1] * f[3] + vel[0] * f[4],
    ]
}

/// Inertia of a body about a point, in world orientation (mju_inertCom):
/// `R diag(inert) R'` plus the parallel-axis term for the COM offset
/// `dif` (COM minus reference point), as a 10-vector.
#[inline(always)]
pub fn inert_com<R: Real>(inert: [R; 3], mat: &[R; 9], dif: [R; 3], mass: R) -> [R; 10] {
    // entries (a, b) of mat diag(inert) mat'
    #[inline(always)]
    fn e<R: Real>(mat: &[R; 9], inert: &[R; 3], a: usize, b: usize) -> R {
        mat[3 * a] * inert[0] * mat[3 * b]
            + mat[3 * a + 1] * inert[1] * mat[3 * b + 1]
            + mat[3 * a + 2] * inert[2] * mat[3 * b + 2]
    }
    let [dx, dy, dz] = dif;
    [
        e(mat, &inert, 0, 0) + mass * (dy * dy + dz * dz),
        e(mat, &inert, 1, 1) + mass * (dx * dx + dz * dz),
        e(mat, &inert, 2, 2) + mass * (dx * dx + dy * dy),
        e(mat, &inert, 0, 1) - mass * dx * dy,
        e(mat, &inert, 0, 2) - mass * dx * dz,
        e(mat, &inert, 1, 2) - mass * dy * dz,
        mass * dx,
        mass * dy,
        mass * dz,
        mass,
    ]
}

/// Normalises a 3-vector as mju_normalize3 does: `(v / |v|, |v|)`, or
/// `((1, 0, 0), |v|)` where `|v| < mjMINVAL`.
#[inline(always)]
pub fn normalize3<R: Real>(v: [R; 3]) -> ([R; 3], R) {
    let n = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
    let tiny = n.lt_mask(R::splat(crate::consts::MINVAL));
    // the reciprocal of a lane that takes the default is not used (and
    // kept finite)
    let inv = R::splat(1.0) / R::blend(tiny, R::splat(1.0), n);
    (
        [
            R::blend(tiny, R::splat(1.0), v[0] * inv),
            R::blend(tiny, R::default(), v[1] * inv),
            R::blend(tiny, R::default(), v[2] * inv),
        ],
        n,
    )
}

/// `atan2(y, x)` for `y >= 0` (a result in `[0, pi]`), lane by lane with
/// the four arithmetic operations and `sqrt` only (the same bits in every
/// lane type and on every instruction set; within a few ulp of the
/// correctly rounded value). Reduction: `|x|` against `y` to an argument
/// `t` in `[0, 1]`, `t > tan(pi/8)` to `(t - 1) / (t + 1)` (plus `pi/4`),
/// then one half-angle step `u / (1 + sqrt(1 + u^2))` to `|v| <= 0.199`,
/// where 13 terms of the Taylor series of `atan` are exact to f64.
#[inline(always)]
pub fn atan2_pos<R: Real>(y: R, x: R) -> R {
    use core::f64::consts::{FRAC_PI_2, FRAC_PI_4, PI};
    let sp = R::splat;
    let one = sp(1.0);
    let z = R::default();
    let ax = x.abs();
    let num = y.min(ax);
    let den = y.max(ax);
    // atan2(0, 0) = 0
    let t = num / R::blend(den.eq_mask(z), one, den);
    let big = t.gt_mask(sp(0.414_213_562_373_095_03));
    let u = R::blend(big, (t - one) / (t + one), t);
    let v = u / (one + (one + u * u).sqrt());
    let w = v * v;
    // Σ_{k=0..12} (-1)^k w^k / (2k + 1) = c_0 - w (c_1 - w (c_2 - ...))
    let mut p = sp(1.0 / 25.0);
    for k in (0..12).rev() {
        p = sp(1.0 / (2 * k + 1) as f64) - w * p;
    }
    let r = sp(2.0) * (v * p);
    let r = R::blend(big, sp(FRAC_PI_4) + r, r);
    let r = R::blend(y.gt_mask(ax), sp(FRAC_PI_2) - r, r);
    R::blend(x.lt_mask(z), sp(PI) - r, r)
}

/// mju_quat2Vel with `dt = 1`: the rotation vector `axis * angle` of a
/// unit quaternion, with the angle in `(-pi, pi]` (the vector part
/// normalised by [`normalize3`]: `(1, 0, 0)` when it is below mjMINVAL).
#[inline(always)]
pub fn quat2vel<R: Real>(q: [R; 4]) -> [R; 3] {
    use core::f64::consts::PI;
    let (axis, sin_a_2) = normalize3([q[1], q[2], q[3]]);
    let speed = R::splat(2.0) * atan2_pos(sin_a_2, q[0]);
    let speed = R::blend(
        speed.gt_mask(R::splat(PI)),
        speed - R::splat(2.0 * PI),
        speed,
    );
    scl3(axis, speed)
}

/// mju_subQuat: the rotation vector `v` with `qb * quat(v) = qa`
/// (`quat2vel(conj(qb) * qa)`).
#[inline(always)]
pub fn sub_quat<R: Real>(qa: [R; 4], qb: [R; 4]) -> [R; 3] {
    let neg = [qb[0], -qb[1], -qb[2], -qb[3]];
    quat2vel(quat_mul(neg, qa))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rotations_agree() {
        let q = normalize4([0.9f64, 0.1, -0.3, 0.2]);
        let m = quat2mat(q);
        let v = [0.3, -1.2, 2.0];
        let a = rot_vec_quat(v, q);
        let b = mat_vec3(&m, v);
        for k in 0..3 {
            assert!((a[k] - b[k]).abs() < 1e-15);
        }
        // q * conj(q) = identity
        let c = quat_mul(q, [q[0], -q[1], -q[2], -q[3]]);
        assert!((c[0] - 1.0).abs() < 1e-15 && c[1].abs() < 1e-16);
        // a 90 degree turn about z maps x to y
        let qz = axis_angle_quat([0.0, 0.0, 1.0], std::f64::consts::FRAC_PI_2);
        let r = rot_vec_quat([1.0, 0.0, 0.0], qz);
        assert!(r[0].abs() < 1e-15 && (r[1] - 1.0).abs() < 1e-15, "{r:?}");
    }

    #[test]
    fn cross_products_are_duals() {
        // (v x m) . f = - m . (v x* f)
        let v = [0.1, 0.2, -0.3, 0.4, 0.5, -0.6];
        let mo = [1.0, -2.0, 0.5, 0.25, 3.0, 1.5];
        let f = [0.7, 0.1, -0.2, 0.9, -1.1, 0.3];
        let lhs = dot6(&cross_motion(&v, &mo), &f);
        let rhs = -dot6(&mo, &cross_force(&v, &f));
        assert!((lhs - rhs).abs() < 1e-14);
    }

    #[test]
    fn inertia_of_a_point_mass() {
        let i = inert_com(
            [0.0; 3],
            &quat2mat([1.0, 0.0, 0.0, 0.0]),
            [0.0, 0.0, 2.0],
            3.0,
        );
        // I = m (|d|^2 1 - d d') = diag(12, 12, 0)
        assert_eq!(&i[..6], &[12.0, 12.0, 0.0, 0.0, 0.0, 0.0]);
        // momentum of a pure rotation about x: linear part m (w x (-d))
        let f = mul_inert_vec(&i, &[1.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
        assert_eq!(f, [12.0, 0.0, 0.0, 0.0, -6.0, 0.0]);
    }

    /// ulps between two f64 values of the same sign
    fn ulps(a: f64, b: f64) -> u64 {
        (a.to_bits() as i64 - b.to_bits() as i64).unsigned_abs()
    }

    #[test]
    fn unit_axis_rotations_are_the_general_ones() {
        // rot_unit_quat and quat_mul_unit against rot_vec_quat and
        // quat_mul with axis_angle_quat: the same bits, but for the sign
        // of an exact zero
        fn same<const N: usize>(a: [f64; N], b: [f64; N], what: &str) {
            for (x, y) in a.iter().zip(&b) {
                assert!(
                    x.to_bits() == y.to_bits() || (*x == 0.0 && *y == 0.0),
                    "{what}: {a:?} {b:?}"
                );
            }
        }
        let mut x = 0.37f64;
        let mut next = || {
            x = (x * 7919.0 + 0.1234).fract();
            2.0 * x - 1.0
        };
        for _ in 0..2000 {
            let q = normalize4([next(), next(), next(), next()]);
            let angle = 4.0 * next();
            for k in 0..3 {
                let mut e = [0.0; 3];
                e[k] = 1.0;
                same(
                    rot_unit_quat(k, q),
                    rot_vec_quat(e, q),
                    &format!("k {k} q {q:?}"),
                );
                let (s, c) = Real::sin_cos(angle * 0.5);
                let general = quat_mul(q, axis_angle_quat(e, angle));
                same(
                    quat_mul_unit(q, k, c, s),
                    general,
                    &format!("k {k} q {q:?} a {angle}"),
                );
            }
        }
        // a planar chain: rotations about y keep x and z exactly zero
        let q = quat_mul_unit([1.0, 0.0, 0.0, 0.0], 1, 0.6f64, 0.8);
        assert_eq!(q, [0.6, 0.0, 0.8, 0.0]);
        use crate::real::F64x8;
        let lanes = F64x8::from_f64_lanes(|l| l as f64 * 0.1);
        let ql = [lanes, F64x8::splat(0.2), lanes, F64x8::splat(-0.3)];
        let r = rot_unit_quat(2, ql);
        let g = rot_vec_quat(
            [F64x8::splat(0.0), F64x8::splat(0.0), F64x8::splat(1.0)],
            ql,
        );
        for l in 0..8 {
            same(r.map(|v| v.lane(l)), g.map(|v| v.lane(l)), "lanes");
        }
    }

    #[test]
    #[allow(clippy::needless_range_loop)]
    fn atan2_pos_is_within_a_few_ulp_of_libm() {
        use crate::real::F64x8;
        // a deterministic spread over (y, x), y >= 0: all octants' edges,
        // tiny and huge ratios
        let mut worst = 0u64;
        let mut cases = vec![(0.0, 1.0), (0.0, -1.0), (1.0, 0.0), (1.0, 1.0), (1.0, -1.0)];
        let mut s = 12345u64;
        for _ in 0..20000 {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            let a = (s >> 11) as f64 / (1u64 << 53) as f64;
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            let b = (s >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0;
            let e = ((s >> 3) % 40) as i32 - 20;
            cases.push((a * 2f64.powi(e), b));
            cases.push((a.sin().abs(), a.cos() * b.signum()));
        }
        for &(y, x) in &cases {
            let got = atan2_pos(y, x);
            let want = y.atan2(x);
            if want == 0.0 {
                assert_eq!(got, 0.0, "atan2({y}, {x})");
                continue;
            }
            worst = worst.max(ulps(got, want));
            // lanes: the same bits
            let l = atan2_pos(F64x8::splat(y), F64x8::splat(x));
            assert_eq!(l.lane(3).to_bits(), got.to_bits());
        }
        assert!(worst <= 4, "worst {worst} ulp");
        // f32: within a few f32 ulp of the f64 value
        for &(y, x) in &cases {
            let got = atan2_pos(y as f32, x as f32) as f64;
            let want = (y as f32 as f64).atan2(x as f32 as f64);
            assert!(
                (got - want).abs() <= 4.0 * f32::EPSILON as f64 * want.abs().max(1e-30),
                "atan2({y}, {x}): {got} vs {want}"
            );
        }
    }

    #[test]
    #[allow(clippy::needless_range_loop)]
    fn quat2vel_edge_cases() {
        use std::f64::consts::PI;
        // identity: zero rotation, mju_normalize3's default axis inside
        assert_eq!(quat2vel([1.0f64, 0.0, 0.0, 0.0]), [0.0; 3]);
        // -identity is the same rotation
        let r = quat2vel([-1.0f64, 0.0, 0.0, 0.0]);
        assert!(r.iter().all(|x| x.abs() < 1e-300), "{r:?}");
        // a turn of t about n, t < pi: t n
        let n = {
            let v = [0.3f64, -0.5, 0.8];
            let l = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
            v.map(|x| x / l)
        };
        for t in [1e-9, 0.3, 1.0, 2.5, PI - 1e-7] {
            let q = axis_angle_quat(n, t);
            let r = quat2vel(q);
            for k in 0..3 {
                assert!((r[k] - t * n[k]).abs() < 4e-16 * t.max(1.0), "t {t}: {r:?}");
            }
            // -q: the same rotation vector (angle kept in (-pi, pi])
            let r2 = quat2vel(q.map(|x| -x));
            for k in 0..3 {
                assert!((r2[k] - r[k]).abs() < 4e-15, "t {t}: {r2:?} vs {r:?}");
            }
        }
        // just beyond pi (w < 0): the short way round, 2 pi - t about -n
        let t = PI + 1e-6;
        let r = quat2vel(axis_angle_quat(n, t));
        for k in 0..3 {
            assert!((r[k] + (2.0 * PI - t) * n[k]).abs() < 1e-12, "{r:?}");
        }
        // exactly half a turn: +pi about n (MuJoCo keeps speed = pi)
        let r = quat2vel([0.0, n[0], n[1], n[2]]);
        for k in 0..3 {
            assert!((r[k] - PI * n[k]).abs() < 1e-15, "{r:?}");
        }
        // sub_quat: qb * quat(sub_quat(qa, qb)) = qa
        let qa = normalize4([0.6f64, -0.2, 0.7, 0.1]);
        let qb = normalize4([0.9f64, 0.3, -0.1, 0.2]);
        let v = sub_quat(qa, qb);
        let (dir, ang) = normalize3(v);
        let back = quat_mul(qb, axis_angle_quat(dir, ang));
        for k in 0..4 {
            assert!((back[k] - qa[k]).abs() < 1e-15, "{back:?} vs {qa:?}");
        }
        // normalize3 below mjMINVAL: (1, 0, 0) and the norm
        let (d, l) = normalize3([1e-16f64, 0.0, 0.0]);
        assert_eq!((d, l), ([1.0, 0.0, 0.0], 1e-16));
    }

    #[test]
    fn dexp_inv_is_the_rate_of_the_exponential_coordinates() {
        // exp(theta + eps dexp_inv(theta, w)) = exp(theta) exp(eps w) + O(eps^2),
        // on both sides of the series' threshold
        let expq = |v: [f64; 3]| {
            let n = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
            axis_angle_quat([v[0] / n, v[1] / n, v[2] / n], n)
        };
        let w = [0.7, -1.3, 0.4];
        for theta in [[0.03, -0.02, 0.05], [0.9, 0.4, -0.6], [1e-9, 2e-9, 0.0]] {
            let eps = 1e-7;
            let u = dexp_inv(theta, w);
            let a = expq([
                theta[0] + eps * u[0],
                theta[1] + eps * u[1],
                theta[2] + eps * u[2],
            ]);
            let b = quat_mul(expq(theta), expq([eps * w[0], eps * w[1], eps * w[2]]));
            for k in 0..4 {
                assert!((a[k] - b[k]).abs() < 1e-13, "{theta:?}: {a:?} vs {b:?}");
            }
        }
        // the two forms of c agree at the threshold: `1 - c t^2` moves by
        // 2 c t dt = 3.3e-14 between the two points; a wrong series term
        // would show as 1e-6 or more
        let at = |t: f64| dexp_inv([t, 0.0, 0.0], [0.0, 1.0, 0.0])[1];
        assert!((at(0.1 - 1e-12) - at(0.1 + 1e-12)).abs() < 1e-13);
    }
}
