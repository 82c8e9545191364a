//! Crate-level tests: the four MuJoCo fixtures replayed on models rebuilt
//! from their `static` sections (the MJCF compiler is tested against the
//! same fixtures in the root `tests/conformance.rs`), lanes vs scalars,
//! instruction sets, threads, divergence.

use crate::batch::{step_batch, step_batch_with};
use crate::conformance::Fixture;
use crate::data::{Block, Data};
use crate::real::{F32x16, F64x8, Real};
use crate::testing::{fixture, from_fixture};

const MODELS: [&str; 4] = ["cartpole", "pendulum", "cartpole_double", "acrobot"];

/// Max scaled errors (initial, qpos/qvel/qacc over 100 and over all steps)
/// of replaying every case of `name` as one batch in precision `R`.
fn replay<R: Real>(name: &str) -> (f64, [f64; 3], [f64; 3]) {
    let f = fixture(name);
    let m = from_fixture(&f);
    let fx = Fixture::parse(&f.to_string()).unwrap();
    let r = crate::conformance::replay::<R>(&m, &fx).unwrap();
    let t = |t: &crate::conformance::Traj| [t.qpos, t.qvel, t.qacc];
    (
        r.initial.max(),
        t(&r.max_scaled_error_100),
        t(&r.max_scaled_error),
    )
}

#[test]
fn f64_matches_mujoco_on_every_fixture() {
    for name in MODELS {
        let (init, e100, eall) = replay::<f64>(name);
        eprintln!("{name} f64: init {init:.2e} 100 {e100:?} 300 {eall:?}");
        assert!(init <= 1e-12, "{name}: initial error {init:e}");
        assert!(e100.iter().all(|&e| e <= 1e-12), "{name}: {e100:?}");
        assert!(eall.iter().all(|&e| e <= 1e-9), "{name}: {eall:?}");
    }
}

#[test]
fn f64_lanes_match_f64_bitwise() {
    for name in ["cartpole_double", "acrobot"] {
        assert_eq!(replay::<f64>(name), replay::<F64x8>(name));
    }
}

#[test]
fn f32_within_float32_bounds() {
    // README float32 bounds: (steps 1-50, 1-100, 1-300); initial 1e-5
    let bounds = [
        ("pendulum", 1e-5, 1e-5),
        ("acrobot", 1e-4, 1e-4),
        ("cartpole", 1e-5, 1e-3),
        ("cartpole_double", 1e-4, 5e-3),
    ];
    for (name, b100, b300) in bounds {
        let (init, e100, eall) = replay::<F32x16>(name);
        eprintln!("{name} f32: init {init:.2e} 100 {e100:?} 300 {eall:?}");
        assert!(init <= 1e-5, "{name}: initial {init:e}");
        assert!(e100.iter().all(|&e| e <= b100), "{name}: {e100:?}");
        assert!(eall.iter().all(|&e| e <= b300), "{name}: {eall:?}");
        assert_eq!(
            replay::<f32>(name),
            (init, e100, eall),
            "{name}: f32 lanes vs f32"
        );
    }
}

fn random_batch<R: Real>(nworld: usize) -> (crate::Model, Data<R>) {
    let m = from_fixture(&fixture("cartpole_double"));
    let mut d = Data::<R>::new(&m, nworld).unwrap();
    for w in 0..nworld {
        let x = (w as f64 * 0.618).fract() - 0.5;
        d.set_world(w, &[x * 0.3, x, -x * 0.5], &[0.1 * x, -x, 0.2]);
    }
    (m, d)
}

fn ctrl_fn<R: Real>(bi: usize, s: usize, b: &mut Block<R>) {
    b.ctrl[0] = R::from_f64_lanes(|l| ((bi * 31 + l * 7 + s * 13) % 29) as f64 / 14.0 - 1.0);
}

fn states<R: Real>(d: &Data<R>) -> Vec<u64> {
    (0..d.nworld)
        .flat_map(|w| d.qpos(w).into_iter().chain(d.qvel(w)).chain(d.qacc(w)))
        .map(f64::to_bits)
        .collect()
}

