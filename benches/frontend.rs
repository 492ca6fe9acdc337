//! Front-end benchmarks: parse + lower + linearize of `models/ema.ema`, and of a
//! generated fleet of 20 EMAs (180 dynamic states, 400 descriptor states).

use criterion::{criterion_group, criterion_main, Criterion};
use std::hint::black_box;

fn pipeline(src: &str, model: &str) -> usize {
    let file = fdic_grammar::parse(src).expect("parses");
    let mut m = fdic_compiler::lower(&file, model).expect("lowers");
    let l = fdic_compiler::linearize(&mut m, None).expect("linearizes");
    l.system.order()
}

fn bench(c: &mut Criterion) {
    let ema =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/models/ema.ema")).unwrap();
    c.bench_function("ema: parse+lower+linearize EmaSynthesis", |b| {
        b.iter(|| pipeline(black_box(&ema), "EmaSynthesis"))
    });
    let fleet = fdic::fleet::ema_fleet(&ema, 20);
    let mut g = c.benchmark_group("fleet");
    g.sample_size(20);
    g.bench_function("20 EMAs: parse+lower+linearize", |b| {
        b.iter(|| pipeline(black_box(&fleet), "Fleet"))
    });
    g.finish();
    // The session: a specification's analysis on a new session (parse,
    // lower, linearize, analyze, synthesize, verify), and the same query
    // again (answered from the memo: the target is under 1% of the first).
    let mut g = c.benchmark_group("session");
    g.sample_size(10);
    g.bench_function("PaperFull: first analyze (new session)", |b| {
        b.iter(|| {
            fdic_compiler::fdi::synthesis::clear_memos();
            let mut s = fdic_compiler::session::Session::new();
            let id = s.add_source("ema.ema", &ema);
            let o = s
                .outcome(id, "PaperFull", Default::default())
                .expect("a source");
            fdic_compiler::session::answer(&o).map_or(0, |o| o.report.bank.len())
        })
    });
    let mut s = fdic_compiler::session::Session::new();
    let id = s.add_source("ema.ema", &ema);
    let _ = s.outcome(id, "PaperFull", Default::default());
    g.bench_function("PaperFull: second analyze (same session)", |b| {
        b.iter(|| {
            let o = s
                .outcome(id, black_box("PaperFull"), Default::default())
                .expect("a source");
            fdic_compiler::session::answer(&o).map_or(0, |o| o.report.bank.len())
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
