//! Generated code against the runtime's reference step: the C99 sources
//! (gcc, and clang when installed, with the strict warning set) and the
//! `no_std` Rust module (rustc), run on a recorded input trace; residuals
//! to 1e-12 of their size in double precision, decisions identical; the
//! float builds within a stated bound. Plus the EMA bank fed raw signals of
//! the plant at its operating point, sensor biases and their decisions,
//! NaN inputs, valgrind, and byte-identical regeneration.

use fdic_compiler::bank::FilterBank;
use fdic_compiler::codegen::names::{field_names, module_name, Lang};
use fdic_compiler::codegen::{generate, CodegenOptions, Target};
use fdic_compiler::pipeline::{run, AnalyzeOptions};
use fdic_runtime::{Monitor, StepOutput};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

const C_FLAGS: &[&str] = &[
    "-std=c99",
    "-pedantic",
    "-Wall",
    "-Wextra",
    "-Werror",
    "-Wconversion",
    "-Wdouble-promotion",
    "-Wshadow",
    "-O2",
    "-ffp-contract=off",
];

/// Double-precision agreement with the runtime, relative to the residual's
/// largest magnitude over the trace.
const DOUBLE_AGREEMENT: f64 = 1e-12;
/// Single precision: float rounding (6e-8) amplified by the filter's gain
/// and the accumulation over the trace; stated, not tuned per case.
const FLOAT_AGREEMENT: f64 = 1e-3;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn scratch(name: &str) -> PathBuf {
    let d = root().join("target").join("codegen-tests").join(name);
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn bank_of(src: &str, spec: &str) -> FilterBank {
    let file = fdic_grammar::parse(src).unwrap_or_else(|d| panic!("{spec}: {}", d.message));
    let o =
        run(src, &file, spec, AnalyzeOptions::default()).unwrap_or_else(|e| panic!("{spec}: {e}"));
    FilterBank::build(&o, src, "test").unwrap_or_else(|e| panic!("{spec}: {e}"))
}

/// A copy of specification `spec` of `src` named `<spec>Sampled`, with
/// `extra` statements added (a sample time, a discretization).
fn sampled_variant(src: &str, spec: &str, extra: &str) -> (String, String) {
    let file = fdic_grammar::parse(src).unwrap();
    let s = file.spec(spec).unwrap();
    let text = &src[s.span.start..s.span.end];
    let name = format!("{spec}Sampled");
    let body = text.replacen(&format!("fdi {spec} "), &format!("fdi {name} "), 1);
    let close = body.rfind('}').unwrap();
    let variant = format!("{}    {extra}\n}}\n", &body[..close]);
    (format!("{src}\n{variant}"), name)
}

/// A seeded trace around the operating point: every input moves by a
/// random walk of about 10% of its scale, with a NaN and an infinity
/// inside (the step must report them and keep its state).
fn trace(bank: &FilterBank, steps: usize, seed: u64) -> Vec<Vec<f64>> {
    let mut state = seed;
    let mut next = move || {
        state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((state >> 11) as f64) / ((1u64 << 53) as f64) - 0.5
    };
    let m = bank.inputs().len();
    let mut w: Vec<f64> = bank.inputs().iter().map(|i| i.offset).collect();
    (0..steps)
        .map(|k| {
            for (j, i) in bank.inputs().iter().enumerate() {
                let amp = 0.1 * (1.0 + i.offset.abs());
                w[j] = i.offset + 0.9 * (w[j] - i.offset) + amp * next();
            }
            let mut row = w.clone();
            if k == steps / 2 {
                row[0] = f64::NAN;
            }
            if k == steps / 2 + 1 {
                row[m - 1] = f64::INFINITY;
            }
            row
        })
        .collect()
}

fn reference(bank: &FilterBank, tr: &[Vec<f64>]) -> Vec<StepOutput> {
    let mut m = Monitor::new(bank).unwrap();
    tr.iter().map(|w| m.step(w)).collect()
}

/// One step's outputs as the harnesses print them.
#[derive(Debug, Clone, PartialEq)]
struct Printed {
    r: Vec<f64>,
    theta: Vec<f64>,
    fired: Vec<bool>,
    fault: i32,
    status: i32,
}

fn parse_output(text: &str, nres: usize) -> Vec<Printed> {
    text.lines()
        .map(|l| {
            let v: Vec<&str> = l.split_whitespace().collect();
            assert_eq!(v.len(), 3 * nres + 2, "line `{l}`");
            let num = |s: &str| s.parse::<f64>().unwrap();
            Printed {
                r: v[..nres].iter().map(|s| num(s)).collect(),
                theta: v[nres..2 * nres].iter().map(|s| num(s)).collect(),
                fired: v[2 * nres..3 * nres].iter().map(|s| *s == "1").collect(),
                fault: v[3 * nres].parse().unwrap(),
                status: v[3 * nres + 1].parse().unwrap(),
            }
        })
        .collect()
}

fn trace_text(tr: &[Vec<f64>]) -> String {
    tr.iter()
        .map(|w| {
            w.iter()
                .map(|x| {
                    if x.is_nan() {
                        "nan".to_string()
                    } else if x.is_infinite() {
                        if *x > 0.0 { "inf" } else { "-inf" }.to_string()
                    } else {
                        format!("{x:e}")
                    }
                })
                .collect::<Vec<_>>()
                .join(" ")
        })
        .collect::<Vec<_>>()
        .join("\n")
        + "\n"
}

/// Compare a harness's outputs with the runtime's.
fn compare(what: &str, got: &[Printed], want: &[StepOutput], tol: f64, exact_decisions: bool) {
    assert_eq!(got.len(), want.len(), "{what}: one line per step");
    let nres = want[0].residuals.len();
    let size: Vec<f64> = (0..nres)
        .map(|i| {
            want.iter()
                .map(|o| o.residuals[i].abs())
                .fold(0.0, f64::max)
                .max(1e-300)
        })
        .collect();
    for (k, (g, w)) in got.iter().zip(want).enumerate() {
        assert_eq!(g.status, w.status.code(), "{what}: status at step {k}");
        for (i, s) in size.iter().enumerate() {
            let e = (g.r[i] - w.residuals[i]).abs() / s;
            assert!(
                e <= tol,
                "{what}: residual {i} at step {k}: {} vs {} (relative {e:.2e} > {tol:.0e})",
                g.r[i],
                w.residuals[i]
            );
        }
        if exact_decisions {
            assert_eq!(g.fired, w.fired, "{what}: fired at step {k}");
            assert_eq!(g.fault, w.decision.code(), "{what}: decision at step {k}");
        }
    }
}

/// The C harness: reads the trace on stdin, prints every step.
fn c_harness(bank: &FilterBank, prefix: &str) -> String {
    let names: Vec<String> = bank.inputs().iter().map(|i| i.name.clone()).collect();
    let fields = field_names(&names, Lang::C, prefix);
    let p = prefix.to_ascii_uppercase();
    let mut s = format!(
        "#include <stdio.h>\n#include <stdlib.h>\n#include \"{prefix}.h\"\nint main(int argc, char **argv) {{\n    {prefix}_state_t st;\n    {prefix}_input_t in;\n    {prefix}_output_t out;\n    char tok[64];\n    unsigned i;\n    int settle = argc > 1;\n    (void)argv;\n    {prefix}_init(&st);\n    for (;;) {{\n"
    );
    for f in &fields {
        s.push_str(&format!(
            "        if (scanf(\"%63s\", tok) != 1) {{ return 0; }}\n        in.{f} = ({prefix}_real_t)strtod(tok, NULL);\n"
        ));
    }
    s.push_str(&format!(
        "        if (settle) {{ {prefix}_settle(&st, &in); settle = 0; }}\n        {prefix}_step(&st, &in, &out);\n        for (i = 0u; i < {p}_N_RESIDUALS; ++i) {{ printf(\"%.17g \", (double)out.r[i]); }}\n        for (i = 0u; i < {p}_N_RESIDUALS; ++i) {{ printf(\"%.17g \", (double)out.theta[i]); }}\n        for (i = 0u; i < {p}_N_RESIDUALS; ++i) {{ printf(\"%d \", out.fired[i]); }}\n        printf(\"%d %d\\n\", out.fault, out.status);\n    }}\n}}\n"
    ));
    s
}

fn rust_harness(bank: &FilterBank, module: &str) -> String {
    let names: Vec<String> = bank.inputs().iter().map(|i| i.name.clone()).collect();
    let fields = field_names(&names, Lang::Rust, module);
    let mut s = format!(
        "mod {module};\nuse std::io::Read;\nfn main() {{\n    let mut text = String::new();\n    std::io::stdin().read_to_string(&mut text).unwrap();\n    let v: Vec<f64> = text.split_whitespace().map(|t| t.parse::<f64>().unwrap()).collect();\n    let mut st = {module}::init();\n    let mut settle = std::env::args().count() > 1;\n    for w in v.chunks({}) {{\n        let input = {module}::Input {{\n",
        fields.len()
    );
    for (k, f) in fields.iter().enumerate() {
        s.push_str(&format!("            {f}: w[{k}] as {module}::Real,\n"));
    }
    s.push_str(&format!(
        "        }};\n        if settle {{ {module}::settle(&mut st, &input); settle = false; }}\n        let o = {module}::step(&mut st, &input);\n        let mut line = String::new();\n        for x in o.r.iter() {{ line.push_str(&format!(\"{{:e}} \", *x as f64)); }}\n        for x in o.theta.iter() {{ line.push_str(&format!(\"{{:e}} \", *x as f64)); }}\n        for x in o.fired.iter() {{ line.push_str(if *x {{ \"1 \" }} else {{ \"0 \" }}); }}\n        println!(\"{{}}{{}} {{}}\", line, o.fault, o.status);\n    }}\n}}\n"
    ));
    s
}

fn write_files(dir: &Path, bank: &FilterBank, target: Target, float: bool) -> String {
    let files = generate(
        bank,
        target,
        CodegenOptions {
            float,
            si_inputs: false,
        },
    )
    .unwrap();
    for f in &files {
        std::fs::write(dir.join(&f.name), &f.text).unwrap();
    }
    files[0].name.rsplit_once('.').unwrap().0.to_string()
}

fn run_with_input(exe: &Path, input: &str, wrapper: &[&str]) -> String {
    run_with_args(exe, input, wrapper, &[])
}

/// [`run_with_input`] with arguments for the harness (`settle`: start the
/// bank settled on the first sample).
fn run_with_args(exe: &Path, input: &str, wrapper: &[&str], args: &[&str]) -> String {
    let mut cmd = if wrapper.is_empty() {
        Command::new(exe)
    } else {
        let mut c = Command::new(wrapper[0]);
        c.args(&wrapper[1..]).arg(exe);
        c
    };
    let mut child = cmd
        .args(args)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    use std::io::Write;
    child
        .stdin
        .take()
        .unwrap()
        .write_all(input.as_bytes())
        .unwrap();
    let out = child.wait_with_output().unwrap();
    assert!(
        out.status.success(),
        "{} failed: {}",
        exe.display(),
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).unwrap()
}

fn c_compilers() -> Vec<&'static str> {
    let mut v = vec!["gcc"];
    if Command::new("clang").arg("--version").output().is_ok() {
        v.push("clang");
    }
    v
}

