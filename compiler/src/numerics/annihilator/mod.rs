//! Proper rational left annihilators with prescribed simple poles: for a
//! transfer matrix `G(λ)` (`p × m`) and distinct real points `μ₁ … μ_k`,
//! the space
//!
//! `V_k = { Q(λ) = D_Q + Σᵢ Rᵢ / (λ − μᵢ) : Q(λ) G(λ) ≡ 0 }`
//!
//! of `1 × p` rows with poles among the `μᵢ`. Writing `Q = N/φ` with
//! `φ = Π (λ − μᵢ)`, `V_k` is the space of polynomial rows `N` of degree at
//! most `k` in the left nullspace of `G` (Frisk & Nyberg, Automatica 37,
//! 2001): its dimension is `Σ_{εᵢ ≤ k} (k − εᵢ + 1)` over the left minimal
//! indices `εᵢ` of `G`, whatever the `μᵢ`. So `dim V_k − dim V_{k−1}` counts
//! the minimal indices up to `k`, and a scalar residual of order `k` exists
//! for a structure exactly when some element of `V_k` has it.
//!
//! Two constructions of the same space, linear in `v = [D_Q, R₁, …, R_k]`:
//! * [`resolvent`]: on a completely controllable realization, `Q G ≡ 0`
//!   iff `Rᵢ G(μᵢ) = 0`, `D_Q D = 0` and `W = D_Q C − Σ Rᵢ C (μᵢE − A)⁻¹ E = 0`
//!   — a small, well-conditioned system, exact when the realization is
//!   minimal (and over-constrained when a spurious mode survived its
//!   minimal realization);
//! * [`sampled`]: `Q(s_j) G(s_j) = 0` at enough real points — values of
//!   `G` only, so nothing of the realization enters (and accurate to what
//!   evaluating `G` leaves).
//!
//! Either way every vector taken as null is checked against `G` at check
//! points (`‖Q G‖ ≤ 1e-8 ‖Q‖ ‖G‖`): one that only looks null (a small but
//! genuine singular value) is returned to the range ([`basis_of`]). The
//! basis is orthonormal in the coordinates `v`, which do not depend on the
//! realization. [`realize`] turns an element into a filter with the poles
//! a user asks for.

pub mod realize;
pub mod resolvent;
pub mod sampled;

pub use realize::realize_with_poles;
pub use sampled::Samples;

use super::complex::C64;
use super::descriptor::DescriptorSystem;
use faer::linalg::solvers::Solve;
use faer::Mat;

/// A state-space piece `(E, A, C)` whose resolvent enters the constraints.
#[derive(Clone, Debug)]
pub struct Piece {
    pub e: Option<Mat<f64>>,
    pub a: Mat<f64>,
    pub c: Mat<f64>,
}

impl Piece {
    pub fn of(sys: &DescriptorSystem) -> Piece {
        Piece {
            e: sys.e.clone(),
            a: sys.a.clone(),
            c: sys.c.clone(),
        }
    }
    /// `C (μE − A)⁻¹ E`, or `None` when `μ` is (numerically) an eigenvalue.
    pub(crate) fn resolvent_row(&self, mu: f64) -> Option<Mat<f64>> {
        let n = self.a.nrows();
        let p = self.c.nrows();
        if n == 0 {
            return Some(Mat::zeros(p, 0));
        }
        let m = Mat::from_fn(n, n, |i, j| {
            let e = match &self.e {
                Some(e) => e[(i, j)],
                None => f64::from(u8::from(i == j)),
            };
            mu * e - self.a[(i, j)]
        });
        // X = C (μE − A)⁻¹  ⇔  (μE − A)ᵀ Xᵀ = Cᵀ.
        let lu = m.transpose().to_owned().full_piv_lu();
        let x = lu
            .solve(self.c.transpose().to_owned())
            .transpose()
            .to_owned();
        if !(0..x.nrows()).all(|i| (0..x.ncols()).all(|j| x[(i, j)].is_finite())) {
            return None;
        }
        // Reject a near-singular (μE − A): its residual shows it.
        let resid = &x * &m - &self.c;
        let scale = super::linalg::norm_fro(x.as_ref()) * super::linalg::norm_fro(m.as_ref())
            + super::linalg::norm_fro(self.c.as_ref());
        if super::linalg::norm_fro(resid.as_ref()) > 1e-9 * scale.max(f64::MIN_POSITIVE) {
            return None;
        }
        Some(match &self.e {
            Some(e) => &x * e,
            None => x,
        })
    }
}

