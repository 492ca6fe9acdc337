//! Norms, balanced truncation and discretization against SLICOT (AB13DD,
//! AB13BD, AB09AD values stored in the fixtures) and against exact
//! reference values.

use fdic_compiler::numerics::complex::C64;
use fdic_compiler::numerics::discretize::{c2d, expm, Method};
use fdic_compiler::numerics::linalg::from_rows;
use fdic_compiler::numerics::norms::{h2_norm, hinf_minus, hinf_norm, sigma_min_over};
use fdic_compiler::numerics::reduction::{balanced_truncation, OrderChoice};
use fdic_compiler::numerics::{DescriptorSystem, Tolerances};
use serde_json::Value;

mod common;

fn norm_fixtures() -> Vec<(Value, DescriptorSystem)> {
    common::section("norm_systems")
        .into_iter()
        .map(|s| {
            let g = common::system(&s);
            (s, g)
        })
        .collect()
}

#[test]
fn hinf_norms_match_ab13dd_to_1e8() {
    let tol = Tolerances::default();
    let fx = norm_fixtures();
    assert!(fx.len() >= 15);
    for (s, g) in fx {
        let want = s["hinf"].as_f64().unwrap();
        let (got, _) = hinf_norm(&g, None, &tol).unwrap();
        let rel = (got - want).abs() / want;
        assert!(
            rel < 1e-8,
            "{}: {got} vs SLICOT {want} (rel {rel:e})",
            s["name"]
        );
    }
}

#[test]
fn h2_norms_and_hankel_singular_values_match_slicot() {
    let tol = Tolerances::default();
    let (mut h2s, mut hsvs) = (0, 0);
    for (s, g) in norm_fixtures() {
        if let Some(want) = s.get("h2").and_then(Value::as_f64) {
            let got = h2_norm(&g, &tol).unwrap();
            assert!(
                (got - want).abs() < 1e-10 * want,
                "{}: H2 {got} vs {want}",
                s["name"]
            );
            h2s += 1;
        }
        if let Some(want) = s.get("hsv").and_then(Value::as_array) {
            let r = balanced_truncation(&g, OrderChoice::Order(1), &tol).unwrap();
            let first = want[0].as_f64().unwrap();
            for (k, w) in want.iter().enumerate() {
                let w = w.as_f64().unwrap();
                // Directions below √ε·σ₁ are not resolved by the Gramian factors (see equations.rs).
                if w > 1e-6 * first {
                    assert!(
                        (r.hsv[k] - w).abs() < 1e-8 * first,
                        "{} σ{k}: {} vs {w}",
                        s["name"],
                        r.hsv[k]
                    );
                }
            }
            hsvs += 1;
        }
    }
    assert!(h2s >= 6 && hsvs >= 10, "{h2s} H2 and {hsvs} HSV fixtures");
}

#[test]
fn balanced_truncation_respects_its_error_bound() {
    let tol = Tolerances::default();
    for (s, g) in norm_fixtures() {
        if g.order() < 4 || s.get("hsv").is_none() {
            continue;
        }
        for r in [1, 2, g.order() / 2] {
            let red = balanced_truncation(&g, OrderChoice::Order(r), &tol).unwrap();
            assert_eq!(red.sys.order(), r);
            let err = fdic_compiler::numerics::ops::parallel(&g, &{
                let mut m = red.sys.clone();
                m.c = -&m.c;
                m.d = -&m.d;
                m
            })
            .unwrap();
            let (e, _) = hinf_norm(&err, None, &tol).unwrap();
            assert!(
                e <= red.error_bound * (1.0 + 1e-6) + 1e-12,
                "{} r={r}: ‖G−G_r‖∞ = {e} > bound {}",
                s["name"],
                red.error_bound
            );
        }
    }
}

