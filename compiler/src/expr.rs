//! The symbolic expression DAG: hash-consed nodes in an arena, constant
//! folding on construction, evaluation, and symbolic differentiation.
//!
//! Nodes are created children-first, so the arena order is a topological order
//! and a whole-DAG evaluation is one forward pass. Two wrappers carry the
//! simulation/synthesis split of the language: `Unmodeled(e)` is `e` in the
//! simulation and `0` in the synthesis model; `LinearAs(e, l)` is `e` in the
//! simulation and `l` in the synthesis model. [`Arena::view`] removes them for
//! one mode before differentiation.

use std::collections::HashMap;
use std::hash::{BuildHasherDefault, Hasher};

/// A fast, deterministic hasher for the arena's tables (the keys are small
/// node descriptions; hash-flooding resistance is not needed): the
/// multiply-rotate scheme of rustc's `FxHasher`.
#[derive(Default, Clone, Copy)]
pub struct FastHasher(u64);

impl Hasher for FastHasher {
    fn write(&mut self, bytes: &[u8]) {
        for chunk in bytes.chunks(8) {
            let mut w = [0u8; 8];
            w[..chunk.len()].copy_from_slice(chunk);
            self.write_u64(u64::from_le_bytes(w));
        }
    }
    fn write_u64(&mut self, i: u64) {
        self.0 = (self.0.rotate_left(5) ^ i).wrapping_mul(0x51_7c_c1_b7_27_22_0a_95);
    }
    fn write_u32(&mut self, i: u32) {
        self.write_u64(u64::from(i));
    }
    fn write_usize(&mut self, i: usize) {
        self.write_u64(i as u64);
    }
    fn finish(&self) -> u64 {
        self.0
    }
}

type FastMap<K, V> = HashMap<K, V, BuildHasherDefault<FastHasher>>;

pub type NodeId = u32;
/// Index into the model's variable table (derivatives, states, algebraic variables, inputs).
pub type VarId = u32;

#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum F1 {
    Sin,
    Cos,
    Tan,
    Tanh,
    Exp,
    Log,
    Sqrt,
    Abs,
    Sign,
    /// 1 if x > 0, else 0 (the derivative of max/min/sat selections).
    Step,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum F2 {
    Atan2,
    Min,
    Max,
    /// Dead zone of total width w: 0 for |x| ≤ w/2, else x ∓ w/2.
    Deadzone,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Op {
    /// A constant, stored by its bits so that nodes can be hashed.
    Const(u64),
    Var(VarId),
    Add(NodeId, NodeId),
    Mul(NodeId, NodeId),
    Div(NodeId, NodeId),
    Neg(NodeId),
    Pow(NodeId, NodeId),
    F1(F1, NodeId),
    F2(F2, NodeId, NodeId),
    /// `sat(x, lo, hi)`.
    Sat(NodeId, NodeId, NodeId),
    /// 1 if lo ≤ x ≤ hi, else 0.
    InRange(NodeId, NodeId, NodeId),
    /// Piecewise-linear lookup in table `t`, clamped at the ends.
    Table(u32, NodeId),
    /// The slope of table `t` at x (0 outside its range).
    TableSlope(u32, NodeId),
    Unmodeled(NodeId),
    LinearAs(NodeId, NodeId),
}

/// Which form of the model an evaluation or view is for.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Mode {
    /// The nonlinear simulation model: `unmodeled(e)` and `linear_as(e, l)` are `e`.
    Simulation,
    /// The synthesis model: `unmodeled(e)` is 0, `linear_as(e, l)` is `l`.
    Synthesis,
}

/// A 1-D lookup table, x strictly increasing.
#[derive(Clone, Debug, PartialEq)]
pub struct Table {
    pub name: String,
    pub x: Vec<f64>,
    pub y: Vec<f64>,
}

