//! System norms: H2, H∞ (to a relative accuracy of 1e-8 by default, Varga's
//! `ghinfnorm` stops at 1e-3), the H∞− index of fault detection, and the
//! smallest singular value over a frequency set.
//!
//! * H2: `‖G‖₂² = tr(C P Cᵀ)` with `AP + PAᵀ + BBᵀ = 0` (continuous, `D = 0`
//!   required, else ∞), `tr(C P Cᵀ + D Dᵀ)` with `APAᵀ − P + BBᵀ = 0` (discrete).
//! * H∞: Bruinsma & Steinbuch (1990) / Boyd–Balakrishnan–Bruinsma–Steinbuch:
//!   a lower bound γ from `G(0)`, `D` and the frequencies of the poles; the
//!   Hamiltonian `H(γ(1+2τ))` has eigenvalues on the imaginary axis iff
//!   `‖G‖∞ > γ(1+2τ)`; their frequencies bracket the intervals where
//!   `σ_max(G(jω)) > γ`, whose midpoints give the next γ. Quadratic convergence;
//!   stops when no imaginary-axis eigenvalue remains, so the result is within
//!   a factor `1 + 2τ` of the norm. Discrete systems are mapped to continuous
//!   time by the bilinear transform, which preserves the norm.
//! * H∞− (fault sensitivity, Varga's book §3.3): `min_j ‖G_j‖∞` over the columns.
//!
//! Descriptor systems are first brought to standard form ([`super::gss2ss`]);
//! improper or unstable systems have infinite H2 and H∞ norms.
//! References: SLICOT AB13DD (H∞), AB13BD (H2); DescriptorSystems.jl `ghinfnorm`, `gh2norm`.

use super::complex::C64;
use super::descriptor::DescriptorSystem;
use super::equations::{dlyap, lyap};
use super::error::NumError;
use super::schur::{quasi_triangular_eigenvalues, real_schur, Eig};
use super::tolerances::Tolerances;
use faer::linalg::solvers::DenseSolveCore;
use faer::Mat;

/// Finite poles of a standard system (eigenvalues of `A`).
fn poles(a: &Mat<f64>) -> Vec<C64> {
    let f = real_schur(a.as_ref());
    quasi_triangular_eigenvalues(f.s.as_ref(), None, 0.0)
        .into_iter()
        .filter_map(|e| match e {
            Eig::Finite(z) => Some(z),
            Eig::Infinite => None,
        })
        .collect()
}

fn is_stable(p: &[C64], discrete: bool) -> bool {
    p.iter()
        .all(|z| if discrete { z.abs() < 1.0 } else { z.re < 0.0 })
}

/// The H2 norm (∞ for unstable, improper, or continuous systems with `D ≠ 0`).
pub fn h2_norm(g: &DescriptorSystem, tol: &Tolerances) -> Result<f64, NumError> {
    let s = match super::gss2ss(g, tol) {
        Ok(s) => s,
        Err(NumError::Undefined(_)) => return Ok(f64::INFINITY),
        Err(e) => return Err(e),
    };
    let discrete = s.ts.is_some();
    if !is_stable(&poles(&s.a), discrete) {
        return Ok(f64::INFINITY);
    }
    let q = &s.b * s.b.transpose();
    if discrete {
        let p = dlyap(s.a.as_ref(), q.as_ref())?;
        let m = &s.c * &p * s.c.transpose() + &s.d * s.d.transpose();
        Ok((0..m.nrows())
            .map(|i| m[(i, i)])
            .sum::<f64>()
            .max(0.0)
            .sqrt())
    } else {
        if s.d.norm_max() > 0.0 {
            return Ok(f64::INFINITY);
        }
        let p = lyap(s.a.as_ref(), q.as_ref())?;
        let m = &s.c * &p * s.c.transpose();
        Ok((0..m.nrows())
            .map(|i| m[(i, i)])
            .sum::<f64>()
            .max(0.0)
            .sqrt())
    }
}

/// `σ_max(G(jω))` (or at `e^{jωTs}` for discrete systems).
fn sigma_max_at(s: &DescriptorSystem, w: f64) -> f64 {
    let z = match s.ts {
        Some(ts) => C64::new((w * ts).cos(), (w * ts).sin()),
        None => C64::new(0.0, w),
    };
    s.eval(z).map_or(f64::INFINITY, |g| complex_sigma(&g).0)
}