/// The generated C and the harness built with `cc` and the strict flags
/// (plus `extra`, e.g. `-D<P>_USE_FLOAT` or `-g`): the executable.
fn build_c(dir: &Path, bank: &FilterBank, cc: &str, name: &str, extra: &[String]) -> PathBuf {
    let prefix = write_files(dir, bank, Target::C, false);
    std::fs::write(dir.join("main.c"), c_harness(bank, &prefix)).unwrap();
    let exe = dir.join(name);
    let out = Command::new(cc)
        .args(C_FLAGS)
        .args(extra)
        .arg(dir.join(format!("{prefix}.c")))
        .arg(dir.join("main.c"))
        .arg("-o")
        .arg(&exe)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{cc} rejected the generated C of `{}`:\n{}",
        bank.name(),
        String::from_utf8_lossy(&out.stderr)
    );
    exe
}

/// Build the C sources with `cc` (double, or float with `-D<P>_USE_FLOAT`), run the trace.
fn run_c(dir: &Path, bank: &FilterBank, cc: &str, float: bool, tr: &[Vec<f64>]) -> Vec<Printed> {
    let prefix = module_name(bank.name()).to_ascii_uppercase();
    let extra: Vec<String> = if float {
        vec![format!("-D{prefix}_USE_FLOAT")]
    } else {
        Vec::new()
    };
    let exe = build_c(
        dir,
        bank,
        cc,
        &format!("{cc}{}", if float { "_float" } else { "" }),
        &extra,
    );
    parse_output(
        &run_with_input(&exe, &trace_text(tr), &[]),
        bank.residuals().len(),
    )
}

