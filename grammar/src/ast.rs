//! The abstract syntax tree of a `.ema` file. Every node keeps the byte span of
//! the text it came from, so later passes can point at it.

use crate::diag::Span;

#[derive(Clone, Debug, PartialEq)]
pub struct Ident {
    pub name: String,
    pub span: Span,
}

/// A dotted name such as `g1.phi_in`.
#[derive(Clone, Debug, PartialEq)]
pub struct Path {
    pub parts: Vec<Ident>,
    pub span: Span,
}

impl Path {
    pub fn dotted(&self) -> String {
        self.parts
            .iter()
            .map(|p| p.name.as_str())
            .collect::<Vec<_>>()
            .join(".")
    }
}

/// A unit expression: a product of named units raised to integer powers.
#[derive(Clone, Debug, PartialEq)]
pub struct UnitExpr {
    /// `(name, exponent, span)`; the name `1` stands for the dimensionless unit.
    pub factors: Vec<(String, i32, Span)>,
    pub span: Span,
}

impl UnitExpr {
    /// The unit written back as `a*b^2/c`.
    pub fn text(&self) -> String {
        let mut num = Vec::new();
        let mut den = Vec::new();
        for (n, e, _) in &self.factors {
            let (list, e) = if *e < 0 {
                (&mut den, -e)
            } else {
                (&mut num, *e)
            };
            list.push(if e == 1 {
                n.clone()
            } else {
                format!("{n}^{e}")
            });
        }
        let top = if num.is_empty() {
            "1".to_string()
        } else {
            num.join("*")
        };
        if den.is_empty() {
            top
        } else {
            format!("{top}/{}", den.join("/"))
        }
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BinOp {
    Add,
    Sub,
    Mul,
    Div,
    Pow,
}

#[derive(Clone, Debug, PartialEq)]
pub enum ExprKind {
    Number {
        value: f64,
        unit: Option<UnitExpr>,
    },
    /// An imaginary number `value·i` (`3i`).
    Imag(f64),
    Name(Path),
    Neg(Box<Expr>),
    Binary(BinOp, Box<Expr>, Box<Expr>),
    Call {
        func: Ident,
        args: Vec<Expr>,
    },
    Matrix(Vec<Vec<Expr>>),
}

#[derive(Clone, Debug, PartialEq)]
pub struct Expr {
    pub kind: ExprKind,
    pub span: Span,
}

#[derive(Clone, Debug, PartialEq)]
pub struct NamedArg {
    pub name: Ident,
    pub value: Expr,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SignalKind {
    State,
    Var,
    Input,
    Output,
}

#[derive(Clone, Debug, PartialEq)]
pub struct TableRow {
    pub name: Ident,
    pub values: Vec<Expr>,
    pub unit: Option<UnitExpr>,
    pub span: Span,
}

#[derive(Clone, Debug, PartialEq)]
pub enum TrimEntry {
    /// `name = value;`: an input value (or a guess for an unknown).
    Set(Path, Expr),
    /// `fix state = value;`: a state held at a value.
    Fix(Path, Expr),
    /// `free input [= guess];`: an input solved for.
    Free(Path, Option<Expr>),
    /// Two words at the start of an entry, the first not a keyword.
    Unknown(Ident),
}

#[derive(Clone, Debug, PartialEq)]
pub enum StmtKind {
    Parameter {
        name: Ident,
        unit: Option<UnitExpr>,
        value: Expr,
        doc: Option<String>,
    },
    Signal {
        kind: SignalKind,
        names: Vec<Ident>,
        unit: Option<UnitExpr>,
        /// The role of an input (`control`, `disturbance`, ...).
        role: Option<Ident>,
        /// The defining expression of an output.
        value: Option<Expr>,
        doc: Option<String>,
    },
    Fault {
        name: Ident,
        unit: Option<UnitExpr>,
        kind: Ident,
        target: Path,
        doc: Option<String>,
    },
    Let {
        name: Ident,
        value: Expr,
    },
    /// `instance NAME = MODEL(overrides);`, or `instance NAME = series(K,
    /// P);` (then `compose` is the composition and `model` its operator).
    Instance {
        name: Ident,
        model: Ident,
        overrides: Vec<NamedArg>,
        compose: Option<Compose>,
        doc: Option<String>,
    },
    Table {
        name: Ident,
        rows: Vec<TableRow>,
        doc: Option<String>,
    },
    OperatingPoint {
        name: Ident,
        entries: Vec<TrimEntry>,
        doc: Option<String>,
    },
    Trim {
        name: Ident,
        entries: Vec<TrimEntry>,
        doc: Option<String>,
    },
    Equation {
        lhs: Expr,
        rhs: Expr,
    },
    /// Two words at the start of a statement, the first not a keyword.
    Unknown {
        word: Ident,
    },
}

#[derive(Clone, Debug, PartialEq)]
pub struct Stmt {
    pub kind: StmtKind,
    pub span: Span,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BlockKind {
    /// Equations with parameters, signals, instances.
    Model,
    /// A linear block given by descriptor matrices.
    Linear,
    /// A transfer-function matrix in `s` or `z`.
    Transfer,
}

impl BlockKind {
    pub fn keyword(self) -> &'static str {
        match self {
            BlockKind::Model => "model",
            BlockKind::Linear => "linear",
            BlockKind::Transfer => "transfer",
        }
    }
}

#[derive(Clone, Debug, PartialEq)]
pub struct Block {
    pub kind: BlockKind,
    pub name: Ident,
    pub doc: Option<String>,
    /// For transfer blocks: the variable (`s` or `z`) and named arguments (`Ts = ...`).
    pub variable: Option<Ident>,
    pub args: Vec<NamedArg>,
    pub stmts: Vec<Stmt>,
    pub span: Span,
}

impl Block {
    /// A discrete-time block: a transfer block in `z` or with `Ts = ...`, or a
    /// linear block with a `Ts = ...;` statement.
    pub fn is_discrete(&self) -> bool {
        if self.kind == BlockKind::Model {
            return false;
        }
        let ts_stmt = self.stmts.iter().any(|s| {
            matches!(&s.kind, StmtKind::Equation { lhs: Expr { kind: ExprKind::Name(p), .. }, .. }
                if p.parts.len() == 1 && p.parts[0].name == "Ts")
        });
        ts_stmt
            || self.args.iter().any(|a| a.name.name == "Ts")
            || self.variable.as_ref().is_some_and(|v| v.name == "z")
    }
}

/// A top-level block whose keyword is unknown (kept for the "did you mean").
#[derive(Clone, Debug, PartialEq)]
pub struct UnknownItem {
    pub word: Ident,
    pub span: Span,
}

#[derive(Clone, Debug, PartialEq, Default)]
pub struct File {
    pub blocks: Vec<Block>,
    pub specs: Vec<FdiSpec>,
    pub scenarios: Vec<Scenario>,
    pub modelsets: Vec<ModelSet>,
    pub unknown: Vec<UnknownItem>,
}

/// Which input or output list an FDI specification statement sets.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FdiList {
    Measured,
    Known,
    Disturbances,
    Faults,
    Noise,
}

/// The requested signature.
#[derive(Clone, Debug, PartialEq)]
pub enum SignatureSpec {
    /// Strong isolation: the identity matrix over the faults.
    Identity,
    /// Report every achievable signature; synthesize one filter per signature.
    Achievable,
    /// An explicit 0/1 matrix, one row per filter.
    Matrix(Expr),
}

/// A composition of blocks (`series`, `parallel`, `feedback`, `append`).
#[derive(Clone, Debug, PartialEq)]
pub struct Compose {
    /// The operator, as written.
    pub op: Ident,
    pub args: Vec<ComposeArg>,
    pub span: Span,
}

#[derive(Clone, Debug, PartialEq)]
pub enum ComposeArg {
    Block(Ident),
    Nested(Compose),
    /// The sign of `feedback`'s third argument (`-1` negative, `+1` positive).
    Sign(f64, Span),
}

#[derive(Clone, Debug, PartialEq)]
pub enum FdiItemKind {
    At(Ident),
    List(FdiList, Vec<Ident>),
    /// `signature [check] ...;` (`check`: decide feasibility and least
    /// orders only, synthesize no filter).
    Signature(SignatureSpec, bool),
    /// Weak (`None`) or strong at the given frequencies.
    Detection(Option<Vec<Expr>>),
    Poles(Vec<Expr>),
    StabilityDegree(Expr),
    /// `stability_margin α;`: the region every pole of the filter and of its
    /// internal form must lie in (Varga's `smarg`).
    StabilityMargin(Expr),
    /// Balanced truncation to an order, or keeping Hankel singular values above a relative tolerance.
    Reduce {
        order: Option<Expr>,
        tol: Option<Expr>,
    },
    /// `tolerance NAME = value, NAME = value;` (`rank = svd | qr` takes a word).
    Tolerance(Vec<ToleranceSetting>),
    /// `sample_time T;` (a time, `[ms]` and the like).
    SampleTime(Expr),
    /// `discretize zoh;` (`None`) or `discretize tustin [prewarp W];` (`Some(prewarp)`).
    Discretize(Option<Option<Expr>>),
    /// `design WORD;` (`design discrete;`: synthesize on the ZOH-sampled plant).
    Design(Ident),
    /// `threshold τ;` or one per residual.
    Threshold(Vec<Expr>),
    /// `persistence N;`: samples above threshold before a residual fires.
    Persistence(Expr),
    /// `latch;`: a decision naming one fault holds until the bank is reset.
    Latch,
    /// `hysteresis R;`: a fired residual stays fired while `θ ≥ R·τ`.
    Hysteresis(Expr),
    /// `evaluation alpha = a, beta = b, gamma = g;`.
    Evaluation(Vec<(Ident, Expr)>),
    /// `tune over SET, name = value, ...;`: robust tuning of the free
    /// combination over the model set `SET`.
    Tune(Ident, Vec<(Ident, Expr)>),
    /// `weight INPUT = value;`: the input's expected size in the leakage.
    Weight(Ident, Expr),
    /// `approximate [optimal] [, name = value]*;`: the noise response made
    /// co-inner (Varga's AFDP); `optimal`: the free combination chosen for
    /// the gap first; options (`nonstandard = regularize`, `epsilon = 0.3`).
    Approximate(bool, Vec<(Ident, Expr)>),
    /// `match [..];`: model matching of a constant reference.
    Match(Expr),
    /// `match BLOCK;`: model matching of a dynamic reference (a block whose inputs are the faults).
    MatchBlock(Ident),
    /// `combine [..];`: each residual a fixed combination `h (y − G_u u)` of
    /// the output estimation errors (one row per residual).
    Combine(Expr),
    /// A statement the specification does not know (kept for a did-you-mean diagnostic).
    Unknown(Ident),
}

/// One `NAME = value` of a `tolerance` statement.
#[derive(Clone, Debug, PartialEq)]
pub struct ToleranceSetting {
    pub name: Ident,
    pub value: Option<Expr>,
    pub word: Option<Ident>,
}

#[derive(Clone, Debug, PartialEq)]
pub struct FdiItem {
    pub kind: FdiItemKind,
    pub span: Span,
}

/// `fdi NAME for MODEL "doc" { ... }`.
#[derive(Clone, Debug, PartialEq)]
pub struct FdiSpec {
    pub name: Ident,
    pub model: Ident,
    pub doc: Option<String>,
    pub items: Vec<FdiItem>,
    pub span: Span,
}

/// A statement of a `scenario` block.
#[derive(Clone, Debug, PartialEq)]
pub enum ScenarioItemKind {
    /// `duration T;`
    Duration(Expr),
    /// `integrator rk4, step = 20 [us];` or `integrator rosenbrock, rtol = …;`
    Integrator(Ident, Vec<(Ident, Expr)>),
    /// `input NAME = expr;` (an expression of the time `t`).
    Input(Path, Expr),
    /// `input NAME = recorded("file.csv"[, "column"]);`: from a CSV log
    /// (the path as written, relative to the model file; the column, by
    /// default the input's name; the span of the call).
    InputRecorded(Path, String, Option<String>, Span),
    /// `fault NAME = kind(args) at T;`
    Fault {
        target: Path,
        kind: Ident,
        args: Vec<Expr>,
        at: Expr,
    },
    /// `noise SIGNAL = σ;` (white, seeded, on what the monitor samples).
    Noise(Path, Expr),
    /// `quantization SIGNAL = q;`
    Quantization(Path, Expr),
    /// `monitor SPEC;`
    Monitor(Ident),
    /// `measure BANK_INPUT = model.signal;`
    Measure(Ident, Path),
    /// `uncertain PARAMETER = uniform(lo, hi) | relative(lo, hi);`
    Uncertain(Path, Expr),
    /// `seed N;`
    Seed(Expr),
    /// `start POINT;` (an operating point or trim of the model).
    Start(Ident),
    /// `output_step T;` (the spacing of the recorded trajectories).
    OutputStep(Expr),
    /// `extends BASE;`
    Extends(Ident),
    /// `initial STATE = value;`
    Initial(Path, Expr),
    Unknown(Ident),
}

#[derive(Clone, Debug, PartialEq)]
pub struct ScenarioItem {
    pub kind: ScenarioItemKind,
    pub span: Span,
}

/// `scenario NAME for MODEL "doc" { ... }`.
#[derive(Clone, Debug, PartialEq)]
pub struct Scenario {
    pub name: Ident,
    pub model: Ident,
    pub doc: Option<String>,
    pub items: Vec<ScenarioItem>,
    pub span: Span,
}

/// A statement of a `modelset` block.
#[derive(Clone, Debug, PartialEq)]
pub enum ModelSetItemKind {
    /// `uncertain PARAMETER = uniform(lo, hi) | relative(lo, hi);`
    Uncertain(Path, Expr),
    /// `samples N;`: seeded random draws within the ranges.
    Samples(Expr),
    /// `grid N;`: `N` points per range (every combination).
    Grid(Expr),
    /// `seed N;`
    Seed(Expr),
    /// `variant NAME "doc" { PARAMETER = value; ... }`.
    Variant {
        name: Ident,
        doc: Option<String>,
        values: Vec<(Path, Expr)>,
        /// Statements of the variant that are not assignments.
        unknown: Vec<Ident>,
    },
    Unknown(Ident),
}

#[derive(Clone, Debug, PartialEq)]
pub struct ModelSetItem {
    pub kind: ModelSetItemKind,
    pub span: Span,
}

/// `modelset NAME for MODEL "doc" { ... }`.
#[derive(Clone, Debug, PartialEq)]
pub struct ModelSet {
    pub name: Ident,
    pub model: Ident,
    pub doc: Option<String>,
    pub items: Vec<ModelSetItem>,
    pub span: Span,
}

impl File {
    pub fn modelset(&self, name: &str) -> Option<&ModelSet> {
        self.modelsets.iter().find(|s| s.name.name == name)
    }
    pub fn scenario(&self, name: &str) -> Option<&Scenario> {
        self.scenarios.iter().find(|s| s.name.name == name)
    }
    pub fn block(&self, name: &str) -> Option<&Block> {
        self.blocks.iter().find(|b| b.name.name == name)
    }
    pub fn spec(&self, name: &str) -> Option<&FdiSpec> {
        self.specs.iter().find(|s| s.name.name == name)
    }
}
