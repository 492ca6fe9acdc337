//! Kronecker structure of matrix pencils `A − λE` (any shape) by orthogonal
//! staircase reductions, and the structural invariants of descriptor systems
//! read from their system pencils `[A − λE, B; C, D]`: normal rank, finite and
//! infinite zeros, right and left Kronecker (minimal) indices.
//!
//! Method (Van Dooren 1979; Varga, MatrixPencils.jl `klf`; SLICOT MB04UD/MB04VD, AG08BD):
//! 1. Right reduction. On the remaining pencil `A_i − λE_i`, compress the
//!    columns of `E_i` (`E_i V = [0 E']`, `s_i` null columns), then compress
//!    the rows of the first `s_i` columns of `A_i V` (`Uᵀ A₁ = [A₁₁; 0]`,
//!    rank `r_i`). The leading `r_i × s_i` block is split off and the step
//!    repeats on the trailing pencil until `s_i = 0`. Then there are
//!    `s_i − r_i` right blocks `L_{i−1}` and `r_i − s_{i+1}` infinite
//!    elementary divisors of degree `i`; what remains has `E` of full
//!    column rank.
//! 2. Left reduction: step 1 on the anti-transpose `J Rᵀ J` of the remaining
//!    pencil `R` gives the left blocks `L_{i−1}ᵀ` and leaves a regular pencil
//!    with nonsingular `E`, placed between the two staircases.
//! 3. Finite eigenvalues: the generalized real Schur form of that regular part.
//!
//! The resulting Kronecker-like form is
//! `Qᵀ(A − λE)Z = [A_r − λE_r, *, *; 0, A_f − λE_f, *; 0, 0, A_l − λE_l]`
//! with `Q`, `Z` orthogonal (returned on request).
//!
//! Rank decisions: a block built from `E` has rank = number of singular values
//! (or pivots of column-pivoted QR) above `Tolerances::threshold_e(‖E‖_F, N)`,
//! one built from `A` above `Tolerances::threshold(‖A‖_F, N)` with
//! `N = rows · cols`: the default relative tolerance is `rows · cols · ε`,
//! SLICOT's `TOLDEF = (L+P)(N+M)ε` for AG08BD. (`(rows + cols) ε` is too
//! tight: on the planted pencils of the property tests the rounding residue
//! of a staircase step reaches about `4 (rows + cols) ε ‖A‖_F`; the residue
//! grows along a minimal-index chain by about `|λ|` per step when the pencil
//! also has finite eigenvalues λ of modulus above 1, an inherent sensitivity
//! of `L_ε ⊕ J` pencils, not a defect of the method.)
//! Cost: O(N³) per staircase step, O(N³) for the usual few steps, O(N⁴) in
//! the worst case (one step per index), plus the QZ of the regular part.

use super::complex::C64;
use super::descriptor::DescriptorSystem;
use super::linalg::{col_compress, norm_fro, row_compress, singular_values};
use super::schur::{gen_eigenvalues, Eig};
use super::tolerances::{RankMethod, Tolerances};
use faer::{Mat, MatRef};
use serde::Serialize;

/// The Kronecker structure of a pencil `A − λE` (`rows × cols`).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct KroneckerStructure {
    pub rows: usize,
    pub cols: usize,
    /// Normal rank: the rank of `A − λE` at almost every λ.
    pub normal_rank: usize,
    /// Right (column) minimal indices ε, ascending (one per `L_ε` block).
    pub right_indices: Vec<usize>,
    /// Left (row) minimal indices η, ascending (one per `L_ηᵀ` block).
    pub left_indices: Vec<usize>,
    /// Degrees of the infinite elementary divisors, ascending (sizes of the
    /// nilpotent blocks `N_k`; degree 1 = a non-dynamic mode).
    pub infinite_divisors: Vec<usize>,
    /// Finite eigenvalues of the regular part.
    pub finite_eigenvalues: Vec<C64>,
}

impl KroneckerStructure {
    /// Whether the pencil is regular (square with no minimal indices).
    pub fn is_regular(&self) -> bool {
        self.rows == self.cols && self.right_indices.is_empty() && self.left_indices.is_empty()
    }
}

