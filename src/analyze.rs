//! `fdic analyze` and `fdic synthesize`: an FDI specification of a `.ema`
//! file, from the linearized model to the verified filter bank, as a report
//! (text, markdown, JSON) and as files (JSON bank and an Octave/MATLAB script
//! that rebuilds every filter as `ss`).

use crate::front::Front;
use crate::{Format, MODEL_ERROR, OK, USAGE};
use fdic_compiler::numerics::complex::C64;
use fdic_compiler::pipeline::{fmt_num, PointValue};
pub use fdic_compiler::pipeline::{
    AnalysisReport, AnalyzeOptions, FilterReport, Outcome, PipelineError, RowStatus,
    BLIND_DC_RATIO, SLOW_POLE_RATIO,
};
use std::io::Write;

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
            let names: Vec<&str> = names.iter().map(String::as_str).collect();
            crate::unknown_name(err, "FDI specification", s, path, &names);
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

/// A markdown table row: `|` inside a cell escaped, line breaks as `<br>`.
fn md_row(cells: &[String]) -> String {
    let escaped: Vec<String> = cells
        .iter()
        .map(|c| {
            c.replace('\\', "\\\\")
                .replace('|', "\\|")
                .replace('\n', "<br>")
        })
        .collect();
    format!("| {} |\n", escaped.join(" | "))
}

/// The report as text (or markdown with `md`): the header, the achievable
/// and requested signatures, the bank row by row, tuning and isolability.
fn render_text(r: &AnalysisReport, md: bool) -> String {
    let mut s = String::new();
    render_header(&mut s, r, md);
    render_achievable(&mut s, r, md);
    render_requested(&mut s, r, md);
    render_bank_heading(&mut s, r, md);
    let mut rounded = false;
    for f in &r.bank {
        rounded |= render_filter(&mut s, f, md);
    }
    if r.bank.iter().any(|f| f.tuning.is_some()) {
        render_tuning(&mut s, r, md);
    }
    if let Some(iso) = &r.isolability {
        if render_isolability(&mut s, iso, md) {
            rounded = true;
        }
    }
    if rounded {
        s.push_str(&format!(
            "{}a gain shown as 0 is of a fault the verified residual does not see: below the structure tolerance fd_tol = {:e} relative to the residual's gains (at rounding level for a decoupled fault; the JSON report keeps the computed value)\n",
            if md { "\n" } else { "  note: " },
            r.options.fd_tol
        ));
    }
    s
}

/// A section heading.
fn heading(s: &mut String, md: bool, t: &str) {
    if md {
        s.push_str(&format!("\n### {t}\n\n"));
    } else {
        s.push_str(&format!("{t}:\n"));
    }
}

/// The title, the model, the operating point, reduction, time base, units,
/// tolerances and detection.
fn render_header(s: &mut String, r: &AnalysisReport, md: bool) {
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
    if let (Some(ts), Some(how)) = (r.sample_time, &r.discretization) {
        let continuous = r
            .bank
            .iter()
            .any(|f| f.q.as_ref().is_some_and(|q| q.ts.is_none()));
        s.push_str(&format!(
            "time base: discrete, sample time {} s ({} Hz); {how}{}\n",
            fmt_num(ts),
            fmt_num(1.0 / ts),
            if continuous {
                " (the filters below are the continuous ones; `fdic synthesize` and `fdic compile` sample them and verify them on the sampled plant)"
            } else {
                ""
            }
        ));
    }
    s.push_str(&r.units_line());
    s.push('\n');
    s.push_str(&format!(
        "tolerances: {}; fd_tol = {:e}, fd_gain_tol = {:e}\n",
        r.tolerances, r.options.fd_tol, r.options.fd_gain_tol
    ));
    s.push_str(&format!("detection: {}\n", r.detection));
}

