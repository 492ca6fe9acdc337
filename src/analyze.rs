//! `fdic analyze` and `fdic synthesize`: an FDI specification of a `.ema`
//! file, from the linearized model to the verified filter bank, as a report
//! (text, markdown, JSON) and as files (JSON bank and an Octave/MATLAB script
//! that rebuilds every filter as `ss`).

use crate::{read, report, Format, MODEL_ERROR, OK, USAGE};
use fdic_compiler::fdi::genspec::{fdichkspec, fdigenspec};
use fdic_compiler::fdi::oracle;
use fdic_compiler::fdi::synthesis::efdisyn;
use fdic_compiler::fdi::verify::{verify, verify_reduced, Check};
use fdic_compiler::fdi::{fmt_signature, FdiOptions};
use fdic_compiler::fdispec::{lower_spec, synthesis_model, ReduceReq, SignatureReq};
use fdic_compiler::numerics::complex::C64;
use fdic_compiler::numerics::ops::dc_gain_entries;
use fdic_compiler::numerics::reduction::{balanced_truncation, OrderChoice};
use fdic_compiler::numerics::DescriptorSystem;
use serde::Serialize;
use std::io::Write;

/// One requested row: feasibility and the least order (Varga's `rdims`,
/// `orders`, `leastorders`), from the analysis alone.
#[derive(Serialize)]
pub struct RowFeasibility {
    pub signature: String,
    pub feasible: bool,
    /// Dimension of the left nullspace of `[G_u G_d G_f0; I 0 0]`: how many
    /// independent residuals decouple what the row must not see.
    pub nullspace_dim: usize,
    /// The left minimal indices (degrees of a minimal polynomial basis).
    pub degrees: Vec<usize>,
    /// Their sum: the order of a filter built from the whole basis.
    pub basis_order: Option<usize>,
    pub least_order: Option<usize>,
    /// The search's dimensions grew inconsistently (`dim V_k − dim V_{k−1}`
    /// decreasing or above the nullspace dimension): a rank decision near
    /// its threshold, the indices and least order are doubtful.
    #[serde(skip_serializing_if = "std::ops::Not::not")]
    pub doubtful: bool,
    /// The independent oracle's verdict (`fdic analyze --certify`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub certificate: Option<Certificate>,
}

/// The least order of a row by the independent oracle (monomial
/// coefficients of polynomial annihilators, degree by degree, decided at
/// sampled points; no realization, no nullspace basis), and whether it
/// agrees with the analysis.
#[derive(Serialize)]
pub struct Certificate {
    pub least_order: Option<usize>,
    pub nullspace_dim: usize,
    pub degrees: Vec<usize>,
    /// The oracle could decide: its rank decisions a factor 1e3 or more
    /// from their threshold, its detection decisions a factor 10 from
    /// `FDtol` (a disagreement is an error only then).
    pub conclusive: bool,
    /// The smallest ratio between a rank threshold and the nearest singular value.
    #[serde(serialize_with = "fdic_compiler::numerics::inspect::serialize_number")]
    pub rank_margin: f64,
    /// How far its detection decisions were from `FDtol` (a ratio).
    #[serde(serialize_with = "fdic_compiler::numerics::inspect::serialize_number")]
    pub detect_margin: f64,
    pub agrees: bool,
}

/// One filter of the bank, or why there is none.
#[derive(Serialize)]
pub struct FilterReport {
    pub row: usize,
    pub signature: String,
    /// "verified", "rejected" (failed verification) or "failed" (no solution).
    pub status: &'static str,
    pub error: Option<String>,
    pub order: Option<usize>,
    pub least_order: Option<usize>,
    pub poles: Vec<C64>,
    /// DC gain from each fault to the residual, per entry (`"inf"`,
    /// `"-inf"` in JSON where it diverges).
    #[serde(serialize_with = "fdic_compiler::numerics::inspect::serialize_gains")]
    pub dc_gains: Option<Vec<f64>>,
    pub normalization: Option<String>,
    pub checks: Vec<Check>,
    #[serde(serialize_with = "fdic_compiler::numerics::inspect::serialize_opt_number")]
    pub sensitivity_condition: Option<f64>,
    #[serde(serialize_with = "fdic_compiler::numerics::inspect::serialize_opt_number")]
    pub fault_to_noise_gap: Option<f64>,
    /// What a designer should know although the filter verified: a fault
    /// of the row with (near) zero DC gain (the residual is blind to a
    /// bias of it), a filter pole far slower than the plant.
    pub warnings: Vec<String>,
    #[serde(skip)]
    pub q: Option<DescriptorSystem>,
}

#[derive(Serialize)]
pub struct Reduction {
    pub from_order: usize,
    pub to_order: usize,
    #[serde(serialize_with = "fdic_compiler::numerics::inspect::serialize_number")]
    pub error_bound: f64,
    /// Hankel singular values of the stable part.
    pub hankel_singular_values: Vec<f64>,
    /// Unstable and marginal poles are kept whole (not truncated).
    pub unstable_kept: usize,
}

