#!/usr/bin/env python3
"""Write docs/schemas/*.schema.json: the JSON Schema (draft 2020-12 subset:
type, properties, required, items, additionalProperties) of every
`--format json` output of fdic and of the bank files, inferred from the
outputs on every shipped model and then kept as the contract.

A field present in every sample is required; a field that is sometimes null
is nullable; numbers that can be non-finite are written by fdic as the
strings "inf", "-inf", "nan", so a number field that ever held one of them
accepts a string too. `tests/schemas.rs` validates the outputs of every
model against these files (a change of format must regenerate them, which
shows in review).

Run: python3 scripts/gen_json_schemas.py   (builds fdic in release mode)
"""

import argparse
import glob
import json
import os
import subprocess
import tempfile

ROOT = os.path.normpath(os.path.join(os.path.dirname(__file__), ".."))
OUT = os.path.join(ROOT, "docs", "schemas")


INFEASIBLE = """transfer T (s) "two faults on one channel" {
    input d : disturbance;
    input f1 : fault;
    input f2 : fault;
    input f3 : fault;
    output y1, y2;
    G = [1/(s+1), 1/(s+1), 1/(s+1), 0;
         0, 0, 0, 1/(s+2)];
}
fdi S for T "infeasible rows" {
    signature [1, 0, 0; 0, 1, 1; 0, 0, 1];
}
transfer Z (s) "a fault channel with a zero at DC" {
    input f1, f2 : fault;
    output y1, y2;
    G = [s/(s+1), 0;
         (s+2)/(s+3), 1];
}
fdi SZ for Z "f1 alone strongly at DC (decided by the strong bound)" {
    signature [1, 0];
    detection strong at 0;
    stability_degree -3;
}
"""

# A row infeasible numerically (a filter exists in exact arithmetic, too
# ill-conditioned to keep its decoupling in double precision): the
# 22-state flight-size bench model with one such row.
NUMERICAL_ROW = """
fdi N for Flight22 "strong at DC: exists, too ill-conditioned" {
    signature [1, 0, 1, 1, 0, 1, 0, 1];
    detection strong at 0;
    stability_degree -5;
}
"""


def numerical_sample():
    text = open(os.path.join(ROOT, "benches", "models", "flight22.ema")).read()
    return text[: text.index("fdi Flight22Strong")] + NUMERICAL_ROW


def fdic(*args):
    r = subprocess.run([os.path.join(ROOT, "target", "release", "fdic"), *args], cwd=ROOT,
                       capture_output=True, text=True)
    return r.stdout


def kind(v):
    if v is None:
        return "null"
    if isinstance(v, bool):
        return "boolean"
    if isinstance(v, int):
        return "integer"
    if isinstance(v, float):
        return "number"
    if isinstance(v, str):
        return "string"
    if isinstance(v, list):
        return "array"
    return "object"


def infer(samples):
    types = set(kind(s) for s in samples)
    if "integer" in types and "number" in types:
        types.discard("integer")
    schema = {}
    objs = [s for s in samples if isinstance(s, dict)]
    arrs = [s for s in samples if isinstance(s, list)]
    if objs:
        keys = sorted(set(k for o in objs for k in o))
        schema["properties"] = {k: infer([o[k] for o in objs if k in o]) for k in keys}
        schema["required"] = [k for k in keys if all(k in o for o in objs)]
        schema["additionalProperties"] = False
    if arrs:
        items = [x for a in arrs for x in a]
        if items:
            schema["items"] = infer(items)
    if types == {"null"}:
        return {}  # only ever null in the samples: no constraint
    nonfinite = {"inf", "-inf", "nan"}
    strings = [x for x in samples if isinstance(x, str)]
    if "number" in types or "integer" in types:
        # fdic writes non-finite numbers as "inf", "-inf", "nan".
        if all(x in nonfinite for x in strings):
            types.discard("string")
        types.discard("integer")
        types.add("number")
        rest = sorted(types - {"number"})
        number = {"anyOf": [{"type": "number"}, {"enum": sorted(nonfinite)}]}
        if not rest and not objs and not arrs:
            return number
        schema["anyOf"] = number["anyOf"] + [{"type": t} for t in rest]
        return schema
    t = sorted(types)
    schema["type"] = t[0] if len(t) == 1 else t
    return schema


