//! Minimal proper left nullspace bases: `glnull`.
//!
//! For `G = [G₁ G₂]` (`p` outputs; `G₁` the first `m − m₂` inputs, `G₂` the
//! last `m₂`), find a proper rational `N(λ)` of full row rank with
//! `N G₁ = 0` and least McMillan degree, and return the compound realization
//! `[N  N·G₂]` in which both share one state matrix (what the FDI synthesis
//! needs: `G₁ = [G_u G_d; I 0]`, `G₂ = [G_f; 0]` gives `[Q  R_f]`).
//!
//! Method (Varga, DescriptorSystems.jl `glnull`; book §10.3.2):
//! 1. Kronecker-like form of the system pencil of `G₁`,
//!    `P(λ) = [A − λE, B₁; C, D₁]` ([`super::pencil::kronecker_form`]):
//!    `QᵀP(λ)Z = [* *; 0 L(λ)]` with `L` the left (`L_ηᵀ`) part.
//! 2. `L` has full column rank for every λ; a row compression of its `E`
//!    part gives `Uᵀ L(λ) = [Â − λÊ; Ĉ]`, `Ê` square and nonsingular, `(Â, Ĉ)`
//!    observable.
//! 3. `w(λ) = [Ĉ(λÊ − Â)⁻¹, I]` annihilates `[Â − λÊ; Ĉ]`, so
//!    `W(λ) = w(λ) Q_Lᵀ` annihilates `P(λ)` (`Q_L` = the columns of `Q` of
//!    the left part, rotated by `U`). Writing `W = [W_x W_y]` over the state
//!    and output rows, `W_y G₁ = 0` and `W_y G₂ = W [B₂; D₂]`; hence
//!    `[N  N G₂] = W [0 B₂; I D₂]`, a descriptor realization with state
//!    matrix pair `(Â, Ê)`.
//! 4. The order is `Σ ηᵢ`, the sum of the left minimal indices of `G₁`
//!    (least possible for a proper basis); row `i` of the basis has degree `ηᵢ`.
//!
//! The poles of the basis are whatever step 2 produces (the eigenvalues of
//! `(Â, Ê)`); assign them afterwards with [`super::coprime::glcf`].
//! The system is first equilibrated ([`super::ops::equilibrate`]; `N` does
//! not depend on the state coordinates).
//! Tolerances: those of the pencil reduction; the row compression of `L`'s
//! `E` part uses `threshold_e(‖E‖_F, rows · cols)`.
//! Cost: O((n + p)(n + m)²) for the pencil reduction plus O(n³).

use super::descriptor::{DescriptorSystem, InputGroups};
use super::error::NumError;
use super::linalg::{norm_fro, row_compress};
use super::pencil::{kronecker_form, system_pencil};
use super::tolerances::Tolerances;
use faer::Mat;

/// A left nullspace basis with its compound realization.
#[derive(Clone, Debug)]
pub struct LeftNullspace {
    /// `[N  N·G₂]`: inputs are the `p` outputs of `G` then its last `m₂` inputs.
    pub sys: DescriptorSystem,
    /// Row degrees of the basis (the left minimal indices of `G₁`), ascending.
    pub degrees: Vec<usize>,
    /// Number of columns of `N` (the outputs of `G`).
    pub p: usize,
}

