//! Operating points, trimming and linearization.
//!
//! The model is `F(ẋ, x, z, u) = 0`, `y = h(x, z, u)`. At a point, with the
//! symbolic Jacobians of the synthesis form,
//! `E = F_ẋ`, `A = −[F_x  F_z]`, `B = −F_u`, `C = [h_x  h_z]`, `D = h_u`,
//! so the linear model is `E δẋ = A δx + B δu` on the descriptor vector
//! `[x; z]` (algebraic variables are descriptor rows, not eliminated).
//! Inputs are reordered into Varga's groups.
//!
//! A declared operating point fixes `x` and `u`; `ẋ` and `z` are solved by
//! Newton's method on `F = 0`. A trim imposes `ẋ = 0` and solves for the
//! states not fixed, the algebraic variables and the free inputs.

use crate::expr::{Mode, NodeId, VarId};
use crate::model::{FlatModel, Point, Role, VarKind};
use crate::numerics::{DescriptorSystem, InputGroups};
use faer::Mat;
use fdic_grammar::{Code, Diagnostic};
use serde::Serialize;

/// Values and sparse Jacobian of a list of expressions (equation residuals or
/// outputs) with respect to a chosen list of variables (the columns).
///
/// Rows with exact coefficients ([`FlatModel::linear`]: `linear` and
/// `transfer` blocks) are evaluated from them, without expression views or
/// tape; the others through a tape of their values and derivatives.
struct System {
    tape: crate::expr::Tape,
    /// Rows evaluated through the tape (its first roots).
    ntaped: usize,
    /// Per row: its coefficients, or `None` for the next taped value.
    rows: Vec<Option<Vec<(VarId, f64)>>>,
    /// `(row, column, entry)` of the Jacobian.
    jac: Vec<(usize, usize, JacEntry)>,
}

/// A Jacobian entry: an exact coefficient, or the index of its taped value
/// among the tape's derivative roots.
#[derive(Clone, Copy)]
enum JacEntry {
    Exact(f64),
    Taped(usize),
}

impl System {
    fn new(m: &mut FlatModel, mode: Mode, exprs: &[NodeId], cols: &[VarId]) -> System {
        let mut col_of = vec![usize::MAX; m.vars.len()];
        for (c, &v) in cols.iter().enumerate() {
            col_of[v as usize] = c;
        }
        let mut roots = Vec::with_capacity(exprs.len());
        let mut rows = Vec::with_capacity(exprs.len());
        let mut jac = Vec::new();
        let mut derivs = Vec::new();
        for (row, &e) in exprs.iter().enumerate() {
            if let Some(coefs) = m.linear.get(&e) {
                for &(v, c) in coefs {
                    let col = col_of[v as usize];
                    if col != usize::MAX {
                        jac.push((row, col, JacEntry::Exact(c)));
                    }
                }
                rows.push(Some(coefs.clone()));
                continue;
            }
            let r = m.arena.view(e, mode);
            roots.push(r);
            rows.push(None);
            for v in m.arena.vars_of(&[r]) {
                let c = col_of[v as usize];
                if c != usize::MAX {
                    jac.push((row, c, JacEntry::Taped(derivs.len())));
                    derivs.push(m.arena.diff(r, v));
                }
            }
        }
        let ntaped = roots.len();
        roots.extend(derivs);
        System {
            tape: m.arena.tape(&roots),
            ntaped,
            rows,
            jac,
        }
    }

    /// The equation residuals `F`.
    fn equations(m: &mut FlatModel, mode: Mode, cols: &[VarId]) -> System {
        let res: Vec<NodeId> = m.equations.iter().map(|e| e.residual).collect();
        System::new(m, mode, &res, cols)
    }

    /// The first row that depends structurally on a column in `cols`.
    fn first_row_using(&self, cols: std::ops::Range<usize>) -> Option<usize> {
        self.jac
            .iter()
            .find(|(_, c, _)| cols.contains(c))
            .map(|j| j.0)
    }

