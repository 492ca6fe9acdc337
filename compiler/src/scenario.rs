//! Scenarios: what a simulation of a model does, checked against the model.
//!
//! A `scenario NAME for MODEL { ... }` block gives the duration, the
//! integrator, inputs as functions of the time `t`, fault injections,
//! sensor noise and quantization on what the monitor samples, parameter
//! ranges for Monte Carlo runs, and the FDI specification whose bank
//! monitors the run. [`lower_scenario`] resolves every name and unit and
//! returns a [`ScenarioPlan`] in SI units; the runtime executes it.

use crate::model::{FlatModel, Role};
use crate::units::{resolve, Dim};
use fdic_grammar::ast::{BinOp, Expr, ExprKind, File, ScenarioItemKind};
use fdic_grammar::{Code, Diagnostic, Span};
use serde::Serialize;

/// A function of time built from the scenario's expression language.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub enum TimeFn {
    Const(f64),
    Time,
    Neg(Box<TimeFn>),
    Bin(#[serde(skip)] BinOp, Box<TimeFn>, Box<TimeFn>),
    Call(TimeFunc, Vec<TimeFn>),
    /// Piecewise-linear in `t`, held at the ends.
    Table(Vec<f64>, Vec<f64>),
}

/// The functions of scenario expressions.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum TimeFunc {
    Sin,
    Cos,
    Exp,
    Sqrt,
    Abs,
    Tanh,
    Min,
    Max,
    /// `step(t0)`: 0 before `t0`, 1 from `t0` on.
    Step,
    /// `ramp(t0)`: `max(t − t0, 0)`.
    Ramp,
    /// `smoothstep(t0, T)`: a raised cosine from 0 at `t0` to 1 at `t0 + T`.
    Smoothstep,
    /// `pulse(t0, T)`: 1 on `[t0, t0 + T)`, else 0.
    Pulse,
}

const FUNCS: &[(&str, TimeFunc, usize)] = &[
    ("sin", TimeFunc::Sin, 1),
    ("cos", TimeFunc::Cos, 1),
    ("exp", TimeFunc::Exp, 1),
    ("sqrt", TimeFunc::Sqrt, 1),
    ("abs", TimeFunc::Abs, 1),
    ("tanh", TimeFunc::Tanh, 1),
    ("min", TimeFunc::Min, 2),
    ("max", TimeFunc::Max, 2),
    ("step", TimeFunc::Step, 1),
    ("ramp", TimeFunc::Ramp, 1),
    ("smoothstep", TimeFunc::Smoothstep, 2),
    ("pulse", TimeFunc::Pulse, 2),
];

impl TimeFn {
    /// The value at time `t`.
    pub fn eval(&self, t: f64) -> f64 {
        match self {
            TimeFn::Const(c) => *c,
            TimeFn::Time => t,
            TimeFn::Neg(a) => -a.eval(t),
            TimeFn::Bin(op, a, b) => {
                let (a, b) = (a.eval(t), b.eval(t));
                match op {
                    BinOp::Add => a + b,
                    BinOp::Sub => a - b,
                    BinOp::Mul => a * b,
                    BinOp::Div => a / b,
                    BinOp::Pow => a.powf(b),
                }
            }
            TimeFn::Call(f, args) => {
                let a = |i: usize| args[i].eval(t);
                match f {
                    TimeFunc::Sin => a(0).sin(),
                    TimeFunc::Cos => a(0).cos(),
                    TimeFunc::Exp => a(0).exp(),
                    TimeFunc::Sqrt => a(0).sqrt(),
                    TimeFunc::Abs => a(0).abs(),
                    TimeFunc::Tanh => a(0).tanh(),
                    TimeFunc::Min => a(0).min(a(1)),
                    TimeFunc::Max => a(0).max(a(1)),
                    TimeFunc::Step => f64::from(u8::from(t >= a(0))),
                    TimeFunc::Ramp => (t - a(0)).max(0.0),
                    TimeFunc::Smoothstep => smoothstep(t, a(0), a(1)),
                    TimeFunc::Pulse => f64::from(u8::from(t >= a(0) && t < a(0) + a(1))),
                }
            }
            TimeFn::Table(ts, vs) => table_value(ts, vs, t),
        }
    }
}

/// A raised cosine from 0 at `t0` to 1 at `t0 + w`.
pub fn smoothstep(t: f64, t0: f64, w: f64) -> f64 {
    if t <= t0 {
        0.0
    } else if t >= t0 + w {
        1.0
    } else {
        0.5 * (1.0 - (std::f64::consts::PI * (t - t0) / w).cos())
    }
}

/// Piecewise-linear interpolation in `(ts, vs)` at `t`, held at the ends.
pub fn table_value(ts: &[f64], vs: &[f64], t: f64) -> f64 {
    let n = ts.len();
    if t <= ts[0] {
        return vs[0];
    }
    if t >= ts[n - 1] {
        return vs[n - 1];
    }
    let k = ts.partition_point(|&x| x <= t).clamp(1, n - 1) - 1;
    vs[k] + (t - ts[k]) * (vs[k + 1] - vs[k]) / (ts[k + 1] - ts[k])
}

/// How the simulator integrates.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
#[serde(tag = "method", rename_all = "lowercase")]
pub enum IntegratorSpec {
    Rk4 { step: f64 },
    Rosenbrock { rtol: f64, atol: f64, max_step: f64 },
    Radau { rtol: f64, atol: f64, max_step: f64 },
    Dopri5 { rtol: f64, atol: f64, max_step: f64 },
}

impl IntegratorSpec {
    /// The fixed step, or the largest step of an adaptive method (s).
    pub fn max_step(&self) -> f64 {
        match *self {
            IntegratorSpec::Rk4 { step } => step,
            IntegratorSpec::Rosenbrock { max_step, .. }
            | IntegratorSpec::Radau { max_step, .. }
            | IntegratorSpec::Dopri5 { max_step, .. } => max_step,
        }
    }

    /// The method's keyword in `integrator …;`.
    pub fn keyword(&self) -> &'static str {
        match self {
            IntegratorSpec::Rk4 { .. } => "rk4",
            IntegratorSpec::Rosenbrock { .. } => "rosenbrock",
            IntegratorSpec::Radau { .. } => "radau",
            IntegratorSpec::Dopri5 { .. } => "dopri5",
        }
    }
}

/// The fault signal an injection produces, from its onset on.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "lowercase")]
pub enum FaultKind {
    /// A constant offset.
    Bias { value: f64 },
    /// An offset growing at `rate` per second.
    Drift { rate: f64 },
    /// The sensed signal frozen at its value at the onset.
    Stuck,
    /// The sensed signal times `gain` (on an actuator: loss of
    /// effectiveness, the command times `gain`).
    Gain { gain: f64 },
    /// A bias `value` that comes and goes: on for the first `duty` fraction
    /// of every `period` seconds from the onset.
    Intermittent { value: f64, period: f64, duty: f64 },
    /// White noise of standard deviation `sigma`, drawn once per sample.
    Noise { sigma: f64 },
    /// A sinusoid added to the signal (an oscillatory failure), `frequency` in Hz.
    Oscillation { amplitude: f64, frequency: f64 },
}

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Injection {
    /// The fault input's name and index among the model's inputs.
    pub fault: String,
    pub input: usize,
    pub kind: FaultKind,
    pub onset: f64,
    /// For stuck and gain faults on a sensor: the sensed output's index.
    pub senses: Option<usize>,
    /// For stuck and gain faults on an actuator: the index of the input it
    /// acts on (among the model's inputs).
    pub acts_on: Option<usize>,
    pub span: Span,
}

