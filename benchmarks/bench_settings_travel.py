"""Issue 20's targets: the plain ``sosbox map RANGES --trajectory T`` on data sets unlike Plaza1.

    python benchmarks/bench_settings_travel.py [--sets a,b] [--quick] [--extra "ARGS"]
        [--time-budget 60] [--cpu-limit S] [--timeout S] [--keep DIR] [--grid-points N] [--loo]

For every set of ``plugins/sosbox-range/tests/support/travel_sets.py`` (and
the bundled Plaza1, ``plaza1``) each beacon is mapped by the command a user
types, ``sosbox map RANGES --trajectory T -o out.json`` plus ``--extra`` (e.g.
the demo's ``--model scale --error-bound 1 --outliers auto --min-size 0.01``),
in a subprocess of its own (``--beacon ID``), under ``--time-budget``, a CPU
limit (``RLIMIT_CPU``, default 2 x budget + 30 s) and a wall timeout (4 x
the CPU limit); a run past either is killed and reported ``killed (CPU)`` or
``killed (wall)``.  CPU s and MB are the child's own user + system time and
peak resident memory (``os.wait4``; start-up included).  ``--truth`` is not
given: the box is scored here against ``beacons.csv``; once per set the first
exhausted beacon is mapped again with ``--truth`` and its result compared.

Columns: status; box size [m^2 or m^3]; inside (truth in the box); centre and
estimate error [m] (the estimate only when the JSON's ``estimate`` is not the
box centre); CPU [s]; ``truth viol/tol``: the fewest ranges some ``s`` of the
searched interval violates at the truth with the band ``E`` used, against the
tolerated count (``<=``: the guarantee covers the truth, so it must be
inside); ``grid out``: points of a brute-force grid (``exact_consistent_set``,
no SOS) consistent with all but the tolerated ranges yet outside every
cluster (in brackets, outside the box when the beacon is ``ok``): both must
be 0; and ``settings.chosen`` when the JSON has it.  ``E``, the scale interval
and the tolerated count come from the JSON (a beacon's own ``error_bound`` /
``scale_interval`` when present, else ``settings.chosen``, else ``settings``).

Then the targets as PASS/FAIL lines ("inside" counts every beacon: each
generated set meets its stated assumptions by construction, its outliers
listed; a beacon whose truth the used band and budget do not cover is
reported in ``truth viol/tol``).  ``--loo`` also runs Plaza1's
leave-one-out calibration (``sosbox calibrate RANGES --beacons OTHERS.csv``
plus ``--calibrate-extra``, then ``map ... --calibration``).  Exit status 1
only on a soundness failure (a consistent grid point outside, or a covered
truth outside its box).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import resource
import shlex
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "plugins/sosbox-range/tests/support"))
sys.path.insert(0, str(Path(__file__).resolve().parent))

import travel_sets
from exact_consistent_set import fewest_violations

from sosbox_range import load_measurements, load_truth
from sosbox_range.io.measurements import plaza1

RADIO = ("plaza1", "outdoor", "indoor", "outliers25", "many40")
CLEAN = ("clean2d", "clean3d")
DEMO = "--model scale --error-bound 1 --outliers auto --min-size 0.01"


@dataclass
class Row:
    """One beacon's run and its scores."""

    beacon: str
    status: str
    cpu: float
    rss: float = 0.0
    size: float | None = None
    inside: bool | None = None
    centre_err: float | None = None
    estimate_err: float | None = None
    viol: int | None = None
    tolerated: int | None = None
    covered: bool | None = None
    grid_out: int | None = None
    grid_out_box: int | None = None
    chosen: str = ""
    stop: str = ""
    doc: dict[str, Any] = field(default_factory=dict)


def _cpu_limit(seconds: float) -> Callable[[], None]:
    """A ``preexec_fn`` capping the child's CPU time (SIGXCPU at the limit, SIGKILL 5 s later)."""

    def apply() -> None:
        limit = max(1, math.ceil(seconds))
        resource.setrlimit(resource.RLIMIT_CPU, (limit, limit + 5))

    return apply


