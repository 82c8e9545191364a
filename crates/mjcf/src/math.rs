//! Small 3-D helpers that follow MuJoCo's compiler-side utilities
//! (`src/user/user_util.cc`) operation by operation, so that compiled
//! quaternions, frames and inertias come out with MuJoCo's bits.
//!
//! Conventions: quaternions are `(w, x, y, z)`; 3x3 matrices are row-major
//! `[f64; 9]`; a symmetric inertia in "full" form is
//! `[ixx, iyy, izz, ixy, ixz, iyz]`.

/// MuJoCo's `mjEPS` (compiler epsilon).
pub(crate) const MJ_EPS: f64 = 1e-14;
/// MuJoCo's `mjMINVAL` (smallest value in a denominator).
pub(crate) const MJ_MINVAL: f64 = 1e-15;
/// MuJoCo's `mjPI`.
pub(crate) const MJ_PI: f64 = std::f64::consts::PI;

/// Normalise `v` in place and return its previous length (`mjuu_normvec`):
/// a length below `MJ_EPS` returns 0 and leaves `v` alone; a length within
/// `MJ_EPS` of 1 is left unchanged.
pub(crate) fn normvec(v: &mut [f64]) -> f64 {
    let mut nrm = 0.0;
    for x in v.iter() {
        nrm += x * x;
    }
    if nrm < MJ_EPS {
        return 0.0;
    }
    let nrm = nrm.sqrt();
    if (nrm - 1.0).abs() > MJ_EPS {
        for x in v.iter_mut() {
            *x /= nrm;
        }
    }
    nrm
}

/// Cross product `b x c` (`mjuu_crossvec`).
pub(crate) fn cross(b: &[f64; 3], c: &[f64; 3]) -> [f64; 3] {
    [
        b[1] * c[2] - b[2] * c[1],
        b[2] * c[0] - b[0] * c[2],
        b[0] * c[1] - b[1] * c[0],
    ]
}

