//! What a new user trips on, as regression tests: errors that say what to
//! do and where, and outputs that say what they hold (units, time base,
//! clean and sampled signals, old bank files still read).

mod common;
use common::{run, TANK};
use std::path::PathBuf;

fn scratch(name: &str, src: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("fdic-messages-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    std::fs::write(d.join("m.ema"), src).unwrap();
    d
}

fn path(d: &std::path::Path) -> String {
    d.join("m.ema").to_str().unwrap().to_string()
}

/// A name given on the command line that the file does not define is a
/// usage error (exit 2) naming the closest name, for every command that
/// takes one; never a diagnostic at line 1, column 1 of the file.
#[test]
fn unknown_names_on_the_command_line_are_usage_errors_with_the_closest_name() {
    let d = scratch("names", TANK);
    let m = path(&d);
    let out = d.join("out");
    let o = out.to_str().unwrap();
    let cases: Vec<(Vec<&str>, &str)> = vec![
        (vec!["analyze", &m, "--spec", "Bnk"], "did you mean `Bank`?"),
        (
            vec!["synthesize", &m, "--spec", "Bnk", "--out", o],
            "did you mean `Bank`?",
        ),
        (
            vec!["compile", &m, "--spec", "Bnk", "--target", "c", "--out", o],
            "did you mean `Bank`?",
        ),
        (
            vec!["validate", &m, "--spec", "Bnk"],
            "did you mean `Bank`?",
        ),
        (
            vec!["simulate", &m, "--scenario", "quiet"],
            "did you mean `Quiet`?",
        ),
        (
            vec!["simulate", &m, "--scenario", "Zzzzzz"],
            "the file defines: Quiet, Level",
        ),
        (
            vec!["linearize", &m, "--model", "Tnk"],
            "did you mean `Tank`?",
        ),
    ];
    for (args, hint) in cases {
        let (code, _, err) = run(&args);
        assert_eq!(code, 2, "{args:?}: {err}");
        assert!(err.contains("error: no "), "{args:?}: {err}");
        assert!(err.contains(hint), "{args:?}: {err}");
        assert!(!err.contains(":1:1"), "{args:?}: located at 1:1: {err}");
    }
}

const TWO_FAULTS: &str = r#"model Tank {
    parameter A [m^2] = 1;
    parameter k [m^2/s] = 0.1;
    input q [m^3/s] : control;
    state h [m];
    output y [m] = h;
    output yq [m^3/s] = q;
    fault f : sensor(y);
    fault g : actuator(q);
    der(h) = (q - k*h) / A;
    operating_point op { q = 0.1 [m^3/s]; h = 1 [m]; }
}
"#;

fn check_error(name: &str, spec: &str, cmd: &str) -> String {
    let d = scratch(name, &format!("{TWO_FAULTS}{spec}"));
    let (code, out, err) = run(&[cmd, &path(&d)]);
    assert_ne!(code, 0, "{spec}: {out}");
    err
}

/// Where the error is: the signature-shape error at the signature with the
/// faults' order; no shape error after a misspelt fault (one error, not
/// two); `at NAME` located at the name.
#[test]
fn specification_errors_point_at_the_statement_and_do_not_cascade() {
    let err = check_error(
        "shape",
        "fdi S for Tank {\n    signature [1, 0, 1];\n}\n",
        "analyze",
    );
    assert!(
        err.contains("the signature has 3 columns for 2 faults"),
        "{err}"
    );
    assert!(
        err.contains("m.ema:14:5"),
        "not at the signature (line 14): {err}"
    );
    assert!(err.contains("in this order: f, g"), "{err}");

    let err = check_error(
        "cascade",
        "fdi S for Tank {\n    signature [1, 0];\n    faults f, gg;\n}\n",
        "analyze",
    );
    assert!(err.contains("`gg` is not an input"), "{err}");
    assert!(err.contains("did you mean `g`?"), "{err}");
    assert!(!err.contains("columns for"), "cascading shape error: {err}");
    assert_eq!(err.matches("Error:").count(), 1, "{err}");

    let err = check_error(
        "at",
        "fdi S for Tank {\n    signature identity;\n    at opp;\n}\n",
        "analyze",
    );
    assert!(err.contains("has no operating point `opp`"), "{err}");
    assert!(err.contains("m.ema:15:8"), "not at `opp` (line 15): {err}");
    assert!(err.contains("did you mean `op`?"), "{err}");
}

