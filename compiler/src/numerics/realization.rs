//! Irreducible and minimal realizations of descriptor systems, and the
//! conversion of proper descriptor systems to standard state space.
//!
//! * [`gir`]: an irreducible realization — no uncontrollable or unobservable
//!   finite or infinite eigenvalues (SLICOT TG01JD with `JOB = 'I'`; Varga's
//!   `gir`). Non-dynamic modes that are controllable and observable are kept.
//! * [`gss2ss`]: a standard realization `(A, B, C, D)`, `E = I`, of a proper
//!   system (Varga's `gss2ss`): non-dynamic modes are eliminated.
//! * [`gminreal`]: a minimal realization — for a proper system the minimal
//!   standard realization; for an improper one the irreducible realization.
//!
//! Method of [`gir`] (Weierstrass separation, then two standard staircases):
//! 1. The right staircase of the pencil ([`super::pencil::kronecker_form`])
//!    splits off the infinite eigenvalues by rank decisions:
//!    `Qᵀ(A − λE)Z = [S∞ − λT∞, S∞f − λT∞f; 0, S_f − λT_f]`, `T_f` nonsingular.
//!    (QZ cannot do this split: an impulsive chain is a defective infinite
//!    eigenvalue that rounding turns into finite ones of size `ε^{-1/k}`.)
//! 2. Block diagonalization by the generalized Sylvester equation
//!    `S∞R + LS_f = −S∞f`, `T∞R + LT_f = −T∞f` (unique: the spectra are disjoint).
//! 3. Finite part `(T_f⁻¹S_f, T_f⁻¹B_f, C_f)`: orthogonal minimal realization
//!    ([`super::minreal`], TB01PD). This removes the uncontrollable and
//!    unobservable finite eigenvalues.
//! 4. Infinite part: with `N = S∞⁻¹T∞` (nilpotent) and `B∞' = S∞⁻¹B∞`, the
//!    subsystem is `N ẋ = x + B∞'u`; the same staircase on `(N, B∞', C∞)`
//!    removes the uncontrollable and unobservable infinite eigenvalues
//!    (controllability at infinity: `rank [E B] = n`).
//! 5. Result: `E = diag(I, N_r)`, `A = diag(A_r, I)`.
//!
//! The similarity in steps 2–4 is not orthogonal (solves with `T_f` and
//! `S∞`); accuracy degrades with their condition numbers.
//! Cost: O(n³). Rank decisions as in [`super::minreal`]; the finite/infinite
//! split uses `Tolerances::threshold_e(‖E‖_F, n)`.

use super::complex::C64;
use super::descriptor::DescriptorSystem;
use super::equations::gen_sylvester;
use super::error::NumError;
use super::linalg::{norm1, norm_fro};
use super::minreal::{minreal, minreal_in, Context};
use super::pencil::{kronecker_form, kronecker_structure, KroneckerForm};
use super::tolerances::Tolerances;
use faer::linalg::solvers::Solve;
use faer::Mat;

/// The Weierstrass-separated irreducible realization, kept in parts.
#[derive(Clone, Debug)]
pub struct Irreducible {
    /// Finite part in standard form: `ẋ_f = A_f x_f + B_f u`.
    pub a_f: Mat<f64>,
    pub b_f: Mat<f64>,
    pub c_f: Mat<f64>,
    /// Infinite part: `N ẋ_∞ = x_∞ + B_∞ u` (`N` nilpotent).
    pub n_inf: Mat<f64>,
    pub b_inf: Mat<f64>,
    pub c_inf: Mat<f64>,
    pub d: Mat<f64>,
}

