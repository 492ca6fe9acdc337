//! Radau IIA of order 5: the three-stage collocation method at the Radau
//! points, with simplified Newton iterations, Jacobian and factorization
//! reuse, an embedded error estimate and a continuous (collocation)
//! output. The method of Hairer and Wanner, *Solving Ordinary
//! Differential Equations II*, 2nd ed., Springer 1996, §IV.8 (their code
//! RADAU5); the constants are derived here from the Butcher tableau.
//!
//! A step from `(t, y)` of length `h` solves for the stage increments
//! `Z = (z₁, z₂, z₃)`, `zᵢ = Yᵢ − y`:
//!
//! `Z = h (A ⊗ I) F(Z)`,  `Fᵢ = f(t + cᵢ h, y + zᵢ)`,
//!
//! and `y₁ = y + z₃` (stiffly accurate, L-stable). With `T⁻¹A⁻¹T =
//! diag(γ, [α −β; β α])` and `W = (T⁻¹ ⊗ I) Z`, a simplified Newton step
//! with the Jacobian `J` (held over several steps) is one real system
//! `(γ/h − J) ΔW₁ = G₁ − γ/h W₁` and one complex system
//! `((α + iβ)/h − J)(ΔW₂ + iΔW₃) = …` (solved here as its real 2n form),
//! `G = (T⁻¹ ⊗ I) F`. The error estimate is (8.19)–(8.20) of the book:
//! `err = (γ/h − J)⁻¹ (f(t, y) + Σ dᵢ zᵢ / h)`, `d = (−13 − 7√6, −13 + 7√6, −1)/3`
//! (filtered once more through `f` on a first or rejected step).

use crate::compiled::{lu_apply, lu_factor};
use crate::ode::{Attempt, Dynamics, Stats};

/// The most simplified Newton iterations per step.
const MAX_NEWTON: usize = 7;
/// Below this contraction rate the Jacobian is kept for the next step.
const KEEP_JACOBIAN: f64 = 0.1;

/// The method's constants.
#[derive(Clone, Copy, Debug)]
pub struct Tableau {
    pub c: [f64; 3],
    pub a: [[f64; 3]; 3],
    /// Columns: the real eigenvector of `A⁻¹`, then the real and minus the
    /// imaginary part of the eigenvector for `α + iβ`.
    pub t: [[f64; 3]; 3],
    pub ti: [[f64; 3]; 3],
    pub gamma: f64,
    pub alpha: f64,
    pub beta: f64,
    /// The error estimate's weights `d` (to be divided by `h`).
    pub d: [f64; 3],
}

type C = (f64, f64);
fn cmul(a: C, b: C) -> C {
    (a.0 * b.0 - a.1 * b.1, a.0 * b.1 + a.1 * b.0)
}
fn csub(a: C, b: C) -> C {
    (a.0 - b.0, a.1 - b.1)
}

fn inverse3(m: &[[f64; 3]; 3]) -> [[f64; 3]; 3] {
    let cof = |i: usize, j: usize| {
        let (r0, r1) = ((i + 1) % 3, (i + 2) % 3);
        let (c0, c1) = ((j + 1) % 3, (j + 2) % 3);
        m[r0][c0] * m[r1][c1] - m[r0][c1] * m[r1][c0]
    };
    let det = m[0][0] * cof(0, 0) + m[0][1] * cof(0, 1) + m[0][2] * cof(0, 2);
    let mut inv = [[0.0; 3]; 3];
    for (i, row) in inv.iter_mut().enumerate() {
        for (j, v) in row.iter_mut().enumerate() {
            *v = cof(j, i) / det;
        }
    }
    inv
}

