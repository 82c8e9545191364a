//! The actor-critic as PPO uses it: two independent MLPs (actor with a
//! state-independent log-std, critic), their Adam states, batched inference in
//! fixed row chunks, and the two-core minibatch update.

use crate::loss::{value_rows, LossCoefs, LossInput, PolicyLoss};
use crate::train::TrainBatch;
use horde_nn::{
    clip_scale, global_norm, ActorCritic, Adam, FusedWorkspace, Mlp, NnError, Workspace,
};
use horde_rng::Key;
use rayon::prelude::*;
use sha2::{Digest, Sha256};

/// Rows per inference chunk: fixed, so the split (and the bits) do not
/// depend on the thread count.
pub const INFER_CHUNK: usize = 256;

/// The networks and their optimiser state.
#[derive(Clone, Debug)]
pub struct Net {
    /// the policy mean network obs -> hidden -> hidden -> act_dim.
    pub actor: Mlp,
    /// the state-independent log standard deviation, `[act_dim]` (init 0).
    pub log_std: Vec<f32>,
    /// the value network obs -> hidden -> hidden -> 1.
    pub critic: Mlp,
    /// Adam state of the actor's parameters.
    pub adam_actor: Adam,
    /// Adam state of log_std.
    pub adam_log_std: Adam,
    /// Adam state of the critic's parameters.
    pub adam_critic: Adam,
    grad_actor: Vec<f32>,
    grad_log_std: Vec<f32>,
    grad_critic: Vec<f32>,
    /// (clip scale, learning rate) of a computed but not yet applied step.
    pending: Option<(f32, f32)>,
}

/// Scales `grad` by the clip factor (if below 1) and takes an Adam step.
fn apply(
    adam: &mut Adam,
    params: &mut [f32],
    grad: &mut [f32],
    scale: f32,
    lr: f32,
) -> Result<(), NnError> {
    if scale < 1.0 {
        grad.iter_mut().for_each(|g| *g *= scale);
    }
    adam.step(params, grad, lr)
}

/// Statistics of one minibatch step.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct StepStats {
    /// clipped surrogate loss.
    pub pg_loss: f32,
    /// clipped value loss.
    pub v_loss: f32,
    /// policy entropy.
    pub entropy: f32,
    /// approx_kl.
    pub approx_kl: f32,
    /// clip fraction.
    pub clipfrac: f32,
    /// global gradient norm before clipping.
    pub grad_norm: f32,
}

/// Scratch memory for inference and training (allocated once).
pub struct NetWorkspaces {
    actor_infer: Vec<Workspace>,
    critic_infer: Vec<Workspace>,
    actor_train: FusedWorkspace,
    critic_train: FusedWorkspace,
    value_scratch: Vec<f32>,
}

impl NetWorkspaces {
    /// Workspaces for inference on up to `max_rows` rows and for the fused
    /// (block-by-block, any minibatch size) training pass.
    pub fn new(net: &Net, max_rows: usize) -> Self {
        let chunks = max_rows.div_ceil(INFER_CHUNK).max(1);
        NetWorkspaces {
            actor_infer: (0..chunks)
                .map(|_| Workspace::for_mlp(&net.actor))
                .collect(),
            critic_infer: (0..chunks)
                .map(|_| Workspace::for_mlp(&net.critic))
                .collect(),
            actor_train: FusedWorkspace::for_mlp(&net.actor),
            critic_train: FusedWorkspace::for_mlp(&net.critic),
            value_scratch: vec![0.0; max_rows.max(1)],
        }
    }

    fn ensure_rows(&mut self, net: &Net, rows: usize) {
        let chunks = rows.div_ceil(INFER_CHUNK);
        while self.actor_infer.len() < chunks {
            self.actor_infer.push(Workspace::for_mlp(&net.actor));
            self.critic_infer.push(Workspace::for_mlp(&net.critic));
        }
        if self.value_scratch.len() < rows {
            self.value_scratch.resize(rows, 0.0);
        }
    }
}

