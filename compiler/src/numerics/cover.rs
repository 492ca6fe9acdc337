//! Minimum dynamic covers of Type 1 (order reduction by state feedback or
//! output injection): `grmcover1` and its dual `glmcover1`.
//!
//! Right cover: for `[X₁ X₂] = (A, [B₁ B₂], C, [D₁ D₂])`, find `F` such that
//! `X = (A + B₂F, B₁, C + D₂F, D₁)` has the most uncontrollable states, and
//! `Y = (A + B₂F, B₁, F, 0)`; then `X = X₁ + X₂Y`, and the controllable part
//! of `X` has the least order reachable this way. Left cover (dual): for
//! `[X₁; X₂] = (A, B, [C₁; C₂], [D₁; D₂])`, an output injection gives
//! `X = X₁ + Y X₂` of least order. In the FDI synthesis `X₁` is a chosen
//! combination of nullspace basis rows and `X₂` the other rows.
//!
//! Method (Varga, "Reliable algorithms for computing minimal dynamic covers",
//! CDC 2003; DescriptorSystems.jl `grmcover1`):
//! 1. A special controllability staircase of `(A, [B₁ B₂])` by orthogonal
//!    similarity: each stage first compresses what the `B₁`-chain reaches
//!    (`νᵢ` states), then what the `B₂`-chain reaches (`μᵢ` states).
//!    Then `A[μᵢ, ν_{i−1}] = 0` and `A[νᵢ, ν_{i−1}]`, `A[μᵢ, μ_{i−1}]` have full
//!    row rank.
//! 2. Permute all ν-blocks ahead of all μ-blocks.
//! 3. From the last stage up, annihilate `A[μᵢ, ν_{≥i}]` with the full-row-rank
//!    `A[μᵢ, μ_{i−1}]` by a non-orthogonal block similarity `I + E·x`.
//! 4. Cancel `A[μ₁, ν]` with the feedback `F = −B₂[μ₁]⁺ A[μ₁, ν]`; the
//!    ν-states are now invariant under `A + B₂F`, and `X` is realized on
//!    them: order `Σ νᵢ`.
//!
//! The non-orthogonal steps are reported by their condition (`tcond`,
//! Frobenius norm of the transformations) and the feedback norm (`fnorm`).
//! Descriptor systems with invertible `E` are first brought to standard form.
//! Cost: O(n³).

use super::descriptor::{DescriptorSystem, InputGroups};
use super::error::NumError;
use super::linalg::{norm1, norm_fro, row_compress};
use super::tolerances::Tolerances;
use faer::Mat;

/// Result of a cover computation.
#[derive(Clone, Debug)]
pub struct Cover {
    /// `X` (left: `X₁ + Y X₂`; right: `X₁ + X₂ Y`), of reduced order.
    pub x: DescriptorSystem,
    /// `Y`.
    pub y: DescriptorSystem,
    /// Block sizes `νᵢ` of the reduced staircase (their sum is the order of `X`).
    pub stdim: Vec<usize>,
    /// Largest Frobenius-norm condition number of the non-orthogonal transformations.
    pub tcond: f64,
    /// Frobenius norm of the feedback (or injection) gain.
    pub fnorm: f64,
}

/// Minimum-norm solution of `M X = N` for `M` of full row rank.
fn min_norm_solve(m: &Mat<f64>, n: &Mat<f64>) -> Mat<f64> {
    if m.nrows() == 0 {
        return Mat::zeros(m.ncols(), n.ncols());
    }
    let mmt = m * m.transpose();
    let lu = mmt.partial_piv_lu();
    use faer::linalg::solvers::Solve;
    m.transpose() * lu.solve(n)
}

fn apply_rows(a: &mut Mat<f64>, u: &Mat<f64>, r0: usize) {
    let k = u.nrows();
    let nc = a.ncols();
    let x = u.transpose() * a.submatrix(r0, 0, k, nc);
    a.submatrix_mut(r0, 0, k, nc).copy_from(&x);
}

fn apply_cols(a: &mut Mat<f64>, u: &Mat<f64>, c0: usize) {
    let k = u.nrows();
    let nr = a.nrows();
    let x = a.submatrix(0, c0, nr, k) * u;
    a.submatrix_mut(0, c0, nr, k).copy_from(&x);
}

/// `X = (A_r, B_r, C_x, D₁)` and `Y = (A_r, B_r, F, 0)` of a right cover.
fn cover_pair(
    s: &DescriptorSystem,
    m1: usize,
    ar: Mat<f64>,
    br: Mat<f64>,
    cx: Mat<f64>,
    f: Mat<f64>,
) -> (DescriptorSystem, DescriptorSystem) {
    let (n1, p, m2) = (ar.nrows(), s.noutputs(), s.ninputs() - m1);
    let base = DescriptorSystem {
        e: None,
        a: ar,
        b: br,
        c: cx,
        d: s.d.submatrix(0, 0, p, m1).to_owned(),
        ts: s.ts,
        state_names: (1..=n1).map(|i| format!("x{i}")).collect(),
        input_names: s.input_names[..m1].to_vec(),
        output_names: s.output_names.clone(),
        groups: InputGroups {
            controls: m1,
            ..Default::default()
        },
    };
    let y = DescriptorSystem {
        c: f,
        d: Mat::zeros(m2, m1),
        output_names: s.input_names[m1..].to_vec(),
        ..base.clone()
    };
    (base, y)
}

