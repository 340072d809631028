"""The floor under a sensor with no known pose, found in its own cloud whatever way the sensor is mounted.

Which way is up cannot be read from a frame id (a folder of PCDs in a camera's optical frame is named after
the folder), so it is found from the scene:

1. **Up candidates.** The dominant planes of the cloud (:mod:`.planes`) are the room's surfaces: floor,
   walls, ceiling, table tops. Each plane's normal, taken as pointing up (the plane is below the sensor:
   a floor) or down (above it: a ceiling), is a candidate up direction.
2. **Usual mountings.** A candidate is ranked by how far it is from the up direction of a usual mounting
   (:data:`MOUNTINGS`): a LiDAR or body frame (x forward, z up) pitched between 30 degrees up and 60 down,
   or, for a cloud that lies wholly in front of the sensor along z as a camera's does, a camera optical
   frame (z forward, y down) tilted between 20 degrees up and 75 down; within 20 degrees (roll, or tilt
   beyond the range) of one. Walls fit none of these (their normals are level where the sensor's up is
   not), and neither does the ceiling (it faces down). Upside-down and sideways mountings are not guessed:
   an upright LiDAR that sees the ceiling but not the floor looks exactly like an upside-down one that
   sees only the floor, so those need the up axis stated (``--up``).
3. **The floor along up.** For each candidate in turn, the floor is the lowest level below the sensor
   (by at least 5 cm) that holds a fair share of the points
   (:func:`rptrack.pipeline.ground.floor_level`), refitted as a plane on the points at that level; it must
   face up within 15 degrees of the candidate and have next to nothing behind it: walls and furniture
   stand on it, on the sensor's side, and only noise lies below. (A plane through a LiDAR, its own scan
   cone, has the real floor behind it.) A candidate without such a floor (a wall's direction) is passed
   over; when none has one, the error says what the level planes were.

An up axis the user states (``--up -y``) replaces steps 1-2: the candidates are then the planes' normals
within 75 degrees of it, and the axis itself; the tilt is read against the sensor's forward axis (z for
an x or y up axis, else x).
:func:`floor_alignment` turns the floor into the frame the tracker wants: z up, origin on the floor below
the sensor, x along the sensor's forward axis projected on the floor.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rptrack.pipeline.ground import floor_level
from rptrack.sensors.planes import (
    BEHIND_MARGIN,
    DISTANCE,
    Plane,
    dominant_planes,
    fit_plane,
    refine_plane,
    voxelised,
)

AXES = {name: sign * np.eye(3)[i] for i, axis in enumerate("xyz") for name, sign in ((axis, 1.0), (f"-{axis}", -1.0))}

MAX_DEVIATION = 20.0  # deg, from a usual mounting's up direction
USER_CONE = 75.0  # deg, from the up axis the user gave
NEAR_BEST = 5.0  # deg: candidates this close to the best ranked one are ordered by the points they explain
MIN_HEIGHT = 0.05  # m, the least height the search accepts
FACING = np.cos(np.radians(15.0))  # the refitted floor's normal within this of the candidate up
MAX_BEHIND = 0.1  # share of the cloud allowed behind the floor (noise, a slope, a stairwell)
MIN_FLOOR_SHARE = 0.01  # of the cloud's voxels on the floor plane, and at least
MIN_FLOOR_VOXELS = 60
CAMERA_SHARE = 0.98  # of the points in front (z > 0): the cloud may be a camera's optical frame
_BAND = 0.25  # m, points this close to the floor level are refitted as the floor plane
_MERGE = np.cos(np.radians(10.0))


class FloorNotFound(ValueError):
    """No floor in a cloud; the message says what was found instead (one line)."""


@dataclass(frozen=True)
class Mounting:
    """A way sensors are mounted: the up direction in the sensor's frame at tilt 0 (``up``), the direction
    it turns to as the sensor tilts down (``down``: minus the forward axis), the forward and side axes,
    and the usual tilts (deg, down positive)."""

    name: str
    up: np.ndarray
    forward: np.ndarray
    side: np.ndarray
    tilts: tuple[float, float]
    camera: bool = False  # only for clouds in front of the sensor along z (camera optical frames)
    cone: float | None = None  # deg: any up direction this close to ``up`` fits (a user-given axis)

    def deviation(self, up: np.ndarray) -> float:
        """Degrees between ``up`` and the nearest up direction this mounting has at its usual tilts."""
        if self.cone is not None:
            return max(0.0, float(np.degrees(np.arccos(np.clip(up @ self.up, -1.0, 1.0)))) - self.cone)
        tilt = np.degrees(np.arctan2(-(up @ self.forward), up @ self.up))
        t = np.radians(np.clip(tilt, *self.tilts))
        nearest = np.cos(t) * self.up - np.sin(t) * self.forward
        return float(np.degrees(np.arccos(np.clip(up @ nearest, -1.0, 1.0))))


def _mounting(name, up, forward, tilts, camera=False) -> Mounting:
    up, forward = AXES[up], AXES[forward]
    return Mounting(name, up, forward, np.cross(up, forward), tilts, camera)


MOUNTINGS = (
    _mounting("upright (x forward, z up)", "z", "x", (-30.0, 60.0)),
    _mounting("camera optical frame (z forward, y down)", "-y", "z", (-20.0, 75.0), camera=True),
)


def parse_up(value) -> np.ndarray | None:
    """The unit vector of an up axis given as ``x``, ``-y``, ... (or a 3-vector); None for None."""
    if value is None:
        return None
    if isinstance(value, str):
        key = value.strip().lower().lstrip("+")
        if key not in AXES:
            raise ValueError(f"up axis must be one of x, y, z, -x, -y, -z, got {value!r}")
        return AXES[key].copy()
    v = np.asarray(value, np.float64).reshape(-1)
    if v.shape != (3,) or not np.isfinite(v).all() or np.linalg.norm(v) < 1e-9:
        raise ValueError(f"up axis must be x, y, z, -x, -y, -z or a non-zero 3-vector, got {value!r}")
    return v / np.linalg.norm(v)


def user_mounting(up: np.ndarray) -> Mounting:
    """The mounting of a user-given up axis: any up direction within ``USER_CONE`` degrees of it (a camera
    with up axis -y may look down steeply); forward is z for an x or y up axis (optical-like), else x."""
    forward = AXES["z"] if abs(up[2]) < 0.5 else AXES["x"]
    forward = forward - (forward @ up) * up
    forward /= np.linalg.norm(forward)
    return Mounting("as given (--up)", up, forward, np.cross(up, forward), (-USER_CONE, USER_CONE), cone=USER_CONE)


@dataclass(frozen=True)
class Floor:
    """The floor in sensor coordinates: ``normal . p + offset = 0``, normal up, ``offset`` the sensor's
    height; ``inliers``: voxels on it; the mounting it was read with."""

    normal: np.ndarray
    offset: float
    inliers: int
    mounting: Mounting

    @property
    def height(self) -> float:
        return self.offset

    @property
    def forward(self) -> np.ndarray:
        """The sensor's forward axis (its viewing direction) for the tilt and the floor frame's x."""
        return self.mounting.forward

    @property
    def tilt(self) -> float:
        """Degrees the forward axis points below the horizontal (negative: above)."""
        return tilt_and_roll(self.normal, self.mounting)[0]

    @property
    def roll(self) -> float:
        """Degrees the sensor is turned about its forward axis."""
        return tilt_and_roll(self.normal, self.mounting)[1]


@dataclass
class _Candidate:
    up: np.ndarray
    mounting: Mounting
    deviation: float
    weight: int  # voxels of the planes along this direction


def camera_like(points: np.ndarray) -> bool:
    """Whether (nearly) every point lies in front of the sensor along z, as in a camera's optical frame."""
    return len(points) > 0 and float(np.mean(points[:, 2] > 0)) >= CAMERA_SHARE


