//! What `pole`, `tzero`, `minreal` and `dcgain` tell a MATLAB user, for one
//! descriptor system, in one serializable report.

use super::complex::C64;
use super::descriptor::DescriptorSystem;
use super::error::NumError;
use super::ops::dc_gain_entries_with;
use super::pencil::{kronecker_form, system_poles, system_zeros};
use super::realization::{irreducible_parts, irreducible_parts_of_form};
use super::tolerances::Tolerances;
use serde::Serialize;

#[derive(Clone, Debug, Serialize)]
pub struct Inspection {
    pub order: usize,
    pub rank_e: usize,
    pub discrete: bool,
    pub sample_time: Option<f64>,
    pub inputs: usize,
    pub outputs: usize,
    /// Normal rank of the transfer-function matrix.
    pub normal_rank: usize,
    /// Finite poles, sorted by real part then imaginary part.
    pub finite_poles: Vec<C64>,
    /// Number of infinite poles (impulsive modes), `Σ (d − 1)` over the
    /// infinite elementary divisors of `A − λE`.
    pub infinite_poles: usize,
    /// Non-dynamic modes (infinite divisors of degree 1).
    pub nondynamic_modes: usize,
    /// Finite zeros (transmission, input- and output-decoupling), sorted.
    pub finite_zeros: Vec<C64>,
    /// `infinite_zeros[i]` = number of infinite zeros of degree `i + 1`.
    pub infinite_zeros: Vec<usize>,
    pub right_kronecker_indices: Vec<usize>,
    pub left_kronecker_indices: Vec<usize>,
    /// Order of an irreducible realization (controllable and observable,
    /// finite and infinite) and of a minimal one (non-dynamic modes removed
    /// when the system is proper).
    pub irreducible_order: usize,
    pub minimal_order: usize,
    pub proper: bool,
    pub stability: Stability,
    /// `G(0)` (continuous) or `G(1)` (discrete), by rows, per entry
    /// (MATLAB's `dcgain`): `±∞` (JSON `"inf"`, `"-inf"`) where the entry
    /// diverges ([`super::ops::dc_gain_entries`]).
    #[serde(serialize_with = "serialize_gain_rows")]
    pub dc_gain: Vec<Vec<f64>>,
}

#[derive(Clone, Debug, Serialize)]
pub struct Stability {
    pub stable: bool,
    /// Largest real part (continuous) or largest modulus (discrete) of the finite poles.
    #[serde(serialize_with = "serialize_opt_number")]
    pub abscissa: Option<f64>,
    /// Poles on or beyond the stability boundary (`Re λ ≥ −√ε`, discrete `|λ| ≥ 1 − √ε`).
    pub unstable_poles: usize,
}

fn sorted(mut v: Vec<C64>) -> Vec<C64> {
    v.sort_by(|a, b| a.re.total_cmp(&b.re).then(a.im.total_cmp(&b.im)));
    v
}