impl Table {
    fn segment(&self, x: f64) -> Option<usize> {
        let n = self.x.len();
        if n < 2 || x.is_nan() || x < self.x[0] || x > self.x[n - 1] {
            return None;
        }
        Some(self.x.partition_point(|&xi| xi <= x).clamp(1, n - 1) - 1)
    }
    pub fn eval(&self, x: f64) -> f64 {
        let n = self.x.len();
        if n == 1 {
            return self.y[0];
        }
        match self.segment(x) {
            Some(i) => self.y[i] + (x - self.x[i]) * self.slope_of(i),
            None if x < self.x[0] => self.y[0],
            None if x > self.x[n - 1] => self.y[n - 1],
            None => f64::NAN,
        }
    }
    fn slope_of(&self, i: usize) -> f64 {
        (self.y[i + 1] - self.y[i]) / (self.x[i + 1] - self.x[i])
    }
    pub fn slope(&self, x: f64) -> f64 {
        self.segment(x).map_or(0.0, |i| self.slope_of(i))
    }
}

#[derive(Clone, Debug, Default)]
pub struct Arena {
    nodes: Vec<Op>,
    index: FastMap<Op, NodeId>,
    pub tables: Vec<Table>,
    diff_memo: FastMap<(NodeId, VarId), NodeId>,
    view_memo: FastMap<(NodeId, Mode), NodeId>,
}

impl Arena {
    pub fn new() -> Self {
        Self::default()
    }
    pub fn len(&self) -> usize {
        self.nodes.len()
    }
    pub fn is_empty(&self) -> bool {
        self.nodes.is_empty()
    }
    pub fn op(&self, id: NodeId) -> Op {
        self.nodes[id as usize]
    }

    /// Room for `additional` more nodes (one growth instead of many when a
    /// large block is lowered).
    pub fn reserve(&mut self, additional: usize) {
        self.nodes.reserve(additional);
        self.index.reserve(additional);
    }

    fn intern(&mut self, op: Op) -> NodeId {
        if let Some(&id) = self.index.get(&op) {
            return id;
        }
        let id = self.nodes.len() as NodeId;
        self.nodes.push(op);
        self.index.insert(op, id);
        id
    }

    pub fn constant(&self, id: NodeId) -> Option<f64> {
        match self.op(id) {
            Op::Const(b) => Some(f64::from_bits(b)),
            _ => None,
        }
    }

    pub fn num(&mut self, v: f64) -> NodeId {
        // Normalize -0.0 so that hash-consing sees one zero.
        let v = if v == 0.0 { 0.0 } else { v };
        self.intern(Op::Const(v.to_bits()))
    }
    pub fn zero(&mut self) -> NodeId {
        self.num(0.0)
    }
    pub fn one(&mut self) -> NodeId {
        self.num(1.0)
    }
    pub fn var(&mut self, v: VarId) -> NodeId {
        self.intern(Op::Var(v))
    }

