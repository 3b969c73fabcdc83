"""Settings shared by every test suite of the repository.

Property tests are derandomized so that a CI run is reproducible; run
``HYPOTHESIS_PROFILE=explore make test`` to draw new examples.
"""

from __future__ import annotations

import os

from hypothesis import settings

settings.register_profile("sosbox", derandomize=True, print_blob=True)
settings.register_profile("explore", derandomize=False, print_blob=True)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "sosbox"))
