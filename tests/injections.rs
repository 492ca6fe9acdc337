//! The faults engineers inject, on actuators as on sensors: stuck, loss of
//! effectiveness (gain), intermittent; several faults at once in
//! `validate`, scored against the isolation logic. Checked against closed
//! forms of a first-order tank, not against fdic's own output.

mod common;
use common::run;

/// `h' = -a h + q_eff`, `q_eff = q + f_q` (an actuator fault on the pump
/// command `q`), level sensor `y = h + f_h`, a flow meter on the command.
const PUMP: &str = r#"model Pump "a tank filled by a pump" {
    parameter a [1/s] = 0.5;
    state h [m];
    input q [m/s] : control;
    output y [m] = h;
    output yq [m/s] = q;
    fault f_q : actuator(q);
    fault f_h : sensor(y);
    der(h) = -a*h + q;
    operating_point rest { h = 0.2; q = 0.1; }
}
fdi Bank for Pump "pump and level sensor, isolated" {
    signature identity;
    sample_time 10 [ms];
}
scenario Quiet for Pump {
    duration 12 [s];
    integrator rk4, step = 1 [ms];
    start rest;
    input q = 0.1 [m/s];
    noise y = 0.2 [mm];
    noise yq = 0.0002 [m/s];
    monitor Bank;
}
scenario Weak for Pump "loss of effectiveness: half the flow" {
    extends Quiet;
    fault f_q = gain(0.5) at 1 [s];
}
scenario Stuck for Pump "the pump stuck at its command at 1 s" {
    extends Quiet;
    input q = 0.1 [m/s] + 0.1 [m/s]*step(2 [s]);
    fault f_q = stuck() at 1 [s];
}
scenario Flicker for Pump "an intermittent pump fault" {
    extends Quiet;
    fault f_q = intermittent(0.05 [m/s], 2 [s], 0.25) at 1 [s];
}
scenario Fast for Pump "an intermittent fault with a period that does not divide evenly" {
    extends Quiet;
    fault f_q = intermittent(0.05 [m/s], 0.3 [s], 0.5) at 1 [s];
}
scenario Both for Pump "pump and level sensor at once" {
    extends Quiet;
    fault f_q = bias(0.05 [m/s]) at 1 [s];
    fault f_h = bias(0.05 [m]) at 1 [s];
}
"#;

