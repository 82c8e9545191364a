//! `horde sweep`, `horde tradeoff`, `horde seeds` and `horde wallclock` end
//! to end: the table / JSON / SVG formats on small runs, up-front rejection
//! of impossible combinations, `horde seeds` rows equal to `horde train` runs, the wall-clock table update, and the two predict-then-run
//! checks of the course on real runs (those two train real policies and are
//! only run in release builds, as `cargo test --release` does).

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// Every test here runs real workloads through the binary; they take turns,
/// so the throughput comparison is not disturbed by its neighbours.
static SERIAL: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn serial() -> std::sync::MutexGuard<'static, ()> {
    SERIAL.lock().unwrap_or_else(|e| e.into_inner())
}

fn horde(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_horde"))
        .args(args)
        .output()
        .expect("running horde")
}

fn ok(out: &Output) -> String {
    assert!(
        out.status.success(),
        "status {}\nstdout: {}\nstderr: {}",
        out.status,
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout.clone()).expect("utf-8 stdout")
}

fn failed(out: &Output) -> String {
    assert!(
        !out.status.success(),
        "expected a failure, got stdout: {}",
        String::from_utf8_lossy(&out.stdout)
    );
    String::from_utf8_lossy(&out.stderr).into_owned()
}

/// A fresh temporary directory for one test.
fn temp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("horde-exp-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

fn read_json(p: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap()
}

/// Minimal XML well-formedness: every element is closed in order, the root
/// is `<svg>`; returns the element names in document order.
fn xml_elements(doc: &str) -> Vec<String> {
    let mut stack: Vec<String> = Vec::new();
    let mut names = Vec::new();
    let mut rest = doc.trim();
    assert!(rest.starts_with("<svg"), "not an SVG document");
    while let Some(i) = rest.find('<') {
        let text = &rest[..i];
        assert!(!text.contains('>'), "stray '>' in text {text:?}");
        let end = rest[i..].find('>').expect("unclosed tag") + i;
        let tag = &rest[i + 1..end];
        assert!(!tag.contains('<'), "'<' inside tag {tag:?}");
        assert_eq!(
            tag.matches('"').count() % 2,
            0,
            "unbalanced quotes in {tag:?}"
        );
        if let Some(name) = tag.strip_prefix('/') {
            assert_eq!(
                stack.pop().as_deref(),
                Some(name.trim()),
                "mismatched </{name}>"
            );
        } else if !tag.starts_with('!') && !tag.starts_with('?') {
            let name = tag
                .split(|c: char| c.is_whitespace() || c == '/')
                .next()
                .unwrap()
                .to_string();
            assert!(!name.is_empty(), "empty tag name");
            names.push(name.clone());
            if !tag.ends_with('/') {
                stack.push(name);
            }
        }
        rest = &rest[end + 1..];
        if stack.is_empty() {
            assert!(rest.trim().is_empty(), "content after the root element");
            break;
        }
    }
    assert!(stack.is_empty(), "unclosed elements {stack:?}");
    names
}

fn check_series(svg: &str, ids: &[&str], points_per_series: usize) {
    let names = xml_elements(svg);
    assert!(names.contains(&"path".to_string()));
    for id in ids {
        let path = format!("class=\"series\" data-series=\"{id}\"");
        assert!(
            svg.contains(&path) || svg.contains(&format!("data-series=\"{id}\" class=\"series\"")),
            "no series {id}"
        );
    }
    assert_eq!(
        svg.matches("class=\"point\"").count(),
        ids.len() * points_per_series,
        "one marker per point"
    );
}

fn row(rows: &[serde_json::Value], n: u64) -> &serde_json::Value {
    rows.iter()
        .find(|r| r["num_envs"] == n)
        .unwrap_or_else(|| panic!("no row for num_envs {n}"))
}

#[test]
fn sweep_prints_table_and_writes_json_and_svg() {
    let _serial = serial();
    let d = temp_dir("sweep");
    let (json, svg) = (d.join("sweep.json"), d.join("sweep.svg"));
    let out = ok(&horde(&[
        "sweep",
        "--num-envs",
        "8,4",
        "--num-steps",
        "16",
        "--warmup",
        "1",
        "--repeats",
        "2",
        "--sample-steps",
        "128",
        "--threads",
        "1",
        "--quiet",
        "--json",
        s(&json),
        "--plot",
        s(&svg),
    ]));
    let lines: Vec<&str> = out.lines().collect();
    assert_eq!(lines[0], " num_envs   env-steps/sec   sec/iter", "{out}");
    // Rows sorted by num_envs, whatever order they were asked in.
    assert!(lines[1].starts_with("        4   "), "{out}");
    assert!(lines[2].starts_with("        8   "), "{out}");
    assert_eq!(
        lines[1..3].iter().filter(|l| l.contains("<- peak")).count(),
        1,
        "{out}"
    );
    assert!(lines[3].starts_with("peak: "), "{out}");
    assert!(
        out.contains(
            "median of 2 interleaved timed samples of at least 128 env steps after 1 warm-up"
        ),
        "{out}"
    );

    let r = read_json(&json);
    assert_eq!(r["format"], "horde-sweep");
    assert_eq!(r["version"], 1);
    assert_eq!(r["task"], "cartpole");
    assert_eq!(r["meta"]["repeats"], 2);
    assert_eq!(r["meta"]["num_steps"], 16);
    assert_eq!(r["meta"]["threads"], 1);
    let rows = r["rows"].as_array().unwrap();
    assert_eq!(rows.len(), 2);
    let mut best = (0, 0.0);
    for n in [4u64, 8] {
        let row = row(rows, n);
        let sps = row["env_steps_per_sec"].as_f64().unwrap();
        let sec = row["sec_per_iter"].as_f64().unwrap();
        assert!(sps > 0.0 && sec > 0.0);
        // Throughput is the batch over the median iteration time.
        assert!(
            (sps * sec - (n * 16) as f64).abs() < 1e-6 * sps * sec,
            "{row}"
        );
        if sps > best.1 {
            best = (n, sps);
        }
    }
    assert_eq!(r["analysis"]["peak"]["num_envs"], best.0);
    let m = r["meta"]["measurements"].as_array().unwrap();
    assert_eq!(m.len(), 2);
    assert_eq!(m[0]["samples_s"].as_array().unwrap().len(), 2);
    // Samples of at least 128 env steps: 2 iterations of 4 x 16, 1 of 8 x 16.
    let per_sample =
        |n: u64| m.iter().find(|x| x["num_envs"] == n).unwrap()["iterations_per_sample"].as_u64();
    assert_eq!((per_sample(4), per_sample(8)), (Some(2), Some(1)));

    let svg = std::fs::read_to_string(&svg).unwrap();
    check_series(&svg, &["env_steps_per_sec"], 2);
    assert!(svg.contains("log2 scale"));
    std::fs::remove_dir_all(&d).ok();
}

#[test]
fn tradeoff_prints_table_and_writes_json_and_svg() {
    let _serial = serial();
    let d = temp_dir("tradeoff");
    let (json, svg) = (d.join("t.json"), d.join("t.svg"));
    let args = |threads: &'static str| {
        vec![
            "tradeoff",
            "--num-envs",
            "4,8",
            "--total-steps",
            "512",
            "--num-steps",
            "16",
            "--eval-envs",
            "4",
            "--eval-steps",
            "30",
            "--seed",
            "3",
            "--quiet",
            "--threads",
            threads,
        ]
    };
    let mut a = args("1");
    a.extend(["--json", s(&json), "--plot", s(&svg)]);
    let out = ok(&horde(&a));
    let lines: Vec<&str> = out.lines().collect();
    assert_eq!(
        lines[0], " num_envs   env-steps/s   gradient updates   eval return",
        "{out}"
    );
    // 512 steps = 8 iterations of 4 x 16 or 4 of 8 x 16; 4 epochs x 4 minibatches.
    assert!(lines[1].starts_with("        4 "), "{out}");
    assert_eq!(&lines[1][26..42], "             128", "{out}");
    assert!(lines[2].starts_with("        8 "), "{out}");
    assert_eq!(&lines[2][26..42], "              64", "{out}");
    assert!(out.contains("seed 3"), "{out}");

    let r = read_json(&json);
    assert_eq!(r["format"], "horde-tradeoff");
    assert_eq!(r["total_steps"], 512);
    assert_eq!(r["seed"], 3);
    let rows = r["rows"].as_array().unwrap();
    assert_eq!(rows.len(), 2);
    assert_eq!(row(rows, 4)["gradient_updates"], 128);
    assert_eq!(row(rows, 8)["gradient_updates"], 64);
    for row in rows {
        let ret = row["eval_return"].as_f64().unwrap();
        assert!((1.0..=30.0).contains(&ret), "{row}");
        assert!(row["env_steps_per_sec"].as_f64().unwrap() > 0.0);
    }
    let runs = r["meta"]["runs"].as_array().unwrap();
    assert_eq!(runs[0]["iterations"], 8);
    assert_eq!(runs[1]["env_steps"], 512);

    // The runs are seeded: another thread count gives the same returns.
    let again = ok(&horde(&args("2")));
    let returns = |t: &str| -> Vec<String> {
        t.lines()
            .skip(1)
            .take(2)
            .map(|l| l[45..56].to_string())
            .collect()
    };
    assert_eq!(returns(&out), returns(&again), "{out}\n{again}");

    let svg = std::fs::read_to_string(&svg).unwrap();
    check_series(&svg, &["eval_return", "env_steps_per_sec"], 2);
    assert!(svg.contains("512 env-steps per run · seed 3"));
    std::fs::remove_dir_all(&d).ok();
}

