//! The replay page in a real headless browser (Debian's chromium).
//!
//! Builds a synthetic recording of cartpoles (a simple cart-pole model with a
//! controller that gets better with the iteration, envs falling and being
//! reset, drawn from the cartpole's MJCF scene), turns it into a page with
//! `horde replay`, loads the page in headless chromium and checks: no
//! console messages and no recorded JS errors, the page's self-check says
//! `ok`, and the canvas frames are non-blank and change. Then the same for
//! real recordings of short `horde train --record` runs of a planar task
//! (Hopper, side view) and of Ant (perspective). A page with an injected
//! error must be reported as broken, so the check can fail.
//!
//! Without a browser the test prints `SKIPPED: chromium not installed` to
//! stderr and passes — except under `CI=true`, where it fails.
//!
//! `HORDE_CHROMIUM=PATH` picks the browser binary; `HORDE_UPDATE_SCREENSHOT=1`
//! also copies the screenshot to docs/replay.png.

use horde_lab::recording::{IterationStats, Recorder, Recording};
use horde_lab::scene::{scene, Poser};
use horde_lab::sweep_analysis::SweepPoint;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

const NUM_ENVS: usize = 64;

/// Writes to the real stderr, past the test harness's output capture, so a
/// skip is visible in a passing `cargo test` run.
macro_rules! loud {
    ($($t:tt)*) => {{
        use std::io::Write as _;
        let _ = writeln!(std::io::stderr(), $($t)*);
    }};
}
const ANGLE_LIMIT: f64 = 0.2095;
const CART_LIMIT: f64 = 2.4;

/// xorshift64*: a tiny deterministic generator for the synthetic data.
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        (self.0.wrapping_mul(0x2545_f491_4f6c_dd1d) >> 11) as f64 / (1u64 << 53) as f64
    }
    fn uniform(&mut self, a: f64) -> f64 {
        (2.0 * self.next() - 1.0) * a
    }
}

/// One control step (two 10 ms Euler substeps) of the classic cart-pole
/// equations; state (x, xdot, theta, thetadot), theta = 0 upright.
fn step(s: &mut [f64; 4], u: f64) {
    let force = 10.0 * u.clamp(-1.0, 1.0);
    let (mc, mp, l, g) = (1.0, 0.1, 0.5, 9.81);
    let m = mc + mp;
    for _ in 0..2 {
        let (st, ct) = s[2].sin_cos();
        let tmp = (force + mp * l * s[3] * s[3] * st) / m;
        let a_th = (g * st - ct * tmp) / (l * (4.0 / 3.0 - mp * ct * ct / m));
        let a_x = tmp - mp * l * a_th * ct / m;
        s[0] += 0.01 * s[1];
        s[1] += 0.01 * a_x;
        s[2] += 0.01 * s[3];
        s[3] += 0.01 * a_th;
    }
}

/// Rolls out `frames` steps of NUM_ENVS envs at `skill` (0 = random, 1 =
/// deterministic controller), into the open clip of `rec` if given; returns
/// the mean episode length implied by the falls (env-steps / falls, capped
/// at the 500-step time limit).
fn rollout(
    mut rec: Option<(&mut Recorder, &mut Poser)>,
    rng: &mut Rng,
    skill: f64,
    frames: usize,
) -> f64 {
    let reset = |rng: &mut Rng| {
        [
            rng.uniform(0.05),
            rng.uniform(0.05),
            rng.uniform(0.05),
            rng.uniform(0.05),
        ]
    };
    let mut s: Vec<[f64; 4]> = (0..NUM_ENVS).map(|_| reset(rng)).collect();
    let mut falls = 0usize;
    for _ in 0..frames {
        let mut qpos = Vec::with_capacity(NUM_ENVS * 2);
        let mut fell = Vec::with_capacity(NUM_ENVS);
        for env in s.iter_mut() {
            let [x, v, th, w] = *env;
            let ctrl = 8.0 * th + 1.5 * w + 0.3 * x + 0.6 * v;
            let u = skill * ctrl + (1.0 - skill) * (rng.uniform(1.0) + 0.6 * rng.uniform(1.7));
            step(env, u);
            let f = env[2].abs() > ANGLE_LIMIT || env[0].abs() > CART_LIMIT;
            if f {
                falls += 1;
                *env = reset(rng);
            }
            fell.push(f);
            qpos.extend([env[0] as f32, env[2] as f32]);
        }
        if let Some((r, poser)) = rec.as_mut() {
            let mut poses = Vec::new();
            poser.poses(&qpos, &mut poses);
            r.push_frame_with_terminated(&poses, &fell).unwrap();
        }
    }
    ((NUM_ENVS * frames) as f64 / falls.max(1) as f64).min(500.0)
}

