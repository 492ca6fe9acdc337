//! Exact synthesis of least-order residual filters: `efdsyn` (one filter
//! detecting every fault) and `efdisyn` (a bank, one filter per row of a
//! signature matrix), Varga's Procedures EFD and EFDI (book §5.2, §5.4).
//!
//! Steps of [`efdsyn`]:
//! 1. `[Q R_f R_w R_a] = glnull([G; I 0], m_f + m_w + m_a)`: a minimal proper
//!    left nullspace of `[G_u G_d; I 0]` with the compound internal form.
//! 2. Structure of `R_f` row by row (weak, or strong at the test frequencies);
//!    every fault must be visible in some row, else the problem has no solution.
//! 3. Least order: candidate sets of basis rows whose structure covers every
//!    fault, ordered by the estimated order (the largest row degree, then the
//!    row indices: deterministic); the chosen combination `h` (1 for a single
//!    row, else the first of a fixed sequence of vectors that keeps every fault
//!    visible) is reported. A Type-1 left cover (`glmcover1`) with the other
//!    rows removes what dynamics it can; the candidate is accepted if every
//!    fault stays visible.
//! 4. Poles: `glcf` places all poles at the requested ones (or moves the
//!    unstable ones to the stability degree).
//! 5. Normalization: the smallest DC gain of the fault columns (strong
//!    detection including ω = 0), else the H∞− index, is made 1.

use super::spec::{structure_of, union_row};
use super::{extended, group_ranges, select_inputs, select_outputs, FdiOptions};
use crate::numerics::complex::C64;
use crate::numerics::coprime::{glcf, PoleOptions};
use crate::numerics::cover::glmcover1;
use crate::numerics::error::NumError;
use crate::numerics::norms::hinf_minus;
use crate::numerics::nullspace::glnull;
use crate::numerics::ops::dc_gain;
use crate::numerics::pencil::system_poles;
use crate::numerics::{gminreal, gss2ss, DescriptorSystem, InputGroups};
use faer::Mat;
use serde::Serialize;

/// A residual filter `r = Q [y; u]` with its internal form.
#[derive(Clone, Debug, Serialize)]
pub struct Filter {
    /// `Q`: inputs are the measured outputs then the known inputs.
    pub q: DescriptorSystem,
    /// `R = [R_f R_w R_a]` for the fault, noise and aux inputs of the model
    /// the filter was designed for (sharing `Q`'s state).
    pub r: DescriptorSystem,
    pub order: usize,
    /// The least order the basis admits for this problem (estimate from the row degrees).
    pub least_order: usize,
    pub poles: Vec<C64>,
    /// Achieved structure of `R_f` (one row).
    pub structure: Vec<bool>,
    /// Dimension of the nullspace basis and its row degrees.
    pub nullspace_dim: usize,
    pub degrees: Vec<usize>,
    /// Basis rows used and the combination coefficients (Varga's `HDesign`).
    pub selection: Vec<usize>,
    pub combination: Vec<f64>,
    /// The normalization applied: "dc-gain" or "hinf-minus", and the factor.
    pub normalization: String,
    pub scale: f64,
}

fn combos(n: usize, k: usize) -> Vec<Vec<usize>> {
    let mut out = Vec::new();
    let mut cur = Vec::with_capacity(k);
    fn rec(start: usize, n: usize, k: usize, cur: &mut Vec<usize>, out: &mut Vec<Vec<usize>>) {
        if cur.len() == k {
            out.push(cur.clone());
            return;
        }
        for i in start..n {
            cur.push(i);
            rec(i + 1, n, k, cur, out);
            cur.pop();
        }
    }
    rec(0, n, k, &mut cur, &mut out);
    out
}

/// Fixed, deterministic combination vectors tried in order.
fn combination_candidates(k: usize) -> Vec<Vec<f64>> {
    if k == 1 {
        return vec![vec![1.0]];
    }
    vec![
        vec![1.0; k],
        (1..=k).map(|i| i as f64).collect(),
        (0..k)
            .map(|i| if i % 2 == 0 { 1.0 } else { -1.0 })
            .collect(),
        (0..k).map(|i| 1.0 / (i as f64 + 1.0)).collect(),
    ]
}

