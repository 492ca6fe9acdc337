//! Small dense helpers on top of faer: norms, ranks, orthogonal range splits.

use faer::{Mat, MatRef};

/// The 1-norm (largest absolute column sum).
pub fn norm1(m: MatRef<'_, f64>) -> f64 {
    (0..m.ncols())
        .map(|j| (0..m.nrows()).map(|i| m[(i, j)].abs()).sum::<f64>())
        .fold(0.0, f64::max)
}

/// Singular values in decreasing order (empty for an empty matrix).
pub fn singular_values(m: MatRef<'_, f64>) -> Vec<f64> {
    if m.nrows() == 0 || m.ncols() == 0 {
        return Vec::new();
    }
    let mut s = m.singular_values().unwrap_or_default();
    s.sort_by(|a, b| b.total_cmp(a));
    s
}

/// Numerical rank: the number of singular values above `tol`.
pub fn rank(m: MatRef<'_, f64>, tol: f64) -> usize {
    singular_values(m).iter().filter(|&&s| s > tol).count()
}

/// Full SVD `M = U Σ Vᵀ`, with singular values sorted decreasingly.
/// Returns `(U, σ)`; `U` is square (`nrows × nrows`).
pub fn left_svd(m: MatRef<'_, f64>) -> (Mat<f64>, Vec<f64>) {
    let r = m.nrows();
    if r == 0 {
        return (Mat::zeros(0, 0), Vec::new());
    }
    if m.ncols() == 0 {
        return (Mat::identity(r, r), Vec::new());
    }
    let svd = m.svd().expect("SVD of a finite matrix converges");
    let u = svd.U().to_owned();
    let s = svd.S().column_vector();
    let sv: Vec<f64> = (0..s.nrows()).map(|i| s[i]).collect();
    // faer returns them sorted decreasingly; keep the pairing with U's columns.
    (u, sv)
}