impl Irreducible {
    pub fn order(&self) -> usize {
        self.a_f.nrows() + self.n_inf.nrows()
    }
    /// Whether the infinite part is non-dynamic only (`N = 0`): the system is proper.
    pub fn is_proper(&self, tol: f64) -> bool {
        self.n_inf.nrows() == 0 || norm_fro(self.n_inf.as_ref()) <= tol
    }
    fn into_system(self, like: &DescriptorSystem) -> DescriptorSystem {
        let (nf, ni) = (self.a_f.nrows(), self.n_inf.nrows());
        let n = nf + ni;
        let m = self.b_f.ncols();
        let p = self.c_f.nrows();
        let mut a = Mat::zeros(n, n);
        a.submatrix_mut(0, 0, nf, nf).copy_from(&self.a_f);
        let mut e = Mat::identity(n, n);
        for i in 0..ni {
            a[(nf + i, nf + i)] = 1.0;
            e[(nf + i, nf + i)] = 0.0;
        }
        e.submatrix_mut(nf, nf, ni, ni).copy_from(&self.n_inf);
        let mut b = Mat::zeros(n, m);
        b.submatrix_mut(0, 0, nf, m).copy_from(&self.b_f);
        b.submatrix_mut(nf, 0, ni, m).copy_from(&self.b_inf);
        let mut c = Mat::zeros(p, n);
        c.submatrix_mut(0, 0, p, nf).copy_from(&self.c_f);
        c.submatrix_mut(0, nf, p, ni).copy_from(&self.c_inf);
        DescriptorSystem {
            e: if ni == 0 { None } else { Some(e) },
            a,
            b,
            c,
            d: self.d,
            ts: like.ts,
            state_names: (1..=n).map(|i| format!("x{i}")).collect(),
            input_names: like.input_names.clone(),
            output_names: like.output_names.clone(),
            groups: like.groups,
        }
    }
}

/// The parts of an irreducible realization (see the module docs).
pub fn irreducible_parts(
    sys: &DescriptorSystem,
    tol: &Tolerances,
) -> Result<Irreducible, NumError> {
    let Some(e) = &sys.e else {
        let (a, b, c) = minreal(&sys.a, &sys.b, &sys.c, tol);
        return Ok(Irreducible {
            a_f: a,
            b_f: b,
            c_f: c,
            n_inf: Mat::zeros(0, 0),
            b_inf: Mat::zeros(0, sys.ninputs()),
            c_inf: Mat::zeros(sys.noutputs(), 0),
            d: sys.d.clone(),
        });
    };
    // Infinite part first, finite part second, by the pencil staircase (QZ
    // cannot separate them: an impulsive chain N_k is a defective infinite
    // eigenvalue, and QZ turns it into finite eigenvalues of size ε^{-1/k}).
    let kf = kronecker_form(sys.a.as_ref(), e.as_ref(), tol);
    irreducible_parts_of_form(sys, &kf, tol)
}