def _candidates(planes: list[Plane], mountings, max_deviation: float) -> list[_Candidate]:
    """Up directions from the planes' normals (both ways), each with its best-fitting mounting, merged."""
    out: list[_Candidate] = []
    for plane in planes:
        for up in (plane.normal, -plane.normal):
            dev, i = min((m.deviation(up), i) for i, m in enumerate(mountings))
            if dev > max_deviation:
                continue
            same = next((c for c in out if c.up @ up > _MERGE), None)
            if same is None:
                out.append(_Candidate(up, mountings[i], dev, plane.inliers))
            else:
                same.weight += plane.inliers
                if dev < same.deviation:
                    same.up, same.mounting, same.deviation = up, mountings[i], dev
    return out


def _ordered(cands: list[_Candidate]) -> list[_Candidate]:
    """The least deviation first, where candidates within NEAR_BEST degrees of each other go by the points
    their planes hold (a level camera's floor and a wall ahead it sees as a camera looking down both fit)."""
    rest = sorted(cands, key=lambda c: c.deviation)
    out = []
    while rest:
        group = [c for c in rest if c.deviation <= rest[0].deviation + NEAR_BEST]
        out += sorted(group, key=lambda c: -c.weight)
        rest = [c for c in rest if not any(c is g for g in group)]
    return out