    pub fn add(&mut self, a: NodeId, b: NodeId) -> NodeId {
        match (self.constant(a), self.constant(b)) {
            (Some(x), Some(y)) => self.num(x + y),
            (Some(x), _) if x == 0.0 => b,
            (_, Some(y)) if y == 0.0 => a,
            _ => {
                let (a, b) = if a <= b { (a, b) } else { (b, a) };
                self.intern(Op::Add(a, b))
            }
        }
    }
    pub fn sub(&mut self, a: NodeId, b: NodeId) -> NodeId {
        if a == b {
            return self.zero();
        }
        let nb = self.neg(b);
        self.add(a, nb)
    }
    pub fn neg(&mut self, a: NodeId) -> NodeId {
        match self.op(a) {
            Op::Const(b) => self.num(-f64::from_bits(b)),
            Op::Neg(x) => x,
            _ => self.intern(Op::Neg(a)),
        }
    }
    pub fn mul(&mut self, a: NodeId, b: NodeId) -> NodeId {
        match (self.constant(a), self.constant(b)) {
            (Some(x), Some(y)) => self.num(x * y),
            (Some(x), _) | (_, Some(x)) if x == 0.0 => self.zero(),
            (Some(x), _) if x == 1.0 => b,
            (_, Some(y)) if y == 1.0 => a,
            (Some(x), _) if x == -1.0 => self.neg(b),
            (_, Some(y)) if y == -1.0 => self.neg(a),
            _ => {
                let (a, b) = if a <= b { (a, b) } else { (b, a) };
                self.intern(Op::Mul(a, b))
            }
        }
    }
    pub fn div(&mut self, a: NodeId, b: NodeId) -> NodeId {
        match (self.constant(a), self.constant(b)) {
            // Constants fold even when the result is not finite (1/0, 0/0):
            // the value says so, and the users of constants check it.
            (Some(x), Some(y)) => self.num(x / y),
            (Some(x), _) if x == 0.0 => self.zero(),
            (_, Some(y)) if y == 1.0 => a,
            _ => self.intern(Op::Div(a, b)),
        }
    }
    pub fn pow(&mut self, a: NodeId, b: NodeId) -> NodeId {
        match (self.constant(a), self.constant(b)) {
            (Some(x), Some(y)) => self.num(x.powf(y)),
            (_, Some(y)) if y == 0.0 => self.one(),
            (_, Some(y)) if y == 1.0 => a,
            _ => self.intern(Op::Pow(a, b)),
        }
    }
    pub fn f1(&mut self, f: F1, a: NodeId) -> NodeId {
        if let Some(x) = self.constant(a) {
            return self.num(eval_f1(f, x));
        }
        self.intern(Op::F1(f, a))
    }
    pub fn f2(&mut self, f: F2, a: NodeId, b: NodeId) -> NodeId {
        if let (Some(x), Some(y)) = (self.constant(a), self.constant(b)) {
            return self.num(eval_f2(f, x, y));
        }
        self.intern(Op::F2(f, a, b))
    }
    pub fn sat(&mut self, x: NodeId, lo: NodeId, hi: NodeId) -> NodeId {
        if let (Some(a), Some(l), Some(h)) =
            (self.constant(x), self.constant(lo), self.constant(hi))
        {
            return self.num(a.max(l).min(h));
        }
        self.intern(Op::Sat(x, lo, hi))
    }
    fn in_range(&mut self, x: NodeId, lo: NodeId, hi: NodeId) -> NodeId {
        if let (Some(a), Some(l), Some(h)) =
            (self.constant(x), self.constant(lo), self.constant(hi))
        {
            return self.num(f64::from(u8::from(l <= a && a <= h)));
        }
        self.intern(Op::InRange(x, lo, hi))
    }
    pub fn table(&mut self, t: u32, x: NodeId) -> NodeId {
        if let Some(v) = self.constant(x) {
            return self.num(self.tables[t as usize].eval(v));
        }
        self.intern(Op::Table(t, x))
    }
    pub fn unmodeled(&mut self, e: NodeId) -> NodeId {
        self.intern(Op::Unmodeled(e))
    }
    pub fn linear_as(&mut self, e: NodeId, l: NodeId) -> NodeId {
        self.intern(Op::LinearAs(e, l))
    }

    /// The node for `id` in one mode, with `Unmodeled` and `LinearAs` resolved.
    pub fn view(&mut self, id: NodeId, mode: Mode) -> NodeId {
        if let Some(&r) = self.view_memo.get(&(id, mode)) {
            return r;
        }
        let r = match self.op(id) {
            Op::Const(_) | Op::Var(_) => id,
            Op::Add(a, b) => {
                let (a, b) = (self.view(a, mode), self.view(b, mode));
                self.add(a, b)
            }
            Op::Mul(a, b) => {
                let (a, b) = (self.view(a, mode), self.view(b, mode));
                self.mul(a, b)
            }
            Op::Div(a, b) => {
                let (a, b) = (self.view(a, mode), self.view(b, mode));
                self.div(a, b)
            }
            Op::Neg(a) => {
                let a = self.view(a, mode);
                self.neg(a)
            }
            Op::Pow(a, b) => {
                let (a, b) = (self.view(a, mode), self.view(b, mode));
                self.pow(a, b)
            }
            Op::F1(f, a) => {
                let a = self.view(a, mode);
                self.f1(f, a)
            }
            Op::F2(f, a, b) => {
                let (a, b) = (self.view(a, mode), self.view(b, mode));
                self.f2(f, a, b)
            }
            Op::Sat(x, l, h) => {
                let (x, l, h) = (self.view(x, mode), self.view(l, mode), self.view(h, mode));
                self.sat(x, l, h)
            }
            Op::InRange(x, l, h) => {
                let (x, l, h) = (self.view(x, mode), self.view(l, mode), self.view(h, mode));
                self.in_range(x, l, h)
            }
            Op::Table(t, x) => {
                let x = self.view(x, mode);
                self.table(t, x)
            }
            Op::TableSlope(t, x) => {
                let x = self.view(x, mode);
                self.intern(Op::TableSlope(t, x))
            }
            Op::Unmodeled(e) => match mode {
                Mode::Simulation => self.view(e, mode),
                Mode::Synthesis => self.zero(),
            },
            Op::LinearAs(e, l) => match mode {
                Mode::Simulation => self.view(e, mode),
                Mode::Synthesis => self.view(l, mode),
            },
        };
        self.view_memo.insert((id, mode), r);
        r
    }

