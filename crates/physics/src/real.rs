//! The number types the step is generic over: `f64` and `f32` (one world)
//! and the SIMD lane types [`F32x16`] / [`F64x8`] (16 / 8 worlds at once).
//!
//! Every operation of the lane types is written lane by lane over a plain
//! array, `#[inline(always)]`, so that LLVM turns it into one vector
//! instruction for whatever instruction set the caller was compiled for
//! (see [`crate::simd::dispatch`]). There is no fused multiply-add anywhere
//! (Rust never contracts `a * b + c`), and `sin_cos` is our own, built from
//! plain IEEE additions, multiplications and comparisons: a lane of
//! `F32x16` gives bit for bit what `f32` gives for the same inputs, `F64x8`
//! what `f64` gives, on every x86-64 instruction set.

use core::ops::{
    Add, AddAssign, BitAnd, BitAndAssign, BitOr, BitOrAssign, Div, Mul, MulAssign, Neg, Not, Sub,
    SubAssign,
};

/// A lane-wise boolean of a [`Real`]: `bool` for the scalar types, a
/// vector of all-ones / all-zeros lanes of the lane width for the SIMD
/// types (so that comparisons, blends and mask logic stay vector
/// instructions; a packed `u64` bit mask made LLVM assemble and take apart
/// the bits lane by lane, measured at two thirds of the solver's time).
pub trait Mask:
    Copy
    + Send
    + Sync
    + core::fmt::Debug
    + 'static
    + BitAnd<Output = Self>
    + BitOr<Output = Self>
    + Not<Output = Self>
    + BitAndAssign
    + BitOrAssign
{
    /// No lane set.
    const NONE: Self;
    /// Every lane set.
    const ALL: Self;
    /// Whether any lane is set.
    fn any(self) -> bool;
    /// Bit `i` = lane `i` (for reports and per-lane bookkeeping; not for
    /// inner loops).
    fn bits(self) -> u64;
    /// Lane `i` set where bit `i` of `bits` is.
    fn from_bits(bits: u64) -> Self;
    /// Whether no lane is set.
    #[inline(always)]
    fn none(self) -> bool {
        !self.any()
    }
}

impl Mask for bool {
    const NONE: Self = false;
    const ALL: Self = true;
    #[inline(always)]
    fn any(self) -> bool {
        self
    }
    #[inline(always)]
    fn bits(self) -> u64 {
        self as u64
    }
    #[inline(always)]
    fn from_bits(bits: u64) -> Self {
        bits & 1 != 0
    }
}

macro_rules! lane_mask {
    ($name:ident, $i:ty, $n:expr, $al:literal, $doc:expr) => {
        #[doc = $doc]
        #[derive(Clone, Copy, Debug, PartialEq, Eq)]
        #[repr(C, align($al))]
        pub struct $name(pub [$i; $n]);

        impl $name {
            #[inline(always)]
            fn map2(self, o: Self, f: impl Fn($i, $i) -> $i) -> Self {
                let mut r = [0; $n];
                for i in 0..$n {
                    r[i] = f(self.0[i], o.0[i]);
                }
                $name(r)
            }
        }
        impl BitAnd for $name {
            type Output = Self;
            #[inline(always)]
            fn bitand(self, o: Self) -> Self {
                self.map2(o, |a, b| a & b)
            }
        }
        impl BitOr for $name {
            type Output = Self;
            #[inline(always)]
            fn bitor(self, o: Self) -> Self {
                self.map2(o, |a, b| a | b)
            }
        }
        impl Not for $name {
            type Output = Self;
            #[inline(always)]
            fn not(self) -> Self {
                self.map2(self, |a, _| !a)
            }
        }
        impl BitAndAssign for $name {
            #[inline(always)]
            fn bitand_assign(&mut self, o: Self) {
                *self = *self & o;
            }
        }
        impl BitOrAssign for $name {
            #[inline(always)]
            fn bitor_assign(&mut self, o: Self) {
                *self = *self | o;
            }
        }
        impl Mask for $name {
            const NONE: Self = $name([0; $n]);
            const ALL: Self = $name([-1; $n]);
            #[inline(always)]
            fn any(self) -> bool {
                let mut o = 0;
                for i in 0..$n {
                    o |= self.0[i];
                }
                o != 0
            }
            #[inline(always)]
            fn bits(self) -> u64 {
                let mut m = 0u64;
                for i in 0..$n {
                    m |= ((self.0[i] != 0) as u64) << i;
                }
                m
            }
            #[inline(always)]
            fn from_bits(bits: u64) -> Self {
                let mut r = [0; $n];
                for (i, x) in r.iter_mut().enumerate() {
                    *x = -(((bits >> i) & 1) as $i);
                }
                $name(r)
            }
        }
    };
}

