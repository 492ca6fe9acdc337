//! Lowering: from the AST of one top-level block to a [`FlatModel`].
//!
//! Instances are flattened recursively (the instance path becomes a name
//! prefix, `dt.g1.phi`); an instance's inputs become algebraic variables that
//! the parent must determine with connection equations; parameters are
//! evaluated to numbers (with overrides); `let` definitions and outputs are
//! lowered on first use, with cycle detection; units are converted to SI and
//! dimensions checked wherever both sides of an operation carry one.

use crate::expr::{Arena, NodeId, Table, F1, F2};
use crate::model::*;
use crate::numerics::Tolerances;
use crate::units::{self, Dim, Unit};
use fdic_grammar::ast::*;
use fdic_grammar::parser::STATEMENT_KEYWORDS;
use fdic_grammar::{Code, Diagnostic, Span};
use std::collections::HashMap;

mod linear;

/// What is known of an expression's dimension.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum DimInfo {
    /// A dimension given by units in the source.
    Known(Dim),
    /// A bare number: adapts to what it is combined with.
    Free,
    /// Depends on something declared without a unit: not checked.
    Unknown,
}

#[derive(Clone, Copy, Debug)]
enum Entry {
    Param(usize),
    State(usize),
    Alg(usize),
    Input(usize),
    Lazy(usize),
    Instance(usize),
    Table(usize),
}

#[derive(Clone, Copy, Debug, PartialEq)]
enum EvalState<T> {
    Todo,
    Busy,
    Done(T),
}

struct ParamItem<'a> {
    name: String,
    span: Span,
    expr: &'a Expr,
    unit: Option<Unit>,
    scope: usize,
    over: Option<(f64, DimInfo, Span)>,
    /// A value set from outside (a model set's member, a Monte Carlo
    /// draw), in SI: it replaces the value, the declaration keeps its unit.
    set: Option<f64>,
    state: EvalState<(f64, DimInfo)>,
}

struct LazyItem<'a> {
    name: String,
    span: Span,
    expr: Option<&'a Expr>,
    scope: usize,
    /// A sensor fault added to an output.
    extra: Option<(NodeId, DimInfo)>,
    /// The declared signal of an output; `None` for a `let`.
    output: Option<Signal>,
    state: EvalState<(NodeId, DimInfo)>,
}

struct TableInfo {
    id: u32,
    xdim: DimInfo,
    ydim: DimInfo,
}

struct Scope {
    prefix: String,
    names: HashMap<String, (Entry, Span)>,
    order: Vec<String>,
}

struct InputInfo {
    role: Option<Role>,
    node: NodeId,
    dim: DimInfo,
    reported: bool,
    used: bool,
}

/// Lowering state for one top-level block.
pub struct Lowerer<'a> {
    /// Uses of parameters declared without a unit whose value is a bare
    /// number (dimensionless by that): named in the hint of a unit mismatch
    /// around them.
    bare_uses: Vec<(String, Span)>,
    file: &'a File,
    m: FlatModel,
    diags: Vec<Diagnostic>,
    scopes: Vec<Scope>,
    params: Vec<ParamItem<'a>>,
    lazies: Vec<LazyItem<'a>>,
    tables: Vec<TableInfo>,
    inputs: Vec<InputInfo>,
    stack: Vec<String>,
    /// Nesting of definitions being evaluated (`let`s and parameters that
    /// refer to each other), against [`MAX_DEFINITION_DEPTH`].
    depth: usize,
    /// Blocks instanced so far, against [`MAX_INSTANCES`].
    instanced: usize,
    /// Parameter values set from outside, by dotted path; removed when used.
    set_parameters: HashMap<String, f64>,
}

/// The deepest chain of definitions referring to each other (`let a2 = a1;
/// let a3 = a2; ...`, parameters likewise) and of instance levels that is
/// lowered; deeper is E0003 (lowering is recursive).
pub const MAX_DEFINITION_DEPTH: usize = 1000;
/// Unknown names get a did-you-mean hint in the first this many
/// diagnostics of a lowering (the CLI shows the first 100).
pub const SUGGESTED_DIAGNOSTICS: usize = 200;
/// The most block instances one model may flatten to (fan-out grows
/// exponentially with the instance depth); more is E0003.
pub const MAX_INSTANCES: usize = 10_000;

/// Names of the models that some other block instances (components).
pub fn instanced_models(file: &File) -> Vec<String> {
    instance_users(file).into_iter().map(|(m, _)| m).collect()
}

/// For each instanced model, the blocks that instance it (both in file order).
pub fn instance_users(file: &File) -> Vec<(String, Vec<String>)> {
    let mut out: Vec<(String, Vec<String>)> = Vec::new();
    for b in &file.blocks {
        for s in &b.stmts {
            for model in instance_targets(&s.kind) {
                let pos = out.iter().position(|(m, _)| *m == model.name);
                let users = match pos {
                    Some(i) => &mut out[i].1,
                    None => {
                        out.push((model.name.clone(), Vec::new()));
                        &mut out.last_mut().expect("just pushed").1
                    }
                };
                if !users.contains(&b.name.name) {
                    users.push(b.name.name.clone());
                }
            }
        }
    }
    out
}

/// The blocks an instance statement instances: its model, or every block of
/// its composition.
fn instance_targets(kind: &StmtKind) -> Vec<&Ident> {
    fn leaves<'c>(c: &'c Compose, out: &mut Vec<&'c Ident>) {
        for a in &c.args {
            match a {
                ComposeArg::Block(b) => out.push(b),
                ComposeArg::Nested(n) => leaves(n, out),
                ComposeArg::Sign(..) => {}
            }
        }
    }
    let mut out = Vec::new();
    match kind {
        StmtKind::Instance {
            compose: Some(c), ..
        } => leaves(c, &mut out),
        StmtKind::Instance { model, .. } => out.push(model),
        _ => {}
    }
    out
}

/// Diagnostics that concern the file as a whole: duplicate block names and unknown block keywords.
pub fn file_diagnostics(file: &File) -> Vec<Diagnostic> {
    let mut d = Vec::new();
    let mut seen: HashMap<&str, Span> = HashMap::new();
    for b in &file.blocks {
        if let Some(first) = seen.get(b.name.name.as_str()) {
            d.push(
                Diagnostic::error(
                    Code::Duplicate,
                    b.name.span,
                    format!("`{}` is defined twice", b.name.name),
                )
                .label("second definition")
                .related(*first, "first defined here")
                .hint("rename one of the blocks"),
            );
        } else {
            seen.insert(&b.name.name, b.name.span);
        }
    }
    let spec_names = file.specs.iter().map(|s| &s.name);
    let scenario_names = file.scenarios.iter().map(|s| &s.name);
    let set_names = file.modelsets.iter().map(|s| &s.name);
    for (what, names) in [
        ("specification", spec_names.collect::<Vec<_>>()),
        ("scenario", scenario_names.collect::<Vec<_>>()),
        ("model set", set_names.collect::<Vec<_>>()),
    ] {
        let mut seen: HashMap<&str, Span> = HashMap::new();
        for n in names {
            if let Some(first) = seen.get(n.name.as_str()) {
                d.push(
                    Diagnostic::error(
                        Code::Duplicate,
                        n.span,
                        format!("{what} `{}` is defined twice", n.name),
                    )
                    .label("second definition")
                    .related(*first, "first defined here")
                    .hint(format!("rename one of the {what}s")),
                );
            } else {
                seen.insert(&n.name, n.span);
            }
        }
    }
    // Instance cycles among blocks (a component cycle has no root to lower).
    let edges: Vec<Vec<(usize, Span)>> = file
        .blocks
        .iter()
        .map(|b| {
            b.stmts
                .iter()
                .flat_map(|s| instance_targets(&s.kind))
                .filter_map(|model| {
                    file.blocks
                        .iter()
                        .position(|t| t.name.name == model.name)
                        .map(|t| (t, model.span))
                })
                .collect()
        })
        .collect();
    // Depth-first search; every back edge closes a cycle and is reported.
    fn dfs(
        v: usize,
        edges: &[Vec<(usize, Span)>],
        color: &mut [u8],
        path: &mut Vec<usize>,
        cycles: &mut Vec<(Vec<usize>, Span)>,
    ) {
        color[v] = 1;
        path.push(v);
        for &(w, sp) in &edges[v] {
            if color[w] == 1 {
                let start = path.iter().position(|&x| x == w).unwrap_or(0);
                let mut cyc = path[start..].to_vec();
                cyc.push(w);
                cycles.push((cyc, sp));
            } else if color[w] == 0 {
                dfs(w, edges, color, path, cycles);
            }
        }
        path.pop();
        color[v] = 2;
    }
    let mut color = vec![0u8; file.blocks.len()];
    let mut cycles = Vec::new();
    for v in 0..file.blocks.len() {
        if color[v] == 0 {
            dfs(v, &edges, &mut color, &mut Vec::new(), &mut cycles);
        }
    }
    for (cyc, sp) in cycles {
        let names: Vec<&str> = cyc
            .iter()
            .map(|&i| file.blocks[i].name.name.as_str())
            .collect();
        d.push(
            Diagnostic::error(
                Code::RecursiveInstance,
                sp,
                format!("`{}` instances itself", names[0]),
            )
            .label(format!("instance chain: {}", names.join(" -> ")))
            .hint("a model cannot contain an instance of itself, directly or through other models"),
        );
    }
    for u in &file.unknown {
        let diag = Diagnostic::error(
            Code::UnknownKeyword,
            u.word.span,
            format!("unknown block keyword `{}`", u.word.name),
        )
        .label("not a block keyword")
        .suggest(
            &u.word.name,
            fdic_grammar::parser::BLOCK_KEYWORDS.iter().copied(),
            Some("blocks are `model`, `linear` and `transfer`".into()),
        );
        d.push(diag);
    }
    d
}

/// Lower the block `name` of `file` as the top-level model.
pub fn lower(file: &File, name: &str) -> Result<FlatModel, Vec<Diagnostic>> {
    lower_with(file, name, &file_diagnostics(file))
}

