//! `fdic validate --html PAGE`: the validation report as one
//! self-contained HTML page — inline CSS, the plots as inline SVG, no
//! scripts, no external resource — that can be mailed or attached to a
//! review as it is. It reads the report as its JSON (the schema of
//! `--format json`), so the page and the JSON cannot disagree.

use crate::plot::Figure;
use serde_json::Value;
use std::fmt::Write;

fn esc(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

fn num(v: &Value) -> String {
    match v.as_f64() {
        Some(x) => fdic_compiler::pipeline::fmt_num(x),
        None => "-".into(),
    }
}

/// Seven significant digits, as the `threshold` statement writes them.
pub fn precise(v: &Value) -> String {
    match v.as_f64() {
        Some(x) => format!("{x:.6e}"),
        None => "-".into(),
    }
}

fn text(v: &Value) -> String {
    match v {
        Value::String(s) => esc(s),
        Value::Null => "-".into(),
        other => esc(&other.to_string()),
    }
}

fn list(v: &Value) -> Vec<Value> {
    v.as_array().cloned().unwrap_or_default()
}

/// "min / median / max" of a spread, or "-".
fn spread(v: &Value) -> String {
    if v.is_null() {
        return "-".into();
    }
    format!(
        "{} / {} / {}",
        num(&v["min"]),
        num(&v["median"]),
        num(&v["max"])
    )
}

const STYLE: &str = "body{font-family:system-ui,sans-serif;margin:2em;max-width:1000px;color:#222}\
table{border-collapse:collapse;margin:1em 0;font-size:.9em}th,td{border:1px solid #bbb;padding:.3em .6em;text-align:right}\
th{background:#eee}td.l,th.l{text-align:left}.bad{color:#b00;font-weight:bold}.ok{color:#070}\
figure{margin:1.5em 0}figcaption{font-weight:bold;margin-bottom:.5em}";

/// The page: the campaign, thresholds, per fault scenario the detection
/// and isolation figures, and each scenario's nominal run (`figures`).
pub fn page(report: &Value, figures: &[(String, Figure)]) -> String {
    let r = report;
    let mut s = String::new();
    let title = format!("Validation of bank {}", text(&r["bank"]));
    let _ = write!(
        s,
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n<title>{title}</title>\n<style>{STYLE}</style>\n</head>\n<body>\n<h1>{title}</h1>\n"
    );
    let residuals = list(&r["residuals"]);
    let faults = list(&r["faults"]);
    let _ = writeln!(
        s,
        "<p>{} residual(s) over the faults {}; {} run(s) per scenario (run 0 nominal, the others with parameters drawn in the scenarios' ranges); {} runs in {} s on {} thread(s).</p>",
        residuals.len(),
        faults.iter().map(text).collect::<Vec<_>>().join(", "),
        num(&r["runs_per_scenario"]),
        list(&r["outcomes"]).len(),
        num(&r["wall_seconds"]),
        num(&r["threads"]),
    );
    // Thresholds.
    let _ = writeln!(
        s,
        "<h2>Thresholds</h2>\n<p>The margin {} times the largest evaluation θ of the fault-free runs ({}); persistence {} sample(s).</p>",
        num(&r["margin"]),
        list(&r["fault_free"]).iter().map(text).collect::<Vec<_>>().join(", "),
        num(&r["persistence"]),
    );
    s.push_str("<table id=\"thresholds\">\n<tr><th class=\"l\">residual</th><th class=\"l\">signature</th><th>largest fault-free θ</th><th>threshold</th><th>previous</th></tr>\n");
    let sig = list(&r["signature"]);
    for (i, name) in residuals.iter().enumerate() {
        let row: String = list(&sig.get(i).cloned().unwrap_or(Value::Null))
            .iter()
            .map(|b| if b.as_bool() == Some(true) { "1" } else { "0" })
            .collect::<Vec<_>>()
            .join(" ");
        let _ = writeln!(
            s,
            "<tr><td class=\"l\">{}</td><td class=\"l\">[{}]</td><td>{}</td><td>{}</td><td>{}</td></tr>",
            text(name),
            row,
            precise(&r["peak_theta"][i]),
            precise(&r["thresholds"][i]),
            precise(&r["previous_thresholds"][i]),
        );
    }
    s.push_str("</table>\n");
    let alarms = r["fault_free_false_alarms"].as_u64().unwrap_or(0);
    let _ = writeln!(
        s,
        "<p class=\"{}\">False alarms in fault-free runs: {alarms}.</p>",
        if alarms == 0 { "ok" } else { "bad" }
    );
    // Fault scenarios.
    s.push_str("<h2>Fault scenarios</h2>\n<table id=\"faults\">\n<tr><th class=\"l\">scenario</th><th class=\"l\">faults</th><th>runs</th><th>detected</th><th>isolated</th><th>missed</th><th>false alarms</th><th>wrong isolations</th><th>detection time (s) min / median / max</th><th>isolation time (s)</th><th class=\"l\">final answers</th></tr>\n");
    for f in list(&r["fault_cases"]) {
        let bad = |k: &str| f[k].as_u64().unwrap_or(0) > 0;
        let cell = |k: &str| {
            format!(
                "<td{}>{}</td>",
                if bad(k) { " class=\"bad\"" } else { "" },
                num(&f[k])
            )
        };
        let answers = list(&f["answers"])
            .iter()
            .map(|a| format!("{} ×{}", text(&a[0]), num(&a[1])))
            .collect::<Vec<_>>()
            .join(", ");
        let _ = writeln!(
            s,
            "<tr><td class=\"l\">{}</td><td class=\"l\">{}</td><td>{}</td><td>{}</td><td>{}</td>{}{}{}<td>{}</td><td>{}</td><td class=\"l\">{}</td></tr>",
            text(&f["scenario"]),
            list(&f["faults"]).iter().map(text).collect::<Vec<_>>().join(", "),
            num(&f["runs"]),
            num(&f["detected"]),
            num(&f["isolated"]),
            cell("missed"),
            cell("false_alarms"),
            cell("wrong_isolations"),
            spread(&f["detection_time"]),
            spread(&f["isolation_time"]),
            answers,
        );
    }
    s.push_str("</table>\n");
    // The nominal runs.
    s.push_str("<h2>Nominal runs</h2>\n");
    for (caption, fig) in figures {
        let _ = writeln!(
            s,
            "<figure>\n<figcaption>{}</figcaption>\n{}\n</figure>",
            esc(caption),
            fig.to_svg()
        );
    }
    s.push_str("</body>\n</html>\n");
    s
}
