//! The residual bank at run time: one discrete step of every filter, the
//! residual evaluation and the isolation decision. This is the reference
//! semantics of the generated code (`fdic compile`), operation for
//! operation, so that simulation and embedded code cannot drift apart.
//!
//! One step, with `w` the inputs in declared units:
//!
//! 1. if any `w_k` is NaN or infinite: the state is left as it was, the
//!    previous outputs are returned with status [`StepStatus::NonFiniteInput`];
//! 2. `v_k = scale_k · (w_k − offset_k)` (deviations from the operating point, SI);
//! 3. per residual `i` (order `n`, state `x`):
//!    `r = Σ_j C_j x_j + Σ_k D_k v_k`, then `x⁺_l = Σ_j A_lj x_j + Σ_k B_lk v_k`
//!    from the old `x`; every sum over the nonzero coefficients only, in
//!    this order, starting from its first product (an empty sum is 0);
//! 4. evaluation (Varga's `FDSystem`): `re ← γ·re + |r|`, `θ = α·|r| + β·re`;
//!    the count of consecutive samples with `θ ≥ τ` (capped at the
//!    persistence `P`); the residual fires when the count reaches `P`;
//! 5. if any residual, evaluation or new filter state is NaN or infinite
//!    (finite inputs can overflow): the state is put back as it was before
//!    the step, the previous outputs are returned with status
//!    [`StepStatus::Overflow`] (nothing latches on a non-finite value);
//! 6. decision: no residual fired → no fault; the fired pattern equal to
//!    the signature column of exactly one fault → that fault; otherwise an
//!    unknown combination. With `hysteresis R` a fired residual stays fired
//!    while `θ ≥ R·τ`; with `latch` the first decision naming one fault is
//!    the decision until reset ([`Logic`]).

use fdic_compiler::bank::FilterBank;

/// The isolation decision of one step.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Decision {
    NoFault,
    /// The fault of this index in [`FilterBank::faults`].
    Fault(usize),
    /// Residuals fired in a pattern that is no single fault's signature.
    Unknown,
}

impl Decision {
    /// The generated code's integer code: 0 none, `j + 1` fault `j`, −1 unknown.
    pub fn code(self) -> i32 {
        match self {
            Decision::NoFault => 0,
            Decision::Fault(j) => j as i32 + 1,
            Decision::Unknown => -1,
        }
    }
}

/// Whether the step ran.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum StepStatus {
    Ok,
    /// An input was NaN or infinite: nothing was updated.
    NonFiniteInput,
    /// Finite inputs made a residual, an evaluation or a filter state
    /// overflow (or NaN) inside the step: the state was left as it was
    /// before the step and the previous outputs are returned.
    Overflow,
}

impl StepStatus {
    pub fn code(self) -> i32 {
        match self {
            StepStatus::Ok => 0,
            StepStatus::NonFiniteInput => 1,
            StepStatus::Overflow => 2,
        }
    }
}

/// The outputs of one step.
#[derive(Clone, Debug, PartialEq)]
pub struct StepOutput {
    pub residuals: Vec<f64>,
    pub theta: Vec<f64>,
    pub fired: Vec<bool>,
    pub decision: Decision,
    pub status: StepStatus,
}

/// A product's operand: the old state or the scaled input.
#[derive(Clone, Copy)]
enum Operand {
    X(usize),
    V(usize),
}

/// `Σ coefficient · operand` over the nonzero coefficients, in order.
type Sum = Vec<(f64, Operand)>;

struct Filter {
    n: usize,
    /// The residual's sum, then one per state.
    r: Sum,
    rows: Vec<Sum>,
    threshold: f64,
}

fn sum_of(x_part: &[f64], v_part: &[f64]) -> Sum {
    x_part
        .iter()
        .enumerate()
        .map(|(j, &c)| (c, Operand::X(j)))
        .chain(v_part.iter().enumerate().map(|(k, &c)| (c, Operand::V(k))))
        .filter(|(c, _)| *c != 0.0)
        .collect()
}

fn eval(sum: &Sum, x: &[f64], v: &[f64]) -> f64 {
    let term = |(c, o): &(f64, Operand)| {
        c * match *o {
            Operand::X(j) => x[j],
            Operand::V(k) => v[k],
        }
    };
    let mut it = sum.iter();
    match it.next() {
        None => 0.0,
        Some(t) => it.fold(term(t), |acc, t| acc + term(t)),
    }
}

