//! Exact synthesis of least-order residual filters: `efdsyn` (one filter
//! detecting every fault) and `efdisyn` (a bank, one filter per row of a
//! signature matrix), Varga's Procedures EFD and EFDI (book §5.2, §5.4),
//! with the least order reached by construction.
//!
//! Steps for one row:
//! 1. The row model: faults the row sets to 0 join the disturbances
//!    ([`row_model`]); the part of the plant the residual can use
//!    ([`super::Restriction::for_row`]).
//! 2. The row problem in canonical coordinates ([`super::row::RowProblem`]):
//!    a minimal realization of what must be decoupled, the fault channels,
//!    scalings that undo units.
//! 3. The least-order search ([`super::least_order::search`]): the smallest
//!    `k` whose decoupling filters with `k` poles see every fault of the row
//!    (weakly, or strongly at the test frequencies), and the canonical
//!    filter `N/φ_μ` of that order.
//! 4. Poles: the same numerator over the requested denominator
//!    ([`crate::numerics::annihilator::realize_with_poles`]) — requested
//!    poles first, then the design points, those outside the stability
//!    margin (`smarg`) moved to the stability degree (`sdeg`); with no
//!    request the design points stay (the filter is the search's own). The
//!    filter is minimal by construction (no pole of `Q` cancels) and its
//!    poles are exact (a quasi-triangular realization).
//! 5. Normalization: the smallest DC gain of the row's faults (strong
//!    detection including ω = 0), else the smallest peak fault gain over
//!    the frequency grid (the H∞− index of `R_f`), is made 1.

use super::least_order::{search, RowAnalysis, Until};
use super::row::RowProblem;
use super::{extended, group_ranges, select_inputs, FdiOptions};
use crate::numerics::annihilator::realize_with_poles;
use crate::numerics::complex::C64;
use crate::numerics::error::NumError;
use crate::numerics::region::{frequency_point, Region};
use crate::numerics::{DescriptorSystem, InputGroups};
use serde::{Deserialize, Serialize};

/// A residual filter `r = Q [y; u]` with its internal form.
#[derive(Clone, Debug, Serialize)]
pub struct Filter {
    /// `Q`: inputs are the measured outputs then the known inputs.
    pub q: DescriptorSystem,
    /// `R = Q [G_f G_w; 0 0]`: the response to every fault of the model,
    /// then to every noise input, on its own minimal realization
    /// ([`super::internal::internal_form`]).
    pub r: DescriptorSystem,
    pub order: usize,
    /// The least order of a filter for this row (the search's result).
    pub least_order: usize,
    pub poles: Vec<C64>,
    /// Achieved weak structure over every fault of the model.
    pub structure: Vec<bool>,
    /// The analysis of the row: nullspace dimension, minimal indices, evidence.
    pub analysis: RowAnalysis,
    /// The normalization applied: "dc-gain" or "hinf-minus", and the factor.
    pub normalization: String,
    pub scale: f64,
    /// The robust tuning of the free combination, when asked.
    pub tuning: Option<super::tuning::TuneReport>,
    /// The approximate (noise) step, when asked and the noise reaches the residual.
    pub approximate: Option<super::approximate::ApproxReport>,
    /// Exact model matching (`match M_r;`): the achieved entry of `M`.
    pub matching: Option<MatchReport>,
    /// `combine H;`: the residual's row of the combination and its order.
    pub combination: Option<super::combination::CombinationReport>,
    /// Weak approximate isolation: the faults the row must not see but no
    /// decoupled residual can ignore, treated as noise (positions among the
    /// model's faults; empty for an exact row).
    pub as_noise: Vec<usize>,
}

/// `sys` with the faults at positions `moved` (among its faults) turned into
/// noise inputs (after the model's own), and the row over the faults left.
pub fn faults_as_noise(
    sys: &DescriptorSystem,
    row: &[bool],
    moved: &[usize],
) -> (DescriptorSystem, Vec<bool>) {
    let [u, d, f, w, a] = group_ranges(&sys.groups);
    let kept: Vec<usize> = f
        .clone()
        .filter(|&j| !moved.contains(&(j - f.start)))
        .collect();
    let cols: Vec<usize> = u
        .clone()
        .chain(d.clone())
        .chain(kept.iter().copied())
        .chain(w.clone())
        .chain(moved.iter().map(|&k| f.start + k))
        .chain(a.clone())
        .collect();
    let groups = InputGroups {
        controls: u.len(),
        disturbances: d.len(),
        faults: kept.len(),
        noise: w.len() + moved.len(),
        aux: a.len(),
    };
    let r = kept.iter().map(|&j| row[j - f.start]).collect();
    (select_inputs(sys, &cols, groups), r)
}

/// Weak approximate isolation (Varga's AFDIP when a row's exact decoupling
/// fails): when no residual that decouples the faults the row must not see
/// can see all of its own, the fewest of those faults — one, else all —
/// are treated as noise, whose effect the approximate step minimizes
/// against the row's faults (the fault-to-noise gap). The faults so
/// treated (positions among the model's faults); `None` when the row is
/// exactly feasible, the synthesis is not approximate, or no such set helps.
pub fn weak_noise_faults(
    sys: &DescriptorSystem,
    row: &[bool],
    opts: &FdiOptions,
) -> Option<Vec<usize>> {
    if !opts.approximate || !row.contains(&false) || !row.contains(&true) {
        return None;
    }
    let exact = analyze_row(sys, row, opts, Until::LeastOrder).ok()?;
    if exact.1.least_order.is_some() {
        return None;
    }
    let excluded: Vec<usize> = (0..row.len()).filter(|&j| !row[j]).collect();
    let mut tries: Vec<Vec<usize>> = excluded.iter().map(|&j| vec![j]).collect();
    if excluded.len() > 1 {
        tries.push(excluded.clone());
    }
    tries.into_iter().find(|moved| {
        let (noisy, r) = faults_as_noise(sys, row, moved);
        matches!(analyze_row(&noisy, &r, opts, Until::LeastOrder), Ok((_, an)) if an.least_order.is_some())
    })
}

