//! Code generation: a verified [`FilterBank`] as embeddable C99
//! (`<bank>.h`, `<bank>.c`) or a `no_std` Rust module (`<bank>.rs`).
//!
//! The generated step is the runtime's reference step (`fdic-runtime`
//! `monitor`) operation for operation: the same tables, the same order of
//! sums, so that simulation and embedded code agree to the last bit in
//! double precision. Coefficients are written as shortest round-trip
//! literals (Rust's `{:e}` of an `f64`, which reads back to the same
//! `f64`). Templates: `compiler/templates/` (minijinja, strict undefined).

pub mod names;

use crate::bank::FilterBank;
use minijinja::{Environment, UndefinedBehavior};
use serde::Serialize;

/// The target language.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Target {
    C,
    Rust,
}

/// Options of a generation.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub struct CodegenOptions {
    /// Single precision in the generated Rust (`Real = f32`); the C code
    /// selects it at compile time with `<PREFIX>_USE_FLOAT`.
    pub float: bool,
    /// The bank's inputs are SI ([`crate::bank::FilterBank::with_si_inputs`]):
    /// said so in the generated documentation.
    pub si_inputs: bool,
}

/// One generated file.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct GeneratedFile {
    pub name: String,
    pub text: String,
}

#[derive(Debug, Clone, PartialEq)]
pub enum CodegenError {
    /// A continuous bank: code runs at a sample time.
    Continuous(String),
    /// Single precision asked, and a number of the bank has no single
    /// precision value (the entry and why).
    FloatRange(String),
    Template(String),
}

impl std::fmt::Display for CodegenError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            CodegenError::Continuous(n) => write!(
                f,
                "bank `{n}` is continuous: generated code steps at a sample time\n  help: add `sample_time 1 [ms];` (the filters' rate) to the specification, and `discretize zoh | tustin;` or `design discrete;`"
            ),
            CodegenError::FloatRange(m) => write!(
                f,
                "{m}: the bank cannot run in single precision\n  help: generate it without `--float` (double precision)"
            ),
            CodegenError::Template(m) => write!(f, "template error: {m}"),
        }
    }
}

/// The first number of the bank that single precision cannot hold: a
/// coefficient, scale, offset, threshold or evaluation parameter beyond
/// the `f32` range (it would be infinite) or nonzero and below it (it
/// would be zero), named by where it is.
pub fn float_range_problem(bank: &FilterBank) -> Option<String> {
    let bad = |x: f64| {
        let y = x as f32;
        y.is_infinite() || (x != 0.0 && y == 0.0)
    };
    let why = |x: f64| {
        if (x as f32).is_infinite() {
            format!(
                "{x:e} exceeds the single-precision range (+/-{:e})",
                f32::MAX
            )
        } else {
            format!("{x:e} underflows to zero in single precision")
        }
    };
    for i in bank.inputs() {
        for (what, x) in [("scale", i.scale), ("offset", i.offset)] {
            if bad(x) {
                return Some(format!("the {what} of input `{}`, {}", i.name, why(x)));
            }
        }
    }
    let ev = bank.evaluation();
    for (what, x) in [
        ("alpha", ev.alpha),
        ("beta", ev.beta),
        ("gamma", ev.gamma),
        ("hysteresis", ev.release),
    ] {
        if bad(x) {
            return Some(format!("evaluation {what}, {}", why(x)));
        }
    }
    for r in bank.residuals() {
        if bad(r.threshold) {
            return Some(format!("the threshold of {}, {}", r.name, why(r.threshold)));
        }
        let f = &r.filter;
        for (m, rows) in [("A", &f.a), ("B", &f.b), ("C", &f.c), ("D", &f.d)] {
            for (i, row) in rows.iter().enumerate() {
                for (j, &x) in row.iter().enumerate() {
                    if bad(x) {
                        return Some(format!(
                            "{m}({}, {}) of residual {}, {}",
                            i + 1,
                            j + 1,
                            r.name,
                            why(x)
                        ));
                    }
                }
            }
        }
    }
    None
}

