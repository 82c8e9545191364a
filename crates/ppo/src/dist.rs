//! Data-parallel training over K processes ("ranks", as MPI calls them), bit
//! for bit the run one process makes.
//!
//! How a run is split, and why the bits do not change:
//! - **Envs.** The `num_envs` envs are cut into K contiguous blocks
//!   ([`block`]); rank `r` steps only its block ([`DistEnv`]). An env's
//!   random keys come from its index in the whole batch
//!   ([`horde_env::EnvConfig::first_env`]) and SIMD lanes are independent, so
//!   each env is bitwise the env a single process steps. After every step
//!   the blocks' results (observations, rewards, episode ends, final
//!   observations) are gathered to every rank in rank order, so every rank
//!   holds the whole batch's step exactly as one process would.
//! - **Everything cheap is replicated.** Policy inference, observation and
//!   reward normalisation, GAE and the minibatch shuffles run on every rank
//!   over the whole batch with the same keys: the same bits everywhere, no
//!   reduction whose order could differ.
//! - **Gradients.** Each minibatch's gradient is the sum of `grad_shards`
//!   shard gradients (contiguous row ranges of the minibatch), added in
//!   shard order ([`crate::net::GradShards`]). Rank `r` computes the shards
//!   `s` with `s % K == r`; the shard gradients are gathered to every rank
//!   and every rank adds them in shard order and takes the same Adam step.
//!   A sum in a fixed order, unlike `MPI_Allreduce`'s, so a run with K ranks
//!   equals one process with the same `grad_shards` bit for bit, for every K.
//!   With `grad_shards = 1` (the default) rank 0 computes the gradient and
//!   the others receive it.
//!
//! Transport is a [`Comm`]: [`SingleProcess`], [`ThreadComm`] (ranks as
//! threads of one process, for tests) or, with the `mpi` feature, MPI.

use horde_env::{BatchEnv, EnvError, EnvSnapshot, StepView, TaskParams};
use horde_rng::Key;
use std::ops::Range;
use std::sync::{Arc, Barrier, Mutex};
use std::time::Instant;

/// A failure of the transport between ranks.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct CommError(pub String);

/// The collective operations a data-parallel run needs. Every rank must make
/// the same calls in the same order.
pub trait Comm: Send + Sync {
    /// This process's rank, `0..size()`.
    fn rank(&self) -> usize;
    /// The number of ranks.
    fn size(&self) -> usize;
    /// Collective: every rank's `local` bytes, concatenated in rank order,
    /// into `out` on every rank. `counts[r]` is rank `r`'s length (the same
    /// slice on every rank; `counts[rank()] == local.len()`) and `out` is
    /// `counts`' sum long.
    fn allgather(&self, local: &[u8], counts: &[usize], out: &mut [u8]) -> Result<(), CommError>;
    /// Seconds spent inside [`Comm::allgather`] so far (waiting included).
    fn seconds(&self) -> f64;
}

/// One process: rank 0 of 1.
#[derive(Clone, Copy, Debug, Default)]
pub struct SingleProcess;

impl Comm for SingleProcess {
    fn rank(&self) -> usize {
        0
    }
    fn size(&self) -> usize {
        1
    }
    fn allgather(&self, local: &[u8], counts: &[usize], out: &mut [u8]) -> Result<(), CommError> {
        check_counts(self, local, counts, out)?;
        out.copy_from_slice(local);
        Ok(())
    }
    fn seconds(&self) -> f64 {
        0.0
    }
}

/// The single-process transport, shared.
pub fn single() -> Arc<dyn Comm> {
    Arc::new(SingleProcess)
}

/// Checks the arguments of [`Comm::allgather`] (for implementations).
pub fn check_counts(
    comm: &dyn Comm,
    local: &[u8],
    counts: &[usize],
    out: &[u8],
) -> Result<(), CommError> {
    if counts.len() != comm.size() {
        return Err(CommError(format!(
            "allgather: {} counts for {} ranks",
            counts.len(),
            comm.size()
        )));
    }
    if counts[comm.rank()] != local.len() {
        return Err(CommError(format!(
            "allgather: rank {} sends {} bytes, its count says {}",
            comm.rank(),
            local.len(),
            counts[comm.rank()]
        )));
    }
    let total: usize = counts.iter().sum();
    if out.len() != total {
        return Err(CommError(format!(
            "allgather: the output holds {} bytes, the counts sum to {total}",
            out.len()
        )));
    }
    Ok(())
}

