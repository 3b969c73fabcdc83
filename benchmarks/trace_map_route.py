"""The route of ``sosbox map``'s arguments through the files, from the command to the search.

Runs ``sosbox map`` on one Plaza1 beacon (a coarse ``--min-size``: a second or
so) under :func:`sys.setprofile` and records every call the range plugin makes
into sosbox or the plugin, from entering ``sosbox_range.cli.map_command.run``
until the core ``sosbox.search`` is entered; each call of a function by a
function is counted once (a loop over the rows of a file is one visit; a check
made again elsewhere counts again), and nothing run by an import.  The files of those calls, in
order, with consecutive calls in one file merged, are the *stays*; a stay in a
file visited before is a *return*.  Generated code (dataclass ``__init__``),
comprehensions and lambdas are left out (they run in the file of their
caller), and so are property getters (attribute reads) and the lazy attributes
of ``sosbox.plugin_api`` (run by an import).

    .venv/bin/python benchmarks/trace_map_route.py             # this checkout
    .venv/bin/python benchmarks/trace_map_route.py --rev 9b537af  # and a commit's

With ``--rev`` the sources of ``src/`` and ``plugins/*/src`` at that commit are
exported (``git archive``) and traced the same way, first.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tarfile
import tempfile
from pathlib import Path
from types import FrameType
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
SOURCES = ("src", "plugins/sosbox-range/src", "plugins/sosbox-paper/src")
PACKAGES = ("sosbox", "sosbox_range")
SKIPPED = {"<listcomp>", "<dictcomp>", "<setcomp>", "<genexpr>", "<lambda>", "<module>"}


def _module(frame: FrameType) -> str:
    return str(frame.f_globals.get("__name__", ""))


def _ours(frame: FrameType | None) -> bool:
    return frame is not None and _module(frame).split(".")[0] in PACKAGES


def _is_property(frame: FrameType) -> bool:
    """Whether ``frame`` runs a property getter (an attribute read, not a call)."""
    owner, _, name = frame.f_code.co_qualname.rpartition(".")
    cls = frame.f_globals.get(owner) if owner and "." not in owner else None
    return isinstance(getattr(cls, name, None) if cls is not None else None, property)


def _importing(frame: FrameType) -> bool:
    """Whether ``frame`` runs for an import (a module body up its stack)."""
    up: FrameType | None = frame.f_back
    while up is not None:
        if up.f_code.co_name == "<module>" and up.f_globals.get("__name__") != "__main__":
            return True
        up = up.f_back
    return False


def trace(args: list[str]) -> list[str]:
    """The ``module:function`` calls on the route of ``sosbox map args``, in order."""
    from sosbox.cli.main import main

    route: list[str] = []
    seen: set[Any] = set()
    state = {"on": False, "done": False}

    def profile(frame: FrameType, event: str, arg: Any) -> None:
        if event != "call" or state["done"]:
            return
        code, module = frame.f_code, _module(frame)
        if not state["on"]:
            state["on"] = module == "sosbox_range.cli.map_command" and code.co_name == "run"
        caller = frame.f_back
        edge = (None if caller is None else caller.f_code, code)
        if not state["on"] or edge in seen or not _ours(frame) or code.co_name in SKIPPED:
            return
        if code.co_filename.startswith("<") or module == "sosbox.lazy" or _importing(frame):
            return
        if _is_property(frame):
            return
        seen.add(edge)
        is_run = module == "sosbox_range.cli.map_command" and code.co_name == "run"
        if is_run or (caller is not None and _module(caller).startswith("sosbox_range")):
            route.append(f"{module}:{code.co_name}")
        if module == "sosbox.api" and code.co_name == "search":
            state["done"] = True

    sys.setprofile(profile)
    try:
        main(["map", *args])
    finally:
        sys.setprofile(None)
    return route


def stays_of(route: list[str]) -> list[tuple[str, list[str]]]:
    """The stays of a route of ``module:function`` calls: ``(module, functions)``."""
    stays: list[tuple[str, list[str]]] = []
    for call in route:
        module, function = call.split(":")
        if stays and stays[-1][0] == module:
            stays[-1][1].append(function)
        else:
            stays.append((module, [function]))
    return stays


def figures(route: list[str]) -> tuple[int, int, int]:
    """``(stays, files, returns)`` of a route of ``module:function`` calls."""
    stays = [m for m, _ in stays_of(route)]
    returns = sum(m in stays[:k] for k, m in enumerate(stays))
    return len(stays), len(set(stays)), returns


def _map_args(out: Path) -> list[str]:
    data = ROOT / "plugins/sosbox-range/src/sosbox_range/data/plaza1"
    return [
        str(data / "ranges.csv"),
        "--beacon",
        "5",
        "--error-bound",
        "4",
        "--outliers",
        "0.1",
        "--min-size",
        "50",
        "-q",
        "-o",
        str(out / "map.json"),
    ]


def report(label: str, verbose: bool) -> None:
    """Trace this interpreter's sosbox and print the figures under ``label``."""
    with tempfile.TemporaryDirectory() as tmp:
        route = trace(_map_args(Path(tmp)))
    stays, files, returns = figures(route)
    print(f"{label}: {stays} stays in {files} files, {returns} returns")
    if verbose:
        seen: set[str] = set()
        for module, functions in stays_of(route):
            mark = "  (return)" if module in seen else ""
            seen.add(module)
            print(f"  {module}: {', '.join(functions)}{mark}")


def _at_revision(rev: str, verbose: bool) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        archive = subprocess.run(
            ["git", "-C", str(ROOT), "archive", rev, *SOURCES], check=True, capture_output=True
        ).stdout
        tar = Path(tmp) / "src.tar"
        tar.write_bytes(archive)
        with tarfile.open(tar) as fh:
            fh.extractall(tmp, filter="data")
        env = dict(os.environ, PYTHONPATH=os.pathsep.join(str(Path(tmp) / s) for s in SOURCES))
        cmd = [sys.executable, __file__, "--label", rev, *(["-v"] if verbose else [])]
        subprocess.run(cmd, env=env, check=True)


def main() -> None:
    """Print the route figures of this checkout (and of ``--rev`` first)."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--rev", help="also trace the sources of this git revision")
    p.add_argument("--label", default="this checkout", help=argparse.SUPPRESS)
    p.add_argument("-v", "--verbose", action="store_true", help="print every stay")
    args = p.parse_args()
    if args.rev:
        _at_revision(args.rev, args.verbose)
    report(args.label, args.verbose)


if __name__ == "__main__":
    main()
