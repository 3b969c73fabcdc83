"""The output formats of ``sosbox locate``: the table the command line reads, and rendering.

:data:`LOCATE_FORMATS` maps a ``--format`` name to its
:class:`~sosbox_range.output.format_record.OutputFormat` (the record of
``sosbox map``'s formats), each defined in a module of its own: ``json`` (the
whole document, :func:`~sosbox_range.output.locate_document.locate_document`;
written as ``sosbox map``'s JSON is), ``jsonl`` (a header, a line per epoch, a
summary; streamed and resumable, :mod:`~sosbox_range.output.locate_jsonl`),
``csv`` (a row per epoch, :mod:`~sosbox_range.output.locate_csv`) and
``geojson`` (box polygons, the paths as LineStrings, the beacons,
:mod:`~sosbox_range.output.locate_geojson`).  The format is chosen as ``sosbox
map`` chooses it (:func:`~sosbox_range.output.formats.choose_format` on this
table): ``--format``, else the suffix of ``-o``, else json.  Every format is
made from the JSON document, so they agree by construction.
"""

from __future__ import annotations

from typing import Any

from sosbox_range.output.format_record import OutputFormat
from sosbox_range.output.formats import get_format
from sosbox_range.output.json_format import JSON
from sosbox_range.output.locate_csv import LOCATE_CSV
from sosbox_range.output.locate_geojson import LOCATE_GEOJSON
from sosbox_range.output.locate_jsonl import LOCATE_JSONL

__all__ = ["LOCATE_FORMATS", "LOCATE_JSON", "LOCATE_SUFFIXES", "render_locate"]

#: The JSON of ``sosbox map``'s table, without its leaves (``sosbox locate`` writes none).
LOCATE_JSON = OutputFormat(JSON.name, JSON.suffixes, JSON.render)

#: Format name -> its record, the default first (``--format`` choices, in this order).
LOCATE_FORMATS: dict[str, OutputFormat] = {
    f.name: f for f in (LOCATE_JSON, LOCATE_JSONL, LOCATE_CSV, LOCATE_GEOJSON)
}

#: The file suffixes that name a format when ``--format`` is not given.
LOCATE_SUFFIXES: dict[str, str] = {
    suffix: f.name for f in LOCATE_FORMATS.values() for suffix in f.suffixes
}


def render_locate(doc: dict[str, Any], fmt: str, crs: str | None = None) -> bytes:
    """The ``sosbox locate`` document ``doc`` in format ``fmt``.

    Raises
    ------
    ConfigError
        An unknown format.
    DataError
        The result holds a non-finite number (nothing should be written).
    """
    return get_format(fmt, LOCATE_FORMATS).render(doc, crs)
