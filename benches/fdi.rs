//! FDI analysis and synthesis benchmarks: the paper's specification end to
//! end in-process (parse, lower, linearize, achievable signatures, the
//! identity bank with poles at −10, verification), on the rigid third-order
//! model and on the full 9th-order model (velocity and current rows); the
//! identity bank of a fleet of 20 EMAs.

use criterion::{criterion_group, criterion_main, Criterion};
use fdic_compiler::fdi::genspec::fdigenspec;
use fdic_compiler::fdi::synthesis::efdisyn;
use fdic_compiler::fdi::verify::verify;
use fdic_compiler::fdi::FdiOptions;
use fdic_compiler::numerics::complex::C64;
use std::hint::black_box;

fn end_to_end(src: &str, model: &str, rows: usize, npoles: usize) -> usize {
    let file = fdic_grammar::parse(src).expect("parses");
    let mut m = fdic_compiler::lower(&file, model).expect("lowers");
    let sys = fdic_compiler::linearize(&mut m, Some("held"))
        .expect("linearizes")
        .system;
    let opts = FdiOptions {
        poles: vec![C64::real(-10.0); npoles],
        ..Default::default()
    };
    let achievable = fdigenspec(&sys, &opts).expect("analysis");
    let spec: Vec<Vec<bool>> = (0..rows)
        .map(|i| (0..3).map(|j| i == j).collect())
        .collect();
    let mut orders = achievable.len();
    for (i, f) in efdisyn(&sys, &spec, &opts).into_iter().enumerate() {
        let f = f.expect("synthesis");
        assert!(verify(&sys, &f.q, &spec[i], f.order, &opts).passed());
        orders += f.order;
    }
    orders
}

