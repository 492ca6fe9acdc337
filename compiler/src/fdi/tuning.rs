//! Robust tuning of a row's free combination over a model set: a phase of
//! the synthesis between the least-order design and pole placement.
//!
//! The least-order search leaves a linear space `V_k` of decoupling filters
//! of order `k` (an orthonormal basis `b₁ … b_n` in the coordinates
//! `[D_Q, R₁, …, R_k]`, [`crate::numerics::annihilator`]). After pole
//! placement a filter of `V_k` with coordinates `c` is
//! `Q_c(λ) = (φ_μ(λ)/φ_p(λ)) Σ c_i b_i(λ) S` (the same numerator over the
//! placed denominator, `S` the output unscaling), linear in `c`, of order at
//! most `k`, and every `Q_c` decouples the nominal model exactly.
//!
//! On another member `G⁽ᵐ⁾` of the set it does not: the leakage
//! `ℓ_m(ω; c) = Q_c(jω) [G_u⁽ᵐ⁾ G_d⁽ᵐ⁾ G_f₀⁽ᵐ⁾; I 0 0](jω) W` (the controls,
//! disturbances and the faults the row decouples, each column weighted by
//! its input's expected size `W`) is what a fault must stand out from. The
//! tuning solves
//!
//! ```text
//!   min_c  max_{m, ω}  ‖ℓ_m(ω; c)‖₂
//!   s.t.   Re( ū_j R_fj⁽ᵐ⁾(jω_j; c) ) ≥ 1     every member m, every fault j of the row
//! ```
//!
//! over the frequency grid, as a second-order cone program ([`crate::tune`]):
//! one cone per member and frequency (real and imaginary parts stacked).
//! `ω_j` is 0 (the DC gain) where the untuned filter sees fault `j` at DC,
//! else the frequency of its peak; `u_j` is the untuned nominal response's
//! phase there, so the linear constraint implies `|R_fj| ≥ 1` (a convex
//! restriction around the untuned design). The untuned filter, scaled, is
//! feasible when its fault gains keep their sign over the set, so the
//! optimum is never worse than it; an infeasible or inaccurate solve keeps
//! the untuned filter, with the solver's status in the report.
//!
//! Where the optimum is not unique (directions of the space that leak on
//! no member: exact redundancy), a second program picks, among the
//! combinations within [`TIE_ALLOWANCE`] of the optimal leakage, the one of
//! least coordinate norm: the smallest filter, not one whose gains to the
//! faults with exact residuals grow without bound.
//!
//! The figure of merit, before and after, is the worst-case leakage over
//! the smallest fault gain (`|R_fj⁽ᵐ⁾(jω_j)|` over members and faults):
//! independent of the filter's scale. A fault's weight (`weight f = 2 [mm];`)
//! is the size to detect: its gain is then the response to that size, in
//! the constraint and in the figure (without weights, faults in different
//! units — rad/s, A, m — count one unit each).

use super::row::RowProblem;
use crate::numerics::annihilator::eval_element;
use crate::numerics::complex::C64;
use crate::numerics::region::frequency_point;
use crate::numerics::DescriptorSystem;
use crate::tune::Program;
use faer::Mat;
use serde::Serialize;

/// The allowance on the optimal worst-case leakage `t*` within which the
/// second stage picks the combination of least norm: `t*(1 + δ) + δ·ρ₀`
/// (`ρ₀` the untuned filter's ratio, so an optimum at rounding level gets
/// an allowance at the untuned filter's scale). Also the tolerance of the
/// realized filter's check.
pub const TIE_ALLOWANCE: f64 = 1e-7;

/// What tuning needs beside the nominal model: the members' synthesis
/// models (the same inputs and outputs as the nominal), the grid, weights.
#[derive(Clone, Debug)]
pub struct TuningSet {
    pub set: String,
    pub members: Vec<(String, DescriptorSystem)>,
    /// The grid's ends (rad/s); `None`: from a hundredth of the slower of
    /// the row's design range and its filter's poles to ten times the
    /// design range.
    pub range: Option<(f64, f64)>,
    pub frequencies: usize,
    /// The expected size of each input of the model (1 where not given).
    pub weights: Vec<f64>,
    /// Gain constraints at each fault's peak frequency (not at DC): the
    /// convex restriction of "‖R_fj‖∞ ≥ 1" (approximate synthesis).
    pub peaks: bool,
    /// How far above the least order the tuned filter may go: the program
    /// runs over the decoupling filters of that order (a space containing
    /// the least-order one's elements).
    pub extra_order: usize,
}