/// [`lower`] with the file's diagnostics ([`file_diagnostics`]) computed
/// once for all its blocks (lowering every block of a file of `B` blocks
/// was `O(B²)` otherwise).
pub fn lower_with(
    file: &File,
    name: &str,
    file_diags: &[Diagnostic],
) -> Result<FlatModel, Vec<Diagnostic>> {
    lower_with_parameters(file, name, file_diags, &HashMap::new())
}

/// [`lower_with`] with parameter values set from outside (SI values by
/// dotted path, `dt.k2`; they take precedence over instance arguments), for
/// Monte Carlo runs over parameter ranges. A path that names no parameter
/// of the lowered model is E0108.
pub fn lower_with_parameters(
    file: &File,
    name: &str,
    file_diags: &[Diagnostic],
    parameters: &HashMap<String, f64>,
) -> Result<FlatModel, Vec<Diagnostic>> {
    let mut diags = file_diags.to_vec();
    let Some(block) = file.block(name) else {
        diags.push(Diagnostic::error(
            Code::UnknownModel,
            Span::default(),
            format!("no block named `{name}` in the file"),
        ));
        return Err(diags);
    };
    let mut lw = Lowerer {
        bare_uses: Vec::new(),
        file,
        m: FlatModel {
            name: name.to_string(),
            doc: block.doc.clone(),
            span: block.name.span,
            arena: Arena::new(),
            states: vec![],
            algebraics: vec![],
            inputs: vec![],
            outputs: vec![],
            equations: vec![],
            vars: vec![],
            der_var: vec![],
            state_var: vec![],
            alg_var: vec![],
            input_var: vec![],
            operating_points: vec![],
            trims: vec![],
            sample_time: None,
            transfer: None,
            linear: Default::default(),
            parameters: vec![],
            parameter_units: vec![],
            warnings: vec![],
        },
        diags,
        set_parameters: parameters.clone(),
        scopes: vec![],
        params: vec![],
        lazies: vec![],
        tables: vec![],
        inputs: vec![],
        stack: vec![],
        depth: 0,
        instanced: 0,
    };
    lw.instantiate(block, String::new(), HashMap::new(), true);
    lw.finish_inputs();
    lw.record_parameters();
    let mut unused: Vec<String> = lw.set_parameters.keys().cloned().collect();
    unused.sort();
    for path in unused {
        let known: Vec<String> = lw.m.parameters.iter().map(|(n, _)| n.clone()).collect();
        let d = Diagnostic::error(
            Code::UnknownOverride,
            block.name.span,
            format!("`{name}` has no parameter `{path}`"),
        )
        .label("the parameter set from outside is not in this model");
        let d = d.suggest(
            &path,
            known.iter().map(|s| s.as_str()),
            Some("parameters are named by their instance path, e.g. `dt.k2`".into()),
        );
        lw.diags.push(d);
    }
    // Linear blocks are general descriptor systems (higher index allowed); the
    // index-1 structural check applies to equation models.
    if block.kind == BlockKind::Model && !lw.diags.iter().any(|d| d.is_error()) {
        crate::structure::check(&mut lw.m, &mut lw.diags);
    }
    let (errors, warnings): (Vec<_>, Vec<_>) = lw.diags.into_iter().partition(|d| d.is_error());
    if errors.is_empty() {
        lw.m.warnings = warnings;
        Ok(lw.m)
    } else {
        Err(errors.into_iter().chain(warnings).collect())
    }
}

/// The unit as the user writes it (`rad/s`, `N*m/rad`, `kg*m^2`), not
/// normalized to negative exponents.
/// A fault kind that is neither `sensor` nor `actuator`.
fn unknown_fault_kind(kind: &Ident) -> Diagnostic {
    Diagnostic::error(
        Code::UnknownFaultKind,
        kind.span,
        format!("unknown fault kind `{}`", kind.name),
    )
    .label("not a fault kind")
    .suggest(
        &kind.name,
        ["sensor", "actuator"],
        Some("fault kinds are `sensor(output)` and `actuator(input)`".into()),
    )
}

fn unit_text(u: &UnitExpr) -> String {
    u.text()
}

/// The three kinds of operating-point entries.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Slot {
    Set,
    Fix,
    Free,
}

const FUNCTIONS: &[(&str, usize, usize)] = &[
    ("sin", 1, 1),
    ("cos", 1, 1),
    ("tan", 1, 1),
    ("tanh", 1, 1),
    ("exp", 1, 1),
    ("log", 1, 1),
    ("sqrt", 1, 1),
    ("abs", 1, 1),
    ("sign", 1, 1),
    ("atan2", 2, 2),
    ("min", 2, 2),
    ("max", 2, 2),
    ("pow", 2, 2),
    ("sat", 2, 3),
    ("deadzone", 2, 2),
    ("der", 1, 1),
    ("unmodeled", 1, 1),
    ("linear_as", 2, 2),
];

/// The ports of an instanced block or a composition, in order: input ports
/// (algebraic variables, by index) and output values, with their names.
#[derive(Clone, Default)]
struct Ports {
    inputs: Vec<(String, usize)>,
    outputs: Vec<(String, NodeId, DimInfo)>,
}

/// A `fault NAME [unit] : kind(target) "doc";` of a `linear` or `transfer` block.
type FaultDecl<'a> = (
    &'a Ident,
    &'a Option<UnitExpr>,
    &'a Ident,
    &'a Path,
    &'a Option<String>,
);

impl<'a> Lowerer<'a> {
    fn err(&mut self, d: Diagnostic) {
        self.diags.push(d);
    }

    fn resolve_unit(&mut self, u: &Option<UnitExpr>) -> Option<Unit> {
        let u = u.as_ref()?;
        match units::resolve(u) {
            Ok(x) => Some(x),
            Err(d) => {
                self.err(d);
                None
            }
        }
    }

    fn signal(
        &mut self,
        prefix: &str,
        name: &Ident,
        unit: &Option<UnitExpr>,
        doc: &Option<String>,
    ) -> Signal {
        let resolved = self.resolve_unit(unit);
        Signal {
            name: format!("{prefix}{}", name.name),
            unit: unit.as_ref().map(unit_text),
            scale: resolved.map_or(1.0, |u| u.scale),
            dim: resolved.map(|u| u.dim),
            doc: doc.clone(),
            span: name.span,
        }
    }

    fn declare(&mut self, scope: usize, name: &Ident, e: Entry) {
        let sc = &mut self.scopes[scope];
        if let Some((_, first)) = sc.names.get(&name.name) {
            let first = *first;
            self.err(
                Diagnostic::error(
                    Code::Duplicate,
                    name.span,
                    format!("`{}` is declared twice", name.name),
                )
                .label("second declaration")
                .related(first, "first declared here")
                .hint("each name in a block must be unique; rename one"),
            );
            return;
        }
        sc.names.insert(name.name.clone(), (e, name.span));
        sc.order.push(name.name.clone());
    }

    fn new_state(&mut self, s: Signal) -> usize {
        let i = self.m.states.len();
        self.m.states.push(s);
        let dv = self.m.vars.len() as u32;
        self.m.vars.push(VarKind::Der(i));
        let sv = self.m.vars.len() as u32;
        self.m.vars.push(VarKind::State(i));
        self.m.der_var.push(dv);
        self.m.state_var.push(sv);
        i
    }

    fn new_alg(&mut self, s: Signal) -> usize {
        let i = self.m.algebraics.len();
        self.m.algebraics.push(s);
        let v = self.m.vars.len() as u32;
        self.m.vars.push(VarKind::Algebraic(i));
        self.m.alg_var.push(v);
        i
    }

    fn new_input(&mut self, s: Signal, role: Option<Role>) -> usize {
        let i = self.m.inputs.len();
        let dim = s.dim.map_or(DimInfo::Unknown, DimInfo::Known);
        self.m.inputs.push(Input {
            signal: s,
            role: role.unwrap_or(Role::Aux),
            acts_on: None,
            senses: None,
        });
        let v = self.m.vars.len() as u32;
        self.m.vars.push(VarKind::Input(i));
        self.m.input_var.push(v);
        let node = self.m.arena.var(v);
        self.inputs.push(InputInfo {
            role,
            node,
            dim,
            reported: false,
            used: false,
        });
        i
    }

    fn new_scope(&mut self, prefix: String) -> usize {
        self.scopes.push(Scope {
            prefix,
            names: HashMap::new(),
            order: vec![],
        });
        self.scopes.len() - 1
    }

    /// Instantiate a block under `prefix`; returns its scope.
    fn instantiate(
        &mut self,
        block: &'a Block,
        prefix: String,
        overrides: HashMap<String, (f64, DimInfo, Span)>,
        top: bool,
    ) -> usize {
        self.stack.push(block.name.name.clone());
        let scope = self.new_scope(prefix.clone());
        self.declare_params(block, scope, overrides);
        match block.kind {
            BlockKind::Model => self.instantiate_model(block, scope, prefix, top),
            BlockKind::Linear | BlockKind::Transfer => {
                self.instantiate_linear(block, scope, prefix, top)
            }
        }
        self.stack.pop();
        scope
    }

