//! A lowered model compiled for simulation.
//!
//! The model is the implicit DAE `F(ẋ, x, z, u) = 0` of [`FlatModel`] in its
//! simulation form (`unmodeled` terms kept, `linear_as` nonlinear). For a
//! given state `x` and input `u`, the unknowns `w = (ẋ, z)` are solved block
//! by block: the equations are matched to the unknowns they determine and
//! ordered by Tarjan's strongly connected components (the block lower
//! triangular form of Modelica tools, Duff and Reid's algorithm). A block of
//! one equation affine in its unknown (`J·der(w) = …`, `z = …`) is one
//! evaluation and a division; any other block is solved by Newton's method
//! with its symbolic Jacobian, warm-started from the last solution. A model
//! that cannot be matched (a higher-index DAE) is refused.
//!
//! Every expression is compiled into a straight-line [`Program`] over its
//! own slots; evaluation allocates nothing. The model also exposes the
//! sparse symbolic Jacobian of `F`, the state Jacobian `∂ẋ/∂x` derived from
//! it (for stiff integrators), and the switching functions of its piecewise
//! functions (`sat`, `deadzone`, `sign`, `abs`, `min`/`max`, tables), whose
//! zero crossings the integrators locate as events.

use fdic_compiler::expr::{
    children, eval_f1, eval_f2, Arena, Mode, NodeId, Op, Table, VarId, F1, F2,
};
use fdic_compiler::model::FlatModel;
use std::collections::HashMap;

/// One instruction: instruction `k` of a program writes slot `base + k`.
/// A workspace's slots hold the model's constants (set once), then the
/// variables (states, inputs, derivatives, algebraic variables), then the
/// programs' results: operands name slots, so constants and variables cost
/// no instruction.
#[derive(Clone, Copy, Debug)]
enum Ins {
    Add(u32, u32),
    Sub(u32, u32),
    Mul(u32, u32),
    Div(u32, u32),
    Neg(u32),
    Square(u32),
    PowI(u32, i32),
    Pow(u32, u32),
    F1(F1, u32),
    F2(F2, u32, u32),
    Sat(u32, u32, u32),
    InRange(u32, u32, u32),
    Table(u32, u32),
    TableSlope(u32, u32),
    /// `slot[v] = −slot[g] / c`: the solution of an affine equation
    /// `c·w + g = 0` into the variable's slot `v`.
    Store(u32, u32, f64),
}

/// An operand while building: a constant of the pool (tagged) or an
/// instruction of the program.
const CONST_TAG: u32 = 1 << 31;
/// A variable operand (tagged with its `VarId`).
const VAR_TAG: u32 = 1 << 30;

/// The constants of all programs of a model, each once.
#[derive(Default)]
struct ConstPool {
    values: Vec<f64>,
    index: HashMap<u64, u32>,
}

impl ConstPool {
    fn operand(&mut self, v: f64) -> u32 {
        let n = self.values.len() as u32;
        let i = *self.index.entry(v.to_bits()).or_insert(n);
        if i == n {
            self.values.push(v);
        }
        i | CONST_TAG
    }
}

/// A straight-line program computing some roots from the variable values.
#[derive(Clone, Debug, Default)]
pub struct Program {
    ins: Vec<Ins>,
    roots: Vec<u32>,
    /// Slots below this hold the constants and the variables.
    base: u32,
    /// One past the largest variable slot a `Store` writes.
    var_end: u32,
}

/// `a + (−b)` and `(−a) + b` as subtractions (the residual form `lhs − rhs`
/// is full of them): the operands the instruction reads.
fn as_sub(arena: &Arena, op: Op) -> Option<(NodeId, NodeId)> {
    match op {
        Op::Add(a, b) => match (arena.op(a), arena.op(b)) {
            (_, Op::Neg(y)) => Some((a, y)),
            (Op::Neg(x), _) => Some((b, x)),
            _ => None,
        },
        _ => None,
    }
}

/// The operand slots of an instruction (a store's variable included).
fn operands(i: &mut Ins) -> Vec<&mut u32> {
    match i {
        Ins::Neg(a)
        | Ins::Square(a)
        | Ins::PowI(a, _)
        | Ins::F1(_, a)
        | Ins::Table(_, a)
        | Ins::TableSlope(_, a) => vec![a],
        Ins::Add(a, b)
        | Ins::Sub(a, b)
        | Ins::Mul(a, b)
        | Ins::Div(a, b)
        | Ins::Pow(a, b)
        | Ins::F2(_, a, b) => vec![a, b],
        // The variable is checked as a store target, not as a read.
        Ins::Store(_, g, _) => vec![g],
        Ins::Sat(a, b, c) | Ins::InRange(a, b, c) => vec![a, b, c],
    }
}

/// Emits instructions for nodes on demand, children first, each once.
struct Builder {
    slot: HashMap<NodeId, u32>,
    ins: Vec<Ins>,
}