/// The filter of a weak row ([`weak_noise_faults`]): `R` and the structure
/// over every fault of `sys` (the treated faults are seen, weakly).
fn weak_row_filter(
    sys: &DescriptorSystem,
    row: &[bool],
    opts: &FdiOptions,
) -> Option<Result<Filter, NumError>> {
    let moved = weak_noise_faults(sys, row, opts)?;
    let (noisy, r) = faults_as_noise(sys, row, &moved);
    Some(
        row_filter(&noisy, &r, opts, None, None).and_then(|mut flt| {
            // (R over the model's faults and noise: on the treated model its
            // columns are in another order and split otherwise.)
            flt.r = super::internal::internal_form(&fault_noise_channels(sys, opts), &flt.q, opts)?;
            flt.structure = super::spec::filter_weak_structure(&flt.q, sys, opts);
            flt.as_noise = moved;
            Ok(flt)
        }),
    )
}

/// The model for one row of a signature matrix: faults with `row[j] = 0` join
/// the disturbances, those with `row[j] = 1` are the faults; noise and aux
/// follow. `None` for an all-zero row.
pub fn row_model(sys: &DescriptorSystem, row: &[bool]) -> Option<DescriptorSystem> {
    let [u, d, f, w, a] = group_ranges(&sys.groups);
    if !row.iter().any(|&b| b) {
        return None;
    }
    let f0: Vec<usize> = f.clone().filter(|&j| !row[j - f.start]).collect();
    let f1: Vec<usize> = f.clone().filter(|&j| row[j - f.start]).collect();
    let cols: Vec<usize> = u
        .clone()
        .chain(d.clone())
        .chain(f0.iter().copied())
        .chain(f1.iter().copied())
        .chain(w.clone())
        .chain(a.clone())
        .collect();
    let groups = InputGroups {
        controls: u.len(),
        disturbances: d.len() + f0.len(),
        faults: f1.len(),
        noise: w.len(),
        aux: a.len(),
    };
    Some(select_inputs(sys, &cols, groups))
}

/// The analysis of one row on `sys` (no restriction): the row problem and the search.
pub fn analyze_row(
    sys: &DescriptorSystem,
    row: &[bool],
    opts: &FdiOptions,
    until: Until,
) -> Result<(RowProblem, RowAnalysis), NumError> {
    let key = match until {
        Until::Order(_) => None,
        _ => {
            let mut h = crate::fnv::Fnv1a::default();
            h.u64(super::spec::view_key(sys, opts));
            for &b in row {
                h.u64(u64::from(b));
            }
            Some(h.finish())
        }
    };
    if let Some(hit) = key.and_then(|k| row_memo::get(k, until)) {
        return Ok(hit);
    }
    let m = row_model(sys, row).ok_or_else(|| NumError::Undefined("the row is empty".into()))?;
    let pb = RowProblem::new(&m, opts)?;
    let an = search(&pb, opts, until)?;
    if let Some(k) = key {
        row_memo::put(k, until, &pb, &an);
    }
    Ok((pb, an))
}

/// Forget what this thread memoized (row analyses and fault views): for a
/// benchmark that times a cold run, or a long-lived caller releasing memory.
pub fn clear_memos() {
    row_memo::clear();
    super::spec::clear_views();
}

/// The analyses of rows already made in this thread, by model, options and
/// row: a specification's feasibility check (`fdichkspec`, every index),
/// its synthesis (the least order) and the explanation of an infeasible row
/// ask for the same rows; the search runs once. An analysis to every index
/// serves a request for the least order (the design is the least order's
/// either way); one that stopped at the least order serves only that.
mod row_memo {
    use super::{RowAnalysis, RowProblem, Until};
    use std::cell::RefCell;
    use std::rc::Rc;

    type Entry = (u64, bool, Rc<(RowProblem, RowAnalysis)>);
    /// The most analyses kept (a bank's rows and their neighbours).
    const CAPACITY: usize = 64;
    thread_local! {
        static ROWS: RefCell<Vec<Entry>> = const { RefCell::new(Vec::new()) };
    }

    pub(super) fn get(key: u64, until: Until) -> Option<(RowProblem, RowAnalysis)> {
        ROWS.with(|c| {
            c.borrow()
                .iter()
                .find(|(k, all, _)| *k == key && (*all || until == Until::LeastOrder))
                .map(|(_, _, v)| (v.0.clone(), v.1.clone()))
        })
    }

    pub(super) fn clear() {
        ROWS.with(|c| c.borrow_mut().clear());
    }

    pub(super) fn put(key: u64, until: Until, pb: &RowProblem, an: &RowAnalysis) {
        let all = until == Until::AllIndices;
        ROWS.with(|c| {
            let mut c = c.borrow_mut();
            c.retain(|(k, a, _)| !(*k == key && (*a || !all)));
            if c.len() >= CAPACITY {
                c.remove(0);
            }
            c.push((key, all, Rc::new((pb.clone(), an.clone()))));
        });
    }
}

