//! Robust tuning benchmarks: the EMA detection filter (`DetectTuned` of
//! `models/ema.ema`: the nominal and 20 seeded members of `RigidEnvelope`,
//! 100 frequencies, two cone programs) — the synthesis of the row with
//! and without the tuning phase, the members already linearized; and the
//! whole specification end to end (parse, lower and linearize every
//! member, synthesize, verify).

use criterion::{criterion_group, criterion_main, Criterion};
use fdic_compiler::fdi::synthesis::{efdisyn, efdisyn_tuned};
use fdic_compiler::fdi::tuning::TuningSet;
use std::collections::HashMap;
use std::hint::black_box;

const SRC: &str = include_str!("../models/ema.ema");

fn setup() -> (
    fdic_compiler::numerics::DescriptorSystem,
    fdic_compiler::fdi::FdiOptions,
    TuningSet,
) {
    let file = fdic_grammar::parse(SRC).expect("parses");
    let p = fdic_compiler::fdispec::lower_spec(&file, "DetectTuned").expect("spec");
    let mut m = fdic_compiler::lower(&file, &p.model).expect("lowers");
    let lin = fdic_compiler::linearize(&mut m, p.at.as_deref()).expect("linearizes");
    let sys = fdic_compiler::fdispec::synthesis_model(&p, &lin.system).expect("model");
    let plan = fdic_compiler::modelset::lower_modelset(&file, "RigidEnvelope", &m).expect("set");
    let members = plan
        .members
        .iter()
        .map(|mem| {
            let values: HashMap<String, f64> = mem.parameters.iter().cloned().collect();
            let mut mm = fdic_compiler::lower::lower_with_parameters(&file, &p.model, &[], &values)
                .expect("member lowers");
            let lin =
                fdic_compiler::linearize(&mut mm, p.at.as_deref()).expect("member linearizes");
            let g = fdic_compiler::fdispec::synthesis_model(&p, &lin.system).expect("member model");
            (mem.name.clone(), g)
        })
        .collect();
    let weights = sys
        .input_names
        .iter()
        .map(|n| match n.as_str() {
            "U" => 40.0,
            "M_L3" => 10.0,
            _ => 1.0,
        })
        .collect();
    let set = TuningSet {
        set: plan.name,
        members,
        range: None,
        frequencies: 100,
        weights,
        peaks: false,
        extra_order: 0,
    };
    (sys, p.options, set)
}

fn bench(c: &mut Criterion) {
    let (sys, opts, set) = setup();
    let row = vec![vec![true; 3]];
    let mut g = c.benchmark_group("tuning");
    g.sample_size(20);
    g.bench_function("ema detection row, untuned", |b| {
        b.iter(|| black_box(efdisyn(&sys, &row, &opts)))
    });
    g.bench_function(
        "ema detection row, tuned over 21 models x 100 frequencies",
        |b| {
            b.iter(|| {
                let f = efdisyn_tuned(&sys, &row, &opts, Some(&set));
                assert!(
                    f[0].as_ref()
                        .expect("synthesis")
                        .tuning
                        .as_ref()
                        .expect("tuned")
                        .applied
                );
                black_box(f)
            })
        },
    );
    g.bench_function("DetectTuned end to end (every member linearized)", |b| {
        b.iter(|| {
            let file = fdic_grammar::parse(SRC).expect("parses");
            black_box(
                fdic_compiler::pipeline::run(SRC, &file, "DetectTuned", Default::default())
                    .expect("runs"),
            )
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