impl Builder {
    fn new() -> Self {
        Builder {
            slot: HashMap::new(),
            ins: Vec::new(),
        }
    }

    /// The operand of `root`, emitting what it needs (iterative post-order).
    fn emit(&mut self, arena: &Arena, pool: &mut ConstPool, root: NodeId) -> u32 {
        if let Some(&s) = self.slot.get(&root) {
            return s;
        }
        let mut stack: Vec<(NodeId, bool)> = vec![(root, false)];
        let mut kids = Vec::new();
        while let Some((id, ready)) = stack.pop() {
            if self.slot.contains_key(&id) {
                continue;
            }
            let op = arena.op(id);
            if let Op::Const(b) = op {
                let c = pool.operand(f64::from_bits(b));
                self.slot.insert(id, c);
                continue;
            }
            if let Op::Var(v) = op {
                self.slot.insert(id, v | VAR_TAG);
                continue;
            }
            if !ready {
                stack.push((id, true));
                kids.clear();
                match as_sub(arena, op) {
                    Some((a, b)) => kids.extend([a, b]),
                    None => children(op, &mut kids),
                }
                for &k in &kids {
                    if !self.slot.contains_key(&k) {
                        stack.push((k, false));
                    }
                }
                continue;
            }
            let s = |n: NodeId| self.slot[&n];
            let i = if let Some((a, b)) = as_sub(arena, op) {
                Ins::Sub(s(a), s(b))
            } else {
                match op {
                    Op::Const(_) | Op::Var(_) => {
                        unreachable!("constants and variables are operands")
                    }
                    Op::Add(a, b) => Ins::Add(s(a), s(b)),
                    Op::Mul(a, b) => Ins::Mul(s(a), s(b)),
                    Op::Div(a, b) => Ins::Div(s(a), s(b)),
                    Op::Neg(a) => Ins::Neg(s(a)),
                    Op::Pow(a, b) => match arena.constant(b) {
                        Some(2.0) => Ins::Square(s(a)),
                        Some(e) if e == e.round() && e.abs() < 64.0 => Ins::PowI(s(a), e as i32),
                        _ => Ins::Pow(s(a), s(b)),
                    },
                    Op::F1(f, a) => Ins::F1(f, s(a)),
                    Op::F2(f, a, b) => Ins::F2(f, s(a), s(b)),
                    Op::Sat(x, l, h) => Ins::Sat(s(x), s(l), s(h)),
                    Op::InRange(x, l, h) => Ins::InRange(s(x), s(l), s(h)),
                    Op::Table(t, x) => Ins::Table(t, s(x)),
                    Op::TableSlope(t, x) => Ins::TableSlope(t, s(x)),
                    // Resolved by the view before compiling.
                    Op::Unmodeled(e) | Op::LinearAs(e, _) => Ins::Add(s(e), s(e)),
                }
            };
            self.slot.insert(id, self.ins.len() as u32);
            self.ins.push(i);
        }
        self.slot[&root]
    }

    /// Store `−g/c` into variable `v` (`g` already emitted).
    fn store(&mut self, v: VarId, g: u32, c: f64) {
        self.ins.push(Ins::Store(v | VAR_TAG, g, c));
    }

    fn finish(self, roots: Vec<u32>) -> Program {
        Program {
            ins: self.ins,
            roots,
            base: 0,
            var_end: 0,
        }
    }
}

impl Program {
    /// Compile mode-resolved nodes (no `Unmodeled`/`LinearAs` left, see
    /// [`Arena::view`]).
    fn compile(arena: &Arena, pool: &mut ConstPool, roots: &[NodeId]) -> Program {
        let mut b = Builder::new();
        let roots = roots.iter().map(|&r| b.emit(arena, pool, r)).collect();
        b.finish(roots)
    }

    /// Final slot numbers: constants, then variables, then results.
    fn relocate(&mut self, nconst: u32, nvars: u32) {
        let r = |o: &mut u32| {
            *o = if *o & CONST_TAG != 0 {
                *o & !CONST_TAG
            } else if *o & VAR_TAG != 0 {
                nconst + (*o & !VAR_TAG)
            } else {
                *o + nconst + nvars
            }
        };
        for i in &mut self.ins {
            if let Ins::Store(v, _, _) = i {
                r(v);
            }
            for o in operands(i) {
                r(o);
            }
        }
        self.roots.iter_mut().for_each(r);
        self.base = nconst + nvars;
        // Every operand names a constant, a variable or an earlier result,
        // and a store names a variable (what makes the unchecked slot
        // accesses of `run` sound).
        for (k, i) in self.ins.iter_mut().enumerate() {
            let limit = self.base + k as u32;
            if let Ins::Store(v, _, _) = *i {
                assert!(
                    v >= nconst && v < self.base,
                    "instruction {k} stores outside the variables"
                );
            }
            for o in operands(i) {
                assert!(*o < limit, "instruction {k} reads a slot it may not");
            }
        }
        self.var_end = self.base;
        assert!(self
            .roots
            .iter()
            .all(|&r| r < self.base + self.ins.len() as u32));
    }

