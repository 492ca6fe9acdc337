//! Robust tuning of the free combination over model sets: a known answer
//! found by brute force outside the implementation, the EMA detection
//! filter and its redundant-sensor variant, and the language's errors.

use serde_json::Value;

mod common;
use common::run;

fn temp(name: &str, src: &str) -> std::path::PathBuf {
    let p = std::env::temp_dir().join(format!("fdic-tune-{name}-{}.ema", std::process::id()));
    std::fs::write(&p, src).unwrap();
    p
}

fn analyze(path: &str, spec: &str) -> (i32, Value, String) {
    let (code, out, err) = run(&["analyze", path, "--spec", spec, "--format", "json"]);
    let v: Value = serde_json::from_str(&out).unwrap_or(Value::Null);
    let v = if v.is_array() { v[0].clone() } else { v };
    (code, v, err)
}

/// Three sensors of one state with gains `k_i` (nominal 1): every static
/// `h = (a, b, −a−b)` decouples the nominal model and sees each fault with
/// DC gain `h_i`; on a member the residual leaks
/// `|Σ h_i k_i| |G(jω)|`, `G = 1/(s+1)`, largest at the grid's lowest
/// frequency. The ratio to the smallest `|h_i|` is scale-free: a function of
/// the direction of `(a, b)` only, minimized here by brute force.
const TRIPLE: &str = r#"
model Triple "one state, three sensors of uncertain gain" {
    parameter k1 = 1;
    parameter k2 = 1;
    parameter k3 = 1;
    input u [V] : control;
    state x;
    output y1 = k1*x;
    output y2 = k2*x;
    output y3 = k3*x;
    fault f1 : sensor(y1);
    fault f2 : sensor(y2);
    fault f3 : sensor(y3);
    der(x) = -x + u;
    operating_point rest { x = 0; u = 0; }
}

modelset Gains for Triple "three named variants" {
    variant a { k1 = 1.3; k2 = 0.9; }
    variant b { k2 = 1.05; }
    variant c { k3 = 0.98; k1 = 1.02; }
}

fdi Plain for Triple {
    at rest;
    signature [1, 1, 1];
}

fdi Tuned for Triple {
    at rest;
    signature [1, 1, 1];
    tune over Gains, frequencies = 40, from = 0.01 [rad/s], to = 100 [rad/s];
}
"#;

const MEMBERS: [[f64; 3]; 4] = [
    [1.0, 1.0, 1.0],
    [1.3, 0.9, 1.0],
    [1.0, 1.05, 1.0],
    [1.02, 1.0, 0.98],
];

/// The ratio of `h = (cos θ, sin θ, −cos θ − sin θ)`, written from the
/// model's equations (not through the compiler).
fn ratio(theta: f64) -> f64 {
    let h = [theta.cos(), theta.sin(), -theta.cos() - theta.sin()];
    let g = 1.0 / (1.0f64 + 0.01 * 0.01).sqrt();
    let leak = MEMBERS
        .iter()
        .map(|k| (h[0] * k[0] + h[1] * k[1] + h[2] * k[2]).abs() * g)
        .fold(0.0, f64::max);
    let gain = h.iter().map(|x| x.abs()).fold(f64::INFINITY, f64::min);
    leak / gain
}

/// The smallest ratio over the directions whose signs are `signs` (the
/// tuning keeps the untuned filter's sign of each fault gain): a fine grid
/// of the circle, then golden-section refinement around the best point.
fn brute_force(signs: [f64; 3]) -> f64 {
    let ok = |t: f64| {
        let h = [t.cos(), t.sin(), -t.cos() - t.sin()];
        (0..3).all(|i| h[i] * signs[i] > 0.0)
    };
    let n = 200_000;
    let step = std::f64::consts::TAU / n as f64;
    let (mut best, mut at) = (f64::INFINITY, 0.0);
    for i in 0..n {
        let t = i as f64 * step;
        if ok(t) && ratio(t) < best {
            best = ratio(t);
            at = t;
        }
    }
    let (mut a, mut b) = (at - step, at + step);
    let phi = (5f64.sqrt() - 1.0) / 2.0;
    for _ in 0..200 {
        let (c, d) = (b - phi * (b - a), a + phi * (b - a));
        if ratio(c) < ratio(d) {
            b = d;
        } else {
            a = c;
        }
    }
    best.min(ratio(0.5 * (a + b)))
}

