//! One row of a signature matrix (or the whole fault detection problem) as
//! the least-order search takes it: the transfer matrices it decouples and
//! detects, in canonical coordinates that do not depend on the model's
//! realization or units.
//!
//! For a row model (inputs `[u | d, f₀ | f₁ | …]`, `f₀` the faults the row
//! decouples, `f₁` those it must see):
//! 1. Proper descriptor models are brought to standard form.
//! 2. The design range `[lo, hi]` (rad/s): the slowest and fastest nonzero
//!    pole frequency of a minimal realization of `[G_u G_d G_f]` (a property
//!    of the transfer matrix, not of the realization; computed zeros below
//!    `1e-8` of the fastest are integrators, not slow poles).
//! 3. Test points: three real points in the right half plane (`ω·{0.29,
//!    1.7, 6.3}`, `ω = √(lo·hi)`; `e^{ωTs}` in discrete time), moved off any
//!    pole.
//! 4. Canonical scaling ([`Sampled::canonical_scaling`]): the outputs of
//!    `G_e = [G; I 0]` (measured outputs and known inputs) and the controls
//!    are scaled by powers of two to unit size over the plant's channels at
//!    the test points, then every column: a change of units of a signal is
//!    undone up to a factor of √2, a fault's units touch nothing but its
//!    own column, and structural decisions do not depend on units.
//! 5. `g`: the scaled `[G_u G_d G_f₀; I 0 0]` — the system the residual
//!    must annihilate — with its values at sample points spread two decades
//!    beyond the design range (for the sampled conditions of
//!    [`crate::numerics::annihilator`], which need nothing else), and a
//!    minimal realization of it (for the resolvent conditions). `gf`: the
//!    scaled `[G_f₁; 0]`.
//! 6. `q = p_e − rank G_e,ud`, the dimension of the left nullspace (Varga's `rdim`).
//! 7. Strong detection at `ω_l`: the poles of `gf` on the test points
//!    (within `1e-7·max(1, |z_l|)`) are split off additively,
//!    `gf = gf₀ + gf_r`; the residual must cancel them (constraint pieces).

use super::{extended, group_ranges, select_inputs, FdiOptions};
use crate::numerics::annihilator::{value_at, Piece};
use crate::numerics::complex::C64;
use crate::numerics::error::NumError;
use crate::numerics::pencil::system_poles;
use crate::numerics::region::{frequency_point, pole_frequency, real_point};
use crate::numerics::{gminreal, gss2ss, DescriptorSystem, InputGroups};
use faer::Mat;

/// The poles of a fault channel on the test frequencies, split off.
#[derive(Clone, Debug)]
pub struct StrongData {
    pub freqs: Vec<f64>,
    /// `jω_l` or `e^{jω_l Ts}`.
    pub points: Vec<C64>,
    /// The part of `gf` with poles on the test points (strictly proper), if any.
    pub gf0: Option<DescriptorSystem>,
    /// `gf − gf₀` at the test points.
    pub gfr_at: Vec<Vec<Vec<C64>>>,
    /// Constraint pieces for the annihilator space (the realization of `gf₀`).
    pub pieces: Vec<Piece>,
}

#[derive(Clone, Debug)]
pub struct RowProblem {
    /// The scaled `[G_u G_d G_f₀; I 0 0]` as given (its values enter the
    /// sampled conditions).
    pub g: DescriptorSystem,
    /// A minimal realization of it, its system pencil equilibrated (for
    /// the resolvent conditions and the staircase; `None` when it could not
    /// be formed): its outputs are `diag(g_min_out)` times those of `g`
    /// (its inputs are scaled too, which no annihilator sees).
    pub g_min: Option<DescriptorSystem>,
    pub g_min_out: Vec<f64>,
    /// Its values at the sample points of the annihilator conditions.
    pub samples: crate::numerics::annihilator::Samples,
    /// The scaled `[G_f₁; 0]` (one column per fault the row must see).
    pub gf: DescriptorSystem,
    /// Left nullspace dimension of `g`.
    pub q: usize,
    pub ts: Option<f64>,
    /// The problem's outputs are `diag(out_scale)·[y; u]`.
    pub out_scale: Vec<f64>,
    /// Per output of `g`: the ratio of the scale that makes its row unit
    /// size over every channel (faults included) to `out_scale` — the
    /// weights of the canonical element's norm (see
    /// [`super::least_order`]).
    pub element_weight: Vec<f64>,
    /// The fault columns of `gf` are the row's faults times these factors.
    pub fault_scale: Vec<f64>,
    /// Faults whose channel is zero to rounding (never seen).
    pub fault_zero: Vec<bool>,
    /// Design range (rad/s).
    pub range: (f64, f64),
    /// Real test points (step 3).
    pub test_points: Vec<f64>,
    /// `g` at the test points (for the check of every annihilator).
    pub check: Vec<crate::numerics::annihilator::CheckPoint>,
    /// `gf` at the test points.
    pub gf_at: Vec<Mat<f64>>,
    pub strong: Option<StrongData>,
    /// Constraint pieces: parts of `gf` whose poles the residual must
    /// cancel (poles outside an explicit stability margin, and for strong
    /// detection poles on the test frequencies).
    pub pieces: Vec<Piece>,
}

