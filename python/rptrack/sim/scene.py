"""The lab a simulated sensor looks at: a room of static boxes and robots posed per stamp.

The world frame is the tracker's: z up, the floor at z = 0, the room spanning ``[0, L] x [0, W]`` in x
and y. Walls are boxes outside that span (so a camera a few centimetres from a wall is still inside), and
a door in one wall gives robots a way to leave the view without teleporting. Static geometry is kept apart
from the robots so a camera can cast it once per recording and only re-cast the robots every frame.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from rptrack.sim.shapes import Box, Cylinder, Shape
from rptrack.types import RobotModel

TURTLEBOT_RADIUS = 0.177
TURTLEBOT_HEIGHT = 0.354
BOX_ROBOT_DIMS = (0.36, 0.354, 0.354)  # the turtlebot's datasheet box (DESIGN.md section 4)


@dataclass(frozen=True)
class Robot:
    """A ground robot: its shape (``"cylinder"`` or ``"box"``) and datasheet dimensions (L, W, H, m).

    A cylinder uses L as its diameter (W is ignored). The pose a path gives is the robot's footprint centre;
    its geometric centre, which the ground truth reports, is half its height above the floor.
    """

    shape: str = "cylinder"
    dims: tuple[float, float, float] = (2 * TURTLEBOT_RADIUS, 2 * TURTLEBOT_RADIUS, TURTLEBOT_HEIGHT)
    name: str = "turtlebot"

    def __post_init__(self):
        if self.shape not in ("cylinder", "box"):
            raise ValueError(f"robot shape must be 'cylinder' or 'box', got {self.shape!r}")
        if len(self.dims) != 3 or any(not (np.isfinite(v) and v > 0) for v in self.dims):
            raise ValueError(f"robot dims must be three positive lengths, got {self.dims!r}")

    @classmethod
    def turtlebot(cls) -> Robot:
        """A Turtlebot 2: a cylinder of radius 0.177 m, 0.354 m tall."""
        return cls("cylinder", (2 * TURTLEBOT_RADIUS, 2 * TURTLEBOT_RADIUS, TURTLEBOT_HEIGHT), "turtlebot")

    @classmethod
    def box(cls, dims=BOX_ROBOT_DIMS, name: str = "box_robot") -> Robot:
        """A box robot, by default the turtlebot's datasheet box 0.36 x 0.354 x 0.354 m."""
        return cls("box", tuple(float(v) for v in dims), name)

    @property
    def height(self) -> float:
        return float(self.dims[2])

    @property
    def model(self) -> RobotModel:
        """The model the tracker is given for this robot."""
        return RobotModel(self.name, *map(float, self.dims), shape=self.shape)

    def at(self, x: float, y: float, yaw: float) -> Shape:
        """The robot's solid standing on the floor at footprint centre (x, y), heading ``yaw``."""
        return self.posed(x, y, self.height / 2, yaw)

    def posed(self, x: float, y: float, z: float, yaw: float) -> Shape:
        """The robot's solid with its geometric centre at (x, y, z), heading ``yaw``."""
        center = (float(x), float(y), float(z))
        if self.shape == "cylinder":
            return Cylinder(center, self.dims[0] / 2, self.height, name=self.name)
        return Box(center, tuple(self.dims), float(yaw), name=self.name)


@dataclass(frozen=True)
class Furniture:
    """A piece of furniture: ``kind`` "box" is one solid; "table" is a top on four legs (open below)."""

    name: str
    center: tuple[float, float]  # footprint centre on the floor
    size: tuple[float, float, float]  # L, W, H
    yaw: float = 0.0
    kind: str = "box"

    def shapes(self) -> list[Shape]:
        cx, cy = self.center
        length, width, height = self.size
        if self.kind == "box":
            return [Box((cx, cy, height / 2), self.size, self.yaw, name=self.name)]
        if self.kind != "table":
            raise ValueError(f"furniture kind must be 'box' or 'table', got {self.kind!r}")
        top, leg = 0.04, 0.05
        parts: list[Shape] = [Box((cx, cy, height - top / 2), (length, width, top), self.yaw, self.name)]
        c, s = np.cos(self.yaw), np.sin(self.yaw)
        for sx in (-1, 1):
            for sy in (-1, 1):
                lx, ly = sx * (length - leg) / 2, sy * (width - leg) / 2
                x, y = cx + c * lx - s * ly, cy + s * lx + c * ly
                parts.append(Box((x, y, (height - top) / 2), (leg, leg, height - top), self.yaw, self.name))
        return parts


@dataclass(frozen=True)
class Door:
    """An opening in a wall: ``wall`` is "south" (y = 0), "north" (y = W), "west" (x = 0) or "east" (x = L);
    ``center`` is its position along that wall."""

    wall: str = "south"
    center: float = 3.55
    width: float = 0.9
    height: float = 2.0


def default_furniture() -> tuple[Furniture, ...]:
    """A table, a cabinet and a chair-sized box, placed away from the preset robot paths."""
    return (
        Furniture("table", (4.6, 3.9), (1.2, 0.8, 0.75), 0.0, "table"),
        Furniture("cabinet", (5.73, 1.6), (0.5, 1.0, 1.9), 0.0, "box"),
        Furniture("chair", (4.3, 2.5), (0.45, 0.45, 0.9), 0.3, "box"),
    )


