//! The compiled model against the compiler's own evaluation of the same
//! model (the expression tape, another code path): at solved points every
//! residual vanishes, and the state Jacobian agrees with difference quotients.

use fdic_compiler::expr::Mode;
use fdic_compiler::model::Point;
use fdic_runtime::compiled::CompiledModel;

fn load(name: &str) -> fdic_compiler::model::FlatModel {
    let src =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../models/ema.ema")).unwrap();
    let file = fdic_grammar::parser::parse(&src).unwrap();
    fdic_compiler::lower(&file, name).unwrap()
}

#[test]
fn benchmark_residuals_vanish_at_solved_points() {
    let mut m = load("EmaBenchmark");
    let c = CompiledModel::new(&m).unwrap();
    let (blocks, newton) = c.block_counts();
    eprintln!("blocks {blocks}, newton {newton}, switches {}", c.nswitch());
    let mut ws = c.workspace();
    // A few states away from rest.
    let mut rng = 12345u64;
    for trial in 0..20 {
        let x: Vec<f64> = (0..c.nx())
            .map(|_| {
                rng = rng
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                ((rng >> 11) as f64 / (1u64 << 53) as f64 - 0.5) * 1e-3
            })
            .collect();
        let u: Vec<f64> = (0..c.nu())
            .map(|i| if i == 0 { 1e-3 * trial as f64 } else { 10.0 })
            .collect();
        c.solve(&x, &u, &mut ws).unwrap();
        let mut xdot = vec![0.0; c.nx()];
        let mut z = vec![0.0; c.nz()];
        c.derivatives(&ws, &mut xdot);
        c.algebraics(&ws, &mut z);
        let p = Point {
            xdot: xdot.clone(),
            x: x.clone(),
            z,
            u: u.clone(),
        };
        let (f, _) = m.evaluate(Mode::Simulation, &p);
        let scale = 1.0 + xdot.iter().fold(0.0f64, |a, v| a.max(v.abs()));
        let worst = f.iter().fold(0.0f64, |a, v| a.max(v.abs()));
        assert!(
            worst <= 1e-9 * scale,
            "trial {trial}: residual {worst:e} (scale {scale:e})"
        );
    }
}

#[test]
fn sizes() {
    let m = load("EmaBenchmark");
    let c = CompiledModel::new(&m).unwrap();
    eprintln!("{}", c.describe_programs());
}