    /// Instructions of the program (the slots it writes above the constants).
    pub fn len(&self) -> usize {
        self.ins.len()
    }
    pub fn is_empty(&self) -> bool {
        self.ins.is_empty()
    }
    pub fn nroots(&self) -> usize {
        self.roots.len()
    }

    /// Run the program on a workspace's slots (constants, variables, room
    /// for [`Program::len`] results); `Store` instructions write variables.
    pub fn run(&self, tables: &[Table], slots: &mut [f64]) {
        let base = self.base as usize;
        assert!(
            slots.len() >= base + self.ins.len() && slots.len() >= self.var_end as usize,
            "a workspace of this model"
        );
        for (k, ins) in self.ins.iter().enumerate() {
            // SAFETY: `relocate` checked that every operand of instruction
            // k is below `base + k` and every stored variable below
            // `var_end`, and the assertion above that `slots` covers both.
            let v = |i: u32| unsafe { *slots.get_unchecked(i as usize) };
            let x = match *ins {
                Ins::Add(a, b) => v(a) + v(b),
                Ins::Sub(a, b) => v(a) - v(b),
                Ins::Mul(a, b) => v(a) * v(b),
                Ins::Div(a, b) => v(a) / v(b),
                Ins::Neg(a) => -v(a),
                Ins::Square(a) => v(a) * v(a),
                Ins::PowI(a, e) => v(a).powi(e),
                Ins::Pow(a, b) => v(a).powf(v(b)),
                Ins::F1(f, a) => eval_f1(f, v(a)),
                Ins::F2(f, a, b) => eval_f2(f, v(a), v(b)),
                Ins::Sat(x, l, h) => v(x).max(v(l)).min(v(h)),
                Ins::InRange(x, l, h) => f64::from(u8::from(v(l) <= v(x) && v(x) <= v(h))),
                Ins::Table(t, x) => tables[t as usize].eval(v(x)),
                Ins::TableSlope(t, x) => tables[t as usize].slope(v(x)),
                Ins::Store(var, g, c) => {
                    let w = -v(g) / c;
                    // SAFETY: as above.
                    unsafe { *slots.get_unchecked_mut(var as usize) = w };
                    w
                }
            };
            // SAFETY: as above.
            unsafe { *slots.get_unchecked_mut(base + k) = x };
        }
    }

    /// The value of root `i` after [`Program::run`].
    #[inline]
    pub fn root(&self, slots: &[f64], i: usize) -> f64 {
        slots[self.roots[i] as usize]
    }
}

/// A block of equations solved together by Newton's method; the program's
/// roots are the residuals, then the Jacobian entries at `at` (row, column).
#[derive(Clone, Debug)]
struct Block {
    unknowns: Vec<VarId>,
    program: Program,
    at: Vec<(usize, usize)>,
}

/// One step of the solve, in the block triangular order.
#[derive(Clone, Debug)]
enum Segment {
    /// Consecutive affine blocks, each stored as soon as computed.
    Explicit(Program),
    Newton(Block),
}

/// Why the algebraic part could not be solved at some point.
#[derive(Clone, Debug, PartialEq)]
pub struct SolveFailure {
    /// The unknowns of the block that failed.
    pub unknowns: Vec<String>,
    pub residual: f64,
}

impl std::fmt::Display for SolveFailure {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "Newton's method did not converge for {} (residual {:.3e})",
            self.unknowns.join(", "),
            self.residual
        )
    }
}

/// The largest Newton iteration count per block and solve.
pub const MAX_NEWTON_ITERATIONS: usize = 50;

/// A model compiled for simulation (see the module documentation).
#[derive(Clone, Debug)]
pub struct CompiledModel {
    pub name: String,
    pub state_names: Vec<String>,
    pub algebraic_names: Vec<String>,
    pub input_names: Vec<String>,
    pub output_names: Vec<String>,
    tables: Vec<Table>,
    /// The constants of every program, in the first slots of a workspace.
    constants: Vec<f64>,
    nvars: usize,
    der_var: Vec<VarId>,
    state_var: Vec<VarId>,
    alg_var: Vec<VarId>,
    input_var: Vec<VarId>,
    segments: Vec<Segment>,
    nblocks: usize,
    newton_blocks: usize,
    /// Outputs, then switching functions.
    observe: Program,
    nswitch: usize,
    /// Entries of `∂F/∂v` for `v` an unknown or a state: `(equation, var)`.
    jacobian: Program,
    jacobian_at: Vec<(usize, VarId)>,
    /// Column of each unknown's variable in `w = (ẋ, z)`, and of each state.
    column: Vec<Option<Column>>,
}

#[derive(Clone, Copy, Debug)]
enum Column {
    Unknown(usize),
    State(usize),
}

