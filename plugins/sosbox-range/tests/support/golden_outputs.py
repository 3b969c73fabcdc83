"""Digests of ``sosbox map``'s JSON for every method and model, recorded before a refactoring.

A refactoring must not change a single bit of a result.  :data:`CASES` runs
every method (the certified search and each point baseline) under every model
(exact, bounded error, unknown scale), in 2D and 3D, plus one Plaza1 beacon
with the demo's settings; :func:`digest` hashes the JSON without what a run
may not repeat (times, the software version).  The recorded digests depend on
the floating-point libraries, so they are kept per numpy/scipy version pair::

    python plugins/sosbox-range/tests/support/golden_outputs.py  # this environment's table

and ``test_golden_outputs.py`` compares a run with the table of its versions.
"""

from __future__ import annotations

import hashlib
import json
import math
import sys
from pathlib import Path
from typing import Any

import numpy as np
import scipy

from sosbox.cli.main import main

PLAZA1 = Path(__file__).resolve().parents[2] / "src" / "sosbox_range" / "data" / "plaza1"
DIGESTS = Path(__file__).resolve().parent / "golden_digests.json"

ROBOTS_2D = [(0.0, 0.0), (6.0, 1.0), (1.0, 7.0), (-4.0, 3.0), (5.0, 6.0), (2.0, -5.0), (-3.0, -4.0)]
ROBOTS_3D = [
    (x, y, z) for (x, y), z in zip(ROBOTS_2D, (0.0, 2.0, -1.0, 3.0, 1.0, -2.0, 2.5), strict=True)
]
BEACONS = {"2d": {"A": (1.3, 2.1), "B": (-2.2, 0.7)}, "3d": {"A": (1.3, 2.1, 0.4)}}
#: Deterministic range errors in [-0.3, 0.3] and one outlier per beacon.
NOISE = (0.21, -0.17, 0.05, -0.29, 0.12, 3.5, -0.08)

METHODS = ("sosbox", "trilat", "lm", "occgrid", "robust-lm")
MODELS: dict[str, list[str]] = {
    "exact": ["--model", "range", "--error-bound", "0", "--outliers", "0.2"],
    "bounded": ["--model", "range", "--error-bound", "0.3", "--outliers", "0.2"],
    "scale": ["--model", "scale", "--error-bound", "0.3", "--outliers", "0.2"],
}


def _ranges(dim: str, scale: float, noisy: bool) -> str:
    robots = ROBOTS_2D if dim == "2d" else ROBOTS_3D
    axes = "xyz"[: len(robots[0])]
    rows = [",".join(["beacon_id", *(f"robot_{a}" for a in axes), "range"])]
    for name, beacon in BEACONS[dim].items():
        for robot, noise in zip(robots, NOISE, strict=True):
            r = (math.dist(robot, beacon) + (noise if noisy else 0.0)) / scale
            rows.append(",".join([name, *map(repr, robot), repr(r)]))
    return "\n".join(rows) + "\n"


def cases() -> dict[str, tuple[dict[str, str], list[str]]]:
    """``name -> (files to write, argv)``: every method x model x dimension, and Plaza1."""
    out: dict[str, tuple[dict[str, str], list[str]]] = {}
    for dim in ("2d", "3d"):
        for model, flags in MODELS.items():
            files = {
                "ranges.csv": _ranges(dim, 1.07 if model == "scale" else 1.0, model != "exact")
            }
            size = "0.05" if dim == "2d" else "0.2"
            for method in METHODS:
                argv = ["ranges.csv", "--method", method, "--min-size", size, *flags]
                out[f"{dim}-{model}-{method}"] = (files, argv)
    plaza = [
        str(PLAZA1 / "ranges.csv"),
        "--trajectory",
        str(PLAZA1 / "trajectory.csv"),
        "--beacon",
        "5",
        "--model",
        "scale",
        "--error-bound",
        "1",
        "--outliers",
        "auto",
        "--min-size",
        "0.05",
    ]
    out["plaza1-beacon5-demo"] = ({}, plaza)
    return out


def _strip(value: Any) -> Any:
    """The JSON without times, the software version and absolute data paths."""
    if isinstance(value, dict):
        return {
            k: _strip(v)
            for k, v in value.items()
            if k not in ("timing", "elapsed", "software", "measurements", "trajectory")
        }
    if isinstance(value, list):
        return [_strip(v) for v in value]
    return value


def digest(document: dict[str, Any]) -> str:
    """SHA-256 (first 16 hex digits) of the canonical JSON of :func:`_strip`'s view."""
    text = json.dumps(_strip(document), sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def run_case(name: str, workdir: Path) -> str:
    """Run case ``name`` in ``workdir``; the digest of its JSON."""
    files, argv = cases()[name]
    for file, content in files.items():
        (workdir / file).write_text(content)
    out = workdir / f"{name}.json"
    paths = [str(workdir / a) if a in files else a for a in argv]
    status = main(["map", *paths, "--quiet", "-o", str(out)])
    if status not in (0, 1):
        raise AssertionError(f"{name}: sosbox map exited {status}")
    document: dict[str, Any] = json.loads(out.read_text())
    return digest(document)


def environment() -> str:
    """The key of the digest table: numpy and scipy's versions."""
    return f"numpy-{np.__version__}/scipy-{scipy.__version__}"


def recorded() -> dict[str, dict[str, str]]:
    """Every recorded table, by :func:`environment` key."""
    tables: dict[str, dict[str, str]] = json.loads(DIGESTS.read_text())
    return tables


if __name__ == "__main__":
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        table = {name: run_case(name, Path(tmp)) for name in cases()}
    tables = recorded() if DIGESTS.exists() else {}
    tables[environment()] = table
    DIGESTS.write_text(json.dumps(tables, indent=2, sort_keys=True) + "\n")
    print(f"{len(table)} digests for {environment()} -> {DIGESTS}", file=sys.stderr)
