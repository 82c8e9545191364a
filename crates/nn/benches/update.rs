//! One PPO minibatch update of the CleanRL actor-critic (obs 5, act 1,
//! hidden 64, 2048 rows): forward_train + backward of actor and critic,
//! global-norm clip, Adam (also with the fused `Mlp::train_fused` pass).
//! Also batched inference for the rollout.
//!
//! Throughput is reported as elements/s with one element = one FLOP of the
//! GEMM-equivalent work ([`Mlp::train_flops`]), i.e. `Gelem/s` = GFLOP/s.

use criterion::{black_box, criterion_group, criterion_main, Criterion, Throughput};
use horde_nn::{clip_grad_norm, ActorCritic, Adam, FusedWorkspace, Mlp, TrainWorkspace, Workspace};
use horde_rng::Key;
use std::time::Duration;

const OBS: usize = 5;
const ACT: usize = 1;
const HIDDEN: usize = 64;
const BATCH: usize = 2048;

fn data(key: Key, n: usize) -> Vec<f32> {
    (0..n as u64).map(|i| key.normal(i) as f32).collect()
}

struct Update {
    ac: ActorCritic,
    obs: Vec<f32>,
    d_mean: Vec<f32>,
    d_value: Vec<f32>,
    ws_a: TrainWorkspace,
    ws_c: TrainWorkspace,
    fws_a: FusedWorkspace,
    fws_c: FusedWorkspace,
    g_a: Vec<f32>,
    g_s: Vec<f32>,
    g_c: Vec<f32>,
    opt_a: Adam,
    opt_s: Adam,
    opt_c: Adam,
}

impl Update {
    fn new() -> Update {
        let key = Key::from_seed(0);
        let ac = ActorCritic::new(OBS, ACT, HIDDEN, key).unwrap();
        let (na, nc) = (ac.actor.num_params(), ac.critic.num_params());
        Update {
            obs: data(key.fold_in(10), BATCH * OBS),
            d_mean: data(key.fold_in(11), BATCH * ACT),
            d_value: data(key.fold_in(12), BATCH),
            ws_a: TrainWorkspace::for_mlp(&ac.actor, BATCH),
            ws_c: TrainWorkspace::for_mlp(&ac.critic, BATCH),
            fws_a: FusedWorkspace::for_mlp(&ac.actor),
            fws_c: FusedWorkspace::for_mlp(&ac.critic),
            g_a: vec![0.0; na],
            g_s: vec![0.0; ACT],
            g_c: vec![0.0; nc],
            opt_a: Adam::new(na),
            opt_s: Adam::new(ACT),
            opt_c: Adam::new(nc),
            ac,
        }
    }

    fn step(&mut self) {
        let ac = &mut self.ac;
        black_box(
            ac.actor
                .forward_train(&self.obs, BATCH, &mut self.ws_a)
                .unwrap(),
        );
        ac.actor
            .backward(&mut self.ws_a, &self.d_mean, &mut self.g_a)
            .unwrap();
        black_box(
            ac.critic
                .forward_train(&self.obs, BATCH, &mut self.ws_c)
                .unwrap(),
        );
        ac.critic
            .backward(&mut self.ws_c, &self.d_value, &mut self.g_c)
            .unwrap();
        self.clip_and_adam();
    }

    /// The same update through [`Mlp::train_fused`] (the loss gradients
    /// copied from the precomputed `d_mean`/`d_value`).
    fn step_fused(&mut self) {
        let ac = &self.ac;
        let (dm, dv) = (&self.d_mean, &self.d_value);
        ac.actor
            .train_fused(
                &self.obs,
                BATCH,
                &mut self.fws_a,
                &mut self.g_a,
                |r0, _, d| d.copy_from_slice(&dm[r0 * ACT..r0 * ACT + d.len()]),
            )
            .unwrap();
        ac.critic
            .train_fused(
                &self.obs,
                BATCH,
                &mut self.fws_c,
                &mut self.g_c,
                |r0, _, d| d.copy_from_slice(&dv[r0..r0 + d.len()]),
            )
            .unwrap();
        self.clip_and_adam();
    }

    fn clip_and_adam(&mut self) {
        let ac = &mut self.ac;
        self.g_s[0] = 0.1;
        clip_grad_norm(&mut [&mut self.g_a, &mut self.g_s, &mut self.g_c], 0.5);
        self.opt_a
            .step(ac.actor.params_mut(), &self.g_a, 3e-4)
            .unwrap();
        self.opt_s.step(&mut ac.log_std, &self.g_s, 3e-4).unwrap();
        self.opt_c
            .step(ac.critic.params_mut(), &self.g_c, 3e-4)
            .unwrap();
    }
}

fn bench_update(c: &mut Criterion) {
    let mut u = Update::new();
    let flops = u.ac.actor.train_flops(BATCH) + u.ac.critic.train_flops(BATCH);
    let mut g = c.benchmark_group("ppo_minibatch_update");
    g.throughput(Throughput::Elements(flops as u64));
    g.bench_function("obs5_act1_h64_rows2048 (elem = FLOP)", |b| {
        b.iter(|| u.step())
    });
    g.bench_function("obs5_act1_h64_rows2048_fused (elem = FLOP)", |b| {
        b.iter(|| u.step_fused())
    });
    g.finish();
}

fn bench_inference(c: &mut Criterion) {
    let key = Key::from_seed(1);
    let ac = ActorCritic::new(OBS, ACT, HIDDEN, key).unwrap();
    let mut g = c.benchmark_group("rollout_inference_actor_plus_critic");
    for batch in [64usize, 1024, 4096] {
        let obs = data(key.fold_in(batch as u64), batch * OBS);
        let mut mean = vec![0.0; batch * ACT];
        let mut value = vec![0.0; batch];
        let mut ws = Workspace::for_mlp(&ac.actor);
        let fwd = |m: &Mlp| {
            2.0 * batch as f64
                * (m.n_in() * m.hidden() + m.hidden() * m.hidden() + m.hidden() * m.n_out()) as f64
        };
        g.throughput(Throughput::Elements(
            (fwd(&ac.actor) + fwd(&ac.critic)) as u64,
        ));
        g.bench_function(format!("rows{batch} (elem = FLOP)"), |b| {
            b.iter(|| {
                ac.actor.forward(&obs, batch, &mut mean, &mut ws).unwrap();
                ac.critic.forward(&obs, batch, &mut value, &mut ws).unwrap();
                black_box((&mean, &value));
            })
        });
    }
    g.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default()
        .warm_up_time(Duration::from_millis(300))
        .measurement_time(Duration::from_secs(2))
        .sample_size(20);
    targets = bench_update, bench_inference
}
criterion_main!(benches);
