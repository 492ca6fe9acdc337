//! The verified residual filter bank: the artifact code generation and the
//! runtime consume (`fdic.bank/3`).
//!
//! A [`FilterBank`] exists only through verification: [`FilterBank::build`]
//! takes the verified filters of a pipeline [`Outcome`] (every row must have
//! one), and [`FilterBank::from_json`] re-verifies every filter of a stored
//! bank against the synthesis model stored with it. Each residual is
//!
//! ```text
//!   x⁺ = A x + B v,   r = C x + D v,   v = diag(scale) (w − w₀)
//! ```
//!
//! with `w` the bank's inputs (the measured outputs, then the known inputs)
//! in their declared units, `w₀` their values at the operating point (the
//! filters act on deviations) and `scale` the SI factor of each unit. In
//! discrete time `A` is in real Schur form (an orthogonal change of state
//! coordinates of the verified filter: upper quasi-triangular, as well
//! conditioned as the filter itself, never a companion form).

use crate::fdi::verify::{verify, verify_reduced, Check};
use crate::fdi::FdiOptions;
use crate::fdispec::{Discretization, Evaluation};
use crate::numerics::complex::C64;
use crate::numerics::discretize::{c2d, Method};
use crate::numerics::{DescriptorSystem, InputGroups};
use crate::pipeline::{Outcome, RowStatus};
use faer::Mat;
use serde::{Deserialize, Serialize};

/// The schema tag of a stored bank.
pub const BANK_SCHEMA: &str = "fdic.bank/3";
/// The schema before the matrices were named as everywhere else (`A`..`E`,
/// `sample_time`): still read.
pub const BANK_SCHEMA_V2: &str = "fdic.bank/2";

/// Relative agreement a stored discrete filter must have with the
/// discretization of its stored continuous filter, on re-verification.
pub const STORED_DISCRETE_AGREEMENT: f64 = 1e-9;

/// Why no bank.
#[derive(Debug, Clone, PartialEq)]
pub enum BankError {
    /// Rows without a verified filter (row, signature, status, reason).
    Unverified(Vec<String>),
    /// A `signature check` specification: no filters.
    CheckOnly,
    /// Discretization of a verified filter failed.
    Discretization(String),
    /// A stored bank that does not parse, has the wrong schema, or fails re-verification.
    Invalid(String),
}

impl std::fmt::Display for BankError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            BankError::Unverified(rows) => {
                write!(
                    f,
                    "not every row has a verified filter: {}",
                    rows.join("; ")
                )
            }
            BankError::CheckOnly => {
                f.write_str("the specification is a `signature check`: it synthesizes no filter")
            }
            BankError::Discretization(m) => write!(f, "discretization failed: {m}"),
            BankError::Invalid(m) => write!(f, "invalid bank: {m}"),
        }
    }
}

/// Which signals a bank input is.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum InputKind {
    Measured,
    Known,
}

/// One input of every filter of the bank.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct BankInput {
    pub name: String,
    pub kind: InputKind,
    /// The unit as declared in the model (`None`: dimensionless or undeclared).
    pub unit: Option<String>,
    /// SI value of one declared unit.
    pub scale: f64,
    /// The value at the operating point, in the declared unit.
    pub offset: f64,
}

/// A standard state-space realization `x⁺ = A x + B v, r = C x + D v`
/// (`ts: None`: continuous, `ẋ = A x + B v`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct StateSpace {
    #[serde(rename = "A", alias = "a")]
    pub a: Vec<Vec<f64>>,
    #[serde(rename = "B", alias = "b")]
    pub b: Vec<Vec<f64>>,
    #[serde(rename = "C", alias = "c")]
    pub c: Vec<Vec<f64>>,
    #[serde(rename = "D", alias = "d")]
    pub d: Vec<Vec<f64>>,
    /// Seconds; `null` for continuous time.
    #[serde(rename = "sample_time", alias = "ts")]
    pub ts: Option<f64>,
}

fn rows_of(m: &Mat<f64>) -> Vec<Vec<f64>> {
    (0..m.nrows())
        .map(|i| (0..m.ncols()).map(|j| m[(i, j)]).collect())
        .collect()
}

fn mat_of(r: &[Vec<f64>], nrows: usize, ncols: usize) -> Result<Mat<f64>, BankError> {
    if r.len() != nrows || r.iter().any(|x| x.len() != ncols) {
        return Err(BankError::Invalid(format!(
            "a matrix is not {nrows} x {ncols}"
        )));
    }
    if r.iter().flatten().any(|x| !x.is_finite()) {
        return Err(BankError::Invalid("a matrix has a non-finite entry".into()));
    }
    Ok(Mat::from_fn(nrows, ncols, |i, j| r[i][j]))
}

impl StateSpace {
    pub fn order(&self) -> usize {
        self.a.len()
    }
    pub fn ninputs(&self) -> usize {
        self.d.first().map_or(0, |r| r.len())
    }
    pub fn noutputs(&self) -> usize {
        self.d.len()
    }
    fn from_system(s: &DescriptorSystem) -> StateSpace {
        StateSpace {
            a: rows_of(&s.a),
            b: rows_of(&s.b),
            c: rows_of(&s.c),
            d: rows_of(&s.d),
            ts: s.ts,
        }
    }
    /// The realization as a descriptor system (`E = I`), its inputs named.
    pub fn to_system(&self, input_names: &[String]) -> Result<DescriptorSystem, BankError> {
        let (n, m, p) = (self.order(), self.ninputs(), self.noutputs());
        if input_names.len() != m {
            return Err(BankError::Invalid(format!(
                "a filter has {m} inputs for {} bank inputs",
                input_names.len()
            )));
        }
        let mut s = DescriptorSystem::standard(
            mat_of(&self.a, n, n)?,
            mat_of(&self.b, n, m)?,
            mat_of(&self.c, p, n)?,
            mat_of(&self.d, p, m)?,
        );
        s.ts = self.ts;
        s.input_names = input_names.to_vec();
        s.output_names = (0..p).map(|i| format!("r{}", i + 1)).collect();
        s.groups = InputGroups {
            controls: m,
            ..Default::default()
        };
        Ok(s)
    }
}