/// Right Type-1 cover of `[X₁ X₂]`, `X₁` = the first `m1` inputs of `sys`.
/// (Long, about 180 lines: the method of the module docs — the special
/// staircase, the permutation, the annihilation from the last stage up —
/// on one set of matrices, kept in the order of its steps.)
pub fn grmcover1(sys: &DescriptorSystem, m1: usize, tol: &Tolerances) -> Result<Cover, NumError> {
    let s = super::gss2ss(sys, tol)?;
    let (n, m, p) = (s.order(), s.ninputs(), s.noutputs());
    if m1 > m {
        return Err(NumError::Dimension(format!(
            "m1 = {m1} exceeds the {m} inputs"
        )));
    }
    let m2 = m - m1;
    let (mut a, mut b, mut c) = (s.a.clone(), s.b.clone(), s.c.clone());
    let thr = tol.threshold(norm1(a.as_ref()).max(norm1(b.as_ref())), (n * n).max(1));
    // 1. Special staircase.
    let mut tau: Vec<usize> = Vec::new();
    let mut r0 = 0;
    let (mut nu_cols, mut mu_cols) = ((0usize, 0usize), (0usize, 0usize)); // (start, len)
    let mut stage = 0;
    while r0 < n {
        let rest = n - r0;
        let src1 = if stage == 0 {
            b.submatrix(r0, 0, rest, m1).to_owned()
        } else {
            a.submatrix(r0, nu_cols.0, rest, nu_cols.1).to_owned()
        };
        let (u, nu) = row_compress(src1.as_ref(), thr, tol.rank);
        apply_rows(&mut a, &u, r0);
        apply_rows(&mut b, &u, r0);
        apply_cols(&mut a, &u, r0);
        apply_cols(&mut c, &u, r0);
        for j in 0..(if stage == 0 { m1 } else { nu_cols.1 }) {
            for i in r0 + nu..n {
                if stage == 0 {
                    b[(i, j)] = 0.0;
                } else {
                    a[(i, nu_cols.0 + j)] = 0.0;
                }
            }
        }
        let new_nu = (r0, nu);
        r0 += nu;
        let rest = n - r0;
        let src2 = if stage == 0 {
            b.submatrix(r0, m1, rest, m2).to_owned()
        } else {
            a.submatrix(r0, mu_cols.0, rest, mu_cols.1).to_owned()
        };
        let (u, mu) = row_compress(src2.as_ref(), thr, tol.rank);
        apply_rows(&mut a, &u, r0);
        apply_rows(&mut b, &u, r0);
        apply_cols(&mut a, &u, r0);
        apply_cols(&mut c, &u, r0);
        for j in 0..(if stage == 0 { m2 } else { mu_cols.1 }) {
            for i in r0 + mu..n {
                if stage == 0 {
                    b[(i, m1 + j)] = 0.0;
                } else {
                    a[(i, mu_cols.0 + j)] = 0.0;
                }
            }
        }
        let new_mu = (r0, mu);
        r0 += mu;
        if nu + mu == 0 {
            break;
        }
        tau.push(nu);
        tau.push(mu);
        nu_cols = new_nu;
        mu_cols = new_mu;
        stage += 1;
    }
    let ncont = r0;
    let nus: Vec<usize> = tau.iter().step_by(2).copied().collect();
    let mus: Vec<usize> = tau.iter().skip(1).step_by(2).copied().collect();
    let n1: usize = nus.iter().sum();
    let stages = nus.len();
    if n1 == 0 || m2 == 0 {
        // Nothing to reduce with (m₂ = 0: the ν-blocks are the controllable
        // part of (A, B₁)), or X₁ is static (n₁ = 0).
        let (x, y) = cover_pair(
            &s,
            m1,
            a.submatrix(0, 0, n1, n1).to_owned(),
            b.submatrix(0, 0, n1, m1).to_owned(),
            c.submatrix(0, 0, p, n1).to_owned(),
            Mat::zeros(m2, n1),
        );
        return Ok(Cover {
            x,
            y,
            stdim: nus,
            tcond: 1.0,
            fnorm: 0.0,
        });
    }
    // 2. Permutation: ν-blocks first, then μ-blocks (within the controllable part).
    let mut perm = Vec::with_capacity(ncont);
    let mut off = 0;
    let mut nu_pos = Vec::new();
    let mut mu_pos = Vec::new();
    for i in 0..stages {
        nu_pos.push(off);
        off += nus[i];
        mu_pos.push(off);
        off += mus[i];
    }
    for i in 0..stages {
        perm.extend(nu_pos[i]..nu_pos[i] + nus[i]);
    }
    for i in 0..stages {
        perm.extend(mu_pos[i]..mu_pos[i] + mus[i]);
    }
    let mut ap = Mat::from_fn(ncont, ncont, |i, j| a[(perm[i], perm[j])]);
    let mut bp = Mat::from_fn(ncont, m, |i, j| b[(perm[i], j)]);
    let mut cp = Mat::from_fn(p, ncont, |i, j| c[(i, perm[j])]);
    // 3. Annihilate A[μᵢ, ν_{≥i}] from the last stage up.
    let nu_off = |i: usize| nus[..i].iter().sum::<usize>();
    let mu_off = |i: usize| n1 + mus[..i].iter().sum::<usize>();
    let mut tcond = ncont as f64;
    for i in (1..stages).rev() {
        let (c1a, c1n) = (nu_off(i), n1 - nu_off(i));
        let (c2a, c2n) = (mu_off(i - 1), mus[i - 1]);
        let (r2a, r2n) = (mu_off(i), mus[i]);
        if r2n == 0 || c1n == 0 {
            continue;
        }
        let mm = ap.submatrix(r2a, c2a, r2n, c2n).to_owned();
        let nn = ap.submatrix(r2a, c1a, r2n, c1n).to_owned();
        let x = -min_norm_solve(&mm, &nn);
        tcond = tcond.max(ncont as f64 + norm_fro(x.as_ref()));
        // Columns c1 += A[:, c2] x  (rows above μᵢ); C likewise.
        let upd = ap.submatrix(0, c2a, r2a, c2n) * &x;
        for jj in 0..c1n {
            for ii in 0..r2a {
                ap[(ii, c1a + jj)] += upd[(ii, jj)];
            }
        }
        for jj in 0..c1n {
            for ii in 0..r2n {
                ap[(r2a + ii, c1a + jj)] = 0.0;
            }
        }
        let cu = cp.submatrix(0, c2a, p, c2n) * &x;
        for jj in 0..c1n {
            for ii in 0..p {
                cp[(ii, c1a + jj)] += cu[(ii, jj)];
            }
        }
        // Rows c2 −= x · rows c1 (the inverse transformation), for A and B.
        let ru = &x * ap.submatrix(c1a, 0, c1n, ncont);
        for jj in 0..ncont {
            for ii in 0..c2n {
                ap[(c2a + ii, jj)] -= ru[(ii, jj)];
            }
        }
        let rb = &x * bp.submatrix(c1a, 0, c1n, m);
        for jj in 0..m {
            for ii in 0..c2n {
                bp[(c2a + ii, jj)] -= rb[(ii, jj)];
            }
        }
    }
    // 4. Feedback from the first μ-block.
    let i3 = mu_off(0);
    let b22 = bp.submatrix(i3, m1, mus[0], m2).to_owned();
    let a31 = ap.submatrix(i3, 0, mus[0], n1).to_owned();
    let f2 = -min_norm_solve(&b22, &a31);
    let ar = ap.submatrix(0, 0, n1, n1) + bp.submatrix(0, m1, n1, m2) * &f2;
    let cr = cp.submatrix(0, 0, p, n1) + s.d.submatrix(0, m1, p, m2) * &f2;
    let br = bp.submatrix(0, 0, n1, m1).to_owned();
    let fnorm = norm_fro(f2.as_ref());
    let (x, y) = cover_pair(&s, m1, ar, br, cr, f2);
    Ok(Cover {
        x,
        y,
        stdim: nus,
        tcond,
        fnorm,
    })
}

