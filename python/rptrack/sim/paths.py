"""Robot motions as functions of time: ``path(t) -> (x, y, yaw)``, vectorised over ``t``.

The paths are the ones the paper's custom dataset recorded (square, circle, a robot standing still) plus
the two that stress a tracker's memory: stop-and-go (the robot stands long enough to fade into the
background model, about 2.5 s there) and leave-and-reenter (the track must be dropped and found again).

A path is a schedule of segments: waits, turns in place, straight lines and circular arcs, driven at
Turtlebot speeds. Yaw follows the direction of motion, so at a corner the robot turns on the spot as a
differential drive does. Every path begins with the robot standing for ``initial_wait`` seconds: a robot
that never moved is background to the tracker, so the start is when it becomes detectable. Looping paths
repeat their lap; the others hold their last pose.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

TURTLEBOT_SPEED = 0.25  # m/s, inside the 0.2-0.3 m/s a Turtlebot 2 drives in a lab
TURN_RATE = 1.0  # rad/s when turning in place

_WAIT, _TURN, _LINE, _ARC = 0, 1, 2, 3


def wrap_angle(a):
    """Angles wrapped to [-pi, pi)."""
    return (np.asarray(a, dtype=np.float64) + np.pi) % (2 * np.pi) - np.pi


@dataclass(frozen=True)
class Segment:
    """One piece of a schedule starting at pose (x, y, yaw) and lasting ``duration`` seconds.

    Lines go to (x1, y1), turns rotate by ``dyaw``, arcs run about (cx, cy) at ``omega`` rad/s.
    """

    kind: int
    duration: float
    x: float
    y: float
    yaw: float
    x1: float = 0.0
    y1: float = 0.0
    dyaw: float = 0.0
    cx: float = 0.0
    cy: float = 0.0
    omega: float = 0.0

    def end(self) -> tuple[float, float, float]:
        if self.kind == _LINE:
            return self.x1, self.y1, self.yaw
        if self.kind == _ARC:
            r = np.hypot(self.x - self.cx, self.y - self.cy)
            a = np.arctan2(self.y - self.cy, self.x - self.cx) + self.omega * self.duration
            return self.cx + r * np.cos(a), self.cy + r * np.sin(a), float(
                wrap_angle(self.yaw + self.omega * self.duration))
        return self.x, self.y, float(wrap_angle(self.yaw + self.dyaw))


class PathBuilder:
    """Builds a schedule step by step from a start pose, turning in place before each line."""

    def __init__(self, x: float, y: float, yaw: float = 0.0, speed: float = TURTLEBOT_SPEED,
                 turn_rate: float | None = TURN_RATE):
        if speed <= 0:
            raise ValueError(f"speed must be positive, got {speed}")
        self.start = (float(x), float(y), float(wrap_angle(yaw)))
        self.pose = self.start
        self.speed = float(speed)
        self.turn_rate = turn_rate
        self.segments: list[Segment] = []

    def _add(self, seg: Segment) -> PathBuilder:
        if seg.duration > 0:
            self.segments.append(seg)
        self.pose = seg.end()
        return self

    def wait(self, duration: float) -> PathBuilder:
        x, y, yaw = self.pose
        return self._add(Segment(_WAIT, float(duration), x, y, yaw))

    def turn_to(self, yaw: float) -> PathBuilder:
        x, y, yaw0 = self.pose
        dyaw = float(wrap_angle(yaw - yaw0))
        if abs(dyaw) < 1e-12:
            return self
        if self.turn_rate is None:  # instantaneous heading change
            self.pose = (x, y, float(wrap_angle(yaw)))
            return self
        return self._add(Segment(_TURN, abs(dyaw) / self.turn_rate, x, y, yaw0, dyaw=dyaw))

    def line_to(self, x1: float, y1: float) -> PathBuilder:
        x, y, _ = self.pose
        length = float(np.hypot(x1 - x, y1 - y))
        if length < 1e-12:
            return self
        self.turn_to(np.arctan2(y1 - y, x1 - x))
        x, y, yaw = self.pose
        return self._add(Segment(_LINE, length / self.speed, x, y, yaw, x1=float(x1), y1=float(y1)))

    def arc(self, cx: float, cy: float, angle: float) -> PathBuilder:
        """Drive ``angle`` rad about (cx, cy) (positive: counter-clockwise), facing along the tangent."""
        x, y, _ = self.pose
        r = float(np.hypot(x - cx, y - cy))
        if r < 1e-12:
            raise ValueError("arc centre is the current position")
        a0 = np.arctan2(y - cy, x - cx)
        self.turn_to(a0 + np.sign(angle) * np.pi / 2)
        x, y, yaw = self.pose
        omega = np.sign(angle) * self.speed / r
        return self._add(Segment(_ARC, abs(angle) / abs(omega), x, y, yaw, cx=float(cx), cy=float(cy),
                                 omega=float(omega)))

    def build(self, initial_wait: float = 1.0, loop: bool = True, name: str = "path") -> Path:
        """The path; a looping one first turns back to its start heading so laps join up."""
        if loop:
            x0, y0, _ = self.start
            x, y, _ = self.pose
            if np.hypot(x - x0, y - y0) > 1e-9:
                raise ValueError("a looping path must end where it started")
            self.turn_to(self.start[2])
        return Path(tuple(self.segments), self.start, float(initial_wait), loop, name)


class Path:
    """A robot motion: call it with time(s) in seconds to get (..., 3) arrays of x, y, yaw.

    Time 0 is the first frame; before ``initial_wait`` the robot stands at its start pose.
    """

    def __init__(self, segments: tuple[Segment, ...], start, initial_wait: float = 1.0, loop: bool = True,
                 name: str = "path"):
        if initial_wait < 0:
            raise ValueError("initial_wait must be non-negative")
        self.segments = tuple(segments)
        self.start = tuple(float(v) for v in start)
        self.initial_wait = float(initial_wait)
        self.loop = bool(loop) and len(self.segments) > 0
        self.name = name
        fields = ("kind", "duration", "x", "y", "yaw", "x1", "y1", "dyaw", "cx", "cy", "omega")
        self._arr = {f: np.array([getattr(s, f) for s in self.segments], dtype=np.float64) for f in fields}
        self._t0 = np.concatenate([[0.0], np.cumsum(self._arr["duration"])])
        self.period = float(self._t0[-1])  # one lap (or the whole schedule), excluding the initial wait

    def __repr__(self) -> str:
        return (f"Path({self.name!r}, period={self.period:.2f} s, initial_wait={self.initial_wait}, "
                f"loop={self.loop})")

    @property
    def total_time(self) -> float:
        """Initial wait plus one lap: the time by which every part of the path has been driven once."""
        return self.initial_wait + self.period

    def _locate(self, t) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Per time: segment index, time into that segment, whether it is inside the schedule at all."""
        t = np.asarray(t, dtype=np.float64)
        tau = t - self.initial_wait
        started = tau >= 0
        if self.period <= 0:
            z = np.zeros(t.shape)
            return z.astype(np.intp), z, np.zeros(t.shape, dtype=bool)
        if self.loop:
            tau = np.mod(tau, self.period)
        within = started & (self.loop | (tau < self.period))
        tau = np.clip(tau, 0.0, self.period)
        idx = np.clip(np.searchsorted(self._t0, tau, side="right") - 1, 0, len(self.segments) - 1)
        return idx, tau - self._t0[idx], within

    def __call__(self, t) -> np.ndarray:
        t = np.asarray(t, dtype=np.float64)
        if not self.segments:
            return np.broadcast_to(np.asarray(self.start), t.shape + (3,)).copy()
        idx, dt, _ = self._locate(t)
        a = {k: v[idx] for k, v in self._arr.items()}
        dur = a["duration"]
        frac = np.clip(dt / dur, 0.0, 1.0)
        is_line = a["kind"] == _LINE
        x = np.where(is_line, a["x"] + (a["x1"] - a["x"]) * frac, a["x"])
        y = np.where(is_line, a["y"] + (a["y1"] - a["y"]) * frac, a["y"])
        yaw = a["yaw"] + a["dyaw"] * frac
        is_arc = a["kind"] == _ARC
        if np.any(is_arc):
            r = np.hypot(a["x"] - a["cx"], a["y"] - a["cy"])
            a0 = np.arctan2(a["y"] - a["cy"], a["x"] - a["cx"])
            turned = a["omega"] * np.minimum(dt, dur)
            x = np.where(is_arc, a["cx"] + r * np.cos(a0 + turned), x)
            y = np.where(is_arc, a["cy"] + r * np.sin(a0 + turned), y)
            yaw = np.where(is_arc, a["yaw"] + turned, yaw)
        before = (t - self.initial_wait) < 0
        x = np.where(before, self.start[0], x)
        y = np.where(before, self.start[1], y)
        yaw = np.where(before, self.start[2], yaw)
        return np.stack([x, y, wrap_angle(yaw)], axis=-1)

    def moving(self, t) -> np.ndarray:
        """Whether the robot drives or turns at time(s) ``t`` (False while waiting or after the end)."""
        t = np.asarray(t, dtype=np.float64)
        if not self.segments:
            return np.zeros(t.shape, dtype=bool)
        idx, _, within = self._locate(t)
        return within & (self._arr["kind"][idx] != _WAIT)