/// A check point: `z`, the values `G(z)` (rows), and per column the
/// rounding level of evaluating it, `ε (n + 1)(‖C‖_F ‖X_j‖ + ‖D_j‖)` with
/// `X = (zE − A)⁻¹ B`: what an exactly zero `Q G_j` can show there (near a
/// mode that cancels in the transfer matrix, or far above a strictly proper
/// channel's corner, the value is a cancellation of larger terms).
pub type CheckPoint = (C64, Vec<Vec<C64>>, Vec<f64>);

/// [`CheckPoint`] of `g` at `z` (`None` at a pole).
pub fn check_point(g: &DescriptorSystem, z: C64) -> Option<CheckPoint> {
    let (n, m, p) = (g.order(), g.ninputs(), g.noutputs());
    let vals = g.eval(z)?;
    if vals
        .iter()
        .flatten()
        .any(|x| !x.re.is_finite() || !x.im.is_finite())
    {
        return None;
    }
    let eps = f64::EPSILON * (n as f64 + 1.0);
    let cn = super::linalg::norm_fro(g.c.as_ref());
    let level = if n == 0 {
        (0..m)
            .map(|j| eps * (0..p).map(|i| g.d[(i, j)].powi(2)).sum::<f64>().sqrt())
            .collect()
    } else {
        // X = (zE − A)⁻¹ B, complex.
        let pen: Vec<Vec<C64>> = (0..n)
            .map(|i| {
                (0..n)
                    .map(|k| {
                        let e = match &g.e {
                            Some(e) => e[(i, k)],
                            None => f64::from(u8::from(i == k)),
                        };
                        z * e - C64::real(g.a[(i, k)])
                    })
                    .collect()
            })
            .collect();
        let rhs: Vec<Vec<C64>> = (0..n)
            .map(|i| (0..m).map(|j| C64::real(g.b[(i, j)])).collect())
            .collect();
        let x = super::complex::solve_complex(pen, rhs)?;
        (0..m)
            .map(|j| {
                let xj = (0..n).map(|i| x[i][j].abs().powi(2)).sum::<f64>().sqrt();
                let dj = (0..p).map(|i| g.d[(i, j)].powi(2)).sum::<f64>().sqrt();
                eps * (cn * xj + dj)
            })
            .collect()
    };
    Some((z, vals, level))
}

/// `G(μ)` at a real point (`None` at a pole).
pub fn value_at(g: &DescriptorSystem, mu: f64) -> Option<Mat<f64>> {
    let v = g.eval(C64::real(mu))?;
    let out = Mat::from_fn(g.noutputs(), g.ninputs(), |i, j| v[i][j].re);
    (0..out.nrows())
        .all(|i| (0..out.ncols()).all(|j| out[(i, j)].is_finite()))
        .then_some(out)
}

/// The space `V_k` of the module docs.
#[derive(Clone, Debug)]
pub struct Annihilators {
    pub poles: Vec<f64>,
    /// Number of columns of `Q` (outputs of `G`).
    pub p: usize,
    /// Orthonormal basis, one column per element, in the coordinates
    /// `[D_Q, R₁, …, R_k]` (length `(k + 1) p`).
    pub basis: Mat<f64>,
    /// Singular values of the scaled condition matrix (decreasing).
    pub sigma: Vec<f64>,
    /// The rank decided for it, and the threshold used.
    pub rank: usize,
    pub threshold: f64,
}

impl Annihilators {
    pub fn dim(&self) -> usize {
        self.basis.ncols()
    }
    /// The element with coordinates `c` (in the basis), as `[D_Q, R₁, …]`.
    pub fn element(&self, c: &[f64]) -> Vec<f64> {
        (0..self.basis.nrows())
            .map(|i| (0..c.len()).map(|j| self.basis[(i, j)] * c[j]).sum())
            .collect()
    }
}

/// `Q(λ) = D_Q + Σ Rᵢ/(λ − μᵢ)` for coordinates `v = [D_Q, R₁, …]`.
pub fn eval_element(v: &[f64], poles: &[f64], p: usize, z: C64) -> Vec<C64> {
    let mut out: Vec<C64> = (0..p).map(|c| C64::real(v[c])).collect();
    for (i, &mu) in poles.iter().enumerate() {
        let w = C64::ONE / (z - C64::real(mu));
        for (c, o) in out.iter_mut().enumerate() {
            *o = *o + w * v[(i + 1) * p + c];
        }
    }
    out
}

