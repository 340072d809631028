"""A continuous cluster (a track): one object followed over frames, its clusters' dimensions and the model
errors the robot selection reads from them (paper 3.5). :mod:`.tracks` assigns clusters to tracks and tracks
to robots."""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field

import numpy as np

from rptrack.median import median
from rptrack.tracking import fleet as fleet_mod
from rptrack.tracking.errors import DEFAULT_MIN_DIM, static_error
from rptrack.tracking.partial import PartHistory, PartViews, shape_error
from rptrack.types import Cluster, RobotModel

__all__ = ["Track"]


@dataclass(eq=False)
class Track:
    """A continuous cluster: one object followed over frames.

    ``dims_history`` holds the (unsorted, unclamped) dimensions of every cluster given to the track, the
    newest last, bounded by ``config.model_error_history``; the mean model error is taken over it, so one
    odd box (partial view, merged with a person) does not decide whether the track is the robot.

    The ``updated``/``assigned``/``assigned_error``/``refound`` fields describe the current frame only and
    are reset at the start of every :meth:`TrackManager.update`.
    """

    id: int
    cluster: Cluster
    first_seen: float
    last_update: float
    dims_history: deque
    missed: int = 0  # frames missed while not yet valid
    valid: bool = False
    min_dim: float = DEFAULT_MIN_DIM
    updated: bool = False  # got a cluster this frame (creation, assignment or re-find)
    assigned: Cluster | None = None  # the cluster it got this frame
    assigned_error: float | None = None  # its continuous error (None for the creating cluster)
    refound: bool = False  # this frame's cluster came from re-finding
    floor_history: deque | None = None  # the clusters' floor-extended dims, beside dims_history
    points_history: deque | None = None  # the clusters' point counts, beside dims_history
    parts: PartHistory | None = None  # the clusters' places and part errors, beside dims_history (.partial)
    motion: fleet_mod.TrackMotion | None = None  # the box centre's filter (fleets: identity from motion)
    held: bool = False  # a fleet robot's ambiguous match, held on its prediction this frame
    split: bool = False  # this frame's cluster is a part of a merged cluster (tracking.fleet)
    weighted: bool = False  # the mean model error weighs each cluster by its points (tracking.point_weighted_error)
    remembered: int = 0  # clusters added to the history over the track's life
    best_errors: dict = field(default_factory=dict)  # model dims -> (lowest model error so far, remembered then)
    _errors: dict = field(default_factory=dict, repr=False)  # model dims -> (remembered then, kept errors)
    _usual: tuple[int, float] = field(default=(-1, 0.0), repr=False)  # (remembered then, usual_points)

    @classmethod
    def start(cls, track_id: int, cluster: Cluster, stamp: float, history: int,
              min_dim: float = DEFAULT_MIN_DIM, floor: bool = True, points: bool = True,
              motion: bool = False) -> Track:
        """A new track from its first cluster; ``floor``/``points`` keep the floor-extended dims and the
        point counts beside the dims (for ``tracking.floor_match`` and ``robot_min_point_share``); ``motion``
        filters its centre (tracks of fleets, :mod:`.fleet`)."""
        track = cls(id=track_id, cluster=cluster, first_seen=stamp, last_update=stamp,
                    dims_history=deque(maxlen=history), min_dim=min_dim,
                    floor_history=deque(maxlen=history) if floor else None,
                    points_history=deque(maxlen=history) if points else None,
                    parts=PartHistory(history),
                    motion=fleet_mod.TrackMotion() if motion else None)
        track._remember(cluster)
        if track.motion is not None:
            track.motion.update(stamp, cluster.center)
        track.updated = True
        track.assigned = cluster
        return track

    # The current cluster's state.
    @property
    def center(self) -> np.ndarray:
        return self.cluster.center

    @property
    def dims(self) -> np.ndarray:
        return self.cluster.dims

    @property
    def yaw(self) -> float:
        return self.cluster.yaw

    @property
    def n_points(self) -> int:
        return self.cluster.n_points

    def apply(self, cluster: Cluster, stamp: float, error: float | None = None, refound: bool = False):
        """Make ``cluster`` the track's current cluster at ``stamp`` and add its dimensions to the history."""
        self.cluster = cluster
        self.last_update = stamp
        self._remember(cluster)
        self.updated = True
        self.assigned = cluster
        self.assigned_error = None if error is None else float(error)
        self.refound = refound
        if self.motion is not None:
            self.motion.update(stamp, cluster.center)

    def _remember(self, cluster: Cluster):
        self.remembered += 1
        dims = np.array(cluster.dims, dtype=np.float64, copy=True)
        self.dims_history.append(dims)
        if self.points_history is not None:
            self.points_history.append(int(cluster.n_points))
        if self.parts is not None:
            self.parts.add(cluster)
        if self.floor_history is not None:
            floor = cluster.floor_dims
            self.floor_history.append(dims if floor is None else np.array(floor, dtype=np.float64, copy=True))

    @property
    def usual_points(self) -> float:
        """The median point count of the track's clusters (0 before any), worked out once per cluster added: the
        assignment and the re-find ask for it several times a frame."""
        if self._usual[0] != self.remembered:
            self._usual = (self.remembered, median(self.points_history) if self.points_history else 0.0)
        return self._usual[1]

    def mean_model_error(self, model: RobotModel | np.ndarray, last: int | None = None,
                         views: PartViews | None = None) -> float:
        """Mean static error (Equation 5's ``E_s``) of the kept cluster dimensions against ``model`` (of the
        ``last`` ones only, where given).

        Where clusters carry floor-extended dims (a ground robot seen only from above: its box reaches down
        to the floor), each cluster counts with the better fitting of its two boxes; with ``views`` (and a
        model, not bare dims), with its part error where that is lower (:mod:`.partial`).
        """
        model_dims = model.dims if isinstance(model, RobotModel) else np.asarray(model, dtype=np.float64)
        if not self.dims_history:
            return math.inf
        err = self._shape_errors(model_dims)
        if views is not None and isinstance(model, RobotModel) and self.parts is not None \
                and len(self.parts.places) == len(err):
            err = np.minimum(err, self.parts.errors(model, views, self.min_dim))
        weights = None
        if self.weighted and self.points_history is not None and len(self.points_history) == len(err):
            weights = np.asarray(self.points_history, np.float64)  # a box of few points says less of the shape
        if last is not None:
            err = err[-last:]
            weights = None if weights is None else weights[-last:]
        return float(np.mean(err) if weights is None or not weights.sum() else np.average(err, weights=weights))

    def _shape_errors(self, model_dims: np.ndarray) -> np.ndarray:
        """The kept clusters' model errors (oldest first; each the better of its box and its floor-extended box),
        each cluster's computed once per model: the robot selection asks for every track's every frame."""
        key = tuple(np.asarray(model_dims, np.float64).round(9))
        done, errs = self._errors.get(key, (0, deque(maxlen=self.dims_history.maxlen)))
        new = min(self.remembered - done, len(self.dims_history))
        floor = self.floor_history is not None and len(self.floor_history) == len(self.dims_history)
        if new == 1:  # the usual case, a frame's one new cluster: the one-box path, the same bits
            err = static_error(self.dims_history[-1], model_dims, self.min_dim)
            errs.append(min(err, static_error(self.floor_history[-1], model_dims, self.min_dim)) if floor else err)
        elif new > 0:
            dims = np.stack(list(self.dims_history)[-new:])
            if floor:
                errs.extend(shape_error(dims, np.stack(list(self.floor_history)[-new:]), model_dims, self.min_dim))
            else:
                errs.extend(static_error(dims, model_dims, self.min_dim))
        self._errors[key] = (self.remembered, errs)
        return np.fromiter(errs, np.float64, len(errs))

    def best_model_error(self, model: RobotModel, views: PartViews | None = None) -> float:
        """The lowest model error of any of the track's clusters over its whole life (not only the kept history):
        whether it ever showed the robot's whole shape (``tracking.acquire_max_error``), or with ``views`` the
        whole part of it the sensors can see where it stood (:mod:`.partial`)."""
        key = (tuple(np.round(model.dims, 6)), model.shape)
        best, at = self.best_errors.get(key, (math.inf, 0))
        new = min(self.remembered - at, len(self.dims_history))
        if new > 0:
            err = self._shape_errors(model.dims)[-new:]
            if views is not None and self.parts is not None and len(self.parts.places) == len(self.dims_history):
                err = np.minimum(err, self.parts.errors(model, views, self.min_dim)[-new:])
            best = min(best, float(np.min(err)))
            self.best_errors[key] = (best, self.remembered)
        return best

    def _begin_frame(self):
        self.updated = False
        self.assigned = None
        self.assigned_error = None
        self.refound = False
        self.held = False
        self.split = False
