//! An independent oracle for least orders (`fdic analyze --certify`, and
//! the property tests), sharing nothing with the synthesis path but the
//! evaluation of the model's transfer matrix at a point.
//!
//! The fact (Frisk & Nyberg, Automatica 37, 2001; Varga's book ch. 5): a
//! scalar residual `r = N(s)/φ(s) [y; u]` of order `k` decouples `u`, `d`
//! and the faults a row excludes iff the polynomial row `N` of degree `k`
//! annihilates `M = [G_u G_d G_f₀; I 0 0]`. So the least order of a row is
//! the least `k` for which some polynomial row of degree `≤ k` in the left
//! nullspace of `M` sees every fault the row asks for.
//!
//! Method (monomial coefficients, sampling):
//! 1. Sample points `s_j = ρ e^{iθ_j}` on an arc in the right half plane
//!    (`θ_j` evenly in `(−0.45π, 0.45π)`), `ρ` the geometric mean of the
//!    model's nonzero pole magnitudes (1 without), `J = 2(k + n) + 6` points
//!    (more than the degree of `N M`), and the scaled variable `σ = s/ρ`.
//! 2. Unknowns: the real coefficients `N₀ … N_k`; the conditions
//!    `Σᵢ σ_jⁱ Nᵢ M(s_j) = 0` (real and imaginary parts) are linear; their
//!    nullspace `S_k` comes from an SVD, rank at `1e-12 σ₁` (the gap to
//!    that threshold is returned as the margin).
//! 3. Outputs are measured in units of their own size at two probe points.
//!    A fault is seen when some basis vector of `S_k` has
//!    `|N(s_t) g_j(s_t)| > FDtol ‖N(s_t)‖ ‖g_j(s_t)‖` at one of two further
//!    points (`S_k` is a vector space: a generic element then sees every
//!    such fault at once). Strong detection at `ω`: `|N(jω) g_j(jω)| ≥
//!    FDGainTol ‖N(jω)‖ γ_j` with `γ_j` the channel's size at those points
//!    (a unit filter on a unit channel), where `G_f` must not have a pole
//!    (the oracle says so, inconclusively). An explicit stability margin
//!    with fault-channel poles beyond it (which the filter must cancel) is
//!    not imposed: inconclusive too.
//! 4. `dim S_k − dim S_{k−1}` is the number of minimal indices `≤ k`.
//!
//! This is slow (dense SVDs of size `2J(m) × (k+1)p`) and loses accuracy
//! when `k` is large or the dynamics span many decades (monomials): it is a
//! test oracle, not a production algorithm; the margin says how much to
//! trust it.

use super::{extended, group_ranges, select_inputs, FdiOptions};
use crate::numerics::complex::C64;
use crate::numerics::{DescriptorSystem, InputGroups};
use faer::Mat;
use serde::Serialize;

/// What the oracle found for a row.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct OracleRow {
    pub q: usize,
    pub degrees: Vec<usize>,
    pub least_order: Option<usize>,
    /// The smallest ratio over the `k` searched between the rank threshold
    /// (`1e-12 σ₁`) and the nearest singular value on either side.
    pub margin: f64,
    /// How far the detection decisions were from `FDtol` (a ratio ≥ 1).
    pub detect_margin: f64,
    /// `false` when the oracle cannot decide (strong detection at a pole of
    /// the fault channel).
    pub conclusive: bool,
    /// Why the row is outside what the oracle decides, when it is (a
    /// constraint it does not impose, a point where it cannot measure).
    pub outside: Option<String>,
}

/// The margins below which the oracle's verdict is not taken as decided:
/// rank decisions within a factor `1e3` of their threshold, detection
/// decisions within a factor 10 of `FDtol`.
pub const DECIDED_RANK_MARGIN: f64 = 1e3;
pub const DECIDED_DETECT_MARGIN: f64 = 10.0;

impl OracleRow {
    /// Whether the verdict is clear of every threshold it used.
    pub fn decided(&self) -> bool {
        self.conclusive
            && self.margin >= DECIDED_RANK_MARGIN
            && self.detect_margin >= DECIDED_DETECT_MARGIN
    }
}

