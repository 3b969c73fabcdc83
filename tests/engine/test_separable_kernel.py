"""The separable pair test's three implementations give the same verdicts and counters.

The loop of :mod:`sosbox.engine.separable_kernel` (run as plain Python here,
and compiled by numba when the ``fast`` extra is installed), the chunked
numpy path (:mod:`sosbox.engine.separable_numpy`) and the whole-batch
reference are compared pair by pair on clear pairs, on exact ties (circles
through box corners, integer data) and on data of extreme scale (which the
fast paths hand to the reference); searches with the compiled loop are
compared leaf for leaf with the numpy path and with the general pipeline
(sample signs, the ``separable`` backend, ``verify_batch``).  Also: when
numba is loaded, where its cache goes, and that importing sosbox or a small
search does not import it.
"""

from __future__ import annotations

import importlib.util
import subprocess
import sys
import types
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from core_helpers import random_range_pairs
from numpy.typing import NDArray
from suite_support import bounded_range_family, range_family

from sosbox.core.template import FamilyTemplate
from sosbox.engine import separable_kernel
from sosbox.engine.result import SearchStats
from sosbox.engine.separable_kernel import DONE, NEEDS_REFERENCE, KernelLoader, pair_loop
from sosbox.engine.separable_numpy import pair_chunks
from sosbox.engine.separable_test import SeparablePairTest
from sosbox.errors import ConfigError

FloatArray = NDArray[np.float64]
HAS_NUMBA = importlib.util.find_spec("numba") is not None
needs_numba = pytest.mark.skipif(not HAS_NUMBA, reason="the fast extra (numba) is not installed")
SRC = Path(__file__).resolve().parents[2] / "src" / "sosbox"


def _family(name: str) -> FamilyTemplate:
    if name == "bounded2d":
        return bounded_range_family().template
    return range_family(3 if name == "range3d" else 2).template


def _clear_pairs(name: str, seed: int, count: int) -> tuple[FloatArray, FloatArray, FloatArray]:
    dim = 3 if name == "range3d" else 2
    pairs = random_range_pairs(np.random.default_rng(seed), dim, count)
    theta = pairs.theta
    if name == "bounded2d":
        e = np.random.default_rng(seed + 1).uniform(0.0, 2.0, count)
        theta = np.column_stack([theta, e])
    return pairs.lo, pairs.hi, theta


