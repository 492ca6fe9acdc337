#!/usr/bin/env python3
"""Independent oracle: left minimal indices and least order of FDI rows of
benches/models/random32_8faults.ema (or any `linear` block given with --model), by exact linear
algebra over Z_p (two primes, different evaluation points each; every decimal literal of the
model taken as an exact rational).

The definitions are those of scripts/least_order_reference.py (polynomial rows N of degree <= k
with N M_S = 0, imposed at k + n + 2 points; least order the first k at which every fault of the
row is detected), with ranks over Z_p instead of Q: too slow in Fractions at n = 32, exact but for
a negligible probability per prime (an error can only lower a rank), and the two primes must agree.
Written by an independent checker, without fdic's code.

Run: python3 scripts/least_order_modular.py > compiler/tests/fixtures/random32_oracle.json
     (about 20 s; numpy for the vectorized modular arithmetic)
     python3 scripts/least_order_modular.py --model benches/models/flight22.ema --mu 22 --md 3 \
         --strong-dc --signatures 11000000,00110000 > compiler/tests/fixtures/flight22_oracle.json

--strong-dc adds strong detection at s = 0 for faults whose columns are copies of control
columns (actuator faults): there R_fj = Q_y G_uj = -Q_uj, so R_fj(0) is the value at 0 of the
u_j entry of N (the coefficient N_0), finite whatever poles G has at 0; a row is strongly met
when some element of degree k has every such entry nonzero at 0 (a generic element: each fault
alone cuts the space).
"""
import json
import re
import sys
import time
from fractions import Fraction as Fr

import numpy as np

import os

MODEL = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "benches", "models",
                     "random32_8faults.ema")

# ------------------------------------------------------------------ parse (exact rationals)


def parse(path):
    txt = open(path).read()
    txt = re.sub(r"//[^\n]*", "", txt)
    mats = {}
    for name in "ABCD":
        m = re.search(r"\b" + name + r"\s*=\s*\[(.*?)\]", txt, re.S)
        body = m.group(1)
        rows = [r for r in body.split(";") if r.strip()]
        mats[name] = [[Fr(x.strip()) for x in r.split(",")] for r in rows]
    return mats


# ------------------------------------------------------------------ modular arithmetic

P61 = (1 << 61) - 1
M31 = np.uint64((1 << 31) - 1)
M30 = np.uint64((1 << 30) - 1)
U31 = np.uint64(31)
U30 = np.uint64(30)
U61 = np.uint64(61)
U1 = np.uint64(1)


class Field:
    def __init__(self, p):
        self.p = p
        self.P = np.uint64(p)
        self.mersenne = p == P61
        assert self.mersenne or p < (1 << 31)

    def mul(self, a, b):
        a = np.asarray(a, dtype=np.uint64)
        b = np.asarray(b, dtype=np.uint64)
        if not self.mersenne:
            return (a * b) % self.P
        a0 = a & M31
        a1 = a >> U31
        b0 = b & M31
        b1 = b >> U31
        hh = a1 * b1
        mid = a1 * b0 + a0 * b1
        ll = a0 * b0
        r = (hh << U1) + (mid >> U30) + ((mid & M30) << U31) + ll
        r = (r & self.P) + (r >> U61)
        r = (r & self.P) + (r >> U61)
        return np.where(r >= self.P, r - self.P, r)

    def sub(self, a, b):
        r = a + (self.P - b)
        return np.where(r >= self.P, r - self.P, r)

    def fr(self, x):
        return x.numerator % self.p * pow(x.denominator, -1, self.p) % self.p

    def inv(self, x):
        return pow(int(x), self.p - 2, self.p)