/// The van der Corput sequence in base 2.
pub fn vdc(mut i: usize) -> f64 {
    let (mut x, mut den) = (0.0, 1.0);
    while i > 0 {
        den *= 2.0;
        x += (i % 2) as f64 / den;
        i /= 2;
    }
    x
}

/// The power of two nearest to `1/x` (1 for zero or non-finite `x`).
fn inv_pow2(x: f64) -> f64 {
    if x > 0.0 && x.is_finite() {
        2f64.powi(-(x.log2().round() as i32))
    } else {
        1.0
    }
}

/// The design range of a system: frequencies of the poles of its transfer
/// matrix ([`significant_poles`] of a minimal realization), without its
/// integrators. The integrators are counted by
/// the staircase ([`crate::numerics::pencil::integrator_count`]) and the
/// as many smallest computed poles dropped (a chain of `k` integrators
/// comes out of the QZ as a cluster of radius `ε^{1/k}`, which is no slow
/// dynamics); any remaining pole below `1e-8` of the model's scale is a
/// computed zero too. Without other poles the range is 1 rad/s.
pub fn design_range(sys: &DescriptorSystem, opts: &FdiOptions) -> (f64, f64) {
    let min = gminreal(sys, &opts.tol).unwrap_or_else(|_| sys.clone());
    let mut poles: Vec<C64> = system_poles(&min, &opts.tol).finite_eigenvalues;
    poles.sort_by(|a, b| a.abs().total_cmp(&b.abs()));
    let integrators = crate::numerics::pencil::integrator_count(&min, &opts.tol).min(poles.len());
    let poles: Vec<C64> = significant_poles(&min, &poles[integrators..]);
    let freqs: Vec<f64> = poles
        .iter()
        .map(|&z| pole_frequency(z, sys.ts))
        .filter(|f| f.is_finite())
        .collect();
    let top = freqs.iter().copied().fold(0.0, f64::max);
    let a_size = crate::numerics::linalg::norm1(min.a.as_ref());
    let scale = top
        .max(a_size)
        .max(crate::numerics::linalg::norm1(sys.a.as_ref()));
    let nonzero: Vec<f64> = freqs
        .iter()
        .copied()
        .filter(|&f| f > 1e-8 * scale && f > 0.0)
        .collect();
    if nonzero.is_empty() {
        // Integrators only (or no dynamics): a chain of integrators has no
        // frequency of its own; 1 rad/s.
        return (1.0, 1.0);
    }
    let lo = nonzero.iter().copied().fold(f64::INFINITY, f64::min);
    let mut hi = top;
    if let Some(ts) = sys.ts {
        // Below Nyquist.
        hi = hi.min(std::f64::consts::PI / ts);
    }
    (lo.min(hi), hi)
}

/// The poles of `sys` (among `poles`) that its transfer matrix has: the
/// residue `R = lim (λ − p) G(λ)` (two-point Richardson estimate beside
/// the pole) must give a modal term `R/(λ − p)` whose peak on the frequency
/// axis, `‖R‖/|Re p|` (`‖R‖/(1 − |p|)` in discrete time), reaches `1e-6`
/// of the transfer matrix's size at the pole's frequency. A mode a minimal
/// realization kept from rounding (weakly controllable or observable, to
/// `1e-7`) is not a pole of the transfer matrix.
pub fn significant_poles(sys: &DescriptorSystem, poles: &[C64]) -> Vec<C64> {
    let norm = |v: &[Vec<C64>]| {
        v.iter()
            .flatten()
            .map(|x| x.abs().powi(2))
            .sum::<f64>()
            .sqrt()
    };
    poles
        .iter()
        .copied()
        .filter(|&p| {
            let r = p.abs().max(1e-12);
            let dir = C64::new(
                std::f64::consts::FRAC_1_SQRT_2,
                std::f64::consts::FRAC_1_SQRT_2,
            );
            let d1 = dir * (1e-5 * r);
            let d2 = d1 * 2.0;
            let (Some(g1), Some(g2)) = (sys.eval(p + d1), sys.eval(p + d2)) else {
                return true;
            };
            // R ≈ 2 d1 G(p + d1) − d2 G(p + d2).
            let res: Vec<Vec<C64>> = g1
                .iter()
                .zip(&g2)
                .map(|(a, b)| {
                    a.iter()
                        .zip(b)
                        .map(|(x, y)| *x * d1 * 2.0 - *y * d2)
                        .collect()
                })
                .collect();
            let damping = match sys.ts {
                Some(_) => (1.0 - p.abs()).abs(),
                None => p.re.abs(),
            }
            .max(1e-3 * r);
            let peak = norm(&res) / damping;
            // The size of G around the pole's frequency.
            let w = pole_frequency(p, sys.ts);
            let size = [3.0, 0.3]
                .iter()
                .filter_map(|&f| sys.eval(frequency_point(w * f, sys.ts)))
                .map(|v| norm(&v))
                .fold(0.0, f64::max);
            !(size > 0.0 && peak < 1e-6 * size)
        })
        .collect()
}

