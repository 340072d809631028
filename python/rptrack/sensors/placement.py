"""Where the sensors of a recording are: the pose of each in one common frame, and what that frame is.

In this order:

1. **An extrinsics file** (``--extrinsics``): a pose per frame_id, in the file's frame.
2. **/tf_static**, when it relates every sensor frame to one root other than the main sensor's own frame.
   A root that is itself a sensor's frame (an Ouster's ``os_sensor`` above ``os_lidar``: the main sensor
   lies within half a metre of its origin) is no world: it is kept only when the main sensor's cloud has
   a floor at z = 0 in it (a robot's ``base_footprint``); otherwise the floor is found as in 3.
3. **The floor** under the main sensor (:mod:`.floor`), found in its first cloud or, when that one shows
   none (a scan that sees only a wall), in the next ones (up to ``FLOOR_FRAMES``); the other sensors then
   need /tf_static to the main one.

Every sensor's height above the floor and tilt are reported (:meth:`Placement.lines`, one line a sensor),
with a :class:`FloorWarning` when they are implausible: lower than 10 cm, higher than 10 m, or below the
floor. An up axis the user states (``up``) is used where the floor is searched.
"""

from __future__ import annotations

import warnings
from collections.abc import Iterator
from dataclasses import dataclass, field

import numpy as np

from rptrack.sensors.floor import (
    Floor,
    FloorNotFound,
    find_floor,
    floor_at_zero,
    floor_frame,
    mounting_of,
    tilt_and_roll,
)
from rptrack.sensors.transforms import TfTree, apply

FLOOR_FRAMES = 10  # clouds of the main sensor searched for a floor before giving up
SENSOR_ROOT = 0.5  # m: a /tf_static root this close to the main sensor is the sensor's own frame
MIN_HEIGHT, MAX_HEIGHT = 0.1, 10.0  # m, plausible sensor heights above the floor


class PlacementError(ValueError):
    """The sensors cannot be placed (no pose, no floor); a one-line message naming the file."""


class FloorWarning(UserWarning):
    """A sensor's height or tilt above the floor is implausible, or the floor came from a later frame."""


@dataclass
class SensorPose:
    """One sensor as placed: ``pose`` (common_T_sensor), where it came from, the floor found in its cloud
    (None unless searched), and whether z = 0 of the common frame is known to be the floor."""

    topic: str
    frame_id: str
    pose: np.ndarray
    source: str
    floor: Floor | None = None
    on_floor: bool = False

    @property
    def height(self) -> float:
        return float(self.pose[2, 3])

    def tilt_and_roll(self) -> tuple[float, float]:
        up = self.pose[:3, :3].T @ np.array([0.0, 0.0, 1.0])
        return tilt_and_roll(up, self.floor.mounting if self.floor is not None else mounting_of(up))

    def line(self, frame_id: str) -> str:
        tilt, roll = self.tilt_and_roll()
        above = "the floor" if self.on_floor else f"z = 0 of frame {frame_id}"
        turn = "level" if abs(tilt) < 0.5 else f"tilted {abs(tilt):.0f} deg {'down' if tilt > 0 else 'up'}"
        if abs(roll) >= 2:
            turn += f", rolled {abs(roll):.0f} deg"
        return f"sensor {self.frame_id or self.topic}: {self.height:.2f} m above {above}, {turn} ({self.source})"

    def problem(self, frame_id: str) -> str | None:
        """Why this placement is implausible, or None."""
        above = "the floor" if self.on_floor else f"z = 0 of frame {frame_id}"
        h = self.height
        if h < 0:
            return f"{-h:.2f} m below {above}: the floor is above the sensor"
        if h < MIN_HEIGHT and self.on_floor:
            return f"only {h:.2f} m above the floor (lower than {MIN_HEIGHT:g} m)"
        if h > MAX_HEIGHT:
            return f"{h:.2f} m above {above} (higher than {MAX_HEIGHT:g} m)"
        return None


@dataclass
class Placement:
    """The sensors' poses in one frame: ``poses`` (topic -> 4x4 common_T_sensor), the frame's id and its
    description, and each sensor as placed (for the report)."""

    poses: dict[str, np.ndarray]
    frame_id: str
    frame_name: str
    sensors: list[SensorPose] = field(default_factory=list)

    def lines(self) -> list[str]:
        """One line per sensor: its height above the floor and its tilt, and how its pose was found."""
        return [s.line(self.frame_id) for s in self.sensors]

    def warn(self):
        """A :class:`FloorWarning` per sensor whose height is implausible."""
        for s in self.sensors:
            why = s.problem(self.frame_id)
            if why is not None:
                hint = "; check --up" if s.floor is not None else "; check the sensor poses"
                warnings.warn(f"sensor {s.frame_id or s.topic}: {why}{hint}", FloorWarning, stacklevel=4)


def _where(recording, frame) -> str:
    return frame.source or f"{recording.path} [{frame.topic}]"


