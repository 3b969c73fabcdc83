"""The separable pair test as one compiled loop (the optional ``sosbox[fast]`` extra).

:func:`pair_loop` is :class:`~sosbox.engine.separable_test.SeparablePairTest`
written pair by pair: for each (box, measurement) pair it gathers the
measurement's arrowhead Gram entries, computes ``P_u = T^T F T``, decides
both signs by the closed form, and builds and verifies the certificate of an
``OUT`` candidate, constraint after constraint, a pair certified by one
skipping the others.  Every value is computed by the same IEEE operations,
in the same order, as the vectorised numpy path
(:mod:`sosbox.engine.separable_numpy`), and as the reference: sums run over
the coordinates in order, except the dot products (``P_nn``, the norm of
``M``, the last pivot), summed in two lanes (even and odd coordinates, then
the lanes), the order of numpy's ``einsum`` in the reference; nothing is
contracted into a fused multiply-add (numba compiles without
``fastmath``).  So the paths give the same bits and the same verdicts.
The plain Python function is the specification; numba compiles it when the
extra is installed and a process has done enough tests to pay for loading
it (:class:`KernelLoader`).

Verification (the ``"margin"`` proof of
:func:`~sosbox.core.certificate.verify_arrowhead`, per pair)
    The certificate of ``p = s f > 0`` is ``sigma_j >= 0``, ``eps > 0``
    with ``G = s P_u + diag(sigma, -eps - sum sigma)`` positive definite.
    The loop computes ``G`` (diagonal ``s P_jj + sigma_j``, last column
    ``s P_jn``, corner ``s P_nn - (eps + sum sigma)``) and ``M = |T|^T A
    |T|`` from the template's term magnitudes ``A`` and bounds the rounding
    of everything by::

        alpha = 2 (gamma(ops + 2n + 6) ||M||_F
                   + gamma(n + 2) (|eps| + sum |sigma|) + u max|diag G|
                   + gamma(n + 3) sum|diag G|)  +  2 eta_pair

    the bound of :func:`~sosbox.core.certificate._margin_of` (data,
    assembly, factorisation; ``gamma_k = k u / (1 - k u)``, Higham 2002):
    it holds for any order of the sums, so for this loop's.  ``eta_pair``
    is :func:`~sosbox.core.certificate.underflow_bound` for the pair alone
    (its box's largest ``|lo|``, ``|hi|``), with the term amplification
    ``A`` over all the search's parameters, which bounds the pair's own: the
    bound of a batch of one certificate, so each verdict depends on its pair
    only.  The pair is ``OUT`` only if the multipliers are finite,
    ``sigma >= 0``, ``eps > 0``, and the arrowhead Cholesky factorisation of
    ``G - alpha I`` has positive pivots ``G_jj - alpha`` and
    ``G_nn - alpha - sum_j G_jn^2 / (G_jj - alpha)``.

What the loop leaves to the reference path
    The closed form rescales problems whose largest coefficient lies outside
    ``[2^-256, 2^256]`` by a power of two, and the Frobenius norm of ``M``
    is recomputed on a rescaled matrix outside ``[2^-450, 2^450]``
    (:mod:`sosbox.core.closed_form`, :meth:`~sosbox.core.certificate.Arrowhead.frobenius`).
    The loop does neither: it stops at such a pair and returns
    :data:`NEEDS_REFERENCE`, and the caller tests the whole call by the
    reference implementation, so the verdicts never depend on which path
    ran.  Data of ordinary scale never gets there.
"""

from __future__ import annotations

import importlib
import importlib.util
import os
import tempfile
import threading
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from sosbox.core.box import FloatArray
from sosbox.errors import ConfigError

__all__ = [
    "DONE",
    "KERNEL_ENV",
    "LOAD_AFTER_TESTS",
    "NEEDS_REFERENCE",
    "KernelLoader",
    "cache_dir",
    "numba_available",
    "pair_loop",
]

