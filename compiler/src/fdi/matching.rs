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
//! The product space (continuous time): the space `V_ε` of the largest
//! minimal index (whose elements span the nullspace; with `combine`, the
//! combination) times Takenaka–Malmquist functions `1, φ₀ … φ₇`
//! (orthonormal in H2, real poles geometric from the design points'
//! range, kept apart from the design points). (`V_K` times the functions
//! was tried: its filters' realizations cancel, their errors depend on the
//! realization of the plant.) A product of a decoupling row and a scalar decouples
//! exactly, so the space grows without the partial fractions of more
//! design points (which lose exact decoupling to rounding). The program
//! runs on an orthonormal basis of the products' span; the filter is
//! realized with order `K + 8` and exact poles ([`product_filter`]), and
//! its decoupling refined by a projection with its poles fixed
//! ([`refine_decoupling`]). It replaces the design points' filter when its
//! realized error is smaller by [`PRODUCT_GAIN`] and it decouples within
//! half the verification's limit. On Ex. 5.16 this moves the errors from
//! 21 % and 23 % above the independent infima to 0.25 % and 0.001 %.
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

pub use super::synthesis::{MatchNorm, UpdateFactor};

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

/// One row of approximate model matching (Varga's AMMP): the space, the
/// cone program over the frequency grid, the realized filter and its
/// report. (Long, about 200 lines: the program's assembly and the reading
/// of its solution share the grid and the scalings.)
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
    // The product space's factor (below): the combination itself, or the
    // space of the largest minimal index (which spans the nullspace).
    let (an, space, combined, base) = match combination {
        Some(h) => {
            let cmb = super::combination::Combination::new(&model, h, opts)?;
            let (mus, an) = super::combination::points(&pb, opts, cmb.order() + EXTRA_ORDER)?;
            let space = cmb.matching_space(&mus, &pb.out_scale)?;
            let report = super::combination::CombinationReport {
                row: h.to_vec(),
                order: mus.len(),
            };
            let base = cmb
                .design(&mus[..cmb.order()], &pb.out_scale)
                .ok()
                .map(|d| d.space);
            (an, space, Some(report), base)
        }
        None => {
            let an = search(&pb, opts, Until::Order(least + EXTRA_ORDER))?;
            let space = an.design.as_ref().map(|d| d.space.clone()).ok_or_else(|| {
                NumError::Undefined("the space of decoupling filters is empty".into())
            })?;
            let top = search(&pb, opts, Until::AllIndices)?
                .degrees
                .iter()
                .copied()
                .max()
                .unwrap_or(least)
                .max(least);
            let base = search(&pb, opts, Until::Order(top))
                .ok()
                .and_then(|a| a.design.map(|d| d.space));
            (an, space, None, base)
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
    let measure = |q: &DescriptorSystem, reduce: bool| {
        measured(q, &ext, &ge_fw, reference, fw.len(), opts, reduce)
    };
    let (mut q, mut r, mut gamma) = measure(&q, true)?;
    let (mut program_gamma, mut solver, mut basis) = (
        program_gamma,
        solver,
        format!("V_{} ({} design points)", mus.len(), mus.len()),
    );
    // The product space (continuous time): the space that spans the
    // nullspace (or the combination) times the orthonormal functions; its
    // filter wins when its realized error is smaller by PRODUCT_GAIN and it
    // decouples within half the verification's limit.
    for factor in base.iter().filter(|_| pb.ts.is_none()) {
        let Some((qp, rp, g, gp, sp, label)) = product_candidate(
            factor,
            &pb,
            plant_range,
            &ge_fw,
            reference,
            f.len(),
            opts,
            &measure,
        ) else {
            continue;
        };
        // Refined (on its minimal realization, then measured as it is) only
        // when it leaks: the projection moves the filter off the optimum.
        let limit = 0.5 * super::verify::DECOUPLING_LIMIT;
        let leak_of = |q: &DescriptorSystem| -> Result<f64, NumError> {
            Ok(super::verify::decoupling_residual(sys, q, &series(&ext, q)?, opts).0)
        };
        let (qp, rp, g, leak) = match leak_of(&qp)? {
            leak if leak <= limit => (qp, rp, g, leak),
            _ => {
                let Ok((qr, rr, gr)) = measure(&refine_decoupling(&qp, sys, opts), false) else {
                    continue;
                };
                let leak = leak_of(&qr)?;
                (qr, rr, gr, leak)
            }
        };
        if g < gamma * (1.0 - PRODUCT_GAIN) && leak <= limit {
            (q, r, gamma, program_gamma, solver, basis) = (qp, rp, g, gp, sp, label);
        }
    }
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
        as_noise: Vec::new(),
        matching: Some(MatchReport {
            reference: (0..f.len()).map(|j| dc[(0, j)]).collect(),
            error: gamma,
            m_dc: 1.0,
            m_peak: 1.0,
            grid_gamma: Some(program_gamma),
            solver,
            basis: Some(basis),
            norm: Some(opts.matching_norm),
            update,
            unit: None,
            reference_error: None,
        }),
    })
}

