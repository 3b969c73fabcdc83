"""The calibration file of ``sosbox calibrate``: its format and :func:`load_calibration`."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from sosbox.plugin_api import DataError, real

__all__ = ["FORMAT", "FORMAT_VERSION", "READ_VERSIONS", "load_calibration"]

FORMAT = "sosbox-range-calibration"
FORMAT_VERSION = 2
#: The versions :func:`load_calibration` reads (2 added ``kept``, ``dropped``, the counts).
READ_VERSIONS = (1, 2)


def _fail(path: Path, why: str) -> DataError:
    return DataError(f"{path}: not a usable range calibration file: {why}")


def _read_json(path: Path) -> Any:
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        reason = exc.strerror if isinstance(exc, OSError) and exc.strerror else type(exc).__name__
        raise DataError(f"{path}: cannot read the calibration file ({reason})") from None
    try:
        return json.loads(text)
    except (ValueError, RecursionError):
        raise _fail(path, "not JSON") from None


def load_calibration(path: str | Path, dim: int) -> tuple[float, float]:
    """The certified scale ``(lo, hi)`` of a calibration file, for data of ``dim`` dimensions.

    Raises
    ------
    DataError
        (one line) The file is unreadable, not a calibration file, of another
        format version, has no valid ``0 < lo < hi``, or was made from data of
        another dimension.
    """
    p = Path(path)
    doc = _read_json(p)
    if not isinstance(doc, dict) or doc.get("format") != FORMAT:
        raise _fail(p, f'"format" is not "{FORMAT}"')
    if doc.get("format_version") not in READ_VERSIONS:
        expected = " or ".join(map(str, READ_VERSIONS))
        raise _fail(p, f"format_version {doc.get('format_version')!r} (expected {expected})")
    scale = doc.get("scale")
    lo = real(scale.get("lo")) if isinstance(scale, dict) else None
    hi = real(scale.get("hi")) if isinstance(scale, dict) else None
    if lo is None or hi is None:
        raise _fail(p, '"scale" needs finite numbers "lo" and "hi"')
    if not 0 < lo < hi:
        raise _fail(p, f"scale [{lo!r}, {hi!r}] does not satisfy 0 < lo < hi")
    if doc.get("dim") != dim:
        raise DataError(
            f"{p}: the calibration was made from {doc.get('dim')!r}-D data, "
            f"but the measurements are {dim}D"
        )
    return lo, hi
