//! The robust tuning program: a second-order cone program solved by
//! Clarabel (interior point, pure Rust).
//!
//! Over coordinates `c ∈ Rⁿ` of a linear space of filters,
//!
//! ```text
//!   minimize  t
//!   subject to  ‖L_i c‖₂ ≤ t      for every cone i (a model of the set at a frequency:
//!                                  the real and imaginary parts of the residual's
//!                                  weighted response to what must not reach it, stacked)
//!               g_j · c ≥ 1       for every gain constraint j (a fault's DC gain, or the
//!                                  component of its gain at a band frequency along the
//!                                  untuned filter's phase: a convex restriction of |R_f| ≥ 1)
//! ```
//!
//! In Clarabel's form `min qᵀx` s.t. `A x + s = b`, `s ∈ K` with
//! `x = [c; t]`: the gain rows `−g_j·c + s = −1` in the nonnegative cone,
//! then one second-order cone `(t, L_i c)` per `i`. The solver's status is
//! passed on: only `Solved` counts as a solution.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSettings, DefaultSolver, IPSolver, SolverStatus, SupportedConeT};
use faer::Mat;

/// Programs with more constraints (cones and gains) than this are solved
/// by cutting planes ([`Program::solve`]).
pub const DIRECT_LIMIT: usize = 4000;
/// Constraints added per cutting-plane round (and in the first working set).
const CUT_BATCH: usize = 500;
/// The most cutting-plane rounds.
const CUT_ROUNDS: usize = 100;

/// The program of the module docs.
#[derive(Clone, Debug, Default)]
pub struct Program {
    /// Number of coordinates `n`.
    pub n: usize,
    /// One `rows × n` block per cone.
    pub cones: Vec<Mat<f64>>,
    /// Gain constraints `g · c ≥ 1`.
    pub gains: Vec<Vec<f64>>,
    /// Per cone, an offset `o_i` (empty: none): the cone is `‖L_i c − o_i‖₂ ≤ t`
    /// (model matching: the reference's values).
    pub offsets: Vec<Vec<f64>>,
}

/// What the solver returned.
#[derive(Clone, Debug)]
pub struct Solution {
    pub c: Vec<f64>,
    /// The optimal worst-case cone norm.
    pub t: f64,
    /// Clarabel's status, e.g. `Solved`, `PrimalInfeasible`, `AlmostSolved`.
    pub status: String,
    pub solved: bool,
    pub iterations: u32,
}

impl Program {
    /// `max_i ‖L_i c − o_i‖₂`.
    pub fn worst(&self, c: &[f64]) -> f64 {
        (0..self.cones.len())
            .map(|i| self.cone_norm(i, c))
            .fold(0.0, f64::max)
    }

    /// `min_j g_j · c`.
    pub fn least_gain(&self, c: &[f64]) -> f64 {
        self.gains
            .iter()
            .map(|g| g.iter().zip(c).map(|(a, b)| a * b).sum::<f64>())
            .fold(f64::INFINITY, f64::min)
    }

    /// Solve with Clarabel (deterministic: no randomness, no time limit);
    /// beyond [`DIRECT_LIMIT`] constraints by cutting planes over working
    /// sets of them, to the same optimum.
    pub fn solve(&self) -> Solution {
        self.solve_with(None)
    }

    /// The second stage: among the combinations whose every cone norm is
    /// at most `bound` (the optimum, with a relative allowance), the one of
    /// least `‖c‖₂` — the smallest filter of (near-)optimal leakage, where
    /// the optimum is not unique. `t` is then `‖c‖₂`.
    pub fn solve_least_norm(&self, bound: f64) -> Solution {
        self.solve_with(Some(bound))
    }

    /// The program's columns scaled by powers of two to unit size (over the
    /// cones and the gains): coordinates whose filters differ by decades
    /// in what they do (a basis in canonical coordinates of a plant whose
    /// faults are in units decades apart) make an interior-point method
    /// stop short of `Solved`. The solution is scaled back; the norm of the
    /// least-norm stage is the original coordinates'.
    fn column_scales(&self) -> Vec<f64> {
        (0..self.n)
            .map(|k| {
                let top = self
                    .cones
                    .iter()
                    .flat_map(|l| (0..l.nrows()).map(move |r| l[(r, k)].abs()))
                    .chain(self.gains.iter().map(|g| g[k].abs()))
                    .fold(0.0, f64::max);
                if top > 0.0 && top.is_finite() {
                    2f64.powi(-(top.log2().round() as i32))
                } else {
                    1.0
                }
            })
            .collect()
    }

