"""Run every script in examples/ as a user would and check what it prints.

Also run the Python blocks of docs/tutorial.md in order, in one fresh
interpreter, and compare what they print with their ``# ->`` comments; the
same for the blocks of docs/howto-constraint-plugin.md marked
``<!-- docs-test: run -->`` on the line before (the others are files of the
plugin the reader writes).
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
EXAMPLES = ROOT / "examples"
TUTORIAL = ROOT / "docs" / "tutorial.md"
HOWTO = ROOT / "docs" / "howto-constraint-plugin.md"

#: Lines (or line prefixes) each example must print.
EXPECTED: dict[str, list[str]] = {
    "custom_constraint.py": [
        "separable: False",
        "the reflector satisfies every echo: True",
        "best box: [",
        "stop reason: exhausted;",
        "contains truth: True",
        "exact verification gives the same leaves: True",
    ],
    "map_in_parallel.py": [
        "beacon 0: ok, box [[",
        "the same boxes as jobs=1: True",
    ],
    "custom_backend.py": [
        "backends: auto, ",
        "one certificate: sign -1, eps",
        "diagonal-dominance certificates rejected by the core: 0",
        "bad option -> ConfigError: backend 'diagonal-dominance': unknown option 'tolerance'",
    ],
    "subtree_search.py": [
        "split after ",
        "same leaves as the serial search: True",
        "same clusters and best box: True",
        "same counters: True",
        "best box: (",
        "capped search: stop reason max_boxes, truth covered: True",
    ],
}


def test_every_example_has_expectations() -> None:
    scripts = sorted(p.name for p in EXAMPLES.glob("*.py"))
    assert scripts == sorted(EXPECTED)


@pytest.mark.parametrize("name", sorted(EXPECTED))
def test_example_runs(name: str) -> None:
    env = {**os.environ, "PYTHONHASHSEED": "0"}
    proc = subprocess.run(
        [sys.executable, str(EXAMPLES / name)],
        capture_output=True,
        text=True,
        timeout=120,
        cwd=EXAMPLES.parent,
        env=env,
        check=False,
    )
    assert proc.returncode == 0, f"{name} failed:\n{proc.stdout}\n{proc.stderr}"
    lines = proc.stdout.splitlines()
    for expected in EXPECTED[name]:
        assert any(line.startswith(expected) for line in lines), (
            f"{name}: no line starting with {expected!r} in:\n{proc.stdout}"
        )
    if name == "custom_backend.py":
        listed = next(line for line in lines if line.startswith("backends: "))
        assert "diagonal-dominance" in listed.split(": ", 1)[1].split(", ")
        rows = {line.split()[0]: line.split() for line in lines if line.split()[-1:] == ["True"]}
        assert set(rows) >= {"auto", "clarabel", "diagonal-dominance"}
        # Sound but weaker: never fewer undecided problems than the exact closed form.
        assert int(rows["diagonal-dominance"][4]) >= int(rows["auto"][4])


#: Executes the ```python blocks of a Markdown file given as argv[1] (with
#: argv[2] "marked": only those marked ``<!-- docs-test: run -->``) in one
#: namespace and prints "MISMATCH ..." for each ``# ->`` comment (continued by
#: ``#     ...`` lines) that differs from the corresponding printed line.
_DOC_RUNNER = r"""
import contextlib, io, pathlib, re, sys
text = pathlib.Path(sys.argv[1]).read_text()
namespace = {"__name__": "__tutorial__"}
blocks = re.findall(r"(<!-- docs-test: run -->\n)?```python\n(.*?)```", text, re.S)
if sys.argv[2:] == ["marked"]:
    blocks = [b for b in blocks if b[0]]
for i, (_, code) in enumerate(blocks):
    expected = []
    for line in code.splitlines():
        match = re.search(r"# -> (.*)$", line)
        if match:
            expected.append(match.group(1).strip())
        elif expected and line.lstrip().startswith("#     "):
            expected[-1] += " " + line.lstrip()[6:].strip()
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        exec(compile(code, f"{sys.argv[1]} block {i}", "exec"), namespace)
    got = [g.strip() for g in out.getvalue().splitlines()]
    for k, want in enumerate(expected):
        have = got[k] if k < len(got) else "<nothing printed>"
        if have != want:
            print(f"MISMATCH block {i} line {k}: expected {want!r}, got {have!r}")
print(f"DONE {len(blocks)}")
"""


def test_tutorial_code_blocks() -> None:
    proc = subprocess.run(
        [sys.executable, "-c", _DOC_RUNNER, str(TUTORIAL)],
        capture_output=True,
        text=True,
        timeout=300,
        cwd=ROOT,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr
    assert "MISMATCH" not in proc.stdout, proc.stdout
    assert re.search(r"DONE \d+$", proc.stdout.rstrip())


def test_constraint_howto_code_blocks() -> None:
    """The how-to's runnable blocks: the known-point check catches the reversed cone."""
    proc = subprocess.run(
        [sys.executable, "-c", _DOC_RUNNER, str(HOWTO), "marked"],
        capture_output=True,
        text=True,
        timeout=300,
        cwd=ROOT,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr
    assert "MISMATCH" not in proc.stdout, proc.stdout
    assert proc.stdout.rstrip().endswith("DONE 4")


def test_readme_python_example() -> None:
    """The README's "From Python" block runs and finds the beacon."""
    text = (ROOT / "README.md").read_text()
    start = text.index("```python\n") + len("```python\n")
    code = text[start : text.index("```", start)]
    proc = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=False
    )
    assert proc.returncode == 0, proc.stderr
    # It prints the best box's corners and whether the box holds the beacon (3.3, -7.1).
    corners = [tuple(map(float, c.split(","))) for c in re.findall(r"\(([^)]*)\)", proc.stdout)]
    assert len(corners) == 2 and proc.stdout.split()[-1] == "True", proc.stdout
    (x0, y0), (x1, y1) = corners
    assert x0 <= 3.3 <= x1 and y0 <= -7.1 <= y1
    assert (x1 - x0) * (y1 - y0) <= 2 * 0.01
