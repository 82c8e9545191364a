//! `horde train` / `horde eval` end to end through the binary.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn horde(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_horde"))
        .args(args)
        .output()
        .expect("run horde")
}

fn tmpdir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("horde-train-cli-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

const SMALL: &[&str] = &[
    "train",
    "--num-envs",
    "16",
    "--num-steps",
    "32",
    "--total-steps",
    "2048",
    "--eval-envs",
    "8",
    "--eval-steps",
    "60",
];

/// `horde args`, which must succeed (the failure names the arguments and
/// shows stdout and stderr).
fn horde_ok(args: &[&str]) -> Output {
    let out = horde(args);
    assert!(
        out.status.success(),
        "{args:?}: {}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

fn run_ok(extra: &[&str]) -> String {
    let mut args = SMALL.to_vec();
    args.extend_from_slice(extra);
    String::from_utf8_lossy(&horde_ok(&args).stdout).into_owned()
}

/// The metrics without the clock-dependent `timing` object.
fn deterministic_part(path: &Path) -> String {
    let mut v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    let timing = v.as_object_mut().unwrap().remove("timing").expect("timing");
    for key in ["wall_s", "env_steps_per_sec", "threads", "iterations"] {
        assert!(timing.get(key).is_some(), "timing.{key}");
    }
    serde_json::to_string(&v).unwrap()
}

#[test]
fn metrics_are_byte_identical_for_1_and_2_threads() {
    let d = tmpdir("threads");
    let (a, b) = (d.join("a.json"), d.join("b.json"));
    let out = run_ok(&["--threads", "1", "--json", a.to_str().unwrap()]);
    assert!(out.contains("iter   1/4"), "{out}");
    assert!(out.contains("eval: mean return"), "{out}");
    run_ok(&["--threads", "2", "--json", b.to_str().unwrap()]);
    let (ja, jb) = (deterministic_part(&a), deterministic_part(&b));
    assert_eq!(ja, jb);
    let v: serde_json::Value = serde_json::from_str(&ja).unwrap();
    for key in [
        "config",
        "iterations",
        "eval_return",
        "num_iterations",
        "env_steps",
        "final_params_sha256",
    ] {
        assert!(v.get(key).is_some(), "missing {key}");
    }
    assert_eq!(v["num_iterations"], 4);
    assert_eq!(v["config"]["num_envs"], 16);
    let it = &v["iterations"][0];
    for key in [
        "charts/episode_return",
        "losses/approx_kl",
        "losses/clipfrac",
        "losses/entropy",
        "losses/value_loss",
    ] {
        assert!(it.get(key).is_some(), "iterations[0] missing {key}");
    }
    std::fs::remove_dir_all(&d).ok();
}

#[test]
fn save_eval_and_resume_match_the_uninterrupted_run() {
    let d = tmpdir("resume");
    let (full, ck, resumed) = (
        d.join("full.json"),
        d.join("ck.safetensors"),
        d.join("r.json"),
    );
    run_ok(&[
        "--json",
        full.to_str().unwrap(),
        "--save",
        d.join("final.st").to_str().unwrap(),
    ]);
    let out = run_ok(&["--stop-after", "2", "--save", ck.to_str().unwrap()]);
    assert!(out.contains("stopped after iteration 2 of 4"), "{out}");
    horde_ok(&[
        "train",
        "--resume",
        ck.to_str().unwrap(),
        "--json",
        resumed.to_str().unwrap(),
    ]);
    assert_eq!(deterministic_part(&full), deterministic_part(&resumed));
    // eval --load reproduces the final eval of the run that saved it.
    let out = horde_ok(&[
        "eval",
        "--load",
        d.join("final.st").to_str().unwrap(),
        "--json",
    ]);
    let e: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&full).unwrap()).unwrap();
    assert_eq!(e["eval_return"], m["eval_return"]);
    // A corrupt checkpoint is a clear error.
    std::fs::write(&ck, b"garbage").unwrap();
    let out = horde(&["eval", "--load", ck.to_str().unwrap()]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("ck.safetensors"));
    std::fs::remove_dir_all(&d).ok();
}

#[test]
fn impossible_configs_are_rejected_before_any_work() {
    let d = tmpdir("bad");
    let cfg = d.join("c.toml");
    std::fs::write(&cfg, "num_envs = 16\nnum_stepz = 3\n").unwrap();
    let missing = d.join("missing.toml");
    let cases: Vec<(Vec<&str>, &str)> = vec![
        (vec!["--num-minibatches", "3"], "num_minibatches"),
        (vec!["--num-envs", "0"], "num_envs"),
        (vec!["--total-steps", "10"], "total_steps"),
        (vec!["--task", "nope"], "nope"),
        (vec!["--config", cfg.to_str().unwrap()], "num_stepz"),
        (vec!["--config", missing.to_str().unwrap()], "missing.toml"),
        (vec!["--threads", "0"], "threads"),
    ];
    for (extra, needle) in cases {
        let mut args = SMALL.to_vec();
        args.extend_from_slice(&extra);
        let out = horde(&args);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "{extra:?} should fail");
        assert!(stderr.contains(needle), "{extra:?}: {stderr}");
        assert!(
            !String::from_utf8_lossy(&out.stdout).contains("iter "),
            "{extra:?} did work"
        );
    }
    std::fs::remove_dir_all(&d).ok();
}