impl TuningSet {
    /// The same set on the part of the model a row's filter reads: its
    /// inputs and outputs (every state kept: a member's states need not be
    /// the nominal's, e.g. when the nominal is a reduction).
    pub fn restricted(&self, part: &crate::numerics::decouple::Part) -> TuningSet {
        let cut = |g: &DescriptorSystem| {
            let ranges = g.groups.ranges();
            let count = |k: usize| {
                part.inputs
                    .iter()
                    .filter(|j| ranges[k].1.contains(j))
                    .count()
            };
            let groups = crate::numerics::InputGroups {
                controls: count(0),
                disturbances: count(1),
                faults: count(2),
                noise: count(3),
                aux: count(4),
            };
            super::select_outputs(
                &super::select_inputs(g, &part.inputs, groups),
                &part.outputs,
            )
        };
        TuningSet {
            set: self.set.clone(),
            members: self
                .members
                .iter()
                .map(|(n, g)| (n.clone(), cut(g)))
                .collect(),
            range: self.range,
            frequencies: self.frequencies,
            weights: part.inputs.iter().map(|&j| self.weights[j]).collect(),
            peaks: self.peaks,
            extra_order: self.extra_order,
        }
    }
}

/// Figures of one filter over the set.
#[derive(Clone, Debug, Serialize)]
pub struct TuneMetrics {
    /// `max_{m,ω} ‖ℓ_m(ω)‖₂` (weighted).
    pub leakage: f64,
    /// The smallest `|R_fj⁽ᵐ⁾(jω_j)|` over members and the row's faults.
    pub least_fault_gain: f64,
    /// `leakage / least_fault_gain`.
    pub ratio: f64,
    /// Per fault of the row: the smallest gain over the set.
    pub fault_gains: Vec<f64>,
    /// Where the worst leakage is.
    pub worst_member: String,
    pub worst_frequency: f64,
}

/// What the tuning of one row did.
#[derive(Clone, Debug, Serialize)]
pub struct TuneReport {
    pub set: String,
    pub members: usize,
    pub frequencies: usize,
    /// The grid's ends (rad/s).
    pub range: (f64, f64),
    /// Dimension of the space of filters of the least order (1: no freedom).
    pub dimension: usize,
    /// Per fault of the row, the reference frequency of its gain constraint (0: DC).
    pub reference_frequencies: Vec<f64>,
    /// The solver's status (`Solved`, `PrimalInfeasible`, …; "not run").
    pub status: String,
    pub iterations: u32,
    /// Whether the tuned combination replaced the least-order design's.
    pub applied: bool,
    pub before: TuneMetrics,
    pub after: Option<TuneMetrics>,
    /// Why the untuned filter was kept, or what to know.
    pub note: Option<String>,
}

impl TuneReport {
    /// `1 − after/before` of the ratio (the reduction of the worst-case
    /// leakage relative to the smallest fault gain).
    pub fn reduction(&self) -> Option<f64> {
        let a = self.after.as_ref()?;
        Some(1.0 - a.ratio / self.before.ratio)
    }
}

/// The sampled data of the tuning problem for one row.
struct Data {
    /// `[member][frequency]` → per leak column, the responses of the basis
    /// elements (`n` values); `None` where the member could not be evaluated.
    leak: Vec<Vec<Option<Vec<Vec<C64>>>>>,
    /// `[member][fault]` → the responses of the basis elements at `ω_j`.
    fault: Vec<Vec<Vec<C64>>>,
    /// Per fault: the phase `u_j` of the untuned nominal response.
    phase: Vec<C64>,
    refs: Vec<f64>,
    freqs: Vec<f64>,
}

/// `Σ c_i x_i`.
fn combine(x: &[C64], c: &[f64]) -> C64 {
    x.iter().zip(c).fold(C64::ZERO, |a, (&v, &ci)| a + v * ci)
}

fn conj(z: C64) -> C64 {
    C64::new(z.re, -z.im)
}

/// A logarithmic grid of `n` points on `[lo, hi]`.
pub fn log_grid(lo: f64, hi: f64, n: usize) -> Vec<f64> {
    (0..n)
        .map(|k| lo * (hi / lo).powf(k as f64 / (n.max(2) - 1) as f64))
        .collect()
}

