//! Exact model matching of a dynamic reference (`match BLOCK;` without
//! `approximate`, Varga's EMMP with `M_r(s)`): residual `i` decouples the
//! controls and disturbances and has the fault response
//! `R_f,i(s) = m_i(s) M_r,i(s)`, a scalar transfer function times the
//! reference row (the diagonal of Varga's `M`).
//!
//! Method: `R_f,i` is parallel to `M_r,i(s)` exactly when it annihilates
//! the right nullspace of `M_r,i(s)`, spanned (where the pivot entry
//! `m_p ≠ 0`, the entry of largest size) by the rational directions
//! `n_j(s) = m_p(s) e_j − m_j(s) e_p`, `j ≠ p`. Those directions join the
//! disturbances: the plant's fault inputs are driven through the prefilter
//! `f = Σ_j n_j(s) d'_j + e_p f_p` (a realization of the reference's columns
//! per direction), so the row is an exact problem on the augmented plant —
//! least order, poles and verification as any other — and the remaining
//! fault input `f_p` is the one the residual sees. Constant references are
//! the special case [`emmsyn`] handles with constant directions (here too).

use super::synthesis::{efdisyn, fault_noise_channels, match_at, Filter, MatchReport};
use super::{group_ranges, select_inputs, FdiOptions};
use crate::numerics::complex::C64;
use crate::numerics::error::NumError;
use crate::numerics::ops::series;
use crate::numerics::region::frequency_point;
use crate::numerics::{DescriptorSystem, InputGroups};
use faer::Mat;

/// One residual per reference row (each a system with one output and one
/// input per fault of `sys`); `block` names the reference in the report.
pub fn emmsyn_dynamic(
    sys: &DescriptorSystem,
    refs: &[DescriptorSystem],
    block: &str,
    opts: &FdiOptions,
) -> Vec<Result<Filter, NumError>> {
    refs.iter()
        .enumerate()
        .map(|(i, m)| {
            row(sys, m, block, i, opts)
                .map_err(|e| NumError::Undefined(format!("matching row {} of {block}: {e}", i + 1)))
        })
        .collect()
}

/// The prefilter's fault part for the reference row `m` (`1 × mf`) and the
/// pivot `p`: inputs `[d'_1 … d'_{mf−1}, f_p]`, outputs the plant's `mf`
/// fault inputs; one copy of the reference per direction (its pivot column
/// into `f_j`) and one for `f_p` (minus the other columns, plus `f_p`).
fn direction_prefilter(m: &DescriptorSystem, p: usize) -> DescriptorSystem {
    let mf = m.ninputs();
    let others: Vec<usize> = (0..mf).filter(|&j| j != p).collect();
    let (nr, nd) = (m.order(), others.len());
    let n = nr * (nd + 1);
    let e = m.e.as_ref();
    let block = |i: usize| i / nr.max(1);
    let a = Mat::from_fn(n, n, |r, c| {
        if nr > 0 && block(r) == block(c) {
            m.a[(r % nr, c % nr)]
        } else {
            0.0
        }
    });
    let e_full = e.map(|e| {
        Mat::from_fn(n, n, |r, c| {
            if nr > 0 && block(r) == block(c) {
                e[(r % nr, c % nr)]
            } else {
                0.0
            }
        })
    });
    // Inputs: d'_k (k < nd), then f_p.
    let b = Mat::from_fn(n, nd + 1, |r, c| {
        let (blk, i) = (block(r), r % nr.max(1));
        if c == nd {
            0.0
        } else if blk == c {
            m.b[(i, p)]
        } else if blk == nd {
            m.b[(i, others[c])]
        } else {
            0.0
        }
    });
    // Outputs: the plant's fault inputs in order.
    let c = Mat::from_fn(mf, n, |o, s| {
        let (blk, i) = (block(s), s % nr.max(1));
        if o == p {
            if blk == nd {
                -m.c[(0, i)]
            } else {
                0.0
            }
        } else {
            let k = others
                .iter()
                .position(|&j| j == o)
                .expect("an other column");
            if blk == k {
                m.c[(0, i)]
            } else {
                0.0
            }
        }
    });
    let d = Mat::from_fn(mf, nd + 1, |o, cc| {
        if o == p {
            if cc == nd {
                1.0
            } else {
                -m.d[(0, others[cc])]
            }
        } else {
            let k = others
                .iter()
                .position(|&j| j == o)
                .expect("an other column");
            if cc == k {
                m.d[(0, p)]
            } else {
                0.0
            }
        }
    });
    let mut out = DescriptorSystem::standard(a, b, c, d);
    out.e = e_full;
    out.ts = m.ts;
    out
}

