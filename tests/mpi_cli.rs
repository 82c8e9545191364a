//! `mpirun -np 2 horde ...` against one process, through the binary built
//! with `--features mpi` (run by `.ci/run`, which installs Open MPI):
//! bitwise equal training, resume and seeds; refused mismatched ranks; a
//! killed rank ending the job; and two ranks in two network namespaces
//! joined by a veth pair, so that the messages cross a network interface.
#![cfg(feature = "mpi")]

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

const HORDE: &str = env!("CARGO_BIN_EXE_horde");

/// `mpirun` as CI runs it: as root, on one machine's cores.
fn mpirun() -> Command {
    let mut c = Command::new("mpirun");
    c.args(["--allow-run-as-root", "--oversubscribe"]);
    c
}

fn tmpdir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("horde-mpi-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn ok(what: &str, out: Output) -> String {
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(out.status.success(), "{what} failed: {text}");
    text
}

/// The metrics without the clock-dependent `timing` object.
fn deterministic(path: &Path) -> serde_json::Value {
    let mut v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    v.as_object_mut().unwrap().remove("timing").expect("timing");
    v
}

fn ranks_in(path: &Path) -> u64 {
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    v["timing"]["ranks"].as_u64().unwrap()
}

/// Trains `args` once alone and once as `mpirun -np 2`, and compares.
fn same_as_one_process(d: &Path, name: &str, args: &[&str]) {
    let (one, two) = (
        d.join(format!("{name}-1.json")),
        d.join(format!("{name}-2.json")),
    );
    let a = ["train", "--quiet", "--threads", "1", "--json"];
    let run = |json: &Path, mpi: bool| {
        let mut full = a.to_vec();
        full.push(json.to_str().unwrap());
        full.extend_from_slice(args);
        let out = if mpi {
            mpirun().args(["-np", "2", HORDE]).args(&full).output()
        } else {
            Command::new(HORDE).args(&full).output()
        }
        .unwrap();
        ok(&format!("{name} (mpi: {mpi})"), out);
    };
    run(&one, false);
    run(&two, true);
    assert_eq!(ranks_in(&two), 2);
    assert_eq!(
        deterministic(&one),
        deterministic(&two),
        "{name}: 2 ranks differ from one process"
    );
}

#[test]
fn two_ranks_train_bit_for_bit_as_one_process() {
    let d = tmpdir("equal");
    let cartpole = ["--num-envs", "64", "--total-steps", "32768"];
    same_as_one_process(&d, "cartpole", &cartpole);
    // The recording (the body poses of the first 36 envs per frame of the
    // clips and the eval: envs of both ranks' blocks) gathers every rank's
    // envs.
    let (r1, r2) = (d.join("rec-1.json"), d.join("rec-2.json"));
    let rec = |path: &Path, mpi: bool| {
        let mut c = if mpi { mpirun() } else { Command::new(HORDE) };
        if mpi {
            c.args(["-np", "2", HORDE]);
        }
        c.args(["train", "--quiet", "--threads", "1", "--num-envs", "20"])
            .args([
                "--total-steps",
                "7680",
                "--eval-envs",
                "6",
                "--eval-steps",
                "40",
            ])
            .arg("--record")
            .arg(path);
        ok(&format!("--record (mpi: {mpi})"), c.output().unwrap());
        let v: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
        (v["clips"].clone(), v["eval"].clone())
    };
    let (a, b) = (rec(&r1, false), rec(&r2, true));
    assert!(a.0.as_array().is_some_and(|c| !c.is_empty()), "clips");
    assert_eq!(a, b, "the recording of 2 ranks differs from one process's");
    let sharded = [&cartpole[..], &["--grad-shards", "2"]].concat();
    same_as_one_process(&d, "cartpole-shards", &sharded);
    let hopper = [
        "--task",
        "hopper",
        "--num-envs",
        "16",
        "--num-steps",
        "16",
        "--total-steps",
        "768",
        "--grad-shards",
        "2",
        "--eval-envs",
        "4",
        "--eval-steps",
        "50",
    ];
    same_as_one_process(&d, "hopper", &hopper);
    std::fs::remove_dir_all(&d).ok();
}

