#!/usr/bin/env python3
"""Reference least orders of scalar residual generators, by exact rational arithmetic.

Run:   python3 scripts/least_order_reference.py --out compiler/tests/fixtures/least_order_reference.json
       (about 20 s; this is how the committed fixture was produced, Python 3.11, numpy 2.4)
       Options: --validate-only (validations only), --cases N (default 300), --seed S,
       --crosscheck (re-derives every row two more ways and checks every feasible row's filter
       symbolically with sympy; about 5 min; passed for the committed fixture).
Needs: numpy (only for the seeded generator) and, for --crosscheck, sympy; the oracle itself is
       the standard library (fractions.Fraction).  Both were already installed; nothing was
       pip-installed.  Deterministic: fixed seeds, re-running reproduces the file byte for byte.

What it computes.  Plant y = G_u u + G_d d + G_f f, G(s) = C (sE - A)^{-1} B + D (E = I when the
JSON has "E": null), input columns ordered u (mu), d (md), f (mf).  For a requested signature row S
(0/1 over the faults) let M_S = [G_u G_d G_f0; I 0 0] ((p+mu) x (mu+md+#{S_j=0})), the faults with
S_j = 0 being decoupled like disturbances.  For k = 0, 1, ... the space
    S_k = { polynomial rows N of degree <= k : N(s) M_S(s) = 0 }
is computed exactly: unknowns are the coefficients N_0..N_k, and the conditions
sum_i s_j^i N_i M_S(s_j) = 0 are imposed at J = k + n + 2 distinct rational points s_j that are not
roots of det(s_j E - A) (M_S(s_j) by an exact rational solve).  N M_S is a rational matrix with
denominator det(sE - A) (degree <= n) and numerator degree <= k + n, so vanishing at more than
k + n points means vanishing identically: S_k is obtained exactly (not generically).
Per row the JSON gives
  * q           = (p + mu) - normal rank of M_S  (rank = max over 4 rational points; the loop
                  below checks that exactly q minimal indices are found, by k <= n),
  * degrees     = left minimal indices of M_S, read off dim S_k = sum_{eps_i <= k} (k - eps_i + 1),
  * least_order = least k such that every fault with S_j = 1 is detected by some N in S_k, i.e.
                  N(s) [G_fj(s); 0] is not identically zero (again tested exactly at > k + n
                  points; since S_k is a vector space a generic element then detects all of them);
                  null when no k works (checked up to the largest minimal index, beyond which
                  nothing new appears), and null when q = 0.
  * least_order_joint (extra key, informative): the least k for a polynomial row [N R] of degree
                  <= k with N M_S = 0 and R = N [G_f1; 0] (the detected faults' internal form),
                  i.e. the least McMillan degree of the pair [Q R_f] = [N R]/phi realized with a
                  common state (Varga's convention, where R_f must be stable as well).  It differs
                  from least_order only when the detected faults excite poles that N does not
                  cancel.  degrees_joint = the left minimal indices of [M_S G_f1e; 0 -I].
Matrices are written as lists of rows of floats; all entries are dyadic rationals (denominators
1, 2, 4, ... after unimodular transformations), so the floats are exact and the Rust side sees
exactly the system the oracle solved.  Keys n, m, p are added so that empty shapes are unambiguous
(n = 0: "A" = [], "B" = [], "C" = p empty rows).

Validations run before generating (the script aborts if one fails):
  (1) Varga CASE 3 (book Ex. 5.4): rows [0 1], [1 0], [1 1] -> least orders null, null, 1;
  (2) Niemann 1998 (CASE 13): rows [1 0], [0 1], [1 1] -> [1, 1, 1], q = [3, 3, 4] (its decimal
      data are taken as exact rationals, e.g. Fraction('0.0782'));
  (3) Yuan et al. (FaultDetectionTools test, 8 faults): all 255 rows; exactly 18 feasible, each
      with least order <= 2;
  plus Xiong & Saif (CASE 14: least orders [1, 2, 1], q = [1, 1, 2]), Ex. 5.2 (CASE 1: only [0 1]
  achievable) and the triplex sensor example (CASE 6: 4 achievable rows, all static).
"""

import argparse
import json
import sys
import time
from fractions import Fraction as Fr

import numpy as np

# ----------------------------------------------------------------------------------------------
# exact linear algebra over Q


