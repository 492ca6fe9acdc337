//! Verification of a residual filter before it is emitted (architecture,
//! "Verification before emission"): with `R = Q [G; I 0]` formed anew from
//! the model, `R_u` and `R_d` vanish on a frequency grid, `Q` is proper and
//! stable with the requested margin, the achieved structure equals the
//! requested one, and the order is the least order. The fault sensitivity
//! condition and, with noise, the fault-to-noise gap are reported (from the
//! frequency response, see [`verify`]).

use super::spec::{structure_of, union_row};
use super::{extended, group_ranges, select_inputs, FdiOptions};
use crate::numerics::complex::C64;
use crate::numerics::norms::complex_sigma;
use crate::numerics::ops::series;
use crate::numerics::pencil::system_poles;
use crate::numerics::{gss2ss, DescriptorSystem, InputGroups};
use serde::Serialize;

/// One check and its figures.
#[derive(Clone, Debug, Serialize)]
pub struct Check {
    pub name: &'static str,
    pub passed: bool,
    /// What was measured, and the limit it was held to.
    pub value: f64,
    pub limit: f64,
    pub detail: String,
}

#[derive(Clone, Debug, Serialize)]
pub struct Verification {
    pub checks: Vec<Check>,
    /// `min/max` of the column H∞ norms of `R_f` over the detected faults (Varga's `fdiscond`).
    pub sensitivity_condition: f64,
    /// `‖R_f‖∞− / ‖R_w‖∞` when the model has noise inputs (Varga's `fdif2ngap`).
    pub fault_to_noise_gap: Option<f64>,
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
}

/// The frequency grid: 0, 30 log-spaced points over the model's pole range, and a high frequency.
fn grid(sys: &DescriptorSystem, opts: &FdiOptions) -> Vec<f64> {
    let (lo, hi) = super::frequency_range(sys, opts);
    let mut g = vec![0.0];
    for k in 0..30 {
        g.push(lo * (hi / lo).powf(k as f64 / 29.0));
    }
    g.push(hi * 1e2);
    g
}