    /// `root` with variable `v` replaced by the constant `value` (folded
    /// on construction). Iterative over the reachable nodes in id order
    /// (children first), so deep expressions do not recurse.
    pub fn substitute(&mut self, root: NodeId, v: VarId, value: f64) -> NodeId {
        let mut need = vec![false; self.nodes.len()];
        let mut stack = vec![root];
        while let Some(id) = stack.pop() {
            if std::mem::replace(&mut need[id as usize], true) {
                continue;
            }
            children(self.op(id), &mut stack);
        }
        let mut map: FastMap<NodeId, NodeId> = FastMap::default();
        for id in 0..=root {
            if !need[id as usize] {
                continue;
            }
            let m = |n: NodeId| map[&n];
            let new = match self.op(id) {
                Op::Const(_) => id,
                Op::Var(w) if w == v => self.num(value),
                Op::Var(_) => id,
                Op::Add(a, b) => self.add(m(a), m(b)),
                Op::Mul(a, b) => self.mul(m(a), m(b)),
                Op::Div(a, b) => self.div(m(a), m(b)),
                Op::Neg(a) => self.neg(m(a)),
                Op::Pow(a, b) => self.pow(m(a), m(b)),
                Op::F1(f, a) => self.f1(f, m(a)),
                Op::F2(f, a, b) => self.f2(f, m(a), m(b)),
                Op::Sat(x, l, h) => self.sat(m(x), m(l), m(h)),
                Op::InRange(x, l, h) => self.in_range(m(x), m(l), m(h)),
                Op::Table(t, x) => self.table(t, m(x)),
                Op::TableSlope(t, x) => self.intern(Op::TableSlope(t, m(x))),
                Op::Unmodeled(e) => self.unmodeled(m(e)),
                Op::LinearAs(e, l) => self.linear_as(m(e), m(l)),
            };
            map.insert(id, new);
        }
        map[&root]
    }

    /// The variables a node depends on, sorted and deduplicated.
    pub fn vars_of(&self, roots: &[NodeId]) -> Vec<VarId> {
        let mut seen = vec![false; self.nodes.len()];
        let mut stack: Vec<NodeId> = roots.to_vec();
        let mut out = Vec::new();
        while let Some(id) = stack.pop() {
            if std::mem::replace(&mut seen[id as usize], true) {
                continue;
            }
            match self.op(id) {
                Op::Var(v) => out.push(v),
                op => children(op, &mut stack),
            }
        }
        out.sort_unstable();
        out.dedup();
        out
    }