#[test]
fn impossible_combinations_are_rejected_up_front() {
    let _serial = serial();
    let d = temp_dir("reject");
    let json = d.join("never.json");
    // A 300k budget is less than one iteration of 4096 envs x 128 steps.
    let err = failed(&horde(&[
        "tradeoff",
        "--num-envs",
        "16,4096",
        "--total-steps",
        "300000",
        "--json",
        s(&json),
    ]));
    assert!(
        err.contains("num_envs 4096") && err.contains("total_steps"),
        "{err}"
    );
    assert!(
        !err.contains("training"),
        "it must fail before training: {err}"
    );
    assert!(!json.exists());
    let err = failed(&horde(&["tradeoff", "--num-envs", "64,16,64"]));
    assert!(
        err.contains("num_envs 64 is listed more than once"),
        "{err}"
    );
    // 4 minibatches cannot split 3 envs x 1 step.
    let err = failed(&horde(&[
        "sweep",
        "--num-envs",
        "8,3",
        "--num-steps",
        "1",
        "--json",
        s(&json),
    ]));
    assert!(
        err.contains("num_envs 3") && err.contains("num_minibatches"),
        "{err}"
    );
    let err = failed(&horde(&["sweep", "--num-envs", "8", "--repeats", "0"]));
    assert!(err.contains("repeats"), "{err}");
    let err = failed(&horde(&["sweep", "--num-envs", "8", "--task", "nope"]));
    assert!(err.contains("nope"), "{err}");
    assert!(!json.exists());
    std::fs::remove_dir_all(&d).ok();
}

