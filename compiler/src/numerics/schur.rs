//! Real Schur and generalized real Schur (QZ) forms with their orthogonal
//! factors, eigenvalues read from the quasi-triangular blocks, and reordering
//! by swapping adjacent 1×1 and 2×2 blocks.
//!
//! faer 0.24 keeps its real Schur routine private and its generalized
//! eigenvalue driver returns no `S, T, Q, Z`; the QZ form here is assembled
//! from faer's public pieces (QR of `B`, Hessenberg–triangular reduction,
//! `hessenberg_to_qz`), and the real Schur form comes from nalgebra.
//!
//! faer defects handled here: its blocked QZ is pathologically slow for
//! orders 75..=91 (see [`gen_schur`]); and for a complex pair in the QZ form, faer's
//! `beta[j+1]` does not belong to `alpha[j+1]` (LAPACK `dgges` gives a
//! different value for the same pair). The eigenvalues are therefore never
//! taken from faer's `alpha/beta`; [`quasi_triangular_eigenvalues`] computes
//! them from each 2×2 block of `(S, T)` (regression test below).

use super::complex::C64;
use super::linalg::{norm_fro, solve_small};
use faer::dyn_stack::{MemBuffer, MemStack, StackReq};
use faer::linalg::evd::ComputeEigenvectors;
use faer::linalg::gevd::{gen_hessenberg, qz_real, GeneralizedSchurParams};
use faer::{Auto, Mat, MatRef, Par};

/// A generalized real Schur form `A = Q S Zᵀ`, `B = Q T Zᵀ` with `S` upper
/// quasi-triangular (1×1 and 2×2 diagonal blocks), `T` upper triangular,
/// `Q`, `Z` orthogonal. For the standard real Schur form `T = I` and `Q = Z`.
#[derive(Clone, Debug)]
pub struct GenSchur {
    pub s: Mat<f64>,
    pub t: Mat<f64>,
    pub q: Mat<f64>,
    pub z: Mat<f64>,
    /// `true` for a standard real Schur form (`T = I`, `Q = Z` kept exactly).
    pub standard: bool,
}

/// An eigenvalue of a pencil: finite, or infinite (`β = 0`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Eig {
    Finite(C64),
    Infinite,
}

/// The generalized real Schur form of the square pair `(A, B)`.
///
/// Method (LAPACK `dgges` without balancing): `B = Q₀R` by Householder QR,
/// `A ← Q₀ᵀA`; Hessenberg–triangular reduction (faer `generalized_hessenberg`);
/// multishift QZ iteration with aggressive early deflation (faer
/// `hessenberg_to_qz`). Cost: about 66 n³ flops with `Q` and `Z`.
/// Reference: Moler & Stewart (1973); Kågström & Kressner (2006).
pub fn gen_schur(a: MatRef<'_, f64>, b: MatRef<'_, f64>) -> GenSchur {
    qz_run(a, b, true).0.expect("vectors requested")
}

/// Generalized eigenvalues of the square pair `(A, B)` without accumulating
/// the Schur vectors `Q, Z` (about half the flops of [`gen_schur`]).
///
/// The full `(S, T)` is still computed and the eigenvalues are read from its
/// blocks ([`quasi_triangular_eigenvalues`]; faer's `β` of a complex pair's
/// second member is wrong). The Hessenberg–triangular step still
/// accumulates `Q, Z`: without them faer's blocked reduction is wrong for
/// orders above about 40 (most eigenvalues come out infinite).
/// `|t_kk| ≤ tol_inf` gives an infinite eigenvalue.
pub fn gen_eigenvalues(a: MatRef<'_, f64>, b: MatRef<'_, f64>, tol_inf: f64) -> Vec<Eig> {
    if a.nrows() == 0 {
        return Vec::new();
    }
    let (f, _) = qz_run(a, b, false);
    let f = f.expect("the Schur form is always computed");
    quasi_triangular_eigenvalues(f.s.as_ref(), Some(f.t.as_ref()), tol_inf)
}

/// [`gen_schur`] and faer's own `(alphar, alphai, beta)` (kept for the
/// regression test of faer's defect; not to be used for eigenvalues).
#[cfg(test)]
fn gen_schur_with_faer_eigenvalues(
    a: MatRef<'_, f64>,
    b: MatRef<'_, f64>,
) -> (GenSchur, Vec<(f64, f64, f64)>) {
    let (f, e) = qz_run(a, b, true);
    (f.expect("vectors requested"), e)
}

