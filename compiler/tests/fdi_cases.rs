//! FDI analysis and exact synthesis on the cases of `varga-cases.md`
//! (CASES 1, 2, 3, 4, 6, 11a–11d, 12, 13, 14, 18), each model read from
//! its file in `models/examples/` through the language, and the verifier
//! rejecting a wrong filter.

use faer::Mat;
use fdic_compiler::fdi::genspec::{fdichkspec, fdigenspec};
use fdic_compiler::fdi::synthesis::{efdisyn, efdsyn};
use fdic_compiler::fdi::verify::verify;
use fdic_compiler::fdi::FdiOptions;
use fdic_compiler::numerics::complex::C64;
use fdic_compiler::numerics::DescriptorSystem;

/// A model of `models/examples`, linearized (its inputs grouped by their roles).
fn example(file: &str, model: &str) -> DescriptorSystem {
    let path = format!("{}/../models/examples/{file}", env!("CARGO_MANIFEST_DIR"));
    let src = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{path}: {e}"));
    let parsed = fdic_grammar::parse(&src).unwrap_or_else(|e| panic!("{path}: {e:?}"));
    let mut m = fdic_compiler::lower(&parsed, model).unwrap_or_else(|e| panic!("{path}: {e:?}"));
    fdic_compiler::linearize(&mut m, None)
        .unwrap_or_else(|e| panic!("{path}: {e:?}"))
        .system
}

fn case1() -> DescriptorSystem {
    example("ex5_2_no_solution.ema", "Ex5_2")
}
fn case2() -> DescriptorSystem {
    example("ex5_3_efdp.ema", "Ex5_3")
}
fn case3() -> DescriptorSystem {
    example("ex5_4_unstable.ema", "Ex5_4")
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
    assert!(err.to_string().contains("f1 is invisible"), "{err}");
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
    assert_eq!(
        chk.iter().map(|x| x.rdim()).collect::<Vec<_>>(),
        vec![0, 0, 1]
    );
    assert_eq!(
        chk.iter().map(|x| x.least_order).collect::<Vec<_>>(),
        vec![None, None, Some(1)]
    );
}

