//! Validation of a bank on simulated runs: thresholds from the fault-free
//! runs, then per fault run the detection and isolation metrics, with the
//! decision logic of [`crate::monitor`] applied to the recorded evaluations.
//!
//! A threshold `τ_i` is the margin times the largest evaluation `θ_i` over
//! every fault-free run. The evaluations do not depend on the thresholds,
//! so the decisions under the new thresholds are recomputed from the
//! recorded `θ` with the monitor's own counting rule ([`count_step`]) and
//! decision ([`decide`]); nothing is simulated twice.

use crate::monitor::{decide, Decision, Logic};
use crate::simulate::MonitorTrace;
use serde::Serialize;

/// The default margin over the largest fault-free evaluation.
pub const DEFAULT_MARGIN: f64 = 1.5;

/// Fired flags and decisions of a trace under `thresholds`.
pub fn decisions(
    tr: &MonitorTrace,
    thresholds: &[f64],
    logic: &Logic,
) -> (Vec<Vec<bool>>, Vec<Decision>) {
    let nres = tr.residuals.len();
    let mut count = vec![0u32; nres];
    let mut latched = None;
    let mut fired = vec![Vec::with_capacity(tr.time.len()); nres];
    let mut dec = Vec::with_capacity(tr.time.len());
    let mut now = vec![false; nres];
    for k in 0..tr.time.len() {
        for i in 0..nres {
            now[i] = logic.count(&mut count[i], tr.theta[i][k], thresholds[i]);
            fired[i].push(now[i]);
        }
        dec.push(logic.hold(&mut latched, decide(&now, &tr.signature)));
    }
    (fired, dec)
}

/// What one run shows under given thresholds.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct Outcome {
    pub scenario: String,
    pub run: usize,
    /// Parameter values of the run (empty for the nominal one).
    pub parameters: Vec<(String, f64)>,
    /// Injected faults: index into the bank's faults and onset.
    pub faults: Vec<(String, f64)>,
    /// Largest evaluation per residual before the first onset (the whole
    /// run when fault-free).
    pub peak_theta: Vec<f64>,
    /// Per residual: the first time it fired after the onset, relative to it.
    pub fired_after: Vec<Option<f64>>,
    /// A residual fired before any fault (or at all in a fault-free run).
    pub false_alarm: bool,
    /// First firing of a residual sensitive to the fault, after the onset.
    pub detection_time: Option<f64>,
    /// First decision naming the injected fault, after the onset; with
    /// several faults injected, the first time the fired residuals are
    /// exactly the union of their signature columns (the combination is
    /// recognized), after the last onset.
    pub isolation_time: Option<f64>,
    /// With several faults: the union of their signature columns (which
    /// residuals must fire), per residual.
    pub expected_pattern: Option<Vec<bool>>,
    /// A decision naming another fault after the onset.
    pub wrong_isolation: bool,
    pub final_decision: String,
}

