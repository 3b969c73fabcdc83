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
from sosbox_range.models.range_models import ExactRange, ScaledRange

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
    assert isinstance(run.options.model, ExactRange)
    assert stated("--model") == "range"
    assert float(stated("--error-bound")) == 0.0
    assert stated("--method") == run.options.method == "sosbox"
    assert int(stated("--jobs")) == run.jobs == 1
    assert run.beacons is None and stated("--beacon") == "every beacon of the file"
    assert run.options.box is None and stated("--box") == "derived from each beacon's ranges"
    outliers = float(stated("--outliers"))
    assert outliers == run.options.settings.outlier_fraction


def test_stated_scale_defaults_are_those_of_the_scale_model() -> None:
    model = resolve({}, model=ModelFlags(model="scale")).options.model
    assert isinstance(model, ScaledRange)
    assert tuple(map(float, stated("--scale-interval").split())) == model.scale_interval
    assert float(stated("--scale-resolution")) == model.scale_resolution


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
