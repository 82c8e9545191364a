//! CPU-time measurement for benchmarks on shared machines.

/// Seconds of CPU time consumed so far by every thread of this process
/// (`CLOCK_PROCESS_CPUTIME_ID`, nanosecond resolution), or `None` where the
/// platform does not provide it. Unlike wall time it does not grow while
/// other processes hold the cores, so `work / cpu seconds` estimates the
/// speed on idle cores (with several threads it includes rayon's idle
/// spinning, so it is conservative).
pub fn process_cpu_seconds() -> Option<f64> {
    #[cfg(unix)]
    {
        let mut ts = libc::timespec {
            tv_sec: 0,
            tv_nsec: 0,
        };
        // SAFETY: `ts` is a valid, writable timespec; the clock id is a
        // constant the C library defines.
        let rc = unsafe { libc::clock_gettime(libc::CLOCK_PROCESS_CPUTIME_ID, &mut ts) };
        (rc == 0).then_some(ts.tv_sec as f64 + ts.tv_nsec as f64 * 1e-9)
    }
    #[cfg(not(unix))]
    {
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cpu_time_advances_with_work() {
        let a = process_cpu_seconds().unwrap();
        let mut x = 0u64;
        for i in 0..20_000_000u64 {
            x = x.wrapping_mul(6364136223846793005).wrapping_add(i);
        }
        std::hint::black_box(x);
        let b = process_cpu_seconds().unwrap();
        assert!(b > a, "{a} {b}");
    }
}
