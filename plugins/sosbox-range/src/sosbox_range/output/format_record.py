"""The record of one output format (:data:`~sosbox_range.output.formats.FORMATS` of ``sosbox
map``, :data:`~sosbox_range.output.locate_formats.LOCATE_FORMATS` of ``sosbox locate``).

A format module defines one :class:`OutputFormat`; the table of
:mod:`sosbox_range.output.formats` lists them.  The record says everything the
command line and :class:`~sosbox_range.output.plan.OutputPlan` ask of a format,
so that neither names a format itself.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

__all__ = ["OutputFormat", "Render"]

#: ``(JSON document, declared CRS or None) -> the bytes of the file``.
Render = Callable[[dict[str, Any], "str | None"], bytes]


@dataclass(frozen=True)
class OutputFormat:
    """An output format of ``sosbox map`` (or of ``sosbox locate``).

    Attributes
    ----------
    name
        The ``--format`` choice.
    suffixes
        The file suffixes (lower case) that name it; the first is shown in help.
    render
        The whole result from the JSON document of
        :func:`~sosbox_range.output.document.to_dict` (of
        :func:`~sosbox_range.output.locate_document.locate_document` in the
        locate table).
    streams
        Written line by line as beacons finish (JSON Lines; ``--resume`` continues it).
    leaves
        Holds ``leaf_boxes`` (``--leaves``).
    crs
        Declares a coordinate reference system (``--crs``).
    """

    name: str
    suffixes: tuple[str, ...]
    render: Render
    streams: bool = False
    leaves: bool = False
    crs: bool = False
