"""The fingerprint of a ``sosbox locate`` JSON Lines file: what its epochs' searches came from.

The header line of ``sosbox locate --format jsonl`` holds a ``fingerprint``
member: the settings that can change an epoch's own search (:func:`run_settings`:
the band as asked for, ``"auto"`` or ``E``, the scale interval, the window, the
epoch step, the leaf size, the outlier budget, the other search settings; the
motion bound's constants and the software versions), stored as themselves so
that a refusal can name the one that differs, their SHA-256, and the SHA-256
of each input: the ranges as read (times, beacon ids, ranges), the beacons
used (positions and radii) and the motion's data (the odometry's times and
distances).  Hashes are of canonical
JSON (:func:`~sosbox_range.output.fingerprint.canonical`), the same on every
machine.  ``--truth``, ``--no-smooth``, ``--crs``, ``--plot`` and the format
change no epoch's own search and are not in it: a finished file resumed
with a new ``--truth`` is only re-scored.
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from sosbox.plugin_api import ConfigError
from sosbox_range.localization.epochs import Anchor
from sosbox_range.localization.locate import LocateOptions
from sosbox_range.localization.motion import MotionBound, OdometryBound, SpeedBound
from sosbox_range.output.fingerprint import canonical, digest

__all__ = ["INPUTS", "KEYS", "LocateFingerprint", "motion_settings", "run_settings"]

#: The keys of the ``fingerprint`` member.
KEYS = ("settings", "settings_sha256", "inputs")

#: Input -> how a refusal names it.
INPUTS = {
    "ranges": "other ranges (RANGES)",
    "beacons": "other beacons (--beacons)",
    "motion": "another motion bound's data (--odometry)",
}

#: Fields of ``LocateOptions`` that change no epoch's own search.
_NO_EFFECT = ("smooth",)

#: How a setting is named in a refusal, in the order they are compared.
_LABELS = {
    "error_bound": "--error-bound",
    "model": "the range model",
    "scale": "the scale interval",
    "window": "--window",
    "every": "--every",
    "at": "the epoch times",
    "min_size": "--min-size",
    "outliers": "--outliers",
    "search": "the search settings",
    "motion": "the motion bound",
    "software": "software",
}


def run_settings(options: LocateOptions, band_chosen: bool) -> dict[str, Any]:
    """The settings of ``options`` that can change an epoch's own search, as JSON types.

    Every field of :class:`~sosbox_range.localization.locate.LocateOptions` but
    ``smooth`` (the tube, which a resumed run runs again): ``error_bound``
    (``"auto"`` when the band is chosen from the data, which then follows from the
    rest) and ``model`` (its name), ``min_size``, ``outliers`` (the fraction, or
    ``{"auto": K}``), ``search`` (the other search settings), ``scale``,
    ``window``, ``every``, ``at`` and any field added later, under its name.
    """
    out: dict[str, Any] = {}
    for f in dataclasses.fields(options):
        value = getattr(options, f.name)
        if f.name in _NO_EFFECT:
            continue
        if f.name == "model":
            out["error_bound"] = "auto" if band_chosen else value.error_bound
            out["model"] = getattr(value, "name", type(value).__name__)
        elif f.name == "settings":
            search = value.to_dict()
            out["min_size"] = search.pop("min_size")
            fraction = search.pop("outlier_fraction")
            out["search"] = search
        elif f.name != "auto_k":
            out[f.name] = value
    out["outliers"] = fraction if options.auto_k is None else {"auto": options.auto_k}
    stored: dict[str, Any] = json.loads(canonical(out))
    return stored


def motion_settings(motion: MotionBound) -> dict[str, Any]:
    """The constants of a motion bound (its data go to the inputs' digest)."""
    if isinstance(motion, SpeedBound):
        return {"speed": motion.speed}
    if isinstance(motion, OdometryBound):
        return {"odometry_per_metre": motion.per_metre, "odometry_floor": motion.floor}
    return {"describe": motion.describe()}  # pragma: no cover - a bound of the Python API


def _motion_data(motion: MotionBound) -> Any:
    if isinstance(motion, OdometryBound):
        return {"t": motion.odometry.t, "distance": motion.odometry.distance}
    return None


def _shown(value: Any) -> str:
    if value is None:
        return "none"
    if isinstance(value, dict) and set(value) == {"auto"}:
        return f"auto:{_shown(value['auto'])}"
    if isinstance(value, list):
        return " ".join(_shown(v) for v in value)
    if isinstance(value, dict):
        return json.dumps(value, sort_keys=True, separators=(",", ":"))
    return str(value)


@dataclass(frozen=True)
class LocateFingerprint:
    """The fingerprint of one run: its settings and the digests of its inputs."""

    settings: dict[str, Any]
    settings_sha256: str
    inputs: dict[str, str]

    @classmethod
    def of(
        cls,
        settings: Mapping[str, Any],
        ranges: tuple[Any, Any, Any],
        anchors: Mapping[str, Anchor],
        motion: MotionBound,
    ) -> LocateFingerprint:
        """The fingerprint of locating with ``settings`` (:func:`run_settings`; ``motion``
        and ``software`` are added here) from ``ranges`` ``(t, beacon_ids, r)``."""
        from sosbox_range.output.document import software

        given = {**settings, "motion": motion_settings(motion), "software": software()}
        stored: dict[str, Any] = json.loads(canonical(given))
        t, ids, r = ranges
        inputs = {
            "ranges": digest(
                {"t": np.asarray(t), "beacon_ids": list(ids), "ranges": np.asarray(r)}
            ),
            "beacons": digest({b: [list(a.centre), a.radius] for b, a in sorted(anchors.items())}),
            "motion": digest(_motion_data(motion)),
        }
        return cls(stored, digest(stored), inputs)

    def member(self) -> dict[str, Any]:
        """The header's ``fingerprint`` member."""
        return {
            "settings": self.settings,
            "settings_sha256": self.settings_sha256,
            "inputs": dict(self.inputs),
        }

    def check(self, path: str, written: Any) -> None:
        """Refuse a file whose header's ``fingerprint`` is not this run's.

        Raises
        ------
        ConfigError
            A malformed fingerprint, or a setting or an input that differs (the
            message names the first).
        """
        if (
            not isinstance(written, dict)
            or set(written) != set(KEYS)
            or not isinstance(written["settings"], dict)
            or not isinstance(written["inputs"], dict)
            or written["settings_sha256"] != digest(written["settings"])
        ):
            raise ConfigError(
                f"--resume: {path} has no well-formed fingerprint in its header, so nothing "
                "shows it was written with this run's settings and data; write to another "
                "file, or remove it to start over"
            )
        old = written["settings"]
        for key in [*_LABELS, *sorted((set(old) | set(self.settings)) - set(_LABELS))]:
            a, b = old.get(key), self.settings.get(key)
            if a != b:
                raise ConfigError(
                    f"--resume: {path} was written with {_LABELS.get(key, key)} {_shown(a)}, "
                    f"this run has {_shown(b)}; resume with the settings that wrote it, or "
                    "write to another file"
                )
        for key, what in INPUTS.items():
            if written["inputs"].get(key) != self.inputs[key]:
                raise ConfigError(
                    f"--resume: {path} holds epochs located from {what} than this run's; "
                    "write to another file, or remove it to start over"
                )
