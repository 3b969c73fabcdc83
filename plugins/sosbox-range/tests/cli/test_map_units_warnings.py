"""``sosbox map`` warns, naming the units, when ranges and robot positions disagree in scale."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import synthetic

from sosbox.cli.main import main

BEACON = {"A": np.array([3.1, -2.3])}


def _warnings(tmp_path: Path, capsys: pytest.CaptureFixture[str], factor: float) -> list[str]:
    """The warning lines of an exact-model run whose ranges are ``factor`` times the distances."""
    pos = synthetic.circle(30)
    ranges = {"A": synthetic.ranges(pos, BEACON["A"]) * factor}
    data = synthetic.write_measurements(tmp_path / "ranges.csv", pos, BEACON, ranges)
    argv = ["map", str(data), "--model", "range", "--error-bound", "0.01", "--max-boxes", "300"]
    main([*argv, "-q", "-o", str(tmp_path / "r.json")])
    return [x for x in capsys.readouterr().err.splitlines() if x.startswith("sosbox: warning:")]


def test_ranges_in_centimetres_are_named(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    warnings = _warnings(tmp_path, capsys, 100.0)
    assert any("beacon A: its ranges vary by" in w and "same unit" in w for w in warnings)
    assert any("centimetres" in w and "divide the ranges by 100" in w for w in warnings)


def test_ranges_in_metres_give_no_warning(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert _warnings(tmp_path, capsys, 1.0) == []