/// The QZ steps shared by [`gen_schur`] and [`gen_eigenvalues`].
fn qz_run(
    a: MatRef<'_, f64>,
    b: MatRef<'_, f64>,
    vectors: bool,
) -> (Option<GenSchur>, Vec<(f64, f64, f64)>) {
    let n = a.nrows();
    assert!(a.ncols() == n && b.nrows() == n && b.ncols() == n);
    if n == 0 {
        let empty = GenSchur {
            s: Mat::zeros(0, 0),
            t: Mat::zeros(0, 0),
            q: Mat::zeros(0, 0),
            z: Mat::zeros(0, 0),
            standard: false,
        };
        return (Some(empty), Vec::new());
    }
    let qr = b.qr();
    let mut q = qr.compute_Q();
    let mut t = qr.R().to_owned();
    for j in 0..n {
        for i in j + 1..n {
            t[(i, j)] = 0.0;
        }
    }
    let mut s = q.transpose() * a;
    let mut z = Mat::<f64>::identity(n, n);
    let par = Par::Seq;
    let mut hparams = <gen_hessenberg::GeneralizedHessenbergParams as Auto<f64>>::auto();
    if !vectors {
        hparams.block_size = 1;
    }
    let mut qparams = <GeneralizedSchurParams as Auto<f64>>::auto();
    // faer's blocked multishift QZ (a port of LAPACK DLAQZ0) crawls when the
    // order is just above its blocking threshold: 2.0–3.5 s instead of 5 ms
    // for 75 ≤ n ≤ 91 with the default threshold 75, and 6–9 s for
    // 101 ≤ n ≤ 110 with threshold 100 (random pencils, 2026-12-14). While the
    // active block is below the threshold, only aggressive early deflation
    // runs, with a window capped at (n − 3)/3. With n ≥ 3·threshold + 3 the cap
    // never binds; below that the unblocked double-shift QZ is used.
    let nmin = qparams.blocking_threshold.max(15);
    if n < 3 * nmin + 3 {
        qparams.blocking_threshold = n + 1;
    }
    let req = StackReq::any_of(&[
        gen_hessenberg::generalized_hessenberg_scratch::<f64>(n, hparams),
        qz_real::hessenberg_to_qz_scratch::<f64>(n, par, qparams),
    ]);
    let mut buf = MemBuffer::new(req);
    let stack = MemStack::new(&mut buf);
    gen_hessenberg::generalized_hessenberg(
        s.as_mut(),
        t.as_mut(),
        // faer's blocked Hessenberg–triangular reduction without Q and Z
        // returns a wrong (S, T) for orders above its block size (32); the
        // unblocked reduction is used then (see `hparams` above and the
        // regression test `eigenvalue_path_agrees_with_the_schur_form`).
        vectors.then(|| q.as_mut()),
        vectors.then(|| z.as_mut()),
        par,
        stack,
        hparams,
    );
    let mut ar = Mat::<f64>::zeros(n, 1);
    let mut ai = Mat::<f64>::zeros(n, 1);
    let mut be = Mat::<f64>::zeros(n, 1);
    qz_real::hessenberg_to_qz(
        s.as_mut(),
        t.as_mut(),
        vectors.then(|| q.as_mut()),
        vectors.then(|| z.as_mut()),
        ar.col_mut(0),
        ai.col_mut(0),
        be.col_mut(0),
        ComputeEigenvectors::Yes,
        par,
        qparams,
        stack,
    );
    let faer_eigs = (0..n)
        .map(|i| (ar[(i, 0)], ai[(i, 0)], be[(i, 0)]))
        .collect();
    clean_quasi_triangular(&mut s, &mut t);
    if !vectors {
        return (
            Some(GenSchur {
                s,
                t,
                q: Mat::zeros(0, 0),
                z: Mat::zeros(0, 0),
                standard: false,
            }),
            faer_eigs,
        );
    }
    let f = GenSchur {
        s,
        t,
        q,
        z,
        standard: false,
    };
    (Some(f), faer_eigs)
}

/// Zero the parts of `S` below the quasi-triangular pattern and of `T`
/// below the diagonal (they are rounding residue of the QZ sweeps).
fn clean_quasi_triangular(s: &mut Mat<f64>, t: &mut Mat<f64>) {
    let n = s.nrows();
    for j in 0..n {
        for i in j + 1..n {
            t[(i, j)] = 0.0;
            if i > j + 1 {
                s[(i, j)] = 0.0;
            }
        }
    }
    // A subdiagonal entry belongs to a 2×2 block only if it is not part of a
    // chain (two consecutive nonzero subdiagonals cannot both be blocks).
    let mut j = 0;
    while j + 1 < n {
        if s[(j + 1, j)] != 0.0 {
            if j + 2 < n {
                s[(j + 2, j + 1)] = 0.0;
            }
            j += 2;
        } else {
            j += 1;
        }
    }
}

