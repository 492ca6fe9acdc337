//! Seeded random FDI problems for the property and metamorphic tests:
//! descriptor or standard systems with integrators, complex poles,
//! uncontrollable and unobservable modes, static parts and feedthrough,
//! algebraic variables (singular `E`, proper transfer matrix), sensor and
//! actuator faults, in random coordinates; and random requested rows.

#![allow(dead_code)]

use super::uniform;
use faer::Mat;
use fdic_compiler::numerics::{DescriptorSystem, InputGroups};

pub struct Rng(Box<dyn FnMut() -> f64>);

impl Rng {
    pub fn new(seed: u64) -> Rng {
        Rng(Box::new(uniform(seed)))
    }
    /// Uniform in [−1, 1).
    pub fn u(&mut self) -> f64 {
        (self.0)()
    }
    /// An integer in `lo..=hi`.
    pub fn int(&mut self, lo: usize, hi: usize) -> usize {
        let x = (self.u() + 1.0) / 2.0;
        (lo + (x * (hi - lo + 1) as f64) as usize).min(hi)
    }
    pub fn chance(&mut self, p: f64) -> bool {
        (self.u() + 1.0) / 2.0 < p
    }
    pub fn mat(&mut self, r: usize, c: usize) -> Mat<f64> {
        Mat::from_fn(r, c, |_, _| self.u())
    }
    /// A random orthogonal matrix (QR of a random matrix).
    pub fn orthogonal(&mut self, n: usize) -> Mat<f64> {
        if n == 0 {
            return Mat::zeros(0, 0);
        }
        self.mat(n, n).qr().compute_Q()
    }
}

/// One random problem: the model (inputs grouped u | d | f) and its rows.
pub struct Case {
    pub seed: u64,
    pub sys: DescriptorSystem,
    pub rows: Vec<Vec<bool>>,
}

/// A real block-diagonal `A` of order `n` with poles in the left half plane
/// (magnitudes 0.2 to 5), complex pairs, and (when `integrator`) a zero
/// pole with some chance.
fn dynamics(r: &mut Rng, n: usize, integrator: bool) -> Mat<f64> {
    let mut a = Mat::zeros(n, n);
    let mut i = 0;
    let mut integrator = integrator && r.chance(0.3);
    while i < n {
        if integrator {
            integrator = false;
            i += 1;
            continue;
        }
        let mag = 0.2 * 25f64.powf((r.u() + 1.0) / 2.0);
        if i + 1 < n && r.chance(0.35) {
            let th = 0.3 + 1.1 * (r.u() + 1.0) / 2.0;
            let (re, im) = (-mag * th.cos(), mag * th.sin());
            a[(i, i)] = re;
            a[(i + 1, i + 1)] = re;
            a[(i, i + 1)] = im;
            a[(i + 1, i)] = -im;
            i += 2;
        } else {
            a[(i, i)] = -mag;
            i += 1;
        }
    }
    a
}

