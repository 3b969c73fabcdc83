"""The one JSON encoder of sosbox and its plugins: numpy in, standard JSON out.

:func:`to_jsonable` turns numpy scalars and arrays, tuples and dataclass
instances into JSON types, and refuses non-finite numbers (standard JSON has
no ``NaN`` or ``Infinity``), naming where the offending value sits.
"""

from __future__ import annotations

import dataclasses
import json
import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from sosbox.errors import DataError

__all__ = ["NonFiniteError", "dumps", "json_bytes", "to_jsonable"]


class NonFiniteError(ValueError):
    """A value to encode holds ``NaN`` or an infinity (``where`` says which one)."""

    def __init__(self, where: str, value: float) -> None:
        super().__init__(f"{where or 'the value'} is {value!r}, not a finite number")
        self.where = where


def to_jsonable(value: Any, where: str = "") -> Any:
    """``value`` made of JSON types only: dict, list, str, int, float, bool, None.

    Mappings become dicts (keys turned into strings), tuples, lists, sets and
    numpy arrays become lists, numpy scalars Python numbers, and dataclass
    instances dicts of their fields.

    Raises
    ------
    NonFiniteError
        A float is ``NaN`` or infinite (``where`` locates it, e.g. ``leaves[3].lo[0]``).
    TypeError
        A value of another type.
    """
    if isinstance(value, np.ndarray | np.generic):
        value = value.tolist()
    if value is None or isinstance(value, str | bool | int):
        return value
    if isinstance(value, float):
        if not math.isfinite(value):
            raise NonFiniteError(where, value)
        return value
    if isinstance(value, Mapping):
        return {
            str(k): to_jsonable(v, f"{where}.{k}" if where else str(k)) for k, v in value.items()
        }
    if isinstance(value, list | tuple | set | frozenset):
        items = sorted(value) if isinstance(value, set | frozenset) else value
        return [to_jsonable(v, f"{where}[{i}]") for i, v in enumerate(items)]
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        fields = {f.name: getattr(value, f.name) for f in dataclasses.fields(value)}
        return to_jsonable(fields, where)
    raise TypeError(f"{where or 'the value'}: {type(value).__name__} is not JSON serialisable")


def dumps(value: Any, *, indent: int | None = 2) -> str:
    """``value`` as standard JSON text (through :func:`to_jsonable`; no trailing newline)."""
    return json.dumps(to_jsonable(value), indent=indent, allow_nan=False)


def json_bytes(doc: Any, flag: str, *, indent: int | None = 2) -> bytes:
    """``doc`` as indented standard JSON plus a newline, UTF-8, for the output ``flag``.

    Raises
    ------
    DataError
        ``doc`` holds a non-finite number (nothing should be written).
    """
    try:
        return (dumps(doc, indent=indent) + "\n").encode()
    except NonFiniteError as exc:
        raise DataError(
            f"{flag}: the result holds a non-finite number ({exc.where or 'the value'}; an "
            "overflow: coordinates or a box this large cannot be searched); nothing written"
        ) from None
