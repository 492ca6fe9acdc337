//! `fdic simulate`, `fdic replay` and `fdic validate`: the verified bank on
//! the nonlinear model it came from, and on recorded data.

use crate::front::Front;
use crate::output::write_all_or_none;
use crate::plot::{Figure, Level, Panel, Series};
use crate::prepared::prepare;
use crate::{MODEL_ERROR, OK, USAGE};
use fdic_runtime::monitor::Decision;
use fdic_runtime::simulate::{MonitorTrace, Run};
use std::io::Write;
use std::path::Path;

fn header(name: &str, unit: &Option<String>) -> String {
    match unit {
        Some(u) => format!("{name} [{u}]"),
        None => name.to_string(),
    }
}

/// The run as CSV: the time, the scenario's inputs and faults, the model
/// outputs (those the bank reads as `clean.NAME`, without noise), the bank
/// inputs as sampled (what a logger records, noise included; `fdic replay`
/// reads these), then per residual `r`, `θ`
/// and `fired`, and the decision code (0 none, j + 1 fault j, −1 unknown).
/// Numbers are written to round trip.
pub fn to_csv(run: &Run) -> String {
    let mut s = String::new();
    let bank_inputs: Vec<&str> = run
        .monitor
        .as_ref()
        .map(|m| m.inputs.iter().map(|(n, _)| n.as_str()).collect())
        .unwrap_or_default();
    // Every column of the run; a model output the bank reads is the clean
    // (noise-free, continuous-time) value, named `clean.NAME`: the column
    // named NAME is the sampled one, with its noise.
    let keep: Vec<usize> = (0..run.columns.len()).collect();
    let mut heads: Vec<String> = keep
        .iter()
        .map(|&c| {
            let name = &run.columns[c].name;
            if bank_inputs.contains(&name.as_str()) {
                header(&format!("clean.{name}"), &run.columns[c].unit)
            } else {
                header(name, &run.columns[c].unit)
            }
        })
        .collect();
    let rows = run.columns[0].values.len();
    // Monitor samples at the recorded times (the recorded grid is the
    // monitor's, possibly every k-th sample).
    let mut at = Vec::new();
    if let Some(m) = &run.monitor {
        heads.extend(m.inputs.iter().map(|(n, u)| header(n, u)));
        for r in &m.residuals {
            heads.push(r.clone());
        }
        for r in &m.residuals {
            heads.push(format!("theta.{r}"));
        }
        for r in &m.residuals {
            heads.push(format!("fired.{r}"));
        }
        heads.push("decision".into());
        let mut j = 0;
        for i in 0..rows {
            let t = run.columns[0].values[i];
            while j + 1 < m.time.len() && m.time[j] < t - 1e-12 {
                j += 1;
            }
            at.push(j);
        }
    }
    s.push_str(&heads.join(","));
    s.push('\n');
    for (i, j) in (0..rows).zip(at.iter().copied().chain(std::iter::repeat(0))) {
        let mut cells: Vec<String> = keep
            .iter()
            .map(|&c| format!("{}", run.columns[c].values[i]))
            .collect();
        if let Some(m) = &run.monitor {
            cells.extend(m.sampled[j].iter().map(|v| format!("{v}")));
            cells.extend(m.r.iter().map(|r| format!("{}", r[j])));
            cells.extend(m.theta.iter().map(|r| format!("{}", r[j])));
            cells.extend(m.fired.iter().map(|r| format!("{}", u8::from(r[j]))));
            cells.push(format!("{}", m.decision[j].code()));
        }
        s.push_str(&cells.join(","));
        s.push('\n');
    }
    s
}

fn decision_text(d: Decision, faults: &[String]) -> String {
    match d {
        Decision::NoFault => "no fault".into(),
        Decision::Fault(j) => faults[j].clone(),
        Decision::Unknown => "unknown combination".into(),
    }
}

/// The panel of a residual's evaluation θ against its threshold.
pub fn evaluation_panel(residual: &str, theta: &[f64], threshold: f64) -> Panel {
    Panel {
        title: format!("evaluation θ of {residual} against its threshold"),
        unit: String::new(),
        series: vec![Series {
            name: format!("θ {residual}"),
            y: theta.to_vec(),
        }],
        levels: vec![Level {
            name: format!("threshold {}", fdic_compiler::pipeline::fmt_num(threshold)),
            value: threshold,
        }],
    }
}

