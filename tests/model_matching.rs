//! Exact model matching of a constant reference (`match M_r;`, Varga's
//! EMMP): the book's Ex. 5.12c (triplex sensors) and Ex. 5.13, checked on
//! the emitted filters against the plant, independently of the synthesis.

use fdic_compiler::numerics::complex::C64;

/// `(filter order, poles, R_f(jω) per ω)` for each residual of `spec`.
fn run(path: &str, extra: &str, spec: &str) -> Vec<(usize, Vec<C64>, Vec<Vec<C64>>)> {
    let src = std::fs::read_to_string(path).unwrap() + extra;
    let file = fdic_grammar::parse(&src).expect("parses");
    let out = fdic_compiler::pipeline::run(&src, &file, spec, Default::default()).expect("runs");
    let sys = &out.system;
    let ext = fdic_compiler::fdi::extended(sys);
    let [_, _, f, _, _] = fdic_compiler::fdi::group_ranges(&sys.groups);
    out.report
        .bank
        .iter()
        .map(|r| {
            assert_eq!(
                r.status.as_str(),
                "verified",
                "{spec} row {}: {:?}",
                r.row,
                r.error
            );
            let m = r.matching.as_ref().expect("a matching report");
            assert!(m.error < 1e-10, "matching error {}", m.error);
            let q = r.q.as_ref().unwrap();
            let resp = [0.0, 1.0, 100.0]
                .iter()
                .map(|&w| {
                    let z = C64::new(0.0, w);
                    // At ω = 0 a point just off it (the plant has no pole there, but keep it general).
                    let z = if w == 0.0 { C64::new(0.0, 1e-9) } else { z };
                    let (qv, gv) = (q.eval(z).unwrap(), ext.eval(z).unwrap());
                    f.clone()
                        .map(|j| (0..qv[0].len()).fold(C64::ZERO, |a, c| a + qv[0][c] * gv[c][j]))
                        .collect()
                })
                .collect();
            (r.order.unwrap(), r.poles.clone(), resp)
        })
        .collect()
}

/// Ex. 5.12c: `R_f = M_r` by static filters (order 0), each row a multiple of its row of `M_r`.
#[test]
fn triplex_reference_is_matched_by_static_filters() {
    let mr = [[0.0, 1.0, -1.0], [-1.0, 0.0, 1.0], [1.0, -1.0, 0.0]];
    let rows = run("models/examples/triplex_sensors.ema", "", "TriplexMatch");
    for (i, (order, _, resp)) in rows.iter().enumerate() {
        assert_eq!(*order, 0);
        for rf in resp {
            let k = mr[i].iter().position(|&x| x != 0.0).unwrap();
            let c = rf[k] * (1.0 / mr[i][k]);
            for j in 0..3 {
                assert!((rf[j] - c * mr[i][j]).abs() < 1e-12 * c.abs());
            }
        }
    }
}

/// Ex. 5.13 (`M_r = I2`, sdeg = −1): the guide prints
/// `M = diag(s/(s+1), 1/(s+1))` with first-order rows: `|m₁|` rises as
/// `ω/√(1+ω²)`, `|m₂|` falls as `1/√(1+ω²)`, each residual blind to the
/// other fault. A mixed reference `[1, 1]` gives equal fault responses.
#[test]
fn ex5_13_diagonal_reference() {
    let rows = run("models/examples/ex5_13_emmp.ema", "", "Ex5_13Match");
    let mag = |z: C64| z.abs();
    let (o1, p1, r1) = &rows[0];
    let (o2, p2, r2) = &rows[1];
    assert_eq!((*o1, *o2), (1, 1));
    assert!((p1[0].re + 1.0).abs() < 1e-9 && (p2[0].re + 1.0).abs() < 1e-9);
    // Row 1 sees f1 only, with |m₁(jω)| ∝ ω/√(1+ω²).
    assert!(mag(r1[0][1]) < 1e-12 * mag(r1[2][0]));
    let ratio = mag(r1[1][0]) / mag(r1[2][0]);
    let want = (1.0 / 2f64.sqrt()) / (100.0 / 10001f64.sqrt());
    assert!((ratio - want).abs() < 1e-9, "{ratio} vs {want}");
    assert!(mag(r1[0][0]) < 1e-6 * mag(r1[2][0]), "m1 vanishes at DC");
    // Row 2 sees f2 only, with |m₂(jω)| ∝ 1/√(1+ω²).
    assert!(mag(r2[1][0]) < 1e-12 * mag(r2[0][1]));
    let ratio = mag(r2[1][1]) / mag(r2[0][1]);
    assert!((ratio - 1.0 / 2f64.sqrt()).abs() < 1e-9, "{ratio}");
    // A mixed reference: both faults through the same m(s).
    let extra = "\nfdi Mixed for Ex5_13 { match [1, 1]; stability_degree -1; }\n";
    let rows = run("models/examples/ex5_13_emmp.ema", extra, "Mixed");
    let peak = rows[0].2.iter().map(|rf| rf[0].abs()).fold(0.0, f64::max);
    for rf in &rows[0].2 {
        assert!((rf[0] - rf[1]).abs() <= 1e-10 * peak, "{rf:?}");
    }
}

