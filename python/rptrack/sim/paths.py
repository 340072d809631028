"""Robot motions as functions of time: ``path(t) -> (x, y, yaw)``, vectorised over ``t``.

Every path also answers ``position(t) -> (x, y, z, yaw)``, where z is the height of the robot's lowest
point above the floor: 0 for these ground paths, the flight's height for the 3-D flights of
:mod:`rptrack.sim.flights` (drones). The scene's actors use it, so the ground truth of a flying robot follows
its altitude.

The paths are the ones the paper's custom dataset recorded (square, circle, a robot standing still) plus
the two that stress a tracker's memory: stop-and-go (the robot stands long enough to fade into the
background model, about 2.5 s there) and leave-and-reenter (the track must be dropped and found again).

A path is a schedule of segments: waits, turns in place, straight lines and circular arcs, driven at
Turtlebot speeds. Yaw follows the direction of motion, so at a corner the robot turns on the spot as a
differential drive does. Every path begins with the robot standing for ``initial_wait`` seconds: a robot
that never moved is background to the tracker, so the start is when it becomes detectable. Looping paths
repeat their lap; the others hold their last pose.

Beyond the paper's paths: forward-backward and left-right (relative to the corner camera's view), slalom,
and smooth random loops through seeded waypoints (curves are driven as dense polylines whose small heading
changes are steered, not turned on the spot).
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
                 turn_rate: float | None = TURN_RATE, min_turn: float = 0.0):
        """``min_turn`` (rad): heading changes smaller than this are steered (instantaneous), larger ones
        are turns in place at ``turn_rate``; 0 turns in place at every corner."""
        if speed <= 0:
            raise ValueError(f"speed must be positive, got {speed}")
        self.start = (float(x), float(y), float(wrap_angle(yaw)))
        self.pose = self.start
        self.speed = float(speed)
        self.turn_rate = turn_rate
        self.min_turn = float(min_turn)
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
        if self.turn_rate is None or abs(dyaw) < self.min_turn:  # instantaneous heading change
            self.pose = (x, y, float(wrap_angle(yaw)))
            return self
        return self._add(Segment(_TURN, abs(dyaw) / self.turn_rate, x, y, yaw0, dyaw=dyaw))

    def line_to(self, x1: float, y1: float, reverse: bool = False) -> PathBuilder:
        """Drive straight to (x1, y1), facing along the line (backing up with ``reverse``)."""
        x, y, _ = self.pose
        length = float(np.hypot(x1 - x, y1 - y))
        if length < 1e-12:
            return self
        self.turn_to(np.arctan2(y1 - y, x1 - x) + (np.pi if reverse else 0.0))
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
        a = self._arr
        radius = np.hypot(a["x"] - a["cx"], a["y"] - a["cy"]) if self.segments else np.zeros(0)
        self._length = np.where(a["kind"] == _LINE, np.hypot(a["x1"] - a["x"], a["y1"] - a["y"]),
                                np.where(a["kind"] == _ARC, radius * np.abs(a["omega"]) * a["duration"], 0.0))
        self._l0 = np.concatenate([[0.0], np.cumsum(self._length)])
        self.length = float(self._l0[-1])  # distance driven in one lap (or the whole schedule)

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

    def position(self, t) -> np.ndarray:
        """(..., 4): x, y, z, yaw with z = 0: a ground robot's footprint stays on the floor."""
        xyyaw = self(t)
        return np.stack([xyyaw[..., 0], xyyaw[..., 1], np.zeros(xyyaw.shape[:-1]), xyyaw[..., 2]], axis=-1)

    def distance(self, t) -> np.ndarray:
        """Distance driven (m) from the start up to time(s) ``t``, over all laps (turns add nothing)."""
        t = np.asarray(t, dtype=np.float64)
        if not self.segments:
            return np.zeros(t.shape)
        idx, dt, _ = self._locate(t)
        frac = np.clip(dt / self._arr["duration"][idx], 0.0, 1.0)
        d = self._l0[idx] + self._length[idx] * frac
        tau = t - self.initial_wait
        if self.loop and self.period > 0:
            d = d + np.floor(np.maximum(tau, 0.0) / self.period) * self.length
        return np.where(tau < 0, 0.0, d)


def static_path(x: float, y: float, yaw: float = 0.0) -> Path:
    """A robot that never moves."""
    return Path((), (x, y, float(wrap_angle(yaw))), 0.0, False, "static")


