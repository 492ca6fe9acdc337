//! Time integration with event location.
//!
//! Two methods:
//! - fixed-step classical Runge–Kutta (RK4), what embedded engineers check
//!   against;
//! - an adaptive, L-stable linearly implicit Rosenbrock method of order 2
//!   with an embedded order-3 error estimate (Shampine and Reichelt, "The
//!   MATLAB ODE suite", SIAM J. Sci. Comput. 18(1), 1997: `ode23s`), for
//!   stiff models such as the drivetrain with modes up to tens of kHz. It
//!   uses the system's state Jacobian and a difference quotient in time.
//!
//! Both stop exactly at the stop points the caller gives (samples, input
//! discontinuities) and locate the zero crossings of the system's switching
//! functions to within [`EventTolerance`] by the Illinois variant of regula
//! falsi over the step length, restarting the step there.

/// A continuous-time system `ẋ = f(t, x)` with switching functions.
pub trait Dynamics {
    fn dim(&self) -> usize;
    fn nswitch(&self) -> usize {
        0
    }
    fn rhs(&mut self, t: f64, x: &[f64], dx: &mut [f64]) -> Result<(), String>;
    /// `∂f/∂x` row-major; the default is forward differences.
    fn jacobian(&mut self, t: f64, x: &[f64], fx: &[f64], jac: &mut [f64]) -> Result<(), String> {
        let n = self.dim();
        let mut xp = x.to_vec();
        let mut fp = vec![0.0; n];
        for j in 0..n {
            let h = f64::EPSILON.sqrt() * x[j].abs().max(1e-6);
            xp[j] = x[j] + h;
            self.rhs(t, &xp, &mut fp)?;
            xp[j] = x[j];
            for i in 0..n {
                jac[i * n + j] = (fp[i] - fx[i]) / h;
            }
        }
        Ok(())
    }
    fn switches(&mut self, _t: f64, _x: &[f64], _s: &mut [f64]) -> Result<(), String> {
        Ok(())
    }
}

/// The integration method.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Method {
    Rk4 { step: f64 },
    Rosenbrock { rtol: f64, atol: f64, max_step: f64 },
}

impl Method {
    pub fn describe(&self) -> String {
        use fdic_compiler::pipeline::fmt_num;
        match *self {
            Method::Rk4 { step } => format!("fixed-step RK4, step {} s", fmt_num(step)),
            Method::Rosenbrock {
                rtol,
                atol,
                max_step,
            } => format!(
                "adaptive Rosenbrock 2(3) (L-stable), rtol {}, atol {}, max step {} s",
                fmt_num(rtol),
                fmt_num(atol),
                fmt_num(max_step)
            ),
        }
    }
}

/// How precisely event times are located (seconds).
pub type EventTolerance = f64;
/// The default event-time tolerance.
pub const DEFAULT_EVENT_TOLERANCE: EventTolerance = 1e-10;

/// Counters of one integration.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Stats {
    pub steps: usize,
    pub rejected: usize,
    pub rhs: usize,
    pub jacobians: usize,
    pub events: usize,
    /// Sign changes of a switching function stepped over without being
    /// located (they came within the chatter window of its last event),
    /// from well off zero to well off zero on the other side (a crossing,
    /// not the hovering of a sliding surface).
    pub chattering: usize,
}

impl Stats {
    /// What the counters say about the accuracy of the run, for a reader:
    /// switching stepped over (chattering), or a step size that kept
    /// collapsing (the right-hand side is discontinuous or far stiffer
    /// somewhere no switching function sees).
    pub fn warnings(&self) -> Vec<String> {
        let mut w = Vec::new();
        // A few stepped-over crossings are the chatter window doing its job
        // (stick-slip friction at a reversal); many mean the switching is
        // not resolved at all.
        if self.chattering >= 100 && 10 * self.chattering >= self.events {
            w.push(format!(
                "{} sign change(s) of switching functions came within the chatter window of the last event and were stepped over, not located: where the model switches that fast, the trajectory is not resolved (a smaller step or `max_step`, or smooth the switching term)",
                self.chattering
            ));
        }
        if self.rejected > 100 && 2 * self.rejected > self.steps {
            w.push(format!(
                "the adaptive step was rejected {} times for {} accepted steps: the right-hand side is likely discontinuous (or switches very fast) where no switching function sees it, and the result there is uncertain (check with a fixed small step)",
                self.rejected, self.steps
            ));
        }
        w
    }
}

