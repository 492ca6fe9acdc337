//! The seed paper's actuator: the 9th-order synthesis model, its motor block
//! against eq. (4), and the whole Jacobian against central finite differences.

use faer::Mat;
use fdic_compiler::expr::Mode;
use fdic_compiler::model::{FlatModel, Point};

fn model(name: &str) -> FlatModel {
    let src =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/models/ema.ema")).unwrap();
    let file = fdic_grammar::parse(&src).unwrap();
    fdic_compiler::lower(&file, name).unwrap()
}

/// Standard form of an index-1 descriptor system whose algebraic variables are
/// the trailing `nz` descriptor states: solve `[E_d  −A_z] [ẋ; z] = A_x x + B u`.
fn standard(l: &fdic_compiler::Linearization, nx: usize) -> (Mat<f64>, Mat<f64>) {
    let s = &l.system;
    let n = s.order();
    let e = s.e_matrix();
    let m = Mat::from_fn(n, n, |i, j| if j < nx { e[(i, j)] } else { -s.a[(i, j)] });
    let rhs_a = Mat::from_fn(n, nx, |i, j| s.a[(i, j)]);
    let lu = m.partial_piv_lu();
    use faer::linalg::solvers::Solve;
    let xa = lu.solve(&rhs_a);
    let xb = lu.solve(&s.b);
    (
        Mat::from_fn(nx, nx, |i, j| xa[(i, j)]),
        Mat::from_fn(nx, s.ninputs(), |i, j| xb[(i, j)]),
    )
}

fn close(a: f64, b: f64, rel: f64) -> bool {
    (a - b).abs() <= rel * b.abs().max(1e-300)
}

#[test]
fn synthesis_model_has_nine_dynamic_states_and_varga_groups() {
    let mut m = model("EmaSynthesis");
    let l = fdic_compiler::linearize(&mut m, Some("rest")).unwrap();
    assert_eq!(l.rank_e, 9);
    assert_eq!(m.nx(), 9);
    let g = l.system.groups;
    assert_eq!(
        (g.controls, g.disturbances, g.faults, g.noise, g.aux),
        (1, 1, 3, 0, 0)
    );
    assert_eq!(l.system.input_names, ["U", "M_L3", "f_w", "f_I", "f_x"]);
    assert_eq!(l.system.output_names, ["y_phi", "y_w", "y_I", "y_x"]);
    // sensor faults enter the outputs directly: D[:, faults] = [0; I3]
    for (o, f) in [(1, 2), (2, 3), (3, 4)] {
        for oo in 0..4 {
            assert_eq!(l.system.d[(oo, f)], if oo == o { 1.0 } else { 0.0 });
        }
    }
}

#[test]
fn motor_block_matches_paper_eq4() {
    // EMA-B1 numbers, as in models/ema.ema
    let (k1, k2, ku0, kv, jm, klm) = (0.5e-3, 0.12, 0.14, 1.0, 5.0e-4, 2.0e-4);
    let (n1, c1s, d1s) = (2.5f64, 2.0e4, 2.0);
    let (c1, d1) = (c1s / (n1 * n1), d1s / (n1 * n1));
    let mut m = model("EmaSynthesis");
    let l = fdic_compiler::linearize(&mut m, Some("rest")).unwrap();
    let (a, b) = standard(&l, 9);
    let idx = |n: &str| l.system.state_names.iter().position(|s| s == n).unwrap();
    let (p, w, i, p1) = (
        idx("dt.phi_M"),
        idx("dt.w_M"),
        idx("dt.I_M"),
        idx("dt.g1.phi"),
    );
    let rel = 1e-12;
    // eq. (4), row 1: der(phi) = w
    assert!(close(a[(p, w)], 1.0, rel));
    assert_eq!(a[(p, i)], 0.0);
    // row 2: k_v k_u / J_M on the current, viscous loss -k_lm/J_M (eq. 2), and the
    // load M_e = c1 (phi_M - phi_1) + d1 (w_M - w_1) entering through -1/J_M.
    assert!(close(a[(w, i)], kv * ku0 / jm, rel));
    assert!(close(a[(w, w)], -(klm + d1) / jm, rel));
    assert!(close(a[(w, p)], -c1 / jm, rel));
    assert!(
        close(a[(w, p1)], c1 / jm, rel),
        "B_M(2,2) = -1/J_M times dM_e/dphi_1 = -c1"
    );
    // row 3: -k_u/k1, -k2/k1, and B_M(3,1) = 1/k1
    assert!(close(a[(i, w)], -ku0 / k1, rel));
    assert!(close(a[(i, i)], -k2 / k1, rel));
    assert!(close(b[(i, 0)], 1.0 / k1, rel));
    assert_eq!(b[(w, 0)], 0.0);
    assert_eq!(b[(p, 0)], 0.0);
}