fn run_rust(dir: &Path, bank: &FilterBank, float: bool, tr: &[Vec<f64>]) -> Vec<Printed> {
    let module = write_files(dir, bank, Target::Rust, float);
    std::fs::write(dir.join("main.rs"), rust_harness(bank, &module)).unwrap();
    let exe = dir.join(if float { "rs_float" } else { "rs" });
    let out = Command::new("rustc")
        .args(["--edition", "2021", "-O", "-D", "warnings", "-o"])
        .arg(&exe)
        .arg(dir.join("main.rs"))
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "rustc rejected the generated Rust of `{}`:\n{}",
        bank.name(),
        String::from_utf8_lossy(&out.stderr)
    );
    // The module alone in a `no_std` library: it needs nothing but `core`.
    std::fs::write(
        dir.join("lib.rs"),
        format!("#![no_std]\npub mod {module};\n"),
    )
    .unwrap();
    let lib = Command::new("rustc")
        .args([
            "--edition",
            "2021",
            "--crate-type",
            "rlib",
            "-D",
            "warnings",
            "-o",
        ])
        .arg(dir.join("libbank.rlib"))
        .arg(dir.join("lib.rs"))
        .output()
        .unwrap();
    assert!(
        lib.status.success(),
        "the generated Rust is not no_std:\n{}",
        String::from_utf8_lossy(&lib.stderr)
    );
    parse_output(
        &run_with_input(&exe, &trace_text(tr), &[]),
        bank.residuals().len(),
    )
}

fn check_bank(name: &str, bank: &FilterBank) {
    let tr = trace(bank, 400, 7);
    let want = reference(bank, &tr);
    let dir = scratch(name);
    for cc in c_compilers() {
        let got = run_c(&dir, bank, cc, false, &tr);
        compare(
            &format!("{name} ({cc})"),
            &got,
            &want,
            DOUBLE_AGREEMENT,
            true,
        );
        let got = run_c(&dir, bank, cc, true, &tr);
        compare(
            &format!("{name} ({cc}, float)"),
            &got,
            &want,
            FLOAT_AGREEMENT,
            false,
        );
    }
    let got = run_rust(&dir, bank, false, &tr);
    compare(
        &format!("{name} (rust)"),
        &got,
        &want,
        DOUBLE_AGREEMENT,
        true,
    );
    let got = run_rust(&dir, bank, true, &tr);
    compare(
        &format!("{name} (rust, float)"),
        &got,
        &want,
        FLOAT_AGREEMENT,
        false,
    );
}

/// One start everywhere: on a steady log away from the operating point,
/// the generated C and Rust started with `settle` on the first sample give
/// the residuals and decisions of the runtime started settled (as
/// `simulate`, `replay` and `validate` start a bank), to rounding; started
/// at rest (`init`), the C bank shows the start-up transient the runtime
/// never sees.
#[test]
fn settled_start_matches_the_runtime() {
    let src = std::fs::read_to_string(root().join("models/ema.ema")).unwrap();
    let bank = bank_of(&src, "PaperDiscrete");
    let steady: Vec<f64> = bank
        .inputs()
        .iter()
        .enumerate()
        .map(|(j, i)| {
            i.offset + 0.05 * (1.0 + i.offset.abs()) * if j % 2 == 0 { 1.0 } else { -0.7 }
        })
        .collect();
    let tr: Vec<Vec<f64>> = vec![steady.clone(); 60];
    let mut mon = Monitor::new(&bank).unwrap();
    assert!(mon.settle(&steady), "the EMA bank has a steady state");
    let want: Vec<StepOutput> = tr.iter().map(|w| mon.step(w)).collect();
    let nres = bank.residuals().len();
    let dir = scratch("settle");
    let exe = build_c(&dir, &bank, "gcc", "settle_c", &[]);
    let at_rest = parse_output(&run_with_input(&exe, &trace_text(&tr), &[]), nres);
    // The scale: the transient of a bank started at rest.
    let scale = at_rest
        .iter()
        .flat_map(|p| p.r.iter().map(|x| x.abs()))
        .chain(
            want.iter()
                .flat_map(|o| o.residuals.iter().map(|x| x.abs())),
        )
        .fold(0.0, f64::max);
    assert!(scale > 0.0);
    let agree = |what: &str, got: &[Printed]| {
        assert_eq!(got.len(), want.len());
        for (k, (g, w)) in got.iter().zip(&want).enumerate() {
            for i in 0..nres {
                let e = (g.r[i] - w.residuals[i]).abs();
                assert!(
                    e <= 1e-9 * scale,
                    "{what}: residual {i} at step {k}: {} vs the runtime's {} (scale {scale:e})",
                    g.r[i],
                    w.residuals[i]
                );
            }
            assert_eq!(g.fired, w.fired, "{what}: fired at step {k}");
            assert_eq!(g.fault, w.decision.code(), "{what}: decision at step {k}");
        }
    };
    agree(
        "C settled",
        &parse_output(
            &run_with_args(&exe, &trace_text(&tr), &[], &["settle"]),
            nres,
        ),
    );
    // Started at rest, the first sample differs by C·K·v.
    let first = (0..nres)
        .map(|i| (at_rest[0].r[i] - want[0].residuals[i]).abs())
        .fold(0.0, f64::max);
    assert!(
        first > 1e-3 * scale,
        "a bank started at rest has a start-up transient ({first:e} of {scale:e})"
    );
    // The Rust module.
    let module = write_files(&dir, &bank, Target::Rust, false);
    std::fs::write(dir.join("main.rs"), rust_harness(&bank, &module)).unwrap();
    let rexe = dir.join("settle_rs");
    let out = Command::new("rustc")
        .args(["--edition", "2021", "-O", "-D", "warnings", "-o"])
        .arg(&rexe)
        .arg(dir.join("main.rs"))
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    agree(
        "Rust settled",
        &parse_output(
            &run_with_args(&rexe, &trace_text(&tr), &[], &["settle"]),
            nres,
        ),
    );
}