/// Inspect a descriptor system (see the fields of [`Inspection`]).
pub fn inspect(sys: &DescriptorSystem, tol: &Tolerances) -> Result<Inspection, NumError> {
    let n = sys.order();
    // With E, one staircase of A − λE gives the poles and the irreducible
    // parts (the same rank decisions: the form only adds Q and Z).
    let form = sys
        .e
        .as_ref()
        .map(|e| kronecker_form(sys.a.as_ref(), e.as_ref(), tol));
    let poles = match &form {
        Some(f) => f.structure.clone(),
        None => system_poles(sys, tol),
    };
    if !poles.is_regular() {
        return Err(NumError::Undefined(
            "the pencil A − λE is singular: the model does not determine its states".into(),
        ));
    }
    let zeros = system_zeros(sys, tol);
    let parts = match &form {
        Some(f) => irreducible_parts_of_form(sys, f, tol)?,
        None => irreducible_parts(sys, tol)?,
    };
    let proper = parts.is_proper(tol.threshold_e(1.0, n).max(1e-12));
    let irreducible_order = parts.order();
    let minimal_order = if proper {
        parts.a_f.nrows()
    } else {
        irreducible_order
    };
    let discrete = sys.ts.is_some();
    let finite_poles = sorted(poles.finite_eigenvalues.clone());
    let abscissa = finite_poles
        .iter()
        .map(|z| if discrete { z.abs() } else { z.re })
        .fold(None, |acc: Option<f64>, x| {
            Some(acc.map_or(x, |a| a.max(x)))
        });
    // The boundary is widened by √ε (Varga's default stability margin), so a
    // numerically zero pole of an integrator counts as on the boundary.
    let margin = f64::EPSILON.sqrt();
    let unstable_poles = finite_poles
        .iter()
        .filter(|z| {
            if discrete {
                z.abs() >= 1.0 - margin
            } else {
                z.re >= -margin
            }
        })
        .count();
    let infinite_poles = poles.infinite_divisors.iter().map(|d| d - 1).sum();
    let m = dc_gain_entries_with(sys, tol, &poles.finite_eigenvalues);
    let dc: Vec<Vec<f64>> = (0..m.nrows())
        .map(|i| (0..m.ncols()).map(|j| m[(i, j)]).collect())
        .collect();
    Ok(Inspection {
        order: n,
        rank_e: n - poles.infinite_divisors.len(),
        discrete,
        sample_time: sys.ts,
        inputs: sys.ninputs(),
        outputs: sys.noutputs(),
        normal_rank: zeros.normal_rank,
        finite_poles,
        infinite_poles,
        nondynamic_modes: poles.infinite_divisors.iter().filter(|&&d| d == 1).count(),
        finite_zeros: sorted(zeros.finite.clone()),
        infinite_zeros: zeros.infinite.clone(),
        right_kronecker_indices: zeros.right_indices.clone(),
        left_kronecker_indices: zeros.left_indices.clone(),
        irreducible_order,
        minimal_order,
        proper,
        stability: Stability {
            stable: unstable_poles == 0 && infinite_poles == 0,
            abscissa,
            unstable_poles,
        },
        dc_gain: dc,
    })
}

/// A gain for JSON: the number, or `"inf"` / `"-inf"` (`"nan"`) where it is not finite.
pub fn gain_value(x: f64) -> serde_json::Value {
    if x.is_finite() {
        serde_json::json!(x)
    } else if x.is_nan() {
        serde_json::json!("nan")
    } else if x > 0.0 {
        serde_json::json!("inf")
    } else {
        serde_json::json!("-inf")
    }
}

/// Serialize a number with [`gain_value`] (non-finite values as strings,
/// never JSON's silent `null`).
pub fn serialize_number<S: serde::Serializer>(x: &f64, s: S) -> Result<S::Ok, S::Error> {
    use serde::Serialize;
    gain_value(*x).serialize(s)
}

/// Serialize an optional number with [`gain_value`] (`None` is `null`).
pub fn serialize_opt_number<S: serde::Serializer>(
    x: &Option<f64>,
    s: S,
) -> Result<S::Ok, S::Error> {
    use serde::Serialize;
    x.map(gain_value).serialize(s)
}

/// Serialize rows of gains with [`gain_value`].
pub fn serialize_gain_rows<S: serde::Serializer>(
    rows: &[Vec<f64>],
    s: S,
) -> Result<S::Ok, S::Error> {
    use serde::Serialize;
    let v: Vec<Vec<serde_json::Value>> = rows
        .iter()
        .map(|r| r.iter().map(|&x| gain_value(x)).collect())
        .collect();
    v.serialize(s)
}

/// Serialize optional gains with [`gain_value`].
pub fn serialize_gains<S: serde::Serializer>(
    g: &Option<Vec<f64>>,
    s: S,
) -> Result<S::Ok, S::Error> {
    use serde::Serialize;
    g.as_ref()
        .map(|r| r.iter().map(|&x| gain_value(x)).collect::<Vec<_>>())
        .serialize(s)
}
