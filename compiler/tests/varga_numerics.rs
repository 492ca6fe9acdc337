//! `glnull`, `glcf` and `gir` on the cases of `varga-cases.md` that exercise
//! them (CASES 1–3: the nullspace of `[G_u G_d; I 0]`, its degree, the
//! stabilized first-order filter and its poles), plus property checks of
//! the nullspace on random systems.

use faer::Mat;
use fdic_compiler::numerics::complex::C64;
use fdic_compiler::numerics::coprime::{glcf, PoleOptions};
use fdic_compiler::numerics::linalg::from_rows;
use fdic_compiler::numerics::nullspace::glnull;
use fdic_compiler::numerics::pencil::system_poles;
use fdic_compiler::numerics::{gir, DescriptorSystem, Tolerances};

mod common;

/// `[G_u G_d G_f; I 0 0]` from a realization with inputs grouped (u, d, f).
fn extended(a: &[&[f64]], b: &[&[f64]], c: &[&[f64]], d: &[&[f64]], mu: usize) -> DescriptorSystem {
    let (a, b, c, d) = (from_rows(a), from_rows(b), from_rows(c), from_rows(d));
    let (n, m, p) = (a.nrows(), b.ncols(), c.nrows());
    let mut ce = Mat::zeros(p + mu, n);
    ce.submatrix_mut(0, 0, p, n).copy_from(&c);
    let mut de = Mat::zeros(p + mu, m);
    de.submatrix_mut(0, 0, p, m).copy_from(&d);
    for i in 0..mu {
        de[(p + i, i)] = 1.0;
    }
    DescriptorSystem::standard(a, b, ce, de)
}

fn case(k: usize) -> (DescriptorSystem, usize) {
    // (system [G_u G_d G_f; I 0 0], mf)
    match k {
        1 => (
            extended(
                &[&[-2., 0.], &[0., -3.]],
                &[&[-1., 1., -1., 0.], &[-1., 0., 0., 0.]],
                &[&[1., 0.], &[0., 1.]],
                &[&[1., 0., 1., 0.], &[1., 0., 0., 1.]],
                1,
            ),
            2,
        ),
        2 => (
            extended(
                &[&[-2., 0.], &[0., -3.]],
                &[&[-1., -3., -1., 0.], &[-1., 0., -1., 0.]],
                &[&[1., 0.], &[0., 1.]],
                &[&[1., 1., 1., 0.], &[1., 0., 1., 1.]],
                1,
            ),
            2,
        ),
        _ => (
            extended(
                &[&[2., 0., 0.], &[0., 3., 0.], &[0., 0., -2.]],
                &[&[3., 0., 3., 0.], &[5., 0., 5., 0.], &[0., -3., 0., 0.]],
                &[&[1., 0., 1.], &[0., 1., 0.]],
                &[&[1., 1., 1., 0.], &[1., 0., 1., 1.]],
                1,
            ),
            2,
        ),
    }
}

const POINTS: [C64; 3] = [
    C64 { re: 0.3, im: 1.2 },
    C64 { re: -0.7, im: 0.4 },
    C64 { re: 1.5, im: -2.0 },
];

fn sub_cols(g: &[Vec<C64>], from: usize, to: usize) -> Vec<Vec<C64>> {
    g.iter().map(|r| r[from..to].to_vec()).collect()
}

fn mul(a: &[Vec<C64>], b: &[Vec<C64>]) -> Vec<Vec<C64>> {
    (0..a.len())
        .map(|i| {
            (0..b[0].len())
                .map(|j| (0..b.len()).fold(C64::ZERO, |s, l| s + a[i][l] * b[l][j]))
                .collect()
        })
        .collect()
}

fn maxabs(a: &[Vec<C64>]) -> f64 {
    a.iter().flatten().map(|x| x.abs()).fold(0.0, f64::max)
}

