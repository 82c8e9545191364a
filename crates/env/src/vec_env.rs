//! [`VecEnv`]: the batched env of one task on one physics lane type.
//!
//! # Layout
//! The env keeps only the state of each world (`qpos`, `qvel`,
//! `qacc_warmstart`, `time`, block
//! by block in the physics' lane type) plus per-env bookkeeping. Each chunk of
//! `CHUNK_BLOCKS` blocks owns one scratch [`Block`] (all of `mjData`'s derived
//! quantities) that it loads a block's state into, steps `FRAME_SKIP` times,
//! observes, resets where episodes ended, and stores back. So the memory the
//! hot loop touches is a few bytes per world plus one `Block` per chunk,
//! which stays in cache for any `num_envs` (a full `Data` of 65536 worlds
//! with every derived quantity would be tens of MB).

use crate::episode::{env_key, episode_key, EpisodeState};
use crate::{BatchEnv, EnvError, EnvSnapshot, Key, StepView, Task, TaskParams};
use horde_physics::simd::{self, Kernel};
use horde_physics::{Block, Data, Mask, Model, Real};
use rayon::prelude::*;

/// SIMD blocks per parallel task: a fixed number, independent of the thread
/// count (results do not depend on it anyway: lanes are independent).
pub const CHUNK_BLOCKS: usize = 8;

/// Per-env bookkeeping: the env's key, its current episode, its world's
/// simulation time.
#[derive(Clone, Copy, Debug)]
struct Slot {
    key: Key,
    ep: EpisodeState,
    time: f64,
}

const SLOT0: Slot = Slot {
    key: Key([0, 0]),
    ep: EpisodeState {
        steps: 0,
        ret: 0.0,
        episode: 0,
    },
    time: 0.0,
};

/// Per-chunk scratch space, allocated once.
struct Scratch<R: Real> {
    /// the block a chunk's blocks are stepped in, one after the other
    block: Block<R>,
    /// raw actions of one block, `[act_dim]` lanes
    act: Vec<R>,
    /// observation of one block, `[obs_dim]` lanes
    obs: Vec<R>,
    /// what the task kept from before the step, `[pre_dim]` lanes
    pre: Vec<R>,
    /// reward terms of one block, `[reward_terms]` lanes
    terms: Vec<R>,
    /// a reset state in f64: `[nq]`, `[nv]`
    qpos: Vec<f64>,
    qvel: Vec<f64>,
    /// worlds of this chunk (real envs only) that diverged since `reset`
    diverged: u64,
}

/// `num_envs` envs of task `T` whose physics runs on the lane type `R`
/// (`F32x16` / `F64x8`). Usually built through [`crate::make`] and used as
/// a [`BatchEnv`]; the inherent methods give tests and tools direct access
/// to the worlds.
pub struct VecEnv<T: Task, R: Real> {
    task: T,
    model: Model,
    /// the action space: `actuator_ctrlrange` where `ctrllimited`, else
    /// infinite, `[act_dim]`
    action_low: Vec<f32>,
    action_high: Vec<f32>,
    num_envs: usize,
    /// The index of env 0 in the larger batch the keys are drawn for
    /// ([`EnvConfig::first_env`](crate::EnvConfig::first_env)).
    key_env0: usize,
    /// `qpos` of every block, `[nblocks * nq]` (block-major)
    qpos: Vec<R>,
    /// `qvel` of every block, `[nblocks * nv]`
    qvel: Vec<R>,
    /// `qacc_warmstart` of every block, `[nblocks * nv]`: the constraint
    /// solver's warm start is part of each world's state, as in MuJoCo
    /// (0 after a reset, as `mj_resetData` leaves it)
    warm: Vec<R>,
    /// What [`Task::keep`] kept at the end of each env's last control step
    /// or reset, `[nblocks * max(1, PRE_DIM)]`
    kept: Vec<R>,
    /// Per-env state, `num_envs` rounded up to whole blocks (as every
    /// per-env buffer): the padding envs are simulated and reset like the
    /// others but never reported.
    slots: Vec<Slot>,
    obs: Vec<f32>,
    final_obs: Vec<f32>,
    reward: Vec<f32>,
    reward_terms: Vec<f32>,
    terminated: Vec<bool>,
    truncated: Vec<bool>,
    ep_return: Vec<f32>,
    ep_length: Vec<u32>,
    scratch: Vec<Scratch<R>>,
}

impl<T: Task, R: Real> VecEnv<T, R> {
    /// Compiles the task's model and builds `num_envs` envs of the task
    /// with its default parameters, reset with `Key::from_seed(0)`.
    pub fn new(num_envs: usize) -> Result<Self, EnvError> {
        Self::with_task(T::default(), num_envs)
    }

