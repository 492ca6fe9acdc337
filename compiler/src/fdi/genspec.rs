//! Achievable fault signatures (`fdigenspec`) and the feasibility of
//! requested signatures (`fdichkspec`).
//!
//! Method: the weak signatures are the complements of the flats of the
//! linear matroid of the fault columns modulo the range of `[G_u G_d; I 0]`
//! at generic points ([`weak_signatures`]), which is what Varga's Procedure
//! GENSPEC (book §5.4) finds by recursive nullspaces, without forming any;
//! the strong signatures are the weak ones whose row a filter meets
//! strongly ([`super::least_order`]), so strong ⊆ weak by construction.
//! The result is a sorted set.

use super::least_order::{RowAnalysis, Until};
use super::{extended, group_ranges, select_inputs, FdiOptions};
use crate::numerics::error::NumError;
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

/// [`fdigenspec`] on one part: the weak signatures, then (strong detection)
/// those among them that a filter can also meet strongly.
fn signatures_of(sys: &DescriptorSystem, opts: &FdiOptions) -> Result<Vec<Vec<bool>>, NumError> {
    let weak = weak_signatures(sys, opts)?;
    if opts.fd_freq.is_empty() {
        return Ok(weak);
    }
    // Each row as `fdichkspec` checks it (on its part of the model, to every
    // index): a specification over the achievable signatures then finds
    // every row analysed already.
    let chk = fdichkspec(sys, &weak, opts)?;
    Ok(weak
        .into_iter()
        .zip(chk)
        .filter(|(_, an)| an.least_order.is_some())
        .map(|(row, _)| row)
        .collect())
}

