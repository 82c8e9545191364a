//! Batched MuJoCo-compatible rigid-body dynamics: MuJoCo's `mj_step`
//! (Euler or RK4) for kinematic trees of hinge, slide, ball and free
//! joints with joint springs (every joint type), joint limits (hinge,
//! slide and ball), dof friction loss and frictional contacts
//! ([`collision`]: MuJoCo's primitives for planes, spheres and capsules,
//! pyramidal cones) solved by MuJoCo's Newton solver, written once
//! generically over the
//! number type ([`Real`]) and run on `f64`, `f32` or SIMD lanes of many
//! worlds at once.
//!
//! # Shape
//! - [`Model`] (frozen contract, `f64`, MuJoCo names) is turned by
//!   [`Data::new`] into [`Consts`], the model's constants converted to `R`
//!   once (a per-precision constant cache), shared by every [`Block`].
//! - [`Data`] holds `nworld` worlds in [`Block`]s of `R::LANES` worlds
//!   (structure of arrays, `mjData` field names).
//! - The stages, MuJoCo's names and order, each `fn(&Consts<R>, &mut
//!   Block<R>)` with the data contract as its first doc line, grouped as
//!   `mj_forward` groups them: position ([`forward::fwd_position`]:
//!   [`smooth::kinematics`], [`smooth::com_pos`], [`smooth::crb`],
//!   [`smooth::make_m`], [`smooth::factor_m`],
//!   [`constraint::make_constraint`] with [`collision::collision`]), velocity ([`forward::fwd_velocity`]:
//!   [`smooth::com_vel`], [`passive::passive`], [`smooth::rne`],
//!   [`constraint::reference_constraint`]), [`actuation::actuation`],
//!   [`forward::fwd_acceleration`], [`solver::fwd_constraint`] (warm start
//!   and the Newton solver; the lane rule is in [`solver`]'s docs), then
//!   [`integrate::euler`] or [`integrate::rk4`].
//! - [`setconst`]: `dof_invweight0` and `meaninertia` from a pass at
//!   `qpos0`, as `mj_setConst`.
//! - [`step`] / [`forward`]: one block; [`step_batch`]: all worlds, rayon
//!   over fixed chunks, each compiled for the CPU's best instruction set by
//!   [`simd::dispatch`].
//!
//! # Deviations from the API sketch (notes/physics_api.md)
//! - `step(m, b)` / `forward(m, b)` take the `Model` for the contract's
//!   sake, but use the constant cache the block carries (built from the same
//!   model by `Data::new`); `m` is only size-checked in debug builds. The
//!   stage functions and [`forward::step_consts`] take `&Consts<R>` directly.
//! - `Real::is_finite_lanes` returns `[bool; 64]` (entries from `LANES` on
//!   are `true`; 64 lanes at most). Comparisons return a lane mask
//!   ([`Mask`]: `bool` for the scalars, [`M32x16`] / [`M64x8`] with one
//!   all-ones or all-zeros integer per lane for the SIMD types), which
//!   [`Real::blend`] selects with; `Real::bad` is MuJoCo's "bad" test (NaN or
//!   |x| > 1e10), `Real::bad_mask` the same as a bit mask.
//! - `step_batch(m, d, nsteps)` leaves `ctrl` as it is;
//!   [`batch::step_batch_with`] takes a control callback. Both return a
//!   [`StepReport`] (worlds that diverged).
//! - A diverged world is flagged (`Block::diverged`), not reset as MuJoCo
//!   does: the caller (the env) resets it.
//! - `Data` accessors return `Vec<f64>` per world; setters panic on a wrong
//!   world index or length (programming errors), `Data::new` returns
//!   [`PhysicsError`] for unsupported models.
//!
//! # Also here
//! - [`conformance`]: replays a MuJoCo fixture (all cases as one batch) and
//!   computes the README's scaled errors (used by `horde conformance` and
//!   the root `tests/conformance.rs`).
//! - [`count`]: an op-counting `f64` ([`count::flops_per_step`], used by
//!   `horde bench physics` for GFLOP/s).
//! - [`Model::check_supported`] (in `check.rs`): what the engine simulates.
//!
//! # Performance notes
//! The model's static structure is used where it is exact: zero body and
//! joint offsets, identity body/inertia quaternions and zero `qpos0` skip
//! their arithmetic; dampers and springs with coefficient 0 are skipped.
//! Divergence is checked with a few lane-wise operations per value and one
//! mask per step. Lane masks are vectors of the lane width, not packed
//! bits: with a `u64` bit mask per comparison LLVM assembled and took apart
//! the bits lane by lane, two thirds of the solver's time on `limits_arm`
//! (perf, f32 lanes); as vectors a comparison, a blend or a mask `and` is
//! one instruction. RK4's four forward passes run through one loop in
//! [`forward::step_consts`], so the forward pass is compiled once per
//! instruction set (a forward pass handed to the integrator as a function
//! value was compiled without the caller's instruction set: 60% of
//! `inverted_double_pendulum`'s time). `step_batch` runs each block through all its steps before
//! the next (the block, about 18 KB for the cartpole in `F32x16`, stays in
//! L1). No allocation inside the loop. Much of a block's cost is per block,
//! not per world (loop control, dof and row indices, the solver's
//! bookkeeping), so wider blocks pay where the registers allow:
//! [`F32x32`] (two AVX-512 registers per value) ran limits_arm 26% and
//! half_cheetah 11-15% faster than [`F32x16`] at 1 thread, while 8 lanes
//! ran 0.46-0.76x (see the README).
//!
//! # Determinism
//! No fused multiply-add, no reassociation, own `sin_cos`: a world gives
//! the same bits in a lane of `F32x16` or `F32x32` as in `f32` (`F64x8` / `f64`), on
//! every instruction set, for every thread count.

pub mod actuation;
pub mod batch;
pub mod check;
pub mod collision;
pub mod conformance;
pub mod conformance_v2;
pub mod constraint;
pub mod consts;
pub mod count;
pub mod data;
pub mod forward;
pub mod integrate;
pub mod model;
pub mod passive;
pub mod real;
pub mod setconst;
pub mod simd;
pub mod smooth;
pub mod solver;
pub mod spatial;
#[doc(hidden)]
pub mod testing;
#[cfg(test)]
mod tests;
#[cfg(test)]
mod tests_v2;

pub use batch::{
    forward_batch, kinematics_batch, step_batch, step_batch_with, StepReport, CHUNK_BLOCKS,
};
pub use check::PhysicsError;
pub use consts::Consts;
pub use data::{Block, Data};
pub use forward::{forward, rne_post_constraint, step};
pub use model::{
    disable, Cone, GeomType, Integrator, JointType, Model, Opt, Solver, SOLIMP, SOLREF,
};
pub use real::{F32x16, F32x32, F64x8, M32x16, M32x32, M64x8, Mask, Real};