def rref(rows, ncols):
    """Reduced row echelon form of a list of Fraction rows; returns (rows, pivot columns)."""
    m = [list(r) for r in rows]
    piv = []
    r = 0
    nr = len(m)
    for c in range(ncols):
        if r == nr:
            break
        p = None
        for i in range(r, nr):
            if m[i][c] != 0:
                p = i
                break
        if p is None:
            continue
        m[r], m[p] = m[p], m[r]
        pr = m[r]
        inv = 1 / pr[c]
        if inv != 1:
            pr = [x * inv for x in pr]
            m[r] = pr
        nz = [j for j in range(c, ncols) if pr[j] != 0]
        for i in range(nr):
            if i != r:
                f = m[i][c]
                if f != 0:
                    mi = m[i]
                    for j in nz:
                        mi[j] -= f * pr[j]
        piv.append(c)
        r += 1
    return m[:r], piv


def rank(rows, ncols):
    return len(rref(rows, ncols)[1])


def nullspace(rows, ncols):
    """Basis of {x : rows x = 0}."""
    if not rows:
        return [[Fr(int(i == j)) for i in range(ncols)] for j in range(ncols)]
    red, piv = rref(rows, ncols)
    free = [c for c in range(ncols) if c not in set(piv)]
    basis = []
    for fcol in free:
        x = [Fr(0)] * ncols
        x[fcol] = Fr(1)
        for i, pc in enumerate(piv):
            x[pc] = -red[i][fcol]
        basis.append(x)
    return basis


def solve(a, b):
    """Solve a x = b exactly (a square nonsingular, b a matrix given as list of rows)."""
    n = len(a)
    m = len(b[0]) if b else 0
    aug = [list(a[i]) + list(b[i]) for i in range(n)]
    red, piv = rref(aug, n + m)
    assert piv[:n] == list(range(n)) and len(piv) == n, "singular solve"
    return [row[n:] for row in red]


def det(a):
    n = len(a)
    if n == 0:
        return Fr(1)
    m = [list(r) for r in a]
    d = Fr(1)
    for c in range(n):
        p = next((i for i in range(c, n) if m[i][c] != 0), None)
        if p is None:
            return Fr(0)
        if p != c:
            m[c], m[p] = m[p], m[c]
            d = -d
        d *= m[c][c]
        for i in range(c + 1, n):
            f = m[i][c] / m[c][c]
            if f != 0:
                for j in range(c, n):
                    m[i][j] -= f * m[c][j]
    return d


def matmul(a, b):
    if not a:
        return []
    k = len(b)
    m = len(b[0]) if b else 0
    return [[sum((a[i][t] * b[t][j] for t in range(k)), Fr(0)) for j in range(m)] for i in range(len(a))]


# ----------------------------------------------------------------------------------------------
# the plant


class Plant:
    def __init__(self, A, B, C, D, E, mu, md, mf, name=""):
        self.A, self.B, self.C, self.D, self.E = A, B, C, D, E
        self.n = len(A)
        self.p = len(C)
        self.m = mu + md + mf
        self.mu, self.md, self.mf = mu, md, mf
        self.name = name
        assert len(D) == self.p and all(len(r) == self.m for r in D)
        assert len(B) == self.n and all(len(r) == self.m for r in B)
        self._cache = {}
        self._pts = []
        cand = []
        for j in range(1, 200):  # distinct small rationals, alternating in sign
            cand.append(Fr(j, 2))
            cand.append(Fr(-j, 3))
        self._cand = iter(cand)

    def G(self, s):
        if s not in self._cache:
            n = self.n
            if n == 0:
                g = [list(r) for r in self.D]
            else:
                E = self.E if self.E is not None else [[Fr(int(i == j)) for j in range(n)] for i in range(n)]
                pen = [[s * E[i][j] - self.A[i][j] for j in range(n)] for i in range(n)]
                x = solve(pen, self.B)
                cx = matmul(self.C, x)
                g = [[cx[i][j] + self.D[i][j] for j in range(self.m)] for i in range(self.p)]
            self._cache[s] = g
        return self._cache[s]

    def points(self, J):
        """J distinct rational points that are not poles (det(sE - A) != 0)."""
        while len(self._pts) < J:
            s = next(self._cand)
            n = self.n
            if n:
                E = self.E if self.E is not None else [[Fr(int(i == j)) for j in range(n)] for i in range(n)]
                if det([[s * E[i][j] - self.A[i][j] for j in range(n)] for i in range(n)]) == 0:
                    continue
            self._pts.append(s)
        return self._pts[:J]