#[test]
fn the_tuned_static_combination_matches_brute_force() {
    let p = temp("triple", TRIPLE);
    let path = p.to_str().unwrap();
    let (code, plain, err) = analyze(path, "Plain");
    assert_eq!(code, 0, "{err}");
    let (code, tuned, err) = analyze(path, "Tuned");
    assert_eq!(code, 0, "{err}");
    let f = &tuned["bank"][0];
    assert_eq!(f["status"], "verified");
    assert_eq!(f["order"], 0, "a static residual");
    let t = &f["tuning"];
    assert_eq!(
        t["status"].as_str().unwrap().split(' ').next(),
        Some("Solved")
    );
    assert_eq!(t["dimension"], 2);
    assert_eq!(t["members"], 4);
    assert!(t["applied"].as_bool().unwrap(), "{t}");
    // The sign pattern the tuning keeps: the untuned filter's DC gains.
    let dc = |r: &Value| -> Vec<f64> {
        r["bank"][0]["dc_gains"]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap())
            .collect()
    };
    let g0 = dc(&plain);
    let signs = [g0[0].signum(), g0[1].signum(), g0[2].signum()];
    let expected = brute_force(signs);
    let got = t["after"]["ratio"].as_f64().unwrap();
    assert!(
        (got - expected).abs() <= 1e-6 * expected,
        "tuned ratio {got}, brute force {expected}"
    );
    // Never better than the global optimum over every direction.
    let global = brute_force([1.0, 1.0, -1.0])
        .min(brute_force([1.0, -1.0, 1.0]))
        .min(brute_force([-1.0, 1.0, 1.0]))
        .min(brute_force([1.0, -1.0, -1.0]))
        .min(brute_force([-1.0, 1.0, -1.0]))
        .min(brute_force([-1.0, -1.0, 1.0]));
    assert!(got >= global * (1.0 - 1e-9));
    // The untuned figure is the untuned filter's: the same from both specifications.
    let before = t["before"]["ratio"].as_f64().unwrap();
    let h: Vec<f64> = g0.clone();
    let theta = h[1].atan2(h[0]);
    assert!(
        (ratio(theta) - before).abs() <= 1e-6 * before,
        "{before} vs {}",
        ratio(theta)
    );
    // The tuned filter is never worse than the untuned one (which may be
    // the optimum already: the canonical least-order element is the one
    // whose least relative fault sensitivity is largest among its
    // candidates).
    assert!(got <= before * (1.0 + 1e-9), "{got} against {before}");
    // The tuned filter's DC gains keep their signs, the smallest is 1 in size.
    let g1 = dc(&tuned);
    for i in 0..3 {
        assert_eq!(g1[i].signum(), signs[i]);
    }
    let least = g1.iter().map(|x| x.abs()).fold(f64::INFINITY, f64::min);
    assert!((least - 1.0).abs() < 1e-6, "{g1:?}");
    let _ = std::fs::remove_file(&p);
}

