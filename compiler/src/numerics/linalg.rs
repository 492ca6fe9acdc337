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
    let (scale, scaled) = power_of_two_scaled(m);
    let mut s = match scaled.as_ref().singular_values() {
        Ok(s) => s,
        Err(_) => left_svd(m).1,
    };
    s.iter_mut().for_each(|x| *x *= scale);
    s.sort_by(|a, b| b.total_cmp(a));
    s
}

/// `M / 2^k` with `2^k` the power of two nearest `max |m_ij|` (exact: only
/// exponents change; subnormal results flushed to zero), and `2^k`: SVDs of
/// matrices with entries near the overflow or underflow limits then converge.
fn power_of_two_scaled(m: MatRef<'_, f64>) -> (f64, Mat<f64>) {
    let big = (0..m.ncols())
        .flat_map(|j| (0..m.nrows()).map(move |i| (i, j)))
        .map(|(i, j)| m[(i, j)].abs())
        .fold(0.0, f64::max);
    if !(big.is_finite() && big > 0.0) {
        return (1.0, m.to_owned());
    }
    if big < f64::MIN_POSITIVE {
        // Only subnormal entries: zero to rounding.
        return (1.0, Mat::zeros(m.nrows(), m.ncols()));
    }
    let scale = 2f64.powi(big.log2().round() as i32);
    // Subnormal entries (below 2.2e-308 of the largest, which is now about
    // 1) flushed to zero: far below rounding, and they stall the SVD.
    let flush = |x: f64| if x.abs() < f64::MIN_POSITIVE { 0.0 } else { x };
    (
        scale,
        Mat::from_fn(m.nrows(), m.ncols(), |i, j| flush(m[(i, j)] / scale)),
    )
}

/// Numerical rank: the number of singular values above `tol`.
pub fn rank(m: MatRef<'_, f64>, tol: f64) -> usize {
    if let Some(nonzeros) = monomial_entries(m) {
        // At most one nonzero per row and column: the singular values are
        // the magnitudes of the nonzeros, exactly (an ODE's E is of this
        // form; its SVD would cost O(n³) for nothing).
        return nonzeros.iter().filter(|&&s| s > tol).count();
    }
    singular_values(m).iter().filter(|&&s| s > tol).count()
}

/// The magnitudes of the nonzeros of `m` when each row and each column
/// has at most one (a permuted diagonal), else `None`. One pass.
fn monomial_entries(m: MatRef<'_, f64>) -> Option<Vec<f64>> {
    let mut col_used = vec![false; m.ncols()];
    let mut out = Vec::new();
    for i in 0..m.nrows() {
        let mut found = false;
        for j in 0..m.ncols() {
            let v = m[(i, j)];
            if v != 0.0 {
                if found || col_used[j] || !v.is_finite() {
                    return None;
                }
                found = true;
                col_used[j] = true;
                out.push(v.abs());
            }
        }
    }
    Some(out)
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
    // Scaled by a power of two (exact), then faer's SVD; if that does not
    // converge, nalgebra's (another implementation of Golub–Kahan); a
    // matrix with a non-finite entry has no SVD (an invariant of the callers).
    let (scale, scaled) = power_of_two_scaled(m);
    // A wide matrix (r ≤ c): the thin SVD has the whole U and every
    // singular value, without the c × c right factor (a sampled annihilator
    // system of 320 × 2000 spent most of its time on that V).
    if r <= m.ncols() {
        if let Ok(svd) = scaled.as_ref().thin_svd() {
            let u = svd.U().to_owned();
            let s = svd.S().column_vector();
            let sv: Vec<f64> = (0..s.nrows()).map(|i| s[i] * scale).collect();
            return (u, sv);
        }
    }
    if let Ok(svd) = scaled.as_ref().svd() {
        let u = svd.U().to_owned();
        let s = svd.S().column_vector();
        // faer returns them sorted decreasingly; keep the pairing with U's columns.
        let sv: Vec<f64> = (0..s.nrows()).map(|i| s[i] * scale).collect();
        return (u, sv);
    }
    let (u, sv, _) =
        full_svd(m).expect("SVD of a finite matrix converges (faer and nalgebra both failed)");
    (u, sv)
}