    /// [`VecEnv::new`] for the task value `task` (its parameters).
    pub fn with_task(task: T, num_envs: usize) -> Result<Self, EnvError> {
        if num_envs == 0 {
            return Err(EnvError::ZeroEnvs(num_envs));
        }
        let model =
            horde_mjcf::load_str(T::MJCF, T::MJCF_FILE).map_err(|source| EnvError::Mjcf {
                task: T::NAME,
                source,
            })?;
        Self::with_task_model(task, model, num_envs)
    }

    /// Builds `num_envs` envs of task `T` (default parameters) on an
    /// already compiled `model` (e.g. a variant of the task's MJCF), reset
    /// with `Key::from_seed(0)`.
    pub fn with_model(model: Model, num_envs: usize) -> Result<Self, EnvError> {
        Self::with_task_model(T::default(), model, num_envs)
    }

    /// [`VecEnv::with_model`] for the task value `task`.
    pub fn with_task_model(task: T, model: Model, num_envs: usize) -> Result<Self, EnvError> {
        if num_envs == 0 {
            return Err(EnvError::ZeroEnvs(num_envs));
        }
        task.check_model(&model)
            .map_err(|msg| EnvError::ModelMismatch { task: T::NAME, msg })?;
        if model.nu != T::ACT_DIM {
            return Err(EnvError::ModelMismatch {
                task: T::NAME,
                msg: format!(
                    "the task has {} actions, the model {} actuators",
                    T::ACT_DIM,
                    model.nu
                ),
            });
        }
        let bound = |j: usize, k: usize, inf: f32| {
            if model.actuator_ctrllimited[j] {
                model.actuator_ctrlrange[j][k] as f32
            } else {
                inf
            }
        };
        let action_low = (0..model.nu)
            .map(|j| bound(j, 0, f32::NEG_INFINITY))
            .collect();
        let action_high = (0..model.nu).map(|j| bound(j, 1, f32::INFINITY)).collect();
        let nblocks = num_envs.div_ceil(R::LANES);
        let padded = nblocks * R::LANES;
        let nchunks = nblocks.div_ceil(CHUNK_BLOCKS);
        // One scratch block per chunk, sharing the model's constants in R.
        let data =
            Data::<R>::new(&model, nchunks * R::LANES).map_err(|source| EnvError::Physics {
                task: T::NAME,
                source,
            })?;
        let scratch = data
            .blocks
            .into_iter()
            .map(|block| Scratch {
                block,
                act: vec![R::default(); T::ACT_DIM],
                obs: vec![R::default(); task.obs_dim()],
                pre: vec![R::default(); T::PRE_DIM],
                terms: vec![R::default(); T::REWARD_TERMS.len()],
                qpos: vec![0.0; model.nq],
                qvel: vec![0.0; model.nv],
                diverged: 0,
            })
            .collect();
        let mut env = VecEnv {
            num_envs,
            key_env0: 0,
            qpos: vec![R::default(); nblocks * model.nq],
            qvel: vec![R::default(); nblocks * model.nv],
            warm: vec![R::default(); nblocks * model.nv],
            kept: vec![R::default(); nblocks * kept_stride::<T>()],
            slots: vec![SLOT0; padded],
            obs: vec![0.0; padded * task.obs_dim()],
            final_obs: vec![0.0; padded * task.obs_dim()],
            reward: vec![0.0; padded],
            // at least one per env, so that every chunk has a (maybe unused) slice
            reward_terms: vec![0.0; padded * T::REWARD_TERMS.len().max(1)],
            terminated: vec![false; padded],
            truncated: vec![false; padded],
            ep_return: vec![0.0; padded],
            ep_length: vec![0; padded],
            scratch,
            task,
            model,
            action_low,
            action_high,
        };
        env.reset(Key::from_seed(0));
        Ok(env)
    }

    /// These envs as envs `first..first + num_envs` of a larger batch (see
    /// [`EnvConfig::first_env`](crate::EnvConfig::first_env)), reset with
    /// `Key::from_seed(0)` as that batch would be.
    pub fn with_first_env(mut self, first: usize) -> Self {
        if first != self.key_env0 {
            self.key_env0 = first;
            self.reset(Key::from_seed(0));
        }
        self
    }

    /// The compiled model.
    pub fn model(&self) -> &Model {
        &self.model
    }

    /// The task (its parameters).
    pub fn task_value(&self) -> &T {
        &self.task
    }

    /// The current episode of env `env` (steps taken, return so far, episode
    /// index since `reset`).
    pub fn episode_state(&self, env: usize) -> EpisodeState {
        self.slots[env].ep
    }

