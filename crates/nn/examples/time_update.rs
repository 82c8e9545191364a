//! Robust timing of one PPO minibatch update (obs 5, act 1, hidden 64, 2048
//! rows) on one thread: min and median over many repetitions, which is less
//! sensitive to other processes than a mean. Run with
//! `cargo run --release -p horde-nn --example time_update`.

use horde_nn::{clip_grad_norm, ActorCritic, Adam, TrainWorkspace, Workspace};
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