/// Largest and smallest singular values of a complex matrix (via the real
/// embedding `[Re −Im; Im Re]`, whose singular values are those of `G`, doubled).
pub fn complex_sigma(g: &[Vec<C64>]) -> (f64, f64) {
    let p = g.len();
    let m = g.first().map_or(0, |r| r.len());
    if p == 0 || m == 0 {
        return (0.0, 0.0);
    }
    if p == 1 || m == 1 {
        // A row or a column: its one singular value is its 2-norm.
        let v = g
            .iter()
            .flatten()
            .map(|z| z.re * z.re + z.im * z.im)
            .sum::<f64>()
            .sqrt();
        return (v, v);
    }
    let emb = Mat::from_fn(2 * p, 2 * m, |i, j| {
        let (ii, jj) = (i % p, j % m);
        let z = g[ii][jj];
        match (i < p, j < m) {
            (true, true) | (false, false) => z.re,
            (true, false) => -z.im,
            (false, true) => z.im,
        }
    });
    let sv = super::linalg::singular_values(emb.as_ref());
    let k = p.min(m);
    (sv[0], sv[2 * k - 1])
}

/// The H∞ norm and a frequency where it is attained (rad/s; `None` for a
/// peak at infinity or a norm of zero). Relative accuracy `rtol` (default 1e-8).
pub fn hinf_norm(
    g: &DescriptorSystem,
    rtol: Option<f64>,
    tol: &Tolerances,
) -> Result<(f64, Option<f64>), NumError> {
    let rt = rtol.unwrap_or(1e-8);
    let s = match super::gss2ss(g, tol) {
        Ok(s) => s,
        Err(NumError::Undefined(_)) => return Ok((f64::INFINITY, None)),
        Err(e) => return Err(e),
    };
    let discrete = s.ts.is_some();
    let pl = poles(&s.a);
    if !is_stable(&pl, discrete) {
        return Ok((f64::INFINITY, None));
    }
    let c = if let Some(ts) = s.ts {
        to_continuous(&s, ts)?
    } else {
        s.clone()
    };
    let (n, m, p) = (c.order(), c.ninputs(), c.noutputs());
    let dsig = complex_sigma(
        &(0..p)
            .map(|i| (0..m).map(|j| C64::real(c.d[(i, j)])).collect())
            .collect::<Vec<_>>(),
    )
    .0;
    if n == 0 {
        return Ok((dsig, None));
    }
    // Initial lower bound: D, DC, and the frequencies of the poles.
    let cpoles = poles(&c.a);
    let mut cands: Vec<f64> = vec![0.0];
    for z in &cpoles {
        let r = z.abs();
        let w = if z.im.abs() > 0.0 {
            (r * (1.0 - 2.0 * (z.re / r).powi(2)).abs())
                .sqrt()
                .max(z.im.abs())
        } else {
            r
        };
        cands.push(w);
        cands.push(z.im.abs());
    }
    let (mut lb, mut wpk) = (dsig, None);
    for w in cands {
        let v = sigma_max_at(&c, w);
        if v > lb {
            lb = v;
            wpk = Some(w);
        }
    }
    if lb == 0.0 {
        return Ok((0.0, None));
    }
    for _ in 0..60 {
        let gamma = lb * (1.0 + 2.0 * rt);
        let ws = imaginary_axis_frequencies(&c, gamma)?;
        if ws.len() < 2 {
            break;
        }
        let mut improved = false;
        for pair in ws.windows(2) {
            let mid = 0.5 * (pair[0] + pair[1]);
            let v = sigma_max_at(&c, mid);
            if v > lb {
                lb = v;
                wpk = Some(mid);
                improved = true;
            }
        }
        if !improved {
            break;
        }
    }
    // Back to the discrete frequency scale.
    let wpk = match (s.ts, wpk) {
        (Some(ts), Some(w)) => Some(2.0 * w.atan() / ts),
        (_, w) => w,
    };
    Ok((lb, wpk))
}

