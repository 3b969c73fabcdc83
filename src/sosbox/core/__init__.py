"""Numeric building blocks shared by every layer: boxes, Gram templates,
normal forms, decisions, certificates and settings.  No sympy, no solvers."""