/// The synthesis model, stored so that a loaded bank is verified again.
#[derive(Clone, Debug, Serialize, Deserialize)]
struct StoredSystem {
    #[serde(rename = "E", alias = "e")]
    e: Option<Vec<Vec<f64>>>,
    #[serde(rename = "A", alias = "a")]
    a: Vec<Vec<f64>>,
    #[serde(rename = "B", alias = "b")]
    b: Vec<Vec<f64>>,
    #[serde(rename = "C", alias = "c")]
    c: Vec<Vec<f64>>,
    #[serde(rename = "D", alias = "d")]
    d: Vec<Vec<f64>>,
    #[serde(rename = "sample_time", alias = "ts")]
    ts: Option<f64>,
    states: Vec<String>,
    inputs: Vec<String>,
    outputs: Vec<String>,
    #[serde(rename = "input_groups", alias = "groups")]
    groups: InputGroups,
}

impl StoredSystem {
    fn of(s: &DescriptorSystem) -> StoredSystem {
        StoredSystem {
            e: s.e.as_ref().map(rows_of),
            a: rows_of(&s.a),
            b: rows_of(&s.b),
            c: rows_of(&s.c),
            d: rows_of(&s.d),
            ts: s.ts,
            states: s.state_names.clone(),
            inputs: s.input_names.clone(),
            outputs: s.output_names.clone(),
            groups: s.groups,
        }
    }
    fn system(&self) -> Result<DescriptorSystem, BankError> {
        let (n, m, p) = (self.a.len(), self.inputs.len(), self.outputs.len());
        if self.groups.total() != m || self.states.len() != n {
            return Err(BankError::Invalid(
                "the stored plant's names do not fit its matrices".into(),
            ));
        }
        let mut s = DescriptorSystem::standard(
            mat_of(&self.a, n, n)?,
            mat_of(&self.b, n, m)?,
            mat_of(&self.c, p, n)?,
            mat_of(&self.d, p, m)?,
        );
        s.e = match &self.e {
            Some(e) => Some(mat_of(e, n, n)?),
            None => None,
        };
        s.ts = self.ts;
        s.state_names = self.states.clone();
        s.input_names = self.inputs.clone();
        s.output_names = self.outputs.clone();
        s.groups = self.groups;
        Ok(s)
    }
}

/// How well a discretized filter reproduces the verified continuous one
/// below a tenth of the Nyquist frequency (relative to the continuous
/// filter's peak gain there).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DiscretizationError {
    /// The band checked, `[0, ω_b]` with `ω_b = π / (10 T)`, rad/s.
    pub band: f64,
    /// `max_ω ‖Q_d(e^{jωT}) − Q(jω)‖ / max_ω ‖Q(jω)‖` on the band.
    pub measured: f64,
    /// The method's bound on the same quantity (see [`discretization_error`]).
    pub bound: f64,
    /// DC gains: `max |Q_d(1) − Q(0)|` relative to the same peak gain (both
    /// methods keep DC exactly; a DC gain of zero stays zero).
    pub dc: f64,
    /// On the sampled plant (the plant's ZOH discretization, the filter
    /// where it runs): the largest response of the residual to a known input
    /// or a disturbance on the band, `max_{ω,j} |R_d,j(e^{jωT})|`, per unit
    /// of each input ([`sampled_plant_check`]).
    #[serde(default)]
    pub sampled_leak: f64,
    /// The weakest required fault's peak response on the same band and plant.
    #[serde(default)]
    pub sampled_fault_gain: f64,
}

/// A sampled filter whose leak on the sampled plant exceeds this fraction
/// of its weakest required fault response (both per unit input, on the band
/// `[0, π/(10T)]`) is refused: a known input the size of a fault would move
/// the residual as much as a tenth of the fault does.
pub const SAMPLED_LEAK_LIMIT: f64 = 0.1;

/// The discrete filter `qd` on the ZOH-sampled plant (`plant` continuous,
/// its known inputs and disturbances and faults held over a sample):
/// `(leak, fault)` of [`DiscretizationError::sampled_leak`] and
/// [`DiscretizationError::sampled_fault_gain`]. A continuous filter that
/// decouples exactly does not decouple the sampled plant: the hold and the
/// filter's own discretization do not commute, and where the plant
/// integrates (a pole at `z = 1`) the difference is amplified at low
/// frequency.
pub fn sampled_plant_check(
    plant: &DescriptorSystem,
    qd: &DescriptorSystem,
    row: &[bool],
    tol: &crate::numerics::Tolerances,
) -> Result<(f64, f64), String> {
    let ts = qd.ts.ok_or("a discrete filter")?;
    let gd = c2d(plant, ts, Method::Zoh, tol).map_err(|e| e.to_string())?;
    let ge = crate::fdi::extended(&gd);
    let [u, d, f, _, _] = crate::fdi::group_ranges(&gd.groups);
    let decoupled: Vec<usize> = u.chain(d).collect();
    let poles = crate::numerics::pencil::system_poles(&gd, tol).finite_eigenvalues;
    let band = std::f64::consts::PI / (10.0 * ts);
    let (mut leak, mut fault) = (0.0f64, vec![0.0f64; row.len()]);
    for w in band_grid(band, 200).into_iter().skip(1) {
        let z = C64::new((w * ts).cos(), (w * ts).sin());
        if poles.iter().any(|&p| (z - p).abs() <= 1e-9) {
            continue;
        }
        let (Some(qz), Some(gz)) = (qd.eval(z), ge.eval(z)) else {
            continue;
        };
        let col = |j: usize| -> f64 {
            (0..gz.len())
                .fold(C64::ZERO, |a, i| a + qz[0][i] * gz[i][j])
                .abs()
        };
        for &j in &decoupled {
            leak = leak.max(col(j));
        }
        for (k, j) in f.clone().enumerate() {
            fault[k] = fault[k].max(col(j));
        }
    }
    let weakest = (0..row.len())
        .filter(|&k| row[k])
        .map(|k| fault[k])
        .fold(f64::INFINITY, f64::min);
    Ok((leak, if weakest.is_finite() { weakest } else { 0.0 }))
}

/// The evidence of one check, as stored in the bank.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Evidence {
    pub check: String,
    pub passed: bool,
    /// Measured value and limit, as text (`inf` where infinite).
    pub value: String,
    pub limit: String,
    pub detail: String,
}

impl Evidence {
    fn of(c: &Check) -> Evidence {
        Evidence {
            check: c.name.to_string(),
            passed: c.passed,
            value: format!("{:e}", c.value),
            limit: format!("{:e}", c.limit),
            detail: c.detail.clone(),
        }
    }
}

