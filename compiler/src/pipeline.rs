//! The FDI pipeline, from a specification to its outcome: lowering,
//! linearization at the operating point, the synthesis model, optional model
//! reduction, the requested signatures' feasibility, the bank's synthesis and
//! the verification of every filter. One entry point ([`run`]) used by the
//! CLI, the tests, the benches, code generation and the runtime.

use crate::fdi::genspec::{fdichkspec, fdigenspec};
use crate::fdi::oracle;
use crate::fdi::verify::{verify, verify_reduced, Check};
use crate::fdi::{fmt_signature, FdiOptions};
use crate::fdispec::{lower_spec, synthesis_model, FdiProblem, ReduceReq, SignatureReq};
use crate::numerics::complex::C64;
use crate::numerics::ops::dc_gain_entries;
use crate::numerics::reduction::{balanced_truncation, OrderChoice};
use crate::numerics::DescriptorSystem;
use fdic_grammar::Diagnostic;
use serde::Serialize;

/// One requested row: feasibility and the least order (Varga's `rdims`,
/// `orders`, `leastorders`), from the analysis alone.
#[derive(Clone, Serialize)]
pub struct RowFeasibility {
    pub signature: String,
    pub feasible: bool,
    /// Dimension of the left nullspace of `[G_u G_d G_f0; I 0 0]`: how many
    /// independent residuals decouple what the row must not see.
    pub nullspace_dim: usize,
    /// The left minimal indices (degrees of a minimal polynomial basis).
    pub degrees: Vec<usize>,
    /// Their sum: the order of a filter built from the whole basis.
    pub basis_order: Option<usize>,
    pub least_order: Option<usize>,
    /// The search's dimensions grew inconsistently (`dim V_k − dim V_{k−1}`
    /// decreasing or above the nullspace dimension): a rank decision near
    /// its threshold, the indices and least order are doubtful.
    #[serde(skip_serializing_if = "std::ops::Not::not")]
    pub doubtful: bool,
    /// Why an infeasible row is infeasible, and the nearest rows that are not.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub infeasibility: Option<Infeasibility>,
    /// The independent oracle's verdict (`fdic analyze --certify`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub certificate: Option<Certificate>,
}

/// An infeasible row: the faults it decouples (they act as disturbances
/// there, beside the model's disturbances and known inputs), and the
/// nearest feasible signatures (fewest entries changed, at most
/// [`NEAREST_SEARCH`] changed).
#[derive(Clone, Serialize)]
pub struct Infeasibility {
    pub decoupled_faults: Vec<String>,
    pub disturbances: Vec<String>,
    pub nearest: Vec<String>,
    /// The number of entries the nearest rows change (none found within the search: 0).
    pub distance: usize,
    /// Approximate synthesis: the excluded faults that, treated as noise,
    /// make the row feasible (weak isolation), when some do.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub weak: Option<Vec<String>>,
    /// Strong detection decided without a search: per fault of the row, the
    /// largest gain any decoupling residual has at the test frequencies (in
    /// the unit of `fd_gain_tol`: a residual of unit size on a fault
    /// channel of unit size); a fault below `fd_gain_tol` is why.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub strong_gains: Option<Vec<FaultGain>>,
    /// Infeasible numerically, not in exact arithmetic: the bound says a
    /// residual sees every fault jointly with the gain asked, but each
    /// such filter found is too ill-conditioned to decouple to the check's
    /// accuracy ([`crate::fdi::least_order::NumericalLoss`]).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub numerical: Option<NumericalInfeasibility>,
}

/// See [`Infeasibility::numerical`].
#[derive(Clone, Debug, Serialize)]
pub struct NumericalInfeasibility {
    /// Per fault of the row, the largest strong gain any decoupling
    /// residual has (unit of `fd_gain_tol`).
    pub strong_gains: Vec<FaultGain>,
    /// The largest smallest gain over the row's faults, in units of `fd_gain_tol` (≥ 1).
    pub joint_gain: f64,
    /// The best such filter's coefficients over its gain at the test frequency.
    pub coefficient_ratio: f64,
    /// The order of the filters searched.
    pub order: usize,
}

/// A fault and a gain.
#[derive(Clone, Debug, Serialize)]
pub struct FaultGain {
    pub fault: String,
    pub gain: f64,
}

/// How many entries of an infeasible row the nearest-signature search changes at most.
pub const NEAREST_SEARCH: usize = 2;
/// The most candidate rows checked at one distance (many faults: distance 1 only).
pub const MAX_NEAREST_CANDIDATES: usize = 200;

/// The rows within Hamming distance `NEAREST_SEARCH` of `row` (not all
/// zero), nearest first, checked with `fdichkspec`; those feasible at the
/// first distance that has any.
fn explain_infeasible(
    sys: &DescriptorSystem,
    row: &[bool],
    opts: &FdiOptions,
    strong_bound: Option<&Vec<f64>>,
    lost: Option<&crate::fdi::least_order::NumericalLoss>,
) -> Infeasibility {
    let faults = group_names(sys, 2);
    let seen: Vec<&String> = (0..row.len())
        .filter(|&j| row[j])
        .map(|j| &faults[j])
        .collect();
    let strong_gains = strong_bound.filter(|b| b.len() == seen.len()).map(|b| {
        seen.iter()
            .zip(b)
            .map(|(f, &gain)| FaultGain {
                fault: (*f).clone(),
                gain,
            })
            .collect()
    });
    let numerical =
        lost.filter(|l| l.per_fault.len() == seen.len())
            .map(|l| NumericalInfeasibility {
                strong_gains: seen
                    .iter()
                    .zip(&l.per_fault)
                    .map(|(f, &gain)| FaultGain {
                        fault: (*f).clone(),
                        gain,
                    })
                    .collect(),
                joint_gain: l.joint,
                coefficient_ratio: l.coefficient_ratio,
                order: l.order,
            });
    let decoupled_faults = (0..row.len())
        .filter(|&j| !row[j])
        .map(|j| faults[j].clone())
        .collect();
    let n = row.len();
    let mut nearest = Vec::new();
    let mut distance = 0;
    for d in 1..=NEAREST_SEARCH.min(n) {
        let mut candidates: Vec<Vec<bool>> = Vec::new();
        let mut flip = |idx: &[usize]| {
            let mut c = row.to_vec();
            for &i in idx {
                c[i] = !c[i];
            }
            if c.iter().any(|&x| x) {
                candidates.push(c);
            }
        };
        if d == 1 {
            (0..n).for_each(|i| flip(&[i]));
        } else if n * (n - 1) / 2 <= MAX_NEAREST_CANDIDATES {
            for i in 0..n {
                for j in i + 1..n {
                    flip(&[i, j]);
                }
            }
        }
        if let Ok(res) = fdichkspec(sys, &candidates, opts) {
            nearest = candidates
                .iter()
                .zip(&res)
                .filter(|(_, a)| a.least_order.is_some())
                .map(|(c, _)| fmt_signature(c))
                .collect();
        }
        if !nearest.is_empty() {
            distance = d;
            break;
        }
    }
    let weak = crate::fdi::synthesis::weak_noise_faults(sys, row, opts)
        .map(|moved| moved.iter().map(|&j| faults[j].clone()).collect());
    Infeasibility {
        decoupled_faults,
        disturbances: group_names(sys, 1),
        nearest,
        distance,
        weak,
        strong_gains,
        numerical,
    }
}