impl Tableau {
    pub fn new() -> Tableau {
        let s6 = 6f64.sqrt();
        let c = [(4.0 - s6) / 10.0, (4.0 + s6) / 10.0, 1.0];
        let a = [
            [
                (88.0 - 7.0 * s6) / 360.0,
                (296.0 - 169.0 * s6) / 1800.0,
                (-2.0 + 3.0 * s6) / 225.0,
            ],
            [
                (296.0 + 169.0 * s6) / 1800.0,
                (88.0 + 7.0 * s6) / 360.0,
                (-2.0 - 3.0 * s6) / 225.0,
            ],
            [(16.0 - s6) / 36.0, (16.0 + s6) / 36.0, 1.0 / 9.0],
        ];
        let ainv = inverse3(&a);
        // The eigenvalues of A: one real, a complex pair (closed form).
        let (c81, c9) = (81f64.cbrt(), 9f64.cbrt());
        let u1 = (6.0 + c81 - c9) / 30.0;
        let (ar, ai) = ((12.0 - c81 + c9) / 60.0, (c81 + c9) * 3f64.sqrt() / 60.0);
        let gamma = 1.0 / u1;
        let cno = ar * ar + ai * ai;
        let (alpha, beta) = (ar / cno, ai / cno);
        // Eigenvectors of A⁻¹: the bilinear cross product of two rows of
        // A⁻¹ − λI is orthogonal to both (the matrix has rank 2).
        let null = |lam: C| -> [C; 3] {
            let m = |i: usize, j: usize| -> C {
                let v = (ainv[i][j], 0.0);
                if i == j {
                    csub(v, lam)
                } else {
                    v
                }
            };
            let (r0, r1) = ([m(0, 0), m(0, 1), m(0, 2)], [m(1, 0), m(1, 1), m(1, 2)]);
            [
                csub(cmul(r0[1], r1[2]), cmul(r0[2], r1[1])),
                csub(cmul(r0[2], r1[0]), cmul(r0[0], r1[2])),
                csub(cmul(r0[0], r1[1]), cmul(r0[1], r1[0])),
            ]
        };
        let v1 = null((gamma, 0.0));
        let w = null((alpha, beta));
        let mut t = [[0.0; 3]; 3];
        for i in 0..3 {
            t[i][0] = v1[i].0;
            t[i][1] = w[i].0;
            t[i][2] = -w[i].1;
        }
        let ti = inverse3(&t);
        let d = [
            -(13.0 + 7.0 * s6) / 3.0,
            (-13.0 + 7.0 * s6) / 3.0,
            -1.0 / 3.0,
        ];
        Tableau {
            c,
            a,
            t,
            ti,
            gamma,
            alpha,
            beta,
            d,
        }
    }
}

impl Default for Tableau {
    fn default() -> Self {
        Tableau::new()
    }
}

/// The collocation polynomial of an accepted step: `u(t₀ + s h) = y₀ +
/// s (q₁ + (s − c₁)(q₂ + (s − c₂) q₃))`, the cubic through `(0, y₀)` and
/// `(cᵢ, y₀ + zᵢ)` in Newton form; valid on `[t0, t_end]`.
#[derive(Clone, Debug, Default)]
pub struct Segment {
    pub t0: f64,
    pub h: f64,
    pub t_end: f64,
    y0: Vec<f64>,
    q: [Vec<f64>; 3],
}

impl Segment {
    fn set(&mut self, tab: &Tableau, t0: f64, h: f64, y0: &[f64], z: &[Vec<f64>; 3]) {
        let [c1, c2, _] = tab.c;
        self.t0 = t0;
        self.h = h;
        self.t_end = t0 + h;
        self.y0.clear();
        self.y0.extend_from_slice(y0);
        for q in &mut self.q {
            q.resize(y0.len(), 0.0);
        }
        for i in 0..y0.len() {
            let d01 = z[0][i] / c1;
            let d12 = (z[1][i] - z[0][i]) / (c2 - c1);
            let d23 = (z[2][i] - z[1][i]) / (1.0 - c2);
            let d012 = (d12 - d01) / c2;
            let d123 = (d23 - d12) / (1.0 - c1);
            self.q[0][i] = d01;
            self.q[1][i] = d012;
            self.q[2][i] = d123 - d012;
        }
    }