def echelon(F, M):
    """Forward elimination in place; returns (rank, pivot cols). Pivot rows normalised to 1."""
    nr, nc = M.shape
    r = 0
    piv = []
    for c in range(nc):
        if r == nr:
            break
        col = M[r:, c]
        nz = np.flatnonzero(col)
        if nz.size == 0:
            continue
        i = r + nz[0]
        if i != r:
            M[[r, i]] = M[[i, r]]
        iv = F.inv(M[r, c])
        if iv != 1:
            M[r, c:] = F.mul(M[r, c:], np.uint64(iv))
        below = M[r + 1:, c]
        idx = np.flatnonzero(below)
        if idx.size:
            rows = r + 1 + idx
            M[rows, c:] = F.sub(M[rows, c:], F.mul(below[idx][:, None], M[r, c:][None, :]))
        piv.append(c)
        r += 1
    return r, piv


def reduce_against(F, E, piv, V):
    """Reduce rows V against echelon rows E (pivot cols piv); returns residual."""
    V = V.copy()
    for t, c in enumerate(piv):
        f = V[:, c]
        idx = np.flatnonzero(f)
        if idx.size:
            V[idx, c:] = F.sub(V[idx, c:], F.mul(f[idx][:, None], E[t, c:][None, :]))
    return V


def rank_mod(F, M):
    return echelon(F, M.copy())[0]


# ------------------------------------------------------------------ plant mod p


class PlantMod:
    def __init__(self, mats, F, point_gen):
        self.F = F
        p = F.p
        self.A = [[F.fr(x) for x in r] for r in mats["A"]]
        self.B = [[F.fr(x) for x in r] for r in mats["B"]]
        self.C = [[F.fr(x) for x in r] for r in mats["C"]]
        self.D = [[F.fr(x) for x in r] for r in mats["D"]]
        self.n = len(self.A)
        self.p_out = len(self.C)
        self.m = len(self.B[0])
        self.pts = []  # list of (Fraction s, s mod p, G(s) mod p as np array)
        self.gen = point_gen

    def G_at(self, s):
        """G(s) mod p, or None if det(sI - A) == 0 mod p."""
        p = self.F.p
        n, m = self.n, self.m
        sm = self.F.fr(s)
        aug = [[((sm if i == j else 0) - self.A[i][j]) % p for j in range(n)] + list(self.B[i]) for i in range(n)]
        # Gauss-Jordan
        for c in range(n):
            piv = next((i for i in range(c, n) if aug[i][c]), None)
            if piv is None:
                return None
            aug[c], aug[piv] = aug[piv], aug[c]
            iv = pow(aug[c][c], p - 2, p)
            aug[c] = [x * iv % p for x in aug[c]]
            rc = aug[c]
            for i in range(n):
                if i != c and aug[i][c]:
                    f = aug[i][c]
                    ai = aug[i]
                    aug[i] = [(ai[j] - f * rc[j]) % p for j in range(n + m)]
        X = [row[n:] for row in aug]
        G = [[(sum(self.C[i][t] * X[t][j] for t in range(n)) + self.D[i][j]) % p for j in range(m)]
             for i in range(self.p_out)]
        return sm, np.array(G, dtype=np.uint64)

    def points(self, J):
        while len(self.pts) < J:
            s = next(self.gen)
            if any(s == q[0] for q in self.pts):
                continue
            g = self.G_at(s)
            if g is None:
                print(f"  skip pole point {s} mod {self.F.p}", file=sys.stderr)
                continue
            self.pts.append((s, g[0], g[1]))
        return self.pts[:J]


