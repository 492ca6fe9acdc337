//! Approximate synthesis (`approximate;`, Varga's AFDP/AFDIP): the
//! fault-to-noise gaps, poles and structures of Varga's cases with known
//! answers, and the co-inner noise response checked on the emitted filters.

use fdic_compiler::numerics::complex::C64;

const SRC: &str = include_str!("../models/examples/afdp_cases.ema");

struct Row {
    gap: f64,
    poles: Vec<C64>,
    /// max and min over a frequency grid of |R_w(jω)| of the emitted filter.
    noise_range: (f64, f64),
    /// The least over the faults of max |R_fj(jω)| on the grid (emitted filter).
    fault_peak: f64,
}

fn run(spec: &str) -> Vec<Row> {
    let file = fdic_grammar::parse(SRC).expect("parses");
    let out = fdic_compiler::pipeline::run(SRC, &file, spec, Default::default()).expect("runs");
    let sys = &out.system;
    let ext = fdic_compiler::fdi::extended(sys);
    let [_, _, fr, w, _] = fdic_compiler::fdi::group_ranges(&sys.groups);
    out.report
        .bank
        .iter()
        .map(|f| {
            assert_eq!(
                f.status.as_str(),
                "verified",
                "{spec} row {}: {:?}",
                f.row,
                f.error
            );
            let q = f.q.as_ref().expect("verified filter");
            // |R_w(jω)| from Q and the plant, independently of the synthesis.
            let mut range = (0.0f64, f64::INFINITY);
            let sig: Vec<bool> = f
                .signature
                .chars()
                .filter(|c| *c == '0' || *c == '1')
                .map(|c| c == '1')
                .collect();
            let faults: Vec<usize> = fr.clone().filter(|&j| sig[j - fr.start]).collect();
            let mut peaks = vec![0.0f64; faults.len()];
            for k in 0..2000 {
                let om = 1e-3 * 10f64.powf(k as f64 * 8.0 / 1999.0);
                let z = C64::new(0.0, om);
                let (qv, gv) = (q.eval(z).unwrap(), ext.eval(z).unwrap());
                let at = |j: usize| {
                    (0..qv[0].len())
                        .fold(C64::ZERO, |a, c| a + qv[0][c] * gv[c][j])
                        .abs()
                };
                let n2: f64 = w.clone().map(|j| at(j).powi(2)).sum();
                range = (range.0.max(n2.sqrt()), range.1.min(n2.sqrt()));
                for (p, &j) in peaks.iter_mut().zip(&faults) {
                    *p = p.max(at(j));
                }
            }
            Row {
                gap: f
                    .approximate
                    .as_ref()
                    .map_or(f.fault_to_noise_gap.unwrap(), |a| a.gap),
                poles: f.poles.clone(),
                noise_range: range,
                fault_peak: peaks.iter().copied().fold(f64::INFINITY, f64::min),
            }
        })
        .collect()
}

fn close(a: f64, b: f64, tol: f64) -> bool {
    (a - b).abs() <= tol * b.abs().max(1.0)
}

fn real_poles(r: &Row) -> Vec<f64> {
    let mut p: Vec<f64> = r.poles.iter().map(|z| z.re).collect();
    p.sort_by(f64::total_cmp);
    p
}

/// Varga's afdsyn tests, non-standard cases: low-pass noise (zero at
/// infinity) with sdeg = −3 gives the gap 3 and the pole −3, with
/// `‖R_w‖∞ = 1`; high-pass noise (zero at 0) with sdeg = −0.3 gives 1/0.3
/// and the pole −0.3; two faults, low-pass noise: 3.
#[test]
fn scalar_nonstandard_gaps() {
    let r = run("LowPassGap");
    assert!(close(r[0].gap, 3.0, 1e-6), "{}", r[0].gap);
    assert!(close(real_poles(&r[0])[0], -3.0, 1e-9));
    assert!(
        close(r[0].noise_range.0, 1.0, 1e-3),
        "{:?}",
        r[0].noise_range
    );
    let r = run("HighPassGap");
    assert!(close(r[0].gap, 1.0 / 0.3, 1e-6), "{}", r[0].gap);
    assert!(close(real_poles(&r[0])[0], -0.3, 1e-9));
    assert!(r[0].noise_range.0 <= 1.0 + 1e-9);
    let r = run("TwoFaultsGap");
    assert!(close(r[0].gap, 3.0, 1e-6), "{}", r[0].gap);
}