    fn eval(&self, m: &FlatModel, mode: Mode, p: &Point, ncols: usize) -> (Vec<f64>, Mat<f64>) {
        let vars = m.var_values(p);
        let (mut s, mut out) = (Vec::new(), Vec::new());
        m.arena.eval_tape(&self.tape, mode, &vars, &mut s, &mut out);
        let mut taped = out[..self.ntaped].iter();
        let f: Vec<f64> = self
            .rows
            .iter()
            .map(|r| match r {
                Some(coefs) => coefs.iter().map(|&(v, c)| c * vars[v as usize]).sum(),
                None => *taped
                    .next()
                    .expect("a taped value per row without coefficients"),
            })
            .collect();
        let mut j = Mat::zeros(self.rows.len(), ncols);
        for &(e, c, entry) in &self.jac {
            j[(e, c)] += match entry {
                JacEntry::Exact(v) => v,
                JacEntry::Taped(k) => out[self.ntaped + k],
            };
        }
        (f, j)
    }
}

fn set(p: &mut Point, k: VarKind, v: f64) {
    match k {
        VarKind::Der(i) => p.xdot[i] = v,
        VarKind::State(i) => p.x[i] = v,
        VarKind::Algebraic(i) => p.z[i] = v,
        VarKind::Input(i) => p.u[i] = v,
    }
}
fn get(p: &Point, k: VarKind) -> f64 {
    match k {
        VarKind::Der(i) => p.xdot[i],
        VarKind::State(i) => p.x[i],
        VarKind::Algebraic(i) => p.z[i],
        VarKind::Input(i) => p.u[i],
    }
}

/// The outcome of Newton's method.
struct Newton {
    converged: bool,
    residual: f64,
    /// Rank of the Jacobian at the last iterate, and its column count.
    rank: usize,
    ncols: usize,
    /// Right singular vector of the smallest singular value (a direction left undetermined).
    null_dir: Vec<f64>,
}

fn inf_norm(v: &[f64]) -> f64 {
    v.iter().fold(0.0f64, |a, x| a.max(x.abs()))
}

/// Least-squares Newton: `δ = −J⁺ F` by SVD (rank threshold 1e-12 · σ_max),
/// with backtracking on ‖F‖₂. Converged when ‖F‖∞ ≤ 1e-10 · (1 + ‖J‖∞ ‖w‖∞).
/// `need_rank`: the Jacobian's rank at the solution is wanted (a trim must
/// determine its unknowns), else a point consistent from the start returns
/// at once.
fn newton(
    m: &mut FlatModel,
    mode: Mode,
    unknowns: &[VarId],
    p: &mut Point,
    need_rank: bool,
) -> Newton {
    let sys = System::equations(m, mode, unknowns);
    let kinds: Vec<VarKind> = unknowns.iter().map(|&v| m.vars[v as usize]).collect();
    let n = unknowns.len();
    let mut last = Newton {
        converged: false,
        residual: f64::INFINITY,
        rank: n,
        ncols: n,
        null_dir: vec![],
    };
    for _ in 0..60 {
        let (f, j) = sys.eval(m, mode, p, n);
        let fn2: f64 = f.iter().map(|x| x * x).sum::<f64>().sqrt();
        let w: Vec<f64> = kinds.iter().map(|&k| get(p, k)).collect();
        let jn = (0..j.nrows())
            .map(|i| (0..n).map(|c| j[(i, c)].abs()).sum::<f64>())
            .fold(0.0, f64::max);
        let tol = 1e-10 * (1.0 + jn * inf_norm(&w).max(1.0));
        if !(0..j.nrows()).all(|i| (0..n).all(|c| j[(i, c)].is_finite())) {
            // Not differentiable at the iterate: no Newton step exists.
            return Newton {
                converged: false,
                residual: f64::NAN,
                rank: 0,
                ncols: n,
                null_dir: vec![],
            };
        }
        let solved = inf_norm(&f) <= tol && f.iter().all(|x| x.is_finite());
        if solved && !need_rank {
            // Consistent already: the Jacobian's rank is not asked for.
            return Newton {
                converged: true,
                residual: inf_norm(&f),
                rank: n,
                ncols: n,
                null_dir: vec![],
            };
        }
        let (rank, null_dir, step) = lstsq(&j, &f);
        // A small residual is a root only if the Newton correction is small
        // too: `exp(x) = 0` has |F| below any tolerance at x = −24, and
        // the correction there is 1 (an asymptote, not an equilibrium).
        let settled = inf_norm(&step) <= 1e-6 * (1.0 + inf_norm(&w));
        last = Newton {
            converged: solved && settled,
            residual: inf_norm(&f),
            rank,
            ncols: n,
            null_dir,
        };
        if last.converged || !fn2.is_finite() || n == 0 {
            return last;
        }
        // Backtracking line search.
        let mut t = 1.0;
        let mut improved = false;
        for _ in 0..30 {
            let mut trial = p.clone();
            for (k, (&kind, s)) in kinds.iter().zip(&step).enumerate() {
                set(&mut trial, kind, w[k] - t * s);
            }
            let (ft, _) = sys.eval(m, mode, &trial, n);
            let ftn: f64 = ft.iter().map(|x| x * x).sum::<f64>().sqrt();
            if ftn.is_finite() && ftn < fn2 * (1.0 - 1e-4 * t) {
                *p = trial;
                improved = true;
                break;
            }
            t *= 0.5;
        }
        if !improved {
            return last;
        }
    }
    last
}

