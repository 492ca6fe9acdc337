//! The annihilator space from values of `G` at real sample points (module
//! docs of [`super`]): `Q G` is rational with numerator degree at most
//! `k + n` over a realization of order `n`, so it vanishes identically iff
//! it vanishes at `J ≥ k + n + 1` points. At real points `s_j` (not poles,
//! not among the `μᵢ`): `Σᵢ wᵢ(s_j) vᵢ G(s_j) = 0` with `w₀ = 1`,
//! `wᵢ = 1/(s_j − μᵢ)`. Each point's equations are scaled by
//! `‖G(s_j)‖_F max wᵢ(s_j)` and the unknowns of block `i` by `max_j wᵢ(s_j)`,
//! so every entry is at most 1; singular values above `rtol·σ₁` count.
//! Constraint pieces add `W_c = 0` (see [`super::resolvent`]).
//! Cost: one SVD of a `(J m) × ((k+1) p)` matrix.

use super::{basis_of, Annihilators, Piece};
use crate::numerics::linalg::left_svd;
use faer::Mat;

/// Values of the system to annihilate at real sample points.
#[derive(Clone, Debug)]
pub struct Samples {
    pub points: Vec<f64>,
    pub values: Vec<Mat<f64>>,
}

/// The space `V_k` for the poles `poles` (module docs): the conditions at
/// the first `J` samples (`J` the caller's choice, at least `k + n + 1`),
/// the constraint pieces, the rank decision at `rtol`, and the check of
/// every null vector at `check` (values of the system there).
///
/// `want`: the dimension when it is known (from the minimal indices): the
/// `want` smallest singular directions are the candidates, whatever the
/// threshold says.
#[allow(clippy::too_many_arguments)]
pub fn space(
    samples: &Samples,
    j_points: usize,
    pieces: &[Piece],
    poles: &[f64],
    check: &[super::CheckPoint],
    rtol: f64,
    want: Option<usize>,
) -> Annihilators {
    let k = poles.len();
    let p = samples.values.first().map_or(0, |v| v.nrows());
    let m = samples.values.first().map_or(0, |v| v.ncols());
    let ncols = (k + 1) * p;
    let jn = j_points.min(samples.points.len());
    // Column scale per block: the largest weight over the samples.
    let w = |i: usize, s: f64| -> f64 {
        if i == 0 {
            1.0
        } else {
            1.0 / (s - poles[i - 1])
        }
    };
    let col_scale: Vec<f64> = (0..=k)
        .map(|i| {
            samples.points[..jn]
                .iter()
                .map(|&s| w(i, s).abs())
                .fold(0.0, f64::max)
                .max(f64::MIN_POSITIVE)
        })
        .collect();
    let mut rows: Vec<Vec<f64>> = Vec::new();
    for j in 0..jn {
        let s = samples.points[j];
        let g = &samples.values[j];
        let gn = crate::numerics::linalg::norm_fro(g.as_ref());
        if gn == 0.0 {
            continue;
        }
        let wmax = (0..=k)
            .map(|i| w(i, s).abs() / col_scale[i])
            .fold(0.0, f64::max);
        for c in 0..m {
            let mut row = vec![0.0; ncols];
            for i in 0..=k {
                let wi = w(i, s) / col_scale[i];
                for r in 0..p {
                    row[i * p + r] = wi * g[(r, c)] / (gn * wmax);
                }
            }
            rows.push(row);
        }
    }
    for pc in pieces {
        let nc = pc.a.nrows();
        let cn = crate::numerics::linalg::norm_fro(pc.c.as_ref()).max(f64::MIN_POSITIVE);
        let xs: Vec<Mat<f64>> = poles
            .iter()
            .map(|&mu| pc.resolvent_row(mu).unwrap_or_else(|| Mat::zeros(p, nc)))
            .collect();
        // One scale per equation `D_Q c_t − Σ Rᵢ xᵢ,t = 0` (each block of
        // unknowns scaled by its column scale): scaling its terms apart
        // would be another equation.
        let row_scale = xs
            .iter()
            .map(|x| crate::numerics::linalg::norm_fro(x.as_ref()))
            .fold(cn, f64::max);
        for t in 0..nc {
            let mut row = vec![0.0; ncols];
            for r in 0..p {
                row[r] = pc.c[(r, t)] / (col_scale[0] * row_scale);
            }
            for (i, x) in xs.iter().enumerate() {
                for r in 0..p {
                    row[(i + 1) * p + r] = -x[(r, t)] / (col_scale[i + 1] * row_scale);
                }
            }
            rows.push(row);
        }
    }
    let nr = rows.len();
    let (vmat, sigma) = if nr == 0 || ncols == 0 {
        (Mat::identity(ncols, ncols), Vec::new())
    } else {
        let mm = Mat::from_fn(nr, ncols, |i, j| rows[i][j]);
        // Right singular vectors: the left ones of Mᵀ.
        left_svd(mm.transpose())
    };
    let s1 = sigma.first().copied().unwrap_or(0.0);
    let threshold = rtol * s1;
    let mut rank = sigma.iter().filter(|&&x| x > threshold).count();
    if let Some(w) = want {
        rank = ncols.saturating_sub(w);
    }
    // Candidate null vectors, most doubtful (largest σ) first, unscaled.
    let cands: Vec<Vec<f64>> = (rank..ncols)
        .map(|jj| {
            (0..ncols)
                .map(|ii| vmat[(ii, jj)] / col_scale[ii / p.max(1)])
                .collect()
        })
        .collect();
    let near_rank = sigma
        .iter()
        .filter(|&&x| x > super::NEAR_NULL * s1)
        .count()
        .min(rank);
    let near: Vec<Vec<f64>> = (near_rank..rank)
        .map(|jj| {
            (0..ncols)
                .map(|ii| vmat[(ii, jj)] / col_scale[ii / p.max(1)])
                .collect()
        })
        .collect();
    basis_of(cands, near, poles, p, check, sigma, rank, threshold)
}
