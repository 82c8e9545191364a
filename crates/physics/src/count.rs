//! [`Counted`]: an `f64` that counts its floating-point operations, to
//! measure the FLOPs of one step exactly ([`flops_per_step`]).

use core::ops::{Add, AddAssign, Div, Mul, MulAssign, Neg, Sub, SubAssign};
use std::cell::Cell;

use crate::check::PhysicsError;
use crate::data::Data;
use crate::forward::step_consts;
use crate::model::Model;
use crate::real::{sin_cos_f64, Real};

thread_local! {
    static FLOPS: Cell<u64> = const { Cell::new(0) };
}

#[inline]
fn tick() {
    FLOPS.with(|c| c.set(c.get() + 1));
}

/// FLOPs counted on this thread so far (add, sub, mul, div, sqrt, neg, abs,
/// min, max: one each; comparisons and selects are not counted).
pub fn flops() -> u64 {
    FLOPS.with(|c| c.get())
}

/// An `f64` whose arithmetic increments a thread-local FLOP counter.
#[derive(Clone, Copy, Debug, Default, PartialEq, PartialOrd)]
pub struct Counted(pub f64);

macro_rules! op {
    ($tr:ident, $f:ident, $op:tt) => {
        impl $tr for Counted {
            type Output = Counted;
            fn $f(self, o: Counted) -> Counted {
                tick();
                Counted(self.0 $op o.0)
            }
        }
    };
}
op!(Add, add, +);
op!(Sub, sub, -);
op!(Mul, mul, *);
op!(Div, div, /);

impl Neg for Counted {
    type Output = Counted;
    fn neg(self) -> Counted {
        tick();
        Counted(-self.0)
    }
}
impl AddAssign for Counted {
    fn add_assign(&mut self, o: Counted) {
        *self = *self + o;
    }
}
impl SubAssign for Counted {
    fn sub_assign(&mut self, o: Counted) {
        *self = *self - o;
    }
}
impl MulAssign for Counted {
    fn mul_assign(&mut self, o: Counted) {
        *self = *self * o;
    }
}

impl Real for Counted {
    fn step_group_isa(
        bs: &mut [crate::data::Block<Self>],
        sc: Option<&mut crate::data::Block<Self>>,
        _isa: crate::simd::Isa,
    ) {
        crate::forward::step_group_baseline(bs, sc)
    }
    fn forward_block_isa(b: &mut crate::data::Block<Self>, _isa: crate::simd::Isa) {
        crate::forward::forward_block_baseline(b)
    }
    type Scalar = f64;
    type Mask = bool;
    const LS_ROUNDOFF: f64 = 0.0;
    const LANES: usize = 1;
    const NAME: &'static str = "counted-f64";
    fn splat(x: f64) -> Self {
        Counted(x)
    }
    fn lane(self, _i: usize) -> f64 {
        self.0
    }
    fn set_lane(&mut self, _i: usize, x: f64) {
        self.0 = x;
    }
    fn set_lane_f64(&mut self, _i: usize, x: f64) {
        self.0 = x;
    }
    fn from_f64_lanes(f: impl Fn(usize) -> f64) -> Self {
        Counted(f(0))
    }
    fn sqrt(self) -> Self {
        tick();
        Counted(self.0.sqrt())
    }
    fn abs(self) -> Self {
        tick();
        Counted(self.0.abs())
    }
    fn min(self, o: Self) -> Self {
        tick();
        Counted(Real::min(self.0, o.0))
    }
    fn max(self, o: Self) -> Self {
        tick();
        Counted(Real::max(self.0, o.0))
    }
    fn sin_cos(self) -> (Self, Self) {
        sin_cos_f64(self)
    }
    fn select_gt(self, o: Self, a: Self, b: Self) -> Self {
        if self.0 > o.0 {
            a
        } else {
            b
        }
    }
    fn select_lt(self, o: Self, a: Self, b: Self) -> Self {
        if self.0 < o.0 {
            a
        } else {
            b
        }
    }
    fn is_finite_lanes(self) -> [bool; 64] {
        self.0.is_finite_lanes()
    }
    fn bad(self) -> bool {
        self.0.bad()
    }
    fn lt_mask(self, o: Self) -> bool {
        self.0.lt_mask(o.0)
    }
    fn le_mask(self, o: Self) -> bool {
        self.0.le_mask(o.0)
    }
    fn eq_mask(self, o: Self) -> bool {
        self.0.eq_mask(o.0)
    }
    fn blend(mask: bool, a: Self, b: Self) -> Self {
        if mask {
            a
        } else {
            b
        }
    }
}

/// Floating-point operations of one `step` of one world of `m` (exact for
/// this engine: the step has no data-dependent branches).
pub fn flops_per_step(m: &Model) -> Result<u64, PhysicsError> {
    let mut d = Data::<Counted>::new(m, 1)?;
    let c = d.consts.clone();
    step_consts(&c, &mut d.blocks[0]);
    let before = flops();
    step_consts(&c, &mut d.blocks[0]);
    Ok(flops() - before)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testing::{fixture, from_fixture};

    #[test]
    fn counts_are_positive_and_grow_with_the_model() {
        let a = flops_per_step(&from_fixture(&fixture("pendulum"))).unwrap();
        let b = flops_per_step(&from_fixture(&fixture("cartpole_double"))).unwrap();
        eprintln!(
            "flops per step: pendulum {a}, cartpole_double {b}, cartpole {}",
            flops_per_step(&from_fixture(&fixture("cartpole"))).unwrap()
        );
        assert!(a > 100 && b > a, "{a} {b}");
        // counting does not change the arithmetic
        let x = Counted(0.3).sin_cos();
        assert_eq!((x.0 .0, x.1 .0), Real::sin_cos(0.3f64));
    }
}
