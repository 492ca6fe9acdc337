//! Fault detection and isolation on top of the numerics: structure matrices
//! (`fditspec`, `fdisspec`), achievable signatures (`fdigenspec`), exact
//! synthesis of least-order nullspace filters (`efdsyn`, `efdisyn`) and the
//! verification every filter passes before it leaves the compiler.
//! Nothing here knows of the language or of files.
//!
//! A synthesis model is a [`DescriptorSystem`] whose inputs are grouped in
//! Varga's order (controls `u`, disturbances `d`, faults `f`, noise `w`, aux).
//! Reference: Varga, *Solving Fault Diagnosis Problems* (2017), chapter 5;
//! FaultDetectionTools.jl.

pub mod approximate;
pub mod combination;
pub mod dynamic_matching;
pub mod freq;
pub mod genspec;
pub mod hidden;
pub mod internal;
pub mod least_order;
pub mod matching;
pub mod oracle;
pub mod repair;
pub mod row;
pub mod spec;
pub mod strong_bound;
pub mod synthesis;
pub mod tuning;
pub mod verify;

use crate::numerics::{DescriptorSystem, InputGroups, Tolerances};
use faer::Mat;
use serde::Serialize;

/// Options shared by analysis and synthesis (Varga's names in parentheses).
#[derive(Clone, Debug, Serialize, serde::Deserialize)]
pub struct FdiOptions {
    pub tol: Tolerances,
    /// Weak detectability threshold on the gains of minimal realizations (`FDtol`), default 1e-4.
    pub fd_tol: f64,
    /// Strong detectability threshold on `|R_ij(jω)|` (`FDGainTol`), default 0.01.
    pub fd_gain_tol: f64,
    /// Test frequencies (rad/s) for strong detection (`FDfreq`); empty for weak detection.
    pub fd_freq: Vec<f64>,
    /// Poles to assign to each filter (all its poles are moved when given).
    pub poles: Vec<crate::numerics::complex::C64>,
    /// Stability degree (`sdeg`): every pole of the filter not listed in
    /// `poles` has real part (modulus, in discrete time) at most this;
    /// poles beyond it are moved to it. Default: the design points stay
    /// where they are unless beyond the stability margin, which sends them
    /// to −0.05 / 0.95.
    pub sdeg: Option<f64>,
    /// Stability margin (`smarg`): the region of the filter's poles and,
    /// when given, of its internal form's — the fault channels' poles
    /// beyond it are cancelled by the filter (they become constraints of
    /// the least-order search). Default `−√ε` / `1 − √ε`, on `Q` alone.
    pub smarg: Option<f64>,
    /// Approximate synthesis (Varga's AFDP): the noise response of each
    /// filter made co-inner, maximizing the fault-to-noise gap
    /// ([`approximate`]).
    #[serde(default)]
    pub approximate: bool,
    /// `approximate optimal;`: before that, the free combination of the
    /// least-order design chosen to minimize the noise's peak against each
    /// fault's ([`tuning`] over the nominal model).
    #[serde(default)]
    pub approximate_optimal: bool,
    /// How a non-standard approximate problem (noise zeros on the
    /// imaginary axis or at infinity) is made standard (Varga's `nonstd`).
    #[serde(default)]
    pub nonstandard: approximate::Nonstandard,
    /// The norm of approximate model matching (`approximate, norm = h2;`).
    #[serde(default)]
    pub matching_norm: matching::MatchNorm,
    /// `combine H;`: residual `i` is the fixed combination
    /// `Hᵢ (y − G_u u)` of the output estimation errors (Varga's design
    /// matrix on the basis `[I, −G_u]`), its poles placed
    /// ([`synthesis::combination_design`]); empty: the least-order search
    /// chooses the combination.
    #[serde(default)]
    pub combination: Vec<Vec<f64>>,
}

/// The relative tolerance of the FDI analyses: structural decisions on
/// linearized physical models need a margin above rounding that `size·ε`
/// does not give when the model's gains span many decades (the EMA:
/// `size·ε` decides a left minimal index of 4 where the model's physics, and
/// every tolerance from 1e-12 to 1e-8, give 1). Varga's FDI examples use an
/// absolute 1e-7.
pub const FDI_RTOL: f64 = 1e-10;