/// Score a run's trace under `thresholds`. `faults` holds the injected
/// faults' indices in the bank (faults the bank does not monitor are
/// ignored) and onsets.
pub fn score(
    tr: &MonitorTrace,
    scenario: &str,
    run: usize,
    parameters: Vec<(String, f64)>,
    injected: &[(String, f64)],
    thresholds: &[f64],
    logic: &Logic,
) -> Outcome {
    let (fired, dec) = decisions(tr, thresholds, logic);
    let onset = injected
        .iter()
        .map(|(_, t)| *t)
        .fold(f64::INFINITY, f64::min);
    let end = tr.time.last().copied().unwrap_or(0.0) + 1.0;
    let before = if onset.is_finite() { onset } else { end };
    let nres = tr.residuals.len();
    let peak_theta = (0..nres).map(|i| tr.peak_theta(i, 0.0, before)).collect();
    let first = |i: usize, from: f64| -> Option<f64> {
        tr.time
            .iter()
            .zip(&fired[i])
            .find(|(t, f)| **t >= from && **f)
            .map(|(t, _)| *t)
    };
    let false_alarm = tr
        .time
        .iter()
        .enumerate()
        .any(|(k, &t)| t < before && (0..nres).any(|i| fired[i][k]));
    let fault_idx: Vec<usize> = injected
        .iter()
        .filter_map(|(f, _)| tr.faults.iter().position(|g| g == f))
        .collect();
    let fired_after: Vec<Option<f64>> = (0..nres)
        .map(|i| {
            if onset.is_finite() {
                first(i, onset).map(|t| t - onset)
            } else {
                None
            }
        })
        .collect();
    let detection_time = (0..nres)
        .filter(|&i| fault_idx.iter().any(|&j| tr.signature[i][j]))
        .filter_map(|i| fired_after[i])
        .fold(None, |a: Option<f64>, t| Some(a.map_or(t, |a| a.min(t))));
    let mut isolation_time = None;
    let mut wrong = false;
    let multi = fault_idx.len() >= 2;
    let expected: Vec<bool> = (0..nres)
        .map(|i| fault_idx.iter().any(|&j| tr.signature[i][j]))
        .collect();
    let last_onset = injected
        .iter()
        .filter(|(f, _)| tr.faults.contains(f))
        .map(|(_, t)| *t)
        .fold(f64::NEG_INFINITY, f64::max);
    if onset.is_finite() {
        for (k, &t) in tr.time.iter().enumerate() {
            if t < onset {
                continue;
            }
            match dec[k] {
                // One fault named: right only when it is the one injected.
                Decision::Fault(j) if !fault_idx.contains(&j) => wrong = true,
                Decision::Fault(_) if !multi => {
                    isolation_time.get_or_insert(t - onset);
                }
                _ => {}
            }
            if multi && t >= last_onset && (0..nres).all(|i| fired[i][k] == expected[i]) {
                isolation_time.get_or_insert(t - onset);
            }
        }
    }
    let final_decision = match dec.last().copied().unwrap_or(Decision::NoFault) {
        Decision::NoFault => "no fault".to_string(),
        Decision::Fault(j) => tr.faults[j].clone(),
        Decision::Unknown => "unknown combination".to_string(),
    };
    Outcome {
        scenario: scenario.to_string(),
        run,
        parameters,
        faults: injected.to_vec(),
        peak_theta,
        fired_after,
        false_alarm,
        detection_time,
        isolation_time,
        expected_pattern: multi.then_some(expected),
        wrong_isolation: wrong,
        final_decision,
    }
}

/// Thresholds from fault-free peaks: `margin · max peak` per residual;
/// `None` for a residual that never moved (its peak is 0).
pub fn thresholds_from(peaks: &[Vec<f64>], margin: f64) -> Vec<Option<f64>> {
    let n = peaks.first().map_or(0, |p| p.len());
    (0..n)
        .map(|i| {
            let p = peaks.iter().map(|r| r[i]).fold(0.0, f64::max);
            (p > 0.0 && p.is_finite()).then_some(margin * p)
        })
        .collect()
}

/// Summary statistics of detection times.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct Spread {
    pub min: f64,
    pub median: f64,
    pub max: f64,
}

