//! A short, deterministic fuzz run of the MJCF reader and compiler: every
//! shipped model mutated many times (byte flips, deletions, duplications,
//! insertions of XML-ish and numeric tokens) must compile or give an error,
//! never panic; what compiles is also checked by `Model::check_supported`.

use std::panic::{catch_unwind, AssertUnwindSafe};

struct XorShift(u64);

impl XorShift {
    fn next(&mut self) -> u64 {
        let mut x = self.0;
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        self.0 = x;
        x
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n.max(1) as u64) as usize
    }
}

const TOKENS: &[&str] = &[
    "<",
    ">",
    "/>",
    "\"",
    "=",
    " ",
    "0",
    "-1",
    "1e308",
    "-1e999",
    "nan",
    "inf",
    "1e-320",
    "<body>",
    "</body>",
    "<joint/>",
    "<geom/>",
    "type=\"ball\"",
    "type=\"free\"",
    "range=\"1 -1\"",
    "limited=\"true\"",
    "frictionloss=\"-1\"",
    "solimplimit=\"0 0 0 0 0\"",
    "class=\"x\"",
    "&",
    "<!--",
    "-->",
    "\u{0}",
    "é",
    "<default>",
    "</default>",
    "margin=\"nan\"",
];

fn mutate(text: &str, rng: &mut XorShift) -> String {
    let mut b: Vec<u8> = text.as_bytes().to_vec();
    for _ in 0..1 + rng.below(4) {
        if b.is_empty() {
            break;
        }
        let at = rng.below(b.len());
        match rng.below(4) {
            0 => b[at] = (rng.next() & 0x7f) as u8,
            1 => {
                let end = (at + rng.below(40)).min(b.len());
                b.drain(at..end);
            }
            2 => {
                let end = (at + rng.below(200)).min(b.len());
                let piece = b[at..end].to_vec();
                let to = rng.below(b.len());
                b.splice(to..to, piece);
            }
            _ => {
                let t = TOKENS[rng.below(TOKENS.len())].as_bytes();
                b.splice(at..at, t.iter().copied());
            }
        }
    }
    String::from_utf8_lossy(&b).into_owned()
}

#[test]
fn mutated_models_give_errors_never_panics() {
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/../../assets/models");
    let mut models: Vec<(String, String)> = std::fs::read_dir(dir)
        .unwrap()
        .filter_map(|e| {
            let p = e.ok()?.path();
            (p.extension()? == "xml").then(|| {
                let t = std::fs::read_to_string(&p).unwrap();
                (p.display().to_string(), t)
            })
        })
        .collect();
    models.sort();
    assert!(models.len() >= 10);
    let mut rng = XorShift(0x9E37_79B9_7F4A_7C15);
    let (mut ok, mut err) = (0, 0);
    for (name, text) in &models {
        for k in 0..150 {
            let m = mutate(text, &mut rng);
            let r = catch_unwind(AssertUnwindSafe(|| {
                horde_mjcf::load_str(&m, "fuzz.xml").map(|model| model.check_supported().is_ok())
            }));
            match r {
                Ok(Ok(_)) => ok += 1,
                Ok(Err(e)) => {
                    err += 1;
                    assert!(!e.to_string().is_empty());
                }
                Err(_) => panic!("{name}, mutation {k} panicked:\n{m}"),
            }
        }
    }
    eprintln!("{ok} compiled, {err} refused");
    assert!(ok > 0 && err > 0);
}