fn row(
    sys: &DescriptorSystem,
    m: &DescriptorSystem,
    block: &str,
    i: usize,
    opts: &FdiOptions,
) -> Result<Filter, NumError> {
    let [u, d, f, w, a] = group_ranges(&sys.groups);
    let mf = f.len();
    if m.noutputs() != 1 || m.ninputs() != mf {
        return Err(NumError::Dimension(format!(
            "a row of the reference has {} outputs and {} inputs, the model {mf} faults",
            m.noutputs(),
            m.ninputs()
        )));
    }
    // The pivot: the entry of largest size at two probe points.
    let probes = [C64::new(0.0, 1.234_567), C64::new(0.765_432, 0.0)];
    let (p, _) =
        pivot(m, &probes).ok_or_else(|| NumError::Undefined("the reference row is zero".into()))?;
    // The augmented plant: [u, d, d', f_p, w, a] through the prefilter.
    let pre_f = direction_prefilter(m, p);
    let (nu, nd, nw, na) = (u.len(), d.len(), w.len(), a.len());
    let nin = nu + nd + mf + nw + na;
    let (npf, nfo) = (pre_f.order(), pre_f.ninputs());
    let pass = |j: usize| -> Option<usize> {
        // Plant input j fed straight through from prefilter input…
        if j < nu + nd {
            Some(j)
        } else if j >= f.end {
            Some(j - f.end + nu + nd + nfo)
        } else {
            None
        }
    };
    let nin_pre = nu + nd + nfo + nw + na;
    let mut phi = DescriptorSystem::standard(
        pre_f.a.clone(),
        Mat::from_fn(npf, nin_pre, |r, c| {
            if c >= nu + nd && c < nu + nd + nfo {
                pre_f.b[(r, c - nu - nd)]
            } else {
                0.0
            }
        }),
        Mat::from_fn(nin, npf, |o, s| {
            if f.contains(&o) {
                pre_f.c[(o - f.start, s)]
            } else {
                0.0
            }
        }),
        Mat::from_fn(nin, nin_pre, |o, c| {
            if f.contains(&o) {
                if c >= nu + nd && c < nu + nd + nfo {
                    pre_f.d[(o - f.start, c - nu - nd)]
                } else {
                    0.0
                }
            } else if pass(o) == Some(c) {
                1.0
            } else {
                0.0
            }
        }),
    );
    phi.e = pre_f.e.clone();
    phi.ts = sys.ts;
    phi.input_names = (0..nin_pre).map(|k| format!("v{k}")).collect();
    phi.output_names = sys.input_names.clone();
    let mut aug = series(&phi, sys)?;
    let mut names: Vec<String> = sys.input_names[..nu + nd].to_vec();
    names.extend((1..nfo).map(|k| format!("{block} row {} null direction {k}", i + 1)));
    names.push(sys.input_names[f.start + p].clone());
    names.extend(sys.input_names[f.end..].iter().cloned());
    aug.input_names = names;
    aug.output_names = sys.output_names.clone();
    aug.groups = InputGroups {
        controls: nu,
        disturbances: nd + nfo - 1,
        faults: 1,
        noise: nw,
        aux: na,
    };
    let flt = efdisyn(&aug, &[vec![true]], opts).pop().expect("one row")?;
    let ge_fw = fault_noise_channels(sys, opts);
    let (mut flt, unit) = on_the_model(sys, &ge_fw, flt, m, opts)?;
    // m(jω) = R_f M_rᴴ / ‖M_r‖² and the error of R_f against m M_r.
    let g = grid_match(&flt.r, mf, &super::freq::grid(sys, opts), sys.ts, |z| {
        m.eval(z).map(|mv| (mv[0].clone(), mv[0].clone()))
    });
    let at0 = |g: &DescriptorSystem| g.eval(frequency_point(0.0, sys.ts));
    let m_dc = match (at0(&flt.r), at0(m)) {
        (Some(v), Some(mv)) => match_at(&v[0][..mf], &mv[0]).map_or(f64::NAN, |(x, _)| x.re),
        _ => f64::NAN,
    };
    let dc = crate::numerics::ops::dc_gain_entries(m, &opts.tol);
    flt.matching = Some(MatchReport {
        reference: (0..mf).map(|j| dc[(0, j)]).collect(),
        error: g.error(),
        m_dc,
        m_peak: g.m_peak,
        grid_gamma: None,
        norm: None,
        update: None,
        solver: None,
        basis: Some(format!(
            "exact, the reference {block} row {} (dynamic)",
            i + 1
        )),
        unit: Some(unit),
        reference_error: (g.ref_size > 0.0).then(|| g.ref_err / g.ref_size),
    });
    Ok(flt)
}

