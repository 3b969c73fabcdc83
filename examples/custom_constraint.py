"""A user-defined, non-separable constraint family: bistatic (echo) ranging.

A transmitter at a known position ``T`` emits a ping; a receiver carried by a
robot at a known position ``R_k`` hears its echo off an unknown reflector ``x``
and measures the total path length ``L_k = |x - T| + |x - R_k|`` (time of flight
times the speed of sound).  The reflector lies on the ellipse with foci ``T``
and ``R_k``.  Squaring twice removes both square roots::

    4 L^2 |x - R|^2 - (L^2 + |x - R|^2 - |x - T|^2)^2 = 0

which is *quadratic* in ``x`` (the quartic terms cancel, because
``|x - R|^2 - |x - T|^2`` is affine in ``x``) and, for ``L > |T - R|``, holds
exactly on the ellipse (the other branch would need ``|x - T| - |x - R| = L``,
impossible by the triangle inequality).  The quadratic part contains
``((R - T) . x)^2``, so the family has an ``x*y`` cross term: it is not
separable, and the ``auto`` backend decides it by solving the SDP (the
``batched`` interior-point backend, with Clarabel for the problems it leaves
undecided) instead of in closed form.

The script declares the family with sympy, simulates noise-free echoes of a
known reflector, checks that the reflector satisfies them
(``family.check_point``), runs ``sosbox.search``, prints the best box and asserts that it
contains the truth.  It then reruns the search with exact (rational) certificate
verification, which is available because every Gram entry is a polynomial in
the measurement parameters.
"""

from __future__ import annotations

from collections import Counter

import numpy as np
import sympy

import sosbox
from sosbox.engine.result import LEAF_KINDS

TRUTH = np.array([4.3, 2.6])
TRANSMITTER = np.array([-2.0, -1.0])
INITIAL_BOX = ([-10.0, -10.0], [10.0, 10.0])
MIN_SIZE = 1e-3  # m^2: stop splitting boxes this small


def bistatic_family() -> sosbox.QuadraticConstraint:
    """The echo path-length constraint as a sympy-declared family."""
    x, y = sympy.symbols("x y")  # unknown reflector position
    tx, ty, rx, ry, L = sympy.symbols("tx ty rx ry L")  # per-measurement parameters
    to_receiver = (x - rx) ** 2 + (y - ry) ** 2
    to_transmitter = (x - tx) ** 2 + (y - ty) ** 2
    expr = 4 * L**2 * to_receiver - (L**2 + to_receiver - to_transmitter) ** 2
    return sosbox.QuadraticConstraint(
        "bistatic2d",
        variables=(x, y),
        parameters=(tx, ty, rx, ry, L),
        expr=expr,
        kind="eq",
        description="|x - T| + |x - R| = L (echo path length), squared twice",
    )


def simulate(n: int = 8) -> np.ndarray:
    """Noise-free measurements ``(tx, ty, rx, ry, L)`` from receivers on an arc."""
    angles = np.linspace(-0.5 * np.pi, 0.75 * np.pi, n)
    receivers = 9.0 * np.column_stack([np.cos(angles), np.sin(angles)])
    transmitters = np.tile(TRANSMITTER, (n, 1))
    lengths = np.linalg.norm(TRUTH - transmitters, axis=1) + np.linalg.norm(
        TRUTH - receivers, axis=1
    )
    return np.column_stack([transmitters, receivers, lengths])


def describe(result: sosbox.SearchResult) -> None:
    """Print the best box, the clusters and the work counters."""
    best = result.best
    assert best is not None, "the search eliminated every box"
    box = " x ".join(f"[{a:.4f}, {b:.4f}]" for a, b in zip(best.lo, best.hi, strict=True))
    print(f"best box: {box}  (area {best.size:.2e} m^2, {best.support} leaves)")
    print(f"estimate (box centre): ({best.box.centre[0]:.4f}, {best.box.centre[1]:.4f})")
    kinds = Counter(LEAF_KINDS[int(k)] for k in result.leaf_kinds)
    print(f"stop reason: {result.stop_reason}; clusters: {len(result.clusters)}; ", end="")
    print(f"leaves: {result.n_leaves} ({', '.join(f'{k} {v}' for k, v in sorted(kinds.items()))})")
    s = result.stats
    print(
        f"tests: {s.tests} (sample signs {s.decided_by_samples}, backend problems {s.solves}, "
        f"certificates {s.certificates}, rejected {s.certificates_rejected}, "
        f"undecided {s.undecided})"
    )


def main() -> None:
    family = bistatic_family()
    print(f"family {family.name}: {family.expr} = 0")
    print(f"separable: {family.separable}")
    print("Gram matrix entry (x, y):", family.gram_matrices[0][0, 1])

    theta = simulate()
    # The relaxation needs L > |T - R| (a real ellipse); check the simulation.
    assert np.all(theta[:, 4] > np.linalg.norm(theta[:, 0:2] - theta[:, 2:4], axis=1))
    # Before searching: the known reflector must satisfy every echo's constraint.
    check = family.check_point(TRUTH, theta)
    assert check.ok, check
    print(f"the reflector satisfies every echo: {check.ok}")

    result = sosbox.search(family, theta, INITIAL_BOX, min_size=MIN_SIZE)
    describe(result)
    best = result.best
    assert best is not None
    assert result.complete
    assert best.box.contains(TRUTH), "the best box must contain the reflector"
    print(f"contains truth: {best.box.contains(TRUTH)}")

    exact = sosbox.search(family, theta, INITIAL_BOX, min_size=MIN_SIZE, verify="exact")
    assert exact.best is not None and exact.best.box.contains(TRUTH)
    same = np.array_equal(exact.leaves_lo, result.leaves_lo) and np.array_equal(
        exact.leaves_hi, result.leaves_hi
    )
    print(f"exact verification gives the same leaves: {same}")


if __name__ == "__main__":
    main()
