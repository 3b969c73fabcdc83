"""The subprocess runner of the paper tests (the one in ``tests/cli_run_support.py``).

A module of its own (not conftest) so that test modules import it by a name
no other test suite uses.
"""

from __future__ import annotations

from cli_run_support import Run, run_sosbox

__all__ = ["Run", "run_sosbox"]
