//! The least order of a scalar residual for one row, by construction.
//!
//! For `k = 0, 1, 2, …` the space `V_k` of decoupling filters with poles at
//! `k` design points ([`crate::numerics::annihilator`]) is computed; its
//! dimension grows by the number of left minimal indices `≤ k`, which gives
//! the indices themselves (Varga's `degs`) and `q` (`rdim`). The least order
//! is the first `k` at which some element of `V_k` has the row's structure:
//!
//! * weak: for every fault `j` of the row, `κ_j = max_t ‖P_t g_j(s_t)‖ /
//!   ‖g_j(s_t)‖ ≥ FDtol`, where `P_t` projects onto the values `Q(s_t)` of
//!   the elements of `V_k` at the real test points `s_t` and `g_j` is the
//!   fault's column of `[G_f; 0]` (both in canonical scaling). `κ_j` is the
//!   largest `|Q g_j| / (‖Q‖ ‖g_j‖)` any element achieves, so it does not
//!   depend on a basis; a structural zero leaves `ε`-level residue.
//! * strong at `ω_l`: the elements that cancel the fault channels' poles on
//!   the test frequencies (constraint pieces), and for every fault and test
//!   frequency a structurally nonzero `R_fj(jω_l)` (above [`STRONG_FLOOR`]
//!   of the sizes of the terms that make it up); then the chosen element's
//!   gains at least `FDGainTol` for a filter of unit size (`‖Q(jω)‖ = 1`)
//!   on a fault channel of unit size (in canonical scaling), as the
//!   verification checks.
//!
//! Once `dim V_k − dim V_{k−1} = q` every minimal index is known and larger
//! `k` adds no direction: a row not met then is infeasible.
//!
//! The chosen element (the filter) is canonical: the minimum-norm least
//! squares solution, over an orthonormal basis of `V_k` in the
//! realization-free coordinates `[D_Q, R₁, …]`, of "every normalized fault
//! response at every test point equals 1" — the same filter for every
//! realization of the same transfer matrix. If it loses a fault (a
//! cancellation), deterministic pseudo-random combinations are tried.
//!
//! Design points: `μ_j = −exp(log a + (log b − log a)·v_j)` over
//! `[a, b] = [lo/2, 2·hi]` (the design range), `v_j` the van der Corput
//! sequence shifted by `(√5 − 1)/2` modulo 1 (each prefix spread over the
//! range, none at its middle, the first near the slow end: 0.59·lo for a
//! single point); discrete time `e^{−ω Ts}`. A point within
//! 1% of a pole of what is decoupled (or of a constraint piece), or near a
//! zero (`σ_{p−q}(G(μ)) < 1e-6 σ₁`), is skipped.

use super::row::RowProblem;
use super::FdiOptions;
use crate::numerics::annihilator::resolvent::{HeadRows, PoleData};
use crate::numerics::annihilator::{resolvent, sampled, value_at, Annihilators};
use crate::numerics::complex::C64;
use crate::numerics::error::NumError;
use crate::numerics::region::stable_point;
use faer::Mat;
use serde::Serialize;

/// The structural floor of strong detection: a fault response at a test
/// frequency below this fraction of the sizes of the terms that make it up
/// is a structural zero (rounding leaves `ε`-level residue); above it, the
/// gain is judged against `FDGainTol` on the filter itself, as Varga's
/// `fdisspec` judges it. (Unlike the weak measure, which is the filter
/// space's largest cosine with the fault direction, a genuine strong gain
/// can be a small fraction of a fault channel whose gain at that frequency
/// is large — an actuator channel near an integrator at ω = 0.)
pub const STRONG_FLOOR: f64 = 1e-10;

/// A direction of `V_k` whose decoupling residual at the check points (the
/// singular value of the normalized check conditions) is above this is not
/// an exact annihilator computed with rounding (see [`search`]).
pub const SPURIOUS_FLOOR: f64 = 1e-12;

/// The relative tolerance at which a minimal realization must stay minimal
/// for the staircase's minimal indices to bound the search outright.
pub const ROBUST_MINIMAL_RTOL: f64 = 1e-6;

/// What the search established for a row.
#[derive(Clone, Debug, Serialize)]
pub struct RowAnalysis {
    /// Dimension of the left nullspace (`rdim`): how many independent residuals exist.
    pub q: usize,
    /// The left minimal indices found, ascending (all of them when `complete`).
    pub degrees: Vec<usize>,
    pub complete: bool,
    /// `dim V_k` for `k = 0, 1, …` as computed.
    pub dims: Vec<usize>,
    pub least_order: Option<usize>,
    /// Weak detectability measure per fault of the row at the last `k`
    /// (1 for every fault when [`RowAnalysis::strong_bound`] decided the row
    /// and no space was built: the staircase found each fault visible).
    pub kappa: Vec<f64>,
    /// For strong detection: the smallest structural measure over faults and
    /// frequencies at the last `k`.
    pub strong_kappa: Option<f64>,
    /// The design points used.
    pub points: Vec<f64>,
    /// Whether the dimensions were consistent (`dim V_k − dim V_{k−1}`
    /// nondecreasing and at most `q`); `false` flags doubtful rank decisions.
    pub consistent: bool,
    /// The smallest ratio, over the `k` searched, between the singular value
    /// just above the rank threshold and the one just below (1e300 when
    /// nothing was decided): how clear the rank decisions were.
    pub rank_gap: f64,
    /// When the row was decided infeasible by [`super::strong_bound`]: per
    /// fault, the largest strong gain any decoupling filter has (in the
    /// unit of `FDGainTol`), the search skipped.
    pub strong_bound: Option<Vec<f64>>,
    /// When the row has no filter at any order searched although the
    /// bound says one exists: what the search could not compute
    /// ([`NumericalLoss`]).
    pub numerically_lost: Option<NumericalLoss>,
    #[serde(skip)]
    pub design: Option<Design>,
}

/// A row strong detection makes infeasible *numerically*: the pencil's
/// bound ([`super::strong_bound`]) says a decoupling filter sees every
/// fault of the row jointly with the gain `FDGainTol` asks, but the
/// element of the last filter space (every minimal index reached) that
/// does — the max–min element — has coordinates so much larger than its
/// value at the test frequency that rounding leaves a decoupling leak
/// there above the check's `1e-8` (its coordinates are the filter's size
/// near its poles: such a filter's gain at the test frequency is a
/// near-cancellation of much larger terms).
#[derive(Clone, Debug, Serialize)]
pub struct NumericalLoss {
    /// Per fault of the row, the bound's largest gain (unit of `FDGainTol`).
    pub per_fault: Vec<f64>,
    /// The bound's largest smallest gain over the faults, in units of
    /// `FDGainTol` (at least 1).
    pub joint: f64,
    /// `‖v‖ / ‖Q(z)‖` of the max–min element: its coordinates over its
    /// value at the test point.
    pub coefficient_ratio: f64,
    /// The order of that space.
    pub order: usize,
}

