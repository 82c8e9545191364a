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

/// `horde env rollout` on every registered task: returns are sums of the
/// task's rewards, lengths within the task's episode limit.
#[test]
fn rollout_reports_returns_of_every_task() {
    // (task, episode limit, Gymnasium's mean and std of the return and of
    // the length): Gymnasium 1.2.2's own envs under `action_space.sample()`,
    // 1000 episodes each. horde's 400 episodes must agree within 5
    // standard errors.
    let cases = [
        ("inverted_pendulum", 1000, (5.261, 3.720), (6.261, 3.720)),
        (
            "inverted_double_pendulum",
            1000,
            (47.629, 16.810),
            (6.335, 1.805),
        ),
        ("reacher", 50, (-42.719, 3.960), (50.0, 0.0)),
    ];
    let n = 400.0f64;
    for (task, limit, (rm, rs), (lm, ls)) in cases {
        let a = json(&horde(&[
            "env",
            "rollout",
            "--task",
            task,
            "--episodes",
            "400",
            "--num-envs",
            "64",
            "--threads",
            "1",
            "--json",
        ]));
        let (ret, len) = (
            a["mean_return"].as_f64().unwrap(),
            a["mean_length"].as_f64().unwrap(),
        );
        // 5 standard errors of the difference of the two means
        let se = |s: f64| 5.0 * (s * s / n + s * s / 1000.0).sqrt();
        assert!(
            (ret - rm).abs() <= se(rs),
            "{task}: return {ret} vs {rm}: {a}"
        );
        assert!(
            (len - lm).abs() <= se(ls),
            "{task}: length {len} vs {lm}: {a}"
        );
        assert!(a["std_return"].as_f64().unwrap() >= 0.0, "{task}: {a}");
        assert!(a["max_length"].as_u64().unwrap() <= limit, "{task}: {a}");
        assert_eq!(a["diverged"], 0, "{task}: {a}");
    }
    // inverted_pendulum's reward is 1 per surviving step: return = length - 1
    // per terminated episode.
    let a = json(&horde(&[
        "env",
        "rollout",
        "--task",
        "inverted_pendulum",
        "--episodes",
        "100",
        "--json",
    ]));
    let (ret, len) = (
        a["mean_return"].as_f64().unwrap(),
        a["mean_length"].as_f64().unwrap(),
    );
    assert!((ret - (len - 1.0)).abs() < 1e-9, "{a}");
    // A parameter changes the task and is reported.
    let a = json(&horde(&[
        "env",
        "rollout",
        "--task",
        "inverted_double_pendulum",
        "--task-param",
        "healthy_reward=0",
        "--episodes",
        "100",
        "--json",
    ]));
    assert!(a["mean_return"].as_f64().unwrap() < 0.0, "{a}");
    assert_eq!(a["task_params"]["healthy_reward"], 0.0, "{a}");
}

#[test]
fn bad_task_parameters_are_clear_errors() {
    let cases = [
        ("reacher", "reset_noise_scale=0.1", "reset_noise_scale"),
        (
            "inverted_pendulum",
            "reset_noise_scale=-1",
            "reset_noise_scale",
        ),
        (
            "inverted_double_pendulum",
            "healthy_reward=ten",
            "healthy_reward",
        ),
        ("cartpole", "x=1", "no parameters"),
        ("reacher", "novalue", "name=value"),
    ];
    for (task, param, needle) in cases {
        let out = horde(&[
            "env",
            "rollout",
            "--task",
            task,
            "--task-param",
            param,
            "--episodes",
            "5",
        ]);
        assert!(!out.status.success(), "{task} {param}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(needle), "{task} {param}: {err}");
        assert!(!err.contains("panicked"), "{err}");
    }
}

#[test]
fn bench_env_runs_the_gymnasium_tasks() {
    for task in ["inverted_pendulum", "inverted_double_pendulum", "reacher"] {
        let r = json(&horde(&[
            "bench",
            "env",
            "--task",
            task,
            "--num-envs",
            "16",
            "--steps",
            "5",
            "--warmup",
            "1",
            "--threads",
            "1",
            "--json",
        ]));
        assert_eq!(r["task"], task);
        assert_eq!(r["rows"].as_array().unwrap().len(), 1);
    }
}
