//! Approximate model matching (`match M_r;` or `match BLOCK;` with
//! `approximate;`, Varga's AMMP, book §5.7): residual `i` decouples the
//! controls and disturbances and minimizes the H∞ norm of its matching
//! error `[R_f,i − M_i M_r,i, R_w,i]` (`M_i` Varga's updating factor, below;
//! 1 where the reference can be followed).
//!
//! The filters are those of the space `V_K` of decoupling filters with poles
//! at `K` design points ([`super::least_order`], `K` = the least order plus
//! [`EXTRA_ORDER`]): a finite basis of the stable decoupling filters, in
//! which the matching error is affine. Its peak over a frequency grid (DC,
//! 200 logarithmic points two decades beyond the design range, and one
//! four decades above it) is
//! minimized by a second-order cone program ([`crate::tune`]): one cone per
//! frequency, real and imaginary parts stacked. The result is an upper
//! bound of the optimum over all stable filters that tightens as `K` grows;
//! the report gives the grid's optimum and the H∞ norm of the realized
//! filter's error system (computed on its state-space form).
//!
//! `approximate, norm = h2;` minimizes the H2 norm instead, exactly over
//! `V_K`: with the basis' error channels and the reference stacked in one
//! realization `(A, B, C, D)` and `P` its controllability Gramian
//! (`A P + P Aᵀ + B Bᵀ = 0`), `‖E(θ)‖₂² = [θ; −1]ᵀ C P Cᵀ [θ; −1]` once the
//! error's feedthrough vanishes — a linear constraint on `θ` (continuous
//! time; in discrete time `D Dᵀ` joins the Gramian term instead); the
//! quadratic is minimized on the constraint's affine set.
//!
//! Varga's updating factor (book §5.7, the diagonal `M` of `ammsyn`): a
//! reference row whose columns have a lower relative degree than every
//! filter of the space can give its fault channels (a strictly proper
//! actuator channel and a constant `M_r`) cannot be followed at high
//! frequency, and the error is at least `‖M_r,i‖` at infinity (infinite in
//! H2). The row's reference is then `m_i M_r,i` with `m_i = (−σ/(s − σ))^δ`
//! (`(1 − σ)/(z − σ)` in discrete time), `δ` the deficit of relative degree
//! (Markov parameters of the space's realization), `σ` the stability
//! degree (default −0.05 / 0.95): DC gain and peak 1 (Varga's `dcgain`
//! and `infnorm` normalizations agree on it). The report gives `m_i`.
//! Boundary zeros of the fault channels (a fault seen only through a
//! derivative) do not update the reference.

use super::least_order::{search, Until};
use super::row::RowProblem;
use super::synthesis::{row_model, Filter, MatchReport};
use super::{extended, group_ranges, FdiOptions};
use crate::numerics::annihilator::{eval_element, realize_with_poles};
use crate::numerics::complex::C64;
use crate::numerics::error::NumError;
use crate::numerics::ops::series;
use crate::numerics::region::frequency_point;
use crate::numerics::{DescriptorSystem, InputGroups};
use crate::tune::Program;
use faer::Mat;
use serde::{Deserialize, Serialize};

/// The norm approximate matching minimizes.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum MatchNorm {
    #[default]
    Hinf,
    H2,
}

/// Varga's updating factor of one row: `m^order`, `m = −σ/(s − σ)`
/// (`(1 − σ)/(z − σ)` in discrete time), `σ = pole`.
#[derive(Clone, Debug, Serialize)]
pub struct UpdateFactor {
    pub order: usize,
    pub pole: f64,
}

/// `m^order` as a SISO system (a chain of first-order lags of DC gain 1).
fn update_system(u: &UpdateFactor, ts: Option<f64>) -> DescriptorSystem {
    let k = u.order;
    let gain = if ts.is_some() { 1.0 - u.pole } else { -u.pole };
    let a = Mat::from_fn(k, k, |i, j| {
        if i == j {
            u.pole
        } else if i == j + 1 {
            gain
        } else {
            0.0
        }
    });
    let b = Mat::from_fn(k, 1, |i, _| if i == 0 { gain } else { 0.0 });
    let c = Mat::from_fn(1, k, |_, j| if j + 1 == k { 1.0 } else { 0.0 });
    let mut m = DescriptorSystem::standard(a, b, c, Mat::zeros(1, 1));
    m.ts = ts;
    m
}

