//! A scenario run: the nonlinear model integrated from its starting point,
//! inputs and fault injections as the scenario sets them, and the verified
//! bank in the loop, stepped by [`Monitor`] (the reference semantics of the
//! generated code) on the signals sampled at its sample time, with sensor
//! noise and quantization applied to what it samples.
//!
//! The sample instants, the input breakpoints and the fault onsets are stop
//! points of the integrator; between them it integrates the plant with the
//! scenario's inputs evaluated continuously (the noise injection is drawn
//! once per sample and held). The controller inside the model sees the
//! faulty sensor signals (the faults are model inputs), and the noise only
//! reaches the monitor. The bank starts settled on the first sample
//! ([`Monitor::settle`]): a monitor switched on with the plant at its
//! starting point.

use crate::compiled::{CompiledModel, SolveFailure, Workspace};
use crate::integrate::{Dynamics, Integrator, Method, Stats};
use crate::monitor::{Decision, Monitor};
use fdic_compiler::bank::FilterBank;
use fdic_compiler::model::{FlatModel, Point};
use fdic_compiler::pipeline::fmt_num;
use fdic_compiler::scenario::{FaultKind, IntegratorSpec, ScenarioPlan, TimeFn, TimeFunc};

pub use fdic_compiler::rng::Rng;

/// Where a sampled signal comes from.
#[derive(Clone, Copy, Debug)]
enum Source {
    Output(usize),
    State(usize),
    Algebraic(usize),
    Input(usize),
}

/// A recorded signal.
#[derive(Clone, Debug, PartialEq)]
pub struct Column {
    pub name: String,
    pub unit: Option<String>,
    pub values: Vec<f64>,
}

/// What the bank did during a run, at every sample.
#[derive(Clone, Debug, PartialEq)]
pub struct MonitorTrace {
    pub bank: String,
    pub residuals: Vec<String>,
    pub faults: Vec<String>,
    pub signature: Vec<Vec<bool>>,
    pub thresholds: Vec<f64>,
    pub time: Vec<f64>,
    /// The bank's inputs as sampled (declared units), per sample.
    pub inputs: Vec<(String, Option<String>)>,
    pub sampled: Vec<Vec<f64>>,
    pub r: Vec<Vec<f64>>,
    pub theta: Vec<Vec<f64>>,
    pub fired: Vec<Vec<bool>>,
    pub decision: Vec<Decision>,
    /// The bank's decision logic (persistence, hysteresis, latch).
    pub logic: crate::monitor::Logic,
}

impl MonitorTrace {
    fn new(bank: &FilterBank) -> MonitorTrace {
        let res = bank.residuals();
        MonitorTrace {
            bank: bank.name().to_string(),
            residuals: res.iter().map(|r| r.name.clone()).collect(),
            faults: bank.faults().to_vec(),
            signature: res.iter().map(|r| r.signature.clone()).collect(),
            thresholds: res.iter().map(|r| r.threshold).collect(),
            time: vec![],
            inputs: bank
                .inputs()
                .iter()
                .map(|i| (i.name.clone(), i.unit.clone()))
                .collect(),
            sampled: vec![],
            r: vec![vec![]; res.len()],
            theta: vec![vec![]; res.len()],
            fired: vec![vec![]; res.len()],
            decision: vec![],
            logic: crate::monitor::Logic::of(&bank.evaluation()),
        }
    }

    /// Run the bank on recorded inputs (declared units, one row per
    /// sample), started settled on the first row as in a simulation.
    pub fn replay(
        bank: &FilterBank,
        time: &[f64],
        rows: &[Vec<f64>],
    ) -> Result<MonitorTrace, String> {
        let mut mon = Monitor::new(bank)?;
        let mut tr = MonitorTrace::new(bank);
        if let Some(first) = rows.first() {
            mon.settle(first);
        }
        for (t, w) in time.iter().zip(rows) {
            tr.push(*t, w, &mut mon);
        }
        Ok(tr)
    }

    fn push(&mut self, t: f64, w: &[f64], mon: &mut Monitor) {
        let out = mon.step(w);
        self.time.push(t);
        self.sampled.push(w.to_vec());
        for i in 0..self.residuals.len() {
            self.r[i].push(out.residuals[i]);
            self.theta[i].push(out.theta[i]);
            self.fired[i].push(out.fired[i]);
        }
        self.decision.push(out.decision);
    }

    /// The first time residual `i` fired at or after `from`.
    pub fn first_fired(&self, i: usize, from: f64) -> Option<f64> {
        self.time
            .iter()
            .zip(&self.fired[i])
            .find(|(t, f)| **t >= from && **f)
            .map(|(t, _)| *t)
    }

