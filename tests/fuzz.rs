//! Fuzzing the command line: generated and mutated `.ema` files (every
//! shipped model as a seed; tokens deleted, duplicated, swapped, replaced by
//! adversarial ones; bytes flipped) through `fdic check`, and when a file
//! checks, `linearize`, `inspect` and `analyze` of what it defines.
//!
//! Each run must end in a result or coded diagnostics: no panic, every coded
//! error with its location (`file:line:column`), the output under
//! [`MAX_OUTPUT`]. The number of cases is `FDIC_FUZZ_CASES` (default 2,000,
//! what CI runs; `FDIC_FUZZ_CASES=100000 cargo test --release --test fuzz`
//! for the full run), the seed fixed (`FDIC_FUZZ_SEED` chooses another).

use proptest::prelude::*;

mod common;

/// The most output any one command may write for these inputs (bytes).
const MAX_OUTPUT: usize = 1 << 20;

/// Tokens that break things: brackets, huge and non-finite numbers,
/// operators, keywords, unterminated comments and strings, odd characters.
const ADVERSARIAL: &[&str] = &[
    "(",
    ")",
    "[",
    "]",
    "{",
    "}",
    ";",
    ",",
    "=",
    "+",
    "-",
    "*",
    "/",
    "^",
    ":",
    ".",
    "1e999",
    "-1e999",
    "0/0",
    "1/0",
    "0",
    "-0",
    "1e-320",
    "NaN",
    "inf",
    "der(",
    "sat(",
    "deadzone(",
    "sqrt(",
    "log(",
    "exp(",
    "atan2(",
    "model",
    "linear",
    "transfer",
    "fdi",
    "for",
    "state",
    "var",
    "input",
    "output",
    "fault",
    "let",
    "instance",
    "table",
    "trim",
    "fix",
    "free",
    "operating_point",
    "signature",
    "identity",
    "achievable",
    "check",
    "poles",
    "reduce",
    "balanced",
    "sample_time",
    "discretize",
    "tustin",
    "design",
    "threshold",
    "evaluation",
    "\"",
    "/*",
    "//",
    "µ",
    "μ",
    "\u{feff}",
    "é",
    "s",
    "z",
    "i",
    "2i",
    "[rad/s]",
    "[Hz]",
    "[ms]",
    "[kg*m^2]",
    "series(",
    "feedback(",
    "append(",
    "control",
    "disturbance",
    "noise",
];

/// Numbers that stress the numerics while keeping the syntax.
const NUMBERS: &[&str] = &[
    "0",
    "0.0",
    "1e999",
    "1e-320",
    "1e300",
    "1e-300",
    "1e-15",
    "1e15",
    "123456789",
    "2",
    "1",
    "3.0e-8",
    "7",
];

fn seeds() -> Vec<String> {
    let mut files = vec!["models/ema.ema".to_string()];
    files.extend(common::example_files());
    files
        .iter()
        .map(|f| {
            std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/").to_string() + f)
                .unwrap()
        })
        .collect()
}

#[derive(Clone, Debug)]
enum Mutation {
    Delete(usize),
    Duplicate(usize),
    Swap(usize, usize),
    Replace(usize, usize),
    Insert(usize, usize),
    /// Flip one byte of the joined text (may make it non-UTF-8).
    FlipByte(usize, u8),
    /// Replace the i-th number by one of [`NUMBERS`].
    Number(usize, usize),
}

fn mutation() -> impl Strategy<Value = Mutation> {
    prop_oneof![
        6 => (any::<usize>(), any::<usize>()).prop_map(|(i, j)| Mutation::Number(i, j)),
        1 => any::<usize>().prop_map(Mutation::Delete),
        1 => any::<usize>().prop_map(Mutation::Duplicate),
        1 => (any::<usize>(), any::<usize>()).prop_map(|(i, j)| Mutation::Swap(i, j)),
        1 => (any::<usize>(), any::<usize>()).prop_map(|(i, j)| Mutation::Replace(i, j)),
        1 => (any::<usize>(), any::<usize>()).prop_map(|(i, j)| Mutation::Insert(i, j)),
        1 => (any::<usize>(), any::<u8>()).prop_map(|(i, b)| Mutation::FlipByte(i, b)),
    ]
}