lane_mask!(
    M32x16,
    i32,
    16,
    64,
    "The lane mask of [`F32x16`]: 0 or -1 (all bits) per lane."
);
lane_mask!(
    M64x8,
    i64,
    8,
    64,
    "The lane mask of [`F64x8`]: 0 or -1 (all bits) per lane."
);
lane_mask!(
    M32x32,
    i32,
    32,
    64,
    "The lane mask of [`F32x32`]: 0 or -1 (all bits) per lane."
);

/// MuJoCo's `mjMAXVAL`: a state entry beyond this magnitude counts as diverged
/// (as in `mj_checkPos` / `mj_checkVel` / `mj_checkAcc`).
pub const MAXVAL: f64 = 1e10;

/// A number type the step is generic over: `f64` / `f32` (one world) or a
/// SIMD lane type holding `LANES` worlds.
pub trait Real:
    Copy
    + Send
    + Sync
    + Default
    + core::fmt::Debug
    + 'static
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
    + AddAssign
    + SubAssign
    + MulAssign
{
    /// The element type of one lane: `f32` or `f64`.
    type Scalar: Copy + Into<f64> + core::fmt::Debug + PartialOrd + Send + Sync + 'static;
    /// The lane-wise boolean.
    type Mask: Mask;
    /// Number of worlds held (1 for `f32`/`f64`).
    const LANES: usize;
    /// Human-readable name (`"f64"`, `"f32x16"`, ...).
    const NAME: &'static str;
    /// The Newton solver's line-search tolerance is at least `LS_ROUNDOFF`
    /// times the sum of the magnitudes of the derivative's addends (the
    /// larger of that sum at the search's first two points: the scale of
    /// the derivative's round-off). 0 for `f64` lanes (MuJoCo's rule
    /// exactly); `8 eps` for `f32` lanes, where MuJoCo's tolerance can lie
    /// below that round-off (large accelerations against joint limits and
    /// friction loss) and the search would otherwise spend all
    /// `ls_iterations` evaluations on noise.
    const LS_ROUNDOFF: f64;
    /// All lanes equal to `x` (rounded to the lane precision).
    fn splat(x: f64) -> Self;
    /// The value of lane `i` (`i < LANES`).
    fn lane(self, i: usize) -> Self::Scalar;
    /// Sets lane `i` (`i < LANES`) to `x`.
    fn set_lane(&mut self, i: usize, x: Self::Scalar);
    /// Sets lane `i` from an `f64` (rounded to the lane precision).
    fn set_lane_f64(&mut self, i: usize, x: f64);
    /// Lane `i` = `f(i)` rounded to the lane precision.
    fn from_f64_lanes(f: impl Fn(usize) -> f64) -> Self;
    /// Lane-wise square root (IEEE, correctly rounded).
    fn sqrt(self) -> Self;
    /// Lane-wise absolute value.
    fn abs(self) -> Self;
    /// Lane-wise `if self < o { self } else { o }` (a NaN in `self` gives `o`).
    fn min(self, o: Self) -> Self;
    /// Lane-wise `if self > o { self } else { o }` (a NaN in `self` gives `o`).
    fn max(self, o: Self) -> Self;
    /// Lane-wise `(sin, cos)`, own implementation (Cody-Waite reduction,
    /// minimax polynomials; about 1 ulp for |x| < 1e5 in f64, 1e3 in f32).
    fn sin_cos(self) -> (Self, Self);
    /// Lane-wise `if self > o { a } else { b }`.
    fn select_gt(self, o: Self, a: Self, b: Self) -> Self;
    /// Lane-wise `if self < o { a } else { b }`.
    fn select_lt(self, o: Self, a: Self, b: Self) -> Self;
    /// `[i]` is whether lane `i` is finite, for `i < LANES`; the entries
    /// from `LANES` on are `true` (64 = the widest lane type).
    fn is_finite_lanes(self) -> [bool; 64];
    /// The lanes that are "bad" as MuJoCo's `mju_isBad` defines it: NaN
    /// or magnitude above [`MAXVAL`] (infinities included).
    fn bad(self) -> Self::Mask;
    /// [`Real::bad`] as a bit mask (bit `i` = lane `i`).
    #[inline(always)]
    fn bad_mask(self) -> u64 {
        self.bad().bits()
    }
    /// Lanes where `self < o`.
    fn lt_mask(self, o: Self) -> Self::Mask;
    /// Lanes where `self <= o`.
    fn le_mask(self, o: Self) -> Self::Mask;
    /// Lanes where `self == o`.
    fn eq_mask(self, o: Self) -> Self::Mask;
    /// Lane `i` = `a` where lane `i` of `mask` is set, else `b`.
    fn blend(mask: Self::Mask, a: Self, b: Self) -> Self;
    /// Lanes where `self > o`.
    #[inline(always)]
    fn gt_mask(self, o: Self) -> Self::Mask {
        o.lt_mask(self)
    }
    /// Lanes where `self >= o`.
    #[inline(always)]
    fn ge_mask(self, o: Self) -> Self::Mask {
        o.le_mask(self)
    }
    /// `mj_step` on a group of blocks ([`crate::forward::step_group`]; one
    /// block with no scratch is `step_block`), compiled for `isa` (or the
    /// best instruction set below it that this CPU has). Implemented for each number type
    /// by a non-generic, never-inlined function, so the whole pipeline is
    /// compiled once, in this crate, per number type and instruction set,
    /// and not again in every crate (and test binary) that steps a block.
    /// Callers use [`crate::step`] / [`crate::forward::step_block`] /
    /// [`crate::forward::step_group`].
    #[doc(hidden)]
    fn step_group_isa(
        bs: &mut [crate::data::Block<Self>],
        sc: Option<&mut crate::data::Block<Self>>,
        isa: crate::simd::Isa,
    );
    /// `mj_forward` on one block, as [`Real::step_group_isa`].
    #[doc(hidden)]
    fn forward_block_isa(b: &mut crate::data::Block<Self>, isa: crate::simd::Isa);
}