def analyse_row(PL, row, mu=1, md=1, kmax=40, strong_dc=None):
    F = PL.F
    p_out = PL.p_out
    pu = p_out + mu
    mf = PL.m - mu - md
    dec = list(range(mu + md)) + [mu + md + j for j in range(mf) if row[j] == 0]
    det_f = [mu + md + j for j in range(mf) if row[j] == 1]
    n = PL.n

    def MS(G):
        top = G[:, dec]
        bot = np.zeros((mu, len(dec)), dtype=np.uint64)
        for i in range(mu):
            bot[i, i] = 1
        return np.vstack([top, bot])

    def Gfe(G, col):
        return np.concatenate([G[:, col], np.zeros(mu, dtype=np.uint64)])

    nrank = max(rank_mod(F, MS(g)) for (_, _, g) in PL.points(8))
    q = pu - nrank
    if q == 0:
        return {"q": 0, "degrees": [], "least_order": None, "dims": []}
    dims, counts = [], []
    least = None
    for k in range(kmax + 1):
        J = k + n + 2
        pts = PL.points(J)
        nunk = (k + 1) * pu
        blocks = []
        fault_rows = {c: [] for c in det_f}
        for (s, sm, G) in pts:
            pw = np.array([pow(sm, i, F.p) for i in range(k + 1)], dtype=np.uint64)
            Ms = MS(G)  # pu x nd
            # row for column c: coefficient of N_i[r] is s^i * Ms[r, c]; unknown index i*pu + r
            blk = F.mul(pw[None, :, None], Ms.T[:, None, :]).reshape(len(dec), nunk)
            blocks.append(blk)
            if least is None and strong_dc is None:
                for c in det_f:
                    v = Gfe(G, c)
                    fault_rows[c].append(F.mul(pw[:, None], v[None, :]).reshape(nunk))
        if least is None and strong_dc is not None:
            # R_fj(0) = -N_0[p_out + u(j)]: one linear functional of the unknowns.
            for c in det_f:
                v = np.zeros(nunk, dtype=np.uint64)
                v[p_out + strong_dc[c - mu - md]] = 1
                fault_rows[c] = [v]
        Mx = np.vstack(blocks)
        rk, piv = echelon(F, Mx)
        dim = nunk - rk
        dims.append(dim)
        counts.append(dim - (dims[-2] if k > 0 else 0))
        if least is None and dim > 0:
            E = Mx[:rk]
            ok = True
            for c in det_f:
                V = np.array(fault_rows[c], dtype=np.uint64)
                R = reduce_against(F, E, piv, V)
                # detected iff adding N*Gfe = 0 constraints cuts the space, i.e. residual nonzero
                if not R.any():
                    ok = False
                    break
            if ok:
                least = k
        if counts[-1] == q:
            break
    else:
        raise RuntimeError(f"row {row}: indices not all found by k={kmax}: counts {counts} q {q}")
    degrees, prev = [], 0
    for kk, c in enumerate(counts):
        degrees += [kk] * (c - prev)
        prev = c
    assert len(degrees) == q, (degrees, q)
    # consistency: dims must equal the formula
    for kk, d in enumerate(dims):
        assert d == sum(kk - e + 1 for e in degrees if e <= kk), (dims, degrees)
    return {"q": q, "degrees": degrees, "least_order": least, "dims": dims}


ROWS = [
    [0, 0, 0, 0, 0, 0, 1, 1], [0, 0, 0, 0, 0, 1, 1, 1], [0, 0, 0, 0, 1, 0, 1, 1], [0, 0, 0, 0, 1, 1, 0, 0],
    [0, 0, 0, 0, 1, 1, 1, 1], [0, 0, 0, 1, 0, 1, 0, 0], [0, 0, 1, 0, 0, 0, 0, 1], [1, 1, 1, 1, 1, 1, 1, 0],
    [1, 1, 1, 1, 1, 1, 1, 1], [1, 0, 0, 0, 0, 0, 0, 0], [0, 0, 0, 0, 0, 0, 0, 1], [1, 1, 1, 1, 0, 0, 0, 0],
]


def gen1():
    j = 1
    while True:
        yield Fr(j, 2)
        yield Fr(-j, 3)
        j += 1


def gen2():
    j = 1
    while True:
        yield Fr(2 * j + 1, 5)
        yield Fr(-(2 * j - 1), 7)
        j += 1