    /// Symbolic derivative of a mode-resolved node (see [`Arena::view`]) with
    /// respect to variable `v`. Piecewise functions differentiate into
    /// selections (`Step`, `InRange`), so the result is exact wherever the
    /// function is differentiable, and one-sided at the switching points.
    /// (Long, about 155 lines: one derivative rule per node kind.)
    pub fn diff(&mut self, id: NodeId, v: VarId) -> NodeId {
        if let Some(&r) = self.diff_memo.get(&(id, v)) {
            return r;
        }
        let r = match self.op(id) {
            Op::Const(_) => self.zero(),
            Op::Var(w) => self.num(f64::from(u8::from(w == v))),
            Op::Add(a, b) => {
                let (da, db) = (self.diff(a, v), self.diff(b, v));
                self.add(da, db)
            }
            Op::Neg(a) => {
                let da = self.diff(a, v);
                self.neg(da)
            }
            Op::Mul(a, b) => {
                let (da, db) = (self.diff(a, v), self.diff(b, v));
                let t1 = self.mul(da, b);
                let t2 = self.mul(a, db);
                self.add(t1, t2)
            }
            Op::Div(a, b) => {
                let (da, db) = (self.diff(a, v), self.diff(b, v));
                let t1 = self.div(da, b);
                let q = self.div(a, b);
                let t2 = self.mul(q, db);
                let t2 = self.div(t2, b);
                self.sub(t1, t2)
            }
            Op::Pow(a, b) => {
                let (da, db) = (self.diff(a, v), self.diff(b, v));
                if let Some(e) = self.constant(b) {
                    let em1 = self.num(e - 1.0);
                    let p = self.pow(a, em1);
                    let c = self.num(e);
                    let t = self.mul(c, p);
                    self.mul(t, da)
                } else {
                    // d(a^b) = a^b (b' ln a + b a'/a)
                    let ln = self.f1(F1::Log, a);
                    let t1 = self.mul(db, ln);
                    let ba = self.mul(b, da);
                    let t2 = self.div(ba, a);
                    let s = self.add(t1, t2);
                    self.mul(id, s)
                }
            }
            Op::F1(f, a) => {
                let da = self.diff(a, v);
                let g = match f {
                    F1::Sin => self.f1(F1::Cos, a),
                    F1::Cos => {
                        let s = self.f1(F1::Sin, a);
                        self.neg(s)
                    }
                    F1::Tan => {
                        let c = self.f1(F1::Cos, a);
                        let c2 = self.mul(c, c);
                        let one = self.one();
                        self.div(one, c2)
                    }
                    F1::Tanh => {
                        let t2 = self.mul(id, id);
                        let one = self.one();
                        self.sub(one, t2)
                    }
                    F1::Exp => id,
                    F1::Log => {
                        let one = self.one();
                        self.div(one, a)
                    }
                    F1::Sqrt => {
                        let two = self.num(2.0);
                        let d = self.mul(two, id);
                        let one = self.one();
                        self.div(one, d)
                    }
                    F1::Abs => self.f1(F1::Sign, a),
                    F1::Sign | F1::Step => self.zero(),
                };
                self.mul(g, da)
            }
            Op::F2(f, a, b) => {
                let (da, db) = (self.diff(a, v), self.diff(b, v));
                match f {
                    F2::Atan2 => {
                        // atan2(y, x)' = (x y' − y x') / (x² + y²)
                        let t1 = self.mul(b, da);
                        let t2 = self.mul(a, db);
                        let n = self.sub(t1, t2);
                        let a2 = self.mul(a, a);
                        let b2 = self.mul(b, b);
                        let d = self.add(a2, b2);
                        self.div(n, d)
                    }
                    F2::Min | F2::Max => {
                        // select a where (b − a > 0) for min, (a − b > 0) for max
                        let diff = if f == F2::Min {
                            self.sub(b, a)
                        } else {
                            self.sub(a, b)
                        };
                        let s = self.f1(F1::Step, diff);
                        let one = self.one();
                        let ns = self.sub(one, s);
                        let t1 = self.mul(s, da);
                        let t2 = self.mul(ns, db);
                        self.add(t1, t2)
                    }
                    F2::Deadzone => {
                        let half = self.num(0.5);
                        let hw = self.mul(half, b);
                        let nhw = self.neg(hw);
                        let inside = self.in_range(a, nhw, hw);
                        let one = self.one();
                        let outside = self.sub(one, inside);
                        let t1 = self.mul(outside, da);
                        // dw: −½ above the zone, +½ below it
                        let above = self.sub(a, hw);
                        let sa = self.f1(F1::Step, above);
                        let below = self.sub(nhw, a);
                        let sb = self.f1(F1::Step, below);
                        let sd = self.sub(sb, sa);
                        let hdb = self.mul(half, db);
                        let t2 = self.mul(sd, hdb);
                        self.add(t1, t2)
                    }
                }
            }
            Op::Sat(x, lo, hi) => {
                let (dx, dl, dh) = (self.diff(x, v), self.diff(lo, v), self.diff(hi, v));
                let inside = self.in_range(x, lo, hi);
                let t = self.mul(inside, dx);
                let below = self.sub(lo, x);
                let sb = self.f1(F1::Step, below);
                let tl = self.mul(sb, dl);
                let above = self.sub(x, hi);
                let sa = self.f1(F1::Step, above);
                let th = self.mul(sa, dh);
                let s = self.add(t, tl);
                self.add(s, th)
            }
            Op::InRange(..) | Op::TableSlope(..) => self.zero(),
            Op::Table(t, x) => {
                let dx = self.diff(x, v);
                let s = self.intern(Op::TableSlope(t, x));
                self.mul(s, dx)
            }
            Op::Unmodeled(_) | Op::LinearAs(..) => {
                unreachable!("diff of a node not resolved by Arena::view")
            }
        };
        self.diff_memo.insert((id, v), r);
        r
    }