/// Dot product of two 3-vectors.
pub(crate) fn dot3(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// Product of two unit quaternions, renormalised (`mjuu_mulquat`).
pub(crate) fn mulquat(qa: &[f64; 4], qb: &[f64; 4]) -> [f64; 4] {
    let mut t = [
        qa[0] * qb[0] - qa[1] * qb[1] - qa[2] * qb[2] - qa[3] * qb[3],
        qa[0] * qb[1] + qa[1] * qb[0] + qa[2] * qb[3] - qa[3] * qb[2],
        qa[0] * qb[2] - qa[1] * qb[3] + qa[2] * qb[0] + qa[3] * qb[1],
        qa[0] * qb[3] + qa[1] * qb[2] - qa[2] * qb[1] + qa[3] * qb[0],
    ];
    normvec(&mut t);
    t
}

/// Rotation matrix of a unit quaternion (`mjuu_quat2mat` / `mju_quat2Mat`).
pub(crate) fn quat2mat(q: &[f64; 4]) -> [f64; 9] {
    if q[0] == 1.0 && q[1] == 0.0 && q[2] == 0.0 && q[3] == 0.0 {
        return [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0];
    }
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
    [
        q00 + q11 - q22 - q33,
        2.0 * (q12 - q03),
        2.0 * (q13 + q02),
        2.0 * (q12 + q03),
        q00 - q11 + q22 - q33,
        2.0 * (q23 - q01),
        2.0 * (q13 - q02),
        2.0 * (q23 + q01),
        q00 - q11 - q22 + q33,
    ]
}

/// `A * B` for 3x3 matrices (`mjuu_mulmat`).
fn mulmat(a: &[f64; 9], b: &[f64; 9]) -> [f64; 9] {
    let mut r = [0.0; 9];
    for i in 0..3 {
        for j in 0..3 {
            r[3 * i + j] = a[3 * i] * b[j] + a[3 * i + 1] * b[3 + j] + a[3 * i + 2] * b[6 + j];
        }
    }
    r
}

/// Transpose of a 3x3 matrix.
fn transpose(m: &[f64; 9]) -> [f64; 9] {
    [m[0], m[3], m[6], m[1], m[4], m[7], m[2], m[5], m[8]]
}

/// Quaternion that rotates the z axis onto `vec` (`mjuu_z2quat`); `vec`
/// should be unit length.
pub(crate) fn z2quat(vec: &[f64; 3]) -> [f64; 4] {
    let mut axis = cross(&[0.0, 0.0, 1.0], vec);
    let s = normvec(&mut axis);
    if s < 1e-10 {
        axis = [1.0, 0.0, 0.0];
    }
    let ang = s.atan2(vec[2]);
    let (sh, ch) = ((ang / 2.0).sin(), (ang / 2.0).cos());
    [ch, axis[0] * sh, axis[1] * sh, axis[2] * sh]
}

/// Quaternion of the frame whose axes (matrix columns) are `x, y, z`
/// (`mjuu_frame2quat`).
pub(crate) fn frame2quat(x: &[f64; 3], y: &[f64; 3], z: &[f64; 3]) -> [f64; 4] {
    let m = [x, y, z]; // m[c][r]
    let mut q = [0.0; 4];
    if m[0][0] + m[1][1] + m[2][2] > 0.0 {
        q[0] = 0.5 * (1.0 + m[0][0] + m[1][1] + m[2][2]).sqrt();
        q[1] = 0.25 * (m[1][2] - m[2][1]) / q[0];
        q[2] = 0.25 * (m[2][0] - m[0][2]) / q[0];
        q[3] = 0.25 * (m[0][1] - m[1][0]) / q[0];
    } else if m[0][0] > m[1][1] && m[0][0] > m[2][2] {
        q[1] = 0.5 * (1.0 + m[0][0] - m[1][1] - m[2][2]).sqrt();
        q[0] = 0.25 * (m[1][2] - m[2][1]) / q[1];
        q[2] = 0.25 * (m[1][0] + m[0][1]) / q[1];
        q[3] = 0.25 * (m[2][0] + m[0][2]) / q[1];
    } else if m[1][1] > m[2][2] {
        q[2] = 0.5 * (1.0 - m[0][0] + m[1][1] - m[2][2]).sqrt();
        q[0] = 0.25 * (m[2][0] - m[0][2]) / q[2];
        q[1] = 0.25 * (m[1][0] + m[0][1]) / q[2];
        q[3] = 0.25 * (m[2][1] + m[1][2]) / q[2];
    } else {
        q[3] = 0.5 * (1.0 - m[0][0] - m[1][1] + m[2][2]).sqrt();
        q[0] = 0.25 * (m[0][1] - m[1][0]) / q[3];
        q[1] = 0.25 * (m[2][0] + m[0][2]) / q[3];
        q[2] = 0.25 * (m[2][1] + m[1][2]) / q[3];
    }
    normvec(&mut q);
    q
}

/// An alternative orientation specifier (MJCF's `euler`, `axisangle`,
/// `xyaxes`, `zaxis`), as written (angles in the compiler's unit).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) enum Alt {
    Euler([f64; 3]),
    AxisAngle([f64; 4]),
    XyAxes([f64; 6]),
    ZAxis([f64; 3]),
}

impl Alt {
    /// The MJCF attribute name of this specifier.
    pub(crate) fn attr(&self) -> &'static str {
        match self {
            Alt::Euler(_) => "euler",
            Alt::AxisAngle(_) => "axisangle",
            Alt::XyAxes(_) => "xyaxes",
            Alt::ZAxis(_) => "zaxis",
        }
    }
}

