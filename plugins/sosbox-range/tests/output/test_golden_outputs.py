"""``sosbox map``'s results are bit-identical to the ones recorded before the renovation.

The digests (``golden_digests.json``) were recorded by ``golden_outputs.py`` at
the commit before the range plugin was reorganised into packages; a
reorganisation that changes a result, even in the last bit, fails here.  A
change meant to alter results regenerates the table in the same commit.
"""

from __future__ import annotations

from pathlib import Path

import pytest
from golden_outputs import cases, environment, recorded, run_case

TABLES = recorded()


@pytest.mark.parametrize("name", sorted(cases()))
def test_map_json_is_bit_identical_to_the_recorded_run(name: str, tmp_path: Path) -> None:
    table = TABLES.get(environment())
    if table is None:
        pytest.skip(f"no digests recorded for {environment()} (recorded: {', '.join(TABLES)})")
    assert run_case(name, tmp_path) == table[name]


def test_every_case_has_a_digest_in_every_table() -> None:
    assert TABLES
    for key, table in TABLES.items():
        assert sorted(table) == sorted(cases()), key
