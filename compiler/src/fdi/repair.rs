//! Repair before reject: a filter whose own poles, or the poles of its
//! internal form `R`, lie outside the stability region (`stability_margin`,
//! or plain stability) is updated by a scalar left coprime factor
//!
//! ```text
//! Q ← M Q,   R ← M R,   M(λ) = Π_i (λ − p_i) / (λ − σ),
//! ```
//!
//! over the offending poles `p_i` (complex pairs as one real quadratic
//! factor) with `σ` the stability degree (`stability_degree`, else the
//! margin, else Varga's default −0.05 or 0.95), the dual of the recursive
//! coprime factorization of Varga's `glcf` for a row vector. `M` is stable
//! and biproper with its zeros at the offending poles: it keeps every
//! decoupling (`M R_u = 0`), every structure (no zero of `M` is on the
//! boundary or at a strong-detection frequency once the offending poles are
//! off it) and cancels the offending poles of `Q` and of `R` — those of `R`
//! that come from the plant too (a noise pole inside the margin). The
//! updated filter is normalized as the original was (its DC gain, its
//! `‖R_f‖∞−`, or `‖R_w‖∞ = 1` for an approximate design) and verified
//! again by the caller.
//!
//! Reference: A. Varga, *Solving Fault Diagnosis Problems*, Springer 2017,
//! §9.2.5 (coprime factorizations), Procedures EFD/AFD (the last step).

use super::synthesis::Filter;
use super::FdiOptions;
use crate::numerics::complex::C64;
use crate::numerics::error::NumError;
use crate::numerics::ops::series;
use crate::numerics::region::Region;
use crate::numerics::DescriptorSystem;
use faer::Mat;

/// What a repair did, for the report.
#[derive(Clone, Debug, serde::Serialize)]
pub struct RepairReport {
    /// The poles moved (of `Q` or of `R`).
    pub moved: Vec<C64>,
    /// Where they went.
    pub to: f64,
    /// The order added to `Q` (poles of `R` from the plant that `M` cancels).
    pub added_order: usize,
}

/// One real factor `(λ² + n1 λ + n0)/(λ − σ)²` or `(λ − p)/(λ − σ)`, `m`
/// outputs (the factor times `I_m`).
fn factor(p: C64, sigma: f64, m: usize, ts: Option<f64>) -> DescriptorSystem {
    let (a, b, c, d) = if p.im.abs() == 0.0 {
        // (λ − p)/(λ − σ) = 1 + (σ − p)/(λ − σ)
        (
            Mat::from_fn(1, 1, |_, _| sigma),
            Mat::from_fn(1, 1, |_, _| 1.0),
            Mat::from_fn(1, 1, |_, _| sigma - p.re),
            Mat::from_fn(1, 1, |_, _| 1.0),
        )
    } else {
        // n(λ) = λ² − 2 Re p λ + |p|², d(λ) = λ² − 2σλ + σ²:
        // 1 + ((n1 − d1) λ + (n0 − d0)) / d(λ), companion form.
        let (n1, n0) = (-2.0 * p.re, p.re * p.re + p.im * p.im);
        let (d1, d0) = (-2.0 * sigma, sigma * sigma);
        let a = [[0.0, 1.0], [-d0, -d1]];
        (
            Mat::from_fn(2, 2, |i, j| a[i][j]),
            Mat::from_fn(2, 1, |i, _| if i == 1 { 1.0 } else { 0.0 }),
            Mat::from_fn(1, 2, |_, j| if j == 0 { n0 - d0 } else { n1 - d1 }),
            Mat::from_fn(1, 1, |_, _| 1.0),
        )
    };
    let k = a.nrows();
    // The factor times I_m: block diagonal copies.
    let n = k * m;
    let mut s = DescriptorSystem::standard(
        Mat::from_fn(n, n, |i, j| {
            if i / k == j / k {
                a[(i % k, j % k)]
            } else {
                0.0
            }
        }),
        Mat::from_fn(n, m, |i, j| if i / k == j { b[(i % k, 0)] } else { 0.0 }),
        Mat::from_fn(m, n, |i, j| if j / k == i { c[(0, j % k)] } else { 0.0 }),
        Mat::from_fn(m, m, |i, j| if i == j { d[(0, 0)] } else { 0.0 }),
    );
    s.ts = ts;
    s
}

/// The value of `M` at `λ` (scalar).
fn factor_value(poles: &[C64], sigma: f64, lambda: C64) -> C64 {
    poles.iter().fold(C64::ONE, |acc, &p| {
        if p.im.abs() == 0.0 {
            acc * (lambda - C64::real(p.re)) / (lambda - C64::real(sigma))
        } else {
            let conj = C64::new(p.re, -p.im);
            acc * (lambda - p) * (lambda - conj)
                / ((lambda - C64::real(sigma)) * (lambda - C64::real(sigma)))
        }
    })
}

