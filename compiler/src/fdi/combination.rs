//! A fixed combination of the output estimation errors (`combine H;`,
//! Varga's design matrix `HDesign` on the basis `[I, −G_u]`, the
//! `nullspace = false` option of `afdsyn`/`ammsyn`): residual `i` is
//!
//! `r = hᵢ (y − G_u u)`,  `Q_h = hᵢ [I, −G_u]` on `[y; u]`,
//!
//! a decoupling filter whenever nothing but the known inputs is decoupled
//! (`[I, −G_u] [G_u; I] = 0`). Its order is the McMillan degree `k` of
//! `hᵢ G_u` (a combination can see fewer modes than the plant has).
//!
//! In the coordinates of the least-order search ([`crate::numerics::annihilator`]:
//! rows `D_Q + Σ Rⱼ/(λ − μⱼ)` over `k` design points) the combination is
//! the element `Q_h d/φ_μ` with `d = Π (λ − πⱼ)` over the poles of `Q_h`
//! and `φ_μ = Π (λ − μⱼ)`:
//!
//! `D_Q = Q_h(∞) = hᵢ [I, −D_u]`,  `Rⱼ = Q_h(μⱼ) d(μⱼ) / Π_{l≠j} (μⱼ − μ_l)`
//!
//! (the residues of the polynomial row `N = d Q_h` over `φ_μ`), so the
//! synthesis' one path — poles placed on the same numerator, the
//! normalization, the approximate step, verification — serves it: with the
//! poles of `Q_h` as targets the filter is `Q_h` itself; those outside the
//! stability region (an integrator of the plant, a pole slower than the
//! stability degree) are moved to the stability degree, which is Varga's
//! coprime stabilization of the basis.
//!
//! For approximate matching the filters are `q Q_h` with `q` a stable
//! scalar of order `K` ([`Combination::matching_space`]): the combination
//! fixes the direction, the program chooses the dynamics.

use super::FdiOptions;
use crate::numerics::annihilator::{eval_element, orthonormal_columns, Annihilators};
use crate::numerics::complex::C64;
use crate::numerics::error::NumError;
use crate::numerics::{DescriptorSystem, InputGroups};
use faer::Mat;

/// What the report says of a combination: the residual's row `h` of
/// `h (y − G_u u)` and the order of `h [I, −G_u]` (the order verification
/// allows, with the approximate step's factor).
#[derive(Clone, Debug, serde::Serialize)]
pub struct CombinationReport {
    pub row: Vec<f64>,
    pub order: usize,
}

/// `Q_h = h [I, −G_u]` for one residual.
#[derive(Clone, Debug)]
pub struct Combination {
    h: Vec<f64>,
    /// A minimal realization of `h G_u` in standard form.
    hg: DescriptorSystem,
    /// The poles of `Q_h`.
    pub poles: Vec<C64>,
}

impl Combination {
    /// The combination `h` (one entry per measured output) on the row
    /// model `sys` (controls, then what the row decouples, then faults).
    pub fn new(sys: &DescriptorSystem, h: &[f64], opts: &FdiOptions) -> Result<Self, NumError> {
        let [u, d, ..] = super::group_ranges(&sys.groups);
        if !d.is_empty() {
            return Err(NumError::Undefined(
                "a combination of y − G_u u decouples the known inputs alone, and this residual must decouple disturbances or faults too".into(),
            ));
        }
        if h.len() != sys.noutputs() {
            return Err(NumError::Dimension(format!(
                "the combination has {} entries for {} measured outputs",
                h.len(),
                sys.noutputs()
            )));
        }
        let ucols: Vec<usize> = u.clone().collect();
        let mut hg = super::select_inputs(
            sys,
            &ucols,
            InputGroups {
                controls: ucols.len(),
                ..Default::default()
            },
        );
        hg.c = Mat::from_fn(1, hg.order(), |_, j| {
            (0..h.len()).map(|i| h[i] * sys.c[(i, j)]).sum()
        });
        hg.d = Mat::from_fn(1, ucols.len(), |_, j| {
            (0..h.len()).map(|i| h[i] * sys.d[(i, ucols[j])]).sum()
        });
        hg.output_names = vec!["r".into()];
        let hg = crate::numerics::gss2ss(&crate::numerics::gminreal(&hg, &opts.tol)?, &opts.tol)
            .map_err(|e| {
                NumError::Undefined(format!(
                    "the combination's filter h [I, −G_u] is not proper ({e})"
                ))
            })?;
        let poles = crate::numerics::pencil::system_poles(&hg, &opts.tol).finite_eigenvalues;
        if poles.len() != hg.order() {
            return Err(NumError::IllConditioned(format!(
                "the combination's filter has order {} and {} finite poles",
                hg.order(),
                poles.len()
            )));
        }
        Ok(Combination {
            h: h.to_vec(),
            hg,
            poles,
        })
    }

    /// The order `k` of `Q_h`.
    pub fn order(&self) -> usize {
        self.hg.order()
    }

    /// `Q_h(z) = [h, −h G_u(z)]` on `[y; u]` (`None` at a pole).
    fn value(&self, z: C64) -> Option<Vec<C64>> {
        let g = self.hg.eval(z)?;
        let mut out: Vec<C64> = self.h.iter().map(|&x| C64::real(x)).collect();
        out.extend(g[0].iter().map(|&x| C64::ZERO - x));
        out.iter()
            .all(|x| x.re.is_finite() && x.im.is_finite())
            .then_some(out)
    }