    /// Overrides the step count of env `env`'s current episode (for tests of
    /// the time limit and for tools that resume episodes).
    pub fn set_episode_steps(&mut self, env: usize, steps: u32) {
        self.slots[env].ep.steps = steps;
    }

    /// `qpos` and `qvel` of env `env`, as `f64`.
    pub fn state(&self, env: usize) -> (Vec<f64>, Vec<f64>) {
        let (nq, nv) = (self.model.nq, self.model.nv);
        let (bi, l) = (env / R::LANES, env % R::LANES);
        let qpos = self.qpos[bi * nq..(bi + 1) * nq]
            .iter()
            .map(|v| v.lane(l).into())
            .collect();
        let qvel = self.qvel[bi * nv..(bi + 1) * nv]
            .iter()
            .map(|v| v.lane(l).into())
            .collect();
        (qpos, qvel)
    }

    /// Sets env `env`'s world to (`qpos`, `qvel`) (rounded to the physics
    /// precision) without touching its episode; `obs()` is updated. Values
    /// need not be finite (tests use this to make a world diverge).
    ///
    /// # Panics
    /// If `env >= num_envs` or the slices are not `nq` / `nv` long.
    pub fn set_state(&mut self, env: usize, qpos: &[f64], qvel: &[f64]) {
        assert!(env < self.num_envs, "env {env} out of range");
        let (nq, nv, od) = (self.model.nq, self.model.nv, self.task.obs_dim());
        let (bi, l) = (env / R::LANES, env % R::LANES);
        let sc = &mut self.scratch[0];
        let b = &mut sc.block;
        b.qpos.copy_from_slice(&self.qpos[bi * nq..(bi + 1) * nq]);
        b.qvel.copy_from_slice(&self.qvel[bi * nv..(bi + 1) * nv]);
        b.qacc_warmstart
            .copy_from_slice(&self.warm[bi * nv..(bi + 1) * nv]);
        b.set_world(l, qpos, qvel);
        self.qpos[bi * nq..(bi + 1) * nq].copy_from_slice(&b.qpos);
        self.qvel[bi * nv..(bi + 1) * nv].copy_from_slice(&b.qvel);
        self.warm[bi * nv..(bi + 1) * nv].copy_from_slice(&b.qacc_warmstart);
        if T::FORWARD_AT_RESET {
            horde_physics::forward(&self.model, b);
        }
        self.task.keep(b, &mut sc.pre);
        let kd = kept_stride::<T>();
        for (k, p) in sc.pre.iter().enumerate() {
            self.kept[bi * kd + k].set_lane(l, p.lane(l));
        }
        self.task.observe(b, &mut sc.obs);
        for k in 0..od {
            self.obs[env * od + k] = to_f32(sc.obs[k].lane(l));
        }
    }

    /// [`Task::keep`] of every block's current state, as after a reset
    /// (for snapshots that do not hold it).
    fn recompute_kept(&mut self) {
        let (nq, nv) = (self.model.nq, self.model.nv);
        let kd = kept_stride::<T>();
        let sc = &mut self.scratch[0];
        let b = &mut sc.block;
        for bi in 0..self.slots.len() / R::LANES {
            b.qpos.copy_from_slice(&self.qpos[bi * nq..(bi + 1) * nq]);
            b.qvel.copy_from_slice(&self.qvel[bi * nv..(bi + 1) * nv]);
            b.qacc_warmstart
                .copy_from_slice(&self.warm[bi * nv..(bi + 1) * nv]);
            if T::FORWARD_AT_RESET {
                horde_physics::forward(&self.model, b);
            }
            self.task
                .keep(b, &mut self.kept[bi * kd..bi * kd + T::PRE_DIM]);
        }
    }

