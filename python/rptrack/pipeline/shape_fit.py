"""Fitting the robot's known shape to its points: the position the ``default`` profile publishes.

Why. The model-aware box (:func:`rptrack.pipeline.model_fit.place_model`) lays the datasheet box against
the seen box's faces, and the seen box spans the points' extremes: range noise widens it, so its near
faces, and the model's box with them, sit about two noise widths toward the sensor. Fitting the robot's
surface (its box, or a cylinder for a round robot) through all of the points' noise removes that pull;
the fit's covariance then says how well this frame measured the robot, which is what the motion filter's
measurement noise should be.

The fit itself is native (``_core.fit_pose``, rust/fit.rs): Levenberg-Marquardt on (x, y, yaw), and z for a
robot that does not stand on the floor, from the model-aware box, with each point weighted by its sensor's
range noise (growing with range for a ToF camera, about constant for a LiDAR), a Huber loss, and points far
from every seen part of the surface ignored. :func:`fit_shape` prepares its arguments and decides whether
to trust its answer.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np

from rptrack import _core
from rptrack.config import TrackerConfig
from rptrack.median import median
from rptrack.types import RobotModel

__all__ = ["LIDAR_NOISE", "ShapeFit", "ShapeTrust", "fit_shape", "noise_hides_shape", "noise_of", "range_noise"]

SPREAD_STEP_SIGMAS = 2.0  # noise widths: how far from its answer the fit starts again, along x and y (_with_spread)
SPREAD_COST = 2.0  # robust cost above the best answer within which another answer is as good
TRUST_FITS_KEPT = 25  # recent fits whose residuals decide whether a robot is its model's surface
HIDDEN_DEPTH_SIGMAS = 2.0  # noise widths within which parts inside a box or cylinder look like its surface

# A LiDAR's range noise (relative to range, absolute in m) as datasheets give it: a Livox or Ouster about
# 2 cm at any range. A ToF camera's is the one the flying-pixel filter is configured with ([input]).
LIDAR_NOISE = (0.0, 0.02)


@dataclass
class ShapeFit:
    """One frame's fit: the model's centre and heading axis, their covariance (x, y, z, yaw; zero rows for
    what was held), the inliers' RMS distance to the surface and how many of the points were inliers."""

    position: np.ndarray
    yaw: float
    covariance: np.ndarray
    rms: float
    normalized_rms: float  # the inliers' RMS distance in noise widths (see ShapeTrust)
    inliers: int
    n_points: int
    skew: float = 0.0  # the inliers' mean signed residual over their RMS (< 0: most lie inside the surface)
    axis_yaw: float = 0.0  # the heading of the model's own x axis (a mesh's length; ``yaw`` is the box axis's)

    @property
    def position_var(self) -> float:
        """The largest variance (m^2) of the fitted position along x, y or z."""
        return float(np.max(np.diag(self.covariance)[:3]))


def noise_of(config: TrackerConfig) -> tuple[float, float]:
    """The (relative, absolute) range noise the fit weights points by: ``[refine]``'s where set, else the
    sensor kind's: a ToF camera's as ``[input]`` gives it (the flying-pixel filter's), a LiDAR's 2 cm."""
    refine = config.refine
    lidar = refine.sensor == "lidar"  # "auto" that no recording resolved: clouds given directly, as ToF
    rel, absolute = LIDAR_NOISE if lidar else (config.input.noise_rel, config.input.noise_abs)
    return (rel if refine.noise_rel is None else refine.noise_rel,
            absolute if refine.noise_abs is None else refine.noise_abs)


def noise_hides_shape(model: RobotModel, sigma: float) -> bool:
    """Whether range noise of ``sigma`` (m, at the robot) hides whether the robot is its box's (or cylinder's)
    surface or only lies inside it: then neither :class:`ShapeTrust` nor the fit can tell, and the fit is not
    used. A mesh is the robot's own surface: never.

    Parts inside a box lie at most half its smallest extent behind the face they are seen through; where that
    is within :data:`HIDDEN_DEPTH_SIGMAS` noise widths, their points scatter about the face as a solid box's
    would (a Tello's 4.3 cm box under the Avia's 2 cm: 0.6 noise widths, as a cart's), so the residual test
    passes whatever the robot is, and the fit takes the inner parts for the surface: per frame, the Tello's box
    fit was 3.3 cm off against the model-aware box's 2.9 cm, 8 mm low (its motors and body, seen through the
    props' gaps, pulled the top face down), and its path 2.10 cm against 1.64 cm. Every ground robot of the
    library is at least 10 noise widths thick under a ToF camera at 6 m or a LiDAR.
    """
    if model.shape == "mesh":
        return False
    return 0.5 * float(np.min(model.dims)) < HIDDEN_DEPTH_SIGMAS * float(sigma)


