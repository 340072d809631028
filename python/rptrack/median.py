"""The median of the few numbers the trackers keep per robot (recent fit residuals, heading agreements, point
counts), in plain Python.

``np.median`` on a deque of ten values costs about 25 us (the array made from the deque, a partition, a NaN
check); the tracker asks for several such medians per robot and frame. This gives the same value: the middle
one, or for an even count the two middle ones' mean as NumPy computes it, ``(a + b) / 2`` in float64; nan
where a value is nan.
"""

from __future__ import annotations

import math
from collections.abc import Iterable

__all__ = ["median"]


def median(values: Iterable[float]) -> float:
    """The median of ``values`` (at least one) as a float, equal to ``float(np.median(values))``."""
    v = sorted(float(x) for x in values)
    n = len(v)
    if n == 0:
        raise ValueError("the median of no values")
    if any(math.isnan(x) for x in v):
        return math.nan
    mid = n // 2
    return v[mid] if n % 2 else (v[mid - 1] + v[mid]) / 2.0