/// An integrator at a time and state.
pub struct Integrator {
    pub method: Method,
    /// The start time (the origin of the fixed-step grid).
    pub t0: f64,
    pub t: f64,
    pub x: Vec<f64>,
    pub stats: Stats,
    pub event_tolerance: EventTolerance,
    /// Times of the located events.
    pub event_times: Vec<f64>,
    /// A switching function that crossed less than this long ago crosses
    /// again without being located (chattering on a sliding surface would
    /// otherwise cost a location every step). RK4: ten steps; Rosenbrock: 10 µs.
    pub chatter_window: f64,
    last_event: Vec<f64>,
    /// The most steps (accepted, rejected, event location) this integrator
    /// takes before it stops with an error.
    pub step_budget: usize,
    /// The largest magnitude each switching function has had.
    s_scale: Vec<f64>,
    /// The next step size of the adaptive method.
    h: f64,
    s_old: Vec<f64>,
    s_new: Vec<f64>,
    buf: Buffers,
}

#[derive(Default)]
struct Buffers {
    k1: Vec<f64>,
    k2: Vec<f64>,
    k3: Vec<f64>,
    k4: Vec<f64>,
    tmp: Vec<f64>,
    f0: Vec<f64>,
    f1: Vec<f64>,
    ft: Vec<f64>,
    jac: Vec<f64>,
    w: Vec<f64>,
    piv: Vec<usize>,
    xn: Vec<f64>,
    err: Vec<f64>,
}

impl Integrator {
    pub fn new(method: Method, t0: f64, x0: &[f64], nswitch: usize) -> Integrator {
        let n = x0.len();
        let v = || vec![0.0; n];
        let h = match method {
            Method::Rk4 { step } => step,
            Method::Rosenbrock { max_step, .. } => max_step.min(1e-6),
        };
        Integrator {
            method,
            t0,
            t: t0,
            x: x0.to_vec(),
            stats: Stats::default(),
            event_tolerance: DEFAULT_EVENT_TOLERANCE,
            event_times: Vec::new(),
            chatter_window: match method {
                Method::Rk4 { step } => 10.0 * step,
                Method::Rosenbrock { .. } => 1e-5,
            },
            last_event: vec![f64::NEG_INFINITY; nswitch],
            step_budget: usize::MAX,
            s_scale: vec![0.0; nswitch],
            h,
            s_old: vec![0.0; nswitch],
            s_new: vec![0.0; nswitch],
            buf: Buffers {
                k1: v(),
                k2: v(),
                k3: v(),
                k4: v(),
                tmp: v(),
                f0: v(),
                f1: v(),
                ft: v(),
                jac: vec![0.0; n * n],
                w: vec![0.0; n * n],
                piv: vec![0; n],
                xn: v(),
                err: v(),
            },
        }
    }

