//! Block composition as MATLAB users write it (`series`, `parallel`,
//! `feedback`, `append`), against the transfer functions worked out by
//! hand: poles and DC gains of each composite.

use serde_json::Value;

mod common;
use common::run;

const BLOCKS: &str = "transfer G1 (s) { input u; output y; G = [ 1/(s+1) ]; }
transfer G2 (s) { input u; output y; G = [ 2/(s+3) ]; }
transfer One (s) { input u; output y; G = [ 1 ]; }
linear P2 \"two outputs\" {
    input u;
    output ya, yb;
    A = [-1, 0; 1, -4];
    B = [1; 0];
    C = [1, 0; 0, 1];
}
";

fn temp(name: &str, src: &str) -> std::path::PathBuf {
    let p = std::env::temp_dir().join(format!("fdic-{name}-{}.ema", std::process::id()));
    std::fs::write(&p, src).unwrap();
    p
}

/// `fdic inspect` of `model M { input r.. : control; instance g = COMP; wiring; outputs }`.
fn inspect(comp: &str, wiring: &str) -> Value {
    let src = format!("{BLOCKS}model M {{\n    instance g = {comp};\n{wiring}\n}}\n");
    let p = temp("compose", &src);
    let (code, out, err) = run(&[
        "inspect",
        "--model",
        "M",
        p.to_str().unwrap(),
        "--format",
        "json",
    ]);
    assert_eq!(code, 0, "{comp}: {err}");
    serde_json::from_str::<Value>(&out).unwrap()["inspection"].clone()
}

fn poles(v: &Value) -> Vec<(f64, f64)> {
    let mut p: Vec<(f64, f64)> = v["finite_poles"]
        .as_array()
        .unwrap()
        .iter()
        .map(|z| (z["re"].as_f64().unwrap(), z["im"].as_f64().unwrap()))
        .collect();
    p.sort_by(|a, b| a.partial_cmp(b).unwrap());
    p
}

fn dc(v: &Value) -> Vec<Vec<f64>> {
    v["dc_gain"]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| {
            r.as_array()
                .unwrap()
                .iter()
                .map(|x| x.as_f64().unwrap())
                .collect()
        })
        .collect()
}

fn close(a: &[(f64, f64)], b: &[(f64, f64)]) -> bool {
    a.len() == b.len()
        && a.iter()
            .zip(b)
            .all(|(x, y)| (x.0 - y.0).abs() < 1e-9 && (x.1 - y.1).abs() < 1e-9)
}

const SISO: &str = "    input r : control;\n    g.u = r;\n    output y = g.y;";

#[test]
fn compositions_have_the_transfer_functions_worked_out_by_hand() {
    // series(G1, G2) = G2 G1 = 2/((s+1)(s+3)).
    let v = inspect("series(G1, G2)", SISO);
    assert!(close(&poles(&v), &[(-3.0, 0.0), (-1.0, 0.0)]), "{v}");
    assert!((dc(&v)[0][0] - 2.0 / 3.0).abs() < 1e-12);
    // feedback(G1, 1) = 1/(s+2) (negative feedback).
    let v = inspect("feedback(G1, One)", SISO);
    assert!(close(&poles(&v), &[(-2.0, 0.0)]), "{v}");
    assert!((dc(&v)[0][0] - 0.5).abs() < 1e-12);
    // parallel: 1/(s+1) + 2/(s+3), DC 5/3.
    let v = inspect("parallel(G1, G2)", SISO);
    assert!((dc(&v)[0][0] - 5.0 / 3.0).abs() < 1e-12);
    // Positive feedback around the series: L/(1 − L) = 2/(s² + 4s + 1).
    let v = inspect("feedback(series(G1, G2), One, +1)", SISO);
    let r3 = 3f64.sqrt();
    assert!(
        close(&poles(&v), &[(-2.0 - r3, 0.0), (-2.0 + r3, 0.0)]),
        "{v}"
    );
    assert!((dc(&v)[0][0] - 2.0).abs() < 1e-10);
    // append: block diagonal; a repeated port name gets a suffix.
    let v = inspect(
        "append(G1, G2)",
        "    input r1, r2 : control;\n    g.u = r1;\n    g.u_2 = r2;\n    output y1 = g.y;\n    output y2 = g.y_2;",
    );
    let g = dc(&v);
    assert!((g[0][0] - 1.0).abs() < 1e-12 && g[0][1].abs() < 1e-12);
    assert!(g[1][0].abs() < 1e-12 && (g[1][1] - 2.0 / 3.0).abs() < 1e-12);
    // A multi-output block in series with a row of two: G2·ya + G1·yb
    // through append(G2, G1) after P2 is the same as parallel of the paths.
    let v = inspect(
        "series(P2, append(G2, G1))",
        "    input r : control;\n    g.u = r;\n    output y1 = g.y;\n    output y2 = g.y_2;",
    );
    // ya = 1/(s+1) r, yb = 1/((s+1)(s+4)) r: DC 2/3 and 1/4.
    let g = dc(&v);
    assert!((g[0][0] - 2.0 / 3.0).abs() < 1e-12, "{g:?}");
    assert!((g[1][0] - 0.25).abs() < 1e-12, "{g:?}");
}

#[test]
fn composition_errors_say_what_does_not_fit() {
    for (comp, needle) in [
        (
            "series(P2, G1)",
            "the first block has 2 outputs, the second 1 inputs",
        ),
        ("feedback(G1, P2)", "H must be 1x1"),
        ("series(G1, Nope)", "no block named `Nope`"),
        ("series(G1, +1)", "a sign where a block is expected"),
        ("parallel(G1)", "`parallel` takes two blocks"),
        ("series(G1, M0)", "`M0` cannot be composed"),
    ] {
        let src = format!(
            "{BLOCKS}model M0 {{ input v : control; output w = v; }}\nmodel M {{\n    instance g = {comp};\n{SISO}\n}}\n"
        );
        let p = temp("compose-bad", &src);
        let (code, _, err) = run(&["inspect", "--model", "M", p.to_str().unwrap()]);
        assert_ne!(code, 0, "{comp}");
        assert!(err.contains(needle), "{comp}: {err}");
        assert!(
            err.contains("E0506") || err.contains("E01"),
            "{comp}: {err}"
        );
    }
}
