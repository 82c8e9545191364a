//! PPO's continuous-control options (CleanRL's `ppo_continuous_action`):
//! observation normalisation, reward scaling and learning-rate annealing on
//! a Gymnasium task; their state survives a checkpoint bit for bit, the
//! results do not depend on the thread count, and each option changes
//! what it should.

use horde_ppo::{checkpoint, PpoConfig, Trainer};

fn pool(threads: usize) -> rayon::ThreadPool {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap()
}

/// inverted_pendulum with every continuous-control option on.
fn normalised(seed: u64) -> PpoConfig {
    PpoConfig {
        task: "inverted_pendulum".into(),
        seed,
        num_envs: 8,
        num_steps: 64,
        total_steps: 8 * 64 * 4,
        num_minibatches: 4,
        anneal_lr: true,
        norm_obs: true,
        norm_reward: true,
        eval_envs: 4,
        ..PpoConfig::default()
    }
}

type Outcome = (String, Vec<horde_ppo::IterationRecord>, f64, Vec<f64>);

fn run(cfg: PpoConfig) -> Outcome {
    let (t, eval) = horde_ppo::train(cfg, &mut |_, _| {}).unwrap();
    (
        t.net.params_sha256(),
        t.records.clone(),
        eval.mean_return,
        t.obs_rms.mean.clone(),
    )
}

#[test]
fn normalised_runs_give_the_same_bits_for_1_and_2_threads() {
    let a = pool(1).install(|| run(normalised(3)));
    let b = pool(2).install(|| run(normalised(3)));
    assert_eq!(a, b);
}

#[test]
fn normaliser_state_survives_a_checkpoint_bit_for_bit() {
    let cfg = normalised(7);
    let straight = run(cfg.clone());
    let dir = std::env::temp_dir().join(format!("horde-norm-resume-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("ckpt.safetensors");
    let mut t = Trainer::new(cfg).unwrap();
    t.iterate(&mut |_, _| {}).unwrap();
    t.iterate(&mut |_, _| {}).unwrap();
    checkpoint::save(&t, &path).unwrap();
    let (rms, scaler) = (t.obs_rms.clone(), t.reward_scaler.clone());
    drop(t);
    let mut t = checkpoint::load(&path, None).unwrap();
    assert_eq!(t.obs_rms, rms, "obs statistics restored exactly");
    assert_eq!(
        t.reward_scaler, scaler,
        "return statistics restored exactly"
    );
    while !t.finished() {
        t.iterate(&mut |_, _| {}).unwrap();
    }
    let eval = t.evaluate(&mut |_, _| {}).unwrap();
    assert_eq!(
        (
            t.net.params_sha256(),
            t.records.clone(),
            eval.mean_return,
            t.obs_rms.mean.clone()
        ),
        straight
    );
    std::fs::remove_dir_all(&dir).ok();
}

/// The observation statistics hold every observation the policy saw (the
/// first reset's and one per env and control step), and are those
/// observations' mean; each option changes the trained parameters.
#[test]
fn each_option_acts() {
    let cfg = normalised(1);
    let mut t = Trainer::new(cfg.clone()).unwrap();
    let mut seen: Vec<f32> = t.env().obs().to_vec();
    let mut on_frame = |env: &dyn horde_env::BatchEnv, _: &[bool]| {
        seen.extend_from_slice(env.obs());
    };
    t.iterate(&mut on_frame).unwrap();
    let rows = cfg.num_envs * (cfg.num_steps + 1);
    assert_eq!(seen.len(), rows * 4);
    assert!((t.obs_rms.count - (rows as f64 + 1e-4)).abs() < 1e-9);
    for j in 0..4 {
        let mean: f64 = seen
            .iter()
            .skip(j)
            .step_by(4)
            .map(|&v| v as f64)
            .sum::<f64>()
            / rows as f64;
        assert!(
            (t.obs_rms.mean[j] - mean).abs() < 1e-6 * mean.abs().max(1e-3),
            "coordinate {j}: {} vs {mean}",
            t.obs_rms.mean[j]
        );
    }
    assert!(t.reward_scaler.rms.count > 1.0);

    let base = run(cfg.clone()).0;
    for off in [
        PpoConfig {
            norm_obs: false,
            ..cfg.clone()
        },
        PpoConfig {
            norm_reward: false,
            ..cfg.clone()
        },
        PpoConfig {
            anneal_lr: false,
            ..cfg.clone()
        },
    ] {
        assert_ne!(run(off.clone()).0, base, "{:?}", off.differences(&cfg));
    }
    // Off, the statistics are never touched.
    let plain = horde_ppo::train(
        PpoConfig {
            norm_obs: false,
            norm_reward: false,
            ..cfg
        },
        &mut |_, _| {},
    )
    .unwrap()
    .0;
    assert_eq!(plain.obs_rms.count, 1e-4);
    assert_eq!(plain.reward_scaler.rms.count, 1e-4);
}

/// `eval_steps = 0` evaluates up to the task's episode limit: the same
/// result as asking for that limit.
#[test]
fn eval_steps_zero_is_the_task_episode_limit() {
    let cfg = PpoConfig {
        total_steps: 8 * 64,
        ..normalised(2)
    };
    let mut t = Trainer::new(cfg).unwrap();
    t.iterate(&mut |_, _| {}).unwrap();
    let limit = t.env().max_episode_steps() as usize;
    assert_eq!(limit, 1000);
    let a = t.evaluate_with(None, Some(0), &mut |_, _| {}).unwrap();
    let b = t.evaluate_with(None, Some(limit), &mut |_, _| {}).unwrap();
    assert_eq!(a, b);
}
