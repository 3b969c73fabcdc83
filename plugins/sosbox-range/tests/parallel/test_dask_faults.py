"""``sosbox map --executor dask`` when the scheduler address or the cluster is bad.

Each case exits with status 2 and one ``sosbox: error:`` line, writes nothing
and leaves its inputs as they were: an address Dask cannot use, one where
nothing answers, one where an HTTP server or a server that speaks first
answers, a refused port, a LocalCluster whose workers die while starting,
and ``--connect-timeout`` / ``[map] connect_timeout`` values that are not a
finite number > 0.  A real scheduler still passes the check.
"""

from __future__ import annotations

import http.server
import math
import socket
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
from bad_input_support import (
    assert_refused_in_process,
    assert_refused_in_subprocess,
    write_file,
)
from test_help_defaults import OPTIONS, stated

from sosbox.plugin_api import ConfigError
from sosbox_range.cli.map_config import resolve
from sosbox_range.parallel.executors import CONNECT_TIMEOUT, start_executor

distributed = pytest.importorskip("distributed")

HEAD = "beacon_id,robot_x,robot_y,range\n"
ROBOTS = [(0.0, 0.0), (3.0, 1.0), (1.0, 4.0), (-2.0, 2.0), (4.0, 4.0), (2.0, -3.0)]
ROWS = "".join(f"a,{x},{y},{math.dist((x, y), (1.0, 1.0))!r}\n" for x, y in ROBOTS)
#: Seconds the cases that wait give a scheduler to answer.
WAIT = 1.5
#: Seconds after which a case counts as hanging (a hang guard, not a speed test).
GUARD = 60.0


@pytest.fixture
def t(tmp_path: Path) -> Path:
    (tmp_path / "ranges.csv").write_text(HEAD + ROWS)
    return tmp_path


def _argv(t: Path, *extra: str) -> list[str]:
    return [
        str(t / "ranges.csv"),
        "--quiet",
        "--max-boxes",
        "200",
        "--executor",
        "dask",
        *extra,
        "-o",
        str(t / "out" / "result.json"),
        "--plot",
        str(t / "out" / "fig.png"),
    ]


class _Server(http.server.ThreadingHTTPServer):
    daemon_threads = True


class _Quiet(http.server.SimpleHTTPRequestHandler):
    """``python -m http.server``, without its log lines on stderr."""

    def log_message(self, format: str, *args: object) -> None:
        pass


class _SpeaksFirst(http.server.BaseHTTPRequestHandler):
    """A server that greets first (as SSH does), then waits."""

    def handle(self) -> None:
        self.wfile.write(b"SSH-2.0-OpenSSH_9.6\r\n")
        self.wfile.flush()
        time.sleep(WAIT * 4)


def _serve(handler: type[http.server.BaseHTTPRequestHandler]) -> Iterator[str]:
    server = _Server(("127.0.0.1", 0), handler)
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    try:
        yield f"tcp://127.0.0.1:{server.server_address[1]}"
    finally:
        server.shutdown()
        server.server_close()


@pytest.fixture
def http_server() -> Iterator[str]:
    yield from _serve(_Quiet)


@pytest.fixture
def greeting_server() -> Iterator[str]:
    yield from _serve(_SpeaksFirst)


