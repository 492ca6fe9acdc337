"""Every `python` block of docs/python.md runs, in order, in one namespace,
from the repository's root (tests/docs.rs leaves these blocks to us)."""

import os
import re

ROOT = os.path.normpath(os.path.join(os.path.dirname(__file__), "..", "..", ".."))


def blocks(text):
    return re.findall(r"^```python\n(.*?)^```", text, flags=re.S | re.M)


def test_docs_python_page_runs(capsys):
    text = open(os.path.join(ROOT, "docs", "python.md")).read()
    code = blocks(text)
    assert len(code) >= 8
    old = os.getcwd()
    os.chdir(ROOT)
    try:
        ns = {"__name__": "docs_python"}
        for k, c in enumerate(code):
            exec(compile(c, f"docs/python.md block {k + 1}", "exec"), ns)
    finally:
        os.chdir(old)