/// The chosen filter of least order before its poles are placed.
#[derive(Clone, Debug)]
pub struct Design {
    pub space: Annihilators,
    /// `[D_Q, R₁, …, R_k]` in the problem's (scaled) coordinates.
    pub element: Vec<f64>,
}

impl RowAnalysis {
    /// Varga's `rdims[i]`: the nullspace dimension when the row is feasible, 0 otherwise.
    pub fn rdim(&self) -> usize {
        if self.least_order.is_some() {
            self.q
        } else {
            0
        }
    }
    /// The analysis of an empty row (nothing to detect, no filter).
    pub fn empty() -> RowAnalysis {
        RowAnalysis {
            q: 0,
            degrees: Vec::new(),
            complete: false,
            dims: Vec::new(),
            least_order: None,
            kappa: Vec::new(),
            strong_kappa: None,
            points: Vec::new(),
            consistent: true,
            rank_gap: 1e300,
            strong_bound: None,
            numerically_lost: None,
            design: None,
        }
    }
    /// `Σ εᵢ`: the order of a minimal basis (Varga's `orders` for the full
    /// nullspace filter), when every index is known.
    pub fn basis_order(&self) -> Option<usize> {
        self.complete.then(|| self.degrees.iter().sum())
    }
}

/// How far to search.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Until {
    /// Stop at the least order.
    LeastOrder,
    /// Continue until every minimal index is known.
    AllIndices,
    /// Continue to `k` design points (past the least order and the
    /// indices): the space `V_k` is returned as the design's space
    /// (approximate model matching optimizes over it).
    Order(usize),
}

use super::row::vdc;

struct Search<'a> {
    pb: &'a RowProblem,
    /// The design points accepted so far.
    poles: Vec<f64>,
    /// The resolvent conditions' data (while the minimal realization serves).
    head: Option<HeadRows>,
    data: Vec<PoleData>,
    /// `gf₀(μ)` per accepted point (strong detection with poles on test points).
    gf0_at: Vec<Mat<f64>>,
    next: usize,
    rtol: f64,
    eq_pieces: Vec<crate::numerics::annihilator::Piece>,
    /// Where points outside the required stability region go.
    slots: Option<RegionSlots>,
}

/// Design points inside the stability region the filter must meet: a
/// point of the sequence outside it (slower than the stability degree) is
/// replaced by the next free slot — first the degree itself (a one-pole
/// filter's pole is the degree, as in Varga's designs), then `ω₀·1.3^j`,
/// `j ≥ 1` (`ω₀` the frequency of the degree) — skipping slots within 5%
/// of a point already taken; a point of the sequence that close to a taken
/// one takes a slot too (nearly equal points make the partial fractions of
/// an element cancel). When the degree itself is refused (a pole or zero
/// of the plant sits there), the point `0.97·ω₀` just outside the region
/// stands for it: the filter gets the degree in its place
/// ([`super::synthesis::target_poles`]), a move by the factor
/// `(λ − μ)/(λ − p)`, within 3% of 1.
///
/// Why: the points are the filter's poles. Points moved to the degree
/// after the search multiply the filter by `Φ = Π (λ − μᵢ)/(λ − pᵢ)`, whose
/// gain at low frequency is `Π |μᵢ/pᵢ|` — 3e-8 for six points of 0.04…4
/// rad/s moved to −5: the element chosen for its fault gains is not the
/// filter emitted, and a filter whose DC gain is 1e-11 of its
/// high-frequency gain keeps the decoupling of an integrator only to 1e-6
/// (two order-9 rows of a 22-state flight model were rejected so). With the
/// points in the region the element is the filter.
#[derive(Clone, Debug)]
struct RegionSlots {
    region: crate::numerics::region::Region,
    /// The degree (where the filter's slowest pole may sit) and its frequency.
    degree: f64,
    w0: f64,
    /// The next slot: −1 the degree, 0 its stand-in, `j ≥ 1` the others.
    next: i32,
    /// Whether a point outside the region may stand for the degree (only
    /// when the degree is the stability degree the poles are moved to).
    stand_in: bool,
    ts: Option<f64>,
}

impl RegionSlots {
    fn new(opts: &FdiOptions, ts: Option<f64>) -> Option<RegionSlots> {
        use crate::numerics::region::{pole_frequency, Region};
        let margin = opts.sdeg.or(opts.smarg)?;
        let region = Region::new(ts.is_some(), Some(margin));
        let w0 = pole_frequency(C64::real(margin), ts);
        (w0.is_finite() && w0 > 0.0).then_some(RegionSlots {
            region,
            degree: margin,
            w0,
            next: -1,
            stand_in: opts.sdeg.is_some(),
            ts,
        })
    }
    fn place(&mut self, mu: f64, taken: &[f64]) -> f64 {
        let near = |x: f64| {
            taken
                .iter()
                .any(|&t| (t - x).abs() <= 0.05 * t.abs().max(x.abs()))
        };
        // The degree was offered and refused: its stand-in next, whatever
        // the sequence offers.
        if self.next == 0 {
            self.next = 1;
            if !taken.contains(&self.degree) {
                let w = if self.stand_in { 0.97 } else { 1.03 } * self.w0;
                return stable_point(w, self.ts);
            }
        }
        if self.region.contains(C64::real(mu), 0.0) && !near(mu) {
            return mu;
        }
        loop {
            let j = self.next;
            self.next += 1;
            let cand = match j {
                -1 => self.degree,
                _ => stable_point(self.w0 * 1.3f64.powi(j), self.ts),
            };
            if !near(cand) || self.next > 64 {
                return cand;
            }
        }
    }
}

impl<'a> Search<'a> {
    fn pieces(&self) -> &[crate::numerics::annihilator::Piece] {
        &self.pb.pieces
    }
    /// The pieces in the coordinates of the equilibrated minimal realization.
    fn eq_pieces(&self) -> &[crate::numerics::annihilator::Piece] {
        &self.eq_pieces
    }