impl ScenarioPlan {
    /// Every switch of an intermittent fault within the duration is a
    /// known breakpoint (the integrator stops there instead of finding the
    /// discontinuity); refused beyond [`MAX_INTERMITTENT_EDGES`].
    pub fn add_switching_breakpoints(&mut self) -> Result<(), (Span, String)> {
        let mut edges = Vec::new();
        for f in &self.faults {
            if let FaultKind::Intermittent { period, duty, .. } = f.kind {
                let n = 2.0 * ((self.duration - f.onset).max(0.0) / period).ceil();
                if n > MAX_INTERMITTENT_EDGES as f64 {
                    return Err((
                        f.span,
                        format!(
                            "`{}` would switch {n:.0} times in the run, more than {MAX_INTERMITTENT_EDGES}",
                            f.fault
                        ),
                    ));
                }
                let mut k = 0.0;
                while f.onset + k * period < self.duration {
                    edges.push(f.onset + (k + duty) * period);
                    edges.push(f.onset + (k + 1.0) * period);
                    k += 1.0;
                }
            }
        }
        self.breakpoints.extend(edges);
        self.breakpoints.retain(|&t| t > 0.0 && t < self.duration);
        self.breakpoints.sort_by(f64::total_cmp);
        self.breakpoints.dedup();
        Ok(())
    }

    /// Whether intermittent fault `f` is on at `t` (at or after its onset).
    pub fn intermittent_on(onset: f64, period: f64, duty: f64, t: f64) -> bool {
        // The phase within the period, robust to the rounding of the edges
        // (`onset + k·period` divided back may land just below k).
        let x = (t - onset) / period;
        let k = (x + 1e-9).floor();
        t >= onset - 1e-12 * onset.abs().max(1.0) && x - k < duty - 1e-9
    }
}

/// The checks after a scenario's statements (a duration, a step that fits
/// it), then the breakpoints of switching injections, sorted within the run.
fn finish_plan(
    mut plan: ScenarioPlan,
    mut diags: Vec<Diagnostic>,
    has_duration: bool,
    span: Span,
) -> Result<ScenarioPlan, Vec<Diagnostic>> {
    if !has_duration && diags.is_empty() {
        diags.push(bad(
            span,
            format!("scenario `{}` has no duration", plan.name),
            "add `duration 2 [s];`",
        ));
    }
    if let Some(d) = (diags.is_empty())
        .then(|| check_step(&plan, span))
        .flatten()
    {
        diags.push(d);
    }
    if !diags.is_empty() {
        return Err(diags);
    }
    plan.add_switching_breakpoints().map_err(|(span, msg)| {
        vec![bad(
            span,
            msg,
            "a longer period, or model the fault as `oscillation` or `noise`",
        )]
    })?;
    plan.breakpoints.retain(|&t| t > 0.0 && t < plan.duration);
    plan.breakpoints.sort_by(f64::total_cmp);
    plan.breakpoints.dedup();
    Ok(plan)
}

/// `input NAME = recorded("file.csv"[, "column"]);`, before the file is read.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct RecordedInput {
    pub input: String,
    /// Index among the model's inputs.
    pub index: usize,
    /// The path as written (relative to the model file).
    pub file: String,
    pub column: String,
    pub span: Span,
}

impl ScenarioPlan {
    /// Resolve a recorded input from its log's time stamps and values (SI):
    /// piecewise linear between samples; the log must cover the run.
    pub fn resolve_recorded(
        &mut self,
        k: usize,
        times: Vec<f64>,
        values: Vec<f64>,
    ) -> Result<(), String> {
        let rec = self.recorded[k].clone();
        let (Some(&t0), Some(&t1)) = (times.first(), times.last()) else {
            return Err(format!("`{}` has no samples", rec.file));
        };
        if t0 > 0.0 {
            return Err(format!(
                "the log `{}` starts at {} s, after the run's start at 0 s",
                rec.file,
                crate::pipeline::fmt_num(t0)
            ));
        }
        if t1 < self.duration {
            return Err(format!(
                "the log `{}` ends at {} s, before the run's end at {} s\n  help: a shorter `duration` (or `--duration`), or a longer log",
                rec.file,
                crate::pipeline::fmt_num(t1),
                crate::pipeline::fmt_num(self.duration)
            ));
        }
        self.recorded_until = Some(self.recorded_until.map_or(t1, |u: f64| u.min(t1)));
        self.inputs.retain(|(n, _, _)| *n != rec.input);
        self.inputs
            .push((rec.input, rec.index, TimeFn::Table(times, values)));
        Ok(())
    }
}

/// The most on/off switches of an intermittent fault in one run.
pub const MAX_INTERMITTENT_EDGES: usize = 100_000;

/// A parameter range for Monte Carlo runs.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Uncertain {
    pub parameter: String,
    pub nominal: f64,
    /// Uniform on `[lo, hi]` (SI).
    pub lo: f64,
    pub hi: f64,
}

/// A scenario resolved against its model, in SI units.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ScenarioPlan {
    pub name: String,
    pub model: String,
    pub doc: Option<String>,
    pub duration: f64,
    pub integrator: IntegratorSpec,
    /// The spacing of the recorded trajectories (the monitor's sample time
    /// when a bank monitors the run and none is given).
    pub output_step: Option<f64>,
    /// Inputs set by the scenario (index among the model's inputs); the
    /// others stay at the starting point's values.
    pub inputs: Vec<(String, usize, TimeFn)>,
    pub faults: Vec<Injection>,
    /// White noise (1σ) and quantization steps on sampled signals, by name.
    pub noise: Vec<(String, f64)>,
    pub quantization: Vec<(String, f64)>,
    pub monitor: Option<String>,
    /// Bank input name → the model signal it is measured from.
    pub measure: Vec<(String, String)>,
    pub uncertain: Vec<Uncertain>,
    pub seed: u64,
    /// The operating point or trim of the model to start from.
    pub start: Option<String>,
    /// Initial state values set by the scenario (state index, SI value).
    pub initial: Vec<(usize, f64)>,
    /// Times where an input changes abruptly (the integrator stops there).
    pub breakpoints: Vec<f64>,
    /// Inputs from CSV logs (`recorded(...)`), resolved by the front end
    /// (which reads the files) into `inputs`: none may remain at run time.
    pub recorded: Vec<RecordedInput>,
    /// The end of the shortest recorded log (s): the run may not go beyond.
    pub recorded_until: Option<f64>,
    /// Locate the zero crossings of the model's switching functions
    /// (`integrator ..., events = 0` turns it off).
    pub locate_events: bool,
}

