#!/usr/bin/env python3
"""Reference data from SLICOT (through slycot) for the pencil reductions.

Writes compiler/tests/fixtures/slicot_systems.json: for each test system its
matrices and what SLICOT computes for it:
  * AG08BD: normal rank of the system pencil, infinite zeros (niz, infz),
    right and left Kronecker indices, infinite elementary divisors, and the
    finite zeros (generalized eigenvalues of the returned regular pencil);
  * TB01PD (job='M'): the minimal order, for standard systems (E = I);
  * TG01JD (ctrlsys, job='I'): the irreducible order, for descriptor systems,
    when ctrlsys is installed.

Systems: random standard and descriptor systems of several shapes, and
degenerate ones built on purpose (uncontrollable and unobservable modes,
singular E with impulsive and non-dynamic modes, rank-deficient B and C,
singular system pencils, pure gains, relative degree above one).

Run:  pip install slycot scipy ctrlsys && python3 scripts/slicot_fixtures.py
The seed is fixed; re-running reproduces the file.
"""

import json
import os
import sys

import numpy as np
import scipy.linalg as sla
import slycot

try:
    import ctrlsys
except ImportError:  # the TG01JD orders are then omitted
    ctrlsys = None

rng = np.random.default_rng(20261214)
OUT = os.path.join(os.path.dirname(__file__), "..", "compiler", "tests", "fixtures", "slicot_systems.json")


def orth(n):
    if n == 0:
        return np.zeros((0, 0))
    q, _ = np.linalg.qr(rng.standard_normal((n, n)))
    return q


def hide(A, E, B, C):
    """Random orthogonal state transformations (Q on rows, Z on columns)."""
    n = A.shape[0]
    Q, Z = orth(n), orth(n)
    return Q.T @ A @ Z, Q.T @ E @ Z, Q.T @ B, C @ Z


def reference(name, A, E, B, C, D):
    n, m, p = A.shape[0], B.shape[1], C.shape[0]
    A, E, B, C, D = (np.asarray(x, dtype=float, order="F") for x in (A, E, B, C, D))
    Af, Ef, nrank, niz, infz, kronr, infe, kronl = slycot.ag08bd(
        n, n, m, p, A.copy(order="F"), E.copy(order="F"), B.copy(order="F"),
        C.copy(order="F"), D.copy(order="F"), equil="N", tol=0.0)
    zeros = sla.eigvals(Af, Ef) if Af.shape[0] > 0 else np.zeros(0, dtype=complex)
    entry = {
        "name": name,
        "n": n, "m": m, "p": p,
        "A": A.tolist(), "E": E.tolist(), "B": B.tolist(), "C": C.tolist(), "D": D.tolist(),
        "ag08bd": {
            "nrank": int(nrank),
            "niz": int(niz),
            "infz": [int(x) for x in infz],
            "kronr": sorted(int(x) for x in kronr),
            "kronl": sorted(int(x) for x in kronl),
            "infe": sorted(int(x) for x in infe),
            "zeros": [[float(z.real), float(z.imag)] for z in zeros],
        },
    }
    if np.array_equal(E, np.eye(n)) and n > 0:
        w = max(m, p)
        Bp = np.zeros((n, w)); Bp[:, :m] = B
        Cp = np.zeros((w, n)); Cp[:p, :] = C
        nr = slycot.tb01pd(n, m, p, A.copy(order="F"), Bp, Cp, job="M", equil="N", tol=0.0)[3]
        entry["tb01pd_order"] = int(nr)
    elif ctrlsys is not None and n > 0:
        res = ctrlsys.tg01jd("I", "R", "N", A.copy(order="F"), E.copy(order="F"),
                             B.copy(order="F"), C.copy(order="F"), 0.0)
        entry["tg01jd_order"] = int(res[4])
    return entry


def random_standard(n, m, p, proper_d):
    A = rng.standard_normal((n, n))
    B = rng.standard_normal((n, m))
    C = rng.standard_normal((p, n))
    D = rng.standard_normal((p, m)) if proper_d else np.zeros((p, m))
    return A, np.eye(n), B, C, D


