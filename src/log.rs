//! Recorded signals given to the tool (`fdic replay --csv`): one reader that
//! checks what a log claims against the bank it is fed to.
//!
//! A log is a header `t [s],NAME [unit],...` and one row of numbers per
//! sample. Checked: every column named once; a time column (`t` or `time`)
//! in a unit of time, finite and increasing, sampled at the bank's sample
//! time (to the precision the time stamps have: epoch times near 1e9 s
//! carry about 1e-7 s); every bank input present, in a unit of the
//! input's dimension (converted to the declared unit: a column in `mm` feeds
//! an input declared in `m`), a dimensionless input only from a
//! dimensionless column; at least one sample.

use fdic_compiler::bank::FilterBank;
use fdic_compiler::units::{parse_text, Dim};

/// A CSV log: header cells and numeric rows.
pub struct Log {
    pub heads: Vec<String>,
    pub rows: Vec<Vec<f64>>,
}

/// Read a CSV log (a header row, then numbers; `,` separated; empty lines
/// skipped). Errors name the line and column.
pub fn read_csv(path: &str, text: &str) -> Result<Log, String> {
    let mut lines = text
        .lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty());
    let Some((_, head)) = lines.next() else {
        return Err(format!(
            "`{path}` is empty: expected a header row of signal names"
        ));
    };
    let heads: Vec<String> = head
        .split(',')
        .map(|h| h.trim().trim_matches('"').to_string())
        .collect();
    let mut rows = Vec::new();
    for (ln, l) in lines {
        let cells: Vec<&str> = l.split(',').collect();
        if cells.len() != heads.len() {
            return Err(format!(
                "{path}:{}: {} values, the header has {} columns",
                ln + 1,
                cells.len(),
                heads.len()
            ));
        }
        let mut row = Vec::with_capacity(cells.len());
        let mut col = 1;
        for c in cells {
            let v: f64 = c.trim().parse().map_err(|_| {
                format!(
                    "{path}:{}:{col}: `{}` is not a number (column `{}`)",
                    ln + 1,
                    c.trim().escape_debug(),
                    heads[row.len()].escape_debug()
                )
            })?;
            row.push(v);
            col += c.len() + 1;
        }
        rows.push(row);
    }
    if rows.is_empty() {
        return Err(format!(
            "`{path}` has a header and no samples\n  help: one row of numbers per sample after the header"
        ));
    }
    Ok(Log { heads, rows })
}

/// A header cell `name [unit]` split.
fn split_head(h: &str) -> (String, Option<String>) {
    match h.find('[') {
        Some(i) if h.ends_with(']') => (
            h[..i].trim().to_string(),
            Some(h[i + 1..h.len() - 1].trim().to_string()),
        ),
        _ => (h.trim().to_string(), None),
    }
}

/// The SI dimension of one second.
fn time_dim() -> Dim {
    parse_text("s").expect("`s` is a unit").dim
}

/// The header split into `(name, unit)` cells, checked (each name once,
/// one time column in a unit of time), with the time column and its SI scale.
#[allow(clippy::type_complexity)]
fn header(log: &Log, path: &str) -> Result<(Vec<(String, Option<String>)>, usize, f64), String> {
    let parsed: Vec<(String, Option<String>)> = log.heads.iter().map(|h| split_head(h)).collect();
    for (k, (n, _)) in parsed.iter().enumerate() {
        if let Some(j) = parsed[..k].iter().position(|(m, _)| m == n) {
            return Err(format!(
                "`{path}`: columns {} and {} are both `{}`\n  help: one column per signal",
                j + 1,
                k + 1,
                n.escape_debug()
            ));
        }
    }
    let times: Vec<usize> = (0..parsed.len())
        .filter(|&c| parsed[c].0 == "t" || parsed[c].0 == "time")
        .collect();
    let tcol = match times[..] {
        [c] => c,
        [] => return Err(format!("`{path}` has no time column (`t [s]` or `time`)")),
        _ => return Err(format!("`{path}` has both a `t` and a `time` column")),
    };
    let tscale = match &parsed[tcol].1 {
        Some(u) => {
            let unit = parse_text(u).map_err(|e| format!("`{path}`, column `t`: {e}"))?;
            if unit.dim != time_dim() {
                return Err(format!(
                    "`{path}`, column `t`: `[{}]` is not a unit of time (dimension {})\n  help: e.g. `t [s]` or `t [ms]`",
                    u.escape_debug(),
                    unit.dim
                ));
            }
            unit.scale
        }
        None => 1.0,
    };
    Ok((parsed, tcol, tscale))
}