#[test]
fn ema_bank_c_and_rust_match_the_runtime() {
    let src = std::fs::read_to_string(root().join("models/ema.ema")).unwrap();
    check_bank("ema_paper_discrete", &bank_of(&src, "PaperDiscrete"));
}

/// Every specification in `models/` with filters, sampled at 1 ms (ZOH and
/// Tustin alternately), compiled and run.
#[test]
fn every_model_specification_compiles_and_matches() {
    let mut files: Vec<PathBuf> = vec![root().join("models/ema.ema")];
    let mut ex: Vec<PathBuf> = std::fs::read_dir(root().join("models/examples"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "ema"))
        .collect();
    ex.sort();
    files.extend(ex);
    let mut compiled = 0;
    let mut skipped = Vec::new();
    for path in files {
        let src = std::fs::read_to_string(&path).unwrap();
        let file = fdic_grammar::parse(&src).unwrap();
        for (k, spec) in file.specs.iter().enumerate() {
            let name = spec.name.name.clone();
            let has_time = src[spec.span.start..spec.span.end].contains("sample_time");
            let extra = if has_time {
                String::new()
            } else if k % 2 == 0 {
                "sample_time 1 [ms]; discretize zoh;".to_string()
            } else {
                "sample_time 1 [ms]; discretize tustin;".to_string()
            };
            let (text, variant) = sampled_variant(&src, &name, &extra);
            let file2 = fdic_grammar::parse(&text).unwrap();
            let o = match run(&text, &file2, &variant, AnalyzeOptions::default()) {
                Ok(o) => o,
                Err(e) => {
                    skipped.push(format!("{name}: {e}"));
                    continue;
                }
            };
            match FilterBank::build(&o, &text, "test") {
                Ok(bank) => {
                    for r in bank.residuals() {
                        if let Some(e) = &r.discretization_error {
                            // DC is kept exactly up to rounding: the rounding of
                            // evaluating Q_d(1) = C_d (I − A_d)⁻¹ B_d + D_d grows with
                            // the realization's conditioning (1.6e-12 and 1.7e-12
                            // measured on the order-4/5 matching filters; the filters
                            // are sampled in balanced coordinates, so the order-10 ones
                            // of Ex. 5.16 stay within it too); a method that moved DC
                            // would be off by the discretization error.
                            assert!(
                                e.dc <= 1e-10,
                                "{name} {}: DC gains differ by {:.2e}",
                                r.name,
                                e.dc
                            );
                            assert!(
                                e.measured <= e.bound * (1.0 + 1e-9) + 1e-14,
                                "{name} {}: error {:.3e} above the method's bound {:.3e} below a tenth of Nyquist",
                                r.name,
                                e.measured,
                                e.bound
                            );
                        }
                    }
                    let stem = path.file_stem().unwrap().to_string_lossy().to_string();
                    check_bank(&format!("{stem}_{name}"), &bank);
                    compiled += 1;
                }
                // Specifications with rows that have no filter (by design:
                // infeasible rows, `signature check`) have no bank.
                Err(e) => skipped.push(format!("{name}: {e}")),
            }
        }
    }
    eprintln!("{compiled} banks compiled and matched; skipped: {skipped:#?}");
    assert!(
        compiled >= 12,
        "only {compiled} banks compiled; skipped: {skipped:#?}"
    );
}