/// Frobenius norm.
/// The minimum-norm least-squares solution of `A X = B` by the thin SVD,
/// singular values below `rcond·σ₁` dropped.
pub fn lstsq_min_norm(a: MatRef<'_, f64>, b: MatRef<'_, f64>, rcond: f64) -> Mat<f64> {
    let (m, n, k) = (a.nrows(), a.ncols(), b.ncols());
    let mut x = Mat::zeros(n, k);
    if m == 0 || n == 0 {
        return x;
    }
    let Ok(svd) = a.thin_svd() else {
        return x;
    };
    let (u, s, v) = (svd.U(), svd.S().column_vector(), svd.V());
    let s1 = (0..s.nrows()).map(|i| s[i]).fold(0.0, f64::max);
    for r in 0..s.nrows() {
        if s[r] <= rcond * s1 || s[r] == 0.0 {
            continue;
        }
        for c in 0..k {
            let ub: f64 = (0..m).map(|i| u[(i, r)] * b[(i, c)]).sum::<f64>() / s[r];
            for j in 0..n {
                x[(j, c)] += v[(j, r)] * ub;
            }
        }
    }
    x
}

pub fn norm_fro(m: MatRef<'_, f64>) -> f64 {
    let mut s = 0.0;
    for j in 0..m.ncols() {
        for i in 0..m.nrows() {
            s += m[(i, j)] * m[(i, j)];
        }
    }
    s.sqrt()
}

/// Row compression `Uᵀ M = [M₁; 0]` with `M₁` of full row rank `r`.
///
/// Returns the orthogonal `U` (`nrows × nrows`) and the rank `r`: the number
/// of singular values (SVD) or of diagonal entries of `R` in `M P = Q R`
/// (column-pivoted QR) above `tol`. Rows `r..` of `Uᵀ M` are below `tol` in
/// norm and are meant to be set to zero by the caller.
/// Cost: O(m² n) (QR) or O(m² n + m n²) (SVD).
/// Reference: SLICOT MB03OY (rank-revealing QR), Varga, MatrixPencils.jl `_preduce*`.
pub fn row_compress(m: MatRef<'_, f64>, tol: f64, method: super::RankMethod) -> (Mat<f64>, usize) {
    let (r, c) = (m.nrows(), m.ncols());
    // A block below the tolerance everywhere has rank 0 and needs no
    // transformation (faer's Householder QR of a zero block is not orthogonal).
    let maxabs = (0..c)
        .flat_map(|j| (0..r).map(move |i| (i, j)))
        .fold(0.0f64, |acc, (i, j)| acc.max(m[(i, j)].abs()));
    if r == 0 || c == 0 || maxabs <= tol / ((r * c) as f64).sqrt() || maxabs == 0.0 {
        return (Mat::identity(r, r), 0);
    }
    match method {
        super::RankMethod::Svd if r > 2 * c => {
            // Tall: M = Q [R; 0] first, then the SVD of the small R = U_r Σ V_rᵀ;
            // U = Q diag(U_r, I) (the same singular values, far less work).
            let qr = m.qr();
            let mut q = qr.compute_Q();
            let rr = qr.R().to_owned();
            let rsq = Mat::from_fn(c, c, |i, j| if i <= j { rr[(i, j)] } else { 0.0 });
            let (ur, s) = left_svd(rsq.as_ref());
            let lead = q.submatrix(0, 0, r, c) * &ur;
            q.submatrix_mut(0, 0, r, c).copy_from(&lead);
            (q, s.iter().filter(|&&x| x > tol).count())
        }
        super::RankMethod::Svd => {
            let (u, s) = left_svd(m);
            (u, s.iter().filter(|&&x| x > tol).count())
        }
        super::RankMethod::ColumnPivotedQr => {
            let qr = m.col_piv_qr();
            let rr = qr.R();
            let k = r.min(c);
            let rank = (0..k).take_while(|&i| rr[(i, i)].abs() > tol).count();
            (qr.compute_Q(), rank)
        }
    }
}

