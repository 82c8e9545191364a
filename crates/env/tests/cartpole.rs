//! Batched cartpole: resets, termination vs truncation, autoreset,
//! determinism across threads and seeds, divergence, and the random-policy
//! episode length against MuJoCo's reference statistics.

use horde_env::episode::{env_key, episode_key};
use horde_env::random::uniform_actions;
use horde_env::tasks::cartpole::{Cartpole, RESET_BOUND};
use horde_env::{make, BatchEnv, EnvConfig, Key, Precision, Task, VecEnv};
use horde_physics::{Data, F32x16, F64x8, Real};

type Env32 = VecEnv<Cartpole, F32x16>;

fn pool(threads: usize) -> rayon::ThreadPool {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap()
}

/// The reset state of env `e`'s episode `k` after `reset(root)`, rounded
/// to the lane precision of `R`.
fn expected_reset<R: Real>(env: &VecEnv<Cartpole, R>, root: Key, e: usize, k: u64) -> Vec<f64> {
    reset_from(env, episode_key(env_key(root, e), k))
}

/// The reset state drawn from `key`, rounded to the lane precision of `R`.
fn reset_from<R: Real>(env: &VecEnv<Cartpole, R>, key: Key) -> Vec<f64> {
    let mut qpos = vec![0.0; 2];
    let mut qvel = vec![0.0; 2];
    Cartpole.reset(env.model(), key, &mut qpos, &mut qvel);
    qpos.iter()
        .chain(qvel.iter())
        .map(|&x| R::splat(x).lane(0).into())
        .collect()
}

fn state_vec<R: Real>(env: &VecEnv<Cartpole, R>, e: usize) -> Vec<f64> {
    let (q, v) = env.state(e);
    q.into_iter().chain(v).collect()
}

#[test]
fn reset_distribution_within_bounds() {
    let n = 2000;
    let mut env = Env32::new(n).unwrap();
    let (mut lo, mut hi, mut sum) = (f64::MAX, f64::MIN, 0.0);
    for seed in 0..3 {
        env.reset(Key::from_seed(seed));
        for e in 0..n {
            let s = state_vec(&env, e);
            for &x in &s {
                assert!(x.abs() <= RESET_BOUND as f32 as f64, "{x}");
                lo = lo.min(x);
                hi = hi.max(x);
                sum += x;
            }
            // The observation describes that state.
            let o = &env.obs()[e * 5..e * 5 + 5];
            assert_eq!(o[0] as f64, s[0]);
            assert_eq!(o[1] as f64, s[2]);
            assert!((o[2] as f64 - s[1].cos()).abs() < 1e-6);
            assert!((o[3] as f64 - s[1].sin()).abs() < 1e-6);
            assert_eq!(o[4] as f64, s[3]);
            assert_eq!(env.episode_state(e).steps, 0);
        }
    }
    // Uniform on [-0.05, 0.05]: the extremes are reached, the mean is ~0
    // (standard error 0.05 / sqrt(3 * 24000) ~ 1.9e-4).
    assert!(lo < -0.0499 && hi > 0.0499, "{lo} {hi}");
    assert!((sum / (3.0 * n as f64 * 4.0)).abs() < 1e-3);
    // Episode 0 of env e draws from key.fold_in(e).fold_in(0).
    let root = Key::from_seed(11);
    env.reset(root);
    for e in [0, 1, 17, n - 1] {
        assert_eq!(state_vec(&env, e), expected_reset(&env, root, e, 0));
    }
}

