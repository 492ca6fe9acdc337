//! Decoupled parts of a descriptor system, found from its sparsity: the
//! connected components of the bipartite graph whose nodes are the
//! equations, variables, inputs and outputs, with an edge for every nonzero
//! of `E`, `A` (equation–variable), `B` (equation–input), `C`
//! (output–variable) and `D` (output–input). After permuting its rows and
//! columns part by part the system is block diagonal, so its transfer matrix
//! is `diag(G_1, …, G_K)` up to the same permutations, and every question
//! that splits over a direct sum (left nullspaces, minimal bases, zeros,
//! poles) can be answered part by part.
//!
//! The decision is exact (structural zeros are exact zeros); nothing is
//! dropped by a tolerance. A regular pencil splits into square parts only;
//! when some part is not square (a structurally singular pencil) the
//! system is reported as one part.

use super::DescriptorSystem;
use faer::Mat;

/// One decoupled part: the equations (rows of `E`, `A`, `B`), the variables
/// (columns of `E`, `A`, `C`), the inputs and the outputs it owns, each in
/// increasing order.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Part {
    pub equations: Vec<usize>,
    pub variables: Vec<usize>,
    pub inputs: Vec<usize>,
    pub outputs: Vec<usize>,
}

struct UnionFind(Vec<usize>);

impl UnionFind {
    fn find(&mut self, mut i: usize) -> usize {
        while self.0[i] != i {
            self.0[i] = self.0[self.0[i]];
            i = self.0[i];
        }
        i
    }
    fn union(&mut self, a: usize, b: usize) {
        let (ra, rb) = (self.find(a), self.find(b));
        if ra != rb {
            // The smaller root stays: the numbering of parts is deterministic.
            let (lo, hi) = if ra < rb { (ra, rb) } else { (rb, ra) };
            self.0[hi] = lo;
        }
    }
}

/// The decoupled parts of `sys`, ordered by their first node (equations,
/// then variables, inputs, outputs). Inputs that reach nothing and outputs
/// that read nothing form parts of their own.
pub fn decoupled_parts(sys: &DescriptorSystem) -> Vec<Part> {
    let (n, m, p) = (sys.order(), sys.ninputs(), sys.noutputs());
    // Node numbering: equations 0..n, variables n..2n, inputs, outputs.
    let (var, inp, out) = (n, 2 * n, 2 * n + m);
    let mut uf = UnionFind((0..2 * n + m + p).collect());
    fn link(uf: &mut UnionFind, mat: &Mat<f64>, r0: usize, c0: usize) {
        for j in 0..mat.ncols() {
            for i in 0..mat.nrows() {
                if mat[(i, j)] != 0.0 {
                    uf.union(r0 + i, c0 + j);
                }
            }
        }
    }
    match &sys.e {
        Some(e) => link(&mut uf, e, 0, var),
        None => (0..n).for_each(|i| uf.union(i, var + i)),
    }
    link(&mut uf, &sys.a, 0, var);
    link(&mut uf, &sys.b, 0, inp);
    link(&mut uf, &sys.c, out, var);
    link(&mut uf, &sys.d, out, inp);
    let mut roots: Vec<usize> = Vec::new();
    let mut parts: Vec<Part> = Vec::new();
    let mut index_of = |uf: &mut UnionFind, node: usize, parts: &mut Vec<Part>| -> usize {
        let r = uf.find(node);
        match roots.iter().position(|&x| x == r) {
            Some(k) => k,
            None => {
                roots.push(r);
                parts.push(Part {
                    equations: Vec::new(),
                    variables: Vec::new(),
                    inputs: Vec::new(),
                    outputs: Vec::new(),
                });
                parts.len() - 1
            }
        }
    };
    for i in 0..n {
        let k = index_of(&mut uf, i, &mut parts);
        parts[k].equations.push(i);
    }
    for j in 0..n {
        let k = index_of(&mut uf, var + j, &mut parts);
        parts[k].variables.push(j);
    }
    for j in 0..m {
        let k = index_of(&mut uf, inp + j, &mut parts);
        parts[k].inputs.push(j);
    }
    for i in 0..p {
        let k = index_of(&mut uf, out + i, &mut parts);
        parts[k].outputs.push(i);
    }
    if parts.iter().any(|q| q.equations.len() != q.variables.len()) {
        return vec![Part {
            equations: (0..n).collect(),
            variables: (0..n).collect(),
            inputs: (0..m).collect(),
            outputs: (0..p).collect(),
        }];
    }
    parts
}

