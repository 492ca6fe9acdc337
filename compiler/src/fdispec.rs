//! FDI specifications of the `.ema` language, lowered to what `compiler::fdi`
//! takes: the synthesis model's signal selection (measured outputs, known
//! inputs, disturbances, faults, noise), the requested signature, detection
//! (weak or strong at test frequencies), pole requirements, model reduction
//! and tolerance overrides. Names are checked against the linearized model,
//! with did-you-mean hints.

use crate::fdi::approximate::Nonstandard;
use crate::fdi::matching::MatchNorm;
use crate::fdi::FdiOptions;
use crate::numerics::complex::C64;
use crate::numerics::{DescriptorSystem, InputGroups, RankMethod};
use crate::units::resolve;
use fdic_grammar::ast::{
    Expr, ExprKind, FdiItem, FdiItemKind, FdiList, FdiSpec, File, Ident, SignatureSpec,
    ToleranceSetting,
};
use fdic_grammar::{Code, Diagnostic};
use serde::Serialize;

/// The requested signature.
#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum SignatureReq {
    Identity,
    Achievable,
    Matrix(Vec<Vec<bool>>),
}

/// Model reduction before synthesis.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum ReduceReq {
    Order(usize),
    Tolerance(f64),
}

/// How the bank reaches discrete time (`sample_time T;` given).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase", tag = "method")]
pub enum Discretization {
    /// The continuous filter, sampled with a zero-order hold on its inputs.
    Zoh,
    /// The continuous filter, bilinear map; `prewarp` in rad/s (exact there).
    Tustin { prewarp: Option<f64> },
    /// Synthesis on the ZOH-sampled plant (`design discrete;`): decoupling of
    /// the sampled plant is exact.
    Design,
}

impl Discretization {
    /// How the bank got to discrete time, for reports and file headers.
    pub fn describe(self) -> String {
        match self {
            Discretization::Zoh => "zero-order hold of the verified continuous filters".into(),
            Discretization::Tustin { prewarp: None } => {
                "Tustin of the verified continuous filters".into()
            }
            Discretization::Tustin { prewarp: Some(w) } => {
                format!("Tustin of the verified continuous filters, prewarped at {w} rad/s")
            }
            Discretization::Design => "designed and verified on the sampled plant".into(),
        }
    }
}

/// The residual evaluation of Varga's `FDSystem` (FaultDetectionTools):
/// `re ← γ·re + |r|`, then `θ = α·|r| + β·re`; residual i fires when
/// `θ_i ≥ τ_i` for `persistence` consecutive samples, and (with
/// `hysteresis R`) stays fired while `θ_i ≥ R·τ_i`; with `latch` the first
/// decision naming one fault holds until the bank is reset.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Evaluation {
    pub alpha: f64,
    pub beta: f64,
    pub gamma: f64,
    pub persistence: u32,
    /// The release level `R ∈ (0, 1]` of a fired residual, relative to
    /// its threshold (1: no hysteresis).
    #[serde(default = "no_hysteresis")]
    pub release: f64,
    /// An isolated fault stays the decision until reset.
    #[serde(default)]
    pub latch: bool,
}

fn no_hysteresis() -> f64 {
    1.0
}

impl Default for Evaluation {
    /// Varga's defaults: α = 0, β = 1, γ = 0.9; fire on the first sample;
    /// no hysteresis, no latch.
    fn default() -> Self {
        Evaluation {
            alpha: 0.0,
            beta: 1.0,
            gamma: 0.9,
            persistence: 1,
            release: 1.0,
            latch: false,
        }
    }
}

/// The largest `persistence` (samples).
pub const MAX_PERSISTENCE: u32 = 1_000_000;

impl Evaluation {
    /// What the language requires of an evaluation (the same rule for a
    /// specification and for a bank file given back): `α, β ≥ 0`, not both
    /// zero (else θ ≡ 0 and the residual never fires), `γ ∈ [0, 1)`, all
    /// finite, and a persistence from 1 to [`MAX_PERSISTENCE`].
    pub fn check(&self) -> Result<(), (&'static str, &'static str)> {
        let Evaluation {
            alpha,
            beta,
            gamma,
            persistence,
            release,
            ..
        } = *self;
        if !(release > 0.0 && release <= 1.0) {
            return Err((
                "the hysteresis is the release level of a fired residual relative to its threshold, in (0, 1]",
                "e.g. `hysteresis 0.5;` (a fired residual stays fired until θ falls below half its threshold)",
            ));
        }
        if !(alpha.is_finite()
            && beta.is_finite()
            && alpha >= 0.0
            && beta >= 0.0
            && alpha + beta > 0.0)
        {
            return Err((
                "alpha and beta are nonnegative and not both zero",
                "e.g. `evaluation alpha = 1, beta = 0;` (θ = |r|)",
            ));
        }
        if !(0.0..1.0).contains(&gamma) {
            return Err((
                "gamma is the forgetting factor of re, in [0, 1)",
                "e.g. `evaluation gamma = 0.9;`",
            ));
        }
        if !(1..=MAX_PERSISTENCE).contains(&persistence) {
            return Err((
                "the persistence is a whole number of samples, from 1 to 1000000",
                "e.g. `persistence 3;` (fire after 3 consecutive samples above threshold)",
            ));
        }
        Ok(())
    }
}

/// Varga's default threshold τ (every residual).
pub const DEFAULT_THRESHOLD: f64 = 1.0;

/// `tune over SET, ...;`: robust tuning of every filter's free combination.
#[derive(Clone, Debug)]
pub struct TuneReq {
    /// The model set.
    pub set: Ident,
    /// Points of the logarithmic frequency grid (default 100).
    pub frequencies: usize,
    /// The grid's ends in rad/s (default: the row's design range, a decade
    /// beyond it on each side).
    pub from: Option<f64>,
    pub to: Option<f64>,
    /// `extra_order = N`: the tuning may raise each filter's order by up to
    /// `N` above the least (default 0: the least-order filters only).
    pub extra_order: usize,
    pub span: fdic_grammar::Span,
}

/// Default number of frequencies of the tuning grid.
pub const DEFAULT_TUNE_FREQUENCIES: usize = 100;

/// A lowered FDI specification.
#[derive(Clone, Debug)]
pub struct FdiProblem {
    pub name: String,
    /// The specification's span, for diagnostics about it as a whole.
    pub span: fdic_grammar::Span,
    pub model: String,
    pub doc: Option<String>,
    pub at: Option<String>,
    pub lists: Vec<(FdiList, Vec<Ident>)>,
    pub signature: SignatureReq,
    /// `signature check ...;`: feasibility, nullspace dimensions and least
    /// orders of the rows only; no filter is synthesized.
    pub check: bool,
    pub options: FdiOptions,
    pub reduce: Option<ReduceReq>,
    /// Where each pole, the stability degree and the stability margin were
    /// written, and whether with a unit: they are checked against the
    /// model's time domain once it is known ([`synthesis_model`]).
    pub pole_spans: Vec<ValueAt>,
    pub sdeg_at: Option<ValueAt>,
    pub smarg_at: Option<ValueAt>,
    /// `sample_time T;` in seconds.
    pub sample_time: Option<f64>,
    pub discretization: Discretization,
    /// `threshold ...;`: one for every residual, or one per residual (empty:
    /// [`DEFAULT_THRESHOLD`]).
    pub thresholds: Vec<f64>,
    pub threshold_span: Option<fdic_grammar::Span>,
    pub evaluation: Evaluation,
    pub tune: Option<TuneReq>,
    /// `match M_r;`: exact model matching of the constant reference `M_r`
    /// (the signature is its support; each residual's fault response is a
    /// scalar transfer function times its row).
    pub matching: Option<Vec<Vec<f64>>>,
    /// `match BLOCK;`: a dynamic reference (approximate matching only).
    pub matching_block: Option<Ident>,
    /// `weight INPUT = value;`: the expected size of an input in the
    /// leakage the tuning minimizes (SI, with the unit given, if any).
    pub weights: Vec<(Ident, f64, Option<crate::units::Dim>)>,
    /// Where `combine H;` was written (its rows are in
    /// `options.combination`).
    pub combination_span: Option<fdic_grammar::Span>,
    /// Where the operating point of `at NAME;` was named.
    pub at_span: Option<fdic_grammar::Span>,
    /// Where the signature (or the matching reference) was written.
    pub signature_span: Option<fdic_grammar::Span>,
}