/// A running bank (see the module documentation).
pub struct Monitor {
    scale: Vec<f64>,
    offset: Vec<f64>,
    filters: Vec<Filter>,
    /// Signature columns: `signature[i][j]`, residual i sees fault j.
    signature: Vec<Vec<bool>>,
    alpha: f64,
    beta: f64,
    gamma: f64,
    /// Consecutive samples above threshold before a residual fires.
    pub persistence: u32,
    /// How fired residuals release and decisions hold.
    pub logic: Logic,
    /// The latched fault (with [`Logic::latch`]).
    latched: Option<usize>,
    x: Vec<Vec<f64>>,
    re: Vec<f64>,
    count: Vec<u32>,
    last: StepOutput,
}

impl Monitor {
    /// A monitor of a discrete bank, at rest (zero state).
    pub fn new(bank: &FilterBank) -> Result<Monitor, String> {
        if bank.sample_time().is_none() {
            return Err(format!(
                "bank `{}` is continuous: the runtime steps discrete filters (add `sample_time` to the specification)",
                bank.name()
            ));
        }
        let filters: Vec<Filter> = bank
            .residuals()
            .iter()
            .map(|r| {
                let f = &r.filter;
                let m = bank.inputs().len();
                let zeros = vec![0.0; m];
                Filter {
                    n: f.order(),
                    r: sum_of(
                        f.c.first().map_or(&[][..], |c| &c[..]),
                        f.d.first().map_or(&zeros[..], |d| &d[..]),
                    ),
                    rows: (0..f.order()).map(|l| sum_of(&f.a[l], &f.b[l])).collect(),
                    threshold: r.threshold,
                }
            })
            .collect();
        let ev = bank.evaluation();
        let nres = filters.len();
        let mut m = Monitor {
            scale: bank.inputs().iter().map(|i| i.scale).collect(),
            offset: bank.inputs().iter().map(|i| i.offset).collect(),
            x: filters.iter().map(|f| vec![0.0; f.n]).collect(),
            filters,
            signature: bank
                .residuals()
                .iter()
                .map(|r| r.signature.clone())
                .collect(),
            alpha: ev.alpha,
            beta: ev.beta,
            gamma: ev.gamma,
            persistence: ev.persistence,
            logic: Logic::of(&ev),
            latched: None,
            re: vec![0.0; nres],
            count: vec![0; nres],
            last: StepOutput {
                residuals: vec![0.0; nres],
                theta: vec![0.0; nres],
                fired: vec![false; nres],
                decision: Decision::NoFault,
                status: StepStatus::Ok,
            },
        };
        m.reset();
        Ok(m)
    }

    /// Back to rest: zero filter states, evaluation and counts.
    pub fn reset(&mut self) {
        for x in &mut self.x {
            x.iter_mut().for_each(|v| *v = 0.0);
        }
        self.re.iter_mut().for_each(|v| *v = 0.0);
        self.count.iter_mut().for_each(|v| *v = 0);
        self.latched = None;
        let n = self.filters.len();
        self.last = StepOutput {
            residuals: vec![0.0; n],
            theta: vec![0.0; n],
            fired: vec![false; n],
            decision: Decision::NoFault,
            status: StepStatus::Ok,
        };
    }

    /// Start settled on a constant input: every filter state at its fixed
    /// point `x = A x + B v` for the inputs `w` (declared units), as a
    /// monitor switched on while the plant is in a steady state, instead of
    /// at rest with the transient that zero states give. A filter with a
    /// pole at 1 (no unique fixed point) stays at zero; `false` then, or
    /// for a non-finite input.
    pub fn settle(&mut self, w: &[f64]) -> bool {
        assert_eq!(w.len(), self.scale.len(), "one value per bank input");
        if w.iter().any(|x| !x.is_finite()) {
            return false;
        }
        let v: Vec<f64> = (0..w.len())
            .map(|k| self.scale[k] * (w[k] - self.offset[k]))
            .collect();
        let mut all = true;
        for (i, f) in self.filters.iter().enumerate() {
            let n = f.n;
            if n == 0 {
                continue;
            }
            // (I − A) x = B v, A and B v from the sums.
            let mut m = vec![0.0; n * n];
            let mut rhs = vec![0.0; n];
            let zero = vec![0.0; n];
            for l in 0..n {
                rhs[l] = eval(&f.rows[l], &zero, &v);
                let mut unit = vec![0.0; n];
                for j in 0..n {
                    unit[j] = 1.0;
                    let a_lj = eval(&f.rows[l], &unit, &vec![0.0; v.len()]);
                    unit[j] = 0.0;
                    m[l * n + j] = f64::from(u8::from(l == j)) - a_lj;
                }
            }
            let mut piv = vec![0; n];
            if crate::compiled::lu_solve(&mut m, n, &mut piv, &mut rhs)
                && rhs.iter().all(|x| x.is_finite())
            {
                self.x[i].copy_from_slice(&rhs);
            } else {
                all = false;
            }
        }
        all
    }

