"""The subprocess runner (from ``tests/cli_run_support.py``) and data of the range tests.

A module of its own (not conftest) so that test modules import it by a name
no other test suite uses.
"""

from __future__ import annotations

import numpy as np
from cli_run_support import Run, run_sosbox

__all__ = ["BEACONS_2D", "Run", "run_sosbox"]

BEACONS_2D = {
    "A": np.array([3.137, -2.281]),
    "B": np.array([-6.412, 4.873]),
    "C": np.array([14.29, 7.613]),
}
