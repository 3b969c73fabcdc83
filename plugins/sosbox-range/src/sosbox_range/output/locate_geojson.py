"""``sosbox locate --format geojson``: the epochs' boxes, the paths and the beacons as features.

Coordinates are the data's own (metres in the beacons' frame); ``--crs
EPSG:CODE`` declares a projected frame as ``sosbox map``'s GeoJSON does
(:mod:`~sosbox_range.output.geojson_format`: the 2008 ``crs`` member, which GDAL
and QGIS read).  The features, each with ``part`` in its properties:

* ``box``, one per epoch in time order: a Polygon (the box after the tube,
  counter-clockwise from its lower corner, closed; null geometry without a
  box) with the properties ``t``, ``status``, ``area``, ``estimate``,
  ``n_ranges``, ``tolerated``, ``c_hi``, and with ``--truth``
  ``contains_truth``, ``error``, ``assumption_violated``;
* ``estimate_path``: a LineString through the estimates of the epochs that
  have one, in time order (null geometry with fewer than two);
* ``truth_path`` (with ``--truth``): a LineString through the true positions
  at the epochs inside the true path's span;
* ``beacon``, one per beacon: a Point (its position; a mapped beacon's box
  centre) with ``beacon_id`` and ``radius``, and for a beacon given as a box
  of a ``sosbox map`` result one more feature ``beacon_box``, its Polygon.

The foreign member ``sosbox`` carries the format, the software versions, the
units and the settings of the JSON document.
"""

from __future__ import annotations

from typing import Any

from sosbox.plugin_api import json_bytes
from sosbox_range.output.format_record import OutputFormat
from sosbox_range.output.geojson_format import crs_member, polygon

__all__ = ["LOCATE_GEOJSON", "feature_collection"]

#: The epoch members copied into the properties of its ``box`` feature.
_EPOCH = ("t", "status", "area", "estimate", "n_ranges", "tolerated", "c_hi")
_TRUTH = ("contains_truth", "error", "assumption_violated")


def _line(points: list[list[float] | None]) -> dict[str, Any] | None:
    kept = [list(p) for p in points if p is not None]
    return {"type": "LineString", "coordinates": kept} if len(kept) >= 2 else None


def _feature(fid: str, geometry: dict[str, Any] | None, props: dict[str, Any]) -> dict[str, Any]:
    return {"type": "Feature", "id": fid, "geometry": geometry, "properties": props}


def _epoch_features(epochs: list[dict[str, Any]], with_truth: bool) -> list[dict[str, Any]]:
    out = []
    for k, e in enumerate(epochs):
        props = {"part": "box", **{key: e[key] for key in _EPOCH}}
        if with_truth:
            props.update({key: e.get(key) for key in _TRUTH})
        out.append(_feature(f"epoch/{k}", polygon(e["box"]), props))
    out.append(
        _feature(
            "estimate_path",
            _line([e["estimate"] for e in epochs]),
            {"part": "estimate_path", "epochs": sum(e["estimate"] is not None for e in epochs)},
        )
    )
    if with_truth:
        truth = [e.get("truth") for e in epochs]
        out.append(
            _feature(
                "truth_path",
                _line(truth),
                {"part": "truth_path", "epochs": sum(p is not None for p in truth)},
            )
        )
    return out


def _beacon_features(beacons: list[dict[str, Any]]) -> list[dict[str, Any]]:
    out = []
    for b in beacons:
        props = {"beacon_id": b["id"], "radius": b["radius"]}
        point = {"type": "Point", "coordinates": list(b["position"])}
        out.append(_feature(f"beacon/{b['id']}", point, {"part": "beacon", **props}))
        if b.get("box") is not None:
            box = polygon(b["box"])
            out.append(_feature(f"beacon_box/{b['id']}", box, {"part": "beacon_box", **props}))
    return out


def feature_collection(doc: dict[str, Any], crs: str | None = None) -> dict[str, Any]:
    """The FeatureCollection of a ``sosbox locate`` JSON document (``crs`` declared if given)."""
    epochs = doc["epochs"]
    with_truth = "evaluation" in doc or any("truth" in e for e in epochs)
    out: dict[str, Any] = {"type": "FeatureCollection"}
    if crs is not None:
        out["crs"] = crs_member(crs)
    out["features"] = _epoch_features(epochs, with_truth) + _beacon_features(doc["beacons"])
    out["sosbox"] = {
        "format": doc["format"],
        "format_version": doc["format_version"],
        "software": doc["software"],
        "units": doc["units"],
        "crs": crs,
        "settings": doc["settings"],
    }
    return out


def _render(doc: dict[str, Any], crs: str | None) -> bytes:
    return json_bytes(feature_collection(doc, crs), "-o")


#: The record of the format.
LOCATE_GEOJSON = OutputFormat("geojson", (".geojson",), _render, crs=True)