    /// Steps every chunk (see [`BatchEnv::try_step_with_reset_key`]).
    fn step_chunks(
        &mut self,
        actions: &[f32],
        reset_key: Option<Key>,
    ) -> Result<StepView<'_>, EnvError> {
        let expected = self.num_envs * T::ACT_DIM;
        if actions.len() != expected {
            return Err(EnvError::ActionLen {
                expected,
                got: actions.len(),
            });
        }
        self.for_chunks(actions, reset_key, |chunk| simd::dispatch(StepChunk(chunk)));
        Ok(self.view())
    }

    /// Views of the step buffers (see [`BatchEnv::last_step`]).
    fn view(&self) -> StepView<'_> {
        let (n, od) = (self.num_envs, self.task.obs_dim());
        StepView {
            obs: &self.obs[..n * od],
            reward: &self.reward[..n],
            reward_terms: &self.reward_terms[..n * T::REWARD_TERMS.len()],
            terminated: &self.terminated[..n],
            truncated: &self.truncated[..n],
            final_obs: &self.final_obs[..n * od],
            episode_return: &self.ep_return[..n],
            episode_length: &self.ep_length[..n],
        }
    }

    /// Runs `f` on every chunk, in parallel in the caller's rayon pool (a
    /// single chunk runs on the calling thread: rayon only enters the pool to
    /// split work).
    fn for_chunks<F>(&mut self, actions: &[f32], reset_key: Option<Key>, f: F)
    where
        F: Fn(Chunk<'_, T, R>) + Sync + Send,
    {
        let per = CHUNK_BLOCKS * R::LANES;
        let od = self.task.obs_dim();
        let (nq, nv) = (self.model.nq, self.model.nv);
        let model = &self.model;
        let task = &self.task;
        let nterms = T::REWARD_TERMS.len();
        let num_envs = self.num_envs;
        let key_env0 = self.key_env0;
        let kd = kept_stride::<T>();
        (
            self.qpos
                .par_chunks_mut(CHUNK_BLOCKS * nq)
                .zip(self.kept.par_chunks_mut(CHUNK_BLOCKS * kd)),
            self.qvel
                .par_chunks_mut(CHUNK_BLOCKS * nv)
                .zip(self.warm.par_chunks_mut(CHUNK_BLOCKS * nv)),
            self.slots.par_chunks_mut(per),
            self.obs.par_chunks_mut(per * od),
            self.final_obs.par_chunks_mut(per * od),
            self.reward.par_chunks_mut(per),
            self.reward_terms.par_chunks_mut(per * nterms.max(1)),
            self.terminated.par_chunks_mut(per),
            self.truncated.par_chunks_mut(per),
            self.ep_return.par_chunks_mut(per),
            self.ep_length.par_chunks_mut(per),
            self.scratch.par_iter_mut(),
        )
            .into_par_iter()
            .enumerate()
            // every chunk its own task, as in `horde_physics::step_batch`: a
            // thread that runs out of work steals single chunks, instead of
            // waiting while another works through a run of them that
            // rayon's splitting left in one task
            .with_max_len(1)
            .for_each(|(c, t)| {
                f(Chunk {
                    model,
                    task,
                    first_env: c * per,
                    key_env0,
                    num_envs,
                    actions,
                    reset_key,
                    qpos: t.0 .0,
                    kept: t.0 .1,
                    qvel: t.1 .0,
                    warm: t.1 .1,
                    slots: t.2,
                    obs: t.3,
                    final_obs: t.4,
                    reward: t.5,
                    reward_terms: t.6,
                    terminated: t.7,
                    truncated: t.8,
                    ep_return: t.9,
                    ep_length: t.10,
                    scratch: t.11,
                })
            });
    }
}

/// The slices of one chunk of (up to) `CHUNK_BLOCKS` blocks.
struct Chunk<'a, T: Task, R: Real> {
    model: &'a Model,
    task: &'a T,
    first_env: usize,
    /// the key index of the batch's env 0 (an env's keys use `key_env0 + e`)
    key_env0: usize,
    num_envs: usize,
    actions: &'a [f32],
    /// where given, an env `e` that ends this step restarts from `fold_in(e)`
    reset_key: Option<Key>,
    qpos: &'a mut [R],
    qvel: &'a mut [R],
    warm: &'a mut [R],
    /// `[blocks * max(1, PRE_DIM)]`: what `Task::keep` kept
    kept: &'a mut [R],
    slots: &'a mut [Slot],
    obs: &'a mut [f32],
    final_obs: &'a mut [f32],
    reward: &'a mut [f32],
    /// `[envs * reward_terms]` (unused without terms)
    reward_terms: &'a mut [f32],
    terminated: &'a mut [bool],
    truncated: &'a mut [bool],
    ep_return: &'a mut [f32],
    ep_length: &'a mut [u32],
    scratch: &'a mut Scratch<R>,
}

impl<T: Task, R: Real> Chunk<'_, T, R> {
    /// Number of blocks in this chunk.
    #[inline(always)]
    fn nblocks(&self) -> usize {
        self.slots.len() / R::LANES
    }
}

/// Entries per block of `VecEnv::kept` (at least 1, so that every chunk
/// has a slice).
#[inline(always)]
fn kept_stride<T: Task>() -> usize {
    T::PRE_DIM.max(1)
}

/// Loads block `bi` of a chunk's state into the scratch block `b` (diverged
/// flags cleared: a diverged world is always reset before the state is
/// stored).
#[inline(always)]
fn load<R: Real>(b: &mut Block<R>, qpos: &[R], qvel: &[R], warm: &[R], slots: &[Slot], bi: usize) {
    let (nq, nv) = (b.qpos.len(), b.qvel.len());
    b.qacc_warmstart
        .copy_from_slice(&warm[bi * nv..(bi + 1) * nv]);
    b.qpos.copy_from_slice(&qpos[bi * nq..(bi + 1) * nq]);
    b.qvel.copy_from_slice(&qvel[bi * nv..(bi + 1) * nv]);
    for (l, t) in b.time.iter_mut().enumerate() {
        *t = slots[bi * R::LANES + l].time;
    }
    b.diverged.fill(false);
}