/// Buffers of one simulation (one per thread).
#[derive(Clone, Debug)]
pub struct Workspace {
    /// Constants, then the variables by `VarId` (after
    /// [`CompiledModel::solve`] they hold the solved `ẋ` and `z`), then
    /// results.
    slots: Vec<f64>,
    var_base: usize,
    jac: Vec<f64>,
    delta: Vec<f64>,
    piv: Vec<usize>,
}

impl CompiledModel {
    /// Compile a lowered model. Fails for a discrete-time model, a model
    /// whose equation count is not its unknown count, or a structurally
    /// singular (higher-index) one.
    /// (Long, about 175 lines: the compilation's passes — the incidence,
    /// matching and block-triangular order, the programs of affine runs and
    /// Newton blocks, the switching functions — share the node tables they
    /// build.)
    pub fn new(m: &FlatModel) -> Result<CompiledModel, String> {
        if m.sample_time.is_some() {
            return Err(format!(
                "`{}` is a discrete-time model; the simulator integrates continuous models",
                m.name
            ));
        }
        let mut arena = m.arena.clone();
        let nx = m.nx();
        let nz = m.nz();
        let n = nx + nz;
        if m.equations.len() != n {
            return Err(format!(
                "`{}` has {} equations for {} states and {} algebraic variables",
                m.name,
                m.equations.len(),
                nx,
                nz
            ));
        }
        let residuals: Vec<NodeId> = m
            .equations
            .iter()
            .map(|e| arena.view(e.residual, Mode::Simulation))
            .collect();
        let outputs: Vec<NodeId> = m
            .outputs
            .iter()
            .map(|o| arena.view(o.expr, Mode::Simulation))
            .collect();
        let mut column = vec![None; m.vars.len()];
        let unknown_vars: Vec<VarId> = m.der_var.iter().chain(&m.alg_var).copied().collect();
        for (j, &v) in unknown_vars.iter().enumerate() {
            column[v as usize] = Some(Column::Unknown(j));
        }
        for (j, &v) in m.state_var.iter().enumerate() {
            column[v as usize] = Some(Column::State(j));
        }
        let var_name = |v: VarId| m.var_name(v);

        // Incidence of the unknowns, matching, block triangular order.
        let incidence: Vec<Vec<usize>> = residuals
            .iter()
            .map(|&r| {
                arena
                    .vars_of(&[r])
                    .into_iter()
                    .filter_map(|v| match column[v as usize] {
                        Some(Column::Unknown(j)) => Some(j),
                        _ => None,
                    })
                    .collect()
            })
            .collect();
        let matched = match_equations(&incidence, n).map_err(|unmatched| {
            format!(
                "`{}` cannot be solved for its derivatives and algebraic variables (a structurally singular or higher-index DAE): no equation determines {}",
                m.name,
                unmatched
                    .iter()
                    .take(5)
                    .map(|&j| format!("`{}`", var_name(unknown_vars[j])))
                    .collect::<Vec<_>>()
                    .join(", ")
            )
        })?;
        // eq_of[j]: the equation solved for unknown j.
        let mut eq_of = vec![0; n];
        for (i, &j) in matched.iter().enumerate() {
            eq_of[j] = i;
        }
        let deps: Vec<Vec<usize>> = incidence
            .iter()
            .enumerate()
            .map(|(i, inc)| inc.iter().map(|&j| eq_of[j]).filter(|&k| k != i).collect())
            .collect();
        let components = tarjan(&deps);

        // Runs of affine blocks become one program storing each unknown as
        // soon as it is known (shared subexpressions computed once);
        // Newton blocks are programs of their own.
        let mut pool = ConstPool::default();
        let mut segments: Vec<Segment> = Vec::new();
        let mut explicit: Option<Builder> = None;
        let mut newton_blocks = 0;
        for comp in &components {
            let unknowns: Vec<VarId> = comp.iter().map(|&i| unknown_vars[matched[i]]).collect();
            if let ([i], [w]) = (comp.as_slice(), unknowns.as_slice()) {
                let d = arena.diff(residuals[*i], *w);
                if let Some(c) = arena.constant(d).filter(|c| *c != 0.0 && c.is_finite()) {
                    let g = arena.substitute(residuals[*i], *w, 0.0);
                    let b = explicit.get_or_insert_with(Builder::new);
                    let slot = b.emit(&arena, &mut pool, g);
                    b.store(*w, slot, c);
                    continue;
                }
            }
            if let Some(b) = explicit.take() {
                segments.push(Segment::Explicit(b.finish(vec![])));
            }
            let mut roots: Vec<NodeId> = comp.iter().map(|&i| residuals[i]).collect();
            let mut at = Vec::new();
            for (r, &i) in comp.iter().enumerate() {
                for (c, &v) in unknowns.iter().enumerate() {
                    let d = arena.diff(residuals[i], v);
                    if arena.constant(d) != Some(0.0) {
                        roots.push(d);
                        at.push((r, c));
                    }
                }
            }
            newton_blocks += 1;
            segments.push(Segment::Newton(Block {
                unknowns,
                program: Program::compile(&arena, &mut pool, &roots),
                at,
            }));
        }
        if let Some(b) = explicit.take() {
            segments.push(Segment::Explicit(b.finish(vec![])));
        }
        let nblocks = components.len();

        // Switching functions of the piecewise functions.
        let switches = switching_functions(&mut arena, &residuals, &outputs);
        let mut observe_roots = outputs.clone();
        observe_roots.extend(&switches);

        let mut jac_roots = Vec::new();
        let mut jacobian_at = Vec::new();
        for (i, &r) in residuals.iter().enumerate() {
            for v in arena.vars_of(&[r]) {
                if column[v as usize].is_some() {
                    let d = arena.diff(r, v);
                    if arena.constant(d) != Some(0.0) {
                        jac_roots.push(d);
                        jacobian_at.push((i, v));
                    }
                }
            }
        }
        let mut observe = Program::compile(&arena, &mut pool, &observe_roots);
        let mut jacobian = Program::compile(&arena, &mut pool, &jac_roots);
        let nconst = pool.values.len() as u32;
        let nvars = m.vars.len() as u32;
        for seg in &mut segments {
            match seg {
                Segment::Explicit(p) => p.relocate(nconst, nvars),
                Segment::Newton(b) => b.program.relocate(nconst, nvars),
            }
        }
        observe.relocate(nconst, nvars);
        jacobian.relocate(nconst, nvars);
        Ok(CompiledModel {
            constants: pool.values,
            name: m.name.clone(),
            state_names: m.states.iter().map(|s| s.name.clone()).collect(),
            algebraic_names: m.algebraics.iter().map(|s| s.name.clone()).collect(),
            input_names: m.inputs.iter().map(|s| s.signal.name.clone()).collect(),
            output_names: m.outputs.iter().map(|s| s.signal.name.clone()).collect(),
            tables: arena.tables.clone(),
            nvars: m.vars.len(),
            der_var: m.der_var.clone(),
            state_var: m.state_var.clone(),
            alg_var: m.alg_var.clone(),
            input_var: m.input_var.clone(),
            segments,
            nblocks,
            newton_blocks,
            observe,
            nswitch: switches.len(),
            jacobian,
            jacobian_at,
            column,
        })
    }