/// The pivot of a reference row `m` (`1 × mf`): the entry of largest size
/// over the probe points, with every entry's size; `None` for a zero row.
fn pivot(m: &DescriptorSystem, probes: &[C64]) -> Option<(usize, Vec<f64>)> {
    let size: Vec<f64> = (0..m.ninputs())
        .map(|j| {
            probes
                .iter()
                .filter_map(|&z| m.eval(z))
                .map(|v| v[0][j].abs())
                .fold(0.0, f64::max)
        })
        .collect();
    (0..size.len())
        .max_by(|&x, &y| size[x].total_cmp(&size[y]))
        .filter(|&j| size[j] > 0.0 && size[j].is_finite())
        .map(|p| (p, size))
}

/// Exact matching with `M = 1` (Varga's EMMP as posed): given a filter with
/// `R_f = m(s) M_r` (`m` scalar), the filter `Q₁ = m⁻¹ Q` has `R_f = M_r`
/// exactly. `m = R_f,p / M_r,p` on the pivot `p` (the reference's largest
/// entry), so `Q₁ = M_r,p · R_f,p⁻¹ · Q` on a minimal realization: its
/// poles are the zeros of `m` (the poles of `Q` cancel against those of
/// `R_f,p`). Taken when the specification places no poles of its own,
/// `R_f,p` is biproper, `Q₁` is proper with every pole in the stability
/// region (`stability_degree`, else `stability_margin`, else stable), is
/// no larger than `Q`, and decouples and matches at test points; otherwise
/// `Ok(Err(reason))` (the filter keeps its factor `m`). `ge_fw`:
/// the plant's fault and noise channels ([`fault_noise_channels`]).
pub fn unit_factor(
    sys: &DescriptorSystem,
    ge_fw: &DescriptorSystem,
    flt: &Filter,
    reference: &DescriptorSystem,
    opts: &FdiOptions,
) -> Result<Result<Filter, String>, NumError> {
    use crate::numerics::realization::{gminreal, gss2ss};
    let mf = reference.ninputs();
    if !opts.poles.is_empty() {
        return Ok(Err("the specification places the poles".into()));
    }
    let probes = crate::numerics::region::spiral_points_off_poles(&flt.poles, sys.ts);
    let Some((p, size)) = pivot(reference, &probes) else {
        return Ok(Err("the reference row is zero".into()));
    };
    // Already R_f = M_r (to 1e-8 of the reference's size): M = 1 as is.
    let scale = size.iter().fold(0.0f64, |a, &x| a.max(x));
    let matches = |r: &DescriptorSystem, at: &[C64]| -> Result<(), String> {
        for &z in at {
            let (Some(v), Some(mv)) = (r.eval(z), reference.eval(z)) else {
                continue;
            };
            let err = (0..mf)
                .map(|j| (v[0][j] - mv[0][j]).abs())
                .fold(0.0, f64::max);
            if err.is_nan() || err > 1e-8 * scale {
                return Err(format!(
                    "the filter with M = 1 misses the reference by {err:.1e} (relative {:.1e})",
                    err / scale
                ));
            }
        }
        Ok(())
    };
    if matches(&flt.r, &probes).is_ok() {
        let mut out = flt.clone();
        out.normalization = "matching with M = 1 (R_f = M_r)".into();
        return Ok(Ok(out));
    }
    // R_f,p⁻¹ as a descriptor system (proper or not): the states
    // `[x; v]` with `E x' = A x + B v`, `0 = C x + D v − r`, output `v`.
    let rfp = super::select_inputs(&flt.r, &[p], InputGroups::default());
    let n = rfp.order();
    let e = rfp.e_matrix();
    let mut inv = DescriptorSystem::standard(
        Mat::from_fn(n + 1, n + 1, |i, j| match (i < n, j < n) {
            (true, true) => rfp.a[(i, j)],
            (true, false) => rfp.b[(i, 0)],
            (false, true) => rfp.c[(0, j)],
            (false, false) => rfp.d[(0, 0)],
        }),
        Mat::from_fn(n + 1, 1, |i, _| if i == n { -1.0 } else { 0.0 }),
        Mat::from_fn(1, n + 1, |_, j| if j == n { 1.0 } else { 0.0 }),
        Mat::zeros(1, 1),
    );
    inv.e = Some(Mat::from_fn(n + 1, n + 1, |i, j| {
        if i < n && j < n {
            e[(i, j)]
        } else {
            0.0
        }
    }));
    inv.ts = sys.ts;
    let mp = super::select_inputs(reference, &[p], InputGroups::default());
    let mut q1 = series(&series(&flt.q, &inv)?, &mp)?;
    q1.input_names = flt.q.input_names.clone();
    q1.output_names = flt.q.output_names.clone();
    let Ok(q1) = gminreal(&q1, &opts.tol).and_then(|g| gss2ss(&g, &opts.tol)) else {
        return Ok(Err(
            "m(s) is strictly proper: M = 1 would need an improper filter".into(),
        ));
    };
    if q1.order() > flt.q.order() {
        return Ok(Err(format!(
            "M = 1 needs order {} (the filter has {})",
            q1.order(),
            flt.q.order()
        )));
    }
    let poles = crate::numerics::pencil::system_poles(&q1, &opts.tol).finite_eigenvalues;
    let region = crate::numerics::region::Region::new(sys.ts.is_some(), opts.sdeg.or(opts.smarg));
    if let Some(z) = poles.iter().find(|z| !region.contains(**z, 1e-6)) {
        return Ok(Err(format!(
            "m(s) has a zero at {} outside the stability region: M = 1 would put a pole there",
            super::fmt_pole_short(*z)
        )));
    }
    let r1 = super::internal::internal_form(ge_fw, &q1, opts)?;
    // R_f = M_r at test points.
    let at = crate::numerics::region::spiral_points_off_poles(&poles, sys.ts);
    if let Err(why) = matches(&r1, &at) {
        return Ok(Err(why));
    }
    let mut out = flt.clone();
    out.structure = super::spec::filter_weak_structure(&q1, sys, opts);
    out.order = q1.order();
    out.poles = poles;
    out.q = q1;
    out.r = r1;
    out.normalization = "matching with M = 1 (R_f = M_r)".into();
    out.scale = 1.0;
    Ok(Ok(out))
}