/// The poles a filter of order `k` gets: the requested ones first (a
/// conjugate pair that does not fit becomes its real part), then the
/// design points of the least-order search (`defaults`: real, distinct,
/// spread over the plant's pole frequencies from about 0.6 times its
/// slowest — the filter responds on the plant's own time scales, and its
/// realization stays the well-conditioned one the search built), any of
/// them beyond the stability degree (when given; else beyond the stability
/// margin) moved to the stability degree.
pub fn target_poles(k: usize, defaults: &[f64], opts: &FdiOptions, ts: Option<f64>) -> Vec<C64> {
    let d: Vec<C64> = defaults.iter().map(|&m| C64::real(m)).collect();
    placed_poles(k, &d, opts, ts)
}

/// [`target_poles`] with defaults that may be complex (closed under
/// conjugation: the poles of a combination's own filter).
pub fn placed_poles(k: usize, defaults: &[C64], opts: &FdiOptions, ts: Option<f64>) -> Vec<C64> {
    let discrete = ts.is_some();
    // The poles the filter gets lie within the stability degree when one
    // is given, else within the stability margin; the others go to `sdeg`.
    let sdeg = opts.sdeg.unwrap_or(if discrete { 0.95 } else { -0.05 });
    let region = Region::new(discrete, opts.sdeg.or(opts.smarg));
    let mut out: Vec<C64> = Vec::with_capacity(k);
    // Real poles one by one, a pair (upper member listed, or a lone member)
    // as both members while two places are left, else its real part.
    let take = |out: &mut Vec<C64>, list: &mut dyn Iterator<Item = C64>, project: bool| {
        let mut it = list.peekable();
        let place = |z: C64| {
            if !project || region.contains(z, 0.0) {
                z
            } else {
                region.project(z, sdeg)
            }
        };
        while out.len() < k {
            let Some(z) = it.next() else { break };
            if z.im == 0.0 {
                out.push(place(z));
            } else if z.im > 0.0 || !it.peek().is_some_and(|w| w.re == z.re && w.im == -z.im) {
                // (An upper member, or a lone one: its pair.)
                if out.len() + 2 <= k {
                    let zp = place(C64::new(z.re, z.im.abs()));
                    out.push(zp);
                    out.push(C64::new(zp.re, -zp.im));
                    // Skip the conjugate if it is listed next.
                    if it.peek().is_some_and(|w| w.re == z.re && w.im == -z.im) {
                        it.next();
                    }
                } else {
                    out.push(place(C64::real(z.re)));
                }
            }
        }
    };
    take(&mut out, &mut opts.poles.iter().copied(), false);
    // The requested poles replace the first defaults (real ones first: a
    // pair cut in two by the count is kept whole while it fits).
    let skip = out.len();
    let mut ordered: Vec<C64> = defaults.iter().copied().filter(|z| z.im == 0.0).collect();
    ordered.extend(defaults.iter().copied().filter(|z| z.im != 0.0));
    take(&mut out, &mut ordered.into_iter().skip(skip), true);
    out
}

/// `[G_f G_w; 0 0]`: the channels from every fault and noise input of
/// `sys` to `[y; u]` (from the standard form when the model is proper: a
/// series connection with a stiff descriptor plant has a pencil whose
/// regularity rounding can hide). `Q` times it is the internal form `R`.
pub fn fault_noise_channels(sys: &DescriptorSystem, opts: &FdiOptions) -> DescriptorSystem {
    let [_, _, f, w, _] = group_ranges(&sys.groups);
    let ext = extended(sys);
    let ext_std = crate::numerics::gss2ss(&ext, &opts.tol).unwrap_or(ext);
    let fw: Vec<usize> = f.clone().chain(w.clone()).collect();
    select_inputs(
        &ext_std,
        &fw,
        InputGroups {
            faults: f.len(),
            noise: w.len(),
            ..Default::default()
        },
    )
}

/// A readable list of fault names.
fn names(list: &[String]) -> String {
    list.join(", ")
}