/// [`irreducible_parts`] of a descriptor system (`E` given) whose pencil's
/// Kronecker-like form `kf = kronecker_form(A, E)` is already computed.
pub fn irreducible_parts_of_form(
    sys: &DescriptorSystem,
    kf: &KroneckerForm,
    tol: &Tolerances,
) -> Result<Irreducible, NumError> {
    let n = sys.order();
    let e = sys.e_matrix();
    if !kf.structure.is_regular() {
        return Err(NumError::Undefined(format!(
            "the pencil A − λE is singular (normal rank {} < {n}): not a descriptor system in the usual sense",
            kf.structure.normal_rank
        )));
    }
    let (ni, _, nf) = kf.regular;
    let s_inf = kf.a.submatrix(0, 0, ni, ni);
    let s_if = kf.a.submatrix(0, ni, ni, nf);
    let s_f = kf.a.submatrix(ni, ni, nf, nf);
    let t_inf = kf.e.submatrix(0, 0, ni, ni);
    let t_if = kf.e.submatrix(0, ni, ni, nf);
    let t_f = kf.e.submatrix(ni, ni, nf, nf);
    // [I L; 0 I](S, T)[I R; 0 I] block diagonal: S∞R + LS_f = −S∞f, T∞R + LT_f = −T∞f.
    let (r, l) = if nf > 0 && ni > 0 && norm_fro(t_inf) == 0.0 {
        // Non-dynamic modes only (every infinite divisor of degree 1, T∞ = 0
        // by the staircase): L T_f = −T∞f, S∞R = −S∞f − L S_f, no QZ.
        let lu_f = t_f.transpose().partial_piv_lu();
        let l = -lu_f.solve(t_if.transpose()).transpose().to_owned();
        let rhs = -(s_if + &l * s_f);
        (s_inf.partial_piv_lu().solve(&rhs), l)
    } else if nf > 0 && ni > 0 {
        gen_sylvester(
            s_inf,
            t_inf,
            (-s_f).as_ref(),
            (-t_f).as_ref(),
            (-s_if).as_ref(),
            (-t_if).as_ref(),
        )?
    } else {
        (Mat::zeros(ni, nf), Mat::zeros(ni, nf))
    };
    let qb = kf.q.transpose() * &sys.b;
    let cz = &sys.c * &kf.z;
    let (m, p) = (sys.ninputs(), sys.noutputs());
    // The parts are decided at the scale of the whole system.
    let ctx = Some(Context {
        scale: [sys.a.as_ref(), e.as_ref(), sys.b.as_ref(), sys.c.as_ref()]
            .iter()
            .map(|x| norm1(*x))
            .fold(0.0, f64::max),
        size: (n * n).max(1),
    });
    let b_i = qb.submatrix(0, 0, ni, m) + &l * qb.submatrix(ni, 0, nf, m);
    let b_f = qb.submatrix(ni, 0, nf, m).to_owned();
    let c_i = cz.submatrix(0, 0, p, ni).to_owned();
    let c_f = cz.submatrix(0, 0, p, ni) * &r + cz.submatrix(0, ni, p, nf);
    // Finite part in standard form (E_f is nonsingular after the staircase).
    let (a_f, b_f, c_f) = if nf > 0 {
        let lu = t_f.partial_piv_lu();
        minreal_in(&lu.solve(s_f), &lu.solve(&b_f), &c_f, tol, ctx)
    } else {
        (Mat::zeros(0, 0), Mat::zeros(0, m), Mat::zeros(p, 0))
    };
    // Infinite part: N = S∞⁻¹T∞ (nilpotent), B' = S∞⁻¹B∞ (S∞ is nonsingular).
    let (n_inf, b_inf, c_inf) = if ni > 0 {
        let lu = s_inf.partial_piv_lu();
        minreal_in(&lu.solve(t_inf), &lu.solve(&b_i), &c_i, tol, ctx)
    } else {
        (Mat::zeros(0, 0), Mat::zeros(0, m), Mat::zeros(p, 0))
    };
    Ok(Irreducible {
        a_f,
        b_f,
        c_f,
        n_inf,
        b_inf,
        c_inf,
        d: sys.d.clone(),
    })
}

/// An irreducible realization (see the module docs); names of inputs and
/// outputs are kept, states are renamed `x1..`.
pub fn gir(sys: &DescriptorSystem, tol: &Tolerances) -> Result<DescriptorSystem, NumError> {
    if sys.e.is_none() {
        let (a, b, c) = minreal(&sys.a, &sys.b, &sys.c, tol);
        let n = a.nrows();
        return Ok(DescriptorSystem {
            e: None,
            a,
            b,
            c,
            d: sys.d.clone(),
            ts: sys.ts,
            state_names: (1..=n).map(|i| format!("x{i}")).collect(),
            input_names: sys.input_names.clone(),
            output_names: sys.output_names.clone(),
            groups: sys.groups,
        });
    }
    Ok(irreducible_parts(sys, tol)?.into_system(sys))
}

/// A minimal realization: for a proper system the minimal standard
/// realization (non-dynamic modes eliminated), otherwise the irreducible one.
///
/// The rank decisions are taken twice: on the realization as given
/// ([`gminreal_as_given`]) and on its equilibrated system pencil
/// ([`super::ops::equilibrate_pencil`]: states, equations, inputs and
/// outputs scaled by powers of two; the result scaled back). The first
/// misses uncontrollable modes of a model whose signals span decades (their
/// couplings sit below the tolerance relative to the largest signal only
/// after equilibration); the second can keep a mode whose couplings are
/// rounding residue of an earlier computation, once equilibration has
/// scaled an output row of `1e-11` entries up to unit size. Of the two, the
/// one of lower order is kept when its transfer matrix equals the other's
/// column by column (to `1e-8` of the column's size, `1e-12` of the
/// whole) at test points over the range of the poles: the modes it drops
/// contribute nothing; otherwise the larger one.
pub fn gminreal(sys: &DescriptorSystem, tol: &Tolerances) -> Result<DescriptorSystem, NumError> {
    let given = gminreal_as_given(sys, tol);
    let balanced = gminreal_balanced(sys, tol);
    // (On a tie the balanced one: its coordinates are the better scaled.)
    let (small, large) = match (given, balanced) {
        (Ok(a), Ok(b)) => {
            if a.order() < b.order() {
                (a, b)
            } else {
                (b, a)
            }
        }
        (Ok(a), Err(_)) | (Err(_), Ok(a)) => return Ok(a),
        (Err(e), Err(_)) => return Err(e),
    };
    if small.order() == large.order() || same_transfer(&small, &large) {
        Ok(small)
    } else {
        Ok(large)
    }
}

