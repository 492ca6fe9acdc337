//! Interconnections and evaluations of descriptor systems: series, parallel,
//! feedback, horizontal and vertical concatenation, inversion, frequency
//! response at finite points and at infinity, DC gain.
//!
//! All interconnections are exact (block formulas on the realizations, no
//! cancellation); apply [`super::gir`] afterwards for a minimal realization.
//! Reference: Varga, DescriptorSystems.jl `connections.jl` and `operations.jl`;
//! MATLAB `series`, `parallel`, `feedback`, `inv`.

use super::complex::C64;
use super::descriptor::{DescriptorSystem, InputGroups};
use super::error::NumError;
use super::linalg::{norm1, singular_values};
use super::tolerances::Tolerances;
use faer::linalg::solvers::DenseSolveCore;
use faer::Mat;

fn block_diag(a: &Mat<f64>, b: &Mat<f64>) -> Mat<f64> {
    let mut m = Mat::zeros(a.nrows() + b.nrows(), a.ncols() + b.ncols());
    m.submatrix_mut(0, 0, a.nrows(), a.ncols()).copy_from(a);
    m.submatrix_mut(a.nrows(), a.ncols(), b.nrows(), b.ncols())
        .copy_from(b);
    m
}

fn vstack(a: &Mat<f64>, b: &Mat<f64>) -> Mat<f64> {
    assert_eq!(a.ncols(), b.ncols());
    let mut m = Mat::zeros(a.nrows() + b.nrows(), a.ncols());
    m.submatrix_mut(0, 0, a.nrows(), a.ncols()).copy_from(a);
    m.submatrix_mut(a.nrows(), 0, b.nrows(), b.ncols())
        .copy_from(b);
    m
}

fn hstack(a: &Mat<f64>, b: &Mat<f64>) -> Mat<f64> {
    assert_eq!(a.nrows(), b.nrows());
    let mut m = Mat::zeros(a.nrows(), a.ncols() + b.ncols());
    m.submatrix_mut(0, 0, a.nrows(), a.ncols()).copy_from(a);
    m.submatrix_mut(0, a.ncols(), b.nrows(), b.ncols())
        .copy_from(b);
    m
}

fn same_time(g1: &DescriptorSystem, g2: &DescriptorSystem) -> Result<Option<f64>, NumError> {
    match (g1.ts, g2.ts) {
        (None, None) => Ok(None),
        (Some(a), Some(b)) if (a - b).abs() <= 1e-12 * a.abs().max(b.abs()) => Ok(Some(a)),
        _ => Err(NumError::Dimension(format!(
            "cannot connect systems with sample times {:?} and {:?}",
            g1.ts, g2.ts
        ))),
    }
}

/// Assemble a system from its matrices, time base and names.
#[allow(clippy::too_many_arguments)]
fn assemble(
    e: Option<Mat<f64>>,
    a: Mat<f64>,
    b: Mat<f64>,
    c: Mat<f64>,
    d: Mat<f64>,
    ts: Option<f64>,
    states: Vec<String>,
    inputs: Vec<String>,
    outputs: Vec<String>,
    groups: InputGroups,
) -> DescriptorSystem {
    DescriptorSystem {
        e,
        a,
        b,
        c,
        d,
        ts,
        state_names: states,
        input_names: inputs,
        output_names: outputs,
        groups,
    }
}

fn joint_e(g1: &DescriptorSystem, g2: &DescriptorSystem) -> Option<Mat<f64>> {
    if g1.e.is_none() && g2.e.is_none() {
        None
    } else {
        Some(block_diag(&g1.e_matrix(), &g2.e_matrix()))
    }
}

fn joint_states(g1: &DescriptorSystem, g2: &DescriptorSystem) -> Vec<String> {
    g1.state_names
        .iter()
        .chain(g2.state_names.iter())
        .cloned()
        .collect()
}

fn all_controls(m: usize) -> InputGroups {
    InputGroups {
        controls: m,
        ..Default::default()
    }
}

