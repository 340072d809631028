"""Robots made of parts: a Pepper-like humanoid and two quadrotors, beside the Turtlebot 2.

A :class:`PartsRobot` is a union of primitives (:mod:`.shapes`) in its body frame: x forward, z up, the
origin at the robot's geometric centre, the centre of the parts' bounding box, which is what the ground
truth reports and what a tracker fitting a yaw-only box estimates. The factories lay the parts out from
the floor up and the robot is re-centred when built. ``dims`` are the datasheet extents handed to the
tracker as its :class:`~rptrack.types.RobotModel`; they match the parts' bounds.

Poses follow :class:`~rptrack.sim.scene.Actor`: ``posed(x, y, z, yaw)`` puts the geometric centre at
(x, y, z); ``at(x, y, yaw)`` stands the robot on the floor.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rptrack.sim.primitives import Capsule, Compound, Frustum, Sphere
from rptrack.sim.scene import Robot
from rptrack.sim.shapes import Box, Cylinder, Shape
from rptrack.types import RobotModel

PEPPER_DIMS = (0.425, 0.48, 1.21)  # depth, width, height of the solid below (the library's `pepper`, the
# reference's 0.424 x 0.48 x 1.208, tracks it: the 1-2 mm differ less than the range noise)
TELLO_DIMS = (0.18, 0.17, 0.04)  # span over the props, height
X500_DIMS = (0.5, 0.5, 0.3)  # span over the props, height with landing gear


@dataclass(frozen=True, eq=False)
class PartsRobot:
    """A robot as a union of primitives; see the module docstring for frames and centre.

    ``flying`` marks a drone (it is given a 3-D path); ``dims`` default to the parts' bounds.
    """

    name: str
    parts: tuple[Shape, ...]
    dims: tuple[float, float, float] | None = None
    flying: bool = False

    def __post_init__(self):
        parts = tuple(self.parts)
        if not parts:
            raise ValueError(f"robot {self.name!r} needs at least one part")
        lo, hi = Compound(parts).aabb()
        center = (lo + hi) / 2
        body = tuple(p.placed(-center[0], -center[1], -center[2], 0.0) for p in parts)
        object.__setattr__(self, "parts", body)
        object.__setattr__(self, "_extents", hi - lo)
        dims = tuple(float(v) for v in (hi - lo)) if self.dims is None else tuple(float(v) for v in self.dims)
        if len(dims) != 3 or any(not (np.isfinite(v) and v > 0) for v in dims):
            raise ValueError(f"robot dims must be three positive lengths, got {dims!r}")
        object.__setattr__(self, "dims", dims)

    @property
    def extents(self) -> np.ndarray:
        """(3,) extents of the parts' bounding box in the body frame (forward, left, up)."""
        return self._extents.copy()

    @property
    def height(self) -> float:
        return float(self._extents[2])

    @property
    def model(self) -> RobotModel:
        """The model the tracker is given for this robot (its datasheet dimensions)."""
        return RobotModel(self.name, *self.dims)

    def body(self) -> Compound:
        """The robot at the origin, heading +x."""
        return Compound(self.parts, self.name)

    def posed(self, x: float, y: float, z: float, yaw: float) -> Compound:
        """The robot with its geometric centre at (x, y, z), heading ``yaw``."""
        return Compound(tuple(p.placed(float(x), float(y), float(z), float(yaw)) for p in self.parts), self.name)

    def at(self, x: float, y: float, yaw: float) -> Compound:
        """The robot standing on the floor at (x, y), heading ``yaw``."""
        return self.posed(x, y, self.height / 2, yaw)


def turtlebot() -> Robot:
    """A Turtlebot 2: a cylinder of radius 0.177 m, 0.354 m tall."""
    return Robot.turtlebot()


