//! Units mean one thing everywhere: a parameter in non-SI units gets the
//! same model from `relative()`, `uniform()` and model-set variants as the
//! same parameter in SI, and a parameter without a unit is dimensionless
//! (checked, with a hint), not a wildcard.

mod common;
use common::run;

/// A tank whose area is in `AREA_UNIT` (`cm^2` or `m^2`), written with
/// `AREA` (its nominal value in that unit) and the uncertain range `RANGE`.
const TANK: &str = r#"model Tank "one tank" {
    parameter A1 [AREA_UNIT] = AREA;
    parameter a1 [cm^2] = 0.071;
    parameter g [m/s^2] = 9.81;
    parameter k [cm^3/s/V] = 3.33;
    state h [cm];
    input v [V] : control;
    input f [cm] : fault;
    output y [cm] = h + f;
    output yv [V] = v;
    der(h) = (k*v - a1*sqrt(2*g*h))/A1;
    trim op { fix h = 12.4 [cm]; free v = 3 [V]; }
}
fdi Level for Tank "the level sensor" {
    signature [1];
    sample_time 100 [ms];
}
scenario Quiet for Tank "fault-free" {
    duration 60 [s];
    integrator rk4, step = 10 [ms];
    start op;
    input v = 3.327 [V] + 0.2 [V]*sin(0.1*t/1 [s]);
    noise y = 0.01 [cm];
    uncertain A1 = RANGE;
    monitor Level;
}
scenario Bias for Tank "a level sensor bias at 30 s" {
    extends Quiet;
    fault f = bias(0.5 [cm]) at 30 [s];
}
"#;

fn tank(unit: &str, area: &str, range: &str) -> String {
    TANK.replace("AREA_UNIT", unit)
        .replace("AREA", area)
        .replace("RANGE", range)
}