/// Series connection `G₂ G₁` (the outputs of `g1` drive the inputs of `g2`).
pub fn series(g1: &DescriptorSystem, g2: &DescriptorSystem) -> Result<DescriptorSystem, NumError> {
    if g1.noutputs() != g2.ninputs() {
        return Err(NumError::Dimension(format!(
            "series: {} outputs feed {} inputs",
            g1.noutputs(),
            g2.ninputs()
        )));
    }
    let ts = same_time(g1, g2)?;
    let (n1, n2) = (g1.order(), g2.order());
    let mut a = block_diag(&g1.a, &g2.a);
    let bc = &g2.b * &g1.c;
    a.submatrix_mut(n1, 0, n2, n1).copy_from(&bc);
    let b = vstack(&g1.b, &(&g2.b * &g1.d));
    let c = hstack(&(&g2.d * &g1.c), &g2.c);
    let d = &g2.d * &g1.d;
    Ok(assemble(
        joint_e(g1, g2),
        a,
        b,
        c,
        d,
        ts,
        joint_states(g1, g2),
        g1.input_names.clone(),
        g2.output_names.clone(),
        g1.groups,
    ))
}

/// Parallel connection `G₁ + G₂` (same inputs, outputs added).
pub fn parallel(
    g1: &DescriptorSystem,
    g2: &DescriptorSystem,
) -> Result<DescriptorSystem, NumError> {
    if g1.ninputs() != g2.ninputs() || g1.noutputs() != g2.noutputs() {
        return Err(NumError::Dimension("parallel: shapes differ".into()));
    }
    let ts = same_time(g1, g2)?;
    Ok(assemble(
        joint_e(g1, g2),
        block_diag(&g1.a, &g2.a),
        vstack(&g1.b, &g2.b),
        hstack(&g1.c, &g2.c),
        &g1.d + &g2.d,
        ts,
        joint_states(g1, g2),
        g1.input_names.clone(),
        g1.output_names.clone(),
        g1.groups,
    ))
}

/// Horizontal concatenation `[G₁ G₂]` (inputs stacked, outputs added).
pub fn hconcat(g1: &DescriptorSystem, g2: &DescriptorSystem) -> Result<DescriptorSystem, NumError> {
    if g1.noutputs() != g2.noutputs() {
        return Err(NumError::Dimension("[G1 G2]: output counts differ".into()));
    }
    let ts = same_time(g1, g2)?;
    let m = g1.ninputs() + g2.ninputs();
    Ok(assemble(
        joint_e(g1, g2),
        block_diag(&g1.a, &g2.a),
        block_diag(&g1.b, &g2.b),
        hstack(&g1.c, &g2.c),
        hstack(&g1.d, &g2.d),
        ts,
        joint_states(g1, g2),
        g1.input_names
            .iter()
            .chain(g2.input_names.iter())
            .cloned()
            .collect(),
        g1.output_names.clone(),
        all_controls(m),
    ))
}

/// Vertical concatenation `[G₁; G₂]` (same inputs, outputs stacked).
pub fn vconcat(g1: &DescriptorSystem, g2: &DescriptorSystem) -> Result<DescriptorSystem, NumError> {
    if g1.ninputs() != g2.ninputs() {
        return Err(NumError::Dimension("[G1; G2]: input counts differ".into()));
    }
    let ts = same_time(g1, g2)?;
    Ok(assemble(
        joint_e(g1, g2),
        block_diag(&g1.a, &g2.a),
        vstack(&g1.b, &g2.b),
        block_diag(&g1.c, &g2.c),
        vstack(&g1.d, &g2.d),
        ts,
        joint_states(g1, g2),
        g1.input_names.clone(),
        g1.output_names
            .iter()
            .chain(g2.output_names.iter())
            .cloned()
            .collect(),
        g1.groups,
    ))
}