/// The number of orthonormal functions of the product space.
pub const ORTHONORMAL_TERMS: usize = 8;
/// A product space's filter (of higher order) replaces the space's own
/// only when its error is smaller by this fraction.
pub const PRODUCT_GAIN: f64 = 1e-3;
/// The relative distance kept between the functions' poles and the design
/// points (close poles make the filter's partial fractions cancel).
const SEPARATION: f64 = 0.05;

/// A realized filter (inputs unscaled): minimal, standard, balanced, named;
/// its internal form `R` and the norm of its error `[R_f − M_r,i, R_w]`.
fn measured(
    q: &DescriptorSystem,
    ext: &DescriptorSystem,
    ge_fw: &DescriptorSystem,
    reference: &DescriptorSystem,
    mfw: usize,
    opts: &FdiOptions,
    reduce: bool,
) -> Result<(DescriptorSystem, DescriptorSystem, f64), NumError> {
    let pe = ext.noutputs();
    let mut q = if reduce {
        crate::numerics::gss2ss(&crate::numerics::gminreal(q, &opts.tol)?, &opts.tol)?
    } else {
        q.clone()
    };
    q.input_names = ext.output_names.clone();
    q.groups = InputGroups {
        controls: pe,
        ..Default::default()
    };
    let q = crate::numerics::ops::balance_states(&q);
    let r = series(ge_fw, &q)?;
    let mut neg = on_fault_and_noise(reference, mfw);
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
    Ok((q, r, gamma))
}

/// `m` real poles `−a₀ … −a_{m−1}`, increasing geometrically from the
/// design range's low end (which a stability degree has moved beyond it)
/// by the ratio that spans the range (at least 1.251), those within a
/// relative [`SEPARATION`] of a design point `mus` skipped (the filter's
/// realization needs the design points apart from the functions' poles).
fn orthonormal_poles(range: (f64, f64), m: usize, mus: &[f64]) -> Vec<f64> {
    // (The search's design points lie in [lo/2, 2 hi].)
    let (lo, hi) = (range.0.max(1e-12) / 2.0, 2.0 * range.1.max(range.0));
    // (At least 1.251, not 1.25: no pole on a tie of the printed digits.)
    let ratio = (hi / lo).powf(1.0 / (m.max(2) - 1) as f64).max(1.251);
    let mut out = Vec::with_capacity(m);
    let mut a = lo;
    while out.len() < m {
        if !mus.iter().any(|&mu| (mu + a).abs() <= SEPARATION * a) {
            out.push(a);
        }
        a *= ratio;
    }
    out
}

/// `φ_m(z)` of [`orthonormal_network`]:
/// `√(2a_m) Π_{l<m} (z − a_l) / Π_{l≤m} (z + a_l)`.
fn orthonormal_value(a: &[f64], m: usize, z: C64) -> C64 {
    let num = (0..m).fold(C64::real((2.0 * a[m]).sqrt()), |acc, l| {
        acc * (z - C64::real(a[l]))
    });
    (0..=m).fold(num, |acc, l| acc / (z + C64::real(a[l])))
}

