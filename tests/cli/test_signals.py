"""SIGTERM ends a command like Ctrl-C: cleanup runs, one line ``sosbox: terminated``, status 143."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path
from typing import Any

import pytest

from sosbox.cli import main as cli_main
from sosbox.plugins.manager import Registry, build_plugin_manager
from sosbox.plugins.records import CliCommand

_SLOW_BACKEND = """
import os, time
from sosbox import hookimpl
from sosbox.backends.base import BackendSpec
from sosbox.backends.separable import make_separable

class Slow:
    name = "slow"

    def __init__(self, inner):
        self.inner = inner

    def decide(self, problems):
        open(os.environ["SOSBOX_SLOW_MARKER"], "a").close()
        time.sleep(0.2)
        return self.inner.decide(problems)

@hookimpl
def sosbox_backends():
    return [BackendSpec("slow", lambda family, options: Slow(make_separable(family, options)))]
"""


def _slow_site(root: Path) -> Path:
    site = root / "site"
    info = site / "slow_backend-1.0.dist-info"
    info.mkdir(parents=True)
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: slow-backend\nVersion: 1.0\n")
    (info / "entry_points.txt").write_text("[sosbox]\nslow = sosbox_fake_slow\n")
    (site / "sosbox_fake_slow.py").write_text(textwrap.dedent(_SLOW_BACKEND))
    return site


def test_sigterm_during_a_search_exits_143_without_a_traceback(tmp_path: Path) -> None:
    work = tmp_path / "work"
    work.mkdir()
    (work / "ranges.csv").write_text(
        "px,py,r\n0,0,5\n10,0,8.0622577\n0,10,6.7082039\n10,10,9.2195\n"
    )
    marker = tmp_path / "searching"
    env = {k: v for k, v in os.environ.items() if not k.startswith("SOSBOX_")}
    env["PYTHONPATH"] = os.pathsep.join([str(_slow_site(tmp_path)), env.get("PYTHONPATH", "")])
    env["SOSBOX_SLOW_MARKER"] = str(marker)
    script = Path(sys.executable).with_name("sosbox")
    command = [str(script)] if script.exists() else [sys.executable, "-m", "sosbox.cli.main"]
    args = ["search", "range2d", "ranges.csv", "--box", "-20", "-20", "20", "20"]
    args += ["--backend", "slow", "--min-size", "1e-12", "-o", "result.json"]
    proc = subprocess.Popen(
        [*command, *args], cwd=work, env=env, stderr=subprocess.PIPE, stdout=subprocess.PIPE
    )
    try:
        deadline = time.monotonic() + 60
        while not marker.exists() and proc.poll() is None and time.monotonic() < deadline:
            time.sleep(0.05)
        assert marker.exists() and proc.poll() is None, "the search did not start"
        proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=60)
    finally:
        proc.kill()
    assert proc.returncode == 143
    assert err.decode() == "sosbox: terminated\n"
    assert sorted(p.name for p in work.iterdir()) == ["ranges.csv"]  # no result, no temporary


def _use_command(monkeypatch: pytest.MonkeyPatch, plugin: str, command: CliCommand) -> None:
    """Make the command line's registry one plugin ``plugin`` with the one ``command``."""
    from sosbox.plugins.hookspecs import hookimpl

    class Commands:
        PLUGIN_NAME = plugin

        @staticmethod
        def sosbox_cli_commands() -> list[CliCommand]:
            return [command]

    Commands.sosbox_cli_commands = hookimpl(Commands.sosbox_cli_commands)  # type: ignore[method-assign]
    registry = Registry(build_plugin_manager(load_entry_points=False, extra=[Commands]))
    monkeypatch.setattr(cli_main, "command_registry", lambda: registry)


def test_sigterm_unwinds_the_command_and_the_handler_is_restored(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    cleaned: list[bool] = []

    def run(args: Any) -> int:
        try:
            os.kill(os.getpid(), signal.SIGTERM)
            time.sleep(10)
            return 0
        finally:
            cleaned.append(True)

    _use_command(
        monkeypatch, "term-test", CliCommand("hang", "wait for a signal", lambda parser: None, run)
    )
    before = signal.getsignal(signal.SIGTERM)
    started = time.monotonic()
    assert cli_main.main(["hang"]) == 143
    assert time.monotonic() - started < 5
    assert cleaned == [True]
    assert capsys.readouterr().err == "sosbox: terminated\n"
    assert signal.getsignal(signal.SIGTERM) is before


def test_a_forked_child_ends_on_sigterm_at_once(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    """Worker processes forked during a command do not inherit the unwinding handler."""
    import multiprocessing

    exitcodes: list[int | None] = []

    def run(args: Any) -> int:
        child = multiprocessing.get_context("fork").Process(target=time.sleep, args=(30,))
        child.start()
        child.terminate()  # at once: before the child could reset any handler itself
        child.join(10)
        exitcodes.append(child.exitcode)
        child.kill()
        return 0

    _use_command(
        monkeypatch, "fork-test", CliCommand("spawn", "fork a child", lambda parser: None, run)
    )
    for _ in range(5):
        assert cli_main.main(["spawn"]) == 0
    assert exitcodes == [-signal.SIGTERM] * 5
    assert capsys.readouterr().err == ""