/// Why a row has no filter, in the words of the search's findings: no
/// residual at all, a fault invisible to every decoupled residual, the
/// strong bound below `FDGainTol` (per fault or jointly), a filter lost to
/// rounding, a zero of every fault response at a test frequency, or no
/// combination keeping every fault visible.
fn no_filter_error(
    pb: &RowProblem,
    an: &RowAnalysis,
    fault_names: &[String],
    opts: &FdiOptions,
) -> NumError {
    if pb.q == 0 {
        return NumError::Undefined(
            "no residual exists: the controls, disturbances and decoupled faults use up every measured output (the left nullspace of [G_u G_d; I 0] is empty)".into(),
        );
    }
    let invisible: Vec<String> = an
        .kappa
        .iter()
        .zip(fault_names)
        .filter(|(k, _)| **k < opts.fd_tol)
        .map(|(_, n)| n.clone())
        .collect();
    NumError::Undefined(if !invisible.is_empty() {
        format!(
            "not every fault can be detected while decoupling the controls, disturbances and the faults the row excludes: {} {} invisible to every decoupled residual",
            names(&invisible),
            if invisible.len() == 1 { "is" } else { "are" }
        )
    } else if let Some(bound) = &an.strong_bound {
        let low: Vec<String> = bound
            .iter()
            .zip(fault_names)
            .filter(|(b, _)| **b < opts.fd_gain_tol)
            .map(|(b, n)| format!("{n} (at most {b:.3e})"))
            .collect();
        if low.is_empty() {
            format!(
                "no decoupled residual sees {} together strongly at {:?} rad/s: each alone reaches fd_gain_tol {:e}, no combination reaches it for all",
                names(fault_names),
                opts.fd_freq,
                opts.fd_gain_tol
            )
        } else {
            format!(
                "no decoupled residual sees {} strongly at {:?} rad/s: the largest gain any has there is below fd_gain_tol {:e} (for a residual of unit size on a fault channel of unit size)",
                low.join(", "),
                opts.fd_freq,
                opts.fd_gain_tol
            )
        }
    } else if let Some(loss) = &an.numerically_lost {
        format!(
            "a decoupled residual that sees {} together strongly at {:?} rad/s exists (the largest smallest gain any has there is {:.3} times fd_gain_tol {:e}), but the one of order up to {} that sees them best has coefficients {:.1e} times its gain there (the smallest for that gain) and the others tried lose a fault: rounding leaves such a filter a decoupling leak above the check's 1e-8, so none is emitted (numerically infeasible in double precision; weak detection, or another test frequency, may be met)",
            names(fault_names),
            opts.fd_freq,
            loss.joint,
            opts.fd_gain_tol,
            loss.order,
            loss.coefficient_ratio
        )
    } else if pb.strong.is_some() {
        format!(
            "no decoupled residual sees {} strongly at {:?} rad/s (a zero of every decoupled residual's fault response on a test frequency)",
            names(fault_names),
            opts.fd_freq
        )
    } else {
        "no combination of the decoupling filters keeps every fault visible".into()
    })
}

/// The filter of one row of the model `sys` (whole model, no restriction):
/// the steps of the module docs. Its structure is over every fault of `sys`.
///
/// With a combination `h` (`combine H;`) the design is `h [I, −G_u]` with
/// its own poles ([`super::combination`]) instead of the search's.
fn row_filter(
    sys: &DescriptorSystem,
    row: &[bool],
    opts: &FdiOptions,
    tuning: Option<&super::tuning::TuningSet>,
    combination: Option<&[f64]>,
) -> Result<Filter, NumError> {
    let (pb, an) = analyze_row(sys, row, opts, Until::LeastOrder)?;
    let [_, _, f, w, _] = group_ranges(&sys.groups);
    let fault_names: Vec<String> = f
        .clone()
        .filter(|&j| row[j - f.start])
        .map(|j| sys.input_names[j].clone())
        .collect();
    let combined = match combination {
        Some(h) => Some(combination_design(sys, row.len(), &pb, h, opts)?),
        None => None,
    };
    let Some(design) = combined
        .as_ref()
        .map(|c| c.0.clone())
        .or_else(|| an.design.clone())
    else {
        return Err(no_filter_error(&pb, &an, &fault_names, opts));
    };
    let k = design.space.poles.len();
    let targets = match &combined {
        Some((_, t)) => t.clone(),
        None => target_poles(k, &design.space.poles, opts, pb.ts),
    };
    // `approximate optimal;`: the free combination chosen for the gap — the
    // tuning program over the nominal model alone, whose leakage is then
    // the noise, with each fault's gain at its peak frequency at least 1.
    let gap_set;
    let tuning = match tuning {
        // (A combination leaves nothing free.)
        _ if combined.is_some() => None,
        None if opts.approximate_optimal && !w.is_empty() => {
            gap_set = gap_tuning_set(sys);
            Some(&gap_set)
        }
        t => t,
    };
    // `extra_order = N`: the tuning's space is the decoupling filters of
    // the least order plus N (the search's points extended: the least-order
    // filters are among them), their poles placed as any filter's (the
    // requested ones first, then the design points).
    let least_design = (design.clone(), targets.clone());
    let (design, targets) = match tuning.map_or(0, |t| t.extra_order) {
        n if n > 0 && combined.is_none() => extended_design(&pb, opts, design, targets, n)?,
        _ => (design, targets),
    };
    // Robust tuning of the free combination (between the design and its
    // realization with the placed poles).
    let (design, targets, tune_report) = match tuning {
        // (Not applied: the least-order filter, whatever space was searched.)
        Some(set) => match super::tuning::tune_row(sys, row, &pb, &design, &targets, set) {
            (_, rep) if !rep.applied => (least_design.0, least_design.1, Some(rep)),
            (element, rep) => (
                super::least_order::Design {
                    space: design.space.clone(),
                    element,
                },
                targets,
                Some(rep),
            ),
        },
        None => (design, targets, None),
    };
    let mut q = realized_filter(sys, &pb, &design, &targets)?;
    // R = Q [G_f G_w; 0 0] over every fault and noise input of the model
    // (from the standard form when the model is proper: a series connection
    // with a stiff descriptor plant has a pencil whose regularity rounding
    // can hide).
    if let Some(h) = combination {
        check_combination_structure(&q, sys, row, h, opts)?;
    }
    let ge_fw = fault_noise_channels(sys, opts);
    // Normalization (on the unnormalized filter's responses).
    let row_cols: Vec<usize> = (0..f.len()).filter(|&j| row[j]).collect();
    let (normalization, scale) = normalization(
        &pb,
        &design,
        &targets,
        &super::internal::internal_form(&ge_fw, &q, opts)?,
        &row_cols,
        opts,
    )?;
    q.c = &q.c * scale;
    q.d = &q.d * scale;
    // A realization of balanced sizes (the normalization and the unscaling
    // act on B, C, D only): what the minimality check and every later rank
    // decision see.
    let mut q = crate::numerics::ops::balance_states(&q);
    // The tuned filter's figure, from its realization (checked below).
    let realized = match (tuning, tune_report.as_ref()) {
        (Some(set), Some(rep)) if rep.applied => {
            Some(super::tuning::realized_ratio(&q, sys, row, set, rep))
        }
        _ => None,
    };
    let (mut poles, mut normalization, mut scale) = (targets, normalization, scale);
    // Approximate synthesis: the noise response made co-inner ([`co_inner`]).
    let mut approx = None;
    if opts.approximate && !w.is_empty() {
        if let Some((qa, rep, nw)) = co_inner(&q, &ge_fw, &row_cols, f.len(), w.len(), opts)? {
            q = qa;
            poles = crate::numerics::pencil::system_poles(&q, &opts.tol).finite_eigenvalues;
            normalization = "noise-hinf".into();
            scale /= nw;
            approx = Some(rep);
        }
    }
    let r = super::internal::internal_form(&ge_fw, &q, opts)?;
    let structure = super::spec::filter_weak_structure(&q, sys, opts);
    // The tuned filter as realized must have the figure the program
    // predicted (an independent evaluation of its state-space form); else
    // the untuned filter, with a note.
    if let (Some(realized), Some(rep)) = (realized, tune_report.as_ref()) {
        if let Some(after) = rep.after.as_ref() {
            let tol = super::tuning::TIE_ALLOWANCE * (after.ratio + rep.before.ratio);
            if (realized - after.ratio).abs() > tol || realized.is_nan() {
                // (Untuned: neither the set nor the gap's own program.)
                let untuned = FdiOptions {
                    approximate_optimal: false,
                    ..opts.clone()
                };
                let mut f = row_filter(sys, row, &untuned, None, None)?;
                let mut rep = rep.clone();
                rep.applied = false;
                rep.note = Some(format!(
                    "the realized tuned filter has ratio {realized:.6e}, not the predicted {:.6e}: the untuned least-order filter is kept",
                    after.ratio
                ));
                f.tuning = Some(rep);
                return Ok(f);
            }
        }
    }
    Ok(Filter {
        tuning: tune_report,
        approximate: approx,
        matching: None,
        combination: combination.map(|h| super::combination::CombinationReport {
            row: h.to_vec(),
            order: k,
        }),
        as_noise: Vec::new(),
        order: q.order(),
        least_order: an.least_order.unwrap_or(k),
        poles,
        structure,
        q,
        r,
        analysis: an,
        normalization,
        scale,
    })
}

