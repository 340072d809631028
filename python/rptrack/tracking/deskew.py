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

A robot its track does not compensate yet (a drone taking off from where it stood, part of the background, is
a streak in its first windows and fits no model, so it never gets a track) gives its velocity itself
(``tracking.own_motion``, :func:`own_movers`): the slope of its points' positions against their measurement
times over a box around its cluster (``_core.region_motion``), used where it stands out of the noise of the
object's surface around its centre. A static object's slope stays within that noise, and a spinning LiDAR's
single sweep over an object (a few milliseconds) gives no time spread to measure one from.
"""

from __future__ import annotations

import numpy as np

from rptrack import _core

__all__ = ["compensate", "move", "own_movers"]

_MAX_VELOCITY_STD = 0.3  # m/s per axis: a velocity known worse than this smears more than it removes
_MARGIN = 0.1  # m beyond half the model's diagonal: the prediction's error and the box's noise
_MIN_SHIFT = 0.005  # m: a robot moving less than this over the window is left as it is
_MIN_TIME_STD = 0.02  # s: an object measured over less time than this gives no velocity of its own
_SIGNIFICANT = 3.0  # standard errors a velocity component must reach to be an object's own
_OWN_SHIFT = 0.01  # m: an object's own motion over the window below this is left as it is
_REGION_MARGIN = 0.05  # m added to a cluster's half extents for the points its velocity is taken from
_MIN_OWN_POINTS = 10
_AS_IS = 0.03  # m: a cluster within a model's extents plus this is measured as it is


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
    how many were moved, and the (centre, radius) of each robot path they were moved on (what
    :func:`own_movers` leaves to the tracks). ``times``: each point's measurement time minus ``stamp`` (s)."""
    if not len(points):
        return points, 0, []
    window = float(np.max(np.abs(times)))
    centers, velocities, radii = movers(estimators, stamp, window, max_gap)
    if not centers:
        return points, 0, []
    moved, n = move(points, times, centers, velocities, radii)
    return moved, n, list(zip(centers, radii, strict=True))


def move(points: np.ndarray, times: np.ndarray, centers, velocities, radii):
    """``_core.deskew`` on lists of robots' (predicted centre, velocity, radius): the moved cloud and how many
    of its points moved."""
    return _core.deskew(points, np.ascontiguousarray(times, np.float32), np.asarray(centers, np.float64).reshape(-1, 3),
                        np.asarray(velocities, np.float64).reshape(-1, 3), np.asarray(radii, np.float64).reshape(-1))


def own_movers(points: np.ndarray, times: np.ndarray, clusters, dims, max_speed: float):
    """(centres, velocities, radii) of the clusters whose points move with a velocity of their own (see the
    module docstring). Only a cluster that could be one of the robots (``dims``: their (3,) extents) smeared
    over the window, and is too large to be one as it is, is looked at: a robot's own box is measured as it
    is, and a spinning LiDAR's sweep that starts on a robot sees its halves a sweep apart, which is no motion.
    Its velocity is the slope of its points' positions against their times (``times``: each point's
    measurement time minus the stamp), where it is significant, at most ``max_speed`` and moves them at least
    ``_OWN_SHIFT`` over the window."""
    if not len(points) or not clusters:
        return [], [], []
    window = float(np.ptp(times))
    if window < 2.0 * _MIN_TIME_STD:
        return [], [], []
    models = np.array([_extents(d) for d in dims])  # (M,3): long and short horizontal side, height
    seen = np.array([_extents(c.dims) for c in clusters])
    smear = max_speed * window
    could_be = np.all(seen[:, None, :] <= models[None, :, :] + smear, axis=2).any(axis=1)
    as_is = np.all(seen[:, None, :] <= models[None, :, :] + _AS_IS, axis=2).any(axis=1)
    near = [c for c, keep in zip(clusters, could_be & ~as_is, strict=True) if keep]
    if not near:
        return [], [], []
    centers = np.array([c.center for c in near], np.float64)
    halves = np.array([0.5 * np.asarray(c.dims, np.float64) + _REGION_MARGIN for c in near])
    yaws = np.array([c.yaw for c in near], np.float64)
    n, t_mean, t_std, mean, velocity, velocity_std = _core.region_motion(
        np.ascontiguousarray(points, np.float32), np.ascontiguousarray(times, np.float32), centers, halves, yaws)
    speed = np.linalg.norm(velocity, axis=1)
    own = ((n >= _MIN_OWN_POINTS) & (t_std >= _MIN_TIME_STD) & (speed <= max_speed)
           & np.any(np.abs(velocity) > _SIGNIFICANT * velocity_std, axis=1) & (speed * window >= _OWN_SHIFT))
    at_stamp = mean - velocity * t_mean[:, None]  # where each was at the stamp (its times' zero)
    reach = 0.5 * float(np.max(np.linalg.norm(models, axis=1)))
    idx = np.flatnonzero(own)
    return [at_stamp[i] for i in idx], [velocity[i] for i in idx], [reach + _MARGIN] * len(idx)


def _extents(dims) -> np.ndarray:
    """(3,) box extents as (longer horizontal side, shorter one, height): comparable whatever the box's yaw."""
    d = np.asarray(dims, np.float64)
    return np.array([max(d[0], d[1]), min(d[0], d[1]), d[2]])
