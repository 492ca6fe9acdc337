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

/// The state Jacobian `∂ẋ/∂x` from the symbolic Jacobian of `F` agrees
/// with central differences of the solved derivatives to 1e-5 (away from the
/// switching surfaces), and the model compiles to a triangular solve
/// with no algebraic loop.
#[test]
fn state_jacobian_matches_differences() {
    let m = load("EmaBenchmark");
    let c = CompiledModel::new(&m).unwrap();
    assert_eq!(c.block_counts(), (26, 0));
    fn shared<T: Send + Sync>(_: &T) {}
    shared(&c);
    let mut ws = c.workspace();
    let nx = c.nx();
    // A moving state inside the backlash contacts (no switch within the
    // difference step).
    let x: Vec<f64> = (0..nx)
        .map(|i| 1e-3 * (1.0 + i as f64) * if i % 2 == 0 { 1.0 } else { -0.5 })
        .collect();
    let u: Vec<f64> = vec![2e-3, 100.0, 0.0, 0.0, 0.0][..c.nu()].to_vec();
    c.solve(&x, &u, &mut ws).unwrap();
    let mut jac = vec![0.0; nx * nx];
    assert!(c.state_jacobian(&mut ws, &mut jac));
    let f = |x: &[f64], ws: &mut fdic_runtime::compiled::Workspace| {
        c.solve(x, &u, ws).unwrap();
        let mut d = vec![0.0; nx];
        c.derivatives(ws, &mut d);
        d
    };
    let mut worst = 0.0f64;
    for j in 0..nx {
        // ε^(1/3): the step that balances truncation and rounding.
        let h = 6e-6 * (1.0 + x[j].abs());
        let (mut xp, mut xm) = (x.clone(), x.clone());
        xp[j] += h;
        xm[j] -= h;
        let (fp, fm) = (f(&xp, &mut ws), f(&xm, &mut ws));
        for i in 0..nx {
            let fd = (fp[i] - fm[i]) / (2.0 * h);
            let scale = 1.0 + fd.abs().max(jac[i * nx + j].abs());
            worst = worst.max((fd - jac[i * nx + j]).abs() / scale);
        }
    }
    assert!(worst < 1e-5, "worst relative difference {worst:e}");
}

fn lower_src(src: &str, name: &str) -> fdic_compiler::model::FlatModel {
    let file = fdic_grammar::parser::parse(src).unwrap();
    fdic_compiler::lower(&file, name).unwrap()
}

/// An algebraic loop is solved by Newton's method to the residual's
/// rounding; a model whose equations cannot be matched to its unknowns
/// (a higher-index DAE) is refused.
#[test]
fn algebraic_loops_and_higher_index() {
    let m = lower_src(
        "model L { input u : control; state x; var z; der(x) = -x + z; z + 0.5*sin(z) = x + u; }",
        "L",
    );
    let c = CompiledModel::new(&m).unwrap();
    assert_eq!(c.block_counts().1, 1, "{}", c.describe_programs());
    let mut ws = c.workspace();
    for (x, u) in [(0.3, 0.1), (2.0, -1.0), (-5.0, 0.5)] {
        c.solve(&[x], &[u], &mut ws).unwrap();
        let mut z = [0.0];
        c.algebraics(&ws, &mut z);
        let r = z[0] + 0.5 * z[0].sin() - x - u;
        assert!(r.abs() < 1e-12, "residual {r}");
    }
    // The front end refuses it first (E0303); the simulator's own matching
    // is the second line for models built another way.
    let file = fdic_grammar::parser::parse(
        "model H { input u : control; state x; var v; der(x) = v; x = u; }",
    )
    .unwrap();
    let e = fdic_compiler::lower(&file, "H").unwrap_err();
    assert!(e.iter().any(|d| d.code.as_str() == "E0303"));
}
