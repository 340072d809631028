"""Model parts: a ground robot's own points where it merged with something beside it (issue 10, item 3).

Region growing joins whatever lies within its radius (0.2 m): a robot passing a chair or a table's leg a
few centimetres away becomes one cluster with it. That cluster is no part of the robot (it is taller or
wider than the model, :mod:`.partial`), and where the neighbour is background the merged component is
not even valid, so the robot has no cluster at all, and re-finding grows into the chair again. Measured on
spinning_far_turtlebot, those passes lost 18 of every 100 frames and put poses up to 20 cm off.

The robot's points are then taken from the model's box where the robot is (its estimator's prediction
live, the neighbouring frame's cluster when filling), ``partial_tolerance`` wider, less every point that
stands under something rising above the model's top (:func:`rptrack.pipeline.clusters.model_part`): a
chair or a table leg rises above a Turtlebot, the robot does not. What is left must be a part of the robot
(within its extents, below ``robot_max_shape_error``), and it is taken at full resolution as a refined
cluster is. A wall or a chair cropped to the model's box leaves nothing (all of it stands under its own
upper part), so a crop never makes something else look like the robot.

Only robots standing on the floor and never seen in the air: a drone's box exceeds its model because it is
smeared over its motion, and cropping it to a prediction would pull it back to where it was (offline, a
Tello filled back to its take-off: tracked 90.8 -> 86.7%, max error 6.7 -> 11.9 cm without this rule).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from rptrack.config import TrackerConfig
from rptrack.pipeline.clusters import model_part
from rptrack.tracking.partial import PartViews, cluster_shape_error, floor_or_own
from rptrack.types import Cluster, RobotModel

__all__ = ["ModelParts"]

FloorFn = Callable[[np.ndarray, np.ndarray, RobotModel], "float | None"]  # centre height on the floor, or None
FloorDimsFn = Callable[[list], None]  # sets clusters' floor-extended dims


class ModelParts:
    """A robot's part of its model's box (see the module docstring), for the tracker's three uses: a robot's
    cluster this frame (:meth:`measured`), re-finding it (:meth:`refound`) and filling a frame (:meth:`filled`).

    ``estimators``: the robots' estimators (robot name -> :class:`~rptrack.tracking.estimate.RobotEstimator`:
    where each predicts its robot, whether it was seen in the air); ``on_floor``: the centre height of a robot
    standing on the floor at a box, or None; ``floor_dims``: the tracker's floor extension of clusters (None
    where ``tracking.floor_match`` is off).
    """

    def __init__(self, views: PartViews, config: TrackerConfig, estimators: dict, on_floor: FloorFn,
                 floor_dims: FloorDimsFn | None):
        self.views = views
        self.config = config
        self.estimators = estimators
        self.on_floor = on_floor
        self.floor_dims = floor_dims

    def is_part(self, cluster: Cluster, model: RobotModel) -> bool:
        """Whether ``cluster`` lies within the model's extents and is robot-shaped (below
        ``robot_max_shape_error``, counting its part error)."""
        cfg = self.config.tracking
        if not self.views.inside(model, floor_or_own(cluster))[0]:
            return False
        return cluster_shape_error(cluster, model, cfg.min_box_dim, self.views) < (cfg.robot_max_shape_error or np.inf)

    def measured(self, points: np.ndarray, cluster: Cluster, model: RobotModel, yaw: float,
                 stamp: float) -> Cluster:
        """The robot's (refined) cluster of this frame, or its model part where the cluster is none of it."""
        if self.is_part(cluster, model):
            return cluster
        return self._part(points, model, self._predicted(model, stamp, yaw), stamp) or cluster

    def refound(self, points: np.ndarray, found: Cluster | None, model: RobotModel, yaw: float,
                stamp: float) -> Cluster | None:
        """What re-finding the robot found (``found``, or None), or its model part where that is none of it."""
        if found is not None and self.is_part(found, model):
            return found
        return self._part(points, model, self._predicted(model, stamp, yaw), stamp) or found

    def filled(self, points: np.ndarray, found: Cluster, model: RobotModel, near: Cluster, stamp: float) -> Cluster:
        """A filled frame's (refined) cluster, or the model part around the neighbouring frame's cluster
        ``near`` (standing on the floor where it does) where the found one is none of it."""
        if self.is_part(found, model):
            return found
        center = np.array(near.center, np.float64)
        z = self.on_floor(center, np.asarray(near.dims, np.float64), model)
        center[2] = center[2] if z is None else z
        side = max(float(model.length), float(model.width))
        box = Cluster(center=center, dims=np.array([side, side, float(model.height)]), yaw=float(near.yaw),
                      n_points=0, stamp=stamp)
        return self._part(points, model, box, stamp) or found

    def _predicted(self, model: RobotModel, stamp: float, yaw: float) -> Cluster | None:
        return self.estimators[model.name].predicted(stamp, yaw)

    def _part(self, points: np.ndarray, model: RobotModel, box: Cluster | None, stamp: float) -> Cluster | None:
        if box is None or self.estimators[model.name].flown or self.on_floor(box.center, box.dims, model) is None:
            return None  # a robot in the air (or one seen there: a drone, standing before it takes off): its box
            # exceeds its model by its smear over its motion, not by a neighbour it merged with
        cfg = self.config
        tol = cfg.tracking.partial_tolerance
        box.dims = np.asarray(box.dims, np.float64) + 2.0 * tol
        top = float(box.center[2] + 0.5 * box.dims[2])
        part = model_part(points, box, top, tol, cfg.clusters.radius, cfg.clusters.box_method, stamp)
        if part is None:
            return None
        if self.floor_dims is not None:
            self.floor_dims([part])
        return part if self.is_part(part, model) else None
