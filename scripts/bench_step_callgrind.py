#!/usr/bin/env python3
"""Instructions per `step` of generated C filter banks, with valgrind's
callgrind, against the multiply-add count of the state-space update.

For each bank: `fdic compile --target c`, a harness that calls `<bank>_step`
N times on changing inputs (gcc -O2), `valgrind --tool=callgrind
--toggle-collect=<bank>_step` (only instructions inside the step are
counted), instructions per step = Ir / N. The multiply-add count is what the
state-space update needs with A quasi-triangular: per residual of order n,
sum over rows of (n - first nonzero column) for A, n*m for B, n for C, m for
D; plus m for the input scaling (and, beside it, the count of nonzero
coefficients, which is what the unrolled step executes). The decision logic
(evaluation, threshold, signature match) and the NaN check come on top.

Banks: the EMA paper bank (`models/ema.ema`, `PaperDiscrete`) and the
compliant 9th-order model's bank sampled at 1 kHz (a specification added to
a copy of the model file).

Run: python3 scripts/bench_step_callgrind.py [--steps N]
Needs gcc and valgrind; builds fdic in release mode.
"""

import argparse
import json
import os
import re
import subprocess
import sys

ROOT = os.path.normpath(os.path.join(os.path.dirname(__file__), ".."))
OUT = os.path.join(ROOT, "target", "bench-step")

FULL_SPEC = """
fdi PaperFullDiscrete for EmaSynthesis "the compliant model's bank at 1 kHz" {
    at held;
    signature identity;
    poles -10, -10, -10, -10, -10, -10, -10, -10, -10;
    sample_time 1 [ms];
    discretize zoh;
}
"""


def fdic(*args):
    subprocess.run(["cargo", "run", "--release", "-q", "--", *args], cwd=ROOT, check=True,
                   stdout=subprocess.DEVNULL)


def multiply_adds(bank):
    """(dense, nonzero): the multiply-adds of x <- A x + B v, r = C x + D v
    with A quasi-triangular (below its first subdiagonal A is zero), and
    those with a nonzero coefficient (what the unrolled step executes);
    both plus the m multiplications of the input scaling."""
    m = len(bank["inputs"])
    dense = nonzero = m
    for r in bank["residuals"]:
        f = r["filter"]
        a = f["A"]
        n = len(a)
        for row in a:
            first = next((j for j, x in enumerate(row) if x != 0.0), n)
            dense += n - first
        dense += n * m + n + m
        nonzero += sum(1 for key in "abcd" for row in f[key] for x in row if x != 0.0)
    return dense, nonzero


def state_space_instructions(cg, prefix):
    """Instructions on the source lines of the state-space update (the
    input scaling and the unrolled sums; `callgrind_annotate` per line,
    the sources built with -g): the rest of the step is the NaN check,
    the evaluation and the decision logic."""
    text = subprocess.run(["callgrind_annotate", "--auto=yes", "--show-percs=no", cg],
                          capture_output=True, text=True, check=True).stdout
    upper = prefix.upper()
    total, inside, prev = 0, False, None
    for line in text.splitlines():
        m = re.match(r"^\s*([\d,]+|\.)\s(.*)$", line)
        if not m:
            continue
        ir = 0 if m.group(1) == "." else int(m.group(1).replace(",", ""))
        src = m.group(2)
        if "r = C x + D v, then x <- A x + B v" in src:
            inside = True
        elif inside and f"for (i = 0u; i < {upper}_N_RESIDUALS; ++i)" in src:
            inside = False
        if inside:
            total += ir
        if f"v[k] = {upper}_SCALE[k]" in src:
            total += ir + (prev or 0)
        prev = ir if src.strip().startswith("for (k = 0u;") else None
    return total


def harness(prefix, fields, steps):
    lines = [f'#include "{prefix}.h"', "#include <stdio.h>", "int main(void) {",
             f"    {prefix}_state_t s; {prefix}_input_t in; {prefix}_output_t o;",
             "    unsigned long k; unsigned long seed = 12345u; double acc = 0.0;",
             f"    {prefix}_init(&s);",
             f"    for (k = 0u; k < {steps}u; ++k) {{"]
    for f in fields:
        lines.append("        seed = seed * 1103515245u + 12345u;")
        lines.append(f"        in.{f} = (double)(seed % 1000u) * 1e-3;")
    lines += [f"        {prefix}_step(&s, &in, &o);", "        acc += o.r[0];", "    }",
              '    printf("%g\\n", acc);', "    return 0;", "}"]
    return "\n".join(lines) + "\n"


def bench(model, spec, steps):
    d = os.path.join(OUT, spec)
    os.makedirs(d, exist_ok=True)
    fdic("synthesize", model, "--spec", spec, "--out", d)
    fdic("compile", model, "--spec", spec, "--target", "c", "--out", d)
    bank = json.load(open(os.path.join(d, f"{spec}.bank.json")))
    prefix = [f for f in os.listdir(d) if f.endswith(".h")][0][:-2]
    src = open(os.path.join(d, f"{prefix}.h")).read()
    struct = src.split("typedef struct {", 1)[1].split("}", 1)[0]
    fields = re.findall(r"_real_t (\w+);", struct)
    open(os.path.join(d, "bench.c"), "w").write(harness(prefix, fields, steps))
    exe = os.path.join(d, "bench")
    subprocess.run(["gcc", "-std=c99", "-O2", "-g", "-ffp-contract=off", "-o", exe,
                    os.path.join(d, f"{prefix}.c"), os.path.join(d, "bench.c")], check=True)
    cg = os.path.join(d, "callgrind.out")
    subprocess.run(["valgrind", "--tool=callgrind", f"--callgrind-out-file={cg}",
                    f"--toggle-collect={prefix}_step", exe], check=True,
                   stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    ir = None
    for line in open(cg):
        if line.startswith("summary:") or line.startswith("totals:"):
            ir = int(line.split()[1])
    update = state_space_instructions(cg, prefix) / steps
    orders = [len(r["filter"]["A"]) for r in bank["residuals"]]
    dense, nonzero = multiply_adds(bank)
    return {"bank": spec, "orders": orders, "inputs": len(bank["inputs"]),
            "instructions_per_step": ir / steps, "multiply_adds": dense,
            "nonzero_multiply_adds": nonzero, "ratio": ir / steps / dense,
            "update_instructions_per_step": update, "update_ratio": update / dense,
            "other_instructions_per_step": ir / steps - update}


def main():
    ap = argparse.ArgumentParser(description="Instructions per step of generated C banks (callgrind).")
    ap.add_argument("--steps", type=int, default=100000)
    args = ap.parse_args()
    os.makedirs(OUT, exist_ok=True)
    full = os.path.join(OUT, "ema_full.ema")
    open(full, "w").write(open(os.path.join(ROOT, "models", "ema.ema")).read() + FULL_SPEC)
    rows = [bench("models/ema.ema", "PaperDiscrete", args.steps),
            bench(full, "PaperFullDiscrete", args.steps)]
    print("| bank | orders | inputs | multiply-adds (dense / nonzero) | instructions per step | of which the update | update / multiply-adds | evaluation, decision, checks |")
    print("|---|---|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['bank']} | {r['orders']} | {r['inputs']} | {r['multiply_adds']} / {r['nonzero_multiply_adds']} | "
              f"{r['instructions_per_step']:.0f} | {r['update_instructions_per_step']:.0f} | "
              f"{r['update_ratio']:.2f} | {r['other_instructions_per_step']:.0f} |")
    json.dump(rows, open(os.path.join(OUT, "report.json"), "w"), indent=1)


if __name__ == "__main__":
    sys.exit(main())