    /// `u(t)` into `out`.
    pub fn eval(&self, tab: &Tableau, t: f64, out: &mut [f64]) {
        let s = (t - self.t0) / self.h;
        let [c1, c2, _] = tab.c;
        for (i, o) in out.iter_mut().enumerate() {
            *o = self.y0[i]
                + s * (self.q[0][i] + (s - c1) * (self.q[1][i] + (s - c2) * self.q[2][i]));
        }
    }

    fn covers(&self, t: f64) -> bool {
        self.h > 0.0 && t >= self.t0 && t <= self.t_end
    }
}

/// The integrator's state between steps.
pub struct Radau {
    pub tab: Tableau,
    n: usize,
    /// The tolerances of the Newton iteration and the error estimate
    /// (Hairer's transformation of the user's: the estimate is of order 3).
    rtol: f64,
    atol: f64,
    jac: Vec<f64>,
    /// `J` is valid for the next step (else it is evaluated at its start).
    jac_valid: bool,
    /// `J` was evaluated at the current step's start.
    jac_current: bool,
    e1: Vec<f64>,
    piv1: Vec<usize>,
    /// `(α + iβ)/h − J`, factored: real and imaginary parts.
    e2_re: Vec<f64>,
    e2_im: Vec<f64>,
    piv2: Vec<usize>,
    /// The step size the factorizations are for (NaN: stale).
    lu_h: f64,
    z: [Vec<f64>; 3],
    w: [Vec<f64>; 3],
    f: [Vec<f64>; 3],
    f0: Vec<f64>,
    /// The time `f0` was evaluated at (from the integrator's state there;
    /// cleared by [`Radau::restart`], as a breakpoint changes the inputs
    /// at the same time).
    f0_at: Option<f64>,
    tmp: Vec<f64>,
    rhs2: Vec<f64>,
    scal: Vec<f64>,
    cont: Vec<f64>,
    /// The result of the last accepted step.
    pub y1: Vec<f64>,
    faccon: f64,
    theta: f64,
    /// The length and error of the last accepted step (the predictive
    /// step-size controller's memory).
    accepted: Option<(f64, f64)>,
    /// The first step after a start or a discontinuity: no predictor, and
    /// the error estimate is filtered once more.
    first: bool,
    last_rejected: bool,
    /// The polynomial of the last accepted step and of the one before.
    pub current: Segment,
    pub previous: Segment,
    /// The step up to an event (kept through the steps across it).
    pub held: Segment,
    /// Whether the current polynomial may seed the next Newton iteration.
    predictor: bool,
    /// The largest error estimate of an accepted step (in units of the
    /// user's tolerance).
    pub max_error: f64,
}

impl Radau {
    pub fn new(n: usize, rtol: f64, atol: f64) -> Radau {
        let v = || vec![0.0; n];
        let v3 = || [vec![0.0; n], vec![0.0; n], vec![0.0; n]];
        // Hairer's transformation: the user's rtol for the order-5 solution
        // asks this much of the order-3 estimate.
        let expm = 2.0 / 3.0;
        let r = 0.1 * rtol.powf(expm);
        Radau {
            tab: Tableau::new(),
            n,
            rtol: r,
            atol: r * atol / rtol,
            jac: vec![0.0; n * n],
            jac_valid: false,
            jac_current: false,
            e1: vec![0.0; n * n],
            piv1: vec![0; n],
            e2_re: vec![0.0; n * n],
            e2_im: vec![0.0; n * n],
            piv2: vec![0; n],
            lu_h: f64::NAN,
            z: v3(),
            w: v3(),
            f: v3(),
            f0: v(),
            f0_at: None,
            tmp: v(),
            rhs2: vec![0.0; 2 * n],
            scal: v(),
            cont: v(),
            y1: v(),
            faccon: 1.0,
            theta: 1.0,
            accepted: None,
            first: true,
            last_rejected: false,
            current: Segment::default(),
            previous: Segment::default(),
            held: Segment::default(),
            predictor: false,
            max_error: 0.0,
        }
    }