impl Default for FdiOptions {
    fn default() -> Self {
        FdiOptions {
            tol: Tolerances {
                rtol: Some(FDI_RTOL),
                ..Tolerances::default()
            },
            fd_tol: 1e-4,
            fd_gain_tol: 0.01,
            fd_freq: Vec::new(),
            poles: Vec::new(),
            sdeg: None,
            smarg: None,
            approximate: false,
            approximate_optimal: false,
            nonstandard: approximate::Nonstandard::Stabilize,
            matching_norm: matching::MatchNorm::Hinf,
            combination: Vec::new(),
        }
    }
}

/// The synthesis model as the FDI algorithms take it: a proper descriptor
/// model is brought to standard form first (same transfer function; the
/// algebraic variables of a linearized equation model otherwise double the
/// pencil and widen its range of magnitudes — on the EMA the descriptor form
/// turned a first-order velocity residual into a spurious sixth-order one),
/// then its states and equations are equilibrated.
pub fn prepare(sys: &DescriptorSystem, opts: &FdiOptions) -> DescriptorSystem {
    let s = crate::numerics::gss2ss(sys, &opts.tol).unwrap_or_else(|_| sys.clone());
    crate::numerics::ops::equilibrate(&s)
}

/// The frequency range `(lo, hi)` of a model's dynamics for test points and
/// grids: two decades beyond its slowest and fastest nonzero pole magnitude
/// (and beyond 1 rad/s). Magnitudes below 1e-8 of the largest are computed
/// zeros (an integrator comes out of the QZ at 1e-11 on the EMA), not slow
/// poles: they would stretch the range down to 1e-13 rad/s, where the
/// plant's transfer matrix is only its integrator.
pub(crate) fn frequency_range(sys: &DescriptorSystem, opts: &FdiOptions) -> (f64, f64) {
    let mags: Vec<f64> = crate::numerics::pencil::system_poles(sys, &opts.tol)
        .finite_eigenvalues
        .iter()
        .map(|z| z.abs())
        .collect();
    let top = mags.iter().copied().fold(0.0, f64::max);
    let floor = 1e-8 * top.max(1.0);
    let lo = mags
        .iter()
        .copied()
        .filter(|&m| m > floor)
        .fold(1.0, f64::min)
        * 1e-2;
    (lo, top.max(1.0) * 1e2)
}

/// Column ranges of the input groups.
pub fn group_ranges(g: &InputGroups) -> [std::ops::Range<usize>; 5] {
    let r = g.ranges();
    [
        r[0].1.clone(),
        r[1].1.clone(),
        r[2].1.clone(),
        r[3].1.clone(),
        r[4].1.clone(),
    ]
}

/// `G_e = [G; I_mu 0]`: the plant outputs stacked on the known inputs,
/// realized with the plant's state (outputs `p + mu`).
pub fn extended(sys: &DescriptorSystem) -> DescriptorSystem {
    let (n, m, p) = (sys.order(), sys.ninputs(), sys.noutputs());
    let mu = sys.groups.controls;
    let mut c = Mat::zeros(p + mu, n);
    c.submatrix_mut(0, 0, p, n).copy_from(&sys.c);
    let mut d = Mat::zeros(p + mu, m);
    d.submatrix_mut(0, 0, p, m).copy_from(&sys.d);
    for i in 0..mu {
        d[(p + i, i)] = 1.0;
    }
    let mut out = sys.clone();
    out.c = c;
    out.d = d;
    out.output_names = sys
        .output_names
        .iter()
        .cloned()
        .chain(sys.input_names[..mu].iter().cloned())
        .collect();
    out
}

