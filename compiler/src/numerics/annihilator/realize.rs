//! The filter of an element of an annihilator space with the poles a user
//! asks for: the same numerator over another denominator.

use super::super::descriptor::DescriptorSystem;
use super::super::error::NumError;

use faer::Mat;

/// Truncated power series in `t = λ − p` (complex coefficients).
mod series {
    use crate::numerics::complex::C64;
    pub fn mul(a: &[C64], b: &[C64]) -> Vec<C64> {
        let m = a.len();
        (0..m)
            .map(|t| (0..=t).fold(C64::ZERO, |acc, i| acc + a[i] * b[t - i]))
            .collect()
    }
    /// `x + t` truncated to `m` terms.
    pub fn linear(x: C64, m: usize) -> Vec<C64> {
        (0..m)
            .map(|t| match t {
                0 => x,
                1 => C64::ONE,
                _ => C64::ZERO,
            })
            .collect()
    }
    /// `1/(x + t)` truncated to `m` terms (`x ≠ 0`).
    pub fn inv_linear(x: C64, m: usize) -> Vec<C64> {
        let r = C64::ONE / x;
        let mut out = Vec::with_capacity(m);
        let mut v = r;
        for _ in 0..m {
            out.push(v);
            v = -(v * r);
        }
        out
    }
}

/// The filter `Q_p = N / φ_p` for the element `v = [D_Q, R₁, …, R_k]` of a
/// space with points `mus` (`N = φ_μ Q`, `φ_μ = Π (λ − μᵢ)`) and the target
/// poles `targets` (`k` of them, closed under conjugation, repeats allowed):
/// the same numerator over the requested denominator, a filter of order `k`
/// with exactly those poles.
///
/// Method (confluent partial fractions, no output injection): for each
/// distinct target `p` of multiplicity `m`, the principal part
/// `Σ_{j=1}^m c_j (λ − p)^{−j}` of `N/φ_p` at `p` has `c_j = h_{m−j}`, the
/// Taylor coefficients at `p` of `h = N / Π_{p' ≠ p} (λ − p')^{m'}`; `N`'s
/// Taylor coefficients come from `N = D_Q φ_μ + Σ Rᵢ Π_{l≠i} (λ − μ_l)`,
/// products of linear factors in truncated series arithmetic. Realization:
/// one Jordan block `J_m(p)` per real target (`C = e₁`, `B` rows `c_j`),
/// and for a complex pair the real form of `J_m(p)` with the states
/// interleaved (`[[a, −b], [b, a]]` on the block diagonal, `I₂` above it):
/// `A` is quasi-upper-triangular, so its eigenvalues are exactly the
/// targets. `D = D_Q`. Cost O(k² m) per target.
/// (Long, about 160 lines: the series arithmetic and the Jordan-form
/// realization are one computation over the same coefficients.)
pub fn realize_with_poles(
    v: &[f64],
    mus: &[f64],
    p: usize,
    targets: &[crate::numerics::complex::C64],
    ts: Option<f64>,
) -> Result<DescriptorSystem, NumError> {
    use crate::numerics::complex::C64;
    let k = mus.len();
    if targets.len() != k {
        return Err(NumError::Dimension(format!(
            "{} target poles for a filter of order {k}",
            targets.len()
        )));
    }
    // Distinct targets with multiplicities; complex ones by their upper member.
    let close = |a: C64, b: C64| (a - b).abs() <= 1e-12 * a.abs().max(b.abs()).max(1.0);
    let mut distinct: Vec<(C64, usize)> = Vec::new();
    for &z in targets {
        match distinct.iter_mut().find(|(x, _)| close(*x, z)) {
            Some(e) => e.1 += 1,
            None => distinct.push((z, 1)),
        }
    }
    for &(z, m) in &distinct {
        if z.im != 0.0 {
            let c = C64::new(z.re, -z.im);
            let mc = distinct
                .iter()
                .find(|(x, _)| close(*x, c))
                .map_or(0, |e| e.1);
            if mc != m {
                return Err(NumError::Undefined(format!(
                    "the target poles are not closed under conjugation ({:.4}{:+.4}i)",
                    z.re, z.im
                )));
            }
        }
    }
    let d_q: Vec<f64> = v[..p].to_vec();
    let coeff = |i: usize, c: usize| v[(i + 1) * p + c];
    // Targets equal to the points: the element's own diagonal realization.
    if targets
        .iter()
        .zip(mus)
        .all(|(t, &m)| t.im == 0.0 && t.re == m)
    {
        let mut sys = DescriptorSystem::standard(
            Mat::from_fn(k, k, |i, j| if i == j { mus[i] } else { 0.0 }),
            Mat::from_fn(k, p, coeff),
            Mat::from_fn(1, k, |_, _| 1.0),
            Mat::from_fn(1, p, |_, j| d_q[j]),
        );
        sys.ts = ts;
        sys.output_names = vec!["r".into()];
        return Ok(sys);
    }
    let mut blocks: Vec<(Mat<f64>, Mat<f64>, Mat<f64>)> = Vec::new();
    for &(pz, m) in &distinct {
        if pz.im < 0.0 {
            continue;
        }
        // Taylor series of φ_μ and of each ω_i = Π_{l≠i}(λ − μ_l) at pz.
        let lin: Vec<Vec<C64>> = mus
            .iter()
            .map(|&mu| series::linear(pz - C64::real(mu), m))
            .collect();
        let one: Vec<C64> = (0..m)
            .map(|t| if t == 0 { C64::ONE } else { C64::ZERO })
            .collect();
        let phi = lin.iter().fold(one.clone(), |acc, l| series::mul(&acc, l));
        let omegas: Vec<Vec<C64>> = (0..k)
            .map(|i| {
                lin.iter()
                    .enumerate()
                    .filter(|(l, _)| *l != i)
                    .fold(one.clone(), |acc, (_, l)| series::mul(&acc, l))
            })
            .collect();
        let psi_inv =
            distinct
                .iter()
                .filter(|(x, _)| !close(*x, pz))
                .fold(one.clone(), |acc, &(x, mx)| {
                    let inv = series::inv_linear(pz - x, m);
                    (0..mx).fold(acc, |a, _| series::mul(&a, &inv))
                });
        // c_j per column of Q.
        let cj: Vec<Vec<C64>> = (0..p)
            .map(|c| {
                let n: Vec<C64> = (0..m)
                    .map(|t| {
                        (0..k).fold(phi[t] * d_q[c], |acc, i| acc + omegas[i][t] * coeff(i, c))
                    })
                    .collect();
                let h = series::mul(&n, &psi_inv);
                (1..=m).map(|j| h[m - j]).collect()
            })
            .collect();
        if pz.im == 0.0 {
            let a = Mat::from_fn(m, m, |i, j| {
                if i == j {
                    pz.re
                } else if j == i + 1 {
                    1.0
                } else {
                    0.0
                }
            });
            let b = Mat::from_fn(m, p, |j, c| cj[c][j].re);
            let cm = Mat::from_fn(1, m, |_, j| f64::from(u8::from(j == 0)));
            blocks.push((a, b, cm));
        } else {
            let (ar, bi) = (pz.re, pz.im);
            let a = Mat::from_fn(2 * m, 2 * m, |i, j| {
                let (bi_, bj_) = (i / 2, j / 2);
                let (ri, rj) = (i % 2, j % 2);
                if bi_ == bj_ {
                    match (ri, rj) {
                        (0, 0) | (1, 1) => ar,
                        (0, 1) => -bi,
                        _ => bi,
                    }
                } else if bj_ == bi_ + 1 && ri == rj {
                    1.0
                } else {
                    0.0
                }
            });
            let b = Mat::from_fn(2 * m, p, |i, c| {
                let z = cj[c][i / 2];
                if i % 2 == 0 {
                    z.re
                } else {
                    z.im
                }
            });
            let cm = Mat::from_fn(1, 2 * m, |_, j| if j == 0 { 2.0 } else { 0.0 });
            blocks.push((a, b, cm));
        }
    }
    let n: usize = blocks.iter().map(|b| b.0.nrows()).sum();
    let mut a = Mat::zeros(n, n);
    let mut b = Mat::zeros(n, p);
    let mut c = Mat::zeros(1, n);
    let mut off = 0;
    for (ab, bb, cb) in &blocks {
        let w = ab.nrows();
        a.submatrix_mut(off, off, w, w).copy_from(ab);
        b.submatrix_mut(off, 0, w, p).copy_from(bb);
        c.submatrix_mut(0, off, 1, w).copy_from(cb);
        off += w;
    }
    let d = Mat::from_fn(1, p, |_, j| d_q[j]);
    let mut sys = DescriptorSystem::standard(a, b, c, d);
    sys.ts = ts;
    sys.output_names = vec!["r".into()];
    Ok(sys)
}

