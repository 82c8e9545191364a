//! The replay's scene from a compiled model: its bodies, geoms and camera
//! ([`Scene`]), and the body poses of a frame from the envs' `qpos`
//! ([`Poser`], MuJoCo's kinematics as the physics crate computes it).

use crate::recording::{Camera, CameraMode, Scene, SceneGeom};
use horde_physics::model::JointType;
use horde_physics::{kinematics_batch, Data, Model, PhysicsError};

/// Rotates `v` by the unit quaternion `q` (`w x y z`).
fn rotate(q: [f64; 4], v: [f64; 3]) -> [f64; 3] {
    let [w, x, y, z] = q;
    let t = [
        2.0 * (y * v[2] - z * v[1]),
        2.0 * (z * v[0] - x * v[2]),
        2.0 * (x * v[1] - y * v[0]),
    ];
    [
        v[0] + w * t[0] + y * t[2] - z * t[1],
        v[1] + w * t[1] + z * t[0] - x * t[2],
        v[2] + w * t[2] + x * t[1] - y * t[0],
    ]
}

/// The page's view of `m`: planar along the common hinge axis when every
/// hinge's axis (in the world, at `qpos0`) is parallel to it and every slide
/// is perpendicular to it (the pendulums, the planar walkers, Reacher), else
/// perspective (free or ball joints: Ant). The camera tracks the first child
/// of the world that has joints.
pub fn scene(m: &Model) -> Result<Scene, PhysicsError> {
    let mut d = Data::<f64>::new(m, 1)?;
    kinematics_batch(&mut d);
    let xquat = d.xquat(0);
    let dot = |a: [f64; 3], b: [f64; 3]| a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
    let mut hinge: Vec<[f64; 3]> = Vec::new();
    let mut slide: Vec<[f64; 3]> = Vec::new();
    let mut free = false;
    for j in 0..m.njnt {
        let axis = rotate(xquat[m.jnt_bodyid[j]], m.jnt_axis[j]);
        match m.jnt_type[j] {
            JointType::Hinge => hinge.push(axis),
            JointType::Slide => slide.push(axis),
            JointType::Ball | JointType::Free => free = true,
        }
    }
    let planar = match hinge.first() {
        Some(&a) if !free => {
            hinge.iter().all(|&h| dot(h, a).abs() > 1.0 - 1e-9)
                && slide.iter().all(|&s| dot(s, a).abs() < 1e-9)
        }
        _ => false,
    };
    let normal = match (planar, hinge.first()) {
        (true, Some(&a)) => {
            let n = dot(a, a).sqrt();
            [a[0] / n, a[1] / n, a[2] / n]
        }
        _ => [0.0, 1.0, 0.0],
    };
    let track = (1..m.nbody)
        .find(|&b| m.body_parentid[b] == 0 && m.body_jntnum[b] > 0)
        .unwrap_or(1);
    Ok(Scene {
        bodies: (1..m.nbody)
            .map(|b| match m.body_name[b].as_str() {
                "" => format!("body {b}"),
                n => n.to_string(),
            })
            .collect(),
        geoms: (0..m.ngeom)
            .map(|g| SceneGeom {
                name: m.geom_name[g].clone(),
                kind: m.geom_type[g].as_str().into(),
                size: m.geom_size[g],
                body: (m.geom_bodyid[g] > 0).then(|| m.geom_bodyid[g] - 1),
                pos: m.geom_pos[g],
                quat: m.geom_quat[g],
                rgba: m.geom_rgba[g],
            })
            .collect(),
        camera: Camera {
            mode: if planar {
                CameraMode::Planar
            } else {
                CameraMode::Perspective
            },
            normal,
            track: track - 1,
        },
    })
}

/// Body poses from `qpos`: MuJoCo's kinematics (`mj_kinematics`) on a few
/// worlds, in f64, as [`crate::recording::Scene::bodies`] lists them.
pub struct Poser {
    data: Data<f64>,
    nq: usize,
    nbody: usize,
    qpos: Vec<f64>,
}

impl Poser {
    /// How many envs it poses.
    pub fn worlds(&self) -> usize {
        self.data.nworld
    }

    /// A poser for `worlds` envs of `m`.
    pub fn new(m: &Model, worlds: usize) -> Result<Poser, PhysicsError> {
        Ok(Poser {
            data: Data::new(m, worlds)?,
            nq: m.nq,
            nbody: m.nbody,
            qpos: vec![0.0; m.nq],
        })
    }

