//! Where an env step's time goes: physics alone (2 steps per world, via
//! `horde_physics::step_batch`) vs the whole env step, in the current
//! rayon pool (set RAYON_NUM_THREADS). `cargo run --release --example split -- 4096 2000`

use horde_env::random::uniform_actions;
use horde_env::tasks::cartpole::Cartpole;
use horde_env::{make, EnvConfig, Key, Precision, Task};
use horde_physics::{Data, F32x16};
use std::time::Instant;

fn main() {
    let args: Vec<usize> = std::env::args()
        .skip(1)
        .map(|a| a.parse().unwrap())
        .collect();
    let (n, steps) = (
        args.first().copied().unwrap_or(4096),
        args.get(1).copied().unwrap_or(1000),
    );
    // region: physics-alone
    let m = horde_mjcf::load_str(Cartpole::MJCF, Cartpole::MJCF_FILE).unwrap();
    let mut d = Data::<F32x16>::new(&m, n).unwrap();
    let t = Instant::now();
    for _ in 0..steps {
        horde_physics::step_batch(&m, &mut d, 2);
    }
    let phys = t.elapsed().as_secs_f64();
    // endregion
    println!(
        "physics 2 steps: {:.1} M worlds/s",
        (n * steps) as f64 / phys / 1e6
    );
    for p in [Precision::F32, Precision::F64] {
        let mut env = make(
            "cartpole",
            &EnvConfig {
                num_envs: n,
                precision: p,
                first_env: 0,
            },
        )
        .unwrap();
        let mut a = vec![0.0; n];
        let t = Instant::now();
        for s in 0..steps {
            uniform_actions(Key::from_seed(1), s as u64, &mut a);
        }
        let act = t.elapsed().as_secs_f64();
        let t = Instant::now();
        for _ in 0..steps {
            env.step(&a);
        }
        let e = t.elapsed().as_secs_f64();
        println!(
            "{p:?}: env step {:.1} M env-steps/s; actions alone {:.1} M/s",
            (n * steps) as f64 / e / 1e6,
            (n * steps) as f64 / act / 1e6
        );
    }
}