def pepper(name: str = "pepper") -> PartsRobot:
    """A Pepper-like humanoid, 1.21 m tall, 0.425 m deep, 0.48 m wide: a conical wheeled base, a tapering
    leg, a torso widening to the shoulders, a neck, a spherical head, arms hanging at its sides (capsules)
    and a tablet on its chest."""
    parts: list[Shape] = [
        Frustum((0.0, 0.0, 0.14), 0.2125, 0.16, 0.28, "base"),
        Frustum((0.0, 0.0, 0.45), 0.15, 0.09, 0.34, "leg"),
        Frustum((0.0, 0.0, 0.80), 0.11, 0.155, 0.36, "torso"),
        Cylinder((0.0, 0.0, 1.0), 0.05, 0.06, "neck"),
        Sphere((0.0, 0.0, 1.11), 0.10, "head"),
        Box((0.15, 0.0, 0.85), (0.02, 0.20, 0.14), 0.0, "tablet"),
    ]
    for side in (-1.0, 1.0):
        parts.append(Capsule((0.0, side * 0.185, 0.92), (0.05, side * 0.195, 0.62), 0.045, "arm"))
    return PartsRobot(name, tuple(parts), PEPPER_DIMS)


def _quadrotor_parts(motor_xy: tuple[float, float], arm_z: float, arm_radius: float, motor_radius: float,
                     motor_z: tuple[float, float], prop_radius: float, prop_z: tuple[float, float],
                     arm_box: bool) -> list[Shape]:
    parts: list[Shape] = []
    mx, my = motor_xy
    for sx in (-1.0, 1.0):
        for sy in (-1.0, 1.0):
            x, y = sx * mx, sy * my
            if arm_box:
                length = float(np.hypot(x, y))
                parts.append(Box((x / 2, y / 2, arm_z), (length, 2 * arm_radius, 2 * arm_radius),
                                 float(np.arctan2(y, x)), "arm"))
            else:
                parts.append(Capsule((0.0, 0.0, arm_z), (x, y, arm_z), arm_radius, "arm"))
            z0, z1 = motor_z
            parts.append(Cylinder((x, y, (z0 + z1) / 2), motor_radius, z1 - z0, "motor"))
            p0, p1 = prop_z
            parts.append(Cylinder((x, y, (p0 + p1) / 2), prop_radius, p1 - p0, "prop"))
    return parts


def tello(name: str = "tello") -> PartsRobot:
    """A Tello-sized quadrotor: 0.18 x 0.17 m over its props, 0.04 m tall; a body box, four arms, four
    motors and four prop discs (radius 0.038 m, as the spinning blades sweep)."""
    parts: list[Shape] = [Box((0.0, 0.0, 0.016), (0.095, 0.06, 0.032), 0.0, "body")]
    parts += _quadrotor_parts((0.052, 0.047), 0.02, 0.006, 0.009, (0.016, 0.032), 0.038, (0.034, 0.040),
                              arm_box=True)
    return PartsRobot(name, tuple(parts), TELLO_DIMS, flying=True)


def x500(name: str = "x500") -> PartsRobot:
    """A Holybro X500-sized quadrotor: 0.5 x 0.5 m over its props, 0.3 m tall with landing gear; skids and
    struts, battery, body plate, tube arms, motors, prop discs (radius 0.12 m) and a GPS mast."""
    parts: list[Shape] = []
    for sy in (-1.0, 1.0):
        parts.append(Capsule((-0.13, sy * 0.12, 0.01), (0.13, sy * 0.12, 0.01), 0.01, "skid"))
        for sx in (-1.0, 1.0):
            parts.append(Capsule((sx * 0.06, sy * 0.12, 0.01), (sx * 0.04, sy * 0.05, 0.18), 0.008, "strut"))
    parts += [
        Box((0.0, 0.0, 0.165), (0.14, 0.05, 0.04), 0.0, "battery"),
        Box((0.0, 0.0, 0.21), (0.16, 0.12, 0.05), 0.0, "body"),
        Cylinder((0.0, 0.0, 0.262), 0.006, 0.05, "gps_mast"),
        Cylinder((0.0, 0.0, 0.294), 0.035, 0.012, "gps"),
    ]
    parts += _quadrotor_parts((0.13, 0.13), 0.22, 0.0125, 0.02, (0.23, 0.26), 0.12, (0.262, 0.268),
                              arm_box=False)
    return PartsRobot(name, tuple(parts), X500_DIMS, flying=True)


ROBOTS = {
    "turtlebot": turtlebot,
    "pepper": pepper,
    "tello": tello,
    "x500": x500,
}


def make_robot(name: str):
    """A robot of the library by name: "turtlebot", "pepper", "tello" or "x500"."""
    if name not in ROBOTS:
        raise ValueError(f"unknown robot {name!r}; choose from {sorted(ROBOTS)}")
    return ROBOTS[name]()