    /// Integrate to exactly `t_end`, locating events on the way.
    pub fn advance<D: Dynamics>(&mut self, sys: &mut D, t_end: f64) -> Result<(), String> {
        if sys.nswitch() > 0 {
            sys.switches(self.t, &self.x, &mut self.s_old)?;
        }
        while self.t < t_end {
            let spent = self.stats.steps + self.stats.rejected;
            if spent >= self.step_budget {
                return Err(format!(
                    "the integrator took {spent} steps ({} rejected, {} events) by t = {:e} s, the step budget of a run\n  help: a larger step or looser tolerances; a right-hand side that switches very fast makes every step small",
                    self.stats.rejected, self.stats.events, self.t
                ));
            }
            let remaining = t_end - self.t;
            let h = match self.method {
                Method::Rk4 { step } => {
                    // To the next point of the grid t0 + k·step (back onto
                    // it after a stop point or an event).
                    let k = ((self.t - self.t0) / step + 1e-9).floor() + 1.0;
                    (self.t0 + k * step - self.t).min(remaining)
                }
                Method::Rosenbrock { max_step, .. } => self.h.min(max_step).min(remaining),
            };
            let h = if remaining - h < 1e-12 * t_end.abs().max(1.0) {
                remaining
            } else {
                h
            };
            let h_taken = self.step(sys, h)?;
            let t_new = self.t + h_taken;
            if sys.nswitch() > 0 {
                sys.switches(t_new, &self.buf.xn, &mut self.s_new)?;
                let fresh = (0..self.s_old.len()).any(|i| {
                    sign_changed(self.s_old[i], self.s_new[i])
                        && self.t - self.last_event[i] > self.chatter_window
                });
                for i in 0..self.s_new.len() {
                    self.s_scale[i] = self.s_scale[i].max(self.s_new[i].abs());
                }
                if !fresh {
                    // A crossing from well off zero to well off zero (not a
                    // sliding surface, where the function hovers at zero).
                    self.stats.chattering += (0..self.s_old.len())
                        .filter(|&i| {
                            sign_changed(self.s_old[i], self.s_new[i])
                                && self.s_old[i].abs().min(self.s_new[i].abs())
                                    > 1e-2 * self.s_scale[i]
                        })
                        .count();
                }
                if fresh {
                    self.locate(sys, h_taken)?;
                    continue;
                }
                std::mem::swap(&mut self.s_old, &mut self.s_new);
            }
            self.t = if h_taken == remaining { t_end } else { t_new };
            std::mem::swap(&mut self.x, &mut self.buf.xn);
            self.stats.steps += 1;
        }
        Ok(())
    }

    /// A zero crossing lies in `(t, t + h)`: find it by regula falsi
    /// (Illinois) on the step length and stop just past it.
    fn locate<D: Dynamics>(&mut self, sys: &mut D, h: f64) -> Result<(), String> {
        let (mut lo, mut hi) = (0.0f64, h);
        // The switching function that crossed first, by linear interpolation.
        let (t, last, window) = (self.t, self.last_event.clone(), self.chatter_window);
        let pick = |s0: &[f64], s1: &[f64]| -> usize {
            let mut best = (f64::INFINITY, 0);
            for i in 0..s0.len() {
                if sign_changed(s0[i], s1[i]) && t - last[i] > window {
                    let th = s0[i] / (s0[i] - s1[i]);
                    if th < best.0 {
                        best = (th, i);
                    }
                }
            }
            best.1
        };
        let i = pick(&self.s_old, &self.s_new);
        let (mut g_lo, mut g_hi) = (self.s_old[i], self.s_new[i]);
        let mut side = 0i32;
        let mut s = vec![0.0; self.s_old.len()];
        let mut iterations = 0;
        while hi - lo > self.event_tolerance && iterations < 100 {
            iterations += 1;
            let mut mid = if g_hi != g_lo {
                lo + (hi - lo) * g_lo / (g_lo - g_hi)
            } else {
                0.5 * (lo + hi)
            };
            if !(mid > lo && mid < hi) {
                mid = 0.5 * (lo + hi);
            }
            self.fixed_step(sys, mid)?;
            sys.switches(self.t + mid, &self.buf.xn, &mut s)?;
            let any =
                (0..s.len()).any(|k| sign_changed(self.s_old[k], s[k]) && t - last[k] > window);
            if any {
                hi = mid;
                g_hi = s[i];
                if side == -1 {
                    g_lo *= 0.5;
                }
                side = -1;
            } else {
                lo = mid;
                g_lo = s[i];
                if side == 1 {
                    g_hi *= 0.5;
                }
                side = 1;
            }
        }
        // Up to the crossing on the old side (every stage of this step sees
        // the old piece), then across it in a step of at most the
        // tolerance: the stages of a step ending on the far side would mix
        // the two pieces, an error of the step times the jump.
        if lo > 0.0 {
            self.fixed_step(sys, lo)?;
            self.t += lo;
            std::mem::swap(&mut self.x, &mut self.buf.xn);
            self.stats.steps += 1;
        }
        self.fixed_step(sys, hi - lo)?;
        sys.switches(self.t + (hi - lo), &self.buf.xn, &mut self.s_old)?;
        self.t += hi - lo;
        std::mem::swap(&mut self.x, &mut self.buf.xn);
        self.stats.steps += 1;
        self.stats.events += 1;
        self.event_times.push(self.t);
        self.last_event[i] = self.t;
        if let Method::Rosenbrock { max_step, .. } = self.method {
            // Restart cautiously after the switch.
            self.h = (self.h * 0.5).min(max_step).max(1e-9);
        }
        Ok(())
    }