    /// A tape for repeated evaluation of the given roots in `mode`.
    pub fn tape(&self, roots: &[NodeId]) -> Tape {
        let mut need = vec![false; self.nodes.len()];
        let mut stack: Vec<NodeId> = roots.to_vec();
        while let Some(id) = stack.pop() {
            if std::mem::replace(&mut need[id as usize], true) {
                continue;
            }
            children(self.op(id), &mut stack);
        }
        let order = (0..self.nodes.len() as NodeId)
            .filter(|&i| need[i as usize])
            .collect();
        Tape {
            order,
            roots: roots.to_vec(),
        }
    }

    /// Evaluate the tape with variable values `vars` (indexed by `VarId`),
    /// writing node values into `scratch` (resized as needed) and the roots' values into `out`.
    pub fn eval_tape(
        &self,
        tape: &Tape,
        mode: Mode,
        vars: &[f64],
        scratch: &mut Vec<f64>,
        out: &mut Vec<f64>,
    ) {
        scratch.resize(self.nodes.len(), 0.0);
        for &id in &tape.order {
            let val = |n: NodeId| scratch[n as usize];
            let x = match self.op(id) {
                Op::Const(b) => f64::from_bits(b),
                Op::Var(v) => vars[v as usize],
                Op::Add(a, b) => val(a) + val(b),
                Op::Mul(a, b) => val(a) * val(b),
                Op::Div(a, b) => val(a) / val(b),
                Op::Neg(a) => -val(a),
                Op::Pow(a, b) => pow(val(a), val(b)),
                Op::F1(f, a) => eval_f1(f, val(a)),
                Op::F2(f, a, b) => eval_f2(f, val(a), val(b)),
                Op::Sat(x, l, h) => val(x).max(val(l)).min(val(h)),
                Op::InRange(x, l, h) => f64::from(u8::from(val(l) <= val(x) && val(x) <= val(h))),
                Op::Table(t, x) => self.tables[t as usize].eval(val(x)),
                Op::TableSlope(t, x) => self.tables[t as usize].slope(val(x)),
                Op::Unmodeled(e) => match mode {
                    Mode::Simulation => val(e),
                    Mode::Synthesis => 0.0,
                },
                Op::LinearAs(e, l) => match mode {
                    Mode::Simulation => val(e),
                    Mode::Synthesis => val(l),
                },
            };
            scratch[id as usize] = x;
        }
        out.clear();
        out.extend(tape.roots.iter().map(|&r| scratch[r as usize]));
    }
}

/// A reachable-node list for repeated evaluation.
#[derive(Clone, Debug)]
pub struct Tape {
    order: Vec<NodeId>,
    roots: Vec<NodeId>,
}

/// The operands of a node, pushed onto `out`.
pub fn children(op: Op, out: &mut Vec<NodeId>) {
    match op {
        Op::Const(_) | Op::Var(_) => {}
        Op::Neg(a) | Op::F1(_, a) | Op::Table(_, a) | Op::TableSlope(_, a) | Op::Unmodeled(a) => {
            out.push(a)
        }
        Op::Add(a, b)
        | Op::Mul(a, b)
        | Op::Div(a, b)
        | Op::Pow(a, b)
        | Op::F2(_, a, b)
        | Op::LinearAs(a, b) => {
            out.push(a);
            out.push(b);
        }
        Op::Sat(a, b, c) | Op::InRange(a, b, c) => out.extend([a, b, c]),
    }
}

fn pow(a: f64, b: f64) -> f64 {
    if b == 2.0 {
        a * a
    } else if b == b.round() && b.abs() < 64.0 {
        a.powi(b as i32)
    } else {
        a.powf(b)
    }
}

