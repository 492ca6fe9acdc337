//! The point of least norm in the convex hull of a few points (Wolfe's
//! algorithm, "Finding the nearest point in a polytope", Math. Programming
//! 11, 1976), and the max–min direction it gives:
//! `max_{‖y‖ ≤ 1} min_j a_j·y = min_{x ∈ conv{a_j}} ‖x‖` when the hull
//! does not contain the origin (0 otherwise), attained at `y = x*/‖x*‖`.

/// The point of least norm in `conv{points}` and its convex weights.
/// Deterministic; at most `100·(k + 1)` major steps for `k` points.
pub fn min_norm_point(points: &[Vec<f64>]) -> (Vec<f64>, Vec<f64>) {
    let k = points.len();
    if k == 0 {
        return (Vec::new(), Vec::new());
    }
    let dim = points[0].len();
    let dot = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(x, y)| x * y).sum::<f64>();
    let scale = points.iter().map(|p| dot(p, p)).fold(0.0, f64::max);
    if scale == 0.0 {
        let mut w = vec![0.0; k];
        w[0] = 1.0;
        return (vec![0.0; dim], w);
    }
    let eps = 1e-12 * scale;
    let combine = |set: &[usize], lam: &[f64]| -> Vec<f64> {
        let mut x = vec![0.0; dim];
        for (&i, &l) in set.iter().zip(lam) {
            for (xa, pa) in x.iter_mut().zip(&points[i]) {
                *xa += l * pa;
            }
        }
        x
    };
    // Start at the point of least norm.
    let first = (0..k)
        .min_by(|&a, &b| dot(&points[a], &points[a]).total_cmp(&dot(&points[b], &points[b])))
        .unwrap_or(0);
    let mut set = vec![first];
    let mut lam = vec![1.0];
    let mut x = points[first].clone();
    for _ in 0..100 * (k + 1) {
        let xx = dot(&x, &x);
        // The point most opposite to x; stop when none improves.
        let (j, xj) = (0..k)
            .map(|j| (j, dot(&x, &points[j])))
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .unwrap_or((0, 0.0));
        if xx - xj <= eps || set.contains(&j) {
            break;
        }
        set.push(j);
        lam.push(0.0);
        // Minor cycle: the affine minimizer over the set, stepping back
        // into the simplex while it leaves it.
        while let Some(alpha) = affine_min(points, &set) {
            if alpha.iter().all(|&a| a > 1e-14) {
                lam = alpha;
                break;
            }
            let mut theta = 1.0f64;
            for (l, a) in lam.iter().zip(&alpha) {
                if *a <= 1e-14 && l - a > 0.0 {
                    theta = theta.min(l / (l - a));
                }
            }
            for (l, a) in lam.iter_mut().zip(&alpha) {
                *l += theta * (a - *l);
            }
            let keep: Vec<usize> = (0..set.len()).filter(|&i| lam[i] > 1e-14).collect();
            if keep.is_empty() {
                break;
            }
            set = keep.iter().map(|&i| set[i]).collect();
            lam = keep.iter().map(|&i| lam[i]).collect();
            let s: f64 = lam.iter().sum();
            lam.iter_mut().for_each(|l| *l /= s);
        }
        x = combine(&set, &lam);
    }
    let mut w = vec![0.0; k];
    for (&i, &l) in set.iter().zip(&lam) {
        w[i] += l;
    }
    (x, w)
}

/// Weights `α` (summing to 1) of the point of least norm in the affine hull
/// of `points[set]`: `[G 1; 1ᵀ 0] [α; μ] = [0; 1]`, `G` the Gram matrix.
fn affine_min(points: &[Vec<f64>], set: &[usize]) -> Option<Vec<f64>> {
    let m = set.len();
    let dot = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(x, y)| x * y).sum::<f64>();
    let mut a = vec![vec![0.0; m + 1]; m + 1];
    for r in 0..m {
        for c in 0..m {
            a[r][c] = dot(&points[set[r]], &points[set[c]]);
        }
        a[r][m] = 1.0;
        a[m][r] = 1.0;
    }
    let mut b = vec![0.0; m + 1];
    b[m] = 1.0;
    let sol = super::linalg::solve_small(a, b)?;
    Some(sol[..m].to_vec())
}

/// `max_{‖y‖ ≤ 1} min_j |a_j·y|` over real vectors `a_j`, and a maximizing
/// `y`: the best over the sign patterns `σ` (`σ₀ = +1`) of the distance
/// from the origin to `conv{σ_j a_j}`. At most 12 vectors (2¹¹ patterns).
pub fn max_min_abs(a: &[Vec<f64>]) -> Option<(f64, Vec<f64>)> {
    let k = a.len();
    if k == 0 || k > 12 {
        return None;
    }
    let mut best: Option<(f64, Vec<f64>)> = None;
    for mask in 0u32..(1 << (k - 1)) {
        let pts: Vec<Vec<f64>> = (0..k)
            .map(|j| {
                let neg = j > 0 && (mask >> (j - 1)) & 1 == 1;
                a[j].iter().map(|&x| if neg { -x } else { x }).collect()
            })
            .collect();
        let (x, _) = min_norm_point(&pts);
        let n = x.iter().map(|v| v * v).sum::<f64>().sqrt();
        if best.as_ref().is_none_or(|b| n > b.0) {
            let y = if n > 0.0 {
                x.iter().map(|v| v / n).collect()
            } else {
                x
            };
            best = Some((n, y));
        }
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nearest_point_of_a_segment_and_a_triangle() {
        // Segment from (1, -1) to (1, 1): nearest point (1, 0).
        let (x, w) = min_norm_point(&[vec![1.0, -1.0], vec![1.0, 1.0]]);
        assert!((x[0] - 1.0).abs() < 1e-12 && x[1].abs() < 1e-12, "{x:?}");
        assert!((w[0] - 0.5).abs() < 1e-12);
        // A triangle containing the origin: distance 0.
        let (x, _) = min_norm_point(&[vec![1.0, 0.0], vec![-1.0, 1.0], vec![-1.0, -1.0]]);
        assert!(x.iter().all(|v| v.abs() < 1e-12), "{x:?}");
    }

    #[test]
    fn max_min_matches_a_brute_force_search_over_directions() {
        // Seeded random vectors in the plane: the max–min of |a_j·y| over
        // unit y, against a fine grid of angles.
        let mut rng = crate::rng::Rng::new(7);
        for _ in 0..20 {
            let a: Vec<Vec<f64>> = (0..4)
                .map(|_| vec![rng.uniform() * 2.0 - 1.0, rng.uniform() * 2.0 - 1.0])
                .collect();
            let (v, y) = max_min_abs(&a).unwrap();
            let at = |y: &[f64]| {
                a.iter()
                    .map(|aj| (aj[0] * y[0] + aj[1] * y[1]).abs())
                    .fold(f64::INFINITY, f64::min)
            };
            assert!((at(&y) - v).abs() < 1e-9, "{} vs {v}", at(&y));
            let grid = (0..100_000)
                .map(|i| {
                    let t = std::f64::consts::PI * i as f64 / 100_000.0;
                    at(&[t.cos(), t.sin()])
                })
                .fold(0.0, f64::max);
            assert!(v >= grid - 1e-9 && v <= grid + 1e-4, "{v} vs grid {grid}");
        }
    }
}
