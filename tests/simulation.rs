//! The runtime on the paper's section V and on models with known answers:
//! the paper's findings on short runs of `models/ema.ema`'s scenarios, the
//! integrators' order and event location through the whole stack, replay of
//! a simulated log, validation, and the scenario language's diagnostics.

mod common;

use fdic::prepared::{prepare, Prepared};
use fdic_compiler::session::Session;
use fdic_runtime::monitor::Decision;
use fdic_runtime::simulate::{MonitorTrace, Run};

fn prepared_from(src: &str, scenario: &str) -> Prepared {
    let mut s = Session::new();
    let id = s.add_source("test.ema", src);
    let mut err = Vec::new();
    match prepare(&s, id, scenario, &mut err) {
        Ok(p) => p,
        Err(c) => panic!("prepare failed ({c}): {}", String::from_utf8_lossy(&err)),
    }
}

fn ema(scenario: &str, duration: f64) -> Run {
    let src = std::fs::read_to_string("models/ema.ema").unwrap();
    let mut p = prepared_from(&src, scenario);
    p.set_duration(duration).unwrap();
    p.run(p.plan.seed).expect("runs")
}

fn residual(tr: &MonitorTrace, name: &str) -> usize {
    tr.residuals.iter().position(|r| r == name).unwrap()
}

/// The value of residual `i` at time `t` (the sample at or after it).
fn at(tr: &MonitorTrace, i: usize, t: f64) -> f64 {
    let k = tr.time.iter().position(|&s| s >= t - 1e-9).unwrap();
    tr.r[i][k]
}

fn column<'a>(run: &'a Run, name: &str) -> &'a [f64] {
    &run.columns.iter().find(|c| c.name == name).unwrap().values
}

/// Paper, Fig. 5: fault-free residuals stay below the fault amplitudes to
/// be detected (25 rad/s, 6 A, 2 mm) over the step to +15 mm, the hold and
/// the load reversal; the current residual comes closest.
#[test]
fn fault_free_residuals_stay_below_the_fault_amplitudes() {
    let run = ema("Manoeuvre", 7.5);
    let tr = run.monitor.as_ref().unwrap();
    let amplitude = [25.0, 6.0, 2e-3];
    let ratios: Vec<f64> = (0..3)
        .map(|i| tr.peak(i, 0.0, 8.0) / amplitude[i])
        .collect();
    for (i, r) in ratios.iter().enumerate() {
        assert!(*r < 0.5, "residual {i}: peak / fault amplitude = {r}");
        assert!(*r > 0.0);
    }
    assert!(
        ratios[1] > ratios[0] && ratios[1] > ratios[2],
        "the current residual is not the closest: {ratios:?}"
    );
    // The manoeuvre happened: the position followed the command to 15 mm.
    let y = column(&run, "y_x");
    let peak = y.iter().fold(0.0f64, |a, v| a.max(*v));
    assert!((peak - 0.015).abs() < 2e-4, "peak position {peak}");
    // No residual fired (thresholds of `PaperFast`).
    assert!(tr.decision.iter().all(|d| *d == Decision::NoFault));
}