/// Quaternion of an alternative orientation (MuJoCo's `ResolveOrientation`).
/// `degree`: angles are in degrees; `seq`: the compiler's `eulerseq`
/// (validated to `[xyzXYZ]{3}`).
pub(crate) fn resolve_orientation(
    alt: &Alt,
    degree: bool,
    seq: &[u8; 3],
) -> Result<[f64; 4], &'static str> {
    match *alt {
        Alt::AxisAngle(aa) => {
            let mut axis = [aa[0], aa[1], aa[2]];
            let mut angle = aa[3];
            if degree {
                angle = angle / 180.0 * MJ_PI;
            }
            if normvec(&mut axis) < MJ_EPS {
                return Err("axisangle too small");
            }
            let ang2 = angle / 2.0;
            Ok([
                ang2.cos(),
                ang2.sin() * axis[0],
                ang2.sin() * axis[1],
                ang2.sin() * axis[2],
            ])
        }
        Alt::XyAxes(xy) => {
            let mut x = [xy[0], xy[1], xy[2]];
            let mut y = [xy[3], xy[4], xy[5]];
            if normvec(&mut x) < MJ_EPS {
                return Err("xaxis too small");
            }
            let d = dot3(&x, &y);
            y[0] -= x[0] * d;
            y[1] -= x[1] * d;
            y[2] -= x[2] * d;
            if normvec(&mut y) < MJ_EPS {
                return Err("yaxis too small");
            }
            let mut z = cross(&x, &y);
            if normvec(&mut z) < MJ_EPS {
                return Err("cross(xaxis, yaxis) too small");
            }
            Ok(frame2quat(&x, &y, &z))
        }
        Alt::ZAxis(z) => {
            let mut z = z;
            if normvec(&mut z) < MJ_EPS {
                return Err("zaxis too small");
            }
            Ok(z2quat(&z))
        }
        Alt::Euler(e) => {
            let mut euler = e;
            if degree {
                for a in euler.iter_mut() {
                    *a = *a / 180.0 * MJ_PI;
                }
            }
            let mut quat = [1.0, 0.0, 0.0, 0.0];
            for i in 0..3 {
                let mut qrot = [(euler[i] / 2.0).cos(), 0.0, 0.0, 0.0];
                let sa = (euler[i] / 2.0).sin();
                match seq[i] {
                    b'x' | b'X' => qrot[1] = sa,
                    b'y' | b'Y' => qrot[2] = sa,
                    b'z' | b'Z' => qrot[3] = sa,
                    _ => return Err("euler sequence can only contain x, y, z, X, Y, Z"),
                }
                quat = if seq[i].is_ascii_lowercase() {
                    mulquat(&quat, &qrot) // moving axes: post-multiply
                } else {
                    mulquat(&qrot, &quat) // fixed axes: pre-multiply
                };
            }
            normvec(&mut quat);
            Ok(quat)
        }
    }
}

/// `R(quat) diag(local) R(quat)^T` in full form (`mjuu_globalinertia`).
pub(crate) fn globalinertia(local: &[f64; 3], quat: &[f64; 4]) -> [f64; 6] {
    let m = quat2mat(quat);
    let t = [
        m[0] * local[0],
        m[3] * local[0],
        m[6] * local[0],
        m[1] * local[1],
        m[4] * local[1],
        m[7] * local[1],
        m[2] * local[2],
        m[5] * local[2],
        m[8] * local[2],
    ];
    [
        m[0] * t[0] + m[1] * t[3] + m[2] * t[6],
        m[3] * t[1] + m[4] * t[4] + m[5] * t[7],
        m[6] * t[2] + m[7] * t[5] + m[8] * t[8],
        m[0] * t[1] + m[1] * t[4] + m[2] * t[7],
        m[0] * t[2] + m[1] * t[5] + m[2] * t[8],
        m[3] * t[2] + m[4] * t[5] + m[5] * t[8],
    ]
}

/// Parallel-axis term of a point mass at offset `v`, full form
/// (`mjuu_offcenter`).
pub(crate) fn offcenter(mass: f64, v: &[f64; 3]) -> [f64; 6] {
    [
        mass * (v[1] * v[1] + v[2] * v[2]),
        mass * (v[0] * v[0] + v[2] * v[2]),
        mass * (v[0] * v[0] + v[1] * v[1]),
        -mass * v[0] * v[1],
        -mass * v[0] * v[2],
        -mass * v[1] * v[2],
    ]
}

