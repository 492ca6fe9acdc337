//! Discretization of continuous-time systems: zero-order hold and Tustin
//! (bilinear, with optional frequency prewarping).
//!
//! * ZOH (exact for piecewise-constant inputs): `[A_d B_d; 0 I] = exp([A B; 0 0] T)`,
//!   `C_d = C`, `D_d = D`. The matrix exponential is the scaling-and-squaring
//!   Padé(13) method of Higham (2005). Proper descriptor systems are first
//!   brought to standard form (their non-dynamic part is instantaneous, so
//!   this is exact); improper systems have no ZOH equivalent (error).
//! * Tustin: `s = α (z − 1)/(z + 1)` with `α = 2/T`, or `α = ω/tan(ωT/2)`
//!   with prewarping at ω (the responses agree exactly at ω). For a
//!   descriptor system, with `E_d = αE − A` nonsingular (α is not a pole),
//!   the exact result is `(z E_d − (αE + A))⁻¹` realized as
//!   `E_d, A_d = αE + A, B_d = 2α E E_d⁻¹ B, C_d = C, D_d = D + C E_d⁻¹ B`.
//!
//! Reference: MATLAB `c2d`; Franklin, Powell & Workman, *Digital Control*, §4.3, §6.3.

use super::descriptor::DescriptorSystem;
use super::error::NumError;
use super::tolerances::Tolerances;
use faer::linalg::solvers::{DenseSolveCore, Solve};
use faer::Mat;

/// Discretization method.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Method {
    Zoh,
    /// Tustin; `Some(ω)` prewarps at ω rad/s.
    Tustin(Option<f64>),
}

/// `exp(M)` by scaling and squaring with the degree-13 Padé approximant.
pub fn expm(m: &Mat<f64>) -> Mat<f64> {
    let n = m.nrows();
    const B: [f64; 14] = [
        64764752532480000.0,
        32382376266240000.0,
        7771770303897600.0,
        1187353796428800.0,
        129060195264000.0,
        10559470521600.0,
        670442572800.0,
        33522128640.0,
        1323241920.0,
        40840800.0,
        960960.0,
        16380.0,
        182.0,
        1.0,
    ];
    let theta13 = 5.371920351148152;
    let norm = super::linalg::norm1(m.as_ref());
    let s = if norm > theta13 {
        (norm / theta13).log2().ceil() as i32
    } else {
        0
    };
    let a = m * (0.5f64).powi(s);
    let id = Mat::<f64>::identity(n, n);
    let a2 = &a * &a;
    let a4 = &a2 * &a2;
    let a6 = &a4 * &a2;
    let u_in = &a6 * (&a6 * B[13] + &a4 * B[11] + &a2 * B[9])
        + &a6 * B[7]
        + &a4 * B[5]
        + &a2 * B[3]
        + &id * B[1];
    let u = &a * u_in;
    let v = &a6 * (&a6 * B[12] + &a4 * B[10] + &a2 * B[8])
        + &a6 * B[6]
        + &a4 * B[4]
        + &a2 * B[2]
        + &id * B[0];
    let mut r = (&v - &u).partial_piv_lu().solve(&v + &u);
    for _ in 0..s {
        r = &r * &r;
    }
    r
}

/// The discrete-time equivalent with sample time `ts`.
pub fn c2d(
    g: &DescriptorSystem,
    ts: f64,
    method: Method,
    tol: &Tolerances,
) -> Result<DescriptorSystem, NumError> {
    if g.ts.is_some() {
        return Err(NumError::Undefined("the system is already discrete".into()));
    }
    if !(ts > 0.0 && ts.is_finite()) {
        return Err(NumError::Undefined(format!(
            "sample time must be positive, got {ts}"
        )));
    }
    match method {
        Method::Zoh => {
            let s = super::gss2ss(g, tol)?;
            let (n, m) = (s.order(), s.ninputs());
            let mut big = Mat::<f64>::zeros(n + m, n + m);
            big.submatrix_mut(0, 0, n, n).copy_from(&(&s.a * ts));
            big.submatrix_mut(0, n, n, m).copy_from(&(&s.b * ts));
            let ex = expm(&big);
            let mut d = s.clone();
            d.a = ex.submatrix(0, 0, n, n).to_owned();
            d.b = ex.submatrix(0, n, n, m).to_owned();
            d.ts = Some(ts);
            Ok(d)
        }
        Method::Tustin(prewarp) => {
            let alpha = match prewarp {
                Some(w) if w > 0.0 => {
                    if w * ts >= std::f64::consts::PI {
                        return Err(NumError::Undefined(format!(
                            "prewarp frequency {w} rad/s is above the Nyquist frequency {}",
                            std::f64::consts::PI / ts
                        )));
                    }
                    w / (w * ts / 2.0).tan()
                }
                _ => 2.0 / ts,
            };
            let e = g.e_matrix();
            let ed = &e * alpha - &g.a;
            let lu = ed.partial_piv_lu();
            let sv = super::linalg::singular_values(ed.as_ref());
            if sv.last().copied().unwrap_or(1.0)
                <= f64::EPSILON * sv.first().copied().unwrap_or(1.0) * (g.order().max(1) as f64)
            {
                return Err(NumError::Undefined(format!(
                    "α = {alpha} is a pole: the Tustin map is undefined"
                )));
            }
            let eb = lu.solve(&g.b);
            let mut d = g.clone();
            d.ts = Some(ts);
            if g.e.is_none() {
                // Standard form (balanced scaling): A_d = E_d⁻¹(αI + A),
                // B_d = √(2α) E_d⁻¹B, C_d = √(2α) C E_d⁻¹, D_d = D + C E_d⁻¹B.
                let edi = lu.inverse();
                let r = (2.0 * alpha).sqrt();
                d.a = &edi * (&e * alpha + &g.a);
                d.b = &eb * r;
                d.c = &g.c * &edi * r;
                d.d = &g.d + &g.c * &eb;
            } else {
                d.e = Some(ed.clone());
                d.a = &e * alpha + &g.a;
                d.b = &e * &eb * (2.0 * alpha);
                d.d = &g.d + &g.c * &eb;
            }
            Ok(d)
        }
    }
}