/// `G_e` of the row's decoupled inputs and of its faults, at a point.
struct RowPlant {
    /// `[G_u G_d G_f₀; I 0 0]`.
    m: DescriptorSystem,
    /// `[G_f₁; 0]`.
    gf: DescriptorSystem,
    n: usize,
    rho: f64,
}

fn row_plant(sys: &DescriptorSystem, row: &[bool], opts: &FdiOptions) -> RowPlant {
    let [u, d, f, _, _] = group_ranges(&sys.groups);
    let f0: Vec<usize> = f.clone().filter(|&j| !row[j - f.start]).collect();
    let f1: Vec<usize> = f.clone().filter(|&j| row[j - f.start]).collect();
    let ucols: Vec<usize> = u
        .clone()
        .chain(d.clone())
        .chain(f0.iter().copied())
        .collect();
    let all: Vec<usize> = ucols.iter().copied().chain(f1.iter().copied()).collect();
    let ext = extended(&select_inputs(
        sys,
        &all,
        InputGroups {
            controls: u.len(),
            disturbances: d.len() + f0.len(),
            faults: f1.len(),
            ..Default::default()
        },
    ));
    let nu = ucols.len();
    let m = select_inputs(&ext, &(0..nu).collect::<Vec<_>>(), Default::default());
    let gf = select_inputs(
        &ext,
        &(nu..nu + f1.len()).collect::<Vec<_>>(),
        Default::default(),
    );
    let mags: Vec<f64> = crate::numerics::pencil::system_poles(sys, &opts.tol)
        .finite_eigenvalues
        .iter()
        .map(|z| z.abs())
        .collect();
    let top = mags.iter().copied().fold(0.0, f64::max);
    // The median pole magnitude, kept within two decades of the fastest (a
    // cluster of computed zeros or near-cancelling slow modes must not pull
    // the arc onto them).
    let mut nz: Vec<f64> = mags.into_iter().filter(|&x| x > 1e-8 * top).collect();
    nz.sort_by(f64::total_cmp);
    let rho = if nz.is_empty() {
        1.0
    } else {
        nz[nz.len() / 2].max(1e-2 * top)
    };
    // Decoupled columns that are zero to rounding are no constraint.
    let probe = [C64::new(0.6, 0.8) * rho, C64::new(1.1, -0.4) * rho];
    let live: Vec<usize> = (0..m.ninputs())
        .filter(|&j| probe.iter().any(|&z| !zero_column(&m, j, z)))
        .collect();
    let m = select_inputs(&m, &live, Default::default());
    // Outputs in units of their own size (rms of the row of [M G_f] at the
    // probe points): the detection measures are cosines in these units.
    let pe = m.noutputs();
    let mut sq = vec![0.0; pe];
    for &z in &probe {
        for g in [&m, &gf] {
            if let Some(v) = g.eval(z) {
                for (i, row) in v.iter().enumerate() {
                    sq[i] += row.iter().map(|x| x.abs().powi(2)).sum::<f64>();
                }
            }
        }
    }
    // (A row far below the others is rounding, not a signal: not scaled up.)
    let top = sq.iter().copied().fold(0.0, f64::max).sqrt();
    let scale_rows = |g: &DescriptorSystem| {
        let mut g = g.clone();
        for (i, &q) in sq.iter().enumerate() {
            let f = if q.sqrt() > 1e-8 * top {
                1.0 / q.sqrt()
            } else {
                1.0
            };
            for k in 0..g.order() {
                g.c[(i, k)] *= f;
            }
            for j in 0..g.ninputs() {
                g.d[(i, j)] *= f;
            }
        }
        g
    };
    RowPlant {
        m: scale_rows(&m),
        gf: scale_rows(&gf),
        n: sys.order(),
        rho,
    }
}