    /// Writes the poses of the first `worlds` envs of `qpos` (every env,
    /// `env * nq + i`) into `out`: per env, per body 1..nbody, `xpos` then
    /// `xquat`.
    ///
    /// # Panics
    /// If `qpos` holds fewer than `worlds` envs.
    pub fn poses(&mut self, qpos: &[f32], out: &mut Vec<f32>) {
        let n = self.data.nworld;
        for w in 0..n {
            for (d, &s) in self
                .qpos
                .iter_mut()
                .zip(&qpos[w * self.nq..(w + 1) * self.nq])
            {
                *d = f64::from(s);
            }
            self.data.set_qpos(w, &self.qpos);
        }
        kinematics_batch(&mut self.data);
        out.clear();
        for b in &self.data.blocks[..n] {
            for i in 1..self.nbody {
                out.extend(b.xpos[i].iter().map(|&v| v as f32));
                out.extend(b.xquat[i].iter().map(|&v| v as f32));
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::Path;

    fn model(name: &str) -> Model {
        let p = Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../../assets/models")
            .join(name);
        horde_mjcf::load_file(&p).unwrap()
    }

    #[test]
    fn cameras_follow_the_plane_of_motion() {
        for (file, normal) in [
            ("cartpole.xml", [0.0, 1.0, 0.0]),
            ("hopper.xml", [0.0, 1.0, 0.0]),
            ("walker2d_v5.xml", [0.0, 1.0, 0.0]),
            ("half_cheetah.xml", [0.0, 1.0, 0.0]),
            ("inverted_double_pendulum.xml", [0.0, 1.0, 0.0]),
            ("reacher.xml", [0.0, 0.0, 1.0]),
        ] {
            let s = scene(&model(file)).unwrap();
            assert_eq!(s.camera.mode, CameraMode::Planar, "{file}");
            for (a, b) in s.camera.normal.iter().zip(normal) {
                assert!((a - b).abs() < 1e-12, "{file}: {:?}", s.camera.normal);
            }
            s.validate().unwrap();
        }
        let ant = scene(&model("ant.xml")).unwrap();
        assert_eq!(ant.camera.mode, CameraMode::Perspective);
        assert_eq!(ant.bodies[ant.camera.track], "torso");
        let hopper = scene(&model("hopper.xml")).unwrap();
        assert_eq!(hopper.bodies, ["torso", "thigh", "leg", "foot"]);
        assert_eq!(hopper.camera.track, 0);
        // the floor is static, the foot on the last body, colours kept
        assert_eq!(hopper.geoms[0].kind, "plane");
        assert_eq!(hopper.geoms[0].body, None);
        assert_eq!(hopper.geoms[0].rgba, [0.8, 0.9, 0.8, 1.0]);
        assert_eq!(hopper.geoms.last().unwrap().body, Some(3));
    }

    #[test]
    fn poses_are_the_kinematics_of_qpos() {
        let m = model("cartpole.xml");
        let mut p = Poser::new(&m, 2).unwrap();
        assert_eq!(p.worlds(), 2);
        // env 0: cart at x = 0.5, pole at 0.3 rad; env 1 at rest; env 2 not posed
        let qpos = [0.5f32, 0.3, 0.0, 0.0, 9.0, 9.0];
        let mut out = Vec::new();
        p.poses(&qpos, &mut out);
        assert_eq!(out.len(), 2 * 2 * 7);
        let close = |a: &[f32], b: &[f64]| {
            a.iter()
                .zip(b)
                .all(|(x, y)| (f64::from(*x) - y).abs() < 1e-6)
        };
        let (s, c) = (0.15f64.sin(), 0.15f64.cos());
        assert!(
            close(&out[..7], &[0.5, 0.0, 1.0, 1.0, 0.0, 0.0, 0.0]),
            "{out:?}"
        );
        assert!(
            close(&out[7..14], &[0.5, 0.0, 1.0, c, 0.0, s, 0.0]),
            "{out:?}"
        );
        assert!(
            close(&out[14..21], &[0.0, 0.0, 1.0, 1.0, 0.0, 0.0, 0.0]),
            "{out:?}"
        );
    }
}
