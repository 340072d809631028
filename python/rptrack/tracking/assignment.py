"""Global one-to-one assignment under a maximum cost: clusters to tracks, tracks to robots.

Greedy or proposal-based matching (Algorithm 2) lets the first good pair win even when that forces a worse
pair elsewhere: two robots passing each other, or a robot beside a person, can then swap tracks. A global
assignment weighs all pairs at once: it maximises the summed margin ``limit - error`` of the pairs it
makes (so a pair well below the limit counts for more than one near it, and a second pair is made where the
margins allow). Pairs at or above the maximum are not allowed, and it is always allowed to leave a row or
column unmatched, so the problem is a maximum-weight matching with weight ``limit - cost`` on the allowed
pairs: a forbidden pair has weight 0, which is the same as leaving
both unmatched, so a linear sum assignment on the negated weights solves it exactly (``_core``'s, the
algorithm of :func:`scipy.optimize.linear_sum_assignment` without its 0.3-0.6 s of imports).

:func:`deferred_acceptance` is the reference profile's proposal-based matching (Algorithm 2 made
order-independent, see :mod:`rptrack.tracking.tracks`).
"""

from __future__ import annotations

from collections import deque

import numpy as np

from rptrack import _core

__all__ = ["deferred_acceptance", "min_cost_matching"]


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
    weight = np.where(ok, lim - np.where(ok, c, 0.0), 0.0)
    rows, cols = _core.linear_sum_assignment(np.ascontiguousarray(-weight))  # maximise the weights
    return [(int(r), int(k)) for r, k in zip(rows, cols, strict=True) if ok[r, k]]


def deferred_acceptance(err: np.ndarray, allowed: np.ndarray, track_ids: list[int]) -> list[int | None]:
    """The cluster-optimal stable matching of Algorithm 2 (deferred acceptance, clusters proposing; see
    :mod:`rptrack.tracking.tracks`): ``holder[track] = cluster or None``. ``err`` (clusters, tracks), pairs
    only where ``allowed``; ties go to the lower track id and to the cluster first in content order."""
    n_c, n_t = err.shape
    prefs = []
    for ci in range(n_c):
        cand = [ti for ti in range(n_t) if allowed[ci, ti]]
        cand.sort(key=lambda ti, ci=ci: (err[ci, ti], track_ids[ti]))
        prefs.append(cand)
    holder: list[int | None] = [None] * n_t
    nxt = [0] * n_c
    free = deque(range(n_c))
    while free:
        ci = free.popleft()
        while nxt[ci] < len(prefs[ci]):
            ti = prefs[ci][nxt[ci]]
            nxt[ci] += 1
            h = holder[ti]
            # Lower error wins; equal errors go to the cluster first in content order (index).
            if h is None or (err[ci, ti], ci) < (err[h, ti], h):
                holder[ti] = ci
                if h is not None:
                    free.append(h)  # displaced: continues after the track it lost
                break
    return holder