/// A minimal realization of `g` for the resolvent conditions: the smallest
/// of those at relative tolerances `rtol`, `1e-8`, `1e-6` whose transfer
/// matrix equals `g`'s at the check points to `1e-9` (relative, Frobenius).
/// Modes that rounding left weakly controllable or observable in the given
/// realization (copies of a pole split between a controllable and an
/// uncontrollable part, in random coordinates) survive the tight tolerance;
/// the looser one removes them, and the values prove that nothing of the
/// transfer matrix went with them.
fn validated_minreal(
    g: &DescriptorSystem,
    check: &[crate::numerics::annihilator::CheckPoint],
    opts: &FdiOptions,
) -> Option<DescriptorSystem> {
    let rtol = opts.tol.rtol.unwrap_or(super::FDI_RTOL);
    let first = gminreal(g, &opts.tol).ok()?;
    let mut best = first.clone();
    for loose in [1e-8, 1e-6] {
        if loose <= rtol {
            continue;
        }
        let mut t = opts.tol;
        t.rtol = Some(loose);
        let Ok(m) = gminreal(g, &t) else {
            continue;
        };
        if m.order() >= best.order() {
            continue;
        }
        // Column by column (a channel of small size must not go unseen).
        let same = check.iter().all(|(z, gz, _)| {
            m.eval(*z)
                .is_some_and(|mz| crate::numerics::realization::columns_agree(&mz, gz, 1e-9, 1e-15))
        });
        if same && !check.is_empty() {
            best = m;
        }
    }
    Some(best)
}

/// Real test points for a system with design range `range`, off its poles.
pub fn test_points(sys: &DescriptorSystem, range: (f64, f64), opts: &FdiOptions) -> Vec<f64> {
    let poles = system_poles(sys, &opts.tol).finite_eigenvalues;
    let w = (range.0 * range.1).sqrt();
    [0.29, 1.7, 6.3]
        .iter()
        .map(|&a| {
            let mut x = real_point(w * a, sys.ts);
            for _ in 0..40 {
                let near = poles
                    .iter()
                    .any(|z| (*z - C64::real(x)).abs() <= 1e-3 * x.abs().max(1e-3));
                if !near {
                    break;
                }
                x *= 1.13;
            }
            x
        })
        .collect()
}

/// A system's values at real points, and which of its columns and rows
/// are zero to rounding.
///
/// The rounding level of column `j` at a point `x` is
/// `ε (n + 1)(‖C‖_F ‖X_j‖ + ‖D_j‖)` with `X = (xE − A)⁻¹ B`: what evaluating
/// a transfer function that is exactly zero leaves in floating point. A
/// column whose values stay within `10³` times that level at every point is
/// zero (a channel that is structurally present but numerically null, as an
/// input driving only unobservable modes in rotated coordinates): it is
/// neither scaled up to unit size nor counted as seen. The same for rows.
pub struct Sampled {
    pub values: Vec<Mat<f64>>,
    pub zero_cols: Vec<bool>,
    pub zero_rows: Vec<bool>,
}

/// [`Sampled`] of `sys` at `points` (points where `xE − A` is singular are skipped).
pub fn sample(sys: &DescriptorSystem, points: &[f64]) -> Sampled {
    use faer::linalg::solvers::Solve;
    let (n, m, p) = (sys.order(), sys.ninputs(), sys.noutputs());
    let eps = f64::EPSILON * (n as f64 + 1.0) * 1e3;
    let cn = crate::numerics::linalg::norm_fro(sys.c.as_ref());
    let mut zero_cols = vec![true; m];
    let mut zero_rows = vec![true; p];
    let mut values = Vec::new();
    for &x in points {
        let xm = if n == 0 {
            Mat::zeros(0, m)
        } else {
            let pen = Mat::from_fn(n, n, |i, j| {
                let e = match &sys.e {
                    Some(e) => e[(i, j)],
                    None => f64::from(u8::from(i == j)),
                };
                x * e - sys.a[(i, j)]
            });
            pen.full_piv_lu().solve(&sys.b)
        };
        if !(0..xm.nrows()).all(|i| (0..m).all(|j| xm[(i, j)].is_finite())) {
            continue;
        }
        let g = &sys.c * &xm + &sys.d;
        let xf = crate::numerics::linalg::norm_fro(xm.as_ref());
        for j in 0..m {
            let gj = (0..p).map(|i| g[(i, j)].powi(2)).sum::<f64>().sqrt();
            let xj = (0..n).map(|i| xm[(i, j)].powi(2)).sum::<f64>().sqrt();
            let dj = (0..p).map(|i| sys.d[(i, j)].powi(2)).sum::<f64>().sqrt();
            if gj > eps * (cn * xj + dj) {
                zero_cols[j] = false;
            }
        }
        for i in 0..p {
            let gi = (0..m).map(|j| g[(i, j)].powi(2)).sum::<f64>().sqrt();
            let ci = (0..n).map(|k| sys.c[(i, k)].powi(2)).sum::<f64>().sqrt();
            let di = (0..m).map(|j| sys.d[(i, j)].powi(2)).sum::<f64>().sqrt();
            if gi > eps * (ci * xf + di) {
                zero_rows[i] = false;
            }
        }
        values.push(g);
    }
    Sampled {
        values,
        zero_cols,
        zero_rows,
    }
}