#[test]
fn thread_count_does_not_change_bits() {
    let mut results = vec![];
    for threads in [1, 2, 4] {
        let (m, mut d) = random_batch::<F32x16>(16 * 9 + 3);
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| step_batch_with(&m, &mut d, 50, &ctrl_fn));
        results.push(states(&d));
    }
    assert_eq!(results[0], results[1]);
    assert_eq!(results[0], results[2]);
}

#[test]
fn every_isa_gives_the_same_bits() {
    use crate::simd::Isa;
    let mut out = vec![];
    for isa in [Isa::Baseline, Isa::Avx2, Isa::Avx512] {
        let (_, mut d) = random_batch::<F32x16>(40);
        for s in 0..40 {
            for (bi, b) in d.blocks.iter_mut().enumerate() {
                ctrl_fn(bi, s, b);
                crate::forward::step_block_with(isa, b);
            }
        }
        out.push(states(&d));
    }
    assert_eq!(out[0], out[1]);
    assert_eq!(out[0], out[2]);
}

#[test]
fn nan_in_one_world_leaves_the_others_bitwise_unchanged() {
    let (m, mut clean) = random_batch::<F32x16>(40);
    let (_, mut dirty) = random_batch::<F32x16>(40);
    let mut q = dirty.qpos(17);
    q[1] = f64::NAN;
    dirty.set_qpos(17, &q);
    let mut v = dirty.qvel(33);
    v[0] = f64::INFINITY;
    dirty.set_qvel(33, &v);
    step_batch_with(&m, &mut clean, 30, &ctrl_fn);
    let rep = step_batch_with(&m, &mut dirty, 30, &ctrl_fn);
    assert_eq!(rep.newly_diverged, vec![17, 33]);
    assert_eq!(rep.diverged, 2);
    assert_eq!(dirty.diverged_worlds(), vec![17, 33]);
    for w in 0..40 {
        let same = clean
            .qpos(w)
            .iter()
            .chain(&clean.qvel(w))
            .map(|x| x.to_bits())
            .collect::<Vec<_>>()
            == dirty
                .qpos(w)
                .iter()
                .chain(&dirty.qvel(w))
                .map(|x| x.to_bits())
                .collect::<Vec<_>>();
        assert_eq!(same, w != 17 && w != 33, "world {w}");
    }
    // resetting clears the flag and the world runs again
    dirty.reset_world(17);
    assert!(!dirty.diverged(17));
    let rep = step_batch(&m, &mut dirty, 5);
    assert!(rep.newly_diverged.is_empty() && rep.diverged == 1);
    assert!(dirty.qpos(17).iter().all(|x| x.is_finite()));
}

#[test]
fn unsupported_models_are_rejected() {
    // limits are simulated; a fractional solimp power is not
    let mut m = from_fixture(&fixture("cartpole"));
    m.jnt_limited[1] = true;
    m.jnt_range[1] = [-1.0, 1.0];
    assert!(Data::<f64>::new(&m, 4).is_ok());
    m.jnt_solimp[1][4] = 2.5;
    let e = Data::<f64>::new(&m, 4).unwrap_err();
    assert!(e.to_string().contains("power 2.5"), "{e}");
    // a geom pair that the filters let touch is simulated where horde has
    // its primitive, refused (naming both geoms) where it has not
    let mut m = from_fixture(&fixture("cartpole"));
    m.geom_contype[0] = 1;
    m.geom_conaffinity[1] = 1;
    m.geom_type[1] = crate::model::GeomType::Box;
    assert!(
        Data::<f32>::new(&m, 4).is_ok(),
        "parent and child never collide"
    );
    m.opt.disableflags |= crate::model::disable::FILTERPARENT;
    let e = Data::<f32>::new(&m, 4).unwrap_err().to_string();
    assert!(
        e.contains("geoms 0") && e.contains("and 1") && e.contains("sphere-box"),
        "{e}"
    );
    m.geom_type[1] = crate::model::GeomType::Sphere;
    assert!(
        Data::<f32>::new(&m, 4).is_ok(),
        "sphere-sphere is simulated"
    );
    let mut m = from_fixture(&fixture("cartpole"));
    m.body_parentid[2] = 2;
    assert!(Data::<f32>::new(&m, 4).is_err());
    let m = from_fixture(&fixture("cartpole"));
    assert!(Data::<f32>::new(&m, 0).is_err());
}