def static_path(x: float, y: float, yaw: float = 0.0) -> Path:
    """A robot that never moves."""
    return Path((), (x, y, float(wrap_angle(yaw))), 0.0, False, "static")


def square_path(center=(1.7, 1.7), side: float = 1.0, speed: float = TURTLEBOT_SPEED,
                initial_wait: float = 1.0, turn_rate: float | None = TURN_RATE, ccw: bool = True) -> Path:
    """Laps of a square of ``side`` metres about ``center``, starting at its (-x, -y) corner."""
    return _polygon(_square_corners(center, side, ccw), speed, initial_wait, turn_rate, {}, "square")


def circle_path(center=(1.7, 1.7), radius: float = 0.6, speed: float = TURTLEBOT_SPEED,
                initial_wait: float = 1.0, ccw: bool = True) -> Path:
    """Laps of a circle, starting at its +x point facing along the tangent."""
    cx, cy = center
    yaw0 = np.pi / 2 if ccw else -np.pi / 2
    b = PathBuilder(cx + radius, cy, yaw0, speed)
    b.arc(cx, cy, 2 * np.pi if ccw else -2 * np.pi)
    return b.build(initial_wait, loop=True, name="circle")


def stop_and_go_path(center=(1.7, 1.7), side: float = 1.0, stop_duration: float = 12.0,
                     speed: float = TURTLEBOT_SPEED, initial_wait: float = 1.0,
                     turn_rate: float | None = TURN_RATE) -> Path:
    """Laps of a square with a stop of ``stop_duration`` seconds halfway along its first side.

    The stop is long enough for the tracker's background model to absorb the robot (2.5 s to reach its
    threshold), so moving again tests that the track is kept or re-found.
    """
    c = _square_corners(center, side, True)
    mid = ((c[0][0] + c[1][0]) / 2, (c[0][1] + c[1][1]) / 2)
    return _polygon([c[0], mid, *c[1:]], speed, initial_wait, turn_rate, {1: stop_duration}, "stop_and_go")


