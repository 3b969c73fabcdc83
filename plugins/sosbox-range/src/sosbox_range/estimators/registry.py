"""The point-estimate baselines as mapping methods: a small registry of estimators.

Every method other than ``sosbox`` (``method=`` / ``--method``) is an
:class:`Estimator`: a function of :mod:`sosbox_range.estimators.baselines` with the
options it accepts.  :meth:`Estimator.estimate` runs it on one beacon and
returns an :class:`EstimateResult`: the point estimate, the method's region
where it has one (OccGrid: the winning cell; a vote count, not a guarantee),
a status and the method's diagnostics.

An invalid option (an unknown name, a cell size of 0, an ``x0`` with the
wrong number of coordinates) raises :class:`~sosbox.errors.ConfigError`; data
a method cannot estimate from (OccGrid without a single intersecting pair)
gives ``status = "empty"``.

A *refining* estimator (``robust-lm``) starts from ``options["x0"]`` when
given, else from a :class:`Start` its caller found (the mapping API: the
centre of the sosbox box, the reference paper's closing suggestion).

With a model that searches the range scale (``model=ScaledRange(...)``:
``--model scale``, ``--calibration``) every estimator fits ``s`` too, within
the model's scale interval (:mod:`sosbox_range.estimators.scaled`), and
reports it in ``details["scale"]``; a known scale (``range_scale``, ranges
already multiplied by it) is reported there as well.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, get_args

import numpy as np

from sosbox.plugin_api import ConfigError, real, to_jsonable
from sosbox_range.estimators.baselines import (
    BaselineEstimate,
    RobustLoss,
    levenberg_marquardt,
    occupancy_grid,
    robust_least_squares,
    trilaterate,
)
from sosbox_range.estimators.scaled import (
    levenberg_marquardt_scaled,
    occupancy_grid_scaled,
    robust_least_squares_scaled,
    trilaterate_scaled,
)
from sosbox_range.models.range_models import Corners

if TYPE_CHECKING:
    from sosbox_range.io.measurements import BeaconData
    from sosbox_range.models.range_models import RangeModel

__all__ = [
    "ESTIMATORS",
    "EstimateResult",
    "Estimator",
    "Start",
    "estimator_list",
    "get_estimator",
]

#: Validates one option value (the beacon's dimension, or None before it is known).
Check = Callable[[Any, int | None], str | None]


@dataclass(frozen=True)
class EstimateResult:
    """One beacon estimated by a baseline method.

    ``point`` is the estimate (None when the method found none), ``box`` the
    method's region if it has one (not a guarantee), ``details`` its
    diagnostics (JSON-ready).  ``outliers_tolerated`` is the budget of the
    sosbox search a refining method started from (0 otherwise).
    """

    id: str
    dim: int
    method: str
    n_measurements: int
    point: tuple[float, ...] | None
    box: Corners | None
    status: str
    message: str
    elapsed: float
    details: dict[str, Any] = field(default_factory=dict)
    outliers_tolerated: int = 0
    truth: tuple[float, ...] | None = None

    @property
    def size(self) -> float | None:
        """Area (2D) or volume (3D) of ``box``."""
        return None if self.box is None else float(np.prod(np.subtract(self.box[1], self.box[0])))

    @property
    def estimate(self) -> tuple[float, ...] | None:
        """The point estimate (``point``)."""
        return self.point

    @property
    def contains_truth(self) -> bool | None:
        """Whether ``box`` contains the truth (None without a box or a truth position)."""
        if self.truth is None or self.box is None:
            return None
        p = np.asarray(self.truth)
        return bool(np.all(p >= np.asarray(self.box[0])) and np.all(p <= np.asarray(self.box[1])))

    @property
    def error(self) -> float | None:
        """Distance from ``point`` to the truth in metres."""
        if self.truth is None or self.point is None:
            return None
        return float(np.linalg.norm(np.subtract(self.point, self.truth)))


@dataclass(frozen=True)
class Start:
    """Where a refining estimator starts, found by its caller.

    ``details`` says how (merged into the result's details),
    ``outliers_tolerated`` and ``elapsed`` are those of the search that found it.
    """

    point: tuple[float, ...]
    details: dict[str, Any] = field(default_factory=dict)
    outliers_tolerated: int = 0
    elapsed: float = 0.0


@dataclass(frozen=True)
class Estimator:
    """A baseline method: its function and the options it accepts.

    Attributes
    ----------
    name
        The method name (``trilat``, ``lm``, ``occgrid``, ``robust-lm``).
    function
        ``(positions, ranges, **options) -> BaselineEstimate``; a ValueError
        it raises for the data gives ``status = "empty"``.
    options
        Option name -> check of its value (an error text, or None if valid).
    refines
        Whether the method needs a start point ``x0``.
    note
        A few words after its name in the ``--method`` help (``""``: none).
    scaled
        The same method fitting the range scale too: ``function``'s arguments
        plus ``scale_interval`` (None: the method refuses a scale model).
    scaled_options
        Options only the scaled function takes (e.g. OccGrid's ``scale_step``).
    """

    name: str
    function: Callable[..., BaselineEstimate]
    options: Mapping[str, Check] = field(default_factory=dict)
    refines: bool = False
    note: str = ""
    scaled: Callable[..., BaselineEstimate] | None = None
    scaled_options: Mapping[str, Check] = field(default_factory=dict)

    def check(self, options: Mapping[str, Any], dim: int | None = None) -> dict[str, Any]:
        """``options`` as keyword arguments; ConfigError naming the first invalid one."""
        accepted = {**self.options, **self.scaled_options}
        for key, value in options.items():
            check = accepted.get(key)
            if check is None:
                valid = ", ".join(accepted) or "none"
                raise ConfigError(
                    f"method {self.name!r}: unknown option {key!r}; valid options: {valid}"
                )
            problem = check(value, dim)
            if problem is not None:
                raise ConfigError(f"method {self.name!r}: option {key!r} {problem}, got {value!r}")
        return dict(options)

    def check_model(self, model: RangeModel | None) -> None:
        """Refuse, with one line naming the method and the option, a model it cannot fit."""
        if model is not None and model.extra_unknowns and self.scaled is None:
            raise ConfigError(
                f"--method {self.name} cannot fit the range scale: drop --model scale "
                "(and --calibration), or give a known --scale"
            )

    def _function(
        self, kwargs: dict[str, Any], model: RangeModel | None
    ) -> Callable[..., BaselineEstimate]:
        """The function to call: the scaled one under a scale model (``kwargs`` completed)."""
        self.check_model(model)
        if model is None or not model.extra_unknowns or self.scaled is None:
            extra = sorted(set(kwargs) & set(self.scaled_options))
            if extra:
                raise ConfigError(f"method {self.name!r}: option {extra[0]!r} needs --model scale")
            return self.function
        (unknown,) = model.extra_unknowns
        kwargs["scale_interval"] = tuple(unknown.interval)
        return self.scaled

    def estimate(
        self,
        beacon: BeaconData,
        options: Mapping[str, Any] | None = None,
        truth: Sequence[float] | None = None,
        start: Start | None = None,
        *,
        model: RangeModel | None = None,
        range_scale: float | None = None,
    ) -> EstimateResult:
        """Estimate ``beacon`` (a refining method: from ``options["x0"]`` or ``start``).

        ``model``: a scale model makes the method fit ``s`` in its interval;
        ``range_scale``: the known scale ``beacon``'s ranges were multiplied by
        (reported only).
        """
        started = time.perf_counter()
        kwargs = self.check(options or {}, beacon.dim)
        function = self._function(kwargs, model)
        details: dict[str, Any] = {}
        budget, before = 0, 0.0
        if self.refines and "x0" in kwargs:
            details["start"] = "given"
        elif self.refines:
            if start is None:
                raise ConfigError(f"method {self.name!r} needs a start point: option 'x0'")
            details.update(start.details)
            kwargs["x0"] = np.asarray(start.point, dtype=np.float64)
            budget, before = start.outliers_tolerated, start.elapsed
        if range_scale is not None:
            details["scale"] = {"value": float(range_scale), "how": "known (--scale)"}
        est: BaselineEstimate | None
        try:
            est = function(beacon.positions, beacon.ranges, **kwargs)
            status, message = "ok", ""
        except ValueError as exc:
            est, status, message = None, "empty", str(exc)
        if est is not None:
            details.update(est.info)
            if details.get("success") is False:
                status, message = "not_converged", f"solver status {details.get('status')}"
        box = None
        if est is not None and est.box is not None:
            box = (tuple(map(float, est.box[0])), tuple(map(float, est.box[1])))
        return EstimateResult(
            id=beacon.id,
            dim=beacon.dim,
            method=self.name,
            n_measurements=len(beacon),
            point=None if est is None else tuple(float(v) for v in est.estimate),
            box=box,
            status=status,
            message=message,
            elapsed=before + time.perf_counter() - started,
            details=to_jsonable(details),
            outliers_tolerated=budget,
            truth=None if truth is None else tuple(float(v) for v in truth),
        )


# --------------------------------------------------------------------------- option checks


def _number(value: Any) -> bool:
    return real(value) is not None


def _positive(value: Any, dim: int | None) -> str | None:
    return None if _number(value) and value > 0 else "must be a finite number > 0"


def _non_negative(value: Any, dim: int | None) -> str | None:
    return None if _number(value) and value >= 0 else "must be a finite number >= 0"


def _count(value: Any, dim: int | None) -> str | None:
    ok = isinstance(value, int | np.integer) and not isinstance(value, bool) and value >= 1
    return None if ok else "must be a positive integer"


def _evaluations(value: Any, dim: int | None) -> str | None:
    return None if value is None else _count(value, dim)


def _seed(value: Any, dim: int | None) -> str | None:
    ok = isinstance(value, int | np.integer) and not isinstance(value, bool) and value >= 0
    return None if ok else "must be an integer >= 0"


def _point(value: Any, dim: int | None) -> str | None:
    try:
        p = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        return "must be a point (a sequence of numbers)"
    if p.ndim != 1 or not np.all(np.isfinite(p)):
        return "must be a point (a sequence of finite numbers)"
    if dim is not None and p.shape[0] != dim:
        return f"must have {dim} coordinates (the data is {dim}D)"
    return None


def _loss(value: Any, dim: int | None) -> str | None:
    losses = get_args(RobustLoss)
    return None if value in losses else f"must be one of {', '.join(losses)}"


ESTIMATORS: dict[str, Estimator] = {
    e.name: e
    for e in (
        Estimator("trilat", trilaterate, scaled=trilaterate_scaled),
        Estimator(
            "lm",
            levenberg_marquardt,
            {"x0": _point, "max_nfev": _evaluations},
            scaled=levenberg_marquardt_scaled,
        ),
        Estimator(
            "occgrid",
            occupancy_grid,
            {
                "cell": _positive,
                "max_pairs": _count,
                "seed": _seed,
                "min_baseline": _non_negative,
                "origin": _point,
            },
            scaled=occupancy_grid_scaled,
            scaled_options={"scale_step": _positive},
        ),
        Estimator(
            "robust-lm",
            robust_least_squares,
            {"x0": _point, "loss": _loss, "f_scale": _positive, "max_nfev": _evaluations},
            refines=True,
            note="robust fit started from the sosbox box",
            scaled=robust_least_squares_scaled,
        ),
    )
}


def estimator_list() -> str:
    """The estimators' names for the ``--method`` help, each with its note."""
    return ", ".join(f"{e.name} ({e.note})" if e.note else e.name for e in ESTIMATORS.values())


def get_estimator(name: str) -> Estimator:
    """The estimator ``name`` (ConfigError listing the registered ones)."""
    try:
        return ESTIMATORS[name]
    except KeyError:
        raise ConfigError(
            f"unknown estimator {name!r}; choose from {', '.join(ESTIMATORS)}"
        ) from None
