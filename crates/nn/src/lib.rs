//! Actor-critic networks for PPO, written out explicitly: forward and
//! backward passes of a fixed tanh MLP over small register-tiled matrix
//! products (an AVX-512 kernel where the CPU has one), a libm-free
//! vectorisable [`tanh_fast`], and
//! Adam and global-norm clipping written out. Everything is deterministic:
//! the same inputs give bitwise the same outputs and gradients on every run.
//!
//! # API
//!
//! * [`Mlp`]: `in -> hidden -> hidden -> out`, tanh hidden layers, linear
//!   output. All parameters in one flat `Vec<f32>` ([`Mlp::params`],
//!   [`Mlp::params_mut`]); [`Mlp::layout`] names each tensor (`l1.weight`
//!   `[in, hidden]`, `l1.bias`, `l2.weight`, `l2.bias`, `l3.weight`
//!   `[hidden, out]`, `l3.bias`) with its offset, for checkpoints.
//!   [`Mlp::new`] initialises orthogonally ([`init::orthogonal`]);
//!   [`Mlp::from_params`] restores.
//! * Inference: [`Mlp::forward`] with a [`Workspace`] (blocked over rows,
//!   allocation-free once the workspace is sized).
//! * Training: [`Mlp::forward_train`] keeps activations in a
//!   [`TrainWorkspace`]; [`Mlp::backward`] turns `dL/dout` into `dL/dparams`
//!   (overwriting the gradient vector, same layout as the parameters).
//! * Fused training: [`Mlp::train_fused`] with a [`FusedWorkspace`] does
//!   forward, the caller's per-row loss gradient (a closure) and backward
//!   block by block ([`TRAIN_BLOCK_ROWS`] rows), so the activations stay in
//!   cache at any batch size; same gradients, bitwise, as `forward_train` +
//!   `backward`.
//! * [`ActorCritic`]: the PPO policy: `actor` (outputs the Gaussian mean),
//!   `log_std` (a separate state-independent vector, init 0, part of the
//!   actor's parameters: the caller computes its gradient and gives it its own
//!   optimiser slot) and `critic` (one output, the value).
//! * [`Adam`] (torch semantics, eps 1e-5), [`global_norm`], [`clip_scale`],
//!   [`clip_grad_norm`] (torch's `clip_grad_norm_`).
//!
//! # Example: one minibatch update
//!
//! ```
//! use horde_nn::{clip_grad_norm, ActorCritic, Adam, TrainWorkspace};
//! use horde_rng::Key;
//!
//! let (obs_dim, act_dim, batch) = (5, 1, 8);
//! let mut ac = ActorCritic::new(obs_dim, act_dim, 64, Key::from_seed(0))?;
//! let obs = vec![0.1f32; batch * obs_dim];
//! let (mut ws_a, mut ws_c) = (TrainWorkspace::new(), TrainWorkspace::new());
//! let mean = ac.actor.forward_train(&obs, batch, &mut ws_a)?.to_vec();
//! let value = ac.critic.forward_train(&obs, batch, &mut ws_c)?.to_vec();
//! // The PPO loss gives dL/dmean, dL/dlog_std and dL/dvalue; here a toy loss
//! // L = sum(mean) + sum(value^2) / 2 + 0.5 sum(log_std).
//! let d_mean = vec![1.0f32; mean.len()];
//! let d_value = value.clone();
//! let mut g_actor = vec![0.0; ac.actor.num_params()];
//! let mut g_critic = vec![0.0; ac.critic.num_params()];
//! let mut g_log_std = vec![0.5f32; act_dim];
//! ac.actor.backward(&mut ws_a, &d_mean, &mut g_actor)?;
//! ac.critic.backward(&mut ws_c, &d_value, &mut g_critic)?;
//! let norm = clip_grad_norm(&mut [&mut g_actor, &mut g_log_std, &mut g_critic], 0.5);
//! assert!(norm > 0.0);
//! // Adam is elementwise: one optimiser per vector equals one over all.
//! let mut opt_actor = Adam::new(ac.actor.num_params());
//! let mut opt_log_std = Adam::new(act_dim);
//! let mut opt_critic = Adam::new(ac.critic.num_params());
//! opt_actor.step(ac.actor.params_mut(), &g_actor, 3e-4)?;
//! opt_log_std.step(&mut ac.log_std, &g_log_std, 3e-4)?;
//! opt_critic.step(ac.critic.params_mut(), &g_critic, 3e-4)?;
//! # Ok::<(), horde_nn::NnError>(())
//! ```
//!
//! Actor and critic are independent, so their forward/backward/Adam can run
//! on two threads (e.g. `rayon::join`) without changing any result; only the
//! global norm couples them (compute it after both backward passes).
//!
//! # Determinism across machines
//!
//! The matrix products, the elementwise kernels and [`tanh_fast`] use IEEE
//! arithmetic (including exactly rounded fused multiply-add, in hardware or
//! emulated) in a fixed order: each product element is one multiply-add
//! chain over the inner index in increasing order. So their bits do not
//! depend on the CPU, its vector width (AVX-512, AVX2 or baseline x86-64) or
//! how the rows are split.