/// The relative degree of each column of `g`: the least `j` with a nonzero
/// Markov parameter (`D` for `j = 0`, `C A^{j−1} B`), judged against the
/// largest of them scaled by `‖A‖^j`; `None` for a zero column.
fn relative_degrees(
    g: &DescriptorSystem,
    tol: &crate::numerics::Tolerances,
) -> Result<Vec<Option<usize>>, NumError> {
    let s = crate::numerics::gss2ss(g, tol)?;
    let n = s.order();
    let w = crate::numerics::linalg::norm_fro(s.a.as_ref()).max(f64::MIN_POSITIVE);
    Ok((0..s.ninputs())
        .map(|j| {
            let mut mu = vec![(0..s.noutputs())
                .map(|i| s.d[(i, j)].powi(2))
                .sum::<f64>()
                .sqrt()];
            let mut v: Mat<f64> = Mat::from_fn(n, 1, |i, _| s.b[(i, j)]);
            for k in 1..=n {
                let m = &s.c * &v;
                let norm = crate::numerics::linalg::norm_fro(m.as_ref());
                mu.push(norm / w.powi(k as i32));
                v = &s.a * &v;
            }
            let top = mu.iter().copied().fold(0.0, f64::max);
            (top > 0.0 && top.is_finite())
                .then(|| mu.iter().position(|&x| x > 1e-9 * top))
                .flatten()
        })
        .collect())
}

/// The basis of `V_K` as one system: output `e` is basis element `e`
/// (`Q(λ) = D_Q + Σ Rᵢ/(λ − μᵢ)`, inputs scaled by `out_scale`), one block
/// of states per design point.
fn basis_system(
    space: &crate::numerics::annihilator::Annihilators,
    out_scale: &[f64],
    ts: Option<f64>,
) -> DescriptorSystem {
    let (n, pe, k) = (space.dim(), space.p, space.poles.len());
    let a = Mat::from_fn(k * pe, k * pe, |r, c| {
        if r == c {
            space.poles[r / pe]
        } else {
            0.0
        }
    });
    let b = Mat::from_fn(
        k * pe,
        pe,
        |r, c| if r % pe == c { out_scale[c] } else { 0.0 },
    );
    let c = Mat::from_fn(n, k * pe, |e, r| space.basis[(pe + r, e)]);
    let d = Mat::from_fn(n, pe, |e, c| space.basis[(c, e)] * out_scale[c]);
    let mut q = DescriptorSystem::standard(a, b, c, d);
    q.ts = ts;
    q
}

/// The reference row as a system on the inputs `[f, w]` (zero on `w`).
fn on_fault_and_noise(reference: &DescriptorSystem, mfw: usize) -> DescriptorSystem {
    let mut r = reference.clone();
    let mf = reference.ninputs();
    r.b = Mat::from_fn(r.order(), mfw, |i, j| {
        if j < mf {
            reference.b[(i, j)]
        } else {
            0.0
        }
    });
    r.d = Mat::from_fn(
        1,
        mfw,
        |_, j| if j < mf { reference.d[(0, j)] } else { 0.0 },
    );
    r.input_names = (1..=mfw).map(|i| format!("u{i}")).collect();
    r.groups = InputGroups {
        controls: mfw,
        ..Default::default()
    };
    r
}