/// Whether two systems have the same transfer matrix at test points over
/// the range of their poles (column by column: `1e-8` of the column's
/// size at the point, `1e-12` of the whole).
pub fn same_transfer(a: &DescriptorSystem, b: &DescriptorSystem) -> bool {
    let mut poles = super::pencil::system_poles(a, &Tolerances::default()).finite_eigenvalues;
    poles.extend(super::pencil::system_poles(b, &Tolerances::default()).finite_eigenvalues);
    let pts = super::region::spiral_points_off_poles(&poles, a.ts);
    !pts.is_empty()
        && pts.iter().all(|&z| {
            let (Some(ga), Some(gb)) = (a.eval(z), b.eval(z)) else {
                return false;
            };
            columns_agree(&ga, &gb, 1e-8, 1e-12)
        })
}

/// Whether the values `got` of a transfer matrix agree with `want` at one
/// point column by column: `‖got_j − want_j‖ ≤ rel ‖want_j‖ + abs ‖want‖_F`
/// (a column of small size must not go unseen beside large ones).
pub fn columns_agree(got: &[Vec<C64>], want: &[Vec<C64>], rel: f64, abs: f64) -> bool {
    let total = want
        .iter()
        .flatten()
        .map(|x| x.abs().powi(2))
        .sum::<f64>()
        .sqrt();
    let m = want.first().map_or(0, |r| r.len());
    (0..m).all(|j| {
        let (mut diff, mut size) = (0.0, 0.0);
        for (ra, rb) in got.iter().zip(want) {
            diff += (ra[j] - rb[j]).abs().powi(2);
            size += rb[j].abs().powi(2);
        }
        diff.sqrt() <= rel * size.sqrt() + abs * total
    })
}

/// [`gminreal_as_given`] on the equilibrated system pencil, scaled back.
fn gminreal_balanced(
    sys: &DescriptorSystem,
    tol: &Tolerances,
) -> Result<DescriptorSystem, NumError> {
    let (eq, sc) = super::ops::equilibrate_pencil(sys);
    let mut m = gminreal_as_given(&eq, tol)?;
    for j in 0..m.ninputs() {
        let f = 1.0 / sc.inputs[j];
        for i in 0..m.order() {
            m.b[(i, j)] *= f;
        }
        for i in 0..m.noutputs() {
            m.d[(i, j)] *= f;
        }
    }
    for i in 0..m.noutputs() {
        let f = 1.0 / sc.outputs[i];
        for k in 0..m.order() {
            m.c[(i, k)] *= f;
        }
        for j in 0..m.ninputs() {
            m.d[(i, j)] *= f;
        }
    }
    Ok(m)
}

/// [`gminreal`] with the rank decisions on the realization as given.
pub fn gminreal_as_given(
    sys: &DescriptorSystem,
    tol: &Tolerances,
) -> Result<DescriptorSystem, NumError> {
    let parts = irreducible_parts(sys, tol)?;
    let ntol = tol.threshold_e(1.0, sys.order()).max(1e-12);
    if parts.is_proper(ntol) {
        return Ok(proper_to_standard(parts, sys));
    }
    Ok(parts.into_system(sys))
}

/// `x_∞ = −B_∞ u` when `N = 0`: the non-dynamic part only adds `−C_∞B_∞` to `D`.
fn proper_to_standard(parts: Irreducible, like: &DescriptorSystem) -> DescriptorSystem {
    let d = &parts.d - &parts.c_inf * &parts.b_inf;
    let n = parts.a_f.nrows();
    DescriptorSystem {
        e: None,
        a: parts.a_f,
        b: parts.b_f,
        c: parts.c_f,
        d,
        ts: like.ts,
        state_names: (1..=n).map(|i| format!("x{i}")).collect(),
        input_names: like.input_names.clone(),
        output_names: like.output_names.clone(),
        groups: like.groups,
    }
}

