//! Volume and principal moments of inertia of primitive geoms, as MuJoCo's
//! compiler computes them for solid geoms (`mjCGeom::GetVolume` and
//! `mjCGeom::SetInertia` with `shellinertia="false"`).
//!
//! `size` is MuJoCo's compiled `geom_size`: sphere `[r]`, capsule and
//! cylinder `[r, half_length]`, ellipsoid and box `[a, b, c]` half-sizes.
//! The moments are about the geom's centre, in the geom frame (the z axis is
//! the capsule/cylinder axis).

use horde_physics::GeomType;
use std::f64::consts::PI;

/// Solid volume of a geom.
pub fn geom_volume(kind: GeomType, size: &[f64; 3]) -> f64 {
    match kind {
        GeomType::Sphere => 4.0 * PI * size[0] * size[0] * size[0] / 3.0,
        GeomType::Capsule => {
            let (r, h) = (size[0], 2.0 * size[1]);
            PI * (r * r * h + 4.0 * r * r * r / 3.0)
        }
        GeomType::Cylinder => {
            let (r, h) = (size[0], 2.0 * size[1]);
            PI * r * r * h
        }
        GeomType::Ellipsoid => 4.0 * PI * size[0] * size[1] * size[2] / 3.0,
        GeomType::Box => size[0] * size[1] * size[2] * 8.0,
        GeomType::Plane => 0.0,
    }
}

/// Principal moments of inertia of a solid geom of mass `mass`, about its
/// centre, in geom-axis order. A capsule is a cylinder plus two hemispheres,
/// each displaced along the axis with its own centre of mass (MuJoCo's
/// formula).
pub fn geom_inertia(kind: GeomType, size: &[f64; 3], mass: f64) -> [f64; 3] {
    match kind {
        GeomType::Sphere => {
            let i = 2.0 * mass * size[0] * size[0] / 5.0;
            [i, i, i]
        }
        GeomType::Capsule => {
            let (r, h) = (size[0], 2.0 * size[1]);
            let sphere_mass = mass * 4.0 * r / (4.0 * r + 3.0 * h);
            let cylinder_mass = mass - sphere_mass;
            let mut i0 = cylinder_mass * (3.0 * r * r + h * h) / 12.0;
            let mut i2 = cylinder_mass * r * r / 2.0;
            let sphere_inertia = 2.0 * sphere_mass * r * r / 5.0;
            i0 += sphere_inertia + sphere_mass * h * (3.0 * r + 2.0 * h) / 8.0;
            i2 += sphere_inertia;
            [i0, i0, i2]
        }
        GeomType::Cylinder => {
            let (r, h) = (size[0], 2.0 * size[1]);
            let i0 = mass * (3.0 * r * r + h * h) / 12.0;
            [i0, i0, mass * r * r / 2.0]
        }
        GeomType::Ellipsoid => {
            let (s00, s11, s22) = (size[0] * size[0], size[1] * size[1], size[2] * size[2]);
            [
                mass * (s11 + s22) / 5.0,
                mass * (s00 + s22) / 5.0,
                mass * (s00 + s11) / 5.0,
            ]
        }
        GeomType::Box => {
            let (s00, s11, s22) = (size[0] * size[0], size[1] * size[1], size[2] * size[2]);
            [
                mass * (s11 + s22) / 3.0,
                mass * (s00 + s22) / 3.0,
                mass * (s00 + s11) / 3.0,
            ]
        }
        GeomType::Plane => [0.0; 3],
    }
}