/// Book Ex. 5.11c (AFDIP, SFDI = I2, smarg = sdeg = −3): gaps [3, ∞].
#[test]
fn ex5_11c_bank_gaps() {
    let r = run("Ex5_11c");
    assert!(close(r[0].gap, 3.0, 1e-6), "{}", r[0].gap);
    assert!(r[1].gap.is_infinite(), "{}", r[1].gap);
    assert!(real_poles(&r[0]).iter().all(|&p| p <= -3.0 + 1e-9));
}

/// The FDI Tools guide's Example 11 (modified Ex. 5.3, non-minimum-phase
/// noise): gaps 1.5, ∞, 1; filter 1 has poles −1, −2 and filter 3 the
/// pole −1, as printed. The noise is standard (feedthrough), so the noise
/// response of the emitted filters is all-pass: |R_w(jω)| = 1 at every
/// frequency (co-inner), checked from Q and the plant.
#[test]
fn ex5_3_afdip_gaps_and_coinner_noise() {
    let r = run("Ex5_3Afdip");
    assert!(close(r[0].gap, 1.5, 1e-6), "{}", r[0].gap);
    assert!(r[1].gap.is_infinite(), "{}", r[1].gap);
    assert!(close(r[2].gap, 1.0, 1e-6), "{}", r[2].gap);
    let p0 = real_poles(&r[0]);
    assert!(
        close(p0[0], -2.0, 1e-6) && close(p0[1], -1.0, 1e-6),
        "{p0:?}"
    );
    assert!(close(real_poles(&r[2])[0], -1.0, 1e-6));
    for k in [0, 2] {
        let (hi, lo) = r[k].noise_range;
        assert!(
            close(hi, 1.0, 1e-9) && close(lo, 1.0, 1e-9),
            "row {k}: {hi} {lo}"
        );
    }
}

/// The guide's Example 8 (AFDP on the same plant): the printed filter has
/// the pole −1, `R_w = (s−1)/(s+1)` and column norms [3, 2, 3], so the gap
/// is 2.
#[test]
fn ex5_3_afdp_gap() {
    let r = run("Ex5_3Afdp");
    assert!(close(r[0].gap, 2.0, 1e-6), "{}", r[0].gap);
    assert!(close(real_poles(&r[0])[0], -1.0, 1e-6));
    let (hi, lo) = r[0].noise_range;
    assert!(close(hi, 1.0, 1e-9) && close(lo, 1.0, 1e-9));
}

/// The User's Guide Example 14 (AMMP, `M_r = I2`, noise): the optimum is
/// `γ = √2/2`, which no stable filter beats: at DC the first residual's
/// error is `(g₀ − 1, 0, g₀)` for some `g₀`, of norm at least `1/√2`. The
/// reported H∞ norm of the realized error system agrees with the grid
/// program's optimum, and the second residual matches its fault (the
/// finite basis leaves a small error).
#[test]
fn ex5_5_approximate_matching_reaches_the_printed_optimum() {
    let file = fdic_grammar::parse(SRC).expect("parses");
    let out =
        fdic_compiler::pipeline::run(SRC, &file, "Ex5_5Ammp", Default::default()).expect("runs");
    let opt = 0.5f64.sqrt();
    let m1 = out.report.bank[0].matching.as_ref().unwrap();
    assert_eq!(out.report.bank[0].status.as_str(), "verified");
    assert!(
        m1.error >= opt * (1.0 - 1e-6),
        "{} below the optimum",
        m1.error
    );
    assert!(m1.error <= opt * (1.0 + 1e-3), "{}", m1.error);
    let grid = m1.grid_gamma.unwrap();
    assert!(
        (grid - m1.error).abs() <= 1e-3 * m1.error,
        "{grid} vs {}",
        m1.error
    );
    let m2 = out.report.bank[1].matching.as_ref().unwrap();
    assert!(m2.error < 1e-2, "{}", m2.error);
    // The first residual is blind to f2: the optimum does not use it.
    let dc = out.report.bank[0].dc_gains.as_ref().unwrap();
    assert!(dc[1].abs() < 1e-6 * dc[0].abs(), "{dc:?}");
}