/// The EMA bank at `held`, fed the raw signals of the linear plant at that
/// point (not deviations): zero residuals; a bias on each sensor: its own
/// residual alone responds and the decision names the fault.
#[test]
fn ema_bank_on_raw_signals_isolates_each_sensor_bias() {
    let src = std::fs::read_to_string(root().join("models/ema.ema")).unwrap();
    let bank = bank_of(&src, "PaperDiscrete");
    let raw: Vec<f64> = bank.inputs().iter().map(|i| i.offset).collect();
    assert!(
        bank.inputs()
            .iter()
            .any(|i| i.name == "y_I" && (i.offset - 25.0).abs() < 1e-9),
        "the operating point's current is 25 A: {:?}",
        bank.inputs()
    );
    let mut m = Monitor::new(&bank).unwrap();
    for _ in 0..200 {
        let o = m.step(&raw);
        for r in &o.residuals {
            assert!(r.abs() <= 1e-12, "fault-free residual {r}");
        }
        assert_eq!(o.decision, fdic_runtime::Decision::NoFault);
    }
    // The paper's biases: 25 rad/s, 6 A, 2 mm.
    for (sensor, bias, fault) in [
        ("y_w", 25.0, "f_w"),
        ("y_I", 6.0, "f_I"),
        ("y_x", 0.002, "f_x"),
    ] {
        let k = bank.inputs().iter().position(|i| i.name == sensor).unwrap();
        let j = bank.faults().iter().position(|f| f == fault).unwrap();
        let own = bank
            .residuals()
            .iter()
            .position(|r| r.signature[j])
            .unwrap();
        let mut m = Monitor::new(&bank).unwrap();
        let mut w = raw.clone();
        w[k] += bias;
        let mut last = None;
        for _ in 0..3000 {
            let o = m.step(&w);
            for (i, r) in o.residuals.iter().enumerate() {
                if i != own {
                    assert!(r.abs() <= 1e-12, "{sensor} bias moved residual {i}: {r}");
                }
            }
            last = Some(o);
        }
        let o = last.unwrap();
        assert!(
            (o.residuals[own].abs() - bias).abs() <= 1e-6 * bias,
            "{sensor}: residual {} for a bias of {bias} (unit DC gain)",
            o.residuals[own]
        );
        assert_eq!(o.decision, fdic_runtime::Decision::Fault(j), "{sensor}");
    }
}

/// `design discrete`: filters designed on the ZOH-sampled plant decouple
/// the sampled plant exactly: simulated with random known inputs and
/// disturbances from the operating point, fed raw, the residuals stay at
/// rounding level (1e-12 of the signals).
#[test]
fn discrete_design_decouples_the_sampled_plant() {
    let src = std::fs::read_to_string(root().join("models/ema.ema")).unwrap();
    let (text, name) = sampled_variant(&src, "Paper", "sample_time 1 [ms]; design discrete;");
    // Poles of the z-plane in a discrete design.
    let text = {
        let at = text.rfind("poles -10, -10, -10;").unwrap();
        format!(
            "{}poles 0.99, 0.99, 0.99;{}",
            &text[..at],
            &text[at + "poles -10, -10, -10;".len()..]
        )
    };
    let bank = bank_of(&text, &name);
    let plant = bank.plant();
    assert!(plant.ts.is_some(), "the plant was sampled");
    let sp = fdic_compiler::numerics::gss2ss(&plant, &Default::default()).unwrap();
    let n = sp.order();
    let [u, d, _, _, _] = fdic_compiler::fdi::group_ranges(&plant.groups);
    let mut x = vec![0.0; n];
    let mut monitor = Monitor::new(&bank).unwrap();
    let mut seed = 11u64;
    let mut rnd = move || {
        seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1);
        ((seed >> 11) as f64) / ((1u64 << 53) as f64) - 0.5
    };
    let mut peak = 0.0f64;
    let mut worst = 0.0f64;
    for _ in 0..2000 {
        let mut v = vec![0.0; sp.ninputs()];
        for j in u.clone() {
            v[j] = 2.0 * rnd();
        }
        for j in d.clone() {
            v[j] = 50.0 * rnd();
        }
        let y: Vec<f64> = (0..sp.noutputs())
            .map(|i| {
                (0..n).map(|k| sp.c[(i, k)] * x[k]).sum::<f64>()
                    + (0..v.len()).map(|k| sp.d[(i, k)] * v[k]).sum::<f64>()
            })
            .collect();
        // Raw signals: the operating point plus the deviations, declared units.
        let mut w = Vec::new();
        for (k, bi) in bank.inputs().iter().enumerate() {
            let dev = if k < y.len() {
                y[k]
            } else {
                v[u.start + k - y.len()]
            };
            w.push(bi.offset + dev / bi.scale);
            peak = peak.max(dev.abs());
        }
        let o = monitor.step(&w);
        for r in &o.residuals {
            worst = worst.max(r.abs());
        }
        let xn: Vec<f64> = (0..n)
            .map(|i| {
                (0..n).map(|k| sp.a[(i, k)] * x[k]).sum::<f64>()
                    + (0..v.len()).map(|k| sp.b[(i, k)] * v[k]).sum::<f64>()
            })
            .collect();
        x = xn;
    }
    eprintln!("discrete design: residuals {worst:.3e} for signals of {peak:.3e}");
    assert!(
        worst <= 1e-12 * peak.max(1.0),
        "residuals {worst:.3e} for signals of {peak:.3e}"
    );
}

#[test]
fn bank_file_round_trip_gives_identical_sources() {
    let src = std::fs::read_to_string(root().join("models/ema.ema")).unwrap();
    let bank = bank_of(&src, "PaperDiscrete");
    let again = FilterBank::from_json(&bank.to_json()).unwrap();
    for t in [Target::C, Target::Rust] {
        let a = generate(&bank, t, CodegenOptions::default()).unwrap();
        let b = generate(&again, t, CodegenOptions::default()).unwrap();
        assert_eq!(a, b, "round trip through fdic.bank/3");
    }
    // A tampered bank is refused by re-verification.
    let mut v: serde_json::Value = serde_json::from_str(&bank.to_json()).unwrap();
    let d = &mut v["residuals"][0]["filter"]["D"][0];
    let k = d.as_array().unwrap().len() - 1;
    d[k] = serde_json::json!(d[k].as_f64().unwrap() + 0.5);
    let e = FilterBank::from_json(&v.to_string()).unwrap_err();
    assert!(e.to_string().contains("r1"), "{e}");
}

#[test]
fn generated_c_is_clean_under_valgrind() {
    if Command::new("valgrind").arg("--version").output().is_err() {
        eprintln!("valgrind not installed; skipped");
        return;
    }
    let src = std::fs::read_to_string(root().join("models/ema.ema")).unwrap();
    let bank = bank_of(&src, "PaperDiscrete");
    let dir = scratch("valgrind");
    let exe = build_c(&dir, &bank, "gcc", "vg", &["-g".to_string()]);
    let tr = trace(&bank, 200, 3);
    let text = run_with_input(
        &exe,
        &trace_text(&tr),
        &["valgrind", "--error-exitcode=9", "--leak-check=full", "-q"],
    );
    let got = parse_output(&text, bank.residuals().len());
    compare(
        "valgrind",
        &got,
        &reference(&bank, &tr),
        DOUBLE_AGREEMENT,
        true,
    );
}

