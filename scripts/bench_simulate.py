#!/usr/bin/env python3
"""Side-by-side timing of the nonlinear EMA benchmark with the bank in the loop.

Three runs of the same model (`EmaBenchmark`, scenario `Manoeuvre` of
models/ema.ema, its integrator set to RK4 at 20 us), the same fixed step and the same bank
(`PaperFast`, 10 kHz):

  fdic         `fdic simulate models/ema.ema --scenario Manoeuvre`
               (event location off, as in the two peers: --no-events)
  handwritten  `examples/ema_handwritten.rs`: the right-hand side written
               by hand in Rust, the same integrator and monitor
  scipy        this script: the right-hand side in Python, integrated by
               scipy.integrate.solve_ivp (RK45 held at the same 20 us step),
               the bank's filters applied to the 10 kHz samples

Before comparing times it checks that they agree: the residuals' peaks to
1e-4 relative between fdic and the hand-written Rust (the same integrator
and equations, summed in another order: the stick-slip at rest amplifies
rounding), and it warns when scipy's (another integrator) differ by more
than 1e-3.

With --adaptive it compares the error-controlled integrators instead:
fdic's default (Radau IIA 5, events located) at rtol 1e-6 and 1e-9
against scipy's LSODA and Radau at the same tolerances, each one's error
measured on the actuator position and the motor current at the bank's
samples against a tight reference (fdic's Radau at rtol 1e-11, max step
0.1 ms, which agrees with RK4 at a stable 1 us step to 1e-8 relative).

Usage: python3 scripts/bench_simulate.py [--duration S] [--runs N] [--scipy-duration S] [--adaptive]
Needs scipy (pip install scipy) for the scipy column; prints medians.
"""
import argparse
import json
import math
import os
import re
import statistics
import subprocess
import sys
import tempfile
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def run(cmd):
    t0 = time.perf_counter()
    p = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    if p.returncode != 0:
        sys.exit(f"{' '.join(cmd)} failed:\n{p.stdout}{p.stderr}")
    return wall, p.stdout


def handwritten_peaks(out):
    m = re.search(r"peaks \|r\| ([^;]+);", out)
    return [float(x) for x in m.group(1).split()]


# ---- the model in Python, equation for equation as in models/ema.ema ----
PI = math.pi
N1, N2 = 2.5, 2.0
N3 = 2 * PI / 5e-3
STAGES = [
    dict(j=5.0e-5 / N1**2, c=2.0e4 / N1**2, d=2.0 / N1**2, df=1e-3 / N1**2, n=N1, b=1.0e-3 * N1, ef=0.98, eb=0.98),
    dict(j=(2.0e-4 + 2.4e-4) / N2**2, c=5.0e4 / N2**2, d=5.0 / N2**2, df=3e-3 / N2**2, n=N2, b=2.0e-3 * N2, ef=0.98, eb=0.98),
    dict(j=2.0 / N3**2, c=2.0e8 / N3**2, d=4.0e3 / N3**2, df=5e-3, n=N3, b=10e-6 * N3, ef=0.90, eb=0.85),
]


def deadzone(x, w):
    h = 0.5 * w
    return x - h if x > h else (x + h if x < -h else 0.0)


def sign(x):
    return 1.0 if x > 0 else (-1.0 if x < 0 else 0.0)


def sat(x, lim):
    return max(-lim, min(lim, x))


def spring(s, phi_in, w_in, phi, w):
    return s["c"] * deadzone(phi_in - phi, s["b"]) + s["d"] * (w_in - w)


def accel(s, m, w, m_next):
    tau = m_next / s["n"]
    driving = 0.5 * (1 + sign(w * tau))
    loss = ((1 / s["ef"] - 1) * driving + (1 - s["eb"]) * (1 - driving)) * abs(tau) * math.tanh(w / 0.2)
    return (m - s["df"] * w - tau - loss) / s["j"]


def smooth(t, t0, w):
    if t <= t0:
        return 0.0
    if t >= t0 + w:
        return 1.0
    return 0.5 * (1 - math.cos(PI * (t - t0) / w))


def x_ref(t):
    return (15e-3 * smooth(t, 2, 0.6) - 30e-3 * smooth(t, 6, 1.2) + 15e-3 * smooth(t, 10, 0.6)
            + 10e-3 * math.sin(PI * (t - 12)) * (smooth(t, 12, 1) - smooth(t, 19, 1)))


