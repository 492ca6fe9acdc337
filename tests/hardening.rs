//! The surface added since the first hardening pass, under hostile input:
//! bank files given back, output files, run budgets, replay logs, messages.
//! Every case ends in a clear error (what, the limit, a hint) with a
//! non-zero exit and nothing written, or a correct result.

mod common;
use common::run;
use std::path::{Path, PathBuf};

use common::TANK;

/// Scenarios past the run budget, beside the tank.
const LIMITS: &str = r#"
scenario Fine for Tank "a tiny step" {
    duration 2 [s];
    integrator rosenbrock, max_step = 1e-300 [s];
    start rest;
    input q = 0.1 [m/s];
}
scenario Exacting for Tank "a tolerance below rounding" {
    duration 2 [s];
    integrator radau, rtol = 1e-300;
    start rest;
    input q = 0.1 [m/s];
}
scenario Explicit for Tank "the explicit pair, a tolerance of 2" {
    duration 2 [s];
    integrator dopri5, rtol = 2;
    start rest;
    input q = 0.1 [m/s];
}
scenario Dense for Tank "samples far too fine" {
    duration 1000 [s];
    integrator rk4, step = 1 [ms];
    output_step 1e-12 [s];
    start rest;
    input q = 0.1 [m/s];
}
"#;

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("fdic-hardening-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    std::fs::write(d.join("tank.ema"), TANK).unwrap();
    d
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// The bank file of `Bank`, as JSON.
fn bank_json(d: &Path) -> serde_json::Value {
    let (code, _, err) = run(&[
        "synthesize",
        s(&d.join("tank.ema")),
        "--spec",
        "Bank",
        "--out",
        s(d),
    ]);
    assert_eq!(code, 0, "{err}");
    serde_json::from_str(&std::fs::read_to_string(d.join("Bank.bank.json")).unwrap()).unwrap()
}

/// `fdic compile [MODEL] --bank BANK --target TARGET --out OUT`.
fn compile_bank(
    model: Option<&Path>,
    bank: &Path,
    target: &str,
    out: &Path,
) -> (i32, String, String) {
    let mut args = vec!["compile"];
    if let Some(m) = model {
        args.push(s(m));
    }
    args.extend(["--bank", s(bank), "--target", target, "--out", s(out)]);
    run(&args)
}

/// `compile --bank` of a tampered bank: refused with `needle` in the
/// message, nothing written.
fn refused(d: &Path, what: &str, bank: &serde_json::Value, needle: &str) {
    let file = d.join(format!("{what}.bank.json"));
    std::fs::write(&file, serde_json::to_string(bank).unwrap()).unwrap();
    let out = d.join(format!("out-{what}"));
    let (code, _, err) = compile_bank(None, &file, "c", &out);
    assert_ne!(code, 0, "{what}: accepted");
    assert!(err.contains(needle), "{what}: {err}");
    let written = std::fs::read_dir(&out).map_or(0, |r| r.count());
    assert_eq!(written, 0, "{what}: something was written");
}

#[test]
fn a_bank_file_is_checked_as_strictly_as_the_language() {
    let d = scratch("bank");
    let good = bank_json(&d);
    // The untouched bank compiles.
    let bank = d.join("Bank.bank.json");
    let (code, _, err) = compile_bank(None, &bank, "c", &d.join("out-good"));
    assert_eq!(code, 0, "{err}");
    let tamper = |f: &dyn Fn(&mut serde_json::Value)| {
        let mut b = good.clone();
        f(&mut b);
        b
    };
    // A discrete filter replaced by its continuous one.
    let swapped = tamper(&|b| {
        for r in b["residuals"].as_array_mut().unwrap() {
            r["filter"] = r["continuous"].clone();
            r["continuous"] = serde_json::Value::Null;
        }
    });
    refused(&d, "swapped", &swapped, "continuous");
    // Scales are the provenance of units.
    for (what, v) in [("scale1000", 1000.0), ("scale0", 0.0)] {
        let b = tamper(&|b| b["inputs"][1]["scale"] = v.into());
        refused(&d, what, &b, "scale");
    }
    let mm = tamper(&|b| b["inputs"][1]["unit"] = "mm".into());
    refused(&d, "mm", &mm, "SI scale");
    let volts = tamper(&|b| b["inputs"][0]["unit"] = "m] */ #error".into());
    refused(&d, "unit-injection", &volts, "is not a unit");
    // The language's rules on the evaluation.
    let blind = tamper(&|b| {
        b["evaluation"]["alpha"] = 0.0.into();
        b["evaluation"]["beta"] = 0.0.into();
    });
    refused(&d, "blind", &blind, "not both zero");
    let long = tamper(&|b| b["evaluation"]["persistence"] = 4294967295u64.into());
    refused(&d, "persistence", &long, "1000000");
    // Names reach generated code and its comments.
    for (what, field) in [
        ("model", "model"),
        ("name", "name"),
        ("point", "operating_point"),
    ] {
        let b = tamper(&|b| b[field] = "Tank */ #error injected /*".into());
        refused(&d, what, &b, "not a name of the language");
    }
    let fault = tamper(&|b| b["faults"][0] = "f_h\n#error".into());
    refused(&d, "fault", &fault, "not a name of the language");
    let dup = tamper(&|b| b["faults"][1] = b["faults"][0].clone());
    refused(&d, "duplicate-fault", &dup, "twice");
    let ts = tamper(&|b| b["sample_time"] = 0.02.into());
    refused(&d, "sample-time", &ts, "sampled");
    // The operating-point offsets: fixed by the model, checked against it
    // when the model file is given.
    let model = d.join("tank.ema");
    let moved = tamper(&|b| b["inputs"][0]["offset"] = 1e308.into());
    let file = d.join("moved.bank.json");
    std::fs::write(&file, serde_json::to_string(&moved).unwrap()).unwrap();
    let out = d.join("out-moved");
    let (code, _, err) = compile_bank(Some(&model), &file, "c", &out);
    assert_ne!(code, 0);
    assert!(err.contains("offset"), "{err}");
    assert!(!out.exists() || std::fs::read_dir(&out).unwrap().count() == 0);
    let (code, _, err) = compile_bank(Some(&model), &bank, "rust", &d.join("out-checked"));
    assert_eq!(code, 0, "{err}");
    let other = d.join("other.ema");
    std::fs::write(&other, TANK.replace("0.5;", "0.6;")).unwrap();
    let (code, _, err) = compile_bank(Some(&other), &bank, "c", &d.join("out-other"));
    assert_ne!(code, 0);
    assert!(err.contains("another model file"), "{err}");
}

#[test]
fn outputs_are_all_or_none_and_never_over_an_input() {
    let d = scratch("outputs");
    let file = d.join("tank.ema");
    // The same file twice.
    let x = d.join("x.svg");
    let (code, _, err) = run(&[
        "simulate",
        s(&file),
        "--scenario",
        "Level",
        "--csv",
        s(&x),
        "--plot",
        s(&x),
    ]);
    assert_ne!(code, 0);
    assert!(err.contains("same file"), "{err}");
    assert!(!x.exists());
    // A directory among the targets: nothing replaced.
    let csv = d.join("run.csv");
    std::fs::write(&csv, "old").unwrap();
    std::fs::create_dir(d.join("plot.svg")).unwrap();
    let (code, _, err) = run(&[
        "simulate",
        s(&file),
        "--scenario",
        "Level",
        "--csv",
        s(&csv),
        "--plot",
        s(&d.join("plot.svg")),
    ]);
    assert_ne!(code, 0);
    assert!(err.contains("is a directory"), "{err}");
    assert_eq!(std::fs::read_to_string(&csv).unwrap(), "old");
    // The model file as an output.
    let (code, _, err) = run(&[
        "simulate",
        s(&file),
        "--scenario",
        "Level",
        "--csv",
        s(&file),
    ]);
    assert_ne!(code, 0);
    assert!(err.contains("input of this command"), "{err}");
    assert_eq!(std::fs::read_to_string(&file).unwrap(), TANK);
    // A long (valid) name works: the temporary name is short.
    let long = d.join(format!("{}.csv", "n".repeat(240)));
    let (code, _, err) = run(&[
        "simulate",
        s(&file),
        "--scenario",
        "Level",
        "--csv",
        s(&long),
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(long.exists());
    // Thresholds that would not read back are refused; the file is kept.
    for margin in ["1e100", "1e-310"] {
        let (code, _, err) = run(&[
            "validate",
            s(&file),
            "--spec",
            "Bank",
            "--margin",
            margin,
            "--write-thresholds",
        ]);
        assert_ne!(code, 0, "--margin {margin}");
        assert!(err.contains("threshold"), "{err}");
        assert_eq!(std::fs::read_to_string(&file).unwrap(), TANK);
    }
    // Written thresholds read back exactly, and the file still analyzes.
    let (code, _, err) = run(&["validate", s(&file), "--spec", "Bank", "--write-thresholds"]);
    assert!(code == 0 || code == 1, "{err}");
    let text = std::fs::read_to_string(&file).unwrap();
    assert_ne!(text, TANK);
    let (code, _, err) = run(&["analyze", s(&file), "--spec", "Bank"]);
    assert_eq!(code, 0, "{err}");
}

#[test]
fn concurrent_threshold_edits_of_one_file_are_not_lost() {
    let d = scratch("concurrent");
    let file = d.join("tank.ema");
    // `Other` is monitored too: two specifications, two concurrent edits.
    let src = TANK.replace(
        "scenario Level for Tank",
        "scenario QuietOther for Tank \"fault-free, the other bank\" {\n    extends Quiet;\n    monitor Other;\n}\nscenario Level for Tank",
    );
    std::fs::write(&file, &src).unwrap();
    let exe = env!("CARGO_BIN_EXE_fdic");
    for _ in 0..3 {
        std::fs::write(&file, &src).unwrap();
        let spawn = |spec: &str| {
            std::process::Command::new(exe)
                .args(["validate", s(&file), "--spec", spec, "--write-thresholds"])
                .output()
                .unwrap()
        };
        let (a, b) = std::thread::scope(|sc| {
            let a = sc.spawn(|| spawn("Bank"));
            let b = sc.spawn(|| spawn("Other"));
            (a.join().unwrap(), b.join().unwrap())
        });
        assert!(
            a.status.code().unwrap() <= 1,
            "{}",
            String::from_utf8_lossy(&a.stderr)
        );
        assert!(
            b.status.code().unwrap() <= 1,
            "{}",
            String::from_utf8_lossy(&b.stderr)
        );
        let text = std::fs::read_to_string(&file).unwrap();
        let f = fdic_grammar::parse(&text).unwrap();
        for spec in ["Bank", "Other"] {
            let sp = f.spec(spec).unwrap();
            let has = sp
                .items
                .iter()
                .any(|i| matches!(i.kind, fdic_grammar::ast::FdiItemKind::Threshold(_)));
            assert!(has, "`{spec}` lost its thresholds:\n{text}");
        }
        // `Bank` had `threshold 0.01;`: it was rewritten.
        assert!(!text.contains("threshold 0.01;"), "{text}");
    }
}

#[test]
fn every_run_has_a_budget_known_before_it_starts() {
    let d = scratch("budget");
    let file = d.join("tank.ema");
    let cases: [(&[&str], &str); 3] = [
        (
            &[
                "simulate",
                s(&file),
                "--scenario",
                "Quiet",
                "--duration",
                "1e300",
            ],
            "samples",
        ),
        (
            &[
                "validate",
                s(&file),
                "--spec",
                "Bank",
                "--runs",
                "18446744073709551615",
            ],
            "runs per scenario",
        ),
        (
            &["validate", s(&file), "--spec", "Bank", "--duration", "0.5"],
            "not injected",
        ),
    ];
    for (args, needle) in cases {
        let (code, out, err) = run(args);
        assert_ne!(code, 0, "{args:?}: {out}");
        assert!(
            err.contains(needle) && err.contains("help:"),
            "{args:?}: {err}"
        );
        assert!(
            !err.contains("000000000000000000000"),
            "a number written out: {err}"
        );
    }
    // Past the budget in the file itself: coded errors at `check`.
    let limits = d.join("limits.ema");
    std::fs::write(&limits, format!("{TANK}{LIMITS}")).unwrap();
    let (code, _, err) = run(&["check", s(&limits)]);
    assert_ne!(code, 0);
    assert!(
        err.contains("E0701") && err.contains("steps") && err.contains("samples"),
        "{err}"
    );
    assert!(
        err.contains("`rtol` is 1e-300") && err.contains("`rtol` is 2e0"),
        "{err}"
    );
    // A quick look at a fault scenario says the fault is not injected.
    let (code, out, err) = run(&[
        "simulate",
        s(&file),
        "--scenario",
        "Level",
        "--duration",
        "0.5",
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("not injected"), "{out}");
}

/// A 1-row replay log with this header and row.
fn replay(d: &Path, name: &str, text: &str) -> (i32, String, String) {
    let log = d.join(name);
    std::fs::write(&log, text).unwrap();
    run(&[
        "replay",
        s(&d.join("tank.ema")),
        "--spec",
        "Bank",
        "--csv",
        s(&log),
    ])
}

#[test]
fn replay_logs_are_checked_against_the_bank() {
    let d = scratch("logs");
    let ok = "t [s],y_h [mm],y_q [m/s],q [m/s]\n0,200,0.1,0.1\n0.01,200,0.1,0.1\n";
    let (code, _, err) = replay(&d, "ok.csv", ok);
    assert_eq!(code, 0, "{err}");
    // A column in metres for an input declared in millimetres is converted.
    let (code, out, err) = replay(
        &d,
        "metres.csv",
        "t [s],y_h [m],y_q [m/s],q [m/s]\n0,0.2,0.1,0.1\n0.01,0.2,0.1,0.1\n",
    );
    assert_eq!(code, 0, "{err}");
    assert!(
        out.contains("no fault") || out.contains("never fired"),
        "{out}"
    );
    let bad: [(&str, &str, &str); 7] = [
        (
            "nan.csv",
            "t [s],y_h [mm],y_q [m/s],q [m/s]\nNaN,200,0.1,0.1\n",
            "not a finite number",
        ),
        (
            "volts.csv",
            "t [s],y_h [V],y_q [m/s],q [m/s]\n0,200,0.1,0.1\n",
            "not a unit of the input",
        ),
        (
            "time.csv",
            "t [V],y_h [mm],y_q [m/s],q [m/s]\n0,200,0.1,0.1\n",
            "not a unit of time",
        ),
        (
            "inject.csv",
            "t [s],y_h [mm] = 1; } model Q { //],y_q [m/s],q [m/s]\n0,200,0.1,0.1\n",
            "is not a unit",
        ),
        (
            "dup.csv",
            "t [s],y_h [mm],y_q [m/s],q [m/s],y_h [mm]\n0,200,0.1,0.1,0\n",
            "both `y_h`",
        ),
        (
            "empty.csv",
            "t [s],y_h [mm],y_q [m/s],q [m/s]\n",
            "no samples",
        ),
        (
            "order.csv",
            "t [s],y_h [mm],y_q [m/s],q [m/s]\n0.01,200,0.1,0.1\n0,200,0.1,0.1\n",
            "does not come after",
        ),
    ];
    for (name, text, needle) in bad {
        let (code, _, err) = replay(&d, name, text);
        assert_ne!(code, 0, "{name} accepted");
        assert!(err.contains(needle), "{name}: {err}");
    }
    // Epoch time stamps at the bank's rate are a valid log.
    let mut epoch = String::from("t [s],y_h [mm],y_q [m/s],q [m/s]\n");
    for k in 0..500 {
        epoch.push_str(&format!("{:.3},200,0.1,0.1\n", 1.7e9 + k as f64 * 0.01));
    }
    let (code, _, err) = replay(&d, "epoch.csv", &epoch);
    assert_eq!(code, 0, "{err}");
}

#[test]
fn limits_and_codes_are_named_in_messages() {
    let (code, _, err) = run(&["explain", "E9999"]);
    assert_ne!(code, 0);
    let last = fdic_grammar::Code::ALL
        .iter()
        .map(|c| c.as_str())
        .max()
        .unwrap();
    assert!(err.contains(last), "{err}");
    // A bank file or a log over the size limit says what it is.
    let d = scratch("sizes");
    let big = d.join("big.csv");
    let f = std::fs::File::create(&big).unwrap();
    f.set_len(fdic::MAX_INPUT_BYTES + 1).unwrap();
    let (code, _, err) = run(&[
        "replay",
        s(&d.join("tank.ema")),
        "--spec",
        "Bank",
        "--csv",
        s(&big),
    ]);
    assert_ne!(code, 0);
    assert!(
        err.contains("CSV log") && !err.contains("model file"),
        "{err}"
    );
    let (code, _, err) = run(&[
        "compile",
        "--bank",
        s(&big),
        "--target",
        "c",
        "--out",
        s(&d.join("o")),
    ]);
    assert_ne!(code, 0);
    assert!(err.contains("bank file"), "{err}");
}

/// Thresholds judged where they were not learned are said to be so: a
/// fault scenario longer than every fault-free run of its inputs, one with
/// inputs no fault-free scenario runs, and a fault-free scenario that
/// `--duration` shortens each get a warning naming the scenario and the
/// figures.
#[test]
fn thresholds_that_do_not_cover_a_scenario_are_warned_about() {
    let dir = scratch("coverage");
    let file = dir.join("tank.ema");
    let extra = "scenario Longer for Tank \"the bias, longer than the fault-free run\" {\n    extends Quiet;\n    duration 3 [s];\n    fault f_h = bias(50 [mm]) at 1 [s];\n}\nscenario Other for Tank \"another flow\" {\n    extends Quiet;\n    input q = 0.15 [m/s];\n    fault f_h = bias(50 [mm]) at 1 [s];\n}\n";
    std::fs::write(&file, format!("{TANK}{extra}")).unwrap();
    let (_, _, err) = run(&["validate", s(&file), "--spec", "Bank", "--runs", "2"]);
    assert!(
        err.contains("warning: `Longer` lasts 3 s, the fault-free runs of its inputs 2 s: the thresholds do not cover its last 1 s"),
        "{err}"
    );
    assert!(
        err.contains("warning: no fault-free scenario runs the known inputs of `Other`"),
        "{err}"
    );
    assert!(!err.contains("`Level`"), "Level is covered by Quiet: {err}");
    let (_, _, err) = run(&[
        "validate",
        s(&file),
        "--spec",
        "Bank",
        "--runs",
        "2",
        "--duration",
        "1.5",
    ]);
    assert!(
        err.contains("`--duration 1.5` runs the first 1.5 s of the fault-free scenario `Quiet` (2 s written)"),
        "{err}"
    );
}

/// `validate --html`: one self-contained page (no script, no external
/// resource, balanced tables and plots, one plot per scenario's nominal
/// run) whose thresholds and counts are those of the JSON report of the
/// same campaign; never written over the model file.
#[test]
fn the_validation_page_is_self_contained_and_agrees_with_the_json() {
    let d = scratch("page");
    let file = d.join("tank.ema");
    let page = d.join("report.html");
    let (_, json, err) = run(&[
        "validate",
        s(&file),
        "--spec",
        "Bank",
        "--runs",
        "3",
        "--format",
        "json",
        "--html",
        s(&page),
    ]);
    let rep: serde_json::Value =
        serde_json::from_str(&json).unwrap_or_else(|e| panic!("{e}: {err}"));
    let html = std::fs::read_to_string(&page).unwrap();
    assert!(html.starts_with("<!DOCTYPE html>") && html.trim_end().ends_with("</html>"));
    for bad in ["<script", "src=", "href=", "<link", "@import", "url("] {
        assert!(!html.contains(bad), "{bad} in the page");
    }
    let scenarios =
        rep["fault_cases"].as_array().unwrap().len() + rep["fault_free"].as_array().unwrap().len();
    for (open, close, n) in [("<svg", "</svg>", scenarios), ("<table", "</table>", 2)] {
        assert_eq!(html.matches(open).count(), n, "{open}");
        assert_eq!(html.matches(close).count(), n, "{close}");
    }
    let table = &html[html.find("<table id=\"thresholds\"").unwrap()..];
    let table = &table[..table.find("</table>").unwrap()];
    for t in rep["thresholds"].as_array().unwrap() {
        let t = fdic::validate_page::precise(t);
        assert!(
            table.contains(&format!("<td>{t}</td>")),
            "{t} not in {table}"
        );
    }
    for f in rep["fault_cases"].as_array().unwrap() {
        let row = format!(
            "<td class=\"l\">{}</td><td class=\"l\">{}</td><td>{}</td><td>{}</td><td>{}</td>",
            f["scenario"].as_str().unwrap(),
            f["faults"].as_array().unwrap()[0].as_str().unwrap(),
            f["runs"],
            f["detected"],
            f["isolated"]
        );
        assert!(html.contains(&row), "{row}");
    }
    // Not over the model file, which stays as it was.
    let before = std::fs::read_to_string(&file).unwrap();
    let (code, _, err) = run(&[
        "validate",
        s(&file),
        "--spec",
        "Bank",
        "--runs",
        "2",
        "--html",
        s(&file),
    ]);
    assert_ne!(code, 0);
    assert!(!err.is_empty());
    assert_eq!(std::fs::read_to_string(&file).unwrap(), before);
}