/// `extra_order = N`: the tuning's space is the decoupling filters of the
/// least order `k` plus `n` (the search's points extended: the least-order
/// filters are among them), their poles placed as any filter's; the
/// untuned least-order filter is the start (its residues stay, those at the
/// extra points are 0: `N/φ_k = N Π(λ − μ_j) / φ_{k+n}`). Without a larger
/// space, the least-order design.
fn extended_design(
    pb: &RowProblem,
    opts: &FdiOptions,
    design: super::least_order::Design,
    targets: Vec<C64>,
    n: usize,
) -> Result<(super::least_order::Design, Vec<C64>), NumError> {
    let k = design.space.poles.len();
    Ok(match search(pb, opts, Until::Order(k + n))?.design {
        Some(mut d)
            if d.space.dim() > design.space.dim()
                && d.space.poles[..k] == design.space.poles[..] =>
        {
            let mut e = design.element.clone();
            e.resize(d.element.len(), 0.0);
            d.element = e;
            let t = target_poles(k + n, &d.space.poles, opts, pb.ts);
            (d, t)
        }
        _ => (design, targets),
    })
}

/// `combine [h];`: the fixed combination's design and its placed poles.
/// (Its G_u and disturbances are the model's: a combination decouples no
/// fault, [`check_combination_structure`] sees which.)
fn combination_design(
    sys: &DescriptorSystem,
    nfaults: usize,
    pb: &RowProblem,
    h: &[f64],
    opts: &FdiOptions,
) -> Result<(super::least_order::Design, Vec<C64>), NumError> {
    let all = vec![true; nfaults];
    let model =
        row_model(sys, &all).ok_or_else(|| NumError::Undefined("the row is empty".into()))?;
    let cmb = super::combination::Combination::new(&model, h, opts)?;
    let (mus, _) = super::combination::points(pb, opts, cmb.order())?;
    let design = cmb.design(&mus, &pb.out_scale)?;
    let targets = placed_poles(cmb.order(), &cmb.poles, opts, pb.ts);
    Ok((design, targets))
}

/// `approximate optimal;`: the tuning program over the nominal model alone
/// (its leakage is then the noise), each fault's gain at its peak
/// frequency at least 1.
fn gap_tuning_set(sys: &DescriptorSystem) -> super::tuning::TuningSet {
    super::tuning::TuningSet {
        set: "the nominal model (approximate optimal: the noise's peak against each fault's)"
            .into(),
        members: vec![("nominal".into(), sys.clone())],
        range: None,
        frequencies: 200,
        weights: vec![1.0; sys.ninputs()],
        peaks: true,
        extra_order: 0,
    }
}

