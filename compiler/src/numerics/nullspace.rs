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