struct ThreadShared {
    barrier: Barrier,
    slots: Mutex<Vec<Vec<u8>>>,
}

/// K ranks as threads of one process (each rank's trainer on its own
/// thread): the same collectives as MPI, for tests without MPI. Each rank
/// must run in a rayon pool of its own (`ThreadPool::install`), as each MPI
/// process has one: a rank waiting for the others inside a rayon job must
/// not hold a worker that another rank's job needs.
pub struct ThreadComm {
    rank: usize,
    shared: Arc<ThreadShared>,
    seconds: Mutex<f64>,
}

impl ThreadComm {
    /// The `size` ranks of one group, rank order.
    pub fn group(size: usize) -> Vec<ThreadComm> {
        let shared = Arc::new(ThreadShared {
            barrier: Barrier::new(size),
            slots: Mutex::new(vec![Vec::new(); size]),
        });
        (0..size)
            .map(|rank| ThreadComm {
                rank,
                shared: Arc::clone(&shared),
                seconds: Mutex::new(0.0),
            })
            .collect()
    }
}

impl Comm for ThreadComm {
    fn rank(&self) -> usize {
        self.rank
    }
    fn size(&self) -> usize {
        self.shared.slots.lock().map(|s| s.len()).unwrap_or(0)
    }
    fn allgather(&self, local: &[u8], counts: &[usize], out: &mut [u8]) -> Result<(), CommError> {
        let t = Instant::now();
        check_counts(self, local, counts, out)?;
        let poisoned = |_| CommError("a rank thread panicked".into());
        {
            let mut slots = self.shared.slots.lock().map_err(poisoned)?;
            slots[self.rank].clear();
            slots[self.rank].extend_from_slice(local);
        }
        self.shared.barrier.wait();
        {
            let slots = self.shared.slots.lock().map_err(poisoned)?;
            let mut at = 0;
            for (r, s) in slots.iter().enumerate() {
                if s.len() != counts[r] {
                    return Err(CommError(format!(
                        "allgather: rank {r} sent {} bytes, rank {} expected {}",
                        s.len(),
                        self.rank,
                        counts[r]
                    )));
                }
                out[at..at + s.len()].copy_from_slice(s);
                at += s.len();
            }
        }
        self.shared.barrier.wait();
        if let Ok(mut s) = self.seconds.lock() {
            *s += t.elapsed().as_secs_f64();
        }
        Ok(())
    }
    fn seconds(&self) -> f64 {
        self.seconds.lock().map(|s| *s).unwrap_or(0.0)
    }
}

/// Rank `rank`'s block of `n` items split over `size` ranks: contiguous, in
/// rank order, the first `n % size` blocks one longer.
pub fn block(n: usize, size: usize, rank: usize) -> Range<usize> {
    let (base, extra) = (n / size, n % size);
    let lo = rank * base + rank.min(extra);
    lo..lo + base + usize::from(rank < extra)
}

/// Collective: every rank's `local` bytes (any lengths), in rank order.
pub fn gather_all(comm: &dyn Comm, local: &[u8]) -> Result<Vec<Vec<u8>>, CommError> {
    let k = comm.size();
    let mut lens = vec![0u8; 8 * k];
    comm.allgather(&(local.len() as u64).to_le_bytes(), &vec![8; k], &mut lens)?;
    let counts: Vec<usize> = lens
        .chunks(8)
        .map(|c| u64::from_le_bytes(c.try_into().expect("8 bytes")) as usize)
        .collect();
    let mut all = vec![0u8; counts.iter().sum()];
    comm.allgather(local, &counts, &mut all)?;
    let mut out = Vec::with_capacity(k);
    let mut at = 0;
    for c in counts {
        out.push(all[at..at + c].to_vec());
        at += c;
    }
    Ok(out)
}

/// Collective: whether `flag` holds on any rank.
pub fn any(comm: &dyn Comm, flag: bool) -> Result<bool, CommError> {
    if comm.size() == 1 {
        return Ok(flag);
    }
    let mut all = vec![0u8; comm.size()];
    comm.allgather(&[u8::from(flag)], &vec![1; comm.size()], &mut all)?;
    Ok(all.iter().any(|&b| b != 0))
}