#[test]
fn general_tree_gravity_bias_is_the_potential_gradient() {
    let mut m = branching_tree();
    m.opt.gravity = [0.3, -0.5, -9.81];
    let q0 = [0.1, 0.3, -0.2, 0.5];
    let masses = m.body_mass.clone();
    let pe = |q: &[f64]| {
        let mut d = Data::<f64>::new(&m, 1).unwrap();
        d.set_world(0, q, &[0.0; 4]);
        crate::forward_batch(&m, &mut d);
        let x = d.xipos(0);
        (0..m.nbody)
            .map(|i| -masses[i] * (0..3).map(|k| m.opt.gravity[k] * x[i][k]).sum::<f64>())
            .sum::<f64>()
    };
    let mut d = Data::<f64>::new(&m, 1).unwrap();
    d.set_world(0, &q0, &[0.0; 4]);
    crate::forward_batch(&m, &mut d);
    let bias = d.qfrc_bias(0);
    for j in 0..4 {
        let h = 1e-6;
        let (mut a, mut b) = (q0, q0);
        a[j] += h;
        b[j] -= h;
        let grad = (pe(&a) - pe(&b)) / (2.0 * h);
        assert!(
            (grad - bias[j]).abs() < 1e-6,
            "dof {j}: {grad} vs {}",
            bias[j]
        );
    }
    assert!(bias.iter().any(|x| x.abs() > 0.1));
}

fn branching_tree() -> crate::Model {
    // a branching tree: root slide, two hinge children with offsets, one of
    // them carrying a grandchild with a tilted axis and an off-origin anchor
    use crate::testing::{build, hinge, BodySpec, JointSpec};
    let n = |q: [f64; 4]| {
        let s = q.iter().map(|x| x * x).sum::<f64>().sqrt();
        q.map(|x| x / s)
    };
    let body = |parent, pos, quat, joints| BodySpec {
        parent,
        pos,
        quat,
        mass: 0.7,
        ipos: [0.05, -0.1, 0.2],
        iquat: n([0.9, 0.1, 0.3, -0.2]),
        inertia: [0.02, 0.03, 0.04],
        joints,
    };
    let slide = JointSpec {
        hinge: false,
        pos: [0.0; 3],
        axis: [1.0, 0.0, 0.0],
        damping: 0.0,
        armature: 0.0,
        stiffness: 0.0,
    };
    let mut tilted = hinge([0.0, 0.6, 0.8], 0.0);
    tilted.pos = [0.1, 0.0, -0.2];
    let bodies = vec![
        body(0, [0.0, 0.0, 1.0], [1.0, 0.0, 0.0, 0.0], vec![slide]),
        body(
            1,
            [0.2, 0.0, 0.0],
            n([0.9, 0.0, 0.4, 0.1]),
            vec![hinge([0.0, 1.0, 0.0], 0.0)],
        ),
        body(
            1,
            [-0.2, 0.1, 0.0],
            [1.0, 0.0, 0.0, 0.0],
            vec![hinge([1.0, 0.0, 0.0], 0.0)],
        ),
        body(2, [0.0, 0.0, -0.5], n([0.8, 0.2, 0.0, 0.3]), vec![tilted]),
    ];
    let m = build(
        bodies,
        vec![],
        crate::model::Opt {
            timestep: 1e-4,
            gravity: [0.0; 3],
            eulerdamp: false,
            ..Default::default()
        },
    );
    m.check_supported().unwrap();
    m
}

#[test]
fn general_tree_energy_is_conserved_without_damping_and_gravity() {
    let m = branching_tree();
    let mut d = Data::<f64>::new(&m, 1).unwrap();
    d.set_world(0, &[0.1, 0.3, -0.2, 0.5], &[0.5, -1.0, 2.0, 1.5]);
    let energy = |d: &mut Data<f64>| {
        crate::forward_batch(&m, d);
        let mm = d.full_m(0);
        let v = d.qvel(0);
        let mut e = 0.0;
        for i in 0..4 {
            for j in 0..4 {
                e += 0.5 * v[i] * mm[i][j] * v[j];
            }
        }
        e
    };
    let e0 = energy(&mut d);
    step_batch(&m, &mut d, 2000);
    let e1 = energy(&mut d);
    assert!(((e1 - e0) / e0).abs() < 2e-3, "energy {e0} -> {e1}");
    assert!(e0 > 0.1);
}