/// The design realized with the placed poles `targets`, reading `[y; u]`
/// as the plant gives them (the problem's output scaling `S` undone: the
/// filter reads `S·[y; u]`), its inputs named.
fn realized_filter(
    sys: &DescriptorSystem,
    pb: &RowProblem,
    design: &super::least_order::Design,
    targets: &[C64],
) -> Result<DescriptorSystem, NumError> {
    let pe = pb.pe();
    let mut q = realize_with_poles(&design.element, &design.space.poles, pe, targets, pb.ts)?;
    for c in 0..pe {
        let sc = pb.out_scale[c];
        for i in 0..q.order() {
            q.b[(i, c)] *= sc;
        }
        q.d[(0, c)] *= sc;
    }
    q.input_names = extended(sys).output_names.clone();
    q.groups = InputGroups {
        controls: pe,
        ..Default::default()
    };
    Ok(q)
}

/// A combination blind to a fault of its row, or seeing one it excludes,
/// is refused (checked before the normalization, which would divide by its
/// zero gain).
fn check_combination_structure(
    q: &DescriptorSystem,
    sys: &DescriptorSystem,
    row: &[bool],
    h: &[f64],
    opts: &FdiOptions,
) -> Result<(), NumError> {
    let [_, _, f, _, _] = group_ranges(&sys.groups);
    let seen = super::spec::filter_weak_structure(q, sys, opts);
    let unseen: Vec<String> = f
        .clone()
        .filter(|&j| row[j - f.start] && !seen[j - f.start])
        .map(|j| sys.input_names[j].clone())
        .collect();
    let seen_excluded: Vec<String> = f
        .clone()
        .filter(|&j| !row[j - f.start] && seen[j - f.start])
        .map(|j| sys.input_names[j].clone())
        .collect();
    let hs = h
        .iter()
        .map(|x| format!("{x}"))
        .collect::<Vec<_>>()
        .join(", ");
    if !unseen.is_empty() {
        return Err(NumError::Undefined(format!(
            "the combination [{hs}] does not see {}",
            names(&unseen)
        )));
    }
    if !seen_excluded.is_empty() {
        return Err(NumError::Undefined(format!(
            "the combination [{hs}] sees {}, which the row excludes (a combination of y − G_u u decouples no fault)",
            names(&seen_excluded)
        )));
    }
    Ok(())
}

/// Approximate synthesis: the noise response made co-inner (maximal
/// fault-to-noise gap), scaled to `‖R_w‖∞ = 1` — each response on the
/// residual's own minimal realization ([`super::internal::internal_form`]:
/// a noise or fault channel through an integrator the filter cancels has no
/// pole there, which the series connection would still carry). The filter,
/// its report (the gap) and the noise norm divided out; `None` when the
/// step does not apply.
fn co_inner(
    q: &DescriptorSystem,
    ge_fw: &DescriptorSystem,
    row_cols: &[usize],
    nf: usize,
    nw_inputs: usize,
    opts: &FdiOptions,
) -> Result<Option<(DescriptorSystem, super::approximate::ApproxReport, f64)>, NumError> {
    let wsel = |g: &DescriptorSystem, cols: &[usize], groups| select_inputs(g, cols, groups);
    let wcols: Vec<usize> = (nf..nf + nw_inputs).collect();
    let ge_w = wsel(ge_fw, &wcols, InputGroups::default());
    let fault_gain = |q: &DescriptorSystem| -> Result<f64, NumError> {
        let mut least = f64::INFINITY;
        for &j in row_cols {
            let col = wsel(ge_fw, &[j], InputGroups::default());
            least = least.min(
                crate::numerics::norms::hinf_norm(
                    &super::internal::internal_form(&col, q, opts)?,
                    None,
                    &opts.tol,
                )?
                .0,
            );
        }
        Ok(least)
    };
    let regularized = matches!(
        opts.nonstandard,
        super::approximate::Nonstandard::Regularize { .. }
            | super::approximate::Nonstandard::WienerHopfRegularize { .. }
    );
    let beta = if regularized {
        fault_gain(q)?
    } else {
        f64::NAN
    };
    if let Some((qa, mut rep)) = super::approximate::whiten(
        q,
        &super::internal::internal_form(&ge_w, q, opts)?,
        opts.nonstandard,
        opts.sdeg,
        beta,
        &opts.tol,
    )? {
        let (nw, _) = crate::numerics::norms::hinf_norm(
            &super::internal::internal_form(&ge_w, &qa, opts)?,
            None,
            &opts.tol,
        )?;
        let mut qa = qa;
        qa.c = &qa.c * (1.0 / nw);
        qa.d = &qa.d * (1.0 / nw);
        let q = crate::numerics::ops::balance_states(&qa);
        rep.gap = fault_gain(&q)?;
        return Ok(Some((q, rep, nw)));
    }
    Ok(None)
}