#: :func:`pair_loop` tested every pair.
DONE = 0
#: :func:`pair_loop` met a pair of extreme scale: test the call by the reference path.
NEEDS_REFERENCE = 1

#: ``SOSBOX_PAIR_KERNEL``: ``auto`` (default), ``numpy`` (never load numba) or
#: ``numba`` (load it at the first test; an error if it is not installed).
KERNEL_ENV = "SOSBOX_PAIR_KERNEL"

#: Pair tests a process runs on the numpy path before it loads the compiled
#: loop (``auto``): loading costs about as much CPU as this many numpy tests
#: save once compiled (measured by ``benchmarks/bench_pair_test.py``), so a
#: process never pays more than about twice the better choice.
LOAD_AFTER_TESTS = 15_000_000

_SCALE_LO, _SCALE_HI = 2.0**-256, 2.0**256
_NORM_LO, _NORM_HI = 2.0**-450, 2.0**450
_U = 2.0**-53
_ETA = 2.0**-1074
#: Pairs whose Gram entries the loop gathers before testing them.
_BLOCK = 512

BoolArray = NDArray[np.bool_]
IntArray = NDArray[np.int64]


def pair_loop(
    lo: FloatArray,
    hi: FloatArray,
    box: IntArray,
    meas: IntArray,
    gram: FloatArray,
    magnitude: FloatArray,
    is_ge: BoolArray,
    g_data: FloatArray,
    template: FloatArray,
    track_inside: bool,
    out: BoolArray,
    inside: BoolArray,
    tallies: IntArray,
) -> int:
    """Test measurement ``meas[k]`` against box ``box[k]`` for every ``k``.

    Parameters
    ----------
    lo, hi
        ``(M, n)`` boxes.
    box
        ``(K,)`` box rows.
    meas
        ``(K,)`` measurement rows.
    gram, magnitude
        ``(C, N, 2n + 1)`` per constraint and measurement, the arrowhead
        entries of ``F(theta)`` and of its term magnitudes, as
        ``F_00 .. F_(n-1)(n-1), F_0n .. F_(n-1)n, F_nn`` (a measurement's
        entries are contiguous: one or two cache lines per constraint).
    is_ge
        ``(C,)`` the constraint is an inequality ``f >= 0`` (else ``f = 0``).
    g_data
        ``(C,)`` ``gamma(rounding_ops + 2n + 6)`` per constraint.
    template
        ``(C,)`` the underflow count's template term per constraint,
        ``rounding_ops * A + 2 m + 4`` (:func:`~sosbox.core.certificate.underflow_bound`).
    track_inside
        Every constraint is an inequality (inside proofs are tracked).
    out, inside
        ``(K,)`` outputs: certified (verified) inconsistent; proven inside.
    tallies
        ``(4,)`` outputs, added to: closed forms evaluated, inside proofs,
        certificates accepted, certificates rejected.

    Returns
    -------
    :data:`DONE`, or :data:`NEEDS_REFERENCE` (the outputs are then partial).
    """
    K = meas.shape[0]
    n = lo.shape[1]
    C = is_ge.shape[0]
    m = n + 1
    g_asm = (n + 2) * _U / (1.0 - (n + 2) * _U)
    g_fact = (m + 2) * _U / (1.0 - (m + 2) * _U)
    quarter_n = 4.0 * n
    c = np.empty(n)
    h = np.empty(n)
    pd = np.empty(n)
    pc = np.empty(n)
    sigma = np.empty(n)
    width = 2 * n + 1
    rows = np.empty((min(K, _BLOCK), C, width))
    mags = np.empty((min(K, _BLOCK), C, width))
    for start in range(0, K, _BLOCK):
        stop = min(start + _BLOCK, K)
        # The measurements' Gram entries first: independent loads the processor
        # overlaps (the entries of a large N live in main memory), then the pairs.
        for k in range(start, stop):
            j = meas[k]
            for q in range(C):
                for t in range(width):
                    rows[k - start, q, t] = gram[q, j, t]
                    mags[k - start, q, t] = magnitude[q, j, t]
        for k in range(start, stop):
            F = rows[k - start]
            A = mags[k - start]
            j = meas[k]
            r = box[k]
            reach = 0.0
            for i in range(n):
                c[i] = (lo[r, i] + hi[r, i]) * 0.5
                h[i] = (hi[r, i] - lo[r, i]) * 0.5
                reach = max(reach, abs(lo[r, i]), abs(hi[r, i]))
            side = 1.0 + n * reach
            is_out = False
            is_in = track_inside
            for q in range(C):
                # P_u = T^T F T (arrowhead), and whether its scale needs the reference path.
                even = 0.0
                odd = 0.0
                for i in range(n):
                    a = F[q, i]
                    b = F[q, n + i]
                    acb = a * c[i] + b
                    pd[i] = a * h[i] * h[i]
                    pc[i] = h[i] * acb
                    term = (acb + b) * c[i]
                    if i % 2 == 0:
                        even = term if i == 0 else even + term
                    else:
                        odd = term if i == 1 else odd + term
                corner = (even + odd if n > 1 else even) + F[q, 2 * n]
                peak = abs(corner)
                if not peak < _SCALE_HI:
                    return NEEDS_REFERENCE
                for i in range(n):
                    for v in (abs(pd[i]), abs(pc[i])):
                        if not v < _SCALE_HI:
                            return NEEDS_REFERENCE
                        peak = max(peak, v)
                if peak != 0.0 and not peak > _SCALE_LO:
                    return NEEDS_REFERENCE
                # Both signs by the closed form (separable_signs).
                low = 0.0
                high = 0.0
                for i in range(n):
                    a = pd[i]
                    b = 2.0 * pc[i]
                    abs_b = abs(b)
                    two_a = 2.0 * abs(a)
                    curved = abs_b < two_a
                    stationary = -(b * b) / (4.0 * (a if curved else 1.0))
                    lo_i = stationary if curved and a > 0.0 else a - abs_b
                    hi_i = stationary if curved and a < 0.0 else a + abs_b
                    low = lo_i if i == 0 else low + lo_i
                    high = hi_i if i == 0 else high + hi_i
                positive = corner + low > 0.0
                negative = corner + high < 0.0
                tallies[0] += 1
                if is_ge[q]:
                    if positive and is_in:
                        tallies[1] += 1
                    if not positive:
                        is_in = False
                    candidate = negative
                    s = -1.0
                else:
                    candidate = positive or negative
                    s = 1.0 if positive else -1.0
                if not candidate:
                    continue
                # The certificate (separable_certificates) of s P_u.
                minimum = 0.0
                for i in range(n):
                    a = s * pd[i]
                    b = 2.0 * (s * pc[i])
                    abs_b = abs(b)
                    interior = a > 0.0 and abs_b < 2.0 * a
                    cm = -(b * b) / (4.0 * a) if interior else a - abs_b
                    sigma[i] = 0.0 if interior else 0.5 * (abs_b - 2.0 * a)
                    minimum = cm if i == 0 else minimum + cm
                minimum = s * corner + minimum
                certified = minimum > 0.0
                slack = minimum if certified else 0.0
                eps = 0.25 * slack
                for i in range(n):
                    sigma[i] = sigma[i] + slack / quarter_n if certified else 0.0
                # M = |T|^T A |T| and its Frobenius norm.
                d_even = 0.0
                d_odd = 0.0
                c_even = 0.0
                c_odd = 0.0
                t_even = 0.0
                t_odd = 0.0
                for i in range(n):
                    a = A[q, i]
                    b = A[q, n + i]
                    ac = abs(c[i])
                    ah = abs(h[i])
                    acb = a * ac + b
                    md = a * ah * ah
                    mc = ah * acb
                    term = (acb + b) * ac
                    if i % 2 == 0:
                        d_even = md * md if i == 0 else d_even + md * md
                        c_even = mc * mc if i == 0 else c_even + mc * mc
                        t_even = term if i == 0 else t_even + term
                    else:
                        d_odd = md * md if i == 1 else d_odd + md * md
                        c_odd = mc * mc if i == 1 else c_odd + mc * mc
                        t_odd = term if i == 1 else t_odd + term
                d_sq = d_even + d_odd if n > 1 else d_even
                c_sq = c_even + c_odd if n > 1 else c_even
                m_corner = (t_even + t_odd if n > 1 else t_even) + A[q, 2 * n]
                m_norm = np.sqrt(d_sq + 2.0 * c_sq + m_corner * m_corner)
                if not (m_norm > _NORM_LO and m_norm < _NORM_HI):
                    return NEEDS_REFERENCE
                # G, the margin alpha and the shifted arrowhead Cholesky (verify_arrowhead).
                well_formed = np.isfinite(eps) and eps > 0.0
                sum_sigma = 0.0
                sum_abs_sigma = 0.0
                peak_diag = 0.0
                sum_diag = 0.0
                for i in range(n):
                    well_formed = well_formed and np.isfinite(sigma[i]) and sigma[i] >= 0.0
                    sum_sigma = sigma[i] if i == 0 else sum_sigma + sigma[i]
                    sum_abs_sigma = abs(sigma[i]) if i == 0 else sum_abs_sigma + abs(sigma[i])
                    gd = s * pd[i] + sigma[i]
                    pd[i] = gd
                    ad = abs(gd)
                    peak_diag = ad if i == 0 else max(peak_diag, ad)
                    sum_diag = ad if i == 0 else sum_diag + ad
                g_corner = s * corner - (eps + sum_sigma)
                ad = abs(g_corner)
                peak_diag = max(peak_diag, ad)
                sum_diag = sum_diag + ad
                data = g_data[q] * m_norm
                assembly = g_asm * (abs(eps) + sum_abs_sigma) + _U * peak_diag
                factorisation = g_fact * sum_diag
                alpha = 2.0 * (data + assembly + factorisation)
                units = m * (side * side * template[q] + m + 1) + 4 * m * (m + 2)
                if not np.isfinite(units):
                    return NEEDS_REFERENCE
                alpha = alpha + 2.0 * (np.ceil(units * (1.0 + 1e-6)) * _ETA)
                pivots = True
                even = 0.0
                odd = 0.0
                for i in range(n):
                    d = pd[i] - alpha
                    if not d > 0.0:
                        pivots = False
                        d = 1.0
                    row = (s * pc[i]) / np.sqrt(d)
                    if i % 2 == 0:
                        even = row * row if i == 0 else even + row * row
                    else:
                        odd = row * row if i == 1 else odd + row * row
                squares = even + odd if n > 1 else even
                pivots = pivots and (g_corner - alpha) - squares > 0.0
                if well_formed and pivots:
                    tallies[2] += 1
                    is_out = True
                    break
                tallies[3] += 1
            out[k] = is_out
            inside[k] = is_in and not is_out
    return DONE