/// Minimum-norm least-squares solution of `J s = F`; also the rank and a null direction.
fn lstsq(j: &Mat<f64>, f: &[f64]) -> (usize, Vec<f64>, Vec<f64>) {
    let (r, c) = (j.nrows(), j.ncols());
    if c == 0 || r == 0 {
        return (0, vec![], vec![0.0; c]);
    }
    // A Jacobian without an SVD (non-finite entries) gives no step: Newton
    // then stops unconverged and says so.
    let Some((u, s, v)) = crate::numerics::linalg::full_svd(j.as_ref()) else {
        return (0, vec![0.0; c], vec![0.0; c]);
    };
    let k = s.len().min(r).min(c);
    let smax = if k > 0 { s[0] } else { 0.0 };
    let thr = 1e-12 * smax.max(f64::MIN_POSITIVE);
    let mut step = vec![0.0; c];
    let mut rank = 0;
    for i in 0..k {
        if s[i] > thr {
            rank += 1;
            let coef: f64 = (0..r).map(|q| u[(q, i)] * f[q]).sum::<f64>() / s[i];
            for (q, st) in step.iter_mut().enumerate() {
                *st += coef * v[(q, i)];
            }
        }
    }
    let null_dir = if rank < c {
        (0..c).map(|q| v[(q, c - 1)]).collect()
    } else {
        vec![]
    };
    (rank, null_dir, step)
}

/// A solved point with its provenance.
#[derive(Clone, Debug, Serialize)]
pub struct SolvedPoint {
    pub name: String,
    pub point: Point,
    /// Output values at the point.
    pub y: Vec<f64>,
    /// Largest |ẋ| (0 at an equilibrium).
    pub max_derivative: f64,
}

fn biggest(m: &FlatModel, unknowns: &[VarId], dir: &[f64]) -> String {
    let mut idx: Vec<usize> = (0..dir.len()).collect();
    idx.sort_by(|&a, &b| dir[b].abs().total_cmp(&dir[a].abs()));
    idx.iter()
        .take(3)
        .filter(|&&i| dir[i].abs() > 1e-3)
        .map(|&i| format!("`{}`", m.var_name(unknowns[i])))
        .collect::<Vec<_>>()
        .join(", ")
}

/// "Model M has no operating point `n`", at `span`, with the closest name.
pub fn unknown_point(m: &FlatModel, n: &str, span: fdic_grammar::Span) -> Diagnostic {
    let names: Vec<&str> = m
        .operating_points
        .iter()
        .map(|o| o.name.as_str())
        .chain(m.trims.iter().map(|t| t.name.as_str()))
        .collect();
    let otherwise = if names.is_empty() {
        "the model declares no operating points; omit --at to use the zero point".to_string()
    } else {
        format!("declared: {}", names.join(", "))
    };
    Diagnostic::error(
        Code::BadOperatingPointEntry,
        span,
        format!("model `{}` has no operating point `{n}`", m.name),
    )
    .suggest(n, names.iter().copied(), Some(otherwise))
}

/// Whether `m` declares an operating point or trim `n`.
pub fn has_point(m: &FlatModel, n: &str) -> bool {
    m.operating_points.iter().any(|o| o.name == n) || m.trims.iter().any(|t| t.name == n)
}