/// Feedback loop `u₁ = r ∓ G₂ y₁`, `y₁ = G₁ u₁` (negative feedback by default,
/// `positive = true` for `u₁ = r + G₂ y₁`). The closed loop maps `r` to `y₁`.
///
/// Requires `I ± D₂D₁` to be invertible (a well-posed loop); its condition
/// number is checked against `1/(n ε)`.
pub fn feedback(
    g1: &DescriptorSystem,
    g2: &DescriptorSystem,
    positive: bool,
) -> Result<DescriptorSystem, NumError> {
    if g1.noutputs() != g2.ninputs() || g2.noutputs() != g1.ninputs() {
        return Err(NumError::Dimension(
            "feedback: loop shapes do not match".into(),
        ));
    }
    let ts = same_time(g1, g2)?;
    let s = if positive { -1.0 } else { 1.0 };
    let (c2, d2) = (&g2.c * s, &g2.d * s);
    let m = g1.ninputs();
    let ipd = Mat::<f64>::identity(m, m) + &d2 * &g1.d;
    let sv = singular_values(ipd.as_ref());
    let (smax, smin) = (
        sv.first().copied().unwrap_or(1.0),
        sv.last().copied().unwrap_or(1.0),
    );
    if m > 0 && smin <= smax * (m as f64) * f64::EPSILON * 1e2 {
        return Err(NumError::Undefined(
            "feedback loop is not well posed: I + D2·D1 is singular".into(),
        ));
    }
    let mm = ipd.partial_piv_lu().inverse();
    let (n1, n2) = (g1.order(), g2.order());
    // u₁ = M (r − C₂x₂ − D₂C₁x₁), y₁ = C₁x₁ + D₁u₁.
    let ux1 = -(&mm * &d2 * &g1.c);
    let ux2 = -(&mm * &c2);
    let yx1 = &g1.c + &g1.d * &ux1;
    let yx2 = &g1.d * &ux2;
    let mut a = Mat::zeros(n1 + n2, n1 + n2);
    a.submatrix_mut(0, 0, n1, n1)
        .copy_from(&(&g1.a + &g1.b * &ux1));
    a.submatrix_mut(0, n1, n1, n2).copy_from(&(&g1.b * &ux2));
    a.submatrix_mut(n1, 0, n2, n1).copy_from(&(&g2.b * &yx1));
    a.submatrix_mut(n1, n1, n2, n2)
        .copy_from(&(&g2.a + &g2.b * &yx2));
    let b = vstack(&(&g1.b * &mm), &(&g2.b * &g1.d * &mm));
    let c = hstack(&yx1, &yx2);
    let d = &g1.d * &mm;
    Ok(assemble(
        joint_e(g1, g2),
        a,
        b,
        c,
        d,
        ts,
        joint_states(g1, g2),
        g1.input_names.clone(),
        g1.output_names.clone(),
        g1.groups,
    ))
}

/// The inverse `G⁻¹` of a square system with full normal rank.
///
/// With `E = I` and `D` invertible: `(A − BD⁻¹C, BD⁻¹, −D⁻¹C, D⁻¹)`. Otherwise
/// the descriptor realization `[E 0; 0 0] λ[x; u] = [A B; C D][x; u] − [0; I] y`,
/// `u = [0 I][x; u]`, exact whenever the system pencil is regular (checked).
pub fn inverse(g: &DescriptorSystem, tol: &Tolerances) -> Result<DescriptorSystem, NumError> {
    let (n, m, p) = (g.order(), g.ninputs(), g.noutputs());
    if m != p {
        return Err(NumError::Undefined(format!(
            "only square systems have an inverse; this one is {p}×{m}"
        )));
    }
    let sv = singular_values(g.d.as_ref());
    let d_ok = m == 0
        || sv.last().copied().unwrap_or(0.0)
            > tol.threshold(norm1(g.d.as_ref()), m).max(f64::MIN_POSITIVE) * 1e3;
    let names = (g.output_names.clone(), g.input_names.clone());
    if g.e.is_none() && d_ok {
        let di = g.d.partial_piv_lu().inverse();
        return Ok(assemble(
            None,
            &g.a - &g.b * &di * &g.c,
            &g.b * &di,
            -(&di * &g.c),
            di,
            g.ts,
            g.state_names.clone(),
            names.0,
            names.1,
            all_controls(m),
        ));
    }
    let (sa, se) = super::pencil::system_pencil(g);
    let ks = super::pencil::kronecker_structure(sa.as_ref(), se.as_ref(), tol);
    if !ks.is_regular() {
        return Err(NumError::Undefined(format!(
            "the system has normal rank {} < {m}: no inverse",
            ks.normal_rank.saturating_sub(n)
        )));
    }
    let mut b = Mat::zeros(n + m, m);
    let mut c = Mat::zeros(m, n + m);
    for i in 0..m {
        b[(n + i, i)] = -1.0;
        c[(i, n + i)] = 1.0;
    }
    let states = g
        .state_names
        .iter()
        .cloned()
        .chain(g.input_names.iter().map(|u| format!("{u} (inverse)")))
        .collect();
    Ok(assemble(
        Some(se),
        sa,
        b,
        c,
        Mat::zeros(m, m),
        g.ts,
        states,
        names.0,
        names.1,
        all_controls(m),
    ))
}

