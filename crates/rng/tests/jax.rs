//! horde's random keys against JAX itself: `tests/data/jax_streams/` holds
//! what `jax.random` draws (written by `tools/gen_jax_streams.py` with the
//! reference's JAX). A seed must name the same keys and give the same bits,
//! uniforms, normals and permutations as in JAX, so that horde's seed S and
//! the JAX/MJX reference's seed S are the same experiment.

use horde_rng::{erf_inv_f32, Key};
use serde_json::Value;

fn fixture() -> Value {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../tests/data/jax_streams/jax_streams.json"
    );
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{path}: {e}"));
    serde_json::from_str(&text).unwrap()
}

fn u32s(v: &Value) -> Vec<u32> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_u64().unwrap() as u32)
        .collect()
}

fn keys(v: &Value) -> Vec<Key> {
    u32s(v).chunks(2).map(|c| Key([c[0], c[1]])).collect()
}

/// Distance in units in the last place between two finite f32 of equal sign.
fn ulps(a: f32, b: f32) -> u32 {
    (a.to_bits() as i64 - b.to_bits() as i64).unsigned_abs() as u32
}

#[test]
fn keys_splits_and_fold_ins_are_jaxs() {
    let f = fixture();
    for case in f["keys"].as_array().unwrap() {
        let seed = case["seed"].as_u64().unwrap();
        let k = Key::from_seed(seed);
        assert_eq!(vec![k], keys(&case["key"]), "seed {seed}");
        let (a, b) = k.split();
        assert_eq!(vec![a, b], keys(&case["split2"]), "seed {seed}");
        let (a, b, c) = k.split3();
        assert_eq!(vec![a, b, c], keys(&case["split3"]), "seed {seed}");
        assert_eq!(k.split_n(3), keys(&case["split3"]), "seed {seed}");
        assert_eq!(vec![k.fold_in(7)], keys(&case["fold_in_7"]), "seed {seed}");
        assert_eq!(
            vec![k.fold_in(3_000_000_000)],
            keys(&case["fold_in_3000000000"]),
            "seed {seed}"
        );
        let bits: Vec<u32> = (0..8).map(|i| k.bits32(i)).collect();
        assert_eq!(bits, u32s(&case["bits32"]), "seed {seed}");
        let uni: Vec<u32> = (0..8)
            .map(|i| k.uniform_f32(i, -0.05, 0.05).to_bits())
            .collect();
        assert_eq!(uni, u32s(&case["uniform_bits"]), "seed {seed}");
        for (i, want) in u32s(&case["normal_bits"]).into_iter().enumerate() {
            let got = k.normal_f32(i as u64);
            let want = f32::from_bits(want);
            assert!(
                ulps(got, want) <= 4,
                "seed {seed} normal {i}: {got} vs {want}"
            );
        }
    }
}

#[test]
fn normal_matches_jax_over_the_whole_range() {
    // sqrt(2) erfinv(u) on 4,000+ of the 2^23 values of u normal can draw,
    // both tails included.
    let f = fixture();
    let g = &f["normal_grid"];
    let (mant, want) = (u32s(&g["mantissa"]), u32s(&g["normal_bits"]));
    let lo = -(1.0 - f32::EPSILON / 2.0);
    let (mut worst, mut exact) = (0, 0);
    for (&m, &w) in mant.iter().zip(&want) {
        let unit = f32::from_bits(m | 0x3F80_0000) - 1.0;
        let u = lo.max(unit.mul_add(1.0 - lo, lo));
        let got = std::f32::consts::SQRT_2 * erf_inv_f32(u);
        let d = ulps(got, f32::from_bits(w));
        worst = worst.max(d);
        exact += (d == 0) as usize;
    }
    assert!(worst <= 4, "worst {worst} ulp");
    assert!(
        exact * 100 >= mant.len() * 95,
        "only {exact} of {} bit-exact",
        mant.len()
    );
}

#[test]
fn permutations_are_jaxs() {
    let f = fixture();
    let key = Key::from_seed(3);
    let (mut p, mut scratch) = (Vec::new(), Vec::new());
    for case in f["permutation"].as_array().unwrap() {
        let n = case["n"].as_u64().unwrap() as usize;
        key.permutation(n, &mut p, &mut scratch);
        let got: Vec<u32> = p.iter().map(|&i| i as u32).collect();
        if let Some(want) = case.get("perm") {
            assert_eq!(got, u32s(want), "n = {n}");
        } else {
            assert_eq!(got[..16], u32s(&case["head"])[..], "n = {n}");
        }
    }
}
