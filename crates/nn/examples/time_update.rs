//! Robust timing of one PPO minibatch update (obs 5, act 1, hidden 64, 2048
//! rows) on one thread: min and median over many repetitions, which is less
//! sensitive to other processes than a mean. Run with
//! `cargo run --release -p horde-nn --example time_update`.
//!
//! `... --example time_update -- scaling` instead times the per-row cost of
//! the actor+critic update (train pass, clip, Adam) at batch sizes 512 to
//! 131072, two-pass (`forward_train` + `backward`) against
//! [`horde_nn::Mlp::train_fused`]; `scaling 8192` times only that batch
//! size (e.g. under `perf stat -e cycles:u`).

use horde_nn::{clip_grad_norm, ActorCritic, Adam, FusedWorkspace, TrainWorkspace, Workspace};
use horde_rng::Key;
use std::time::Instant;

fn data(key: Key, n: usize) -> Vec<f32> {
    (0..n as u64).map(|i| key.normal(i) as f32).collect()
}

fn summary(mut t: Vec<f64>) -> (f64, f64) {
    t.sort_by(f64::total_cmp);
    (t[0], t[t.len() / 2])
}

fn main() {
    // Optional argument: "update" or "infer" runs only that part (e.g. under
    // `perf stat -e cycles:u`, which is robust to other load on the machine).
    let only = std::env::args().nth(1).unwrap_or_default();
    if only == "scaling" {
        let only_batch = std::env::args().nth(2).and_then(|b| b.parse().ok());
        scaling(only_batch);
        return;
    }
    let (obs_dim, act, hidden, batch) = (5, 1, 64, 2048);
    let key = Key::from_seed(0);
    let mut ac = ActorCritic::new(obs_dim, act, hidden, key).expect("valid sizes");
    let obs = data(key.fold_in(10), batch * obs_dim);
    let d_mean = data(key.fold_in(11), batch * act);
    let d_value = data(key.fold_in(12), batch);
    let (na, nc) = (ac.actor.num_params(), ac.critic.num_params());
    let mut ws_a = TrainWorkspace::for_mlp(&ac.actor, batch);
    let mut ws_c = TrainWorkspace::for_mlp(&ac.critic, batch);
    let (mut g_a, mut g_s, mut g_c) = (vec![0.0; na], vec![0.0; act], vec![0.0; nc]);
    let (mut opt_a, mut opt_s, mut opt_c) = (Adam::new(na), Adam::new(act), Adam::new(nc));
    let flops = ac.actor.train_flops(batch) + ac.critic.train_flops(batch);
    let mut times = Vec::new();
    let reps = if only == "infer" { 0 } else { 1020 };
    for rep in 0..reps {
        let t0 = Instant::now();
        ac.actor
            .forward_train(&obs, batch, &mut ws_a)
            .expect("shapes");
        ac.actor
            .backward(&mut ws_a, &d_mean, &mut g_a)
            .expect("shapes");
        ac.critic
            .forward_train(&obs, batch, &mut ws_c)
            .expect("shapes");
        ac.critic
            .backward(&mut ws_c, &d_value, &mut g_c)
            .expect("shapes");
        g_s[0] = 0.1;
        clip_grad_norm(&mut [&mut g_a, &mut g_s, &mut g_c], 0.5);
        opt_a
            .step(ac.actor.params_mut(), &g_a, 3e-4)
            .expect("shapes");
        opt_s.step(&mut ac.log_std, &g_s, 3e-4).expect("shapes");
        opt_c
            .step(ac.critic.params_mut(), &g_c, 3e-4)
            .expect("shapes");
        if rep >= 20 {
            times.push(t0.elapsed().as_secs_f64());
        }
    }
    if reps > 0 {
        let (min, med) = summary(times);
        println!(
            "minibatch update (2048 rows, actor+critic): min {:.3} ms, median {:.3} ms, {:.1} GFLOP/s at min",
        min * 1e3,
        med * 1e3,
        flops / min * 1e-9
    );
    }
    if only == "update" {
        return;
    }
    for b in [64usize, 1024, 4096] {
        let obs = data(key.fold_in(b as u64), b * obs_dim);
        let (mut mean, mut value) = (vec![0.0; b * act], vec![0.0; b]);
        let mut ws = Workspace::for_mlp(&ac.actor);
        let mut times = Vec::new();
        for rep in 0..300 {
            let t0 = Instant::now();
            ac.actor
                .forward(&obs, b, &mut mean, &mut ws)
                .expect("shapes");
            ac.critic
                .forward(&obs, b, &mut value, &mut ws)
                .expect("shapes");
            if rep >= 20 {
                times.push(t0.elapsed().as_secs_f64());
            }
        }
        let (min, med) = summary(times);
        println!(
            "inference actor+critic {b:5} rows: min {:.1} us, median {:.1} us",
            min * 1e6,
            med * 1e6
        );
    }
}