def run_map(
    files: travel_sets.SetFiles, beacon: str, out: Path, args: argparse.Namespace, more: list[str]
) -> tuple[str, float, float, dict[str, Any], str]:
    """``sosbox map`` for one beacon: (exit status or 'killed (...)', CPU s, peak MB, JSON, stderr).

    CPU and peak memory are the child's own (``os.wait4``), start-up included.
    """
    cmd = [sys.executable, "-m", "sosbox.cli.main", "map", str(files.ranges)]
    cmd += ["--trajectory", str(files.trajectory), "--beacon", beacon, "-o", str(out)]
    cmd += ["--time-budget", f"{args.time_budget:g}", *shlex.split(args.extra), *more]
    out.unlink(missing_ok=True)
    with tempfile.TemporaryFile("w+") as err:
        p = subprocess.Popen(
            cmd, stdout=subprocess.DEVNULL, stderr=err, preexec_fn=_cpu_limit(args.cpu_limit)
        )
        deadline = time.monotonic() + args.timeout
        wall_killed = False
        while True:
            pid, status, usage = os.wait4(p.pid, os.WNOHANG)
            if pid:
                break
            if time.monotonic() > deadline:
                p.kill()
                _, status, usage = os.wait4(p.pid, 0)
                wall_killed = True
                break
            time.sleep(0.05)
        p.returncode = code_n = os.waitstatus_to_exitcode(status)
        err.seek(0)
        text = err.read()
    if wall_killed:
        code = "killed (wall)"
    elif code_n in (-signal.SIGXCPU, -signal.SIGKILL):
        code = "killed (CPU)"
    else:
        code = str(code_n)
    cpu = usage.ru_utime + usage.ru_stime
    doc = json.loads(out.read_text()) if code_n in (0, 1) and out.is_file() else {}
    return code, cpu, usage.ru_maxrss / 1024, doc, text


def _value(x: Any) -> Any:
    """A chosen setting's value: the number itself or the ``value`` of ``{value, how}``."""
    return x.get("value") if isinstance(x, dict) else x


def used_settings(doc: dict[str, Any], b: dict[str, Any]) -> tuple[float, tuple[float, float]]:
    """The band ``E`` and the searched scale interval of beacon ``b`` (range model: (1, 1))."""
    settings = doc.get("settings", {})
    chosen = settings.get("chosen") or {}
    own = (b.get("chosen") or {}).get("error_bound")
    e = _value(own) if own is not None else settings.get("error_bound", 0.0)
    if not isinstance(e, int | float):  # "auto" without a beacon's own record
        e = (chosen.get("error_bound") or {}).get("per_beacon", {}).get(b["id"], 0.0)
    scale = b.get("scale_interval", _value(chosen.get("scale_interval")))
    if scale is None and settings.get("model") == "scaled":
        scale = settings.get("scale")
    if scale is None and isinstance(settings.get("scale"), int | float):
        scale = (settings["scale"], settings["scale"])
    if isinstance(scale, dict):
        scale = (scale["lo"], scale["hi"])
    lo, hi = scale if scale is not None else (1.0, 1.0)
    return float(e), (float(lo), float(hi))


def _grid(lo: np.ndarray, hi: np.ndarray, points: int) -> np.ndarray:
    """A regular grid of about ``points`` points over the box ``[lo, hi]``."""
    dim = lo.size
    step = float(np.prod(hi - lo) / points) ** (1 / dim) or 1e-3
    axes = [np.arange(a + step / 2, b, step) for a, b in zip(lo, hi, strict=True)]
    mesh = np.meshgrid(*axes, indexing="ij")
    return np.stack([m.ravel() for m in mesh], axis=1)