/// The largest value of `gain` over the grid `freqs` (ascending, ω ≥ 0),
/// refined by a golden-section search between the neighbours of the best
/// grid point (in log ω where the interval is positive): an H∞ norm to
/// about 1e-6 relative for a single peak per grid interval.
fn peak(freqs: &[f64], gain: impl Fn(f64) -> f64) -> f64 {
    let vals: Vec<f64> = freqs.iter().map(|&w| gain(w)).collect();
    let Some((k, &best)) = vals.iter().enumerate().max_by(|a, b| a.1.total_cmp(b.1)) else {
        return 0.0;
    };
    let (lo, hi) = (
        freqs[k.saturating_sub(1)],
        freqs[(k + 1).min(freqs.len() - 1)],
    );
    if hi <= lo {
        return best;
    }
    let logs = lo > 0.0;
    let (mut a, mut b) = if logs { (lo.ln(), hi.ln()) } else { (lo, hi) };
    let at = |t: f64| gain(if logs { t.exp() } else { t });
    let g = (5f64.sqrt() - 1.0) / 2.0;
    let (mut c, mut d) = (b - g * (b - a), a + g * (b - a));
    let (mut fc, mut fd) = (at(c), at(d));
    let mut top = best.max(fc).max(fd);
    for _ in 0..40 {
        if fc > fd {
            b = d;
            d = c;
            fd = fc;
            c = b - g * (b - a);
            fc = at(c);
        } else {
            a = c;
            c = d;
            fc = fd;
            d = a + g * (b - a);
            fd = at(d);
        }
        top = top.max(fc).max(fd);
    }
    top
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
    let (mut v, achieved_part) =
        verify_whole(&rs.sys, &qs, &rs.row(sys, requested), order_limit, opts);
    // The part's achieved structure (strong or weak as requested, then weak
    // when strong was requested), over the model's faults.
    let mf = sys.groups.faults;
    let pos = rs.fault_positions(sys);
    let over_model = |block: usize| -> Vec<bool> {
        let mut a = vec![false; mf];
        for (k, &j) in pos.iter().enumerate() {
            a[j] = achieved_part
                .get(block * pos.len() + k)
                .copied()
                .unwrap_or(false);
        }
        a
    };
    let (achieved, achieved_weak) = (over_model(0), over_model(1));
    for c in &mut v.checks {
        match c.name {
            "structure" => *c = structure_check(&achieved, requested),
            "weak structure" => {
                *c = Check {
                    name: "weak structure",
                    ..structure_check(&achieved_weak, requested)
                }
            }
            "decoupling" => {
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

fn structure_check(achieved: &[bool], requested: &[bool]) -> Check {
    let ok = achieved == requested;
    Check {
        name: "structure",
        passed: ok,
        value: f64::from(u8::from(ok)),
        limit: 1.0,
        detail: format!(
            "achieved {} for requested {}",
            super::fmt_signature(achieved),
            super::fmt_signature(requested)
        ),
    }
}

/// [`verify`] on the whole model; also the achieved structure (followed by
/// the weak one when strong detection was asked for).
fn verify_whole(
    sys: &DescriptorSystem,
    q: &DescriptorSystem,
    requested: &[bool],
    order_limit: usize,
    opts: &FdiOptions,
) -> (Verification, Vec<bool>) {
    let [u, d, f, w, _] = group_ranges(&sys.groups);
    let mf = f.len();
    let ge = extended(sys);
    let mut checks = Vec::new();
    let r = match series(&ge, q) {
        Ok(r) => r,
        Err(e) => {
            checks.push(Check {
                name: "shape",
                passed: false,
                value: f64::NAN,
                limit: 0.0,
                detail: e.to_string(),
            });
            let v = Verification {
                checks,
                sensitivity_condition: f64::NAN,
                fault_to_noise_gap: None,
            };
            return (v, Vec::new());
        }
    };
    // Decoupling of u and d on the grid, relative to ‖Q‖·‖G_e‖.
    let mut worst: f64 = 0.0;
    let mut at = 0.0;
    for wv in grid(sys, opts) {
        let z = match sys.ts {
            Some(ts) => C64::new((wv * ts).cos(), (wv * ts).sin()),
            None => C64::new(0.0, wv),
        };
        let (Some(rz), Some(qz), Some(gz)) = (r.eval(z), q.eval(z), ge.eval(z)) else {
            continue; // a pole of the plant on the grid point
        };
        // Frobenius norms for the scale (within √rank of the 2-norm; no SVD per point).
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
    let dec_limit = 1e-8;
    checks.push(Check {
        name: "decoupling",
        passed: worst <= dec_limit,
        value: worst,
        limit: dec_limit,
        detail: format!(
            "max ‖[R_u R_d](jω)‖₂ / (‖Q‖_F‖G_e‖_F) on the grid, worst at ω = {at:.4e} rad/s"
        ),
    });
    // Proper and stable.
    let proper = gss2ss(q, &opts.tol).is_ok();
    checks.push(Check {
        name: "proper",
        passed: proper,
        value: f64::from(u8::from(proper)),
        limit: 1.0,
        detail: "Q has no impulsive modes".into(),
    });
    let poles = system_poles(q, &opts.tol).finite_eigenvalues;
    let discrete = sys.ts.is_some();
    let margin = opts.smarg.unwrap_or(if discrete {
        1.0 - f64::EPSILON.sqrt()
    } else {
        -f64::EPSILON.sqrt()
    });
    let abscissa = poles
        .iter()
        .map(|z| if discrete { z.abs() } else { z.re })
        .fold(f64::NEG_INFINITY, f64::max);
    checks.push(Check {
        name: "stability",
        // A requested margin that equals the stability degree puts poles
        // on it, and a k-fold pole there spreads by ~ε^(1/k): 1e-4 of the
        // margin is allowed then; the default margin −√ε is held to 1e-9.
        passed: poles.is_empty()
            || abscissa
                <= margin
                    + if opts.smarg.is_some() {
                        1e-4 * margin.abs()
                    } else {
                        1e-9 * margin.abs().max(1.0)
                    },
        value: if poles.is_empty() {
            f64::NEG_INFINITY
        } else {
            abscissa
        },
        limit: margin,
        detail: if discrete {
            "largest pole modulus".into()
        } else {
            "largest pole real part".into()
        },
    });
    // Structure.
    let rf = select_inputs(
        &r,
        &f.clone().collect::<Vec<_>>(),
        InputGroups {
            faults: mf,
            ..Default::default()
        },
    );
    let ge_f = select_inputs(
        &ge,
        &f.clone().collect::<Vec<_>>(),
        InputGroups {
            faults: mf,
            ..Default::default()
        },
    );
    let mut achieved = structure_of(q, &ge_f, &rf, opts)
        .map(|s| union_row(&s, mf))
        .unwrap_or_default();
    checks.push(structure_check(&achieved, requested));
    // With strong detection, the weak structure too: an exact filter sees
    // weakly what it sees strongly, and nothing of what it decouples.
    if !opts.fd_freq.is_empty() {
        let weak_opts = FdiOptions {
            fd_freq: Vec::new(),
            ..opts.clone()
        };
        let weak = structure_of(q, &ge_f, &rf, &weak_opts)
            .map(|s| union_row(&s, mf))
            .unwrap_or_default();
        checks.push(Check {
            name: "weak structure",
            ..structure_check(&weak, requested)
        });
        achieved.extend(weak);
    }
    // Order.
    checks.push(Check {
        name: "order",
        passed: q.order() <= order_limit,
        value: q.order() as f64,
        limit: order_limit as f64,
        detail: "order of Q against the least order".into(),
    });
    // Sensitivity condition and gap (informational), from the frequency
    // response of R = Q [G; I 0]: a state-space norm would need a minimal
    // realization of that series connection, whose plant poles cancel only
    // to rounding (on the EMA its staircase keeps 16 of 27 states, or
    // drops all of them, where 7 is right).
    let freqs = grid(sys, opts);
    let at_w = |wv: f64| -> Option<Vec<Vec<C64>>> {
        let z = |w: f64| match sys.ts {
            Some(ts) => C64::new((w * ts).cos(), (w * ts).sin()),
            None => C64::new(0.0, w),
        };
        // A plant pole on the point (the EMA's integrator at 0): just beside it.
        r.eval(z(wv))
            .or_else(|| r.eval(z(wv * (1.0 + 1e-6) + 1e-6 * freqs[1])))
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
    let norms: Vec<f64> = (0..mf)
        .filter(|&j| requested.get(j).copied().unwrap_or(false))
        .map(|j| peak(&freqs, |wv| col_gain(&[f.start + j], wv)))
        .collect();
    let (mn, mx) = norms
        .iter()
        .fold((f64::INFINITY, 0.0f64), |(a, b), &x| (a.min(x), b.max(x)));
    let sensitivity_condition = if mx > 0.0 { mn / mx } else { f64::NAN };
    let fault_to_noise_gap = if w.is_empty() {
        None
    } else {
        let wcols: Vec<usize> = w.clone().collect();
        let nw = peak(&freqs, |wv| col_gain(&wcols, wv));
        Some(if nw > 0.0 { mn / nw } else { f64::INFINITY })
    };
    let v = Verification {
        checks,
        sensitivity_condition,
        fault_to_noise_gap,
    };
    (v, achieved)
}
