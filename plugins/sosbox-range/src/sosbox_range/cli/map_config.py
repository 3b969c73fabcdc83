"""Option precedence for ``sosbox map``: defaults < ``--config`` TOML file < flags.

The TOML file holds the search settings at top level (``backend``,
``outlier_fraction``, ``min_size``, ..., one ``[backend_options.NAME]`` table
per backend, of which the chosen backend gets its own) and the mapping options
in a ``[map]`` table::

    outlier_fraction = 0.1
    min_size = 0.01
    [backend_options.clarabel]        # used with --backend clarabel
    max_iter = 50
    [map]
    error_bound = 4.0
    box = [[-80, -40], [60, 100]]     # [lo, hi]
    method = "sosbox"                 # or trilat, lm, occgrid, robust-lm
    jobs = 2
    beacons = ["0", "5"]
    model = "scale"                   # or "range" (exact / bounded error)
    scale_interval = [0.8, 1.2]       # the scale model's s interval
    scale_resolution = 0.002          # the width below which s is not split
    # scale = 0.934                   # a known scale instead (range model only)
    executor = "dask"                 # or "process" (default: the built-in pool)
    scheduler = "tcp://host:8786"     # dask: an existing cluster (default: a LocalCluster)
    fail_fast = true                  # stop at the first beacon that raises
    connect_timeout = 10.0            # dask: seconds to reach the scheduler
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from sosbox.plugin_api import (
    FLAG_FOR,
    ConfigError,
    Settings,
    apply_overrides,
    check_backend_options,
    load_toml,
    non_negative,
    normal,
    parse_float,
    positive,
    settings_overrides,
    syntax_note,
    unknown_name,
)
from sosbox_range.io.measurements import MAX_ABS_VALUE
from sosbox_range.mapping.budget import AUTO_K
from sosbox_range.mapping.options import METHODS, MapOptions
from sosbox_range.models.range_models import BoundedError, ExactRange, RangeModel, ScaledRange
from sosbox_range.models.registry import MODELS
from sosbox_range.parallel.executors import CONNECT_TIMEOUT

if TYPE_CHECKING:
    import argparse

__all__ = [
    "FLAG_FOR",
    "MAP_KEYS",
    "ModelFlags",
    "RunConfig",
    "flag_values",
    "parse_outliers",
    "resolve",
    "resolve_args",
]

MAP_KEYS = (
    "error_bound",
    "box",
    "jobs",
    "beacons",
    "method",
    "model",
    "scale_interval",
    "scale",
    "scale_resolution",
    "calibration",
    "executor",
    "scheduler",
    "fail_fast",
    "connect_timeout",
)
#: The ``[map]`` key of each model option -> its flag.
_MODEL_FLAG = {
    "model": "--model",
    "scale_interval": "--scale-interval",
    "scale": "--scale",
    "scale_resolution": "--scale-resolution",
    "calibration": "--calibration",
}


@dataclass(frozen=True)
class ModelFlags:
    """The model flags of ``sosbox map`` (None: not given)."""

    model: str | None = None
    scale_interval: Sequence[float] | None = None
    scale: float | None = None
    scale_resolution: float | None = None
    calibration: str | None = None


@dataclass(frozen=True)
class RunConfig:
    """The resolved options of one ``sosbox map`` run."""

    options: MapOptions
    jobs: int
    beacons: tuple[str, ...] | None
    #: ``process`` (the built-in pool) or ``dask`` (see :mod:`sosbox_range.parallel.executors`).
    executor: str = "process"
    #: A Dask scheduler's address (None: a LocalCluster).
    scheduler: str | None = None
    #: Stop at the first beacon whose task raises.
    fail_fast: bool = False
    #: Whether ``jobs`` was given (by the flag or the file), not the default.
    jobs_given: bool = False
    #: Dask: seconds to reach the scheduler and hear it answer.
    connect_timeout: float = CONNECT_TIMEOUT


def _box_from_numbers(numbers: Sequence[float], source: str) -> tuple[list[float], list[float]]:
    if len(numbers) not in (4, 6):
        raise ConfigError(
            f"{source}: needs 4 numbers (XMIN YMIN XMAX YMAX) or 6 "
            f"(XMIN YMIN ZMIN XMAX YMAX ZMAX), got {len(numbers)}"
        )
    half = len(numbers) // 2
    return _normal_corners(list(numbers[:half]), list(numbers[half:]), source)


def _box_from_toml(value: Any, source: str) -> tuple[list[float], list[float]]:
    try:
        lo, hi = value
        lo, hi = [_toml_number(v) for v in lo], [_toml_number(v) for v in hi]
    except (TypeError, ValueError):
        raise ConfigError(f"{source}: box must be [[lo...], [hi...]], got {value!r}") from None
    return _normal_corners(lo, hi, source)


def _toml_number(value: Any) -> float:
    """A box corner of the file: a TOML number (a string such as "1_0" is no number)."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise TypeError(value)
    return float(value)