def score(row: Row, b: dict[str, Any], doc: dict[str, Any], pos, rng, truth, points: int) -> None:  # type: ignore[no-untyped-def]
    """Fill ``row`` from the beacon's JSON: the truth checks and the brute-force grid."""
    dim = pos.shape[1]
    t = np.asarray(truth, dtype=np.float64)
    e, scale = used_settings(doc, b)
    row.tolerated = int(b.get("outliers_tolerated") or 0)
    row.viol = int(fewest_violations(t[None, :], pos, rng, e, scale)[0])
    row.covered = row.viol <= row.tolerated
    chosen = doc.get("settings", {}).get("chosen")
    row.chosen = json.dumps(chosen, separators=(",", ":")) if chosen else ""
    boxes = [(np.asarray(c["lo"][:dim]), np.asarray(c["hi"][:dim])) for c in b.get("clusters", [])]
    init = b.get("initial_box")
    if b.get("box") is not None:
        lo, hi = np.asarray(b["box"]["lo"]), np.asarray(b["box"]["hi"])
        row.size = float(np.prod(hi - lo))
        row.inside = bool(np.all(lo <= t) and np.all(t <= hi))
        centre = (lo + hi) / 2
        row.centre_err = float(np.linalg.norm(centre - t))
        est = b.get("estimate")
        if est is not None and np.linalg.norm(np.asarray(est) - centre) > 1e-9:
            row.estimate_err = float(np.linalg.norm(np.asarray(est) - t))
    if points <= 0 or init is None:
        return
    ilo, ihi = np.asarray(init["lo"]), np.asarray(init["hi"])
    grids = [_grid(ilo, ihi, points // 2)]
    if boxes:
        wlo = np.min([c[0] for c in boxes], axis=0)
        whi = np.max([c[1] for c in boxes], axis=0)
        pad = np.maximum(0.5 * (whi - wlo), 0.05)
        grids.append(_grid(np.maximum(wlo - pad, ilo), np.minimum(whi + pad, ihi), points // 2))
    g = np.concatenate(grids)
    consistent = g[fewest_violations(g, pos, rng, e, scale) <= row.tolerated]
    in_any = np.zeros(len(consistent), dtype=bool)
    for clo, chi in boxes:
        in_any |= np.all((consistent >= clo) & (consistent <= chi), axis=1)
    row.grid_out = int(np.count_nonzero(~in_any))
    if b.get("status") == "ok" and b.get("box") is not None:
        lo, hi = np.asarray(b["box"]["lo"]), np.asarray(b["box"]["hi"])
        row.grid_out_box = int(
            np.count_nonzero(~np.all((consistent >= lo) & (consistent <= hi), 1))
        )


def set_files(name: str, root: Path) -> tuple[travel_sets.SetFiles, dict[str, object]]:
    """The files of a set (generated into ``root``) and its stated assumptions."""
    if name == "plaza1":
        d = plaza1()
        return travel_sets.SetFiles(d.ranges, d.trajectory, d.beacons), {}
    ts = travel_sets.generate(name)
    return travel_sets.write_set(ts, root / name), ts.assumptions


def _f(x: float | None, fmt: str = ".3g") -> str:
    return "-" if x is None else format(x, fmt)


def table(name: str, rows: list[Row], dim: int) -> None:
    unit = "m^3" if dim == 3 else "m^2"
    print(
        f"| beacon | status | box {unit} | inside | centre err m | estimate err m | CPU s | MB "
        "| truth viol/tol | grid out (box) | chosen |"
    )
    print("|---|---|---:|---|---:|---:|---:|---:|---:|---:|---|")
    for r in rows:
        inside = "-" if r.inside is None else ("yes" if r.inside else "NO")
        viol = "-" if r.viol is None else f"{r.viol}/{r.tolerated}"
        grid = "-" if r.grid_out is None else str(r.grid_out)
        if r.grid_out_box is not None:
            grid += f" ({r.grid_out_box})"
        status = r.status + (f" ({r.stop})" if r.stop and r.stop != "exhausted" else "")
        print(
            f"| {r.beacon} | {status} | {_f(r.size)} | {inside} | {_f(r.centre_err, '.3f')} | "
            f"{_f(r.estimate_err, '.3f')} | {r.cpu:.1f} | {r.rss:.0f} | {viol} | {grid} | "
            f"{r.chosen or '-'} |"
        )
    print(flush=True)


def truth_check(
    name: str, files: travel_sets.SetFiles, first: Row, root: Path, args: argparse.Namespace
) -> str:
    """Map ``first`` again with ``--truth``: the same result, and its verdict agrees with ours."""
    out = root / f"{name}-{first.beacon}-truth.json"
    code, _, _, doc, _ = run_map(files, first.beacon, out, args, ["--truth", str(files.beacons)])
    b = doc.get("beacons", [{}])[0] if doc else {}
    if b.get("stop_reason") != "exhausted":
        return f"- info: {name}: the --truth rerun of {first.beacon} did not finish ({code})"
    keys = ("box", "size", "status", "outliers_tolerated", "clusters", "scale")
    same = all(b.get(k) == first.doc.get(k) for k in keys)
    agree = bool(b.get("contains_truth")) == bool(first.inside)
    return (
        f"- {'PASS' if same and agree else 'FAIL'}: {name}: --truth leaves beacon "
        f"{first.beacon}'s result unchanged ({'same' if same else 'DIFFERS'}; its "
        f"contains_truth {b.get('contains_truth')} vs scored {first.inside})"
    )


def map_set(name: str, root: Path, args: argparse.Namespace) -> tuple[list[Row], list[str]]:
    """Map every beacon of a set, score it, print its table; the lines of checks."""
    files, assumptions = set_files(name, root)
    data = load_measurements(files.ranges, trajectory=files.trajectory)
    truth = load_truth(files.beacons, data.dim)
    ids = data.ids[: args.beacons] if args.beacons else data.ids
    print(f"### {name}: {data.dim}D, {len(data.ids)} beacons, {data.n_measurements} ranges")
    print(f"`sosbox map ranges.csv --trajectory trajectory.csv {args.extra}`".replace(" `", "`"))
    print()
    rows: list[Row] = []
    notes: list[str] = []
    warned = False
    for bid in ids:
        out = root / f"{name}-{bid}.json"
        code, cpu, rss, doc, err = run_map(files, bid, out, args, [])
        warned |= any("unit" in ln.lower() for ln in err.splitlines() if "warning" in ln)
        b = doc.get("beacons", [{}])[0] if doc else {}
        row = Row(bid, code if code.startswith("killed") else b.get("status", f"exit {code}"), cpu)
        row.rss = rss
        row.stop = b.get("stop_reason", "")
        if b:
            one = data.beacon(bid)
            score(row, b, doc, one.positions, one.ranges, truth[bid], args.grid_points)
        row.doc = b
        rows.append(row)
    table(name, rows, data.dim)
    first = next((r for r in rows if r.stop == "exhausted"), None)
    if first is not None and not args.no_truth_check:
        notes.append(truth_check(name, files, first, root, args))
    if name == "centimetres":
        notes.append(f"- {'PASS' if warned else 'FAIL'}: centimetres: a warning naming units")
    if assumptions:
        stated = assumptions["outliers"]
        n_out = {k: len(v) for k, v in stated.items()}  # type: ignore[attr-defined]
        shown = (
            n_out
            if len(n_out) <= 8
            else f"{sum(n_out.values())} in all, most {max(n_out.values())}"
        )
        notes.append(f"- info: {name}: stated outliers per beacon {shown}")
    return rows, notes


def targets(results: dict[str, list[Row]]) -> list[tuple[bool, str]]:
    """Issue 20's targets on the sets that were run: (passed, line)."""
    lines: list[tuple[bool, str]] = []

    def worst(rows: list[Row], attr: str) -> float:
        vals = [getattr(r, attr) for r in rows]
        return math.inf if any(v is None for v in vals) else max(vals)

    if "plaza1" in results:
        rows = results["plaza1"]
        inside = sum(bool(r.inside) for r in rows)
        est = [r.estimate_err if r.estimate_err is not None else r.centre_err for r in rows]
        worst_est = math.inf if None in est else max(e for e in est if e is not None)
        ok = (
            inside == len(rows)
            and worst(rows, "size") <= 1.0
            and worst_est <= 0.15
            and worst(rows, "cpu") <= 10
        )
        lines.append(
            (
                ok,
                f"Plaza1: {inside}/{len(rows)} inside, largest box {worst(rows, 'size'):.3g} m^2 "
                f"(<= 1.0), worst estimate {worst_est:.3g} m (<= 0.15), most CPU "
                f"{worst(rows, 'cpu'):.1f} s (<= 10)",
            )
        )
    for name, rows in results.items():
        if name == "plaza1" or name not in RADIO + CLEAN:
            continue
        cap = 0.05 if name in CLEAN else 1.5
        inside = sum(bool(r.inside) for r in rows)
        big, cpu = worst(rows, "size"), worst(rows, "cpu")
        ok = inside == len(rows) and big <= cap and cpu <= 60
        lines.append(
            (
                ok,
                f"{name}: {inside}/{len(rows)} inside, largest box {big:.3g} (<= {cap}), most CPU "
                f"{cpu:.1f} s (<= 60)",
            )
        )
    return lines


def soundness(results: dict[str, list[Row]]) -> list[tuple[bool, str]]:
    lines = []
    for name, rows in results.items():
        out = sum(r.grid_out or 0 for r in rows) + sum(r.grid_out_box or 0 for r in rows)
        missed = [r.beacon for r in rows if r.covered and r.inside is False]
        lines.append(
            (
                out == 0 and not missed,
                f"soundness {name}: {out} consistent grid points outside; covered truths outside "
                f"their box: {missed or 'none'}",
            )
        )
    return lines


def leave_one_out(root: Path, args: argparse.Namespace) -> tuple[bool, str]:
    """Plaza1 with each beacon mapped on a calibration from the other three."""
    d = plaza1()
    files = travel_sets.SetFiles(d.ranges, d.trajectory, d.beacons)
    truth = load_truth(d.beacons)
    data = load_measurements(d.ranges)
    rows = []
    for bid in data.ids:
        others = root / f"surveyed-{bid}.csv"
        dim = data.dim
        others.write_text(
            ",".join(["beacon_id", *"xyz"[:dim]])
            + "\n"
            + "".join(f"{k},{','.join(map(repr, v))}\n" for k, v in truth.items() if k != bid)
        )
        cal = root / f"cal-{bid}.json"
        cmd = [sys.executable, "-m", "sosbox.cli.main", "calibrate", str(d.ranges)]
        cmd += ["--beacons", str(others), "-o", str(cal), *shlex.split(args.calibrate_extra)]
        done = subprocess.run(
            cmd, capture_output=True, text=True, timeout=args.timeout, check=False
        )
        if done.returncode != 0:
            rows.append(Row(bid, "calibrate failed", 0.0))
            print(f"calibration without {bid} failed: {done.stderr.strip()[-200:]}")
            continue
        code, cpu, rss, doc, _ = run_map(
            files, bid, root / f"loo-{bid}.json", args, ["--calibration", str(cal)]
        )
        b = doc.get("beacons", [{}])[0] if doc else {}
        row = Row(bid, code if code.startswith("killed") else b.get("status", f"exit {code}"), cpu)
        row.rss = rss
        if b:
            one = data.beacon(bid)
            score(row, b, doc, one.positions, one.ranges, truth[bid], args.grid_points)
        rows.append(row)
    print("### plaza1, leave-one-out calibration")
    table("plaza1-loo", rows, data.dim)
    sizes = [r.size for r in rows]
    big = math.inf if None in sizes else max(s for s in sizes if s is not None)
    inside = sum(bool(r.inside) for r in rows)
    ok = inside == len(rows) and big <= 0.6
    return ok, f"Plaza1 leave-one-out: {inside}/{len(rows)} inside, largest box {big:.3g} (<= 0.6)"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    names = ["plaza1", *travel_sets.SETS]
    parser.add_argument("--sets", default=",".join(names), help=f"of {','.join(names)}")
    parser.add_argument("--quick", action="store_true", help="2 beacons a set, smaller grids")
    parser.add_argument("--extra", default="", help='more flags, e.g. "' + DEMO + '"')
    parser.add_argument("--time-budget", type=float, default=60.0, help="--time-budget per beacon")
    parser.add_argument("--cpu-limit", type=float, default=None, help="CPU s (2 x budget + 30)")
    parser.add_argument("--timeout", type=float, default=None, help="wall s (4 x CPU limit)")
    parser.add_argument("--beacons", type=int, default=0, help="only the first N of each set")
    parser.add_argument("--grid-points", type=int, default=60000, help="0: no grid check")
    parser.add_argument("--keep", type=Path, default=None, help="write sets and results here")
    parser.add_argument("--no-truth-check", action="store_true")
    parser.add_argument("--loo", action="store_true", help="Plaza1 leave-one-out calibration")
    parser.add_argument("--calibrate-extra", default="", help="flags for sosbox calibrate")
    args = parser.parse_args()
    if args.cpu_limit is None:
        args.cpu_limit = 2 * args.time_budget + 30
    if args.timeout is None:
        args.timeout = 4 * args.cpu_limit
    if args.quick:
        args.beacons = args.beacons or 2
        args.grid_points = min(args.grid_points, 8000)
    with tempfile.TemporaryDirectory() as tmp:
        root = args.keep or Path(tmp)
        root.mkdir(parents=True, exist_ok=True)
        results: dict[str, list[Row]] = {}
        notes: list[str] = []
        for name in args.sets.split(","):
            results[name], more = map_set(name, root, args)
            notes += more
        checks = targets(results)
        sound = soundness(results)
        if args.loo:
            checks.append(leave_one_out(root, args))
    print("### Targets (issue 20)")
    print()
    for ok, line in checks:
        print(f"- {'PASS' if ok else 'FAIL'}: {line}")
    for ok, line in sound:
        print(f"- {'PASS' if ok else 'FAIL'}: {line}")
    print("\n".join(notes))
    return 0 if all(ok for ok, _ in sound) else 1


if __name__ == "__main__":
    sys.exit(main())