/// The system with outputs `[h·rows(sel); rows(others)]` (same state).
fn stack_rows(ns: &DescriptorSystem, sel: &[usize], h: &[f64]) -> DescriptorSystem {
    let n = ns.order();
    let m = ns.ninputs();
    let others: Vec<usize> = (0..ns.noutputs()).filter(|i| !sel.contains(i)).collect();
    let mut out = select_outputs(
        ns,
        &std::iter::once(sel[0])
            .chain(others.iter().copied())
            .collect::<Vec<_>>(),
    );
    let mut c0 = Mat::<f64>::zeros(1, n);
    let mut d0 = Mat::<f64>::zeros(1, m);
    for (k, &i) in sel.iter().enumerate() {
        for j in 0..n {
            c0[(0, j)] += h[k] * ns.c[(i, j)];
        }
        for j in 0..m {
            d0[(0, j)] += h[k] * ns.d[(i, j)];
        }
    }
    out.c.submatrix_mut(0, 0, 1, n).copy_from(&c0);
    out.d.submatrix_mut(0, 0, 1, m).copy_from(&d0);
    out.output_names[0] = "r".into();
    out
}

/// What the rows of a compound `[Q R]` can detect, before normalization.
///
/// * Weak: the structure of each row; a generic combination of a set of rows
///   sees the union of theirs.
/// * Strong: the gains `|R_ij(jω_k)|` at the test frequencies, each row
///   divided by its largest fault gain over them (a nullspace basis row has
///   no scale of its own; after normalization the smallest fault gain is 1,
///   so this is the same test). A generic combination of a set of rows sees
///   fault `j` strongly when the column of the set is nonzero at every test
///   frequency — possibly through different rows at different frequencies,
///   so this is not the union of the rows' strong structures (CASE 11a:
///   neither row sees f1 strongly at {0, 2}, their sum does).
pub(crate) enum RowStructure {
    Weak(Vec<Vec<bool>>),
    Strong {
        /// `gains[k][i][j]`: faults only, ε-level gains zeroed, row-normalized.
        gains: Vec<Vec<Vec<f64>>>,
        tol: f64,
    },
}

impl RowStructure {
    pub(crate) fn of(
        x: &DescriptorSystem,
        pe: usize,
        ge_f: &DescriptorSystem,
        mf: usize,
        opts: &FdiOptions,
    ) -> Result<RowStructure, NumError> {
        if opts.fd_freq.is_empty() {
            let q = q_part(x, pe);
            let rf = fault_part(x, pe, mf);
            return Ok(RowStructure::Weak(structure_of(&q, ge_f, &rf, opts)?));
        }
        let g = super::spec::frequency_gains(x, &opts.fd_freq, opts)?;
        let p = x.noutputs();
        // A gain below 1e-8 of its row's whole gain at ω is a numerical
        // zero (a transmission zero at a test frequency leaves ε-level
        // residue); the rest is divided by the row's largest fault gain.
        let clean: Vec<Vec<Vec<f64>>> = g
            .iter()
            .map(|gk| {
                (0..p)
                    .map(|i| {
                        let row = gk[i].iter().map(|v| v * v).sum::<f64>().sqrt();
                        (0..mf)
                            .map(|j| {
                                let v = gk[i][pe + j];
                                if v >= 1e-8 * row {
                                    v
                                } else {
                                    0.0
                                }
                            })
                            .collect()
                    })
                    .collect()
            })
            .collect();
        let peak: Vec<f64> = (0..p)
            .map(|i| {
                clean
                    .iter()
                    .flat_map(|gk| gk[i].iter().copied())
                    .fold(0.0, f64::max)
            })
            .collect();
        let gains = clean
            .iter()
            .map(|gk| {
                (0..p)
                    .map(|i| {
                        gk[i]
                            .iter()
                            .map(|v| if peak[i] > 0.0 { v / peak[i] } else { 0.0 })
                            .collect()
                    })
                    .collect()
            })
            .collect();
        Ok(RowStructure::Strong {
            gains,
            tol: opts.fd_gain_tol,
        })
    }