/// Collective: checks that every rank describes its run (`what`: its build
/// and config, say) by the same `text`; an error naming the ranks that
/// differ from rank 0, and how, otherwise.
pub fn check_same(comm: &dyn Comm, what: &str, text: &str) -> Result<(), CommError> {
    if comm.size() == 1 {
        return Ok(());
    }
    let all = gather_all(comm, text.as_bytes())?;
    let differ: Vec<String> = (1..all.len())
        .filter(|&r| all[r] != all[0])
        .map(|r| {
            format!(
                "rank {r}: {} (rank 0: {})",
                String::from_utf8_lossy(&all[r]),
                String::from_utf8_lossy(&all[0])
            )
        })
        .collect();
    if differ.is_empty() {
        Ok(())
    } else {
        Err(CommError(format!(
            "the ranks do not run the same {what}: {}",
            differ.join("; ")
        )))
    }
}

/// Builds the envs `0..num_envs` of a run split over `comm`'s ranks: this
/// rank's block behind a [`DistEnv`], or, for one rank, the plain env.
pub fn make_env(
    task: &str,
    params: &TaskParams,
    precision: horde_env::Precision,
    num_envs: usize,
    comm: &Arc<dyn Comm>,
) -> Result<Box<dyn BatchEnv>, EnvError> {
    let k = comm.size();
    if k == 1 {
        return horde_env::make_with_params(
            task,
            params,
            &horde_env::EnvConfig {
                num_envs,
                precision,
                first_env: 0,
            },
        );
    }
    if num_envs < k {
        return Err(EnvError::BadState(format!(
            "{num_envs} envs cannot be split over {k} ranks: every rank needs at least one env"
        )));
    }
    let mine = block(num_envs, k, comm.rank());
    let local = horde_env::make_with_params(
        task,
        params,
        &horde_env::EnvConfig {
            num_envs: mine.len(),
            precision,
            first_env: mine.start,
        },
    )?;
    Ok(Box::new(DistEnv::new(local, num_envs, Arc::clone(comm))?))
}

/// `num_envs` envs split over the ranks of a [`Comm`]: this rank steps its
/// [`block`], and every step's results are gathered to every rank, so that
/// each rank sees the whole batch (see the module docs). Every call that
/// changes the envs (`reset`, `try_step*`, `restore`) and [`BatchEnv::qpos_f32`]
/// is collective. [`BatchEnv::snapshot`] and `restore` are this rank's
/// block's; [`BatchEnv::world_state`] and `set_world_state` reach only this
/// rank's envs.
pub struct DistEnv {
    local: Box<dyn BatchEnv>,
    comm: Arc<dyn Comm>,
    blocks: Vec<Range<usize>>,
    num_envs: usize,
    obs_dim: usize,
    terms: usize,
    /// bytes of one env's step results in an exchange
    per_env: usize,
    obs: Vec<f32>,
    final_obs: Vec<f32>,
    reward: Vec<f32>,
    reward_terms: Vec<f32>,
    terminated: Vec<bool>,
    truncated: Vec<bool>,
    ep_return: Vec<f32>,
    ep_length: Vec<u32>,
    diverged: u64,
    counts: Vec<usize>,
    send: Vec<u8>,
    recv: Vec<u8>,
}