    /// One accepted step from `(t, x)` into `buf.xn`; returns the step
    /// length taken (shorter than `h` for a rejected adaptive step).
    fn step<D: Dynamics>(&mut self, sys: &mut D, h: f64) -> Result<f64, String> {
        match self.method {
            Method::Rk4 { .. } => {
                self.rk4(sys, h)?;
                Ok(h)
            }
            Method::Rosenbrock { rtol, atol, .. } => {
                let mut h = h;
                loop {
                    let err = self.rosenbrock(sys, h, Some((rtol, atol)))?;
                    let factor = if err == 0.0 {
                        5.0
                    } else {
                        (0.8 * err.powf(-1.0 / 3.0)).clamp(0.2, 5.0)
                    };
                    if err <= 1.0 {
                        self.h = h * factor;
                        return Ok(h);
                    }
                    self.stats.rejected += 1;
                    h *= factor.min(0.5);
                    if h < 1e-14 * self.t.abs().max(1.0) {
                        return Err(format!(
                            "the step size fell below {h:.1e} s at t = {} s (the model may be discontinuous there)",
                            self.t
                        ));
                    }
                }
            }
        }
    }

    /// A step of exactly `h` (no error control), for event location.
    fn fixed_step<D: Dynamics>(&mut self, sys: &mut D, h: f64) -> Result<(), String> {
        match self.method {
            Method::Rk4 { .. } => self.rk4(sys, h),
            Method::Rosenbrock { .. } => self.rosenbrock(sys, h, None).map(|_| ()),
        }
    }

    fn rk4<D: Dynamics>(&mut self, sys: &mut D, h: f64) -> Result<(), String> {
        let n = self.x.len();
        let b = &mut self.buf;
        let (t, x) = (self.t, &self.x);
        sys.rhs(t, x, &mut b.k1)?;
        for i in 0..n {
            b.tmp[i] = x[i] + 0.5 * h * b.k1[i];
        }
        sys.rhs(t + 0.5 * h, &b.tmp, &mut b.k2)?;
        for i in 0..n {
            b.tmp[i] = x[i] + 0.5 * h * b.k2[i];
        }
        sys.rhs(t + 0.5 * h, &b.tmp, &mut b.k3)?;
        for i in 0..n {
            b.tmp[i] = x[i] + h * b.k3[i];
        }
        sys.rhs(t + h, &b.tmp, &mut b.k4)?;
        for i in 0..n {
            b.xn[i] = x[i] + h / 6.0 * (b.k1[i] + 2.0 * b.k2[i] + 2.0 * b.k3[i] + b.k4[i]);
        }
        self.stats.rhs += 4;
        check_finite(&b.xn, t + h)
    }

