//! Criterion side of the SLICOT comparison: zeros and Kronecker structure of
//! the random descriptor systems written by `scripts/bench_zeros_vs_slicot.py`.

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use fdic_compiler::numerics::pencil::system_zeros;
use fdic_compiler::numerics::Tolerances;

mod bench_data;

fn zeros(c: &mut Criterion) {
    let mut g = c.benchmark_group("system_zeros");
    g.sample_size(10);
    for (n, sys) in bench_data::systems() {
        g.bench_with_input(BenchmarkId::from_parameter(n), &sys, |b, s| {
            b.iter(|| system_zeros(s, &Tolerances::default()))
        });
    }
    g.finish();
}

criterion_group!(benches, zeros);
criterion_main!(benches);