#[test]
fn ranks_given_different_runs_are_refused_naming_the_rank() {
    let base = ["train", "--num-envs", "16", "--total-steps", "4096"];
    let out = mpirun()
        .args(["-np", "1", HORDE])
        .args(base)
        .args([":", "-np", "1", HORDE])
        .args(base)
        .args(["--seed", "7"])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{err}");
    assert!(
        err.contains("rank 1 has seed = 7 (rank 0: 0)"),
        "the error names the rank and the key: {err}"
    );
}

/// Waits for `child` up to `limit`; kills it and fails after that.
fn wait_for(child: &mut std::process::Child, limit: Duration) -> std::process::ExitStatus {
    let t = Instant::now();
    loop {
        if let Some(s) = child.try_wait().unwrap() {
            return s;
        }
        if t.elapsed() > limit {
            child.kill().ok();
            panic!("mpirun did not end within {limit:?}");
        }
        std::thread::sleep(Duration::from_millis(100));
    }
}

/// The pids of horde processes of MPI rank `rank` whose environment holds
/// `tag` (read from /proc; other tests' jobs run at the same time).
fn pids_of_rank(rank: usize, tag: &str) -> Vec<u32> {
    let mut out = Vec::new();
    for e in std::fs::read_dir("/proc").unwrap().flatten() {
        let Ok(pid) = e.file_name().to_string_lossy().parse::<u32>() else {
            continue;
        };
        let exe = std::fs::read_link(e.path().join("exe")).unwrap_or_default();
        if exe != Path::new(HORDE) {
            continue;
        }
        let env = std::fs::read(e.path().join("environ")).unwrap_or_default();
        let want = format!("OMPI_COMM_WORLD_RANK={rank}");
        let vars: Vec<&[u8]> = env.split(|&b| b == 0).collect();
        if vars.contains(&want.as_bytes()) && vars.contains(&tag.as_bytes()) {
            out.push(pid);
        }
    }
    out
}

/// Starts a long 2-rank half_cheetah run tagged `tag` (its ranks'
/// environment holds it) with `extra` flags, and waits until rank 1 runs;
/// returns mpirun's child and rank 1's pid.
fn start_long_job(tag: &str, extra: &[&std::ffi::OsStr]) -> (std::process::Child, u32) {
    let child = mpirun()
        .env("HORDE_TEST_JOB", tag.split_once('=').unwrap().1)
        .args(["-x", "HORDE_TEST_JOB"])
        .args(["-np", "2", HORDE, "train", "--task", "half_cheetah"])
        .args(["--num-envs", "32", "--num-steps", "16", "--threads", "1"])
        .args(["--eval-envs", "4", "--eval-steps", "20"])
        .args(["--total-steps", "100000000"])
        .args(extra)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let t = Instant::now();
    let rank1 = loop {
        if let Some(&p) = pids_of_rank(1, tag).first() {
            break p;
        }
        assert!(
            t.elapsed() < Duration::from_secs(60),
            "rank 1 never started"
        );
        std::thread::sleep(Duration::from_millis(100));
    };
    // Give the run a moment past its start.
    std::thread::sleep(Duration::from_secs(3));
    (child, rank1)
}

#[test]
fn a_killed_rank_ends_the_job_and_leaves_no_checkpoint() {
    let d = tmpdir("kill");
    let ck = d.join("ck.safetensors");
    let tag = format!("HORDE_TEST_JOB=kill-{}", std::process::id());
    let (mut child, victim) = start_long_job(&tag, &["--save".as_ref(), ck.as_os_str()]);
    assert!(Command::new("kill")
        .args(["-9", &victim.to_string()])
        .status()
        .unwrap()
        .success());
    let status = wait_for(&mut child, Duration::from_secs(60));
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!status.success(), "the job must fail: {err}");
    assert!(err.contains("rank 1"), "mpirun names the dead rank: {err}");
    assert!(!ck.exists(), "no checkpoint may appear at the target");
    assert!(
        pids_of_rank(0, &tag).is_empty(),
        "rank 0 must not outlive the job"
    );
    std::fs::remove_dir_all(&d).ok();
}

