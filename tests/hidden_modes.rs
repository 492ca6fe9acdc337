//! A mode at `s = 0` that no input reaches but an output sees: outside the
//! transfer matrix (the analysis does not see it), but an initial condition
//! of it is a constant in `y1`. The report says so for every residual that
//! reads `y1` in that direction, and only for those; the size it quotes is
//! checked against `Q(0)` recomputed here.

use fdic_compiler::numerics::complex::C64;

const SRC: &str = r#"
linear Hidden "x1 an integrator no input reaches, seen in y1" {
    input u : control;
    input f : fault;
    output y1, y2;
    A = [ 0, 0; 0, -1 ];
    B = [ 0, 0; 1, 1 ];
    C = [ 1, 1; 0, 1 ];
    D = [ 0, 0; 0, 0 ];
}
fdi Offset for Hidden {
    signature [1];
}
"#;

#[test]
fn an_unreachable_integrator_seen_by_a_residual_is_reported() {
    let file = fdic_grammar::parse(SRC).expect("parses");
    let o = fdic_compiler::pipeline::run(SRC, &file, "Offset", Default::default()).expect("runs");
    let modes = fdic_compiler::fdi::hidden::unreachable_seen_modes(&o.system, &Default::default());
    assert_eq!(modes.len(), 1, "{modes:?}");
    assert!((modes[0][0].abs() - 1.0).abs() < 1e-12 && modes[0][1].abs() < 1e-12);
    let f = &o.report.bank[0];
    assert_eq!(f.status.to_string(), "verified", "{:?}", f.error);
    let q = f.q.as_ref().expect("filter");
    let q0 = q.eval(C64::ZERO).expect("Q(0)");
    let qy: Vec<f64> = q0[0][..2].iter().map(|x| x.re).collect();
    let rel = qy[0].abs() / (qy[0].powi(2) + qy[1].powi(2)).sqrt();
    let warned = f.warnings.iter().find(|w| w.contains("no input reaches"));
    if rel > 1e-6 {
        let w = warned.expect("the offset is reported");
        assert!(
            w.contains(&format!("{rel:.1e}")),
            "{w} (expected {rel:.1e})"
        );
    } else {
        assert!(warned.is_none(), "{warned:?}");
    }
}