impl Sampled {
    /// The canonical scaling: powers of two for the rows (outputs) and the
    /// columns (inputs). Each output row to unit size over the plant's
    /// channels alone — the first `plant` columns, `[G_u G_d; I 0]` — at
    /// every point; then each column to unit size. A row's factor depends
    /// on its own values only (a part of the model with fewer outputs
    /// scales the others alike), a change of units of an output is undone
    /// (to the rounding of the factors to powers of two), and a fault's
    /// units enter nothing but its own column: a position fault in metres
    /// beside velocity and current faults scales no output (with the fault
    /// columns in the rows' sizes, as before, it scaled the position output
    /// by its own 1 and made the other faults invisible to every residual).
    /// An output whose plant part is rounding beside its fault part (one
    /// that only faults reach) is scaled by its whole row. Zero rows and
    /// columns get 1.
    pub fn canonical_scaling(&self, plant: usize) -> (Vec<f64>, Vec<f64>) {
        let (p, m) = (self.zero_rows.len(), self.zero_cols.len());
        let plant = plant.min(m);
        let size = |i: usize, cols: std::ops::Range<usize>, c: &[f64]| -> f64 {
            self.values
                .iter()
                .map(|v| {
                    cols.clone()
                        .map(|j| (v[(i, j)] * c[j]).powi(2))
                        .sum::<f64>()
                })
                .sum::<f64>()
                .sqrt()
        };
        let ones = vec![1.0; m];
        let r: Vec<f64> = (0..p)
            .map(|i| {
                if self.zero_rows[i] {
                    return 1.0;
                }
                let pl = size(i, 0..plant, &ones);
                let all = size(i, 0..m, &ones);
                inv_pow2(if pl > 1e-10 * all { pl } else { all })
            })
            .collect();
        let c: Vec<f64> = (0..m)
            .map(|j| {
                if self.zero_cols[j] {
                    return 1.0;
                }
                let sq: f64 = self
                    .values
                    .iter()
                    .map(|v| (0..p).map(|i| (r[i] * v[(i, j)]).powi(2)).sum::<f64>())
                    .sum();
                inv_pow2(sq.sqrt())
            })
            .collect();
        (r, c)
    }
}

/// `diag(rows)·sys·diag(cols)`.
pub fn scaled(sys: &DescriptorSystem, rows: &[f64], cols: &[f64]) -> DescriptorSystem {
    let mut s = sys.clone();
    for i in 0..s.noutputs() {
        for k in 0..s.order() {
            s.c[(i, k)] *= rows[i];
        }
        for j in 0..s.ninputs() {
            s.d[(i, j)] *= rows[i] * cols[j];
        }
    }
    for k in 0..s.order() {
        for j in 0..s.ninputs() {
            s.b[(k, j)] *= cols[j];
        }
    }
    s
}