/// One signal of a log in SI: the time stamps (s, strictly increasing) and
/// the column named `column`, converted from its header unit; `dim` is the
/// signal's dimension (a column without a unit is SI, and only for a
/// dimensionless signal when the dimension is known).
pub fn signal_si(
    log: &Log,
    path: &str,
    column: &str,
    dim: Option<Dim>,
) -> Result<(Vec<f64>, Vec<f64>), String> {
    let (parsed, tcol, tscale) = header(log, path)?;
    let Some(c) = parsed.iter().position(|(n, _)| n == column) else {
        let names: Vec<String> = parsed
            .iter()
            .map(|(n, _)| n.escape_debug().to_string())
            .collect();
        return Err(format!(
            "`{path}` has no column `{column}`; its columns are: {}",
            names.join(", ")
        ));
    };
    let scale = match (&parsed[c].1, dim) {
        (Some(u), _) => {
            let unit = parse_text(u).map_err(|e| format!("`{path}`, column `{column}`: {e}"))?;
            if let Some(d) = dim.filter(|d| *d != unit.dim) {
                return Err(format!(
                    "`{path}`, column `{column}`: `[{}]` (dimension {}) is not a unit of the input (dimension {d})",
                    u.escape_debug(),
                    unit.dim
                ));
            }
            unit.scale
        }
        (None, Some(d)) if d != Dim::NONE => {
            return Err(format!(
                "`{path}`, column `{column}` has no unit, the input is of dimension {d}\n  help: write the unit in the header, e.g. `{column} [V]`"
            ))
        }
        (None, _) => 1.0,
    };
    let mut times = Vec::with_capacity(log.rows.len());
    let mut values = Vec::with_capacity(log.rows.len());
    for (k, r) in log.rows.iter().enumerate() {
        let t = r[tcol] * tscale;
        let v = r[c] * scale;
        if !(t.is_finite() && v.is_finite()) {
            return Err(format!(
                "`{path}`, sample {}: a value is not a finite number",
                k + 1
            ));
        }
        if times.last().is_some_and(|&last| t <= last) {
            return Err(format!(
                "`{path}`, sample {}: time {t} s does not come after the previous sample\n  help: one row per sample, in time order",
                k + 1
            ));
        }
        times.push(t);
        values.push(v);
    }
    Ok((times, values))
}

/// The bank's inputs from a log: each column matched by name, converted
/// from the header's unit to the bank's declared one. Returns the times (s)
/// and the rows in the bank's input order.
pub fn bank_rows(
    bank: &FilterBank,
    log: &Log,
    path: &str,
) -> Result<(Vec<f64>, Vec<Vec<f64>>), String> {
    let (parsed, tcol, tscale) = header(log, path)?;
    let mut map = Vec::new();
    for bi in bank.inputs() {
        let Some(c) = parsed.iter().position(|(n, _)| *n == bi.name) else {
            let names: Vec<String> = parsed
                .iter()
                .map(|(n, _)| n.escape_debug().to_string())
                .collect();
            return Err(format!(
                "`{path}` has no column `{}` (a bank input); its columns are: {}",
                bi.name,
                names.join(", ")
            ));
        };
        let declared = match &bi.unit {
            Some(b) => {
                parse_text(b)
                    .map_err(|e| format!("bank input `{}`: {e}", bi.name))?
                    .dim
            }
            None => Dim::NONE,
        };
        // Factor from the column's unit to the bank's declared unit.
        let factor = match &parsed[c].1 {
            None => 1.0,
            Some(u) => {
                let unit =
                    parse_text(u).map_err(|e| format!("`{path}`, column `{}`: {e}", bi.name))?;
                if unit.dim != declared {
                    return Err(format!(
                        "`{path}`, column `{}`: `[{}]` (dimension {}) is not a unit of the input, declared in [{}] (dimension {declared})\n  help: give the column in [{}] or a unit of the same dimension",
                        bi.name,
                        u.escape_debug(),
                        unit.dim,
                        bi.unit.as_deref().unwrap_or("1"),
                        bi.unit.as_deref().unwrap_or("1"),
                    ));
                }
                unit.scale / bi.scale
            }
        };
        map.push((c, factor));
    }
    let mut time = Vec::with_capacity(log.rows.len());
    let mut rows = Vec::with_capacity(log.rows.len());
    for (k, r) in log.rows.iter().enumerate() {
        let t = r[tcol] * tscale;
        if !t.is_finite() {
            return Err(format!(
                "`{path}`, sample {}: the time stamp `{}` is not a finite number",
                k + 1,
                r[tcol]
            ));
        }
        if let Some(&last) = time.last() {
            if t <= last {
                return Err(format!(
                    "`{path}`, sample {}: time {t} s does not come after {last} s\n  help: one row per sample, in time order",
                    k + 1
                ));
            }
        }
        time.push(t);
        rows.push(
            map.iter()
                .map(|&(c, f)| if f == 1.0 { r[c] } else { r[c] * f })
                .collect(),
        );
    }
    if let Some(ts) = bank.sample_time() {
        for w in time.windows(2) {
            // The precision of the time stamps themselves: a few ulps of
            // their size, beside a relative 1e-6 of the sample time.
            let resolution = 8.0 * f64::EPSILON * w[0].abs().max(w[1].abs());
            if ((w[1] - w[0]) - ts).abs() > 1e-6 * ts + resolution {
                return Err(format!(
                    "`{path}`: samples {} s apart at t = {} s; the bank runs at {ts} s (resample the log to the bank's sample time)",
                    w[1] - w[0],
                    w[0]
                ));
            }
        }
        if time.len() >= 2 {
            // The stamps must resolve the sample time at all.
            let resolution = 8.0 * f64::EPSILON * time[time.len() - 1].abs();
            if resolution > 0.5 * ts {
                return Err(format!(
                    "`{path}`: time stamps near {} s cannot resolve the sample time {ts} s in double precision\n  help: write times relative to the start of the log",
                    time[time.len() - 1]
                ));
            }
        }
    }
    Ok((time, rows))
}