/// Shortest literal that reads back to `x` (C and Rust float syntax).
pub fn literal(x: f64) -> String {
    let s = format!("{x:e}");
    // `1e0` is a valid float literal in C only with a fraction or exponent,
    // which `{:e}` always has; make the mantissa explicit for readability.
    if s.contains('.') {
        s
    } else {
        s.replacen('e', ".0e", 1)
    }
}

/// `CamelCase` or `a.b` to a lowercase C/Rust identifier.
pub fn snake(name: &str) -> String {
    let mut out = String::new();
    let chars: Vec<char> = name.chars().collect();
    for (i, &c) in chars.iter().enumerate() {
        if c.is_ascii_uppercase() {
            let prev_lower =
                i > 0 && (chars[i - 1].is_ascii_lowercase() || chars[i - 1].is_ascii_digit());
            let next_lower = chars.get(i + 1).is_some_and(|n| n.is_ascii_lowercase());
            let prev_upper = i > 0 && chars[i - 1].is_ascii_uppercase();
            if i > 0 && (prev_lower || (prev_upper && next_lower)) && !out.ends_with('_') {
                out.push('_');
            }
            out.push(c.to_ascii_lowercase());
        } else if c.is_ascii_alphanumeric() {
            out.push(c);
        } else if !out.ends_with('_') {
            out.push('_');
        }
    }
    let out = out.trim_matches('_').to_string();
    if out.is_empty() || out.starts_with(|c: char| c.is_ascii_digit()) {
        format!("bank_{out}")
    } else {
        out
    }
}

#[derive(Serialize)]
struct InputCtx {
    name: String,
    field: String,
    unit: Option<String>,
    kind: &'static str,
    scale: String,
    offset: String,
}

#[derive(Serialize)]
struct FaultCtx {
    name: String,
    #[serde(rename = "macro")]
    macro_name: String,
    code: usize,
}

#[derive(Serialize)]
struct ResidualCtx {
    name: String,
    threshold: String,
    signature: String,
    signature_rs: String,
}

#[derive(Serialize)]
struct Ctx {
    tool: &'static str,
    /// What was rounded to zero (empty when nothing was).
    rounded: String,
    input_units: &'static str,
    schema: &'static str,
    version: String,
    source_hash: String,
    spec_hash: String,
    prefix: String,
    #[serde(rename = "PREFIX")]
    prefix_upper: String,
    spec: String,
    model: String,
    point: String,
    ts_text: String,
    method: String,
    real: &'static str,
    n_inputs: usize,
    n_residuals: usize,
    n_faults: usize,
    n_states: usize,
    total_order: usize,
    persistence: u32,
    /// `latch;`: the decision holds the first isolated fault until reset.
    latch: bool,
    /// `hysteresis R;` with `R < 1`: a fired residual stays fired while `θ ≥ R·τ`.
    hysteresis: bool,
    release: String,
    alpha: String,
    beta: String,
    gamma: String,
    inputs: Vec<InputCtx>,
    faults: Vec<FaultCtx>,
    residuals: Vec<ResidualCtx>,
    a_len: usize,
    b_len: usize,
    c_len: usize,
    a_rows: Vec<String>,
    b_rows: Vec<String>,
    c_rows: Vec<String>,
    d_rows: Vec<String>,
    step_lines: Vec<String>,
    /// The settled start ([`settle_lines`]) and its gains `K_i = (I − A_i)⁻¹ B_i`,
    /// laid out as `B`.
    settle_lines: Vec<String>,
    k_rows: Vec<String>,
    /// Why the bank has no single-precision build (C: an `#error` in it).
    float_range: Option<String>,
    /// Which coefficient tables the step reads (C: an unread static table is a warning).
    uses: Uses,
}

#[derive(Serialize)]
struct Uses {
    a: bool,
    b: bool,
    c: bool,
    d: bool,
    k: bool,
}