/// `R_f(z)` and `R_u(z)` of every residual of `spec` at `z`, from the
/// emitted filter and the plant.
fn responses_at(out: &fdic_compiler::pipeline::Outcome, z: C64) -> Vec<(Vec<C64>, Vec<C64>)> {
    let sys = &out.system;
    let ext = fdic_compiler::fdi::extended(sys);
    let [u, _, f, _, _] = fdic_compiler::fdi::group_ranges(&sys.groups);
    let gv = ext.eval(z).unwrap();
    out.report
        .bank
        .iter()
        .map(|r| {
            let qv = r.q.as_ref().expect("verified").eval(z).unwrap();
            let at = |j: usize| (0..qv[0].len()).fold(C64::ZERO, |a, c| a + qv[0][c] * gv[c][j]);
            (f.clone().map(at).collect(), u.clone().map(at).collect())
        })
        .collect()
}

/// Exact matching of a dynamic reference (`match BLOCK;` without
/// `approximate`): on Ex. 5.13 with `M_r(s) = [1/(s+1), 2/(s+3); 0,
/// 1/(s+1)]`, every residual is verified, decouples the controls, and its
/// fault response is parallel to its row of `M_r(jω)` at every frequency
/// (`|R_f1 M_r2 − R_f2 M_r1| ≈ 0`, computed from the emitted filter and
/// the plant's transfer functions). The first row couples the faults with
/// different dynamics, so its residual has a higher order than the
/// constant row's (3 against 1). The metamorphic check: the row times a
/// stable scalar, `(s+2)/(s+5)`, is the same direction, and gives the same
/// orders and an exact match too.
#[test]
fn dynamic_reference_is_matched_exactly() {
    let path = "models/examples/ex5_13_emmp.ema";
    let scaled = r#"
transfer Ex5_13RefScaled (s) {
    input f1, f2 : fault;
    output r1, r2;
    G = [ (s+2)/((s+1)*(s+5)), 2*(s+2)/((s+3)*(s+5));
          0,                    1/(s+1) ];
}
fdi Scaled for Ex5_13 { match Ex5_13RefScaled; stability_degree -1; }
"#;
    let src = std::fs::read_to_string(path).unwrap() + scaled;
    let file = fdic_grammar::parse(&src).expect("parses");
    let mr = |s: C64| -> [[C64; 2]; 2] {
        let one = C64::ONE;
        [
            [one / (s + one), C64::real(2.0) / (s + C64::real(3.0))],
            [C64::ZERO, one / (s + one)],
        ]
    };
    let mut orders = Vec::new();
    for spec in ["Ex5_13Dynamic", "Scaled"] {
        let out =
            fdic_compiler::pipeline::run(&src, &file, spec, Default::default()).expect("runs");
        for r in &out.report.bank {
            assert_eq!(
                r.status.as_str(),
                "verified",
                "{spec} row {}: {:?}",
                r.row,
                r.error
            );
            let m = r.matching.as_ref().unwrap();
            assert!(
                m.error < 1e-10,
                "{spec} row {}: matching error {}",
                r.row,
                m.error
            );
        }
        orders.push(
            out.report
                .bank
                .iter()
                .map(|r| r.order.unwrap())
                .collect::<Vec<_>>(),
        );
        for w in [0.05, 0.7, 3.0, 40.0] {
            let z = C64::new(0.0, w);
            let m = mr(z);
            for (i, (rf, ru)) in responses_at(&out, z).into_iter().enumerate() {
                let size = rf.iter().map(|x| x.abs()).fold(0.0, f64::max);
                assert!(size > 1e-6, "{spec} row {} blind at {w}", i + 1);
                let cross = (rf[0] * m[i][1] - rf[1] * m[i][0]).abs();
                let scale = size * (m[i][0].abs() + m[i][1].abs());
                assert!(cross <= 1e-9 * scale, "{spec} row {} at {w}: {rf:?}", i + 1);
                assert!(
                    ru.iter().all(|x| x.abs() <= 1e-9 * size.max(1.0)),
                    "{spec}: {ru:?}"
                );
            }
        }
    }
    assert_eq!(orders[0], vec![3, 1]);
    assert_eq!(orders[0], orders[1]);
}