/// Solve the operating point `name` (or the zero point if `None` and no point is declared;
/// the first declared point or trim if `None` and some exist).
pub fn solve_point(
    m: &mut FlatModel,
    name: Option<&str>,
    mode: Mode,
) -> Result<SolvedPoint, Diagnostic> {
    let name = match name {
        Some(n) => Some(n.to_string()),
        None => m
            .operating_points
            .first()
            .map(|o| o.name.clone())
            .or_else(|| m.trims.first().map(|t| t.name.clone())),
    };
    let mut p = m.zero_point();
    let label = name.clone().unwrap_or_else(|| "zero".to_string());
    if let Some(n) = &name {
        if let Some(t) = m.trims.iter().find(|t| &t.name == n).cloned() {
            return trim(m, &t, mode);
        }
        let Some(op) = m.operating_points.iter().find(|o| &o.name == n).cloned() else {
            return Err(unknown_point(m, n, m.span).label("in this model"));
        };
        for e in &op.values {
            set(&mut p, e.var, e.value);
        }
    }
    let unknowns: Vec<VarId> = m.der_var.iter().chain(&m.alg_var).copied().collect();
    finite_at(m, &label, &p, mode)?;
    let res = newton(m, mode, &unknowns, &mut p, false);
    if !res.converged {
        let span = m
            .operating_points
            .iter()
            .find(|o| Some(&o.name) == name.as_ref())
            .map_or(m.span, |o| o.span);
        let d = if res.residual.is_nan() {
            not_differentiable(&label, span)
        } else if res.rank < res.ncols {
            Diagnostic::error(Code::SingularJacobian, span, format!("singular Jacobian at operating point `{label}`: the derivatives and algebraic variables cannot be solved"))
                .label(format!("rank {} of {}; residual {:.3e}", res.rank, res.ncols, res.residual))
                .hint(format!("the equations do not determine {} at this point (an algebraic loop without solution, or a higher-index DAE)", biggest(m, &unknowns, &res.null_dir)))
        } else {
            Diagnostic::error(
                Code::TrimNoConvergence,
                span,
                format!("no consistent point found for `{label}`"),
            )
            .label(format!("Newton stopped at residual {:.3e}", res.residual))
            .hint("give guesses for the algebraic variables in the operating point")
        };
        return Err(d);
    }
    finish(m, label, p, mode)
}

fn finite_at(
    m: &mut FlatModel,
    name: &str,
    p: &Point,
    mode: Mode,
) -> Result<(Vec<f64>, Vec<f64>), Diagnostic> {
    let (f, y) = m.evaluate(mode, p);
    if let Some(k) = f.iter().chain(&y).position(|v| !v.is_finite()) {
        let (span, what) = if k < f.len() {
            (m.equations[k].span, "equation".to_string())
        } else {
            (m.outputs[k - f.len()].signal.span, "output".to_string())
        };
        return Err(Diagnostic::error(
            Code::NonFinite,
            span,
            format!("non-finite value of this {what} at operating point `{name}`"),
        )
        .label("evaluates to NaN or infinity")
        .hint(
            "a division by zero, log or sqrt of a negative number, or an overflow at this point",
        ));
    }
    Ok((f, y))
}

fn finish(
    m: &mut FlatModel,
    name: String,
    p: Point,
    mode: Mode,
) -> Result<SolvedPoint, Diagnostic> {
    let (_, y) = finite_at(m, &name, &p, mode)?;
    let max_derivative = inf_norm(&p.xdot);
    Ok(SolvedPoint {
        name,
        y,
        max_derivative,
        point: p,
    })
}