def leave_reenter_path(inside=((1.3, 1.4), (2.5, 1.4), (3.55, 0.9)), exit_to=(3.55, -1.2),
                       away_duration: float = 8.0, speed: float = TURTLEBOT_SPEED, initial_wait: float = 1.0,
                       turn_rate: float | None = TURN_RATE) -> Path:
    """Drive through ``inside`` waypoints to ``exit_to`` (out of view, e.g. through a door), stay away for
    ``away_duration`` seconds, come back the same way; repeat.
    """
    pts = [tuple(p) for p in inside]
    loop = [*pts, tuple(exit_to), *reversed(pts[1:])]  # back through the door, then home
    return _polygon(loop, speed, initial_wait, turn_rate, {len(pts): away_duration}, "leave_reenter")


def waypoint_path(points, speed: float = TURTLEBOT_SPEED, pauses: dict[int, float] | None = None,
                  loop: bool = True, initial_wait: float = 1.0, turn_rate: float | None = TURN_RATE,
                  name: str = "waypoints") -> Path:
    """Straight lines through ``points``; ``pauses`` maps a waypoint index to seconds to stand there.

    A looping path drives back from the last point to the first.
    """
    pts = [tuple(map(float, p)) for p in points]
    if len(pts) < 2:
        raise ValueError("a waypoint path needs at least two points")
    if loop:
        return _polygon(pts, speed, initial_wait, turn_rate, dict(pauses or {}), name)
    b = PathBuilder(*pts[0], _heading(pts[0], pts[1]), speed, turn_rate)
    for i, p in enumerate(pts):
        b.line_to(*p)
        if pauses and i in pauses:
            b.wait(pauses[i])
    return b.build(initial_wait, loop=False, name=name)


def _heading(p, q) -> float:
    return float(np.arctan2(q[1] - p[1], q[0] - p[0]))


def _square_corners(center, side, ccw):
    cx, cy = center
    h = side / 2
    corners = [(cx - h, cy - h), (cx + h, cy - h), (cx + h, cy + h), (cx - h, cy + h)]
    return corners if ccw else [corners[0], corners[3], corners[2], corners[1]]


def _polygon(pts, speed, initial_wait, turn_rate, pauses, name) -> Path:
    """A closed loop through ``pts`` (back to the first), standing ``pauses[i]`` s at point i."""
    b = PathBuilder(*pts[0], _heading(pts[0], pts[1]), speed, turn_rate)
    if 0 in pauses:
        b.wait(pauses[0])
    for i, p in enumerate([*pts[1:], pts[0]], start=1):
        b.line_to(*p)
        if i in pauses:
            b.wait(pauses[i])
    return b.build(initial_wait, loop=True, name=name)


PATHS = {
    "square": square_path,
    "circle": circle_path,
    "stop_and_go": stop_and_go_path,
    "leave_reenter": leave_reenter_path,
}