impl FdiProblem {
    /// The threshold of residual `i` of `n`.
    pub fn threshold(&self, i: usize) -> f64 {
        match self.thresholds.len() {
            0 => DEFAULT_THRESHOLD,
            1 => self.thresholds[0],
            _ => self.thresholds.get(i).copied().unwrap_or(DEFAULT_THRESHOLD),
        }
    }
}

/// `combine H;` against the synthesis model: one entry per measured output,
/// one row per residual, and nothing to decouple but the known inputs (the
/// basis `[I, −G_u]` the combination acts on annihilates those alone).
fn combination_checks(
    p: &FdiProblem,
    at: fdic_grammar::Span,
    outs: &[usize],
    dist: &[usize],
    lin: &DescriptorSystem,
    faults: &[usize],
) -> Vec<Diagnostic> {
    let mut diags = Vec::new();
    let h = &p.options.combination;
    let names: Vec<&str> = outs.iter().map(|&i| lin.output_names[i].as_str()).collect();
    if h[0].len() != outs.len() {
        diags.push(bad(
            at,
            format!(
                "the combination has {} columns for {} measured outputs",
                h[0].len(),
                outs.len()
            ),
            &format!("one column per measured output: {}", names.join(", ")),
        ));
    }
    if !dist.is_empty() {
        let d: Vec<&str> = dist.iter().map(|&i| lin.input_names[i].as_str()).collect();
        diags.push(bad(
            at,
            format!(
                "a combination of the output estimation errors y − G_u u does not decouple the disturbances ({})",
                d.join(", ")
            ),
            "remove `combine` (the least-order search decouples them), or declare them as noise",
        ));
    }
    // The residuals' rows: a reference's (approximate matching decouples
    // no fault), else the signature's (a combination decouples no fault:
    // the synthesis checks that it sees exactly the row's).
    let rows: Option<Vec<Vec<bool>>> = match (&p.matching, &p.signature) {
        (Some(m), _) => Some(vec![vec![true; faults.len()]; m.len()]),
        (None, _) if p.matching_block.is_some() => None,
        (None, SignatureReq::Matrix(m)) => Some(m.clone()),
        (None, SignatureReq::Identity) => Some(
            (0..faults.len())
                .map(|i| (0..faults.len()).map(|j| i == j).collect())
                .collect(),
        ),
        (None, SignatureReq::Achievable) => {
            diags.push(bad(
                at,
                "the achievable signatures are not known before the analysis: a combination needs the residuals' rows",
                "give the signature (`signature [1, 0; 0, 1];`), one combination row per residual",
            ));
            None
        }
    };
    if let Some(rows) = rows {
        if rows.len() != h.len() {
            diags.push(bad(
                at,
                format!(
                    "the combination has {} rows for {} residuals",
                    h.len(),
                    rows.len()
                ),
                "one row per residual of the specification",
            ));
        }
    }
    diags
}

/// The rows of a matrix of plain numbers (`combine H;`, `match M_r;`):
/// entries `in_range`, no zero row, rows of one length; the messages say
/// what the matrix is (`what`) and its columns (`columns`).
fn number_rows(
    e: &Expr,
    what: &str,
    in_range: fn(f64) -> bool,
    range_hint: &str,
    zero_hint: &str,
    columns: &str,
) -> Result<Vec<Vec<f64>>, Diagnostic> {
    let ExprKind::Matrix(rows) = &e.kind else {
        unreachable!("grammar: a matrix")
    };
    let mut out = Vec::new();
    for row in rows {
        let r = row
            .iter()
            .map(|x| number(x, false))
            .collect::<Result<Vec<f64>, _>>()?;
        if let Some((x, v)) = row.iter().zip(&r).find(|(_, v)| !in_range(**v)) {
            return Err(bad(
                x.span,
                format!("the {what} entry {v:e} is out of range"),
                range_hint,
            ));
        }
        if r.iter().all(|&v| v == 0.0) {
            return Err(bad(
                e.span,
                format!("a row of the {what} is zero"),
                zero_hint,
            ));
        }
        out.push(r);
    }
    let w = out.first().map_or(0, |r| r.len());
    if out.iter().any(|r| r.len() != w) {
        return Err(bad(
            e.span,
            format!("the rows of the {what} have different lengths"),
            columns,
        ));
    }
    Ok(out)
}

/// The rows of `combine H;`: plain numbers below 1e100, rows of one
/// length, none zero.
fn combination_rows(e: &Expr) -> Result<Vec<Vec<f64>>, Diagnostic> {
    number_rows(
        e,
        "combination",
        |v| v.is_finite() && v.abs() <= 1e100,
        "entries of the combination are plain numbers below 1e100 in size",
        "each row combines the measured outputs' estimation errors into one residual",
        "one column per measured output, in the order of `measured`",
    )
}

/// A duration in seconds: a plain number (seconds) or one with a unit of time.
fn duration(e: &Expr, what: &str) -> Result<f64, Diagnostic> {
    let v = match &e.kind {
        ExprKind::Number { value, unit } => {
            let mut v = *value;
            if let Some(u) = unit {
                let r = resolve(u)?;
                if r.dim != crate::units::Dim::base(2) {
                    return Err(Diagnostic::error(
                        Code::UnitMismatch,
                        e.span,
                        format!("{what} in `[{}]`, which is not a time", u.text()),
                    )
                    .label("not a time")
                    .hint("write it in seconds (plain, or `[s]`) or e.g. `[ms]`"));
                }
                v *= r.scale;
            }
            v
        }
        _ => {
            return Err(bad(
                e.span,
                "expected a number",
                "write a constant such as `1 [ms]` or `0.001`",
            ))
        }
    };
    if !(v.is_finite() && v > 0.0) {
        return Err(bad(
            e.span,
            format!("{what} must be positive and finite (got {v})"),
            "e.g. `sample_time 1 [ms];`",
        ));
    }
    Ok(v)
}

/// The place of a value in the source, and whether it carried a unit.
#[derive(Clone, Copy, Debug)]
pub struct ValueAt {
    pub span: fdic_grammar::Span,
    pub unit: bool,
}

