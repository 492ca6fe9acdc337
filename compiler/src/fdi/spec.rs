//! Weak and strong structure matrices of a fault-to-residual system `R_f`.
//!
//! * Weak (`fditspec`): `S_ij = 1` iff the entry `R_f,ij(λ)` is not identically
//!   zero, decided on a minimal realization of the entry: nonzero feedthrough
//!   `|d_ij| > τ`, or a nonzero minimal order when the rank decisions of the
//!   staircase use the absolute tolerance `τ = FDtol·max(1, ‖B‖₁, ‖D‖₁)`
//!   (Varga's `fditspec_`).
//! * Strong (`fdisspec`): `S_ij = 1` iff `|R_f,ij(jω_k)| ≥ FDGainTol` at every
//!   test frequency (discrete: `e^{jω_k Ts}`). A system with poles on the test
//!   frequencies is first stabilized by a left coprime factor (Varga's `stabilize`).

use super::FdiOptions;
use crate::numerics::complex::C64;
use crate::numerics::coprime::{glcf, PoleOptions};
use crate::numerics::error::NumError;
use crate::numerics::linalg::norm1;
use crate::numerics::minreal::minreal;
use crate::numerics::pencil::system_poles;
use crate::numerics::{gss2ss, DescriptorSystem, Tolerances};
use faer::Mat;

/// The weak structure matrix (rows: outputs of `r`, columns: its inputs).
pub fn fditspec(r: &DescriptorSystem, opts: &FdiOptions) -> Result<Vec<Vec<bool>>, NumError> {
    let s = balanced_rows(&gss2ss(r, &opts.tol)?);
    let (n, m, p) = (s.order(), s.ninputs(), s.noutputs());
    // Varga's scaling of FDtol: relative to max(1, ‖B‖₁, ‖D‖₁).
    let thr = opts.fd_tol * norm1(s.b.as_ref()).max(norm1(s.d.as_ref())).max(1.0);
    let tol = Tolerances {
        atol_abcd: thr,
        ..opts.tol
    };
    let mut out = vec![vec![false; m]; p];
    for j in 0..m {
        let bj = s.b.submatrix(0, j, n, 1).to_owned();
        for i in 0..p {
            if s.d[(i, j)].abs() > thr {
                out[i][j] = true;
                continue;
            }
            let ci = s.c.submatrix(i, 0, 1, n).to_owned();
            let (ar, _, _) = minreal(&s.a, &bj, &ci, &tol);
            out[i][j] = ar.nrows() > 0;
        }
    }
    Ok(out)
}

/// A diagonal state scaling that equalizes the row norms of `B` with the
/// column norms of `C` (the transfer function is unchanged), then each output
/// scaled to unit size: the threshold `FDtol` then means the same thing for
/// every row of a nullspace basis, whatever the units of the plant (the
/// EMA's realization mixes gains of 1 and 1e5).
fn balanced_rows(s: &DescriptorSystem) -> DescriptorSystem {
    let mut s = s.clone();
    let (n, m, p) = (s.order(), s.ninputs(), s.noutputs());
    for k in 0..n {
        let bk = (0..m)
            .map(|j| s.b[(k, j)] * s.b[(k, j)])
            .sum::<f64>()
            .sqrt();
        let ck = (0..p)
            .map(|i| s.c[(i, k)] * s.c[(i, k)])
            .sum::<f64>()
            .sqrt();
        if bk > 0.0 && ck > 0.0 {
            let t = (ck / bk).sqrt();
            for j in 0..m {
                s.b[(k, j)] *= t;
            }
            for i in 0..p {
                s.c[(i, k)] /= t;
            }
            for j in 0..n {
                s.a[(k, j)] *= t;
                s.a[(j, k)] /= t;
            }
        }
    }
    for i in 0..p {
        let sc = (0..n)
            .map(|k| s.c[(i, k)].abs())
            .chain((0..m).map(|j| s.d[(i, j)].abs()))
            .fold(0.0, f64::max);
        if sc > 0.0 {
            for k in 0..n {
                s.c[(i, k)] /= sc;
            }
            for j in 0..m {
                s.d[(i, j)] /= sc;
            }
        }
    }
    s
}