def analyse_row(P, row, joint=False):
    """q, left minimal indices and least order for one signature row (see module docstring)."""
    p, mu, md, n = P.p, P.mu, P.md, P.n
    pu = p + mu
    dec_f = [mu + md + j for j in range(P.mf) if row[j] == 0]
    det_f = [mu + md + j for j in range(P.mf) if row[j] == 1]
    dec = list(range(mu + md)) + dec_f
    nd = len(det_f) if joint else 0
    width = pu + nd  # coefficient length of [N R]

    def MS(s):
        g = P.G(s)
        return [[g[r][c] for c in dec] for r in range(p)] + [
            [Fr(int(c == i)) for c in dec] for i in range(mu)]

    def Gfe(s):
        g = P.G(s)
        return [[g[r][c] for c in det_f] for r in range(p)] + [[Fr(0)] * len(det_f) for _ in range(mu)]

    nrank = max(rank(MS(s), len(dec)) for s in P.points(4)) if dec else 0
    q = pu - nrank
    if q == 0:
        return {"q": 0, "degrees": [], "least_order": None}
    dims = []
    counts = []  # counts[k] = number of minimal indices <= k
    least = None
    k = 0
    while True:
        J = k + n + 2
        pts = P.points(J)
        nunk = (k + 1) * width
        eqs = []
        for s in pts:
            ms = MS(s)
            pw = [s ** i for i in range(k + 1)]
            for c in range(len(dec)):
                eqs.append([pw[i] * ms[r][c] for i in range(k + 1) for r in range(pu)] + [Fr(0)] * ((k + 1) * nd) if nd else
                           [pw[i] * ms[r][c] for i in range(k + 1) for r in range(pu)])
            if nd:
                gf = Gfe(s)
                for c in range(nd):
                    # sum_i s^i (N_i Gfe[:, c] - R_i[c]) = 0
                    e = [pw[i] * gf[r][c] for i in range(k + 1) for r in range(pu)]
                    e += [(-pw[i] if cc == c else Fr(0)) for i in range(k + 1) for cc in range(nd)]
                    eqs.append(e)
        # reorder unknowns: the first (k+1)*pu are N_i (i-major), then (k+1)*nd for R_i
        basis = nullspace(eqs, nunk)
        dim = len(basis)
        dims.append(dim)
        counts.append(dim - (dims[-2] if k > 0 else 0))
        if least is None and dim > 0:
            ok = True
            for fcol_i, fcol in enumerate(det_f):
                seen = False
                if nd:
                    off = (k + 1) * pu
                    seen = any(b[off + i * nd + fcol_i] != 0 for b in basis for i in range(k + 1))
                else:
                    for s in pts:
                        gf = P.G(s)
                        v = [gf[r][fcol] for r in range(p)] + [Fr(0)] * mu
                        pw = [s ** i for i in range(k + 1)]
                        for b in basis:
                            val = sum((pw[i] * b[i * pu + r] * v[r] for i in range(k + 1) for r in range(p)), Fr(0))
                            if val != 0:
                                seen = True
                                break
                        if seen:
                            break
                if not seen:
                    ok = False
                    break
            if ok:
                least = k
        if counts[-1] == q and (least is not None or True):
            break
        assert k <= n, f"{P.name}: minimal indices not all found by k = n ({counts}, q = {q})"
        k += 1
    degrees = []
    prev = 0
    for kk, c in enumerate(counts):
        degrees += [kk] * (c - prev)
        prev = c
    assert len(degrees) == q
    assert sum(degrees) <= n, f"{P.name}: sum of minimal indices {degrees} exceeds n = {n}"
    return {"q": q, "degrees": degrees, "least_order": least}


def analyse(P, rows):
    out = []
    for row in rows:
        a = analyse_row(P, row)
        b = analyse_row(P, row, joint=True)
        assert a["q"] == b["q"]
        if a["least_order"] is None:
            assert b["least_order"] is None
        else:
            assert b["least_order"] is not None and b["least_order"] >= a["least_order"]
        out.append({"row": list(row), "q": a["q"], "degrees": a["degrees"], "least_order": a["least_order"],
                    "least_order_joint": b["least_order"], "degrees_joint": b["degrees"]})
    return out


# ----------------------------------------------------------------------------------------------
# validations


def F(x):
    return Fr(x) if not isinstance(x, str) else Fr(x)


def mat(rows):
    return [[F(x) for x in r] for r in rows]


def hcat(*ms):
    return [sum((list(m[i]) for m in ms), []) for i in range(len(ms[0]))]


def zeros(r, c):
    return [[Fr(0)] * c for _ in range(r)]


def ident(n):
    return [[Fr(int(i == j)) for j in range(n)] for i in range(n)]


def lo(res):
    return [r["least_order"] for r in res]