/// The default fixed step (20 µs: RK4 resolves modes up to a few kHz).
pub const DEFAULT_RK4_STEP: f64 = 20e-6;
/// The adaptive methods' default relative tolerance (per step).
pub const DEFAULT_RTOL: f64 = 1e-6;
/// The relative tolerances an adaptive method accepts: `[lo, hi)`.
pub const RTOL_RANGE: (f64, f64) = (1e-14, 1.0);
/// The adaptive methods' default absolute tolerance (state units, SI).
pub const DEFAULT_ATOL: f64 = 1e-9;
/// The adaptive methods' default largest step (s): switching functions
/// are checked at the end of each step.
pub const DEFAULT_MAX_STEP: f64 = 1e-3;

/// The integrator of a scenario that names none: Radau IIA 5 at the
/// default tolerances (error-controlled, stiff or not).
pub const DEFAULT_INTEGRATOR: IntegratorSpec = IntegratorSpec::Radau {
    rtol: DEFAULT_RTOL,
    atol: DEFAULT_ATOL,
    max_step: DEFAULT_MAX_STEP,
};

fn bad(span: Span, msg: impl Into<String>, hint: &str) -> Diagnostic {
    Diagnostic::error(Code::BadScenario, span, msg).hint(hint)
}

/// A dimension, or `None` for a bare number (it adapts).
type D = Option<Dim>;

fn same(a: D, b: D, span: Span, what: &str) -> Result<D, Diagnostic> {
    match (a, b) {
        (Some(x), Some(y)) if x != y => Err(Diagnostic::error(
            Code::UnitMismatch,
            span,
            format!("{what} of `{x}` and `{y}`"),
        )
        .hint("both sides need the same dimension")),
        (Some(x), _) | (_, Some(x)) => Ok(Some(x)),
        _ => Ok(None),
    }
}

fn dimensionless(d: D, span: Span, what: &str) -> Result<(), Diagnostic> {
    match d {
        Some(x) if !x.is_none() => Err(Diagnostic::error(
            Code::DimensionedArgument,
            span,
            format!("{what} has dimension `{x}`"),
        )
        .hint("the argument of this function must be dimensionless (write e.g. `sin(2*pi*0.5*t)` with t in seconds)")),
        _ => Ok(()),
    }
}

/// `PARAMETER = uniform(lo, hi) | relative(lo, hi)` (scenarios' Monte
/// Carlo ranges, model sets): the range in SI, checked against the model's
/// parameters (`relative` takes factors of the nominal value).
pub fn parameter_range(
    m: &FlatModel,
    p: &fdic_grammar::ast::Path,
    e: &Expr,
) -> Result<Uncertain, Diagnostic> {
    let n = p.dotted();
    let Some(&(_, nominal)) = m.parameters.iter().find(|(k, _)| *k == n) else {
        return Err(unknown_parameter(m, p));
    };
    let ExprKind::Call { func, args } = &e.kind else {
        return Err(bad(
            e.span,
            "expected `uniform(lo, hi)` or `relative(lo, hi)`",
            "e.g. `uncertain dt.k2 = relative(0.8, 1.3);`",
        ));
    };
    if args.len() != 2 || !(func.name == "uniform" || func.name == "relative") {
        return Err(bad(e.span, "expected `uniform(lo, hi)` or `relative(lo, hi)`", "`uniform` takes bounds in the parameter's unit, `relative` factors of its nominal value"));
    }
    let (a, b) = if func.name == "relative" {
        let (a, da) = constant(&args[0], "the lower factor")?;
        let (b, db) = constant(&args[1], "the upper factor")?;
        for (d, arg) in [(da, &args[0]), (db, &args[1])] {
            if d.is_some_and(|d| !d.is_none()) {
                return Err(bad(
                    arg.span,
                    "`relative` takes factors of the nominal value (dimensionless)",
                    "e.g. `relative(0.8, 1.3)`; bounds in units are `uniform(lo, hi)`",
                ));
            }
        }
        (a, b)
    } else {
        (
            parameter_value(m, p, &args[0], "the lower bound")?,
            parameter_value(m, p, &args[1], "the upper bound")?,
        )
    };
    if a > b {
        return Err(bad(
            e.span,
            "the lower bound is above the upper bound",
            "write `(lo, hi)`",
        ));
    }
    let (lo, hi) = if func.name == "relative" {
        (a * nominal, b * nominal)
    } else {
        (a, b)
    };
    Ok(Uncertain {
        parameter: n,
        nominal,
        lo: lo.min(hi),
        hi: lo.max(hi),
    })
}

/// A value for parameter `p` of `m`, in SI: a number with a unit must be of
/// the parameter's dimension; a bare number is in the parameter's declared
/// unit (`uniform(20, 30)` on a `[cm^2]` parameter is 20 to 30 cm²).
pub fn parameter_value(
    m: &FlatModel,
    p: &fdic_grammar::ast::Path,
    e: &Expr,
    what: &str,
) -> Result<f64, Diagnostic> {
    let n = p.dotted();
    let Some(pu) = m.parameter_units.iter().find(|u| u.name == n) else {
        return Err(unknown_parameter(m, p));
    };
    let (v, d) = constant(e, what)?;
    match d {
        None => Ok(v * pu.scale),
        Some(d) => match pu.dim {
            Some(want) if want != d => Err(Diagnostic::error(
                Code::UnitMismatch,
                e.span,
                format!("`{n}` is in `{want}`, {what} in `{d}`"),
            )
            .hint("write the value in the parameter's unit (a bare number is taken in its declared unit)")),
            _ => Ok(v),
        },
    }
}

/// "`w` is not WHAT", with the closest of `words` (the block's statements).
pub fn unknown_statement(
    w: &fdic_grammar::ast::Ident,
    what: &str,
    listed: &str,
    words: &[&str],
) -> Diagnostic {
    // A statement whose keyword is right but whose form is not
    // (`duration;`): a syntax error of that statement, not an unknown one.
    if words.contains(&w.name.as_str()) {
        return Diagnostic::error(
            Code::Syntax,
            w.span,
            format!("this `{}` statement does not parse", w.name),
        )
        .label("the statement starting here")
        .hint(format!(
            "`{}` is one of the {listed}; its form is in docs/language.md (Scenarios, Model sets and robust tuning)",
            w.name
        ));
    }
    Diagnostic::error(
        Code::UnknownKeyword,
        w.span,
        format!("`{}` is not {what}", w.name),
    )
    .suggest(
        &w.name,
        words.iter().copied(),
        Some(format!("{listed}: {}", words.join(", "))),
    )
}

/// "`M` has no parameter `p`", with the closest parameter names.
pub fn unknown_parameter(m: &FlatModel, p: &fdic_grammar::ast::Path) -> Diagnostic {
    let n = p.dotted();
    Diagnostic::error(
        Code::UnknownOverride,
        p.span,
        format!("`{}` has no parameter `{n}`", m.name),
    )
    .suggest(
        &n,
        m.parameters.iter().map(|(k, _)| k.as_str()),
        Some("parameters are named by their instance path, e.g. `dt.k2`".into()),
    )
}

/// A constant with its unit, in SI (`None` for a bare number).
pub fn constant_value(e: &Expr, what: &str) -> Result<(f64, Option<Dim>), Diagnostic> {
    constant(e, what)
}