fn eight_fault_model() -> fdic_compiler::numerics::DescriptorSystem {
    let mut seed = 8u64;
    let mut rnd = move || {
        seed = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((seed >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
    };
    let (n, p) = (6, 8);
    let a = faer::Mat::from_fn(n, n, |i, j| rnd() - if i == j { 3.0 } else { 0.0 });
    let mut b = faer::Mat::<f64>::zeros(n, 2 + p);
    let mut d = faer::Mat::<f64>::zeros(p, 2 + p);
    for i in 0..n {
        b[(i, 0)] = rnd();
        b[(i, 1)] = rnd();
    }
    for i in 0..p {
        d[(i, 2 + i)] = 1.0;
    }
    let cm = faer::Mat::from_fn(p, n, |_, _| rnd());
    let mut s = fdic_compiler::numerics::DescriptorSystem::standard(a, b, cm, d);
    s.groups = fdic_compiler::numerics::InputGroups {
        controls: 1,
        disturbances: 1,
        faults: p,
        ..Default::default()
    };
    s
}

fn bench(c: &mut Criterion) {
    let ema =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/models/ema.ema")).unwrap();
    c.bench_function(
        "ema rigid: analyze + synthesize + verify (identity, poles -10)",
        |b| b.iter(|| end_to_end(black_box(&ema), "EmaRigid", 3, 3)),
    );
    // What a user runs: `fdic analyze models/ema.ema --spec Paper --format
    // json`, in-process (read, parse, lower, linearize, signatures,
    // feasibility, bank, verification, report).
    c.bench_function(
        "fdic analyze --spec Paper (in-process CLI, JSON report)",
        |b| {
            b.iter(|| {
                let args: Vec<String> = [
                    "fdic",
                    "analyze",
                    "models/ema.ema",
                    "--spec",
                    "Paper",
                    "--format",
                    "json",
                ]
                .iter()
                .map(|s| s.to_string())
                .collect();
                let (mut out, mut err) = (Vec::new(), Vec::new());
                assert_eq!(fdic::run(&args, &mut out, &mut err), 0);
                out.len()
            })
        },
    );
    // The library pipeline to generated code: specification -> verified
    // bank (1 kHz, ZOH) -> C sources.
    c.bench_function(
        "pipeline::run + FilterBank::build + C codegen (PaperDiscrete)",
        |b| {
            let file = fdic_grammar::parse(&ema).expect("parses");
            b.iter(|| {
                let o = fdic_compiler::pipeline::run(
                    &ema,
                    &file,
                    "PaperDiscrete",
                    fdic_compiler::pipeline::AnalyzeOptions::default(),
                )
                .expect("runs");
                let bank =
                    fdic_compiler::bank::FilterBank::build(&o, &ema, "bench").expect("verified");
                fdic_compiler::codegen::generate(
                    &bank,
                    fdic_compiler::codegen::Target::C,
                    Default::default(),
                )
                .expect("generates")
                .len()
            })
        },
    );
    // Stage by stage on the rigid model.
    let file = fdic_grammar::parse(&ema).unwrap();
    let mut m = fdic_compiler::lower(&file, "EmaRigid").unwrap();
    let sys = fdic_compiler::linearize(&mut m, Some("held"))
        .unwrap()
        .system;
    let opts = FdiOptions {
        poles: vec![C64::real(-10.0); 3],
        ..Default::default()
    };
    let spec: Vec<Vec<bool>> = (0..3).map(|i| (0..3).map(|j| i == j).collect()).collect();
    let mut st = c.benchmark_group("ema rigid stages");
    st.bench_function("parse + lower + linearize", |b| {
        b.iter(|| {
            let file = fdic_grammar::parse(black_box(&ema)).unwrap();
            let mut m = fdic_compiler::lower(&file, "EmaRigid").unwrap();
            fdic_compiler::linearize(&mut m, Some("held"))
                .unwrap()
                .system
                .order()
        })
    });
    st.bench_function("achievable signatures", |b| {
        b.iter(|| fdigenspec(black_box(&sys), &opts).unwrap().len())
    });
    st.bench_function("identity bank (efdisyn)", |b| {
        b.iter(|| efdisyn(black_box(&sys), &spec, &opts).len())
    });
    let bank: Vec<_> = efdisyn(&sys, &spec, &opts)
        .into_iter()
        .map(|f| f.unwrap())
        .collect();
    st.bench_function("verification of the bank", |b| {
        b.iter(|| {
            bank.iter()
                .enumerate()
                .filter(|(i, f)| verify(&sys, &f.q, &spec[*i], f.order, &opts).passed())
                .count()
        })
    });
    st.finish();
    // Achievable signatures of an 8-fault model: 6 states, 8 outputs each
    // with a sensor fault, one control, one disturbance (seeded data).
    let eight = eight_fault_model();
    let o8 = FdiOptions::default();
    let n8 = fdigenspec(&eight, &o8).unwrap().len();
    eprintln!("8-fault model: {n8} achievable signatures");
    c.bench_function("8-fault model: achievable signatures", |b| {
        b.iter(|| fdigenspec(black_box(&eight), &o8).unwrap().len())
    });
    // The same question at the size of the target: 32 states, 8
    // outputs, 8 faults (benches/models/random32_8faults.ema, generated by
    // scripts/gen_random_fdi_model.py).
    let src32 = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/benches/models/random32_8faults.ema"
    ))
    .unwrap();
    let file32 = fdic_grammar::parse(&src32).expect("parses");
    let mut m32 = fdic_compiler::lower(&file32, "Random32x8").expect("lowers");
    let sys32 = fdic_compiler::linearize(&mut m32, None)
        .expect("linearizes")
        .system;
    let n32 = fdigenspec(&sys32, &o8).unwrap().len();
    eprintln!("32-state 8-fault model: {n32} achievable signatures");
    let mut g32 = c.benchmark_group("32-state 8-fault model");
    g32.sample_size(10);
    g32.bench_function("achievable signatures", |b| {
        b.iter(|| fdigenspec(black_box(&sys32), &o8).unwrap().len())
    });
    g32.finish();
    // Issue 22's flight-size shape (scripts/gen_flight_size_model.py): 22
    // known inputs, 3 disturbances, 10 outputs, 8 actuator faults, strong
    // isolation at DC; the 22-state minimal model and the 32-state one with
    // its hidden modes (an integrator no input reaches among them).
    let mut gf = c.benchmark_group("flight-size model, strong at DC");
    gf.sample_size(10);
    for (file, spec) in [
        ("flight22.ema", "Flight22Strong"),
        ("flight32.ema", "Flight32Strong"),
    ] {
        let src = std::fs::read_to_string(format!(
            "{}/benches/models/{file}",
            env!("CARGO_MANIFEST_DIR")
        ))
        .unwrap();
        let parsed = fdic_grammar::parse(&src).expect("parses");
        gf.bench_function(format!("{spec}: 6-row bank, pipeline::run"), |b| {
            b.iter(|| {
                // (Cold: nothing memoized from the previous iteration.)
                fdic_compiler::fdi::synthesis::clear_memos();
                fdic_compiler::pipeline::run(
                    &src,
                    &parsed,
                    spec,
                    fdic_compiler::pipeline::AnalyzeOptions::default(),
                )
                .map(|o| o.report.bank.len())
                .unwrap_or(0)
            })
        });
    }
    // The bank over every achievable strong signature (20 rows) and the
    // achievable strong signatures alone.
    let src = std::fs::read_to_string(format!(
        "{}/benches/models/flight22.ema",
        env!("CARGO_MANIFEST_DIR")
    ))
    .unwrap();
    let parsed = fdic_grammar::parse(&src).expect("parses");
    gf.bench_function(
        "Flight22Achievable: bank over every achievable signature",
        |b| {
            b.iter(|| {
                fdic_compiler::fdi::synthesis::clear_memos();
                fdic_compiler::pipeline::run(
                    &src,
                    &parsed,
                    "Flight22Achievable",
                    fdic_compiler::pipeline::AnalyzeOptions::default(),
                )
                .map(|o| o.report.bank.len())
                .unwrap_or(0)
            })
        },
    );
    let mut m22 = fdic_compiler::lower(&parsed, "Flight22").expect("lowers");
    let sys22 = fdic_compiler::linearize(&mut m22, None)
        .expect("linearizes")
        .system;
    let strong = FdiOptions {
        sdeg: Some(-5.0),
        fd_freq: vec![0.0],
        ..Default::default()
    };
    gf.bench_function("Flight22: achievable strong signatures (fdigenspec)", |b| {
        b.iter(|| {
            fdic_compiler::fdi::synthesis::clear_memos();
            fdigenspec(black_box(&sys22), &strong).unwrap().len()
        })
    });
    gf.finish();
    let mut g = c.benchmark_group("ema full");
    g.sample_size(20);
    g.bench_function(
        "ema 9th order: analyze + velocity and current filters + verify",
        |b| b.iter(|| end_to_end(black_box(&ema), "EmaSynthesis", 2, 9)),
    );
    g.finish();
    fleet(c, &ema);
}