def fit_shape(points: np.ndarray, model: RobotModel, extents, start, yaw: float, viewpoints, free_z: bool,
              tracker_config: TrackerConfig) -> ShapeFit | None:
    """The model's surface fitted to the robot's ``points`` ((n,3)), or None when the fit is not to be used.

    ``extents`` are the model's extents along the box's axes (yaw, across, up), which for a mesh model says
    whether its length lies along the box's yaw axis or across it; ``start`` the model-aware
    centre (3,) and ``yaw`` the box's yaw it starts from; ``viewpoints`` the sensors' positions ((K,3) or
    None: the frame's origin); ``free_z`` fits the height too (a robot in the air); ``tracker_config`` gives the
    fit's constants (``[refine]``) and the sensor's noise (:func:`noise_of`). A round model's yaw is
    held (nothing on a cylinder shows it).

    Not used (None): too few points, too few of them near the fitted surface (the cluster is not the
    robot's shape: a merge, a person), or a fit that moved further than half the robot's size from the
    model-aware box (it slid onto something else; a partly hidden robot's model-aware box is often 10 cm
    off, which the fit corrects).
    """
    config = tracker_config.refine
    pts = np.asarray(points, np.float32).reshape(-1, 3)
    n = len(pts)
    if n < config.fit_min_points:
        return None
    if n > config.fit_max_points:  # an even, deterministic subsample: the fit's cost stays bounded
        pts = pts[np.linspace(0, n - 1, config.fit_max_points).astype(np.int64)]
    views = np.zeros((0, 3)) if viewpoints is None else np.asarray(viewpoints, np.float64).reshape(-1, 3)
    rel, absolute = noise_of(tracker_config)
    start = np.asarray(start, np.float64)
    round_ = model.shape == "cylinder"
    # A mesh lies in its own frame (x along the robot's length); the box's axis may carry its width.
    turn = 0.5 * np.pi if model.shape == "mesh" and not np.isclose(extents[0], model.length) else 0.0
    pts = np.ascontiguousarray(pts)

    def fitted(starts: list[tuple[float, float, float, float]]):
        """The fit from each of ``starts``, in parallel (the kernel's threads): one answer or None each."""
        return _core.fit_poses(pts, model.shape, tuple(float(v) for v in extents), starts, views,
                               free=(True, True, bool(free_z), not round_), noise_rel=rel, noise_abs=absolute,
                               huber=config.fit_huber, cutoff_sigmas=config.fit_cutoff_sigmas,
                               min_cutoff=config.fit_min_cutoff,
                               mesh=model.mesh.surface if model.shape == "mesh" else None)

    at = (float(start[0]), float(start[1]), float(start[2]))
    if model.shape == "mesh":
        # A robot's own surface is not symmetric like its box: the seen box's axis may be a quarter or half turn
        # from its heading (a nearly square robot's box says nothing of it), and the fit from there can stop
        # in a local minimum. Four starts a quarter turn apart; of those keeping nearly the most inliers, the
        # one with the smallest residual wins.
        tries = [r for r in fitted([(*at, float(yaw) + turn + k * 0.5 * np.pi) for k in range(4)]) if r is not None]
        most = max((r[5] for r in tries), default=0)
        res = min((r for r in tries if r[5] >= 0.95 * most), key=lambda r: r[3]) if tries else None
    else:
        (res,) = fitted([(*at, float(yaw) + turn)])
    if res is None:
        return None
    if model.shape == "mesh":
        sigma = rel * _reach(start, views) + absolute
        res = _with_spread(res, fitted, np.asarray(res[0], np.float64), sigma)
    pose, cov, rms, normalized, skew, inliers, *_ = res
    fit = ShapeFit(np.asarray(pose[:3], np.float64), float(pose[3]) - turn, np.asarray(cov), float(rms),
                   float(normalized), int(inliers), len(pts), float(skew), float(pose[3]))
    if inliers < config.fit_min_inlier_share * len(pts):
        return None
    if np.linalg.norm(fit.position - start) > 0.5 * float(np.max(model.dims)):
        return None
    return fit


def _reach(at, views) -> float:
    """The range (m) from the nearest of ``views`` ((K,3); none: the origin) to ``at``."""
    at = np.asarray(at, np.float64)
    return float(np.min(np.linalg.norm(views - at, axis=1))) if len(views) else float(np.linalg.norm(at))


def range_noise(config: TrackerConfig, at, viewpoints) -> float:
    """The sensor's range noise (m, one sigma, :func:`noise_of`) at ``at``, from the nearest of ``viewpoints``
    ((K,3); None or none: the frame's origin)."""
    rel, absolute = noise_of(config)
    views = np.zeros((0, 3)) if viewpoints is None else np.asarray(viewpoints, np.float64).reshape(-1, 3)
    return rel * _reach(at, views) + absolute