    /// Accept the next design point of the sequence (points on a pole of a
    /// constraint piece are skipped: its resolvent is needed there).
    fn push_point(&mut self) -> Result<(), NumError> {
        let (lo, hi) = self.pb.range;
        let (a, b) = ((lo / 2.0).ln(), (hi * 2.0).ln());
        let mut refused = 0;
        for _ in 0..256 {
            self.next += 1;
            if refused >= 16 {
                // The minimal realization refuses every point (its normal
                // rank disagrees with the samples'): the sampled conditions alone.
                self.head = None;
                self.data.clear();
            }
            // Shifted by an irrational fraction: the middle of a degenerate
            // range is the plant's one pole frequency, and the first point
            // sits near the slow end (it is a one-pole filter's default pole).
            let v = (vdc(self.next) + 0.618_033_988_749_895).fract();
            let w = (a + (b - a) * v).exp();
            let mu = match self.slots.as_mut() {
                Some(slots) => slots.place(stable_point(w, self.pb.ts), &self.poles),
                None => stable_point(w, self.pb.ts),
            };
            // The resolvent conditions need μ away from the poles and zeros
            // of the minimal realization: such a point is skipped.
            let pd = match (&self.head, &self.pb.g_min) {
                (Some(_), Some(gm)) => {
                    match PoleData::new(gm, self.eq_pieces(), self.pb.q, mu, 1e-6) {
                        Some(pd) => Some(pd),
                        None => {
                            refused += 1;
                            continue;
                        }
                    }
                }
                _ => None,
            };
            if let Some(sd) = &self.pb.strong {
                if let Some(g0) = &sd.gf0 {
                    let Some(v) = value_at(g0, mu) else { continue };
                    self.gf0_at.push(v);
                }
            }
            if let Some(pd) = pd {
                self.data.push(pd);
            }
            self.poles.push(mu);
            return Ok(());
        }
        Err(NumError::IllConditioned(
            "no design point away from the poles of the fault channels was found".into(),
        ))
    }

    /// `V_k` by both constructions; the larger space wins (each of its
    /// vectors checked against `g` itself), the resolvent one on a tie (it
    /// is the better conditioned). The sampled one is larger when the
    /// minimal realization kept a spurious mode (its conditions then
    /// over-constrain); the resolvent one when evaluation rounding hid a
    /// null vector from the samples.
    fn space(&self, want: Option<usize>) -> Annihilators {
        let k = self.poles.len();
        let resolvent = match (&self.head, &self.pb.g_min) {
            (Some(head), Some(gm)) if self.data.len() == k => Some(resolvent::space(
                gm,
                head,
                &self.data,
                &self.pb.check,
                self.rtol,
                &self.pb.g_min_out,
                want,
            )),
            _ => None,
        };
        // With the dimension known (a trusted staircase) and met by the
        // resolvent space, the sampled space (at most that dimension: it is
        // forced to it too) would not be taken: not computed.
        if let Some(res) = &resolvent {
            if want.is_some_and(|w| res.dim() == w) {
                return res.clone();
            }
        }
        let jn = 2 * (k + self.pb.g.order() + 4);
        let smp = sampled::space(
            &self.pb.samples,
            jn,
            self.pieces(),
            &self.poles,
            &self.pb.check,
            self.rtol,
            want,
        );
        match resolvent {
            Some(res) if res.dim() >= smp.dim() => res,
            _ => smp,
        }
    }
}

/// `Q(z)` of an element at a real point.
fn q_at(v: &[f64], poles: &[f64], p: usize, x: f64) -> Vec<f64> {
    crate::numerics::annihilator::eval_element(v, poles, p, C64::real(x))
        .iter()
        .map(|z| z.re)
        .collect()
}

fn norm(v: &[f64]) -> f64 {
    v.iter().map(|x| x * x).sum::<f64>().sqrt()
}

/// Weak measure `κ_j` per fault over the space (module docs).
///
/// `rank`: the dimension of the values `Q(s_t)` of the space's elements at
/// a point, when the minimal indices are known — `#{εᵢ ≤ k}`, the number of
/// rows of a minimal basis the space draws on (a minimal basis has full row
/// rank at every point, and the polynomial multiples of a row add no value
/// direction). The projection is onto that many dominant directions: the
/// values of a space of dimension `Σ (k − εᵢ + 1)` span only those, and the
/// others are rounding, whose normalized directions would see anything.
fn weak_kappa(space: &Annihilators, pb: &RowProblem, rank: Option<usize>) -> Vec<f64> {
    let (d, p, mf) = (space.dim(), pb.pe(), pb.nfaults());
    let mut kap = vec![0.0f64; mf];
    for (t, &x) in pb.test_points.iter().enumerate() {
        let y = Mat::from_fn(d, p, |e, c| {
            let v: Vec<f64> = (0..space.basis.nrows())
                .map(|i| space.basis[(i, e)])
                .collect();
            q_at(&v, &space.poles, p, x)[c]
        });
        // Orthonormal basis of the row space of Y.
        let (u, s) = crate::numerics::linalg::left_svd(y.transpose());
        let s1 = s.first().copied().unwrap_or(0.0);
        let mut r = s.iter().filter(|&&v| v > 1e-12 * s1 && v > 0.0).count();
        if let Some(rk) = rank {
            r = r.min(rk);
        }
        let gf = &pb.gf_at[t];
        for j in 0..mf {
            if pb.fault_zero[j] {
                continue;
            }
            let gj: Vec<f64> = (0..p).map(|i| gf[(i, j)]).collect();
            let gn = norm(&gj);
            if gn == 0.0 {
                continue;
            }
            let proj: f64 = (0..r)
                .map(|k| (0..p).map(|i| u[(i, k)] * gj[i]).sum::<f64>().powi(2))
                .sum::<f64>()
                .sqrt();
            kap[j] = kap[j].max(proj / gn);
        }
    }
    kap
}

/// A fault response at a strong test point: its value, the sizes of the
/// terms that make it up (for the structural floor), and the unit of the
/// gain test, `‖Q(z)‖` times the fault channel's typical (canonical) size.
#[derive(Clone, Copy, Debug)]
struct StrongValue {
    val: C64,
    size: f64,
    unit: f64,
}

/// `R_fj(z_l)` for an element at strong test point `l` ([`StrongValue`] per fault).
fn strong_response(
    v: &[f64],
    space_poles: &[f64],
    pb: &RowProblem,
    gf0_at: &[Mat<f64>],
    l: usize,
) -> Vec<StrongValue> {
    let sd = pb.strong.as_ref().expect("strong data");
    let (p, mf) = (pb.pe(), pb.nfaults());
    let z = sd.points[l];
    let qz = crate::numerics::annihilator::eval_element(v, space_poles, p, z);
    let qn = qz.iter().map(|x| x.abs().powi(2)).sum::<f64>().sqrt();
    (0..mf)
        .map(|j| {
            let gr: Vec<C64> = (0..p).map(|i| sd.gfr_at[l][i][j]).collect();
            // The channel's size: at this point, or its typical size at the
            // real test points when it vanishes here (a zero of G_f on the
            // test frequency is a structural zero of every residual).
            let typical = pb.typical_size(j);
            let grn = gr
                .iter()
                .map(|x| x.abs().powi(2))
                .sum::<f64>()
                .sqrt()
                .max(typical);
            let mut val = (0..p).fold(C64::ZERO, |a, i| a + qz[i] * gr[i]);
            let mut size = qn * grn;
            for (i, &mu) in space_poles.iter().enumerate() {
                if let Some(g0) = gf0_at.get(i) {
                    let ri: f64 = (0..p).map(|c| v[(i + 1) * p + c] * g0[(c, j)]).sum();
                    let term = C64::real(ri) / (z - C64::real(mu));
                    val = val + term;
                    size += term.abs();
                }
            }
            StrongValue {
                val,
                size,
                unit: qn * typical,
            }
        })
        .collect()
}

