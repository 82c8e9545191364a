//! A run split over K ranks (threads standing in for MPI processes, with the
//! same collectives) is bitwise the run of one process: parameters, every
//! iteration's record, the evaluation, and a checkpoint resumed mid-run.

use horde_ppo::dist::{Comm, ThreadComm};
use horde_ppo::{checkpoint, PpoConfig, Trainer};
use std::sync::Arc;

/// What a run leaves: parameters' SHA-256, the records as JSON, eval returns.
type Outcome = (String, String, Vec<u64>);

fn run(cfg: &PpoConfig, comm: Arc<dyn Comm>, resume_at: Option<(usize, &str)>) -> Outcome {
    let mut t = Trainer::with_comm(cfg.clone(), Arc::clone(&comm)).unwrap();
    while !t.finished() {
        if let Some((at, path)) = resume_at {
            if t.iteration == at {
                let path = std::path::Path::new(path);
                checkpoint::save(&t, path).unwrap();
                t = checkpoint::load_with_comm(path, None, Arc::clone(&comm)).unwrap();
            }
        }
        t.iterate(&mut |_, _| {}).unwrap();
    }
    let eval = t.evaluate(&mut |_, _| {}).unwrap();
    (
        t.net.params_sha256(),
        serde_json::to_string(&t.records).unwrap(),
        eval.returns.iter().map(|r| r.to_bits()).collect(),
    )
}

/// Each rank runs in a rayon pool of its own, as each MPI process has one:
/// a rank waiting for the others must not hold a worker another rank needs.
fn in_own_pool<T: Send>(f: impl FnOnce() -> T + Send) -> T {
    rayon::ThreadPoolBuilder::new()
        .num_threads(2)
        .build()
        .unwrap()
        .install(f)
}

fn ranks(cfg: &PpoConfig, k: usize, resume_at: Option<(usize, &str)>) -> Vec<Outcome> {
    std::thread::scope(|s| {
        let hs: Vec<_> = ThreadComm::group(k)
            .into_iter()
            .map(|c| s.spawn(move || in_own_pool(|| run(cfg, Arc::new(c), resume_at))))
            .collect();
        hs.into_iter().map(|h| h.join().unwrap()).collect()
    })
}

fn check(cfg: PpoConfig, ks: &[usize]) {
    let one = run(&cfg, horde_ppo::dist::single(), None);
    for &k in ks {
        for (r, got) in ranks(&cfg, k, None).into_iter().enumerate() {
            assert!(
                got == one,
                "{} with grad_shards {}: rank {r} of {k} differs from one process",
                cfg.task,
                cfg.grad_shards
            );
        }
    }
}

fn cartpole() -> PpoConfig {
    PpoConfig {
        num_envs: 30,
        num_steps: 32,
        total_steps: 30 * 32 * 5,
        num_minibatches: 2,
        update_epochs: 2,
        eval_envs: 7,
        eval_steps: 100,
        norm_obs: true,
        norm_reward: true,
        anneal_lr: true,
        ..PpoConfig::default()
    }
}

#[test]
fn ranks_equal_one_process_on_cartpole_for_any_shard_count() {
    for shards in [1, 2, 3] {
        check(
            PpoConfig {
                grad_shards: shards,
                ..cartpole()
            },
            &[2, 3],
        );
    }
}

#[test]
fn ranks_equal_one_process_on_hopper_with_contacts_and_limits() {
    check(
        PpoConfig {
            task: "hopper".into(),
            num_envs: 9,
            num_steps: 16,
            total_steps: 9 * 16 * 3,
            num_minibatches: 2,
            update_epochs: 2,
            eval_envs: 3,
            eval_steps: 40,
            grad_shards: 2,
            ..PpoConfig::default()
        },
        &[2],
    );
}

#[test]
fn a_checkpoint_of_two_ranks_resumes_bit_for_bit_and_only_with_two() {
    let dir = std::env::temp_dir().join(format!("horde-dp-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("ck.safetensors");
    let cfg = PpoConfig {
        grad_shards: 2,
        ..cartpole()
    };
    let one = run(&cfg, horde_ppo::dist::single(), None);
    for got in ranks(&cfg, 2, Some((2, path.to_str().unwrap()))) {
        assert!(got == one, "a resumed 2-rank run differs from one process");
    }
    let e = checkpoint::load(&path, None).err().unwrap().to_string();
    assert!(
        e.contains("written by 2 ranks") && e.contains("mpirun -np 2"),
        "{e}"
    );
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn configs_that_cannot_be_split_are_refused_before_any_work() {
    let cfg = PpoConfig {
        num_envs: 2,
        num_steps: 8,
        total_steps: 16,
        num_minibatches: 1,
        ..PpoConfig::default()
    };
    let errs: Vec<String> = std::thread::scope(|s| {
        let hs: Vec<_> = ThreadComm::group(3)
            .into_iter()
            .map(|c| {
                let cfg = cfg.clone();
                s.spawn(move || {
                    in_own_pool(|| {
                        Trainer::with_comm(cfg, Arc::new(c))
                            .err()
                            .unwrap()
                            .to_string()
                    })
                })
            })
            .collect();
        hs.into_iter().map(|h| h.join().unwrap()).collect()
    });
    for e in errs {
        assert!(e.contains("num_envs") && e.contains("3 ranks"), "{e}");
    }
    let e = PpoConfig {
        grad_shards: 17,
        ..cfg
    }
    .validate()
    .unwrap_err()
    .to_string();
    assert!(e.contains("grad_shards") && e.contains("16 rows"), "{e}");
}