/// The minimal proper left nullspace of the first `m − m2` columns of `g`,
/// with `[N  N·G₂]` (see the module docs).
pub fn glnull(
    g: &DescriptorSystem,
    m2: usize,
    tol: &Tolerances,
) -> Result<LeftNullspace, NumError> {
    let (n, m, p) = (g.order(), g.ninputs(), g.noutputs());
    if m2 > m {
        return Err(NumError::Dimension(format!(
            "m2 = {m2} exceeds the {m} inputs"
        )));
    }
    let m1 = m - m2;
    // Equilibrated states and equations: the same N, better rank decisions.
    let g = &super::ops::equilibrate(g);
    let mut g1 = g.clone();
    g1.b = g.b.submatrix(0, 0, n, m1).to_owned();
    g1.d = g.d.submatrix(0, 0, p, m1).to_owned();
    let (pa, pe) = system_pencil(&g1);
    let form = kronecker_form(pa.as_ref(), pe.as_ref(), tol);
    let (rows, cols) = (n + p, n + m1);
    let (r0, c0, k) = form.regular;
    let (lr0, lc0) = (r0 + k, c0 + k);
    let (rl, cl) = (rows - lr0, cols - lc0);
    let nblocks = form.structure.left_indices.len();
    if rl != cl + nblocks {
        return Err(NumError::IllConditioned(format!(
            "left Kronecker part is {rl}×{cl} for {nblocks} blocks"
        )));
    }
    let la = form.a.submatrix(lr0, lc0, rl, cl).to_owned();
    let le = form.e.submatrix(lr0, lc0, rl, cl).to_owned();
    let tol_e = tol.threshold_e(norm_fro(pe.as_ref()), rows * cols);
    let (u, rank) = row_compress(le.as_ref(), tol_e, tol.rank);
    if rank != cl {
        return Err(NumError::IllConditioned(format!(
            "the E part of the left Kronecker structure has rank {rank} < {cl}"
        )));
    }
    let ua = u.transpose() * &la;
    let ue = u.transpose() * &le;
    let a_hat = ua.submatrix(0, 0, cl, cl).to_owned();
    let e_hat = ue.submatrix(0, 0, cl, cl).to_owned();
    let c_hat = ua.submatrix(cl, 0, nblocks, cl).to_owned();
    let ql = form.q.submatrix(0, lr0, rows, rl) * &u;
    // M = [0 B₂; I D₂]  ((n + p) × (p + m₂)).
    let mut mm = Mat::zeros(rows, p + m2);
    mm.submatrix_mut(0, p, n, m2)
        .copy_from(g.b.submatrix(0, m1, n, m2));
    for i in 0..p {
        mm[(n + i, i)] = 1.0;
    }
    mm.submatrix_mut(n, p, p, m2)
        .copy_from(g.d.submatrix(0, m1, p, m2));
    let b = ql.submatrix(0, 0, rows, cl).transpose() * &mm;
    let d = ql.submatrix(0, cl, rows, nblocks).transpose() * &mm;
    let inputs = g
        .output_names
        .iter()
        .cloned()
        .chain(g.input_names[m1..].iter().cloned())
        .collect();
    let sys = DescriptorSystem {
        e: Some(e_hat),
        a: a_hat,
        b,
        c: c_hat,
        d,
        ts: g.ts,
        state_names: (1..=cl).map(|i| format!("n{i}")).collect(),
        input_names: inputs,
        output_names: (1..=nblocks).map(|i| format!("r{i}")).collect(),
        groups: InputGroups {
            controls: p,
            aux: m2,
            ..Default::default()
        },
    };
    Ok(LeftNullspace {
        sys,
        degrees: form.structure.left_indices.clone(),
        p,
    })
}

/// A simple minimal basis: one system per row, row `i` of McMillan degree
/// `degrees[i]` (ascending), the rows together a minimal basis of the same
/// left nullspace (Varga's `glnull(…; simple = true)`).
#[derive(Clone, Debug)]
pub struct SimpleBasis {
    /// `1 × p` standard systems of orders `degrees`.
    pub rows: Vec<DescriptorSystem>,
    pub degrees: Vec<usize>,
    /// The largest condition of the covers' non-orthogonal steps and feedback norms.
    pub tcond: f64,
}

