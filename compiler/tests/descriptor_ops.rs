//! Interconnections, inversion, evaluation and realizations of descriptor
//! systems, checked through their frequency responses (an invariant of the
//! realization) and, for the irreducible orders, against SLICOT TG01JD.

use fdic_compiler::numerics::complex::C64;
use fdic_compiler::numerics::ops::{
    dc_gain, eval_at, feedback, hconcat, inverse, parallel, series, vconcat, Point,
};
use fdic_compiler::numerics::{gir, gminreal, gss2ss, DescriptorSystem, RankMethod, Tolerances};
use serde_json::Value;

type CMat = Vec<Vec<C64>>;

const POINTS: [C64; 4] = [
    C64 { re: 0.37, im: 1.1 },
    C64 { re: -0.8, im: 0.3 },
    C64 { re: 0.0, im: 2.1 },
    C64 { re: 1.7, im: -0.6 },
];

fn mul(a: &CMat, b: &CMat) -> CMat {
    let (n, k, m) = (a.len(), b.len(), b.first().map_or(0, |r| r.len()));
    (0..n)
        .map(|i| {
            (0..m)
                .map(|j| (0..k).fold(C64::ZERO, |s, l| s + a[i][l] * b[l][j]))
                .collect()
        })
        .collect()
}

fn add(a: &CMat, b: &CMat) -> CMat {
    a.iter()
        .zip(b)
        .map(|(x, y)| x.iter().zip(y).map(|(u, v)| *u + *v).collect())
        .collect()
}

fn dist(a: &CMat, b: &CMat) -> f64 {
    let mut num = 0.0f64;
    let mut den = 0.0f64;
    assert_eq!(a.len(), b.len());
    for (x, y) in a.iter().zip(b) {
        assert_eq!(x.len(), y.len());
        for (u, v) in x.iter().zip(y) {
            num = num.max((*u - *v).abs());
            den = den.max(v.abs());
        }
    }
    num / den.max(1.0)
}

fn ident(n: usize) -> CMat {
    (0..n)
        .map(|i| {
            (0..n)
                .map(|j| if i == j { C64::ONE } else { C64::ZERO })
                .collect()
        })
        .collect()
}

/// Inverse of a small complex matrix by Gauss–Jordan.
fn cinv(a: &CMat) -> CMat {
    fdic_compiler::numerics::complex::solve_complex(a.clone(), ident(a.len())).expect("invertible")
}

fn sys(
    a: &[&[f64]],
    e: Option<&[&[f64]]>,
    b: &[&[f64]],
    c: &[&[f64]],
    d: &[&[f64]],
) -> DescriptorSystem {
    let m = |r: &[&[f64]]| fdic_compiler::numerics::linalg::from_rows(r);
    let mut s = DescriptorSystem::standard(m(a), m(b), m(c), m(d));
    s.e = e.map(m);
    s
}

fn g1() -> DescriptorSystem {
    // 2 inputs, 2 outputs, standard.
    sys(
        &[&[-1., 2., 0.], &[-2., -1., 1.], &[0., 0.5, -3.]],
        None,
        &[&[1., 0.], &[0., 1.], &[1., 1.]],
        &[&[1., 0., 1.], &[0., 2., -1.]],
        &[&[0.5, 0.], &[0.1, 1.]],
    )
}

fn g2() -> DescriptorSystem {
    // 2 inputs, 2 outputs, descriptor with a non-dynamic mode and an impulsive chain.
    sys(
        &[
            &[-2., 0., 0., 0.],
            &[0., 1., 0., 0.],
            &[0., 0., 1., 0.],
            &[0., 0., 0., 1.],
        ],
        Some(&[
            &[1., 0., 0., 0.],
            &[0., 0., 0., 0.],
            &[0., 0., 0., 1.],
            &[0., 0., 0., 0.],
        ]),
        &[&[1., 0.], &[1., 1.], &[0., 1.], &[1., 0.]],
        &[&[1., 1., 0., 0.], &[0., 0., 1., 1.]],
        &[&[0., 0.], &[0., 0.2]],
    )
}

