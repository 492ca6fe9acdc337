"""Independent oracle for the approximate model matching of Varga's Ex. 5.16/5.17
(models/examples/ex5_16_ammp.ema) and Ex. 5.14/5.15: the infimum over every stable
proper filter, by a semi-analytic method (co-inner/outer factorization,
Wiener-Hopf for H2, the two-block Nehari gamma-test for H-infinity). Written as an
independent check, not from fdic's code; cross-checked by a Laguerre-basis
expansion (H2 least squares, H-infinity cone program) converging to the same values
to 8 digits. Needs numpy and scipy. The numbers are stored in
tests/approximate.rs (AMMP_ORACLE).

Method notes: semi-analytic (exact up to root finding) solution of the H2 and Hinf
model-matching problems  inf_{Q stable proper} || Q G - T ||  with
G = [Gf Gw] (p x 4 or 1 x 2), T = m(s) e_i^T padded with zeros.

Method: co-inner/outer factorization G = Go Gi (Gi co-inner, Go outer with
zeros at infinity), then pointwise ||E||^2 = ||Q Go - T Gi~||^2 + |m|^2(1-||g||^2)
with g = Gi(:, i).  H2: J^2 = ||m||^2 - ||[m g~]_+||^2.  Hinf: two-block Nehari;
gamma-test via outer spectral factor w of gamma^2 - |m|^2 (1 - ||g||^2) and the
Hankel norm of the antistable part of w^{-1} m g~ (single antistable pole here).
"""
import numpy as np
from scipy.optimize import brentq

np.set_printoptions(precision=10, linewidth=150)

A = np.array([[-0.8, 0, 0], [0, -0.5, 0.6], [0, -0.6, -0.5]])
Bu = np.array([[1., 1], [1, 0], [0, 1]])
Bw = 0.25 * np.array([[0., 0], [0, 1], [1, 0]])
C = np.array([[0., 1, 1], [1, 1, 0]])
B = np.hstack([Bu, Bw])


def tf(Am, Bm, Cm, Dm, s):
    n = Am.shape[0]
    return Cm @ np.linalg.solve(s * np.eye(n) - Am, Bm) + Dm


def coinner_outer(A, B, C):
    """Go = C (sI-A)^{-1} L, Gi = Go^{-1} G (co-inner), for ker C one-dimensional."""
    n = np.linalg.svd(C)[2][-1]          # unit vector spanning ker C
    V = B @ B.T
    M = A @ np.outer(n, n) + np.outer(n, n) @ A.T
    # det(V + alpha M) = 0 ; V>0 so alpha = -1/eig(V^{-1/2} M V^{-1/2})
    Vh = np.linalg.cholesky(V)
    Mt = np.linalg.solve(Vh, np.linalg.solve(Vh, M).T).T
    ev = np.linalg.eigvalsh(Mt)
    cands = [-1 / e for e in ev if abs(e) > 1e-12]
    out = []
    for al in cands:
        Va = V + al * M
        w, U = np.linalg.eigh(Va)
        if w.min() < -1e-9 * w.max():
            continue
        idx = np.argsort(w)[::-1][:2]
        L = U[:, idx] * np.sqrt(w[idx])
        CL = C @ L
        Ai = A - L @ np.linalg.solve(CL, C @ A)
        Bi = L @ np.linalg.solve(CL, C @ B) - B
        Ci = -np.linalg.solve(CL, C @ A)
        Di = np.linalg.solve(CL, C @ B)
        p = n @ Ai @ n
        br = n @ Bi
        cr = Ci @ n
        out.append(dict(alpha=al, L=L, p=p, br=br, cr=cr, Di=Di))
    return out


def check_factor(f, A, B, C):
    L = f['L']
    errs = []
    for w in [0.0, 0.1, 1.0, 3.3, 10.0, 100.0]:
        s = 1j * w
        G = tf(A, B, C, 0 * C @ B, s)
        Go = tf(A, L, C, 0 * C @ L, s)
        Gi = f['Di'] + np.outer(f['cr'], f['br']) / (s - f['p'])
        errs.append(np.abs(Go @ Gi - G).max())
        errs.append(np.abs(Gi @ Gi.conj().T - np.eye(Gi.shape[0])).max())
    return max(errs)


