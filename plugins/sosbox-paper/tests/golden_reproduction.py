"""The digest of ``sosbox reproduce --quick``'s results.json, times left out.

Recorded at the commit before the range plugin was reorganised into packages,
on the newest and on the oldest supported numpy/scipy (the same digest on
both); ``test_reproduce.py`` compares a run with it::

    python plugins/sosbox-paper/tests/golden_reproduction.py   # prints this environment's digest
"""

from __future__ import annotations

import hashlib
import json
import sys
import tempfile
from pathlib import Path
from typing import Any

import numpy as np
import scipy

#: Members that hold times, not results.
TIMES = ("elapsed", "cputime")

#: The digest of the quick run's results.json (numpy 2.4.6 / scipy 1.17.1 and 1.26.0 / 1.11.0).
#: 674f089e39781756 until an ambiguous beacon's JSON gained its ``hull`` (every other
#: value of the file unchanged, checked member by member).
DIGEST = "d573ca4e3849f932"


def _strip(value: Any) -> Any:
    if isinstance(value, dict):
        return {k: _strip(v) for k, v in value.items() if k not in TIMES}
    if isinstance(value, list):
        return [_strip(v) for v in value]
    return value


def digest(results: Path) -> str:
    """SHA-256 (16 hex digits) of the canonical JSON of ``results`` without its times."""
    document = json.loads(results.read_text())
    text = json.dumps(_strip(document), sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def environment() -> str:
    """numpy and scipy's versions, for the message of a mismatch."""
    return f"numpy-{np.__version__}/scipy-{scipy.__version__}"


if __name__ == "__main__":
    from sosbox_paper.reproduce import reproduce

    with tempfile.TemporaryDirectory() as tmp:
        reproduce(Path(tmp), quick=True)
        print(environment(), digest(Path(tmp) / "results.json"), file=sys.stderr)
