//! Modes of the plant at `s = 0` (`z = 1`) that no input reaches but the
//! outputs see: not part of the transfer matrix (so no answer of the
//! analysis depends on them), yet an initial condition of such a mode is a
//! constant in the outputs, which a residual that does not cancel its
//! output direction shows as a constant offset.
//!
//! With `M = A − λI` (`λ = 0`, or `1` in discrete time): the mode is
//! unreachable when `wᵀ[M B] = 0` (PBH), `w` a left null vector of
//! `[M B]`; its state direction is the projection `v` of `w` on the null
//! space of `M` (the eigenvector of the eigenvalue whose left eigenvector
//! is `w`), its output direction `C v`. Rank decisions at `1e-10` of the
//! largest singular value.

use crate::numerics::complex::C64;
use crate::numerics::{gss2ss, DescriptorSystem, Tolerances};
use faer::Mat;

/// The unit output directions `C v / ‖C v‖` of the unreachable but
/// observable modes at the origin (module docs).
pub fn unreachable_seen_modes(sys: &DescriptorSystem, tol: &Tolerances) -> Vec<Vec<f64>> {
    let Ok(s) = gss2ss(sys, tol) else {
        return Vec::new();
    };
    let (n, m, p) = (s.order(), s.ninputs(), s.noutputs());
    if n == 0 {
        return Vec::new();
    }
    let lambda = if s.ts.is_some() { 1.0 } else { 0.0 };
    let mm = Mat::from_fn(n, n, |i, j| s.a[(i, j)] - if i == j { lambda } else { 0.0 });
    let mb = Mat::from_fn(
        n,
        n + m,
        |i, j| if j < n { mm[(i, j)] } else { s.b[(i, j - n)] },
    );
    let Some((u, sig, _)) = crate::numerics::linalg::full_svd(mb.as_ref()) else {
        return Vec::new();
    };
    let top = sig.first().copied().unwrap_or(0.0);
    if top == 0.0 {
        return Vec::new();
    }
    let small = |x: f64| x <= 1e-10 * top;
    let left: Vec<usize> = (0..n)
        .filter(|&k| small(sig.get(k).copied().unwrap_or(0.0)))
        .collect();
    if left.is_empty() {
        return Vec::new();
    }
    let Some((_, sm, vm)) = crate::numerics::linalg::full_svd(mm.as_ref()) else {
        return Vec::new();
    };
    let mtop = sm.first().copied().unwrap_or(0.0).max(top);
    let null: Vec<usize> = (0..n)
        .filter(|&k| sm.get(k).copied().unwrap_or(0.0) <= 1e-10 * mtop)
        .collect();
    let cn = crate::numerics::linalg::norm_fro(s.c.as_ref());
    let mut out = Vec::new();
    for &k in &left {
        let w: Vec<f64> = (0..n).map(|i| u[(i, k)]).collect();
        // v = V0 V0ᵀ w
        let mut v = vec![0.0; n];
        for &c in &null {
            let dot: f64 = (0..n).map(|i| vm[(i, c)] * w[i]).sum();
            for (i, vi) in v.iter_mut().enumerate() {
                *vi += dot * vm[(i, c)];
            }
        }
        let vn = v.iter().map(|x| x * x).sum::<f64>().sqrt();
        if vn <= 1e-8 {
            continue; // a defective mode: no eigenvector along w
        }
        let y: Vec<f64> = (0..p)
            .map(|i| (0..n).map(|j| s.c[(i, j)] * v[j] / vn).sum())
            .collect();
        let yn = y.iter().map(|x| x * x).sum::<f64>().sqrt();
        if yn > 1e-10 * cn.max(f64::MIN_POSITIVE) {
            out.push(y.iter().map(|x| x / yn).collect());
        }
    }
    out
}

/// `|Q_y(λ) y_h| / ‖Q_y(λ)‖` for the output direction `y_h` (unit) of a
/// hidden mode: the relative size of the residual's constant offset.
pub fn offset(q: &DescriptorSystem, y: &[f64]) -> Option<f64> {
    let lambda = if q.ts.is_some() { C64::ONE } else { C64::ZERO };
    let qz = q.eval(lambda)?;
    let row = qz.first()?;
    let qy: Vec<C64> = row.iter().take(y.len()).copied().collect();
    let qn = qy.iter().map(|x| x.abs().powi(2)).sum::<f64>().sqrt();
    if qn == 0.0 {
        return Some(0.0);
    }
    let r = qy
        .iter()
        .zip(y)
        .fold(C64::ZERO, |a, (x, &b)| a + *x * C64::real(b));
    Some(r.abs() / qn)
}