/// The Kronecker-like form with its transformations: `Qᵀ A Z = Ã`, `Qᵀ E Z = Ẽ`.
#[derive(Clone, Debug)]
pub struct KroneckerForm {
    pub structure: KroneckerStructure,
    pub a: Mat<f64>,
    pub e: Mat<f64>,
    pub q: Mat<f64>,
    pub z: Mat<f64>,
    /// Row and column offsets of the regular part `A_f − λE_f` in the form, and its size.
    pub regular: (usize, usize, usize),
}

/// Working pencil with optional accumulation of the transformations.
struct Work {
    a: Mat<f64>,
    e: Mat<f64>,
    q: Option<Mat<f64>>,
    z: Option<Mat<f64>>,
    /// Update the rows above the active block too (needed for the full form).
    full: bool,
}

impl Work {
    /// Rows `r0..r0+k` ← `Uᵀ ·` (columns `c0..`), `Q[:, r0..r0+k] ← Q U`.
    fn rows(&mut self, u: &Mat<f64>, r0: usize, c0: usize) {
        let k = u.nrows();
        let nc = self.a.ncols() - c0;
        let na = u.transpose() * self.a.submatrix(r0, c0, k, nc);
        self.a.submatrix_mut(r0, c0, k, nc).copy_from(&na);
        let ne = u.transpose() * self.e.submatrix(r0, c0, k, nc);
        self.e.submatrix_mut(r0, c0, k, nc).copy_from(&ne);
        if let Some(q) = &mut self.q {
            let m = q.nrows();
            let nq = q.submatrix(0, r0, m, k) * u;
            q.submatrix_mut(0, r0, m, k).copy_from(&nq);
        }
    }
    /// Columns `c0..c0+k` ← `· V` (rows `r_from..`), `Z[:, c0..c0+k] ← Z V`.
    fn cols(&mut self, v: &Mat<f64>, r0: usize, c0: usize) {
        let k = v.nrows();
        let rf = if self.full { 0 } else { r0 };
        let nr = self.a.nrows() - rf;
        let na = self.a.submatrix(rf, c0, nr, k) * v;
        self.a.submatrix_mut(rf, c0, nr, k).copy_from(&na);
        let ne = self.e.submatrix(rf, c0, nr, k) * v;
        self.e.submatrix_mut(rf, c0, nr, k).copy_from(&ne);
        if let Some(z) = &mut self.z {
            let m = z.nrows();
            let nz = z.submatrix(0, c0, m, k) * v;
            z.submatrix_mut(0, c0, m, k).copy_from(&nz);
        }
    }
}

/// Reverse the column order of `V` and keep the nullspace columns first.
fn nullspace_first(v: &Mat<f64>, rank: usize) -> Mat<f64> {
    let n = v.ncols();
    let s = n - rank;
    // V = [range (rank) | null (s)] → [null | range]
    Mat::from_fn(v.nrows(), n, |i, j| {
        if j < s {
            v[(i, rank + j)]
        } else {
            v[(i, j - s)]
        }
    })
}

/// Step 1 of the module docs on the block of `w` starting at `(r0, c0)`.
/// Returns the pairs `(s_i, r_i)` and the offsets of the remaining pencil.
fn right_staircase(
    w: &mut Work,
    mut r0: usize,
    mut c0: usize,
    tol_a: f64,
    tol_e: f64,
    method: RankMethod,
) -> (Vec<(usize, usize)>, usize, usize, bool) {
    let (m, n) = (w.a.nrows(), w.a.ncols());
    let mut steps = Vec::new();
    let mut full_rank_confirmed = false;
    while c0 < n {
        let (mr, nr) = (m - r0, n - c0);
        // Full column rank ends the staircase; singular values alone decide
        // that (half the cost of an SVD with vectors). Skipped when a column
        // is exactly zero (the input columns of a system pencil).
        let zero_col = (c0..n).any(|j| (r0..m).all(|i| w.e[(i, j)] == 0.0));
        if method == RankMethod::Svd && mr >= nr && !zero_col {
            let sv = singular_values(w.e.submatrix(r0, c0, mr, nr));
            if sv.iter().filter(|&&x| x > tol_e).count() == nr {
                full_rank_confirmed = true;
                break;
            }
        }
        let (v, rank_e) = col_compress(w.e.submatrix(r0, c0, mr, nr), tol_e, method);
        let s = nr - rank_e;
        if s == 0 {
            break;
        }
        let v = nullspace_first(&v, rank_e);
        w.cols(&v, r0, c0);
        for j in c0..c0 + s {
            for i in r0..m {
                w.e[(i, j)] = 0.0;
            }
        }
        let (u, r) = row_compress(w.a.submatrix(r0, c0, mr, s), tol_a, method);
        w.rows(&u, r0, c0);
        for j in c0..c0 + s {
            for i in r0 + r..m {
                w.a[(i, j)] = 0.0;
            }
        }
        steps.push((s, r));
        r0 += r;
        c0 += s;
        if r == 0 {
            // The next step would find s = 0 (Van Dooren: s_{i+1} ≤ r_i).
            break;
        }
    }
    (steps, r0, c0, full_rank_confirmed)
}