/// Members of a seeded random set are the same on every run, and another
/// seed gives other members; a grid has `N^ranges` members plus the nominal.
#[test]
fn model_sets_are_deterministic() {
    let src = |extra: &str| {
        format!(
            "{TRIPLE}\nmodelset R for Triple {{ uncertain k1 = relative(0.9, 1.1); uncertain k2 = uniform(0.8, 1.2); {extra} }}\n"
        )
    };
    let members = |s: &str| -> i64 {
        let p = temp("set", s);
        let (code, out, err) = run(&["check", p.to_str().unwrap(), "--format", "json"]);
        assert_eq!(code, 0, "{err}");
        let v: Value = serde_json::from_str(&out).unwrap();
        let _ = std::fs::remove_file(&p);
        v["model_sets"][1]["members"].as_i64().unwrap()
    };
    assert_eq!(members(&src("samples 7;")), 8);
    assert_eq!(members(&src("grid 3;")), 10);
    assert_eq!(
        members(&src("grid 2; samples 3; variant v { k3 = 2; }")),
        1 + 1 + 4 + 3
    );
    // Seeded: the tuned figures repeat exactly, and differ with another seed.
    let tuned = |seed: u32| -> f64 {
        let s = format!(
            "{}\nfdi T2 for Triple {{ at rest; signature [1, 1, 1]; tune over R, frequencies = 10; }}\n",
            src(&format!("samples 5; seed {seed};"))
        );
        let p = temp(&format!("seed{seed}"), &s);
        let (code, v, err) = analyze(p.to_str().unwrap(), "T2");
        let _ = std::fs::remove_file(&p);
        assert_eq!(code, 0, "{err}");
        v["bank"][0]["tuning"]["before"]["ratio"].as_f64().unwrap()
    };
    assert_eq!(tuned(3).to_bits(), tuned(3).to_bits());
    assert_ne!(tuned(3), tuned(4));
}

/// The EMA's fault detection filter (one residual, three sensor faults) on
/// the rigid model, tuned over the benchmark's ranges: verified, never
/// worse than the least-order filter, every fault gain at least 1. Its
/// leakage comes only through the electrical equation (the kinematic and
/// static position relations hold on every member), so the optimum keeps
/// the untuned ratio: no direction of the space lowers it.
#[test]
fn ema_detection_filter_tuned_over_the_envelope() {
    let (code, v, err) = analyze("models/ema.ema", "DetectTuned");
    assert_eq!(code, 0, "{err}");
    let f = &v["bank"][0];
    assert_eq!(f["status"], "verified");
    assert_eq!(f["order"], f["least_order"]);
    let t = &f["tuning"];
    assert_eq!(t["members"], 21);
    assert_eq!(t["frequencies"], 100);
    let before = t["before"]["ratio"].as_f64().unwrap();
    let after = t["after"]["ratio"].as_f64().unwrap();
    assert!(after <= before * (1.0 + 1e-6), "{after} > {before}");
    for g in t["after"]["fault_gains"].as_array().unwrap() {
        assert!(g.as_f64().unwrap() >= 1.0 - 1e-6);
    }
    // The untuned specification reports the same least-order filter.
    let (code, plain, _) = analyze("models/ema.ema", "Detect");
    assert_eq!(code, 0);
    assert_eq!(plain["bank"][0]["order"], f["order"]);
}

/// With a second current sensor every fault has a residual that holds on
/// every member: the tuned filter's worst-case leakage relative to its
/// smallest fault gain drops by far more than the 30 % target.
#[test]
fn redundant_sensor_variant_leaks_far_less_when_tuned() {
    let (code, v, err) = analyze("models/examples/ema_redundant.ema", "DetectTuned");
    assert_eq!(code, 0, "{err}");
    let f = &v["bank"][0];
    assert_eq!(f["status"], "verified");
    let t = &f["tuning"];
    assert!(t["applied"].as_bool().unwrap());
    let before = t["before"]["ratio"].as_f64().unwrap();
    let after = t["after"]["ratio"].as_f64().unwrap();
    assert!(after <= 0.7 * before, "{after} against {before}");
    assert!(after <= 1e-3 * before, "{after} against {before}");
}

