//! `TrainBatch::next_idx`: the critic's thread gathers the actor's rows of
//! the next minibatch ahead of its step. The copies are the ones the actor
//! would make, so training gives the same bits with and without it, and a
//! step whose rows are not the ones gathered ahead gathers its own.

use horde_ppo::loss::LossCoefs;
use horde_ppo::net::{GradShards, Net, NetWorkspaces};
use horde_ppo::train::TrainBatch;
use horde_rng::Key;

const OD: usize = 5;
const AD: usize = 3;
const ROWS: usize = 96;
const MB: usize = 24;

struct Rollout {
    obs: Vec<f32>,
    actions: Vec<f32>,
    logprobs: Vec<f32>,
    advantages: Vec<f32>,
    returns: Vec<f32>,
    values: Vec<f32>,
}

fn rollout() -> Rollout {
    // A deterministic, varied batch (values of the size PPO sees).
    let f = |i: usize, k: usize| (((i * 37 + k * 11) % 97) as f32 / 97.0 - 0.5) * 2.0;
    Rollout {
        obs: (0..ROWS * OD).map(|i| f(i, 1)).collect(),
        actions: (0..ROWS * AD).map(|i| f(i, 2)).collect(),
        logprobs: (0..ROWS).map(|i| f(i, 3) - 3.0).collect(),
        advantages: (0..ROWS).map(|i| f(i, 4)).collect(),
        returns: (0..ROWS).map(|i| f(i, 5) * 4.0).collect(),
        values: (0..ROWS).map(|i| f(i, 6) * 4.0).collect(),
    }
}

fn batch<'a>(r: &'a Rollout, idx: &'a [usize], next_idx: &'a [usize]) -> TrainBatch<'a> {
    TrainBatch {
        idx,
        next_idx,
        obs: &r.obs,
        actions: &r.actions,
        logprobs: &r.logprobs,
        advantages: &r.advantages,
        returns: &r.returns,
        values: &r.values,
    }
}

/// What each step passes as `next_idx`.
#[derive(Clone, Copy)]
enum Next {
    /// nothing
    None,
    /// the next chunk of the epoch (nothing after the last)
    Right,
    /// a chunk other than the next one (the step after must not use it)
    Wrong,
    /// as `Right`, and after the epoch's last chunk its first: the slice
    /// the next epoch's first step uses, refilled by the new permutation
    /// (same address, other rows; the step must not use it)
    Stale,
}

/// Two epochs of minibatch steps over `perm`'s chunks, passing `next` as
/// `next_idx`.
fn train(next: Next) -> (String, Vec<f32>) {
    let r = rollout();
    let mut net = Net::new(OD, AD, 16, Key::from_seed(7)).unwrap();
    let mut ws = NetWorkspaces::new(&net, ROWS, MB);
    let coefs = LossCoefs {
        clip_coef: 0.2,
        ent_coef: 0.01,
        vf_coef: 0.5,
    };
    let (mut perm, mut scratch) = (Vec::new(), Vec::new());
    let mut losses = Vec::new();
    for epoch in 0..2u64 {
        Key::from_seed(100 + epoch).permutation(ROWS, &mut perm, &mut scratch);
        let chunks: Vec<&[usize]> = perm.chunks(MB).collect();
        for (i, idx) in chunks.iter().enumerate() {
            let next: &[usize] = match next {
                Next::None => &[],
                Next::Right => chunks.get(i + 1).copied().unwrap_or(&[]),
                Next::Wrong => chunks[(i + 2) % chunks.len()],
                Next::Stale => chunks[(i + 1) % chunks.len()],
            };
            let s = net
                .train_step(
                    &mut ws,
                    batch(&r, idx, next),
                    coefs,
                    3e-3,
                    0.5,
                    GradShards::one(),
                )
                .unwrap();
            losses.extend([s.pg_loss, s.v_loss, s.grad_norm]);
        }
    }
    net.flush().unwrap();
    (net.params_sha256(), losses)
}

#[test]
fn gathering_the_next_minibatch_ahead_changes_no_bits() {
    let plain = train(Next::None);
    let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    // rows gathered ahead are used only by the step they were gathered
    // for; the others gather their own
    for (next, what) in [
        (Next::Right, "next_idx"),
        (Next::Wrong, "a wrong next_idx"),
        (Next::Stale, "a next_idx refilled before its step"),
    ] {
        let got = train(next);
        assert_eq!(plain.0, got.0, "parameters after training, {what}");
        assert_eq!(bits(&plain.1), bits(&got.1), "per-step losses, {what}");
    }
}
