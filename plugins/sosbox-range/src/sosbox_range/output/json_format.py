"""``sosbox map --format json`` (the default): the whole JSON document, indented."""

from __future__ import annotations

from typing import Any

from sosbox.plugin_api import json_bytes
from sosbox_range.output.format_record import OutputFormat

__all__ = ["JSON"]


def _render(doc: dict[str, Any], crs: str | None) -> bytes:
    return json_bytes(doc, "-o")


#: The record of the format.
JSON = OutputFormat("json", (".json",), _render, leaves=True)
