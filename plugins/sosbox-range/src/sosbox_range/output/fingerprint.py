"""The fingerprint of a JSON Lines line: what its beacon's result was computed from.

Every line ``sosbox map --format jsonl`` writes ends with a ``fingerprint``
member: the settings that can change a beacon's result (:func:`run_settings`,
stored as themselves so a refusal can name the one that differs), their
SHA-256, the SHA-256 of the beacon's measurements and the beacon's truth
position.  Hashes are taken of canonical JSON (:func:`canonical`: sorted keys,
no spaces, shortest round-trip floats), so they are the same on every machine.
``--resume`` keeps a line only if its fingerprint equals the run's
(:meth:`RunFingerprint.check`).
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from sosbox.plugin_api import FLAG_FOR, ConfigError, to_jsonable

if TYPE_CHECKING:
    from sosbox_range.io.measurements import BeaconData, Measurements
    from sosbox_range.mapping.options import MapOptions

__all__ = [
    "KEYS",
    "RunFingerprint",
    "beacon_inputs",
    "canonical",
    "digest",
    "member_problem",
    "run_settings",
]

#: The keys of a line's ``fingerprint`` member.
KEYS = ("settings", "settings_sha256", "measurements_sha256", "truth")

#: Entries of :meth:`MapOptions.to_dict` that change no beacon line (explored boxes feed a figure).
_NO_EFFECT = ("record_explored",)

#: The order in which settings are compared, so the one named is the likeliest edit.
_ORDER = (
    "error_bound",
    "model",
    "scale",
    "scale_resolution",
    "range_scale",
    "outliers",
    "min_size",
    "min_width",
    "box",
    "method",
    "method_options",
    "backend",
    "backend_options",
    "split",
    "fallback_split",
    "verify",
    "inner_boxes",
    "max_boxes",
    "time_budget",
    "on_backend_error",
    "leaves",
    "software",
)

#: How a setting is named in a refusal (else: as the ``--config`` key).
_LABELS = {
    **FLAG_FOR,
    "error_bound": "--error-bound",
    "model": "--model",
    "scale": "--scale-interval",
    "scale_resolution": "--scale-resolution",
    "range_scale": "--scale",
    "outliers": "--outliers",
    "box": "--box",
    "method": "--method",
    "method_options": "method options",
    "leaves": "--leaves",
}


def canonical(value: Any) -> bytes:
    """``value`` as canonical JSON: sorted keys, no whitespace, UTF-8."""
    text = json.dumps(to_jsonable(value), sort_keys=True, separators=(",", ":"), ensure_ascii=False)
    return text.encode()


def digest(value: Any) -> str:
    """The SHA-256 (hex) of :func:`canonical` ``value``."""
    return hashlib.sha256(canonical(value)).hexdigest()


def run_settings(options: MapOptions, leaves: bool) -> dict[str, Any]:
    """Every setting of a run that can change a beacon's line, as JSON types.

    The search settings, the model's (``model`` is ``range`` for the exact
    and bounded-error models), ``box``, the method and its options,
    ``range_scale``, ``outliers`` (the tolerated fraction, or ``{"auto": K}``),
    ``leaves`` and the software versions.  Progress, verbosity, jobs, the
    executor, the beacon selection and file paths are not in it.
    """
    from sosbox_range.output.document import software

    out = {k: v for k, v in options.to_dict().items() if k not in _NO_EFFECT}
    out.setdefault("model", "range")
    fraction = out.pop("outlier_fraction")
    out["outliers"] = fraction if options.auto_outliers is None else {"auto": options.auto_outliers}
    out["leaves"] = bool(leaves)
    out["software"] = software()
    settings: dict[str, Any] = json.loads(canonical(out))
    return settings


def beacon_inputs(beacon: BeaconData, truth: Sequence[float] | None) -> dict[str, Any]:
    """The fingerprint of one beacon's data: its measurements' SHA-256 and its truth."""
    data = {"positions": beacon.positions, "ranges": beacon.ranges}
    return {
        "measurements_sha256": digest(data),
        "truth": None if truth is None else [float(v) for v in truth],
    }


def member_problem(member: Any) -> str | None:
    """Why ``member`` is not a well-formed ``fingerprint`` (None if it is)."""
    if member is None:
        return "no fingerprint"
    if not isinstance(member, dict) or set(member) != set(KEYS):
        return "a malformed fingerprint"
    if not isinstance(member["settings"], dict) or not isinstance(
        member["measurements_sha256"], str
    ):
        return "a malformed fingerprint"
    if member["settings_sha256"] != digest(member["settings"]):
        return "a fingerprint whose hash does not match its settings"
    return None


def _number(value: float) -> str:
    return str(int(value)) if value.is_integer() and abs(value) < 1e16 else repr(value)


def _shown(key: str, value: Any) -> str:
    """A setting's value as a flag would take it."""
    if value is None:
        return "none"
    if key == "model" and value == "scaled":
        return "scale"  # the --model choice
    if isinstance(value, bool):
        return "on" if value else "off"
    if isinstance(value, int | float):
        return _number(float(value)) if isinstance(value, float) else str(value)
    if key == "outliers" and isinstance(value, dict) and "auto" in value:
        return f"auto:{_shown('', value['auto'])}"
    if key == "box" and isinstance(value, dict):
        return _shown("", [*value.get("lo", []), *value.get("hi", [])])
    if isinstance(value, list):
        return " ".join(_shown("", v) for v in value)
    if isinstance(value, dict):
        return json.dumps(value, sort_keys=True, separators=(",", ":"))
    return str(value)


