//! A fixed combination of the output estimation errors (`combine H;`,
//! Varga's design matrix on the basis `[I, −G_u]`): Varga's cases "4a"
//! (Ex. 5.6c, first call: AFDP with `HDesign = [1 1]`) and "4f" (ammsyn
//! with `M_r = [1 1]`, `HDesign = [1 1]`), checked on the emitted filters
//! against the transfer functions of the plant, on another realization,
//! on an integrating plant, and the diagnostics of a misused combination.

use fdic_compiler::numerics::complex::C64;
use fdic_compiler::pipeline::FilterReport;

const SRC: &str = include_str!("../models/examples/afdp_cases.ema");

fn outcome(src: &str, spec: &str) -> fdic_compiler::pipeline::Outcome {
    let file = fdic_grammar::parse(src).expect("parses");
    fdic_compiler::pipeline::run(src, &file, spec, Default::default()).expect("runs")
}

fn verified(out: &fdic_compiler::pipeline::Outcome) -> &FilterReport {
    let f = &out.report.bank[0];
    assert_eq!(f.status.as_str(), "verified", "{:?}", f.error);
    f
}

/// `Q(z)` of the emitted filter (inputs `y1, y2, u`) and `R(z) = Q [G_f G_w; 0]`
/// (faults then noise) from the plant's own realization.
fn q_and_r(
    out: &fdic_compiler::pipeline::Outcome,
    f: &FilterReport,
    z: C64,
) -> (Vec<C64>, Vec<C64>) {
    let q = f.q.as_ref().expect("verified filter");
    let ext = fdic_compiler::fdi::extended(&out.system);
    let (qv, gv) = (q.eval(z).unwrap(), ext.eval(z).unwrap());
    let m = gv[0].len();
    let r = (0..m)
        .map(|j| (0..qv[0].len()).fold(C64::ZERO, |a, c| a + qv[0][c] * gv[c][j]))
        .collect::<Vec<_>>();
    // The extended plant's inputs: u, f1, f2, w; R drops u (decoupled).
    (qv[0].clone(), r[1..].to_vec())
}

fn gu(s: C64) -> (C64, C64) {
    let one = C64::ONE;
    (
        (s + one) / (s + C64::real(2.0)),
        (s + C64::real(2.0)) / (s + C64::real(3.0)),
    )
}

fn points() -> Vec<C64> {
    vec![
        C64::new(0.0, 0.0),
        C64::new(0.3, 0.7),
        C64::new(0.0, 2.0),
        C64::new(-0.5, 10.0),
        C64::new(4.0, 0.0),
    ]
}

/// The emitted filter is a scalar times the combination `[1, 1, −(G_u1 + G_u2)]`:
/// equal weights on `y1` and `y2`, and the `u` weight `−(G_u1 + G_u2)` times them.
fn assert_is_combination(out: &fdic_compiler::pipeline::Outcome, f: &FilterReport) {
    for z in points() {
        let (q, _) = q_and_r(out, f, z);
        let (g1, g2) = gu(z);
        let scale = q[0].abs().max(1e-300);
        assert!((q[0] - q[1]).abs() <= 1e-8 * scale, "at {z:?}: {q:?}");
        let want = C64::ZERO - q[0] * (g1 + g2);
        assert!((q[2] - want).abs() <= 1e-8 * scale, "at {z:?}: {q:?}");
    }
}

