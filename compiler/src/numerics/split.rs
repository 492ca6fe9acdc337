//! Additive stable–unstable decomposition `G = G_s + G_u` (SLICOT TB01KD,
//! Varga's `gsdec`), for a proper system.
//!
//! Method: standard form ([`super::gss2ss`]); real Schur form `A = Z S Zᵀ`
//! reordered so that the stable eigenvalues come first,
//! `S = [S₁₁ S₁₂; 0 S₂₂]`; the Sylvester equation `S₁₁ X − X S₂₂ = −S₁₂`
//! (uniquely solvable: the spectra are disjoint) gives the block-diagonalizing
//! `T = [I X; 0 I]`, and
//! `G_s = (S₁₁, B₁ − X B₂, C₁, D)`, `G_u = (S₂₂, B₂, C₁X + C₂, 0)` with
//! `[B₁; B₂] = Zᵀ B`, `[C₁ C₂] = C Z`.
//!
//! "Stable" means `Re λ < −δ` (continuous) or `|λ| < 1 − δ` (discrete) with
//! `δ = √ε · max(1, |λ|)`: an integrator computed as `±1e-14` counts as
//! unstable (marginal), so it is never truncated.

use super::descriptor::DescriptorSystem;
use super::equations::sylvester;
use super::error::NumError;
use super::schur::{real_schur, reorder, Eig};
use super::tolerances::Tolerances;
use faer::Mat;

/// The two parts of a system (`unstable` has the same inputs and outputs and `D = 0`).
#[derive(Clone, Debug)]
pub struct Split {
    pub stable: DescriptorSystem,
    pub unstable: DescriptorSystem,
}

/// Whether an eigenvalue is stable with the margin of the module docs.
pub fn is_stable(z: super::complex::C64, discrete: bool) -> bool {
    let delta = f64::EPSILON.sqrt() * z.abs().max(1.0);
    if discrete {
        z.abs() < 1.0 - delta
    } else {
        z.re < -delta
    }
}

/// The decomposition of the module docs.
pub fn stable_unstable(g: &DescriptorSystem, tol: &Tolerances) -> Result<Split, NumError> {
    let discrete = g.ts.is_some();
    split_by(g, tol, |z| is_stable(z, discrete))
}

/// `G = G₁ + G₂` where `G₁` has the poles `keep` selects and `G₂` the
/// others (`D` stays with `G₁`): the same method as the stable/unstable
/// split, with `keep` in place of stability (Split's `stable` is `G₁`).
pub fn split_by(
    g: &DescriptorSystem,
    tol: &Tolerances,
    keep: impl Fn(super::complex::C64) -> bool,
) -> Result<Split, NumError> {
    let s = super::gss2ss(g, tol)?;
    let n = s.order();
    let mut f = real_schur(s.a.as_ref());
    let n1 = reorder(&mut f, 0.0, |e| match e {
        Eig::Finite(z) => keep(z),
        Eig::Infinite => false,
    })
    .map_err(|r| {
        NumError::IllConditioned(format!(
            "reordering the Schur form for an additive split failed at block {} (residual {:.1e})",
            r.at, r.residual
        ))
    })?;
    let n2 = n - n1;
    let z = &f.z;
    let bt = z.transpose() * &s.b;
    let ct = &s.c * z;
    let s11 = f.s.submatrix(0, 0, n1, n1);
    let s12 = f.s.submatrix(0, n1, n1, n2);
    let s22 = f.s.submatrix(n1, n1, n2, n2);
    let x = if n1 == 0 || n2 == 0 {
        Mat::zeros(n1, n2)
    } else {
        let neg_s22 = -s22.to_owned();
        let neg_s12 = -s12.to_owned();
        sylvester(s11, neg_s22.as_ref(), neg_s12.as_ref())?
    };
    let b1 =
        bt.submatrix(0, 0, n1, s.ninputs()).to_owned() - &x * bt.submatrix(n1, 0, n2, s.ninputs());
    let b2 = bt.submatrix(n1, 0, n2, s.ninputs()).to_owned();
    let c1 = ct.submatrix(0, 0, s.noutputs(), n1).to_owned();
    let c2 = &c1 * &x + ct.submatrix(0, n1, s.noutputs(), n2);
    let part = |a: Mat<f64>, b: Mat<f64>, c: Mat<f64>, d: Mat<f64>, tag: &str| {
        let k = a.nrows();
        DescriptorSystem {
            e: None,
            a,
            b,
            c,
            d,
            ts: s.ts,
            state_names: (1..=k).map(|i| format!("{tag}{i}")).collect(),
            input_names: s.input_names.clone(),
            output_names: s.output_names.clone(),
            groups: s.groups,
        }
    };
    Ok(Split {
        stable: part(s11.to_owned(), b1, c1, s.d.clone(), "xs"),
        unstable: part(
            s22.to_owned(),
            b2,
            c2,
            Mat::zeros(s.noutputs(), s.ninputs()),
            "xu",
        ),
    })
}