#[test]
fn termination_and_truncation_at_the_boundaries() {
    let mut env = Env32::new(6).unwrap();
    env.reset(Key::from_seed(0));
    // env 0: at rest upright on its 500th step -> truncated.
    env.set_state(0, &[0.0, 0.0], &[0.0, 0.0]);
    env.set_episode_steps(0, 499);
    // env 1: beyond the cart limit on its 500th step -> terminated, not truncated.
    env.set_state(1, &[2.45, 0.0], &[0.0, 0.0]);
    env.set_episode_steps(1, 499);
    // env 2: pole beyond the angle limit on its 500th step -> terminated.
    env.set_state(2, &[0.0, -0.25], &[0.0, 0.0]);
    env.set_episode_steps(2, 499);
    // env 3: pole beyond the limit early -> terminated after 8 steps.
    env.set_state(3, &[0.0, 0.3], &[0.0, 0.0]);
    env.set_episode_steps(3, 7);
    // env 4: within limits at step 10 -> nothing ends.
    env.set_state(4, &[2.3, 0.2], &[0.0, 0.0]);
    env.set_episode_steps(4, 10);
    // env 5: at rest on its 499th step -> nothing ends.
    env.set_state(5, &[0.0, 0.0], &[0.0, 0.0]);
    env.set_episode_steps(5, 498);
    let v = env.step(&[0.0; 6]);
    assert_eq!(v.terminated, &[false, true, true, true, false, false]);
    assert_eq!(v.truncated, &[true, false, false, false, false, false]);
    assert_eq!(v.episode_length, &[500, 500, 500, 8, 0, 0]);
    // The env's own return started at 0 here (we only overrode the counter).
    assert_eq!(v.episode_return, &[1.0, 1.0, 1.0, 1.0, 0.0, 0.0]);
    assert_eq!(v.reward, &[1.0; 6]);
    // The final obs is the real next state; e.g. env 1's cart stays beyond 2.4.
    assert!(v.final_obs[5] > 2.4);
    assert!(v.final_obs[2 * 5 + 3] < -0.2); // sin of the hinge angle
    assert_eq!(&v.obs[4 * 5..6 * 5], &v.final_obs[4 * 5..6 * 5]);
    assert_eq!(env.episode_state(4).steps, 11);
    assert_eq!(env.episode_state(5).steps, 499);
    for e in 0..4 {
        assert_eq!(env.episode_state(e).steps, 0);
        assert_eq!(env.episode_state(e).episode, 1);
    }
    // The task's thresholds themselves, exactly, on f64 lanes.
    let m = horde_mjcf::load_str(Cartpole::MJCF, Cartpole::MJCF_FILE).unwrap();
    let mut d = Data::<F64x8>::new(&m, 4).unwrap();
    let b = &mut d.blocks[0];
    b.set_world(0, &[0.0, 0.2095 + 1e-6], &[0.0, 0.0]);
    b.set_world(1, &[0.0, -0.2095 + 1e-6], &[0.0, 0.0]);
    b.set_world(2, &[-2.4 - 1e-6, 0.0], &[0.0, 0.0]);
    b.set_world(3, &[2.4 - 1e-6, 0.0], &[0.0, 0.0]);
    let t = Cartpole.terminated(&[], b, &[]);
    let lanes: Vec<f64> = (0..4).map(|l| t.lane(l)).collect();
    assert_eq!(lanes, [1.0, 0.0, 1.0, 0.0]);
}