/// One table row per matrix row: literals joined by `, `, a trailing comma
/// on every row but the table's last. An empty table is one `0.0`.
fn table(rows: Vec<Vec<f64>>, lit: &dyn Fn(f64) -> String) -> Vec<String> {
    let rows: Vec<Vec<f64>> = rows.into_iter().filter(|r| !r.is_empty()).collect();
    if rows.is_empty() {
        return vec![lit(0.0)];
    }
    let n = rows.len();
    rows.into_iter()
        .enumerate()
        .map(|(i, r)| {
            let t = r.iter().map(|&x| lit(x)).collect::<Vec<_>>().join(", ");
            if i + 1 < n {
                format!("{t},")
            } else {
                t
            }
        })
        .collect()
}

/// `lhs = t₁ + t₂ + …;` over the products of the nonzero coefficients, one
/// term per line after the first; `zero` when there is none. C and Rust
/// evaluate `+` left to right: the order of the reference step.
fn sum_statement(lhs: &str, terms: &[String], zero: &str, indent: &str) -> Vec<String> {
    if terms.is_empty() {
        return vec![format!("{indent}{lhs} = {zero};")];
    }
    let mut out = vec![format!("{indent}{lhs} = {}", terms[0])];
    for t in &terms[1..] {
        out.push(format!("{indent}    + {t}"));
    }
    let last = out.pop().expect("one line at least");
    out.push(format!("{last};"));
    out
}

/// The unrolled step of every residual (the runtime's reference step):
/// `r_i = Σ C x + Σ D v`, then `x ← Σ A x + Σ B v`, over the nonzero
/// coefficients, each read from its table by a constant index.
fn step_lines(bank: &FilterBank, target: Target, upper: &str) -> Vec<String> {
    let m = bank.inputs().len();
    let (ta, tb, tc, td, zero) = match target {
        Target::C => (
            format!("{upper}_A"),
            format!("{upper}_B"),
            format!("{upper}_CM"),
            format!("{upper}_D"),
            format!("{upper}_C(0.0)"),
        ),
        Target::Rust => ("A".into(), "B".into(), "C".into(), "D".into(), "0.0".into()),
    };
    let real = format!("{}_real_t", upper.to_ascii_lowercase());
    let mut lines = Vec::new();
    let (mut xo, mut ao, mut bo) = (0, 0, 0);
    for (i, r) in bank.residuals().iter().enumerate() {
        let f = &r.filter;
        let n = f.order();
        lines.push(match target {
            Target::C => format!("/* {}: order {n} */", names::comment(&r.name)),
            Target::Rust => format!("// {}: order {n}", names::comment(&r.name)),
        });
        let c = f.c.first().cloned().unwrap_or_default();
        let d = f.d.first().cloned().unwrap_or_else(|| vec![0.0; m]);
        let mut rt: Vec<String> = (0..n)
            .filter(|&j| c[j] != 0.0)
            .map(|j| format!("{tc}[{}] * x{j}", xo + j))
            .collect();
        rt.extend(
            (0..m)
                .filter(|&k| d[k] != 0.0)
                .map(|k| format!("{td}[{}] * v[{k}]", i * m + k)),
        );
        if n == 0 {
            lines.extend(sum_statement(&format!("r[{i}]"), &rt, &zero, ""));
        } else {
            // The old state, read once (the components some term uses).
            let used: Vec<usize> = (0..n)
                .filter(|&j| c[j] != 0.0 || (0..n).any(|l| f.a[l][j] != 0.0))
                .collect();
            lines.push("{".into());
            match target {
                Target::C => {
                    lines.push(format!("    {real} *x = &s->x[{xo}];"));
                    for &j in &used {
                        lines.push(format!("    const {real} x{j} = x[{j}];"));
                    }
                }
                Target::Rust => {
                    lines.push(format!("    let x = &mut s.x[{xo}..{}];", xo + n));
                    for &j in &used {
                        lines.push(format!("    let x{j} = x[{j}];"));
                    }
                }
            }
            lines.extend(sum_statement(&format!("r[{i}]"), &rt, &zero, "    "));
            for l in 0..n {
                let mut t: Vec<String> = (0..n)
                    .filter(|&j| f.a[l][j] != 0.0)
                    .map(|j| format!("{ta}[{}] * x{j}", ao + l * n + j))
                    .collect();
                t.extend(
                    (0..m)
                        .filter(|&k| f.b[l][k] != 0.0)
                        .map(|k| format!("{tb}[{}] * v[{k}]", bo + l * m + k)),
                );
                lines.extend(sum_statement(&format!("x[{l}]"), &t, &zero, "    "));
            }
            lines.push("}".into());
        }
        xo += n;
        ao += n * n;
        bo += n * m;
    }
    lines
}

