//! The one tolerance type used by every structural decision (ranks, orders,
//! detectability). Defaults follow Varga's contract (`atol1`, `atol2`, `rtol`,
//! `fast`) in MatrixPencils.jl / DescriptorSystems.jl.

use serde::Serialize;

/// How numerical ranks are decided.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RankMethod {
    /// QR with column pivoting: rank = number of |R_ii| > tol (Varga's `fast = true`).
    ColumnPivotedQr,
    /// Singular values: rank = number of σ_i > tol (Varga's `fast = false`; slower, more reliable).
    Svd,
}

/// Tolerances for rank decisions.
///
/// A rank decision on a matrix `M` built from `A, B, C, D` counts singular
/// values (or pivots) above `max(atol_abcd, rtol · ‖M‖₁)`; on a matrix built
/// from `E`, above `max(atol_e, rtol · ‖E‖₁)`.
///
/// Defaults: `atol_abcd = 0`, `atol_e = 0`, `rtol = None` meaning `n · ε`
/// where `n` is the size of the problem at hand, and `RankMethod::Svd`.
/// The size is `n²` for the state-space staircases of an order-`n` system
/// (SLICOT TB01PD's `TOLDEF = N·N·ε`), and `rows · cols` for rank decisions
/// inside pencil reductions (SLICOT AG08BD's `TOLDEF`); see `pencil` for the
/// measurements that rule out a size linear in the dimensions.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, serde::Deserialize)]
pub struct Tolerances {
    pub atol_abcd: f64,
    pub atol_e: f64,
    /// Relative tolerance; `None` selects `n · ε` for an order-`n` problem.
    pub rtol: Option<f64>,
    pub rank: RankMethod,
}

impl Default for Tolerances {
    fn default() -> Self {
        Tolerances {
            atol_abcd: 0.0,
            atol_e: 0.0,
            rtol: None,
            rank: RankMethod::Svd,
        }
    }
}

impl Tolerances {
    /// The relative tolerance in force for a problem of order `n`.
    pub fn rtol_for(&self, n: usize) -> f64 {
        self.rtol.unwrap_or((n.max(1) as f64) * f64::EPSILON)
    }
    /// The absolute threshold for a matrix of 1-norm `norm` in a problem of order `n`.
    pub fn threshold(&self, norm: f64, n: usize) -> f64 {
        self.atol_abcd.max(self.rtol_for(n) * norm)
    }
    /// The absolute threshold for matrices built from `E`.
    pub fn threshold_e(&self, norm: f64, n: usize) -> f64 {
        self.atol_e.max(self.rtol_for(n) * norm)
    }
    /// Reject negative or non-finite values.
    pub fn validate(&self) -> Result<(), String> {
        for (name, v) in [
            ("atol_abcd", self.atol_abcd),
            ("atol_e", self.atol_e),
            ("rtol", self.rtol.unwrap_or(0.0)),
        ] {
            if !v.is_finite() || v < 0.0 {
                return Err(format!(
                    "tolerance `{name}` must be finite and non-negative, got {v}"
                ));
            }
        }
        Ok(())
    }
}

impl std::fmt::Display for Tolerances {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let rtol = self
            .rtol
            .map_or("size*eps".to_string(), |r| format!("{r:e}"));
        let m = match self.rank {
            RankMethod::Svd => "svd",
            RankMethod::ColumnPivotedQr => "column-pivoted qr",
        };
        write!(
            f,
            "atol(A,B,C,D) = {:e}, atol(E) = {:e}, rtol = {rtol}, rank decisions by {m}",
            self.atol_abcd, self.atol_e
        )
    }
}
