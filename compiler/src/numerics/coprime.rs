//! Left coprime factorization with pole assignment: `glcf`.
//!
//! `G = M⁻¹N` with `N = (A + KC, B + KD, C, D)` and `M = (A + KC, K, C, I)`,
//! sharing the state matrix `A + KC`: the output injection `K` moves the
//! poles of `G` that violate the stability requirement (or, on request,
//! every pole) to prescribed locations. Applied to a nullspace basis
//! `[Q R_f]`, `M⁻¹` is the stable, invertible factor that makes the
//! residual filter stable without changing what it decouples.
//!
//! Method (Varga's Schur method, 1981; DescriptorSystems.jl `glcf`, via
//! the dual state-feedback problem on `(Aᵀ, Cᵀ)`):
//! 1. Proper descriptor systems are first brought to standard form ([`super::gss2ss`]).
//! 2. Real Schur form of `Aᵀ`, reordered so the eigenvalues to keep lead.
//! 3. Repeatedly take the trailing 1×1 or 2×2 block, place its eigenvalues
//!    with a minimum-norm feedback acting on that block only (the form stays
//!    quasi-triangular), and swap the placed block up behind the kept ones.
//! 4. A mode that the outputs do not see (an unobservable pole) cannot be
//!    moved: an error names it.
//!
//! Stability region: continuous `Re λ ≤ smarg` (default `−√ε`), discrete
//! `|λ| ≤ smarg` (default `1 − √ε`). Targets: the given poles, in order
//! (real poles for 1×1 blocks, complex pairs or two reals for 2×2 blocks), else
//! the stability degree `sdeg` (default −0.05, discrete 0.95): a real pole goes
//! to `sdeg`, a pair `σ ± iω` to `sdeg ± iω` (discrete: `r e^{±iθ}` to `sdeg e^{±iθ}`).
//! Cost: O(n³).

use super::complex::C64;
use super::descriptor::{DescriptorSystem, InputGroups};
use super::error::NumError;
use super::linalg::{norm1, singular_values};
use super::schur::{
    blocks, eig2, quasi_triangular_eigenvalues, real_schur, reorder, swap_blocks, Eig,
};
use super::tolerances::Tolerances;
use faer::Mat;

/// Options of [`glcf`].
#[derive(Clone, Debug, Default)]
pub struct PoleOptions {
    /// Desired poles (conjugate pairs listed together); used before `sdeg`.
    pub poles: Vec<C64>,
    /// Stability degree for poles not covered by `poles`.
    pub sdeg: Option<f64>,
    /// Stability margin: poles inside the region are kept.
    pub smarg: Option<f64>,
    /// Move every pole, not only those outside the stability region.
    pub assign_all: bool,
}

/// `G = M⁻¹N`.
#[derive(Clone, Debug)]
pub struct LeftCoprime {
    pub n: DescriptorSystem,
    pub m: DescriptorSystem,
    /// The output injection `K` (in the coordinates of the standard form of `G`).
    pub k: Mat<f64>,
    /// The poles of the factors (eigenvalues of `A + KC`).
    pub poles: Vec<C64>,
}

fn is_good(z: C64, discrete: bool, smarg: f64) -> bool {
    if discrete {
        z.abs() <= smarg
    } else {
        z.re <= smarg
    }
}

/// Consumes target poles in order, falling back to the stability degree.
struct Targets {
    poles: Vec<C64>,
    next: usize,
    sdeg: f64,
    discrete: bool,
}

impl Targets {
    fn real(&mut self, _current: f64) -> f64 {
        if let Some(i) = (self.next..self.poles.len()).find(|&i| self.poles[i].im == 0.0) {
            let p = self.poles.remove(i);
            return p.re;
        }
        if self.next < self.poles.len() {
            let p = self.poles.remove(self.next);
            return p.re;
        }
        self.sdeg
    }
    /// Two targets for a 2×2 block whose current eigenvalues are `cur`.
    fn pair(&mut self, cur: C64) -> (C64, C64) {
        if let Some(i) = (self.next..self.poles.len()).find(|&i| self.poles[i].im != 0.0) {
            let p = self.poles.remove(i);
            if let Some(j) = (self.next..self.poles.len()).find(|&j| {
                (self.poles[j] - C64::new(p.re, -p.im)).abs() <= 1e-12 * p.abs().max(1.0)
            }) {
                self.poles.remove(j);
            }
            return (C64::new(p.re, p.im.abs()), C64::new(p.re, -p.im.abs()));
        }
        if self.next < self.poles.len() {
            let a = self.real(0.0);
            let b = self.real(0.0);
            return (C64::real(a), C64::real(b));
        }
        if cur.im == 0.0 {
            return (C64::real(self.sdeg), C64::real(self.sdeg));
        }
        if self.discrete {
            let th = cur.im.atan2(cur.re);
            let z = C64::new(self.sdeg * th.cos(), self.sdeg * th.sin().abs());
            (z, C64::new(z.re, -z.im))
        } else {
            (
                C64::new(self.sdeg, cur.im.abs()),
                C64::new(self.sdeg, -cur.im.abs()),
            )
        }
    }
}

