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
    let s = gss2ss(r, &opts.tol)?;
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
        // Move the offending poles (and any unstable one) into the stability region.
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

/// Weak or strong structure, as the options ask.
pub fn structure(r: &DescriptorSystem, opts: &FdiOptions) -> Result<Vec<Vec<bool>>, NumError> {
    if opts.fd_freq.is_empty() {
        fditspec(r, opts)
    } else {
        fdisspec(r, &opts.fd_freq, opts)
    }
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
