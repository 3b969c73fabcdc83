"""The separable pair test: reference, chunked numpy and compiled (numba) side by side.

    python benchmarks/bench_pair_test.py [--quick] [--baseline /path/to/eb87565-worktree]

Sections (each line gives the 1-minute load average beside its figures):

1. **Per pair.**  The pair-test calls of real searches (Plaza1 beacon 0, the
   scale model, a +-1 m band, 10 % of the ranges tolerated, min size 0.01
   and 1e-4 m^2; a synthetic 3D beacon of 1000 ranges) are recorded, then
   replayed through each implementation: ``reference`` (the whole-batch
   numpy code, as at eb87565), ``numpy`` (chunked, the default) and
   ``numba`` (the compiled loop).  Nanoseconds per pair, best of 3 replays;
   every replay's verdicts and counters are compared with the reference's.
2. **Whole searches.**  The same searches run with each implementation:
   search seconds, nanoseconds per test (the search's time over its pair
   tests), speed-up over the reference, and whether leaves, kinds, counts
   and stats are identical.
3. **Compiled loop's cost.**  CPU seconds of a fresh process that imports
   sosbox and loads the loop: cold (an empty numba cache), warm (from the
   cache), and importing numpy alone.
4. **Commands** (fresh processes, CPU = user + system of the child):
   the scale demo (``sosbox map`` of Plaza1's four beacons with the earlier
   README settings ``--model scale --error-bound 1 --outliers auto
   --min-size 0.01``) at the ``--baseline`` worktree's commit and here with
   ``SOSBOX_PAIR_KERNEL=numpy`` and ``auto``; a one-beacon ``sosbox map``
   (beacon 0, ``--model range --outliers 0.1 --error-bound 4``) with
   ``numpy`` and ``auto``.  The outputs' beacons (boxes, clusters, counts,
   stats) are compared with each other, timings left out.

``--quick`` skips the 1e-4 search, the commands' repeats and the cold
compile.  Exit status 1 if any implementation's results differ.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
PLAZA1 = ROOT / "plugins/sosbox-range/src/sosbox_range/data/plaza1"
KINDS = ("reference", "numpy", "numba")
DEMO_FLAGS = ["--model", "scale", "--error-bound", "1", "--outliers", "auto", "--min-size", "0.01"]
ONE_FLAGS = ["--beacon", "0", "--model", "range", "--outliers", "0.1", "--error-bound", "4"]


def load() -> str:
    """The 1-minute load average."""
    return f"{os.getloadavg()[0]:.2f}"


def searches(quick: bool, large: bool = False) -> list[tuple[str, Any, Any]]:
    """``(label, beacon, options)`` of the searches measured (the large ones: whole searches)."""
    from sosbox_range import BeaconData, MapOptions, load_measurements
    from sosbox_range.io.measurements import plaza1
    from sosbox_range.models.range_models import BoundedError, ScaledRange

    data = load_measurements(plaza1().ranges)
    beacon = data.beacon("0")
    out = []
    for size in (0.01,) if quick else (0.01, 1e-4):
        opts = MapOptions.create(
            model=ScaledRange(1.0, (0.8, 1.2)), outlier_fraction=0.1, min_size=size
        )
        out.append((f"Plaza1 beacon 0, scale model, min size {size:g}", beacon, opts))
    rng = np.random.default_rng(7)
    t = np.linspace(0.0, 2 * np.pi, 1000)
    pos = np.column_stack([30 * np.sin(3 * t), 25 * np.sin(2 * t), 6 + 6 * np.sin(t)])
    truth = np.array([4.0, -3.0, 2.0])
    ranges = np.linalg.norm(pos - truth, axis=1) + rng.uniform(-1, 1, t.size)
    ranges[rng.random(t.size) < 0.05] += 10.0
    opts3 = MapOptions.create(model=BoundedError(1.0), outlier_fraction=0.1, min_size=1e-3)
    out.append(("synthetic 3D beacon, 1000 ranges", BeaconData("s3", pos, ranges), opts3))
    if large:
        sys.path.insert(0, str(ROOT / "benchmarks"))
        from bench_scaling import E, synthetic

        for n in (10**5, 10**6):
            pos2, ranges2, _ = synthetic(n, 2, 0.05)
            opts2 = MapOptions.create(model=BoundedError(E), outlier_fraction=0.1, min_size=0.01)
            label = f"synthetic 2D beacon, {n:.0e} ranges (bench_scaling's)"
            out.append((label, BeaconData("s2", pos2, ranges2), opts2))
    return out


def with_kind(kind: str, run: Callable[[], Any]) -> Any:
    """``run()`` with every separable pair test using ``kind``."""
    from sosbox.engine import separable_test

    cls = separable_test.SeparablePairTest
    original = cls.__init__

    def init(self: Any, *args: Any, **kwargs: Any) -> None:
        original(self, *args, **kwargs)
        self.kernel = kind

    cls.__init__ = init  # type: ignore[method-assign]
    try:
        return run()
    finally:
        cls.__init__ = original  # type: ignore[method-assign]


Call = tuple[Any, Any, Any, Any, Any]


def record(beacon: Any, opts: Any) -> list[Call]:
    """The pair-test calls of one search: ``(test, lo, hi, box, meas)``."""
    from sosbox.engine import separable_test
    from sosbox_range import search_beacon

    calls: list[Call] = []
    cls = separable_test.SeparablePairTest
    original = cls.indexed

    def spy(self: Any, lo: Any, hi: Any, box: Any, meas: Any) -> Any:
        first, last = (int(box.min()), int(box.max()) + 1) if box.size else (0, 0)
        calls.append((self, lo[first:last].copy(), hi[first:last].copy(), box - first, meas.copy()))
        return original(self, lo, hi, box, meas)

    cls.indexed = spy  # type: ignore[method-assign]
    try:
        with_kind("numpy", lambda: search_beacon(beacon, opts))
    finally:
        cls.indexed = original  # type: ignore[method-assign]
    return calls


def replay(calls: list[Call], kind: str) -> tuple[float, list[Any]]:
    """CPU seconds for all calls with ``kind``, and the verdicts and counters of each."""
    from sosbox.engine.result import SearchStats

    results = []
    started = time.process_time()
    for test, lo, hi, box, meas in calls:
        test.kernel, test.stats = kind, SearchStats()
        out, inside = test.indexed(lo, hi, box, meas)
        results.append((out, inside, test.stats))
    return time.process_time() - started, results


def same_replay(a: list[Any], b: list[Any]) -> bool:
    return all(
        np.array_equal(x[0], y[0]) and np.array_equal(x[1], y[1]) and x[2] == y[2]
        for x, y in zip(a, b, strict=True)
    )


def per_pair(quick: bool) -> bool:
    from sosbox.engine.separable_kernel import LOADER

    LOADER.load()
    print("## 1. Per pair (ns per pair, CPU time, best of 3 replays of the recorded calls)\n")
    print(
        "| search | pairs | calls | reference | numpy | numba "
        "| numpy speed-up | numba speed-up | same | load |"
    )
    print("|---|---:|---:|---:|---:|---:|---:|---:|---|---|")
    ok = True
    for label, beacon, opts in searches(quick):
        calls = record(beacon, opts)
        pairs = sum(c[4].size for c in calls)
        best: dict[str, float] = {}
        first: dict[str, list[Any]] = {}
        for _ in range(3):
            for kind in KINDS:
                seconds, res = replay(calls, kind)
                best[kind] = min(best.get(kind, np.inf), seconds)
                first.setdefault(kind, res)
        same = all(same_replay(first["reference"], first[k]) for k in KINDS[1:])
        ok &= same
        ns = {k: 1e9 * best[k] / pairs for k in KINDS}
        print(
            f"| {label} | {pairs} | {len(calls)} | {ns['reference']:.0f} | {ns['numpy']:.0f} "
            f"| {ns['numba']:.0f} | {ns['reference'] / ns['numpy']:.2f}x "
            f"| {ns['reference'] / ns['numba']:.2f}x | {'yes' if same else 'NO'} | {load()} |"
        )
    return ok


def whole(quick: bool, large: bool) -> bool:
    from sosbox.engine.separable_kernel import LOADER
    from sosbox_range import search_beacon

    LOADER.load()  # its cost is section 3's

    print("\n## 2. Whole searches (CPU seconds of search_beacon; ns per test)\n")
    print("| search | tests | reference s | numpy s | numba s | ns/test ref | numpy | numba "
          "| numpy speed-up | numba speed-up | same | load |")  # fmt: skip
    print("|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---|---|")
    ok = True
    for label, beacon, opts in searches(quick, large):
        res, sec = {}, {}
        for k in KINDS:
            started = time.process_time()
            found = with_kind(k, lambda b=beacon, o=opts: search_beacon(b, o))  # type: ignore[misc]
            sec[k] = time.process_time() - started
            res[k] = found.search
        ref = res["reference"]
        same = all(
            np.array_equal(ref.leaves_lo, r.leaves_lo)
            and np.array_equal(ref.leaves_hi, r.leaves_hi)
            and np.array_equal(ref.leaf_outliers, r.leaf_outliers)
            and np.array_equal(ref.leaf_kinds, r.leaf_kinds)
            and ref.stats == r.stats
            for r in res.values()
        )
        ok &= same
        tests = ref.stats.tests
        ns = {k: 1e9 * s / tests for k, s in sec.items()}
        print(
            f"| {label} | {tests} | {sec['reference']:.3f} | {sec['numpy']:.3f} "
            f"| {sec['numba']:.3f} | {ns['reference']:.0f} | {ns['numpy']:.0f} | {ns['numba']:.0f} "
            f"| {sec['reference'] / sec['numpy']:.2f}x | {sec['reference'] / sec['numba']:.2f}x "
            f"| {'yes' if same else 'NO'} | {load()} |"
        )
    return ok


def cpu_of(cmd: list[str], env: dict[str, str]) -> tuple[float, float, int]:
    """CPU seconds (user + system), wall seconds and exit status of ``cmd`` in a child."""
    started = time.perf_counter()
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    _, status, usage = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - started
    proc.returncode = os.waitstatus_to_exitcode(status)
    if proc.stderr is not None:
        proc.stderr.close()
    return usage.ru_utime + usage.ru_stime, wall, proc.returncode


def loop_cost(quick: bool) -> None:
    print("\n## 3. Loading the compiled loop (fresh process, CPU seconds)\n")
    code_import = "import sosbox.engine.separable_test"
    code_load = code_import + "; from sosbox.engine.separable_kernel import LOADER; LOADER.load()"
    env = dict(os.environ)
    rows = [("import numpy alone", "import numpy", env)]
    rows.append(("import the engine (numba not imported)", code_import, env))
    if not quick:
        cold = dict(env, NUMBA_CACHE_DIR=tempfile.mkdtemp(prefix="sosbox-bench-numba-"))
        rows.append(("import + compile the loop (empty cache)", code_load, cold))
    rows.append(("import + load the loop from the cache", code_load, env))
    print("| what | CPU s | wall s | load |")
    print("|---|---:|---:|---|")
    for label, code, e in rows:
        cpu, wall, _ = cpu_of([sys.executable, "-c", code], e)
        print(f"| {label} | {cpu:.2f} | {wall:.2f} | {load()} |")


def beacons_of(path: Path) -> list[Any]:
    """The output's beacons without their timings."""
    doc = json.loads(path.read_text())
    for b in doc["beacons"]:
        b.pop("elapsed", None)
        b.pop("timing", None)
        b.pop("seconds", None)
    return list(doc["beacons"])