/// The options of `approximate`: how a non-standard problem is made
/// standard (`nonstandard = stabilize | regularize | wiener_hopf |
/// wiener_hopf_shift | wiener_hopf_regularize`), the regularization
/// `epsilon` (relative to the row's fault gain, default 0.1) and the zero
/// shift `zero_shift` (a stability degree, default −0.05).
fn approximate_options(params: &[(Ident, Expr)]) -> Result<(Nonstandard, MatchNorm), Diagnostic> {
    const METHODS: [&str; 5] = [
        "stabilize",
        "regularize",
        "wiener_hopf",
        "wiener_hopf_shift",
        "wiener_hopf_regularize",
    ];
    let (mut method, mut epsilon, mut shift) = (None, None, None);
    let mut norm = MatchNorm::Hinf;
    for (name, e) in params {
        match name.name.as_str() {
            "norm" => {
                norm = match &e.kind {
                    ExprKind::Name(path) if path.parts.len() == 1 && path.parts[0].name == "h2" => {
                        MatchNorm::H2
                    }
                    ExprKind::Name(path) if path.parts.len() == 1 && path.parts[0].name == "hinf" => {
                        MatchNorm::Hinf
                    }
                    _ => {
                        return Err(bad(
                            e.span,
                            "the norm of approximate matching is `hinf` or `h2`",
                            "e.g. `approximate, norm = h2;` with a `match` statement",
                        ))
                    }
                };
            }
            "nonstandard" => {
                let word = match &e.kind {
                    ExprKind::Name(path) if path.parts.len() == 1 => path.parts[0].clone(),
                    _ => {
                        return Err(bad(
                            e.span,
                            "the non-standard method is a word",
                            "one of `stabilize`, `regularize`, `wiener_hopf`, `wiener_hopf_shift`, `wiener_hopf_regularize`",
                        ))
                    }
                };
                if !METHODS.contains(&word.name.as_str()) {
                    return Err(Diagnostic::error(
                        Code::BadSpecification,
                        word.span,
                        format!("unknown non-standard method `{}`", word.name),
                    )
                    .suggest(
                        &word.name,
                        METHODS,
                        Some("`approximate, nonstandard = regularize, epsilon = 0.1;`".into()),
                    ));
                }
                method = Some((word.name.clone(), word.span));
            }
            "epsilon" => {
                let v = number(e, false)?;
                if !(v > 0.0 && v.is_finite()) {
                    return Err(bad(
                        e.span,
                        format!("the regularization `epsilon` is positive (got {v})"),
                        "a noise floor relative to the fault gain, e.g. `epsilon = 0.1`",
                    ));
                }
                epsilon = Some((v, e.span));
            }
            "zero_shift" => {
                let v = number(e, false)?;
                if !(v != 0.0 && v.is_finite()) {
                    return Err(bad(
                        e.span,
                        format!("the zero shift is a stability degree (got {v})"),
                        "e.g. `zero_shift = -0.1` (a modulus below 1 with `design discrete;`)",
                    ));
                }
                shift = Some((v, e.span));
            }
            _ => {
                return Err(Diagnostic::error(
                    Code::BadSpecification,
                    name.span,
                    format!("unknown option of `approximate`: `{}`", name.name),
                )
                .suggest(
                    &name.name,
                    ["nonstandard", "epsilon", "zero_shift", "norm"],
                    Some("`approximate [optimal] [, nonstandard = METHOD] [, epsilon = ε] [, zero_shift = δ] [, norm = h2];`".into()),
                ))
            }
        }
    }
    let word = method.as_ref().map(|(w, _)| w.as_str());
    let eps = epsilon.map_or(0.1, |(v, _)| v);
    let delta = shift.map_or(-0.05, |(v, _)| v);
    if let (Some((_, span)), false) = (
        epsilon,
        matches!(word, Some("regularize" | "wiener_hopf_regularize")),
    ) {
        return Err(bad(
            span,
            "`epsilon` is the regularization of `nonstandard = regularize` or `wiener_hopf_regularize`",
            "add `nonstandard = regularize` or remove `epsilon`",
        ));
    }
    if let (Some((_, span)), false) = (shift, word == Some("wiener_hopf_shift")) {
        return Err(bad(
            span,
            "`zero_shift` is the shift of `nonstandard = wiener_hopf_shift`",
            "add `nonstandard = wiener_hopf_shift` or remove `zero_shift`",
        ));
    }
    let method = match word {
        None | Some("stabilize") => Nonstandard::Stabilize,
        Some("regularize") => Nonstandard::Regularize { epsilon: eps },
        Some("wiener_hopf") => Nonstandard::WienerHopf,
        Some("wiener_hopf_shift") => Nonstandard::WienerHopfShift { zero_shift: delta },
        _ => Nonstandard::WienerHopfRegularize { epsilon: eps },
    };
    Ok((method, norm))
}

fn bad(span: fdic_grammar::Span, msg: impl Into<String>, hint: &str) -> Diagnostic {
    Diagnostic::error(Code::BadSpecification, span, msg).hint(hint)
}

/// A constant number, with an optional unit converted to SI (tolerances,
/// orders: plain numbers).
fn number(e: &Expr, _rad_per_s: bool) -> Result<f64, Diagnostic> {
    match &e.kind {
        ExprKind::Number { value, unit } => {
            let mut v = *value;
            if let Some(u) = unit {
                v *= resolve(u)?.scale;
            }
            if !v.is_finite() {
                return Err(bad(
                    e.span,
                    format!("{v} is not a finite number"),
                    "write a finite constant (1e999 overflows)",
                ));
            }
            Ok(v)
        }
        ExprKind::Neg(x) => Ok(-number(x, false)?),
        _ => Err(bad(
            e.span,
            "expected a number",
            "write a constant such as `-10` or `1e-6`",
        )),
    }
}

/// The largest magnitude of a pole, stability degree or margin, test or
/// prewarp frequency (rad/s): faster dynamics overflow the filters' matrices.
pub const MAX_SPEC_FREQUENCY: f64 = 1e12;

/// A frequency or a pole in rad/s: a plain number, or one with a unit of
/// frequency (`[rad/s]`, `[1/s]`, `[Hz]` and its prefixes — cycles, so times
/// 2π — or `[rpm]`); any other unit is an error. Returns the value and
/// whether a unit was given.
fn frequency(e: &Expr, what: &str) -> Result<(f64, bool), Diagnostic> {
    let (v, unit) = frequency_value(e, what)?;
    if !v.is_finite() {
        return Err(bad(
            e.span,
            format!("{what} is not finite ({v})"),
            "write a finite constant (1e999 overflows)",
        ));
    }
    if v.abs() > MAX_SPEC_FREQUENCY {
        return Err(bad(
            e.span,
            format!("{what} is {v:e} rad/s, beyond {MAX_SPEC_FREQUENCY:e} rad/s"),
            "a filter with dynamics that fast would overflow its matrices; use a value within the plant's bandwidth",
        ));
    }
    Ok((v, unit))
}

fn frequency_value(e: &Expr, what: &str) -> Result<(f64, bool), Diagnostic> {
    match &e.kind {
        ExprKind::Number { value, unit } => {
            let Some(u) = unit else {
                return Ok((*value, false));
            };
            let r = resolve(u)?;
            let per_second = crate::units::Dim::base(2).powi(-1);
            if r.dim != per_second {
                return Err(Diagnostic::error(
                    Code::UnitMismatch,
                    e.span,
                    format!("{what} in `[{}]`, which is not a frequency", u.text()),
                )
                .label("not a frequency")
                .hint("write it in rad/s (plain, or `[rad/s]`) or in `[Hz]`"));
            }
            let hz = u.factors.len() == 1 && u.factors[0].0.ends_with("Hz") && u.factors[0].1 == 1;
            let v = value * r.scale * if hz { 2.0 * std::f64::consts::PI } else { 1.0 };
            Ok((v, true))
        }
        ExprKind::Neg(x) => frequency_value(x, what).map(|(v, u)| (-v, u)),
        _ => Err(bad(
            e.span,
            "expected a number",
            "write a constant such as `-10`, `2 [rad/s]` or `0.5 [Hz]`",
        )),
    }
}