#[test]
fn autoreset_replaces_exactly_the_ended_envs() {
    let n = 37; // several blocks, a partial last block
    let root = Key::from_seed(5);
    let mut env = Env32::new(n).unwrap();
    env.reset(root);
    let akey = Key::from_seed(99);
    let mut actions = vec![0.0; n];
    let mut ended = 0;
    for t in 0..200 {
        uniform_actions(akey, t, &mut actions);
        let before: Vec<_> = (0..n).map(|e| env.episode_state(e)).collect();
        // Every other step names a reset key, as the PPO rollout does.
        let reset_key = (t % 2 == 1).then(|| Key::from_seed(1234).fold_in(t));
        let v = match reset_key {
            Some(k) => env.try_step_with_reset_key(&actions, k).unwrap(),
            None => env.step(&actions),
        };
        let (term, trunc) = (v.terminated.to_vec(), v.truncated.to_vec());
        let (obs, final_obs) = (v.obs.to_vec(), v.final_obs.to_vec());
        let lens = v.episode_length.to_vec();
        for e in 0..n {
            let s = env.episode_state(e);
            let o = &obs[e * 5..e * 5 + 5];
            let fo = &final_obs[e * 5..e * 5 + 5];
            if term[e] || trunc[e] {
                ended += 1;
                assert!(!(term[e] && trunc[e]));
                assert_eq!(lens[e], before[e].steps + 1);
                assert_eq!(s.steps, 0);
                assert_eq!(s.episode, before[e].episode + 1);
                // The new state is exactly the next episode's reset draw:
                // from the step's reset key where it named one.
                let want = match reset_key {
                    Some(k) => reset_from(&env, k.fold_in(e as u64)),
                    None => expected_reset(&env, root, e, s.episode),
                };
                assert_eq!(state_vec(&env, e), want);
                assert_eq!(o[0] as f64, want[0]);
                assert_eq!(o[4] as f64, want[3]);
                assert_ne!(o, fo);
                if term[e] {
                    // final_obs shows the failure.
                    assert!(fo[0].abs() > 2.4 || fo[3].abs() > 0.9999 * 0.2095f32.sin());
                } else {
                    assert_eq!(lens[e], 500);
                }
            } else {
                assert_eq!(lens[e], 0);
                assert_eq!(s.steps, before[e].steps + 1);
                assert_eq!(s.episode, before[e].episode);
                assert_eq!(o, fo);
            }
        }
    }
    assert!(ended > 100, "{ended}");
    assert_eq!(env.diverged_count(), 0);
}

/// A digest of `steps` batched steps of random actions.
fn rollout_digest(
    precision: Precision,
    n: usize,
    seed: u64,
    steps: u64,
    threads: usize,
) -> Vec<u64> {
    pool(threads).install(|| {
        let mut env = make(
            "cartpole",
            &EnvConfig {
                num_envs: n,
                precision,
                first_env: 0,
            },
        )
        .unwrap();
        env.reset(Key::from_seed(seed));
        let mut actions = vec![0.0; n];
        let mut out = Vec::new();
        let mut h: u64 = 0xcbf2_9ce4_8422_2325;
        let mix = |h: &mut u64, x: u64| {
            *h ^= x;
            *h = h.wrapping_mul(0x100_0000_01b3);
        };
        for t in 0..steps {
            uniform_actions(Key::from_seed(seed ^ 0xabc), t, &mut actions);
            let v = env.step(&actions);
            for i in 0..n {
                for k in 0..5 {
                    mix(&mut h, v.obs[i * 5 + k].to_bits() as u64);
                    mix(&mut h, v.final_obs[i * 5 + k].to_bits() as u64);
                }
                mix(&mut h, v.reward[i].to_bits() as u64);
                mix(
                    &mut h,
                    v.terminated[i] as u64 | (v.truncated[i] as u64) << 1,
                );
                mix(&mut h, v.episode_length[i] as u64);
            }
            if t % 50 == 49 {
                out.push(h);
            }
        }
        out
    })
}

#[test]
fn same_seed_same_rollout_for_1_and_2_threads() {
    for precision in [Precision::F32, Precision::F64] {
        // 1000 envs: several chunks, a partial last block.
        let a = rollout_digest(precision, 1000, 3, 150, 1);
        let b = rollout_digest(precision, 1000, 3, 150, 2);
        assert_eq!(a, b, "{precision:?}");
        let c = rollout_digest(precision, 1000, 4, 150, 2);
        assert!(a.iter().zip(&c).all(|(x, y)| x != y), "{precision:?}");
    }
}

#[test]
fn env_streams_do_not_depend_on_num_envs() {
    // Env i's trajectory is a function of (seed, i, episode, step) only: the
    // first 20 envs of a 20-env batch and of a 300-env batch coincide (the
    // actions of those envs are the same: uniform_actions is index-based).
    let run = |n: usize| {
        let mut env = Env32::new(n).unwrap();
        env.reset(Key::from_seed(8));
        let mut actions = vec![0.0; n];
        let mut obs = Vec::new();
        for t in 0..120 {
            uniform_actions(Key::from_seed(1), t, &mut actions);
            obs.extend_from_slice(&env.step(&actions).obs[..20 * 5]);
        }
        obs
    };
    assert_eq!(run(20), run(300));
}