/// The real Schur form `A = Q S Qᵀ` (`S` upper quasi-triangular, `Q` orthogonal).
///
/// Method: Householder Hessenberg reduction and the Francis double-shift QR
/// iteration (nalgebra `Schur`). Cost: about 25 n³ flops with `Q`.
/// Reference: Golub & Van Loan, *Matrix Computations*, 4th ed., §7.5; LAPACK `dgees`.
pub fn real_schur(a: MatRef<'_, f64>) -> GenSchur {
    let n = a.nrows();
    assert_eq!(a.ncols(), n);
    let na = nalgebra::DMatrix::from_fn(n, n, |i, j| a[(i, j)]);
    // nalgebra's Francis iteration with an iteration cap: without one it can
    // stagnate for a minute on some stiff matrices (an 18-state residual
    // filter of four EMAs took 54 s). Past the cap, the QZ form of (A, I)
    // gives the Schur form.
    let (mut s, mut q) = match nalgebra::linalg::Schur::try_new(na, f64::EPSILON, 40 * n.max(10)) {
        Some(f) => {
            let (q, s) = f.unpack();
            (
                Mat::from_fn(n, n, |i, j| s[(i, j)]),
                Mat::from_fn(n, n, |i, j| q[(i, j)]),
            )
        }
        None => schur_from_qz(a),
    };
    let mut t = Mat::identity(n, n);
    clean_quasi_triangular(&mut s, &mut t);
    standardize_schur_blocks(&mut s, &mut q);
    GenSchur {
        s,
        t,
        z: q.clone(),
        q,
        standard: true,
    }
}

/// The real Schur form from the QZ form of `(A, I)`: `A = Q S Zᵀ` and
/// `I = Q T Zᵀ` give `Zᵀ A Z = T⁻¹ S` with `T` orthogonal and triangular,
/// i.e. `diag(±1)` to rounding: `S` with its rows signed, and `Q = Z`.
fn schur_from_qz(a: MatRef<'_, f64>) -> (Mat<f64>, Mat<f64>) {
    let n = a.nrows();
    let g = gen_schur(a, Mat::<f64>::identity(n, n).as_ref());
    let s = Mat::from_fn(n, n, |i, j| g.s[(i, j)] / g.t[(i, i)]);
    (s, g.z)
}

/// The diagonal blocks of a quasi-triangular `S`: `(start, size)` with size 1 or 2.
pub fn blocks(s: MatRef<'_, f64>) -> Vec<(usize, usize)> {
    let n = s.nrows();
    let mut out = Vec::new();
    let mut j = 0;
    while j < n {
        if j + 1 < n && s[(j + 1, j)] != 0.0 {
            out.push((j, 2));
            j += 2;
        } else {
            out.push((j, 1));
            j += 1;
        }
    }
    out
}

/// Eigenvalues of the quasi-triangular pair `(S, T)` (`T = None` for `I`),
/// read from each diagonal block. A 1×1 block with `|t| ≤ tol_inf` is an
/// infinite eigenvalue. A 2×2 block gives the eigenvalues of `T₂⁻¹S₂`;
/// faer's `beta` is never used (see the module docs).
pub fn quasi_triangular_eigenvalues(
    s: MatRef<'_, f64>,
    t: Option<MatRef<'_, f64>>,
    tol_inf: f64,
) -> Vec<Eig> {
    let mut out = Vec::with_capacity(s.nrows());
    let tt = |i: usize, j: usize| t.map_or(if i == j { 1.0 } else { 0.0 }, |t| t[(i, j)]);
    for (k, size) in blocks(s) {
        if size == 1 {
            let b = tt(k, k);
            if b.abs() <= tol_inf {
                out.push(Eig::Infinite);
            } else {
                out.push(Eig::Finite(C64::real(s[(k, k)] / b)));
            }
        } else {
            let (t11, t12, t22) = (tt(k, k), tt(k, k + 1), tt(k + 1, k + 1));
            if t11.abs() <= tol_inf || t22.abs() <= tol_inf {
                // A 2×2 block with a singular T: solve the quadratic det(S − λT) = 0.
                let (s11, s12, s21, s22) =
                    (s[(k, k)], s[(k, k + 1)], s[(k + 1, k)], s[(k + 1, k + 1)]);
                let qa = t11 * t22;
                let qb = -(s11 * t22 + s22 * t11 - s21 * t12);
                let qc = s11 * s22 - s12 * s21;
                for r in quadratic_roots(qa, qb, qc, tol_inf) {
                    out.push(r);
                }
                continue;
            }
            // M = T₂⁻¹ S₂ with T₂ = [t11 t12; 0 t22].
            let (s11, s12, s21, s22) = (s[(k, k)], s[(k, k + 1)], s[(k + 1, k)], s[(k + 1, k + 1)]);
            let m21 = s21 / t22;
            let m22 = s22 / t22;
            let m11 = (s11 - t12 * m21) / t11;
            let m12 = (s12 - t12 * m22) / t11;
            let (l1, l2) = eig2(m11, m12, m21, m22);
            out.push(Eig::Finite(l1));
            out.push(Eig::Finite(l2));
        }
    }
    out
}

