//! Criterion side of the SLICOT comparison: zeros and Kronecker structure of
//! the random descriptor systems written by `scripts/bench_zeros_vs_slicot.py`,
//! with rank decisions by SVD (the default) and by column-pivoted QR (as SLICOT).

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use fdic_compiler::numerics::pencil::system_zeros;
use fdic_compiler::numerics::{RankMethod, Tolerances};

mod bench_data;

fn zeros(c: &mut Criterion) {
    let systems = bench_data::systems();
    for (group, method) in [
        ("system_zeros", RankMethod::Svd),
        ("system_zeros_qr", RankMethod::ColumnPivotedQr),
    ] {
        let tol = Tolerances {
            rank: method,
            ..Tolerances::default()
        };
        let mut g = c.benchmark_group(group);
        g.sample_size(10);
        for (n, sys) in &systems {
            g.bench_with_input(BenchmarkId::from_parameter(n), sys, |b, s| {
                b.iter(|| system_zeros(s, &tol))
            });
        }
        g.finish();
    }
}

criterion_group!(benches, zeros);
criterion_main!(benches);
