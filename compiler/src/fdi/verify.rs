//! Verification of a residual filter before it is emitted (architecture,
//! "Verification before emission"): with `R = Q [G; I 0]` formed anew from
//! the model, `R_u` and `R_d` vanish on a frequency grid, `Q` is proper,
//! minimal and stable with the requested margin, the achieved structure
//! equals the requested one (weak, and strong at the test frequencies), and
//! the order is at most the least order established independently of the
//! synthesis run (by `fdichkspec` or the oracle). The fault sensitivity
//! condition and, with noise, the fault-to-noise gap are reported (from the
//! frequency response, see [`verify`]).
//!
//! Limits: decoupling `1e-8` relative to `‖Q‖_F ‖G_e‖_F` at every grid
//! point; stability: every pole inside the region (`Re λ ≤ smarg`, or
//! `|λ| ≤ smarg` in discrete time) with a slack of `1e-10·max(1, |smarg|)`
//! and no more (the poles of a quasi-triangular realization are read from
//! its diagonal, exactly); structure: the measures of [`super::spec`].

use super::spec::{filter_strong_structure, filter_weak_structure};
use super::{extended, group_ranges, select_inputs, FdiOptions};
use crate::numerics::complex::C64;
use crate::numerics::norms::complex_sigma;
use crate::numerics::ops::series;
use crate::numerics::pencil::poles_of;
use crate::numerics::region::{frequency_point, Region};
use crate::numerics::{gminreal, gss2ss, DescriptorSystem, InputGroups};
use serde::Serialize;

/// The stability check's slack, relative to `max(1, |margin|)`.
pub const STABILITY_SLACK: f64 = 1e-10;
/// The decoupling limit, relative to `‖Q(jω)‖_F ‖G_e(jω)‖_F`.
pub const DECOUPLING_LIMIT: f64 = 1e-8;

/// Which check.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum CheckKind {
    Shape,
    Decoupling,
    /// Decoupling on the model as written, when the filter was designed on a reduction of it.
    DecouplingUnreduced,
    Proper,
    Minimal,
    Stability,
    /// The internal form's poles inside an explicit stability margin.
    InternalStability,
    Structure,
    WeakStructure,
    Order,
}

impl CheckKind {
    pub fn name(&self) -> &'static str {
        match self {
            CheckKind::Shape => "shape",
            CheckKind::Decoupling => "decoupling",
            CheckKind::DecouplingUnreduced => "decoupling (model as written)",
            CheckKind::Proper => "proper",
            CheckKind::Minimal => "minimal",
            CheckKind::Stability => "stability",
            CheckKind::InternalStability => "stability of R",
            CheckKind::Structure => "structure",
            CheckKind::WeakStructure => "weak structure",
            CheckKind::Order => "order",
        }
    }
}

/// One check and its figures.
#[derive(Clone, Debug, Serialize)]
pub struct Check {
    pub kind: CheckKind,
    pub name: &'static str,
    pub passed: bool,
    /// What was measured, and the limit it was held to (non-finite values
    /// as `"inf"`, `"-inf"`, `"nan"` in JSON).
    #[serde(serialize_with = "crate::numerics::inspect::serialize_number")]
    pub value: f64,
    #[serde(serialize_with = "crate::numerics::inspect::serialize_number")]
    pub limit: f64,
    pub detail: String,
}

impl Check {
    fn new(kind: CheckKind, passed: bool, value: f64, limit: f64, detail: String) -> Check {
        Check {
            kind,
            name: kind.name(),
            passed,
            value,
            limit,
            detail,
        }
    }
}

#[derive(Clone, Debug, Serialize)]
pub struct Verification {
    pub checks: Vec<Check>,
    /// `min/max` of the column H∞ norms of `R_f` over the detected faults (Varga's `fdiscond`).
    pub sensitivity_condition: f64,
    /// `‖R_f‖∞− / ‖R_w‖∞` when the model has noise inputs (Varga's `fdif2ngap`).
    pub fault_to_noise_gap: Option<f64>,
    /// The filter's poles as the check read them.
    pub poles: Vec<C64>,
    /// Per fault of the model: the peak of `|R_fj(jω)|` over the
    /// verification's frequency grid (the channel's H∞ norm, sampled); zero
    /// for faults the filter decouples structurally.
    pub fault_gains: Vec<f64>,
}