/// Column compression `M V = [M₁ 0]` with `M₁` of full column rank `r`
/// (the dual of [`row_compress`]): `V` (`ncols × ncols`) orthogonal, its
/// trailing `ncols − r` columns an orthonormal basis of the numerical right
/// nullspace of `M`.
pub fn col_compress(m: MatRef<'_, f64>, tol: f64, method: super::RankMethod) -> (Mat<f64>, usize) {
    row_compress(m.transpose(), tol, method)
}

/// RQ factorization `M = R Q` of an `m × n` matrix with `m ≤ n`: `Q` (`n × n`)
/// orthogonal, `R = [0 R₂]` with `R₂` (`m × m`) upper triangular in the
/// trailing columns (LAPACK `dgerqf` convention).
///
/// Method: with the row and column reversal `J`, the QR factorization
/// `(J M)ᵀ = Q̃ R̃` gives `M = J R̃ᵀ Q̃ᵀ`; reversing the order of the columns of
/// `Q̃` and of `R̃ᵀ J`'s rows turns the lower triangle into an upper one.
/// Cost: O(m n²) with `Q` formed.
pub fn rq(m: MatRef<'_, f64>) -> (Mat<f64>, Mat<f64>) {
    let (r, c) = (m.nrows(), m.ncols());
    if r == 0 || c == 0 {
        return (Mat::zeros(r, c), Mat::identity(c, c));
    }
    // M̃ = J_r M J_c; M̃ᵀ = Q̃ R̃  ⇒  M = J_r R̃ᵀ Q̃ᵀ J_c = (J_r R̃ᵀ J_c)(J_c Q̃ᵀ J_c).
    let mt = Mat::from_fn(c, r, |i, j| m[(r - 1 - j, c - 1 - i)]);
    let qr = mt.qr();
    let qt = qr.compute_Q();
    let rt = qr.R().to_owned(); // c × r upper triangular (first min rows)
    let rr = Mat::from_fn(r, c, |i, j| rt[(c - 1 - j, r - 1 - i)]);
    let q = Mat::from_fn(c, c, |i, j| qt[(c - 1 - j, c - 1 - i)]);
    (rr, q)
}

/// Solve the small dense system `M x = b` (`M` given by rows, `k × k`) by
/// Gaussian elimination with complete pivoting; `None` when `M` is singular
/// to working precision. Used by the block solvers (k ≤ 8).
pub fn solve_small(mut m: Vec<Vec<f64>>, mut b: Vec<f64>) -> Option<Vec<f64>> {
    let k = b.len();
    let mut perm: Vec<usize> = (0..k).collect();
    let scale = m
        .iter()
        .flat_map(|r| r.iter())
        .fold(0.0f64, |a, &x| a.max(x.abs()));
    if scale == 0.0 {
        return if k == 0 { Some(b) } else { None };
    }
    for p in 0..k {
        let (mut bi, mut bj, mut bv) = (p, p, -1.0);
        for (i, row) in m.iter().enumerate().skip(p) {
            for (j, &x) in row.iter().enumerate().skip(p) {
                if x.abs() > bv {
                    (bi, bj, bv) = (i, j, x.abs());
                }
            }
        }
        if bv <= f64::EPSILON * scale * 1e-3 {
            return None;
        }
        m.swap(p, bi);
        b.swap(p, bi);
        for row in m.iter_mut() {
            row.swap(p, bj);
        }
        perm.swap(p, bj);
        for i in p + 1..k {
            let f = m[i][p] / m[p][p];
            if f != 0.0 {
                for j in p..k {
                    m[i][j] -= f * m[p][j];
                }
                b[i] -= f * b[p];
            }
        }
    }
    let mut y = vec![0.0; k];
    for i in (0..k).rev() {
        let mut acc = b[i];
        for j in i + 1..k {
            acc -= m[i][j] * y[j];
        }
        y[i] = acc / m[i][i];
    }
    let mut x = vec![0.0; k];
    for (pos, &var) in perm.iter().enumerate() {
        x[var] = y[pos];
    }
    Some(x)
}