/// One residual generator of the bank.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Residual {
    /// `r1`, `r2`, ...: the row of the signature matrix it implements.
    pub name: String,
    /// Which faults it must respond to (over [`FilterBank::faults`]).
    pub signature: Vec<bool>,
    /// The structures verification found: weak, and strong when strong
    /// detection was asked (both equal `signature`, or no bank).
    pub weak_structure: Vec<bool>,
    pub strong_structure: Option<Vec<bool>>,
    /// The filter the code runs: discrete when the bank has a sample time
    /// (A in real Schur form), otherwise the verified continuous filter.
    pub filter: StateSpace,
    /// The verified continuous filter a discretized filter comes from.
    pub continuous: Option<StateSpace>,
    pub least_order: usize,
    pub poles: Vec<C64>,
    /// DC gain from each fault of the bank (SI units).
    pub dc_gains: Vec<f64>,
    /// `τ`: the residual fires when `θ ≥ τ` (see [`Evaluation`]).
    pub threshold: f64,
    pub evidence: Vec<Evidence>,
    pub discretization_error: Option<DiscretizationError>,
    /// Coefficients of `filter` at rounding level set to exactly 0
    /// ([`round_negligible`]).
    #[serde(default)]
    pub rounded_to_zero: usize,
}

/// An entry of a filter matrix at most this times the largest entry of its
/// matrix (`A`, `B`, `C` or `D`) is rounding residue: emitted as 0.
pub const ROUND_TO_ZERO: f64 = 1e-12;

/// The filter with its rounding residue set to 0 (each entry of `A`, `B`,
/// `C`, `D` at most [`ROUND_TO_ZERO`] times its matrix's largest entry),
/// kept only when the transfer matrix is the same to 1e-10 at test points
/// off the poles; with the number of entries zeroed.
pub fn round_negligible(q: &DescriptorSystem) -> (DescriptorSystem, usize) {
    let mut r = q.clone();
    let mut count = 0;
    for m in [&mut r.a, &mut r.b, &mut r.c, &mut r.d] {
        let top = (0..m.nrows())
            .flat_map(|i| (0..m.ncols()).map(move |j| (i, j)))
            .fold(0.0f64, |a, (i, j)| a.max(m[(i, j)].abs()));
        for i in 0..m.nrows() {
            for j in 0..m.ncols() {
                let x = m[(i, j)];
                if x != 0.0 && x.abs() <= ROUND_TO_ZERO * top {
                    m[(i, j)] = 0.0;
                    count += 1;
                }
            }
        }
    }
    if count == 0 {
        return (r, 0);
    }
    let poles = crate::numerics::pencil::system_poles(q, &crate::numerics::Tolerances::default())
        .finite_eigenvalues;
    let same = crate::numerics::region::spiral_points_off_poles(&poles, q.ts)
        .iter()
        .all(|&z| match (r.eval(z), q.eval(z)) {
            (Some(a), Some(b)) => crate::numerics::realization::columns_agree(&a, &b, 1e-10, 1e-14),
            _ => false,
        });
    if same {
        (r, count)
    } else {
        (q.clone(), 0)
    }
}

/// Tool and input identification.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Provenance {
    pub tool: String,
    pub version: String,
    /// FNV-1a (64 bit, hex) of the model file's text and of the
    /// specification's text.
    pub source_hash: String,
    pub spec_hash: String,
}

/// FNV-1a, 64 bit, in hex (identification, not security).
pub fn fnv1a64(text: &str) -> String {
    crate::fnv::hex(text)
}

/// The verified bank (see the module documentation). Its one field is
/// private: a bank comes only from [`FilterBank::build`] or
/// [`FilterBank::from_json`], both of which verify.
#[derive(Clone, Debug, Serialize)]
#[serde(transparent)]
pub struct FilterBank(BankData);

/// A bank's contents, as stored (none trusted until verified).
#[derive(Clone, Debug, Serialize, Deserialize)]
struct BankData {
    schema: String,
    name: String,
    model: String,
    operating_point: String,
    inputs: Vec<BankInput>,
    faults: Vec<String>,
    sample_time: Option<f64>,
    discretization: Option<Discretization>,
    evaluation: Evaluation,
    options: FdiOptions,
    tolerances: String,
    provenance: Provenance,
    plant: StoredSystem,
    /// The model as written when the filters were designed on a reduction
    /// of it, with the reduction's error bound.
    unreduced: Option<(StoredSystem, f64)>,
    residuals: Vec<Residual>,
}

impl FilterBank {
    /// The bank with its inputs read in SI units (`scale` 1, offsets in
    /// SI, each unit its SI form): for code fed by SI signals. The filters
    /// are unchanged (they are in SI already).
    pub fn with_si_inputs(&self) -> FilterBank {
        let mut b = self.clone();
        for i in &mut b.0.inputs {
            let dim = i
                .unit
                .as_deref()
                .and_then(|u| crate::units::parse_text(u).ok())
                .map(|u| u.dim);
            let si = crate::units::si_text(i.unit.as_deref(), i.scale, dim);
            i.offset *= i.scale;
            i.scale = 1.0;
            i.unit = si;
        }
        b
    }

    pub fn name(&self) -> &str {
        &self.0.name
    }
    pub fn model(&self) -> &str {
        &self.0.model
    }
    pub fn operating_point(&self) -> &str {
        &self.0.operating_point
    }
    pub fn inputs(&self) -> &[BankInput] {
        &self.0.inputs
    }
    pub fn faults(&self) -> &[String] {
        &self.0.faults
    }
    pub fn sample_time(&self) -> Option<f64> {
        self.0.sample_time
    }
    pub fn discretization(&self) -> Option<Discretization> {
        self.0.discretization
    }
    pub fn evaluation(&self) -> Evaluation {
        self.0.evaluation
    }
    pub fn tolerances(&self) -> &str {
        &self.0.tolerances
    }
    pub fn provenance(&self) -> &Provenance {
        &self.0.provenance
    }
    pub fn residuals(&self) -> &[Residual] {
        &self.0.residuals
    }
    /// The synthesis model the filters were verified against.
    pub fn plant(&self) -> DescriptorSystem {
        self.0
            .plant
            .system()
            .expect("the plant was checked when the bank was made")
    }
    /// Names of the bank's inputs, in order.
    pub fn input_names(&self) -> Vec<String> {
        self.0.inputs.iter().map(|i| i.name.clone()).collect()
    }