pub fn eval_f1(f: F1, x: f64) -> f64 {
    match f {
        F1::Sin => x.sin(),
        F1::Cos => x.cos(),
        F1::Tan => x.tan(),
        F1::Tanh => x.tanh(),
        F1::Exp => x.exp(),
        F1::Log => x.ln(),
        F1::Sqrt => x.sqrt(),
        F1::Abs => x.abs(),
        F1::Sign => {
            if x > 0.0 {
                1.0
            } else if x < 0.0 {
                -1.0
            } else {
                0.0
            }
        }
        F1::Step => f64::from(u8::from(x > 0.0)),
    }
}

pub fn eval_f2(f: F2, a: f64, b: f64) -> f64 {
    match f {
        F2::Atan2 => a.atan2(b),
        F2::Min => a.min(b),
        F2::Max => a.max(b),
        F2::Deadzone => {
            let h = 0.5 * b;
            if a > h {
                a - h
            } else if a < -h {
                a + h
            } else {
                0.0
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn eval(ar: &Arena, id: NodeId, vars: &[f64]) -> f64 {
        let t = ar.tape(&[id]);
        let (mut s, mut o) = (Vec::new(), Vec::new());
        ar.eval_tape(&t, Mode::Simulation, vars, &mut s, &mut o);
        o[0]
    }

    /// Symbolic derivatives agree with central differences for every function.
    #[test]
    fn derivatives_match_finite_differences() {
        let mut ar = Arena::new();
        ar.tables.push(Table {
            name: "t".into(),
            x: vec![-1.0, 0.0, 2.0],
            y: vec![3.0, 1.0, 2.0],
        });
        let x = ar.var(0);
        let y = ar.var(1);
        let mut cases = Vec::new();
        for f in [
            F1::Sin,
            F1::Cos,
            F1::Tan,
            F1::Tanh,
            F1::Exp,
            F1::Log,
            F1::Sqrt,
            F1::Abs,
        ] {
            cases.push(ar.f1(f, x));
        }
        for f in [F2::Atan2, F2::Min, F2::Max, F2::Deadzone] {
            cases.push(ar.f2(f, x, y));
        }
        let xy = ar.mul(x, y);
        let p = ar.pow(x, y);
        cases.push(ar.div(xy, p));
        let lo = ar.num(-0.2);
        cases.push(ar.sat(x, lo, y));
        cases.push(ar.table(0, x));
        let two = ar.num(2.5);
        cases.push(ar.pow(x, two));
        for (k, &c) in cases.iter().enumerate() {
            for v in 0..2u32 {
                let d = ar.diff(c, v);
                let pt = [0.7, 0.3];
                let h = 1e-6;
                let mut p1 = pt;
                p1[v as usize] += h;
                let mut p0 = pt;
                p0[v as usize] -= h;
                let fd = (eval(&ar, c, &p1) - eval(&ar, c, &p0)) / (2.0 * h);
                let sym = eval(&ar, d, &pt);
                assert!(
                    (fd - sym).abs() < 1e-6 * (1.0 + sym.abs()),
                    "case {k} var {v}: fd {fd} sym {sym}"
                );
            }
        }
    }

    #[test]
    fn hash_consing_and_folding() {
        let mut ar = Arena::new();
        let x = ar.var(0);
        let a = ar.mul(x, x);
        let b = ar.mul(x, x);
        assert_eq!(a, b);
        let z = ar.zero();
        assert_eq!(ar.mul(a, z), z);
        let two = ar.num(2.0);
        let three = ar.num(3.0);
        let s = ar.add(two, three);
        assert_eq!(ar.constant(s), Some(5.0));
    }

    #[test]
    fn views_resolve_wrappers() {
        let mut ar = Arena::new();
        let x = ar.var(0);
        let s = ar.f1(F1::Sin, x);
        let u = ar.unmodeled(s);
        let e = ar.add(x, u);
        let syn = ar.view(e, Mode::Synthesis);
        assert_eq!(syn, x);
        let sim = ar.view(e, Mode::Simulation);
        assert!((eval(&ar, sim, &[0.5]) - (0.5 + 0.5f64.sin())).abs() < 1e-15);
    }
}
