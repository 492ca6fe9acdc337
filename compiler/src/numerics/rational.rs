//! Real polynomials and rational functions in one variable (`s` or `z`),
//! and the realization of a proper transfer-function matrix as a minimal
//! state-space model.

use super::complex::C64;
use super::minreal::minreal;
use super::tolerances::Tolerances;
use faer::Mat;

/// A polynomial with coefficients in increasing powers: `c[0] + c[1] λ + …`.
#[derive(Clone, Debug, PartialEq)]
pub struct Poly(pub Vec<f64>);

impl Poly {
    pub fn constant(c: f64) -> Poly {
        Poly(vec![c]).trimmed()
    }
    pub fn var() -> Poly {
        Poly(vec![0.0, 1.0])
    }
    fn trimmed(mut self) -> Poly {
        while self.0.last() == Some(&0.0) {
            self.0.pop();
        }
        self
    }
    pub fn is_zero(&self) -> bool {
        self.0.is_empty()
    }
    /// Degree; `None` for the zero polynomial.
    pub fn degree(&self) -> Option<usize> {
        self.0.len().checked_sub(1)
    }
    pub fn add(&self, o: &Poly) -> Poly {
        let n = self.0.len().max(o.0.len());
        Poly(
            (0..n)
                .map(|i| self.0.get(i).unwrap_or(&0.0) + o.0.get(i).unwrap_or(&0.0))
                .collect(),
        )
        .trimmed()
    }
    pub fn scale(&self, k: f64) -> Poly {
        Poly(self.0.iter().map(|c| c * k).collect()).trimmed()
    }
    pub fn mul(&self, o: &Poly) -> Poly {
        if self.is_zero() || o.is_zero() {
            return Poly(vec![]);
        }
        let mut r = vec![0.0; self.0.len() + o.0.len() - 1];
        for (i, a) in self.0.iter().enumerate() {
            for (j, b) in o.0.iter().enumerate() {
                r[i + j] += a * b;
            }
        }
        Poly(r).trimmed()
    }
    pub fn eval(&self, x: C64) -> C64 {
        self.0
            .iter()
            .rev()
            .fold(C64::ZERO, |acc, &c| acc * x + C64::real(c))
    }
}

/// `num / den`, with `den` not the zero polynomial.
#[derive(Clone, Debug, PartialEq)]
pub struct Rational {
    pub num: Poly,
    pub den: Poly,
}

impl Rational {
    pub fn constant(c: f64) -> Self {
        Rational {
            num: Poly::constant(c),
            den: Poly::constant(1.0),
        }
    }
    pub fn var() -> Self {
        Rational {
            num: Poly::var(),
            den: Poly::constant(1.0),
        }
    }
    pub fn add(&self, o: &Rational) -> Rational {
        if self.den == o.den {
            return Rational {
                num: self.num.add(&o.num),
                den: self.den.clone(),
            };
        }
        Rational {
            num: self.num.mul(&o.den).add(&o.num.mul(&self.den)),
            den: self.den.mul(&o.den),
        }
    }
    pub fn neg(&self) -> Rational {
        Rational {
            num: self.num.scale(-1.0),
            den: self.den.clone(),
        }
    }
    pub fn mul(&self, o: &Rational) -> Rational {
        Rational {
            num: self.num.mul(&o.num),
            den: self.den.mul(&o.den),
        }
    }
    /// `None` if `o` is zero.
    pub fn div(&self, o: &Rational) -> Option<Rational> {
        if o.num.is_zero() {
            return None;
        }
        Some(Rational {
            num: self.num.mul(&o.den),
            den: self.den.mul(&o.num),
        })
    }
    pub fn powi(&self, k: i32) -> Option<Rational> {
        let base = if k < 0 {
            Rational::constant(1.0).div(self)?
        } else {
            self.clone()
        };
        Some((0..k.unsigned_abs()).fold(Rational::constant(1.0), |acc, _| acc.mul(&base)))
    }
    pub fn is_proper(&self) -> bool {
        self.num.degree().unwrap_or(0) <= self.den.degree().unwrap_or(0)
    }
    pub fn eval(&self, x: C64) -> C64 {
        self.num.eval(x) / self.den.eval(x)
    }
    /// A realization `(A, b, c, d)` of a proper entry: the controllable
    /// canonical form of `G(ω ŝ)`, `ω` the geometric mean of the
    /// denominator's root magnitudes (`|a₀/a_k|^{1/k}`), scaled back
    /// (`A = ω Â`, `c = ω ĉ`). Without the frequency scaling a denominator
    /// with roots at 1000 rad/s has coefficients from 1 to 1e15, and the
    /// staircase of the minimal realization takes the canonical form for
    /// uncontrollable.
    fn realize(&self) -> (Mat<f64>, Mat<f64>, Mat<f64>, f64) {
        let k = self.den.degree().unwrap_or(0);
        let (a0, ak) = (self.den.0[0], self.den.0[k]);
        let w = if k > 0 && a0 != 0.0 && ak != 0.0 {
            let w = (a0 / ak).abs().powf(1.0 / k as f64);
            if w.is_finite() && w > 0.0 {
                w
            } else {
                1.0
            }
        } else {
            1.0
        };
        // G(ω ŝ): coefficient i of a polynomial times ω^i.
        let scaled = |p: &Poly| -> Vec<f64> {
            p.0.iter()
                .enumerate()
                .map(|(i, c)| c * w.powi(i as i32))
                .collect()
        };
        let (den_s, num_s) = (scaled(&self.den), scaled(&self.num));
        let lead = den_s[k];
        let den: Vec<f64> = den_s.iter().map(|c| c / lead).collect();
        let mut num: Vec<f64> = num_s.iter().map(|c| c / lead).collect();
        num.resize(k + 1, 0.0);
        let d = num[k];
        // strictly proper remainder: num − d·den
        let rem: Vec<f64> = (0..k).map(|i| num[i] - d * den[i]).collect();
        let a = Mat::from_fn(k, k, |i, j| {
            if i + 1 < k {
                f64::from(u8::from(j == i + 1))
            } else {
                -den[j]
            }
        });
        let b = Mat::from_fn(k, 1, |i, _| f64::from(u8::from(i + 1 == k)));
        let c = Mat::from_fn(1, k, |_, j| rem[j]);
        // G(s) = Ĝ(s/ω) = ĉ (s/ω − Â)⁻¹ b + d = ω ĉ (s − ω Â)⁻¹ b + d.
        (&a * w, b, &c * w, d)
    }
}