    pub(crate) fn nrows(&self) -> usize {
        match self {
            RowStructure::Weak(s) => s.len(),
            RowStructure::Strong { gains, .. } => gains.first().map_or(0, Vec::len),
        }
    }

    /// The faults a generic combination of the rows `set` sees.
    pub(crate) fn covered(&self, set: &[usize], mf: usize) -> Vec<bool> {
        match self {
            RowStructure::Weak(s) => {
                let rows: Vec<Vec<bool>> = set.iter().map(|&i| s[i].clone()).collect();
                union_row(&rows, mf)
            }
            RowStructure::Strong { gains, tol } => (0..mf)
                .map(|j| {
                    !gains.is_empty()
                        && gains.iter().all(|gk| {
                            let col = set.iter().map(|&i| gk[i][j] * gk[i][j]).sum::<f64>().sqrt();
                            col >= *tol && col > 0.0
                        })
                })
                .collect(),
        }
    }

    /// The faults a generic combination of all rows sees.
    pub(crate) fn all(&self, mf: usize) -> Vec<bool> {
        self.covered(&(0..self.nrows()).collect::<Vec<_>>(), mf)
    }
}

/// The `Q` part (the first `pe` inputs, `[y; u]`) of a compound `[Q R]`.
pub(crate) fn q_part(sys: &DescriptorSystem, pe: usize) -> DescriptorSystem {
    let cols: Vec<usize> = (0..pe).collect();
    select_inputs(
        sys,
        &cols,
        InputGroups {
            controls: pe,
            ..Default::default()
        },
    )
}

pub(crate) fn fault_part(sys: &DescriptorSystem, off: usize, mf: usize) -> DescriptorSystem {
    let cols: Vec<usize> = (off..off + mf).collect();
    select_inputs(
        sys,
        &cols,
        InputGroups {
            faults: mf,
            ..Default::default()
        },
    )
}

/// The order of each basis row's own compound `[Q_i R_i]` (its minimal
/// realization): what a filter built from that row alone costs. The left
/// minimal indices of the basis give the same multiset for a minimal
/// polynomial basis, but not the row they belong to.
fn row_orders(ns: &DescriptorSystem, opts: &FdiOptions) -> Result<Vec<usize>, NumError> {
    (0..ns.noutputs())
        .map(|i| Ok(gminreal(&select_outputs(ns, &[i]), &opts.tol)?.order()))
        .collect()
}

/// Bases up to this many rows have every subset of rows considered.
const MAX_SUBSET_BASIS: usize = 12;

/// The sets of basis rows whose structures together cover every
/// fault, with their estimated order (the largest row order in the set),
/// sorted by that estimate and then by the row indices (deterministic).
fn least_order_candidates(
    s: &RowStructure,
    orders: &[usize],
    mf: usize,
) -> Vec<(usize, Vec<usize>)> {
    let mut candidates: Vec<(usize, Vec<usize>)> = Vec::new();
    let n = s.nrows();
    for k in 1..=n {
        for c in combos(n, k) {
            if s.covered(&c, mf).iter().all(|&b| b) {
                let est = c.iter().map(|&i| orders[i]).max().unwrap_or(0);
                candidates.push((est, c));
            }
        }
        // Every subset of a small basis (several low-order rows can beat one
        // high-order row); for a large one, the fewest rows that cover.
        if !candidates.is_empty() && n > MAX_SUBSET_BASIS {
            break;
        }
    }
    candidates.sort_by(|x, y| {
        x.0.cmp(&y.0)
            .then(x.1.len().cmp(&y.1.len()))
            .then(x.1.cmp(&y.1))
    });
    candidates
}

/// At most this many candidate row sets are realized in the least-order search
/// (after the first that works).
const MAX_CANDIDATES: usize = 64;

