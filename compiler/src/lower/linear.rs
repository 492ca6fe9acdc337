//! Lowering of `linear` and `transfer` blocks: the declarations collected,
//! the matrices from `G` (realized, checked to reproduce it) or from
//! `A, B, C, D, E`, then the block's states, inputs, faults and equations
//! (`Lowerer::instantiate_linear`).

use super::*;
use crate::numerics::rational::{realize_matrix, Rational};

/// The declarations of a `linear` or `transfer` block, collected
/// ([`Lowerer::linear_items`]).
struct LinearItems<'a> {
    states: Vec<(Ident, Option<UnitExpr>, Option<String>)>,
    inputs: Vec<(Ident, Option<UnitExpr>, Option<Ident>, Option<String>)>,
    outputs: Vec<(Ident, Option<UnitExpr>, Option<String>)>,
    mats: HashMap<String, (Vec<Vec<f64>>, Span)>,
    gmat: Option<&'a Expr>,
    faults: Vec<FaultDecl<'a>>,
    ts: Option<(f64, Span)>,
}

/// A linear block's inputs and outputs as declared (the targets of its faults).
#[derive(Clone, Copy)]
struct LinearPorts<'b> {
    inputs: &'b [(Ident, Option<UnitExpr>, Option<Ident>, Option<String>)],
    outputs: &'b [(Ident, Option<UnitExpr>, Option<String>)],
}

/// A linear block's realization `E ẋ = A x + B u`, `y = C x + D u` (rows
/// of dense matrices; `e = None`: the identity).
struct LinearMatrices {
    a: Vec<Vec<f64>>,
    b: Vec<Vec<f64>>,
    c: Vec<Vec<f64>>,
    d: Vec<Vec<f64>>,
    e: Option<Vec<Vec<f64>>>,
}

impl<'a> Lowerer<'a> {
    fn const_matrix(&mut self, scope: usize, e: &'a Expr) -> Option<Vec<Vec<f64>>> {
        let ExprKind::Matrix(rows) = &e.kind else {
            let (n, _) = self.expr(scope, e);
            return match self.m.arena.constant(n) {
                Some(v) => Some(vec![vec![v]]),
                None => {
                    self.err(
                        Diagnostic::error(
                            Code::NonConstantParameter,
                            e.span,
                            "matrix entries must be constants",
                        )
                        .label("not a constant"),
                    );
                    None
                }
            };
        };
        let width = rows[0].len();
        if rows.iter().any(|r| r.len() != width) {
            self.err(
                Diagnostic::error(
                    Code::MatrixDimension,
                    e.span,
                    "rows of the matrix have different lengths",
                )
                .label("ragged matrix"),
            );
            return None;
        }
        let mut out = Vec::new();
        for r in rows {
            let mut row = Vec::new();
            for x in r {
                // Plain numbers (and their negatives) need no expression node.
                let plain = match &x.kind {
                    ExprKind::Number { value, unit: None } => Some(*value),
                    ExprKind::Neg(y) => match &y.kind {
                        ExprKind::Number { value, unit: None } => Some(-*value),
                        _ => None,
                    },
                    _ => None,
                };
                if let Some(v) = plain {
                    row.push(v);
                    continue;
                }
                let (n, _) = self.expr(scope, x);
                match self.m.arena.constant(n) {
                    Some(v) => row.push(v),
                    None => {
                        self.err(
                            Diagnostic::error(
                                Code::NonConstantParameter,
                                x.span,
                                "matrix entries must be constants",
                            )
                            .label("not a constant"),
                        );
                        return None;
                    }
                }
            }
            out.push(row);
        }
        Some(out)
    }

