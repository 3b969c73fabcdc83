"""Batched interior-point decisions of tiny LMIs, vectorised over the batch in numpy.

Formulation
-----------
For a box-normalised Gram matrix ``P`` (``m = n + 1``, ``E = e_m e_m^T``,
``F_j = e_j e_j^T - E``, ``D(sigma) = sum_j sigma_j F_j = diag(sigma, -sum(sigma))``)
the backend works on the LMI of :mod:`sosbox.backends.lmi`::

    (primal)  t* = max t   s.t.  S(sigma, t) = P + D(sigma) - t I >= 0,  sigma >= 0.

``t* > 0`` iff a certificate exists; a strictly feasible point with ``t > 0``
gives the certificate ``(sigma, eps = t / 2)``: ``G = P + diag(sigma, -eps -
sum(sigma)) = S + t I - (t/2) E >= (t/2) I``.  Every problem is first scaled
by ``s = max |P_ij|`` (answers are scaled back).

Dual
----
The Lagrange dual is::

    (dual)    min <Z, P>   s.t.  Z >= 0,  trace(Z) = 1,  Z_jj - Z_mm <= 0  (j = 1..n),

since for every primal-feasible ``(sigma, t)`` and dual-feasible ``Z``,
``0 <= <Z, S> = <Z, P> + sum_j sigma_j (Z_jj - Z_mm) - t`` gives ``t <= <Z, P>``.
A dual-feasible ``Z`` with ``<Z, P> < 0`` therefore proves that no certificate
exists (``NO_CERTIFICATE``).  A point ``u`` of the box with ``p(u) < 0`` is such
a witness: ``Z = v v^T / |v|^2`` with ``v = (u, 1)``.

Method
------
1. *Closed-form warm start*, one numpy pass over the batch: the separable
   closed form of :mod:`sosbox.backends.separable` applied to the diagonal of
   ``P`` (cross terms ignored) proposes multipliers and a minimiser ``u``.  The
   multipliers are tested as a certificate, ``p(u)`` as a dual witness.  For a
   separable ``P`` this is exact, so only ties reach step 2.
2. *Log-barrier path following* on what is left: Newton steps on
   ``f_mu(sigma, t) = -t / mu - log det S - sum_j log sigma_j`` from a strictly
   feasible start (Gershgorin), with a backtracking line search over the steps
   1, 1/2, 1/4 (strict feasibility by Cholesky, Armijo decrease) that falls back
   to the damped step ``1 / (1 + lambda)`` (always feasible and decreasing, as
   ``f_mu`` is self-concordant); ``mu`` is divided by 10 whenever the Newton
   decrement ``lambda`` is below 1.  The ``(n+1) x (n+1)`` Newton systems, the
   Cholesky factorisations and the inverses of ``S`` are written out entry by
   entry on ``(m, m, K)`` arrays, so every numpy call works on all active
   problems at once.  Dual estimates, each repaired into an exactly
   dual-feasible matrix by adding ``max(0, max_j (Z_jj - Z_mm)) E`` and
   renormalising: the central-path ``Z = mu S^{-1}`` and the Newton-corrected
   ``Z = mu (W - W dS W)`` (``W = S^{-1}``, ``dS`` the change of ``S`` along the
   Newton step; it has trace 1 and is positive semidefinite iff ``S - dS`` is,
   which a Cholesky test checks).

Stopping rules (per problem, the batch shrinks to the unsettled ones)
--------------------------------------------------------------------
* ``INCONSISTENT`` as soon as ``t >= certify_threshold`` and
  ``G - (certify_threshold / 2) I`` passes a Cholesky test, i.e. the certificate
  is checked with a margin before it is claimed (the engine verifies again);
* ``NO_CERTIFICATE`` as soon as a repaired dual witness has
  ``<Z, P> <= -dual_threshold`` (scaled), far above rounding errors;
* ``UNDECIDED`` after ``max_iter`` Newton steps, when ``mu`` drops below
  ``1e-13`` without a decision (a tie), or on a numerical failure.
  Undecided problems are sent to the optional ``fallback`` backend, whose
  answer is checked like any backend's (a malformed answer or an exception
  becomes a ``BackendError`` naming it).

Batches larger than ``chunk_size`` are processed in chunks; every operation is
element-wise per problem, so the answers do not depend on the chunking.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
from numpy.typing import NDArray

from sosbox.backends.base import (
    Backend,
    BackendBase,
    BackendResolver,
    backend_failure,
    backend_label,
    backend_name,
    fallback_factory,
    own_solver_errors,
)
from sosbox.backends.batched_linalg import (
    add_d,
    certificate_ok,
    cholesky,
    cholesky_solve,
    inverse_from_cholesky,
)
from sosbox.backends.options import OptionSpec, validate_options
from sosbox.core.box import FloatArray
from sosbox.core.decisions import Decisions, Status, checked_decisions
from sosbox.core.template import FamilyTemplate
from sosbox.errors import BackendError

__all__ = ["OPTIONS", "BatchedBackend", "make_batched", "with_fallback"]

BoolArray = NDArray[np.bool_]
IntArray = NDArray[np.int64]

#: The options of ``batched`` (``auto`` takes the same, with another ``fallback`` default).
OPTIONS = (
    OptionSpec("max_iter", int, 60, "Newton steps per problem before it is left undecided", 0),
    OptionSpec("chunk_size", int, 50_000, "problems processed together (bounds the memory)", 1),
    OptionSpec(
        "certify_threshold", float, 1e-8, "scaled optimum needed to claim a certificate", 0, True
    ),
    OptionSpec(
        "dual_threshold", float, 1e-10, "scaled dual value needed to claim none exists", 0, True
    ),
    OptionSpec(
        "fallback",
        str,
        None,
        "registered backend for the undecided problems (not auto or batched); none: no fallback",
    ),
    OptionSpec("fallback_options", Mapping, None, "options passed to the fallback's factory"),
)
_DEFAULTS: dict[str, Any] = {o.name: o.default for o in OPTIONS}
_MU_FACTOR = 0.1
_MU_MIN = 1e-13
_CENTRED = 1.0
_STEPS = (1.0, 0.5, 0.25)
_ARMIJO = 0.01
_SIGMA_START = 0.1
_LAMBDA_SAFETY = 0.9
_PSD_MARGIN = 1e-13


# --------------------------------------------------------------------------
# The two stages on scaled problems Q (m, m, K) with |Q_ij| <= 1.


class _Outcome:
    """Per-problem answers of one chunk in scaled units (sigma as (n, K))."""

    def __init__(self, n: int, K: int) -> None:
        self.status = np.full(K, int(Status.UNDECIDED), dtype=np.int8)
        self.sigma = np.zeros((n, K))
        self.eps = np.zeros(K)


def _warm_start(
    Q: FloatArray, threshold: float, dual_threshold: float, out: _Outcome
) -> tuple[IntArray, FloatArray]:
    """Closed-form stage; returns the unsettled problems and their multiplier guesses."""
    m, _, K = Q.shape
    n = m - 1
    idx = np.arange(n)
    a = Q[idx, idx]
    b = 2.0 * Q[idx, n]
    abs_b = np.abs(b)
    interior = (a > 0.0) & (abs_b < 2.0 * a)
    safe_a = np.where(interior, a, 1.0)
    coord_min = np.where(interior, -(b * b) / (4.0 * safe_a), a - abs_b)
    sigma_cf = np.where(interior, 0.0, 0.5 * (abs_b - 2.0 * a))
    u = np.where(interior, -b / (2.0 * safe_a), np.where(b > 0.0, -1.0, 1.0))
    minimum = Q[n, n] + coord_min.sum(axis=0)

    slack = np.maximum(minimum, 0.0)
    sigma = sigma_cf + slack / (4.0 * n)
    eps = 0.25 * slack
    primal = (eps >= 0.5 * threshold) & certificate_ok(Q, sigma, eps, 0.5 * threshold)

    v = np.concatenate([u, np.ones((1, K))], axis=0)
    value = np.einsum("iK,ijK,jK->K", v, Q, v) / np.square(v).sum(axis=0)
    dual = ~primal & (value <= -dual_threshold)

    out.status[primal] = Status.INCONSISTENT
    out.sigma[:, primal] = sigma[:, primal]
    out.eps[primal] = eps[primal]
    out.status[dual] = Status.NO_CERTIFICATE
    todo = np.flatnonzero(~(primal | dual))
    return todo, sigma_cf[:, todo]


def _dual_value(Z: FloatArray, Q: FloatArray, check_psd: bool = True) -> FloatArray:
    """``<Z', Q>`` for the dual-feasible repair ``Z'`` of a PSD ``Z``; +inf where not PSD.

    ``Z' = (Z + delta E) / (trace(Z) + delta)`` with ``delta = max(0, max_j (Z_jj -
    Z_mm))`` satisfies every dual constraint; positive semidefiniteness of ``Z``
    itself is checked by a Cholesky test with a relative margin (skipped for
    ``W = V^T V`` with ``V = L^{-1}``, positive semidefinite by construction up
    to rounding errors far below ``dual_threshold``).
    """
    m = Z.shape[0]
    n = m - 1
    idx = np.arange(n)
    trace = np.trace(Z)
    psd = np.ones(trace.shape[0], dtype=bool)
    if check_psd:
        _, psd = cholesky(Z - (_PSD_MARGIN * np.abs(trace)) * np.eye(m)[:, :, None])
    repair = np.maximum((Z[idx, idx] - Z[n, n]).max(axis=0), 0.0)
    with np.errstate(invalid="ignore", divide="ignore"):
        value = ((Z * Q).sum(axis=(0, 1)) + repair * Q[n, n]) / (trace + repair)
    return np.asarray(np.where(psd & (trace > 0.0), value, np.inf), dtype=np.float64)


def _barrier(
    Q: FloatArray,
    sigma_guess: FloatArray,
    rows: IntArray,
    max_iter: int,
    threshold: float,
    dual_threshold: float,
    out: _Outcome,
) -> None:
    """Log-barrier path following on the problems ``rows`` of the chunk (``Q`` already taken)."""
    m = Q.shape[0]
    n = m - 1
    idx = np.arange(n)
    diag = np.arange(m)
    sigma = sigma_guess + _SIGMA_START
    # A strictly feasible start: Gershgorin's bound puts lambda_min(S) >= 1.
    S0 = add_d(Q, sigma, np.zeros(Q.shape[-1]))
    radius = np.abs(S0).sum(axis=1) - np.abs(S0[diag, diag])
    t = (S0[diag, diag] - radius).min(axis=0) - 1.0
    mu: FloatArray | None = None
    for it in range(max_iter + 1):
        L, ok = cholesky(add_d(Q, sigma, t))
        W = inverse_from_cholesky(L)
        trace_w = np.trace(W)
        if mu is None:
            mu = 1.0 / trace_w
        settled = ~ok | ~np.isfinite(trace_w) | (mu < _MU_MIN)
        # Primal: lambda_min(P + D(sigma)) >= t + lambda_min(S) >= t + 1 / trace(W).
        t_cert = t + _LAMBDA_SAFETY / trace_w
        cand = np.flatnonzero(~settled & (t_cert >= threshold))
        if cand.size:
            eps = 0.5 * t_cert[cand]
            good = certificate_ok(Q[:, :, cand], sigma[:, cand], eps, 0.5 * threshold)
            hit = cand[good]
            out.status[rows[hit]] = Status.INCONSISTENT
            out.sigma[:, rows[hit]] = sigma[:, hit]
            out.eps[rows[hit]] = eps[good]
            settled[hit] = True
        # Newton step on f_mu = -t/mu - log det S - sum log sigma.
        R = np.square(W)
        r_last = R[idx, n]
        H = np.empty((m, m, Q.shape[-1]))
        H[:n, :n] = R[:n, :n] - r_last[:, None] - r_last[None, :] + R[n, n]
        H[idx, idx] += 1.0 / np.square(sigma)
        rowsum = R.sum(axis=1)
        H[idx, n] = rowsum[n] - rowsum[:n]
        H[n, idx] = H[idx, n]
        H[n, n] = R.sum(axis=(0, 1))
        g = np.empty((m, Q.shape[-1]))
        g[:n] = W[n, n] - W[idx, idx] - 1.0 / sigma
        g[n] = trace_w - 1.0 / mu
        LH, ok_h = cholesky(H)
        step, y = cholesky_solve(LH, g)
        lam = np.sqrt(np.square(y).sum(axis=0))
        ok_h &= np.isfinite(lam)
        # Dual: the Newton-corrected estimate mu (W - W dS W), dS = S(x + dx) - S(x),
        # is dual feasible iff the reverse point x - dx is primal feasible; the
        # central-path estimate mu W is the fallback.
        dS = np.empty((m, Q.shape[-1]))
        dS[:n] = step[n] - step[:n]
        dS[n] = step[:n].sum(axis=0) + step[n]  # dx = -step
        Z_newton = W - ((W * dS[None])[:, :, None] * W[None]).sum(axis=1)
        value = np.minimum(_dual_value(Z_newton, Q), _dual_value(W, Q, check_psd=False))
        dual = ~settled & ok & (value <= -dual_threshold)
        out.status[rows[dual]] = Status.NO_CERTIFICATE
        settled |= dual
        if it == max_iter or settled.all():
            return
        settled |= ~ok_h
        if settled.any():
            keep = np.flatnonzero(~settled)
            Q, sigma, t, mu, rows = Q[:, :, keep], sigma[:, keep], t[keep], mu[keep], rows[keep]
            L, step, lam = L[:, :, keep], step[:, keep], lam[keep]
            if not keep.size:
                return
        alpha = _line_search(Q, sigma, t, mu, L, step, lam)
        sigma = sigma - alpha * step[:n]
        t = t - alpha * step[n]
        mu = np.where(lam < _CENTRED, mu * _MU_FACTOR, mu)


def _barrier_value(t: FloatArray, sigma: FloatArray, mu: FloatArray, L: FloatArray) -> FloatArray:
    """``f_mu = -t / mu - log det S - sum_j log sigma_j`` from the Cholesky factor of ``S``."""
    m = L.shape[0]
    diag = L[np.arange(m), np.arange(m)]
    return np.asarray(
        -t / mu - 2.0 * np.log(diag).sum(axis=0) - np.log(sigma).sum(axis=0), dtype=np.float64
    )


def _line_search(
    Q: FloatArray,
    sigma: FloatArray,
    t: FloatArray,
    mu: FloatArray,
    L: FloatArray,
    step: FloatArray,
    lam: FloatArray,
) -> FloatArray:
    """Largest of ``_STEPS`` keeping ``S`` and ``sigma`` strictly feasible with Armijo decrease.

    Falls back to the damped step ``1 / (1 + lambda)``, which is always feasible
    and decreasing for a self-concordant function.
    """
    n = sigma.shape[0]
    f0 = _barrier_value(t, sigma, mu, L)
    alpha = 1.0 / (1.0 + lam)
    pending = np.ones(t.shape[0], dtype=bool)
    for a in _STEPS:
        trial_sigma = sigma - a * step[:n]
        trial_t = t - a * step[n]
        positive = (trial_sigma > 0.0).all(axis=0)
        safe_sigma = np.where(positive, trial_sigma, 1.0)
        L_a, ok = cholesky(add_d(Q, safe_sigma, trial_t))
        ok &= positive
        with np.errstate(invalid="ignore", divide="ignore"):
            f_a = _barrier_value(trial_t, safe_sigma, mu, L_a)
        accept = pending & ok & (f_a <= f0 - _ARMIJO * a * np.square(lam))
        alpha = np.where(accept, a, alpha)
        pending &= ~accept
        if not pending.any():
            break
    return np.asarray(np.where(pending, 1.0 / (1.0 + lam), alpha), dtype=np.float64)


# --------------------------------------------------------------------------


class BatchedBackend(BackendBase):
    """Decides whole batches of tiny LMIs at once; see the module docstring.

    Parameters
    ----------
    n
        Number of unknowns (problems are ``(K, n+1, n+1)``).
    max_iter
        Newton steps per problem before it is left undecided.
    chunk_size
        Problems processed together (bounds the memory).
    certify_threshold
        Scaled optimum ``t`` (and twice the checked margin of ``G``) needed to
        claim a certificate.
    dual_threshold
        Scaled dual value ``-<Z, P>`` needed to claim that none exists.
    fallback
        Optional backend that receives the undecided problems.
    """

    name = "batched"

    def __init__(
        self,
        n: int,
        max_iter: int = _DEFAULTS["max_iter"],
        chunk_size: int = _DEFAULTS["chunk_size"],
        certify_threshold: float = _DEFAULTS["certify_threshold"],
        dual_threshold: float = _DEFAULTS["dual_threshold"],
        fallback: Backend | None = None,
    ) -> None:
        self.n = n
        self.max_iter = max_iter
        self.chunk_size = chunk_size
        self.certify_threshold = certify_threshold
        self.dual_threshold = dual_threshold
        self.fallback = fallback
        #: Problems sent to the fallback, and those it decided, left undecided or
        #: failed on (its call raised or returned a malformed answer), over the lifetime.
        self.fallback_calls = 0
        self.fallback_decided = 0
        self.fallback_undecided = 0
        self.fallback_failed = 0

    def decide(self, problems: FloatArray) -> Decisions:
        """See :class:`~sosbox.backends.base.Backend`."""
        problems = np.asarray(problems, dtype=np.float64)
        K = problems.shape[0]
        out = Decisions.empty(K, self.n)
        for start in range(0, K, self.chunk_size):
            stop = min(start + self.chunk_size, K)
            self._decide_chunk(problems[start:stop], out, start)
        if self.fallback is not None:
            undecided = np.flatnonzero(out.status == Status.UNDECIDED)
            if undecided.size:
                self.fallback_calls += int(undecided.size)
                extra = self._ask_fallback(self.fallback, problems[undecided])
                out.status[undecided] = extra.status
                out.sigma[undecided] = extra.sigma
                out.eps[undecided] = extra.eps
        return out

    def _ask_fallback(self, fallback: Backend, problems: FloatArray) -> Decisions:
        """The fallback's checked answer; a failure is a BackendError naming it."""
        who = f"backend 'batched': fallback {backend_label(fallback)}"
        try:
            answer = fallback.decide(problems)
            checked = checked_decisions(answer, problems.shape[0], self.n, who)
        except Exception as exc:
            self.fallback_failed += problems.shape[0]
            raise backend_failure(who, exc) from exc
        undecided = int(np.count_nonzero(checked.status == Status.UNDECIDED))
        self.fallback_undecided += undecided
        self.fallback_decided += problems.shape[0] - undecided
        return checked

    def describe_run(self) -> dict[str, Any]:
        """Who decided (``batched`` or ``batched+FALLBACK``) and the fallback's counts."""
        if self.fallback is None:
            return {"chosen": self.name}
        return {
            "chosen": f"{self.name}+{backend_name(self.fallback)}",
            "fallback_problems": self.fallback_calls,
            "fallback_decided": self.fallback_decided,
            "fallback_undecided": self.fallback_undecided,
            "fallback_failed": self.fallback_failed,
            "fallback_solver_errors": own_solver_errors(self.fallback),
        }

    def _decide_chunk(self, P: FloatArray, out: Decisions, offset: int) -> None:
        K = P.shape[0]
        scale = np.abs(P).reshape(K, -1).max(axis=1)
        finite = np.isfinite(scale)
        zero = finite & (scale == 0.0)
        usable = np.flatnonzero(finite & (scale > 0.0))
        # p = 0 is not positive anywhere: exactly no certificate.
        out.status[offset + np.flatnonzero(zero)] = Status.NO_CERTIFICATE
        if usable.size == 0:
            return
        s = scale[usable]
        Q = P[usable].transpose(1, 2, 0) / s
        Q = 0.5 * (Q + Q.transpose(1, 0, 2))
        res = _Outcome(self.n, usable.size)
        with np.errstate(all="ignore"):  # non-finite values fail the Cholesky tests
            self._stages(Q, res)
        rows = offset + usable
        out.status[rows] = res.status
        claimed = res.status == Status.INCONSISTENT
        out.sigma[rows] = np.where(claimed[:, None], res.sigma.T * s[:, None], 0.0)
        out.eps[rows] = np.where(claimed, res.eps * s, 0.0)

    def _stages(self, Q: FloatArray, res: _Outcome) -> None:
        todo, sigma_cf = _warm_start(Q, self.certify_threshold, self.dual_threshold, res)
        if todo.size and self.max_iter > 0:
            _barrier(
                np.ascontiguousarray(Q[:, :, todo]),
                sigma_cf,
                todo,
                self.max_iter,
                self.certify_threshold,
                self.dual_threshold,
                res,
            )