#[test]
fn two_ranks_resume_a_checkpoint_of_two_ranks_bit_for_bit() {
    let d = tmpdir("resume");
    let (ck, whole, resumed) = (
        d.join("ck.safetensors"),
        d.join("whole.json"),
        d.join("resumed.json"),
    );
    let base = ["train", "--quiet", "--num-envs", "32", "--num-steps", "32"];
    let base = [&base[..], &["--total-steps", "5120", "--grad-shards", "2"]].concat();
    ok(
        "one process",
        Command::new(HORDE)
            .args(&base)
            .arg("--json")
            .arg(&whole)
            .output()
            .unwrap(),
    );
    ok(
        "2 ranks, first half",
        mpirun()
            .args(["-np", "2", HORDE])
            .args(&base)
            .args(["--stop-after", "2", "--save"])
            .arg(&ck)
            .output()
            .unwrap(),
    );
    ok(
        "2 ranks, resumed",
        mpirun()
            .args(["-np", "2", HORDE, "train", "--quiet", "--resume"])
            .arg(&ck)
            .arg("--json")
            .arg(&resumed)
            .output()
            .unwrap(),
    );
    assert_eq!(deterministic(&whole), deterministic(&resumed));
    let out = Command::new(HORDE)
        .args(["train", "--resume"])
        .arg(&ck)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(
        err.contains("written by 2 ranks") && err.contains("mpirun -np 2"),
        "{err}"
    );
    std::fs::remove_dir_all(&d).ok();
}

#[test]
fn seeds_split_over_ranks_give_the_band_of_one_process() {
    let d = tmpdir("seeds");
    let (one, two) = (d.join("one.json"), d.join("two.json"));
    let args = [
        "seeds",
        "--quiet",
        "--seeds",
        "0-4",
        "--num-envs",
        "16",
        "--num-steps",
        "32",
        "--total-steps",
        "1536",
        "--eval-envs",
        "8",
        "--eval-steps",
        "100",
        "--threads",
        "1",
        "--json",
    ];
    ok(
        "seeds alone",
        Command::new(HORDE).args(args).arg(&one).output().unwrap(),
    );
    ok(
        "seeds over 2 ranks",
        mpirun()
            .args(["-np", "2", HORDE])
            .args(args)
            .arg(&two)
            .output()
            .unwrap(),
    );
    let rows = |p: &Path| {
        let v: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap();
        let mut rows = v["rows"].as_array().expect("rows").clone();
        for r in &mut rows {
            r.as_object_mut().unwrap().remove("timing");
        }
        (rows, v["summary"].clone())
    };
    let (a, b) = (rows(&one), rows(&two));
    assert_eq!(a.0.len(), 5);
    assert_eq!(a, b, "the band over 2 ranks differs from one process's");
    std::fs::remove_dir_all(&d).ok();
}