fn mutate(src: &str, muts: &[Mutation]) -> Vec<u8> {
    let mut t = common::tokens(src);
    let mut flips = Vec::new();
    for m in muts {
        let n = t.len().max(1);
        let a = ADVERSARIAL.len();
        match *m {
            Mutation::Delete(i) if !t.is_empty() => {
                t.remove(i % n);
            }
            Mutation::Duplicate(i) if !t.is_empty() => {
                let x = t[i % n].clone();
                t.insert(i % n, x);
            }
            Mutation::Swap(i, j) if !t.is_empty() => t.swap(i % n, j % n),
            Mutation::Replace(i, j) if !t.is_empty() => t[i % n] = ADVERSARIAL[j % a].into(),
            Mutation::Insert(i, j) => t.insert(i % (t.len() + 1), ADVERSARIAL[j % a].into()),
            Mutation::FlipByte(i, b) => flips.push((i, b)),
            Mutation::Number(i, j) => {
                let nums: Vec<usize> = (0..t.len())
                    .filter(|&k| t[k].starts_with(|c: char| c.is_ascii_digit()))
                    .collect();
                if !nums.is_empty() {
                    t[nums[i % nums.len()]] = NUMBERS[j % NUMBERS.len()].into();
                }
            }
            _ => {}
        }
    }
    let mut bytes = t.join(" ").into_bytes();
    for (i, b) in flips {
        if !bytes.is_empty() {
            let k = i % bytes.len();
            bytes[k] ^= b;
        }
    }
    bytes
}

/// Names of the blocks and specifications a checked file defines.
fn names(text: &str) -> (Vec<String>, Vec<String>) {
    match fdic_grammar::parse(text) {
        Ok(f) => (
            f.blocks.iter().map(|b| b.name.name.clone()).collect(),
            f.specs.iter().map(|s| s.name.name.clone()).collect(),
        ),
        Err(_) => (Vec::new(), Vec::new()),
    }
}

fn assert_sane(what: &str, (code, out, err): &(i32, String, String)) {
    assert!((0..=3).contains(code), "{what}: exit code {code}\n{err}");
    assert!(
        out.len() + err.len() <= MAX_OUTPUT,
        "{what}: {} bytes of output",
        out.len() + err.len()
    );
    // Every coded error carries its location.
    for line in err.lines() {
        if let Some(at) = line.find("] Error:") {
            let tail = &line[at..];
            let located = tail.rfind('(').is_some_and(|p| {
                let loc = tail[p + 1..].trim_end_matches(')');
                let parts: Vec<&str> = loc.rsplitn(3, ':').collect();
                parts.len() == 3
                    && parts[0].parse::<usize>().is_ok()
                    && parts[1].parse::<usize>().is_ok()
            });
            assert!(located, "{what}: an error without a location: `{line}`");
        }
    }
}

/// Cases run, cases that checked, cases analyzed (printed with `--nocapture`).
static COUNTS: [std::sync::atomic::AtomicUsize; 3] = [
    std::sync::atomic::AtomicUsize::new(0),
    std::sync::atomic::AtomicUsize::new(0),
    std::sync::atomic::AtomicUsize::new(0),
];

fn count(k: usize) {
    let n = COUNTS[k].fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
    if k == 0 && n.is_multiple_of(1000) {
        let c = |i: usize| COUNTS[i].load(std::sync::atomic::Ordering::Relaxed);
        eprintln!("{n} cases: {} checked, {} analyzed", c(1), c(2));
    }
}

/// `FDIC_FUZZ_SEED` (default fixed): another seed, other inputs (to split a
/// long run over processes).
fn seed() -> u64 {
    std::env::var("FDIC_FUZZ_SEED")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(0x0f22_ed00)
}

