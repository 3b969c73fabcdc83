"""``sosbox map --format geojson``: each beacon's box and centre as GeoJSON features.

Coordinates are the data's own (metres in its frame).  RFC 7946 GeoJSON
assumes WGS 84 longitude/latitude; a result in a projected frame declares it
with ``--crs EPSG:CODE``, written as the ``crs`` member of the 2008 GeoJSON
specification (``urn:ogc:def:crs:EPSG::CODE``), which GDAL and QGIS read.

Every beacon gives two features with the same properties and ``part`` set to
``box`` (a Polygon: the box, or its x-y footprint in 3D with ``z_lo`` and
``z_hi`` as properties) and ``centre`` (a Point: the estimate, with z in 3D).
A beacon without a box has null geometries.
"""

from __future__ import annotations

from typing import Any

from sosbox.plugin_api import json_bytes
from sosbox_range.output.format_record import OutputFormat

__all__ = ["GEOJSON", "crs_member", "feature_collection", "features", "polygon", "properties"]


def crs_member(crs: str) -> dict[str, Any]:
    """The ``crs`` member of the 2008 GeoJSON specification declaring ``crs`` (``EPSG:CODE``)."""
    code = crs.split(":", 1)[1]
    return {"type": "name", "properties": {"name": f"urn:ogc:def:crs:EPSG::{code}"}}


def properties(beacon: dict[str, Any], dim: int) -> dict[str, Any]:
    """The flat properties of a beacon's features."""
    props: dict[str, Any] = {
        "beacon_id": beacon["id"],
        "method": beacon["method"],
        "status": beacon["status"],
        "size": beacon["size"],
        "n_measurements": beacon["n_measurements"],
        "outliers_tolerated": beacon["outliers_tolerated"],
        "outliers": beacon["outliers"],
        "leaves": beacon["leaves"],
        "clusters": len(beacon["clusters"]),
        "message": beacon["message"],
    }
    box = beacon["box"]
    if dim == 3:
        props["z_lo"] = None if box is None else box["lo"][2]
        props["z_hi"] = None if box is None else box["hi"][2]
    if "truth" in beacon:
        props["error"] = beacon["error"]
        props["contains_truth"] = beacon["contains_truth"]
    return props


def polygon(box: dict[str, list[float]] | None) -> dict[str, Any] | None:
    """The box's x-y rectangle, counter-clockwise from its lower corner, closed."""
    if box is None:
        return None
    (x0, y0), (x1, y1) = box["lo"][:2], box["hi"][:2]
    ring = [[x0, y0], [x1, y0], [x1, y1], [x0, y1], [x0, y0]]
    return {"type": "Polygon", "coordinates": [ring]}


def features(beacon: dict[str, Any], dim: int) -> list[dict[str, Any]]:
    """The ``box`` and ``centre`` features of one ``beacons[]`` entry."""
    props = properties(beacon, dim)
    centre = beacon["estimate"]
    point = None if centre is None else {"type": "Point", "coordinates": list(centre)}
    return [
        {
            "type": "Feature",
            "id": f"{beacon['id']}/{part}",
            "geometry": geometry,
            "properties": {**props, "part": part},
        }
        for part, geometry in (("box", polygon(beacon["box"])), ("centre", point))
    ]


def feature_collection(doc: dict[str, Any], crs: str | None = None) -> dict[str, Any]:
    """The FeatureCollection of a ``sosbox map`` JSON document (``crs`` declared if given).

    The foreign member ``sosbox`` carries the format, the software versions,
    the units and the settings of the JSON document.
    """
    dim = int(doc["settings"]["dim"])
    out: dict[str, Any] = {"type": "FeatureCollection"}
    if crs is not None:
        out["crs"] = crs_member(crs)
    out["features"] = [f for b in doc["beacons"] for f in features(b, dim)]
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
GEOJSON = OutputFormat("geojson", (".geojson",), _render, crs=True)
