//! Approximate synthesis (Varga's AFDP, Procedure AFD, book §5.3): a
//! residual that cannot decouple the noise `w` is made to maximize the
//! fault-to-noise gap `‖R_f‖∞− / ‖R_w‖∞`.
//!
//! For a scalar residual `Q₁` (the least-order design), `R_w = Q₁ [G_w; 0]`
//! is a stable row. With `R_w R_w~ = r_o r_o~` (`r_o` the co-outer factor:
//! stable, its zeros the stable ones of `R_w R_w~`), the filter
//! `Q = r_o⁻¹ Q₁` has a co-inner noise response (`|R_w(jω)| = 1` at every
//! frequency): every frequency where the noise is weak is amplified until
//! it is as strong as the rest, which maximizes the gap among the filters
//! `h(s) Q₁` (Varga, Lemma 5.6). `r_o⁻¹ = Π (s − p_i) / Π (s − z_i)` over
//! the poles `p_i` of `R_w` and the stable zeros `z_i` of `R_w R_w~`.
//!
//! Non-standard problems: where `R_w` has zeros on the boundary — on the
//! imaginary axis or at infinity (no feedthrough) — `r_o` is
//! quasi-co-outer and `r_o⁻¹` would be unstable or improper. Varga's five
//! remedies (`nonstd`, book §5.3 and `afdsyn`), as [`Nonstandard`]:
//!
//! 1. `stabilize` (default): each boundary zero `jω₀` of `r_o` becomes
//!    `sdeg + jω₀` in `r_o⁻¹`, each zero at infinity a pole at `sdeg`
//!    (default −0.05): the gap then depends on `sdeg` (case "10a" of
//!    Varga's tests: `R_f = (s+1)/(s+2)`, `R_w = 1/(s+2)`, `sdeg = −3` give
//!    the gap 3 and the pole −3);
//! 2. `regularize`: `r_o` replaced by the co-outer factor of `[r_o, εβ]`
//!    (`β` the row's fault gain `‖R_f‖∞−` before the step, so that `ε` is a
//!    noise floor relative to it and the design does not depend on units);
//! 3. `wiener_hopf`: `r_o = r_oe r_ouz` with `r_ouz` holding the boundary
//!    and infinite zeros (and the poles), `r_oe = Π (1 − s/z)` the strictly
//!    stable ones; only `r_oe` is inverted;
//! 4. `wiener_hopf_shift`: besides, `r_ouz(φ(s))⁻¹` inverted, with the
//!    bilinear map `φ = a/b`, `a = s − δ` where there are boundary zeros
//!    (they go to `δ + jω₀`; else `a = s`), `b = 1 − δs` where there are
//!    zeros at infinity (they go to `1/δ`; else `b = 1`), `δ` the zero
//!    shift (default −0.05). (Varga's `afdsyn` maps by `1/(1 − δs)` when
//!    there are only zeros at infinity, which sends DC to infinity; `s/(1 −
//!    δs)` keeps DC: the same pole `1/δ`, and on case 10a the gap 10.97
//!    against 1.33);
//! 5. `wiener_hopf_regularize`: besides, `r_ouz` regularized as in 2.
//!
//! Finally `Q` is scaled so that `‖R_w‖∞ = 1`.

use crate::numerics::complex::C64;
use crate::numerics::error::NumError;
use crate::numerics::ops::series;
use crate::numerics::{DescriptorSystem, Tolerances};
use faer::Mat;
use serde::{Deserialize, Serialize};

/// How a non-standard problem is made standard (Varga's `nonstd` 1–5;
/// see the module documentation).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(tag = "method", rename_all = "snake_case")]
pub enum Nonstandard {
    /// Boundary and infinite zeros of `r_o` moved to the stability degree.
    #[default]
    Stabilize,
    /// `r_o` ← co-outer factor of `[r_o, εβ]`.
    Regularize { epsilon: f64 },
    /// Only the strictly stable zeros of `r_o` inverted.
    WienerHopf,
    /// The boundary and infinite zeros' factor shifted by `δ` and inverted.
    WienerHopfShift { zero_shift: f64 },
    /// The boundary and infinite zeros' factor regularized by `εβ` and inverted.
    WienerHopfRegularize { epsilon: f64 },
}