    fn rational(&mut self, scope: usize, e: &'a Expr, var: &str) -> Option<Rational> {
        match &e.kind {
            ExprKind::Number { .. } => {
                let (n, _) = self.expr(scope, e);
                Some(Rational::constant(self.m.arena.constant(n).unwrap_or(0.0)))
            }
            ExprKind::Name(p) if p.parts.len() == 1 && p.parts[0].name == var => {
                Some(Rational::var())
            }
            ExprKind::Name(_) => {
                let (n, _) = self.expr(scope, e);
                match self.m.arena.constant(n) {
                    Some(v) => Some(Rational::constant(v)),
                    None => {
                        self.err(Diagnostic::error(Code::BadTransferFunction, e.span, "transfer functions may use numbers, parameters and the variable only").label("not a constant"));
                        None
                    }
                }
            }
            ExprKind::Neg(a) => Some(self.rational(scope, a, var)?.neg()),
            ExprKind::Binary(op, a, b) => {
                let x = self.rational(scope, a, var)?;
                if *op == BinOp::Pow {
                    let (n, _) = self.expr(scope, b);
                    let c = self.m.arena.constant(n);
                    let Some(k) = c.filter(|k| k.fract() == 0.0 && k.abs() < 64.0) else {
                        let large = c.is_some_and(|k| k.fract() == 0.0);
                        self.err(
                            Diagnostic::error(
                                Code::BadTransferFunction,
                                b.span,
                                if large {
                                    "exponents in a transfer function are integers below 64 in magnitude"
                                } else {
                                    "exponents in a transfer function must be integer constants"
                                },
                            )
                            .label(if large { "too large" } else { "not an integer" })
                            .hint(if large {
                                "a polynomial of such degree cannot be realized from its coefficients: write a series of low-order blocks"
                            } else {
                                "write an integer power, e.g. `(s+1)^2`"
                            }),
                        );
                        return None;
                    };
                    return x.powi(k as i32).or_else(|| {
                        self.err(
                            Diagnostic::error(
                                Code::BadTransferFunction,
                                e.span,
                                "negative power of zero",
                            )
                            .label("division by zero"),
                        );
                        None
                    });
                }
                let y = self.rational(scope, b, var)?;
                match op {
                    BinOp::Add => Some(x.add(&y)),
                    BinOp::Sub => Some(x.add(&y.neg())),
                    BinOp::Mul => Some(x.mul(&y)),
                    _ => x.div(&y).or_else(|| {
                        self.err(
                            Diagnostic::error(
                                Code::BadTransferFunction,
                                b.span,
                                "division by zero in a transfer function",
                            )
                            .label("this is zero"),
                        );
                        None
                    }),
                }
            }
            _ => {
                self.err(
                    Diagnostic::error(
                        Code::BadTransferFunction,
                        e.span,
                        format!("not a rational function of `{var}`"),
                    )
                    .label("functions and matrices are not allowed here"),
                );
                None
            }
        }
    }

    /// The body of a block whose scope and parameters are set up by
    /// [`Self::instantiate`]: its declarations collected
    /// ([`Self::linear_items`]), its matrices from `G` or from `A, B, C, D, E`,
    /// then its states, inputs, faults and equations.
    pub(super) fn instantiate_linear(
        &mut self,
        block: &'a Block,
        scope: usize,
        prefix: String,
        top: bool,
    ) {
        let transfer = block.kind == BlockKind::Transfer;
        let var = block
            .variable
            .as_ref()
            .map_or("s".to_string(), |v| v.name.clone());
        if transfer && var != "s" && var != "z" {
            let sp = block.variable.as_ref().map_or(block.name.span, |v| v.span);
            self.err(
                Diagnostic::error(
                    Code::BadTransferFunction,
                    sp,
                    format!("the variable of a transfer block is `s` or `z`, not `{var}`"),
                )
                .label("unknown variable"),
            );
            return;
        }
        let LinearItems {
            states,
            inputs,
            outputs,
            mut mats,
            gmat,
            faults,
            ts,
        } = self.linear_items(block, scope, top, transfer);
        self.check_sample_time(block, transfer, &var, ts, top);
        let (p, m) = (outputs.len(), inputs.len());
        let mats = if transfer {
            self.transfer_realization(block, scope, gmat, &var, (p, m), top)
        } else {
            self.descriptor_matrices(block, states.is_empty(), &mut mats, (p, m))
        };
        let Some(mut mats) = mats else { return };
        let n = mats.a.len();
        let Some(sidx) = self.linear_states(block, scope, &prefix, &states, n) else {
            return;
        };
        let (mut unodes, mut uvars) = self.linear_inputs(scope, &prefix, &inputs, top);
        let ports = LinearPorts {
            inputs: &inputs,
            outputs: &outputs,
        };
        self.linear_faults(
            scope,
            &prefix,
            faults,
            ports,
            &mut mats,
            (&mut unodes, &mut uvars),
        );
        self.linear_equations(
            block,
            scope,
            &prefix,
            top,
            &sidx,
            (&unodes, &uvars),
            &outputs,
            mats,
        );
    }

