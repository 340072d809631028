"""Partial views: what the sensors can see of a robot's model where a cluster lies (issue 10, item 3).

The model errors of :mod:`.errors` compare a cluster's box with the model's whole box. A sensor never sees
the whole robot: a spinning LiDAR level with a Turtlebot 5 m away sees the near half of its round side and
nothing of its top, so the robot's boxes are (0.31, 0.13, 0.33) m against a model of (0.354, 0.354, 0.354)
and fit it at 0.6, worse than the 0.5 that makes a track the robot: it was never selected, never found by
its shape, never filled offline. Loosening those limits instead lets other things be the robot.

So each cluster is also compared with the **visible part** of the model placed where the cluster lies: the
extents of the faces the sensors can see of it (:meth:`PartViews.extents`), and this *part error* counts
where it is lower than the whole-box error. It does not widen what may be the robot:

* a cluster is a part of the model only if its extents lie within the model's (sorted horizontal extents and
  height, each up to ``tolerance`` over): a wall, a person, a table with its legs are never parts of a robot;
* the visible part is the model's, at the cluster's position and range: a round robot seen from the side
  shows the arc facing the sensor, up to the tangent points or, where those are seen at a grazing angle
  (closer than ``FULL_FACE_ANGLE`` to edge-on, where a LiDAR's returns thin out), to that angle: about 0.94
  of its diameter across the view and a third of its radius along it; a box its full sides except the one
  seen edge-on; both their full horizontal extents where the sensor looks down on the top face, or up at the
  bottom of a robot in the air (a ToF camera high in a corner: the part error is then the whole-box error).
  A thin slice of the right width and height on the robot's side fits its visible part at about 0.05-0.15;
  a slice of something else of the robot's width (a chair's seat seen edge-on, a low box) fits it no better
  than it fits the whole robot.

Heights are compared with the floor-extended box where the cluster has one (a ground robot's lowest
centimetres are cut with the floor, and a LiDAR's lowest ring on it lies higher still): the visible part of a
ground robot reaches from the floor to its top ring, which lies at most one ring spacing below the model's
top.
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np

from rptrack.tracking.errors import DEFAULT_MIN_DIM, static_error, static_error_matrix
from rptrack.types import Cluster, RobotModel

__all__ = ["PartHistory", "PartViews", "cluster_shape_error", "shape_error"]

# Faces seen this many degrees or more off edge-on show their whole extent; closer to edge-on, a share of it
# (the beams that land on a face seen at a grazing angle are few and its far part is missing).
FULL_FACE_ANGLE = 20.0
_FULL = math.sin(math.radians(FULL_FACE_ANGLE))


def shape_error(dims, floor_dims, model_dims, min_dim: float = DEFAULT_MIN_DIM):
    """The static error of boxes against a model, each box counting with the better fit of itself and its
    floor-extended version (the same dims where there is none): a ground robot seen only from above."""
    d, f = np.asarray(dims, np.float64), np.asarray(floor_dims, np.float64)
    if d.ndim == 2 and f.shape == d.shape and np.shape(model_dims) == (3,):  # a frame's boxes: one native call each
        return np.minimum(static_error_matrix(d, model_dims, min_dim)[:, 0],
                          static_error_matrix(f, model_dims, min_dim)[:, 0])
    return np.minimum(static_error(dims, model_dims, min_dim), static_error(floor_dims, model_dims, min_dim))


def floor_or_own(c: Cluster) -> np.ndarray:
    """A cluster's floor-extended dims, or its own where it has none."""
    return np.asarray(c.dims if c.floor_dims is None else c.floor_dims, dtype=np.float64)


def cluster_shape_error(cluster: Cluster, model: RobotModel, min_dim: float = DEFAULT_MIN_DIM,
                        views: PartViews | None = None) -> float:
    """:func:`shape_error` of one cluster (its box, or its floor-extended box where it has one) against ``model``,
    or its part error (:class:`PartViews`) where that is lower and ``views`` are given."""
    dims, floor = np.asarray(cluster.dims, np.float64), floor_or_own(cluster)
    err = float(shape_error(dims, floor, model.dims, min_dim))
    if views is None:
        return err
    part = views.error(model, floor[None], np.asarray(cluster.center, np.float64)[None],
                       np.array([float(cluster.yaw)]), min_dim)
    return min(err, float(part[0]))


