//! `fdic analyze` and `fdic synthesize` on the paper's specification, and
//! their errors.

use serde_json::Value;

mod common;
use common::run;

#[test]
fn paper_spec_report_in_three_formats() {
    let (code, out, err) = run(&[
        "analyze",
        "models/ema.ema",
        "--spec",
        "Paper",
        "--achievable",
        "--format",
        "json",
    ]);
    assert_eq!(code, 0, "{err}");
    let v: Value = serde_json::from_str(&out).unwrap();
    let r = &v[0];
    assert_eq!(r["schema"], "fdic.analysis/1");
    assert_eq!(r["model"], "EmaRigid");
    assert_eq!(r["achievable"].as_array().unwrap().len(), 7);
    let orders: Vec<u64> = r["bank"]
        .as_array()
        .unwrap()
        .iter()
        .map(|f| f["order"].as_u64().unwrap())
        .collect();
    assert_eq!(orders, vec![1, 1, 0]);
    assert!(r["bank"]
        .as_array()
        .unwrap()
        .iter()
        .all(|f| f["status"] == "verified"));
    // DC gain of each filter: 1 in magnitude on its own fault, 0 on the others.
    for (i, f) in r["bank"].as_array().unwrap().iter().enumerate() {
        let g: Vec<f64> = f["dc_gains"]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap())
            .collect();
        for (j, x) in g.iter().enumerate() {
            assert!(
                (x.abs() - f64::from(u8::from(i == j))).abs() < 1e-9,
                "filter {i}: {g:?}"
            );
        }
    }
    let (code, text, _) = run(&[
        "analyze",
        "models/ema.ema",
        "--spec",
        "Paper",
        "--achievable",
    ]);
    assert_eq!(code, 0);
    for needle in [
        "achievable signatures (7)",
        "row 3 [0 0 1]: verified, order 0",
        "tolerances: ",
        "poles -10.000000",
    ] {
        assert!(text.contains(needle), "missing `{needle}` in\n{text}");
    }
    let (code, md, _) = run(&[
        "analyze",
        "models/ema.ema",
        "--spec",
        "Paper",
        "--format",
        "markdown",
    ]);
    assert_eq!(code, 0);
    assert!(md.contains("| row | signature | status | order |"), "{md}");
}

#[test]
fn synthesize_writes_the_bank_and_an_octave_script() {
    let dir = std::env::temp_dir().join(format!("fdic-synth-{}", std::process::id()));
    let d = dir.to_str().unwrap();
    let (code, out, err) = run(&[
        "synthesize",
        "models/ema.ema",
        "--spec",
        "Paper",
        "--out",
        d,
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("wrote"));
    let bank: Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("Paper.json")).unwrap()).unwrap();
    assert_eq!(bank["schema"], "fdic.synthesis/1");
    assert_eq!(bank["filters"].as_array().unwrap().len(), 3);
    let m = std::fs::read_to_string(dir.join("Paper.m")).unwrap();
    // Q{i} and its internal form R{i} for each of the 3 rows.
    assert_eq!(m.matches("= dss(").count(), 6);
    assert_eq!(
        m.lines()
            .filter(|l| l.starts_with("R{") && l.contains("= dss("))
            .count(),
        3
    );
    assert!(m.contains("'y_phi', 'y_w', 'y_I', 'y_x', 'U'"));
    // On the full model too: the position residual is of order 7, all its
    // poles at -10 as requested.
    let (code, _, err) = run(&[
        "synthesize",
        "models/ema.ema",
        "--spec",
        "PaperFull",
        "--out",
        d,
    ]);
    assert_eq!(code, 0, "{err}");
    let m = std::fs::read_to_string(dir.join("PaperFull.m")).unwrap();
    // Q{i} and its internal form R{i} for each of the 3 rows.
    assert_eq!(m.matches("= dss(").count(), 6);
    assert_eq!(
        m.lines()
            .filter(|l| l.starts_with("R{") && l.contains("= dss("))
            .count(),
        3
    );
    assert!(m.contains("row 3 [0 0 1]: order 7"));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn specification_errors() {
    let (code, _, err) = run(&["analyze", "models/ema.ema", "--spec", "Papr"]);
    assert_eq!(code, 2);
    assert!(err.contains("did you mean `Paper`"), "{err}");
    let (code, _, err) = run(&["analyze", "models/examples/ex5_2_no_solution.ema"]);
    assert_eq!(code, 2);
    assert!(err.contains("has no FDI specification"), "{err}");
    // Bad names and values inside a specification, with spans and hints.
    let src = std::fs::read_to_string("models/ema.ema").unwrap()
        + "\nfdi Broken for EmaRigid {\n    faults f_w, f_Ix;\n    poles 3;\n    tolerance rtoll = 1e-9;\n    signatur identity;\n}\n";
    let path = std::env::temp_dir().join(format!("fdic-broken-{}.ema", std::process::id()));
    std::fs::write(&path, src).unwrap();
    let p = path.to_str().unwrap();
    let (code, _, err) = run(&["check", p]);
    assert_eq!(code, 1);
    for needle in [
        "pole 3 is not stable",
        "unknown tolerance `rtoll`",
        "did you mean `rtol`",
        "did you mean `signature`",
    ] {
        assert!(err.contains(needle), "missing `{needle}` in\n{err}");
    }
    let fixed = std::fs::read_to_string(&path)
        .unwrap()
        .replace("    poles 3;\n", "")
        .replace("rtoll", "rtol")
        .replace("signatur ", "signature ");
    std::fs::write(&path, fixed).unwrap();
    let (code, _, err) = run(&["analyze", p, "--spec", "Broken"]);
    assert_eq!(code, 1);
    assert!(
        err.contains("`f_Ix` is not an input of model `EmaRigid`")
            && err.contains("did you mean `f_I`"),
        "{err}"
    );
    let _ = std::fs::remove_file(&path);
}