/// The least order of a row by the independent oracle (monomial
/// coefficients of polynomial annihilators, degree by degree, decided at
/// sampled points; no realization, no nullspace basis), and whether it
/// agrees with the analysis.
#[derive(Clone, Serialize)]
pub struct Certificate {
    pub least_order: Option<usize>,
    pub nullspace_dim: usize,
    pub degrees: Vec<usize>,
    /// The oracle could decide: its rank decisions a factor 1e3 or more
    /// from their threshold, its detection decisions a factor 10 from
    /// `FDtol` (a disagreement is an error only then).
    pub conclusive: bool,
    /// The smallest ratio between a rank threshold and the nearest singular value.
    #[serde(serialize_with = "crate::numerics::inspect::serialize_number")]
    pub rank_margin: f64,
    /// How far its detection decisions were from `FDtol` (a ratio).
    #[serde(serialize_with = "crate::numerics::inspect::serialize_number")]
    pub detect_margin: f64,
    pub agrees: bool,
    /// Why the row is outside what the oracle decides, when it is.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub outside: Option<String>,
}

/// A row's outcome: a filter that passed verification, one that failed it
/// (`error` lists the failed checks), a row the analysis found infeasible
/// (`error` says why), or a numerical failure of the synthesis.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum RowStatus {
    Verified,
    Rejected,
    Infeasible,
    Failed,
}

impl RowStatus {
    pub fn as_str(self) -> &'static str {
        match self {
            RowStatus::Verified => "verified",
            RowStatus::Rejected => "rejected",
            RowStatus::Infeasible => "infeasible",
            RowStatus::Failed => "failed",
        }
    }
}

impl std::fmt::Display for RowStatus {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

/// One filter of the bank, or why there is none.
#[derive(Clone, Serialize)]
pub struct FilterReport {
    pub row: usize,
    pub signature: String,
    pub status: RowStatus,
    pub error: Option<String>,
    pub order: Option<usize>,
    pub least_order: Option<usize>,
    pub poles: Vec<C64>,
    /// DC gain from each fault to the residual, per entry (`"inf"`,
    /// `"-inf"` in JSON where it diverges).
    #[serde(serialize_with = "crate::numerics::inspect::serialize_gains")]
    pub dc_gains: Option<Vec<f64>>,
    pub normalization: Option<String>,
    pub checks: Vec<Check>,
    #[serde(serialize_with = "crate::numerics::inspect::serialize_opt_number")]
    pub sensitivity_condition: Option<f64>,
    #[serde(serialize_with = "crate::numerics::inspect::serialize_opt_number")]
    pub fault_to_noise_gap: Option<f64>,
    /// Peak gain `max_ω |R_fj(jω)|` of each fault's channel to the residual
    /// (the H∞ norm sampled on the verification's grid).
    #[serde(serialize_with = "crate::numerics::inspect::serialize_gains")]
    pub fault_gains: Option<Vec<f64>>,
    /// What a designer should know although the filter verified: a fault
    /// of the row with (near) zero DC gain (the residual is blind to a
    /// bias of it), a filter pole far slower than the plant.
    pub warnings: Vec<String>,
    /// The robust tuning of the free combination (`tune over SET`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub tuning: Option<crate::fdi::tuning::TuneReport>,
    /// The approximate step (`approximate;`): the gap with `‖R_w‖∞ = 1`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub approximate: Option<crate::fdi::approximate::ApproxReport>,
    /// Exact model matching (`match M_r;`): the achieved entry of `M`, the matching error.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub matching: Option<crate::fdi::synthesis::MatchReport>,
    /// `combine H;`: the residual's row `h` of `h (y − G_u u)`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub combination: Option<crate::fdi::combination::CombinationReport>,
    #[serde(skip)]
    pub q: Option<DescriptorSystem>,
    /// The internal form `R = Q [G_f G_w; 0 0]` of the verified filter
    /// (every fault, then every noise input), on its minimal realization.
    #[serde(skip)]
    pub r: Option<DescriptorSystem>,
}

#[derive(Clone, Serialize)]
pub struct Reduction {
    pub from_order: usize,
    pub to_order: usize,
    #[serde(serialize_with = "crate::numerics::inspect::serialize_number")]
    pub error_bound: f64,
    /// Hankel singular values of the stable part.
    pub hankel_singular_values: Vec<f64>,
    /// Unstable and marginal poles are kept whole (not truncated).
    pub unstable_kept: usize,
}

#[derive(Clone, Serialize)]
pub struct AnalysisReport {
    pub schema: &'static str,
    pub spec: String,
    pub doc: Option<String>,
    pub model: String,
    pub operating_point: String,
    /// The inputs and outputs at the operating point (a trim's solved
    /// inputs among them), in their declared units.
    pub point_inputs: Vec<PointValue>,
    pub point_outputs: Vec<PointValue>,
    /// The unit of every measured output, known input, disturbance, fault
    /// and noise input of the synthesis model; the report's numbers (DC
    /// and peak gains, filters) are in SI.
    pub units: Vec<SignalUnit>,
    /// Whether the gains and filters are in the declared units
    /// ([`AnalysisReport::to_declared_units`]) instead of SI.
    pub declared_units: bool,
    pub tolerances: String,
    pub options: FdiOptions,
    /// The synthesis model's descriptor order (dynamic states plus
    /// algebraic variables), and `rank E`, its dynamic states.
    pub states: usize,
    pub dynamic_states: usize,
    pub measured: Vec<String>,
    pub known: Vec<String>,
    pub disturbances: Vec<String>,
    pub faults: Vec<String>,
    pub noise: Vec<String>,
    pub reduction: Option<Reduction>,
    /// Seconds per sample of the bank (`sample_time`, or the discrete
    /// model's); `None` for a continuous bank.
    pub sample_time: Option<f64>,
    /// How the bank gets to discrete time (`None` for a continuous bank).
    pub discretization: Option<String>,
    pub detection: String,
    pub achievable: Vec<String>,
    /// Why the achievable signatures are not listed (too many, or the analysis failed).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub achievable_note: Option<String>,
    /// `signature check`: the rows were analysed, no filter synthesized.
    pub check: bool,
    pub requested: Vec<RowFeasibility>,
    pub bank: Vec<FilterReport>,
    /// What the verified filters achieve together.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub isolability: Option<Isolability>,
}

/// The bank's isolation properties, from its verified filters: the achieved
/// signature matrix (weak, and strong when strong detection was asked;
/// verification makes both equal the requested rows), which faults it
/// detects, which pairs of faults it tells apart (their columns differ),
/// and per residual and fault the channel's peak gain.
#[derive(Clone, Serialize)]
pub struct Isolability {
    pub faults: Vec<String>,
    /// `r<row>` for each verified filter.
    pub residuals: Vec<String>,
    pub weak: Vec<Vec<bool>>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub strong: Option<Vec<Vec<bool>>>,
    pub detectable: Vec<bool>,
    /// `isolable[i][j]`: faults i and j fire different residuals (i ≠ j).
    pub isolable: Vec<Vec<bool>>,
    /// `gains[r][j]`: peak `|R_fj(jω)|` of residual r.
    pub gains: Vec<Vec<f64>>,
}

/// `g · diag(sc)`: input column `j` of `B` and `D` times `sc[j]` (a system
/// reading values in units `sc[j]` times its own).
pub fn scale_input_columns(g: &mut DescriptorSystem, sc: &[f64]) {
    for (j, &k) in sc.iter().enumerate().take(g.b.ncols()) {
        for i in 0..g.b.nrows() {
            g.b[(i, j)] *= k;
        }
        for i in 0..g.d.nrows() {
            g.d[(i, j)] *= k;
        }
    }
}

impl AnalysisReport {
    /// SI value of one declared unit of signal `name` (1 when unknown).
    pub fn scale_of(&self, name: &str) -> f64 {
        self.units
            .iter()
            .find(|u| u.name == name)
            .map_or(1.0, |u| u.scale)
    }