/// State feedback `F` placing the poles of `A + BF` (Schur method, see the
/// module docs). Returns `F` and the closed-loop eigenvalues.
pub fn place(
    a: &Mat<f64>,
    b: &Mat<f64>,
    opts: &PoleOptions,
    discrete: bool,
    tol: &Tolerances,
) -> Result<(Mat<f64>, Vec<C64>), NumError> {
    // `B` scaled to the size of `A` (`A + B F = A + (σB)(F/σ)`): the
    // controllability decision of a block compares its `B` part with
    // `‖A‖`, and must not depend on the units of the inputs (a normalized
    // residual filter's output matrix can be 1e-6 of its state matrix).
    let (na, nb) = (norm1(a.as_ref()), norm1(b.as_ref()));
    if nb > 0.0 && na > 0.0 && (na / nb > 16.0 || nb / na > 16.0) {
        let sigma = na / nb;
        let (f, eig) = place(a, &(b * sigma), opts, discrete, tol)?;
        return Ok((f * sigma, eig));
    }
    let n = a.nrows();
    let m = b.ncols();
    let smarg = opts.smarg.unwrap_or(if discrete {
        1.0 - f64::EPSILON.sqrt()
    } else {
        -f64::EPSILON.sqrt()
    });
    let sdeg = opts.sdeg.unwrap_or(if discrete { 0.95 } else { -0.05 });
    let mut targets = Targets {
        poles: opts.poles.clone(),
        next: 0,
        sdeg,
        discrete,
    };
    let mut f = real_schur(a.as_ref());
    let assign_all = opts.assign_all;
    let ng = reorder(&mut f, 0.0, |e| match e {
        Eig::Finite(z) => !assign_all && is_good(z, discrete, smarg),
        Eig::Infinite => false,
    })
    .map_err(|r| {
        NumError::IllConditioned(format!(
            "Schur reordering rejected a swap ({:e})",
            r.residual
        ))
    })?;
    let mut fb = Mat::<f64>::zeros(m, n);
    let tol_b = tol.threshold(norm1(a.as_ref()).max(norm1(b.as_ref())), (n * n).max(1));
    let mut placed = ng;
    while placed < n {
        let bl = blocks(f.s.as_ref());
        let &(k0, k) = bl.last().expect("blocks remain");
        let bt = f.q.transpose() * b;
        let bk = bt.submatrix(k0, 0, k, m).to_owned();
        let skk = f.s.submatrix(k0, k0, k, k).to_owned();
        let fk = if k == 1 {
            let nb2: f64 = (0..m).map(|j| bk[(0, j)] * bk[(0, j)]).sum();
            let cur = skk[(0, 0)];
            if nb2.sqrt() <= tol_b {
                // An unobservable pole: fine if it already satisfies the requirement.
                if !is_good(C64::real(cur), discrete, smarg) {
                    return Err(uncontrollable(C64::real(cur)));
                }
                Mat::zeros(m, 1)
            } else {
                let target = targets.real(cur);
                Mat::from_fn(m, 1, |j, _| bk[(0, j)] * (target - cur) / nb2)
            }
        } else {
            let (l1, _) = eig2(skk[(0, 0)], skk[(0, 1)], skk[(1, 0)], skk[(1, 1)]);
            // An unobservable pair that already satisfies the requirement stays.
            let pair = p1_p2(&mut targets, l1);
            match place2(&skk, &bk, pair, tol_b) {
                Some(f) => f,
                None if is_good(l1, discrete, smarg) => Mat::zeros(m, 2),
                None => return Err(uncontrollable(l1)),
            }
        };
        // S ← S + B̃ F_k on the last k columns; F ← F + F_k U_kᵀ.
        let upd = &bt * &fk;
        for j in 0..k {
            for i in 0..n {
                f.s[(i, k0 + j)] += upd[(i, j)];
            }
        }
        let uk = f.q.submatrix(0, k0, n, k).to_owned();
        fb += &fk * uk.transpose();
        // Move the placed block up, behind the blocks already placed or kept.
        let sizes: Vec<(usize, usize)> = blocks(f.s.as_ref());
        let mut cur = sizes.len() - 1;
        let first_bad = sizes
            .iter()
            .position(|&(s0, _)| s0 >= placed)
            .unwrap_or(sizes.len());
        // The placed block is the last one; bubble it up to `first_bad`.
        let mut sz = sizes.clone();
        while cur > first_bad {
            let start = sz[cur - 1].0;
            swap_blocks(&mut f, start, sz[cur - 1].1, sz[cur].1).map_err(|r| {
                NumError::IllConditioned(format!(
                    "pole assignment: swap rejected ({:e})",
                    r.residual
                ))
            })?;
            let (p_prev, p_cur) = (sz[cur - 1].1, sz[cur].1);
            sz[cur - 1] = (start, p_cur);
            sz[cur] = (start + p_cur, p_prev);
            cur -= 1;
        }
        placed += k;
    }
    let eig = quasi_triangular_eigenvalues(f.s.as_ref(), None, 0.0)
        .into_iter()
        .filter_map(|e| match e {
            Eig::Finite(z) => Some(z),
            Eig::Infinite => None,
        })
        .collect();
    Ok((fb, eig))
}