/// The filter `Σ_k f_k B̃_k` of product coordinates `coords` (`f₀ = 1`,
/// `f_{j+1} = φ_j`, `B̃_k = Σ_e θ_{e,k} B_e` in `space`, scaled
/// coordinates) in a realization of order `K + m` with exact poles: with
/// `B̃_k = D̃_k + Σᵢ R̃_{k,i}/(s − μᵢ)`,
///
/// `Q = D̃₀ + Σᵢ ρᵢ/(s − μᵢ) + Σ_j τ_j φ_j`,  `ρᵢ = Σ_k f_k(μᵢ) R̃_{k,i}`,
///
/// the rest strictly proper with poles at the `−a_j` alone: the transposed
/// chain of [`orthonormal_network`] with an input matrix in closed form
/// (below). The design points are diagonal states (no partial fractions
/// between close poles, no fitting).
fn product_filter(
    space: &crate::numerics::annihilator::Annihilators,
    coords: &[f64],
    a: &[f64],
    pe: usize,
) -> DescriptorSystem {
    let (ne, m, mus) = (space.dim(), a.len(), &space.poles);
    let k = mus.len();
    let parts: Vec<Vec<f64>> = (0..=m)
        .map(|f| {
            let th: Vec<f64> = (0..ne).map(|e| coords[e * (m + 1) + f]).collect();
            space.element(&th)
        })
        .collect();
    let f_at = |f: usize, z: C64| {
        if f == 0 {
            C64::ONE
        } else {
            orthonormal_value(a, f - 1, z)
        }
    };
    let d0 = &parts[0][..pe];
    let mut rho = vec![vec![0.0; pe]; k];
    for (i, &mu) in mus.iter().enumerate() {
        for (f, part) in parts.iter().enumerate() {
            let w = f_at(f, C64::real(mu)).re;
            for c in 0..pe {
                rho[i][c] += w * part[(i + 1) * pe + c];
            }
        }
    }
    // The functions' part, exactly: with φ_j = c_j (sI − A)⁻¹ b (the chain),
    // `(φ_j(s) − φ_j(μ))/(s − μ) = −c_j (sI − A)⁻¹ (μI − A)⁻¹ b`, so in the
    // transposed chain `bᵀ (sI − Aᵀ)⁻¹ B_T` the input matrix is
    // `B_T = Σ_j c_jᵀ D̃_{j+1} − Σ_{i,j} (μᵢI − Aᵀ)⁻¹ c_jᵀ R̃_{j+1,i}`.
    let net = orthonormal_network(a);
    let ct = Mat::from_fn(m, m, |r, j| net.c[(j + 1, r)]);
    let mut bt = Mat::from_fn(m, pe, |r, c| {
        (0..m).map(|j| ct[(r, j)] * parts[j + 1][c]).sum()
    });
    for (i, &mu) in mus.iter().enumerate() {
        let shifted = Mat::from_fn(m, m, |r, j| {
            f64::from(u8::from(r == j)) * mu - net.a[(j, r)]
        });
        let x = faer::linalg::solvers::Solve::solve(&shifted.full_piv_lu(), &ct);
        for r in 0..m {
            for c in 0..pe {
                let v: f64 = (0..m)
                    .map(|j| x[(r, j)] * parts[j + 1][(i + 1) * pe + c])
                    .sum();
                bt[(r, c)] -= v;
            }
        }
    }
    let nn = k + m;
    let am = Mat::from_fn(nn, nn, |i, j| match (i < k, j < k) {
        (true, true) if i == j => mus[i],
        (false, false) => net.a[(j - k, i - k)],
        _ => 0.0,
    });
    let bm = Mat::from_fn(
        nn,
        pe,
        |i, c| {
            if i < k {
                rho[i][c]
            } else {
                bt[(i - k, c)]
            }
        },
    );
    let cm = Mat::from_fn(1, nn, |_, j| if j < k { 1.0 } else { net.b[(j - k, 0)] });
    let dm = Mat::from_fn(1, pe, |_, c| d0[c]);
    let mut q = DescriptorSystem::standard(am, bm, cm, dm);
    q.output_names = vec!["r".into()];
    q
}