    /// The largest |r| of residual `i` over `[from, to)`.
    pub fn peak(&self, i: usize, from: f64, to: f64) -> f64 {
        self.time
            .iter()
            .zip(&self.r[i])
            .filter(|(t, _)| **t >= from && **t < to)
            .fold(0.0, |a, (_, r)| a.max(r.abs()))
    }

    /// The largest evaluation θ of residual `i` over `[from, to)`.
    pub fn peak_theta(&self, i: usize, from: f64, to: f64) -> f64 {
        self.time
            .iter()
            .zip(&self.theta[i])
            .filter(|(t, _)| **t >= from && **t < to)
            .fold(0.0, |a, (_, r)| a.max(*r))
    }
}

/// The result of one run.
#[derive(Clone, Debug)]
pub struct Run {
    pub scenario: String,
    pub method: String,
    /// Recorded trajectories; the first column is the time.
    pub columns: Vec<Column>,
    pub monitor: Option<MonitorTrace>,
    pub stats: Stats,
    /// Onsets of the injected faults: (fault, time).
    pub onsets: Vec<(String, f64)>,
    pub final_state: Vec<f64>,
    /// Times of the located switching events.
    pub events: Vec<f64>,
}

/// How many input evaluations the plant keeps (Radau's three stage times
/// and the step's start).
const INPUT_CACHE: usize = 4;

/// The simulated plant: the compiled model with the scenario's inputs.
struct Plant<'a> {
    model: &'a CompiledModel,
    plan: &'a ScenarioPlan,
    ws: Workspace,
    u0: Vec<f64>,
    u: Vec<f64>,
    y: Vec<f64>,
    sw: Vec<f64>,
    /// Per injection: the held value (stuck level or the current noise draw).
    held: Vec<f64>,
    failure: Option<SolveFailure>,
    u_healthy: Vec<f64>,
    /// The healthy inputs at the last few distinct times (an implicit
    /// method's Newton iterations revisit its stage times): `(t, u)`,
    /// the most recent first.
    input_cache: Vec<(f64, Vec<f64>)>,
    input_fns: Vec<TimeProgram>,
    eval_stack: Vec<f64>,
    /// The (t, x) of the last full solve with the faults applied: the
    /// switching functions at the end of a step and the first stage of the
    /// next step are at the same point.
    solved_at: Option<(f64, Vec<f64>)>,
    /// The stop points around the stretch being integrated: every
    /// scheduled change (a fault onset, an intermittent switch, an input
    /// breakpoint) is one, so within a stretch the faults are as they were
    /// at its start, and the input functions are taken as their left limit
    /// at its end (a step at the end of a stretch belongs to the next).
    segment_start: f64,
    segment_end: f64,
}

/// Whether fault `f` is on during the stretch that starts at `t0`.
fn fault_active(f: &fdic_compiler::scenario::Injection, t0: f64) -> bool {
    let on = t0 >= f.onset - 1e-12 * f.onset.abs().max(1.0);
    match f.kind {
        FaultKind::Intermittent { period, duty, .. } => {
            // The phase at the stretch's start (edges are stop points).
            on && ScenarioPlan::intermittent_on(f.onset, period, duty, t0.max(f.onset))
        }
        _ => on,
    }
}