def cases():
    out = []
    # Random standard systems: square, tall, wide; D zero or not.
    for (n, m, p, d) in [(1, 1, 1, False), (2, 1, 1, False), (3, 1, 1, True), (4, 2, 2, False),
                         (4, 2, 2, True), (5, 1, 2, False), (5, 2, 1, False), (6, 3, 2, True),
                         (6, 2, 3, True), (7, 3, 3, False), (8, 2, 2, False), (8, 4, 1, True),
                         (3, 3, 3, True), (10, 3, 3, False), (12, 4, 4, True), (15, 3, 5, False)]:
        out.append((f"standard_n{n}_m{m}_p{p}_{'d' if d else 'sp'}", *random_standard(n, m, p, d)))
    # Uncontrollable and unobservable modes (input/output decoupling zeros).
    for k, (nc, nu, no) in enumerate([(2, 1, 0), (3, 1, 1), (2, 0, 2), (4, 2, 1), (1, 2, 2)]):
        n = nc + nu + no
        A = np.zeros((n, n))
        A[:nc, :nc] = rng.standard_normal((nc, nc))
        A[nc:nc + nu, nc:nc + nu] = np.diag(-1.0 - np.arange(nu))
        A[nc + nu:, nc + nu:] = np.diag(-0.5 - np.arange(no))
        # Couplings that keep the modes: uncontrollable states may drive the
        # controllable ones; controllable states may drive the unobservable ones.
        A[:nc, nc:nc + nu] = rng.standard_normal((nc, nu))
        A[nc + nu:, :nc] = rng.standard_normal((no, nc))
        B = np.zeros((n, 2)); B[:nc, :] = rng.standard_normal((nc, 2)); B[nc + nu:, :] = rng.standard_normal((no, 2))
        C = np.zeros((2, n)); C[:, :nc + nu] = rng.standard_normal((2, nc + nu))
        Z = orth(n)  # a similarity keeps E = I
        A, B, C = Z.T @ A @ Z, Z.T @ B, C @ Z
        out.append((f"decoupling_zeros_{k}", A, np.eye(n), B, C, np.zeros((2, 2))))
    # Rank-deficient B or C: singular system pencils (right / left Kronecker indices).
    for k in range(4):
        n = 4 + k
        A, E, B, C, D = random_standard(n, 2, 2, k % 2 == 0)
        B = np.hstack([B, B[:, :1] * 2.0])
        D = np.hstack([D, D[:, :1] * 2.0])
        out.append((f"dependent_inputs_{k}", A, E, B, C, D))
        A, E, B, C, D = random_standard(n, 2, 2, k % 2 == 1)
        C = np.vstack([C, C[1:2, :] - C[0:1, :]])
        D = np.vstack([D, D[1:2, :] - D[0:1, :]])
        out.append((f"dependent_outputs_{k}", A, E, B, C, D))
    # Zero-input-effect channels: a zero column of B and D, a zero row of C and D.
    A, E, B, C, D = random_standard(5, 2, 2, True)
    B[:, 1] = 0.0; D[:, 1] = 0.0
    out.append(("zero_input_column", A, E, B, C, D))
    A, E, B, C, D = random_standard(5, 2, 3, True)
    C[2, :] = 0.0; D[2, :] = 0.0
    out.append(("zero_output_row", A, E, B, C, D))
    # Relative degree two and three (infinite zeros of higher degree).
    for rd in (2, 3):
        n = 4
        A = np.diag(np.ones(n - 1), 1); A[-1, :] = -rng.uniform(1, 3, n)
        B = np.zeros((n, 1)); B[-1, 0] = 1.0
        C = np.zeros((1, n)); C[0, :n - rd + 1] = rng.uniform(0.5, 2, n - rd + 1)
        Z = orth(n)
        out.append((f"relative_degree_{rd}", Z.T @ A @ Z, np.eye(n), Z.T @ B, C @ Z, np.zeros((1, 1))))
    # Descriptor systems with singular E: non-dynamic and impulsive modes.
    for k, (nf, ninf_nd, nimp) in enumerate([(2, 1, 0), (3, 0, 2), (2, 2, 2), (4, 1, 3), (1, 0, 2), (3, 2, 0)]):
        n = nf + ninf_nd + nimp
        A = np.zeros((n, n)); E = np.zeros((n, n))
        A[:nf, :nf] = rng.standard_normal((nf, nf)); E[:nf, :nf] = np.eye(nf)
        i0 = nf
        for _ in range(ninf_nd):
            A[i0, i0] = 1.0; i0 += 1
        if nimp:
            A[i0:, i0:] = np.eye(nimp); E[i0:, i0:] = np.diag(np.ones(nimp - 1), 1)
        B = rng.standard_normal((n, 2)); C = rng.standard_normal((2, n)); D = rng.standard_normal((2, 2)) * (k % 2)
        A, E, B, C = hide(A, E, B, C)
        out.append((f"descriptor_{k}", A, E, B, C, D))
    # Random descriptor systems with singular E of given rank.
    for k, (n, r, m, p) in enumerate([(4, 3, 1, 1), (5, 3, 2, 2), (6, 4, 2, 1), (6, 5, 1, 2), (8, 5, 3, 3), (7, 4, 2, 2)]):
        U, Vt = orth(n), orth(n)
        E = U[:, :r] @ np.diag(rng.uniform(0.5, 2, r)) @ Vt[:r, :]
        A = rng.standard_normal((n, n)); B = rng.standard_normal((n, m)); C = rng.standard_normal((p, n))
        D = np.zeros((p, m)) if k % 2 else rng.standard_normal((p, m))
        out.append((f"descriptor_random_{k}", A, E, B, C, D))
    # Descriptor with uncontrollable infinite and finite parts.
    n = 5
    A = np.diag([-1.0, -2.0, 1.0, 1.0, 1.0]); E = np.diag([1.0, 1.0, 0.0, 0.0, 0.0]); E[2, 3] = 1.0
    B = np.array([[1.0], [0.0], [0.0], [1.0], [0.0]]); C = np.array([[1.0, 1.0, 1.0, 0.0, 1.0]])
    A, E, B, C = hide(A, E, B, C)
    out.append(("descriptor_uncontrollable_parts", A, E, B, C, np.zeros((1, 1))))
    # Descriptor systems whose infinite parts are partly uncontrollable or
    # unobservable (B or C blind to some non-dynamic or impulsive states).
    for k, (nf, nnd, nimp, blind_b, blind_c) in enumerate([(2, 1, 2, [2], []), (2, 2, 2, [], [3]),
                                                          (3, 1, 3, [4], [5]), (1, 2, 0, [1], [2]),
                                                          (2, 0, 3, [3], [])]):
        n = nf + nnd + nimp
        A = np.zeros((n, n)); E = np.zeros((n, n))
        A[:nf, :nf] = np.diag(-1.0 - np.arange(nf)); E[:nf, :nf] = np.eye(nf)
        A[nf:, nf:] = np.eye(nnd + nimp)
        if nimp:
            i0 = nf + nnd
            E[i0:, i0:] = np.diag(np.ones(nimp - 1), 1)
        B = rng.standard_normal((n, 1)); C = rng.standard_normal((1, n))
        B[blind_b, :] = 0.0; C[:, blind_c] = 0.0
        A, E, B, C = hide(A, E, B, C)
        out.append((f"descriptor_blind_infinite_{k}", A, E, B, C, np.zeros((1, 1))))
    # Pure gains and trivial shapes.
    out.append(("gain_only_n1", np.array([[-1.0]]), np.eye(1), np.zeros((1, 2)), np.zeros((2, 1)), rng.standard_normal((2, 2))))
    out.append(("scalar_integrator", np.zeros((1, 1)), np.eye(1), np.ones((1, 1)), np.ones((1, 1)), np.zeros((1, 1))))
    out.append(("scalar_with_feedthrough", np.array([[-3.0]]), np.eye(1), np.array([[2.0]]), np.array([[1.0]]), np.array([[1.0]])))
    # Systems with zeros placed on purpose (known invariant zeros at -1, -2).
    A = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [-6.0, -11.0, -6.0]])
    B = np.array([[0.0], [0.0], [1.0]]); C = np.array([[2.0, 3.0, 1.0]])
    out.append(("zeros_minus1_minus2", A, np.eye(3), B, C, np.zeros((1, 1))))
    # Varga-style: tall transfer matrix with a common zero.
    A = np.diag([-1.0, -2.0, -3.0]); B = np.ones((3, 1)); C = np.array([[1.0, -1.0, 0.0], [0.0, 1.0, -1.0]])
    out.append(("tall_common_structure", A, np.eye(3), B, C, np.zeros((2, 1))))
    return out