    /// The trajectory is discontinuous here (an input switched, an event):
    /// evaluate `J` anew, start the Newton iteration from zero.
    pub fn restart(&mut self) {
        // Nothing is known of the iteration's contraction across a
        // discontinuity: at least two Newton iterations (a first-iteration
        // test with the old rate would keep the stages' old derivatives).
        self.faccon = 1.0;
        self.f0_at = None;
        self.accepted = None;
        self.jac_valid = false;
        self.predictor = false;
        self.first = true;
    }

    /// The state at `t` on the last two accepted steps' polynomials.
    pub fn dense(&self, t: f64, out: &mut [f64]) -> bool {
        if self.current.covers(t) {
            self.current.eval(&self.tab, t, out);
            true
        } else if self.previous.covers(t) {
            self.previous.eval(&self.tab, t, out);
            true
        } else if self.held.covers(t) {
            self.held.eval(&self.tab, t, out);
            true
        } else {
            false
        }
    }

    /// Keep the last step's polynomial (the old side of an event) through
    /// the steps that follow.
    pub fn hold(&mut self) {
        self.held.clone_from(&self.current);
    }

    fn factor(&mut self, h: f64) -> bool {
        let n = self.n;
        let (g, a, b) = (self.tab.gamma / h, self.tab.alpha / h, self.tab.beta / h);
        for i in 0..n {
            for j in 0..n {
                let jij = self.jac[i * n + j];
                self.e1[i * n + j] = -jij;
                self.e2_re[i * n + j] = -jij;
                self.e2_im[i * n + j] = 0.0;
            }
            self.e1[i * n + i] += g;
            self.e2_re[i * n + i] += a;
            self.e2_im[i * n + i] = b;
        }
        self.lu_h = h;
        lu_factor(&mut self.e1, n, &mut self.piv1)
            && complex_lu_factor(&mut self.e2_re, &mut self.e2_im, n, &mut self.piv2)
    }

    fn norm(&self, v: &[f64]) -> f64 {
        let s: f64 = v
            .iter()
            .zip(&self.scal)
            .map(|(x, s)| (x / s) * (x / s))
            .sum();
        (s / v.len().max(1) as f64).sqrt()
    }