/// Paper, Fig. 6: each bias at t = 1 s is detected by its own residual
/// only, above its threshold, and isolated; velocity and current residuals
/// follow with a first-order lag of 0.1 s, the position residual at once.
#[test]
fn each_bias_is_detected_by_its_own_residual_only() {
    for (scenario, fault, res, bias, lag) in [
        ("BiasVelocity", 0usize, "r1", 25.0, true),
        ("BiasCurrent", 1, "r2", 6.0, true),
        ("BiasPosition", 2, "r3", 2e-3, false),
    ] {
        let run = ema(scenario, 1.8);
        let tr = run.monitor.as_ref().unwrap();
        let i = residual(tr, res);
        assert!(tr.signature[i][fault]);
        for j in 0..3 {
            let fired = tr.first_fired(j, 0.0);
            if j == i {
                let t = fired.unwrap_or_else(|| panic!("{scenario}: {res} never fired"));
                assert!((1.0..1.5).contains(&t), "{scenario}: fired at {t}");
            } else {
                assert!(
                    fired.is_none(),
                    "{scenario}: residual {j} fired at {fired:?}"
                );
            }
        }
        assert_eq!(
            *tr.decision.last().unwrap(),
            Decision::Fault(fault),
            "{scenario}"
        );
        // The residual settles at the bias (unit DC gain) ...
        let settled = at(tr, i, 1.79);
        assert!(
            (settled / bias - 1.0).abs() < 0.05,
            "{scenario}: settled at {settled}"
        );
        // ... with a lag of 0.1 s, or none.
        let early = at(tr, i, 1.0 + 0.1) / bias;
        if lag {
            assert!(
                (early - (1.0 - (-1f64).exp())).abs() < 0.1,
                "{scenario}: {early} of the bias after 0.1 s"
            );
        } else {
            assert!(
                at(tr, i, 1.0005) / bias > 0.95,
                "{scenario}: the position residual lags"
            );
        }
    }
}

/// Paper, Fig. 7: with zero reference and load, the loop follows the biased
/// position sensor; the measured position returns to the reference while
/// the true position sits 2 mm off, and the position residual shows it.
#[test]
fn a_masked_position_fault_shows_in_the_residual() {
    let run = ema("MaskedPosition", 3.0);
    let measured = *column(&run, "y_x").last().unwrap();
    let fault = *column(&run, "f_x").last().unwrap();
    let truth = measured - fault;
    assert!(measured.abs() < 5e-5, "measured {measured}");
    assert!((truth + 2e-3).abs() < 5e-5, "true position {truth}");
    let tr = run.monitor.as_ref().unwrap();
    let r3 = *tr.r[residual(tr, "r3")].last().unwrap();
    assert!((r3 - 2e-3).abs() < 1e-4, "residual {r3}");
}

const SWITCH: &str = r#"
model Switch {
    input u : control;
    state x;
    output y = x;
    der(x) = 1.5 + 0.5*sign(x - 0.5) + 0*u;
}
scenario Rk for Switch { duration 1 [s]; integrator rk4, step = 0.01 [s]; output_step 0.01 [s]; }
scenario Ros for Switch { duration 1 [s]; integrator rosenbrock, rtol = 1e-9, atol = 1e-12, max_step = 0.05 [s]; output_step 0.01 [s]; }
scenario Dp for Switch { duration 1 [s]; integrator dopri5, rtol = 1e-9, atol = 1e-12, max_step = 0.05 [s]; output_step 0.01 [s]; }
scenario Rad for Switch { duration 1 [s]; integrator radau, rtol = 1e-9, atol = 1e-12, max_step = 0.05 [s]; output_step 0.01 [s]; }
"#;

/// `ẋ = 1` until x = 0.5, then `ẋ = 2`: the switch at t = 0.5 s is
/// located to 1e-9 s by every integrator and x(1) = 1.5.
#[test]
fn events_are_located_at_the_switching_time() {
    for s in ["Rk", "Ros", "Rad", "Dp"] {
        let p = prepared_from(SWITCH, s);
        let run = p.run(1).unwrap();
        assert_eq!(run.events.len(), 1, "{s}: {:?}", run.events);
        assert!((run.events[0] - 0.5).abs() < 1e-9, "{s}: {}", run.events[0]);
        assert!(
            (run.final_state[0] - 1.5).abs() < 1e-8,
            "{s}: {}",
            run.final_state[0]
        );
    }
}

