#!/usr/bin/env python3
"""Write a seeded random FDI problem of flight-model shape as a `linear` block.

  The structure of a linearized aircraft with its actuators, coefficients
  drawn at random (seeded):
  * rigid body, 9 states: airspeed V, angle of attack alpha, sideslip beta,
    rates p, q, r, bank phi, pitch theta, heading psi (an integrator that
    the inputs reach through r);
  * actuators: 12 control surfaces u1..u12 as first-order lags, an engine
    lag on u13; u14..u22 act directly (trim, spoilers, thrust vectoring);
  * 10 measurements: the nine rigid-body states and a normal acceleration
    (with feedthrough from the surfaces);
  * 3 disturbances (wind components on V, alpha, beta);
  * 8 actuator faults on u1..u8 (their columns copies of those inputs').
  That is a minimal realization of order 22.  The published-realization
  variant (the default) adds ten non-minimal modes: an integrator that no
  input reaches but the heading output sees (a drifting heading reference),
  five more unreachable stable modes that the outputs see, and four stable
  modes that the inputs reach but no output sees; every state is then mixed
  by a random similarity.  Signals span decades of scale.

  With --minimal the 22-state minimal realization is written instead (the
  same transfer matrix): answers must not change.

Run: python3 scripts/gen_flight_size_model.py > benches/models/flight32.ema
     python3 scripts/gen_flight_size_model.py --minimal > benches/models/flight22.ema
"""

import argparse
import sys
from fractions import Fraction as Fr

import numpy as np

ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
ap.add_argument("--seed", type=int, default=2212, help="seed (default 2212)")
ap.add_argument("--minimal", action="store_true", help="the minimal realization only")
ap.add_argument("--name", default=None, help="block name")
args = ap.parse_args()
rng = np.random.default_rng(args.seed)

mu, md, mf, p = 22, 3, 8, 10
V, AL, BE, P, Q, R, PHI, TH, PSI = range(9)
nrb, nact = 9, 13
nm = nrb + nact  # 22


def r(scale=1.0):
    return scale * rng.uniform(0.5, 1.5) * rng.choice([-1.0, 1.0])


A = np.zeros((nm, nm))
# Longitudinal: V, alpha, q, theta.
A[V, V], A[V, AL], A[V, TH] = -abs(r(0.02)), r(5.0), -9.81
A[AL, V], A[AL, AL], A[AL, Q] = r(1e-3), -abs(r(1.0)), 1.0
A[Q, V], A[Q, AL], A[Q, Q] = r(1e-3), -abs(r(3.0)), -abs(r(1.5))
A[TH, Q] = 1.0
# Lateral: beta, p, r, phi, psi.
A[BE, BE], A[BE, P], A[BE, R], A[BE, PHI] = -abs(r(0.15)), r(0.05), -1.0, r(0.04)
A[P, BE], A[P, P], A[P, R] = r(4.0), -abs(r(1.2)), r(0.3)
A[R, BE], A[R, P], A[R, R] = abs(r(1.5)), r(0.05), -abs(r(0.3))
A[PHI, P], A[PHI, R] = 1.0, r(0.05)
A[PSI, R] = 1.0
# Actuator lags (surfaces u1..u12, engine u13) and their effect on the
# force and moment equations.
Bm = np.zeros((nm, mu + md))
dyn_rows = [V, AL, BE, P, Q, R]
for k in range(nact):
    s = nrb + k
    tau = rng.uniform(0.03, 0.3) if k < 12 else rng.uniform(0.5, 2.0)
    A[s, s] = -1.0 / tau
    Bm[s, k] = 1.0 / tau
    for row in rng.choice(dyn_rows, size=2, replace=False):
        A[row, s] = r(2.0)
# Direct inputs u14..u22 on the force and moment equations.
for k in range(13, mu):
    for row in rng.choice(dyn_rows, size=2, replace=False):
        Bm[row, k] = r(0.5)
# Wind on V, alpha, beta.
Bm[V, mu + 0], Bm[AL, mu + 1], Bm[BE, mu + 2] = r(0.02), r(1.0), r(0.15)
Cm = np.zeros((p, nm))
for k in range(nrb):
    Cm[k, k] = 1.0