/// The subsystem of `sys` on `part` (rows and columns picked, names kept;
/// input groups recounted, so contiguous groups stay contiguous).
pub fn subsystem(sys: &DescriptorSystem, part: &Part) -> DescriptorSystem {
    let (eq, var, inp, out) = (
        &part.equations,
        &part.variables,
        &part.inputs,
        &part.outputs,
    );
    let pick = |m: &Mat<f64>, r: &[usize], c: &[usize]| {
        Mat::from_fn(r.len(), c.len(), |i, j| m[(r[i], c[j])])
    };
    let ranges = sys.groups.ranges();
    let count = |g: usize| inp.iter().filter(|j| ranges[g].1.contains(j)).count();
    DescriptorSystem {
        e: sys.e.as_ref().map(|e| pick(e, eq, var)),
        a: pick(&sys.a, eq, var),
        b: pick(&sys.b, eq, inp),
        c: pick(&sys.c, out, var),
        d: pick(&sys.d, out, inp),
        ts: sys.ts,
        state_names: var.iter().map(|&j| sys.state_names[j].clone()).collect(),
        input_names: inp.iter().map(|&j| sys.input_names[j].clone()).collect(),
        output_names: out.iter().map(|&i| sys.output_names[i].clone()).collect(),
        groups: super::InputGroups {
            controls: count(0),
            disturbances: count(1),
            faults: count(2),
            noise: count(3),
            aux: count(4),
        },
    }
}

/// The sparsity graph of a descriptor system with inputs as sources and
/// outputs as sinks: which equations each variable appears in, and back.
pub struct Sparsity {
    n: usize,
    /// Variables of each equation (nonzeros of `A` or `E` in its row).
    eq_vars: Vec<Vec<usize>>,
    /// Equations of each variable.
    var_eqs: Vec<Vec<usize>>,
    /// Outputs reading each variable (nonzeros of `C`).
    var_outs: Vec<Vec<usize>>,
    /// Variables each output reads.
    out_vars: Vec<Vec<usize>>,
    /// Equations each input enters (nonzeros of `B`), outputs it feeds (`D`).
    in_eqs: Vec<Vec<usize>>,
    in_outs: Vec<Vec<usize>>,
}

impl Sparsity {
    pub fn of(sys: &DescriptorSystem) -> Sparsity {
        let (n, m, p) = (sys.order(), sys.ninputs(), sys.noutputs());
        let mut eq_vars = vec![Vec::new(); n];
        let mut var_eqs = vec![Vec::new(); n];
        for i in 0..n {
            for j in 0..n {
                let e = match &sys.e {
                    Some(e) => e[(i, j)],
                    None => f64::from(u8::from(i == j)),
                };
                if sys.a[(i, j)] != 0.0 || e != 0.0 {
                    eq_vars[i].push(j);
                    var_eqs[j].push(i);
                }
            }
        }
        let mut var_outs = vec![Vec::new(); n];
        let mut out_vars = vec![Vec::new(); p];
        for k in 0..p {
            for j in 0..n {
                if sys.c[(k, j)] != 0.0 {
                    var_outs[j].push(k);
                    out_vars[k].push(j);
                }
            }
        }
        let in_eqs = (0..m)
            .map(|j| (0..n).filter(|&i| sys.b[(i, j)] != 0.0).collect())
            .collect();
        let in_outs = (0..m)
            .map(|j| (0..p).filter(|&k| sys.d[(k, j)] != 0.0).collect())
            .collect();
        Sparsity {
            n,
            eq_vars,
            var_eqs,
            var_outs,
            out_vars,
            in_eqs,
            in_outs,
        }
    }

    /// The variables connected to `vars` through shared equations.
    fn closure(&self, mut stack: Vec<usize>) -> Vec<bool> {
        let mut seen = vec![false; self.n];
        for &v in &stack {
            seen[v] = true;
        }
        while let Some(v) = stack.pop() {
            for &i in &self.var_eqs[v] {
                for &w in &self.eq_vars[i] {
                    if !seen[w] {
                        seen[w] = true;
                        stack.push(w);
                    }
                }
            }
        }
        seen
    }

    /// The outputs input `j` can reach structurally: through `D`, or through
    /// the equations it enters and every variable connected to them.
    pub fn reach(&self, j: usize) -> Vec<usize> {
        let start: Vec<usize> = self.in_eqs[j]
            .iter()
            .flat_map(|&i| self.eq_vars[i].iter().copied())
            .collect();
        let seen = self.closure(start);
        let mut out: Vec<usize> = self.in_outs[j].clone();
        for v in (0..self.n).filter(|&v| seen[v]) {
            out.extend(&self.var_outs[v]);
        }
        out.sort_unstable();
        out.dedup();
        out
    }

