//! The step allocates nothing with contacts: `step` on every block of a
//! Hopper batch (capsule-plane and capsule-capsule pairs, contact rows
//! through the Newton solver) makes no heap allocation, in f32 and f64
//! lanes. (`step_batch` itself allocates one small vector per call, for
//! its divergence report, not per step.)

use horde_physics::testing::{fixture_v2, from_fixture_v2, CountingAlloc};
use horde_physics::{step, step_batch, Data, F32x16, F64x8, Real};
#[global_allocator]
static GLOBAL: CountingAlloc = CountingAlloc::new();

/// Allocations made by 50 steps of 100 Hopper worlds started from the
/// fixture's recorded states (after 20 warm-up steps); also the number of contacts present at the end (so that the count
/// covers steps with contact rows).
fn allocs<R: Real>() -> (usize, usize) {
    let f = fixture_v2("hopper");
    let m = from_fixture_v2(&f);
    let cases = f["cases"].as_array().unwrap();
    let n = 100;
    let mut d = Data::<R>::new(&m, n).unwrap();
    let v = |x: &serde_json::Value| -> Vec<f64> {
        x.as_array()
            .unwrap()
            .iter()
            .map(|y| y.as_f64().unwrap())
            .collect()
    };
    for w in 0..n {
        let c = &cases[w % cases.len()];
        let t = (7 * w) % 300;
        d.set_world(w, &v(&c["qpos"][t]), &v(&c["qvel"][t]));
        d.set_ctrl(w, &v(&c["ctrl"][t]));
    }
    step_batch(&m, &mut d, 20);
    GLOBAL.start();
    for _ in 0..50 {
        for b in d.blocks.iter_mut() {
            step(&m, b);
        }
    }
    let allocs = GLOBAL.stop();
    let ncon = (0..n).map(|w| d.contacts(w).len()).sum();
    (allocs, ncon)
}

#[test]
fn step_with_contacts_does_not_allocate() {
    // one test function: the counter is global to the process
    let (a, ncon) = allocs::<F32x16>();
    assert_eq!(a, 0, "f32 lanes");
    assert!(ncon > 20, "contacts present: {ncon}");
    let (a, _) = allocs::<F64x8>();
    assert_eq!(a, 0, "f64 lanes");
}