/// Stores the scratch block `b` as block `bi` of a chunk's state.
#[inline(always)]
fn store<R: Real>(
    b: &Block<R>,
    qpos: &mut [R],
    qvel: &mut [R],
    warm: &mut [R],
    slots: &mut [Slot],
    bi: usize,
) {
    let (nq, nv) = (b.qpos.len(), b.qvel.len());
    warm[bi * nv..(bi + 1) * nv].copy_from_slice(&b.qacc_warmstart);
    qpos[bi * nq..(bi + 1) * nq].copy_from_slice(&b.qpos);
    qvel[bi * nv..(bi + 1) * nv].copy_from_slice(&b.qvel);
    for (l, &t) in b.time.iter().enumerate() {
        slots[bi * R::LANES + l].time = t;
    }
}

#[inline(always)]
fn to_f32<S: Into<f64>>(x: S) -> f32 {
    let x: f64 = x.into();
    x as f32
}

#[inline(always)]
fn to_f64<S: Into<f64>>(x: S) -> f64 {
    x.into()
}

/// Steps one chunk: actions into ctrl, `FRAME_SKIP` physics steps, obs,
/// reward, termination, episode bookkeeping and autoreset.
struct StepChunk<'a, T: Task, R: Real>(Chunk<'a, T, R>);

impl<T: Task, R: Real> Kernel for StepChunk<'_, T, R> {
    type Output = ();

    #[inline(always)]
    fn run(self) {
        let c = self.0;
        let lanes = R::LANES;
        let kd = kept_stride::<T>();
        let (ad, od, nt) = (T::ACT_DIM, c.task.obs_dim(), T::REWARD_TERMS.len());
        let task = c.task;
        let nblocks = c.nblocks();
        let sc = c.scratch;
        let b = &mut sc.block;
        for bi in 0..nblocks {
            let li0 = bi * lanes;
            let e0 = c.first_env + li0;
            load(b, c.qpos, c.qvel, c.warm, c.slots, bi);
            for (j, a) in sc.act.iter_mut().enumerate() {
                *a = R::from_f64_lanes(|l| {
                    let e = e0 + l;
                    if e < c.num_envs {
                        c.actions[e * ad + j] as f64
                    } else {
                        0.0
                    }
                });
            }
            // region: env-step
            task.apply_action(&sc.act, &mut b.ctrl);
            let kept = &mut c.kept[bi * kd..bi * kd + T::PRE_DIM];
            sc.pre.copy_from_slice(kept);
            for _ in 0..T::FRAME_SKIP {
                horde_physics::step(c.model, b);
            }
            if T::NEEDS_FORWARD {
                horde_physics::forward(c.model, b);
            }
            if T::NEEDS_CFRC_EXT {
                horde_physics::rne_post_constraint(b);
            }
            task.observe(b, &mut sc.obs);
            let term = task.terminated(&sc.pre, b, &sc.obs);
            let rew = task.reward(&sc.pre, b, &sc.act, term, &mut sc.terms);
            task.keep(b, kept);
            let bad = nonfinite_mask(b, &sc.obs);

            let mut reset_mask = 0u64;
            for l in 0..lanes {
                let li = li0 + l;
                for k in 0..od {
                    c.final_obs[li * od + k] = to_f32(sc.obs[k].lane(l));
                }
                let diverged = (bad >> l) & 1 == 1;
                let mut r = to_f32(rew.lane(l));
                for k in 0..nt {
                    let x = to_f32(sc.terms[k].lane(l));
                    c.reward_terms[li * nt + k] = if x.is_finite() { x } else { 0.0 };
                }
                if diverged {
                    if e0 + l < c.num_envs {
                        sc.diverged += 1;
                    }
                    if !r.is_finite() {
                        r = 0.0;
                    }
                }
                let t = diverged || to_f64(term.lane(l)) > 0.0;
                let slot = &mut c.slots[li];
                let rec = slot.ep.advance(r, t, T::MAX_EPISODE_STEPS);
                c.reward[li] = r;
                c.terminated[li] = rec.end.terminated;
                c.truncated[li] = rec.end.truncated;
                c.ep_return[li] = rec.episode_return;
                c.ep_length[li] = rec.episode_length;
                if rec.end.done() {
                    let key = match c.reset_key {
                        Some(k) => k.fold_in((c.key_env0 + c.first_env + li) as u64),
                        None => episode_key(slot.key, slot.ep.episode),
                    };
                    task.reset(c.model, key, &mut sc.qpos, &mut sc.qvel);
                    b.set_world(l, &sc.qpos, &sc.qvel);
                    reset_mask |= 1 << l;
                }
            }
            // endregion
            let range = li0 * od..(li0 + lanes) * od;
            c.obs[range.clone()].copy_from_slice(&c.final_obs[range]);
            if reset_mask != 0 {
                if T::FORWARD_AT_RESET {
                    horde_physics::forward(c.model, b);
                }
                task.observe(b, &mut sc.obs);
                task.keep(b, &mut sc.pre);
                for l in 0..lanes {
                    if (reset_mask >> l) & 1 == 1 {
                        let li = li0 + l;
                        for (k, p) in sc.pre.iter().enumerate() {
                            c.kept[bi * kd + k].set_lane(l, p.lane(l));
                        }
                        for k in 0..od {
                            c.obs[li * od + k] = to_f32(sc.obs[k].lane(l));
                        }
                        if (bad >> l) & 1 == 1 {
                            // The real next state is not finite: report the
                            // new episode's first obs instead.
                            c.final_obs[li * od..(li + 1) * od]
                                .copy_from_slice(&c.obs[li * od..(li + 1) * od]);
                        }
                    }
                }
            }
            store(b, c.qpos, c.qvel, c.warm, c.slots, bi);
        }
    }
}