/// The plot of a run: inputs, outputs, residuals with thresholds and onsets.
pub fn figure(run: &Run, title: &str) -> Figure {
    let time = run.columns[0].values.clone();
    let mut panels = Vec::new();
    for c in &run.columns[1..] {
        panels.push(Panel {
            title: c.name.clone(),
            unit: c.unit.clone().unwrap_or_default(),
            series: vec![Series {
                name: c.name.clone(),
                y: c.values.clone(),
            }],
            levels: vec![],
        });
    }
    let mut fig_time = time;
    if let Some(m) = &run.monitor {
        // Residual panels on the monitor's grid when it is the recorded one.
        let same = m.time.len() == fig_time.len();
        if !same {
            fig_time = m.time.clone();
            panels.clear();
        }
        for (i, r) in m.residuals.iter().enumerate() {
            panels.push(Panel {
                title: format!("residual {r}"),
                unit: String::new(),
                series: vec![Series {
                    name: r.clone(),
                    y: m.r[i].clone(),
                }],
                levels: vec![],
            });
            panels.push(evaluation_panel(r, &m.theta[i], m.thresholds[i]));
        }
    }
    Figure {
        title: title.to_string(),
        time: fig_time,
        panels,
        markers: run
            .onsets
            .iter()
            .map(|(f, t)| (format!("{f} onset"), *t))
            .collect(),
    }
}

/// The text summary of a run.
pub fn summary(run: &Run, wall: f64) -> String {
    let st = &run.stats;
    let mut s = format!(
        "scenario `{}`: {} s simulated in {wall:.2} s ({}; {})\n",
        run.scenario,
        run.columns[0].values.last().copied().unwrap_or(0.0),
        run.method,
        st.counts()
    );
    for w in run.stats.warnings() {
        s.push_str(&format!("  warning: {w}\n"));
    }
    let end = run.columns[0].values.last().copied().unwrap_or(0.0);
    for (f, t) in &run.onsets {
        if *t <= end {
            s.push_str(&format!("  fault `{f}` injected at {t} s\n"));
        } else {
            s.push_str(&format!(
                "  fault `{f}` not injected: its onset at {t} s is after the end of the run\n"
            ));
        }
    }
    if let Some(m) = &run.monitor {
        let first = run
            .onsets
            .iter()
            .map(|(_, t)| *t)
            .fold(f64::INFINITY, f64::min);
        s.push_str(&format!(
            "  bank `{}` in the loop, {} samples\n",
            m.bank,
            m.time.len()
        ));
        // The threshold applies to the evaluation θ (not to |r|): θ is
        // what the table compares with it; |r| beside it for the size.
        s.push_str(
            "  residual  threshold    peak θ before fault  peak θ       peak |r|     first fired\n",
        );
        for (i, r) in m.residuals.iter().enumerate() {
            let end = m.time.last().copied().unwrap_or(0.0) + 1.0;
            let fired = m
                .first_fired(i, 0.0)
                .map_or("never".to_string(), |t| format!("{t:.3} s"));
            s.push_str(&format!(
                "  {:<9} {:<12} {:<20} {:<12} {:<12} {}\n",
                r,
                crate::fmt_num(m.thresholds[i]),
                if first.is_finite() {
                    crate::fmt_num(m.peak_theta(i, 0.0, first))
                } else {
                    "-".into()
                },
                crate::fmt_num(m.peak_theta(i, 0.0, end)),
                crate::fmt_num(m.peak(i, 0.0, end)),
                fired
            ));
        }
        s.push_str("  (a residual fires when its evaluation θ reaches the threshold; see `evaluation` and `persistence`)\n");
        // Detection and isolation counted as `fdic validate` counts them.
        let injected: Vec<(String, f64)> = run
            .onsets
            .iter()
            .filter(|(_, t)| *t <= end)
            .cloned()
            .collect();
        if !injected.is_empty() {
            let o = fdic_runtime::validate::score(
                m,
                &run.scenario,
                0,
                vec![],
                &injected,
                &m.thresholds,
                &m.logic,
            );
            let t = |x: Option<f64>| x.map_or("never".to_string(), |x| format!("after {x:.3} s"));
            s.push_str(&format!(
                "  detected {}, isolated {} (first decision naming the fault; as `fdic validate` counts){}\n",
                t(o.detection_time),
                t(o.isolation_time),
                if o.wrong_isolation { "; another fault was named too" } else { "" }
            ));
        }
        let last = m.decision.last().copied().unwrap_or(Decision::NoFault);
        s.push_str(&format!(
            "  decision at the end: {}{}\n",
            decision_text(last, &m.faults),
            if m.logic.latch { " (latched)" } else { "" }
        ));
    }
    s
}

