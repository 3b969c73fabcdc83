"""The per-pair test for separable families, fused: closed form and verification in one pass.

For a constraint without cross terms ``x_i x_j`` the Gram matrix ``F`` has
zeros off its diagonal, last row and last column, and so has ``P_u = T^T F
T`` in box-normalised coordinates (:mod:`sosbox.engine.pair_test`): an
arrowhead, known by ``2 n + 1`` entries.  This test computes those entries
directly (the operations of :func:`~sosbox.core.normal_form.normalise` that do
not multiply an exact zero), decides ``s f > 0`` on the box by the exact
closed form for both signs in one pass
(:func:`~sosbox.core.closed_form.separable_signs`), builds the certificates of
the pairs it decides (:func:`~sosbox.core.closed_form.separable_certificates`)
and verifies each with
:func:`~sosbox.core.certificate.verify_arrowhead`, the ``"margin"`` proof of
:func:`~sosbox.core.certificate.verify_batch` in ``O(n)``.  No problem is built,
sampled or sent to a backend.

Verdicts are those of :class:`~sosbox.engine.pair_test.PairTest` with the
``separable`` backend: the sign test on samples only skips problems whose
closed form cannot certify anyway, and the certificates are the same.  A pair
is ``OUT`` only on a verified certificate; ``IN`` (every inequality's closed
form ``min f > 0``) is unverified, as in ``PairTest``, because it can only
save work.  Counters: ``solves`` counts the closed forms evaluated (one per
pair and constraint, both signs at once), ``decided_by_samples`` stays zero.

Three implementations give the same verdicts and counters: the compiled loop
of :mod:`~sosbox.engine.separable_kernel` (the ``sosbox[fast]`` extra, loaded
once a process has run enough tests: :class:`~sosbox.engine.separable_kernel.KernelLoader`),
the chunked numpy path of :mod:`~sosbox.engine.separable_numpy` (the default),
and the reference below (whole-batch arrays), which the other two hand a
call to when it holds a pair of extreme scale.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from sosbox.core.box import FloatArray
from sosbox.core.certificate import (
    Arrowhead,
    gamma,
    term_amplification,
    verify_arrowhead,
)
from sosbox.core.closed_form import separable_certificates, separable_signs
from sosbox.core.template import FamilyTemplate, GramTemplate
from sosbox.engine.result import SearchStats
from sosbox.engine.separable_kernel import DONE, LOADER, KernelLoader
from sosbox.engine.separable_numpy import pair_chunks

__all__ = ["SeparablePairTest"]

BoolArray = NDArray[np.bool_]
IntArray = NDArray[np.int64]


@dataclass(frozen=True)
class _Constraint:
    """One separable constraint's Gram entries (and their magnitudes) per measurement."""

    template: GramTemplate
    gram: Arrowhead
    magnitude: Arrowhead

    @classmethod
    def of(cls, template: GramTemplate, parameters: FloatArray, n: int) -> _Constraint:
        idx = np.arange(n)

        def parts(F: FloatArray) -> Arrowhead:
            return Arrowhead(
                np.ascontiguousarray(F[:, idx, idx]),
                np.ascontiguousarray(F[:, idx, n]),
                np.ascontiguousarray(F[:, n, n]),
            )

        return cls(template, parts(template.gram(parameters)), parts(template.gram_abs(parameters)))


def _congruence(F: Arrowhead, meas: IntArray, c: FloatArray, h: FloatArray) -> Arrowhead:
    """``T^T F T`` of the arrowheads ``F[meas]``, as :func:`~sosbox.core.normal_form.congruence`.

    The same floating-point operations on the entries that are not exact
    zeros (products with a zero are zero, and adding one changes nothing).
    """
    a, b = F.diag[meas], F.col[meas]
    ac_b = a * c + b
    corner = np.einsum("ki,ki->k", ac_b + b, c) + F.corner[meas]
    return Arrowhead(a * h * h, h * ac_b, corner)


