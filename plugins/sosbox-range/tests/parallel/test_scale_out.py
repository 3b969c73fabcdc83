"""Scale-out of ``map_beacons``: the built-in pool's start method, per-beacon errors, pickling.

The Dask tests are in test_scale_out_dask.py.
"""

from __future__ import annotations

import importlib.util
import json
import multiprocessing
import os
import pickle
import signal
import subprocess
import sys
import textwrap
import warnings
from concurrent.futures import Executor, ThreadPoolExecutor
from dataclasses import replace
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np
import pytest

from sosbox.plugin_api import DataError
from sosbox_range import Measurements, map_beacons
from sosbox_range.mapping.batch import BeaconError
from sosbox_range.mapping.results import MappingResult
from sosbox_range.output.document import to_dict
from sosbox_range.parallel.workers import (
    ProcessPerTask,
    UnguardedMainError,
    WorkerLostError,
    pool_context,
)

ROOT = Path(__file__).resolve().parents[4]
EXAMPLE = ROOT / "examples" / "map_in_parallel.py"
METHODS = [m for m in ("forkserver", "spawn") if m in multiprocessing.get_all_start_methods()]


def _load_generator() -> ModuleType:
    """benchmarks/synthetic_beacons.py, the seeded generator the benchmark maps."""
    spec = importlib.util.spec_from_file_location(
        "synthetic_beacons", ROOT / "benchmarks" / "synthetic_beacons.py"
    )
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # its dataclasses look their module up
    spec.loader.exec_module(module)
    return module


GEN = _load_generator()
OPTIONS = {"error_bound": GEN.ERROR, "outlier_fraction": GEN.OUTLIER_FRACTION}


def _data(n: int = 4) -> Measurements:
    return GEN.generate(n, seed=3).measurements  # type: ignore[no-any-return]


def _with_bad_beacon(data: Measurements, index: int = 1) -> Measurements:
    """``data`` with one range of beacon ``index`` too large for double precision."""
    beacons = list(data.beacons)
    ranges = beacons[index].ranges.copy()
    ranges[0] = 1e200  # the search refuses it: its square overflows the verifier's bounds
    beacons[index] = replace(beacons[index], ranges=ranges)
    return Measurements(data.source, data.dim, tuple(beacons))


def _json(result: MappingResult) -> dict[str, Any]:
    """The JSON dict without timings."""
    out = to_dict(result)
    out.pop("timing")
    for b in out["beacons"]:
        b.pop("elapsed")
    return out


@pytest.fixture(scope="module")
def serial() -> MappingResult:
    return map_beacons(_data(), **OPTIONS)


def _preloaded() -> bool:
    return "sosbox_range.parallel.preload" in sys.modules


def test_the_pool_starts_workers_by_forkserver_from_a_warm_server_else_spawn() -> None:
    ctx = pool_context()
    available = multiprocessing.get_all_start_methods()
    assert ctx.get_start_method() == ("forkserver" if "forkserver" in available else "spawn")
    assert not _preloaded()  # this process never imports the warm-up module
    with ProcessPerTask(1) as pool:
        assert pool.submit(_preloaded).result() == (ctx.get_start_method() == "forkserver")
    with ProcessPerTask(1, context=multiprocessing.get_context("spawn")) as pool:
        assert pool.submit(_preloaded).result() is False


@pytest.mark.parametrize("method", METHODS)
def test_forkserver_and_spawn_pools_give_the_serial_result(
    method: str, serial: MappingResult
) -> None:
    with ProcessPerTask(2, context=multiprocessing.get_context(method)) as pool:
        res = map_beacons(_data(), executor=pool, **OPTIONS)
    assert _json(res) == _json(serial)
    assert all(b.status == "ok" for b in serial.beacons)


def _pid() -> int:
    return os.getpid()


def _die() -> None:
    os.kill(os.getpid(), signal.SIGKILL)


def test_workers_take_the_next_task_and_a_lost_one_is_replaced() -> None:
    with ProcessPerTask(1) as pool:
        first = [pool.submit(_pid).result() for _ in range(3)]
        with pytest.raises(WorkerLostError, match="killed by SIGKILL"):
            pool.submit(_die).result()
        after = pool.submit(_pid).result()
    assert len(set(first)) == 1 and os.getpid() not in first
    assert after not in first  # a new worker took over
    with ProcessPerTask(1, max_tasks_per_child=1) as pool:
        fresh = [pool.submit(_pid).result() for _ in range(3)]
    assert len(set(fresh)) == 3
    assert multiprocessing.active_children() == []