/// The options of `fdic simulate`.
pub struct SimulateOptions<'a> {
    pub duration: Option<f64>,
    pub no_events: bool,
    pub csv: Option<&'a str>,
    pub plot: Option<&'a str>,
}

/// `fdic simulate`.
pub fn simulate_cmd(
    path: &str,
    scenario: &str,
    opts: SimulateOptions<'_>,
    out: &mut dyn Write,
    err: &mut dyn Write,
) -> i32 {
    let SimulateOptions {
        duration,
        no_events,
        csv,
        plot,
    } = opts;
    if let Some(p) = plot {
        if !p.ends_with(".svg") {
            let _ = writeln!(
                err,
                "error: `--plot {p}`: plots are written as SVG\n  help: name the file `*.svg` (browsers and most editors open it; convert with e.g. `rsvg-convert` for PNG)"
            );
            return USAGE;
        }
    }
    let front = match Front::load(path, err) {
        Ok(v) => v,
        Err(c) => return c,
    };
    let ast = front.file();
    if ast.scenario(scenario).is_none() {
        let names: Vec<&str> = ast.scenarios.iter().map(|s| s.name.name.as_str()).collect();
        crate::unknown_name(err, "scenario", scenario, path, &names);
        return USAGE;
    }
    let (session, id) = front.session();
    let mut prep = match prepare(session, id, scenario, err) {
        Ok(p) => p,
        Err(c) => return c,
    };
    if let Some(d) = duration {
        if !(d.is_finite() && d > 0.0) {
            let _ = writeln!(
                err,
                "error: `--duration` must be a positive number of seconds"
            );
            return USAGE;
        }
        if let Err(e) = prep.set_duration(d) {
            let _ = writeln!(err, "error: `--duration {d}`: {e}");
            return USAGE;
        }
    }
    if no_events {
        prep.plan.locate_events = false;
    }
    let clock = std::time::Instant::now();
    let run = match prep.run(prep.plan.seed) {
        Ok(r) => r,
        Err(e) => {
            let _ = writeln!(err, "error: scenario `{scenario}`: {e}");
            return MODEL_ERROR;
        }
    };
    let wall = clock.elapsed().as_secs_f64();
    let mut files: Vec<(&Path, String)> = Vec::new();
    if let Some(c) = csv {
        files.push((Path::new(c), to_csv(&run)));
    }
    if let Some(p) = plot {
        let title = format!(
            "{}: {}",
            run.scenario,
            prep.plan.doc.clone().unwrap_or_default()
        );
        files.push((Path::new(p), figure(&run, &title).to_svg()));
    }
    if let Err(e) = write_all_or_none(&files, &[Path::new(path)]) {
        let _ = writeln!(err, "error: {e}");
        return USAGE;
    }
    if write!(out, "{}", summary(&run, wall)).is_err() {
        return USAGE;
    }
    for (p, _) in &files {
        if writeln!(out, "wrote {}", p.display()).is_err() {
            return USAGE;
        }
    }
    OK
}

/// The replay's CSV: the time, then per residual `r`, `θ`, `fired`, and the decision.
pub fn trace_csv(tr: &MonitorTrace) -> String {
    let mut s = String::from("t [s]");
    for r in &tr.residuals {
        s.push_str(&format!(",{r}"));
    }
    for r in &tr.residuals {
        s.push_str(&format!(",theta.{r}"));
    }
    for r in &tr.residuals {
        s.push_str(&format!(",fired.{r}"));
    }
    s.push_str(",decision\n");
    for j in 0..tr.time.len() {
        s.push_str(&format!("{}", tr.time[j]));
        for r in &tr.r {
            s.push_str(&format!(",{}", r[j]));
        }
        for r in &tr.theta {
            s.push_str(&format!(",{}", r[j]));
        }
        for r in &tr.fired {
            s.push_str(&format!(",{}", u8::from(r[j])));
        }
        s.push_str(&format!(",{}\n", tr.decision[j].code()));
    }
    s
}

