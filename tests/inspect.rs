//! `fdic inspect`: the structure report of a linearized model.

use serde_json::Value;

mod common;
use common::run;

fn inspect_json(file: &str, model: &str) -> Value {
    let (code, out, err) = run(&["inspect", file, "--model", model, "--format", "json"]);
    assert_eq!(code, 0, "{err}");
    let v: Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["schema"], "fdic.inspection/1");
    v
}

#[test]
fn ema_synthesis_model_structure() {
    let v = inspect_json("models/ema.ema", "EmaSynthesis");
    let i = &v["inspection"];
    assert_eq!(i["order"], 20);
    assert_eq!(i["rank_e"], 9);
    assert_eq!(i["nondynamic_modes"], 11);
    assert_eq!(i["infinite_poles"], 0);
    assert_eq!(i["finite_poles"].as_array().unwrap().len(), 9);
    assert_eq!(i["minimal_order"], 9);
    assert_eq!(i["proper"], true);
    assert_eq!(i["normal_rank"], 4);
    // The motor position integrates: a pole at 0, not stable; the DC gain
    // diverges on the position outputs only (MATLAB's dcgain per entry).
    assert_eq!(i["stability"]["stable"], false);
    assert_eq!(i["stability"]["unstable_poles"], 1);
    let dc = i["dc_gain"].as_array().unwrap();
    assert_eq!(dc[0][0], "inf");
    assert_eq!(dc[3][1], "inf");
    assert!(dc[1][0].as_f64().unwrap().is_finite());
    assert_eq!(dc[1][2].as_f64(), Some(1.0));
    assert!(v["tolerances"]["rank"] == "svd");
}

#[test]
fn unstable_plant_and_improper_model() {
    let v = inspect_json("models/examples/ex5_4_unstable.ema", "Ex5_4");
    let poles: Vec<f64> = v["inspection"]["finite_poles"]
        .as_array()
        .unwrap()
        .iter()
        .map(|z| z["re"].as_f64().unwrap())
        .collect();
    assert_eq!(poles.len(), 3);
    for (p, w) in poles.iter().zip([-2.0, 2.0, 3.0]) {
        assert!((p - w).abs() < 1e-12);
    }
    assert_eq!(v["inspection"]["stability"]["unstable_poles"], 2);
    let dc = &v["inspection"]["dc_gain"];
    assert_eq!(dc.as_array().unwrap().len(), 2);
    let v = inspect_json("models/examples/descriptor_improper.ema", "Improper11c");
    assert_eq!(v["inspection"]["proper"], false);
    assert_eq!(v["inspection"]["infinite_poles"], 2);
}

#[test]
fn text_report_and_errors() {
    let (code, out, _) = run(&[
        "inspect",
        "models/examples/ex5_3_efdp.ema",
        "--model",
        "Ex5_3",
    ]);
    assert_eq!(code, 0);
    for needle in [
        "normal rank of G(s): 2",
        "finite poles (2): -3, -2",
        "minimal order: 2 (proper",
        "stability: stable",
        "DC gain (2x",
        "tolerances:",
    ] {
        assert!(out.contains(needle), "missing `{needle}` in\n{out}");
    }
    let (code, _, err) = run(&["inspect", "models/ema.ema", "--model", "EmaSynthesys"]);
    assert_eq!(code, 2);
    assert!(err.contains("did you mean `EmaSynthesis`"), "{err}");
    let (code, _, err) = run(&["inspect", "models/nope.ema", "--model", "X"]);
    assert_eq!(code, 2);
    assert!(err.contains("cannot read"), "{err}");
}

/// DC gain per entry: a finite entry next to a diverging one is exact, an
/// integrator is `inf` whether its pole is computed at 1e-17 or exactly 0.
#[test]
fn dc_gain_per_entry() {
    let src = "transfer T (s) { input a, b : control; output y; G = [ 1/(s^2+1), 1/s ]; }\n\
               transfer U (s) { input a, b : control; output y1, y2; G = [ 1/(s+2), -1/s; (s+1)/(s*(s+3)), 3 ]; }\n";
    let p = std::env::temp_dir().join(format!("fdic-dc-{}.ema", std::process::id()));
    std::fs::write(&p, src).unwrap();
    let f = p.to_str().unwrap();
    let v = inspect_json(f, "T");
    let dc = &v["inspection"]["dc_gain"];
    assert!((dc[0][0].as_f64().unwrap() - 1.0).abs() < 1e-12, "{dc}");
    assert_eq!(dc[0][1], "inf");
    let v = inspect_json(f, "U");
    let dc = &v["inspection"]["dc_gain"];
    assert!((dc[0][0].as_f64().unwrap() - 0.5).abs() < 1e-12, "{dc}");
    assert_eq!(dc[0][1], "-inf");
    assert_eq!(dc[1][0], "inf");
    assert!((dc[1][1].as_f64().unwrap() - 3.0).abs() < 1e-12, "{dc}");
    let _ = std::fs::remove_file(&p);
}
