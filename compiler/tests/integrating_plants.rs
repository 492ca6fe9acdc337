//! Plants with integrators and poles on the imaginary axis, realized with
//! modes that no input reaches or no output sees (at 0, on the imaginary
//! axis, elsewhere), in other units and other state coordinates: the
//! answers are properties of the transfer matrix, so they must not move.
//!
//! * The double integrator `x1' = x2, x2' = u + f`, `y = x`: the least-order
//!   residual has `R_f = 1/(s+1)` (up to its normalization) and is stable
//!   with the margin `−0.5` — its internal form is judged on its own minimal
//!   realization, not on the series connection that still carries the
//!   plant's two integrators.
//! * Seeded random plants with a planted integrator (and, half of the
//!   time, a pole pair on the imaginary axis), given again with added
//!   uncontrollable-but-observable and unobservable-but-controllable modes
//!   (an integrator no input reaches, an undamped pair, a stable mode), in
//!   random coordinates as a descriptor system, and in units rescaled by
//!   `10^±3` per output, control, disturbance and fault: identical weak
//!   signatures, feasibility, nullspace dimensions and least orders.

mod common;

use common::random_fdi::Rng;
use faer::Mat;
use fdic_compiler::fdi::genspec::{fdichkspec, fdigenspec};
use fdic_compiler::fdi::synthesis::efdisyn;
use fdic_compiler::fdi::verify::{verify, CheckKind};
use fdic_compiler::fdi::FdiOptions;
use fdic_compiler::numerics::complex::C64;
use fdic_compiler::numerics::{DescriptorSystem, InputGroups};

fn double_integrator() -> DescriptorSystem {
    let a = Mat::from_fn(2, 2, |i, j| f64::from(u8::from(i == 0 && j == 1)));
    let b = Mat::from_fn(2, 2, |i, _| f64::from(u8::from(i == 1)));
    let c = Mat::<f64>::identity(2, 2);
    let d = Mat::zeros(2, 2);
    let mut s = DescriptorSystem::standard(a, b, c, d);
    s.groups = InputGroups {
        controls: 1,
        faults: 1,
        ..Default::default()
    };
    s.input_names = vec!["u".into(), "f".into()];
    s.output_names = vec!["y1".into(), "y2".into()];
    s
}

/// `R_f(z)` of a filter `q` on the plant, as the product `Q(z) [G_f(z); 0]`.
fn rf_at(q: &DescriptorSystem, sys: &DescriptorSystem, z: C64, fault: usize) -> C64 {
    let qz = q.eval(z).expect("Q at z");
    let gz = sys.eval(z).expect("G at z");
    let j = sys.groups.controls + sys.groups.disturbances + fault;
    (0..sys.noutputs()).fold(C64::ZERO, |acc, i| acc + qz[0][i] * gz[i][j])
}

#[test]
fn a_double_integrator_residual_is_stable_with_its_margin() {
    let sys = double_integrator();
    let opts = FdiOptions {
        sdeg: Some(-1.0),
        smarg: Some(-0.5),
        ..Default::default()
    };
    let row = vec![true];
    let chk = fdichkspec(&sys, std::slice::from_ref(&row), &opts).unwrap();
    assert_eq!(chk[0].least_order, Some(1));
    let f = efdisyn(&sys, std::slice::from_ref(&row), &opts)
        .remove(0)
        .expect("a filter");
    assert_eq!(f.order, 1);
    let v = verify(&sys, &f.q, &row, 1, &opts);
    assert!(v.passed(), "{:?}", v.failures());
    let internal = v.check(CheckKind::InternalStability).expect("checked");
    assert!((internal.value + 1.0).abs() < 1e-9, "{internal:?}");
    // R_f = k/(s + 1): (s + 1) R_f(s) is the same constant at every point.
    let pts = [C64::new(0.0, 0.3), C64::new(0.7, 2.0), C64::new(0.0, 9.0)];
    let k: Vec<C64> = pts
        .iter()
        .map(|&z| rf_at(&f.q, &sys, z, 0) * (z + C64::ONE))
        .collect();
    for x in &k[1..] {
        assert!((*x - k[0]).abs() <= 1e-9 * k[0].abs(), "{k:?}");
    }
    // Its minimal internal form has order 1 and the one pole −1.
    assert_eq!(f.r.order(), 1, "R = {:?}", f.r);
}

