//! Model sets: one model at several parameter values.
//!
//! `modelset NAME for MODEL { ... }` lists its members: the nominal model
//! first, then the named variants (`variant hot { k2 = 0.156 [Ohm]; }`),
//! then a grid over the `uncertain` ranges (`grid N;`: `N` points per range,
//! every combination), then seeded random draws within them (`samples N;`,
//! `seed S;`: uniform, SplitMix64, the same members on every machine).
//! Each member is the model lowered with its parameter values; the robust
//! tuning of a specification linearizes every member at the
//! specification's operating point.

use crate::model::FlatModel;
use crate::rng::Rng;
use crate::scenario::{
    constant_value, parameter_range, unknown_parameter, unknown_statement, Uncertain,
};
use fdic_grammar::ast::{File, ModelSetItemKind};
use fdic_grammar::{Code, Diagnostic, Span};
use serde::Serialize;

/// The largest number of members a model set may have.
pub const MAX_MEMBERS: usize = 10_000;

/// One member: a name and the parameter values that differ from the nominal (SI).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Member {
    pub name: String,
    pub parameters: Vec<(String, f64)>,
}

/// A model set resolved against its model.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ModelSetPlan {
    pub name: String,
    pub model: String,
    pub doc: Option<String>,
    pub ranges: Vec<Uncertain>,
    pub seed: u64,
    pub members: Vec<Member>,
    #[serde(skip)]
    pub span: Span,
}

fn bad(span: Span, msg: impl Into<String>, hint: &str) -> Diagnostic {
    Diagnostic::error(Code::BadModelSet, span, msg).hint(hint)
}

/// A positive whole count (`samples`, `grid`).
fn count(e: &fdic_grammar::ast::Expr, what: &str) -> Result<usize, Diagnostic> {
    let (v, d) = constant_value(e, what)?;
    if d.is_some_and(|d| !d.is_none()) || !(v >= 1.0 && v.fract() == 0.0 && v <= MAX_MEMBERS as f64)
    {
        return Err(bad(
            e.span,
            format!("{what} must be a whole number from 1 to {MAX_MEMBERS} (got {v})"),
            "e.g. `samples 20;` or `grid 3;`",
        ));
    }
    Ok(v as usize)
}

/// The model set `name` of `file`, resolved against `nominal` (its model, lowered).
pub fn lower_modelset(
    file: &File,
    name: &str,
    nominal: &FlatModel,
) -> Result<ModelSetPlan, Vec<Diagnostic>> {
    let Some(set) = file.modelset(name) else {
        let names: Vec<&str> = file
            .modelsets
            .iter()
            .map(|s| s.name.name.as_str())
            .collect();
        return Err(vec![Diagnostic::error(
            Code::UnknownName,
            Span::default(),
            format!("no model set named `{name}`"),
        )
        .suggest(
            name,
            names.iter().copied(),
            Some(format!("the file defines: {}", names.join(", "))),
        )]);
    };
    let mut diags = Vec::new();
    let mut plan = ModelSetPlan {
        name: set.name.name.clone(),
        model: set.model.name.clone(),
        doc: set.doc.clone(),
        ranges: Vec::new(),
        seed: 1,
        members: vec![Member {
            name: "nominal".into(),
            parameters: Vec::new(),
        }],
        span: set.name.span,
    };
    let mut samples: Option<(usize, Span)> = None;
    let mut grid: Option<(usize, Span)> = None;
    let mut variants: Vec<Member> = Vec::new();
    for item in &set.items {
        let r: Result<(), Diagnostic> = (|| {
            match &item.kind {
                ModelSetItemKind::Uncertain(p, e) => {
                    let u = parameter_range(nominal, p, e)?;
                    if plan.ranges.iter().any(|x| x.parameter == u.parameter) {
                        return Err(Diagnostic::error(
                            Code::Duplicate,
                            p.span,
                            format!("the range of `{}` is given twice", u.parameter),
                        ));
                    }
                    plan.ranges.push(u);
                }
                ModelSetItemKind::Samples(e) => {
                    samples = Some((count(e, "the sample count")?, item.span))
                }
                ModelSetItemKind::Grid(e) => grid = Some((count(e, "the grid size")?, item.span)),
                ModelSetItemKind::Seed(e) => plan.seed = seed(e)?,
                ModelSetItemKind::Variant {
                    name,
                    values,
                    unknown,
                    ..
                } => variants.push(variant(nominal, name, values, unknown, &variants)?),
                ModelSetItemKind::Unknown(w) => {
                    let words = fdic_grammar::parser::MODELSET_STATEMENT_KEYWORDS;
                    return Err(unknown_statement(
                        w,
                        "a statement of a model set",
                        "model set statements",
                        words,
                    ));
                }
            }
            Ok(())
        })();
        if let Err(d) = r {
            diags.push(d);
        }
    }
    if plan.ranges.is_empty() {
        for (_, span) in samples.iter().chain(grid.iter()) {
            diags.push(bad(
                *span,
                "samples and grids are drawn within `uncertain` ranges, and the set has none",
                "add e.g. `uncertain k2 = relative(0.8, 1.3);`",
            ));
        }
    }
    if !diags.is_empty() {
        return Err(diags);
    }
    plan.members.extend(variants);
    if let Some((n, span)) = grid {
        let members = grid_members(&plan.ranges, n, span)?;
        plan.members.extend(members);
    }
    if let Some((n, _)) = samples {
        let members = sampled_members(&plan.ranges, n, plan.seed);
        plan.members.extend(members);
    }
    if plan.members.len() > MAX_MEMBERS + 1 {
        return Err(vec![bad(
            plan.span,
            format!(
                "the set has {} models, more than {MAX_MEMBERS}",
                plan.members.len()
            ),
            "use fewer samples or a coarser grid",
        )]);
    }
    Ok(plan)
}

