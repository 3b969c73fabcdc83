"""The separable pair test vectorised over chunks of pairs: numpy, no large temporaries.

The same computation as :func:`~sosbox.engine.separable_kernel.pair_loop`
(whose docstring states the math and the verification margin), one chunk of
:data:`CHUNK` pairs at a time: the arrays of a chunk (about 20 of ``CHUNK x
n`` doubles) stay in the processor's cache, and no temporary is large
enough to be mapped and zeroed by the system, which is what the earlier
implementation (whole-batch arrays of up to 65 536 pairs) spent most of its
time on.  Every value is computed by the same IEEE operations in the same
order as the loop (sums in order, dot products in two lanes: see the
loop's docstring), so the two paths agree bit for bit.

A chunk holding a pair of extreme scale (see the loop's docstring) makes
the whole call return :data:`~sosbox.engine.separable_kernel.NEEDS_REFERENCE`.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from sosbox.core.box import FloatArray
from sosbox.core.certificate import UNIT_ROUNDOFF, gamma
from sosbox.engine.separable_kernel import DONE, NEEDS_REFERENCE

__all__ = ["CHUNK", "pair_chunks"]

#: Pairs per chunk: 16 384 pairs of a 3D family are 384 kB per ``(n, L)`` array.
CHUNK = 16384

_SCALE_LO, _SCALE_HI = 2.0**-256, 2.0**256
_NORM_LO, _NORM_HI = 2.0**-450, 2.0**450
_ETA = 2.0**-1074

BoolArray = NDArray[np.bool_]
IntArray = NDArray[np.int64]


def _rowsum(x: FloatArray) -> FloatArray:
    """``x[0] + x[1] + ...`` in that order, for coordinate-major ``(n, L)`` arrays."""
    s: FloatArray = x[0] + x[1] if x.shape[0] > 1 else x[0].copy()
    for i in range(2, x.shape[0]):
        s += x[i]
    return s


def _lanes(x: FloatArray) -> FloatArray:
    """``(x[0] + x[2] + ...) + (x[1] + x[3] + ...)``: the dot products' order (two lanes).

    This is the order in which numpy's ``einsum`` sums a short product (the
    reference path's dot products), kept by both fast paths.
    """
    even: FloatArray = x[0].copy()
    for i in range(2, x.shape[0], 2):
        even += x[i]
    if x.shape[0] == 1:
        return even
    odd: FloatArray = x[1].copy()
    for i in range(3, x.shape[0], 2):
        odd += x[i]
    even += odd
    return even


def _scale_ok(pd: FloatArray, pc: FloatArray, corner: FloatArray) -> bool:
    """Every problem's largest coefficient is zero or in ``(2^-256, 2^256)`` (no rescaling)."""
    if corner.size == 0:
        return True
    top = max(
        float(pd.max()), -float(pd.min()), float(pc.max()), -float(pc.min()),
        float(corner.max()), -float(corner.min()),
    )  # fmt: skip
    if not top < _SCALE_HI:  # also NaN
        return False
    abs_corner = np.abs(corner)
    if float(abs_corner.min()) > _SCALE_LO:
        return True
    peak = np.maximum(abs_corner, np.maximum(np.abs(pd), np.abs(pc)).max(axis=0))
    return bool(np.all((peak == 0.0) | (peak > _SCALE_LO)))


class _Workspace:
    """Flat buffers reused by every chunk: ``(rows, L)`` views for any ``L <= CHUNK``."""

    def __init__(self, n: int, size: int) -> None:
        self.n = n
        self.size = size
        self.floats = [np.empty((2 * n + 1) * size) for _ in range(8)]
        self.flags = [np.empty(n * size, dtype=bool) for _ in range(2)]
        self.vectors = [np.empty(size) for _ in range(3)]

    def float(self, k: int, rows: int, length: int) -> FloatArray:
        """Buffer ``k`` as a contiguous ``(rows, length)`` array."""
        return self.floats[k][: rows * length].reshape(rows, length)

    def flag(self, k: int, length: int) -> BoolArray:
        """Boolean buffer ``k`` as a contiguous ``(n, length)`` array."""
        return self.flags[k][: self.n * length].reshape(self.n, length)

    def vector(self, k: int, length: int) -> FloatArray:
        """Vector buffer ``k`` of ``length`` entries."""
        return self.vectors[k][:length]