/// A random stable block with one integrator and, when `axis`, an
/// undamped pair `±jω` (`ω` in 0.5..2), order `n`.
fn planted(r: &mut Rng, n: usize, axis: bool) -> Mat<f64> {
    let mut a = Mat::zeros(n, n);
    let mut i = 1; // a[0][0] = 0: the integrator
    if axis && n >= 3 {
        let w = 0.5 + 0.75 * (r.u() + 1.0);
        a[(1, 2)] = w;
        a[(2, 1)] = -w;
        i = 3;
    }
    while i < n {
        a[(i, i)] = -(0.3 + 2.0 * (r.u() + 1.0));
        i += 1;
    }
    // Couple the stable part to the rest (upper triangular: the poles stay).
    for i in 0..n {
        for j in i + 1..n {
            if a[(i, j)] == 0.0 && !(axis && i == 1 && j == 2) {
                a[(i, j)] = 0.3 * r.u();
            }
        }
    }
    a
}

struct Plant {
    sys: DescriptorSystem,
    rows: Vec<Vec<bool>>,
}

fn plant(seed: u64) -> Plant {
    let mut r = Rng::new(seed.wrapping_mul(0x2545_f491_4f6c_dd1d) ^ 0x1db1);
    let n = r.int(3, 6);
    let p = r.int(2, 5);
    let (mu, md, mf) = (r.int(0, 2), r.int(0, 1), r.int(1, 3));
    let m = mu + md + mf;
    let axis = r.chance(0.5);
    let a = planted(&mut r, n, axis);
    let mut b = r.mat(n, m);
    let c = r.mat(p, n);
    let mut d = Mat::zeros(p, m);
    for k in 0..mf {
        let j = mu + md + k;
        if r.chance(0.5) {
            // A sensor fault.
            let out = r.int(0, p - 1);
            for i in 0..n {
                b[(i, j)] = 0.0;
            }
            d[(out, j)] = 1.0;
        } else if mu > 0 {
            // An actuator fault.
            let cc = r.int(0, mu - 1);
            for i in 0..n {
                b[(i, j)] = b[(i, cc)];
            }
        }
    }
    let mut sys = DescriptorSystem::standard(a, b, c, d);
    sys.groups = InputGroups {
        controls: mu,
        disturbances: md,
        faults: mf,
        ..Default::default()
    };
    sys.input_names = (0..m).map(|j| format!("v{j}")).collect();
    sys.output_names = (0..p).map(|i| format!("y{i}")).collect();
    let mut rows = vec![vec![true; mf]];
    for _ in 0..2 {
        let row: Vec<bool> = (0..mf).map(|_| r.chance(0.6)).collect();
        if row.iter().any(|&x| x) && !rows.contains(&row) {
            rows.push(row);
        }
    }
    Plant { sys, rows }
}