/// The steady state of each filter for a constant input:
/// `x = A x + B v` has the solution `x = K v`, `K = (I − A)⁻¹ B` (by
/// Gaussian elimination with complete pivoting, once, here); `None` for a
/// filter with a pole at 1 (no unique fixed point: it starts at rest, as
/// the runtime's `Monitor::settle` leaves it).
fn settle_gains(bank: &FilterBank) -> Vec<Option<Vec<Vec<f64>>>> {
    let m = bank.inputs().len();
    bank.residuals()
        .iter()
        .map(|r| {
            let f = &r.filter;
            let n = f.order();
            let ima: Vec<Vec<f64>> = (0..n)
                .map(|l| {
                    (0..n)
                        .map(|j| f64::from(u8::from(l == j)) - f.a[l][j])
                        .collect()
                })
                .collect();
            let mut k = vec![vec![0.0; m]; n];
            for c in 0..m {
                let col: Vec<f64> = (0..n).map(|l| f.b[l][c]).collect();
                let x = crate::numerics::linalg::solve_small(ima.clone(), col)?;
                if x.iter().any(|v| !v.is_finite()) {
                    return None;
                }
                for l in 0..n {
                    k[l][c] = x[l];
                }
            }
            Some(k)
        })
        .collect()
}

/// The settled start of every residual: `x ← K v` over the nonzero gains,
/// each read from the `K` table by a constant index; a filter with a pole
/// at 1 stays at rest and clears `settled`.
fn settle_lines(
    bank: &FilterBank,
    gains: &[Option<Vec<Vec<f64>>>],
    target: Target,
    upper: &str,
) -> Vec<String> {
    let m = bank.inputs().len();
    let (tk, zero, clear) = match target {
        Target::C => (
            format!("{upper}_K"),
            format!("{upper}_C(0.0)"),
            "settled = 0;",
        ),
        Target::Rust => ("K".into(), "0.0".into(), "settled = false;"),
    };
    let real = format!("{}_real_t", upper.to_ascii_lowercase());
    let mut lines = Vec::new();
    let (mut xo, mut ko) = (0, 0);
    for (r, g) in bank.residuals().iter().zip(gains) {
        let n = r.filter.order();
        if n > 0 {
            let name = names::comment(&r.name);
            match g {
                None => {
                    lines.push(match target {
                        Target::C => format!("/* {name}: a pole at 1, no steady state: at rest */"),
                        Target::Rust => format!("// {name}: a pole at 1, no steady state: at rest"),
                    });
                    lines.push(clear.to_string());
                }
                Some(k) => {
                    lines.push("{".into());
                    lines.push(match target {
                        Target::C => format!("    {real} *x = &s->x[{xo}];"),
                        Target::Rust => format!("    let x = &mut s.x[{xo}..{}];", xo + n),
                    });
                    for (l, row) in k.iter().enumerate() {
                        let t: Vec<String> = (0..m)
                            .filter(|&c| row[c] != 0.0)
                            .map(|c| format!("{tk}[{}] * v[{c}]", ko + l * m + c))
                            .collect();
                        lines.extend(sum_statement(&format!("x[{l}]"), &t, &zero, "    "));
                    }
                    lines.push("}".into());
                }
            }
        }
        xo += n;
        ko += n * m;
    }
    lines
}

