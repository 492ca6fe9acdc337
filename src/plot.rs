//! Plots as SVG: stacked panels sharing the time axis, lines with a legend,
//! dashed horizontal lines (thresholds) and vertical markers (fault onsets).
//! Plain text output, deterministic, no dependency.

use std::fmt::Write;

/// One line of a panel.
pub struct Series {
    pub name: String,
    pub y: Vec<f64>,
}

/// A dashed reference line, horizontal at `value`.
pub struct Level {
    pub name: String,
    pub value: f64,
}

pub struct Panel {
    pub title: String,
    pub unit: String,
    pub series: Vec<Series>,
    pub levels: Vec<Level>,
}

pub struct Figure {
    pub title: String,
    pub time: Vec<f64>,
    pub panels: Vec<Panel>,
    /// Vertical markers: (label, time).
    pub markers: Vec<(String, f64)>,
}

const COLORS: [&str; 8] = [
    "#1f77b4", "#d62728", "#2ca02c", "#ff7f0e", "#9467bd", "#8c564b", "#e377c2", "#17becf",
];
const WIDTH: f64 = 900.0;
const PANEL_H: f64 = 190.0;
const LEFT: f64 = 80.0;
const RIGHT: f64 = 170.0;
const TOP: f64 = 40.0;

/// The most points drawn per line (min and max kept per pixel column).
const MAX_POINTS: usize = 2400;