/// The Takenaka–Malmquist functions of the real poles `−aᵢ`,
/// `φ₀ = √(2a₀)/(s + a₀)`, `φᵢ = φᵢ₋₁ √(aᵢ/aᵢ₋₁) (s − aᵢ₋₁)/(s + aᵢ)`
/// (orthonormal in H2), with the constant `1` first: one input, outputs
/// `[1, φ₀, …, φ_{m−1}]`. The states are the functions' outputs
/// (`xᵢ = φᵢ v`, so the controllability Gramian is `I`):
/// `ẋᵢ = −aᵢ xᵢ + κᵢ (ẋᵢ₋₁ − aᵢ₋₁ xᵢ₋₁)`, `κᵢ = √(aᵢ/aᵢ₋₁)`, a lower
/// triangular `A` with entries of the size of the poles.
fn orthonormal_network(a: &[f64]) -> DescriptorSystem {
    let m = a.len();
    let mut am = Mat::<f64>::zeros(m, m);
    let mut b = Mat::<f64>::zeros(m, 1);
    for i in 0..m {
        if i == 0 {
            b[(0, 0)] = (2.0 * a[0]).sqrt();
        } else {
            let kappa = (a[i] / a[i - 1]).sqrt();
            for j in 0..i {
                am[(i, j)] = kappa * am[(i - 1, j)];
            }
            am[(i, i - 1)] -= kappa * a[i - 1];
            b[(i, 0)] = kappa * b[(i - 1, 0)];
        }
        am[(i, i)] = -a[i];
    }
    let cm = Mat::from_fn(m + 1, m, |r, j| f64::from(u8::from(r == j + 1)));
    let d = Mat::from_fn(m + 1, 1, |i, _| if i == 0 { 1.0 } else { 0.0 });
    DescriptorSystem::standard(am, b, cm, d)
}

/// The product space's elements as one system (inputs `[y; u]` unscaled):
/// output `e (m + 1) + j` is basis element `e` of `space` times function `j`
/// of [`orthonormal_network`]. Each element decouples exactly as its factor
/// from `space` does (a scalar factor), so the space grows without the
/// partial fractions of more design points.
fn product_elements(
    space: &crate::numerics::annihilator::Annihilators,
    out_scale: &[f64],
    poles: &[f64],
) -> DescriptorSystem {
    let basis = basis_system(space, out_scale, None);
    let net = orthonormal_network(poles);
    let (ne, m) = (space.dim(), poles.len());
    let (nb, nn) = (basis.order(), net.order());
    let n = nb + ne * nn;
    let pe = basis.ninputs();
    // States: the basis', then one chain per element driven by its output.
    let a = Mat::from_fn(n, n, |i, j| {
        if i < nb {
            if j < nb {
                basis.a[(i, j)]
            } else {
                0.0
            }
        } else {
            let (e, r) = ((i - nb) / nn, (i - nb) % nn);
            if j < nb {
                net.b[(r, 0)] * basis.c[(e, j)]
            } else if (j - nb) / nn == e {
                net.a[(r, (j - nb) % nn)]
            } else {
                0.0
            }
        }
    });
    let b = Mat::from_fn(n, pe, |i, c| {
        if i < nb {
            basis.b[(i, c)]
        } else {
            let (e, r) = ((i - nb) / nn, (i - nb) % nn);
            net.b[(r, 0)] * basis.d[(e, c)]
        }
    });
    let c = Mat::from_fn(ne * (m + 1), n, |o, j| {
        let (e, k) = (o / (m + 1), o % (m + 1));
        if j < nb {
            net.d[(k, 0)] * basis.c[(e, j)]
        } else if (j - nb) / nn == e {
            net.c[(k, (j - nb) % nn)]
        } else {
            0.0
        }
    });
    let d = Mat::from_fn(ne * (m + 1), pe, |o, cc| {
        let (e, k) = (o / (m + 1), o % (m + 1));
        net.d[(k, 0)] * basis.d[(e, cc)]
    });
    DescriptorSystem::standard(a, b, c, d)
}

