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
    model = "scale"                   # (default) or "range" (s = 1: exact / bounded error)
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
from collections.abc import Callable, Mapping, Sequence
from functools import partial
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
from sosbox_range.cli.map_defaults import AUTO, data_choices
from sosbox_range.cli.map_values import (
    AUTO_KEYS,
    DEFAULT_MODEL,
    FLAG_OF,
    MAP_KEYS,
    MODEL_KEYS,
    Given,
    ModelFlags,
    RunConfig,
    calibrated_interval,
)
from sosbox_range.io.measurements import MAX_ABS_VALUE
from sosbox_range.mapping.budget import AUTO_K
from sosbox_range.mapping.options import METHODS, MapOptions
from sosbox_range.models.range_models import (
    DEFAULT_SCALE_RESOLUTION,
    RANGE,
    SCALE,
    BoundedError,
    RangeModel,
    ScaledRange,
    model_for,
)
from sosbox_range.models.registry import MODELS
from sosbox_range.parallel.executors import CONNECT_TIMEOUT, check_executor
from sosbox_range.parallel.workers import resolve_jobs

if TYPE_CHECKING:
    import argparse

__all__ = [
    "FLAG_FOR",
    "MAP_KEYS",
    "ModelFlags",
    "RunConfig",
    "parse_outliers",
    "resolve",
    "resolve_args",
]


_POSITIVE = partial(positive, wanted="a finite number > 0", is_normal=True)
#: How a number option is checked, and what its messages call it.
_NUMBERS: dict[str, tuple[Callable[..., float], str]] = {
    "error_bound": (
        partial(non_negative, shown=lambda v: f"{v:g}", is_normal=True),
        "error bound",
    ),
    "box": (normal, "box corner"),
    "scale": (_POSITIVE, "the scale"),
    "scale_interval": (_POSITIVE, "a scale bound"),
    "scale_resolution": (_POSITIVE, "the scale resolution"),
    "connect_timeout": (_POSITIVE, "connect_timeout"),
}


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
    given = {
        "error_bound": error_bound,
        "box": box,
        "jobs": jobs,
        "beacons": beacons,
        "method": method,
        **vars(model or ModelFlags()),
        "executor": executor,
        "scheduler": scheduler,
        "fail_fast": fail_fast,
        "connect_timeout": connect_timeout,
    }
    settings_flags = {k: v for k, v in flags.items() if not (k == "min_size" and _is_auto(v))}
    return _resolve(
        given,
        config_file,
        dim,
        lambda fraction: settings_flags,
        None,
        auto_outliers,
        min_size=flags.get("min_size"),
    )


def resolve_args(args: argparse.Namespace, dim: int) -> RunConfig:
    """The run's options from ``sosbox map``'s arguments: defaults < ``--config`` < flags."""
    given = {key: getattr(args, key) for key in MAP_KEYS if key != "beacons"}
    given |= {"beacons": args.beacon, "fail_fast": args.fail_fast or None}

    min_size = args.min_size_spec

    def settings_flags(fraction: float | None) -> dict[str, Any]:
        return {
            **settings_overrides(args),
            "outlier_fraction": fraction,
            "min_size": None if _is_auto(min_size) else min_size,
            "record_explored": True if args.show_explored else None,
        }

    return _resolve(
        given, args.config, dim, settings_flags, args.outliers_spec, None, min_size=min_size
    )


