"""Things in the lab that are not the robot but move: a walking person and a chair that is moved once.

Both are scene actors (:class:`~rptrack.sim.scene.Scene` takes anything with ``shape_at(t)``) made of
primitives posed per stamp, so they occlude the robot and appear in the clouds with their own hit ids; the
ground truth ignores them. A tracker must neither follow the person nor take the chair for a robot once
the chair stands still again.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rptrack.sim.paths import Path, polygon_path, wrap_angle
from rptrack.sim.primitives import Capsule, Compound, Sphere
from rptrack.sim.shapes import Box, Cylinder, Shape

PERSON_SPEED = 1.2  # m/s, a usual indoor walking speed
PERSON_HEIGHT = 1.75


def person_path(waypoints=((3.55, -0.8), (3.55, 0.6), (0.7, 0.7), (0.7, 3.0), (2.8, 4.2), (3.4, 2.8)),
                speed: float = PERSON_SPEED, pauses: dict[int, float] | None = None, initial_wait: float = 2.0,
                turn_rate: float = 4.0) -> Path:
    """A person's walk, looped: by default in through the south door, along the front of the corner
    camera's work area, round its west and north sides and back out through the door (about 20 s a lap
    with a 3 s stop outside)."""
    pts = [tuple(map(float, p)) for p in waypoints]
    return polygon_path(pts, speed, initial_wait, turn_rate, {0: 3.0} if pauses is None else pauses, "person")


@dataclass(frozen=True, eq=False)
class WalkingPerson:
    """A person walking ``path`` (a ground path, normally at 1.2 m/s): cylinder torso, sphere head, and
    capsule legs and arms that swing with the distance walked (one gait cycle per ``stride`` m), so they
    stand still when the person does. ``height`` scales the whole body."""

    path: Path
    height: float = PERSON_HEIGHT
    stride: float = 1.4
    swing_deg: float = 25.0
    name: str = "person"

    def __post_init__(self):
        if not (self.height > 0 and self.stride > 0):
            raise ValueError("a person needs a positive height and stride")

    def pose(self, t) -> np.ndarray:
        """(..., 4): x, y, z, yaw of the body's centre (half its height above the floor)."""
        xyyaw = np.asarray(self.path(t), dtype=np.float64)
        z = np.full(xyyaw.shape[:-1], self.height / 2)
        return np.stack([xyyaw[..., 0], xyyaw[..., 1], z, xyyaw[..., 2]], axis=-1)

    def swing(self, t) -> np.ndarray:
        """Leg angle (rad, forward positive) of the left leg at time(s) ``t``; the right leg mirrors it."""
        walked = self.path.distance(t) if hasattr(self.path, "distance") else np.zeros(np.shape(t))
        return np.radians(self.swing_deg) * np.sin(2 * np.pi * np.asarray(walked) / self.stride)

    def body(self, swing: float = 0.0) -> Compound:
        """The person at the origin facing +x, feet on the floor, left leg swung by ``swing`` rad."""
        k = self.height / PERSON_HEIGHT
        hip, leg, shoulder, arm = 0.9 * k, 0.83 * k, 1.42 * k, 0.58 * k
        parts: list[Shape] = [
            Cylinder((0.0, 0.0, 1.18 * k), 0.17 * k, 0.56 * k, "torso"),
            Cylinder((0.0, 0.0, 1.5 * k), 0.05 * k, 0.12 * k, "neck"),
            Sphere((0.0, 0.0, 1.64 * k), 0.11 * k, "head"),
        ]
        r_leg = 0.07 * k
        for side, phi in ((1.0, swing), (-1.0, -swing)):
            foot = (leg * np.sin(phi), side * 0.1 * k, hip - leg * np.cos(phi) + r_leg)
            parts.append(Capsule((0.0, side * 0.1 * k, hip), foot, r_leg, "leg"))
            psi = -0.8 * phi  # arms swing against the legs
            hand = (arm * np.sin(psi), side * 0.23 * k, shoulder - arm * np.cos(psi))
            parts.append(Capsule((0.0, side * 0.22 * k, shoulder), hand, 0.045 * k, "arm"))
        return Compound(tuple(parts), self.name)

    def shape_at(self, t: float) -> Compound:
        x, y, _, yaw = self.pose(float(t))
        return self.body(float(self.swing(float(t)))).placed(x, y, 0.0, yaw)


def chair_parts(seat_height: float = 0.45, size: float = 0.45, back_height: float = 0.45) -> tuple[Shape, ...]:
    """An office-style chair facing +x, feet on the floor: seat, four legs and a backrest."""
    leg = 0.03
    seat_t = 0.04
    parts: list[Shape] = [Box((0.0, 0.0, seat_height - seat_t / 2), (size, size, seat_t), 0.0, "seat")]
    h = seat_height - seat_t
    off = size / 2 - leg
    for sx in (-1, 1):
        for sy in (-1, 1):
            parts.append(Box((sx * off, sy * off, h / 2), (leg, leg, h), 0.0, "leg"))
    parts.append(Box((-size / 2 + 0.02, 0.0, seat_height + back_height / 2), (0.04, size, back_height), 0.0,
                     "backrest"))
    return tuple(parts)


@dataclass(frozen=True, eq=False)
class MovedObject:
    """Furniture that stands at ``start`` (x, y, yaw), is moved to ``end`` starting at ``t_move`` (taking
    ``move_duration`` s, sliding in a straight line; 0 jumps) and stands there afterwards.

    ``parts`` are in the object's own frame, feet on the floor at the origin.
    """

    parts: tuple[Shape, ...]
    start: tuple[float, float, float]
    end: tuple[float, float, float]
    t_move: float
    move_duration: float = 1.0
    name: str = "chair"

    def __post_init__(self):
        object.__setattr__(self, "parts", tuple(self.parts))
        object.__setattr__(self, "start", tuple(float(v) for v in self.start))
        object.__setattr__(self, "end", tuple(float(v) for v in self.end))
        if len(self.start) != 3 or len(self.end) != 3 or not self.parts:
            raise ValueError("a moved object needs parts and start and end poses (x, y, yaw)")
        if self.move_duration < 0:
            raise ValueError("move_duration must be non-negative")

    @classmethod
    def chair(cls, start=(2.9, 0.7, 0.3), end=(0.8, 2.9, -0.6), t_move: float = 10.0,
              move_duration: float = 1.0, name: str = "chair") -> MovedObject:
        """A chair moved once: by default from in front of the work area to its west side at 10 s."""
        return cls(chair_parts(), start, end, t_move, move_duration, name)

    def pose(self, t) -> np.ndarray:
        """(..., 3): x, y, yaw at time(s) ``t``."""
        t = np.asarray(t, dtype=np.float64)
        if self.move_duration > 0:
            frac = np.clip((t - self.t_move) / self.move_duration, 0.0, 1.0)
        else:
            frac = (t >= self.t_move).astype(np.float64)
        a, b = np.asarray(self.start), np.asarray(self.end)
        dyaw = float(wrap_angle(b[2] - a[2]))
        xy = a[:2] + frac[..., None] * (b[:2] - a[:2])
        yaw = wrap_angle(a[2] + frac * dyaw)
        return np.concatenate([xy, yaw[..., None]], axis=-1)

    def moving(self, t) -> np.ndarray:
        t = np.asarray(t, dtype=np.float64)
        return (t >= self.t_move) & (t < self.t_move + self.move_duration)

    def shape_at(self, t: float) -> Compound:
        x, y, yaw = self.pose(float(t))
        return Compound(tuple(p.placed(x, y, 0.0, yaw) for p in self.parts), self.name)
