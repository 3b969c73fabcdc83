"""'Did you mean' for mistyped names: flags, subcommands, choices, settings and registry names.

Every answer stays one ``sosbox: error:`` line with exit status 2; a name
close to no valid one gets the message it always had.
"""

from __future__ import annotations

import pytest
from bad_input_support import assert_refused, run_in_process

from sosbox.core.settings import Settings
from sosbox.core.suggest import close_match, did_you_mean, unknown_name
from sosbox.errors import ConfigError, PluginError
from sosbox.plugins.manager import get_registry

BACKENDS = "auto, batched, clarabel, cvxpy, scs, separable"


def test_the_closest_name_is_suggested_and_far_ones_are_not() -> None:
    names = ["min_size", "min_width", "max_boxes"]
    assert close_match("min_sise", names) == "min_size"
    assert close_match("min_widht", names) == "min_width"
    assert close_match("frobnicate", names) is None
    assert did_you_mean("max_box", names) == "; did you mean 'max_boxes'?"
    assert did_you_mean("--min-sise", ["--min-size"], quote=False) == "; did you mean --min-size?"
    assert did_you_mean("zzz", names) == ""
    head, rest = "unknown thing 'min_sise'", "valid: a, b"
    assert unknown_name(head, "min_sise", names, rest) == (
        "unknown thing 'min_sise'; did you mean 'min_size'? (valid: a, b)"
    )
    assert unknown_name(head, "zzz", names, rest) == "unknown thing 'min_sise'; valid: a, b"


@pytest.mark.parametrize(
    ("table", "name", "expected"),
    [
        ("backends", "clarabl", "unknown backend 'clarabl'; did you mean 'clarabel'? (available:"),
        ("backends", "sc", "unknown backend 'sc'; did you mean 'scs'? (available:"),
        ("splits", "quadd", "unknown split strategy 'quadd'; did you mean 'quad'? (available:"),
        ("families", "range2", "unknown constraint family 'range2'; did you mean 'range2d'?"),
        ("backends", "mosek", "unknown backend 'mosek'; available: auto, "),
    ],
)
def test_registry_lookups_suggest_the_registered_name(table: str, name: str, expected: str) -> None:
    with pytest.raises(PluginError) as info:
        getattr(get_registry(), table).get(name)
    assert str(info.value).startswith(expected)


def test_the_registry_lists_every_name_after_the_suggestion() -> None:
    with pytest.raises(PluginError) as info:
        get_registry().backends.get("clarabl")
    listed = str(info.value).partition("(available: ")[2].rstrip(")").split(", ")
    assert listed == sorted(get_registry().backends.records)
    assert all(name in listed for name in BACKENDS.split(", "))


def test_settings_keys_are_suggested() -> None:
    with pytest.raises(ConfigError) as info:
        Settings.from_mapping({"outlier_fraktion": 0.1}, source="s.toml")
    assert str(info.value).startswith(
        "s.toml: unknown setting 'outlier_fraktion'; did you mean 'outlier_fraction'? "
        "(valid settings: backend, backend_options, "
    )


@pytest.mark.parametrize(
    ("argv", "expected"),
    [
        (["mpa"], "argument COMMAND: invalid choice: 'mpa'; did you mean 'map'? (choose from"),
        (["serach"], "invalid choice: 'serach'; did you mean 'search'?"),
        (["plugins", "--verbsoe"], "unrecognized arguments: --verbsoe; did you mean --verbose?"),
        (["--versoin", "plugins"], "unrecognized arguments: --versoin; did you mean --version?"),
        (
            ["search", "range2d", "p.csv", "--box", "0", "0", "1", "1", "--max-boxs=5"],
            "unrecognized arguments: --max-boxs=5; did you mean --max-boxes?",
        ),
        (["map", "r.csv", "--trajectroy", "t.csv"], "did you mean --trajectory?"),
        (["map", "r.csv", "--format", "jsonn"], "'jsonn'; did you mean 'json'? (choose from"),
    ],
)
def test_command_line_typos_get_a_suggestion_in_one_line(
    argv: list[str], expected: str, capsys: pytest.CaptureFixture[str]
) -> None:
    assert_refused(*run_in_process(argv[0], argv[1:], capsys), expected)


@pytest.mark.parametrize(
    ("argv", "expected"),
    [
        (["xyzzy"], "argument COMMAND: invalid choice: 'xyzzy' (choose from 'plugins', "),
        (["plugins", "--frobnicate"], "unrecognized arguments: --frobnicate"),
        (["search", "x", "p.csv", "--box", "0", "1", "--qqq"], "unrecognized arguments: --qqq"),
    ],
)
def test_far_typos_keep_argparse_s_message(
    argv: list[str], expected: str, capsys: pytest.CaptureFixture[str]
) -> None:
    status, lines = run_in_process(argv[0], argv[1:], capsys)
    assert_refused(status, lines, expected)
    assert "did you mean" not in lines[0]