/// The normalization factor of step 5 of the module docs, computed from the
/// realized filter's internal form `r` (columns `row_cols` are the row's faults).
fn normalization(
    pb: &RowProblem,
    design: &super::least_order::Design,
    targets: &[C64],
    r: &DescriptorSystem,
    row_cols: &[usize],
    opts: &FdiOptions,
) -> Result<(String, f64), NumError> {
    // DC gains through the design's own fault responses (they are exact even
    // where a fault channel has a pole at 0 that the filter cancels), carried
    // to the placed poles by φ_μ(z)/φ_p(z), and unscaled.
    if let Some(sd) = &pb.strong {
        if let Some(l0) = sd.freqs.iter().position(|&w| w == 0.0) {
            let resp = super::least_order::design_strong_responses(pb, design);
            let z = sd.points[l0];
            let phi_mu = design
                .space
                .poles
                .iter()
                .fold(C64::ONE, |a, &m| a * (z - C64::real(m)));
            let phi_p = targets.iter().fold(C64::ONE, |a, &t| a * (z - t));
            let factor = phi_mu / phi_p;
            let unscaled: Vec<f64> = resp[l0]
                .iter()
                .zip(&pb.fault_scale)
                .map(|(&x, &fs)| (x * factor).re / fs)
                .collect();
            let (jmin, _) = unscaled
                .iter()
                .enumerate()
                .fold((0, f64::INFINITY), |acc, (j, &x)| {
                    if x.abs() < acc.1 {
                        (j, x.abs())
                    } else {
                        acc
                    }
                });
            let g = unscaled.get(jmin).copied().unwrap_or(0.0);
            if g.abs() > 0.0 && g.is_finite() {
                return Ok(("dc-gain".into(), 1.0 / g));
            }
        }
    }
    // The smallest over the row's faults of the peak gain on a grid of the
    // design range (a property of the transfer matrix, so the same filter
    // comes out of every realization), two decades beyond it, and ω = 0
    // unless a fault channel has an integrator the filter does not cancel
    // (an unbounded gain there: its peak is then the grid's lowest point).
    let (lo, hi) = pb.range;
    // ω = 0 belongs to the grid when every row fault's DC gain is finite.
    // (The integrators of R counted at the tolerance in force: on its
    // minimal realization a plant integrator that the filter keeps comes out
    // at 1e-13, not 0.)
    let dc = crate::numerics::ops::dc_gain_entries(
        &select_inputs(r, row_cols, InputGroups::default()),
        &opts.tol,
    );
    let finite_dc = (0..dc.ncols()).all(|j| dc[(0, j)].is_finite());
    let mut freqs = if finite_dc { vec![0.0] } else { Vec::new() };
    for k in 0..40 {
        freqs.push(lo * 1e-2 * (1e4 * hi / lo).powf(k as f64 / 39.0));
    }
    if let Some(ts) = pb.ts {
        freqs.retain(|&w| w < std::f64::consts::PI / ts);
    }
    // At ω = 0 the DC gain entries (a pole of the realization at 0 that
    // cancels makes the evaluation there rounding).
    let gain = |j: usize, w: f64| -> f64 {
        if w == 0.0 {
            let k = row_cols.iter().position(|&c| c == j).unwrap_or(0);
            return dc[(0, k)].abs();
        }
        r.eval(frequency_point(w, pb.ts))
            .map_or(0.0, |v| v[0][j].abs())
    };
    let hm = row_cols
        .iter()
        .map(|&j| super::freq::peak(&freqs, |w| gain(j, w)))
        .fold(f64::INFINITY, f64::min);
    if !(hm.is_finite() && hm > 0.0) {
        return Err(NumError::Undefined(format!(
            "the fault-to-residual gain of the designed filter is {} on the frequency grid",
            if hm.is_finite() { "zero" } else { "unbounded" }
        )));
    }
    Ok(("hinf-minus".into(), 1.0 / hm))
}

/// One fault detection filter for the model: every fault detected, the
/// controls and disturbances decoupled (the row of all ones).
pub fn efdsyn(sys: &DescriptorSystem, opts: &FdiOptions) -> Result<Filter, NumError> {
    let mf = sys.groups.faults;
    if mf == 0 {
        return Err(NumError::Undefined(
            "the model has no faults to detect".into(),
        ));
    }
    efdisyn(sys, &[vec![true; mf]], opts)
        .pop()
        .expect("one row")
}

/// A bank of filters, one per row of `spec` (Procedure EFDI with separate
/// designs). Each filter's `structure` is its achieved signature over all
/// faults of `sys`; a row that cannot be met gives an error naming it.
///
/// A row is solved on the part of `sys` its residual can use
/// ([`super::Restriction::for_row`]); the filter is then padded with zero
/// columns for the other outputs and inputs.
pub fn efdisyn(
    sys: &DescriptorSystem,
    spec: &[Vec<bool>],
    opts: &FdiOptions,
) -> Vec<Result<Filter, NumError>> {
    efdisyn_tuned(sys, spec, opts, None)
}

/// [`efdisyn`] with every row's free combination tuned over a model set
/// ([`super::tuning`]).
pub fn efdisyn_tuned(
    sys: &DescriptorSystem,
    spec: &[Vec<bool>],
    opts: &FdiOptions,
    tuning: Option<&super::tuning::TuningSet>,
) -> Vec<Result<Filter, NumError>> {
    let pruner = super::RowPruner::new(sys);
    spec.iter()
        .enumerate()
        .map(|(i, row)| {
            let label = |e: NumError| {
                NumError::Undefined(format!("row {} {}: {e}", i + 1, super::fmt_signature(row)))
            };
            if !row.iter().any(|&b| b) {
                return Err(NumError::Undefined(format!(
                    "row {} of the specification is empty",
                    i + 1
                )));
            }
            if !opts.combination.is_empty() {
                // (On the whole model: the combination reads every output.)
                let h = opts.combination.get(i).ok_or_else(|| {
                    label(NumError::Dimension(format!(
                        "the combination has {} rows for {} residuals",
                        opts.combination.len(),
                        spec.len()
                    )))
                })?;
                return row_filter(sys, row, opts, None, Some(h)).map_err(label);
            }
            // (An exactly infeasible approximate row: its weak form.)
            let solve =
                |s: &DescriptorSystem, r: &[bool], set: Option<&super::tuning::TuningSet>| {
                    match row_filter(s, r, opts, set, None) {
                        Err(e) => weak_row_filter(s, r, opts).unwrap_or(Err(e)),
                        ok => ok,
                    }
                };
            match super::Restriction::for_row(&pruner, row) {
                None => solve(sys, row, tuning).map_err(label),
                Some(rs) => {
                    let part_set = tuning.map(|t| t.restricted(&rs.part));
                    let flt =
                        solve(&rs.sys, &rs.row(sys, row), part_set.as_ref()).map_err(label)?;
                    Ok(embed_filter(sys, &rs, flt))
                }
            }
        })
        .collect()
}