/// The pipeline entry points of [`Real`] for one number type (see
/// [`Real::step_group_isa`]).
/// `simd`: compiled for every instruction set (the lane types); `scalar`:
/// for the baseline only (one world per value gains nothing from wider
/// registers, and the bits are the same for every instruction set).
macro_rules! pipeline_entry_points {
    (simd) => {
        #[inline(never)]
        fn step_group_isa(
            bs: &mut [crate::data::Block<Self>],
            sc: Option<&mut crate::data::Block<Self>>,
            isa: crate::simd::Isa,
        ) {
            crate::forward::step_group_compiled(bs, sc, isa)
        }
        #[inline(never)]
        fn forward_block_isa(b: &mut crate::data::Block<Self>, isa: crate::simd::Isa) {
            crate::forward::forward_block_compiled(b, isa)
        }
    };
    (scalar) => {
        #[inline(never)]
        fn step_group_isa(
            bs: &mut [crate::data::Block<Self>],
            sc: Option<&mut crate::data::Block<Self>>,
            _isa: crate::simd::Isa,
        ) {
            crate::forward::step_group_baseline(bs, sc)
        }
        #[inline(never)]
        fn forward_block_isa(b: &mut crate::data::Block<Self>, _isa: crate::simd::Isa) {
            crate::forward::forward_block_baseline(b)
        }
    };
}