/// Case "4a" (Ex. 5.6c, `nullspace = false`, `minimal = false`,
/// `HDesign = [1 1]`, smarg −2, sdeg −3): the residual sees both faults
/// (Varga asserts the block structure `[1 1]`), it is the combination
/// `y1 + y2 − (G_u1 + G_u2) u` filtered (whatever the approximate step did,
/// `R_f1 / R_w = s + 1` and `R_f2 / R_w = s + 2`, the ratios of
/// `[(s+1)/(s+2), 1]` to `1/(s+2)`), its noise response peaks at 1
/// (`‖R_w‖∞ = 1`; the zero at infinity of `1/(s+2)` is stabilized), and the reported gap is the measured one
/// (`fdif2ngap(R) ≈ info.gap`), with the order the combination's (2) plus
/// the approximate step's factor, and every pole within the stability degree.
#[test]
fn case_4a_combination_afdp() {
    let out = outcome(SRC, "Ex5_6cCombined");
    let f = verified(&out);
    let c = f.combination.as_ref().expect("combination reported");
    assert_eq!(c.row, vec![1.0, 1.0]);
    assert_eq!(c.order, 2);
    assert_is_combination(&out, f);
    for z in points() {
        let (_, r) = q_and_r(&out, f, z);
        let one = C64::ONE;
        let e1 = (r[0] - r[2] * (z + one)).abs();
        let e2 = (r[1] - r[2] * (z + C64::real(2.0))).abs();
        assert!(
            e1 <= 1e-8 * r[0].abs() && e2 <= 1e-8 * r[1].abs(),
            "at {z:?}: {r:?}"
        );
    }
    let (mut noise, mut peaks) = ((f64::INFINITY, 0.0f64), [0.0f64; 2]);
    for k in 0..4000 {
        let om = 1e-3 * 10f64.powf(k as f64 * 8.0 / 3999.0);
        let (_, r) = q_and_r(&out, f, C64::new(0.0, om));
        noise = (noise.0.min(r[2].abs()), noise.1.max(r[2].abs()));
        for j in 0..2 {
            peaks[j] = peaks[j].max(r[j].abs());
        }
    }
    // (Non-standard: the zero at infinity is stabilized, so R_w rolls off
    // above the stability degree; its peak is 1.)
    assert!((noise.1 - 1.0).abs() < 1e-6, "{noise:?}");
    assert!(peaks.iter().all(|&p| p > 0.1), "{peaks:?}");
    let gap = f.approximate.as_ref().expect("approximate step").gap;
    let measured = peaks[0].min(peaks[1]) / noise.1;
    assert!((gap - measured).abs() <= 1e-3 * gap, "{gap} vs {measured}");
    assert!(f.order.unwrap() <= 3);
    assert!(f.poles.iter().all(|p| p.re <= -3.0 + 1e-9), "{:?}", f.poles);
}

/// The least error over the filters `q (s) [1, 1, −(G_u1 + G_u2)]` is at
/// least, at each frequency, the distance of `M_r = [1, 1, 0]` from the line
/// through `g = [(s+1)/(s+2), 1, 1/(s+2)]`: `√(‖m‖² − |⟨g, m⟩|² / ‖g‖²)`.
fn pointwise_bound() -> f64 {
    (0..100_001)
        .map(|k| {
            let om = if k == 0 {
                0.0
            } else {
                1e-4 * 10f64.powf(k as f64 * 8.0 / 100_000.0)
            };
            let s = C64::new(0.0, om);
            let g = [
                (s + C64::ONE) / (s + C64::real(2.0)),
                C64::ONE,
                C64::ONE / (s + C64::real(2.0)),
            ];
            let gn: f64 = g.iter().map(|x| x.abs().powi(2)).sum();
            let ip = g[0] + g[1];
            (2.0 - ip.abs().powi(2) / gn).max(0.0).sqrt()
        })
        .fold(0.0, f64::max)
}

/// Case "4f" (ammsyn, `M_r = [1 1]`, `HDesign = [1 1]`, smarg = sdeg = −3):
/// the filter is the combination times a scalar; its matching error,
/// swept here from the emitted filter and the plant, is the reported one,
/// at least the pointwise bound (√2/2) — and at it, to 1e-6 — and at most Varga's asserted
/// `fdimmperf(R, M_r) = 0.7385533646476293`. (Varga's number is not the
/// optimum: the filter `1.5 (s+2)/(s+3) [1, 1, −(G_u1 + G_u2)]`, with its
/// poles at −3, has error √2/2 — at DC and at infinity both.)
#[test]
fn case_4f_combination_ammp() {
    let out = outcome(SRC, "Ex5_6cAmmpCombined");
    let f = verified(&out);
    assert_is_combination(&out, f);
    let m = f.matching.as_ref().expect("matching");
    let mut swept = 0.0f64;
    for k in 0..20_001 {
        let om = if k == 0 {
            0.0
        } else {
            1e-3 * 10f64.powf(k as f64 * 8.0 / 20_000.0)
        };
        let (_, r) = q_and_r(&out, f, C64::new(0.0, om));
        let e = ((r[0] - C64::ONE).abs().powi(2)
            + (r[1] - C64::ONE).abs().powi(2)
            + r[2].abs().powi(2))
        .sqrt();
        swept = swept.max(e);
    }
    assert!(
        (swept - m.error).abs() <= 1e-4 * m.error,
        "{swept} vs {}",
        m.error
    );
    let bound = pointwise_bound();
    assert!((bound - 0.5f64.sqrt()).abs() < 1e-9, "{bound}");
    assert!(m.error >= bound * (1.0 - 1e-6), "{} below {bound}", m.error);
    assert!(m.error <= 0.7385533646476293, "{}", m.error);
    // (Measured: 1.9e-9 above the bound, which is then the optimum.)
    assert!(m.error <= bound * (1.0 + 1e-6), "{} above {bound}", m.error);
    assert!(f.poles.iter().all(|p| p.re <= -3.0 + 1e-9), "{:?}", f.poles);
}