/// The template context of a bank: one literal of every field the C and
/// Rust templates read. (Long, about 170 lines: the literal is the
/// contract with the templates, kept in one place.)
fn context(
    bank: &FilterBank,
    opts: CodegenOptions,
    prefix: &str,
    target: Target,
) -> Result<Ctx, CodegenError> {
    let upper = prefix.to_ascii_uppercase();
    // C: every coefficient through `<PREFIX>_C(x)` (an `f` suffix in the
    // float build, so no double constant is converted implicitly).
    let lit = |x: f64| match target {
        Target::C => format!("{upper}_C({})", literal(x)),
        Target::Rust => literal(x),
    };
    let ts = bank
        .sample_time()
        .ok_or_else(|| CodegenError::Continuous(bank.name().to_string()))?;
    let ins = bank.inputs();
    let lang = match target {
        Target::C => names::Lang::C,
        Target::Rust => names::Lang::Rust,
    };
    let fields = names::field_names(
        &ins.iter().map(|i| i.name.clone()).collect::<Vec<_>>(),
        lang,
        prefix,
    );
    let inputs = ins
        .iter()
        .zip(&fields)
        .map(|(i, f)| InputCtx {
            name: names::comment(&i.name),
            field: f.clone(),
            unit: i.unit.as_deref().map(names::comment),
            kind: match i.kind {
                crate::bank::InputKind::Measured => "measured",
                crate::bank::InputKind::Known => "known input",
            },
            scale: literal(i.scale),
            offset: literal(i.offset),
        })
        .collect();
    let faults = names::macro_names(bank.faults())
        .into_iter()
        .zip(bank.faults())
        .enumerate()
        .map(|(j, (m, n))| FaultCtx {
            name: names::comment(n),
            macro_name: m,
            code: j + 1,
        })
        .collect();
    let m = ins.len();
    let (mut x_off, mut a_off, mut b_off) = (0, 0, 0);
    let mut residuals = Vec::new();
    let (mut a_rows, mut b_rows, mut c_rows, mut d_rows) = (vec![], vec![], vec![], vec![]);
    for r in bank.residuals() {
        let f = &r.filter;
        let n = f.order();
        residuals.push(ResidualCtx {
            name: names::comment(&r.name),
            threshold: literal(r.threshold),
            signature: r
                .signature
                .iter()
                .map(|&s| if s { "1" } else { "0" })
                .collect::<Vec<_>>()
                .join(", "),
            signature_rs: r
                .signature
                .iter()
                .map(|&s| if s { "true," } else { "false," })
                .collect::<Vec<_>>()
                .join(" "),
        });
        a_rows.extend(f.a.iter().cloned());
        b_rows.extend(f.b.iter().cloned());
        c_rows.push(f.c.first().cloned().unwrap_or_default());
        d_rows.push(f.d.first().cloned().unwrap_or_else(|| vec![0.0; m]));
        x_off += n;
        a_off += n * n;
        b_off += n * m;
    }
    let total = x_off;
    let lines = step_lines(bank, target, &upper);
    let gains = settle_gains(bank);
    let k_rows: Vec<Vec<f64>> = bank
        .residuals()
        .iter()
        .zip(&gains)
        .flat_map(|(r, g)| match g {
            Some(k) => k.clone(),
            None => vec![vec![0.0; m]; r.filter.order()],
        })
        .collect();
    let settle = settle_lines(bank, &gains, target, &upper);
    let sig_line_fix = |mut v: Vec<ResidualCtx>| {
        // Rust: every element already carries its comma.
        for r in &mut v {
            r.signature_rs = r.signature_rs.trim_end().to_string();
        }
        v
    };
    Ok(Ctx {
        tool: "fdic",
        rounded: {
            let n: usize = bank.residuals().iter().map(|r| r.rounded_to_zero).sum();
            if n == 0 {
                String::new()
            } else {
                format!(
                    "{n} coefficient(s) at rounding level (at most {:e} of their matrix's largest) are emitted as 0; the transfer matrices are unchanged to 1e-10.",
                    crate::bank::ROUND_TO_ZERO
                )
            }
        },
        schema: crate::bank::BANK_SCHEMA,
        version: names::comment(&bank.provenance().version),
        source_hash: names::comment(&bank.provenance().source_hash),
        spec_hash: names::comment(&bank.provenance().spec_hash),
        prefix: prefix.to_string(),
        prefix_upper: prefix.to_ascii_uppercase(),
        spec: names::comment(bank.name()),
        model: names::comment(bank.model()),
        point: names::comment(bank.operating_point()),
        ts_text: literal(ts),
        method: bank
            .discretization()
            .map_or("continuous".into(), |d| names::comment(&d.describe())),
        real: if opts.float { "f32" } else { "f64" },
        input_units: if opts.si_inputs {
            "SI units"
        } else {
            "declared units"
        },
        n_inputs: m,
        n_residuals: bank.residuals().len(),
        n_faults: bank.faults().len(),
        n_states: total.max(1),
        total_order: total,
        persistence: bank.evaluation().persistence,
        latch: bank.evaluation().latch,
        hysteresis: bank.evaluation().release < 1.0,
        release: literal(bank.evaluation().release),
        alpha: literal(bank.evaluation().alpha),
        beta: literal(bank.evaluation().beta),
        gamma: literal(bank.evaluation().gamma),
        inputs,
        faults,
        residuals: sig_line_fix(residuals),
        a_len: a_off.max(1),
        b_len: b_off.max(1),
        c_len: total.max(1),
        a_rows: table(a_rows, &lit),
        b_rows: table(b_rows, &lit),
        c_rows: table(c_rows, &lit),
        d_rows: table(d_rows, &lit),
        k_rows: table(k_rows, &lit),
        uses: {
            let (a, b, c, d) = match target {
                Target::C => (
                    format!(" {upper}_A["),
                    format!(" {upper}_B["),
                    format!(" {upper}_CM["),
                    format!(" {upper}_D["),
                ),
                Target::Rust => (" A[".into(), " B[".into(), " C[".into(), " D[".into()),
            };
            let used = |t: &str| lines.iter().any(|l| l.contains(t));
            let k = match target {
                Target::C => format!(" {upper}_K["),
                Target::Rust => " K[".into(),
            };
            Uses {
                a: used(&a),
                b: used(&b),
                c: used(&c),
                d: used(&d),
                k: settle.iter().any(|l| l.contains(&k)),
            }
        },
        settle_lines: settle,
        step_lines: lines.clone(),
        float_range: float_range_problem(bank).map(|m| names::comment(&m).replace('"', "'")),
    })
}