def numba_available() -> bool:
    """Whether numba can be imported (without importing it)."""
    return importlib.util.find_spec("numba") is not None


def cache_dir() -> Path | None:
    """Where numba keeps the compiled loop: a writable directory outside the source tree.

    ``NUMBA_CACHE_DIR`` when set (numba's own setting), else
    ``$XDG_CACHE_HOME/sosbox/numba`` (``~/.cache`` by default), else a
    directory in the system's temporary directory; None when none is
    writable (the loop is then compiled in memory, once per process).
    """
    env = os.environ.get("NUMBA_CACHE_DIR")
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    candidates = [Path(env)] if env else []
    candidates += [
        Path(base) / "sosbox" / "numba",
        Path(tempfile.gettempdir()) / f"sosbox-numba-{os.getuid() if hasattr(os, 'getuid') else 0}",
    ]
    for path in candidates:
        if _writable(path):
            return path
    return None


def _writable(path: Path) -> bool:
    try:
        path.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=path):
            pass
    except OSError:
        return False
    return True


def _compile() -> Callable[..., int]:
    """:func:`pair_loop` compiled by numba, cached in :func:`cache_dir`."""
    numba: Any = importlib.import_module("numba")
    config: Any = importlib.import_module("numba.core.config")
    where = cache_dir()
    previous = config.CACHE_DIR
    try:
        # The cache locator is chosen when the dispatcher is created: numba's
        # user-provided directory, set for this function only.
        if where is not None:
            config.CACHE_DIR = str(where)
        compiled: Callable[..., int] = numba.njit(cache=where is not None, nogil=True)(pair_loop)
    finally:
        config.CACHE_DIR = previous
    _warm_up(compiled)
    return compiled


