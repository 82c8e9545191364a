//! The PPO training loop: one iteration = a rollout of `num_envs x num_steps`
//! with the current policy, GAE, then `update_epochs` passes of
//! `num_minibatches` shuffled minibatches. Actor and critic are independent
//! networks, so the update runs them on two cores with no cross-thread
//! reduction besides the global gradient norm (a sum of three numbers in a
//! fixed order): results do not depend on the thread count.

use crate::config::{PpoConfig, PrecisionName};
use crate::dist::Comm;
use crate::gae::{compute_gae, GaeInput};
use crate::loss::LossCoefs;
use crate::metrics::IterationRecord;
use crate::net::{Net, NetWorkspaces};
use crate::normalize::{RewardScaler, RunningMeanStd};
use horde_env::{BatchEnv, EnvConfig, Precision};
use horde_rng::Key;
use std::sync::Arc;
use std::time::Instant;

/// Errors of training.
#[derive(Debug, thiserror::Error)]
pub enum TrainError {
    /// The configuration is impossible.
    #[error(transparent)]
    Config(#[from] crate::config::ConfigError),
    /// The environment could not be built.
    #[error(transparent)]
    Env(#[from] horde_env::EnvError),
    /// A checkpoint could not be written or read.
    #[error("{path}: {message}")]
    Checkpoint {
        /// the file
        path: String,
        /// what went wrong
        message: String,
    },
    /// The network code reported a shape error (a bug, reported rather than panicking).
    #[error("network: {0}")]
    Nn(#[from] horde_nn::NnError),
    /// The run cannot fit in this machine's memory (refused before allocating).
    #[error(transparent)]
    TooBig(Box<crate::memory::TooBig>),
    /// A counter (iterations, env steps) would overflow.
    #[error("{0} would overflow")]
    Overflow(&'static str),
    /// The transport between the ranks of a data-parallel run failed.
    #[error("between the ranks: {0}")]
    Comm(#[from] crate::dist::CommError),
    /// The policy produced non-finite numbers (diverged training).
    #[error("training diverged at iteration {iteration}: {what} is not finite")]
    Diverged {
        /// the iteration
        iteration: usize,
        /// the quantity
        what: &'static str,
    },
}

impl From<Box<crate::memory::TooBig>> for TrainError {
    fn from(e: Box<crate::memory::TooBig>) -> Self {
        TrainError::TooBig(e)
    }
}

/// The random keys of a run, drawn exactly as the JAX/MJX reference
/// (`ppo_mjx_ref.py`, CleanRL/PureJaxRL style) draws them, so that horde's
/// seed S and the reference's seed S use the same random numbers:
/// `key, eval_key = split(PRNGKey(seed))`; `key, init_key, reset_key =
/// split(key, 3)` (network init as flax's from `init_key`, first reset
/// states from `split(reset_key, num_envs)`); every rollout step `key,
/// action_key, reset_key = split(key, 3)` (action noise `normal(action_key,
/// (num_envs, act_dim))`, autoreset states from `split(reset_key,
/// num_envs)`); after the rollout `key, update_key = split(key)`, and every
/// epoch `update_key, perm_key = split(update_key)`, minibatches from
/// `permutation(perm_key, batch)`; the eval resets from `split(eval_key,
/// eval_envs)`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct RunKeys {
    /// the key carried from step to step (JAX's `runner` key)
    pub key: Key,
    /// the key of the deterministic evaluation
    pub eval_key: Key,
}

impl RunKeys {
    /// The keys of `seed` before anything is drawn, and the network-init and
    /// first-reset keys.
    pub fn new(seed: u64) -> (RunKeys, Key, Key) {
        let (key, eval_key) = Key::from_seed(seed).split();
        let (key, init_key, reset_key) = key.split3();
        (RunKeys { key, eval_key }, init_key, reset_key)
    }
}

/// Wall-clock split of one iteration (never part of the deterministic metrics).
#[derive(Clone, Copy, Debug, Default)]
pub struct IterTiming {
    /// seconds in the rollout (policy inference + env steps).
    pub rollout_s: f64,
    /// seconds in GAE and the update.
    pub update_s: f64,
    /// seconds of both spent exchanging data with the other ranks (0 for
    /// one process).
    pub comm_s: f64,
}

/// Rollout storage, `[num_steps][num_envs]` (preallocated once).
struct Rollout {
    obs: Vec<f32>,
    actions: Vec<f32>,
    logprobs: Vec<f32>,
    rewards: Vec<f32>,
    values: Vec<f32>,
    terminated: Vec<bool>,
    truncated: Vec<bool>,
    final_values: Vec<f32>,
    last_values: Vec<f32>,
    advantages: Vec<f32>,
    returns: Vec<f32>,
    // per step scratch
    mean: Vec<f32>,
    trunc_idx: Vec<usize>,
    trunc_obs: Vec<f32>,
    trunc_values: Vec<f32>,
}

/// A PPO run in progress: config, env, networks, optimizer, rollout storage.
pub struct Trainer {
    cfg: PpoConfig,
    /// the ranks this run is split over (one for a run of its own).
    comm: Arc<dyn Comm>,
    /// the run's random keys (saved in checkpoints)
    pub(crate) keys: RunKeys,
    env: Box<dyn BatchEnv>,
    /// The actor-critic and its optimiser state.
    pub net: Net,
    /// Running statistics of the raw observations (updated only with
    /// `norm_obs`; part of the policy, saved in checkpoints).
    pub obs_rms: RunningMeanStd,
    /// The reward scaler's state (used only with `norm_reward`).
    pub reward_scaler: RewardScaler,
    /// The policy's view of the envs' current observations: `env.obs()`,
    /// normalised by `obs_rms` with `norm_obs`.
    cur_obs: Vec<f32>,
    ws: NetWorkspaces,
    ro: Rollout,
    perm: Vec<usize>,
    perm_scratch: Vec<u64>,
    obs_dim: usize,
    act_dim: usize,
    /// iterations done so far.
    pub iteration: usize,
    /// env steps taken so far.
    pub env_steps: u64,
    /// per-iteration records so far.
    pub records: Vec<IterationRecord>,
}

pub(crate) fn env_config(cfg: &PpoConfig, num_envs: usize) -> EnvConfig {
    EnvConfig {
        num_envs,
        precision: precision(cfg),
        first_env: 0,
    }
}

fn precision(cfg: &PpoConfig) -> Precision {
    match cfg.precision {
        PrecisionName::F32 => Precision::F32,
        PrecisionName::F64 => Precision::F64,
    }
}

/// The `num_envs` envs of `cfg`'s task, split over `comm`'s ranks.
pub(crate) fn make_env(
    cfg: &PpoConfig,
    num_envs: usize,
    comm: &Arc<dyn Comm>,
) -> Result<Box<dyn BatchEnv>, TrainError> {
    Ok(crate::dist::make_env(
        &cfg.task,
        &cfg.task_params,
        precision(cfg),
        num_envs,
        comm,
    )?)
}

impl Trainer {
    /// Validates the config, builds the env and the networks, resets the envs.
    pub fn new(cfg: PpoConfig) -> Result<Trainer, TrainError> {
        Trainer::with_comm(cfg, crate::dist::single())
    }

    /// [`Trainer::new`] for one rank of a run split over `comm`'s ranks
    /// (see [`crate::dist`]): every rank calls it with the same config, and
    /// then makes the same calls; the trainers stay bitwise equal to one
    /// process's.
    pub fn with_comm(cfg: PpoConfig, comm: Arc<dyn Comm>) -> Result<Trainer, TrainError> {
        cfg.validate()?;
        cfg.validate_ranks(comm.size())?;
        // Sizes first (from a one-env probe of the task), so that a run that
        // cannot fit is refused before anything large is allocated.
        let probe = horde_env::make_with_params(&cfg.task, &cfg.task_params, &env_config(&cfg, 1))?;
        crate::memory::training_estimate(&cfg, probe.obs_dim(), probe.act_dim(), probe.nq())
            .check()?;
        drop(probe);
        let (keys, init_key, reset_key) = RunKeys::new(cfg.seed);
        let mut env = make_env(&cfg, cfg.num_envs, &comm)?;
        env.reset(reset_key);
        let (obs_dim, act_dim) = (env.obs_dim(), env.act_dim());
        let net = Net::new(obs_dim, act_dim, cfg.hidden, init_key)?;
        let (n, t) = (cfg.num_envs, cfg.num_steps);
        let len = n * t;
        let mbs = cfg.minibatch_size();
        let ws = NetWorkspaces::new(&net, n.max(cfg.eval_envs), mbs);
        let mut trainer = Trainer {
            ro: Rollout {
                obs: vec![0.0; len * obs_dim],
                actions: vec![0.0; len * act_dim],
                logprobs: vec![0.0; len],
                rewards: vec![0.0; len],
                values: vec![0.0; len],
                terminated: vec![false; len],
                truncated: vec![false; len],
                final_values: vec![0.0; len],
                last_values: vec![0.0; n],
                advantages: vec![0.0; len],
                returns: vec![0.0; len],
                mean: vec![0.0; n * act_dim],
                trunc_idx: Vec::with_capacity(n),
                trunc_obs: Vec::with_capacity(n * obs_dim),
                trunc_values: vec![0.0; n],
            },
            perm: Vec::with_capacity(len),
            perm_scratch: Vec::with_capacity(len),
            cfg,
            comm,
            keys,
            env,
            net,
            obs_rms: RunningMeanStd::new(obs_dim),
            reward_scaler: RewardScaler::new(n),
            cur_obs: vec![0.0; n * obs_dim],
            ws,
            obs_dim,
            act_dim,
            iteration: 0,
            env_steps: 0,
            records: Vec::new(),
        };
        trainer.observe_env(true);
        Ok(trainer)
    }

    /// Sets the policy's view of the envs' observations from `env.obs()`:
    /// with `norm_obs`, first merges them into `obs_rms` (when `update`),
    /// then normalises them. Called after every reset and step; without
    /// `update` after a checkpoint restore (whose statistics already hold
    /// these observations).
    pub(crate) fn observe_env(&mut self, update: bool) {
        let n = self.cfg.num_envs;
        observe(
            &self.cfg,
            &mut self.obs_rms,
            update,
            self.env.obs(),
            n,
            &mut self.cur_obs,
        );
    }

    /// The run's random keys as they stand (the carried key advances with
    /// every rollout step and update).
    pub fn keys(&self) -> RunKeys {
        self.keys
    }

    /// The config this run uses.
    pub fn config(&self) -> &PpoConfig {
        &self.cfg
    }

    /// The ranks this run is split over.
    pub fn comm(&self) -> &Arc<dyn Comm> {
        &self.comm
    }

    /// The training env (for recording its states).
    pub fn env(&self) -> &dyn BatchEnv {
        &*self.env
    }

    /// Mutable access to the training env (checkpoint restore).
    pub(crate) fn env_mut(&mut self) -> &mut dyn BatchEnv {
        &mut *self.env
    }

    /// Whether every iteration of the budget is done.
    pub fn finished(&self) -> bool {
        self.iteration >= self.cfg.num_iterations()
    }

    /// FLOPs of one iteration's GEMMs (rollout inference and update), for
    /// reporting achieved GFLOP/s.
    pub fn flops_per_iteration(&self) -> (f64, f64) {
        let per_row = self.net.forward_flops_per_row();
        let rollout = per_row * self.cfg.batch_size() as f64;
        // forward + backward (about 2x forward) per epoch
        let update = 3.0 * per_row * (self.cfg.batch_size() * self.cfg.update_epochs) as f64;
        (rollout, update)
    }

    // region: iteration
    /// One full iteration: rollout, GAE, update. `on_frame` sees the env
    /// after every control step (used by the recorder); pass `|_| {}` otherwise.
    pub fn iterate(
        &mut self,
        on_frame: &mut dyn FnMut(&dyn BatchEnv, &[bool]),
    ) -> Result<(IterationRecord, IterTiming), TrainError> {
        let t0 = Instant::now();
        let comm0 = self.comm.seconds();
        let (ep_sum, ep_len_sum, ep_count) = self.rollout(on_frame)?;
        let t1 = Instant::now();
        self.gae();
        let stats = self.update()?;
        let t2 = Instant::now();
        self.iteration = self
            .iteration
            .checked_add(1)
            .ok_or(TrainError::Overflow("the iteration counter"))?;
        self.env_steps = self
            .env_steps
            .checked_add(self.cfg.batch_size() as u64)
            .ok_or(TrainError::Overflow("the env-step counter"))?;
        let rec = IterationRecord {
            iteration: self.iteration,
            env_steps: self.env_steps,
            episode_return: (ep_count > 0).then(|| ep_sum / ep_count as f64),
            episode_length: (ep_count > 0).then(|| ep_len_sum / ep_count as f64),
            episodes: ep_count,
            policy_loss: stats[0],
            value_loss: stats[1],
            entropy: stats[2],
            approx_kl: stats[3],
            clipfrac: stats[4],
            grad_norm: stats[5],
            diverged_worlds: self.env.diverged_count(),
        };
        self.records.push(rec.clone());
        Ok((
            rec,
            IterTiming {
                rollout_s: (t1 - t0).as_secs_f64(),
                update_s: (t2 - t1).as_secs_f64(),
                comm_s: self.comm.seconds() - comm0,
            },
        ))
    }
    // endregion

    // region: rollout
    /// Collects `num_steps` control steps of every env. Returns the sum of
    /// finished episodes' returns and lengths and their count.
    fn rollout(
        &mut self,
        on_frame: &mut dyn FnMut(&dyn BatchEnv, &[bool]),
    ) -> Result<(f64, f64, usize), TrainError> {
        let (n, od, ad) = (self.cfg.num_envs, self.obs_dim, self.act_dim);
        let (mut ep_sum, mut ep_len, mut ep_count) = (0.0f64, 0.0f64, 0usize);
        let Trainer {
            cfg,
            env,
            net,
            ws,
            ro,
            keys,
            obs_rms,
            reward_scaler,
            cur_obs,
            ..
        } = self;
        let cfg = &*cfg;
        for t in 0..cfg.num_steps {
            let (key, action_key, reset_key) = keys.key.split3();
            keys.key = key;
            let base = t * n;
            let obs_t = &mut ro.obs[base * od..(base + n) * od];
            obs_t.copy_from_slice(cur_obs);
            let obs_t = &*obs_t;
            let (a_ws, c_ws) = ws.split_infer(net, n);
            let values_t = &mut ro.values[base..base + n];
            let actions_t = &mut ro.actions[base * ad..(base + n) * ad];
            let logprobs_t = &mut ro.logprobs[base..base + n];
            let (mean, rewards_t) = (&mut ro.mean, &mut ro.rewards[base..base + n]);
            let terminated_t = &mut ro.terminated[base..base + n];
            let truncated_t = &mut ro.truncated[base..base + n];
            let final_values_t = &mut ro.final_values[base..base + n];
            let (trunc_idx, trunc_obs) = (&mut ro.trunc_idx, &mut ro.trunc_obs);
            let net = &*net;
            // One hand-off per control step: this thread samples the actions
            // and steps the envs while another computes the values (which
            // only GAE needs).
            let (acted, valued) = rayon::join(
                || -> Result<(f64, f64, usize), TrainError> {
                    net.actor_sample(a_ws, obs_t, n, action_key, mean, actions_t, logprobs_t)?;
                    let step = env.try_step_with_reset_key(actions_t, reset_key)?;
                    rewards_t.copy_from_slice(step.reward);
                    terminated_t.copy_from_slice(step.terminated);
                    truncated_t.copy_from_slice(step.truncated);
                    if cfg.norm_reward {
                        let ended = |i: usize| step.terminated[i] || step.truncated[i];
                        reward_scaler.scale(rewards_t, ended, cfg.gamma, cfg.clip_reward);
                    }
                    observe(cfg, obs_rms, true, step.obs, n, cur_obs);
                    trunc_idx.clear();
                    trunc_obs.clear();
                    let (mut sum, mut len, mut count) = (0.0f64, 0.0f64, 0usize);
                    for i in 0..n {
                        if step.terminated[i] || step.truncated[i] {
                            sum += step.episode_return[i] as f64;
                            len += step.episode_length[i] as f64;
                            count += 1;
                        }
                        if step.truncated[i] && !step.terminated[i] {
                            trunc_idx.push(i);
                            trunc_obs.extend_from_slice(&step.final_obs[i * od..(i + 1) * od]);
                        }
                    }
                    if cfg.norm_obs {
                        obs_rms.normalize(trunc_obs, cfg.clip_obs);
                    }
                    final_values_t.fill(0.0);
                    Ok((sum, len, count))
                },
                || net.critic_forward(c_ws, obs_t, n, values_t),
            );
            let (sum, len, count) = acted?;
            valued?;
            ep_sum += sum;
            ep_len += len;
            ep_count += count;
            let m = ro.trunc_idx.len();
            if m > 0 {
                net.critic_values(ws, &ro.trunc_obs, m, &mut ro.trunc_values[..m])?;
                for (k, &i) in ro.trunc_idx.iter().enumerate() {
                    ro.final_values[base + i] = ro.trunc_values[k];
                }
            }
            on_frame(&**env, &ro.terminated[base..base + n]);
        }
        self.net
            .critic_values(&mut self.ws, &self.cur_obs, n, &mut self.ro.last_values)?;
        Ok((ep_sum, ep_len, ep_count))
    }
    // endregion

    // region: gae-call
    fn gae(&mut self) {
        let input = GaeInput {
            num_envs: self.cfg.num_envs,
            rewards: &self.ro.rewards,
            values: &self.ro.values,
            terminated: &self.ro.terminated,
            truncated: &self.ro.truncated,
            final_values: &self.ro.final_values,
            last_values: &self.ro.last_values,
        };
        compute_gae(
            &input,
            self.cfg.gamma as f32,
            self.cfg.gae_lambda as f32,
            &mut self.ro.advantages,
            &mut self.ro.returns,
        );
    }
    // endregion

    // region: update
    /// update_epochs x num_minibatches steps of Adam on the PPO loss. Returns
    /// means of (pg_loss, v_loss, entropy, approx_kl, clipfrac, grad_norm).
    fn update(&mut self) -> Result<[f64; 6], TrainError> {
        let cfg = &self.cfg;
        let batch = cfg.batch_size();
        let mbs = cfg.minibatch_size();
        let coefs = LossCoefs {
            clip_coef: cfg.clip_coef as f32,
            ent_coef: cfg.ent_coef as f32,
            vf_coef: cfg.vf_coef as f32,
        };
        // CleanRL: `frac = 1 - (iteration - 1) / num_iterations`, iteration
        // 1-based, at the start of each iteration.
        let lr = if cfg.anneal_lr {
            let frac = 1.0 - self.iteration as f64 / cfg.num_iterations() as f64;
            (frac * cfg.learning_rate) as f32
        } else {
            cfg.learning_rate as f32
        };
        let max_norm = cfg.max_grad_norm as f32;
        let shards = crate::net::GradShards {
            count: cfg.grad_shards,
            comm: &*self.comm,
        };
        let (key, mut update_key) = self.keys.key.split();
        self.keys.key = key;
        let mut sums = [0.0f64; 6];
        let mut count = 0usize;
        for _ in 0..cfg.update_epochs {
            let (next, perm_key) = update_key.split();
            update_key = next;
            perm_key.permutation(batch, &mut self.perm, &mut self.perm_scratch);
            let mut chunks = self.perm.chunks(mbs).peekable();
            while let Some(idx) = chunks.next() {
                let next_idx = chunks.peek().copied().unwrap_or(&[]);
                let ro = &self.ro;
                let s = self.net.train_step(
                    &mut self.ws,
                    TrainBatch {
                        idx,
                        next_idx,
                        obs: &ro.obs,
                        actions: &ro.actions,
                        logprobs: &ro.logprobs,
                        advantages: &ro.advantages,
                        returns: &ro.returns,
                        values: &ro.values,
                    },
                    coefs,
                    lr,
                    max_norm,
                    shards,
                )?;
                if !(s.pg_loss.is_finite() && s.v_loss.is_finite() && s.grad_norm.is_finite()) {
                    return Err(TrainError::Diverged {
                        iteration: self.iteration + 1,
                        what: "the loss or its gradient",
                    });
                }
                let vals = [
                    s.pg_loss,
                    s.v_loss,
                    s.entropy,
                    s.approx_kl,
                    s.clipfrac,
                    s.grad_norm,
                ];
                for (acc, v) in sums.iter_mut().zip(vals) {
                    *acc += v as f64;
                }
                count += 1;
            }
        }
        self.net.flush()?;
        Ok(sums.map(|x| x / count as f64))
    }
    // endregion

    /// Deterministic evaluation: the mean action on `eval_envs` fresh envs
    /// for up to `eval_steps` control steps (0: the task's episode limit); the mean return (the sum of the
    /// task's rewards of each env's first episode, the terminating step
    /// included, up to the task's episode limit: for cartpole, the steps
    /// survived). `on_frame` sees every step.
    pub fn evaluate(
        &mut self,
        on_frame: &mut dyn FnMut(&dyn BatchEnv, &[bool]),
    ) -> Result<EvalResult, TrainError> {
        evaluate_policy(
            &self.cfg,
            &self.net,
            &self.obs_rms,
            &mut self.ws,
            self.keys.eval_key,
            &self.comm,
            on_frame,
        )
    }

    /// [`Trainer::evaluate`] with other eval sizes (validated like the config).
    pub fn evaluate_with(
        &mut self,
        eval_envs: Option<usize>,
        eval_steps: Option<usize>,
        on_frame: &mut dyn FnMut(&dyn BatchEnv, &[bool]),
    ) -> Result<EvalResult, TrainError> {
        let cfg = PpoConfig {
            eval_envs: eval_envs.unwrap_or(self.cfg.eval_envs),
            eval_steps: eval_steps.unwrap_or(self.cfg.eval_steps),
            ..self.cfg.clone()
        };
        cfg.validate()?;
        cfg.validate_ranks(self.comm.size())?;
        let part = crate::memory::eval_part(
            &cfg,
            cfg.eval_envs,
            self.obs_dim,
            self.act_dim,
            self.env.nq(),
        );
        crate::memory::Estimate { parts: vec![part] }.check()?;
        evaluate_policy(
            &cfg,
            &self.net,
            &self.obs_rms,
            &mut self.ws,
            self.keys.eval_key,
            &self.comm,
            on_frame,
        )
    }
}

/// Result of a deterministic evaluation.
#[derive(Clone, Debug, PartialEq)]
pub struct EvalResult {
    /// mean return over the eval envs.
    pub mean_return: f64,
    /// each env's return.
    pub returns: Vec<f64>,
}

/// One minibatch for [`Net::train_step`]: the rollout's rows `idx` (each
/// network's thread gathers what it needs).
pub struct TrainBatch<'a> {
    /// the rollout rows in the minibatch, in order.
    pub idx: &'a [usize],
    /// the next minibatch's rows, if the next step trains on the same
    /// rollout, unchanged (empty otherwise): the critic's thread, done
    /// first, gathers the actor's rows for that step ahead of it (the same
    /// copies, so the same bits, only sooner); a step whose `idx` differs
    /// from the rows gathered ahead gathers its own.
    pub next_idx: &'a [usize],
    /// rollout observations `[len * obs_dim]`.
    pub obs: &'a [f32],
    /// rollout actions `[len * act_dim]`.
    pub actions: &'a [f32],
    /// rollout log-probabilities `[len]`.
    pub logprobs: &'a [f32],
    /// raw GAE advantages `[len]`.
    pub advantages: &'a [f32],
    /// returns `[len]`.
    pub returns: &'a [f32],
    /// rollout values `[len]`.
    pub values: &'a [f32],
}

/// The policy's input from raw observations `raw` (`[n * obs_dim]`) into
/// `out`: with `norm_obs`, merged into `rms` (when `update`) and normalised;
/// else copied.
fn observe(
    cfg: &PpoConfig,
    rms: &mut RunningMeanStd,
    update: bool,
    raw: &[f32],
    n: usize,
    out: &mut [f32],
) {
    out.copy_from_slice(raw);
    if cfg.norm_obs {
        if update {
            rms.update(raw, n);
        }
        rms.normalize(out, cfg.clip_obs);
    }
}

/// The deterministic evaluation of `net` (observations normalised by the
/// frozen `obs_rms` with `norm_obs`), its envs split over `comm`'s ranks.
pub(crate) fn evaluate_policy(
    cfg: &PpoConfig,
    net: &Net,
    obs_rms: &RunningMeanStd,
    ws: &mut NetWorkspaces,
    eval_key: Key,
    comm: &Arc<dyn Comm>,
    on_frame: &mut dyn FnMut(&dyn BatchEnv, &[bool]),
) -> Result<EvalResult, TrainError> {
    let n = cfg.eval_envs;
    let mut env = make_env(cfg, n, comm)?;
    env.reset(eval_key);
    let ad = env.act_dim();
    let mut mean = vec![0.0f32; n * ad];
    let mut alive = vec![true; n];
    let mut ret = vec![0.0f64; n];
    let mut obs = vec![0.0f32; n * env.obs_dim()];
    let mut terminated = vec![false; n];
    on_frame(&*env, &terminated);
    let steps = match cfg.eval_steps {
        0 => env.max_episode_steps() as usize,
        s => s,
    };
    for _ in 0..steps {
        obs.copy_from_slice(env.obs());
        if cfg.norm_obs {
            obs_rms.normalize(&mut obs, cfg.clip_obs);
        }
        net.policy_mean(ws, &obs, n, &mut mean)?;
        let step = env.step(&mean);
        terminated.copy_from_slice(step.terminated);
        for i in 0..n {
            if alive[i] {
                ret[i] += step.reward[i] as f64;
                if step.terminated[i] || step.truncated[i] {
                    alive[i] = false;
                }
            }
        }
        on_frame(&*env, &terminated);
        if alive.iter().all(|a| !a) {
            break;
        }
    }
    Ok(EvalResult {
        mean_return: ret.iter().sum::<f64>() / n as f64,
        returns: ret,
    })
}

/// Convenience: the whole run (training then evaluation) with a callback per
/// iteration.
pub fn train(
    cfg: PpoConfig,
    on_iteration: &mut dyn FnMut(&IterationRecord, &IterTiming),
) -> Result<(Trainer, EvalResult), TrainError> {
    let mut trainer = Trainer::new(cfg)?;
    while !trainer.finished() {
        let (rec, timing) = trainer.iterate(&mut |_, _| {})?;
        on_iteration(&rec, &timing);
    }
    let eval = trainer.evaluate(&mut |_, _| {})?;
    Ok((trainer, eval))
}
