#!/usr/bin/env python3
"""The validation page in a real browser: headless Chromium loads the page
`fdic validate --html` writes for the EMA (a short campaign), and the check
is on what the browser built: the DOM has the two tables and one plot per
scenario (each an <svg> with its polylines), the thresholds in the table
are those of the JSON report, and a screenshot of the page renders (not a
blank image).

Usage: python3 scripts/check_validation_page.py [--fdic target/release/fdic] [--out target]
Needs `chromium` on the PATH (Debian: apt-get install chromium).
"""
import argparse
import json
import os
import re
import shutil
import subprocess
import sys
import zlib

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def png_pixels_vary(path):
    """Whether the PNG's decoded rows are not all one colour (stdlib only)."""
    with open(path, "rb") as f:
        data = f.read()
    if data[:8] != b"\x89PNG\r\n\x1a\n":
        return False
    pos, idat = 8, b""
    while pos < len(data):
        n = int.from_bytes(data[pos:pos + 4], "big")
        kind = data[pos + 4:pos + 8]
        if kind == b"IDAT":
            idat += data[pos + 8:pos + 8 + n]
        pos += 12 + n
    raw = zlib.decompress(idat)
    # Distinct byte values well beyond a blank page's two or three.
    return len(set(raw[: 4_000_000])) > 16


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--fdic", default=os.path.join(ROOT, "target", "release", "fdic"))
    ap.add_argument("--out", default=os.path.join(ROOT, "target"))
    args = ap.parse_args()
    browser = shutil.which("chromium") or shutil.which("chromium-browser")
    if not browser:
        sys.exit("chromium is not installed (apt-get install chromium)")
    page = os.path.join(args.out, "validation.html")
    shot = os.path.join(args.out, "validation.png")
    cmd = [args.fdic, "validate", os.path.join(ROOT, "models", "ema.ema"), "--spec", "PaperFast",
           "--runs", "1", "--duration", "3", "--format", "json", "--html", page]
    p = subprocess.run(cmd, capture_output=True, text=True)
    if not os.path.exists(page):
        sys.exit(f"no page written: {p.stderr}")
    rep = json.loads(p.stdout)
    flags = ["--headless=new", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage",
             "--window-size=1100,3000"]
    dom = subprocess.run([browser, *flags, "--dump-dom", "file://" + page], capture_output=True,
                         text=True, timeout=120).stdout
    scenarios = len(rep["fault_cases"]) + len(rep["fault_free"])
    problems = []
    if dom.count("<svg") != scenarios:
        problems.append(f"{dom.count('<svg')} plots in the DOM, {scenarios} scenarios")
    if dom.count("<path") < scenarios * len(rep["residuals"]):
        problems.append("plots without their lines")
    if dom.count("<table") != 2:
        problems.append(f"{dom.count('<table')} tables")
    table = dom[dom.find('id="thresholds"'):]
    table = table[: table.find("</table>")]
    cells = re.findall(r"<td>([^<]*)</td>", table)
    for t in rep["thresholds"]:
        if not any(c and abs(float(c) - t) <= 1e-6 * abs(t) for c in cells if re.fullmatch(r"[-+0-9.e]+", c)):
            problems.append(f"threshold {t} not in the page's table")
    subprocess.run([browser, *flags, "--screenshot=" + shot, "file://" + page], capture_output=True,
                   timeout=120)
    if not os.path.exists(shot) or os.path.getsize(shot) < 20_000 or not png_pixels_vary(shot):
        problems.append("the screenshot is missing or blank")
    if problems:
        sys.exit("validation page: " + "; ".join(problems))
    print(f"validation page: {scenarios} plots, 2 tables, thresholds as in the JSON; rendered to {shot}")


if __name__ == "__main__":
    main()
