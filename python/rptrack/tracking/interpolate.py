"""Poses between two smoothed ones, for the frames a sparse LiDAR showed a robot in only in part.

A scanning LiDAR's window often shows a small robot only in part: points where it is, but no cluster shaped like
it, so it has no measurement there (:mod:`rptrack.tracking.fill` passes over such frames). A motion-capture
system fills such short gaps from the trajectory around them, and so does the smoothed trajectory here: under
the motion model (white-noise acceleration), the smoothed path between two smoothed states is the cubic
Hermite curve through their positions and velocities, so a pose at a passed-over frame is that curve at its
stamp. Only between two poses of one stretch (at most ``max_gap`` apart), never before the first or after
the last: nothing is extrapolated. The heading is interpolated along the shorter arc (unknown where either
end's is).
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from rptrack.types import Pose

__all__ = ["between"]


def _hermite(t: float, a: Pose, b: Pose) -> tuple[np.ndarray, np.ndarray | None]:
    h = b.stamp - a.stamp
    s = (t - a.stamp) / h
    pa, pb = np.asarray(a.position, np.float64), np.asarray(b.position, np.float64)
    if a.velocity is None or b.velocity is None:
        return pa + s * (pb - pa), None
    va, vb = np.asarray(a.velocity, np.float64), np.asarray(b.velocity, np.float64)
    h00, h10, h01, h11 = 2 * s**3 - 3 * s**2 + 1, s**3 - 2 * s**2 + s, -2 * s**3 + 3 * s**2, s**3 - s**2
    position = h00 * pa + h10 * h * va + h01 * pb + h11 * h * vb
    d00, d10, d01, d11 = 6 * s**2 - 6 * s, 3 * s**2 - 4 * s + 1, -6 * s**2 + 6 * s, 3 * s**2 - 2 * s
    velocity = (d00 * pa + d01 * pb) / h + d10 * va + d11 * vb
    return position, velocity


def _yaw(t: float, a: Pose, b: Pose) -> float:
    if not (math.isfinite(a.yaw) and math.isfinite(b.yaw)):
        return float("nan")
    s = (t - a.stamp) / (b.stamp - a.stamp)
    return math.remainder(a.yaw + s * math.remainder(b.yaw - a.yaw, 2 * math.pi), 2 * math.pi)


def between(poses: list[Pose], stamps, max_gap: float) -> list[Pose]:
    """``poses`` (one robot's, in stamp order) with a pose added at each of ``stamps`` that lies strictly
    between two of them at most ``max_gap`` apart (see the module docstring); marked ``extra["interpolated"]``."""
    if len(poses) < 2 or not len(stamps):
        return list(poses)
    at = np.array([p.stamp for p in poses])
    out = list(poses)
    for t in sorted(set(float(s) for s in stamps)):
        k = int(np.searchsorted(at, t))
        if k == 0 or k >= len(at) or at[k] == t or at[k - 1] == t:
            continue
        a, b = poses[k - 1], poses[k]
        if b.stamp - a.stamp > max_gap:
            continue
        position, velocity = _hermite(t, a, b)
        out.append(replace(a, stamp=t, position=position, velocity=velocity, yaw=_yaw(t, a, b), n_points=0,
                           extra={"interpolated": True}))
    out.sort(key=lambda p: p.stamp)
    return out
