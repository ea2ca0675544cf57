"""The maximum of an expensive per-item figure, evaluated only where an upper bound allows."""

from __future__ import annotations

from typing import Callable

import numpy as np

__all__ = ["max_under_bound"]


def max_under_bound(bound: np.ndarray, exact_max: Callable[[np.ndarray], float],
                    first: int) -> float:
    """``max_i f_i`` for figures ``f_i <= bound_i``, without evaluating every ``f_i``.

    The items are evaluated in batches (``first`` items, then doubling) in order of falling
    bound, and no further once the next bound is at most the largest figure found: an item left
    out cannot exceed it, so the result equals the maximum over all items.

    Parameters
    ----------
    bound : (k,) float64
        Upper bound of each item's figure (``inf`` where none is known).
    exact_max : callable
        ``exact_max(idx (b,) int64) -> float``: the largest exact figure of those items.
    first : int
        Size of the first batch.

    Returns
    -------
    float
        The maximum; ``-inf`` for no items.
    """
    k = bound.shape[0]
    order = np.argsort(-bound, kind="stable")
    best, start, size = -np.inf, 0, max(int(first), 1)
    while start < k and bound[order[start]] > best:
        best = max(best, float(exact_max(order[start:start + size])))
        start += size
        size *= 2
    return best
