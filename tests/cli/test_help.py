"""Help that teaches: every option of every command has help with its default, every
command's help ends with worked examples, and the defaults it states are the real ones.

The commands are those of the full parser, plugin commands included (``sosbox
map``, ``sosbox calibrate``, ``sosbox reproduce`` when their plugins are
installed): a plugin command without help for an option fails here too.
"""

from __future__ import annotations

import argparse
import re
import shlex
from pathlib import Path
from typing import Any

import pytest
from cli_run_support import run_sosbox

from sosbox.cli.main import build_parser
from sosbox.cli.search_flags import FLAG_FOR, SEARCH_FLAGS
from sosbox.core.settings import Settings

#: Actions that take no value: their default (off) goes without saying.
_SWITCHES = (
    argparse._StoreTrueAction,
    argparse._StoreFalseAction,
    argparse._StoreConstAction,
    argparse._CountAction,
    argparse._HelpAction,
    argparse._VersionAction,
)
_DEFAULT = re.compile(r"default: ([^,;)]+)")


def _commands() -> dict[str, argparse.ArgumentParser]:
    parser = build_parser()
    (sub,) = (a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return {"sosbox": parser, **{f"sosbox {n}": p for n, p in sub.choices.items()}}


COMMANDS = _commands()


def problems(parser: argparse.ArgumentParser) -> list[str]:
    """What the help of ``parser`` lacks: option help, stated defaults, examples."""
    out = []
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction | argparse._HelpAction):
            continue
        name = "/".join(action.option_strings) or str(action.metavar or action.dest)
        text = action.help or ""
        if not text.strip() or text == argparse.SUPPRESS:
            out.append(f"{name}: no help")
        elif (
            action.option_strings
            and not action.required
            and not isinstance(action, _SWITCHES)
            and not _DEFAULT.search(text)
        ):
            out.append(f"{name}: the help does not state the default")
    epilog = parser.epilog or ""
    examples = [line for line in epilog.splitlines() if line.startswith("  sosbox ")]
    if not epilog.startswith("examples:\n") or len(examples) < 2:
        out.append("the help does not end with an examples section of two or more commands")
    return out


def stated_default(action: argparse.Action) -> str:
    """The last ``default: X`` of the action's help (what ``--help`` claims)."""
    found = _DEFAULT.findall(action.help or "")
    assert found, f"{action.option_strings}: no default stated"
    return str(found[-1]).strip()


#: Flags named like a search flag that mean something of their own command.
_OWN_FLAGS = {("sosbox locate", "--outliers"), ("sosbox locate", "--min-size")}  # per epoch


def _default_with_a_band(action: argparse.Action) -> str:
    """The stated default, or for ``sosbox map``'s data-chosen ones (``default: auto; X with a
    given --error-bound``) the ``X`` of a run whose band is given: the Settings default."""
    found = re.findall(r"default: auto; ([^,;)]+) with a given --error-bound", action.help or "")
    return str(found[0]).strip() if found else stated_default(action)


def _shown(value: Any) -> str:
    if value is None:
        return "none"
    if isinstance(value, list | tuple):
        return " ".join(map(_shown, value))
    return f"{value:g}" if isinstance(value, float) else str(value)


def same(stated: str, value: Any) -> bool:
    """``stated`` (help text) says ``value``: equal numbers, or equal words."""
    try:
        return [float(w) for w in stated.split()] == [float(w) for w in _shown(value).split()]
    except ValueError:
        return stated == _shown(value)


def test_every_command_is_walked() -> None:
    assert {"sosbox", "sosbox plugins", "sosbox search"} <= set(COMMANDS)


@pytest.mark.parametrize("command", sorted(COMMANDS))
def test_every_option_has_help_with_its_default_and_the_help_ends_with_examples(
    command: str,
) -> None:
    parser = COMMANDS[command]
    assert problems(parser) == []
    text = parser.format_help()
    assert text.rstrip().endswith(parser.epilog.rstrip())  # type: ignore[union-attr]
    assert "\nexamples:\n  " in text  # line breaks kept: RawDescriptionHelpFormatter