/// Book Ex. 5.14 (scalar H∞ AMMP, `M_r = 1/(s+3)`, a dynamic reference):
/// every filter is a scalar `h(s)` on `y`, and at each frequency the least
/// error of `[h G_f − M_r, h G_w]` over all complex `h` is
/// `|M_r||G_w| / √(|G_f|² + |G_w|²)` — a lower bound of the H∞ optimum,
/// computed here from the transfer functions. The tuned filter's
/// realized error is at the bound (within 1 %) and never below it, and
/// agrees with the grid program's optimum.
#[test]
fn ex5_14_dynamic_reference_meets_the_pointwise_bound() {
    let file = fdic_grammar::parse(SRC).expect("parses");
    let out =
        fdic_compiler::pipeline::run(SRC, &file, "Ex5_14Ammp", Default::default()).expect("runs");
    let f = &out.report.bank[0];
    assert_eq!(f.status.as_str(), "verified", "{:?}", f.error);
    let m = f.matching.as_ref().unwrap();
    let bound = (0..200_001)
        .map(|k| {
            let w = 1e-4 * 10f64.powf(k as f64 * 9.0 / 200_000.0);
            let s = C64::new(0.0, w);
            let inv = |z: C64| (C64::ONE / z).abs();
            let (a, b, r) = (
                inv(s + C64::real(1.0)),
                inv(s + C64::real(2.0)),
                inv(s + C64::real(3.0)),
            );
            r * b / (a * a + b * b).sqrt()
        })
        .fold(0.0, f64::max);
    assert!(m.error >= bound * (1.0 - 1e-6), "{} below {bound}", m.error);
    assert!(m.error <= bound * 1.01, "{} against {bound}", m.error);
    let grid = m.grid_gamma.unwrap();
    assert!((grid - m.error).abs() <= 1e-3 * m.error);
}

/// Book Ex. 5.6c (second call): one least-order residual for both faults,
/// smarg = sdeg = −3. Varga asserts the filter's pole −3; with the
/// combination chosen for the gap the gap is 3 (the source: "the choice of
/// HDesign preserves the achieved gap of 3"), which is the most any
/// combination gets: f1 is seen only with the noise, through
/// `(s+1)/(s+2)` against `1/(s+2)`, a ratio of 3 at the placed pole. The
/// canonical combination of the least-order search gets less.
#[test]
fn ex5_6c_combination_chosen_for_the_gap() {
    let r = run("Ex5_6c");
    assert!(close(r[0].gap, 3.0, 1e-6), "{}", r[0].gap);
    assert_eq!(r[0].poles.len(), 1);
    assert!(close(real_poles(&r[0])[0], -3.0, 1e-9));
    let c = run("Ex5_6cCanonical");
    assert!(c[0].gap < r[0].gap, "{} vs {}", c[0].gap, r[0].gap);
}