/// The H2 program of the module docs: the coordinates minimizing
/// `‖Σ θ_k E_k − T‖₂` (`errors`: the basis' channels, `n` outputs;
/// `target`: one output) and that minimum.
fn h2_program(
    errors: &DescriptorSystem,
    target: &DescriptorSystem,
    tol: &crate::numerics::Tolerances,
) -> Result<(Vec<f64>, f64), NumError> {
    use crate::numerics::linalg::{full_svd, lstsq_min_norm};
    let n = errors.noutputs();
    let t = crate::numerics::ops::vconcat(errors, target)?;
    let t = crate::numerics::gss2ss(&crate::numerics::gminreal(&t, tol)?, tol)?;
    let discrete = t.ts.is_some();
    let poles = crate::numerics::pencil::system_poles(&t, tol).finite_eigenvalues;
    if poles.iter().any(|p| {
        if discrete {
            p.abs() >= 1.0
        } else {
            p.re >= 0.0
        }
    }) {
        return Err(NumError::Undefined(
            "the matching error of the space is not stable: no finite H2 norm".into(),
        ));
    }
    let q = &t.b * t.b.transpose();
    let mut w = if discrete {
        let p = crate::numerics::equations::dlyap(t.a.as_ref(), q.as_ref())?;
        &t.c * &p * t.c.transpose() + &t.d * t.d.transpose()
    } else {
        let p = crate::numerics::equations::lyap(t.a.as_ref(), q.as_ref())?;
        &t.c * &p * t.c.transpose()
    };
    w = Mat::from_fn(n + 1, n + 1, |i, j| 0.5 * (w[(i, j)] + w[(j, i)]));
    let w11 = Mat::from_fn(n, n, |i, j| w[(i, j)]);
    let w12 = Mat::from_fn(n, 1, |i, _| w[(i, n)]);
    // Continuous time: the error's feedthrough must vanish, Dᵀθ = d.
    let (theta0, z) = if discrete {
        (Mat::zeros(n, 1), Mat::identity(n, n))
    } else {
        let m = t.ninputs();
        let dt = Mat::from_fn(m, n, |j, k| t.d[(k, j)]);
        let d = Mat::from_fn(m, 1, |j, _| t.d[(n, j)]);
        let theta0 = lstsq_min_norm(dt.as_ref(), d.as_ref(), 1e-12);
        let resid = crate::numerics::linalg::norm_fro((&dt * &theta0 - &d).as_ref());
        let scale = crate::numerics::linalg::norm_fro(d.as_ref())
            .max(
                crate::numerics::linalg::norm_fro(dt.as_ref())
                    * crate::numerics::linalg::norm_fro(theta0.as_ref()),
            )
            .max(f64::MIN_POSITIVE);
        if resid > 1e-9 * scale {
            return Err(NumError::Undefined(
                "every filter of the space leaves a direct feedthrough in the matching error (the reference's or the noise's): its H2 norm is infinite; match in the H-infinity norm, or give a strictly proper reference".into(),
            ));
        }
        let (_, sv, v) = full_svd(dt.as_ref())
            .ok_or_else(|| NumError::Undefined("the feedthrough constraint has no SVD".into()))?;
        let top = sv.first().copied().unwrap_or(0.0);
        let r = sv.iter().filter(|&&x| x > 1e-10 * top && x > 0.0).count();
        (theta0, Mat::from_fn(n, n - r, |i, j| v[(i, r + j)]))
    };
    let h = z.transpose() * &w11 * &z;
    let g = z.transpose() * (&w12 - &w11 * &theta0);
    let y = lstsq_min_norm(h.as_ref(), g.as_ref(), 1e-13);
    let theta = &theta0 + &z * &y;
    let j = (theta.transpose() * &w11 * &theta)[(0, 0)] - 2.0 * (theta.transpose() * &w12)[(0, 0)]
        + w[(n, n)];
    Ok(((0..n).map(|i| theta[(i, 0)]).collect(), j.max(0.0).sqrt()))
}

/// The design points beyond the least order that the matching may use.
pub const EXTRA_ORDER: usize = 4;

/// A constant row of `M_r` as a static system (one output, one input per fault).
pub fn constant_reference(row: &[f64]) -> DescriptorSystem {
    DescriptorSystem::standard(
        Mat::zeros(0, 0),
        Mat::zeros(0, row.len()),
        Mat::zeros(1, 0),
        Mat::from_fn(1, row.len(), |_, j| row[j]),
    )
}

/// One residual per row of `mr` (see the module docs): each row a system
/// with one output and one input per fault of `sys` (a constant row:
/// [`constant_reference`]).
pub fn ammsyn(
    sys: &DescriptorSystem,
    mr: &[DescriptorSystem],
    opts: &FdiOptions,
) -> Vec<Result<Filter, NumError>> {
    let mf = sys.groups.faults;
    let all = vec![true; mf];
    mr.iter()
        .enumerate()
        .map(|(i, m)| {
            row(
                sys,
                &all,
                m,
                opts,
                opts.combination.get(i).map(Vec::as_slice),
            )
            .map_err(|e| NumError::Undefined(format!("matching row {} of M_r: {e}", i + 1)))
        })
        .collect()
}

