//! `BatchEnv::reset_envs`: resetting some envs from their own keys leaves
//! every other env's bits alone, and a reset env depends only on its key.

use horde_env::{make, BatchEnv, EnvConfig, Key, Precision};

const N: usize = 37;

fn actions(env: &dyn BatchEnv, t: u64) -> Vec<f32> {
    let k = Key::from_seed(99).fold_in(t);
    (0..env.num_envs() * env.act_dim())
        .map(|i| k.uniform(i as u64) as f32 * 2.0 - 1.0)
        .collect()
}

/// Per step and env: the obs row, reward, episode length and termination bits.
fn run(env: &mut dyn BatchEnv, from: u64, steps: u64) -> Vec<Vec<Vec<u32>>> {
    let od = env.obs_dim();
    (from..from + steps)
        .map(|t| {
            let a = actions(env, t);
            let s = env.step(&a);
            (0..s.reward.len())
                .map(|e| {
                    let mut row: Vec<u32> = s.obs[e * od..(e + 1) * od]
                        .iter()
                        .map(|x| x.to_bits())
                        .collect();
                    row.push(s.reward[e].to_bits());
                    row.push(s.episode_length[e]);
                    row.push(s.terminated[e] as u32 | (s.truncated[e] as u32) << 1);
                    row
                })
                .collect()
        })
        .collect()
}

fn env(task: &str, precision: Precision) -> Box<dyn BatchEnv> {
    let cfg = EnvConfig {
        num_envs: N,
        precision,
        first_env: 0,
    };
    make(task, &cfg).unwrap()
}

fn cases() -> impl Iterator<Item = (&'static str, Precision)> {
    // cartpole (no constraints), hopper (contacts and limits, a kept
    // position), ant (RK4, free joint, cfrc_ext in the observation)
    ["cartpole", "hopper", "ant"]
        .into_iter()
        .flat_map(|t| [(t, Precision::F32), (t, Precision::F64)])
}

#[test]
fn resetting_every_env_by_its_key_is_reset() {
    for (task, precision) in cases() {
        let key = Key::from_seed(5);
        let mut a = env(task, precision);
        a.reset(key);
        let mut b = env(task, precision);
        b.reset(Key::from_seed(123));
        run(&mut *b, 0, 7);
        let keys: Vec<_> = (0..N).map(|i| Some(key.fold_in(i as u64))).collect();
        b.reset_envs(&keys).unwrap();
        assert_eq!(a.obs(), b.obs(), "{task} {precision:?}");
        assert_eq!(
            run(&mut *a, 0, 60),
            run(&mut *b, 0, 60),
            "{task} {precision:?}"
        );
    }
}

#[test]
fn a_partial_reset_leaves_the_other_envs_alone() {
    // envs in the first block, across a block boundary and the last one
    let reset = [0usize, 3, 15, 16, 17, 36];
    let own = |i: usize| Key::from_seed(1000 + i as u64);
    for (task, precision) in cases() {
        // two copies of the same 30 steps (deterministic)
        let started = || {
            let mut a = env(task, precision);
            a.reset(Key::from_seed(5));
            run(&mut *a, 0, 30);
            a
        };
        let (mut a, mut b) = (started(), started());
        let keys: Vec<_> = (0..N).map(|i| reset.contains(&i).then(|| own(i))).collect();
        b.reset_envs(&keys).unwrap();
        let od = a.obs_dim();
        let (sa, sb) = (a.last_step(), b.last_step());
        for e in 0..N {
            let rows = |o: &[f32]| o[e * od..(e + 1) * od].to_vec();
            if reset.contains(&e) {
                assert_eq!(sb.episode_length[e], 0, "{task}: env {e} was reset");
                assert_eq!(sb.reward[e], 0.0);
                assert!(!sb.terminated[e] && !sb.truncated[e]);
                assert_ne!(rows(sb.obs), rows(sa.obs), "{task}: env {e} was reset");
            } else {
                assert_eq!(rows(sb.obs), rows(sa.obs), "{task} {precision:?} env {e}");
                assert_eq!(rows(sb.final_obs), rows(sa.final_obs));
                assert_eq!(sb.reward[e].to_bits(), sa.reward[e].to_bits());
                assert_eq!(sb.episode_length[e], sa.episode_length[e]);
                assert_eq!(
                    sb.episode_return[e].to_bits(),
                    sa.episode_return[e].to_bits()
                );
                assert_eq!(sb.terminated[e], sa.terminated[e]);
                assert_eq!(sb.truncated[e], sa.truncated[e]);
            }
        }
        // the envs not reset go on bit for bit (worlds, warm starts, kept
        // positions, episodes and keys untouched)
        let (ra, rb) = (run(&mut *a, 30, 80), run(&mut *b, 30, 80));
        for (t, (sa, sb)) in ra.iter().zip(&rb).enumerate() {
            for e in (0..N).filter(|e| !reset.contains(e)) {
                assert_eq!(sa[e], sb[e], "{task} {precision:?} step {t} env {e}");
            }
        }
        // a reset env depends on its key only: the same keys at other
        // indices (other lanes and blocks) of a fresh env start alike
        let mut c = env(task, precision);
        c.reset(Key::from_seed(77));
        let moved = |j: usize| reset.iter().position(|&i| i == (j + 11) % N);
        let keys_c: Vec<_> = (0..N).map(|j| moved(j).map(|p| own(reset[p]))).collect();
        c.reset_envs(&keys_c).unwrap();
        let mut b2 = started();
        b2.reset_envs(&keys).unwrap();
        for j in 0..N {
            if let Some(p) = moved(j) {
                let i = reset[p];
                assert_eq!(
                    c.obs()[j * od..(j + 1) * od],
                    b2.obs()[i * od..(i + 1) * od],
                    "{task} {precision:?}: env {i}'s key at index {j}"
                );
            }
        }
    }
}

#[test]
fn reset_envs_needs_one_entry_per_env() {
    let mut a = env("cartpole", Precision::F32);
    a.reset(Key::from_seed(1));
    let before = a.obs().to_vec();
    let e = a
        .reset_envs(&[Some(Key::from_seed(2)); 3])
        .unwrap_err()
        .to_string();
    assert!(e.contains("expected 37, got 3"), "{e}");
    assert_eq!(a.obs(), &before[..]);
}