/// A stable fixture plus an integrator and an unstable mode at 2: the split
/// recovers the fixture as the stable part, and balanced truncation reduces
/// only that part (Hankel singular values of the fixture, the two poles kept).
#[test]
fn unstable_models_are_split_and_only_the_stable_part_is_truncated() {
    use fdic_compiler::numerics::ops::parallel;
    use fdic_compiler::numerics::pencil::system_poles;
    use fdic_compiler::numerics::split::stable_unstable;
    let tol = Tolerances::default();
    let neg = |g: &DescriptorSystem| {
        let mut m = g.clone();
        m.c = -&m.c;
        m.d = -&m.d;
        m
    };
    let mut tested = 0;
    for (s, g) in norm_fixtures() {
        if g.order() < 4 || s.get("hsv").is_none() || g.ts.is_some() {
            continue;
        }
        let (m, p) = (g.ninputs(), g.noutputs());
        let a = from_rows(&[&[0.0, 1.0], &[0.0, 2.0]]);
        let b = faer::Mat::from_fn(2, m, |i, j| 1.0 + (i + 2 * j) as f64 * 0.5);
        let c = faer::Mat::from_fn(p, 2, |i, j| 1.0 - (2 * i + j) as f64 * 0.25);
        let gu = DescriptorSystem::standard(a, b, c, faer::Mat::zeros(p, m));
        let mut gg = parallel(&g, &gu).unwrap();
        gg.groups = g.groups;
        let sp = stable_unstable(&gg, &tol).unwrap();
        assert_eq!(sp.unstable.order(), 2, "{}", s["name"]);
        assert_eq!(sp.stable.order(), g.order());
        let scale = hinf_norm(&g, None, &tol).unwrap().0;
        let diff = hinf_norm(&parallel(&sp.stable, &neg(&g)).unwrap(), None, &tol)
            .unwrap()
            .0;
        assert!(diff <= 1e-8 * scale, "{}: ‖G_s − G‖∞ = {diff:e}", s["name"]);
        let red = balanced_truncation(&gg, OrderChoice::Order(4), &tol).unwrap();
        assert_eq!((red.sys.order(), red.unstable_order), (4, 2));
        let want: Vec<f64> = s["hsv"]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap())
            .collect();
        for (h, w) in red.hsv.iter().zip(&want) {
            assert!(
                (h - w).abs() <= 1e-8 * want[0],
                "{}: hsv {h} vs {w}",
                s["name"]
            );
        }
        let mut poles = system_poles(&red.sys, &tol).finite_eigenvalues;
        poles.sort_by(|x, y| y.re.total_cmp(&x.re));
        assert!(
            (poles[0].re - 2.0).abs() < 1e-9 && poles[1].abs() < 1e-9,
            "{poles:?}"
        );
        let rs = stable_unstable(&red.sys, &tol).unwrap();
        let e = hinf_norm(&parallel(&g, &neg(&rs.stable)).unwrap(), None, &tol)
            .unwrap()
            .0;
        assert!(
            e <= red.error_bound * (1.0 + 1e-6) + 1e-12,
            "{}: {e} > {}",
            s["name"],
            red.error_bound
        );
        let low = balanced_truncation(&gg, OrderChoice::Order(1), &tol).unwrap_err();
        assert!(low.to_string().contains("at least 2"), "{low}");
        tested += 1;
    }
    assert!(tested >= 3, "{tested} fixtures");
}

#[test]
fn exact_reference_values() {
    let tol = Tolerances::default();
    // 1/(s+1): ‖·‖∞ = 1 at ω = 0, ‖·‖₂ = 1/√2.
    let g = DescriptorSystem::standard(
        from_rows(&[&[-1.]]),
        from_rows(&[&[1.]]),
        from_rows(&[&[1.]]),
        from_rows(&[&[0.]]),
    );
    assert!((hinf_norm(&g, None, &tol).unwrap().0 - 1.0).abs() < 1e-12);
    assert!((h2_norm(&g, &tol).unwrap() - 0.5f64.sqrt()).abs() < 1e-14);
    // Lightly damped resonance ω_n = 10, ζ = 0.01: peak 1/(2ζ√(1−ζ²)) at ω_n√(1−2ζ²).
    let z = 0.01;
    let g = DescriptorSystem::standard(
        from_rows(&[&[0., 1.], &[-100., -2.0 * z * 10.0]]),
        from_rows(&[&[0.], &[100.]]),
        from_rows(&[&[1., 0.]]),
        from_rows(&[&[0.]]),
    );
    let (nrm, w) = hinf_norm(&g, None, &tol).unwrap();
    let want = 1.0 / (2.0 * z * (1.0 - z * z).sqrt());
    assert!((nrm - want).abs() < 1e-8 * want, "{nrm} vs {want}");
    assert!((w.unwrap() - 10.0 * (1.0 - 2.0 * z * z).sqrt()).abs() < 1e-3);
    // Unstable and improper systems: infinite norms.
    let u = DescriptorSystem::standard(
        from_rows(&[&[1.]]),
        from_rows(&[&[1.]]),
        from_rows(&[&[1.]]),
        from_rows(&[&[0.]]),
    );
    assert!(hinf_norm(&u, None, &tol).unwrap().0.is_infinite());
    // H∞−: columns 1/(s+1) and 3/(s+2) → min(1, 1.5) = 1.
    let g = DescriptorSystem::standard(
        from_rows(&[&[-1., 0.], &[0., -2.]]),
        from_rows(&[&[1., 0.], &[0., 3.]]),
        from_rows(&[&[1., 1.]]),
        from_rows(&[&[0., 0.]]),
    );
    let (hm, cols) = hinf_minus(&g, &tol).unwrap();
    assert!((hm - 1.0).abs() < 1e-10 && (cols[1] - 1.5).abs() < 1e-10);
    assert!((sigma_min_over(&g, &[0.0]) - (1.0f64 + 2.25).sqrt()).abs() < 1e-12);
}

