//! The actor-critic as PPO uses it: two independent MLPs (actor with a
//! state-independent log-std, critic), their Adam states, batched inference in
//! fixed row chunks, and the two-core minibatch update.

use crate::dist::Comm;
use crate::loss::{
    gaussian_logprob, policy_stats, value_rows, LossCoefs, LossInput, PolicyLoss, PolicySums,
};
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
    actor_mb: ActorRows,
    /// the next minibatch's actor rows, gathered ahead by the critic's
    /// thread (see [`TrainBatch::next_idx`])
    actor_next: ActorRows,
    /// the rollout rows `actor_next` holds (empty: none)
    actor_next_idx: Vec<usize>,
    critic_mb: CriticRows,
    value_scratch: Vec<f32>,
    shards: ShardBufs,
}

/// How [`Net::train_step`] splits a minibatch's gradient: into `count`
/// shards added in shard order, computed by the ranks of `comm` in turn.
#[derive(Clone, Copy)]
pub struct GradShards<'a> {
    /// the number of shards (at least 1; `grad_shards` of the config).
    pub count: usize,
    /// the ranks that share the work (one process: [`crate::dist::SingleProcess`]).
    pub comm: &'a dyn Comm,
}

impl GradShards<'_> {
    /// One shard on one process: the whole minibatch at once.
    pub fn one() -> GradShards<'static> {
        GradShards {
            count: 1,
            comm: &crate::dist::SingleProcess,
        }
    }
}

/// Every shard's gradients and loss sums (`[count * width]`), and the bytes
/// in which the ranks exchange them (sized once, at the first step).
#[derive(Default)]
struct ShardBufs {
    actor: Vec<f32>,
    log_std: Vec<f32>,
    critic: Vec<f32>,
    policy: Vec<PolicySums>,
    value: Vec<f64>,
    send: Vec<u8>,
    recv: Vec<u8>,
    counts: Vec<usize>,
}

impl ShardBufs {
    fn ensure(&mut self, count: usize, pa: usize, ad: usize, pc: usize) {
        let grow = |v: &mut Vec<f32>, n: usize| {
            if v.len() != n {
                v.resize(n, 0.0);
            }
        };
        grow(&mut self.actor, count * pa);
        grow(&mut self.log_std, count * ad);
        grow(&mut self.critic, count * pc);
        self.policy.resize(count, PolicySums::default());
        self.value.resize(count, 0.0);
    }

    /// Bytes of one shard: its gradients, then pg_sum, kl_sum, clipped, v_sum.
    fn shard_bytes(&self, count: usize) -> usize {
        4 * (self.actor.len() + self.log_std.len() + self.critic.len()) / count + 4 * 8
    }

    /// Collective: sends this rank's shards (`s % ranks == rank`, in shard
    /// order) and receives every other rank's, so every rank holds all.
    fn exchange(&mut self, comm: &dyn Comm, count: usize) -> Result<(), crate::dist::CommError> {
        let (rank, ranks) = (comm.rank(), comm.size());
        let (pa, ad, pc) = (
            self.actor.len() / count,
            self.log_std.len() / count,
            self.critic.len() / count,
        );
        let per = self.shard_bytes(count);
        self.counts.clear();
        self.counts
            .extend((0..ranks).map(|r| per * (0..count).filter(|s| s % ranks == r).count()));
        let total = per * count;
        if self.recv.len() != total {
            self.recv.resize(total, 0);
        }
        let s = &mut self.send;
        s.clear();
        for k in (rank..count).step_by(ranks) {
            for part in [
                &self.actor[k * pa..(k + 1) * pa],
                &self.log_std[k * ad..(k + 1) * ad],
                &self.critic[k * pc..(k + 1) * pc],
            ] {
                for x in part {
                    s.extend_from_slice(&x.to_le_bytes());
                }
            }
            let p = self.policy[k];
            for x in [p.pg_sum, p.kl_sum, p.clipped as f64, self.value[k]] {
                s.extend_from_slice(&x.to_le_bytes());
            }
        }
        comm.allgather(&self.send, &self.counts, &mut self.recv)?;
        let mut at = 0;
        for r in 0..ranks {
            for k in (r..count).step_by(ranks) {
                let bytes = &self.recv[at..at + per];
                at += per;
                if r == rank {
                    continue;
                }
                let mut it = bytes
                    .chunks_exact(4)
                    .map(|c| f32::from_le_bytes(c.try_into().expect("4 bytes")));
                for dst in [
                    &mut self.actor[k * pa..(k + 1) * pa],
                    &mut self.log_std[k * ad..(k + 1) * ad],
                    &mut self.critic[k * pc..(k + 1) * pc],
                ] {
                    for d in dst.iter_mut() {
                        *d = it.next().expect("sized above");
                    }
                }
                let tail = &bytes[per - 32..];
                let f =
                    |i: usize| f64::from_le_bytes(tail[8 * i..8 * i + 8].try_into().expect("8"));
                self.policy[k] = PolicySums {
                    pg_sum: f(0),
                    kl_sum: f(1),
                    clipped: f(2) as usize,
                };
                self.value[k] = f(3);
            }
        }
        Ok(())
    }
}

