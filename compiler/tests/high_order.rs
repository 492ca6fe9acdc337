//! A dense 32-state plant (`benches/models/random32_8faults.ema`): least
//! orders up to 29, where the degree-k conditions of the least-order search
//! no longer separate exact annihilators from filters that decouple to
//! 1e-9. The reference is exact: `scripts/least_order_modular.py` (ranks
//! over two primes, the model's decimals taken as exact rationals, written
//! without fdic's code), stored in `fixtures/random32_oracle.json`.

use fdic_compiler::fdi::genspec::fdichkspec;
use fdic_compiler::fdi::synthesis::efdisyn;
use fdic_compiler::fdi::verify::verify;
use fdic_compiler::fdi::FdiOptions;
use serde_json::Value;

#[test]
fn least_orders_of_a_32_state_plant_equal_the_exact_oracle() {
    let dir = env!("CARGO_MANIFEST_DIR");
    let src =
        std::fs::read_to_string(format!("{dir}/../benches/models/random32_8faults.ema")).unwrap();
    let parsed = fdic_grammar::parse(&src).unwrap();
    let mut m = fdic_compiler::lower(&parsed, "Random32x8").unwrap();
    let sys = fdic_compiler::linearize(&mut m, None).unwrap().system;
    let reference: Value = serde_json::from_str(
        &std::fs::read_to_string(format!("{dir}/tests/fixtures/random32_oracle.json")).unwrap(),
    )
    .unwrap();
    let cases = reference.as_array().unwrap();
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
    let opts = FdiOptions::default();
    let chk = fdichkspec(&sys, &rows, &opts).unwrap();
    let mut feasible = Vec::new();
    for (i, (c, a)) in cases.iter().zip(&chk).enumerate() {
        assert!(c["method"].as_str().unwrap().contains("both primes agree"));
        let lo = c["least_order"].as_u64().map(|x| x as usize);
        assert_eq!(a.least_order, lo, "row {:?}", rows[i]);
        if lo.is_some() {
            let degrees: Vec<usize> = c["degrees"]
                .as_array()
                .unwrap()
                .iter()
                .map(|x| x.as_u64().unwrap() as usize)
                .collect();
            assert_eq!(a.q, c["q"].as_u64().unwrap() as usize, "row {:?}", rows[i]);
            assert_eq!(a.degrees, degrees, "row {:?}", rows[i]);
            feasible.push(i);
        }
    }
    assert!(feasible.len() >= 10);
    // Two filters (orders 29 and 9): exactly that order, minimal, verified.
    for &i in &[feasible[0], *feasible.last().unwrap()] {
        let f = efdisyn(&sys, &rows[i..=i], &opts).remove(0).unwrap();
        let k = chk[i].least_order.unwrap();
        assert_eq!(f.order, k, "row {:?}", rows[i]);
        let v = verify(&sys, &f.q, &rows[i], k, &opts);
        assert!(v.passed(), "row {:?}: {:?}", rows[i], v.failures());
    }
}