macro_rules! scalar_real {
    ($t:ty, $name:expr, $sc:ident, $ls:expr) => {
        impl Real for $t {
            pipeline_entry_points!(scalar);
            type Scalar = $t;
            type Mask = bool;
            const LS_ROUNDOFF: f64 = $ls;
            const LANES: usize = 1;
            const NAME: &'static str = $name;
            #[inline(always)]
            fn splat(x: f64) -> Self {
                x as $t
            }
            #[inline(always)]
            fn lane(self, _i: usize) -> $t {
                self
            }
            #[inline(always)]
            fn set_lane(&mut self, _i: usize, x: $t) {
                *self = x;
            }
            #[inline(always)]
            fn set_lane_f64(&mut self, _i: usize, x: f64) {
                *self = x as $t;
            }
            #[inline(always)]
            fn from_f64_lanes(f: impl Fn(usize) -> f64) -> Self {
                f(0) as $t
            }
            #[inline(always)]
            fn sqrt(self) -> Self {
                <$t>::sqrt(self)
            }
            #[inline(always)]
            fn abs(self) -> Self {
                <$t>::abs(self)
            }
            #[inline(always)]
            fn min(self, o: Self) -> Self {
                if self < o {
                    self
                } else {
                    o
                }
            }
            #[inline(always)]
            fn max(self, o: Self) -> Self {
                if self > o {
                    self
                } else {
                    o
                }
            }
            #[inline(always)]
            fn sin_cos(self) -> (Self, Self) {
                $sc(self)
            }
            #[inline(always)]
            fn select_gt(self, o: Self, a: Self, b: Self) -> Self {
                if self > o {
                    a
                } else {
                    b
                }
            }
            #[inline(always)]
            fn select_lt(self, o: Self, a: Self, b: Self) -> Self {
                if self < o {
                    a
                } else {
                    b
                }
            }
            #[inline(always)]
            fn is_finite_lanes(self) -> [bool; 64] {
                let mut r = [true; 64];
                r[0] = self.is_finite();
                r
            }
            #[inline(always)]
            fn bad(self) -> bool {
                <$t>::abs(self) > MAXVAL as $t || self.is_nan()
            }
            #[inline(always)]
            fn lt_mask(self, o: Self) -> bool {
                self < o
            }
            #[inline(always)]
            fn le_mask(self, o: Self) -> bool {
                self <= o
            }
            #[inline(always)]
            fn eq_mask(self, o: Self) -> bool {
                self == o
            }
            #[inline(always)]
            fn blend(mask: bool, a: Self, b: Self) -> Self {
                if mask {
                    a
                } else {
                    b
                }
            }
        }
    };
}

scalar_real!(f64, "f64", sin_cos_f64, 0.0);
scalar_real!(f32, "f32", sin_cos_f32, 8.0 * f32::EPSILON as f64);

