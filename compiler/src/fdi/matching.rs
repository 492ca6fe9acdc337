//! Approximate model matching of a constant reference (`match M_r;` with
//! `approximate;`, Varga's AMMP, book §5.7, with the updating factor
//! `M = I`): residual `i` decouples the controls and disturbances and
//! minimizes the H∞ norm of its matching error `[R_f,i − M_r,i, R_w,i]`.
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
//! Without Varga's updating factor `M` a reference the plant cannot
//! follow at high frequency (a strictly proper actuator channel and a
//! constant `M_r`) has an error of at least `‖M_r,i‖` at infinity; dynamic
//! references and the updating factor are not built.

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
            row(sys, &all, m, opts)
                .map_err(|e| NumError::Undefined(format!("matching row {} of M_r: {e}", i + 1)))
        })
        .collect()
}

fn row(
    sys: &DescriptorSystem,
    all: &[bool],
    reference: &DescriptorSystem,
    opts: &FdiOptions,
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
    let pb = RowProblem::new(&model, opts)?;
    let least = search(&pb, opts, Until::LeastOrder)?
        .least_order
        .ok_or_else(|| NumError::Undefined("no decoupling filter sees the faults".into()))?;
    let k = least + EXTRA_ORDER;
    let an = search(&pb, opts, Until::Order(k))?;
    let design = an
        .design
        .clone()
        .ok_or_else(|| NumError::Undefined("the space of decoupling filters is empty".into()))?;
    let space = &design.space;
    let (n, pe) = (space.dim(), pb.pe());
    let mus = &space.poles;
    let [_, _, f, w, _] = group_ranges(&sys.groups);
    let ext = extended(sys);
    let fw: Vec<usize> = f.clone().chain(w.clone()).collect();
    // The grid: DC and 200 points two decades beyond the design range.
    let (lo, hi) = (pb.range.0 / 100.0, pb.range.1 * 100.0);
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
                .map(|r| match (r / 2 < f.len(), r % 2) {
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
    if !sol.solved {
        return Err(NumError::Undefined(format!(
            "the matching program was not solved ({})",
            sol.status
        )));
    }
    let element = space.element(&sol.c);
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
    let ge_fw = super::synthesis::fault_noise_channels(sys, opts);
    let r = series(&ge_fw, &q)?;
    // The error system [R_f − M_r,i, R_w] and its H∞ norm.
    let mut neg = reference.clone();
    neg.b = Mat::from_fn(neg.order(), fw.len(), |i, j| {
        if j < f.len() {
            neg.b[(i, j)]
        } else {
            0.0
        }
    });
    neg.d = Mat::from_fn(1, fw.len(), |_, j| {
        if j < f.len() {
            -reference.d[(0, j)]
        } else {
            0.0
        }
    });
    neg.c = &neg.c * -1.0;
    neg.ts = r.ts;
    neg.input_names = r.input_names.clone();
    neg.output_names = r.output_names.clone();
    neg.groups = r.groups;
    let err = crate::numerics::ops::parallel(&r, &neg)?;
    let (gamma, _) = crate::numerics::norms::hinf_norm(&err, None, &opts.tol)?;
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
        matching: Some(MatchReport {
            reference: (0..f.len()).map(|j| dc[(0, j)]).collect(),
            error: gamma,
            m_dc: 1.0,
            m_peak: 1.0,
            grid_gamma: Some(sol.t),
        }),
    })
}