def _normal_corners(
    lo: list[float], hi: list[float], source: str
) -> tuple[list[float], list[float]]:
    for corner in (*lo, *hi):
        normal(corner, f"{source}: box corner")
    return lo, hi


def _jobs(value: Any, source: str) -> int:
    from sosbox_range.parallel.workers import resolve_jobs

    return resolve_jobs(value, source)


def _error_bound(value: Any, source: str) -> float:
    non_negative(value, f"{source}: error bound", shown=lambda v: f"{v:g}", is_normal=True)
    if value > MAX_ABS_VALUE:
        raise ConfigError(
            f"{source}: error bound {value:g} is too large (at most {MAX_ABS_VALUE:g}: "
            "the search squares distances in double precision)"
        )
    return float(value)


def parse_outliers(text: str) -> tuple[float | None, float | None]:
    """``--outliers``: a fraction, ``auto`` or ``auto:K`` -> ``(fraction, K)``, one of them None."""
    if text == "auto" or text.startswith("auto:"):
        k_text = text[5:] if text != "auto" else repr(AUTO_K)
        try:
            k = parse_float(k_text)
        except ValueError:
            k = math.nan
        if not math.isfinite(k) or k < 0:
            raise ConfigError(f"--outliers: auto:K needs a number K >= 0, got {text!r}")
        return None, k
    try:
        return parse_float(text), None
    except ValueError:
        raise ConfigError(
            f"--outliers: expected a fraction in [0, 1), auto or auto:K, got {text!r}"
            f"{syntax_note(text)}"
        ) from None


def _merged(flags: ModelFlags, extra: Mapping[str, Any], src: str) -> dict[str, tuple[Any, str]]:
    """Model option -> ``(value, source)``, a flag over the file's ``[map]`` key."""
    out: dict[str, tuple[Any, str]] = {}
    for key, flag in _MODEL_FLAG.items():
        value = getattr(flags, key)
        if value is not None:
            out[key] = (value, flag)
        elif key in extra:
            out[key] = (extra[key], f"{src} {key}")
    return out


def _positive(value: Any, source: str, what: str) -> float:
    return positive(value, f"{source}: {what}", wanted="a finite number > 0", is_normal=True)


def _scale_interval(value: Any, source: str) -> tuple[float, float]:
    if isinstance(value, str) or not isinstance(value, Sequence) or len(value) != 2:
        raise ConfigError(f"{source}: the scale interval must be two numbers LO HI, got {value!r}")
    lo, hi = (_positive(v, source, "a scale bound") for v in value)
    if not lo < hi:
        raise ConfigError(f"{source}: the scale interval must have LO < HI, got {lo:g} {hi:g}")
    return lo, hi


def _calibrated_interval(path: Any, source: str, dim: int | None) -> tuple[float, float]:
    """The scale interval of a calibration file (loaded lazily: a module of its own)."""
    if not isinstance(path, str):
        raise ConfigError(f"{source}: calibration must be a file path, got {path!r}")
    from sosbox_range.mapping.calibration import load_calibration

    lo, hi = load_calibration(path, dim or 2)
    return _scale_interval([lo, hi], f"{source} {path}")