def m_hinge(t):
    return (-200 * smooth(t, 0, 0.5) + 120 * math.sin(2 * PI * 0.3 * t)
            + 80 * math.sin(2 * PI * 1.1 * t + 1) + 40 * math.sin(2 * PI * 2.7 * t + 2))


def controller(t, x):
    phi_m, w_m, i_m = x[0], x[1], x[2]
    x_a = x[7] / N3
    r = 1 / (N1 * N2 * N3)
    w_ref = sat(24 * (x_ref(t) - x_a) / r, 420)
    e_w = w_ref - w_m
    i_ref = sat(1.22 * e_w + x[13], 75)
    e_i = i_ref - i_m
    u = sat(2.51 * e_i + x[14], 250)
    return x_a, e_w, e_i, u


def rhs(t, x):
    phi_m, w_m, i_m, p1, w1, p2, w2, p3, w3, x_h, v_h, phi_s, w_s = x[:13]
    x_a, e_w, e_i, u = controller(t, x)
    l = math.sqrt(0.075**2 - x_a**2)
    f_act = 1.0e8 * (x_a - l * phi_s + x_h)
    g1, g2, sc = STAGES
    m1 = spring(g1, phi_m, w_m, p1, w1)
    m2 = spring(g2, p1 / N1, w1 / N1, p2, w2)
    m3 = spring(sc, p2 / N2, w2 / N2, p3, w3)
    k_u = 0.14 * (1 - 0.08 * (i_m / 75) ** 2)
    t_f = (0.08 + 0.04 * math.exp(-(w_m / 2) ** 2)) * math.tanh(w_m / 0.2)
    return [
        w_m,
        (-2.0e-4 * w_m + k_u * i_m + 0.05 * math.sin(24 * phi_m) - t_f - m1) / 5.0e-4,
        (-w_m * k_u - 0.12 * i_m + u) / 0.5e-3,
        w1, accel(g1, m1, w1, m2),
        w2, accel(g2, m2, w2, m3),
        w3, accel(sc, m3, w3, f_act),
        v_h, -(2.0e4 * v_h + 1.0e8 * x_h + f_act) / 10,
        w_s, (-6.5e3 * phi_s + m_hinge(t) - 100 * w_s + f_act * l) / 4,
        95.8 * e_w,
        603 * e_i,
    ]


def scipy_run(duration, bank):
    import numpy as np
    from scipy.integrate import solve_ivp

    ts = bank["sample_time"]
    t_eval = np.arange(0, round(duration / ts) + 1) * ts
    t0 = time.perf_counter()
    sol = solve_ivp(rhs, (0, duration), [0.0] * 15, method="RK45", t_eval=t_eval,
                    first_step=20e-6, max_step=20e-6, rtol=1e10, atol=1e10)
    if not sol.success:
        sys.exit(f"solve_ivp: {sol.message}")
    # The bank on the samples: v = scale (w - offset), x+ = A x + B v, r = C x + D v,
    # started settled (x = (I - A)^-1 B v0) as the runtime does.
    names = [i["name"] for i in bank["inputs"]]
    scale = np.array([i["scale"] for i in bank["inputs"]])
    offset = np.array([i["offset"] for i in bank["inputs"]])
    peaks = []
    samples = []
    for k in range(sol.t.size):
        t, x = sol.t[k], sol.y[:, k]
        x_a, _, _, u = controller(t, x)
        sig = {"y_phi": x[0], "y_w": x[1], "y_I": x[2], "y_x": x_a, "U": u}
        samples.append([sig[n] for n in names])
    w = np.array(samples) / scale
    v = scale * (w - offset)
    m = v.shape[1]
    for res in bank["residuals"]:
        f = res["filter"]
        n = len(f["A"])
        a = np.array(f["A"], dtype=float).reshape(n, n)
        b = np.array(f.get("B", f.get("b")), dtype=float).reshape(n, m)
        c = np.array(f.get("C", f.get("c")), dtype=float).reshape(1, n)
        d = np.array(f.get("D", f.get("d")), dtype=float).reshape(1, m)
        xs = np.linalg.solve(np.eye(n) - a, b @ v[0]) if n else np.zeros(0)
        peak = 0.0
        for k in range(v.shape[0]):
            r = float((c @ xs + d @ v[k])[0])
            peak = max(peak, abs(r))
            xs = a @ xs + b @ v[k]
        peaks.append(peak)
    return time.perf_counter() - t0, peaks


