//! The largest strong gain any decoupling filter of a row can have at a
//! test frequency, without a search.
//!
//! Let `(A − λE, [B_g B_f], C, [D_g D_f])` be a realization of the row's
//! `[g, gf]` (what it decouples and what it must see) that is minimal from
//! all its inputs. A residual filter `Q` with `Q·g = 0` is, with the
//! pencil `P(λ) = [A − λE, B_g; C, D_g]`, a rational combination
//! `Q = c(λ)·N_q(λ)` of the rows `[X N_q]` of a minimal polynomial basis `N`
//! of the left nullspace of `P`, and its fault response is
//! `R_f = c·N·[B_f; D_f]` (`X = Q C (λE − A)⁻¹` and `Q g = 0`). At a point
//! `z` where `c` has a pole, its leading coefficient `c₋ₘ` would give a row
//! `c₋ₘ N(z) = [x, 0]` with `x (A − zE) = 0`, `x [B_g B_f] = 0` for a stable
//! `Q` with a finite `R_f(z)` — a mode no input reaches, which a minimal
//! realization has not. So every stable filter has
//! `R_f(z) = c(z)·N(z)·[B_f; D_f]` with `N(z)` in the constant left
//! nullspace of `P(z)`; where `rank P(z)` is the normal rank (no zero of `P`
//! at `z`), `N(z)` spans that nullspace and every direction of it is the
//! value at `z` of a polynomial filter `N/d` with any stable `d`.
//!
//! Hence, with `V` the constant left nullspace of `P(z)` and `v = [x q]`,
//! the largest gain a filter has on fault `j` at `z`, in the unit of the
//! strong test of [`super::least_order`] (a filter of unit size
//! `‖Q(z)‖ = 1` on a fault channel of unit size), is
//! `max_{v ∈ V} |v·[b_j; d_j]| / (‖q‖·t_j)`, `t_j` the channel's typical
//! size at the real test points: a generalized Rayleigh quotient,
//! `√(γᵀ (N_qᴴ N_q)⁺ γ)`, `γ = Nᴴ [b_j; d_j]`. A row whose bound for some
//! fault is below `FDGainTol` has no filter passing the strong test, at any
//! order; a bound above it says only that each fault alone can be seen.
//!
//! (Varga's procedure, book §5.2: `R_f = N [B_f; D_f]` from the pencil's
//! polynomial nullspace; here only its values at the test points are needed.)

use super::row::RowProblem;
use super::FdiOptions;
use crate::numerics::complex::C64;
use crate::numerics::{gminreal, DescriptorSystem, InputGroups};
use faer::Mat;

/// `σ_r(P(z)) / σ₁(P(z))` below this (with `r` the normal rank) may be a
/// zero of the pencil at `z`: the bound is then not decided here.
const RANK_CLEAR: f64 = 1e-9;

/// Directions of `V` whose filter part is below this fraction of their
/// size have `Q(z) = 0` (a filter vanishing at `z`).
const NULL_FILTER: f64 = 1e-12;

/// What the pencil decides about a row's strong test ([`strong_bounds`]).
#[derive(Clone, Debug)]
pub struct StrongBounds {
    /// Per fault of the row, the smallest over the strong test points of
    /// the largest gain a decoupling filter has there (see the module docs).
    pub per_fault: Vec<f64>,
    /// With one strong test point, and that real (`ω = 0`): the largest,
    /// over the decoupling filters, of their smallest gain over the row's
    /// faults there, in units of `FDGainTol` (at least 1: some filter
    /// direction sees every fault with the gain the strong test asks; below
    /// 1: none does, at any order). `None` otherwise.
    pub joint: Option<f64>,
}

impl StrongBounds {
    /// No filter of any order meets the strong test.
    pub fn none_meets(&self, fd_gain_tol: f64) -> bool {
        self.per_fault.iter().any(|&x| x < fd_gain_tol) || self.joint.is_some_and(|j| j < 1.0)
    }
}