/// A complex constant: sums and differences of real numbers (with a unit
/// of frequency, see [`frequency`]) and imaginary ones (`3i`), products of
/// such. Returns the value and whether a unit was given.
fn complex(e: &Expr) -> Result<(C64, bool), Diagnostic> {
    match &e.kind {
        ExprKind::Number { .. } => frequency(e, "a pole").map(|(v, u)| (C64::real(v), u)),
        ExprKind::Imag(v) if !v.is_finite() => Err(bad(
            e.span,
            format!("a pole is not finite ({v}i)"),
            "write a finite constant (1e999 overflows)",
        )),
        ExprKind::Imag(v) if v.abs() > MAX_SPEC_FREQUENCY => Err(bad(
            e.span,
            format!("a pole's imaginary part is {v:e}, beyond {MAX_SPEC_FREQUENCY:e} rad/s"),
            "a filter with dynamics that fast would overflow its matrices",
        )),
        ExprKind::Imag(v) => Ok((C64::new(0.0, *v), false)),
        ExprKind::Neg(x) => complex(x).map(|(z, u)| (-z, u)),
        ExprKind::Binary(op, a, b) => {
            let ((x, ua), (y, ub)) = (complex(a)?, complex(b)?);
            let z = match op {
                fdic_grammar::ast::BinOp::Add => x + y,
                fdic_grammar::ast::BinOp::Sub => x - y,
                fdic_grammar::ast::BinOp::Mul => x * y,
                _ => {
                    return Err(bad(
                        e.span,
                        "a pole is written as `a`, `a+bi` or `a-bi`",
                        "e.g. `poles -2+3i, -2-3i;`",
                    ))
                }
            };
            if z.abs() > MAX_SPEC_FREQUENCY {
                return Err(bad(
                    e.span,
                    format!(
                        "a pole of magnitude {:e}, beyond {MAX_SPEC_FREQUENCY:e} rad/s",
                        z.abs()
                    ),
                    "a filter with dynamics that fast would overflow its matrices",
                ));
            }
            Ok((z, ua || ub))
        }
        _ => Err(bad(
            e.span,
            "expected a number",
            "a pole is written as `a`, `a+bi` or `a-bi`, e.g. `poles -2+3i, -2-3i;`",
        )),
    }
}

/// The pole requirements against the model's time domain: continuous time,
/// poles, stability degree and margin in the open left half plane (units
/// of frequency allowed); discrete time, in the open unit disc (plain
/// numbers: points and radii of the z-plane); requested poles inside the
/// margin, the degree inside the margin, complex poles in conjugate pairs.
fn check_regions(p: &FdiProblem, discrete: bool) -> Vec<Diagnostic> {
    let mut out = Vec::new();
    let o = &p.options;
    let stable = |z: C64| if discrete { z.abs() < 1.0 } else { z.re < 0.0 };
    let measure = |z: C64| if discrete { z.abs() } else { z.re };
    let region = if discrete {
        "inside the unit circle"
    } else {
        "in the left half plane"
    };
    let unit_in_z = |at: &ValueAt, what: &str| {
        Diagnostic::error(
            Code::UnitMismatch,
            at.span,
            format!("{what} of a discrete-time filter has no unit"),
        )
        .label("a unit")
        .hint("in discrete time poles are points of the z-plane and margins are radii, e.g. `poles 0.5;`, `stability_degree 0.9;`")
    };
    for (z, at) in o.poles.iter().zip(&p.pole_spans) {
        if discrete && at.unit {
            out.push(unit_in_z(at, "a pole"));
        } else if !stable(*z) {
            out.push(bad(
                at.span,
                format!("pole {} is not stable", fmt_pole(*z)),
                if discrete {
                    "the poles of a discrete-time filter lie inside the unit circle, |z| < 1"
                } else {
                    "residual filter poles must have negative real parts"
                },
            ));
        } else if let Some(m) = o.smarg.filter(|&m| measure(*z) > m) {
            out.push(bad(
                at.span,
                format!(
                    "pole {} lies outside the stability margin {m}",
                    fmt_pole(*z)
                ),
                "requested poles must satisfy `stability_margin`",
            ));
        }
        if z.im != 0.0 && !o.poles.iter().any(|w| w.re == z.re && w.im == -z.im) {
            out.push(bad(
                at.span,
                format!("pole {} has no complex conjugate in the list", fmt_pole(*z)),
                "complex poles come in conjugate pairs: add the conjugate, e.g. `poles -2+3i, -2-3i;`",
            ));
        }
    }
    for (v, at, what) in [
        (o.sdeg, &p.sdeg_at, "the stability degree"),
        (o.smarg, &p.smarg_at, "the stability margin"),
    ] {
        let (Some(v), Some(at)) = (v, at) else {
            continue;
        };
        if discrete && at.unit {
            out.push(unit_in_z(at, what));
        } else if !(if discrete {
            (0.0..1.0).contains(&v)
        } else {
            v < 0.0
        }) {
            out.push(bad(
                at.span,
                format!("{what} {v} is not {region}"),
                if discrete {
                    "in discrete time it is a radius in [0, 1), e.g. `stability_degree 0.9;`"
                } else {
                    "it is a negative real part, e.g. `stability_degree -3;`"
                },
            ));
        }
    }
    if let (Some(d), Some(m), Some(at)) = (o.sdeg, o.smarg, &p.sdeg_at) {
        if d > m {
            out.push(bad(
                at.span,
                format!("the stability degree {d} lies outside the stability margin {m}"),
                "the poles that are moved go to the stability degree, which must satisfy the margin",
            ));
        }
    }
    out
}

fn fmt_pole(z: C64) -> String {
    if z.im == 0.0 {
        format!("{}", z.re)
    } else {
        format!("{}{:+}i", z.re, z.im)
    }
}

/// Lower the specification `name` of `file`.
pub fn lower_spec(file: &File, name: &str) -> Result<FdiProblem, Vec<Diagnostic>> {
    let spec: &FdiSpec = file.spec(name).ok_or_else(|| {
        let names: Vec<&str> = file.specs.iter().map(|s| s.name.name.as_str()).collect();
        vec![Diagnostic::error(
            Code::UnknownName,
            fdic_grammar::Span::new(0, 0),
            format!("no FDI specification named `{name}`"),
        )
        .suggest(
            name,
            names.iter().copied(),
            Some(format!("the file defines: {}", names.join(", "))),
        )]
    })?;
    let mut diags = Vec::new();
    if file.block(&spec.model.name).is_none() {
        let names: Vec<&str> = file.blocks.iter().map(|b| b.name.name.as_str()).collect();
        diags.push(
            Diagnostic::error(
                Code::UnknownName,
                spec.model.span,
                format!("no model named `{}`", spec.model.name),
            )
            .label("the specification applies to this model")
            .suggest(&spec.model.name, names.iter().copied(), None),
        );
    }
    let mut l = SpecLowerer {
        file,
        p: FdiProblem::new(spec),
        seen: Vec::new(),
        discretize_at: None,
        approximate_span: None,
    };
    for item in &spec.items {
        if let Err(d) = l.item(item, &mut diags) {
            diags.push(d);
        }
    }
    diags.extend(l.cross_checks());
    if diags.iter().any(|d| d.is_error()) {
        return Err(diags);
    }
    Ok(l.p)
}

impl FdiProblem {
    /// The problem of a specification before its statements: the defaults.
    fn new(spec: &FdiSpec) -> FdiProblem {
        FdiProblem {
            name: spec.name.name.clone(),
            span: spec.name.span,
            model: spec.model.name.clone(),
            doc: spec.doc.clone(),
            at: None,
            lists: Vec::new(),
            signature: SignatureReq::Identity,
            check: false,
            options: FdiOptions::default(),
            reduce: None,
            pole_spans: Vec::new(),
            sdeg_at: None,
            smarg_at: None,
            sample_time: None,
            discretization: Discretization::Zoh,
            thresholds: Vec::new(),
            threshold_span: None,
            evaluation: Evaluation::default(),
            tune: None,
            matching: None,
            matching_block: None,
            weights: Vec::new(),
            combination_span: None,
            signature_span: None,
            at_span: None,
        }
    }
}

/// A specification's statements lowered one at a time into its problem
/// ([`SpecLowerer::item`]: one statement kind per arm), then the checks
/// across statements ([`SpecLowerer::cross_checks`]).
struct SpecLowerer<'a> {
    file: &'a File,
    p: FdiProblem,
    /// The statements given so far (each at most once), with their spans.
    seen: Vec<(&'static str, fdic_grammar::Span)>,
    discretize_at: Option<fdic_grammar::Span>,
    approximate_span: Option<fdic_grammar::Span>,
}