/// Per-row time of one actor+critic minibatch update, two-pass vs fused,
/// for growing batches. The loss gradient depends on each row's output
/// (`d = out - target`, as in a value loss) and is computed inside the timed
/// region in both paths.
fn scaling(only_batch: Option<usize>) {
    let (obs_dim, act, hidden) = (5, 1, 64);
    let key = Key::from_seed(0);
    let mut ac = ActorCritic::new(obs_dim, act, hidden, key).expect("valid sizes");
    let (na, nc) = (ac.actor.num_params(), ac.critic.num_params());
    let mut fws_a = FusedWorkspace::for_mlp(&ac.actor);
    let mut fws_c = FusedWorkspace::for_mlp(&ac.critic);
    println!("batch     two-pass ns/row  fused ns/row  (min over reps; median)");
    for batch in [512usize, 2048, 8192, 32768, 131072] {
        if only_batch.is_some_and(|b| b != batch) {
            continue;
        }
        let obs = data(key.fold_in(10 + batch as u64), batch * obs_dim);
        let t_a = data(key.fold_in(11), batch * act);
        let t_c = data(key.fold_in(12), batch);
        let mut ws_a = TrainWorkspace::for_mlp(&ac.actor, batch);
        let mut ws_c = TrainWorkspace::for_mlp(&ac.critic, batch);
        let (mut d_a, mut d_c) = (vec![0.0; batch * act], vec![0.0; batch]);
        let (mut g_a, mut g_s, mut g_c) = (vec![0.0; na], vec![0.0; act], vec![0.0; nc]);
        let (mut opt_a, mut opt_s, mut opt_c) = (Adam::new(na), Adam::new(act), Adam::new(nc));
        let reps = ((1usize << 22) / batch).clamp(8, 1000);
        let mut result = [(0.0, 0.0); 2];
        for (path, res) in result.iter_mut().enumerate() {
            let mut times = Vec::with_capacity(reps);
            for rep in 0..reps + 3 {
                let t0 = Instant::now();
                if path == 0 {
                    let out = ac
                        .actor
                        .forward_train(&obs, batch, &mut ws_a)
                        .expect("shapes");
                    for ((d, &o), &t) in d_a.iter_mut().zip(out).zip(&t_a) {
                        *d = o - t;
                    }
                    ac.actor
                        .backward(&mut ws_a, &d_a, &mut g_a)
                        .expect("shapes");
                    let out = ac
                        .critic
                        .forward_train(&obs, batch, &mut ws_c)
                        .expect("shapes");
                    for ((d, &o), &t) in d_c.iter_mut().zip(out).zip(&t_c) {
                        *d = o - t;
                    }
                    ac.critic
                        .backward(&mut ws_c, &d_c, &mut g_c)
                        .expect("shapes");
                } else {
                    ac.actor
                        .train_fused(&obs, batch, &mut fws_a, &mut g_a, value_grad(&t_a, act))
                        .expect("shapes");
                    ac.critic
                        .train_fused(&obs, batch, &mut fws_c, &mut g_c, value_grad(&t_c, 1))
                        .expect("shapes");
                }
                g_s[0] = 0.1;
                clip_grad_norm(&mut [&mut g_a, &mut g_s, &mut g_c], 0.5);
                opt_a
                    .step(ac.actor.params_mut(), &g_a, 3e-4)
                    .expect("shapes");
                opt_s.step(&mut ac.log_std, &g_s, 3e-4).expect("shapes");
                opt_c
                    .step(ac.critic.params_mut(), &g_c, 3e-4)
                    .expect("shapes");
                if rep >= 3 {
                    times.push(t0.elapsed().as_secs_f64() * 1e9 / batch as f64);
                }
            }
            *res = summary(times);
        }
        println!(
            "{batch:6}  {:8.1} ({:6.1})  {:8.1} ({:6.1})",
            result[0].0, result[0].1, result[1].0, result[1].1
        );
    }
}

/// The loss gradient `d = out - target` (`target`: `[batch, width]`) of the
/// rows starting at `r0`.
fn value_grad(target: &[f32], width: usize) -> impl FnMut(usize, &[f32], &mut [f32]) + '_ {
    move |r0, out, d| {
        let t = &target[r0 * width..];
        for ((d, &o), &t) in d.iter_mut().zip(out).zip(t) {
            *d = o - t;
        }
    }
}
