//! Run-time choice of the instruction set.
//!
//! The whole step is generic, `#[inline(always)]` code. [`dispatch`] calls a
//! [`Kernel`]'s `run` from inside a function compiled with
//! `#[target_feature(enable = ...)]` for the best instruction set the CPU
//! has (AVX-512, AVX2, or the x86-64 baseline), so the inlined step is
//! vectorised for that instruction set; nothing depends on
//! `-C target-cpu=native`. Because no operation is fused or reassociated,
//! every instruction set gives bitwise identical results.

use std::sync::atomic::{AtomicU8, Ordering};

/// Instruction set a kernel is compiled for.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Isa {
    /// AVX-512 (F, BW, DQ, VL) on x86-64: 512-bit vectors.
    Avx512,
    /// AVX2 on x86-64: 256-bit vectors.
    Avx2,
    /// The target's baseline (SSE2 on x86-64): 128-bit vectors.
    Baseline,
}

impl Isa {
    /// Lower-case name (`"avx512"`, `"avx2"`, `"baseline"`).
    pub fn as_str(self) -> &'static str {
        match self {
            Isa::Avx512 => "avx512",
            Isa::Avx2 => "avx2",
            Isa::Baseline => "baseline",
        }
    }

    /// Whether this CPU can run code compiled for `self`.
    pub fn available(self) -> bool {
        match self {
            Isa::Baseline => true,
            #[cfg(target_arch = "x86_64")]
            Isa::Avx2 => std::arch::is_x86_feature_detected!("avx2"),
            #[cfg(target_arch = "x86_64")]
            Isa::Avx512 => {
                std::arch::is_x86_feature_detected!("avx512f")
                    && std::arch::is_x86_feature_detected!("avx512bw")
                    && std::arch::is_x86_feature_detected!("avx512dq")
                    && std::arch::is_x86_feature_detected!("avx512vl")
            }
            #[cfg(not(target_arch = "x86_64"))]
            _ => false,
        }
    }
}

static DETECTED: AtomicU8 = AtomicU8::new(0);

/// Whether `f32` batches run faster in [`crate::F32x32`] lanes than in
/// [`crate::F32x16`] on this CPU: with AVX-512 (a value in two registers),
/// not below it (four AVX2 registers per value, not measured to pay). The
/// bits are the same in either (the solver's lane rule); only the speed
/// differs: per-block costs (loop control, row and dof indices) are shared
/// by twice the worlds. Measured in the README.
pub fn wide_f32() -> bool {
    detect() == Isa::Avx512
}

/// The best instruction set of this CPU (cpuid, cached after the first call).
pub fn detect() -> Isa {
    match DETECTED.load(Ordering::Relaxed) {
        1 => Isa::Avx512,
        2 => Isa::Avx2,
        3 => Isa::Baseline,
        _ => {
            let isa = [Isa::Avx512, Isa::Avx2]
                .into_iter()
                .find(|i| i.available())
                .unwrap_or(Isa::Baseline);
            let code = match isa {
                Isa::Avx512 => 1,
                Isa::Avx2 => 2,
                Isa::Baseline => 3,
            };
            DETECTED.store(code, Ordering::Relaxed);
            isa
        }
    }
}

/// A piece of work whose `run` is `#[inline(always)]` generic code, so that
/// it is compiled again inside each of [`dispatch`]'s target-feature
/// wrappers.
pub trait Kernel {
    /// What `run` returns.
    type Output;
    /// Does the work. Implementations should be `#[inline(always)]`.
    fn run(self) -> Self::Output;
}

/// Runs `k` inside a `#[target_feature]`-compiled function for the best
/// available instruction set ([`detect`]).
#[inline]
pub fn dispatch<K: Kernel>(k: K) -> K::Output {
    dispatch_with(detect(), k)
}

// region: dispatch
/// Runs `k` compiled for `isa`, or for the best available instruction set
/// below it if this CPU lacks `isa` (so it never executes unsupported
/// instructions). Results are bitwise the same for every `isa`.
#[inline]
pub fn dispatch_with<K: Kernel>(isa: Isa, k: K) -> K::Output {
    #[cfg(target_arch = "x86_64")]
    {
        let best = detect();
        let isa = match (isa, best) {
            (Isa::Avx512, Isa::Avx512) => Isa::Avx512,
            (Isa::Avx512 | Isa::Avx2, Isa::Avx512 | Isa::Avx2) => Isa::Avx2,
            _ => Isa::Baseline,
        };
        match isa {
            // SAFETY: `detect` confirmed the CPU supports these features.
            Isa::Avx512 => unsafe { run_avx512(k) },
            // SAFETY: as above.
            Isa::Avx2 => unsafe { run_avx2(k) },
            Isa::Baseline => k.run(),
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        let _ = isa;
        k.run()
    }
}
// endregion

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512bw,avx512dq,avx512vl,avx2,avx,sse4.2,popcnt")]
unsafe fn run_avx512<K: Kernel>(k: K) -> K::Output {
    k.run()
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,avx,sse4.2,popcnt")]
unsafe fn run_avx2<K: Kernel>(k: K) -> K::Output {
    k.run()
}

#[cfg(test)]
mod tests {
    use super::*;

    struct Sum(Vec<f32>);
    impl Kernel for Sum {
        type Output = f32;
        #[inline(always)]
        fn run(self) -> f32 {
            self.0.iter().fold(0.0, |a, &b| a + b * 0.5)
        }
    }

    #[test]
    fn every_isa_gives_the_same_result() {
        let v: Vec<f32> = (0..1000).map(|i| (i as f32).sqrt()).collect();
        let r = Sum(v.clone()).run();
        for isa in [Isa::Avx512, Isa::Avx2, Isa::Baseline] {
            assert_eq!(dispatch_with(isa, Sum(v.clone())).to_bits(), r.to_bits());
        }
        assert_eq!(dispatch(Sum(v)).to_bits(), r.to_bits());
        assert!(detect().available());
        assert!(!Isa::Baseline.as_str().is_empty());
    }
}