/// Which envs a reset restarts, and from which keys.
#[derive(Clone, Copy)]
enum ResetKeys<'a> {
    /// every env: env `e`'s key is `root.fold_in(key_env0 + e)`
    All(Key),
    /// the envs `e` with `keys[e]` set, each with that key as its own; the
    /// others keep everything (world, warm start, episode, key, obs, the
    /// last step's results)
    Some(&'a [Option<Key>]),
}

/// Resets the envs of one chunk that `keys` names: keys, episodes, worlds, obs.
struct ResetChunk<'a, T: Task, R: Real> {
    chunk: Chunk<'a, T, R>,
    keys: ResetKeys<'a>,
}

impl<T: Task, R: Real> Kernel for ResetChunk<'_, T, R> {
    type Output = ();

    #[inline(always)]
    fn run(self) {
        let c = self.chunk;
        let lanes = R::LANES;
        let kd = kept_stride::<T>();
        let (od, nt) = (c.task.obs_dim(), T::REWARD_TERMS.len());
        let task = c.task;
        let nblocks = c.nblocks();
        let sc = c.scratch;
        let b = &mut sc.block;
        let key_of = |li: usize| match self.keys {
            ResetKeys::All(root) => Some(env_key(root, c.key_env0 + c.first_env + li)),
            ResetKeys::Some(keys) => keys.get(c.first_env + li).copied().flatten(),
        };
        if let ResetKeys::All(_) = self.keys {
            sc.diverged = 0;
        }
        for bi in 0..nblocks {
            let li0 = bi * lanes;
            let on = (0..lanes).fold(0u64, |m, l| m | ((key_of(li0 + l).is_some() as u64) << l));
            if on == 0 {
                continue;
            }
            let all = on == (u64::MAX >> (64 - lanes));
            if !all {
                // the lanes that stay: their state as stored
                load(b, c.qpos, c.qvel, c.warm, c.slots, bi);
            }
            for l in 0..lanes {
                let li = li0 + l;
                let Some(key) = key_of(li) else { continue };
                let slot = &mut c.slots[li];
                slot.key = key;
                slot.ep = EpisodeState::default();
                task.reset(
                    c.model,
                    episode_key(slot.key, 0),
                    &mut sc.qpos,
                    &mut sc.qvel,
                );
                b.set_world(l, &sc.qpos, &sc.qvel);
                c.reward[li] = 0.0;
                c.reward_terms[li * nt..(li + 1) * nt].fill(0.0);
                c.terminated[li] = false;
                c.truncated[li] = false;
                c.ep_return[li] = 0.0;
                c.ep_length[li] = 0;
            }
            if T::FORWARD_AT_RESET {
                horde_physics::forward(c.model, b);
            }
            task.observe(b, &mut sc.obs);
            let kept = &mut c.kept[bi * kd..bi * kd + T::PRE_DIM];
            if all {
                task.keep(b, kept);
            } else {
                sc.pre.copy_from_slice(kept);
                task.keep(b, kept);
                let m = <R::Mask as Mask>::from_bits(on);
                for (k, &old) in kept.iter_mut().zip(&sc.pre) {
                    *k = R::blend(m, *k, old);
                }
            }
            for l in (0..lanes).filter(|l| (on >> l) & 1 == 1) {
                let li = li0 + l;
                for k in 0..od {
                    c.obs[li * od + k] = to_f32(sc.obs[k].lane(l));
                }
                let range = li * od..(li + 1) * od;
                c.final_obs[range.clone()].copy_from_slice(&c.obs[range]);
            }
            store(b, c.qpos, c.qvel, c.warm, c.slots, bi);
        }
    }
}

