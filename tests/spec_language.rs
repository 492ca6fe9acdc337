//! The FDI specification language beyond the shipped models: complex poles,
//! units on poles and frequencies, discrete-time regions, the stability
//! margin apart from the stability degree, a control treated as a
//! disturbance, and the errors for each.

use serde_json::Value;

mod common;
use common::run;

/// Write `src` to a temporary file; the path.
fn temp(name: &str, src: &str) -> std::path::PathBuf {
    let p = std::env::temp_dir().join(format!("fdic-{name}-{}.ema", std::process::id()));
    std::fs::write(&p, src).unwrap();
    p
}

const LAG2: &str = "transfer Lag2 (s) \"a second-order lag on the control, a sensor fault\" {
    input u : control;
    input f : fault;
    output y;
    G = [ 1/((s+1)*(s+2)), 1 ];
}
";

fn analyze_json(path: &std::path::Path, spec: &str) -> (i32, Value, String) {
    let (code, out, err) = run(&[
        "analyze",
        path.to_str().unwrap(),
        "--spec",
        spec,
        "--format",
        "json",
    ]);
    let v = serde_json::from_str(&out).unwrap_or(Value::Null);
    (code, v, err)
}

fn poles_of(report: &Value) -> Vec<(f64, f64)> {
    report[0]["bank"][0]["poles"]
        .as_array()
        .unwrap()
        .iter()
        .map(|z| (z["re"].as_f64().unwrap(), z["im"].as_f64().unwrap()))
        .collect()
}

#[test]
fn complex_poles_are_placed_exactly() {
    let p = temp(
        "cplx",
        &format!("{LAG2}fdi C for Lag2 {{ signature [1]; poles -3+2i, -3-2i; }}\n"),
    );
    let (code, v, err) = analyze_json(&p, "C");
    assert_eq!(code, 0, "{err}");
    let f = &v[0]["bank"][0];
    assert_eq!(f["status"], "verified", "{f}");
    assert_eq!(f["order"], 2);
    let mut poles = poles_of(&v);
    poles.sort_by(|a, b| a.1.total_cmp(&b.1));
    assert_eq!(poles, vec![(-3.0, -2.0), (-3.0, 2.0)]);
    // A complex pole without its conjugate is an error with a hint.
    let p = temp(
        "cplx1",
        &format!("{LAG2}fdi C for Lag2 {{ signature [1]; poles -3+2i, -1; }}\n"),
    );
    let (code, _, err) = analyze_json(&p, "C");
    assert_eq!(code, 1);
    assert!(err.contains("has no complex conjugate"), "{err}");
    // Imaginary numbers belong to poles only.
    let p = temp(
        "cplx2",
        "model M { state x; input u : control; output y = x; der(x) = -x + 2i*u; }\n",
    );
    let (code, _, err) = run(&["check", p.to_str().unwrap()]);
    assert_eq!(code, 1);
    assert!(err.contains("E0118") && err.contains("imaginary"), "{err}");
}

#[test]
fn units_of_poles_and_frequencies() {
    let p = temp(
        "units",
        &format!(
            "{LAG2}fdi U for Lag2 {{ signature [1]; poles -0.5 [Hz], -3 [rad/s]; }}\n\
             fdi S for Lag2 {{ signature [1]; detection strong at 0.5 [Hz]; }}\n\
             fdi Bad for Lag2 {{ signature [1]; poles -2 [kg], -3; }}\n"
        ),
    );
    let (code, v, err) = analyze_json(&p, "U");
    assert_eq!(code, 0, "{err}");
    let mut re: Vec<f64> = poles_of(&v).iter().map(|z| z.0).collect();
    re.sort_by(f64::total_cmp);
    assert!(
        (re[0] + std::f64::consts::PI).abs() < 1e-12 && (re[1] + 3.0).abs() < 1e-12,
        "{re:?}"
    );
    let (code, v, err) = analyze_json(&p, "S");
    assert_eq!(code, 0, "{err}");
    let w = v[0]["options"]["fd_freq"][0].as_f64().unwrap();
    assert!((w - std::f64::consts::PI).abs() < 1e-12, "{w}");
    let (code, _, err) = analyze_json(&p, "Bad");
    assert_ne!(code, 0);
    assert!(
        err.contains("not a frequency") && err.contains("[Hz]"),
        "{err}"
    );
}