/// `validate --runs 4 --format json` of the tank as written: the largest
/// fault-free θ per residual and each fault run's detection time.
fn validated(name: &str, src: &str) -> (Vec<f64>, Vec<Option<f64>>) {
    let d = std::env::temp_dir().join(format!("fdic-units-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    let f = d.join("tank.ema");
    std::fs::write(&f, src).unwrap();
    let (code, out, err) = run(&[
        "validate",
        f.to_str().unwrap(),
        "--spec",
        "Level",
        "--runs",
        "4",
        "--format",
        "json",
    ]);
    assert!(code == 0 || code == 1, "{name}: {err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    let peak = v["peak_theta"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    let det = v["outcomes"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|o| !o["faults"].as_array().unwrap().is_empty())
        .map(|o| o["detection_time"].as_f64())
        .collect();
    (peak, det)
}

fn close(a: &[f64], b: &[f64]) -> bool {
    a.len() == b.len()
        && a.iter()
            .zip(b)
            .all(|(x, y)| (x - y).abs() <= 1e-9 * x.abs().max(y.abs()).max(1e-300))
}

#[test]
fn relative_ranges_on_non_si_parameters_are_factors_of_the_nominal() {
    // relative(1, 1): every Monte Carlo run is the nominal one.
    let (peak_one, det_one) = validated("one", &tank("cm^2", "28", "relative(1, 1)"));
    let (peak_nom, det_nom) = validated("nom", &tank("cm^2", "28", "uniform(28, 28)"));
    assert!(close(&peak_one, &peak_nom), "{peak_one:?} vs {peak_nom:?}");
    assert_eq!(det_one, det_nom);
    assert!(
        det_one.iter().all(Option::is_some),
        "the bias is detected in every run"
    );
    // The same draws in other units: cm² and m², as factors or as bounds
    // (bare numbers in the parameter's unit, or numbers with units).
    let runs = [
        validated("rel-cm", &tank("cm^2", "28", "relative(0.8, 1.2)")),
        validated("rel-m", &tank("m^2", "0.0028", "relative(0.8, 1.2)")),
        validated("uni-cm", &tank("cm^2", "28", "uniform(22.4, 33.6)")),
        validated("uni-m", &tank("m^2", "0.0028", "uniform(0.00224, 0.00336)")),
        validated(
            "uni-unit",
            &tank("cm^2", "28", "uniform(22.4 [cm^2], 33.6 [cm^2])"),
        ),
    ];
    for (k, (peak, det)) in runs.iter().enumerate() {
        assert!(
            close(peak, &runs[0].0),
            "variant {k}: {peak:?} vs {:?}",
            runs[0].0
        );
        let (a, b): (Vec<f64>, Vec<f64>) = det
            .iter()
            .zip(&runs[0].1)
            .map(|(x, y)| (x.unwrap_or(-1.0), y.unwrap_or(-1.0)))
            .unzip();
        assert!(close(&a, &b), "variant {k}: {det:?} vs {:?}", runs[0].1);
    }
    // A bound in the wrong dimension is an error, not a silent rescale.
    let d = std::env::temp_dir().join(format!("fdic-units-bad-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    let f = d.join("tank.ema");
    std::fs::write(&f, tank("cm^2", "28", "uniform(22 [cm], 33 [cm])")).unwrap();
    let (code, _, err) = run(&["check", f.to_str().unwrap()]);
    assert_ne!(code, 0);
    assert!(err.contains("E0202") && err.contains("A1"), "{err}");
}

#[test]
fn a_parameter_without_a_unit_is_dimensionless() {
    let src = r#"model Bad "a unitless gain" {
    parameter k = 2;
    parameter A [m^2] = 1;
    state h [m];
    input v [V] : control;
    input q [m^3/s] : control;
    output y [m] = h;
    der(h) = (k*v + q)/A;
}
model Good "the gain with its unit" {
    parameter k [m^3/s/V] = 2;
    parameter n = 3;
    parameter A [m^2] = 1;
    state h [m];
    input v [V] : control;
    input q [m^3/s] : control;
    output y [m] = h;
    der(h) = (n*k*v + q)/A;
}
"#;
    let d = std::env::temp_dir().join(format!("fdic-units-bare-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    let f = d.join("gain.ema");
    std::fs::write(&f, src).unwrap();
    let (code, _, err) = run(&["check", f.to_str().unwrap()]);
    assert_ne!(code, 0);
    assert_eq!(
        err.matches("E0202").count(),
        1,
        "one error, no cascade: {err}"
    );
    assert!(err.contains("`k` is declared without a unit"), "{err}");
    assert!(err.contains("gain.ema:8:"), "at the sum: {err}");
    // A dimensionless bare parameter is fine where a number is.
    std::fs::write(&f, &src[src.find("model Good").unwrap()..]).unwrap();
    let (code, _, err) = run(&["check", f.to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
}

/// Two tanks that differ only in the units their level and flow are
/// written in (`m`, `m^3/s`) versus (`cm`, `L/min`): the same physics.
fn tank_in(level: &str, flow: &str, level_scale: f64, flow_scale: f64) -> String {
    format!(
        r#"model Tank2 "two tanks in series" {{
    parameter A [m^2] = 0.02;
    parameter k [m^2/s] = 0.004;
    state h1 [m];
    state h2 [m];
    input q [{flow}] : control;
    input f1 [{level}] : fault;
    input f2 [{level}] : fault;
    output y1 [{level}] = h1 + f1;
    output y2 [{level}] = h2 + f2;
    output yq [{flow}] = q;
    der(h1) = (q - k*(h1 - h2)) / A;
    der(h2) = (k*(h1 - h2) - k*h2) / A;
    operating_point op {{ h1 = {h1}; h2 = {h2}; q = {q}; }}
}}
fdi Iso for Tank2 {{
    signature identity;
}}
"#,
        h1 = 0.2 / level_scale,
        h2 = 0.1 / level_scale,
        q = 0.0004 / flow_scale,
    )
}

fn synthesized(src: &str, name: &str, units: &str) -> serde_json::Value {
    let dir =
        std::env::temp_dir().join(format!("fdic-units-{name}-{units}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join("tank.ema");
    std::fs::write(&p, src).unwrap();
    let (code, out, err) = run(&[
        "synthesize",
        p.to_str().unwrap(),
        "--spec",
        "Iso",
        "--units",
        units,
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{out}{err}");
    assert!(
        out.contains(if units == "si" {
            "units: SI ("
        } else {
            "units: as declared ("
        }),
        "{out}"
    );
    let m = std::fs::read_to_string(dir.join("Iso.m")).unwrap();
    assert!(
        m.contains(if units == "si" {
            "in SI units:"
        } else {
            "in declared units:"
        }),
        "{m}"
    );
    serde_json::from_str(&std::fs::read_to_string(dir.join("Iso.json")).unwrap()).unwrap()
}

fn matrix(v: &serde_json::Value) -> Vec<Vec<f64>> {
    v.as_array()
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

/// Metamorphic: writing the level in cm and the flow in L/min changes no
/// SI answer (D of every filter, DC gains, the internal form), and with
/// `--units declared` each filter reads the declared values: its input
/// columns scale by the unit's SI value (`Q_cm = Q_m · diag(scale)`), a
/// DC gain is per declared unit of the fault (`× scale_f`).
#[test]
fn declared_units_scale_the_filters_inputs_and_the_gains_per_fault() {
    let si = tank_in("m", "m^3/s", 1.0, 1.0);
    let (cm, lpm) = (0.01, 1e-3 / 60.0);
    let other = tank_in("cm", "L/min", cm, lpm);
    let a = synthesized(&si, "si", "si");
    let b = synthesized(&other, "other", "si");
    let c = synthesized(&other, "other", "declared");
    assert_eq!(a["units"], "si");
    assert_eq!(c["units"], "declared");
    // Inputs of Q: y1, y2, yq, q (measured, then known); scales per column.
    let scales = [cm, cm, lpm, lpm];
    let fault_scales = [cm, cm];
    let rows = a["filters"].as_array().unwrap().len();
    assert_eq!(rows, 2);
    for k in 0..rows {
        let (fa, fb, fc) = (&a["filters"][k], &b["filters"][k], &c["filters"][k]);
        let (da, db, dc) = (
            matrix(&fa["filter"]["D"]),
            matrix(&fb["filter"]["D"]),
            matrix(&fc["filter"]["D"]),
        );
        for j in 0..4 {
            let tol = 1e-9 * da[0].iter().fold(0.0f64, |m, x| m.max(x.abs()));
            assert!(
                (da[0][j] - db[0][j]).abs() <= tol,
                "row {k} col {j}: {da:?} vs {db:?}"
            );
            assert!(
                (dc[0][j] - da[0][j] * scales[j]).abs() <= tol * scales[j].max(1.0),
                "row {k} col {j}: {dc:?} vs {da:?}·{}",
                scales[j]
            );
        }
        let ga = &a["report"]["bank"][k]["dc_gains"];
        let gc = &c["report"]["bank"][k]["dc_gains"];
        for j in 0..2 {
            let (x, y) = (ga[j].as_f64().unwrap(), gc[j].as_f64().unwrap());
            assert!(
                (y - x * fault_scales[j]).abs() <= 1e-9 * x.abs().max(1e-300) + 1e-15,
                "{x} {y}"
            );
        }
        assert_eq!(fc["internal_form"]["inputs"][0], "f1");
        // R's D (or its DC) scales the same way per fault column.
        let (ra, rc) = (
            matrix(&fa["internal_form"]["D"]),
            matrix(&fc["internal_form"]["D"]),
        );
        for j in 0..2 {
            assert!((rc[0][j] - ra[0][j] * fault_scales[j]).abs() <= 1e-9 * ra[0][j].abs() + 1e-15);
        }
    }
}
