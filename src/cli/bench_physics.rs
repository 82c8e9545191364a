//! `horde bench physics`: physics steps per second vs number of worlds,
//! all worlds stepped by the batched engine with random controls.

use anyhow::Context;
use horde_env::timing::process_cpu_seconds;
use horde_physics::count::flops_per_step;
use horde_physics::spatial::normalize4;
use horde_physics::{
    simd, step_batch_with, Block, Data, F32x16, F32x32, F64x8, JointType, Mask, Model, Real,
};
use std::path::PathBuf;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Instant;

/// Float precision of the engine.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum Precision {
    /// f32 lanes (F32x32 with AVX-512, else F32x16)
    F32,
    /// f64 lanes (F64x8)
    F64,
}

/// Physics steps per second vs number of worlds.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// MJCF model [default: the cartpole shipped in the binary, the same as
    /// assets/models/cartpole.xml].
    #[arg(long)]
    pub model: Option<PathBuf>,
    /// Comma-separated numbers of worlds.
    #[arg(long, value_delimiter = ',', default_value = "16,256,4096,65536")]
    pub num_envs: Vec<usize>,
    /// Timed physics steps of every world per size.
    #[arg(long, default_value_t = 1000)]
    pub steps: usize,
    /// Untimed steps of every world before timing.
    #[arg(long, default_value_t = 50)]
    pub warmup: usize,
    /// Timed runs per size, each from the same initial states (warm-up
    /// included); the fastest is reported, as
    /// `../shared/reference/bench_mujoco.py` reports the fastest of its
    /// `--repeats`. The first run also gathers the solver statistics.
    #[arg(long, default_value_t = 3)]
    pub repeats: usize,
    /// Engine precision.
    #[arg(long, value_enum, default_value = "f32")]
    pub precision: Precision,
    /// Worker threads (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Seed of the random controls.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Print one JSON object instead of a table.
    #[arg(long)]
    pub json: bool,
}

/// One measured size.
#[derive(Debug, serde::Serialize)]
pub struct Row {
    /// Number of worlds.
    pub num_envs: usize,
    /// Timed steps of every world.
    pub steps: usize,
    /// Wall seconds of the timed steps (the fastest of the runs).
    pub seconds: f64,
    /// Wall seconds of the timed steps of every run, in order.
    pub seconds_runs: Vec<f64>,
    /// Physics steps (worlds x steps) per second.
    pub steps_per_sec: f64,
    /// Nanoseconds per physics step (all threads together).
    pub ns_per_step: f64,
    /// Achieved GFLOP/s (flops_per_step x steps_per_sec).
    pub gflops: f64,
    /// CPU seconds (all threads) of the timed steps, from
    /// `CLOCK_PROCESS_CPUTIME_ID` (absent where unsupported).
    pub cpu_seconds: Option<f64>,
    /// Physics steps per CPU second: the throughput per fully used core,
    /// insensitive to other processes sharing the machine.
    pub steps_per_cpu_sec: Option<f64>,
    /// Worlds that diverged.
    pub diverged: usize,
    /// constraint solver statistics per world and step, measured over the
    /// first run's timed steps (every run takes the same steps, bit for
    /// bit; the other runs time the step alone); all zero for a model
    /// without constraint rows
    pub solver: SolverStats,
}

/// Constraint solver statistics of a bench row.
#[derive(Debug, serde::Serialize)]
pub struct SolverStats {
    /// mean Newton iterations per world and step (summed over islands and
    /// RK4 stages)
    pub iterations_mean: f64,
    /// most Newton iterations of a world in one step
    pub iterations_max: u32,
    /// mean constraint rows present per world (at the state before a step)
    pub rows_mean: f64,
    /// mean rows present in at least one lane of a block: the rows a SIMD
    /// block works on (a row absent from every lane is skipped)
    pub block_rows_mean: f64,
    /// mean of a block's most iterations of one lane per step: what the
    /// lockstep block pays (compare `iterations_mean`)
    pub block_iterations_mean: f64,
    /// possible constraint rows of the model (joint rows and every contact
    /// slot's rows)
    pub rows_possible: usize,
}