/// `G(λ)` at a finite point (see [`DescriptorSystem::eval`]) or at infinity:
/// `G(∞) = lim G(λ)` exists for proper systems and equals the feedthrough of
/// the standard-form realization ([`super::gss2ss`]); `None` for a pole.
pub fn eval_at(g: &DescriptorSystem, point: Point, tol: &Tolerances) -> Option<Vec<Vec<C64>>> {
    match point {
        Point::Finite(z) => g.eval(z),
        Point::Infinity => {
            let s = super::gss2ss(g, tol).ok()?;
            Some(
                (0..s.noutputs())
                    .map(|i| (0..s.ninputs()).map(|j| C64::real(s.d[(i, j)])).collect())
                    .collect(),
            )
        }
    }
}

/// A point of the extended complex plane.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Point {
    Finite(C64),
    Infinity,
}

/// DC gain: `G(0)` for continuous time, `G(1)` for discrete time; `None` when
/// the system has a pole there.
pub fn dc_gain(g: &DescriptorSystem) -> Option<Mat<f64>> {
    let z = if g.ts.is_some() { C64::ONE } else { C64::ZERO };
    let v = g.eval(z)?;
    Some(Mat::from_fn(g.noutputs(), g.ninputs(), |i, j| v[i][j].re))
}

/// Equilibrate the state equations and states of a descriptor system:
/// diagonal scalings `D_l`, `D_r` (powers of two, so no rounding) with
/// `(D_l A D_r, D_l E D_r, D_l B, C D_r)` of balanced row and column sizes
/// (Ruiz's iteration on the magnitudes of `[A E B]` rows and `[A; E; C]`
/// columns, as SLICOT TG01AD does with its own weights). The transfer
/// function, inputs and outputs are unchanged. Physical models whose
/// parameters span many decades (the EMA: inertias of 1e-5 next to
/// stiffnesses of 1e7) need this before rank decisions.
pub fn equilibrate(g: &DescriptorSystem) -> DescriptorSystem {
    let n = g.order();
    let mut s = g.clone();
    let mut e = g.e_matrix();
    let (m, p) = (g.ninputs(), g.noutputs());
    let pow2 = |x: f64| {
        if x > 0.0 && x.is_finite() {
            2f64.powi(x.log2().round() as i32)
        } else {
            1.0
        }
    };
    for _ in 0..12 {
        let mut changed = false;
        for i in 0..n {
            let r = (0..n)
                .map(|j| s.a[(i, j)].abs().max(e[(i, j)].abs()))
                .chain((0..m).map(|j| s.b[(i, j)].abs()))
                .fold(0.0, f64::max);
            let f = pow2(1.0 / r.sqrt());
            if f != 1.0 {
                changed = true;
                for j in 0..n {
                    s.a[(i, j)] *= f;
                    e[(i, j)] *= f;
                }
                for j in 0..m {
                    s.b[(i, j)] *= f;
                }
            }
        }
        for j in 0..n {
            let c = (0..n)
                .map(|i| s.a[(i, j)].abs().max(e[(i, j)].abs()))
                .chain((0..p).map(|i| s.c[(i, j)].abs()))
                .fold(0.0, f64::max);
            let f = pow2(1.0 / c.sqrt());
            if f != 1.0 {
                changed = true;
                for i in 0..n {
                    s.a[(i, j)] *= f;
                    e[(i, j)] *= f;
                }
                for i in 0..p {
                    s.c[(i, j)] *= f;
                }
            }
        }
        if !changed {
            break;
        }
    }
    if g.e.is_some() || e != Mat::<f64>::identity(n, n) {
        s.e = Some(e);
    }
    s
}

/// The diagonal scalings of [`equilibrate_pencil`]: the system is
/// `(D_l A D_r, D_l E D_r, D_l B D_u, D_y C D_r, D_y D D_u)`.
#[derive(Clone, Debug)]
pub struct PencilScaling {
    pub equations: Vec<f64>,
    pub states: Vec<f64>,
    pub inputs: Vec<f64>,
    pub outputs: Vec<f64>,
}