def floor_along(points: np.ndarray, up: np.ndarray, min_height: float = MIN_HEIGHT, seed: int = 0):
    """The floor below the sensor for up direction ``up``: (normal, offset, inliers), or None.

    ``points`` are voxelised sensor coordinates. The lowest well-filled level along ``up`` at least
    ``min_height`` below the sensor is refitted as a plane on the points within 25 cm of it (which absorbs
    a candidate a degree or two off the floor's normal, as a ceiling's may be).
    """
    pts64 = points.astype(np.float64)
    z = pts64 @ up
    below = z <= -min_height
    if below.sum() < MIN_FLOOR_VOXELS:
        return None
    found = floor_level(z[below])
    if found is None:
        return None
    band = np.ascontiguousarray(points[np.abs(z - found[0]) < _BAND])
    fit = fit_plane(band, DISTANCE, seed)
    if fit is None:
        return None
    n, d, inliers = refine_plane(points, *fit[:2])
    if n @ up < FACING or d < min_height:
        return None
    h = pts64 @ n + d
    if inliers < max(MIN_FLOOR_VOXELS, MIN_FLOOR_SHARE * len(points)) or np.mean(h < -BEHIND_MARGIN) > MAX_BEHIND:
        return None
    return n, d, inliers


def find_floor(points: np.ndarray, up=None, seed: int = 0) -> Floor:
    """The floor in a cloud in its sensor's frame (module docstring); ``up``: the sensor's up axis
    (``"z"``, ``"-y"``, ... or a vector) when known. Raises :class:`FloorNotFound`."""
    given = parse_up(up)
    pts = voxelised(points)
    if len(pts) < MIN_FLOOR_VOXELS:
        raise FloorNotFound(f"too few points ({len(points)}) to find a floor in")
    planes = dominant_planes(pts, seed=seed)
    if given is not None:
        mountings: tuple[Mounting, ...] = (user_mounting(given),)
        cands = _ordered(_candidates(planes, mountings, 0.0))
        cands.append(_Candidate(given, mountings[0], 0.0, 0))
    else:
        mountings = tuple(m for m in MOUNTINGS if not m.camera or camera_like(pts))
        cands = _ordered(_candidates(planes, mountings, MAX_DEVIATION))
    for cand in cands:
        found = floor_along(pts, cand.up, seed=seed)
        if found is not None:
            return Floor(*found, cand.mounting)
    raise FloorNotFound(_why_not(planes, given, mountings))