/// The nullspace basis (columns, real coefficients `[N₀ … N_k]`) and the margin.
fn nullspace_k(pl: &RowPlant, k: usize) -> (Mat<f64>, f64) {
    let pe = pl.m.noutputs();
    let mcols = pl.m.ninputs();
    let unknowns = (k + 1) * pe;
    if mcols == 0 {
        return (Mat::identity(unknowns, unknowns), f64::INFINITY);
    }
    let jn = 2 * (k + pl.n) + 6;
    let mut rows: Vec<Vec<f64>> = Vec::new();
    for j in 0..jn {
        let th = -0.45 * std::f64::consts::PI
            + 0.9 * std::f64::consts::PI * (j as f64 + 0.5) / jn as f64;
        let sigma = C64::new(th.cos(), th.sin());
        let s = sigma * pl.rho;
        let Some(mv) = pl.m.eval(s) else { continue };
        // Equation for column c of M: Σ_i σ^i Σ_r N_i[r] M[r][c] = 0.
        for c in 0..mcols {
            let mut re = vec![0.0; unknowns];
            let mut im = vec![0.0; unknowns];
            let mut pw = C64::ONE;
            for i in 0..=k {
                for r in 0..pe {
                    let v = pw * mv[r][c];
                    re[i * pe + r] = v.re;
                    im[i * pe + r] = v.im;
                }
                pw = pw * sigma;
            }
            rows.push(re);
            rows.push(im);
        }
    }
    let t = Mat::from_fn(rows.len(), unknowns, |i, j| rows[i][j]);
    // No SVD (non-finite samples): no basis, and a margin of 0 (inconclusive).
    let Some((_, sv, v)) = crate::numerics::linalg::full_svd(t.as_ref()) else {
        return (Mat::zeros(unknowns, 0), 0.0);
    };
    let s1 = sv.first().copied().unwrap_or(0.0);
    let thr = 1e-12 * s1;
    let rank = sv.iter().filter(|&&x| x > thr).count();
    let above = if rank > 0 {
        sv[rank - 1] / thr
    } else {
        f64::INFINITY
    };
    let below = sv.get(rank).map_or(
        f64::INFINITY,
        |&x| if x > 0.0 { thr / x } else { f64::INFINITY },
    );
    let basis = Mat::from_fn(unknowns, unknowns - rank, |i, j| v[(i, rank + j)]);
    (basis, above.min(below))
}

/// `N(s)` of basis column `col` at a point.
fn n_at(basis: &Mat<f64>, col: usize, k: usize, pe: usize, s: C64, rho: f64) -> Vec<C64> {
    let sigma = C64::new(s.re / rho, s.im / rho);
    let mut out = vec![C64::ZERO; pe];
    let mut pw = C64::ONE;
    for i in 0..=k {
        for (r, o) in out.iter_mut().enumerate() {
            *o = *o + pw * basis[(i * pe + r, col)];
        }
        pw = pw * sigma;
    }
    out
}

/// Whether the channel of fault `j` is zero to rounding at `s`.
fn zero_channel(pl: &RowPlant, j: usize, s: C64) -> bool {
    zero_column(&pl.gf, j, s)
}

/// Whether column `j` of `g` is zero to rounding at `s`: its value against
/// what evaluating `C (sE − A)⁻¹ b_j + d_j` leaves when the exact value is
/// zero (`10³ (n+1) ε (‖C‖ ‖(sE − A)⁻¹ b_j‖ + ‖d_j‖)`).
fn zero_column(g: &DescriptorSystem, j: usize, s: C64) -> bool {
    let n = g.order();
    let mut col = g.clone();
    col.b = g.b.submatrix(0, j, n, 1).to_owned();
    col.d = g.d.submatrix(0, j, g.noutputs(), 1).to_owned();
    col.c = Mat::identity(n, n);
    col.d = Mat::zeros(n, 1);
    let x = col.eval(s).map_or(0.0, |v| {
        v.iter().map(|r| r[0].abs().powi(2)).sum::<f64>().sqrt()
    });
    let dn = (0..g.noutputs())
        .map(|i| g.d[(i, j)].powi(2))
        .sum::<f64>()
        .sqrt();
    let cn = crate::numerics::linalg::norm_fro(g.c.as_ref());
    let val = g.eval(s).map_or(f64::INFINITY, |v| {
        v.iter().map(|r| r[j].abs().powi(2)).sum::<f64>().sqrt()
    });
    val <= 1e3 * (n as f64 + 1.0) * f64::EPSILON * (cn * x + dn)
}