/// Bit `l` set where world `l` of the block diverged: the engine flagged it,
/// or an entry of its `qpos`, `qvel` or observation is "bad" (NaN or beyond
/// 1e10 in magnitude, MuJoCo's `mju_isBad`).
#[inline(always)]
fn nonfinite_mask<R: Real>(b: &Block<R>, obs: &[R]) -> u64 {
    let mut bad = <R::Mask as Mask>::NONE;
    for v in b.qpos.iter().chain(b.qvel.iter()).chain(obs.iter()) {
        bad |= v.bad();
    }
    b.diverged_mask() | bad.bits()
}

impl<T: Task, R: Real> BatchEnv for VecEnv<T, R> {
    fn task(&self) -> &str {
        T::NAME
    }

    fn num_envs(&self) -> usize {
        self.num_envs
    }

    fn obs_dim(&self) -> usize {
        self.task.obs_dim()
    }

    fn act_dim(&self) -> usize {
        T::ACT_DIM
    }

    fn max_episode_steps(&self) -> u32 {
        T::MAX_EPISODE_STEPS
    }

    fn reward_terms(&self) -> &'static [&'static str] {
        T::REWARD_TERMS
    }

    fn task_params(&self) -> TaskParams {
        self.task.params()
    }

    fn action_low(&self) -> &[f32] {
        &self.action_low
    }

    fn action_high(&self) -> &[f32] {
        &self.action_high
    }

    fn reset(&mut self, key: Key) {
        self.for_chunks(&[], None, |chunk| {
            simd::dispatch(ResetChunk {
                chunk,
                keys: ResetKeys::All(key),
            })
        });
    }

    fn reset_envs(&mut self, keys: &[Option<Key>]) -> Result<(), EnvError> {
        if keys.len() != self.num_envs {
            return Err(EnvError::ResetLen {
                expected: self.num_envs,
                got: keys.len(),
            });
        }
        self.for_chunks(&[], None, |chunk| {
            simd::dispatch(ResetChunk {
                chunk,
                keys: ResetKeys::Some(keys),
            })
        });
        Ok(())
    }

    fn obs(&self) -> &[f32] {
        &self.obs[..self.num_envs * self.task.obs_dim()]
    }

    fn last_step(&self) -> StepView<'_> {
        self.view()
    }

    fn try_step(&mut self, actions: &[f32]) -> Result<StepView<'_>, EnvError> {
        self.step_chunks(actions, None)
    }

    fn try_step_with_reset_key(
        &mut self,
        actions: &[f32],
        reset_key: Key,
    ) -> Result<StepView<'_>, EnvError> {
        self.step_chunks(actions, Some(reset_key))
    }

    fn qpos_f32(&self, out: &mut Vec<f32>) {
        out.clear();
        let nq = self.model.nq;
        for e in 0..self.num_envs {
            let bi = e / R::LANES;
            let qpos = &self.qpos[bi * nq..(bi + 1) * nq];
            out.extend(qpos.iter().map(|v| to_f32(v.lane(e % R::LANES))));
        }
    }

    fn model(&self) -> &Model {
        &self.model
    }

    fn nq(&self) -> usize {
        self.model.nq
    }

    fn nv(&self) -> usize {
        self.model.nv
    }

    fn world_state(&self, env: usize) -> Result<(Vec<f64>, Vec<f64>), EnvError> {
        if env >= self.num_envs {
            return Err(EnvError::BadState(format!(
                "env {env} out of range (num_envs = {})",
                self.num_envs
            )));
        }
        Ok(self.state(env))
    }

    fn set_world_state(&mut self, env: usize, qpos: &[f64], qvel: &[f64]) -> Result<(), EnvError> {
        let (nq, nv) = (self.model.nq, self.model.nv);
        if env >= self.num_envs {
            return Err(EnvError::BadState(format!(
                "env {env} out of range (num_envs = {})",
                self.num_envs
            )));
        }
        if qpos.len() != nq || qvel.len() != nv {
            return Err(EnvError::BadState(format!(
                "a state of task {} has {nq} qpos and {nv} qvel values, got {} and {}",
                T::NAME,
                qpos.len(),
                qvel.len()
            )));
        }
        self.set_state(env, qpos, qvel);
        Ok(())
    }

    fn diverged_count(&self) -> u64 {
        self.scratch.iter().map(|s| s.diverged).sum()
    }

    fn control_dt(&self) -> f64 {
        self.model.opt.timestep * T::FRAME_SKIP as f64
    }

    fn solve_threshold(&self) -> Option<f64> {
        T::SOLVE_RETURN
    }

    fn snapshot(&self) -> EnvSnapshot {
        let lanes = |v: &[R]| -> Vec<f64> {
            v.iter()
                .flat_map(|x| (0..R::LANES).map(move |l| to_f64(x.lane(l))))
                .collect()
        };
        EnvSnapshot {
            task: T::NAME.to_string(),
            num_envs: self.num_envs,
            precision: precision_name::<R>().to_string(),
            qpos: lanes(&self.qpos),
            qvel: lanes(&self.qvel),
            qacc_warmstart: lanes(&self.warm),
            kept: if T::PRE_DIM == 0 {
                Vec::new()
            } else {
                lanes(&self.kept)
            },
            time: self.slots.iter().map(|s| s.time).collect(),
            keys: self.slots.iter().map(|s| s.key.0).collect(),
            steps: self.slots.iter().map(|s| s.ep.steps).collect(),
            ret: self.slots.iter().map(|s| s.ep.ret).collect(),
            episode: self.slots.iter().map(|s| s.ep.episode).collect(),
            obs: self.obs.clone(),
            diverged: self.diverged_count(),
        }
    }

    fn restore(&mut self, s: &EnvSnapshot) -> Result<(), EnvError> {
        let padded = self.slots.len();
        let mismatch = |what: &str, want: String, got: String| {
            Err(EnvError::Snapshot(format!(
                "{what}: this env has {want}, the snapshot {got}"
            )))
        };
        if s.task != T::NAME {
            return mismatch("task", T::NAME.into(), s.task.clone());
        }
        if s.num_envs != self.num_envs {
            return mismatch(
                "num_envs",
                self.num_envs.to_string(),
                s.num_envs.to_string(),
            );
        }
        if s.precision != precision_name::<R>() {
            return mismatch(
                "precision",
                precision_name::<R>().into(),
                s.precision.clone(),
            );
        }
        let sizes = [
            ("qpos", s.qpos.len(), self.qpos.len() * R::LANES),
            ("qvel", s.qvel.len(), self.qvel.len() * R::LANES),
            ("time", s.time.len(), padded),
            ("keys", s.keys.len(), padded),
            ("steps", s.steps.len(), padded),
            ("ret", s.ret.len(), padded),
            ("episode", s.episode.len(), padded),
            ("obs", s.obs.len(), self.obs.len()),
        ];
        let kept = s.kept.len();
        if kept != 0 && kept != self.kept.len() * R::LANES {
            return mismatch(
                "kept",
                format!("{} values", self.kept.len() * R::LANES),
                format!("{kept}"),
            );
        }
        let warm = s.qacc_warmstart.len();
        if warm != 0 && warm != self.warm.len() * R::LANES {
            return mismatch(
                "qacc_warmstart",
                format!("{} values", self.warm.len() * R::LANES),
                format!("{warm}"),
            );
        }
        for (what, got, want) in sizes {
            if got != want {
                return mismatch(what, format!("{want} values"), format!("{got}"));
            }
        }
        let from_lanes = |dst: &mut [R], src: &[f64]| {
            for (k, x) in dst.iter_mut().enumerate() {
                *x = R::from_f64_lanes(|l| src[k * R::LANES + l]);
            }
        };
        from_lanes(&mut self.qpos, &s.qpos);
        from_lanes(&mut self.qvel, &s.qvel);
        if s.qacc_warmstart.is_empty() {
            self.warm.fill(R::default());
        } else {
            from_lanes(&mut self.warm, &s.qacc_warmstart);
        }
        for (i, slot) in self.slots.iter_mut().enumerate() {
            slot.time = s.time[i];
            slot.key = Key(s.keys[i]);
            slot.ep.steps = s.steps[i];
            slot.ep.ret = s.ret[i];
            slot.ep.episode = s.episode[i];
        }
        if kept != 0 {
            from_lanes(&mut self.kept, &s.kept);
        } else if T::PRE_DIM > 0 {
            self.recompute_kept();
        }
        self.obs.copy_from_slice(&s.obs);
        for (k, sc) in self.scratch.iter_mut().enumerate() {
            sc.diverged = if k == 0 { s.diverged } else { 0 };
        }
        Ok(())
    }
}

/// The name of the physics precision of lane type `R`.
fn precision_name<R: Real>() -> &'static str {
    if std::mem::size_of::<R::Scalar>() == 4 {
        "f32"
    } else {
        "f64"
    }
}