    /// The bank of a pipeline outcome: every row verified, the filters
    /// discretized when the specification has a sample time (and not
    /// `design discrete`), each discrete filter in real Schur form.
    /// `source` is the model file's text, `version` the tool's.
    pub fn build(outcome: &Outcome, source: &str, version: &str) -> Result<FilterBank, BankError> {
        let r = &outcome.report;
        let p = &outcome.problem;
        if r.check {
            return Err(BankError::CheckOnly);
        }
        let failed: Vec<String> = r
            .bank
            .iter()
            .filter(|f| f.status != RowStatus::Verified || f.q.is_none())
            .map(|f| {
                format!(
                    "row {} {} {}{}",
                    f.row,
                    f.signature,
                    f.status,
                    f.error
                        .as_ref()
                        .map_or(String::new(), |e| format!(" ({e})"))
                )
            })
            .collect();
        if !failed.is_empty() || r.bank.is_empty() {
            return Err(BankError::Unverified(if failed.is_empty() {
                vec!["the specification has no rows".into()]
            } else {
                failed
            }));
        }
        let sys = &outcome.system;
        let inputs = bank_inputs(outcome);
        let mf = sys.groups.faults;
        let faults = r.faults.clone();
        let strong = !p.options.fd_freq.is_empty();
        let sample_time = p.sample_time.or(sys.ts);
        let discretization = match (p.sample_time, sys.ts) {
            (_, Some(_)) => Some(Discretization::Design),
            (Some(_), None) => Some(p.discretization),
            (None, None) => None,
        };
        let mut residuals = Vec::new();
        for (i, f) in r.bank.iter().enumerate() {
            let q = f.q.as_ref().expect("verified rows carry their filter");
            let q = crate::numerics::gss2ss(q, &p.options.tol)
                .map_err(|e| BankError::Discretization(format!("row {}: {e}", f.row)))?;
            let q = balanced_coordinates(&q);
            let row = outcome.rows[i].clone();
            let (filter, continuous, derr) = match (discretization, q.ts) {
                (Some(Discretization::Zoh), None) | (Some(Discretization::Tustin { .. }), None) => {
                    let ts = sample_time.expect("a discretization has a sample time");
                    let method = match discretization {
                        Some(Discretization::Tustin { prewarp }) => Method::Tustin(prewarp),
                        _ => Method::Zoh,
                    };
                    let qd = c2d(&q, ts, method, &p.options.tol)
                        .map_err(|e| BankError::Discretization(format!("row {}: {e}", f.row)))?;
                    let qd = schur_realization(&qd);
                    let mut err = discretization_error(&q, &qd, method);
                    // Verified where it runs: on the sampled plant.
                    let (leak, gain) = sampled_plant_check(sys, &qd, &row, &p.options.tol)
                        .map_err(|e| BankError::Discretization(format!("row {}: {e}", f.row)))?;
                    if leak.is_nan() || leak > SAMPLED_LEAK_LIMIT * gain {
                        return Err(BankError::Discretization(format!(
                            "row {}: on the sampled plant the discretized filter leaks {leak:.3e} from the known inputs and disturbances (per unit input, below {:.4} rad/s) against its weakest fault response {gain:.3e} (limit {SAMPLED_LEAK_LIMIT} of it)\n  help: design on the sampled plant (`design discrete;`), or sample faster",
                            f.row,
                            err.band
                        )));
                    }
                    err.sampled_leak = leak;
                    err.sampled_fault_gain = gain;
                    (qd, Some(StateSpace::from_system(&q)), Some(err))
                }
                _ => (schur_realization(&q), None, None),
            };
            let discrete_stable = filter.ts.is_none()
                || crate::numerics::pencil::system_poles(&filter, &p.options.tol)
                    .finite_eigenvalues
                    .iter()
                    .all(|z| z.abs() < 1.0);
            if !discrete_stable {
                return Err(BankError::Discretization(format!(
                    "row {}: the discretized filter is not stable",
                    f.row
                )));
            }
            let (filter, rounded_to_zero) = round_negligible(&filter);
            residuals.push(Residual {
                name: format!("r{}", f.row),
                signature: row.clone(),
                weak_structure: row.clone(),
                strong_structure: strong.then(|| row.clone()),
                filter: StateSpace::from_system(&filter),
                continuous,
                least_order: f.least_order.unwrap_or(q.order()),
                poles: f.poles.clone(),
                dc_gains: f.dc_gains.clone().unwrap_or_else(|| vec![0.0; mf]),
                threshold: p.threshold(i),
                evidence: f.checks.iter().map(Evidence::of).collect(),
                discretization_error: derr,
                rounded_to_zero,
            });
        }
        Ok(FilterBank(BankData {
            schema: BANK_SCHEMA.into(),
            name: p.name.clone(),
            model: p.model.clone(),
            operating_point: r.operating_point.clone(),
            inputs,
            faults,
            sample_time,
            discretization,
            evaluation: p.evaluation,
            options: p.options.clone(),
            tolerances: r.tolerances.clone(),
            provenance: Provenance {
                tool: "fdic".into(),
                version: version.into(),
                source_hash: fnv1a64(source),
                spec_hash: fnv1a64(&outcome.spec_source),
            },
            plant: StoredSystem::of(sys),
            unreduced: outcome
                .unreduced
                .as_ref()
                .map(|(s, b)| (StoredSystem::of(s), *b)),
            residuals,
        }))
    }