def _why_not(planes: list[Plane], given, mountings) -> str:
    """What the cloud showed instead of a floor, for the error message."""
    if not planes:
        return "no plane in the cloud"
    if given is not None:
        above = [p for p in planes if -(p.normal @ given) > FACING and p.offset > 0.3]
        where = f"along up axis {_axis_name(given)}"
        if above:
            return (f"no floor below the sensor {where}: the level plane is {above[0].offset:.2f} m above it "
                    "(a ceiling?); is the up axis right?")
        return f"no floor plane below the sensor {where} among its {len(planes)} largest planes"
    ups = [m.up for m in mountings]
    above = [p for p in planes if any(-(p.normal @ u) > FACING for u in ups) and p.offset > 0.3]
    usual = " or ".join(m.name.split(" (")[0] for m in mountings)
    text = f"no floor below the sensor for a usual mounting ({usual}) among its {len(planes)} largest planes"
    if above:
        text += (f"; a level plane is {above[0].offset:.2f} m above it (a ceiling, or the floor of a sensor "
                 "mounted upside down: then give its up axis, e.g. --up -z)")
    return text


def _axis_name(v: np.ndarray) -> str:
    for name, axis in AXES.items():
        if axis @ v > 0.9999:
            return name
    return "(" + ", ".join(f"{c:.2f}" for c in v) + ")"


def floor_frame(floor: Floor) -> np.ndarray:
    """floor_T_sensor: z along the floor normal, origin on the floor below the sensor, x along the
    sensor's forward axis projected on the floor (its up axis when it looks straight down)."""
    z = floor.normal / np.linalg.norm(floor.normal)
    x = floor.forward - (floor.forward @ z) * z
    if np.linalg.norm(x) < 1e-3:  # looking straight down: the top of its view is forward
        alt = floor.mounting.up
        x = alt - (alt @ z) * z
    x /= np.linalg.norm(x)
    sensor_t_floor = np.eye(4)
    sensor_t_floor[:3, :3] = np.stack([x, np.cross(z, x), z], axis=1)
    sensor_t_floor[:3, 3] = -floor.offset * z  # the foot of the sensor origin on the plane
    return np.linalg.inv(sensor_t_floor)


def floor_alignment(points: np.ndarray, up=None) -> np.ndarray | None:
    """floor_T_sensor of :func:`floor_frame` for the floor :func:`find_floor` finds; None without one."""
    try:
        return floor_frame(find_floor(points, up))
    except FloorNotFound:
        return None


def mounting_of(up: np.ndarray) -> Mounting:
    """The usual mounting nearest a sensor whose up direction (in its own frame) is ``up``: what its tilt
    is read against when its pose comes from /tf_static or an extrinsics file."""
    return min(MOUNTINGS, key=lambda m: m.deviation(up))


def tilt_and_roll(up: np.ndarray, mounting: Mounting) -> tuple[float, float]:
    """(tilt, roll) in degrees of a sensor with up direction ``up`` in its frame: how far its forward axis
    points below the horizontal (negative: above), and how far it is turned about that axis (the roll of
    yaw-pitch-roll angles, zero when the side axis is level)."""
    return (float(np.degrees(np.arcsin(np.clip(-(up @ mounting.forward), -1, 1)))),
            float(np.degrees(np.arctan2(up @ mounting.side, up @ mounting.up))))


def floor_at_zero(points: np.ndarray, tolerance: float = 0.1) -> bool:
    """Whether a cloud given in some frame has a floor there: a plane within ``tolerance`` of z = 0 facing
    z (within 15 degrees), holding a fair share of the points, with next to nothing below it."""
    pts = voxelised(points)
    if len(pts) < MIN_FLOOR_VOXELS:
        return False
    z = pts[:, 2].astype(np.float64)
    band = np.ascontiguousarray(pts[np.abs(z) < tolerance + _BAND])
    fit = fit_plane(band, DISTANCE) if len(band) >= MIN_FLOOR_VOXELS else None
    if fit is None:
        return False
    n, d, _ = fit
    n, d = (n, d) if n[2] >= 0 else (-n, -d)  # z up, whichever side the frame's origin is on
    h = pts.astype(np.float64) @ n + d
    inliers = int(np.sum(np.abs(h) <= DISTANCE))
    return bool(n[2] >= FACING and abs(d) <= tolerance and np.mean(h < -BEHIND_MARGIN) <= MAX_BEHIND
                and inliers >= max(MIN_FLOOR_VOXELS, MIN_FLOOR_SHARE * len(pts)))