/// Hints for what people coming from MATLAB and from typing fast write: a
/// space-separated matrix, a misspelt statement keyword, a misspelt fault
/// target.
#[test]
fn syntax_slips_get_hints_that_say_what_to_write() {
    let err = check_error(
        "matlab",
        "fdi S for Tank {\n    signature [1 0];\n}\n",
        "check",
    );
    assert!(err.contains("matrix entries are separated by `,`"), "{err}");
    let err = check_error(
        "keyword",
        "fdi S for Tank {\n    signatur [1, 0];\n}\n",
        "check",
    );
    assert!(err.contains("did you mean `signature`?"), "{err}");
    let d = scratch("target", &TWO_FAULTS.replace("sensor(y)", "sensor(yy)"));
    let (code, _, err) = run(&["check", &path(&d)]);
    assert_eq!(code, 1);
    assert!(err.contains("did you mean `y`?"), "{err}");
}

/// A trim's `x = v;` on a state is a start guess; `explain` and the
/// non-convergence hint say so, with the syntax that holds it (`fix`).
#[test]
fn a_trims_start_guess_is_explained() {
    let (code, out, _) = run(&["explain", "E0403"]);
    assert_eq!(code, 0);
    assert!(out.contains("start guess"), "{out}");
    assert!(out.contains("`fix x = v;`"), "{out}");
    let src = "model M {\n    input u : control;\n    state x;\n    der(x) = -x*x - 1 + 0*u;\n    trim t {\n        u = 0;\n        x = 2;\n    }\n}\n";
    let d = scratch("trim", src);
    let (code, _, err) = run(&["linearize", &path(&d), "--model", "M", "--at", "t"]);
    assert_ne!(code, 0);
    assert!(err.contains("start guess"), "{err}");
}

/// A discrete specification's report states the sample time and how the
/// bank gets to discrete time; every report states its units.
#[test]
fn reports_state_their_time_base_and_units() {
    let d = scratch("report", TANK);
    let (code, out, err) = run(&["analyze", &path(&d), "--spec", "Bank"]);
    assert_eq!(code, 0, "{err}");
    assert!(
        out.contains("time base: discrete, sample time 0.01 s (100 Hz); zero-order hold"),
        "{out}"
    );
    assert!(out.contains("units: SI (y_h [m], y_q [m/s]"), "{out}");
    let (code, out, _) = run(&[
        "analyze",
        &path(&d),
        "--spec",
        "Bank",
        "--units",
        "declared",
    ]);
    assert_eq!(code, 0);
    assert!(
        out.contains("units: as declared (y_h [mm], y_q [m/s]"),
        "{out}"
    );
}