    /// The part of the system that the outputs `outputs` depend on: the
    /// variables connected to those they read, the equations of those
    /// variables, and the inputs entering those equations or feeding the
    /// outputs directly. `None` when that part is not square (the equations
    /// and variables do not pair up, a structurally singular block).
    pub fn output_part(&self, outputs: &[usize]) -> Option<Part> {
        let start: Vec<usize> = outputs
            .iter()
            .flat_map(|&k| self.out_vars[k].iter().copied())
            .collect();
        let seen = self.closure(start);
        let variables: Vec<usize> = (0..self.n).filter(|&v| seen[v]).collect();
        let mut equations: Vec<usize> = variables
            .iter()
            .flat_map(|&v| self.var_eqs[v].iter().copied())
            .collect();
        equations.sort_unstable();
        equations.dedup();
        if equations.len() != variables.len() {
            return None;
        }
        let mut is_eq = vec![false; self.n];
        for &i in &equations {
            is_eq[i] = true;
        }
        let mut outs = outputs.to_vec();
        outs.sort_unstable();
        let inputs: Vec<usize> = (0..self.in_eqs.len())
            .filter(|&j| {
                self.in_eqs[j].iter().any(|&i| is_eq[i])
                    || self.in_outs[j].iter().any(|k| outs.contains(k))
            })
            .collect();
        Some(Part {
            equations,
            variables,
            inputs,
            outputs: outs,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Two first-order systems side by side, with the states interleaved and
    /// an input that reaches nothing.
    fn interleaved() -> DescriptorSystem {
        let a = Mat::from_fn(2, 2, |i, j| if i == j { -(i as f64) - 1.0 } else { 0.0 });
        // x0 <- u1, x1 <- u0; u2 unused.
        let b = Mat::from_fn(2, 3, |i, j| {
            if (i, j) == (0, 1) || (i, j) == (1, 0) {
                1.0
            } else {
                0.0
            }
        });
        // y0 <- x1, y1 <- x0 + u1.
        let c = Mat::from_fn(2, 2, |i, j| if i != j { 1.0 } else { 0.0 });
        let d = Mat::from_fn(2, 3, |i, j| if (i, j) == (1, 1) { 2.0 } else { 0.0 });
        DescriptorSystem::standard(a, b, c, d)
    }

    #[test]
    fn finds_interleaved_parts_and_the_idle_input() {
        let parts = decoupled_parts(&interleaved());
        assert_eq!(parts.len(), 3);
        assert_eq!(
            parts[0],
            Part {
                equations: vec![0],
                variables: vec![0],
                inputs: vec![1],
                outputs: vec![1]
            }
        );
        assert_eq!(
            parts[1],
            Part {
                equations: vec![1],
                variables: vec![1],
                inputs: vec![0],
                outputs: vec![0]
            }
        );
        assert_eq!(parts[2].inputs, vec![2]);
        assert!(parts[2].equations.is_empty());
        let s = subsystem(&interleaved(), &parts[0]);
        assert_eq!(
            (s.a[(0, 0)], s.b[(0, 0)], s.c[(0, 0)], s.d[(0, 0)]),
            (-1.0, 1.0, 1.0, 2.0)
        );
    }

    #[test]
    fn reach_and_output_part() {
        let s = interleaved();
        let g = Sparsity::of(&s);
        // u0 -> x1 -> y0; u1 -> x0 -> y1 and directly y1; u2 nowhere.
        assert_eq!(g.reach(0), vec![0]);
        assert_eq!(g.reach(1), vec![1]);
        assert!(g.reach(2).is_empty());
        let p = g.output_part(&[1]).unwrap();
        assert_eq!(
            (p.equations, p.variables, p.inputs),
            (vec![0], vec![0], vec![1])
        );
    }

    #[test]
    fn a_coupling_entry_joins_the_parts() {
        let mut s = interleaved();
        s.a[(0, 1)] = 1e-300;
        let parts = decoupled_parts(&s);
        assert_eq!(parts.len(), 2);
        assert_eq!(parts[0].variables, vec![0, 1]);
    }

    #[test]
    fn a_structurally_singular_pencil_is_one_part() {
        // E = 0, A = [0 1; 0 0] pattern: equation 1 is empty.
        let mut s = interleaved();
        s.e = Some(Mat::zeros(2, 2));
        s.a = Mat::from_fn(2, 2, |i, j| if (i, j) == (0, 1) { 1.0 } else { 0.0 });
        s.b = Mat::zeros(2, 3);
        let parts = decoupled_parts(&s);
        assert_eq!(parts.len(), 1);
        assert_eq!(parts[0].inputs, vec![0, 1, 2]);
    }
}