    /// The gains and filters in the model's declared units: a filter reads
    /// `y`, `u` as declared (`Q·diag(scale)`: its input columns scaled), a
    /// DC or peak gain is per declared unit of the fault (`× scale_f`), and
    /// `R = Q [G; I 0]` per declared unit of each fault and noise input.
    /// The residuals themselves are unchanged.
    pub fn to_declared_units(&mut self) {
        if self.declared_units {
            return;
        }
        self.declared_units = true;
        let fscale: Vec<f64> = self.faults.iter().map(|f| self.scale_of(f)).collect();
        let qscale: Vec<f64> = self
            .measured
            .iter()
            .chain(&self.known)
            .map(|n| self.scale_of(n))
            .collect();
        let units = self.units.clone();
        let scale_of = |n: &str| units.iter().find(|u| u.name == n).map_or(1.0, |u| u.scale);
        for f in &mut self.bank {
            if let Some(g) = &mut f.dc_gains {
                g.iter_mut().zip(&fscale).for_each(|(x, k)| *x *= k);
            }
            if let Some(g) = &mut f.fault_gains {
                g.iter_mut().zip(&fscale).for_each(|(x, k)| *x *= k);
            }
            if let Some(q) = &mut f.q {
                scale_input_columns(q, &qscale);
            }
            if let Some(r) = &mut f.r {
                let sc: Vec<f64> = r.input_names.iter().map(|n| scale_of(n)).collect();
                scale_input_columns(r, &sc);
            }
        }
        if let Some(iso) = &mut self.isolability {
            for row in &mut iso.gains {
                row.iter_mut().zip(&fscale).for_each(|(x, k)| *x *= k);
            }
        }
    }

    /// One line naming the units of the numbers of the report.
    pub fn units_line(&self) -> String {
        let d = self.declared_units;
        if self.units.iter().all(|u| u.declared.is_none()) {
            return "units: none declared in the model (gains and filters are in its numbers as written)".into();
        }
        let list: Vec<String> = self.units.iter().map(|u| u.text(d)).collect();
        format!(
            "units: {} ({}); DC and peak gains are residual per {} unit of the fault, filters read {} values{}",
            if d { "as declared" } else { "SI" },
            list.join(", "),
            if d { "declared" } else { "SI" },
            if d { "declared" } else { "SI" },
            if d { "" } else { " (`--units declared` for the model's units)" }
        )
    }
}

fn isolability(
    faults: &[String],
    rows: &[Vec<bool>],
    bank: &[FilterReport],
    strong: bool,
) -> Option<Isolability> {
    let verified: Vec<(usize, &FilterReport)> = bank
        .iter()
        .enumerate()
        .filter(|(_, f)| f.status == RowStatus::Verified)
        .collect();
    if verified.is_empty() {
        return None;
    }
    let weak: Vec<Vec<bool>> = verified.iter().map(|(i, _)| rows[*i].clone()).collect();
    let mf = faults.len();
    let column = |j: usize| weak.iter().map(|r| r[j]).collect::<Vec<bool>>();
    Some(Isolability {
        faults: faults.to_vec(),
        residuals: verified
            .iter()
            .map(|(_, f)| format!("r{}", f.row))
            .collect(),
        strong: strong.then(|| weak.clone()),
        detectable: (0..mf).map(|j| column(j).iter().any(|&x| x)).collect(),
        isolable: (0..mf)
            .map(|i| (0..mf).map(|j| i != j && column(i) != column(j)).collect())
            .collect(),
        gains: verified
            .iter()
            .map(|(_, f)| f.fault_gains.clone().unwrap_or_else(|| vec![0.0; mf]))
            .collect(),
        weak,
    })
}

/// A signal's value at the operating point, in its declared unit.
#[derive(Clone, Serialize)]
pub struct PointValue {
    pub name: String,
    #[serde(serialize_with = "crate::numerics::inspect::serialize_number")]
    pub value: f64,
    pub unit: Option<String>,
}

/// The unit of a signal of the synthesis model: as declared, its SI
/// form, and `value_SI = value_declared · scale`. Every number of a report,
/// a filter or a DC gain is in SI unless an output says otherwise.
#[derive(Clone, Debug, Serialize)]
pub struct SignalUnit {
    pub name: String,
    /// As declared in the model (`None`: none declared).
    pub declared: Option<String>,
    /// The SI unit of its dimension (`1` for dimensionless, `None`: unknown).
    pub si: Option<String>,
    #[serde(serialize_with = "crate::numerics::inspect::serialize_number")]
    pub scale: f64,
}

impl SignalUnit {
    pub fn of(s: &crate::model::Signal) -> SignalUnit {
        SignalUnit {
            name: s.name.clone(),
            declared: s.unit.clone(),
            si: crate::units::si_text(s.unit.as_deref(), s.scale, s.dim),
            scale: s.scale,
        }
    }
    /// `name [unit]` in SI or as declared.
    pub fn text(&self, declared: bool) -> String {
        let u = if declared {
            self.declared.clone().or_else(|| self.si.clone())
        } else {
            self.si.clone()
        };
        match u {
            Some(u) => format!("{} [{u}]", self.name),
            None => self.name.clone(),
        }
    }
}

impl PointValue {
    pub fn of(s: &crate::model::Signal, si: f64) -> PointValue {
        PointValue {
            name: s.name.clone(),
            value: si / s.scale,
            unit: s.unit.clone(),
        }
    }
    pub fn text(&self) -> String {
        let v = format!("{:.6}", self.value);
        let v = v.trim_end_matches('0').trim_end_matches('.');
        let v = if v == "-0" { "0" } else { v };
        match &self.unit {
            Some(u) => format!("{} = {v} [{u}]", self.name),
            None => format!("{} = {v}", self.name),
        }
    }
}

/// What `fdic analyze` computes beyond the specification's own request.
#[derive(Clone, Copy, Debug, Default)]
pub struct AnalyzeOptions {
    /// Check every requested row with the independent oracle.
    pub certify: bool,
    /// List the achievable signatures even when the signature is not
    /// `achievable` (they cost a search over subsets of the faults).
    pub achievable: bool,
}

/// A DC gain below this fraction of the same fault's peak gain over the
/// band of the filter's and the plant's dynamics is a blind spot.
pub const BLIND_DC_RATIO: f64 = 1e-6;
/// A filter pole slower than this fraction of the plant's slowest nonzero
/// pole is flagged.
pub const SLOW_POLE_RATIO: f64 = 1e-2;

/// The warnings of [`FilterReport::warnings`].
fn filter_warnings(
    sys: &DescriptorSystem,
    row: &[bool],
    gains: &[f64],
    rf: &DescriptorSystem,
    poles: &[C64],
    plant_poles: &[C64],
) -> Vec<String> {
    let mut out = Vec::new();
    let faults = &sys.input_names[sys.groups.ranges()[2].1.clone()];
    let seen: Vec<usize> = (0..row.len()).filter(|&j| row[j]).collect();
    // Each fault against its own peak gain (a comparison with the other
    // faults' gains would depend on their units) over the band of the
    // dynamics: three decades below the slowest and one above the fastest
    // pole of the filter and the plant (an improper or high-pass channel
    // grows beyond it without bound).
    let mags: Vec<f64> = poles
        .iter()
        .chain(plant_poles)
        .map(|z| match sys.ts {
            // |ln z| / T: the continuous pole a discrete one samples.
            Some(t) => (z.abs().ln().powi(2) + z.im.atan2(z.re).powi(2)).sqrt() / t,
            None => z.abs(),
        })
        .filter(|&x| x.is_finite() && x > 0.0)
        .collect();
    let hi = 10.0 * mags.iter().copied().fold(1.0, f64::max);
    let lo = 1e-3 * mags.iter().copied().fold(hi / 10.0, f64::min);
    let mut band: Vec<f64> = (0..60)
        .map(|k| lo * (hi / lo).powf(f64::from(k) / 59.0))
        .collect();
    if let Some(t) = sys.ts {
        band.retain(|&w| w < std::f64::consts::PI / t);
    }
    let peaks: Vec<f64> = (0..rf.ninputs())
        .map(|j| {
            band.iter()
                .filter_map(|&w| {
                    rf.eval(crate::numerics::region::frequency_point(w, sys.ts))
                        .map(|v| v[0][j].abs())
                })
                .filter(|x| x.is_finite())
                .fold(0.0, f64::max)
        })
        .collect();
    for &j in &seen {
        let g = gains[j].abs();
        let top = peaks.get(j).copied().unwrap_or(0.0);
        if g.is_finite() && (top == 0.0 || g <= BLIND_DC_RATIO * top) {
            out.push(format!(
                "DC gain {:.1e} to `{}`: the residual is blind to a constant bias of this fault (it sees only its changes)",
                gains[j], faults[j]
            ));
        }
    }
    let discrete = sys.ts.is_some();
    let speed = |z: &C64| {
        if discrete {
            (1.0 - z.abs()).abs()
        } else {
            z.abs()
        }
    };
    let slowest = plant_poles
        .iter()
        .map(speed)
        .filter(|&x| x > 1e-9)
        .fold(f64::INFINITY, f64::min);
    if slowest.is_finite() {
        for p in poles {
            if speed(p) < SLOW_POLE_RATIO * slowest {
                out.push(format!(
                    "filter pole {} is over 100 times slower than the plant's slowest pole ({:.3e}): the residual responds late",
                    fmt_pole_short(*p),
                    slowest
                ));
            }
        }
    }
    out
}

pub(crate) use crate::fdi::fmt_pole_short;

/// A number for people: integers as integers, moderate values with four
/// significant digits, the rest in scientific notation; `inf`, `-inf`.
pub fn fmt_num(x: f64) -> String {
    if !x.is_finite() {
        return if x.is_nan() {
            "nan".into()
        } else if x > 0.0 {
            "inf".into()
        } else {
            "-inf".into()
        };
    }
    let a = x.abs();
    if x == x.round() && a < 1e6 {
        format!("{x:.0}")
    } else if (1e-3..1e4).contains(&a) {
        let digits = (3 - a.log10().floor() as i32).max(0) as usize;
        let t = format!("{x:.digits$}");
        let t = if t.contains('.') {
            t.trim_end_matches('0').trim_end_matches('.').to_string()
        } else {
            t
        };
        t
    } else {
        format!("{x:.1e}")
    }
}

fn group_names(s: &DescriptorSystem, g: usize) -> Vec<String> {
    s.input_names[s.groups.ranges()[g].1.clone()].to_vec()
}

/// Why a specification produced no outcome at all (and why a
/// [`crate::session::Session`] query has no answer).
#[derive(Clone, Debug)]
pub enum PipelineError {
    /// The source is wrong: diagnostics with spans into it.
    Diagnostics(Vec<Diagnostic>),
    /// A numerical stage failed (reduction, analysis, feasibility check).
    Failed(String),
}

impl std::fmt::Display for PipelineError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            PipelineError::Diagnostics(ds) => {
                let msgs: Vec<&str> = ds.iter().map(|d| d.message.as_str()).collect();
                write!(f, "{}", msgs.join("; "))
            }
            PipelineError::Failed(m) => f.write_str(m),
        }
    }
}