macro_rules! lane_type {
    ($name:ident, $t:ty, $n:expr, $al:literal, $m:ident, $i:ty, $u:ty, $label:expr, $sc:ident, $ls:expr, $doc:expr) => {
        // region: lanes
        #[doc = $doc]
        #[derive(Clone, Copy, Debug, PartialEq)]
        #[repr(C, align($al))]
        pub struct $name(pub [$t; $n]);

        impl Default for $name {
            #[inline(always)]
            fn default() -> Self {
                $name([0.0; $n])
            }
        }

        impl $name {
            #[inline(always)]
            fn map2(self, o: Self, f: impl Fn($t, $t) -> $t) -> Self {
                let mut r = [0.0; $n];
                for i in 0..$n {
                    r[i] = f(self.0[i], o.0[i]);
                }
                $name(r)
            }
            #[inline(always)]
            fn map1(self, f: impl Fn($t) -> $t) -> Self {
                let mut r = [0.0; $n];
                for i in 0..$n {
                    r[i] = f(self.0[i]);
                }
                $name(r)
            }
        }

        impl Add for $name {
            type Output = Self;
            #[inline(always)]
            fn add(self, o: Self) -> Self {
                self.map2(o, |a, b| a + b)
            }
        }
        // endregion
        impl Sub for $name {
            type Output = Self;
            #[inline(always)]
            fn sub(self, o: Self) -> Self {
                self.map2(o, |a, b| a - b)
            }
        }
        impl Mul for $name {
            type Output = Self;
            #[inline(always)]
            fn mul(self, o: Self) -> Self {
                self.map2(o, |a, b| a * b)
            }
        }
        impl Div for $name {
            type Output = Self;
            #[inline(always)]
            fn div(self, o: Self) -> Self {
                self.map2(o, |a, b| a / b)
            }
        }
        impl Neg for $name {
            type Output = Self;
            #[inline(always)]
            fn neg(self) -> Self {
                self.map1(|a| -a)
            }
        }
        impl AddAssign for $name {
            #[inline(always)]
            fn add_assign(&mut self, o: Self) {
                *self = *self + o;
            }
        }
        impl SubAssign for $name {
            #[inline(always)]
            fn sub_assign(&mut self, o: Self) {
                *self = *self - o;
            }
        }
        impl MulAssign for $name {
            #[inline(always)]
            fn mul_assign(&mut self, o: Self) {
                *self = *self * o;
            }
        }

        impl Real for $name {
            pipeline_entry_points!(simd);
            type Scalar = $t;
            type Mask = $m;
            const LS_ROUNDOFF: f64 = $ls;
            const LANES: usize = $n;
            const NAME: &'static str = $label;
            #[inline(always)]
            fn splat(x: f64) -> Self {
                $name([x as $t; $n])
            }
            #[inline(always)]
            fn lane(self, i: usize) -> $t {
                self.0[i]
            }
            #[inline(always)]
            fn set_lane(&mut self, i: usize, x: $t) {
                self.0[i] = x;
            }
            #[inline(always)]
            fn set_lane_f64(&mut self, i: usize, x: f64) {
                self.0[i] = x as $t;
            }
            #[inline(always)]
            fn from_f64_lanes(f: impl Fn(usize) -> f64) -> Self {
                let mut r = [0.0; $n];
                for (i, x) in r.iter_mut().enumerate() {
                    *x = f(i) as $t;
                }
                $name(r)
            }
            #[inline(always)]
            fn sqrt(self) -> Self {
                self.map1(|a| a.sqrt())
            }
            #[inline(always)]
            fn abs(self) -> Self {
                self.map1(|a| a.abs())
            }
            #[inline(always)]
            fn min(self, o: Self) -> Self {
                self.map2(o, |a, b| if a < b { a } else { b })
            }
            #[inline(always)]
            fn max(self, o: Self) -> Self {
                self.map2(o, |a, b| if a > b { a } else { b })
            }
            #[inline(always)]
            fn sin_cos(self) -> (Self, Self) {
                $sc(self)
            }
            #[inline(always)]
            fn select_gt(self, o: Self, a: Self, b: Self) -> Self {
                let mut r = [0.0; $n];
                for i in 0..$n {
                    r[i] = if self.0[i] > o.0[i] { a.0[i] } else { b.0[i] };
                }
                $name(r)
            }
            #[inline(always)]
            fn select_lt(self, o: Self, a: Self, b: Self) -> Self {
                let mut r = [0.0; $n];
                for i in 0..$n {
                    r[i] = if self.0[i] < o.0[i] { a.0[i] } else { b.0[i] };
                }
                $name(r)
            }
            #[inline(always)]
            fn is_finite_lanes(self) -> [bool; 64] {
                let mut r = [true; 64];
                for i in 0..$n {
                    r[i] = self.0[i].is_finite();
                }
                r
            }
            #[inline(always)]
            #[allow(clippy::neg_cmp_op_on_partial_ord)]
            fn bad(self) -> $m {
                // one "not less-or-equal" compare per lane: true for NaN too
                let mut m = [0; $n];
                for i in 0..$n {
                    m[i] = -((!(self.0[i].abs() <= MAXVAL as $t)) as $i);
                }
                $m(m)
            }
            #[inline(always)]
            fn lt_mask(self, o: Self) -> $m {
                let mut m = [0; $n];
                for i in 0..$n {
                    m[i] = -((self.0[i] < o.0[i]) as $i);
                }
                $m(m)
            }
            #[inline(always)]
            fn le_mask(self, o: Self) -> $m {
                let mut m = [0; $n];
                for i in 0..$n {
                    m[i] = -((self.0[i] <= o.0[i]) as $i);
                }
                $m(m)
            }
            #[inline(always)]
            fn eq_mask(self, o: Self) -> $m {
                let mut m = [0; $n];
                for i in 0..$n {
                    m[i] = -((self.0[i] == o.0[i]) as $i);
                }
                $m(m)
            }
            #[inline(always)]
            fn blend(mask: $m, a: Self, b: Self) -> Self {
                // bitwise select: (a & m) | (b & !m), one instruction
                let mut r = [0.0; $n];
                for i in 0..$n {
                    let (x, y) = (a.0[i].to_bits(), b.0[i].to_bits());
                    let m = mask.0[i] as $u;
                    r[i] = <$t>::from_bits((x & m) | (y & !m));
                }
                $name(r)
            }
        }
    };
}

lane_type!(
    F32x16,
    f32,
    16,
    64,
    M32x16,
    i32,
    u32,
    "f32x16",
    sin_cos_f32,
    <f32 as Real>::LS_ROUNDOFF,
    "16 `f32` worlds in one value (`[f32; 16]`, 64-byte aligned: one AVX-512 register)."
);
lane_type!(
    F64x8,
    f64,
    8,
    64,
    M64x8,
    i64,
    u64,
    "f64x8",
    sin_cos_f64,
    <f64 as Real>::LS_ROUNDOFF,
    "8 `f64` worlds in one value (`[f64; 8]`, 64-byte aligned: one AVX-512 register)."
);
lane_type!(
    F32x32,
    f32,
    32,
    64,
    M32x32,
    i32,
    u32,
    "f32x32",
    sin_cos_f32,
    <f32 as Real>::LS_ROUNDOFF,
    "32 `f32` worlds in one value (`[f32; 32]`, 64-byte aligned: two AVX-512 registers)."
);