    /// One step of `h` from `(t, y)`; `control` false accepts any step
    /// whose Newton iteration converges (a step across an event).
    /// (Long, about 220 lines: RADAU5's step in its order — the Jacobian and
    /// factorizations when stale, the predictor, the simplified Newton
    /// iteration with its convergence forecast, the error estimate, the
    /// step-size controller and what is kept for the next step — over
    /// shared buffers, as in the book.)
    pub fn attempt<D: Dynamics>(
        &mut self,
        sys: &mut D,
        t: f64,
        y: &[f64],
        h: f64,
        control: bool,
        stats: &mut Stats,
    ) -> Result<Attempt, String> {
        let n = self.n;
        let tab = self.tab;
        for i in 0..n {
            self.scal[i] = self.atol + self.rtol * y[i].abs();
        }
        // f(t, y): once per point (a retry after a rejection, and the
        // trial steps of event location, start from the same one).
        if self.f0_at != Some(t) {
            sys.rhs(t, y, &mut self.f0)?;
            stats.rhs += 1;
            self.f0_at = Some(t);
        }
        if !self.jac_valid {
            sys.jacobian(t, y, &self.f0, &mut self.jac)?;
            stats.jacobians += 1;
            self.jac_valid = true;
            self.jac_current = true;
            self.lu_h = f64::NAN;
        }
        if self.lu_h != h {
            stats.decompositions += 1;
            if !self.factor(h) {
                self.lu_h = f64::NAN;
                return Ok(Attempt::Rejected {
                    h_next: 0.5 * h,
                    newton: true,
                });
            }
        }
        // Starting values: the last step's polynomial extrapolated (not
        // for a step of event location: near a switch the extrapolation
        // may sit on the far side, and a discontinuous right-hand side
        // has a fixed point there too).
        if self.predictor && !self.first && control {
            let mut out = std::mem::take(&mut self.tmp);
            for k in 0..3 {
                self.current.eval(&tab, t + tab.c[k] * h, &mut out);
                for i in 0..n {
                    self.z[k][i] = out[i] - y[i];
                }
            }
            self.tmp = out;
        } else {
            for k in 0..3 {
                self.z[k].fill(0.0);
            }
        }
        for k in 0..3 {
            for i in 0..n {
                self.w[k][i] = (0..3).map(|l| tab.ti[k][l] * self.z[l][i]).sum();
            }
        }
        // The simplified Newton iteration.
        let fnewt = (10.0 * f64::EPSILON / self.rtol).max(0.03f64.min(self.rtol.sqrt()));
        self.faccon = self.faccon.max(f64::EPSILON).powf(0.8);
        self.theta = self.theta.abs();
        let mut dnorm_old = f64::INFINITY;
        let mut converged = false;
        // The step a failed iteration suggests (Hairer's: halve on
        // divergence, shrink by the predicted shortfall otherwise).
        let mut h_fail = 0.5 * h;
        let mut newt = 0;
        let (g, a, b) = (tab.gamma / h, tab.alpha / h, tab.beta / h);
        while newt < MAX_NEWTON {
            for k in 0..3 {
                for i in 0..n {
                    self.tmp[i] = y[i] + self.z[k][i];
                }
                sys.rhs(t + tab.c[k] * h, &self.tmp, &mut self.f[k])?;
            }
            stats.rhs += 3;
            for i in 0..n {
                let gk: [f64; 3] = std::array::from_fn(|k| {
                    tab.ti[k][0] * self.f[0][i]
                        + tab.ti[k][1] * self.f[1][i]
                        + tab.ti[k][2] * self.f[2][i]
                });
                let (w1, w2, w3) = (self.w[0][i], self.w[1][i], self.w[2][i]);
                self.cont[i] = gk[0] - g * w1;
                self.rhs2[i] = gk[1] - (a * w2 - b * w3);
                self.rhs2[n + i] = gk[2] - (b * w2 + a * w3);
            }
            lu_apply(&self.e1, n, &self.piv1, &mut self.cont);
            let (re, im) = self.rhs2.split_at_mut(n);
            complex_lu_apply(&self.e2_re, &self.e2_im, n, &self.piv2, re, im);
            let mut sq = 0.0;
            for i in 0..n {
                let (d1, d2, d3) = (self.cont[i], self.rhs2[i], self.rhs2[n + i]);
                let s = self.scal[i];
                sq += (d1 / s).powi(2) + (d2 / s).powi(2) + (d3 / s).powi(2);
            }
            let dnorm = (sq / (3 * n).max(1) as f64).sqrt();
            if !dnorm.is_finite() {
                break;
            }
            newt += 1;
            if newt > 1 {
                self.theta = dnorm / dnorm_old;
                if self.theta >= 0.99 {
                    break;
                }
                self.faccon = self.theta / (1.0 - self.theta);
                // Would it converge within the iterations left?
                let left = (MAX_NEWTON - newt) as i32;
                let short = self.faccon * dnorm * self.theta.powi(left) / fnewt;
                if short >= 1.0 {
                    let q = short.clamp(1e-4, 20.0);
                    h_fail = 0.8 * q.powf(-1.0 / (4.0 + left as f64)) * h;
                    break;
                }
            }
            dnorm_old = dnorm.max(f64::EPSILON);
            for i in 0..n {
                self.w[0][i] += self.cont[i];
                self.w[1][i] += self.rhs2[i];
                self.w[2][i] += self.rhs2[n + i];
                for k in 0..3 {
                    self.z[k][i] = tab.t[k][0] * self.w[0][i]
                        + tab.t[k][1] * self.w[1][i]
                        + tab.t[k][2] * self.w[2][i];
                }
            }
            if self.faccon * dnorm <= fnewt {
                converged = true;
                break;
            }
        }
        if !converged {
            // A shorter step, with a fresh Jacobian unless it is fresh.
            stats.newton_failures += 1;
            self.last_rejected = true;
            self.jac_valid = self.jac_current;
            return Ok(Attempt::Rejected {
                h_next: h_fail,
                newton: true,
            });
        }
        // The error estimate.
        for i in 0..n {
            self.y1[i] = y[i] + self.z[2][i];
            self.scal[i] = self.atol + self.rtol * y[i].abs().max(self.y1[i].abs());
            let f2 =
                (tab.d[0] * self.z[0][i] + tab.d[1] * self.z[1][i] + tab.d[2] * self.z[2][i]) / h;
            self.rhs2[i] = f2;
            self.cont[i] = self.f0[i] + f2;
        }
        lu_apply(&self.e1, n, &self.piv1, &mut self.cont);
        let mut err = self.norm(&self.cont);
        if err >= 1.0 && (self.first || self.last_rejected) {
            for i in 0..n {
                self.tmp[i] = y[i] + self.cont[i];
            }
            let mut fe = std::mem::take(&mut self.cont);
            sys.rhs(t, &self.tmp, &mut fe)?;
            stats.rhs += 1;
            for i in 0..n {
                fe[i] += self.rhs2[i];
            }
            lu_apply(&self.e1, n, &self.piv1, &mut fe);
            self.cont = fe;
            err = self.norm(&self.cont);
        }
        let err = if err.is_finite() {
            err.max(1e-10)
        } else {
            1e10
        };
        let fac = 0.9f64.min(0.9 * (1 + 2 * MAX_NEWTON) as f64 / (newt + 2 * MAX_NEWTON) as f64);
        let mut quot = (err.powf(0.25) / fac).clamp(1.0 / 8.0, 5.0);
        if err < 1.0 && control {
            // Gustafsson's predictive controller (the book's (8.25)): the
            // step that the last two errors predict, when it is smaller;
            // it damps the grow-reject cycles of the plain controller.
            if let Some((h_acc, err_acc)) = self.accepted.filter(|_| !self.first) {
                let gus = (h_acc / h) * (err * err / err_acc).powf(0.25) / fac;
                quot = quot.max(gus.clamp(1.0 / 8.0, 5.0));
            }
            self.accepted = Some((h, err.max(1e-2)));
        }
        let mut h_next = h / quot;
        if err < 1.0 || !control {
            if !self.y1.iter().all(|v| v.is_finite()) {
                return Err(format!(
                    "the state became non-finite at t = {} s (an unstable model)",
                    t + h
                ));
            }
            if control {
                self.max_error = self.max_error.max(err);
            }
            std::mem::swap(&mut self.previous, &mut self.current);
            self.current.set(&tab, t, h, y, &self.z);
            self.predictor = true;
            self.first = false;
            self.last_rejected = false;
            self.jac_current = false;
            // Keep J while the iteration contracts fast; keep the
            // factorizations while the step would change little.
            self.jac_valid = self.theta <= KEEP_JACOBIAN;
            let ratio = h_next / h;
            if self.jac_valid && (1.0..=1.2).contains(&ratio) {
                h_next = h;
            }
            Ok(Attempt::Accepted { h_next, err })
        } else {
            if self.first {
                h_next = 0.1 * h;
            }
            self.last_rejected = true;
            // Too large an error is not the Jacobian's fault while the
            // Newton iteration contracted fast with it: keep it.
            self.jac_valid = self.jac_current || self.theta <= KEEP_JACOBIAN;
            Ok(Attempt::Rejected {
                h_next,
                newton: false,
            })
        }
    }
}

