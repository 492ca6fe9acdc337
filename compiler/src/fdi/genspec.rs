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

use super::{extended, group_ranges, select_inputs, FdiOptions};
use crate::numerics::error::NumError;
use crate::numerics::nullspace::glnull;
use crate::numerics::{DescriptorSystem, InputGroups};
use std::collections::BTreeSet;

/// The signature as an integer with fault 1 as the most significant bit
/// (Varga's `binmat2dec`; at most 64 faults). Signatures are sorted in this
/// order, which is the lexicographic order of the rows (`false < true`).
pub fn code(s: &[bool]) -> u64 {
    s.iter().fold(0, |acc, &b| (acc << 1) | u64::from(b))
}

/// The most signatures [`fdigenspec`] lists.
pub const MAX_SIGNATURES: usize = 1 << 16;

/// All achievable signatures (weak, or strong at `opts.fd_freq`), sorted by
/// [`code`] ascending.
///
/// A model whose faults sit in several decoupled parts
/// ([`crate::numerics::decouple`]) is analysed part by part: a residual is a
/// sum of residuals of the parts, so the achievable signatures are the
/// nonempty unions of one achievable signature (or none) per part. When
/// there are more than [`MAX_SIGNATURES`] the error says how many.
pub fn fdigenspec(sys: &DescriptorSystem, opts: &FdiOptions) -> Result<Vec<Vec<bool>>, NumError> {
    use crate::numerics::decouple::{decoupled_parts, subsystem};
    let mf = sys.groups.faults;
    let f0 = sys.groups.controls + sys.groups.disturbances;
    let parts: Vec<_> = decoupled_parts(sys)
        .into_iter()
        .filter(|p| p.inputs.iter().any(|&j| j >= f0 && j < f0 + mf))
        .collect();
    if parts.len() < 2 {
        return signatures_of(sys, opts);
    }
    let mut per_part = Vec::with_capacity(parts.len());
    let mut count: f64 = 1.0;
    for part in &parts {
        let pos: Vec<usize> = part
            .inputs
            .iter()
            .filter(|&&j| j >= f0 && j < f0 + mf)
            .map(|&j| j - f0)
            .collect();
        let sigs = signatures_of(&subsystem(sys, part), opts)?;
        count *= sigs.len() as f64 + 1.0;
        per_part.push((pos, sigs));
    }
    let total = count - 1.0;
    if total > MAX_SIGNATURES as f64 {
        let sizes: Vec<String> = per_part.iter().map(|(_, s)| s.len().to_string()).collect();
        return Err(NumError::Undefined(format!(
            "{total:.3e} achievable signatures, too many to list (the faults sit in {} decoupled parts with {} signatures each; every union of one per part is achievable)",
            per_part.len(),
            sizes.join(", ")
        )));
    }
    let mut found: BTreeSet<Vec<bool>> = BTreeSet::from([vec![false; mf]]);
    for (pos, sigs) in &per_part {
        let mut next = found.clone();
        for base in &found {
            for sg in sigs {
                let mut row = base.clone();
                for (k, &j) in pos.iter().enumerate() {
                    row[j] = sg[k];
                }
                next.insert(row);
            }
        }
        found = next;
    }
    found.remove(&vec![false; mf]);
    Ok(found.into_iter().collect())
}

/// [`fdigenspec`] on one part.
fn signatures_of(sys: &DescriptorSystem, opts: &FdiOptions) -> Result<Vec<Vec<bool>>, NumError> {
    let sys = &super::prepare(sys, opts);
    let mf = sys.groups.faults;
    let mut found = BTreeSet::new();
    let [u, d, f, _, _] = group_ranges(&sys.groups);
    let cols: Vec<usize> = u.clone().chain(d.clone()).chain(f.clone()).collect();
    let groups = InputGroups {
        controls: u.len(),
        disturbances: d.len(),
        faults: f.len(),
        ..Default::default()
    };
    let ge = extended(&select_inputs(sys, &cols, groups));
    let pe = ge.noutputs();
    let gcols: Vec<usize> = (u.len() + d.len()..u.len() + d.len() + mf).collect();
    let ge_f = select_inputs(
        &ge,
        &gcols,
        InputGroups {
            faults: mf,
            ..Default::default()
        },
    );
    let ns = glnull(&ge, mf, &opts.tol)?;
    if ns.sys.noutputs() > 0 {
        explore(
            &ns.sys,
            pe,
            &ge_f,
            &(0..mf).collect::<Vec<_>>(),
            None,
            mf,
            opts,
            &mut found,
        )?;
    }
    Ok(found.into_iter().collect())
}