/// The minibatch rows the actor's loss reads, gathered by its thread.
#[derive(Default)]
struct ActorRows {
    obs: Vec<f32>,
    actions: Vec<f32>,
    logprobs: Vec<f32>,
    advantages: Vec<f32>,
}

impl ActorRows {
    /// Gathers rows `idx` of the rollout `b` (allocates only for a larger
    /// minibatch than any before).
    fn gather(&mut self, b: &TrainBatch<'_>, idx: &[usize], od: usize, ad: usize) {
        gather_rows(&mut self.obs, b.obs, idx, od);
        gather_rows(&mut self.actions, b.actions, idx, ad);
        gather_rows(&mut self.logprobs, b.logprobs, idx, 1);
        gather_rows(&mut self.advantages, b.advantages, idx, 1);
    }

    fn with_capacity(rows: usize, od: usize, ad: usize) -> ActorRows {
        ActorRows {
            obs: Vec::with_capacity(rows * od),
            actions: Vec::with_capacity(rows * ad),
            logprobs: Vec::with_capacity(rows),
            advantages: Vec::with_capacity(rows),
        }
    }
}

/// The minibatch rows the critic's loss reads, gathered by its thread.
#[derive(Default)]
struct CriticRows {
    obs: Vec<f32>,
    returns: Vec<f32>,
    values: Vec<f32>,
}

impl CriticRows {
    fn gather(&mut self, b: &TrainBatch<'_>, od: usize) {
        gather_rows(&mut self.obs, b.obs, b.idx, od);
        gather_rows(&mut self.returns, b.returns, b.idx, 1);
        gather_rows(&mut self.values, b.values, b.idx, 1);
    }
}

/// `mlp`'s outputs `[rows * n_out]` for `obs` `[rows * n_in]`, in fixed
/// chunks of [`INFER_CHUNK`] rows over the rayon pool (one workspace each),
/// so the bits do not depend on the thread count.
pub(crate) fn forward_chunks(
    mlp: &Mlp,
    ws: &mut [Workspace],
    obs: &[f32],
    rows: usize,
    out: &mut [f32],
) -> Result<(), NnError> {
    let (od, n) = (mlp.n_in(), mlp.n_out());
    let (obs, out) = (&obs[..rows * od], &mut out[..rows * n]);
    if rows <= INFER_CHUNK {
        return mlp.forward(obs, rows, out, &mut ws[0]);
    }
    obs.par_chunks(INFER_CHUNK * od)
        .zip(out.par_chunks_mut(INFER_CHUNK * n))
        .zip(ws.par_iter_mut())
        .try_for_each(|((x, o), w)| mlp.forward(x, x.len() / od, o, w))
}