/// A copy of `sys` with the inputs reordered as `cols` and regrouped.
pub fn select_inputs(
    sys: &DescriptorSystem,
    cols: &[usize],
    groups: InputGroups,
) -> DescriptorSystem {
    let mut out = sys.clone();
    out.b = Mat::from_fn(sys.order(), cols.len(), |i, j| sys.b[(i, cols[j])]);
    out.d = Mat::from_fn(sys.noutputs(), cols.len(), |i, j| sys.d[(i, cols[j])]);
    out.input_names = cols.iter().map(|&j| sys.input_names[j].clone()).collect();
    out.groups = groups;
    out
}

/// A copy of `sys` with only the outputs `rows`.
pub fn select_outputs(sys: &DescriptorSystem, rows: &[usize]) -> DescriptorSystem {
    let mut out = sys.clone();
    out.c = Mat::from_fn(rows.len(), sys.order(), |i, j| sys.c[(rows[i], j)]);
    out.d = Mat::from_fn(rows.len(), sys.ninputs(), |i, j| sys.d[(rows[i], j)]);
    out.output_names = rows.iter().map(|&i| sys.output_names[i].clone()).collect();
    out
}

/// A signature as a 0/1 row, printed like `[1 0 1]`.
pub fn fmt_signature(s: &[bool]) -> String {
    let v: Vec<&str> = s.iter().map(|&b| if b { "1" } else { "0" }).collect();
    format!("[{}]", v.join(" "))
}

/// The part of a model that a question about some of its faults needs.
///
/// [`Restriction::for_row`] (synthesis and feasibility of one signature row)
/// prunes outputs exactly: a disturbance (or a fault the row decouples) that
/// structurally reaches only one remaining output `y_k`, with a transfer
/// `G_kd ≢ 0`, forces `N_k = 0` in every left annihilator (`N G_d = 0` has
/// the single term `N_k G_kd`), so `y_k` is dropped; this repeats until
/// nothing changes. The part that the kept outputs depend on (the variables
/// connected to them, their equations, the inputs entering those) is all the
/// problem needs: the nullspace dimension and the least order are those of
/// the whole problem, and the filter, padded with zero columns, is a filter
/// of the whole model. On the EMA this is the observation of the paper's
/// analysis that each residual may not read the two outputs carrying the
/// other faults; on a fleet it isolates the drivetrain, even when a common
/// load couples them.
///
/// [`Restriction::reading`] is the part given outputs depend on (for
/// verification). Both are `None` when the part is the whole model.
pub struct Restriction {
    pub sys: DescriptorSystem,
    pub part: crate::numerics::decouple::Part,
}

impl Restriction {
    fn of_part(
        sys: &DescriptorSystem,
        part: crate::numerics::decouple::Part,
    ) -> Option<Restriction> {
        if part.inputs.len() == sys.ninputs()
            && part.outputs.len() == sys.noutputs()
            && part.variables.len() == sys.order()
        {
            return None;
        }
        Some(Restriction {
            sys: crate::numerics::decouple::subsystem(sys, &part),
            part,
        })
    }

    /// The part of `sys` that the outputs `outputs` depend on, with the
    /// controls `controls` as inputs too (a filter reading them).
    pub fn reading(
        sys: &DescriptorSystem,
        outputs: &[usize],
        controls: &[usize],
    ) -> Option<Restriction> {
        let graph = crate::numerics::decouple::Sparsity::of(sys);
        let mut part = graph.output_part(outputs)?;
        for &j in controls {
            if !part.inputs.contains(&j) {
                part.inputs.push(j);
            }
        }
        part.inputs.sort_unstable();
        Self::of_part(sys, part)
    }