impl Net {
    /// Orthogonal init (sqrt 2 hidden, 0.01 actor head, 1.0 critic head),
    /// log_std 0, fresh Adam states.
    pub fn new(obs_dim: usize, act_dim: usize, hidden: usize, key: Key) -> Result<Net, NnError> {
        let ActorCritic {
            actor,
            log_std,
            critic,
        } = ActorCritic::new(obs_dim, act_dim, hidden, key)?;
        Ok(Net {
            adam_actor: Adam::new(actor.num_params()),
            adam_log_std: Adam::new(act_dim),
            adam_critic: Adam::new(critic.num_params()),
            grad_actor: vec![0.0; actor.num_params()],
            grad_critic: vec![0.0; critic.num_params()],
            grad_log_std: vec![0.0; log_std.len()],
            pending: None,
            log_std,
            actor,
            critic,
        })
    }

    /// act_dim.
    pub fn act_dim(&self) -> usize {
        self.log_std.len()
    }

    /// FLOPs of one forward pass of both networks for one row.
    pub fn forward_flops_per_row(&self) -> f64 {
        2.0 * (self.actor.num_params() + self.critic.num_params()) as f64
    }

    /// Policy means `[rows * act_dim]` and values `[rows]` for `obs`
    /// `[rows * obs_dim]`, in fixed chunks of rows over the rayon pool.
    pub fn infer(
        &self,
        ws: &mut NetWorkspaces,
        obs: &[f32],
        rows: usize,
        mean: &mut [f32],
        values: &mut [f32],
    ) -> Result<(), NnError> {
        ws.ensure_rows(self, rows);
        let od = self.actor.n_in();
        let ad = self.act_dim();
        let (actor, critic) = (&self.actor, &self.critic);
        let (a_ws, c_ws) = (&mut ws.actor_infer, &mut ws.critic_infer);
        let obs = &obs[..rows * od];
        if rows <= INFER_CHUNK {
            // One chunk per network: skip the parallel-iterator machinery.
            let (a, c) = rayon::join(
                || actor.forward(obs, rows, &mut mean[..rows * ad], &mut a_ws[0]),
                || critic.forward(obs, rows, &mut values[..rows], &mut c_ws[0]),
            );
            return a.and(c);
        }
        let (a, c) = rayon::join(
            || {
                obs.par_chunks(INFER_CHUNK * od)
                    .zip(mean[..rows * ad].par_chunks_mut(INFER_CHUNK * ad))
                    .zip(a_ws.par_iter_mut())
                    .try_for_each(|((x, out), w)| actor.forward(x, x.len() / od, out, w))
            },
            || {
                obs.par_chunks(INFER_CHUNK * od)
                    .zip(values[..rows].par_chunks_mut(INFER_CHUNK))
                    .zip(c_ws.par_iter_mut())
                    .try_for_each(|((x, out), w)| critic.forward(x, x.len() / od, out, w))
            },
        );
        a.and(c)
    }

    /// Values `[rows]` of `obs` (critic only).
    pub fn critic_values(
        &self,
        ws: &mut NetWorkspaces,
        obs: &[f32],
        rows: usize,
        values: &mut [f32],
    ) -> Result<(), NnError> {
        ws.ensure_rows(self, rows);
        let od = self.critic.n_in();
        let critic = &self.critic;
        obs[..rows * od]
            .par_chunks(INFER_CHUNK * od)
            .zip(values[..rows].par_chunks_mut(INFER_CHUNK))
            .zip(ws.critic_infer.par_iter_mut())
            .try_for_each(|((x, out), w)| critic.forward(x, x.len() / od, out, w))
    }