def commands(baseline: Path | None, quick: bool) -> bool:
    print("\n## 4. Commands (fresh processes; CPU = user + system)\n")
    here = Path(sys.executable).parent / "sosbox"
    ranges = str(PLAZA1 / "ranges.csv")
    tmp = Path(tempfile.mkdtemp(prefix="sosbox-bench-pair-"))
    runs: list[tuple[str, str, Path, list[str], dict[str, str]]] = []
    base_env = {k: v for k, v in os.environ.items() if k != "SOSBOX_PAIR_KERNEL"}
    if baseline is not None:
        runs.append(("scale demo", "baseline", baseline / ".venv/bin/sosbox", DEMO_FLAGS, base_env))
    for mode in ("numpy", "auto"):
        env = dict(base_env, SOSBOX_PAIR_KERNEL=mode)
        runs.append(("scale demo", mode, here, DEMO_FLAGS, env))
    for mode in ("numpy", "auto"):
        env = dict(base_env, SOSBOX_PAIR_KERNEL=mode)
        runs.append(("one beacon", mode, here, ONE_FLAGS, env))
    repeats = 1 if quick else 3
    cpu: dict[tuple[str, str], list[float]] = {}
    walls: dict[tuple[str, str], list[float]] = {}
    loads: dict[tuple[str, str], list[str]] = {}
    outputs: dict[tuple[str, str], Path] = {}
    ok = True
    for r in range(repeats):
        for what, mode, exe, flags, env in runs:
            out = tmp / f"{what.replace(' ', '_')}-{mode}-{r}.json"
            cmd = [str(exe), "map", ranges, *flags, "-o", str(out)]
            c, w, status = cpu_of(cmd, env)
            ok &= status == 0
            cpu.setdefault((what, mode), []).append(c)
            walls.setdefault((what, mode), []).append(w)
            loads.setdefault((what, mode), []).append(load())
            outputs[(what, mode)] = out
    print(
        "| command | pair test | CPU s (median [min]) | wall s (median) "
        "| x baseline (CPU) | same output | load |"
    )
    print("|---|---|---:|---:|---:|---|---|")
    for what in ("scale demo", "one beacon"):
        keys = [k for k in cpu if k[0] == what]
        ref_key = (what, "baseline") if (what, "baseline") in cpu else keys[0]
        ref_out = beacons_of(outputs[keys[0]])
        for key in keys:
            med = float(np.median(cpu[key]))
            base = float(np.median(cpu[ref_key]))
            same = beacons_of(outputs[key]) == ref_out
            if key[1] != "baseline":
                ok &= beacons_of(outputs[key]) == beacons_of(outputs[(what, "numpy")])
            print(
                f"| {what} | {key[1]} | {med:.2f} [{min(cpu[key]):.2f}] "
                f"| {float(np.median(walls[key])):.2f} | {base / med:.2f}x "
                f"| {'yes' if same else 'no'} | {', '.join(loads[key])} |"
            )
    return ok


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer searches and repeats")
    parser.add_argument("--baseline", type=Path, help="a worktree with .venv to compare with")
    parser.add_argument(
        "--large", action="store_true", help="also 1e5 and 1e6 ranges in section 2 (minutes)"
    )
    parser.add_argument("--only", choices=["pairs", "searches", "loop", "commands"])
    args = parser.parse_args()
    print(f"# sosbox separable pair test; python {sys.version.split()[0]}, numpy {np.__version__}, "
          f"{os.cpu_count()} cores, load {load()}\n")  # fmt: skip
    ok = True
    if args.only in (None, "pairs"):
        ok &= per_pair(args.quick)
    if args.only in (None, "searches"):
        ok &= whole(args.quick, args.large)
    if args.only in (None, "loop"):
        loop_cost(args.quick)
    if args.only in (None, "commands"):
        ok &= commands(args.baseline, args.quick)
    print(f"\nall implementations agree: {'yes' if ok else 'NO'}; load {load()}")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