/// The same switch at x = 0.5037, between the output samples and reached
/// by Radau's steps from below: every method places it to 1e-9 s and
/// x(1) = 2 − 0.5037 to 1e-9, also with steps of up to 1 s. (Radau once
/// crossed to x = 0.5037 exactly, where `sign` is 0, and its first Newton
/// iteration, judged converged with the rate from before the switch, kept
/// ẋ = 1.5 for a step: x(1) was 1.3e-7 short. Found by an independent check.)
#[test]
fn a_switch_between_samples_is_crossed_cleanly() {
    let src = r#"
model Switch2 {
    input u : control;
    state x;
    output y = x;
    der(x) = 1.5 + 0.5*sign(x - 0.5037) + 0*u;
}
scenario Rad for Switch2 { duration 1 [s]; integrator radau, rtol = 1e-8, atol = 1e-10; output_step 0.01 [s]; }
scenario RadLong for Switch2 { duration 1 [s]; integrator radau, rtol = 1e-8, atol = 1e-10, max_step = 1 [s]; output_step 0.01 [s]; }
scenario Dp for Switch2 { duration 1 [s]; integrator dopri5, rtol = 1e-8, atol = 1e-10, max_step = 1 [s]; output_step 0.01 [s]; }
scenario Rk for Switch2 { duration 1 [s]; integrator rk4, step = 1 [ms]; output_step 0.01 [s]; }
"#;
    for s in ["Rad", "RadLong", "Dp", "Rk"] {
        let run = prepared_from(src, s).run(1).unwrap();
        assert_eq!(run.events.len(), 1, "{s}: {:?}", run.events);
        assert!(
            (run.events[0] - 0.5037).abs() < 1e-9,
            "{s}: {}",
            run.events[0]
        );
        let want = 2.0 - 0.5037;
        assert!(
            (run.final_state[0] - want).abs() < 1e-9,
            "{s}: {:e}",
            run.final_state[0] - want
        );
        let (t, y) = (column(&run, "t"), column(&run, "y"));
        for (t, y) in t.iter().zip(y) {
            let exact = if *t < 0.5037 { *t } else { 2.0 * t - 0.5037 };
            assert!((y - exact).abs() < 1e-9, "{s} at {t}: {:e}", y - exact);
        }
    }
}

/// RK4 through the simulator: `ẋ = u·x`, `u = cos t`, `x(0) = 1`, so
/// `x = exp(sin t)`; halving the step divides the error by 16 (order 4).
#[test]
fn rk4_has_order_four_through_the_simulator() {
    let err = |h: f64| {
        let src = format!(
            "model G {{ input u : control; state x; output y = x; der(x) = u*x; }}
             scenario S for G {{ duration 2 [s]; integrator rk4, step = {h}; initial x = 1; input u = cos(t/1 [s]); output_step 0.5; }}"
        );
        let p = prepared_from(&src, "S");
        let run = p.run(1).unwrap();
        (run.final_state[0] - 2f64.sin().exp()).abs()
    };
    let order = (err(0.05) / err(0.025)).log2();
    assert!((order - 4.0).abs() < 0.1, "order {order}");
}

/// RK4 and the adaptive Rosenbrock method agree on the first 2 s of the
/// manoeuvre (trim under the turbulent hinge moment, stick-slip and
/// backlash at rest): RK4 at 5 µs and Rosenbrock at rtol 1e-7 give the
/// residuals to 1e-3 of the fault amplitudes and the actuator position to
/// 2 µm. (RK4 at the scenarios' 20 µs resolves the electrical pole at
/// 9 kHz poorly: the current residual then shows spikes of 0.03 A, against
/// 0.006 A for both converged runs; far below the 6 A fault.)
#[test]
fn rk4_and_rosenbrock_agree_on_the_manoeuvre() {
    let src = std::fs::read_to_string("models/ema.ema").unwrap();
    let from = "    integrator radau;  // Radau IIA 5 at rtol 1e-6 (RK4 at 20 us is unstable on the stick-slip friction)\n    start trimmed;\n    input x_ref";
    let rk4 = src.replace(
        from,
        "    integrator rk4, step = 5 [us];\n    start trimmed;\n    input x_ref",
    );
    let ros = src.replace(
        from,
        "    integrator rosenbrock, rtol = 1e-7, atol = 1e-9, max_step = 0.1 [ms];\n    start trimmed;\n    input x_ref",
    );
    assert!(rk4 != src && ros != src);
    let mut a = prepared_from(&rk4, "Manoeuvre");
    let mut b = prepared_from(&ros, "Manoeuvre");
    a.set_duration(2.0).unwrap();
    b.set_duration(2.0).unwrap();
    let (ra, rb) = (a.run(1).unwrap(), b.run(1).unwrap());
    let (ta, tb) = (ra.monitor.as_ref().unwrap(), rb.monitor.as_ref().unwrap());
    for (i, amplitude) in [25.0, 6.0, 2e-3].into_iter().enumerate() {
        let diff = ta.r[i]
            .iter()
            .zip(&tb.r[i])
            .fold(0.0f64, |m, (x, y)| m.max((x - y).abs()));
        assert!(diff <= 1e-3 * amplitude, "residual {i}: {diff:e}");
    }
    let (xa, xb) = (column(&ra, "y_x"), column(&rb, "y_x"));
    let diff = xa
        .iter()
        .zip(xb)
        .fold(0.0f64, |m, (x, y)| m.max((x - y).abs()));
    assert!(diff <= 2e-6, "position: {diff:e} m");
}