/// The best filter over the product space `factor` × the orthonormal
/// functions: its realization, internal form, realized error, the program's
/// optimum and status, and a description of the space (`None` when the
/// program or the realization fails).
#[allow(clippy::too_many_arguments, clippy::type_complexity)]
fn product_candidate(
    factor: &crate::numerics::annihilator::Annihilators,
    pb: &RowProblem,
    plant_range: (f64, f64),
    ge_fw: &DescriptorSystem,
    reference: &DescriptorSystem,
    nf: usize,
    opts: &FdiOptions,
    measure: &dyn Fn(
        &DescriptorSystem,
        bool,
    ) -> Result<(DescriptorSystem, DescriptorSystem, f64), NumError>,
) -> Option<(
    DescriptorSystem,
    DescriptorSystem,
    f64,
    f64,
    Option<String>,
    String,
)> {
    let pe = pb.pe();
    let poles = orthonormal_poles(pb.range, ORTHONORMAL_TERMS, &factor.poles);
    let all = product_elements(factor, &pb.out_scale, &poles);
    // The products are redundant (a product of two partial fractions is a
    // sum of them): the program runs on an orthonormal basis of their span,
    // sampled on the imaginary axis.
    let span = span_basis(&all, &poles);
    let mut elements = all.clone();
    elements.c = span.transpose() * &all.c;
    elements.d = span.transpose() * &all.d;
    let channels = series(ge_fw, &elements).ok()?;
    let mfw = ge_fw.ninputs();
    let (cr, gp, sp) = match opts.matching_norm {
        MatchNorm::H2 => h2_program(&channels, &on_fault_and_noise(reference, mfw), &opts.tol)
            .map(|(c, g)| (c, g, None)),
        MatchNorm::Hinf => hinf_program_on(&hinf_grid(pb, plant_range), &channels, nf, reference),
    }
    .ok()?;
    let cp: Vec<f64> = (0..span.nrows())
        .map(|i| (0..cr.len()).map(|j| span[(i, j)] * cr[j]).sum())
        .collect();
    // (The filter over the design points and the functions' poles: a
    // realization of order K + m with exact poles, not a reduction of the
    // product realization.)
    let mut qp = product_filter(factor, &cp, &poles, pe);
    for c in 0..pe {
        let sc = pb.out_scale[c];
        for r in 0..qp.order() {
            qp.b[(r, c)] *= sc;
        }
        qp.d[(0, c)] *= sc;
    }
    let (qp, rp, g) = measure(&qp, true).ok()?;
    let label = format!(
        "V_{} ({} elements) times {} orthonormal functions (poles {})",
        factor.poles.len(),
        factor.dim(),
        poles.len(),
        poles
            .iter()
            .map(|a| format!("{:.4}", -a))
            .collect::<Vec<_>>()
            .join(", ")
    );
    Some((qp, rp, g, gp, sp, label))
}