#[derive(Serialize)]
pub struct AnalysisReport {
    pub schema: &'static str,
    pub spec: String,
    pub doc: Option<String>,
    pub model: String,
    pub operating_point: String,
    /// The inputs and outputs at the operating point (a trim's solved
    /// inputs among them), in their declared units.
    pub point_inputs: Vec<PointValue>,
    pub point_outputs: Vec<PointValue>,
    pub tolerances: String,
    pub options: FdiOptions,
    /// The synthesis model's descriptor order (dynamic states plus
    /// algebraic variables), and `rank E`, its dynamic states.
    pub states: usize,
    pub dynamic_states: usize,
    pub measured: Vec<String>,
    pub known: Vec<String>,
    pub disturbances: Vec<String>,
    pub faults: Vec<String>,
    pub noise: Vec<String>,
    pub reduction: Option<Reduction>,
    pub detection: String,
    pub achievable: Vec<String>,
    /// Why the achievable signatures are not listed (too many, or the analysis failed).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub achievable_note: Option<String>,
    /// `signature check`: the rows were analysed, no filter synthesized.
    pub check: bool,
    pub requested: Vec<RowFeasibility>,
    pub bank: Vec<FilterReport>,
}

/// A signal's value at the operating point, in its declared unit.
#[derive(Serialize)]
pub struct PointValue {
    pub name: String,
    #[serde(serialize_with = "fdic_compiler::numerics::inspect::serialize_number")]
    pub value: f64,
    pub unit: Option<String>,
}

impl PointValue {
    fn of(s: &fdic_compiler::model::Signal, si: f64) -> PointValue {
        PointValue {
            name: s.name.clone(),
            value: si / s.scale,
            unit: s.unit.clone(),
        }
    }
    fn text(&self) -> String {
        let v = format!("{:.6}", self.value);
        let v = v.trim_end_matches('0').trim_end_matches('.');
        let v = if v == "-0" { "0" } else { v };
        match &self.unit {
            Some(u) => format!("{} = {v} [{u}]", self.name),
            None => format!("{} = {v}", self.name),
        }
    }
}

/// What `fdic analyze` computes beyond the specification's own request.
#[derive(Clone, Copy, Debug, Default)]
pub struct AnalyzeOptions {
    /// Check every requested row with the independent oracle.
    pub certify: bool,
    /// List the achievable signatures even when the signature is not
    /// `achievable` (they cost a search over subsets of the faults).
    pub achievable: bool,
}

/// A DC gain below this fraction of the row's largest is a blind spot.
pub const BLIND_DC_RATIO: f64 = 1e-6;
/// A filter pole slower than this fraction of the plant's slowest nonzero
/// pole is flagged.
pub const SLOW_POLE_RATIO: f64 = 1e-2;

/// The warnings of [`FilterReport::warnings`].
fn filter_warnings(
    sys: &DescriptorSystem,
    row: &[bool],
    gains: &[f64],
    poles: &[C64],
    plant_poles: &[C64],
) -> Vec<String> {
    let mut out = Vec::new();
    let faults = &sys.input_names[sys.groups.ranges()[2].1.clone()];
    let seen: Vec<usize> = (0..row.len()).filter(|&j| row[j]).collect();
    let top = seen
        .iter()
        .map(|&j| gains[j].abs())
        .filter(|g| g.is_finite())
        .fold(0.0, f64::max);
    for &j in &seen {
        let g = gains[j].abs();
        if g.is_finite() && (top == 0.0 || g <= BLIND_DC_RATIO * top) {
            out.push(format!(
                "DC gain {:.1e} to `{}`: the residual is blind to a constant bias of this fault (it sees only its changes)",
                gains[j], faults[j]
            ));
        }
    }
    let discrete = sys.ts.is_some();
    let speed = |z: &C64| {
        if discrete {
            (1.0 - z.abs()).abs()
        } else {
            z.abs()
        }
    };
    let slowest = plant_poles
        .iter()
        .map(speed)
        .filter(|&x| x > 1e-9)
        .fold(f64::INFINITY, f64::min);
    if slowest.is_finite() {
        for p in poles {
            if speed(p) < SLOW_POLE_RATIO * slowest {
                out.push(format!(
                    "filter pole {} is over 100 times slower than the plant's slowest pole ({:.3e}): the residual responds late",
                    fmt_pole_short(*p),
                    slowest
                ));
            }
        }
    }
    out
}