mod adam;
mod gemm;
pub mod init;
mod kernels;
mod mlp;
mod simd;
mod tanh;

pub use adam::{clip_grad_norm, clip_scale, global_norm, Adam};
pub use mlp::{
    FusedWorkspace, Mlp, TensorInfo, TrainWorkspace, Workspace, INFER_BLOCK_ROWS, TRAIN_BLOCK_ROWS,
};
pub use tanh::{tanh_fast, TANH_SATURATION};

use horde_rng::Key;

/// Errors from this crate (all from bad shapes or sizes).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum NnError {
    /// A network dimension was zero.
    #[error("{0} must be positive")]
    ZeroSize(&'static str),
    /// A buffer had the wrong length.
    #[error("{what}: expected length {expected}, got {got}")]
    Length {
        /// Which buffer.
        what: &'static str,
        /// The length it must have.
        expected: usize,
        /// The length it had.
        got: usize,
    },
    /// `backward` was called with a workspace that holds no forward pass of
    /// a network of this shape.
    #[error("backward called without a matching forward_train on this workspace")]
    NotForwarded,
}

/// Gain of the hidden layers' orthogonal init (`sqrt(2)`).
pub const HIDDEN_GAIN: f64 = std::f64::consts::SQRT_2;
/// Gain of the actor head's orthogonal init.
pub const ACTOR_HEAD_GAIN: f64 = 0.01;
/// Gain of the critic head's orthogonal init.
pub const CRITIC_HEAD_GAIN: f64 = 1.0;

/// The PPO policy and value networks (CleanRL's continuous-action agent).
#[derive(Clone, Debug, PartialEq)]
pub struct ActorCritic {
    /// `obs -> hidden -> hidden -> act` (the Gaussian mean).
    pub actor: Mlp,
    /// State-independent log standard deviation per action dimension (init 0).
    pub log_std: Vec<f32>,
    /// `obs -> hidden -> hidden -> 1` (the value).
    pub critic: Mlp,
}

/// The key flax derives for the kernel of a module's `k`-th `Dense` layer
/// (`Dense_k`, numbered in call order: the actor's three layers, then the
/// critic's three) under `model.init(key, ...)` is `fold_in(key, FLAX_DENSE_FOLD[k])`:
/// flax's `LazyRng` folds in the first 4 bytes (big-endian) of
/// `sha1("Dense_k" ++ [1])`, the module's name and its rng counter (the kernel
/// is its first parameter). Checked against flax in `tests/data/jax_streams`.
pub const FLAX_DENSE_FOLD: [u64; 6] = [
    2_998_342_421,
    111_800_540,
    1_369_348_361,
    1_344_899_921,
    3_539_931_972,
    2_772_745_794,
];