/// EMMP solved as posed (`M = 1`): Ex. 5.4 with the reference `M_r` the
/// book's own EFDP design, `R_f = [(s+2)/(s+3), (s−3)/(s+3)]`. An exact
/// stable proper solution with `M = 1` exists (`Q = [0, (s−3)/(s+3),
/// −(s+2)/(s+3)]`, pole −3), so `R_f = M_r` itself, not a multiple of it:
/// checked on the emitted filter times the plant's transfer functions
/// against the closed form at several frequencies, with and without a
/// stability degree (the filter's pole comes from the problem: −3).
#[test]
fn ex5_4_reference_is_matched_with_m_equal_to_one() {
    let src = std::fs::read_to_string("models/examples/ex5_4_unstable.ema").unwrap()
        + r#"
transfer Ex5_4Ref (s) {
    input f1, f2 : fault;
    output r;
    G = [ (s+2)/(s+3), (s-3)/(s+3) ];
}
fdi Unit for Ex5_4 { match Ex5_4Ref; }
fdi UnitSdeg for Ex5_4 { match Ex5_4Ref; stability_degree -3; }
"#;
    let file = fdic_grammar::parse(&src).expect("parses");
    for spec in ["Unit", "UnitSdeg"] {
        let out =
            fdic_compiler::pipeline::run(&src, &file, spec, Default::default()).expect("runs");
        let r = &out.report.bank[0];
        assert_eq!(r.status.as_str(), "verified", "{spec}: {:?}", r.error);
        assert_eq!(r.order, Some(1), "{spec}");
        assert!(
            (r.poles[0].re + 3.0).abs() < 1e-8 && r.poles[0].im == 0.0,
            "{spec}: {:?}",
            r.poles
        );
        let m = r.matching.as_ref().unwrap();
        assert_eq!(m.unit, Some(Ok(())), "{spec}");
        assert!(
            m.reference_error.unwrap() < 1e-10,
            "{spec}: {:?}",
            m.reference_error
        );
        for w in [0.0, 0.3, 1.0, 7.0, 100.0] {
            let s = C64::new(1e-3, w);
            let (rf, ru) = responses_at(&out, s).remove(0);
            let mr = [
                (s + C64::real(2.0)) / (s + C64::real(3.0)),
                (s - C64::real(3.0)) / (s + C64::real(3.0)),
            ];
            for j in 0..2 {
                assert!(
                    (rf[j] - mr[j]).abs() < 1e-9,
                    "{spec} ω = {w}: R_f = {rf:?}, M_r = {mr:?}"
                );
            }
            assert!(
                ru.iter().all(|x| x.abs() < 1e-9),
                "{spec}: decoupling {ru:?}"
            );
        }
    }
}