/// Roots of `a λ² + b λ + c`; a vanishing leading coefficient gives infinite roots.
fn quadratic_roots(a: f64, b: f64, c: f64, tol: f64) -> Vec<Eig> {
    if a.abs() <= tol * (b.abs() + c.abs()).max(1.0) * f64::EPSILON.sqrt() || a == 0.0 {
        if b == 0.0 {
            return vec![Eig::Infinite, Eig::Infinite];
        }
        return vec![Eig::Finite(C64::real(-c / b)), Eig::Infinite];
    }
    let (l1, l2) = eig2(0.0, -c / a, 1.0, -b / a);
    vec![Eig::Finite(l1), Eig::Finite(l2)]
}

/// Eigenvalues of the real 2×2 matrix `[a b; c d]` (stable formulas).
pub fn eig2(a: f64, b: f64, c: f64, d: f64) -> (C64, C64) {
    let p = 0.5 * (a - d);
    let bcmax = b.abs().max(c.abs());
    let bcmis = b.abs().min(c.abs()) * b.signum() * c.signum();
    let scale = p.abs().max(bcmax);
    if scale == 0.0 {
        return (C64::real(a), C64::real(d));
    }
    let z = p / scale * p + bcmax / scale * bcmis;
    let mid = 0.5 * (a + d);
    if z >= 0.0 {
        // Real eigenvalues.
        let r = z.sqrt() * scale.sqrt();
        let zz = p + r.copysign(p);
        let l1 = d + zz;
        let l2 = if zz != 0.0 { d - bcmax / zz * bcmis } else { d };
        (C64::real(l1), C64::real(l2))
    } else {
        let im = (-z).sqrt() * scale.sqrt();
        (C64::new(mid, im), C64::new(mid, -im))
    }
}

/// Make every 2×2 block with real eigenvalues upper triangular (a Givens
/// rotation per block), so that blocks and complex pairs coincide.
/// Standard real Schur form only; `Q` accumulates the rotations.
fn standardize_schur_blocks(s: &mut Mat<f64>, q: &mut Mat<f64>) {
    let n = s.nrows();
    let mut k = 0;
    while k + 1 < n {
        if s[(k + 1, k)] == 0.0 {
            k += 1;
            continue;
        }
        let (l1, _) = eig2(s[(k, k)], s[(k, k + 1)], s[(k + 1, k)], s[(k + 1, k + 1)]);
        if l1.im != 0.0 {
            k += 2;
            continue;
        }
        // Eigenvector of the block for l1: (S2 − l1 I) v = 0.
        let (a, b, c, d) = (
            s[(k, k)] - l1.re,
            s[(k, k + 1)],
            s[(k + 1, k)],
            s[(k + 1, k + 1)] - l1.re,
        );
        let (v0, v1) = if a.abs() + b.abs() >= c.abs() + d.abs() {
            (b, -a)
        } else {
            (d, -c)
        };
        let nv = v0.hypot(v1);
        if nv == 0.0 {
            k += 2;
            continue;
        }
        let (cs, sn) = (v0 / nv, v1 / nv);
        // G = [cs −sn; sn cs]; first column is v. S ← Gᵀ S G.
        rotate_cols(s, k, cs, sn);
        rotate_rows(s, k, cs, sn);
        rotate_cols(q, k, cs, sn);
        s[(k + 1, k)] = 0.0;
        k += 2;
    }
}

/// `M[:, k..k+2] ← M[:, k..k+2] G` with `G = [c −s; s c]`.
fn rotate_cols(m: &mut Mat<f64>, k: usize, c: f64, s: f64) {
    for i in 0..m.nrows() {
        let (x, y) = (m[(i, k)], m[(i, k + 1)]);
        m[(i, k)] = c * x + s * y;
        m[(i, k + 1)] = -s * x + c * y;
    }
}

/// `M[k..k+2, :] ← Gᵀ M[k..k+2, :]` with `G = [c −s; s c]`.
fn rotate_rows(m: &mut Mat<f64>, k: usize, c: f64, s: f64) {
    for j in 0..m.ncols() {
        let (x, y) = (m[(k, j)], m[(k + 1, j)]);
        m[(k, j)] = c * x + s * y;
        m[(k + 1, j)] = -s * x + c * y;
    }
}

/// Why a block swap was refused.
#[derive(Clone, Debug, PartialEq)]
pub struct SwapRejected {
    /// Position of the first of the two blocks.
    pub at: usize,
    /// Relative residual of the attempted swap.
    pub residual: f64,
}