def _model(
    flags: ModelFlags, extra: Mapping[str, Any], src: str, e: float, dim: int | None
) -> tuple[RangeModel, float | None]:
    """The range model and the known scale (None) the options select."""
    given = _merged(flags, extra, src)
    name, name_src = given.get("model", ("range", "--model"))
    if name not in MODELS:
        head = f"{name_src}: unknown model {name!r}"
        raise ConfigError(unknown_name(head, name, MODELS, f"choose from {', '.join(MODELS)}"))
    if "scale" in given:
        clash = [given[k][1] for k in ("scale_interval", "calibration") if k in given]
        if name == "scale":
            clash.insert(0, name_src.replace("--model", "--model scale"))
        if clash:
            raise ConfigError(
                f"{given['scale'][1]}: a known scale cannot be combined with {clash[0]} "
                "(the scale model searches s)"
            )
        scale = _positive(given["scale"][0], given["scale"][1], "the scale")
        return (BoundedError(e) if e > 0 else ExactRange()), scale
    if name != "scale":
        for key in ("scale_interval", "scale_resolution", "calibration"):
            if key in given:
                raise ConfigError(f"{given[key][1]}: needs --model scale (model is {name!r})")
        return (BoundedError(e) if e > 0 else ExactRange()), None
    if "scale_interval" in given and "calibration" in given:
        raise ConfigError(
            f"{given['calibration'][1]}: cannot be combined with {given['scale_interval'][1]}"
        )
    interval = (0.8, 1.2)
    if "scale_interval" in given:
        interval = _scale_interval(*given["scale_interval"])
    if "calibration" in given:
        interval = _calibrated_interval(*given["calibration"], dim)
    resolution = ScaledRange(e).scale_resolution
    if "scale_resolution" in given:
        resolution = _positive(*given["scale_resolution"], "the scale resolution")
    return ScaledRange(e, interval, resolution), None


def _make_options(
    settings: Settings,
    error_bound: float,
    box: Any,
    source: str,
    method: str = "sosbox",
    **model_options: Any,
) -> MapOptions:
    try:
        return MapOptions(settings, error_bound, box, method, **model_options)
    except ConfigError as exc:
        raise ConfigError(f"{source}: {exc}") from None


def resolve(
    flags: Mapping[str, Any],
    config_file: str | Path | None = None,
    *,
    error_bound: float | None = None,
    box: Sequence[float] | None = None,
    jobs: int | None = None,
    beacons: Sequence[str] | None = None,
    method: str | None = None,
    model: ModelFlags | None = None,
    auto_outliers: float | None = None,
    dim: int | None = None,
    executor: str | None = None,
    scheduler: str | None = None,
    fail_fast: bool | None = None,
    connect_timeout: float | None = None,
) -> RunConfig:
    """Merge defaults, the TOML file and the flags (None = flag not given).

    ``flags`` maps Settings fields to flag values; each is applied on its own
    so that an invalid value is reported with the flag's name.  ``model``
    holds the model flags, ``auto_outliers`` the ``K`` of ``--outliers
    auto:K``; ``dim`` is the measurements' (for a calibration file).
    """
    settings, extra = _read_config(config_file)
    settings = apply_overrides(settings, flags)
    check_backend_options(settings)
    src = f"{config_file} [map]"
    e = _error_bound_of(extra, src, error_bound)
    corners, box_source = _box_of(extra, src, box)
    n_jobs = _jobs(extra.get("jobs", 1), src)
    if jobs is not None:
        n_jobs = _jobs(jobs, "--jobs")
    ids = _beacons_of(extra, src, beacons)
    chosen_method = _method_of(extra, src, method)
    chosen_model, scale = _model(model or ModelFlags(), extra, src, e, dim)
    options = _make_options(
        settings,
        e,
        corners,
        box_source,
        chosen_method,
        model=chosen_model,
        range_scale=scale,
        auto_outliers=auto_outliers,
    )
    timeout = _timeout_of(extra, src, connect_timeout)
    run = _run_options(extra, src, executor, scheduler, fail_fast)
    return RunConfig(
        options,
        n_jobs,
        ids,
        *run,
        jobs_given=jobs is not None or "jobs" in extra,
        connect_timeout=timeout,
    )


def _read_config(config_file: str | Path | None) -> tuple[Settings, dict[str, Any]]:
    """The search settings and the ``[map]`` table of ``config_file`` (defaults if None)."""
    if config_file is None:
        return Settings(), {}
    search, sections = load_toml(config_file, sections=["map"])
    settings = Settings.from_mapping(search, source=str(config_file))
    extra = sections.get("map", {})
    unknown = sorted(set(extra) - set(MAP_KEYS))
    if unknown:
        head = f"{config_file}: unknown [map] option {unknown[0]!r}"
        rest = f"valid: {', '.join(MAP_KEYS)}"
        raise ConfigError(unknown_name(head, unknown[0], MAP_KEYS, rest))
    return settings, extra


def _error_bound_of(extra: Mapping[str, Any], src: str, flag: float | None) -> float:
    """The error bound: ``--error-bound`` over the file's, else 0."""
    e = 0.0
    if "error_bound" in extra:
        e = _error_bound(extra["error_bound"], src)
    if flag is not None:
        e = _error_bound(flag, "--error-bound")
    return e


