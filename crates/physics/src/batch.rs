//! [`step_batch`]: every world of a [`Data`], many steps, all threads.

use rayon::prelude::*;

use crate::data::{Block, Data};
use crate::model::Model;
use crate::real::Real;
use crate::simd::{dispatch, Kernel};

/// Blocks per rayon task. Fixed (independent of the thread count); results
/// do not depend on it either, since worlds never interact. Eight rather
/// than four: where constraint rows are rare (inverted_double_pendulum's
/// slider limits), a chunk's worlds with rows fill one scratch block per
/// eight blocks instead of one per four (measured in the README).
pub const CHUNK_BLOCKS: usize = 8;

/// What [`step_batch`] reports.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct StepReport {
    /// Worlds (padding excluded) whose `diverged` flag became set during
    /// this call, ascending.
    pub newly_diverged: Vec<usize>,
    /// Number of diverged worlds after the call.
    pub diverged: usize,
}

struct ChunkKernel<'a, R: Real, F> {
    blocks: &'a mut [Block<R>],
    solve: Option<&'a mut Block<R>>,
    first_block: usize,
    nsteps: usize,
    ctrl: &'a F,
}

impl<R: Real, F: Fn(usize, usize, &mut Block<R>) + Sync> Kernel for ChunkKernel<'_, R, F> {
    type Output = ();

    #[inline(always)]
    fn run(self) {
        // a model with rows: step-major over the chunk, so that the worlds
        // with rows share the solver's blocks, until a step in which they
        // fill more than half the chunk's blocks (packing then saves too
        // few solves to pay for stepping the chunk stage by stage:
        // contacts everywhere, say); the rest of the call runs chunk-major,
        // each block all its steps while it is in cache. The same bits
        // either way.
        let mut s0 = 0;
        if let Some(sc) = self.solve {
            while s0 < self.nsteps {
                for (k, b) in self.blocks.iter_mut().enumerate() {
                    (self.ctrl)(self.first_block + k, s0, b);
                }
                crate::forward::step_group(self.blocks, Some(&mut *sc));
                s0 += 1;
                let (lanes, _) = crate::forward::lanes_with_rows(self.blocks);
                if 2 * lanes.div_ceil(R::LANES) > self.blocks.len() {
                    break;
                }
            }
        }
        for (k, b) in self.blocks.iter_mut().enumerate() {
            for s in s0..self.nsteps {
                (self.ctrl)(self.first_block + k, s, b);
                crate::forward::step_block(b);
            }
        }
    }
}

/// Steps every world `nsteps` times with rayon, in fixed chunks of
/// [`CHUNK_BLOCKS`] blocks, compiled for the best instruction set
/// ([`crate::simd::dispatch`]); `ctrl` is left as it is. In a model with
/// constraint rows, a chunk's worlds that have rows are packed into the
/// chunk's scratch block ([`Data::solve`]) for the solver while that
/// saves blocks ([`crate::forward::constraint_group`]). Bitwise identical
/// results for any thread count, instruction set and packing. Returns the
/// worlds that diverged.
pub fn step_batch<R: Real>(m: &Model, d: &mut Data<R>, nsteps: usize) -> StepReport {
    step_batch_with(m, d, nsteps, &|_, _, _: &mut Block<R>| {})
}

// region: step-batch
/// As [`step_batch`], with `ctrl(block, step, &mut block_data)` called
/// before every step of every block (block index, step index within this
/// call) to set `ctrl` (or anything else of the block's state).
pub fn step_batch_with<R: Real, F>(
    m: &Model,
    d: &mut Data<R>,
    nsteps: usize,
    ctrl: &F,
) -> StepReport
where
    F: Fn(usize, usize, &mut Block<R>) + Sync,
{
    debug_assert!(m.nv == d.consts.nv && m.nbody == d.consts.nbody);
    let before: Vec<u64> = d.blocks.iter().map(|b| b.diverged_mask()).collect();
    let run = |ci: usize, blocks: &mut [Block<R>], solve: Option<&mut Block<R>>| {
        dispatch(ChunkKernel {
            blocks,
            solve,
            first_block: ci * CHUNK_BLOCKS,
            nsteps,
            ctrl,
        })
    };
    // every chunk its own task (`with_max_len(1)`): a thread that runs out
    // of work steals single chunks, instead of waiting while another works
    // through a run of them that rayon's splitting left in one task
    let chunks = d.blocks.par_chunks_mut(CHUNK_BLOCKS);
    if d.solve.len() == chunks.len() {
        chunks
            .zip(d.solve.par_iter_mut())
            .enumerate()
            .with_max_len(1)
            .for_each(|(ci, (blocks, sc))| run(ci, blocks, Some(sc)));
    } else {
        chunks
            .enumerate()
            .with_max_len(1)
            .for_each(|(ci, blocks)| run(ci, blocks, None));
    }
    let mut rep = StepReport::default();
    for (bi, b) in d.blocks.iter().enumerate() {
        let new = b.diverged_mask() & !before[bi];
        for l in 0..R::LANES {
            let w = bi * R::LANES + l;
            if w >= d.nworld {
                break;
            }
            if b.diverged[l] {
                rep.diverged += 1;
            }
            if (new >> l) & 1 != 0 {
                rep.newly_diverged.push(w);
            }
        }
    }
    rep
}
// endregion

struct ForwardKernel<'a, R: Real> {
    blocks: &'a mut [Block<R>],
}

impl<R: Real> Kernel for ForwardKernel<'_, R> {
    type Output = ();
    #[inline(always)]
    fn run(self) {
        for b in self.blocks.iter_mut() {
            crate::forward::forward_block(b);
        }
    }
}

/// mj_forward on every world (no integration), threaded like [`step_batch`].
pub fn forward_batch<R: Real>(m: &Model, d: &mut Data<R>) {
    debug_assert!(m.nv == d.consts.nv);
    d.blocks
        .par_chunks_mut(CHUNK_BLOCKS)
        .with_max_len(1)
        .for_each(|blocks| dispatch(ForwardKernel { blocks }));
}

/// Position stage, kinematics only (`mj_kinematics`: `xpos`, `xquat`,
/// `xmat`, `xipos`, `ximat` from `qpos`) on every world, serially. For
/// readers of body poses (the replay recording), not the step loop.
pub fn kinematics_batch<R: Real>(d: &mut Data<R>) {
    let c = d.consts.clone();
    for b in d.blocks.iter_mut() {
        crate::smooth::kinematics(&c, b);
    }
}