impl Plant<'_> {
    /// The scenario's inputs at `t`, every fault at 0 (the time functions
    /// are evaluated once per distinct `t`: RK4's middle stages share one).
    fn healthy_inputs(&mut self, t: f64) {
        let t = if t >= self.segment_end {
            self.segment_end.next_down()
        } else {
            t
        };
        if let Some(k) = self.input_cache.iter().position(|(tc, _)| *tc == t) {
            if k > 0 {
                self.input_cache[..=k].rotate_right(1);
            }
        } else {
            self.u_healthy.copy_from_slice(&self.u0);
            for (k, (_, i, _)) in self.plan.inputs.iter().enumerate() {
                self.u_healthy[*i] = self.input_fns[k].eval(t, &mut self.eval_stack);
            }
            for f in &self.plan.faults {
                self.u_healthy[f.input] = 0.0;
            }
            if self.input_cache.len() < INPUT_CACHE {
                self.input_cache.push((t, self.u_healthy.clone()));
            } else {
                let last = self.input_cache.last_mut().expect("a full cache");
                last.0 = t;
                last.1.copy_from_slice(&self.u_healthy);
            }
            self.input_cache.rotate_right(1);
        }
        self.u_healthy.copy_from_slice(&self.input_cache[0].1);
        self.u.copy_from_slice(&self.u_healthy);
    }

    /// The integration towards the stop point `end` begins.
    fn begin_stretch(&mut self, end: f64) {
        self.segment_end = end;
        self.input_cache.clear();
        self.solved_at = None;
    }

    /// The outputs without the faults at `(t, x)`, into `self.y`.
    fn true_outputs(&mut self, t: f64, x: &[f64]) -> Result<(), String> {
        self.healthy_inputs(t);
        self.solve(x)?;
        self.model.observe(&mut self.ws, &mut self.y, &mut self.sw);
        Ok(())
    }

    /// The inputs at `t` (faults included) for state `x`. Stuck and gain
    /// injections act on the sensed output as the model computes it
    /// without the faults (a solve with them at 0).
    fn inputs(&mut self, t: f64, x: &[f64]) -> Result<(), String> {
        let needs_true = self.plan.faults.iter().any(|f| {
            fault_active(f, self.segment_start)
                && f.senses.is_some()
                && matches!(f.kind, FaultKind::Gain { .. } | FaultKind::Stuck)
        });
        if needs_true {
            self.true_outputs(t, x)?;
        } else {
            self.healthy_inputs(t);
        }
        for (k, f) in self.plan.faults.iter().enumerate() {
            if !fault_active(f, self.segment_start) {
                continue;
            }
            let dt = (t - f.onset).max(0.0);
            // Stuck and gain act on the sensed output (without the fault)
            // or on the actuated input (the command).
            let sensed = || match (f.senses, f.acts_on) {
                (Some(o), _) => self.y[o],
                (None, Some(j)) => self.u_healthy[j],
                (None, None) => {
                    unreachable!("stuck and gain faults sense an output or act on an input")
                }
            };
            self.u[f.input] = match f.kind {
                FaultKind::Bias { value } => value,
                FaultKind::Drift { rate } => rate * dt,
                FaultKind::Stuck => self.held[k] - sensed(),
                FaultKind::Noise { .. } => self.held[k],
                FaultKind::Gain { gain } => (gain - 1.0) * sensed(),
                // On (`fault_active`): its value for the whole stretch.
                FaultKind::Intermittent { value, .. } => value,
                FaultKind::Oscillation {
                    amplitude,
                    frequency,
                } => amplitude * (std::f64::consts::TAU * frequency * dt).sin(),
            };
        }
        Ok(())
    }

    /// Inputs and solve at `(t, x)`, unless that was the last point solved.
    fn at(&mut self, t: f64, x: &[f64]) -> Result<(), String> {
        if let Some((t0, x0)) = &self.solved_at {
            if *t0 == t && x0.as_slice() == x {
                return Ok(());
            }
        }
        self.solved_at = None;
        self.inputs(t, x)?;
        self.solve(x)?;
        match &mut self.solved_at {
            Some((t0, x0)) => {
                *t0 = t;
                x0.copy_from_slice(x);
            }
            None => self.solved_at = Some((t, x.to_vec())),
        }
        Ok(())
    }

    fn solve(&mut self, x: &[f64]) -> Result<(), String> {
        self.solved_at = None;
        self.model.solve(x, &self.u, &mut self.ws).map_err(|e| {
            let msg = e.to_string();
            self.failure = Some(e);
            msg
        })
    }
}

impl Dynamics for Plant<'_> {
    fn dim(&self) -> usize {
        self.model.nx()
    }
    fn nswitch(&self) -> usize {
        if self.plan.locate_events {
            self.model.nswitch()
        } else {
            0
        }
    }
    fn rhs(&mut self, t: f64, x: &[f64], dx: &mut [f64]) -> Result<(), String> {
        self.at(t, x)?;
        self.model.derivatives(&self.ws, dx);
        Ok(())
    }
    fn jacobian(&mut self, t: f64, x: &[f64], _fx: &[f64], jac: &mut [f64]) -> Result<(), String> {
        self.at(t, x)?;
        if self.model.state_jacobian(&mut self.ws, jac) {
            Ok(())
        } else {
            Err(format!(
                "the model's Jacobian in the derivatives and algebraic variables is singular at t = {t} s"
            ))
        }
    }
    fn switches(&mut self, t: f64, x: &[f64], s: &mut [f64]) -> Result<(), String> {
        self.at(t, x)?;
        self.model.observe(&mut self.ws, &mut self.y, s);
        Ok(())
    }
}