/// The default integrator (Radau IIA 5 at rtol 1e-6) against RK4 at a
/// step inside its stability region (2 µs; h·ρ stays below 2.785 where the
/// stick-slip friction is stiffest) on the first second of the manoeuvre
/// (trim, the load ramp, turbulence, stick-slip): two independent methods
/// agree on the residuals to 1e-5 of the fault amplitudes and on the
/// position to 10 nm, with a tenth of the steps; the fixed-step run reports
/// no stiffness, RK4 at the scenario's 20 µs does.
#[test]
fn radau_agrees_with_a_converged_fixed_step_on_the_manoeuvre() {
    let src = std::fs::read_to_string("models/ema.ema").unwrap();
    let from = "    integrator radau;  // Radau IIA 5 at rtol 1e-6 (RK4 at 20 us is unstable on the stick-slip friction)\n    start trimmed;\n    input x_ref";
    let with = |line: &str| {
        let s = src.replace(
            from,
            &format!("    {line}\n    start trimmed;\n    input x_ref"),
        );
        assert!(s != src || line == "integrator radau;");
        let mut p = prepared_from(&s, "Manoeuvre");
        p.set_duration(1.0).unwrap();
        p.run(1).unwrap()
    };
    let rk = with("integrator rk4, step = 2 [us];");
    let rad = with("integrator radau;");
    let coarse = with("integrator rk4, step = 20 [us];");
    assert_eq!(rk.stats.stiffness, 0.0, "{:?}", rk.stats);
    assert!(coarse.stats.stiffness > 2.785, "{:?}", coarse.stats);
    assert!(coarse.stats.warnings().iter().any(|w| w.contains("stiff")));
    assert!(
        rad.stats.warnings().is_empty(),
        "{:?}",
        rad.stats.warnings()
    );
    assert!(10 * rad.stats.steps < rk.stats.steps, "{:?}", rad.stats);
    let (ta, tb) = (rk.monitor.as_ref().unwrap(), rad.monitor.as_ref().unwrap());
    for (i, amplitude) in [25.0, 6.0, 2e-3].into_iter().enumerate() {
        let diff = ta.r[i]
            .iter()
            .zip(&tb.r[i])
            .fold(0.0f64, |m, (x, y)| m.max((x - y).abs()));
        assert!(diff <= 1e-5 * amplitude, "residual {i}: {diff:e}");
    }
    let (xa, xb) = (column(&rk, "y_x"), column(&rad, "y_x"));
    let diff = xa
        .iter()
        .zip(xb)
        .fold(0.0f64, |m, (x, y)| m.max((x - y).abs()));
    assert!(diff <= 1e-8, "position: {diff:e} m");
}

