//! Metamorphic tests of the FDI analysis and synthesis on the seeded random
//! problems of `common::random_fdi`: what depends only on the transfer
//! matrix must not change with its realization, with the tolerance, or
//! with the units of the signals.
//!
//! * A non-minimal realization of the same transfer matrix (uncontrollable
//!   and unobservable modes added, random coordinates, equations scaled by
//!   a diagonal `S`, a descriptor form): the same weak signatures, least
//!   orders, and filter transfer functions (to 1e-7 at test frequencies).
//! * `atol` anywhere in [1e-12, 1e-6]: the same signatures and least orders.
//! * Strong signatures are weak signatures.
//! * Outputs and inputs rescaled (a change of units): the same signatures
//!   and least orders.

mod common;

use common::random_fdi::{case, Rng};
use faer::Mat;
use fdic_compiler::fdi::genspec::{fdichkspec, fdigenspec};
use fdic_compiler::fdi::synthesis::efdisyn;
use fdic_compiler::fdi::FdiOptions;
use fdic_compiler::numerics::complex::C64;
use fdic_compiler::numerics::DescriptorSystem;

/// The same transfer matrix with `nu` uncontrollable and `no` unobservable
/// modes added (stable, away from the others), in random coordinates, as a
/// descriptor system with its equations scaled by a random diagonal.
fn nonminimal(sys: &DescriptorSystem, seed: u64) -> DescriptorSystem {
    let mut r = Rng::new(seed ^ 0xabcdef);
    let s = fdic_compiler::numerics::gss2ss(sys, &Default::default()).expect("proper");
    let (n, m, p) = (s.order(), s.ninputs(), s.noutputs());
    let (nu, no) = (r.int(1, 2), r.int(1, 2));
    let nn = n + nu + no;
    let mut a = Mat::zeros(nn, nn);
    a.submatrix_mut(0, 0, n, n).copy_from(&s.a);
    for i in 0..nu + no {
        a[(n + i, n + i)] = -(7.0 + 3.0 * i as f64 + r.u());
    }
    // Uncontrollable modes drive the core; the core drives the unobservable ones.
    let c12 = r.mat(n, nu);
    a.submatrix_mut(0, n, n, nu).copy_from(&c12);
    let c31 = r.mat(no, n);
    a.submatrix_mut(n + nu, 0, no, n).copy_from(&c31);
    let mut b = Mat::zeros(nn, m);
    b.submatrix_mut(0, 0, n, m).copy_from(&s.b);
    let bo = r.mat(no, m);
    b.submatrix_mut(n + nu, 0, no, m).copy_from(&bo);
    let mut c = Mat::zeros(p, nn);
    c.submatrix_mut(0, 0, p, n).copy_from(&s.c);
    let cu = r.mat(p, nu);
    c.submatrix_mut(0, n, p, nu).copy_from(&cu);
    let q = r.orthogonal(nn);
    let scale: Vec<f64> = (0..nn).map(|_| 2f64.powf(3.0 * r.u())).collect();
    let sdiag = Mat::from_fn(nn, nn, |i, j| if i == j { scale[i] } else { 0.0 });
    let mut out = sys.clone();
    out.e = Some(&sdiag * &q);
    out.a = &sdiag * &a * &q;
    out.b = &sdiag * &b;
    out.c = &c * &q;
    out.d = s.d.clone();
    out.state_names = (1..=nn).map(|i| format!("x{i}")).collect();
    out
}

/// `diag(ys)·G·diag(us)`: the model in other units.
fn rescaled(sys: &DescriptorSystem, ys: &[f64], us: &[f64]) -> DescriptorSystem {
    let mut s = sys.clone();
    let (n, p, m) = (s.order(), s.noutputs(), s.ninputs());
    s.c = Mat::from_fn(p, n, |i, k| sys.c[(i, k)] * ys[i]);
    s.d = Mat::from_fn(p, m, |i, j| sys.d[(i, j)] * ys[i] * us[j]);
    s.b = Mat::from_fn(n, m, |k, j| sys.b[(k, j)] * us[j]);
    s
}

fn orders(sys: &DescriptorSystem, rows: &[Vec<bool>], o: &FdiOptions) -> Vec<Option<usize>> {
    fdichkspec(sys, rows, o)
        .expect("analysis")
        .iter()
        .map(|a| a.least_order)
        .collect()
}

const CASES: u64 = 300;

/// Filters agree to `1e-7` where the minimal realizations the synthesis
/// works on have the same order in both realizations (a plant integrator
/// that a filter keeps is computed at `1e-13` from one realization and at
/// `1e-9` from the other, and the normalization of such a filter reads its
/// gain at the lowest frequency of the grid, a few times `1e-3` rad/s:
/// measured differences up to `8e-8`). Where the staircase
/// of the non-minimal realization leaves modes that rounding made weakly
/// controllable (their removal changes the transfer matrix by more than
/// `1e-9`, so they stay), the synthesis falls back on the sampled
/// conditions, whose accuracy for higher orders is `1e-7`-level (their
/// singular values decay like a Vandermonde matrix's): `1e-6` then.
const LOOSE_TOL: f64 = 1e-6;