/// Jacobi eigendecomposition of a symmetric 3x3 matrix, eigenvalues in
/// decreasing order, eigenvectors as the columns of `R(quat)`: MuJoCo's
/// `mjuu_eig3` scheme (Jacobi rotations accumulated in a quaternion, then the
/// eigenvalue bubble sort by 90-degree turns).
///
/// Two changes from the published `mjuu_eig3`, which stops once the rotation
/// cosine is within 1e-12 of 1 and so leaves errors near 1e-6 in the
/// inertia tensor: the half-angle sine is computed without cancellation
/// (`|t c| / sqrt(2 (1 + c))` instead of `sqrt(0.5 - 0.5 c)`), and the loop
/// stops when the largest off-diagonal entry is below 1e-15 of the diagonal
/// magnitude. MuJoCo 4.0.1 (the fixtures' version) diagonalises to about
/// 1e-15; this routine agrees with it to about 1e-14 relative in the tensor
/// (measured on random full inertias and multi-geom bodies), and exactly on
/// already diagonal matrices, but not to the last bit of `iquat`.
pub(crate) fn eig3(mat: &[f64; 9]) -> ([f64; 3], [f64; 4]) {
    const EIG_EPS: f64 = 1e-12;
    const STOP_REL: f64 = 1e-15;
    let mut quat = [1.0, 0.0, 0.0, 0.0];
    let mut eigval = [0.0; 3];
    for _ in 0..500 {
        let eigvec = quat2mat(&quat);
        let d = mulmat(&mulmat(&transpose(&eigvec), mat), &eigvec);
        eigval = [d[0], d[4], d[8]];

        let (rk, ck, rotk) = if d[1].abs() > d[2].abs() && d[1].abs() > d[5].abs() {
            (0, 1, 2)
        } else if d[2].abs() > d[5].abs() {
            (0, 2, 1)
        } else {
            (1, 2, 0)
        };
        let off = d[3 * rk + ck];
        if off.abs() <= STOP_REL * (d[0].abs() + d[4].abs() + d[8].abs()) {
            break;
        }
        let tau = (d[4 * ck] - d[4 * rk]) / (2.0 * off);
        let t = if tau >= 0.0 {
            1.0 / (tau + (1.0 + tau * tau).sqrt())
        } else {
            -1.0 / (-tau + (1.0 + tau * tau).sqrt())
        };
        let c = 1.0 / (1.0 + t * t).sqrt();
        // sin of half the rotation angle, free of cancellation
        let h = (t * c).abs() / (2.0 * (1.0 + c)).sqrt();
        if h == 0.0 {
            break;
        }
        let mut rot = [0.0; 4];
        rot[rotk + 1] = if tau >= 0.0 { -h } else { h };
        if rotk == 1 {
            rot[rotk + 1] = -rot[rotk + 1];
        }
        rot[0] = (1.0 - rot[rotk + 1] * rot[rotk + 1]).sqrt();
        normvec(&mut rot);
        quat = mulquat(&quat, &rot);
        normvec(&mut quat);
    }

    // sort eigenvalues in decreasing order (bubble sort: 0, 1, 0)
    for j in 0..3 {
        let j1 = j % 2;
        if eigval[j1] + EIG_EPS < eigval[j1 + 1] {
            eigval.swap(j1, j1 + 1);
            // MuJoCo's literal (15 digits, not FRAC_1_SQRT_2): kept for its bits
            #[allow(clippy::approx_constant)]
            let mut rot = [0.707106781186548, 0.0, 0.0, 0.0];
            rot[(j1 + 2) % 3 + 1] = rot[0];
            quat = mulquat(&quat, &rot);
            normvec(&mut quat);
        }
    }
    (eigval, quat)
}

/// Principal frame and moments of a full inertia `[ixx, iyy, izz, ixy, ixz,
/// iyz]` (`mjuu_fullInertia`).
pub(crate) fn full_inertia(full: &[f64; 6]) -> Result<([f64; 4], [f64; 3]), &'static str> {
    let m = [
        full[0], full[3], full[4], full[3], full[1], full[5], full[4], full[5], full[2],
    ];
    let (eigval, quat) = eig3(&m);
    if eigval[2] < MJ_EPS {
        return Err("inertia must have positive eigenvalues");
    }
    Ok((quat, eigval))
}

