//! The flat symbolic model: what lowering produces from a `.ema` block and
//! what linearization, trimming and simulation consume. Instances are
//! flattened into dotted names (`g1.phi`), parameters are numbers, and every
//! equation is a residual `F(ẋ, x, z, u) = 0` in the expression DAG.

use crate::expr::{Arena, Mode, NodeId, Tape, VarId};
use crate::units::Dim;
use fdic_grammar::Span;
use serde::Serialize;

/// The role of an input, in Varga's order.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Role {
    Control,
    Disturbance,
    Fault,
    Noise,
    Aux,
}

impl Role {
    pub const ALL: [Role; 5] = [
        Role::Control,
        Role::Disturbance,
        Role::Fault,
        Role::Noise,
        Role::Aux,
    ];
    pub fn name(self) -> &'static str {
        match self {
            Role::Control => "control",
            Role::Disturbance => "disturbance",
            Role::Fault => "fault",
            Role::Noise => "noise",
            Role::Aux => "aux",
        }
    }
    pub fn parse(s: &str) -> Option<Role> {
        Role::ALL.into_iter().find(|r| r.name() == s)
    }
}

/// A named signal with its unit as written and its dimension.
#[derive(Clone, Debug)]
pub struct Signal {
    pub name: String,
    /// The unit as written in the source, e.g. `rad/s`.
    pub unit: Option<String>,
    /// SI scale of the declared unit (values are stored in SI).
    pub scale: f64,
    pub dim: Option<Dim>,
    pub doc: Option<String>,
    pub span: Span,
}

#[derive(Clone, Debug)]
pub struct Input {
    pub signal: Signal,
    pub role: Role,
    /// For an actuator fault, the input it acts on.
    pub acts_on: Option<String>,
    /// For a sensor fault, the output it acts on.
    pub senses: Option<String>,
}

#[derive(Clone, Debug)]
pub struct Output {
    pub signal: Signal,
    pub expr: NodeId,
}

#[derive(Clone, Debug)]
pub struct Equation {
    /// `lhs − rhs`.
    pub residual: NodeId,
    pub span: Span,
    /// The instance path the equation comes from (empty at top level).
    pub origin: String,
}

/// What a variable of the DAG stands for.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum VarKind {
    /// `der(x_i)` (or `x_i(k+1)` for a discrete model).
    Der(usize),
    State(usize),
    Algebraic(usize),
    Input(usize),
}

/// A value assignment in an operating point or trim, resolved to a variable.
#[derive(Clone, Debug)]
pub struct PointEntry {
    pub var: VarKind,
    pub value: f64,
    pub span: Span,
}

#[derive(Clone, Debug)]
pub struct OperatingPointDecl {
    pub name: String,
    pub span: Span,
    /// State, input and algebraic-variable values (algebraic ones are guesses).
    pub values: Vec<PointEntry>,
}

#[derive(Clone, Debug)]
pub struct TrimDecl {
    pub name: String,
    pub span: Span,
    /// Input values and guesses for unknowns.
    pub values: Vec<PointEntry>,
    /// States held at given values.
    pub fixed: Vec<PointEntry>,
    /// Inputs solved for (with their guesses in `values`).
    pub free: Vec<(usize, Span)>,
}

/// A parameter's unit: a bare number set for it (a model set's variant, a
/// `uniform` bound) is in this unit (`value_SI = value · scale`).
#[derive(Clone, Debug, PartialEq)]
pub struct ParameterUnit {
    pub name: String,
    /// SI value of one declared unit (1 when none is declared).
    pub scale: f64,
    /// Its dimension (`None`: not known, it depends on a signal without a unit).
    pub dim: Option<crate::units::Dim>,
    /// Whether the unit is declared (`parameter p [cm^2] = …`).
    pub declared: bool,
}

#[derive(Clone, Debug)]
pub struct FlatModel {
    pub name: String,
    pub doc: Option<String>,
    pub span: Span,
    pub arena: Arena,
    pub states: Vec<Signal>,
    pub algebraics: Vec<Signal>,
    /// Inputs in declaration order (not yet grouped by role).
    pub inputs: Vec<Input>,
    pub outputs: Vec<Output>,
    pub equations: Vec<Equation>,
    /// The variable table: `vars[id]` says what `Op::Var(id)` stands for.
    pub vars: Vec<VarKind>,
    pub der_var: Vec<VarId>,
    pub state_var: Vec<VarId>,
    pub alg_var: Vec<VarId>,
    pub input_var: Vec<VarId>,
    pub operating_points: Vec<OperatingPointDecl>,
    pub trims: Vec<TrimDecl>,
    /// `Some(Ts)` for a discrete-time model (`der(x)` then means `x(k+1)`).
    pub sample_time: Option<f64>,
    /// For a transfer block: the transfer matrix as written (rows = outputs).
    pub transfer: Option<Vec<Vec<crate::numerics::rational::Rational>>>,
    /// Expressions built from the matrices of `linear` and `transfer`
    /// blocks (equation residuals, outputs), with their exact coefficients
    /// on the variables: the linearization reads their Jacobian rows from
    /// here instead of differentiating dense sums.
    pub linear: std::collections::HashMap<crate::expr::NodeId, Vec<(crate::expr::VarId, f64)>>,
    /// Every parameter's SI value by dotted instance path (`dt.k2`).
    pub parameters: Vec<(String, f64)>,
    /// The unit of each parameter (as [`Self::parameters`], in order).
    pub parameter_units: Vec<ParameterUnit>,
    pub warnings: Vec<fdic_grammar::Diagnostic>,
}