/// The starting point of a scenario: its `start` point, the model's first
/// operating point or trim, or zero, solved on the nonlinear model.
pub fn starting_point(m: &mut FlatModel, plan: &ScenarioPlan) -> Result<Point, String> {
    let has_point = !m.operating_points.is_empty() || !m.trims.is_empty();
    let mut p = if plan.start.is_none() && !has_point {
        m.zero_point()
    } else {
        fdic_compiler::solve_point(
            m,
            plan.start.as_deref(),
            fdic_compiler::expr::Mode::Simulation,
        )
        .map(|p| p.point)
        .map_err(|d| format!("the starting point: {}", d.message))?
    };
    for &(i, v) in &plan.initial {
        p.x[i] = v;
    }
    Ok(p)
}

/// The default sample spacing without a monitor or an output step (1 ms).
pub const DEFAULT_SAMPLE: f64 = 1e-3;

/// The most samples (of the bank, or of the recording) one run may take.
pub const MAX_SAMPLES: f64 = fdic_compiler::scenario::MAX_SAMPLES;

/// The most integrator steps (accepted and rejected) one run may take.
pub const MAX_STEPS: f64 = fdic_compiler::scenario::MAX_STEPS;

/// The most memory the samples kept by one command may take (bytes).
pub const MEMORY_BUDGET: f64 = 4.0 * 1024.0 * 1024.0 * 1024.0;

/// The first fault of `plan` that starts at or after the end of the run
/// (it is never injected), as an explanation.
pub fn uninjected(plan: &ScenarioPlan) -> Option<String> {
    plan.faults
        .iter()
        .find(|f| f.onset >= plan.duration || f.onset.is_nan())
        .map(|f| {
            format!(
            "fault `{}` starts at {} s, not before the end of the run at {} s: it is not injected",
            f.fault,
            fmt_num(f.onset),
            fmt_num(plan.duration)
        )
        })
}

/// What one run will cost, known before it starts.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Budget {
    /// Samples of the sample loop (the bank's rate, or the recording's).
    pub samples: f64,
    /// The fewest integrator steps the run needs (its duration over the
    /// fixed or the largest step).
    pub min_steps: f64,
    /// Bytes of the samples it keeps (trajectories and the bank's trace).
    pub bytes: f64,
    /// Of which the bank's trace.
    pub trace_bytes: f64,
}

/// Human-readable bytes.
pub fn bytes_text(b: f64) -> String {
    let units = ["B", "KiB", "MiB", "GiB", "TiB"];
    let mut v = b;
    let mut k = 0;
    while v >= 1024.0 && k + 1 < units.len() {
        v /= 1024.0;
        k += 1;
    }
    if v.is_finite() && b < 1e18 {
        format!("{v:.1} {}", units[k])
    } else {
        format!("{b:.1e} B")
    }
}

impl Budget {
    /// The budget of `plan` on `m` with `bank` in the loop; an error with
    /// the figures when the run would exceed [`MAX_SAMPLES`],
    /// [`MAX_STEPS`] or [`MEMORY_BUDGET`].
    pub fn of(
        m: &FlatModel,
        plan: &ScenarioPlan,
        bank: Option<&FilterBank>,
    ) -> Result<Budget, String> {
        let ts = bank
            .and_then(|b| b.sample_time())
            .or(plan.output_step)
            .unwrap_or(DEFAULT_SAMPLE);
        let record_every = plan.output_step.map_or(1.0, |o| (o / ts).round().max(1.0));
        let samples = plan.duration / ts;
        let recorded = samples / record_every;
        let columns = 1 + plan.inputs.len() + plan.faults.len() + m.outputs.len();
        let per_trace = bank.map_or(0.0, |b| {
            let (ni, nr) = (b.inputs().len() as f64, b.residuals().len() as f64);
            // time, sampled inputs, r, θ, fired, decision, and the vectors' headers.
            8.0 + 8.0 * ni + 17.0 * nr + 16.0 + 3.0 * 24.0
        });
        let bytes = recorded * 8.0 * columns as f64 + samples * per_trace;
        let min_steps = plan.duration / plan.integrator.max_step();
        let dur = fmt_num(plan.duration);
        if samples > MAX_SAMPLES || samples.is_nan() {
            return Err(format!(
                "{dur} s at samples of {} s is {} samples, more than a run may take ({MAX_SAMPLES:e})\n  help: a shorter duration, or a larger sample time or `output_step`",
                fmt_num(ts),
                fmt_num(samples)
            ));
        }
        if min_steps > MAX_STEPS || min_steps.is_nan() {
            return Err(format!(
                "{dur} s needs at least {} integrator steps ({}), more than a run may take ({MAX_STEPS:e})\n  help: a larger step or `max_step`, or a shorter duration",
                fmt_num(min_steps),
                match plan.integrator {
                    IntegratorSpec::Rk4 { step } => format!("rk4 at {} s", fmt_num(step)),
                    other => format!("{} with max_step {} s", other.keyword(), fmt_num(other.max_step())),
                }
            ));
        }
        if bytes > MEMORY_BUDGET || bytes.is_nan() {
            return Err(format!(
                "the run would keep {} of samples ({} samples of {} columns{}), more than the memory budget of {}\n  help: a larger `output_step`, or a shorter duration",
                bytes_text(bytes),
                fmt_num(recorded),
                columns,
                if bank.is_some() { " and the bank's trace" } else { "" },
                bytes_text(MEMORY_BUDGET)
            ));
        }
        Ok(Budget {
            samples,
            min_steps,
            bytes,
            trace_bytes: samples * per_trace,
        })
    }
}