class PartViews:
    """The visible part of robot models as the sensors at ``viewpoints`` ((K, 3), the tracking frame) see it.

    ``tolerance`` (m): how far a part's extents may exceed the model's (range noise on its edges).
    """

    def __init__(self, viewpoints, tolerance: float = 0.05):
        vp = np.asarray(viewpoints, dtype=np.float64).reshape(-1, 3)
        if not len(vp) or not np.isfinite(vp).all():
            raise ValueError("partial views need at least one finite sensor position")
        if not (np.isfinite(tolerance) and tolerance >= 0):
            raise ValueError(f"tolerance must be a non-negative number of metres, got {tolerance!r}")
        self.viewpoints = vp
        self.tolerance = float(tolerance)

    def extents(self, model: RobotModel, centers, yaws, swapped: bool = False) -> np.ndarray:
        """(n, 3) extents of the part of ``model`` that the sensors see when it stands at each of ``centers``
        ((n, 3): the seen boxes' centres) with a box whose first axis has yaw ``yaws`` ((n,)): along that
        axis, across it, up. A box model has its length along that axis, or its width with ``swapped``.
        Several sensors: per axis the largest any of them sees."""
        centers = np.asarray(centers, np.float64).reshape(-1, 3)
        yaws = np.asarray(yaws, np.float64).reshape(-1)
        h = float(model.height)
        out = np.zeros((len(centers), 3))
        out[:, 2] = h
        for vp in self.viewpoints:
            d = vp[None, :] - centers  # toward the sensor
            rho = np.maximum(np.hypot(d[:, 0], d[:, 1]), 1e-6)
            # The sensor's height over the model's top, or under its bottom (a drone seen from below; a ground
            # robot's bottom is on the floor), the centre taken at mid-height: how far off edge-on that face is.
            off = np.maximum(np.abs(d[:, 2]) - 0.5 * h, 0.0)
            top = np.clip(off / np.hypot(rho, off) / _FULL, 0.0, 1.0)  # share of the top (bottom) face seen
            if model.shape == "cylinder":
                r = 0.25 * (float(model.length) + float(model.width))
                # The side is seen up to the tangent points, but its returns thin out toward them (a surface seen
                # closer than FULL_FACE_ANGLE to edge-on, as a box's face): the part seen well ends there.
                arc = np.minimum(np.arccos(np.clip(r / rho, 0.0, 1.0)), math.radians(90.0 - FULL_FACE_ANGLE))
                across = 2.0 * r * np.sin(arc)
                along = r * (1.0 - np.cos(arc))  # from the nearest point back to the arc's ends
                along = along + (2.0 * r - along) * top
                across = across + (2.0 * r - across) * top
                # Round: the box's axes say nothing; the sorted comparison takes the larger extent as across.
                ext = np.stack([np.maximum(across, along), np.minimum(across, along)], axis=1)
            else:
                ext = self._box_extents(model, d, yaws, top, swapped)
            out[:, :2] = np.maximum(out[:, :2], ext)
        return out

    @staticmethod
    def _box_extents(model: RobotModel, d: np.ndarray, yaws: np.ndarray, top: np.ndarray,
                     swapped: bool) -> np.ndarray:
        """A box model's seen extents along the box axes: each side spans its whole length when the face along
        it is seen ``FULL_FACE_ANGLE`` or more off edge-on, less toward edge-on (a face seen head-on leaves the
        depth behind it unseen); all of it where the top face is seen."""
        ln, w = (float(model.width), float(model.length)) if swapped else (float(model.length), float(model.width))
        c, s = np.cos(yaws), np.sin(yaws)
        u = d[:, :2] / np.maximum(np.hypot(d[:, 0], d[:, 1]), 1e-9)[:, None]
        along_axis = np.abs(u[:, 0] * c + u[:, 1] * s)  # |cos| of the view with the first axis
        across_axis = np.abs(-u[:, 0] * s + u[:, 1] * c)
        # The extent along axis 1 is shown by the faces whose normal is axis 2, seen as much as |u . axis 2|.
        vis1 = np.clip(across_axis / _FULL, 0.0, 1.0)
        vis2 = np.clip(along_axis / _FULL, 0.0, 1.0)
        vis1 = vis1 + (1.0 - vis1) * top
        vis2 = vis2 + (1.0 - vis2) * top
        return np.stack([ln * vis1, w * vis2], axis=1)

    def inside(self, model: RobotModel, dims) -> np.ndarray:
        """(n,) whether each box (n, 3: along, across, up) lies within the model's extents (sorted horizontal
        sides and height), each up to ``tolerance`` over."""
        d = np.asarray(dims, np.float64).reshape(-1, 3)
        horiz = np.sort(d[:, :2], axis=1)[:, ::-1]
        mh = np.sort(np.asarray(model.dims[:2], np.float64))[::-1]
        tol = self.tolerance
        return (horiz[:, 0] <= mh[0] + tol) & (horiz[:, 1] <= mh[1] + tol) & (d[:, 2] <= float(model.height) + tol)

    def error(self, model: RobotModel, floor_dims, centers, yaws, min_dim: float = DEFAULT_MIN_DIM) -> np.ndarray:
        """(n,) the part error of each cluster: the static error of its floor-extended box (its own where it has
        none) against the model's visible part where it stands (a box model's length along either of the seen
        box's axes, the better), inf where that box is not within the model's extents (not a part of it).

        Only the floor-extended box: a part of a ground robot reaches down to the floor, and a robot in the air
        (whose box, extended to the floor, is far taller than it) has no parts: its box exceeds its model
        because it is smeared over its motion (issue 10 item 4), not because the sensor sees only part of it."""
        floor = np.asarray(floor_dims, np.float64).reshape(-1, 3)
        out = np.full(len(floor), np.inf)
        ok = self.inside(model, floor)
        if not ok.any():
            return out
        centers = np.asarray(centers, np.float64).reshape(-1, 3)[ok]
        yaws = np.asarray(yaws, np.float64).reshape(-1)[ok]
        for swapped in (False,) if model.shape == "cylinder" else (False, True):
            seen = self.extents(model, centers, yaws, swapped)
            err = np.asarray(static_error(floor[ok], seen, min_dim), np.float64).reshape(-1)
            out[ok] = np.minimum(out[ok], err)
        return out