impl SpecLowerer<'_> {
    /// A statement that may be given once: a second one is an error
    /// pointing at the first.
    fn once(&mut self, key: &'static str, span: fdic_grammar::Span, diags: &mut Vec<Diagnostic>) {
        if let Some((_, first)) = self.seen.iter().find(|(k, _)| *k == key) {
            diags.push(
                Diagnostic::error(Code::Duplicate, span, format!("`{key}` given twice"))
                    .related(*first, "first given here"),
            );
        } else {
            self.seen.push((key, span));
        }
    }

    /// One statement into the problem.
    fn item(&mut self, item: &FdiItem, diags: &mut Vec<Diagnostic>) -> Result<(), Diagnostic> {
        let span = item.span;
        match &item.kind {
            FdiItemKind::At(id) => {
                self.once("at", span, diags);
                self.p.at = Some(id.name.clone());
                self.p.at_span = Some(id.span);
            }
            FdiItemKind::List(kind, names) => {
                self.once(list_key(*kind), span, diags);
                self.p.lists.push((*kind, names.clone()));
            }
            FdiItemKind::Signature(s, check) => {
                self.once("signature", span, diags);
                self.p.signature_span = Some(span);
                self.p.check = *check;
                self.p.signature = signature_req(s)?;
            }
            FdiItemKind::Detection(freqs) => {
                self.once("detection", span, diags);
                self.p.options.fd_freq = test_frequencies(freqs.as_deref(), span)?;
            }
            FdiItemKind::Poles(ps) => {
                self.once("poles", span, diags);
                let (poles, spans) = filter_poles(ps)?;
                self.p.options.poles = poles;
                self.p.pole_spans.extend(spans);
            }
            FdiItemKind::StabilityDegree(e) => {
                self.once("stability_degree", span, diags);
                let (v, unit) = frequency(e, "the stability degree")?;
                self.p.options.sdeg = Some(v);
                self.p.sdeg_at = Some(ValueAt { span: e.span, unit });
            }
            FdiItemKind::StabilityMargin(e) => {
                self.once("stability_margin", span, diags);
                let (v, unit) = frequency(e, "the stability margin")?;
                self.p.options.smarg = Some(v);
                self.p.smarg_at = Some(ValueAt { span: e.span, unit });
            }
            FdiItemKind::Reduce { order, tol } => {
                self.once("reduce", span, diags);
                self.p.reduce = Some(reduce_req(order.as_ref(), tol.as_ref())?);
            }
            FdiItemKind::Tolerance(settings) => {
                apply_tolerances(&mut self.p.options, settings, span)?;
            }
            FdiItemKind::SampleTime(e) => {
                self.once("sample_time", span, diags);
                self.p.sample_time = Some(duration(e, "the sample time")?);
            }
            FdiItemKind::Discretize(m) => {
                self.once("discretize", span, diags);
                self.discretize_at = Some(span);
                self.p.discretization = discretization(m.as_ref())?;
            }
            FdiItemKind::Design(w) => {
                self.once("discretize", span, diags);
                self.discretize_at = Some(span);
                self.p.discretization = design_mode(w)?;
            }
            FdiItemKind::Threshold(es) => {
                self.once("threshold", span, diags);
                self.p.threshold_span = Some(span);
                self.p.thresholds.extend(thresholds(es)?);
            }
            FdiItemKind::Latch => {
                self.once("latch", span, diags);
                self.p.evaluation.latch = true;
            }
            FdiItemKind::Hysteresis(e) => {
                self.once("hysteresis", span, diags);
                self.p.evaluation.release = number(e, false)?;
                if let Err((what, hint)) = self.p.evaluation.check() {
                    return Err(bad(e.span, what, hint));
                }
            }
            FdiItemKind::Persistence(e) => {
                self.once("persistence", span, diags);
                self.p.evaluation.persistence = persistence(e)?;
            }
            FdiItemKind::Evaluation(params) => {
                self.once("evaluation", span, diags);
                apply_evaluation(&mut self.p.evaluation, params, span)?;
            }
            FdiItemKind::Tune(set, params) => {
                self.once("tune", span, diags);
                self.p.tune = Some(tune_req(set, params, span)?);
            }
            FdiItemKind::Match(e) => {
                self.once("signature", span, diags);
                self.p.signature_span = Some(e.span);
                let m = match_rows(e)?;
                self.p.signature = SignatureReq::Matrix(
                    m.iter()
                        .map(|r| r.iter().map(|&v| v != 0.0).collect())
                        .collect(),
                );
                self.p.matching = Some(m);
            }
            FdiItemKind::MatchBlock(b) => {
                self.once("signature", span, diags);
                if self.file.block(&b.name).is_none() {
                    return Err(Diagnostic::error(
                        Code::UnknownName,
                        b.span,
                        format!("no block named `{}` for the reference", b.name),
                    )
                    .hint("write the reference as a `transfer` or `linear` block whose inputs are the faults"));
                }
                self.p.matching_block = Some(b.clone());
            }
            FdiItemKind::Combine(e) => {
                self.once("combine", span, diags);
                self.p.options.combination = combination_rows(e)?;
                self.p.combination_span = Some(e.span);
            }
            FdiItemKind::Approximate(optimal, params) => {
                self.once("approximate", span, diags);
                self.p.options.approximate = true;
                self.p.options.approximate_optimal = *optimal;
                (self.p.options.nonstandard, self.p.options.matching_norm) =
                    approximate_options(params)?;
                self.approximate_span = Some(span);
            }
            FdiItemKind::Weight(name, e) => {
                let w = weight(name, e, &self.p.weights)?;
                self.p.weights.push(w);
            }
            FdiItemKind::Unknown(w) => return Err(unknown_statement(w)),
        }
        Ok(())
    }

    /// The checks across statements: `norm = h2` without a reference, a
    /// `combine` beside what chooses the combination itself, the zero
    /// shift's domain, a discretization without a sample time.
    fn cross_checks(&self) -> Vec<Diagnostic> {
        let p = &self.p;
        let mut diags = Vec::new();
        if let (Some(at), MatchNorm::H2, None, None) = (
            self.approximate_span,
            p.options.matching_norm,
            &p.matching,
            &p.matching_block,
        ) {
            diags.push(bad(
                at,
                "`norm = h2` is the norm of approximate model matching",
                "add a reference (`match [1, 0; 0, 1];` or `match BLOCK;`), or remove `norm = h2`",
            ));
        }
        if let Some(at) = p.combination_span {
            let conflict = if p.options.approximate_optimal {
                Some((
                    "`approximate optimal` chooses the combination for the gap, `combine` fixes it",
                    "remove one of them",
                ))
            } else if p.tune.is_some() {
                Some((
                    "a fixed combination leaves nothing to tune",
                    "remove `combine` to tune the least-order filter's free combination, or `tune`",
                ))
            } else if (p.matching.is_some() || p.matching_block.is_some()) && !p.options.approximate
            {
                Some((
                    "exact model matching chooses the combination itself",
                    "add `approximate;` (the best match over the combination's filters), or remove `combine`",
                ))
            } else {
                None
            };
            if let Some((msg, hint)) = conflict {
                diags.push(bad(at, msg, hint));
            }
        }
        // The zero shift is a real part (continuous design) or a modulus
        // (`design discrete;`).
        if let (Some(at), Nonstandard::WienerHopfShift { zero_shift: d }) =
            (self.approximate_span, p.options.nonstandard)
        {
            let discrete = p.discretization == Discretization::Design;
            if discrete && !(0.0 < d && d < 1.0) {
                diags.push(bad(
                    at,
                    format!(
                        "the zero shift of a discrete design is a modulus between 0 and 1 (got {d})"
                    ),
                    "e.g. `zero_shift = 0.9`: zeros on the unit circle go to modulus 0.9",
                ));
            } else if !discrete && d >= 0.0 {
                diags.push(bad(
                    at,
                    format!("the zero shift of a continuous design is a stability degree, negative (got {d})"),
                    "e.g. `zero_shift = -0.1`: boundary zeros go to −0.1 ± jω, zeros at infinity to −1/0.1",
                ));
            }
        }
        if let (Some(at), None) = (self.discretize_at, p.sample_time) {
            diags.push(bad(
                at,
                "a discretization needs a sample time",
                "add `sample_time 1 [ms];` (or the filters' rate) to the specification",
            ));
        }
        diags
    }
}