    fn solve_with(&self, bound: Option<f64>) -> Solution {
        if self.cones.len() + self.gains.len() <= DIRECT_LIMIT {
            self.solve_direct(bound)
        } else {
            self.solve_by_cuts(bound)
        }
    }

    /// `‖L_i c − o_i‖₂`.
    fn cone_norm(&self, i: usize, c: &[f64]) -> f64 {
        let l = &self.cones[i];
        (0..l.nrows())
            .map(|r| {
                let o = self.offsets.get(i).map_or(0.0, |o| o[r]);
                let v: f64 = (0..self.n).map(|k| l[(r, k)] * c[k]).sum::<f64>() - o;
                v * v
            })
            .sum::<f64>()
            .sqrt()
    }

    /// The program over some of the cones and gains.
    fn subset(&self, cones: &[usize], gains: &[usize]) -> Program {
        Program {
            n: self.n,
            cones: cones.iter().map(|&i| self.cones[i].clone()).collect(),
            gains: gains.iter().map(|&j| self.gains[j].clone()).collect(),
            offsets: if self.offsets.is_empty() {
                Vec::new()
            } else {
                cones.iter().map(|&i| self.offsets[i].clone()).collect()
            },
        }
    }

    /// A large program by cutting planes (Kelley's constraint generation):
    /// solved over a working set of its cones and gains, every constraint
    /// evaluated at that solution, the most violated ones added, until
    /// none is violated (beyond a relative 1e-7): the working set's optimum
    /// is then the whole program's (it is feasible for all, and optimal
    /// for a relaxation). The solver's memory grows with the working set,
    /// not with the members × frequencies of a large model set.
    fn solve_by_cuts(&self, bound: Option<f64>) -> Solution {
        let spread = |len: usize| -> Vec<usize> {
            let k = CUT_BATCH.min(len);
            (0..k).map(|i| i * len / k).collect()
        };
        let mut wc = spread(self.cones.len());
        let mut wg = spread(self.gains.len());
        let mut in_c = vec![false; self.cones.len()];
        let mut in_g = vec![false; self.gains.len()];
        wc.iter().for_each(|&i| in_c[i] = true);
        wg.iter().for_each(|&j| in_g[j] = true);
        let mut iterations = 0;
        for round in 1..=CUT_ROUNDS {
            let mut sol = self.subset(&wc, &wg).solve_direct(bound);
            iterations += sol.iterations;
            sol.iterations = iterations;
            if !sol.solved {
                // A relaxation infeasible: the whole program is too.
                return sol;
            }
            let level = bound.unwrap_or(sol.t);
            let mut cones: Vec<(f64, usize)> = (0..self.cones.len())
                .filter(|&i| !in_c[i])
                .map(|i| (self.cone_norm(i, &sol.c), i))
                .filter(|&(v, _)| v > level * (1.0 + 1e-7) + 1e-300)
                .collect();
            let mut gains: Vec<(f64, usize)> = (0..self.gains.len())
                .filter(|&j| !in_g[j])
                .map(|j| {
                    let g: f64 = self.gains[j].iter().zip(&sol.c).map(|(a, b)| a * b).sum();
                    (g, j)
                })
                .filter(|&(g, _)| g < 1.0 - 1e-7)
                .collect();
            if cones.is_empty() && gains.is_empty() {
                sol.status = format!(
                    "{} (cutting planes: {} of {} cones, {} of {} gains, {round} rounds)",
                    sol.status,
                    wc.len(),
                    self.cones.len(),
                    wg.len(),
                    self.gains.len()
                );
                return sol;
            }
            cones.sort_by(|a, b| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1)));
            gains.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
            for &(_, i) in cones.iter().take(CUT_BATCH) {
                in_c[i] = true;
                wc.push(i);
            }
            for &(_, j) in gains.iter().take(CUT_BATCH) {
                in_g[j] = true;
                wg.push(j);
            }
        }
        Solution {
            c: vec![0.0; self.n],
            t: f64::NAN,
            status: format!("cutting planes did not converge in {CUT_ROUNDS} rounds"),
            solved: false,
            iterations,
        }
    }

    fn solve_direct(&self, bound: Option<f64>) -> Solution {
        let d = self.column_scales();
        let scaled = Program {
            n: self.n,
            cones: self
                .cones
                .iter()
                .map(|l| Mat::from_fn(l.nrows(), l.ncols(), |r, k| l[(r, k)] * d[k]))
                .collect(),
            gains: self
                .gains
                .iter()
                .map(|g| g.iter().zip(&d).map(|(a, b)| a * b).collect())
                .collect(),
            offsets: self.offsets.clone(),
        };
        let mut sol = scaled.solve_scaled(bound, &d);
        for (x, s) in sol.c.iter_mut().zip(&d) {
            *x *= s;
        }
        sol
    }

    /// [`Self::solve_with`] on a program whose coordinates are `c = D c'`
    /// (`d` the diagonal): the least-norm stage bounds `‖D c'‖`.
    fn solve_scaled(&self, bound: Option<f64>, d: &[f64]) -> Solution {
        let n = self.n;
        let ng = self.gains.len();
        let norm_rows = if bound.is_some() { n + 1 } else { 0 };
        let rows: usize = ng + norm_rows + self.cones.iter().map(|l| l.nrows() + 1).sum::<usize>();
        // Column-major triplets of A (m × (n+1)), b.
        let mut cols: Vec<Vec<(usize, f64)>> = vec![Vec::new(); n + 1];
        let mut b = vec![0.0; rows];
        for (j, g) in self.gains.iter().enumerate() {
            for (k, &v) in g.iter().enumerate() {
                if v != 0.0 {
                    cols[k].push((j, -v));
                }
            }
            b[j] = -1.0;
        }
        let mut r0 = ng;
        let mut cones: Vec<SupportedConeT<f64>> = Vec::with_capacity(self.cones.len() + 1);
        if ng > 0 {
            cones.push(SupportedConeT::NonnegativeConeT(ng));
        }
        if bound.is_some() {
            // (s, c) in a cone: ‖c‖₂ ≤ s.
            cols[n].push((r0, -1.0));
            for (k, col) in cols.iter_mut().enumerate().take(n) {
                col.push((r0 + 1 + k, -d[k]));
            }
            cones.push(SupportedConeT::SecondOrderConeT(n + 1));
            r0 += n + 1;
        }
        for (ci, l) in self.cones.iter().enumerate() {
            match bound {
                Some(t) => b[r0] = t,
                None => cols[n].push((r0, -1.0)),
            }
            if let Some(o) = self.offsets.get(ci) {
                for (r, &v) in o.iter().enumerate() {
                    b[r0 + 1 + r] = -v;
                }
            }
            for r in 0..l.nrows() {
                for (k, col) in cols.iter_mut().enumerate().take(n) {
                    let v = l[(r, k)];
                    if v != 0.0 {
                        col.push((r0 + 1 + r, -v));
                    }
                }
            }
            cones.push(SupportedConeT::SecondOrderConeT(l.nrows() + 1));
            r0 += l.nrows() + 1;
        }
        let mut colptr = vec![0usize];
        let mut rowval = Vec::new();
        let mut nzval = Vec::new();
        for col in &cols {
            for &(r, v) in col {
                rowval.push(r);
                nzval.push(v);
            }
            colptr.push(rowval.len());
        }
        let a = CscMatrix::new(rows, n + 1, colptr, rowval, nzval);
        let p = CscMatrix::zeros((n + 1, n + 1));
        let mut q = vec![0.0; n + 1];
        q[n] = 1.0;
        let settings = DefaultSettings {
            verbose: false,
            ..DefaultSettings::default()
        };
        let failed = |status: String| Solution {
            c: vec![0.0; n],
            t: f64::NAN,
            status,
            solved: false,
            iterations: 0,
        };
        let mut solver = match DefaultSolver::new(&p, &q, &a, &b, &cones, settings) {
            Ok(s) => s,
            Err(e) => return failed(format!("rejected by the solver: {e}")),
        };
        solver.solve();
        let sol = &solver.solution;
        let solved = sol.status == SolverStatus::Solved;
        Solution {
            c: sol.x[..n].to_vec(),
            t: sol.x[n],
            status: format!("{:?}", sol.status),
            solved,
            iterations: sol.iterations,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// min max(|c₀ − c₁|, |c₀ + c₁ − 2|)… a program whose optimum is known:
    /// minimize ‖(c₀, c₁)‖ subject to c₀ + c₁ ≥ 1 gives c = (½, ½), t = 1/√2.
    #[test]
    fn least_norm_point_of_a_half_plane() {
        let pr = Program {
            n: 2,
            cones: vec![Mat::from_fn(2, 2, |i, j| if i == j { 1.0 } else { 0.0 })],
            gains: vec![vec![1.0, 1.0]],
            offsets: Vec::new(),
        };
        let s = pr.solve();
        assert!(s.solved, "{}", s.status);
        assert!((s.t - 0.5f64.sqrt()).abs() < 1e-7, "{}", s.t);
        assert!((s.c[0] - 0.5).abs() < 1e-6 && (s.c[1] - 0.5).abs() < 1e-6);
        assert!((pr.worst(&s.c) - s.t).abs() < 1e-6);
    }

    /// An offset cone: min ‖c − (3, 4)‖ has the value 0 at c = (3, 4); with
    /// c₀ + c₁ ≥ 10 the optimum is the projection (4.5, 5.5), t = 1.5·√2.
    #[test]
    fn offset_cones_are_distances_to_a_point() {
        let pr = Program {
            n: 2,
            cones: vec![Mat::from_fn(2, 2, |i, j| if i == j { 1.0 } else { 0.0 })],
            gains: vec![vec![0.1, 0.1]],
            offsets: vec![vec![3.0, 4.0]],
        };
        let s = pr.solve();
        assert!(s.solved, "{}", s.status);
        assert!((s.t - 1.5 * 2f64.sqrt()).abs() < 1e-7, "{}", s.t);
        assert!(
            (s.c[0] - 4.5).abs() < 1e-6 && (s.c[1] - 5.5).abs() < 1e-6,
            "{:?}",
            s.c
        );
    }

    /// Cutting planes reach the optimum of the whole program: a seeded
    /// random program of 6000 cones and 300 gains, solved directly and by
    /// cuts, has the same optimal value; and the least-norm stage agrees.
    #[test]
    fn cutting_planes_reach_the_direct_optimum() {
        let mut rng = crate::rng::Rng::new(7);
        let n = 6;
        let pr = Program {
            n,
            cones: (0..6000)
                .map(|_| Mat::from_fn(4, n, |_, _| rng.gaussian()))
                .collect(),
            gains: (0..300)
                .map(|_| (0..n).map(|_| 1.0 + rng.gaussian()).collect())
                .collect(),
            offsets: Vec::new(),
        };
        let cut = pr.solve();
        let direct = pr.solve_direct(None);
        assert!(
            cut.solved && direct.solved,
            "{} / {}",
            cut.status,
            direct.status
        );
        assert!(cut.status.contains("cutting planes"), "{}", cut.status);
        assert!(
            (cut.t - direct.t).abs() <= 1e-6 * direct.t,
            "{} vs {}",
            cut.t,
            direct.t
        );
        assert!(pr.worst(&cut.c) <= cut.t * (1.0 + 1e-6));
        assert!(pr.least_gain(&cut.c) >= 1.0 - 1e-6);
        let b = direct.t * 1.01;
        let (ln_cut, ln_direct) = (pr.solve_least_norm(b), pr.solve_direct(Some(b)));
        assert!(ln_cut.solved && ln_direct.solved);
        let norm = |c: &[f64]| c.iter().map(|x| x * x).sum::<f64>().sqrt();
        assert!((norm(&ln_cut.c) - norm(&ln_direct.c)).abs() <= 1e-5 * norm(&ln_direct.c));
    }

    /// Contradictory gain constraints are reported infeasible, not solved.
    #[test]
    fn infeasible_gains_are_not_a_solution() {
        let pr = Program {
            n: 1,
            cones: vec![Mat::from_fn(1, 1, |_, _| 1.0)],
            gains: vec![vec![1.0], vec![-1.0]],
            offsets: Vec::new(),
        };
        let s = pr.solve();
        assert!(!s.solved);
        assert!(s.status.contains("Infeasible"), "{}", s.status);
    }
}
