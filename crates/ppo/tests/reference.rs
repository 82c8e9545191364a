//! horde's PPO against the JAX/MJX reference itself: `tests/data/ppo_reference/`
//! holds what `shared/reference/ppo_mjx_ref.py` computes for a fixed input
//! (written by `tools/gen_ppo_reference.py`): the reference's own initial
//! network, a batch, the loss statistics of four full-batch update steps and
//! the parameters after them, and a GAE case. horde must give the same
//! numbers up to f32 rounding.

use common::f32s;
use horde_ppo::gae::{compute_gae, GaeInput};
use horde_ppo::loss::LossCoefs;
use horde_ppo::net::{Net, NetWorkspaces};
use horde_ppo::train::TrainBatch;
use horde_rng::Key;
use serde_json::Value;

mod common;

fn fixture() -> Value {
    common::fixture("ppo_reference/ppo_reference.json")
}

fn bools(v: &Value) -> Vec<bool> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_bool().unwrap())
        .collect()
}

fn num(v: &Value, key: &str) -> f64 {
    v[key]
        .as_f64()
        .unwrap_or_else(|| panic!("fixture key {key}"))
}

/// Loads the reference's parameters (horde's flat layout) into `net`.
fn set_params(net: &mut Net, p: &Value) {
    let actor = f32s(&p["actor"]);
    let critic = f32s(&p["critic"]);
    assert_eq!(actor.len(), net.actor.num_params());
    assert_eq!(critic.len(), net.critic.num_params());
    net.actor.params_mut().copy_from_slice(&actor);
    net.critic.params_mut().copy_from_slice(&critic);
    net.log_std = f32s(&p["log_std"]);
}

/// Largest |ours - reference| of the parameter change, relative to the
/// largest change the reference made.
fn rel_update_error(before: &[f32], ours: &[f32], reference: &[f32]) -> (f64, f64) {
    let mut max_step = 0.0f64;
    let mut max_err = 0.0f64;
    for ((&b, &o), &r) in before.iter().zip(ours).zip(reference) {
        max_step = max_step.max((r as f64 - b as f64).abs());
        max_err = max_err.max((o as f64 - r as f64).abs());
    }
    (max_err / max_step, max_step)
}

#[test]
fn update_matches_the_jax_reference() {
    let fx = fixture();
    let u = &fx["update"];
    let (od, ad, hidden, rows) = (
        num(u, "obs_dim") as usize,
        num(u, "act_dim") as usize,
        num(u, "hidden") as usize,
        num(u, "rows") as usize,
    );
    let mut net = Net::new(od, ad, hidden, Key::from_seed(0)).unwrap();
    set_params(&mut net, &u["params0"]);
    let before = (
        net.actor.params().to_vec(),
        net.log_std.clone(),
        net.critic.params().to_vec(),
    );
    let batch = &u["batch"];
    let (obs, actions, logprobs) = (
        f32s(&batch["obs"]),
        f32s(&batch["actions"]),
        f32s(&batch["logprobs"]),
    );
    let (advantages, returns, values) = (
        f32s(&batch["advantages"]),
        f32s(&batch["returns"]),
        f32s(&batch["values"]),
    );
    assert_eq!(obs.len(), rows * od);
    let coefs = LossCoefs {
        clip_coef: num(u, "clip_coef") as f32,
        ent_coef: num(u, "ent_coef") as f32,
        vf_coef: num(u, "vf_coef") as f32,
    };
    let (lr, max_norm) = (
        num(u, "learning_rate") as f32,
        num(u, "max_grad_norm") as f32,
    );
    let idx: Vec<usize> = (0..rows).collect();
    let mut ws = NetWorkspaces::new(&net, rows, rows);
    let mut clipped_steps = 0;
    let mut clipfrac_max = 0.0f32;
    for (k, step) in u["steps"].as_array().unwrap().iter().enumerate() {
        let s = net
            .train_step(
                &mut ws,
                TrainBatch {
                    idx: &idx,
                    next_idx: &[],
                    obs: &obs,
                    actions: &actions,
                    logprobs: &logprobs,
                    advantages: &advantages,
                    returns: &returns,
                    values: &values,
                },
                coefs,
                lr,
                max_norm,
                horde_ppo::net::GradShards::one(),
            )
            .unwrap();
        let close = |ours: f32, key: &str, tol: f64| {
            let r = num(step, key);
            assert!(
                (ours as f64 - r).abs() <= tol * r.abs().max(1e-3),
                "step {k}: {key} {ours} vs reference {r}"
            );
        };
        close(s.pg_loss, "pg_loss", 1e-4);
        close(s.v_loss, "v_loss", 1e-5);
        close(s.entropy, "entropy", 1e-6);
        let loss = s.pg_loss + coefs.vf_coef * s.v_loss - coefs.ent_coef * s.entropy;
        close(loss, "loss", 1e-5);
        if s.grad_norm > max_norm {
            clipped_steps += 1;
        }
        clipfrac_max = clipfrac_max.max(s.clipfrac);
    }
    net.flush().unwrap();
    // The fixture exercises the clips: some ratios leave the clip range and
    // the gradient norm exceeds max_grad_norm.
    assert!(clipfrac_max > 0.1, "clipfrac {clipfrac_max}");
    assert!(clipped_steps > 0, "no step had its gradient clipped");
    let p = &u["params_final"];
    for (name, b, ours, reference) in [
        ("actor", &before.0, net.actor.params(), f32s(&p["actor"])),
        ("log_std", &before.1, &net.log_std[..], f32s(&p["log_std"])),
        ("critic", &before.2, net.critic.params(), f32s(&p["critic"])),
    ] {
        let (err, step) = rel_update_error(b, ours, &reference);
        // Measured: about 1e-4 of the update (f32 rounding in other orders).
        assert!(
            err < 1e-3,
            "{name}: parameters after the update differ from the reference's by {err:e} of the step {step:e}"
        );
        assert!(
            step > 1e-4,
            "{name}: the reference's update is too small to test"
        );
    }
}

#[test]
fn gae_matches_the_jax_reference() {
    let fx = fixture();
    let g = &fx["gae"];
    let n = num(g, "num_envs") as usize;
    let (rewards, values) = (
        vec![1.0f32; num(g, "num_steps") as usize * n],
        f32s(&g["values"]),
    );
    let (terminated, truncated) = (bools(&g["terminated"]), bools(&g["truncated"]));
    assert!(terminated.iter().any(|&t| t) && truncated.iter().any(|&t| t));
    let (final_values, last_values) = (f32s(&g["final_values"]), f32s(&g["last_values"]));
    let mut adv = vec![0.0f32; values.len()];
    let mut ret = vec![0.0f32; values.len()];
    compute_gae(
        &GaeInput {
            num_envs: n,
            rewards: &rewards,
            values: &values,
            terminated: &terminated,
            truncated: &truncated,
            final_values: &final_values,
            last_values: &last_values,
        },
        num(g, "gamma") as f32,
        num(g, "gae_lambda") as f32,
        &mut adv,
        &mut ret,
    );
    for (name, ours, reference) in [
        ("advantages", &adv, f32s(&g["advantages"])),
        ("returns", &ret, f32s(&g["returns"])),
    ] {
        for (k, (&o, &r)) in ours.iter().zip(&reference).enumerate() {
            assert!(
                (o - r).abs() <= 1e-5 * r.abs().max(1.0),
                "{name}[{k}] (step {}, env {}): {o} vs reference {r}",
                k / n,
                k % n
            );
        }
    }
}