/// The bounds of [`StrongBounds`], from one minimal realization and one
/// nullspace per test point; `None` when the row has no strong test points
/// or the bound is not decided (no minimal realization, a possible zero of
/// the pencil on a test point, or a filter vanishing there that sees a
/// fault).
pub fn strong_bounds(pb: &RowProblem, opts: &FdiOptions) -> Option<StrongBounds> {
    let sd = pb.strong.as_ref()?;
    let (min, mg, typical) = joint_realization(pb, opts)?;
    let mut per_fault = vec![f64::INFINITY; typical.len()];
    let mut joint = None;
    for &z in &sd.points {
        let w = whitened_at(&min, mg, pb.q, z, &typical, opts.fd_gain_tol)?;
        for (b, a) in per_fault.iter_mut().zip(&w.a) {
            *b = b.min(a.iter().map(|x| x * x).sum::<f64>().sqrt() * opts.fd_gain_tol);
        }
        if sd.points.len() == 1 && z.im == 0.0 {
            joint = crate::numerics::hull::max_min_abs(&w.a).map(|(v, _)| v);
        }
    }
    Some(StrongBounds { per_fault, joint })
}

/// A minimal realization of the row's `[g, gf]` (`mg` inputs of `g` first)
/// and the fault channels' typical sizes at the real test points.
fn joint_realization(
    pb: &RowProblem,
    opts: &FdiOptions,
) -> Option<(DescriptorSystem, usize, Vec<f64>)> {
    let (g, gf) = (&pb.g, &pb.gf);
    let (mg, mf) = (g.ninputs(), gf.ninputs());
    let joint = DescriptorSystem {
        b: Mat::from_fn(g.order(), mg + mf, |i, c| {
            if c < mg {
                g.b[(i, c)]
            } else {
                gf.b[(i, c - mg)]
            }
        }),
        d: Mat::from_fn(g.noutputs(), mg + mf, |i, c| {
            if c < mg {
                g.d[(i, c)]
            } else {
                gf.d[(i, c - mg)]
            }
        }),
        input_names: (0..mg + mf).map(|i| format!("v{i}")).collect(),
        groups: InputGroups {
            controls: mg,
            faults: mf,
            ..Default::default()
        },
        ..g.clone()
    };
    let min = gminreal(&joint, &opts.tol).ok()?;
    let typical: Vec<f64> = (0..mf).map(|j| pb.typical_size(j)).collect();
    Some((min, mg, typical))
}

/// The fault responses of a space of filters at one point, whitened
/// ([`whiten`]).
pub struct Whitened {
    /// Per fault, `a_j` (see [`whiten`]).
    pub a: Vec<Vec<f64>>,
    /// `c = back·y`: the combination of the space's directions for `y`.
    back: Mat<f64>,
}

impl Whitened {
    /// The combination `c` of the space's directions for a whitened `y`.
    pub fn combination(&self, y: &[f64]) -> Vec<f64> {
        (0..self.back.nrows())
            .map(|i| (0..y.len()).map(|k| self.back[(i, k)] * y[k]).sum())
            .collect()
    }
}