/// Run `plan` on the compiled model from `start`, with `bank` in the loop
/// (it must be discrete). `seed` selects the noise realization.
/// (Long, about 250 lines: the run's setup — where each bank input is
/// measured, the recorded columns — and its loop over the output samples
/// (steps, breakpoints, the samples from the continuous output or at
/// stops, the bank at its instants) share the buffers they fill; cut
/// apart, each piece would take the whole state as arguments.)
pub fn run(
    m: &FlatModel,
    model: &CompiledModel,
    plan: &ScenarioPlan,
    start: &Point,
    bank: Option<&FilterBank>,
    seed: u64,
) -> Result<Run, String> {
    Budget::of(m, plan, bank)?;
    if let Some(r) = plan.recorded.first() {
        return Err(format!(
            "input `{}`: its log `{}` was not read (the front end resolves recorded inputs)",
            r.input, r.file
        ));
    }
    let mut rng = Rng::new(seed);
    let ts = bank
        .and_then(|b| b.sample_time())
        .or(plan.output_step)
        .unwrap_or(DEFAULT_SAMPLE);
    let record_every = plan
        .output_step
        .map_or(1, |o| ((o / ts).round() as usize).max(1));
    let mut monitor = match bank {
        Some(b) => Some((Monitor::new(b)?, MonitorTrace::new(b))),
        None => None,
    };
    // Where each bank input is measured.
    let sources: Vec<(Source, f64, Option<f64>, Option<f64>)> = match bank {
        None => vec![],
        Some(b) => b
            .inputs()
            .iter()
            .map(|bi| {
                let signal = plan
                    .measure
                    .iter()
                    .find(|(k, _)| *k == bi.name)
                    .map_or(bi.name.as_str(), |(_, v)| v.as_str());
                let src = find_source(m, signal).ok_or_else(|| {
                    format!(
                        "the bank's input `{}` is not a signal of `{}`; map it with `measure {} = <signal>;` in the scenario",
                        bi.name, m.name, bi.name
                    )
                })?;
                let noise = plan
                    .noise
                    .iter()
                    .find(|(k, _)| k == signal || *k == bi.name)
                    .map(|(_, s)| *s);
                let quant = plan
                    .quantization
                    .iter()
                    .find(|(k, _)| k == signal || *k == bi.name)
                    .map(|(_, q)| *q);
                Ok((src, bi.scale, noise, quant))
            })
            .collect::<Result<_, String>>()?,
    };
    let method = match plan.integrator {
        IntegratorSpec::Rk4 { step } => Method::Rk4 { step },
        IntegratorSpec::Rosenbrock {
            rtol,
            atol,
            max_step,
        } => Method::Rosenbrock {
            rtol,
            atol,
            max_step,
        },
        IntegratorSpec::Radau {
            rtol,
            atol,
            max_step,
        } => Method::Radau {
            rtol,
            atol,
            max_step,
        },
        IntegratorSpec::Dopri5 {
            rtol,
            atol,
            max_step,
        } => Method::Dopri {
            rtol,
            atol,
            max_step,
        },
    };
    let mut plant = Plant {
        model,
        plan,
        ws: model.workspace(),
        u0: start.u.clone(),
        u: start.u.clone(),
        y: vec![0.0; model.ny()],
        sw: vec![0.0; model.nswitch()],
        held: vec![0.0; plan.faults.len()],
        failure: None,
        u_healthy: start.u.clone(),
        input_cache: Vec::with_capacity(INPUT_CACHE),
        input_fns: plan
            .inputs
            .iter()
            .map(|(_, _, f)| TimeProgram::new(f))
            .collect(),
        eval_stack: Vec::with_capacity(32),
        solved_at: None,
        segment_start: 0.0,
        segment_end: f64::INFINITY,
    };
    // Algebraic variables start from the point's values (Newton's guess).
    let mut integ = Integrator::new(method, 0.0, &start.x, plant.nswitch());
    // Every step the run may take, rejected ones and event locations too.
    integ.step_budget = MAX_STEPS as usize;

    let mut columns: Vec<Column> = vec![Column {
        name: "t".into(),
        unit: Some("s".into()),
        values: vec![],
    }];
    let unit_of = |s: &fdic_compiler::model::Signal| (s.unit.clone(), s.scale);
    let mut recorded: Vec<(Source, f64)> = Vec::new();
    for (name, i, _) in &plan.inputs {
        let (unit, scale) = unit_of(&m.inputs[*i].signal);
        columns.push(Column {
            name: name.clone(),
            unit,
            values: vec![],
        });
        recorded.push((Source::Input(*i), scale));
    }
    for f in &plan.faults {
        let (unit, scale) = unit_of(&m.inputs[f.input].signal);
        columns.push(Column {
            name: f.fault.clone(),
            unit,
            values: vec![],
        });
        recorded.push((Source::Input(f.input), scale));
    }
    for (i, o) in m.outputs.iter().enumerate() {
        let (unit, scale) = unit_of(&o.signal);
        columns.push(Column {
            name: o.signal.name.clone(),
            unit,
            values: vec![],
        });
        recorded.push((Source::Output(i), scale));
    }
    let n_samples = (plan.duration / ts).round() as usize;
    let mut breaks = plan.breakpoints.iter().copied().peekable();
    let mut values = Vec::new();
    let mut z = vec![0.0; model.nz()];
    let mut y = vec![0.0; model.ny()];
    let mut sw = vec![0.0; model.nswitch()];
    // With a continuous output the integrator steps over the samples (they
    // are read from its polynomial) and stops only at the breakpoints;
    // a noise injection, drawn each sample and held, makes every sample a
    // breakpoint.
    let per_sample_inputs = plan
        .faults
        .iter()
        .any(|f| matches!(f.kind, FaultKind::Noise { .. }));
    let dense = integ.has_dense_output() && !per_sample_inputs;
    let near = |a: f64, b: f64| (a - b).abs() <= 1e-12 * ts;
    for k in 0..=n_samples {
        let t = k as f64 * ts;
        if k > 0 {
            while let Some(&b) = breaks.peek() {
                if b < t - 1e-12 * ts {
                    plant.begin_stretch(b);
                    integ.advance(&mut plant, b)?;
                    hold_faults(&mut plant, plan, b, &integ.x, &mut rng, true)?;
                    integ.restart();
                    breaks.next();
                } else {
                    break;
                }
            }
            if dense {
                let stop = breaks
                    .peek()
                    .map_or(plan.duration, |&b| if near(b, t) { t } else { b })
                    .max(t);
                if plant.segment_end != stop {
                    plant.begin_stretch(stop);
                }
                integ.advance_output(&mut plant, t, stop)?;
            } else {
                plant.begin_stretch(t);
                integ.advance(&mut plant, t)?;
                integ.out.clone_from(&integ.x);
            }
            // An onset at the sample itself takes effect from here.
            if breaks.peek().is_some_and(|&b| near(b, t)) {
                hold_faults(&mut plant, plan, t, &integ.x, &mut rng, true)?;
                integ.restart();
                breaks.next();
            }
        } else {
            integ.out.clone_from(&integ.x);
        }
        if !dense || k == 0 {
            hold_faults(&mut plant, plan, t, &integ.x, &mut rng, dense)?;
        }
        let x_t = std::mem::take(&mut integ.out);
        // The signals at the sample.
        // The point the integrator stopped at was just solved (the
        // switching functions after its last step): reused.
        plant.at(t, &x_t)?;
        model.algebraics(&plant.ws, &mut z);
        model.observe(&mut plant.ws, &mut y, &mut sw);
        let value = |s: Source| match s {
            Source::Output(i) => y[i],
            Source::State(i) => x_t[i],
            Source::Algebraic(i) => z[i],
            Source::Input(i) => plant.u[i],
        };
        if let Some((mon, trace)) = monitor.as_mut() {
            values.clear();
            for &(src, scale, noise, quant) in &sources {
                let mut v = value(src);
                if let Some(s) = noise {
                    v += s * rng.gaussian();
                }
                if let Some(q) = quant {
                    v = (v / q).round() * q;
                }
                values.push(v / scale);
            }
            if k == 0 {
                mon.settle(&values);
            }
            trace.push(t, &values, mon);
        }
        if k % record_every == 0 {
            columns[0].values.push(t);
            for (c, &(src, scale)) in recorded.iter().enumerate() {
                columns[c + 1].values.push(value(src) / scale);
            }
        }
        integ.out = x_t;
    }
    Ok(Run {
        scenario: plan.name.clone(),
        method: method.describe(),
        columns,
        monitor: monitor.map(|(_, t)| t),
        stats: integ.stats,
        onsets: plan
            .faults
            .iter()
            .map(|f| (f.fault.clone(), f.onset))
            .collect(),
        final_state: integ.x.clone(),
        events: integ.event_times.clone(),
    })
}