    /// A linear block's declarations: states, inputs, outputs, the
    /// matrices by name (`G` unevaluated), faults (top level only), and
    /// the sample time (an argument `Ts = …` or a statement `Ts = …;`);
    /// statements a linear block does not take are reported.
    fn linear_items(
        &mut self,
        block: &'a Block,
        scope: usize,
        top: bool,
        transfer: bool,
    ) -> LinearItems<'a> {
        let mut ts = self.sample_time_argument(block, scope);
        let mut states: Vec<(Ident, Option<UnitExpr>, Option<String>)> = vec![];
        let mut inputs: Vec<(Ident, Option<UnitExpr>, Option<Ident>, Option<String>)> = vec![];
        let mut outputs: Vec<(Ident, Option<UnitExpr>, Option<String>)> = vec![];
        let mut mats: HashMap<String, (Vec<Vec<f64>>, Span)> = HashMap::new();
        let mut gmat: Option<&'a Expr> = None;
        let mut faults: Vec<FaultDecl<'a>> = vec![];
        let allowed = if transfer {
            "G, Ts"
        } else {
            "A, B, C, D, E, Ts"
        };
        for s in &block.stmts {
            match &s.kind {
                StmtKind::Parameter { .. } => {}
                StmtKind::Signal {
                    kind: SignalKind::State,
                    names,
                    unit,
                    doc,
                    ..
                } if !transfer => {
                    states.extend(names.iter().map(|n| (n.clone(), unit.clone(), doc.clone())));
                }
                StmtKind::Signal {
                    kind: SignalKind::Input,
                    names,
                    unit,
                    role,
                    doc,
                    ..
                } => {
                    inputs.extend(
                        names
                            .iter()
                            .map(|n| (n.clone(), unit.clone(), role.clone(), doc.clone())),
                    );
                }
                StmtKind::Signal {
                    kind: SignalKind::Output,
                    names,
                    unit,
                    value,
                    doc,
                    ..
                } => {
                    if let Some(v) = value {
                        self.err(
                            Diagnostic::error(
                                Code::NotAllowedHere,
                                v.span,
                                "outputs of a linear block are defined by C and D",
                            )
                            .label("remove `= ...`"),
                        );
                    }
                    outputs.extend(names.iter().map(|n| (n.clone(), unit.clone(), doc.clone())));
                }
                StmtKind::Equation {
                    lhs:
                        Expr {
                            kind: ExprKind::Name(p),
                            ..
                        },
                    rhs,
                } if p.parts.len() == 1 => {
                    let key = p.parts[0].name.as_str();
                    match key {
                        "G" if transfer => gmat = Some(rhs),
                        "Ts" => {
                            let (n, _) = self.expr(scope, rhs);
                            ts = self.m.arena.constant(n).map(|v| (v, rhs.span));
                        }
                        "A" | "B" | "C" | "D" | "E" if !transfer => {
                            if let Some(mm) = self.const_matrix(scope, rhs) {
                                mats.insert(key.to_string(), (mm, rhs.span));
                            }
                        }
                        _ => self.err(
                            Diagnostic::error(
                                Code::NotAllowedHere,
                                p.span,
                                format!(
                                    "`{key}` is not a matrix of a {} block",
                                    block.kind.keyword()
                                ),
                            )
                            .label("unknown matrix name")
                            .hint(format!("a {} block takes {allowed}", block.kind.keyword())),
                        ),
                    }
                }
                StmtKind::Fault {
                    name,
                    unit,
                    kind,
                    target,
                    doc,
                } => {
                    if top {
                        faults.push((name, unit, kind, target, doc));
                    } else {
                        self.err(
                            Diagnostic::error(Code::NotAllowedHere, s.span, "faults are declared in the block being lowered, not in a component")
                                .label("inside an instanced block")
                                .hint("declare the fault in the top-level model, on the instance's signal"),
                        );
                    }
                }
                StmtKind::Unknown { word } => self.unknown_keyword(word),
                _ => self.err(
                    Diagnostic::error(
                        Code::NotAllowedHere,
                        s.span,
                        format!(
                            "this statement is not allowed in a {} block",
                            block.kind.keyword()
                        ),
                    )
                    .label("not allowed here")
                    .hint(format!(
                        "a {} block has parameters, inputs, outputs{} and the matrices {allowed}",
                        block.kind.keyword(),
                        if transfer { "" } else { ", states" }
                    )),
                ),
            }
        }
        LinearItems {
            states,
            inputs,
            outputs,
            mats,
            gmat,
            faults,
            ts,
        }
    }

    /// The block's argument `Ts = …` (the only one it takes), with its span.
    fn sample_time_argument(&mut self, block: &'a Block, scope: usize) -> Option<(f64, Span)> {
        let mut ts = None;
        for a in &block.args {
            if a.name.name == "Ts" {
                let (n, _) = self.expr(scope, &a.value);
                ts = self.m.arena.constant(n).map(|v| (v, a.value.span));
            } else {
                self.err(
                    Diagnostic::error(
                        Code::UnknownOverride,
                        a.name.span,
                        format!("unknown transfer-block argument `{}`", a.name.name),
                    )
                    .label("only `Ts` is accepted"),
                );
            }
        }
        ts
    }

    /// The sample time is positive; `z` needs one, `s` takes none; the top
    /// block's becomes the model's.
    fn check_sample_time(
        &mut self,
        block: &Block,
        transfer: bool,
        var: &str,
        ts: Option<(f64, Span)>,
        top: bool,
    ) {
        if let Some((t, sp)) = ts {
            if !(t > 0.0 && t.is_finite()) {
                self.err(
                    Diagnostic::error(
                        Code::BadSampleTime,
                        sp,
                        format!("sample time must be positive, got {t}"),
                    )
                    .label("not a positive number"),
                );
            }
        }
        if transfer && var == "z" && ts.is_none() {
            self.err(
                Diagnostic::error(
                    Code::BadSampleTime,
                    block.name.span,
                    "a transfer function in `z` needs a sample time",
                )
                .label("no `Ts`")
                .hint("write `transfer NAME (z, Ts = 0.01) { ... }`"),
            );
        }
        if transfer && var == "s" && ts.is_some() {
            self.err(
                Diagnostic::error(
                    Code::BadSampleTime,
                    block.name.span,
                    "a sample time is given for a transfer function in `s`",
                )
                .label("continuous block")
                .hint("use `z` for discrete time"),
            );
        }
        if top {
            self.m.sample_time = ts.map(|t| t.0);
        }
    }

    /// `G = [...]` of a transfer block (`p` outputs, `m` inputs) realized in
    /// state space, checked to reproduce `G` at the entries' own
    /// frequencies (continuous) or around the unit circle (discrete); the
    /// top block keeps `G` itself.
    fn transfer_realization(
        &mut self,
        block: &Block,
        scope: usize,
        gmat: Option<&'a Expr>,
        var: &str,
        (p, m): (usize, usize),
        top: bool,
    ) -> Option<LinearMatrices> {
        let Some(g) = gmat else {
            self.err(
                Diagnostic::error(
                    Code::Missing,
                    block.name.span,
                    "transfer block without `G = [...]`",
                )
                .label("no transfer matrix"),
            );
            return None;
        };
        let rows: Vec<&'a [Expr]> = match &g.kind {
            ExprKind::Matrix(rows) => rows.iter().map(Vec::as_slice).collect(),
            _ => vec![std::slice::from_ref(g)],
        };
        if rows.len() != p || rows.iter().any(|r| r.len() != m) {
            self.err(
                Diagnostic::error(
                    Code::MatrixDimension,
                    g.span,
                    format!(
                        "G is {}x{} but the block has {p} outputs and {m} inputs",
                        rows.len(),
                        rows[0].len()
                    ),
                )
                .label("wrong size")
                .hint("G has one row per output and one column per input, in declaration order"),
            );
            return None;
        }
        let mut gr = Vec::new();
        for r in rows {
            let mut row = Vec::new();
            for x in r {
                let q = self.rational(scope, x, var)?;
                if q.den.is_zero() {
                    self.err(
                        Diagnostic::error(Code::BadTransferFunction, x.span, "zero denominator")
                            .label("division by zero"),
                    );
                    return None;
                }
                if !q.is_proper() {
                    self.err(
                        Diagnostic::error(
                            Code::ImproperTransferFunction,
                            x.span,
                            "improper transfer function (more zeros than poles)",
                        )
                        .label("improper entry")
                        .hint("give improper systems as a `linear` block with a singular E matrix"),
                    );
                    return None;
                }
                row.push(q);
            }
            gr.push(row);
        }
        let Some((a, b, c, d)) = realize_matrix(&gr, &Tolerances::default()) else {
            self.err(
                Diagnostic::error(
                    Code::NonFinite,
                    g.span,
                    "the transfer matrix has a coefficient that is not finite, or its realization overflows",
                )
                .label("not finite")
                .hint("write the coefficients as finite numbers (1e999 overflows), scaled to within about 1e150 of each other"),
            );
            return None;
        };
        // The realization must reproduce G: at the entries' own
        // frequencies (continuous) or around the unit circle (discrete).
        let discrete = var == "z";
        let mut freqs: Vec<f64> = gr
            .iter()
            .flatten()
            .filter_map(|q| {
                let k = q.den.degree()?;
                let (a0, ak) = (q.den.0[0], q.den.0[k]);
                (k > 0 && a0 != 0.0 && ak != 0.0).then(|| (a0 / ak).abs().powf(1.0 / k as f64))
            })
            .filter(|w| w.is_finite() && *w > 0.0)
            .collect();
        freqs.sort_by(f64::total_cmp);
        freqs.dedup();
        let points: Vec<crate::numerics::complex::C64> = if discrete {
            [0.3, 1.1, 2.3]
                .iter()
                .map(|&t: &f64| crate::numerics::complex::C64::new(t.cos(), t.sin()))
                .collect()
        } else {
            freqs
                .iter()
                .flat_map(|&w| [0.37 * w, 1.13 * w, 3.1 * w])
                .map(|w| crate::numerics::complex::C64::new(0.0, w))
                .collect()
        };
        let (err, at) =
            crate::numerics::rational::realization_error(&gr, (&a, &b, &c, &d), &points);
        if err > 1e-6 {
            self.err(
                Diagnostic::error(
                    Code::BadTransferFunction,
                    g.span,
                    format!(
                        "the state-space realization of G does not reproduce it (relative error {err:.1e} at {var} = {:.4}{:+.4}i)",
                        at.re, at.im
                    ),
                )
                .label("too ill-conditioned to realize from its coefficients")
                .hint("a pole of high multiplicity or coefficients of very different sizes: give the block as a `linear` block, or as a series of low-order blocks (`instance g = series(G1, G2);`)"),
            );
            return None;
        }
        if top {
            self.m.transfer = Some(gr);
        }
        let to = |mm: &faer::Mat<f64>| {
            (0..mm.nrows())
                .map(|i| (0..mm.ncols()).map(|j| mm[(i, j)]).collect::<Vec<f64>>())
                .collect::<Vec<_>>()
        };
        Some(LinearMatrices {
            a: to(&a),
            b: to(&b),
            c: to(&c),
            d: to(&d),
            e: None,
        })
    }

    /// `A, B, C, D, E` of a linear block (`p` outputs, `m` inputs), sized
    /// and checked (a missing `B, C, D` is zero, a missing `E` the
    /// identity; a block with only `D` is a static gain).
    fn descriptor_matrices(
        &mut self,
        block: &Block,
        no_states: bool,
        mats: &mut HashMap<String, (Vec<Vec<f64>>, Span)>,
        (p, m): (usize, usize),
    ) -> Option<LinearMatrices> {
        // A static gain (no states, no A, B, C, E) is `y = D u`.
        let is_static = no_states
            && !["A", "B", "C", "E"].iter().any(|k| mats.contains_key(*k))
            && mats.contains_key("D");
        let (a, asp) = match mats.remove("A") {
            Some(x) => x,
            None if is_static => (Vec::new(), block.name.span),
            None => {
                self.err(
                    Diagnostic::error(
                        Code::Missing,
                        block.name.span,
                        "linear block without `A = [...]`",
                    )
                    .label("no A matrix")
                    .hint("a dynamic block needs A (and B, C); a static gain needs only D = [...]"),
                );
                return None;
            }
        };
        let n = a.len();
        if a.iter().any(|r| r.len() != n) {
            self.err(
                Diagnostic::error(
                    Code::MatrixDimension,
                    asp,
                    format!("A must be square, it is {}x{}", n, a[0].len()),
                )
                .label("not square"),
            );
            return None;
        }
        let has_e = mats.contains_key("E");
        let mut get = |name: &str, r: usize, c: usize| -> Option<Vec<Vec<f64>>> {
            match mats.remove(name) {
                None => Some(vec![vec![0.0; c]; r]),
                Some((mm, sp)) => {
                    // Empty-dimension conventions: a 1x1 zero stands for an empty block.
                    if (r == 0 || c == 0) && mm.len() == 1 && mm[0].len() == 1 && mm[0][0] == 0.0 {
                        return Some(vec![vec![0.0; c]; r]);
                    }
                    if mm.len() != r || mm[0].len() != c {
                        self.err(
                            Diagnostic::error(
                                Code::MatrixDimension,
                                sp,
                                format!(
                                    "{name} is {}x{} but must be {r}x{c}",
                                    mm.len(),
                                    mm[0].len()
                                ),
                            )
                            .label("wrong size")
                            .hint(format!(
                                "the block has {n} states, {m} inputs and {p} outputs"
                            )),
                        );
                        None
                    } else {
                        Some(mm)
                    }
                }
            }
        };
        let b = get("B", n, m);
        let c = get("C", p, n);
        let d = get("D", p, m);
        let e = if has_e {
            get("E", n, n)
        } else {
            Some(
                (0..n)
                    .map(|i| (0..n).map(|j| f64::from(u8::from(i == j))).collect())
                    .collect(),
            )
        };
        let (Some(b), Some(c), Some(d), Some(e)) = (b, c, d, e) else {
            return None;
        };
        Some(LinearMatrices {
            a,
            b,
            c,
            d,
            e: Some(e),
        })
    }

    /// The block's `n` states (named as declared, else `x1, x2, …`).
    fn linear_states(
        &mut self,
        block: &Block,
        scope: usize,
        prefix: &str,
        states: &[(Ident, Option<UnitExpr>, Option<String>)],
        n: usize,
    ) -> Option<Vec<usize>> {
        if !states.is_empty() && states.len() != n {
            self.err(
                Diagnostic::error(
                    Code::MatrixDimension,
                    states[0].0.span,
                    format!("{} states are declared but A is {n}x{n}", states.len()),
                )
                .label("state count differs from A"),
            );
            return None;
        }
        let mut sidx = Vec::new();
        for k in 0..n {
            let sig = match states.get(k) {
                Some((nm, u, doc)) => self.signal(prefix, nm, u, doc),
                None => Signal {
                    name: format!("{prefix}x{}", k + 1),
                    unit: None,
                    scale: 1.0,
                    dim: None,
                    doc: None,
                    span: block.name.span,
                },
            };
            let i = self.new_state(sig);
            if let Some((nm, _, _)) = states.get(k) {
                self.declare(scope, nm, Entry::State(i));
            }
            sidx.push(i);
        }
        Some(sidx)
    }

    /// The block's inputs (role-carrying at top level, ports when
    /// instanced), as nodes and variables.
    fn linear_inputs(
        &mut self,
        scope: usize,
        prefix: &str,
        inputs: &[(Ident, Option<UnitExpr>, Option<Ident>, Option<String>)],
        top: bool,
    ) -> (Vec<NodeId>, Vec<crate::expr::VarId>) {
        let mut unodes = Vec::new();
        let mut uvars = Vec::new();
        for (nm, u, role, doc) in inputs {
            let sig = self.signal(prefix, nm, u, doc);
            if top {
                let r = role.as_ref().and_then(|r| self.role(r));
                let i = self.new_input(sig, r);
                self.declare(scope, nm, Entry::Input(i));
                // Linear blocks use all their inputs; a missing role is an error.
                if r.is_none() && role.is_none() {
                    self.inputs[i].used = true;
                    self.inputs[i].reported = true;
                    self.err(
                        Diagnostic::error(Code::InputWithoutRole, nm.span, format!("input `{}` of a linear block has no role", nm.name))
                            .label("no role")
                            .hint(format!("give it a role: `input {} : control;` (or disturbance, fault, noise, aux)", nm.name)),
                    );
                }
                unodes.push(self.inputs[i].node);
                uvars.push(self.m.input_var[i]);
            } else {
                let i = self.new_alg(sig);
                self.declare(scope, nm, Entry::Alg(i));
                unodes.push(self.m.arena.var(self.m.alg_var[i]));
                uvars.push(self.m.alg_var[i]);
            }
        }
        (unodes, uvars)
    }

    /// Faults: an actuator fault is one more input column, the target
    /// input's columns of B and D (`u + f`); a sensor fault a column of D,
    /// the unit vector of its output (`y + f`).
    fn linear_faults(
        &mut self,
        scope: usize,
        prefix: &str,
        faults: Vec<FaultDecl<'a>>,
        ports: LinearPorts<'_>,
        mats: &mut LinearMatrices,
        (unodes, uvars): (&mut Vec<NodeId>, &mut Vec<crate::expr::VarId>),
    ) {
        let LinearPorts { inputs, outputs } = ports;
        let (b, d) = (&mut mats.b, &mut mats.d);
        for (name, unit, kind, target, doc) in faults {
            let named = |nm: &Ident| target.parts.len() == 1 && nm.name == target.parts[0].name;
            let column = match kind.name.as_str() {
                "actuator" => inputs.iter().position(|x| named(&x.0)).map(|k| {
                    (
                        b.iter().map(|r| r[k]).collect::<Vec<f64>>(),
                        d.iter().map(|r| r[k]).collect::<Vec<f64>>(),
                    )
                }),
                "sensor" => outputs.iter().position(|x| named(&x.0)).map(|k| {
                    (
                        vec![0.0; b.len()],
                        (0..d.len()).map(|i| f64::from(u8::from(i == k))).collect(),
                    )
                }),
                _ => {
                    self.err(unknown_fault_kind(kind));
                    continue;
                }
            };
            let Some((bc, dc)) = column else {
                let want = if kind.name == "sensor" {
                    "an output"
                } else {
                    "an input"
                };
                self.err(
                    Diagnostic::error(
                        Code::BadFaultTarget,
                        target.span,
                        format!("`{}` is not {want} of this block", target.dotted()),
                    )
                    .label(format!("{} fault acts on {want}", if kind.name == "sensor" { "a sensor" } else { "an actuator" }))
                    .hint("sensor faults add to outputs (y = Cx + Du + f); actuator faults add to inputs (B(u + f))"),
                );
                continue;
            };
            let sig = self.signal(prefix, name, unit, doc);
            let i = self.new_input(sig, Some(Role::Fault));
            self.declare(scope, name, Entry::Input(i));
            if kind.name == "sensor" {
                self.m.inputs[i].senses = Some(target.dotted());
            } else {
                self.m.inputs[i].acts_on = Some(target.dotted());
            }
            unodes.push(self.inputs[i].node);
            uvars.push(self.m.input_var[i]);
            for (row, v) in b.iter_mut().zip(bc) {
                row.push(v);
            }
            for (row, v) in d.iter_mut().zip(dc) {
                row.push(v);
            }
        }
    }

    /// The block's equations `E ẋ = A x + B u` (one per state) and outputs
    /// `y = C x + D u`, with their exact coefficients for the linearization.
    #[allow(clippy::too_many_arguments)]
    fn linear_equations(
        &mut self,
        block: &Block,
        scope: usize,
        prefix: &str,
        top: bool,
        sidx: &[usize],
        (unodes, uvars): (&[NodeId], &[crate::expr::VarId]),
        outputs: &[(Ident, Option<UnitExpr>, Option<String>)],
        mats: LinearMatrices,
    ) {
        let LinearMatrices { a, b, c, d, e } = mats;
        let n = a.len();
        let xvars: Vec<crate::expr::VarId> = sidx.iter().map(|&i| self.m.state_var[i]).collect();
        let dvars: Vec<crate::expr::VarId> = sidx.iter().map(|&i| self.m.der_var[i]).collect();
        // Exact coefficients `Σ c_k v_k` (zeros left out, repeated variables summed).
        let coefs =
            |parts: &[(&[f64], &[crate::expr::VarId], f64)]| -> Vec<(crate::expr::VarId, f64)> {
                let mut out: Vec<(crate::expr::VarId, f64)> = Vec::new();
                let mut at: HashMap<crate::expr::VarId, usize> = HashMap::new();
                for (cs, vs, sign) in parts {
                    for (&c, &v) in cs.iter().zip(vs.iter()) {
                        if c == 0.0 {
                            continue;
                        }
                        match at.get(&v) {
                            Some(&k) => out[k].1 += sign * c,
                            None => {
                                at.insert(v, out.len());
                                out.push((v, sign * c));
                            }
                        }
                    }
                }
                out
            };
        let xnodes: Vec<NodeId> = sidx
            .iter()
            .map(|&i| self.m.arena.var(self.m.state_var[i]))
            .collect();
        let dnodes: Vec<NodeId> = sidx
            .iter()
            .map(|&i| self.m.arena.var(self.m.der_var[i]))
            .collect();
        let e = e.unwrap_or_else(|| {
            (0..n)
                .map(|i| (0..n).map(|j| f64::from(u8::from(i == j))).collect())
                .collect()
        });
        let lin = |ar: &mut Arena, coef: &[f64], nodes: &[NodeId]| -> NodeId {
            let mut acc = ar.zero();
            for (&c, &x) in coef.iter().zip(nodes) {
                if c != 0.0 {
                    let k = ar.num(c);
                    let t = ar.mul(k, x);
                    acc = ar.add(acc, t);
                }
            }
            acc
        };
        // About three nodes (coefficient, product, sum) per nonzero entry.
        let nonzeros: usize = [&e, &a, &b, &c, &d]
            .iter()
            .map(|mat| mat.iter().flatten().filter(|&&x| x != 0.0).count())
            .sum();
        self.m.arena.reserve(3 * nonzeros);
        for i in 0..n {
            let ar = &mut self.m.arena;
            let lhs = lin(ar, &e[i], &dnodes);
            let ax = lin(ar, &a[i], &xnodes);
            let bu = lin(ar, &b[i], unodes);
            let rhs = ar.add(ax, bu);
            let residual = ar.sub(lhs, rhs);
            let row = coefs(&[
                (&e[i], &dvars, 1.0),
                (&a[i], &xvars, -1.0),
                (&b[i], uvars, -1.0),
            ]);
            self.m.linear.insert(residual, row);
            self.m.equations.push(Equation {
                residual,
                span: block.name.span,
                origin: prefix.trim_end_matches('.').to_string(),
            });
        }
        for (k, (nm, u, doc)) in outputs.iter().enumerate() {
            let ar = &mut self.m.arena;
            let cx = lin(ar, &c[k], &xnodes);
            let du = lin(ar, &d[k], unodes);
            let y = ar.add(cx, du);
            let row = coefs(&[(&c[k], &xvars, 1.0), (&d[k], uvars, 1.0)]);
            self.m.linear.insert(y, row);
            // The unit is resolved once; the signal carries it.
            let sig = self.signal("", nm, u, doc);
            let dim = sig.dim.map_or(DimInfo::Unknown, DimInfo::Known);
            let i = self.lazies.len();
            self.lazies.push(LazyItem {
                name: nm.name.clone(),
                span: nm.span,
                expr: None,
                scope,
                extra: None,
                output: Some(sig.clone()),
                state: EvalState::Done((y, dim)),
            });
            self.declare(scope, nm, Entry::Lazy(i));
            if top {
                self.m.outputs.push(Output {
                    signal: sig,
                    expr: y,
                });
            }
        }
    }
}