/// A least-order choice: the compound `[Q R]` (minimal realization, before
/// pole assignment), the basis rows, the combination, and its order.
struct Design {
    x: DescriptorSystem,
    selection: Vec<usize>,
    combination: Vec<f64>,
    order: usize,
}

/// The least-order design over the candidate row sets (Procedure EFD step
/// 3): for each set (in the order of [`least_order_candidates`]) the first
/// combination that keeps every fault visible, reduced by a Type-1 cover
/// with the other rows (or, when the cover loses a fault, its own minimal
/// realization); the smallest order wins, ties going to the earlier set.
/// The orders are computed, not estimated: a row of the basis can need more
/// states alone than in a cover with the others.
fn least_order_design(
    ns: &DescriptorSystem,
    s: &RowStructure,
    pe: usize,
    ge_f: &DescriptorSystem,
    mf: usize,
    opts: &FdiOptions,
) -> Result<Option<Design>, NumError> {
    let all_visible = |x: &DescriptorSystem| -> Result<bool, NumError> {
        Ok(RowStructure::of(x, pe, ge_f, mf, opts)?
            .all(mf)
            .iter()
            .all(|&b| b))
    };
    let orders = row_orders(ns, opts)?;
    let mut best: Option<Design> = None;
    let mut tried = 0;
    for (_, sel) in least_order_candidates(s, &orders, mf) {
        if best
            .as_ref()
            .is_some_and(|b| b.order == 0 || tried >= MAX_CANDIDATES)
        {
            break;
        }
        for h in combination_candidates(sel.len()) {
            let stacked = stack_rows(ns, &sel, &h);
            let x1 = select_outputs(&stacked, &[0]);
            // The cover first: it can also remove poles of the combination
            // that would otherwise have to be cancelled by the stabilizing
            // factor, taking a strong gain with them (CASE 11c: the basis
            // has poles at ±2j, a test frequency).
            let cover = match glmcover1(&stacked, 1, &opts.tol) {
                Ok(c) if all_visible(&c.x)? => c.x,
                _ if all_visible(&x1)? => x1,
                _ => continue,
            };
            tried += 1;
            let x = gminreal(&gss2ss(&cover, &opts.tol)?, &opts.tol)?;
            if best.as_ref().is_none_or(|b| x.order() < b.order) {
                best = Some(Design {
                    order: x.order(),
                    x,
                    selection: sel.clone(),
                    combination: h,
                });
            }
            break;
        }
    }
    Ok(best)
}