def _spanned(
    lo: FloatArray, hi: FloatArray, box: IntArray
) -> tuple[FloatArray, FloatArray, IntArray]:
    """The boxes ``box`` refers to, as few as cheaply possible: ``(lo, hi, box)`` again.

    A batch refers to a run of the evaluated boxes (its entries are grouped
    by box): the run's rows, a view, when it is at most twice the batch;
    else the referenced rows themselves.  The numpy path's work per box
    then follows the batch, not every box of the level.
    """
    if box.size == 0:
        return lo[:0], hi[:0], box
    first, last = int(box.min()), int(box.max())
    if last - first < 2 * box.size:
        return (
            np.ascontiguousarray(lo[first : last + 1], np.float64),
            np.ascontiguousarray(hi[first : last + 1], np.float64),
            np.ascontiguousarray(box - first),
        )
    return (
        np.ascontiguousarray(lo[box], np.float64),
        np.ascontiguousarray(hi[box], np.float64),
        np.arange(box.size, dtype=np.int64),
    )


def _stacked(
    grams: list[Callable[[FloatArray], FloatArray]], parameters: FloatArray, n: int
) -> FloatArray:
    """``(C, N, 2n + 1)``: per constraint and measurement, diagonal, last column, corner.

    ``grams`` are evaluated one at a time (each is ``(N, n+1, n+1)``).
    """
    idx = np.arange(n)
    out = np.empty((len(grams), parameters.shape[0], 2 * n + 1))
    for q, gram in enumerate(grams):
        F = gram(parameters)
        out[q, :, :n] = F[:, idx, idx]
        out[q, :, n : 2 * n] = F[:, idx, n]
        out[q, :, 2 * n] = F[:, n, n]
    return out