    /// What the model file `src` fixes of the bank, checked: it is the file
    /// the bank was made from (its FNV-1a), and each input's unit, SI scale
    /// and operating-point offset are the model's at the bank's operating
    /// point (re-derived: the model lowered and its point solved again).
    pub fn check_against_model(&self, src: &str) -> Result<(), BankError> {
        let bad = |m: String| Err(BankError::Invalid(m));
        if fnv1a64(src) != self.0.provenance.source_hash {
            return bad(format!(
                "the bank was made from another model file (FNV-1a {}, this file {})\n  help: regenerate the bank from this file with `fdic synthesize`",
                self.0.provenance.source_hash,
                fnv1a64(src)
            ));
        }
        let file = fdic_grammar::parse(src).map_err(|d| {
            BankError::Invalid(format!("the model file does not parse: {}", d.message))
        })?;
        let mut m = crate::lower::lower(&file, &self.0.model).map_err(|ds| {
            BankError::Invalid(format!(
                "model `{}`: {}",
                self.0.model,
                ds.first()
                    .map_or("does not lower".to_string(), |d| d.message.clone())
            ))
        })?;
        let op = self.0.operating_point.as_str();
        let named =
            m.operating_points.iter().any(|p| p.name == op) || m.trims.iter().any(|t| t.name == op);
        let lin = crate::linearize(&mut m, named.then_some(op))
            .map_err(|d| BankError::Invalid(format!("at `{op}`: {}", d.message)))?;
        let pair = |sig: &crate::model::Signal, v: f64| (sig.clone(), v);
        let outputs: Vec<_> = m
            .outputs
            .iter()
            .zip(&lin.operating_point.y)
            .map(|(o, &v)| pair(&o.signal, v))
            .collect();
        let inputs: Vec<_> = m
            .inputs
            .iter()
            .zip(&lin.operating_point.point.u)
            .map(|(i, &v)| pair(&i.signal, v))
            .collect();
        // The same derivation as when the bank was made.
        let expected = bank_inputs_of(&self.plant(), &outputs, &inputs);
        for (bi, want) in self.0.inputs.iter().zip(&expected) {
            let same = bi.unit == want.unit
                && (bi.scale - want.scale).abs() <= 1e-12 * want.scale
                && (bi.offset - want.offset).abs() <= 1e-9 * (1.0 + want.offset.abs());
            if !same {
                return bad(format!(
                    "input `{}` is stored as [{}] (scale {:e}, offset {:e}); the model has [{}] (scale {:e}) and {:e} at `{op}`\n  help: regenerate the bank with `fdic synthesize`",
                    bi.name,
                    bi.unit.as_deref().unwrap_or("1"),
                    bi.scale,
                    bi.offset,
                    want.unit.as_deref().unwrap_or("1"),
                    want.scale,
                    want.offset
                ));
            }
        }
        Ok(())
    }

    /// The bank as `fdic.bank/3` JSON (numbers in round-trip precision).
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).expect("a bank serializes (all numbers finite)")
    }

    /// A bank written earlier, verified again: every continuous filter (or
    /// discrete filter of a discrete design) against the stored synthesis
    /// model with the stored options, every discretized filter against the
    /// discretization of its continuous filter.
    pub fn from_json(text: &str) -> Result<FilterBank, BankError> {
        let mut b: BankData =
            serde_json::from_str(text).map_err(|e| BankError::Invalid(e.to_string()))?;
        if b.schema != BANK_SCHEMA && b.schema != BANK_SCHEMA_V2 {
            return Err(BankError::Invalid(format!(
                "schema `{}`, expected `{BANK_SCHEMA}`",
                b.schema
            )));
        }
        b.schema = BANK_SCHEMA.into();
        check_fields(&b)?;
        let plant = b.plant.system()?;
        check_discreteness(&b, &plant)?;
        let unreduced = match &b.unreduced {
            Some((s, bound)) => Some((s.system()?, *bound)),
            None => None,
        };
        let names: Vec<String> = b.inputs.iter().map(|i| i.name.clone()).collect();
        let expected: Vec<String> = plant
            .output_names
            .iter()
            .chain(&plant.input_names[plant.groups.ranges()[0].1.clone()])
            .cloned()
            .collect();
        if names != expected {
            return Err(BankError::Invalid(format!(
                "the bank's inputs ({}) are not the plant's measured outputs and known inputs ({})",
                names.join(", "),
                expected.join(", ")
            )));
        }
        if b.faults.len() != plant.groups.faults {
            return Err(BankError::Invalid(
                "fault names do not fit the plant".into(),
            ));
        }
        if b.residuals.is_empty() {
            return Err(BankError::Invalid("the bank has no residuals".into()));
        }
        if let Err((what, hint)) = b.evaluation.check() {
            return Err(BankError::Invalid(format!(
                "evaluation alpha = {}, beta = {}, gamma = {}, persistence {}: {what}\n  help: {hint}",
                b.evaluation.alpha, b.evaluation.beta, b.evaluation.gamma, b.evaluation.persistence
            )));
        }
        for (i, bi) in b.inputs.iter().enumerate() {
            let want = if i < plant.noutputs() {
                InputKind::Measured
            } else {
                InputKind::Known
            };
            if bi.kind != want {
                return Err(BankError::Invalid(format!(
                    "input `{}` is stored as {:?}; it is a {} of the plant",
                    bi.name,
                    bi.kind,
                    if want == InputKind::Measured {
                        "measured output"
                    } else {
                        "known input"
                    }
                )));
            }
        }
        for r in &b.residuals {
            let bad = |m: String| BankError::Invalid(format!("residual {}: {m}", r.name));
            if r.signature.len() != b.faults.len() {
                return Err(bad("its signature does not fit the faults".into()));
            }
            if !(r.threshold > 0.0 && r.threshold.is_finite()) {
                return Err(bad("the threshold must be positive".into()));
            }
            let filter = r.filter.to_system(&names)?;
            if filter.noutputs() != 1 {
                return Err(bad("a residual has one output".into()));
            }
            let verified = match (&r.continuous, b.discretization) {
                (Some(c), Some(method @ (Discretization::Zoh | Discretization::Tustin { .. }))) => {
                    let cq = c.to_system(&names)?;
                    let ts = b.sample_time.ok_or_else(|| bad("no sample time".into()))?;
                    let m = match method {
                        Discretization::Tustin { prewarp } => Method::Tustin(prewarp),
                        _ => Method::Zoh,
                    };
                    let again = c2d(&cq, ts, m, &b.options.tol).map_err(|e| bad(e.to_string()))?;
                    let dev = response_distance(&again, &filter);
                    if dev > STORED_DISCRETE_AGREEMENT {
                        return Err(bad(format!(
                            "the discrete filter differs from the discretized continuous filter by {dev:.2e} (relative)"
                        )));
                    }
                    let (leak, gain) =
                        sampled_plant_check(&plant, &filter, &r.signature, &b.options.tol)
                            .map_err(bad)?;
                    if leak.is_nan() || leak > SAMPLED_LEAK_LIMIT * gain {
                        return Err(bad(format!(
                            "on the sampled plant the discrete filter leaks {leak:.3e} per unit known input or disturbance against its weakest fault response {gain:.3e} (limit {SAMPLED_LEAK_LIMIT} of it)"
                        )));
                    }
                    cq
                }
                (None, _) => filter.clone(),
                _ => return Err(bad("a continuous filter without its discretization".into())),
            };
            let v = match &unreduced {
                Some((full, bound)) => verify_reduced(
                    full,
                    &plant,
                    *bound,
                    &verified,
                    &r.signature,
                    r.least_order,
                    &b.options,
                ),
                None => verify(&plant, &verified, &r.signature, r.least_order, &b.options),
            };
            if !v.passed() {
                return Err(bad(format!(
                    "fails verification: {}",
                    v.failures().join("; ")
                )));
            }
        }
        Ok(FilterBank(b))
    }
}