/// Whether the synthesis's minimal realization of the row's decoupled part
/// has the same order in both realizations.
fn same_minimal_order(
    a: &DescriptorSystem,
    b: &DescriptorSystem,
    row: &[bool],
    o: &FdiOptions,
) -> bool {
    let order = |s: &DescriptorSystem| {
        let m = fdic_compiler::fdi::synthesis::row_model(s, row)?;
        let pb = fdic_compiler::fdi::row::RowProblem::new(&m, o).ok()?;
        pb.g_min.map(|g| g.order())
    };
    order(a) == order(b)
}

#[test]
fn another_realization_gives_the_same_results() {
    let o = FdiOptions::default();
    let pts = [C64::new(0.0, 0.7), C64::new(0.2, 3.1), C64::new(0.0, 0.05)];
    let mut compared = 0;
    let mut loose = 0;
    let mut failures = Vec::new();
    for seed in 0..CASES {
        let c = case(seed);
        let other = nonminimal(&c.sys, seed);
        if fdigenspec(&c.sys, &o).ok() != fdigenspec(&other, &o).ok() {
            failures.push(format!("seed {seed}: signatures differ"));
            continue;
        }
        if orders(&c.sys, &c.rows, &o) != orders(&other, &c.rows, &o) {
            failures.push(format!(
                "seed {seed}: least orders {:?} vs {:?}",
                orders(&c.sys, &c.rows, &o),
                orders(&other, &c.rows, &o)
            ));
            continue;
        }
        let (b1, b2) = (efdisyn(&c.sys, &c.rows, &o), efdisyn(&other, &c.rows, &o));
        for (i, (f1, f2)) in b1.iter().zip(&b2).enumerate() {
            let (Ok(f1), Ok(f2)) = (f1, f2) else {
                if f1.is_ok() != f2.is_ok() {
                    failures.push(format!("seed {seed} row {i}: a filter for one only"));
                }
                continue;
            };
            compared += 1;
            let tol = if same_minimal_order(&c.sys, &other, &c.rows[i], &o) {
                1e-7
            } else {
                loose += 1;
                LOOSE_TOL
            };
            for &z in &pts {
                let (Some(q1), Some(q2)) = (f1.q.eval(z), f2.q.eval(z)) else {
                    continue;
                };
                let n1: f64 = q1[0].iter().map(|x| x.abs().powi(2)).sum::<f64>().sqrt();
                let diff: f64 = q1[0]
                    .iter()
                    .zip(&q2[0])
                    .map(|(a, b)| (*a - *b).abs().powi(2))
                    .sum::<f64>()
                    .sqrt();
                if diff > tol * n1 {
                    failures.push(format!(
                        "seed {seed} row {i}: Q differs by {:.2e} (relative) at {z:?}",
                        diff / n1
                    ));
                    break;
                }
            }
        }
    }
    eprintln!("{CASES} systems, {compared} filters compared, {loose} to {LOOSE_TOL:e}");
    assert!(failures.is_empty(), "{}", failures.join("\n"));
    assert!(
        loose * 20 <= compared,
        "{loose} of {compared} filters compared loosely"
    );
}

#[test]
fn tolerances_and_units_change_no_structure() {
    let mut failures = Vec::new();
    for seed in 0..CASES {
        let c = case(seed);
        let base = FdiOptions::default();
        let sigs = fdigenspec(&c.sys, &base).ok();
        let lo = orders(&c.sys, &c.rows, &base);
        for atol in [1e-12, 1e-9, 1e-6] {
            let mut o = base.clone();
            o.tol.atol_abcd = atol;
            if fdigenspec(&c.sys, &o).ok() != sigs || orders(&c.sys, &c.rows, &o) != lo {
                failures.push(format!("seed {seed}: atol {atol:e} changes the results"));
            }
        }
        // Units: outputs and inputs rescaled by factors up to 1e±3.
        let mut r = Rng::new(seed ^ 0x5eed);
        let ys: Vec<f64> = (0..c.sys.noutputs())
            .map(|_| 10f64.powf(3.0 * r.u()))
            .collect();
        let us: Vec<f64> = (0..c.sys.ninputs())
            .map(|_| 10f64.powf(3.0 * r.u()))
            .collect();
        let other = rescaled(&c.sys, &ys, &us);
        if fdigenspec(&other, &base).ok() != sigs || orders(&other, &c.rows, &base) != lo {
            failures.push(format!(
                "seed {seed}: other units change the results: signatures {:?} vs {:?}, orders {:?} vs {:?}",
                sigs.as_ref().map(|s| s.len()),
                fdigenspec(&other, &base).ok().map(|s| s.len()),
                lo,
                orders(&other, &c.rows, &base)
            ));
        }
        // Strong ⊆ weak.
        let strong = FdiOptions {
            fd_freq: vec![0.0, 1.0],
            ..base.clone()
        };
        if let (Some(w), Ok(s)) = (&sigs, fdigenspec(&c.sys, &strong)) {
            if let Some(x) = s.iter().find(|x| !w.contains(x)) {
                failures.push(format!("seed {seed}: strong signature {x:?} is not weak"));
            }
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}