/// Swap the adjacent diagonal blocks starting at `k` (sizes `p`, `q` ∈ {1, 2})
/// of the generalized Schur form `(S, T)`, updating `Q` and `Z` so that
/// `A = Q S Zᵀ`, `B = Q T Zᵀ` still hold.
///
/// Method (Kågström 1993, LAPACK `dtgex2` direct swap): solve the small
/// generalized Sylvester system `S₁₁R + LS₂₂ = −S₁₂`, `T₁₁R + LT₂₂ = −T₁₂`;
/// the columns of `[R; I]` and `[−L; I]` span the right and left
/// deflating subspaces of the second block; orthonormal bases from QR give
/// the swapping transformations. The swap is refused when the residual of
/// the reordered form exceeds `20 ε ‖(S, T)‖` (as LAPACK does).
/// For the standard Schur form pass `T = I` and `Q = Z`; the same formulas
/// reduce to Bai & Demmel's (1993) `dtrexc` swap.
pub fn swap_blocks(f: &mut GenSchur, k: usize, p: usize, q: usize) -> Result<(), SwapRejected> {
    let m = p + q;
    let s0 = f.s.submatrix(k, k, m, m).to_owned();
    let t0 = f.t.submatrix(k, k, m, m).to_owned();
    // Unknowns: R (p×q) then L (p×q), column-major.
    let nu = 2 * p * q;
    let idx_r = |i: usize, j: usize| i + p * j;
    let idx_l = |i: usize, j: usize| p * q + i + p * j;
    let mut mat = vec![vec![0.0; nu]; nu];
    let mut rhs = vec![0.0; nu];
    // Equation rows: (S11 R + L S22)_{ij} = −S12_{ij}, then the same for T.
    for (eq0, mm) in [(0usize, &s0), (p * q, &t0)] {
        for i in 0..p {
            for j in 0..q {
                let row = eq0 + i + p * j;
                for l in 0..p {
                    mat[row][idx_r(l, j)] += mm[(i, l)];
                }
                for l in 0..q {
                    mat[row][idx_l(i, l)] += mm[(p + l, p + j)];
                }
                rhs[row] = -mm[(i, p + j)];
            }
        }
    }
    let scale = norm_fro(s0.as_ref()).max(norm_fro(t0.as_ref()));
    let sol = solve_small(mat, rhs).ok_or(SwapRejected {
        at: k,
        residual: f64::INFINITY,
    })?;
    // Right subspace of block 2: [R; I]; left: [−L; I].
    let mut xr = Mat::<f64>::zeros(m, q);
    let mut xl = Mat::<f64>::zeros(m, q);
    for i in 0..p {
        for j in 0..q {
            xr[(i, j)] = sol[idx_r(i, j)];
            xl[(i, j)] = -sol[idx_l(i, j)];
        }
    }
    for j in 0..q {
        xr[(p + j, j)] = 1.0;
        xl[(p + j, j)] = 1.0;
    }
    let zq = xr.qr().compute_Q();
    let qq = if f.standard {
        zq.clone()
    } else {
        xl.qr().compute_Q()
    };
    let mut s1 = qq.transpose() * &s0 * &zq;
    let mut t1 = qq.transpose() * &t0 * &zq;
    // Retriangularize T's diagonal blocks (q first, then p) by QR from the left.
    let mut qq = qq;
    for (start, size) in [(0usize, q), (q, p)] {
        if size == 2 && !f.standard {
            let tb = t1.submatrix(start, start, 2, 2).to_owned();
            let g = tb.qr().compute_Q();
            let rows_s = g.transpose() * s1.submatrix(start, 0, 2, m);
            s1.submatrix_mut(start, 0, 2, m).copy_from(&rows_s);
            let rows_t = g.transpose() * t1.submatrix(start, 0, 2, m);
            t1.submatrix_mut(start, 0, 2, m).copy_from(&rows_t);
            let cols = qq.submatrix(0, start, m, 2) * &g;
            qq.submatrix_mut(0, start, m, 2).copy_from(&cols);
        }
    }
    // Residual: the parts that must vanish.
    let mut res = 0.0f64;
    for j in 0..q {
        for i in q..m {
            res = res.hypot(s1[(i, j)]);
        }
    }
    for j in 0..m {
        for i in j + 1..m {
            res = res.hypot(t1[(i, j)]);
        }
    }
    let thr = 100.0 * f64::EPSILON * scale.max(f64::MIN_POSITIVE) * (m as f64);
    if res > thr {
        return Err(SwapRejected {
            at: k,
            residual: res / scale,
        });
    }
    if f.standard {
        t1 = Mat::identity(m, m);
    }
    for j in 0..m {
        for i in j + 1..m {
            t1[(i, j)] = 0.0;
            let in_block = (j < q && i < q) || (j >= q && i >= q);
            if !in_block {
                s1[(i, j)] = 0.0;
            }
        }
    }
    // Apply to the whole form.
    let n = f.s.nrows();
    let right_s = f.s.submatrix(0, k, k, m) * &zq;
    f.s.submatrix_mut(0, k, k, m).copy_from(&right_s);
    let right_t = f.t.submatrix(0, k, k, m) * &zq;
    f.t.submatrix_mut(0, k, k, m).copy_from(&right_t);
    let rest = n - k - m;
    let left_s = qq.transpose() * f.s.submatrix(k, k + m, m, rest);
    f.s.submatrix_mut(k, k + m, m, rest).copy_from(&left_s);
    let left_t = qq.transpose() * f.t.submatrix(k, k + m, m, rest);
    f.t.submatrix_mut(k, k + m, m, rest).copy_from(&left_t);
    f.s.submatrix_mut(k, k, m, m).copy_from(&s1);
    f.t.submatrix_mut(k, k, m, m).copy_from(&t1);
    let zc = f.z.submatrix(0, k, n, m) * &zq;
    f.z.submatrix_mut(0, k, n, m).copy_from(&zc);
    if f.standard {
        f.q = f.z.clone();
    } else {
        let qc = f.q.submatrix(0, k, n, m) * &qq;
        f.q.submatrix_mut(0, k, n, m).copy_from(&qc);
    }
    Ok(())
}