def validate(verbose=True):
    log = []
    # (1) Varga CASE 3
    A = mat([[2, 0, 0], [0, 3, 0], [0, 0, -2]])
    B = hcat(mat([[3], [5], [0]]), mat([[0], [0], [-3]]), mat([[3, 0], [5, 0], [0, 0]]))
    C = mat([[1, 0, 1], [0, 1, 0]])
    D = hcat(mat([[1], [1]]), mat([[1], [0]]), mat([[1, 0], [1, 1]]))
    P = Plant(A, B, C, D, None, 1, 1, 2, "varga-case3")
    res = analyse(P, [[0, 1], [1, 0], [1, 1]])
    assert lo(res) == [None, None, 1], res
    log.append(f"Varga CASE 3 rows [0 1],[1 0],[1 1]: least orders {lo(res)}, q {[r['q'] for r in res]}, "
               f"joint {[r['least_order_joint'] for r in res]}")

    # (2) Niemann 1998 (CASE 13), decimal data as exact rationals
    A = [[1000 * Fr(x) for x in r] for r in [
        ["-0.0782", "0.2939", "0.0220", "0.0208", "-0.0291"],
        ["0.0077", "-0.0278", "0.0015", "-0.0015", "0.0026"],
        ["-1.3251", "5.32608", "-0.5263", "0.2214", "-0.4777"],
        ["1.0809", "-4.4452", "0.3770", "-0.4631", "0.4032"],
        ["2.1532", "-8.6386", "0.7811", "-0.5745", "0.7816"]]]
    Bd = [[1000 * Fr(x)] for x in ["0.0443", "-0.0042", "0.7910", "-0.6598", "-1.2881"]]
    Bu = [[Fr(x) for x in r] for r in [["-0.007197", "0.003005"], ["0.003473", "0.000284"],
                                       ["1.218502", "-0.032866"], ["1.322502", "0.020147"],
                                       ["-0.082265", "0.024388"]]]
    P = Plant(A, hcat(Bu, Bd, Bu), ident(5), zeros(5, 5), None, 2, 1, 2, "niemann")
    res = analyse(P, [[1, 0], [0, 1], [1, 1]])
    assert lo(res) == [1, 1, 1] and [r["q"] for r in res] == [3, 3, 4], res
    log.append(f"Niemann CASE 13 rows [1 0],[0 1],[1 1]: least orders {lo(res)}, q {[r['q'] for r in res]}, "
               f"degrees {[r['degrees'] for r in res]}")

    # Xiong & Saif (CASE 14)
    A = [[Fr(x) for x in r] for r in [["-9.9477", "-0.7476", "0.2632", "-5.0337"],
                                      ["52.1659", "2.7452", "5.5532", "-24.4221"],
                                      ["26.0922", "2.6361", "-4.1975", "-19.2774"],
                                      ["0", "0", "1", "0"]]]
    Bu = [[Fr(x) for x in r] for r in [["0.4422", "0.1761"], ["3.5446", "-7.5922"], ["-5.52", "4.49"], ["0", "0"]]]
    Bd = mat([[0, 0], [0, 1], [1, 0], [0, 0]])
    Bf = [[Bu[i][0], Fr(0)] for i in range(4)]
    C = mat([[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 1, 1, 1]])
    D = hcat(zeros(4, 4), mat([[0, 0], [0, 0], [0, 1], [0, 0]]))
    P = Plant(A, hcat(Bu, Bd, Bf), C, D, None, 2, 2, 2, "xiong-saif")
    res = analyse(P, [[0, 1], [1, 0], [1, 1]])
    assert lo(res) == [1, 2, 1] and [r["q"] for r in res] == [1, 1, 2], res
    log.append(f"Xiong-Saif CASE 14 rows [0 1],[1 0],[1 1]: least orders {lo(res)}, q {[r['q'] for r in res]}")

    # Ex 5.2 (CASE 1): only [0 1] achievable
    P = Plant(mat([[-2, 0], [0, -3]]), hcat(mat([[-1], [-1]]), mat([[1], [0]]), mat([[-1, 0], [0, 0]])),
              ident(2), hcat(mat([[1], [1]]), mat([[0], [0]]), ident(2)), None, 1, 1, 2, "ex5.2")
    res = analyse(P, [[0, 1], [1, 0], [1, 1]])
    assert lo(res) == [1, None, None], res
    log.append(f"Ex 5.2 CASE 1 rows [0 1],[1 0],[1 1]: least orders {lo(res)}")

    # triplex (CASE 6)
    P = Plant(mat([[-1, 0], [0, -2]]), hcat(mat([[1], [0]]), mat([[0], [1]]), zeros(2, 3)),
              mat([[1, 1]] * 3), hcat(zeros(3, 2), ident(3)), None, 1, 1, 3, "triplex")
    rows = [[(k >> (2 - j)) & 1 for j in range(3)] for k in range(1, 8)]
    res = analyse(P, rows)
    feas = [r["row"] for r in res if r["least_order"] is not None]
    assert sorted(feas) == sorted([[0, 1, 1], [1, 0, 1], [1, 1, 0], [1, 1, 1]]), res
    assert all(r["least_order"] == 0 for r in res if r["least_order"] is not None)
    log.append(f"triplex CASE 6: feasible rows {feas}, all static")

    # (3) Yuan et al.
    A = mat([[-1, 1, 0, 0], [1, -2, 1, 0], [0, 1, -2, 1], [0, 0, 1, -2]])
    Bu = mat([[1], [0], [0], [0]])
    Bf = mat([[1, 0, 0, 0, 1, 0, 0, 0], [0, 1, 0, 0, -1, 1, 0, 0], [0, 0, 1, 0, 0, -1, 1, 0],
              [0, 0, 0, 1, 0, 0, -1, 1]])
    C = mat([[1, 0, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]])
    P = Plant(A, hcat(Bu, Bf), C, zeros(3, 9), None, 1, 0, 8, "yuan")
    rows = [[(k >> (7 - j)) & 1 for j in range(8)] for k in range(1, 256)]
    res = analyse(P, rows)
    feas = [r for r in res if r["least_order"] is not None]
    dist = {}
    for r in feas:
        dist[r["least_order"]] = dist.get(r["least_order"], 0) + 1
    jd = {}
    for r in feas:
        jd[r["least_order_joint"]] = jd.get(r["least_order_joint"], 0) + 1
    assert len(feas) == 18 and all(r["least_order"] <= 2 for r in feas), (len(feas), dist)
    log.append(f"Yuan: {len(feas)} of 255 rows feasible, least-order distribution {dict(sorted(dist.items()))}, "
               f"joint {dict(sorted(jd.items()))}; feasible rows: "
               + " ".join("".join(map(str, r["row"])) + f":{r['least_order']}" for r in feas))
    if verbose:
        for line in log:
            print(line, file=sys.stderr)
    return log


