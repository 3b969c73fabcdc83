"""One set of search flags for every command that searches (``sosbox search``, ``sosbox map``)."""

from __future__ import annotations

import argparse
import json
from dataclasses import fields
from pathlib import Path

import numpy as np
import pytest

from sosbox.cli.main import build_parser, main
from sosbox.cli.search_flags import (
    FLAG_FOR,
    SEARCH_FLAGS,
    add_search_flags,
    apply_overrides,
    settings_overrides,
)
from sosbox.core.settings import Settings
from sosbox.errors import ConfigError

pytest.importorskip("sosbox_range")

#: Settings that are tables, per-axis lists or figure switches, set in the config file only.
CONFIG_ONLY = {"backend_options", "min_width", "record_explored", "inner_boxes"}
GIVEN = [
    "--backend", "scs", "--split", "bisect", "--fallback-split", "none", "--outliers", "0.25",
    "--min-size", "0.5", "--verify", "exact", "--max-boxes", "77", "--time-budget", "9.5",
    "--on-backend-error", "undecided",
]  # fmt: skip
EXPECTED = {
    "backend": "scs",
    "split": "bisect",
    "fallback_split": None,
    "outlier_fraction": 0.25,
    "min_size": 0.5,
    "verify": "exact",
    "max_boxes": 77,
    "time_budget": 9.5,
    "on_backend_error": "undecided",
}


def subparser(name: str) -> argparse.ArgumentParser:
    parser = build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return sub.choices[name]  # type: ignore[no-any-return]


def engine_options(parser: argparse.ArgumentParser) -> dict[str, tuple[object, ...]]:
    """Flag -> (dest, type, choices, metavar, default) of the search-setting flags."""
    flags = set(FLAG_FOR.values())
    return {
        option: (a.dest, a.type, a.choices, a.metavar, a.default)
        for a in parser._actions
        for option in a.option_strings
        if option in flags
    }


def test_every_setting_but_the_config_only_ones_has_a_flag() -> None:
    assert set(FLAG_FOR) == {f.name for f in fields(Settings)} - CONFIG_ONLY


#: ``sosbox map --outliers`` also takes ``auto[:K]`` (a data-tuned budget) and
#: ``--min-size`` ``auto`` (a leaf from the band), so they are its own flags there;
#: they must still exist and mean ``outlier_fraction`` and ``min_size``.
MAP_OWN = {"--outliers", "--min-size"}


def test_search_and_map_expose_the_same_engine_flags() -> None:
    search, mapping = engine_options(subparser("search")), engine_options(subparser("map"))
    assert set(search) == set(FLAG_FOR.values()) == set(mapping)
    assert {k: v for k, v in search.items() if k not in MAP_OWN} == {
        k: v for k, v in mapping.items() if k not in MAP_OWN
    }
    args = subparser("map").parse_args(["m.csv", "--outliers", "0.25", "--min-size", "0.5"])
    assert args.outliers_spec == "0.25" and args.min_size_spec == 0.5


@pytest.mark.parametrize("command", ["search", "map"])
def test_help_shows_every_default(command: str) -> None:
    parser = subparser(command)
    text = " ".join(parser.format_help().split())
    defaults = Settings()
    for spec in SEARCH_FLAGS:
        value = getattr(defaults, spec.field)
        shown = "none" if value is None else str(value)
        action = next(a for a in parser._actions if spec.flag in a.option_strings)
        assert action.help is not None
        if command == "map" and spec.flag in MAP_OWN:  # chosen from the data unless a band is given
            assert f"(default: auto; {shown} with a given --error-bound)" in action.help
            continue
        assert action.help.endswith(f"(default: {shown})")
        assert f"(default: {shown})" in text


def test_flag_values_reach_the_settings() -> None:
    args = subparser("search").parse_args(["fam", "p.csv", "--box", "0", "1", *GIVEN])
    overrides = settings_overrides(args)
    assert overrides == {k: v for k, v in EXPECTED.items() if k != "fallback_split"} | {
        "fallback_split": "none"
    }
    settings = apply_overrides(Settings(), overrides)
    assert {k: getattr(settings, k) for k in EXPECTED} == EXPECTED


def test_flags_not_given_leave_the_config_file_values() -> None:
    args = subparser("search").parse_args(["fam", "p.csv", "--box", "0", "1", "--split", "grid"])
    assert settings_overrides(args) == {"split": "grid"}
    base = Settings(min_size=0.3, split="bisect", verify="exact")
    settings = apply_overrides(base, settings_overrides(args))
    assert (settings.split, settings.min_size, settings.verify) == ("grid", 0.3, "exact")


def test_an_invalid_value_names_its_flag() -> None:
    with pytest.raises(ConfigError, match=r"^--min-size: min_size must be > 0"):
        apply_overrides(Settings(), {"min_size": 0.0})
    with pytest.raises(ConfigError, match=r"^--outliers: outlier_fraction must be in \[0, 1\)"):
        apply_overrides(Settings(), {"outlier_fraction": 1.0})
    with pytest.raises(ConfigError, match=r"^record_explored: record_explored must be true"):
        apply_overrides(Settings(), {"record_explored": "yes"})


@pytest.mark.parametrize("command", ["search", "map"])
def test_a_choice_outside_the_list_is_refused_by_the_parser(
    command: str, capsys: pytest.CaptureFixture[str]
) -> None:
    with pytest.raises(SystemExit) as exit_:
        main([command, "x.csv", "--verify", "exactly"])
    assert exit_.value.code == 2
    assert "--verify: invalid choice: 'exactly'" in capsys.readouterr().err


def test_include_and_help_overrides() -> None:
    parser = argparse.ArgumentParser()
    add_search_flags(parser, include=["min_size", "verify"], help={"min_size": "stop at 5%"})
    options = {o for a in parser._actions for o in a.option_strings}
    assert options == {"-h", "--help", "--min-size", "--verify"}
    assert "stop at 5% (default: 0.01)" in " ".join(parser.format_help().split())
    assert settings_overrides(parser.parse_args(["--verify", "exact"])) == {"verify": "exact"}
    with pytest.raises(ValueError, match="no search flag sets 'record_explored'"):
        add_search_flags(argparse.ArgumentParser(), include=["record_explored"])


def test_map_passes_the_new_flags_to_its_search(tmp_path: Path) -> None:
    """``--verify`` and ``--on-backend-error`` (missing from ``sosbox map`` before) take effect."""
    beacon = np.array([1.25, -0.75])
    angles = np.linspace(0.0, 2 * np.pi, 12, endpoint=False)
    robots = 6.0 * np.column_stack([np.cos(angles), np.sin(angles)])
    r = np.linalg.norm(robots - beacon, axis=1)
    rows = [f"A,{x!r},{y!r},{d!r}" for (x, y), d in zip(robots.tolist(), r.tolist(), strict=True)]
    data = tmp_path / "ranges.csv"
    data.write_text("beacon_id,robot_x,robot_y,range\n" + "\n".join(rows) + "\n")
    out = tmp_path / "out.json"
    argv = ["map", str(data), "-o", str(out), "--quiet", "--min-size", "0.5", "--model", "range"]
    argv += ["--error-bound", "0"]  # exact: a search of a few boxes
    flags = ["--verify", "exact", "--on-backend-error", "undecided", "--max-boxes", "500"]
    assert main([*argv, *flags]) == 0
    settings = json.loads(out.read_text())["settings"]
    assert (settings["verify"], settings["on_backend_error"]) == ("exact", "undecided")
    assert (settings["max_boxes"], settings["min_size"]) == (500, 0.5)
    assert main([*argv, "--max-boxes", "0"]) == 2
