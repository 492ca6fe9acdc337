//! What an integrator integrates and what it reports: the system
//! `ẋ = f(t, x)` with its switching functions ([`Dynamics`]), and the
//! counters and estimates of a run ([`Stats`]) with the warnings they give.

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

/// Counters of one integration.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Stats {
    pub steps: usize,
    pub rejected: usize,
    pub rhs: usize,
    pub jacobians: usize,
    /// LU factorizations of the iteration matrices (Radau).
    pub decompositions: usize,
    /// Steps whose Newton iteration did not converge (Radau; counted in
    /// `rejected` too).
    pub newton_failures: usize,
    /// The largest local error estimate of an accepted step, in units of
    /// the tolerance (adaptive methods: ≤ 1 by construction; RK4: against
    /// [`RK4_CHECK_RTOL`], `atol` 1e-9 scaled the same way).
    pub error_estimate: f64,
    /// The time of that estimate.
    pub error_time: f64,
    /// Explicit methods (RK4, Dormand–Prince): the largest `h·ρ` (ρ an
    /// estimate of the spectral radius of `∂f/∂x` along the trajectory)
    /// after [`STIFF_RUN`] steps in a row beyond the method's stability
    /// boundary, and where (0: never).
    pub stiffness: f64,
    pub stiffness_time: f64,
    pub events: usize,
    /// Sign changes of a switching function stepped over without being
    /// located (they came within the chatter window of its last event),
    /// from well off zero to well off zero on the other side (a crossing,
    /// not the hovering of a sliding surface).
    pub chattering: usize,
    /// The fixed step (0 for adaptive methods).
    pub rk4_step: f64,
}

/// RK4's stability limit on the negative real axis (`|R(z)| = 1` at
/// `z ≈ −2.785`).
pub const RK4_STABILITY: f64 = 2.785;
/// The relative tolerance a fixed-step run's local error estimate is
/// checked against (per step, per unit of the state's size).
pub const RK4_CHECK_RTOL: f64 = fdic_compiler::scenario::DEFAULT_RTOL;
/// The absolute tolerance of that check (state units).
pub const RK4_CHECK_ATOL: f64 = fdic_compiler::scenario::DEFAULT_ATOL;
/// Steps in a row beyond the stability limit before a run is called stiff
/// (a single large quotient is noise of the estimate).
pub const STIFF_RUN: usize = 15;

fn fmt_time(t: f64) -> String {
    fdic_compiler::pipeline::fmt_num(t)
}

impl Stats {
    /// The counters and the error estimate, for a report line.
    pub fn counts(&self) -> String {
        let mut s = format!("{} steps", self.steps);
        if self.rk4_step == 0.0 {
            s.push_str(&format!(
                " ({} rejected, {} for Newton)",
                self.rejected, self.newton_failures
            ));
        }
        s.push_str(&format!(
            ", {} right-hand sides, {} Jacobians",
            self.rhs, self.jacobians
        ));
        if self.decompositions > 0 {
            s.push_str(&format!(", {} LU factorizations", self.decompositions));
        }
        s.push_str(&format!(", {} events located", self.events));
        s.push_str(&format!(
            "; largest local error estimate {:.2e} of the tolerance{}",
            self.error_estimate,
            if self.rk4_step > 0.0 {
                format!(" (rtol {RK4_CHECK_RTOL:e}, atol {RK4_CHECK_ATOL:e})")
            } else {
                String::new()
            }
        ));
        s
    }

    /// What the counters say about the accuracy of the run, for a reader:
    /// switching stepped over (chattering), or a step size that kept
    /// collapsing (the right-hand side is discontinuous or far stiffer
    /// somewhere no switching function sees).
    pub fn warnings(&self) -> Vec<String> {
        let mut w = Vec::new();
        if self.stiffness > 0.0 && self.rk4_step == 0.0 {
            w.push(format!(
                "the model is stiff: h·ρ stayed beyond the explicit method's stability boundary ({:.3} at t = {} s), so the step size is set by stability, not accuracy (`integrator radau` is made for this)",
                self.stiffness,
                fmt_time(self.stiffness_time)
            ));
        }
        if self.stiffness > RK4_STABILITY && self.rk4_step > 0.0 {
            w.push(format!(
                "the model is stiff for this step: h·ρ reached {:.3} at t = {} s, beyond RK4's stability limit {RK4_STABILITY} (ρ ≈ {:.3e} /s there); the fixed-step result is not converged where that mode is active (`integrator radau` controls the error, or a step below {:.2e} s)",
                self.stiffness,
                fmt_time(self.stiffness_time),
                self.stiffness / self.rk4_step.max(f64::MIN_POSITIVE),
                self.rk4_step * RK4_STABILITY / self.stiffness
            ));
        }
        if self.rk4_step > 0.0 && self.error_estimate > 1.0 {
            w.push(format!(
                "the fixed step's local error estimate reached {:.3e} times the check tolerance (rtol {RK4_CHECK_RTOL:e}) at t = {} s: the result is not converged to that tolerance (a smaller step, or `integrator radau, rtol = …` to control it)",
                self.error_estimate,
                fmt_time(self.error_time)
            ));
        }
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

/// What one attempted step did.
pub enum Attempt {
    /// Accepted (the new state is in the method's `y1`); the next step size.
    Accepted { h_next: f64, err: f64 },
    /// The error estimate was too large, or (an implicit method) the
    /// Newton iteration did not converge: try again from the same point with `h_next`.
    Rejected { h_next: f64, newton: bool },
}

/// Scalar test problems with known solutions, shared by the methods' tests.
#[cfg(test)]
pub(crate) mod test_systems {
    use super::Dynamics;

    /// `ẋ = cos(t)·x`, `x(0) = 1`: `x = exp(sin t)`.
    pub struct Growth;
    impl Dynamics for Growth {
        fn dim(&self) -> usize {
            1
        }
        fn rhs(&mut self, t: f64, x: &[f64], dx: &mut [f64]) -> Result<(), String> {
            dx[0] = t.cos() * x[0];
            Ok(())
        }
    }

    /// `ẋ = −x + sin t`, `x(0) = 1`: [`exact`].
    pub struct Smooth;
    impl Dynamics for Smooth {
        fn dim(&self) -> usize {
            1
        }
        fn rhs(&mut self, t: f64, x: &[f64], dx: &mut [f64]) -> Result<(), String> {
            dx[0] = -x[0] + t.sin();
            Ok(())
        }
    }

    /// `x = 1.5 e^{−t} + (sin t − cos t)/2`.
    pub fn exact(t: f64) -> f64 {
        1.5 * (-t).exp() + 0.5 * (t.sin() - t.cos())
    }
}