/// A constant of a time expression (onset times, table entries), in SI.
fn constant(e: &Expr, what: &str) -> Result<(f64, D), Diagnostic> {
    let (f, d) = time_fn(e, &mut Vec::new())?;
    if contains_time(&f) {
        return Err(bad(
            e.span,
            format!("{what} must be a constant"),
            "write a number with its unit, e.g. `1 [s]`",
        ));
    }
    let v = f.eval(0.0);
    if !v.is_finite() {
        return Err(bad(
            e.span,
            format!("{what} is not finite ({v})"),
            "write a finite constant",
        ));
    }
    Ok((v, d))
}

fn contains_time(f: &TimeFn) -> bool {
    match f {
        TimeFn::Const(_) => false,
        TimeFn::Time | TimeFn::Table(..) => true,
        TimeFn::Neg(a) => contains_time(a),
        TimeFn::Bin(_, a, b) => contains_time(a) || contains_time(b),
        TimeFn::Call(f, args) => {
            matches!(
                f,
                TimeFunc::Step | TimeFunc::Ramp | TimeFunc::Smoothstep | TimeFunc::Pulse
            ) || args.iter().any(contains_time)
        }
    }
}

fn time_dim() -> Dim {
    Dim::base(2)
}

fn time_arg(e: &Expr, what: &str) -> Result<f64, Diagnostic> {
    let (v, d) = constant(e, what)?;
    if let Some(d) = d {
        if d != time_dim() {
            return Err(Diagnostic::error(
                Code::UnitMismatch,
                e.span,
                format!("{what} in `{d}`, which is not a time"),
            )
            .hint("write seconds, plain or with a unit such as `[ms]`"));
        }
    }
    Ok(v)
}

/// Lower a scenario expression of `t` (with its dimension), collecting the
/// times where it changes abruptly.
/// (Long, about 180 lines: one arm per expression kind — numbers, `t`,
/// names, operators, `interp`, the time functions — each with its
/// dimension rule.)
pub fn time_fn(e: &Expr, breaks: &mut Vec<f64>) -> Result<(TimeFn, D), Diagnostic> {
    Ok(match &e.kind {
        ExprKind::Number { value, unit } => match unit {
            None => (TimeFn::Const(*value), None),
            Some(u) => {
                let r = resolve(u)?;
                (TimeFn::Const(value * r.scale), Some(r.dim))
            }
        },
        ExprKind::Name(p) if p.parts.len() == 1 && p.parts[0].name == "t" => {
            (TimeFn::Time, Some(time_dim()))
        }
        ExprKind::Name(p) if p.parts.len() == 1 && p.parts[0].name == "pi" => {
            (TimeFn::Const(std::f64::consts::PI), None)
        }
        ExprKind::Name(p) => {
            return Err(Diagnostic::error(
                Code::UnknownName,
                p.span,
                format!("unknown name `{}` in a scenario expression", p.dotted()),
            )
            .hint("scenario expressions use the time `t`, `pi`, numbers with units and the functions step, ramp, smoothstep, pulse, interp, sin, cos, exp, sqrt, abs, tanh, min, max"))
        }
        ExprKind::Neg(a) => {
            let (f, d) = time_fn(a, breaks)?;
            (TimeFn::Neg(Box::new(f)), d)
        }
        ExprKind::Binary(op, a, b) => {
            let (fa, da) = time_fn(a, breaks)?;
            let (fb, db) = time_fn(b, breaks)?;
            let d = match op {
                BinOp::Add | BinOp::Sub => same(da, db, e.span, "a sum")?,
                BinOp::Mul => match (da, db) {
                    (Some(x), Some(y)) => Some(x.mul(y)),
                    (x, None) | (None, x) => x,
                },
                BinOp::Div => match (da, db) {
                    (Some(x), Some(y)) => Some(x.div(y)),
                    (x, None) => x,
                    (None, Some(y)) => Some(Dim::NONE.div(y)),
                },
                BinOp::Pow => {
                    dimensionless(db, b.span, "an exponent")?;
                    match (da, &fb) {
                        (Some(x), TimeFn::Const(k)) if *k == k.round() => Some(x.powi(*k as i32)),
                        (Some(x), _) if !x.is_none() => {
                            return Err(Diagnostic::error(
                                Code::BadExponent,
                                b.span,
                                "a quantity with a unit raised to a non-integer or variable power",
                            )
                            .hint("use an integer constant exponent"))
                        }
                        (x, _) => x,
                    }
                }
            };
            (TimeFn::Bin(*op, Box::new(fa), Box::new(fb)), d)
        }
        ExprKind::Call { func, args } if func.name == "interp" => {
            let rows = |a: &Expr| -> Result<(Vec<f64>, D), Diagnostic> {
                let ExprKind::Matrix(rows) = &a.kind else {
                    return Err(bad(a.span, "expected a list `[v0, v1, ...]`", "e.g. units go on each entry: `interp([0, 1 [s], 2 [s]], [0, 5 [mm], 5 [mm]])`"));
                };
                let mut out = Vec::new();
                let mut dim = None;
                for e in rows.iter().flatten() {
                    let (v, d) = constant(e, "a table entry")?;
                    dim = same(dim, d, e.span, "table entries")?;
                    out.push(v);
                }
                Ok((out, dim))
            };
            if args.len() != 2 {
                return Err(Diagnostic::error(
                    Code::Arity,
                    func.span,
                    format!("`interp` takes 2 arguments (times, values), got {}", args.len()),
                )
                .hint("write `interp([t0, t1, ...], [v0, v1, ...])`"));
            }
            let (ts, dt) = rows(&args[0])?;
            let (vs, dv) = rows(&args[1])?;
            if let Some(d) = dt {
                if d != time_dim() {
                    return Err(bad(args[0].span, "the first list of `interp` holds times", "write seconds"));
                }
            }
            if ts.len() != vs.len() || ts.len() < 2 {
                return Err(Diagnostic::error(
                    Code::BadTable,
                    e.span,
                    format!("a table of {} times and {} values", ts.len(), vs.len()),
                )
                .hint("give at least two times and one value per time"));
            }
            if ts.windows(2).any(|w| w[1] <= w[0]) {
                return Err(Diagnostic::error(
                    Code::BadTable,
                    args[0].span,
                    "the times of a table must increase strictly",
                )
                .hint("sort the times and remove repeated ones"));
            }
            breaks.extend(&ts);
            (TimeFn::Table(ts, vs), dv)
        }
        ExprKind::Call { func, args } => {
            let Some(&(_, f, arity)) = FUNCS.iter().find(|(n, _, _)| *n == func.name) else {
                let mut d = Diagnostic::error(
                    Code::UnknownFunction,
                    func.span,
                    format!("unknown function `{}` in a scenario expression", func.name),
                );
                d = d.suggest(
                    &func.name,
                    FUNCS.iter().map(|(n, _, _)| *n).chain(["interp"]),
                    Some("functions of time: step, ramp, smoothstep, pulse, interp; and sin, cos, exp, sqrt, abs, tanh, min, max".into()),
                );
                return Err(d);
            };
            if args.len() != arity {
                return Err(Diagnostic::error(
                    Code::Arity,
                    func.span,
                    format!("`{}` takes {arity} argument(s), got {}", func.name, args.len()),
                ));
            }
            match f {
                TimeFunc::Step | TimeFunc::Ramp | TimeFunc::Smoothstep | TimeFunc::Pulse => {
                    let t0 = time_arg(&args[0], "the start time")?;
                    let mut vals = vec![TimeFn::Const(t0)];
                    breaks.push(t0);
                    if arity == 2 {
                        let w = time_arg(&args[1], "the duration")?;
                        if w <= 0.0 {
                            return Err(bad(args[1].span, format!("the duration must be positive (got {w})"), "e.g. `smoothstep(2 [s], 0.6 [s])`"));
                        }
                        breaks.push(t0 + w);
                        vals.push(TimeFn::Const(w));
                    }
                    let d = match f {
                        TimeFunc::Ramp => Some(time_dim()),
                        _ => None,
                    };
                    (TimeFn::Call(f, vals), d)
                }
                TimeFunc::Min | TimeFunc::Max => {
                    let (a, da) = time_fn(&args[0], breaks)?;
                    let (b, db) = time_fn(&args[1], breaks)?;
                    let d = same(da, db, e.span, "`min`/`max`")?;
                    (TimeFn::Call(f, vec![a, b]), d)
                }
                TimeFunc::Abs => {
                    let (a, d) = time_fn(&args[0], breaks)?;
                    (TimeFn::Call(f, vec![a]), d)
                }
                TimeFunc::Sqrt => {
                    let (a, d) = time_fn(&args[0], breaks)?;
                    let d = match d {
                        Some(x) => Some(x.sqrt().ok_or_else(|| {
                            Diagnostic::error(Code::DimensionedArgument, args[0].span, format!("the square root of `{x}`"))
                        })?),
                        None => None,
                    };
                    (TimeFn::Call(f, vec![a]), d)
                }
                _ => {
                    let (a, d) = time_fn(&args[0], breaks)?;
                    dimensionless(d, args[0].span, "the argument")?;
                    (TimeFn::Call(f, vec![a]), None)
                }
            }
        }
        ExprKind::Imag(_) | ExprKind::Matrix(_) => {
            return Err(bad(e.span, "expected a real expression of the time `t`", "e.g. `15 [mm]*smoothstep(2 [s], 0.6 [s])`"))
        }
    })
}