def _tie_pairs(name: str, seed: int, count: int) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Integer boxes and robots, ranges through a box corner (or at a tie with ``e``)."""
    rng = np.random.default_rng(seed)
    dim = 3 if name == "range3d" else 2
    lo = rng.integers(-8, 8, (count, dim)).astype(float)
    hi = lo + rng.integers(1, 4, (count, dim))
    corner = np.where(rng.random((count, dim)) < 0.5, lo, hi)
    k = rng.integers(1, 4, count).astype(float)
    offset = np.zeros((count, dim))
    offset[:, 0], offset[:, 1] = 3 * k, 4 * k  # a Pythagorean triple: r = 5 k exactly
    offset *= np.where(rng.random((count, dim)) < 0.5, -1.0, 1.0)
    robots = corner - offset
    r = 5 * k + rng.choice([-1.0, 0.0, 0.0, 1.0], count)
    theta = np.column_stack([robots, r])
    if name == "bounded2d":
        theta = np.column_stack([theta, rng.choice([0.0, 0.5, 1.0], count)])
    return lo, hi, theta


def _run(runner: Any, test: SeparablePairTest, lo: FloatArray, hi: FloatArray) -> tuple[Any, ...]:
    K = lo.shape[0]
    out, inside = np.empty(K, dtype=bool), np.empty(K, dtype=bool)
    tallies = np.zeros(4, dtype=np.int64)
    status = runner(
        lo, hi, np.arange(K), np.arange(K), test.gram, test.magnitude, test.is_ge,
        test.g_data, test.template, test.track_inside, out, inside, tallies,
    )  # fmt: skip
    return status, out, inside, tuple(tallies)


def _reference(test: SeparablePairTest, lo: FloatArray, hi: FloatArray) -> tuple[Any, ...]:
    test.stats = SearchStats()
    out, inside = test._reference(lo, hi, np.arange(lo.shape[0]))
    s = test.stats
    return DONE, out, inside, (s.solves, s.proven_inside, s.certificates, s.certificates_rejected)


def _same(a: tuple[Any, ...], b: tuple[Any, ...]) -> bool:
    return bool(
        a[0] == b[0] and np.array_equal(a[1], b[1]) and np.array_equal(a[2], b[2]) and a[3] == b[3]
    )


@pytest.mark.parametrize("name", ["range2d", "range3d", "bounded2d"])
@pytest.mark.parametrize("pairs", [_clear_pairs, _tie_pairs])
def test_the_loop_the_numpy_path_and_the_reference_agree(name: str, pairs: Any) -> None:
    lo, hi, theta = pairs(name, seed=3, count=300)
    test = SeparablePairTest(_family(name), theta, SearchStats())
    reference = _reference(test, lo, hi)
    assert reference[1].sum() > 20  # not vacuous: OUT verdicts occur
    if name == "bounded2d":
        assert reference[2].sum() > 0  # and inside proofs
    assert _same(_run(pair_loop, test, lo, hi), reference)
    assert _same(_run(pair_chunks, test, lo, hi), reference)


def test_the_numpy_path_splits_a_call_into_chunks_without_changing_it(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    lo, hi, theta = _clear_pairs("bounded2d", seed=9, count=500)
    test = SeparablePairTest(_family("bounded2d"), theta, SearchStats())
    whole = _run(pair_chunks, test, lo, hi)
    monkeypatch.setattr("sosbox.engine.separable_numpy.CHUNK", 64)
    assert _same(_run(pair_chunks, test, lo, hi), whole)
    assert _same(whole, _reference(test, lo, hi))


@pytest.mark.parametrize("scale", [2.0**-200, 2.0**200])
def test_extreme_scales_go_to_the_reference(scale: float) -> None:
    lo, hi, theta = _clear_pairs("range2d", seed=5, count=200)
    lo, hi, theta = lo * scale, hi * scale, theta * scale
    test = SeparablePairTest(_family("range2d"), theta, SearchStats())
    assert _run(pair_loop, test, lo, hi)[0] == NEEDS_REFERENCE
    assert _run(pair_chunks, test, lo, hi)[0] == NEEDS_REFERENCE
    reference = _reference(test, lo, hi)
    assert reference[1].sum() > 20  # the reference rescales: the verdicts of scale 1
    test.stats = SearchStats()
    out, inside = test(lo, hi, np.arange(lo.shape[0]))
    assert np.array_equal(out, reference[1]) and np.array_equal(inside, reference[2])
    assert test.stats.certificates == reference[3][2]


@needs_numba
@pytest.mark.parametrize("name", ["range2d", "range3d", "bounded2d"])
def test_the_compiled_loop_equals_the_numpy_path(name: str) -> None:
    kernel = separable_kernel.LOADER.load()  # compiled (or loaded) once per process
    for pairs in (_clear_pairs, _tie_pairs):
        lo, hi, theta = pairs(name, seed=17, count=2000)
        test = SeparablePairTest(_family(name), theta, SearchStats())
        compiled = _run(kernel, test, lo, hi)
        assert compiled[0] == DONE and compiled[1].sum() > 100
        assert _same(compiled, _run(pair_chunks, test, lo, hi))
    # numba writes its cache outside the source tree.
    assert not list(SRC.rglob("*.nbi")) and not list(SRC.rglob("*.nbc"))


@needs_numba
@pytest.mark.parametrize("settings", [{"min_size": 1e-3}, {"min_size": 1e-3, "inner_boxes": False}])
def test_a_compiled_search_equals_the_numpy_and_the_general_one(
    settings: dict[str, Any], monkeypatch: pytest.MonkeyPatch
) -> None:
    from test_separable_test import PlainSeparable, _bounded_instance, _search

    from sosbox.backends.separable import SeparableBackend

    family, theta = bounded_range_family().template, _bounded_instance(seed=7)
    settings = {**settings, "outlier_fraction": 0.15}
    results = {}
    for mode in ("numba", "numpy"):
        monkeypatch.setenv(separable_kernel.KERNEL_ENV, mode)
        results[mode] = _search(family, theta, SeparableBackend(), **settings)
    general = _search(family, theta, PlainSeparable(), **settings)
    for result in (results["numpy"], general):
        for field in ("leaves_lo", "leaves_hi", "leaf_outliers", "leaf_kinds"):
            assert np.array_equal(getattr(results["numba"], field), getattr(result, field))
        assert results["numba"].stats.certificates == result.stats.certificates
    assert results["numba"].stats == results["numpy"].stats
    assert results["numba"].n_leaves > 10 and results["numba"].contains([1.7, -2.4])


def test_auto_loads_the_loop_only_after_enough_tests(monkeypatch: pytest.MonkeyPatch) -> None:
    loaded: list[int] = []

    def fake_compile() -> Any:
        loaded.append(1)
        return pair_loop

    monkeypatch.setattr(separable_kernel, "_compile", fake_compile)
    monkeypatch.setattr(separable_kernel, "numba_available", lambda: True)
    loader = KernelLoader(after=1000)
    assert loader.kernel(600, "auto") is None and loader.kernel(300, "auto") is None
    assert loader.kernel(100, "numpy") is None and not loaded
    assert loader.kernel(100, "auto") is pair_loop and loaded == [1]
    assert loader.kernel(5, "auto") is pair_loop and loaded == [1]  # loaded once
    assert loader.kernel(5, "numpy") is None  # numpy stays numpy


def test_without_numba_auto_stays_numpy_and_numba_is_an_error(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    monkeypatch.setattr(separable_kernel, "numba_available", lambda: False)

    def missing() -> Any:
        raise ImportError("No module named 'numba'")

    monkeypatch.setattr(separable_kernel, "_compile", missing)
    loader = KernelLoader(after=0)
    assert loader.kernel(10, "auto") is None
    with pytest.raises(ConfigError, match=r"sosbox\[fast\]"):
        loader.kernel(10, "numba")
    monkeypatch.setenv(separable_kernel.KERNEL_ENV, "fastest")
    with pytest.raises(ConfigError, match="SOSBOX_PAIR_KERNEL"):
        KernelLoader.mode()


def test_the_cache_directory(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path / "mine"))
    assert separable_kernel.cache_dir() == tmp_path / "mine"
    monkeypatch.delenv("NUMBA_CACHE_DIR")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert separable_kernel.cache_dir() == tmp_path / "xdg" / "sosbox" / "numba"
    # A read-only home: the temporary directory; nothing writable: no cache at all.
    (tmp_path / "file").write_text("")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "file"))
    assert separable_kernel.cache_dir().parent == Path(separable_kernel.tempfile.gettempdir())
    monkeypatch.setattr(separable_kernel, "_writable", lambda path: False)
    assert separable_kernel.cache_dir() is None


def test_compiling_sets_numba_s_cache_directory_for_the_loop_only(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    """With a fake numba: ``cache`` only with a directory, numba's setting restored."""
    calls: list[dict[str, Any]] = []
    config = types.SimpleNamespace(CACHE_DIR="theirs")

    def njit(**options: Any) -> Any:
        calls.append({**options, "dir": config.CACHE_DIR})
        return lambda f: lambda *args: DONE

    fake = types.SimpleNamespace(njit=njit)
    modules = {"numba": fake, "numba.core.config": config}
    monkeypatch.setattr(separable_kernel.importlib, "import_module", modules.__getitem__)
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path))
    separable_kernel._compile()
    monkeypatch.setattr(separable_kernel, "cache_dir", lambda: None)
    separable_kernel._compile()
    assert calls == [
        {"cache": True, "nogil": True, "dir": str(tmp_path)},
        {"cache": False, "nogil": True, "dir": "theirs"},
    ]
    assert config.CACHE_DIR == "theirs"


