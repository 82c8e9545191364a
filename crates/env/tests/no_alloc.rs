//! The hot loop allocates nothing: `step` (with autoresets, several chunks,
//! two rayon threads) and `uniform_actions` make no heap allocation.

use horde_env::random::uniform_actions;
use horde_env::{make, EnvConfig, Key, Precision};
use horde_physics::testing::CountingAlloc;

#[global_allocator]
static GLOBAL: CountingAlloc = CountingAlloc::new();

/// Allocations made by 200 steps of a 1000-env batch of `task` (after 200
/// warm-up steps) in a pool of `threads` workers.
fn allocs_per_200_steps(task: &str, threads: usize, precision: Precision) -> usize {
    allocs_per_steps(task, threads, precision, 1000, 200, 1000)
}

/// Allocations made by `steps` steps of an `n`-env batch of `task` (after
/// `steps` warm-up steps), with at least `min_ended` episodes ending in them.
fn allocs_per_steps(
    task: &str,
    threads: usize,
    precision: Precision,
    n: usize,
    steps: u32,
    min_ended: usize,
) -> usize {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    pool.install(|| {
        let mut env = make(
            task,
            &EnvConfig {
                num_envs: n,
                precision,
                first_env: 0,
            },
        )
        .unwrap();
        env.reset(Key::from_seed(1));
        let mut actions = vec![0.0f32; n * env.act_dim()];
        let mut ended = 0;
        for t in 0..steps {
            uniform_actions(Key::from_seed(2), t as u64, &mut actions);
            env.step(&actions);
        }
        GLOBAL.start();
        for t in steps..2 * steps {
            uniform_actions(Key::from_seed(2), t as u64, &mut actions);
            let v = env.step(&actions);
            ended += v.episode_length.iter().filter(|&&l| l > 0).count();
        }
        let allocs = GLOBAL.stop();
        assert!(ended >= min_ended, "autoresets happened: {ended}");
        allocs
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
    // The contact tasks: collisions and contact rows, the kept state, Ant's
    // cfrc_ext (mj_rnePostConstraint) and forward passes at reset (Hopper
    // falls often).
    for (task, steps, min_ended) in [("hopper", 40, 100), ("ant", 10, 0)] {
        for precision in [Precision::F32, Precision::F64] {
            let a = allocs_per_steps(task, 1, precision, 1000, steps, min_ended);
            assert_eq!(a, 0, "{task} {precision:?}");
        }
    }
}
