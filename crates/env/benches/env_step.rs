//! Criterion: batched cartpole control steps (2 physics steps, obs, reward,
//! termination, autoreset) per second vs num_envs, f32 and f64 lanes, with
//! uniform-random actions generated outside the timed step (once per
//! iteration batch; `horde bench env` times them inside).

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use horde_env::random::uniform_actions;
use horde_env::{make, EnvConfig, Key, Precision};
use std::time::Duration;

fn env_step(c: &mut Criterion) {
    let mut g = c.benchmark_group("cartpole_step");
    g.warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(2))
        .sample_size(20);
    for precision in [Precision::F32, Precision::F64] {
        for n in [16usize, 256, 4096] {
            let cfg = EnvConfig {
                num_envs: n,
                precision,
                first_env: 0,
            };
            let mut env = make("cartpole", &cfg).unwrap();
            env.reset(Key::from_seed(0));
            // 64 steps' worth of actions, cycled.
            let acts: Vec<Vec<f32>> = (0..64)
                .map(|t| {
                    let mut a = vec![0.0; n];
                    uniform_actions(Key::from_seed(1), t, &mut a);
                    a
                })
                .collect();
            let mut t = 0;
            g.throughput(Throughput::Elements(n as u64));
            g.bench_function(BenchmarkId::new(format!("{precision:?}"), n), |b| {
                b.iter(|| {
                    t = (t + 1) % acts.len();
                    env.step(&acts[t]).reward[0]
                })
            });
        }
    }
    g.finish();
}

criterion_group!(benches, env_step);
criterion_main!(benches);