def _refuse_to_load() -> None:
    raise ImportError("a module only the parent has")


class _OnlyInTheParent:
    """Unpickling it fails, as an object of a class defined in a notebook does in a worker."""

    def __reduce__(self) -> tuple[Any, ...]:
        return (_refuse_to_load, ())


def test_a_task_a_worker_cannot_load_is_one_error_and_the_worker_goes_on() -> None:
    from sosbox_range.parallel.workers import WorkerError

    with ProcessPerTask(1) as pool:
        before = pool.submit(_pid).result()
        with pytest.raises(WorkerError, match="cannot load the task in a worker process"):
            pool.submit(len, _OnlyInTheParent()).result()
        assert pool.submit(_pid).result() == before


@pytest.mark.parametrize(
    "how", ["serial", "threads", "pool"], ids=["serial", "threads", "process-pool"]
)
def test_a_beacon_whose_data_raise_is_an_error_and_the_others_are_mapped(
    how: str, serial: MappingResult
) -> None:
    data = _with_bad_beacon(_data())
    seen: list[str] = []
    if how == "serial":
        res = map_beacons(data, on_result=lambda b: seen.append(b.status), **OPTIONS)
    else:
        pool: Executor = ThreadPoolExecutor(2) if how == "threads" else ProcessPerTask(2)
        with pool:
            res = map_beacons(
                data, executor=pool, on_result=lambda b: seen.append(b.status), **OPTIONS
            )
    bad = res.beacon("1")
    assert bad.status == "error" and bad.box is None
    assert "too large for double precision" in bad.message
    assert sorted(seen) == sorted(b.status for b in res.beacons)
    beacons = _json(res)["beacons"]
    expected = _json(serial)["beacons"]
    assert [b for b in beacons if b["id"] != "1"] == [b for b in expected if b["id"] != "1"]
    entry = next(b for b in beacons if b["id"] == "1")
    assert entry["status"] == "error" and entry["message"] == bad.message


def test_any_exception_is_recorded_with_its_type() -> None:
    class Broken(ThreadPoolExecutor):
        def submit(self, fn: Any, /, *args: Any, **kwargs: Any) -> Any:
            if args[0].id == "2":
                return super().submit(divmod, 1, 0)
            return super().submit(fn, *args, **kwargs)

    with Broken(2) as pool:
        res = map_beacons(_data(), executor=pool, **OPTIONS)
    assert res.beacon("2").status == "error"
    assert res.beacon("2").message == "ZeroDivisionError: integer division or modulo by zero"
    assert [b.status for b in res.beacons if b.id != "2"] == ["ok"] * 3


@pytest.mark.parametrize("how", ["serial", "pool"])
def test_fail_fast_stops_at_the_first_error(how: str) -> None:
    data = _with_bad_beacon(_data(6), index=0)
    seen: list[str] = []
    jobs = 1 if how == "serial" else 2
    with pytest.raises(BeaconError, match=r"^beacon '0': family .* too large") as caught:
        map_beacons(
            data, jobs=jobs, fail_fast=True, on_result=lambda b: seen.append(b.id), **OPTIONS
        )
    assert caught.value.beacon == "0" and isinstance(caught.value.__cause__, DataError)
    assert len(seen) < 5  # the queued beacons were not mapped
    if how == "serial":
        assert seen == []
    assert multiprocessing.active_children() == []


def _map_in_daemon() -> tuple[list[Any], list[str]]:
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        res = map_beacons(_data(), jobs=2, **OPTIONS)
    return [b.box for b in res.beacons], [str(w.message) for w in caught]


def test_jobs_2_in_a_daemonic_process_maps_there_with_one_warning(serial: MappingResult) -> None:
    with ProcessPerTask(1) as pool:  # its workers are daemonic, as Dask's are
        boxes, messages = pool.submit(_map_in_daemon).result()
    assert boxes == [b.box for b in serial.beacons]
    assert len(messages) == 1 and "daemonic process" in messages[0]


#: Runs a script as ``python SCRIPT`` would (its module is ``__main__`` with its
#: file, which the workers import) with the built-in pool's start method forced.
LAUNCHER = """
import multiprocessing, runpy, sys
import sosbox_range.parallel.workers as workers
method, script = sys.argv[1], sys.argv[2]
workers.pool_context = lambda: multiprocessing.get_context(method)
sys.argv = [script]
runpy.run_path(script, run_name="__main__")
"""