fn uncontrollable(z: C64) -> NumError {
    NumError::Undefined(format!(
        "the pole {:.6}{:+.6}i cannot be moved: it is not observable from the outputs (uncontrollable in the dual)",
        z.re, z.im
    ))
}

fn p1_p2(t: &mut Targets, cur: C64) -> (C64, C64) {
    t.pair(cur)
}

/// `F₂` (m × 2) with `eig(S₂ + B₂F₂) = {p1, p2}`.
fn place2(s: &Mat<f64>, b: &Mat<f64>, (p1, p2): (C64, C64), tol: f64) -> Option<Mat<f64>> {
    let m = b.ncols();
    let svd = b.svd().ok()?;
    let sv = singular_values(b.as_ref());
    let (u, v) = (svd.U().to_owned(), svd.V().to_owned());
    let target = if p1.im != 0.0 {
        Mat::from_fn(2, 2, |i, j| match (i, j) {
            (0, 0) | (1, 1) => p1.re,
            (0, 1) => p1.im.abs(),
            _ => -p1.im.abs(),
        })
    } else {
        Mat::from_fn(2, 2, |i, j| {
            if i == j {
                if i == 0 {
                    p1.re
                } else {
                    p2.re
                }
            } else {
                0.0
            }
        })
    };
    if sv.len() >= 2 && sv[1] > tol {
        // Full row rank: F₂ = B₂⁺ (M − S₂).
        let bbt = b * b.transpose();
        let inv = {
            let (a11, a12, a21, a22) = (bbt[(0, 0)], bbt[(0, 1)], bbt[(1, 0)], bbt[(1, 1)]);
            let det = a11 * a22 - a12 * a21;
            Mat::from_fn(2, 2, |i, j| match (i, j) {
                (0, 0) => a22 / det,
                (0, 1) => -a12 / det,
                (1, 0) => -a21 / det,
                _ => a11 / det,
            })
        };
        return Some(b.transpose() * inv * (target - s));
    }
    if sv.first().copied().unwrap_or(0.0) <= tol {
        return None;
    }
    // Rank one: in the coordinates Uᵀ, B₂ = [σ₁ vᵀ; 0].
    let s1 = sv[0];
    let sr = u.transpose() * s * &u;
    let (t, d) = ((p1 + p2).re, (p1 * p2).re);
    let (s11, s12, s21, s22) = (sr[(0, 0)], sr[(0, 1)], sr[(1, 0)], sr[(1, 1)]);
    if s21.abs() <= tol {
        return None;
    }
    let g1 = t - s11 - s22;
    let g2 = ((s11 + g1) * s22 - d) / s21 - s12;
    let row = Mat::from_fn(1, 2, |_, j| if j == 0 { g1 / s1 } else { g2 / s1 });
    let vcol = v.submatrix(0, 0, m, 1).to_owned();
    Some(vcol * row * u.transpose())
}

/// Left coprime factorization `G = M⁻¹N` with the poles assigned (module docs).
pub fn glcf(
    g: &DescriptorSystem,
    opts: &PoleOptions,
    tol: &Tolerances,
) -> Result<LeftCoprime, NumError> {
    let s = super::gss2ss(g, tol)?;
    let discrete = s.ts.is_some();
    let p = s.noutputs();
    // Output injection: K = Fᵀ with F placing eig(Aᵀ + CᵀF).
    let (f, poles) = place(
        &s.a.transpose().to_owned(),
        &s.c.transpose().to_owned(),
        opts,
        discrete,
        tol,
    )?;
    let k = f.transpose().to_owned();
    let a = &s.a + &k * &s.c;
    let nsys = DescriptorSystem {
        e: None,
        a: a.clone(),
        b: &s.b + &k * &s.d,
        c: s.c.clone(),
        d: s.d.clone(),
        ts: s.ts,
        state_names: s.state_names.clone(),
        input_names: s.input_names.clone(),
        output_names: s.output_names.clone(),
        groups: s.groups,
    };
    let msys = DescriptorSystem {
        e: None,
        a,
        b: k.clone(),
        c: s.c.clone(),
        d: Mat::identity(p, p),
        ts: s.ts,
        state_names: s.state_names.clone(),
        input_names: s.output_names.clone(),
        output_names: s.output_names.clone(),
        groups: InputGroups {
            controls: p,
            ..Default::default()
        },
    };
    Ok(LeftCoprime {
        n: nsys,
        m: msys,
        k,
        poles,
    })
}
