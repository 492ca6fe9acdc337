//! Proper rational left annihilators with prescribed simple poles: for a
//! system `G(λ) = C (λE − A)⁻¹ B + D` (`p × m`) and distinct real points
//! `μ₁ … μ_k`, the space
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
//! Method (the conditions are linear in `(D_Q, R₁, …, R_k)`):
//! 1. With `Xᵢ = C (μᵢE − A)⁻¹`, the resolvent identity gives
//!    `Q(λ) G(λ) = Σᵢ Rᵢ G(μᵢ) / (λ − μᵢ) + W (λE − A)⁻¹ B + D_Q D` with
//!    `W = D_Q C − Σᵢ Rᵢ Xᵢ E`. For a completely controllable realization
//!    (finite and infinite eigenvalues; [`super::gminreal`] gives one) the
//!    three terms vanish separately, so `Q G ≡ 0` exactly when
//!    `Rᵢ G(μᵢ) = 0`, `D_Q D = 0` and `W = 0`.
//! 2. `Rᵢ = ρᵢ Nᵢ` with `Nᵢ` an orthonormal basis of the left nullspace of
//!    `G(μᵢ)` (the `q` smallest left singular vectors, `q = p − rank G` the
//!    normal-rank deficiency, which the caller gives), `D_Q = ρ₀ N_∞` with
//!    `N_∞` the left nullspace of `D`. Then `W = 0` reads `ρ Φ = 0` with
//!    `Φ = [N_∞ C; −N₁X₁E; …; −N_kX_kE]` (`(q₀ + k q) × n`).
//! 3. Rank decision on `Φ` with each block row scaled by the size of the
//!    matrix it came from (`‖C‖`, `‖XᵢE‖`): singular values above
//!    `rtol·max(σ₁, 1)` count. Each left singular vector
//!    taken as null is then checked against `G` itself at the check points
//!    (`‖Q G‖ ≤ 1e-8 ‖Q‖ ‖G‖`): a vector that only looks null (a small
//!    but genuine singular value) is returned to the range. The basis is
//!    returned orthonormal in the coordinates `[D_Q, R₁, …, R_k]` (`(k+1)p`),
//!    which do not depend on the realization of `G`.
//!
//! Extra constraint realizations `(E_c, A_c, C_c)` append columns
//! `[N_∞ C_c; −Nᵢ C_c (μᵢE_c − A_c)⁻¹ E_c]` to `Φ`: the elements of the
//! space then also make `Q(λ) C_c (λE_c − A_c)⁻¹ B_c` pole-free at the
//! eigenvalues of `(A_c, E_c)` for any `B_c` (used to cancel poles of a
//! fault channel on a test frequency).
//!
//! The points `μᵢ` must not be poles of `G` or zeros of `G` (where `G(μᵢ)`
//! loses rank): [`PoleData::new`] refuses them, and callers take the next
//! point of a deterministic sequence.
//! Cost: one real LU of order `n` per point, one SVD of `Φ` per `k`:
//! O(k n³ + (k q)² n).

