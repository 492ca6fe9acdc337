//! Sylvester, generalized Sylvester and Lyapunov equations by the
//! Bartels–Stewart approach: reduce the coefficients to (generalized) real
//! Schur form, solve the quasi-triangular equation block by block (1×1 and
//! 2×2 blocks, each a Kronecker system of at most 8 unknowns), transform back.
//!
//! References: Bartels & Stewart (1972); Kågström & Westin (1989) for the
//! generalized Sylvester equation (LAPACK `dtgsyl`); Barraud (1977) for the
//! discrete Lyapunov equation; SLICOT SB04MD, SB03MD, SG03AD.
//! Cost: O(n³ + m³ + n m (n + m)) flops for `n × m` unknowns.

use super::error::NumError;
use super::linalg::solve_small;
use super::schur::{blocks, gen_schur, real_schur};
use faer::{Mat, MatRef};

fn unique(equation: &'static str, detail: &str) -> NumError {
    NumError::NotUniquelySolvable {
        equation,
        detail: detail.to_string(),
    }
}

fn check_square(m: MatRef<'_, f64>, what: &str) -> Result<(), NumError> {
    if m.nrows() != m.ncols() {
        return Err(NumError::Dimension(format!(
            "{what} must be square, is {}×{}",
            m.nrows(),
            m.ncols()
        )));
    }
    Ok(())
}

/// Solve `A X + X B = C` (`A` n×n, `B` m×m, `C` n×m).
///
/// Unique iff `λ(A) ∩ λ(−B) = ∅`; otherwise an error naming the condition.
pub fn sylvester(
    a: MatRef<'_, f64>,
    b: MatRef<'_, f64>,
    c: MatRef<'_, f64>,
) -> Result<Mat<f64>, NumError> {
    check_square(a, "A")?;
    check_square(b, "B")?;
    let (n, m) = (a.nrows(), b.nrows());
    if c.nrows() != n || c.ncols() != m {
        return Err(NumError::Dimension(format!("C must be {n}×{m}")));
    }
    let fa = real_schur(a);
    let fb = real_schur(b);
    let mut y = fa.q.transpose() * c * &fb.q;
    let (sa, sb) = (&fa.s, &fb.s);
    let rb = blocks(sa.as_ref());
    let cb = blocks(sb.as_ref());
    for &(j0, qj) in &cb {
        for &(i0, pi) in rb.iter().rev() {
            // rhs = F_ij − Σ_{k>i} Sa_ik Y_kj − Σ_{l<j} Y_il Sb_lj
            let mut rhs = vec![0.0; pi * qj];
            for jj in 0..qj {
                for ii in 0..pi {
                    let (r, cc) = (i0 + ii, j0 + jj);
                    let mut v = y[(r, cc)];
                    for k in i0 + pi..n {
                        v -= sa[(r, k)] * y[(k, cc)];
                    }
                    for l in 0..j0 {
                        v -= y[(r, l)] * sb[(l, cc)];
                    }
                    rhs[ii + pi * jj] = v;
                }
            }
            // (I ⊗ Sa_ii + Sb_jjᵀ ⊗ I) vec Y = rhs
            let k = pi * qj;
            let mut mat = vec![vec![0.0; k]; k];
            for jj in 0..qj {
                for ii in 0..pi {
                    let row = ii + pi * jj;
                    for l in 0..pi {
                        mat[row][l + pi * jj] += sa[(i0 + ii, i0 + l)];
                    }
                    for l in 0..qj {
                        mat[row][ii + pi * l] += sb[(j0 + l, j0 + jj)];
                    }
                }
            }
            let x = solve_small(mat, rhs)
                .ok_or_else(|| unique("Sylvester", "A and −B have a common eigenvalue"))?;
            for jj in 0..qj {
                for ii in 0..pi {
                    y[(i0 + ii, j0 + jj)] = x[ii + pi * jj];
                }
            }
        }
    }
    Ok(&fa.q * &y * fb.q.transpose())
}