/// Point of evaluation for a frequency.
fn point(r: &DescriptorSystem, w: f64) -> C64 {
    match r.ts {
        Some(ts) => C64::new((w * ts).cos(), (w * ts).sin()),
        None => C64::new(0.0, w),
    }
}

/// `|R(jω_k)|` per frequency (`gains[k][i][j]`), stabilizing first when a
/// pole lies on a test frequency.
pub fn frequency_gains(
    r: &DescriptorSystem,
    freqs: &[f64],
    opts: &FdiOptions,
) -> Result<Vec<Vec<Vec<f64>>>, NumError> {
    let mut sys = r.clone();
    // Strong detectability is a property of stable filters: a pole on (or
    // beyond) the stability boundary — even one that cancels in R_f — is
    // moved first, so that no pole–zero cancellation at a test frequency
    // can fake a nonzero gain.
    let discrete = sys.ts.is_some();
    let margin = f64::EPSILON.sqrt();
    let poles = system_poles(&sys, &opts.tol).finite_eigenvalues;
    let needs = poles.iter().any(|z| {
        if discrete {
            z.abs() >= 1.0 - margin
        } else {
            z.re >= -margin
        }
    }) || freqs.iter().any(|&w| {
        sys.eval(point(&sys, w))
            .is_none_or(|g| g.iter().flatten().any(|x| !x.abs().is_finite()))
    });
    if needs {
        // A minimal realization first: poles the outputs do not see cannot
        // (and need not) be moved. Then move the offending poles (and any
        // unstable one) into the stability region.
        sys = crate::numerics::gminreal(&sys, &opts.tol)?;
        let poles = system_poles(&sys, &opts.tol).finite_eigenvalues;
        if poles.iter().any(|z| {
            if discrete {
                z.abs() >= 1.0 - margin
            } else {
                z.re >= -margin
            }
        }) {
            let lcf = glcf(
                &sys,
                &PoleOptions {
                    sdeg: opts.sdeg,
                    smarg: opts.smarg,
                    ..Default::default()
                },
                &opts.tol,
            )?;
            sys = lcf.n;
        }
    }
    freqs
        .iter()
        .map(|&w| {
            sys.eval(point(&sys, w))
                .map(|g| {
                    g.iter()
                        .map(|row| row.iter().map(|x| x.abs()).collect())
                        .collect()
                })
                .ok_or_else(|| {
                    NumError::Undefined(format!("R has a pole at ω = {w} that cannot be moved"))
                })
        })
        .collect()
}

/// The strong structure matrix at the test frequencies (all must pass).
pub fn fdisspec(
    r: &DescriptorSystem,
    freqs: &[f64],
    opts: &FdiOptions,
) -> Result<Vec<Vec<bool>>, NumError> {
    let gains = frequency_gains(r, freqs, opts)?;
    let (p, m) = (r.noutputs(), r.ninputs());
    Ok((0..p)
        .map(|i| {
            (0..m)
                .map(|j| gains.iter().all(|g| g[i][j] >= opts.fd_gain_tol))
                .collect()
        })
        .collect())
}

/// Test points for the weak structure: continuous `λ = ω e^{iπ/3}` (right
/// half plane, away from stable poles), discrete `z = 1.1 e^{iθ}`, ω spread
/// logarithmically over the range of the poles.
fn test_points(sys: &DescriptorSystem, opts: &FdiOptions) -> Vec<C64> {
    let k = 12;
    if sys.ts.is_some() {
        return (0..k)
            .map(|i| {
                let th = std::f64::consts::PI * (i as f64 + 0.5) / k as f64;
                C64::new(1.1 * th.cos(), 1.1 * th.sin())
            })
            .collect();
    }
    let (lo, hi) = super::frequency_range(sys, opts);
    let (c, s) = (0.5, 0.75f64.sqrt());
    (0..k)
        .map(|i| {
            let w = lo * (hi / lo).powf(i as f64 / (k - 1) as f64);
            C64::new(c * w, s * w)
        })
        .collect()
}

