//! FDI analysis and exact synthesis on the cases of `varga-cases.md`
//! (CASES 1, 2, 3, 6, 12), and the verifier rejecting a wrong filter.

use faer::Mat;
use fdic_compiler::fdi::genspec::{fdichkspec, fdigenspec};
use fdic_compiler::fdi::synthesis::{efdisyn, efdsyn};
use fdic_compiler::fdi::verify::verify;
use fdic_compiler::fdi::FdiOptions;
use fdic_compiler::numerics::complex::C64;
use fdic_compiler::numerics::linalg::from_rows;
use fdic_compiler::numerics::{DescriptorSystem, InputGroups};

fn model(
    a: &[&[f64]],
    b: &[&[f64]],
    c: &[&[f64]],
    d: &[&[f64]],
    g: InputGroups,
) -> DescriptorSystem {
    let mut s = DescriptorSystem::standard(from_rows(a), from_rows(b), from_rows(c), from_rows(d));
    s.groups = g;
    s.input_names = (1..=s.ninputs()).map(|i| format!("v{i}")).collect();
    s
}

fn grp(mu: usize, md: usize, mf: usize) -> InputGroups {
    InputGroups {
        controls: mu,
        disturbances: md,
        faults: mf,
        ..Default::default()
    }
}

fn case1() -> DescriptorSystem {
    model(
        &[&[-2., 0.], &[0., -3.]],
        &[&[-1., 1., -1., 0.], &[-1., 0., 0., 0.]],
        &[&[1., 0.], &[0., 1.]],
        &[&[1., 0., 1., 0.], &[1., 0., 0., 1.]],
        grp(1, 1, 2),
    )
}
fn case2() -> DescriptorSystem {
    model(
        &[&[-2., 0.], &[0., -3.]],
        &[&[-1., -3., -1., 0.], &[-1., 0., -1., 0.]],
        &[&[1., 0.], &[0., 1.]],
        &[&[1., 1., 1., 0.], &[1., 0., 1., 1.]],
        grp(1, 1, 2),
    )
}
fn case3() -> DescriptorSystem {
    model(
        &[&[2., 0., 0.], &[0., 3., 0.], &[0., 0., -2.]],
        &[&[3., 0., 3., 0.], &[5., 0., 5., 0.], &[0., -3., 0., 0.]],
        &[&[1., 0., 1.], &[0., 1., 0.]],
        &[&[1., 1., 1., 0.], &[1., 0., 1., 1.]],
        grp(1, 1, 2),
    )
}

fn opts3() -> FdiOptions {
    FdiOptions {
        sdeg: Some(-3.0),
        smarg: Some(-3.0),
        ..Default::default()
    }
}

const POINTS: [C64; 3] = [
    C64 { re: 0.3, im: 1.2 },
    C64 { re: -0.7, im: 0.4 },
    C64 { re: 1.5, im: -2.0 },
];

#[test]
fn case1_has_no_solution_and_only_f2_is_detectable() {
    let err = efdsyn(&case1(), &FdiOptions::default()).unwrap_err();
    assert!(err.to_string().contains("v3 is invisible"), "{err}");
    assert_eq!(
        fdigenspec(&case1(), &FdiOptions::default()).unwrap(),
        vec![vec![false, true]]
    );
}

#[test]
fn case2_and_case3_least_order_filters() {
    for (k, sys) in [(2, case2()), (3, case3())] {
        let f = efdsyn(&sys, &opts3()).unwrap();
        assert_eq!(f.order, 1, "case {k}");
        assert_eq!(f.least_order, 1);
        assert_eq!(f.poles.len(), 1);
        assert!(
            (f.poles[0].re + 3.0).abs() < 1e-10,
            "case {k}: {:?}",
            f.poles
        );
        assert_eq!(f.structure, vec![true, true]);
        // R_f is unique up to a scalar factor: its ratio is the book's.
        for z in POINTS {
            let r = f.r.eval(z).unwrap();
            let ratio = r[0][0] / r[0][1];
            let want = if k == 2 {
                (z + C64::real(2.0)) / (z + C64::real(3.0))
            } else {
                (z + C64::real(2.0)) / (z - C64::real(3.0))
            };
            assert!(
                (ratio - want).abs() < 1e-9 * want.abs(),
                "case {k} at {z:?}"
            );
        }
        let v = verify(&sys, &f.q, &[true, true], f.order, &opts3());
        assert!(v.passed(), "case {k}: {:?}", v.failures());
    }
    // CASE 3 derived: DC gains of R_f in the ratio 2/3 : −1; strong at ω = 0.
    let o = FdiOptions {
        fd_freq: vec![0.0],
        ..opts3()
    };
    let f = efdsyn(&case3(), &o).unwrap();
    let g0 = f.r.eval(C64::ZERO).unwrap();
    assert!((g0[0][0].re / g0[0][1].re + 2.0 / 3.0).abs() < 1e-10);
    assert_eq!(f.normalization, "dc-gain");
    assert!((g0[0][0].re.abs().min(g0[0][1].re.abs()) - 1.0).abs() < 1e-10);
}