# ----------------------------------------------------------------------------------------------
# random systems


def dy(rng, lo=-4, hi=4, dens=(1, 2, 4)):
    return Fr(int(rng.integers(lo, hi + 1)), int(rng.choice(dens)))


def rmat(rng, r, c, density=0.7):
    return [[dy(rng) if rng.random() < density else Fr(0) for _ in range(c)] for _ in range(r)]


def unimodular(rng, n, ops):
    """Integer matrix with det 1 (product of a few elementary operations) and its inverse."""
    T = ident(n)
    Ti = ident(n)
    for _ in range(ops):
        if n < 2:
            break
        i, j = rng.choice(n, 2, replace=False)
        a = int(rng.choice([-1, 1]))
        # T <- T (I + a e_i e_j^T): column j += a * column i ; Ti <- (I - a e_i e_j^T) Ti: row i -= a row j
        for r in range(n):
            T[r][j] += a * T[r][i]
        for c in range(n):
            Ti[i][c] -= a * Ti[j][c]
    return T, Ti


def gen_case(idx, seed):
    rng = np.random.default_rng([seed, idx])
    feats = []
    n = int(rng.choice(9, p=[0.08, 0.12, 0.16, 0.16, 0.14, 0.12, 0.10, 0.07, 0.05]))
    mu = int(rng.integers(0, 3))
    md = int(rng.choice(3, p=[0.25, 0.4, 0.35]))
    # more outputs than disturbances most of the time (else most rows are infeasible), but not
    # many more (else most least orders are 0)
    u = rng.random()
    if u < 0.5:
        p = min(5, md + int(rng.integers(1, 3)))
    elif u < 0.8:
        p = int(rng.integers(md + 1, 6))
    else:
        p = int(rng.integers(1, 6))
    mf = int(rng.integers(1, 5))
    m = mu + md + mf
    descriptor = n >= 2 and rng.random() < 0.2
    n2 = int(rng.integers(1, min(2, n - 1) + 1)) if descriptor else 0
    n1 = n - n2
    # dynamic part (n1 states) in a Kalman-like block form before hiding it: block 1 ordinary,
    # block 2 unobservable (feeds neither blocks 1, 3 nor y), block 3 uncontrollable from the
    # chosen input columns (fed by neither blocks 1, 2 nor those inputs)
    struct = str(rng.choice(["generic", "uncontrollable", "unobservable", "both"], p=[0.4, 0.2, 0.2, 0.2]))
    if n1 < 2 or (struct == "both" and n1 < 3):
        struct = "generic" if n1 < 2 else str(rng.choice(["uncontrollable", "unobservable"]))
    blk = [1] * n1
    if struct != "generic":
        sizes = {"uncontrollable": (3,), "unobservable": (2,), "both": (2, 3)}[struct]
        nspecial = int(rng.integers(len(sizes), n1))  # keep at least one ordinary state
        tail = [sizes[i % len(sizes)] for i in range(nspecial)]
        blk = [1] * (n1 - nspecial) + sorted(tail)
        feats += {"uncontrollable": ["uncontrollable"], "unobservable": ["unobservable"],
                  "both": ["uncontrollable", "unobservable"]}[struct]
    A11 = rmat(rng, n1, n1, 0.6)
    for i in range(n1):
        for j in range(n1):
            if (blk[i] == 3 and blk[j] != 3) or (blk[i] != 2 and blk[j] == 2):
                A11[i][j] = Fr(0)
    if n1 >= 1 and rng.random() < 0.3:
        i = int(rng.integers(0, n1))  # integrator: a zero row gives a zero eigenvalue
        A11[i] = [Fr(0)] * n1
        feats.append("integrator")
    B1 = rmat(rng, n1, m, 0.6)
    C1 = rmat(rng, p, n1, 0.7)
    unc_cols = [j for j in range(m) if j < mu + md or rng.random() < 0.5]
    for i in range(n1):
        if blk[i] == 3:
            for j in unc_cols:
                B1[i][j] = Fr(0)
        if blk[i] == 2:
            for r in range(p):
                C1[r][i] = Fr(0)
    D = [[Fr(0)] * m for _ in range(p)]
    if rng.random() < 0.35:
        for i in range(p):
            for j in range(mu + md):
                if rng.random() < 0.5:
                    D[i][j] = dy(rng)
        feats.append("feedthrough")
    if descriptor:
        while True:
            A22 = rmat(rng, n2, n2, 0.8)
            if det(A22) != 0:
                break
        A12 = rmat(rng, n1, n2, 0.5)
        A21 = rmat(rng, n2, n1, 0.5)
        B2 = rmat(rng, n2, m, 0.5)
        C2 = rmat(rng, p, n2, 0.5)
        A = [A11[i] + A12[i] for i in range(n1)] + [A21[i] + A22[i] for i in range(n2)]
        B = B1 + B2
        C = [C1[i] + C2[i] for i in range(p)]
        E = [[Fr(int(i == j and i < n1)) for j in range(n)] for i in range(n)]
        feats.append("descriptor")
    else:
        A, B, C, E = A11, B1, C1, None
    # fault columns: random (default), sensor, actuator (copy of a control), copy of a disturbance
    for jf in range(mf):
        col = mu + md + jf
        kind = str(rng.choice(["random", "sensor", "actuator", "disturbance"], p=[0.45, 0.25, 0.2, 0.1]))
        if (kind == "actuator" and mu == 0) or (kind == "disturbance" and md == 0):
            kind = "random"
        if kind == "sensor":
            k = int(rng.integers(0, p))
            for i in range(n):
                B[i][col] = Fr(0)
            for i in range(p):
                D[i][col] = Fr(int(i == k))
            feats.append("sensor-fault")
        elif kind in ("actuator", "disturbance"):
            src = int(rng.integers(0, mu)) if kind == "actuator" else mu + int(rng.integers(0, md))
            for i in range(n):
                B[i][col] = B[i][src]
            for i in range(p):
                D[i][col] = D[i][src]
            feats.append(kind + "-fault")
        elif rng.random() < 0.3:
            for i in range(p):
                D[i][col] = dy(rng) if rng.random() < 0.5 else Fr(0)
            feats.append("fault-feedthrough")
    # hide the structure: x = T z (standard), or S (sE - A) T (descriptor), S, T unimodular;
    # B columns transform alike, so copied fault columns stay copies
    if n >= 2 and rng.random() < 0.6:
        T, Ti = unimodular(rng, n, int(rng.integers(1, 4)))
        if E is None:
            A = matmul(matmul(Ti, A), T)
            B = matmul(Ti, B)
            C = matmul(C, T)
        else:
            S, _ = unimodular(rng, n, int(rng.integers(1, 4)))
            A = matmul(matmul(S, A), T)
            E = matmul(matmul(S, E), T)
            B = matmul(S, B)
            C = matmul(C, T)
        feats.append("transformed")
    if n == 0:
        feats.append("static")
    P = Plant(A, B, C, D, E, mu, md, mf, f"rand-{idx + 1:04d}")
    # a fault with a zero transfer function (sparse B, hidden modes) is kept only sometimes;
    # otherwise it gets a feedthrough entry (G_fj is zero iff it vanishes at n + 1 non-poles)
    pts = P.points(n + 1)
    for jf in range(mf):
        col = mu + md + jf
        if all(P.G(s)[i][col] == 0 for s in pts for i in range(p)):
            if rng.random() < 0.85:
                D[int(rng.integers(0, p))][col] = Fr(int(rng.choice([-2, -1, 1, 2])), int(rng.choice([1, 2])))
                feats.append("fault-feedthrough")
            else:
                feats.append("zero-fault")
    P = Plant(A, B, C, D, E, mu, md, mf, f"rand-{idx + 1:04d}")
    allrows = [[(k >> (mf - 1 - j)) & 1 for j in range(mf)] for k in range(1, 2 ** mf)]
    nrows = min(int(rng.integers(1, 5)), len(allrows))
    # rows with more ones are likelier (each row weighted by 2 ** popcount)
    w = np.array([2.0 ** sum(r) for r in allrows])
    pick = sorted(int(x) for x in rng.choice(len(allrows), nrows, replace=False, p=w / w.sum()))
    return P, [allrows[i] for i in pick], sorted(set(feats))