fn row_norm(v: &[C64]) -> f64 {
    v.iter().map(|x| x.abs() * x.abs()).sum::<f64>().sqrt()
}

/// The weak structure of `R = N·G` from its factors: `S_ij = 1` iff
/// `|N_i(λ) G_j(λ)| > FDtol · ‖N_i(λ)‖ ‖G_j(λ)‖` at one of twelve test
/// points. A structural zero of `R` is an orthogonality of a row of `N` and
/// a column of `G`, which rounding leaves at `ε`-level; a genuine entry is
/// far above. The measure is independent of the scale of the rows of `N`
/// (a nullspace basis has none) and of the columns of `G` (faults in different units).
pub fn weak_structure(
    n: &DescriptorSystem,
    g: &DescriptorSystem,
    opts: &FdiOptions,
) -> Vec<Vec<bool>> {
    let (k, m) = (n.noutputs(), g.ninputs());
    let mut out = vec![vec![false; m]; k];
    let mut pts = test_points(g, opts);
    pts.extend(test_points(n, opts));
    for z in pts {
        let (Some(nz), Some(gz)) = (n.eval(z), g.eval(z)) else {
            continue;
        };
        let gcols: Vec<Vec<C64>> = (0..m).map(|j| gz.iter().map(|r| r[j]).collect()).collect();
        for i in 0..k {
            let ni = row_norm(&nz[i]);
            for j in 0..m {
                let gj = row_norm(&gcols[j]);
                let dot = nz[i]
                    .iter()
                    .zip(&gcols[j])
                    .fold(C64::ZERO, |s, (a, b)| s + *a * *b);
                if dot.abs() > opts.fd_tol * ni * gj {
                    out[i][j] = true;
                }
            }
        }
    }
    out
}

/// The canonical view of a model's fault channels for structure decisions:
/// `[G_f; 0]` with the outputs of `G_e` scaled as in [`super::row`] (so that
/// a change of units changes no decision), its real test points, and the
/// scaling.
struct FaultView {
    gf: DescriptorSystem,
    out_scale: Vec<f64>,
    /// Each fault column's canonical factor (its units undone).
    fault_scale: Vec<f64>,
    points: Vec<f64>,
    /// `G_f` at each test point (`None` at a pole).
    g_at: Vec<Option<Vec<Vec<C64>>>>,
    /// Fault channels that are zero to rounding.
    zero: Vec<bool>,
}

/// A key for a model and options: FNV-1a over the matrices' bits, the
/// sample time, the input groups and the options as serialized.
pub(crate) fn view_key(sys: &DescriptorSystem, opts: &FdiOptions) -> u64 {
    let mut h = crate::fnv::Fnv1a::default();
    let mut eat = |x: u64| h.u64(x);
    let mat = |m: &faer::Mat<f64>, eat: &mut dyn FnMut(u64)| {
        eat(m.nrows() as u64);
        eat(m.ncols() as u64);
        for j in 0..m.ncols() {
            for i in 0..m.nrows() {
                eat(m[(i, j)].to_bits());
            }
        }
    };
    match &sys.e {
        Some(e) => mat(e, &mut eat),
        None => eat(u64::MAX),
    }
    mat(&sys.a, &mut eat);
    mat(&sys.b, &mut eat);
    mat(&sys.c, &mut eat);
    mat(&sys.d, &mut eat);
    eat(sys.ts.map_or(u64::MAX, f64::to_bits));
    let g = sys.groups;
    for k in [g.controls, g.disturbances, g.faults, g.noise, g.aux] {
        eat(k as u64);
    }
    for b in serde_json::to_string(opts).unwrap_or_default().bytes() {
        eat(u64::from(b));
    }
    h.finish()
}