/// `[Q R_f]` at λ, with `Q` over `[y; u]` (p + mu columns).
fn check_nullspace(g: &DescriptorSystem, mf: usize, ns: &DescriptorSystem, pe: usize) {
    let m1 = g.ninputs() - mf;
    for z in POINTS {
        let ge = g.eval(z).unwrap();
        let qr = ns.eval(z).unwrap();
        let q = sub_cols(&qr, 0, pe);
        let rf = sub_cols(&qr, pe, pe + mf);
        let scale = maxabs(&q).max(1.0) * maxabs(&ge).max(1.0);
        let dec = mul(&q, &sub_cols(&ge, 0, m1));
        assert!(maxabs(&dec) < 1e-12 * scale, "Q·[G_u G_d; I 0] = {dec:?}");
        let want = mul(&q, &sub_cols(&ge, m1, m1 + mf));
        let diff: Vec<Vec<C64>> = want
            .iter()
            .zip(&rf)
            .map(|(a, b)| a.iter().zip(b).map(|(x, y)| *x - *y).collect())
            .collect();
        assert!(maxabs(&diff) < 1e-12 * scale, "R_f ≠ Q·G_f");
    }
}

#[test]
fn case1_nullspace_sees_only_the_second_fault() {
    let (g, mf) = case(1);
    let tol = Tolerances::default();
    let ns = glnull(&g, mf, &tol).unwrap();
    assert_eq!(ns.degrees, vec![1]);
    check_nullspace(&g, mf, &ns.sys, 3);
    // Derived: N = [0, 1, −(s+2)/(s+3)]: R_f = [0, 1] up to a scalar factor.
    for z in POINTS {
        let v = ns.sys.eval(z).unwrap();
        assert!(
            v[0][3].abs() < 1e-12 * v[0][4].abs(),
            "f1 must be invisible: {v:?}"
        );
        assert!(v[0][0].abs() < 1e-12 * v[0][4].abs());
    }
}

#[test]
fn case2_and_case3_first_order_filters_with_poles_at_minus_3() {
    let tol = Tolerances::default();
    for k in [2, 3] {
        let (g, mf) = case(k);
        let ns = glnull(&g, mf, &tol).unwrap();
        assert_eq!(ns.degrees, vec![1], "case {k}");
        assert_eq!(ns.sys.order(), 1);
        check_nullspace(&g, mf, &ns.sys, 3);
        let opts = PoleOptions {
            sdeg: Some(-3.0),
            smarg: Some(-3.0),
            ..Default::default()
        };
        let lcf = glcf(&ns.sys, &opts, &tol).unwrap();
        assert_eq!(lcf.poles.len(), 1);
        assert!(
            (lcf.poles[0].re + 3.0).abs() < 1e-12 && lcf.poles[0].im == 0.0,
            "case {k}: {:?}",
            lcf.poles
        );
        check_nullspace(&g, mf, &lcf.n, 3);
        // Normalize by R_f[1,1](∞) and compare with the User's Guide filter.
        let dinf = lcf.n.d[(0, 3)];
        for z in POINTS {
            let v = lcf.n.eval(z).unwrap();
            let q: Vec<C64> = v[0].iter().map(|x| *x * (1.0 / dinf)).collect();
            let (num2, num3) = if k == 2 {
                (z + C64::real(3.0), z + C64::real(2.0))
            } else {
                (z - C64::real(3.0), z + C64::real(2.0))
            };
            let den = z + C64::real(3.0);
            let want = [C64::ZERO, num2 / den, -(num3 / den)];
            for j in 0..3 {
                assert!(
                    (q[j] - want[j]).abs() < 1e-10,
                    "case {k} Q[{j}] at {z:?}: {:?} vs {:?}",
                    q[j],
                    want[j]
                );
            }
        }
        let poles = system_poles(&lcf.n, &tol);
        assert!((poles.finite_eigenvalues[0].re + 3.0).abs() < 1e-12);
    }
}

#[test]
fn gir_of_a_nonminimal_stack_recovers_the_case_orders() {
    // [G; G] realized twice over (order 2n) is irreducible at order n.
    let tol = Tolerances::default();
    for k in [1, 2, 3] {
        let (g, _) = case(k);
        let n = g.order();
        let stacked = fdic_compiler::numerics::ops::parallel(&g, &g).unwrap();
        assert_eq!(stacked.order(), 2 * n);
        let r = gir(&stacked, &tol).unwrap();
        assert_eq!(r.order(), n, "case {k}");
    }
}