/// The decoupling filter nearest `q` with the same poles and `C`: `Q(s) =
/// D + C (sI − A)⁻¹ B` is linear in `(B, D)`, and `Q [G_u G_d; I 0] = 0` at
/// the verification's frequencies (and at as many real points) is a linear
/// system `M x = 0` in `x = (D, B)`, each equation scaled by the sizes of
/// its terms (the verification's relative measure); `x` is projected on
/// its nullspace (`x − M⁺ M x`). A filter assembled from many elements
/// carries their rounding as a leak of the decoupled inputs of about
/// `1e-8` of its size where it is small; the projection removes it, and
/// moves the filter by as much.
fn refine_decoupling(
    q: &DescriptorSystem,
    sys: &DescriptorSystem,
    opts: &FdiOptions,
) -> DescriptorSystem {
    let [u, d, _, _, _] = group_ranges(&sys.groups);
    let ge = extended(sys);
    let cols: Vec<usize> = (u.start..d.end).collect();
    let (n, pe) = (q.order(), q.ninputs());
    if cols.is_empty() || ge.noutputs() != pe {
        return q.clone();
    }
    let plant = crate::numerics::pencil::system_poles(sys, &opts.tol).finite_eigenvalues;
    let filter = crate::numerics::pencil::system_poles(q, &opts.tol).finite_eigenvalues;
    let mut points: Vec<C64> = super::freq::grid(sys, opts)
        .into_iter()
        .map(|w| frequency_point(w, sys.ts))
        .collect();
    let reals: Vec<C64> = points
        .iter()
        .map(|z| C64::real(z.abs().max(1e-3)))
        .collect();
    points.extend(reals);
    let clear = |z: C64, poles: &[C64]| {
        poles
            .iter()
            .all(|&p| (z - p).abs() > 1e-6 * p.abs().max(1.0))
    };
    let mut rows: Vec<Vec<f64>> = Vec::new();
    for z in points
        .into_iter()
        .filter(|&z| clear(z, &plant) && clear(z, &filter))
    {
        let Some(g) = ge.eval(z) else { continue };
        // w = C (zI − A)⁻¹ (one row): (zI − A)ᵀ wᵀ = Cᵀ.
        let mt: Vec<Vec<C64>> = (0..n)
            .map(|i| {
                (0..n)
                    .map(|j| {
                        let e = if i == j { z } else { C64::ZERO };
                        e - C64::real(q.a[(j, i)])
                    })
                    .collect()
            })
            .collect();
        let rhs: Vec<Vec<C64>> = (0..n).map(|i| vec![C64::real(q.c[(0, i)])]).collect();
        let Some(wt) = crate::numerics::complex::solve_complex(mt, rhs) else {
            continue;
        };
        let w: Vec<C64> = wt.iter().map(|r| r[0]).collect();
        let wn = w.iter().map(|x| x.abs().powi(2)).sum::<f64>().sqrt() + 1.0;
        for &j in &cols {
            let gn = (0..pe).map(|c| g[c][j].abs().powi(2)).sum::<f64>().sqrt();
            if !(gn > 0.0 && gn.is_finite()) {
                continue;
            }
            let scale = 1.0 / (gn * wn);
            // Unknowns: D_c (pe), then B_{i,c} (row-major over i).
            let coef: Vec<C64> = (0..pe)
                .map(|c| g[c][j])
                .chain(
                    (0..n)
                        .flat_map(|i| (0..pe).map(move |c| (i, c)))
                        .map(|(i, c)| w[i] * g[c][j]),
                )
                .collect();
            rows.push(coef.iter().map(|x| x.re * scale).collect());
            rows.push(coef.iter().map(|x| x.im * scale).collect());
        }
    }
    let nx = (n + 1) * pe;
    if rows.is_empty() {
        return q.clone();
    }
    let mm = Mat::from_fn(rows.len(), nx, |i, j| rows[i][j]);
    let x = Mat::from_fn(nx, 1, |j, _| {
        if j < pe {
            q.d[(0, j)]
        } else {
            q.b[((j - pe) / pe, (j - pe) % pe)]
        }
    });
    let mx = &mm * &x;
    let dx = crate::numerics::linalg::lstsq_min_norm(mm.as_ref(), mx.as_ref(), 1e-13);
    let mut out = q.clone();
    for j in 0..nx {
        let v = x[(j, 0)] - dx[(j, 0)];
        if j < pe {
            out.d[(0, j)] = v;
        } else {
            out.b[((j - pe) / pe, (j - pe) % pe)] = v;
        }
    }
    out
}

