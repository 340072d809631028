"""Placing the robot's known box on what the sensor sees, and resolving its heading.

Centring. The box fitted to a robot's points covers only the part that was seen: the faces turned to the
sensor. Its centre is therefore pulled toward the sensor (and, for a sensor looking down, upward) by half
the part that is missing. With the robot's datasheet dimensions the missing part is known: along each box
axis where the seen extent is shorter than the model's, the model's box is laid against the seen faces
(the near side, found from the direction in which the sensors look at the robot) and extends away from
them. Where the seen extent is complete, or sensors see the robot from both sides along an axis, nothing
moves. :func:`place_model` does this for one box.

Heading. A yaw-only box gives the robot's heading only modulo 90 degrees (its axes), and for a round robot
not at all. :class:`HeadingEstimator` turns it into a heading:

* the model's length and width resolve the 90-degree ambiguity when they differ and the seen box is
  complete enough to tell its long side from its short side;
* the 180-degree ambiguity (and, for round or square robots, the whole heading) comes from continuity with
  the previous heading and from the direction of motion: ground robots drive forward, so a robot that
  moves along a box axis faces that way, unless it clearly drives backward (its motion is opposite to the
  heading it already has);
* whether the box's axes say anything at all is learned per robot: while the robot moves, the box yaw is
  compared with the motion direction modulo 90 degrees (the median agreement over the latest moving
  frames); for a round robot they agree only by chance, and the box is then ignored for the heading.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from rptrack.median import median
from rptrack.types import RobotModel

__all__ = ["HeadingEstimator", "HeadingConfig", "angle_diff", "near_face_noise", "place_model", "view_direction"]

TAU = 2.0 * math.pi
TRUST_FRAMES_KEPT = 200  # moving frames the box/motion agreement is taken over


def angle_diff(a: float, b: float) -> float:
    """``a - b`` wrapped to [-pi, pi)."""
    return (a - b + math.pi) % TAU - math.pi


def view_direction(center, viewpoints) -> np.ndarray | None:
    """The mean unit direction from the sensors to ``center`` (3,), or None without sensors.

    Sensors on opposite sides of the robot cancel: the robot is then seen from both, and no side of it
    is missing along that direction.
    """
    if viewpoints is None:
        return None
    vp = np.asarray(viewpoints, dtype=np.float64).reshape(-1, 3)
    if not len(vp):
        return None
    r = np.asarray(center, dtype=np.float64)[None, :] - vp
    n = np.linalg.norm(r, axis=1, keepdims=True)
    r = r[n[:, 0] > 1e-6] / n[n[:, 0] > 1e-6]
    return r.mean(axis=0) if len(r) else None


NEAR_NOISE_SHARE = 1.0  # noise widths: how far a robot in the air's seen near faces lie in front of it


def near_face_noise(sigma: float) -> float:
    """How far (m) range noise of ``sigma`` (m, at the robot's range) puts the seen box's near faces of a robot
    in the air in front of its surface: :data:`NEAR_NOISE_SHARE` noise widths (``place_model``'s
    ``near_noise``, applied where the seen box spans the model along the view).

    The seen box spans the returns' extremes, and on the faces turned to the sensor those are the returns the
    noise moved toward it; the far faces, seen at grazing incidence over the robot or not at all, have few
    returns to spread. On the X500 under the Avia's 2 cm, the frames whose seen box spanned the model's depth
    (by 3.3 cm on average) sat 13 mm toward the sensor: the near face had taken 3 cm of it. Moved back by one
    noise width: the X500's smoothed path +8.2 -> -0.2 mm toward the sensor, 2.08 -> 1.74 cm. A drone's
    sparse views seen short are left alone (their near face is behind its surface more often than in front:
    the Tello with few returns, integrated over 0.1 s, went -1.4 -> -3.1 mm when they were moved too).
    """
    return NEAR_NOISE_SHARE * max(float(sigma), 0.0)


def place_model(center, dims, yaw: float, model_dims, direction, full_shift_angle: float = 20.0,
                along_view: bool = False, near_noise: float = 0.0) -> np.ndarray:
    """The centre of the model's box laid against the seen faces of the box ``(center, dims, yaw)``.

    ``dims`` are the seen box's extents along its yaw axis, across it and vertically; ``model_dims`` the
    robot's extents along the same three axes (see :meth:`HeadingEstimator.model_extents`); ``direction``
    the direction in which the sensors look at the robot (:func:`view_direction`), or None (nothing moves).

    Along each axis the missing part ``model - seen`` (none where the seen box is complete or larger) is
    added on the side away from the sensors. How much of it depends on how squarely the sensors look
    along the axis: all of it from ``full_shift_angle`` degrees off the perpendicular on, less (linearly)
    toward the perpendicular, where both faces along the axis are seen edge-on.

    ``along_view``: only the horizontal shift's component along the view is kept (a robot whose box's axes
    say nothing: a drone's few points, whose minimum-area rectangle takes any yaw). The missing part lies
    behind what the sensors see; laid along a random yaw's two axes, it also moved the centre sideways, up
    to half the model's width (a Tello's slivers 9 cm across the view).

    ``near_noise`` (m): how far range noise put the seen box's faces turned to the sensors in front of the
    surface they were measured on (its nearest returns are the ones the noise pulled toward the sensors).
    Along each axis on which the seen box spans the model's extent, the face turned to the sensors is moved
    back by it (times the axis's cosine with the view) before the model is laid against it; see
    :func:`near_face_noise`. Vertically too: a drone seen from above shows its top (a Tello's prop discs)
    far more than its bottom, and the noise along the slightly downward rays lifted its seen top (the Tello
    under the Avia, 8 degrees down, sat 4-5 mm high; moved back, the smoothed paths up to 0.03 cm nearer
    their truth).
    """
    c = np.asarray(center, dtype=np.float64).copy()
    if direction is None:
        return c
    d = np.asarray(direction, dtype=np.float64)
    cy, sy = math.cos(yaw), math.sin(yaw)
    axes = np.array([[cy, sy, 0.0], [-sy, cy, 0.0], [0.0, 0.0, 1.0]])
    along = axes @ d  # how much the sensors look along each axis (cosines, with the mean's length)
    dims = np.asarray(dims, np.float64)
    if near_noise > 0:
        # Only where the seen box already spans the model: there the surplus is noise; a box seen short along an
        # axis has the missing part laid behind its near face already (a drone's sparse returns rarely reach
        # its true extremes: its near face is then behind the surface, not in front of it).
        complete = dims >= np.asarray(model_dims, np.float64)
        back = near_noise * along * complete  # signed: along the view's direction
        dims = np.maximum(dims - np.abs(back), 0.0)
        c = c + axes.T @ (0.5 * back)
    missing = np.maximum(np.asarray(model_dims, np.float64) - dims, 0.0)
    weight = np.clip(along / math.sin(math.radians(full_shift_angle)), -1.0, 1.0)
    shift = axes.T @ (0.5 * missing * weight)
    flat = float(np.hypot(d[0], d[1]))
    if along_view and flat > 1e-9:
        ahead = np.array([d[0] / flat, d[1] / flat])
        shift[:2] = ahead * float(shift[:2] @ ahead)
    return c + shift


@dataclass
class HeadingConfig:
    """Constants of :class:`HeadingEstimator` (the pipeline fills them from its configuration)."""

    min_speed: float = 0.05  # m/s: slower motion says nothing about the heading
    speed_sigmas: float = 1.5  # and neither does motion within this many velocity standard deviations of 0
    rectangular_ratio: float = 1.1  # length/width above which the model tells its long side from its short
    complete_share: float = 0.8  # the seen box's sides must reach this share of the model's length and width
    reverse_angle: float = 45.0  # deg: motion this close to the reverse of the heading is driving backward ...
    reverse_window: float = 2.0  # s: ... when it follows earlier motion this closely (else it turned around)
    trust_frames: int = 10  # moving frames needed before the box's axes can be trusted
    trust_threshold: float = 0.6  # median cos(4 (box yaw - motion)) above which the box's axes are used


class HeadingEstimator:
    """One robot's heading, frame by frame, from its box yaw, its model and its motion (module docstring).

    :meth:`update` returns the measured heading of a frame (radians, [-pi, pi)) or None when the frame says
    nothing about it (a round robot standing still); the caller's yaw filter bridges those frames.
    """

    def __init__(self, model: RobotModel, config: HeadingConfig | None = None):
        self.model = model
        self.config = config or HeadingConfig()
        ln, w = float(model.length), float(model.width)
        self.rectangular = max(ln, w) / min(ln, w) >= self.config.rectangular_ratio
        self.heading: float | None = None
        self.std = math.inf  # uncertainty (rad) of the last heading update() returned
        self._moved_at: float | None = None  # stamp of the last frame with clear motion
        # cos(4 (box yaw - motion direction)) of the latest moving frames
        self._agree: deque[float] = deque(maxlen=TRUST_FRAMES_KEPT)

    def reset(self):
        """Forget the heading; what was learned about the robot's box (its trust) is kept."""
        self.heading = None
        self._moved_at = None

    @property
    def trust(self) -> float:
        """Median agreement of the box's axes with the motion direction over the latest moving frames (1: always
        along; about 0 for a round robot). The median ignores the frames where the motion direction itself is
        off (starting, stopping, at corners)."""
        return median(self._agree) if self._agree else 0.0

    def learn_from(self, other: HeadingEstimator):
        """Start with what ``other`` learned about the box's axes (the offline pass reuses the live one's)."""
        self._agree = deque(other._agree, maxlen=TRUST_FRAMES_KEPT)

    @property
    def box_trusted(self) -> bool:
        return len(self._agree) >= self.config.trust_frames and self.trust > self.config.trust_threshold

    def model_extents(self, box_yaw: float, dims=None) -> np.ndarray:
        """The model's extents along the box's axes (yaw, across, up).

        The seen box decides where it can: a side longer than the model's width must be its length. A
        partial box that fits either way takes the length along the axis nearest the current heading (the
        model's longer side along its longer side when no heading is known yet); with a square or round model
        the order does not matter.
        """
        ln, w, h = float(self.model.length), float(self.model.width), float(self.model.height)
        along, across = np.array([ln, w, h]), np.array([w, ln, h])
        if dims is not None:
            a, b = float(dims[0]), float(dims[1])
            over_along = max(a - ln, 0.0) + max(b - w, 0.0)
            over_across = max(a - w, 0.0) + max(b - ln, 0.0)
            if abs(over_along - over_across) > 0.1 * w:
                return along if over_along < over_across else across
            if self.heading is None:  # the model's longer side along the seen box's longer side
                return along if (a >= b) == (ln >= w) else across
        if self.heading is None or abs(math.cos(angle_diff(self.heading, box_yaw))) >= math.sqrt(0.5):
            return along
        return across

    def _axis_candidates(self, box_yaw: float, dims) -> list[float]:
        """The headings a box allows: its four axis directions, or two when the model tells long from short."""
        cands = [box_yaw + k * 0.5 * math.pi for k in range(4)]
        if not self.rectangular:
            return cands
        a, b = float(dims[0]), float(dims[1])
        ln, w = float(self.model.length), float(self.model.width)
        share = self.config.complete_share
        if max(a, b) < share * max(ln, w) or min(a, b) < share * min(ln, w):
            return cands  # too little seen to tell the long side from the short one
        along_first = abs(a - ln) + abs(b - w) <= abs(a - w) + abs(b - ln)
        return cands[0::2] if along_first else cands[1::2]

    def update(self, box_yaw: float, dims, velocity, velocity_std: float = 0.0, learn: bool = True,
               stamp: float | None = None) -> float | None:
        """The heading measured in this frame (see the class docstring); its uncertainty is then in ``std``
        (rad, 0 for a heading from the box: the caller adds its own noise floor).

        ``velocity_std`` is the uncertainty of the horizontal velocity (m/s): motion is only used when it is
        clearly more than noise. ``learn=False`` leaves the box's trust as it is. ``stamp`` (s) tells a robot
        that backs up (it moves opposite its heading soon after moving forward) from one that stood and turned
        around (it is round, so only its motion shows the heading, and robots mostly drive forward).
        """
        cfg = self.config
        v = None if velocity is None else np.asarray(velocity, dtype=np.float64)
        motion = None
        if v is not None and math.hypot(v[0], v[1]) >= max(cfg.min_speed, cfg.speed_sigmas * velocity_std):
            motion = math.atan2(v[1], v[0])
            moved_before, self._moved_at = self._moved_at, stamp
            if learn:
                self._agree.append(math.cos(4.0 * angle_diff(box_yaw, motion)))
        if motion is not None and self.heading is not None:
            backward = abs(angle_diff(motion + math.pi, self.heading)) < math.radians(cfg.reverse_angle)
            if backward and not self.box_trusted and stamp is not None and moved_before is not None:
                backward = stamp - moved_before <= cfg.reverse_window
            reference = motion + math.pi if backward else motion
        elif motion is not None:
            reference = motion
        else:
            reference = self.heading
        if self.box_trusted:
            cands = self._axis_candidates(box_yaw, dims)
            if reference is None:
                reference = cands[0]
            heading = min(cands, key=lambda c: abs(angle_diff(c, reference)))
            self.std = 0.0
        elif reference is not None and motion is not None:
            heading = reference
            # The direction of a velocity known to +-s at speed |v| is known to about s/|v| rad.
            self.std = velocity_std / math.hypot(v[0], v[1])
        else:
            return None
        self.heading = angle_diff(heading, 0.0)
        return self.heading
