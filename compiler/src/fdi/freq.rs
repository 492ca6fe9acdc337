//! Frequency grids and peaks of frequency responses, shared by the
//! normalization of filters and their verification.

use super::FdiOptions;
use crate::numerics::DescriptorSystem;

/// The grid of a model: 0, 30 log-spaced points over its frequency range
/// (two decades beyond its slowest and fastest nonzero pole), and a high
/// frequency (below Nyquist in discrete time).
pub fn grid(sys: &DescriptorSystem, opts: &FdiOptions) -> Vec<f64> {
    let (lo, hi) = super::frequency_range(sys, opts);
    let mut g = vec![0.0];
    for k in 0..30 {
        g.push(lo * (hi / lo).powf(k as f64 / 29.0));
    }
    let top = match sys.ts {
        Some(ts) => std::f64::consts::PI / ts,
        None => hi * 1e2,
    };
    g.retain(|&w| w <= top);
    g.push(top);
    g
}

/// The largest value of `gain` over the grid `freqs` (ascending, ω ≥ 0),
/// refined by a golden-section search between the neighbours of the best
/// grid point, in log ω (an interval from ω = 0 is searched from a
/// hundredth of its upper end: evaluations closer to a pole at the origin
/// that the realization keeps, cancelled, are rounding): an H∞ norm to
/// about 1e-6 relative for a single peak per grid interval.
pub fn peak(freqs: &[f64], gain: impl Fn(f64) -> f64) -> f64 {
    let vals: Vec<f64> = freqs.iter().map(|&w| gain(w)).collect();
    let Some((k, &best)) = vals.iter().enumerate().max_by(|a, b| a.1.total_cmp(b.1)) else {
        return 0.0;
    };
    let (lo, hi) = (
        freqs[k.saturating_sub(1)],
        freqs[(k + 1).min(freqs.len() - 1)],
    );
    if hi <= lo || hi <= 0.0 {
        return best;
    }
    let lo = if lo > 0.0 { lo } else { 1e-2 * hi };
    let (mut a, mut b) = (lo.ln(), hi.ln());
    let at = |t: f64| gain(t.exp());
    let g = (5f64.sqrt() - 1.0) / 2.0;
    let (mut c, mut d) = (b - g * (b - a), a + g * (b - a));
    let (mut fc, mut fd) = (at(c), at(d));
    let mut top = best.max(fc).max(fd);
    for _ in 0..40 {
        if fc > fd {
            b = d;
            d = c;
            fd = fc;
            c = b - g * (b - a);
            fc = at(c);
        } else {
            a = c;
            c = d;
            fc = fd;
            d = a + g * (b - a);
            fd = at(d);
        }
        top = top.max(fc).max(fd);
    }
    top
}