def place_sensors(recording, first: dict, extrinsics=None, up=None, more: Iterator | None = None) -> Placement:
    """The :class:`Placement` of the sensors of ``recording`` (module docstring), with a
    :class:`FloorWarning` for each implausible one.

    ``first``: topic -> the topic's first frame, the main sensor's first; ``extrinsics``: an
    :class:`~rptrack.sensors.extrinsics.Extrinsics` or None; ``up``: the main sensor's up axis for the floor
    search (``"-y"``, ...); ``more``: further frames of the recording (any topic), read only when the main
    sensor's first cloud shows no floor. Raises :class:`PlacementError`.
    """
    placement = _place(recording, first, extrinsics, up, more)
    placement.warn()
    return placement


def _place(recording, first: dict, extrinsics, up, more) -> Placement:
    topics = list(first)
    fids = {t: f.frame_id.lstrip("/") for t, f in first.items()}
    main = topics[0]
    if extrinsics is not None:
        if up is not None:
            raise PlacementError("--up is for finding the floor under a sensor without a pose; the extrinsics "
                                 "file gives every sensor's pose")
        missing = [fids[t] for t in topics if fids[t] not in extrinsics.poses]
        if missing:
            raise PlacementError(f"the extrinsics file has no pose for frame_id {', '.join(sorted(set(missing)))} "
                                 f"(it has {', '.join(sorted(extrinsics.poses)) or 'none'})")
        poses = {t: extrinsics.poses[fids[t]] for t in topics}
        return _placed(first, fids, poses, extrinsics.frame, f"{extrinsics.frame} (extrinsics file)",
                       "from the extrinsics file")
    tree = TfTree(recording.static_transforms())
    roots = {t: tree.root_of(fids[t]) for t in topics}
    root = roots[main]
    if all(fids[t] in tree for t in topics) and len(set(roots.values())) == 1 and root != fids[main]:
        poses = {t: tree.to_root(fids[t]) for t in topics}
        sensor_root = np.linalg.norm(poses[main][:3, 3]) < SENSOR_ROOT or root in fids.values()
        if not sensor_root or floor_at_zero(apply(poses[main], first[main].points)):
            if up is not None:
                warnings.warn(f"--up is not used: /tf_static places the sensors in frame {root}", FloorWarning,
                              stacklevel=2)
            return _placed(first, fids, poses, root, f"{root} (/tf_static root)", "from /tf_static")
        source = f"floor found in its cloud; /tf_static's root {root} is the sensor's own frame, with no floor at z = 0"
    else:
        source = "floor found in its cloud"
    floor, frame = _search_floor(recording, first[main], up, more)
    align = floor_frame(floor)
    poses = {main: align}
    for t in topics[1:]:
        if roots[t] != roots[main] or fids[t] not in tree:
            raise PlacementError(f"{recording.path} [{t}]: frame '{fids[t]}' has no pose relative to the main "
                                 f"sensor '{fids[main]}'; give --extrinsics with a pose per frame_id")
        poses[t] = align @ np.linalg.inv(tree.to_root(fids[main])) @ tree.to_root(fids[t])
    if frame is not first[main]:
        source += f", in {_where(recording, frame)}"
    sensors = [SensorPose(main, fids[main], align, f"{source}: {floor.mounting.name}", floor, True)]
    sensors += [SensorPose(t, fids[t], poses[t], f"from /tf_static to {fids[main]}", None, True) for t in topics[1:]]
    return Placement(poses, "floor", f"floor (found under {fids[main]}: z up, origin on the floor below the sensor)",
                     sensors)


def _placed(first, fids, poses, frame_id, frame_name, source) -> Placement:
    """A placement from given poses; their floor is z = 0 when the main sensor's cloud shows it there."""
    main = next(iter(first))
    on_floor = floor_at_zero(apply(poses[main], first[main].points))
    sensors = [SensorPose(t, fids[t], poses[t], source, None, on_floor) for t in first]
    return Placement(poses, frame_id, frame_name, sensors)


def _search_floor(recording, frame, up, more) -> tuple[Floor, object]:
    """The floor in the main sensor's first cloud or, failing that, in its next ones (``more``)."""
    tried = []
    candidates = _main_frames(frame, more)
    first_error = None
    for f in candidates:
        try:
            floor = find_floor(f.points, up)
        except FloorNotFound as err:
            first_error = first_error or str(err)
            tried.append(f)
            if len(tried) >= FLOOR_FRAMES:
                break
            continue
        if tried:
            warnings.warn(f"{_tried(recording, tried)}: no floor plane; the floor is the one in {_where(recording, f)}",
                          FloorWarning, stacklevel=4)
        return floor, f
    hint = "give the sensor's up axis (--up x|y|z|-x|-y|-z) or --extrinsics with its pose"
    raise PlacementError(f"{_tried(recording, tried)}: no floor plane found to align the frame ({first_error}); {hint}")


def _main_frames(frame, more):
    yield frame
    if more is not None:
        for f in more:
            if f.topic == frame.topic:
                yield f


def _tried(recording, frames) -> str:
    """The frames searched, for a message: the file of each (a folder), else the topic and their number."""
    if all(f.source for f in frames):
        names = [f.source for f in frames]
        return ", ".join(names) if len(names) <= 3 else f"{names[0]} and the next {len(names) - 1} frames"
    what = "its first cloud" if len(frames) == 1 else f"its first {len(frames)} clouds"
    return f"{recording.path} [{frames[0].topic}], {what}"
