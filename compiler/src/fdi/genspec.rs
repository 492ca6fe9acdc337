//! Achievable fault signatures (`fdigenspec`) and the feasibility of
//! requested signatures (`fdichkspec`).
//!
//! Method (Varga's Procedure GENSPEC, book §5.4): with `N` a minimal left
//! nullspace basis of `[G_u G_d; I 0]`, `R_f = N [G_f; 0]` is the reduced
//! fault system; the OR of the rows of its structure matrix is the signature
//! of a generic combination of the rows. Decoupling one more fault `k`
//! (a nullspace of that column of `R_f`, and recursion on the other columns)
//! gives the signatures with `f_k` invisible. Every subset of decoupled
//! faults is visited once, in increasing order (no global state; the result
//! is a sorted set). Worst case `2^mf` nullspace computations of decreasing size.

use super::spec::{structure_of, union_row};
use super::{extended, group_ranges, select_inputs, FdiOptions};
use crate::numerics::error::NumError;
use crate::numerics::nullspace::glnull;
use crate::numerics::{DescriptorSystem, InputGroups};
use std::collections::BTreeSet;

/// The signature as an integer with fault 1 as the most significant bit
/// (Varga's `binmat2dec`), for sorting.
pub fn code(s: &[bool]) -> u64 {
    s.iter().fold(0, |acc, &b| (acc << 1) | u64::from(b))
}

/// The reduced fault system `R_f = N [G_f; 0]` of a synthesis model, with
/// `N` the minimal proper left nullspace of `[G_u G_d; I 0]`. `None` when the
/// nullspace is empty.
pub fn reduced_fault_system(
    sys: &DescriptorSystem,
    opts: &FdiOptions,
) -> Result<Option<DescriptorSystem>, NumError> {
    Ok(reduced_with_factors(sys, opts)?.map(|x| x.0))
}

/// `(R_f, N, [G_f; 0])`: the reduced fault system and its two factors.
type Reduced = (DescriptorSystem, DescriptorSystem, DescriptorSystem);

fn reduced_with_factors(
    sys: &DescriptorSystem,
    opts: &FdiOptions,
) -> Result<Option<Reduced>, NumError> {
    let [u, d, f, _, _] = group_ranges(&sys.groups);
    let cols: Vec<usize> = u.clone().chain(d.clone()).chain(f.clone()).collect();
    let groups = InputGroups {
        controls: u.len(),
        disturbances: d.len(),
        faults: f.len(),
        ..Default::default()
    };
    let ge = extended(&select_inputs(sys, &cols, groups));
    let ns = glnull(&ge, f.len(), &opts.tol)?;
    if ns.sys.noutputs() == 0 {
        return Ok(None);
    }
    let pe = ge.noutputs();
    let fc: Vec<usize> = (pe..pe + f.len()).collect();
    let only_faults = InputGroups {
        faults: f.len(),
        ..Default::default()
    };
    let rf = select_inputs(&ns.sys, &fc, only_faults);
    let n = super::synthesis::q_part(&ns.sys, pe);
    let gcols: Vec<usize> = (u.len() + d.len()..u.len() + d.len() + f.len()).collect();
    let gf = select_inputs(&ge, &gcols, only_faults);
    Ok(Some((rf, n, gf)))
}

/// All achievable signatures (weak, or strong at `opts.fd_freq`), sorted by
/// [`code`] ascending.
pub fn fdigenspec(sys: &DescriptorSystem, opts: &FdiOptions) -> Result<Vec<Vec<bool>>, NumError> {
    let sys = &super::prepare(sys, opts);
    let mf = sys.groups.faults;
    let mut found = BTreeSet::new();
    if let Some((rf, n, g)) = reduced_with_factors(sys, opts)? {
        explore(
            &rf,
            &n,
            &g,
            &(0..mf).collect::<Vec<_>>(),
            None,
            mf,
            opts,
            &mut found,
        )?;
    }
    let mut rows: Vec<Vec<bool>> = found.into_iter().map(|c| decode(c, mf)).collect();
    rows.sort_by_key(|r| code(r));
    Ok(rows)
}

fn decode(c: u64, mf: usize) -> Vec<bool> {
    (0..mf).map(|j| (c >> (mf - 1 - j)) & 1 == 1).collect()
}

/// Visit the node whose reduced system `rf` has the faults `faults` (global
/// indices) as inputs; children decouple one more fault with index above `last`.
#[allow(clippy::too_many_arguments)]
fn explore(
    rf: &DescriptorSystem,
    n: &DescriptorSystem,
    g: &DescriptorSystem,
    faults: &[usize],
    last: Option<usize>,
    mf: usize,
    opts: &FdiOptions,
    found: &mut BTreeSet<u64>,
) -> Result<(), NumError> {
    if rf.noutputs() == 0 || faults.is_empty() {
        return Ok(());
    }
    let s = structure_of(n, g, rf, opts)?;
    let union = union_row(&s, faults.len());
    if !union.iter().any(|&b| b) {
        return Ok(());
    }
    let mut sig = vec![false; mf];
    for (k, &gi) in faults.iter().enumerate() {
        sig[gi] = union[k];
    }
    found.insert(code(&sig));
    for (k, &gi) in faults.iter().enumerate() {
        if last.is_some_and(|l| gi <= l) || !union[k] {
            continue;
        }
        // Decouple fault gi: nullspace of column k, carrying the other columns.
        let others: Vec<usize> = (0..faults.len()).filter(|&j| j != k).collect();
        let cols: Vec<usize> = std::iter::once(k).chain(others.iter().copied()).collect();
        let arranged = select_inputs(
            rf,
            &cols,
            InputGroups {
                disturbances: 1,
                faults: others.len(),
                ..Default::default()
            },
        );
        let ns = glnull(&arranged, others.len(), &opts.tol)?;
        if ns.sys.noutputs() == 0 {
            continue;
        }
        let p = rf.noutputs();
        let fc: Vec<usize> = (p..p + others.len()).collect();
        let child = select_inputs(
            &ns.sys,
            &fc,
            InputGroups {
                faults: others.len(),
                ..Default::default()
            },
        );
        let child_faults: Vec<usize> = others.iter().map(|&j| faults[j]).collect();
        let child_n = super::synthesis::q_part(&ns.sys, p);
        let child_g = select_inputs(
            rf,
            &others,
            InputGroups {
                faults: others.len(),
                ..Default::default()
            },
        );
        explore(
            &child,
            &child_n,
            &child_g,
            &child_faults,
            Some(gi),
            mf,
            opts,
            found,
        )?;
    }
    Ok(())
}

/// Feasibility of requested signatures (`fdichkspec`): for each row of
/// `spec`, the number of rows of the nullspace of `[G_u G_d G_f0; I 0 0]`
/// (faults with `S_ij = 0` decoupled) whose structure covers every fault with
/// `S_ij = 1` — 0 when the row is not achievable — and the least order of a
/// filter for that row (`None` when infeasible).
pub fn fdichkspec(
    sys: &DescriptorSystem,
    spec: &[Vec<bool>],
    opts: &FdiOptions,
) -> Result<Vec<(usize, Option<usize>)>, NumError> {
    let mut out = Vec::with_capacity(spec.len());
    for row in spec {
        match super::synthesis::row_model(sys, row) {
            None => out.push((0, None)),
            Some(m) => out.push(super::synthesis::feasibility(&m, opts)?),
        }
    }
    Ok(out)
}