#[test]
fn discrete_time_regions_are_the_unit_disc() {
    let src = std::fs::read_to_string("models/examples/discrete_tf.ema").unwrap()
        + "fdi Z for DiscreteLag { signature [1]; poles 0.5; }\n\
           fdi Zdeg for DiscreteLag { signature [1]; stability_degree 0.3; }\n\
           fdi Zunit for DiscreteLag { signature [1]; poles 0.5 [rad/s]; }\n\
           fdi Zout for DiscreteLag { signature [1]; stability_degree -2; }\n";
    let p = temp("disc", &src);
    let (code, v, err) = analyze_json(&p, "Z");
    assert_eq!(code, 0, "{err}");
    assert_eq!(v[0]["bank"][0]["status"], "verified", "{}", v[0]["bank"][0]);
    assert_eq!(poles_of(&v), vec![(0.5, 0.0)]);
    let (code, v, err) = analyze_json(&p, "Zdeg");
    assert_eq!(code, 0, "{err}");
    assert!(poles_of(&v)
        .iter()
        .all(|z| (z.0 * z.0 + z.1 * z.1).sqrt() <= 0.3 + 1e-12));
    let (code, _, err) = analyze_json(&p, "Zunit");
    assert_eq!(code, 1);
    assert!(err.contains("discrete-time filter has no unit"), "{err}");
    let (code, _, err) = analyze_json(&p, "Zout");
    assert_eq!(code, 1);
    assert!(err.contains("radius in [0, 1)"), "{err}");
}

/// `stability_margin` is Varga's `smarg`: the internal form's poles beyond
/// it are cancelled by the filter (a higher least order); `stability_degree`
/// alone only places the filter's own poles.
#[test]
fn stability_margin_constrains_the_internal_form() {
    let src = "transfer SlowFault (s) \"a slow fault channel\" {
    input u : control;
    input f : fault;
    output y;
    G = [ 1/(s+5), 1/(s+1) ];
}
fdi Deg for SlowFault { signature [1]; stability_degree -3; }
fdi Marg for SlowFault { signature [1]; stability_degree -3; stability_margin -2; }
fdi Wrong for SlowFault { signature [1]; stability_degree -1; stability_margin -2; }
";
    let p = temp("smarg", src);
    let (code, v, err) = analyze_json(&p, "Deg");
    assert_eq!(code, 0, "{err}");
    assert_eq!(v[0]["bank"][0]["order"], 1);
    let (code, v, err) = analyze_json(&p, "Marg");
    assert_eq!(code, 0, "{err}");
    let f = &v[0]["bank"][0];
    assert_eq!(f["status"], "verified", "{f}");
    // The pole at -1 of the fault channel is cancelled: R_f = c/(s+5)·…
    let checks = f["checks"].as_array().unwrap();
    let r = checks
        .iter()
        .find(|c| c["kind"] == "internal_stability")
        .expect("R checked");
    assert_eq!(r["passed"], true);
    assert!(r["value"].as_f64().unwrap() <= -2.0, "{r}");
    let (code, _, err) = analyze_json(&p, "Wrong");
    assert_eq!(code, 1);
    assert!(err.contains("outside the stability margin"), "{err}");
}

#[test]
fn a_control_listed_as_a_disturbance_leaves_the_known_inputs() {
    let src = std::fs::read_to_string("models/examples/lecture6.ema").unwrap()
        + "fdi AllUnknown for Lecture6 { disturbances u, d; signature [1]; }\n";
    let p = temp("dist", &src);
    let (code, v, _) = analyze_json(&p, "AllUnknown");
    assert!(code == 0 || code == 1);
    assert_eq!(
        v[0]["known"].as_array().unwrap().len(),
        0,
        "{}",
        v[0]["known"]
    );
    assert_eq!(v[0]["disturbances"], serde_json::json!(["u", "d"]));
}