/// Everything one run of a specification produced: the report, and what a
/// filter bank needs beside it (the synthesis model the filters were
/// verified against, and the operating point the linearization used).
#[derive(Clone)]
pub struct Outcome {
    pub report: AnalysisReport,
    pub problem: FdiProblem,
    /// The synthesis model (reduced, when the specification reduces).
    pub system: DescriptorSystem,
    /// The lowered model's signals at the operating point, in SI units:
    /// every model input with its value, every model output with its value.
    pub inputs: Vec<(crate::model::Signal, f64)>,
    pub outputs: Vec<(crate::model::Signal, f64)>,
    /// The signature rows, as requested (resolved for `identity` and `achievable`).
    pub rows: Vec<Vec<bool>>,
    /// The model as written, with the reduction's error bound, when the
    /// filters were designed on a reduction of it.
    pub unreduced: Option<(DescriptorSystem, f64)>,
    /// The specification's source text (for provenance).
    pub spec_source: String,
}

/// The rows of a dynamic reference `match BLOCK;`: the block lowered and
/// linearized, one system per output, its inputs the model's faults.
fn reference_rows(
    file: &fdic_grammar::ast::File,
    b: &fdic_grammar::ast::Ident,
    mf: usize,
) -> Result<Vec<DescriptorSystem>, PipelineError> {
    use fdic_grammar::{Code, Diagnostic};
    use PipelineError::Diagnostics;
    let bad = |msg: String, hint: &str| {
        Diagnostics(vec![
            Diagnostic::error(Code::BadSpecification, b.span, msg).hint(hint)
        ])
    };
    let mut m = crate::lower(file, &b.name).map_err(Diagnostics)?;
    let lin = crate::linearize(&mut m, None).map_err(|d| Diagnostics(vec![d]))?;
    let g = lin.system;
    if g.ninputs() != mf {
        return Err(bad(
            format!(
                "the reference `{}` has {} inputs for {mf} faults",
                b.name,
                g.ninputs()
            ),
            "one input per fault, in the order of `faults`",
        ));
    }
    if g.ts.is_some() {
        return Err(bad(
            format!("the reference `{}` is discrete-time", b.name),
            "give a continuous-time reference",
        ));
    }
    Ok((0..g.noutputs())
        .map(|i| crate::fdi::select_outputs(&g, &[i]))
        .collect())
}

/// `g` sampled with a zero-order hold at `ts`, names and groups kept.
fn zoh_sampled(
    g: &DescriptorSystem,
    ts: f64,
    tol: &crate::numerics::Tolerances,
) -> Result<DescriptorSystem, crate::numerics::error::NumError> {
    crate::numerics::discretize::c2d(g, ts, crate::numerics::discretize::Method::Zoh, tol).map(
        |mut d| {
            d.input_names = g.input_names.clone();
            d.output_names = g.output_names.clone();
            d.groups = g.groups;
            d
        },
    )
}