/// Minimal indices and infinite divisor degrees from the staircase pairs.
fn counts(steps: &[(usize, usize)]) -> (Vec<usize>, Vec<usize>) {
    let mut minimal = Vec::new();
    let mut infinite = Vec::new();
    for (i, &(s, r)) in steps.iter().enumerate() {
        let next_s = steps.get(i + 1).map_or(0, |x| x.0);
        minimal.extend(std::iter::repeat_n(i, s - r));
        infinite.extend(std::iter::repeat_n(i + 1, r.saturating_sub(next_s)));
    }
    (minimal, infinite)
}

/// The Kronecker structure of `A − λE`, without transformations.
pub fn kronecker_structure(
    a: MatRef<'_, f64>,
    e: MatRef<'_, f64>,
    tol: &Tolerances,
) -> KroneckerStructure {
    reduce(a, e, tol, false, true).structure
}

/// The degrees of the infinite elementary divisors of `A − λE`, by the
/// staircase alone (the rank decisions of [`kronecker_structure`], without
/// the QZ of the regular part).
pub fn infinite_divisors(a: MatRef<'_, f64>, e: MatRef<'_, f64>, tol: &Tolerances) -> Vec<usize> {
    reduce(a, e, tol, false, false).structure.infinite_divisors
}

/// The Kronecker-like form of `A − λE` with `Q`, `Z` (see the module docs).
pub fn kronecker_form(a: MatRef<'_, f64>, e: MatRef<'_, f64>, tol: &Tolerances) -> KroneckerForm {
    reduce(a, e, tol, true, true)
}