thread_local! {
    static VIEWS: std::cell::RefCell<Vec<(u64, std::rc::Rc<FaultView>)>> =
        const { std::cell::RefCell::new(Vec::new()) };
}

/// Forget the memoized fault views of this thread.
pub(crate) fn clear_views() {
    VIEWS.with(|c| c.borrow_mut().clear());
}

/// [`compute_fault_view`], memoized: every filter of a bank is judged on
/// the same model, whose view (a minimal realization, its design range and
/// test points, `G_f` there) is computed once, not once per filter.
fn fault_view(sys: &DescriptorSystem, opts: &FdiOptions) -> std::rc::Rc<FaultView> {
    use std::rc::Rc;
    let key = view_key(sys, opts);
    if let Some(v) = VIEWS.with(|c| {
        c.borrow()
            .iter()
            .find(|(k, _)| *k == key)
            .map(|(_, v)| v.clone())
    }) {
        return v;
    }
    let v = Rc::new(compute_fault_view(sys, opts));
    VIEWS.with(|c| {
        let mut c = c.borrow_mut();
        if c.len() >= 8 {
            c.remove(0);
        }
        c.push((key, v.clone()));
    });
    v
}

fn compute_fault_view(sys: &DescriptorSystem, opts: &FdiOptions) -> FaultView {
    use super::{extended, group_ranges, select_inputs};
    let s = crate::numerics::gss2ss(sys, &opts.tol).unwrap_or_else(|_| sys.clone());
    let [u, d, f, _, _] = group_ranges(&s.groups);
    let cols: Vec<usize> = u.clone().chain(d.clone()).chain(f.clone()).collect();
    let ext = extended(&select_inputs(
        &s,
        &cols,
        crate::numerics::InputGroups {
            controls: u.len(),
            disturbances: d.len(),
            faults: f.len(),
            ..Default::default()
        },
    ));
    let range = super::row::design_range(&ext, opts);
    let points = super::row::test_points(&ext, range, opts);
    let sampled = super::row::sample(&ext, &points);
    let (out_scale, col_scale) = sampled.canonical_scaling(u.len() + d.len());
    let fc: Vec<usize> = (u.len() + d.len()..cols.len()).collect();
    let fault_scale = fc.iter().map(|&j| col_scale[j]).collect();
    let zero = fc.iter().map(|&j| sampled.zero_cols[j]).collect();
    let gf = select_inputs(
        &ext,
        &fc,
        crate::numerics::InputGroups {
            faults: f.len(),
            ..Default::default()
        },
    );
    let g_at = points.iter().map(|&x| gf.eval(C64::real(x))).collect();
    FaultView {
        gf,
        out_scale,
        fault_scale,
        points,
        g_at,
        zero,
    }
}

/// The weak structure of a scalar filter `q` (inputs `[y; u]` of `sys`)
/// over every fault of `sys`: fault `j` is seen when
/// `max_t |Q(s_t) g_j(s_t)| / (‖Q(s_t)‖ ‖g_j(s_t)‖) ≥ FDtol` at the real test
/// points, in the canonical output scaling (a structural zero leaves
/// `ε`-level residue, a genuine response is far above).
pub fn filter_weak_structure(
    q: &DescriptorSystem,
    sys: &DescriptorSystem,
    opts: &FdiOptions,
) -> Vec<bool> {
    filter_weak_measure(q, sys, opts)
        .iter()
        .map(|&k| k >= opts.fd_tol)
        .collect()
}