checked = [0, 0]


def crosscheck(P, res, rng):
    """Independent checks of one case's results (run with --crosscheck; needs sympy):
    (a) q, the minimal indices and the least order are recomputed on a different point set;
    (b) for each feasible row a random element N of S_least is checked symbolically (sympy
        polynomials, det(sE - A) G(s) = C adj(sE - A) B + D det(sE - A)): N M_S == 0 and N [G_fj; 0] != 0 for
        every required fault;
    (c) q, the minimal indices and the least order are recomputed from the polynomial coefficients
        of det(sE - A) [G(s); I 0] (coefficient matching, all k up to n, no sample points)."""
    import sympy as sp
    s = sp.Symbol("s")
    n, p, mu, md = P.n, P.p, P.mu, P.md
    # (a) other points
    Q = Plant(P.A, P.B, P.C, P.D, P.E, P.mu, P.md, P.mf, P.name)
    Q._cand = iter([Fr(7, 5) + Fr(j, 7) for j in range(400)])
    for r in res:
        a = analyse_row(Q, r["row"])
        assert (a["q"], a["degrees"], a["least_order"]) == (r["q"], r["degrees"], r["least_order"]), (P.name, r, a)
    # G = Gnum / dlt with polynomial Gnum = C adj(sE - A) B + D dlt, dlt = det(sE - A)
    if n:
        Em = sp.Matrix(P.E) if P.E is not None else sp.eye(n)
        pen = s * Em - sp.Matrix(P.A)
        dlt = sp.expand(pen.det(method="berkowitz"))
        adj = pen.adjugate(method="berkowitz").applyfunc(sp.expand)
        G = (sp.Matrix(P.C) * adj * sp.Matrix(P.B) + sp.Matrix(P.D) * dlt).applyfunc(sp.expand)
    else:
        dlt = sp.Integer(1)
        G = sp.Matrix(P.D)
    assert dlt != 0
    # (c) every row again by coefficient matching instead of point evaluation: with
    # Ge = dlt * [G; I 0], N M_S = 0 iff the coefficients of N(s) Ge(s)[:, dec] all vanish
    Ge = G.col_join(sp.eye(mu, P.m) * dlt if mu else sp.zeros(0, P.m))
    pu = p + mu
    coeffs = [[[Fr(int(cf.p), int(cf.q)) for cf in reversed(sp.Poly(Ge[i, j], s).all_coeffs())]
               for j in range(P.m)] for i in range(pu)]
    for r in res:
        row = r["row"]
        dec = list(range(mu + md)) + [mu + md + j for j in range(P.mf) if row[j] == 0]
        det_f = [mu + md + j for j in range(P.mf) if row[j] == 1]
        dims, least = [], None
        for K in range(n + 1):
            nunk = (K + 1) * pu
            top = K + max([len(coeffs[i][c]) for i in range(pu) for c in range(P.m)] + [1])
            eqs = []
            for c in dec:
                for t in range(top):
                    e = [Fr(0)] * nunk
                    for i in range(K + 1):
                        for rr in range(pu):
                            cl = coeffs[rr][c]
                            if 0 <= t - i < len(cl):
                                e[i * pu + rr] = cl[t - i]
                    eqs.append(e)
            basis = nullspace(eqs, nunk)
            dims.append(len(basis))
            if least is None and basis and all(
                    any(sum((b[i * pu + rr] * coeffs[rr][c][t - i] for i in range(K + 1) for rr in range(pu)
                             if 0 <= t - i < len(coeffs[rr][c])), Fr(0)) != 0 for b in basis for t in range(top))
                    for c in det_f):
                least = K
        cnt = [dims[K] - (dims[K - 1] if K else 0) for K in range(n + 1)]
        degs = []
        for K in range(n + 1):
            degs += [K] * (cnt[K] - (cnt[K - 1] if K else 0))
        if not degs:
            least = None
        assert (len(degs), degs, least) == (r["q"], r["degrees"], r["least_order"]), (P.name, r, degs, least)
        checked[1] += 1
    for r in res:
        k = r["least_order"]
        if k is None:
            continue
        row = r["row"]
        dec = list(range(mu + md)) + [mu + md + j for j in range(P.mf) if row[j] == 0]
        det_f = [mu + md + j for j in range(P.mf) if row[j] == 1]
        pu = p + mu
        # basis of S_k by the oracle, then a random integer combination
        J = k + n + 2
        pts = P.points(J)
        eqs = []
        for t in pts:
            g = P.G(t)
            ms = [[g[i][c] for c in dec] for i in range(p)] + [[Fr(int(c == i)) for c in dec] for i in range(mu)]
            for c in range(len(dec)):
                eqs.append([t ** i * ms[rr][c] for i in range(k + 1) for rr in range(pu)])
        basis = nullspace(eqs, (k + 1) * pu)
        # (large coefficients: with small ones a combination misses a fault too often)
        coef = [int(x) for x in rng.integers(-10 ** 9, 10 ** 9, size=len(basis))]
        x = [sum((cf * b[j] for cf, b in zip(coef, basis)), Fr(0)) for j in range((k + 1) * pu)]
        N = sp.Matrix([[sum(sp.Rational(x[i * pu + rr].numerator, x[i * pu + rr].denominator) * s ** i
                             for i in range(k + 1)) for rr in range(pu)]])
        Ge = G.col_join(sp.eye(mu, P.m) * dlt if mu else sp.zeros(0, P.m))  # = dlt * [G; I 0]
        for c in dec:
            assert sp.expand((N * Ge[:, c])[0]) == 0, (P.name, row, "not decoupled")
        for c in det_f:
            assert sp.expand((N * Ge[:, c])[0]) != 0, (P.name, row, "fault not detected")
        checked[0] += 1