/// The staircase reduction; `full`: accumulate `Q`, `Z`; `eigen`: the
/// regular part's finite eigenvalues by the QZ (else left empty).
fn reduce(
    a: MatRef<'_, f64>,
    e: MatRef<'_, f64>,
    tol: &Tolerances,
    full: bool,
    eigen: bool,
) -> KroneckerForm {
    let (m, n) = (a.nrows(), a.ncols());
    assert!(
        e.nrows() == m && e.ncols() == n,
        "A and E must have the same shape"
    );
    let dim = (m * n).max(m + n);
    let tol_a = tol.threshold(norm_fro(a), dim);
    let tol_e = tol.threshold_e(norm_fro(e), dim);
    let mut w = Work {
        a: a.to_owned(),
        e: e.to_owned(),
        q: full.then(|| Mat::identity(m, m)),
        z: full.then(|| Mat::identity(n, n)),
        full,
    };
    let (steps, r0, c0, confirmed) = right_staircase(&mut w, 0, 0, tol_a, tol_e, tol.rank);
    let (right, mut infinite) = counts(&steps);
    // Left reduction on the anti-transpose of the remaining block.
    let (mr, nr) = (m - r0, n - c0);
    let anti = |x: &Mat<f64>| Mat::from_fn(nr, mr, |i, j| x[(r0 + mr - 1 - j, c0 + nr - 1 - i)]);
    let mut wt = Work {
        a: anti(&w.a),
        e: anti(&w.e),
        q: full.then(|| Mat::identity(nr, nr)),
        z: full.then(|| Mat::identity(mr, mr)),
        full,
    };
    // A square remaining block whose E was just confirmed nonsingular has no
    // left structure: skip the second staircase.
    let (steps_t, rt0, ct0) = if confirmed && mr == nr {
        (Vec::new(), 0, 0)
    } else {
        let (st, a0, b0, _) = right_staircase(&mut wt, 0, 0, tol_a, tol_e, tol.rank);
        (st, a0, b0)
    };
    let (left, inf_t) = counts(&steps_t);
    infinite.extend(inf_t);
    infinite.sort_unstable();
    // Write the reduced block back: R_new = J F̃ᵀ J, Q_r = J Z̃ J, Z_r = J Q̃ J.
    for i in 0..mr {
        for j in 0..nr {
            w.a[(r0 + i, c0 + j)] = wt.a[(nr - 1 - j, mr - 1 - i)];
            w.e[(r0 + i, c0 + j)] = wt.e[(nr - 1 - j, mr - 1 - i)];
        }
    }
    if full {
        let zt = wt.z.as_ref().expect("full");
        let qt = wt.q.as_ref().expect("full");
        let qr = Mat::from_fn(mr, mr, |i, j| zt[(mr - 1 - i, mr - 1 - j)]);
        let zr = Mat::from_fn(nr, nr, |i, j| qt[(nr - 1 - i, nr - 1 - j)]);
        if let Some(q) = &mut w.q {
            let nq = q.submatrix(0, r0, m, mr) * &qr;
            q.submatrix_mut(0, r0, m, mr).copy_from(&nq);
        }
        // Rows above r0 see the column transformation.
        let na = w.a.submatrix(0, c0, r0, nr) * &zr;
        w.a.submatrix_mut(0, c0, r0, nr).copy_from(&na);
        let ne = w.e.submatrix(0, c0, r0, nr) * &zr;
        w.e.submatrix_mut(0, c0, r0, nr).copy_from(&ne);
        if let Some(z) = &mut w.z {
            let nz = z.submatrix(0, c0, n, nr) * &zr;
            z.submatrix_mut(0, c0, n, nr).copy_from(&nz);
        }
    }
    // The regular part: top-left k × k of the remaining block.
    let k = (nr - rt0).min(mr - ct0);
    let af = w.a.submatrix(r0, c0, k, k).to_owned();
    let ef = w.e.submatrix(r0, c0, k, k).to_owned();
    let finite: Vec<C64> = if eigen {
        gen_eigenvalues(af.as_ref(), ef.as_ref(), 0.0)
    } else {
        Vec::new()
    }
    .into_iter()
    .filter_map(|x| match x {
        Eig::Finite(z) => Some(z),
        Eig::Infinite => None,
    })
    .collect();
    let structure = KroneckerStructure {
        rows: m,
        cols: n,
        normal_rank: n - right.len(),
        right_indices: right,
        left_indices: left,
        infinite_divisors: infinite,
        finite_eigenvalues: finite,
    };
    KroneckerForm {
        structure,
        a: w.a,
        e: w.e,
        q: w.q.unwrap_or_else(|| Mat::zeros(0, 0)),
        z: w.z.unwrap_or_else(|| Mat::zeros(0, 0)),
        regular: (r0, c0, k),
    }
}

/// The system pencil `[A B; C D] − λ[E 0; 0 0]` of a descriptor system.
pub fn system_pencil(sys: &DescriptorSystem) -> (Mat<f64>, Mat<f64>) {
    let (n, m, p) = (sys.order(), sys.ninputs(), sys.noutputs());
    let mut a = Mat::zeros(n + p, n + m);
    let mut e = Mat::zeros(n + p, n + m);
    a.submatrix_mut(0, 0, n, n).copy_from(&sys.a);
    a.submatrix_mut(0, n, n, m).copy_from(&sys.b);
    a.submatrix_mut(n, 0, p, n).copy_from(&sys.c);
    a.submatrix_mut(n, n, p, m).copy_from(&sys.d);
    e.submatrix_mut(0, 0, n, n).copy_from(&sys.e_matrix());
    (a, e)
}

/// Zeros and Kronecker structure of a descriptor system (what SLICOT AG08BD
/// and MATLAB `tzero` report), read from its system pencil.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SystemZeros {
    /// Normal rank of the transfer-function matrix `G(λ)` (normal rank of the
    /// system pencil minus the order, for a regular `A − λE`).
    pub normal_rank: usize,
    /// Finite (transmission and invariant) zeros.
    pub finite: Vec<C64>,
    /// `infinite[i]` = number of infinite zeros of degree `i + 1`
    /// (an infinite elementary divisor of degree `d ≥ 2` is one infinite zero of degree `d − 1`).
    pub infinite: Vec<usize>,
    /// Right Kronecker indices of the system pencil (right minimal indices of `G` for a minimal system).
    pub right_indices: Vec<usize>,
    /// Left Kronecker indices (left minimal indices: the degrees of a minimal polynomial left nullspace basis).
    pub left_indices: Vec<usize>,
    /// The full structure of the system pencil.
    pub pencil: KroneckerStructure,
}