/// The smallest structural strong measure over faults and frequencies.
fn strong_kappa(space: &Annihilators, pb: &RowProblem, gf0_at: &[Mat<f64>]) -> f64 {
    let sd = pb.strong.as_ref().expect("strong data");
    let mf = pb.nfaults();
    let cols = basis_columns(space);
    let mut worst = f64::INFINITY;
    for l in 0..sd.points.len() {
        let resp: Vec<Vec<StrongValue>> = cols
            .iter()
            .map(|v| strong_response(v, &space.poles, pb, gf0_at, l))
            .collect();
        for j in 0..mf {
            let b = resp
                .iter()
                .map(|r| r[j].val.abs().powi(2))
                .sum::<f64>()
                .sqrt();
            let c = resp.iter().map(|r| r[j].size.powi(2)).sum::<f64>().sqrt();
            worst = worst.min(if c > 0.0 { b / c } else { 0.0 });
        }
    }
    if mf == 0 {
        1.0
    } else {
        worst
    }
}

/// The basis of `space`, one element (column) each.
fn basis_columns(space: &Annihilators) -> Vec<Vec<f64>> {
    (0..space.dim())
        .map(|e| {
            (0..space.basis.nrows())
                .map(|i| space.basis[(i, e)])
                .collect()
        })
        .collect()
}

/// The element whose smallest relative fault sensitivity (the weak measure
/// of [`element_kappa`]) is largest, approximately: [`value_weighted`] with
/// every fault's response at every real test point, normalized by the
/// channel's size there, set to the sign of the dominant direction's
/// response, then the targets of the faults seen least raised by the ratio
/// of the largest measure to theirs, five times.
fn balanced_element(space: &Annihilators, pb: &RowProblem) -> Vec<f64> {
    let (d, p, mf) = (space.dim(), pb.pe(), pb.nfaults());
    let cols = basis_columns(space);
    let mut rows: Vec<Vec<f64>> = Vec::new();
    let mut fault_of: Vec<usize> = Vec::new();
    for (t, &x) in pb.test_points.iter().enumerate() {
        let qs: Vec<Vec<f64>> = cols.iter().map(|v| q_at(v, &space.poles, p, x)).collect();
        for j in 0..mf {
            if pb.fault_zero[j] {
                continue;
            }
            let gn = (0..p)
                .map(|i| pb.gf_at[t][(i, j)].powi(2))
                .sum::<f64>()
                .sqrt();
            if gn == 0.0 {
                continue;
            }
            rows.push(
                qs.iter()
                    .map(|q| (0..p).map(|i| q[i] * pb.gf_at[t][(i, j)]).sum::<f64>() / gn)
                    .collect(),
            );
            fault_of.push(j);
        }
    }
    if rows.is_empty() || d == 0 {
        return vec![0.0; d];
    }
    let stacked = Mat::from_fn(rows.len(), d, |i, j| rows[i][j]);
    let (v, _) = crate::numerics::linalg::left_svd(stacked.transpose());
    let v1: Vec<f64> = (0..d).map(|j| v[(j, 0)]).collect();
    let sign: Vec<f64> = rows
        .iter()
        .map(|r| {
            let x: f64 = r.iter().zip(&v1).map(|(a, b)| a * b).sum();
            if x < 0.0 {
                -1.0
            } else {
                1.0
            }
        })
        .collect();
    let mut weight = vec![1.0; mf];
    let mut best: (f64, Vec<f64>) = (f64::NEG_INFINITY, vec![0.0; d]);
    for _ in 0..6 {
        let targets: Vec<f64> = sign
            .iter()
            .zip(&fault_of)
            .map(|(s, &j)| s * weight[j])
            .collect();
        let c = value_weighted(space, pb, &rows, &targets);
        let kap = element_kappa(&space.element(&c), &space.poles, pb);
        let seen: Vec<f64> = (0..mf)
            .filter(|&j| !pb.fault_zero[j])
            .map(|j| kap[j])
            .collect();
        let lo = seen.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = seen.iter().copied().fold(0.0, f64::max);
        if lo > best.0 {
            best = (lo, c);
        }
        if lo.is_nan() || lo <= 0.0 || hi <= 1.5 * lo {
            break;
        }
        for j in 0..mf {
            if !pb.fault_zero[j] && kap[j] > 0.0 {
                weight[j] *= (hi / kap[j]).sqrt();
            }
        }
    }
    best.1
}

/// `argmin ‖W c‖² + δ‖c‖²` subject to `M c = t` (in the least-squares
/// sense): `W` stacks the values `Q(s_t)` of the basis at the real test
/// points (and, for strong detection, at the test frequencies), `δ` a
/// regularization of `10⁻¹⁰` relative (the values of a space of dimension
/// above the value rank do not determine every coordinate).
fn value_weighted(space: &Annihilators, pb: &RowProblem, m: &[Vec<f64>], t: &[f64]) -> Vec<f64> {
    let (d, p) = (space.dim(), pb.pe());
    if m.is_empty() || d == 0 {
        return vec![0.0; d];
    }
    let cols = basis_columns(space);
    let mut w_rows: Vec<Vec<f64>> = Vec::new();
    let mut pts: Vec<C64> = pb.test_points.iter().map(|&x| C64::real(x)).collect();
    if let Some(sd) = &pb.strong {
        pts.extend(sd.points.iter().copied());
    }
    for z in pts {
        let vals: Vec<Vec<C64>> = cols
            .iter()
            .map(|v| crate::numerics::annihilator::eval_element(v, &space.poles, p, z))
            .collect();
        for i in 0..p {
            w_rows.push(vals.iter().map(|q| q[i].re).collect());
            if z.im != 0.0 {
                w_rows.push(vals.iter().map(|q| q[i].im).collect());
            }
        }
    }
    let frob = |rows: &[Vec<f64>]| -> f64 {
        rows.iter()
            .flatten()
            .map(|x| x * x)
            .sum::<f64>()
            .sqrt()
            .max(f64::MIN_POSITIVE)
    };
    let (wn, mn) = (frob(&w_rows), frob(m));
    // The constraints weighted 1e4 above the values, the regularization 1e-5 below.
    let (cw, rw) = (1e4 / mn, 1e-5);
    let nr = m.len() + w_rows.len() + d;
    let a = Mat::from_fn(nr, d, |i, j| {
        if i < m.len() {
            cw * m[i][j]
        } else if i < m.len() + w_rows.len() {
            w_rows[i - m.len()][j] / wn
        } else if i - m.len() - w_rows.len() == j {
            rw
        } else {
            0.0
        }
    });
    let b = Mat::from_fn(nr, 1, |i, _| if i < m.len() { cw * t[i] } else { 0.0 });
    let x = crate::numerics::linalg::lstsq_min_norm(a.as_ref(), b.as_ref(), 1e-14);
    (0..d).map(|j| x[(j, 0)]).collect()
}