/// The whole benchmark.
#[derive(Debug, serde::Serialize)]
pub struct Report {
    /// Model file.
    pub model: String,
    /// `f32` or `f64`.
    pub precision: String,
    /// Lane type of the engine.
    pub lanes: String,
    /// Instruction set the kernels run with.
    pub isa: String,
    /// Worker threads.
    pub threads: usize,
    /// Floating-point operations of one physics step of one world (counted).
    pub flops_per_step: u64,
    /// Controls: what the worlds are driven with.
    pub controls: String,
    /// One row per size.
    pub rows: Vec<Row>,
}

/// One block's solver statistics over the first run's timed steps, in a cache line of
/// its own: sums of the lanes' iterations, of the rows present in each
/// lane, of the rows present in some lane, of the block's most iterations,
/// of the lanes and of the steps; and a lane's most iterations in a step.
#[derive(Default)]
#[repr(align(64))]
struct BlockStats {
    sums: [AtomicU64; 6],
    max: AtomicU64,
}

impl BlockStats {
    /// Adds one step's figures (only the thread stepping the block calls it).
    fn add(&self, v: [u64; 6], mx: u64) {
        for (a, x) in self.sums.iter().zip(v) {
            a.store(a.load(Ordering::Relaxed) + x, Ordering::Relaxed);
        }
        if mx > self.max.load(Ordering::Relaxed) {
            self.max.store(mx, Ordering::Relaxed);
        }
    }

    fn get(&self) -> [u64; 6] {
        std::array::from_fn(|k| self.sums[k].load(Ordering::Relaxed))
    }
}

/// Steps of random controls generated per world (before timing) and cycled.
const CTRL_PERIOD: usize = 64;

/// The default model, shipped in the binary so that `bench physics` runs
/// from any directory.
const CARTPOLE_XML: &str = include_str!("../../assets/models/cartpole.xml");

/// Renormalises the quaternions of ball and free joints in `qpos` as
/// mj_normalizeQuat does (the engine's `normalize4`, mju_normalize4's rule).
fn normalize_quats(m: &Model, qpos: &mut [f64]) {
    for (j, t) in m.jnt_type.iter().enumerate() {
        let a = match t {
            JointType::Free => m.jnt_qposadr[j] + 3,
            JointType::Ball => m.jnt_qposadr[j],
            _ => continue,
        };
        let q = normalize4([qpos[a], qpos[a + 1], qpos[a + 2], qpos[a + 3]]);
        qpos[a..a + 4].copy_from_slice(&q);
    }
}

/// Bytes one world of `m` takes in lanes of `R` (mjData's per-world arrays:
/// generous upper bounds from nq/nv/nbody/nu, the dense mass matrix and its
/// factor included, plus the control table).
fn bytes_per_world<R: Real>(m: &Model, period: usize) -> f64 {
    let s = (std::mem::size_of::<R>() / R::LANES) as f64;
    let (nq, nv, nb, nu) = (m.nq as f64, m.nv as f64, m.nbody as f64, m.nu as f64);
    s * (nq + 16.0 * nv + 3.0 * nv * nv + 100.0 * nb + 4.0 * nu + 8.0)
        + 16.0
        + s * period as f64 * nu
}

/// Refuses a size that cannot fit in memory, before allocating it.
fn check_memory<R: Real>(m: &Model, n: usize, args: &Args) -> anyhow::Result<()> {
    let period = CTRL_PERIOD.min(args.steps.max(args.warmup).max(1));
    // Whole blocks of lanes are allocated.
    let worlds = n.div_ceil(R::LANES) as f64 * R::LANES as f64;
    let mut e = horde_ppo::memory::Estimate::default();
    e.add(
        "--num-envs",
        n,
        &format!("{n} worlds of {} bodies, nv = {}", m.nbody, m.nv),
        worlds * bytes_per_world::<R>(m, period),
    );
    Ok(e.check()?)
}

