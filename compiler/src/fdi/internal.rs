//! The internal form of a residual filter on its own minimal realization:
//! `R = Q [G; I 0]` over chosen input channels, every decision about the
//! residual (stability and margins of `R`, DC gains, strong detectability
//! at a frequency, peak gains, the gap and the sensitivity condition) taken
//! on it, never on the series connection of `Q` with the plant.
//!
//! The series connection carries the plant's modes that `Q` cancels
//! (an integrator of the plant that the filter's zeros remove) as
//! uncontrollable or unobservable modes: its poles at those modes are not
//! poles of `R`, and evaluating it at such a pole is a product of
//! infinities. A minimal realization removes them; which modes go is a rank
//! decision, so the result is validated: its transfer matrix must equal
//! `Q(z) G_e(z)` column by column (to `1e-8` of `‖Q(z)‖ ‖G_e,j(z)‖`, with a floor of
//! `1e-14 ‖Q(z)‖ max_j ‖G_e,j(z)‖`) at
//! test points off the plant's and the filter's poles. Of the minimal
//! realizations at the tolerance in force, `1e-8` and `1e-6`, the smallest
//! that passes is kept (the tight one removes an exact cancellation only to
//! rounding when the plant's pole is multiple: a double integrator's Jordan
//! block comes out of the series realization as a cluster of radius `√ε`).

use super::FdiOptions;
use crate::numerics::complex::C64;
use crate::numerics::error::NumError;
use crate::numerics::ops::series;
use crate::numerics::{gminreal, DescriptorSystem};

fn col_norm(m: &[Vec<C64>], j: usize) -> f64 {
    m.iter().map(|r| r[j].abs().powi(2)).sum::<f64>().sqrt()
}

/// `R = Q·channels` (the channels a system whose outputs are `Q`'s inputs,
/// as [`super::extended`] or [`super::synthesis::fault_noise_channels`]
/// give) on a validated minimal realization (module docs).
pub fn internal_form(
    channels: &DescriptorSystem,
    q: &DescriptorSystem,
    opts: &FdiOptions,
) -> Result<DescriptorSystem, NumError> {
    let full = series(channels, q)?;
    let mut poles = crate::numerics::pencil::system_poles(channels, &opts.tol).finite_eigenvalues;
    poles.extend(crate::numerics::pencil::system_poles(q, &opts.tol).finite_eigenvalues);
    let pts = crate::numerics::region::spiral_points_off_poles(&poles, channels.ts);
    // Reference values: Q(z) G(z) as a product of the two evaluations.
    let reference: Vec<(C64, Vec<Vec<C64>>, f64, Vec<f64>)> = pts
        .iter()
        .filter_map(|&z| {
            let qz = q.eval(z)?;
            let gz = channels.eval(z)?;
            let qn = qz[0].iter().map(|x| x.abs().powi(2)).sum::<f64>().sqrt();
            let m = gz.first().map_or(0, |r| r.len());
            let gn: Vec<f64> = (0..m).map(|j| col_norm(&gz, j)).collect();
            let rz: Vec<Vec<C64>> = qz
                .iter()
                .map(|qr| {
                    (0..m)
                        .map(|j| {
                            qr.iter()
                                .zip(&gz)
                                .fold(C64::ZERO, |acc, (a, grow)| acc + *a * grow[j])
                        })
                        .collect()
                })
                .collect();
            Some((z, rz, qn, gn))
        })
        .collect();
    let valid = |r: &DescriptorSystem| -> bool {
        !reference.is_empty()
            && reference.iter().all(|(z, rz, qn, gn)| {
                let Some(mz) = r.eval(*z) else { return false };
                // A channel column at rounding level of the others (a
                // structurally zero column computed to `1e-17`) is held to
                // the same absolute floor as the rest.
                let floor = 1e-14 * qn * gn.iter().copied().fold(0.0, f64::max);
                (0..gn.len()).all(|j| {
                    let diff = mz
                        .iter()
                        .zip(rz)
                        .map(|(a, b)| (a[j] - b[j]).abs().powi(2))
                        .sum::<f64>()
                        .sqrt();
                    diff <= 1e-8 * qn * gn[j] + 1e-14 * col_norm(rz, j) + floor
                })
            })
    };
    let r0 = opts.tol.rtol.unwrap_or(super::FDI_RTOL);
    let mut best: Option<DescriptorSystem> = None;
    for r in [r0, 1e-8, 1e-6] {
        if r < r0 {
            continue;
        }
        let mut t = opts.tol;
        t.rtol = Some(r);
        let Ok(m) = gminreal(&full, &t) else { continue };
        if best.as_ref().is_some_and(|b| m.order() >= b.order()) {
            continue;
        }
        if valid(&m) {
            best = Some(m);
        }
    }
    // A boundary pole whose residue is rounding (a plant integrator the
    // filter cancels to rounding, whose coupling in the series realization
    // is too large in absolute terms for a rank decision to remove it):
    // dropped by a modal split when the rest still equals `Q G` at every
    // test point. Its value at that pole would otherwise be a quotient of
    // two roundings.
    if let Some(b) = best.as_mut() {
        drop_rounding_boundary_poles(b, &valid, opts);
    }
    let mut out = best.unwrap_or(full);
    out.input_names = channels.input_names.clone();
    out.groups = channels.groups;
    out.output_names = q.output_names.clone();
    Ok(out)
}

/// The modal split of [`internal_form`]'s boundary poles (continuous: real
/// part within `1e-6` of the imaginary axis; discrete: modulus within
/// `1e-6` of 1), one pole (or conjugate pair) at a time.
fn drop_rounding_boundary_poles(
    r: &mut DescriptorSystem,
    valid: &dyn Fn(&DescriptorSystem) -> bool,
    opts: &FdiOptions,
) {
    let ts = r.ts;
    let on_boundary = |z: C64| match ts {
        Some(_) => (z.abs() - 1.0).abs() <= 1e-6,
        None => z.re.abs() <= 1e-6 * z.abs().max(1.0),
    };
    for _ in 0..r.order() {
        let poles = crate::numerics::pencil::system_poles(r, &opts.tol).finite_eigenvalues;
        let mut dropped = false;
        for p in poles
            .iter()
            .copied()
            .filter(|&z| on_boundary(z) && z.im >= 0.0)
        {
            let near = |z: C64| {
                let rad = 1e-6 * p.abs().max(1.0);
                (z - p).abs() <= rad || (z - C64::new(p.re, -p.im)).abs() <= rad
            };
            let Ok(sp) = crate::numerics::split::split_by(r, &opts.tol, near) else {
                continue;
            };
            let mut rest = sp.unstable;
            rest.d = sp.stable.d.clone();
            if rest.order() < r.order() && valid(&rest) {
                *r = rest;
                dropped = true;
                break;
            }
        }
        if !dropped {
            break;
        }
    }
}