fn cases() -> u32 {
    std::env::var("FDIC_FUZZ_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(2_000)
}

proptest! {
    #![proptest_config(ProptestConfig {
        cases: cases(),
        failure_persistence: None,
        rng_seed: proptest::test_runner::RngSeed::Fixed(seed()),
        ..ProptestConfig::default()
    })]
    #[test]
    fn mutated_models_through_the_cli(seed in 0usize..64, muts in proptest::collection::vec(mutation(), 1..4)) {
        let all = seeds();
        let src = &all[seed % all.len()];
        let bytes = mutate(src, &muts);
        let dir = std::env::temp_dir().join(format!("fdic-fuzz-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("case.ema");
        std::fs::write(&path, &bytes).unwrap();
        let p = path.to_str().unwrap();
        // A panic keeps its input: target/fuzz-failure.ema.
        let keep = |r: std::thread::Result<(i32, String, String)>| match r {
            Ok(x) => x,
            Err(e) => {
                let _ = std::fs::write(concat!(env!("CARGO_MANIFEST_DIR"), "/target/fuzz-failure.ema"), &bytes);
                std::panic::resume_unwind(e)
            }
        };
        let run = |args: &[&str]| keep(std::panic::catch_unwind(|| common::run(args)));
        let checked = run(&["check", p]);
        assert_sane("check", &checked);
        count(0);
        if checked.0 != 0 {
            return Ok(());
        }
        count(1);
        let text = String::from_utf8_lossy(&bytes).to_string();
        let (blocks, specs) = names(&text);
        if let Some(b) = blocks.first() {
            assert_sane("linearize", &run(&["linearize", p, "--model", b]));
            assert_sane("inspect", &run(&["inspect", p, "--model", b, "--format", "json"]));
        }
        if !specs.is_empty() {
            assert_sane("analyze", &run(&["analyze", p]));
            count(2);
        }
    }
}

#[test]
fn unmutated_seeds_still_check() {
    for (k, src) in seeds().iter().enumerate() {
        let text = mutate(src, &[]);
        let dir = std::env::temp_dir().join(format!("fdic-fuzz-seed-{}-{k}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("seed.ema");
        std::fs::write(&path, &text).unwrap();
        let (code, _, err) = common::run(&["check", path.to_str().unwrap()]);
        assert_eq!(
            code, 0,
            "seed {k} no longer checks after tokenizing:\n{err}"
        );
        let _ = std::fs::remove_dir_all(&dir);
    }
}

/// The scratch folder of this test process, with the tank model and its bank file.
fn tank_dir() -> std::path::PathBuf {
    static DIR: std::sync::OnceLock<std::path::PathBuf> = std::sync::OnceLock::new();
    DIR.get_or_init(|| {
        let d = std::env::temp_dir().join(format!("fdic-fuzz-tank-{}", std::process::id()));
        std::fs::create_dir_all(&d).unwrap();
        std::fs::write(d.join("tank.ema"), common::TANK).unwrap();
        let (code, _, err) = common::run(&[
            "synthesize",
            d.join("tank.ema").to_str().unwrap(),
            "--spec",
            "Bank",
            "--out",
            d.to_str().unwrap(),
        ]);
        assert_eq!(code, 0, "{err}");
        d
    })
    .clone()
}

/// Values that break a bank file: out-of-range, non-finite-ish and odd numbers,
/// strings that would inject code or units, wrong types.
fn hostile_json(k: usize) -> serde_json::Value {
    use serde_json::json;
    let all = [
        json!(0),
        json!(-0.0),
        json!(1e308),
        json!(-1e308),
        json!(1e-320),
        json!(4294967296u64),
        json!(18446744073709551615u64),
        json!(-1),
        json!(0.5),
        json!(1000),
        json!(""),
        json!("*/ #error x /*"),
        json!("a\n#error"),
        json!("mm"),
        json!("V"),
        json!("m] = 1; } model Q { //"),
        json!("é"),
        json!("r1"),
        json!("f_h"),
        json!(null),
        json!(true),
        json!([]),
        json!({}),
        json!([1e308, -1e308]),
    ];
    all[k % all.len()].clone()
}

/// Every leaf of a JSON value, as a path of keys and indices.
fn leaves(v: &serde_json::Value, path: &mut Vec<String>, out: &mut Vec<Vec<String>>) {
    match v {
        serde_json::Value::Object(m) => {
            for (k, x) in m {
                path.push(k.clone());
                leaves(x, path, out);
                path.pop();
            }
        }
        serde_json::Value::Array(a) if !a.is_empty() => {
            for (i, x) in a.iter().enumerate() {
                path.push(i.to_string());
                leaves(x, path, out);
                path.pop();
            }
        }
        _ => out.push(path.clone()),
    }
}

fn at<'a>(v: &'a mut serde_json::Value, path: &[String]) -> &'a mut serde_json::Value {
    path.iter().fold(v, |v, k| match v {
        serde_json::Value::Array(a) => &mut a[k.parse::<usize>().unwrap()],
        _ => &mut v[k.as_str()],
    })
}

proptest! {
    #![proptest_config(ProptestConfig {
        cases: (cases() / 4).max(1),
        failure_persistence: None,
        rng_seed: proptest::test_runner::RngSeed::Fixed(seed() ^ 0xb4_4c),
        ..ProptestConfig::default()
    })]
    /// Bank files with leaves replaced, arrays cut: `compile --bank` gives a
    /// result or an error, never a panic; a changed bank is not accepted
    /// unless it is still a verified bank.
    #[test]
    fn mutated_bank_files_through_compile(muts in proptest::collection::vec((any::<usize>(), any::<usize>(), 0u8..3), 1..4)) {
        let d = tank_dir();
        let text = std::fs::read_to_string(d.join("Bank.bank.json")).unwrap();
        let mut v: serde_json::Value = serde_json::from_str(&text).unwrap();
        for (i, k, how) in muts {
            let mut all = Vec::new();
            leaves(&v, &mut Vec::new(), &mut all);
            let path = &all[i % all.len()];
            match how {
                // Cut the array the leaf is in (when it is in one).
                0 if path.len() > 1 => {
                    let (last, parent) = path.split_last().unwrap();
                    if let serde_json::Value::Array(a) = at(&mut v, parent) {
                        if let Ok(j) = last.parse::<usize>() {
                            if j < a.len() {
                                a.remove(j);
                            }
                        }
                    }
                }
                _ => *at(&mut v, path) = hostile_json(k),
            }
        }
        let case = d.join(format!("case-{}.bank.json", std::process::id()));
        std::fs::write(&case, serde_json::to_string(&v).unwrap()).unwrap();
        let out = d.join("out");
        let r = std::panic::catch_unwind(|| common::run(&[
            "compile", "--bank", case.to_str().unwrap(), "--target", "c", "--out", out.to_str().unwrap(),
        ]));
        let r = match r {
            Ok(r) => r,
            Err(e) => {
                let _ = std::fs::copy(&case, concat!(env!("CARGO_MANIFEST_DIR"), "/target/fuzz-failure.bank.json"));
                std::panic::resume_unwind(e)
            }
        };
        assert_sane("compile --bank", &r);
        if r.0 == 0 {
            // Accepted: what reached the sources is still clean.
            for f in std::fs::read_dir(&out).unwrap() {
                let t = std::fs::read_to_string(f.unwrap().path()).unwrap();
                for l in t.lines().filter(|l| l.contains("#error")) {
                    // The one `#error` fdic writes: the float build of a bank
                    // whose numbers single precision cannot hold.
                    assert!(
                        l.starts_with("#error \"") && l.ends_with("_USE_FLOAT)\"") && l.matches('"').count() == 2,
                        "an accepted bank injected code: `{l}`"
                    );
                }
            }
        }
    }

    /// CSV logs with header cells and values replaced, rows cut and
    /// repeated: `replay` gives a result or an error, never a panic.
    #[test]
    fn mutated_logs_through_replay(muts in proptest::collection::vec((any::<usize>(), any::<usize>(), any::<usize>(), 0u8..4), 1..4)) {
        let d = tank_dir();
        let mut rows: Vec<Vec<String>> = vec![
            vec!["t [s]".into(), "y_h [mm]".into(), "y_q [m/s]".into(), "q [m/s]".into()],
        ];
        for k in 0..20 {
            rows.push(vec![format!("{}", k as f64 * 0.01), "200".into(), "0.1".into(), "0.1".into()]);
        }
        let heads = ["t", "time", "t [V]", "y_h [V]", "y_h [m]", "y_h", "y_q [mm]", "q [-]", "x [s]", "", "\"", "[", "y_h [mm] = 1; }", "t [ms]"];
        let cells = ["nan", "inf", "-inf", "1e308", "-1e308", "1e-320", "", " ", "0x10", "1e999", "0", "-0", "1,2", "\u{feff}1"];
        for (i, j, k, how) in muts {
            let n = rows.len();
            match how {
                0 => {
                    let c = j % rows[0].len();
                    rows[0][c] = heads[k % heads.len()].into();
                }
                1 if n > 1 => {
                    let r = 1 + i % (n - 1);
                    let c = j % rows[r].len();
                    rows[r][c] = cells[k % cells.len()].into();
                }
                2 if n > 1 => {
                    rows.remove(1 + i % (n - 1));
                }
                _ => {
                    let r = rows[i % n].clone();
                    rows.insert(i % n, r);
                }
            }
        }
        let text: String = rows.iter().map(|r| r.join(",") + "\n").collect();
        let log = d.join(format!("case-{}.csv", std::process::id()));
        std::fs::write(&log, &text).unwrap();
        let r = std::panic::catch_unwind(|| common::run(&[
            "replay", d.join("tank.ema").to_str().unwrap(), "--spec", "Bank", "--csv", log.to_str().unwrap(),
        ]));
        let r = match r {
            Ok(r) => r,
            Err(e) => {
                let _ = std::fs::write(concat!(env!("CARGO_MANIFEST_DIR"), "/target/fuzz-failure.csv"), &text);
                std::panic::resume_unwind(e)
            }
        };
        assert_sane("replay", &r);
    }
}
