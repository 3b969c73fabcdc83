"""Choosing the output format of ``sosbox map`` and rendering a result in it.

:data:`FORMATS` is the table of the formats, each an
:class:`~sosbox_range.output.format_record.OutputFormat` defined in a module of
its own: ``json`` (the whole result, :func:`sosbox_range.output.document.to_dict`;
:mod:`~sosbox_range.output.json_format`), ``jsonl`` (one beacon object per line,
:mod:`~sosbox_range.output.jsonl_format`, streamed by
:mod:`~sosbox_range.output.jsonl_stream`), ``csv`` (one row per beacon,
:mod:`~sosbox_range.output.csv_format`) and ``geojson`` (box polygons and centres,
:mod:`~sosbox_range.output.geojson_format`).  The ``--format`` choices, the suffixes,
the help and the checks of ``--crs``, ``--leaves`` and ``--resume`` read the
records.  Every format is made from the JSON document, so they agree by construction.

The functions take another table as ``formats`` (``sosbox locate``'s,
:data:`~sosbox_range.output.locate_formats.LOCATE_FORMATS`); the default is
``sosbox map``'s.
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from sosbox.plugin_api import ConfigError
from sosbox_range.output.csv_format import CSV
from sosbox_range.output.format_record import OutputFormat
from sosbox_range.output.geojson_format import GEOJSON
from sosbox_range.output.json_format import JSON
from sosbox_range.output.jsonl_format import JSONL

__all__ = [
    "FORMATS",
    "SUFFIXES",
    "OutputFormat",
    "check_crs",
    "choose_format",
    "get_format",
    "listed",
    "names_with",
    "render",
]

#: Format name -> its record, the default first (``--format`` choices, in this order).
FORMATS: dict[str, OutputFormat] = {f.name: f for f in (JSON, JSONL, CSV, GEOJSON)}

#: The file suffixes that name a format when ``--format`` is not given.
SUFFIXES: dict[str, str] = {suffix: f.name for f in FORMATS.values() for suffix in f.suffixes}

#: The format of ``-o`` without ``--format`` and without a suffix naming one.
DEFAULT = next(iter(FORMATS))

#: Standard output as an output path.
STDOUT = "-"

_CRS = re.compile(r"EPSG:([1-9][0-9]{0,6})", re.IGNORECASE)


def choose_format(
    fmt: str | None, output: str | None, formats: Mapping[str, OutputFormat] = FORMATS
) -> str:
    """The format of ``output``: ``fmt`` if given, else the one its suffix names, else the
    first of ``formats`` (json).

    Raises
    ------
    ConfigError
        ``fmt`` without an output, an unknown ``fmt``, or a suffix naming
        another format than ``fmt`` (``--format csv -o out.json``).
    """
    suffix = None if output in (None, STDOUT) else Path(str(output)).suffix.lower()
    by_suffix = next((n for n, f in formats.items() if suffix in f.suffixes), None)
    if fmt is None:
        return by_suffix or next(iter(formats))
    if fmt not in formats:
        raise ConfigError(f"--format: unknown format {fmt!r}; choose from {', '.join(formats)}")
    if output is None:
        raise ConfigError(f"--format {fmt}: no output; add -o FILE (or -o - for standard output)")
    if by_suffix is not None and by_suffix != fmt:
        raise ConfigError(
            f"--format {fmt}: -o {output} names a {by_suffix} file; "
            f"use a {formats[fmt].suffixes[0]} name or --format {by_suffix}"
        )
    return fmt


def check_crs(
    crs: str | None, fmt: str, formats: Mapping[str, OutputFormat] = FORMATS
) -> str | None:
    """``crs`` normalised (``EPSG:32633``), or None; only GeoJSON declares one.

    Raises
    ------
    ConfigError
        A value not of the form ``EPSG:CODE``, or ``crs`` for another format.
    """
    if crs is None:
        return None
    match = _CRS.fullmatch(crs.strip())
    if match is None:
        raise ConfigError(
            f"--crs: {crs!r} is not of the form EPSG:CODE (e.g. EPSG:32633, UTM zone 33N)"
        )
    if not get_format(fmt, formats).crs:
        crs_formats = listed(names_with("crs", formats), "or")
        raise ConfigError(f"--crs applies to --format {crs_formats} only (the format is {fmt})")
    return f"EPSG:{match.group(1)}"


def get_format(fmt: str, formats: Mapping[str, OutputFormat] = FORMATS) -> OutputFormat:
    """The record of format ``fmt`` (ConfigError listing the formats)."""
    try:
        return formats[fmt]
    except KeyError:
        raise ConfigError(
            f"unknown output format {fmt!r}; choose from {', '.join(formats)}"
        ) from None


def names_with(feature: str, formats: Mapping[str, OutputFormat] = FORMATS) -> tuple[str, ...]:
    """The formats whose record has ``feature`` set (``streams``, ``leaves``, ``crs``)."""
    return tuple(name for name, f in formats.items() if getattr(f, feature))


def listed(names: tuple[str, ...], word: str) -> str:
    """``a``, ``a and b``, ``a, b or c``: ``names`` in a sentence, joined by ``word``."""
    return names[0] if len(names) == 1 else f"{', '.join(names[:-1])} {word} {names[-1]}"


def render(doc: dict[str, Any], fmt: str, crs: str | None = None) -> bytes:
    """The JSON document ``doc`` of :func:`~sosbox_range.output.document.to_dict` in format ``fmt``.

    Raises
    ------
    ConfigError
        An unknown format.
    DataError
        The result holds a non-finite number (nothing should be written).
    """
    return get_format(fmt).render(doc, crs)