fn trim(
    m: &mut FlatModel,
    t: &crate::model::TrimDecl,
    mode: Mode,
) -> Result<SolvedPoint, Diagnostic> {
    let mut p = m.zero_point();
    for e in t.values.iter().chain(&t.fixed) {
        set(&mut p, e.var, e.value);
    }
    let fixed: Vec<usize> = t
        .fixed
        .iter()
        .filter_map(|e| {
            if let VarKind::State(i) = e.var {
                Some(i)
            } else {
                None
            }
        })
        .collect();
    let mut unknowns: Vec<VarId> = (0..m.nx())
        .filter(|i| !fixed.contains(i))
        .map(|i| m.state_var[i])
        .collect();
    unknowns.extend(&m.alg_var);
    unknowns.extend(t.free.iter().map(|(i, _)| m.input_var[*i]));
    finite_at(m, &t.name, &p, mode)?;
    let res = newton(m, mode, &unknowns, &mut p, true);
    if res.converged && res.rank == res.ncols {
        return finish(m, t.name.clone(), p, mode);
    }
    if res.residual.is_nan() {
        return Err(not_differentiable(&t.name, t.span));
    }
    let neq = m.equations.len();
    if res.rank < res.ncols {
        let extra = if neq < unknowns.len() {
            format!("there are {} unknowns for {neq} equations: fix {} more state(s) or free fewer inputs", unknowns.len(), unknowns.len() - neq)
        } else {
            format!("the trim does not determine {}: fix one of them (e.g. a position that only integrates a velocity)", biggest(m, &unknowns, &res.null_dir))
        };
        return Err(Diagnostic::error(
            Code::SingularJacobian,
            t.span,
            format!("singular trim Jacobian for `{}`", t.name),
        )
        .label(format!("rank {} of {} unknowns", res.rank, res.ncols))
        .hint(extra));
    }
    Err(Diagnostic::error(Code::TrimNoConvergence, t.span, format!("trim `{}` does not converge", t.name))
        .label(format!("Newton stopped at residual {:.3e}", res.residual))
        .hint(if neq > unknowns.len() {
            format!("{neq} equations for {} unknowns: free an input (`free u;`) so that an equilibrium can exist", unknowns.len())
        } else {
            "give better start guesses — in a trim, `x = value;` on a state or variable is only Newton's start guess (`fix x = value;` holds it) — or check that an equilibrium exists for these inputs".to_string()
        }))
}

/// Newton's method met a point where the equations are not differentiable.
fn not_differentiable(point: &str, span: fdic_grammar::Span) -> Diagnostic {
    Diagnostic::error(
        Code::NonFinite,
        span,
        format!("the equations are not differentiable at an iterate of `{point}`"),
    )
    .label("a derivative of the equations is infinite or NaN there")
    .hint("sqrt or log at 0, a division by zero or an overflow on the way: give guesses away from it (`name = value;`), or write the model smooth there")
}

/// The largest magnitude of a linearized entry: the numerics square
/// entries (norms, Gram matrices, pencils), which overflows beyond about
/// 1e154.
pub const MAX_LINEARIZED_MAGNITUDE: f64 = 1e150;

/// A diagnostic for the first entry of a Jacobian that is not finite (the
/// model is not differentiable at the point: `sqrt` or `log` at 0, a
/// division by zero, an overflow), on the row's equation or output.
fn non_finite_jacobian(
    m: &FlatModel,
    j: &Mat<f64>,
    cols: &[VarId],
    point: &str,
    span: impl Fn(usize) -> fdic_grammar::Span,
    what: &str,
) -> Option<Diagnostic> {
    for r in 0..j.nrows() {
        for c in 0..j.ncols() {
            let v = j[(r, c)];
            if v.is_finite() && v.abs() > MAX_LINEARIZED_MAGNITUDE {
                return Some(
                    Diagnostic::error(
                        Code::NonFinite,
                        span(r),
                        format!(
                            "the linearization of this {what} at operating point `{point}` has an entry of {v:e}, beyond the range the numerics handle (magnitudes up to {MAX_LINEARIZED_MAGNITUDE:e})"
                        ),
                    )
                    .label(format!("its derivative with respect to `{}`", m.var_name(cols[c])))
                    .hint("products of such entries overflow: choose units that bring the model's coefficients nearer to 1 (e.g. `[mm]` or `[kN]`)"),
                );
            }
            if !v.is_finite() {
                return Some(
                    Diagnostic::error(
                        Code::NonFinite,
                        span(r),
                        format!(
                            "the linearization of this {what} is not finite at operating point `{point}`"
                        ),
                    )
                    .label(format!("its derivative with respect to `{}` is {v}", m.var_name(cols[c])))
                    .hint("the model is not differentiable at this point (sqrt or log at 0, a division by zero, an overflow): linearize at another operating point, or write the model smooth there"),
                );
            }
        }
    }
    None
}