impl Nonstandard {
    /// The method as the report names it.
    pub fn describe(&self) -> String {
        match self {
            Nonstandard::Stabilize => "stabilize".into(),
            Nonstandard::Regularize { epsilon } => format!("regularize, ε = {epsilon}"),
            Nonstandard::WienerHopf => "wiener_hopf".into(),
            Nonstandard::WienerHopfShift { zero_shift } => {
                format!("wiener_hopf_shift, δ = {zero_shift}")
            }
            Nonstandard::WienerHopfRegularize { epsilon } => {
                format!("wiener_hopf_regularize, ε = {epsilon}")
            }
        }
    }
}

/// What the approximate step did to one filter.
#[derive(Clone, Debug, Serialize)]
pub struct ApproxReport {
    /// `‖R_f‖∞− / ‖R_w‖∞` over the row's faults (minimum column H∞ norm).
    pub gap: f64,
    /// The degree of the factor `r_o⁻¹` (the order added before cancellations).
    pub factor_degree: usize,
    /// Whether `R_w` had zeros on the boundary (a non-standard problem).
    pub nonstandard: bool,
    /// Boundary zeros moved to the stability degree, and zeros at infinity.
    pub moved_zeros: usize,
    pub infinite_zeros: usize,
    /// The stability degree used for them (`stabilize`).
    pub sdeg: f64,
    /// The method of a non-standard problem (`None` for a standard one).
    pub method: Option<String>,
}

/// The relative distance to the imaginary axis under which a zero of
/// `R_w R_w~` is on the boundary.
pub const BOUNDARY_TOL: f64 = 1e-6;

/// The real polynomial with roots `r` (closed under conjugation), highest
/// coefficient first, monic.
fn poly(r: &[C64]) -> Vec<f64> {
    linear_product(&r.iter().map(|&z| (C64::ONE, -z)).collect::<Vec<_>>())
}

/// `Π (a_k s + b_k)` (a conjugation-closed set of factors), highest
/// coefficient first, with the real parts kept.
fn linear_product(factors: &[(C64, C64)]) -> Vec<f64> {
    let mut c = vec![C64::ONE];
    for &(a, b) in factors {
        let mut next = vec![C64::ZERO; c.len() + 1];
        for (i, &x) in c.iter().enumerate() {
            next[i] = next[i] + x * a;
            next[i + 1] = next[i + 1] + x * b;
        }
        c = next;
    }
    c.into_iter().map(|z| z.re).collect()
}

/// Polynomial product (highest coefficient first).
fn pmul(a: &[f64], b: &[f64]) -> Vec<f64> {
    let mut c = vec![0.0; a.len() + b.len() - 1];
    for (i, x) in a.iter().enumerate() {
        for (j, y) in b.iter().enumerate() {
            c[i + j] += x * y;
        }
    }
    c
}

/// `p(−s)`.
fn mirror(p: &[f64]) -> Vec<f64> {
    let n = p.len() - 1;
    p.iter()
        .enumerate()
        .map(|(i, &c)| if (n - i) % 2 == 1 { -c } else { c })
        .collect()
}

/// `a·p + b·q` (aligned at the constant term).
fn pcombine(a: f64, p: &[f64], b: f64, q: &[f64]) -> Vec<f64> {
    let n = p.len().max(q.len());
    let at = |v: &[f64], i: usize| {
        if i + v.len() >= n {
            v[i + v.len() - n]
        } else {
            0.0
        }
    };
    (0..n).map(|i| a * at(p, i) + b * at(q, i)).collect()
}

/// The roots of `p` (companion eigenvalues).
fn roots(p: &[f64], tol: &Tolerances) -> Vec<C64> {
    let k = p.iter().position(|&c| c != 0.0).unwrap_or(p.len());
    let p = &p[k..];
    let n = p.len().saturating_sub(1);
    if n == 0 {
        return Vec::new();
    }
    let comp = Mat::from_fn(n, n, |i, j| {
        if i == 0 {
            -p[j + 1] / p[0]
        } else if i == j + 1 {
            1.0
        } else {
            0.0
        }
    });
    let sys =
        DescriptorSystem::standard(comp, Mat::zeros(n, 1), Mat::zeros(1, n), Mat::zeros(1, 1));
    crate::numerics::pencil::system_poles(&sys, tol).finite_eigenvalues
}