/// Balanced truncation of the compliant model (the integrator kept whole):
/// order 9 to 3, and the bank on it, every filter verified. The orders are
/// those of that reduced model (2, 2, 2), not the paper's (1, 1, 0): the
/// truncation keeps part of the compliance (shared/reference/ema-filter-structure.md).
#[test]
fn balanced_truncation_spec_keeps_the_integrator() {
    let (code, out, err) = run(&[
        "analyze",
        "models/ema.ema",
        "--spec",
        "PaperBalanced",
        "--format",
        "json",
    ]);
    assert_eq!(code, 0, "{err}");
    let v: Value = serde_json::from_str(&out).unwrap();
    let red = &v[0]["reduction"];
    assert_eq!(red["from_order"], 9);
    assert_eq!(red["to_order"], 3);
    assert_eq!(red["unstable_kept"], 1);
    let hsv: Vec<f64> = red["hankel_singular_values"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    assert_eq!(hsv.len(), 8);
    let bound = 2.0 * hsv[2..].iter().sum::<f64>();
    assert!((red["error_bound"].as_f64().unwrap() - bound).abs() <= 1e-12 * bound);
    let bank = v[0]["bank"].as_array().unwrap();
    assert!(bank.iter().all(|f| f["status"] == "verified"), "{bank:?}");
    let orders: Vec<u64> = bank.iter().map(|f| f["order"].as_u64().unwrap()).collect();
    assert_eq!(orders, vec![2, 2, 2]);
}

/// Every FDI specification shipped in `models/` runs through `fdic analyze`
/// and every filter of its bank verifies (the compliant model's position
/// residual with all seven poles at −10 included).
#[test]
fn every_shipped_specification_verifies() {
    let mut files = common::example_files();
    files.push("models/ema.ema".into());
    let mut specs = 0;
    for path in &files {
        let src = std::fs::read_to_string(path).unwrap();
        let file = fdic_grammar::parse(&src).unwrap();
        for spec in &file.specs {
            let name = spec.name.name.as_str();
            let (code, out, err) = run(&["analyze", path, "--spec", name, "--format", "json"]);
            let v: Value =
                serde_json::from_str(&out).unwrap_or_else(|e| panic!("{path} {name}: {e}\n{err}"));
            let bank = v[0]["bank"].as_array().unwrap();
            assert!(!bank.is_empty(), "{path} {name}");
            for f in bank {
                let row = f["row"].as_u64().unwrap();
                assert_eq!(
                    f["status"], "verified",
                    "{path} {name} row {row}: {}",
                    f["error"]
                );
            }
            // A report: exit 0 also with a failed row (synthesize exits 1).
            assert_eq!(code, 0, "{path} {name}: {err}");
            specs += 1;
        }
    }
    assert!(specs >= 13, "{specs} specifications");
}

/// `--certify`: every requested row of every specification of the shipped
/// models is checked by the independent oracle; where it decides, it
/// agrees, and the exit code says so.
#[test]
fn certify_checks_every_requested_row_with_the_oracle() {
    let mut files: Vec<String> = std::fs::read_dir("models/examples")
        .unwrap()
        .map(|e| e.unwrap().path().to_string_lossy().into_owned())
        .filter(|p| p.ends_with(".ema"))
        .filter(|p| std::fs::read_to_string(p).unwrap().contains("\nfdi "))
        .collect();
    files.sort();
    files.push("models/ema.ema".into());
    // (Rows outside what the oracle decides — an explicit stability margin
    // whose cancellations it does not impose, strong detection at a pole —
    // say why, and do not count.)
    let (mut decided, mut rows) = (0, 0);
    for f in &files {
        let (code, out, err) = run(&["analyze", f, "--certify", "--format", "json"]);
        assert_eq!(code, 0, "{f}: {err}");
        let v: Value = serde_json::from_str(&out).unwrap();
        for spec in v.as_array().unwrap() {
            for row in spec["requested"].as_array().unwrap() {
                let c = &row["certificate"];
                assert!(c.is_object(), "{f}: no certificate in {row}");
                if c["outside"].is_string() {
                    assert_eq!(c["conclusive"], false, "{f}: {row}");
                    continue;
                }
                rows += 1;
                if c["conclusive"] == true {
                    decided += 1;
                    assert_eq!(c["agrees"], true, "{f}: {row}");
                    assert_eq!(c["least_order"], row["least_order"], "{f}: {row}");
                }
            }
        }
    }
    assert!(
        decided * 10 >= rows * 9,
        "the oracle decided {decided} of {rows} rows"
    );
    let (code, text, _) = run(&["analyze", "models/ema.ema", "--spec", "Paper", "--certify"]);
    assert_eq!(code, 0);
    assert!(
        text.contains("certified by the oracle: least order 0"),
        "{text}"
    );
}

/// Every markdown table of every report has as many cells in each row as in
/// its header (cell text with `|` or line breaks is escaped).
#[test]
fn markdown_tables_keep_their_columns() {
    let mut files = vec!["models/ema.ema".to_string()];
    files.extend(common::example_files());
    for f in files {
        let (_, md, _) = common::run(&["analyze", &f, "--format", "markdown"]);
        let cells = |l: &str| {
            let b = l.as_bytes();
            (0..b.len())
                .filter(|&i| b[i] == b'|' && (i == 0 || b[i - 1] != b'\\'))
                .count()
        };
        let mut header: Option<usize> = None;
        for line in md.lines() {
            if line.starts_with('|') {
                match header {
                    None => header = Some(cells(line)),
                    Some(h) => assert_eq!(cells(line), h, "{f}: `{line}`"),
                }
            } else {
                header = None;
            }
        }
    }
}

/// A row no decoupling residual can meet strongly, decided by the bound on
/// the strong gains (no filter search): `f1` reaches `y1` through
/// `s/(s+1)`, and decoupling `f2` (gain 1 on `y2`) leaves `y1` alone, so
/// every residual's `R_f1(0)` is 0. The report names the fault with its
/// bound (zero to rounding); the same row with weak detection is feasible.
#[test]
fn strongly_infeasible_rows_name_the_fault_and_its_bound() {
    let model = "transfer Z (s) \"a zero at DC\" {\n    input f1, f2 : fault;\n    output y1, y2;\n    G = [s/(s+1), 0;\n         (s+2)/(s+3), 1];\n}\n";
    let dir = std::env::temp_dir().join(format!("fdic-strongbound-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("z.ema");
    let spec = |det: &str| {
        format!("{model}fdi S for Z \"s\" {{\n    signature [1, 0];\n{det}    stability_degree -3;\n}}\n")
    };
    std::fs::write(&path, spec("    detection strong at 0;\n")).unwrap();
    let p = path.to_str().unwrap();
    let (code, out, _) = common::run(&["analyze", p, "--format", "json"]);
    assert_eq!(code, 1, "{out}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    let x = &v[0]["requested"][0]["infeasibility"];
    let g = x["strong_gains"]
        .as_array()
        .expect("the strong bound decided");
    assert_eq!(g.len(), 1);
    assert_eq!(g[0]["fault"], "f1");
    assert!(g[0]["gain"].as_f64().unwrap() < 1e-12, "{g:?}");
    let (_, text, _) = common::run(&["analyze", p]);
    assert!(
        text.contains("strong detection: the largest gain any decoupled residual has at the test frequencies, per fault: f1"),
        "{text}"
    );
    std::fs::write(&path, spec("")).unwrap();
    let (code, out, err) = common::run(&["analyze", p]);
    assert_eq!(code, 0, "weakly the row is feasible:\n{out}{err}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// A row whose strong filter exists in exact arithmetic but not to double
/// precision (the flight-size bench model's row [1 0 1 1 0 1 0 1] at DC: the
/// best filter's coefficients are ~1e9 times its DC gain) is reported as
/// infeasible *numerically*, with the bound's joint gain, not as a zero of
/// every residual's fault response. Independently, the oracle (monomial
/// annihilators, `--certify`) finds filters that see each fault strongly.
#[test]
fn rows_lost_to_rounding_are_reported_as_numerically_infeasible() {
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/benches/models/flight22.ema"
    ))
    .unwrap();
    let model = &text[..text.find("fdi Flight22Strong").unwrap()];
    let dir = std::env::temp_dir().join(format!("fdic-numerical-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("f22.ema");
    std::fs::write(
        &path,
        format!("{model}fdi N for Flight22 {{\n    signature [1, 0, 1, 1, 0, 1, 0, 1];\n    detection strong at 0;\n    stability_degree -5;\n}}\n"),
    )
    .unwrap();
    let p = path.to_str().unwrap();
    let (code, out, _) = common::run(&["analyze", p, "--format", "json", "--certify"]);
    assert_eq!(code, 1, "{out}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    let row = &v[0]["requested"][0];
    let n = &row["infeasibility"]["numerical"];
    assert!(n["joint_gain"].as_f64().unwrap() >= 1.0, "{n}");
    assert!(n["coefficient_ratio"].as_f64().unwrap() > 1e6, "{n}");
    let gains = n["strong_gains"].as_array().unwrap();
    assert_eq!(gains.len(), 5);
    assert!(
        gains.iter().all(|g| g["gain"].as_f64().unwrap() >= 0.01),
        "{n}"
    );
    assert!(
        row["certificate"]["least_order"].as_u64().is_some(),
        "the oracle finds each fault seen strongly: {}",
        row["certificate"]
    );
    let (_, text, _) = common::run(&["analyze", p]);
    assert!(text.contains("infeasible numerically: a residual that decouples d1, d2, d3, f2, f5, f7 and sees every fault of the row strongly exists"), "{text}");
    assert!(
        !text.contains("a zero of every decoupled residual"),
        "{text}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// An infeasible row names the faults it decouples and the nearest feasible
/// signatures; each named signature is feasible when requested itself.
#[test]
fn infeasible_rows_name_the_nearest_feasible_signature() {
    let model = "transfer T (s) \"two faults on one channel, one on another\" {\n    input d : disturbance;\n    input f1 : fault;\n    input f2 : fault;\n    input f3 : fault;\n    output y1, y2;\n    G = [1/(s+1), 1/(s+1), 1/(s+1), 0;\n         0, 0, 0, 1/(s+2)];\n}\n";
    let dir = std::env::temp_dir().join(format!("fdic-nearest-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("t.ema");
    std::fs::write(
        &path,
        format!("{model}fdi S for T \"s\" {{\n    signature [1, 0, 0; 0, 1, 1];\n}}\n"),
    )
    .unwrap();
    let p = path.to_str().unwrap();
    let (code, out, _) = common::run(&["analyze", p, "--format", "json"]);
    assert_eq!(code, 1);
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    let rows = v[0]["requested"].as_array().unwrap();
    let x = &rows[1]["infeasibility"];
    assert_eq!(x["decoupled_faults"], serde_json::json!(["f1"]));
    assert_eq!(x["distance"], 1);
    let mut named = 0;
    for r in rows {
        for sig in r["infeasibility"]["nearest"].as_array().unwrap() {
            let bits: Vec<&str> = sig
                .as_str()
                .unwrap()
                .trim_matches(['[', ']'])
                .split(' ')
                .collect();
            let q = dir.join("q.ema");
            std::fs::write(
                &q,
                format!(
                    "{model}fdi Q for T \"q\" {{\n    signature check [{}];\n}}\n",
                    bits.join(", ")
                ),
            )
            .unwrap();
            let (code, out, err) = common::run(&["analyze", q.to_str().unwrap()]);
            assert_eq!(code, 0, "{sig} was named feasible:\n{out}{err}");
            named += 1;
        }
    }
    assert!(named >= 2);
    let _ = std::fs::remove_dir_all(&dir);
}

/// The isolability section: the achieved signature matrix by fault name,
/// the pairs it cannot tell apart, and the peak gains, which match the
/// transfer functions worked out by hand.
#[test]
fn isolability_table_names_faults_it_cannot_tell_apart() {
    let dir = std::env::temp_dir().join(format!("fdic-iso-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("iso.ema");
    std::fs::write(
        &path,
        "transfer T (s) \"f1 and f2 on one channel\" {\n    input f1 : fault;\n    input f2 : fault;\n    input f3 : fault;\n    output y1, y2;\n    G = [1/(s+1), 1/(s+1), 0;\n         0, 0, 2/(s+2)];\n}\nfdi S for T \"s\" {\n    signature [1, 1, 0; 0, 0, 1];\n    poles -1;\n}\n",
    )
    .unwrap();
    let p = path.to_str().unwrap();
    let (code, text, err) = common::run(&["analyze", p]);
    assert_eq!(code, 0, "{err}");
    assert!(
        text.contains("all pairs but f1/f2 (same signature column)"),
        "{text}"
    );
    let (_, out, _) = common::run(&["analyze", p, "--format", "json"]);
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    let iso = &v[0]["isolability"];
    assert_eq!(iso["faults"], serde_json::json!(["f1", "f2", "f3"]));
    assert_eq!(iso["isolable"][0][1], false);
    assert_eq!(iso["isolable"][0][2], true);
    assert_eq!(iso["detectable"], serde_json::json!([true, true, true]));
    // Each residual's gains: its faults' channels have equal peaks (f1 and
    // f2 enter through the same transfer function), the decoupled one zero.
    let g = &iso["gains"];
    let (a, b) = (g[0][0].as_f64().unwrap(), g[0][1].as_f64().unwrap());
    assert!(a > 0.0 && (a - b).abs() <= 1e-9 * a, "{g}");
    assert!(g[0][2].as_f64().unwrap().abs() <= 1e-9 * a, "{g}");
    assert!(g[1][0].as_f64().unwrap().abs() <= 1e-9, "{g}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn several_tolerances_in_one_statement() {
    let dir = std::env::temp_dir().join(format!("fdic-tol-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("tol.ema");
    std::fs::write(
        &path,
        "transfer T (s) {\n    input u : control;\n    input f : fault;\n    output y1, y2;\n    G = [ 1/(s+1), 1/(s+2); 1/(s+3), 0 ];\n}\n\
         fdi Two for T {\n    signature [1];\n    tolerance atol = 1e-6, fd_gain_tol = 1e-3, rank = qr;\n}\n\
         fdi Bad for T {\n    signature [1];\n    tolerance atol = 1e-6, fd_gian_tol = 1e-3;\n}\n",
    )
    .unwrap();
    let p = path.to_str().unwrap();
    let (code, out, err) = run(&["analyze", p, "--spec", "Two"]);
    assert_eq!(code, 0, "{err}");
    assert!(
        out.contains("atol(A,B,C,D) = 1e-6")
            && out.contains("fd_gain_tol = 1e-3")
            && out.contains("column-pivoted qr"),
        "{out}"
    );
    let (code, _, err) = run(&["analyze", p, "--spec", "Bad"]);
    assert_ne!(code, 0);
    assert!(
        err.contains("unknown tolerance `fd_gian_tol`") && err.contains("13:28"),
        "{err}"
    );
}
