//! The map from a frequency to a point of the complex plane, and stability
//! regions, for continuous (`λ = jω`, left half plane) and discrete
//! (`λ = e^{jωTs}`, unit disc) systems: written once, used everywhere.

use super::complex::C64;

/// `jω` (continuous) or `e^{jωTs}` (discrete) for `ω` in rad/s.
pub fn frequency_point(w: f64, ts: Option<f64>) -> C64 {
    match ts {
        Some(ts) => C64::new((w * ts).cos(), (w * ts).sin()),
        None => C64::new(0.0, w),
    }
}

/// A real point of the "right half" of the plane for test evaluations:
/// `s = ω` (continuous) or `z = e^{ωTs}` (discrete), `ω > 0`.
pub fn real_point(w: f64, ts: Option<f64>) -> f64 {
    match ts {
        Some(ts) => (w * ts).exp(),
        None => w,
    }
}

/// A real stable point for a frequency: `−ω` (continuous) or `e^{−ωTs}` (discrete).
pub fn stable_point(w: f64, ts: Option<f64>) -> f64 {
    match ts {
        Some(ts) => (-w * ts).exp(),
        None => -w,
    }
}

/// The frequency (rad/s) a pole stands for: `|λ|` (continuous) or
/// `|ln λ| / Ts` (discrete; a pole at `z = 0` is infinitely fast).
pub fn pole_frequency(z: C64, ts: Option<f64>) -> f64 {
    match ts {
        Some(ts) => {
            let r = z.abs();
            if r == 0.0 {
                f64::INFINITY
            } else {
                C64::new(r.ln(), z.im.atan2(z.re)).abs() / ts
            }
        }
        None => z.abs(),
    }
}

/// A stability region: `Re λ ≤ margin` (continuous) or `|λ| ≤ margin`
/// (discrete).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Region {
    pub discrete: bool,
    pub margin: f64,
}

impl Region {
    /// The region with the given margin, or the default one: `−√ε` (continuous),
    /// `1 − √ε` (discrete), Varga's `smarg` defaults.
    pub fn new(discrete: bool, margin: Option<f64>) -> Region {
        let d = f64::EPSILON.sqrt();
        Region {
            discrete,
            margin: margin.unwrap_or(if discrete { 1.0 - d } else { -d }),
        }
    }
    /// The measure the margin bounds: `Re λ` or `|λ|`.
    pub fn measure(&self, z: C64) -> f64 {
        if self.discrete {
            z.abs()
        } else {
            z.re
        }
    }
    /// Whether `z` lies in the region, allowing `slack` relative to `max(1, |margin|)`.
    pub fn contains(&self, z: C64, slack: f64) -> bool {
        self.measure(z) <= self.margin + slack * self.margin.abs().max(1.0)
    }
    /// The point of the region's boundary "at" `z`: the real part (or the
    /// modulus) moved to the margin, the rest kept.
    pub fn project(&self, z: C64, degree: f64) -> C64 {
        if self.discrete {
            let r = z.abs();
            if r == 0.0 {
                C64::real(degree)
            } else {
                z * (degree / r)
            }
        } else {
            C64::new(degree, z.im)
        }
    }
}

/// [`spiral_points`] with the points within `1e-6` (relative) of a pole
/// left out (a transfer matrix is not evaluated on its poles).
pub fn spiral_points_off_poles(poles: &[C64], ts: Option<f64>) -> Vec<C64> {
    spiral_points(poles, ts)
        .into_iter()
        .filter(|&z| {
            poles
                .iter()
                .all(|&p| (z - p).abs() > 1e-6 * p.abs().max(1.0))
        })
        .collect()
}

/// Seven test points for comparing transfer matrices: a spiral in the
/// right half plane over the range of the pole magnitudes `poles` (from
/// 0.3 times the smallest nonzero one, or 1, to 3 times the largest), or
/// points of modulus 1.3 in discrete time.
pub fn spiral_points(poles: &[C64], ts: Option<f64>) -> Vec<C64> {
    let top = poles.iter().map(|z| z.abs()).fold(1.0, f64::max);
    let mags: Vec<f64> = poles
        .iter()
        .map(|z| z.abs())
        .filter(|&m| m > 1e-8 * top)
        .collect();
    let lo = mags.iter().copied().fold(top, f64::min).min(1.0);
    (0..7)
        .map(|i| {
            let t = i as f64 / 6.0;
            let w = lo * 0.3 * (top * 3.0 / (lo * 0.3)).powf(t);
            let ang = 0.2 + 1.1 * t;
            match ts {
                None => C64::new(w * ang.cos(), w * ang.sin()),
                Some(ts) => {
                    let th = (w * ts).min(3.0);
                    C64::new(1.3 * th.cos(), 1.3 * th.sin())
                }
            }
        })
        .collect()
}