/// LU with partial pivoting (by modulus) of the complex `n × n` matrix
/// `re + i·im`, row-major, in place; `false` if singular.
fn complex_lu_factor(re: &mut [f64], im: &mut [f64], n: usize, piv: &mut [usize]) -> bool {
    for k in 0..n {
        let mut p = k;
        let mut best = re[k * n + k].hypot(im[k * n + k]);
        for i in k + 1..n {
            let v = re[i * n + k].hypot(im[i * n + k]);
            if v > best {
                best = v;
                p = i;
            }
        }
        piv[k] = p;
        if best == 0.0 || !best.is_finite() {
            return false;
        }
        if p != k {
            for j in 0..n {
                re.swap(k * n + j, p * n + j);
                im.swap(k * n + j, p * n + j);
            }
        }
        let (dr, di) = (re[k * n + k], im[k * n + k]);
        let dd = dr * dr + di * di;
        let (top_re, below_re) = re.split_at_mut((k + 1) * n);
        let (top_im, below_im) = im.split_at_mut((k + 1) * n);
        let (pr, pi) = (
            &top_re[k * n + k + 1..(k + 1) * n],
            &top_im[k * n + k + 1..(k + 1) * n],
        );
        for (row_re, row_im) in below_re
            .chunks_exact_mut(n)
            .zip(below_im.chunks_exact_mut(n))
        {
            // f = row[k] / d
            let (xr, xi) = (row_re[k], row_im[k]);
            let (fr, fi) = ((xr * dr + xi * di) / dd, (xi * dr - xr * di) / dd);
            row_re[k] = fr;
            row_im[k] = fi;
            if fr != 0.0 || fi != 0.0 {
                for (j, (yr, yi)) in row_re[k + 1..]
                    .iter_mut()
                    .zip(&mut row_im[k + 1..])
                    .enumerate()
                {
                    *yr -= fr * pr[j] - fi * pi[j];
                    *yi -= fr * pi[j] + fi * pr[j];
                }
            }
        }
    }
    true
}