/// A minimal realization `(A, B, C, D)` of a proper `p × m` transfer matrix.
/// Each entry is realized in controllable canonical form, the entries are
/// assembled block-diagonally, and the result is reduced by [`minreal`].
/// `None` when a coefficient is not finite, or the realization of an entry
/// overflows (coefficients spanning more than the floating-point range).
pub fn realize_matrix(
    g: &[Vec<Rational>],
    tol: &Tolerances,
) -> Option<(Mat<f64>, Mat<f64>, Mat<f64>, Mat<f64>)> {
    if g.iter()
        .flatten()
        .any(|q| q.num.0.iter().chain(&q.den.0).any(|c| !c.is_finite()))
    {
        return None;
    }
    let p = g.len();
    let m = g.first().map_or(0, |r| r.len());
    let parts: Vec<(usize, usize, (Mat<f64>, Mat<f64>, Mat<f64>, f64))> = (0..p)
        .flat_map(|i| (0..m).map(move |j| (i, j)))
        .map(|(i, j)| (i, j, g[i][j].realize()))
        .collect();
    let n: usize = parts.iter().map(|(_, _, r)| r.0.nrows()).sum();
    let mut a = Mat::zeros(n, n);
    let mut b = Mat::zeros(n, m);
    let mut c = Mat::zeros(p, n);
    let mut d = Mat::zeros(p, m);
    let mut off = 0;
    for (i, j, (ae, be, ce, de)) in &parts {
        let k = ae.nrows();
        a.submatrix_mut(off, off, k, k).copy_from(ae);
        b.submatrix_mut(off, *j, k, 1).copy_from(be);
        c.submatrix_mut(*i, off, 1, k).copy_from(ce);
        d[(*i, *j)] = *de;
        off += k;
    }
    let finite =
        |m: &Mat<f64>| (0..m.nrows()).all(|i| (0..m.ncols()).all(|j| m[(i, j)].is_finite()));
    if !(finite(&a) && finite(&b) && finite(&c) && finite(&d)) {
        return None;
    }
    let (ar, br, cr) = minreal(&a, &b, &c, tol);
    Some((ar, br, cr, d))
}

/// The largest relative difference, over a few points on the imaginary
/// axis (real points near 0 in discrete use as well), between `g` and its
/// realization `(A, B, C, D)`, with the point: how well the realization
/// reproduces the transfer matrix (entries compared at the size of `g`'s
/// largest entry there).
pub fn realization_error(
    g: &[Vec<Rational>],
    (a, b, c, d): (&Mat<f64>, &Mat<f64>, &Mat<f64>, &Mat<f64>),
    points: &[C64],
) -> (f64, C64) {
    let sys =
        super::descriptor::DescriptorSystem::standard(a.clone(), b.clone(), c.clone(), d.clone());
    let mut worst = (0.0, C64::ZERO);
    for &z in points {
        let exact: Vec<Vec<C64>> = g
            .iter()
            .map(|r| r.iter().map(|q| q.eval(z)).collect())
            .collect();
        let size = exact.iter().flatten().map(|x| x.abs()).fold(0.0, f64::max);
        // A pole of g or of the realization at the point: no comparison there.
        let (true, Some(real)) = (size.is_finite(), sys.eval(z)) else {
            continue;
        };
        for (er, rr) in exact.iter().zip(&real) {
            for (e, v) in er.iter().zip(rr) {
                let err = (*v - *e).abs() / size.max(f64::MIN_POSITIVE);
                if err > worst.0 || !err.is_finite() {
                    worst = (if err.is_finite() { err } else { f64::INFINITY }, z);
                }
            }
        }
    }
    worst
}