    fn declare_params(
        &mut self,
        block: &'a Block,
        scope: usize,
        mut overrides: HashMap<String, (f64, DimInfo, Span)>,
    ) {
        for s in &block.stmts {
            if let StmtKind::Parameter {
                name, unit, value, ..
            } = &s.kind
            {
                let unit = self.resolve_unit(unit);
                let prefix = self.scopes[scope].prefix.clone();
                let set = self
                    .set_parameters
                    .remove(&format!("{prefix}{}", name.name));
                let over = overrides.remove(&name.name);
                let i = self.params.len();
                self.params.push(ParamItem {
                    name: name.name.clone(),
                    span: name.span,
                    expr: value,
                    unit,
                    scope,
                    over,
                    set,
                    state: EvalState::Todo,
                });
                self.declare(scope, name, Entry::Param(i));
            }
        }
        let mut left: Vec<_> = overrides.into_iter().collect();
        left.sort_by_key(|(_, (_, _, sp))| sp.start);
        for (name, (_, _, sp)) in left {
            let params: Vec<&str> = block
                .stmts
                .iter()
                .filter_map(|s| match &s.kind {
                    StmtKind::Parameter { name, .. } => Some(name.name.as_str()),
                    _ => None,
                })
                .collect();
            let mut d = Diagnostic::error(
                Code::UnknownOverride,
                sp,
                format!("`{}` has no parameter `{name}`", block.name.name),
            )
            .label("not a parameter of the instanced model");
            d = d.suggest(
                &name,
                params.iter().copied(),
                Some(format!("its parameters are: {}", params.join(", "))),
            );
            self.err(d);
        }
    }

    /// The body of a block whose scope and parameters are set up by [`Self::instantiate`].
    /// (Long, about 180 lines: the collecting pass over a model block's
    /// statements, one arm per statement kind, then the instances, faults,
    /// equations and lazy items lowered in that order — the shape
    /// `instantiate_linear` is split into.)
    fn instantiate_model(&mut self, block: &'a Block, scope: usize, prefix: String, top: bool) {
        let mut instances = Vec::new();
        let mut equations = Vec::new();
        let mut faults = Vec::new();
        let mut points = Vec::new();
        for s in &block.stmts {
            match &s.kind {
                StmtKind::Parameter { .. } => {}
                StmtKind::Signal {
                    kind,
                    names,
                    unit,
                    role,
                    value,
                    doc,
                } => {
                    for n in names {
                        let sig = self.signal(&prefix, n, unit, doc);
                        let entry = match kind {
                            SignalKind::State => Entry::State(self.new_state(sig)),
                            SignalKind::Var => Entry::Alg(self.new_alg(sig)),
                            SignalKind::Input if top => {
                                let r = role.as_ref().and_then(|r| self.role(r));
                                Entry::Input(self.new_input(sig, r))
                            }
                            SignalKind::Input => Entry::Alg(self.new_alg(sig)),
                            SignalKind::Output => {
                                if value.is_none() {
                                    self.err(
                                        Diagnostic::error(
                                            Code::Missing,
                                            n.span,
                                            format!(
                                                "output `{}` has no defining expression",
                                                n.name
                                            ),
                                        )
                                        .label("needs `= expression`")
                                        .hint(format!("write `output {} = <expression>;`", n.name)),
                                    );
                                }
                                let i = self.lazies.len();
                                let output = Some(self.signal("", n, unit, doc));
                                self.lazies.push(LazyItem {
                                    name: n.name.clone(),
                                    span: n.span,
                                    expr: value.as_ref(),
                                    scope,
                                    extra: None,
                                    output,
                                    state: EvalState::Todo,
                                });
                                Entry::Lazy(i)
                            }
                        };
                        self.declare(scope, n, entry);
                    }
                }
                StmtKind::Fault {
                    name,
                    unit,
                    kind,
                    target,
                    doc,
                } => {
                    if !top {
                        self.err(
                            Diagnostic::error(Code::NotAllowedHere, s.span, "faults are declared in the model being lowered, not in a component")
                                .label("inside an instanced model")
                                .hint("move the fault to the top-level model and target the instance's signal there"),
                        );
                        continue;
                    }
                    let sig = self.signal(&prefix, name, unit, doc);
                    let i = self.new_input(sig, Some(Role::Fault));
                    self.declare(scope, name, Entry::Input(i));
                    faults.push((i, kind, target, s.span));
                }
                StmtKind::Let { name, value } => {
                    let i = self.lazies.len();
                    self.lazies.push(LazyItem {
                        name: name.name.clone(),
                        span: name.span,
                        expr: Some(value),
                        scope,
                        extra: None,
                        output: None,
                        state: EvalState::Todo,
                    });
                    self.declare(scope, name, Entry::Lazy(i));
                }
                StmtKind::Instance {
                    name,
                    model,
                    overrides,
                    compose,
                    ..
                } => {
                    self.declare(scope, name, Entry::Instance(usize::MAX));
                    instances.push((name, model, overrides, compose.as_ref()));
                }
                StmtKind::Table { name, rows, .. } => {
                    let t = self.table(scope, name, rows, s.span);
                    self.declare(scope, name, Entry::Table(t));
                }
                StmtKind::OperatingPoint { .. } | StmtKind::Trim { .. } => points.push(s),
                StmtKind::Equation { lhs, rhs } => equations.push((lhs, rhs, s.span)),
                StmtKind::Unknown { word } => self.unknown_keyword(word),
            }
        }
        for (name, model, overrides, compose) in instances {
            let child = match compose {
                Some(c) => self.composition(scope, name, c),
                None => self.instance(scope, name, model, overrides),
            };
            if let Some(c) = child {
                self.scopes[scope]
                    .names
                    .insert(name.name.clone(), (Entry::Instance(c), name.span));
            }
        }
        for (i, kind, target, span) in faults {
            self.fault(scope, i, kind, target, span);
        }
        for (lhs, rhs, span) in equations {
            if matches!(lhs.kind, ExprKind::Matrix(_)) || matches!(rhs.kind, ExprKind::Matrix(_)) {
                self.err(
                    Diagnostic::error(
                        Code::MatrixInScalarContext,
                        span,
                        "matrix literal in a model equation",
                    )
                    .label("equations of a model are scalar")
                    .hint("give matrices in a `linear` block and instance it"),
                );
                continue;
            }
            let (l, ld) = self.expr(scope, lhs);
            let (r, rd) = self.expr(scope, rhs);
            self.check_same(ld, rd, span, "the two sides of the equation");
            let residual = self.m.arena.sub(l, r);
            self.m.equations.push(Equation {
                residual,
                span,
                origin: prefix.trim_end_matches('.').to_string(),
            });
        }
        // Lower every let and output of this scope, used or not, so errors surface.
        let lazies: Vec<usize> = (0..self.lazies.len())
            .filter(|&i| self.lazies[i].scope == scope)
            .collect();
        for i in lazies {
            let (node, dim) = self.force_lazy(i);
            let Some(sig) = self.lazies[i].output.clone().filter(|_| top) else {
                continue;
            };
            if let (Some(u), DimInfo::Known(d)) = (sig.dim, dim) {
                if u != d {
                    self.err(
                        Diagnostic::error(
                            Code::UnitMismatch,
                            sig.span,
                            format!(
                                "output `{}` is declared [{u}] but its expression is [{d}]",
                                sig.name
                            ),
                        )
                        .label("declared unit differs from the expression's"),
                    );
                }
            }
            self.m.outputs.push(Output {
                signal: sig,
                expr: node,
            });
        }
        if top {
            for s in points {
                self.point(scope, s);
            }
        }
    }

    fn role(&mut self, r: &Ident) -> Option<Role> {
        let role = Role::parse(&r.name);
        if role.is_none() {
            let names = Role::ALL.map(|r| r.name());
            let mut d = Diagnostic::error(
                Code::UnknownRole,
                r.span,
                format!("unknown input role `{}`", r.name),
            )
            .label("not a role");
            d = d.suggest(
                &r.name,
                names,
                Some("roles are control, disturbance, fault, noise and aux".into()),
            );
            self.err(d);
        }
        role
    }

    fn unknown_keyword(&mut self, word: &Ident) {
        let mut d = Diagnostic::error(
            Code::UnknownKeyword,
            word.span,
            format!("unknown keyword `{}`", word.name),
        )
        .label("a statement cannot start with two names");
        d = d.suggest(
            &word.name,
            STATEMENT_KEYWORDS.iter().copied().chain(["fix", "free"]),
            Some(format!(
                "statements start with one of: {}",
                STATEMENT_KEYWORDS.join(", ")
            )),
        );
        self.err(d);
    }

    fn instance(
        &mut self,
        scope: usize,
        name: &Ident,
        model: &Ident,
        overrides: &'a [NamedArg],
    ) -> Option<usize> {
        let Some(block) = self.file.block(&model.name) else {
            let names: Vec<&str> = self
                .file
                .blocks
                .iter()
                .map(|b| b.name.name.as_str())
                .collect();
            let mut d = Diagnostic::error(
                Code::UnknownModel,
                model.span,
                format!("no model named `{}`", model.name),
            )
            .label("not defined in this file");
            d = d.suggest(&model.name, names.iter().copied(), None);
            self.err(d);
            return None;
        };
        if self.stack.contains(&model.name) {
            // Every instance cycle is reported by `file_diagnostics`, which
            // `lower` always runs; here the recursion only has to stop.
            return None;
        }
        if !self.instance_allowed(name.span) {
            return None;
        }
        let mut ov = HashMap::new();
        for a in overrides {
            let (n, d) = self.expr(scope, &a.value);
            match self.m.arena.constant(n) {
                Some(v) => {
                    if ov
                        .insert(a.name.name.clone(), (v, d, a.name.span))
                        .is_some()
                    {
                        self.err(
                            Diagnostic::error(
                                Code::DuplicateAssignment,
                                a.name.span,
                                format!("parameter `{}` overridden twice", a.name.name),
                            )
                            .label("second override"),
                        );
                    }
                }
                None => self.err(
                    Diagnostic::error(
                        Code::NonConstantParameter,
                        a.value.span,
                        format!("override of `{}` is not a constant", a.name.name),
                    )
                    .label("depends on signals")
                    .hint("parameter overrides may use numbers and parameters only"),
                ),
            }
        }
        let prefix = format!("{}{}.", self.scopes[scope].prefix, name.name);
        if block.is_discrete() {
            self.err(
                Diagnostic::error(
                    Code::BadSampleTime,
                    name.span,
                    format!(
                        "`{}` is discrete-time and cannot be instanced in a model",
                        model.name
                    ),
                )
                .label("discrete block inside a continuous model")
                .hint("lower the discrete block on its own, or give it in `s`"),
            );
            return None;
        }
        Some(self.instantiate(block, prefix, ov, false))
    }