use super::descriptor::DescriptorSystem;
use super::error::NumError;
use super::linalg::left_svd;
use faer::linalg::solvers::Solve;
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
    fn order(&self) -> usize {
        self.a.nrows()
    }
    /// `C (μE − A)⁻¹ E` (or `None` when `μ` is an eigenvalue).
    fn resolvent_row(&self, mu: f64) -> Option<Mat<f64>> {
        let n = self.order();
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
        let xt = lu.solve(self.c.transpose().to_owned());
        let x = xt.transpose().to_owned();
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
        let mut sq = super::linalg::norm_fro(xe.as_ref()).powi(2);
        let mut rows = vec![-(&n * &xe)];
        for pc in pieces {
            let x = pc.resolvent_row(mu)?;
            sq += super::linalg::norm_fro(x.as_ref()).powi(2);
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

/// `G(μ)` at a real point (`None` at a pole).
pub fn value_at(g: &DescriptorSystem, mu: f64) -> Option<Mat<f64>> {
    let v = g.eval(super::complex::C64::real(mu))?;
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
    /// Singular values of the row-scaled constraint matrix `Φ` (decreasing).
    pub sigma: Vec<f64>,
    /// The rank decided for `Φ`, and the threshold used.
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
    /// `Q(λ)` of basis element `j` at a complex point.
    pub fn eval_basis(&self, j: usize, z: super::complex::C64) -> Vec<super::complex::C64> {
        let v: Vec<f64> = (0..self.basis.nrows())
            .map(|i| self.basis[(i, j)])
            .collect();
        eval_element(&v, &self.poles, self.p, z)
    }
}

/// `Q(λ) = D_Q + Σ Rᵢ/(λ − μᵢ)` for coordinates `v = [D_Q, R₁, …]`.
pub fn eval_element(
    v: &[f64],
    poles: &[f64],
    p: usize,
    z: super::complex::C64,
) -> Vec<super::complex::C64> {
    use super::complex::C64;
    let mut out: Vec<C64> = (0..p).map(|c| C64::real(v[c])).collect();
    for (i, &mu) in poles.iter().enumerate() {
        let w = C64::ONE / (z - C64::real(mu));
        for (c, o) in out.iter_mut().enumerate() {
            *o = *o + w * v[(i + 1) * p + c];
        }
    }
    out
}

/// The space `V_k` for the points of `data` (module docs, steps 2–3).
///
/// `head` holds the left nullspace of `D` and the rows `N_∞ C` of the plant
/// and of each constraint piece; `check` gives the points where every basis
/// vector is tested against `G`; `rtol` sets the rank decision (relative:
/// the rows are built from resolvents and scaled, so an absolute tolerance
/// on the system matrices has no meaning here; it acts in the minimal
/// realization and on `D`).
pub fn annihilators(
    g: &DescriptorSystem,
    head: &HeadRows,
    data: &[PoleData],
    check: &[(super::complex::C64, Vec<Vec<super::complex::C64>>)],
    rtol: f64,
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
    // Candidate null vectors, most doubtful (largest σ) first.
    let cands: Vec<Vec<f64>> = (rank..rows)
        .map(|j| {
            let rho: Vec<f64> = (0..rows).map(|i| u[(i, j)] / scale[i]).collect();
            to_r(&rho)
        })
        .collect();
    let poles: Vec<f64> = data.iter().map(|d| d.mu).collect();
    let decouples = |v: &[f64]| -> bool {
        check.iter().all(|(z, gz)| {
            let qz = eval_element(v, &poles, p, *z);
            let qn = qz.iter().map(|x| x.abs().powi(2)).sum::<f64>().sqrt();
            let gn = gz
                .iter()
                .flatten()
                .map(|x| x.abs().powi(2))
                .sum::<f64>()
                .sqrt();
            let m = gz.first().map_or(0, |r| r.len());
            let worst = (0..m)
                .map(|j| {
                    (0..p)
                        .fold(super::complex::C64::ZERO, |acc, i| acc + qz[i] * gz[i][j])
                        .abs()
                })
                .fold(0.0, f64::max);
            worst <= 1e-8 * qn * gn.max(f64::MIN_POSITIVE)
        })
    };
    let mut kept: Vec<Vec<f64>> = Vec::new();
    let mut doubtful = true;
    for v in cands {
        if doubtful && !decouples(&v) {
            rank += 1;
            continue;
        }
        doubtful = false;
        kept.push(v);
    }
    let basis = orthonormal_columns(&kept, (k + 1) * p);
    Annihilators {
        poles,
        p,
        basis,
        sigma,
        rank,
        threshold,
    }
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
        let mut sq = super::linalg::norm_fro(g.c.as_ref()).powi(2);
        let mut rows = vec![&n_inf * &g.c];
        for pc in pieces {
            sq += super::linalg::norm_fro(pc.c.as_ref()).powi(2);
            rows.push(&n_inf * &pc.c);
        }
        HeadRows {
            n_inf,
            rows,
            scale: sq.sqrt(),
        }
    }
}

/// The normal rank of `G` from its values at the given points (their largest rank).
pub fn normal_rank(g: &DescriptorSystem, points: &[f64], rtol: f64) -> usize {
    points
        .iter()
        .filter_map(|&s| value_at(g, s))
        .map(|m| {
            let sv = super::linalg::singular_values(m.as_ref());
            let s1 = sv.first().copied().unwrap_or(0.0);
            sv.iter().filter(|&&x| x > rtol * s1 && x > 0.0).count()
        })
        .max()
        .unwrap_or(0)
}

/// Truncated power series in `t = λ − p` (complex coefficients).
mod series {
    use crate::numerics::complex::C64;
    pub fn mul(a: &[C64], b: &[C64]) -> Vec<C64> {
        let m = a.len();
        (0..m)
            .map(|t| (0..=t).fold(C64::ZERO, |acc, i| acc + a[i] * b[t - i]))
            .collect()
    }
    /// `x + t` truncated to `m` terms.
    pub fn linear(x: C64, m: usize) -> Vec<C64> {
        (0..m)
            .map(|t| match t {
                0 => x,
                1 => C64::ONE,
                _ => C64::ZERO,
            })
            .collect()
    }
    /// `1/(x + t)` truncated to `m` terms (`x ≠ 0`).
    pub fn inv_linear(x: C64, m: usize) -> Vec<C64> {
        let r = C64::ONE / x;
        let mut out = Vec::with_capacity(m);
        let mut v = r;
        for _ in 0..m {
            out.push(v);
            v = -(v * r);
        }
        out
    }
}

/// The filter `Q_p = N / φ_p` for the element `v = [D_Q, R₁, …, R_k]` of a
/// space with points `mus` (`N = φ_μ Q`, `φ_μ = Π (λ − μᵢ)`) and the target
/// poles `targets` (`k` of them, closed under conjugation, repeats allowed):
/// the same numerator over the requested denominator, a filter of order `k`
/// with exactly those poles.
///
/// Method (confluent partial fractions, no output injection): for each
/// distinct target `p` of multiplicity `m`, the principal part
/// `Σ_{j=1}^m c_j (λ − p)^{−j}` of `N/φ_p` at `p` has `c_j = h_{m−j}`, the
/// Taylor coefficients at `p` of `h = N / Π_{p' ≠ p} (λ − p')^{m'}`; `N`'s
/// Taylor coefficients come from `N = D_Q φ_μ + Σ Rᵢ Π_{l≠i} (λ − μ_l)`,
/// products of linear factors in truncated series arithmetic. Realization:
/// one Jordan block `J_m(p)` per real target (`C = e₁`, `B` rows `c_j`),
/// and for a complex pair the real form of `J_m(p)` with the states
/// interleaved (`[[a, −b], [b, a]]` on the block diagonal, `I₂` above it):
/// `A` is quasi-upper-triangular, so its eigenvalues are exactly the
/// targets. `D = D_Q`. Cost O(k² m) per target.
pub fn realize_with_poles(
    v: &[f64],
    mus: &[f64],
    p: usize,
    targets: &[super::complex::C64],
    ts: Option<f64>,
) -> Result<DescriptorSystem, NumError> {
    use super::complex::C64;
    let k = mus.len();
    if targets.len() != k {
        return Err(NumError::Dimension(format!(
            "{} target poles for a filter of order {k}",
            targets.len()
        )));
    }
    // Distinct targets with multiplicities; complex ones by their upper member.
    let close = |a: C64, b: C64| (a - b).abs() <= 1e-12 * a.abs().max(b.abs()).max(1.0);
    let mut distinct: Vec<(C64, usize)> = Vec::new();
    for &z in targets {
        match distinct.iter_mut().find(|(x, _)| close(*x, z)) {
            Some(e) => e.1 += 1,
            None => distinct.push((z, 1)),
        }
    }
    for &(z, m) in &distinct {
        if z.im != 0.0 {
            let c = C64::new(z.re, -z.im);
            let mc = distinct
                .iter()
                .find(|(x, _)| close(*x, c))
                .map_or(0, |e| e.1);
            if mc != m {
                return Err(NumError::Undefined(format!(
                    "the target poles are not closed under conjugation ({:.4}{:+.4}i)",
                    z.re, z.im
                )));
            }
        }
    }
    let d_q: Vec<f64> = v[..p].to_vec();
    let coeff = |i: usize, c: usize| v[(i + 1) * p + c];
    // Targets equal to the points: the element's own diagonal realization.
    if targets
        .iter()
        .zip(mus)
        .all(|(t, &m)| t.im == 0.0 && t.re == m)
    {
        let mut sys = DescriptorSystem::standard(
            Mat::from_fn(k, k, |i, j| if i == j { mus[i] } else { 0.0 }),
            Mat::from_fn(k, p, coeff),
            Mat::from_fn(1, k, |_, _| 1.0),
            Mat::from_fn(1, p, |_, j| d_q[j]),
        );
        sys.ts = ts;
        sys.output_names = vec!["r".into()];
        return Ok(sys);
    }
    let mut blocks: Vec<(Mat<f64>, Mat<f64>, Mat<f64>)> = Vec::new();
    for &(pz, m) in &distinct {
        if pz.im < 0.0 {
            continue;
        }
        // Taylor series of φ_μ and of each ω_i = Π_{l≠i}(λ − μ_l) at pz.
        let lin: Vec<Vec<C64>> = mus
            .iter()
            .map(|&mu| series::linear(pz - C64::real(mu), m))
            .collect();
        let one: Vec<C64> = (0..m)
            .map(|t| if t == 0 { C64::ONE } else { C64::ZERO })
            .collect();
        let phi = lin.iter().fold(one.clone(), |acc, l| series::mul(&acc, l));
        let omegas: Vec<Vec<C64>> = (0..k)
            .map(|i| {
                lin.iter()
                    .enumerate()
                    .filter(|(l, _)| *l != i)
                    .fold(one.clone(), |acc, (_, l)| series::mul(&acc, l))
            })
            .collect();
        let psi_inv =
            distinct
                .iter()
                .filter(|(x, _)| !close(*x, pz))
                .fold(one.clone(), |acc, &(x, mx)| {
                    let inv = series::inv_linear(pz - x, m);
                    (0..mx).fold(acc, |a, _| series::mul(&a, &inv))
                });
        // c_j per column of Q.
        let cj: Vec<Vec<C64>> = (0..p)
            .map(|c| {
                let n: Vec<C64> = (0..m)
                    .map(|t| {
                        (0..k).fold(phi[t] * d_q[c], |acc, i| acc + omegas[i][t] * coeff(i, c))
                    })
                    .collect();
                let h = series::mul(&n, &psi_inv);
                (1..=m).map(|j| h[m - j]).collect()
            })
            .collect();
        if pz.im == 0.0 {
            let a = Mat::from_fn(m, m, |i, j| {
                if i == j {
                    pz.re
                } else if j == i + 1 {
                    1.0
                } else {
                    0.0
                }
            });
            let b = Mat::from_fn(m, p, |j, c| cj[c][j].re);
            let cm = Mat::from_fn(1, m, |_, j| f64::from(u8::from(j == 0)));
            blocks.push((a, b, cm));
        } else {
            let (ar, bi) = (pz.re, pz.im);
            let a = Mat::from_fn(2 * m, 2 * m, |i, j| {
                let (bi_, bj_) = (i / 2, j / 2);
                let (ri, rj) = (i % 2, j % 2);
                if bi_ == bj_ {
                    match (ri, rj) {
                        (0, 0) | (1, 1) => ar,
                        (0, 1) => -bi,
                        _ => bi,
                    }
                } else if bj_ == bi_ + 1 && ri == rj {
                    1.0
                } else {
                    0.0
                }
            });
            let b = Mat::from_fn(2 * m, p, |i, c| {
                let z = cj[c][i / 2];
                if i % 2 == 0 {
                    z.re
                } else {
                    z.im
                }
            });
            let cm = Mat::from_fn(1, 2 * m, |_, j| if j == 0 { 2.0 } else { 0.0 });
            blocks.push((a, b, cm));
        }
    }
    let n: usize = blocks.iter().map(|b| b.0.nrows()).sum();
    let mut a = Mat::zeros(n, n);
    let mut b = Mat::zeros(n, p);
    let mut c = Mat::zeros(1, n);
    let mut off = 0;
    for (ab, bb, cb) in &blocks {
        let w = ab.nrows();
        a.submatrix_mut(off, off, w, w).copy_from(ab);
        b.submatrix_mut(off, 0, w, p).copy_from(bb);
        c.submatrix_mut(0, off, 1, w).copy_from(cb);
        off += w;
    }
    let d = Mat::from_fn(1, p, |_, j| d_q[j]);
    let mut sys = DescriptorSystem::standard(a, b, c, d);
    sys.ts = ts;
    sys.output_names = vec!["r".into()];
    Ok(sys)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::numerics::complex::C64;
    use crate::numerics::linalg::from_rows;

    /// `G = [1/(s+1); 2/(s+1)]`: the static row `[2, −1]` annihilates it
    /// (ε = 0, one index); `V_k` has dimension `k + 1`.
    #[test]
    fn static_annihilator_and_dimensions() {
        let g = DescriptorSystem::standard(
            from_rows(&[&[-1.0]]),
            from_rows(&[&[1.0]]),
            from_rows(&[&[1.0], &[2.0]]),
            from_rows(&[&[0.0], &[0.0]]),
        );
        let head = HeadRows::new(&g, &[], 1e-12, 0.0);
        let check: Vec<(C64, Vec<Vec<C64>>)> = [0.7, 3.1]
            .iter()
            .map(|&s| (C64::real(s), g.eval(C64::real(s)).unwrap()))
            .collect();
        let mut data = Vec::new();
        for (k, mu) in [-2.0, -5.0, -0.3].iter().enumerate() {
            let space = annihilators(&g, &head, &data, &check, 1e-12);
            assert_eq!(space.dim(), k + 1, "k = {k}: {space:?}");
            data.push(PoleData::new(&g, &[], 1, *mu, 1e-10).unwrap());
        }
        // A pole of G is refused as a point.
        assert!(PoleData::new(&g, &[], 1, -1.0, 1e-10).is_none());
    }
}

#[cfg(test)]
mod realize_tests {
    use super::*;
    use crate::numerics::complex::C64;

    /// `Q = [1, 2] + [3, −1]/(λ + 2) + [0.5, 4]/(λ + 7)` moved to poles
    /// {−1, −1} and to {−1 ± 2i}: `N/φ_p` equals `Q φ_μ/φ_p` at test points.
    #[test]
    fn same_numerator_over_the_target_denominator() {
        let v = [1.0, 2.0, 3.0, -1.0, 0.5, 4.0];
        let mus = [-2.0, -7.0];
        for targets in [
            vec![C64::real(-1.0), C64::real(-1.0)],
            vec![C64::new(-1.0, 2.0), C64::new(-1.0, -2.0)],
            vec![C64::real(-3.0), C64::real(-0.5)],
        ] {
            let f = realize_with_poles(&v, &mus, 2, &targets, None).unwrap();
            assert_eq!(f.order(), 2);
            for z in [C64::new(0.3, 1.1), C64::new(-4.0, 0.5), C64::new(2.0, -3.0)] {
                let q = eval_element(&v, &mus, 2, z);
                let phi_mu = mus.iter().fold(C64::ONE, |a, &m| a * (z - C64::real(m)));
                let phi_p = targets.iter().fold(C64::ONE, |a, &t| a * (z - t));
                let got = f.eval(z).unwrap();
                for c in 0..2 {
                    let want = q[c] * phi_mu / phi_p;
                    assert!(
                        (got[0][c] - want).abs() < 1e-12 * want.abs().max(1.0),
                        "{targets:?} {z:?}"
                    );
                }
            }
        }
    }
}
