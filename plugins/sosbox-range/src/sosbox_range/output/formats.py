"""Choosing the output format of ``sosbox map`` and rendering a result in it.

Formats: ``json`` (the whole result, :func:`sosbox_range.output.document.to_dict`),
``jsonl`` (one beacon object per line, :mod:`sosbox_range.output.jsonl_stream`),
``csv`` (one row per beacon, :mod:`sosbox_range.output.csv_format`) and ``geojson``
(box polygons and centres, :mod:`sosbox_range.output.geojson_format`).  Every format
is made from the JSON document, so they agree by construction.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

from sosbox.plugin_api import ConfigError, json_bytes

__all__ = ["FORMATS", "SUFFIXES", "check_crs", "choose_format", "render"]

#: The output formats, the default first.
FORMATS = ("json", "jsonl", "csv", "geojson")

#: The file suffixes that name a format when ``--format`` is not given.
SUFFIXES = {
    ".json": "json",
    ".jsonl": "jsonl",
    ".ndjson": "jsonl",
    ".csv": "csv",
    ".geojson": "geojson",
}

#: Standard output as an output path.
STDOUT = "-"

_CRS = re.compile(r"EPSG:([1-9][0-9]{0,6})", re.IGNORECASE)


def choose_format(fmt: str | None, output: str | None) -> str:
    """The format of ``output``: ``fmt`` if given, else the one its suffix names, else json.

    Raises
    ------
    ConfigError
        ``fmt`` without an output, an unknown ``fmt``, or a suffix naming
        another format than ``fmt`` (``--format csv -o out.json``).
    """
    by_suffix = None if output in (None, STDOUT) else SUFFIXES.get(Path(str(output)).suffix.lower())
    if fmt is None:
        return by_suffix or "json"
    if fmt not in FORMATS:
        raise ConfigError(f"--format: unknown format {fmt!r}; choose from {', '.join(FORMATS)}")
    if output is None:
        raise ConfigError(f"--format {fmt}: no output; add -o FILE (or -o - for standard output)")
    if by_suffix is not None and by_suffix != fmt:
        raise ConfigError(
            f"--format {fmt}: -o {output} names a {by_suffix} file; "
            f"use a .{fmt} name or --format {by_suffix}"
        )
    return fmt


def check_crs(crs: str | None, fmt: str) -> str | None:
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
    if fmt != "geojson":
        raise ConfigError(f"--crs applies to --format geojson only (the format is {fmt})")
    return f"EPSG:{match.group(1)}"


def render(doc: dict[str, Any], fmt: str, crs: str | None = None) -> bytes:
    """The JSON document ``doc`` of :func:`~sosbox_range.output.document.to_dict` in format ``fmt``.

    Raises
    ------
    DataError
        The result holds a non-finite number (nothing should be written).
    """
    if fmt == "json":
        return json_bytes(doc, "-o")
    if fmt == "jsonl":
        return b"".join(json_bytes(b, "-o", indent=None) for b in doc["beacons"])
    if fmt == "csv":
        from sosbox_range.output.csv_format import csv_text

        return csv_text(doc).encode()
    if fmt == "geojson":
        from sosbox_range.output.geojson_format import feature_collection

        return json_bytes(feature_collection(doc, crs), "-o")
    raise ConfigError(f"unknown output format {fmt!r}; choose from {', '.join(FORMATS)}")
