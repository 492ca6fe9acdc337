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
//! Non-standard problems (Varga's `nonstd = 1`): where `R_w` has zeros on
//! the boundary — on the imaginary axis or at infinity (no feedthrough) —
//! `r_o` is quasi-co-outer and `r_o⁻¹` would be unstable or improper. Each
//! boundary zero is replaced by a zero at the stability degree (`sdeg`,
//! default −0.05; `jω₀` goes to `sdeg + jω₀`), each zero at infinity by one
//! at `sdeg`: the gap then depends on `sdeg` (case "10a" of Varga's tests:
//! `R_f = (s+1)/(s+2)`, `R_w = 1/(s+2)`, `sdeg = −3` give the gap 3 and the
//! pole −3). Finally `Q` is scaled so that `‖R_w‖∞ = 1`.

use crate::numerics::complex::C64;
use crate::numerics::error::NumError;
use crate::numerics::ops::series;
use crate::numerics::{DescriptorSystem, Tolerances};
use faer::Mat;
use serde::Serialize;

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
    /// The stability degree used for them.
    pub sdeg: f64,
}

/// The relative distance to the imaginary axis under which a zero of
/// `R_w R_w~` is on the boundary.
pub const BOUNDARY_TOL: f64 = 1e-6;

/// The real polynomial with roots `r` (closed under conjugation), highest
/// coefficient first, monic.
fn poly(r: &[C64]) -> Vec<f64> {
    let mut c = vec![C64::ONE];
    for &z in r {
        let mut next = vec![C64::ZERO; c.len() + 1];
        for (i, &a) in c.iter().enumerate() {
            next[i] = next[i] + a;
            next[i + 1] = next[i + 1] - a * z;
        }
        c = next;
    }
    c.into_iter().map(|z| z.re).collect()
}

/// `num/den` (equal degrees, monic) as a SISO state space (observer form).
fn biproper(num: &[f64], den: &[f64]) -> DescriptorSystem {
    let n = den.len() - 1;
    // h = 1 + (num − den)/den; observer canonical form of the strictly proper part.
    let a = Mat::from_fn(n, n, |i, j| {
        if j == 0 {
            -den[i + 1]
        } else if i + 1 == j {
            1.0
        } else {
            0.0
        }
    });
    let b = Mat::from_fn(n, 1, |i, _| num[i + 1] - den[i + 1]);
    let c = Mat::from_fn(1, n, |_, j| if j == 0 { 1.0 } else { 0.0 });
    let d = Mat::from_fn(1, 1, |_, _| 1.0);
    DescriptorSystem::standard(a, b, c, d)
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
/// to `‖R_w‖∞ = 1` and measures the gap) and the report. `Ok(None)` when the
/// noise does not reach the residual (the gap is infinite as it is).
pub fn whiten(
    q: &DescriptorSystem,
    rw: &DescriptorSystem,
    sdeg: Option<f64>,
    tol: &Tolerances,
) -> Result<Option<(DescriptorSystem, ApproxReport)>, NumError> {
    if q.ts.is_some() {
        return Err(NumError::Undefined(
            "approximate synthesis is built for continuous-time filters; design continuous and discretize".into(),
        ));
    }
    let (nw, _) = crate::numerics::norms::hinf_norm(rw, None, tol)?;
    let (nq, _) = crate::numerics::norms::hinf_norm(q, None, tol)?;
    if nw <= 1e-12 * nq || nw.is_nan() {
        return Ok(None);
    }
    let rw = crate::numerics::gss2ss(&crate::numerics::gminreal(rw, tol)?, tol)?;
    let n = rw.order();
    let poles = crate::numerics::pencil::system_poles(&rw, tol).finite_eigenvalues;
    if poles.iter().any(|p| p.re >= 0.0) {
        return Err(NumError::Undefined(
            "the noise response of the decoupling filter is not stable: approximate synthesis needs a stable R_w".into(),
        ));
    }
    let sdeg = sdeg.unwrap_or(-0.05);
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
    // Boundary zeros of g g~ are double: one of each pair, moved to sdeg.
    boundary.sort_by(|a, b| a.im.total_cmp(&b.im).then(a.re.total_cmp(&b.re)));
    let moved: Vec<C64> = boundary
        .iter()
        .step_by(2)
        .map(|z| {
            C64::new(
                sdeg,
                if z.im.abs() <= BOUNDARY_TOL * scale {
                    0.0
                } else {
                    z.im
                },
            )
        })
        .collect();
    let finite = stable.len() + moved.len();
    if finite > n {
        return Err(NumError::Undefined(format!(
            "the spectral factorization of R_w found {finite} zeros for an order-{n} noise response"
        )));
    }
    let infinite = n - finite;
    let mut den_roots: Vec<C64> = stable.clone();
    den_roots.extend(moved.iter().copied());
    den_roots.extend(std::iter::repeat_n(C64::real(sdeg), infinite));
    let h = biproper(&poly(&poles), &poly(&den_roots));
    let qh = crate::numerics::gminreal(&series(q, &h)?, tol)?;
    let mut qh = crate::numerics::gss2ss(&qh, tol)?;
    qh.input_names = q.input_names.clone();
    qh.groups = q.groups;
    Ok(Some((
        qh,
        ApproxReport {
            gap: f64::NAN,
            factor_degree: n,
            nonstandard: !moved.is_empty() || infinite > 0,
            moved_zeros: moved.len(),
            infinite_zeros: infinite,
            sdeg,
        },
    )))
}