#[test]
fn config_file_is_used_and_flags_override_it() {
    let d = tmpdir("cfg");
    let cfg = d.join("c.toml");
    std::fs::write(&cfg, "num_envs = 8\nlearning_rate = 1e-3\ngamma = 0.9\n").unwrap();
    let j = d.join("m.json");
    run_ok(&[
        "--config",
        cfg.to_str().unwrap(),
        "--gamma",
        "0.95",
        "--json",
        j.to_str().unwrap(),
    ]);
    let v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&j).unwrap()).unwrap();
    // SMALL passes --num-envs 16, which overrides the file's 8.
    assert_eq!(v["config"]["num_envs"], 16);
    assert_eq!(v["config"]["learning_rate"], 1e-3);
    assert_eq!(v["config"]["gamma"], 0.95);
    std::fs::remove_dir_all(&d).ok();
}

/// Contact tasks train to the same bits on 1 and 2 threads: 300 envs are
/// several chunks of the vectorised env (64 or 128 envs each), so the two
/// threads step different worlds, and the contact rows' solver lanes stop by
/// their own rule whatever the split.
#[test]
fn contact_tasks_train_to_the_same_bits_on_1_and_2_threads() {
    let d = tmpdir("contact-threads");
    for task in ["hopper", "ant"] {
        let run = |threads: &str| {
            let m = d.join(format!("{task}-{threads}.json"));
            horde_ok(&[
                "train",
                "--task",
                task,
                "--num-envs",
                "300",
                "--num-steps",
                "8",
                "--total-steps",
                "4800",
                "--num-minibatches",
                "4",
                "--update-epochs",
                "2",
                "--eval-envs",
                "4",
                "--eval-steps",
                "50",
                "--threads",
                threads,
                "--quiet",
                "--json",
                m.to_str().unwrap(),
            ]);
            deterministic_part(&m)
        };
        let one = run("1");
        assert_eq!(one, run("2"), "{task}");
        let v: serde_json::Value = serde_json::from_str(&one).unwrap();
        assert_eq!(v["num_iterations"], 2, "{task}");
        assert_eq!(v["config"]["task"], task);
    }
    std::fs::remove_dir_all(&d).ok();
}

/// `horde train --task inverted_pendulum` runs end to end on today's PPO
/// (continuous actions): a tiny budget, the eval sums the task's rewards up
/// to its episode limit (the default eval_steps 0 is the task's limit).
#[test]
fn train_runs_on_inverted_pendulum() {
    let d = tmpdir("ip");
    let m = d.join("m.json");
    horde_ok(&[
        "train",
        "--task",
        "inverted_pendulum",
        "--task-param",
        "reset_noise_scale=0.02",
        "--num-envs",
        "16",
        "--num-steps",
        "32",
        "--total-steps",
        "1024",
        "--eval-envs",
        "4",
        "--threads",
        "1",
        "--json",
        m.to_str().unwrap(),
    ]);
    let v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&m).unwrap()).unwrap();
    assert_eq!(v["config"]["task"], "inverted_pendulum", "{v}");
    assert_eq!(v["config"]["eval_steps"], 0, "{v}");
    assert_eq!(v["config"]["task_params"]["reset_noise_scale"], 0.02, "{v}");
    let s = v.to_string();
    assert!(s.contains("eval"), "{s}");
    std::fs::remove_dir_all(&d).ok();
}

/// Every preset in `configs/` is a valid config of a registered task: one
/// iteration of each trains, and the config in the metrics is the file's
/// (the flags given here excepted).
#[test]
fn every_preset_in_configs_trains() {
    let d = tmpdir("presets");
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("configs");
    let mut presets: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
        .collect();
    presets.sort();
    assert!(presets.len() >= 3, "{presets:?}");
    for p in &presets {
        let file: toml::Table = toml::from_str(&std::fs::read_to_string(p).unwrap()).unwrap();
        let batch =
            file["num_envs"].as_integer().unwrap() * file["num_steps"].as_integer().unwrap();
        let m = d.join("m.json");
        horde_ok(&[
            "train",
            "--config",
            p.to_str().unwrap(),
            "--total-steps",
            &batch.to_string(),
            "--eval-envs",
            "2",
            "--eval-steps",
            "5",
            "--quiet",
            "--json",
            m.to_str().unwrap(),
        ]);
        let v: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&m).unwrap()).unwrap();
        for (k, want) in &file {
            if k == "total_steps" {
                continue;
            }
            let got = &v["config"][k.as_str()];
            let want = serde_json::to_value(want).unwrap();
            let same = match (got.as_f64(), want.as_f64()) {
                (Some(a), Some(b)) => a == b,
                _ => *got == want,
            };
            assert!(same, "{}: {k} = {got}, the file says {want}", p.display());
        }
    }
    std::fs::remove_dir_all(&d).ok();
}

/// Started by an MPI launcher (as `mpirun -np 2` would), a build without
/// the `mpi` feature says how to get one instead of running alone twice, and
/// the commands that do not split over ranks refuse in any build.
#[cfg(not(feature = "mpi"))]
#[test]
fn under_an_mpi_launcher_horde_without_mpi_says_how_to_build_it() {
    let run = |args: &[&str]| {
        Command::new(env!("CARGO_BIN_EXE_horde"))
            .env("OMPI_COMM_WORLD_SIZE", "2")
            .env("OMPI_COMM_WORLD_RANK", "0")
            .args(args)
            .output()
            .unwrap()
    };
    let out = run(SMALL);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(err.contains("--features mpi"), "{err}");
    let out = run(&["bench", "env", "--task", "cartpole", "--num-envs", "16"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(err.contains("does not split its work over ranks"), "{err}");
}