    /// The part of `sys` a residual for the signature row `row` can use (see
    /// the type's docs).
    pub fn for_row(pruner: &RowPruner<'_>, row: &[bool]) -> Option<Restriction> {
        let sys = pruner.sys;
        let [_, d, f, _, _] = group_ranges(&sys.groups);
        let decoupled: Vec<usize> = d
            .clone()
            .chain(f.clone().filter(|&j| !row[j - f.start]))
            .collect();
        let mut kept = vec![true; sys.noutputs()];
        loop {
            let mut changed = false;
            for &j in &decoupled {
                let live: Vec<usize> = pruner.reach[j]
                    .iter()
                    .copied()
                    .filter(|&k| kept[k])
                    .collect();
                if live.len() == 1 && pruner.nonzero(live[0], j) {
                    kept[live[0]] = false;
                    changed = true;
                }
            }
            if !changed {
                break;
            }
        }
        let outs: Vec<usize> = (0..sys.noutputs()).filter(|&k| kept[k]).collect();
        let mut part = pruner.graph.output_part(&outs)?;
        // The row's faults stay inputs even where they reach no kept output
        // (the synthesis then reports them invisible).
        for j in f.clone().filter(|&j| row[j - f.start]) {
            if !part.inputs.contains(&j) {
                part.inputs.push(j);
            }
        }
        part.inputs.sort_unstable();
        Self::of_part(sys, part)
    }

    /// The entries of a signature row (over the model's faults) for the
    /// faults of the part.
    pub fn row(&self, full: &DescriptorSystem, row: &[bool]) -> Vec<bool> {
        let f0 = full.groups.controls + full.groups.disturbances;
        self.part
            .inputs
            .iter()
            .filter(|&&j| j >= f0 && j < f0 + full.groups.faults)
            .map(|&j| row[j - f0])
            .collect()
    }

    /// The columns of `[y; u]` of the whole model for those of the part.
    pub fn measurement_columns(&self, full: &DescriptorSystem) -> Vec<usize> {
        let p = full.noutputs();
        self.part
            .outputs
            .iter()
            .copied()
            .chain(
                self.part
                    .inputs
                    .iter()
                    .filter(|&&j| j < full.groups.controls)
                    .map(|&j| p + j),
            )
            .collect()
    }

    /// The positions of the part's faults among the model's faults.
    pub fn fault_positions(&self, full: &DescriptorSystem) -> Vec<usize> {
        let f0 = full.groups.controls + full.groups.disturbances;
        self.part
            .inputs
            .iter()
            .filter(|&&j| j >= f0 && j < f0 + full.groups.faults)
            .map(|&j| j - f0)
            .collect()
    }
}

/// What [`Restriction::for_row`] needs of a model, computed once per bank:
/// its sparsity graph, the outputs each input reaches, and (on demand,
/// remembered) whether a transfer `G_kj` is not identically zero.
pub struct RowPruner<'a> {
    sys: &'a DescriptorSystem,
    graph: crate::numerics::decouple::Sparsity,
    reach: Vec<Vec<usize>>,
    nonzero: std::cell::RefCell<std::collections::HashMap<(usize, usize), bool>>,
}

impl<'a> RowPruner<'a> {
    pub fn new(sys: &'a DescriptorSystem) -> Self {
        let graph = crate::numerics::decouple::Sparsity::of(sys);
        let reach = (0..sys.ninputs()).map(|j| graph.reach(j)).collect();
        RowPruner {
            sys,
            graph,
            reach,
            nonzero: Default::default(),
        }
    }

    /// Whether the transfer from input `j` to output `k` is not identically
    /// zero: evaluated on the part output `k` depends on, at five real points
    /// spread over four decades around the part's scale (`‖A‖₁/n`), above
    /// rounding and above `1e-10` of the output's whole row.
    fn nonzero(&self, k: usize, j: usize) -> bool {
        if let Some(&v) = self.nonzero.borrow().get(&(k, j)) {
            return v;
        }
        let v = match self.graph.output_part(&[k]) {
            // Undecidable here (a structurally singular part): keep the output.
            None => false,
            Some(part) => match part.inputs.iter().position(|&x| x == j) {
                None => false,
                Some(col) => {
                    // Nonzero above rounding ([`row::sample`]) at real points
                    // spread around the part's scale, and not negligible
                    // beside the output's other channels.
                    let sub = crate::numerics::decouple::subsystem(self.sys, &part);
                    let n = sub.order().max(1) as f64;
                    let a = crate::numerics::linalg::norm1(sub.a.as_ref()) / n;
                    let sc = if a > 0.0 && a.is_finite() { a } else { 1.0 };
                    let pts: Vec<f64> = [0.013, 0.37, 1.9, 7.3, 130.0]
                        .iter()
                        .map(|&x| crate::numerics::region::real_point(x * sc, sub.ts))
                        .collect();
                    let sampled = row::sample(&sub, &pts);
                    !sampled.zero_cols[col]
                        && sampled.values.iter().any(|g| {
                            let row = (0..g.ncols())
                                .map(|j| g[(0, j)].powi(2))
                                .sum::<f64>()
                                .sqrt();
                            g[(0, col)].abs() > 1e-10 * row
                        })
                }
            },
        };
        self.nonzero.borrow_mut().insert((k, j), v);
        v
    }
}