/// One fault detection filter for the model (module docs).
pub fn efdsyn(sys: &DescriptorSystem, opts: &FdiOptions) -> Result<Filter, NumError> {
    let sys = &super::prepare(sys, opts);
    let [_, _, f, w, a] = group_ranges(&sys.groups);
    let (mf, mw, ma) = (f.len(), w.len(), a.len());
    if mf == 0 {
        return Err(NumError::Undefined(
            "the model has no faults to detect".into(),
        ));
    }
    let ge = extended(sys);
    let pe = ge.noutputs();
    let ns = glnull(&ge, mf + mw + ma, &opts.tol)?;
    let nvec = ns.sys.noutputs();
    if nvec == 0 {
        return Err(NumError::Undefined(
            "the nullspace of [G_u G_d; I 0] is empty: the disturbances and controls use up every output".into(),
        ));
    }
    let ge_f = fault_part(&ge, f.start, mf);
    let s = RowStructure::of(&ns.sys, pe, &ge_f, mf, opts)?;
    let union = s.all(mf);
    let missing: Vec<String> = (0..mf)
        .filter(|&j| !union[j])
        .map(|j| sys.input_names[f.start + j].clone())
        .collect();
    if !missing.is_empty() {
        return Err(NumError::Undefined(format!(
            "not every fault can be detected while decoupling the controls and disturbances: {} {} invisible to every decoupled residual",
            missing.join(", "),
            if missing.len() == 1 { "is" } else { "are" }
        )));
    }
    let degs = &ns.degrees;
    let design = least_order_design(&ns.sys, &s, pe, &ge_f, mf, opts)?.ok_or_else(|| {
        NumError::Undefined(
            "no combination of the nullspace basis keeps every fault visible".into(),
        )
    })?;
    let least_order = design.order;
    let (x, selection, combination) = (design.x, design.selection, design.combination);
    // Poles: on a minimal realization (every pole then observable, so movable).
    let x = gminreal(&gss2ss(&x, &opts.tol)?, &opts.tol)?;
    let placed = if x.order() == 0 {
        x
    } else {
        let popts = PoleOptions {
            poles: opts.poles.clone(),
            sdeg: opts.sdeg,
            smarg: opts.smarg,
            assign_all: !opts.poles.is_empty(),
        };
        let lcf = glcf(&x, &popts, &opts.tol)?;
        check_placement(&x, &lcf, opts)?;
        lcf.n
    };
    // Normalization.
    let rf = fault_part(&placed, pe, mf);
    let dc = if opts.fd_freq.contains(&0.0) {
        dc_gain(&rf)
    } else {
        None
    };
    let (normalization, scale) = match dc {
        Some(g) if (0..mf).all(|j| g[(0, j)].abs() > 0.0) => {
            let (jmin, _) =
                (0..mf)
                    .map(|j| (j, g[(0, j)].abs()))
                    .fold(
                        (0, f64::INFINITY),
                        |acc, x| if x.1 < acc.1 { x } else { acc },
                    );
            ("dc-gain".to_string(), 1.0 / g[(0, jmin)])
        }
        _ => {
            let (hm, _) = hinf_minus(&rf, &opts.tol)?;
            if !(hm.is_finite() && hm > 0.0) {
                let poles = system_poles(&rf, &opts.tol).finite_eigenvalues;
                let worst = poles.iter().map(|z| z.re).fold(f64::NEG_INFINITY, f64::max);
                return Err(NumError::Undefined(format!(
                    "the fault-to-residual gain is {} (H∞− = {hm:e}; filter order {}, largest pole real part {worst:e})",
                    if hm.is_finite() { "zero" } else { "unbounded" },
                    placed.order()
                )));
            }
            ("hinf-minus".to_string(), 1.0 / hm)
        }
    };
    let mut placed = placed;
    placed.c = &placed.c * scale;
    placed.d = &placed.d * scale;
    let qcols: Vec<usize> = (0..pe).collect();
    let q = select_inputs(
        &placed,
        &qcols,
        InputGroups {
            controls: pe,
            ..Default::default()
        },
    );
    let rcols: Vec<usize> = (pe..placed.ninputs()).collect();
    let r = select_inputs(
        &placed,
        &rcols,
        InputGroups {
            faults: mf,
            noise: mw,
            aux: ma,
            ..Default::default()
        },
    );
    let poles = system_poles(&q, &opts.tol).finite_eigenvalues;
    let achieved = union_row(&structure_of(&q, &ge_f, &fault_part(&r, 0, mf), opts)?, mf);
    Ok(Filter {
        order: q.order(),
        q,
        r,
        least_order,
        poles,
        structure: achieved,
        nullspace_dim: nvec,
        degrees: degs.clone(),
        selection,
        combination,
        normalization,
        scale,
    })
}