/// The basis elements' responses at `z` (after pole placement and
/// unscaling), one row of `pe` values per element.
fn basis_at(
    pb: &RowProblem,
    basis: &Mat<f64>,
    mus: &[f64],
    targets: &[C64],
    z: C64,
) -> Vec<Vec<C64>> {
    let pe = pb.pe();
    let num = mus.iter().fold(C64::ONE, |a, &m| a * (z - C64::real(m)));
    let den = targets.iter().fold(C64::ONE, |a, &t| a * (z - t));
    let factor = num / den;
    (0..basis.ncols())
        .map(|k| {
            let v: Vec<f64> = (0..basis.nrows()).map(|i| basis[(i, k)]).collect();
            eval_element(&v, mus, pe, z)
                .into_iter()
                .zip(&pb.out_scale)
                .map(|(x, &s)| x * factor * s)
                .collect()
        })
        .collect()
}

/// `Σ_c q[c] G[c][j]` for each element `q`.
fn through(q: &[Vec<C64>], g: &[Vec<C64>], j: usize) -> Vec<C64> {
    q.iter()
        .map(|qk| {
            qk.iter()
                .zip(g)
                .fold(C64::ZERO, |a, (&x, row)| a + x * row[j])
        })
        .collect()
}

fn finite(g: &[Vec<C64>]) -> bool {
    g.iter()
        .all(|r| r.iter().all(|z| z.re.is_finite() && z.im.is_finite()))
}

/// The columns of the model a row's residual must not see (controls,
/// disturbances, the faults the row decouples, noise) and those it must
/// (its faults).
fn columns(sys: &DescriptorSystem, row: &[bool]) -> (Vec<usize>, Vec<usize>) {
    let [u, d, f, w, _] = super::group_ranges(&sys.groups);
    let leak = u
        .chain(d)
        .chain(f.clone().filter(|&j| !row[j - f.start]))
        .chain(w)
        .collect();
    let faults = f.clone().filter(|&j| row[j - f.start]).collect();
    (leak, faults)
}

/// The DC value of `[G; I 0]`'s column `j` of a member (entries, so poles
/// the column does not see do not matter), when finite.
fn dc_column(ext: &DescriptorSystem, j: usize) -> Option<Vec<Vec<C64>>> {
    let col = super::select_inputs(ext, &[j], Default::default());
    let g = crate::numerics::ops::dc_gain_entries(&col, &Default::default());
    let v: Vec<Vec<C64>> = (0..g.nrows()).map(|i| vec![C64::real(g[(i, 0)])]).collect();
    finite(&v).then_some(v)
}