/// The achievable signatures (or why they are not listed).
fn render_achievable(s: &mut String, r: &AnalysisReport, md: bool) {
    heading(
        s,
        md,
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
}

/// The requested rows: feasibility, indices, orders, why a row is
/// infeasible, the oracle's certificate.
fn render_requested(s: &mut String, r: &AnalysisReport, md: bool) {
    heading(s, md, "requested signature");
    if md {
        s.push_str(
            "| row | signature | feasible | nullspace dim | minimal indices | basis order | least order |\n|---|---|---|---|---|---|---|\n",
        );
    }
    for (i, row) in r.requested.iter().enumerate() {
        let lo = row.least_order.map_or("-".into(), |o| o.to_string());
        if md {
            s.push_str(&md_row(&[
                (i + 1).to_string(),
                row.signature.clone(),
                if row.feasible { "yes" } else { "no" }.to_string(),
                row.nullspace_dim.to_string(),
                indices(&row.degrees),
                row.basis_order.map_or("-".into(), |o| o.to_string()),
                lo.clone(),
            ]));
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
        if let Some(x) = &row.infeasibility {
            let pad = if md { "\n  " } else { "    " };
            let mut decoupled = x.disturbances.clone();
            decoupled.extend(x.decoupled_faults.iter().cloned());
            let what = if decoupled.is_empty() {
                "nothing but the known inputs".to_string()
            } else {
                decoupled.join(", ")
            };
            if let Some(n) = &x.numerical {
                s.push_str(&format!(
                    "{pad}infeasible numerically: a residual that decouples {what} and sees every fault of the row strongly exists (its smallest gain can reach {:.3} times fd_gain_tol), but the filter of order up to {} that sees them best has coefficients {:.1e} times its gain at the test frequency (the smallest for that gain), the others tried lose a fault, and double precision cannot keep such a filter's decoupling there; ",
                    n.joint_gain, n.order, n.coefficient_ratio
                ));
            } else {
                s.push_str(&format!(
                    "{pad}infeasible: the residual must decouple {what} (the row's zeros act as disturbances) and then cannot see every fault it must; "
                ));
            }
            if x.nearest.is_empty() {
                s.push_str(&format!(
                    "no feasible signature within {} changed entries\n",
                    fdic_compiler::pipeline::NEAREST_SEARCH
                ));
            } else {
                s.push_str(&format!(
                    "nearest feasible ({} entr{} changed): {}\n",
                    x.distance,
                    if x.distance == 1 { "y" } else { "ies" },
                    x.nearest.join(", ")
                ));
            }
            if let Some(g) = &x.strong_gains {
                let list: Vec<String> = g
                    .iter()
                    .map(|fg| {
                        if fg.gain < fdic_compiler::fdi::least_order::STRONG_FLOOR {
                            format!("{} {:.1e} (zero to rounding)", fg.fault, fg.gain)
                        } else {
                            format!("{} {:.3e}", fg.fault, fg.gain)
                        }
                    })
                    .collect();
                s.push_str(&format!(
                    "{pad}strong detection: the largest gain any decoupled residual has at the test frequencies, per fault: {} (fd_gain_tol {:.3e}; a residual of unit size on a fault channel of unit size)\n",
                    list.join(", "),
                    r.options.fd_gain_tol
                ));
            }
            if let Some(w) = &x.weak {
                s.push_str(&format!(
                    "{pad}feasible weakly (approximate synthesis): with {} treated as noise (not decoupled, minimized with the noise)\n",
                    w.join(", ")
                ));
            }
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
}

/// The bank's heading (and its table header in markdown).
fn render_bank_heading(s: &mut String, r: &AnalysisReport, md: bool) {
    heading(s, md, "filter bank");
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
}

/// A matched row's figures: the matching error against `M·M_r` and
/// against `M_r`, the updating factor `M`, the norm and the solver's
/// accuracy.
fn render_matching(s: &mut String, f: &FilterReport, md: bool) {
    let Some(m) = f.matching.as_ref() else {
        return;
    };
    if m.grid_gamma.is_some() {
        let h2 = m.norm == Some(fdic_compiler::fdi::matching::MatchNorm::H2);
        let discrete = f.q.as_ref().is_some_and(|q| q.ts.is_some());
        let (mi, update) = match &m.update {
            Some(u) => (
                "M_i ",
                format!(
                    ", updated by M_i = ({}){}",
                    if discrete {
                        format!("{}/(z − {})", fmt_num(1.0 - u.pole), fmt_num(u.pole))
                    } else {
                        format!("{}/(s + {})", fmt_num(-u.pole), fmt_num(-u.pole))
                    },
                    if u.order > 1 {
                        format!("^{}", u.order)
                    } else {
                        String::new()
                    }
                ),
            ),
            None => ("", String::new()),
        };
        s.push_str(&format!(
            "{}approximate matching (row {}): ‖[R_f − {mi}M_r,i, R_w]‖{} = {} for M_r,i = [{}]{update} ({} {})\n",
            if md { "\n" } else { "    " },
            f.row,
            if h2 { "₂" } else { "∞" },
            fmt_num(m.error),
            m.reference.iter().map(|&x| fmt_num(x)).collect::<Vec<_>>().join(", "),
            if h2 { "optimum over the space" } else { "grid optimum" },
            fmt_num(m.grid_gamma.unwrap_or(f64::NAN))
        ));
    } else if let Some(m) = &f.matching {
        // (A dynamic reference: its row's DC gains, and the space named.)
        let (row, via) = match &m.basis {
            Some(b) => ("M_r,i(s), M_r,i(0) = ", format!(" ({b})")),
            None => ("", String::new()),
        };
        let against = m.reference_error.map_or(String::new(), |e| {
            format!("; ‖R_f − M_r,i‖∞ / ‖M_r,i‖∞ = {}", fmt_num(e))
        });
        match &m.unit {
            Some(Ok(())) => s.push_str(&format!(
                "{}matching (row {}): M = 1, R_f = {row}[{}]{via}: ‖R_f − M_r,i‖ / ‖R_f‖ = {}{against}\n",
                if md { "\n" } else { "    " },
                f.row,
                m.reference.iter().map(|&x| fmt_num(x)).collect::<Vec<_>>().join(", "),
                fmt_num(m.error)
            )),
            unit => s.push_str(&format!(
                "{}matching (row {}): R_f = m(s)·{row}[{}]{via}, M = m(s) with m(0) = {}, peak |m| = {}; ‖R_f − m·M_r,i‖ / ‖R_f‖ = {}{against}{}\n",
                if md { "\n" } else { "    " },
                f.row,
                m.reference.iter().map(|&x| fmt_num(x)).collect::<Vec<_>>().join(", "),
                fmt_num(m.m_dc),
                fmt_num(m.m_peak),
                fmt_num(m.error),
                match unit {
                    Some(Err(why)) => format!(" (no M = 1: {why})"),
                    _ => String::new(),
                }
            )),
        }
    }
}

/// One row of the bank: status, order, poles, DC gains, the checks, the
/// notes and warnings; whether a gain was shown as 0 (rounded).
fn render_filter(s: &mut String, f: &FilterReport, md: bool) -> bool {
    let mut rounded = false;
    let poles = if f.poles.is_empty() {
        "none".to_string()
    } else {
        f.poles.iter().map(fmt_c).collect::<Vec<_>>().join(", ")
    };
    // A fault a verified residual decouples has DC gain 0 to the
    // decoupling limit: shown as 0 (the JSON keeps the computed value).
    let sig: Vec<bool> = f
        .signature
        .chars()
        .filter(|c| *c == '0' || *c == '1')
        .map(|c| c == '1')
        .collect();
    let dc = f.dc_gains.as_ref().map_or("undefined".into(), |g| {
        g.iter()
            .enumerate()
            .map(|(j, &x)| {
                if f.status == RowStatus::Verified && sig.len() == g.len() && !sig[j] && x != 0.0 {
                    rounded = true;
                    "0".to_string()
                } else {
                    fmt_num(x)
                }
            })
            .collect::<Vec<_>>()
            .join(", ")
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
    // The fault-to-noise gap where the specification has noise.
    let gap = f.fault_to_noise_gap.map_or(String::new(), |g| {
        let approx = f.approximate.as_ref().map_or(String::new(), |a| {
            format!(
                " (approximate synthesis: ‖R_w‖∞ = 1{})",
                if a.nonstandard && a.method.as_deref() != Some("stabilize") {
                    format!(
                        ", non-standard, {} boundary and {} infinite zeros, {}",
                        a.moved_zeros,
                        a.infinite_zeros,
                        a.method.as_deref().unwrap_or("")
                    )
                } else if a.nonstandard {
                    format!(
                        ", non-standard, {} boundary and {} infinite zeros at {}",
                        a.moved_zeros,
                        a.infinite_zeros,
                        fmt_num(a.sdeg)
                    )
                } else {
                    String::new()
                }
            )
        });
        let g = f.approximate.as_ref().map_or(g, |a| a.gap);
        format!("; fault-to-noise gap {}{approx}", fmt_num(g))
    });
    if md {
        let cells = [
            f.row.to_string(),
            f.signature.clone(),
            f.status.to_string(),
            order,
            poles,
            dc,
            format!("{sc}{gap}"),
            detail,
        ];
        s.push_str(&md_row(&cells));
    } else {
        s.push_str(&format!("  row {} {}: {}, order {}, poles {}\n    DC gains {}; sensitivity condition {}{}\n    {}\n", f.row, f.signature, f.status, order, poles, dc, sc, gap, detail));
    }
    render_matching(s, f, md);
    if let Some(c) = &f.combination {
        s.push_str(&format!(
            "{}combination (row {}): r = [{}] (y − G_u u), a filter of order {}\n",
            if md { "\n" } else { "    " },
            f.row,
            c.row
                .iter()
                .map(|&x| fmt_num(x))
                .collect::<Vec<_>>()
                .join(", "),
            c.order
        ));
    }
    for w in &f.warnings {
        s.push_str(&format!(
            "{}warning (row {}): {w}\n",
            if md { "\n" } else { "    " },
            f.row
        ));
    }
    rounded
}

/// The tuning section: per row, the set and grid, the solver's status, and
/// before/after the worst-case leakage, the smallest fault gain and their
/// ratio.
fn render_tuning(s: &mut String, r: &AnalysisReport, md: bool) {
    let first = r.bank.iter().find_map(|f| f.tuning.as_ref());
    let Some(t0) = first else { return };
    let head = format!(
        "robust tuning over {} ({} models, {} frequencies from {} to {} rad/s)",
        t0.set,
        t0.members,
        t0.frequencies,
        fmt_num(t0.range.0),
        fmt_num(t0.range.1)
    );
    if md {
        s.push_str(&format!("\n## {head}\n\n"));
        s.push_str("| row | space dim | solver | leakage before → after | least fault gain before → after | ratio before → after | reduction | note |\n|---|---|---|---|---|---|---|---|\n");
    } else {
        s.push_str(&format!("{head}\n"));
    }
    for f in &r.bank {
        let Some(t) = &f.tuning else { continue };
        let arrow = |a: f64, b: Option<f64>| match b {
            Some(b) => format!("{} → {}", fmt_num(a), fmt_num(b)),
            None => fmt_num(a),
        };
        let after = t.after.as_ref().filter(|_| t.applied);
        let leak = arrow(t.before.leakage, after.map(|a| a.leakage));
        let gain = arrow(t.before.least_fault_gain, after.map(|a| a.least_fault_gain));
        let ratio = arrow(t.before.ratio, after.map(|a| a.ratio));
        let red = t
            .reduction()
            .filter(|_| t.applied)
            .map_or("-".into(), |x| format!("{:.1} %", (100.0 * x).max(0.0)));
        let note = t.note.clone().unwrap_or_else(|| {
            format!(
                "worst at {} rad/s on {}",
                fmt_num(after.unwrap_or(&t.before).worst_frequency),
                after.unwrap_or(&t.before).worst_member
            )
        });
        if md {
            s.push_str(&md_row(&[
                f.row.to_string(),
                t.dimension.to_string(),
                t.status.clone(),
                leak,
                gain,
                ratio,
                red,
                note,
            ]));
        } else {
            s.push_str(&format!(
                "  row {} {}: space of dimension {}, solver {}\n    leakage {leak}; least fault gain {gain}\n    leakage/gain {ratio} (reduction {red}); {note}\n",
                f.row, f.signature, t.dimension, t.status
            ));
        }
    }
}

/// The isolability section: the achieved signature matrix with fault names,
/// what is detected and told apart, and the peak gain per residual and fault.
/// Whether a gain of a decoupled fault was shown as 0.
fn render_isolability(
    s: &mut String,
    iso: &fdic_compiler::pipeline::Isolability,
    md: bool,
) -> bool {
    let title = if iso.strong.is_some() {
        "isolability (achieved signature matrix, weak and strong)"
    } else {
        "isolability (achieved signature matrix)"
    };
    if md {
        s.push_str(&format!("\n### {title}\n\n"));
    } else {
        s.push_str(&format!("{title}:\n"));
    }
    let table = |s: &mut String, cells: &dyn Fn(usize, usize) -> String| {
        let mut header = vec![String::new()];
        header.extend(iso.faults.iter().cloned());
        if md {
            s.push_str(&md_row(&header));
            s.push_str(&format!("|{}\n", "---|".repeat(header.len())));
        }
        let width = iso
            .faults
            .iter()
            .map(|f| f.len())
            .chain(std::iter::once(10))
            .max()
            .unwrap_or(10);
        if !md {
            s.push_str(&format!("    {:6}", ""));
            for f in &iso.faults {
                s.push_str(&format!(" {f:>width$}"));
            }
            s.push('\n');
        }
        for (k, name) in iso.residuals.iter().enumerate() {
            let row: Vec<String> = (0..iso.faults.len()).map(|j| cells(k, j)).collect();
            if md {
                let mut c = vec![name.clone()];
                c.extend(row);
                s.push_str(&md_row(&c));
            } else {
                s.push_str(&format!("    {name:6}"));
                for c in row {
                    s.push_str(&format!(" {c:>width$}"));
                }
                s.push('\n');
            }
        }
    };
    table(s, &|k, j| {
        if iso.weak[k][j] {
            "1".into()
        } else {
            "0".into()
        }
    });
    let undetected: Vec<&str> = iso
        .faults
        .iter()
        .zip(&iso.detectable)
        .filter(|(_, &d)| !d)
        .map(|(f, _)| f.as_str())
        .collect();
    let mut together = Vec::new();
    for i in 0..iso.faults.len() {
        for j in i + 1..iso.faults.len() {
            if iso.detectable[i] && iso.detectable[j] && !iso.isolable[i][j] {
                together.push(format!("{}/{}", iso.faults[i], iso.faults[j]));
            }
        }
    }
    let pad = if md { "\n" } else { "  " };
    s.push_str(&format!(
        "{pad}detected: {}; told apart: {}\n",
        if undetected.is_empty() {
            "every fault".to_string()
        } else {
            format!("all but {}", undetected.join(", "))
        },
        if together.is_empty() {
            "every pair of detected faults".to_string()
        } else {
            format!(
                "all pairs but {} (same signature column)",
                together.join(", ")
            )
        }
    ));
    s.push_str(&format!(
        "{pad}peak gain per residual and fault (H-infinity norm of the channel, max over frequency of |R_ij(jw)|):\n{}",
        if md { "\n" } else { "" }
    ));
    let rounded = std::cell::Cell::new(false);
    table(s, &|k, j| {
        if !iso.weak[k][j] && iso.gains[k][j] != 0.0 {
            rounded.set(true);
            "0".into()
        } else {
            fmt_num(iso.gains[k][j])
        }
    });
    rounded.get()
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
/// How `fdic analyze` renders: text, Markdown or JSON, in which units.
#[derive(Clone, Copy, Debug)]
pub struct Rendering {
    pub format: Format,
    pub markdown: bool,
    pub units: crate::Units,
}

pub fn analyze(
    path: &str,
    spec: Option<&str>,
    rendering: Rendering,
    run: AnalyzeOptions,
    out: &mut dyn Write,
    err: &mut dyn Write,
) -> i32 {
    let Rendering {
        format,
        markdown: md,
        units,
    } = rendering;
    let front = match Front::load(path, err) {
        Ok(x) => x,
        Err(c) => return c,
    };
    let file = front.file();
    let names = match spec_names(file, spec, path, err) {
        Ok(n) => n,
        Err(c) => return c,
    };
    // A specification that cannot run does not suppress the others' reports;
    // the exit code is the worst of all.
    let mut reports = Vec::new();
    let mut code = OK;
    for n in &names {
        match front.outcome(n, run, err) {
            Ok(mut o) => {
                if units == crate::Units::Declared {
                    o.report.to_declared_units();
                }
                reports.push(o.report)
            }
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
                    .filter(|(_, x)| {
                        !x.feasible && x.infeasibility.as_ref().is_none_or(|i| i.weak.is_none())
                    })
                    .map(|(i, x)| {
                        format!("`{}` row {} {} (infeasible)", r.spec, i + 1, x.signature)
                    })
                    .collect()
            } else {
                r.bank
                    .iter()
                    .filter(|f| f.status != RowStatus::Verified)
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

/// FNV-1a of `text`, in hex: the run identifier both files of a bank carry.
fn run_id(text: &str) -> String {
    fdic_compiler::fnv::hex(text)
}

/// `fdic synthesize`: writes `<spec>.json` (the report with every verified
/// filter's matrices) and `<spec>.m` (an Octave/MATLAB script building each
/// filter as `ss`). Filters that fail verification are not written; the exit
/// code is 1 when any row has no verified filter.
pub fn synthesize(
    path: &str,
    spec: &str,
    outdir: &str,
    units: crate::Units,
    out: &mut dyn Write,
    err: &mut dyn Write,
) -> i32 {
    let front = match Front::load(path, err) {
        Ok(x) => x,
        Err(c) => return c,
    };
    let src = front.src();
    if let Err(c) = spec_names(front.file(), Some(spec), path, err) {
        return c;
    }
    let outcome = match front.outcome(spec, AnalyzeOptions::default(), err) {
        Ok(o) => o,
        Err(c) => return c,
    };
    let r = &outcome.report;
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
    // The bank artifact (`fdic.bank/3`, for `fdic compile --bank`): only
    // when every row has a verified filter; always in SI with its inputs'
    // units and scales (the generated code converts).
    let bank = fdic_compiler::bank::FilterBank::build(&outcome, src, crate::front::VERSION);
    let mut outcome = outcome;
    if units == crate::Units::Declared {
        outcome.report.to_declared_units();
    }
    let r = &outcome.report;
    let declared = r.declared_units;
    let filters: Vec<serde_json::Value> = r
        .bank
        .iter()
        .filter_map(|f| f.q.as_ref().map(|q| (f, q)))
        .map(|(f, q)| {
            serde_json::json!({ "row": f.row, "signature": f.signature, "order": f.order, "poles": f.poles, "filter": q, "internal_form": f.r })
        })
        .collect();
    let json = serde_json::json!({ "schema": "fdic.synthesis/1", "units": if declared { "declared" } else { "si" }, "report": &r, "filters": filters });
    let discrete_bank = bank.as_ref().ok().filter(|b| {
        b.sample_time().is_some() && b.residuals().iter().any(|x| x.continuous.is_some())
    });
    let m = octave_script(r, discrete_bank);
    let jpath = dir.join(format!("{spec}.json"));
    let mpath = dir.join(format!("{spec}.m"));
    if r.bank.iter().all(|f| f.q.is_none()) {
        let _ = write!(out, "{}", render_text(r, false));
        let _ = writeln!(
            err,
            "error: specification `{spec}` has no verified filter: `{}` and `{}` are left as they were",
            jpath.display(),
            mpath.display()
        );
        return MODEL_ERROR;
    }
    // The files carry one run identifier (a consumer can tell files
    // written by two concurrent runs apart).
    let id = run_id(&format!("{json}{m}"));
    let mut json = json;
    json["run"] = serde_json::Value::String(id.clone());
    let m = format!("% run {id}\n{m}");
    let mut files = vec![
        (
            jpath.as_path(),
            serde_json::to_string_pretty(&json).unwrap_or_default(),
        ),
        (mpath.as_path(), m),
    ];
    let bpath = dir.join(format!("{spec}.bank.json"));
    match &bank {
        Ok(b) => files.push((bpath.as_path(), b.to_json())),
        Err(e) => {
            let _ = writeln!(
                err,
                "note: no bank file `{}` ({e}); an earlier one is left as it was",
                bpath.display()
            );
        }
    }
    if let Err(e) = crate::output::write_all_or_none(&files, &[std::path::Path::new(path)]) {
        let _ = writeln!(err, "error: {e}");
        return USAGE;
    }
    let _ = write!(out, "{}", render_text(r, false));
    let _ = writeln!(
        out,
        "wrote {}",
        files
            .iter()
            .map(|(p, _)| p.display().to_string())
            .collect::<Vec<_>>()
            .join(", ")
    );
    if r.bank.iter().all(|f| f.q.is_some()) {
        OK
    } else {
        MODEL_ERROR
    }
}

/// The bank as an Octave script (`SPEC.m`): each verified filter `Q{i}` and
/// its internal form `R{i}` as `dss` objects with named inputs and outputs
/// (a sampled bank's discrete filters as `Q{i}`, the continuous ones as
/// `Qc{i}`), in the report's units.
fn octave_script(
    r: &AnalysisReport,
    discrete_bank: Option<&fdic_compiler::bank::FilterBank>,
) -> String {
    let declared = r.declared_units;
    let unit_list = |names: &mut dyn Iterator<Item = &String>| {
        names
            .map(|n| {
                r.units
                    .iter()
                    .find(|u| &u.name == n)
                    .map_or(n.clone(), |u| u.text(declared))
            })
            .collect::<Vec<_>>()
            .join(", ")
    };
    let input_names: Vec<String> = r.measured.iter().chain(&r.known).cloned().collect();
    let mut m = format!(
        "% fdic filter bank `{}` for model `{}` at `{}`.\n% r_i = Q_i [y; u]; inputs of every Q_i, in {} units: {}.\n% R_i = Q_i [G_f G_w; 0 0], the internal form: r_i per {} unit of each fault and noise input ({}).\n% The filters act on deviations from the operating point: feed y - y0 and u - u0.\n% Requires the control package in Octave: pkg load control\nQ = {{}};\nR = {{}};\n",
        r.spec,
        r.model,
        r.operating_point,
        if declared { "declared" } else { "SI" },
        unit_list(&mut r.measured.iter().chain(&r.known)),
        if declared { "declared" } else { "SI" },
        unit_list(&mut r.faults.iter().chain(&r.noise)),
    );
    if discrete_bank.is_some() {
        m.push_str(&format!(
            "% The bank runs in discrete time: Q{{i}} is the sampled filter ({}) that `fdic compile` emits, Qc{{i}} and R{{i}} the verified continuous ones.\nQc = {{}};\n",
            r.discretization.clone().unwrap_or_default()
        ));
    }
    let inputs = r
        .measured
        .iter()
        .chain(&r.known)
        .map(|n| format!("'{n}'"))
        .collect::<Vec<_>>()
        .join(", ");
    let rnames = |g: &fdic_compiler::numerics::DescriptorSystem| {
        g.input_names
            .iter()
            .map(|n| format!("'{n}'"))
            .collect::<Vec<_>>()
            .join(", ")
    };
    let dss = |g: &fdic_compiler::numerics::DescriptorSystem| {
        let e = g.e_matrix();
        let ts = g.ts.map_or(String::new(), |t| format!(", {t:e}"));
        format!(
            "dss({}, {}, {}, {}, {}{ts})",
            matlab_matrix(&g.a),
            matlab_matrix(&g.b),
            matlab_matrix(&g.c),
            matlab_matrix(&g.d),
            matlab_matrix(&e)
        )
    };
    for (k, f) in r.bank.iter().enumerate() {
        let Some(q) = &f.q else {
            m.push_str(&format!(
                "% row {} {}: no verified filter ({})\n",
                f.row,
                f.signature,
                f.error.clone().unwrap_or_default()
            ));
            continue;
        };
        // A discrete filter keeps its sample time (without it Octave sees a
        // continuous, unstable system); the output is named.
        let row = f.row;
        m.push_str(&format!(
            "% row {row} {}: order {}\n",
            f.signature,
            q.order()
        ));
        let sampled = discrete_bank.and_then(|b| {
            let res = b.residuals().get(k)?;
            res.continuous.as_ref()?;
            let mut g = res.filter.to_system(&input_names).ok()?;
            if declared {
                let sc: Vec<f64> = r
                    .measured
                    .iter()
                    .chain(&r.known)
                    .map(|n| r.scale_of(n))
                    .collect();
                fdic_compiler::pipeline::scale_input_columns(&mut g, &sc);
            }
            Some(g)
        });
        let qname = if let Some(g) = &sampled {
            m.push_str(&format!("Q{{{row}}} = {};\nQ{{{row}}} = set(Q{{{row}}}, 'inputname', {{{inputs}}}, 'outputname', {{'r{row}'}});\n", dss(g)));
            "Qc"
        } else {
            "Q"
        };
        m.push_str(&format!(
            "{qname}{{{row}}} = {};\n{qname}{{{row}}} = set({qname}{{{row}}}, 'inputname', {{{inputs}}}, 'outputname', {{'r{row}'}});\n",
            dss(q)
        ));
        if let Some(rr) = &f.r {
            m.push_str(&format!(
                "R{{{row}}} = {};\nR{{{row}}} = set(R{{{row}}}, 'inputname', {{{}}}, 'outputname', {{'r{row}'}});\n",
                dss(rr),
                rnames(rr)
            ));
        }
    }
    m
}

#[cfg(test)]
mod tests {
    #[test]
    fn markdown_cells_are_escaped() {
        assert_eq!(
            super::md_row(&["a|b".into(), "c\nd".into(), "e\\f".into()]),
            "| a\\|b | c<br>d | e\\\\f |\n"
        );
    }
}