/// The assigned poles are those of the Schur form the assignment worked on;
/// the realization `A + K C` must have them too. With a large output
/// injection (moving fast natural poles far) the computed `A + K C` can
/// lose them entirely: then say so, with the figures and the remedy.
fn check_placement(
    x: &DescriptorSystem,
    lcf: &crate::numerics::coprime::LeftCoprime,
    opts: &FdiOptions,
) -> Result<(), NumError> {
    use crate::numerics::linalg::norm1;
    let discrete = x.ts.is_some();
    let got = system_poles(&lcf.n, &opts.tol).finite_eigenvalues;
    // Broken, not merely rounded: beyond the margin by 0.1 % of its size
    // (a cluster of equal poles spreads by ε^(1/k) and is not flagged here).
    let margin = opts.smarg.unwrap_or(if discrete { 1.0 } else { 0.0 });
    let slack = 1e-3 * margin.abs().max(1.0);
    let bad = |z: &C64| {
        if discrete {
            z.abs() > margin + slack
        } else {
            z.re > margin + slack
        }
    };
    let Some(worst) = got
        .iter()
        .filter(|z| bad(z))
        .max_by(|a, b| a.re.total_cmp(&b.re))
    else {
        return Ok(());
    };
    let fmt = |v: &[C64]| {
        v.iter()
            .map(|z| {
                if z.im == 0.0 {
                    format!("{:.4}", z.re)
                } else {
                    format!("{:.4}{:+.4}i", z.re, z.im)
                }
            })
            .collect::<Vec<_>>()
            .join(", ")
    };
    let natural = system_poles(x, &opts.tol).finite_eigenvalues;
    let fastest = natural.iter().map(|z| z.abs()).fold(0.0, f64::max);
    Err(NumError::IllConditioned(format!(
        "the pole assignment is numerically unreliable for this order-{} filter: its natural poles reach |λ| = {fastest:.3e} and moving them to [{}] needs an output injection of norm {:.3e} (‖A‖₁ = {:.3e}); the computed filter has a pole at {} instead. Assign only the slow poles (`stability_degree`), or give poles nearer the filter's own dynamics",
        x.order(),
        fmt(&lcf.poles),
        norm1(lcf.k.as_ref()),
        norm1(x.a.as_ref()),
        fmt(&[*worst]),
    )))
}

/// Feasibility of the fault detection problem of `sys` without synthesizing
/// a filter (no pole assignment or normalization): the dimension of the
/// nullspace of `[G_u G_d; I 0]` and, when every fault is visible in some
/// combination of its rows, the least order estimated from the row degrees.
pub fn feasibility(
    sys: &DescriptorSystem,
    opts: &FdiOptions,
) -> Result<(usize, Option<usize>), NumError> {
    let sys = &super::prepare(sys, opts);
    let [_, _, f, w, a] = group_ranges(&sys.groups);
    let mf = f.len();
    let ge = extended(sys);
    let pe = ge.noutputs();
    let ns = glnull(&ge, mf + w.len() + a.len(), &opts.tol)?;
    let nvec = ns.sys.noutputs();
    if nvec == 0 {
        return Ok((0, None));
    }
    let ge_f = fault_part(&ge, f.start, mf);
    let s = RowStructure::of(&ns.sys, pe, &ge_f, mf, opts)?;
    if !s.all(mf).iter().all(|&b| b) {
        return Ok((0, None));
    }
    let best = least_order_design(&ns.sys, &s, pe, &ge_f, mf, opts)?.map(|d| d.order);
    Ok((nvec, best))
}

/// The model for one row of a signature matrix: faults with `row[j] = 0` join
/// the disturbances, those with `row[j] = 1` are the faults, and every fault
/// is also carried as an aux input so the filter's full `R_f` is known.
/// `None` for an all-zero row.
pub fn row_model(sys: &DescriptorSystem, row: &[bool]) -> Option<DescriptorSystem> {
    let [u, d, f, w, a] = group_ranges(&sys.groups);
    if !row.iter().any(|&b| b) {
        return None;
    }
    let f0: Vec<usize> = f.clone().filter(|&j| !row[j - f.start]).collect();
    let f1: Vec<usize> = f.clone().filter(|&j| row[j - f.start]).collect();
    let cols: Vec<usize> = u
        .clone()
        .chain(d.clone())
        .chain(f0.iter().copied())
        .chain(f1.iter().copied())
        .chain(w.clone())
        .chain(a.clone())
        .chain(f.clone())
        .collect();
    let groups = InputGroups {
        controls: u.len(),
        disturbances: d.len() + f0.len(),
        faults: f1.len(),
        noise: w.len(),
        aux: a.len() + f.len(),
    };
    Some(select_inputs(sys, &cols, groups))
}