fn synthetic_recording() -> Recording {
    let iterations = 36u32;
    let config = serde_json::json!({"task": "cartpole", "num_envs": NUM_ENVS, "num_steps": 128, "seed": 0, "synthetic": true});
    let model = horde_mjcf::load_file(
        &Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/models/cartpole.xml"),
    )
    .unwrap();
    let mut poser = Poser::new(&model, NUM_ENVS).unwrap();
    let mut rec = Recorder::new("cartpole", scene(&model).unwrap(), 0.02, config).unwrap();
    rec.set_solve_threshold(Some(350.0));
    let mut rng = Rng(0x9e37_79b9_7f4a_7c15);
    let clip_at = [0u32, 6, 12, 20, 35];
    for it in 0..iterations {
        let skill = (f64::from(it) / f64::from(iterations - 1)).powf(0.8) * 0.55;
        // Only selected iterations keep a clip, as `horde train --record` does.
        let ret = if clip_at.contains(&it) {
            rec.begin_clip(&format!("iteration {it}"), it, NUM_ENVS)
                .unwrap();
            let ret = rollout(Some((&mut rec, &mut poser)), &mut rng, skill, 128);
            rec.end_clip().unwrap();
            ret
        } else {
            rollout(None, &mut rng, skill, 128)
        };
        rec.push_iteration(IterationStats {
            iteration: it,
            env_steps: u64::from(it + 1) * (NUM_ENVS as u64) * 128,
            episode_return_mean: Some(ret),
            eval_return: if it % 10 == 9 {
                Some(40.0 + 11.0 * f64::from(it))
            } else {
                None
            },
            env_steps_per_sec: 80_000.0 + 1500.0 * (f64::from(it) * 0.7).sin(),
            policy_loss: Some(-0.01 - 0.0004 * f64::from(it)),
            value_loss: Some(30.0 / (1.0 + f64::from(it))),
            entropy: Some(1.42 - 0.01 * f64::from(it)),
            approx_kl: Some(0.006),
        })
        .unwrap();
    }
    rec.begin_eval_clip("final eval", iterations - 1, NUM_ENVS)
        .unwrap();
    let eval = rollout(Some((&mut rec, &mut poser)), &mut rng, 1.0, 250);
    rec.end_clip().unwrap();
    rec.set_eval(eval, NUM_ENVS).unwrap();
    rec.set_sweep(
        [
            (16, 41_000.0),
            (64, 72_000.0),
            (256, 88_000.0),
            (1024, 61_000.0),
        ]
        .iter()
        .map(|&(num_envs, env_steps_per_sec)| SweepPoint {
            num_envs,
            env_steps_per_sec,
        })
        .collect(),
    )
    .unwrap();
    rec.finish()
}

/// The browser: `$HORDE_CHROMIUM` when set (and only that), else
/// `/usr/bin/chromium`, else `chromium` / `chromium-browser` on PATH.
fn find_chromium() -> Option<PathBuf> {
    if let Some(p) = std::env::var_os("HORDE_CHROMIUM") {
        let p = PathBuf::from(p);
        return p.is_file().then_some(p);
    }
    let fixed = PathBuf::from("/usr/bin/chromium");
    if fixed.is_file() {
        return Some(fixed);
    }
    let path = std::env::var_os("PATH")?;
    std::env::split_paths(&path)
        .flat_map(|d| ["chromium", "chromium-browser"].map(|n| d.join(n)))
        .find(|p| p.is_file())
}

/// A fresh scratch directory for this test run.
fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!(
        "horde-replay-browser-{}-{name}",
        std::process::id()
    ));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

struct BrowserRun {
    stdout: String,
    stderr: String,
}