/// A random problem (module docs). `n ≤ 12`, `p ≤ 6`.
pub fn case(seed: u64) -> Case {
    let mut r = Rng::new(seed.wrapping_mul(0x9e37_79b9_7f4a_7c15) ^ 0x5851_f42d);
    let n0 = r.int(0, 7);
    let p = r.int(1, 6);
    let mu = r.int(0, 2);
    let md = r.int(0, 2);
    let mf = r.int(1, 4);
    let m = mu + md + mf;
    let a0 = dynamics(&mut r, n0, true);
    let mut b0 = r.mat(n0, m);
    let c0 = r.mat(p, n0);
    let mut d0 = Mat::zeros(p, m);
    for j in 0..m {
        if r.chance(0.3) {
            for i in 0..p {
                d0[(i, j)] = r.u();
            }
        }
    }
    // Faults: sensor, actuator (a copy of a control), or a random channel.
    for k in 0..mf {
        let j = mu + md + k;
        let kind = r.int(0, 2);
        if kind == 0 {
            let out = r.int(0, p - 1);
            for i in 0..n0 {
                b0[(i, j)] = 0.0;
            }
            for i in 0..p {
                d0[(i, j)] = f64::from(u8::from(i == out));
            }
        } else if kind == 1 && mu > 0 {
            let c = r.int(0, mu - 1);
            for i in 0..n0 {
                b0[(i, j)] = b0[(i, c)];
            }
            for i in 0..p {
                d0[(i, j)] = d0[(i, c)];
            }
        }
    }
    // Uncontrollable (observable) and unobservable (controllable) modes,
    // without integrators: a zero pole shared with the core through the
    // coupling blocks is a defective eigenvalue, and the transfer matrix
    // of the rounded data then has near-cancelling poles at ε^{1/3} — an
    // ill-posed problem whose least order depends on the tolerance (the
    // exact answer for such data is the full order).
    let nu = if r.chance(0.3) { r.int(1, 2) } else { 0 };
    let no = if r.chance(0.3) { r.int(1, 2) } else { 0 };
    let n1 = n0 + nu + no;
    let mut a1 = Mat::zeros(n1, n1);
    a1.submatrix_mut(0, 0, n0, n0).copy_from(&a0);
    let au = dynamics(&mut r, nu, false);
    a1.submatrix_mut(n0, n0, nu, nu).copy_from(&au);
    let coupling = r.mat(n0, nu);
    a1.submatrix_mut(0, n0, n0, nu).copy_from(&coupling);
    let ao = dynamics(&mut r, no, false);
    a1.submatrix_mut(n0 + nu, n0 + nu, no, no).copy_from(&ao);
    let coupling = r.mat(no, n0);
    a1.submatrix_mut(n0 + nu, 0, no, n0).copy_from(&coupling);
    let mut b1 = Mat::zeros(n1, m);
    b1.submatrix_mut(0, 0, n0, m).copy_from(&b0);
    let bo = r.mat(no, m);
    b1.submatrix_mut(n0 + nu, 0, no, m).copy_from(&bo);
    let mut c1 = Mat::zeros(p, n1);
    c1.submatrix_mut(0, 0, p, n0).copy_from(&c0);
    let cu = r.mat(p, nu);
    c1.submatrix_mut(0, n0, p, nu).copy_from(&cu);
    // Algebraic variables: 0 = A21 x + A22 z + B2 v, A22 well conditioned.
    let na = if r.chance(0.25) { r.int(1, 2) } else { 0 };
    let n = n1 + na;
    let mut sys = if na == 0 {
        DescriptorSystem::standard(a1, b1, c1, d0)
    } else {
        let mut a = Mat::zeros(n, n);
        a.submatrix_mut(0, 0, n1, n1).copy_from(&a1);
        let a12 = r.mat(n1, na);
        a.submatrix_mut(0, n1, n1, na).copy_from(&a12);
        let a21 = r.mat(na, n1);
        a.submatrix_mut(n1, 0, na, n1).copy_from(&a21);
        let q = r.orthogonal(na);
        let a22 = Mat::from_fn(na, na, |i, j| 2.0 * q[(i, j)]);
        a.submatrix_mut(n1, n1, na, na).copy_from(&a22);
        let mut b = Mat::zeros(n, m);
        b.submatrix_mut(0, 0, n1, m).copy_from(&b1);
        let b2 = r.mat(na, m);
        b.submatrix_mut(n1, 0, na, m).copy_from(&b2);
        let mut c = Mat::zeros(p, n);
        c.submatrix_mut(0, 0, p, n1).copy_from(&c1);
        let c2 = r.mat(p, na);
        c.submatrix_mut(0, n1, p, na).copy_from(&c2);
        let mut e = Mat::zeros(n, n);
        for i in 0..n1 {
            e[(i, i)] = 1.0;
        }
        let mut s = DescriptorSystem::standard(a, b, c, d0);
        s.e = Some(e);
        s
    };
    // Random coordinates (and equations, for a descriptor system).
    let qx = r.orthogonal(n);
    if sys.e.is_some() {
        let pe = r.orthogonal(n);
        sys.a = pe.transpose() * &sys.a * &qx;
        sys.e = Some(pe.transpose() * sys.e.as_ref().expect("E") * &qx);
        sys.b = pe.transpose() * &sys.b;
        sys.c = &sys.c * &qx;
    } else if n > 0 {
        sys.a = qx.transpose() * &sys.a * &qx;
        sys.b = qx.transpose() * &sys.b;
        sys.c = &sys.c * &qx;
    }
    sys.groups = InputGroups {
        controls: mu,
        disturbances: md,
        faults: mf,
        ..Default::default()
    };
    sys.input_names = (0..m)
        .map(|j| {
            if j < mu {
                format!("u{}", j + 1)
            } else if j < mu + md {
                format!("d{}", j - mu + 1)
            } else {
                format!("f{}", j - mu - md + 1)
            }
        })
        .collect();
    let nrows = r.int(1, 4);
    let rows = (0..nrows)
        .map(|_| loop {
            let row: Vec<bool> = (0..mf).map(|_| r.chance(0.5)).collect();
            if row.iter().any(|&b| b) {
                break row;
            }
        })
        .collect();
    Case { seed, sys, rows }
}