impl Verification {
    pub fn passed(&self) -> bool {
        self.checks.iter().all(|c| c.passed)
    }
    /// The failed checks, one line each.
    pub fn failures(&self) -> Vec<String> {
        self.checks
            .iter()
            .filter(|c| !c.passed)
            .map(|c| {
                format!(
                    "{}: {} (measured {:.3e}, limit {:.3e})",
                    c.name, c.detail, c.value, c.limit
                )
            })
            .collect()
    }
    pub fn check(&self, kind: CheckKind) -> Option<&Check> {
        self.checks.iter().find(|c| c.kind == kind)
    }
}

/// Verify `q` (inputs `[y; u]`) against the model `sys`; `requested` is the
/// signature row the filter must achieve; `order_limit` the least order.
///
/// When `Q` reads only some outputs (its other input columns exactly zero),
/// the checks run on the part of the model those outputs depend on (the
/// variables connected to them, their equations, every input entering
/// those, and the controls `Q` reads): `R = Q [G; I 0]` is exactly zero
/// from every other input, so nothing is left unchecked.
pub fn verify(
    sys: &DescriptorSystem,
    q: &DescriptorSystem,
    requested: &[bool],
    order_limit: usize,
    opts: &FdiOptions,
) -> Verification {
    let p = sys.noutputs();
    let used: Vec<usize> = (0..q.ninputs())
        .filter(|&j| {
            (0..q.order()).any(|i| q.b[(i, j)] != 0.0)
                || (0..q.noutputs()).any(|i| q.d[(i, j)] != 0.0)
        })
        .collect();
    let outputs: Vec<usize> = used.iter().copied().filter(|&j| j < p).collect();
    let controls: Vec<usize> = used.iter().filter(|&&j| j >= p).map(|&j| j - p).collect();
    let Some(rs) = (q.ninputs() == p + sys.groups.controls)
        .then(|| super::Restriction::reading(sys, &outputs, &controls))
        .flatten()
    else {
        return verify_whole(sys, q, requested, order_limit, opts).0;
    };
    let qs = select_inputs(
        q,
        &rs.measurement_columns(sys),
        InputGroups {
            controls: rs.sys.noutputs() + rs.sys.groups.controls,
            ..Default::default()
        },
    );
    let (mut v, _) = verify_whole(&rs.sys, &qs, &rs.row(sys, requested), order_limit, opts);
    // The structure is decided on the whole model: the measure of a fault
    // is the part of its output direction the filter sees, which the part's
    // fewer outputs would distort (a fault column that is zero on the part
    // up to rounding looks whole there when the part has one output).
    let achieved = Achieved {
        weak: filter_weak_structure(q, sys, opts),
        strong: (!opts.fd_freq.is_empty())
            .then(|| filter_strong_structure(q, sys, &opts.fd_freq, opts).unwrap_or_default()),
    };
    let pos = rs.fault_positions(sys);
    let mf = sys.groups.faults;
    // Gains over the model's faults: zero outside the part.
    let mut gains = vec![0.0; mf];
    for (k, &j) in pos.iter().enumerate() {
        gains[j] = v.fault_gains.get(k).copied().unwrap_or(0.0);
    }
    v.fault_gains = gains;
    for c in &mut v.checks {
        match c.kind {
            CheckKind::Structure | CheckKind::WeakStructure => {
                let part = if c.kind == CheckKind::Structure {
                    achieved.strong.as_ref().unwrap_or(&achieved.weak)
                } else {
                    &achieved.weak
                };
                let detail_tail = c.detail.split_once(" (strong").map(|(_, t)| format!(" (strong{t}"));
                let mut nc = structure_check(part, requested);
                nc.kind = c.kind;
                nc.name = c.kind.name();
                if let Some(t) = detail_tail {
                    nc.detail.push_str(&t);
                }
                *c = nc;
            }
            CheckKind::Decoupling => {
                c.detail = format!(
                    "{}; on the part of the model Q's outputs depend on ({} of {} states, {} of {} outputs), every other input structurally disconnected",
                    c.detail,
                    rs.sys.order(),
                    sys.order(),
                    rs.sys.noutputs(),
                    p
                )
            }
            _ => {}
        }
    }
    v
}

/// The structures a filter achieved (over the faults of the model it was checked on).
pub struct Achieved {
    pub weak: Vec<bool>,
    pub strong: Option<Vec<bool>>,
}

fn structure_check(achieved: &[bool], requested: &[bool]) -> Check {
    let ok = achieved == requested;
    Check::new(
        CheckKind::Structure,
        ok,
        f64::from(u8::from(ok)),
        1.0,
        format!(
            "achieved {} for requested {}",
            super::fmt_signature(achieved),
            super::fmt_signature(requested)
        ),
    )
}