/// The statement key of a signal list.
fn list_key(kind: FdiList) -> &'static str {
    match kind {
        FdiList::Measured => "measured",
        FdiList::Known => "known",
        FdiList::Disturbances => "disturbances",
        FdiList::Faults => "faults",
        FdiList::Noise => "noise",
    }
}

/// `signature identity | achievable | [0/1 rows]`.
fn signature_req(s: &SignatureSpec) -> Result<SignatureReq, Diagnostic> {
    Ok(match s {
        SignatureSpec::Identity => SignatureReq::Identity,
        SignatureSpec::Achievable => SignatureReq::Achievable,
        SignatureSpec::Matrix(e) => {
            let ExprKind::Matrix(rows) = &e.kind else {
                unreachable!("grammar: signature matrix")
            };
            let mut m = Vec::new();
            for row in rows {
                let mut r = Vec::new();
                for x in row {
                    let v = number(x, false)?;
                    if v != 0.0 && v != 1.0 {
                        return Err(bad(
                            x.span,
                            "signature entries are 0 or 1",
                            "1 marks a fault the residual must see, 0 one it must not",
                        ));
                    }
                    r.push(v == 1.0);
                }
                m.push(r);
            }
            let w = m.first().map_or(0, |r| r.len());
            if m.iter().any(|r| r.len() != w) {
                return Err(bad(
                    e.span,
                    "the rows of the signature have different lengths",
                    "one column per fault, in the order of `faults`",
                ));
            }
            SignatureReq::Matrix(m)
        }
    })
}

/// `detection weak;` (none) or `detection strong at ω, …;` (nonnegative, rad/s).
fn test_frequencies(
    freqs: Option<&[Expr]>,
    span: fdic_grammar::Span,
) -> Result<Vec<f64>, Diagnostic> {
    let out: Vec<f64> = match freqs {
        None => Vec::new(),
        Some(fs) => fs
            .iter()
            .map(|f| frequency(f, "a test frequency").map(|(v, _)| v))
            .collect::<Result<_, _>>()?,
    };
    if out.iter().any(|&w| w < 0.0) {
        return Err(bad(
            span,
            "test frequencies must be nonnegative",
            "frequencies are in rad/s (or give [Hz])",
        ));
    }
    Ok(out)
}

/// `poles p1, p2, …;`: each stable in either time domain (the
/// domain-specific checks come with the model), with where it was written.
fn filter_poles(ps: &[Expr]) -> Result<(Vec<C64>, Vec<ValueAt>), Diagnostic> {
    let mut poles = Vec::new();
    let mut spans = Vec::new();
    for e in ps {
        let (z, unit) = complex(e)?;
        if z.re >= 0.0 && z.abs() >= 1.0 {
            return Err(bad(
                e.span,
                format!("pole {} is not stable", fmt_pole(z)),
                "residual filter poles have negative real parts (inside the unit circle in discrete time)",
            ));
        }
        poles.push(z);
        spans.push(ValueAt { span: e.span, unit });
    }
    Ok((poles, spans))
}

/// `reduce balanced order K;` or `reduce balanced tol T;`.
fn reduce_req(order: Option<&Expr>, tol: Option<&Expr>) -> Result<ReduceReq, Diagnostic> {
    Ok(match (order, tol) {
        (Some(o), _) => {
            let v = number(o, false)?;
            if v < 0.0 || v.fract() != 0.0 {
                return Err(bad(
                    o.span,
                    "the order must be a nonnegative integer",
                    "e.g. `reduce balanced order 3;`",
                ));
            }
            ReduceReq::Order(v as usize)
        }
        (None, Some(t)) => {
            let v = number(t, false)?;
            if !(v > 0.0 && v < 1.0) {
                return Err(bad(
                    t.span,
                    "the reduction tolerance is a relative Hankel singular value, in (0, 1)",
                    "e.g. `reduce balanced tol 1e-6;`",
                ));
            }
            ReduceReq::Tolerance(v)
        }
        _ => unreachable!("grammar: reduce has order or tol"),
    })
}

/// `tolerance NAME = value, …;` into the options (`rank = svd | qr` takes a word).
fn apply_tolerances(
    options: &mut FdiOptions,
    settings: &[ToleranceSetting],
    span: fdic_grammar::Span,
) -> Result<(), Diagnostic> {
    for ToleranceSetting { name, value, word } in settings {
        let names = ["rtol", "atol", "atol_e", "fd_tol", "fd_gain_tol", "rank"];
        if !names.contains(&name.name.as_str()) {
            return Err(Diagnostic::error(
                Code::UnknownName,
                name.span,
                format!("unknown tolerance `{}`", name.name),
            )
            .suggest(
                &name.name,
                names.iter().copied(),
                Some(format!("tolerances: {}", names.join(", "))),
            ));
        }
        if name.name == "rank" {
            options.tol.rank = match word.as_ref().map(|w| w.name.as_str()) {
                Some("svd") => RankMethod::Svd,
                Some("qr") => RankMethod::ColumnPivotedQr,
                _ => {
                    return Err(bad(
                        span,
                        "rank decisions are `svd` or `qr`",
                        "e.g. `tolerance rank = qr;`",
                    ))
                }
            };
            continue;
        }
        let Some(v) = value else {
            return Err(bad(
                span,
                format!("`{}` takes a number", name.name),
                "e.g. `tolerance rtol = 1e-10;`",
            ));
        };
        let x = number(v, false)?;
        if !(x.is_finite() && x >= 0.0) {
            return Err(bad(
                v.span,
                "tolerances are finite and nonnegative",
                "e.g. `tolerance fd_tol = 1e-5;`",
            ));
        }
        match name.name.as_str() {
            "rtol" => options.tol.rtol = Some(x),
            "atol" => options.tol.atol_abcd = x,
            "atol_e" => options.tol.atol_e = x,
            "fd_tol" => options.fd_tol = x,
            _ => options.fd_gain_tol = x,
        }
    }
    Ok(())
}

/// `discretize zoh;` or `discretize tustin [prewarp W];`.
fn discretization(m: Option<&Option<Expr>>) -> Result<Discretization, Diagnostic> {
    Ok(match m {
        None => Discretization::Zoh,
        Some(None) => Discretization::Tustin { prewarp: None },
        Some(Some(w)) => {
            let (v, _) = frequency(w, "the prewarp frequency")?;
            if v <= 0.0 {
                return Err(bad(
                    w.span,
                    "the prewarp frequency must be positive",
                    "e.g. `discretize tustin prewarp 10 [Hz];`",
                ));
            }
            Discretization::Tustin { prewarp: Some(v) }
        }
    })
}

/// `design discrete;` (the only design mode).
fn design_mode(w: &Ident) -> Result<Discretization, Diagnostic> {
    if w.name != "discrete" {
        return Err(Diagnostic::error(
            Code::UnknownKeyword,
            w.span,
            format!("`design {}` is not a design mode", w.name),
        )
        .suggest(
            &w.name,
            ["discrete"],
            Some("`design discrete;` synthesizes on the sampled plant".into()),
        ));
    }
    Ok(Discretization::Design)
}