/// A number for people: integers as integers, moderate values with four
/// significant digits, the rest in scientific notation; `inf`, `-inf`.
fn fmt_num(x: f64) -> String {
    if !x.is_finite() {
        return if x.is_nan() {
            "nan".into()
        } else if x > 0.0 {
            "inf".into()
        } else {
            "-inf".into()
        };
    }
    let a = x.abs();
    if x == x.round() && a < 1e6 {
        format!("{x:.0}")
    } else if (1e-3..1e4).contains(&a) {
        let digits = (3 - a.log10().floor() as i32).max(0) as usize;
        let t = format!("{x:.digits$}");
        let t = if t.contains('.') {
            t.trim_end_matches('0').trim_end_matches('.').to_string()
        } else {
            t
        };
        t
    } else {
        format!("{x:.1e}")
    }
}

fn fmt_pole_short(z: C64) -> String {
    if z.im == 0.0 {
        format!("{:.4e}", z.re)
    } else {
        format!("{:.4e}{:+.4e}i", z.re, z.im)
    }
}

fn group_names(s: &DescriptorSystem, g: usize) -> Vec<String> {
    s.input_names[s.groups.ranges()[g].1.clone()].to_vec()
}

/// Run one specification end to end. `Err` carries the exit code (diagnostics written).
fn run_spec(
    path: &str,
    src: &str,
    file: &fdic_grammar::ast::File,
    name: &str,
    run: AnalyzeOptions,
    err: &mut dyn Write,
) -> Result<AnalysisReport, i32> {
    let certify = run.certify;
    let p = lower_spec(file, name).map_err(|ds| {
        report(path, src, &ds, err);
        MODEL_ERROR
    })?;
    let mut m = fdic_compiler::lower(file, &p.model).map_err(|ds| {
        report(path, src, &ds, err);
        MODEL_ERROR
    })?;
    let lin = fdic_compiler::linearize(&mut m, p.at.as_deref()).map_err(|d| {
        report(path, src, &[d], err);
        MODEL_ERROR
    })?;
    let mut sys = synthesis_model(&p, &lin.system).map_err(|ds| {
        report(path, src, &ds, err);
        MODEL_ERROR
    })?;
    let opts = p.options.clone();
    let mut reduction = None;
    let mut full_model: Option<(DescriptorSystem, f64)> = None;
    if let Some(r) = p.reduce {
        let choice = match r {
            ReduceReq::Order(k) => OrderChoice::Order(k),
            ReduceReq::Tolerance(t) => OrderChoice::Tolerance(t),
        };
        match balanced_truncation(&sys, choice, &opts.tol) {
            Ok(red) => {
                reduction = Some(Reduction {
                    from_order: red.from_order,
                    to_order: red.sys.order(),
                    error_bound: red.error_bound,
                    hankel_singular_values: red.hsv.clone(),
                    unstable_kept: red.unstable_order,
                });
                let (names, groups) = (sys.input_names.clone(), sys.groups);
                full_model = Some((sys.clone(), red.error_bound));
                sys = red.sys;
                sys.input_names = names;
                sys.groups = groups;
            }
            Err(e) => {
                let _ = writeln!(
                    err,
                    "error: specification `{name}`: model reduction failed: {e}"
                );
                return Err(MODEL_ERROR);
            }
        }
    }
    let mf = sys.groups.faults;
    // The achievable signatures: computed when the signature is
    // `achievable` or when asked (`--achievable`); a fixed signature is
    // checked row by row, without the search over subsets of the faults.
    let wanted = p.signature == SignatureReq::Achievable || run.achievable;
    let (achievable, achievable_note) = if !wanted {
        (
            Vec::new(),
            Some("computed only when asked (`signature achievable;`, or `fdic analyze --achievable`)".into()),
        )
    } else {
        match fdigenspec(&sys, &opts) {
            Ok(a) => (a, None),
            Err(e) if p.signature != SignatureReq::Achievable => (Vec::new(), Some(e.to_string())),
            Err(e) => {
                let _ = writeln!(err, "error: specification `{name}`: analysis failed: {e}");
                return Err(MODEL_ERROR);
            }
        }
    };
    let rows: Vec<Vec<bool>> = match &p.signature {
        SignatureReq::Identity => (0..mf).map(|i| (0..mf).map(|j| i == j).collect()).collect(),
        SignatureReq::Achievable => achievable.clone(),
        SignatureReq::Matrix(m) => m.clone(),
    };
    let chk = fdichkspec(&sys, &rows, &opts).map_err(|e| {
        let _ = writeln!(
            err,
            "error: specification `{name}`: feasibility check failed: {e}"
        );
        MODEL_ERROR
    })?;
    let requested: Vec<RowFeasibility> = rows
        .iter()
        .zip(&chk)
        .map(|(r, a)| RowFeasibility {
            signature: fmt_signature(r),
            feasible: a.least_order.is_some(),
            nullspace_dim: a.q,
            degrees: a.degrees.clone(),
            basis_order: a.basis_order(),
            least_order: a.least_order,
            doubtful: !a.consistent,
            certificate: certify.then(|| {
                let kmax = a.least_order.unwrap_or(0).max(sys.order()) + 1;
                let o = oracle::least_order(&sys, r, &opts, kmax);
                let decided = o.decided();
                Certificate {
                    agrees: o.least_order == a.least_order
                        && (o.least_order.is_none() || o.q == a.q),
                    detect_margin: o.detect_margin,
                    least_order: o.least_order,
                    nullspace_dim: o.q,
                    degrees: o.degrees,
                    conclusive: decided,
                    rank_margin: o.margin,
                }
            }),
        })
        .collect();
    let plant_poles =
        fdic_compiler::numerics::pencil::system_poles(&sys, &opts.tol).finite_eigenvalues;
    // `signature check`: the rows' analysis only, no filter.
    let synthesized = if p.check {
        Vec::new()
    } else {
        efdisyn(&sys, &rows, &opts)
    };
    let bank = synthesized
        .into_iter()
        .enumerate()
        .map(|(i, f)| match f {
            Err(e) => FilterReport {
                row: i + 1,
                signature: fmt_signature(&rows[i]),
                status: "failed",
                error: Some(e.to_string()),
                order: None,
                least_order: None,
                poles: Vec::new(),
                dc_gains: None,
                normalization: None,
                checks: Vec::new(),
                sensitivity_condition: None,
                fault_to_noise_gap: None,
                warnings: Vec::new(),
                q: None,
            },
            Ok(f) => {
                // The order limit comes from the analysis (fdichkspec), not
                // from the synthesis run.
                let limit = chk[i].least_order.unwrap_or(0);
                let v = match &full_model {
                    Some((full, bound)) => {
                        verify_reduced(full, &sys, *bound, &f.q, &rows[i], limit, &opts)
                    }
                    None => verify(&sys, &f.q, &rows[i], limit, &opts),
                };
                // The filter's R: every fault of the model, then the noise.
                let rf = fdic_compiler::fdi::select_inputs(
                    &f.r,
                    &(0..mf).collect::<Vec<_>>(),
                    Default::default(),
                );
                let g = dc_gain_entries(&rf, &opts.tol);
                let gains: Vec<f64> = (0..mf).map(|j| g[(0, j)]).collect();
                let warnings = filter_warnings(&sys, &rows[i], &gains, &f.poles, &plant_poles);
                let dc = Some(gains);
                let ok = v.passed();
                FilterReport {
                    row: i + 1,
                    signature: fmt_signature(&rows[i]),
                    status: if ok { "verified" } else { "rejected" },
                    error: (!ok).then(|| v.failures().join("; ")),
                    order: Some(f.order),
                    least_order: Some(f.least_order),
                    poles: f.poles.clone(),
                    dc_gains: dc,
                    normalization: Some(format!("{} (factor {:.6e})", f.normalization, f.scale)),
                    checks: v.checks.clone(),
                    sensitivity_condition: Some(v.sensitivity_condition),
                    fault_to_noise_gap: v.fault_to_noise_gap,
                    warnings,
                    q: ok.then(|| f.q.clone()),
                }
            }
        })
        .collect();
    Ok(AnalysisReport {
        schema: "fdic.analysis/1",
        spec: p.name.clone(),
        doc: p.doc.clone(),
        model: p.model.clone(),
        operating_point: lin.operating_point.name.clone(),
        point_inputs: m
            .inputs
            .iter()
            .zip(&lin.operating_point.point.u)
            .map(|(i, &v)| PointValue::of(&i.signal, v))
            .collect(),
        point_outputs: m
            .outputs
            .iter()
            .zip(&lin.operating_point.y)
            .map(|(o, &v)| PointValue::of(&o.signal, v))
            .collect(),
        tolerances: opts.tol.to_string(),
        options: opts.clone(),
        states: sys.order(),
        dynamic_states: {
            let tol = fdic_compiler::numerics::Tolerances::default();
            let en = sys
                .e
                .as_ref()
                .map_or(1.0, |e| fdic_compiler::numerics::linalg::norm1(e.as_ref()));
            sys.rank_e(tol.threshold_e(en, sys.order()))
        },
        measured: sys.output_names.clone(),
        known: group_names(&sys, 0),
        disturbances: group_names(&sys, 1),
        faults: group_names(&sys, 2),
        noise: group_names(&sys, 3),
        reduction,
        detection: if opts.fd_freq.is_empty() {
            "weak".into()
        } else {
            format!("strong at {:?} rad/s", opts.fd_freq)
        },
        achievable: achievable.iter().map(|r| fmt_signature(r)).collect(),
        achievable_note,
        check: p.check,
        requested,
        bank,
    })
}