/// `dst = [src row idx[0], src row idx[1], ...]` for rows of `width`.
fn gather_rows(dst: &mut Vec<f32>, src: &[f32], idx: &[usize], width: usize) {
    dst.clear();
    if width == 1 {
        dst.extend(idx.iter().map(|&k| src[k]));
    } else {
        for &k in idx {
            dst.extend_from_slice(&src[k * width..(k + 1) * width]);
        }
    }
}

impl NetWorkspaces {
    /// Workspaces for inference on up to `max_rows` rows and for the fused
    /// (block-by-block) training pass on minibatches of `minibatch_rows`.
    pub fn new(net: &Net, max_rows: usize, minibatch_rows: usize) -> Self {
        let chunks = max_rows.div_ceil(INFER_CHUNK).max(1);
        let (od, ad) = (net.actor.n_in(), net.act_dim());
        let mb = minibatch_rows;
        NetWorkspaces {
            actor_infer: (0..chunks)
                .map(|_| Workspace::for_mlp(&net.actor))
                .collect(),
            critic_infer: (0..chunks)
                .map(|_| Workspace::for_mlp(&net.critic))
                .collect(),
            actor_train: FusedWorkspace::for_mlp(&net.actor),
            critic_train: FusedWorkspace::for_mlp(&net.critic),
            actor_mb: ActorRows::with_capacity(mb, od, ad),
            actor_next: ActorRows::with_capacity(mb, od, ad),
            actor_next_idx: Vec::with_capacity(mb),
            critic_mb: CriticRows {
                obs: Vec::with_capacity(mb * od),
                returns: Vec::with_capacity(mb),
                values: Vec::with_capacity(mb),
            },
            value_scratch: vec![0.0; max_rows.max(1)],
            shards: ShardBufs::default(),
        }
    }