def make_batched(
    family: FamilyTemplate, options: Mapping[str, Any], resolve: BackendResolver | None = None
) -> BatchedBackend:
    """Factory of the ``batched`` backend.

    Options: see :data:`OPTIONS`; ``fallback`` names a registered backend for
    the undecided problems, built by ``resolve`` (the search's registry) with
    ``fallback_options`` (:func:`~sosbox.backends.base.fallback_factory`).
    """
    values, _ = validate_options("batched", OPTIONS, options)
    return with_fallback("batched", family, values, resolve)


def with_fallback(
    who: str, family: FamilyTemplate, values: Mapping[str, Any], resolve: BackendResolver | None
) -> BatchedBackend:
    """A :class:`BatchedBackend` from validated ``values``, its fallback built by ``resolve``."""
    fallback: Backend | None = None
    name = values["fallback"]
    factory = fallback_factory(f"backend {who!r}", name, resolve)
    if factory is not None:
        fallback = factory(family, values["fallback_options"] or {})
        if not callable(getattr(fallback, "decide", None)):
            raise BackendError(
                f"backend {who!r}: fallback {name!r} built "
                f"{type(fallback).__name__!r}, which has no decide() method"
            )
    return BatchedBackend(
        family.dim,
        max_iter=values["max_iter"],
        chunk_size=values["chunk_size"],
        certify_threshold=values["certify_threshold"],
        dual_threshold=values["dual_threshold"],
        fallback=fallback,
    )
