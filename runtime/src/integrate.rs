//! Time integration with event location.
//!
//! Four methods:
//! - adaptive Radau IIA of order 5 ([`crate::radau`]), L-stable, with
//!   Jacobian reuse and a continuous output, the default: stiff and
//!   non-stiff models alike, to a tolerance;
//! - fixed-step classical Runge–Kutta (RK4), what embedded engineers check
//!   against, with a free embedded local error estimate (the order-3
//!   formula with `f(t + h, x₁)` in place of the fourth stage) and a
//!   stiffness estimate (`h·ρ` against RK4's stability limit on the real
//!   axis, 2.785), both reported;
//! - adaptive Dormand–Prince 5(4) ([`crate::dopri`]), explicit, with a
//!   continuous output and a stiffness test, for non-stiff models;
//! - an adaptive, L-stable linearly implicit Rosenbrock method of order 2
//!   with an embedded order-3 error estimate (Shampine and Reichelt, "The
//!   MATLAB ODE suite", SIAM J. Sci. Comput. 18(1), 1997: `ode23s`), for
//!   stiff models such as the drivetrain with modes up to tens of kHz. It
//!   uses the system's state Jacobian and a difference quotient in time.
//!
//! Each stops exactly at the stop points the caller gives (input
//! discontinuities; the samples too for the methods without a continuous
//! output, [`Integrator::advance_output`]), and locates the zero crossings
//! of the system's switching functions to within [`EventTolerance`] by the
//! Illinois variant of regula falsi over the step length (by steps of the
//! method from the step's start), restarting the step there.

pub use crate::ode::{Dynamics, Stats, RK4_CHECK_ATOL, RK4_CHECK_RTOL, RK4_STABILITY, STIFF_RUN};