impl DistEnv {
    /// Wraps this rank's block `local` (built with `first_env` at the
    /// block's start) of `num_envs` envs, and gathers its state.
    pub fn new(
        local: Box<dyn BatchEnv>,
        num_envs: usize,
        comm: Arc<dyn Comm>,
    ) -> Result<DistEnv, EnvError> {
        let k = comm.size();
        let blocks: Vec<Range<usize>> = (0..k).map(|r| block(num_envs, k, r)).collect();
        if local.num_envs() != blocks[comm.rank()].len() {
            return Err(EnvError::BadState(format!(
                "rank {} holds {} envs, its block of {num_envs} is {:?}",
                comm.rank(),
                local.num_envs(),
                blocks[comm.rank()]
            )));
        }
        let (od, nt) = (local.obs_dim(), local.reward_terms().len());
        let per_env = 4 * (2 * od + nt + 3) + 2;
        let counts: Vec<usize> = blocks.iter().map(|b| 8 + b.len() * per_env).collect();
        let total: usize = counts.iter().sum();
        let mut env = DistEnv {
            obs: vec![0.0; num_envs * od],
            final_obs: vec![0.0; num_envs * od],
            reward: vec![0.0; num_envs],
            reward_terms: vec![0.0; num_envs * nt],
            terminated: vec![false; num_envs],
            truncated: vec![false; num_envs],
            ep_return: vec![0.0; num_envs],
            ep_length: vec![0; num_envs],
            diverged: 0,
            send: Vec::with_capacity(counts[comm.rank()]),
            recv: vec![0; total],
            counts,
            local,
            comm,
            blocks,
            num_envs,
            obs_dim: od,
            terms: nt,
            per_env,
        };
        env.gather()?;
        Ok(env)
    }

    /// This rank's envs, as indices of the whole batch.
    pub fn local_block(&self) -> Range<usize> {
        self.blocks[self.comm.rank()].clone()
    }

    /// Packs this rank's last step, gathers every rank's, unpacks them.
    fn gather(&mut self) -> Result<(), EnvError> {
        let comm_err = |e: CommError| EnvError::BadState(format!("gathering the envs: {e}"));
        let v = self.local.last_step();
        let s = &mut self.send;
        s.clear();
        s.extend_from_slice(&self.local.diverged_count().to_le_bytes());
        for part in [
            v.obs,
            v.final_obs,
            v.reward,
            v.reward_terms,
            v.episode_return,
        ] {
            for x in part {
                s.extend_from_slice(&x.to_le_bytes());
            }
        }
        for x in v.episode_length {
            s.extend_from_slice(&x.to_le_bytes());
        }
        s.extend(v.terminated.iter().map(|&b| u8::from(b)));
        s.extend(v.truncated.iter().map(|&b| u8::from(b)));
        self.comm
            .allgather(&self.send, &self.counts, &mut self.recv)
            .map_err(comm_err)?;
        let (od, nt) = (self.obs_dim, self.terms);
        let mut at = 0;
        self.diverged = 0;
        for b in &self.blocks {
            let r = &self.recv[at..];
            let mut p = 8;
            self.diverged += u64::from_le_bytes(r[..8].try_into().expect("8 bytes"));
            let mut f32s = |dst: &mut [f32], w: usize| {
                let dst = &mut dst[b.start * w..b.end * w];
                for (d, c) in dst.iter_mut().zip(r[p..].chunks_exact(4)) {
                    *d = f32::from_le_bytes(c.try_into().expect("4 bytes"));
                }
                p += 4 * dst.len();
            };
            f32s(&mut self.obs, od);
            f32s(&mut self.final_obs, od);
            f32s(&mut self.reward, 1);
            f32s(&mut self.reward_terms, nt);
            f32s(&mut self.ep_return, 1);
            for (d, c) in self.ep_length[b.clone()]
                .iter_mut()
                .zip(r[p..].chunks_exact(4))
            {
                *d = u32::from_le_bytes(c.try_into().expect("4 bytes"));
            }
            p += 4 * b.len();
            for (d, &c) in self.terminated[b.clone()].iter_mut().zip(&r[p..]) {
                *d = c != 0;
            }
            p += b.len();
            for (d, &c) in self.truncated[b.clone()].iter_mut().zip(&r[p..]) {
                *d = c != 0;
            }
            at += 8 + b.len() * self.per_env;
        }
        Ok(())
    }

    fn view(&self) -> StepView<'_> {
        StepView {
            obs: &self.obs,
            reward: &self.reward,
            reward_terms: &self.reward_terms,
            terminated: &self.terminated,
            truncated: &self.truncated,
            final_obs: &self.final_obs,
            episode_return: &self.ep_return,
            episode_length: &self.ep_length,
        }
    }

    fn local_actions<'a>(&self, actions: &'a [f32]) -> Result<&'a [f32], EnvError> {
        let ad = self.local.act_dim();
        let expected = self.num_envs * ad;
        if actions.len() != expected {
            return Err(EnvError::ActionLen {
                expected,
                got: actions.len(),
            });
        }
        let b = self.local_block();
        Ok(&actions[b.start * ad..b.end * ad])
    }

    fn local_env(&self, env: usize) -> Result<usize, EnvError> {
        let b = self.local_block();
        if b.contains(&env) {
            Ok(env - b.start)
        } else if env < self.num_envs {
            Err(EnvError::BadState(format!(
                "env {env} is stepped by another rank (rank {} holds envs {}..{})",
                self.comm.rank(),
                b.start,
                b.end
            )))
        } else {
            Err(EnvError::BadState(format!(
                "env {env} out of range (num_envs {})",
                self.num_envs
            )))
        }
    }
}

