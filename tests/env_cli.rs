//! `horde env rollout` and `horde bench env` end to end.

use std::process::Command;

fn horde(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_horde"))
        .args(args)
        .output()
        .expect("running horde")
}

fn json(out: &std::process::Output) -> serde_json::Value {
    assert!(
        out.status.success(),
        "stderr: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("one JSON object on stdout")
}

fn rollout(threads: &str, seed: &str) -> serde_json::Value {
    json(&horde(&[
        "env",
        "rollout",
        "--task",
        "cartpole",
        "--policy",
        "random",
        "--episodes",
        "600",
        "--num-envs",
        "100",
        "--seed",
        seed,
        "--threads",
        threads,
        "--json",
    ]))
}

#[test]
fn rollout_prints_episode_statistics() {
    let a = rollout("1", "0");
    assert_eq!(a["episodes"], 600);
    let mean = a["mean_length"].as_f64().unwrap();
    let std = a["std_length"].as_f64().unwrap();
    let (lo, hi) = (
        a["min_length"].as_u64().unwrap(),
        a["max_length"].as_u64().unwrap(),
    );
    // Reference: mean 27.04, std 13.0; 5 standard errors over 600 episodes.
    assert!((mean - 27.04).abs() < 5.0 * 13.0 / 600f64.sqrt(), "{a}");
    assert!(std > 5.0 && std < 25.0, "{a}");
    assert!(
        1 <= lo && (lo as f64) <= mean && mean <= hi as f64 && hi <= 500,
        "{a}"
    );
    let env_steps = a["env_steps"].as_u64().unwrap();
    assert_eq!(env_steps % 100, 0, "{a}");
    // 600 episodes of ~27 steps in 100 envs: at least 600*min steps in total.
    assert!(env_steps as f64 >= 600.0 * mean * 0.9, "{a}");
    // Deterministic and independent of the thread count; seeds differ.
    assert_eq!(a, rollout("2", "0"));
    assert_ne!(a["mean_length"], rollout("1", "1")["mean_length"]);
}

#[test]
fn bench_env_reports_throughput() {
    let r = json(&horde(&[
        "bench",
        "env",
        "--task",
        "cartpole",
        "--num-envs",
        "16,100",
        "--steps",
        "20",
        "--warmup",
        "2",
        "--threads",
        "1",
        "--json",
    ]));
    let rows = r["rows"].as_array().unwrap();
    assert_eq!(rows.len(), 2);
    assert_eq!(rows[1]["num_envs"], 100);
    for row in rows {
        assert!(row["env_steps_per_sec"].as_f64().unwrap() > 0.0, "{row}");
        assert_eq!(row["steps"], 20);
    }
}

#[test]
fn bad_arguments_are_clear_errors() {
    let out = horde(&[
        "env",
        "rollout",
        "--task",
        "walker",
        "--episodes",
        "5",
        "--json",
    ]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("walker") && err.contains("cartpole"), "{err}");
    let out = horde(&["env", "rollout", "--num-envs", "0", "--episodes", "5"]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("num_envs"));
}