/// The same combination on another realization of the plant (the minimal
/// realization in the coordinates `T x`, `T = [1 1; 0 1]`, as a `linear`
/// block): the same transfer functions, so the same ratios, gap and
/// matching error.
#[test]
fn combination_is_realization_independent() {
    let other = r#"
linear Ex5_5T "Ex. 5.5 in the coordinates T x" {
    input u : control;
    input f1 : fault;
    input f2 : fault;
    input w : noise;
    output y1, y2;
    A = [ -2, -1; 0, -3 ];
    B = [ -2, -1, 0, 1; -1, 0, 0, 0 ];
    C = [ 1, -1; 0, 1 ];
    D = [ 1, 1, 0, 0; 1, 0, 1, 0 ];
}
fdi CombinedT for Ex5_5T {
    signature [1, 1]; combine [1, 1]; approximate; stability_margin -2; stability_degree -3;
}
fdi AmmpT for Ex5_5T {
    match [1, 1]; approximate; combine [1, 1]; stability_margin -3; stability_degree -3;
}
"#;
    let src = format!("{SRC}\n{other}");
    let (a, b) = (outcome(&src, "Ex5_6cCombined"), outcome(&src, "CombinedT"));
    let (fa, fb) = (verified(&a), verified(&b));
    let (ga, gb) = (
        fa.approximate.as_ref().unwrap().gap,
        fb.approximate.as_ref().unwrap().gap,
    );
    assert!((ga - gb).abs() <= 1e-8 * ga, "{ga} vs {gb}");
    assert_is_combination(&b, fb);
    for z in points() {
        let (ra, rb) = (q_and_r(&a, fa, z).1, q_and_r(&b, fb, z).1);
        for j in 0..3 {
            assert!(
                (ra[j] - rb[j]).abs() <= 1e-8 * ra[j].abs().max(1e-3),
                "at {z:?}"
            );
        }
    }
    let (a, b) = (outcome(&src, "Ex5_6cAmmpCombined"), outcome(&src, "AmmpT"));
    let (ea, eb) = (
        verified(&a).matching.as_ref().unwrap().error,
        verified(&b).matching.as_ref().unwrap().error,
    );
    assert!((ea - eb).abs() <= 1e-4 * ea, "{ea} vs {eb}");
}

/// An integrating plant: the combination's own pole at 0 is outside the
/// stability region and is moved to the stability degree (Varga's coprime
/// stabilization), the others stay; the filter is still the combination
/// (`Q_u = −(G_u1 + G_u2) Q_y`) and detects both faults.
#[test]
fn combination_on_an_integrator() {
    let src = r#"
transfer Integrating (s) {
    input u : control;
    input f1 : fault;
    input f2 : fault;
    output y1, y2;
    G = [ 1/s, 1, 0; 1/(s+2), 0, 1 ];
}
fdi Detect for Integrating { signature [1, 1]; combine [1, -1]; stability_degree -0.5; }
"#;
    let out = outcome(src, "Detect");
    let f = verified(&out);
    let mut poles: Vec<f64> = f.poles.iter().map(|p| p.re).collect();
    poles.sort_by(f64::total_cmp);
    assert_eq!(poles.len(), 2);
    assert!(
        (poles[0] + 2.0).abs() < 1e-9 && (poles[1] + 0.5).abs() < 1e-9,
        "{poles:?}"
    );
    for z in points().into_iter().skip(1) {
        let (q, r) = q_and_r(&out, f, z);
        assert!((q[0] + q[1]).abs() <= 1e-8 * q[0].abs(), "{q:?}");
        let want = C64::ZERO - q[0] * (C64::ONE / z - C64::ONE / (z + C64::real(2.0)));
        assert!((q[2] - want).abs() <= 1e-8 * q[0].abs(), "{q:?}");
        assert!(r[0].abs() > 0.0 && r[1].abs() > 0.0);
    }
}