/// The signals of a model a scenario may name: outputs, states, algebraic
/// variables and inputs, by flat name.
pub fn signal_names(m: &FlatModel) -> Vec<String> {
    m.outputs
        .iter()
        .map(|o| o.signal.name.clone())
        .chain(m.states.iter().map(|s| s.name.clone()))
        .chain(m.algebraics.iter().map(|s| s.name.clone()))
        .chain(m.inputs.iter().map(|s| s.signal.name.clone()))
        .collect()
}

/// "`n` is not a KIND of MODEL", with the closest names and the list.
fn not_one_of(
    span: Span,
    n: &str,
    (article, kind): (&str, &str),
    model: &str,
    names: &[&str],
) -> Diagnostic {
    Diagnostic::error(
        Code::UnknownName,
        span,
        format!("`{n}` is not {article} {kind} of `{model}`"),
    )
    .suggest(
        n,
        names.iter().copied(),
        Some(format!("its {kind}s are: {}", names.join(", "))),
    )
}

fn unknown_signal(span: Span, name: &str, what: &str, names: &[String]) -> Diagnostic {
    Diagnostic::error(
        Code::UnknownName,
        span,
        format!("{what} `{name}` is not a signal of the model"),
    )
    .label("not an output, state, variable or input")
    .suggest(name, names.iter().map(|s| s.as_str()), None)
}

/// "No scenario named …", with the closest names.
pub fn unknown_scenario(file: &File, name: &str) -> Diagnostic {
    let names: Vec<&str> = file
        .scenarios
        .iter()
        .map(|s| s.name.name.as_str())
        .collect();
    let list = if names.is_empty() {
        "(none)".to_string()
    } else {
        names.join(", ")
    };
    Diagnostic::error(
        Code::UnknownModel,
        Span::default(),
        format!("no scenario named `{name}` in the file"),
    )
    .suggest(
        name,
        names.iter().copied(),
        Some(format!("scenarios: {list}")),
    )
}

/// Resolve the scenario `name` of `file` against its model (lowered by the caller).
pub fn lower_scenario(
    file: &File,
    name: &str,
    m: &FlatModel,
) -> Result<ScenarioPlan, Vec<Diagnostic>> {
    let Some(sc) = file.scenario(name) else {
        return Err(vec![unknown_scenario(file, name)]);
    };
    let mut diags = Vec::new();
    let mut plan = ScenarioPlan::new(sc);
    let items = scenario_items(file, sc)?;
    let signals = signal_names(m);
    let input_index = |n: &str| m.inputs.iter().position(|i| i.signal.name == n);
    // An input a scenario may set (`input NAME = ...;`): not a fault.
    let settable_input = |p: &fdic_grammar::ast::Path| -> Result<(String, usize), Diagnostic> {
        let n = p.dotted();
        let Some(i) = input_index(&n) else {
            let names: Vec<&str> = m.inputs.iter().map(|i| i.signal.name.as_str()).collect();
            return Err(not_one_of(p.span, &n, ("an", "input"), &m.name, &names));
        };
        if m.inputs[i].role == Role::Fault {
            return Err(bad(
                p.span,
                format!("`{n}` is a fault"),
                "inject faults with `fault NAME = bias(...) at T;`",
            ));
        }
        Ok((n, i))
    };
    let mut has_duration = false;
    for item in &items {
        let r: Result<(), Diagnostic> = (|| {
            match &item.kind {
                ScenarioItemKind::Duration(e) => {
                    let v = time_arg(e, "the duration")?;
                    if v <= 0.0 {
                        return Err(bad(
                            e.span,
                            format!("the duration must be positive (got {v})"),
                            "e.g. `duration 2 [s];`",
                        ));
                    }
                    plan.duration = v;
                    has_duration = true;
                }
                ScenarioItemKind::Integrator(method, opts) => {
                    let (spec, events) = integrator_spec(method, opts)?;
                    plan.integrator = spec;
                    if let Some(e) = events {
                        plan.locate_events = e;
                    }
                }
                ScenarioItemKind::Input(p, e) => {
                    let (n, i) = settable_input(p)?;
                    let (f, d) = time_fn(e, &mut plan.breakpoints)?;
                    check_dim(d, m.inputs[i].signal.dim, e.span, &n)?;
                    plan.inputs.retain(|(k, _, _)| *k != n);
                    plan.recorded.retain(|r| r.input != n);
                    plan.inputs.push((n, i, f));
                }
                ScenarioItemKind::InputRecorded(p, file, column, at) => {
                    let (n, i) = settable_input(p)?;
                    let rec = recorded_input(n, i, file, column.as_ref(), *at)?;
                    plan.inputs.retain(|(k, _, _)| *k != rec.input);
                    plan.recorded.retain(|r| r.input != rec.input);
                    plan.recorded.push(rec);
                }
                ScenarioItemKind::Fault {
                    target,
                    kind,
                    args,
                    at,
                } => {
                    let inj = injection(m, target, kind, args, at, item.span)?;
                    plan.faults.retain(|f| f.fault != inj.fault);
                    plan.breakpoints.push(inj.onset);
                    plan.faults.push(inj);
                }
                ScenarioItemKind::Noise(p, e) | ScenarioItemKind::Quantization(p, e) => {
                    let n = p.dotted();
                    if !signals.contains(&n) {
                        return Err(unknown_signal(p.span, &n, "noise on", &signals));
                    }
                    let noise = matches!(item.kind, ScenarioItemKind::Noise(..));
                    let v = noise_amount(e, noise)?;
                    let list = if noise {
                        &mut plan.noise
                    } else {
                        &mut plan.quantization
                    };
                    list.retain(|(k, _)| *k != n);
                    list.push((n, v));
                }
                ScenarioItemKind::Monitor(s) => plan.monitor = Some(monitored_spec(file, s)?),
                ScenarioItemKind::Measure(b, p) => {
                    let n = p.dotted();
                    if !signals.contains(&n) {
                        return Err(unknown_signal(p.span, &n, "the measured signal", &signals));
                    }
                    plan.measure.retain(|(k, _)| *k != b.name);
                    plan.measure.push((b.name.clone(), n));
                }
                ScenarioItemKind::Uncertain(p, e) => {
                    let u = parameter_range(m, p, e)?;
                    plan.uncertain.retain(|x| x.parameter != u.parameter);
                    plan.uncertain.push(u);
                }
                ScenarioItemKind::Seed(e) => plan.seed = seed(e)?,
                ScenarioItemKind::Start(p) => plan.start = Some(start_point(m, p)?),
                ScenarioItemKind::OutputStep(e) => {
                    let v = time_arg(e, "the output step")?;
                    if v <= 0.0 {
                        return Err(bad(
                            e.span,
                            "the output step must be positive",
                            "e.g. `output_step 1 [ms];`",
                        ));
                    }
                    plan.output_step = Some(v);
                }
                ScenarioItemKind::Extends(_) => {}
                ScenarioItemKind::Initial(p, e) => {
                    let (i, v) = initial_value(m, p, e)?;
                    plan.initial.retain(|(k, _)| *k != i);
                    plan.initial.push((i, v));
                }
                ScenarioItemKind::Unknown(w) => {
                    return Err(unknown_statement(
                        w,
                        "a scenario statement",
                        "scenario statements",
                        fdic_grammar::parser::SCENARIO_STATEMENT_KEYWORDS,
                    ));
                }
            }
            Ok(())
        })();
        if let Err(d) = r {
            diags.push(d);
        }
    }
    finish_plan(plan, diags, has_duration, sc.name.span)
}

