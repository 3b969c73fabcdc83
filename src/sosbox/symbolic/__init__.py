"""Sympy front end: quadratic constraints -> numeric Gram templates."""

from sosbox.symbolic.quadratic import ConstraintFamily, QuadraticConstraint

__all__ = ["ConstraintFamily", "QuadraticConstraint"]