def solve_scalar(mu, b, D, k, p, lb_hint=None):
    """m = mu/(s+b); g(s) = D + k/(s-p) (vectors), p<0.  Returns (J2, Jinf, LBinf)."""
    D = np.atleast_1d(D).astype(float)
    k = np.atleast_1d(k).astype(float)
    u = k - p * D
    gb = D + k / (b - p)
    J2 = np.sqrt(mu**2 * (1 - gb @ gb) / (2 * b))
    # pointwise LB: sup_w |m|^2 (1-|g|^2); x = w^2
    def d2(x):
        return mu**2 / (b**2 + x) * (1 - (u @ u + (D @ D) * x) / (p**2 + x))
    # maximize over x>=0 on a log grid then refine
    xs = np.concatenate([[0.0], np.logspace(-8, 10, 200001)])
    vals = d2(xs)
    j = np.argmax(vals)
    from scipy.optimize import minimize_scalar
    lo = xs[max(j - 1, 0)]; hi = xs[min(j + 1, len(xs) - 1)]
    if hi > lo:
        r = minimize_scalar(lambda x: -d2(x), bounds=(lo, hi), method='bounded',
                            options=dict(xatol=1e-14))
        best = max(vals[j], -r.fun)
    else:
        best = vals[j]
    LB = np.sqrt(max(best, 0.0))

    def h(gam):
        # numerator of gamma^2 - |m|^2(1-|g|^2) as a polynomial in x=-s^2
        c2 = gam**2
        c1 = gam**2 * (b**2 + p**2) - mu**2 * (1 - D @ D)
        c0 = gam**2 * b**2 * p**2 - mu**2 * (p**2 - u @ u)
        rho = np.roots([c2, c1, c0])
        z = -np.sqrt(-rho.astype(complex))      # LHP roots s=z, z^2=-rho
        z = np.where(z.real > 0, -z, z)
        return mu * np.linalg.norm(k) / (gam * abs(np.prod(p + z)))

    g_lo = LB * (1 + 1e-12) + 1e-300
    g_hi = 10.0 * (LB + mu / b)
    if h(g_lo) <= 1:
        Jinf = LB
    else:
        Jinf = brentq(lambda g: h(g) - 1, g_lo, g_hi, xtol=1e-15, rtol=1e-15, maxiter=500)
    return J2, Jinf, LB, h


if __name__ == '__main__':
    facs = coinner_outer(A, B, C)
    print("candidate factorizations:")
    for f in facs:
        print(f"  alpha={f['alpha']:.12g}  zero of Go (pole of Gi) p={f['p']:.12g}  check={check_factor(f, A, B, C):.2e}")
    f = [f for f in facs if f['p'] < 0][0]
    print("chosen p =", f['p'])
    res = {}
    for i in (0, 1):
        D = f['Di'][:, i]
        k = f['cr'] * f['br'][i]
        J2, Jinf, LB, h = solve_scalar(10.0, 10.0, D, k, f['p'])
        res[i] = (J2, Jinf, LB)
        print(f"residual {i+1}: H2 inf = {J2:.12g}   Hinf inf = {Jinf:.12g}   pointwise LB = {LB:.12g}")
    # sanity case (c): Gf=1/(s+1), Gw=1/(s+2), target [1/(s+3),0]
    # Go = sqrt2 (s+sqrt(5/2))/((s+1)(s+2)); Gi(:,1) = (s+2)/(sqrt2 (s+sqrt2.5))
    r = np.sqrt(2.5)
    D = np.array([1 / np.sqrt(2)]); k = np.array([(2 - r) / np.sqrt(2)]); p = -r
    J2, Jinf, LB, h = solve_scalar(1.0, 3.0, D, k, p)
    print(f"case (c): H2 inf = {J2:.12g} (closed form {np.sqrt(1/6 - 25/(12*(3+r)**2)):.12g})   Hinf inf = {Jinf:.12g}   LB = {LB:.12g}")