#[cfg(test)]
mod realize_tests {
    use super::super::eval_element;
    use super::*;
    use crate::numerics::complex::C64;

    /// `Q = [1, 2] + [3, −1]/(λ + 2) + [0.5, 4]/(λ + 7)` moved to poles
    /// {−1, −1} and to {−1 ± 2i}: `N/φ_p` equals `Q φ_μ/φ_p` at test points.
    #[test]
    fn same_numerator_over_the_target_denominator() {
        let v = [1.0, 2.0, 3.0, -1.0, 0.5, 4.0];
        let mus = [-2.0, -7.0];
        for targets in [
            vec![C64::real(-1.0), C64::real(-1.0)],
            vec![C64::new(-1.0, 2.0), C64::new(-1.0, -2.0)],
            vec![C64::real(-3.0), C64::real(-0.5)],
        ] {
            let f = realize_with_poles(&v, &mus, 2, &targets, None).unwrap();
            assert_eq!(f.order(), 2);
            for z in [C64::new(0.3, 1.1), C64::new(-4.0, 0.5), C64::new(2.0, -3.0)] {
                let q = eval_element(&v, &mus, 2, z);
                let phi_mu = mus.iter().fold(C64::ONE, |a, &m| a * (z - C64::real(m)));
                let phi_p = targets.iter().fold(C64::ONE, |a, &t| a * (z - t));
                let got = f.eval(z).unwrap();
                for c in 0..2 {
                    let want = q[c] * phi_mu / phi_p;
                    assert!(
                        (got[0][c] - want).abs() < 1e-12 * want.abs().max(1.0),
                        "{targets:?} {z:?}"
                    );
                }
            }
        }
    }
}