/// Visit a node: `x = [Q R]` is a compound whose first `pe` inputs are the
/// overall filter `Q` on `[y; u]` and whose next inputs are `R_f` for the
/// faults `faults` (global indices) still visible; `ge_f` holds the model's
/// fault columns of `[G_f; 0]` for the weak test. Children decouple one more
/// fault with index above `last`, carrying `Q` through the aux channel so
/// that every pole of the overall filter stays in the realization (a pole of
/// `Q` that cancels in `R_f` still matters for strong detectability).
#[allow(clippy::too_many_arguments)]
fn explore(
    x: &DescriptorSystem,
    pe: usize,
    ge_f: &DescriptorSystem,
    faults: &[usize],
    last: Option<usize>,
    mf: usize,
    opts: &FdiOptions,
    found: &mut BTreeSet<Vec<bool>>,
) -> Result<(), NumError> {
    if x.noutputs() == 0 || faults.is_empty() {
        return Ok(());
    }
    let nf = faults.len();
    let g_cur = select_inputs(
        ge_f,
        faults,
        InputGroups {
            faults: nf,
            ..Default::default()
        },
    );
    // The signature of a generic combination of the node's rows.
    let union = super::synthesis::RowStructure::of(x, pe, &g_cur, nf, opts)?.all(nf);
    if !union.iter().any(|&b| b) {
        return Ok(());
    }
    let mut sig = vec![false; mf];
    for (k, &gi) in faults.iter().enumerate() {
        sig[gi] = union[k];
    }
    found.insert(sig);
    for (k, &gi) in faults.iter().enumerate() {
        if last.is_some_and(|l| gi <= l) || !union[k] {
            continue;
        }
        // Decouple fault gi: inputs arranged as [f_k | other faults | Q].
        let others: Vec<usize> = (0..nf).filter(|&j| j != k).collect();
        let cols: Vec<usize> = std::iter::once(pe + k)
            .chain(others.iter().map(|&j| pe + j))
            .chain(0..pe)
            .collect();
        let arranged = select_inputs(
            x,
            &cols,
            InputGroups {
                disturbances: 1,
                faults: others.len(),
                aux: pe,
                ..Default::default()
            },
        );
        let ns = glnull(&arranged, others.len() + pe, &opts.tol)?;
        if ns.sys.noutputs() == 0 {
            continue;
        }
        // The child's compound [N'Q | N'R_others].
        let p = x.noutputs();
        let ccols: Vec<usize> = (p + others.len()..p + others.len() + pe)
            .chain(p..p + others.len())
            .collect();
        let child = select_inputs(
            &ns.sys,
            &ccols,
            InputGroups {
                controls: pe,
                faults: others.len(),
                ..Default::default()
            },
        );
        let child_faults: Vec<usize> = others.iter().map(|&j| faults[j]).collect();
        explore(&child, pe, ge_f, &child_faults, Some(gi), mf, opts, found)?;
    }
    Ok(())
}

/// Feasibility of requested signatures (`fdichkspec`): for each row of
/// `spec`, the number of rows of the nullspace of `[G_u G_d G_f0; I 0 0]`
/// (faults with `S_ij = 0` decoupled) whose structure covers every fault with
/// `S_ij = 1` — 0 when the row is not achievable — and the least order of a
/// filter for that row (`None` when infeasible). A row is checked on the
/// part of the model its residual can use ([`super::Restriction::for_row`]).
pub fn fdichkspec(
    sys: &DescriptorSystem,
    spec: &[Vec<bool>],
    opts: &FdiOptions,
) -> Result<Vec<(usize, Option<usize>)>, NumError> {
    let pruner = super::RowPruner::new(sys);
    let mut out = Vec::with_capacity(spec.len());
    for row in spec {
        // On the part the row's residual can use (as efdisyn).
        let rs = if row.iter().any(|&b| b) {
            super::Restriction::for_row(&pruner, row)
        } else {
            None
        };
        let (s, r) = match &rs {
            Some(rs) => (&rs.sys, rs.row(sys, row)),
            None => (sys, row.clone()),
        };
        match super::synthesis::row_model(s, &r) {
            None => out.push((0, None)),
            Some(m) => out.push(super::synthesis::feasibility(&m, opts)?),
        }
    }
    Ok(out)
}