#[test]
fn matrix_exponential_and_discretizations() {
    let tol = Tolerances::default();
    // exp of a rotation generator and of a large-norm matrix (scaling and squaring).
    let w = 3.0;
    let r = expm(&from_rows(&[&[0., w], &[-w, 0.]]));
    assert!((r[(0, 0)] - w.cos()).abs() < 1e-14 && (r[(0, 1)] - w.sin()).abs() < 1e-14);
    let big = expm(&from_rows(&[&[-50., 49.], &[0., -1.]]));
    let want01 = 49.0 * ((-1f64).exp() - (-50f64).exp()) / 49.0;
    assert!((big[(0, 1)] - want01).abs() < 1e-14, "{}", big[(0, 1)]);
    // ZOH of 1/(s+a): a_d = e^{−aT}, b_d = (1 − e^{−aT})/a.
    let (a, ts) = (2.0, 0.1);
    let g = DescriptorSystem::standard(
        from_rows(&[&[-a]]),
        from_rows(&[&[1.]]),
        from_rows(&[&[1.]]),
        from_rows(&[&[0.]]),
    );
    let d = c2d(&g, ts, Method::Zoh, &tol).unwrap();
    assert!((d.a[(0, 0)] - (-a * ts).exp()).abs() < 1e-15);
    assert!((d.b[(0, 0)] - (1.0 - (-a * ts).exp()) / a).abs() < 1e-15);
    // ZOH keeps the DC gain; Tustin with prewarping matches G(jω) at ω exactly.
    let h = DescriptorSystem::standard(
        from_rows(&[&[0., 1.], &[-4., -0.4]]),
        from_rows(&[&[0.], &[4.]]),
        from_rows(&[&[1., 0.]]),
        from_rows(&[&[0.]]),
    );
    let hz = c2d(&h, 0.05, Method::Zoh, &tol).unwrap();
    let dc_c = h.eval(C64::ZERO).unwrap()[0][0];
    let dc_d = hz.eval(C64::ONE).unwrap()[0][0];
    assert!((dc_c - dc_d).abs() < 1e-12);
    let wp = 2.0;
    for (sys, name) in [
        (h.clone(), "standard"),
        (
            {
                // The same transfer function as a descriptor system with a non-dynamic state.
                let mut e = DescriptorSystem::standard(
                    from_rows(&[&[0., 1., 0.], &[-4., -0.4, 0.], &[1., 0., -1.]]),
                    from_rows(&[&[0.], &[4.], &[0.]]),
                    from_rows(&[&[0., 0., 1.]]),
                    from_rows(&[&[0.]]),
                );
                e.e = Some(from_rows(&[&[1., 0., 0.], &[0., 1., 0.], &[0., 0., 0.]]));
                e
            },
            "descriptor",
        ),
    ] {
        let t = c2d(&sys, 0.05, Method::Tustin(Some(wp)), &tol).unwrap();
        let gc = sys.eval(C64::new(0.0, wp)).unwrap()[0][0];
        let gd = t
            .eval(C64::new((wp * 0.05).cos(), (wp * 0.05).sin()))
            .unwrap()[0][0];
        assert!(
            (gc - gd).abs() < 1e-12 * gc.abs(),
            "{name}: {gc:?} vs {gd:?}"
        );
    }
    // An improper system has no ZOH equivalent.
    let mut imp = DescriptorSystem::standard(
        from_rows(&[&[1., 0.], &[0., 1.]]),
        from_rows(&[&[0.], &[1.]]),
        from_rows(&[&[1., 0.]]),
        from_rows(&[&[0.]]),
    );
    imp.e = Some(from_rows(&[&[0., 1.], &[0., 0.]]));
    assert!(c2d(&imp, 0.1, Method::Zoh, &tol).is_err());
}