/// `input NAME = recorded("file.csv"[, "column"]);`: the log's file named.
fn recorded_input(
    n: String,
    index: usize,
    file: &str,
    column: Option<&String>,
    at: Span,
) -> Result<RecordedInput, Diagnostic> {
    if file.trim().is_empty() {
        return Err(bad(
            at,
            "the log's file name is empty",
            "e.g. `recorded(\"logs/run.csv\")`",
        ));
    }
    Ok(RecordedInput {
        column: column.cloned().unwrap_or_else(|| n.clone()),
        input: n,
        index,
        file: file.to_string(),
        span: at,
    })
}

/// The amount of `noise SIGNAL = σ;` (non-negative) or `quantization
/// SIGNAL = q;` (positive).
fn noise_amount(e: &Expr, noise: bool) -> Result<f64, Diagnostic> {
    let (v, _) = constant(e, "the amount")?;
    if v < 0.0 || (!noise && v == 0.0) {
        return Err(bad(
            e.span,
            format!(
                "the amount must be {} (got {v})",
                if noise { "non-negative" } else { "positive" }
            ),
            "e.g. `noise y_w = 0.5 [rad/s];`",
        ));
    }
    Ok(v)
}

/// `monitor SPEC;`: a specification of the file.
fn monitored_spec(file: &File, s: &fdic_grammar::ast::Ident) -> Result<String, Diagnostic> {
    if file.spec(&s.name).is_none() {
        let names: Vec<&str> = file.specs.iter().map(|s| s.name.name.as_str()).collect();
        return Err(Diagnostic::error(
            Code::UnknownModel,
            s.span,
            format!("no FDI specification named `{}`", s.name),
        )
        .suggest(&s.name, names.iter().copied(), None));
    }
    Ok(s.name.clone())
}

/// `seed N;`: a non-negative integer (exact in a double).
fn seed(e: &Expr) -> Result<u64, Diagnostic> {
    let (v, _) = constant(e, "the seed")?;
    if v < 0.0 || v != v.trunc() || v > 2f64.powi(53) {
        return Err(bad(
            e.span,
            "the seed must be a non-negative integer",
            "e.g. `seed 42;`",
        ));
    }
    Ok(v as u64)
}

/// `start POINT;`: an operating point or trim of the model.
fn start_point(m: &FlatModel, p: &fdic_grammar::ast::Ident) -> Result<String, Diagnostic> {
    let known = m
        .operating_points
        .iter()
        .map(|o| o.name.clone())
        .chain(m.trims.iter().map(|t| t.name.clone()))
        .collect::<Vec<_>>();
    if !known.contains(&p.name) {
        return Err(Diagnostic::error(
            Code::UnknownName,
            p.span,
            format!("`{}` has no operating point or trim `{}`", m.name, p.name),
        )
        .suggest(&p.name, known.iter().map(|s| s.as_str()), None));
    }
    Ok(p.name.clone())
}

/// `initial STATE = value;`: the state's index and value (in its unit).
fn initial_value(
    m: &FlatModel,
    p: &fdic_grammar::ast::Path,
    e: &Expr,
) -> Result<(usize, f64), Diagnostic> {
    let n = p.dotted();
    let Some(i) = m.states.iter().position(|s| s.name == n) else {
        let names: Vec<&str> = m.states.iter().map(|s| s.name.as_str()).collect();
        return Err(not_one_of(p.span, &n, ("a", "state"), &m.name, &names));
    };
    let (v, d) = constant(e, "the initial value")?;
    check_dim(d, m.states[i].dim, e.span, &n)?;
    Ok((i, v))
}

impl ScenarioPlan {
    /// The plan of a scenario before its statements: the defaults.
    fn new(sc: &fdic_grammar::ast::Scenario) -> ScenarioPlan {
        ScenarioPlan {
            name: sc.name.name.clone(),
            model: sc.model.name.clone(),
            doc: sc.doc.clone(),
            duration: 0.0,
            integrator: DEFAULT_INTEGRATOR,
            output_step: None,
            inputs: vec![],
            faults: vec![],
            noise: vec![],
            quantization: vec![],
            monitor: None,
            measure: vec![],
            uncertain: vec![],
            seed: 1,
            start: None,
            initial: vec![],
            breakpoints: vec![],
            recorded: vec![],
            recorded_until: None,
            locate_events: true,
        }
    }
}