#[test]
fn nan_and_infinite_inputs_leave_the_state_alone() {
    let src = std::fs::read_to_string(root().join("models/ema.ema")).unwrap();
    let bank = bank_of(&src, "PaperDiscrete");
    let tr = trace(&bank, 50, 5);
    let mut with_bad = Monitor::new(&bank).unwrap();
    let mut clean = Monitor::new(&bank).unwrap();
    for (k, w) in tr.iter().enumerate() {
        let o = with_bad.step(w);
        if w.iter().any(|x| !x.is_finite()) {
            assert_eq!(
                o.status,
                fdic_runtime::StepStatus::NonFiniteInput,
                "step {k}"
            );
            continue;
        }
        let c = clean.step(w);
        assert_eq!(o, c, "step {k}: a rejected sample changed the state");
    }
}

#[test]
fn same_inputs_give_byte_identical_sources() {
    let src = std::fs::read_to_string(root().join("models/ema.ema")).unwrap();
    let a = bank_of(&src, "PaperDiscrete");
    let b = bank_of(&src, "PaperDiscrete");
    for t in [Target::C, Target::Rust] {
        assert_eq!(
            generate(&a, t, CodegenOptions::default()).unwrap(),
            generate(&b, t, CodegenOptions::default()).unwrap()
        );
    }
    let text: String = generate(&a, Target::C, CodegenOptions::default())
        .unwrap()
        .iter()
        .map(|f| f.text.clone())
        .collect();
    assert!(text.contains(&a.provenance().source_hash));
    assert!(!text.contains("2026"), "no timestamp in generated code");
}

/// Tustin with prewarping is exact at the prewarp frequency:
/// `Q_d(e^{jω_p T}) = Q(jω_p)`; without prewarping it is exact at the
/// warped frequency `(2/T) tan(ωT/2)`.
#[test]
fn tustin_prewarp_is_exact_at_its_frequency() {
    use fdic_compiler::numerics::complex::C64;
    let src = std::fs::read_to_string(root().join("models/ema.ema")).unwrap();
    let wp = 2.0 * std::f64::consts::PI * 50.0;
    for (extra, at) in [
        (
            "sample_time 1 [ms]; discretize tustin prewarp 50 [Hz];",
            None,
        ),
        ("sample_time 1 [ms]; discretize tustin;", Some(300.0)),
    ] {
        let (text, name) = sampled_variant(&src, "Paper", extra);
        let bank = bank_of(&text, &name);
        let names = bank.input_names();
        let ts = bank.sample_time().unwrap();
        for r in bank.residuals() {
            let q = r.continuous.as_ref().unwrap().to_system(&names).unwrap();
            let qd = r.filter.to_system(&names).unwrap();
            let (w_d, w_c) = match at {
                None => (wp, wp),
                Some(w) => (w, (2.0 / ts) * (w * ts / 2.0).tan()),
            };
            let gd = qd
                .eval(C64::new((w_d * ts).cos(), (w_d * ts).sin()))
                .unwrap();
            let gc = q.eval(C64::new(0.0, w_c)).unwrap();
            let scale = gc[0].iter().map(|z| z.abs()).fold(0.0, f64::max);
            for (a, b) in gd[0].iter().zip(&gc[0]) {
                assert!(
                    (*a - *b).abs() <= 1e-10 * scale,
                    "{extra} {}: {a:?} vs {b:?}",
                    r.name
                );
            }
        }
    }
}

mod common;

fn listing(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().to_string())
        .collect();
    v.sort();
    v
}