    pub fn nx(&self) -> usize {
        self.state_var.len()
    }
    pub fn nz(&self) -> usize {
        self.alg_var.len()
    }
    pub fn nu(&self) -> usize {
        self.input_var.len()
    }
    pub fn ny(&self) -> usize {
        self.output_names.len()
    }
    /// The number of switching functions.
    pub fn nswitch(&self) -> usize {
        self.nswitch
    }
    /// Blocks of the triangular form, and how many are solved by Newton's method.
    pub fn block_counts(&self) -> (usize, usize) {
        (self.nblocks, self.newton_blocks)
    }

    /// Instruction counts: the solve's segments, outputs and switching
    /// functions, the Jacobian.
    pub fn describe_programs(&self) -> String {
        let seg: Vec<String> = self
            .segments
            .iter()
            .map(|s| match s {
                Segment::Explicit(p) => {
                    let mut kinds: std::collections::BTreeMap<String, usize> = Default::default();
                    for i in &p.ins {
                        let k = format!("{i:?}");
                        let k = k.split('(').next().unwrap_or("").to_string();
                        *kinds.entry(k).or_default() += 1;
                    }
                    format!("explicit {} {kinds:?}", p.len())
                }
                Segment::Newton(b) => format!("newton({}) {}", b.unknowns.len(), b.program.len()),
            })
            .collect();
        format!(
            "solve: {}; observe {}; jacobian {}",
            seg.join(", "),
            self.observe.len(),
            self.jacobian.len()
        )
    }

    fn programs(&self) -> impl Iterator<Item = &Program> {
        self.segments.iter().map(|s| match s {
            Segment::Explicit(p) => p,
            Segment::Newton(b) => &b.program,
        })
    }

    pub fn workspace(&self) -> Workspace {
        let slots = self
            .programs()
            .map(|p| p.len())
            .chain([self.observe.len(), self.jacobian.len()])
            .max()
            .unwrap_or(0);
        let big = self
            .segments
            .iter()
            .map(|s| match s {
                Segment::Explicit(_) => 0,
                Segment::Newton(b) => b.unknowns.len(),
            })
            .max()
            .unwrap_or(0);
        let n = self.nx() + self.nz();
        let big = big.max(n);
        let mut all = self.constants.clone();
        all.resize(self.constants.len() + self.nvars + slots, 0.0);
        Workspace {
            var_base: self.constants.len(),
            slots: all,
            jac: vec![0.0; big * big.max(1) + n * self.nx()],
            delta: vec![0.0; big.max(n * self.nx().max(1))],
            piv: vec![0; big],
        }
    }