/// The simulation CSV has the clean outputs (`clean.NAME`) beside the
/// sampled, noisy ones the bank reads (`NAME`): they differ by the noise,
/// and `replay` reads the file back.
#[test]
fn the_simulation_csv_keeps_clean_and_sampled_outputs() {
    let d = scratch("csv", TANK);
    let csv = d.join("run.csv");
    let (code, _, err) = run(&[
        "simulate",
        &path(&d),
        "--scenario",
        "Quiet",
        "--csv",
        csv.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
    let text = std::fs::read_to_string(&csv).unwrap();
    let head: Vec<&str> = text.lines().next().unwrap().split(',').collect();
    let clean = head
        .iter()
        .position(|h| *h == "clean.y_h [mm]")
        .expect("clean column");
    let noisy = head
        .iter()
        .position(|h| *h == "y_h [mm]")
        .expect("sampled column");
    let diffs: Vec<f64> = text
        .lines()
        .skip(1)
        .map(|l| {
            let c: Vec<f64> = l.split(',').map(|x| x.parse().unwrap()).collect();
            c[noisy] - c[clean]
        })
        .collect();
    let rms = (diffs.iter().map(|x| x * x).sum::<f64>() / diffs.len() as f64).sqrt();
    // `noise y_h = 0.5 [mm]`: the sampled column carries it, the clean one not.
    assert!(rms > 0.2 && rms < 1.0, "rms {rms}");
    let (code, _, err) = run(&[
        "replay",
        &path(&d),
        "--spec",
        "Bank",
        "--csv",
        csv.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
}

/// Bank files name their matrices as every other output (`A`..`D`,
/// `sample_time`); a bank written with the older names (`fdic.bank/2`,
/// `a`..`d`, `ts`) is still read and verified.
#[test]
fn bank_matrices_are_named_as_everywhere_and_old_banks_still_load() {
    let d = scratch("bank", TANK);
    let (code, _, err) = run(&[
        "synthesize",
        &path(&d),
        "--spec",
        "Bank",
        "--out",
        d.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
    let text = std::fs::read_to_string(d.join("Bank.bank.json")).unwrap();
    let v: serde_json::Value = serde_json::from_str(&text).unwrap();
    assert_eq!(v["schema"], "fdic.bank/3");
    let f = &v["residuals"][0]["filter"];
    assert!(
        f["A"].is_array() && f["D"].is_array() && f["sample_time"].is_number(),
        "{f}"
    );
    // The older names, inside every stored system (filters, the plant).
    fn rename(v: &mut serde_json::Value) {
        match v {
            serde_json::Value::Object(m) => {
                if m.contains_key("A") {
                    for (new, old) in [
                        ("A", "a"),
                        ("B", "b"),
                        ("C", "c"),
                        ("D", "d"),
                        ("E", "e"),
                        ("sample_time", "ts"),
                        ("input_groups", "groups"),
                    ] {
                        if let Some(x) = m.remove(new) {
                            m.insert(old.into(), x);
                        }
                    }
                }
                m.values_mut().for_each(rename);
            }
            serde_json::Value::Array(a) => a.iter_mut().for_each(rename),
            _ => {}
        }
    }
    let mut w = v.clone();
    rename(&mut w);
    w["schema"] = "fdic.bank/2".into();
    let old = serde_json::to_string(&w).unwrap();
    assert_ne!(old, text);
    let oldp = d.join("old.bank.json");
    std::fs::write(&oldp, old).unwrap();
    let (code, _, err) = run(&[
        "compile",
        "--bank",
        oldp.to_str().unwrap(),
        "--target",
        "c",
        "--out",
        d.join("c").to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
}

/// `compile --units si`: the generated step reads SI values (the level in
/// m, not mm: scale 1, the operating-point offset in m), and says so.
#[test]
fn compile_reads_si_inputs_when_asked() {
    let d = scratch("si", TANK);
    let (code, _, err) = run(&[
        "compile",
        &path(&d),
        "--spec",
        "Bank",
        "--target",
        "c",
        "--units",
        "si",
        "--out",
        d.join("si").to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
    let (code, _, err) = run(&[
        "compile",
        &path(&d),
        "--spec",
        "Bank",
        "--target",
        "c",
        "--out",
        d.join("decl").to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
    let h_si = std::fs::read_to_string(d.join("si/bank.h")).unwrap();
    let h_decl = std::fs::read_to_string(d.join("decl/bank.h")).unwrap();
    assert!(h_si.contains("Inputs are in SI units"), "{h_si}");
    assert!(h_si.contains("`y_h` [m]"), "{h_si}");
    assert!(h_decl.contains("Inputs are in declared units"), "{h_decl}");
    assert!(h_decl.contains("`y_h` [mm]"), "{h_decl}");
}