const TINY_TRAIN: &str = "--total-steps 2048 --num-envs 16 --eval-envs 4 --eval-steps 20";

#[test]
fn wallclock_upserts_its_tier_and_rewrites_the_readme_table() {
    let _serial = serial();
    let d = temp_dir("wallclock");
    let (csv, readme) = (d.join("wallclock.csv"), d.join("README.md"));
    let csv_before = "tier,device,wall_s,status,measured_at,horde_version\n\
        gpu-1x,1 datacenter GPU,,pending,,\n\
        cpu-old,\"Old CPU, 4 cores\",99.500,measured,2026-01-01T00:00:00Z,0.0.1\n";
    std::fs::write(&csv, csv_before).unwrap();
    let readme_before = "# project\n\nintro\n\n<!-- wallclock:begin -->\nstale table\n<!-- wallclock:end -->\n\nafter\n";
    std::fs::write(&readme, readme_before).unwrap();
    let args = [
        "wallclock",
        "--csv",
        s(&csv),
        "--update-readme",
        s(&readme),
        "--tier",
        "cpu-test",
        "--train-args",
        TINY_TRAIN,
    ];
    let out = ok(&horde(&args));
    assert!(out.contains("tier cpu-test, run default: "), "{out}");

    let text = std::fs::read_to_string(&csv).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines.len(), 4, "{text}");
    // Other tiers are kept as they were, in their order; a table from before
    // the run column holds default runs.
    assert_eq!(
        lines[..3],
        [
            "tier,device,run,wall_s,status,measured_at,horde_version",
            "gpu-1x,1 datacenter GPU,default,,pending,,",
            "cpu-old,\"Old CPU, 4 cores\",default,99.500,measured,2026-01-01T00:00:00Z,0.0.1"
        ]
    );
    let new = lines[3];
    assert!(new.starts_with("cpu-test,"), "{new}");
    assert!(
        new.contains(",measured,") && new.ends_with(",0.1.0"),
        "{new}"
    );
    assert!(
        new.contains("logical core"),
        "device from /proc/cpuinfo: {new}"
    );
    let wall: f64 = new
        .rsplit(',')
        .nth(3)
        .unwrap()
        .parse()
        .expect("wall_s is a number");
    assert!(wall > 0.0 && wall < 600.0, "{new}");
    let stamp = new.rsplit(',').nth(1).unwrap();
    assert!(
        stamp.len() == 20 && stamp.starts_with("20") && stamp.ends_with('Z'),
        "{stamp}"
    );

    let md = std::fs::read_to_string(&readme).unwrap();
    assert!(md.starts_with("# project\n\nintro\n\n<!-- wallclock:begin -->\n| tier |"));
    assert!(md.ends_with("<!-- wallclock:end -->\n\nafter\n"), "{md}");
    assert!(!md.contains("stale table"));
    assert!(
        md.contains("| cpu-test | ") && md.contains("| gpu-1x |"),
        "{md}"
    );
    assert!(
        md.contains("not yet measured") && md.contains("99.5 s"),
        "{md}"
    );

    // Measuring again replaces the tier's row instead of adding one.
    ok(&horde(&args));
    let text = std::fs::read_to_string(&csv).unwrap();
    assert_eq!(text.lines().count(), 4, "{text}");
    assert_eq!(text.matches("cpu-test,").count(), 1, "{text}");
    assert_eq!(
        std::fs::read_to_string(&readme)
            .unwrap()
            .matches("| cpu-test |")
            .count(),
        1
    );
    // Another task is a row of its own, named by the arguments it ran with.
    let mut task_args = args.to_vec();
    task_args.extend(["--task", "hopper"]);
    let out = ok(&horde(&task_args));
    assert!(out.contains("tier cpu-test, run --task hopper: "), "{out}");
    let text = std::fs::read_to_string(&csv).unwrap();
    assert_eq!(text.lines().count(), 5, "{text}");
    assert!(
        text.lines().nth(4).unwrap().starts_with("cpu-test,") && text.contains(",--task hopper,"),
        "{text}"
    );
    let md = std::fs::read_to_string(&readme).unwrap();
    assert!(md.contains("| `horde train --task hopper` |"), "{md}");
    let err = failed(&horde(&["wallclock", "--csv", s(&csv), "--task", "hoper"]));
    assert!(err.contains("hoper"), "{err}");
    assert_eq!(std::fs::read_to_string(&csv).unwrap(), text);
    std::fs::remove_dir_all(&d).ok();
}

