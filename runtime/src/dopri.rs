//! Dormand–Prince 5(4): the explicit embedded Runge–Kutta pair of
//! Dormand and Prince (J. Comput. Appl. Math. 6, 1980), seven stages with
//! the last one the next step's first (FSAL), the order-4 companion for
//! the error estimate, Hairer's continuous extension of order 4 and his
//! stiffness test (Hairer, Nørsett and Wanner, *Solving Ordinary
//! Differential Equations I*, 2nd ed., §II.5 and §II.6, code DOPRI5), for
//! non-stiff models: no Jacobian, no linear algebra.
//!
//! The stiffness test: the last two stages are evaluated at points
//! `y₁` and `y₀ + h Σ a₆ⱼ kⱼ` (both at `t + h`), so `h·ρ ≈ h ‖k₇ − k₆‖ /
//! ‖y₁ − y₆‖` estimates the step's reach on the largest eigenvalue; where
//! it stays beyond 3.25 (the pair's stability boundary on the negative
//! real axis) the step size is set by stability, not accuracy.

use crate::ode::{Attempt, Dynamics, Stats};

const C: [f64; 7] = [0.0, 1.0 / 5.0, 3.0 / 10.0, 4.0 / 5.0, 8.0 / 9.0, 1.0, 1.0];
const A: [[f64; 6]; 7] = [
    [0.0; 6],
    [1.0 / 5.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    [3.0 / 40.0, 9.0 / 40.0, 0.0, 0.0, 0.0, 0.0],
    [44.0 / 45.0, -56.0 / 15.0, 32.0 / 9.0, 0.0, 0.0, 0.0],
    [
        19372.0 / 6561.0,
        -25360.0 / 2187.0,
        64448.0 / 6561.0,
        -212.0 / 729.0,
        0.0,
        0.0,
    ],
    [
        9017.0 / 3168.0,
        -355.0 / 33.0,
        46732.0 / 5247.0,
        49.0 / 176.0,
        -5103.0 / 18656.0,
        0.0,
    ],
    [
        35.0 / 384.0,
        0.0,
        500.0 / 1113.0,
        125.0 / 192.0,
        -2187.0 / 6784.0,
        11.0 / 84.0,
    ],
];
/// `b − b̂`: the fifth-order weights (the last row of `A`, then 0) less the
/// fourth-order ones.
const E: [f64; 7] = [
    71.0 / 57600.0,
    0.0,
    -71.0 / 16695.0,
    71.0 / 1920.0,
    -17253.0 / 339200.0,
    22.0 / 525.0,
    -1.0 / 40.0,
];
/// Hairer's dense-output weights.
const D: [f64; 7] = [
    -12715105075.0 / 11282082432.0,
    0.0,
    87487479700.0 / 32700410799.0,
    -10690763975.0 / 1880347072.0,
    701980252875.0 / 199316789632.0,
    -1453857185.0 / 822651844.0,
    69997945.0 / 29380423.0,
];
/// The pair's stability boundary on the negative real axis.
pub const DOPRI_STABILITY: f64 = 3.25;

/// The continuous output of a step: `u(t₀ + θh) = r₁ + θ(r₂ + (1 − θ)(r₃ +
/// θ(r₄ + (1 − θ) r₅)))`, valid on `[t0, t0 + h]`.
#[derive(Clone, Debug, Default)]
pub struct Segment {
    pub t0: f64,
    pub h: f64,
    r: [Vec<f64>; 5],
}

impl Segment {
    pub fn eval(&self, t: f64, out: &mut [f64]) {
        let th = (t - self.t0) / self.h;
        let th1 = 1.0 - th;
        let r = &self.r;
        for (i, o) in out.iter_mut().enumerate() {
            *o = r[0][i] + th * (r[1][i] + th1 * (r[2][i] + th * (r[3][i] + th1 * r[4][i])));
        }
    }

    fn covers(&self, t: f64) -> bool {
        self.h > 0.0 && t >= self.t0 && t <= self.t0 + self.h
    }
}

/// The method's state between steps.
pub struct Dopri {
    n: usize,
    rtol: f64,
    atol: f64,
    k: [Vec<f64>; 7],
    tmp: Vec<f64>,
    /// The result of the last accepted step.
    pub y1: Vec<f64>,
    /// `k₁` of the next step is `k₇` of the last (at `(t_fsal, y)`).
    t_fsal: Option<f64>,
    pub current: Segment,
    pub previous: Segment,
    /// The step up to an event (kept through the steps across it).
    pub held: Segment,
    /// Steps with `h·ρ` beyond the stability boundary, and steps in a row
    /// inside it.
    stiff_run: usize,
    nonstiff_run: usize,
}

impl Dopri {
    pub fn new(n: usize, rtol: f64, atol: f64) -> Dopri {
        let v = || vec![0.0; n];
        Dopri {
            n,
            rtol,
            atol,
            k: std::array::from_fn(|_| v()),
            tmp: v(),
            y1: v(),
            t_fsal: None,
            current: Segment::default(),
            previous: Segment::default(),
            held: Segment::default(),
            stiff_run: 0,
            nonstiff_run: 0,
        }
    }

    /// The trajectory may be discontinuous here: `k₁` is evaluated anew.
    pub fn restart(&mut self) {
        self.t_fsal = None;
    }

    /// The state at `t` on the last two accepted steps.
    pub fn dense(&self, t: f64, out: &mut [f64]) -> bool {
        if self.current.covers(t) {
            self.current.eval(t, out);
            true
        } else if self.previous.covers(t) {
            self.previous.eval(t, out);
            true
        } else if self.held.covers(t) {
            self.held.eval(t, out);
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

    /// One step of `h` from `(t, y)`; `control` false accepts it whatever
    /// its error (a step of event location).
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
        if self.t_fsal != Some(t) {
            sys.rhs(t, y, &mut self.k[0])?;
            stats.rhs += 1;
            self.t_fsal = Some(t);
        }
        for s in 1..7 {
            for i in 0..n {
                let mut acc = 0.0;
                for j in 0..s {
                    acc += A[s][j] * self.k[j][i];
                }
                self.tmp[i] = y[i] + h * acc;
            }
            if s == 6 {
                self.y1.copy_from_slice(&self.tmp);
            }
            let (_, tail) = self.k.split_at_mut(s);
            sys.rhs(t + C[s] * h, &self.tmp, &mut tail[0])?;
        }
        stats.rhs += 6;
        // The argument of k₆, for the stiffness test.
        let mut err = 0.0f64;
        let (mut num, mut den) = (0.0f64, 0.0f64);
        for i in 0..n {
            let mut e = 0.0;
            let mut y6 = y[i];
            for j in 0..7 {
                e += E[j] * self.k[j][i];
            }
            for j in 0..5 {
                y6 += h * A[5][j] * self.k[j][i];
            }
            let sc = self.atol + self.rtol * y[i].abs().max(self.y1[i].abs());
            err += (h * e / sc).powi(2);
            num += (self.k[6][i] - self.k[5][i]).powi(2);
            den += (self.y1[i] - y6).powi(2);
        }
        let err = (err / n.max(1) as f64).sqrt();
        let err = if err.is_finite() { err } else { 1e10 };
        let factor = (0.9 * err.max(1e-10).powf(-0.2)).clamp(0.2, 10.0);
        if err <= 1.0 || !control {
            if !self.y1.iter().all(|v| v.is_finite()) {
                return Err(format!(
                    "the state became non-finite at t = {} s (an unstable model)",
                    t + h
                ));
            }
            if control && den > 0.0 {
                let hrho = h * (num / den).sqrt();
                // Hairer's count: stiff after 15 steps beyond the boundary,
                // forgotten after 6 in a row inside it (the step size
                // oscillates about the boundary where stability sets it).
                if hrho > DOPRI_STABILITY {
                    self.stiff_run += 1;
                    self.nonstiff_run = 0;
                    if self.stiff_run >= crate::ode::STIFF_RUN && hrho > stats.stiffness {
                        stats.stiffness = hrho;
                        stats.stiffness_time = t;
                    }
                } else {
                    self.nonstiff_run += 1;
                    if self.nonstiff_run >= 6 {
                        self.stiff_run = 0;
                    }
                }
            }
            // The continuous output.
            std::mem::swap(&mut self.previous, &mut self.current);
            let seg = &mut self.current;
            seg.t0 = t;
            seg.h = h;
            for r in &mut seg.r {
                r.resize(n, 0.0);
            }
            for i in 0..n {
                let dy = self.y1[i] - y[i];
                let bspl = h * self.k[0][i] - dy;
                seg.r[0][i] = y[i];
                seg.r[1][i] = dy;
                seg.r[2][i] = bspl;
                seg.r[3][i] = dy - h * self.k[6][i] - bspl;
                seg.r[4][i] = h * (0..7).map(|j| D[j] * self.k[j][i]).sum::<f64>();
            }
            // FSAL: k₇ is f(t + h, y₁).
            self.k.swap(0, 6);
            self.t_fsal = Some(t + h);
            Ok(Attempt::Accepted {
                h_next: h * factor,
                err,
            })
        } else {
            Ok(Attempt::Rejected {
                h_next: h * factor.min(1.0),
                newton: false,
            })
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ode::test_systems::Growth;

    /// The tableau's order conditions up to order 5 for the fifth-order
    /// weights and up to 4 for the fourth-order ones (Σb = 1, Σbc = 1/2,
    /// Σbc² = 1/3, Σbc³ = 1/4, Σbc⁴ = 1/5), the rows summing to `c`; at a
    /// fixed step the error falls as h⁵; the continuous output between
    /// steps as h⁴ or faster.
    #[test]
    fn tableau_order_and_continuous_output() {
        for s in 1..7 {
            let row: f64 = A[s].iter().sum();
            assert!((row - C[s]).abs() < 1e-14, "row {s}");
        }
        let b: Vec<f64> = (0..7).map(|j| if j < 6 { A[6][j] } else { 0.0 }).collect();
        let bh: Vec<f64> = (0..7).map(|j| b[j] - E[j]).collect();
        for k in 0..5 {
            let m: f64 = (0..7).map(|j| b[j] * C[j].powi(k)).sum();
            assert!((m - 1.0 / (k + 1) as f64).abs() < 1e-14, "b, c^{k}");
            if k < 4 {
                let m: f64 = (0..7).map(|j| bh[j] * C[j].powi(k)).sum();
                assert!((m - 1.0 / (k + 1) as f64).abs() < 1e-14, "b̂, c^{k}");
            }
        }
        let run = |h: f64| {
            let mut d = Dopri::new(1, 1e-3, 1e-3);
            let mut stats = Stats::default();
            let (mut t, mut y) = (0.0, vec![1.0]);
            let mut dense = 0.0f64;
            for _ in 0..(2.0 / h).round() as usize {
                d.attempt(&mut Growth, t, &y, h, false, &mut stats).unwrap();
                let mut out = [0.0];
                assert!(d.dense(t + 0.4 * h, &mut out));
                dense = dense.max((out[0] - (t + 0.4 * h).sin().exp()).abs());
                t += h;
                y.copy_from_slice(&d.y1);
            }
            ((y[0] - t.sin().exp()).abs(), dense)
        };
        let ((e1, d1), (e2, d2)) = (run(0.1), run(0.05));
        let order = (e1 / e2).log2();
        assert!((order - 5.0).abs() < 0.3, "order {order}");
        assert!((d1 / d2).log2() > 3.7, "dense {d1:e} {d2:e}");
    }
}