/// `integrator rk4, step = …;` or `integrator rosenbrock, rtol = …, atol = …,
/// max_step = …;`, with `events = 0 | 1` (whether switching events are
/// located; `None` when not given).
fn integrator_spec(
    method: &fdic_grammar::ast::Ident,
    opts: &[(fdic_grammar::ast::Ident, Expr)],
) -> Result<(IntegratorSpec, Option<bool>), Diagnostic> {
    let get = |key: &str, default: f64, time: bool| -> Result<f64, Diagnostic> {
        match opts.iter().find(|(k, _)| k.name == key) {
            None => Ok(default),
            Some((_, e)) => {
                let v = if time {
                    time_arg(e, key)?
                } else {
                    constant(e, key)?.0
                };
                if v > 0.0 {
                    Ok(v)
                } else {
                    Err(bad(
                        e.span,
                        format!("`{key}` must be positive (got {v})"),
                        "give a positive value",
                    ))
                }
            }
        }
    };
    let mut events = None;
    let allowed: &[&str] = match method.name.as_str() {
        "rk4" => &["step", "events"],
        "rosenbrock" | "radau" | "dopri5" => &["rtol", "atol", "max_step", "events"],
        other => {
            return Err(bad(method.span, format!("unknown integrator `{other}`"), "integrators are `radau` (adaptive Radau IIA 5, stiff or not: `rtol`, `atol`, `max_step`; the default), `dopri5` (adaptive Dormand–Prince 5(4), explicit, for non-stiff models), `rk4` (fixed step, `step = 20 [us]`) and `rosenbrock` (adaptive order 2(3), stiff)"));
        }
    };
    if let Some((k, _)) = opts
        .iter()
        .find(|(k, _)| !allowed.contains(&k.name.as_str()))
    {
        return Err(bad(
            k.span,
            format!("`{}` is not an option of `{}`", k.name, method.name),
            &format!("its options are: {}", allowed.join(", ")),
        ));
    }
    if let Some((_, e)) = opts.iter().find(|(k, _)| k.name == "events") {
        let (v, _) = constant(e, "events")?;
        if v != 0.0 && v != 1.0 {
            return Err(bad(
                e.span,
                "`events` is 1 (locate the switching events) or 0 (step over them)",
                "e.g. `integrator rk4, step = 20 [us], events = 0;`",
            ));
        }
        events = Some(v == 1.0);
    }
    let spec = if method.name == "rk4" {
        IntegratorSpec::Rk4 {
            step: get("step", DEFAULT_RK4_STEP, true)?,
        }
    } else if method.name == "dopri5" {
        IntegratorSpec::Dopri5 {
            rtol: get("rtol", DEFAULT_RTOL, false)?,
            atol: get("atol", DEFAULT_ATOL, false)?,
            max_step: get("max_step", DEFAULT_MAX_STEP, true)?,
        }
    } else if method.name == "radau" {
        IntegratorSpec::Radau {
            rtol: get("rtol", DEFAULT_RTOL, false)?,
            atol: get("atol", DEFAULT_ATOL, false)?,
            max_step: get("max_step", DEFAULT_MAX_STEP, true)?,
        }
    } else {
        IntegratorSpec::Rosenbrock {
            rtol: get("rtol", DEFAULT_RTOL, false)?,
            atol: get("atol", DEFAULT_ATOL, false)?,
            max_step: get("max_step", DEFAULT_MAX_STEP, true)?,
        }
    };
    if let Some((k, e)) = opts.iter().find(|(k, _)| k.name == "rtol") {
        let r = constant(e, "rtol")?.0;
        if !(RTOL_RANGE.0..RTOL_RANGE.1).contains(&r) {
            return Err(bad(
                e.span,
                format!(
                    "`{}` is {r:e}: a relative tolerance is at least {:e} (rounding, about 50 times the machine epsilon, sets the floor) and below {}",
                    k.name, RTOL_RANGE.0, RTOL_RANGE.1
                ),
                "e.g. `rtol = 1e-6` (the default) or `rtol = 1e-9`",
            ));
        }
    }
    Ok((spec, events))
}

/// `fault NAME = KIND(args) at T;`: the injection of a fault input of `m`
/// (its onset is a breakpoint of the run).
fn injection(
    m: &FlatModel,
    target: &fdic_grammar::ast::Path,
    kind: &fdic_grammar::ast::Ident,
    args: &[Expr],
    at: &Expr,
    span: Span,
) -> Result<Injection, Diagnostic> {
    let n = target.dotted();
    let Some(i) = m
        .inputs
        .iter()
        .position(|x| x.signal.name == n && x.role == Role::Fault)
    else {
        let names: Vec<&str> = m
            .inputs
            .iter()
            .filter(|i| i.role == Role::Fault)
            .map(|i| i.signal.name.as_str())
            .collect();
        return Err(not_one_of(target.span, &n, ("a", "fault"), &m.name, &names));
    };
    let onset = time_arg(at, "the onset")?;
    if onset < 0.0 {
        return Err(bad(
            at.span,
            "the onset must not be negative",
            "e.g. `at 1 [s]`",
        ));
    }
    let dim = m.inputs[i].signal.dim;
    let fk = fault_kind(kind, args, &n, dim)?;
    let senses = m.inputs[i]
        .senses
        .as_ref()
        .and_then(|o| m.outputs.iter().position(|x| &x.signal.name == o));
    let acts_on = m.inputs[i]
        .acts_on
        .as_ref()
        .and_then(|u| m.inputs.iter().position(|x| &x.signal.name == u));
    if matches!(fk, FaultKind::Stuck | FaultKind::Gain { .. })
        && senses.is_none()
        && acts_on.is_none()
    {
        return Err(bad(kind.span, format!("`{}` needs a sensor fault or an actuator fault on a model input; `{n}` is neither", kind.name), "stuck and gain injections act on the sensed output or on the actuated input; use bias, drift, intermittent, noise or oscillation for this fault"));
    }
    Ok(Injection {
        fault: n,
        input: i,
        kind: fk,
        onset,
        senses,
        acts_on,
        span,
    })
}

