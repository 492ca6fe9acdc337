//! Minimal realization of standard state-space systems by orthogonal
//! staircase reductions (the controllability staircase of SLICOT `TB01UD`,
//! applied to the system and then to its dual, as in `TB01PD` with `JOB = 'M'`).
//!
//! Method:
//! 1. Controllability staircase. With `T = I`, compress the columns of `B` by
//!    an SVD `B = U Σ Vᵀ` to rank `r₁`; apply `Uᵀ · U` to `A` (and `Uᵀ` to `B`,
//!    `U` to `C`). The block `A[r₁.., ..r₁]` is the next "input" of the
//!    staircase; compress it the same way on the trailing rows, and repeat
//!    until a block has rank 0 or all `n` states are reached. The leading
//!    `k = r₁ + r₂ + …` states are the controllable part.
//! 2. Observability: the same on `(Aᵀ, Cᵀ, Bᵀ)` of the controllable part.
//!
//! Rank decisions: singular values above `Tolerances::threshold(‖[A B]‖₁, n²)`
//! (with the default relative tolerance: `n² ε ‖[A B]‖₁`, SLICOT TB01PD's `TOLDEF`).
//! Cost: O(n³) per step, O(n⁴) worst case (one step per state), O(n³) typical.
//! Reference: Varga, "Minimal realization procedures based on balancing and
//! related techniques" (1991); SLICOT TB01PD. Every transformation is orthogonal,
//! so the reduced system equals the original transfer function to rounding.

use super::linalg::{left_svd, norm1};
use super::tolerances::Tolerances;
use faer::Mat;

/// `(A, B, C)` of the controllable part and its order.
fn controllable_part(
    a: &Mat<f64>,
    b: &Mat<f64>,
    c: &Mat<f64>,
    tol: &Tolerances,
    context: Option<Context>,
) -> (Mat<f64>, Mat<f64>, Mat<f64>) {
    let n = a.nrows();
    let m = b.ncols();
    let mut a = a.clone();
    let mut b = b.clone();
    let mut c = c.clone();
    // SLICOT TB01PD's default TOLDEF = N·N·ε (relative).
    let (scale, size) = match context {
        Some(ctx) => (ctx.scale, ctx.size),
        None => (norm1(a.as_ref()).max(norm1(b.as_ref())), n * n),
    };
    let thr = tol.threshold(scale, size.max(1));
    let mut k = 0; // states found controllable so far
                   // The current "input" block: rows k..n of (B for the first step, then A[:, prev block]).
    let mut col0 = 0usize;
    let mut ncols = m;
    let mut first = true;
    while k < n {
        let blk = if first {
            b.submatrix(k, 0, n - k, m).to_owned()
        } else {
            a.submatrix(k, col0, n - k, ncols).to_owned()
        };
        let (u, s) = left_svd(blk.as_ref());
        let r = s.iter().filter(|&&x| x > thr).count();
        if r == 0 {
            break;
        }
        // Apply T = diag(I_k, U) on the trailing rows/columns.
        let nk = n - k;
        let rows = a.submatrix(k, 0, nk, n).to_owned();
        let new_rows = u.transpose() * &rows;
        a.submatrix_mut(k, 0, nk, n).copy_from(&new_rows);
        let cols = a.submatrix(0, k, n, nk).to_owned();
        let new_cols = &cols * &u;
        a.submatrix_mut(0, k, n, nk).copy_from(&new_cols);
        let brows = b.submatrix(k, 0, nk, m).to_owned();
        let nb = u.transpose() * &brows;
        b.submatrix_mut(k, 0, nk, m).copy_from(&nb);
        let ccols = c.submatrix(0, k, c.nrows(), nk).to_owned();
        let nc = &ccols * &u;
        c.submatrix_mut(0, k, c.nrows(), nk).copy_from(&nc);
        col0 = k;
        ncols = r;
        k += r;
        first = false;
    }
    (
        a.submatrix(0, 0, k, k).to_owned(),
        b.submatrix(0, 0, k, m).to_owned(),
        c.submatrix(0, 0, c.nrows(), k).to_owned(),
    )
}

