"""The defaults ``sosbox map --help`` states are what a run without the flag gets.

``sosbox map``'s flags default to None (the config file is merged later), so
the help states the real default in words; these tests resolve a run with
nothing given and compare.  The generic checks (every option has help, every
command has examples) are in the core suite's ``test_help.py``.
"""

from __future__ import annotations

import argparse
import re

import pytest

from sosbox.cli.main import build_parser
from sosbox_range.cli.map_config import ModelFlags, resolve
from sosbox_range.mapping.budget import AUTO_K
from sosbox_range.models.range_models import ScaledRange

_DEFAULT = re.compile(r"default: ([^,;)]+)")


def _map_parser() -> argparse.ArgumentParser:
    parser = build_parser()
    (sub,) = (a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return sub.choices["map"]  # type: ignore[no-any-return]


MAP = _map_parser()
OPTIONS = {flag: action for action in MAP._actions for flag in action.option_strings}


def stated(flag: str) -> str:
    found = _DEFAULT.findall(OPTIONS[flag].help or "")
    assert found, flag
    return str(found[-1]).strip()


def test_stated_defaults_are_those_of_a_run_without_the_flags() -> None:
    run = resolve({})
    assert isinstance(run.options.model, ScaledRange)
    assert stated("--model") == "scale"
    assert stated("--error-bound") == "auto" and "error_bound" in run.options.choose
    assert stated("--min-size") == "auto" and "min_size" in run.options.choose
    assert stated("--scale-resolution") == "auto" and "scale_resolution" in run.options.choose
    assert stated("--outliers") == "auto" and run.options.auto_outliers == AUTO_K
    assert stated("--tighten") == "on" and run.options.tighten and run.options.point_estimate
    assert stated("--method") == run.options.method == "sosbox"
    assert int(stated("--jobs")) == run.jobs == 1
    assert run.beacons is None and stated("--beacon") == "every beacon of the file"
    assert run.options.box is None and stated("--box") == "derived from each beacon's ranges"


def test_stated_defaults_with_a_given_band_are_those_of_that_run() -> None:
    """``--error-bound E``: the second default each help states (0.01, 0.0, off, 0.002)."""
    run = resolve({}, error_bound=0.5)
    assert not run.options.choose and run.options.auto_outliers is None
    assert not run.options.tighten and not run.options.point_estimate
    assert run.options.settings.min_size == 0.01 == _second("--min-size")
    assert run.options.settings.outlier_fraction == 0.0 == _second("--outliers")
    assert isinstance(run.options.model, ScaledRange)
    assert run.options.model.scale_resolution == 0.002 == _second("--scale-resolution")
    assert "off with a given --error-bound" in (OPTIONS["--tighten"].help or "")
    known = resolve({}, model=ModelFlags(scale=0.9)).options  # a known scale: the range model
    assert not isinstance(known.model, ScaledRange) and known.range_scale == 0.9


def _second(flag: str) -> float:
    """The default a help states after ``auto;``: that of a run with a given band."""
    found = re.findall(
        r"default: auto; ([0-9.]+) with a given --error-bound", OPTIONS[flag].help or ""
    )
    assert found, flag
    return float(found[0])


def test_stated_scale_defaults_are_those_of_the_scale_model() -> None:
    model = resolve({}, model=ModelFlags(model="scale")).options.model
    assert isinstance(model, ScaledRange)
    assert tuple(map(float, stated("--scale-interval").split())) == model.scale_interval


def test_the_help_names_the_csv_columns_and_the_units() -> None:
    help_text = next(a.help for a in MAP._actions if a.dest == "measurements")
    for column in ("beacon_id", "robot_x", "robot_y", "robot_z", "range"):
        assert column in (help_text or "")
    assert "metres" in (help_text or "")
    for flag in ("--error-bound", "--box", "--truth"):
        assert "metres" in (OPTIONS[flag].help or ""), flag
    assert "m^2" in (OPTIONS["--min-size"].help or "")
    assert "seconds" in (OPTIONS["--time-budget"].help or "")


def test_the_reference_shows_the_help_sosbox_map_prints(monkeypatch: pytest.MonkeyPatch) -> None:
    from pathlib import Path

    monkeypatch.setenv("COLUMNS", "80")  # argparse wraps to the terminal's width
    printed = _map_parser().format_help()
    reference = (Path(__file__).parents[4] / "docs" / "reference.md").read_text()
    after = reference.split("Options, from `sosbox map --help`:", 1)[1]
    shown = after.split("```text\n", 1)[1].split("```\n", 1)[0]
    assert shown == printed