    /// Solve `F(ẋ, x, z, u) = 0` for `ẋ` and `z` at `(x, u)`; the results
    /// are in `ws.vars` (the previous values are Newton's starting point).
    pub fn solve(&self, x: &[f64], u: &[f64], ws: &mut Workspace) -> Result<(), SolveFailure> {
        for (k, &v) in self.state_var.iter().enumerate() {
            ws.slots[ws.var_base + v as usize] = x[k];
        }
        for (k, &v) in self.input_var.iter().enumerate() {
            ws.slots[ws.var_base + v as usize] = u[k];
        }
        for seg in &self.segments {
            match seg {
                Segment::Explicit(p) => p.run(&self.tables, &mut ws.slots),
                Segment::Newton(b) => self.newton(b, ws)?,
            }
        }
        Ok(())
    }

    fn newton(&self, b: &Block, ws: &mut Workspace) -> Result<(), SolveFailure> {
        let at = &b.at;
        let k = b.unknowns.len();
        let mut last = f64::INFINITY;
        for _ in 0..MAX_NEWTON_ITERATIONS {
            b.program.run(&self.tables, &mut ws.slots);
            let mut res = 0.0f64;
            for r in 0..k {
                let f = b.program.root(&ws.slots, r);
                ws.delta[r] = -f;
                res = res.max(f.abs());
            }
            last = res;
            if !res.is_finite() {
                break;
            }
            let jac = &mut ws.jac[..k * k];
            jac.iter_mut().for_each(|v| *v = 0.0);
            for (e, &(r, c)) in at.iter().enumerate() {
                jac[r * k + c] = b.program.root(&ws.slots, k + e);
            }
            if !lu_solve(jac, k, &mut ws.piv[..k], &mut ws.delta[..k]) {
                break;
            }
            let mut step = 0.0f64;
            let mut size = 0.0f64;
            for (c, &v) in b.unknowns.iter().enumerate() {
                let v = v as usize;
                ws.slots[ws.var_base + v] += ws.delta[c];
                step = step.max(ws.delta[c].abs());
                size = size.max(ws.slots[ws.var_base + v].abs());
            }
            if step <= 1e-12 * (1.0 + size) || res == 0.0 {
                return Ok(());
            }
        }
        Err(SolveFailure {
            unknowns: b.unknowns.iter().map(|&v| self.var_label(v)).collect(),
            residual: last,
        })
    }

    fn var_label(&self, v: VarId) -> String {
        if let Some(i) = self.der_var.iter().position(|&d| d == v) {
            return format!("der({})", self.state_names[i]);
        }
        if let Some(i) = self.alg_var.iter().position(|&d| d == v) {
            return self.algebraic_names[i].clone();
        }
        format!("variable {v}")
    }

    /// `ẋ` after [`CompiledModel::solve`].
    pub fn derivatives(&self, ws: &Workspace, xdot: &mut [f64]) {
        for (k, &v) in self.der_var.iter().enumerate() {
            xdot[k] = ws.slots[ws.var_base + v as usize];
        }
    }

    /// `z` after [`CompiledModel::solve`].
    pub fn algebraics(&self, ws: &Workspace, z: &mut [f64]) {
        for (k, &v) in self.alg_var.iter().enumerate() {
            z[k] = ws.slots[ws.var_base + v as usize];
        }
    }

    /// Outputs and switching functions after [`CompiledModel::solve`].
    pub fn observe(&self, ws: &mut Workspace, y: &mut [f64], switches: &mut [f64]) {
        self.observe.run(&self.tables, &mut ws.slots);
        let ny = self.ny();
        for (i, v) in y.iter_mut().enumerate().take(ny) {
            *v = self.observe.root(&ws.slots, i);
        }
        for (i, v) in switches.iter_mut().enumerate().take(self.nswitch) {
            *v = self.observe.root(&ws.slots, ny + i);
        }
    }

    /// The sparse Jacobian of `F` at the solved point: `(equation, variable
    /// name, value)` for every structurally nonzero `∂F_i/∂v` with `v` a
    /// derivative, state or algebraic variable.
    pub fn jacobian(&self, ws: &mut Workspace) -> Vec<(usize, String, f64)> {
        self.jacobian.run(&self.tables, &mut ws.slots);
        self.jacobian_at
            .iter()
            .enumerate()
            .map(|(e, &(i, v))| {
                let name = match self.column[v as usize] {
                    Some(Column::State(j)) => self.state_names[j].clone(),
                    _ => self.var_label(v),
                };
                (i, name, self.jacobian.root(&ws.slots, e))
            })
            .collect()
    }