/// Solve the generalized Sylvester system `A R − L B = C`, `D R − L E = F`
/// (`A, D` n×n; `B, E` m×m; `R, L, C, F` n×m). Returns `(R, L)`.
///
/// Unique iff the pencils `A − λD` and `B − λE` are regular with no common
/// eigenvalue (LAPACK `dtgsyl`).
pub fn gen_sylvester(
    a: MatRef<'_, f64>,
    d: MatRef<'_, f64>,
    b: MatRef<'_, f64>,
    e: MatRef<'_, f64>,
    c: MatRef<'_, f64>,
    f: MatRef<'_, f64>,
) -> Result<(Mat<f64>, Mat<f64>), NumError> {
    for (m, w) in [(a, "A"), (d, "D"), (b, "B"), (e, "E")] {
        check_square(m, w)?;
    }
    let (n, m) = (a.nrows(), b.nrows());
    if d.nrows() != n
        || e.nrows() != m
        || c.nrows() != n
        || c.ncols() != m
        || f.nrows() != n
        || f.ncols() != m
    {
        return Err(NumError::Dimension(format!(
            "expected n = {n}, m = {m} throughout"
        )));
    }
    let g1 = gen_schur(a, d);
    let g2 = gen_schur(b, e);
    let mut r = g1.q.transpose() * c * &g2.z;
    let mut l = g1.q.transpose() * f * &g2.z;
    // r, l hold the right-hand sides C̃, F̃ and are overwritten by R̃, L̃.
    let (s1, t1, s2, t2) = (&g1.s, &g1.t, &g2.s, &g2.t);
    let rb = blocks(s1.as_ref());
    let cb = blocks(s2.as_ref());
    for &(j0, qj) in &cb {
        for &(i0, pi) in rb.iter().rev() {
            let k = pi * qj;
            let mut rhs = vec![0.0; 2 * k];
            for jj in 0..qj {
                for ii in 0..pi {
                    let (row, col) = (i0 + ii, j0 + jj);
                    let (mut v1, mut v2) = (r[(row, col)], l[(row, col)]);
                    for kk in i0 + pi..n {
                        v1 -= s1[(row, kk)] * r[(kk, col)];
                        v2 -= t1[(row, kk)] * r[(kk, col)];
                    }
                    // Columns < j0 of `l` already hold the solved L̃.
                    for ll in 0..j0 {
                        v1 += l[(row, ll)] * s2[(ll, col)];
                        v2 += l[(row, ll)] * t2[(ll, col)];
                    }
                    rhs[ii + pi * jj] = v1;
                    rhs[k + ii + pi * jj] = v2;
                }
            }
            // Unknowns: vec R_ij (k) then vec L_ij (k).
            let mut mat = vec![vec![0.0; 2 * k]; 2 * k];
            for (eq0, sm, tm) in [(0usize, s1, s2), (k, t1, t2)] {
                for jj in 0..qj {
                    for ii in 0..pi {
                        let row = eq0 + ii + pi * jj;
                        for q in 0..pi {
                            mat[row][q + pi * jj] += sm[(i0 + ii, i0 + q)];
                        }
                        for q in 0..qj {
                            mat[row][k + ii + pi * q] -= tm[(j0 + q, j0 + jj)];
                        }
                    }
                }
            }
            let x = solve_small(mat, rhs).ok_or_else(|| {
                unique(
                    "generalized Sylvester",
                    "the pencils A − λD and B − λE share an eigenvalue or one is singular",
                )
            })?;
            for jj in 0..qj {
                for ii in 0..pi {
                    r[(i0 + ii, j0 + jj)] = x[ii + pi * jj];
                    l[(i0 + ii, j0 + jj)] = x[k + ii + pi * jj];
                }
            }
        }
    }
    // R = Z₁ R̃ Z₂ᵀ, L = Q₁ L̃ Q₂ᵀ.
    Ok((&g1.z * &r * g2.z.transpose(), &g1.q * &l * g2.q.transpose()))
}

/// Solve the continuous Lyapunov equation `A X + X Aᵀ + Q = 0` (`Q` symmetric).
/// Unique iff no two eigenvalues of `A` sum to zero.
pub fn lyap(a: MatRef<'_, f64>, q: MatRef<'_, f64>) -> Result<Mat<f64>, NumError> {
    check_square(a, "A")?;
    let x = sylvester(a, a.transpose(), (-q).as_ref())
        .map_err(|_| unique("Lyapunov", "A has eigenvalues λᵢ + λⱼ = 0"))?;
    Ok(symmetrize(&x))
}

