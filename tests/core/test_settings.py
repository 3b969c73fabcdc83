"""Settings: defaults < TOML file < overrides; unknown keys and invalid values refused."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import sosbox
from sosbox import ConfigError, QuadraticConstraint, Settings
from sosbox.core.settings import load_toml

DEFAULTS: dict[str, Any] = {
    "backend": "auto",
    "backend_options": {},
    "split": "quad",
    "fallback_split": "offset",
    "outlier_fraction": 0.0,
    "min_size": 0.01,
    "min_width": None,
    "verify": "margin",
    "max_boxes": 2_000_000,
    "time_budget": None,
    "on_backend_error": "stop",
    "record_explored": False,
    "inner_boxes": True,
}


def _write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "sosbox.toml"
    path.write_text(text, encoding="utf-8")
    return path


def test_defaults_and_json_round_trip() -> None:
    settings = Settings()
    assert settings.to_dict() == DEFAULTS
    assert json.loads(json.dumps(settings.to_dict())) == DEFAULTS
    assert Settings.from_mapping(settings.to_dict()) == settings


def test_toml_file_is_loaded(tmp_path: Path) -> None:
    path = _write(
        tmp_path,
        """
backend = "scs"
split = "bisect-longest"
fallback_split = "none"
outlier_fraction = 0.25
min_size = 1e-3
verify = "exact"
max_boxes = 5000
time_budget = 12.5
on_backend_error = "undecided"
record_explored = true
inner_boxes = false

[backend_options]
eps_abs = 1e-7
max_iters = 500