def test_sosbox_and_a_small_search_do_not_import_numba() -> None:
    code = (
        "import sys, numpy as np, sosbox\n"
        "from suite_support import range_family\n"
        "rng = np.random.default_rng(0)\n"
        "robots = rng.uniform(-10, 10, (30, 2))\n"
        "theta = np.column_stack([robots, np.linalg.norm(robots - [1.0, 2.0], axis=1)])\n"
        "r = sosbox.search(range_family(2), theta, ([-12, -12], [12, 12]), min_size=1e-6)\n"
        "assert r.stats.tests > 300 and r.contains([1.0, 2.0])\n"
        "assert 'numba' not in sys.modules, 'numba imported'\n"
    )
    support = str(Path(__file__).resolve().parents[1] / "support")
    env = {k: v for k, v in __import__("os").environ.items() if k != "SOSBOX_PAIR_KERNEL"}
    env["PYTHONPATH"] = support
    done = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr


@pytest.mark.parametrize("spread", [1, 50])
def test_indexed_calls_see_only_their_boxes(spread: int) -> None:
    """A batch's boxes: a run of the rows (a view), or rows far apart (gathered)."""
    lo, hi, theta = _clear_pairs("bounded2d", seed=13, count=400)
    rows = np.arange(400) * spread  # where the batch's boxes sit among the level's
    all_lo = np.full((400 * spread, 2), -1.0)
    all_hi = np.full((400 * spread, 2), 1.0)
    all_lo[rows], all_hi[rows] = lo, hi
    test = SeparablePairTest(_family("bounded2d"), theta, SearchStats())
    reference = _reference(test, lo, hi)
    test.stats = SearchStats()
    out, inside = test.indexed(all_lo, all_hi, rows, np.arange(400))
    assert np.array_equal(out, reference[1]) and np.array_equal(inside, reference[2])
    assert reference[1].sum() > 20