    /// The actor and critic inference workspaces, sized for `rows` rows.
    pub(crate) fn split_infer(
        &mut self,
        net: &Net,
        rows: usize,
    ) -> (&mut [Workspace], &mut [Workspace]) {
        self.ensure_rows(net, rows);
        (&mut self.actor_infer, &mut self.critic_infer)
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

    /// Policy means `[rows * act_dim]` for `obs` `[rows * obs_dim]` (actor
    /// only; the deterministic policy), in fixed chunks of rows over the
    /// rayon pool.
    pub fn policy_mean(
        &self,
        ws: &mut NetWorkspaces,
        obs: &[f32],
        rows: usize,
        mean: &mut [f32],
    ) -> Result<(), NnError> {
        let (a_ws, _) = ws.split_infer(self, rows);
        forward_chunks(&self.actor, a_ws, obs, rows, mean)
    }

    /// Values `[rows]` of `obs` (critic only).
    pub fn critic_values(
        &self,
        ws: &mut NetWorkspaces,
        obs: &[f32],
        rows: usize,
        values: &mut [f32],
    ) -> Result<(), NnError> {
        let (_, c_ws) = ws.split_infer(self, rows);
        self.critic_forward(c_ws, obs, rows, values)
    }

    /// The actor's half of a rollout step, in fixed chunks of
    /// [`INFER_CHUNK`] rows over the rayon pool: the policy means `[rows *
    /// act_dim]` of `obs` `[rows * obs_dim]`, the sampled actions `mean +
    /// exp(log_std) z` with `z = key.normal_f32(row * act_dim + j)` (JAX's
    /// `normal(key, (rows, act_dim))`), and their
    /// log-probabilities `[rows]`. The bits do not depend on the thread count.
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn actor_sample(
        &self,
        ws: &mut [Workspace],
        obs: &[f32],
        rows: usize,
        key: Key,
        mean: &mut [f32],
        actions: &mut [f32],
        logprobs: &mut [f32],
    ) -> Result<(), NnError> {
        let od = self.actor.n_in();
        let ad = self.act_dim();
        let (actor, log_std) = (&self.actor, &self.log_std[..]);
        let chunk = |c: usize,
                     x: &[f32],
                     m: &mut [f32],
                     a: &mut [f32],
                     lp: &mut [f32],
                     w: &mut Workspace|
         -> Result<(), NnError> {
            let r = x.len() / od;
            actor.forward(x, r, m, w)?;
            let row0 = c * INFER_CHUNK;
            for i in 0..r {
                let (mi, ai) = (&m[i * ad..(i + 1) * ad], &mut a[i * ad..(i + 1) * ad]);
                for j in 0..ad {
                    let z = key.normal_f32(((row0 + i) * ad + j) as u64);
                    ai[j] = mi[j] + log_std[j].exp() * z;
                }
                lp[i] = gaussian_logprob(ai, mi, log_std);
            }
            Ok(())
        };
        let (obs, mean) = (&obs[..rows * od], &mut mean[..rows * ad]);
        let (actions, logprobs) = (&mut actions[..rows * ad], &mut logprobs[..rows]);
        if rows <= INFER_CHUNK {
            return chunk(0, obs, mean, actions, logprobs, &mut ws[0]);
        }
        obs.par_chunks(INFER_CHUNK * od)
            .zip(mean.par_chunks_mut(INFER_CHUNK * ad))
            .zip(actions.par_chunks_mut(INFER_CHUNK * ad))
            .zip(logprobs.par_chunks_mut(INFER_CHUNK))
            .zip(ws.par_iter_mut())
            .enumerate()
            .try_for_each(|(c, ((((x, m), a), lp), w))| chunk(c, x, m, a, lp, w))
    }

    /// Values `[rows]` of `obs`, in fixed chunks over the rayon pool, with
    /// the critic workspaces of [`NetWorkspaces::split_infer`].
    pub(crate) fn critic_forward(
        &self,
        ws: &mut [Workspace],
        obs: &[f32],
        rows: usize,
        values: &mut [f32],
    ) -> Result<(), NnError> {
        forward_chunks(&self.critic, ws, obs, rows, values)
    }

    /// One minibatch step: forward, loss, backward for actor (one core) and
    /// critic (the other), then the global norm over all parameters (torch's
    /// `clip_grad_norm_`). The clipped Adam step is applied at the start of
    /// the next `train_step` (or by [`Net::flush`]), inside the same
    /// two-core join: one synchronisation per minibatch, same arithmetic.
    ///
    /// The minibatch's gradient is the sum of `shards.count` shard
    /// gradients (row ranges `rows * s / count..rows * (s + 1) / count`),
    /// added in shard order; this rank computes the shards `s` with
    /// `s % ranks == rank` and gathers the others' (see [`crate::dist`]).
    pub fn train_step(
        &mut self,
        ws: &mut NetWorkspaces,
        b: TrainBatch<'_>,
        c: LossCoefs,
        lr: f32,
        max_norm: f32,
        shards: GradShards<'_>,
    ) -> Result<StepStats, crate::train::TrainError> {
        let rows = b.idx.len();
        let (od, ad) = (self.actor.n_in(), self.act_dim());
        let (pa, pc) = (self.actor.num_params(), self.critic.num_params());
        let count = shards.count.max(1);
        let (rank, ranks) = (shards.comm.rank(), shards.comm.size());
        let range = |s: usize| (rows * s / count, rows * (s + 1) / count);
        let mine = |s: &usize| s % ranks == rank;
        ws.shards.ensure(count, pa, ad, pc);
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
        // The actor's rows, if the last step's critic thread gathered them.
        let prefetched = !b.idx.is_empty() && ws.actor_next_idx == b.idx;
        ws.actor_next_idx.clear();
        if prefetched {
            std::mem::swap(&mut ws.actor_mb, &mut ws.actor_next);
        }
        let (actor_ws, critic_ws) = (&mut ws.actor_train, &mut ws.critic_train);
        let (actor_mb, critic_mb) = (&mut ws.actor_mb, &mut ws.critic_mb);
        let (actor_next, actor_next_idx) = (&mut ws.actor_next, &mut ws.actor_next_idx);
        let sh = &mut ws.shards;
        let (sh_actor, sh_log_std, sh_policy) = (&mut sh.actor, &mut sh.log_std, &mut sh.policy);
        let (sh_critic, sh_value) = (&mut sh.critic, &mut sh.value);
        let b = &b;
        let (policy, value) = rayon::join(
            || -> Result<_, NnError> {
                if let Some((scale, lr)) = pending {
                    apply(adam_actor, actor.params_mut(), grad_actor, scale, lr)?;
                    apply(adam_log_std, log_std, grad_log_std, scale, lr)?;
                }
                if !prefetched {
                    actor_mb.gather(b, b.idx, od, ad);
                }
                let inp = LossInput {
                    act_dim: log_std.len(),
                    mean: &[],
                    log_std,
                    value: &[],
                    actions: &actor_mb.actions,
                    old_logprob: &actor_mb.logprobs,
                    advantages: &actor_mb.advantages,
                    returns: &[],
                    old_values: &[],
                };
                let mut loss = PolicyLoss::new(&inp, c);
                for s in (0..count).filter(mine) {
                    let (lo, hi) = range(s);
                    let gls = &mut sh_log_std[s * ad..(s + 1) * ad];
                    gls.iter_mut().for_each(|d| *d = 0.0);
                    actor.train_fused(
                        &actor_mb.obs[lo * od..hi * od],
                        hi - lo,
                        actor_ws,
                        &mut sh_actor[s * pa..(s + 1) * pa],
                        |row0, mean, d_mean| loss.rows(lo + row0, mean, d_mean, gls),
                    )?;
                    sh_policy[s] = loss.take_sums();
                }
                Ok(())
            },
            || -> Result<_, NnError> {
                if let Some((scale, lr)) = pending {
                    apply(adam_critic, critic.params_mut(), grad_critic, scale, lr)?;
                }
                critic_mb.gather(b, od);
                let inp = LossInput {
                    act_dim: 1,
                    mean: &[],
                    log_std: &[],
                    value: &[],
                    actions: &[],
                    old_logprob: &[],
                    advantages: &[],
                    returns: &critic_mb.returns,
                    old_values: &critic_mb.values,
                };
                for s in (0..count).filter(mine) {
                    let (lo, hi) = range(s);
                    let mut v_sum = 0.0f64;
                    critic.train_fused(
                        &critic_mb.obs[lo * od..hi * od],
                        hi - lo,
                        critic_ws,
                        &mut sh_critic[s * pc..(s + 1) * pc],
                        |row0, v, d_v| v_sum += value_rows(&inp, c, rows, lo + row0, v, d_v),
                    )?;
                    sh_value[s] = v_sum;
                }
                // The critic is the lighter of the two: its thread gathers
                // the actor's next rows while the actor finishes.
                if !b.next_idx.is_empty() {
                    actor_next.gather(b, b.next_idx, od, ad);
                    actor_next_idx.extend_from_slice(b.next_idx);
                }
                Ok(())
            },
        );
        policy?;
        value?;
        if ranks > 1 {
            ws.shards.exchange(shards.comm, count)?;
        }
        let sh = &ws.shards;
        // The shard sums in shard order: the first copied, the others added.
        let fold = |dst: &mut [f32], src: &[f32], width: usize| {
            dst.copy_from_slice(&src[..width]);
            for s in 1..count {
                for (d, x) in dst.iter_mut().zip(&src[s * width..(s + 1) * width]) {
                    *d += x;
                }
            }
        };
        fold(&mut self.grad_actor, &sh.actor, pa);
        fold(&mut self.grad_log_std, &sh.log_std, ad);
        fold(&mut self.grad_critic, &sh.critic, pc);
        let mut sums = sh.policy[0];
        let mut v_sum = sh.value[0];
        for s in 1..count {
            sums.add(sh.policy[s]);
            v_sum += sh.value[s];
        }
        let p = policy_stats(sums, rows, &self.log_std, c, &mut self.grad_log_std);
        let v_loss = 0.5 * (v_sum / rows as f64) as f32;
        let (n_actor, n_log_std, n_critic) = (
            global_norm(&[&self.grad_actor]),
            global_norm(&[&self.grad_log_std]),
            global_norm(&[&self.grad_critic]),
        );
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