#[test]
fn wallclock_failures_write_nothing() {
    let _serial = serial();
    let d = temp_dir("wallclock-fail");
    let (csv, readme) = (d.join("wallclock.csv"), d.join("README.md"));
    let csv_before = "tier,device,wall_s,status,measured_at,horde_version\ngpu-1x,GPU,,pending,,\n";
    let readme_before = "a\n<!-- wallclock:begin -->\n<!-- wallclock:end -->\n";
    std::fs::write(&csv, csv_before).unwrap();
    std::fs::write(&readme, readme_before).unwrap();
    // The training run itself fails.
    let err = failed(&horde(&[
        "wallclock",
        "--csv",
        s(&csv),
        "--update-readme",
        s(&readme),
        "--train-args",
        "--num-envs 0",
    ]));
    assert!(
        err.contains("training run") && err.contains("failed"),
        "{err}"
    );
    assert!(err.contains("num_envs"), "the train error is shown: {err}");
    assert!(err.contains("nothing was written"), "{err}");
    assert_eq!(std::fs::read_to_string(&csv).unwrap(), csv_before);
    assert_eq!(std::fs::read_to_string(&readme).unwrap(), readme_before);
    // A README without the markers is refused before anything is measured.
    std::fs::write(&readme, "no markers here\n").unwrap();
    let err = failed(&horde(&[
        "wallclock",
        "--csv",
        s(&csv),
        "--update-readme",
        s(&readme),
        "--train-args",
        TINY_TRAIN,
    ]));
    assert!(err.contains("wallclock:begin"), "{err}");
    assert_eq!(std::fs::read_to_string(&csv).unwrap(), csv_before);
    // A malformed table is refused, naming the file it read.
    let other = d.join("other.csv");
    std::fs::write(&other, "not,a,wallclock,table\n").unwrap();
    let err = failed(&horde(&[
        "wallclock",
        "--csv",
        s(&other),
        "--train-args",
        TINY_TRAIN,
    ]));
    assert!(err.contains("other.csv: line 1"), "{err}");
    assert!(!err.contains("wallclock.csv"), "{err}");
    assert_eq!(
        std::fs::read_to_string(&other).unwrap(),
        "not,a,wallclock,table\n"
    );
    // A missing README is an error naming it.
    let err = failed(&horde(&[
        "wallclock",
        "--csv",
        s(&csv),
        "--update-readme",
        s(&d.join("NOPE.md")),
        "--train-args",
        TINY_TRAIN,
    ]));
    assert!(err.contains("NOPE.md"), "{err}");
    assert_eq!(err.matches("os error").count(), 1, "{err}");
    std::fs::remove_dir_all(&d).ok();
}