def _warm_up(kernel: Callable[..., int]) -> None:
    """Call ``kernel`` on no pairs: numba types, compiles or loads it at the first call."""
    empty, none = np.zeros((0, 1)), np.zeros(0, dtype=np.int64)
    kernel(
        empty, empty, none, none, np.zeros((1, 0, 3)), np.zeros((1, 0, 3)),
        np.zeros(1, dtype=bool), np.zeros(1), np.zeros(1), True,
        np.zeros(0, dtype=bool), np.zeros(0, dtype=bool), np.zeros(4, dtype=np.int64),
    )  # fmt: skip


class KernelLoader:
    """When to load the compiled loop: ``auto``, ``numpy`` or ``numba`` (:data:`KERNEL_ENV`).

    ``auto`` loads it once this process has run :data:`LOAD_AFTER_TESTS`
    pair tests on the numpy path, if numba is installed; numba is never
    imported before.  One loader serves the whole process.
    """

    def __init__(self, after: int = LOAD_AFTER_TESTS) -> None:
        self.after = after
        self.tests = 0
        self._kernel: Callable[..., int] | None = None
        self._failed = False
        self._lock = threading.Lock()

    @staticmethod
    def mode() -> str:
        """The mode :data:`KERNEL_ENV` asks for (``auto`` unless set)."""
        value = os.environ.get(KERNEL_ENV, "auto").strip().lower() or "auto"
        if value not in ("auto", "numpy", "numba"):
            raise ConfigError(f"{KERNEL_ENV} must be auto, numpy or numba, got {value!r}")
        return value

    def kernel(self, tests: int, mode: str | None = None) -> Callable[..., int] | None:
        """The compiled loop for a call of ``tests`` pairs, or None for the numpy path."""
        mode = self.mode() if mode is None else mode
        if mode == "numpy":
            return None
        if self._kernel is not None:
            return self._kernel
        if self._failed:
            return None
        if mode == "auto":
            self.tests += tests
            if self.tests < self.after or not numba_available():
                return None
            try:
                return self.load()
            except ConfigError:  # numba there but unusable: the numpy path, same verdicts
                self._failed = True
                return None
        return self.load()

    def load(self) -> Callable[..., int]:
        """Compile (or load from the cache) the loop now.

        Raises :class:`~sosbox.errors.ConfigError` when numba is missing or
        cannot compile it.
        """
        with self._lock:
            if self._kernel is None:
                try:
                    self._kernel = _compile()
                except ImportError as err:
                    raise ConfigError(
                        f"{KERNEL_ENV}=numba needs the fast extra "
                        f"(pip install 'sosbox[fast]'): {err}"
                    ) from err
                except Exception as err:  # numba's own errors have no common base
                    raise ConfigError(f"numba could not compile the pair test: {err}") from err
        return self._kernel


#: The process's loader.
LOADER = KernelLoader()
