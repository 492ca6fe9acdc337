//! Property test of the least-order synthesis over seeded random problems
//! (`common::random_fdi`): `fdichkspec`'s least order equals the
//! independent oracle's (`fdi::oracle`, monomial sampling), and every
//! emitted filter has exactly that order, is minimal and verifies.

mod common;

use common::random_fdi::case;
use fdic_compiler::fdi::genspec::fdichkspec;
use fdic_compiler::fdi::oracle;
use fdic_compiler::fdi::synthesis::efdisyn;
use fdic_compiler::fdi::verify::verify;
use fdic_compiler::fdi::FdiOptions;
use fdic_compiler::numerics::gminreal;

const CASES: u64 = 1000;

#[test]
fn least_orders_equal_the_oracle_and_filters_verify() {
    let opts = FdiOptions::default();
    let (mut rows, mut feasible, mut inconclusive) = (0, 0, 0);
    let mut orders = [0usize; 16];
    let mut failures: Vec<String> = Vec::new();
    for seed in 0..CASES {
        let c = case(seed);
        let chk = fdichkspec(&c.sys, &c.rows, &opts).expect("analysis");
        let bank = efdisyn(&c.sys, &c.rows, &opts);
        for (i, row) in c.rows.iter().enumerate() {
            rows += 1;
            let o = oracle::least_order(&c.sys, row, &opts, c.sys.order() + 2);
            if !o.decided() {
                inconclusive += 1;
            } else if o.least_order != chk[i].least_order {
                failures.push(format!(
                    "seed {seed} row {row:?}: fdichkspec {:?} (q {}, degrees {:?}), oracle {:?} (q {}, degrees {:?}, margins {:.1e}, {:.1e})",
                    chk[i].least_order, chk[i].q, chk[i].degrees, o.least_order, o.q, o.degrees, o.margin, o.detect_margin
                ));
                continue;
            }
            let Some(k) = chk[i].least_order else {
                if bank[i].is_ok() {
                    failures.push(format!("seed {seed} row {row:?}: infeasible, yet a filter"));
                }
                continue;
            };
            feasible += 1;
            orders[k.min(15)] += 1;
            match &bank[i] {
                Err(e) => failures.push(format!("seed {seed} row {row:?}: no filter: {e}")),
                Ok(f) => {
                    let min = gminreal(&f.q, &opts.tol).map(|m| m.order());
                    let v = verify(&c.sys, &f.q, row, k, &opts);
                    if f.order != k || min != Ok(k) || !v.passed() {
                        failures.push(format!(
                            "seed {seed} row {row:?}: order {} (least {k}, minimal {min:?}): {:?}",
                            f.order,
                            v.failures()
                        ));
                    }
                }
            }
        }
    }
    eprintln!(
        "{CASES} systems, {rows} rows, {feasible} feasible, {inconclusive} where the oracle was not sure; least orders {:?}",
        &orders[..8]
    );
    assert!(
        failures.is_empty(),
        "{} failures:\n{}",
        failures.len(),
        failures[..failures.len().min(30)].join("\n")
    );
    assert!(inconclusive * 50 <= rows, "the oracle decided too few rows");
}
