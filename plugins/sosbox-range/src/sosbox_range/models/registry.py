"""The range models by name: the ``--model`` choices and every family-registering class.

:data:`MODELS` is the table of :class:`~sosbox_range.models.range_models.ModelKind`
records, the default first; ``--model`` (and ``[map] model``) offers its names,
its help lists them, and :data:`MODEL_CLASSES` (their classes, in table order)
is what registers families with sosbox.  A new model is a module defining a
:class:`~sosbox_range.models.range_models.RangeModel` subclass and its record,
plus its entry here.
"""

from __future__ import annotations

from sosbox_range.models.range_models import DIMS, RANGE, SCALE, ModelKind, RangeModel

__all__ = ["MODELS", "MODEL_CLASSES", "model_help", "owner_of"]

#: Model name -> its record, the default first (``--model`` choices, in this order).
MODELS: dict[str, ModelKind] = {m.name: m for m in (SCALE, RANGE)}

#: Every model class; their families are registered with sosbox in this order.
MODEL_CLASSES: tuple[type[RangeModel], ...] = tuple(
    dict.fromkeys(c for m in MODELS.values() for c in m.classes)
)


def model_help() -> str:
    """The ``--model`` help: every choice with what it assumes, then the default."""
    listed = "; or ".join(f"{m.name}: {m.help}" for m in MODELS.values())
    return f"{listed} (default: {next(iter(MODELS))})"


def owner_of(family: str) -> tuple[type[RangeModel], int]:
    """The model class that registers ``family`` and its dimension (KeyError if none)."""
    for model in MODEL_CLASSES:
        for dim in DIMS:
            if model.family_for(dim) == family:
                return model, dim
    raise KeyError(family)