/// A simple basis from a minimal proper basis ([`glnull`]; Varga, "On
/// computing nullspace bases – a fault detection perspective", IFAC 2008).
///
/// The basis `N = C(λI − A)⁻¹B + D` (standard form, `(A, C)` observable,
/// its observability indices the left minimal indices `εᵢ`) is first given
/// output coordinates ordered by degree: in the controllability staircase
/// of the dual pair `(Aᵀ, Cᵀ)` the output directions of degree at most `i`
/// are the null space of `M_i = A_{i+1,i} ⋯ A_{21} G₁` (the products of the
/// staircase's subdiagonal blocks, which no output injection changes); the
/// ranks are not decided here but read off the known indices
/// (`rank M_i = #{εⱼ > i}`). Each row of the rotated basis is then reduced
/// to its own degree by a minimum dynamic cover with the other rows
/// ([`super::cover::glmcover1`]: `X₁ + Y X₂`, a row of the same nullspace).
/// An error when a cover does not reach the expected order.
pub fn simple_basis(n: &LeftNullspace, tol: &Tolerances) -> Result<SimpleBasis, NumError> {
    use super::linalg::left_svd;
    let s = super::gss2ss(&n.sys, tol)?;
    let q = s.noutputs();
    let nn = s.order();
    let mut degrees = n.degrees.clone();
    degrees.sort_unstable();
    if degrees.len() != q || degrees.iter().sum::<usize>() != nn {
        return Err(NumError::IllConditioned(format!(
            "a basis of order {nn} with {q} rows does not have the degrees {degrees:?}"
        )));
    }
    // Output directions (rows of T), grouped by degree: the orthonormal
    // complement of the degree-(i−1) directions in null(M_i).
    let count_above = |i: usize| degrees.iter().filter(|&&e| e > i).count();
    let mut t_rows: Vec<Vec<f64>> = Vec::new();
    let push_new = |vs: &Mat<f64>, want: usize, t_rows: &mut Vec<Vec<f64>>| {
        // Columns of vs: an orthonormal basis of a space containing the
        // rows found so far; add `want` new directions orthogonal to them.
        let mut added = 0;
        for c in 0..vs.ncols() {
            if added == want {
                break;
            }
            let mut v: Vec<f64> = (0..q).map(|i| vs[(i, c)]).collect();
            for _ in 0..2 {
                for r in t_rows.iter() {
                    let d: f64 = v.iter().zip(r).map(|(a, b)| a * b).sum();
                    for (x, y) in v.iter_mut().zip(r) {
                        *x -= d * y;
                    }
                }
            }
            let nv = v.iter().map(|x| x * x).sum::<f64>().sqrt();
            if nv > 1e-6 {
                t_rows.push(v.iter().map(|x| x / nv).collect());
                added += 1;
            }
        }
        added == want
    };
    // Degree 0: the left null space of C (rank C = #{ε > 0}).
    let r1 = count_above(0);
    let ct = s.c.transpose().to_owned(); // nn × q: G of the dual
    {
        // null(G₁) = null(C^T) in R^q: right singular vectors of C^T beyond r1.
        let (u, _) = left_svd(s.c.as_ref()); // left singular vectors of C (q × q)
        let null0 = Mat::from_fn(q, q - r1, |i, j| u[(i, r1 + j)]);
        if !push_new(&null0, q - r1, &mut t_rows) {
            return Err(NumError::IllConditioned(
                "degree-0 rows of the basis".into(),
            ));
        }
    }
    // The dual staircase: Q₁ᵀ G = [G₁; 0], then the subdiagonal blocks.
    let mut level_map = Mat::<f64>::zeros(0, q); // M_i (r_{i+1} × q)
    if r1 > 0 {
        let (u, _) = left_svd(ct.as_ref()); // nn × nn, first r1 columns span range(G)
        let g1 = u.transpose() * &ct; // first r1 rows: G₁
        let f = u.transpose() * s.a.transpose() * &u;
        let mut m_i = g1.submatrix(0, 0, r1, q).to_owned(); // G₁ (r1 × q)
                                                            // Current block: states r0..r0+rk of the transformed F.
        let mut f = f;
        let (mut r0, mut rk) = (0usize, r1);
        let top = degrees.iter().copied().max().unwrap_or(0);
        for i in 1..=top {
            let rest = nn - r0 - rk;
            let want_rank = count_above(i);
            let sub = f.submatrix(r0 + rk, r0, rest, rk).to_owned(); // F_{i+1,i}
                                                                     // Row compression of the subdiagonal block to its known rank.
            let (u2, _) = left_svd(sub.as_ref());
            let mut big = Mat::<f64>::identity(nn, nn);
            big.submatrix_mut(r0 + rk, r0 + rk, rest, rest)
                .copy_from(&u2);
            f = big.transpose() * &f * &big;
            let blk = f.submatrix(r0 + rk, r0, want_rank, rk).to_owned();
            m_i = &blk * &m_i; // r_{i+1} × q
            level_map = m_i.clone();
            // Directions of degree i: null(M_i) beyond those found.
            let (uu, _) = left_svd(m_i.transpose()); // q × q: first want_rank span the row space
            let null_i = Mat::from_fn(q, q - want_rank, |a, b| uu[(a, want_rank + b)]);
            let new = degrees.iter().filter(|&&e| e == i).count();
            if !push_new(&null_i, new, &mut t_rows) {
                return Err(NumError::IllConditioned(format!(
                    "degree-{i} rows of the basis"
                )));
            }
            r0 += rk;
            rk = want_rank;
            if rk == 0 {
                break;
            }
        }
    }
    let _ = level_map;
    if t_rows.len() != q {
        return Err(NumError::IllConditioned(
            "the degree ordering of the basis rows is incomplete".into(),
        ));
    }
    let t = Mat::from_fn(q, q, |i, j| t_rows[i][j]);
    let mut rot = s.clone();
    rot.c = &t * &s.c;
    rot.d = &t * &s.d;
    let mut rows = Vec::with_capacity(q);
    let mut tcond: f64 = 1.0;
    for i in 0..q {
        let want = degrees[i];
        let row = if want == 0 {
            let mut r = rot.clone();
            r.a = Mat::zeros(0, 0);
            r.b = Mat::zeros(0, rot.ninputs());
            r.c = Mat::zeros(1, 0);
            r.d = rot.d.submatrix(i, 0, 1, rot.ninputs()).to_owned();
            r.state_names.clear();
            r.output_names = vec![format!("r{}", i + 1)];
            r
        } else {
            let order: Vec<usize> = std::iter::once(i)
                .chain((0..q).filter(|&j| j != i))
                .collect();
            let mut perm = rot.clone();
            perm.c = Mat::from_fn(q, nn, |a, b| rot.c[(order[a], b)]);
            perm.d = Mat::from_fn(q, rot.ninputs(), |a, b| rot.d[(order[a], b)]);
            perm.output_names = order.iter().map(|&j| format!("r{}", j + 1)).collect();
            let cov = super::cover::glmcover1(&perm, 1, tol)?;
            tcond = tcond.max(cov.tcond).max(cov.fnorm);
            let x = super::gss2ss(&cov.x, tol)?;
            if x.order() != want {
                return Err(NumError::IllConditioned(format!(
                    "the cover of basis row {} has order {} for degree {want}",
                    i + 1,
                    x.order()
                )));
            }
            x
        };
        rows.push(row);
    }
    Ok(SimpleBasis {
        rows,
        degrees,
        tcond,
    })
}