/// The scale and problem size of the rank decisions when the system at hand
/// is a part of a larger one (the rounding residue lives at the scale of the
/// whole): thresholds are `Tolerances::threshold(scale, size)`.
#[derive(Clone, Copy, Debug)]
pub struct Context {
    pub scale: f64,
    pub size: usize,
}

/// A minimal realization `(Ar, Br, Cr)` of `(A, B, C)` (D is unchanged).
pub fn minreal(
    a: &Mat<f64>,
    b: &Mat<f64>,
    c: &Mat<f64>,
    tol: &Tolerances,
) -> (Mat<f64>, Mat<f64>, Mat<f64>) {
    minreal_in(a, b, c, tol, None)
}

/// [`minreal`] with the rank decisions taken at the scale of an enclosing system.
pub fn minreal_in(
    a: &Mat<f64>,
    b: &Mat<f64>,
    c: &Mat<f64>,
    tol: &Tolerances,
    context: Option<Context>,
) -> (Mat<f64>, Mat<f64>, Mat<f64>) {
    // Both passes decide at the scale of the system given (the observability
    // pass works on the controllable part, whose own norms can be at the
    // level of the rounding it must judge: a mode with C·v ≈ 1e-17 on a
    // system with A = 0 looked observable next to its own ‖C‖).
    let n = a.nrows();
    let size = (n * n).max(1);
    let ctx_c = context.or(Some(Context {
        scale: norm1(a.as_ref()).max(norm1(b.as_ref())),
        size,
    }));
    let ctx_o = context.or(Some(Context {
        scale: norm1(a.as_ref()).max(norm1(c.transpose())),
        size,
    }));
    let (a1, b1, c1) = controllable_part(a, b, c, tol, ctx_c);
    // Dual: observability of (A1, C1) is controllability of (A1ᵀ, C1ᵀ).
    let (a2t, c2t, b2t) = controllable_part(
        &a1.transpose().to_owned(),
        &c1.transpose().to_owned(),
        &b1.transpose().to_owned(),
        tol,
        ctx_o,
    );
    (
        a2t.transpose().to_owned(),
        b2t.transpose().to_owned(),
        c2t.transpose().to_owned(),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    fn m(r: usize, c: usize, v: &[f64]) -> Mat<f64> {
        Mat::from_fn(r, c, |i, j| v[i * c + j])
    }

    #[test]
    fn removes_uncontrollable_and_unobservable_modes() {
        // diag(-1, -2, -3): mode -2 uncontrollable, mode -3 unobservable.
        let a = m(3, 3, &[-1., 0., 0., 0., -2., 0., 0., 0., -3.]);
        let b = m(3, 1, &[1., 0., 1.]);
        let c = m(1, 3, &[1., 1., 0.]);
        let (ar, br, cr) = minreal(&a, &b, &c, &Tolerances::default());
        assert_eq!(ar.nrows(), 1);
        assert!((ar[(0, 0)] + 1.0).abs() < 1e-12);
        assert!((br[(0, 0)] * cr[(0, 0)] - 1.0).abs() < 1e-12);
    }

    #[test]
    fn keeps_minimal_systems_and_handles_empty() {
        let a = m(2, 2, &[0., 1., -2., -3.]);
        let b = m(2, 1, &[0., 1.]);
        let c = m(1, 2, &[1., 0.]);
        assert_eq!(minreal(&a, &b, &c, &Tolerances::default()).0.nrows(), 2);
        let e = Mat::<f64>::zeros(0, 0);
        let (a0, _, _) = minreal(
            &e,
            &Mat::zeros(0, 2),
            &Mat::zeros(3, 0),
            &Tolerances::default(),
        );
        assert_eq!(a0.nrows(), 0);
    }
}