/// A bank of filters, one per row of `spec` (Procedure EFDI with separate
/// designs). Each filter's `structure` is its achieved signature over all
/// faults of `sys`; a row that cannot be met gives an error naming it.
///
/// A row is solved on the part of `sys` its residual can use
/// ([`super::Restriction::for_row`]); the filter is then padded with zero
/// columns for the other outputs and inputs.
pub fn efdisyn(
    sys: &DescriptorSystem,
    spec: &[Vec<bool>],
    opts: &FdiOptions,
) -> Vec<Result<Filter, NumError>> {
    let pruner = super::RowPruner::new(sys);
    spec.iter()
        .enumerate()
        .map(|(i, row)| {
            let label = |e: NumError| {
                NumError::Undefined(format!("row {} {}: {e}", i + 1, super::fmt_signature(row)))
            };
            if !row.iter().any(|&b| b) {
                return Err(NumError::Undefined(format!(
                    "row {} of the specification is empty",
                    i + 1
                )));
            }
            match super::Restriction::for_row(&pruner, row) {
                None => row_filter(sys, row, opts).map_err(label),
                Some(rs) => {
                    let flt = row_filter(&rs.sys, &rs.row(sys, row), opts).map_err(label)?;
                    Ok(embed_filter(sys, &rs, row, flt))
                }
            }
        })
        .collect()
}

/// The filter of one row, its structure over every fault of `sys`.
fn row_filter(sys: &DescriptorSystem, row: &[bool], opts: &FdiOptions) -> Result<Filter, NumError> {
    let mf = sys.groups.faults;
    let m = row_model(sys, row).ok_or_else(|| NumError::Undefined("the row is empty".into()))?;
    let mut flt = efdsyn(&m, opts)?;
    // Structure over all faults, from the aux copy of the fault inputs.
    let fr = group_ranges(&sys.groups)[2].clone();
    let off = flt.r.ninputs() - mf;
    flt.structure = union_row(
        &structure_of(
            &flt.q,
            &fault_part(&extended(sys), fr.start, mf),
            &fault_part(&flt.r, off, mf),
            opts,
        )?,
        mf,
    );
    Ok(flt)
}

/// A filter designed on the part `rs` of `sys`, as a filter of `sys`: `Q`
/// and `R` padded with zero columns, the structure zero outside the part.
fn embed_filter(
    sys: &DescriptorSystem,
    rs: &super::Restriction,
    row: &[bool],
    flt: Filter,
) -> Filter {
    let [u, _, f, w, a] = group_ranges(&sys.groups);
    let pe = sys.noutputs() + u.len();
    let names: Vec<String> = extended(sys).output_names;
    let q = super::pad_inputs(
        &flt.q,
        pe,
        &rs.measurement_columns(sys),
        &names,
        InputGroups {
            controls: pe,
            ..Default::default()
        },
    );
    // R's columns: [f (row's ones) | w | aux | every fault], as row_model lays them out.
    let full = row_model(sys, row).expect("a nonempty row");
    let nf1 = row.iter().filter(|&&b| b).count();
    let in_part = |r: &std::ops::Range<usize>| -> Vec<usize> {
        rs.part
            .inputs
            .iter()
            .filter(|j| r.contains(j))
            .map(|j| j - r.start)
            .collect()
    };
    let map: Vec<usize> = (0..nf1)
        .chain(in_part(&w).into_iter().map(|k| nf1 + k))
        .chain(in_part(&a).into_iter().map(|k| nf1 + w.len() + k))
        .chain(in_part(&f).into_iter().map(|k| nf1 + w.len() + a.len() + k))
        .collect();
    let fstart = full.groups.controls + full.groups.disturbances;
    let r = super::pad_inputs(
        &flt.r,
        full.ninputs() - fstart,
        &map,
        &full.input_names[fstart..],
        InputGroups {
            faults: nf1,
            noise: w.len(),
            aux: a.len() + f.len(),
            ..Default::default()
        },
    );
    let mut structure = vec![false; f.len()];
    for (k, j) in rs.fault_positions(sys).into_iter().enumerate() {
        structure[j] = flt.structure[k];
    }
    Filter {
        q,
        r,
        structure,
        ..flt
    }
}