/// With `M` the filters' values `Q(z)` (real form, one column per
/// direction of the space) and `r_j` their responses to fault `j`: `a_j`
/// such that for every combination `c = back·y` (`y = Λ^{1/2} Wᵀ c`,
/// `MᵀM = W Λ Wᵀ`), `‖Q(z)‖ = ‖y‖` and `Re R_fj(z) / unit_j = a_j·y`.
/// `None` when a direction with `Q(z) = 0` sees a fault (an unbounded
/// gain: not decided here).
pub fn whiten(q_values: &Mat<f64>, responses: &[Vec<f64>], unit: &[f64]) -> Option<Whitened> {
    let d = q_values.ncols();
    let gram = Mat::from_fn(d, d, |a, b| {
        (0..q_values.nrows())
            .map(|i| q_values[(i, a)] * q_values[(i, b)])
            .sum::<f64>()
    });
    let (w, lam) = crate::numerics::linalg::left_svd(gram.as_ref());
    let top = lam.first().copied().unwrap_or(0.0).max(f64::MIN_POSITIVE);
    let keep: Vec<usize> = (0..lam.len())
        .filter(|&c| lam[c] > NULL_FILTER * NULL_FILTER * top)
        .collect();
    let mut out = Vec::with_capacity(responses.len());
    for (r, &u) in responses.iter().zip(unit) {
        let rn = r.iter().map(|x| x * x).sum::<f64>().sqrt();
        let mut a = Vec::with_capacity(keep.len());
        for c in 0..lam.len() {
            let proj: f64 = (0..d).map(|k| w[(k, c)] * r[k]).sum();
            if keep.contains(&c) {
                a.push(if u > 0.0 {
                    proj / lam[c].sqrt() / u
                } else {
                    0.0
                });
            } else if proj.abs() > 1e-10 * rn {
                return None;
            }
        }
        out.push(a);
    }
    let back = Mat::from_fn(d, keep.len(), |i, k| w[(i, keep[k])] / lam[keep[k]].sqrt());
    Some(Whitened { a: out, back })
}

/// [`whiten`] on the constant left nullspace `V` of the pencil of the first
/// `mg` inputs of `min` at `z` (expected of dimension `q`), the units
/// `t_j·τ`; `None` when its rank at `z` is not clearly the normal rank. A
/// complex `z` is taken in the real form `[Re P, Im P; −Im P, Re P]` acting
/// on `[Re v, Im v]` (`Re(v·β)` is then the first half's product, and
/// `|v·β|` its largest value over the phases of `v`, which `V` is closed
/// under).
fn whitened_at(
    min: &DescriptorSystem,
    mg: usize,
    q: usize,
    z: C64,
    typical: &[f64],
    tau: f64,
) -> Option<Whitened> {
    let (n, pe) = (min.order(), min.noutputs());
    let mf = min.ninputs() - mg;
    let rows = n + pe;
    let e = min.e_matrix();
    let entry = |i: usize, c: usize| -> C64 {
        if i < n {
            if c < n {
                C64::real(min.a[(i, c)]) - z * C64::real(e[(i, c)])
            } else {
                C64::real(min.b[(i, c - n)])
            }
        } else if c < n {
            C64::real(min.c[(i - n, c)])
        } else {
            C64::real(min.d[(i - n, c - n)])
        }
    };
    let cols = n + mg;
    let k = if z.im != 0.0 { 2 } else { 1 };
    let p = Mat::from_fn(k * rows, k * cols, |i, c| {
        let v = entry(i % rows, c % cols);
        match (i / rows, c / cols) {
            (0, 0) | (1, 1) => v.re,
            (0, 1) => v.im,
            _ => -v.im,
        }
    });
    if rows < q {
        return None;
    }
    let (u, sv) = crate::numerics::linalg::left_svd(p.as_ref());
    let rank = k * (rows - q);
    if rank > sv.len() {
        return None;
    }
    let s1 = sv.first().copied().unwrap_or(0.0);
    if rank > 0 && sv[rank - 1] <= RANK_CLEAR * s1 {
        return None;
    }
    let dim = k * rows - rank;
    let q_values = Mat::from_fn(k * pe, dim, |i, a| {
        let (h, r) = (i / pe, i % pe);
        u[(h * rows + n + r, rank + a)]
    });
    let responses: Vec<Vec<f64>> = (0..mf)
        .map(|j| {
            let beta = |i: usize| {
                if i < n {
                    min.b[(i, mg + j)]
                } else {
                    min.d[(i - n, mg + j)]
                }
            };
            (0..dim)
                .map(|a| (0..rows).map(|i| u[(i, rank + a)] * beta(i)).sum())
                .collect()
        })
        .collect();
    let unit: Vec<f64> = typical.iter().map(|t| t * tau).collect();
    whiten(&q_values, &responses, &unit)
}
