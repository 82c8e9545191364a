//! horde's seed S is the JAX/MJX reference's seed S: `tests/data/jax_streams/`
//! (written by `tools/gen_jax_streams.py`, which runs the reference's own
//! `build`, `make_rollout` and `update_step`) holds seed 0's initial network,
//! reset states, first action noise, the observations of the first 16 rollout
//! steps, the termination flags of all 128 steps and the first iteration's
//! statistics. horde, drawing the same random numbers, must reproduce them
//! up to f32 rounding (its physics and the reference's MJX agree to ~1e-6).

use common::f32s;
use horde_ppo::train::{RunKeys, Trainer};
use horde_ppo::PpoConfig;
use horde_rng::Key;
use serde_json::Value;

mod common;

fn fixture() -> Value {
    common::fixture("jax_streams/jax_streams.json")
}

fn key(v: &Value) -> Key {
    let a: Vec<u32> = v
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_u64().unwrap() as u32)
        .collect();
    Key([a[0], a[1]])
}

fn max_abs_diff(a: &[f32], b: &[f32]) -> f32 {
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f32::max)
}

#[test]
fn seed_0_keys_and_initial_network_are_the_references() {
    let f = fixture();
    let init = &f["flax_init"];
    let (keys, init_key, reset_key) = RunKeys::new(0);
    // `key, eval_key = split(PRNGKey(0))`, then `key, mk, rk = split(key, 3)`.
    assert_eq!(Key::from_seed(0).split().0, key(&init["key"]));
    assert_eq!(keys.key, key(&init["key"]).split3().0);
    assert_eq!(keys.eval_key, key(&init["eval_key"]));
    assert_eq!(init_key, key(&init["mk"]));
    assert_eq!(reset_key, key(&init["rk"]));

    let trainer = Trainer::new(PpoConfig::default()).unwrap();
    let net = &trainer.net;
    assert_eq!(net.log_std, f32s(&init["log_std"]));
    for (mlp, first) in [(&net.actor, 0), (&net.critic, 3)] {
        let layers = mlp.layout();
        for k in 0..3 {
            let d = &init["dense"][format!("Dense_{}", first + k)];
            let (w, b) = (&layers[2 * k], &layers[2 * k + 1]);
            let shape: Vec<usize> = d["shape"]
                .as_array()
                .unwrap()
                .iter()
                .map(|x| x.as_u64().unwrap() as usize)
                .collect();
            assert_eq!(w.shape, shape, "Dense_{}", first + k);
            let got = &mlp.params()[w.offset..w.offset + w.len()];
            let diff = max_abs_diff(got, &f32s(&d["kernel"]));
            // Same normals; the QR differs only in rounding (f64 Gram-Schmidt
            // here, f32 Householder in JAX).
            assert!(diff < 2e-6, "Dense_{}: max |diff| {diff}", first + k);
            let bias = &mlp.params()[b.offset..b.offset + b.len()];
            assert!(bias.iter().all(|&x| x == 0.0));
        }
    }
}

#[test]
fn seed_0_first_iteration_is_the_references() {
    let f = fixture();
    let it = &f["first_iteration"];
    let cfg = PpoConfig::default();
    let (n, od) = (cfg.num_envs, 5);
    assert_eq!(it["num_envs"].as_u64(), Some(n as u64));
    assert_eq!(it["num_steps"].as_u64(), Some(cfg.num_steps as u64));
    let mut trainer = Trainer::new(cfg.clone()).unwrap();

    // Reset states (bit for bit: the same f32 uniforms) and first observations.
    let env = trainer.env();
    let obs0 = env.obs().to_vec();
    let mut qpos = Vec::new();
    env.qpos_f32(&mut qpos);
    assert_eq!(qpos, f32s(&it["reset_qpos"]));
    let d = max_abs_diff(&obs0, &f32s(&it["obs0"]));
    assert!(d < 1e-6, "obs0 {d}");

    // The first step's action noise.
    let (_, action_key, _) = trainer.keys().key.split3();
    for (i, want) in f32s(&it["noise0"]).into_iter().enumerate() {
        let got = action_key.normal_f32(i as u64);
        assert!((got - want).abs() <= 4.0 * f32::EPSILON * want.abs().max(1.0));
    }

    // One iteration, watching every step.
    let mut obs = obs0;
    let mut terminated = String::new();
    let (rec, _) = trainer
        .iterate(&mut |env, term| {
            if obs.len() < 16 * n * od {
                obs.extend_from_slice(env.obs());
            }
            terminated.extend(term.iter().map(|&t| if t { '1' } else { '0' }));
        })
        .unwrap();
    let want_obs = f32s(&it["obs_first16"]);
    let d = max_abs_diff(&obs[..want_obs.len()], &want_obs);
    assert!(d < 1e-4, "obs of the first 16 steps: max |diff| {d}");
    let want_term = it["terminated"].as_str().unwrap();
    assert_eq!(terminated.len(), want_term.len());
    let flips = terminated
        .chars()
        .zip(want_term.chars())
        .filter(|(a, b)| a != b)
        .count();
    assert_eq!(
        flips, 0,
        "termination flags differ in {flips} of 8192 steps"
    );
    assert_eq!(
        rec.episode_return.unwrap() as f32,
        it["mean_episode_return"].as_f64().unwrap() as f32
    );
    let close = |got: f64, key: &str, tol: f64| {
        let want = it[key].as_f64().unwrap();
        assert!(
            (got - want).abs() <= tol * want.abs().max(1e-3),
            "{key}: horde {got} vs reference {want}"
        );
    };
    // Measured: 1e-7 (value loss, entropy) and 1.4e-5 (policy loss) relative.
    close(rec.value_loss, "v_loss", 1e-5);
    close(rec.entropy, "entropy", 1e-5);
    close(rec.policy_loss, "pg_loss", 1e-3);
    assert_eq!(trainer.keys().key, key(&it["key_after"]));
}