/// `max_ω ‖[R_u R_d](jω)‖₂ / (‖Q‖_F ‖G_e‖_F)` on the grid, and where.
pub(crate) fn decoupling_residual(
    sys: &DescriptorSystem,
    q: &DescriptorSystem,
    r: &DescriptorSystem,
    opts: &FdiOptions,
) -> (f64, f64) {
    let [u, d, _, _, _] = group_ranges(&sys.groups);
    let ge = extended(sys);
    let mut worst: f64 = 0.0;
    let mut at = 0.0;
    let plant_poles = crate::numerics::pencil::system_poles(sys, &opts.tol).finite_eigenvalues;
    for wv in super::freq::grid(sys, opts) {
        let z = frequency_point(wv, sys.ts);
        if near_pole(z, &plant_poles) {
            continue; // G is not defined there (an integrator at ω = 0)
        }
        let (Some(rz), Some(qz), Some(gz)) = (r.eval(z), q.eval(z), ge.eval(z)) else {
            continue;
        };
        let fro = |m: &[Vec<C64>]| {
            m.iter()
                .flatten()
                .map(|z| z.re * z.re + z.im * z.im)
                .sum::<f64>()
                .sqrt()
        };
        let scale = fro(&qz) * fro(&gz);
        let ud: Vec<Vec<C64>> = rz.iter().map(|row| row[u.start..d.end].to_vec()).collect();
        let v = complex_sigma(&ud).0 / scale.max(f64::MIN_POSITIVE);
        if v > worst {
            worst = v;
            at = wv;
        }
    }
    (worst, at)
}

/// Whether a grid point sits on a pole of the model (within `1e-6·max(1, |λ|)`):
/// the model's transfer matrix is not defined there, and its computed value
/// is rounding amplified by the pole (an integrator computed at `1e-17`).
/// Eigenvalues within [`CLUSTER_RADIUS`] (relative) of each other replaced
/// by their mean: a `k`-fold defective eigenvalue is computed as a cluster
/// of radius about `ε^{1/k}` (a double plant pole on the margin, `(s+3)²`
/// with `smarg = −3`, comes out at `−3 ± 6e-6`), and the mean is as
/// accurate as a simple eigenvalue.
pub(crate) fn cluster_means(poles: &[C64]) -> Vec<C64> {
    // Single linkage: a pole within the radius of any member joins.
    let mut left: Vec<C64> = poles.to_vec();
    let mut out = Vec::new();
    while let Some(z) = left.pop() {
        let mut group = vec![z];
        let mut k = 0;
        while k < group.len() {
            let g = group[k];
            let (near, far): (Vec<C64>, Vec<C64>) = left
                .iter()
                .partition(|w| (**w - g).abs() <= CLUSTER_RADIUS * g.abs().max(1.0));
            group.extend(near);
            left = far;
            k += 1;
        }
        let n = group.len() as f64;
        let sum = group.iter().fold(C64::ZERO, |a, &b| a + b);
        out.push(sum * (1.0 / n));
    }
    out
}

/// The relative radius of a cluster of computed eigenvalues taken for one
/// multiple eigenvalue: a triple pole of a non-normal realization spreads
/// by `κ ε^{1/3}` (`1e-5` relative seen on a filter whose pole meets a
/// double pole of the plant). The cluster's mean (exact to rounding: the
/// trace of its block) is the pole judged.
pub const CLUSTER_RADIUS: f64 = 1e-4;

fn near_pole(z: C64, poles: &[C64]) -> bool {
    poles
        .iter()
        .any(|&p| (z - p).abs() <= 1e-6 * p.abs().max(1.0))
}