/// The stable spectral factor's roots of the para-Hermitian `p` (even,
/// positive on the imaginary axis, degree `2n`): its `n` roots of least
/// real part.
fn stable_half(p: &[f64], n: usize, tol: &Tolerances) -> Vec<C64> {
    let mut r = roots(p, tol);
    r.sort_by(|a, b| a.re.total_cmp(&b.re));
    r.truncate(n);
    r
}

/// `num/den` (`deg num ≤ deg den`) as a SISO state space (observer form).
fn rational(num: &[f64], den: &[f64]) -> DescriptorSystem {
    let k = den.iter().position(|&c| c != 0.0).unwrap_or(0);
    let lead = den[k];
    let den: Vec<f64> = den[k..].iter().map(|c| c / lead).collect();
    let n = den.len() - 1;
    let num: Vec<f64> = pcombine(1.0 / lead, num, 0.0, &den);
    let num = &num[num.len() - (n + 1)..];
    let d0 = num[0];
    // h = d0 + (num − d0·den)/den; observer canonical form of the strictly proper part.
    let a = Mat::from_fn(n, n, |i, j| {
        if j == 0 {
            -den[i + 1]
        } else if i + 1 == j {
            1.0
        } else {
            0.0
        }
    });
    let b = Mat::from_fn(n, 1, |i, _| num[i + 1] - d0 * den[i + 1]);
    let c = Mat::from_fn(1, n, |_, j| if j == 0 { 1.0 } else { 0.0 });
    let d = Mat::from_fn(1, 1, |_, _| d0);
    DescriptorSystem::standard(a, b, c, d)
}

/// The bilinear image `G(z = (α + s)/(α − s))` of a stable discrete
/// standard system: `A_s = α (I + A)⁻¹ (A − I)`, `B_s = B`,
/// `C_s = 2α C (I + A)⁻²`, `D_s = D − C (I + A)⁻¹ B`.
fn bilinear_to_s(g: &DescriptorSystem, alpha: f64) -> Result<DescriptorSystem, NumError> {
    use faer::linalg::solvers::Solve;
    let n = g.order();
    let ipa = Mat::<f64>::identity(n, n) + &g.a;
    let lu = ipa.as_ref().full_piv_lu();
    let a_mi = &g.a - Mat::<f64>::identity(n, n);
    let a = lu.solve(a_mi.as_ref()) * alpha;
    // C (I + A)⁻¹ = ((I + A)⁻ᵀ Cᵀ)ᵀ.
    let lut = ipa.transpose().to_owned();
    let lut = lut.as_ref().full_piv_lu();
    let c1 = lut.solve(g.c.transpose()).transpose().to_owned();
    let c2 = lut.solve(c1.transpose()).transpose().to_owned();
    let d = &g.d - &c1 * &g.b;
    let c = c2 * (2.0 * alpha);
    if [&a, &c, &d]
        .iter()
        .any(|m| (0..m.nrows()).any(|i| (0..m.ncols()).any(|j| !m[(i, j)].is_finite())))
    {
        return Err(NumError::Undefined(
            "the noise response has a pole at z = −1: no bilinear image".into(),
        ));
    }
    let mut s = DescriptorSystem::standard(a, g.b.clone(), c, d);
    s.input_names = g.input_names.clone();
    s.output_names = g.output_names.clone();
    Ok(s)
}