#[test]
fn compile_cli_writes_every_source_or_nothing() {
    let dir = scratch("cli_ok");
    let d = dir.to_str().unwrap();
    let (code, out, err) = common::run(&[
        "compile",
        "models/ema.ema",
        "--spec",
        "PaperDiscrete",
        "--target",
        "c",
        "--out",
        d,
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(
        out.contains("3 residual(s)") && out.contains("wrote"),
        "{out}"
    );
    assert_eq!(listing(&dir), ["paper_discrete.c", "paper_discrete.h"]);

    // A continuous bank: refused with the fix, the folder untouched.
    let keep = scratch("cli_continuous");
    std::fs::write(keep.join("old.c"), "old").unwrap();
    let (code, _, err) = common::run(&[
        "compile",
        "models/ema.ema",
        "--spec",
        "Paper",
        "--target",
        "c",
        "--out",
        keep.to_str().unwrap(),
    ]);
    assert_eq!(code, 1, "{err}");
    assert!(err.contains("sample_time"), "{err}");
    assert_eq!(listing(&keep), ["old.c"]);

    // A row without a filter: no bank, nothing written.
    let model = keep.join("infeasible.ema");
    std::fs::write(
        &model,
        "transfer T (s) \"fault and disturbance on one channel\" {\n    input d : disturbance;\n    input f : fault;\n    output y;\n    G = [1/(s+1), 1/(s+1)];\n}\nfdi S for T \"cannot tell f from d\" {\n    signature [1];\n    sample_time 1 [ms];\n}\n",
    )
    .unwrap();
    let (code, _, err) = common::run(&[
        "compile",
        model.to_str().unwrap(),
        "--spec",
        "S",
        "--target",
        "rust",
        "--out",
        keep.to_str().unwrap(),
    ]);
    assert_eq!(code, 1, "{err}");
    assert!(err.contains("not every row has a verified filter"), "{err}");
    assert_eq!(listing(&keep), ["infeasible.ema", "old.c"]);

    // Usage: neither a specification nor a bank.
    let (code, _, err) = common::run(&["compile", "--target", "c", "--out", d]);
    assert_eq!(code, 2, "{err}");
}

#[test]
fn compile_cli_from_a_bank_file_gives_the_same_sources() {
    let syn = scratch("cli_bank_syn");
    let (code, out, err) = common::run(&[
        "synthesize",
        "models/ema.ema",
        "--spec",
        "PaperDiscrete",
        "--out",
        syn.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("PaperDiscrete.bank.json"), "{out}");
    let direct = scratch("cli_bank_direct");
    let loaded = scratch("cli_bank_loaded");
    for t in ["c", "rust"] {
        let (code, _, err) = common::run(&[
            "compile",
            "models/ema.ema",
            "--spec",
            "PaperDiscrete",
            "--target",
            t,
            "--out",
            direct.to_str().unwrap(),
        ]);
        assert_eq!(code, 0, "{err}");
        let bank = syn.join("PaperDiscrete.bank.json");
        let (code, _, err) = common::run(&[
            "compile",
            "--bank",
            bank.to_str().unwrap(),
            "--target",
            t,
            "--out",
            loaded.to_str().unwrap(),
        ]);
        assert_eq!(code, 0, "{err}");
    }
    assert_eq!(listing(&direct), listing(&loaded));
    for f in listing(&direct) {
        assert_eq!(
            std::fs::read(direct.join(&f)).unwrap(),
            std::fs::read(loaded.join(&f)).unwrap(),
            "{f}"
        );
    }
    // A damaged bank file is refused.
    let bad = syn.join("bad.bank.json");
    std::fs::write(&bad, "{\"schema\": \"fdic.bank/2\"}").unwrap();
    let (code, _, err) = common::run(&[
        "compile",
        "--bank",
        bad.to_str().unwrap(),
        "--target",
        "c",
        "--out",
        loaded.to_str().unwrap(),
    ]);
    assert_eq!(code, 1, "{err}");
    assert!(err.contains("invalid bank"), "{err}");
}

/// Float literals rounded to 12 significant digits, and those below 1e-13
/// (rounding-level entries of the EMA bank, whose coefficients are 1e-4 to
/// 1e2) written as zero: the snapshot pins the generated code's structure
/// and its coefficients to 1e-12, not the last bits of libm on the machine.
fn rounded_literals(text: &str) -> String {
    common::map_scientific(text, false, |t| {
        let (mantissa, _) = t.split_once('e')?;
        if !mantissa.contains('.') {
            return None;
        }
        let x: f64 = t.parse().ok()?;
        // Rounding-level entries (their sign is the machine's).
        Some(if x.abs() < 1e-13 {
            "0.0e0".into()
        } else {
            format!("{x:.11e}")
        })
    })
}

#[test]
fn generated_sources_of_the_ema_bank() {
    let src = std::fs::read_to_string(root().join("models/ema.ema")).unwrap();
    let bank = bank_of(&src, "PaperDiscrete");
    for t in [Target::C, Target::Rust] {
        for f in generate(&bank, t, CodegenOptions::default()).unwrap() {
            // The model file's hash changes with every edit of it: redacted.
            let text = f
                .text
                .replace(&bank.provenance().source_hash, "<model-file-hash>");
            insta::assert_snapshot!(f.name.clone(), rounded_literals(&text));
        }
    }
}

/// Names that are keywords or reserved in C, C++ or Rust, for outputs
/// (fields) and for specifications (modules, files, function prefixes).
const HOSTILE: &str = r#"linear Hostile "outputs and specifications named like keywords" {
    state x;
    input u : control;
    input f1, f2 : fault;
    output _, unsafe, class, loop, NULL, self, Self, r, in_x;
    A = [-1];
    B = [1, 1, 0];
    C = [1; 1; 1; 1; 1; 1; 1; 1; 1];
    D = [0, 0, 1; 0, 0, 0; 0, 0, 0; 0, 0, 0; 0, 0, 0; 0, 0, 0; 0, 0, 0; 0, 0, 0; 0, 0, 0];
}
"#;

/// A corpus of hostile names compiles with gcc (C99, strict), with g++ (the
/// header included from C++, every field set) and with rustc, and the
/// generated code still agrees with the runtime.
#[test]
fn hostile_names_compile_for_c_cpp_and_rust() {
    let mut src = HOSTILE.to_string();
    let specs = ["Loop", "Fn", "Self", "Crate", "Super", "Class", "Unsafe"];
    for s in specs {
        src.push_str(&format!(
            "fdi {s} for Hostile {{ signature identity; sample_time 100 [ms]; }}\n"
        ));
    }
    let gpp = Command::new("g++").arg("--version").output().is_ok();
    for spec in specs {
        let bank = bank_of(&src, spec);
        let prefix = module_name(bank.name());
        let dir = scratch(&format!("hostile_{prefix}"));
        let tr = trace(&bank, 40, 11);
        let want = reference(&bank, &tr);
        let got = run_c(&dir, &bank, "gcc", false, &tr);
        compare(
            &format!("{spec} (gcc)"),
            &got,
            &want,
            DOUBLE_AGREEMENT,
            true,
        );
        if gpp {
            let names: Vec<String> = bank.inputs().iter().map(|i| i.name.clone()).collect();
            let mut cpp =
                format!("#include \"{prefix}.h\"\nint main() {{\n    {prefix}_input_t in;\n");
            for f in field_names(&names, Lang::C, &prefix) {
                cpp.push_str(&format!("    in.{f} = 0.0;\n"));
            }
            cpp.push_str(&format!(
                "    {prefix}_state_t s;\n    {prefix}_output_t o;\n    {prefix}_init(&s);\n    return {prefix}_step(&s, &in, &o);\n}}\n"
            ));
            std::fs::write(dir.join("main.cpp"), cpp).unwrap();
            let out = Command::new("g++")
                .args([
                    "-std=c++17",
                    "-pedantic",
                    "-Wall",
                    "-Wextra",
                    "-Werror",
                    "-x",
                    "c++",
                    "-c",
                    "-o",
                ])
                .arg(dir.join("main_cpp.o"))
                .arg(dir.join("main.cpp"))
                .output()
                .unwrap();
            assert!(
                out.status.success(),
                "g++ rejected the header of `{spec}`:\n{}",
                String::from_utf8_lossy(&out.stderr)
            );
        }
        let got = run_rust(&dir, &bank, false, &tr);
        compare(
            &format!("{spec} (rust)"),
            &got,
            &want,
            DOUBLE_AGREEMENT,
            true,
        );
    }
}

/// Finite inputs that overflow inside the step: status 2 (overflow), the
/// state as before the step (the run continues as if the sample had not
/// come), the same in the runtime, the generated C and the generated Rust.
#[test]
fn an_overflowing_step_keeps_the_state_everywhere() {
    let src = std::fs::read_to_string(root().join("models/ema.ema")).unwrap();
    let bank = bank_of(&src, "PaperDiscrete");
    let mut tr = trace(&bank, 60, 3);
    // No non-finite input here: only the overflow.
    for row in tr.iter_mut() {
        for (j, x) in row.iter_mut().enumerate() {
            if !x.is_finite() {
                *x = bank.inputs()[j].offset;
            }
        }
    }
    let big = 20;
    tr[big] = vec![f64::MAX; bank.inputs().len()];
    let want = reference(&bank, &tr);
    assert_eq!(want[big].status, fdic_runtime::StepStatus::Overflow);
    assert_eq!(
        want[big].residuals,
        want[big - 1].residuals,
        "the previous outputs"
    );
    let mut clean = Monitor::new(&bank).unwrap();
    for (k, w) in tr.iter().enumerate() {
        if k == big {
            continue;
        }
        assert_eq!(
            clean.step(w),
            want[k],
            "step {k}: the overflow changed the state"
        );
    }
    let dir = scratch("overflow");
    let got = run_c(&dir, &bank, "gcc", false, &tr);
    compare("overflow (gcc)", &got, &want, DOUBLE_AGREEMENT, true);
    let got = run_rust(&dir, &bank, false, &tr);
    compare("overflow (rust)", &got, &want, DOUBLE_AGREEMENT, true);
    // The guard tests bits: it survives -ffast-math.
    let exe = build_c(&dir, &bank, "gcc", "fast", &["-ffast-math".to_string()]);
    let got = parse_output(
        &run_with_input(&exe, &trace_text(&tr), &[]),
        bank.residuals().len(),
    );
    assert_eq!(got[big].status, 2, "-ffast-math removed the overflow guard");
}

/// Coefficients single precision cannot hold: `--float` refused with the
/// entry; the C sources carry an `#error` in the float build only.
#[test]
fn coefficients_beyond_single_precision_are_refused_for_float() {
    let src = r#"linear Huge "a sensor with an enormous gain" {
    state x;
    input u : control;
    input f : fault;
    output y1, y2;
    A = [-1];
    B = [1, 0];
    C = [1e45; 1];
    D = [0, 1e45; 0, 0];
}
fdi HugeBank for Huge { signature [1]; sample_time 100 [ms]; threshold 1e-50; }
"#;
    let bank = bank_of(src, "HugeBank");
    let problem = fdic_compiler::codegen::float_range_problem(&bank).expect("out of range");
    assert!(
        problem.contains("single-precision") || problem.contains("single precision"),
        "{problem}"
    );
    for target in [Target::C, Target::Rust] {
        let e = generate(
            &bank,
            target,
            CodegenOptions {
                float: true,
                si_inputs: false,
            },
        )
        .unwrap_err();
        assert!(e.to_string().contains("without `--float`"), "{e}");
    }
    let dir = scratch("huge");
    let exe = build_c(&dir, &bank, "gcc", "double", &[]);
    assert!(exe.exists());
    let prefix = module_name(bank.name());
    let out = Command::new("gcc")
        .args(C_FLAGS)
        .arg(format!("-D{}_USE_FLOAT", prefix.to_ascii_uppercase()))
        .arg("-c")
        .arg(dir.join(format!("{prefix}.c")))
        .arg("-o")
        .arg(dir.join("f.o"))
        .output()
        .unwrap();
    assert!(!out.status.success());
    let msg = String::from_utf8_lossy(&out.stderr);
    assert!(msg.contains("double precision"), "{msg}");
}

/// `latch;` and `hysteresis R;` in the runtime, the generated C and the
/// generated Rust alike (decisions compared step by step), and refused out
/// of range.
#[test]
fn latch_and_hysteresis_agree_everywhere() {
    let src = std::fs::read_to_string(root().join("models/ema.ema")).unwrap();
    let (src2, name) = sampled_variant(&src, "PaperDiscrete", "latch;\n    hysteresis 0.5;");
    let bank = bank_of(&src2, &name);
    assert!(bank.evaluation().latch && bank.evaluation().release == 0.5);
    let tr = trace(&bank, 400, 7);
    let want = reference(&bank, &tr);
    // The latch holds: once a fault is named, every later step names it.
    let first = want
        .iter()
        .position(|o| matches!(o.decision, fdic_runtime::Decision::Fault(_)));
    let first = first.expect("the trace isolates a fault");
    assert!(want[first..]
        .iter()
        .all(|o| o.decision == want[first].decision));
    check_bank("ema_latch_hysteresis", &bank);
    for bad in ["hysteresis 1.5;", "hysteresis 0;", "latch;\n    latch;"] {
        let (s3, n3) = sampled_variant(&src, "PaperDiscrete", bad);
        let file = fdic_grammar::parse(&s3).unwrap();
        assert!(
            run(&s3, &file, &n3, AnalyzeOptions::default()).is_err(),
            "{bad} accepted"
        );
    }
}
