//! Criterion benches of the batched step: `step_batch` on the cartpole
//! (rebuilt from its conformance fixture's compiled `static` section) for
//! a few batch sizes, f32 and f64 lanes. Short measurement times; the
//! `horde bench physics` command is the full-size measurement.

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use horde_physics::testing::{fixture, from_fixture};
use horde_physics::{step_batch_with, Block, Data, F32x16, F64x8, Model, Real};
use std::time::Duration;

const STEPS: usize = 20;

fn ctrl<R: Real>(bi: usize, s: usize, b: &mut Block<R>) {
    b.ctrl[0] =
        R::from_f64_lanes(|l| (((bi * R::LANES + l) * 7 + s * 13) % 31) as f64 / 10.0 - 1.5);
}

fn group<R: Real>(c: &mut Criterion, m: &Model) {
    let mut g = c.benchmark_group(format!("step_batch_{}", R::NAME));
    g.warm_up_time(Duration::from_millis(300))
        .measurement_time(Duration::from_secs(1))
        .sample_size(10);
    for n in [16usize, 256, 4096] {
        let mut d = Data::<R>::new(m, n).unwrap();
        g.throughput(Throughput::Elements((n * STEPS) as u64));
        g.bench_with_input(BenchmarkId::from_parameter(n), &n, |b, _| {
            b.iter(|| step_batch_with(m, &mut d, STEPS, &ctrl))
        });
    }
    g.finish();
}

fn benches(c: &mut Criterion) {
    let m = from_fixture(&fixture("cartpole"));
    group::<F32x16>(c, &m);
    group::<F64x8>(c, &m);
}

criterion_group!(step, benches);
criterion_main!(step);