/// The check of a null vector against `G` at the check points: for every
/// column, `|Q(z) g_j(z)| ≤ 1e-8 ‖Q(z)‖ ‖g_j(z)‖` (a cosine, so a column of
/// small size is judged at its own size, as a change of units would have it)
/// plus `10³ ‖Q(z)‖` times the column's rounding level ([`CheckPoint`]).
pub fn decouples(v: &[f64], poles: &[f64], p: usize, check: &[CheckPoint]) -> bool {
    check.iter().all(|(z, gz, level)| {
        let qz = eval_element(v, poles, p, *z);
        let qn = qz.iter().map(|x| x.abs().powi(2)).sum::<f64>().sqrt();
        let mcols = gz.first().map_or(0, |r| r.len());
        (0..mcols).all(|j| {
            let gn = (0..p).map(|i| gz[i][j].abs().powi(2)).sum::<f64>().sqrt();
            let dot = (0..p).fold(C64::ZERO, |acc, i| acc + qz[i] * gz[i][j]);
            dot.abs() <= 1e-8 * qn * gn + 1e3 * qn * level.get(j).copied().unwrap_or(0.0)
        })
    })
}

/// Singular directions of the conditions below this fraction of their
/// natural size are "near null": where a candidate null vector fails the
/// check, the space is looked for among them too ([`basis_of`]).
pub const NEAR_NULL: f64 = 1e-6;

/// The space from candidate null vectors (most doubtful — largest singular
/// value — first): leading candidates that fail [`decouples`] go back to
/// the range (the rank grows by one each), the rest are orthonormalized.
///
/// When a candidate fails, the conditions may be ill-conditioned rather
/// than the vector spurious (a badly scaled plant: the computed null
/// vector is then accurate only to `ε/σ_r`, the smallest genuine singular
/// value): the vectors of the span of the candidates and the `near` null
/// directions that decouple `G` at the check points themselves (the right
/// singular vectors of the check conditions over that span, smallest
/// first, as many as there were candidates, each passing [`decouples`])
/// are taken instead when there are more of them.
#[allow(clippy::too_many_arguments)]
pub(crate) fn basis_of(
    cands: Vec<Vec<f64>>,
    near: Vec<Vec<f64>>,
    poles: &[f64],
    p: usize,
    check: &[CheckPoint],
    sigma: Vec<f64>,
    rank: usize,
    threshold: f64,
) -> Annihilators {
    let len = (poles.len() + 1) * p;
    let mut kept: Vec<Vec<f64>> = Vec::new();
    let mut doubtful = true;
    for v in &cands {
        if doubtful && !decouples(v, poles, p, check) {
            continue;
        }
        doubtful = false;
        kept.push(v.clone());
    }
    if kept.len() < cands.len() && !check.is_empty() {
        let polished = polish(&cands, &near, poles, p, check);
        if polished.len() > kept.len() {
            kept = polished;
        }
    }
    Annihilators {
        poles: poles.to_vec(),
        p,
        basis: orthonormal_columns(&kept, len),
        sigma,
        rank: rank + cands.len() - kept.len(),
        threshold,
    }
}

/// The decoupling vectors of `span(cands ∪ near)` by the check conditions
/// (see [`basis_of`]).
fn polish(
    cands: &[Vec<f64>],
    near: &[Vec<f64>],
    poles: &[f64],
    p: usize,
    check: &[CheckPoint],
) -> Vec<Vec<f64>> {
    let len = (poles.len() + 1) * p;
    let all: Vec<Vec<f64>> = cands.iter().chain(near).cloned().collect();
    let span = orthonormal_columns(&all, len);
    let d = span.ncols();
    if d == 0 {
        return Vec::new();
    }
    let Some((v, _)) = decoupling_svd(&span, poles, p, check) else {
        return Vec::new();
    };
    // Smallest singular values first (left_svd pads beyond the row count with zeros).
    let mut out = Vec::new();
    for c in (0..d).rev() {
        if out.len() == cands.len() {
            break;
        }
        let y: Vec<f64> = (0..len)
            .map(|i| (0..d).map(|b| span[(i, b)] * v[(b, c)]).sum())
            .collect();
        if !decouples(&y, poles, p, check) {
            break;
        }
        out.push(y);
    }
    out
}

