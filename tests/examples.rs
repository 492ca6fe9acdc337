//! Every worked model in `models/` lowers and linearizes; transfer-function
//! models reproduce their transfer matrices and are minimal.

use fdic_compiler::numerics::complex::C64;
use fdic_compiler::numerics::minreal::minreal;
use fdic_compiler::numerics::Tolerances;

mod common;

fn load(path: &str) -> (String, fdic_grammar::ast::File) {
    let src = std::fs::read_to_string(format!("{}/{path}", env!("CARGO_MANIFEST_DIR"))).unwrap();
    let f = fdic_grammar::parse(&src).unwrap_or_else(|d| panic!("{path}: {}", d.message));
    (src, f)
}

#[test]
fn every_model_linearizes() {
    let mut files = common::example_files();
    files.push("models/ema.ema".into());
    assert!(files.len() >= 7);
    for p in files {
        let (_, f) = load(&p);
        let components = fdic_compiler::lower::instanced_models(&f);
        for b in f
            .blocks
            .iter()
            .filter(|b| !components.contains(&b.name.name))
        {
            let mut m = fdic_compiler::lower(&f, &b.name.name)
                .unwrap_or_else(|d| panic!("{p}: {}: {:?}", b.name.name, d[0].message));
            let l = fdic_compiler::linearize(&mut m, None)
                .unwrap_or_else(|d| panic!("{p}: {}", d.message));
            assert_eq!(l.system.ninputs(), m.nu());
            assert_eq!(l.system.noutputs(), m.ny());
        }
    }
}

/// Known McMillan degrees (varga-cases.md) of the transfer-function examples.
const DEGREES: &[(&str, &str, usize)] = &[
    ("models/examples/ex5_2_no_solution.ema", "Ex5_2", 2),
    ("models/examples/ex5_3_efdp.ema", "Ex5_3", 2),
    ("models/examples/ex5_4_unstable.ema", "Ex5_4", 3),
    ("models/examples/ex5_13_emmp.ema", "Ex5_13", 3),
    ("models/examples/strong_detectability.ema", "Strong11a", 3),
    ("models/examples/lecture6.ema", "Lecture6", 3),
    ("models/examples/discrete_tf.ema", "DiscreteLag", 1),
];

#[test]
fn transfer_functions_are_reproduced_by_minimal_realizations() {
    for &(path, name, degree) in DEGREES {
        let (_, f) = load(path);
        let mut m = fdic_compiler::lower(&f, name).unwrap();
        let g = m
            .transfer
            .clone()
            .expect("a transfer block keeps its matrix");
        let l = fdic_compiler::linearize(&mut m, None).unwrap();
        let s = &l.system;
        assert_eq!(s.order(), degree, "{name}: order");
        // Minimal: another reduction removes nothing.
        let (ar, _, _) = minreal(&s.a, &s.b, &s.c, &Tolerances::default());
        assert_eq!(ar.nrows(), degree, "{name}: not minimal");
        // Columns of the realization follow the role order; in these files the
        // declaration order is already the role order.
        assert_eq!(
            s.input_names,
            m.inputs
                .iter()
                .map(|i| i.signal.name.clone())
                .collect::<Vec<_>>()
        );
        for k in 0..10 {
            let w = 0.05 * 3f64.powi(k);
            let lambda = match s.ts {
                Some(ts) => C64::new((w * ts).cos(), (w * ts).sin()),
                None => C64::new(0.0, w),
            };
            let gs = s.eval(lambda).expect("not a pole");
            for (i, row) in g.iter().enumerate() {
                for (j, q) in row.iter().enumerate() {
                    let want = q.eval(lambda);
                    let err = (gs[i][j] - want).abs();
                    assert!(
                        err <= 1e-10 * want.abs().max(1e-300) || (want.abs() == 0.0 && err < 1e-12),
                        "{name} G[{i}][{j}] at w = {w}: {err:e}"
                    );
                }
            }
        }
    }
}

#[test]
fn matrix_examples_keep_their_matrices() {
    let (_, f) = load("models/examples/niemann1998.ema");
    let mut m = fdic_compiler::lower(&f, "Niemann1998").unwrap();
    let l = fdic_compiler::linearize(&mut m, None).unwrap();
    assert_eq!(l.system.a[(2, 1)], 5326.08);
    assert_eq!(l.system.b[(0, 2)], 44.3);
    let g = l.system.groups;
    assert_eq!((g.controls, g.disturbances, g.faults), (2, 1, 2));
    let (_, f) = load("models/examples/descriptor_improper.ema");
    let mut m = fdic_compiler::lower(&f, "Improper11c").unwrap();
    let l = fdic_compiler::linearize(&mut m, None).unwrap();
    assert_eq!(l.rank_e, 2);
}