/// The whole system pencil `[A − λE, B; C, D]` equilibrated by powers of
/// two (no rounding), at most 30 sweeps: for a descriptor system Ruiz's
/// iteration on the rows (equations) and columns (states); for a standard
/// one a state similarity (Osborne's balancing of the rows of `[A B]`
/// against the columns of `[A; C]`, so `E = I` stays); then every output
/// row of `[C D]` and input column of `[B; D]` to unit size. Unlike [`equilibrate`],
/// inputs and outputs are scaled too: a model whose signals span decades
/// (units) has a system pencil whose rank decisions at a relative tolerance
/// depend on those units, and the Kronecker structure of the system pencil
/// (zeros, minimal indices) does not change under these scalings. On a
/// 22-state flight model with signals over six decades, the left minimal
/// indices came out right at relative tolerances from 1e-12 to 1e-6 after
/// this, and right only at 1e-10 (or 1e-8, by row) before.
/// The transfer function becomes `D_y G D_u`.
/// (Long, about 150 lines: the iterative row and column scaling and its
/// bookkeeping of the scalings for the caller, one loop.)
pub fn equilibrate_pencil(g: &DescriptorSystem) -> (DescriptorSystem, PencilScaling) {
    let n = g.order();
    let (m, p) = (g.ninputs(), g.noutputs());
    let mut s = g.clone();
    let standard = g.e.is_none();
    let mut e = g.e_matrix();
    let mut sc = PencilScaling {
        equations: vec![1.0; n],
        states: vec![1.0; n],
        inputs: vec![1.0; m],
        outputs: vec![1.0; p],
    };
    let pow2 = |x: f64| {
        if x > 0.0 && x.is_finite() {
            2f64.powi(x.log2().round() as i32)
        } else {
            1.0
        }
    };
    // Entries at rounding level of the whole pencil count as zero: scaling
    // them up to the size of the others would turn a mode that rounding
    // left weakly observable (an entry of 1e-17 beside ones of 1) into a
    // genuinely observable one.
    let big = [&s.a, &e, &s.b, &s.c, &s.d]
        .iter()
        .flat_map(|m| {
            (0..m.nrows()).flat_map(move |i| (0..m.ncols()).map(move |j| m[(i, j)].abs()))
        })
        .fold(0.0, f64::max);
    let floor = 1e-13 * big;
    let sig = move |x: f64| if x.abs() > floor { x.abs() } else { 0.0 };
    // Scale equation (row) i of [A E B] by f.
    fn row_eq(s: &mut DescriptorSystem, e: &mut Mat<f64>, i: usize, f: f64) {
        for j in 0..s.order() {
            s.a[(i, j)] *= f;
            e[(i, j)] *= f;
        }
        for j in 0..s.ninputs() {
            s.b[(i, j)] *= f;
        }
    }
    // Scale state (column) j of [A; E; C] by f.
    fn col_state(s: &mut DescriptorSystem, e: &mut Mat<f64>, j: usize, f: f64) {
        for i in 0..s.order() {
            s.a[(i, j)] *= f;
            e[(i, j)] *= f;
        }
        for i in 0..s.noutputs() {
            s.c[(i, j)] *= f;
        }
    }
    for _ in 0..30 {
        let mut changed = false;
        if standard {
            // A state similarity x = T x̃ keeps E = I: row i of [A B] over
            // t_i, column i of [A; C] times t_i, balancing their
            // off-diagonal sizes (Osborne).
            for i in 0..n {
                let r = (0..n)
                    .filter(|&j| j != i)
                    .map(|j| sig(s.a[(i, j)]))
                    .chain((0..m).map(|j| sig(s.b[(i, j)])))
                    .fold(0.0, f64::max);
                let c = (0..n)
                    .filter(|&j| j != i)
                    .map(|j| sig(s.a[(j, i)]))
                    .chain((0..p).map(|j| sig(s.c[(j, i)])))
                    .fold(0.0, f64::max);
                if r == 0.0 || c == 0.0 {
                    continue;
                }
                let t = pow2((r / c).sqrt());
                if t == 1.0 {
                    continue;
                }
                changed = true;
                sc.states[i] *= t;
                sc.equations[i] /= t;
                row_eq(&mut s, &mut e, i, 1.0 / t);
                col_state(&mut s, &mut e, i, t);
            }
        } else {
            for i in 0..n {
                let r = (0..n)
                    .map(|j| sig(s.a[(i, j)]).max(sig(e[(i, j)])))
                    .chain((0..m).map(|j| sig(s.b[(i, j)])))
                    .fold(0.0, f64::max);
                let f = pow2(1.0 / r.sqrt());
                if f != 1.0 {
                    changed = true;
                    sc.equations[i] *= f;
                    row_eq(&mut s, &mut e, i, f);
                }
            }
            for j in 0..n {
                let c = (0..n)
                    .map(|i| sig(s.a[(i, j)]).max(sig(e[(i, j)])))
                    .chain((0..p).map(|i| sig(s.c[(i, j)])))
                    .fold(0.0, f64::max);
                let f = pow2(1.0 / c.sqrt());
                if f != 1.0 {
                    changed = true;
                    sc.states[j] *= f;
                    col_state(&mut s, &mut e, j, f);
                }
            }
        }
        // Outputs: rows of [C D]; inputs: columns of [B; D].
        for i in 0..p {
            let r = (0..n)
                .map(|j| sig(s.c[(i, j)]))
                .chain((0..m).map(|j| sig(s.d[(i, j)])))
                .fold(0.0, f64::max);
            let f = pow2(1.0 / r);
            if f != 1.0 {
                changed = true;
                sc.outputs[i] *= f;
                for j in 0..n {
                    s.c[(i, j)] *= f;
                }
                for j in 0..m {
                    s.d[(i, j)] *= f;
                }
            }
        }
        for j in 0..m {
            let c = (0..n)
                .map(|i| sig(s.b[(i, j)]))
                .chain((0..p).map(|i| sig(s.d[(i, j)])))
                .fold(0.0, f64::max);
            let f = pow2(1.0 / c);
            if f != 1.0 {
                changed = true;
                sc.inputs[j] *= f;
                for i in 0..n {
                    s.b[(i, j)] *= f;
                }
                for i in 0..p {
                    s.d[(i, j)] *= f;
                }
            }
        }
        if !changed {
            break;
        }
    }
    if !standard {
        s.e = Some(e);
    }
    (s, sc)
}

