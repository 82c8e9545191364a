//! The hot loop allocates nothing: `step` (with autoresets, several chunks,
//! two rayon threads) and `uniform_actions` make no heap allocation.

use horde_env::random::uniform_actions;
use horde_env::{make, EnvConfig, Key, Precision};
use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

struct Counting;

static COUNTING: AtomicBool = AtomicBool::new(false);
static ALLOCS: AtomicUsize = AtomicUsize::new(0);

// SAFETY: forwards to the system allocator, only counting calls.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        if COUNTING.load(Ordering::Relaxed) {
            ALLOCS.fetch_add(1, Ordering::Relaxed);
        }
        System.alloc(layout)
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        System.dealloc(ptr, layout)
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        if COUNTING.load(Ordering::Relaxed) {
            ALLOCS.fetch_add(1, Ordering::Relaxed);
        }
        System.realloc(ptr, layout, new_size)
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

/// Allocations made by 200 steps of a 1000-env batch of `task` (after 200
/// warm-up steps) in a pool of `threads` workers.
fn allocs_per_200_steps(task: &str, threads: usize, precision: Precision) -> usize {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    pool.install(|| {
        // 1000 envs: several chunks of blocks, a partial last block.
        let n = 1000;
        let mut env = make(
            task,
            &EnvConfig {
                num_envs: n,
                precision,
            },
        )
        .unwrap();
        env.reset(Key::from_seed(1));
        let mut actions = vec![0.0f32; n * env.act_dim()];
        let mut ended = 0;
        for t in 0..200 {
            uniform_actions(Key::from_seed(2), t, &mut actions);
            env.step(&actions);
        }
        ALLOCS.store(0, Ordering::SeqCst);
        COUNTING.store(true, Ordering::SeqCst);
        for t in 200..400 {
            uniform_actions(Key::from_seed(2), t, &mut actions);
            let v = env.step(&actions);
            ended += v.episode_length.iter().filter(|&&l| l > 0).count();
        }
        COUNTING.store(false, Ordering::SeqCst);
        assert!(ended > 1000, "autoresets happened: {ended}");
        ALLOCS.load(Ordering::SeqCst)
    })
}

#[test]
fn step_does_not_allocate() {
    // One test function: the counter is global to the process.
    for precision in [Precision::F32, Precision::F64] {
        // One worker runs exactly the chunked code path (every chunk a
        // rayon task): strictly no allocation.
        assert_eq!(
            allocs_per_200_steps("cartpole", 1, precision),
            0,
            "{precision:?}"
        );
        // With two workers, rayon's work stealing may (rarely) allocate in
        // crossbeam's epoch-based reclamation; nothing per step.
        let a = allocs_per_200_steps("cartpole", 2, precision);
        assert!(a <= 10, "{precision:?}: {a} allocations");
    }
    // The Gymnasium tasks: reward terms, forward passes at reset, rejection
    // sampling in Reacher's reset (episodes of 50 steps).
    for task in ["inverted_pendulum", "inverted_double_pendulum", "reacher"] {
        assert_eq!(allocs_per_200_steps(task, 1, Precision::F32), 0, "{task}");
    }
}