/// A misused combination is an error with a hint: the wrong number of
/// columns or rows, disturbances to decouple, achievable signatures, a
/// zero row, a conflict with `approximate optimal`, `tune` or exact matching,
/// and a combination blind to a fault of its residual.
#[test]
fn combination_misuse_is_diagnosed() {
    let cases = [
        (
            "signature [1, 1]; combine [1, 1, 1];",
            "3 columns for 2 measured outputs",
        ),
        (
            "signature [1, 1]; combine [1, 1; 1, 0];",
            "2 rows for 1 residuals",
        ),
        (
            "signature achievable; combine [1, 0];",
            "not known before the analysis",
        ),
        (
            "signature [1, 1]; combine [0, 0];",
            "a row of the combination is zero",
        ),
        (
            "signature [1, 1]; combine [1, 1]; approximate optimal;",
            "`combine` fixes it",
        ),
        (
            "match [1, 1]; combine [1, 1];",
            "exact model matching chooses",
        ),
        (
            "signature [1, 1]; disturbances w; combine [1, 1];",
            "does not decouple the disturbances",
        ),
    ];
    for (body, want) in cases {
        let src = format!("{SRC}\nfdi Bad for Ex5_5 {{ {body} }}\n");
        let file = fdic_grammar::parse(&src).expect("parses");
        let err = match fdic_compiler::pipeline::run(&src, &file, "Bad", Default::default()) {
            Err(e) => format!("{e:?}"),
            Ok(_) => panic!("`{body}` was accepted"),
        };
        assert!(err.contains(want), "`{body}`: {err}");
    }
    // A combination blind to f2: the row is rejected, naming the fault.
    let src = format!("{SRC}\nfdi Blind for Ex5_5 {{ signature [1, 1]; combine [1, 0]; }}\n");
    let out = outcome(&src, "Blind");
    let f = &out.report.bank[0];
    assert_ne!(f.status.as_str(), "verified");
    let e = f.error.as_deref().unwrap_or("");
    assert!(e.contains("does not see f2"), "{e}");
}

const OSC: &str = r#"
transfer Osc (s) {
    input u : control;
    input f1 : fault;
    input f2 : fault;
    input w : noise;
    output y1, y2;
    G = [ 1/(s^2+0.4*s+4), 1, 0, 1/(s+1); (s+1)/(s^2+2*s+5), 0, 1, 0 ];
}
fdi Own for Osc { signature [1, 1]; combine [1, 2]; }
fdi Placed for Osc { signature [1, 1]; combine [1, 2]; stability_degree -3; poles -5; }
fdi Matched for Osc { match [1, 0; 0, 1]; approximate; combine [1, 0; 0, 1]; }
"#;

/// A combination whose filter has complex poles (two lightly damped
/// modes): with no request it keeps them (order 4, the McMillan degree of
/// `[1, 2] G_u`); a requested pole replaces one of them and the stability
/// degree moves the rest (a pair stays a pair, or becomes its real part
/// where one place is left), and the filter is still the combination.
#[test]
fn complex_poles_of_a_combination() {
    let out = outcome(OSC, "Own");
    let f = verified(&out);
    assert_eq!(f.order, Some(4));
    let want = [C64::new(-1.0, 2.0), C64::new(-0.2, 3.96f64.sqrt())];
    for z in &want {
        assert!(
            f.poles.iter().any(|p| (*p - *z).abs() < 1e-8),
            "{z:?} not among {:?}",
            f.poles
        );
    }
    let out = outcome(OSC, "Placed");
    let f = verified(&out);
    assert_eq!(f.order, Some(4));
    assert!(
        f.poles
            .iter()
            .any(|p| (p.re + 5.0).abs() < 1e-9 && p.im == 0.0),
        "{:?}",
        f.poles
    );
    assert!(f.poles.iter().all(|p| p.re <= -3.0 + 1e-9), "{:?}", f.poles);
    for z in points().into_iter().skip(1) {
        let (q, _) = q_and_r(&out, f, z);
        let g1 = C64::ONE / (z * z + C64::real(0.4) * z + C64::real(4.0));
        let g2 = (z + C64::ONE) / (z * z + C64::real(2.0) * z + C64::real(5.0));
        assert!(
            (q[1] - q[0] * C64::real(2.0)).abs() <= 1e-8 * q[0].abs(),
            "{q:?}"
        );
        let want = C64::ZERO - q[0] * (g1 + g2 * C64::real(2.0));
        assert!((q[2] - want).abs() <= 1e-8 * q[0].abs(), "{q:?}");
    }
}