/// Minimum-norm least-squares solution of `M c = t` (rows of `M` given).
fn lstsq(m: &[Vec<f64>], t: &[f64], d: usize) -> Vec<f64> {
    if m.is_empty() || d == 0 {
        return vec![0.0; d];
    }
    let a = Mat::from_fn(m.len(), d, |i, j| m[i][j]);
    let b = Mat::from_fn(m.len(), 1, |i, _| t[i]);
    let x = crate::numerics::linalg::lstsq_min_norm(a.as_ref(), b.as_ref(), 1e-10);
    (0..d).map(|j| x[(j, 0)]).collect()
}

/// The space with a basis orthonormal in the coordinates whose rows have
/// unit size over every channel, faults included (`v_e = v / w` per
/// output, `w` = [`RowProblem::element_weight`]), its vectors given in the
/// problem's coordinates: the canonical element (minimum norm) and the
/// fallbacks are chosen in those coordinates, as before the canonical
/// scaling left the faults out of the outputs' sizes (the filter is then
/// Varga's on his examples), while every decision is taken in the
/// problem's unit-invariant coordinates. `None` when the weights are 1.
fn element_basis(space: &Annihilators, w: &[f64]) -> Option<Annihilators> {
    let (len, d) = (space.basis.nrows(), space.dim());
    let p = space.p.max(1);
    if d == 0 || w.iter().all(|&x| x == 1.0) {
        return None;
    }
    let m = Mat::from_fn(len, d, |i, k| space.basis[(i, k)] / w[i % p]);
    let (u, sv) = crate::numerics::linalg::left_svd(m.as_ref());
    let r = sv.iter().filter(|&&x| x > 1e-12 * sv[0]).count();
    if r < d {
        return None;
    }
    let mut out = space.clone();
    out.basis = Mat::from_fn(len, d, |i, k| u[(i, k)] * w[i % p]);
    Some(out)
}

/// The weak measure of one element per fault.
fn element_kappa(v: &[f64], poles: &[f64], pb: &RowProblem) -> Vec<f64> {
    let (p, mf) = (pb.pe(), pb.nfaults());
    let mut kap = vec![0.0f64; mf];
    for (t, &x) in pb.test_points.iter().enumerate() {
        let q = q_at(v, poles, p, x);
        let qn = norm(&q);
        for j in 0..mf {
            if pb.fault_zero[j] {
                continue;
            }
            let gj: Vec<f64> = (0..p).map(|i| pb.gf_at[t][(i, j)]).collect();
            let den = qn * norm(&gj);
            if den > 0.0 {
                let dot: f64 = q.iter().zip(&gj).map(|(a, b)| a * b).sum();
                kap[j] = kap[j].max(dot.abs() / den);
            }
        }
    }
    kap
}

/// How well an element meets the row: the smallest of its weak measures
/// relative to `FDtol` and (strong) of its gains relative to `FDGainTol`;
/// at least 1 when it meets the row.
fn element_score(
    v: &[f64],
    space: &Annihilators,
    pb: &RowProblem,
    gf0_at: &[Mat<f64>],
    opts: &FdiOptions,
) -> f64 {
    let kap = element_kappa(v, &space.poles, pb);
    let mut score = kap
        .iter()
        .fold(f64::INFINITY, |a, &k| a.min(k / opts.fd_tol));
    if let Some(sd) = &pb.strong {
        for r in (0..sd.points.len()).flat_map(|l| strong_response(v, &space.poles, pb, gf0_at, l))
        {
            // Structurally nonzero, and a gain of at least FDGainTol for a
            // filter of unit size on a fault channel of unit size.
            let a = r.val.abs();
            let structural = if r.size > 0.0 { a / r.size } else { 0.0 };
            let gain = if r.unit > 0.0 { a / r.unit } else { 0.0 };
            score = score
                .min(structural / STRONG_FLOOR)
                .min(gain / opts.fd_gain_tol);
        }
    }
    if pb.nfaults() == 0 {
        1.0
    } else {
        score
    }
}

/// The equations of the canonical element from the normalized responses
/// `(Re r_i, Im r_i)` (rows over the basis): `r_i·c = τ_i` with `τ_i` the
/// phase of `r_i·v₁`, `v₁` the dominant direction (top right singular
/// vector of the stacked rows, signed so that its first response of at
/// least half the largest has a positive leading part), rows whose dominant response is below 1e-3 of the
/// largest left out.
fn canonical_targets(resp: &[(Vec<f64>, Vec<f64>)], d: usize) -> (Vec<Vec<f64>>, Vec<f64>) {
    if resp.is_empty() || d == 0 {
        return (Vec::new(), Vec::new());
    }
    let stacked = Mat::from_fn(2 * resp.len(), d, |i, j| {
        let (re, im) = &resp[i / 2];
        if i % 2 == 0 {
            re[j]
        } else {
            im[j]
        }
    });
    let (v, _) = crate::numerics::linalg::left_svd(stacked.transpose());
    let v1: Vec<f64> = (0..d).map(|j| v[(j, 0)]).collect();
    let dot = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(x, y)| x * y).sum::<f64>();
    let rho: Vec<C64> = resp
        .iter()
        .map(|(re, im)| C64::new(dot(re, &v1), dot(im, &v1)))
        .collect();
    let top = rho.iter().map(|z| z.abs()).fold(0.0, f64::max);
    // The sign: the first clearly present response (at least half the
    // largest; with one basis vector they are all equal), its larger part
    // positive.
    let first = rho
        .iter()
        .find(|z| z.abs() >= 0.5 * top)
        .copied()
        .unwrap_or(C64::ONE);
    let lead = if first.re.abs() >= first.im.abs() {
        first.re
    } else {
        first.im
    };
    let sign = if lead < 0.0 { -1.0 } else { 1.0 };
    let mut rows = Vec::new();
    let mut targets = Vec::new();
    for ((re, im), z) in resp.iter().zip(&rho) {
        let a = z.abs();
        if a < 1e-3 * top || a == 0.0 {
            continue;
        }
        let tau = *z * (sign / a);
        rows.push(re.clone());
        targets.push(tau.re);
        if im.iter().any(|&x| x != 0.0) || tau.im != 0.0 {
            rows.push(im.clone());
            targets.push(tau.im);
        }
    }
    (rows, targets)
}

