//! Approximate synthesis (`approximate;`, Varga's AFDP/AFDIP): the
//! fault-to-noise gaps, poles and structures of Varga's cases with known
//! answers, and the co-inner noise response checked on the emitted filters.

use fdic_compiler::numerics::complex::C64;

const SRC: &str = include_str!("../models/examples/afdp_cases.ema");

/// The pipeline's outcome for the specification `spec` of `src`.
fn outcome(src: &str, spec: &str) -> fdic_compiler::pipeline::Outcome {
    let file = fdic_grammar::parse(src).expect("parses");
    fdic_compiler::pipeline::run(src, &file, spec, Default::default()).expect("runs")
}

/// `|Q(z) G_e,j(z)|` from the values of `Q` and of `[G; I 0]` at one point.
fn response(qv: &[Vec<C64>], gv: &[Vec<C64>], j: usize) -> f64 {
    (0..qv[0].len())
        .fold(C64::ZERO, |a, c| a + qv[0][c] * gv[c][j])
        .abs()
}

struct Row {
    gap: f64,
    poles: Vec<C64>,
    /// max and min over a frequency grid of |R_w(jω)| of the emitted filter.
    noise_range: (f64, f64),
    /// The least over the faults of max |R_fj(jω)| on the grid (emitted filter).
    fault_peak: f64,
}