def tofloat(M, r, c):
    out = []
    for i in range(r):
        row = []
        for j in range(c):
            x = M[i][j]
            f = float(x)
            assert Fr(f) == x, f"entry {x} is not exactly representable"
            row.append(f)
        out.append(row)
    return out


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", default="compiler/tests/fixtures/least_order_reference.json")
    ap.add_argument("--cases", type=int, default=300)
    ap.add_argument("--seed", type=int, default=20260517)
    ap.add_argument("--validate-only", action="store_true")
    ap.add_argument("--crosscheck", action="store_true", help="also run crosscheck() on every case (sympy)")
    args = ap.parse_args()
    t0 = time.time()
    vlog = validate()
    print(f"validations passed ({time.time() - t0:.1f} s)", file=sys.stderr)
    if args.validate_only:
        return
    cases = []
    for idx in range(args.cases):
        P, rows, feats = gen_case(idx, args.seed)
        res = analyse(P, rows)
        if args.crosscheck:
            crosscheck(P, res, np.random.default_rng([args.seed, idx, 1]))
        n, p, m = P.n, P.p, P.m
        cases.append({
            "name": P.name, "features": feats, "n": n, "p": p, "m": m,
            "A": tofloat(P.A, n, n), "B": tofloat(P.B, n, m), "C": tofloat(P.C, p, n),
            "D": tofloat(P.D, p, m), "E": None if P.E is None else tofloat(P.E, n, n),
            "mu": P.mu, "md": P.md, "mf": P.mf, "rows": res})
        if (idx + 1) % 25 == 0:
            print(f"{idx + 1} cases ({time.time() - t0:.1f} s)", file=sys.stderr)
    gen = (f"scripts/least_order_reference.py --seed {args.seed} --cases {args.cases}: exact rational "
           "polynomial left-nullspace oracle (see the script's docstring)")
    with open(args.out, "w") as fh:
        json.dump({"generator": gen, "validations": vlog, "cases": cases}, fh, indent=1)
        fh.write("\n")
    rows = [r for c in cases for r in c["rows"]]
    dist = {}
    for r in rows:
        key = "null" if r["least_order"] is None else r["least_order"]
        dist[key] = dist.get(key, 0) + 1
    diff = sum(1 for r in rows if r["least_order"] != r["least_order_joint"])
    if args.crosscheck:
        print(f"crosscheck passed: all rows recomputed on other points, {checked[1]} rows recomputed by "
              f"coefficient matching, {checked[0]} feasible rows' filters verified symbolically", file=sys.stderr)
    print(f"{len(cases)} cases, {len(rows)} rows, least orders {dist}, joint differs in {diff} rows, "
          f"{time.time() - t0:.1f} s", file=sys.stderr)


if __name__ == "__main__":
    main()