/// Solve the discrete Lyapunov (Stein) equation `A X Aᵀ − X + Q = 0`.
/// Unique iff no two eigenvalues of `A` have `λᵢ λⱼ = 1`.
pub fn dlyap(a: MatRef<'_, f64>, q: MatRef<'_, f64>) -> Result<Mat<f64>, NumError> {
    check_square(a, "A")?;
    let n = a.nrows();
    if q.nrows() != n || q.ncols() != n {
        return Err(NumError::Dimension(format!("Q must be {n}×{n}")));
    }
    let fa = real_schur(a);
    let s = &fa.s;
    let qt = fa.q.transpose() * q * &fa.q;
    let mut y = Mat::<f64>::zeros(n, n);
    let bl = blocks(s.as_ref());
    for &(j0, qj) in bl.iter().rev() {
        // P = Σ_{l>j} Y_{:,l} S_{j,l}ᵀ  (n × qj)
        let mut p = Mat::<f64>::zeros(n, qj);
        for r in 0..n {
            for jj in 0..qj {
                let mut v = 0.0;
                for l in j0 + qj..n {
                    v += y[(r, l)] * s[(j0 + jj, l)];
                }
                p[(r, jj)] = v;
            }
        }
        // W_kj = Y_kj S_jjᵀ + P_kj, filled as rows k are solved.
        let mut w = Mat::<f64>::zeros(n, qj);
        for &(i0, pi) in bl.iter().rev() {
            let k = pi * qj;
            let mut rhs = vec![0.0; k];
            for jj in 0..qj {
                for ii in 0..pi {
                    let row = i0 + ii;
                    let mut v = -qt[(row, j0 + jj)];
                    for q2 in 0..pi {
                        v -= s[(row, i0 + q2)] * p[(i0 + q2, jj)];
                    }
                    for kk in i0 + pi..n {
                        v -= s[(row, kk)] * w[(kk, jj)];
                    }
                    rhs[ii + pi * jj] = v;
                }
            }
            // (S_jj ⊗ S_ii − I) vec Y = rhs
            let mut mat = vec![vec![0.0; k]; k];
            for jj in 0..qj {
                for ii in 0..pi {
                    let row = ii + pi * jj;
                    for c2 in 0..qj {
                        for c1 in 0..pi {
                            mat[row][c1 + pi * c2] += s[(j0 + jj, j0 + c2)] * s[(i0 + ii, i0 + c1)];
                        }
                    }
                    mat[row][row] -= 1.0;
                }
            }
            let x = solve_small(mat, rhs)
                .ok_or_else(|| unique("discrete Lyapunov", "A has eigenvalues with λᵢ λⱼ = 1"))?;
            for jj in 0..qj {
                for ii in 0..pi {
                    y[(i0 + ii, j0 + jj)] = x[ii + pi * jj];
                }
            }
            for ii in 0..pi {
                for jj in 0..qj {
                    let mut v = p[(i0 + ii, jj)];
                    for c in 0..qj {
                        v += y[(i0 + ii, j0 + c)] * s[(j0 + jj, j0 + c)];
                    }
                    w[(i0 + ii, jj)] = v;
                }
            }
        }
    }
    Ok(symmetrize(&(&fa.q * &y * fa.q.transpose())))
}

fn symmetrize(x: &Mat<f64>) -> Mat<f64> {
    let n = x.nrows();
    Mat::from_fn(n, n, |i, j| 0.5 * (x[(i, j)] + x[(j, i)]))
}

/// A factor `S` (n × r) with `X = S Sᵀ` of the Gramian solving
/// `A X + X Aᵀ + B Bᵀ = 0` (continuous) or `A X Aᵀ − X + B Bᵀ = 0` (discrete),
/// for stable `A`.
///
/// Method: solve for `X` ([`lyap`]/[`dlyap`]), then `X = V Λ Vᵀ` by the
/// symmetric eigendecomposition and `S = V Λ^{1/2}` over the eigenvalues above
/// `n ε λ_max` (negative rounding residue is dropped). Unlike Hammarling's
/// method (SLICOT SB03OD), the factor is formed from `X`, so directions with
/// Gramian eigenvalues below about `ε λ_max` are not resolved; they are the
/// ones balanced truncation discards.
pub fn gramian_factor(
    a: MatRef<'_, f64>,
    b: MatRef<'_, f64>,
    discrete: bool,
) -> Result<Mat<f64>, NumError> {
    let q = b * b.transpose();
    let x = if discrete {
        dlyap(a, q.as_ref())?
    } else {
        lyap(a, q.as_ref())?
    };
    Ok(psd_factor(&x))
}

