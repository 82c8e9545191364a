//! Checkpoints under damage: flipped bytes, truncations, non-finite
//! weights, edited metadata and sizes that cannot fit are errors, never
//! panics or aborts.

use horde_ppo::{checkpoint, PpoConfig, Trainer};
use safetensors::tensor::{SafeTensors, TensorView};
use std::collections::HashMap;
use std::path::{Path, PathBuf};

fn small() -> PpoConfig {
    PpoConfig {
        num_envs: 16,
        num_steps: 32,
        total_steps: 16 * 32 * 3,
        eval_envs: 8,
        eval_steps: 20,
        ..PpoConfig::default()
    }
}

fn dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("horde-ckpt-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// A real checkpoint after one iteration.
fn real_checkpoint(path: &Path) -> Vec<u8> {
    let mut t = Trainer::new(small()).unwrap();
    t.iterate(&mut |_, _| {}).unwrap();
    checkpoint::save(&t, path).unwrap();
    std::fs::read(path).unwrap()
}

/// xorshift64*: a fixed stream, so the test is the same on every run.
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n as u64) as usize
    }
}

/// Loads `bytes` as a checkpoint: the error message, or `None` if it loaded.
/// A panic fails the test, naming the case.
fn load_bytes(path: &Path, bytes: &[u8], case: &str) -> Option<String> {
    std::fs::write(path, bytes).unwrap();
    let r = std::panic::catch_unwind(|| checkpoint::load(path, None).map(|_| ()));
    match r {
        Ok(Ok(())) => None,
        Ok(Err(e)) => Some(e.to_string()),
        Err(_) => panic!("{case}: the loader panicked"),
    }
}

/// The fuzz test of the loader, as a short fixed run: every flipped byte of
/// a real checkpoint is refused (as a corrupt checkpoint, or a version this
/// horde does not read), every truncation too; nothing panics.
#[test]
fn flipped_bytes_and_truncations_are_errors_never_panics() {
    let d = dir("fuzz");
    let good = real_checkpoint(&d.join("good.safetensors"));
    let p = d.join("bad.safetensors");
    let header_len = u64::from_le_bytes(good[..8].try_into().unwrap()) as usize + 8;
    let mut rng = Rng(0x5eed_1234_abcd_0001);
    let mut cases = 0;
    // Flips: every byte of the 8-byte length prefix, then random bytes of the
    // header (half the draws) and of the tensor data.
    let mut positions: Vec<usize> = (0..8).collect();
    for k in 0..400 {
        positions.push(if k % 2 == 0 {
            8 + rng.below(header_len - 8)
        } else {
            rng.below(good.len())
        });
    }
    for pos in positions {
        let mut bytes = good.clone();
        let mask = 1u8 << rng.below(8);
        bytes[pos] ^= mask;
        let case = format!("byte {pos} ^= {mask:#04x}");
        let e = load_bytes(&p, &bytes, &case).unwrap_or_else(|| panic!("{case}: loaded"));
        assert!(
            e.contains("corrupt checkpoint") || e.contains("checkpoint version"),
            "{case}: {e}"
        );
        assert!(
            !e.contains("HeaderTooSmall") || e.contains("corrupt checkpoint"),
            "{case}: {e}"
        );
        cases += 1;
    }
    // Truncations, at random lengths and at the edges.
    let mut lengths = vec![0, 1, 7, 8, 9, header_len - 1, header_len, good.len() - 1];
    for _ in 0..100 {
        lengths.push(rng.below(good.len()));
    }
    for len in lengths {
        let case = format!("truncated to {len} of {} bytes", good.len());
        let e = load_bytes(&p, &good[..len], &case).unwrap_or_else(|| panic!("{case}: loaded"));
        assert!(
            e.contains("corrupt checkpoint") || e.contains("not a horde checkpoint"),
            "{case}: {e}"
        );
        cases += 1;
    }
    // Random garbage of random lengths.
    for _ in 0..50 {
        let n = rng.below(4096);
        let bytes: Vec<u8> = (0..n).map(|_| rng.next() as u8).collect();
        load_bytes(&p, &bytes, &format!("{n} random bytes")).expect("garbage loaded");
        cases += 1;
    }
    assert!(cases > 500);
    // The untouched file still loads.
    assert!(load_bytes(&p, &good, "the good file").is_none());
    std::fs::remove_dir_all(&d).ok();
}

