"""From a robot's cluster to its published pose: model-aware centre, heading, motion filter, smoothing.

One :class:`RobotEstimator` per robot. :meth:`~RobotEstimator.measure` runs once per frame in which the
robot was found; live use publishes what it returns (the forward filter). For a recording,
:meth:`~RobotEstimator.smoothed` runs the RTS smoother over everything measured and re-derives the
headings from the smoothed velocities, which no longer lag the motion.

The ``paper`` profile switches all of it off: the pose is then the refined box's centre and yaw.

A heading that nothing shows is not guessed: the pose's ``yaw`` is then nan (the TUM writer puts the
identity quaternion and says so in the file's header, the velocity file has nan). That is the case

* for a robot in the air (its box does not reach down to the floor): a drone's box shows no yaw, and it
  need not fly where it faces, so the direction of travel (which the velocity file has) is not its heading;
* before a robot's first clear motion (a round robot's box says nothing; a rectangular one's leaves front
  and back open), live and offline: the first heading of a stretch is published only once the robot moves
  in a steady direction (:class:`_FirstHeading`; the first live pose must not be a box's random axis).

Once a ground robot has a heading, frames that show none (standing, turning in place) hold it live; the
offline pass interpolates between stretches of driving.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, fields, replace

import numpy as np

from rptrack.config import TrackerConfig
from rptrack.pipeline.model_fit import (
    HeadingConfig,
    HeadingEstimator,
    angle_diff,
    near_face_noise,
    place_model,
    view_direction,
)
from rptrack.pipeline.shape_fit import ShapeFit, ShapeTrust, fit_shape, noise_hides_shape, range_noise
from rptrack.tracking import motion
from rptrack.tracking.across import across_middle as _across_middle
from rptrack.tracking.across import across_share
from rptrack.tracking.errors import static_error
from rptrack.types import Cluster, Pose, RobotModel

__all__ = ["RobotEstimator"]

HEADING_RUN_GAP = 0.5  # s without a heading that ends a stretch of driving (offline heading smoothing)
FIT_RATE = 0.05  # weight of each frame in the running mean of a robot's model error
FIRST_HEADING_FRAMES = 3  # moving frames in a steady direction before a stretch's first heading is taken
FIRST_HEADING_SPREAD = math.radians(20.0)  # how far their directions of motion may lie from the latest
UNOBSERVED = float("nan")  # the yaw of a pose whose heading was not observed
LIFT_MARGIN = 0.03  # m: a box this far above the floor cut and the standing model's top is in the air ...
LIFT_HEIGHT_SHARE = 0.9  # ... where it spans this share of the model's height (RobotEstimator._lifted)
FIT_PRIOR_POSITION = 0.1  # m: the model fit's prior about its start (rust/fit.rs, fit_pose's default)
PARTIAL_STD = 1.0  # noise of a flying robot's model-aware centre per metre of the model it misses along an axis
PARTIAL_FLOOR = 2.0  # ... and at least this many range-noise widths where it misses nothing (its faces are noisy)
MERGE_HEIGHT_SHARE = 0.2  # a box this much taller than the model is a merge, not the robot (_merged_taller)
FloorFn = Callable[[np.ndarray, np.ndarray, RobotModel], "np.ndarray | None"]


@dataclass
class _Measured:
    """What one frame measured, kept for the offline smoother."""

    pose: Pose
    box_yaw: float
    box_dims: np.ndarray
    airborne: bool = False


def _from_section(cls, section):
    """``cls`` (a dataclass of constants) with every field the pydantic ``section`` also has taken from it:
    a constant exposed in the configuration is set there, the others keep their dataclass default."""
    names = {f.name for f in fields(cls)}
    return cls(**{k: v for k, v in section.model_dump().items() if k in names})


def motion_config(config: TrackerConfig) -> motion.MotionConfig:
    return _from_section(motion.MotionConfig, config.motion)


def heading_config(config: TrackerConfig) -> HeadingConfig:
    return _from_section(HeadingConfig, config.motion)


class RobotEstimator:
    """One robot's pose estimation after clustering (see the module docstring)."""

    def __init__(self, model: RobotModel, config: TrackerConfig, history: bool = True):
        self.model = model
        self.config = config
        self.history = history
        self._motion = motion_config(config)
        self.heading = HeadingEstimator(model, heading_config(config))
        on = config.motion.filter
        self.filter = motion.MotionFilter(self._motion, keep_history=history) if on else None
        self.yaw_filter = motion.YawFilter(self._motion, keep_history=history) if on else None
        self.measured: list[_Measured] = []
        self._last_stamp: float | None = None
        self._last_pose: Pose | None = None  # the latest pose measured (the forward filter's)
        self.flown = False  # measured in the air at least once since the last reset (a drone)
        self._usual_fit: float | None = None  # running mean of this robot's model error
        self._last_yaw: float | None = None  # the last heading published live
        self._first_heading = _FirstHeading()
        self._floor: float | None = None  # the centre height of the latest frame on the floor
        # A mesh is the robot's own surface: only residuals twice the limit (the wrong mesh or scale) set it aside.
        self.shape_trust = ShapeTrust(config.refine.fit_max_residual * (2.0 if model.shape == "mesh" else 1.0))

    def reset(self):
        self.heading.reset()
        self.shape_trust.reset()
        if self.filter is not None:
            self.filter.reset()
            self.yaw_filter.reset()
        self.measured = []
        self._last_stamp = None
        self._last_pose = None
        self.flown = False
        self._usual_fit = None
        self._last_yaw = None
        self._first_heading = _FirstHeading()
        self._floor = None

    def measure(self, stamp: float, cluster: Cluster, track_id: int, on_floor: FloorFn,
                viewpoints=None) -> Pose:
        """The pose published for this frame's ``cluster`` of the robot (the refined one)."""
        cfg = self.config
        center = np.asarray(cluster.center, np.float64)
        dims = np.asarray(cluster.dims, np.float64)
        if self._last_stamp is not None and stamp - self._last_stamp > cfg.motion.max_gap:
            self.heading.reset()  # unseen for a while: it may have turned
            self._last_yaw = None
        self._last_stamp = stamp
        position = center
        box_yaw = float(cluster.yaw)
        floor = on_floor(center, dims, self.model)
        if floor is not None and self._lifted(center, dims, floor, on_floor):
            floor = None  # a drone taking off or landing: near the floor, not on it
            standing = None
        else:
            standing = None if floor is not None or cfg.refine.floor_contact is None else \
                self._standing(center, dims, on_floor)
        airborne = floor is None and cfg.refine.floor_contact is not None and standing is None
        sigma = range_noise(self.config, center, viewpoints) if airborne else 0.0  # used for a robot in the air only
        if airborne and self._merged_taller(dims, sigma):
            airborne, floor = False, self._floor  # on the floor where it stood, beside something taller
        if floor is not None:
            self._floor = floor
        extents = direction = None
        placed = position  # the model-aware centre published where no fit is used
        if cfg.refine.centring in ("model", "fit"):
            extents = self.heading.model_extents(box_yaw, dims)
            direction = view_direction(center, viewpoints)
            position = place_model(center, dims, box_yaw, extents, direction, cfg.refine.full_shift_angle,
                                   along_view=airborne)
            if airborne and cluster.centroid is None and cluster.points is not None and len(cluster.points):
                # Kept on the cluster: the offline pass measures it again after the fit let its points go.
                cluster.centroid = np.asarray(cluster.points, np.float64).mean(axis=0)
            placed = self._placed(center, dims, box_yaw, extents, direction, airborne, sigma, position,
                                  cluster.centroid)
        self.flown = self.flown or airborne
        if floor is None and standing is not None and cfg.refine.centring == "fit":
            floor = standing  # a ground robot seen only from above still stands on the floor
        if floor is not None:
            position = np.array([position[0], position[1], floor])
            placed = np.array([placed[0], placed[1], floor])
        extra: dict = {"box_yaw": box_yaw}
        heading_dims = dims  # what the heading reads the box's axes with
        fit = self._fit(cluster, extents, position, box_yaw, floor is None, viewpoints) \
            if cfg.refine.centring == "fit" else None
        position = placed
        if fit is not None:
            position = fit.position if floor is None else np.array([fit.position[0], fit.position[1], floor])
            if self.model.shape == "box":
                # The fitted box's axis is the heading's axis (shape_fit), labelled as the seen box's sides are
                # (which one is first), which the heading reads with the seen dims.
                box_yaw += (fit.yaw - box_yaw + 0.25 * math.pi) % (0.5 * math.pi) - 0.25 * math.pi
            elif self.model.shape == "mesh":
                # A mesh is the robot's own surface: its fitted x axis is the robot's length, whatever the seen
                # box shows (a nearly square robot's box cannot tell its length from its width).
                box_yaw, heading_dims = fit.axis_yaw, self.model.dims
            extra["fit"] = {"rms": fit.rms, "inliers": fit.inliers, "points": fit.n_points, "yaw": fit.yaw,
                            "yaw_std": math.sqrt(max(float(fit.covariance[3, 3]), 0.0)),
                            "normalized_rms": fit.normalized_rms, "skew": fit.skew}
        raw = position
        velocity, velocity_std = None, 0.0
        extra["raw_position"] = raw
        if self.filter is not None:
            if airborne:
                self.filter.flying = True  # from now on (rptrack.tracking.motion.MotionFilter)
            std, cov = self._noise(cluster, dims, box_yaw, extents if fit is None else None, fit, airborne, sigma,
                                   direction)
            step = self.filter.update(stamp, raw, std, cov)
            position, velocity, velocity_std = step.position, step.velocity, _horizontal_std(step.covariance)
            extra.update(accepted=step.accepted, std=std, segment=step.segment)
        yaw = self._yaw(stamp, box_yaw, heading_dims, velocity, velocity_std, airborne)
        pose = Pose(stamp=stamp, robot=self.model.name, position=np.asarray(position, np.float64), yaw=yaw,
                    dims=dims, track_id=track_id, n_points=int(cluster.n_points), velocity=velocity, extra=extra)
        if self.history:
            self.measured.append(_Measured(pose, box_yaw, heading_dims, airborne))
        self._last_pose = pose
        return pose

    def _merged_taller(self, dims, sigma: float) -> bool:
        """Whether a box that neither stands on the floor nor hangs from a seen top that would is the robot,
        never yet in the air, merged with something taller beside it rather than the robot lifted: it is taller
        than the model by more than :data:`MERGE_HEIGHT_SHARE` of its height and four range-noise widths, and
        the robot stood on the floor before. A person passing Pepper made a 1.52 m box whose bottom the
        person's legs hid: taken as in the air, Pepper's filter ran as a drone's from then on (9 cm off)."""
        h = float(self.model.height)
        return (not self.flown and self._floor is not None
                and float(dims[2]) > h + max(MERGE_HEIGHT_SHARE * h, 4.0 * sigma))

    def _placed(self, center, dims, box_yaw: float, extents, direction, airborne: bool, sigma: float,
                position, centroid=None) -> np.ndarray:
        """The model-aware centre published where no fit is used: ``position`` (:func:`place_model`'s), for a
        robot in the air with its seen near faces moved back by the range noise that put them in front of it
        (:func:`near_face_noise`) and, across the view, moved toward its points' mean ``centroid`` where the
        seen box misses much of the model's width there (:func:`_across_middle`). The fit starts from
        ``position``: those biases are the placement's, not the fit's."""
        if direction is None or not airborne:
            return position
        placed = place_model(center, dims, box_yaw, extents, direction, self.config.refine.full_shift_angle,
                             along_view=True, near_noise=near_face_noise(sigma))
        return _across_middle(placed, center, dims, box_yaw, extents, direction, centroid)

    def predicted(self, stamp: float, box_yaw: float) -> Cluster | None:
        """The model's box where the latest pose (moved on by its velocity) puts the robot at ``stamp``: a square
        of the model's longer side (its heading may be off) about ``box_yaw``, its height. None before a pose or
        after ``motion.max_gap`` without one."""
        last = self._last_pose
        if last is None or not stamp - last.stamp <= self.config.motion.max_gap:
            return None
        center = np.asarray(last.position, np.float64)
        if last.velocity is not None and np.isfinite(last.velocity).all():
            center = center + np.asarray(last.velocity, np.float64) * (stamp - last.stamp)
        side = max(float(self.model.length), float(self.model.width))
        return Cluster(center=center, dims=np.array([side, side, float(self.model.height)]), yaw=float(box_yaw),
                       n_points=0, stamp=stamp)

    def _fit(self, cluster: Cluster, extents, start, box_yaw: float, free_z: bool, viewpoints) -> ShapeFit | None:
        """The model fit of the cluster's points, made once per cluster: the offline pass measures the same
        clusters again and reuses it. The points are let go once fitted (a recording's clusters are kept).
        None where the sensor's noise at the robot hides its shape (:func:`noise_hides_shape`)."""
        if cluster.fit is None and cluster.points is not None \
                and noise_hides_shape(self.model, range_noise(self.config, start, viewpoints)):
            cluster.fit, cluster.points = False, None
            self.shape_trust.hidden += 1
        if cluster.fit is None and cluster.points is not None:
            cluster.fit = fit_shape(cluster.points, self.model, extents, start, box_yaw, viewpoints, free_z,
                                    self.config) or False
            cluster.points = None
        if not cluster.fit or not self.shape_trust.use(cluster.fit):
            return None
        return cluster.fit

    def _standing(self, center, dims, on_floor: FloorFn) -> float | None:
        """For a box that does not reach the floor: the centre height of a ground robot seen only from above
        (the model's box hung from the seen top stands on the floor), or None for a robot in the air (nothing
        then shows which way it faces, module docstring). A robot that has flown is in the air where its top
        lies :data:`LIFT_MARGIN` above the standing model's (a drone climbing through its first 10 cm)."""
        h = float(self.model.height)
        top = float(center[2]) + 0.5 * float(dims[2])
        hung = np.array([float(center[0]), float(center[1]), top - 0.5 * h])
        standing = on_floor(hung, np.array([float(dims[0]), float(dims[1]), h]), self.model)
        if standing is not None and self.flown and top > standing + 0.5 * h + LIFT_MARGIN:
            return None
        return standing

    def _lifted(self, center, dims, floor: float, on_floor: FloorFn) -> bool:
        """Whether a box the floor test takes as standing is a robot lifted off the floor (a drone taking off or
        about to land, ``refine.floor_contact`` above it): the seen box spans the model's height
        (:data:`LIFT_HEIGHT_SHARE`), its top lies above the model's standing on the floor and its bottom above
        the floor cut, both by more than :data:`LIFT_MARGIN`. A ground robot's top never reaches above its
        height but by its noise, and then its box is a partial view of it (a ToF camera's Turtlebot seen 80 %
        of its height, 3.4 cm above it), or a merge with something taller, whose bottom is on the floor; so
        only a robot in the air passes. Before, a drone was held on the floor until 10 cm up (10 cm low in z).
        Once the robot has flown, its bottom alone decides (a sparse LiDAR often misses a drone's top)."""
        contact = self.config.refine.floor_contact
        if contact is None or contact <= LIFT_MARGIN:
            return False
        top, h = float(center[2]) + 0.5 * float(dims[2]), float(self.model.height)
        if not self.flown and (top <= floor + 0.5 * h + LIFT_MARGIN or float(dims[2]) < LIFT_HEIGHT_SHARE * h):
            return False
        # The floor test with the box raised by contact - margin: whether its bottom is above cut + margin.
        probe = np.array([float(center[0]), float(center[1]), float(center[2]) + contact - LIFT_MARGIN])
        return on_floor(probe, dims, self.model) is None

    def _noise(self, cluster: Cluster, dims, box_yaw: float, extents, fit: ShapeFit | None,
               airborne: bool, sigma: float = 0.0, direction=None) -> tuple[np.ndarray | float, np.ndarray | None]:
        """The measurement noise of this frame's position for the motion filter: ``(std, covariance)``.

        The isotropic part is :func:`motion.measurement_std` (where a fit measured the position, without
        its point-count term); a fit's position covariance (x, y, z) is added as it is: a drone seen from one
        side is measured well along the view, hardly across it (the fit's prior there), and the largest
        variance on every axis, as before, made the smoother overshoot where a Tello turns back (5-6 cm);
        ground robots' RMSE stayed the same. For a robot in the air the noise is also known per direction:

        * its height is measured directly, by the seen box's vertical extent (or the fit): its noise is the
          points' spread and how far the seen height is from the model's, not the box's size error in the
          horizontal, which is large for a drone's few points and made the smoother lag at take-off;
        * where a fit could not see (across the view), its covariance is its prior's, 10 cm about its start;
          but that start, the model-aware box (along the view), is itself measured by the points' spread:
          that replaces the prior (:func:`_start_for_prior`; a Tello turning back overshot less, max 5.8 ->
          5.0 cm);
        * a model-aware box (``extents``: no fit) that sees only part of the model places its centre by
          assumption along each axis it sees short, so the centre is uncertain there by up to the missing
          extent (:data:`PARTIAL_STD` of it): a drone's partial views, whose low box error made them the
          most trusted, pulled the X500's smoothed path 10 cm along the line of sight. Where it misses
          nothing it is still known only to the range noise ``sigma`` (its faces are the returns' noisy
          extremes): :data:`PARTIAL_FLOOR` noise widths at least. Without that floor, the X500's frames whose
          noise had widened the seen box to the model's depth (13 mm toward the sensor) counted as all but exact
          and outweighed the others. Across the view, where its centre is its points' mean
          (:func:`_across_middle`), only the seen box's share of it is uncertain by the width missed there,
          for a robot whose shape the noise hides (:func:`noise_hides_shape`: its returns scatter over it as
          over a solid box, and their mean is its middle): a Tello's sparse views, 3-4 cm off across, had
          10-15 cm of noise there, and the smoother cut its turns (Tello pair, the second: 1.87 -> 1.78 cm,
          max 5.34 -> 5.25 cm; at --integrate 0.1 1.67 -> 1.61 cm). An X500's returns follow its arms and
          body, not its box: its points' mean is no better there than its box (taken so, 1.69 -> 2.11 cm).

        A ground robot's fit has its prior replaced by its start's noise too: a Tello standing before take-off
        is seen on its prop discs' tops, which say nothing of x and y, and its clean frames' covariance was the
        prior's 10 cm while a fit of the floor's noisy returns beside it, 16 cm off, was trusted to 2 cm
        (Tello mesh: 2.06 -> 1.86 cm, max 5.70 -> 5.22 cm; the Turtlebot's and cart's fits are constrained by
        their points, and the same to 0.01 cm). A ground robot's height is the floor's, and its missing
        extents are mostly its shape (a humanoid's box is its arms' reach), not a frame's error (the
        partial-view term made Pepper 2.0 -> 3.3 cm).
        """
        cfg = self._motion
        n = int(cluster.n_points)
        # A model-aware box in the air: its steady error (a partial view) is counted per axis below.
        steady = not (airborne and fit is None and extents is not None)
        std = motion.measurement_std(n, self._excess_fit(dims, steady), cfg, fit_var=None if fit is None else 0.0)
        cov = None if fit is None else _start_for_prior(np.asarray(fit.covariance, np.float64)[:3, :3],
                                                        motion.measurement_std(n, 0.0, cfg) ** 2)
        if not airborne:
            return std, cov
        seen_off = 0.5 * (float(dims[2]) - float(self.model.height))
        std_z = math.sqrt(cfg.base_std**2 + cfg.point_std**2 / max(n, 1) + seen_off**2)
        std = np.array([std, std, min(std, std_z)])
        if fit is not None or extents is None:
            return std, cov
        missing = np.maximum(np.asarray(extents, np.float64) - np.asarray(dims, np.float64), 0.0)
        if cluster.centroid is not None and noise_hides_shape(self.model, sigma):
            across = across_share(dims, box_yaw, extents, direction)
            if across is not None:
                # Across the view its centre is the points' mean by this share (_across_middle): only the
                # seen box's centre, by the rest, is uncertain by the width it misses there.
                axis, share = int(np.argmax(across[1])), across[2]
                missing[axis] *= 1.0 - share
        cy, sy = math.cos(box_yaw), math.sin(box_yaw)
        axes = np.array([[cy, sy, 0.0], [-sy, cy, 0.0], [0.0, 0.0, 1.0]])
        return std, axes.T @ np.diag((PARTIAL_STD * missing) ** 2 + (PARTIAL_FLOOR * sigma) ** 2) @ axes

    def _excess_fit(self, dims, steady: bool = True) -> float:
        """How much worse than usual this box fits the robot's model: the fit error of the noise model.

        A robot's boxes differ from its datasheet by a steady amount that depends on the sensor (a small
        drone's integrated cloud is always flat and partial); that says little about a single measurement,
        so it counts for a sixth (``steady``). A box that suddenly fits much worse (a merge with a person
        walking past, a half-occluded robot) says much, and its excess over the usual counts fully.

        Without ``steady`` (a robot in the air placed by its model-aware box) the steady part does not count:
        there the partial view's uncertainty is the missing extent along each axis (:meth:`_noise`'s
        covariance), and the sixth of its box error counted it again on every axis, 4-5 cm whatever the
        returns: a Tello's 200-return views (their centres 0.2-1 cm off) were trusted like its 10-return
        ones (3-6 cm off). Without it, Tello pair 1.13 -> 1.06 and 1.93 -> 1.87 cm (max 5.72 -> 5.34 cm),
        the Tello at --integrate 0.1 1.78 -> 1.70 cm; the others within 0.02 cm.
        """
        fit = float(static_error(dims, self.model.dims, self.config.tracking.min_box_dim))
        usual = fit if self._usual_fit is None else self._usual_fit
        self._usual_fit = usual + FIT_RATE * (min(fit, usual + 1.0) - usual)
        return float(np.hypot(max(fit - usual, 0.0), fit / 6.0 if steady else 0.0))

    def _yaw(self, stamp: float, box_yaw: float, dims, velocity, velocity_std: float, airborne: bool) -> float:
        """The published heading of this frame, or :data:`UNOBSERVED` (module docstring)."""
        if self.config.motion.heading == "box":
            return box_yaw
        if airborne:
            return UNOBSERVED
        heading = self._first_heading(self.heading, box_yaw, dims, velocity, velocity_std, stamp, learn=True,
                                      first=self._last_yaw is None)
        if heading is None:
            # Nothing shows the heading this frame (a round robot standing or turning in place): hold the last
            # one rather than let the filter run on with its last rate (the offline pass interpolates instead);
            # before the first one there is nothing to hold.
            return UNOBSERVED if self._last_yaw is None else self._last_yaw
        if self.yaw_filter is None:
            self._last_yaw = heading
        else:
            self._last_yaw = float(self.yaw_filter.update(stamp, heading, self._heading_std(self.heading)).yaw)
        return self._last_yaw

    def _heading_std(self, heading: HeadingEstimator) -> float:
        return float(np.hypot(self.config.motion.yaw_std, heading.std))

    def smoothed(self) -> list[Pose]:
        """The poses measured so far, smoothed forward and backward (the forward ones without a filter; none
        when the estimator keeps no history)."""
        if self.filter is None or not self.config.motion.smooth or not self.measured:
            return [m.pose for m in self.measured]
        steps = self.filter.smooth()
        yaws = [m.pose.yaw for m in self.measured]
        if self.config.motion.heading == "model":
            yaws = self._smoothed_yaws(steps, yaws)
        return [replace(m.pose, position=np.asarray(s.position, np.float64), velocity=np.asarray(s.velocity),
                        yaw=float(y)) for m, s, y in zip(self.measured, steps, yaws, strict=True)]

    def _smoothed_yaws(self, steps, yaws: list[float]) -> list[float]:
        """Headings again, from the smoothed velocities (which neither lag the motion nor jitter as much).

        Frames with a heading (the robot clearly moves, or its box's axes are trusted) are smoothed by the
        yaw filter, one stretch of driving at a time (smoothing across a stop would start the turn made during
        the stop early); in between (a round robot turning in place, stopped) the heading is interpolated
        linearly in time, which is what a robot turning at a constant rate does.
        """
        heading = HeadingEstimator(self.model, heading_config(self.config))
        heading.learn_from(self.heading)  # what the whole run learned about the box's axes
        first_heading = _FirstHeading()
        runs: list[tuple[list[int], motion.YawFilter]] = []
        last, last_heading = None, None
        for i, (m, s) in enumerate(zip(self.measured, steps, strict=True)):
            stamp = m.pose.stamp
            if last is not None and stamp - last > self.config.motion.max_gap:
                heading.reset()
            last = stamp
            if m.airborne:
                continue
            h = first_heading(heading, m.box_yaw, m.box_dims, s.velocity, _horizontal_std(s.covariance), stamp,
                              learn=False, first=heading.heading is None)
            if h is None:
                continue
            if last_heading is None or stamp - last_heading > HEADING_RUN_GAP:
                runs.append(([], motion.YawFilter(self._motion)))  # a new stretch of driving
            last_heading = stamp
            runs[-1][0].append(i)
            runs[-1][1].update(stamp, h, self._heading_std(heading))
        if not runs:
            return [UNOBSERVED] * len(yaws)
        used = [i for idx, _ in runs for i in idx]
        smoothed = np.unwrap([st.yaw for _, f in runs for st in f.smooth()])
        stamps = np.array([m.pose.stamp for m in self.measured])
        out = np.angle(np.exp(1j * np.interp(stamps, stamps[used], smoothed)))
        # Nothing showed the heading before the first stretch of driving, nor while in the air.
        out[: used[0]] = UNOBSERVED
        out[[m.airborne for m in self.measured]] = UNOBSERVED
        return [float(y) for y in out]