def fdic_variant(tmp, line):
    """models/ema.ema with the Manoeuvre's integrator replaced by `line`."""
    with open(os.path.join(ROOT, "models", "ema.ema")) as f:
        src = f.read()
    head = "scenario Manoeuvre for EmaBenchmark"
    k = src.index(head)
    j = src.index("    integrator ", k)
    e = src.index("\n", j)
    path = os.path.join(tmp, f"ema_{abs(hash(line))}.ema")
    with open(path, "w") as f:
        f.write(src[:j] + "    " + line + src[e:])
    return path


def fdic_samples(fdic, path, d, tmp):
    """(time of the run, {t: (x_a, i_m)}) of one `fdic simulate` with its CSV."""
    csv_path = os.path.join(tmp, "run.csv")
    wall, _ = run([fdic, "simulate", path, "--scenario", "Manoeuvre", "--duration", d, "--csv", csv_path])
    with open(csv_path) as f:
        head = f.readline().strip().split(",")
        ix = head.index(next(h for h in head if h.startswith("clean.y_x")))
        ii = head.index(next(h for h in head if h.startswith("clean.y_I")))
        rows = [line.split(",") for line in f]
    return wall, [(float(r[0]), float(r[ix]), float(r[ii])) for r in rows]


def error_against(ref, got):
    """The largest error in position and current, relative to their peaks."""
    px = max(abs(r[1]) for r in ref)
    pi = max(abs(r[2]) for r in ref)
    ex = max(abs(a[1] - b[1]) for a, b in zip(ref, got)) / px
    ei = max(abs(a[2] - b[2]) for a, b in zip(ref, got)) / pi
    return max(ex, ei)