/// The weak signatures of one part, as the flats of a linear matroid.
///
/// A residual decoupling the faults `D` sees fault `j` weakly exactly when
/// `g_j = [G_fj; 0]` is not in the range of `M_D = [G_u G_d G_fD; I 0 0]` at a
/// generic point (the left nullspace of `M_D` is then not orthogonal to
/// `g_j`): the faults it cannot see form the closure `cl(D) = D ∪ {j :
/// g_j ∈ range M_D}`, and the achievable signatures are the complements of
/// the closed sets ("flats"). They are visited from `cl(∅)` by adding one
/// fault at a time and closing (each flat once), at the real test points of
/// [`super::row`] in its canonical scaling: `g_j` is in the range when
/// `‖(I − P)g_j‖ / ‖g_j‖ < FDtol` at every test point. No realization is
/// formed; the cost is one small SVD per (flat, fault), not `2^mf`
/// nullspace computations.
pub fn weak_signatures(
    sys: &DescriptorSystem,
    opts: &FdiOptions,
) -> Result<Vec<Vec<bool>>, NumError> {
    use crate::numerics::annihilator::value_at;
    let s = crate::numerics::gss2ss(sys, &opts.tol).unwrap_or_else(|_| sys.clone());
    let [u, d, f, _, _] = group_ranges(&s.groups);
    let mf = f.len();
    let cols: Vec<usize> = u.clone().chain(d.clone()).chain(f.clone()).collect();
    let nud = u.len() + d.len();
    let ext = extended(&select_inputs(
        &s,
        &cols,
        InputGroups {
            controls: u.len(),
            disturbances: d.len(),
            faults: mf,
            ..Default::default()
        },
    ));
    let range = super::row::design_range(&ext, opts);
    let pts = super::row::test_points(&ext, range, opts);
    let sampled = super::row::sample(&ext, &pts);
    let (rs, cs) = sampled.canonical_scaling(nud);
    let ext = super::row::scaled(&ext, &rs, &cs);
    let vals: Vec<faer::Mat<f64>> = pts.iter().filter_map(|&x| value_at(&ext, x)).collect();
    let zero: Vec<bool> = (0..mf).map(|j| sampled.zero_cols[nud + j]).collect();
    let rtol = opts.tol.rtol.unwrap_or(super::FDI_RTOL);
    let pe = ext.noutputs();
    // The faults invisible once `dec` (a mask) is decoupled.
    let closure = |dec: &[bool]| -> Vec<bool> {
        let mut invisible = dec.to_vec();
        let mut any_visible = vec![false; mf];
        for v in &vals {
            let mcols: Vec<usize> = (0..nud)
                .chain((0..mf).filter(|&j| dec[j]).map(|j| nud + j))
                .collect();
            let m = faer::Mat::from_fn(pe, mcols.len(), |i, c| v[(i, mcols[c])]);
            let (uu, sv) = crate::numerics::linalg::left_svd(m.as_ref());
            let s1 = sv.first().copied().unwrap_or(0.0);
            let r = if mcols.is_empty() {
                0
            } else {
                sv.iter().filter(|&&x| x > rtol * s1 && x > 0.0).count()
            };
            for j in 0..mf {
                if dec[j] || zero[j] {
                    continue;
                }
                let g: Vec<f64> = (0..pe).map(|i| v[(i, nud + j)]).collect();
                let gn = g.iter().map(|x| x * x).sum::<f64>().sqrt();
                if gn == 0.0 {
                    continue;
                }
                // Component of g outside range(M): its part on U's trailing columns.
                let out: f64 = (r..pe)
                    .map(|k| (0..pe).map(|i| uu[(i, k)] * g[i]).sum::<f64>().powi(2))
                    .sum::<f64>()
                    .sqrt();
                if out / gn >= opts.fd_tol {
                    any_visible[j] = true;
                }
            }
        }
        for j in 0..mf {
            if !any_visible[j] {
                invisible[j] = true;
            }
        }
        invisible
    };
    let mut flats: BTreeSet<Vec<bool>> = BTreeSet::new();
    let mut queue = vec![closure(&vec![false; mf])];
    while let Some(fl) = queue.pop() {
        if !flats.insert(fl.clone()) {
            continue;
        }
        if flats.len() > MAX_SIGNATURES {
            return Err(NumError::Undefined(format!(
                "more than {MAX_SIGNATURES} achievable signatures, too many to list"
            )));
        }
        for j in 0..mf {
            if !fl[j] {
                let mut next = fl.clone();
                next[j] = true;
                let c = closure(&next);
                if !flats.contains(&c) {
                    queue.push(c);
                }
            }
        }
    }
    let mut sigs: Vec<Vec<bool>> = flats
        .into_iter()
        .map(|fl| fl.iter().map(|&b| !b).collect::<Vec<bool>>())
        .filter(|sg: &Vec<bool>| sg.iter().any(|&b| b))
        .collect();
    sigs.sort_by_key(|sg| code(sg));
    Ok(sigs)
}

/// Feasibility of requested signatures (`fdichkspec`): for each row of
/// `spec`, the analysis of the row — the nullspace dimension `q` (`rdim`;
/// 0 when no residual exists), the left minimal indices (their sum is the
/// order of a minimal basis, Varga's `orders`), and the least order of a
/// scalar filter with the row's structure (`None` when infeasible; Varga's
/// `leastorders`). A row is checked on the part of the model its residual
/// can use ([`super::Restriction::for_row`]).
pub fn fdichkspec(
    sys: &DescriptorSystem,
    spec: &[Vec<bool>],
    opts: &FdiOptions,
) -> Result<Vec<RowAnalysis>, NumError> {
    let pruner = super::RowPruner::new(sys);
    let mut out = Vec::with_capacity(spec.len());
    for row in spec {
        if !row.iter().any(|&b| b) {
            out.push(RowAnalysis::empty());
            continue;
        }
        let rs = super::Restriction::for_row(&pruner, row);
        let (s, r) = match &rs {
            Some(rs) => (&rs.sys, rs.row(sys, row)),
            None => (sys, row.clone()),
        };
        let (_, an) = super::synthesis::analyze_row(s, &r, opts, Until::AllIndices)?;
        out.push(an);
    }
    Ok(out)
}