/// A matching filter designed on the augmented plant, re-expressed on
/// `sys`: its internal form and structure over the model's own faults,
/// then `M = 1` where an exact stable proper solution exists
/// ([`unit_factor`]; else the filter keeps its factor and the reason).
fn on_the_model(
    sys: &DescriptorSystem,
    ge_fw: &DescriptorSystem,
    mut flt: Filter,
    reference: &DescriptorSystem,
    opts: &FdiOptions,
) -> Result<(Filter, Result<(), String>), NumError> {
    flt.r = super::internal::internal_form(ge_fw, &flt.q, opts)?;
    flt.structure = super::spec::filter_weak_structure(&flt.q, sys, opts);
    Ok(match unit_factor(sys, ge_fw, &flt, reference, opts)? {
        Ok(unit) => (unit, Ok(())),
        Err(why) => (flt, Err(why)),
    })
}

/// An exact match measured on a frequency grid: `reference(z)` gives the
/// reference row `M_r,i(z)` and the direction `R_f` is matched along (the
/// row itself, or its normalized constant); at each point
/// `m = R_f dirᴴ / ‖dir‖²` ([`match_at`]).
struct GridMatch {
    /// `max ‖R_f − m dir‖` and `max ‖R_f‖`.
    err: f64,
    peak: f64,
    /// `max |m|`.
    m_peak: f64,
    /// `max ‖R_f − M_r,i‖` and `max ‖M_r,i‖`.
    ref_err: f64,
    ref_size: f64,
}

