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
    linearized_at(model, Some("held"))
}

fn linearized_at(model: &str, at: Option<&str>) -> DescriptorSystem {
    let src =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/models/ema.ema")).unwrap();
    let file = fdic_grammar::parse(&src).unwrap();
    let mut m = fdic_compiler::lower(&file, model).unwrap();
    fdic_compiler::linearize(&mut m, at).unwrap().system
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

/// A fleet of three EMAs monitored together, the block structure not given:
/// the bank finds the decoupled drivetrains from the sparsity and gives every
/// EMA the single-EMA orders (1, 1, 7); each filter reads only its own
/// drivetrain's signals and verifies against the whole fleet model.
#[test]
fn fleet_bank_solves_each_drivetrain_on_its_own() {
    let src =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/models/ema.ema")).unwrap();
    let file = fdic_grammar::parse(&fdic::fleet::ema_fleet(&src, 3)).unwrap();
    let mut m = fdic_compiler::lower(&file, "Fleet").unwrap();
    let sys = fdic_compiler::linearize(&mut m, None).unwrap().system;
    let parts = fdic_compiler::numerics::decouple::decoupled_parts(&sys);
    assert_eq!(parts.iter().filter(|p| !p.variables.is_empty()).count(), 3);
    let opts = FdiOptions::default();
    let spec = identity(9);
    let chk = fdic_compiler::fdi::genspec::fdichkspec(&sys, &spec, &opts).unwrap();
    let filters = efdisyn(&sys, &spec, &opts);
    let single = efdisyn(&linearized_at("EmaSynthesis", None), &identity(3), &opts);
    for (i, f) in filters.into_iter().enumerate() {
        let f = f.unwrap_or_else(|e| panic!("row {i}: {e}"));
        let reference = single[i % 3].as_ref().unwrap();
        assert_eq!(f.order, reference.order, "row {i}");
        assert_eq!(chk[i].least_order, Some(reference.order), "row {i}");
        assert_eq!(f.structure, spec[i]);
        // Q reads drivetrain i/3 only: outputs 4k..4k+4 and control k.
        let k = i / 3;
        for j in 0..f.q.ninputs() {
            let own = (4 * k..4 * k + 4).contains(&j) || j == 12 + k;
            let used = (0..f.q.order()).any(|r| f.q.b[(r, j)] != 0.0) || f.q.d[(0, j)] != 0.0;
            assert!(own || !used, "row {i} reads column {j}");
        }
        let v = verify(&sys, &f.q, &spec[i], f.order, &opts);
        assert!(v.passed(), "row {i}: {:?}", v.failures());
        // The same DC gain from the row's own fault as the single-EMA filter.
        let g = |r: &DescriptorSystem, mf: usize, j: usize| {
            let off = r.ninputs() - mf;
            let col = fdic_compiler::fdi::select_inputs(r, &[off + j], Default::default());
            fdic_compiler::numerics::ops::dc_gain(&col).map(|d| d[(0, 0)])
        };
        let (a, b) = (g(&f.r, 9, i), g(&reference.r, 3, i % 3));
        match (a, b) {
            (Some(a), Some(b)) => assert!(
                (a - b).abs() <= 1e-8 * b.abs().max(1.0),
                "row {i}: {a} vs {b}"
            ),
            (a, b) => assert_eq!(a.is_some(), b.is_some(), "row {i}"),
        }
    }
    // Achievable signatures: every union of one signature (or none) per drivetrain.
    let one = fdigenspec(&linearized_at("EmaSynthesis", None), &opts).unwrap();
    let all = fdigenspec(&sys, &opts).unwrap();
    assert_eq!(all.len(), (one.len() + 1).pow(3) - 1);
    for sg in &all {
        for k in 0..3 {
            let piece = &sg[3 * k..3 * k + 3];
            assert!(
                piece.iter().all(|&b| !b) || one.iter().any(|o| o == piece),
                "{sg:?}"
            );
        }
    }
    assert!(all.windows(2).all(|w| w[0] < w[1]), "sorted, no duplicates");
    // A filter that also reads a second drivetrain is checked on both.
    let mut two = efdisyn(&sys, &spec[..1], &opts).pop().unwrap().unwrap();
    two.q.d[(0, 4)] = 1.0; // y_phi of the second drivetrain
    let v = verify(&sys, &two.q, &spec[0], two.order, &opts);
    assert!(!v.passed());
    assert!(
        v.failures().iter().any(|f| f.starts_with("decoupling")),
        "{:?}",
        v.failures()
    );
}

/// The same fleet with a common load on every drivetrain: nothing splits
/// into decoupled parts, but each row's residual provably cannot read the
/// outputs that carry the faults it decouples (nor, then, the other
/// drivetrains' motor angles, each seen by its own load), so every row is
/// solved on its own drivetrain: the single-EMA orders, all verified
/// against the whole coupled model.
#[test]
fn coupled_fleet_bank_prunes_outputs_exactly() {
    let src =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/models/ema.ema")).unwrap();
    let file = fdic_grammar::parse(&fdic::fleet::ema_fleet_coupled(&src, 3)).unwrap();
    let mut m = fdic_compiler::lower(&file, "Fleet").unwrap();
    let sys = fdic_compiler::linearize(&mut m, None).unwrap().system;
    let parts = fdic_compiler::numerics::decouple::decoupled_parts(&sys);
    assert_eq!(parts.iter().filter(|p| !p.variables.is_empty()).count(), 1);
    let opts = FdiOptions::default();
    let spec = identity(9);
    let single = efdisyn(&linearized_at("EmaSynthesis", None), &identity(3), &opts);
    let chk = fdic_compiler::fdi::genspec::fdichkspec(&sys, &spec, &opts).unwrap();
    for (i, f) in efdisyn(&sys, &spec, &opts).into_iter().enumerate() {
        let f = f.unwrap_or_else(|e| panic!("row {i}: {e}"));
        let want = single[i % 3].as_ref().unwrap().order;
        assert_eq!((f.order, chk[i].least_order), (want, Some(want)), "row {i}");
        let v = verify(&sys, &f.q, &spec[i], f.order, &opts);
        assert!(v.passed(), "row {i}: {:?}", v.failures());
    }
}

/// Known limitation, kept as a reproduction (run with `--ignored`): the
/// left staircase absorbs a large finite eigenvalue into a left minimal
/// index. The system pencil of the compliant EMA's position-residual
/// problem has left index 7; beside a decoupled 1×1 block
/// `λ·1e-4 − (−5e4·1e-4)` the structure is left [7] plus the eigenvalue
/// −5e4, but the computed null column of E carries a 1e-8 share of the
/// block (its E is 1e-4, and the chain's own E has singular values down to
/// 3e-8), whose A entry (−5) leaves 1.3e-7 where the last step needs a zero
/// (threshold 7.5e-10): an L_8. `L_ε ⊕ J(λ)` with |λ| large lies close to
/// the generic `L_{ε+1}` (pencil.rs module docs), so only exact structural
/// zeros settle it; this is why the dense path on a fleet gives position
/// residuals of order 11 instead of 7 (docs/benchmarks.md), and why the
/// bank solves decoupled parts on their own.
#[test]
#[ignore = "known limitation of the left staircase (see the doc comment)"]
fn left_staircase_keeps_a_large_finite_eigenvalue_apart() {
    use fdic_compiler::fdi::synthesis::row_model;
    use fdic_compiler::fdi::{extended, prepare, select_inputs};
    use fdic_compiler::numerics::pencil::{kronecker_structure, system_pencil};
    let sys = linearized_at("EmaSynthesis", None);
    let o = FdiOptions::default();
    let p = prepare(&row_model(&sys, &[false, false, true]).unwrap(), &o);
    let ge = extended(&p);
    let k = p.groups.controls + p.groups.disturbances;
    let g1 = select_inputs(
        &ge,
        &(0..k).collect::<Vec<_>>(),
        fdic_compiler::numerics::InputGroups {
            controls: k,
            ..Default::default()
        },
    );
    let (a1, e1) = system_pencil(&g1);
    assert_eq!(
        kronecker_structure(a1.as_ref(), e1.as_ref(), &o.tol).left_indices,
        vec![7]
    );
    let (m, n) = (a1.nrows(), a1.ncols());
    let mut a = faer::Mat::zeros(m + 1, n + 1);
    let mut e = faer::Mat::zeros(m + 1, n + 1);
    a.submatrix_mut(0, 0, m, n).copy_from(&a1);
    e.submatrix_mut(0, 0, m, n).copy_from(&e1);
    a[(m, n)] = -5e4 * 1e-4;
    e[(m, n)] = 1e-4;
    let ks = kronecker_structure(a.as_ref(), e.as_ref(), &o.tol);
    assert_eq!(ks.left_indices, vec![7]);
    assert_eq!(ks.finite_eigenvalues.len(), 1);
}
