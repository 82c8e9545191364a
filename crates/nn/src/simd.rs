//! Runtime dispatch of the elementwise kernels to the widest available
//! vector ISA. The kernels are written with plain `+ - * /` (never fused
//! multiply-add except through [`crate::tanh::MulAdd`], which is exact on
//! every level; never reassociated), so every ISA gives the same bits.

use std::sync::OnceLock;

/// Instruction-set levels the kernels are compiled for.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(not(target_arch = "x86_64"), allow(dead_code))]
pub(crate) enum Level {
    /// Baseline target (SSE2 on x86-64).
    Base,
    /// AVX2 (256-bit vectors).
    #[cfg(target_arch = "x86_64")]
    Avx2,
    /// AVX-512F (512-bit vectors).
    #[cfg(target_arch = "x86_64")]
    Avx512,
}

/// The level of this CPU, detected once.
#[inline]
#[cfg_attr(not(target_arch = "x86_64"), allow(dead_code))]
pub(crate) fn level() -> Level {
    static LEVEL: OnceLock<Level> = OnceLock::new();
    *LEVEL.get_or_init(|| {
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx512f")
                && std::arch::is_x86_feature_detected!("fma")
            {
                return Level::Avx512;
            }
            if std::arch::is_x86_feature_detected!("avx2")
                && std::arch::is_x86_feature_detected!("fma")
            {
                return Level::Avx2;
            }
        }
        Level::Base
    })
}

/// Defines `pub(crate) fn $name(args)` that runs the `#[inline(always)]`
/// function `$body::<M: MulAdd>(args)` compiled for the CPU's best level,
/// with hardware FMA where the level has it and [`crate::tanh::Baseline`]
/// otherwise.
macro_rules! multiversion {
    ($(#[$meta:meta])* fn $name:ident => $body:ident ($($arg:ident : $ty:ty),* $(,)?)) => {
        $(#[$meta])*
        pub(crate) fn $name($($arg: $ty),*) {
            #[cfg(target_arch = "x86_64")]
            {
                #[target_feature(enable = "avx512f,fma")]
                unsafe fn avx512($($arg: $ty),*) {
                    $body::<$crate::tanh::Hw>($($arg),*)
                }
                #[target_feature(enable = "avx2,fma")]
                unsafe fn avx2($($arg: $ty),*) {
                    $body::<$crate::tanh::Hw>($($arg),*)
                }
                match $crate::simd::level() {
                    // SAFETY: the level was detected at run time on this CPU.
                    $crate::simd::Level::Avx512 => return unsafe { avx512($($arg),*) },
                    // SAFETY: as above.
                    $crate::simd::Level::Avx2 => return unsafe { avx2($($arg),*) },
                    $crate::simd::Level::Base => {}
                }
            }
            $body::<$crate::tanh::Baseline>($($arg),*)
        }
    };
}
pub(crate) use multiversion;