/// At a stop point `t`: freeze stuck sensors at their onset and draw the
/// noise injections for the next sample period.
fn hold_faults(
    plant: &mut Plant<'_>,
    plan: &ScenarioPlan,
    t: f64,
    x: &[f64],
    rng: &mut Rng,
    onset_only: bool,
) -> Result<(), String> {
    plant.solved_at = None;
    // A stop point: the next stretch starts here, the faults as they are
    // from here on, the inputs at their right limit.
    plant.segment_start = t;
    plant.segment_end = f64::INFINITY;
    plant.input_cache.clear();
    for (k, f) in plan.faults.iter().enumerate() {
        match f.kind {
            FaultKind::Stuck if (t - f.onset).abs() <= 1e-12 * t.max(1.0) => {
                // Frozen at the true value at the onset: the sensed output,
                // or the command of the actuated input.
                plant.true_outputs(t, x)?;
                plant.held[k] = match (f.senses, f.acts_on) {
                    (Some(o), _) => plant.y[o],
                    (None, Some(j)) => plant.u_healthy[j],
                    (None, None) => unreachable!("stuck faults sense an output or act on an input"),
                };
            }
            FaultKind::Noise { sigma } if !onset_only && t >= f.onset => {
                plant.held[k] = sigma * rng.gaussian();
            }
            _ => {}
        }
    }
    Ok(())
}