/// Balance the states of a standard system by a diagonal similarity
/// (powers of two, so no rounding): Osborne's iteration on the rows of
/// `[A B]` against the columns of `[A; C]`, off-diagonal parts only. The
/// states of a 2×2 diagonal block of a quasi-triangular `A` share one
/// factor, so the block keeps its eigenvalues exactly and stays a block.
/// The transfer function is unchanged; rank decisions on the result
/// (minimal realization, controllability) see matrices of comparable
/// sizes, which a Jordan chain with numerators over many decades is not.
/// Descriptor systems are returned unchanged.
pub fn balance_states(g: &DescriptorSystem) -> DescriptorSystem {
    let mut s = g.clone();
    if s.e.is_some() {
        return s;
    }
    let n = s.order();
    // Groups: a state, or the two states of a 2×2 block.
    let mut groups: Vec<Vec<usize>> = Vec::new();
    let mut i = 0;
    while i < n {
        if i + 1 < n && s.a[(i + 1, i)] != 0.0 {
            groups.push(vec![i, i + 1]);
            i += 2;
        } else {
            groups.push(vec![i]);
            i += 1;
        }
    }
    for _ in 0..40 {
        let mut changed = false;
        for grp in &groups {
            let (mut r, mut c) = (0.0f64, 0.0f64);
            for &k in grp {
                for j in 0..n {
                    if !grp.contains(&j) {
                        r += s.a[(k, j)].powi(2);
                        c += s.a[(j, k)].powi(2);
                    }
                }
                for j in 0..s.ninputs() {
                    r += s.b[(k, j)].powi(2);
                }
                for j in 0..s.noutputs() {
                    c += s.c[(j, k)].powi(2);
                }
            }
            if r == 0.0 || c == 0.0 {
                continue;
            }
            let f = 2f64.powi((0.25 * (c / r).log2()).round() as i32);
            if f == 1.0 {
                continue;
            }
            changed = true;
            for &k in grp {
                for j in 0..n {
                    s.a[(k, j)] *= f;
                    s.a[(j, k)] /= f;
                }
                for j in 0..s.ninputs() {
                    s.b[(k, j)] *= f;
                }
                for j in 0..s.noutputs() {
                    s.c[(j, k)] /= f;
                }
            }
        }
        if !changed {
            break;
        }
    }
    s
}