/// The measure of [`filter_weak_structure`] per fault.
pub fn filter_weak_measure(
    q: &DescriptorSystem,
    sys: &DescriptorSystem,
    opts: &FdiOptions,
) -> Vec<f64> {
    let v = fault_view(sys, opts);
    let (p, mf) = (v.gf.noutputs(), v.gf.ninputs());
    let mut kap = vec![0.0f64; mf];
    for (&x, gz) in v.points.iter().zip(&v.g_at) {
        let (Some(qz), Some(gz)) = (q.eval(C64::real(x)), gz.as_ref()) else {
            continue;
        };
        // Scaled coordinates: Q S⁻¹ and S g.
        let qs: Vec<f64> = (0..p).map(|i| qz[0][i].re / v.out_scale[i]).collect();
        let qn = qs.iter().map(|x| x * x).sum::<f64>().sqrt();
        for j in 0..mf {
            if v.zero[j] {
                continue;
            }
            let gs: Vec<f64> = (0..p).map(|i| gz[i][j].re * v.out_scale[i]).collect();
            let gn = gs.iter().map(|x| x * x).sum::<f64>().sqrt();
            let dot: f64 = qs.iter().zip(&gs).map(|(a, b)| a * b).sum();
            if qn * gn > 0.0 {
                kap[j] = kap[j].max(dot.abs() / (qn * gn));
            }
        }
    }
    kap
}

/// The strong gains of a scalar filter: `|R_fj(jω_l)|` of a minimal
/// realization of `R_f = Q [G_f; 0]` (a pole of `G_f` that `Q` cancels is
/// gone from it), `gains[l][j]`; `None` at a frequency where `R_f` has a pole.
pub fn filter_strong_gains(
    q: &DescriptorSystem,
    sys: &DescriptorSystem,
    freqs: &[f64],
    opts: &FdiOptions,
) -> Result<Vec<Option<Vec<f64>>>, NumError> {
    let v = fault_view(sys, opts);
    let rf = super::internal::internal_form(&v.gf, q, opts)?;
    Ok(freqs
        .iter()
        .map(|&w| {
            rf.eval(crate::numerics::region::frequency_point(w, rf.ts))
                .map(|g| g[0].iter().map(|x| x.abs()).collect::<Vec<f64>>())
                .filter(|g| g.iter().all(|x| x.is_finite()))
        })
        .collect())
}

/// The strong structure of a scalar filter over every fault: fault `j` is
/// seen when at every test frequency its gain is at least `FDGainTol` times
/// the filter's largest fault gain there and then (and finite).
pub fn filter_strong_structure(
    q: &DescriptorSystem,
    sys: &DescriptorSystem,
    freqs: &[f64],
    opts: &FdiOptions,
) -> Result<Vec<bool>, NumError> {
    // In each fault's canonical units (its column scaled to unit size over
    // the model's test points): the decision is the same in every unit of
    // every fault, as the analysis's.
    let scale = fault_view(sys, opts).fault_scale.clone();
    let gains: Vec<Option<Vec<f64>>> = filter_strong_gains(q, sys, freqs, opts)?
        .into_iter()
        .map(|g| g.map(|g| g.iter().zip(&scale).map(|(x, c)| x * c).collect()))
        .collect();
    let mf = sys.groups.faults;
    let peak = gains
        .iter()
        .flatten()
        .flat_map(|g| g.iter().copied())
        .fold(0.0, f64::max);
    Ok((0..mf)
        .map(|j| {
            peak > 0.0
                && gains
                    .iter()
                    .all(|g| g.as_ref().is_some_and(|g| g[j] >= opts.fd_gain_tol * peak))
        })
        .collect())
}

/// The OR of the rows: the support a generic combination of the rows achieves.
pub fn union_row(s: &[Vec<bool>], m: usize) -> Vec<bool> {
    (0..m).map(|j| s.iter().any(|r| r[j])).collect()
}

/// `Mat` of a structure for printing.
pub fn as_mat(s: &[Vec<bool>]) -> Mat<f64> {
    let m = s.first().map_or(0, |r| r.len());
    Mat::from_fn(s.len(), m, |i, j| f64::from(u8::from(s[i][j])))
}