/// The other remedies of non-standard problems (Varga's `nonstd` 2–5,
/// afdsyn tests "10a"/"10b"): the regularized designs have the pole −gap
/// with the gap `√(1 + 4ε²)/ε`; Wiener–Hopf leaves a static filter; the
/// zero shift δ = −0.1 sends the zero at infinity to the pole 1/δ = −10 and
/// the zero at 0 to −0.1. Every gap is also measured on the emitted filter
/// (its fault peak over its noise peak on a grid, Varga's `fdif2ngap`).
#[test]
fn nonstandard_remedies() {
    let consistent = |r: &Row| {
        let measured = r.fault_peak / r.noise_range.0;
        assert!(close(measured, r.gap, 1e-3), "{measured} vs {}", r.gap);
        assert!(close(r.noise_range.0, 1.0, 1e-3), "{:?}", r.noise_range);
    };
    let a = 1.36f64.sqrt() / 0.3;
    for spec in ["LowPassRegularized", "LowPassWienerHopfRegularized"] {
        let r = run(spec);
        assert!(close(r[0].gap, a, 1e-6), "{spec}: {}", r[0].gap);
        assert_eq!(real_poles(&r[0]).len(), 1);
        assert!(
            close(real_poles(&r[0])[0], -a, 1e-6),
            "{spec}: {:?}",
            r[0].poles
        );
        consistent(&r[0]);
    }
    let r = run("LowPassWienerHopf");
    assert!(r[0].poles.is_empty(), "{:?}", r[0].poles);
    assert!(close(r[0].gap, 2.0, 1e-6), "{}", r[0].gap);
    consistent(&r[0]);
    let r = run("LowPassShifted");
    assert_eq!(real_poles(&r[0]).len(), 1);
    assert!(close(real_poles(&r[0])[0], -10.0, 1e-9), "{:?}", r[0].poles);
    consistent(&r[0]);
    let r = run("HighPassShifted");
    assert_eq!(real_poles(&r[0]).len(), 1);
    assert!(close(real_poles(&r[0])[0], -0.1, 1e-9), "{:?}", r[0].poles);
    assert!(r[0].noise_range.0 <= 1.0 + 1e-9);
}

/// Book Ex. 5.7 (case "4d"): the Ex. 5.6c problem regularized with
/// ε = 0.2: the filter's fastest pole is at minus the gap.
#[test]
fn ex5_7_regularized_pole_is_the_gap() {
    let r = run("Ex5_7");
    let fastest = -real_poles(&r[0])[0];
    assert!(close(fastest, r[0].gap, 1e-6), "{fastest} vs {}", r[0].gap);
    consistent_gap(&r[0]);
}

fn consistent_gap(r: &Row) {
    let measured = r.fault_peak / r.noise_range.0;
    assert!(close(measured, r.gap, 1e-3), "{measured} vs {}", r.gap);
}

/// The options of `approximate` are checked: an unknown method (with the
/// closest one), an option of another method, values out of range.
#[test]
fn approximate_options_are_checked() {
    let cases = [
        (
            "nonstandard = regularise",
            "unknown non-standard method",
            "regularize",
        ),
        (
            "epsilon = 0.1",
            "`epsilon` is the regularization",
            "nonstandard = regularize",
        ),
        (
            "nonstandard = regularize, epsilon = -1",
            "is positive",
            "noise floor",
        ),
        (
            "nonstandard = wiener_hopf_shift, zero_shift = 0.1",
            "negative",
            "zero_shift = -0.1",
        ),
        (
            "zero_shift = -0.1",
            "`zero_shift` is the shift",
            "wiener_hopf_shift",
        ),
        (
            "epsilom = 0.1",
            "unknown option of `approximate`",
            "epsilon",
        ),
    ];
    for (opts, msg, hint) in cases {
        let src = format!("{SRC}\nfdi Bad for LowPass {{ signature [1]; approximate, {opts}; }}\n");
        let file = fdic_grammar::parse(&src).expect("parses");
        match fdic_compiler::pipeline::run(&src, &file, "Bad", Default::default()) {
            Err(fdic_compiler::pipeline::PipelineError::Diagnostics(d)) => {
                let text = format!("{} {:?}", d[0].message, d[0].hint);
                assert!(text.contains(msg), "{opts}: {text}");
                assert!(text.contains(hint), "{opts}: {text}");
            }
            Err(_) => panic!("{opts}: not a diagnostic"),
            Ok(_) => panic!("{opts}: accepted"),
        }
    }
}