@dataclass(frozen=True)
class Room:
    """A rectangular room (``size`` = L, W, H in m) with floor, walls, ceiling, a door and furniture."""

    size: tuple[float, float, float] = (6.0, 5.0, 2.8)
    wall_thickness: float = 0.1
    door: Door | None = field(default_factory=Door)
    furniture: tuple[Furniture, ...] = field(default_factory=default_furniture)
    ceiling: bool = True

    @cached_property
    def objects(self) -> tuple[Shape, ...]:
        """The static primitives: floor, ceiling, walls (split around the door), furniture."""
        length, width, height = self.size
        w = self.wall_thickness
        shapes: list[Shape] = [Box.from_bounds((-w, -w, -w), (length + w, width + w, 0.0), "floor")]
        if self.ceiling:
            shapes.append(Box.from_bounds((-w, -w, height), (length + w, width + w, height + w), "ceiling"))
        walls = {
            "south": ((0, length), (-w, 0.0), "x"),
            "north": ((0, length), (width, width + w), "x"),
            "west": ((-w, 0.0), (0, width), "y"),
            "east": ((length, length + w), (0, width), "y"),
        }
        if self.door is not None and self.door.wall not in walls:
            raise ValueError(f"door wall must be one of {sorted(walls)}, got {self.door.wall!r}")
        for side, ((x0, x1), (y0, y1), along) in walls.items():
            name = f"wall_{side}"
            if self.door is None or self.door.wall != side:
                shapes.append(Box.from_bounds((x0, y0, 0.0), (x1, y1, height), name))
                continue
            d0, d1 = self.door.center - self.door.width / 2, self.door.center + self.door.width / 2
            lo, hi = (x0, x1) if along == "x" else (y0, y1)
            pieces = [((lo, d0), 0.0, height), ((d1, hi), 0.0, height), ((d0, d1), self.door.height, height)]
            for (a, b), z0, z1 in pieces:
                if b <= a or z1 <= z0:
                    continue
                if along == "x":
                    shapes.append(Box.from_bounds((a, y0, z0), (b, y1, z1), name))
                else:
                    shapes.append(Box.from_bounds((x0, a, z0), (x1, b, z1), name))
        for piece in self.furniture:
            shapes.extend(piece.shapes())
        return tuple(shapes)

    def contains(self, x, y) -> np.ndarray:
        """Whether floor positions lie inside the room's walls."""
        x, y = np.asarray(x), np.asarray(y)
        return (x >= 0) & (x <= self.size[0]) & (y >= 0) & (y <= self.size[1])


def path_pose(path, t) -> np.ndarray:
    """(..., 4): x, y, z, yaw of a path's reference point at time(s) ``t``; z is the height of the robot's
    lowest point above the floor (0 for ground paths, which only give x, y, yaw)."""
    if hasattr(path, "position"):
        return np.asarray(path.position(t), dtype=np.float64)
    xyyaw = np.asarray(path(t), dtype=np.float64)
    z = np.zeros(xyyaw.shape[:-1] + (1,))
    return np.concatenate([xyyaw[..., :2], z, xyyaw[..., 2:3]], axis=-1)


@dataclass(frozen=True)
class Actor:
    """A robot and the path it follows; ``path(t)`` gives its (x, y, yaw) at scene time ``t``.

    A 3-D path (one with ``position(t)``, see :class:`rptrack.sim.flights.Path3D`) also lifts the robot: its
    z is the height of the robot's lowest point, so the geometric centre is half the robot's height above.
    Any robot with ``height`` and ``posed(x, y, z, yaw)`` (centre at x, y, z) works, as does one with only
    ``at(x, y, yaw)`` on a ground path.
    """

    robot: Robot
    path: object  # rptrack.sim.paths.Path or rptrack.sim.flights.Path3D (any callable t -> (..., 3) works)

    def pose(self, t) -> np.ndarray:
        """(..., 4): x, y, z, yaw of the robot's geometric centre at time(s) ``t``."""
        pose = path_pose(self.path, t).copy()
        pose[..., 2] += self.robot.height / 2
        return pose

    def shape_at(self, t: float) -> Shape:
        x, y, z, yaw = self.pose(float(t))
        if hasattr(self.robot, "posed"):
            return self.robot.posed(x, y, z, yaw)
        return self.robot.at(x, y, yaw)


@dataclass(frozen=True)
class Scene:
    """What the sensors see: static primitives (cast once) and actors (posed per stamp).

    Hit ids of a cast over :meth:`objects_at` are indices into ``static + dynamic``; those at or above
    ``len(static)`` belong to actor ``id - len(static)``. An actor is anything with ``shape_at(t)``
    returning one shape (a robot's :class:`Actor`, a walking person, a chair that is moved).
    """

    static: tuple[Shape, ...]
    actors: tuple[Actor, ...] = ()

    @classmethod
    def from_room(cls, room: Room, actors=()) -> Scene:
        return cls(tuple(room.objects), tuple(actors))

    def dynamic_at(self, t: float) -> list[Shape]:
        return [actor.shape_at(t) for actor in self.actors]

    def objects_at(self, t: float) -> list[Shape]:
        return [*self.static, *self.dynamic_at(t)]