    /// `instance NAME = series(..) | parallel(..) | feedback(..) | append(..);`:
    /// the composed blocks are instanced inside `NAME`, their ports wired
    /// by equations, and `NAME`'s ports declared as those of the composite
    /// (see [`Ports`]). Returns the instance's scope.
    fn composition(&mut self, scope: usize, name: &Ident, c: &'a Compose) -> Option<usize> {
        let prefix = format!("{}{}.", self.scopes[scope].prefix, name.name);
        let mut count = HashMap::new();
        let ports = self.compose_ports(&prefix, c, &mut count)?;
        let sc = self.new_scope(prefix);
        let mut taken: HashMap<String, usize> = HashMap::new();
        let mut unique = |n: &str| {
            let k = taken.entry(n.to_string()).or_insert(0);
            *k += 1;
            if *k == 1 {
                n.to_string()
            } else {
                format!("{n}_{k}")
            }
        };
        for (n, alg) in ports.inputs {
            let id = Ident {
                name: unique(&n),
                span: c.span,
            };
            self.declare(sc, &id, Entry::Alg(alg));
        }
        for (n, node, dim) in ports.outputs {
            let id = Ident {
                name: unique(&n),
                span: c.span,
            };
            let l = self.lazies.len();
            self.lazies.push(LazyItem {
                name: id.name.clone(),
                span: c.span,
                expr: None,
                scope: sc,
                extra: None,
                output: None,
                state: EvalState::Done((node, dim)),
            });
            self.declare(sc, &id, Entry::Lazy(l));
        }
        Some(sc)
    }

    /// The ports of one argument of a composition.
    fn compose_arg(
        &mut self,
        prefix: &str,
        a: &'a ComposeArg,
        count: &mut HashMap<String, usize>,
    ) -> Option<Ports> {
        match a {
            ComposeArg::Nested(c) => self.compose_ports(prefix, c, count),
            ComposeArg::Sign(_, sp) => {
                self.err(
                    Diagnostic::error(
                        Code::BadComposition,
                        *sp,
                        "a sign where a block is expected",
                    )
                    .label("not a block")
                    .hint(
                        "only `feedback` takes a sign, as its third argument: `feedback(G, H, +1)`",
                    ),
                );
                None
            }
            ComposeArg::Block(b) => {
                let Some(block) = self.file.block(&b.name) else {
                    let names: Vec<&str> = self
                        .file
                        .blocks
                        .iter()
                        .map(|x| x.name.name.as_str())
                        .collect();
                    let d = Diagnostic::error(
                        Code::UnknownModel,
                        b.span,
                        format!("no block named `{}`", b.name),
                    )
                    .label("not defined in this file")
                    .suggest(&b.name, names.iter().copied(), None);
                    self.err(d);
                    return None;
                };
                if block.kind == BlockKind::Model || block.is_discrete() {
                    self.err(
                        Diagnostic::error(
                            Code::BadComposition,
                            b.span,
                            format!("`{}` cannot be composed", b.name),
                        )
                        .label(if block.kind == BlockKind::Model {
                            "an equation model"
                        } else {
                            "a discrete-time block"
                        })
                        .hint("series, parallel, feedback and append compose continuous `linear` and `transfer` blocks; instance a model and connect it with equations"),
                    );
                    return None;
                }
                let k = count.entry(b.name.clone()).or_insert(0);
                *k += 1;
                let leaf = if *k == 1 {
                    b.name.clone()
                } else {
                    format!("{}_{k}", b.name)
                };
                if !self.instance_allowed(b.span) {
                    return None;
                }
                let sc = self.instantiate(block, format!("{prefix}{leaf}."), HashMap::new(), false);
                let mut ports = Ports::default();
                for st in &block.stmts {
                    let StmtKind::Signal { kind, names, .. } = &st.kind else {
                        continue;
                    };
                    for n in names {
                        match (kind, self.scopes[sc].names.get(&n.name).map(|e| e.0)) {
                            (SignalKind::Input, Some(Entry::Alg(i))) => {
                                ports.inputs.push((n.name.clone(), i));
                            }
                            (SignalKind::Output, Some(Entry::Lazy(l))) => {
                                if let EvalState::Done((node, dim)) = self.lazies[l].state {
                                    ports.outputs.push((n.name.clone(), node, dim));
                                }
                            }
                            _ => {}
                        }
                    }
                }
                Some(ports)
            }
        }
    }

    /// The ports of a composition, its blocks instanced under `prefix` and
    /// wired: `series(G1, G2)`: `u₂ = y₁`, ports `(u₁, y₂)`;
    /// `parallel(G1, G2)`: `u₁ = u₂ = v`, `y = y₁ + y₂`; `feedback(G1, G2, s)`:
    /// `u₁ = v + s y₂`, `u₂ = y₁`, ports `(v, y₁)`, `s = −1` unless given;
    /// `append(G1, …)`: every port of each.
    fn compose_ports(
        &mut self,
        prefix: &str,
        c: &'a Compose,
        count: &mut HashMap<String, usize>,
    ) -> Option<Ports> {
        let op = c.op.name.as_str();
        let systems: Vec<&ComposeArg> = c
            .args
            .iter()
            .filter(|a| !(op == "feedback" && matches!(a, ComposeArg::Sign(..))))
            .collect();
        let sign = c
            .args
            .iter()
            .find_map(|a| match a {
                ComposeArg::Sign(s, _) => Some(*s),
                _ => None,
            })
            .unwrap_or(-1.0);
        let arity_ok = match op {
            "append" => systems.len() >= 2,
            "feedback" => systems.len() == 2 && c.args.len() <= 3,
            _ => systems.len() == 2,
        };
        if !arity_ok {
            self.err(
                Diagnostic::error(
                    Code::BadComposition,
                    c.span,
                    format!("`{op}` takes {}", match op {
                        "append" => "two or more blocks",
                        "feedback" => "two blocks and an optional sign",
                        _ => "two blocks",
                    }),
                )
                .label(format!("{} given", systems.len()))
                .hint("series(K, P), parallel(G1, G2), feedback(G, H) or feedback(G, H, +1), append(G1, G2, ...)"),
            );
            return None;
        }
        let mut parts = Vec::new();
        for a in &systems {
            parts.push(self.compose_arg(prefix, a, count)?);
        }
        let k = count.entry(format!("#{op}")).or_insert(0);
        *k += 1;
        let own = format!("{prefix}{op}{k}.");
        let origin = own.trim_end_matches('.').to_string();
        let mismatch = |what: String| {
            Diagnostic::error(Code::BadComposition, c.span, format!("`{op}`: {what}"))
                .label("port counts differ")
                .hint("series(G1, G2) needs as many outputs of G1 as inputs of G2; parallel the same inputs and outputs; feedback(G, H) H from G's outputs to G's inputs")
        };
        match op {
            "series" => {
                let (g1, g2) = (&parts[0], &parts[1]);
                if g1.outputs.len() != g2.inputs.len() {
                    self.err(mismatch(format!(
                        "the first block has {} outputs, the second {} inputs",
                        g1.outputs.len(),
                        g2.inputs.len()
                    )));
                    return None;
                }
                self.wire(&g1.outputs, &g2.inputs, c.span, &origin);
                Some(Ports {
                    inputs: g1.inputs.clone(),
                    outputs: g2.outputs.clone(),
                })
            }
            "parallel" => {
                let (g1, g2) = (&parts[0], &parts[1]);
                if g1.inputs.len() != g2.inputs.len() || g1.outputs.len() != g2.outputs.len() {
                    self.err(mismatch(format!(
                        "{}x{} and {}x{} (outputs x inputs)",
                        g1.outputs.len(),
                        g1.inputs.len(),
                        g2.outputs.len(),
                        g2.inputs.len()
                    )));
                    return None;
                }
                let mut inputs = Vec::new();
                for (a, b) in g1.inputs.iter().zip(&g2.inputs) {
                    let (v, vn) = self.port(&own, &a.0, c.span);
                    self.port_equation(a.1, vn, c.span, &origin);
                    self.port_equation(b.1, vn, c.span, &origin);
                    inputs.push((a.0.clone(), v));
                }
                let outputs = g1
                    .outputs
                    .iter()
                    .zip(&g2.outputs)
                    .map(|(a, b)| (a.0.clone(), self.m.arena.add(a.1, b.1), a.2))
                    .collect();
                Some(Ports { inputs, outputs })
            }
            "feedback" => {
                let (g, h) = (&parts[0], &parts[1]);
                if h.inputs.len() != g.outputs.len() || h.outputs.len() != g.inputs.len() {
                    self.err(mismatch(format!(
                        "G is {}x{} and H {}x{}: H must be {}x{} (outputs x inputs)",
                        g.outputs.len(),
                        g.inputs.len(),
                        h.outputs.len(),
                        h.inputs.len(),
                        g.inputs.len(),
                        g.outputs.len()
                    )));
                    return None;
                }
                let mut inputs = Vec::new();
                for (a, y2) in g.inputs.iter().zip(&h.outputs) {
                    let (v, vn) = self.port(&own, &a.0, c.span);
                    let s = self.m.arena.num(sign);
                    let fb = self.m.arena.mul(s, y2.1);
                    let value = self.m.arena.add(vn, fb);
                    self.port_equation(a.1, value, c.span, &origin);
                    inputs.push((a.0.clone(), v));
                }
                self.wire(&g.outputs, &h.inputs, c.span, &origin);
                Some(Ports {
                    inputs,
                    outputs: g.outputs.clone(),
                })
            }
            "append" => {
                let mut all = Ports::default();
                for p in parts {
                    all.inputs.extend(p.inputs);
                    all.outputs.extend(p.outputs);
                }
                Some(all)
            }
            _ => unreachable!("grammar: composition operator {op}"),
        }
    }

