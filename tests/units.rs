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