/// `S` with `X ≈ S Sᵀ` for a symmetric positive semidefinite `X`.
pub fn psd_factor(x: &Mat<f64>) -> Mat<f64> {
    let n = x.nrows();
    if n == 0 {
        return Mat::zeros(0, 0);
    }
    let evd = x
        .self_adjoint_eigen(faer::Side::Lower)
        .expect("symmetric EVD converges");
    let s = evd.S().column_vector();
    let u = evd.U();
    let lmax = (0..n).map(|i| s[i]).fold(0.0, f64::max);
    let keep: Vec<usize> = (0..n)
        .filter(|&i| s[i] > (n as f64) * f64::EPSILON * lmax)
        .collect();
    Mat::from_fn(n, keep.len(), |i, k| u[(i, keep[k])] * s[keep[k]].sqrt())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::numerics::linalg::{from_rows, norm_fro};

    fn a3() -> Mat<f64> {
        from_rows(&[&[-1., 2., 0.], &[-3., -1., 1.], &[0.5, 0., -4.]])
    }

    #[test]
    fn sylvester_solves_with_complex_blocks() {
        let a = a3();
        let b = from_rows(&[&[-2., 1.], &[-1., -2.]]);
        let c = from_rows(&[&[1., 2.], &[0., -1.], &[3., 1.]]);
        let x = sylvester(a.as_ref(), b.as_ref(), c.as_ref()).unwrap();
        let r = &a * &x + &x * &b - &c;
        assert!(norm_fro(r.as_ref()) < 1e-13 * norm_fro(x.as_ref()).max(1.0));
        // A and −A share eigenvalues: no unique solution.
        let bad = sylvester(
            a.as_ref(),
            (-&a).as_ref(),
            Mat::<f64>::identity(3, 3).as_ref(),
        );
        assert!(matches!(bad, Err(NumError::NotUniquelySolvable { .. })));
    }

    #[test]
    fn generalized_sylvester_solves() {
        let a = a3();
        let d = from_rows(&[&[2., 0.1, 0.], &[0., 1., 0.2], &[0.3, 0., 1.5]]);
        let b = from_rows(&[&[3., 1.], &[-1., 2.]]);
        let e = from_rows(&[&[1., 0.5], &[0., 2.]]);
        let c = from_rows(&[&[1., 2.], &[0., -1.], &[3., 1.]]);
        let f = from_rows(&[&[0., 1.], &[2., 0.], &[-1., 1.]]);
        let (r, l) = gen_sylvester(
            a.as_ref(),
            d.as_ref(),
            b.as_ref(),
            e.as_ref(),
            c.as_ref(),
            f.as_ref(),
        )
        .unwrap();
        let r1 = &a * &r - &l * &b - &c;
        let r2 = &d * &r - &l * &e - &f;
        let sc = norm_fro(r.as_ref()) + norm_fro(l.as_ref());
        assert!(norm_fro(r1.as_ref()) < 1e-13 * sc && norm_fro(r2.as_ref()) < 1e-13 * sc);
    }

    #[test]
    fn lyapunov_continuous_and_discrete() {
        let a = a3();
        let b = from_rows(&[&[1.], &[0.], &[2.]]);
        let q = &b * b.transpose();
        let x = lyap(a.as_ref(), q.as_ref()).unwrap();
        let r = &a * &x + &x * a.transpose() + &q;
        assert!(norm_fro(r.as_ref()) < 1e-13 * norm_fro(x.as_ref()));
        let s = gramian_factor(a.as_ref(), b.as_ref(), false).unwrap();
        let xs = &s * s.transpose() - &x;
        assert!(norm_fro(xs.as_ref()) < 1e-12 * norm_fro(x.as_ref()));
        let ad = from_rows(&[&[0.5, 0.3, 0.], &[-0.4, 0.6, 0.1], &[0., 0.2, -0.7]]);
        let xd = dlyap(ad.as_ref(), q.as_ref()).unwrap();
        let rd = &ad * &xd * ad.transpose() - &xd + &q;
        assert!(norm_fro(rd.as_ref()) < 1e-13 * norm_fro(xd.as_ref()));
        let unstable = from_rows(&[&[2., 0.], &[0., 0.5]]);
        assert!(dlyap(unstable.as_ref(), Mat::<f64>::identity(2, 2).as_ref()).is_err());
    }
}