    /// The coordinates `[D_Q, R₁, …, R_k]` of `Q_h d/φ_μ` over the points
    /// `mus` (`k` of them, real, distinct, none a pole of `Q_h`), in the
    /// row problem's scaled coordinates (the filter reads `S [y; u]`, so
    /// column `c` is divided by `out_scale[c]`).
    pub fn element(&self, mus: &[f64], out_scale: &[f64]) -> Result<Vec<f64>, NumError> {
        let k = self.order();
        if mus.len() != k {
            return Err(NumError::Dimension(format!(
                "{} points for a combination of order {k}",
                mus.len()
            )));
        }
        let pe = out_scale.len();
        let mut v = vec![0.0; (k + 1) * pe];
        let p = self.h.len();
        for (c, x) in v.iter_mut().enumerate().take(pe) {
            let dq = if c < p {
                self.h[c]
            } else {
                -self.hg.d[(0, c - p)]
            };
            *x = dq / out_scale[c];
        }
        for (j, &mu) in mus.iter().enumerate() {
            let z = C64::real(mu);
            let near = |pz: &C64| (z - *pz).abs() <= 1e-8 * pz.abs().max(1.0);
            let val = match self.value(z) {
                Some(val) if !self.poles.iter().any(near) => val,
                _ => {
                    return Err(NumError::IllConditioned(format!(
                        "the design point {mu} is a pole of the combination's filter"
                    )))
                }
            };
            let d = self.poles.iter().fold(C64::ONE, |a, &pz| a * (z - pz)).re;
            let w: f64 = mus
                .iter()
                .enumerate()
                .filter(|&(l, _)| l != j)
                .map(|(_, &m)| mu - m)
                .product();
            for c in 0..pe {
                v[(j + 1) * pe + c] = val[c].re * d / w / out_scale[c];
            }
        }
        Ok(v)
    }

    /// The one-element space of the combination over `mus`, and the element.
    pub fn design(
        &self,
        mus: &[f64],
        out_scale: &[f64],
    ) -> Result<super::least_order::Design, NumError> {
        let v = self.element(mus, out_scale)?;
        Ok(super::least_order::Design {
            space: space_of(std::slice::from_ref(&v), mus, out_scale.len()),
            element: v,
        })
    }

    /// The filters `q Q_h` with `q = c₀ + Σ cⱼ/(λ − νⱼ)` for approximate
    /// matching, as a space over the points `mus` (the first `k` carry
    /// `Q_h d/φ`, the others are the `νⱼ`): element `0` is `Q_h d/φ`,
    /// element `j` is `Q_h d/φ` over `(λ − νⱼ)`, whose residues are
    /// `Rᵢ/(μᵢ − νⱼ)` at `μᵢ` and `(Q_h d/φ)(νⱼ)` at `νⱼ`.
    pub fn matching_space(&self, mus: &[f64], out_scale: &[f64]) -> Result<Annihilators, NumError> {
        let k = self.order();
        if mus.len() < k {
            return Err(NumError::Dimension(format!(
                "{} points for a combination of order {k}",
                mus.len()
            )));
        }
        let pe = out_scale.len();
        let (own, nus) = mus.split_at(k);
        let base = self.element(own, out_scale)?;
        let total = mus.len();
        let mut first = vec![0.0; (total + 1) * pe];
        first[..(k + 1) * pe].copy_from_slice(&base);
        let mut elements = vec![first];
        for (j, &nu) in nus.iter().enumerate() {
            let mut e = vec![0.0; (total + 1) * pe];
            for (i, &mu) in own.iter().enumerate() {
                for c in 0..pe {
                    e[(i + 1) * pe + c] = base[(i + 1) * pe + c] / (mu - nu);
                }
            }
            let at = eval_element(&base, own, pe, C64::real(nu));
            for c in 0..pe {
                e[(k + j + 1) * pe + c] = at[c].re;
            }
            elements.push(e);
        }
        Ok(space_of(&elements, mus, pe))
    }
}

/// A space spanned by `elements` (coordinates over `mus`), orthonormalized.
fn space_of(elements: &[Vec<f64>], mus: &[f64], pe: usize) -> Annihilators {
    let len = (mus.len() + 1) * pe;
    Annihilators {
        poles: mus.to_vec(),
        p: pe,
        basis: orthonormal_columns(elements, len),
        sigma: Vec::new(),
        rank: 0,
        threshold: 0.0,
    }
}

/// `k` design points for a combination of order `k` on the row problem `pb`
/// (the least-order search's sequence, which avoids the plant's poles), and
/// the search's analysis of the row to that order.
pub fn points(
    pb: &super::row::RowProblem,
    opts: &FdiOptions,
    k: usize,
) -> Result<(Vec<f64>, super::least_order::RowAnalysis), NumError> {
    // (Anywhere off the plant's poles: the filter gets the combination's own
    // poles, so the points need not lie in the stability region, and there
    // they could meet those poles.)
    let free = FdiOptions {
        sdeg: None,
        smarg: None,
        ..opts.clone()
    };
    let an = super::least_order::search(pb, &free, super::least_order::Until::Order(k))?;
    let mut pts = an.points.clone();
    if pts.len() < k {
        return Err(NumError::IllConditioned(format!(
            "{} design points found for a combination of order {k}",
            pts.len()
        )));
    }
    pts.truncate(k);
    Ok((pts, an))
}