/// The poles outside `region` (one of each conjugate pair, with
/// multiplicity), of `q` and of `r` merged: a pole of both counted once.
fn offending(
    q: &DescriptorSystem,
    r: &DescriptorSystem,
    region: &Region,
    opts: &FdiOptions,
) -> (Vec<C64>, usize) {
    let slack = super::verify::STABILITY_SLACK;
    // A pole offends when the mean of its cluster (a computed multiple
    // pole, as verification judges it) does.
    let bad = |s: &DescriptorSystem| -> Vec<C64> {
        let all = crate::numerics::pencil::system_poles(s, &opts.tol).finite_eigenvalues;
        let means = super::verify::cluster_means(&all);
        let mean_of = |z: C64| {
            means
                .iter()
                .copied()
                .min_by(|a, b| (*a - z).abs().total_cmp(&(*b - z).abs()))
                .unwrap_or(z)
        };
        all.iter()
            .copied()
            .filter(|&z| !region.contains(mean_of(z), slack) && z.im >= 0.0)
            .map(|z| {
                if z.im.abs() <= 1e-10 * z.abs().max(1.0) {
                    C64::real(z.re)
                } else {
                    z
                }
            })
            .collect()
    };
    let mut out = bad(q);
    let mut from_q: Vec<C64> = out.clone();
    let mut added = 0;
    for z in bad(r) {
        let near = |w: &C64| (*w - z).abs() <= super::verify::CLUSTER_RADIUS * z.abs().max(1.0);
        if let Some(k) = from_q.iter().position(near) {
            from_q.remove(k);
        } else {
            out.push(z);
            added += if z.im == 0.0 { 1 } else { 2 };
        }
    }
    (out, added)
}

/// The filter with its offending poles moved (module docs), `Ok(None)` when
/// none offends.
pub fn repaired(
    f: &Filter,
    ts: Option<f64>,
    opts: &FdiOptions,
) -> Result<Option<(Filter, RepairReport)>, NumError> {
    let region = Region::new(ts.is_some(), opts.smarg);
    let (poles, added) = offending(&f.q, &f.r, &region, opts);
    if poles.is_empty() {
        return Ok(None);
    }
    let sigma = opts.sdeg.map_or(
        opts.smarg
            .unwrap_or(if ts.is_some() { 0.95 } else { -0.05 }),
        |s| match opts.smarg {
            Some(m) if !region.contains(C64::real(s), 0.0) => m,
            _ => s,
        },
    );
    if !region.contains(C64::real(sigma), 0.0) {
        return Err(NumError::Undefined(format!(
            "the poles cannot be moved: the stability degree {sigma} is outside the margin"
        )));
    }
    let nr = f.q.noutputs();
    let mut m: Option<DescriptorSystem> = None;
    for &p in &poles {
        let fk = factor(p, sigma, nr, ts);
        m = Some(match m {
            None => fk,
            Some(prev) => series(&prev, &fk)?,
        });
    }
    let m = m.expect("at least one offending pole");
    let q = super::internal::internal_form(&f.q, &m, opts)?;
    let r = super::internal::internal_form(&f.r, &m, opts)?;
    if q.order() > f.q.order() + added {
        return Err(NumError::Undefined(
            "the coprime factor did not cancel the offending poles (the minimal realization kept them)".into(),
        ));
    }
    // Normalized as before.
    let mf = f.structure.len();
    let mw = f.r.ninputs().saturating_sub(mf);
    let at_one = if ts.is_some() { C64::ONE } else { C64::ZERO };
    let k = if f.approximate.is_some() && mw > 0 {
        let rw = super::select_inputs(&r, &(mf..mf + mw).collect::<Vec<_>>(), Default::default());
        let (nw, _) = crate::numerics::norms::hinf_norm(&rw, None, &opts.tol)?;
        if nw > 0.0 && nw.is_finite() {
            1.0 / nw
        } else {
            1.0
        }
    } else if f.normalization.starts_with("dc-gain") {
        let v = factor_value(&poles, sigma, at_one);
        if v.abs() > 0.0 {
            1.0 / v.re
        } else {
            1.0
        }
    } else {
        // ‖R_f‖∞− over the row's faults, as before.
        let row: Vec<usize> = (0..mf).filter(|&j| f.structure[j]).collect();
        let hm = |s: &DescriptorSystem| -> Result<f64, NumError> {
            let mut lo = f64::INFINITY;
            for &j in &row {
                let c = super::select_inputs(s, &[j], Default::default());
                lo = lo.min(crate::numerics::norms::hinf_norm(&c, None, &opts.tol)?.0);
            }
            Ok(lo)
        };
        let (before, after) = (hm(&f.r)?, hm(&r)?);
        if after > 0.0 && after.is_finite() && before.is_finite() {
            before / after
        } else {
            1.0
        }
    };
    let scale = |mut s: DescriptorSystem| {
        s.c = Mat::from_fn(s.c.nrows(), s.c.ncols(), |i, j| k * s.c[(i, j)]);
        s.d = Mat::from_fn(s.d.nrows(), s.d.ncols(), |i, j| k * s.d[(i, j)]);
        s
    };
    let (mut q, mut r) = (scale(q), scale(r));
    q.input_names = f.q.input_names.clone();
    q.output_names = f.q.output_names.clone();
    q.groups = f.q.groups;
    r.input_names = f.r.input_names.clone();
    r.output_names = f.r.output_names.clone();
    r.groups = f.r.groups;
    let mut g = f.clone();
    g.poles = crate::numerics::pencil::system_poles(&q, &opts.tol).finite_eigenvalues;
    g.order = q.order();
    g.scale *= k;
    g.q = q;
    g.r = r;
    let report = RepairReport {
        moved: poles
            .iter()
            .flat_map(|&p| {
                if p.im == 0.0 {
                    vec![p]
                } else {
                    vec![p, C64::new(p.re, -p.im)]
                }
            })
            .collect(),
        to: sigma,
        added_order: g.order.saturating_sub(f.order),
    };
    Ok(Some((g, report)))
}