fn scratch(name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("fdic-injections-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    std::fs::write(d.join("pump.ema"), PUMP).unwrap();
    d
}

/// The run's CSV as (header, rows).
fn simulate(d: &std::path::Path, scenario: &str) -> (Vec<String>, Vec<Vec<f64>>) {
    let csv = d.join(format!("{scenario}.csv"));
    let (code, out, err) = run(&[
        "simulate",
        d.join("pump.ema").to_str().unwrap(),
        "--scenario",
        scenario,
        "--csv",
        csv.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{out}{err}");
    let text = std::fs::read_to_string(csv).unwrap();
    let mut lines = text.lines();
    let head = lines.next().unwrap().split(',').map(String::from).collect();
    let rows = lines
        .map(|l| l.split(',').map(|x| x.parse().unwrap()).collect())
        .collect();
    (head, rows)
}

fn col(head: &[String], name: &str) -> usize {
    head.iter()
        .position(|h| h == name || h.starts_with(&format!("{name} [")))
        .unwrap_or_else(|| panic!("no column {name} in {head:?}"))
}

/// The level at `t` of `h' = -a h + c` from `h0` at `t0` (a constant input).
fn level(h0: f64, c: f64, a: f64, dt: f64) -> f64 {
    c / a + (h0 - c / a) * (-a * dt).exp()
}

#[test]
fn loss_of_effectiveness_on_an_actuator_scales_the_command() {
    let d = scratch("gain");
    let (head, rows) = simulate(&d, "Weak");
    let (t, y, f) = (col(&head, "t"), col(&head, "clean.y"), col(&head, "f_q"));
    for r in &rows {
        // f_q = (0.5 - 1)·q after the onset: the pump delivers 0.05.
        let want_f = if r[t] >= 1.0 { -0.05 } else { 0.0 };
        assert!(
            (r[f] - want_f).abs() < 1e-12,
            "t = {}: f_q = {}",
            r[t],
            r[f]
        );
        let want_y = if r[t] < 1.0 {
            0.2
        } else {
            level(0.2, 0.05, 0.5, r[t] - 1.0)
        };
        assert!(
            (r[y] - want_y).abs() < 1e-9,
            "t = {}: y = {} vs {want_y}",
            r[t],
            r[y]
        );
    }
}

#[test]
fn a_stuck_actuator_holds_the_command_of_its_onset() {
    let d = scratch("stuck");
    let (head, rows) = simulate(&d, "Stuck");
    let (t, y, f, q) = (
        col(&head, "t"),
        col(&head, "clean.y"),
        col(&head, "f_q"),
        col(&head, "q"),
    );
    for r in &rows {
        if r[t] >= 1.0 {
            // The pump keeps delivering 0.1 although the command steps to 0.2 at 2 s.
            assert!(
                (r[q] + r[f] - 0.1).abs() < 1e-12,
                "t = {}: q + f_q = {}",
                r[t],
                r[q] + r[f]
            );
        }
        assert!((r[y] - 0.2).abs() < 1e-9, "t = {}: y = {}", r[t], r[y]);
    }
    assert!(
        rows.iter()
            .any(|r| r[t] > 3.0 && (r[q] - 0.2).abs() < 1e-12),
        "the command stepped"
    );
}

#[test]
fn an_intermittent_fault_is_on_for_its_duty_cycle_of_every_period() {
    let d = scratch("flicker");
    let (head, rows) = simulate(&d, "Flicker");
    let (t, y, f) = (col(&head, "t"), col(&head, "clean.y"), col(&head, "f_q"));
    // Closed form over the switching: on for 0.5 s of every 2 s from 1 s.
    let mut h = 0.2;
    let mut last = 0.0;
    let on = |s: f64| s >= 1.0 && ((s - 1.0) / 2.0).fract() < 0.25 - 1e-12;
    let mut edges: Vec<f64> = (0..6)
        .flat_map(|k| [1.0 + 2.0 * k as f64, 1.5 + 2.0 * k as f64])
        .collect();
    edges.retain(|&e| e < 12.0);
    for r in &rows {
        let want_f = if on(r[t]) { 0.05 } else { 0.0 };
        assert!(
            (r[f] - want_f).abs() < 1e-12,
            "t = {}: f_q = {}",
            r[t],
            r[f]
        );
        // Integrate the closed form piecewise up to this sample.
        let due: Vec<f64> = edges
            .iter()
            .copied()
            .filter(|&e| e > last && e <= r[t])
            .collect();
        for e in due {
            h = level(h, 0.1 + if on(last) { 0.05 } else { 0.0 }, 0.5, e - last);
            last = e;
        }
        let now = level(h, 0.1 + if on(last) { 0.05 } else { 0.0 }, 0.5, r[t] - last);
        assert!(
            (r[y] - now).abs() < 1e-8,
            "t = {}: y = {} vs {now}",
            r[t],
            r[y]
        );
    }
}

/// A period of 0.3 s: the edges `1 + 0.3 k` do not divide back exactly;
/// on for 150 ms of every 300 ms from 1 s, at every 1 ms sample (integer
/// arithmetic in milliseconds as the oracle).
#[test]
fn an_intermittent_fault_with_an_inexact_period_switches_on_time() {
    let d = scratch("fast");
    let (head, rows) = simulate(&d, "Fast");
    let (t, f) = (col(&head, "t"), col(&head, "f_q"));
    for r in &rows {
        let ms = (r[t] * 1000.0).round() as i64;
        let want = if ms >= 1000 && (ms - 1000) % 300 < 150 {
            0.05
        } else {
            0.0
        };
        assert!((r[f] - want).abs() < 1e-12, "t = {} ms: f_q = {}", ms, r[f]);
    }
}

/// Two faults at once: the bank's residuals both fire, the isolation logic
/// (single-fault signatures) answers "unknown combination", and validate
/// scores the combination as recognized when the fired pattern is the
/// union of the faults' columns, not a single fault.
#[test]
fn validate_scores_simultaneous_faults_against_the_union_of_their_columns() {
    let d = scratch("both");
    let (code, out, err) = run(&[
        "validate",
        d.join("pump.ema").to_str().unwrap(),
        "--spec",
        "Bank",
        "--format",
        "json",
    ]);
    assert_eq!(code, 0, "{out}{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    let cases = v["fault_cases"].as_array().unwrap();
    let both = cases
        .iter()
        .find(|c| c["scenario"] == "Both")
        .expect("Both");
    assert_eq!(both["detected"], 1, "{both}");
    assert_eq!(both["isolated"], 1, "combination recognized: {both}");
    assert_eq!(both["wrong_isolations"], 0, "{both}");
    let o = v["outcomes"]
        .as_array()
        .unwrap()
        .iter()
        .find(|o| o["scenario"] == "Both")
        .unwrap();
    assert_eq!(o["final_decision"], "unknown combination", "{o}");
    assert_eq!(
        o["expected_pattern"],
        serde_json::json!([true, true]),
        "{o}"
    );
    for name in ["Weak", "Stuck", "Flicker"] {
        let c = cases.iter().find(|c| c["scenario"] == name).unwrap();
        assert_eq!(c["detected"], 1, "{name}: {c}");
    }
    let (code, text, _) = run(&[
        "validate",
        d.join("pump.ema").to_str().unwrap(),
        "--spec",
        "Bank",
    ]);
    assert_eq!(code, 0);
    assert!(text.contains("f_q+f_h"), "{text}");
    assert!(text.contains("unknown combination"), "{text}");
}

/// `input q = recorded("cmd.csv");`: a scenario input from a CSV log (path
/// relative to the model file, the column converted from its header unit),
/// linear between samples. Metamorphic: the log of `0.1 + 0.05 sin(t)` in
/// mm/s at 1 ms drives the plant as the expression itself does (to the
/// interpolation error); a log that ends before the run, a missing column
/// and a column in the wrong unit are refused at the statement.
#[test]
fn a_scenario_input_from_a_recorded_log() {
    let d = scratch("recorded");
    let mut log = String::from("t [s],q [mm/s]\n");
    for k in 0..=12_000 {
        let t = k as f64 * 1e-3;
        log.push_str(&format!("{t},{}\n", 1e3 * (0.1 + 0.05 * t.sin())));
    }
    std::fs::write(d.join("cmd.csv"), &log).unwrap();
    std::fs::write(d.join("short.csv"), "t [s],q [mm/s]\n0,100\n5,100\n").unwrap();
    std::fs::write(d.join("volts.csv"), "t [s],q [V]\n0,1\n20,1\n").unwrap();
    let extra = r#"
scenario Expr for Pump {
    extends Quiet;
    input q = 0.1 [m/s] + 0.05 [m/s]*sin(t/1 [s]);
}
scenario Rec for Pump {
    extends Quiet;
    input q = recorded("cmd.csv");
}
scenario Short for Pump {
    extends Quiet;
    input q = recorded("short.csv");
}
scenario Column for Pump {
    extends Quiet;
    input q = recorded("cmd.csv", "q_cmd");
}
scenario Volts for Pump {
    extends Quiet;
    input q = recorded("volts.csv");
}
"#;
    std::fs::write(d.join("pump.ema"), format!("{PUMP}{extra}")).unwrap();
    let (he, re) = simulate(&d, "Expr");
    let (hr, rr) = simulate(&d, "Rec");
    let (ye, yr) = (col(&he, "clean.y"), col(&hr, "clean.y"));
    assert_eq!(re.len(), rr.len());
    let worst = re
        .iter()
        .zip(&rr)
        .map(|(a, b)| (a[ye] - b[yr]).abs())
        .fold(0.0, f64::max);
    assert!(worst < 1e-7, "recorded vs expression: {worst}");
    let moved = rr.iter().map(|r| (r[yr] - 0.2).abs()).fold(0.0, f64::max);
    assert!(moved > 1e-2, "the input drove the plant: {moved}");
    let m = d.join("pump.ema");
    for (scenario, needle) in [
        ("Short", "ends at 5 s, before the run's end at 12 s"),
        ("Column", "has no column `q_cmd`"),
        ("Volts", "is not a unit of the input"),
    ] {
        let (code, _, err) = run(&["simulate", m.to_str().unwrap(), "--scenario", scenario]);
        assert_eq!(code, 1, "{scenario}: {err}");
        assert!(err.contains(needle), "{scenario}: {err}");
        assert!(err.contains("pump.ema:"), "{scenario}: not located: {err}");
    }
}