/// Times a few steps of a small batch (after an untimed one: timing the
/// first step alone, cold caches and page faults included, estimated
/// 2.9 s for a limits_arm run of 4096 worlds that took 0.53 s) and
/// extrapolates to `n` worlds and `repeats` runs of
/// `warmup + steps` steps: the estimated seconds of this size.
fn estimate_secs<R: Real>(m: &Model, n: usize, args: &Args) -> anyhow::Result<f64> {
    const PROBE_STEPS: usize = 4;
    let probe_n = n.min(4 * R::LANES);
    let mut d = Data::<R>::new(m, probe_n)?;
    step_batch_with(m, &mut d, 1, &|_, _, _| {});
    let t0 = Instant::now();
    step_batch_with(m, &mut d, PROBE_STEPS, &|_, _, _| {});
    let per_world_step = t0.elapsed().as_secs_f64() / (probe_n * PROBE_STEPS) as f64;
    // The batch runs on all threads; the probe on one block per thread.
    let threads = rayon::current_num_threads().max(1) as f64;
    let par = (n as f64 / probe_n as f64).min(threads).max(1.0);
    Ok(per_world_step * n as f64 * (args.repeats * (args.warmup + args.steps)) as f64 / par)
}

fn bench<R: Real>(m: &Model, n: usize, args: &Args) -> anyhow::Result<Row> {
    check_memory::<R>(m, n, args)?;
    let est = estimate_secs::<R>(m, n, args)?;
    if est > super::slow_secs() {
        errln!(
            "num_envs {n}: this size will take about {est:.1} s ({} runs of {} warm-up + {} timed \
             steps of {n} worlds, extrapolated from a few steps of a small batch)",
            args.repeats,
            args.warmup,
            args.steps
        );
    }
    let nu = m.nu;
    let nblock = n.div_ceil(R::LANES);
    let period = CTRL_PERIOD.min(args.steps.max(args.warmup).max(1));
    let root = horde_rng::Key::from_seed(args.seed);
    let (state_root, ctrl_root) = root.split();
    // initial states as bench_mujoco.py draws them: qpos0 + U(-0.1, 0.1) on
    // every qpos coordinate (quaternions renormalised), qvel N(0, 0.1);
    // every run starts from them
    let init = || -> anyhow::Result<Data<R>> {
        let mut d = Data::<R>::new(m, n)?;
        debug_assert_eq!(d.blocks.len(), nblock);
        let mut qpos = vec![0.0; m.nq];
        let mut qvel = vec![0.0; m.nv];
        for w in 0..n {
            let key = state_root.fold_in(w as u64);
            for (i, q) in qpos.iter_mut().enumerate() {
                *q = m.qpos0[i] + key.uniform_range(i as u64, -0.1, 0.1);
            }
            for (i, v) in qvel.iter_mut().enumerate() {
                *v = 0.1 * key.normal((m.nq + i) as u64);
            }
            normalize_quats(m, &mut qpos);
            d.set_world(w, &qpos, &qvel);
        }
        Ok(d)
    };
    // table[block][t][actuator]: uniform in ctrlrange as bench_mujoco.py
    // draws them ([-1, 1] for an actuator without ctrlrange), a new draw
    // every step
    let table: Vec<Vec<R>> = (0..nblock)
        .map(|bi| {
            let keys: Vec<horde_rng::Key> = (0..R::LANES)
                .map(|l| ctrl_root.fold_in((bi * R::LANES + l) as u64))
                .collect();
            (0..period * nu)
                .map(|k| {
                    let a = k % nu;
                    let (lo, hi) = if m.actuator_ctrllimited[a] {
                        let [lo, hi] = m.actuator_ctrlrange[a];
                        (lo, hi)
                    } else {
                        (-1.0, 1.0)
                    };
                    R::from_f64_lanes(|l| keys[l].uniform_range(k as u64, lo, hi))
                })
                .collect()
        })
        .collect();
    let ctrl = |bi: usize, s: usize, b: &mut Block<R>| {
        let t = s % period;
        b.ctrl.copy_from_slice(&table[bi][t * nu..(t + 1) * nu]);
    };
    // the first run's worlds, built before the loop: the model's possible
    // rows come from them
    let mut first = Some(init()?);
    let rows_possible = first.as_ref().map_or(0, |d| d.consts.rows.len());
    // solver statistics, gathered as the first run's timed steps run (each
    // block in its own cache line; a block is stepped by one thread at a
    // time, so plain loads and stores suffice). Every run takes the same
    // steps from the same states, bit for bit, so they are every run's
    // figures; the other runs (and a model without rows) time the bare
    // `ctrl`, as `bench_mujoco.py` times the bare rollout.
    let stats: Vec<BlockStats> = (0..nblock).map(|_| BlockStats::default()).collect();
    let ctrl_stats = |bi: usize, s: usize, b: &mut Block<R>| {
        if s > 0 {
            let lanes = R::LANES.min(n - (bi * R::LANES).min(n));
            let live = if lanes >= 64 {
                u64::MAX
            } else {
                (1u64 << lanes) - 1
            };
            let mut sum = 0u64;
            let mut mx = 0u32;
            for &k in &b.solver.niter[..lanes] {
                sum += k as u64;
                mx = mx.max(k);
            }
            let (mut rows, mut block_rows) = (0u64, 0u64);
            for p in &b.efc.present {
                let on = p.bits() & live;
                rows += on.count_ones() as u64;
                block_rows += (on != 0) as u64;
            }
            stats[bi].add(
                [sum, rows, block_rows, mx as u64, lanes as u64, 1],
                mx as u64,
            );
        }
        ctrl(bi, s, b);
    };
    let mut seconds_runs = Vec::with_capacity(args.repeats);
    // (seconds, cpu seconds, diverged) of the fastest run
    let mut best: Option<(f64, Option<f64>, usize)> = None;
    for run in 0..args.repeats {
        let mut d = match first.take() {
            Some(d) => d,
            None => init()?,
        };
        if args.warmup > 0 {
            step_batch_with(m, &mut d, args.warmup, &ctrl);
        }
        let c0 = process_cpu_seconds();
        let t0 = Instant::now();
        let rep = if run == 0 && rows_possible > 0 {
            step_batch_with(m, &mut d, args.steps, &ctrl_stats)
        } else {
            step_batch_with(m, &mut d, args.steps, &ctrl)
        };
        let seconds = t0.elapsed().as_secs_f64();
        let cpu = match (c0, process_cpu_seconds()) {
            (Some(a), Some(b)) if b > a => Some(b - a),
            _ => None,
        };
        seconds_runs.push(seconds);
        if best.as_ref().is_none_or(|b| seconds < b.0) {
            best = Some((seconds, cpu, rep.diverged));
        }
    }
    let Some((seconds, cpu, diverged)) = best else {
        anyhow::bail!("--repeats must be at least 1");
    };
    let t = stats.iter().fold([0u64; 7], |mut t, b| {
        let v = b.get();
        for k in 0..6 {
            t[k] += v[k];
        }
        t[6] = t[6].max(b.max.load(Ordering::Relaxed));
        t
    });
    let [it_sum, rows_sum, block_rows_sum, block_it_sum, samples, block_samples, it_max] = t;
    let ns = samples.max(1) as f64;
    let nb = block_samples.max(1) as f64;
    let solver = SolverStats {
        iterations_mean: it_sum as f64 / ns,
        iterations_max: it_max as u32,
        rows_mean: rows_sum as f64 / ns,
        block_rows_mean: block_rows_sum as f64 / nb,
        block_iterations_mean: block_it_sum as f64 / nb,
        rows_possible,
    };
    let total = (n * args.steps) as f64;
    Ok(Row {
        num_envs: n,
        steps: args.steps,
        seconds,
        seconds_runs,
        steps_per_sec: total / seconds,
        ns_per_step: seconds * 1e9 / total,
        gflops: 0.0,
        cpu_seconds: cpu,
        steps_per_cpu_sec: cpu.map(|c| total / c),
        diverged,
        solver,
    })
}