impl RowProblem {
    /// The problem of a row model (see [`super::synthesis::row_model`]):
    /// controls, then disturbances with the decoupled faults, then the faults
    /// to detect; noise and aux are ignored here.
    /// (Long, about 190 lines: the problem's pieces — canonical scaling,
    /// minimal realization, samples, test points, check points, constraint
    /// pieces, strong data — are computed once in dependency order and
    /// stored together.)
    pub fn new(model: &DescriptorSystem, opts: &FdiOptions) -> Result<RowProblem, NumError> {
        let sys = gss2ss(model, &opts.tol).unwrap_or_else(|_| model.clone());
        let [u, d, f, w, _] = group_ranges(&sys.groups);
        let cols: Vec<usize> = u.clone().chain(d.clone()).chain(f.clone()).collect();
        let ext = extended(&select_inputs(
            &sys,
            &cols,
            InputGroups {
                controls: u.len(),
                disturbances: d.len(),
                faults: f.len(),
                ..Default::default()
            },
        ));
        let range = design_range(&ext, opts);
        let pts = test_points(&ext, range, opts);
        let sampled = sample(&ext, &pts);
        let (out_scale, in_scale) = sampled.canonical_scaling(u.len() + d.len());
        let (all_scale, _) = sampled.canonical_scaling(cols.len());
        let element_weight: Vec<f64> = all_scale
            .iter()
            .zip(&out_scale)
            .map(|(a, b)| a / b)
            .collect();
        let ext_s = scaled(&ext, &out_scale, &in_scale);
        let (mu, md, mf) = (u.len(), d.len(), f.len());
        // Decoupled inputs whose channel is zero to rounding are no
        // constraint (and their rounding must not count as a rank).
        let ud: Vec<usize> = (0..mu + md).filter(|&j| !sampled.zero_cols[j]).collect();
        let g_raw = select_inputs(
            &ext_s,
            &ud,
            InputGroups {
                controls: ud.len(),
                ..Default::default()
            },
        );
        // What the residual must annihilate, as given (only its values
        // enter; its states are shared with `gf`). Near a mode that cancels
        // in its transfer matrix, or far above a strictly proper channel's
        // corner, a value is a cancellation of larger terms: the checks
        // allow each column its rounding level there
        // ([`crate::numerics::annihilator::CheckPoint`]).
        let g = g_raw;
        let g_eval = &g;
        let fcols: Vec<usize> = (mu + md..mu + md + mf).collect();
        let gf = select_inputs(
            &ext_s,
            &fcols,
            InputGroups {
                faults: mf,
                ..Default::default()
            },
        );
        let pe = ext.noutputs();
        let rtol = opts.tol.rtol.unwrap_or(super::FDI_RTOL);
        // Sample points: real, log-spaced over two decades beyond the design
        // range in van der Corput order (every prefix spread), moved off the
        // poles of g; enough for any order the search reaches.
        let g_poles = system_poles(g_eval, &opts.tol).finite_eigenvalues;
        let npool = 6 * g.order() + 48;
        let (a, b) = ((range.0 / 100.0).ln(), (range.1 * 100.0).ln());
        let mut points = Vec::with_capacity(npool);
        let mut values = Vec::with_capacity(npool);
        let mut i = 0;
        while points.len() < npool && i < 8 * npool + 64 {
            i += 1;
            let x = real_point((a + (b - a) * vdc(i)).exp(), sys.ts);
            if g_poles
                .iter()
                .any(|z| (*z - C64::real(x)).abs() <= 1e-3 * x.abs().max(1e-12))
            {
                continue;
            }
            if let Some(v) = value_at(g_eval, x) {
                points.push(x);
                values.push(v);
            }
        }
        let samples = crate::numerics::annihilator::Samples { points, values };
        let rank = crate::numerics::annihilator::normal_rank(
            &samples.values[..samples.values.len().min(8)],
            rtol,
        );
        let q = pe - rank;
        // Every annihilator is checked at the real test points and on a
        // frequency grid over two decades beyond the design range, away from
        // the eigenvalues of g's realization (near an uncontrollable or
        // unobservable one, evaluating g amplifies rounding).
        let grid_points = (0..24)
            .map(|i| range.0 / 100.0 * (1e4 * range.1 / range.0).powf(i as f64 / 23.0))
            .map(|w| frequency_point(w, sys.ts))
            .filter(|&z| {
                g_poles
                    .iter()
                    .all(|&p| (z - p).abs() > 1e-3 * p.abs().max(z.abs()))
            });
        let check: Vec<crate::numerics::annihilator::CheckPoint> = pts
            .iter()
            .map(|&x| C64::real(x))
            .chain(grid_points)
            .filter_map(|z| crate::numerics::annihilator::check_point(g_eval, z))
            .collect();
        let gf_at = pts
            .iter()
            .map(|&x| value_at(&gf, x).unwrap_or_else(|| Mat::zeros(pe, mf)))
            .collect();
        // With an explicit stability margin, the internal form's poles
        // (those of the fault channels the filter does not cancel) must lie
        // inside it too: the poles beyond it become constraint pieces. A
        // pole on the margin to the spread of a computed multiple pole
        // (`CLUSTER_RADIUS`: a double pole at the margin comes out as a pair
        // `√ε` either side) is on it, as verification judges it; a filter
        // that keeps a pole just beyond is repaired after synthesis
        // ([`super::repair`]).
        let region = crate::numerics::region::Region::new(sys.ts.is_some(), opts.smarg);
        let beyond =
            |z: C64| opts.smarg.is_some() && !region.contains(z, super::verify::CLUSTER_RADIUS);
        let (strong, pieces) = if opts.fd_freq.is_empty() {
            let pieces = match cancelled_part(&gf, opts, beyond)? {
                Some((bad, _)) => vec![Piece::of(&bad)],
                None => Vec::new(),
            };
            (None, pieces)
        } else {
            let sd = strong_data(&gf, &opts.fd_freq, sys.ts, opts, beyond)?;
            let pieces = sd.pieces.clone();
            (Some(sd), pieces)
        };
        // Approximate synthesis needs a stable noise response `R_w = Q [G_w; 0]`
        // (its co-outer factor is inverted): the noise channel's poles outside
        // the stability region (an integrator the noise drives, a pole on the
        // imaginary axis, or beyond an explicit margin) are cancelled by the
        // filter as the fault channels' are — constraint pieces, which may
        // raise the order.
        let mut pieces = pieces;
        if opts.approximate && !w.is_empty() {
            // `[G_w; 0]` over `[y; u]` (the controls' rows zero).
            let uw = extended(&select_inputs(
                &sys,
                &u.clone().chain(w.clone()).collect::<Vec<_>>(),
                InputGroups {
                    controls: u.len(),
                    noise: w.len(),
                    ..Default::default()
                },
            ));
            let gw = scaled(
                &select_inputs(
                    &uw,
                    &(u.len()..u.len() + w.len()).collect::<Vec<_>>(),
                    InputGroups {
                        noise: w.len(),
                        ..Default::default()
                    },
                ),
                &out_scale,
                &vec![1.0; w.len()],
            );
            let stable = crate::numerics::region::Region::new(sys.ts.is_some(), None);
            let outside = |z: C64| beyond(z) || !stable.contains(z, 0.0);
            if let Some((bad, _)) = cancelled_part(&gw, opts, outside)? {
                pieces.push(Piece::of(&bad));
            }
        }
        let (g_min, g_min_out) = match validated_minreal(&g, &check, opts) {
            Some(m) => (Some(crate::numerics::ops::equilibrate(&m)), vec![1.0; pe]),
            None => (None, vec![1.0; pe]),
        };
        Ok(RowProblem {
            g,
            g_min,
            g_min_out,
            gf,
            samples,
            q,
            ts: sys.ts,
            element_weight,
            out_scale,
            fault_scale: in_scale[mu + md..mu + md + mf].to_vec(),
            fault_zero: sampled.zero_cols[mu + md..mu + md + mf].to_vec(),
            range,
            test_points: pts,
            check,
            gf_at,
            strong,
            pieces,
        })
    }