def _resolve(
    flags: Mapping[str, Any],
    config_file: str | Path | None,
    dim: int | None,
    settings_flags: Callable[[float | None], Mapping[str, Any]],
    outliers: str | None,
    auto_k: float | None,
    min_size: Any = None,
) -> RunConfig:
    """The run's options: each value read once (a flag over the file's ``[map]`` key) and checked.

    The shapes and choices first (:func:`_given`), then every number, the
    settings and backend options, the jobs and the executor; the model and
    the :class:`MapOptions` are built once from the checked values.
    """
    settings, extra, search_keys = _read_config(config_file)
    src = f"{config_file} [map]"
    given = _given(flags, extra, src)
    fraction, k = (None, auto_k) if outliers is None else parse_outliers(outliers)
    numbers = {
        key: [
            v if key in AUTO_KEYS and _is_auto(v) else check(v, f"{where}: {what}")
            for v, where in given.numbers.get(key, [])
        ]
        for key, (check, what) in _NUMBERS.items()
    }
    auto = data_choices(
        error_bounds=numbers["error_bound"] or [AUTO],
        min_size=min_size if min_size is not None else search_keys.get("min_size"),
        scale_resolution=(numbers["scale_resolution"] or [None])[-1],
        scale_model=given.model == SCALE.name,
        outliers_given=outliers is not None
        or auto_k is not None
        or "outlier_fraction" in search_keys,
        auto_k=AUTO_K,
        tighten=tighten_of(flags.get("tighten"), extra, src),
    )
    bounds = zip(numbers["error_bound"], given.numbers["error_bound"], strict=True)
    for e, (_, where) in bounds:
        if not _is_auto(e) and e > MAX_ABS_VALUE:
            raise ConfigError(
                f"{where}: error bound {e:g} is too large (at most {MAX_ABS_VALUE:g}: "
                "the search squares distances in double precision)"
            )
    numbers["error_bound"] = [e for e in numbers["error_bound"] if not _is_auto(e)]
    numbers["scale_resolution"] = [w for w in numbers["scale_resolution"] if not _is_auto(w)]
    if "error_bound" in auto.choose:
        numbers["error_bound"] = []
    k = k if auto.auto_outliers is None else auto.auto_outliers
    interval = None
    if numbers["scale_interval"]:
        lo, hi = numbers["scale_interval"]
        interval = (lo, hi)
        if not lo < hi:
            where = given.numbers["scale_interval"][0][1]
            raise ConfigError(f"{where}: the scale interval must have LO < HI, got {lo:g} {hi:g}")
    settings = apply_overrides(settings, settings_flags(fraction))
    check_backend_options(settings)
    n_jobs = [resolve_jobs(value, where) for value, where in given.jobs][-1]
    chosen, address = check_executor(*given.executor)
    if given.calibration is not None:
        interval = calibrated_interval(*given.calibration, dim)
    e = ([0.0] + numbers["error_bound"])[-1]
    scale = numbers["scale"][-1] if numbers["scale"] else None
    model: RangeModel = model_for(e)  # the range model: exact, or bounded error with e > 0
    if "error_bound" in auto.choose:
        model = BoundedError(0.0)  # its band is each beacon's own
    if given.model == SCALE.name:
        resolution = (numbers["scale_resolution"] or [DEFAULT_SCALE_RESOLUTION])[-1]
        model = ScaledRange(e, interval or (0.8, 1.2), resolution)
    corners, box_source = given.box
    try:
        options = MapOptions(
            settings,
            box=corners,
            method=given.method,
            model=model,
            range_scale=scale,
            auto_outliers=k,
            choose=auto.choose if given.method == "sosbox" else (),
            tighten=auto.tighten,
            point_estimate=auto.point_estimate,
        )
    except ConfigError as exc:
        raise ConfigError(f"{box_source}: {exc}") from None
    return RunConfig(
        options,
        n_jobs,
        given.beacons,
        chosen,
        address,
        given.fail_fast,
        jobs_given=given.jobs_given,
        connect_timeout=([CONNECT_TIMEOUT] + numbers["connect_timeout"])[-1],
    )


def _given(flags: Mapping[str, Any], extra: Mapping[str, Any], src: str) -> Given:
    """Each option of ``flags`` (None: not given) over the ``[map]`` table ``extra``, read once.

    Choices (method, model, executor), lists and shapes are checked here;
    the numbers are collected with their sources for :func:`_resolve`.
    """
    g = Given()

    def both(key: str) -> list[tuple[Any, str]]:
        file = [(extra[key], src)] if key in extra else []
        return file + ([(flags[key], FLAG_OF[key])] if flags.get(key) is not None else [])

    g.numbers["error_bound"] = both("error_bound")
    g.numbers["connect_timeout"] = both("connect_timeout")
    flag_jobs = flags.get("jobs")
    g.jobs = [(extra.get("jobs", 1), src)] + ([] if flag_jobs is None else [(flag_jobs, "--jobs")])
    g.jobs_given = flag_jobs is not None or "jobs" in extra
    boxes = [(box_from_toml(extra["box"], src), src)] if "box" in extra else []
    if flags.get("box") is not None:
        boxes.append((box_from_numbers(flags["box"], "--box"), "--box"))
    g.numbers["box"] = [(c, w) for (lo, hi), w in boxes for c in (*lo, *hi)]
    g.box = boxes[-1] if boxes else (None, "--box")
    g.beacons = beacons_of(extra.get("beacons"), flags.get("beacons"), src)
    g.method = method_of(*(both("method") or [("sosbox", src)])[-1])
    model: dict[str, tuple[Any, str]] = {}
    for key in MODEL_KEYS:
        if flags.get(key) is not None:
            model[key] = (flags[key], FLAG_OF[key])
        elif key in extra:
            model[key] = (extra[key], f"{src} {key}")
    _model(g, model)
    name, name_src = extra.get("executor", "process"), f"{src} executor"
    if flags.get("executor") is not None:
        name, name_src = flags["executor"], "--executor"
    address = flags.get("scheduler")
    g.executor = (name, extra.get("scheduler") if address is None else address, name_src)
    stop = extra.get("fail_fast", False)
    if not isinstance(stop, bool):
        raise ConfigError(f"{src}: fail_fast must be true or false, got {stop!r}")
    g.fail_fast = bool(flags.get("fail_fast")) or stop
    return g