pub fn spread(values: &[f64]) -> Option<Spread> {
    if values.is_empty() {
        return None;
    }
    let mut v = values.to_vec();
    v.sort_by(f64::total_cmp);
    let n = v.len();
    let median = if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    };
    Some(Spread {
        min: v[0],
        median,
        max: v[n - 1],
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn trace(theta: Vec<Vec<f64>>) -> MonitorTrace {
        let n = theta[0].len();
        MonitorTrace {
            bank: "B".into(),
            residuals: vec!["r1".into(), "r2".into()],
            faults: vec!["f1".into(), "f2".into()],
            signature: vec![vec![true, false], vec![false, true]],
            thresholds: vec![1.0, 1.0],
            time: (0..n).map(|k| k as f64 * 0.1).collect(),
            inputs: vec![],
            sampled: vec![],
            r: theta.clone(),
            theta,
            fired: vec![vec![]; 2],
            decision: vec![],
            logic: logic(1),
        }
    }

    fn logic(persistence: u32) -> Logic {
        Logic {
            persistence,
            release: 1.0,
            latch: false,
        }
    }

    /// Hysteresis keeps a fired residual fired down to `R·τ`; a latch
    /// keeps the first isolated fault as the decision.
    #[test]
    fn hysteresis_and_latch() {
        let tr = trace(vec![
            vec![0.0, 2.0, 0.8, 0.4, 2.0, 2.0],
            vec![0.0, 0.0, 0.0, 0.0, 0.0, 2.0],
        ]);
        let plain = logic(1);
        let (fired, _) = decisions(&tr, &[1.0, 1.0], &plain);
        assert_eq!(fired[0], vec![false, true, false, false, true, true]);
        let held = Logic {
            release: 0.5,
            ..plain
        };
        let (fired, _) = decisions(&tr, &[1.0, 1.0], &held);
        assert_eq!(fired[0], vec![false, true, true, false, true, true]);
        // Both fire at the end: an unknown combination, unless latched.
        let (_, dec) = decisions(&tr, &[1.0, 1.0], &plain);
        assert_eq!(dec[5], Decision::Unknown);
        let latched = Logic {
            latch: true,
            ..plain
        };
        let (_, dec) = decisions(&tr, &[1.0, 1.0], &latched);
        assert_eq!(dec[2], Decision::Fault(0), "held while nothing fires");
        assert_eq!(dec[5], Decision::Fault(0));
        let inj = vec![("f1".to_string(), 0.05)];
        let o = score(&tr, "S", 0, vec![], &inj, &[1.0, 1.0], &latched);
        assert_eq!(o.final_decision, "f1");
    }

    /// Detection and isolation times, false alarms and wrong isolations
    /// on a hand-made trace (onset at 0.3 s).
    #[test]
    fn scoring() {
        let tr = trace(vec![
            vec![0.0, 0.2, 0.1, 0.5, 3.0, 3.0, 3.0],
            vec![0.0, 0.1, 0.1, 0.1, 0.1, 2.0, 0.1],
        ]);
        let inj = vec![("f1".to_string(), 0.3)];
        let o = score(&tr, "S", 0, vec![], &inj, &[1.0, 1.0], &logic(1));
        assert!(!o.false_alarm);
        assert!((o.detection_time.unwrap() - 0.1).abs() < 1e-12);
        assert!((o.isolation_time.unwrap() - 0.1).abs() < 1e-12);
        // r2 fires with r1 at 0.5 s: an unknown combination, not a wrong fault.
        assert!(!o.wrong_isolation);
        assert_eq!(o.final_decision, "f1");
        assert!((o.peak_theta[0] - 0.2).abs() < 1e-12);
        // Persistence 2 delays detection by one sample.
        let o = score(&tr, "S", 0, vec![], &inj, &[1.0, 1.0], &logic(2));
        assert!((o.detection_time.unwrap() - 0.2).abs() < 1e-12);
        // A threshold below the fault-free peak is a false alarm.
        let o = score(&tr, "S", 0, vec![], &inj, &[0.15, 1.0], &logic(1));
        assert!(o.false_alarm);
        // r2 alone above its threshold after the onset names f2: wrong.
        let o = score(&tr, "S", 0, vec![], &inj, &[10.0, 1.0], &logic(1));
        assert!(o.wrong_isolation && o.detection_time.is_none());
        assert_eq!(
            thresholds_from(&[vec![1.0, 0.0], vec![2.0, 0.0]], 1.5),
            vec![Some(3.0), None]
        );
    }
}