    /// Fault `j`'s channel's typical size: its largest norm at the real
    /// test points (the unit of the strong gain test).
    pub fn typical_size(&self, j: usize) -> f64 {
        self.gf_at
            .iter()
            .map(|g| {
                (0..g.nrows())
                    .map(|i| g[(i, j)].powi(2))
                    .sum::<f64>()
                    .sqrt()
            })
            .fold(0.0, f64::max)
    }

    /// Number of columns of a residual filter (`p + m_u`).
    pub fn pe(&self) -> usize {
        self.g.noutputs()
    }
    pub fn nfaults(&self) -> usize {
        self.gf.ninputs()
    }

    /// `[g, g_fj]`: what the residual annihilates with fault `j` (of the
    /// row's faults) decoupled too, on `g`'s realization (`g` and `gf`
    /// share their states).
    pub fn with_fault(&self, j: usize) -> DescriptorSystem {
        let mut s = self.g.clone();
        let (n, m) = (s.order(), s.ninputs());
        s.b = Mat::from_fn(n, m + 1, |i, c| {
            if c < m {
                self.g.b[(i, c)]
            } else {
                self.gf.b[(i, j)]
            }
        });
        s.d = Mat::from_fn(s.noutputs(), m + 1, |i, c| {
            if c < m {
                self.g.d[(i, c)]
            } else {
                self.gf.d[(i, j)]
            }
        });
        s.input_names.push(self.gf.input_names[j].clone());
        s.groups = InputGroups {
            controls: m + 1,
            ..Default::default()
        };
        s
    }
}

/// A minimal realization of `g` that keeps its transfer matrix: of those
/// at the tolerance in force, `1e-8` and `1e-6` ([`gminreal`]), the one of
/// least order whose transfer matrix equals `g`'s
/// ([`crate::numerics::realization::same_transfer`]). Modes that rounding
/// leaves weakly controllable or observable (an uncontrollable mode added
/// next to a pole of the plant, in random coordinates) survive the tight
/// tolerance and, kept, raise the minimal indices of the system pencil.
/// The flag says whether the order is certain: no looser tolerance gave a
/// smaller order that changes the transfer matrix (a mode that is neither
/// clearly removable nor clearly part of it).
pub fn minimal(g: &DescriptorSystem, opts: &FdiOptions) -> Option<(DescriptorSystem, bool)> {
    let r0 = opts.tol.rtol.unwrap_or(super::FDI_RTOL);
    let mut best = gminreal(g, &opts.tol).ok()?;
    let mut certain = true;
    for loose in [1e-8, 1e-6] {
        if loose <= r0 {
            continue;
        }
        let mut t = opts.tol;
        t.rtol = Some(loose);
        let Ok(m) = gminreal(g, &t) else { continue };
        if m.order() < best.order() {
            if crate::numerics::realization::same_transfer(&m, g) {
                best = m;
            } else {
                certain = false;
            }
        }
    }
    Some((best, certain))
}