/// `M` with `f(i, j)` written over it, as a faer matrix built by rows.
pub fn from_rows(rows: &[&[f64]]) -> Mat<f64> {
    let r = rows.len();
    let c = rows.first().map_or(0, |x| x.len());
    Mat::from_fn(r, c, |i, j| rows[i][j])
}

/// The full SVD `M = U Σ Vᵀ` (`U`, `V` square, `σ` decreasing), robust: on
/// `M` scaled by a power of two (exact) with faer, then with nalgebra if
/// faer does not converge. `None` only when both fail (a matrix with a
/// non-finite entry).
pub fn full_svd(m: MatRef<'_, f64>) -> Option<(Mat<f64>, Vec<f64>, Mat<f64>)> {
    let (r, c) = (m.nrows(), m.ncols());
    if r == 0 || c == 0 {
        return Some((Mat::identity(r, r), Vec::new(), Mat::identity(c, c)));
    }
    let (scale, scaled) = power_of_two_scaled(m);
    if let Ok(svd) = scaled.as_ref().svd() {
        let s = svd.S().column_vector();
        let sv = (0..s.nrows()).map(|i| s[i] * scale).collect();
        return Some((svd.U().to_owned(), sv, svd.V().to_owned()));
    }
    if (0..c).any(|j| (0..r).any(|i| !scaled[(i, j)].is_finite())) {
        return None;
    }
    let na = nalgebra::DMatrix::from_fn(r, c, |i, j| scaled[(i, j)]);
    let svd = nalgebra::linalg::SVD::try_new(na, true, true, f64::EPSILON, 10_000)?;
    let (u1, vt1) = (svd.u?, svd.v_t?);
    let mut order: Vec<usize> = (0..svd.singular_values.len()).collect();
    order.sort_by(|&a, &b| svd.singular_values[b].total_cmp(&svd.singular_values[a]));
    let u = complete(&Mat::from_fn(r, order.len(), |i, k| u1[(i, order[k])]));
    let v = complete(&Mat::from_fn(c, order.len(), |i, k| vt1[(order[k], i)]));
    let sv = order
        .iter()
        .map(|&o| svd.singular_values[o] * scale)
        .collect();
    Some((u, sv, v))
}

/// A square orthogonal matrix whose first columns are the orthonormal `q1`
/// (the rest: an orthonormal basis of its complement, from a QR of `[q1 I]`).
fn complete(q1: &Mat<f64>) -> Mat<f64> {
    let (n, k) = (q1.nrows(), q1.ncols());
    let mut full = Mat::<f64>::zeros(n, k + n);
    full.submatrix_mut(0, 0, n, k).copy_from(q1);
    for i in 0..n {
        full[(i, k + i)] = 1.0;
    }
    let q = full.as_ref().qr().compute_Q();
    Mat::from_fn(n, n, |i, j| if j < k { q1[(i, j)] } else { q[(i, j)] })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The rank of a permuted diagonal (counted) agrees with the SVD's.
    #[test]
    fn monomial_rank_agrees_with_the_svd() {
        let mut m = Mat::<f64>::zeros(5, 4);
        m[(0, 2)] = 3.0;
        m[(2, 0)] = -1e-12;
        m[(3, 1)] = 0.5;
        m[(4, 3)] = 2.0;
        assert!(monomial_entries(m.as_ref()).is_some());
        for tol in [0.0, 1e-13, 1e-11, 1.0, 2.5, 4.0] {
            let svd = singular_values(m.as_ref())
                .iter()
                .filter(|&&s| s > tol)
                .count();
            assert_eq!(rank(m.as_ref(), tol), svd, "tol {tol}");
        }
        // Two nonzeros in one column: the SVD decides (rank 3 above 1e-10:
        // column 2 once, and 0.5 and 2; the 1e-12 is below).
        m[(1, 2)] = 1.0;
        assert!(monomial_entries(m.as_ref()).is_none());
        assert_eq!(rank(m.as_ref(), 1e-10), 3);
    }
}