def square_path(center=(1.7, 1.7), side: float = 1.0, speed: float = TURTLEBOT_SPEED,
                initial_wait: float = 1.0, turn_rate: float | None = TURN_RATE, ccw: bool = True) -> Path:
    """Laps of a square of ``side`` metres about ``center``, starting at its (-x, -y) corner."""
    return polygon_path(_square_corners(center, side, ccw), speed, initial_wait, turn_rate, {}, "square")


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
    return polygon_path([c[0], mid, *c[1:]], speed, initial_wait, turn_rate, {1: stop_duration}, "stop_and_go")


def leave_reenter_path(inside=((1.3, 1.4), (2.5, 1.4), (3.55, 0.9)), exit_to=(3.55, -1.2),
                       away_duration: float = 8.0, speed: float = TURTLEBOT_SPEED, initial_wait: float = 1.0,
                       turn_rate: float | None = TURN_RATE) -> Path:
    """Drive through ``inside`` waypoints to ``exit_to`` (out of view, e.g. through a door), stay away for
    ``away_duration`` seconds, come back the same way; repeat.
    """
    pts = [tuple(p) for p in inside]
    loop = [*pts, tuple(exit_to), *reversed(pts[1:])]  # back through the door, then home
    return polygon_path(loop, speed, initial_wait, turn_rate, {len(pts): away_duration}, "leave_reenter")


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
        return polygon_path(pts, speed, initial_wait, turn_rate, dict(pauses or {}), name)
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


def polygon_path(pts, speed, initial_wait, turn_rate, pauses, name) -> Path:
    """A closed loop through ``pts`` (back to the first) at ``speed``, turning in place at ``turn_rate``,
    standing ``pauses[i]`` s at point i; looped after ``initial_wait`` s."""
    b = PathBuilder(*pts[0], _heading(pts[0], pts[1]), speed, turn_rate)
    if 0 in pauses:
        b.wait(pauses[0])
    for i, p in enumerate([*pts[1:], pts[0]], start=1):
        b.line_to(*p)
        if i in pauses:
            b.wait(pauses[i])
    return b.build(initial_wait, loop=True, name=name)


# --- more ground paths -------------------------------------------------------------------------------------

# The corner camera sits at the room's south-west corner looking along +x+y: moving along that diagonal is
# towards and away from it, moving along the other diagonal is across its view.
TOWARDS_CORNER_CAMERA = np.pi / 4
ACROSS_CORNER_CAMERA = -np.pi / 4
STEER_BELOW = 0.6  # rad: on curves, heading changes below this are steered rather than turned in place


def forward_backward_path(center=(1.7, 1.7), length: float = 1.4, heading: float = TOWARDS_CORNER_CAMERA,
                          speed: float = TURTLEBOT_SPEED, pause: float = 1.0, reverse: bool = True,
                          initial_wait: float = 1.0, turn_rate: float | None = TURN_RATE,
                          name: str = "forward_backward") -> Path:
    """Back and forth along a line of ``length`` through ``center`` in direction ``heading``, standing
    ``pause`` s at each end; ``reverse`` backs up on the way back (a differential drive's forward-backward
    test), otherwise the robot turns around. The default line runs towards and away from the corner camera.
    """
    c, s = np.cos(heading), np.sin(heading)
    p0 = (center[0] - c * length / 2, center[1] - s * length / 2)
    p1 = (center[0] + c * length / 2, center[1] + s * length / 2)
    b = PathBuilder(*p0, heading, speed, turn_rate)
    b.line_to(*p1).wait(pause)
    b.line_to(*p0, reverse=reverse).wait(pause)
    return b.build(initial_wait, loop=True, name=name)


def left_right_path(center=(1.7, 1.7), length: float = 1.4, heading: float = ACROSS_CORNER_CAMERA,
                    **kwargs) -> Path:
    """:func:`forward_backward_path` across the corner camera's view: the robot moves left and right in it."""
    kwargs.setdefault("name", "left_right")
    return forward_backward_path(center, length, heading, **kwargs)


def curve_path(points, speed: float = TURTLEBOT_SPEED, loop: bool = True, initial_wait: float = 1.0,
               turn_rate: float | None = TURN_RATE, min_turn: float = STEER_BELOW, name: str = "curve") -> Path:
    """Drive along a dense polyline ``points`` (a sampled curve): small heading changes are steered,
    corners sharper than ``min_turn`` are turned in place. A looping path returns to the first point."""
    pts = np.asarray(points, dtype=np.float64)[:, :2]
    if len(pts) < 2:
        raise ValueError("a curve needs at least two points")
    step = np.r_[True, np.hypot(*np.diff(pts, axis=0).T) > 1e-9]
    pts = pts[step]
    b = PathBuilder(*pts[0], _heading(pts[0], pts[1]), speed, turn_rate, min_turn)
    for p in pts[1:]:
        b.line_to(*p)
    if loop:
        b.line_to(*pts[0])
    return b.build(initial_wait, loop=loop, name=name)


