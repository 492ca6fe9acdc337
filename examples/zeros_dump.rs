//! Reads the benchmark systems written by `scripts/bench_zeros_vs_slicot.py`
//! (`$FDIC_BENCH_DATA/zeros_n{N}.json`, sizes in `$FDIC_BENCH_SIZES`) and
//! prints fdic's zeros and Kronecker structure of each as JSON, for the
//! script's structure and backward-error comparison with SLICOT.

use fdic_compiler::numerics::pencil::system_zeros;
use fdic_compiler::numerics::Tolerances;

#[path = "../benches/bench_data.rs"]
mod bench_data;

fn main() {
    let mut out = Vec::new();
    for (n, sys) in bench_data::systems() {
        let z = system_zeros(&sys, &Tolerances::default());
        out.push(serde_json::json!({
            "n": n,
            "pencil_normal_rank": z.pencil.normal_rank,
            "right": z.right_indices,
            "left": z.left_indices,
            "infinite_divisors": z.pencil.infinite_divisors,
            "zeros": z.finite.iter().map(|c| [c.re, c.im]).collect::<Vec<_>>(),
        }));
    }
    println!("{}", serde_json::Value::Array(out));
}