def pair_chunks(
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
    """:func:`~sosbox.engine.separable_kernel.pair_loop`, vectorised; the same arguments.

    Constraint by constraint: the closed form over the pairs not yet
    ``OUT``, chunk by chunk, then the verification of all its candidates.
    """
    n = lo.shape[1]
    # Coordinate-major: every per-coordinate array is (n, L), each row contiguous.
    lo_t, hi_t = np.ascontiguousarray(lo.T), np.ascontiguousarray(hi.T)
    centre_of = (lo_t + hi_t) * 0.5
    half_of = (hi_t - lo_t) * 0.5
    side_of = 1.0 + n * np.maximum(np.abs(lo), np.abs(hi)).max(axis=1)
    work = _Workspace(n, min(CHUNK, meas.size))
    out[:] = False
    inside[:] = track_inside
    for q in range(is_ge.shape[0]):
        todo = np.flatnonzero(~out) if q else None
        total = meas.size if todo is None else todo.size
        if total == 0:
            break
        parts: list[tuple[FloatArray, FloatArray, FloatArray, FloatArray, IntArray]] = []
        for start in range(0, total, CHUNK):
            stop = min(start + CHUNK, total)
            rows = np.arange(start, stop) if todo is None else todo[start:stop]
            boxes = box[rows]
            c = np.take(centre_of, boxes, axis=1, out=work.float(5, n, rows.size), mode="clip")
            h = np.take(half_of, boxes, axis=1, out=work.float(6, n, rows.size), mode="clip")
            found = _closed_form(
                work, c, h, meas[rows], gram[q], bool(is_ge[q]), inside, rows, tallies
            )
            if found is None:
                return NEEDS_REFERENCE
            picked, sign, pd, pc, corner = found
            tallies[0] += rows.size
            if picked.size:
                parts.append((sign, pd, pc, corner, rows[picked]))
        if not parts:
            continue
        s = _joined([p[0] for p in parts])
        pd = _joined([p[1] for p in parts])
        pc = _joined([p[2] for p in parts])
        corner = _joined([p[3] for p in parts])
        pairs = np.concatenate([p[4] for p in parts])
        for start in range(0, pairs.size, CHUNK):
            sl = slice(start, start + CHUNK)
            rows = pairs[sl]
            boxes = box[rows]
            verified = _verified(
                s[sl], pd[:, sl], pc[:, sl], corner[sl], centre_of[:, boxes], half_of[:, boxes],
                magnitude[q][meas[rows]].T, float(g_data[q]), float(template[q]),
                side_of[boxes],
            )  # fmt: skip
            if verified is None:
                return NEEDS_REFERENCE
            accepted = int(np.count_nonzero(verified))
            tallies[2] += accepted
            tallies[3] += rows.size - accepted
            out[rows[verified]] = True
    inside &= ~out
    return DONE


def _joined(parts: list[FloatArray]) -> FloatArray:
    """The chunks' candidates side by side (along the pairs' axis)."""
    return np.asarray(np.concatenate(parts, axis=-1), dtype=np.float64)


def _closed_form(
    work: _Workspace,
    c: FloatArray,
    h: FloatArray,
    j: IntArray,
    gram: FloatArray,
    is_ge: bool,
    inside: BoolArray,
    rows: IntArray,
    tallies: IntArray,
) -> tuple[IntArray, FloatArray, FloatArray, FloatArray, FloatArray] | None:
    """``P_u`` and both signs for the pairs ``rows`` of one constraint; updates ``inside``.

    Returns the candidates (indices into ``rows``) with their sign and
    ``P_u`` entries, or None when a problem's scale needs the reference path.
    """
    n, L = c.shape
    rows_of = np.take(gram, j, axis=0, out=work.float(0, L, 2 * n + 1), mode="clip")
    F = work.float(4, 2 * n + 1, L)
    np.copyto(F, rows_of.T)
    a, b = F[:n], F[n : 2 * n]
    acb = np.multiply(a, c, out=work.float(1, n, L))
    acb += b
    pd = np.multiply(a, h, out=work.float(2, n, L))
    pd *= h
    pc = np.multiply(h, acb, out=work.float(3, n, L))
    acb += b
    acb *= c
    corner = _lanes(acb)
    corner += F[2 * n]
    if not _scale_ok(pd, pc, corner):
        return None
    positive, negative = _signs(work, pd, pc, corner)
    if is_ge:
        was_inside = inside[rows]
        tallies[1] += int(np.count_nonzero(positive & was_inside))
        inside[rows] = was_inside & positive
        picked = np.flatnonzero(negative)
        sign = np.full(picked.size, -1.0)
    else:
        picked = np.flatnonzero(positive | negative)
        sign = np.where(positive[picked], 1.0, -1.0)
    return picked, sign, pd[:, picked], pc[:, picked], corner[picked]


def _rowsum_into(x: FloatArray, target: FloatArray) -> FloatArray:
    """:func:`_rowsum` written into ``target``."""
    if x.shape[0] == 1:
        target[:] = x[0]
        return target
    np.add(x[0], x[1], out=target)
    for i in range(2, x.shape[0]):
        target += x[i]
    return target


def _signs(
    work: _Workspace, pd: FloatArray, pc: FloatArray, corner: FloatArray
) -> tuple[BoolArray, BoolArray]:
    """``min p > 0`` and ``max p < 0`` on ``[-1, 1]^n`` (as ``separable_signs``).

    ``|b| < 2 |a|`` with ``a > 0`` is ``|b| < 2a``, with ``a < 0`` it is
    ``|b| < -2a``; ``-(b^2) / (4a)`` is ``b^2 / (-4a)`` exactly (IEEE
    division is correctly rounded and symmetric in sign, and scaling by
    ``-4`` is exact at these magnitudes).
    """
    n, L = pd.shape
    b = np.multiply(pc, 2.0, out=work.float(4, n, L))
    abs_b = np.abs(b, out=work.float(1, n, L))
    scaled = np.multiply(pd, 2.0, out=work.float(7, n, L))
    convex = np.less(abs_b, scaled, out=work.flag(0, L))
    np.negative(scaled, out=scaled)
    concave = np.less(abs_b, scaled, out=work.flag(1, L))
    stationary = np.multiply(b, b, out=b)
    np.multiply(pd, -4.0, out=scaled)
    with np.errstate(divide="ignore", invalid="ignore"):
        np.divide(stationary, scaled, out=stationary)
    low = np.subtract(pd, abs_b, out=scaled)
    np.copyto(low, stationary, where=convex)
    high = np.add(abs_b, pd, out=abs_b)
    np.copyto(high, stationary, where=concave)
    low_sum = _rowsum_into(low, work.vector(1, L))
    low_sum += corner
    high_sum = _rowsum_into(high, work.vector(2, L))
    high_sum += corner
    return low_sum > 0.0, high_sum < 0.0


def _verified(
    s: FloatArray,
    pd: FloatArray,
    pc: FloatArray,
    corner: FloatArray,
    c: FloatArray,
    h: FloatArray,
    A: FloatArray,
    g_data: float,
    template: float,
    side: FloatArray,
) -> BoolArray | None:
    """The certificates of ``s P_u > 0``, verified; None if a norm needs the reference path."""
    n = pd.shape[0]
    a = s * pd
    col = s * pc
    b = 2.0 * col
    abs_b = np.abs(b)
    interior = (a > 0.0) & (abs_b < 2.0 * a)
    with np.errstate(divide="ignore", invalid="ignore"):
        coord_min = np.where(interior, -(b * b) / (4.0 * np.where(interior, a, 1.0)), a - abs_b)
    sigma = np.where(interior, 0.0, 0.5 * (abs_b - 2.0 * a))
    minimum = s * corner + _rowsum(coord_min)
    certified = minimum > 0.0
    slack = np.where(certified, minimum, 0.0)
    eps = 0.25 * slack
    sigma = np.where(certified, sigma + slack / (4.0 * n), 0.0)
    # M = |T|^T A |T|: its Frobenius norm.
    ac, ah = np.abs(c), np.abs(h)
    ma, mb = A[:n], A[n : 2 * n]
    macb = ma * ac + mb
    md = ma * ah * ah
    mc = ah * macb
    m_corner = _lanes((macb + mb) * ac) + A[2 * n]
    m_norm = np.sqrt(_lanes(md * md) + 2.0 * _lanes(mc * mc) + m_corner * m_corner)
    if not np.all((m_norm > _NORM_LO) & (m_norm < _NORM_HI)):
        return None
    well_formed = (
        np.all(np.isfinite(sigma), axis=0)
        & np.isfinite(eps)
        & np.all(sigma >= 0.0, axis=0)
        & (eps > 0.0)
    )
    gd = a + sigma
    g_corner = s * corner - (eps + _rowsum(sigma))
    abs_d, abs_corner = np.abs(gd), np.abs(g_corner)
    peak = np.maximum(abs_d.max(axis=0), abs_corner)
    total = _rowsum(abs_d) + abs_corner
    data = g_data * m_norm
    assembly = gamma(n + 2) * (np.abs(eps) + _rowsum(np.abs(sigma))) + UNIT_ROUNDOFF * peak
    factorisation = gamma(n + 3) * total
    alpha = 2.0 * (data + assembly + factorisation)
    m = n + 1
    units = m * (side * side * template + m + 1) + 4 * m * (m + 2)
    if not np.all(np.isfinite(units)):
        return None
    alpha += 2.0 * (np.ceil(units * (1.0 + 1e-6)) * _ETA)
    shifted = gd - alpha
    pivots = shifted > 0.0
    with np.errstate(invalid="ignore"):
        row = col / np.sqrt(np.where(pivots, shifted, 1.0))
    pivot = (g_corner - alpha) - _lanes(row * row)
    return np.asarray(well_formed & np.all(pivots, axis=0) & (pivot > 0.0), dtype=bool)