/// The injection `KIND(args)` of fault `n` (unit `dim`): bias, drift, stuck,
/// gain, intermittent, noise or oscillation, its arguments checked.
fn fault_kind(
    kind: &fdic_grammar::ast::Ident,
    args: &[Expr],
    n: &str,
    dim: Option<Dim>,
) -> Result<FaultKind, Diagnostic> {
    let argc = |k: usize| -> Result<(), Diagnostic> {
        if args.len() == k {
            Ok(())
        } else {
            Err(Diagnostic::error(
                Code::Arity,
                kind.span,
                format!("`{}` takes {k} argument(s), got {}", kind.name, args.len()),
            ))
        }
    };
    let amount = |k: usize, per_second: bool| -> Result<f64, Diagnostic> {
        let (v, d) = constant(&args[k], "the amount")?;
        let d = if per_second {
            d.map(|x| x.mul(time_dim()))
        } else {
            d
        };
        check_dim(d, dim, args[k].span, n)?;
        Ok(v)
    };
    let fk = match kind.name.as_str() {
        "bias" => {
            argc(1)?;
            FaultKind::Bias {
                value: amount(0, false)?,
            }
        }
        "drift" => {
            argc(1)?;
            FaultKind::Drift {
                rate: amount(0, true)?,
            }
        }
        "stuck" => {
            argc(0)?;
            FaultKind::Stuck
        }
        "gain" => {
            argc(1)?;
            let (g, d) = constant(&args[0], "the gain")?;
            dimensionless(d, args[0].span, "the gain")?;
            FaultKind::Gain { gain: g }
        }
        "intermittent" => {
            argc(3)?;
            let value = amount(0, false)?;
            let period = time_arg(&args[1], "the period")?;
            let (duty, d) = constant(&args[2], "the duty cycle")?;
            dimensionless(d, args[2].span, "the duty cycle")?;
            if !(period.is_finite() && period > 0.0) {
                return Err(bad(
                    args[1].span,
                    "the period must be positive",
                    "e.g. `intermittent(1 [mm], 2 [s], 0.25)`: on for 0.5 s of every 2 s",
                ));
            }
            if !(duty > 0.0 && duty <= 1.0) {
                return Err(bad(
                    args[2].span,
                    format!("the duty cycle must be in (0, 1] (got {duty})"),
                    "the fraction of each period the fault is on, e.g. 0.25",
                ));
            }
            FaultKind::Intermittent {
                value,
                period,
                duty,
            }
        }
        "noise" => {
            argc(1)?;
            let s = amount(0, false)?;
            if s < 0.0 {
                return Err(bad(
                    args[0].span,
                    "a standard deviation must not be negative",
                    "e.g. `noise(0.5 [rad/s])`",
                ));
            }
            FaultKind::Noise { sigma: s }
        }
        "oscillation" => {
            argc(2)?;
            let a = amount(0, false)?;
            let (f, d) = constant(&args[1], "the frequency")?;
            if let Some(d) = d {
                if d != Dim::NONE.div(time_dim()) {
                    return Err(Diagnostic::error(
                        Code::UnitMismatch,
                        args[1].span,
                        format!("a frequency in `{d}`"),
                    )
                    .hint("write it in Hz"));
                }
            }
            let rad = matches!(&args[1].kind, ExprKind::Number { unit: Some(u), .. } if u.factors.iter().any(|(s, _, _)| s == "rad"));
            let hz = if rad { f / std::f64::consts::TAU } else { f };
            if hz.is_nan() || hz <= 0.0 {
                return Err(bad(
                    args[1].span,
                    "the frequency must be positive",
                    "e.g. `oscillation(1 [mm], 5 [Hz])`",
                ));
            }
            FaultKind::Oscillation {
                amplitude: a,
                frequency: hz,
            }
        }
        other => {
            let d = Diagnostic::error(Code::UnknownFaultKind, kind.span, format!("unknown fault injection `{other}`"))
                    .suggest(other, ["bias", "drift", "stuck", "gain", "intermittent", "noise", "oscillation"], Some("injections: bias(v), drift(rate), stuck(), gain(g), intermittent(v, period, duty), noise(sigma), oscillation(amplitude, frequency)".into()));
            return Err(d);
        }
    };
    Ok(fk)
}

/// The statements of a scenario with those of its bases first (`extends`),
/// checked for unknown and cyclic bases and for repeated settings within
/// one block (a later block may replace its base's settings).
fn scenario_items(
    file: &File,
    sc: &fdic_grammar::ast::Scenario,
) -> Result<Vec<fdic_grammar::ast::ScenarioItem>, Vec<Diagnostic>> {
    let mut chain = vec![sc];
    let mut cur = sc;
    while let Some((base, span)) = cur.items.iter().find_map(|i| match &i.kind {
        ScenarioItemKind::Extends(b) => Some((b.name.clone(), b.span)),
        _ => None,
    }) {
        let Some(b) = file.scenario(&base) else {
            let names: Vec<&str> = file
                .scenarios
                .iter()
                .map(|s| s.name.name.as_str())
                .collect();
            return Err(vec![Diagnostic::error(
                Code::UnknownName,
                span,
                format!("no scenario named `{base}` to extend"),
            )
            .suggest(&base, names.iter().copied(), None)]);
        };
        if chain.iter().any(|c| c.name.name == base) {
            return Err(vec![Diagnostic::error(
                Code::BadScenario,
                span,
                format!(
                    "scenario `{}` extends itself through `{base}`",
                    sc.name.name
                ),
            )
            .hint("remove the cycle of `extends`")]);
        }
        if b.model.name != sc.model.name {
            return Err(vec![Diagnostic::error(
                Code::BadScenario,
                span,
                format!(
                    "`{base}` is a scenario for `{}`, not `{}`",
                    b.model.name, sc.model.name
                ),
            )
            .hint("a scenario extends scenarios of the same model")]);
        }
        chain.push(b);
        cur = b;
    }
    let mut diags = Vec::new();
    for s in &chain {
        let mut seen: Vec<(String, Span)> = Vec::new();
        for i in &s.items {
            let key = match &i.kind {
                ScenarioItemKind::Input(p, _) | ScenarioItemKind::InputRecorded(p, ..) => {
                    p.dotted()
                }
                ScenarioItemKind::Fault { target, .. } => target.dotted(),
                ScenarioItemKind::Extends(_) => "extends".to_string(),
                ScenarioItemKind::Initial(p, _) => format!("initial {}", p.dotted()),
                _ => continue,
            };
            if let Some((_, first)) = seen.iter().find(|(k, _)| *k == key) {
                diags.push(
                    Diagnostic::error(
                        Code::Duplicate,
                        i.span,
                        format!("`{key}` is set twice in scenario `{}`", s.name.name),
                    )
                    .label("set again here")
                    .related(*first, "first set here"),
                );
            } else {
                seen.push((key, i.span));
            }
        }
    }
    if !diags.is_empty() {
        return Err(diags);
    }
    Ok(chain
        .iter()
        .rev()
        .flat_map(|s| s.items.iter().cloned())
        .collect())
}

/// The most steps a run may take (a step far too small for the duration
/// would run for hours).
pub const MAX_STEPS: f64 = 1e9;

/// The most samples a run may record (`duration / output_step`).
pub const MAX_SAMPLES: f64 = 1e8;

fn check_step(plan: &ScenarioPlan, span: Span) -> Option<Diagnostic> {
    use crate::pipeline::fmt_num;
    let (step, what) = match plan.integrator {
        IntegratorSpec::Rk4 { step } => (step, "steps"),
        other => (other.max_step(), "a largest step"),
    };
    if plan.duration / step > MAX_STEPS {
        return Some(bad(
            span,
            format!(
                "{} s at {what} of {} s is more than {MAX_STEPS:e} steps",
                fmt_num(plan.duration),
                fmt_num(step)
            ),
            "use a larger step (or `max_step`), or a shorter duration",
        ));
    }
    match plan.output_step {
        Some(o) if plan.duration / o > MAX_SAMPLES => Some(bad(
            span,
            format!(
                "{} s at an output step of {} s is more than {MAX_SAMPLES:e} samples",
                fmt_num(plan.duration),
                fmt_num(o)
            ),
            "use a larger `output_step`, or a shorter duration",
        )),
        _ => None,
    }
}

fn check_dim(got: D, want: Option<Dim>, span: Span, name: &str) -> Result<(), Diagnostic> {
    match (got, want) {
        (Some(g), Some(w)) if g != w => Err(Diagnostic::error(
            Code::UnitMismatch,
            span,
            format!("`{name}` is in `{w}`, the value in `{g}`"),
        )
        .hint("write the value in the signal's unit (a bare number is taken in SI)")),
        _ => Ok(()),
    }
}