/// The DC gain per entry, MATLAB's `dcgain`: `G(0)` (`G(1)` in discrete
/// time) where the entry is finite, `±∞` where it diverges.
///
/// Each entry is reduced to a minimal realization first, and the poles at
/// the point counted by the staircase (`m`, at the tolerance,
/// [`super::pencil::integrator_count`]). With `m = 0` the entry is its value
/// there. Otherwise the entry is fitted beside the point, `G(λ₀ + δt) ≈
/// Σ_{k=−m}^{3} c_k t^k` at `t = 1, …, m + 6` (least squares, `δ` a
/// thousandth of the distance to the next pole): it diverges when a pole
/// term, carried to that distance (`|c_{−k}| (δ/ρ)^k`), reaches
/// [`DC_RESIDUE_TOL`] of the entry's size there, with the sign of the
/// entry just beside the point on the real axis; else (a pole the minimal
/// realization kept from rounding, its residue at rounding level) the
/// entry is the analytic part's value `c₀`.
pub fn dc_gain_entries(g: &DescriptorSystem, tol: &Tolerances) -> Mat<f64> {
    let poles = super::pencil::system_poles(g, tol).finite_eigenvalues;
    dc_gain_entries_with(g, tol, &poles)
}

/// [`dc_gain_entries`] with the finite poles of `g` already computed.
pub fn dc_gain_entries_with(g: &DescriptorSystem, tol: &Tolerances, poles: &[C64]) -> Mat<f64> {
    let (p, m) = (g.noutputs(), g.ninputs());
    // Without a pole at the point (by the staircase and by the QZ) every
    // entry is the value there: one evaluation.
    let point = if g.ts.is_some() { 1.0 } else { 0.0 };
    let dist: Vec<f64> = poles
        .iter()
        .map(|z| (*z - C64::real(point)).abs())
        .collect();
    let top = dist.iter().copied().fold(1.0, f64::max);
    if dist.iter().all(|&d| d > 1e-6 * top) && super::pencil::integrator_count(g, tol) == 0 {
        if let Some(v) = g.eval(C64::real(point)) {
            return Mat::from_fn(p, m, |i, j| v[i][j].re);
        }
    }
    Mat::from_fn(p, m, |i, j| {
        let mut e = g.clone();
        e.c = g.c.submatrix(i, 0, 1, g.order()).to_owned();
        e.b = g.b.submatrix(0, j, g.order(), 1).to_owned();
        e.d = Mat::from_fn(1, 1, |_, _| g.d[(i, j)]);
        e.input_names = vec![g.input_names[j].clone()];
        e.output_names = vec![g.output_names[i].clone()];
        e.groups = Default::default();
        // Structurally unreachable states out, then balanced sizes: an entry
        // of a series connection mixes the plant's scale with the filter's,
        // and the staircase's rank decisions are relative to the largest.
        let e = balance_states(&structural_minimal(&super::gss2ss(&e, tol).unwrap_or(e)));
        let min = super::gminreal(&e, tol).unwrap_or(e);
        dc_entry(&min, tol)
    })
}

/// A pole term of a DC gain below this fraction of the entry's size is a
/// rounding residue (see [`dc_gain_entries`]).
pub const DC_RESIDUE_TOL: f64 = 1e-9;

