"""Across the view of a robot in the air (rptrack.tracking.estimate): how much of the model's width there its
seen box misses, and its centre moved toward its points' mean by that share.

Across the view nothing is laid behind a seen face, so the seen box's centre there is the middle of its two
outermost returns, which for a drone's sparse views is an accident of where the scan pattern fell; the
points' mean is steadier. The same share says how much of the centre's uncertainty across the view is the
width the box misses (``RobotEstimator._noise``).
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["ACROSS_MEAN_SHARE", "across_middle", "across_share"]

ACROSS_MEAN_SHARE = 0.3  # share of the model's width across the view a seen box misses from which the points'
# mean places a robot in the air across the view (across_middle)


def across_share(dims, box_yaw: float, extents, direction) -> tuple[np.ndarray, np.ndarray, float] | None:
    """Across the view of a robot in the air (``direction``: the sensors'): the horizontal unit vector normal to
    the view, the absolute cosines of the box's two horizontal axes with it, and the share of the model's
    width there that the seen box misses, as a weight: 0 where it spans the model, 1 from
    :data:`ACROSS_MEAN_SHARE` missing on (:func:`across_middle`). None looking straight down or without a view."""
    if direction is None:
        return None
    d = np.asarray(direction, np.float64)
    flat = math.hypot(float(d[0]), float(d[1]))
    if flat < 1e-9:
        return None
    across = np.array([-d[1] / flat, d[0] / flat, 0.0])
    cy, sy = math.cos(box_yaw), math.sin(box_yaw)
    proj = np.abs(np.array([cy * across[0] + sy * across[1], -sy * across[0] + cy * across[1]]))
    seen = float(np.asarray(dims, np.float64)[:2] @ proj)
    model = float(np.asarray(extents, np.float64)[:2] @ proj)
    if model <= 1e-9:
        return None
    return across, proj, float(np.clip((1.0 - seen / model) / ACROSS_MEAN_SHARE, 0.0, 1.0))


def across_middle(placed, center, dims, box_yaw: float, extents, direction, centroid) -> np.ndarray:
    """``placed`` (a robot in the air's model-aware centre) moved across the view toward the points' mean
    ``centroid``, by how much of the model's width across the view the seen box misses: not at all where it
    spans the model, fully where it misses :data:`ACROSS_MEAN_SHARE` of it or more, linearly in between.

    Across the view nothing is laid behind a seen face (:func:`place_model`'s ``along_view``): the centre
    there is the seen box's, the middle of its two outermost returns. A drone's sparse views catch a few
    strips of it, whose extremes are an accident of where the scan pattern fell; their mean is steadier
    (Tello under the Avia, smoothed: across the view 1.20 -> 1.01 cm rms, 1.64 -> 1.50 cm). Where the seen
    box spans the model its centre is the better one: taken always, the mean cost the X500 (its arms' and
    body's returns are not spread evenly) 1.74 -> 2.29 cm. Widths across the view are the boxes' extents
    projected on the horizontal normal to the view (the seen box's yaw is any for a drone's few points, the
    model's extents are laid along the same axes)."""
    got = None if centroid is None else across_share(dims, box_yaw, extents, direction)
    if got is None:
        return placed
    across, _, share = got
    off = float((np.asarray(centroid, np.float64) - np.asarray(center, np.float64)) @ across)
    return np.asarray(placed, np.float64) + share * off * across