/// The identity bank of 20 EMAs monitored together (60 sensor faults, 180
/// dynamic states, 400 descriptor variables; the block structure is not given,
/// each row's problem is pruned exactly from the sparsity), stage by stage and
/// in total; and the same fleet coupled by a common load.
fn fleet(c: &mut Criterion, ema: &str) {
    use fdic_compiler::fdi::genspec::fdichkspec;
    let text = fdic::fleet::ema_fleet(ema, 20);
    let linearize = |text: &str| {
        let file = fdic_grammar::parse(text).unwrap();
        let mut m = fdic_compiler::lower(&file, "Fleet").unwrap();
        fdic_compiler::linearize(&mut m, None).unwrap().system
    };
    let sys = linearize(&text);
    let mf = sys.groups.faults;
    let opts = FdiOptions::default();
    let rows: Vec<Vec<bool>> = (0..mf).map(|i| (0..mf).map(|j| i == j).collect()).collect();
    let run = |sys: &fdic_compiler::numerics::DescriptorSystem| {
        let chk = fdichkspec(sys, &rows, &opts).unwrap();
        efdisyn(sys, &rows, &opts)
            .into_iter()
            .zip(&chk)
            .zip(&rows)
            .filter(|((f, c), row)| {
                f.as_ref()
                    .is_ok_and(|f| verify(sys, &f.q, row, c.least_order.unwrap(), &opts).passed())
            })
            .count()
    };
    assert_eq!(run(&sys), mf, "every fleet filter verifies");
    let mut g = c.benchmark_group("fleet of 20 EMAs");
    g.sample_size(10);
    g.bench_function(
        "everything (linearize, feasibility, bank, verification)",
        |b| b.iter(|| run(&linearize(black_box(&text)))),
    );
    // The same fleet with a common load on every drivetrain: one part.
    let coupled = fdic::fleet::ema_fleet_coupled(ema, 20);
    let csys = linearize(&coupled);
    assert_eq!(run(&csys), mf, "every coupled-fleet filter verifies");
    g.bench_function("coupled by a common load: everything", |b| {
        b.iter(|| run(&linearize(black_box(&coupled))))
    });
    g.bench_function("parse + lower + linearize", |b| {
        b.iter(|| linearize(black_box(&text)).order())
    });
    g.bench_function("feasibility (fdichkspec, 60 rows)", |b| {
        b.iter(|| fdichkspec(black_box(&sys), &rows, &opts).unwrap().len())
    });
    g.bench_function("bank (efdisyn, 60 rows)", |b| {
        b.iter(|| efdisyn(black_box(&sys), &rows, &opts).len())
    });
    let bank: Vec<_> = efdisyn(&sys, &rows, &opts)
        .into_iter()
        .map(|f| f.unwrap())
        .collect();
    g.bench_function("verification (60 filters)", |b| {
        b.iter(|| {
            bank.iter()
                .zip(&rows)
                .filter(|(f, row)| verify(&sys, &f.q, row, f.order, &opts).passed())
                .count()
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