/// [`verify`] on the whole model, with the achieved structures.
/// (Long, about 200 lines: the checks of the architecture's list — shape,
/// decoupling, properness, minimality, stability, the internal form's
/// stability, structure, order, then the condition and gap — in that
/// order, each a few lines over one internal form.)
fn verify_whole(
    sys: &DescriptorSystem,
    q: &DescriptorSystem,
    requested: &[bool],
    order_limit: usize,
    opts: &FdiOptions,
) -> (Verification, Achieved) {
    let [_, _, f, w, _] = group_ranges(&sys.groups);
    let mf = f.len();
    let ge = extended(sys);
    let mut checks = Vec::new();
    let r = match series(&ge, q) {
        Ok(r) => r,
        Err(e) => {
            checks.push(Check::new(
                CheckKind::Shape,
                false,
                f64::NAN,
                0.0,
                e.to_string(),
            ));
            let v = Verification {
                checks,
                sensitivity_condition: f64::NAN,
                fault_to_noise_gap: None,
                poles: Vec::new(),
                fault_gains: Vec::new(),
            };
            let a = Achieved {
                weak: Vec::new(),
                strong: None,
            };
            return (v, a);
        }
    };
    let (worst, at) = decoupling_residual(sys, q, &r, opts);
    checks.push(Check::new(
        CheckKind::Decoupling,
        worst <= DECOUPLING_LIMIT,
        worst,
        DECOUPLING_LIMIT,
        format!("max ‖[R_u R_d](jω)‖₂ / (‖Q‖_F‖G_e‖_F) on the grid, worst at ω = {at:.4e} rad/s"),
    ));
    // Proper and minimal.
    let proper = gss2ss(q, &opts.tol).is_ok();
    checks.push(Check::new(
        CheckKind::Proper,
        proper,
        f64::from(u8::from(proper)),
        1.0,
        "Q has no impulsive modes".into(),
    ));
    let min_order = gminreal(q, &opts.tol).map_or(usize::MAX, |m| m.order());
    checks.push(Check::new(
        CheckKind::Minimal,
        min_order == q.order(),
        min_order as f64,
        q.order() as f64,
        format!(
            "order of a minimal realization of Q against the order of Q ({})",
            q.order()
        ),
    ));
    // Stable with the margin.
    let poles = poles_of(q, &opts.tol);
    let region = Region::new(sys.ts.is_some(), opts.smarg);
    let measure = poles
        .iter()
        .map(|&z| region.measure(z))
        .fold(f64::NEG_INFINITY, f64::max);
    checks.push(Check::new(
        CheckKind::Stability,
        poles.iter().all(|&z| region.contains(z, STABILITY_SLACK)),
        if poles.is_empty() {
            f64::NEG_INFINITY
        } else {
            measure
        },
        region.margin,
        if region.discrete {
            "largest pole modulus".into()
        } else {
            "largest pole real part".into()
        },
    ));
    // The internal form over the faults and noise, on its own minimal
    // realization ([`super::internal::internal_form`]): the plant's modes
    // that the filter cancels are not among its poles, and its values at a
    // plant pole are finite where the filter's zeros cancel it.
    let fw_cols: Vec<usize> = f.clone().chain(w.clone()).collect();
    let rfw = super::internal::internal_form(
        &select_inputs(&ge, &fw_cols, InputGroups::default()),
        q,
        opts,
    )
    .unwrap_or_else(|_| select_inputs(&r, &fw_cols, InputGroups::default()));
    // With an explicit stability margin, the internal form too: the poles
    // of R = Q [G_f G_w; 0] inside the margin.
    if opts.smarg.is_some() {
        let all = crate::numerics::pencil::system_poles(&rfw, &opts.tol).finite_eigenvalues;
        let present = cluster_means(&all);
        let worst = present
            .iter()
            .map(|&z| region.measure(z))
            .fold(f64::NEG_INFINITY, f64::max);
        checks.push(Check::new(
            CheckKind::InternalStability,
            present.iter().all(|&z| region.contains(z, STABILITY_SLACK)),
            worst,
            region.margin,
            format!(
                "largest pole {} of the internal form R = Q [G_f G_w; 0] (its minimal realization, order {})",
                if region.discrete {
                    "modulus"
                } else {
                    "real part"
                },
                rfw.order()
            ),
        ));
    }
    // Structure: weak, and strong at the test frequencies when requested.
    let weak = filter_weak_structure(q, sys, opts);
    let mut strong_achieved = None;
    if opts.fd_freq.is_empty() {
        checks.push(structure_check(&weak, requested));
    } else {
        let strong = filter_strong_structure(q, sys, &opts.fd_freq, opts).unwrap_or_default();
        strong_achieved = Some(strong.clone());
        let mut sc = structure_check(&strong, requested);
        sc.detail = format!("{} (strong at {:?} rad/s)", sc.detail, opts.fd_freq);
        checks.push(sc);
        // An exact filter sees weakly what it sees strongly, and nothing of what it decouples.
        let mut wc = structure_check(&weak, requested);
        wc.kind = CheckKind::WeakStructure;
        wc.name = CheckKind::WeakStructure.name();
        checks.push(wc);
    }
    checks.push(Check::new(
        CheckKind::Order,
        q.order() <= order_limit,
        q.order() as f64,
        order_limit as f64,
        "order of Q against the least order".into(),
    ));
    // Sensitivity condition and gap (informational), from the frequency
    // response of the minimal internal form (a pole of R itself on a grid
    // point, an integrator it keeps: just beside it).
    let freqs = super::freq::grid(sys, opts);
    let at_w = |wv: f64| -> Option<Vec<Vec<C64>>> {
        rfw.eval(frequency_point(wv, sys.ts)).or_else(|| {
            rfw.eval(frequency_point(
                wv * (1.0 + 1e-6) + 1e-6 * freqs.get(1).copied().unwrap_or(1.0),
                sys.ts,
            ))
        })
    };
    let col_gain = |cols: &[usize], wv: f64| -> f64 {
        at_w(wv).map_or(0.0, |g| {
            complex_sigma(
                &g.iter()
                    .map(|row| cols.iter().map(|&j| row[j]).collect())
                    .collect::<Vec<_>>(),
            )
            .0
        })
    };
    let fault_gains: Vec<f64> = (0..mf)
        .map(|j| super::freq::peak(&freqs, |wv| col_gain(&[j], wv)))
        .collect();
    let norms: Vec<f64> = (0..mf)
        .filter(|&j| requested.get(j).copied().unwrap_or(false))
        .map(|j| fault_gains[j])
        .collect();
    let (mn, mx) = norms
        .iter()
        .fold((f64::INFINITY, 0.0f64), |(a, b), &x| (a.min(x), b.max(x)));
    let sensitivity_condition = if mx > 0.0 { mn / mx } else { f64::NAN };
    let fault_to_noise_gap = if w.is_empty() {
        None
    } else {
        let wcols: Vec<usize> = (mf..mf + w.len()).collect();
        let nw = super::freq::peak(&freqs, |wv| col_gain(&wcols, wv));
        // A noise response at rounding level of the fault responses is
        // structurally zero: the gap is infinite.
        Some(if nw > 1e-12 * mx {
            mn / nw
        } else {
            f64::INFINITY
        })
    };
    let v = Verification {
        checks,
        sensitivity_condition,
        fault_to_noise_gap,
        poles,
        fault_gains,
    };
    (
        v,
        Achieved {
            weak,
            strong: strong_achieved,
        },
    )
}