    /// One Rosenbrock 2(3) step of `h` into `buf.xn`; returns the weighted
    /// error norm (0 without tolerances).
    fn rosenbrock<D: Dynamics>(
        &mut self,
        sys: &mut D,
        h: f64,
        tol: Option<(f64, f64)>,
    ) -> Result<f64, String> {
        let n = self.x.len();
        let d = 1.0 / (2.0 + std::f64::consts::SQRT_2);
        let e32 = 6.0 + std::f64::consts::SQRT_2;
        let (t, x) = (self.t, &self.x);
        let b = &mut self.buf;
        sys.rhs(t, x, &mut b.f0)?;
        sys.jacobian(t, x, &b.f0, &mut b.jac)?;
        let dt = f64::EPSILON.sqrt() * t.abs().max(1e-3);
        sys.rhs(t + dt, x, &mut b.ft)?;
        self.stats.rhs += 2;
        self.stats.jacobians += 1;
        for i in 0..n {
            b.ft[i] = (b.ft[i] - b.f0[i]) / dt;
        }
        // W = I − h·d·J
        for i in 0..n {
            for j in 0..n {
                b.w[i * n + j] = -h * d * b.jac[i * n + j];
            }
            b.w[i * n + i] += 1.0;
        }
        if !crate::compiled::lu_factor(&mut b.w, n, &mut b.piv) {
            return Err(format!(
                "the Rosenbrock iteration matrix is singular at t = {t} s"
            ));
        }
        for i in 0..n {
            b.k1[i] = b.f0[i] + h * d * b.ft[i];
        }
        crate::compiled::lu_apply(&b.w, n, &b.piv, &mut b.k1);
        for i in 0..n {
            b.tmp[i] = x[i] + 0.5 * h * b.k1[i];
        }
        sys.rhs(t + 0.5 * h, &b.tmp, &mut b.f1)?;
        for i in 0..n {
            b.k2[i] = b.f1[i] - b.k1[i];
        }
        crate::compiled::lu_apply(&b.w, n, &b.piv, &mut b.k2);
        for i in 0..n {
            b.k2[i] += b.k1[i];
            b.xn[i] = x[i] + h * b.k2[i];
        }
        self.stats.rhs += 1;
        check_finite(&b.xn, t + h)?;
        let Some((rtol, atol)) = tol else {
            return Ok(0.0);
        };
        sys.rhs(t + h, &b.xn, &mut b.k4)?;
        self.stats.rhs += 1;
        for i in 0..n {
            b.k3[i] =
                b.k4[i] - e32 * (b.k2[i] - b.f1[i]) - 2.0 * (b.k1[i] - b.f0[i]) + h * d * b.ft[i];
        }
        crate::compiled::lu_apply(&b.w, n, &b.piv, &mut b.k3);
        let mut err = 0.0f64;
        for i in 0..n {
            b.err[i] = h / 6.0 * (b.k1[i] - 2.0 * b.k2[i] + b.k3[i]);
            let scale = atol + rtol * x[i].abs().max(b.xn[i].abs());
            err = err.max(b.err[i].abs() / scale);
        }
        Ok(if err.is_finite() { err } else { f64::INFINITY })
    }
}

fn check_finite(x: &[f64], t: f64) -> Result<(), String> {
    if x.iter().all(|v| v.is_finite()) {
        Ok(())
    } else {
        Err(format!(
            "the state became non-finite at t = {t} s (an unstable model, or a step too large for it)"
        ))
    }
}

