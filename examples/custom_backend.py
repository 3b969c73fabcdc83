"""A user-defined backend, registered through the plugin hook: diagonal dominance.

A backend receives Gram matrices ``P`` (``(K, n+1, n+1)``, box-normalised
coordinates ``u in [-1, 1]^n``) and proposes multipliers ``sigma >= 0`` and
``eps > 0`` such that::

    G = P + diag(sigma_1, ..., sigma_n, -eps - sum(sigma))   is positive definite.

This one does not solve an SDP.  It uses a cheap *sufficient* condition: a
symmetric matrix whose diagonal is positive and strictly dominates the absolute
off-diagonal row sums is positive definite (Gershgorin).  Adding ``sigma`` only
changes the diagonal, so the smallest useful multipliers are
``sigma_j = max(0, R_j - P_jj)`` (``R_j`` the off-diagonal row sum), and a
certificate exists in this class iff the last row keeps a positive slack
``s = P_mm - R_m - sum(sigma)``.  The slack is then split between ``eps`` and
the ``sigma_j`` so that every row is strictly dominant.  When ``s <= 0`` the
backend answers UNDECIDED (an SoS certificate may still exist), or
NO_CERTIFICATE when ``P_mm <= 0`` (the polynomial is not positive at the box
centre, so no certificate can exist).

The script registers the backend with ``@sosbox.hookimpl`` on an object passed
to ``sosbox.plugins.build_plugin_manager(extra=[...])``, verifies one of its
certificates with the core's verifier, then runs the same range-only search with
``auto`` (closed form here), ``clarabel`` (an SDP) and the new backend and
compares the verdict counts: the new backend is sound but weaker, so it never
prunes the box of the true beacon.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
import sympy

import sosbox
from sosbox.core.normal_form import normalise
from sosbox.core.template import FamilyTemplate
from sosbox.plugins import Registry, build_plugin_manager

BACKEND_NAME = "diagonal-dominance"


class DiagonalDominanceBackend:
    """Certify positivity when ``G`` can be made strictly diagonally dominant."""

    name = BACKEND_NAME

    def __init__(self, min_slack: float) -> None:
        self.min_slack = min_slack

    def decide(self, problems: np.ndarray) -> sosbox.Decisions:
        """Decide ``p_k > 0 on [-1, 1]^n`` for every Gram matrix ``problems[k]``."""
        K, m, _ = problems.shape
        n = m - 1
        idx = np.arange(n)
        absolute = np.abs(problems)
        off_diagonal = absolute.sum(axis=2) - absolute[:, np.arange(m), np.arange(m)]
        diagonal = problems[:, idx, idx]
        sigma0 = np.maximum(off_diagonal[:, :n] - diagonal, 0.0)
        corner = problems[:, n, n]  # value of p at the box centre u = 0
        slack = corner - off_diagonal[:, n] - sigma0.sum(axis=1)
        scale = absolute.reshape(K, -1).max(axis=1)
        certified = np.isfinite(slack) & (slack > self.min_slack * scale)

        decisions = sosbox.Decisions.empty(K, n, sosbox.Status.UNDECIDED)
        decisions.status[corner <= 0.0] = sosbox.Status.NO_CERTIFICATE
        decisions.status[certified] = sosbox.Status.INCONSISTENT
        share = np.where(certified, slack, 0.0)
        # Rows j < n keep slack s/(4n); the last row keeps s - s/4 - n*s/(4n) = s/2.
        decisions.sigma[:] = np.where(certified[:, None], sigma0 + (share / (4 * n))[:, None], 0.0)
        decisions.eps[:] = share / 4.0
        return decisions


def make_diagonal_dominance(
    family: FamilyTemplate, options: Mapping[str, Any]
) -> DiagonalDominanceBackend:
    """Backend factory: validate the options, build one backend per search."""
    unknown = sorted(set(options) - {"min_slack"})
    if unknown:
        raise sosbox.ConfigError(
            f"backend {BACKEND_NAME!r}: unknown option {unknown[0]!r}; known: min_slack"
        )
    min_slack = options.get("min_slack", 1e-9)
    if isinstance(min_slack, bool) or not isinstance(min_slack, int | float) or min_slack < 0:
        raise sosbox.ConfigError(f"backend {BACKEND_NAME!r}: min_slack must be a number >= 0")
    return DiagonalDominanceBackend(float(min_slack))


class DiagonalDominancePlugin:
    """A plugin object: pluggy collects its ``@sosbox.hookimpl`` methods."""

    @sosbox.hookimpl
    def sosbox_backends(self) -> list[sosbox.BackendSpec]:
        return [
            sosbox.BackendSpec(
                BACKEND_NAME,
                make_diagonal_dominance,
                "Gershgorin: G made diagonally dominant (no solver, weaker than an SDP)",
            )
        ]


def range_family() -> sosbox.QuadraticConstraint:
    """2D range-only mapping: ``r^2 = (x - px)^2 + (y - py)^2``."""
    x, y, px, py, r = sympy.symbols("x y px py r")
    return sosbox.QuadraticConstraint(
        "range2d-example", (x, y), (px, py, r), r**2 - (x - px) ** 2 - (y - py) ** 2
    )


def simulate(truth: np.ndarray, n: int, n_outliers: int, seed: int = 7) -> np.ndarray:
    """Ranges from robot positions on a loop; ``n_outliers`` of them are gross errors."""
    rng = np.random.default_rng(seed)
    t = np.linspace(0.0, 2.0 * np.pi, n, endpoint=False)
    robot = np.column_stack([12.0 * np.cos(t), 7.0 * np.sin(t)])
    ranges = np.linalg.norm(robot - truth, axis=1)
    bad = rng.choice(n, size=n_outliers, replace=False)
    ranges[bad] += rng.uniform(3.0, 10.0, size=n_outliers)
    return np.column_stack([robot, ranges])


def check_one_certificate(family: sosbox.QuadraticConstraint, theta: np.ndarray) -> None:
    """Ask the backend about one (box, measurement) pair and verify its answer."""
    lo, hi = np.array([[-20.0, 15.0]]), np.array([[-15.0, 19.0]])  # far from every robot pose
    template = family.template.constraints[0]
    P_u = normalise(template.gram(theta[:1]), lo, hi)
    sign = -1.0 if P_u[0, -1, -1] < 0 else 1.0  # the engine tries the sign of f at the centre
    decision = DiagonalDominanceBackend(1e-9).decide(sign * P_u)
    assert decision.status[0] == sosbox.Status.INCONSISTENT
    certificate = sosbox.Certificate(
        lo=tuple(lo[0]),
        hi=tuple(hi[0]),
        parameters=tuple(theta[0]),
        sign=int(sign),
        sigma=tuple(decision.sigma[0]),
        eps=float(decision.eps[0]),
    )
    margin = sosbox.verify_certificate(certificate, template, mode="margin")
    exact = sosbox.verify_certificate(certificate, template, mode="exact")
    print(f"one certificate: sign {certificate.sign:+d}, eps {certificate.eps:.3g}; ", end="")
    print(f"verified (margin): {margin}; verified (exact): {exact}")
    assert margin and exact


def main() -> None:
    # The built-ins plus our plugin object.  Installed entry-point plugins are
    # left out so that the example depends on nothing but sosbox itself.
    pm = build_plugin_manager(load_entry_points=False, extra=[DiagonalDominancePlugin()])
    registry = Registry(pm)
    print("backends:", ", ".join(registry.backends.names()))

    truth = np.array([3.3, -2.1])
    family = range_family()
    theta = simulate(truth, n=40, n_outliers=4)
    check_one_certificate(family, theta)

    box = ([-20.0, -20.0], [20.0, 20.0])
    common: dict[str, Any] = {"outlier_fraction": 0.15, "min_size": 0.01, "registry": registry}
    results = {
        name: sosbox.search(family, theta, box, backend=name, **common)
        for name in ("auto", "clarabel", BACKEND_NAME)
    }

    header = ("backend", "solves", "certified", "rejected", "undecided", "best box area", "truth")
    print("{:<20} {:>7} {:>9} {:>8} {:>9} {:>13} {:>6}".format(*header))
    for name, result in results.items():
        s = result.stats
        best = result.best
        assert best is not None
        inside = best.box.contains(truth)
        print(
            f"{name:<20} {s.solves:>7} {s.certificates:>9} {s.certificates_rejected:>8} "
            f"{s.undecided:>9} {best.size:>13.2e} {inside!s:>6}"
        )
        assert result.complete and inside, f"{name}: the best box must contain the truth"
    dd = results[BACKEND_NAME].stats
    assert dd.certificates_rejected == 0, "every diagonal-dominance certificate must verify"
    print("diagonal-dominance certificates rejected by the core: 0")

    try:
        options = {"tolerance": 1e-6}
        sosbox.search(family, theta, box, backend=BACKEND_NAME, backend_options=options, **common)
    except sosbox.ConfigError as exc:
        print(f"bad option -> ConfigError: {exc}")
    else:
        raise AssertionError("an unknown option must be refused")


if __name__ == "__main__":
    main()