/// The best `|N(s) g_j(s)| / (‖N(s)‖ · size)` of the basis vectors at the
/// points, `size` = `‖g_j(s)‖` (`typical = None`: a cosine, the weak
/// measure) or the channel's typical size (the strong gain of a unit filter
/// on a unit channel); `None` when the channel cannot be evaluated at any point.
fn measure(
    pl: &RowPlant,
    basis: &Mat<f64>,
    k: usize,
    j: usize,
    points: &[C64],
    typical: Option<f64>,
) -> Option<f64> {
    let pe = pl.m.noutputs();
    let mut best: Option<f64> = None;
    for &s in points {
        let Some(g) = pl.gf.eval(s) else { continue };
        let b = best.get_or_insert(0.0);
        if zero_channel(pl, j, s) {
            continue;
        }
        let gj: Vec<C64> = (0..pe).map(|r| g[r][j]).collect();
        let gn = typical.unwrap_or_else(|| gj.iter().map(|x| x.abs().powi(2)).sum::<f64>().sqrt());
        for c in 0..basis.ncols() {
            let nv = n_at(basis, c, k, pe, s, pl.rho);
            let nn = nv.iter().map(|x| x.abs().powi(2)).sum::<f64>().sqrt();
            let dot = (0..pe).fold(C64::ZERO, |a, r| a + nv[r] * gj[r]);
            if nn * gn > 0.0 {
                *b = b.max(dot.abs() / (nn * gn));
            }
        }
    }
    best
}

/// The oracle's least order for `row` of `sys`, searching `k ≤ kmax`: the
/// search on three arcs (radii ρ, 3ρ, ρ/3), the one with the clearest rank
/// decisions taken.
pub fn least_order(
    sys: &DescriptorSystem,
    row: &[bool],
    opts: &FdiOptions,
    kmax: usize,
) -> OracleRow {
    let base = row_plant(sys, row, opts);
    let mut best: Option<OracleRow> = None;
    for f in [1.0, 3.0, 1.0 / 3.0] {
        let pl = RowPlant {
            m: base.m.clone(),
            gf: base.gf.clone(),
            n: base.n,
            rho: base.rho * f,
        };
        let r = search(&pl, sys, opts, kmax);
        if best.as_ref().is_none_or(|b| {
            r.margin.min(1e3 * r.detect_margin) > b.margin.min(1e3 * b.detect_margin)
        }) {
            best = Some(r);
        }
    }
    let mut best = best.expect("three arcs");
    // An explicit stability margin makes the filter cancel the fault
    // channels' poles beyond it: a constraint the oracle does not impose.
    if let Some(m) = opts.smarg {
        let region = crate::numerics::region::Region::new(sys.ts.is_some(), Some(m));
        let gf = crate::numerics::gminreal(&base.gf, &opts.tol).unwrap_or(base.gf);
        let poles = crate::numerics::pencil::system_poles(&gf, &opts.tol).finite_eigenvalues;
        if poles.iter().any(|&z| !region.contains(z, 0.0)) {
            best.conclusive = false;
            best.outside = Some(
                "an explicit stability margin with fault-channel poles beyond it (the cancellation it asks for is not imposed by the oracle)".into(),
            );
        }
    }
    // Approximate synthesis makes the filter cancel the noise channel's
    // poles outside the stability region (R_w must be stable): a constraint
    // the oracle does not impose either.
    let w = super::group_ranges(&sys.groups)[3].clone();
    if opts.approximate && !w.is_empty() {
        let gw = super::select_inputs(
            sys,
            &w.collect::<Vec<_>>(),
            crate::numerics::InputGroups::default(),
        );
        let gw = crate::numerics::gminreal(&gw, &opts.tol).unwrap_or(gw);
        let region = crate::numerics::region::Region::new(sys.ts.is_some(), opts.smarg);
        let poles = crate::numerics::pencil::system_poles(&gw, &opts.tol).finite_eigenvalues;
        if poles.iter().any(|&z| !region.contains(z, 0.0)) {
            best.conclusive = false;
            best.outside = Some(
                "approximate synthesis with noise-channel poles outside the stability region (the cancellation it asks for is not imposed by the oracle)".into(),
            );
        }
    }
    best
}