def models():
    files = ["models/ema.ema"] + sorted(glob.glob("models/examples/*.ema", root_dir=ROOT))
    out = []
    for f in files:
        j = json.loads(fdic("check", f, "--format", "json") or "null")
        out.append((f, j))
    return out


def write(name, title, samples):
    s = infer(samples)
    s = {"$schema": "https://json-schema.org/draft/2020-12/schema",
         "$id": f"https://fdic.invalid/schemas/{name}.schema.json", "title": title, **s}
    with open(os.path.join(OUT, f"{name}.schema.json"), "w") as fh:
        json.dump(s, fh, indent=1, sort_keys=False)
        fh.write("\n")


def main():
    argparse.ArgumentParser(description="Regenerate docs/schemas from fdic's outputs on every shipped model.").parse_args()
    subprocess.run(["cargo", "build", "--release", "-q"], cwd=ROOT, check=True)
    os.makedirs(OUT, exist_ok=True)
    checks, lins, insps, analyses, banks1, banks2, sparse = [], [], [], [], [], [], []
    for f, c in models():
        checks.append(c)
        a = fdic("analyze", f, "--format", "json")
        if a:
            analyses.append(json.loads(a))
        for b in c.get("models", []):
            name = b["name"]
            lj = fdic("linearize", f, "--model", name, "--format", "json")
            if lj:
                lins.append(json.loads(lj))
            sj = fdic("linearize", f, "--model", name, "--format", "json", "--sparse")
            if sj:
                sparse.append(json.loads(sj))
            ij = fdic("inspect", f, "--model", name, "--format", "json")
            if ij:
                insps.append(json.loads(ij))
        for s in c.get("fdi_specifications", []):
            spec = s["name"] if isinstance(s, dict) else s
            with tempfile.TemporaryDirectory() as d:
                fdic("synthesize", f, "--spec", spec, "--out", d)
                p1 = os.path.join(d, f"{spec}.json")
                p2 = os.path.join(d, f"{spec}.bank.json")
                if os.path.exists(p1):
                    banks1.append(json.load(open(p1)))
                if os.path.exists(p2):
                    banks2.append(json.load(open(p2)))
    # Diagnostics in check's JSON: files with errors and warnings.
    bad = ["model M {\n    parameter gain = 2;\n    state x;\n    der(x) = -gian*x;\n}\n",
           "model M {\n    parameter k = ;\n}\n",
           "model M {\n    state x;\n    der(x) = -x;\n}\nscenario S for M {\n    duration -1 [s];\n}\n",
           "model M {\n    parameter a = 1;\n    state x;\n    der(x) = -a*x;\n}\nmodelset S for M {\n    samples 0;\n}\n",
           "model A {\n    state x;\n    der(x) = -x;\n}\nmodel B {\n    state y;\n    der(y) = -y;\n    operating_point op {\n        y = 1;\n        y = 2;\n    }\n}\n"]
    with tempfile.TemporaryDirectory() as d:
        for k, text in enumerate(bad):
            p = os.path.join(d, f"bad{k}.ema")
            open(p, "w").write(text)
            checks.append(json.loads(fdic("check", p, "--format", "json")))
        # An infeasible row (its explanation and nearest feasible signatures).
        p = os.path.join(d, "infeasible.ema")
        open(p, "w").write(INFEASIBLE)
        analyses.append(json.loads(fdic("analyze", p, "--format", "json")))
        p = os.path.join(d, "numerical.ema")
        open(p, "w").write(numerical_sample())
        analyses.append(json.loads(fdic("analyze", p, "--format", "json")))
    write("check", "fdic check --format json", checks)
    write("linearization", "fdic linearize --format json (fdic.linearization/1)", lins)
    write("linearization-sparse",
          "fdic linearize --format json --sparse (fdic.linearization.sparse/1)", sparse)
    write("inspection", "fdic inspect --format json (fdic.inspection/1)", insps)
    write("analysis", "fdic analyze --format json (a list of fdic.analysis/1)", analyses)
    write("synthesis", "fdic synthesize: SPEC.json (fdic.synthesis/1)", banks1)
    write("bank", "fdic synthesize: SPEC.bank.json (fdic.bank/3)", banks2)
    print(f"{len(checks)} check, {len(lins)} linearize, {len(insps)} inspect, "
          f"{len(analyses)} analyze, {len(banks1)} + {len(banks2)} bank outputs")


if __name__ == "__main__":
    main()