/// The largest stored matrix dimension a bank file may declare (orders,
/// inputs, outputs): far above any synthesis model, far below what would
/// exhaust memory when the matrices are built.
const MAX_STORED_DIM: usize = 10_000;

/// What the language guarantees of a bank's names and numbers, checked on a
/// stored bank before anything is built from it: names are names of the
/// language (they reach generated code and its comments), units parse and
/// their SI scale is the stored one (a scale is the provenance of a unit,
/// not a free number), offsets, thresholds and the sample time are finite,
/// the evaluation is one the language accepts.
fn check_fields(b: &BankData) -> Result<(), BankError> {
    let bad = |m: String| Err(BankError::Invalid(m));
    let shown = |t: &str| t.escape_debug().to_string();
    for (what, name) in [
        ("bank name", &b.name),
        ("model name", &b.model),
        ("operating point", &b.operating_point),
    ] {
        if !fdic_grammar::is_path(name) {
            return bad(format!(
                "the {what} `{}` is not a name of the language",
                shown(name)
            ));
        }
    }
    let p = &b.provenance;
    let hex = |h: &str| h.len() == 16 && h.chars().all(|c| c.is_ascii_hexdigit());
    if p.tool != "fdic"
        || !hex(&p.source_hash)
        || !hex(&p.spec_hash)
        || p.version.is_empty()
        || p.version.len() > 64
        || !p
            .version
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || ".+-_".contains(c))
    {
        return bad("the provenance is not one fdic writes (tool `fdic`, a version, two 16-digit FNV-1a hashes)".into());
    }
    if b.tolerances.chars().any(|c| c.is_control()) || b.tolerances.len() > 1000 {
        return bad("the tolerance summary is not one fdic writes".into());
    }
    let mut seen = std::collections::HashSet::new();
    for bi in &b.inputs {
        if !fdic_grammar::is_path(&bi.name) {
            return bad(format!(
                "input `{}` is not a name of the language",
                shown(&bi.name)
            ));
        }
        if !seen.insert(bi.name.as_str()) {
            return bad(format!("input `{}` appears twice", bi.name));
        }
        let si = match &bi.unit {
            None => 1.0,
            Some(u) => {
                crate::units::parse_text(u)
                    .map_err(|e| BankError::Invalid(format!("input `{}`: {e}", bi.name)))?
                    .scale
            }
        };
        if !(bi.scale.is_finite() && (bi.scale - si).abs() <= 1e-12 * si) {
            return bad(format!(
                "input `{}`: scale {:e} for the unit [{}], whose SI scale is {si:e}\n  help: a bank input's scale is fixed by its unit; regenerate the bank with `fdic synthesize`",
                bi.name,
                bi.scale,
                bi.unit.as_deref().unwrap_or("1"),
            ));
        }
        if !bi.offset.is_finite() {
            return bad(format!(
                "input `{}`: the operating-point offset is not finite",
                bi.name
            ));
        }
    }
    let mut seen = std::collections::HashSet::new();
    for f in &b.faults {
        if !fdic_grammar::is_path(f) {
            return bad(format!(
                "fault `{}` is not a name of the language",
                shown(f)
            ));
        }
        if !seen.insert(f.as_str()) {
            return bad(format!("fault `{f}` appears twice"));
        }
    }
    let mut seen = std::collections::HashSet::new();
    for r in &b.residuals {
        if !fdic_grammar::is_path(&r.name) || !seen.insert(r.name.as_str()) {
            return bad(format!(
                "residual `{}` is not a name of the language, or appears twice",
                shown(&r.name)
            ));
        }
        for (what, ss) in [
            ("filter", Some(&r.filter)),
            ("continuous filter", r.continuous.as_ref()),
        ] {
            let Some(ss) = ss else { continue };
            let (n, m, q) = (ss.a.len(), ss.b.first().map_or(0, Vec::len), ss.c.len());
            if n > MAX_STORED_DIM || m > MAX_STORED_DIM || q > MAX_STORED_DIM {
                return bad(format!("residual {}: the {what} is larger than {MAX_STORED_DIM} states, inputs or outputs", r.name));
            }
        }
    }
    let (n, m, q) = (b.plant.a.len(), b.plant.inputs.len(), b.plant.outputs.len());
    if n > MAX_STORED_DIM || m > MAX_STORED_DIM || q > MAX_STORED_DIM {
        return bad(format!(
            "the stored plant is larger than {MAX_STORED_DIM} states, inputs or outputs"
        ));
    }
    for name in b
        .plant
        .states
        .iter()
        .chain(&b.plant.inputs)
        .chain(&b.plant.outputs)
    {
        if !fdic_grammar::is_path(name) {
            return bad(format!(
                "the plant's signal `{}` is not a name of the language",
                shown(name)
            ));
        }
    }
    let o = &b.options;
    let tols = [
        o.tol.rtol.unwrap_or(0.0),
        o.tol.atol_abcd,
        o.tol.atol_e,
        o.fd_tol,
        o.fd_gain_tol,
    ];
    if !tols.iter().all(|t| t.is_finite() && *t >= 0.0) {
        return bad(
            "the stored tolerances must be finite and nonnegative (as in the language)".into(),
        );
    }
    Ok(())
}