/// The members of the specification's model set, each lowered with its
/// parameters, linearized at the specification's operating point (a trim is
/// solved again for the member) and cut to the synthesis model's inputs and
/// outputs (`unreduced`: the model before a reduction — members are never
/// reduced, the tuning sees the plant as written); weights per input.
fn tuning_set(
    file: &fdic_grammar::ast::File,
    p: &FdiProblem,
    t: &crate::fdispec::TuneReq,
    nominal: &crate::model::FlatModel,
    sys: &DescriptorSystem,
    unreduced: Option<&DescriptorSystem>,
) -> Result<crate::fdi::tuning::TuningSet, PipelineError> {
    use fdic_grammar::{Code, Diagnostic};
    use PipelineError::{Diagnostics, Failed};
    let set = file.modelset(&t.set.name).ok_or_else(|| {
        let names: Vec<&str> = file.modelsets.iter().map(|s| s.name.name.as_str()).collect();
        Diagnostics(vec![Diagnostic::error(
            Code::UnknownName,
            t.set.span,
            format!("no model set named `{}`", t.set.name),
        )
        .suggest(
            &t.set.name,
            names.iter().copied(),
            Some(if names.is_empty() {
                "define one: `modelset NAME for MODEL { uncertain k = relative(0.9, 1.1); samples 20; }`".into()
            } else {
                format!("the file defines: {}", names.join(", "))
            }),
        )])
    })?;
    if set.model.name != p.model {
        return Err(Diagnostics(vec![Diagnostic::error(
            Code::BadModelSet,
            t.set.span,
            format!(
                "model set `{}` is a set of `{}`, the specification is for `{}`",
                set.name.name, set.model.name, p.model
            ),
        )
        .related(set.model.span, "the set's model")
        .hint("tune over a set of the specification's own model")]));
    }
    let plan =
        crate::modelset::lower_modelset(file, &set.name.name, nominal).map_err(Diagnostics)?;
    // Weights per input of the synthesis model, units checked.
    let mut weights = vec![1.0; sys.ninputs()];
    for (name, v, dim) in &p.weights {
        let Some(j) = sys.input_names.iter().position(|n| *n == name.name) else {
            return Err(Diagnostics(vec![Diagnostic::error(
                Code::UnknownName,
                name.span,
                format!(
                    "`{}` is not an input of specification `{}`",
                    name.name, p.name
                ),
            )
            .suggest(
                &name.name,
                sys.input_names.iter().map(String::as_str),
                Some(format!("inputs: {}", sys.input_names.join(", "))),
            )]));
        };
        if let (Some(d), Some(inp)) = (
            dim,
            nominal.inputs.iter().find(|i| i.signal.name == name.name),
        ) {
            if let Some(want) = inp.signal.dim {
                if *d != want {
                    return Err(Diagnostics(vec![Diagnostic::error(
                        Code::UnitMismatch,
                        name.span,
                        format!("`{}` is in `{want}`, its weight in `{d}`", name.name),
                    )
                    .hint("a weight is the input's expected size, in the input's unit")]));
                }
            }
        }
        weights[j] = *v;
    }
    let reference = unreduced.unwrap_or(sys);
    let mut members = Vec::with_capacity(plan.members.len());
    for mem in &plan.members {
        let values: std::collections::HashMap<String, f64> =
            mem.parameters.iter().cloned().collect();
        let mut mm = crate::lower::lower_with_parameters(file, &p.model, &[], &values)
            .map_err(Diagnostics)?;
        let lin = crate::linearize(&mut mm, p.at.as_deref()).map_err(|d| {
            Failed(format!(
                "model set `{}`, member `{}`: {}",
                plan.name, mem.name, d.message
            ))
        })?;
        let mut g = synthesis_model(p, &lin.system).map_err(Diagnostics)?;
        if let (Some(ts), None) = (sys.ts, g.ts) {
            g = zoh_sampled(&g, ts, &p.options.tol).map_err(|e| {
                Failed(format!(
                    "model set `{}`, member `{}`: sampling failed: {e}",
                    plan.name, mem.name
                ))
            })?;
        }
        if g.input_names != reference.input_names || g.output_names != reference.output_names {
            return Err(Failed(format!(
                "model set `{}`, member `{}`: its synthesis model has other inputs or outputs than the nominal",
                plan.name, mem.name
            )));
        }
        members.push((mem.name.clone(), g));
    }
    Ok(crate::fdi::tuning::TuningSet {
        set: plan.name.clone(),
        members,
        range: match (t.from, t.to) {
            (Some(a), Some(b)) => Some((a, b)),
            (Some(a), None) => Some((a, a * 1e4)),
            (None, Some(b)) => Some((b * 1e-4, b)),
            (None, None) => None,
        },
        frequencies: t.frequencies,
        weights,
        peaks: false,
        extra_order: t.extra_order,
    })
}

/// The plant a specification designs on: the lowered model, its
/// linearization, and the synthesis model (reduced and sampled as the
/// specification asks), with the model as written beside a reduction.
struct Plant {
    model: crate::model::FlatModel,
    lin: crate::Linearization,
    sys: DescriptorSystem,
    reduction: Option<Reduction>,
    /// The unreduced synthesis model and the reduction's error bound.
    full_model: Option<(DescriptorSystem, f64)>,
}

/// Lower, linearize at the specification's point, form the synthesis
/// model, then reduce (`reduce`) and sample (`design discrete`) it.
fn plant(file: &fdic_grammar::ast::File, p: &FdiProblem) -> Result<Plant, PipelineError> {
    use PipelineError::Diagnostics;
    let mut m = crate::lower(file, &p.model).map_err(Diagnostics)?;
    if let (Some(n), Some(at)) = (&p.at, p.at_span) {
        if !crate::linearize::has_point(&m, n) {
            return Err(Diagnostics(vec![crate::linearize::unknown_point(
                &m, n, at,
            )]));
        }
    }
    let lin = crate::linearize(&mut m, p.at.as_deref()).map_err(|d| Diagnostics(vec![d]))?;
    let sys = synthesis_model(p, &lin.system).map_err(Diagnostics)?;
    let (sys, reduction, full_model) = match p.reduce {
        Some(r) => {
            let (red, rep, full) = reduced(&sys, r, p)?;
            (red, Some(rep), Some(full))
        }
        None => (sys, None, None),
    };
    let (sys, full_model) = sampled_for_design(sys, full_model, p)?;
    Ok(Plant {
        model: m,
        lin,
        sys,
        reduction,
        full_model,
    })
}

/// `reduce …;`: the balanced truncation, its report, and the model as
/// written with the error bound.
fn reduced(
    sys: &DescriptorSystem,
    r: ReduceReq,
    p: &FdiProblem,
) -> Result<(DescriptorSystem, Reduction, (DescriptorSystem, f64)), PipelineError> {
    let choice = match r {
        ReduceReq::Order(k) => OrderChoice::Order(k),
        ReduceReq::Tolerance(t) => OrderChoice::Tolerance(t),
    };
    let red = balanced_truncation(sys, choice, &p.options.tol).map_err(|e| {
        PipelineError::Failed(format!(
            "specification `{}`: model reduction failed: {e}",
            p.name
        ))
    })?;
    let report = Reduction {
        from_order: red.from_order,
        to_order: red.sys.order(),
        error_bound: red.error_bound,
        hankel_singular_values: red.hsv.clone(),
        unstable_kept: red.unstable_order,
    };
    let mut out = red.sys;
    out.input_names = sys.input_names.clone();
    out.groups = sys.groups;
    Ok((out, report, (sys.clone(), red.error_bound)))
}

/// `design discrete;`: everything from here on works on the ZOH-sampled
/// plant (the filters decouple it exactly); a discrete model must have the
/// specification's sample time.
fn sampled_for_design(
    sys: DescriptorSystem,
    full_model: Option<(DescriptorSystem, f64)>,
    p: &FdiProblem,
) -> Result<(DescriptorSystem, Option<(DescriptorSystem, f64)>), PipelineError> {
    let Some(ts) = p.sample_time else {
        return Ok((sys, full_model));
    };
    let name = &p.name;
    if let Some(t0) = sys.ts {
        if (t0 - ts).abs() > 1e-12 * ts {
            return Err(PipelineError::Failed(format!(
                "specification `{name}`: sample_time {ts} s differs from the discrete model's {t0} s"
            )));
        }
        return Ok((sys, full_model));
    }
    if p.discretization != crate::fdispec::Discretization::Design {
        return Ok((sys, full_model));
    }
    let sample = |g: &DescriptorSystem| {
        zoh_sampled(g, ts, &p.options.tol).map_err(|e| {
            PipelineError::Failed(format!(
                "specification `{name}`: sampling the plant (design discrete) failed: {e}"
            ))
        })
    };
    let full = match full_model {
        Some((full, bound)) => Some((sample(&full)?, bound)),
        None => None,
    };
    Ok((sample(&sys)?, full))
}

/// The rows a specification asks for, with what they came from.
struct SignatureRows {
    /// The achievable signatures, when computed, or why not.
    achievable: Vec<Vec<bool>>,
    achievable_note: Option<String>,
    /// `match BLOCK;`: the reference's rows (sampled as the plant is).
    reference_rows: Option<Vec<DescriptorSystem>>,
    rows: Vec<Vec<bool>>,
}