fn load(path: &str, err: &mut dyn Write) -> Result<(String, fdic_grammar::ast::File), i32> {
    let src = read(path, err).ok_or(USAGE)?;
    let file = fdic_grammar::parse(&src).map_err(|d| {
        report(path, &src, &[d], err);
        MODEL_ERROR
    })?;
    Ok((src, file))
}

fn spec_names(
    file: &fdic_grammar::ast::File,
    spec: Option<&str>,
    path: &str,
    err: &mut dyn Write,
) -> Result<Vec<String>, i32> {
    let names: Vec<String> = file.specs.iter().map(|s| s.name.name.clone()).collect();
    match spec {
        Some(s) if names.iter().any(|n| n == s) => Ok(vec![s.to_string()]),
        Some(s) => {
            let _ = writeln!(err, "error: no FDI specification named `{s}` in `{path}`");
            match fdic_grammar::did_you_mean(s, names.iter().map(String::as_str)) {
                Some(c) => {
                    let _ = writeln!(err, "  help: did you mean `{c}`?");
                }
                None => {
                    let _ = writeln!(
                        err,
                        "  help: the file defines: {}",
                        if names.is_empty() {
                            "no `fdi` blocks".to_string()
                        } else {
                            names.join(", ")
                        }
                    );
                }
            }
            Err(USAGE)
        }
        None if names.is_empty() => {
            let _ = writeln!(err, "error: `{path}` has no FDI specification\n  help: add a block `fdi NAME for MODEL {{ ... }}`");
            Err(USAGE)
        }
        None => Ok(names),
    }
}

