//! The annihilator space from a completely controllable realization (module
//! docs of [`super`]): with `Xᵢ = C (μᵢE − A)⁻¹`, the resolvent identity
//! gives `Q G = Σᵢ Rᵢ G(μᵢ)/(λ − μᵢ) + W (λE − A)⁻¹ B + D_Q D` with
//! `W = D_Q C − Σᵢ Rᵢ Xᵢ E`; for a controllable realization the three
//! terms vanish separately. `Rᵢ = ρᵢ Nᵢ` with `Nᵢ` an orthonormal basis of
//! the left nullspace of `G(μᵢ)` (`q` vectors), `D_Q = ρ₀ N_∞` with `N_∞`
//! the left nullspace of `D`; then `W = 0` reads `ρ Φ = 0`,
//! `Φ = [N_∞ C; −N₁X₁E; …; −N_kX_kE]`. Each block row is scaled by the size
//! of the matrix it came from (`‖C‖`, `‖XᵢE‖`); singular values above
//! `rtol·max(σ₁, 1)` count. Constraint pieces append columns. The points
//! must not be poles of `G` nor zeros of it ([`PoleData::new`] refuses them).
//! Cost: one LU of order `n` per point, one SVD of `Φ` per `k`.

use super::{basis_of, value_at, Annihilators, Piece};
use crate::numerics::descriptor::DescriptorSystem;
use crate::numerics::linalg::left_svd;
use faer::Mat;

/// The data of one point `μ`: `N` (rows: the left nullspace of `G(μ)`) and
/// `N X E` for the plant and every constraint realization.
#[derive(Clone, Debug)]
pub struct PoleData {
    pub mu: f64,
    /// `q × p`, orthonormal rows.
    pub n: Mat<f64>,
    /// `−N Xᵢ Eᵢ` for the plant (first) and each constraint, `q × nᵢ`.
    pub rows: Vec<Mat<f64>>,
    /// `σ_{p−q}(G(μ)) / σ₁(G(μ))`: how far `μ` is from a zero of `G`.
    pub zero_distance: f64,
    /// `‖[Xᵢ E]‖_F` over the plant and the pieces: the size of the block's rows before `N`.
    pub scale: f64,
}

/// An orthonormal basis of the left nullspace of `m` (`p × c`) of dimension
/// exactly `q` (its `q` smallest left singular vectors), with `σ_{p−q}/σ₁`.
fn left_null_rows(m: &Mat<f64>, q: usize) -> (Mat<f64>, f64) {
    let p = m.nrows();
    if m.ncols() == 0 {
        return (Mat::identity(p, p), 1.0);
    }
    let (u, s) = left_svd(m.as_ref());
    let r = p - q;
    let gap = if r == 0 {
        1.0
    } else {
        let s1 = s.first().copied().unwrap_or(0.0);
        let sr = s.get(r - 1).copied().unwrap_or(0.0);
        if s1 > 0.0 {
            sr / s1
        } else {
            0.0
        }
    };
    (Mat::from_fn(q, p, |i, j| u[(j, r + i)]), gap)
}

impl PoleData {
    /// The data of the point `mu`, or `None` when `mu` is (numerically) a
    /// pole of any piece or a zero of `g` (`σ_{p−q}(G(μ)) < zero_tol·σ₁`).
    pub fn new(
        g: &DescriptorSystem,
        pieces: &[Piece],
        q: usize,
        mu: f64,
        zero_tol: f64,
    ) -> Option<PoleData> {
        let plant = Piece::of(g);
        let xe = plant.resolvent_row(mu)?;
        // G(μ) = C (μE − A)⁻¹ B + D; X E (μE − A)... : recompute X B from X E
        // only when E = I; in general solve again for B.
        let gmu = value_at(g, mu)?;
        let (n, zero_distance) = left_null_rows(&gmu, q);
        if q < g.noutputs() && zero_distance < zero_tol {
            return None;
        }
        let mut sq = crate::numerics::linalg::norm_fro(xe.as_ref()).powi(2);
        let mut rows = vec![-(&n * &xe)];
        for pc in pieces {
            let x = pc.resolvent_row(mu)?;
            sq += crate::numerics::linalg::norm_fro(x.as_ref()).powi(2);
            rows.push(-(&n * &x));
        }
        Some(PoleData {
            mu,
            n,
            rows,
            zero_distance,
            scale: sq.sqrt(),
        })
    }
}