def main():
    mats = parse(ARGS.model or MODEL)
    print("shapes", {k: (len(v), len(v[0])) for k, v in mats.items()}, file=sys.stderr)
    if not ARGS.model:
        assert len(mats["A"]) == 32 and all(len(r) == 32 for r in mats["A"])
        assert len(mats["B"]) == 32 and all(len(r) == 10 for r in mats["B"])
        assert len(mats["C"]) == 8 and all(len(r) == 32 for r in mats["C"])
        assert len(mats["D"]) == 8 and all(len(r) == 10 for r in mats["D"])
    mu, md = ARGS.mu, ARGS.md
    mf = len(mats["B"][0]) - mu - md
    rows = ROWS
    if ARGS.rows:
        rows = [ROWS[int(i)] for i in ARGS.rows.split(",")]
    if ARGS.signatures:
        rows = [[int(ch) for ch in sg] for sg in ARGS.signatures.split(",")]
        assert all(len(r) == mf for r in rows), "a signature has one entry per fault"
    strong_dc = None
    if ARGS.strong_dc:
        # The control column each fault column copies (exactly, B and D).
        strong_dc = []
        for j in range(mf):
            col = mu + md + j
            same = [k for k in range(mu)
                    if all(r[k] == r[col] for r in mats["B"]) and all(r[k] == r[col] for r in mats["D"])]
            assert same, f"fault {j + 1} is not an actuator fault (no control column equals its column)"
            strong_dc.append(same[0])
    configs = [(P61, gen1, "2^61-1, points j/2, -j/3"), (2147483629, gen2, "2147483629, points (2j+1)/5, -(2j-1)/7")]
    results = {}
    timing = {}
    for p, g, desc in configs:
        t0 = time.time()
        PL = PlantMod(mats, Field(p), g())
        for row in rows:
            t1 = time.time()
            r = analyse_row(PL, row, mu=mu, md=md, kmax=ARGS.kmax, strong_dc=strong_dc)
            results.setdefault(tuple(row), []).append(r)
            print(f"p={p} row {''.join(map(str, row))}: q={r['q']} deg={r['degrees']} lo={r['least_order']} "
                  f"dims={r['dims']} ({time.time() - t1:.1f}s)", file=sys.stderr, flush=True)
        timing[desc] = time.time() - t0
    out = []
    agree_all = True
    for row in rows:
        a, b = results[tuple(row)]
        agree = a == b
        agree_all &= agree
        o = dict(row=list(row), q=a["q"], degrees=a["degrees"], least_order=a["least_order"], dims=a["dims"],
                 method="exact linear algebra over Z_p: p1=2^61-1 (points j/2,-j/3) and p2=2147483629 "
                        f"(points (2j+1)/5,-(2j-1)/7), J=k+n+2 points, decimals as exact rationals"
                        + ("; strong detection at s = 0 (actuator faults: N_0 on u_j)" if strong_dc else "")
                        + "; "
                        + ("both primes agree" if agree else "PRIMES DISAGREE"))
        if not agree:
            o["p2_result"] = b
        out.append(o)
    json.dump(out, sys.stdout, indent=1)
    sys.stdout.write("\n")
    print(f"{'row':10s} {'q':>2s} {'degrees':28s} {'lo':>4s}  dims", file=sys.stderr)
    for o in out:
        print(f"{''.join(map(str, o['row'])):10s} {o['q']:2d} {str(o['degrees']):28s} {str(o['least_order']):>4s}  {o['dims']}", file=sys.stderr)
    print("timing", timing, "agree_all", agree_all, file=sys.stderr)


if __name__ == "__main__":
    import argparse

    _p = argparse.ArgumentParser(description="Exact least orders of FDI rows over Z_p (two primes).")
    _p.add_argument("rows", nargs="?", default="", help="comma-separated row indices (default all)")
    _p.add_argument("--model", default="", help="a .ema file with one linear block (default the random32 model)")
    _p.add_argument("--mu", type=int, default=1, help="number of controls (first inputs)")
    _p.add_argument("--md", type=int, default=1, help="number of disturbances (next inputs)")
    _p.add_argument("--signatures", default="", help="comma-separated rows as bit strings, e.g. 1100,0011")
    _p.add_argument("--strong-dc", action="store_true", help="strong detection at s = 0 (actuator faults)")
    _p.add_argument("--kmax", type=int, default=40, help="largest degree searched")
    ARGS = _p.parse_args()
    main()