/// The achievable signatures (computed when the signature is `achievable`
/// or when asked, `--achievable`; a fixed signature is checked row by row,
/// without the search over subsets of the faults), and the rows: a
/// reference's supports, the identity, the achievable ones or the matrix.
fn signature_rows(
    file: &fdic_grammar::ast::File,
    p: &FdiProblem,
    sys: &DescriptorSystem,
    run: &AnalyzeOptions,
) -> Result<SignatureRows, PipelineError> {
    let (name, opts, mf) = (&p.name, &p.options, sys.groups.faults);
    let wanted = p.signature == SignatureReq::Achievable || run.achievable;
    let (achievable, achievable_note) = if !wanted {
        (
            Vec::new(),
            Some("computed only when asked (`signature achievable;`, or `fdic analyze --achievable`)".into()),
        )
    } else {
        match fdigenspec(sys, opts) {
            Ok(a) => (a, None),
            Err(e) if p.signature != SignatureReq::Achievable => (Vec::new(), Some(e.to_string())),
            Err(e) => {
                return Err(PipelineError::Failed(format!(
                    "specification `{name}`: analysis failed: {e}"
                )))
            }
        }
    };
    // (A discrete design matches the reference sampled as the plant is.)
    let reference_rows: Option<Vec<DescriptorSystem>> = match &p.matching_block {
        None => None,
        Some(b) => Some(
            reference_rows(file, b, mf)?
                .into_iter()
                .map(|r| match (sys.ts, r.ts) {
                    (Some(ts), None) => zoh_sampled(&r, ts, &opts.tol).map_err(|e| {
                        PipelineError::Failed(format!(
                            "specification `{name}`: sampling the reference `{}` failed: {e}",
                            b.name
                        ))
                    }),
                    _ => Ok(r),
                })
                .collect::<Result<Vec<_>, _>>()?,
        ),
    };
    let rows: Vec<Vec<bool>> = match &p.signature {
        _ if reference_rows.is_some() => reference_rows
            .iter()
            .flatten()
            .map(|r| reference_support(r, mf))
            .collect(),
        SignatureReq::Identity => (0..mf).map(|i| (0..mf).map(|j| i == j).collect()).collect(),
        SignatureReq::Achievable => achievable.clone(),
        SignatureReq::Matrix(m) => m.clone(),
    };
    Ok(SignatureRows {
        achievable,
        achievable_note,
        reference_rows,
        rows,
    })
}

/// The faults a reference row responds to: its support at two generic
/// points (above `1e-12` of its largest gain there).
fn reference_support(r: &DescriptorSystem, mf: usize) -> Vec<bool> {
    let pts = [C64::new(0.0, 1.234_567), C64::new(0.765_432, 0.0)];
    let vals: Vec<Vec<f64>> = pts
        .iter()
        .filter_map(|&z| r.eval(z))
        .map(|v| v[0].iter().map(|x| x.abs()).collect())
        .collect();
    let top = vals.iter().flatten().copied().fold(0.0, f64::max);
    (0..mf)
        .map(|j| vals.iter().any(|v| v[j] > 1e-12 * top))
        .collect()
}

/// Each requested row's feasibility from the analysis (`chk`), with the
/// explanation of an infeasible one and, with `certify`, the oracle's verdict.
fn row_feasibility(
    sys: &DescriptorSystem,
    rows: &[Vec<bool>],
    chk: &[crate::fdi::least_order::RowAnalysis],
    opts: &FdiOptions,
    certify: bool,
) -> Vec<RowFeasibility> {
    rows.iter()
        .zip(chk)
        .map(|(r, a)| RowFeasibility {
            signature: fmt_signature(r),
            feasible: a.least_order.is_some(),
            nullspace_dim: a.q,
            degrees: a.degrees.clone(),
            basis_order: a.basis_order(),
            least_order: a.least_order,
            doubtful: !a.consistent,
            infeasibility: (a.least_order.is_none()).then(|| {
                explain_infeasible(
                    sys,
                    r,
                    opts,
                    a.strong_bound.as_ref(),
                    a.numerically_lost.as_ref(),
                )
            }),
            certificate: certify.then(|| certificate(sys, r, a, opts)),
        })
        .collect()
}

/// The independent oracle's verdict on a row ([`oracle::least_order`]).
fn certificate(
    sys: &DescriptorSystem,
    r: &[bool],
    a: &crate::fdi::least_order::RowAnalysis,
    opts: &FdiOptions,
) -> Certificate {
    let kmax = a.least_order.unwrap_or(0).max(sys.order()) + 1;
    let o = oracle::least_order(sys, r, opts, kmax);
    let decided = o.decided();
    Certificate {
        agrees: o.least_order == a.least_order && (o.least_order.is_none() || o.q == a.q),
        detect_margin: o.detect_margin,
        least_order: o.least_order,
        nullspace_dim: o.q,
        degrees: o.degrees,
        conclusive: decided,
        rank_margin: o.margin,
        outside: o.outside,
    }
}

/// The bank's filters, one per row (an error where a row has none): model
/// matching (a dynamic reference or constant rows; exact or approximate),
/// else the nullspace synthesis (tuned when the specification tunes).
fn synthesize_rows(
    p: &FdiProblem,
    sys: &DescriptorSystem,
    sig: &SignatureRows,
    tuning: Option<&crate::fdi::tuning::TuningSet>,
) -> Result<
    Vec<Result<crate::fdi::synthesis::Filter, crate::numerics::error::NumError>>,
    PipelineError,
> {
    let opts = &p.options;
    if p.check {
        return Ok(Vec::new());
    }
    let matched = sig.reference_rows.is_some() || p.matching.is_some();
    if matched && p.tune.is_some() {
        return Err(PipelineError::Failed(format!(
            "specification `{}`: `match` and `tune` together are not supported (a matched residual has no free combination to tune)",
            p.name
        )));
    }
    Ok(if let Some(refs) = &sig.reference_rows {
        if opts.approximate {
            crate::fdi::matching::ammsyn(sys, refs, opts)
        } else {
            let block = p.matching_block.as_ref().map_or("M_r", |b| b.name.as_str());
            crate::fdi::dynamic_matching::emmsyn_dynamic(sys, refs, block, opts)
        }
    } else if let Some(mr) = &p.matching {
        if opts.approximate {
            let rows: Vec<DescriptorSystem> = mr
                .iter()
                .map(|r| crate::fdi::matching::constant_reference(r))
                .collect();
            crate::fdi::matching::ammsyn(sys, &rows, opts)
        } else {
            crate::fdi::dynamic_matching::emmsyn(sys, mr, opts)
        }
    } else {
        crate::fdi::synthesis::efdisyn_tuned(sys, &sig.rows, opts, tuning)
    })
}

impl FilterReport {
    /// The report of a row without a filter: infeasible by the analysis,
    /// else failed in the synthesis.
    fn without_filter(i: usize, row: &[bool], infeasible: bool, error: String) -> FilterReport {
        FilterReport {
            row: i + 1,
            signature: fmt_signature(row),
            status: if infeasible {
                RowStatus::Infeasible
            } else {
                RowStatus::Failed
            },
            error: Some(error),
            order: None,
            least_order: None,
            poles: Vec::new(),
            dc_gains: None,
            normalization: None,
            checks: Vec::new(),
            sensitivity_condition: None,
            fault_to_noise_gap: None,
            fault_gains: None,
            warnings: Vec::new(),
            tuning: None,
            approximate: None,
            matching: None,
            combination: None,
            q: None,
            r: None,
        }
    }
}

/// What every filter of a bank is verified and reported against.
struct BankContext<'a> {
    p: &'a FdiProblem,
    sys: &'a DescriptorSystem,
    full_model: Option<&'a (DescriptorSystem, f64)>,
    plant_poles: Vec<C64>,
    hidden_modes: Vec<Vec<f64>>,
}