fn sign_changed(a: f64, b: f64) -> bool {
    (a < 0.0 && b >= 0.0) || (a > 0.0 && b <= 0.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// ẋ = −x + sin t with x(0) = 1: x = 1.5 e^{−t} + (sin t − cos t)/2.
    struct Smooth;
    impl Dynamics for Smooth {
        fn dim(&self) -> usize {
            1
        }
        fn rhs(&mut self, t: f64, x: &[f64], dx: &mut [f64]) -> Result<(), String> {
            dx[0] = -x[0] + t.sin();
            Ok(())
        }
    }
    fn exact(t: f64) -> f64 {
        1.5 * (-t).exp() + 0.5 * (t.sin() - t.cos())
    }

    /// ẋ = cos(t)·x, x(0) = 1: x = exp(sin t).
    struct Growth;
    impl Dynamics for Growth {
        fn dim(&self) -> usize {
            1
        }
        fn rhs(&mut self, t: f64, x: &[f64], dx: &mut [f64]) -> Result<(), String> {
            dx[0] = t.cos() * x[0];
            Ok(())
        }
    }

    /// RK4's global error falls as h⁴: the order measured between h = 0.05
    /// and 0.025 is 4 within 0.1 (16.1 times smaller).
    #[test]
    fn rk4_convergence_order() {
        let err = |h: f64| {
            let mut it = Integrator::new(Method::Rk4 { step: h }, 0.0, &[1.0], 0);
            it.advance(&mut Growth, 2.0).unwrap();
            assert_eq!(it.stats.steps, (2.0 / h).round() as usize);
            (it.x[0] - 2f64.sin().exp()).abs()
        };
        let (e1, e2) = (err(0.05), err(0.025));
        let order = (e1 / e2).log2();
        assert!((order - 4.0).abs() < 0.1, "order {order}");
    }

    /// The Rosenbrock method meets its tolerance on the smooth problem and on
    /// a stiff one (λ = −1e6) without tiny steps.
    #[test]
    fn rosenbrock_accuracy_and_stiffness() {
        let mut it = Integrator::new(
            Method::Rosenbrock {
                rtol: 1e-8,
                atol: 1e-10,
                max_step: 0.1,
            },
            0.0,
            &[1.0],
            0,
        );
        it.advance(&mut Smooth, 2.0).unwrap();
        assert!((it.x[0] - exact(2.0)).abs() < 1e-6);

        struct Stiff;
        impl Dynamics for Stiff {
            fn dim(&self) -> usize {
                1
            }
            fn rhs(&mut self, t: f64, x: &[f64], dx: &mut [f64]) -> Result<(), String> {
                dx[0] = -1e6 * (x[0] - t.cos());
                Ok(())
            }
        }
        let mut it = Integrator::new(
            Method::Rosenbrock {
                rtol: 1e-6,
                atol: 1e-9,
                max_step: 0.1,
            },
            0.0,
            &[0.0],
            0,
        );
        it.advance(&mut Stiff, 1.0).unwrap();
        assert!((it.x[0] - 1f64.cos()).abs() < 1e-5, "{}", it.x[0]);
        assert!(it.stats.steps < 2000, "{} steps", it.stats.steps);
    }

    /// A ball falling from 1 m (g = 10): `x = 0` at t = √0.2; both methods
    /// locate the event to the tolerance.
    #[test]
    fn events_are_located() {
        struct Fall;
        impl Dynamics for Fall {
            fn dim(&self) -> usize {
                2
            }
            fn nswitch(&self) -> usize {
                1
            }
            fn rhs(&mut self, _t: f64, x: &[f64], dx: &mut [f64]) -> Result<(), String> {
                dx[0] = x[1];
                dx[1] = -10.0;
                Ok(())
            }
            fn switches(&mut self, _t: f64, x: &[f64], s: &mut [f64]) -> Result<(), String> {
                s[0] = x[0];
                Ok(())
            }
        }
        for m in [
            Method::Rk4 { step: 0.01 },
            Method::Rosenbrock {
                rtol: 1e-9,
                atol: 1e-12,
                max_step: 0.05,
            },
        ] {
            let mut it = Integrator::new(m, 0.0, &[1.0, 0.0], 1);
            it.advance(&mut Fall, 1.0).unwrap();
            assert_eq!(it.event_times.len(), 1, "{m:?}");
            let te = it.event_times[0];
            assert!((te - 0.2f64.sqrt()).abs() < 1e-9, "{m:?}: {te}");
            assert!((it.t - 1.0).abs() < 1e-15);
        }
    }
}
