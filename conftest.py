"""Settings shared by every test suite of the repository.

Property tests are derandomized so that a CI run is reproducible; run
``HYPOTHESIS_PROFILE=explore make test`` to draw new examples.

The test plugin (``tests/fixtures/sosbox-testplugin``) is registered for the
run without being installed: its ``src`` directory holds the package and a
prebuilt ``sosbox_testplugin-0.1.0.dist-info`` (METADATA, entry_points.txt).
``pythonpath`` in pyproject.toml puts that directory on ``sys.path``, and
:func:`pytest_configure` on ``PYTHONPATH`` for the subprocesses the tests
start, so the plugin is found through its ``sosbox`` entry point like an
installed one, and the user's environment is left as it was.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest
from hypothesis import settings

settings.register_profile("sosbox", derandomize=True, print_blob=True)
settings.register_profile("explore", derandomize=False, print_blob=True)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "sosbox"))

#: The directory holding the test plugin's package and its dist-info.
TEST_PLUGIN_PATH = (
    Path(__file__).resolve().parent / "tests" / "fixtures" / "sosbox-testplugin" / "src"
)


def pytest_configure(config: pytest.Config) -> None:
    """Put the test plugin on ``PYTHONPATH`` for subprocesses (``sys.path``: pyproject.toml)."""
    entries = [p for p in os.environ.get("PYTHONPATH", "").split(os.pathsep) if p]
    if str(TEST_PLUGIN_PATH) not in entries:
        os.environ["PYTHONPATH"] = os.pathsep.join([str(TEST_PLUGIN_PATH), *entries])
