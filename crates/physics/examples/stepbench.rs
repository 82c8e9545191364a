//! Single-thread step timing of the fixture models, 4096 worlds (a quick
//! development measurement; `horde bench physics` is the real one).
//! `stepbench [STEPS] [MODEL] [f64]`.
use horde_physics::testing::*;
use horde_physics::{step_batch_with, Block, Data, F32x16, F64x8, Model, Real};
use std::time::Instant;

fn run<R: Real>(name: &str, m: &Model, n: usize, steps: usize) {
    let mut d = Data::<R>::new(m, n).unwrap();
    let ctrl = |bi: usize, s: usize, b: &mut Block<R>| {
        if s.is_multiple_of(10) {
            for a in 0..b.ctrl.len() {
                b.ctrl[a] = R::from_f64_lanes(|l| {
                    (((bi * R::LANES + l) * 7 + s * 13 + a) % 31) as f64 / 20.0 - 0.75
                });
            }
        }
    };
    step_batch_with(m, &mut d, 20, &ctrl);
    // best of three (the machine is shared)
    let mut s = f64::INFINITY;
    for _ in 0..3 {
        let t = Instant::now();
        step_batch_with(m, &mut d, steps, &ctrl);
        s = s.min(t.elapsed().as_secs_f64());
    }
    println!(
        "{name:36} {} {:>8.1} ns/world-step {:>7.2} M steps/s",
        R::NAME,
        s * 1e9 / (n * steps) as f64,
        (n * steps) as f64 / s / 1e6
    );
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let steps: usize = args.get(1).map(|s| s.parse().unwrap()).unwrap_or(500);
    let only = args.get(2).filter(|s| s.as_str() != "all").cloned();
    let f64_too = args.get(3).map(|s| s.as_str()) == Some("f64");
    rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build_global()
        .unwrap();
    let mut models = vec![(
        "cartpole".to_string(),
        from_fixture(&fixture("cartpole")),
        steps,
    )];
    for f in [
        "inverted_double_pendulum",
        "limits_arm",
        "inverted_pendulum",
        "reacher",
        "ball_chain",
    ] {
        models.push((f.to_string(), from_fixture_v2(&fixture_v2(f)), steps / 10));
    }
    for (name, m, st) in &models {
        if only.as_deref().is_some_and(|o| o != name) {
            continue;
        }
        run::<F32x16>(name, m, 4096, *st);
        if f64_too {
            run::<F64x8>(name, m, 4096, *st);
        }
    }
}