/// The space `V_k` for the points of `data` (module docs, steps 2–3).
///
/// `head` holds the left nullspace of `D` and the rows `N_∞ C` of the plant
/// and of each constraint piece; `check` gives the points where every basis
/// vector is tested against `G`; `rtol` sets the rank decision (relative:
/// the rows are built from resolvents and scaled, so an absolute tolerance
/// on the system matrices has no meaning here; it acts in the minimal
/// realization and on `D`).
///
/// `out`: `g`'s outputs are `diag(out)` times those of the system the
/// annihilators are for (an equilibrated realization); the basis is
/// returned in that system's coordinates (`Q = Q_g diag(out)`).
///
/// `want`: the dimension when it is known (see [`super::sampled::space`]).
pub fn space(
    g: &DescriptorSystem,
    head: &HeadRows,
    data: &[PoleData],
    check: &[super::CheckPoint],
    rtol: f64,
    out: &[f64],
    want: Option<usize>,
) -> Annihilators {
    let p = g.noutputs();
    let q0 = head.n_inf.nrows();
    let k = data.len();
    let q = data.first().map_or(0, |d| d.n.nrows());
    let rows = q0 + k * q;
    let ncols: usize = head.rows.iter().map(|m| m.ncols()).sum();
    // Φ: block rows [N_∞ C; −N₁X₁E; …], block columns plant | pieces.
    let mut phi = Mat::<f64>::zeros(rows, ncols);
    let mut c0 = 0;
    for (b, hm) in head.rows.iter().enumerate() {
        let w = hm.ncols();
        phi.submatrix_mut(0, c0, q0, w).copy_from(hm);
        for (i, d) in data.iter().enumerate() {
            phi.submatrix_mut(q0 + i * q, c0, q, w)
                .copy_from(&d.rows[b]);
        }
        c0 += w;
    }
    // Coordinates map ρ ↦ [D_Q, R₁, …] = [ρ₀N_∞, ρ₁N₁, …] (an isometry per block).
    let to_r = |rho: &[f64]| -> Vec<f64> {
        let mut out = vec![0.0; (k + 1) * p];
        for c in 0..p {
            out[c] = (0..q0).map(|i| rho[i] * head.n_inf[(i, c)]).sum();
        }
        for (b, d) in data.iter().enumerate() {
            for c in 0..p {
                out[(b + 1) * p + c] = (0..q).map(|i| rho[q0 + b * q + i] * d.n[(i, c)]).sum();
            }
        }
        out
    };
    let to_r = |rho: &[f64]| -> Vec<f64> {
        let mut v = to_r(rho);
        for (i, x) in v.iter_mut().enumerate() {
            *x *= out.get(i % p.max(1)).copied().unwrap_or(1.0);
        }
        v
    };
    // Block scaling: each block row divided by the size of the matrix it
    // came from (‖C‖ for the head, ‖Xᵢ E‖ for point i), so that a block
    // that is zero up to rounding stays negligible (scaling rows one by one
    // would blow its rounding up to unit size).
    let block_scale = |b: usize| -> f64 {
        let v = if b == 0 {
            head.scale
        } else {
            data[b - 1].scale
        };
        if v > 0.0 {
            v
        } else {
            1.0
        }
    };
    let scale: Vec<f64> = (0..rows)
        .map(|i| {
            if i < q0 {
                block_scale(0)
            } else {
                block_scale(1 + (i - q0) / q.max(1))
            }
        })
        .collect();
    let phis = Mat::from_fn(rows, ncols, |i, j| phi[(i, j)] / scale[i]);
    let (u, sigma) = if ncols == 0 {
        (Mat::identity(rows, rows), Vec::new())
    } else {
        left_svd(phis.as_ref())
    };
    // The blocks are scaled to the size of the matrices they came from, so
    // 1 is their natural size: a Φ that is rounding everywhere (σ₁ ~ ε)
    // has no rank, whatever its own σ₁.
    let s1 = sigma.first().copied().unwrap_or(0.0);
    let threshold = rtol * s1.max(1.0);
    let mut rank = sigma.iter().filter(|&&s| s > threshold).count();
    if let Some(w) = want {
        rank = rows.saturating_sub(w);
    }
    // Candidate null vectors, most doubtful (largest σ) first.
    let cands: Vec<Vec<f64>> = (rank..rows)
        .map(|j| {
            let rho: Vec<f64> = (0..rows).map(|i| u[(i, j)] / scale[i]).collect();
            to_r(&rho)
        })
        .collect();
    let near_rank = sigma
        .iter()
        .filter(|&&s| s > super::NEAR_NULL * s1.max(1.0))
        .count()
        .min(rank);
    let near: Vec<Vec<f64>> = (near_rank..rank)
        .map(|j| {
            let rho: Vec<f64> = (0..rows).map(|i| u[(i, j)] / scale[i]).collect();
            to_r(&rho)
        })
        .collect();
    let poles: Vec<f64> = data.iter().map(|d| d.mu).collect();
    basis_of(cands, near, &poles, p, check, sigma, rank, threshold)
}

/// The rows that do not depend on the points: `N_∞` (left nullspace of `D`)
/// and `N_∞ C` for the plant and each constraint piece.
#[derive(Clone, Debug)]
pub struct HeadRows {
    pub n_inf: Mat<f64>,
    pub rows: Vec<Mat<f64>>,
    /// `‖[C C_c …]‖_F`: the size of the rows before `N_∞`.
    pub scale: f64,
}

impl HeadRows {
    /// `N_∞` with the rank of `D` decided at `rtol·σ₁(D)` (`atol` absolute).
    pub fn new(g: &DescriptorSystem, pieces: &[Piece], rtol: f64, atol: f64) -> HeadRows {
        let p = g.noutputs();
        let (u, s) = left_svd(g.d.as_ref());
        let s1 = s.first().copied().unwrap_or(0.0);
        let thr = atol.max(rtol * s1);
        let r = if g.ninputs() == 0 {
            0
        } else {
            s.iter().filter(|&&x| x > thr).count()
        };
        let n_inf = Mat::from_fn(p - r, p, |i, j| u[(j, r + i)]);
        let mut sq = crate::numerics::linalg::norm_fro(g.c.as_ref()).powi(2);
        let mut rows = vec![&n_inf * &g.c];
        for pc in pieces {
            sq += crate::numerics::linalg::norm_fro(pc.c.as_ref()).powi(2);
            rows.push(&n_inf * &pc.c);
        }
        HeadRows {
            n_inf,
            rows,
            scale: sq.sqrt(),
        }
    }
}