def _box_of(extra: Mapping[str, Any], src: str, flag: Sequence[float] | None) -> tuple[Any, str]:
    """The box's corners (None: the default box) and where they were given."""
    corners: Any = None
    box_source = "--box"
    if "box" in extra:
        corners, box_source = _box_from_toml(extra["box"], src), src
    if flag is not None:
        corners, box_source = _box_from_numbers(flag, "--box"), "--box"
    return corners, box_source


def _beacons_of(
    extra: Mapping[str, Any], src: str, flag: Sequence[str] | None
) -> tuple[str, ...] | None:
    """The beacon ids to map (None: every beacon): ``--beacon`` over the file's list."""
    chosen = extra.get("beacons")
    if chosen is not None and (
        not isinstance(chosen, list) or not all(isinstance(b, str | int) for b in chosen)
    ):
        raise ConfigError(f"{src}: beacons must be a list of ids, got {chosen!r}")
    if flag is not None:
        chosen = list(flag)
    return None if chosen is None else tuple(str(b) for b in chosen)


def _method_of(extra: Mapping[str, Any], src: str, flag: str | None) -> str:
    """The mapping method: ``--method`` over the file's, else ``sosbox``."""
    chosen_method = extra.get("method", "sosbox")
    method_source = src
    if flag is not None:
        chosen_method, method_source = flag, "--method"
    if not isinstance(chosen_method, str) or chosen_method not in METHODS:
        head = f"{method_source}: unknown method {chosen_method!r}"
        rest = f"choose from {', '.join(METHODS)}"
        raise ConfigError(unknown_name(head, chosen_method, METHODS, rest))
    return chosen_method


def _timeout_of(extra: Mapping[str, Any], src: str, flag: float | None) -> float:
    """Dask's connect timeout: ``--connect-timeout`` over the file's, else the default."""
    timeout = CONNECT_TIMEOUT
    if "connect_timeout" in extra:
        timeout = _positive(extra["connect_timeout"], src, "connect_timeout")
    if flag is not None:
        timeout = _positive(flag, "--connect-timeout", "connect_timeout")
    return timeout


def flag_values(args: argparse.Namespace) -> tuple[dict[str, Any], ModelFlags, float | None]:
    """The Settings flags, the model flags and ``K`` of ``--outliers auto:K``."""
    fraction, auto_k = (
        (None, None) if args.outliers_spec is None else parse_outliers(args.outliers_spec)
    )
    model_flags = ModelFlags(
        args.model, args.scale_interval, args.scale, args.scale_resolution, args.calibration
    )
    settings_flags = {
        **settings_overrides(args),
        "outlier_fraction": fraction,
        "record_explored": True if args.show_explored else None,
    }
    return settings_flags, model_flags, auto_k


def resolve_args(
    args: argparse.Namespace,
    flags: tuple[dict[str, Any], ModelFlags, float | None],
    dim: int,
) -> RunConfig:
    """The run's options: defaults < ``--config`` < flags (:func:`resolve`)."""
    settings_flags, model_flags, auto_k = flags
    return resolve(
        settings_flags,
        args.config,
        error_bound=args.error_bound,
        box=args.box,
        jobs=args.jobs,
        beacons=args.beacon,
        method=args.method,
        model=model_flags,
        auto_outliers=auto_k,
        dim=dim,
        executor=args.executor,
        scheduler=args.scheduler,
        fail_fast=args.fail_fast or None,
        connect_timeout=args.connect_timeout,
    )


def _run_options(
    extra: Mapping[str, Any],
    src: str,
    executor: str | None,
    scheduler: str | None,
    fail_fast: bool | None,
) -> tuple[str, str | None, bool]:
    """``(executor, scheduler, fail_fast)``: a flag over the file's ``[map]`` key."""
    from sosbox_range.parallel.executors import check_executor

    name, name_src = extra.get("executor", "process"), f"{src} executor"
    if executor is not None:
        name, name_src = executor, "--executor"
    address = scheduler if scheduler is not None else extra.get("scheduler")
    chosen, address = check_executor(name, address, name_src)
    stop = extra.get("fail_fast", False)
    if not isinstance(stop, bool):
        raise ConfigError(f"{src}: fail_fast must be true or false, got {stop!r}")
    return chosen, address, bool(fail_fast) or stop