Dm = np.zeros((p, mu + md))
# Normal acceleration: V*(q - alpha') in linearized form, with the surfaces' lift.
Cm[9, AL], Cm[9, Q], Cm[9, V] = r(50.0), r(5.0), r(0.01)
for k in range(4):
    Cm[9, nrb + k] = r(3.0)
Dm[9, mu + 1] = r(2.0)

# Non-minimal modes.
nu, no = 6, 4
Au = np.zeros((nu, nu))
Au[1:, 1:] = np.diag(-rng.uniform(0.2, 5.0, nu - 1)) + 0.1 * rng.standard_normal((nu - 1, nu - 1))
Au[0, 1:] = 0.3 * rng.standard_normal(nu - 1)  # the drift integrates them
Cu = np.zeros((p, nu))
Cu[PSI, 0] = 1.0  # the heading output sees the drifting reference
Cu[:, 1:] = 0.5 * rng.standard_normal((p, nu - 1))
Ao = np.diag(-rng.uniform(0.5, 8.0, no)) + 0.1 * rng.standard_normal((no, no))
Bo = rng.standard_normal((no, mu + md))

n = nm + nu + no
Af = np.zeros((n, n))
Af[:nm, :nm] = A
Af[nm : nm + nu, nm : nm + nu] = Au
Af[nm + nu :, nm + nu :] = Ao
# The unreachable stable modes drive the dynamic equations (still
# unreachable themselves); the minimal part drives the unobservable modes
# (still unobservable).  Not the unreachable integrator: a constant it drove
# into the heading would make the two integrators a Jordan block.
Af[np.ix_(dyn_rows, range(nm + 1, nm + nu))] = 0.2 * rng.standard_normal((len(dyn_rows), nu - 1))
Af[nm + nu :, :nm] = 0.2 * rng.standard_normal((no, nm))
Bf_ = np.zeros((n, mu + md))
Bf_[:nm] = Bm
Bf_[nm + nu :] = Bo
Cf = np.zeros((p, n))
Cf[:, :nm] = Cm
Cf[:, nm : nm + nu] = Cu
if args.minimal:
    Af, Bf_, Cf = A, Bm, Cm
    n = nm
D = Dm

# Mix the states by a random similarity and give the signals scales that
# span decades (units), in exact arithmetic: every coefficient above is
# rounded to four significant digits, the similarity is unimodular (a
# product of integer elementary matrices, so its inverse is integral too),
# the unit factors are decimal.  The printed model is then exactly the
# structured plant (an oracle taking its decimals as exact rationals sees
# the structure), and a tool reading it in floating point sees it only to
# rounding: structural answers need tolerances.


def dec4(x):
    if x == 0:
        return Fr(0)
    e = int(np.floor(np.log10(abs(x)))) - 3
    return Fr(int(round(x / 10.0**e))) * (Fr(10) ** e)


def exact(M):
    return [[dec4(float(v)) for v in row] for row in M]


def unimodular(k):
    T = [[Fr(int(i == j)) for j in range(k)] for i in range(k)]
    for _ in range(3 * k):
        i, j = rng.choice(k, size=2, replace=False)
        c = int(rng.choice([-1, 1]))
        for row in T:  # column operation: col_j += c col_i
            row[j] += c * row[i]
    perm = rng.permutation(k)
    return [[T[i][perm[j]] for j in range(k)] for i in range(k)]


def inverse(T):
    k = len(T)
    M = [row[:] + [Fr(int(i == j)) for j in range(k)] for i, row in enumerate(T)]
    for c in range(k):
        piv = next(i for i in range(c, k) if M[i][c] != 0)
        M[c], M[piv] = M[piv], M[c]
        iv = 1 / M[c][c]
        M[c] = [x * iv for x in M[c]]
        for i in range(k):
            if i != c and M[i][c] != 0:
                f = M[i][c]
                M[i] = [a - f * b for a, b in zip(M[i], M[c])]
    return [row[k:] for row in M]


def mm(X, Y):
    return [[sum((X[i][t] * Y[t][j] for t in range(len(Y))), Fr(0)) for j in range(len(Y[0]))] for i in range(len(X))]