def _with_spread(res, fit_from, pose: np.ndarray, sigma: float):
    """The best of the fit ``res`` (``_core.fit_pose``'s answer at ``pose``) and four more started
    :data:`SPREAD_STEP_SIGMAS` noise widths off it along x and y (``fit_from(starts)``: the four fitted at once,
    in parallel): the lowest robust cost among those keeping nearly as many inliers; its position covariance
    widened by the spread about it of every answer within :data:`SPREAD_COST` of that cost. For mesh models only.

    Why. Where range noise is comparable to the parts the points come from (a Tello's own mesh under the Avia's
    2 cm: a prop's edge or the motor behind it; an X500's thin arms and props), the cost has many minima and the
    fit stops in the one nearest its start, the model-aware box, keeping much of its error (Tello mesh, per frame:
    2.8 cm off started there, 1.1 cm started at the true pose). Started again from either side it finds lower
    ones: the Tello mesh's path 1.83 -> 1.60 cm (4.5 -> 2.7 mm toward the sensor), the X500 mesh's 1.26 -> 1.00 cm
    (with the first answer kept and only its covariance widened: 1.79 and 1.22 cm). The curvature at one minimum
    says nothing of how far the others lie, hence the spread. Where the points decide (a cart, a Kobuki base
    under a ToF camera) every start comes back to the same answer: the same poses to 0.01 cm. A box or cylinder
    has one basin about the seen faces (its surface has no parts), so only a mesh is started again: four more
    fits per frame (a box's would cost about 2 ms a robot and frame for spinning-LiDAR rows 0.03-0.06 cm
    better offline and 0.06 cm worse live).
    """
    step = SPREAD_STEP_SIGMAS * sigma
    answers = [res]
    starts = [(float(pose[0] + step * dx), float(pose[1] + step * dy), float(pose[2]), float(pose[3]))
              for dx, dy in ((1.0, 0.0), (-1.0, 0.0), (0.0, 1.0), (0.0, -1.0))]
    answers += [other for other in fit_from(starts) if other is not None and other[5] >= 0.95 * res[5]]
    best = min(answers, key=lambda r: r[8])
    at = np.asarray(best[0][:3], np.float64)
    near = [np.asarray(r[0][:3], np.float64) - at for r in answers if r[8] <= best[8] + SPREAD_COST]
    cov = np.array(best[1], np.float64)
    cov[:3, :3] += sum(np.outer(d, d) for d in near) / len(near)
    return (best[0], cov, *best[2:])


class ShapeTrust:
    """Whether a robot is the surface its model describes, learned from its fits' residuals.

    A box or cylinder model may be the robot's shape (a cart, a Kobuki base) or only bound it (a humanoid,
    a drone's arms and propellers inside their box). Where the robot is the surface, its points scatter
    about it by their range noise: the inliers' RMS distance is about 0.6 noise widths (the noise runs along
    the view rays, partly across the surface). Where the model only bounds the robot, the fit pulls the
    faces onto whatever parts it sees, the residuals are clearly larger, and the model-aware box is the
    better centre. The median over the robot's recent fits decides (one frame's residual would flicker
    between the two centres); a frame whose own residual is far above it (a merge) is not used either.
    Measured (noise widths, median): a Turtlebot or a cart 0.6 (1.3 with twice the configured noise), a
    Tello's box 0.6, an X500's 1.45 (10 % of its frames below 1.1), a Pepper's 1.75 (1.8 with twice the
    noise). A mesh model (the robot's own surface) passes where its box would not.
    """

    def __init__(self, max_residual: float):
        self.max_residual = max_residual
        self._recent: deque[float] = deque(maxlen=TRUST_FITS_KEPT)
        self.used = 0  # fits used since construction (a run's count: reset keeps it)
        self.set_aside = 0  # fits made and not used
        self.hidden = 0  # measurements not fitted: the noise hid the robot's shape (noise_hides_shape)

    def use(self, fit: ShapeFit) -> bool:
        self._recent.append(fit.normalized_rms)
        typical = median(self._recent)
        ok = typical <= self.max_residual and fit.normalized_rms <= 2.0 * self.max_residual
        self.used += ok
        self.set_aside += not ok
        return ok

    @property
    def typical(self) -> float:
        """The median residual (noise widths) of the latest fits, nan before any."""
        return median(self._recent) if self._recent else float("nan")

    def line(self, shape: str) -> str | None:
        """What the run's summary says about this robot's fits, or None when none was made."""
        made = self.used + self.set_aside
        if not made:
            if not self.hidden:
                return None
            return (f"model fit ({shape}) not made for {self.hidden} measurements: the sensor's range noise at the "
                    f"robot is over 1/{2 * HIDDEN_DEPTH_SIGMAS:g} of its smallest extent, so its points cannot tell "
                    "its box's surface from parts inside it (the model-aware box is used); give its mesh, "
                    "--model NAME=robot.stl, or its sensor's [refine] noise_rel/noise_abs")
        text = (f"model fit ({shape}) used for {100 * self.used / made:.0f}% of {made} measurements, latest "
                f"residuals {self.typical:.2f} noise widths")
        if self.set_aside > self.used:
            text += (f" (above {self.max_residual:g}: the model only bounds the robot, or its sensor is noisier than "
                     "configured; give its mesh, --model NAME=robot.stl, or its sensor's [refine] noise_rel/noise_abs)")
        if self.hidden:
            text += f"; not made for {self.hidden} more, where the range noise hid its shape (farther away)"
        return text

    def reset(self):
        self._recent.clear()