fn run(spec: &str) -> Vec<Row> {
    let out = outcome(SRC, spec);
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
                let at = |j: usize| response(&qv, &gv, j);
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
/// program's optimum, and the second residual matches its fault.
#[test]
fn ex5_5_approximate_matching_reaches_the_printed_optimum() {
    let out = outcome(SRC, "Ex5_5Ammp");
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
    // (Measured 1.0e-6: the product space matches it; the design points'
    // space alone left about 1e-3.)
    let m2 = out.report.bank[1].matching.as_ref().unwrap();
    assert!(m2.error < 1e-5, "{}", m2.error);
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
    let out = outcome(SRC, "Ex5_14Ammp");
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
/// canonical combination of the least-order search gets no more (since its
/// design point lies in the stability region it reaches the same 3; it got
/// 2.04 when the point was moved there after the search).
#[test]
fn ex5_6c_combination_chosen_for_the_gap() {
    let r = run("Ex5_6c");
    assert!(close(r[0].gap, 3.0, 1e-6), "{}", r[0].gap);
    assert_eq!(r[0].poles.len(), 1);
    assert!(close(real_poles(&r[0])[0], -3.0, 1e-9));
    let c = run("Ex5_6cCanonical");
    assert!(
        c[0].gap <= r[0].gap * (1.0 + 1e-9),
        "{} vs {}",
        c[0].gap,
        r[0].gap
    );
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

/// Book Ex. 5.15 (H2 matching of `M_r = 1/(s+3)`, `G_f = 1/(s+1)`,
/// `G_w = 1/(s+2)`): the optimum over every stable filter, by Wiener–Hopf
/// in closed form (independent of the synthesis): with `G = [G_f G_w] = φ
/// G_i` (`φ = √2 (s + √2.5)/((s+1)(s+2))`, `G_i` co-inner) the error is
/// `‖T‖₂² − ‖[T G_i~]₊‖₂²`, and the stable part of `T G_i~` is `A/(s+3)`,
/// `A = 5/(√2 (3 + √2.5))`: `γ* = √((1 − A²)/6) = 0.2596114`. The space of
/// the synthesis reaches it to 1e-3; the realized error's H2 norm,
/// integrated here from the emitted filter, is the program's optimum.
#[test]
fn ex5_15_h2_matching_meets_the_wiener_hopf_optimum() {
    let out = outcome(SRC, "Ex5_15Ammp");
    let f = &out.report.bank[0];
    assert_eq!(f.status.as_str(), "verified", "{:?}", f.error);
    let m = f.matching.as_ref().unwrap();
    let a = 5.0 / (2f64.sqrt() * (3.0 + 2.5f64.sqrt()));
    let optimum = ((1.0 - a * a) / 6.0).sqrt();
    assert!(
        m.error >= optimum * (1.0 - 1e-9),
        "{} below {optimum}",
        m.error
    );
    assert!(
        m.error <= optimum * (1.0 + 1e-3),
        "{} against {optimum}",
        m.error
    );
    assert!((m.grid_gamma.unwrap() - m.error).abs() <= 1e-6 * m.error);
    assert!(
        m.update.is_none(),
        "a strictly proper reference needs no update"
    );
    // ‖E‖₂² = (1/π) ∫₀^∞ (|Q G_f − M_r|² + |Q G_w|²) dω, Q from the filter.
    let q = f.q.as_ref().unwrap();
    let e2 = |w: f64| {
        let s = C64::new(0.0, w);
        let qv = q.eval(s).unwrap()[0][0];
        let inv = |p: f64| C64::ONE / (s + C64::real(p));
        (qv * inv(1.0) - inv(3.0)).abs().powi(2) + (qv * inv(2.0)).abs().powi(2)
    };
    assert!(integrate_h2(e2).sqrt() - m.error < 1e-4 * m.error);
    assert!((integrate_h2(e2).sqrt() - m.error).abs() < 1e-4 * m.error);
}

/// `(1/π) ∫₀^∞ g(ω) dω` (trapezoid on [0, 10] and a log grid to 1e7, the
/// tail `∝ 1/ω²` added).
fn integrate_h2(g: impl Fn(f64) -> f64) -> f64 {
    let mut total = 0.0;
    let n = 100_000;
    let mut prev = (0.0, g(0.0));
    for k in 1..=n {
        let w = 10.0 * k as f64 / n as f64;
        let v = g(w);
        total += 0.5 * (v + prev.1) * (w - prev.0);
        prev = (w, v);
    }
    for k in 1..=n {
        let w = 10.0 * 10f64.powf(6.0 * k as f64 / n as f64);
        let v = g(w);
        total += 0.5 * (v + prev.1) * (w - prev.0);
        prev = (w, v);
    }
    (total + prev.1 * prev.0) / std::f64::consts::PI
}

const EX5_16: &str = include_str!("../models/examples/ex5_16_ammp.ema");

/// `‖T (I − H⁺H)‖`: the distance of the row `t` from the row space of `h`
/// (a lower bound of the matching error at that frequency over every
/// filter that decouples the controls, `R = Q_y [G_f G_w]`).
fn distance_to_rows(h: &[Vec<C64>], t: &[C64]) -> f64 {
    // Gram–Schmidt on the rows of h (complex, conjugate inner product).
    let mut basis: Vec<Vec<C64>> = Vec::new();
    for r in h {
        let mut v = r.clone();
        for b in &basis {
            let dot = v
                .iter()
                .zip(b)
                .fold(C64::ZERO, |a, (x, y)| a + *x * C64::new(y.re, -y.im));
            for (x, y) in v.iter_mut().zip(b) {
                *x = *x - dot * *y;
            }
        }
        let n = v.iter().map(|x| x.abs().powi(2)).sum::<f64>().sqrt();
        if n > 1e-12 {
            basis.push(v.iter().map(|x| *x * (1.0 / n)).collect());
        }
    }
    let mut r = t.to_vec();
    for b in &basis {
        let dot = r
            .iter()
            .zip(b)
            .fold(C64::ZERO, |a, (x, y)| a + *x * C64::new(y.re, -y.im));
        for (x, y) in r.iter_mut().zip(b) {
            *x = *x - dot * *y;
        }
    }
    r.iter().map(|x| x.abs().powi(2)).sum::<f64>().sqrt()
}

/// Book Ex. 5.16 / 5.17 (case 9, two actuator faults, uncertainty as
/// noise). H∞ with `M_r = I2`: the fault channels have relative degree 1
/// (`C B_f ≠ 0`, `D_f = 0`), so each row's reference is updated by Varga's
/// factor `10/(s+10)` (stability degree −10); H2 with `M_r = 10/(s+10) I2`
/// needs none. For each row, the error computed here from the emitted
/// filter and the plant (a frequency sweep for H∞, the integral for H2) is
/// the reported norm, which is above the pointwise lower bound (the
/// distance of the target from the plant's row space at each frequency)
/// and below the trivial filter's error.
#[test]
fn ex5_16_ex5_17_case9_matching() {
    use fdic_compiler::numerics::DescriptorSystem;
    for (spec, h2) in [("Ex5_16Ammp", false), ("Ex5_17Ammp", true)] {
        let out = outcome(EX5_16, spec);
        let sys: &DescriptorSystem = &out.system;
        let ext = fdic_compiler::fdi::extended(sys);
        let [_, _, fr, w, _] = fdic_compiler::fdi::group_ranges(&sys.groups);
        let cols: Vec<usize> = fr.clone().chain(w.clone()).collect();
        for (i, f) in out.report.bank.iter().enumerate() {
            assert_eq!(f.status.as_str(), "verified", "{spec} {i}: {:?}", f.error);
            let m = f.matching.as_ref().unwrap();
            match (&m.update, h2) {
                (Some(u), false) => assert!(u.order == 1 && u.pole == -10.0, "{u:?}"),
                (None, true) => {}
                (u, _) => panic!("{spec} row {i}: update {u:?}"),
            }
            let q = f.q.as_ref().unwrap();
            // The target row at s: 10/(s+10) on fault i (both specs).
            let (mut sweep, mut bound) = (0.0f64, 0.0f64);
            let e2 = |om: f64| -> (f64, f64) {
                let s = C64::new(0.0, om);
                let (qv, gv) = (q.eval(s).unwrap(), ext.eval(s).unwrap());
                let target: Vec<C64> = (0..cols.len())
                    .map(|k| {
                        if k == i {
                            C64::real(10.0) / (s + C64::real(10.0))
                        } else {
                            C64::ZERO
                        }
                    })
                    .collect();
                let e: f64 = cols
                    .iter()
                    .enumerate()
                    .map(|(k, &j)| {
                        let r = (0..qv[0].len()).fold(C64::ZERO, |a, c| a + qv[0][c] * gv[c][j]);
                        (r - target[k]).abs().powi(2)
                    })
                    .sum();
                // H = [G_f G_w] of the measured outputs (rows y1, y2).
                let h: Vec<Vec<C64>> = (0..2)
                    .map(|r| cols.iter().map(|&j| gv[r][j]).collect())
                    .collect();
                (e, distance_to_rows(&h, &target).powi(2))
            };
            if h2 {
                let err = integrate_h2(|om| e2(om).0).sqrt();
                let lb = integrate_h2(|om| e2(om).1).sqrt();
                assert!(
                    (err - m.error).abs() <= 1e-4 * m.error,
                    "{spec} {i}: {err} vs {}",
                    m.error
                );
                assert!(m.error >= lb, "{spec} {i}: {} below {lb}", m.error);
                // The zero filter's error: ‖10/(s+10)‖₂ = √5.
                assert!(m.error < 5f64.sqrt(), "{spec} {i}: {}", m.error);
            } else {
                for k in 0..4000 {
                    let om = 1e-4 * 10f64.powf(k as f64 * 9.0 / 3999.0);
                    let (e, b) = e2(om);
                    sweep = sweep.max(e.sqrt());
                    bound = bound.max(b.sqrt());
                }
                assert!(
                    sweep <= m.error * (1.0 + 1e-6),
                    "{spec} {i}: {sweep} above {}",
                    m.error
                );
                assert!(
                    sweep >= m.error * (1.0 - 1e-3),
                    "{spec} {i}: {sweep} vs {}",
                    m.error
                );
                assert!(m.error >= bound, "{spec} {i}: {} below {bound}", m.error);
                assert!(m.error < 1.0, "{spec} {i}: {}", m.error);
            }
            assert!((m.grid_gamma.unwrap() - m.error).abs() <= 1e-3 * m.error);
        }
    }
}

/// Another realization of the Ex. 5.16 plant (`x̃ = T x`, `T = [2 1 0; 0 1
/// −1; 1 0 3]`) gives the same matching errors and updating factors, in
/// both norms: the synthesis depends on the transfer matrix only.
#[test]
fn ex5_16_matching_is_realization_independent() {
    let other = r#"
linear Ex5_16T "Ex5_16 in the coordinates T x" {
    input u1, u2 : control;
    input f1 : fault;
    input f2 : fault;
    input w1, w2 : noise;
    output y1, y2;
    A = [ -0.98, 0.48, 0.36; -0.24, 0.34, 0.48; 0.18, -1.98, -1.16 ];
    B = [ 3, 2, 3, 2, 0, 0.25; 1, -1, 1, -1, -0.25, 0.25; 1, 4, 1, 4, 0.75, 0 ];
    C = [ -0.4, 1.4, 0.8; 0.4, 0.6, 0.2 ];
}
fdi HinfT for Ex5_16T { match [1, 0; 0, 1]; approximate; stability_degree -10; }
fdi H2T for Ex5_16T { match Ex5_17Ref; approximate, norm = h2; stability_degree -10; }
"#;
    let src = format!("{EX5_16}\n{other}");
    let errors = |spec: &str| -> Vec<(f64, f64, Option<usize>)> {
        let out = outcome(&src, spec);
        out.report
            .bank
            .iter()
            .map(|f| {
                let m = f.matching.as_ref().expect("matching");
                (
                    m.grid_gamma.unwrap(),
                    m.error,
                    m.update.as_ref().map(|u| u.order),
                )
            })
            .collect()
    };
    // H2 (linear algebra): the optimum and the realized norm to 1e-7 (the
    // space's basis is computed to about 1e-8 in each realization). H∞:
    // to 1e-4 (the cone program stops at its tolerances, about 1e-5 on this
    // optimum: tighter tolerances are not reached).
    for (a, b, tol) in [("Ex5_16Ammp", "HinfT", 1e-4), ("Ex5_17Ammp", "H2T", 1e-7)] {
        let (x, y) = (errors(a), errors(b));
        assert_eq!(x.len(), y.len());
        for (p, q) in x.iter().zip(&y) {
            assert_eq!(p.2, q.2, "{a} / {b}: updates");
            assert!(
                (p.0 - q.0).abs() <= tol * p.0,
                "{a} / {b}: optimum {} vs {}",
                p.0,
                q.0
            );
            assert!(
                (p.1 - q.1).abs() <= tol * p.1,
                "{a} / {b}: {} vs {}",
                p.1,
                q.1
            );
        }
    }
}

/// Discrete-time approximate synthesis (`design discrete;`): on the
/// sampled plant, the emitted filter's noise response is co-inner on the
/// unit circle (|R_w(e^{jωT})| = 1 at every frequency to 1e-8, computed
/// from the filter and the sampled plant), and the reported gap is its
/// fault peak over its noise peak.
#[test]
fn discrete_designs_have_coinner_noise() {
    for spec in ["LowPassDiscrete", "Ex5_3AfdpDiscrete"] {
        let out = outcome(SRC, spec);
        let sys = &out.system;
        let ts = sys.ts.expect("the sampled plant");
        let ext = fdic_compiler::fdi::extended(sys);
        let [_, _, fr, w, _] = fdic_compiler::fdi::group_ranges(&sys.groups);
        let f = &out.report.bank[0];
        assert_eq!(f.status.as_str(), "verified", "{spec}: {:?}", f.error);
        let q = f.q.as_ref().unwrap();
        assert_eq!(q.ts, Some(ts));
        let (mut lo, mut hi) = (f64::INFINITY, 0.0f64);
        let mut peaks = vec![0.0f64; fr.len()];
        for k in 0..4000 {
            let om = (k as f64 + 0.5) / 4000.0 * std::f64::consts::PI / ts;
            let z = C64::new((om * ts).cos(), (om * ts).sin());
            let (qv, gv) = (q.eval(z).unwrap(), ext.eval(z).unwrap());
            let at = |j: usize| (0..qv[0].len()).fold(C64::ZERO, |a, c| a + qv[0][c] * gv[c][j]);
            let n = w.clone().map(|j| at(j).abs().powi(2)).sum::<f64>().sqrt();
            lo = lo.min(n);
            hi = hi.max(n);
            for (p, j) in peaks.iter_mut().zip(fr.clone()) {
                *p = p.max(at(j).abs());
            }
        }
        assert!(
            (hi - 1.0).abs() < 1e-8 && (lo - 1.0).abs() < 1e-8,
            "{spec}: |R_w| in [{lo}, {hi}]"
        );
        let gap = f.approximate.as_ref().unwrap().gap;
        let measured = peaks.iter().copied().fold(f64::INFINITY, f64::min);
        assert!(
            (measured - gap).abs() <= 1e-3 * gap,
            "{spec}: {measured} vs {gap}"
        );
    }
}

/// The infima over every stable proper filter of the case 9 problems (row
/// 1, row 2; target `10/(s+10) e_i`), from `scripts/ammp_oracle.py`
/// (an independent semi-analytic solution, cross-checked by a Laguerre
/// expansion): H∞ (Ex. 5.16 with the updating factor) and H2 (Ex. 5.17).
const AMMP_ORACLE_HINF: [f64; 2] = [0.199375934658, 0.41566071513];
const AMMP_ORACLE_H2: [f64; 2] = [0.476661254753, 1.01041919093];

/// The synthesis searches finite spaces of filters: its errors are upper
/// bounds of the infima, never below them. On case 9 the product space
/// (the space spanning the nullspace times eight orthonormal functions,
/// every pole beyond the stability degree −10) is within 1 % of the H∞
/// infima and 5 % of the H2 ones (measured 2026-12-17: +0.25 % and
/// +0.001 %; +3.1 % and +3.7 %; the design points' space alone gave
/// 19–23 %).
#[test]
fn case9_errors_are_above_the_independent_infima() {
    for (spec, oracle, within) in [
        ("Ex5_16Ammp", AMMP_ORACLE_HINF, 1.01),
        ("Ex5_17Ammp", AMMP_ORACLE_H2, 1.05),
    ] {
        let out = outcome(EX5_16, spec);
        for (f, inf) in out.report.bank.iter().zip(oracle) {
            let m = f.matching.as_ref().unwrap();
            assert!(
                m.error >= inf * (1.0 - 1e-9),
                "{spec} row {}: {} below the infimum {inf}",
                f.row,
                m.error
            );
            assert!(
                m.error <= inf * within,
                "{spec} row {}: {} against the infimum {inf}",
                f.row,
                m.error
            );
        }
    }
}

/// A noise channel through an integrator (`w` enters `y1` as `1/s`):
/// approximate synthesis needs a stable `R_w`, so the filter cancels the
/// integrator (a constraint of the least-order search). Checked from the
/// emitted `Q` and the plant on a grid from 1e-3 rad/s: `|R_w|` stays
/// bounded with peak 1 (the integrator cancelled), the reported gap is the
/// least fault peak so measured, and the isolation row that decouples the
/// noise has an infinite gap.
#[test]
fn integrating_noise_channel_is_cancelled() {
    let r = run("NoiseIntegratorGap");
    assert!(
        close(r[0].noise_range.0, 1.0, 1e-6),
        "{:?}",
        r[0].noise_range
    );
    assert!(r[0].gap.is_finite() && r[0].gap > 0.0);
    assert!(
        close(r[0].gap, r[0].fault_peak, 1e-3),
        "{} {}",
        r[0].gap,
        r[0].fault_peak
    );
    assert!(real_poles(&r[0]).iter().all(|&p| p <= -2.0 + 1e-9));
    let r = run("NoiseIntegratorIso");
    assert!(
        close(r[0].noise_range.0, 1.0, 1e-6),
        "{:?}",
        r[0].noise_range
    );
    assert!(r[1].gap.is_infinite(), "{}", r[1].gap);
}

/// Weak approximate isolation: the exact row `[1 0]` is infeasible (no
/// residual that decouples f2 sees f1), so f2 is treated as noise. Checked
/// from the emitted `Q` and the plant on a grid: the joint response to the
/// noise and f2 peaks at 1 (`‖[R_w R_f2]‖∞ = 1`), the reported gap is f1's
/// peak over it, the residual sees f2 (the achieved signature says so) and
/// the report names f2 as treated as noise.
#[test]
fn weak_row_treats_the_undecouplable_fault_as_noise() {
    let out = outcome(SRC, "WeakIsoRow");
    let f = &out.report.bank[0];
    assert_eq!(f.status.as_str(), "verified", "{:?}", f.error);
    assert!(f
        .warnings
        .iter()
        .any(|w| w.contains("`f2` is treated as noise")));
    let iso = out.report.isolability.as_ref().unwrap();
    assert_eq!(iso.weak[0], vec![true, true]);
    let q = f.q.as_ref().unwrap();
    let ext = fdic_compiler::fdi::extended(&out.system);
    let names = &out.system.input_names;
    let col = |n: &str| names.iter().position(|x| x == n).unwrap();
    let (f1, f2, w) = (col("f1"), col("f2"), col("w"));
    let (mut noise, mut fault) = (0.0f64, 0.0f64);
    for k in 0..3000 {
        let om = 1e-4 * 10f64.powf(k as f64 * 9.0 / 2999.0);
        let z = C64::new(0.0, om);
        let (qv, gv) = (q.eval(z).unwrap(), ext.eval(z).unwrap());
        let at = |j: usize| response(&qv, &gv, j);
        noise = noise.max((at(w).powi(2) + at(f2).powi(2)).sqrt());
        fault = fault.max(at(f1));
    }
    assert!(close(noise, 1.0, 1e-4), "{noise}");
    let gap = f.approximate.as_ref().unwrap().gap;
    assert!(
        close(gap, fault / noise, 1e-4),
        "{gap} vs {}",
        fault / noise
    );
    assert!(f.fault_gains.as_ref().unwrap()[1] > 1e-3);
}