/// The right singular vectors (columns, largest singular value first) of
/// the check conditions over the orthonormal columns of `span`: rows Re and
/// Im of `Q_b(z) g_j(z) / (‖g_j(z)‖ max_b ‖Q_b(z)‖)` for every check point
/// and column, and the singular values (`None` without conditions).
fn decoupling_svd(
    span: &Mat<f64>,
    poles: &[f64],
    p: usize,
    check: &[CheckPoint],
) -> Option<(Mat<f64>, Vec<f64>)> {
    let (len, d) = (span.nrows(), span.ncols());
    let basis: Vec<Vec<f64>> = (0..d)
        .map(|b| (0..len).map(|i| span[(i, b)]).collect())
        .collect();
    let mut rows: Vec<Vec<f64>> = Vec::new();
    for (z, gz, _) in check {
        let qs: Vec<Vec<C64>> = basis
            .iter()
            .map(|v| eval_element(v, poles, p, *z))
            .collect();
        let qmax = qs
            .iter()
            .map(|q| q.iter().map(|x| x.abs().powi(2)).sum::<f64>().sqrt())
            .fold(0.0, f64::max);
        let mcols = gz.first().map_or(0, |r| r.len());
        for j in 0..mcols {
            let gn = (0..p).map(|i| gz[i][j].abs().powi(2)).sum::<f64>().sqrt();
            if gn == 0.0 || qmax == 0.0 {
                continue;
            }
            let vals: Vec<C64> = qs
                .iter()
                .map(|q| {
                    (0..p).fold(C64::ZERO, |acc, i| acc + q[i] * gz[i][j]) * (1.0 / (gn * qmax))
                })
                .collect();
            rows.push(vals.iter().map(|x| x.re).collect());
            rows.push(vals.iter().map(|x| x.im).collect());
        }
    }
    if rows.is_empty() || d == 0 {
        return None;
    }
    let m = Mat::from_fn(rows.len(), d, |i, j| rows[i][j]);
    Some(super::linalg::left_svd(m.transpose()))
}

/// The `dim`-dimensional subspace of `space` that decouples `G` best at the
/// check points (the right singular vectors of the check conditions over
/// the space with the smallest singular values): the space cut to the
/// dimension its degree allows when rounding let near-decoupling directions
/// in (see `fdi::least_order`); `None` when `space` is not larger, or when
/// `floor > 0` and a direction to be cut decouples to `floor` or better.
pub fn best_subspace(
    space: &Annihilators,
    dim: usize,
    floor: f64,
    check: &[CheckPoint],
) -> Option<Annihilators> {
    let (len, d) = (space.basis.nrows(), space.dim());
    if dim >= d {
        return None;
    }
    let basis = match decoupling_svd(&space.basis, &space.poles, space.p, check) {
        Some((v, sv)) => {
            // Singular values beyond the row count are zero.
            let cut_min = sv.get(d - dim - 1).copied().unwrap_or(0.0);
            if floor > 0.0 && cut_min <= floor {
                return None;
            }
            Mat::from_fn(len, dim, |i, c| {
                let col = d - 1 - c;
                (0..d).map(|b| space.basis[(i, b)] * v[(b, col)]).sum()
            })
        }
        None if floor > 0.0 => return None,
        None => space.basis.submatrix(0, 0, len, dim).to_owned(),
    };
    Some(Annihilators {
        poles: space.poles.clone(),
        p: space.p,
        basis,
        sigma: space.sigma.clone(),
        rank: space.rank + d - dim,
        threshold: space.threshold,
    })
}

/// An orthonormal basis (columns) of the span of `vs` (modified Gram–Schmidt,
/// twice, with a rank floor of `1e-12` relative).
pub fn orthonormal_columns(vs: &[Vec<f64>], len: usize) -> Mat<f64> {
    let mut out: Vec<Vec<f64>> = Vec::new();
    for v in vs {
        let n0 = v.iter().map(|x| x * x).sum::<f64>().sqrt();
        let mut w = v.clone();
        for _ in 0..2 {
            for o in &out {
                let d: f64 = w.iter().zip(o).map(|(a, b)| a * b).sum();
                for (x, y) in w.iter_mut().zip(o) {
                    *x -= d * y;
                }
            }
        }
        let n = w.iter().map(|x| x * x).sum::<f64>().sqrt();
        if n > 1e-12 * n0 && n > 0.0 {
            out.push(w.iter().map(|x| x / n).collect());
        }
    }
    Mat::from_fn(len, out.len(), |i, j| out[j][i])
}

/// The normal rank of `G` from its values at sample points (their largest rank).
pub fn normal_rank(values: &[Mat<f64>], rtol: f64) -> usize {
    values
        .iter()
        .map(|m| {
            let sv = super::linalg::singular_values(m.as_ref());
            let s1 = sv.first().copied().unwrap_or(0.0);
            sv.iter().filter(|&&x| x > rtol * s1 && x > 0.0).count()
        })
        .max()
        .unwrap_or(0)
}