/// `h(s)` with `s = α (z − 1)/(z + 1)` for `h = num/den` (`deg num ≤ deg
/// den`): each root `r` gives the factor `(α − r) z − (α + r)`, and a
/// numerator of lower degree the factors `(z + 1)`.
fn bilinear_to_z(num: &[f64], den: &[f64], alpha: f64, tol: &Tolerances) -> (Vec<f64>, Vec<f64>) {
    let trim = |p: &[f64]| -> Vec<f64> {
        let k = p
            .iter()
            .position(|&c| c != 0.0)
            .unwrap_or(p.len().saturating_sub(1));
        p[k..].to_vec()
    };
    let (num, den) = (trim(num), trim(den));
    let map = |p: &[f64], degree: usize| -> Vec<f64> {
        let mut f: Vec<(C64, C64)> = roots(p, tol)
            .into_iter()
            .map(|r| (C64::real(alpha) - r, -(C64::real(alpha) + r)))
            .collect();
        f.extend(std::iter::repeat_n(
            (C64::ONE, C64::ONE),
            degree - (p.len() - 1),
        ));
        linear_product(&f).into_iter().map(|c| c * p[0]).collect()
    };
    let n = den.len() - 1;
    (map(&num, n), map(&den, n))
}

/// The zeros of `g g~` for a stable row `g` (its spectral density):
/// finite zeros of the series realization.
fn density_zeros(g: &DescriptorSystem, tol: &Tolerances) -> Vec<C64> {
    let gt = DescriptorSystem::standard(
        -g.a.transpose().to_owned(),
        -g.c.transpose().to_owned(),
        g.b.transpose().to_owned(),
        g.d.transpose().to_owned(),
    );
    match series(&gt, g) {
        Ok(phi) => crate::numerics::pencil::system_zeros(&phi, tol).finite,
        Err(_) => Vec::new(),
    }
}

