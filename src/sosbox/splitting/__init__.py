"""Split strategies: how a box is divided into children."""

from sosbox.splitting.strategies import (
    BUILTIN_STRATEGIES,
    SplitStrategy,
    bisect_longest,
    offset_split,
    quad_split,
)

__all__ = ["BUILTIN_STRATEGIES", "SplitStrategy", "bisect_longest", "offset_split", "quad_split"]
