#!/usr/bin/env python3
"""Side-by-side benchmark: zeros and Kronecker structure of random descriptor
systems with fdic and with SLICOT AG08BD (slycot), on the same matrices.

Steps:
  1. generate the systems (seeded) into target/bench-data/zeros_n{N}.json;
  2. time slycot.ag08bd (+ scipy.linalg.eigvals of the returned pencil, which
     is how SLICOT users get the zeros) -- median of repeated runs;
  3. run the criterion bench `cargo bench --bench zeros` (Rust side, same files)
     and read its medians from target/criterion;
  4. run `cargo run --release --example zeros_dump` for fdic's zeros and
     structure, compare the structure with SLICOT's, and compute the backward
     error of every computed zero z of both tools:
         eta(z) = sigma_min(S(z)) / (||[A B; C D]||_F + |z| ||E||_F),
     S(z) the system pencil at z (square here, m = p);
  5. print a markdown table (also written to target/bench-data/zeros_report.md).

Run: pip install slycot scipy && python3 scripts/bench_zeros_vs_slicot.py [sizes...]
"""

import argparse
import json
import os
import statistics
import subprocess
import sys
import time

import numpy as np
import scipy.linalg as sla
import slycot

ROOT = os.path.normpath(os.path.join(os.path.dirname(__file__), ".."))
DATA = os.path.join(ROOT, "target", "bench-data")
_ARGS = argparse.ArgumentParser(
    description="fdic vs SLICOT AG08BD: zeros and Kronecker structure of random descriptor systems."
)
_ARGS.add_argument("sizes", nargs="*", type=int, help="state dimensions (default 50 100 200 400)")
SIZES = _ARGS.parse_args().sizes or [50, 100, 200, 400]
M = P = 4


def system(n):
    rng = np.random.default_rng(1000 + n)
    r = n - max(1, n // 10)  # rank of E: about 10% infinite eigenvalues
    U, _ = np.linalg.qr(rng.standard_normal((n, n)))
    V, _ = np.linalg.qr(rng.standard_normal((n, n)))
    E = U[:, :r] @ np.diag(rng.uniform(0.5, 2.0, r)) @ V[:, :r].T
    A = rng.standard_normal((n, n)) / np.sqrt(n)
    B = rng.standard_normal((n, M))
    C = rng.standard_normal((P, n))
    D = np.zeros((P, M))
    return A, E, B, C, D


def ag08bd(A, E, B, C, D):
    n = A.shape[0]
    f = lambda X: np.asfortranarray(X.copy())
    out = slycot.ag08bd(n, n, M, P, f(A), f(E), f(B), f(C), f(D), equil="N", tol=0.0)
    Af, Ef = out[0], out[1]
    z = sla.eigvals(Af, Ef) if Af.shape[0] else np.zeros(0, complex)
    return out, z


def backward_errors(A, E, B, C, D, zeros):
    n = A.shape[0]
    S0 = np.block([[A, B], [C, D]])
    S1 = np.block([[E, np.zeros((n, M))], [np.zeros((P, n)), np.zeros((P, M))]])
    nrm0, nrm1 = np.linalg.norm(S0), np.linalg.norm(S1)
    # Every zero for n <= 100, else the 40 largest and 40 smallest in modulus.
    zs = sorted(zeros, key=abs)
    if len(zs) > 80:
        zs = zs[:40] + zs[-40:]
    return [np.linalg.svd(S0 - z * S1, compute_uv=False)[-1] / (nrm0 + abs(z) * nrm1) for z in zs]


def main():
    os.makedirs(DATA, exist_ok=True)
    slicot = {}
    for n in SIZES:
        A, E, B, C, D = system(n)
        with open(os.path.join(DATA, f"zeros_n{n}.json"), "w") as f:
            json.dump({"n": n, "m": M, "p": P, "A": A.tolist(), "E": E.tolist(), "B": B.tolist(),
                       "C": C.tolist(), "D": D.tolist()}, f)
        reps = 15 if n <= 100 else (7 if n <= 200 else 5)
        times = []
        for _ in range(reps):
            t0 = time.perf_counter()
            out, z = ag08bd(A, E, B, C, D)
            times.append(time.perf_counter() - t0)
        slicot[n] = {"median_s": statistics.median(times), "out": out, "zeros": z}
        print(f"slycot n={n}: median {statistics.median(times) * 1e3:.2f} ms", file=sys.stderr)
    # Rust side: criterion medians and dumped zeros.
    env = dict(os.environ, FDIC_BENCH_DATA=DATA)
    sizes = ",".join(str(n) for n in SIZES)
    env["FDIC_BENCH_SIZES"] = sizes
    subprocess.run(["cargo", "bench", "--bench", "zeros", "--", "--noplot"], cwd=ROOT, env=env, check=True)
    dump = subprocess.run(["cargo", "run", "--release", "--quiet", "--example", "zeros_dump"], cwd=ROOT, env=env,
                          check=True, capture_output=True, text=True).stdout
    rust = {d["n"]: d for d in json.loads(dump)}
    lines = ["| n | fdic median (SVD ranks, default) | fdic median (QR ranks) | SLICOT AG08BD (+eigvals) median | "
             "ratio SVD / SLICOT | ratio QR / SLICOT | structure equal | max backward error fdic | max backward error SLICOT |",
             "|---|---|---|---|---|---|---|---|---|"]

    def median(group, n):
        est = os.path.join(ROOT, "target", "criterion", group, str(n), "new", "estimates.json")
        with open(est) as f:
            return json.load(f)["median"]["point_estimate"] * 1e-9

    for n in SIZES:
        t_rust = median("system_zeros", n)
        t_qr = median("system_zeros_qr", n)
        A, E, B, C, D = system(n)
        s = slicot[n]
        out = s["out"]
        r = rust[n]
        same = (r["pencil_normal_rank"] == int(out[2])
                and r["right"] == sorted(int(x) for x in out[5])
                and r["left"] == sorted(int(x) for x in out[7])
                and r["infinite_divisors"] == sorted(int(x) for x in out[6])
                and len(r["zeros"]) == len(s["zeros"]))
        zr = [complex(a, b) for a, b in r["zeros"]]
        be_r = max(backward_errors(A, E, B, C, D, zr), default=0.0)
        be_s = max(backward_errors(A, E, B, C, D, list(s["zeros"])), default=0.0)
        lines.append(f"| {n} | {t_rust * 1e3:.2f} ms | {t_qr * 1e3:.2f} ms | {s['median_s'] * 1e3:.2f} ms | "
                     f"{t_rust / s['median_s']:.2f} | {t_qr / s['median_s']:.2f} | "
                     f"{'yes' if same else 'NO'} ({len(zr)} zeros) | {be_r:.1e} | {be_s:.1e} |")
    report = "\n".join(lines)
    with open(os.path.join(DATA, "zeros_report.md"), "w") as f:
        f.write(report + "\n")
    print(report)


if __name__ == "__main__":
    main()