#[test]
fn case3_signatures_and_feasibility() {
    let sys = case3();
    let o = FdiOptions {
        tol: Default::default(),
        fd_tol: 1e-5,
        ..opts3()
    };
    assert_eq!(fdigenspec(&sys, &o).unwrap(), vec![vec![true, true]]);
    let strong = FdiOptions {
        fd_freq: vec![0.0, 1.0],
        fd_gain_tol: 1e-3,
        ..o.clone()
    };
    assert_eq!(fdigenspec(&sys, &strong).unwrap(), vec![vec![true, true]]);
    let chk = fdichkspec(
        &sys,
        &[vec![false, true], vec![true, false], vec![true, true]],
        &o,
    )
    .unwrap();
    assert_eq!(chk.iter().map(|x| x.0).collect::<Vec<_>>(), vec![0, 0, 1]);
    assert_eq!(
        chk.iter().map(|x| x.1).collect::<Vec<_>>(),
        vec![None, None, Some(1)]
    );
}

#[test]
fn case6_triplex_static_isolation_bank() {
    let sys = model(
        &[&[-1., 0.], &[0., -2.]],
        &[&[1., 0., 0., 0., 0.], &[0., 1., 0., 0., 0.]],
        &[&[1., 1.], &[1., 1.], &[1., 1.]],
        &[
            &[0., 0., 1., 0., 0.],
            &[0., 0., 0., 1., 0.],
            &[0., 0., 0., 0., 1.],
        ],
        grp(1, 1, 3),
    );
    let o = FdiOptions {
        fd_tol: 1e-5,
        ..Default::default()
    };
    let smax = fdigenspec(&sys, &o).unwrap();
    let t = |v: &[u8]| v.iter().map(|&x| x == 1).collect::<Vec<bool>>();
    assert_eq!(
        smax,
        vec![t(&[0, 1, 1]), t(&[1, 0, 1]), t(&[1, 1, 0]), t(&[1, 1, 1])]
    );
    let spec = vec![t(&[0, 1, 1]), t(&[1, 0, 1]), t(&[1, 1, 0])];
    let bank = efdisyn(&sys, &spec, &o);
    for (i, f) in bank.iter().enumerate() {
        let f = f.as_ref().unwrap();
        assert_eq!(f.order, 0, "filter {i}");
        assert_eq!(f.structure, spec[i]);
        let v = verify(&sys, &f.q, &spec[i], 0, &o);
        assert!(v.passed(), "filter {i}: {:?}", v.failures());
        assert!(v.fault_to_noise_gap.is_none());
    }
}

#[test]
fn case12_weakly_but_not_strongly_detectable() {
    let sys = model(
        &[&[0., 0., 0.], &[0., -3., 0.], &[0., 0., -2.]],
        &[&[1., 0., 0.], &[0., 1., 0.], &[0., 0., 1.]],
        &[&[1., 0., -1.], &[1., -3., 1.]],
        &[&[0., 0., 1.], &[0., 1., 0.]],
        grp(1, 1, 1),
    );
    let o = FdiOptions {
        fd_tol: 1e-5,
        ..Default::default()
    };
    assert_eq!(fdigenspec(&sys, &o).unwrap(), vec![vec![true]]);
    let strong = FdiOptions {
        fd_freq: vec![0.0, 1.0],
        fd_gain_tol: 1e-5,
        ..o.clone()
    };
    assert!(fdigenspec(&sys, &strong).unwrap().is_empty());
    let chk = fdichkspec(
        &sys,
        &[vec![true]],
        &FdiOptions {
            fd_freq: vec![0.0],
            fd_gain_tol: 1e-5,
            ..o
        },
    )
    .unwrap();
    assert_eq!(chk[0].0, 0);
}

/// Verification is real: perturbing one coefficient of a correct filter
/// breaks the decoupling, and the verifier says so with the figure.
#[test]
fn verifier_rejects_a_perturbed_filter() {
    let sys = case2();
    let f = efdsyn(&sys, &opts3()).unwrap();
    let mut bad = f.q.clone();
    bad.d[(0, 2)] += 1e-3; // the u-input feedthrough
    let v = verify(&sys, &bad, &[true, true], f.order, &opts3());
    assert!(!v.passed());
    let fails = v.failures();
    assert!(
        fails.iter().any(|s| s.starts_with("decoupling")),
        "{fails:?}"
    );
    // A filter with an unstable pole fails the stability check.
    let mut unstable = f.q.clone();
    unstable.a = Mat::from_fn(1, 1, |_, _| 0.5);
    let v = verify(&sys, &unstable, &[true, true], f.order, &opts3());
    assert!(
        v.failures().iter().any(|s| s.starts_with("stability")),
        "{:?}",
        v.failures()
    );
    // Asking for a structure the filter does not have fails the structure check.
    let v = verify(&sys, &f.q, &[true, false], f.order, &opts3());
    assert!(v.failures().iter().any(|s| s.starts_with("structure")));
}