    /// One sample: `w` holds the bank's inputs in declared units, in order.
    pub fn step(&mut self, w: &[f64]) -> StepOutput {
        assert_eq!(w.len(), self.scale.len(), "one value per bank input");
        if w.iter().any(|x| !x.is_finite()) {
            let mut out = self.last.clone();
            out.status = StepStatus::NonFiniteInput;
            return out;
        }
        let v: Vec<f64> = (0..w.len())
            .map(|k| self.scale[k] * (w[k] - self.offset[k]))
            .collect();
        let nres = self.filters.len();
        let mut out = StepOutput {
            residuals: vec![0.0; nres],
            theta: vec![0.0; nres],
            fired: vec![false; nres],
            decision: Decision::NoFault,
            status: StepStatus::Ok,
        };
        let saved = (self.x.clone(), self.re.clone(), self.count.clone());
        let mut finite = true;
        for (i, f) in self.filters.iter().enumerate() {
            let x = &mut self.x[i];
            let r = eval(&f.r, x, &v);
            let xn: Vec<f64> = f.rows.iter().map(|row| eval(row, x, &v)).collect();
            debug_assert_eq!(xn.len(), f.n);
            x.copy_from_slice(&xn);
            let mag = if r < 0.0 { -r } else { r };
            self.re[i] = self.gamma * self.re[i] + mag;
            let theta = self.alpha * mag + self.beta * self.re[i];
            out.residuals[i] = r;
            out.theta[i] = theta;
            out.fired[i] = self.logic.count(&mut self.count[i], theta, f.threshold);
            finite &= theta.is_finite()
                && r.is_finite()
                && self.re[i].is_finite()
                && xn.iter().all(|x| x.is_finite());
        }
        if !finite {
            (self.x, self.re, self.count) = saved;
            let mut out = self.last.clone();
            out.status = StepStatus::Overflow;
            return out;
        }
        out.decision = self
            .logic
            .hold(&mut self.latched, decide(&out.fired, &self.signature));
        self.last = out.clone();
        out
    }
}

/// The decision logic after the evaluation: persistence, hysteresis,
/// latch (the bank's [`Evaluation`](fdic_compiler::fdispec::Evaluation)).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Logic {
    pub persistence: u32,
    /// A fired residual stays fired while `θ ≥ release·τ` (1: no hysteresis).
    pub release: f64,
    /// The first decision naming one fault holds until reset.
    pub latch: bool,
}

impl Logic {
    pub fn of(ev: &fdic_compiler::fdispec::Evaluation) -> Logic {
        Logic {
            persistence: ev.persistence,
            release: ev.release,
            latch: ev.latch,
        }
    }

    /// One residual and sample: a fired residual (count at `P`) whose `θ`
    /// is still at least `release·τ` stays fired; otherwise
    /// [`count_step`].
    pub fn count(&self, count: &mut u32, theta: f64, threshold: f64) -> bool {
        if self.release < 1.0 && *count >= self.persistence && theta >= self.release * threshold {
            return true;
        }
        count_step(count, theta, threshold, self.persistence)
    }

    /// The decision after the latch: once a decision names one fault, that
    /// fault (until reset).
    pub fn hold(&self, latched: &mut Option<usize>, d: Decision) -> Decision {
        if !self.latch {
            return d;
        }
        match (*latched, d) {
            (Some(j), _) => Decision::Fault(j),
            (None, Decision::Fault(j)) => {
                *latched = Some(j);
                d
            }
            _ => d,
        }
    }
}

/// The decision rule of one residual and sample: the count of consecutive
/// samples with `θ ≥ τ` (capped at the persistence `P`); fired when it
/// reaches `P`.
pub fn count_step(count: &mut u32, theta: f64, threshold: f64, persistence: u32) -> bool {
    if theta >= threshold {
        if *count < persistence {
            *count += 1;
        }
    } else {
        *count = 0;
    }
    *count >= persistence
}

/// The isolation decision from the fired residuals and the signature matrix.
pub fn decide(fired: &[bool], signature: &[Vec<bool>]) -> Decision {
    if !fired.iter().any(|&f| f) {
        return Decision::NoFault;
    }
    let nf = signature.first().map_or(0, |r| r.len());
    let mut found = None;
    for j in 0..nf {
        if (0..fired.len()).all(|i| signature[i][j] == fired[i]) {
            if found.is_some() {
                return Decision::Unknown;
            }
            found = Some(j);
        }
    }
    found.map_or(Decision::Unknown, Decision::Fault)
}