#[test]
fn model_set_and_tuning_errors() {
    let cases: [(&str, &str, &str); 7] = [
        ("modelset S for Triple { samples 4; }", "E0702", "ranges"),
        (
            "modelset S for Triple { uncertain kk = relative(0.9, 1.1); }",
            "E0108",
            "kk",
        ),
        (
            "modelset S for Triple { uncertain k1 = relative(0.9, 1.1); grid 0; }",
            "E0702",
            "whole number",
        ),
        (
            "modelset S for Triple { variant nominal { k1 = 2; } }",
            "E0102",
            "nominal",
        ),
        ("modelset S for Triple { sample 3; }", "E0002", "samples"),
        (
            "modelset Gains for Triple { grid 2; }",
            "E0102",
            "model set",
        ),
        (
            "modelset S for Triple { uncertain k1 = relative(1.1, 0.9); }",
            "E0701",
            "lower bound",
        ),
    ];
    for (extra, code_text, word) in cases {
        let p = temp("err", &format!("{TRIPLE}\n{extra}\n"));
        let (code, _, err) = run(&["check", p.to_str().unwrap()]);
        let _ = std::fs::remove_file(&p);
        assert_ne!(code, 0, "{extra}");
        assert!(err.contains(code_text), "{extra}: {err}");
        assert!(err.contains(word), "{extra}: {err}");
    }
    // Tuning statements: an unknown set, an unknown option, a weight of an
    // unknown input or in the wrong unit.
    let specs: [(&str, &str); 4] = [
        ("tune over Nope;", "no model set named `Nope`"),
        (
            "tune over Gains, points = 3;",
            "unknown tuning option `points`",
        ),
        ("tune over Gains; weight v = 2;", "`v` is not an input"),
        ("tune over Gains; weight u = 2 [s];", "its weight in"),
    ];
    for (stmt, msg) in specs {
        let p = temp(
            "spec",
            &format!("{TRIPLE}\nfdi Bad for Triple {{ at rest; signature [1, 1, 1]; {stmt} }}\n"),
        );
        let (code, _, err) = run(&["analyze", p.to_str().unwrap(), "--spec", "Bad"]);
        let _ = std::fs::remove_file(&p);
        assert_ne!(code, 0, "{stmt}");
        assert!(err.contains(msg), "{stmt}: {err}");
    }
}

/// The tuning confirmed on nonlinear Monte Carlo runs (the redundant-sensor
/// EMA: its back-EMF constant falls with the current, the parameters are
/// drawn in the envelope per run, the residuals run sampled at 1 kHz): the
/// tuned residual (fault weights = the paper's bias sizes) leaks over ten
/// times less in the fault-free runs and detects every bias in every run,
/// where the untuned one, its threshold set the same way, misses a bias in
/// some run (measured 2026-12-23: fault-free peaks 49.6 and 2.52; the
/// untuned residual saw the 6 A current bias in 3 of 5 runs).
#[test]
fn tuning_confirmed_on_nonlinear_monte_carlo_runs() {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/models/examples/ema_redundant.ema"
    );
    let validate = |spec: &str| -> Value {
        let (code, out, err) = run(&[
            "validate", path, "--spec", spec, "--runs", "5", "--format", "json",
        ]);
        // (Exit code 1: a fault was missed in some run.)
        assert!(code == 0 || code == 1, "{spec}: {err}");
        serde_json::from_str(&out).unwrap()
    };
    let (untuned, tuned) = (validate("DetectSampled"), validate("DetectTunedSampled"));
    let peak = |v: &Value| v["peak_theta"][0].as_f64().unwrap();
    assert!(
        peak(&untuned) > 10.0 * peak(&tuned),
        "fault-free peaks {} and {}",
        peak(&untuned),
        peak(&tuned)
    );
    let cases = |v: &Value| -> Vec<(String, u64, u64)> {
        v["fault_cases"]
            .as_array()
            .unwrap()
            .iter()
            .map(|c| {
                (
                    c["faults"][0].as_str().unwrap().to_string(),
                    c["runs"].as_u64().unwrap(),
                    c["detected"].as_u64().unwrap(),
                )
            })
            .collect()
    };
    let t = cases(&tuned);
    assert_eq!(t.len(), 3);
    for (fault, runs, detected) in &t {
        assert_eq!((runs, detected), (&5, &5), "tuned, {fault}");
    }
    assert_eq!(
        run(&[
            "validate",
            path,
            "--spec",
            "DetectTunedSampled",
            "--runs",
            "2"
        ])
        .0,
        0
    );
    let u = cases(&untuned);
    assert!(
        u.iter().any(|c| c.2 < c.1),
        "the untuned residual misses no bias in any run: {u:?}"
    );
    assert!(tuned["fault_free_false_alarms"].as_u64() == Some(0));
}