def test_the_checker_finds_what_is_missing() -> None:
    parser = argparse.ArgumentParser(epilog="examples:\n  sosbox one\n")
    parser.add_argument("file")
    parser.add_argument("--size", type=float, help="the size")
    parser.add_argument("--fast", action="store_true", help="go fast")
    assert not same("0.01", 0.1) and same("0.0", 0) and same("0.8 1.2", (0.8, 1.2))
    joined = example_commands("examples:\n  # a comment\n  sosbox a --x 1 \\\n    --y 2  # why\n")
    assert joined == [["a", "--x", "1", "--y", "2"]]
    assert problems(parser) == [
        "file: no help",
        "--size: the help does not state the default",
        "the help does not end with an examples section of two or more commands",
    ]


@pytest.mark.parametrize("command", sorted(COMMANDS))
def test_stated_defaults_of_settings_flags_are_the_settings_defaults(command: str) -> None:
    defaults = Settings()
    flag_field = {flag: field for field, flag in FLAG_FOR.items()}
    for action in COMMANDS[command]._actions:
        for flag in action.option_strings:
            if flag in flag_field and (command, flag) not in _OWN_FLAGS:
                value = getattr(defaults, flag_field[flag])
                assert same(_default_with_a_band(action), value), flag


@pytest.mark.parametrize("command", sorted(COMMANDS))
def test_stated_defaults_of_argparse_defaults_are_those_defaults(command: str) -> None:
    for action in COMMANDS[command]._actions:
        if action.option_strings and action.default not in (None, False, argparse.SUPPRESS):
            assert same(stated_default(action), action.default), action.option_strings


def test_every_search_flag_is_stated_with_the_settings_default() -> None:
    for spec in SEARCH_FLAGS:
        assert spec.default == getattr(Settings(), spec.field)
    search = COMMANDS["sosbox search"]
    flags = {f for a in search._actions for f in a.option_strings}
    assert set(FLAG_FOR.values()) <= flags


def test_the_search_examples_run_as_printed(tmp_path: Path) -> None:
    """The commands of ``sosbox search --help``, in order, in an empty directory."""
    if "range2d" not in run_sosbox("plugins").stdout:
        pytest.skip("the examples use range2d, of the range plugin, which is not installed")
    epilog = COMMANDS["sosbox search"].epilog or ""
    lines = [line.strip() for line in epilog.splitlines() if line.startswith("  ")]
    lines = [line for line in lines if not line.startswith("#")]
    (tmp_path / "settings.toml").write_text("min_size = 0.05\n[backend_options.scs]\n")
    printf = lines.pop(0)
    match = re.fullmatch(r"printf '(.*)' > ranges\.csv", printf)
    assert match, printf
    (tmp_path / "ranges.csv").write_text(match.group(1).replace("\\n", "\n"))
    for line in lines:
        args = line.split()
        assert args[0] == "sosbox"
        run = run_sosbox(*args[1:], cwd=tmp_path)
        assert run.returncode == 0, (line, run.stderr)
        assert "best box: lo=" in run.stdout
    assert (tmp_path / "result.json").is_file()


def example_commands(epilog: str) -> list[list[str]]:
    """The ``sosbox ...`` commands of an epilog (continuation lines joined), split as by a shell."""
    text = re.sub(r"\\\n\s*", " ", epilog)
    commands = []
    for line in text.splitlines():
        if line.strip().startswith("sosbox "):
            commands.append(shlex.split(line.strip(), comments=True)[1:])
    return commands


@pytest.mark.parametrize("command", sorted(COMMANDS))
def test_every_example_parses_with_the_command_s_flags(command: str) -> None:
    examples = example_commands(COMMANDS[command].epilog or "")
    assert len(examples) >= 2
    for args in examples:
        if "--help" in args:
            continue
        parsed = build_parser().parse_args([a.replace("$D", "plaza1") for a in args])
        assert callable(parsed.handler), args
