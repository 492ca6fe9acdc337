//! The benchmark systems shared with `scripts/bench_zeros_vs_slicot.py`.

use faer::Mat;
use fdic_compiler::numerics::DescriptorSystem;

fn mat(v: &serde_json::Value, r: usize, c: usize) -> Mat<f64> {
    Mat::from_fn(r, c, |i, j| v[i][j].as_f64().expect("number"))
}

/// `(n, system)` for every size in `$FDIC_BENCH_SIZES` (default 50,100,200,400)
/// whose file exists in `$FDIC_BENCH_DATA` (default `target/bench-data`).
pub fn systems() -> Vec<(usize, DescriptorSystem)> {
    let dir = std::env::var("FDIC_BENCH_DATA").unwrap_or_else(|_| "target/bench-data".to_string());
    let sizes = std::env::var("FDIC_BENCH_SIZES").unwrap_or_else(|_| "50,100,200,400".to_string());
    let mut out = Vec::new();
    for n in sizes
        .split(',')
        .filter_map(|s| s.trim().parse::<usize>().ok())
    {
        let path = format!("{dir}/zeros_n{n}.json");
        let Ok(text) = std::fs::read_to_string(&path) else {
            eprintln!("{path} missing: run scripts/bench_zeros_vs_slicot.py to generate it");
            continue;
        };
        let v: serde_json::Value = serde_json::from_str(&text).expect("valid benchmark file");
        let (m, p) = (
            v["m"].as_u64().unwrap() as usize,
            v["p"].as_u64().unwrap() as usize,
        );
        let mut sys = DescriptorSystem::standard(
            mat(&v["A"], n, n),
            mat(&v["B"], n, m),
            mat(&v["C"], p, n),
            mat(&v["D"], p, m),
        );
        sys.e = Some(mat(&v["E"], n, n));
        out.push((n, sys));
    }
    out
}