/// Rewrites a checkpoint's metadata with `edit` (tensors unchanged), without
/// updating the checksum.
fn rewrite(good: &[u8], edit: impl FnOnce(&mut HashMap<String, String>)) -> Vec<u8> {
    let st = SafeTensors::deserialize(good).unwrap();
    let (_, m) = SafeTensors::read_metadata(good).unwrap();
    let mut meta = m.metadata().clone().unwrap();
    edit(&mut meta);
    let views: Vec<(String, TensorView<'_>)> = st.tensors();
    safetensors::serialize(views, &Some(meta)).unwrap()
}

fn edit_config(meta: &mut HashMap<String, String>, f: impl FnOnce(&mut PpoConfig)) {
    let mut cfg: PpoConfig = serde_json::from_str(&meta["config"]).unwrap();
    f(&mut cfg);
    meta.insert("config".into(), serde_json::to_string(&cfg).unwrap());
}

#[test]
fn edited_metadata_fails_the_checksum_and_old_files_are_still_checked() {
    let d = dir("meta");
    let good = real_checkpoint(&d.join("good.safetensors"));
    let p = d.join("edited.safetensors");
    // An edited config with the checksum left as it was: corrupt.
    let bytes = rewrite(&good, |m| edit_config(m, |c| c.learning_rate = 1e-3));
    let e = load_bytes(&p, &bytes, "edited lr").expect("loaded");
    assert!(
        e.contains("corrupt checkpoint") && e.contains("checksum"),
        "{e}"
    );
    // Version 2 (no checksum) is still read ...
    let v2 = |edit: &dyn Fn(&mut HashMap<String, String>)| {
        rewrite(&good, |m| {
            m.insert("version".into(), "2".into());
            m.remove("checksum");
            edit(m);
        })
    };
    assert!(load_bytes(&p, &v2(&|_| {}), "version 2").is_none());
    // ... but a file that carries a checksum is checked whatever its version says.
    let bytes = rewrite(&good, |m| {
        m.insert("version".into(), "2".into());
        edit_config(m, |c| c.learning_rate = 1e-3);
    });
    let e = load_bytes(&p, &bytes, "version 2 with checksum").expect("loaded");
    assert!(e.contains("corrupt checkpoint"), "{e}");
    // Counters that do not agree with the config cannot wrap later.
    let e = load_bytes(
        &p,
        &v2(&|m| {
            m.insert("env_steps".into(), u64::MAX.to_string());
        }),
        "env_steps u64::MAX",
    )
    .expect("loaded");
    assert!(
        e.contains("corrupt checkpoint") && e.contains("env_steps"),
        "{e}"
    );
    // A config whose sizes cannot fit is refused before allocating.
    for (what, edit) in [
        (
            "hidden = 100000",
            &(|c: &mut PpoConfig| c.hidden = 100_000) as &dyn Fn(&mut PpoConfig),
        ),
        ("eval_envs = 1000000000", &|c: &mut PpoConfig| {
            c.eval_envs = 1_000_000_000
        }),
    ] {
        let e = load_bytes(&p, &v2(&|m| edit_config(m, edit)), what).expect("loaded");
        assert!(e.contains(what) && e.contains("cannot fit"), "{e}");
    }
    std::fs::remove_dir_all(&d).ok();
}

#[test]
fn non_finite_weights_are_a_corrupt_checkpoint() {
    let d = dir("nan");
    let p = d.join("nan.safetensors");
    for bad in [f32::NAN, f32::INFINITY] {
        let mut t = Trainer::new(small()).unwrap();
        t.net.actor.params_mut()[3] = bad;
        checkpoint::save(&t, &p).unwrap();
        let e = checkpoint::load(&p, None)
            .err()
            .expect("loaded")
            .to_string();
        assert!(
            e.contains("corrupt checkpoint") && e.contains("non-finite") && e.contains("actor."),
            "{e}"
        );
    }
    std::fs::remove_dir_all(&d).ok();
}

#[test]
fn sizes_that_cannot_fit_are_refused_naming_the_parameter() {
    let cases = [
        (
            PpoConfig {
                hidden: 100_000,
                ..small()
            },
            "hidden = 100000",
        ),
        (
            PpoConfig {
                num_envs: 100_000_000,
                total_steps: 1 << 50,
                ..small()
            },
            "num_envs = 100000000",
        ),
        (
            PpoConfig {
                eval_envs: 1_000_000_000,
                ..small()
            },
            "eval_envs = 1000000000",
        ),
    ];
    for (cfg, want) in cases {
        let e = Trainer::new(cfg).err().expect("built").to_string();
        assert!(e.contains(want) && e.contains("needs about"), "{e}");
    }
    // An eval size given later is checked too.
    let mut t = Trainer::new(small()).unwrap();
    let e = t
        .evaluate_with(Some(2_000_000_000), None, &mut |_, _| {})
        .expect_err("evaluated")
        .to_string();
    assert!(e.contains("eval_envs = 2000000000"), "{e}");
}