#[test]
fn glcf_places_every_pole_when_asked_and_refuses_hidden_modes() {
    let tol = Tolerances::default();
    // A 3rd-order system with a complex pair: all poles to −10, −10 ± 1i... then to −2, −3, −4.
    let g = DescriptorSystem::standard(
        from_rows(&[&[0., 1., 0.], &[-2., 0.5, 1.], &[0., 0., 1.]]),
        from_rows(&[&[0.], &[1.], &[1.]]),
        from_rows(&[&[1., 0., 0.], &[0., 0., 1.]]),
        from_rows(&[&[0.], &[0.]]),
    );
    let opts = PoleOptions {
        poles: vec![C64::real(-2.), C64::real(-3.), C64::real(-4.)],
        assign_all: true,
        ..Default::default()
    };
    let l = glcf(&g, &opts, &tol).unwrap();
    let mut got: Vec<f64> = l.poles.iter().map(|z| z.re).collect();
    got.sort_by(f64::total_cmp);
    for (x, w) in got.iter().zip([-4., -3., -2.]) {
        assert!((x - w).abs() < 1e-9, "{got:?}");
    }
    // G = M⁻¹N at test points.
    for z in POINTS {
        let (n, m, gz) = (
            l.n.eval(z).unwrap(),
            l.m.eval(z).unwrap(),
            g.eval(z).unwrap(),
        );
        let mg = mul(&m, &gz);
        for i in 0..2 {
            assert!((mg[i][0] - n[i][0]).abs() < 1e-10);
        }
    }
    // An unstable mode the outputs cannot see: refused with a reason.
    let hidden = DescriptorSystem::standard(
        from_rows(&[&[1., 0.], &[0., -1.]]),
        from_rows(&[&[1.], &[1.]]),
        from_rows(&[&[0., 1.]]),
        from_rows(&[&[0.]]),
    );
    let err = glcf(&hidden, &PoleOptions::default(), &tol).unwrap_err();
    assert!(err.to_string().contains("not observable"), "{err}");
    // Discrete time: pole 1.5 moved inside to the stability degree 0.5.
    let mut dsys = DescriptorSystem::standard(
        from_rows(&[&[1.5]]),
        from_rows(&[&[1.]]),
        from_rows(&[&[1.]]),
        from_rows(&[&[0.]]),
    );
    dsys.ts = Some(0.1);
    let l = glcf(
        &dsys,
        &PoleOptions {
            sdeg: Some(0.5),
            ..Default::default()
        },
        &tol,
    )
    .unwrap();
    assert!((l.poles[0].re - 0.5).abs() < 1e-12);
}

#[test]
fn glcf_on_a_descriptor_system_with_singular_e() {
    let tol = Tolerances::default();
    // Unstable pole 2 plus a non-dynamic mode.
    let mut g = DescriptorSystem::standard(
        from_rows(&[&[2., 0.], &[1., -1.]]),
        from_rows(&[&[1.], &[1.]]),
        from_rows(&[&[1., 1.]]),
        from_rows(&[&[0.]]),
    );
    g.e = Some(from_rows(&[&[1., 0.], &[0., 0.]]));
    let l = glcf(
        &g,
        &PoleOptions {
            sdeg: Some(-1.0),
            ..Default::default()
        },
        &tol,
    )
    .unwrap();
    assert_eq!(l.poles.len(), 1);
    assert!((l.poles[0].re + 1.0).abs() < 1e-12);
    for z in POINTS {
        let (n, m, gz) = (
            l.n.eval(z).unwrap(),
            l.m.eval(z).unwrap(),
            g.eval(z).unwrap(),
        );
        assert!((m[0][0] * gz[0][0] - n[0][0]).abs() < 1e-10);
    }
}

/// Random tall systems: the nullspace has p − rank(G₁) rows, order Σ degrees,
/// annihilates G₁ and carries N·G₂.
#[test]
fn nullspace_properties_on_random_systems() {
    let tol = Tolerances::default();
    let mut rnd = common::uniform(7);
    for trial in 0..60 {
        let n = 1 + trial % 6;
        let m1 = 1 + trial % 3;
        let m2 = trial % 2 + 1;
        let p = m1 + 1 + trial % 3;
        let g = DescriptorSystem::standard(
            Mat::from_fn(n, n, |_, _| rnd()),
            Mat::from_fn(n, m1 + m2, |_, _| rnd()),
            Mat::from_fn(p, n, |_, _| rnd()),
            Mat::from_fn(p, m1 + m2, |_, _| if trial % 4 == 0 { 0.0 } else { rnd() }),
        );
        let ns = glnull(&g, m2, &tol).unwrap();
        assert_eq!(ns.degrees.len(), p - m1, "trial {trial}");
        assert_eq!(
            ns.sys.order(),
            ns.degrees.iter().sum::<usize>(),
            "trial {trial}"
        );
        check_nullspace(&g, m2, &ns.sys, p);
    }
}