/// Runs headless chromium on `url` with a fresh profile, killing it after two minutes.
fn chromium(browser: &Path, dir: &Path, url: &str, mode: &[String]) -> BrowserRun {
    let profile = dir.join(format!("profile-{}", mode.len()));
    let out_path = dir.join(format!("stdout-{}.txt", mode.len()));
    let err_path = dir.join(format!("stderr-{}.txt", mode.len()));
    let mut child = Command::new(browser)
        .args([
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--disable-quic",
            "--no-first-run",
            "--no-default-browser-check",
            "--disable-background-networking",
            "--disable-component-update",
            "--disable-sync",
            "--disable-extensions",
            "--disable-dev-shm-usage",
            "--hide-scrollbars",
            "--force-device-scale-factor=1",
            "--enable-logging=stderr",
            "--v=0",
            "--virtual-time-budget=4000",
            "--window-size=1440,1080",
        ])
        .arg(format!("--user-data-dir={}", profile.display()))
        .args(mode)
        .arg(url)
        .stdin(Stdio::null())
        .stdout(std::fs::File::create(&out_path).unwrap())
        .stderr(std::fs::File::create(&err_path).unwrap())
        .spawn()
        .expect("start chromium");
    let start = Instant::now();
    loop {
        if child.try_wait().unwrap().is_some() {
            break;
        }
        if start.elapsed() > Duration::from_secs(120) {
            let _ = child.kill();
            let _ = child.wait();
            panic!("chromium did not finish within 120 s on {url}");
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    BrowserRun {
        stdout: std::fs::read_to_string(&out_path).unwrap_or_default(),
        stderr: std::fs::read_to_string(&err_path).unwrap_or_default(),
    }
}

/// Console messages chromium logged for the page (`...:CONSOLE...` lines).
fn console_lines(stderr: &str) -> Vec<&str> {
    stderr.lines().filter(|l| l.contains(":CONSOLE")).collect()
}

/// The self-check JSON and body status from a `--dump-dom` of the page.
fn self_check(dom: &str) -> (String, serde_json::Value) {
    let body = dom
        .find("<body")
        .map(|i| &dom[i..])
        .unwrap_or_else(|| panic!("no <body> in the DOM dump:\n{dom}"));
    let tag = &body[..body.find('>').unwrap()];
    let status = tag
        .split("data-status=\"")
        .nth(1)
        .and_then(|s| s.split('"').next())
        .unwrap_or("missing")
        .to_string();
    let pre = dom
        .find("<pre id=\"selfcheck\"")
        .unwrap_or_else(|| panic!("no self-check element in the DOM dump"));
    let text = &dom[pre..];
    let text = &text[text.find('>').unwrap() + 1..text.find("</pre>").unwrap()];
    let text = text
        .replace("&lt;", "<")
        .replace("&gt;", ">")
        .replace("&quot;", "\"")
        .replace("&amp;", "&");
    let json = serde_json::from_str(&text)
        .unwrap_or_else(|e| panic!("self-check is not JSON ({e}): {text:?}"));
    (status, json)
}

fn file_url(p: &Path) -> String {
    format!("file://{}", p.canonicalize().unwrap().display())
}

/// Writes the recording and renders it with the `horde replay` binary.
fn render_with_cli(rec: &Recording, dir: &Path) -> PathBuf {
    let rec_path = dir.join("run.json");
    rec.write(&rec_path).unwrap();
    let page = dir.join("replay.html");
    let out = Command::new(env!("CARGO_BIN_EXE_horde"))
        .args([
            "replay",
            rec_path.to_str().unwrap(),
            "-o",
            page.to_str().unwrap(),
        ])
        .output()
        .expect("run horde replay");
    assert!(
        out.status.success(),
        "horde replay failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        stdout.contains("6 clips, 36 iterations, sweep chart"),
        "{stdout}"
    );
    page
}

#[test]
fn replay_page_loads_and_draws_in_headless_chromium() {
    let ci = std::env::var("CI").is_ok_and(|v| v == "true");
    let Some(browser) = find_chromium() else {
        if ci {
            panic!("CI=true but chromium is not installed: the replay browser test must run in CI");
        }
        loud!("\n\n*** SKIPPED: chromium not installed — the replay page was NOT tested in a browser ***\n*** (apt-get install chromium; under CI=true this test fails instead of skipping) ***\n");
        return;
    };
    let dir = scratch("ok");
    let rec = synthetic_recording();
    assert_eq!(rec.clips.len(), 6);
    let page = render_with_cli(&rec, &dir);
    let html = std::fs::read_to_string(&page).unwrap();
    for bad in ["src=", "<link", "@import", "url(", "https://"] {
        assert!(
            !html.contains(bad),
            "page is not self-contained: contains {bad:?}"
        );
    }

    // 1. Load, let the animation run, dump the DOM.
    let run = chromium(
        &browser,
        &dir,
        &file_url(&page),
        &["--dump-dom".to_string()],
    );
    let console = console_lines(&run.stderr);
    assert!(
        console.is_empty(),
        "the page logged to the console:\n{}",
        console.join("\n")
    );
    let (status, check) = self_check(&run.stdout);
    assert_eq!(
        status, "ok",
        "body data-status; self-check: {check}\nstderr:\n{}",
        run.stderr
    );
    assert_eq!(check["status"], "ok", "{check}");
    assert_eq!(check["errors"], serde_json::json!([]), "{check}");
    let pixels = check["canvas_pixels"].as_f64().unwrap();
    for k in ["nonblank_first", "nonblank_later"] {
        let n = check[k].as_f64().unwrap();
        assert!(
            n > 0.02 * pixels,
            "{k} = {n} of {pixels} pixels: canvas nearly blank ({check})"
        );
    }
    assert_eq!(check["frames_differ"], true, "{check}");
    assert_eq!(check["envs_shown"], NUM_ENVS, "{check}");
    assert_eq!(check["learning_curve"], true, "{check}");
    assert_eq!(check["sweep"], true, "{check}");
    assert_eq!(check["clips"], 6, "{check}");
    // The animation kept running without errors after the self-check, and the
    // UI shows the clip it is on.
    assert!(
        run.stdout.contains("envs have not terminated"),
        "status line missing"
    );
    assert_eq!(check["camera"], "planar", "{check}");
    assert!(
        run.stdout.contains("visibility=\"visible\""),
        "learning-curve cursor not shown"
    );

    // 2. A screenshot of a mid-training clip, paused.
    let shot = dir.join("replay.png");
    let url = format!("{}#clip=2&frame=64&paused", file_url(&page));
    let run = chromium(
        &browser,
        &dir,
        &url,
        &[format!("--screenshot={}", shot.display())],
    );
    let console = console_lines(&run.stderr);
    assert!(
        console.is_empty(),
        "the page logged to the console:\n{}",
        console.join("\n")
    );
    let png = std::fs::read(&shot)
        .unwrap_or_else(|e| panic!("no screenshot ({e}); stderr:\n{}", run.stderr));
    assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
    let width = u32::from_be_bytes(png[16..20].try_into().unwrap());
    let height = u32::from_be_bytes(png[20..24].try_into().unwrap());
    assert_eq!((width, height), (1440, 1080));
    // A blank page compresses to a few KiB; the drawn page is much larger.
    assert!(png.len() > 60_000, "screenshot is only {} bytes", png.len());
    if std::env::var("HORDE_UPDATE_SCREENSHOT").is_ok_and(|v| v == "1") {
        let docs = Path::new(env!("CARGO_MANIFEST_DIR")).join("docs/replay.png");
        std::fs::copy(&shot, &docs).unwrap();
        loud!("updated {}", docs.display());
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// A real recording: `horde train --task TASK --record` on a tiny budget,
/// rendered with `horde replay`, loaded in chromium; returns the self-check.
fn task_page(browser: &Path, dir: &Path, task: &str, extra: &[&str]) -> serde_json::Value {
    let rec = dir.join(format!("{task}.json"));
    let page = dir.join(format!("{task}.html"));
    let out = Command::new(env!("CARGO_BIN_EXE_horde"))
        .args([
            "train",
            "--task",
            task,
            "--quiet",
            "--threads",
            "2",
            "--record",
        ])
        .arg(&rec)
        .args(extra)
        .output()
        .expect("run horde train");
    assert!(
        out.status.success(),
        "horde train --task {task} failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let out = Command::new(env!("CARGO_BIN_EXE_horde"))
        .arg("replay")
        .arg(&rec)
        .arg("-o")
        .arg(&page)
        .output()
        .expect("run horde replay");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let run = chromium(browser, dir, &file_url(&page), &["--dump-dom".to_string()]);
    let console = console_lines(&run.stderr);
    assert!(
        console.is_empty(),
        "{task}: the page logged to the console:\n{}",
        console.join("\n")
    );
    let (status, check) = self_check(&run.stdout);
    assert_eq!(status, "ok", "{task}: {check}\nstderr:\n{}", run.stderr);
    let pixels = check["canvas_pixels"].as_f64().unwrap();
    for k in ["nonblank_first", "nonblank_later"] {
        let n = check[k].as_f64().unwrap();
        assert!(
            n > 0.02 * pixels,
            "{task}: {k} = {n} of {pixels} pixels ({check})"
        );
    }
    assert_eq!(check["frames_differ"], true, "{task}: {check}");
    // a screenshot of the eval clip, paused, is not blank either
    let shot = dir.join(format!("{task}.png"));
    let url = format!("{}#clip=1&frame=10&paused", file_url(&page));
    let run = chromium(
        browser,
        dir,
        &url,
        &[format!("--screenshot={}", shot.display())],
    );
    assert!(console_lines(&run.stderr).is_empty(), "{}", run.stderr);
    let png = std::fs::read(&shot).unwrap();
    assert!(
        png.len() > 40_000,
        "{task}: screenshot is only {} bytes",
        png.len()
    );
    check
}

#[test]
fn task_pages_draw_a_planar_walker_and_ant_in_headless_chromium() {
    let ci = std::env::var("CI").is_ok_and(|v| v == "true");
    let Some(browser) = find_chromium() else {
        if ci {
            panic!("CI=true but chromium is not installed: the replay browser test must run in CI");
        }
        loud!(
            "\n\n*** SKIPPED: chromium not installed — the task replay pages were NOT tested ***\n"
        );
        return;
    };
    let dir = scratch("tasks");
    // two iterations of 16 envs x 64 steps: one training clip spanning both
    let hopper = task_page(
        &browser,
        &dir,
        "hopper",
        &[
            "--num-envs",
            "16",
            "--num-steps",
            "64",
            "--total-steps",
            "2048",
            "--eval-envs",
            "8",
        ],
    );
    assert_eq!(hopper["camera"], "planar", "{hopper}");
    assert_eq!(hopper["clips"], 2, "{hopper}");
    assert_eq!(hopper["envs_shown"], 16, "{hopper}");
    let ant = task_page(
        &browser,
        &dir,
        "ant",
        &[
            "--num-envs",
            "8",
            "--num-steps",
            "32",
            "--total-steps",
            "256",
            "--eval-envs",
            "4",
        ],
    );
    assert_eq!(ant["camera"], "perspective", "{ant}");
    assert_eq!(ant["envs_shown"], 5, "{ant}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn broken_pages_are_reported_by_the_self_check() {
    let ci = std::env::var("CI").is_ok_and(|v| v == "true");
    let Some(browser) = find_chromium() else {
        if ci {
            panic!("CI=true but chromium is not installed: the replay browser test must run in CI");
        }
        loud!(
            "\n\n*** SKIPPED: chromium not installed — the replay self-check was NOT tested ***\n"
        );
        return;
    };
    let dir = scratch("broken");
    let rec = synthetic_recording();
    // A script error after load must flip the status to "error".
    let page = horde_lab::replay::render_page(&rec).replace(
        "</body>",
        "<script>setTimeout(function () { null.boom(); }, 50);</script></body>",
    );
    let p = dir.join("broken.html");
    std::fs::write(&p, page).unwrap();
    let run = chromium(&browser, &dir, &file_url(&p), &["--dump-dom".to_string()]);
    let (status, check) = self_check(&run.stdout);
    assert_eq!(status, "error", "{check}");
    assert!(
        check["errors"][0].as_str().unwrap().contains("boom"),
        "{check}"
    );
    // ...and chromium's console log, which the main test requires to be empty, shows it.
    assert!(
        console_lines(&run.stderr)
            .iter()
            .any(|l| l.contains("boom")),
        "uncaught error not in the console log:\n{}",
        run.stderr
    );
    // A recording without clips has nothing to draw: "fail".
    let mut empty = rec.clone();
    empty.clips.clear();
    let p = dir.join("empty.html");
    std::fs::write(&p, horde_lab::replay::render_page(&empty)).unwrap();
    let run = chromium(
        &browser,
        &dir,
        &file_url(&p),
        &["--dump-dom".to_string(), "--x".to_string()],
    );
    let (status, check) = self_check(&run.stdout);
    assert_eq!(status, "fail", "{check}");
    assert!(
        check["reason"].as_str().unwrap().contains("no clips"),
        "{check}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}