/// `threshold τ, …;`: positive.
fn thresholds(es: &[Expr]) -> Result<Vec<f64>, Diagnostic> {
    es.iter()
        .map(|e| {
            let v = number(e, false)?;
            if v.is_nan() || v <= 0.0 {
                return Err(bad(
                    e.span,
                    "a threshold is positive",
                    "e.g. `threshold 0.5;` or one per residual, `threshold 0.5, 1, 2;`",
                ));
            }
            Ok(v)
        })
        .collect()
}

/// `persistence N;`: a whole number of samples.
fn persistence(e: &Expr) -> Result<u32, Diagnostic> {
    let v = number(e, false)?;
    if !(v >= 1.0 && v.fract() == 0.0 && v <= f64::from(MAX_PERSISTENCE)) {
        return Err(bad(
            e.span,
            "the persistence is a whole number of samples, from 1 to 1000000",
            "e.g. `persistence 3;` (fire after 3 consecutive samples above threshold)",
        ));
    }
    Ok(v as u32)
}

/// `evaluation alpha = a, beta = b, gamma = g;` into the evaluation.
fn apply_evaluation(
    ev: &mut Evaluation,
    params: &[(Ident, Expr)],
    span: fdic_grammar::Span,
) -> Result<(), Diagnostic> {
    for (name, e) in params {
        let v = number(e, false)?;
        let slot = match name.name.as_str() {
            "alpha" => &mut ev.alpha,
            "beta" => &mut ev.beta,
            "gamma" => &mut ev.gamma,
            _ => {
                return Err(Diagnostic::error(
                    Code::UnknownName,
                    name.span,
                    format!("unknown evaluation parameter `{}`", name.name),
                )
                .suggest(
                    &name.name,
                    ["alpha", "beta", "gamma"],
                    Some("θ = alpha·|r| + beta·re, re ← gamma·re + |r|".into()),
                ))
            }
        };
        *slot = v;
    }
    if let Err((what, hint)) = ev.check() {
        return Err(bad(span, what, hint));
    }
    Ok(())
}

/// `tune over SET, frequencies = N, from = W1, to = W2, extra_order = K;`.
fn tune_req(
    set: &Ident,
    params: &[(Ident, Expr)],
    span: fdic_grammar::Span,
) -> Result<TuneReq, Diagnostic> {
    let mut t = TuneReq {
        set: set.clone(),
        frequencies: DEFAULT_TUNE_FREQUENCIES,
        from: None,
        to: None,
        extra_order: 0,
        span,
    };
    for (name, e) in params {
        match name.name.as_str() {
            "frequencies" => {
                let v = number(e, false)?;
                if !(v >= 2.0 && v.fract() == 0.0 && v <= 100_000.0) {
                    return Err(Diagnostic::error(
                        Code::BadModelSet,
                        e.span,
                        format!("the number of frequencies is a whole number from 2 to 100000 (got {v})"),
                    )
                    .hint("e.g. `tune over Envelope, frequencies = 100;`"));
                }
                t.frequencies = v as usize;
            }
            "extra_order" => {
                let v = number(e, false)?;
                if !(v >= 0.0 && v.fract() == 0.0 && v <= 20.0) {
                    return Err(Diagnostic::error(
                        Code::BadModelSet,
                        e.span,
                        format!("the extra order is a whole number from 0 to 20 (got {v})"),
                    )
                    .hint("e.g. `tune over Envelope, extra_order = 1;`: filters up to one order above the least"));
                }
                t.extra_order = v as usize;
            }
            "from" | "to" => {
                let (v, _) = frequency(e, "a frequency of the tuning grid")?;
                if v <= 0.0 {
                    return Err(Diagnostic::error(
                        Code::BadModelSet,
                        e.span,
                        "the tuning grid's frequencies are positive",
                    )
                    .hint("e.g. `from = 0.1 [rad/s], to = 1 [kHz]`"));
                }
                if name.name == "from" {
                    t.from = Some(v);
                } else {
                    t.to = Some(v);
                }
            }
            _ => {
                return Err(Diagnostic::error(
                    Code::BadModelSet,
                    name.span,
                    format!("unknown tuning option `{}`", name.name),
                )
                .suggest(
                    &name.name,
                    ["frequencies", "from", "to", "extra_order"],
                    Some(
                        "`tune over SET, frequencies = N, from = W1, to = W2, extra_order = K;`"
                            .into(),
                    ),
                ))
            }
        }
    }
    if let (Some(a), Some(b)) = (t.from, t.to) {
        if a >= b {
            return Err(Diagnostic::error(
                Code::BadModelSet,
                span,
                "the tuning grid's `from` is not below its `to`",
            )
            .hint("e.g. `from = 0.1 [rad/s], to = 1e3 [rad/s]`"));
        }
    }
    Ok(t)
}

/// `match [..];`: the constant reference `M_r`.
fn match_rows(e: &Expr) -> Result<Vec<Vec<f64>>, Diagnostic> {
    number_rows(
        e,
        "reference",
        |v| v.abs() <= 1e100 && (v == 0.0 || v.abs() >= 1e-100),
        "entries of M_r are 0 or between 1e-100 and 1e100 in size",
        "every residual must see some fault",
        "one column per fault, in the order of `faults`",
    )
}

/// `weight INPUT = value;`: positive, once per input, with its unit's dimension.
fn weight(
    name: &Ident,
    e: &Expr,
    given: &[(Ident, f64, Option<crate::units::Dim>)],
) -> Result<(Ident, f64, Option<crate::units::Dim>), Diagnostic> {
    if given.iter().any(|(n, _, _)| n.name == name.name) {
        return Err(Diagnostic::error(
            Code::Duplicate,
            name.span,
            format!("the weight of `{}` is given twice", name.name),
        ));
    }
    let v = number(e, false)?;
    if v <= 0.0 || v.is_nan() {
        return Err(Diagnostic::error(
            Code::BadModelSet,
            e.span,
            "a weight is the input's expected size, positive",
        )
        .hint("e.g. `weight U = 40 [V];`"));
    }
    let dim = match &e.kind {
        ExprKind::Number { unit: Some(u), .. } => Some(resolve(u)?.dim),
        _ => None,
    };
    Ok((name.clone(), v, dim))
}

/// A statement the specification does not know, with a did-you-mean.
fn unknown_statement(w: &Ident) -> Diagnostic {
    let words = fdic_grammar::parser::FDI_STATEMENT_KEYWORDS;
    if let Some(form) = statement_form(&w.name) {
        return Diagnostic::error(
            Code::Syntax,
            w.span,
            format!("this `{}` statement does not parse", w.name),
        )
        .label("the statement starting here")
        .hint(format!("its form: {form}"));
    }
    Diagnostic::error(
        Code::UnknownKeyword,
        w.span,
        format!("`{}` is not a statement of an FDI specification", w.name),
    )
    .suggest(
        &w.name,
        words.iter().copied(),
        Some(format!("statements: {}", words.join(", "))),
    )
}