    /// Whether one more instance stays within [`MAX_DEFINITION_DEPTH`]
    /// levels and [`MAX_INSTANCES`] blocks (else E0003, once).
    fn instance_allowed(&mut self, span: Span) -> bool {
        self.instanced += 1;
        let (levels, total) = (self.stack.len(), self.instanced);
        if levels < MAX_DEFINITION_DEPTH && total <= MAX_INSTANCES {
            return true;
        }
        if !self.diags.iter().any(|d| d.code == Code::TooDeep) {
            self.err(
                Diagnostic::error(
                    Code::TooDeep,
                    span,
                    if levels >= MAX_DEFINITION_DEPTH {
                        format!("instances nested more than {MAX_DEFINITION_DEPTH} levels deep")
                    } else {
                        format!("the model flattens to more than {MAX_INSTANCES} block instances")
                    },
                )
                .label("instanced here")
                .hint("instance counts multiply with each level: flatten the hierarchy or model the repeated part once"),
            );
        }
        false
    }

    /// A new input port (an algebraic variable) of a composition, and its node.
    fn port(&mut self, prefix: &str, name: &str, span: Span) -> (usize, NodeId) {
        let i = self.new_alg(Signal {
            name: format!("{prefix}{name}"),
            unit: None,
            scale: 1.0,
            dim: None,
            doc: None,
            span,
        });
        (i, self.m.arena.var(self.m.alg_var[i]))
    }

    /// `inputs[k] = outputs[k]`: one block's outputs into the next one's inputs.
    fn wire(
        &mut self,
        outputs: &[(String, NodeId, DimInfo)],
        inputs: &[(String, usize)],
        span: Span,
        origin: &str,
    ) {
        for (o, i) in outputs.iter().zip(inputs) {
            self.port_equation(i.1, o.1, span, origin);
        }
    }

    /// The wiring equation `port = value` of a composition.
    fn port_equation(&mut self, port: usize, value: NodeId, span: Span, origin: &str) {
        let v = self.m.arena.var(self.m.alg_var[port]);
        let residual = self.m.arena.sub(v, value);
        self.m.equations.push(Equation {
            residual,
            span,
            origin: origin.to_string(),
        });
    }

    fn fault(&mut self, scope: usize, i: usize, kind: &Ident, target: &Path, span: Span) {
        let entry = self.lookup(scope, target);
        let fnode = self.inputs[i].node;
        let fdim = self.inputs[i].dim;
        match (kind.name.as_str(), entry) {
            ("sensor", Some((Entry::Lazy(l), _))) if self.lazies[l].output.is_some() => {
                let odim = self.lazies[l].output.as_ref().and_then(|s| s.dim);
                if let (Some(od), DimInfo::Known(fd)) = (odim, fdim) {
                    if od != fd {
                        self.err(
                            Diagnostic::error(
                                Code::UnitMismatch,
                                span,
                                format!(
                                    "fault is [{fd}] but output `{}` is [{}]",
                                    target.dotted(),
                                    od
                                ),
                            )
                            .label("sensor fault with the wrong unit"),
                        );
                    }
                }
                self.lazies[l].extra = Some((fnode, fdim));
                self.m.inputs[i].senses = Some(target.dotted());
            }
            ("actuator", Some((Entry::Input(k), _))) => {
                let u = self.inputs[k].node;
                self.inputs[k].node = self.m.arena.add(u, fnode);
                self.m.inputs[i].acts_on = Some(target.dotted());
            }
            ("sensor", _) | ("actuator", _) => {
                let want = if kind.name == "sensor" {
                    "an output"
                } else {
                    "an input"
                };
                let sensor = kind.name == "sensor";
                let mut pool: Vec<String> = self.scopes[scope]
                    .names
                    .iter()
                    .filter(|(_, (e, _))| match *e {
                        Entry::Lazy(l) => sensor && self.lazies[l].output.is_some(),
                        Entry::Input(k) => !sensor && self.m.inputs[k].role != Role::Fault,
                        _ => false,
                    })
                    .map(|(n, _)| n.clone())
                    .collect();
                pool.sort();
                self.err(
                    Diagnostic::error(Code::BadFaultTarget, target.span, format!("`{}` is not {want} of this model", target.dotted()))
                        .label(format!("{} fault acts on {want}", if kind.name == "sensor" { "a sensor" } else { "an actuator" }))
                        .suggest(
                            &target.dotted(),
                            pool.iter().map(String::as_str),
                            Some("sensor faults add to outputs (y = Cx + f); actuator faults add to inputs (u + f)".into()),
                        ),
                );
            }
            _ => self.err(unknown_fault_kind(kind)),
        }
    }

    fn table(&mut self, scope: usize, name: &Ident, rows: &'a [TableRow], span: Span) -> usize {
        let mut xs = None;
        let mut ys = None;
        for r in rows {
            let unit = self.resolve_unit(&r.unit);
            let mut vals = Vec::new();
            for e in &r.values {
                let (n, _) = self.expr(scope, e);
                match self.m.arena.constant(n) {
                    Some(v) => vals.push(v * unit.map_or(1.0, |u| u.scale)),
                    None => self.err(
                        Diagnostic::error(
                            Code::BadTable,
                            e.span,
                            "table entries must be constants",
                        )
                        .label("not a constant"),
                    ),
                }
            }
            let dim = unit.map_or(DimInfo::Unknown, |u| DimInfo::Known(u.dim));
            match r.name.name.as_str() {
                "x" => xs = Some((vals, dim)),
                "y" => ys = Some((vals, dim)),
                other => self.err(
                    Diagnostic::error(
                        Code::BadTable,
                        r.name.span,
                        format!("unknown table row `{other}`"),
                    )
                    .label("rows are `x` and `y`")
                    .hint("write `x = [...];` then `y = [...];`"),
                ),
            }
        }
        let (Some((x, xdim)), Some((y, ydim))) = (xs, ys) else {
            self.err(
                Diagnostic::error(
                    Code::BadTable,
                    span,
                    format!("table `{}` needs rows `x` and `y`", name.name),
                )
                .label("incomplete table"),
            );
            return self.push_table(
                name,
                vec![0.0, 1.0],
                vec![0.0, 0.0],
                DimInfo::Unknown,
                DimInfo::Unknown,
            );
        };
        if x.len() != y.len() || x.len() < 2 {
            self.err(
                Diagnostic::error(
                    Code::BadTable,
                    span,
                    format!(
                        "table `{}` has {} x values and {} y values",
                        name.name,
                        x.len(),
                        y.len()
                    ),
                )
                .label("rows must have the same length, at least 2"),
            );
            return self.push_table(name, vec![0.0, 1.0], vec![0.0, 0.0], xdim, ydim);
        }
        if x.windows(2).any(|w| w[1] <= w[0]) {
            self.err(
                Diagnostic::error(
                    Code::BadTable,
                    span,
                    format!(
                        "the x values of table `{}` are not strictly increasing",
                        name.name
                    ),
                )
                .label("sort the breakpoints"),
            );
        }
        self.push_table(name, x, y, xdim, ydim)
    }

    fn push_table(
        &mut self,
        name: &Ident,
        x: Vec<f64>,
        y: Vec<f64>,
        xdim: DimInfo,
        ydim: DimInfo,
    ) -> usize {
        let id = self.m.arena.tables.len() as u32;
        self.m.arena.tables.push(Table {
            name: name.name.clone(),
            x,
            y,
        });
        self.tables.push(TableInfo { id, xdim, ydim });
        self.tables.len() - 1
    }

    // ---------------------------------------------------------------- names

    fn lookup(&self, scope: usize, p: &Path) -> Option<(Entry, usize)> {
        let mut sc = scope;
        for (k, part) in p.parts.iter().enumerate() {
            let (e, _) = *self.scopes[sc].names.get(&part.name)?;
            if k + 1 == p.parts.len() {
                return Some((e, sc));
            }
            match e {
                Entry::Instance(c) if c != usize::MAX => sc = c,
                _ => return None,
            }
        }
        None
    }

    fn unknown_name(&mut self, scope: usize, p: &Path) {
        // Find the deepest scope reached, to suggest from its names.
        let mut sc = scope;
        let mut bad = &p.parts[0];
        for (k, part) in p.parts.iter().enumerate() {
            bad = part;
            match self.scopes[sc].names.get(&part.name) {
                // An instance that failed to lower has its own diagnostic; names
                // through it would only repeat that error.
                Some((Entry::Instance(usize::MAX), _)) => return,
                Some((Entry::Instance(c), _)) if k + 1 < p.parts.len() => sc = *c,
                _ => break,
            }
        }
        let cands: Vec<&str> = self.scopes[sc]
            .order
            .iter()
            .map(String::as_str)
            .chain(["pi"])
            .filter(|c| *c != bad.name)
            .collect();
        let mut d = Diagnostic::error(
            Code::UnknownName,
            bad.span,
            format!("unknown name `{}`", bad.name),
        )
        .label("not declared here");
        let no_members = self.scopes[sc]
            .names
            .contains_key(&bad.name)
            .then(|| format!("`{}` is not an instance, so it has no members", bad.name));
        // Suggestions cost a pass over every name: only for the
        // diagnostics that will be shown.
        if self.diags.len() < SUGGESTED_DIAGNOSTICS {
            d = d.suggest(&bad.name, cands.iter().copied(), no_members);
        } else if let Some(h) = no_members {
            d = d.hint(h);
        }
        self.err(d);
    }

    /// Every parameter's value by dotted path, into the model (forcing the
    /// ones no expression used).
    fn record_parameters(&mut self) {
        for i in 0..self.params.len() {
            let (v, d) = self.force_param(i);
            let it = &self.params[i];
            let path = format!("{}{}", self.scopes[it.scope].prefix, it.name);
            self.m.parameters.push((path.clone(), v));
            let (scale, dim) = match (it.unit, d) {
                (Some(u), _) => (u.scale, Some(u.dim)),
                (None, DimInfo::Known(d)) => (1.0, Some(d)),
                _ => (1.0, None),
            };
            self.m.parameter_units.push(crate::model::ParameterUnit {
                name: path,
                scale,
                dim,
                declared: it.unit.is_some(),
            });
        }
    }