#[test]
fn wallclock_starts_a_new_table_with_pending_gpu_tiers() {
    let _serial = serial();
    let d = temp_dir("wallclock-new");
    let csv = d.join("wallclock.csv");
    // Run where a README.md with the markers lies: without --update-readme
    // it is not touched.
    let readme_before = "a\n<!-- wallclock:begin -->\nold\n<!-- wallclock:end -->\n";
    std::fs::write(d.join("README.md"), readme_before).unwrap();
    ok(&Command::new(env!("CARGO_BIN_EXE_horde"))
        .args(["wallclock", "--csv", s(&csv), "--train-args", TINY_TRAIN])
        .current_dir(&d)
        .output()
        .unwrap());
    assert_eq!(
        std::fs::read_to_string(d.join("README.md")).unwrap(),
        readme_before
    );
    let text = std::fs::read_to_string(&csv).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(
        lines[0],
        "tier,device,run,wall_s,status,measured_at,horde_version"
    );
    let pending: Vec<&&str> = lines.iter().filter(|l| l.contains(",pending,")).collect();
    assert!(!pending.is_empty(), "{text}");
    for l in pending {
        assert!(l.starts_with("gpu-"), "{l}");
        // Pending tiers carry no number: never estimated.
        assert!(l.ends_with(",default,,pending,,"), "{l}");
    }
    assert_eq!(
        lines.iter().filter(|l| l.starts_with("cpu-local,")).count(),
        1,
        "{text}"
    );
    std::fs::remove_dir_all(&d).ok();
}

/// Predict, then run: 256 envs run whole PPO iterations faster than 16
/// (shape only): the per-step and per-minibatch fixed costs (thread
/// hand-offs, policy inference on a handful of rows, the Adam step) are
/// amortised over more envs, and the fused, block-by-block update keeps its
/// cost per env step flat as minibatches grow. Measured on this 2-core
/// machine: +14 % to +18 % on a quiet machine; with one or two busy loops
/// competing for the cores, 256 envs still won every sweep (+4 % to +90 %).
/// The sweep's samples are equal windows of env steps (16 iterations of 16
/// envs against one of 256), so that load from other processes falls alike on
/// both; three sweeps are taken and each num_envs keeps its best.
///
/// In the slow suite (`cargo test --release -- --ignored`): it times the
/// machine, so it can fail on a correct build when other processes load the
/// cores.
#[test]
#[ignore = "slow suite (timing): cargo test --release -- --ignored"]
fn predict_then_run_256_envs_outrun_16() {
    let _serial = serial();
    let d = temp_dir("predict-sweep");
    let json = d.join("sweep.json");
    let mut best = [0.0f64; 2];
    let mut reports = Vec::new();
    for _ in 0..3 {
        ok(&horde(&[
            "sweep",
            "--num-envs",
            "16,256",
            "--warmup",
            "1",
            "--repeats",
            "5",
            "--quiet",
            "--json",
            s(&json),
        ]));
        let r = read_json(&json);
        let rows = r["rows"].as_array().unwrap();
        for (b, n) in best.iter_mut().zip([16, 256]) {
            *b = b.max(row(rows, n)["env_steps_per_sec"].as_f64().unwrap());
        }
        reports.push(r["rows"].clone());
    }
    assert!(
        best[1] > best[0],
        "best env-steps/sec: 16 envs {:.0}, 256 envs {:.0}; sweeps: {reports:?}",
        best[0],
        best[1]
    );
    std::fs::remove_dir_all(&d).ok();
}