/// The left minimal indices of a system's transfer matrix, ascending, and
/// the relative tolerance of the staircase that decided them: the
/// Kronecker indices of the system pencil of a minimal realization
/// ([`gminreal`]), the staircase run on the equilibrated pencil
/// ([`crate::numerics::ops::equilibrate_pencil`]), so that neither a
/// non-minimal realization (an uncontrollable mode that the outputs see
/// raises the indices of the pencil: its rows must cancel it) nor the
/// units of the signals move them.
///
/// The staircase runs at the tolerance in force and at each decade above
/// it up to `1e-6`. A minimal realization computed from a non-minimal one
/// carries its rounding (on a 32-state flight model reduced to its 22
/// states, a finite zero merged into a minimal index at `1e-10` and stood
/// apart from `1e-8` on, where the 22-state model as published gives the
/// same structure at every tolerance from `1e-10`), so each structure found
/// is put to a test: the left nullspace basis it defines
/// ([`crate::numerics::nullspace::glnull`] at that tolerance `r`) must
/// annihilate the system to `max(1e-10, 10 r)` of `‖N(z)‖ ‖G(z)‖` at three
/// test points (and have `q` rows, when the normal rank is known from the
/// samples), and the one of least degree sum among those that do
/// is the minimal basis (a basis of the same space of larger degree sum is
/// not minimal; a rank decision that erred the other way leaves a "basis"
/// that does not annihilate). Ties go to the tightest tolerance. `None`
/// when no minimal realization could be formed, when its order is not
/// certain ([`minimal`]), or when no structure passes: the caller then
/// decides from the annihilator spaces alone.
pub fn left_minimal_indices(
    g: &DescriptorSystem,
    q: Option<usize>,
    opts: &FdiOptions,
) -> Option<(Vec<usize>, f64)> {
    let (min, certain) = minimal(g, opts)?;
    if !certain {
        return None;
    }
    let (eq, _) = crate::numerics::ops::equilibrate_pencil(&min);
    let r0 = opts.tol.rtol.unwrap_or(super::FDI_RTOL);
    let tol_at = |r: f64| {
        let mut t = opts.tol;
        t.rtol = Some(r);
        t
    };
    let mut grid = vec![r0];
    let mut r = r0 * 10.0;
    while r <= 1.0000001e-6 {
        grid.push(r);
        r *= 10.0;
    }
    let found: Vec<Vec<usize>> = grid
        .iter()
        .map(|&r| crate::numerics::pencil::system_zeros(&eq, &tol_at(r)).left_indices)
        .collect();
    let scale = eq.a.nrows().max(1) as f64;
    let pts = [
        C64::new(0.31 * scale.sqrt(), 0.9),
        C64::new(0.07, 2.3),
        C64::new(1.7, -0.4),
    ];
    // (A basis computed with the rank decisions of tolerance `r` is exact
    // to about `r`: the bar is `max(1e-10, 10 r)`.)
    let annihilates = |r: f64| -> bool {
        let bar = (10.0 * r).max(1e-10);
        let Ok(nl) = crate::numerics::nullspace::glnull(&eq, 0, &tol_at(r)) else {
            return false;
        };
        pts.iter().all(|&z| {
            let (Some(nz), Some(gz)) = (nl.sys.eval(z), eq.eval(z)) else {
                return false;
            };
            let gn = gz
                .iter()
                .flatten()
                .map(|x| x.abs().powi(2))
                .sum::<f64>()
                .sqrt();
            nz.iter().all(|nr| {
                let nn = nr.iter().map(|x| x.abs().powi(2)).sum::<f64>().sqrt();
                let m = gz.first().map_or(0, |r| r.len());
                (0..m).all(|j| {
                    let v = nr
                        .iter()
                        .zip(&gz)
                        .fold(C64::ZERO, |acc, (a, grow)| acc + *a * grow[j]);
                    v.abs() <= bar * nn * gn
                })
            })
        })
    };
    let mut best: Option<(usize, usize)> = None; // (degree sum, grid index)
    for (w, ix) in found.iter().enumerate() {
        if found[..w].contains(ix) || q.is_some_and(|q| ix.len() != q) {
            continue;
        }
        let sum: usize = ix.iter().sum();
        // A minimal basis has degree sum at most the McMillan degree.
        if sum > eq.order() || best.is_some_and(|(s, _)| sum >= s) {
            continue;
        }
        if annihilates(grid[w]) {
            best = Some((sum, w));
        }
    }
    best.map(|(_, w)| (found[w].clone(), grid[w]))
}