    fn force_param(&mut self, i: usize) -> (f64, DimInfo) {
        match self.params[i].state {
            EvalState::Done(v) => return v,
            EvalState::Busy => {
                let it = &self.params[i];
                let d = Diagnostic::error(
                    Code::CyclicParameter,
                    it.span,
                    format!("parameter `{}` depends on itself", it.name),
                )
                .label("cyclic definition")
                .hint("break the cycle by giving one of the parameters a value");
                self.err(d);
                self.params[i].state = EvalState::Done((0.0, DimInfo::Unknown));
                return (0.0, DimInfo::Unknown);
            }
            EvalState::Todo => {}
        }
        if self.depth >= MAX_DEFINITION_DEPTH {
            let sp = self.params[i].span;
            self.err(
                Diagnostic::error(
                    Code::TooDeep,
                    sp,
                    format!("parameters refer to each other more than {MAX_DEFINITION_DEPTH} levels deep"),
                )
                .label("the chain is too deep here")
                .hint("give intermediate parameters numeric values"),
            );
            self.params[i].state = EvalState::Done((0.0, DimInfo::Unknown));
            return (0.0, DimInfo::Unknown);
        }
        self.depth += 1;
        let r = self.force_param_todo(i);
        self.depth -= 1;
        r
    }

    fn force_param_todo(&mut self, i: usize) -> (f64, DimInfo) {
        self.params[i].state = EvalState::Busy;
        let (value, dim, span) = match self.params[i].over {
            Some((v, d, sp)) => (v, d, sp),
            None => {
                let (expr, scope) = (self.params[i].expr, self.params[i].scope);
                let (n, d) = self.expr(scope, expr);
                match self.m.arena.constant(n) {
                    Some(v) if !v.is_finite() => {
                        let name = self.params[i].name.clone();
                        self.err(
                            Diagnostic::error(
                                Code::NonFinite,
                                expr.span,
                                format!("parameter `{name}` is not finite ({v})"),
                            )
                            .label("a division by zero or an overflow")
                            .hint("parameters must have finite values"),
                        );
                        (0.0, DimInfo::Unknown, expr.span)
                    }
                    Some(v) => (v, d, expr.span),
                    None => {
                        let name = self.params[i].name.clone();
                        self.err(
                            Diagnostic::error(Code::NonConstantParameter, expr.span, format!("parameter `{name}` depends on a signal"))
                                .label("not a constant")
                                .hint("parameters may use numbers and other parameters; use `let` for expressions of signals"),
                        );
                        (0.0, DimInfo::Unknown, expr.span)
                    }
                }
            }
        };
        if matches!(self.params[i].state, EvalState::Done(_)) {
            // A cycle was reported while evaluating; keep that result.
            return (0.0, DimInfo::Unknown);
        }
        let result = match (self.params[i].unit, dim) {
            (Some(u), DimInfo::Known(d)) => {
                if u.dim != d {
                    let name = self.params[i].name.clone();
                    self.err(
                        Diagnostic::error(
                            Code::UnitMismatch,
                            span,
                            format!(
                                "parameter `{name}` is declared [{}] but its value is [{d}]",
                                u.dim
                            ),
                        )
                        .label(format!("this is [{d}]"))
                        .hint("convert the value, or fix the declared unit"),
                    );
                }
                (value, DimInfo::Known(u.dim))
            }
            (Some(u), _) => (value * u.scale, DimInfo::Known(u.dim)),
            // A bare number without a declared unit is dimensionless, and
            // checked as such (not a wildcard that switches checks off).
            (None, DimInfo::Free) => (value, DimInfo::Known(crate::units::Dim::NONE)),
            (None, d) => (value, d),
        };
        // A value set from outside is in SI; the dimension stays the
        // declaration's.
        let result = match self.params[i].set {
            Some(v) => (v, result.1),
            None => result,
        };
        if !result.0.is_finite() {
            let name = self.params[i].name.clone();
            self.err(
                Diagnostic::error(
                    Code::NonFinite,
                    span,
                    format!("parameter `{name}` is not finite ({})", result.0),
                )
                .label("division by zero or overflow here"),
            );
        }
        self.params[i].state = EvalState::Done(result);
        result
    }

    fn force_lazy(&mut self, i: usize) -> (NodeId, DimInfo) {
        match self.lazies[i].state {
            EvalState::Done(v) => return v,
            EvalState::Busy => {
                let it = &self.lazies[i];
                let what = if it.output.is_none() {
                    "let definition"
                } else {
                    "output"
                };
                let d = Diagnostic::error(Code::CyclicLet, it.span, format!("{what} `{}` depends on itself", it.name))
                    .label("cyclic definition")
                    .hint("a `let` cannot refer to itself, directly or through other lets; use a `var` and an equation for an algebraic loop");
                self.err(d);
                let z = self.m.arena.zero();
                self.lazies[i].state = EvalState::Done((z, DimInfo::Unknown));
                return (z, DimInfo::Unknown);
            }
            EvalState::Todo => {}
        }
        if self.depth >= MAX_DEFINITION_DEPTH {
            let sp = self.lazies[i].span;
            self.err(
                Diagnostic::error(
                    Code::TooDeep,
                    sp,
                    format!("definitions refer to each other more than {MAX_DEFINITION_DEPTH} levels deep"),
                )
                .label("the chain is too deep here")
                .hint("a chain of `let`s this long is better a `var` with an equation"),
            );
            let z = self.m.arena.zero();
            self.lazies[i].state = EvalState::Done((z, DimInfo::Unknown));
            return (z, DimInfo::Unknown);
        }
        self.depth += 1;
        let r = self.force_lazy_todo(i);
        self.depth -= 1;
        r
    }

    fn force_lazy_todo(&mut self, i: usize) -> (NodeId, DimInfo) {
        self.lazies[i].state = EvalState::Busy;
        let (mut n, mut d) = match self.lazies[i].expr {
            Some(e) => {
                let scope = self.lazies[i].scope;
                self.expr(scope, e)
            }
            None => (self.m.arena.zero(), DimInfo::Unknown),
        };
        if let EvalState::Done(v) = self.lazies[i].state {
            return v;
        }
        if let Some((f, fd)) = self.lazies[i].extra {
            n = self.m.arena.add(n, f);
            d = self.add_dims(d, fd, self.lazies[i].span, "output and its sensor fault");
        }
        let declared = self.lazies[i].output.as_ref().and_then(|s| s.dim);
        if let (Some(u), DimInfo::Unknown | DimInfo::Free) = (declared, d) {
            d = DimInfo::Known(u);
        }
        self.lazies[i].state = EvalState::Done((n, d));
        (n, d)
    }

    fn value(&mut self, scope: usize, p: &Path) -> (NodeId, DimInfo) {
        let zero = self.m.arena.zero();
        if p.parts.len() == 1 && p.parts[0].name == "pi" && self.lookup(scope, p).is_none() {
            return (self.m.arena.num(std::f64::consts::PI), DimInfo::Free);
        }
        let Some((e, _)) = self.lookup(scope, p) else {
            self.unknown_name(scope, p);
            return (zero, DimInfo::Unknown);
        };
        let sdim = |s: &Signal| s.dim.map_or(DimInfo::Unknown, DimInfo::Known);
        match e {
            Entry::Param(i) => {
                let (v, d) = self.force_param(i);
                if self.params[i].unit.is_none() && d == DimInfo::Known(crate::units::Dim::NONE) {
                    self.bare_uses.push((self.params[i].name.clone(), p.span));
                }
                (self.m.arena.num(v), d)
            }
            Entry::State(i) => {
                let d = sdim(&self.m.states[i]);
                (self.m.arena.var(self.m.state_var[i]), d)
            }
            Entry::Alg(i) => {
                let d = sdim(&self.m.algebraics[i]);
                (self.m.arena.var(self.m.alg_var[i]), d)
            }
            Entry::Input(i) => {
                self.inputs[i].used = true;
                if self.inputs[i].role.is_none() && !self.inputs[i].reported {
                    self.inputs[i].reported = true;
                    let name = self.m.inputs[i].signal.name.clone();
                    let decl = self.m.inputs[i].signal.span;
                    self.err(
                        Diagnostic::error(Code::InputWithoutRole, p.span, format!("input `{name}` is used but has no role"))
                            .label("used here")
                            .related(decl, "declared here without a role")
                            .hint(format!("give it a role: `input {name} : control;` (or disturbance, fault, noise, aux)")),
                    );
                }
                (self.inputs[i].node, self.inputs[i].dim)
            }
            Entry::Lazy(i) => self.force_lazy(i),
            Entry::Instance(_) => {
                self.err(
                    Diagnostic::error(
                        Code::UnknownName,
                        p.span,
                        format!("`{}` is an instance, not a value", p.dotted()),
                    )
                    .label("an instance")
                    .hint(format!(
                        "refer to one of its signals, e.g. `{}.<name>`",
                        p.dotted()
                    )),
                );
                (zero, DimInfo::Unknown)
            }
            Entry::Table(_) => {
                self.err(
                    Diagnostic::error(
                        Code::Arity,
                        p.span,
                        format!("table `{}` is used without an argument", p.dotted()),
                    )
                    .label("a table is a function")
                    .hint(format!("write `{}(x)`", p.dotted())),
                );
                (zero, DimInfo::Unknown)
            }
        }
    }

    // ----------------------------------------------------------- dimensions