/// Number of `size` entries a geom type uses (MuJoCo's `mjGEOMINFO`); each
/// must be positive.
pub(crate) fn size_count(kind: GeomType) -> usize {
    match kind {
        GeomType::Sphere => 1,
        GeomType::Capsule | GeomType::Cylinder => 2,
        GeomType::Ellipsoid | GeomType::Box => 3,
        GeomType::Plane => 0,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn assert_close(a: f64, b: f64) {
        assert!(
            (a - b).abs() <= 1e-13 * a.abs().max(b.abs()),
            "{a} vs {b} (diff {})",
            a - b
        );
    }

    #[test]
    fn sphere_is_two_fifths_m_r2() {
        let (r, m) = (0.3, 2.5);
        assert_close(
            geom_volume(GeomType::Sphere, &[r, 0.0, 0.0]),
            4.0 / 3.0 * PI * r.powi(3),
        );
        for i in geom_inertia(GeomType::Sphere, &[r, 0.0, 0.0], m) {
            assert_close(i, 0.4 * m * r * r);
        }
    }

    #[test]
    fn cylinder_closed_form() {
        let (r, hl, m) = (0.2, 0.7, 3.0);
        let l = 2.0 * hl;
        assert_close(
            geom_volume(GeomType::Cylinder, &[r, hl, 0.0]),
            PI * r * r * l,
        );
        let i = geom_inertia(GeomType::Cylinder, &[r, hl, 0.0], m);
        assert_close(i[0], m * (3.0 * r * r + l * l) / 12.0);
        assert_close(i[1], i[0]);
        assert_close(i[2], 0.5 * m * r * r);
    }

    #[test]
    fn box_closed_form() {
        let (a, b, c, m) = (0.2, 0.15, 0.1, 1.0);
        assert_close(geom_volume(GeomType::Box, &[a, b, c]), 8.0 * a * b * c);
        let i = geom_inertia(GeomType::Box, &[a, b, c], m);
        // full side lengths
        let (x, y, z) = (2.0 * a, 2.0 * b, 2.0 * c);
        assert_close(i[0], m * (y * y + z * z) / 12.0);
        assert_close(i[1], m * (x * x + z * z) / 12.0);
        assert_close(i[2], m * (x * x + y * y) / 12.0);
        // the cartpole cart, as MuJoCo 4.0.1 compiles it
        assert_eq!(
            i,
            [
                0.010833333333333334,
                0.01666666666666667,
                0.020833333333333332
            ]
        );
    }

    #[test]
    fn ellipsoid_closed_form() {
        let (a, b, c, m) = (0.3, 0.2, 0.1, 2.0);
        assert_close(
            geom_volume(GeomType::Ellipsoid, &[a, b, c]),
            4.0 / 3.0 * PI * a * b * c,
        );
        let i = geom_inertia(GeomType::Ellipsoid, &[a, b, c], m);
        assert_close(i[0], m * (b * b + c * c) / 5.0);
        assert_close(i[1], m * (a * a + c * c) / 5.0);
        assert_close(i[2], m * (a * a + b * b) / 5.0);
        // a sphere is an ellipsoid with equal axes
        let s = geom_inertia(GeomType::Sphere, &[a, 0.0, 0.0], m);
        let e = geom_inertia(GeomType::Ellipsoid, &[a, a, a], m);
        for k in 0..3 {
            assert_close(s[k], e[k]);
        }
    }

    /// Capsule against the textbook decomposition: a cylinder of length `l`
    /// plus two solid hemispheres whose centres of mass sit `3r/8` beyond the
    /// cylinder's end faces, each with its own moment `83/320 m r^2` about a
    /// transverse axis through its COM.
    #[test]
    fn capsule_is_cylinder_plus_displaced_hemispheres() {
        let (r, hl) = (0.045, 0.5);
        let l = 2.0 * hl;
        let vol_cyl = PI * r * r * l;
        let vol_sph = 4.0 / 3.0 * PI * r.powi(3);
        assert_close(
            geom_volume(GeomType::Capsule, &[r, hl, 0.0]),
            vol_cyl + vol_sph,
        );

        let m = 0.1;
        let m_cyl = m * vol_cyl / (vol_cyl + vol_sph);
        let m_hemi = 0.5 * (m - m_cyl);
        let d = hl + 3.0 * r / 8.0;
        let transverse = m_cyl * (3.0 * r * r + l * l) / 12.0
            + 2.0 * (83.0 / 320.0 * m_hemi * r * r + m_hemi * d * d);
        let axial = 0.5 * m_cyl * r * r + 2.0 * (0.4 * m_hemi * r * r);
        let i = geom_inertia(GeomType::Capsule, &[r, hl, 0.0], m);
        assert_close(i[0], transverse);
        assert_close(i[1], transverse);
        assert_close(i[2], axial);
        // the cartpole pole, as MuJoCo 4.0.1 compiles it
        assert_eq!(
            i,
            [
                0.009424592767295598,
                0.009424592767295598,
                0.00010010377358490566
            ]
        );
    }

    #[test]
    fn size_counts() {
        assert_eq!(size_count(GeomType::Sphere), 1);
        assert_eq!(size_count(GeomType::Capsule), 2);
        assert_eq!(size_count(GeomType::Box), 3);
    }
}