/// The written form of an FDI statement, for a statement with a known
/// keyword that does not parse (`signature check;`): the keyword is right,
/// its form is not.
fn statement_form(keyword: &str) -> Option<&'static str> {
    Some(match keyword {
        "at" => "`at POINT;`",
        "measured" | "known" | "disturbances" | "faults" | "noise" => {
            "a list of signal names: `measured y1, y2;`, `known u1;`, `disturbances d1, d2;`, `faults f1, f2;`, `noise w1;`"
        }
        "signature" => {
            "`signature identity;`, `signature achievable;` or `signature [1, 0; 0, 1];` (one column per fault); `signature check achievable;` decides feasibility only"
        }
        "detection" => "`detection weak;` or `detection strong at 0, 1 [Hz];`",
        "poles" => "`poles -1, -2+3i, -2-3i;`",
        "stability_degree" => "`stability_degree -2;`",
        "stability_margin" => "`stability_margin -0.5;`",
        "reduce" => "`reduce balanced order 3;` or `reduce balanced tol 1e-6;`",
        "tolerance" => "`tolerance rtol = 1e-10, fd_tol = 1e-5;` (names: rtol, atol, atol_e, fd_tol, fd_gain_tol, rank)",
        "sample_time" => "`sample_time 1 [ms];`",
        "discretize" => "`discretize zoh;` or `discretize tustin prewarp 10 [Hz];`",
        "design" => "`design discrete;`",
        "threshold" => "`threshold 0.5;` or one per residual, `threshold 0.5, 1, 2;`",
        "persistence" => "`persistence 3;`",
        "latch" => "`latch;`",
        "hysteresis" => "`hysteresis 0.8;`",
        "evaluation" => "`evaluation alpha = 1, beta = 0, gamma = 0.9;`",
        "tune" => "`tune over SET, frequencies = 100, from = 0.1 [rad/s], to = 1 [kHz], extra_order = 1;`",
        "weight" => "`weight INPUT = 40 [V];`",
        "approximate" => "`approximate;` or `approximate optimal, nonstandard = regularize;`",
        "match" => "`match [1, 0; 0, 1];` or `match BLOCK;`",
        "combine" => "`combine [1, 0, -1];` (one row per residual)",
        _ => return None,
    })
}

/// The synthesis model for the problem from the linearized model: outputs
/// `measured` (default: all), inputs grouped as known, disturbances, faults,
/// noise (defaults: the model's roles). Inputs not selected are dropped
/// (assumed zero). Names are checked, with spans from the specification.
pub fn synthesis_model(
    p: &FdiProblem,
    lin: &DescriptorSystem,
) -> Result<DescriptorSystem, Vec<Diagnostic>> {
    let mut diags = Vec::new();
    let list = |k: FdiList| {
        p.lists
            .iter()
            .find(|(kk, _)| *kk == k)
            .map(|(_, v)| v.clone())
    };
    let pick =
        |names: &[Ident], pool: &[String], what: &str, diags: &mut Vec<Diagnostic>| -> Vec<usize> {
            let mut out = Vec::new();
            for n in names {
                match pool.iter().position(|x| *x == n.name) {
                    Some(i) if out.contains(&i) => diags.push(Diagnostic::error(
                        Code::Duplicate,
                        n.span,
                        format!("`{}` listed twice", n.name),
                    )),
                    Some(i) => out.push(i),
                    None => diags.push(
                        Diagnostic::error(
                            Code::UnknownName,
                            n.span,
                            format!("`{}` is not {what} of model `{}`", n.name, p.model),
                        )
                        .suggest(
                            &n.name,
                            pool.iter().map(String::as_str),
                            Some(format!("{what}s: {}", pool.join(", "))),
                        ),
                    ),
                }
            }
            out
        };
    let discrete =
        lin.ts.is_some() || p.discretization == Discretization::Design && p.sample_time.is_some();
    diags.extend(check_regions(p, discrete));
    let outs: Vec<usize> = match list(FdiList::Measured) {
        Some(v) => pick(&v, &lin.output_names, "an output", &mut diags),
        None => (0..lin.noutputs()).collect(),
    };
    let ranges = lin.groups.ranges();
    // The groups listed explicitly; a group not listed takes the model's
    // inputs of that role, without those the specification put elsewhere
    // (`disturbances U;` makes the model's control a disturbance).
    let kinds = [
        FdiList::Known,
        FdiList::Disturbances,
        FdiList::Faults,
        FdiList::Noise,
    ];
    let explicit: Vec<Option<Vec<usize>>> = kinds
        .iter()
        .map(|&k| list(k).map(|v| pick(&v, &lin.input_names, "an input", &mut diags)))
        .collect();
    let listed: Vec<usize> = explicit.iter().flatten().flatten().copied().collect();
    let group = |g: usize| -> Vec<usize> {
        explicit[g].clone().unwrap_or_else(|| {
            ranges[g]
                .1
                .clone()
                .filter(|i| !listed.contains(i))
                .collect()
        })
    };
    let (known, dist, faults, noise) = (group(0), group(1), group(2), group(3));
    // An input in two groups is an error.
    let all: Vec<usize> = known
        .iter()
        .chain(&dist)
        .chain(&faults)
        .chain(&noise)
        .copied()
        .collect();
    for (k, i) in all.iter().enumerate() {
        if all[..k].contains(i) {
            diags.push(Diagnostic::error(
                Code::Duplicate,
                p.span,
                format!(
                    "input `{}` is in two groups of specification `{}`",
                    lin.input_names[*i], p.name
                ),
            ));
        }
    }
    if faults.is_empty() {
        diags.push(
            Diagnostic::error(
                Code::Missing,
                p.span,
                format!("specification `{}` has no faults", p.name),
            )
            .hint("list them with `faults f1, f2;` or declare faults in the model"),
        );
    }
    // With a name unresolved, the counts are not what the user wrote: no
    // cascade of shape errors after the name error.
    let names_resolved = diags.is_empty();
    if let SignatureReq::Matrix(m) = &p.signature {
        if names_resolved && m.first().is_some_and(|r| r.len() != faults.len()) {
            let names: Vec<&str> = faults
                .iter()
                .map(|&i| lin.input_names[i].as_str())
                .collect();
            diags.push(
                Diagnostic::error(
                    Code::BadSpecification,
                    p.signature_span.unwrap_or(p.span),
                    format!(
                        "the signature has {} columns for {} faults",
                        m[0].len(),
                        faults.len()
                    ),
                )
                .label(format!("{} column(s)", m[0].len()))
                .hint(format!(
                    "one column per fault, in this order: {}",
                    names.join(", ")
                )),
            );
        }
    }
    if let (Some(at), true) = (p.combination_span, names_resolved) {
        diags.extend(combination_checks(p, at, &outs, &dist, lin, &faults));
    }
    if !diags.is_empty() {
        return Err(diags);
    }
    let groups = InputGroups {
        controls: known.len(),
        disturbances: dist.len(),
        faults: faults.len(),
        noise: noise.len(),
        aux: 0,
    };
    let sel = crate::fdi::select_inputs(lin, &all, groups);
    Ok(crate::fdi::select_outputs(&sel, &outs))
}

#[cfg(test)]
mod statement_form_tests {
    use super::*;

    /// Every FDI statement keyword has a written form, and every example
    /// of it (between backticks) parses as that statement, not as an
    /// unknown one.
    #[test]
    fn every_statement_form_parses() {
        for &k in fdic_grammar::parser::FDI_STATEMENT_KEYWORDS {
            let form = statement_form(k).unwrap_or_else(|| panic!("no form for `{k}`"));
            let examples: Vec<&str> = form.split('`').skip(1).step_by(2).collect();
            assert!(!examples.is_empty(), "{k}");
            for ex in examples {
                let src = format!("fdi S for M {{\n    {ex}\n}}\n");
                let file = fdic_grammar::parse(&src)
                    .unwrap_or_else(|d| panic!("`{ex}` does not parse: {}", d.message));
                let spec = file.spec("S").expect("the spec");
                assert!(
                    !spec
                        .items
                        .iter()
                        .any(|i| matches!(i.kind, FdiItemKind::Unknown(_))),
                    "`{ex}` parses as an unknown statement"
                );
            }
        }
    }

    #[test]
    fn a_malformed_known_statement_says_its_form() {
        let src = "model M {\n    state x;\n    der(x) = -x;\n}\nfdi S for M {\n    signature check;\n}\n";
        let file = fdic_grammar::parse(src).unwrap();
        let ds = lower_spec(&file, "S").unwrap_err();
        let d = ds.iter().find(|d| d.code == Code::Syntax).expect("E0001");
        assert!(
            d.message.contains("`signature` statement does not parse"),
            "{}",
            d.message
        );
        assert!(d
            .hint
            .as_deref()
            .unwrap_or("")
            .contains("signature check achievable;"));
    }
}