    /// The state Jacobian `∂ẋ/∂x` (row-major `nx × nx`) at the solved point:
    /// `∂w/∂x = −(∂F/∂w)⁻¹ ∂F/∂x` by the implicit function theorem, its
    /// `ẋ` rows. `false` if `∂F/∂w` is singular there.
    pub fn state_jacobian(&self, ws: &mut Workspace, out: &mut [f64]) -> bool {
        let nx = self.nx();
        let n = nx + self.nz();
        self.jacobian.run(&self.tables, &mut ws.slots);
        let (jw, rest) = ws.jac.split_at_mut(n * n);
        let fx = &mut rest[..n * nx];
        jw.iter_mut().for_each(|v| *v = 0.0);
        fx.iter_mut().for_each(|v| *v = 0.0);
        for (e, &(i, v)) in self.jacobian_at.iter().enumerate() {
            let d = self.jacobian.root(&ws.slots, e);
            match self.column[v as usize] {
                Some(Column::Unknown(j)) => jw[i * n + j] = d,
                Some(Column::State(j)) => fx[i * nx + j] = -d,
                None => {}
            }
        }
        if !lu_factor(jw, n, &mut ws.piv[..n]) {
            return false;
        }
        let col = &mut ws.delta[..n];
        for j in 0..nx {
            for i in 0..n {
                col[i] = fx[i * nx + j];
            }
            lu_apply(jw, n, &ws.piv[..n], col);
            for i in 0..nx {
                out[i * nx + j] = col[i];
            }
        }
        true
    }
}

/// A perfect matching of equations to unknowns (Kuhn's augmenting paths):
/// `matched[i]` is the unknown equation `i` is solved for, or the unknowns
/// no equation can take.
fn match_equations(incidence: &[Vec<usize>], n: usize) -> Result<Vec<usize>, Vec<usize>> {
    let mut owner: Vec<Option<usize>> = vec![None; n];
    for i in 0..incidence.len() {
        let mut seen = vec![false; n];
        // Iterative DFS for an augmenting path from equation i.
        let mut stack: Vec<(usize, usize)> = vec![(i, 0)];
        let mut path: Vec<usize> = Vec::new();
        let mut found = false;
        while let Some(&mut (eq, ref mut next)) = stack.last_mut() {
            if *next >= incidence[eq].len() {
                stack.pop();
                path.pop();
                continue;
            }
            let j = incidence[eq][*next];
            *next += 1;
            if seen[j] {
                continue;
            }
            seen[j] = true;
            path.push(j);
            match owner[j] {
                None => {
                    found = true;
                    break;
                }
                Some(e2) => stack.push((e2, 0)),
            }
            // `path` holds one unknown per frame below the top.
        }
        if found {
            // stack[k].0 takes path[k].
            for (k, &(eq, _)) in stack.iter().enumerate() {
                owner[path[k]] = Some(eq);
            }
        }
    }
    let unmatched: Vec<usize> = (0..n).filter(|&j| owner[j].is_none()).collect();
    if !unmatched.is_empty() {
        return Err(unmatched);
    }
    let mut matched = vec![0; incidence.len()];
    for (j, o) in owner.iter().enumerate() {
        matched[o.expect("perfect matching")] = j;
    }
    Ok(matched)
}

/// Strongly connected components of `deps` (edge `i → k`: `i` needs `k`),
/// dependencies first (Tarjan's algorithm, iterative).
fn tarjan(deps: &[Vec<usize>]) -> Vec<Vec<usize>> {
    let n = deps.len();
    let mut index = vec![usize::MAX; n];
    let mut low = vec![0; n];
    let mut on = vec![false; n];
    let mut stack = Vec::new();
    let mut out = Vec::new();
    let mut counter = 0;
    for root in 0..n {
        if index[root] != usize::MAX {
            continue;
        }
        let mut call: Vec<(usize, usize)> = vec![(root, 0)];
        index[root] = counter;
        low[root] = counter;
        counter += 1;
        stack.push(root);
        on[root] = true;
        while let Some(&mut (v, ref mut next)) = call.last_mut() {
            if *next < deps[v].len() {
                let w = deps[v][*next];
                *next += 1;
                if index[w] == usize::MAX {
                    index[w] = counter;
                    low[w] = counter;
                    counter += 1;
                    stack.push(w);
                    on[w] = true;
                    call.push((w, 0));
                } else if on[w] {
                    low[v] = low[v].min(index[w]);
                }
                continue;
            }
            call.pop();
            if let Some(&(parent, _)) = call.last() {
                low[parent] = low[parent].min(low[v]);
            }
            if low[v] == index[v] {
                let mut comp = Vec::new();
                loop {
                    let w = stack.pop().expect("Tarjan stack");
                    on[w] = false;
                    comp.push(w);
                    if w == v {
                        break;
                    }
                }
                comp.sort_unstable();
                out.push(comp);
            }
        }
    }
    out
}