fn fmt_c(z: &C64) -> String {
    if z.im == 0.0 {
        format!("{:.6}", z.re)
    } else {
        format!("{:.6}{:+.6}i", z.re, z.im)
    }
}

fn render_text(r: &AnalysisReport, md: bool) -> String {
    let mut s = String::new();
    let h = |s: &mut String, t: &str| {
        if md {
            s.push_str(&format!("\n### {t}\n\n"));
        } else {
            s.push_str(&format!("{t}:\n"));
        }
    };
    if md {
        s.push_str(&format!(
            "## FDI specification `{}` for `{}` at `{}`\n\n",
            r.spec, r.model, r.operating_point
        ));
    } else {
        s.push_str(&format!(
            "fdi {} for {} at `{}`\n",
            r.spec, r.model, r.operating_point
        ));
    }
    if let Some(d) = &r.doc {
        s.push_str(&format!("{d}\n"));
    }
    // The counts of `fdic check`: dynamic states and algebraic variables.
    let states = if r.dynamic_states == r.states {
        format!("{} states", r.states)
    } else {
        format!(
            "{} states and {} algebraic variables",
            r.dynamic_states,
            r.states - r.dynamic_states
        )
    };
    s.push_str(&format!(
        "model: {states}; measured {}; known {}; disturbances {}; faults {}; noise {}\n",
        r.measured.join(", "),
        list(&r.known),
        list(&r.disturbances),
        r.faults.join(", "),
        list(&r.noise)
    ));
    let values = |v: &[PointValue]| {
        const SHOWN: usize = 12;
        let mut t: Vec<String> = v.iter().take(SHOWN).map(PointValue::text).collect();
        if v.len() > SHOWN {
            t.push(format!("and {} more", v.len() - SHOWN));
        }
        if t.is_empty() {
            "-".to_string()
        } else {
            t.join(", ")
        }
    };
    s.push_str(&format!(
        "operating point `{}`: inputs {}; outputs {}\n",
        r.operating_point,
        values(&r.point_inputs),
        values(&r.point_outputs)
    ));
    if let Some(red) = &r.reduction {
        s.push_str(&format!(
            "model reduction: balanced truncation {} -> {} states ({} unstable or marginal kept), error bound {:.3e}\n",
            red.from_order, red.to_order, red.unstable_kept, red.error_bound
        ));
    }
    s.push_str(&format!(
        "tolerances: {}; fd_tol = {:e}, fd_gain_tol = {:e}\n",
        r.tolerances, r.options.fd_tol, r.options.fd_gain_tol
    ));
    s.push_str(&format!("detection: {}\n", r.detection));
    h(
        &mut s,
        &format!(
            "achievable signatures ({}) over [{}]",
            if r.achievable_note.is_some() {
                "not listed".to_string()
            } else {
                r.achievable.len().to_string()
            },
            r.faults.join(" ")
        ),
    );
    s.push_str(&format!(
        "{}{}\n",
        if md { "" } else { "  " },
        if let Some(note) = &r.achievable_note {
            format!("not listed: {note}")
        } else if r.achievable.is_empty() {
            "none".into()
        } else {
            r.achievable.join(" ")
        }
    ));
    h(&mut s, "requested signature");
    if md {
        s.push_str(
            "| row | signature | feasible | nullspace dim | minimal indices | basis order | least order |\n|---|---|---|---|---|---|---|\n",
        );
    }
    for (i, row) in r.requested.iter().enumerate() {
        let lo = row.least_order.map_or("-".into(), |o| o.to_string());
        if md {
            s.push_str(&format!(
                "| {} | {} | {} | {} | {} | {} | {} |\n",
                i + 1,
                row.signature,
                if row.feasible { "yes" } else { "no" },
                row.nullspace_dim,
                indices(&row.degrees),
                row.basis_order.map_or("-".into(), |o| o.to_string()),
                lo
            ));
        } else {
            s.push_str(&format!(
                "  row {}: {} feasible: {}, nullspace dimension {}, minimal indices {}, basis order {}, least order {}\n",
                i + 1,
                row.signature,
                if row.feasible { "yes" } else { "no" },
                row.nullspace_dim,
                indices(&row.degrees),
                row.basis_order.map_or("-".into(), |o| o.to_string()),
                lo
            ));
        }
        if row.doubtful {
            s.push_str(if md {
                "\n  rank decisions doubtful: the degree-k annihilator spaces grew inconsistently (try `fdic analyze --certify`)\n"
            } else {
                "    rank decisions doubtful: the degree-k annihilator spaces grew inconsistently (try `fdic analyze --certify`)\n"
            });
        }
        if let Some(c) = &row.certificate {
            s.push_str(&format!(
                "{}certified by the oracle: least order {}, nullspace dimension {}{}: {}\n",
                if md { "\n  " } else { "    " },
                c.least_order
                    .map_or("- (infeasible)".into(), |o| o.to_string()),
                c.nullspace_dim,
                if c.conclusive {
                    format!(", rank margin {:.1e}", c.rank_margin)
                } else {
                    format!(
                        " (inconclusive: rank margin {:.1e}, detection margin {:.1e})",
                        c.rank_margin, c.detect_margin
                    )
                },
                match (c.agrees, c.conclusive) {
                    (true, _) => "agrees",
                    (false, true) => "DISAGREES",
                    (false, false) => "differs, undecided",
                }
            ));
        }
    }
    h(&mut s, "filter bank");
    if r.check {
        s.push_str(if md {
            "not synthesized (`signature check`)\n"
        } else {
            "  not synthesized (`signature check`)\n"
        });
    }
    if md {
        s.push_str("| row | signature | status | order | poles | DC gains (per fault) | sensitivity condition | detail |\n|---|---|---|---|---|---|---|---|\n");
    }
    for f in &r.bank {
        let poles = if f.poles.is_empty() {
            "none".to_string()
        } else {
            f.poles.iter().map(fmt_c).collect::<Vec<_>>().join(", ")
        };
        let dc = f.dc_gains.as_ref().map_or("undefined".into(), |g| {
            g.iter().map(|&x| fmt_num(x)).collect::<Vec<_>>().join(", ")
        });
        let order = f.order.map_or("-".into(), |o| {
            format!("{o} (least {})", f.least_order.unwrap_or(o))
        });
        let sc = f
            .sensitivity_condition
            .filter(|x| x.is_finite())
            .map_or("-".into(), |x| format!("{x:.4}"));
        let detail = f.error.clone().unwrap_or_else(|| {
            f.checks
                .iter()
                .map(|c| {
                    format!(
                        "{} {} ({} {})",
                        c.name,
                        fmt_num(c.value),
                        if c.passed {
                            "ok, limit"
                        } else {
                            "FAILED, limit"
                        },
                        fmt_num(c.limit)
                    )
                })
                .collect::<Vec<_>>()
                .join(", ")
        });
        if md {
            s.push_str(&format!(
                "| {} | {} | {} | {} | {} | {} | {} | {} |\n",
                f.row, f.signature, f.status, order, poles, dc, sc, detail
            ));
        } else {
            s.push_str(&format!("  row {} {}: {}, order {}, poles {}\n    DC gains {}; sensitivity condition {}\n    {}\n", f.row, f.signature, f.status, order, poles, dc, sc, detail));
        }
        for w in &f.warnings {
            s.push_str(&format!(
                "{}warning (row {}): {w}\n",
                if md { "\n" } else { "    " },
                f.row
            ));
        }
    }
    s
}