/// A point of the model: derivatives, states, algebraic variables, inputs (SI units).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Point {
    pub xdot: Vec<f64>,
    pub x: Vec<f64>,
    pub z: Vec<f64>,
    pub u: Vec<f64>,
}

impl FlatModel {
    pub fn nx(&self) -> usize {
        self.states.len()
    }
    pub fn nz(&self) -> usize {
        self.algebraics.len()
    }
    pub fn nu(&self) -> usize {
        self.inputs.len()
    }
    pub fn ny(&self) -> usize {
        self.outputs.len()
    }

    pub fn zero_point(&self) -> Point {
        Point {
            xdot: vec![0.0; self.nx()],
            x: vec![0.0; self.nx()],
            z: vec![0.0; self.nz()],
            u: vec![0.0; self.nu()],
        }
    }

    /// The value vector indexed by `VarId` for a point.
    pub fn var_values(&self, p: &Point) -> Vec<f64> {
        self.vars
            .iter()
            .map(|k| match *k {
                VarKind::Der(i) => p.xdot[i],
                VarKind::State(i) => p.x[i],
                VarKind::Algebraic(i) => p.z[i],
                VarKind::Input(i) => p.u[i],
            })
            .collect()
    }

    pub fn var_name(&self, v: VarId) -> String {
        match self.vars[v as usize] {
            VarKind::Der(i) => format!("der({})", self.states[i].name),
            VarKind::State(i) => self.states[i].name.clone(),
            VarKind::Algebraic(i) => self.algebraics[i].name.clone(),
            VarKind::Input(i) => self.inputs[i].signal.name.clone(),
        }
    }

    /// Evaluate all equation residuals and outputs at a point in one mode.
    pub fn evaluate(&mut self, mode: Mode, p: &Point) -> (Vec<f64>, Vec<f64>) {
        let ev = Evaluator::new(self, mode);
        ev.eval(self, p)
    }

    /// Names of the inputs with a role, grouped in Varga's order.
    pub fn inputs_by_role(&self) -> Vec<(Role, Vec<usize>)> {
        Role::ALL
            .iter()
            .map(|&r| {
                (
                    r,
                    (0..self.nu())
                        .filter(|&i| self.inputs[i].role == r)
                        .collect(),
                )
            })
            .collect()
    }
}

/// Repeated evaluation of residuals and outputs of one model in one mode.
///
/// Rows with exact coefficients ([`FlatModel::linear`], the rows of
/// `linear` and `transfer` blocks) are sums `Σ c_k v_k`, evaluated from
/// their coefficients; the others from a tape of their expressions in the
/// mode.
pub struct Evaluator {
    tape: Tape,
    mode: Mode,
    neq: usize,
    /// Per row: `None` for the next tape root, else its coefficients.
    rows: Vec<Option<Vec<(VarId, f64)>>>,
}

impl Evaluator {
    pub fn new(m: &mut FlatModel, mode: Mode) -> Self {
        let nodes: Vec<NodeId> = m
            .equations
            .iter()
            .map(|e| e.residual)
            .chain(m.outputs.iter().map(|o| o.expr))
            .collect();
        let mut roots: Vec<NodeId> = Vec::with_capacity(nodes.len());
        let mut rows = Vec::with_capacity(nodes.len());
        for node in nodes {
            match m.linear.get(&node) {
                Some(row) => rows.push(Some(row.clone())),
                None => {
                    rows.push(None);
                    roots.push(m.arena.view(node, mode));
                }
            }
        }
        Evaluator {
            tape: m.arena.tape(&roots),
            mode,
            neq: m.equations.len(),
            rows,
        }
    }
    /// `(F, y)` at the point.
    pub fn eval(&self, m: &FlatModel, p: &Point) -> (Vec<f64>, Vec<f64>) {
        let vars = m.var_values(p);
        let mut scratch = Vec::new();
        let mut taped = Vec::new();
        m.arena
            .eval_tape(&self.tape, self.mode, &vars, &mut scratch, &mut taped);
        let mut taped = taped.into_iter();
        let mut out: Vec<f64> = self
            .rows
            .iter()
            .map(|r| match r {
                Some(coefs) => coefs.iter().map(|&(v, c)| c * vars[v as usize]).sum(),
                None => taped
                    .next()
                    .expect("one tape value per row without coefficients"),
            })
            .collect();
        let y = out.split_off(self.neq);
        (out, y)
    }
}