const SMALL: &str = r#"
model Plant {
    parameter a [1/s] = 2;
    input u [V] : control;
    state x [V];
    output y [V] = x;
    fault f [V] : sensor(y);
    der(x) = -a*x + a*u;
    operating_point rest { u = 0 [V]; }
}
fdi Mon for Plant {
    at rest;
    measured y;
    known u;
    faults f;
    signature identity;
    poles -20;
    sample_time 1 [ms];
    threshold 0.02;
    evaluation alpha = 1, beta = 0, gamma = 0;
}
scenario Quiet for Plant {
    duration 1 [s];
    integrator rk4, step = 0.1 [ms];
    input u = 1 [V]*smoothstep(0.1 [s], 0.2 [s]) + 0.2 [V]*sin(2*pi*3*t/1 [s]);
    noise y = 0.002 [V];
    uncertain a = relative(0.9, 1.1);
    monitor Mon;
    seed 7;
}
scenario Stuck for Plant { extends Quiet; fault f = stuck() at 0.5 [s]; }
scenario Offset for Plant { extends Quiet; fault f = bias(0.5 [V]) at 0.5 [s]; }
"#;

/// Replaying a simulated run's log gives the same residuals, evaluations
/// and decisions, bit for bit (noise included: it is in the log).
#[test]
fn replay_of_a_simulated_log_reproduces_the_run() {
    let dir = std::env::temp_dir().join(format!("fdic-replay-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let model = dir.join("small.ema");
    std::fs::write(&model, SMALL).unwrap();
    let (log, res) = (dir.join("run.csv"), dir.join("replay.csv"));
    let m = model.to_str().unwrap();
    let (code, out, err) = common::run(&[
        "simulate",
        m,
        "--scenario",
        "Offset",
        "--csv",
        log.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{out}{err}");
    let (code, out, err) = common::run(&[
        "replay",
        m,
        "--spec",
        "Mon",
        "--csv",
        log.to_str().unwrap(),
        "--out",
        res.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{out}{err}");
    let sim = std::fs::read_to_string(&log).unwrap();
    let rep = std::fs::read_to_string(&res).unwrap();
    let table = |text: &str| -> (Vec<String>, Vec<Vec<String>>) {
        let mut l = text.lines();
        let h = l.next().unwrap().split(',').map(String::from).collect();
        (
            h,
            l.map(|r| r.split(',').map(String::from).collect())
                .collect(),
        )
    };
    let (hs, rs) = table(&sim);
    let (hr, rr) = table(&rep);
    assert_eq!(rs.len(), rr.len());
    for name in ["r1", "theta.r1", "fired.r1", "decision"] {
        let a = hs.iter().position(|h| h == name).unwrap();
        let b = hr.iter().position(|h| h == name).unwrap();
        for (x, y) in rs.iter().zip(&rr) {
            assert_eq!(x[a], y[b], "{name}");
        }
    }
    // The fault was seen: the decision names it at the end.
    assert_eq!(rr.last().unwrap().last().unwrap(), "1");
    std::fs::remove_dir_all(&dir).ok();
}

/// Validation: thresholds from the fault-free runs, every fault detected
/// and isolated, Monte Carlo runs over the parameter range deterministic
/// for a seed (the report is the same twice).
#[test]
fn validation_over_a_parameter_range() {
    let dir = std::env::temp_dir().join(format!("fdic-validate-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let model = dir.join("small.ema");
    std::fs::write(&model, SMALL).unwrap();
    let m = model.to_str().unwrap();
    let args = [
        "validate", m, "--spec", "Mon", "--runs", "4", "--format", "json",
    ];
    let (code, out, err) = common::run(&args);
    assert_eq!(code, 0, "{out}{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["fault_free_false_alarms"], 0);
    let cases = v["fault_cases"].as_array().unwrap();
    assert_eq!(cases.len(), 2);
    for c in cases {
        assert_eq!(c["runs"], 4);
        assert_eq!(c["detected"], 4, "{c}");
        assert_eq!(c["isolated"], 4, "{c}");
        assert_eq!(c["false_alarms"], 0, "{c}");
    }
    // Monte Carlo runs drew different parameters in the range.
    let outcomes = v["outcomes"].as_array().unwrap();
    let a: Vec<f64> = outcomes
        .iter()
        .filter_map(|o| {
            o["parameters"]
                .as_array()
                .and_then(|p| p.first())
                .map(|p| p[1].as_f64().unwrap())
        })
        .collect();
    assert_eq!(a.len(), 9, "three Monte Carlo runs per scenario");
    assert!(a.iter().all(|&x| (1.8..=2.2).contains(&x)), "{a:?}");
    assert!(a.windows(2).any(|w| w[0] != w[1]));
    let thresholds = v["thresholds"][0].as_f64().unwrap();
    let peak = v["peak_theta"][0].as_f64().unwrap();
    assert!((thresholds - 1.5 * peak).abs() <= 1e-12 * thresholds);
    // Deterministic: the same numbers again (the timing aside).
    let (_, again, _) = common::run(&args);
    let w: serde_json::Value = serde_json::from_str(&again).unwrap();
    assert_eq!(v["outcomes"], w["outcomes"]);
    std::fs::remove_dir_all(&dir).ok();
}

/// A stuck sensor holds the value it had at the onset.
#[test]
fn a_stuck_sensor_holds_its_value() {
    let mut p = prepared_from(SMALL, "Stuck");
    p.plan.noise.clear();
    let run = p.run(1).unwrap();
    let t = column(&run, "t");
    let y = column(&run, "y");
    let k = t.iter().position(|&s| s >= 0.5).unwrap();
    let held = y[k];
    assert!(y[k..].iter().all(|v| (v - held).abs() < 1e-9), "not held");
    assert!(
        y[..k].iter().any(|v| (v - held).abs() > 1e-3),
        "never moved before"
    );
}

/// Scenario mistakes are diagnostics with codes, from `fdic check`.
#[test]
fn scenario_mistakes_are_diagnostics() {
    let base = "model P { input u [V] : control; input f [V] : fault; state x [V]; output y [V] = x + f; der(x) = (u - x)/(1 [s]); }\n";
    for (body, code, text) in [
        ("duration 1 [s]; input v = 1;", "E0101", "is not an input"),
        ("duration 1 [s]; input u = 2 [m];", "E0202", "in `m`"),
        (
            "duration 1 [s]; fault f = wobble(1) at 1 [s];",
            "E0115",
            "unknown fault injection",
        ),
        (
            "duration 1 [s]; fault f = stuck() at 1 [s];",
            "E0701",
            "needs a sensor fault",
        ),
        ("input u = 1;", "E0701", "has no duration"),
        ("duration -1 [s];", "E0701", "must be positive"),
        (
            "duration 1 [s]; integrator euler;",
            "E0701",
            "unknown integrator",
        ),
        (
            "duration 1 [s]; input u = step(1 [m]);",
            "E0202",
            "not a time",
        ),
        ("duration 1 [s]; input u = sin(t);", "E0203", "dimension"),
        (
            "duration 1 [s]; monitor Nope;",
            "E0106",
            "no FDI specification",
        ),
        ("duration 1 [s]; extends S;", "E0701", "extends itself"),
        (
            "duration 1 [s]; duratoin = 2;",
            "E0002",
            "not a scenario statement",
        ),
        (
            "duration 1 [s]; input u = 1; input u = 2;",
            "E0102",
            "set twice",
        ),
    ] {
        let src = format!("{base}scenario S for P {{ {body} }}\n");
        let dir = std::env::temp_dir().join(format!("fdic-scn-{}-{code}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let f = dir.join("s.ema");
        std::fs::write(&f, &src).unwrap();
        let (c, out, err) = common::run(&["check", f.to_str().unwrap()]);
        assert_eq!(c, 1, "{body}: {out}{err}");
        assert!(err.contains(code) && err.contains(text), "{body}: {err}");
        std::fs::remove_dir_all(&dir).ok();
    }
}