    /// Whether `a` and `b` agree; a mismatch is reported (naming any
    /// parameter without a unit used inside `span`: it is dimensionless).
    fn check_same(&mut self, a: DimInfo, b: DimInfo, span: Span, what: &str) -> bool {
        if let (DimInfo::Known(x), DimInfo::Known(y)) = (a, b) {
            if x != y {
                let mut bare: Vec<String> = self
                    .bare_uses
                    .iter()
                    .filter(|(_, s)| s.start >= span.start && s.end <= span.end)
                    .map(|(n, _)| n.clone())
                    .collect();
                bare.dedup();
                let hint = match bare.first() {
                    Some(n) => format!(
                        "`{n}` is declared without a unit, so it is dimensionless: declare its unit (`parameter {n} [unit] = …;`, the unit that makes the terms agree)"
                    ),
                    None => "check the units of the parameters and signals involved".into(),
                };
                self.err(
                    Diagnostic::error(
                        Code::UnitMismatch,
                        span,
                        format!("unit mismatch between {what}: [{x}] and [{y}]"),
                    )
                    .label(format!("[{x}] versus [{y}]"))
                    .hint(hint),
                );
                return false;
            }
        }
        true
    }

    fn add_dims(&mut self, a: DimInfo, b: DimInfo, span: Span, what: &str) -> DimInfo {
        if !self.check_same(a, b, span, what) {
            // Reported here: not again where the sum is used.
            return DimInfo::Unknown;
        }
        match (a, b) {
            (DimInfo::Known(x), _) | (_, DimInfo::Known(x)) => DimInfo::Known(x),
            (DimInfo::Free, DimInfo::Free) => DimInfo::Free,
            _ => DimInfo::Unknown,
        }
    }

    fn mul_dims(a: DimInfo, b: DimInfo, div: bool) -> DimInfo {
        match (a, b) {
            (DimInfo::Known(x), DimInfo::Known(y)) => {
                DimInfo::Known(if div { x.div(y) } else { x.mul(y) })
            }
            (DimInfo::Known(x), DimInfo::Free) => DimInfo::Known(x),
            (DimInfo::Free, DimInfo::Known(y)) => DimInfo::Known(if div { y.powi(-1) } else { y }),
            (DimInfo::Free, DimInfo::Free) => DimInfo::Free,
            _ => DimInfo::Unknown,
        }
    }

    fn dimensionless_arg(&mut self, d: DimInfo, span: Span, func: &str) {
        if let DimInfo::Known(x) = d {
            if !x.is_none() {
                self.err(
                    Diagnostic::error(
                        Code::DimensionedArgument,
                        span,
                        format!("the argument of `{func}` must be dimensionless, not [{x}]"),
                    )
                    .label(format!("this is [{x}]"))
                    .hint("divide by a reference quantity of the same unit"),
                );
            }
        }
    }

    // ---------------------------------------------------------- expressions

    /// Lower an expression in a scope: its node and what is known of its dimension.
    fn expr(&mut self, scope: usize, e: &'a Expr) -> (NodeId, DimInfo) {
        match &e.kind {
            ExprKind::Number { value, unit } => match unit {
                None => (self.m.arena.num(*value), DimInfo::Free),
                Some(u) => match units::resolve(u) {
                    Ok(u) => (self.m.arena.num(value * u.scale), DimInfo::Known(u.dim)),
                    Err(d) => {
                        self.err(d);
                        (self.m.arena.num(*value), DimInfo::Unknown)
                    }
                },
            },
            ExprKind::Imag(_) => {
                self.err(
                    Diagnostic::error(
                        Code::ImaginaryInRealContext,
                        e.span,
                        "an imaginary number where a real value is expected",
                    )
                    .label("complex")
                    .hint("complex numbers are written in the `poles` of an FDI specification, e.g. `poles -2+3i, -2-3i;`"),
                );
                (self.m.arena.num(0.0), DimInfo::Unknown)
            }
            ExprKind::Name(p) => self.value(scope, p),
            ExprKind::Neg(a) => {
                let (n, d) = self.expr(scope, a);
                (self.m.arena.neg(n), d)
            }
            ExprKind::Binary(op, a, b) => {
                let (x, dx) = self.expr(scope, a);
                let (y, dy) = self.expr(scope, b);
                match op {
                    BinOp::Add => (
                        self.m.arena.add(x, y),
                        self.add_dims(dx, dy, e.span, "the terms of a sum"),
                    ),
                    BinOp::Sub => (
                        self.m.arena.sub(x, y),
                        self.add_dims(dx, dy, e.span, "the terms of a difference"),
                    ),
                    BinOp::Mul => (self.m.arena.mul(x, y), Self::mul_dims(dx, dy, false)),
                    BinOp::Div => (self.m.arena.div(x, y), Self::mul_dims(dx, dy, true)),
                    BinOp::Pow => {
                        let d = self.pow_dim(dx, dy, y, b.span);
                        (self.m.arena.pow(x, y), d)
                    }
                }
            }
            ExprKind::Call { func, args } => self.call(scope, func, args, e.span),
            ExprKind::Matrix(_) => {
                self.err(
                    Diagnostic::error(
                        Code::MatrixInScalarContext,
                        e.span,
                        "matrix literal where a scalar is expected",
                    )
                    .label("a matrix")
                    .hint("matrices belong in `linear` and `transfer` blocks"),
                );
                (self.m.arena.zero(), DimInfo::Unknown)
            }
        }
    }

    fn pow_dim(&mut self, base: DimInfo, exp: DimInfo, exp_node: NodeId, span: Span) -> DimInfo {
        self.dimensionless_arg(exp, span, "^ (the exponent)");
        match base {
            DimInfo::Known(d) if !d.is_none() => {
                match self.m.arena.constant(exp_node).and_then(|e| d.powf(e)) {
                    Some(r) => DimInfo::Known(r),
                    None => {
                        self.err(
                        Diagnostic::error(Code::BadExponent, span, format!("a quantity of unit [{d}] can only be raised to a constant exponent"))
                            .label("not a constant (or gives a fractional unit)")
                            .hint("make the base dimensionless first, e.g. (x/x_ref)^p"),
                    );
                        DimInfo::Unknown
                    }
                }
            }
            other => other,
        }
    }

    /// A call of a built-in function (or a table): its arguments lowered
    /// and checked, its node built. (Long, about 175 lines: one arm per
    /// function.)
    fn call(
        &mut self,
        scope: usize,
        func: &Ident,
        args: &'a [Expr],
        span: Span,
    ) -> (NodeId, DimInfo) {
        let zero = self.m.arena.zero();
        // Tables first: a table name shadows nothing in the library (names are distinct).
        if let Some((Entry::Table(t), _)) = self.lookup(
            scope,
            &Path {
                parts: vec![func.clone()],
                span: func.span,
            },
        ) {
            if args.len() != 1 {
                self.arity_error(func, args.len(), 1, 1, span);
                return (zero, DimInfo::Unknown);
            }
            let (x, dx) = self.expr(scope, &args[0]);
            let (id, xdim, ydim) = (self.tables[t].id, self.tables[t].xdim, self.tables[t].ydim);
            self.check_same(
                dx,
                xdim,
                args[0].span,
                "the table argument and the table's x values",
            );
            return (self.m.arena.table(id, x), ydim);
        }
        let Some(&(_, lo, hi)) = FUNCTIONS.iter().find(|(n, _, _)| *n == func.name) else {
            let mut d = Diagnostic::error(
                Code::UnknownFunction,
                func.span,
                format!("unknown function `{}`", func.name),
            )
            .label("not in the function library");
            let tables: Vec<String> = self.scopes[scope]
                .order
                .iter()
                .filter(|n| matches!(self.scopes[scope].names.get(*n), Some((Entry::Table(_), _))))
                .cloned()
                .collect();
            let cands: Vec<&str> = FUNCTIONS
                .iter()
                .map(|f| f.0)
                .chain(tables.iter().map(String::as_str))
                .collect();
            let all = FUNCTIONS.iter().map(|f| f.0).collect::<Vec<_>>().join(", ");
            d = d.suggest(
                &func.name,
                cands.iter().copied(),
                Some(format!("functions: {all}")),
            );
            self.err(d);
            return (zero, DimInfo::Unknown);
        };
        if args.len() < lo || args.len() > hi {
            self.arity_error(func, args.len(), lo, hi, span);
            return (zero, DimInfo::Unknown);
        }
        if func.name == "der" {
            return self.der(scope, &args[0]);
        }
        let lowered: Vec<(NodeId, DimInfo)> = args.iter().map(|a| self.expr(scope, a)).collect();
        let (x, dx) = lowered[0];
        let ar = &mut self.m.arena;
        match func.name.as_str() {
            "sin" | "cos" | "tan" | "tanh" | "exp" | "log" => {
                let f = match func.name.as_str() {
                    "sin" => F1::Sin,
                    "cos" => F1::Cos,
                    "tan" => F1::Tan,
                    "tanh" => F1::Tanh,
                    "exp" => F1::Exp,
                    _ => F1::Log,
                };
                let n = ar.f1(f, x);
                self.dimensionless_arg(dx, args[0].span, &func.name);
                (n, DimInfo::Known(Dim::NONE))
            }
            "sqrt" => {
                let n = ar.f1(F1::Sqrt, x);
                let d = match dx {
                    DimInfo::Known(d) => match d.sqrt() {
                        Some(r) => DimInfo::Known(r),
                        None => {
                            self.err(
                                Diagnostic::error(
                                    Code::BadExponent,
                                    args[0].span,
                                    format!("sqrt of [{d}] has no representable unit"),
                                )
                                .label("odd powers"),
                            );
                            DimInfo::Unknown
                        }
                    },
                    o => o,
                };
                (n, d)
            }
            "abs" => (ar.f1(F1::Abs, x), dx),
            "sign" => (ar.f1(F1::Sign, x), DimInfo::Known(Dim::NONE)),
            "atan2" | "min" | "max" | "deadzone" => {
                let (y, dy) = lowered[1];
                let f = match func.name.as_str() {
                    "atan2" => F2::Atan2,
                    "min" => F2::Min,
                    "max" => F2::Max,
                    _ => F2::Deadzone,
                };
                if f == F2::Deadzone && ar.constant(y).is_some_and(|w| w < 0.0) {
                    self.err(
                        Diagnostic::error(Code::BadArgument, span, "`deadzone` with a negative width")
                            .label("the width is negative")
                            .hint("deadzone(x, width) needs width >= 0 (the total width of the dead band)"),
                    );
                }
                let ar = &mut self.m.arena;
                let n = ar.f2(f, x, y);
                let d = self.add_dims(dx, dy, span, &format!("the arguments of `{}`", func.name));
                (
                    n,
                    if f == F2::Atan2 {
                        DimInfo::Known(Dim::NONE)
                    } else {
                        d
                    },
                )
            }
            "pow" => {
                let (y, dy) = lowered[1];
                let n = ar.pow(x, y);
                let d = self.pow_dim(dx, dy, y, args[1].span);
                (n, d)
            }
            "sat" => {
                let (lo, hi, dl, dh) = if lowered.len() == 2 {
                    let (l, dl) = lowered[1];
                    (ar.neg(l), l, dl, dl)
                } else {
                    (lowered[1].0, lowered[2].0, lowered[1].1, lowered[2].1)
                };
                if let (Some(l), Some(h)) = (self.m.arena.constant(lo), self.m.arena.constant(hi)) {
                    if l > h {
                        self.err(
                            Diagnostic::error(
                                Code::BadArgument,
                                span,
                                format!("`sat` with its lower limit {l} above its upper limit {h}"),
                            )
                            .label("empty range")
                            .hint("sat(x, lo, hi) needs lo <= hi; sat(x, limit) needs limit >= 0"),
                        );
                    }
                }
                let n = self.m.arena.sat(x, lo, hi);
                let d = self.add_dims(dx, dl, span, "the arguments of `sat`");
                let d = self.add_dims(d, dh, span, "the arguments of `sat`");
                (n, d)
            }
            "unmodeled" => (ar.unmodeled(x), dx),
            "linear_as" => {
                let (l, dl) = lowered[1];
                let n = ar.linear_as(x, l);
                (
                    n,
                    self.add_dims(dx, dl, span, "an expression and its linear replacement"),
                )
            }
            other => unreachable!("function table and match out of sync: {other}"),
        }
    }