const H_TEMPLATE: &str = include_str!("../../templates/bank.h.j2");
const C_TEMPLATE: &str = include_str!("../../templates/bank.c.j2");
const RS_TEMPLATE: &str = include_str!("../../templates/bank.rs.j2");

/// The sources of `bank` for `target`; file names from the bank's name
/// (`PaperFull` → `paper_full.h`, `paper_full.c`, `paper_full.rs`).
pub fn generate(
    bank: &FilterBank,
    target: Target,
    opts: CodegenOptions,
) -> Result<Vec<GeneratedFile>, CodegenError> {
    let prefix = names::module_name(bank.name());
    if opts.float {
        if let Some(m) = float_range_problem(bank) {
            return Err(CodegenError::FloatRange(m));
        }
    }
    let ctx = context(bank, opts, &prefix, target)?;
    let mut env = Environment::new();
    env.set_undefined_behavior(UndefinedBehavior::Strict);
    env.set_keep_trailing_newline(true);
    let t = |e: minijinja::Error| CodegenError::Template(e.to_string());
    let files: Vec<(String, &str)> = match target {
        Target::C => vec![
            (format!("{prefix}.h"), H_TEMPLATE),
            (format!("{prefix}.c"), C_TEMPLATE),
        ],
        Target::Rust => vec![(format!("{prefix}.rs"), RS_TEMPLATE)],
    };
    let mut out = Vec::new();
    for (name, src) in files {
        env.add_template_owned(name.clone(), src.to_string())
            .map_err(t)?;
        let text = env
            .get_template(&name)
            .map_err(t)?
            .render(&ctx)
            .map_err(t)?;
        out.push(GeneratedFile { name, text });
    }
    Ok(out)
}