/// `sys` with `total` inputs: input `map[k]` of the result is input `k` of `sys`, the others zero.
pub fn pad_inputs(
    sys: &DescriptorSystem,
    total: usize,
    map: &[usize],
    names: &[String],
    groups: InputGroups,
) -> DescriptorSystem {
    let mut out = sys.clone();
    out.b = Mat::zeros(sys.order(), total);
    out.d = Mat::zeros(sys.noutputs(), total);
    for (k, &j) in map.iter().enumerate() {
        for i in 0..sys.order() {
            out.b[(i, j)] = sys.b[(i, k)];
        }
        for i in 0..sys.noutputs() {
            out.d[(i, j)] = sys.d[(i, k)];
        }
    }
    out.input_names = names.to_vec();
    out.groups = groups;
    out
}

/// A pole for a message: `-1.2345e0` or `-1.0000e0+2.0000e0i`.
pub(crate) fn fmt_pole_short(z: crate::numerics::complex::C64) -> String {
    if z.im == 0.0 {
        format!("{:.4e}", z.re)
    } else {
        format!("{:.4e}{:+.4e}i", z.re, z.im)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::numerics::linalg::from_rows;

    /// y1 = x1 + f1, y2 = x1 − x2 + f2 with x1, x2 driven alike by d (so
    /// d reaches y2 structurally but G_y2,d ≡ 0), y3 = x3 with x3 driven by
    /// d2 only.
    fn model() -> DescriptorSystem {
        let a = from_rows(&[&[-1., 0., 0.], &[0., -1., 0.], &[0., 0., -2.]]);
        // inputs: u | d d2 | f1 f2
        let b = from_rows(&[
            &[1., 1., 0., 0., 0.],
            &[1., 1., 0., 0., 0.],
            &[0., 0., 1., 0., 0.],
        ]);
        let c = from_rows(&[&[1., 0., 0.], &[1., -1., 0.], &[0., 0., 1.]]);
        let d = from_rows(&[
            &[0., 0., 0., 1., 0.],
            &[0., 0., 0., 0., 1.],
            &[0., 0., 0., 0., 0.],
        ]);
        let mut s = DescriptorSystem::standard(a, b, c, d);
        s.groups = InputGroups {
            controls: 1,
            disturbances: 2,
            faults: 2,
            ..Default::default()
        };
        s
    }

    #[test]
    fn pruning_drops_only_provably_unusable_outputs() {
        let sys = model();
        let pruner = RowPruner::new(&sys);
        // Row [0 1]: f1 decoupled reaches only y1 (dropped); d2 reaches only
        // y3 (dropped); d reaches y1, y2 structurally, and after y1 is gone
        // only y2, where it cancels exactly: y2 is kept.
        let rs = Restriction::for_row(&pruner, &[false, true]).expect("a proper part");
        assert_eq!(rs.part.outputs, vec![1]);
        assert_eq!(rs.part.variables, vec![0, 1]);
        assert!(rs.part.inputs.contains(&4), "the row's fault stays");
        // And the filter on the part is a filter of the whole model.
        let bank = synthesis::efdisyn(&sys, &[vec![false, true]], &FdiOptions::default());
        let f = bank[0].as_ref().expect("feasible");
        assert_eq!(f.order, 0);
        let v = verify::verify(&sys, &f.q, &[false, true], 0, &FdiOptions::default());
        assert!(v.passed(), "{:?}", v.failures());
    }
}
