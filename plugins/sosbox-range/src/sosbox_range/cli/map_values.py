"""The values of ``sosbox map``'s options, each parsed and checked where it is read.

Boxes (four or six numbers, or a TOML ``[[lo...], [hi...]]``), the beacon
selection, the method name and a calibration file's scale interval; the
numbers themselves are checked by :mod:`sosbox_range.cli.map_config`.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from functools import partial
from typing import Any

from sosbox.plugin_api import ConfigError, positive, unknown_name
from sosbox_range.mapping.options import METHODS

__all__ = [
    "beacons_of",
    "box_from_numbers",
    "box_from_toml",
    "calibrated_interval",
    "method_of",
    "tighten_of",
]

_POSITIVE = partial(positive, wanted="a finite number > 0", is_normal=True)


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


def calibrated_interval(path: str, source: str, dim: int | None) -> tuple[float, float]:
    """The scale interval of a calibration file (loaded lazily: a module of its own)."""
    from sosbox_range.mapping.calibration import load_calibration

    lo, hi = load_calibration(path, dim or 2)
    where = f"{source} {path}"
    lo, hi = (_POSITIVE(v, f"{where}: a scale bound") for v in (lo, hi))
    if not lo < hi:
        raise ConfigError(f"{where}: the scale interval must have LO < HI, got {lo:g} {hi:g}")
    return lo, hi


def tighten_of(flag: bool | None, extra: Mapping[str, Any], src: str) -> bool | None:
    """``--tighten`` / ``--no-tighten`` over the file's ``tighten`` (None: neither)."""
    if flag is not None:
        return flag
    value = extra.get("tighten")
    if value is not None and not isinstance(value, bool):
        raise ConfigError(f"{src}: tighten must be true or false, got {value!r}")
    return value