/// The linear synthesis model at a solved point.
#[derive(Clone, Debug, Serialize)]
pub struct Linearization {
    pub model: String,
    pub operating_point: SolvedPoint,
    pub system: DescriptorSystem,
    /// `rank E`, i.e. the number of dynamic states.
    pub rank_e: usize,
}

/// Linearize the synthesis form of `m` at the point `at` (see [`solve_point`]).
pub fn linearize(m: &mut FlatModel, at: Option<&str>) -> Result<Linearization, Diagnostic> {
    let mode = Mode::Synthesis;
    let sp = solve_point(m, at, mode)?;
    let (nx, nz) = (m.nx(), m.nz());
    let by_role = m.inputs_by_role();
    let count = |r: Role| {
        by_role
            .iter()
            .find(|(x, _)| *x == r)
            .map_or(0, |(_, v)| v.len())
    };
    let groups = InputGroups {
        controls: count(Role::Control),
        disturbances: count(Role::Disturbance),
        faults: count(Role::Fault),
        noise: count(Role::Noise),
        aux: count(Role::Aux),
    };
    let order: Vec<usize> = by_role.into_iter().flat_map(|(_, v)| v).collect();
    // Columns: der(x) | x | z | u (in group order).
    let mut cols: Vec<VarId> = m.der_var.clone();
    cols.extend(&m.state_var);
    cols.extend(&m.alg_var);
    cols.extend(order.iter().map(|&i| m.input_var[i]));
    let (n, nu) = (nx + nz, order.len());
    let (_, jf) = System::equations(m, mode, &cols).eval(m, mode, &sp.point, cols.len());
    let neq = m.equations.len();
    if let Some(d) =
        non_finite_jacobian(m, &jf, &cols, &sp.name, |i| m.equations[i].span, "equation")
    {
        return Err(d);
    }
    let e = Mat::from_fn(neq, n, |i, c| if c < nx { jf[(i, c)] } else { 0.0 });
    let a = Mat::from_fn(neq, n, |i, c| -jf[(i, nx + c)]);
    let b = Mat::from_fn(neq, nu, |i, c| -jf[(i, nx + n + c)]);
    let outs: Vec<NodeId> = m.outputs.iter().map(|o| o.expr).collect();
    let ysys = System::new(m, mode, &outs, &cols);
    if let Some(o) = ysys.first_row_using(0..nx) {
        let sig = &m.outputs[o].signal;
        return Err(Diagnostic::error(
            Code::DerOfNonState,
            sig.span,
            format!("output `{}` depends on a derivative", sig.name),
        )
        .label("outputs are functions of states, algebraic variables and inputs")
        .hint("introduce a `var` for the derivative and an equation that defines it"));
    }
    let (_, jy) = ysys.eval(m, mode, &sp.point, cols.len());
    if let Some(d) = non_finite_jacobian(
        m,
        &jy,
        &cols,
        &sp.name,
        |i| m.outputs[i].signal.span,
        "output",
    ) {
        return Err(d);
    }
    let ny = m.ny();
    let c = Mat::from_fn(ny, n, |i, k| jy[(i, nx + k)]);
    let d = Mat::from_fn(ny, nu, |i, k| jy[(i, nx + n + k)]);
    let mut state_names: Vec<String> = m.states.iter().map(|s| s.name.clone()).collect();
    state_names.extend(m.algebraics.iter().map(|s| s.name.clone()));
    let system = DescriptorSystem {
        e: Some(e),
        a,
        b,
        c,
        d,
        ts: m.sample_time,
        state_names,
        input_names: order
            .iter()
            .map(|&i| m.inputs[i].signal.name.clone())
            .collect(),
        output_names: m.outputs.iter().map(|o| o.signal.name.clone()).collect(),
        groups,
    };
    let en =
        crate::numerics::linalg::norm1(system.e.as_ref().map(|e| e.as_ref()).expect("E set above"));
    let rank_e = system.rank_e(crate::numerics::Tolerances::default().threshold_e(en, n));
    Ok(Linearization {
        model: m.name.clone(),
        operating_point: sp,
        system,
        rank_e,
    })
}