impl GridMatch {
    /// The relative matching error `max ‖R_f − m dir‖ / max ‖R_f‖`.
    fn error(&self) -> f64 {
        if self.peak > 0.0 {
            self.err / self.peak
        } else {
            f64::NAN
        }
    }
}

fn grid_match(
    r: &DescriptorSystem,
    mf: usize,
    freqs: &[f64],
    ts: Option<f64>,
    reference: impl Fn(C64) -> Option<(Vec<C64>, Vec<C64>)>,
) -> GridMatch {
    let norm = |v: &[C64]| v.iter().map(|x| x.abs().powi(2)).sum::<f64>().sqrt();
    let mut g = GridMatch {
        err: 0.0,
        peak: 0.0,
        m_peak: 0.0,
        ref_err: 0.0,
        ref_size: 0.0,
    };
    for &om in freqs {
        let z = frequency_point(om, ts);
        let (Some(v), Some((mr, dir))) = (r.eval(z), reference(z)) else {
            continue;
        };
        let rf = &v[0][..mf];
        let diff: Vec<C64> = rf.iter().zip(&mr).map(|(x, y)| *x - *y).collect();
        g.ref_err = g.ref_err.max(norm(&diff));
        g.ref_size = g.ref_size.max(norm(&mr));
        let Some((mi, e)) = match_at(rf, &dir) else {
            continue;
        };
        g.err = g.err.max(e);
        g.peak = g.peak.max(norm(rf));
        g.m_peak = g.m_peak.max(mi.abs());
    }
    g
}

/// An orthonormal basis of `{v : m·v = 0}` (Gram–Schmidt on the unit vectors).
fn null_basis(m: &[f64]) -> Vec<Vec<f64>> {
    let n2: f64 = m.iter().map(|x| x * x).sum();
    let mut out: Vec<Vec<f64>> = Vec::new();
    for k in 0..m.len() {
        let mut v: Vec<f64> = (0..m.len())
            .map(|i| if i == k { 1.0 } else { 0.0 })
            .collect();
        let c = m[k] / n2;
        for (x, &mi) in v.iter_mut().zip(m) {
            *x -= c * mi;
        }
        for b in &out {
            let d: f64 = v.iter().zip(b).map(|(a, b)| a * b).sum();
            for (x, &bi) in v.iter_mut().zip(b) {
                *x -= d * bi;
            }
        }
        let nv = v.iter().map(|x| x * x).sum::<f64>().sqrt();
        if nv > 1e-8 {
            out.push(v.into_iter().map(|x| x / nv).collect());
        }
    }
    out
}