impl BatchEnv for DistEnv {
    fn task(&self) -> &str {
        self.local.task()
    }
    fn num_envs(&self) -> usize {
        self.num_envs
    }
    fn obs_dim(&self) -> usize {
        self.obs_dim
    }
    fn act_dim(&self) -> usize {
        self.local.act_dim()
    }
    fn max_episode_steps(&self) -> u32 {
        self.local.max_episode_steps()
    }
    fn reward_terms(&self) -> &'static [&'static str] {
        self.local.reward_terms()
    }
    fn task_params(&self) -> TaskParams {
        self.local.task_params()
    }
    fn action_low(&self) -> &[f32] {
        self.local.action_low()
    }
    fn action_high(&self) -> &[f32] {
        self.local.action_high()
    }
    /// Collective; a transport failure panics (the trait's `reset` cannot
    /// fail), which the CLI reports naming the rank.
    fn reset(&mut self, key: Key) {
        self.local.reset(key);
        if let Err(e) = self.gather() {
            panic!("rank {}: {e}", self.comm.rank());
        }
    }
    /// Collective, like [`BatchEnv::reset`].
    fn reset_envs(&mut self, keys: &[Option<Key>]) -> Result<(), EnvError> {
        if keys.len() != self.num_envs {
            return Err(EnvError::ResetLen {
                expected: self.num_envs,
                got: keys.len(),
            });
        }
        let b = self.local_block();
        self.local.reset_envs(&keys[b.start..b.end])?;
        self.gather()
    }
    fn obs(&self) -> &[f32] {
        &self.obs
    }
    fn last_step(&self) -> StepView<'_> {
        self.view()
    }
    fn try_step(&mut self, actions: &[f32]) -> Result<StepView<'_>, EnvError> {
        let mine = self.local_actions(actions)?;
        self.local.try_step(mine)?;
        self.gather()?;
        Ok(self.view())
    }
    fn try_step_with_reset_key(
        &mut self,
        actions: &[f32],
        reset_key: Key,
    ) -> Result<StepView<'_>, EnvError> {
        let mine = self.local_actions(actions)?;
        self.local.try_step_with_reset_key(mine, reset_key)?;
        self.gather()?;
        Ok(self.view())
    }
    /// Collective (a transport failure panics, as [`DistEnv::reset`]).
    fn qpos_f32(&self, out: &mut Vec<f32>) {
        let nq = self.local.nq();
        let mut mine = Vec::new();
        self.local.qpos_f32(&mut mine);
        let bytes: Vec<u8> = mine.iter().flat_map(|x| x.to_le_bytes()).collect();
        let counts: Vec<usize> = self.blocks.iter().map(|b| 4 * nq * b.len()).collect();
        let mut all = vec![0u8; 4 * nq * self.num_envs];
        if let Err(e) = self.comm.allgather(&bytes, &counts, &mut all) {
            panic!("rank {}: gathering qpos: {e}", self.comm.rank());
        }
        out.clear();
        out.extend(
            all.chunks_exact(4)
                .map(|c| f32::from_le_bytes(c.try_into().expect("4 bytes"))),
        );
    }
    fn model(&self) -> &horde_env::Model {
        self.local.model()
    }
    fn nq(&self) -> usize {
        self.local.nq()
    }
    fn nv(&self) -> usize {
        self.local.nv()
    }
    fn world_state(&self, env: usize) -> Result<(Vec<f64>, Vec<f64>), EnvError> {
        self.local.world_state(self.local_env(env)?)
    }
    fn set_world_state(&mut self, env: usize, qpos: &[f64], qvel: &[f64]) -> Result<(), EnvError> {
        let e = self.local_env(env)?;
        self.local.set_world_state(e, qpos, qvel)
    }
    fn diverged_count(&self) -> u64 {
        self.diverged
    }
    fn control_dt(&self) -> f64 {
        self.local.control_dt()
    }
    fn solve_threshold(&self) -> Option<f64> {
        self.local.solve_threshold()
    }
    fn snapshot(&self) -> EnvSnapshot {
        self.local.snapshot()
    }
    /// Restores this rank's block and gathers every rank's (collective).
    fn restore(&mut self, s: &EnvSnapshot) -> Result<(), EnvError> {
        self.local.restore(s)?;
        self.gather()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn blocks_cover_the_batch_in_order() {
        for n in 1..40 {
            for k in 1..=n.min(7) {
                let mut next = 0;
                for r in 0..k {
                    let b = block(n, k, r);
                    assert_eq!(b.start, next);
                    assert!(!b.is_empty());
                    assert!(b.len() == n / k || b.len() == n / k + 1);
                    next = b.end;
                }
                assert_eq!(next, n);
            }
        }
    }

    #[test]
    fn thread_ranks_gather_in_rank_order_and_name_differences() {
        let out: Vec<_> = std::thread::scope(|s| {
            let hs: Vec<_> = ThreadComm::group(3)
                .into_iter()
                .map(|c| {
                    s.spawn(move || {
                        let r = c.rank();
                        let all = gather_all(&c, &vec![r as u8; r + 1]).unwrap();
                        let flag = any(&c, r == 2).unwrap();
                        let same = check_same(&c, "config", if r == 1 { "b" } else { "a" });
                        (all, flag, same.map_err(|e| e.to_string()))
                    })
                })
                .collect();
            hs.into_iter().map(|h| h.join().unwrap()).collect()
        });
        for (all, flag, same) in out {
            assert_eq!(all, vec![vec![0], vec![1, 1], vec![2, 2, 2]]);
            assert!(flag);
            let e = same.unwrap_err();
            assert!(e.contains("rank 1: b (rank 0: a)"), "{e}");
        }
    }

    /// K ranks stepping their blocks see exactly the batch one process steps.
    #[test]
    fn split_envs_step_bit_for_bit_as_one_batch() {
        let n = 21;
        let steps = 60;
        let run = |comm: Arc<dyn Comm>| {
            let mut env = make_env(
                "inverted_pendulum",
                &TaskParams::new(),
                horde_env::Precision::F32,
                n,
                &comm,
            )
            .unwrap();
            env.reset(Key::from_seed(3));
            let ad = env.act_dim();
            let mut trace: Vec<u32> = env.obs().iter().map(|x| x.to_bits()).collect();
            for t in 0..steps {
                let a: Vec<f32> = (0..n * ad)
                    .map(|i| ((i * 7 + t * 3) % 11) as f32 / 5.0 - 1.0)
                    .collect();
                let v = env
                    .try_step_with_reset_key(&a, Key::from_seed(t as u64))
                    .unwrap();
                trace.extend(v.obs.iter().chain(v.final_obs).map(|x| x.to_bits()));
                trace.extend(v.reward.iter().map(|x| x.to_bits()));
                trace.extend(v.terminated.iter().map(|&b| b as u32));
                trace.extend(v.truncated.iter().map(|&b| b as u32));
                trace.extend(v.episode_length.iter().copied());
            }
            let mut q = Vec::new();
            env.qpos_f32(&mut q);
            trace.extend(q.iter().map(|x| x.to_bits()));
            trace
        };
        let one = run(single());
        for k in [2, 3, 4] {
            let traces: Vec<Vec<u32>> = std::thread::scope(|s| {
                let hs: Vec<_> = ThreadComm::group(k)
                    .into_iter()
                    .map(|c| {
                        s.spawn(move || {
                            let pool = rayon::ThreadPoolBuilder::new()
                                .num_threads(1)
                                .build()
                                .unwrap();
                            pool.install(|| run(Arc::new(c)))
                        })
                    })
                    .collect();
                hs.into_iter().map(|h| h.join().unwrap()).collect()
            });
            for (r, t) in traces.iter().enumerate() {
                assert!(
                    t == &one,
                    "{k} ranks: rank {r}'s view differs from one process"
                );
            }
        }
    }
}
