//! Helpers shared by the numerics tests: the stored SLICOT fixtures,
//! matching of eigenvalue multisets, seeded random FDI problems.

#![allow(dead_code)]

use faer::Mat;
use fdic_compiler::numerics::complex::C64;
use fdic_compiler::numerics::DescriptorSystem;
use serde_json::Value;

pub mod random_fdi;

/// The stored fixture file (`scripts/slicot_fixtures.py`).
pub fn fixtures() -> Value {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/fixtures/slicot_systems.json"
    );
    serde_json::from_str(&std::fs::read_to_string(path).expect("fixtures present"))
        .expect("valid JSON")
}

/// The entries of one section of the fixtures (`systems`, `norm_systems`).
pub fn section(name: &str) -> Vec<Value> {
    fixtures()[name]
        .as_array()
        .expect("fixture section")
        .clone()
}

fn mat(v: &Value, r: usize, c: usize) -> Mat<f64> {
    Mat::from_fn(r, c, |i, j| v[i][j].as_f64().expect("number"))
}

/// The descriptor system of a fixture entry (`E = I` stored as `None`; `ts` when present).
pub fn system(s: &Value) -> DescriptorSystem {
    let dim = |k: &str| s[k].as_u64().expect("dimension") as usize;
    let (n, m, p) = (dim("n"), dim("m"), dim("p"));
    let mut g = DescriptorSystem::standard(
        mat(&s["A"], n, n),
        mat(&s["B"], n, m),
        mat(&s["C"], p, n),
        mat(&s["D"], p, m),
    );
    let e = mat(&s["E"], n, n);
    if e != Mat::<f64>::identity(n, n) {
        g.e = Some(e);
    }
    g.ts = s.get("ts").and_then(Value::as_f64);
    g
}

/// Worst relative distance between two eigenvalue multisets matched greedily
/// (∞ when their sizes differ).
pub fn eig_distance(got: &[C64], want: &[C64]) -> f64 {
    if got.len() != want.len() {
        return f64::INFINITY;
    }
    let mut used = vec![false; got.len()];
    let mut worst = 0.0f64;
    for w in want {
        let (k, d) = got
            .iter()
            .enumerate()
            .filter(|(i, _)| !used[*i])
            .map(|(i, g)| (i, (*g - *w).abs()))
            .min_by(|x, y| x.1.total_cmp(&y.1))
            .expect("same length");
        used[k] = true;
        worst = worst.max(d / w.abs().max(1.0));
    }
    worst
}

/// A seeded generator of uniform numbers in [−1, 1) (Knuth's MMIX linear
/// congruential step, the top 53 bits): deterministic random test data.
pub fn uniform(mut seed: u64) -> impl FnMut() -> f64 {
    move || {
        seed = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((seed >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
    }
}