/// Approximate matching whose cone program ends at reduced accuracy
/// (`AlmostSolved` on this plant's first row): the filter is kept, the
/// report warns, and the error of the realized filter (swept here) is the
/// reported one, within 1e-3 of the program's optimum and above the
/// pointwise bound `|g| / √(1 + |g|²)` at DC, `g = 1/(s+1)` (f1 and the
/// noise enter `y1` together): 1/√2.
#[test]
fn matching_at_reduced_accuracy_is_kept_and_said() {
    let out = outcome(OSC, "Matched");
    let f = verified(&out);
    let m = f.matching.as_ref().unwrap();
    if m.solver.is_some() {
        assert!(
            f.warnings.iter().any(|w| w.contains("reduced accuracy")),
            "{:?}",
            f.warnings
        );
    }
    let mut swept = 0.0f64;
    for k in 0..20_001 {
        let om = if k == 0 {
            0.0
        } else {
            1e-3 * 10f64.powf(k as f64 * 8.0 / 20_000.0)
        };
        let (_, r) = q_and_r(&out, f, C64::new(0.0, om));
        let e = ((r[0] - C64::ONE).abs().powi(2) + r[1].abs().powi(2) + r[2].abs().powi(2)).sqrt();
        swept = swept.max(e);
    }
    assert!(
        (swept - m.error).abs() <= 1e-4 * m.error,
        "{swept} vs {}",
        m.error
    );
    let grid = m.grid_gamma.unwrap();
    assert!(
        (grid - m.error).abs() <= 1e-3 * m.error,
        "{grid} vs {}",
        m.error
    );
    assert!(m.error >= 0.5f64.sqrt() * (1.0 - 1e-6), "{}", m.error);
}

/// Case "4c" (Ex. 5.9, `nullspace = false`, `rdim = 2`, `HDesign = [1 0]`,
/// poles −2, −3, smarg = sdeg = −2) as two residuals, the components of
/// Varga's residual vector: Varga asserts the structure `[S; S2] =
/// [1 0; 0 1]` and the gap as measured. The first component is
/// `y1 − G_u1 u` (it reads neither `y2` nor, through it, f2), made co-inner
/// against the noise: its gap is the stability degree's 2 (the scalar
/// problem of case 10a); the second is `y2 − G_u2 u`, which the noise does
/// not reach (gap ∞). A combination that sees a fault its row excludes is
/// an error naming it.
#[test]
fn case_4c_residual_components() {
    let out = outcome(SRC, "Ex5_9");
    assert_eq!(out.report.bank.len(), 2);
    for (i, f) in out.report.bank.iter().enumerate() {
        assert_eq!(f.status.as_str(), "verified", "{:?}", f.error);
        let gains = f.fault_gains.as_ref().unwrap();
        assert!(
            gains[i] > 0.1 && gains[1 - i] < 1e-9,
            "row {}: {gains:?}",
            i + 1
        );
        for z in points().into_iter().skip(1) {
            let (q, r) = q_and_r(&out, f, z);
            let (g1, g2) = gu(z);
            let g = if i == 0 { g1 } else { g2 };
            assert!(q[1 - i].abs() <= 1e-12 * q[i].abs(), "row {}: {q:?}", i + 1);
            assert!(
                (q[2] + q[i] * g).abs() <= 1e-8 * q[i].abs(),
                "row {}: {q:?}",
                i + 1
            );
            if i == 1 {
                assert!(
                    r[2].abs() <= 1e-12 * r[1].abs(),
                    "noise reaches row 2: {r:?}"
                );
            }
        }
    }
    let gap = out.report.bank[0].approximate.as_ref().unwrap().gap;
    assert!((gap - 2.0).abs() < 1e-6, "{gap}");
    assert!(out.report.bank[1]
        .fault_to_noise_gap
        .is_none_or(|g| g.is_infinite()));
    let src = format!("{SRC}\nfdi Sees for Ex5_5 {{ signature [1, 0]; combine [1, 1]; }}\n");
    let out = outcome(&src, "Sees");
    let e = out.report.bank[0].error.as_deref().unwrap_or("");
    assert!(e.contains("sees f2, which the row excludes"), "{e}");
}