/// Runs the subcommand.
pub fn run(args: Args) -> anyhow::Result<()> {
    if args.num_envs.contains(&0) {
        anyhow::bail!("--num-envs entries must be at least 1");
    }
    if args.steps == 0 {
        anyhow::bail!("--steps must be at least 1");
    }
    if args.repeats == 0 {
        anyhow::bail!("--repeats must be at least 1");
    }
    let (model, model_name) = match &args.model {
        Some(path) => (
            horde_mjcf::load_file(path)
                .with_context(|| format!("cannot compile model {}", path.display()))?,
            path.display().to_string(),
        ),
        None => (
            horde_mjcf::load_str(CARTPOLE_XML, "cartpole.xml")
                .context("cannot compile the built-in cartpole model")?,
            "cartpole.xml (built in)".to_string(),
        ),
    };
    if args.steps < args.warmup {
        errln!(
            "note: --steps {} is below --warmup {}: every size runs {} untimed warm-up steps per \
             world, then the {} timed ones",
            args.steps,
            args.warmup,
            args.warmup,
            args.steps
        );
    }
    let flops = flops_per_step(&model).context("model not supported by the engine")?;
    let pool = super::thread_pool(args.threads)?;
    let mut rows = vec![];
    for &n in &args.num_envs {
        let mut row = pool.install(|| match args.precision {
            Precision::F32 if simd::wide_f32() => bench::<F32x32>(&model, n, &args),
            Precision::F32 => bench::<F32x16>(&model, n, &args),
            Precision::F64 => bench::<F64x8>(&model, n, &args),
        })?;
        row.gflops = flops as f64 * row.steps_per_sec * 1e-9;
        rows.push(row);
    }
    let (precision, lanes) = match args.precision {
        Precision::F32 if simd::wide_f32() => ("f32", F32x32::NAME),
        Precision::F32 => ("f32", F32x16::NAME),
        Precision::F64 => ("f64", F64x8::NAME),
    };
    let report = Report {
        model: model_name,
        precision: precision.into(),
        lanes: lanes.into(),
        isa: simd::detect().as_str().into(),
        threads: pool.current_num_threads(),
        flops_per_step: flops,
        controls: format!(
            "as ../shared/reference/bench_mujoco.py draws them, from horde_rng keys (seed {}, one \
             per world): initial qpos0 + U(-0.1, 0.1) per qpos coordinate (quaternions \
             renormalised) and qvel N(0, 0.1); controls uniform in ctrlrange ([-1, 1] without \
             one), a new draw every step, {CTRL_PERIOD} steps per world generated before timing \
             and cycled",
            args.seed
        ),
        rows,
    };
    if args.json {
        outln!("{}", serde_json::to_string(&report)?);
    } else {
        outln!(
            "{} {} ({}, {}), {} threads, {} FLOPs per step",
            report.model,
            report.precision,
            report.lanes,
            report.isa,
            report.threads,
            flops
        );
        outln!(
            "{:>9} {:>7} {:>10} {:>14} {:>9} {:>8} {:>14} {:>9} {:>14} {:>9} {:>11} {:>11}",
            "num_envs",
            "steps",
            "seconds",
            "steps/s",
            "ns/step",
            "GFLOP/s",
            "steps/cpu-s",
            "diverged",
            "solver it/max",
            "rows",
            "block it",
            "block rows"
        );
        for r in &report.rows {
            let per_cpu = r
                .steps_per_cpu_sec
                .map_or("-".to_string(), |x| format!("{x:.0}"));
            let it = format!(
                "{:.2}/{}",
                r.solver.iterations_mean, r.solver.iterations_max
            );
            outln!(
                "{:>9} {:>7} {:>10.4} {:>14.0} {:>9.2} {:>8.2} {:>14} {:>9} {:>14} {:>9.2} {:>11.2} {:>11}",
                r.num_envs,
                r.steps,
                r.seconds,
                r.steps_per_sec,
                r.ns_per_step,
                r.gflops,
                per_cpu,
                r.diverged,
                it,
                r.solver.rows_mean,
                r.solver.block_iterations_mean,
                format!("{:.1}/{}", r.solver.block_rows_mean, r.solver.rows_possible)
            );
        }
    }
    Ok(())
}