/// An orthonormal basis (columns, in the coordinates of `all`'s outputs) of
/// the span of the functions `all` realizes: the right singular vectors of
/// their values on the imaginary axis (DC, and a logarithmic grid two
/// decades around the poles `a`) above `1e-10 σ₁`.
fn span_basis(all: &DescriptorSystem, a: &[f64]) -> Mat<f64> {
    let (ne, pe) = (all.noutputs(), all.ninputs());
    let lo = a.iter().copied().fold(f64::INFINITY, f64::min) / 100.0;
    let hi = a.iter().copied().fold(0.0, f64::max) * 100.0;
    let n = 4 * ne + 16;
    let mut rows: Vec<Vec<f64>> = Vec::new();
    for j in 0..=n {
        let om = if j == 0 {
            0.0
        } else {
            lo * (hi / lo).powf((j - 1) as f64 / (n - 1) as f64)
        };
        let Some(v) = all.eval(C64::new(0.0, om)) else {
            continue;
        };
        for c in 0..pe {
            rows.push((0..ne).map(|e| v[e][c].re).collect());
            rows.push((0..ne).map(|e| v[e][c].im).collect());
        }
    }
    let m = Mat::from_fn(rows.len(), ne, |i, j| rows[i][j]);
    let Ok(svd) = m.thin_svd() else {
        return Mat::from_fn(ne, ne, |i, j| f64::from(u8::from(i == j)));
    };
    let (sv, v) = (svd.S().column_vector(), svd.V());
    let s1 = (0..sv.nrows()).map(|i| sv[i]).fold(0.0, f64::max);
    let keep: Vec<usize> = (0..sv.nrows()).filter(|&i| sv[i] > 1e-8 * s1).collect();
    Mat::from_fn(ne, keep.len(), |i, j| v[(i, keep[j])])
}

/// The H∞ grid of the module docs: DC, 200 points two decades beyond the
/// plant's range (and the design points' when a stability degree moved
/// them), and one far above it.
fn hinf_grid(pb: &RowProblem, range: (f64, f64)) -> Vec<f64> {
    let (lo, hi) = (range.0 / 100.0, range.1.max(pb.range.1) * 100.0);
    let mut freqs = vec![0.0];
    freqs.extend((0..200).map(|j| lo * (hi / lo).powf(j as f64 / 199.0)));
    freqs.push(hi * 1e4);
    if let Some(ts) = pb.ts {
        freqs.retain(|&om| om < std::f64::consts::PI / ts);
    }
    freqs
}