/// The time base of a stored bank, re-derived from its discretization: a
/// continuous bank has continuous filters on a continuous plant; a sampled
/// one (`zoh`, `tustin`) discrete filters at the sample time with their
/// continuous originals on a continuous plant; a discrete design discrete
/// filters on the plant sampled at the same time. A filter stored in the
/// wrong time base would run (in generated code) as another filter.
fn check_discreteness(b: &BankData, plant: &DescriptorSystem) -> Result<(), BankError> {
    let bad = |m: String| Err(BankError::Invalid(m));
    if let Some(ts) = b.sample_time {
        if !(ts.is_finite() && ts > 0.0) {
            return bad(format!(
                "the sample time {ts:e} s is not a positive duration"
            ));
        }
    }
    if let Some(Discretization::Tustin { prewarp: Some(w) }) = b.discretization {
        if !(w.is_finite() && w > 0.0) {
            return bad("the Tustin prewarp frequency must be positive".into());
        }
    }
    let same = |a: Option<f64>, b: Option<f64>| match (a, b) {
        (Some(x), Some(y)) => (x - y).abs() <= 1e-12 * y.abs(),
        (None, None) => true,
        _ => false,
    };
    let ts = b.sample_time;
    for r in &b.residuals {
        let fts = r.filter.ts;
        let cts = r.continuous.as_ref().map(|c| c.ts);
        let ok = match b.discretization {
            None => ts.is_none() && fts.is_none() && cts.is_none() && plant.ts.is_none(),
            Some(Discretization::Design) => {
                ts.is_some() && same(fts, ts) && cts.is_none() && same(plant.ts, ts)
            }
            Some(Discretization::Zoh | Discretization::Tustin { .. }) => {
                ts.is_some() && same(fts, ts) && cts == Some(None) && plant.ts.is_none()
            }
        };
        if !ok {
            let show = |t: Option<f64>| {
                t.map_or("continuous".to_string(), |t| format!("sampled at {t:e} s"))
            };
            return bad(format!(
                "residual {}: its filter is {} and its stored continuous filter {} on a {} plant, which is not what a bank {} has\n  help: a bank file is written by `fdic synthesize`; regenerate it rather than edit it",
                r.name,
                show(fts),
                cts.map_or("absent".to_string(), show),
                show(plant.ts),
                match (b.discretization, ts) {
                    (None, _) | (_, None) => "in continuous time".to_string(),
                    (Some(d), Some(t)) => format!("sampled at {t:e} s ({})", d.describe()),
                }
            ));
        }
    }
    Ok(())
}

/// The bank's inputs: the synthesis model's measured outputs, then its
/// known inputs, with units, SI scales and operating-point values.
fn bank_inputs(o: &Outcome) -> Vec<BankInput> {
    bank_inputs_of(&o.system, &o.outputs, &o.inputs)
}

/// The bank inputs of a synthesis model `sys` (its measured outputs, then
/// its known inputs), with units, SI scales and offsets from the model's
/// signals and their values at the operating point (`outputs`, `inputs`).
fn bank_inputs_of(
    sys: &DescriptorSystem,
    outputs: &[(crate::model::Signal, f64)],
    inputs: &[(crate::model::Signal, f64)],
) -> Vec<BankInput> {
    let lookup = |pool: &[(crate::model::Signal, f64)], name: &str| {
        pool.iter()
            .find(|(s, _)| s.name == name)
            .map(|(s, v)| (s.unit.clone(), s.scale, *v / s.scale))
            .unwrap_or((None, 1.0, 0.0))
    };
    let mut out = Vec::new();
    for y in &sys.output_names {
        let (unit, scale, offset) = lookup(outputs, y);
        out.push(BankInput {
            name: y.clone(),
            kind: InputKind::Measured,
            unit,
            scale,
            offset,
        });
    }
    for u in &sys.input_names[sys.groups.ranges()[0].1.clone()] {
        let (unit, scale, offset) = lookup(inputs, u);
        out.push(BankInput {
            name: u.clone(),
            kind: InputKind::Known,
            unit,
            scale,
            offset,
        });
    }
    out
}

/// `(Uᵀ A U, Uᵀ B, C U, D)` with `A = U S Uᵀ` the real Schur form.
/// A stable continuous filter in balanced coordinates (equal, diagonal
/// gramians: every state as reachable as it is observable), the
/// realization whose finite-precision evaluation is the least sensitive
/// and which does not depend on the realization synthesis produced; any
/// other filter (or one whose balancing loses the order) as it is.
fn balanced_coordinates(q: &DescriptorSystem) -> DescriptorSystem {
    use crate::numerics::reduction::{balanced_truncation, OrderChoice};
    if q.ts.is_some() || q.order() == 0 || q.e.is_some() {
        return q.clone();
    }
    match balanced_truncation(q, OrderChoice::Order(q.order()), &Default::default()) {
        Ok(r) if r.sys.order() == q.order() && r.unstable_order == 0 && r.sys.e.is_none() => {
            let mut out = r.sys;
            out.input_names = q.input_names.clone();
            out.output_names = q.output_names.clone();
            out.groups = q.groups;
            out
        }
        _ => q.clone(),
    }
}

fn schur_realization(q: &DescriptorSystem) -> DescriptorSystem {
    if q.order() == 0 {
        return q.clone();
    }
    let f = crate::numerics::schur::real_schur(q.a.as_ref());
    let u = &f.q;
    let mut out = q.clone();
    out.a = f.s.clone();
    out.b = u.transpose() * &q.b;
    out.c = &q.c * u;
    out
}

/// Frequency points (rad/s) on `[0, band]`: zero and a logarithmic grid.
fn band_grid(band: f64, n: usize) -> Vec<f64> {
    let lo = band * 1e-4;
    std::iter::once(0.0)
        .chain((0..n).map(|k| lo * (band / lo).powf(k as f64 / (n - 1) as f64)))
        .collect()
}

fn response(g: &DescriptorSystem, w: f64) -> Vec<C64> {
    let lambda = match g.ts {
        Some(t) => C64::new((w * t).cos(), (w * t).sin()),
        None => C64::new(0.0, w),
    };
    g.eval(lambda)
        .map(|rows| rows.into_iter().flatten().collect())
        .unwrap_or_else(|| vec![C64::new(f64::INFINITY, 0.0); g.noutputs() * g.ninputs()])
}

fn norm(v: &[C64]) -> f64 {
    v.iter()
        .map(|z| z.re * z.re + z.im * z.im)
        .sum::<f64>()
        .sqrt()
}

fn diff(a: &[C64], b: &[C64]) -> Vec<C64> {
    a.iter().zip(b).map(|(x, y)| *x - *y).collect()
}