    fn arity_error(&mut self, func: &Ident, got: usize, lo: usize, hi: usize, span: Span) {
        let want = if lo == hi {
            format!("{lo}")
        } else {
            format!("{lo} or {hi}")
        };
        let s = if want == "1" { "" } else { "s" };
        self.err(
            Diagnostic::error(
                Code::Arity,
                span,
                format!(
                    "`{}` takes {want} argument{s}, but {got} were given",
                    func.name
                ),
            )
            .label(format!("{got} argument(s)"))
            .hint(match func.name.as_str() {
                "sat" => "sat(x, limit) or sat(x, lo, hi)".to_string(),
                "deadzone" => "deadzone(x, width)".to_string(),
                "linear_as" => "linear_as(nonlinear, linear_replacement)".to_string(),
                n => format!("call it as {n}({})", vec!["x"; lo].join(", ")),
            }),
        );
    }

    fn der(&mut self, scope: usize, arg: &'a Expr) -> (NodeId, DimInfo) {
        let zero = self.m.arena.zero();
        if let ExprKind::Name(p) = &arg.kind {
            if let Some((Entry::State(i), _)) = self.lookup(scope, p) {
                let d = self.m.states[i].dim;
                let dim = match (d, self.m.sample_time) {
                    (Some(d), None) => DimInfo::Known(d.div(Dim::base(2))),
                    (Some(d), Some(_)) => DimInfo::Known(d),
                    (None, _) => DimInfo::Unknown,
                };
                return (self.m.arena.var(self.m.der_var[i]), dim);
            }
            if self.lookup(scope, p).is_none() {
                self.unknown_name(scope, p);
                return (zero, DimInfo::Unknown);
            }
        }
        let what = match &arg.kind {
            ExprKind::Name(p) => match self.lookup(scope, p) {
                Some((Entry::Param(_), _)) => "a parameter",
                Some((Entry::Alg(_), _)) => "an algebraic variable (or a component input)",
                Some((Entry::Input(_), _)) => "an input",
                Some((Entry::Lazy(_), _)) => "a `let` or an output",
                _ => "not a state",
            },
            _ => "an expression",
        };
        self.err(
            Diagnostic::error(Code::DerOfNonState, arg.span, format!("`der()` of {what}"))
                .label("not a state")
                .hint("`der()` applies to a declared `state`; declare it with `state`, or differentiate the states it is built from"),
        );
        (zero, DimInfo::Unknown)
    }

    // ------------------------------------------------------ operating points

    /// An `operating_point` or `trim` statement: its values and free
    /// variables checked against the model. (Long, about 170 lines: one
    /// loop over the point's entries, each checked against what it names
    /// and its unit, then what a trim fixes and frees.)
    fn point(&mut self, scope: usize, s: &'a Stmt) {
        let (name, entries, is_trim) = match &s.kind {
            StmtKind::OperatingPoint { name, entries, .. } => (name, entries, false),
            StmtKind::Trim { name, entries, .. } => (name, entries, true),
            _ => return,
        };
        if self.m.operating_points.iter().any(|o| o.name == name.name)
            || self.m.trims.iter().any(|o| o.name == name.name)
        {
            self.err(
                Diagnostic::error(
                    Code::Duplicate,
                    name.span,
                    format!("operating point `{}` is declared twice", name.name),
                )
                .label("second declaration"),
            );
            return;
        }
        let mut values = Vec::new();
        let mut fixed = Vec::new();
        let mut free = Vec::new();
        let mut seen: HashMap<String, Span> = HashMap::new();
        for en in entries {
            let (path, value, kind) = match en {
                TrimEntry::Set(p, v) => (p, Some(v), Slot::Set),
                TrimEntry::Fix(p, v) => (p, Some(v), Slot::Fix),
                TrimEntry::Free(p, v) => (p, v.as_ref(), Slot::Free),
                TrimEntry::Unknown(word) => {
                    self.unknown_keyword(word);
                    continue;
                }
            };
            let key = path.dotted();
            if let Some(first) = seen.insert(key.clone(), path.span) {
                self.err(
                    Diagnostic::error(
                        Code::DuplicateAssignment,
                        path.span,
                        format!("`{key}` is set twice in `{}`", name.name),
                    )
                    .label("second assignment")
                    .related(first, "first set here"),
                );
                continue;
            }
            let Some((entry, _)) = self.lookup(scope, path) else {
                self.unknown_name(scope, path);
                continue;
            };
            let (var, sig) = match entry {
                Entry::State(i) => (VarKind::State(i), self.m.states[i].clone()),
                Entry::Alg(i) => (VarKind::Algebraic(i), self.m.algebraics[i].clone()),
                Entry::Input(i) => (VarKind::Input(i), self.m.inputs[i].signal.clone()),
                _ => {
                    self.err(
                        Diagnostic::error(Code::BadOperatingPointEntry, path.span, format!("`{key}` cannot be set in an operating point"))
                            .label("not a state, algebraic variable or input")
                            .hint("operating points give values of states and inputs (and guesses for algebraic variables)"),
                    );
                    continue;
                }
            };
            let ok = match (kind, var) {
                (Slot::Fix, VarKind::State(_))
                | (Slot::Free, VarKind::Input(_))
                | (Slot::Set, _) => true,
                (Slot::Fix, _) => {
                    self.err(
                        Diagnostic::error(
                            Code::BadOperatingPointEntry,
                            path.span,
                            format!("`fix` applies to states; `{key}` is not one"),
                        )
                        .label("not a state"),
                    );
                    false
                }
                _ => {
                    self.err(
                        Diagnostic::error(
                            Code::BadOperatingPointEntry,
                            path.span,
                            format!("`free` applies to inputs; `{key}` is not one"),
                        )
                        .label("not an input"),
                    );
                    false
                }
            };
            if !ok {
                continue;
            }
            if kind != Slot::Set && !is_trim {
                self.err(
                    Diagnostic::error(
                        Code::BadOperatingPointEntry,
                        path.span,
                        "`fix` and `free` belong in a `trim`",
                    )
                    .label("in an operating_point")
                    .hint("write `trim NAME { ... }`"),
                );
                continue;
            }
            let v = match value {
                Some(v) => {
                    let (n, d) = self.expr(scope, v);
                    let Some(x) = self.m.arena.constant(n) else {
                        self.err(
                            Diagnostic::error(
                                Code::NonConstantParameter,
                                v.span,
                                "operating-point values must be constants",
                            )
                            .label("depends on signals"),
                        );
                        continue;
                    };
                    match d {
                        DimInfo::Known(dd) => {
                            if let Some(sd) = sig.dim {
                                if sd != dd {
                                    self.err(
                                        Diagnostic::error(
                                            Code::UnitMismatch,
                                            v.span,
                                            format!("`{key}` is [{sd}] but the value is [{dd}]"),
                                        )
                                        .label("wrong unit"),
                                    );
                                }
                            }
                            x
                        }
                        _ => x * sig.scale,
                    }
                }
                None => 0.0,
            };
            let pe = PointEntry {
                var,
                value: v,
                span: path.span,
            };
            match (kind, var) {
                (Slot::Fix, _) => fixed.push(pe),
                (Slot::Free, VarKind::Input(i)) => {
                    free.push((i, path.span));
                    values.push(pe);
                }
                _ => values.push(pe),
            }
        }
        if is_trim {
            self.m.trims.push(TrimDecl {
                name: name.name.clone(),
                span: name.span,
                values,
                fixed,
                free,
            });
        } else {
            self.m.operating_points.push(OperatingPointDecl {
                name: name.name.clone(),
                span: name.span,
                values,
            });
        }
    }

    fn finish_inputs(&mut self) {
        for (i, info) in self.inputs.iter().enumerate() {
            if info.role.is_none() && !info.used {
                let s = &self.m.inputs[i].signal;
                self.diags.push(
                    Diagnostic::warning(
                        Code::InputWithoutRole,
                        s.span,
                        format!("input `{}` has no role and is not used", s.name),
                    )
                    .label("unused")
                    .hint("give it a role, or remove it"),
                );
            }
        }
    }
}