/// Two network namespaces joined by a veth pair, removed when dropped.
struct Hosts {
    names: [String; 2],
    addrs: [&'static str; 2],
}

fn ip(args: &[&str]) {
    let out = Command::new("ip")
        .args(args)
        .output()
        .expect("ip (iproute2)");
    assert!(
        out.status.success(),
        "ip {args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
}

impl Hosts {
    fn new() -> Hosts {
        let id = std::process::id() % 100_000;
        let names = [format!("hordeA{id}"), format!("hordeB{id}")];
        let h = Hosts {
            names,
            addrs: ["10.231.7.1", "10.231.7.2"],
        };
        let (a, b) = (&h.names[0], &h.names[1]);
        let (va, vb) = (format!("hva{id}"), format!("hvb{id}"));
        ip(&["netns", "add", a]);
        ip(&["netns", "add", b]);
        ip(&["link", "add", &va, "type", "veth", "peer", "name", &vb]);
        ip(&["link", "set", &va, "netns", a]);
        ip(&["link", "set", &vb, "netns", b]);
        for (ns, dev, addr) in [(a, &va, h.addrs[0]), (b, &vb, h.addrs[1])] {
            ip(&["-n", ns, "addr", "add", &format!("{addr}/24"), "dev", dev]);
            ip(&["-n", ns, "link", "set", "lo", "up"]);
            ip(&["-n", ns, "link", "set", dev, "up"]);
        }
        h
    }

    /// Bytes received by the second host's interface so far.
    fn rx_bytes(&self) -> u64 {
        let id = std::process::id() % 100_000;
        let path = format!("/sys/class/net/hvb{id}/statistics/rx_bytes");
        let out = Command::new("ip")
            .args(["netns", "exec", &self.names[1], "cat", &path])
            .output()
            .unwrap();
        String::from_utf8_lossy(&out.stdout).trim().parse().unwrap()
    }
}

impl Drop for Hosts {
    fn drop(&mut self) {
        for n in &self.names {
            let _ = Command::new("ip").args(["netns", "del", n]).status();
        }
    }
}

#[test]
fn two_ranks_on_two_hosts_over_a_veth_pair_train_as_one_process() {
    let d = tmpdir("hosts");
    let hosts = Hosts::new();
    // mpirun starts the remote rank through this "rsh" agent: `agent HOST
    // COMMAND...` runs COMMAND in HOST's namespace (where ssh would log in).
    let agent = d.join("agent.sh");
    std::fs::write(
        &agent,
        format!(
            "#!/bin/sh\nhost=\"$1\"; shift\ncase \"$host\" in\n  {}) ns={} ;;\n  {}) ns={} ;;\n  \
             *) echo \"unknown host $host\" >&2; exit 1 ;;\nesac\nexec ip netns exec \"$ns\" sh -c \"$*\"\n",
            hosts.addrs[0], hosts.names[0], hosts.addrs[1], hosts.names[1]
        ),
    )
    .unwrap();
    Command::new("chmod")
        .arg("+x")
        .arg(&agent)
        .status()
        .unwrap();
    let (one, two) = (d.join("one.json"), d.join("two.json"));
    let args = ["train", "--quiet", "--threads", "1", "--num-envs", "32"];
    let args = [&args[..], &["--total-steps", "16384", "--json"]].concat();
    ok(
        "one process",
        Command::new(HORDE).args(&args).arg(&one).output().unwrap(),
    );
    let net = "10.231.7.0/24";
    let rx0 = hosts.rx_bytes();
    let out = Command::new("ip")
        .args([
            "netns",
            "exec",
            &hosts.names[0],
            "mpirun",
            "--allow-run-as-root",
        ])
        .args(["-np", "2", "--bind-to", "none", "--host"])
        .arg(format!("{}:1,{}:1", hosts.addrs[0], hosts.addrs[1]))
        .args(["--mca", "plm_rsh_agent"])
        .arg(&agent)
        // TCP only (no shared memory), on the veth pair's subnet only.
        .args([
            "--mca",
            "btl",
            "tcp,self",
            "--mca",
            "btl_tcp_if_include",
            net,
        ])
        .args(["--mca", "oob_tcp_if_include", net, HORDE])
        .args(&args)
        .arg(&two)
        .output()
        .unwrap();
    ok("2 ranks on 2 hosts", out);
    let crossed = hosts.rx_bytes() - rx0;
    assert!(
        crossed > 1_000_000,
        "only {crossed} bytes crossed the veth pair: the ranks did not talk over it"
    );
    assert_eq!(deterministic(&one), deterministic(&two));
    drop(hosts);
    std::fs::remove_dir_all(&d).ok();
}

#[test]
fn commands_that_do_not_split_over_ranks_refuse_to_run_as_two() {
    let out = mpirun()
        .args(["-np", "2", HORDE, "bench", "env", "--task", "cartpole"])
        .args(["--num-envs", "16", "--steps", "10"])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(
        err.contains("`horde bench` does not split its work over ranks"),
        "{err}"
    );
}

/// `tradeoff` and `sweep` split each of their runs over the ranks: the
/// tradeoff's deterministic results equal one process's, the sweep reports
/// the ranks it measured.
#[test]
fn tradeoff_and_sweep_run_split_over_ranks() {
    let d = tmpdir("tradeoff");
    let (one, two, sweep) = (d.join("one.json"), d.join("two.json"), d.join("sweep.json"));
    let args = [
        "tradeoff",
        "--quiet",
        "--num-envs",
        "16,32",
        "--num-steps",
        "32",
    ];
    let args = [
        &args[..],
        &[
            "--total-steps",
            "4096",
            "--eval-envs",
            "8",
            "--eval-steps",
            "80",
        ],
    ]
    .concat();
    let args = [&args[..], &["--threads", "1", "--json"]].concat();
    ok(
        "tradeoff alone",
        Command::new(HORDE).args(&args).arg(&one).output().unwrap(),
    );
    ok(
        "tradeoff over 2 ranks",
        mpirun()
            .args(["-np", "2", HORDE])
            .args(&args)
            .arg(&two)
            .output()
            .unwrap(),
    );
    let evals = |p: &Path| {
        let v: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap();
        let rows = v["rows"].as_array().expect("rows").clone();
        let e: Vec<(u64, u64, String)> = rows
            .iter()
            .map(|r| {
                (
                    r["num_envs"].as_u64().unwrap(),
                    r["gradient_updates"].as_u64().unwrap(),
                    r["eval_return"].to_string(),
                )
            })
            .collect();
        (e, v["meta"]["ranks"].as_u64())
    };
    let (a, b) = (evals(&one), evals(&two));
    assert_eq!(a.0.len(), 2);
    assert_eq!(
        a.0, b.0,
        "the tradeoff over 2 ranks differs from one process's"
    );
    assert_eq!((a.1, b.1), (Some(1), Some(2)));
    ok(
        "sweep over 2 ranks",
        mpirun()
            .args(["-np", "2", HORDE, "sweep", "--quiet", "--num-envs", "16,32"])
            .args([
                "--repeats",
                "1",
                "--sample-steps",
                "0",
                "--threads",
                "1",
                "--json",
            ])
            .arg(&sweep)
            .output()
            .unwrap(),
    );
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&sweep).unwrap()).unwrap();
    assert_eq!(v["meta"]["ranks"].as_u64(), Some(2), "{v}");
    std::fs::remove_dir_all(&d).ok();
}

/// Ctrl-C at mpirun (which passes SIGINT to the ranks) stops every rank
/// after the same iteration; rank 0 writes the checkpoint and the JSON
/// before any rank exits.
#[test]
fn ctrl_c_at_mpirun_stops_every_rank_and_writes_the_files() {
    let d = tmpdir("sigint");
    let (ck, json) = (d.join("ck.safetensors"), d.join("run.json"));
    let tag = format!("HORDE_TEST_JOB=sigint-{}", std::process::id());
    let extra = [
        "--save".as_ref(),
        ck.as_os_str(),
        "--json".as_ref(),
        json.as_os_str(),
    ];
    let (mut child, _) = start_long_job(&tag, &extra);
    assert!(Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap()
        .success());
    let status = wait_for(&mut child, Duration::from_secs(60));
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        !status.success(),
        "an interrupted run exits non-zero: {err}"
    );
    assert_eq!(
        err.matches("interrupted: stopping after iteration").count(),
        1,
        "rank 0 alone says so: {err}"
    );
    assert!(!err.contains("ending every rank"), "not a failure: {err}");
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    assert!(v["interrupted_after"].as_u64().is_some(), "{v}");
    assert!(ck.exists());
    std::fs::remove_dir_all(&d).ok();
}