_MISSING = object()


def _first_difference(
    old: Mapping[str, Any], new: Mapping[str, Any], top: bool = True
) -> tuple[str, str, str]:
    """``(label, old value, new value)`` of the first setting that differs.

    ``top``: ``old`` and ``new`` are whole settings (else one table of them,
    whose keys are named as they are).
    """
    order = _ORDER if top else ()
    keys = [k for k in order if k in old or k in new]
    keys += sorted((set(old) | set(new)) - set(order))
    for key in keys:
        a, b = old.get(key, _MISSING), new.get(key, _MISSING)
        if a == b:
            continue
        if (
            top
            and key in ("software", "backend_options", "method_options")
            and (isinstance(a, dict) and isinstance(b, dict))
        ):
            sub, x, y = _first_difference(a, b, top=False)
            label = sub if key == "software" else f"{_LABELS.get(key, key)} {sub}"
            return label, x, y
        return (
            _LABELS.get(key, key) if top else key,
            "none" if a is _MISSING else _shown(key, a),
            "none" if b is _MISSING else _shown(key, b),
        )
    raise AssertionError("the settings differ but no key does")  # pragma: no cover


@dataclass(frozen=True)
class RunFingerprint:
    """The fingerprint of one run: its settings and each beacon's inputs.

    Attributes
    ----------
    settings
        :func:`run_settings` of the run.
    settings_sha256
        :func:`digest` of ``settings``.
    inputs
        Beacon id -> :func:`beacon_inputs`.
    source
        The measurement file (named when a beacon's data differ).
    """

    settings: dict[str, Any]
    settings_sha256: str
    inputs: dict[str, dict[str, Any]]
    source: str = "the measurements"

    @classmethod
    def of(
        cls,
        options: MapOptions,
        data: Measurements,
        truth: Mapping[str, Sequence[float]] | None = None,
        leaves: bool = False,
    ) -> RunFingerprint:
        """The fingerprint of mapping ``data``'s beacons with ``options`` (and ``truth``)."""
        settings = run_settings(options, leaves)
        inputs = {b.id: beacon_inputs(b, (truth or {}).get(b.id)) for b in data.beacons}
        return cls(settings, digest(settings), inputs, data.source)

    def member(self, beacon_id: str) -> dict[str, Any]:
        """The ``fingerprint`` member of ``beacon_id``'s line."""
        return {
            "settings": self.settings,
            "settings_sha256": self.settings_sha256,
            **self.inputs[beacon_id],
        }

    def check(self, path: str, beacons: Mapping[str, Mapping[str, Any]]) -> None:
        """Refuse the lines of ``path`` (id -> beacon object) another run wrote.

        Raises
        ------
        ConfigError
            A line's settings, or a beacon's measurements or truth, differ from
            this run's; the message names the first difference.
        """
        for beacon_id, beacon in beacons.items():
            written = beacon["fingerprint"]
            if written["settings"] != self.settings:
                label, old, new = _first_difference(written["settings"], self.settings)
                raise ConfigError(
                    f"--resume: {path} was written with {label} {old}, this run has {new}; "
                    "resume with the settings that wrote it, or write to another file"
                )
            mine = self.inputs[beacon_id]
            if written["measurements_sha256"] != mine["measurements_sha256"]:
                raise ConfigError(
                    f"--resume: {path} holds beacon {beacon_id!r} mapped from other "
                    f"measurements (its ranges or robot positions in {self.source} differ)"
                )
            if written["truth"] != mine["truth"]:
                raise ConfigError(
                    f"--resume: {path} was written with truth {_shown('', written['truth'])} "
                    f"for beacon {beacon_id!r}, this run has {_shown('', mine['truth'])}"
                )