fn dual(s: &DescriptorSystem) -> DescriptorSystem {
    DescriptorSystem {
        e: s.e.as_ref().map(|e| e.transpose().to_owned()),
        a: s.a.transpose().to_owned(),
        b: s.c.transpose().to_owned(),
        c: s.b.transpose().to_owned(),
        d: s.d.transpose().to_owned(),
        ts: s.ts,
        state_names: s.state_names.clone(),
        input_names: s.output_names.clone(),
        output_names: s.input_names.clone(),
        groups: InputGroups {
            controls: s.noutputs(),
            ..Default::default()
        },
    }
}

/// Left Type-1 cover of `[X₁; X₂]`, `X₁` = the first `p1` outputs of `sys`:
/// `X = X₁ + Y X₂` of least order (module docs).
pub fn glmcover1(sys: &DescriptorSystem, p1: usize, tol: &Tolerances) -> Result<Cover, NumError> {
    let r = grmcover1(&dual(sys), p1, tol)?;
    let mut x = dual(&r.x);
    let mut y = dual(&r.y);
    x.input_names = sys.input_names.clone();
    x.groups = sys.groups;
    y.input_names = sys.output_names[p1..].to_vec();
    y.groups = InputGroups {
        controls: sys.noutputs() - p1,
        ..Default::default()
    };
    Ok(Cover {
        x,
        y,
        stdim: r.stdim,
        tcond: r.tcond,
        fnorm: r.fnorm,
    })
}
