//! Repair before reject: a filter whose poles (or those of its internal
//! form) fall outside `stability_margin` is moved by a left coprime factor
//! and verified again. Each case is checked from the emitted filter alone:
//! poles inside the margin, decoupling and the gap recomputed here as
//! `Q(jω)·G(jω)` on a grid, against closed forms.

use fdic_compiler::numerics::complex::C64;

const SRC: &str = r#"
// R_w = (s+1)/(s+4) is minimum phase: the co-outer step inverts it and
// puts the filter's pole at its zero -1, beyond the margin -3. Moved to -3:
// Q = (s+4)/(s+3), R_f = 1/(s+3), R_w = (s+1)/(s+3) (‖R_w‖∞ = 1), the gap 1/3.
transfer SlowNoise (s) "R_w with a zero at -1" {
    input f : fault;
    input w : noise;
    output y;
    G = [ 1/(s+4), (s+1)/(s+4) ];
}
fdi Margin3 for SlowNoise {
    signature [1];
    approximate;
    stability_margin -3;
    stability_degree -3;
}

// A double integrator with a margin and no stability degree: the default
// degree (-0.05) is outside the margin; the pole is moved to it.
transfer DoubleInt (s) {
    input u : control;
    input f : fault;
    output y1, y2;
    G = [ 1/s^2, 1/s^2; 1/s, 1/s ];
}
fdi Margin2 for DoubleInt {
    signature [1];
    stability_margin -2;
}
"#;

fn outcome(spec: &str) -> fdic_compiler::pipeline::Outcome {
    let file = fdic_grammar::parse(SRC).expect("parses");
    fdic_compiler::pipeline::run(SRC, &file, spec, Default::default()).expect("runs")
}

/// `|Q(jω) [G; I 0]_j|` for every input column `j` of the plant.
fn internal_at(o: &fdic_compiler::pipeline::Outcome, w: f64) -> Vec<f64> {
    let f = &o.report.bank[0];
    let q = f.q.as_ref().expect("verified filter");
    let ge = fdic_compiler::fdi::extended(&o.system);
    let z = C64::new(0.0, w);
    let (qz, gz) = (q.eval(z).expect("Q"), ge.eval(z).expect("G"));
    (0..gz[0].len())
        .map(|j| {
            (0..gz.len())
                .fold(C64::ZERO, |a, i| a + qz[0][i] * gz[i][j])
                .abs()
        })
        .collect()
}

fn grid() -> Vec<f64> {
    (0..400)
        .map(|k| 1e-3 * 1e7f64.powf(f64::from(k) / 399.0))
        .collect()
}

#[test]
fn an_approximate_filter_is_moved_inside_its_margin() {
    let o = outcome("Margin3");
    let f = &o.report.bank[0];
    assert_eq!(f.status.to_string(), "verified", "{:?}", f.error);
    assert!(f.poles.iter().all(|p| p.re <= -3.0 + 1e-9), "{:?}", f.poles);
    assert!(
        f.warnings.iter().any(|w| w.starts_with("repaired")),
        "{:?}",
        f.warnings
    );
    // Columns: f, w. ‖R_w‖∞ = 1 (approached at high frequency), ‖R_f‖∞ = 1/3 at DC.
    let (mut rf, mut rw) = (internal_at(&o, 0.0)[0], 0.0f64);
    for w in grid() {
        let v = internal_at(&o, w);
        rf = rf.max(v[0]);
        rw = rw.max(v[1]);
    }
    assert!((rw - 1.0).abs() < 1e-6, "‖R_w‖∞ = {rw}");
    assert!((rf - 1.0 / 3.0).abs() < 1e-6, "‖R_f‖∞ = {rf}");
    let gap = f.fault_to_noise_gap.expect("a gap");
    assert!((gap - 1.0 / 3.0).abs() < 1e-6, "gap {gap}");
    assert!(
        (f.approximate.as_ref().expect("approximate").gap - gap).abs() < 1e-12,
        "the approximate report carries the repaired gap"
    );
}

#[test]
fn an_exact_filter_is_moved_inside_its_margin() {
    let o = outcome("Margin2");
    let f = &o.report.bank[0];
    assert_eq!(f.status.to_string(), "verified", "{:?}", f.error);
    assert!(f.poles.iter().all(|p| p.re <= -2.0 + 1e-9), "{:?}", f.poles);
    assert_eq!(f.order, Some(1));
    // Columns: u, f. Decoupled at every frequency; the fault seen at DC.
    for w in grid() {
        let v = internal_at(&o, w);
        let scale = v[1].max(1e-300);
        assert!(v[0] <= 1e-9 * scale.max(1.0), "R_u({w}) = {}", v[0]);
    }
    let dc = internal_at(&o, 1e-6)[1];
    assert!(dc > 1e-3, "R_f near DC = {dc}");
}