impl BankContext<'_> {
    /// The verification of `q` for `row` within order `limit`: on the
    /// model with the weak row's faults as noise, against the unreduced
    /// model with the reduction's bound, or on the synthesis model.
    fn check(
        &self,
        q: &DescriptorSystem,
        row: &[bool],
        weak: Option<&(DescriptorSystem, Vec<bool>)>,
        limit: usize,
    ) -> crate::fdi::verify::Verification {
        let opts = &self.p.options;
        match (weak, self.full_model) {
            (Some((noisy, r)), _) => verify(noisy, q, r, limit, opts),
            (None, Some((full, bound))) => {
                verify_reduced(full, self.sys, *bound, q, row, limit, opts)
            }
            (None, None) => verify(self.sys, q, row, limit, opts),
        }
    }

    /// The verified report of row `i`'s filter `f` (`least` the analysis's
    /// least order), and the signature it achieves when that is not its row
    /// (a weak row: its weak structure).
    fn filter_report(
        &self,
        i: usize,
        requested: &[bool],
        least: Option<usize>,
        f: crate::fdi::synthesis::Filter,
    ) -> (FilterReport, Option<Vec<bool>>) {
        let (p, sys, opts) = (self.p, self.sys, &self.p.options);
        let mf = sys.groups.faults;
        // The order limit comes from the analysis (fdichkspec), not from
        // the synthesis run. (A matched residual's least order is its own
        // row problem's, found by the synthesis: the support row of the
        // analysis decouples less. Likewise a weak row's, on the model
        // where the faults it cannot decouple are noise.)
        let least = if f.matching.is_some() || !f.as_noise.is_empty() {
            f.least_order
        } else {
            least.unwrap_or(0)
        };
        // A combination's filter has the combination's order; a tuned one
        // may rise by the tuning's extra order.
        let extra = p.tune.as_ref().map_or(0, |t| t.extra_order);
        let base = f.combination.as_ref().map_or(least + extra, |c| c.order);
        let mut limit = base + f.approximate.as_ref().map_or(0, |a| a.factor_degree);
        // Approximate matching: its order is the space it searched, its
        // structure the one it achieved (no structure is exact).
        let approximate_match = f.matching.as_ref().is_some_and(|m| m.grid_gamma.is_some());
        let row: Vec<bool> = if approximate_match {
            limit = f.order;
            f.structure.clone()
        } else {
            requested.to_vec()
        };
        let weak = (!f.as_noise.is_empty())
            .then(|| crate::fdi::synthesis::faults_as_noise(sys, &row, &f.as_noise));
        let v = self.check(&f.q, &row, weak.as_ref(), limit);
        let (f, mut v, repair_note) = self.repaired(f, v, &row, weak.as_ref(), limit);
        // A weak row was verified with some faults as noise: its gains over
        // every fault of the model (those from R).
        if !f.as_noise.is_empty() && v.fault_gains.len() != mf {
            v.fault_gains = all_fault_gains(&f, &v.fault_gains, mf, opts);
        }
        // The filter's R: every fault of the model, then the noise.
        let rf = crate::fdi::select_inputs(&f.r, &(0..mf).collect::<Vec<_>>(), Default::default());
        let g = dc_gain_entries(&rf, &opts.tol);
        let gains: Vec<f64> = (0..mf).map(|j| g[(0, j)]).collect();
        let mut warnings =
            filter_warnings(sys, requested, &gains, &rf, &f.poles, &self.plant_poles);
        warnings.extend(repair_note);
        let mut achieved = None;
        if !f.as_noise.is_empty() {
            achieved = Some(f.structure.clone());
            let names: Vec<String> = f
                .as_noise
                .iter()
                .map(|&k| {
                    format!(
                        "`{}`",
                        sys.input_names[sys.groups.controls + sys.groups.disturbances + k]
                    )
                })
                .collect();
            warnings.push(format!(
                "weak isolation: no residual that decouples every fault the row excludes sees all of its own; {} {} treated as noise (not decoupled: its effect is minimized with the noise, the gap and verification count it as noise, the achieved signature shows it)",
                names.join(", "),
                if names.len() == 1 { "is" } else { "are" }
            ));
        }
        for y in &self.hidden_modes {
            if let Some(rel) = crate::fdi::hidden::offset(&f.q, y).filter(|&r| r > 1e-6) {
                warnings.push(format!(
                    "the plant has a mode at {} that no input reaches but the outputs see (not part of the transfer matrix): an initial condition of it shows in this residual as a constant offset, {:.1e} of the filter's DC size per unit of the mode's output",
                    if sys.ts.is_some() { "z = 1" } else { "s = 0" },
                    rel
                ));
            }
        }
        if let Some(note) = f
            .tuning
            .as_ref()
            .and_then(|t| (!t.applied).then(|| t.note.clone()).flatten())
        {
            warnings.push(format!("tuning: {note}"));
        }
        if let Some(st) = f.matching.as_ref().and_then(|m| m.solver.as_ref()) {
            warnings.push(format!(
                "matching: the cone program stopped at reduced accuracy ({st}); the error reported is the realized filter's"
            ));
        }
        let ok = v.passed();
        let report = FilterReport {
            row: i + 1,
            signature: fmt_signature(requested),
            status: if ok {
                RowStatus::Verified
            } else {
                RowStatus::Rejected
            },
            error: (!ok).then(|| v.failures().join("; ")),
            order: Some(f.order),
            least_order: Some(f.least_order),
            poles: f.poles.clone(),
            dc_gains: Some(gains),
            normalization: Some(format!("{} (factor {:.6e})", f.normalization, f.scale)),
            checks: v.checks.clone(),
            sensitivity_condition: Some(v.sensitivity_condition),
            fault_to_noise_gap: v.fault_to_noise_gap,
            fault_gains: Some(v.fault_gains.clone()),
            warnings,
            tuning: f.tuning.clone(),
            approximate: f.approximate.clone(),
            matching: f.matching.clone(),
            combination: f.combination.clone(),
            q: ok.then(|| f.q.clone()),
            r: ok.then(|| f.r.clone()),
        };
        (report, achieved)
    }

    /// Repair before reject: a stability or margin failure (of `Q` or of
    /// its internal form) alone moves the offending poles by a left coprime
    /// factor and verifies again ([`crate::fdi::repair`]); the repaired
    /// filter replaces the original when it passes. With the note for the
    /// report, when a repair was tried.
    fn repaired(
        &self,
        f: crate::fdi::synthesis::Filter,
        v: crate::fdi::verify::Verification,
        row: &[bool],
        weak: Option<&(DescriptorSystem, Vec<bool>)>,
        limit: usize,
    ) -> (
        crate::fdi::synthesis::Filter,
        crate::fdi::verify::Verification,
        Option<String>,
    ) {
        use crate::fdi::verify::CheckKind;
        let stability_failures = v
            .checks
            .iter()
            .filter(|c| {
                !c.passed && matches!(c.kind, CheckKind::Stability | CheckKind::InternalStability)
            })
            .count();
        let only_stability = !v.passed() && v.failures().len() == stability_failures;
        if !only_stability || f.matching.is_some() {
            return (f, v, None);
        }
        match crate::fdi::repair::repaired(&f, self.sys.ts, &self.p.options) {
            Ok(Some((mut g, rep))) => {
                let v2 = self.check(&g.q, row, weak, limit + rep.added_order);
                // The approximate step's gap is the repaired filter's.
                if let (Some(a), Some(gap)) = (g.approximate.as_mut(), v2.fault_to_noise_gap) {
                    a.gap = gap;
                }
                let moved = rep
                    .moved
                    .iter()
                    .map(|z| fmt_pole_short(*z))
                    .collect::<Vec<_>>()
                    .join(", ");
                if v2.passed() {
                    let note = format!(
                        "repaired: the poles {moved} (outside the stability region) moved to {} by a left coprime factor{}",
                        fmt_num(rep.to),
                        if rep.added_order > 0 {
                            format!(" (order +{}: poles of R from the plant cancelled)", rep.added_order)
                        } else {
                            String::new()
                        }
                    );
                    (g, v2, Some(note))
                } else {
                    let note = format!(
                        "no repair: moving the poles {moved} to {} fails verification too ({})",
                        fmt_num(rep.to),
                        v2.failures().join("; ")
                    );
                    (f, v, Some(note))
                }
            }
            Ok(None) => (f, v, None),
            Err(e) => (f, v, Some(format!("no repair: {e}"))),
        }
    }
}