[map]
error_bound = 4.0
""",
    )
    search, extra = load_toml(path, sections=["map"])
    assert extra == {"map": {"error_bound": 4.0}}
    settings = Settings.from_mapping(search, source=str(path))
    assert settings.to_dict() == {
        "backend": "scs",
        "backend_options": {"eps_abs": 1e-7, "max_iters": 500},
        "split": "bisect-longest",
        "fallback_split": None,
        "outlier_fraction": 0.25,
        "min_size": 1e-3,
        "min_width": None,
        "verify": "exact",
        "max_boxes": 5000,
        "time_budget": 12.5,
        "on_backend_error": "undecided",
        "record_explored": True,
        "inner_boxes": False,
    }
    assert settings.budget(10) == 2


def test_precedence_defaults_file_overrides(tmp_path: Path) -> None:
    path = _write(tmp_path, 'split = "offset"\nmin_size = 0.5\nmax_boxes = 77\n')
    search, _ = load_toml(path)
    from_file = Settings.from_mapping(search)
    final = from_file.updated({"min_size": 0.125, "outlier_fraction": 0.1})
    assert final.split == "offset"  # file beats default
    assert final.max_boxes == 77  # file
    assert final.min_size == 0.125  # override beats file
    assert final.outlier_fraction == 0.1  # override beats default
    assert final.backend == "auto" and final.verify == "margin"  # defaults
    # ... and the same chain through search(): settings=file, keywords=overrides.
    fam = _tiny_family()
    result = sosbox.search(
        fam, np.array([[0.0, 1.0]]), ([-2.0], [2.0]), settings=from_file, min_size=0.125
    )
    assert result.settings["split"] == "offset" and result.settings["max_boxes"] == 77
    assert result.settings["min_size"] == 0.125


def _tiny_family() -> QuadraticConstraint:
    import sympy

    x, p, r = sympy.symbols("x p r")
    return QuadraticConstraint("tiny", (x,), (p, r), r**2 - (x - p) ** 2)


@pytest.mark.parametrize(
    ("text", "fragment"),
    [
        ("min_sise = 0.1\n", "'min_sise'"),
        ("[extra]\nfoo = 1\n", "'extra'"),
        ("map = 3\n", "'map'"),
    ],
)
def test_unknown_keys_are_refused(tmp_path: Path, text: str, fragment: str) -> None:
    path = _write(tmp_path, text)
    with pytest.raises(ConfigError) as info:
        load_toml(path)
    assert fragment in str(info.value) and str(path) in str(info.value)
    # The message lists the valid settings.
    assert "min_size" in str(info.value)


def test_plugin_sections_must_be_tables(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match=r"\[map\] must be a table"):
        load_toml(_write(tmp_path, "map = 3\n"), sections=["map"])


def test_unknown_override_is_refused() -> None:
    with pytest.raises(ConfigError, match="overrides: unknown setting 'budget'"):
        Settings().updated({"budget": 3})
    with pytest.raises(ConfigError, match="unknown setting"):
        Settings.from_mapping({"Backend": "scs"})


@pytest.mark.parametrize(
    ("changes", "fragment"),
    [
        ({"outlier_fraction": 1.0}, "outlier_fraction"),
        ({"outlier_fraction": -0.1}, "outlier_fraction"),
        ({"outlier_fraction": float("nan")}, "outlier_fraction"),
        ({"outlier_fraction": "0.1"}, "outlier_fraction"),
        ({"outlier_fraction": True}, "outlier_fraction"),
        ({"min_size": 0.0}, "min_size"),
        ({"min_size": -1.0}, "min_size"),
        ({"min_size": float("inf")}, "min_size"),
        ({"verify": "fast"}, "verify"),
        ({"max_boxes": 0}, "max_boxes"),
        ({"max_boxes": 1.5}, "max_boxes"),
        ({"max_boxes": True}, "max_boxes"),
        ({"time_budget": 0}, "time_budget"),
        ({"time_budget": -3.0}, "time_budget"),
        ({"time_budget": "soon"}, "time_budget"),
        ({"backend": ""}, "backend"),
        ({"backend": 3}, "backend"),
        ({"backend_options": [1, 2]}, "backend_options"),
    ],
)
def test_invalid_values_are_refused(changes: dict[str, Any], fragment: str) -> None:
    with pytest.raises(ConfigError, match=fragment):
        Settings.from_mapping(changes)


@pytest.mark.parametrize(
    ("changes", "fragment"),
    [
        ({"split": None}, "split"),
        ({"split": 3}, "split"),
        ({"fallback_split": 3}, "fallback_split"),
        ({"record_explored": "no"}, "record_explored"),
        ({"record_explored": None}, "record_explored"),
        ({"inner_boxes": "yes"}, "inner_boxes"),
        ({"inner_boxes": 1}, "inner_boxes"),
    ],
)
def test_names_and_flags_are_type_checked(changes: dict[str, Any], fragment: str) -> None:
    """A split name must be a name and ``record_explored`` a boolean, refused up front."""
    with pytest.raises(ConfigError, match=fragment):
        Settings.from_mapping(changes)


@pytest.mark.parametrize("value", ['"no"', "1"])
def test_record_explored_must_be_a_boolean(tmp_path: Path, value: str) -> None:
    """``record_explored = "no"`` would otherwise silently turn recording on."""
    with pytest.raises(ConfigError, match="record_explored"):
        load_toml(_write(tmp_path, f"record_explored = {value}\n"))


@pytest.mark.parametrize(
    ("text", "fragment"),
    [
        ("outlier_fraction = 1.5\n", "outlier_fraction"),
        ('verify = "fast"\n', "verify"),
        ("max_boxes = 1e6\n", "max_boxes"),
        ("min_size = \n", "invalid TOML"),
        ("[backend_options\n", "invalid TOML"),
        ("backend_options = 3\n", "backend_options"),
    ],
)
def test_invalid_files_are_refused(tmp_path: Path, text: str, fragment: str) -> None:
    with pytest.raises(ConfigError, match=fragment):
        load_toml(_write(tmp_path, text))


def test_missing_file_is_a_config_error(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="cannot read config file"):
        load_toml(tmp_path / "absent.toml")


def test_budget_is_the_floor_of_the_fraction() -> None:
    assert Settings(outlier_fraction=0.3).budget(10) == 3  # 0.3 * 10 = 2.9999999999999996
    assert Settings(outlier_fraction=0.1).budget(9) == 0
    assert Settings(outlier_fraction=0.1).budget(902) == 90
    assert Settings().budget(1000) == 0


def test_fallback_none_disables_the_fallback() -> None:
    assert Settings(fallback_split="none").fallback_split is None
    assert Settings(fallback_split="").fallback_split is None
    assert Settings(fallback_split=None).fallback_split is None


def test_search_keyword_fallback_none_disables_the_fallback() -> None:
    """``search(..., fallback_split=None)``: the documented way to disable it (Settings docs)."""
    fam = _tiny_family()
    result = sosbox.search(fam, np.array([[0.0, 1.0]]), ([-2.0], [2.0]), fallback_split=None)
    assert result.settings["fallback_split"] is None