fn search(pl: &RowPlant, sys: &DescriptorSystem, opts: &FdiOptions, kmax: usize) -> OracleRow {
    let pe = pl.m.noutputs();
    let mf = pl.gf.ninputs();
    // The normal-rank deficiency from two generic points.
    let q = [C64::new(0.37, 0.81), C64::new(1.3, -0.45)]
        .iter()
        .filter_map(|&z| pl.m.eval(z * pl.rho))
        .map(|v| {
            if pl.m.ninputs() == 0 {
                return pe;
            }
            let emb = Mat::from_fn(2 * pe, 2 * v[0].len(), |i, j| {
                let (ii, jj) = (i % pe, j % v[0].len());
                let z = v[ii][jj];
                match (i < pe, j < v[0].len()) {
                    (true, true) | (false, false) => z.re,
                    (true, false) => -z.im,
                    (false, true) => z.im,
                }
            });
            let sv = crate::numerics::linalg::singular_values(emb.as_ref());
            let s1 = sv.first().copied().unwrap_or(0.0);
            pe - sv.iter().filter(|&&x| x > 1e-9 * s1).count() / 2
        })
        .min()
        .unwrap_or(pe);
    let weak_points = [C64::new(0.6, 0.3) * pl.rho, C64::new(0.2, 1.7) * pl.rho];
    let strong_points: Vec<C64> = opts
        .fd_freq
        .iter()
        .map(|&w| crate::numerics::region::frequency_point(w, sys.ts))
        .collect();
    let mut out = OracleRow {
        q,
        degrees: Vec::new(),
        least_order: None,
        margin: f64::INFINITY,
        detect_margin: f64::INFINITY,
        conclusive: true,
        outside: None,
    };
    let mut prev_dim = 0;
    let mut prev_count = 0;
    for k in 0..=kmax {
        let (basis, margin) = nullspace_k(pl, k);
        out.margin = out.margin.min(margin);
        let dim = basis.ncols();
        let count = dim.saturating_sub(prev_dim);
        out.degrees
            .extend(std::iter::repeat_n(k, count.saturating_sub(prev_count)));
        prev_count = prev_count.max(count);
        prev_dim = dim;
        if dim > 0 {
            // Each fault's measure at the weak points, then at each strong
            // test frequency (a pole of the channel there is undecidable
            // here). The decision's distance from FDtol enters the margin:
            // all faults' when every one is seen, else the clearest unseen one's.
            let mut ratios: Vec<f64> = Vec::new();
            for j in 0..mf {
                let typical = weak_points
                    .iter()
                    .filter_map(|&z| pl.gf.eval(z))
                    .map(|g| g.iter().map(|r| r[j].abs().powi(2)).sum::<f64>().sqrt())
                    .fold(0.0, f64::max);
                let mut r = match measure(pl, &basis, k, j, &weak_points, None) {
                    None => {
                        out.conclusive = false;
                        out.outside =
                            Some("a fault channel not measurable at the oracle's points".into());
                        0.0
                    }
                    Some(v) => v / opts.fd_tol,
                };
                for &z in &strong_points {
                    match measure(pl, &basis, k, j, &[z], Some(typical)) {
                        None => {
                            out.conclusive = false;
                            out.outside =
                                Some("strong detection at a pole of the fault channel".into());
                            r = 0.0;
                        }
                        Some(v) => r = r.min(v / opts.fd_gain_tol),
                    }
                }
                ratios.push(r);
            }
            let all = ratios.iter().all(|&r| r > 1.0);
            let m = if all {
                ratios.iter().copied().fold(f64::INFINITY, f64::min)
            } else {
                ratios
                    .iter()
                    .filter(|&&r| r <= 1.0)
                    .map(|&r| if r > 0.0 { 1.0 / r } else { f64::INFINITY })
                    .fold(0.0, f64::max)
            };
            out.detect_margin = out.detect_margin.min(m);
            if all {
                out.least_order = Some(k);
                break;
            }
        }
        if count >= q {
            break;
        }
    }
    out
}