class SeparablePairTest:
    """Tests (box, measurement) pairs of a separable family; see the module docstring.

    Parameters
    ----------
    family
        Numeric template, every constraint separable.
    parameters
        ``(N, p)`` checked measurement parameters.
    stats
        Counters updated by every test.
    kernel
        ``"auto"`` (the process's :data:`~sosbox.engine.separable_kernel.LOADER`
        decides, see :data:`~sosbox.engine.separable_kernel.KERNEL_ENV`),
        ``"numpy"``, ``"numba"`` or ``"reference"``.
    """

    def __init__(
        self,
        family: FamilyTemplate,
        parameters: FloatArray,
        stats: SearchStats,
        kernel: str = "auto",
        loader: KernelLoader = LOADER,
    ) -> None:
        if not family.separable:
            raise ValueError(f"family {family.name!r} is not separable")
        if kernel not in ("auto", "numpy", "numba", "reference"):
            raise ValueError(f"unknown pair-test kernel {kernel!r}")
        self.theta = parameters
        self.stats = stats
        self.kernel = kernel
        self.loader = loader
        self.family = family
        self._constraints: list[_Constraint] | None = None
        self.track_inside = all(c.kind == "ge" for c in family.constraints)
        n = family.dim
        self.is_ge = np.array([c.kind == "ge" for c in family.constraints], dtype=bool)
        self.gram = _stacked([c.gram for c in family.constraints], parameters, n)
        self.magnitude = _stacked([c.gram_abs for c in family.constraints], parameters, n)
        self.g_data = np.array([gamma(c.rounding_ops + 2 * n + 6) for c in family.constraints])
        # The underflow bound's template term, with the amplification over all
        # parameters (at least any pair's own): see separable_kernel.
        m = n + 1
        self.template = np.array(
            [
                c.rounding_ops * term_amplification(c, parameters) + 2 * m + 4
                for c in family.constraints
            ]
        )

    @property
    def constraints(self) -> list[_Constraint]:
        """The reference path's arrays (built at its first use: most searches never need it)."""
        if self._constraints is None:
            self._constraints = [
                _Constraint.of(c, self.theta, self.family.dim) for c in self.family.constraints
            ]
        return self._constraints

    def __call__(
        self, lo: FloatArray, hi: FloatArray, meas: IntArray
    ) -> tuple[BoolArray, BoolArray]:
        """Test measurement ``meas[k]`` against box ``[lo[k], hi[k]]``.

        Returns
        -------
        inconsistent, inside
            As :meth:`sosbox.engine.pair_test.PairTest.__call__`.
        """
        return self.indexed(lo, hi, np.arange(meas.size), meas)

    def indexed(
        self, lo: FloatArray, hi: FloatArray, box: IntArray, meas: IntArray
    ) -> tuple[BoolArray, BoolArray]:
        """Test measurement ``meas[k]`` against box ``[lo[box[k]], hi[box[k]]]``.

        The boxes are gathered inside the test (the numpy path and the
        compiled loop gather centres and half-widths, not corners).
        """
        K = meas.size
        if self.kernel == "reference" or K == 0:
            return self._reference(lo[box], hi[box], meas)
        mode = None if self.kernel == "auto" else self.kernel
        run = self.loader.kernel(K, mode) or pair_chunks
        lo, hi, box = _spanned(lo, hi, np.asarray(box, np.int64))
        meas = np.ascontiguousarray(meas, np.int64)
        out, inside = np.empty(K, dtype=bool), np.empty(K, dtype=bool)
        tallies = np.zeros(4, dtype=np.int64)
        status = run(
            lo, hi, box, meas, self.gram, self.magnitude, self.is_ge, self.g_data,
            self.template, self.track_inside, out, inside, tallies,
        )  # fmt: skip
        if status != DONE:
            return self._reference(lo[box], hi[box], meas)
        stats = self.stats
        stats.tests += K
        stats.solves += int(tallies[0])
        stats.proven_inside += int(tallies[1])
        stats.certificates += int(tallies[2])
        stats.certificates_rejected += int(tallies[3])
        stats.undecided += int(tallies[3])
        return out, inside

    def _reference(
        self, lo: FloatArray, hi: FloatArray, meas: IntArray
    ) -> tuple[BoolArray, BoolArray]:
        """The whole-batch numpy implementation (rescales problems of extreme scale)."""
        K = meas.size
        self.stats.tests += K
        centre, half = (lo + hi) * 0.5, (hi - lo) * 0.5
        inconsistent = np.zeros(K, dtype=bool)
        inside = np.full(K, self.track_inside)
        for constraint in self.constraints:
            todo = np.flatnonzero(~inconsistent)
            if todo.size == 0:
                break
            j = meas[todo]
            P = _congruence(constraint.gram, j, centre[todo], half[todo])
            positive, negative = separable_signs(P.diag, P.col, P.corner)
            self.stats.solves += todo.size
            if constraint.template.kind == "ge":
                self.stats.proven_inside += int(np.count_nonzero(positive & inside[todo]))
                inside[todo[~positive]] = False
                out, sign = negative, np.full(todo.size, -1.0)
            else:
                out, sign = positive | negative, np.where(positive, 1.0, -1.0)
            rows = np.flatnonzero(out)
            if rows.size == 0:
                continue
            verified = self._verified(
                constraint, todo[rows], j[rows], lo, hi, P.take(rows), sign[rows], centre, half
            )
            inconsistent[todo[rows[verified]]] = True
        return inconsistent, inside & ~inconsistent

    def _verified(
        self,
        constraint: _Constraint,
        pairs: IntArray,
        meas: IntArray,
        lo: FloatArray,
        hi: FloatArray,
        P: Arrowhead,
        sign: FloatArray,
        centre: FloatArray,
        half: FloatArray,
    ) -> BoolArray:
        """The certificates of ``sign * P > 0``, verified; counts them."""
        diag, col, corner = sign[:, None] * P.diag, sign[:, None] * P.col, sign * P.corner
        _, sigma, eps = separable_certificates(diag, col, corner)
        G = Arrowhead(diag + sigma, col, corner - (eps + sigma.sum(axis=-1)))
        M = _congruence(constraint.magnitude, meas, np.abs(centre[pairs]), np.abs(half[pairs]))
        with np.errstate(over="ignore", invalid="ignore"):
            verified = verify_arrowhead(
                constraint.template, self.theta[meas], lo[pairs], hi[pairs], G, M, sigma, eps
            )
        accepted = int(verified.sum())
        self.stats.certificates += accepted
        self.stats.certificates_rejected += verified.size - accepted
        self.stats.undecided += verified.size - accepted
        return verified