fn find_source(m: &FlatModel, name: &str) -> Option<Source> {
    if let Some(i) = m.outputs.iter().position(|o| o.signal.name == name) {
        return Some(Source::Output(i));
    }
    if let Some(i) = m.states.iter().position(|s| s.name == name) {
        return Some(Source::State(i));
    }
    if let Some(i) = m.algebraics.iter().position(|s| s.name == name) {
        return Some(Source::Algebraic(i));
    }
    m.inputs
        .iter()
        .position(|s| s.signal.name == name)
        .map(Source::Input)
}

/// A scenario's function of time as a postfix program (the tree of
/// [`TimeFn`] walked once, constant arguments of the step functions
/// folded in): evaluated at every stage of the integrator.
#[derive(Clone, Debug)]
pub struct TimeProgram {
    code: Vec<TimeOp>,
    /// The stack depth evaluation needs.
    depth: usize,
}

#[derive(Clone, Debug)]
enum TimeOp {
    Const(f64),
    Time,
    Neg,
    Bin(fdic_grammar::ast::BinOp),
    Call(TimeFunc),
    Step(f64),
    Ramp(f64),
    Smoothstep(f64, f64),
    Pulse(f64, f64),
    Table(Vec<f64>, Vec<f64>),
}

impl TimeProgram {
    pub fn new(f: &TimeFn) -> TimeProgram {
        let mut code = Vec::new();
        // Post-order without recursion: (node, children done).
        let mut stack: Vec<(&TimeFn, bool)> = vec![(f, false)];
        while let Some((n, done)) = stack.pop() {
            let konst = |a: &TimeFn| match a {
                TimeFn::Const(c) => Some(*c),
                _ => None,
            };
            match n {
                TimeFn::Const(c) => code.push(TimeOp::Const(*c)),
                TimeFn::Time => code.push(TimeOp::Time),
                TimeFn::Table(ts, vs) => code.push(TimeOp::Table(ts.clone(), vs.clone())),
                TimeFn::Call(g, args)
                    if matches!(
                        g,
                        TimeFunc::Step | TimeFunc::Ramp | TimeFunc::Smoothstep | TimeFunc::Pulse
                    ) && args.iter().all(|a| konst(a).is_some()) =>
                {
                    let a: Vec<f64> = args.iter().filter_map(konst).collect();
                    code.push(match g {
                        TimeFunc::Step => TimeOp::Step(a[0]),
                        TimeFunc::Ramp => TimeOp::Ramp(a[0]),
                        TimeFunc::Smoothstep => TimeOp::Smoothstep(a[0], a[1]),
                        _ => TimeOp::Pulse(a[0], a[1]),
                    });
                }
                _ if done => code.push(match n {
                    TimeFn::Neg(_) => TimeOp::Neg,
                    TimeFn::Bin(op, _, _) => TimeOp::Bin(*op),
                    TimeFn::Call(g, _) => TimeOp::Call(*g),
                    _ => unreachable!("leaves are handled above"),
                }),
                TimeFn::Neg(a) => {
                    stack.push((n, true));
                    stack.push((a, false));
                }
                TimeFn::Bin(_, a, b) => {
                    stack.push((n, true));
                    stack.push((b, false));
                    stack.push((a, false));
                }
                TimeFn::Call(_, args) => {
                    stack.push((n, true));
                    for a in args.iter().rev() {
                        stack.push((a, false));
                    }
                }
            }
        }
        // The stack depth the program needs.
        let (mut sp, mut depth) = (0usize, 1usize);
        for op in &code {
            match op {
                TimeOp::Neg => {}
                TimeOp::Bin(_) => sp -= 1,
                TimeOp::Call(TimeFunc::Min | TimeFunc::Max) => sp -= 1,
                TimeOp::Call(_) => {}
                _ => {
                    sp += 1;
                    depth = depth.max(sp);
                }
            }
        }
        TimeProgram { code, depth }
    }

