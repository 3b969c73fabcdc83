"""The per-pair test: is measurement ``j`` certified inconsistent with box ``B``?

Normalisation
    With centre ``c`` and half-widths ``h`` of ``B``, ``x = c + h * u`` maps
    ``[-1, 1]^n`` onto ``B``.  In the basis ``Q_x = (x, 1)`` a constraint is
    ``f(x) = Q_x^T F Q_x``, and ``Q_x = T Q_u`` with
    ``T = [[diag(h), c], [0, 1]]``, so ``f(c + h * u) = Q_u^T P_u Q_u`` with
    ``P_u = T^T F T`` (:func:`~sosbox.core.normal_form.normalise`).  The
    backend is only ever asked "is ``p = s f`` positive on ``[-1, 1]^n``?",
    for the Gram matrix ``s P_u`` and a sign ``s``.

Inconsistent
    An equality ``f = 0`` is inconsistent with ``B`` when ``f != 0``
    everywhere on it; ``B`` is connected and ``f`` continuous, so this means
    ``s f > 0`` on ``B`` for ``s = +1`` or ``s = -1``.  An inequality
    ``f >= 0`` is inconsistent when ``f < 0`` everywhere: ``-f > 0``,
    ``s = -1``.  A measurement holds only where all its constraints hold, so it
    is inconsistent as soon as one constraint is; constraints are tested in
    order and a pair certified by one skips the others.

Sample signs (no solve)
    ``p`` is evaluated at the ``2^n`` corners and the centre of ``[-1, 1]^n``
    (:func:`~sosbox.core.normal_form.sample_values`).  For an equality, a sign
    change or a zero among the samples proves ``f = 0`` somewhere in ``B``
    (intermediate values on the segment between two samples, which lies in
    the convex box): that constraint is consistent and no solve is needed.
    Otherwise all samples share one strict sign and ``s`` is that sign; the
    other sign cannot be certified, ``-s f`` being negative at a sample.  For
    an inequality, a sample with ``f >= 0`` proves the constraint holds
    somewhere, so it is not violated everywhere; only pairs whose samples are
    all ``f < 0`` are sent.  A negative sample alone proves nothing: the
    constraint is violated there, not everywhere.  The test only avoids
    solves (``stats.decided_by_samples``); it never prunes.

Verified certificates
    A backend answer ``INCONSISTENT`` means "``p > 0`` on ``[-1, 1]^n``" with
    multipliers ``sigma >= 0``, ``eps > 0`` such that
    ``G = s P_u + diag(sigma, -eps - sum(sigma))`` is positive definite; then
    ``s f - eps - sum_j sigma_j (1 - u_j^2) = Q_u^T G Q_u >= 0``, so
    ``s f >= eps > 0`` on the box.  It prunes the pair only after
    :func:`~sosbox.core.certificate.verify_batch` has rebuilt ``G`` from the
    parameters and the box (the engine's own ``P_u``, not the array the
    backend received) and proved it positive definite with a rounding margin
    (or exactly); a rejected one counts as ``certificates_rejected`` and
    ``undecided``.

Inside proofs (families of inequalities only)
    If every constraint ``f_i >= 0`` of a measurement is certified ``f_i > 0``
    on ``B``, the measurement holds on all of ``B`` and no sub-box can be
    inconsistent with it: the pair becomes ``IN`` and sub-boxes skip it.  The
    question (``p = +f``) is asked only when all samples are ``f > 0`` (any
    other sample refutes it) and rides in the same backend call.  Inside proofs
    are used unverified because they can only save work: a wrong one stops
    testing a measurement below ``B``, so a sub-box may keep a count too low
    and survive where a test would have pruned it, but nothing is ever pruned
    by an ``IN``.  The search's guarantee (every point with at most ``b``
    violated measurements stays covered) rests on the ``OUT`` verdicts alone.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

from sosbox.core.box import FloatArray
from sosbox.core.certificate import VerifyMode, verify_batch
from sosbox.core.decisions import Decisions, Status
from sosbox.core.normal_form import normalise, sample_values
from sosbox.core.template import FamilyTemplate, GramTemplate
from sosbox.engine.result import SearchStats

__all__ = ["PairTest", "sample_test"]

BoolArray = NDArray[np.bool_]
IntArray = NDArray[np.int64]


def sample_test(
    kind: str, values: FloatArray, may_be_inside: BoolArray
) -> tuple[BoolArray, FloatArray, BoolArray]:
    """What the sample values of one constraint leave to the backend.

    Parameters
    ----------
    kind
        ``"eq"`` or ``"ge"``.
    values
        ``(K, 2^n + 1)`` values of ``f`` at the centre and corners of each box.
    may_be_inside
        ``(K,)`` pairs still eligible for an inside proof (no earlier
        constraint refuted it).

    Returns
    -------
    out, sign, inside
        ``out``: all samples of one strict sign (``eq``) or all negative
        (``ge``), so ``sign * f > 0`` may be certified; ``sign``: ``s`` per
        pair; ``inside``: ``ge`` pairs whose samples are all positive, so
        ``f > 0`` may be certified (always False for ``eq``).
    """
    if kind == "eq":
        positive = np.all(values > 0.0, axis=1)
        out = positive | np.all(values < 0.0, axis=1)
        return out, np.where(positive, 1.0, -1.0), np.zeros(values.shape[0], dtype=bool)
    out = np.all(values < 0.0, axis=1)
    inside = np.all(values > 0.0, axis=1) & may_be_inside
    return out, np.full(values.shape[0], -1.0), inside


class PairTest:
    """Tests (box, measurement) pairs; see the module docstring for the math.

    Parameters
    ----------
    family
        Numeric template; ``F(theta)`` of every constraint is evaluated once,
        for all measurements, here.
    parameters
        ``(N, p)`` checked measurement parameters.
    decide
        The backend's checked answer to a batch of problems.
    verify
        Certificate verification mode.
    stats
        Counters updated by every test.
    """

    def __init__(
        self,
        family: FamilyTemplate,
        parameters: FloatArray,
        decide: Callable[[FloatArray], Decisions],
        verify: VerifyMode,
        stats: SearchStats,
    ) -> None:
        self.family = family
        self.theta = parameters
        self.decide = decide
        self.verify = verify
        self.stats = stats
        self.grams = [c.gram(parameters) for c in family.constraints]
        self.track_inside = all(c.kind == "ge" for c in family.constraints)

    def __call__(
        self, lo: FloatArray, hi: FloatArray, meas: IntArray
    ) -> tuple[BoolArray, BoolArray]:
        """Test measurement ``meas[k]`` against box ``[lo[k], hi[k]]``.

        Returns
        -------
        inconsistent, inside
            ``(K,)`` masks: some constraint is certified (verified) violated
            everywhere on the box; every constraint is an inequality proven
            (unverified) to hold everywhere on it.  Never both.
        """
        K = meas.size
        self.stats.tests += K
        inconsistent = np.zeros(K, dtype=bool)
        inside = np.full(K, self.track_inside)
        for constraint, F_all in zip(self.family.constraints, self.grams, strict=True):
            todo = np.flatnonzero(~inconsistent)
            if todo.size == 0:
                break
            P_u = normalise(F_all[meas[todo]], lo[todo], hi[todo])
            out_mask, sign, in_mask = sample_test(constraint.kind, sample_values(P_u), inside[todo])
            inside[todo[~in_mask]] = False
            self.stats.decided_by_samples += int(todo.size - out_mask.sum())
            out, into = np.flatnonzero(out_mask), np.flatnonzero(in_mask)
            if out.size + into.size == 0:
                continue
            # One call: the inconsistency problems s P_u first, then the inside problems P_u.
            problems = np.concatenate([P_u[out] * sign[out, None, None], P_u[into]])
            decisions = self.decide(problems)
            self.stats.solves += problems.shape[0]
            positive = decisions.status == Status.INCONSISTENT  # "p > 0 on the box, certified"
            proven_in = positive[out.size :]
            inside[todo[into[~proven_in]]] = False
            self.stats.proven_inside += int(proven_in.sum())
            self.stats.undecided += int(np.sum(decisions.status[: out.size] == Status.UNDECIDED))
            proposed = np.flatnonzero(positive[: out.size])
            if proposed.size == 0:
                continue
            rows = out[proposed]  # rows of todo
            pairs = todo[rows]
            verified = self._verified(
                constraint,
                meas[pairs],
                lo[pairs],
                hi[pairs],
                sign[rows],
                decisions.sigma[proposed],
                decisions.eps[proposed],
                P_u[rows],
            )
            inconsistent[pairs[verified]] = True
        return inconsistent, inside & ~inconsistent

    def indexed(
        self, lo: FloatArray, hi: FloatArray, box: IntArray, meas: IntArray
    ) -> tuple[BoolArray, BoolArray]:
        """:meth:`__call__` for measurement ``meas[k]`` and box ``box[k]`` of ``lo``, ``hi``."""
        return self(lo[box], hi[box], meas)

    def _verified(
        self,
        constraint: GramTemplate,
        meas: IntArray,
        lo: FloatArray,
        hi: FloatArray,
        sign: FloatArray,
        sigma: FloatArray,
        eps: FloatArray,
        P_u: FloatArray,
    ) -> BoolArray:
        """Which proposed certificates ``(sign, sigma, eps)`` hold; counts them."""
        # Untrusted multipliers (1e308, ...) may overflow; such certificates fail.
        with np.errstate(over="ignore", invalid="ignore"):
            verified = verify_batch(
                constraint, self.theta[meas], lo, hi, sign, sigma, eps, mode=self.verify, P_u=P_u
            )
        accepted = int(verified.sum())
        self.stats.certificates += accepted
        self.stats.certificates_rejected += verified.size - accepted
        self.stats.undecided += verified.size - accepted
        return verified
