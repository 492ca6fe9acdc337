//! FDI specifications of the `.ema` language, lowered to what `compiler::fdi`
//! takes: the synthesis model's signal selection (measured outputs, known
//! inputs, disturbances, faults, noise), the requested signature, detection
//! (weak or strong at test frequencies), pole requirements, model reduction
//! and tolerance overrides. Names are checked against the linearized model,
//! with did-you-mean hints.

use crate::fdi::FdiOptions;
use crate::numerics::complex::C64;
use crate::numerics::{DescriptorSystem, InputGroups, RankMethod};
use crate::units::resolve;
use fdic_grammar::ast::{
    Expr, ExprKind, FdiItemKind, FdiList, FdiSpec, File, Ident, SignatureSpec,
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
    pub options: FdiOptions,
    pub reduce: Option<ReduceReq>,
}

fn bad(span: fdic_grammar::Span, msg: impl Into<String>, hint: &str) -> Diagnostic {
    Diagnostic::error(Code::BadSpecification, span, msg).hint(hint)
}

/// A constant number, with an optional unit (converted to SI; `Hz` to rad/s
/// where `rad_per_s` asks for it).
fn number(e: &Expr, rad_per_s: bool) -> Result<f64, Diagnostic> {
    match &e.kind {
        ExprKind::Number { value, unit } => {
            let mut v = *value;
            if let Some(u) = unit {
                let r = resolve(u)?;
                v *= r.scale;
                if rad_per_s && u.factors.len() == 1 && u.factors[0].0 == "Hz" {
                    v *= 2.0 * std::f64::consts::PI;
                }
            }
            Ok(v)
        }
        ExprKind::Neg(x) => Ok(-number(x, rad_per_s)?),
        _ => Err(bad(
            e.span,
            "expected a number",
            "write a constant such as `-10` or `2 [rad/s]`",
        )),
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
    let mut p = FdiProblem {
        name: spec.name.name.clone(),
        span: spec.name.span,
        model: spec.model.name.clone(),
        doc: spec.doc.clone(),
        at: None,
        lists: Vec::new(),
        signature: SignatureReq::Identity,
        options: FdiOptions::default(),
        reduce: None,
    };
    let mut seen: Vec<(&'static str, fdic_grammar::Span)> = Vec::new();
    let mut once = |key: &'static str, span: fdic_grammar::Span, diags: &mut Vec<Diagnostic>| {
        if let Some((_, first)) = seen.iter().find(|(k, _)| *k == key) {
            diags.push(
                Diagnostic::error(Code::Duplicate, span, format!("`{key}` given twice"))
                    .related(*first, "first given here"),
            );
        } else {
            seen.push((key, span));
        }
    };
    for item in &spec.items {
        let r: Result<(), Diagnostic> = (|| {
            match &item.kind {
                FdiItemKind::At(id) => {
                    once("at", item.span, &mut diags);
                    p.at = Some(id.name.clone());
                }
                FdiItemKind::List(kind, names) => {
                    let key = match kind {
                        FdiList::Measured => "measured",
                        FdiList::Known => "known",
                        FdiList::Disturbances => "disturbances",
                        FdiList::Faults => "faults",
                        FdiList::Noise => "noise",
                    };
                    once(key, item.span, &mut diags);
                    p.lists.push((*kind, names.clone()));
                }
                FdiItemKind::Signature(s) => {
                    once("signature", item.span, &mut diags);
                    p.signature = match s {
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
                                        return Err(bad(x.span, "signature entries are 0 or 1", "1 marks a fault the residual must see, 0 one it must not"));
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
                    };
                }
                FdiItemKind::Detection(freqs) => {
                    once("detection", item.span, &mut diags);
                    p.options.fd_freq = match freqs {
                        None => Vec::new(),
                        Some(fs) => fs
                            .iter()
                            .map(|f| number(f, true))
                            .collect::<Result<_, _>>()?,
                    };
                    if p.options.fd_freq.iter().any(|&w| w < 0.0) {
                        return Err(bad(
                            item.span,
                            "test frequencies must be nonnegative",
                            "frequencies are in rad/s (or give [Hz])",
                        ));
                    }
                }
                FdiItemKind::Poles(ps) => {
                    once("poles", item.span, &mut diags);
                    p.options.poles = Vec::new();
                    for e in ps {
                        let v = number(e, false)?;
                        if v >= 0.0 {
                            return Err(bad(
                                e.span,
                                format!("pole {v} is not stable"),
                                "residual filter poles must have negative real parts",
                            ));
                        }
                        p.options.poles.push(C64::real(v));
                    }
                }
                FdiItemKind::StabilityDegree(e) => {
                    once("stability_degree", item.span, &mut diags);
                    let v = number(e, false)?;
                    if v >= 0.0 {
                        return Err(bad(
                            e.span,
                            "the stability degree must be negative",
                            "poles are moved to real part `stability_degree` or less",
                        ));
                    }
                    p.options.sdeg = Some(v);
                    p.options.smarg = Some(v);
                }
                FdiItemKind::Reduce { order, tol } => {
                    once("reduce", item.span, &mut diags);
                    p.reduce = Some(match (order, tol) {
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
                        (None, Some(t)) => ReduceReq::Tolerance(number(t, false)?),
                        _ => unreachable!("grammar: reduce has order or tol"),
                    });
                }
                FdiItemKind::Tolerance { name, value, word } => {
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
                        p.options.tol.rank = match word.as_ref().map(|w| w.name.as_str()) {
                            Some("svd") => RankMethod::Svd,
                            Some("qr") => RankMethod::ColumnPivotedQr,
                            _ => {
                                return Err(bad(
                                    item.span,
                                    "rank decisions are `svd` or `qr`",
                                    "e.g. `tolerance rank = qr;`",
                                ))
                            }
                        };
                        return Ok(());
                    }
                    let Some(v) = value else {
                        return Err(bad(
                            item.span,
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
                        "rtol" => p.options.tol.rtol = Some(x),
                        "atol" => p.options.tol.atol_abcd = x,
                        "atol_e" => p.options.tol.atol_e = x,
                        "fd_tol" => p.options.fd_tol = x,
                        _ => p.options.fd_gain_tol = x,
                    }
                }
                FdiItemKind::Unknown(w) => {
                    let words = [
                        "at",
                        "measured",
                        "known",
                        "disturbances",
                        "faults",
                        "noise",
                        "signature",
                        "detection",
                        "poles",
                        "stability_degree",
                        "reduce",
                        "tolerance",
                    ];
                    return Err(Diagnostic::error(
                        Code::UnknownKeyword,
                        w.span,
                        format!("`{}` is not a statement of an FDI specification", w.name),
                    )
                    .suggest(
                        &w.name,
                        words.iter().copied(),
                        Some(format!("statements: {}", words.join(", "))),
                    ));
                }
            }
            Ok(())
        })();
        if let Err(d) = r {
            diags.push(d);
        }
    }
    if diags.iter().any(|d| d.is_error()) {
        return Err(diags);
    }
    Ok(p)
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
    let outs: Vec<usize> = match list(FdiList::Measured) {
        Some(v) => pick(&v, &lin.output_names, "an output", &mut diags),
        None => (0..lin.noutputs()).collect(),
    };
    let ranges = lin.groups.ranges();
    let default = |g: usize| -> Vec<usize> { ranges[g].1.clone().collect() };
    let known = list(FdiList::Known).map_or_else(
        || default(0),
        |v| pick(&v, &lin.input_names, "an input", &mut diags),
    );
    let dist = list(FdiList::Disturbances).map_or_else(
        || default(1),
        |v| pick(&v, &lin.input_names, "an input", &mut diags),
    );
    let faults = list(FdiList::Faults).map_or_else(
        || default(2),
        |v| pick(&v, &lin.input_names, "an input", &mut diags),
    );
    let noise = list(FdiList::Noise).map_or_else(
        || default(3),
        |v| pick(&v, &lin.input_names, "an input", &mut diags),
    );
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
    if let SignatureReq::Matrix(m) = &p.signature {
        if m.first().is_some_and(|r| r.len() != faults.len()) {
            diags.push(Diagnostic::error(
                Code::BadSpecification,
                p.span,
                format!(
                    "the signature has {} columns for {} faults",
                    m[0].len(),
                    faults.len()
                ),
            ));
        }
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
