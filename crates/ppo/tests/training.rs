//! PPO end to end on cartpole: learning, thread-count determinism, resume.

use horde_ppo::{checkpoint, PpoConfig, Trainer};

fn pool(threads: usize) -> rayon::ThreadPool {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap()
}

fn small(seed: u64) -> PpoConfig {
    PpoConfig {
        seed,
        num_envs: 16,
        num_steps: 64,
        total_steps: 16 * 64 * 4,
        eval_envs: 8,
        eval_steps: 100,
        ..PpoConfig::default()
    }
}

fn run(cfg: PpoConfig) -> (String, Vec<horde_ppo::IterationRecord>, f64) {
    let (t, eval) = horde_ppo::train(cfg, &mut |_, _| {}).unwrap();
    (t.net.params_sha256(), t.records.clone(), eval.mean_return)
}

#[test]
fn same_seed_same_bits_for_1_and_2_threads() {
    let a = pool(1).install(|| run(small(3)));
    let b = pool(2).install(|| run(small(3)));
    assert_eq!(a, b);
    let c = pool(2).install(|| run(small(4)));
    assert_ne!(a.0, c.0, "different seeds must give different parameters");
}

#[test]
fn several_inference_chunks_give_the_same_bits_for_1_and_2_threads() {
    // 600 envs: inference and sampling run in chunks of 256, 256 and 88 rows.
    let cfg = PpoConfig {
        seed: 5,
        num_envs: 600,
        num_steps: 8,
        total_steps: 600 * 8 * 2,
        eval_envs: 8,
        eval_steps: 50,
        ..PpoConfig::default()
    };
    let a = pool(1).install(|| run(cfg.clone()));
    let b = pool(2).install(|| run(cfg));
    assert_eq!(a, b);
}

#[test]
fn resume_continues_bit_for_bit() {
    let cfg = small(7);
    let straight = run(cfg.clone());
    let dir = std::env::temp_dir().join(format!("horde-resume-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("ckpt.safetensors");
    let mut t = Trainer::new(cfg.clone()).unwrap();
    t.iterate(&mut |_, _| {}).unwrap();
    t.iterate(&mut |_, _| {}).unwrap();
    checkpoint::save(&t, &path).unwrap();
    drop(t);
    let mut t = checkpoint::load(&path, None).unwrap();
    assert_eq!(t.iteration, 2);
    while !t.finished() {
        t.iterate(&mut |_, _| {}).unwrap();
    }
    let eval = t.evaluate(&mut |_, _| {}).unwrap();
    assert_eq!(
        (t.net.params_sha256(), t.records.clone(), eval.mean_return),
        straight
    );
    // A different config is refused.
    let other = PpoConfig {
        learning_rate: 1e-3,
        ..cfg
    };
    let e = checkpoint::load(&path, Some(other))
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("only total_steps"), "{e}");
    std::fs::write(&path, b"not a checkpoint").unwrap();
    assert!(checkpoint::load(&path, None).is_err());
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn learns_well_above_random() {
    // Random actions survive about 27 control steps on average.
    let cfg = PpoConfig {
        total_steps: 150_000,
        ..PpoConfig::default()
    };
    let (_, records, eval) = run(cfg);
    let first = records[0].episode_return.unwrap();
    let last = records.last().unwrap().episode_return.unwrap();
    assert!(first < 40.0, "first iteration return {first}");
    assert!(last > 2.0 * first, "training return {first} -> {last}");
    assert!(eval > 100.0, "eval return {eval}");
}

/// The learning band at the defaults (64 envs, 300k env steps): the median
/// eval return over seeds 0-9, and the issue's own check, the median of
/// seeds 0-4. Measured: 317.7 297.1 347.2 489.0 174.8 413.2 288.1 474.8 355.7
/// 282.4 (median 332.4, seeds 0-4 317.7; over seeds 0-199, 319.6); the
/// JAX/MJX reference's median over seeds 0-199 is 323.5. horde draws the
/// reference's random numbers, but the two runs of a seed decorrelate within
/// about 15 iterations (f32 rounding differences grow), so which five seeds
/// are lucky is a draw: a median of five seeds moves by more than 100 with
/// the last bit of the arithmetic alone, and 33 of horde's 40 five-seed groups
/// over seeds 0-199 clear 280. Broken learning (a wrong gradient, GAE or
/// sampling) lands far below 280 on either check.
///
/// In the slow suite (`cargo test --release -- --ignored`): ten full runs,
/// and a five-seed median is a draw (see above), so a correct build can miss
/// the band.
#[test]
#[ignore = "slow suite (ten training runs, a statistical band): cargo test --release -- --ignored"]
fn default_config_learns_in_the_reference_band_over_ten_seeds() {
    let mut evals: Vec<f64> = (0..10)
        .map(|seed| {
            let (_, _, eval) = run(PpoConfig {
                seed,
                ..PpoConfig::default()
            });
            eval
        })
        .collect();
    let shown = format!("{evals:?}");
    let mut first5 = evals[..5].to_vec();
    first5.sort_by(f64::total_cmp);
    assert!(
        first5[2] >= 280.0,
        "seeds 0-4: median {} of {shown}",
        first5[2]
    );
    evals.sort_by(f64::total_cmp);
    let median = 0.5 * (evals[4] + evals[5]);
    assert!(median >= 280.0, "median {median} of {shown}");
}
