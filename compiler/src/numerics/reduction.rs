//! Balanced truncation, with the a-priori error bound.
//!
//! A system with unstable or marginal poles (an integrator) is split
//! additively, `G = G_s + G_u` ([`super::split`]); the stable part is
//! truncated and the unstable part kept whole (as MATLAB's `balred`), so the
//! bound holds for `‖G − G_r‖∞ = ‖G_s − G_s,r‖∞`.
//!
//! Method (square-root balanced truncation; Tombs & Postlethwaite 1987,
//! SLICOT AB09AD with `JOB = 'B'`, Varga's `gbalmr`):
//! 1. Gramian factors `P = S_c S_cᵀ`, `Q = S_o S_oᵀ` from the Lyapunov
//!    equations (continuous or discrete, [`super::equations::gramian_factor`]).
//! 2. `S_oᵀ S_c = U Σ Vᵀ`: the Hankel singular values `σ₁ ≥ σ₂ ≥ …`.
//! 3. Keep order `r`: `T_r = S_c V_r Σ_r^{-1/2}`, `T_l = S_o U_r Σ_r^{-1/2}`,
//!    `(A_r, B_r, C_r) = (T_lᵀ A T_r, T_lᵀ B, C T_r)`, `D` unchanged. The
//!    reduced system is balanced, stable, and `‖G − G_r‖∞ ≤ 2 Σ_{i>r} σ_i`.
//!
//! The order is given, or chosen as the number of `σ_i > tol · σ₁`.
//! Descriptor systems are first brought to standard form ([`super::gss2ss`]).
//! Cost: O(n³).

use super::descriptor::DescriptorSystem;
use super::equations::gramian_factor;
use super::error::NumError;
use super::tolerances::Tolerances;
use faer::Mat;

/// How to choose the reduced order.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum OrderChoice {
    Order(usize),
    /// Keep the Hankel singular values above `tol · σ₁`.
    Tolerance(f64),
}

#[derive(Clone, Debug)]
pub struct Reduced {
    pub sys: DescriptorSystem,
    /// All Hankel singular values of the original system, decreasing.
    pub hsv: Vec<f64>,
    /// `2 Σ_{i>r} σ_i`, a bound on `‖G − G_r‖∞`.
    pub error_bound: f64,
    /// The order of the standard-form system that was reduced.
    pub from_order: usize,
    /// The order of the unstable (and marginal) part, kept whole; the Hankel
    /// singular values are those of the stable part.
    pub unstable_order: usize,
}

/// Balanced truncation (module docs): `Order(r)` is the order of the whole
/// reduced system, at least the unstable order.
pub fn balanced_truncation(
    g: &DescriptorSystem,
    choice: OrderChoice,
    tol: &Tolerances,
) -> Result<Reduced, NumError> {
    let s = super::gss2ss(g, tol)?;
    if check_stable(&s).is_ok() {
        return balanced_truncation_stable(&s, choice, tol);
    }
    let parts = super::split::stable_unstable(&s, tol)?;
    let nu = parts.unstable.order();
    let choice = match choice {
        OrderChoice::Order(r) if r < nu => {
            return Err(NumError::Undefined(format!(
                "the model has {nu} unstable or marginal poles, which are kept whole: the reduced order must be at least {nu} (asked for {r})"
            )))
        }
        OrderChoice::Order(r) => OrderChoice::Order(r - nu),
        t => t,
    };
    let red = balanced_truncation_stable(&parts.stable, choice, tol)?;
    let mut sys = super::ops::parallel(&red.sys, &parts.unstable)?;
    sys.state_names = (1..=sys.order()).map(|i| format!("x{i}")).collect();
    Ok(Reduced {
        sys,
        unstable_order: nu,
        from_order: s.order(),
        ..red
    })
}

/// Balanced truncation of a stable standard system.
fn balanced_truncation_stable(
    s: &DescriptorSystem,
    choice: OrderChoice,
    tol: &Tolerances,
) -> Result<Reduced, NumError> {
    let s = super::gss2ss(s, tol)?;
    let discrete = s.ts.is_some();
    let n = s.order();
    let sc = gramian_factor(s.a.as_ref(), s.b.as_ref(), discrete).map_err(|_| unstable())?;
    let so = gramian_factor(s.a.transpose(), s.c.transpose(), discrete).map_err(|_| unstable())?;
    check_stable(&s)?;
    let h = so.transpose() * &sc;
    let (hsv, u, v) = if h.nrows() == 0 || h.ncols() == 0 {
        (
            Vec::new(),
            Mat::zeros(h.nrows(), 0),
            Mat::zeros(h.ncols(), 0),
        )
    } else {
        let svd = h
            .thin_svd()
            .map_err(|_| NumError::IllConditioned("SVD did not converge".into()))?;
        let sd = svd.S().column_vector();
        let k = h.nrows().min(h.ncols());
        (
            (0..k).map(|i| sd[i]).collect::<Vec<_>>(),
            svd.U().to_owned(),
            svd.V().to_owned(),
        )
    };
    let mut all = hsv.clone();
    all.resize(n, 0.0);
    let nz = hsv.iter().filter(|&&x| x > 0.0).count();
    let r = match choice {
        OrderChoice::Order(r) => r.min(nz),
        OrderChoice::Tolerance(t) => hsv
            .iter()
            .filter(|&&x| x > t * hsv.first().copied().unwrap_or(0.0))
            .count(),
    };
    let isq: Vec<f64> = hsv[..r].iter().map(|x| 1.0 / x.sqrt()).collect();
    let tr = Mat::from_fn(n, r, |i, j| {
        (0..v.nrows()).map(|k| sc[(i, k)] * v[(k, j)]).sum::<f64>() * isq[j]
    });
    let tl = Mat::from_fn(n, r, |i, j| {
        (0..u.nrows()).map(|k| so[(i, k)] * u[(k, j)]).sum::<f64>() * isq[j]
    });
    let sys = DescriptorSystem {
        e: None,
        a: tl.transpose() * &s.a * &tr,
        b: tl.transpose() * &s.b,
        c: &s.c * &tr,
        d: s.d.clone(),
        ts: s.ts,
        state_names: (1..=r).map(|i| format!("x{i}")).collect(),
        input_names: s.input_names.clone(),
        output_names: s.output_names.clone(),
        groups: s.groups,
    };
    let error_bound = 2.0 * all[r..].iter().sum::<f64>();
    Ok(Reduced {
        sys,
        hsv: all,
        error_bound,
        unstable_order: 0,
        from_order: n,
    })
}

fn unstable() -> NumError {
    NumError::Undefined("balanced truncation needs a stable system".into())
}

fn check_stable(s: &DescriptorSystem) -> Result<(), NumError> {
    let f = super::schur::real_schur(s.a.as_ref());
    let ev = super::schur::quasi_triangular_eigenvalues(f.s.as_ref(), None, 0.0);
    let ok = ev.iter().all(|e| match e {
        super::schur::Eig::Finite(z) => super::split::is_stable(*z, s.ts.is_some()),
        super::schur::Eig::Infinite => true,
    });
    if ok {
        Ok(())
    } else {
        Err(unstable())
    }
}