#[test]
fn a_diverged_world_is_reset_and_counted() {
    let n = 20;
    let root = Key::from_seed(2);
    let mut clean = Env32::new(n).unwrap();
    let mut bad = Env32::new(n).unwrap();
    clean.reset(root);
    bad.reset(root);
    bad.set_state(3, &[f64::NAN, 0.0], &[0.0, 0.0]);
    bad.set_state(17, &[0.0, 0.0], &[1e30, 0.0]);
    let actions = vec![0.5; n];
    let vc = clean.step(&actions);
    let (co, cterm) = (vc.obs.to_vec(), vc.terminated.to_vec());
    let vb = bad.step(&actions);
    assert!(vb.obs.iter().all(|x| x.is_finite()));
    assert!(vb.final_obs.iter().all(|x| x.is_finite()));
    assert!(vb.reward.iter().all(|x| x.is_finite()));
    for e in 0..n {
        if e == 3 || e == 17 {
            assert!(vb.terminated[e] && !vb.truncated[e]);
            assert_eq!(vb.episode_length[e], 1);
            assert_eq!(&vb.final_obs[e * 5..e * 5 + 5], &vb.obs[e * 5..e * 5 + 5]);
        } else {
            // Neighbour lanes of the same block are unaffected.
            assert_eq!(vb.terminated[e], cterm[e]);
            assert_eq!(&vb.obs[e * 5..e * 5 + 5], &co[e * 5..e * 5 + 5]);
        }
    }
    assert_eq!(bad.diverged_count(), 2);
    assert_eq!(clean.diverged_count(), 0);
    let want = expected_reset(&bad, root, 3, 1);
    assert_eq!(state_vec(&bad, 3), want);
    // The batch goes on normally, and reset() clears the count.
    for _ in 0..50 {
        let v = bad.step(&actions);
        assert!(v.obs.iter().all(|x| x.is_finite()));
    }
    assert_eq!(bad.diverged_count(), 2);
    bad.reset(root);
    assert_eq!(bad.diverged_count(), 0);
}

/// Lengths of the first `per_env` episodes of each of `n` envs under
/// uniform-random actions. (Taking the first E episodes to finish across
/// the batch would favour short episodes by O(num_envs / E): the episodes
/// still running at the cut-off are the long ones.)
fn random_episode_lengths(precision: Precision, n: usize, per_env: usize, seed: u64) -> Vec<f64> {
    let mut env = make(
        "cartpole",
        &EnvConfig {
            num_envs: n,
            precision,
            first_env: 0,
        },
    )
    .unwrap();
    env.reset(Key::from_seed(seed));
    let akey = Key::from_seed(seed).fold_in(1);
    let mut actions = vec![0.0; n];
    let mut count = vec![0; n];
    let mut lengths = Vec::new();
    let mut t = 0;
    while lengths.len() < n * per_env {
        uniform_actions(akey, t, &mut actions);
        t += 1;
        let v = env.step(&actions);
        for (i, c) in count.iter_mut().enumerate() {
            let len = v.episode_length[i];
            if len > 0 && *c < per_env {
                assert_eq!(v.episode_return[i], len as f32);
                *c += 1;
                lengths.push(len as f64);
            }
        }
    }
    lengths
}

#[test]
fn random_policy_episode_length_matches_mujoco_reference() {
    // Reference (MuJoCo C, random_episode_length.py): mean 27.04, std 13.0
    // over 20,000 episodes. Our mean over 4000 episodes must lie within 3
    // standard errors (of ours and the reference's, combined).
    for precision in [Precision::F32, Precision::F64] {
        let x = random_episode_lengths(precision, 200, 20, 0);
        let n = x.len() as f64;
        let mean = x.iter().sum::<f64>() / n;
        let std = (x.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n).sqrt();
        let se = (std * std / n + 13.0f64.powi(2) / 20_000.0).sqrt();
        assert!(
            (mean - 27.04).abs() < 3.0 * se,
            "{precision:?}: mean {mean} std {std} (se {se})"
        );
        assert!((std - 13.0).abs() < 1.5, "{precision:?}: std {std}");
    }
}