fn sample(
    sys: &DescriptorSystem,
    set: &TuningSet,
    row: &[bool],
    pb: &RowProblem,
    space: &crate::numerics::annihilator::Annihilators,
    targets: &[C64],
    c0: &[f64],
) -> Data {
    // Default grid: two decades below the slower of the design range and
    // the filter's poles (the low-frequency leakage a bias meets), a
    // decade above the design range.
    let slowest = targets
        .iter()
        .map(|t| crate::numerics::region::pole_frequency(*t, pb.ts))
        .filter(|w| w.is_finite() && *w > 0.0)
        .fold(pb.range.0, f64::min);
    // (For peak gains, four decades above: a fault's peak may be at infinity.)
    let top = if set.peaks { 1e4 } else { 10.0 };
    let (lo, hi) = set.range.unwrap_or((slowest / 100.0, pb.range.1 * top));
    let mut hi = hi;
    if let Some(ts) = pb.ts {
        hi = hi.min(0.99 * std::f64::consts::PI / ts);
    }
    let freqs = log_grid(lo, hi.max(lo * 1.0001), set.frequencies);
    let (leak_cols, fault_cols) = columns(sys, row);
    let mus = &space.poles;
    let at: Vec<Vec<Vec<C64>>> = freqs
        .iter()
        .map(|&w| basis_at(pb, &space.basis, mus, targets, frequency_point(w, pb.ts)))
        .collect();
    let dc_point = C64::real(if pb.ts.is_some() { 1.0 } else { 0.0 });
    let at_dc = basis_at(pb, &space.basis, mus, targets, dc_point);
    let exts: Vec<DescriptorSystem> = set
        .members
        .iter()
        .map(|(_, g)| super::extended(g))
        .collect();
    let nominal_ext = super::extended(sys);
    // Each member's DC column per fault (entries: one decomposition each).
    let member_dc: Vec<Vec<Option<Vec<Vec<C64>>>>> = exts
        .iter()
        .map(|e| fault_cols.iter().map(|&j| dc_column(e, j)).collect())
        .collect();
    // Reference frequency and phase per fault, from the untuned nominal filter.
    let mut refs = Vec::new();
    let mut phase = Vec::new();
    for (jf, &j) in fault_cols.iter().enumerate() {
        let peak = freqs
            .iter()
            .zip(&at)
            .filter_map(|(&w, q)| {
                let g = nominal_ext.eval(frequency_point(w, pb.ts))?;
                finite(&g).then(|| (w, combine(&through(q, &g, j), c0)))
            })
            .fold((freqs[0], C64::ZERO), |a, b| {
                if b.1.abs() > a.1.abs() {
                    b
                } else {
                    a
                }
            });
        let dc_all = member_dc.iter().all(|m| m[jf].is_some());
        let dc = dc_column(&nominal_ext, j)
            .filter(|_| dc_all)
            .map(|g| combine(&through(&at_dc, &g, 0), c0));
        match dc {
            Some(h) if !set.peaks && h.abs() >= 1e-3 * peak.1.abs() && h.abs() > 0.0 => {
                refs.push(0.0);
                phase.push(h * (1.0 / h.abs()));
            }
            _ => {
                refs.push(peak.0);
                phase.push(if peak.1.abs() > 0.0 {
                    peak.1 * (1.0 / peak.1.abs())
                } else {
                    C64::ONE
                });
            }
        }
    }
    // The basis responses at each fault's reference frequency (`None`: DC).
    let at_ref: Vec<Option<(C64, Vec<Vec<C64>>)>> = refs
        .iter()
        .map(|&w| {
            (w != 0.0).then(|| {
                let z = frequency_point(w, pb.ts);
                (z, basis_at(pb, &space.basis, mus, targets, z))
            })
        })
        .collect();
    let mut leak = Vec::with_capacity(exts.len());
    let mut fault = Vec::with_capacity(exts.len());
    for (m, ext) in exts.iter().enumerate() {
        leak.push(
            freqs
                .iter()
                .zip(&at)
                .map(|(&w, q)| {
                    let g = ext.eval(frequency_point(w, pb.ts))?;
                    finite(&g).then(|| {
                        leak_cols
                            .iter()
                            .map(|&j| {
                                through(q, &g, j)
                                    .into_iter()
                                    .map(|x| x * set.weights[j])
                                    .collect()
                            })
                            .collect()
                    })
                })
                .collect(),
        );
        fault.push(
            fault_cols
                .iter()
                .enumerate()
                .map(|(jf, &j)| {
                    let r = match &at_ref[jf] {
                        None => {
                            let g = member_dc[m][jf].as_ref().expect("checked finite");
                            through(&at_dc, g, 0)
                        }
                        Some((z, q)) => match ext.eval(*z) {
                            Some(g) if finite(&g) => through(q, &g, j),
                            _ => vec![C64::ZERO; q.len()],
                        },
                    };
                    // A fault's weight: the size to detect.
                    r.into_iter().map(|x| x * set.weights[j]).collect()
                })
                .collect(),
        );
    }
    Data {
        leak,
        fault,
        phase,
        refs,
        freqs,
    }
}

fn metrics(d: &Data, names: &[String], c: &[f64]) -> TuneMetrics {
    let mut worst = (0.0, 0usize, 0.0);
    for (m, per_freq) in d.leak.iter().enumerate() {
        for (l, v) in per_freq.iter().enumerate() {
            let Some(cols) = v else { continue };
            let n2: f64 = cols.iter().map(|x| combine(x, c).abs().powi(2)).sum();
            if n2.sqrt() > worst.0 {
                worst = (n2.sqrt(), m, d.freqs[l]);
            }
        }
    }
    let nf = d.phase.len();
    let fault_gains: Vec<f64> = (0..nf)
        .map(|j| {
            d.fault
                .iter()
                .map(|per| combine(&per[j], c).abs())
                .fold(f64::INFINITY, f64::min)
        })
        .collect();
    let least = fault_gains.iter().copied().fold(f64::INFINITY, f64::min);
    TuneMetrics {
        leakage: worst.0,
        least_fault_gain: least,
        ratio: worst.0 / least,
        fault_gains,
        worst_member: names.get(worst.1).cloned().unwrap_or_default(),
        worst_frequency: worst.2,
    }
}

fn program(d: &Data, n: usize) -> Program {
    let mut cones = Vec::new();
    for per_freq in &d.leak {
        for cols in per_freq.iter().flatten() {
            let l = Mat::from_fn(2 * cols.len(), n, |r, k| {
                let x = cols[r / 2][k];
                if r % 2 == 0 {
                    x.re
                } else {
                    x.im
                }
            });
            cones.push(l);
        }
    }
    let mut gains = Vec::new();
    for per in &d.fault {
        for (j, x) in per.iter().enumerate() {
            let u = conj(d.phase[j]);
            gains.push(x.iter().map(|&v| (u * v).re).collect());
        }
    }
    Program {
        n,
        cones,
        gains,
        offsets: Vec::new(),
    }
}