/// `tune over SET, extra_order = 1;`: the program runs over the decoupling
/// filters one order above the least (a space that holds the least-order
/// filters with the same placed poles: its first points are theirs), and
/// starts from the untuned least-order filter, so its "before" is that
/// filter's figure and its result is never worse than the least-order
/// tuning's. On the EMA the leakage near DC bounds every order alike and
/// the least-order filter is kept, saying why; on the redundant variant the
/// larger program ends `AlmostSolved` and the untuned least-order filter is
/// kept (verified, at the least order), never the larger space's first
/// direction.
#[test]
fn tuning_above_the_least_order() {
    let spec = |model: &str, set: &str, measured: &str| {
        format!(
            "\nfdi TunedExtra for {model} {{ at held; {measured} known U; disturbances M_L3; faults f_w, f_I, f_x; signature [1, 1, 1]; poles -10; tune over {set}, frequencies = 100, extra_order = 1; weight U = 40 [V]; weight M_L3 = 10 [N*m]; }}\n"
        )
    };
    for (file, model, set, measured) in [
        (
            "models/ema.ema",
            "EmaRigid",
            "RigidEnvelope",
            "measured y_phi, y_w, y_I, y_x;",
        ),
        (
            "models/examples/ema_redundant.ema",
            "EmaRigidDual",
            "Envelope",
            "",
        ),
    ] {
        let src = std::fs::read_to_string(file).unwrap() + &spec(model, set, measured);
        let p = temp("extra", &src);
        let (code, v, err) = analyze(p.to_str().unwrap(), "TunedExtra");
        assert_eq!(code, 0, "{file}: {err}");
        let (_, base, _) = analyze(file, "DetectTuned");
        let (f, b) = (&v["bank"][0], &base["bank"][0]);
        assert_eq!(f["status"], "verified", "{file}: {f}");
        let (order, least) = (
            f["order"].as_u64().unwrap(),
            f["least_order"].as_u64().unwrap(),
        );
        assert!(order <= least + 1, "{file}: order {order}");
        let (t, tb) = (&f["tuning"], &b["tuning"]);
        assert!(
            t["dimension"].as_u64() > tb["dimension"].as_u64(),
            "{file}: {t}"
        );
        let ratio = |x: &Value| x["ratio"].as_f64().unwrap();
        let (before, base_before) = (ratio(&t["before"]), ratio(&tb["before"]));
        assert!(
            (before - base_before).abs() <= 1e-6 * base_before,
            "{file}: {before} vs {base_before}"
        );
        let base_after = ratio(&tb["after"]);
        if t["applied"].as_bool().unwrap() {
            // (Never worse, to the cone solver's accuracy: where both
            // optima are near zero, 1e-6 of the untuned figure.)
            assert!(
                ratio(&t["after"]) <= base_after * (1.0 + 1e-6) + 1e-6 * before,
                "{file}: {t}"
            );
        } else {
            assert_eq!(order, least, "{file}");
            assert!(
                t["note"]
                    .as_str()
                    .is_some_and(|n| n.contains("least-order filter is kept")),
                "{file}: {t}"
            );
        }
        let _ = std::fs::remove_file(p);
    }
}