/// The H∞ program over the elements of `channels` (one output per element,
/// inputs the faults then the noise): the coordinates minimizing the grid
/// peak of `‖Σ θ_e channels_e − [M_r,i, 0]‖`, that peak, and the solver's
/// status when not `Solved`.
fn hinf_program_on(
    freqs: &[f64],
    channels: &DescriptorSystem,
    nf: usize,
    reference: &DescriptorSystem,
) -> Result<(Vec<f64>, f64, Option<String>), NumError> {
    let n = channels.noutputs();
    let mut cones = Vec::new();
    let mut offsets = Vec::new();
    for &om in freqs {
        let z = frequency_point(om, channels.ts);
        let (Some(g), Some(mv)) = (channels.eval(z), reference.eval(z)) else {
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
        let (cone, offset) = frequency_cone(&g, &mv[0], nf);
        cones.push(cone);
        offsets.push(offset);
    }
    solve_matching(Program {
        n,
        cones,
        gains: Vec::new(),
        offsets,
    })
}

/// One frequency's cone of the H∞ program: the elements' responses
/// `resp[e][j]` to the faults then the noise, real and imaginary parts
/// stacked (one column per element), and the offset, the reference row
/// `mr` on the `nf` faults (zero on the noise).
fn frequency_cone(resp: &[Vec<C64>], mr: &[C64], nf: usize) -> (Mat<f64>, Vec<f64>) {
    let mfw = resp.first().map_or(0, |r| r.len());
    let part = |x: C64, r: usize| if r.is_multiple_of(2) { x.re } else { x.im };
    let cone = Mat::from_fn(2 * mfw, resp.len(), |r, e| part(resp[e][r / 2], r));
    let offset = (0..2 * mfw)
        .map(|r| if r / 2 < nf { part(mr[r / 2], r) } else { 0.0 })
        .collect();
    (cone, offset)
}

/// The cone program's solution; a solve that ended `AlmostSolved` is kept
/// (every element decouples; the realized filter's error is measured), with
/// its status.
fn solve_matching(pr: Program) -> Result<(Vec<f64>, f64, Option<String>), NumError> {
    let sol = pr.solve();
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
    let freqs = hinf_grid(pb, range);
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
        let (cone, offset) = frequency_cone(&resp, &mv[0], nf);
        cones.push(cone);
        offsets.push(offset);
    }
    solve_matching(Program {
        n,
        cones,
        gains: Vec::new(),
        offsets,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The functions are orthonormal in H2: the network's controllability
    /// Gramian (its states are the functions' outputs) is the identity, and
    /// its outputs are the closed forms `φ_m`.
    #[test]
    fn orthonormal_functions() {
        let a = [0.7, 1.3, 2.9, 3.0, 11.0, 40.0];
        let net = orthonormal_network(&a);
        let bb = &net.b * net.b.transpose();
        let p = crate::numerics::equations::lyap(net.a.as_ref(), bb.as_ref()).unwrap();
        for i in 0..a.len() {
            for j in 0..a.len() {
                let want = f64::from(u8::from(i == j));
                assert!(
                    (p[(i, j)] - want).abs() < 1e-12,
                    "P[{i},{j}] = {}",
                    p[(i, j)]
                );
            }
        }
        let z = C64::new(0.4, 2.5);
        let v = net.eval(z).unwrap();
        assert!((v[0][0] - C64::ONE).abs() < 1e-15);
        for m in 0..a.len() {
            let w = orthonormal_value(&a, m, z);
            assert!((v[m + 1][0] - w).abs() < 1e-13 * w.abs().max(1.0), "φ_{m}");
        }
    }

    /// The filter of product coordinates (order `K + m`, exact poles) is
    /// the combination of the product elements it stands for, at points
    /// off the axis too, to rounding relative to the row's size.
    #[test]
    fn product_filter_is_the_combination() {
        // A small space by hand: two points, three elements on pe = 2 inputs.
        let mus = vec![-1.5, -4.0];
        let (pe, k) = (2, mus.len());
        let cols: Vec<Vec<f64>> = vec![
            vec![1.0, 0.0, 0.5, -1.0, 0.0, 2.0],
            vec![0.0, 1.0, -0.3, 0.2, 1.0, 0.0],
            vec![0.2, 0.1, 0.0, 0.0, -0.7, 0.4],
        ];
        let basis = crate::numerics::annihilator::orthonormal_columns(&cols, (k + 1) * pe);
        let space = crate::numerics::annihilator::Annihilators {
            poles: mus.clone(),
            p: pe,
            basis,
            sigma: Vec::new(),
            rank: 0,
            threshold: 0.0,
        };
        let a = orthonormal_poles((2.0, 10.0), 5, &mus);
        assert!(a
            .iter()
            .all(|&x| mus.iter().all(|&m| (m + x).abs() > SEPARATION * x)));
        let all = product_elements(&space, &[1.0, 1.0], &a);
        let coords: Vec<f64> = (0..all.noutputs())
            .map(|i| ((i * 7 % 5) as f64 - 2.0) * 0.3)
            .collect();
        let q = product_filter(&space, &coords, &a, pe);
        assert_eq!(q.order(), k + a.len());
        for z in [
            C64::new(0.0, 0.0),
            C64::new(0.0, 3.0),
            C64::new(2.0, -1.0),
            C64::new(0.0, 50.0),
        ] {
            let e = all.eval(z).unwrap();
            let v = q.eval(z).unwrap();
            let size: f64 = (0..pe).map(|c| v[0][c].abs().powi(2)).sum::<f64>().sqrt();
            for c in 0..pe {
                let want = (0..coords.len()).fold(C64::ZERO, |acc, i| acc + e[i][c] * coords[i]);
                assert!(
                    (v[0][c] - want).abs() <= 1e-12 * size.max(1.0),
                    "at {z:?}: {:?} vs {want:?}",
                    v[0][c]
                );
            }
        }
    }
}