/// Solve with [`complex_lu_factor`]'s factors: `b = br + i·bi` in place.
fn complex_lu_apply(
    re: &[f64],
    im: &[f64],
    n: usize,
    piv: &[usize],
    br: &mut [f64],
    bi: &mut [f64],
) {
    for k in 0..n {
        br.swap(k, piv[k]);
        bi.swap(k, piv[k]);
    }
    for i in 0..n {
        let (mut sr, mut si) = (br[i], bi[i]);
        for j in 0..i {
            let (ar, ai) = (re[i * n + j], im[i * n + j]);
            sr -= ar * br[j] - ai * bi[j];
            si -= ar * bi[j] + ai * br[j];
        }
        br[i] = sr;
        bi[i] = si;
    }
    for i in (0..n).rev() {
        let (mut sr, mut si) = (br[i], bi[i]);
        for j in i + 1..n {
            let (ar, ai) = (re[i * n + j], im[i * n + j]);
            sr -= ar * br[j] - ai * bi[j];
            si -= ar * bi[j] + ai * br[j];
        }
        let (dr, di) = (re[i * n + i], im[i * n + i]);
        let dd = dr * dr + di * di;
        br[i] = (sr * dr + si * di) / dd;
        bi[i] = (si * dr - sr * di) / dd;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ode::test_systems::Growth;

    /// At a fixed step the error at the end falls as h⁵ (Radau IIA's
    /// order 2s − 1 = 5): 32 times smaller for half the step; the
    /// collocation polynomial is within h⁴-order of the solution between
    /// the steps' ends.
    #[test]
    fn fixed_steps_have_order_five() {
        let run = |h: f64| {
            let mut r = Radau::new(1, 1e-12, 1e-14);
            let mut stats = Stats::default();
            let (mut t, mut y) = (0.0, vec![1.0]);
            let mut dense_err = 0.0f64;
            let steps = (2.0 / h).round() as usize;
            for _ in 0..steps {
                // A fresh Jacobian each step: the Newton iteration (from
                // zero, as at a fixed step) converges to its tolerance.
                r.restart();
                match r.attempt(&mut Growth, t, &y, h, false, &mut stats).unwrap() {
                    Attempt::Accepted { .. } => {}
                    Attempt::Rejected { .. } => panic!("Newton failed at h = {h}"),
                }
                let mut out = [0.0];
                r.dense(t + 0.3 * h, &mut out);
                dense_err = dense_err.max((out[0] - (t + 0.3 * h).sin().exp()).abs());
                t += h;
                y.copy_from_slice(&r.y1);
            }
            ((y[0] - t.sin().exp()).abs(), dense_err)
        };
        let ((e1, d1), (e2, d2)) = (run(0.1), run(0.05));
        let order = (e1 / e2).log2();
        assert!((order - 5.0).abs() < 0.3, "order {order} ({e1:e}, {e2:e})");
        let dense_order = (d1 / d2).log2();
        assert!(
            dense_order > 3.5,
            "dense order {dense_order} ({d1:e}, {d2:e})"
        );
    }

    /// The complex LU solves `(M + iN) x = b` for a seeded random complex
    /// system: the residual is at rounding (checked in real arithmetic).
    #[test]
    fn complex_lu_solves() {
        let n = 7;
        let mut rng = fdic_compiler::rng::Rng::new(5);
        let m: Vec<f64> = (0..n * n).map(|_| rng.gaussian()).collect();
        let q: Vec<f64> = (0..n * n).map(|_| rng.gaussian()).collect();
        let (br, bi): (Vec<f64>, Vec<f64>) =
            (0..n).map(|_| (rng.gaussian(), rng.gaussian())).unzip();
        let (mut fr, mut fi, mut piv) = (m.clone(), q.clone(), vec![0; n]);
        assert!(complex_lu_factor(&mut fr, &mut fi, n, &mut piv));
        let (mut xr, mut xi) = (br.clone(), bi.clone());
        complex_lu_apply(&fr, &fi, n, &piv, &mut xr, &mut xi);
        for i in 0..n {
            let (mut sr, mut si) = (0.0, 0.0);
            for j in 0..n {
                sr += m[i * n + j] * xr[j] - q[i * n + j] * xi[j];
                si += m[i * n + j] * xi[j] + q[i * n + j] * xr[j];
            }
            assert!((sr - br[i]).abs() < 1e-12 && (si - bi[i]).abs() < 1e-12);
        }
    }

    /// `T⁻¹A⁻¹T = diag(γ, [α −β; β α])`, `T⁻¹T = I`, and the eigenvalues
    /// are those of `A⁻¹` (its trace and determinant).
    #[test]
    fn the_transformation_block_diagonalizes_a_inverse() {
        let tab = Tableau::new();
        let ainv = inverse3(&tab.a);
        let mut m = [[0.0; 3]; 3];
        for (i, row) in m.iter_mut().enumerate() {
            for (j, v) in row.iter_mut().enumerate() {
                *v = (0..3)
                    .map(|k| {
                        (0..3)
                            .map(|l| tab.ti[i][k] * ainv[k][l] * tab.t[l][j])
                            .sum::<f64>()
                    })
                    .sum();
            }
        }
        let want = [
            [tab.gamma, 0.0, 0.0],
            [0.0, tab.alpha, -tab.beta],
            [0.0, tab.beta, tab.alpha],
        ];
        for i in 0..3 {
            for j in 0..3 {
                assert!((m[i][j] - want[i][j]).abs() < 1e-12, "{m:?}");
            }
        }
        let trace = ainv[0][0] + ainv[1][1] + ainv[2][2];
        assert!((trace - (tab.gamma + 2.0 * tab.alpha)).abs() < 1e-12);
        // Radau IIA is a collocation method: Σ_j a_ij c_j^{k−1} = c_i^k / k.
        for i in 0..3 {
            for k in 1..=3 {
                let lhs: f64 = (0..3).map(|j| tab.a[i][j] * tab.c[j].powi(k - 1)).sum();
                assert!((lhs - tab.c[i].powi(k) / k as f64).abs() < 1e-14);
            }
        }
    }
}