/// Exact model matching of a constant reference `M_r` (Varga's EMMP,
/// Procedure EMMS with `M_r` constant, book §5.6): residual `i` decouples
/// the controls and disturbances and has the fault response
/// `R_f,i = m_i(s) M_r,i` with a scalar `m_i` (the diagonal of `M`). For a
/// row `M_r,i`, `R_f,i` is a multiple of it exactly when `R_f,i v = 0` for
/// every `v` with `M_r,i v = 0`: the fault directions `G_f v` join the
/// disturbances and `G_f M_r,iᵀ` is the one fault, an exact detection
/// problem solved by [`efdisyn`] (least order, poles, verification as
/// every filter). The filter is then re-expressed on `sys`: its internal
/// form and structure over the model's own faults, and the matching error.
pub fn emmsyn(
    sys: &DescriptorSystem,
    mr: &[Vec<f64>],
    opts: &FdiOptions,
) -> Vec<Result<Filter, NumError>> {
    let [u, d, f, w, a] = group_ranges(&sys.groups);
    let ge_fw = fault_noise_channels(sys, opts);
    let freqs = super::freq::grid(sys, opts);
    mr.iter()
        .enumerate()
        .map(|(i, m)| {
            // The row's scale is the matched m_i's: normalized to its
            // largest entry (a row of subnormal entries would square to 0).
            let top = m.iter().fold(0.0f64, |a, x| a.max(x.abs()));
            if !(top.is_finite() && top > 0.0) {
                return Err(NumError::Undefined(format!(
                    "row {} of M_r is zero or not finite",
                    i + 1
                )));
            }
            let m: &Vec<f64> = &m.iter().map(|x| x / top).collect();
            let n2: f64 = m.iter().map(|x| x * x).sum();
            let mut dirs: Vec<(String, Vec<f64>)> = null_basis(m)
                .into_iter()
                .enumerate()
                .map(|(k, v)| (format!("M_r row {} null direction {}", i + 1, k + 1), v))
                .collect();
            dirs.push((
                format!("M_r row {}·f", i + 1),
                m.iter().map(|x| x / n2).collect(),
            ));
            // The model with the fault combinations as inputs.
            let combine = |mat: &faer::Mat<f64>, v: &[f64]| -> Vec<f64> {
                (0..mat.nrows())
                    .map(|r| {
                        v.iter()
                            .enumerate()
                            .map(|(k, &c)| c * mat[(r, f.start + k)])
                            .sum()
                    })
                    .collect()
            };
            let keep: Vec<usize> = u.clone().chain(d.clone()).collect();
            let rest: Vec<usize> = w.clone().chain(a.clone()).collect();
            let ncols = keep.len() + dirs.len() + rest.len();
            let mut s = sys.clone();
            let mut names = Vec::with_capacity(ncols);
            let mut bcols: Vec<Vec<f64>> = Vec::with_capacity(ncols);
            let mut dcols: Vec<Vec<f64>> = Vec::with_capacity(ncols);
            let col = |mat: &faer::Mat<f64>, j: usize| {
                (0..mat.nrows()).map(|r| mat[(r, j)]).collect::<Vec<f64>>()
            };
            for &j in &keep {
                names.push(sys.input_names[j].clone());
                bcols.push(col(&sys.b, j));
                dcols.push(col(&sys.d, j));
            }
            for (name, v) in &dirs {
                names.push(name.clone());
                bcols.push(combine(&sys.b, v));
                dcols.push(combine(&sys.d, v));
            }
            for &j in &rest {
                names.push(sys.input_names[j].clone());
                bcols.push(col(&sys.b, j));
                dcols.push(col(&sys.d, j));
            }
            s.b = faer::Mat::from_fn(sys.order(), ncols, |r, c| bcols[c][r]);
            s.d = faer::Mat::from_fn(sys.noutputs(), ncols, |r, c| dcols[c][r]);
            s.input_names = names;
            s.groups = InputGroups {
                controls: u.len(),
                disturbances: d.len() + dirs.len() - 1,
                faults: 1,
                noise: w.len(),
                aux: a.len(),
            };
            let flt = efdisyn(&s, &[vec![true]], opts)
                .pop()
                .expect("one row")
                .map_err(|e| NumError::Undefined(format!("matching row {} of M_r: {e}", i + 1)))?;
            let original: Vec<f64> = m.iter().map(|x| x * top).collect();
            let mut reference = DescriptorSystem::standard(
                faer::Mat::zeros(0, 0),
                faer::Mat::zeros(0, f.len()),
                faer::Mat::zeros(1, 0),
                faer::Mat::from_fn(1, f.len(), |_, j| original[j]),
            );
            reference.ts = sys.ts;
            let (mut flt, unit) = on_the_model(sys, &ge_fw, flt, &reference, opts)?;
            let dir: Vec<C64> = m.iter().map(|&c| C64::real(c)).collect();
            let full: Vec<C64> = original.iter().map(|&c| C64::real(c)).collect();
            let g = grid_match(&flt.r, f.len(), &freqs, sys.ts, |_| {
                Some((full.clone(), dir.clone()))
            });
            let dc = crate::numerics::ops::dc_gain_entries(
                &select_inputs(
                    &flt.r,
                    &(0..f.len()).collect::<Vec<_>>(),
                    InputGroups::default(),
                ),
                &opts.tol,
            );
            let m_dc = (0..f.len()).map(|j| dc[(0, j)] * m[j] / n2).sum();
            flt.matching = Some(MatchReport {
                reference: m.clone(),
                error: g.error(),
                m_dc,
                m_peak: g.m_peak,
                grid_gamma: None,
                norm: None,
                update: None,
                solver: None,
                basis: None,
                unit: Some(unit),
                reference_error: Some(g.ref_err / g.ref_size),
            });
            Ok(flt)
        })
        .collect()
}