def adaptive(args):
    import numpy as np
    from scipy.integrate import solve_ivp

    run(["cargo", "build", "--release", "--quiet", "--bin", "fdic"])
    fdic = os.path.join(ROOT, "target", "release", "fdic")
    d = str(args.duration)
    print(f"EMA benchmark, {d} s simulated, bank PaperFast at 10 kHz in the loop; errors against fdic radau rtol 1e-11")
    with tempfile.TemporaryDirectory() as tmp:
        ref_path = fdic_variant(tmp, "integrator radau, rtol = 1e-11, atol = 1e-14, max_step = 0.1 [ms];")
        _, ref = fdic_samples(fdic, ref_path, d, tmp)
        ts = ref[1][0] - ref[0][0]
        for rtol, atol in [(1e-6, 1e-9), (1e-9, 1e-12)]:
            path = fdic_variant(tmp, f"integrator radau, rtol = {rtol}, atol = {atol};")
            walls = []
            for _ in range(args.runs):
                w, _ = run([fdic, "simulate", path, "--scenario", "Manoeuvre", "--duration", d])
                walls.append(w)
            _, got = fdic_samples(fdic, path, d, tmp)
            mf = statistics.median(walls)
            ef = error_against(ref, got)
            print(f"  rtol {rtol:g}: fdic radau     {mf:8.3f} s (median of {args.runs}, whole process)  error {ef:.2e}")
            for method in ["LSODA", "Radau"]:
                # scipy's Radau is slow: a shorter run, its time scaled.
                sd = args.duration if method == "LSODA" else (args.scipy_duration or args.duration)
                t_eval = np.arange(0, round(sd / ts) + 1) * ts
                t0 = time.perf_counter()
                sol = solve_ivp(rhs, (0, sd), [0.0] * 15, method=method, t_eval=t_eval, rtol=rtol, atol=atol)
                wall = (time.perf_counter() - t0) * args.duration / sd
                if not sol.success:
                    print(f"    scipy {method}: {sol.message}")
                    continue
                got_s = [(t, sol.y[7, k] / N3, sol.y[2, k]) for k, t in enumerate(sol.t)]
                es = error_against(ref[: len(got_s)], got_s)
                window = ""
                if sd != args.duration:
                    window = f" (a {sd:g} s run, time scaled; fdic's error over it {error_against(ref[: len(got_s)], got[: len(got_s)]):.2e})"
                print(f"  rtol {rtol:g}: scipy {method:<8} {wall:8.3f} s  error {es:.2e}  ({method} / fdic = {wall / mf:.1f}){window}")


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--duration", type=float, default=20.0, help="simulated seconds (default 20)")
    ap.add_argument("--runs", type=int, default=3, help="runs of fdic and of the hand-written Rust (median)")
    ap.add_argument("--scipy-duration", type=float, default=None,
                    help="simulated seconds for scipy (default: --duration); its time is scaled to --duration")
    ap.add_argument("--adaptive", action="store_true", help="compare the error-controlled integrators with scipy's LSODA and Radau")
    args = ap.parse_args()
    if args.adaptive:
        adaptive(args)
        return
    run(["cargo", "build", "--release", "--quiet", "--bin", "fdic", "--example", "ema_handwritten"])
    fdic = os.path.join(ROOT, "target", "release", "fdic")
    hand = os.path.join(ROOT, "target", "release", "examples", "ema_handwritten")
    d = str(args.duration)
    tf, th = [], []
    keep = tempfile.TemporaryDirectory()
    model = fdic_variant(keep.name, "integrator rk4, step = 20 [us];")
    for _ in range(args.runs):
        w, out_f = run([fdic, "simulate", model, "--scenario", "Manoeuvre", "--duration", d, "--no-events"])
        tf.append(w)
        w, out_h = run([hand, d])
        th.append(w)
    # The check: fdic's residuals at full precision from its CSV (a run
    # outside the timing), against the hand-written peaks.
    with tempfile.TemporaryDirectory() as tmp:
        csv_path = os.path.join(tmp, "run.csv")
        run([fdic, "simulate", model, "--scenario", "Manoeuvre", "--duration", d, "--no-events",
             "--csv", csv_path])
        with open(csv_path) as f:
            head = f.readline().strip().split(",")
            cols = [i for i, h in enumerate(head) if re.fullmatch(r"r\d+", h)]
            pf = [0.0] * len(cols)
            for line in f:
                cells = line.split(",")
                for k, i in enumerate(cols):
                    pf[k] = max(pf[k], abs(float(cells[i])))
    ph = handwritten_peaks(out_h)
    rel = max(abs(a - b) / max(abs(a), abs(b), 1e-300) for a, b in zip(pf, ph))
    if rel > 1e-4:
        sys.exit(f"fdic and the hand-written Rust disagree: peaks {pf} against {ph}")
    print(f"EMA benchmark, {args.duration} s simulated, RK4 at 20 us, bank PaperFast at 10 kHz in the loop")
    print(f"  peaks |r| (fdic): {[f'{p:.6g}' for p in pf]}; the hand-written Rust's differ by {rel:.1e} relative")
    mf, mh = statistics.median(tf), statistics.median(th)
    print(f"  fdic simulate        {mf:8.3f} s  (median of {args.runs}, whole process)")
    print(f"  hand-written Rust    {mh:8.3f} s  (median of {args.runs}, whole process; fdic / hand-written = {mf / mh:.2f})")
    try:
        import scipy  # noqa: F401
    except ImportError:
        print("  scipy: not installed (pip install scipy)")
        return
    with tempfile.TemporaryDirectory() as tmp:
        run([fdic, "synthesize", "models/ema.ema", "--spec", "PaperFast", "--out", tmp])
        with open(os.path.join(tmp, "PaperFast.bank.json")) as f:
            bank = json.load(f)
    sd = args.scipy_duration or args.duration
    ws, ps = scipy_run(sd, bank)
    scaled = ws * args.duration / sd
    note = "" if sd == args.duration else f", {sd} s run scaled by {args.duration / sd:g}"
    if sd == args.duration:
        for a, b in zip(pf, ps):
            if abs(a - b) > 1e-3 * max(abs(a), abs(b)) + 1e-12:
                print(f"  warning: scipy's peaks {ps} differ from fdic's {pf} by more than 1e-3")
    print(f"  scipy solve_ivp      {scaled:8.3f} s  (one run{note}; scipy / fdic = {scaled / mf:.1f})")


if __name__ == "__main__":
    main()