/// A weak row's gains over every fault of the model: the verified ones for
/// the faults it was verified on, the `H∞` norm of `R`'s column for those
/// treated as noise.
fn all_fault_gains(
    f: &crate::fdi::synthesis::Filter,
    verified: &[f64],
    mf: usize,
    opts: &FdiOptions,
) -> Vec<f64> {
    let kept: Vec<usize> = (0..mf).filter(|j| !f.as_noise.contains(j)).collect();
    let mut gains = vec![0.0; mf];
    for (k, &j) in kept.iter().enumerate() {
        gains[j] = verified.get(k).copied().unwrap_or(0.0);
    }
    for &j in &f.as_noise {
        let col = crate::fdi::select_inputs(&f.r, &[j], Default::default());
        gains[j] =
            crate::numerics::norms::hinf_norm(&col, None, &opts.tol).map_or(f64::NAN, |x| x.0);
    }
    gains
}

/// The detection line of the report: weak, or strong at the test frequencies.
fn detection_text(opts: &FdiOptions) -> String {
    if opts.fd_freq.is_empty() {
        return "weak".into();
    }
    let list = |scale: f64| {
        opts.fd_freq
            .iter()
            .map(|w| fmt_num(w * scale))
            .collect::<Vec<_>>()
            .join(", ")
    };
    format!(
        "strong at {} rad/s ({} Hz)",
        list(1.0),
        list(1.0 / (2.0 * std::f64::consts::PI))
    )
}

/// How the design is sampled, for the report (`None`: continuous).
fn discretization_text(p: &FdiProblem, sys: &DescriptorSystem) -> Option<String> {
    use crate::fdispec::Discretization;
    match (p.sample_time, sys.ts) {
        (None, Some(_)) if p.discretization != Discretization::Design => {
            Some("a discrete-time model: designed and verified in discrete time".into())
        }
        (_, Some(_)) => Some(Discretization::Design.describe()),
        (Some(_), None) => Some(p.discretization.describe()),
        (None, None) => None,
    }
}

/// The report of a specification from its plant, rows and bank.
fn analysis_report(
    p: &FdiProblem,
    pl: &Plant,
    sig: &SignatureRows,
    requested: Vec<RowFeasibility>,
    achieved_rows: &[Vec<bool>],
    bank: Vec<FilterReport>,
) -> AnalysisReport {
    let (m, lin, sys, opts) = (&pl.model, &pl.lin, &pl.sys, &p.options);
    AnalysisReport {
        schema: "fdic.analysis/1",
        spec: p.name.clone(),
        doc: p.doc.clone(),
        model: p.model.clone(),
        operating_point: lin.operating_point.name.clone(),
        point_inputs: m
            .inputs
            .iter()
            .zip(&lin.operating_point.point.u)
            .map(|(i, &v)| PointValue::of(&i.signal, v))
            .collect(),
        point_outputs: m
            .outputs
            .iter()
            .zip(&lin.operating_point.y)
            .map(|(o, &v)| PointValue::of(&o.signal, v))
            .collect(),
        units: sys
            .output_names
            .iter()
            .chain(&sys.input_names)
            .filter_map(|n| {
                m.outputs
                    .iter()
                    .map(|o| &o.signal)
                    .chain(m.inputs.iter().map(|i| &i.signal))
                    .find(|s| &s.name == n)
                    .map(SignalUnit::of)
            })
            .collect(),
        declared_units: false,
        tolerances: opts.tol.to_string(),
        options: opts.clone(),
        states: sys.order(),
        dynamic_states: {
            let tol = crate::numerics::Tolerances::default();
            let en = sys
                .e
                .as_ref()
                .map_or(1.0, |e| crate::numerics::linalg::norm1(e.as_ref()));
            sys.rank_e(tol.threshold_e(en, sys.order()))
        },
        measured: sys.output_names.clone(),
        known: group_names(sys, 0),
        disturbances: group_names(sys, 1),
        faults: group_names(sys, 2),
        noise: group_names(sys, 3),
        reduction: pl.reduction.clone(),
        sample_time: p.sample_time.or(sys.ts),
        discretization: discretization_text(p, sys),
        detection: detection_text(opts),
        achievable: sig.achievable.iter().map(|r| fmt_signature(r)).collect(),
        achievable_note: sig.achievable_note.clone(),
        check: p.check,
        isolability: isolability(
            &group_names(sys, 2),
            achieved_rows,
            &bank,
            !opts.fd_freq.is_empty(),
        ),
        requested,
        bank,
    }
}

/// Run one specification of `file` end to end: the plant, the rows and
/// their feasibility, the bank (each filter verified, repaired where it
/// can be), the report.
pub fn run(
    src: &str,
    file: &fdic_grammar::ast::File,
    name: &str,
    run: AnalyzeOptions,
) -> Result<Outcome, PipelineError> {
    let p = lower_spec(file, name).map_err(PipelineError::Diagnostics)?;
    let pl = plant(file, &p)?;
    let (sys, opts) = (&pl.sys, &p.options);
    let sig = signature_rows(file, &p, sys, &run)?;
    let rows = &sig.rows;
    let chk = fdichkspec(sys, rows, opts).map_err(|e| {
        PipelineError::Failed(format!(
            "specification `{name}`: feasibility check failed: {e}"
        ))
    })?;
    let requested = row_feasibility(sys, rows, &chk, opts, run.certify);
    // `signature check`: the rows' analysis only, no filter.
    let tuning = match &p.tune {
        Some(t) if !p.check => Some(tuning_set(
            file,
            &p,
            t,
            &pl.model,
            sys,
            pl.full_model.as_ref().map(|f| &f.0),
        )?),
        _ => None,
    };
    let synthesized = synthesize_rows(&p, sys, &sig, tuning.as_ref())?;
    let ctx = BankContext {
        p: &p,
        sys,
        full_model: pl.full_model.as_ref(),
        plant_poles: crate::numerics::pencil::system_poles(sys, &opts.tol).finite_eigenvalues,
        hidden_modes: crate::fdi::hidden::unreachable_seen_modes(sys, &opts.tol),
    };
    // The signature each verified residual achieves: its row, or for a
    // weak row (faults treated as noise) its weak structure.
    let mut achieved_rows = rows.clone();
    let bank: Vec<FilterReport> = synthesized
        .into_iter()
        .enumerate()
        .map(|(i, f)| match f {
            Err(e) => FilterReport::without_filter(
                i,
                &rows[i],
                chk[i].least_order.is_none(),
                e.to_string(),
            ),
            Ok(f) => {
                let (report, achieved) = ctx.filter_report(i, &rows[i], chk[i].least_order, f);
                if let Some(a) = achieved {
                    achieved_rows[i] = a;
                }
                report
            }
        })
        .collect();
    let report = analysis_report(&p, &pl, &sig, requested, &achieved_rows, bank);
    let (m, lin) = (&pl.model, &pl.lin);
    let inputs = m
        .inputs
        .iter()
        .zip(&lin.operating_point.point.u)
        .map(|(i, &v)| (i.signal.clone(), v))
        .collect();
    let outputs = m
        .outputs
        .iter()
        .zip(&lin.operating_point.y)
        .map(|(o, &v)| (o.signal.clone(), v))
        .collect();
    let spec_source = file
        .spec(name)
        .and_then(|s| src.get(s.span.start..s.span.end))
        .unwrap_or_default()
        .to_string();
    Ok(Outcome {
        report,
        problem: p,
        system: pl.sys,
        inputs,
        outputs,
        rows: sig.rows,
        unreduced: pl.full_model,
        spec_source,
    })
}