def _launch(tmp_path: Path, method: str, script: Path) -> subprocess.CompletedProcess[str]:
    launcher = tmp_path / "launch.py"
    launcher.write_text(LAUNCHER)
    return subprocess.run(
        [sys.executable, str(launcher), method, str(script)],
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )


@pytest.mark.skipif("spawn" not in METHODS, reason="no spawn start method")
def test_the_parallel_example_runs_under_spawn_and_equals_the_serial_result(
    tmp_path: Path,
) -> None:
    from sosbox_range import load_measurements, load_truth, plaza1

    proc = _launch(tmp_path, "spawn", EXAMPLE)
    assert proc.returncode == 0, proc.stderr
    d = plaza1()
    ref = map_beacons(
        load_measurements(d.ranges),
        truth=load_truth(d.beacons),
        outlier_fraction=0.1,
        error_bound=4.0,
        min_size=0.01,
    )
    expected = []
    for b in ref.beacons:
        box = None if b.box is None else [list(b.box[0]), list(b.box[1])]
        expected.append(
            f"beacon {b.id}: {b.status}, box {box!r}, contains truth {b.contains_truth}"
        )
    assert proc.stdout.splitlines() == [*expected, "the same boxes as jobs=1: True"]


@pytest.mark.parametrize("method", METHODS)
def test_without_a_main_guard_the_mapping_stops_with_one_clear_message(
    method: str, tmp_path: Path
) -> None:
    script = tmp_path / "unguarded.py"
    script.write_text(
        textwrap.dedent(
            """
            from sosbox_range import load_measurements, map_beacons, plaza1

            result = map_beacons(load_measurements(plaza1().ranges), jobs=2, min_size=1.0)
            print("mapped", len(result.beacons))
            """
        )
    )
    proc = _launch(tmp_path, method, script)
    assert proc.returncode != 0 and "mapped" not in proc.stdout
    assert "BrokenProcessPool" not in proc.stderr and "Traceback" in proc.stderr
    last = proc.stderr.strip().splitlines()[-1]
    assert last.startswith(f"{UnguardedMainError.__module__}.UnguardedMainError: map_beacons")
    assert 'if __name__ == "__main__":' in last


def _pickled(value: Any) -> Any:
    """``value`` after a round trip through the standard library's pickle."""
    return pickle.loads(pickle.dumps(value))


def _search_in_worker(family: Any, parameters: Any, box: Any) -> Any:
    from sosbox.plugin_api import search

    result = search(family.template, parameters, box, min_size=0.05)
    return result.leaves_lo.tolist(), result.leaves_hi.tolist()


def test_a_users_sympy_family_pickles_and_searches_alike_in_a_spawned_worker() -> None:
    import sympy

    from sosbox.plugin_api import ConstraintFamily, QuadraticConstraint, search

    x, y, px, py, r, e = sympy.symbols("x y px py r e")
    d2 = (x - px) ** 2 + (y - py) ** 2
    family = ConstraintFamily(
        "my-band", (x, y), (px, py, r, e), [((r + e) ** 2 - d2, "ge"), (d2 - (r - e) ** 2, "ge")]
    )
    single = QuadraticConstraint("my-range", (x, y), (px, py, r), r**2 - d2)
    theta = np.array([[0.0, 0.0, 5.0, 0.5], [8.0, 0.0, 5.0, 0.5], [4.0, 6.0, 3.0, 0.5]])
    for original in (family, single):
        copy = _pickled(original)
        assert type(copy) is type(original) and copy.expressions == original.expressions
        rows = theta[:, : len(original.parameters)]
        for k in range(len(original.expressions)):
            assert np.array_equal(copy.gram(rows, k), original.gram(rows, k))
        template = _pickled(original.template)
        assert template.name == original.name
        assert np.array_equal(template.constraints[0].gram(rows), original.gram(rows))
    box = (np.array([-2.0, -2.0]), np.array([10.0, 10.0]))
    here = search(family.template, theta, box, min_size=0.05)
    with ProcessPerTask(1, context=multiprocessing.get_context("spawn")) as pool:
        lo, hi = pool.submit(_search_in_worker, family, theta, box).result()
    assert lo == here.leaves_lo.tolist() and hi == here.leaves_hi.tolist()