/// [`verify`] for a filter designed on `reduced`, a model reduction of
/// `full` with the error bound `bound` (`‖G − G_r‖∞ ≤ bound`): every check
/// on the reduced model (where the design is exact), and the decoupling on
/// the model as written, `max_ω ‖[R_u R_d](jω)‖₂ / ‖Q(jω)‖₂`, held to the
/// bound (`‖Q (G − G_r)‖ ≤ ‖Q‖ ‖G − G_r‖`).
pub fn verify_reduced(
    full: &DescriptorSystem,
    reduced: &DescriptorSystem,
    bound: f64,
    q: &DescriptorSystem,
    requested: &[bool],
    order_limit: usize,
    opts: &FdiOptions,
) -> Verification {
    let mut v = verify(reduced, q, requested, order_limit, opts);
    let [u, d, _, _, _] = group_ranges(&full.groups);
    let ge = extended(full);
    let (mut worst, mut rel, mut at) = (0.0f64, 0.0f64, 0.0);
    let plant_poles = crate::numerics::pencil::system_poles(full, &opts.tol).finite_eigenvalues;
    if let Ok(r) = series(&ge, q) {
        for wv in super::freq::grid(full, opts) {
            let z = frequency_point(wv, full.ts);
            if near_pole(z, &plant_poles) {
                continue;
            }
            let (Some(rz), Some(qz), Some(gz)) = (r.eval(z), q.eval(z), ge.eval(z)) else {
                continue;
            };
            let ud: Vec<Vec<C64>> = rz.iter().map(|row| row[u.start..d.end].to_vec()).collect();
            let num = complex_sigma(&ud).0;
            let qn = complex_sigma(&qz).0;
            let gn = complex_sigma(&gz).0;
            if qn > 0.0 && num / qn > worst {
                worst = num / qn;
                at = wv;
            }
            if qn * gn > 0.0 {
                rel = rel.max(num / (qn * gn));
            }
        }
    }
    let limit = bound * (1.0 + 1e-6) + DECOUPLING_LIMIT * bound.max(f64::MIN_POSITIVE);
    v.checks.push(Check::new(
        CheckKind::DecouplingUnreduced,
        worst <= limit,
        worst,
        limit,
        format!(
            "max ‖[R_u R_d](jω)‖₂ / ‖Q(jω)‖₂ on the model as written ({} states), worst at ω = {at:.4e} rad/s, against the reduction's error bound; relative to ‖Q‖‖G_e‖: {rel:.3e}",
            full.order()
        ),
    ));
    v
}
