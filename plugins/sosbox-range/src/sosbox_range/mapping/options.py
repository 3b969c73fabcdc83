"""The options of a mapping: :class:`MapOptions`, checked when built."""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from sosbox.plugin_api import (
    Box,
    ConfigError,
    Settings,
    non_negative,
    positive,
)
from sosbox_range.estimators.registry import ESTIMATORS, get_estimator
from sosbox_range.mapping.choices import CHOOSABLE, check_choosable
from sosbox_range.models.range_models import Corners, RangeModel, model_for

__all__ = ["METHODS", "MapOptions"]


#: Mapping methods: the sosbox search and the point-estimate baselines of
#: :data:`sosbox_range.estimators.registry.ESTIMATORS`.
METHODS = ("sosbox", *ESTIMATORS)


@dataclass(frozen=True, init=False)
class MapOptions:
    """Everything that determines a mapping result.

    Attributes
    ----------
    settings
        The search settings (backend, split, outlier fraction, min_size, guards).
    model
        The range model searched: :class:`~sosbox_range.models.range_models.ExactRange` (the
        reference paper's), :class:`~sosbox_range.models.range_models.BoundedError` or
        :class:`~sosbox_range.models.range_models.ScaledRange` (an unknown scale ``s``).  By
        default the one ``error_bound`` selects: bounded error when ``e > 0``.
    box
        Initial position box ``(lo, hi)`` for every beacon, or None for the
        model's default box derived from each beacon's measurements.
    method
        One of :data:`METHODS`: ``sosbox`` (the guaranteed box search) or a
        point-estimate baseline (``robust-lm`` starts from the sosbox box).
    method_options
        Options of the baseline (e.g. ``{"cell": 0.25}``); invalid ones raise
        ConfigError.
    range_scale
        A known scale ``S``: every range is multiplied by ``S`` before the
        (exact or bounded) model sees it.  The result is then guaranteed only
        conditionally on ``s = S``; None (default) leaves the ranges as read.
        Not with :class:`~sosbox_range.models.range_models.ScaledRange`, which searches ``s``.
    auto_outliers
        ``K`` of the data-tuned outlier budget (``--outliers auto:K``), or None
        for ``settings.outlier_fraction``: see :func:`tuned_budget`.
    choose
        The settings each beacon's own data choose (``CHOOSABLE``): ``error_bound``
        sets the model's band, ``min_size`` the leaf size, ``scale_resolution``
        that of ``s`` (:func:`~sosbox_range.mapping.choices.choose_for_beacon`).
        Empty (default): the settings as given.
    tighten
        Search each surviving hull again with a leaf ten times finer, same budget
        (:func:`~sosbox_range.mapping.tighten.search_tightened`).
    point_estimate
        Fit a robust point estimate inside the box
        (:func:`~sosbox_range.mapping.point_estimate.estimate_in_box`); the box centre
        stays the result's ``centre``.
    """

    settings: Settings
    model: RangeModel
    box: Corners | None
    method: str
    method_options: Mapping[str, Any]
    range_scale: float | None
    auto_outliers: float | None
    choose: frozenset[str]
    tighten: bool
    point_estimate: bool

    def __init__(
        self,
        settings: Settings | None = None,
        error_bound: float = 0.0,
        box: Corners | None = None,
        method: str = "sosbox",
        method_options: Mapping[str, Any] | None = None,
        *,
        model: RangeModel | None = None,
        range_scale: float | None = None,
        auto_outliers: float | None = None,
        choose: Iterable[str] = (),
        tighten: bool = False,
        point_estimate: bool = False,
    ) -> None:
        e = error_bound
        if model is None:  # the model validates its own error bound
            wanted = "a finite number >= 0"
            non_negative(e, "error_bound", wanted=wanted, bound=wanted, is_normal=True)
            model = model_for(float(e))
        elif e and float(e) != model.error_bound:
            raise ConfigError(
                f"error_bound {e!r} contradicts the model's error bound {model.error_bound!r}"
            )
        if method not in METHODS:
            raise ConfigError(f"unknown method {method!r}; choose from {', '.join(METHODS)}")
        options = dict(method_options or {})
        if method != "sosbox":
            get_estimator(method).check(options)
        if box is not None:
            checked = Box.from_bounds(*box)
            box = (checked.lo, checked.hi)
        object.__setattr__(self, "settings", settings if settings is not None else Settings())
        object.__setattr__(self, "model", model)
        object.__setattr__(self, "box", box)
        object.__setattr__(self, "method", method)
        object.__setattr__(self, "method_options", options)
        object.__setattr__(self, "range_scale", _check_range_scale(range_scale, self.model))
        object.__setattr__(self, "auto_outliers", _check_auto(auto_outliers))
        object.__setattr__(self, "choose", check_choosable(model, choose))
        object.__setattr__(self, "tighten", bool(tighten))
        object.__setattr__(self, "point_estimate", bool(point_estimate))

    @property
    def error_bound(self) -> float:
        """The model's error bound ``e`` (0: the exact-range model)."""
        return self.model.error_bound

    @classmethod
    def create(
        cls,
        settings: Settings | None = None,
        error_bound: float = 0.0,
        box: Sequence[Sequence[float]] | None = None,
        method: str = "sosbox",
        method_options: Mapping[str, Any] | None = None,
        *,
        model: RangeModel | None = None,
        range_scale: float | None = None,
        auto_outliers: float | None = None,
        choose: Iterable[str] = (),
        tighten: bool = False,
        point_estimate: bool = False,
        **overrides: Any,
    ) -> MapOptions:
        """Options from base settings plus :class:`~sosbox.core.settings.Settings` overrides."""
        resolved = (settings or Settings()).updated(overrides, source="map options")
        corners = None if box is None else (tuple(box[0]), tuple(box[1]))
        return cls(
            resolved,
            error_bound,
            corners,
            method,
            method_options,
            model=model,
            range_scale=range_scale,
            auto_outliers=auto_outliers,
            choose=choose,
            tighten=tighten,
            point_estimate=point_estimate,
        )

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready form: the search settings plus the model's, ``box`` and the method."""
        out = self.settings.to_dict()
        out.update(self.model.to_dict())
        out["box"] = None if self.box is None else {"lo": self.box[0], "hi": self.box[1]}
        out["method"] = self.method
        out["method_options"] = dict(self.method_options)
        if self.range_scale is not None:
            out["range_scale"] = self.range_scale
        if self.auto_outliers is not None:
            out["outliers"] = {"mode": "auto", "K": self.auto_outliers}
        if "error_bound" in self.choose:
            out["error_bound"] = "auto"
        for name in self.choose & {"min_size", "scale_resolution"}:
            if name in out:
                out[name] = "auto"
        if self.choose:
            out["chosen_from_data"] = [name for name in CHOOSABLE if name in self.choose]
        if self.tighten:
            out["tighten"] = True
        if self.point_estimate:
            out["point_estimate"] = True
        return out


def _check_range_scale(value: Any, model: RangeModel) -> float | None:
    if value is None:
        return None
    positive(value, "range_scale", wanted="a finite number > 0", is_normal=True)
    if model.extra_unknowns:
        raise ConfigError(
            f"a known range_scale cannot be combined with the {model.name} model, "
            "which searches the scale"
        )
    return float(value)


def _check_auto(value: Any) -> float | None:
    if value is None:
        return None
    return non_negative(value, "auto_outliers K", wanted="a finite number >= 0")