/// The canonical element of the space (module docs), or `None` when no
/// candidate meets the row.
fn select(
    space: &Annihilators,
    pb: &RowProblem,
    gf0_at: &[Mat<f64>],
    opts: &FdiOptions,
) -> Option<Vec<f64>> {
    let reweighted = element_basis(space, &pb.element_weight);
    let space = reweighted.as_ref().unwrap_or(space);
    let d = space.dim();
    let (p, mf) = (pb.pe(), pb.nfaults());
    let cols = basis_columns(space);
    // The normalized responses (fault j at point t, one complex row over the
    // basis each), then the targets: the phases of the responses of the
    // dominant direction (the top right singular vector of the stacked
    // responses, its sign fixed by its largest response), so that the least
    // squares solution cannot cancel itself through responses of opposite
    // signs; responses of the dominant direction below 1e-3 of its largest
    // are left free.
    let mut resp_rows: Vec<(Vec<f64>, Vec<f64>)> = Vec::new();
    let mut push = |re: Vec<f64>, im: Vec<f64>| {
        let n = (norm(&re).powi(2) + norm(&im).powi(2)).sqrt();
        if n > 0.0 {
            resp_rows.push((
                re.iter().map(|x| x / n).collect(),
                im.iter().map(|x| x / n).collect(),
            ));
        }
    };
    match &pb.strong {
        None => {
            for (t, &x) in pb.test_points.iter().enumerate() {
                let qs: Vec<Vec<f64>> = cols.iter().map(|v| q_at(v, &space.poles, p, x)).collect();
                for j in 0..mf {
                    let r: Vec<f64> = qs
                        .iter()
                        .map(|q| (0..p).map(|i| q[i] * pb.gf_at[t][(i, j)]).sum())
                        .collect();
                    push(r, vec![0.0; d]);
                }
            }
        }
        Some(sd) => {
            for l in 0..sd.points.len() {
                let resp: Vec<Vec<StrongValue>> = cols
                    .iter()
                    .map(|v| strong_response(v, &space.poles, pb, gf0_at, l))
                    .collect();
                for j in 0..mf {
                    push(
                        resp.iter().map(|r| r[j].val.re).collect(),
                        resp.iter().map(|r| r[j].val.im).collect(),
                    );
                }
            }
        }
    }
    let (rows, targets) = canonical_targets(&resp_rows, d);
    // The candidates that are properties of the space (the same element
    // from every basis of it, so from every realization of the plant):
    // the least-squares solution, then the same responses with the
    // filter's size measured by its values at the points rather than by its
    // coordinates — every response at its target while the values are as
    // small as they can be, the largest relative sensitivity (the measure
    // the row is judged by). Where the faults are seen only by a direction
    // of small values (a high-degree basis row beside low-degree ones that
    // see none of them), the coordinate-minimal combination is mostly
    // low-degree rows and sees them below FDtol.
    let canonical = [lstsq(&rows, &targets, d), balanced_element(space, pb)];
    // The first that meets the row with margin (every measure at least
    // `HEALTHY` times its threshold) is taken; otherwise the better of the
    // two that meet it (a filter that sees a fault only at its threshold is
    // a poor residual where a better one exists).
    let mut best: Option<(f64, Vec<f64>)> = None;
    for c in &canonical {
        if norm(c) == 0.0 {
            continue;
        }
        let v = snapped(space.element(c));
        let sc = element_score(&v, space, pb, gf0_at, opts);
        if sc >= HEALTHY {
            return Some(signed(v, space, pb));
        }
        if sc >= 1.0 && best.as_ref().is_none_or(|b| sc > b.0) {
            best = Some((sc, v));
        }
    }
    if let Some((_, v)) = best {
        return Some(signed(v, space, pb));
    }
    // Neither meets the row. With one real strong test point, the element
    // whose smallest gain there is the largest any element has
    // ([`super::strong_bound`]'s max–min): the strong test can be met
    // jointly exactly when that one meets it.
    // Where that one sees a fault only weakly below `FDtol` at the real test
    // points, the same element mixed with the canonical candidates (the
    // mixture closest to the max–min one that meets the row).
    if let Some(m) = max_min_element(space, pb, gf0_at, opts) {
        let mn = norm(&m);
        let mut mixes = vec![m.clone()];
        // (In a space of one direction every mixture is the element again.)
        for c in canonical
            .iter()
            .filter(|c| space.dim() > 1 && norm(c) > 0.0)
        {
            let e = snapped(space.element(c));
            let f = mn / norm(&e).max(f64::MIN_POSITIVE);
            for t in [0.01, 0.03, 0.1, 0.3, 1.0, 3.0] {
                for sgn in [1.0, -1.0] {
                    mixes.push(m.iter().zip(&e).map(|(a, b)| a + sgn * t * f * b).collect());
                }
            }
        }
        for v in mixes {
            // (A mixture that cancels, or a combination with large
            // coefficients, leaves rounding that need not decouple: each
            // candidate is checked as the space's directions were.)
            if norm(&v) >= 1e-3 * mn
                && element_score(&v, space, pb, gf0_at, opts) >= 1.0
                && crate::numerics::annihilator::decouples(&v, &space.poles, pb.pe(), &pb.check)
            {
                return Some(signed(v, space, pb));
            }
        }
    }
    // Deterministic pseudo-random combinations (a fixed linear
    // congruential sequence), the first that does.
    let mut state: u64 = 0x9e37_79b9_7f4a_7c15;
    for _ in 0..8 {
        let c: Vec<f64> = (0..d)
            .map(|_| {
                state = state
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                ((state >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
            })
            .collect();
        let v = snapped(space.element(&c));
        if element_score(&v, space, pb, gf0_at, opts) >= 1.0 {
            return Some(signed(v, space, pb));
        }
    }
    None
}

/// The element of `space` maximizing its smallest strong gain (in units of
/// `FDGainTol`) over the row's faults at the single real strong test
/// point; `None` otherwise or when the gains are unbounded there.
fn max_min_element(
    space: &Annihilators,
    pb: &RowProblem,
    gf0_at: &[Mat<f64>],
    opts: &FdiOptions,
) -> Option<Vec<f64>> {
    let sd = pb.strong.as_ref()?;
    let [z] = sd.points[..] else { return None };
    if z.im != 0.0 || space.dim() == 0 {
        return None;
    }
    let p = pb.pe();
    let cols = basis_columns(space);
    let q_values = Mat::from_fn(p, cols.len(), |i, c| {
        crate::numerics::annihilator::eval_element(&cols[c], &space.poles, p, z)[i].re
    });
    let resp: Vec<Vec<StrongValue>> = cols
        .iter()
        .map(|v| strong_response(v, &space.poles, pb, gf0_at, 0))
        .collect();
    let mf = pb.nfaults();
    let responses: Vec<Vec<f64>> = (0..mf)
        .map(|j| resp.iter().map(|r| r[j].val.re).collect())
        .collect();
    let unit: Vec<f64> = (0..mf)
        .map(|j| pb.typical_size(j) * opts.fd_gain_tol)
        .collect();
    let w = super::strong_bound::whiten(&q_values, &responses, &unit)?;
    let (_, y) = crate::numerics::hull::max_min_abs(&w.a)?;
    let c = w.combination(&y);
    Some(snapped(space.element(&c)))
}

/// The element with its sign fixed by the transfer function: the first
/// fault response (test points in order, faults in order) of at least
/// `1e-2` of the largest is positive. (The sign of an element is otherwise
/// the sign of a basis, which another realization of the plant may flip;
/// positive column scalings keep the sign of every response, so which one
/// is the largest is not asked.)
fn signed(mut v: Vec<f64>, space: &Annihilators, pb: &RowProblem) -> Vec<f64> {
    let p = pb.pe();
    let mut resp = Vec::new();
    for (t, &x) in pb.test_points.iter().enumerate() {
        let Some(gf) = pb.gf_at.get(t) else { continue };
        let q = q_at(&v, &space.poles, p, x);
        for j in 0..gf.ncols() {
            resp.push((0..p).map(|i| q[i] * gf[(i, j)]).sum::<f64>());
        }
    }
    let top = resp.iter().fold(0.0f64, |a, r| a.max(r.abs()));
    if resp
        .iter()
        .find(|r| r.abs() >= 1e-2 * top)
        .is_some_and(|&r| r < 0.0)
    {
        for x in &mut v {
            *x = -*x;
        }
    }
    v
}

/// An element with its coordinates below `1e-14` of the largest set to
/// zero: the rounding of a change of basis in what is exactly zero (an
/// output the filter does not read; verification checks the part of the
/// model a filter reads, found from its exact zeros).
fn snapped(mut v: Vec<f64>) -> Vec<f64> {
    let top = v.iter().fold(0.0f64, |a, x| a.max(x.abs()));
    for x in &mut v {
        if x.abs() <= 1e-14 * top {
            *x = 0.0;
        }
    }
    v
}

/// A candidate element whose every measure is this many times its
/// threshold is taken at once ([`select`]).
pub const HEALTHY: f64 = 100.0;

/// The search of the module docs.
pub fn search(pb: &RowProblem, opts: &FdiOptions, until: Until) -> Result<RowAnalysis, NumError> {
    search_with(pb, opts, until, true)
}

/// [`search`] without the strong bound's shortcut: every space built up to
/// the last minimal index (for checks of the shortcut).
pub fn search_exhaustive(
    pb: &RowProblem,
    opts: &FdiOptions,
    until: Until,
) -> Result<RowAnalysis, NumError> {
    search_with(pb, opts, until, false)
}

/// The search of the module docs, with or without the strong bound's
/// shortcut. (Long, about 240 lines, on purpose: one loop over the degree
/// `k` whose steps — the point, the space cut to the staircase's
/// dimension, the consistency of the growth, the weak and strong tests,
/// the choice — share the space and the bound, and read in the order the
/// module docs state them.)
fn search_with(
    pb: &RowProblem,
    opts: &FdiOptions,
    until: Until,
    shortcut: bool,
) -> Result<RowAnalysis, NumError> {
    let rtol = opts.tol.rtol.unwrap_or(super::FDI_RTOL);
    let pieces = &pb.pieces;
    // The pieces' outputs in the coordinates of the equilibrated minimal realization.
    let eq_pieces: Vec<crate::numerics::annihilator::Piece> = pieces
        .iter()
        .map(|pc| {
            let mut pc = pc.clone();
            for i in 0..pc.c.nrows() {
                let f = pb.g_min_out.get(i).copied().unwrap_or(1.0);
                for j in 0..pc.c.ncols() {
                    pc.c[(i, j)] *= f;
                }
            }
            pc
        })
        .collect();
    let head = pb
        .g_min
        .as_ref()
        .map(|gm| HeadRows::new(gm, &eq_pieces, rtol, opts.tol.atol_abcd));
    let mut s = Search {
        pb,
        poles: Vec::new(),
        head,
        data: Vec::new(),
        gf0_at: Vec::new(),
        next: 0,
        rtol,
        eq_pieces,
        slots: RegionSlots::new(opts, pb.ts),
    };
    let extra: usize = pieces.iter().map(|p| p.a.nrows()).sum();
    let kmax = match until {
        Until::Order(k) => k,
        _ => pb.g.order() + extra + 1,
    };
    // The left minimal indices by the staircase of the system pencil of a
    // minimal realization, equilibrated ([`super::row::left_minimal_indices`];
    // Varga's `glnull` degrees), give `dim V_k` for every k: directions
    // beyond it are near-decouplers let in by rounding (a dense 32-state
    // plant has filters of order 15 that decouple to 1e-9 where the least
    // exact order is 29), and the space is cut to it. The same staircase on
    // `[g, g_j]` gives the least degree at which each fault becomes visible
    // ([`super::row::visibility_degree`]): no space of lower degree is asked
    // to see it, whatever its computed values suggest.
    let structure = super::row::left_minimal_indices(&pb.g, Some(pb.q), opts);
    // Without a structure that passes (a realization whose staircase is
    // inconsistent at every tolerance), the indices of the minimal
    // realization at the tolerance in force bound the spaces only where the
    // directions cut decouple worse than `SPURIOUS_FLOOR`.
    let bound: Option<(Vec<usize>, bool)> = match &structure {
        Some((ix, _)) => Some((ix.clone(), true)),
        None => pb.g_min.as_ref().and_then(|gm| {
            let (eq, _) = crate::numerics::ops::equilibrate_pencil(gm);
            let ix = crate::numerics::pencil::system_zeros(&eq, &opts.tol).left_indices;
            (ix.len() == pb.q).then_some((ix, false))
        }),
    };
    let visible_from: Option<Vec<Option<usize>>> = structure.as_ref().map(|(ix, rt)| {
        (0..pb.nfaults())
            .map(|j| {
                if pb.fault_zero[j] {
                    return None;
                }
                super::row::left_minimal_indices_at(&pb.with_fault(j), opts, *rt)
                    .and_then(|ixj| super::row::visibility_degree(ix, &ixj))
            })
            .collect()
    });
    let mut out = RowAnalysis {
        q: pb.q,
        degrees: Vec::new(),
        complete: false,
        dims: Vec::new(),
        least_order: None,
        kappa: vec![0.0; pb.nfaults()],
        strong_kappa: None,
        points: Vec::new(),
        consistent: true,
        rank_gap: 1e300,
        strong_bound: None,
        numerically_lost: None,
        design: None,
    };
    // (Kept for the report of a row the search then does not meet.)
    let mut early_bounds = None;
    // Strong detection no filter can meet, at any order: the bound of
    // [`super::strong_bound`] below `FDGainTol` for a fault the staircase
    // sees (weakly) — the row is infeasible with the indices the staircase
    // gives, and no space need be built.
    if let (true, Some((ix, _)), Some(vis), false, Until::AllIndices | Until::LeastOrder) =
        (shortcut, &structure, &visible_from, opts.approximate, until)
    {
        if vis.iter().all(|v| v.is_some()) {
            early_bounds = super::strong_bound::strong_bounds(pb, opts);
            let bounds = early_bounds
                .clone()
                .filter(|b| b.none_meets(opts.fd_gain_tol));
            if let Some(bounds) = bounds {
                let top = ix.iter().copied().max().unwrap_or(0);
                out.degrees = ix.clone();
                out.complete = true;
                out.dims = (0..=top).map(|k| super::row::space_dim(ix, k)).collect();
                // (Seen weakly, by the staircase.)
                out.kappa = vec![1.0; pb.nfaults()];
                out.strong_bound = Some(bounds.per_fault);
                return Ok(out);
            }
        }
    }
    let mut prev_count = 0usize;
    let mut last_space: Option<Annihilators> = None;
    for k in 0..=kmax {
        if k > 0 {
            s.push_point()?;
        }
        // With the minimal indices known and no constraint pieces, the
        // space has exactly their dimension: its smallest singular
        // directions, whatever a threshold says (a null vector of a badly
        // scaled problem can sit above it).
        let want = bound
            .as_ref()
            .filter(|(_, trusted)| *trusted && pb.pieces.is_empty())
            .map(|(ix, _)| super::row::space_dim(ix, k));
        let mut space = s.space(want);
        if let Some((ix, trusted)) = &bound {
            let allowed: usize = ix.iter().filter(|&&e| e <= k).map(|&e| k - e + 1).sum();
            let floor = if *trusted { 0.0 } else { SPURIOUS_FLOOR };
            if let Some(cut) =
                crate::numerics::annihilator::best_subspace(&space, allowed, floor, &pb.check)
            {
                space = cut;
            }
        }
        let dim = space.dim();
        let count = dim - out.dims.last().copied().unwrap_or(0).min(dim);
        if k > 0 && (count < prev_count || count > pb.q || dim < out.dims[k - 1]) {
            out.consistent = false;
        }
        // At most `q` indices: a larger count is a doubtful rank decision
        // (flagged above), not more minimal indices than the space has.
        out.degrees.extend(std::iter::repeat_n(
            k,
            count.min(pb.q).saturating_sub(prev_count),
        ));
        prev_count = count.min(pb.q).max(prev_count);
        out.dims.push(dim);
        if space.rank > 0 && space.rank < space.sigma.len() {
            let above = space.sigma[space.rank - 1];
            let below = space.sigma[space.rank].max(space.threshold);
            out.rank_gap = out.rank_gap.min(above / below.max(f64::MIN_POSITIVE));
        }
        if dim > 0 && out.least_order.is_none() {
            let value_rank = bound
                .as_ref()
                .filter(|(_, trusted)| *trusted)
                .map(|(ix, _)| ix.iter().filter(|&&e| e <= k).count());
            out.kappa = weak_kappa(&space, pb, value_rank);
            // A fault counts as seen at degree k only where the staircase
            // says some filter of that degree sees it.
            if let Some(vis) = &visible_from {
                for (kap, v) in out.kappa.iter_mut().zip(vis) {
                    if v.is_none_or(|d| d > k) {
                        *kap = kap.min(0.0);
                    }
                }
            }
            let weak_ok = out.kappa.iter().all(|&x| x >= opts.fd_tol);
            let strong_ok = match &pb.strong {
                None => true,
                Some(_) => {
                    let sk = strong_kappa(&space, pb, &s.gf0_at);
                    out.strong_kappa = Some(sk);
                    sk >= STRONG_FLOOR
                }
            };
            if weak_ok && strong_ok {
                if let Some(el) = select(&space, pb, &s.gf0_at, opts) {
                    out.least_order = Some(k);
                    out.design = Some(Design {
                        space: space.clone(),
                        element: el,
                    });
                }
            }
        }
        let saturated = count >= pb.q;
        if saturated {
            out.complete = true;
            if out.least_order.is_none() && pb.strong.is_some() {
                last_space = Some(space.clone());
            }
        }
        if let Until::Order(kk) = until {
            if k == kk {
                // (The element is the space's first direction: the caller
                // chooses its own combination.)
                out.design = (dim > 0).then(|| Design {
                    element: (0..space.basis.nrows())
                        .map(|i| space.basis[(i, 0)])
                        .collect(),
                    space: space.clone(),
                });
                break;
            }
            continue;
        }
        if saturated || (out.least_order.is_some() && until == Until::LeastOrder) {
            break;
        }
    }
    // The minimal indices are those of `[G_u G_d G_f₀; I 0 0]`: with
    // constraint pieces (poles the filter must cancel) the spaces' growth
    // counts the constrained dimensions instead, so a trusted staircase's
    // indices are reported (the least order stays the constrained one).
    if let (false, Some((ix, true))) = (pb.pieces.is_empty(), &bound) {
        out.degrees = ix.clone();
        out.complete = true;
    }
    out.points = s.poles.clone();
    let weak_ok = out.kappa.iter().all(|&x| x >= opts.fd_tol);
    if let (None, Some(space), false, true) =
        (out.least_order, &last_space, opts.approximate, weak_ok)
    {
        if let Some(b) = early_bounds {
            out.numerically_lost = numerical_loss(b, space, pb, &s.gf0_at, opts);
        }
    }
    Ok(out)
}

/// [`NumericalLoss`] for a row the search did not meet on its last
/// space, when the bound `b` says a filter exists (and the weak test
/// passed: only the strong test's element is lost).
fn numerical_loss(
    b: super::strong_bound::StrongBounds,
    space: &Annihilators,
    pb: &RowProblem,
    gf0_at: &[Mat<f64>],
    opts: &FdiOptions,
) -> Option<NumericalLoss> {
    let joint = b.joint?;
    if b.none_meets(opts.fd_gain_tol) {
        return None;
    }
    let z = pb.strong.as_ref()?.points.first().copied()?;
    let m = max_min_element(space, pb, gf0_at, opts)?;
    let qz = crate::numerics::annihilator::eval_element(&m, &space.poles, pb.pe(), z);
    let qn = qz.iter().map(|x| x.abs().powi(2)).sum::<f64>().sqrt();
    (qn > 0.0).then(|| NumericalLoss {
        per_fault: b.per_fault,
        joint,
        coefficient_ratio: norm(&m) / qn,
        order: space.poles.len(),
    })
}

/// The values `gf₀(μᵢ)` a design needs for strong responses (recomputed for its points).
pub fn gf0_values(pb: &RowProblem, poles: &[f64]) -> Vec<Mat<f64>> {
    match pb.strong.as_ref().and_then(|s| s.gf0.as_ref()) {
        None => Vec::new(),
        Some(g0) => poles.iter().filter_map(|&mu| value_at(g0, mu)).collect(),
    }
}

/// The fault responses of a design's element at the strong test points
/// (`[l][j]`), for normalization.
pub fn design_strong_responses(pb: &RowProblem, design: &Design) -> Vec<Vec<C64>> {
    let g0 = gf0_values(pb, &design.space.poles);
    match &pb.strong {
        None => Vec::new(),
        Some(sd) => (0..sd.points.len())
            .map(|l| {
                strong_response(&design.element, &design.space.poles, pb, &g0, l)
                    .into_iter()
                    .map(|x| x.val)
                    .collect()
            })
            .collect(),
    }
}