def test_the_range_templates_pickle_as_their_tables() -> None:
    from sosbox_range.models.registry import MODEL_CLASSES

    theta = np.array([[1.0, 2.0, 3.0, 0.5, 2.5, 0.9]])
    for model in MODEL_CLASSES:
        template = model.template(2)
        copy = _pickled(template)
        rows = theta[:, : template.n_parameters]
        assert copy.name == template.name and copy.variables == template.variables
        for a, b in zip(copy.constraints, template.constraints, strict=True):
            assert np.array_equal(a.gram(rows), b.gram(rows))
            assert np.array_equal(a.gram_abs(rows), b.gram_abs(rows))


def test_the_cli_records_an_error_and_exits_1_with_the_hint(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    import sosbox_range.mapping.batch as mapping
    from sosbox.cli.main import main

    ranges, _ = GEN.write(GEN.generate(3, seed=3), tmp_path / "data")
    real = mapping.map_checked

    def broken(beacon: Any, options: Any, truth: Any, *progress: Any) -> Any:
        if beacon.id == "1":
            raise DataError("beacon '1': its ranges are broken")
        return real(beacon, options, truth, *progress)

    monkeypatch.setattr(mapping, "map_checked", broken)
    out = tmp_path / "r.json"
    argv = ["map", str(ranges), "--error-bound", "0.5", "--outliers", "0.2", "-o", str(out)]
    assert main([*argv, "--quiet"]) == 1
    beacons = json.loads(out.read_text())["beacons"]
    assert [b["status"] for b in beacons] == ["ok", "error", "ok"]
    assert beacons[1]["message"] == "its ranges are broken"  # the id is the entry's
    assert beacons[1]["box"] is None
    err = capsys.readouterr().err.splitlines()
    assert err == [
        "sosbox: warning: beacon '1': error: its ranges are broken",
        "sosbox: hint: 1 of 3 beacons have no resolved box; error: beacon 1: see the beacon's "
        "message (its search raised; --fail-fast stops at the first)",
    ]
    out.unlink()
    assert main([*argv, "--quiet", "--fail-fast"]) == 2
    assert capsys.readouterr().err.splitlines() == [
        "sosbox: error: beacon '1': its ranges are broken"
    ]
    assert not out.exists()


def test_the_executor_flags_and_keys_are_checked(tmp_path: Path) -> None:
    from sosbox.plugin_api import ConfigError
    from sosbox_range.cli.map_config import resolve

    assert resolve({}).executor == "process" and resolve({}).scheduler is None
    cfg = resolve({}, executor="dask", scheduler="tcp://10.0.0.1:8786", fail_fast=True)
    assert (cfg.executor, cfg.scheduler, cfg.fail_fast) == ("dask", "tcp://10.0.0.1:8786", True)
    toml = tmp_path / "c.toml"
    toml.write_text('[map]\nexecutor = "dask"\nscheduler = "tcp://h:1"\nfail_fast = true\n')
    cfg = resolve({}, toml)
    assert (cfg.executor, cfg.scheduler, cfg.fail_fast) == ("dask", "tcp://h:1", True)
    with pytest.raises(ConfigError, match="needs --executor dask"):
        resolve({}, toml, executor="process")  # the flag over the key, the file's scheduler left
    with pytest.raises(ConfigError, match="--scheduler: a scheduler address needs --executor dask"):
        resolve({}, scheduler="tcp://h:1")
    with pytest.raises(ConfigError, match="unknown executor 'ray'"):
        resolve({}, executor="ray")
    toml.write_text("[map]\nfail_fast = 1\n")
    with pytest.raises(ConfigError, match="fail_fast must be true or false"):
        resolve({}, toml)


def test_dask_is_imported_only_when_the_dask_executor_starts() -> None:
    code = (
        "import sys\n"
        "from sosbox_range.parallel.executors import open_executor\n"
        "import sosbox_range.cli.map_command, sosbox_range.cli.map_config\n"
        "import sosbox_range.mapping.batch\n"
        "with open_executor('process') as pool:\n"
        "    assert pool is None\n"
        "print(sorted(m for m in sys.modules if m.split('.')[0] in ('dask', 'distributed')))\n"
    )
    proc = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True, timeout=120
    )
    assert proc.stdout.strip() == "[]"