/// `R(quat) diag(inertia) R(quat)^T` as a 3x3 matrix, with `R` computed like
/// `mju_quat2Mat`.
pub(crate) fn inertia_tensor(iquat: &[f64; 4], inertia: &[f64; 3]) -> [[f64; 3]; 3] {
    let r = quat2mat(iquat);
    let mut t = [[0.0; 3]; 3];
    for (i, row) in t.iter_mut().enumerate() {
        for (j, v) in row.iter_mut().enumerate() {
            *v = r[3 * i] * inertia[0] * r[3 * j]
                + r[3 * i + 1] * inertia[1] * r[3 * j + 1]
                + r[3 * i + 2] * inertia[2] * r[3 * j + 2];
        }
    }
    t
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() <= 1e-12 * a.abs().max(b.abs()).max(1.0)
    }

    #[test]
    fn normvec_keeps_near_unit_and_tiny_vectors() {
        let mut v = [1.0, 0.0, 0.0, 0.0];
        assert_eq!(normvec(&mut v), 1.0);
        assert_eq!(v, [1.0, 0.0, 0.0, 0.0]);
        let mut z = [0.0, 0.0, 0.0];
        assert_eq!(normvec(&mut z), 0.0);
        let mut a = [0.0, 2.0, 0.0];
        assert_eq!(normvec(&mut a), 2.0);
        assert_eq!(a, [0.0, 1.0, 0.0]);
    }

    #[test]
    fn z2quat_rotates_z_onto_the_vector() {
        for v in [
            [1.0, 0.0, 0.0],
            [0.0, 0.6, 0.8],
            [0.0, 0.0, -1.0],
            [0.0, 0.0, 1.0],
        ] {
            let q = z2quat(&v);
            let m = quat2mat(&q);
            // third column of R is R * e_z
            assert!(close(m[2], v[0]) && close(m[5], v[1]) && close(m[8], v[2]));
        }
        // MuJoCo's 180-degree flip about x for -z (cartpole pole iquat)
        assert_eq!(
            z2quat(&[0.0, 0.0, -1.0]),
            [6.123233995736766e-17, 1.0, 0.0, 0.0]
        );
    }

    #[test]
    fn euler_xyz_matches_successive_rotations() {
        let q = resolve_orientation(&Alt::Euler([0.0, 0.0, 30.0]), true, b"xyz").unwrap();
        assert_eq!(q, [0.9659258262890683, 0.0, 0.0, 0.25881904510252074]);
        // intrinsic xyz == Rx * Ry * Rz
        let e = [0.3, -0.2, 0.7];
        let q = resolve_orientation(&Alt::Euler(e), false, b"xyz").unwrap();
        let qx = [(e[0] / 2.0).cos(), (e[0] / 2.0).sin(), 0.0, 0.0];
        let qy = [(e[1] / 2.0).cos(), 0.0, (e[1] / 2.0).sin(), 0.0];
        let qz = [(e[2] / 2.0).cos(), 0.0, 0.0, (e[2] / 2.0).sin()];
        let r = mulquat(&mulquat(&qx, &qy), &qz);
        for k in 0..4 {
            assert!(close(q[k], r[k]));
        }
        // extrinsic XYZ == Rz * Ry * Rx
        let q = resolve_orientation(&Alt::Euler(e), false, b"XYZ").unwrap();
        let r = mulquat(&mulquat(&qz, &qy), &qx);
        for k in 0..4 {
            assert!(close(q[k], r[k]));
        }
    }

    #[test]
    fn axisangle_and_xyaxes_agree() {
        let a = resolve_orientation(&Alt::AxisAngle([0.0, 0.0, 2.0, 90.0]), true, b"xyz").unwrap();
        let b = resolve_orientation(&Alt::XyAxes([0.0, 1.0, 0.0, -1.0, 0.0, 0.0]), true, b"xyz")
            .unwrap();
        for k in 0..4 {
            assert!((a[k] - b[k]).abs() < 1e-15, "{a:?} {b:?}");
        }
        assert!(resolve_orientation(&Alt::AxisAngle([0.0; 4]), true, b"xyz").is_err());
        assert!(resolve_orientation(&Alt::ZAxis([0.0; 3]), true, b"xyz").is_err());
    }

    #[test]
    fn eig3_diagonalises_and_sorts_descending() {
        // a rotated diagonal inertia
        let q = {
            let mut q = [0.9, 0.1, -0.3, 0.2];
            normvec(&mut q);
            q
        };
        let full = globalinertia(&[1.0, 3.0, 2.0], &q);
        let (quat, vals) = full_inertia(&full).unwrap();
        let near = |a: f64, b: f64| (a - b).abs() < 1e-13;
        assert!(
            near(vals[0], 3.0) && near(vals[1], 2.0) && near(vals[2], 1.0),
            "{vals:?}"
        );
        let back = globalinertia(&vals, &quat);
        for k in 0..6 {
            assert!(near(back[k], full[k]), "{back:?} {full:?}");
        }
        // an already diagonal matrix is returned as is, sorted descending
        let (q, v) = full_inertia(&[1.0, 3.0, 2.0, 0.0, 0.0, 0.0]).unwrap();
        assert_eq!(v, [3.0, 2.0, 1.0]);
        let t = inertia_tensor(&q, &v);
        for (k, want) in [1.0, 3.0, 2.0].iter().enumerate() {
            assert!(close(t[k][k], *want), "{t:?}");
        }
        assert!(full_inertia(&[1.0, 1.0, 0.0, 0.0, 0.0, 0.0]).is_err());
    }

    #[test]
    fn inertia_tensor_of_identity_frame_is_diagonal() {
        let t = inertia_tensor(&[1.0, 0.0, 0.0, 0.0], &[1.0, 2.0, 3.0]);
        assert_eq!(t, [[1.0, 0.0, 0.0], [0.0, 2.0, 0.0], [0.0, 0.0, 3.0]]);
    }
}