/// The switching functions of the piecewise functions reachable from the
/// roots: each is zero where a piece changes.
fn switching_functions(arena: &mut Arena, residuals: &[NodeId], outputs: &[NodeId]) -> Vec<NodeId> {
    let mut seen = vec![false; arena.len()];
    let mut stack: Vec<NodeId> = residuals.iter().chain(outputs).copied().collect();
    let mut found: Vec<NodeId> = Vec::new();
    let mut pieces = Vec::new();
    while let Some(id) = stack.pop() {
        if std::mem::replace(&mut seen[id as usize], true) {
            continue;
        }
        let op = arena.op(id);
        pieces.push(op);
        children(op, &mut stack);
    }
    for op in pieces {
        match op {
            Op::Sat(x, l, h) | Op::InRange(x, l, h) => {
                let a = arena.sub(x, l);
                let b = arena.sub(x, h);
                found.extend([a, b]);
            }
            Op::F1(F1::Abs | F1::Sign | F1::Step, a) => found.push(a),
            Op::F2(F2::Min | F2::Max, a, b) => {
                let d = arena.sub(a, b);
                found.push(d);
            }
            Op::F2(F2::Deadzone, a, w) => {
                let half = arena.num(0.5);
                let h = arena.mul(half, w);
                let lo = arena.add(a, h);
                let hi = arena.sub(a, h);
                found.extend([lo, hi]);
            }
            Op::Table(t, x) => {
                let xs = arena.tables[t as usize].x.clone();
                for xk in xs {
                    let c = arena.num(xk);
                    let d = arena.sub(x, c);
                    found.push(d);
                }
            }
            _ => {}
        }
    }
    let mut keep: Vec<NodeId> = found
        .into_iter()
        .filter(|&n| arena.constant(n).is_none())
        .collect();
    keep.sort_unstable();
    keep.dedup();
    keep
}

/// In-place LU factorization with partial pivoting of the row-major `n × n`
/// matrix `a`; `false` if it is singular.
pub fn lu_factor(a: &mut [f64], n: usize, piv: &mut [usize]) -> bool {
    for k in 0..n {
        let mut p = k;
        let mut best = a[k * n + k].abs();
        for i in k + 1..n {
            let v = a[i * n + k].abs();
            if v > best {
                best = v;
                p = i;
            }
        }
        piv[k] = p;
        if best == 0.0 || !best.is_finite() {
            return false;
        }
        if p != k {
            for j in 0..n {
                a.swap(k * n + j, p * n + j);
            }
        }
        let d = a[k * n + k];
        // Row slices (no index checks in the inner loop: it vectorizes).
        let (top, below) = a.split_at_mut((k + 1) * n);
        let pivot_row = &top[k * n + k + 1..(k + 1) * n];
        for row in below.chunks_exact_mut(n) {
            let f = row[k] / d;
            row[k] = f;
            if f != 0.0 {
                for (x, &p) in row[k + 1..].iter_mut().zip(pivot_row) {
                    *x -= f * p;
                }
            }
        }
    }
    true
}

/// Solve with a factorization from [`lu_factor`], in place.
pub fn lu_apply(a: &[f64], n: usize, piv: &[usize], b: &mut [f64]) {
    for k in 0..n {
        b.swap(k, piv[k]);
    }
    for i in 0..n {
        let row = &a[i * n..i * n + i];
        let s: f64 = row.iter().zip(&b[..i]).map(|(x, y)| x * y).sum();
        b[i] -= s;
    }
    for i in (0..n).rev() {
        let row = &a[i * n + i + 1..(i + 1) * n];
        let s: f64 = row.iter().zip(&b[i + 1..n]).map(|(x, y)| x * y).sum();
        b[i] = (b[i] - s) / a[i * n + i];
    }
}

/// Factor and solve `a x = b` in place (`b` becomes `x`).
pub fn lu_solve(a: &mut [f64], n: usize, piv: &mut [usize], b: &mut [f64]) -> bool {
    if !lu_factor(a, n, piv) {
        return false;
    }
    lu_apply(a, n, piv, b);
    true
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn matching_and_blocks() {
        // eq0: w0, w1; eq1: w1; eq2: w2, w0 ; a chain with a loop between 0 and 2.
        let inc = vec![vec![0, 1], vec![1], vec![2, 0]];
        let m = match_equations(&inc, 3).unwrap();
        assert_eq!(m[1], 1);
        let mut eq_of = [0; 3];
        for (i, &j) in m.iter().enumerate() {
            eq_of[j] = i;
        }
        let deps: Vec<Vec<usize>> = inc
            .iter()
            .enumerate()
            .map(|(i, r)| r.iter().map(|&j| eq_of[j]).filter(|&k| k != i).collect())
            .collect();
        let c = tarjan(&deps);
        // eq1 first (nothing needed), then eq0 and eq2 in some order.
        assert_eq!(c[0], vec![1]);
        assert_eq!(c.len(), 3);
        assert!(match_equations(&[vec![0], vec![0]], 2).is_err());
    }

    #[test]
    fn lu_solves() {
        let mut a = vec![0.0, 2.0, 1.0, 1.0, 1.0, 0.0, 3.0, 0.0, 1.0];
        let mut b = vec![3.0, 2.0, 4.0];
        let mut p = vec![0; 3];
        assert!(lu_solve(&mut a, 3, &mut p, &mut b));
        for (x, e) in b.iter().zip([1.0, 1.0, 1.0]) {
            assert!((x - e).abs() < 1e-14);
        }
    }
}
