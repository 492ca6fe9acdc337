//! Helpers shared by the end-to-end tests.

/// Run `fdic ARGS…` in-process: exit code, standard output, standard error.
#[allow(dead_code)]
pub fn run(args: &[&str]) -> (i32, String, String) {
    let args: Vec<String> = std::iter::once("fdic")
        .chain(args.iter().copied())
        .map(String::from)
        .collect();
    let (mut out, mut err) = (Vec::new(), Vec::new());
    let code = fdic::run(&args, &mut out, &mut err);
    (
        code,
        String::from_utf8(out).unwrap(),
        String::from_utf8(err).unwrap(),
    )
}

/// The worked models `models/examples/*.ema`, sorted, as paths relative to the repository.
#[allow(dead_code)]
pub fn example_files() -> Vec<String> {
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/models/examples");
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| {
            format!(
                "models/examples/{}",
                e.unwrap().file_name().to_string_lossy()
            )
        })
        .filter(|p| p.ends_with(".ema"))
        .collect();
    v.sort();
    v
}

/// `text` with every number in scientific notation (`[-]d[.d]e[-]d`, not
/// inside a word) replaced by what `f` returns for it (`None`: kept). The
/// leading minus belongs to the number when `signed`. Used by snapshot
/// tests to round or redact machine-dependent digits.
#[allow(dead_code)]
pub fn map_scientific(text: &str, signed: bool, f: impl Fn(&str) -> Option<String>) -> String {
    let c: Vec<char> = text.chars().collect();
    let mut out = String::new();
    let mut i = 0;
    while i < c.len() {
        let boundary =
            i == 0 || !(c[i - 1].is_alphanumeric() || c[i - 1] == '_' || c[i - 1] == '.');
        let sign = signed && c[i] == '-' && c.get(i + 1).is_some_and(char::is_ascii_digit);
        if boundary && (c[i].is_ascii_digit() || sign) {
            let mut j = i + 1;
            while j < c.len() && (c[j].is_ascii_digit() || c[j] == '.') {
                j += 1;
            }
            if j < c.len() && c[j] == 'e' {
                let mut k = j + 1;
                if k < c.len() && c[k] == '-' {
                    k += 1;
                }
                let digits = k;
                while k < c.len() && c[k].is_ascii_digit() {
                    k += 1;
                }
                if k > digits {
                    let token: String = c[i..k].iter().collect();
                    if let Some(r) = f(&token) {
                        out.push_str(&r);
                        i = k;
                        continue;
                    }
                }
            }
        }
        out.push(c[i]);
        i += 1;
    }
    out
}

/// Tokens of a source: identifiers and numbers (with their exponent
/// signs), strings whole, single symbols; comments dropped (the mutated
/// text is one line).
#[allow(dead_code)]
pub fn tokens(src: &str) -> Vec<String> {
    let c: Vec<char> = src.chars().collect();
    let mut out = Vec::new();
    let mut i = 0;
    while i < c.len() {
        if c[i].is_whitespace() {
            i += 1;
        } else if c[i] == '/' && c.get(i + 1) == Some(&'/') {
            while i < c.len() && c[i] != '\n' {
                i += 1;
            }
        } else if c[i] == '/' && c.get(i + 1) == Some(&'*') {
            i += 2;
            while i + 1 < c.len() && !(c[i] == '*' && c[i + 1] == '/') {
                i += 1;
            }
            i += 2;
        } else if c[i] == '"' {
            let start = i;
            i += 1;
            while i < c.len() && c[i] != '"' {
                i += 1;
            }
            i += 1;
            out.push(c[start..i.min(c.len())].iter().collect());
        } else if c[i].is_alphanumeric() || c[i] == '_' || c[i] == '.' {
            let start = i;
            while i < c.len()
                && (c[i].is_alphanumeric()
                    || c[i] == '_'
                    || c[i] == '.'
                    || ((c[i] == '-' || c[i] == '+')
                        && c[start].is_ascii_digit()
                        && matches!(c[i - 1], 'e' | 'E')))
            {
                i += 1;
            }
            out.push(c[start..i].iter().collect());
        } else {
            out.push(c[i].to_string());
            i += 1;
        }
    }
    out
}

/// A small model with a sampled bank and scenarios (units on every signal,
/// a level sensor in millimetres): the seed of the hardening tests and of
/// the bank-file and CSV-log fuzzers.
#[allow(dead_code)]
pub const TANK: &str = r#"model Tank "a tank with a level sensor and a flow meter" {
    parameter a [1/s] = 0.5;
    state h [m];
    input q [m/s] : control;
    input f_h [m] : fault;
    input f_q [m/s] : fault;
    output y_h [mm] = h + f_h;
    output y_q [m/s] = q + f_q;
    der(h) = -a*h + q;
    operating_point rest { h = 0.2; q = 0.1; }
}
fdi Bank for Tank "both sensors, isolated" {
    signature identity;
    sample_time 10 [ms];
    threshold 0.01;
}
fdi Other for Tank "the level sensor alone" {
    signature [1, 0];
    sample_time 10 [ms];
}
scenario Quiet for Tank "fault-free" {
    duration 2 [s];
    integrator rk4, step = 1 [ms];
    start rest;
    input q = 0.1 [m/s];
    noise y_h = 0.5 [mm];
    monitor Bank;
}
scenario Level for Tank "level sensor bias" {
    extends Quiet;
    fault f_h = bias(50 [mm]) at 1 [s];
}
"#;
