//! The holes of the hardening review, each closed and kept closed, through
//! the binary: closed pipes, sizes that cannot fit, outputs onto special
//! files, one path for two uses, output directories checked first, resume
//! conflicts, Ctrl-C, the built-in bench model, notes and messages.

use std::io::{BufRead, BufReader, Read};
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

fn exe() -> Command {
    Command::new(env!("CARGO_BIN_EXE_horde"))
}

fn horde(args: &[&str]) -> Output {
    exe().args(args).output().expect("run horde")
}

fn tmpdir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("horde-hard-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

fn ok(o: &Output) -> String {
    assert!(o.status.success(), "{}{}", stdout(o), stderr(o));
    stdout(o)
}

/// The error of a failed run (exit code 1, no panic).
fn failed(o: &Output) -> String {
    let e = stderr(o);
    assert_eq!(o.status.code(), Some(1), "{}{e}", stdout(o));
    assert!(!e.contains("panicked"), "{e}");
    e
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

fn small(extra: &[&str]) -> Vec<String> {
    SMALL.iter().chain(extra).map(|s| s.to_string()).collect()
}

#[test]
fn a_closed_stdout_ends_the_output_quietly_and_the_files_are_still_written() {
    let d = tmpdir("pipe");
    let (json, ck) = (d.join("m.json"), d.join("ck.safetensors"));
    // 200 iterations: the pipe is closed after the first line, long before
    // the run prints its last ones.
    let mut child = exe()
        .args(small(&[
            "--total-steps",
            "102400",
            "--json",
            s(&json),
            "--save",
            s(&ck),
        ]))
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut out = BufReader::new(child.stdout.take().unwrap());
    let mut first = String::new();
    out.read_line(&mut first).unwrap();
    assert!(first.starts_with("iter "), "{first}");
    drop(out);
    let o = child.wait_with_output().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(!stderr(&o).contains("panicked"), "{}", stderr(&o));
    assert!(json.exists() && ck.exists());
    // `bench env ... | head -c1`: the JSON report goes to a closed pipe.
    let mut child = exe()
        .args([
            "bench",
            "env",
            "--num-envs",
            "16,32,64",
            "--steps",
            "3000",
            "--warmup",
            "1",
        ])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut one = [0u8; 1];
    child.stdout.take().unwrap().read_exact(&mut one).unwrap();
    let o = child.wait_with_output().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(!stderr(&o).contains("panicked"), "{}", stderr(&o));
    std::fs::remove_dir_all(&d).ok();
}

#[test]
fn sizes_that_cannot_fit_are_refused_naming_the_parameter_and_the_estimate() {
    let cases: &[(&[&str], &str)] = &[
        (&["train", "--hidden", "100000"], "hidden = 100000"),
        (
            &[
                "train",
                "--num-envs",
                "100000000",
                "--total-steps",
                "100000000000000",
            ],
            "num_envs = 100000000",
        ),
        (
            &["train", "--eval-envs", "1000000000"],
            "eval_envs = 1000000000",
        ),
        (
            &["bench", "physics", "--num-envs", "100000000"],
            "--num-envs 100000000",
        ),
        (
            &["bench", "env", "--num-envs", "1000000000"],
            "--num-envs 1000000000",
        ),
    ];
    for (args, want) in cases {
        let t = Instant::now();
        let e = failed(&horde(args));
        assert!(e.contains(want), "{args:?}: {e}");
        assert!(
            e.contains("cannot fit in this machine's memory") && e.contains("needs about"),
            "{args:?}: {e}"
        );
        assert!(e.contains("available"), "{args:?}: {e}");
        assert!(
            t.elapsed() < Duration::from_secs(20),
            "{args:?}: refused late"
        );
    }
}

#[cfg(unix)]
#[test]
fn outputs_onto_a_fifo_are_written_in_place_and_dash_is_stdout() {
    use std::os::unix::fs::FileTypeExt;
    let d = tmpdir("fifo");
    let fifo = d.join("metrics.pipe");
    if !Command::new("mkfifo")
        .arg(&fifo)
        .status()
        .is_ok_and(|s| s.success())
    {
        eprintln!("mkfifo not available: FIFO case skipped");
        return;
    }
    let reader = {
        let fifo = fifo.clone();
        std::thread::spawn(move || std::fs::read_to_string(fifo).unwrap())
    };
    let o = horde(
        &small(&["--quiet", "--json", s(&fifo)])
            .iter()
            .map(|s| s.as_str())
            .collect::<Vec<_>>(),
    );
    ok(&o);
    // Checked before joining: a replaced FIFO would leave the reader waiting.
    assert!(std::fs::metadata(&fifo).unwrap().file_type().is_fifo());
    let text = reader.join().unwrap();
    let v: serde_json::Value = serde_json::from_str(&text).unwrap();
    assert!(v["eval_return"].is_number());
    // --json - : the metrics alone on stdout, the progress lines on stderr.
    let o = horde(
        &small(&["--json", "-"])
            .iter()
            .map(|s| s.as_str())
            .collect::<Vec<_>>(),
    );
    let v: serde_json::Value = serde_json::from_str(&ok(&o)).expect("stdout is the JSON");
    assert!(v["eval_return"].is_number());
    assert!(stderr(&o).contains("eval: mean return"), "{}", stderr(&o));
    // /dev/stdout spelled out is the same.
    let o = horde(
        &small(&["--json", "/dev/stdout"])
            .iter()
            .map(|s| s.as_str())
            .collect::<Vec<_>>(),
    );
    let v: serde_json::Value = serde_json::from_str(&ok(&o)).expect("stdout is the JSON");
    assert!(v["eval_return"].is_number());
    // /dev/null is a fine output too.
    ok(&horde(
        &small(&["--quiet", "--json", "/dev/null"])
            .iter()
            .map(|s| s.as_str())
            .collect::<Vec<_>>(),
    ));
    std::fs::remove_dir_all(&d).ok();
}

#[test]
fn one_path_for_two_uses_and_missing_directories_are_refused_before_any_work() {
    let d = tmpdir("paths");
    let x = d.join("x.json");
    let cfg = d.join("c.toml");
    std::fs::write(&cfg, "num_envs = 16\n").unwrap();
    let nope = "/nonexistent-horde-dir/x.json";
    let cases: Vec<(Vec<String>, &str)> = vec![
        (small(&["--json", s(&x), "--save", s(&x)]), "same file"),
        (small(&["--json", s(&x), "--record", s(&x)]), "same file"),
        (
            small(&["--config", s(&cfg), "--save", s(&cfg)]),
            "same file",
        ),
        (small(&["--json", "-", "--record", "-"]), "stdout"),
        (
            small(&["--save", "/nonexistent-horde-dir/ck", "--json", s(&x)]),
            "does not exist",
        ),
        (small(&["--json", s(&d)]), "is a directory"),
        (
            ["seeds", "--seeds", "0-3", "--json", nope]
                .iter()
                .map(|s| s.to_string())
                .collect(),
            "does not exist",
        ),
        (
            ["tradeoff", "--num-envs", "16", "--plot", nope]
                .iter()
                .map(|s| s.to_string())
                .collect(),
            "does not exist",
        ),
        (
            ["sweep", "--num-envs", "16", "--json", nope]
                .iter()
                .map(|s| s.to_string())
                .collect(),
            "does not exist",
        ),
        (
            ["replay", s(&x), "-o", s(&x)]
                .iter()
                .map(|s| s.to_string())
                .collect(),
            "same file",
        ),
        (
            ["eval", "--load", s(&x), "--json", s(&x)]
                .iter()
                .map(|s| s.to_string())
                .collect(),
            "same file",
        ),
    ];
    for (args, want) in cases {
        let t = Instant::now();
        let e = failed(&exe().args(&args).output().unwrap());
        assert!(e.contains(want), "{args:?}: {e}");
        // Before any work: no training line, no seed line, quickly.
        assert!(
            !e.contains("seed ") && !e.contains("iter "),
            "{args:?}: {e}"
        );
        assert!(t.elapsed() < Duration::from_secs(10), "{args:?}");
        assert!(!x.exists(), "{args:?} wrote {}", x.display());
    }
    assert_eq!(std::fs::read_to_string(&cfg).unwrap(), "num_envs = 16\n");
    std::fs::remove_dir_all(&d).ok();
}

#[test]
fn resume_refuses_conflicting_flags_and_a_budget_below_the_steps_done() {
    let d = tmpdir("resume");
    let ck = d.join("ck.safetensors");
    let out = ok(&exe()
        .args(small(&["--save", s(&ck), "--stop-after", "2"]))
        .output()
        .unwrap());
    assert!(
        out.contains(&format!("continue with --resume {}", ck.display())),
        "{out}"
    );
    let resume = |extra: &[&str]| {
        let mut a: Vec<&str> = vec!["train", "--resume", s(&ck)];
        a.extend_from_slice(extra);
        horde(&a)
    };
    for (flag, value, key) in [
        ("--lr", "0.001", "learning_rate"),
        ("--num-envs", "32", "num_envs"),
        ("--hidden", "32", "hidden"),
        ("--seed", "5", "seed"),
    ] {
        let e = failed(&resume(&[flag, value]));
        assert!(
            e.contains(&format!("{value} conflicts with the checkpoint's {key}")),
            "{flag}: {e}"
        );
    }
    let cfg = d.join("other.toml");
    std::fs::write(&cfg, "gamma = 0.9\n").unwrap();
    let e = failed(&resume(&["--config", s(&cfg)]));
    assert!(
        e.contains("gamma = 0.9 in --config") && e.contains("other.toml"),
        "{e}"
    );
    // 512 env steps per iteration, 2 done: a budget of 1 iteration is too small.
    let e = failed(&resume(&["--total-steps", "600"]));
    assert!(e.contains("below the 1,024 env steps"), "{e}");
    // The checkpoint's own values are no conflict; --save onto --resume is allowed.
    ok(&resume(&["--num-envs", "16", "--quiet", "--save", s(&ck)]));
    // A flipped byte: "corrupt checkpoint", said once, no safetensors internals.
    let mut bytes = std::fs::read(&ck).unwrap();
    let n = bytes.len();
    bytes[n - 100] ^= 0x10;
    std::fs::write(&ck, &bytes).unwrap();
    let e = failed(&horde(&["eval", "--load", s(&ck)]));
    assert!(e.contains("corrupt checkpoint"), "{e}");
    assert_eq!(e.matches(s(&ck)).count(), 1, "{e}");
    std::fs::remove_dir_all(&d).ok();
}

#[cfg(unix)]
#[test]
fn sigint_finishes_the_iteration_writes_what_was_asked_and_exits_130() {
    let d = tmpdir("sigint");
    let (json, ck, rec) = (d.join("m.json"), d.join("ck.safetensors"), d.join("r.json"));
    for sig in ["-INT", "-TERM"] {
        let mut child = exe()
            .args(small(&[
                "--total-steps",
                "100000000",
                "--json",
                s(&json),
                "--save",
                s(&ck),
                "--record",
                s(&rec),
            ]))
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        let mut out = BufReader::new(child.stdout.take().unwrap());
        let mut line = String::new();
        out.read_line(&mut line).unwrap();
        assert!(line.starts_with("iter "), "{line}");
        let st = Command::new("kill")
            .args([sig, &child.id().to_string()])
            .status()
            .unwrap();
        assert!(st.success());
        let mut rest = String::new();
        out.read_to_string(&mut rest).unwrap();
        let o = child.wait_with_output().unwrap();
        let e = stderr(&o);
        assert_eq!(o.status.code(), Some(130), "{sig}: {rest}{e}");
        assert!(e.contains("interrupted: stopping after iteration"), "{e}");
        assert!(
            e.contains("wrote --save") && e.contains("--json") && e.contains("--record"),
            "{e}"
        );
        let m: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
        let done = m["interrupted_after"].as_u64().expect("interrupted_after");
        assert_eq!(m["iterations"].as_array().unwrap().len() as u64, done);
        assert!(done < 100);
        let o = horde(&["eval", "--load", s(&ck), "--json", "-"]);
        let v: serde_json::Value = serde_json::from_str(&ok(&o)).unwrap();
        assert_eq!(v["iteration"].as_u64(), Some(done));
        assert!(rec.exists());
        for f in [&json, &ck, &rec] {
            std::fs::remove_file(f).unwrap();
        }
    }
    std::fs::remove_dir_all(&d).ok();
}

#[test]
fn bench_physics_runs_from_anywhere_and_says_what_it_runs() {
    let d = tmpdir("bench");
    let o = exe()
        .args([
            "bench",
            "physics",
            "--num-envs",
            "16",
            "--steps",
            "10",
            "--warmup",
            "2",
        ])
        .current_dir(&d)
        .output()
        .unwrap();
    let out = ok(&o);
    assert!(
        out.contains("cartpole.xml (built in)") && out.contains("diverged"),
        "{out}"
    );
    let o = exe()
        .args(["bench", "physics", "--num-envs", "16", "--steps", "10"])
        .current_dir(&d)
        .output()
        .unwrap();
    ok(&o);
    assert!(
        stderr(&o).contains("--steps 10 is below --warmup 50")
            && stderr(&o).contains("50 untimed warm-up steps"),
        "{}",
        stderr(&o)
    );
    std::fs::remove_dir_all(&d).ok();
}

#[test]
fn slow_sizes_and_first_iterations_warn_with_an_estimate() {
    // HORDE_SLOW_SECS=0: every size counts as slow, so the warning shows.
    let run = |args: &[&str]| {
        exe()
            .args(args)
            .env("HORDE_SLOW_SECS", "0")
            .output()
            .unwrap()
    };
    let o = run(&[
        "bench",
        "physics",
        "--num-envs",
        "16",
        "--steps",
        "10",
        "--warmup",
        "2",
    ]);
    ok(&o);
    assert!(
        stderr(&o).contains("num_envs 16: this size will take about"),
        "{}",
        stderr(&o)
    );
    let o = run(&[
        "bench",
        "env",
        "--num-envs",
        "16",
        "--steps",
        "10",
        "--warmup",
        "2",
    ]);
    ok(&o);
    assert!(
        stderr(&o).contains("num_envs 16: this size will take about"),
        "{}",
        stderr(&o)
    );
    let o = run(SMALL);
    ok(&o);
    assert!(
        stderr(&o).contains("iteration 1 will take about")
            && stderr(&o).contains("32 control steps of 16 envs"),
        "{}",
        stderr(&o)
    );
    // Without the override a small run says nothing of the kind.
    let o = horde(SMALL);
    ok(&o);
    assert!(!stderr(&o).contains("will take about"), "{}", stderr(&o));
}

#[test]
fn budgets_and_stop_after_say_what_happens() {
    let o = horde(&["train", "--total-steps", "20000", "--stop-after", "0"]);
    ok(&o);
    assert!(
        stderr(&o).contains("training runs 2 iterations = 16,384 env steps"),
        "{}",
        stderr(&o)
    );
    assert!(!stdout(&o).contains("--resume"), "{}", stdout(&o));
    assert!(stdout(&o).contains("nothing was saved"), "{}", stdout(&o));
    // The default budget is 98 % used: no note.
    let o = horde(&["train", "--stop-after", "0"]);
    assert!(!stderr(&o).contains("whole number"), "{}", stderr(&o));
}

#[test]
fn errors_say_each_thing_once_and_help_shows_no_rust_internals() {
    let d = tmpdir("msgs");
    let e = failed(&horde(&["train", "--config", s(&d.join("missing.toml"))]));
    assert_eq!(e.matches("os error 2").count(), 1, "{e}");
    let e = failed(&horde(&[
        "eval",
        "--load",
        s(&d.join("missing.safetensors")),
    ]));
    assert_eq!(e.matches("missing.safetensors").count(), 1, "{e}");
    assert_eq!(e.matches("os error 2").count(), 1, "{e}");
    let bad = d.join("bad.json");
    std::fs::write(&bad, "{").unwrap();
    let e = failed(&horde(&["replay", s(&bad), "-o", s(&d.join("p.html"))]));
    assert_eq!(e.matches("EOF while parsing").count(), 1, "{e}");
    assert_eq!(e.matches("bad.json").count(), 1, "{e}");
    for cmd in [
        &["train"][..],
        &["eval"],
        &["env", "rollout"],
        &["bench", "physics"],
        &["bench", "env"],
        &["bench", "train"],
        &["sweep"],
        &["tradeoff"],
        &["seeds"],
        &["wallclock"],
        &["replay"],
        &["model", "info"],
    ] {
        let mut a = cmd.to_vec();
        a.push("--help");
        let h = ok(&horde(&a));
        assert!(!h.contains("::") && !h.contains("horde_"), "{cmd:?}:\n{h}");
    }
    std::fs::remove_dir_all(&d).ok();
}

#[test]
fn eval_json_takes_a_path() {
    let d = tmpdir("eval");
    let (ck, out) = (d.join("ck.safetensors"), d.join("e.json"));
    ok(&exe()
        .args(small(&["--quiet", "--save", s(&ck)]))
        .output()
        .unwrap());
    let text = ok(&horde(&["eval", "--load", s(&ck), "--json", s(&out)]));
    assert!(text.contains("eval: mean return"), "{text}");
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
    assert!(v["eval_return"].is_number());
    // A bare --json is stdout, as before.
    let v: serde_json::Value =
        serde_json::from_str(&ok(&horde(&["eval", "--json", "--load", s(&ck)]))).unwrap();
    assert!(v["eval_return"].is_number());
    std::fs::remove_dir_all(&d).ok();
}
