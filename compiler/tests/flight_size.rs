//! The generated flight-size plant (`benches/models/flight22.ema`: 22
//! states with an integrator and modes from 0.07 to 48 rad/s, 22 known
//! inputs, 3 disturbances, 10 outputs, 8 actuator faults) and its 6-row
//! strong isolation bank at DC with stability degree −5. Filters of order
//! 9 whose design points lay between the integrator and the degree were
//! moved there after the search and lost the decoupling of the integrator
//! (rejected at 1.8e-6); every row must now be synthesized at its least
//! order and verified, on the minimal plant and on a 32-state realization
//! of it with hidden modes. The reference is exact:
//! `scripts/least_order_modular.py --model benches/models/flight22.ema
//! --mu 22 --md 3 --strong-dc --signatures …` (ranks over two primes,
//! written without fdic's code), stored in `fixtures/flight22_oracle.json`.

use fdic_compiler::fdi::genspec::fdichkspec;
use fdic_compiler::fdi::synthesis::efdisyn;
use fdic_compiler::fdi::verify::verify;
use fdic_compiler::fdi::FdiOptions;
use serde_json::Value;

/// The bank on `file`'s model `model`, compared with the exact reference
/// of the 22-state minimal plant (the 32-state model is the same transfer
/// matrix with ten hidden modes, an integrator no input reaches among them,
/// in mixed coordinates: the answers must not change).
fn bank_equals_the_oracle(file: &str, model: &str) {
    let dir = env!("CARGO_MANIFEST_DIR");
    let src = std::fs::read_to_string(format!("{dir}/../benches/models/{file}")).unwrap();
    let parsed = fdic_grammar::parse(&src).unwrap();
    let mut m = fdic_compiler::lower(&parsed, model).unwrap();
    let sys = fdic_compiler::linearize(&mut m, None).unwrap().system;
    let oracle: Value = serde_json::from_str(
        &std::fs::read_to_string(format!("{dir}/tests/fixtures/flight22_oracle.json")).unwrap(),
    )
    .unwrap();
    let cases = oracle.as_array().unwrap();
    let rows: Vec<Vec<bool>> = cases
        .iter()
        .map(|c| {
            c["row"]
                .as_array()
                .unwrap()
                .iter()
                .map(|x| x.as_u64() == Some(1))
                .collect()
        })
        .collect();
    let opts = FdiOptions {
        sdeg: Some(-5.0),
        fd_freq: vec![0.0],
        ..Default::default()
    };
    let chk = fdichkspec(&sys, &rows, &opts).unwrap();
    let bank = efdisyn(&sys, &rows, &opts);
    for (i, ((c, a), f)) in cases.iter().zip(&chk).zip(bank).enumerate() {
        assert!(c["method"].as_str().unwrap().contains("both primes agree"));
        let exact = c["least_order"].as_u64().unwrap() as usize;
        let degrees: Vec<usize> = c["degrees"]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_u64().unwrap() as usize)
            .collect();
        assert_eq!(
            a.q,
            c["q"].as_u64().unwrap() as usize,
            "{file} row {}",
            i + 1
        );
        assert_eq!(a.degrees, degrees, "{file} row {}", i + 1);
        let least = a
            .least_order
            .unwrap_or_else(|| panic!("{file} row {} infeasible", i + 1));
        // The exact least order asks only for a nonzero DC gain; fdic asks
        // for FDGainTol = 1e-2 of a unit filter's, so it may need more —
        // never less. On the all-but-f7 row it needs 4 where the exact
        // order is 3; on the others the two agree.
        if rows[i].iter().filter(|&&b| b).count() < 7 {
            assert_eq!(least, exact, "{file} row {}", i + 1);
        } else {
            assert!((exact..=exact + 1).contains(&least), "{file} row {}", i + 1);
        }
        let f = f.unwrap_or_else(|e| panic!("{file} row {}: {e}", i + 1));
        assert_eq!(f.order, least, "{file} row {}", i + 1);
        assert!(
            f.poles.iter().all(|p| p.re <= -5.0 + 1e-9),
            "{file} row {}",
            i + 1
        );
        let v = verify(&sys, &f.q, &rows[i], least, &opts);
        assert!(v.passed(), "{file} row {}: {:?}", i + 1, v.failures());
    }
}

#[test]
fn every_row_of_the_strong_bank_is_verified_at_the_exact_least_order() {
    bank_equals_the_oracle("flight22.ema", "Flight22");
}

#[test]
fn hidden_modes_change_no_answer() {
    bank_equals_the_oracle("flight32.ema", "Flight32");
}