Ae, Be, Ce, De = exact(Af), exact(Bf_), exact(Cf), exact(D)
# (Units first: the minimal variant draws the same ones.)
units = [Fr(1, 1000), Fr(1, 100), Fr(1, 10), Fr(1), Fr(10), Fr(100), Fr(1000), Fr(5729578, 100000)]
out_scale = [units[int(rng.integers(len(units)))] for _ in range(p)]
in_scale = [units[int(rng.integers(len(units)))] for _ in range(mu + md)]
T = unimodular(n)
Ti = inverse(T)
assert all(x.denominator == 1 for row in Ti for x in row)
Ae, Be, Ce = mm(mm(Ti, Ae), T), mm(Ti, Be), mm(Ce, T)
Ce = [[out_scale[i] * x for x in row] for i, row in enumerate(Ce)]
De = [[out_scale[i] * x * in_scale[j] for j, x in enumerate(row)] for i, row in enumerate(De)]
Be = [[x * in_scale[j] for j, x in enumerate(row)] for row in Be]
# Actuator faults: copies of the first eight control columns.
Bfull = [row + row[:mf] for row in Be]
Dfull = [row + row[:mf] for row in De]
A = Ae


def fmt(x):
    """An exact decimal (the denominators are products of 2 and 5)."""
    if x.denominator == 1:
        return str(x.numerator)
    d = x.denominator
    k = 0
    while d % 10 != 1 and d != 1:
        k += 1
        if (10**k) % x.denominator == 0:
            break
    num = x.numerator * (10**k) // x.denominator
    assert Fr(num, 10**k) == x
    sign = "-" if num < 0 else ""
    digits = str(abs(num)).rjust(k + 1, "0")
    out = digits[:-k] + "." + digits[-k:]
    return sign + out.rstrip("0").rstrip(".")


def mat(name, X):
    rows = ";\n        ".join(", ".join(fmt(v) for v in row) for row in X)
    return f"    {name} = [\n        {rows} ];\n"


name = args.name or ("Flight22" if args.minimal else "Flight32")
what = "minimal" if args.minimal else "McMillan degree 22; an integrator reached by no input"
print(f"// Generated by scripts/gen_flight_size_model.py{' --minimal' if args.minimal else ''} (seed {args.seed}):")
print(f"// a flight-size FDI problem, {n} states ({what}),")
print("// 22 known inputs, 3 disturbances, 10 outputs, 8 actuator faults on u1..u8.")
print(f'linear {name} "random flight-size plant, actuator faults" {{')
print("    input " + ", ".join(f"u{k + 1}" for k in range(mu)) + " : control;")
print("    input " + ", ".join(f"d{k + 1}" for k in range(md)) + " : disturbance;")
print("    input " + ", ".join(f"f{k + 1}" for k in range(mf)) + " : fault;")
print("    output " + ", ".join(f"y{k + 1}" for k in range(p)) + ";")
sys.stdout.write(mat("A", A) + mat("B", Bfull) + mat("C", Ce) + mat("D", Dfull))
print("}")
print()
# Six of the strongly achievable signatures (f7 is seen by no decoupled
# residual at DC in this draw: its column lies in the range of the others):
# least orders 7, 5, 9, 6, 9 and 3 by exact arithmetic
# (scripts/least_order_modular.py on the minimal realization).
rows = [
    "0, 0, 0, 0, 1, 1, 0, 0",
    "0, 1, 0, 0, 0, 1, 0, 0",
    "1, 0, 0, 1, 0, 1, 0, 1",
    "1, 0, 1, 1, 1, 0, 0, 0",
    "1, 0, 1, 1, 0, 1, 0, 0",
    "1, 1, 1, 1, 1, 1, 0, 1",
]
print(f'fdi {name}Strong for {name} "a 6-row strong isolation bank at DC" {{')
print("    signature [" + ";\n               ".join(rows) + "];")
print("    detection strong at 0;")
print("    stability_degree -5;")
print("}")
print()
print(f'fdi {name}Achievable for {name} "a residual for every strongly achievable signature" {{')
print("    signature achievable;")
print("    detection strong at 0;")
print("    stability_degree -5;")
print("}")