fn ev(g: &DescriptorSystem, z: C64) -> CMat {
    g.eval(z).expect("not a pole")
}

#[test]
fn interconnections_match_their_transfer_matrices() {
    let (a, b) = (g1(), g2());
    for z in POINTS {
        let (ga, gb) = (ev(&a, z), ev(&b, z));
        assert!(dist(&ev(&series(&a, &b).unwrap(), z), &mul(&gb, &ga)) < 1e-12);
        assert!(dist(&ev(&parallel(&a, &b).unwrap(), z), &add(&ga, &gb)) < 1e-12);
        let h = ev(&hconcat(&a, &b).unwrap(), z);
        let v = ev(&vconcat(&a, &b).unwrap(), z);
        for i in 0..2 {
            for j in 0..2 {
                assert!(
                    (h[i][j] - ga[i][j]).abs() < 1e-12 && (h[i][j + 2] - gb[i][j]).abs() < 1e-12
                );
                assert!(
                    (v[i][j] - ga[i][j]).abs() < 1e-12 && (v[i + 2][j] - gb[i][j]).abs() < 1e-12
                );
            }
        }
        // Negative feedback: (I + G_a G_b)⁻¹ … y = G_a (I + G_b G_a)⁻¹ r.
        let cl = ev(&feedback(&a, &b, false).unwrap(), z);
        let want = mul(&ga, &cinv(&add(&ident(2), &mul(&gb, &ga))));
        assert!(dist(&cl, &want) < 1e-10, "feedback at {z:?}");
        let clp = ev(&feedback(&a, &b, true).unwrap(), z);
        let neg_gb: CMat = gb.iter().map(|r| r.iter().map(|x| -*x).collect()).collect();
        let want = mul(&ga, &cinv(&add(&ident(2), &mul(&neg_gb, &ga))));
        assert!(dist(&clp, &want) < 1e-10, "positive feedback at {z:?}");
    }
    assert!(series(&a, &sys(&[&[-1.]], None, &[&[1.]], &[&[1.]], &[&[0.]])).is_err());
}

#[test]
fn inverses_standard_and_descriptor() {
    let tol = Tolerances::default();
    for g in [g1(), g2()] {
        let gi = inverse(&g, &tol).unwrap();
        for z in POINTS {
            let prod = mul(&ev(&gi, z), &ev(&g, z));
            assert!(dist(&prod, &ident(2)) < 1e-10, "G⁻¹G at {z:?}");
        }
    }
    // D = 0: strictly proper square system, inverse is improper but exists.
    let g = sys(
        &[&[-1., 0.], &[0., -2.]],
        None,
        &[&[1., 0.], &[0., 1.]],
        &[&[1., 1.], &[0., 1.]],
        &[&[0., 0.], &[0., 0.]],
    );
    let gi = inverse(&g, &tol).unwrap();
    for z in POINTS {
        assert!(dist(&mul(&ev(&gi, z), &ev(&g, z)), &ident(2)) < 1e-10);
    }
    // Rank-deficient: no inverse.
    let g = sys(
        &[&[-1.]],
        None,
        &[&[1., 1.]],
        &[&[1.], &[1.]],
        &[&[0., 0.], &[0., 0.]],
    );
    assert!(inverse(&g, &tol).is_err());
}