@pytest.fixture
def refused() -> str:
    """An address of this machine where nothing listens (a port just freed)."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    return f"tcp://127.0.0.1:{port}"


@pytest.mark.parametrize(
    ("address", "expected"),
    [
        ("not a url", "--scheduler: 'not a url' is not a scheduler address (missing port"),
        ("foo://head:8786", "unknown address scheme 'foo'"),
        ("tcp://head", "missing port number"),
    ],
)
def test_an_address_dask_cannot_use_is_one_line(
    address: str, expected: str, t: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert_refused_in_process("map", _argv(t, "--scheduler", address), t, expected, capsys)


def test_an_http_server_is_one_line_within_the_connect_timeout(http_server: str, t: Path) -> None:
    argv = _argv(t, "--scheduler", http_server, "--connect-timeout", str(WAIT))
    expected = f"no Dask scheduler answered at {http_server} within {WAIT:g} s (--connect-timeout)"
    assert_refused_in_subprocess("map", argv, t, expected)  # a real process: a hang is bounded


def test_a_server_that_speaks_another_protocol_is_one_line(greeting_server: str, t: Path) -> None:
    argv = _argv(t, "--scheduler", greeting_server, "--connect-timeout", str(WAIT))
    expected = f"--scheduler: what answers at {greeting_server} is not a Dask scheduler ("
    assert_refused_in_subprocess("map", argv, t, expected)


def test_a_refused_port_is_one_line(
    refused: str, t: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    argv = _argv(t, "--scheduler", refused, "--connect-timeout", str(WAIT))
    expected = f"--scheduler: cannot reach {refused} within {WAIT:g} s ("  # refused or timed out
    assert_refused_in_process("map", argv, t, expected, capsys)


def test_a_local_cluster_whose_workers_die_while_starting_is_one_line(
    t: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    killer = write_file(t, "die.py", "import os, signal\nos.kill(os.getpid(), signal.SIGKILL)\n")
    monkeypatch.setenv("DASK_DISTRIBUTED__WORKER__PRELOAD", f'["{killer}"]')
    # Dask 2026 reports the dead worker ("...did not start: Nanny failed ..."); Dask 2024.1's
    # nanny restarts it for ever, and the start is abandoned at 3 x --connect-timeout.
    expected = "--executor dask: the LocalCluster of 2 workers did not start"
    assert_refused_in_subprocess("map", _argv(t, "--jobs", "2"), t, expected)


@pytest.mark.parametrize("value", ["0", "-1", "inf", "nan"])
def test_a_connect_timeout_that_is_not_a_finite_positive_number_is_refused(
    value: str, t: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    argv = _argv(t, "--scheduler", "tcp://head:8786", "--connect-timeout", value)
    expected = "--connect-timeout: connect_timeout must be"
    assert_refused_in_process("map", argv, t, expected, capsys)


@pytest.mark.parametrize("value", ['"10"', "0", "-2.5", "inf", "true"])
def test_a_bad_connect_timeout_in_the_config_file_is_refused(
    value: str, t: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    config = write_file(t, "run.toml", f"[map]\nconnect_timeout = {value}\n")
    argv = _argv(t, "--scheduler", "tcp://head:8786", "--config", config)
    expected = "run.toml [map]: connect_timeout must be"
    assert_refused_in_process("map", argv, t, expected, capsys)


def test_the_connect_timeout_flag_overrides_the_file_over_the_default(t: Path) -> None:
    assert resolve({}).connect_timeout == CONNECT_TIMEOUT == 10.0
    assert float(stated("--connect-timeout")) == CONNECT_TIMEOUT  # what --help says
    assert "seconds" in (OPTIONS["--connect-timeout"].help or "")
    config = write_file(t, "run.toml", "[map]\nconnect_timeout = 3\n")
    assert resolve({}, config).connect_timeout == 3.0
    assert resolve({}, config, connect_timeout=0.5).connect_timeout == 0.5
    with pytest.raises(ConfigError, match="--connect-timeout: connect_timeout must be > 0"):
        resolve({}, connect_timeout=0)


def test_a_real_scheduler_passes_the_check() -> None:
    with distributed.LocalCluster(
        n_workers=1, processes=False, threads_per_worker=1, dashboard_address=None
    ) as cluster:
        executor, close, workers = start_executor(
            "dask", scheduler=cluster.scheduler_address, connect_timeout=5.0
        )
        try:
            assert executor is not None and workers == 1
            assert executor.submit(pow, 3, 2).result(timeout=GUARD) == 9
        finally:
            close()