/// A filter designed on the part `rs` of `sys`, as a filter of `sys`: `Q`
/// and `R` padded with zero columns, the structure zero outside the part.
fn embed_filter(sys: &DescriptorSystem, rs: &super::Restriction, flt: Filter) -> Filter {
    let [u, _, f, w, _] = group_ranges(&sys.groups);
    let pe = sys.noutputs() + u.len();
    let names: Vec<String> = extended(sys).output_names;
    let q = super::pad_inputs(
        &flt.q,
        pe,
        &rs.measurement_columns(sys),
        &names,
        InputGroups {
            controls: pe,
            ..Default::default()
        },
    );
    // R's columns: the part's faults then its noise inputs, in the model's order.
    let in_part = |r: &std::ops::Range<usize>| -> Vec<usize> {
        rs.part
            .inputs
            .iter()
            .filter(|j| r.contains(j))
            .map(|j| j - r.start)
            .collect()
    };
    let map: Vec<usize> = in_part(&f)
        .into_iter()
        .chain(in_part(&w).into_iter().map(|k| f.len() + k))
        .collect();
    let rnames: Vec<String> = sys.input_names[f.start..w.end].to_vec();
    let r = super::pad_inputs(
        &flt.r,
        f.len() + w.len(),
        &map,
        &rnames,
        InputGroups {
            faults: f.len(),
            noise: w.len(),
            ..Default::default()
        },
    );
    let mut structure = vec![false; f.len()];
    let positions = rs.fault_positions(sys);
    for (k, &j) in positions.iter().enumerate() {
        structure[j] = flt.structure[k];
    }
    let as_noise = flt.as_noise.iter().map(|&k| positions[k]).collect();
    Filter {
        q,
        r,
        structure,
        as_noise,
        ..flt
    }
}

/// The scalar `m` that best matches `R_f = m M_r` at one point
/// (`m = R_f M_rᴴ / ‖M_r‖²`) and the error `‖R_f − m M_r‖`; `None` where
/// the reference row vanishes or is not finite.
pub(crate) fn match_at(rf: &[C64], mr: &[C64]) -> Option<(C64, f64)> {
    let n2: f64 = mr.iter().map(|x| x.abs().powi(2)).sum();
    if !(n2 > 0.0 && n2.is_finite()) {
        return None;
    }
    let m = rf
        .iter()
        .zip(mr)
        .fold(C64::ZERO, |acc, (&x, &c)| acc + x * C64::new(c.re, -c.im))
        * (1.0 / n2);
    let e2: f64 = rf
        .iter()
        .zip(mr)
        .map(|(&x, &c)| (x - m * c).abs().powi(2))
        .sum();
    Some((m, e2.sqrt()))
}

/// What exact model matching achieved for one residual.
#[derive(Clone, Debug, Serialize)]
pub struct MatchReport {
    /// The residual's row of `M_r`.
    pub reference: Vec<f64>,
    /// `max_ω ‖R_f(jω) − m(jω) M_r,i‖ / max_ω ‖R_f(jω)‖` on the
    /// verification's grid, `m = R_f M_r,iᵀ / ‖M_r,i‖²` (the achieved
    /// diagonal entry of `M`): zero to rounding for an exact match.
    pub error: f64,
    /// `m(0)` and `max_ω |m(jω)|` (approximate matching: both 1, the
    /// updating factor, if any, in `update`).
    pub m_dc: f64,
    pub m_peak: f64,
    /// Approximate matching: the optimum of the program (the H∞ grid's or
    /// the exact H2); `error` is then the norm of `[R_f − M M_r,i, R_w]` of
    /// the realized filter.
    pub grid_gamma: Option<f64>,
    /// Approximate matching: the norm minimized.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub norm: Option<MatchNorm>,
    /// Approximate matching: Varga's updating factor of the row, if any.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub update: Option<UpdateFactor>,
    /// Approximate matching: how the cone program ended when not `Solved`
    /// (`AlmostSolved`: reduced accuracy, the filter kept and its error
    /// measured on its realization).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub solver: Option<String>,
    /// Approximate matching: the space the filter was chosen in.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub basis: Option<String>,
    /// Exact matching: `M = 1` was achieved (`R_f = M_r`), or why not
    /// (the filter keeps its factor `m`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub unit: Option<Result<(), String>>,
    /// Exact matching: `max_ω ‖R_f − M_r‖ / max_ω ‖M_r‖` on the grid (the
    /// error against the reference itself, not against `m M_r`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub reference_error: Option<f64>,
}

/// The norm approximate matching minimizes.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum MatchNorm {
    #[default]
    Hinf,
    H2,
}

/// Varga's updating factor of one row: `m^order`, `m = −σ/(s − σ)`
/// (`(1 − σ)/(z − σ)` in discrete time), `σ = pole`.
#[derive(Clone, Debug, Serialize)]
pub struct UpdateFactor {
    pub order: usize,
    pub pole: f64,
}
