"""``backend_options`` per backend: each backend gets its own table, auto's delegates theirs.

The deliberately broken options (``max_iter = 0`` for clarabel, ``max_iters = 1``
for scs) make the solver fail its start-up self-check with a BackendError
naming it: the error shows which backend a table reached, and its absence that
a table was left alone.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest
from cli_run_support import run_sosbox
from test_backend_specs import BOX, FAST, TRUTH, _bilinear, _bilinear_theta

import sosbox
from sosbox import BackendError, ConfigError
from sosbox.backends.options import DELEGATES, options_for
from sosbox.plugins.manager import get_registry

BROKEN_CLARABEL = {"clarabel": {"max_iter": 0}}
BROKEN_SCS = {"scs": {"max_iters": 1}}


def _search(backend: str, options: dict[str, Any]) -> sosbox.SearchResult:
    return sosbox.search(
        _bilinear(), _bilinear_theta(), BOX, backend=backend, backend_options=options, **FAST
    )


def test_the_chosen_backend_gets_its_own_table_and_no_other() -> None:
    for backend in ("scs", "batched"):
        result = _search(backend, BROKEN_CLARABEL)
        assert result.contains(TRUTH)
    with pytest.raises(BackendError, match=r"^backend 'clarabel': solver gave a wrong answer"):
        _search("clarabel", BROKEN_CLARABEL)
    with pytest.raises(BackendError, match=r"^backend 'scs': solver gave a wrong answer"):
        _search("scs", BROKEN_SCS)
    assert _search("clarabel", BROKEN_SCS).contains(TRUTH)


def test_auto_takes_batched_s_table_its_own_on_top_and_its_fallback_s_table() -> None:
    result = _search("auto", {"batched": {"max_iter": 0}})
    assert result.backend_info["chosen"] == "batched+clarabel"
    assert result.backend_info["fallback_problems"] > 0  # max_iter 0: all go to the fallback
    with pytest.raises(BackendError, match=r"^backend 'clarabel'"):
        _search("auto", BROKEN_CLARABEL)  # clarabel is auto's default fallback
    tables: dict[str, Any] = {"batched": {"max_iter": 0, "fallback": "scs"}}
    assert _search("auto", {**tables, **BROKEN_CLARABEL}).backend_info["chosen"] == "batched+scs"
    with pytest.raises(BackendError, match=r"^backend 'scs'"):
        _search("auto", {**tables, **BROKEN_SCS})
    own = _search("auto", {**tables, "auto": {"max_iter": 60}})
    assert own.backend_info["fallback_problems"] < result.backend_info["fallback_problems"]
    assert DELEGATES == {"auto": "batched"}


def test_a_fallback_options_entry_wins_over_the_fallback_s_table() -> None:
    specs = get_registry().backends.records
    options = {"batched": {"fallback": "scs", "fallback_options": {"eps_abs": 1e-6}}, **BROKEN_SCS}
    assert options_for("batched", options, specs) == options["batched"]
    assert options_for("batched", {"batched": {"fallback": "scs"}, **BROKEN_SCS}, specs) == {
        "fallback": "scs",
        "fallback_options": {"max_iters": 1},
    }


def test_the_flat_form_still_goes_to_the_chosen_backend() -> None:
    with pytest.raises(BackendError, match=r"^backend 'clarabel'"):
        _search("clarabel", {"max_iter": 0})
    assert _search("clarabel", {"tol_gap_abs": 1e-9}).contains(TRUTH)


@pytest.mark.parametrize(
    ("options", "message"),
    [
        (
            {"clarabl": {"max_iter": 5}},
            "backend_options: [backend_options.clarabl]: no backend of that name is registered; "
            "did you mean 'clarabel'? "
            "(registered backends: auto, batched, clarabel, cvxpy, scs, separable)",
        ),
        (
            {"clarabel": {}, "nope": {"x": 1}},
            "backend_options: [backend_options.nope]: no backend of that name is registered; "
            "registered backends: auto, batched, clarabel, cvxpy, scs, separable",
        ),
        (
            {"clarabel": {}, "max_iter": 5},
            "backend_options: max_iter must go in a backend's table "
            "([backend_options.scs]) next to the tables of clarabel",
        ),
        ({"scs": 3}, "backend_options.scs must be a table of option = value"),
        (
            {"scs": {}, "batched": {"bogus": 1}},
            "backend 'batched': unknown option 'bogus'; valid options: certify_threshold, "
            "chunk_size, dual_threshold, fallback, fallback_options, max_iter",
        ),
    ],
)
def test_bad_tables_are_named_in_one_line(options: dict[str, Any], message: str) -> None:
    specs = {
        name: spec
        for name, spec in get_registry().backends.records.items()
        if not name.startswith("testplugin")
    }
    with pytest.raises(ConfigError) as info:
        options_for("scs", options, specs)
    assert str(info.value) == message


def test_an_unused_declared_table_is_validated_too() -> None:
    with pytest.raises(ConfigError, match=r"^backend 'scs': unknown option 'bogus'"):
        _search("clarabel", {"clarabel": {}, "scs": {"bogus": 1}})


def test_a_config_file_with_tables_for_two_backends_runs_with_either(tmp_path: Path) -> None:
    csv = tmp_path / "m.csv"
    theta = _bilinear_theta()
    csv.write_text("px,py,a\n" + "".join(f"{p},{q},{a}\n" for p, q, a in theta))
    config = tmp_path / "settings.toml"
    config.write_text(
        "min_size = 0.05\n"
        "[backend_options.clarabel]\nmax_iter = 0\n"
        "[backend_options.scs]\nmax_iters = 20000\n"
    )
    args: list[str | Path] = ["search", "testplugin-bilinear", csv, "--box"]
    args += [str(v) for v in [*BOX[0], *BOX[1]]]
    ok = run_sosbox(*args, "--config", config, "--backend", "scs")
    assert ok.returncode == 0, ok.stderr
    broken = run_sosbox(*args, "--config", config, "--backend", "clarabel")
    assert broken.returncode == 2
    assert broken.stderr.startswith("sosbox: error: backend 'clarabel': solver gave a wrong")
    assert broken.stderr.count("\n") == 1
    config.write_text("[backend_options.clarabl]\nmax_iter = 5\n")
    typo = run_sosbox(*args, "--config", config)
    assert typo.returncode == 2
    assert "[backend_options.clarabl]: no backend of that name is registered" in typo.stderr