/// `round(x)` to the nearest integer (ties to even) for |x| < 2^(p-2), as
/// `(x + 1.5 * 2^(p-1)) - 1.5 * 2^(p-1)`: plain IEEE additions.
#[inline(always)]
fn round_magic<R: Real>(x: R, magic: f64) -> R {
    let m = R::splat(magic);
    (x + m) - m
}

/// `floor(x)` for |x| < 2^(p-2) from `round_magic` and one comparison.
#[inline(always)]
fn floor_magic<R: Real>(x: R, magic: f64) -> R {
    let r = round_magic(x, magic);
    r.select_gt(x, r - R::splat(1.0), r)
}

/// Quadrant fix-up shared by both precisions: `q = n mod 4` of
/// `x = n pi/2 + r`, `(s, c) = (sin r, cos r)`.
#[inline(always)]
fn quadrant<R: Real>(n: R, s: R, c: R, magic: f64) -> (R, R) {
    let four = R::splat(4.0);
    let q = n - four * floor_magic(n * R::splat(0.25), magic);
    let half = q * R::splat(0.5);
    let odd = q - R::splat(2.0) * floor_magic(half, magic);
    let (h, one5, two5) = (R::splat(0.5), R::splat(1.5), R::splat(2.5));
    let sin = odd.select_gt(h, c, s);
    let cos = odd.select_gt(h, s, c);
    let sin = q.select_gt(one5, -sin, sin);
    let cos = q.select_gt(h, q.select_gt(two5, cos, -cos), cos);
    (sin, cos)
}

const MAGIC_F64: f64 = 6755399441055744.0; // 1.5 * 2^52
const MAGIC_F32: f64 = 12582912.0; // 1.5 * 2^23

/// `(sin x, cos x)` in double precision from +, -, *, comparisons only:
/// Cody-Waite reduction by pi/2 in three parts (fdlibm's `pio2_1`,
/// `pio2_2`, `pio2_2t`), fdlibm's minimax kernels on [-pi/4, pi/4].
/// About 1 ulp for |x| < 1e5; NaN/inf give NaN.
#[inline(always)]
#[allow(clippy::excessive_precision)]
pub fn sin_cos_f64<R: Real>(x: R) -> (R, R) {
    const FRAC_2_PI: f64 = core::f64::consts::FRAC_2_PI;
    const P1: f64 = 1.57079632673412561417e+00;
    const P2: f64 = 6.07710050630396597660e-11;
    const P2T: f64 = 2.02226624879595063154e-21;
    const S1: f64 = -1.66666666666666324348e-01;
    const S2: f64 = 8.33333333332248946124e-03;
    const S3: f64 = -1.98412698298579493134e-04;
    const S4: f64 = 2.75573137070700676789e-06;
    const S5: f64 = -2.50507602534068634195e-08;
    const S6: f64 = 1.58969099521155010221e-10;
    const C1: f64 = 4.16666666666666019037e-02;
    const C2: f64 = -1.38888888888741095749e-03;
    const C3: f64 = 2.48015872894767294178e-05;
    const C4: f64 = -2.75573143513906633035e-07;
    const C5: f64 = 2.08757232129817482790e-09;
    const C6: f64 = -1.13596475577881948265e-11;
    let sp = R::splat;
    let n = round_magic(x * sp(FRAC_2_PI), MAGIC_F64);
    let r = ((x - n * sp(P1)) - n * sp(P2)) - n * sp(P2T);
    let z = r * r;
    let ps = sp(S2) + z * (sp(S3) + z * (sp(S4) + z * (sp(S5) + z * sp(S6))));
    let s = r + (z * r) * (sp(S1) + z * ps);
    let pc = z * (sp(C1) + z * (sp(C2) + z * (sp(C3) + z * (sp(C4) + z * (sp(C5) + z * sp(C6))))));
    let hz = sp(0.5) * z;
    let w = sp(1.0) - hz;
    let c = w + (((sp(1.0) - w) - hz) + z * pc);
    quadrant(n, s, c, MAGIC_F64)
}

