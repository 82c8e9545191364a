//! Snapshot / restore: a restored env continues bit for bit.

use horde_env::{make, BatchEnv, EnvConfig, Key, Precision};

fn actions(env: &dyn BatchEnv, t: u64) -> Vec<f32> {
    let k = Key::from_seed(99).fold_in(t);
    (0..env.num_envs() * env.act_dim())
        .map(|i| k.uniform(i as u64) as f32 * 2.0 - 1.0)
        .collect()
}

fn run(env: &mut dyn BatchEnv, from: u64, steps: u64) -> Vec<u32> {
    let mut out = Vec::new();
    for t in from..from + steps {
        let a = actions(env, t);
        let s = env.step(&a);
        out.extend(s.obs.iter().map(|x| x.to_bits()));
        out.extend(s.episode_length.iter().copied());
        out.extend(s.terminated.iter().map(|&b| b as u32));
    }
    out
}

#[test]
fn restored_env_continues_bit_for_bit() {
    let tasks = ["cartpole", "reacher", "inverted_double_pendulum"];
    for (task, precision) in tasks
        .iter()
        .flat_map(|&t| [(t, Precision::F32), (t, Precision::F64)])
    {
        let cfg = EnvConfig {
            num_envs: 37,
            precision,
            first_env: 0,
        };
        let mut a = make(task, &cfg).unwrap();
        a.reset(Key::from_seed(5));
        run(&mut *a, 0, 60);
        let snap = a.snapshot();
        let json = serde_json::to_string(&snap).unwrap();
        let after_a = run(&mut *a, 60, 200);
        let mut b = make(task, &cfg).unwrap();
        b.reset(Key::from_seed(123));
        b.restore(&serde_json::from_str(&json).unwrap()).unwrap();
        assert_eq!(b.obs(), &snap.obs[..37 * b.obs_dim()]);
        assert_eq!(run(&mut *b, 60, 200), after_a, "{task} {precision:?}");
    }
}

#[test]
fn mismatched_snapshots_are_refused() {
    let mut a = make(
        "cartpole",
        &EnvConfig {
            num_envs: 8,
            precision: Precision::F32,
            first_env: 0,
        },
    )
    .unwrap();
    let snap = a.snapshot();
    let mut b = make(
        "cartpole",
        &EnvConfig {
            num_envs: 9,
            precision: Precision::F32,
            first_env: 0,
        },
    )
    .unwrap();
    let e = b.restore(&snap).unwrap_err().to_string();
    assert!(e.contains("num_envs"), "{e}");
    let mut c = make(
        "cartpole",
        &EnvConfig {
            num_envs: 8,
            precision: Precision::F64,
            first_env: 0,
        },
    )
    .unwrap();
    let e = c.restore(&snap).unwrap_err().to_string();
    assert!(e.contains("precision"), "{e}");
    assert!(a.restore(&snap).is_ok());
    assert!((a.control_dt() - 0.02).abs() < 1e-15);
    assert_eq!(a.solve_threshold(), Some(350.0));
}