fn row(
    sys: &DescriptorSystem,
    all: &[bool],
    reference: &DescriptorSystem,
    opts: &FdiOptions,
    combination: Option<&[f64]>,
) -> Result<Filter, NumError> {
    if reference.noutputs() != 1 || reference.ninputs() != sys.groups.faults {
        return Err(NumError::Dimension(format!(
            "a row of the reference has {} outputs and {} inputs, the model {} faults",
            reference.noutputs(),
            reference.ninputs(),
            sys.groups.faults
        )));
    }
    let model = row_model(sys, all).ok_or_else(|| NumError::Undefined("no faults".into()))?;
    let mut pb = RowProblem::new(&model, opts)?;
    // The plant's range for the H∞ grid; a stability degree puts the
    // design points (the filter's poles) beyond it (continuous time).
    let plant_range = pb.range;
    if let (Some(sd), None) = (opts.sdeg, pb.ts) {
        if sd < 0.0 {
            let w = -2.0 * sd;
            pb.range = (pb.range.0.max(w), pb.range.1.max(w));
        }
    }
    let least = search(&pb, opts, Until::LeastOrder)?
        .least_order
        .ok_or_else(|| NumError::Undefined("no decoupling filter sees the faults".into()))?;
    // The space: V_K, or with a combination `q Q_h` (`q` of order
    // EXTRA_ORDER over the points beyond the combination's own).
    let (an, space, combined) = match combination {
        Some(h) => {
            let cmb = super::combination::Combination::new(&model, h, opts)?;
            let (mus, an) = super::combination::points(&pb, opts, cmb.order() + EXTRA_ORDER)?;
            let space = cmb.matching_space(&mus, &pb.out_scale)?;
            let report = super::combination::CombinationReport {
                row: h.to_vec(),
                order: mus.len(),
            };
            (an, space, Some(report))
        }
        None => {
            let an = search(&pb, opts, Until::Order(least + EXTRA_ORDER))?;
            let space = an.design.as_ref().map(|d| d.space.clone()).ok_or_else(|| {
                NumError::Undefined("the space of decoupling filters is empty".into())
            })?;
            (an, space, None)
        }
    };
    let space = &space;
    let pe = pb.pe();
    let mus = &space.poles;
    let [_, _, f, w, _] = group_ranges(&sys.groups);
    let ext = extended(sys);
    let fw: Vec<usize> = f.clone().chain(w.clone()).collect();
    let ge_fw = super::synthesis::fault_noise_channels(sys, opts);
    // The space's fault and noise channels, one output per basis element.
    let channels = series(&ge_fw, &basis_system(space, &pb.out_scale, pb.ts))?;
    // Varga's updating factor: the deficit of relative degree.
    let reach = relative_degrees(&channels, &opts.tol)?;
    let wanted = relative_degrees(reference, &opts.tol)?;
    let deficit = (0..f.len())
        .filter_map(|j| match (reach[j], wanted[j]) {
            (Some(k), Some(r)) => Some(k.saturating_sub(r)),
            _ => None,
        })
        .max()
        .unwrap_or(0);
    let update = (deficit > 0).then(|| UpdateFactor {
        order: deficit,
        pole: opts
            .sdeg
            .unwrap_or(if pb.ts.is_some() { 0.95 } else { -0.05 }),
    });
    let reference = match &update {
        Some(u) => {
            let mut m = update_system(u, reference.ts);
            m.input_names = reference.output_names.clone();
            series(reference, &m)?
        }
        None => reference.clone(),
    };
    let reference = &reference;
    let (coords, program_gamma, solver) = match opts.matching_norm {
        MatchNorm::H2 => {
            let (c, g) = h2_program(
                &channels,
                &on_fault_and_noise(reference, fw.len()),
                &opts.tol,
            )?;
            (c, g, None)
        }
        MatchNorm::Hinf => hinf_program(&pb, plant_range, space, &ext, &fw, f.len(), reference)?,
    };
    let element = space.element(&coords);
    let targets: Vec<C64> = mus.iter().map(|&m| C64::real(m)).collect();
    let mut q = realize_with_poles(&element, mus, pe, &targets, pb.ts)?;
    for c in 0..pe {
        let sc = pb.out_scale[c];
        for r in 0..q.order() {
            q.b[(r, c)] *= sc;
        }
        q.d[(0, c)] *= sc;
    }
    let mut q = crate::numerics::gss2ss(&crate::numerics::gminreal(&q, &opts.tol)?, &opts.tol)?;
    q.input_names = ext.output_names.clone();
    q.groups = InputGroups {
        controls: pe,
        ..Default::default()
    };
    let q = crate::numerics::ops::balance_states(&q);
    let r = series(&ge_fw, &q)?;
    // The error system [R_f − M_r,i, R_w] and its norm.
    let mut neg = on_fault_and_noise(reference, fw.len());
    neg.c = &neg.c * -1.0;
    neg.d = &neg.d * -1.0;
    neg.ts = r.ts;
    neg.input_names = r.input_names.clone();
    neg.output_names = r.output_names.clone();
    neg.groups = r.groups;
    let err = crate::numerics::ops::parallel(&r, &neg)?;
    let gamma = match opts.matching_norm {
        MatchNorm::Hinf => crate::numerics::norms::hinf_norm(&err, None, &opts.tol)?.0,
        MatchNorm::H2 => crate::numerics::norms::h2_norm(&err, &opts.tol)?,
    };
    let dc = crate::numerics::ops::dc_gain_entries(reference, &opts.tol);
    let structure = super::spec::filter_weak_structure(&q, sys, opts);
    let poles = crate::numerics::pencil::system_poles(&q, &opts.tol).finite_eigenvalues;
    Ok(Filter {
        order: q.order(),
        least_order: least,
        poles,
        structure,
        q,
        r,
        analysis: an,
        normalization: "none (model matching)".into(),
        scale: 1.0,
        tuning: None,
        approximate: None,
        combination: combined,
        matching: Some(MatchReport {
            reference: (0..f.len()).map(|j| dc[(0, j)]).collect(),
            error: gamma,
            m_dc: 1.0,
            m_peak: 1.0,
            grid_gamma: Some(program_gamma),
            solver,
            norm: Some(opts.matching_norm),
            update,
        }),
    })
}