fn esc(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// A "nice" tick step for a span (1, 2 or 5 times a power of ten).
fn tick_step(span: f64) -> f64 {
    let raw = span / 5.0;
    let p = 10f64.powf(raw.log10().floor());
    let m = raw / p;
    p * if m < 1.5 {
        1.0
    } else if m < 3.5 {
        2.0
    } else if m < 7.5 {
        5.0
    } else {
        10.0
    }
}

fn fmt_tick(v: f64, step: f64) -> String {
    if v.abs() < step * 1e-9 {
        return "0".into();
    }
    if (1e-3..1e5).contains(&step.abs()) {
        let decimals = (-step.log10().floor()).max(0.0) as usize;
        format!("{v:.decimals$}")
    } else {
        format!("{v:.1e}")
    }
}

/// Indices to draw: every point, or per bucket its first, min and max.
fn decimate(y: &[f64]) -> Vec<usize> {
    if y.len() <= MAX_POINTS {
        return (0..y.len()).collect();
    }
    let buckets = MAX_POINTS / 3;
    let per = y.len().div_ceil(buckets);
    let mut out = Vec::new();
    for start in (0..y.len()).step_by(per) {
        let end = (start + per).min(y.len());
        let (mut lo, mut hi) = (start, start);
        for i in start..end {
            if y[i] < y[lo] {
                lo = i;
            }
            if y[i] > y[hi] {
                hi = i;
            }
        }
        let mut idx = [start, lo, hi];
        idx.sort_unstable();
        out.extend(idx);
    }
    out.dedup();
    out
}

impl Figure {
    /// The figure as SVG: panels, axes, ticks, series, levels, legend.
    /// (Long, about 165 lines: one pass over the panels writing the
    /// document in order.)
    pub fn to_svg(&self) -> String {
        let n = self.panels.len().max(1) as f64;
        let height = TOP + n * (PANEL_H + 30.0) + 30.0;
        let mut s = String::new();
        let _ = writeln!(
            s,
            r#"<svg xmlns="http://www.w3.org/2000/svg" width="{WIDTH}" height="{height}" viewBox="0 0 {WIDTH} {height}" font-family="sans-serif" font-size="11">"#
        );
        let _ = writeln!(s, r#"<rect width="100%" height="100%" fill="white"/>"#);
        let _ = writeln!(
            s,
            r#"<text x="{}" y="22" font-size="14" text-anchor="middle">{}</text>"#,
            WIDTH / 2.0,
            esc(&self.title)
        );
        let (t0, t1) = (
            self.time.first().copied().unwrap_or(0.0),
            self.time.last().copied().unwrap_or(1.0),
        );
        let t1 = if t1 > t0 { t1 } else { t0 + 1.0 };
        let pw = WIDTH - LEFT - RIGHT;
        let xs = |t: f64| LEFT + (t - t0) / (t1 - t0) * pw;
        for (k, p) in self.panels.iter().enumerate() {
            let top = TOP + k as f64 * (PANEL_H + 30.0);
            let finite = p
                .series
                .iter()
                .flat_map(|s| s.y.iter())
                .chain(p.levels.iter().map(|l| &l.value))
                .copied()
                .filter(|v| v.is_finite());
            let (mut lo, mut hi) = finite.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
                (a.min(v), b.max(v))
            });
            if !lo.is_finite() {
                (lo, hi) = (-1.0, 1.0);
            }
            if hi - lo <= 1e-300 + 1e-12 * hi.abs() {
                let pad = if hi == 0.0 { 1.0 } else { 0.1 * hi.abs() };
                lo -= pad;
                hi += pad;
            }
            let pad = 0.05 * (hi - lo);
            let (lo, hi) = (lo - pad, hi + pad);
            let ys = |v: f64| top + PANEL_H - (v - lo) / (hi - lo) * PANEL_H;
            let _ = writeln!(
                s,
                "<rect x=\"{LEFT}\" y=\"{top}\" width=\"{pw}\" height=\"{PANEL_H}\" fill=\"none\" stroke=\"#888\"/>"
            );
            let _ = writeln!(
                s,
                "<text x=\"{LEFT}\" y=\"{}\" font-size=\"12\">{}{}</text>",
                top - 5.0,
                esc(&p.title),
                if p.unit.is_empty() {
                    String::new()
                } else {
                    format!(" [{}]", esc(&p.unit))
                }
            );
            let step = tick_step(hi - lo);
            let mut v = (lo / step).ceil() * step;
            while v <= hi {
                let y = ys(v);
                let _ = writeln!(
                    s,
                    "<line x1=\"{LEFT}\" y1=\"{y:.1}\" x2=\"{:.1}\" y2=\"{y:.1}\" stroke=\"#eee\"/><text x=\"{:.1}\" y=\"{:.1}\" text-anchor=\"end\">{}</text>",
                    LEFT + pw,
                    LEFT - 4.0,
                    y + 4.0,
                    fmt_tick(v, step)
                );
                v += step;
            }
            let tstep = tick_step(t1 - t0);
            let mut t = (t0 / tstep).ceil() * tstep;
            while t <= t1 + 1e-12 {
                let x = xs(t);
                let _ = writeln!(
                    s,
                    "<text x=\"{x:.1}\" y=\"{:.1}\" text-anchor=\"middle\">{}</text>",
                    top + PANEL_H + 13.0,
                    fmt_tick(t, tstep)
                );
                t += tstep;
            }
            for (label, tm) in &self.markers {
                let x = xs(*tm);
                let _ = writeln!(
                    s,
                    "<line x1=\"{x:.1}\" y1=\"{top}\" x2=\"{x:.1}\" y2=\"{:.1}\" stroke=\"#555\" stroke-dasharray=\"2,3\"/><text x=\"{:.1}\" y=\"{:.1}\" fill=\"#555\">{}</text>",
                    top + PANEL_H,
                    x + 3.0,
                    top + 11.0,
                    esc(label)
                );
            }
            for (i, l) in p.levels.iter().enumerate() {
                let y = ys(l.value);
                let c = COLORS[i % COLORS.len()];
                let _ = writeln!(
                    s,
                    "<line x1=\"{LEFT}\" y1=\"{y:.1}\" x2=\"{:.1}\" y2=\"{y:.1}\" stroke=\"{c}\" stroke-dasharray=\"6,4\"/>",
                    LEFT + pw
                );
            }
            for (i, ser) in p.series.iter().enumerate() {
                let c = COLORS[i % COLORS.len()];
                let mut d = String::new();
                let mut pen = false;
                for idx in decimate(&ser.y) {
                    let (t, v) = (self.time[idx], ser.y[idx]);
                    if !v.is_finite() {
                        pen = false;
                        continue;
                    }
                    let _ = write!(
                        d,
                        "{}{:.1},{:.1} ",
                        if pen { "L" } else { "M" },
                        xs(t),
                        ys(v)
                    );
                    pen = true;
                }
                let _ = writeln!(
                    s,
                    "<path d=\"{}\" fill=\"none\" stroke=\"{c}\" stroke-width=\"1.2\"/>",
                    d.trim_end()
                );
                let ly = top + 14.0 + 15.0 * i as f64;
                let _ = writeln!(
                    s,
                    "<line x1=\"{:.1}\" y1=\"{ly:.1}\" x2=\"{:.1}\" y2=\"{ly:.1}\" stroke=\"{c}\" stroke-width=\"2\"/><text x=\"{:.1}\" y=\"{:.1}\">{}</text>",
                    LEFT + pw + 10.0,
                    LEFT + pw + 30.0,
                    LEFT + pw + 35.0,
                    ly + 4.0,
                    esc(&ser.name)
                );
            }
            let base = top + 14.0 + 15.0 * p.series.len() as f64;
            for (i, l) in p.levels.iter().enumerate() {
                let c = COLORS[i % COLORS.len()];
                let ly = base + 15.0 * i as f64;
                let _ = writeln!(
                    s,
                    "<line x1=\"{:.1}\" y1=\"{ly:.1}\" x2=\"{:.1}\" y2=\"{ly:.1}\" stroke=\"{c}\" stroke-dasharray=\"6,4\"/><text x=\"{:.1}\" y=\"{:.1}\">{}</text>",
                    LEFT + pw + 10.0,
                    LEFT + pw + 30.0,
                    LEFT + pw + 35.0,
                    ly + 4.0,
                    esc(&l.name)
                );
            }
        }
        let _ = writeln!(
            s,
            "<text x=\"{}\" y=\"{:.1}\" text-anchor=\"middle\">time [s]</text>",
            LEFT + pw / 2.0,
            height - 8.0
        );
        s.push_str("</svg>\n");
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ticks_and_decimation() {
        assert_eq!(tick_step(10.0), 2.0);
        assert_eq!(tick_step(0.003), 0.0005);
        let y: Vec<f64> = (0..10_000).map(|i| (i as f64 * 0.01).sin()).collect();
        let idx = decimate(&y);
        assert!(idx.len() <= MAX_POINTS + 3);
        // The extremes survive.
        let max = idx.iter().map(|&i| y[i]).fold(f64::MIN, f64::max);
        assert!((max - 1.0).abs() < 1e-3);
    }
}
