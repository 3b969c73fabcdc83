"""Generic branch-and-prune over boxes (no sympy, no solvers)."""

from sosbox.engine.leaves import LeafKind, LeafSet
from sosbox.engine.result import Cluster, SearchResult, SearchStats
from sosbox.engine.search import branch_and_prune

__all__ = ["Cluster", "LeafKind", "LeafSet", "SearchResult", "SearchStats", "branch_and_prune"]