def norm_cases():
    """Stable systems with SLICOT's H-infinity (AB13DD), H2 (AB13BD) norms and
    Hankel singular values (AB09AD)."""
    out = []
    for k, (n, m, p, disc, desc, dzero) in enumerate([
            (2, 1, 1, False, False, True), (3, 1, 1, False, False, False), (4, 2, 2, False, False, True),
            (5, 2, 3, False, False, False), (6, 3, 2, False, False, True), (8, 1, 1, False, False, True),
            (10, 2, 2, False, False, False), (3, 1, 1, True, False, False), (5, 2, 2, True, False, True),
            (7, 1, 2, True, False, False), (4, 1, 1, False, True, True), (6, 2, 2, False, True, False),
            (9, 1, 1, False, False, True), (12, 3, 3, False, False, False), (6, 2, 1, True, False, False)]):
        A = rng.standard_normal((n, n))
        ev = np.linalg.eigvals(A)
        if disc:
            A = A * (0.85 / max(abs(ev)))
        else:
            A = A - (max(ev.real) + 0.3 + rng.uniform(0, 1)) * np.eye(n)
        B = rng.standard_normal((n, m)); C = rng.standard_normal((p, n))
        D = np.zeros((p, m)) if dzero else rng.standard_normal((p, m))
        E = np.eye(n)
        if desc:
            # A general nonsingular E (AB13DD needs E invertible): (M A, M, M B, C).
            M = np.eye(n) + 0.3 * rng.standard_normal((n, n))
            A, E, B = M @ A, M, M @ B
        f = lambda X: np.asfortranarray(X.copy())
        dico = "D" if disc else "C"
        gpeak, fpeak = slycot.ab13dd(dico, "G" if desc else "I", "N", "D", n, m, p, f(A), f(E), f(B), f(C), f(D), 1e-12)
        entry = {"name": f"norms_{k}", "n": n, "m": m, "p": p, "ts": 0.1 if disc else None,
                 "A": A.tolist(), "E": E.tolist(), "B": B.tolist(), "C": C.tolist(), "D": D.tolist(),
                 "hinf": float(gpeak), "hinf_freq": float(fpeak)}
        if not desc:
            if disc or dzero:
                entry["h2"] = float(slycot.ab13bd(dico, "H", n, m, p, f(A), f(B), f(C), f(D), 0.0))
            nr, _, _, _, hsv = slycot.ab09ad(dico, "B", "N", n, m, p, f(A), f(B), f(C), nr=n, tol=0.0)
            entry["hsv"] = [float(x) for x in hsv]
        out.append(entry)
    return out


def main():
    data = [reference(*c) for c in cases()]
    with open(OUT, "w") as f:
        json.dump({"generator": "scripts/slicot_fixtures.py", "slycot": slycot.__version__,
                   "ctrlsys": getattr(ctrlsys, "__version__", None) if ctrlsys else None,
                   "systems": data, "norm_systems": norm_cases()}, f, indent=1)
    print(f"{len(data)} systems written to {os.path.normpath(OUT)}", file=sys.stderr)


if __name__ == "__main__":
    import argparse

    argparse.ArgumentParser(
        description="Regenerate compiler/tests/fixtures/slicot_systems.json from SLICOT "
        "(needs slycot; ctrlsys for the TG01JD orders)."
    ).parse_args()
    main()