/// `variant NAME { p = v; … }`: a member with its parameter values (each a
/// parameter of the model), its name not yet in the set.
fn variant(
    nominal: &FlatModel,
    name: &fdic_grammar::ast::Ident,
    values: &[(fdic_grammar::ast::Path, fdic_grammar::ast::Expr)],
    unknown: &[fdic_grammar::ast::Ident],
    variants: &[Member],
) -> Result<Member, Diagnostic> {
    if let Some(w) = unknown.first() {
        return Err(bad(
            w.span,
            format!("`{}` is not a parameter value", w.name),
            "a variant sets parameters: `variant hot { k2 = 0.156 [Ohm]; }`",
        ));
    }
    if name.name == "nominal" || variants.iter().any(|v| v.name == name.name) {
        return Err(Diagnostic::error(
            Code::Duplicate,
            name.span,
            format!("a member named `{}` is already in the set", name.name),
        )
        .hint("`nominal` is the model as written; give every variant its own name"));
    }
    let mut params: Vec<(String, f64)> = Vec::new();
    for (p, e) in values {
        let n = p.dotted();
        if !nominal.parameters.iter().any(|(k, _)| *k == n) {
            return Err(unknown_parameter(nominal, p));
        }
        let v = crate::scenario::parameter_value(nominal, p, e, "the value")?;
        params.retain(|(k, _)| *k != n);
        params.push((n, v));
    }
    Ok(Member {
        name: name.name.clone(),
        parameters: params,
    })
}

/// `seed N;`: a non-negative integer (exact in a double).
fn seed(e: &fdic_grammar::ast::Expr) -> Result<u64, Diagnostic> {
    let (v, _) = constant_value(e, "the seed")?;
    if v < 0.0 || v != v.trunc() || v > 2f64.powi(53) {
        return Err(bad(
            e.span,
            "the seed must be a non-negative integer",
            "e.g. `seed 42;`",
        ));
    }
    Ok(v as u64)
}

/// `grid N;`: every combination of `N` evenly spaced points of each range
/// (the middle for `N = 1`), within [`MAX_MEMBERS`].
fn grid_members(
    ranges: &[Uncertain],
    n: usize,
    span: Span,
) -> Result<Vec<Member>, Vec<Diagnostic>> {
    let size = (n as f64).powi(ranges.len() as i32);
    if size > MAX_MEMBERS as f64 {
        return Err(vec![bad(
            span,
            format!(
                "a grid of {n} points over {} ranges has {size} models, more than {MAX_MEMBERS}",
                ranges.len()
            ),
            "use fewer points, or `samples N;` for random members",
        )]);
    }
    let point = |u: &Uncertain, i: usize| {
        if n == 1 {
            0.5 * (u.lo + u.hi)
        } else {
            u.lo + (u.hi - u.lo) * i as f64 / (n - 1) as f64
        }
    };
    let mut members = Vec::new();
    for k in 0..size as usize {
        let mut rest = k;
        let mut params = Vec::with_capacity(ranges.len());
        let mut label = Vec::with_capacity(ranges.len());
        for u in ranges {
            let i = rest % n;
            rest /= n;
            params.push((u.parameter.clone(), point(u, i)));
            label.push(i.to_string());
        }
        members.push(Member {
            name: format!("grid[{}]", label.join(",")),
            parameters: params,
        });
    }
    Ok(members)
}

/// `samples N;`: `N` members drawn uniformly within the ranges, seeded.
fn sampled_members(ranges: &[Uncertain], n: usize, seed: u64) -> Vec<Member> {
    let mut members = Vec::new();
    let mut rng = Rng::new(seed);
    for k in 0..n {
        let params = ranges
            .iter()
            .map(|u| (u.parameter.clone(), u.lo + (u.hi - u.lo) * rng.uniform()))
            .collect();
        members.push(Member {
            name: format!("sample {}", k + 1),
            parameters: params,
        });
    }
    members
}