/// Reorder the (generalized) Schur form so that the blocks whose eigenvalues
/// satisfy `select` come first, keeping the relative order within each group
/// (LAPACK `dtrsen`/`dtgsen` without condition estimates).
/// Returns the number of selected eigenvalues (the dimension of the leading
/// invariant or deflating subspace). Cost: O(n²) swaps of O(n) each.
pub fn reorder(
    f: &mut GenSchur,
    tol_inf: f64,
    mut select: impl FnMut(Eig) -> bool,
) -> Result<usize, SwapRejected> {
    let eigs = quasi_triangular_eigenvalues(f.s.as_ref(), Some(f.t.as_ref()), tol_inf);
    // Selection per block, in block order.
    let mut sel: Vec<(usize, bool)> = Vec::new();
    let mut e = 0;
    for (_, size) in blocks(f.s.as_ref()) {
        sel.push((size, select(eigs[e])));
        e += size;
    }
    let mut placed = 0; // number of leading blocks already in place
    let mut dim = 0;
    for b in 0..sel.len() {
        if !sel[b].1 {
            continue;
        }
        // Move block b up to position `placed` by adjacent swaps.
        let mut cur = b;
        while cur > placed {
            let start: usize = sel[..cur - 1].iter().map(|x| x.0).sum();
            swap_blocks(f, start, sel[cur - 1].0, sel[cur].0)?;
            sel.swap(cur - 1, cur);
            cur -= 1;
        }
        dim += sel[placed].0;
        placed += 1;
    }
    Ok(dim)
}

