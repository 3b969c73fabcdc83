"""``sosbox map --config``: one ``[backend_options.NAME]`` table per backend.

``max_iter = 0`` makes Clarabel fail its start-up self-check (a BackendError
naming it): the error shows the table reached Clarabel, its absence that the
table was left alone when another backend was chosen.
"""

from __future__ import annotations

import json
from pathlib import Path

from cli_support import run_sosbox

CONFIG = """\
min_size = 0.05
[backend_options.clarabel]
max_iter = 0
[backend_options.scs]
max_iters = 20000
"""


def test_each_backend_gets_its_own_table(data2d: tuple[Path, Path], tmp_path: Path) -> None:
    ranges, _ = data2d
    config = tmp_path / "settings.toml"
    config.write_text(CONFIG)
    out = tmp_path / "scs.json"
    args = ("map", ranges, "--beacon", "A", "--config", config, "--quiet")
    ok = run_sosbox(*args, "--backend", "scs", "-o", out)
    assert ok.returncode == 0, ok.stderr
    doc = json.loads(out.read_text())
    assert doc["settings"]["backend"] == "scs"
    assert doc["settings"]["backend_options"]["scs"] == {"max_iters": 20000}
    broken = tmp_path / "clarabel.json"
    failed = run_sosbox(*args, "--backend", "clarabel", "-o", broken)
    assert failed.returncode == 2
    assert failed.stderr.startswith("sosbox: error: backend 'clarabel': solver gave a wrong")
    assert failed.stderr.count("\n") == 1 and not broken.exists()


def test_a_table_for_an_unregistered_backend_is_named(
    data2d: tuple[Path, Path], tmp_path: Path
) -> None:
    ranges, _ = data2d
    config = tmp_path / "settings.toml"
    config.write_text("[backend_options.clarabl]\nmax_iter = 5\n")
    run = run_sosbox("map", ranges, "--config", config, "--quiet")
    assert run.returncode == 2
    assert run.stderr.startswith(
        "sosbox: error: backend_options: [backend_options.clarabl]: no backend of that name "
        "is registered; did you mean 'clarabel'? (registered backends: auto, batched, clarabel, "
        "cvxpy, scs, separable"
    )