class PartHistory:
    """A track's clusters as partial views need them (centre, yaw, floor-extended dims), and their part errors
    per model, each cluster's computed once: the robot selection asks for every track's every frame."""

    def __init__(self, history: int):
        self.places: deque = deque(maxlen=history)  # (7,): centre, yaw, floor-extended dims
        self.count = 0  # clusters added so far
        self._errors: dict[str, tuple[int, deque]] = {}  # model name -> (count when computed, part errors)

    def add(self, cluster: Cluster):
        self.places.append(np.array([*np.asarray(cluster.center, np.float64), float(cluster.yaw),
                                     *floor_or_own(cluster)]))
        self.count += 1

    def errors(self, model: RobotModel, views: PartViews, min_dim: float = DEFAULT_MIN_DIM) -> np.ndarray:
        """The part errors of the kept clusters (oldest first) against ``model``."""
        done, errs = self._errors.get(model.name, (0, deque(maxlen=self.places.maxlen)))
        new = min(self.count - done, len(self.places))
        if new > 0:
            place = np.stack(list(self.places)[-new:])
            errs.extend(views.error(model, place[:, 4:], place[:, :3], place[:, 3], min_dim))
        self._errors[model.name] = (self.count, errs)
        return np.fromiter(errs, np.float64, len(errs))
