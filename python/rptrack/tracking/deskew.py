"""Motion compensation of a cloud near the tracked robots (``tracking.motion_compensation``).

An integrated LiDAR window (a rosette integrated over 0.1-0.5 s) or a spinning LiDAR's sweep is measured
over time, and a moving robot is smeared over it: a drone at 1 m/s over 0.5 s is a 50 cm streak whose box
fits no model, so its track is lost exactly when it flies fastest. Each point carries its measurement time
(:class:`rptrack.sensors.integration.Merged` ``.times``); the points that lie on a tracked robot's path at
their own time (its forward filter's prediction, within half its diagonal plus a margin) are moved by its
velocity times their age to where that surface was at the cloud's stamp (``_core.deskew``). The static scene
is left alone: only points on a robot's path move.

A robot's velocity is used once the filter knows it (velocity standard deviation below ``_MAX_VELOCITY_STD``)
and while the robot was measured within ``motion.max_gap``; a robot standing still, or moving less than a few
millimetres over the window, moves nothing.
"""

from __future__ import annotations

import numpy as np

from rptrack import _core

__all__ = ["compensate", "move"]

_MAX_VELOCITY_STD = 0.3  # m/s per axis: a velocity known worse than this smears more than it removes
_MARGIN = 0.1  # m beyond half the model's diagonal: the prediction's error and the box's noise
_MIN_SHIFT = 0.005  # m: a robot moving less than this over the window is left as it is


def movers(estimators, stamp: float, window: float, max_gap: float):
    """(centres, velocities, radii) of the robots whose motion over ``window`` seconds is worth removing."""
    centers, velocities, radii = [], [], []
    for est in estimators:
        f = est.filter
        if f is None or f.stamp is None or stamp - f.stamp > max_gap:
            continue
        position, velocity, cov = f.predict(max(stamp, f.stamp))
        if np.sqrt(np.max(np.diag(cov)[3:])) > _MAX_VELOCITY_STD:
            continue
        if np.linalg.norm(velocity) * window < _MIN_SHIFT:
            continue
        pos_std = float(np.sqrt(np.max(np.diag(cov)[:3])))
        centers.append(position)
        velocities.append(velocity)
        radii.append(0.5 * float(np.linalg.norm(est.model.dims)) + _MARGIN + min(2.0 * pos_std, _MARGIN))
    return centers, velocities, radii


def compensate(points: np.ndarray, times: np.ndarray, estimators, stamp: float, max_gap: float):
    """``points`` with the points on each moving robot's path moved to ``stamp`` (see the module docstring),
    and how many were moved. ``times``: each point's measurement time minus ``stamp`` (s)."""
    if not len(points):
        return points, 0
    window = float(np.max(np.abs(times)))
    centers, velocities, radii = movers(estimators, stamp, window, max_gap)
    if not centers:
        return points, 0
    return move(points, times, centers, velocities, radii)


def move(points: np.ndarray, times: np.ndarray, centers, velocities, radii):
    """``_core.deskew`` on lists of robots' (predicted centre, velocity, radius): the moved cloud and how many
    of its points moved."""
    return _core.deskew(points, np.ascontiguousarray(times, np.float32), np.asarray(centers, np.float64).reshape(-1, 3),
                        np.asarray(velocities, np.float64).reshape(-1, 3), np.asarray(radii, np.float64).reshape(-1))