/// Zeros of a descriptor system.
pub fn system_zeros(sys: &DescriptorSystem, tol: &Tolerances) -> SystemZeros {
    let (a, e) = system_pencil(sys);
    let ks = kronecker_structure(a.as_ref(), e.as_ref(), tol);
    let max_deg = ks.infinite_divisors.iter().copied().max().unwrap_or(0);
    let mut infinite = vec![0; max_deg.saturating_sub(1)];
    for &d in &ks.infinite_divisors {
        if d >= 2 {
            infinite[d - 2] += 1;
        }
    }
    SystemZeros {
        normal_rank: ks.normal_rank.saturating_sub(sys.order()),
        finite: ks.finite_eigenvalues.clone(),
        infinite,
        right_indices: ks.right_indices.clone(),
        left_indices: ks.left_indices.clone(),
        pencil: ks,
    }
}

/// Poles of a descriptor system: the finite eigenvalues of `A − λE` and the
/// degrees of its infinite elementary divisors (`d ≥ 2`: `d − 1` infinite
/// poles, impulsive modes; `d = 1`: a non-dynamic mode, no pole).
pub fn system_poles(sys: &DescriptorSystem, tol: &Tolerances) -> KroneckerStructure {
    let e = sys.e_matrix();
    kronecker_structure(sys.a.as_ref(), e.as_ref(), tol)
}

/// The number of poles of a descriptor system at `λ = 0` (continuous) or
/// `λ = 1` (discrete) — integrators and chains of them — counted by the
/// staircase (rank decisions at the tolerance), not by the QZ, which
/// scatters a `k`-fold defective pole into a cluster of radius `ε^{1/k}`.
/// Method: the poles of `A − λE` at `λ₀` are the infinite eigenvalues of
/// the reversed pencil `E − μ(A − λ₀E)`, whose staircase counts them.
pub fn integrator_count(sys: &DescriptorSystem, tol: &Tolerances) -> usize {
    let e = sys.e_matrix();
    let shifted = match sys.ts {
        Some(_) => &sys.a - &e,
        None => sys.a.clone(),
    };
    infinite_divisors(e.as_ref(), shifted.as_ref(), tol)
        .iter()
        .sum()
}

/// The poles of a standard or descriptor system: read from the diagonal
/// blocks when `E = I` and `A` is already quasi-upper-triangular (exactly,
/// without rounding: a Jordan block's eigenvalue is its diagonal, where an
/// eigenvalue algorithm scatters a `k`-fold one by `ε^{1/k}`), else computed
/// by [`system_poles`].
pub fn poles_of(
    sys: &super::descriptor::DescriptorSystem,
    tol: &super::tolerances::Tolerances,
) -> Vec<C64> {
    use super::schur::{is_quasi_triangular, quasi_triangular_eigenvalues};
    if sys.e.is_none() && is_quasi_triangular(sys.a.as_ref()) {
        return quasi_triangular_eigenvalues(sys.a.as_ref(), None, 0.0)
            .into_iter()
            .filter_map(|e| match e {
                Eig::Finite(z) => Some(z),
                Eig::Infinite => None,
            })
            .collect();
    }
    system_poles(sys, tol).finite_eigenvalues
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::numerics::linalg::from_rows;

    #[test]
    fn small_cases() {
        let t = Tolerances::default();
        let a = from_rows(&[&[1., 0.], &[0., 2.]]);
        let e = from_rows(&[&[1., 0.], &[0., 1.]]);
        let s = kronecker_structure(a.as_ref(), e.as_ref(), &t);
        assert_eq!(s.finite_eigenvalues.len(), 2, "{s:?}");
        // L_0 column plus a regular 1×1.
        let a = from_rows(&[&[3., 0.]]);
        let e = from_rows(&[&[1., 0.]]);
        let s = kronecker_structure(a.as_ref(), e.as_ref(), &t);
        assert_eq!(s.right_indices, vec![0], "{s:?}");
        assert_eq!(s.finite_eigenvalues.len(), 1, "{s:?}");
    }
}
