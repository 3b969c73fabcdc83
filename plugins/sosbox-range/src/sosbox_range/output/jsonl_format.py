"""``sosbox map --format jsonl``: one beacon object per line (:mod:`.jsonl_stream` streams it).

Rendered from a document (``render(doc, "jsonl")``), the lines carry no
``fingerprint``; ``sosbox map`` writes them through
:class:`~sosbox_range.output.jsonl_stream.JsonlStream` instead, as beacons finish.
"""

from __future__ import annotations

from typing import Any

from sosbox.plugin_api import json_bytes
from sosbox_range.output.format_record import OutputFormat

__all__ = ["JSONL"]


def _render(doc: dict[str, Any], crs: str | None) -> bytes:
    return b"".join(json_bytes(b, "-o", indent=None) for b in doc["beacons"])


#: The record of the format.
JSONL = OutputFormat("jsonl", (".jsonl", ".ndjson"), _render, streams=True, leaves=True)