/// The integration method.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Method {
    Rk4 { step: f64 },
    Rosenbrock { rtol: f64, atol: f64, max_step: f64 },
    Radau { rtol: f64, atol: f64, max_step: f64 },
    Dopri { rtol: f64, atol: f64, max_step: f64 },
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
            Method::Radau {
                rtol,
                atol,
                max_step,
            } => format!(
                "adaptive Radau IIA 5 (L-stable), rtol {}, atol {}, max step {} s",
                fmt_num(rtol),
                fmt_num(atol),
                fmt_num(max_step)
            ),
            Method::Dopri {
                rtol,
                atol,
                max_step,
            } => format!(
                "adaptive Dormand–Prince 5(4) (explicit), rtol {}, atol {}, max step {} s",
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
    radau: Option<Box<crate::radau::Radau>>,
    dopri: Option<Box<crate::dopri::Dopri>>,
    /// The state at the last output time ([`Integrator::advance_output`]).
    pub out: Vec<f64>,
    /// RK4: the end time and length of the last step (its fourth stage is
    /// in `buf.k4`), for the error estimate at the next step's start.
    rk4_prev: Option<(f64, f64)>,
    /// RK4: consecutive steps beyond the stability limit.
    stiff_run: usize,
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
            Method::Rosenbrock { max_step, .. }
            | Method::Radau { max_step, .. }
            | Method::Dopri { max_step, .. } => max_step.min(1e-6),
        };
        let dopri = match method {
            Method::Dopri { rtol, atol, .. } => {
                Some(Box::new(crate::dopri::Dopri::new(n, rtol, atol)))
            }
            _ => None,
        };
        let radau = match method {
            Method::Radau { rtol, atol, .. } => {
                Some(Box::new(crate::radau::Radau::new(n, rtol, atol)))
            }
            _ => None,
        };
        Integrator {
            method,
            t0,
            t: t0,
            x: x0.to_vec(),
            stats: Stats {
                rk4_step: match method {
                    Method::Rk4 { step } => step,
                    _ => 0.0,
                },
                ..Stats::default()
            },
            event_tolerance: DEFAULT_EVENT_TOLERANCE,
            event_times: Vec::new(),
            chatter_window: match method {
                Method::Rk4 { step } => 10.0 * step,
                Method::Rosenbrock { .. } | Method::Radau { .. } | Method::Dopri { .. } => 1e-5,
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
            radau,
            dopri,
            out: v(),
            rk4_prev: None,
            stiff_run: 0,
        }
    }

    /// Whether the method has a continuous output (the state between the
    /// points it stops at, [`Integrator::advance_output`]).
    pub fn has_dense_output(&self) -> bool {
        self.radau.is_some() || self.dopri.is_some()
    }

    /// The trajectory may be discontinuous at the current time (an input
    /// or a fault switched): nothing from before is carried over (the
    /// Jacobian, the Newton predictor, the fixed step's error estimate).
    pub fn restart(&mut self) {
        self.rk4_prev = None;
        if let Some(r) = self.radau.as_mut() {
            r.restart();
        }
        if let Some(d) = self.dopri.as_mut() {
            d.restart();
        }
    }

    /// Integrate until the state at `t_out` is known, never past `t_stop`
    /// (a stop point: `t_out ≤ t_stop`); the state at `t_out` into
    /// [`Integrator::out`]. With a continuous output the last step may end
    /// beyond `t_out` (it is interpolated); otherwise this stops at `t_out`.
    pub fn advance_output<D: Dynamics>(
        &mut self,
        sys: &mut D,
        t_out: f64,
        t_stop: f64,
    ) -> Result<(), String> {
        if !self.has_dense_output() {
            self.advance(sys, t_out)?;
            self.out.clone_from(&self.x);
            return Ok(());
        }
        self.integrate(sys, t_stop.max(t_out), t_out)?;
        if self.t == t_out {
            self.out.clone_from(&self.x);
            return Ok(());
        }
        let covered = match (&self.radau, &self.dopri) {
            (Some(r), _) => r.dense(t_out, &mut self.out),
            (_, Some(d)) => d.dense(t_out, &mut self.out),
            _ => false,
        };
        if covered {
            Ok(())
        } else {
            Err(format!(
                "internal: no step of the integrator covers the output time {t_out} s (at {} s)",
                self.t
            ))
        }
    }

    /// Integrate to exactly `t_end`, locating events on the way.
    pub fn advance<D: Dynamics>(&mut self, sys: &mut D, t_end: f64) -> Result<(), String> {
        self.integrate(sys, t_end, t_end)
    }

    /// Step until `t ≥ t_until`, never past `t_end` (reached exactly).
    fn integrate<D: Dynamics>(
        &mut self,
        sys: &mut D,
        t_end: f64,
        t_until: f64,
    ) -> Result<(), String> {
        if sys.nswitch() > 0 {
            sys.switches(self.t, &self.x, &mut self.s_old)?;
        }
        while self.t < t_until {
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
                Method::Rosenbrock { max_step, .. }
                | Method::Radau { max_step, .. }
                | Method::Dopri { max_step, .. } => self.h.min(max_step).min(remaining),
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
        let before = self.s_old[i];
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
            if !self.fixed_step(sys, mid)? {
                // An implicit step that does not converge there straddles
                // the switch: the crossing is before it.
                hi = mid;
                side = 0;
                continue;
            }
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
        let stuck = |t: f64, h: f64| {
            format!(
                "the Newton iteration of a step of {h:.1e} s up to a switching event at t = {t} s did not converge (the model may be discontinuous there)"
            )
        };
        if lo > 0.0 {
            if !self.fixed_step(sys, lo)? {
                return Err(stuck(self.t, lo));
            }
            self.t += lo;
            std::mem::swap(&mut self.x, &mut self.buf.xn);
            self.stats.steps += 1;
            if let Some(r) = self.radau.as_mut() {
                r.hold();
            }
            if let Some(d) = self.dopri.as_mut() {
                d.hold();
            }
        }
        // Across: the step from `lo` to `hi` may end a rounding short of
        // the switch its one-step trial crossed; then steps of twice the
        // length until it is crossed (within the event tolerance).
        let mut across = hi - lo;
        for _ in 0..8 {
            if !self.fixed_step(sys, across)? {
                return Err(stuck(self.t, across));
            }
            sys.switches(self.t + across, &self.buf.xn, &mut self.s_old)?;
            self.t += across;
            std::mem::swap(&mut self.x, &mut self.buf.xn);
            self.stats.steps += 1;
            // Strictly across: at zero itself the switched term may take
            // neither side's value (`sign(0) = 0`).
            if before * self.s_old[i] < 0.0 {
                break;
            }
            across = (2.0 * across)
                .min(self.event_tolerance)
                .max(f64::EPSILON * self.t.abs());
        }
        self.stats.events += 1;
        self.event_times.push(self.t);
        self.last_event[i] = self.t;
        if let Method::Rosenbrock { max_step, .. } | Method::Radau { max_step, .. } = self.method {
            // Restart cautiously after the switch.
            self.h = (self.h * 0.5).min(max_step).max(1e-9);
        }
        self.restart();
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
            Method::Radau { .. } | Method::Dopri { .. } => {
                let mut h = h;
                loop {
                    match self.attempt(sys, h, true)? {
                        crate::ode::Attempt::Accepted { h_next, err } => {
                            self.h = h_next;
                            if err > self.stats.error_estimate {
                                self.stats.error_estimate = err;
                                self.stats.error_time = self.t + h;
                            }
                            return Ok(h);
                        }
                        crate::ode::Attempt::Rejected { h_next, newton } => {
                            self.stats.rejected += 1;
                            let mut next = h_next.min(h);
                            // A step rejected for its error whose end lies
                            // past a switch: the switch, not the solution,
                            // made the error. The next try ends just
                            // before it (by the switching functions'
                            // interpolation), so it is smooth, and the
                            // step after it locates the switch.
                            if !newton && !self.s_old.is_empty() {
                                sys.switches(self.t + h, &self.buf.xn, &mut self.s_new)?;
                                let theta = (0..self.s_old.len())
                                    .filter(|&i| {
                                        sign_changed(self.s_old[i], self.s_new[i])
                                            && self.t - self.last_event[i] > self.chatter_window
                                    })
                                    .map(|i| self.s_old[i] / (self.s_old[i] - self.s_new[i]))
                                    .fold(f64::INFINITY, f64::min);
                                if theta.is_finite() {
                                    next = next.min((0.98 * theta).max(1e-6) * h);
                                }
                            }
                            h = next;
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

    /// A step of exactly `h` (no error control), for event location. (Not
    /// the continuous output of the step that crossed: its stages saw both
    /// sides of the switch.)
    /// `false` if an implicit method's iteration did not converge.
    fn fixed_step<D: Dynamics>(&mut self, sys: &mut D, h: f64) -> Result<bool, String> {
        match self.method {
            Method::Rk4 { .. } => self.rk4(sys, h).map(|_| true),
            Method::Rosenbrock { .. } => self.rosenbrock(sys, h, None).map(|_| true),
            Method::Radau { .. } | Method::Dopri { .. } => Ok(matches!(
                self.attempt(sys, h, false)?,
                crate::ode::Attempt::Accepted { .. }
            )),
        }
    }

    /// One attempted step of `h` of a method with a continuous output
    /// (Radau, Dormand–Prince) from `(t, x)`; its result, accepted or not,
    /// into `buf.xn`.
    fn attempt<D: Dynamics>(
        &mut self,
        sys: &mut D,
        h: f64,
        control: bool,
    ) -> Result<crate::ode::Attempt, String> {
        let (t, x, stats) = (self.t, &self.x, &mut self.stats);
        let (a, y1) = match (&mut self.radau, &mut self.dopri) {
            (Some(r), _) => (r.attempt(sys, t, x, h, control, stats)?, &r.y1),
            (_, Some(d)) => (d.attempt(sys, t, x, h, control, stats)?, &d.y1),
            _ => unreachable!("only Radau and Dormand–Prince attempt steps"),
        };
        self.buf.xn.copy_from_slice(y1);
        Ok(a)
    }

    fn rk4<D: Dynamics>(&mut self, sys: &mut D, h: f64) -> Result<(), String> {
        let n = self.x.len();
        let b = &mut self.buf;
        let (t, x) = (self.t, &self.x);
        sys.rhs(t, x, &mut b.k1)?;
        // The last step's local error: its order-3 companion takes
        // f(t, x₁) (this step's first stage) where RK4 takes the fourth.
        if let Some((t_end, hp)) = self.rk4_prev {
            if t_end == t {
                let mut e = 0.0f64;
                for i in 0..n {
                    let scale = RK4_CHECK_ATOL + RK4_CHECK_RTOL * x[i].abs();
                    e = e.max(hp / 6.0 * (b.k4[i] - b.k1[i]).abs() / scale);
                }
                if e > self.stats.error_estimate {
                    self.stats.error_estimate = e;
                    self.stats.error_time = t;
                }
            }
        }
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
        // h·ρ ≈ ‖k₄ − k₃‖ / ‖k₃ − k₂/2‖: the third and fourth stages are f
        // at points h(k₃ − k₂/2) apart (Hairer's estimate in DOPRI5).
        let (mut num, mut den) = (0.0f64, 0.0f64);
        for i in 0..n {
            num += (b.k4[i] - b.k3[i]).powi(2);
            den += (b.k3[i] - 0.5 * b.k2[i]).powi(2);
        }
        if den > 0.0 && num.is_finite() {
            let hrho = (num / den).sqrt();
            if hrho > RK4_STABILITY {
                self.stiff_run += 1;
                if self.stiff_run >= STIFF_RUN && hrho > self.stats.stiffness {
                    self.stats.stiffness = hrho;
                    self.stats.stiffness_time = t;
                }
            } else {
                self.stiff_run = 0;
            }
        }
        self.rk4_prev = Some((t + h, h));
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
    use crate::ode::test_systems::{exact, Growth, Smooth};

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

    /// A stiff, non-normal linear system with eigenvalues −1, −1e3 and
    /// −1e6 (`A = V Λ V⁻¹`, `V` unit upper triangular, so `e^{At} = V
    /// e^{Λt} V⁻¹` is exact): Radau meets its tolerance with a few hundred
    /// steps, reuses its Jacobian (one per ten steps at most), and its error
    /// falls with the tolerance.
    #[test]
    fn radau_on_a_stiff_linear_system() {
        let lam = [-1.0, -1e3, -1e6];
        let v = [[1.0, 2.0, -1.0], [0.0, 1.0, 3.0], [0.0, 0.0, 1.0]];
        let vinv = [[1.0, -2.0, 7.0], [0.0, 1.0, -3.0], [0.0, 0.0, 1.0]];
        let mut a = [[0.0; 3]; 3];
        for i in 0..3 {
            for j in 0..3 {
                a[i][j] = (0..3).map(|k| v[i][k] * lam[k] * vinv[k][j]).sum();
            }
        }
        struct Lin([[f64; 3]; 3]);
        impl Dynamics for Lin {
            fn dim(&self) -> usize {
                3
            }
            fn rhs(&mut self, _t: f64, x: &[f64], dx: &mut [f64]) -> Result<(), String> {
                for i in 0..3 {
                    dx[i] = (0..3).map(|j| self.0[i][j] * x[j]).sum();
                }
                Ok(())
            }
        }
        let x0 = [1.0, 1.0, 1.0];
        let exact = |t: f64| -> Vec<f64> {
            let w: Vec<f64> = (0..3)
                .map(|k| (0..3).map(|j| vinv[k][j] * x0[j]).sum::<f64>() * (lam[k] * t).exp())
                .collect();
            (0..3)
                .map(|i| (0..3).map(|k| v[i][k] * w[k]).sum())
                .collect()
        };
        let mut errs = vec![];
        for rtol in [1e-5, 1e-8] {
            let m = Method::Radau {
                rtol,
                atol: rtol * 1e-3,
                max_step: 1.0,
            };
            let mut it = Integrator::new(m, 0.0, &x0, 0);
            it.advance(&mut Lin(a), 2.0).unwrap();
            let want = exact(2.0);
            let err = (0..3).fold(0.0f64, |e, i| e.max((it.x[i] - want[i]).abs()));
            assert!(err < 100.0 * rtol, "rtol {rtol}: {err:e}");
            assert!(
                it.stats.steps < 400,
                "rtol {rtol}: {} steps",
                it.stats.steps
            );
            assert!(
                10 * it.stats.jacobians <= it.stats.steps,
                "{} Jacobians, {} steps",
                it.stats.jacobians,
                it.stats.steps
            );
            errs.push(err);
        }
        assert!(errs[1] < 1e-2 * errs[0], "{errs:?}");
    }

    /// Between its steps Radau's continuous output is as accurate as its
    /// steps: outputs every 0.01 s from steps of up to 0.5 s.
    #[test]
    fn radau_continuous_output() {
        let m = Method::Radau {
            rtol: 1e-9,
            atol: 1e-12,
            max_step: 0.5,
        };
        let mut it = Integrator::new(m, 0.0, &[1.0], 0);
        let mut worst = 0.0f64;
        for k in 1..=300 {
            let t = k as f64 * 0.01;
            it.advance_output(&mut Smooth, t, 3.0).unwrap();
            worst = worst.max((it.out[0] - exact(t)).abs());
        }
        assert!(it.stats.steps < 100, "{} steps", it.stats.steps);
        assert!(worst < 1e-7, "{worst:e}");
        assert_eq!(it.t, 3.0);
    }

    /// RK4's reports: a step beyond its stability limit on `ẋ = −λ(x −
    /// cos t)` is called stiff with `h·λ` (3.2) to 1%, a stable one is
    /// not; the local error estimate falls as h⁴ (16 times for half the
    /// step: it is the order-3 companion's error).
    #[test]
    fn rk4_estimates_its_error_and_stiffness() {
        struct Stiff(f64);
        impl Dynamics for Stiff {
            fn dim(&self) -> usize {
                1
            }
            fn rhs(&mut self, t: f64, x: &[f64], dx: &mut [f64]) -> Result<(), String> {
                dx[0] = -self.0 * (x[0] - t.cos());
                Ok(())
            }
        }
        for (h, stiff) in [(3.2e-5, true), (1e-5, false)] {
            let mut it = Integrator::new(Method::Rk4 { step: h }, 0.0, &[1.0], 0);
            it.advance(&mut Stiff(1e5), 100.0 * h).unwrap();
            if stiff {
                assert!(
                    (it.stats.stiffness - 3.2).abs() < 0.032,
                    "{}",
                    it.stats.stiffness
                );
                assert!(it.stats.warnings()[0].contains("stiff"));
            } else {
                assert_eq!(it.stats.stiffness, 0.0);
            }
        }
        let est = |h: f64| {
            let mut it = Integrator::new(Method::Rk4 { step: h }, 0.0, &[1.0], 0);
            it.advance(&mut Growth, 2.0).unwrap();
            it.stats.error_estimate
        };
        let order = (est(0.02) / est(0.01)).log2();
        assert!((order - 4.0).abs() < 0.2, "order {order}");
    }

    /// Dormand–Prince meets its tolerance on the smooth problem, through its
    /// continuous output too, and calls `ẋ = −1e5 (x − cos t)` stiff (its
    /// steps held at the stability boundary) but not the smooth problem.
    #[test]
    fn dopri_accuracy_and_stiffness_test() {
        let m = Method::Dopri {
            rtol: 1e-9,
            atol: 1e-12,
            max_step: 0.5,
        };
        let mut it = Integrator::new(m, 0.0, &[1.0], 0);
        let mut worst = 0.0f64;
        for k in 1..=200 {
            let t = k as f64 * 0.01;
            it.advance_output(&mut Smooth, t, 2.0).unwrap();
            worst = worst.max((it.out[0] - exact(t)).abs());
        }
        assert!(worst < 1e-8, "{worst:e}");
        assert_eq!(it.stats.stiffness, 0.0);
        struct Stiff;
        impl Dynamics for Stiff {
            fn dim(&self) -> usize {
                1
            }
            fn rhs(&mut self, t: f64, x: &[f64], dx: &mut [f64]) -> Result<(), String> {
                dx[0] = -1e5 * (x[0] - t.cos());
                Ok(())
            }
        }
        let m = Method::Dopri {
            rtol: 1e-4,
            atol: 1e-7,
            max_step: 0.1,
        };
        let mut it = Integrator::new(m, 0.0, &[1.0], 0);
        it.advance(&mut Stiff, 0.05).unwrap();
        assert!((it.x[0] - 0.05f64.cos()).abs() < 1e-4, "{}", it.x[0]);
        assert!(it.stats.stiffness > 3.25, "{:?}", it.stats);
        assert!(it.stats.warnings().iter().any(|w| w.contains("stiff")));
    }

    /// A ball falling from 1 m (g = 10): `x = 0` at t = √0.2; every method
    /// locates the event to the tolerance.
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
            Method::Radau {
                rtol: 1e-9,
                atol: 1e-12,
                max_step: 0.05,
            },
            Method::Dopri {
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