def _model(g: Given, given: Mapping[str, tuple[Any, str]]) -> None:
    """The model of ``g`` and its options (``given``: key -> the winning value and source)."""
    # A known scale is the range model's; otherwise the default model searches s.
    default = RANGE.name if "scale" in given else DEFAULT_MODEL
    name, name_src = given.get("model", (default, "--model"))
    if name not in MODELS:
        head = f"{name_src}: unknown model {name!r}"
        raise ConfigError(unknown_name(head, name, MODELS, f"choose from {', '.join(MODELS)}"))
    g.model = name
    if "scale" in given:
        clash = [given[k][1] for k in ("scale_interval", "calibration") if k in given]
        if name == SCALE.name:
            clash.insert(0, name_src.replace("--model", f"--model {SCALE.name}"))
        if clash:
            raise ConfigError(
                f"{given['scale'][1]}: a known scale cannot be combined with {clash[0]} "
                "(the scale model searches s)"
            )
        g.numbers["scale"] = [given["scale"]]
        return
    if name != SCALE.name:
        for key in ("scale_interval", "scale_resolution", "calibration"):
            if key in given:
                raise ConfigError(f"{given[key][1]}: needs --model scale (model is {name!r})")
        return
    if "scale_interval" in given and "calibration" in given:
        raise ConfigError(
            f"{given['calibration'][1]}: cannot be combined with {given['scale_interval'][1]}"
        )
    if "scale_interval" in given:
        value, where = given["scale_interval"]
        if isinstance(value, str) or not isinstance(value, Sequence) or len(value) != 2:
            raise ConfigError(
                f"{where}: the scale interval must be two numbers LO HI, got {value!r}"
            )
        g.numbers["scale_interval"] = [(v, where) for v in value]
    if "calibration" in given:
        path, where = given["calibration"]
        if not isinstance(path, str):
            raise ConfigError(f"{where}: calibration must be a file path, got {path!r}")
        g.calibration = (path, where)
    if "scale_resolution" in given:
        g.numbers["scale_resolution"] = [given["scale_resolution"]]


def _read_config(
    config_file: str | Path | None,
) -> tuple[Settings, dict[str, Any], dict[str, Any]]:
    """The search settings, the ``[map]`` table and the top-level keys of ``config_file``."""
    if config_file is None:
        return Settings(), {}, {}
    search, sections = load_toml(config_file, sections=["map", "calibrate"])
    settings = Settings.from_mapping(search, source=str(config_file))
    extra = sections.get("map", {})
    unknown = sorted(set(extra) - set(MAP_KEYS))
    if unknown:
        head = f"{config_file}: unknown [map] option {unknown[0]!r}"
        rest = f"valid: {', '.join(MAP_KEYS)}"
        raise ConfigError(unknown_name(head, unknown[0], MAP_KEYS, rest))
    return settings, extra, dict(search)


def box_from_numbers(numbers: Sequence[float], source: str) -> tuple[list[float], list[float]]:
    if len(numbers) not in (4, 6):
        raise ConfigError(
            f"{source}: needs 4 numbers (XMIN YMIN XMAX YMAX) or 6 "
            f"(XMIN YMIN ZMIN XMAX YMAX ZMAX), got {len(numbers)}"
        )
    half = len(numbers) // 2
    return list(numbers[:half]), list(numbers[half:])


def box_from_toml(value: Any, source: str) -> tuple[list[float], list[float]]:
    try:
        lo, hi = value
        return [_toml_number(v) for v in lo], [_toml_number(v) for v in hi]
    except (TypeError, ValueError):
        raise ConfigError(f"{source}: box must be [[lo...], [hi...]], got {value!r}") from None


def _toml_number(value: Any) -> float:
    """A box corner of the file: a TOML number (a string such as "1_0" is no number)."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise TypeError(value)
    return float(value)


def beacons_of(chosen: Any, flag: Sequence[str] | None, src: str) -> tuple[str, ...] | None:
    """The beacon ids to map (None: every beacon): ``--beacon`` over the file's list."""
    if chosen is not None and (
        not isinstance(chosen, list) or not all(isinstance(b, str | int) for b in chosen)
    ):
        raise ConfigError(f"{src}: beacons must be a list of ids, got {chosen!r}")
    if flag is not None:
        chosen = list(flag)
    return None if chosen is None else tuple(str(b) for b in chosen)


def method_of(chosen: Any, source: str) -> str:
    """The mapping method, one of :data:`~sosbox_range.mapping.options.METHODS`."""
    if not isinstance(chosen, str) or chosen not in METHODS:
        head = f"{source}: unknown method {chosen!r}"
        raise ConfigError(unknown_name(head, chosen, METHODS, f"choose from {', '.join(METHODS)}"))
    return chosen


def tighten_of(flag: bool | None, extra: Mapping[str, Any], src: str) -> bool | None:
    """``--tighten`` / ``--no-tighten`` over the file's ``tighten`` (None: neither)."""
    if flag is not None:
        return flag
    value = extra.get("tighten")
    if value is not None and not isinstance(value, bool):
        raise ConfigError(f"{src}: tighten must be true or false, got {value!r}")
    return value


def _is_auto(value: Any) -> bool:
    """Whether a given value asks for the data's choice (``auto``)."""
    return isinstance(value, str) and value == AUTO