impl ActorCritic {
    /// Fresh networks, exactly as the JAX/MJX reference's flax `ActorCritic`
    /// initialises them from the same `key`: actor layers from
    /// `key.fold_in(FLAX_DENSE_FOLD[0..3])` with head gain 0.01, critic layers
    /// from `FLAX_DENSE_FOLD[3..6]` with head gain 1, zero biases, `log_std = 0`.
    pub fn new(
        obs_dim: usize,
        act_dim: usize,
        hidden: usize,
        key: Key,
    ) -> Result<ActorCritic, NnError> {
        let k = FLAX_DENSE_FOLD.map(|h| key.fold_in(h));
        Ok(ActorCritic {
            actor: Mlp::with_layer_keys(
                obs_dim,
                hidden,
                act_dim,
                ACTOR_HEAD_GAIN,
                [k[0], k[1], k[2]],
            )?,
            log_std: vec![0.0; act_dim],
            critic: Mlp::with_layer_keys(obs_dim, hidden, 1, CRITIC_HEAD_GAIN, [k[3], k[4], k[5]])?,
        })
    }

    /// Observation width.
    pub fn obs_dim(&self) -> usize {
        self.actor.n_in()
    }

    /// Action width.
    pub fn act_dim(&self) -> usize {
        self.actor.n_out()
    }

    /// Total parameters: actor + log_std + critic.
    pub fn num_params(&self) -> usize {
        self.actor.num_params() + self.log_std.len() + self.critic.num_params()
    }

    /// Rollout inference: the action means (`[batch, act_dim]`) and values
    /// (`[batch]`) for `obs` (`[batch, obs_dim]`), one workspace for both.
    pub fn forward(
        &self,
        obs: &[f32],
        batch: usize,
        mean: &mut [f32],
        value: &mut [f32],
        ws: &mut Workspace,
    ) -> Result<(), NnError> {
        self.actor.forward(obs, batch, mean, ws)?;
        self.critic.forward(obs, batch, value, ws)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn column_norm(m: &Mlp) -> f64 {
        let w3 = &m.layout()[4];
        m.params()[w3.offset..w3.offset + w3.len()]
            .iter()
            .map(|&v| (v as f64) * (v as f64))
            .sum::<f64>()
            .sqrt()
    }

    #[test]
    fn actor_critic_init_and_forward() {
        let ac = ActorCritic::new(5, 2, 64, Key::from_seed(3)).unwrap();
        assert_eq!((ac.obs_dim(), ac.act_dim()), (5, 2));
        assert_eq!(ac.log_std, vec![0.0, 0.0]);
        assert_eq!(ac.critic.n_out(), 1);
        assert_eq!(
            ac.num_params(),
            Mlp::num_params_for(5, 64, 2) + 2 + Mlp::num_params_for(5, 64, 1)
        );
        // Head gains: each actor output column has norm 0.01, the critic's 1.
        assert!((column_norm(&ac.critic) - CRITIC_HEAD_GAIN).abs() < 1e-5);
        let w3 = &ac.actor.layout()[4];
        for c in 0..2 {
            let norm: f64 = (0..64)
                .map(|j| ac.actor.params()[w3.offset + j * 2 + c] as f64)
                .map(|v| v * v)
                .sum::<f64>()
                .sqrt();
            assert!((norm - ACTOR_HEAD_GAIN).abs() < 1e-7, "{norm}");
        }
        // Actor and critic hidden layers come from different keys.
        assert_ne!(ac.actor.params()[..320], ac.critic.params()[..320]);
        let batch = 300;
        let obs: Vec<f32> = (0..batch * 5).map(|i| (i as f32 * 0.37).sin()).collect();
        let (mut mean, mut value) = (vec![0.0; batch * 2], vec![0.0; batch]);
        let mut ws = Workspace::new();
        ac.forward(&obs, batch, &mut mean, &mut value, &mut ws)
            .unwrap();
        let (mut m2, mut v2) = (vec![0.0; batch * 2], vec![0.0; batch]);
        ac.actor
            .forward(&obs, batch, &mut m2, &mut Workspace::new())
            .unwrap();
        ac.critic
            .forward(&obs, batch, &mut v2, &mut Workspace::new())
            .unwrap();
        assert_eq!((&mean, &value), (&m2, &v2));
        assert!(ac
            .forward(&obs, batch, &mut [0.0; 3], &mut v2, &mut ws)
            .is_err());
        assert!(ActorCritic::new(5, 0, 64, Key::from_seed(0)).is_err());
    }
}
