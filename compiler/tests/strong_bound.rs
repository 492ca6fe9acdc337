//! The strong bound's shortcut (`fdi::strong_bound`): a row whose faults
//! no decoupling filter sees with the gain `FDGainTol` asks for at a test
//! frequency — computed from the constant left nullspace of the system
//! pencil there, no search — is declared infeasible without building the
//! degree-k filter spaces. Over seeded random plants (integrators,
//! uncontrollable and unobservable modes, algebraic variables, random
//! coordinates), at DC and at 1 rad/s (a complex point), with the default
//! gain threshold and a demanding one: the shortcut never declares a row
//! infeasible that the exhaustive search (every space up to the last
//! minimal index) finds a filter for, the feasibility and least order of
//! every row are those of the exhaustive search, and every filter the
//! search chooses (the max–min element where the canonical one loses a
//! fault) passes verification.

mod common;

use common::random_fdi::case;
use fdic_compiler::fdi::genspec::weak_signatures;
use fdic_compiler::fdi::least_order::{search, search_exhaustive, Until};
use fdic_compiler::fdi::row::RowProblem;
use fdic_compiler::fdi::synthesis::{efdisyn, row_model};
use fdic_compiler::fdi::verify::verify;
use fdic_compiler::fdi::FdiOptions;

#[test]
fn the_shortcut_agrees_with_the_exhaustive_search() {
    let mut rows_checked = 0;
    let mut shortcuts = 0;
    let mut verified = 0;
    for seed in 0..80u64 {
        let c = case(seed);
        let Ok(weak) = weak_signatures(&c.sys, &FdiOptions::default()) else {
            continue;
        };
        for (freq, gain_tol) in [(0.0, 0.01), (0.0, 0.3), (1.0, 0.3)] {
            let opts = FdiOptions {
                sdeg: Some(-2.0),
                fd_freq: vec![freq],
                fd_gain_tol: gain_tol,
                ..Default::default()
            };
            for row in &weak {
                let Some(m) = row_model(&c.sys, row) else {
                    continue;
                };
                let Ok(pb) = RowProblem::new(&m, &opts) else {
                    continue;
                };
                let (Ok(fast), Ok(full)) = (
                    search(&pb, &opts, Until::AllIndices),
                    search_exhaustive(&pb, &opts, Until::AllIndices),
                ) else {
                    continue;
                };
                rows_checked += 1;
                if fast.strong_bound.is_some() {
                    shortcuts += 1;
                    assert_eq!(
                        full.least_order, None,
                        "seed {seed}, row {row:?}, ω = {freq}, FDGainTol {gain_tol}: the bound {:?} says no filter, the exhaustive search found one of order {:?}",
                        fast.strong_bound, full.least_order
                    );
                    assert_eq!(fast.degrees, full.degrees, "seed {seed}, row {row:?}");
                }
                assert_eq!(
                    fast.least_order, full.least_order,
                    "seed {seed}, row {row:?}, ω = {freq}, FDGainTol {gain_tol}"
                );
                // What the search chose (the canonical element, or the
                // max–min one where that loses a fault) is a filter that
                // verification accepts. (At the default threshold only:
                // verification judges a strong gain against the filter's
                // largest fault gain, the search against the filter's size
                // on a unit channel; at a demanding threshold the two
                // readings part.)
                if let (Some(k), true) = (fast.least_order, gain_tol == 0.01) {
                    if let Ok(f) = efdisyn(&c.sys, std::slice::from_ref(row), &opts).remove(0) {
                        let v = verify(&c.sys, &f.q, row, k, &opts);
                        assert!(
                            v.passed(),
                            "seed {seed}, row {row:?}, ω = {freq}, FDGainTol {gain_tol}: {:?}",
                            v.failures()
                        );
                        verified += 1;
                    }
                }
            }
        }
    }
    assert!(rows_checked >= 300, "only {rows_checked} rows checked");
    // The test must exercise the shortcut, not only the search.
    assert!(
        shortcuts >= 30,
        "the shortcut fired on {shortcuts} rows only"
    );
    assert!(verified >= 100, "only {verified} filters verified");
    eprintln!("{rows_checked} rows, {shortcuts} decided by the bound, {verified} filters verified");
}