#[test]
fn case6_triplex_static_isolation_bank() {
    let sys = example("triplex_sensors.ema", "Triplex");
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
    let sys = example("lecture6.ema", "Lecture6");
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
    assert_eq!(chk[0].rdim(), 0);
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

fn niemann() -> DescriptorSystem {
    example("niemann1998.ema", "Niemann1998")
}

fn xiong_saif() -> DescriptorSystem {
    example("xiong_saif2000.ema", "XiongSaif2000")
}

fn t(v: &[u8]) -> Vec<bool> {
    v.iter().map(|&x| x == 1).collect()
}

fn varga_opts() -> FdiOptions {
    FdiOptions {
        fd_tol: 1e-5,
        ..Default::default()
    }
}

/// CASES 13 and 14 share the check: the three signatures over two faults,
/// weakly and strongly at {0, 1} (FDGainTol 1e-3), and `fdichkspec`'s
/// dimensions and least orders for them.
fn assert_two_fault_signatures(sys: &DescriptorSystem, rdims: [usize; 3], orders: [usize; 3]) {
    let o = varga_opts();
    let want = vec![t(&[0, 1]), t(&[1, 0]), t(&[1, 1])];
    assert_eq!(fdigenspec(sys, &o).unwrap(), want);
    let strong = FdiOptions {
        fd_freq: vec![0.0, 1.0],
        fd_gain_tol: 1e-3,
        ..o.clone()
    };
    assert_eq!(fdigenspec(sys, &strong).unwrap(), want);
    let chk = fdichkspec(sys, &want, &o).unwrap();
    assert_eq!(
        chk.iter().map(|x| x.rdim()).collect::<Vec<_>>(),
        rdims,
        "rdims"
    );
    assert_eq!(
        chk.iter().map(|x| x.least_order).collect::<Vec<_>>(),
        orders.map(Some),
        "least orders"
    );
}

#[test]
fn case13_niemann_signatures_feasibility_and_bank() {
    let sys = niemann();
    let o = varga_opts();
    assert_two_fault_signatures(&sys, [3, 3, 4], [1, 1, 1]);
    let spec = vec![t(&[1, 0]), t(&[0, 1]), t(&[1, 1])];
    let so = FdiOptions {
        sdeg: Some(-5.0),
        fd_freq: vec![0.0],
        fd_gain_tol: 1e-4,
        ..o.clone()
    };
    for (i, f) in efdisyn(&sys, &spec, &so).into_iter().enumerate() {
        let f = f.unwrap();
        assert_eq!(f.order, 1, "row {i}");
        assert_eq!(f.structure, spec[i], "strong structure at 0, row {i}");
        assert!(verify(&sys, &f.q, &spec[i], 1, &so).passed());
    }
}

#[test]
fn case14_xiong_saif_signatures_feasibility_and_bank() {
    let sys = xiong_saif();
    let o = varga_opts();
    assert_two_fault_signatures(&sys, [1, 1, 2], [1, 2, 1]);
    let spec = vec![t(&[1, 0]), t(&[0, 1]), t(&[1, 1])];
    let so = FdiOptions {
        sdeg: Some(-5.0),
        ..o.clone()
    };
    let orders: Vec<usize> = efdisyn(&sys, &spec, &so)
        .into_iter()
        .map(|f| f.unwrap().order)
        .collect();
    assert_eq!(orders, vec![2, 1, 1]);
}

#[test]
fn case18_static_four_faults_all_signatures() {
    // Pure gain, p = mf = 4, no u or d: every nonzero signature is achievable.
    let sys = example("static_sensors.ema", "Static18");
    let o = varga_opts();
    let s = fdigenspec(&sys, &o).unwrap();
    assert_eq!(s.len(), 15);
    let strong = FdiOptions {
        fd_freq: vec![0.0, 1.0],
        ..o.clone()
    };
    assert_eq!(fdigenspec(&sys, &strong).unwrap(), s);
    let chk = fdichkspec(&sys, &s, &o).unwrap();
    assert!(chk.iter().all(|x| x.rdim() > 0 && x.least_order == Some(0)));
}

/// CASE 11a: `Gf = [s/(s+1) 0; (s²+4)/(s+3)² 1]`; strong structure and gains
/// at ω = 0 and ω = 2 (FDGainTol 1e-3), weak structure `[1 0; 1 1]`.
#[test]
fn case11a_strong_structure_and_gains() {
    use fdic_compiler::fdi::spec::{fdisspec, frequency_gains, weak_structure};
    let gf = example("strong_detectability.ema", "Strong11a");
    let o = FdiOptions {
        fd_gain_tol: 1e-3,
        ..Default::default()
    };
    let g = frequency_gains(&gf, &[0.0, 2.0], &o).unwrap();
    let want0 = [[0.0, 0.0], [0.4444444444444444, 1.0]];
    let want2 = [[0.894427190999916, 0.0], [0.0, 1.0]];
    for i in 0..2 {
        for j in 0..2 {
            assert!(
                (g[0][i][j] - want0[i][j]).abs() < 1e-12,
                "ω = 0: {:?}",
                g[0]
            );
            assert!(
                (g[1][i][j] - want2[i][j]).abs() < 1e-12,
                "ω = 2: {:?}",
                g[1]
            );
        }
    }
    assert_eq!(
        fdisspec(&gf, &[0.0], &o).unwrap(),
        vec![t(&[0, 0]), t(&[1, 1])]
    );
    assert_eq!(
        fdisspec(&gf, &[2.0], &o).unwrap(),
        vec![t(&[1, 0]), t(&[0, 1])]
    );
    assert_eq!(
        fdisspec(&gf, &[0.0, 2.0], &o).unwrap(),
        vec![t(&[0, 0]), t(&[0, 1])]
    );
    // Weak structure from the factors I·G_f.
    let eye = DescriptorSystem::standard(
        Mat::zeros(0, 0),
        Mat::zeros(0, 2),
        Mat::zeros(2, 0),
        Mat::identity(2, 2),
    );
    assert_eq!(weak_structure(&eye, &gf, &o), vec![t(&[1, 0]), t(&[1, 1])]);
}

/// CASE 11a, asserted in FaultDetectionTools' tests: for each set of test
/// frequencies the strongly achievable signatures are the weak ones whose
/// `fdichkspec` dimension is positive; at {0, 2} only [1 1] (neither output
/// sees f1 strongly, their combination does), and the filter achieves it.
#[test]
fn case11a_strong_signatures_are_the_feasible_weak_ones() {
    let gf = example("strong_detectability.ema", "Strong11a");
    let weak_opts = FdiOptions {
        fd_gain_tol: 1e-3,
        ..Default::default()
    };
    let weak = fdigenspec(&gf, &weak_opts).unwrap();
    assert_eq!(weak, vec![t(&[0, 1]), t(&[1, 0]), t(&[1, 1])]);
    for (freqs, want) in [
        (vec![0.0], vec![t(&[1, 1])]),
        (vec![2.0], weak.clone()),
        (vec![0.0, 2.0], vec![t(&[1, 1])]),
    ] {
        let o = FdiOptions {
            fd_freq: freqs.clone(),
            ..weak_opts.clone()
        };
        let strong = fdigenspec(&gf, &o).unwrap();
        assert_eq!(strong, want, "at {freqs:?}");
        let chk = fdichkspec(&gf, &weak, &o).unwrap();
        let feasible: Vec<Vec<bool>> = weak
            .iter()
            .zip(&chk)
            .filter(|(_, c)| c.rdim() > 0)
            .map(|(r, _)| r.clone())
            .collect();
        assert_eq!(feasible, want, "fdichkspec at {freqs:?}");
    }
    let o = FdiOptions {
        fd_freq: vec![0.0, 2.0],
        sdeg: Some(-3.0),
        smarg: Some(-3.0),
        ..weak_opts
    };
    let f = efdsyn(&gf, &o).unwrap();
    assert_eq!(f.structure, t(&[1, 1]));
    let v = verify(&gf, &f.q, &t(&[1, 1]), f.order, &o);
    assert!(v.passed(), "{:?}", v.failures());
}

/// CASE 11c: the improper `Gf = [s; s² + 4]` (singular E) is strongly
/// detectable at {0, 2} by a static filter: neither output alone is (zeros
/// at 0 and ±2j), and `a y₁ + b y₂` with `a, b ≠ 0` sees `a s + b (s² + 4)`,
/// nonzero at both (the least order a polynomial row of degree 0 gives; its
/// internal form is improper, as the plant is). Varga's compound design
/// makes `[Q R_f]` proper and needs order 1 for that.
#[test]
fn case11c_improper_channel_strongly_detectable() {
    use fdic_compiler::fdi::spec::fdisspec;
    let sys = example("descriptor_improper.ema", "Improper11c");
    assert!(sys.e.is_some());
    let o = FdiOptions {
        sdeg: Some(-3.0),
        smarg: Some(-3.0),
        fd_freq: vec![0.0, 2.0],
        ..Default::default()
    };
    let f = efdsyn(&sys, &o).unwrap();
    assert_eq!(f.order, 0);
    assert_eq!(fdisspec(&f.q, &[0.0, 2.0], &o).unwrap(), vec![t(&[1, 1])]);
    let v = verify(&sys, &f.q, &t(&[1]), f.order, &o);
    assert!(v.passed(), "{:?}", v.failures());
}

/// CASE 4 as an exact problem: the noise is not decoupled, and the
/// verifier reports the fault-to-noise gap ‖R_f‖∞− / ‖R_w‖∞.
#[test]
fn case4_exact_filter_reports_the_fault_to_noise_gap() {
    let sys = example("ex5_5_noise.ema", "Ex5_5");
    assert_eq!(sys.groups.noise, 1);
    let o = FdiOptions {
        sdeg: Some(-1.0),
        ..Default::default()
    };
    let f = efdsyn(&sys, &o).unwrap();
    let v = verify(&sys, &f.q, &[true, true], f.order, &o);
    assert!(v.passed(), "{:?}", v.failures());
    let gap = v.fault_to_noise_gap.expect("noise declared");
    assert!(gap.is_finite() && gap > 0.0, "gap {gap}");
    // The verifier's figures come from the frequency response of Q [G; I 0];
    // they equal the H∞ norms of the filter's own internal form.
    use fdic_compiler::numerics::norms::hinf_norm;
    let col = |j: usize| {
        let c = fdic_compiler::fdi::select_inputs(&f.r, &[j], Default::default());
        hinf_norm(&c, None, &o.tol).unwrap().0
    };
    let (n1, n2, nw) = (col(0), col(1), col(2));
    let cond = n1.min(n2) / n1.max(n2);
    assert!(
        (v.sensitivity_condition - cond).abs() <= 1e-6 * cond,
        "{} vs {cond}",
        v.sensitivity_condition
    );
    assert!(
        (gap - n1.min(n2) / nw).abs() <= 1e-6 * gap,
        "{gap} vs {}",
        n1.min(n2) / nw
    );
}

/// CASE 11b: `Gf = [1/s; 1/(s²+4)]` has poles on the test frequencies 0 and
/// 2j; the filter moves them first, and is strongly sensitive at both.
/// CASE 11d: `G = [1/(s²+1) 1/s]` is weakly `[1 1]` and strongly nothing at {0, 1}.
#[test]
fn case11b_and_11d_poles_on_the_test_frequencies() {
    use fdic_compiler::fdi::spec::fdisspec;
    let sys = example("poles_on_test_frequencies.ema", "Poles11b");
    let o = FdiOptions {
        sdeg: Some(-3.0),
        fd_freq: vec![0.0, 2.0],
        ..Default::default()
    };
    let f = efdsyn(&sys, &o).unwrap();
    assert_eq!(fdisspec(&f.r, &[0.0, 2.0], &o).unwrap(), vec![t(&[1])]);
    assert!(f.poles.iter().all(|p| p.re < 0.0));
    let g = example("genspec_corners.ema", "Corner11d1");
    let w = FdiOptions {
        fd_tol: 1e-5,
        ..Default::default()
    };
    assert_eq!(fdigenspec(&g, &w).unwrap(), vec![t(&[1, 1])]);
    let s = FdiOptions {
        fd_freq: vec![0.0, 1.0],
        fd_gain_tol: 1e-5,
        ..w
    };
    assert!(fdigenspec(&g, &s).unwrap().is_empty());
}