/// `sys` with an integrator and an undamped pair that no input reaches
/// (seen by the outputs), a stable mode no input reaches, and an
/// integrator and a stable mode that no output sees (driven), in random
/// coordinates as a descriptor system with scaled equations. The added
/// modes are not coupled into the plant's own integrator (that would make
/// a Jordan block: a different transfer matrix).
fn with_hidden_modes(sys: &DescriptorSystem, seed: u64) -> DescriptorSystem {
    let mut r = Rng::new(seed ^ 0x0bad_cafe);
    let (n, m, p) = (sys.order(), sys.ninputs(), sys.noutputs());
    let (nu, no) = (4, 2); // unreachable: 0, ±jω, stable; unobservable: 0, stable
    let nn = n + nu + no;
    let mut a = Mat::zeros(nn, nn);
    a.submatrix_mut(0, 0, n, n).copy_from(&sys.a);
    let w = 0.4 + (r.u() + 1.0);
    a[(n + 1, n + 2)] = w;
    a[(n + 2, n + 1)] = -w;
    a[(n + 3, n + 3)] = -(1.0 + (r.u() + 1.0));
    a[(n + nu + 1, n + nu + 1)] = -(0.5 + (r.u() + 1.0));
    // The unreachable stable mode drives the plant's stable states; the
    // plant's stable states drive the unobservable stable mode.
    for i in 1..n {
        if sys.a[(i, i)] < 0.0 {
            a[(i, n + 3)] = 0.3 * r.u();
            a[(n + nu + 1, i)] = 0.3 * r.u();
        }
    }
    let mut b = Mat::zeros(nn, m);
    b.submatrix_mut(0, 0, n, m).copy_from(&sys.b);
    for j in 0..m {
        b[(n + nu, j)] = r.u();
        b[(n + nu + 1, j)] = r.u();
    }
    let mut c = Mat::zeros(p, nn);
    c.submatrix_mut(0, 0, p, n).copy_from(&sys.c);
    for i in 0..p {
        for k in 0..nu {
            c[(i, n + k)] = r.u();
        }
    }
    let q = r.orthogonal(nn);
    let scale: Vec<f64> = (0..nn).map(|_| 2f64.powf(2.0 * r.u())).collect();
    let sdiag = Mat::from_fn(nn, nn, |i, j| if i == j { scale[i] } else { 0.0 });
    let mut out = sys.clone();
    out.e = Some(&sdiag * &q);
    out.a = &sdiag * &a * &q;
    out.b = &sdiag * &b;
    out.c = &c * &q;
    out.state_names = (1..=nn).map(|i| format!("x{i}")).collect();
    out
}

/// `sys` with every output and input in other units (factors `10^±3`).
fn other_units(sys: &DescriptorSystem, seed: u64) -> DescriptorSystem {
    let mut r = Rng::new(seed ^ 0x0c0f_fee0);
    let (n, m, p) = (sys.order(), sys.ninputs(), sys.noutputs());
    let ys: Vec<f64> = (0..p).map(|_| 10f64.powf(3.0 * r.u())).collect();
    let us: Vec<f64> = (0..m).map(|_| 10f64.powf(3.0 * r.u())).collect();
    let mut s = sys.clone();
    s.c = Mat::from_fn(p, n, |i, k| sys.c[(i, k)] * ys[i]);
    s.d = Mat::from_fn(p, m, |i, j| sys.d[(i, j)] * ys[i] * us[j]);
    s.b = Mat::from_fn(n, m, |k, j| sys.b[(k, j)] * us[j]);
    s
}

type Answers = (Option<Vec<Vec<bool>>>, Vec<(usize, Option<usize>)>);

fn answers(sys: &DescriptorSystem, rows: &[Vec<bool>], o: &FdiOptions) -> Answers {
    let sigs = fdigenspec(sys, o).ok();
    let rows = fdichkspec(sys, rows, o)
        .expect("analysis")
        .iter()
        .map(|a| (a.q, a.least_order))
        .collect();
    (sigs, rows)
}

#[test]
fn hidden_modes_units_and_coordinates_change_no_answer() {
    let o = FdiOptions::default();
    let mut failures = Vec::new();
    let mut feasible = 0;
    let cases = 120;
    for seed in 0..cases {
        let pl = plant(seed);
        let base = answers(&pl.sys, &pl.rows, &o);
        feasible += base.1.iter().filter(|(_, lo)| lo.is_some()).count();
        for (what, other) in [
            ("hidden modes", with_hidden_modes(&pl.sys, seed)),
            ("other units", other_units(&pl.sys, seed)),
            (
                "hidden modes in other units",
                other_units(&with_hidden_modes(&pl.sys, seed), seed),
            ),
        ] {
            let got = answers(&other, &pl.rows, &o);
            if got != base {
                failures.push(format!("seed {seed}, {what}: {got:?} against {base:?}"));
            }
        }
    }
    assert!(
        failures.is_empty(),
        "{} of {cases}:\n{}",
        failures.len(),
        failures.join("\n")
    );
    assert!(feasible >= cases as usize / 2, "{feasible} feasible rows");
}
