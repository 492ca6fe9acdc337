//! The seed paper's specification (section IV-C): sensor faults on motor
//! velocity, motor current and actuator position; U known, M_L3 unknown;
//! identity signature; filter poles at −10. On the rigid third-order model
//! the bank has orders (velocity, current, position) = (1, 1, 0), as in the
//! paper; on the full 9th-order (compliant) model velocity and current stay
//! first order and the position residual becomes dynamic
//! (shared/reference/ema-filter-structure.md).

use fdic_compiler::fdi::genspec::fdigenspec;
use fdic_compiler::fdi::synthesis::{efdisyn, Filter};
use fdic_compiler::fdi::verify::verify;
use fdic_compiler::fdi::FdiOptions;
use fdic_compiler::numerics::complex::C64;
use fdic_compiler::numerics::DescriptorSystem;

fn linearized(model: &str) -> DescriptorSystem {
    let src =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/models/ema.ema")).unwrap();
    let file = fdic_grammar::parse(&src).unwrap();
    let mut m = fdic_compiler::lower(&file, model).unwrap();
    fdic_compiler::linearize(&mut m, Some("held"))
        .unwrap()
        .system
}

fn identity(n: usize) -> Vec<Vec<bool>> {
    (0..n).map(|i| (0..n).map(|j| i == j).collect()).collect()
}

fn bank(sys: &DescriptorSystem, opts: &FdiOptions) -> Vec<Filter> {
    assert_eq!(sys.input_names, ["U", "M_L3", "f_w", "f_I", "f_x"]);
    let spec = identity(3);
    efdisyn(sys, &spec, opts)
        .into_iter()
        .enumerate()
        .map(|(i, f)| {
            let f = f.unwrap_or_else(|e| panic!("row {i}: {e}"));
            let v = verify(sys, &f.q, &spec[i], f.order, opts);
            assert!(v.passed(), "row {i}: {:?}", v.failures());
            assert_eq!(f.structure, spec[i]);
            f
        })
        .collect()
}

#[test]
fn paper_bank_on_the_rigid_third_order_model() {
    let sys = linearized("EmaRigid");
    assert_eq!(sys.order(), 3);
    let opts = FdiOptions {
        poles: vec![C64::real(-10.0); 3],
        ..Default::default()
    };
    // Every signature is achievable, identity among them.
    assert_eq!(fdigenspec(&sys, &opts).unwrap().len(), 7);
    let b = bank(&sys, &opts);
    assert_eq!(b.iter().map(|f| f.order).collect::<Vec<_>>(), vec![1, 1, 0]);
    for f in &b[..2] {
        assert_eq!(f.poles.len(), 1);
        assert!(
            (f.poles[0].re + 10.0).abs() < 1e-9 && f.poles[0].im == 0.0,
            "{:?}",
            f.poles
        );
    }
    // Position residual: y_x − r·y_phi with r = 1/(n1 n2 n3) (inputs y_phi, y_w, y_I, y_x, U).
    let r = 1.0 / (2.5 * 2.0 * (2.0 * std::f64::consts::PI / 5e-3));
    let q = &b[2].q;
    assert!((q.d[(0, 0)] / q.d[(0, 3)] + r).abs() < 1e-9 * r);
    assert!(q.d[(0, 1)].abs() < 1e-12 && q.d[(0, 2)].abs() < 1e-12 && q.d[(0, 4)].abs() < 1e-12);
    // Velocity residual: proportional to (s·y_phi − y_w)/(s + 10).
    let z = C64::new(0.0, 0.5);
    let v = b[0].q.eval(z).unwrap();
    assert!(((v[0][0] / v[0][1]) + z).abs() < 1e-9, "{:?}", v[0]);
}

#[test]
fn paper_spec_on_the_full_ninth_order_model() {
    let sys = linearized("EmaSynthesis");
    let opts = FdiOptions {
        poles: vec![C64::real(-10.0); 9],
        ..Default::default()
    };
    assert_eq!(fdigenspec(&sys, &opts).unwrap().len(), 7);
    let spec = identity(3);
    let filters = efdisyn(&sys, &spec[..2], &opts);
    for (i, f) in filters.into_iter().enumerate() {
        let f = f.unwrap();
        assert_eq!(f.order, 1, "row {i}");
        assert!((f.poles[0].re + 10.0).abs() < 1e-9);
        assert!(verify(&sys, &f.q, &spec[i], f.order, &opts).passed());
    }
    // The position residual needs the compliant dynamics: order 7. Moving all
    // seven poles to −10 is numerically out of reach (gains of order 1e5 on a
    // stiff model); moving only those slower than −10 gives a verified filter.
    let slow = FdiOptions {
        sdeg: Some(-10.0),
        smarg: Some(-10.0),
        ..Default::default()
    };
    let f = efdisyn(&sys, &spec[2..], &slow).pop().unwrap().unwrap();
    assert_eq!(f.order, 7);
    assert!(
        f.poles.iter().all(|p| p.re <= -10.0 + 1e-6),
        "{:?}",
        f.poles
    );
    let v = verify(&sys, &f.q, &spec[2], f.order, &slow);
    assert!(v.passed(), "{:?}", v.failures());
}
