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
    if k == 0 && n % 1000 == 0 {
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