/// The left minimal indices of `g` at the relative tolerance `rtol`
/// (the staircase of [`left_minimal_indices`] at one tolerance).
pub fn left_minimal_indices_at(
    g: &DescriptorSystem,
    opts: &FdiOptions,
    rtol: f64,
) -> Option<Vec<usize>> {
    let (min, _) = minimal(g, opts)?;
    let (eq, _) = crate::numerics::ops::equilibrate_pencil(&min);
    let mut t = opts.tol;
    t.rtol = Some(rtol);
    Some(crate::numerics::pencil::system_zeros(&eq, &t).left_indices)
}

/// `dim V_k` for the left minimal indices `ix`: `Σ_{εᵢ ≤ k} (k − εᵢ + 1)`.
pub fn space_dim(ix: &[usize], k: usize) -> usize {
    ix.iter().filter(|&&e| e <= k).map(|&e| k - e + 1).sum()
}

/// The least degree at which a fault becomes visible to the residuals that
/// decouple `g` (weakly), from two staircases: with `ε` the left minimal
/// indices of `g` and `ε'` those of `[g, g_j]`, the decoupling filters of
/// degree `≤ k` that are blind to fault `j` are `V'_k ⊆ V_k`, so fault `j`
/// is seen by some filter of degree `k` exactly when
/// `dim V'_k < dim V_k`; `None` when it is never seen (`[g, g_j]` has the
/// normal rank of `g`: `g_j` lies in its range). A structural decision on
/// equilibrated minimal realizations, independent of the filters' own
/// computed values (where a filter of degree `k` that nearly decouples can
/// look as if it saw the fault).
pub fn visibility_degree(ix: &[usize], ix_j: &[usize]) -> Option<usize> {
    if ix_j.len() >= ix.len() {
        return None;
    }
    let top = ix.iter().copied().max().unwrap_or(0);
    (0..=top).find(|&k| space_dim(ix_j, k) < space_dim(ix, k))
}

/// `gf = gf₀ + gf_r` with `gf₀` (strictly proper) holding the poles of a
/// minimal realization of `gf` that `select` picks, when there are any:
/// `(gf₀, gf_r)`.
fn cancelled_part(
    gf: &DescriptorSystem,
    opts: &FdiOptions,
    select: impl Fn(C64) -> bool,
) -> Result<Option<(DescriptorSystem, DescriptorSystem)>, NumError> {
    let min = gminreal(gf, &opts.tol)?;
    let poles = system_poles(&min, &opts.tol).finite_eigenvalues;
    if !poles.iter().any(|&z| select(z)) {
        return Ok(None);
    }
    if min.e.is_some() {
        return Err(NumError::Undefined(
            "a fault channel that is improper and has a pole the residual must cancel (on a test frequency or beyond the stability margin) is not supported".into(),
        ));
    }
    let sp = crate::numerics::split::split_by(&min, &opts.tol, select)?;
    // `split_by` keeps D with the selected part: move it to the regular part.
    let mut on = sp.stable;
    let mut rest = sp.unstable;
    rest.d = on.d.clone();
    on.d = Mat::zeros(on.noutputs(), on.ninputs());
    Ok(Some((on, rest)))
}

/// The strong-detection data of step 7 of the module docs (`beyond`: the
/// poles an explicit stability margin makes the residual cancel as well).
fn strong_data(
    gf: &DescriptorSystem,
    freqs: &[f64],
    ts: Option<f64>,
    opts: &FdiOptions,
    beyond: impl Fn(C64) -> bool,
) -> Result<StrongData, NumError> {
    let points: Vec<C64> = freqs.iter().map(|&w| frequency_point(w, ts)).collect();
    let near = |z: C64| {
        points
            .iter()
            .any(|&pt| (z - pt).abs() <= 1e-7 * pt.abs().max(1.0))
            || beyond(z)
    };
    let (gf0, regular) = match cancelled_part(gf, opts, near)? {
        Some((on, rest)) => (Some(on), rest),
        None => (None, gminreal(gf, &opts.tol)?),
    };
    let gfr_at = points
        .iter()
        .map(|&z| {
            regular.eval(z).ok_or_else(|| {
                NumError::Undefined(format!(
                    "a fault channel has a pole at {:.4}{:+.4}i next to a test frequency",
                    z.re, z.im
                ))
            })
        })
        .collect::<Result<Vec<_>, _>>()?;
    let pieces = gf0.iter().map(Piece::of).collect();
    Ok(StrongData {
        freqs: freqs.to_vec(),
        points,
        gf0,
        gfr_at,
        pieces,
    })
}