/// A standard state-space realization (`E = I`) of a proper descriptor system.
///
/// Method: `E = U diag(Σ, 0) Vᵀ` by SVD; in the coordinates `Uᵀ(·)V` the
/// algebraic block `A₂₂` is solved for (`x₂ = −A₂₂⁻¹(A₂₁x₁ + B₂u)`) and
/// `x₁ = Σ^{-1/2} z` makes `E = I`. The finite dynamics are kept as they are
/// (no order reduction). When `A₂₂` is singular (impulsive modes, which may
/// still be uncontrollable or unobservable), the irreducible realization is
/// computed first; if it still has impulsive modes the system is improper
/// and an error says so.
/// Cost: O(n³). Reference: Varga, DescriptorSystems.jl `gss2ss`; Dai,
/// *Singular Control Systems* (1989), §1.
pub fn gss2ss(sys: &DescriptorSystem, tol: &Tolerances) -> Result<DescriptorSystem, NumError> {
    let Some(e) = &sys.e else {
        return Ok(sys.clone());
    };
    let n = sys.order();
    let (m, p) = (sys.ninputs(), sys.noutputs());
    let svd = e
        .svd()
        .map_err(|_| NumError::IllConditioned("the SVD of E did not converge".into()))?;
    let (u, vv) = (svd.U().to_owned(), svd.V().to_owned());
    let sd = svd.S().column_vector();
    let s: Vec<f64> = (0..n).map(|i| sd[i]).collect();
    let tol_e = tol.threshold_e(norm_fro(e.as_ref()), n);
    let r = s.iter().filter(|&&x| x > tol_e).count();
    let a = u.transpose() * &sys.a * &vv;
    let b = u.transpose() * &sys.b;
    let c = &sys.c * &vv;
    let k = n - r;
    let a22 = a.submatrix(r, r, k, k);
    // Index at most one (all infinite elementary divisors of degree 1) ⇔ A₂₂
    // nonsingular; decided by the staircase, not by σ_min(A₂₂) alone.
    let ks = kronecker_structure(sys.a.as_ref(), e.as_ref(), tol);
    let index_one = ks.infinite_divisors.iter().all(|&d| d <= 1) && ks.infinite_divisors.len() == k;
    if !index_one {
        let parts = irreducible_parts(sys, tol)?;
        let ntol = tol.threshold_e(1.0, n).max(1e-12);
        if !parts.is_proper(ntol) {
            return Err(NumError::Undefined(
                "the system is improper (it has controllable and observable impulsive modes); no standard realization exists".into(),
            ));
        }
        return Ok(proper_to_standard(parts, sys));
    }
    let lu = a22.partial_piv_lu();
    let x21 = lu.solve(a.submatrix(r, 0, k, r));
    let x2b = lu.solve(b.submatrix(r, 0, k, m));
    let a11 = a.submatrix(0, 0, r, r) - a.submatrix(0, r, r, k) * &x21;
    let b1 = b.submatrix(0, 0, r, m) - a.submatrix(0, r, r, k) * &x2b;
    let c1 = c.submatrix(0, 0, p, r) - c.submatrix(0, r, p, k) * &x21;
    let d = &sys.d - c.submatrix(0, r, p, k) * &x2b;
    let sq: Vec<f64> = s[..r].iter().map(|x| x.sqrt()).collect();
    let a_s = Mat::from_fn(r, r, |i, j| a11[(i, j)] / (sq[i] * sq[j]));
    let b_s = Mat::from_fn(r, m, |i, j| b1[(i, j)] / sq[i]);
    let c_s = Mat::from_fn(p, r, |i, j| c1[(i, j)] / sq[j]);
    Ok(DescriptorSystem {
        e: None,
        a: a_s,
        b: b_s,
        c: c_s,
        d,
        ts: sys.ts,
        state_names: (1..=r).map(|i| format!("x{i}")).collect(),
        input_names: sys.input_names.clone(),
        output_names: sys.output_names.clone(),
        groups: sys.groups,
    })
}