def slalom_path(start=(0.95, 1.7), end=(2.65, 1.7), amplitude: float = 0.3, cones: int = 4,
                speed: float = TURTLEBOT_SPEED, spacing: float = 0.02, initial_wait: float = 1.0,
                turn_rate: float | None = TURN_RATE) -> Path:
    """Weave from ``start`` to ``end`` past ``cones`` imaginary cones on the line (alternating sides,
    ``amplitude`` m off it), turn on the spot and weave back; repeat."""
    p0, p1 = np.asarray(start, dtype=np.float64), np.asarray(end, dtype=np.float64)
    length = float(np.linalg.norm(p1 - p0))
    if length <= 0 or cones < 1:
        raise ValueError("a slalom needs distinct ends and at least one cone")
    along = (p1 - p0) / length
    normal = np.array([-along[1], along[0]])
    s = np.linspace(0.0, length, max(int(np.ceil(length / spacing)), 8) + 1)
    out = p0 + s[:, None] * along + (amplitude * np.sin(np.pi * cones * s / length))[:, None] * normal
    return curve_path(np.concatenate([out, out[-2::-1]]), speed, True, initial_wait, turn_rate, name="slalom")


def resample_polyline(points: np.ndarray, spacing: float) -> np.ndarray:
    """The polyline resampled at equal arc-length steps of about ``spacing`` (ends kept)."""
    seg = np.linalg.norm(np.diff(points, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    n = max(int(np.ceil(s[-1] / spacing)), 1)
    u = np.linspace(0.0, s[-1], n + 1)
    return np.column_stack([np.interp(u, s, points[:, k]) for k in range(points.shape[1])])


def closed_spline(waypoints: np.ndarray, spacing: float) -> np.ndarray:
    """A smooth closed curve through ``waypoints`` (periodic cubic spline over chord length), sampled
    every ``spacing`` m; the last sample repeats the first."""
    from scipy.interpolate import CubicSpline

    pts = np.vstack([waypoints, waypoints[:1]])
    chord = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))])
    spline = CubicSpline(chord, pts, bc_type="periodic")
    dense = spline(np.linspace(0.0, chord[-1], 200 * len(waypoints) + 1))
    return resample_polyline(dense, spacing)


def random_waypoints(rng: np.random.Generator, lo: np.ndarray, hi: np.ndarray, n: int,
                      min_step: float) -> np.ndarray:
    """``n`` uniform points in the box [lo, hi], each at least ``min_step`` from the one before."""
    pts = [rng.uniform(lo, hi)]
    while len(pts) < n:
        p = rng.uniform(lo, hi)
        if np.linalg.norm(p - pts[-1]) >= min_step or rng.random() < 0.01:
            pts.append(p)
    return np.array(pts)


def random_path(area=((1.1, 1.1), (2.5, 2.5)), n_waypoints: int = 6, seed: int = 0,
                speed: float = TURTLEBOT_SPEED, spacing: float = 0.02, initial_wait: float = 1.0,
                turn_rate: float | None = TURN_RATE) -> Path:
    """Laps of a smooth closed curve through ``n_waypoints`` random points (seeded) of the floor ``area``
    ((x0, y0), (x1, y1)); the curve is clipped to the area where the spline overshoots it."""
    lo, hi = (np.asarray(v, dtype=np.float64) for v in area)
    if np.any(hi <= lo) or n_waypoints < 3:
        raise ValueError("random_path needs a non-empty area and at least 3 waypoints")
    rng = np.random.default_rng(seed)
    margin = 0.1 * (hi - lo)
    way = random_waypoints(rng, lo + margin, hi - margin, n_waypoints, 0.35 * float(np.min(hi - lo)))
    curve = np.clip(closed_spline(way, spacing), lo, hi)
    return curve_path(curve[:-1], speed, True, initial_wait, turn_rate, name="random")


PATHS = {
    "square": square_path,
    "circle": circle_path,
    "stop_and_go": stop_and_go_path,
    "leave_reenter": leave_reenter_path,
    "forward_backward": forward_backward_path,
    "left_right": left_right_path,
    "slalom": slalom_path,
    "random": random_path,
}