    /// The value at `t` (`stack` is scratch space, reused).
    pub fn eval(&self, t: f64, stack: &mut Vec<f64>) -> f64 {
        if stack.len() < self.depth {
            stack.resize(self.depth, 0.0);
        }
        self.eval_on(t, &mut stack[..self.depth])
    }

    fn eval_on(&self, t: f64, st: &mut [f64]) -> f64 {
        use fdic_grammar::ast::BinOp;
        let mut sp = 0usize;
        for op in &self.code {
            let v = match op {
                TimeOp::Const(c) => *c,
                TimeOp::Time => t,
                TimeOp::Neg => {
                    sp -= 1;
                    -st[sp]
                }
                TimeOp::Bin(b) => {
                    sp -= 2;
                    let (x, y) = (st[sp], st[sp + 1]);
                    match b {
                        BinOp::Add => x + y,
                        BinOp::Sub => x - y,
                        BinOp::Mul => x * y,
                        BinOp::Div => x / y,
                        BinOp::Pow => x.powf(y),
                    }
                }
                TimeOp::Call(g) => {
                    let two = matches!(g, TimeFunc::Min | TimeFunc::Max);
                    sp -= 1;
                    let y = st[sp];
                    let x = if two {
                        sp -= 1;
                        st[sp]
                    } else {
                        y
                    };
                    match g {
                        TimeFunc::Sin => y.sin(),
                        TimeFunc::Cos => y.cos(),
                        TimeFunc::Exp => y.exp(),
                        TimeFunc::Sqrt => y.sqrt(),
                        TimeFunc::Abs => y.abs(),
                        TimeFunc::Tanh => y.tanh(),
                        TimeFunc::Min => x.min(y),
                        TimeFunc::Max => x.max(y),
                        // Step functions always have constant arguments
                        // (folded into their own operations).
                        _ => f64::NAN,
                    }
                }
                TimeOp::Step(t0) => f64::from(u8::from(t >= *t0)),
                TimeOp::Ramp(t0) => (t - t0).max(0.0),
                TimeOp::Smoothstep(t0, w) => fdic_compiler::scenario::smoothstep(t, *t0, *w),
                TimeOp::Pulse(t0, w) => f64::from(u8::from(t >= *t0 && t < t0 + w)),
                TimeOp::Table(ts, vs) => fdic_compiler::scenario::table_value(ts, vs, t),
            };
            st[sp] = v;
            sp += 1;
        }
        st[0]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The postfix program gives the tree's values, bit for bit.
    #[test]
    fn time_programs_match_the_tree() {
        let src = "model M { input u : control; state x; der(x) = -x + u; }
            scenario S for M { duration 30 [s];
              input u = 15 [mm]*smoothstep(2 [s], 0.6 [s]) - ramp(1 [s])*3 [m/s] + step(4 [s])*2 [m]
                + pulse(5 [s], 1 [s])*1 [m] + max(sin(2*pi*0.3*t/1 [s]), -0.5)*1 [m] - (t/1 [s])^2*1 [m]
                + interp([0, 1 [s], 3 [s]], [0, 2 [m], -1 [m]]) + abs(cos(t/1 [s]))*exp(-t/10 [s])*1 [m]; }";
        let file = fdic_grammar::parse(src).unwrap();
        let m = fdic_compiler::lower(&file, "M").unwrap();
        let plan = fdic_compiler::scenario::lower_scenario(&file, "S", &m).unwrap();
        let f = &plan.inputs[0].2;
        let p = TimeProgram::new(f);
        let mut stack = Vec::new();
        for k in 0..3000 {
            let t = k as f64 * 0.01;
            assert_eq!(
                p.eval(t, &mut stack).to_bits(),
                f.eval(t).to_bits(),
                "t = {t}"
            );
        }
    }
}