/// `max_ω ‖G₁ − G₂‖ / max_ω ‖G₁‖` over a grid to Nyquist (discrete pair).
fn response_distance(g1: &DescriptorSystem, g2: &DescriptorSystem) -> f64 {
    let ts = g1.ts.unwrap_or(1.0);
    let grid = band_grid(std::f64::consts::PI / ts * 0.999, 60);
    let (mut num, mut den) = (0.0f64, 0.0f64);
    for &w in &grid {
        let (a, b) = (response(g1, w), response(g2, w));
        num = num.max(norm(&diff(&a, &b)));
        den = den.max(norm(&a));
    }
    num / den.max(f64::MIN_POSITIVE)
}

/// Aliases summed in the ZOH bound (the terms beyond decay as `1/k²` for a
/// strictly proper filter).
const ZOH_ALIASES: i32 = 64;

/// The error of a discretized filter on `[0, ω_b]`, `ω_b = π/(10T)`.
///
/// Bounds (relative to the continuous peak gain `max ‖Q(jω)‖` on the band):
/// * ZOH, from `Q_d(e^{jωT}) = D + Σ_k H(j(ω + kω_s)) h(ω + kω_s)` with
///   `H = Q − D`, `h(ν) = (1 − e^{−jνT})/(jνT)` (the hold), by the triangle
///   inequality: `‖H(jω)‖ |1 − h(ω)| + Σ_{0<|k|≤64} ‖H(j(ω+kω_s))‖ |h(ω+kω_s)|`.
/// * Tustin: `Q_d(e^{jωT}) = Q(jω̃)` exactly with `ω̃ = α tan(ωT/2)`, so the
///   error is at most `max ‖dQ/dω‖ · max |ω̃ − ω|` over the band's image
///   (the derivative from differences on a grid 20 times finer).
pub fn discretization_error(
    q: &DescriptorSystem,
    qd: &DescriptorSystem,
    method: Method,
) -> DiscretizationError {
    let ts = qd.ts.expect("a discrete filter");
    let band = std::f64::consts::PI / (10.0 * ts);
    let grid = band_grid(band, 200);
    let (mut measured, mut peak) = (0.0f64, 0.0f64);
    for &w in &grid {
        let (c, d) = (response(q, w), response(qd, w));
        measured = measured.max(norm(&diff(&c, &d)));
        peak = peak.max(norm(&c));
    }
    let peak = peak.max(f64::MIN_POSITIVE);
    let dvec: Vec<C64> = (0..q.noutputs())
        .flat_map(|i| (0..q.ninputs()).map(move |j| (i, j)))
        .map(|(i, j)| C64::real(q.d[(i, j)]))
        .collect();
    let bound = match method {
        Method::Zoh => {
            let ws = 2.0 * std::f64::consts::PI / ts;
            let hold = |nu: f64| -> C64 {
                if nu.abs() < 1e-300 {
                    return C64::ONE;
                }
                let x = nu * ts;
                // (1 − e^{−jx}) / (jx) = (sin x + j(cos x − 1)) / x
                C64::new(x.sin() / x, (x.cos() - 1.0) / x)
            };
            grid.iter()
                .map(|&w| {
                    let h0 = norm(&diff(&response(q, w), &dvec));
                    let mut b = h0 * (C64::ONE - hold(w)).abs();
                    for k in (-ZOH_ALIASES..=ZOH_ALIASES).filter(|&k| k != 0) {
                        let nu = w + f64::from(k) * ws;
                        b += norm(&diff(&response(q, nu), &dvec)) * hold(nu).abs();
                    }
                    b
                })
                .fold(0.0, f64::max)
        }
        Method::Tustin(prewarp) => {
            let alpha = match prewarp {
                Some(w) => w / (w * ts / 2.0).tan(),
                None => 2.0 / ts,
            };
            let warp = |w: f64| alpha * (w * ts / 2.0).tan();
            let top = warp(band).max(band);
            let fine = 4000;
            let mut slope = 0.0f64;
            let mut prev = response(q, 0.0);
            for k in 1..=fine {
                let w = top * k as f64 / fine as f64;
                let cur = response(q, w);
                slope = slope.max(norm(&diff(&cur, &prev)) / (top / fine as f64));
                prev = cur;
            }
            let shift = grid
                .iter()
                .map(|&w| (warp(w) - w).abs())
                .fold(0.0, f64::max);
            // A safety factor of 2 on the sampled derivative.
            2.0 * slope * shift
        }
    };
    let dc0 = response(q, 0.0);
    let dcd = response(qd, 0.0);
    DiscretizationError {
        band,
        measured: measured / peak,
        bound: bound / peak,
        dc: diff(&dc0, &dcd).iter().map(|z| z.abs()).fold(0.0, f64::max) / peak,
        sampled_leak: 0.0,
        sampled_fault_gain: 0.0,
    }
}

/// The first nonzero column of each row of a row-major square matrix (its
/// length if none): where the quasi-triangular step's sums start.
pub fn row_starts(a: &[Vec<f64>]) -> Vec<usize> {
    a.iter()
        .map(|row| row.iter().position(|&x| x != 0.0).unwrap_or(row.len()))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn system(a: [[f64; 2]; 2], b: [f64; 2], c: [f64; 2]) -> DescriptorSystem {
        DescriptorSystem::standard(
            Mat::from_fn(2, 2, |i, j| a[i][j]),
            Mat::from_fn(2, 1, |i, _| b[i]),
            Mat::from_fn(1, 2, |_, j| c[j]),
            Mat::zeros(1, 1),
        )
    }

    /// Rounding residue is emitted as 0 when the transfer matrix does not
    /// change; a small entry that matters (it meets a large one) is kept.
    #[test]
    fn rounding_residue_is_zeroed_only_where_it_changes_nothing() {
        let q = system([[-1.0, 3e-15], [0.0, -2.0]], [1.0, 1.0], [1.0, 1.0]);
        let (r, n) = round_negligible(&q);
        assert_eq!(n, 1);
        assert_eq!(r.a[(0, 1)], 0.0);
        let z = crate::numerics::complex::C64::new(0.1, 1.0);
        let (x, y) = (r.eval(z).unwrap()[0][0], q.eval(z).unwrap()[0][0]);
        assert!((x - y).abs() <= 1e-12 * y.abs());
        // B's 1e-13 entry carries the whole second mode through C's 1e13.
        let q = system([[-1.0, 0.0], [0.0, -2.0]], [1.0, 1e-13], [1e-3, 1e13]);
        let (r, n) = round_negligible(&q);
        assert_eq!(n, 0);
        assert_eq!(r.b[(1, 0)], 1e-13);
    }
}
