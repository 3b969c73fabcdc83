"""Closed-form decisions for separable constraints (:mod:`sosbox.core.closed_form`).

A separable problem's Gram matrix is an arrowhead (no cross terms ``u_i
u_j``); its exact minimum over ``[-1, 1]^n`` is a sum of one-dimensional
minima, and the S-procedure certificate follows from the minimisers.  The
engine evaluates the same closed form fused with verification, without
building the problems, when the backend says it is this one
(it declares :attr:`~sosbox.backends.base.BackendBase.closed_form`).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, ClassVar

import numpy as np

from sosbox.backends.base import BackendBase
from sosbox.backends.options import validate_options
from sosbox.core.box import FloatArray
from sosbox.core.closed_form import separable_certificates
from sosbox.core.decisions import Decisions, Status
from sosbox.core.template import FamilyTemplate
from sosbox.errors import ConfigError

__all__ = ["SeparableBackend", "make_separable"]


class SeparableBackend(BackendBase):
    """Exact verdicts and closed-form certificates, vectorised over the batch."""

    name = "separable"
    #: Decides by :func:`~sosbox.core.closed_form.separable_certificates` and
    #: nothing else, so the engine may evaluate that fused with verification.
    closed_form: ClassVar[bool] = True

    def decide(self, problems: FloatArray) -> Decisions:
        """See :class:`~sosbox.backends.base.Backend`."""
        K = problems.shape[0]
        n = problems.shape[-1] - 1
        idx = np.arange(n)
        certified, sigma, eps = separable_certificates(
            problems[:, idx, idx], problems[:, idx, n], problems[:, n, n]
        )
        status = np.where(certified, np.int8(Status.INCONSISTENT), np.int8(Status.NO_CERTIFICATE))
        return Decisions(status=status.astype(np.int8).reshape(K), sigma=sigma, eps=eps)


def make_separable(family: FamilyTemplate, options: Mapping[str, Any]) -> SeparableBackend:
    """Factory of the ``separable`` backend (refuses non-separable families)."""
    validate_options("separable", (), options)
    if not family.separable:
        raise ConfigError(
            f"backend 'separable' needs a separable family; {family.name!r} has cross terms "
            "(use 'auto', 'clarabel', 'scs' or 'cvxpy')"
        )
    return SeparableBackend()