/// `signature check ...;` gives the same row analysis as the synthesizing
/// form (feasibility, nullspace dimension, minimal indices, least order) on
/// every shipped specification, synthesizes no filter, and `fdic
/// synthesize` refuses it.
#[test]
fn signature_check_analyses_without_synthesis() {
    let mut files = common::example_files();
    files.push("models/ema.ema".into());
    let mut compared = 0;
    for path in &files {
        let src = std::fs::read_to_string(path).unwrap();
        if !src.contains("\nfdi ") {
            continue;
        }
        let checked: String = src
            .lines()
            .map(|l| match l.trim_start().strip_prefix("signature ") {
                Some(rest) => format!("    signature check {rest}"),
                None => l.to_string(),
            })
            .collect::<Vec<_>>()
            .join("\n");
        let tmp = temp(&format!("check-{compared}"), &checked);
        let full = run(&["analyze", path, "--format", "json"]);
        let chk = run(&["analyze", tmp.to_str().unwrap(), "--format", "json"]);
        assert_eq!(full.0, 0, "{path}: {}", full.2);
        assert_eq!(chk.0, 0, "{path}: {}", chk.2);
        let (f, c): (Value, Value) = (
            serde_json::from_str(&full.1).unwrap(),
            serde_json::from_str(&chk.1).unwrap(),
        );
        for (fs, cs) in f.as_array().unwrap().iter().zip(c.as_array().unwrap()) {
            assert_eq!(fs["requested"], cs["requested"], "{path} {}", fs["spec"]);
            // A specification without a `signature` statement (model
            // matching, `match M_r;`) has nothing the rewrite turns into a check.
            let name = fs["spec"].as_str().unwrap();
            let block = src
                .split("\nfdi ")
                .find(|b| b.starts_with(&format!("{name} ")))
                .unwrap_or_default();
            if !block
                .split('}')
                .next()
                .unwrap_or_default()
                .contains("signature ")
            {
                continue;
            }
            assert_eq!(cs["check"], true);
            assert_eq!(fs["check"], false);
            assert!(cs["bank"].as_array().unwrap().is_empty());
            assert!(!fs["bank"].as_array().unwrap().is_empty());
            let spec = cs["spec"].as_str().unwrap();
            let dir = std::env::temp_dir().join(format!("fdic-check-out-{}", std::process::id()));
            let (code, _, err) = run(&[
                "synthesize",
                tmp.to_str().unwrap(),
                "--spec",
                spec,
                "--out",
                dir.to_str().unwrap(),
            ]);
            assert_eq!(code, 2, "{path} {spec}");
            assert!(err.contains("signature check"), "{err}");
            compared += 1;
        }
    }
    assert!(compared >= 13, "{compared} specifications");
}

/// A fixed signature is checked row by row: the achievable signatures (a
/// search over the subsets of the faults) are computed only when asked.
/// Eighteen sensor faults on a static plant: the identity bank, no list.
#[test]
fn achievable_signatures_only_when_asked() {
    let n = 18;
    let names = |p: &str| {
        (1..=n)
            .map(|i| format!("{p}{i}"))
            .collect::<Vec<_>>()
            .join(", ")
    };
    let row = |i: usize| {
        (0..n)
            .map(|j| if i == j { "1" } else { "0" })
            .collect::<Vec<_>>()
            .join(", ")
    };
    // y = [I; 1ᵀ] u + [I; 0] f: each sensor fault seen against the sum.
    let mut d = Vec::new();
    for i in 0..n {
        d.push(format!("{}, {}", row(i), row(i)));
    }
    d.push(format!(
        "{}, {}",
        vec!["1"; n].join(", "),
        vec!["0"; n].join(", ")
    ));
    let src = format!(
        "linear Static {{\n    input {} : control;\n    input {} : fault;\n    output {}, ysum;\n    A = [0];\n    B = [{}];\n    C = [{}];\n    D = [{}];\n}}\n\nfdi Bank for Static {{\n    signature identity;\n}}\n",
        names("u"),
        names("f"),
        names("y"),
        vec!["0"; 2 * n].join(", "),
        vec!["0"; n + 1].join("; "),
        d.join("; "),
    );
    let p = temp("eighteen", &src);
    let (code, v, err) = analyze_json(&p, "Bank");
    assert_eq!(code, 0, "{err}");
    let r = &v[0];
    assert!(r["achievable"].as_array().unwrap().is_empty());
    assert!(
        r["achievable_note"]
            .as_str()
            .unwrap()
            .contains("only when asked"),
        "{r}"
    );
    let rows = r["requested"].as_array().unwrap();
    assert_eq!(rows.len(), n);
    assert!(rows.iter().all(|x| x["feasible"] == true));
    let bank = r["bank"].as_array().unwrap();
    assert!(bank.iter().all(|f| f["status"] == "verified"), "{bank:?}");
}