/// The 5-state, 4-input example of DescriptorSystems.jl's cover tests: for
/// `m1 = 1..4` the right Type-1 cover has staircase blocks `[m1, 1]`
/// (order `m1 + 1`), and the left cover of the dual system the same.
#[test]
fn covers_reproduce_the_reference_example() {
    use fdic_compiler::numerics::cover::{glmcover1, grmcover1};
    let tol = Tolerances::default();
    let a = from_rows(&[
        &[0., 0., 0., 0., -1.],
        &[1., 0., 0., 0., -1.],
        &[0., 0., -1., -1., 0.],
        &[0., 0., -1., 1., 0.],
        &[1., 1., 1., 0., 0.],
    ]);
    let b = from_rows(&[
        &[1., 0., 0., 0.],
        &[0., 0., 1., 0.],
        &[0., 1., 0., 0.],
        &[0., 1., 0., 1.],
        &[0., -1., 0., 0.],
    ]);
    let sys =
        DescriptorSystem::standard(a.clone(), b.clone(), Mat::identity(5, 5), Mat::zeros(5, 4));
    for m1 in 1..=4 {
        let cov = grmcover1(&sys, m1, &tol).unwrap();
        assert_eq!(cov.stdim, vec![m1, 1], "m1 = {m1}");
        assert_eq!(cov.x.order(), m1 + 1);
        for z in POINTS {
            let g = sys.eval(z).unwrap();
            let (x, y) = (cov.x.eval(z).unwrap(), cov.y.eval(z).unwrap());
            for i in 0..5 {
                for j in 0..m1 {
                    let mut want = g[i][j];
                    for k in 0..4 - m1 {
                        want = want + g[i][m1 + k] * y[k][j];
                    }
                    assert!((x[i][j] - want).abs() < 1e-10, "m1 = {m1}: X ≠ X₁ + X₂Y");
                }
            }
        }
        let dual = DescriptorSystem::standard(
            a.transpose().to_owned(),
            Mat::identity(5, 5),
            b.transpose().to_owned(),
            Mat::zeros(4, 5),
        );
        let lc = glmcover1(&dual, m1, &tol).unwrap();
        assert_eq!(lc.x.order(), m1 + 1, "left, p1 = {m1}");
    }
}

/// Random compound systems: the identity `X = X₁ + Y X₂` and an order no
/// larger than the order of `X₁` alone.
#[test]
fn glmcover1_identity_on_random_systems() {
    use fdic_compiler::numerics::cover::glmcover1;
    let tol = Tolerances::default();
    let mut rnd = common::uniform(99);
    for trial in 0..40 {
        let n = 1 + trial % 7;
        let (p1, p2, m) = (1 + trial % 2, 1 + trial % 3, 1 + trial % 2);
        let sys = DescriptorSystem::standard(
            Mat::from_fn(n, n, |_, _| rnd()),
            Mat::from_fn(n, m, |_, _| rnd()),
            Mat::from_fn(p1 + p2, n, |_, _| rnd()),
            Mat::from_fn(p1 + p2, m, |_, _| rnd()),
        );
        let cov = glmcover1(&sys, p1, &tol).unwrap();
        assert!(cov.x.order() <= n, "trial {trial}");
        for z in POINTS {
            let g = sys.eval(z).unwrap();
            let x = cov.x.eval(z).unwrap();
            let y = cov.y.eval(z).unwrap();
            for i in 0..p1 {
                for j in 0..m {
                    let mut want = g[i][j];
                    for k in 0..p2 {
                        want = want + y[i][k] * g[p1 + k][j];
                    }
                    assert!(
                        (x[i][j] - want).abs() < 1e-8 * (1.0 + want.abs()),
                        "trial {trial}: X ≠ X₁ + Y X₂"
                    );
                }
            }
        }
    }
}