/// `(sin x, cos x)` in single precision from +, -, *, comparisons only:
/// Cody-Waite reduction by pi/2 in three parts, Cephes' `sinf`/`cosf`
/// minimax polynomials on [-pi/4, pi/4]. About 1-2 ulp for |x| < 1e3.
#[inline(always)]
#[allow(clippy::excessive_precision)]
pub fn sin_cos_f32<R: Real>(x: R) -> (R, R) {
    const FRAC_2_PI: f64 = core::f64::consts::FRAC_2_PI;
    const P1: f64 = 1.5703125;
    const P2: f64 = 4.837512969970703125e-4;
    const P3: f64 = 7.549_79e-8;
    let sp = R::splat;
    let n = round_magic(x * sp(FRAC_2_PI), MAGIC_F32);
    let r = ((x - n * sp(P1)) - n * sp(P2)) - n * sp(P3);
    let z = r * r;
    let s = ((sp(-1.951_529_6e-4) * z + sp(8.332_161e-3)) * z - sp(1.666_665_5e-1)) * z * r + r;
    let c = ((sp(2.443_315_7e-5) * z - sp(1.388_731_6e-3)) * z + sp(4.166_664_6e-2)) * z * z
        - sp(0.5) * z
        + sp(1.0);
    quadrant(n, s, c, MAGIC_F32)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn xs() -> Vec<f64> {
        let mut v = vec![0.0, -0.0, 1e-300, 1e-8, 0.5, 1.0, -1.0, 3.0, 100.0, -250.5];
        for k in -40..=40 {
            v.push(k as f64 * std::f64::consts::FRAC_PI_4);
            v.push(k as f64 * 0.37 + 0.011);
        }
        v
    }

    #[test]
    fn sin_cos_f64_is_accurate() {
        for x in xs() {
            let (s, c) = x.sin_cos();
            let (rs, rc) = (x.sin(), x.cos());
            // within 2 ulp of |1| scale (absolute 4.5e-16 for |result| <= 1)
            let tol = |r: f64| 2.0 * f64::EPSILON * r.abs() + 1e-300;
            assert!((s - rs).abs() <= tol(rs), "sin({x}) = {s} vs {rs}");
            assert!((c - rc).abs() <= tol(rc), "cos({x}) = {c} vs {rc}");
        }
        let (s, c) = 0.0f64.sin_cos();
        assert_eq!((s, c), (0.0, 1.0));
    }

    #[test]
    fn sin_cos_f32_is_accurate() {
        for x in xs() {
            let xf = x as f32;
            let (s, c) = Real::sin_cos(xf);
            let (rs, rc) = ((xf as f64).sin(), (xf as f64).cos());
            assert!((s as f64 - rs).abs() < 2.5e-7, "sin({xf}) = {s} vs {rs}");
            assert!((c as f64 - rc).abs() < 2.5e-7, "cos({xf}) = {c} vs {rc}");
        }
    }

    #[test]
    fn lanes_match_scalars_bitwise() {
        let v = xs();
        for chunk in v.chunks(16) {
            let x32 = F32x16::from_f64_lanes(|i| chunk.get(i).copied().unwrap_or(0.25));
            let x64 = F64x8::from_f64_lanes(|i| chunk.get(i).copied().unwrap_or(0.25));
            let (s32, c32) = x32.sin_cos();
            let (s64, c64) = x64.sin_cos();
            for i in 0..16 {
                let (s, c) = Real::sin_cos(x32.0[i]);
                assert_eq!(s.to_bits(), s32.0[i].to_bits());
                assert_eq!(c.to_bits(), c32.0[i].to_bits());
            }
            for i in 0..8 {
                let (s, c) = Real::sin_cos(x64.0[i]);
                assert_eq!(s.to_bits(), s64.0[i].to_bits());
                assert_eq!(c.to_bits(), c64.0[i].to_bits());
            }
        }
        // F32x32: sin_cos, a masked blend and the mask bits of all 32 lanes
        for chunk in v.chunks(32) {
            let x = F32x32::from_f64_lanes(|i| chunk.get(i).copied().unwrap_or(0.25));
            let (s32, c32) = x.sin_cos();
            let m = x.lt_mask(F32x32::splat(0.0));
            let bl = F32x32::blend(m, s32, c32);
            assert_eq!(M32x32::from_bits(m.bits()), m);
            for i in 0..32 {
                let (s, c) = Real::sin_cos(x.0[i]);
                assert_eq!(s.to_bits(), s32.0[i].to_bits());
                assert_eq!(c.to_bits(), c32.0[i].to_bits());
                let want = if x.0[i] < 0.0 { s } else { c };
                assert_eq!(want.to_bits(), bl.0[i].to_bits());
                assert_eq!((m.bits() >> i) & 1 == 1, x.0[i] < 0.0);
            }
        }
    }

    #[test]
    fn nan_and_bad() {
        let (s, c) = Real::sin_cos(f64::NAN);
        assert!(s.is_nan() && c.is_nan());
        let (s, c) = Real::sin_cos(f64::INFINITY);
        assert!(s.is_nan() && c.is_nan());
        let mut x = F32x16::splat(1.0);
        x.0[3] = f32::NAN;
        x.0[5] = 2e10;
        assert_eq!(x.bad_mask(), (1 << 3) | (1 << 5));
        let f = x.is_finite_lanes();
        assert!(!f[3] && f[5] && f[0]);
        assert_eq!(1.0f64.bad_mask(), 0);
        assert_eq!(f64::NAN.bad_mask(), 1);
        // min/max/select follow the documented NaN rule
        assert_eq!(Real::min(f64::NAN, 1.0), 1.0);
        assert_eq!(Real::max(2.0f64, 1.0), 2.0);
        assert_eq!(3.0f64.select_lt(1.0, 5.0, 6.0), 6.0);
    }

    /// Lane masks: every comparison, blend and mask operation of the lane
    /// types agrees lane by lane with the scalar type's (NaN, signed zeros
    /// and infinities included), and `bits`/`from_bits` round-trip.
    #[test]
    fn lane_masks_match_scalars() {
        let vals = [
            0.0,
            -0.0,
            1.0,
            -1.0,
            0.5,
            2.5e-8,
            f64::NAN,
            f64::INFINITY,
            -f64::INFINITY,
            3.0,
            -3.0,
            1e300,
            7.0,
            -0.25,
            0.25,
            1.0,
        ];
        let a32 = F32x16::from_f64_lanes(|i| vals[i]);
        let b32 = F32x16::from_f64_lanes(|i| vals[(i * 7 + 3) % 16]);
        let a64 = F64x8::from_f64_lanes(|i| vals[i]);
        let b64 = F64x8::from_f64_lanes(|i| vals[(i * 7 + 3) % 16]);
        let pairs32 = [
            (a32.lt_mask(b32), 0),
            (a32.le_mask(b32), 1),
            (a32.eq_mask(b32), 2),
            (a32.gt_mask(b32), 3),
            (a32.ge_mask(b32), 4),
            (a32.bad(), 5),
        ];
        for (m, k) in pairs32 {
            let bits = m.bits();
            assert_eq!(M32x16::from_bits(bits), m);
            for i in 0..16 {
                let (x, y) = (a32.0[i], b32.0[i]);
                let want = match k {
                    0 => x.lt_mask(y),
                    1 => x.le_mask(y),
                    2 => x.eq_mask(y),
                    3 => x.gt_mask(y),
                    4 => x.ge_mask(y),
                    _ => x.bad(),
                };
                assert_eq!((bits >> i) & 1 != 0, want, "f32 op {k} lane {i}");
                assert!(m.0[i] == 0 || m.0[i] == -1);
                let bl = F32x16::blend(m, a32, b32).0[i];
                assert_eq!(bl.to_bits(), f32::blend(want, x, y).to_bits());
            }
        }
        for (m, k) in [(a64.lt_mask(b64), 0), (a64.eq_mask(b64), 2), (a64.bad(), 5)] {
            let bits = m.bits();
            assert_eq!(M64x8::from_bits(bits), m);
            for i in 0..8 {
                let (x, y) = (a64.0[i], b64.0[i]);
                let want = match k {
                    0 => x.lt_mask(y),
                    2 => x.eq_mask(y),
                    _ => x.bad(),
                };
                assert_eq!((bits >> i) & 1 != 0, want, "f64 op {k} lane {i}");
                let bl = F64x8::blend(m, a64, b64).0[i];
                assert_eq!(bl.to_bits(), f64::blend(want, x, y).to_bits());
            }
        }
        let (p, q) = (
            M32x16::from_bits(0b1010_1100),
            M32x16::from_bits(0b0110_0101),
        );
        assert_eq!((p & q).bits(), 0b0010_0100);
        assert_eq!((p | q).bits(), 0b1110_1101);
        assert_eq!((!p).bits(), 0xffff & !0b1010_1100);
        assert!(p.any() && !M32x16::NONE.any() && M32x16::NONE.none());
        assert_eq!(M32x16::ALL.bits(), 0xffff);
        assert_eq!(M64x8::ALL.bits(), 0xff);
    }
}