/// Tune the design of one row (see the module docs): the element to
/// realize (the tuned one, or the design's own) and the report.
pub fn tune_row(
    sys: &DescriptorSystem,
    row: &[bool],
    pb: &RowProblem,
    design: &super::least_order::Design,
    targets: &[C64],
    set: &TuningSet,
) -> (Vec<f64>, TuneReport) {
    let space = &design.space;
    let n = space.dim();
    let b = &space.basis;
    // The design's coordinates in the orthonormal basis.
    let c0: Vec<f64> = (0..n)
        .map(|k| (0..b.nrows()).map(|i| b[(i, k)] * design.element[i]).sum())
        .collect();
    let data = sample(sys, set, row, pb, space, targets, &c0);
    let names: Vec<String> = set.members.iter().map(|(n, _)| n.clone()).collect();
    let before = metrics(&data, &names, &c0);
    let mut report = TuneReport {
        set: set.set.clone(),
        members: set.members.len(),
        frequencies: data.freqs.len(),
        range: (data.freqs[0], *data.freqs.last().unwrap_or(&data.freqs[0])),
        dimension: n,
        reference_frequencies: data.refs.clone(),
        status: "not run".into(),
        iterations: 0,
        applied: false,
        before,
        after: None,
        note: None,
    };
    if n <= 1 {
        report.note = Some(format!(
            "no freedom: the filters of order {} form a one-dimensional space (one filter up to scale)",
            space.poles.len()
        ));
        return (design.element.clone(), report);
    }
    let pr = program(&data, n);
    let sol = pr.solve();
    if !sol.solved {
        report.status = sol.status.clone();
        report.iterations = sol.iterations;
        report.note = Some(format!(
            "the tuning program was not solved ({}): the untuned least-order filter is kept",
            sol.status
        ));
        return (design.element.clone(), report);
    }
    // Where the optimum is not unique, the smallest filter on its face.
    let sol = {
        let second = pr
            .solve_least_norm(sol.t * (1.0 + TIE_ALLOWANCE) + TIE_ALLOWANCE * report.before.ratio);
        if second.solved {
            crate::tune::Solution {
                status: format!("{} (least norm: {})", sol.status, second.status),
                iterations: sol.iterations + second.iterations,
                ..second
            }
        } else {
            sol
        }
    };
    report.status = sol.status.clone();
    report.iterations = sol.iterations;
    let after = metrics(&data, &names, &sol.c);
    if after.ratio > report.before.ratio * (1.0 + 1e-9) || !after.ratio.is_finite() {
        report.note = Some(format!(
            "the solved combination is not better on the grid ({:.4e} against {:.4e}): the untuned least-order filter is kept",
            after.ratio, report.before.ratio
        ));
        report.after = Some(after);
        return (design.element.clone(), report);
    }
    report.applied = true;
    report.after = Some(after);
    (space.element(&sol.c), report)
}

/// The figure of merit of a realized filter `q` (inputs `[y; u]` of `sys`)
/// over the set, evaluated from its state-space realization — the check
/// that the tuned coordinates were realized as predicted.
pub fn realized_ratio(
    q: &DescriptorSystem,
    sys: &DescriptorSystem,
    row: &[bool],
    set: &TuningSet,
    report: &TuneReport,
) -> f64 {
    let (leak_cols, fault_cols) = columns(sys, row);
    let freqs = log_grid(report.range.0, report.range.1, report.frequencies);
    let ts = q.ts;
    let mut leak: f64 = 0.0;
    let mut least = f64::INFINITY;
    for (_, g) in &set.members {
        let ext = super::extended(g);
        for &w in &freqs {
            let z = frequency_point(w, ts);
            let (Some(qv), Some(gv)) = (q.eval(z), ext.eval(z)) else {
                continue;
            };
            if !finite(&gv) {
                continue;
            }
            let n2: f64 = leak_cols
                .iter()
                .map(|&j| (through(&qv, &gv, j)[0] * set.weights[j]).abs().powi(2))
                .sum();
            leak = leak.max(n2.sqrt());
        }
        for (&j, &w) in fault_cols.iter().zip(&report.reference_frequencies) {
            let z = frequency_point(w, ts);
            let gv = if w == 0.0 {
                dc_column(&ext, j).map(|g| (g, 0))
            } else {
                ext.eval(z).map(|g| (g, j))
            };
            if let (Some(qv), Some((gv, col))) = (q.eval(z), gv) {
                least = least.min(through(&qv, &gv, col)[0].abs() * set.weights[j]);
            }
        }
    }
    leak / least
}