    /// One minibatch step: forward, loss, backward for actor (one core) and
    /// critic (the other), then the global norm over all parameters (torch's
    /// `clip_grad_norm_`). The clipped Adam step is applied at the start of
    /// the next `train_step` (or by [`Net::flush`]), inside the same
    /// two-core join: one synchronisation per minibatch, same arithmetic.
    pub fn train_step(
        &mut self,
        ws: &mut NetWorkspaces,
        b: TrainBatch<'_>,
        c: LossCoefs,
        lr: f32,
        max_norm: f32,
    ) -> Result<StepStats, NnError> {
        let rows = b.rows;
        let pending = self.pending.take();
        let Net {
            actor,
            log_std,
            critic,
            adam_actor,
            adam_log_std,
            adam_critic,
            grad_actor,
            grad_log_std,
            grad_critic,
            ..
        } = self;
        let (actor_ws, critic_ws) = (&mut ws.actor_train, &mut ws.critic_train);
        let (policy, value) = rayon::join(
            || -> Result<_, NnError> {
                if let Some((scale, lr)) = pending {
                    apply(adam_actor, actor.params_mut(), grad_actor, scale, lr)?;
                    apply(adam_log_std, log_std, grad_log_std, scale, lr)?;
                }
                let inp = LossInput {
                    act_dim: log_std.len(),
                    mean: &[],
                    log_std,
                    value: &[],
                    actions: b.actions,
                    old_logprob: b.logprobs,
                    advantages: b.advantages,
                    returns: &[],
                    old_values: &[],
                };
                let mut loss = PolicyLoss::new(&inp, c);
                grad_log_std.iter_mut().for_each(|d| *d = 0.0);
                actor.train_fused(b.obs, rows, actor_ws, grad_actor, |row0, mean, d_mean| {
                    loss.rows(row0, mean, d_mean, grad_log_std)
                })?;
                let p = loss.finish(grad_log_std);
                Ok((p, global_norm(&[grad_actor]), global_norm(&[grad_log_std])))
            },
            || -> Result<_, NnError> {
                if let Some((scale, lr)) = pending {
                    apply(adam_critic, critic.params_mut(), grad_critic, scale, lr)?;
                }
                let inp = LossInput {
                    act_dim: 1,
                    mean: &[],
                    log_std: &[],
                    value: &[],
                    actions: &[],
                    old_logprob: &[],
                    advantages: &[],
                    returns: b.returns,
                    old_values: b.values,
                };
                let mut v_sum = 0.0f64;
                critic.train_fused(b.obs, rows, critic_ws, grad_critic, |row0, v, d_v| {
                    v_sum += value_rows(&inp, c, rows, row0, v, d_v)
                })?;
                let v = 0.5 * (v_sum / rows as f64) as f32;
                Ok((v, global_norm(&[grad_critic])))
            },
        );
        let ((p, n_actor, n_log_std), (v_loss, n_critic)) = (policy?, value?);
        // The global norm over all parameters, from the three parts in a fixed order.
        let sq = |x: f32| x as f64 * x as f64;
        let norm = (sq(n_actor) + sq(n_log_std) + sq(n_critic)).sqrt() as f32;
        self.pending = Some((clip_scale(norm, max_norm), lr));
        Ok(StepStats {
            pg_loss: p.pg_loss,
            v_loss,
            entropy: p.entropy,
            approx_kl: p.approx_kl,
            clipfrac: p.clipfrac,
            grad_norm: norm,
        })
    }

    /// Applies the pending clipped Adam step of the last [`Net::train_step`].
    pub fn flush(&mut self) -> Result<(), NnError> {
        let Some((scale, lr)) = self.pending.take() else {
            return Ok(());
        };
        let Net {
            actor,
            log_std,
            critic,
            adam_actor,
            adam_log_std,
            adam_critic,
            grad_actor,
            grad_log_std,
            grad_critic,
            ..
        } = self;
        let (ra, rc) = rayon::join(
            || {
                apply(adam_actor, actor.params_mut(), grad_actor, scale, lr)?;
                apply(adam_log_std, log_std, grad_log_std, scale, lr)
            },
            || apply(adam_critic, critic.params_mut(), grad_critic, scale, lr),
        );
        ra.and(rc)
    }

    /// SHA-256 over actor params, log_std, critic params (little-endian f32).
    pub fn params_sha256(&self) -> String {
        let mut h = Sha256::new();
        for part in [self.actor.params(), &self.log_std, self.critic.params()] {
            for x in part {
                h.update(x.to_le_bytes());
            }
        }
        h.finalize().iter().map(|b| format!("{b:02x}")).collect()
    }
}
