//! The least orders against exact rational arithmetic: the fixture
//! `fixtures/least_order_reference.json` (`scripts/least_order_reference.py`,
//! an oracle written apart from this code, exact and tolerance-free) holds
//! 300 random systems with 617 requested rows — integrators, uncontrollable
//! and unobservable modes, static plants, descriptor systems, sensor and
//! actuator faults — with each row's nullspace dimension, minimal indices
//! and least order. `fdichkspec` must give the same, and every feasible row
//! a filter of that order that verifies.

use faer::Mat;
use fdic_compiler::fdi::genspec::fdichkspec;
use fdic_compiler::fdi::synthesis::efdisyn;
use fdic_compiler::fdi::verify::verify;
use fdic_compiler::fdi::FdiOptions;
use fdic_compiler::numerics::{DescriptorSystem, InputGroups};
use serde_json::Value;

fn mat(v: &Value, r: usize, c: usize) -> Mat<f64> {
    Mat::from_fn(r, c, |i, j| v[i][j].as_f64().expect("number"))
}

fn system(c: &Value) -> DescriptorSystem {
    let dim = |k: &str| c[k].as_u64().expect("dimension") as usize;
    let (n, m, p) = (dim("n"), dim("m"), dim("p"));
    let mut s = DescriptorSystem::standard(
        mat(&c["A"], n, n),
        mat(&c["B"], n, m),
        mat(&c["C"], p, n),
        mat(&c["D"], p, m),
    );
    if !c["E"].is_null() {
        s.e = Some(mat(&c["E"], n, n));
    }
    s.groups = InputGroups {
        controls: dim("mu"),
        disturbances: dim("md"),
        faults: dim("mf"),
        ..Default::default()
    };
    s
}

#[test]
fn least_orders_equal_exact_arithmetic() {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/fixtures/least_order_reference.json"
    );
    let data: Value = serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    let opts = FdiOptions::default();
    let mut failures = Vec::new();
    let (mut rows_n, mut feasible) = (0, 0);
    for case in data["cases"].as_array().unwrap() {
        let sys = system(case);
        let name = case["name"].as_str().unwrap();
        let rows: Vec<(Vec<bool>, &Value)> = case["rows"]
            .as_array()
            .unwrap()
            .iter()
            .map(|r| {
                (
                    r["row"]
                        .as_array()
                        .unwrap()
                        .iter()
                        .map(|x| x.as_u64() == Some(1))
                        .collect(),
                    r,
                )
            })
            .collect();
        let spec: Vec<Vec<bool>> = rows.iter().map(|r| r.0.clone()).collect();
        let chk = fdichkspec(&sys, &spec, &opts).expect("analysis");
        let bank = efdisyn(&sys, &spec, &opts);
        for (i, (row, want)) in rows.iter().enumerate() {
            rows_n += 1;
            let lo = want["least_order"].as_u64().map(|x| x as usize);
            let q = want["q"].as_u64().unwrap() as usize;
            let degrees: Vec<usize> = want["degrees"]
                .as_array()
                .unwrap()
                .iter()
                .map(|x| x.as_u64().unwrap() as usize)
                .collect();
            let got = &chk[i];
            // The indices are known completely when the analysis saturates.
            let degrees_ok = !got.complete || got.degrees == degrees;
            if got.least_order != lo || got.q != q || !degrees_ok {
                failures.push(format!(
                    "{name} {row:?}: got q {} degrees {:?} least {:?}; exact q {q} degrees {degrees:?} least {lo:?}",
                    got.q, got.degrees, got.least_order
                ));
                continue;
            }
            if let Some(k) = lo {
                feasible += 1;
                match &bank[i] {
                    Ok(f) => {
                        let v = verify(&sys, &f.q, row, k, &opts);
                        if f.order != k || !v.passed() {
                            failures.push(format!(
                                "{name} {row:?}: filter order {} (least {k}): {:?}",
                                f.order,
                                v.failures()
                            ));
                        }
                    }
                    Err(e) => failures.push(format!("{name} {row:?}: no filter: {e}")),
                }
            }
        }
    }
    eprintln!("{rows_n} rows, {feasible} feasible");
    assert!(
        failures.is_empty(),
        "{} of {rows_n} rows:\n{}",
        failures.len(),
        failures.join("\n")
    );
}