/// Whether `a` is exactly quasi-upper-triangular: zero below the first
/// subdiagonal, and no two consecutive nonzero subdiagonal entries (each
/// nonzero one starts a 2×2 block).
pub fn is_quasi_triangular(a: MatRef<'_, f64>) -> bool {
    let n = a.nrows();
    if a.ncols() != n {
        return false;
    }
    for j in 0..n {
        for i in j + 2..n {
            if a[(i, j)] != 0.0 {
                return false;
            }
        }
    }
    (1..n.saturating_sub(1)).all(|i| a[(i, i - 1)] == 0.0 || a[(i + 1, i)] == 0.0)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::numerics::linalg::from_rows;

    fn residual(a: &Mat<f64>, b: &Mat<f64>, f: &GenSchur) -> f64 {
        let ra = a - &f.q * &f.s * f.z.transpose();
        let rb = b - &f.q * &f.t * f.z.transpose();
        norm_fro(ra.as_ref()).max(norm_fro(rb.as_ref()))
    }

    fn sorted(mut v: Vec<C64>) -> Vec<C64> {
        v.sort_by(|a, b| a.re.total_cmp(&b.re).then(a.im.total_cmp(&b.im)));
        v
    }

    fn finite(e: &[Eig]) -> Vec<C64> {
        e.iter()
            .filter_map(|x| match x {
                Eig::Finite(z) => Some(*z),
                Eig::Infinite => None,
            })
            .collect()
    }

    /// The pencil diag(J(−1 ± 2i), 3, ∞) hidden under fixed orthogonal transforms.
    fn planted() -> (Mat<f64>, Mat<f64>) {
        let s = from_rows(&[
            &[-1., 2., 0.5, 1.],
            &[-2., -1., 0.3, 0.],
            &[0., 0., 3., 2.],
            &[0., 0., 0., 1.],
        ]);
        let t = from_rows(&[
            &[1., 0., 0.2, 0.1],
            &[0., 1., 0., 0.4],
            &[0., 0., 1., 0.3],
            &[0., 0., 0., 0.],
        ]);
        let u = from_rows(&[
            &[1., 2., 0., -1.],
            &[0., 1., 3., 1.],
            &[2., 0., 1., 1.],
            &[1., 1., 1., 0.],
        ])
        .qr()
        .compute_Q();
        let v = from_rows(&[
            &[2., 1., 0., 1.],
            &[1., -1., 1., 0.],
            &[0., 1., 2., 1.],
            &[1., 0., 1., 3.],
        ])
        .qr()
        .compute_Q();
        (&u * &s * v.transpose(), &u * &t * v.transpose())
    }

    #[test]
    fn qz_form_reconstructs_and_eigenvalues_are_exact() {
        let (a, b) = planted();
        let f = gen_schur(a.as_ref(), b.as_ref());
        assert!(residual(&a, &b, &f) < 1e-13);
        let e = quasi_triangular_eigenvalues(f.s.as_ref(), Some(f.t.as_ref()), 1e-12);
        assert_eq!(e.iter().filter(|x| **x == Eig::Infinite).count(), 1);
        let fin = sorted(finite(&e));
        let want = [C64::new(-1., -2.), C64::new(-1., 2.), C64::real(3.)];
        for (g, w) in fin.iter().zip(want.iter()) {
            assert!((*g - *w).abs() < 1e-12, "{g:?} vs {w:?}");
        }
    }

    /// Regression test for faer's QZ `beta` defect: faer's own `alpha/beta`
    /// for the second member of a complex pair is not the conjugate of the
    /// first; the eigenvalues read from the 2×2 blocks are.
    #[test]
    fn faer_complex_pair_beta_defect_is_avoided() {
        let a = from_rows(&[&[1., 2., 3.], &[-4., 1., 0.5], &[0.3, 2., -1.]]);
        let b = from_rows(&[&[2., 0.5, 0.], &[0.1, 1., 0.3], &[0., 0.2, 3.]]);
        let f = gen_schur(a.as_ref(), b.as_ref());
        let e = finite(&quasi_triangular_eigenvalues(
            f.s.as_ref(),
            Some(f.t.as_ref()),
            0.0,
        ));
        // Each computed λ makes A − λB singular to rounding.
        for l in &e {
            let mut m = vec![vec![C64::ZERO; 3]; 3];
            for i in 0..3 {
                for j in 0..3 {
                    m[i][j] = C64::real(a[(i, j)]) - *l * b[(i, j)];
                }
            }
            let det = m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
                - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
                + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0]);
            assert!(
                det.abs() < 1e-12 * (1.0 + l.abs().powi(3)),
                "det(A − λB) = {det:?} at {l:?}"
            );
        }
        // faer's own (alpha, beta) for the same form: the second member of
        // a complex pair is not the conjugate of the first.
        let (_, faer_eigs) = gen_schur_with_faer_eigenvalues(a.as_ref(), b.as_ref());
        let mut worst = 0.0f64;
        for (k, size) in blocks(f.s.as_ref()) {
            if size == 2 {
                let (ar0, ai0, b0) = faer_eigs[k];
                let (ar1, ai1, b1) = faer_eigs[k + 1];
                let l0 = C64::new(ar0 / b0, ai0 / b0);
                let l1 = C64::new(ar1 / b1, ai1 / b1);
                worst = worst.max((l1 - C64::new(l0.re, -l0.im)).abs() / l0.abs());
            }
        }
        // The eigenvalue-only path agrees with the block-wise eigenvalues.
        let fast = finite(&gen_eigenvalues(a.as_ref(), b.as_ref(), 0.0));
        let (fs, es) = (sorted(fast), sorted(e.clone()));
        for (x, y) in fs.iter().zip(es.iter()) {
            assert!((*x - *y).abs() < 1e-12 * y.abs().max(1.0), "{x:?} vs {y:?}");
        }
        // If this fails after a faer upgrade, the defect is fixed upstream and
        // the block-wise eigenvalue extraction is merely a safe habit.
        assert!(
            worst > 1e-6,
            "faer's complex-pair beta now consistent ({worst:e})"
        );
    }

    /// Regression test for faer's `generalized_hessenberg` without `Q, Z`
    /// (wrong for orders above about 40): the eigenvalue-only path must give
    /// the eigenvalues of the full Schur form.
    #[test]
    fn eigenvalue_path_agrees_with_the_schur_form() {
        for n in [20usize, 45, 60, 100] {
            let a = Mat::from_fn(n, n, |i, j| ((i * 31 + j * 17) as f64 * 0.37).sin());
            let b = Mat::from_fn(n, n, |i, j| {
                ((i * 13 + j * 7) as f64 * 0.91).cos() + if i == j { 2.0 } else { 0.0 }
            });
            let fast = sorted(finite(&gen_eigenvalues(a.as_ref(), b.as_ref(), 0.0)));
            let f = gen_schur(a.as_ref(), b.as_ref());
            assert!(residual(&a, &b, &f) < 1e-12 * (n as f64));
            let full = sorted(finite(&quasi_triangular_eigenvalues(
                f.s.as_ref(),
                Some(f.t.as_ref()),
                0.0,
            )));
            assert_eq!(fast.len(), n, "n = {n}");
            assert_eq!(full.len(), n, "n = {n}");
            for (x, y) in fast.iter().zip(full.iter()) {
                assert!(
                    (*x - *y).abs() < 1e-8 * y.abs().max(1.0),
                    "n = {n}: {x:?} vs {y:?}"
                );
            }
        }
    }

    /// The fallback used when nalgebra's iteration hits its cap.
    #[test]
    fn schur_from_qz_is_a_real_schur_form() {
        let a = from_rows(&[
            &[4., 1., -2., 2.],
            &[-3., 2., 0., 1.],
            &[-2., 0., 3., -2.],
            &[2., 1., -2., -1.],
        ]);
        let (s, z) = schur_from_qz(a.as_ref());
        let r = &a - &z * &s * z.transpose();
        assert!(norm_fro(r.as_ref()) < 1e-12);
        for j in 0..4 {
            for i in j + 2..4 {
                assert_eq!(s[(i, j)], 0.0);
            }
        }
        let zz = z.transpose() * &z - Mat::<f64>::identity(4, 4);
        assert!(norm_fro(zz.as_ref()) < 1e-13);
    }

    #[test]
    fn real_schur_reconstructs_and_standardizes() {
        let a = from_rows(&[
            &[4., 1., -2., 2.],
            &[1., 2., 0., 1.],
            &[-2., 0., 3., -2.],
            &[2., 1., -2., -1.],
        ]);
        let mut a2 = a.clone();
        a2[(0, 1)] = 5.0;
        a2[(1, 0)] = -3.0;
        for m in [a, a2] {
            let f = real_schur(m.as_ref());
            assert!(residual(&m, &Mat::identity(4, 4), &f) < 1e-12);
            let qtq = f.q.transpose() * &f.q - Mat::<f64>::identity(4, 4);
            assert!(norm_fro(qtq.as_ref()) < 1e-13);
            for (k, size) in blocks(f.s.as_ref()) {
                if size == 2 {
                    let (l, _) = eig2(
                        f.s[(k, k)],
                        f.s[(k, k + 1)],
                        f.s[(k + 1, k)],
                        f.s[(k + 1, k + 1)],
                    );
                    assert!(l.im != 0.0, "2×2 blocks hold complex pairs only");
                }
            }
        }
    }

    #[test]
    fn reordering_moves_selected_eigenvalues_first() {
        let (a, b) = planted();
        let mut f = gen_schur(a.as_ref(), b.as_ref());
        // Put the infinite eigenvalue first, then the real one, keeping reconstruction.
        let dim = reorder(&mut f, 1e-12, |e| e == Eig::Infinite).unwrap();
        assert_eq!(dim, 1);
        assert!(f.t[(0, 0)].abs() < 1e-12);
        assert!(residual(&a, &b, &f) < 1e-12);
        let dim = reorder(&mut f, 1e-12, |e| matches!(e, Eig::Finite(z) if z.re > 0.0)).unwrap();
        assert_eq!(dim, 1);
        assert!((f.s[(0, 0)] / f.t[(0, 0)] - 3.0).abs() < 1e-11);
        assert!(residual(&a, &b, &f) < 1e-12);
        // Move the complex pair (a 2×2 block) to the top.
        let dim = reorder(
            &mut f,
            1e-12,
            |e| matches!(e, Eig::Finite(z) if z.im != 0.0),
        )
        .unwrap();
        assert_eq!(dim, 2);
        assert!(residual(&a, &b, &f) < 1e-12);
        let e = quasi_triangular_eigenvalues(
            f.s.submatrix(0, 0, 2, 2),
            Some(f.t.submatrix(0, 0, 2, 2)),
            1e-12,
        );
        let fin = sorted(finite(&e));
        assert!((fin[0] - C64::new(-1., -2.)).abs() < 1e-11);
        // Standard Schur: select eigenvalues with negative real part.
        let m = from_rows(&[&[1., 3., 0.2], &[-2., -4., 1.], &[0.5, 0., -0.5]]);
        let mut g = real_schur(m.as_ref());
        let k = reorder(&mut g, 0.0, |e| matches!(e, Eig::Finite(z) if z.re < 0.0)).unwrap();
        let e = quasi_triangular_eigenvalues(g.s.as_ref(), None, 0.0);
        for (i, x) in e.iter().enumerate() {
            let Eig::Finite(z) = x else { panic!() };
            assert_eq!(i < k, z.re < 0.0);
        }
        assert!(residual(&m, &Mat::identity(3, 3), &g) < 1e-12);
    }
}
