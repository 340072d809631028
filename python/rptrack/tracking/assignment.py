"""Global one-to-one assignment under a maximum cost: clusters to tracks, tracks to robots.

Greedy or proposal-based matching (Algorithm 2) lets the first good pair win even when that forces a worse
pair elsewhere: two robots passing each other, or a robot beside a person, can then swap tracks. A global
assignment weighs all pairs at once: it maximises the summed margin ``limit - error`` of the pairs it
makes (so a pair well below the limit counts for more than one near it, and a second pair is made where the
margins allow). Pairs at or above the maximum are not allowed, and it is always allowed to leave a row or
column unmatched, so the problem is a maximum-weight matching with weight ``limit - cost`` on the allowed
pairs: a forbidden pair has weight 0, which is the same as leaving
both unmatched, so :func:`scipy.optimize.linear_sum_assignment` on the weights solves it exactly.
"""

from __future__ import annotations

import numpy as np

__all__ = ["min_cost_matching"]


def min_cost_matching(cost, limit, allowed=None) -> list[tuple[int, int]]:
    """Pairs ``(row, col)`` of a one-to-one matching that maximises ``sum(limit - cost)`` over its pairs.

    ``limit`` is one number or one per column (any shape that broadcasts to ``cost``): a column whose costs
    carry an extra term (a robot's track, see :mod:`.tracks`) gets its limit raised by as much, so that
    leaving it unmatched costs what it costs the others. Only pairs with ``cost < limit`` (and ``allowed``
    where given) are matched; every row and column is in at most one pair. Non-finite costs are never
    matched. The result is sorted by row.
    """
    c = np.asarray(cost, dtype=np.float64)
    if c.ndim != 2:
        raise ValueError(f"cost must be a 2-D matrix, got shape {c.shape}")
    if c.size == 0:
        return []
    lim = np.broadcast_to(np.asarray(limit, dtype=np.float64), c.shape)
    ok = np.isfinite(c) & (c < lim)
    if allowed is not None:
        ok &= np.asarray(allowed, dtype=bool)
    if not ok.any():
        return []
    from scipy.optimize import linear_sum_assignment  # imported on first use: the paper profile never needs it

    weight = np.where(ok, lim - np.where(ok, c, 0.0), 0.0)
    rows, cols = linear_sum_assignment(weight, maximize=True)
    return [(int(r), int(k)) for r, k in zip(rows, cols, strict=True) if ok[r, k]]