/// The H∞ program of the module docs: the coordinates minimizing the peak
/// over the grid of `‖[R_f − M_r,i, R_w](jω)‖` and that peak.
fn hinf_program(
    pb: &RowProblem,
    range: (f64, f64),
    space: &crate::numerics::annihilator::Annihilators,
    ext: &DescriptorSystem,
    fw: &[usize],
    nf: usize,
    reference: &DescriptorSystem,
) -> Result<(Vec<f64>, f64, Option<String>), NumError> {
    let (n, pe) = (space.dim(), pb.pe());
    let mus = &space.poles;
    // The grid: DC and 200 points two decades beyond the plant's range
    // (and the design points' when a stability degree moved them).
    let (lo, hi) = (range.0 / 100.0, range.1.max(pb.range.1) * 100.0);
    let mut freqs = vec![0.0];
    freqs.extend((0..200).map(|j| lo * (hi / lo).powf(j as f64 / 199.0)));
    // and a point far above it, for the behaviour at infinity.
    freqs.push(hi * 1e4);
    if let Some(ts) = pb.ts {
        freqs.retain(|&om| om < std::f64::consts::PI / ts);
    }
    let mut cones = Vec::new();
    let mut offsets = Vec::new();
    for &om in &freqs {
        let z = frequency_point(om, pb.ts);
        let (Some(g), Some(mv)) = (ext.eval(z), reference.eval(z)) else {
            continue;
        };
        let finite = |v: &[Vec<C64>]| {
            v.iter()
                .flatten()
                .all(|x| x.re.is_finite() && x.im.is_finite())
        };
        if !finite(&g) || !finite(&mv) {
            continue;
        }
        // Responses of the basis elements to each fault and noise input.
        let resp: Vec<Vec<C64>> = (0..n)
            .map(|kk| {
                let v: Vec<f64> = (0..space.basis.nrows())
                    .map(|r| space.basis[(r, kk)])
                    .collect();
                let q: Vec<C64> = eval_element(&v, mus, pe, z)
                    .into_iter()
                    .zip(&pb.out_scale)
                    .map(|(x, &s)| x * s)
                    .collect();
                fw.iter()
                    .map(|&j| {
                        q.iter()
                            .zip(&g)
                            .fold(C64::ZERO, |a, (&x, row)| a + x * row[j])
                    })
                    .collect()
            })
            .collect();
        cones.push(Mat::from_fn(2 * fw.len(), n, |r, kk| {
            let x = resp[kk][r / 2];
            if r % 2 == 0 {
                x.re
            } else {
                x.im
            }
        }));
        offsets.push(
            (0..2 * fw.len())
                .map(|r| match (r / 2 < nf, r % 2) {
                    (true, 0) => mv[0][r / 2].re,
                    (true, _) => mv[0][r / 2].im,
                    _ => 0.0,
                })
                .collect(),
        );
    }
    let pr = Program {
        n,
        cones,
        gains: Vec::new(),
        offsets,
    };
    let sol = pr.solve();
    // A solve stopped at reduced accuracy still gives a decoupling filter
    // (every element of the space decouples); its error is measured on the
    // realized filter, and the report says how the solve ended.
    let usable =
        sol.status == "AlmostSolved" && sol.t.is_finite() && sol.c.iter().all(|x| x.is_finite());
    if !sol.solved && !usable {
        return Err(NumError::Undefined(format!(
            "the matching program was not solved ({})",
            sol.status
        )));
    }
    Ok((sol.c, sol.t, (!sol.solved).then_some(sol.status)))
}
