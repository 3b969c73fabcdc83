"""The tables and records of ``sosbox map``'s options, and a calibration file's interval.

:data:`MAP_KEYS` names the ``[map]`` keys and :data:`FLAG_OF` their flags;
:class:`Given` holds the options as given and :class:`RunConfig` the resolved
run (:mod:`sosbox_range.cli.map_config` builds both).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from functools import partial
from typing import Any

from sosbox.plugin_api import ConfigError, positive
from sosbox_range.mapping.options import MapOptions
from sosbox_range.models.registry import MODELS
from sosbox_range.parallel.executors import CONNECT_TIMEOUT

__all__ = [
    "AUTO_KEYS",
    "DEFAULT_MODEL",
    "FLAG_OF",
    "MAP_KEYS",
    "MODEL_KEYS",
    "Given",
    "ModelFlags",
    "RunConfig",
    "calibrated_interval",
]

_POSITIVE = partial(positive, wanted="a finite number > 0", is_normal=True)


def calibrated_interval(path: str, source: str, dim: int | None) -> tuple[float, float]:
    """The scale interval of a calibration file (loaded lazily: a module of its own)."""
    from sosbox_range.mapping.calibration import load_calibration

    lo, hi = load_calibration(path, dim or 2)
    where = f"{source} {path}"
    lo, hi = (_POSITIVE(v, f"{where}: a scale bound") for v in (lo, hi))
    if not lo < hi:
        raise ConfigError(f"{where}: the scale interval must have LO < HI, got {lo:g} {hi:g}")
    return lo, hi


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
    "tighten",
)

#: The ``[map]`` key of each option -> its flag.
FLAG_OF = {
    "error_bound": "--error-bound",
    "box": "--box",
    "jobs": "--jobs",
    "beacons": "--beacon",
    "method": "--method",
    "model": "--model",
    "scale_interval": "--scale-interval",
    "scale": "--scale",
    "scale_resolution": "--scale-resolution",
    "calibration": "--calibration",
    "executor": "--executor",
    "scheduler": "--scheduler",
    "fail_fast": "--fail-fast",
    "connect_timeout": "--connect-timeout",
    "tighten": "--tighten",
}

#: Number options that also take ``auto`` (the data's choice).
AUTO_KEYS = ("error_bound", "scale_resolution")

#: The model options: only the value that wins (a flag over the file's key) is checked.
MODEL_KEYS = ("model", "scale_interval", "scale", "scale_resolution", "calibration")

#: The default ``--model``: the registry's first.
DEFAULT_MODEL = next(iter(MODELS))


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


@dataclass
class Given:
    """The options as given, their shapes and choices checked (their numbers not yet).

    ``numbers`` maps a number option to its ``(value, source)`` pairs in the
    order they are checked: the file's, then the flag's (both are checked).
    """

    numbers: dict[str, list[tuple[Any, str]]] = field(default_factory=dict)
    jobs: list[tuple[Any, str]] = field(default_factory=list)
    jobs_given: bool = False
    box: tuple[Any, str] = (None, "--box")
    beacons: tuple[str, ...] | None = None
    method: str = "sosbox"
    model: str = DEFAULT_MODEL
    calibration: tuple[str, str] | None = None
    executor: tuple[Any, Any, str] = ("process", None, "--executor")
    fail_fast: bool = False