/// The approximate step for the filter `q` (inputs `[y; u]`) whose noise
/// response is `rw = Q [G_w; 0]`: `r_o⁻¹ Q` (minimal; the caller scales it
/// to `‖R_w‖∞ = 1` and measures the gap) and the report. `fault_gain` is
/// the row's `‖R_f‖∞−` (the reference of the regularization; read only by
/// the regularizing methods). `Ok(None)`
/// when the noise does not reach the residual (the gap is infinite as it is).
/// (Long, about 200 lines: Varga's co-outer–inner steps — the
/// factorization, the nonstandard cases (regularization, Wiener–Hopf
/// shifts), the inverse and its minimal realization — in the book's order.)
pub fn whiten(
    q: &DescriptorSystem,
    rw: &DescriptorSystem,
    method: Nonstandard,
    sdeg: Option<f64>,
    fault_gain: f64,
    tol: &Tolerances,
) -> Result<Option<(DescriptorSystem, ApproxReport)>, NumError> {
    let (nw, peak) = crate::numerics::norms::hinf_norm(rw, None, tol)?;
    let (nq, _) = crate::numerics::norms::hinf_norm(q, None, tol)?;
    if nw <= 1e-12 * nq || nw.is_nan() {
        return Ok(None);
    }
    let rw = crate::numerics::gss2ss(&crate::numerics::gminreal(rw, tol)?, tol)?;
    if crate::numerics::pencil::system_poles(&rw, tol)
        .finite_eigenvalues
        .iter()
        .any(|p| {
            if rw.ts.is_some() {
                p.abs() >= 1.0
            } else {
                p.re >= 0.0
            }
        })
    {
        return Err(NumError::Undefined(
            "the noise response of the decoupling filter is not stable: approximate synthesis needs a stable R_w".into(),
        ));
    }
    // Discrete time: the factorization of the bilinear image
    // (z = (α + s)/(α − s), α = 2/T, which maps the unit circle onto the
    // imaginary axis: H∞ norms, co-inner factors and gaps are the same),
    // the factor mapped back. Moduli (sdeg, the zero shift) map to the
    // real points α(ρ − 1)/(ρ + 1).
    let alpha = q.ts.map(|t| 2.0 / t);
    let to_s = |rho: f64| alpha.map_or(rho, |a| a * (rho - 1.0) / (rho + 1.0));
    let report_sdeg = sdeg.unwrap_or(if alpha.is_some() { 0.95 } else { -0.05 });
    let sdeg = to_s(report_sdeg);
    let method_s = match method {
        Nonstandard::WienerHopfShift { zero_shift } => Nonstandard::WienerHopfShift {
            zero_shift: to_s(zero_shift),
        },
        m => m,
    };
    let rw = match alpha {
        Some(a) => bilinear_to_s(&rw, a)?,
        None => rw,
    };
    // (The image's peak is at another frequency; the norm is the same.)
    let peak = match alpha {
        Some(_) => crate::numerics::norms::hinf_norm(&rw, None, tol)?.1,
        None => peak,
    };
    let n = rw.order();
    let poles = crate::numerics::pencil::system_poles(&rw, tol).finite_eigenvalues;
    let zeros = density_zeros(&rw, tol);
    let scale = poles.iter().map(|p| p.abs()).fold(1.0, f64::max);
    let mut stable: Vec<C64> = Vec::new();
    let mut boundary: Vec<C64> = Vec::new();
    for &z in &zeros {
        if z.re.abs() <= BOUNDARY_TOL * scale.max(z.abs()) {
            boundary.push(z);
        } else if z.re < 0.0 {
            stable.push(z);
        }
    }
    // Boundary zeros of g g~ are double: one of each pair (on the axis).
    boundary.sort_by(|a, b| a.im.total_cmp(&b.im).then(a.re.total_cmp(&b.re)));
    let on_axis: Vec<C64> = boundary
        .iter()
        .step_by(2)
        .map(|z| {
            C64::new(
                0.0,
                if z.im.abs() <= BOUNDARY_TOL * scale {
                    0.0
                } else {
                    z.im
                },
            )
        })
        .collect();
    let finite = stable.len() + on_axis.len();
    if finite > n {
        return Err(NumError::Undefined(format!(
            "the spectral factorization of R_w found {finite} zeros for an order-{n} noise response"
        )));
    }
    let infinite = n - finite;
    let nonstandard = !on_axis.is_empty() || infinite > 0;
    // r_o = k·N/D: D over the poles, N over the stable and boundary zeros.
    let d_poly = poly(&poles);
    let mut n_roots = stable.clone();
    n_roots.extend(on_axis.iter().copied());
    let n_poly = poly(&n_roots);
    let k = match peak {
        Some(w) => {
            let s = C64::new(0.0, w);
            let at = |p: &[f64]| {
                p.iter()
                    .fold(C64::ZERO, |acc, &c| acc * s + C64::real(c))
                    .abs()
            };
            nw * at(&d_poly) / at(&n_poly)
        }
        None => nw,
    };
    let e = match method {
        Nonstandard::Regularize { epsilon } | Nonstandard::WienerHopfRegularize { epsilon } => {
            epsilon * fault_gain
        }
        _ => 0.0,
    };
    // r_oe = Π (1 − s/z) over the strictly stable zeros; r_ouz = k' M / D.
    let wh_gain = stable.iter().fold(C64::ONE, |acc, &z| acc * (-z)).re;
    let m_poly = poly(&on_axis);
    // The factor h = r_o⁻¹ as made standard: (numerator, denominator).
    let (num, den) = if !nonstandard {
        (d_poly.clone(), n_poly.clone())
    } else {
        match method_s {
            Nonstandard::Stabilize => {
                let mut r = stable.clone();
                r.extend(on_axis.iter().map(|z| C64::new(sdeg, z.im)));
                r.extend(std::iter::repeat_n(C64::real(sdeg), infinite));
                (d_poly.clone(), poly(&r))
            }
            Nonstandard::Regularize { .. } => {
                let p = pcombine(
                    k * k,
                    &pmul(&n_poly, &mirror(&n_poly)),
                    e * e,
                    &pmul(&d_poly, &mirror(&d_poly)),
                );
                (d_poly.clone(), poly(&stable_half(&p, n, tol)))
            }
            Nonstandard::WienerHopf => (vec![1.0], poly(&stable)),
            Nonstandard::WienerHopfShift { zero_shift: delta } => {
                // φ(s) = a(s)/b(s), a = s − δ (boundary zeros), b = 1 − δs (infinite zeros).
                let (a1, a0) = (
                    C64::ONE,
                    C64::real(if on_axis.is_empty() { 0.0 } else { -delta }),
                );
                let (b1, b0) = (C64::real(if infinite > 0 { -delta } else { 0.0 }), C64::ONE);
                let lin = |z: C64| (a1 - z * b1, a0 - z * b0);
                let num = linear_product(&poles.iter().map(|&p| lin(p)).collect::<Vec<_>>());
                let mut den_f: Vec<(C64, C64)> = stable.iter().map(|&z| (C64::ONE, -z)).collect();
                den_f.extend(on_axis.iter().map(|&z| lin(z)));
                den_f.extend(std::iter::repeat_n((b1, b0), n - on_axis.len()));
                (num, linear_product(&den_f))
            }
            Nonstandard::WienerHopfRegularize { .. } => {
                let kp = k * wh_gain;
                let p = pcombine(
                    kp * kp,
                    &pmul(&m_poly, &mirror(&m_poly)),
                    e * e,
                    &pmul(&d_poly, &mirror(&d_poly)),
                );
                let me = poly(&stable_half(&p, n, tol));
                (d_poly.clone(), pmul(&poly(&stable), &me))
            }
        }
    };
    if !(k.is_finite() && e.is_finite())
        || num.iter().chain(&den).any(|c| !c.is_finite())
        || den.iter().all(|&c| c == 0.0)
    {
        return Err(NumError::Undefined(format!(
            "the factor of the noise response is not finite (gain {k:e}, regularization {e:e}, fault gain {fault_gain:e}): the residual's fault or noise response is unbounded"
        )));
    }
    let h = match alpha {
        None => rational(&num, &den),
        Some(a) => {
            let (nz, dz) = bilinear_to_z(&num, &den, a, tol);
            let mut h = rational(&nz, &dz);
            h.ts = q.ts;
            h
        }
    };
    let qh = crate::numerics::gminreal(&series(q, &h)?, tol)?;
    let mut qh = crate::numerics::gss2ss(&qh, tol)?;
    qh.input_names = q.input_names.clone();
    qh.groups = q.groups;
    Ok(Some((
        qh,
        ApproxReport {
            gap: f64::NAN,
            factor_degree: h.order(),
            nonstandard,
            moved_zeros: on_axis.len(),
            infinite_zeros: infinite,
            sdeg: report_sdeg,
            method: nonstandard.then(|| method.describe()),
        },
    )))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn polynomial_helpers() {
        // (s+1)(s+2) = s² + 3s + 2; its mirror s² − 3s + 2.
        let p = poly(&[C64::real(-1.0), C64::real(-2.0)]);
        assert_eq!(p, vec![1.0, 3.0, 2.0]);
        assert_eq!(mirror(&p), vec![1.0, -3.0, 2.0]);
        assert_eq!(
            pcombine(1.0, &[1.0, 0.0], 2.0, &[1.0, 0.0, 1.0]),
            vec![2.0, 1.0, 2.0]
        );
        let mut r = roots(&p, &Tolerances::default());
        r.sort_by(|a, b| a.re.total_cmp(&b.re));
        assert!((r[0].re + 2.0).abs() < 1e-12 && (r[1].re + 1.0).abs() < 1e-12);
        // 1/(s+2) + 0.3² regularized: 0.09(4 − s²) + 1 has the stable root −√(1.36)/0.3.
        let q = pcombine(1.0, &[1.0], 0.09, &pmul(&[1.0, 2.0], &mirror(&[1.0, 2.0])));
        let h = stable_half(&q, 1, &Tolerances::default());
        assert!((h[0].re + 1.36f64.sqrt() / 0.3).abs() < 1e-12);
    }

    #[test]
    fn rational_realizes_the_fraction() {
        // (2s + 3)/(s² + 3s + 2) at s = j.
        let h = rational(&[2.0, 3.0], &[1.0, 3.0, 2.0]);
        let s = C64::new(0.0, 1.0);
        let v = h.eval(s).unwrap()[0][0];
        let want =
            (C64::real(2.0) * s + C64::real(3.0)) / (s * s + C64::real(3.0) * s + C64::real(2.0));
        assert!((v - want).abs() < 1e-12);
        // A constant.
        let c = rational(&[4.0], &[2.0]);
        assert_eq!(c.order(), 0);
        assert!((c.d[(0, 0)] - 2.0).abs() < 1e-15);
    }
}