/// The DC gain of a scalar system (see [`dc_gain_entries`]).
fn dc_entry(min: &DescriptorSystem, tol: &Tolerances) -> f64 {
    let point = if min.ts.is_some() { 1.0 } else { 0.0 };
    let at = |x: f64| min.eval(C64::real(x)).map(|v| v[0][0].re);
    let mut count = super::pencil::integrator_count(min, tol);
    let mut dist: Vec<f64> = super::pencil::system_poles(min, tol)
        .finite_eigenvalues
        .iter()
        .map(|z| (*z - C64::real(point)).abs())
        .collect();
    dist.sort_by(f64::total_cmp);
    let top = dist.last().copied().unwrap_or(0.0).max(1.0);
    // A pole the QZ puts at the point that the staircase did not count:
    // within 1e-8 of the largest pole's distance (an integrator of a
    // realization reduced from a non-minimal one comes out at 1e-9; the
    // design range treats the same as computed zeros).
    count = count.max(dist.iter().filter(|&&d| d <= 1e-8 * top).count());
    if count == 0 {
        if let Some(v) = at(point) {
            return v;
        }
        count = 1;
    }
    let count = count.min(dist.len().max(1));
    let rho = dist.get(count).copied().filter(|&d| d > 0.0).unwrap_or(top);
    let delta = 1e-3 * rho;
    let lo = -(count as i32);
    let terms: Vec<i32> = (lo..=3).collect();
    let ts: Vec<f64> = (1..=count + 6).map(|t| t as f64).collect();
    let mut vals = Vec::with_capacity(ts.len());
    for &t in &ts {
        match at(point + delta * t) {
            Some(v) if v.is_finite() => vals.push(v),
            _ => return f64::INFINITY,
        }
    }
    let a = Mat::from_fn(ts.len(), terms.len(), |r, c| ts[r].powi(terms[c]));
    let b = Mat::from_fn(ts.len(), 1, |r, _| vals[r]);
    let coef = super::linalg::lstsq_min_norm(a.as_ref(), b.as_ref(), 1e-13);
    let c = |k: i32| coef[((k - lo) as usize, 0)];
    // The entry's size at the distance of the next pole.
    let size = [1.0, 0.3, 3.0]
        .iter()
        .filter_map(|&f| min.eval(super::region::frequency_point(rho * f, min.ts)))
        .map(|v| v[0][0].abs())
        .fold(c(0).abs(), f64::max);
    let diverges =
        (1..=count as i32).any(|k| c(-k).abs() * (1e-3f64).powi(k) > DC_RESIDUE_TOL * size);
    if diverges {
        match at(point + delta) {
            Some(v) if v < 0.0 => f64::NEG_INFINITY,
            _ => f64::INFINITY,
        }
    } else {
        c(0)
    }
}

/// The states of a standard system that the inputs reach and that reach the
/// outputs along the directed graph of the nonzeros (`x_i → x_k` when
/// `A[k, i] ≠ 0`, inputs into the states with `B[i, ·] ≠ 0`, states out
/// through `C[·, i] ≠ 0`): the others are uncontrollable or unobservable
/// whatever the values, and are removed exactly (the transfer function is
/// unchanged). Descriptor systems are returned unchanged.
pub fn structural_minimal(g: &DescriptorSystem) -> DescriptorSystem {
    if g.e.is_some() {
        return g.clone();
    }
    let n = g.order();
    let mut fwd = vec![false; n];
    let mut stack: Vec<usize> = (0..n)
        .filter(|&i| (0..g.ninputs()).any(|j| g.b[(i, j)] != 0.0))
        .collect();
    for &i in &stack {
        fwd[i] = true;
    }
    while let Some(i) = stack.pop() {
        for k in 0..n {
            if !fwd[k] && g.a[(k, i)] != 0.0 {
                fwd[k] = true;
                stack.push(k);
            }
        }
    }
    let mut bwd = vec![false; n];
    let mut stack: Vec<usize> = (0..n)
        .filter(|&i| (0..g.noutputs()).any(|k| g.c[(k, i)] != 0.0))
        .collect();
    for &i in &stack {
        bwd[i] = true;
    }
    while let Some(k) = stack.pop() {
        for i in 0..n {
            if !bwd[i] && g.a[(k, i)] != 0.0 {
                bwd[i] = true;
                stack.push(i);
            }
        }
    }
    let keep: Vec<usize> = (0..n).filter(|&i| fwd[i] && bwd[i]).collect();
    if keep.len() == n {
        return g.clone();
    }
    let mut s = g.clone();
    s.a = Mat::from_fn(keep.len(), keep.len(), |i, j| g.a[(keep[i], keep[j])]);
    s.b = Mat::from_fn(keep.len(), g.ninputs(), |i, j| g.b[(keep[i], j)]);
    s.c = Mat::from_fn(g.noutputs(), keep.len(), |i, j| g.c[(i, keep[j])]);
    s.state_names = keep.iter().map(|&i| g.state_names[i].clone()).collect();
    s
}