fn indices(d: &[usize]) -> String {
    if d.is_empty() {
        "-".into()
    } else {
        d.iter()
            .map(|x| x.to_string())
            .collect::<Vec<_>>()
            .join(",")
    }
}

fn list(v: &[String]) -> String {
    if v.is_empty() {
        "-".into()
    } else {
        v.join(", ")
    }
}

/// Exit code of `fdic analyze --certify` when the oracle disagrees with
/// the analysis on a row (the report is written in full).
pub const CERTIFY_MISMATCH: i32 = 3;

/// `fdic analyze` (`certify`: every requested row's least order checked by
/// the independent oracle).
pub fn analyze(
    path: &str,
    spec: Option<&str>,
    format: Format,
    md: bool,
    run: AnalyzeOptions,
    out: &mut dyn Write,
    err: &mut dyn Write,
) -> i32 {
    let (src, file) = match load(path, err) {
        Ok(x) => x,
        Err(c) => return c,
    };
    let names = match spec_names(&file, spec, path, err) {
        Ok(n) => n,
        Err(c) => return c,
    };
    // A specification that cannot run does not suppress the others' reports;
    // the exit code is the worst of all.
    let mut reports = Vec::new();
    let mut code = OK;
    for n in &names {
        match run_spec(path, &src, &file, n, run, err) {
            Ok(r) => reports.push(r),
            Err(c) => code = code.max(c),
        }
    }
    match format {
        Format::Json => {
            crate::print_json(out, &reports);
        }
        Format::Text => {
            for r in &reports {
                let _ = write!(out, "{}", render_text(r, md));
            }
        }
    }
    let disagreements: Vec<String> = reports
        .iter()
        .flat_map(|r| {
            r.requested
                .iter()
                .enumerate()
                .filter(|(_, row)| {
                    row.certificate
                        .as_ref()
                        .is_some_and(|c| c.conclusive && !c.agrees)
                })
                .map(move |(i, row)| format!("`{}` row {} {}", r.spec, i + 1, row.signature))
        })
        .collect();
    if !disagreements.is_empty() {
        let _ = writeln!(
            err,
            "error: the least-order oracle disagrees with the analysis on {}",
            disagreements.join(", ")
        );
        return CERTIFY_MISMATCH;
    }
    // 0: every filter verified (every row feasible for `signature check`);
    // 1: a row failed or was rejected, or a specification could not run.
    let unmet: Vec<String> = reports
        .iter()
        .flat_map(|r| {
            let rows: Vec<String> = if r.check {
                r.requested
                    .iter()
                    .enumerate()
                    .filter(|(_, x)| !x.feasible)
                    .map(|(i, x)| {
                        format!("`{}` row {} {} (infeasible)", r.spec, i + 1, x.signature)
                    })
                    .collect()
            } else {
                r.bank
                    .iter()
                    .filter(|f| f.status != "verified")
                    .map(|f| format!("`{}` row {} {} ({})", r.spec, f.row, f.signature, f.status))
                    .collect()
            };
            rows
        })
        .collect();
    if !unmet.is_empty() {
        let _ = writeln!(err, "error: not every row is met: {}", unmet.join(", "));
        code = code.max(MODEL_ERROR);
    }
    code
}