class _FirstHeading:
    """Lets the first heading of a stretch through only on evidence; later ones pass as they are.

    The heading estimator answers as soon as it can: with the box's first axis when it trusts the box but
    nothing tells front from back yet, and with the direction of a velocity the filter has only begun to
    estimate (two positions apart). Either can be far off (60 degrees on a robot driving straight), and the
    yaw filter would start from it. So the first heading is taken only once the robot clearly moves: where
    the box's axes are trusted (they give the heading's axis; the motion only has to tell front from back)
    in one frame, else in a steady direction, ``FIRST_HEADING_FRAMES`` successive moving frames whose
    directions of motion lie within ``FIRST_HEADING_SPREAD`` of the latest. Until then the frame has no
    heading, and what the estimator answered is forgotten (``reset``), so that its continuity does not
    build on a guess.
    """

    def __init__(self):
        self.directions: deque[float] = deque(maxlen=FIRST_HEADING_FRAMES)

    def __call__(self, heading: HeadingEstimator, box_yaw: float, dims, velocity, velocity_std: float,
                 stamp: float, learn: bool, first: bool) -> float | None:
        h = heading.update(box_yaw, dims, velocity, velocity_std, learn=learn, stamp=stamp)
        if not first:
            self.directions.clear()
            return h
        cfg = heading.config
        speed = 0.0 if velocity is None else math.hypot(float(velocity[0]), float(velocity[1]))
        if h is None or speed < max(cfg.min_speed, cfg.speed_sigmas * velocity_std):
            self.directions.clear()
            heading.reset()
            return None
        self.directions.append(math.atan2(float(velocity[1]), float(velocity[0])))
        latest = self.directions[-1]
        steady = all(abs(angle_diff(d, latest)) <= FIRST_HEADING_SPREAD for d in self.directions)
        if not heading.box_trusted and (len(self.directions) < FIRST_HEADING_FRAMES or not steady):
            heading.reset()
            return None
        return h


def _start_for_prior(cov: np.ndarray, start_var: float) -> np.ndarray:
    """A fit's position covariance (3, 3) with its prior (:data:`FIT_PRIOR_POSITION` about the start, on
    every axis) replaced by ``start_var`` (m^2), the start's own noise: the information the points gave is
    kept (clipped at zero, where the residual scaling made it slightly negative)."""
    c = 0.5 * (cov + cov.T)
    lam, vec = np.linalg.eigh(c)
    info = (vec / np.maximum(lam, 1e-12)) @ vec.T - np.eye(3) / FIT_PRIOR_POSITION**2
    lam, vec = np.linalg.eigh(0.5 * (info + info.T))
    info = (vec * np.maximum(lam, 0.0)) @ vec.T + np.eye(3) / start_var
    return np.linalg.inv(info)


def _horizontal_std(covariance) -> float:
    """The standard deviation of one horizontal velocity component, from a [position, velocity] covariance."""
    c = np.asarray(covariance)
    return float(np.sqrt(max(0.5 * (c[3, 3] + c[4, 4]), 0.0)))