/// Predict, then run: at a fixed 300k env-step budget, 256 envs take 4x fewer
/// gradient updates than 64 and learn less (seed 0).
#[test]
#[cfg_attr(debug_assertions, ignore = "real training runs: run with --release")]
fn predict_then_run_64_envs_learn_more_than_256_at_300k() {
    let _serial = serial();
    let d = temp_dir("predict-tradeoff");
    let json = d.join("tradeoff.json");
    ok(&horde(&[
        "tradeoff",
        "--num-envs",
        "64,256",
        "--total-steps",
        "300000",
        "--seed",
        "0",
        "--quiet",
        "--json",
        s(&json),
    ]));
    let r = read_json(&json);
    let rows = r["rows"].as_array().unwrap();
    let get = |n, k: &str| row(rows, n)[k].as_f64().unwrap();
    assert_eq!(
        get(64, "gradient_updates"),
        4.0 * get(256, "gradient_updates")
    );
    assert!(
        get(64, "eval_return") > get(256, "eval_return"),
        "64 envs should beat 256 at 300k steps: {r}"
    );
    std::fs::remove_dir_all(&d).ok();
}

#[test]
fn seeds_runs_each_seed_as_train_does_and_summarises_the_band() {
    let _serial = serial();
    let d = temp_dir("seeds");
    let (json, svg, cmp) = (d.join("s.json"), d.join("s.svg"), d.join("cmp.json"));
    let small = [
        "--num-envs",
        "8",
        "--num-steps",
        "16",
        "--total-steps",
        "512",
        "--eval-envs",
        "4",
        "--eval-steps",
        "30",
    ];
    // Another band to compare with: two seeds, eval returns only.
    std::fs::write(
        &cmp,
        r#"{"format":"horde-seeds","label":"other",
            "rows":[{"seed":0,"eval_return":20.0},{"seed":1,"eval_return":25.0}]}"#,
    )
    .unwrap();
    let mut a = vec!["seeds", "--seeds", "3-7,11", "--quiet", "--threads", "1"];
    a.extend(small);
    let curves = d.join("c.svg");
    a.extend(["--json", s(&json), "--plot", s(&svg), "--compare", s(&cmp)]);
    a.extend(["--curve-plot", s(&curves)]);
    let out = ok(&horde(&a));
    let lines: Vec<&str> = out.lines().collect();
    assert_eq!(lines[0], "    seed   eval return    train return", "{out}");
    let r = read_json(&json);
    assert_eq!(r["format"], "horde-seeds");
    let rows = r["rows"].as_array().unwrap();
    let seeds: Vec<u64> = rows.iter().map(|r| r["seed"].as_u64().unwrap()).collect();
    assert_eq!(seeds, vec![3, 4, 5, 6, 7, 11]);
    // Each row is the run `horde train --seed S` gives with the same config.
    for seed in [4u64, 11] {
        let t = d.join(format!("train{seed}.json"));
        let seed_s = seed.to_string();
        let mut a = vec!["train", "--seed", &seed_s, "--json", s(&t)];
        a.extend(small);
        ok(&horde(&a));
        let t = read_json(&t);
        let row = rows.iter().find(|r| r["seed"] == seed).unwrap();
        assert_eq!(row["eval_return"], t["eval_return"], "seed {seed}");
        assert_eq!(row["final_params_sha256"], t["final_params_sha256"]);
        let curve: Vec<serde_json::Value> = t["iterations"]
            .as_array()
            .unwrap()
            .iter()
            .map(|i| i["charts/episode_return"].clone())
            .collect();
        assert_eq!(curve.len(), 4, "512 steps of 8 x 16");
        assert_eq!(row["episode_return"].as_array().unwrap(), &curve);
    }
    assert_ne!(
        rows[0]["final_params_sha256"],
        rows[1]["final_params_sha256"]
    );
    // The summary is that of the rows; one complete group of five (3-7).
    let mut evals: Vec<f64> = rows
        .iter()
        .map(|r| r["eval_return"].as_f64().unwrap())
        .collect();
    let group: Vec<f64> = evals[..5].to_vec();
    evals.sort_by(f64::total_cmp);
    let summary = &r["summary"];
    assert_eq!(summary["seeds"], 6);
    assert_eq!(
        summary["median"].as_f64().unwrap(),
        (evals[2] + evals[3]) / 2.0
    );
    assert_eq!(summary["min"].as_f64().unwrap(), evals[0]);
    assert_eq!(summary["max"].as_f64().unwrap(), evals[5]);
    let groups = summary["group_medians"].as_array().unwrap();
    assert_eq!(groups.len(), 1);
    let mut g = group.clone();
    g.sort_by(f64::total_cmp);
    assert_eq!(groups[0]["median"].as_f64().unwrap(), g[2]);
    assert!(
        out.contains(&format!("median {:.1}", (evals[2] + evals[3]) / 2.0)),
        "{out}"
    );
    assert!(out.contains("other: median 22.5"), "{out}");
    let svg = std::fs::read_to_string(&svg).unwrap();
    check_series(&svg, &["band-0", "band-1"], 4);
    assert!(svg.contains("other (2 seeds)"));
    // 512 steps of 8 x 16 = 4 iterations; the compared band has no curves.
    let curves = std::fs::read_to_string(&curves).unwrap();
    xml_elements(&curves);
    for id in ["median-0", "q1-0", "q3-0"] {
        assert!(curves.contains(&format!("data-series=\"{id}\"")), "{id}");
    }
    // No seed in common with "other": no paired line. Against its own band,
    // a rerun of two of its seeds agrees at every iteration.
    assert!(!out.contains("paired by seed"), "{out}");
    let mut a = vec!["seeds", "--seeds", "4,11", "--quiet", "--compare", s(&json)];
    a.extend(small);
    let again = ok(&horde(&a));
    let paired = format!(
        "paired by seed with horde {} (2 common seeds): same training return \
         in 2 at iteration 1, 2 at 4;",
        env!("CARGO_PKG_VERSION")
    );
    assert!(again.contains(&paired), "{again}");

    // `--from` redraws a stored report without training: the same table and
    // the same curves, byte for byte.
    let (curves2, svg2) = (d.join("c2.svg"), d.join("s2.svg"));
    let a = ["seeds", "--from", s(&json), "--compare", s(&cmp), "--quiet"];
    let mut a = a.to_vec();
    a.extend(["--curve-plot", s(&curves2), "--plot", s(&svg2)]);
    let redrawn = ok(&horde(&a));
    assert!(out.starts_with(&redrawn), "{redrawn}\nvs\n{out}");
    assert!(redrawn.contains("other: median 22.5"), "{redrawn}");
    assert_eq!(std::fs::read_to_string(&curves2).unwrap(), curves);
    assert_eq!(std::fs::read_to_string(&svg2).unwrap(), svg);
    let err = failed(&horde(&[
        "seeds",
        "--from",
        s(&json),
        "--json",
        s(&d.join("x.json")),
    ]));
    assert!(err.contains("--from") && err.contains("--json"), "{err}");
    let err = failed(&horde(&["seeds", "--from", s(&d.join("missing.json"))]));
    assert!(err.contains("missing.json"), "{err}");

    // Bad input is rejected before any training, naming what is wrong.
    let none = d.join("never.json");
    for (bad, what) in [
        (vec!["seeds", "--seeds", "5-2"], "range end below its start"),
        (
            vec!["seeds", "--seeds", "1,2,1"],
            "seed 1 appears more than once",
        ),
        (vec!["seeds", "--seeds", "0", "--num-envs", "0"], "num_envs"),
        (vec!["seeds", "--seeds", "0", "--task", "nope"], "nope"),
        (
            vec!["seeds", "--seeds", "0", "--compare", "/nonexistent/x.json"],
            "x.json",
        ),
    ] {
        let mut a = bad.clone();
        a.extend(["--json", s(&none)]);
        let err = failed(&horde(&a));
        assert!(err.contains(what), "{bad:?}: {err}");
        assert!(
            !err.contains("eval return"),
            "trained before failing: {err}"
        );
    }
    assert!(!none.exists());
    std::fs::remove_dir_all(&d).ok();
}