fn matlab_matrix(m: &faer::Mat<f64>) -> String {
    let rows: Vec<String> = (0..m.nrows())
        .map(|i| {
            (0..m.ncols())
                .map(|j| format!("{:.17e}", m[(i, j)]))
                .collect::<Vec<_>>()
                .join(" ")
        })
        .collect();
    format!("[{}]", rows.join("; "))
}

/// A temporary file next to `path`, created exclusively (never an existing
/// file or symlink) under a name no other run uses, holding `text`, synced.
fn write_temp(path: &std::path::Path, text: &str) -> std::io::Result<std::path::PathBuf> {
    use std::sync::atomic::{AtomicU64, Ordering};
    static COUNT: AtomicU64 = AtomicU64::new(0);
    let dir = path.parent().unwrap_or(std::path::Path::new("."));
    let name = path
        .file_name()
        .map_or("out".into(), |n| n.to_string_lossy());
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.subsec_nanos());
    for attempt in 0..100u32 {
        let tmp = dir.join(format!(
            ".{name}.{}.{nanos}.{}.{attempt}.tmp",
            std::process::id(),
            COUNT.fetch_add(1, Ordering::Relaxed)
        ));
        match std::fs::OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(&tmp)
        {
            Ok(mut f) => {
                let written = f.write_all(text.as_bytes()).and_then(|_| f.sync_all());
                if let Err(e) = written {
                    let _ = std::fs::remove_file(&tmp);
                    return Err(e);
                }
                return Ok(tmp);
            }
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => continue,
            Err(e) => return Err(e),
        }
    }
    Err(std::io::Error::other("no free temporary name"))
}

/// Write every `(path, text)` or none: all temporary files first, then the
/// renames (each file whole at every moment; a failure before the renames
/// leaves every old file as it was).
fn write_all_or_none(files: &[(&std::path::Path, String)]) -> Result<(), String> {
    let mut temps = Vec::new();
    for (p, t) in files {
        match write_temp(p, t) {
            Ok(tmp) => temps.push(tmp),
            Err(e) => {
                for t in &temps {
                    let _ = std::fs::remove_file(t);
                }
                return Err(format!("cannot write `{}`: {e}", p.display()));
            }
        }
    }
    for (tmp, (p, _)) in temps.iter().zip(files) {
        if let Err(e) = std::fs::rename(tmp, p) {
            for t in &temps {
                let _ = std::fs::remove_file(t);
            }
            return Err(format!("cannot write `{}`: {e}", p.display()));
        }
    }
    Ok(())
}

/// FNV-1a of `text`, in hex: the run identifier both files of a bank carry.
fn run_id(text: &str) -> String {
    let mut h: u64 = 0xcbf29ce484222325;
    for b in text.bytes() {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x100000001b3);
    }
    format!("{h:016x}")
}