#[test]
fn dc_gain_and_value_at_infinity() {
    let tol = Tolerances::default();
    let a = g1();
    let dc = dc_gain(&a).unwrap();
    let g0 = ev(&a, C64::ZERO);
    for i in 0..2 {
        for j in 0..2 {
            assert!((dc[(i, j)] - g0[i][j].re).abs() < 1e-14);
        }
    }
    let inf = eval_at(&a, Point::Infinity, &tol).unwrap();
    assert!((inf[1][0].re - 0.1).abs() < 1e-14);
    // A proper descriptor system: G(∞) = D − C₂A₂₂⁻¹B₂ from its non-dynamic mode.
    let p = sys(
        &[&[-1., 0.], &[0., 2.]],
        Some(&[&[1., 0.], &[0., 0.]]),
        &[&[1.], &[4.]],
        &[&[1., 1.]],
        &[&[0.5]],
    );
    let inf = eval_at(&p, Point::Infinity, &tol).unwrap();
    assert!((inf[0][0].re - (0.5 - 2.0)).abs() < 1e-12, "{inf:?}");
    let far = ev(&p, C64::new(1e9, 0.0));
    assert!((far[0][0].re - inf[0][0].re).abs() < 1e-8);
    // g2 has an impulsive chain: improper, no value at infinity.
    assert!(eval_at(&g2(), Point::Infinity, &tol).is_none());
    // Integrator: pole at 0, no DC gain.
    assert!(dc_gain(&sys(&[&[0.]], None, &[&[1.]], &[&[1.]], &[&[0.]])).is_none());
}

mod common;

fn fixture_systems() -> Vec<(String, DescriptorSystem, Option<u64>, Option<u64>)> {
    common::section("systems")
        .iter()
        .map(|s| {
            (
                s["name"].as_str().unwrap().to_string(),
                common::system(s),
                s.get("tg01jd_order").and_then(Value::as_u64),
                s.get("tb01pd_order").and_then(Value::as_u64),
            )
        })
        .collect()
}

#[test]
fn irreducible_orders_match_tg01jd_and_keep_the_transfer_matrix() {
    let mut checked = 0;
    for (name, g, tg, tb) in fixture_systems() {
        for method in [RankMethod::Svd, RankMethod::ColumnPivotedQr] {
            let tol = Tolerances {
                rank: method,
                ..Tolerances::default()
            };
            let r = gir(&g, &tol).unwrap_or_else(|e| panic!("{name}: {e}"));
            if let Some(order) = tg.or(tb) {
                assert_eq!(r.order() as u64, order, "{name} ({method:?})");
            }
            for z in POINTS {
                if let (Some(x), Some(y)) = (g.eval(z), r.eval(z)) {
                    assert!(
                        dist(&y, &x) < 1e-8,
                        "{name}: G changed at {z:?} ({:e})",
                        dist(&y, &x)
                    );
                }
            }
        }
        checked += usize::from(tg.is_some());
    }
    assert!(
        checked >= 15,
        "{checked} descriptor fixtures with TG01JD orders"
    );
}

#[test]
fn standard_forms_of_proper_descriptor_systems() {
    let tol = Tolerances::default();
    let mut proper = 0;
    let mut improper = 0;
    for (name, g, _, _) in fixture_systems() {
        match gss2ss(&g, &tol) {
            Ok(s) => {
                assert!(s.e.is_none());
                for z in POINTS {
                    if let (Some(x), Some(y)) = (g.eval(z), s.eval(z)) {
                        assert!(dist(&y, &x) < 1e-8, "{name} gss2ss at {z:?}");
                    }
                }
                let m = gminreal(&g, &tol).unwrap();
                assert!(m.e.is_none() && m.order() <= s.order(), "{name}");
                proper += 1;
            }
            Err(e) => {
                assert!(e.to_string().contains("improper"), "{name}: {e}");
                // Improper: the transfer matrix grows without bound.
                let big = g.eval(C64::new(0.0, 1e7)).unwrap();
                let small = g.eval(C64::new(0.0, 1e3)).unwrap();
                let nb = big.iter().flatten().map(|x| x.abs()).fold(0.0, f64::max);
                let ns = small.iter().flatten().map(|x| x.abs()).fold(0.0, f64::max);
                assert!(
                    nb > 100.0 * ns,
                    "{name} said improper but |G| stays bounded"
                );
                improper += 1;
            }
        }
    }
    assert!(
        proper >= 30 && improper >= 3,
        "proper {proper}, improper {improper}"
    );
}
