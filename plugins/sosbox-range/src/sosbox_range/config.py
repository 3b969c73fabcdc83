"""Option precedence for ``sosbox map``: defaults < ``--config`` TOML file < flags.

The TOML file holds the search settings at top level (``backend``,
``outlier_fraction``, ``min_size``, ..., a ``[backend_options]`` table) and the
mapping options in a ``[map]`` table::

    outlier_fraction = 0.1
    min_size = 0.01
    [map]
    error_bound = 4.0
    box = [[-80, -40], [60, 100]]     # [lo, hi]
    method = "sosbox"                 # or trilat, lm, occgrid, robust-lm
    jobs = 2
    beacons = ["0", "5"]
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from sosbox.plugin_api import FLAG_FOR, ConfigError, Settings, apply_overrides, load_toml
from sosbox_range.data import MAX_ABS_VALUE
from sosbox_range.mapping import METHODS, MapOptions

__all__ = ["FLAG_FOR", "MAP_KEYS", "RunConfig", "resolve"]

MAP_KEYS = ("error_bound", "box", "jobs", "beacons", "method")


@dataclass(frozen=True)
class RunConfig:
    """The resolved options of one ``sosbox map`` run."""

    options: MapOptions
    jobs: int
    beacons: tuple[str, ...] | None


def _box_from_numbers(numbers: Sequence[float], source: str) -> tuple[list[float], list[float]]:
    if len(numbers) not in (4, 6):
        raise ConfigError(
            f"{source}: needs 4 numbers (XMIN YMIN XMAX YMAX) or 6 "
            f"(XMIN YMIN ZMIN XMAX YMAX ZMAX), got {len(numbers)}"
        )
    half = len(numbers) // 2
    return list(numbers[:half]), list(numbers[half:])


def _box_from_toml(value: Any, source: str) -> tuple[list[float], list[float]]:
    try:
        lo, hi = value
        lo, hi = [float(v) for v in lo], [float(v) for v in hi]
    except (TypeError, ValueError):
        raise ConfigError(f"{source}: box must be [[lo...], [hi...]], got {value!r}") from None
    return lo, hi


def _jobs(value: Any, source: str) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        raise ConfigError(f"{source}: jobs must be a positive integer, got {value!r}")
    return value


def _error_bound(value: Any, source: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise ConfigError(f"{source}: error bound must be a finite number, got {value!r}")
    if value < 0:
        raise ConfigError(f"{source}: error bound must be >= 0, got {value:g}")
    if value > MAX_ABS_VALUE:
        raise ConfigError(
            f"{source}: error bound {value:g} is too large (at most {MAX_ABS_VALUE:g}: "
            "the search squares distances in double precision)"
        )
    return float(value)


def _make_options(
    settings: Settings, error_bound: float, box: Any, source: str, method: str = "sosbox"
) -> MapOptions:
    try:
        return MapOptions(settings, error_bound, box, method)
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
) -> RunConfig:
    """Merge defaults, the TOML file and the flags (None = flag not given).

    ``flags`` maps Settings fields to flag values; each is applied on its own
    so that an invalid value is reported with the flag's name.
    """
    settings = Settings()
    extra: dict[str, Any] = {}
    if config_file is not None:
        search, sections = load_toml(config_file, sections=["map"])
        settings = Settings.from_mapping(search, source=str(config_file))
        extra = sections.get("map", {})
        unknown = sorted(set(extra) - set(MAP_KEYS))
        if unknown:
            raise ConfigError(
                f"{config_file}: unknown [map] option {unknown[0]!r}; valid: {', '.join(MAP_KEYS)}"
            )
    settings = apply_overrides(settings, flags)
    src = f"{config_file} [map]"
    e = 0.0
    if "error_bound" in extra:
        e = _error_bound(extra["error_bound"], src)
    if error_bound is not None:
        e = _error_bound(error_bound, "--error-bound")
    corners: Any = None
    box_source = "--box"
    if "box" in extra:
        corners, box_source = _box_from_toml(extra["box"], src), src
    if box is not None:
        corners, box_source = _box_from_numbers(box, "--box"), "--box"
    n_jobs = _jobs(extra.get("jobs", 1), src)
    if jobs is not None:
        n_jobs = _jobs(jobs, "--jobs")
    chosen = extra.get("beacons")
    if chosen is not None and (
        not isinstance(chosen, list) or not all(isinstance(b, str | int) for b in chosen)
    ):
        raise ConfigError(f"{src}: beacons must be a list of ids, got {chosen!r}")
    if beacons is not None:
        chosen = list(beacons)
    chosen_method = extra.get("method", "sosbox")
    method_source = src
    if method is not None:
        chosen_method, method_source = method, "--method"
    if not isinstance(chosen_method, str) or chosen_method not in METHODS:
        raise ConfigError(
            f"{method_source}: unknown method {chosen_method!r}; choose from {', '.join(METHODS)}"
        )
    options = _make_options(settings, e, corners, box_source, chosen_method)
    ids = None if chosen is None else tuple(str(b) for b in chosen)
    return RunConfig(options, n_jobs, ids)