/// `fdic synthesize`: writes `<spec>.json` (the report with every verified
/// filter's matrices) and `<spec>.m` (an Octave/MATLAB script building each
/// filter as `ss`). Filters that fail verification are not written; the exit
/// code is 1 when any row has no verified filter.
pub fn synthesize(
    path: &str,
    spec: &str,
    outdir: &str,
    out: &mut dyn Write,
    err: &mut dyn Write,
) -> i32 {
    let (src, file) = match load(path, err) {
        Ok(x) => x,
        Err(c) => return c,
    };
    if let Err(c) = spec_names(&file, Some(spec), path, err) {
        return c;
    }
    let r = match run_spec(path, &src, &file, spec, AnalyzeOptions::default(), err) {
        Ok(r) => r,
        Err(c) => return c,
    };
    if r.check {
        let _ = writeln!(
            err,
            "error: specification `{spec}` is a `signature check`: it decides feasibility and synthesizes no filter\n  help: remove `check` from its `signature` statement to synthesize the bank, or run `fdic analyze`"
        );
        return USAGE;
    }
    let dir = std::path::Path::new(outdir);
    if dir.exists() && !dir.is_dir() {
        let _ = writeln!(
            err,
            "error: `{outdir}` is a file, not a folder\n  help: `--out` names the folder the bank is written to (created if missing)"
        );
        return USAGE;
    }
    if let Err(e) = std::fs::create_dir_all(dir) {
        let _ = writeln!(err, "error: cannot create `{outdir}`: {e}");
        return USAGE;
    }
    let filters: Vec<serde_json::Value> = r
        .bank
        .iter()
        .filter_map(|f| f.q.as_ref().map(|q| (f, q)))
        .map(|(f, q)| {
            serde_json::json!({ "row": f.row, "signature": f.signature, "order": f.order, "poles": f.poles, "filter": q })
        })
        .collect();
    let json = serde_json::json!({ "schema": "fdic.bank/1", "report": &r, "filters": filters });
    let mut m = format!(
        "% fdic filter bank `{}` for model `{}` at `{}`.\n% r_i = Q_i [y; u]; inputs of every Q_i: {}.\n% The filters act on deviations from the operating point: feed y - y0 and u - u0.\n% Requires the control package in Octave: pkg load control\nQ = {{}};\n",
        r.spec,
        r.model,
        r.operating_point,
        r.measured.iter().chain(&r.known).cloned().collect::<Vec<_>>().join(", ")
    );
    let inputs = r
        .measured
        .iter()
        .chain(&r.known)
        .map(|n| format!("'{n}'"))
        .collect::<Vec<_>>()
        .join(", ");
    for f in &r.bank {
        let Some(q) = &f.q else {
            m.push_str(&format!(
                "% row {} {}: no verified filter ({})\n",
                f.row,
                f.signature,
                f.error.clone().unwrap_or_default()
            ));
            continue;
        };
        let e = q.e_matrix();
        // A discrete filter keeps its sample time (without it Octave sees a
        // continuous, unstable system); the output is named.
        let ts = q.ts.map_or(String::new(), |t| format!(", {t:e}"));
        m.push_str(&format!(
            "% row {} {}: order {}\nQ{{{}}} = dss({}, {}, {}, {}, {}{ts});\nQ{{{}}} = set(Q{{{}}}, 'inputname', {{{}}}, 'outputname', {{'r{}'}});\n",
            f.row,
            f.signature,
            q.order(),
            f.row,
            matlab_matrix(&q.a),
            matlab_matrix(&q.b),
            matlab_matrix(&q.c),
            matlab_matrix(&q.d),
            matlab_matrix(&e),
            f.row,
            f.row,
            inputs,
            f.row
        ));
    }
    let jpath = dir.join(format!("{spec}.json"));
    let mpath = dir.join(format!("{spec}.m"));
    if r.bank.iter().all(|f| f.q.is_none()) {
        let _ = write!(out, "{}", render_text(&r, false));
        let _ = writeln!(
            err,
            "error: specification `{spec}` has no verified filter: `{}` and `{}` are left as they were",
            jpath.display(),
            mpath.display()
        );
        return MODEL_ERROR;
    }
    // Both files carry one run identifier (a consumer can tell a pair
    // written by two concurrent runs).
    let id = run_id(&format!("{json}{m}"));
    let mut json = json;
    json["run"] = serde_json::Value::String(id.clone());
    let m = format!("% run {id}\n{m}");
    if let Err(e) = write_all_or_none(&[
        (
            jpath.as_path(),
            serde_json::to_string_pretty(&json).unwrap_or_default(),
        ),
        (mpath.as_path(), m),
    ]) {
        let _ = writeln!(err, "error: {e}");
        return USAGE;
    }
    let _ = write!(out, "{}", render_text(&r, false));
    let _ = writeln!(out, "wrote {} and {}", jpath.display(), mpath.display());
    if r.bank.iter().all(|f| f.q.is_some()) {
        OK
    } else {
        MODEL_ERROR
    }
}