/// Faults declared on a `linear` block (`fault f : actuator(u);`, `fault f :
/// sensor(y);`) are the block with the fault columns written out: the same
/// linearization, the same analysis, the same filters.
#[test]
fn faults_on_linear_blocks_are_their_columns() {
    let declared = "linear P {
    input u1, u2 : control;
    input d : disturbance;
    fault fa : actuator(u1) \"first actuator\";
    fault fs [-] : sensor(y2);
    output y1, y2, y3;
    A = [-1, 1, 0; 0, -2, 1; 0, 0, -3];
    B = [1, 0, 0.5; 0, 1, 0; 1, 1, 0];
    C = [1, 0, 0; 0, 1, 0; 0, 0, 1];
    D = [0, 0, 0; 0.2, 0, 0; 0, 0, 0];
}
fdi S for P {
    signature [1, 0; 0, 1];
}
";
    let explicit = "linear P {
    input u1, u2 : control;
    input d : disturbance;
    input fa, fs : fault;
    output y1, y2, y3;
    A = [-1, 1, 0; 0, -2, 1; 0, 0, -3];
    B = [1, 0, 0.5, 1, 0; 0, 1, 0, 0, 0; 1, 1, 0, 1, 0];
    C = [1, 0, 0; 0, 1, 0; 0, 0, 1];
    D = [0, 0, 0, 0, 0; 0.2, 0, 0, 0.2, 1; 0, 0, 0, 0, 0];
}
fdi S for P {
    signature [1, 0; 0, 1];
}
";
    let (a, b) = (
        temp("faults-declared", declared),
        temp("faults-explicit", explicit),
    );
    let lin = |p: &std::path::Path| {
        let (code, out, err) = run(&[
            "linearize",
            "--model",
            "P",
            p.to_str().unwrap(),
            "--format",
            "json",
        ]);
        assert_eq!(code, 0, "{err}");
        serde_json::from_str::<Value>(&out).unwrap()["system"].clone()
    };
    assert_eq!(lin(&a), lin(&b));
    let (ca, ra, ea) = analyze_json(&a, "S");
    let (cb, rb, eb) = analyze_json(&b, "S");
    assert_eq!((ca, cb), (0, 0), "{ea}{eb}");
    assert_eq!(ra[0]["requested"], rb[0]["requested"]);
    for (fa, fb) in ra[0]["bank"]
        .as_array()
        .unwrap()
        .iter()
        .zip(rb[0]["bank"].as_array().unwrap())
    {
        assert_eq!(fa["status"], "verified");
        assert_eq!(fa["order"], fb["order"]);
        assert_eq!(fa["dc_gains"], fb["dc_gains"]);
    }
    // Errors: an unknown target, a sensor fault on an input, an unknown kind.
    for (bad, needle) in [
        (
            "fault fx : actuator(u9);",
            "`u9` is not an input of this block",
        ),
        (
            "fault fx : sensor(u1);",
            "`u1` is not an output of this block",
        ),
        ("fault fx : acuator(u1);", "unknown fault kind `acuator`"),
    ] {
        let src = declared.replace("fault fs [-] : sensor(y2);", bad);
        let p = temp("faults-bad", &src);
        let (code, _, err) = run(&["check", p.to_str().unwrap()]);
        assert_ne!(code, 0, "{bad}");
        assert!(err.contains(needle), "{bad}: {err}");
    }
}

/// A statement whose keyword is right but whose form is not is a syntax
/// error of that statement (E0001, with its form for an FDI statement), not
/// "not a statement of …" (E0002).
#[test]
fn malformed_known_statements_say_so() {
    let dir = std::env::temp_dir().join(format!("fdic-malformed-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let model = "model M {\n    parameter k = 1;\n    input u : control;\n    input f : fault;\n    state x;\n    output y = x;\n    der(x) = -k*x + u + f;\n}\n";
    for (extra, code, says) in [
        (
            "fdi S for M {\n    signature check;\n}\n",
            "E0001",
            "`signature check achievable;`",
        ),
        (
            "modelset E for M {\n    samples;\n}\n",
            "E0001",
            "this `samples` statement does not parse",
        ),
        (
            "fdi S for M {\n    thresold = 3;\n}\n",
            "E0002",
            "not a statement of an FDI specification",
        ),
    ] {
        let path = dir.join("m.ema");
        std::fs::write(&path, format!("{model}{extra}")).unwrap();
        let (code_out, _, err) = common::run(&["check", path.to_str().unwrap()]);
        assert_ne!(code_out, 0, "{extra}");
        assert!(err.contains(code), "{extra}: {err}");
        assert!(err.contains(says), "{extra}: {err}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}