#[test]
fn back_emf_uses_k_u_at_the_trimmed_operating_point() {
    let (k1, ku0, au, imax) = (0.5e-3, 0.14, 0.08, 75.0);
    let mut m = model("EmaSynthesis");
    let l = fdic_compiler::linearize(&mut m, Some("held")).unwrap();
    let idx = |n: &str| l.system.state_names.iter().position(|s| s == n).unwrap();
    let i0 = l.operating_point.point.x[idx("dt.I_M")];
    // held at 3 V with the rotor stalled: I0 = U/k2
    assert!(close(i0, 3.0 / 0.12, 1e-9), "I0 = {i0}");
    assert!(l.operating_point.max_derivative < 1e-9);
    let (a, _) = standard(&l, 9);
    let ku = ku0 * (1.0 - au * (i0 / imax).powi(2));
    assert!(close(a[(idx("dt.I_M"), idx("dt.w_M"))], -ku / k1, 1e-12));
}

/// Central differences of the synthesis residual F(ẋ, x, z, u) against E, A, B.
fn check_finite_differences(name: &str, at: &str) {
    let mut m = model(name);
    let l = fdic_compiler::linearize(&mut m, Some(at)).unwrap();
    let p0 = l.operating_point.point.clone();
    let (nx, nz) = (m.nx(), m.nz());
    let order: Vec<usize> = m
        .inputs_by_role()
        .into_iter()
        .flat_map(|(_, v)| v)
        .collect();
    let ev = fdic_compiler::model::Evaluator::new(&mut m, Mode::Synthesis);
    let neq = m.equations.len();
    // columns: ẋ (nx), x (nx), z (nz), u (role order)
    let ncol = 2 * nx + nz + order.len();
    let mut fd = Mat::<f64>::zeros(neq, ncol);
    for c in 0..ncol {
        let perturb = |p: &mut Point, h: f64| {
            if c < nx {
                p.xdot[c] += h
            } else if c < 2 * nx {
                p.x[c - nx] += h
            } else if c < 2 * nx + nz {
                p.z[c - 2 * nx] += h
            } else {
                p.u[order[c - 2 * nx - nz]] += h
            }
        };
        let base = if c < nx {
            p0.xdot[c]
        } else if c < 2 * nx {
            p0.x[c - nx]
        } else if c < 2 * nx + nz {
            p0.z[c - 2 * nx]
        } else {
            p0.u[order[c - 2 * nx - nz]]
        };
        let h = 1e-6 * base.abs().max(1e-3);
        let (mut pp, mut pm) = (p0.clone(), p0.clone());
        perturb(&mut pp, h);
        perturb(&mut pm, -h);
        let (fp, _) = ev.eval(&m, &pp);
        let (fm, _) = ev.eval(&m, &pm);
        for r in 0..neq {
            fd[(r, c)] = (fp[r] - fm[r]) / (2.0 * h);
        }
    }
    let s = &l.system;
    let e = s.e_matrix();
    let sym = |r: usize, c: usize| -> f64 {
        if c < nx {
            e[(r, c)]
        } else if c < 2 * nx + nz {
            -s.a[(r, c - nx)]
        } else {
            -s.b[(r, c - 2 * nx - nz)]
        }
    };
    for r in 0..neq {
        let scale = (0..ncol).map(|c| sym(r, c).abs()).fold(0.0, f64::max);
        for c in 0..ncol {
            let err = (fd[(r, c)] - sym(r, c)).abs();
            assert!(
                err <= 1e-6 * scale,
                "{name}@{at}: row {r} col {c}: fd {} vs {}",
                fd[(r, c)],
                sym(r, c)
            );
        }
    }
}

#[test]
fn synthesis_jacobian_matches_finite_differences_at_rest() {
    check_finite_differences("EmaSynthesis", "rest");
}

#[test]
fn synthesis_jacobian_matches_finite_differences_when_loaded() {
    check_finite_differences("EmaSynthesis", "held");
}

#[test]
fn benchmark_jacobian_matches_finite_differences() {
    check_finite_differences("EmaBenchmark", "trimmed");
}

#[test]
fn simulation_form_keeps_the_unmodeled_terms() {
    // At a rotor angle away from zero the cogging torque appears only in the simulation form.
    let mut m = model("EmaSynthesis");
    let mut p = m.zero_point();
    let i = m.states.iter().position(|s| s.name == "dt.phi_M").unwrap();
    p.x[i] = 0.01;
    let (fs, _) = m.evaluate(Mode::Simulation, &p);
    let (fy, _) = m.evaluate(Mode::Synthesis, &p);
    let diff: Vec<usize> = (0..fs.len())
        .filter(|&k| (fs[k] - fy[k]).abs() > 1e-12)
        .collect();
    assert_eq!(diff.len(), 1, "only the motor torque balance differs");
    assert!(close(
        (fs[diff[0]] - fy[diff[0]]).abs(),
        0.05 * (24.0f64 * 0.01).sin(),
        1e-9
    ));
}