/// Nonnegative frequencies ω with `jω` an eigenvalue of the Hamiltonian of
/// `(A, B, C, D)` at level γ (sorted).
fn imaginary_axis_frequencies(c: &DescriptorSystem, gamma: f64) -> Result<Vec<f64>, NumError> {
    let (n, m, p) = (c.order(), c.ninputs(), c.noutputs());
    let (a, b, cc, d) = (&c.a, &c.b, &c.c, &c.d);
    let g2 = gamma * gamma;
    let r = d.transpose() * d - Mat::<f64>::identity(m, m) * g2;
    let s = d * d.transpose() - Mat::<f64>::identity(p, p) * g2;
    let ri = r.partial_piv_lu().inverse();
    let si = s.partial_piv_lu().inverse();
    let a1 = a - b * &ri * d.transpose() * cc;
    let mut h = Mat::<f64>::zeros(2 * n, 2 * n);
    h.submatrix_mut(0, 0, n, n).copy_from(&a1);
    h.submatrix_mut(0, n, n, n)
        .copy_from(&(-(b * &ri * b.transpose()) * g2 * (1.0 / gamma)));
    h.submatrix_mut(n, 0, n, n)
        .copy_from(&(cc.transpose() * &si * cc * gamma));
    h.submatrix_mut(n, n, n, n).copy_from(&(-a1.transpose()));
    let ev = h
        .eigenvalues()
        .map_err(|_| NumError::IllConditioned("Hamiltonian eigenvalues did not converge".into()))?;
    let scale = h.norm_max().max(1.0);
    let mut ws: Vec<f64> = ev
        .iter()
        .filter(|z| z.re.abs() <= 1e-8 * scale.max(z.im.abs()) && z.im >= 0.0)
        .map(|z| z.im)
        .collect();
    ws.sort_by(f64::total_cmp);
    ws.dedup_by(|x, y| (*x - *y).abs() <= 1e-12 * y.abs().max(1.0));
    // Include the negative mirror of a single crossing so intervals around 0 are seen.
    if ws.len() == 1 {
        ws.insert(0, -ws[0]);
    }
    Ok(ws)
}

/// The bilinear map `z = (1 + s)/(1 − s)` of a discrete system; `‖·‖∞` is preserved.
fn to_continuous(s: &DescriptorSystem, _ts: f64) -> Result<DescriptorSystem, NumError> {
    let n = s.order();
    let ai = (&s.a + Mat::<f64>::identity(n, n))
        .partial_piv_lu()
        .inverse();
    let r2 = std::f64::consts::SQRT_2;
    let mut c = s.clone();
    c.ts = None;
    c.a = &ai * (&s.a - Mat::<f64>::identity(n, n));
    c.b = &ai * &s.b * r2;
    c.c = &s.c * &ai * r2;
    c.d = &s.d - &s.c * &ai * &s.b;
    if !c.a.is_all_finite() {
        return Err(NumError::IllConditioned(
            "a pole at z = −1 prevents the bilinear map".into(),
        ));
    }
    Ok(c)
}

/// The H∞− index `min_j ‖G_j‖∞` (Varga's fault sensitivity measure), with the
/// per-column norms.
pub fn hinf_minus(g: &DescriptorSystem, tol: &Tolerances) -> Result<(f64, Vec<f64>), NumError> {
    let mut cols = Vec::with_capacity(g.ninputs());
    for j in 0..g.ninputs() {
        let mut gj = g.clone();
        gj.b = g.b.submatrix(0, j, g.order(), 1).to_owned();
        gj.d = g.d.submatrix(0, j, g.noutputs(), 1).to_owned();
        gj.input_names = vec![g.input_names[j].clone()];
        gj.groups = Default::default();
        cols.push(hinf_norm(&gj, None, tol)?.0);
    }
    Ok((cols.iter().copied().fold(f64::INFINITY, f64::min), cols))
}

/// `min over ω of σ_min(G(jω))` on the given frequencies (rad/s).
pub fn sigma_min_over(g: &DescriptorSystem, freqs: &[f64]) -> f64 {
    freqs
        .iter()
        .map(|&w| {
            let z = match g.ts {
                Some(ts) => C64::new((w * ts).cos(), (w * ts).sin()),
                None => C64::new(0.0, w),
            };
            g.eval(z).map_or(f64::INFINITY, |v| complex_sigma(&v).1)
        })
        .fold(f64::INFINITY, f64::min)
}