/// `fdic replay`.
pub fn replay_cmd(
    path: &str,
    spec: &str,
    log_path: &str,
    csv: Option<&str>,
    plot: Option<&str>,
    out: &mut dyn Write,
    err: &mut dyn Write,
) -> i32 {
    let bank =
        match crate::front::bank_of(&crate::front::BankSource::Spec { file: path, spec }, err) {
            Ok(b) => b,
            Err(c) => return c,
        };
    if bank.sample_time().is_none() {
        let _ = writeln!(err, "error: `{spec}` is a continuous bank\n  help: add `sample_time` to the specification; replay steps the discrete bank at the log's samples");
        return MODEL_ERROR;
    }
    let Some(text) = crate::read_input(log_path, crate::InputKind::Log, err) else {
        return USAGE;
    };
    let log = match crate::log::read_csv(log_path, &text) {
        Ok(l) => l,
        Err(e) => {
            let _ = writeln!(err, "error: {e}");
            return USAGE;
        }
    };
    let (time, rows) = match crate::log::bank_rows(&bank, &log, log_path) {
        Ok(v) => v,
        Err(e) => {
            let _ = writeln!(err, "error: {e}");
            return USAGE;
        }
    };
    let tr = match MonitorTrace::replay(&bank, &time, &rows) {
        Ok(t) => t,
        Err(e) => {
            let _ = writeln!(err, "error: {e}");
            return MODEL_ERROR;
        }
    };
    let mut files: Vec<(&Path, String)> = Vec::new();
    if let Some(c) = csv {
        files.push((Path::new(c), trace_csv(&tr)));
    }
    if let Some(p) = plot {
        if !p.ends_with(".svg") {
            let _ = writeln!(
                err,
                "error: `--plot {p}`: plots are written as SVG\n  help: name the file `*.svg`"
            );
            return USAGE;
        }
        let run = Run {
            scenario: format!("replay of {log_path}"),
            method: String::new(),
            columns: vec![fdic_runtime::simulate::Column {
                name: "t".into(),
                unit: Some("s".into()),
                values: tr.time.clone(),
            }],
            monitor: Some(tr.clone()),
            stats: Default::default(),
            onsets: vec![],
            final_state: vec![],
            events: vec![],
        };
        files.push((
            Path::new(p),
            figure(&run, &format!("{spec} on {log_path}")).to_svg(),
        ));
    }
    if let Err(e) = write_all_or_none(&files, &[Path::new(path), Path::new(log_path)]) {
        let _ = writeln!(err, "error: {e}");
        return USAGE;
    }
    let mut s = format!(
        "replay of `{log_path}` ({} samples) through bank `{}`\n",
        tr.time.len(),
        tr.bank
    );
    for (i, r) in tr.residuals.iter().enumerate() {
        let fired = tr
            .first_fired(i, f64::NEG_INFINITY)
            .map_or("never fired".to_string(), |t| {
                format!("first fired at {t} s")
            });
        s.push_str(&format!(
            "  {r}: peak θ {} against threshold {} (peak |r| {}), {fired}\n",
            crate::fmt_num(tr.peak_theta(i, f64::NEG_INFINITY, f64::INFINITY)),
            crate::fmt_num(tr.thresholds[i]),
            crate::fmt_num(tr.peak(i, f64::NEG_INFINITY, f64::INFINITY))
        ));
    }
    let last = tr.decision.last().copied().unwrap_or(Decision::NoFault);
    s.push_str(&format!(
        "  decision at the end: {}\n",
        decision_text(last, &tr.faults)
    ));
    if write!(out, "{s}").is_err() {
        return USAGE;
    }
    for (p, _) in &files {
        if writeln!(out, "wrote {}", p.display()).is_err() {
            return USAGE;
        }
    }
    OK
}
