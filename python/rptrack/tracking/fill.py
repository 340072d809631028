"""Offline completion of trajectories: the frames around a robot's track in which it was seen but not reported.

A live tracker reports a robot only once its track is established: a robot standing in view when the
recording starts is part of the first frame's background and is found only after it drives away, and one
that is partly hidden for a frame or two drops out. A recording is not a stream, so once a robot has a
measurement we can look for it where the tracker did not report it, from its known box:

- **forward**, frame by frame after each of its measurements, while the robot is found;
- **backward**, from the first measurement after a gap, over the frames kept for that (at most
  ``fill_span`` seconds of clouds, the frames in which some robot was not measured), while it is found.

"Found" is the stationary re-find of the tracker (the box of the neighbouring frame inflated by
``refind_margin``, cut from the no-ground cloud, grown from the point nearest its centre, then refined at full
resolution like every measurement), gated by the model's shape error (``fill_max_shape_error``), by the
robot's usual point count (``robot_min_point_share``), by how far the robot can have moved
(``fill_max_speed``) and by the other robots' boxes in that frame (no pose on another robot, and none from a
box that holds another robot's centre: identical robots passing close merge, and a fill must not blend them). Each
propagation stops at the first frame where the robot is not found, so a fill never crosses a stretch in
which the robot was not seen, and never starts where it has no measurement at all.

The filled measurements only reach the offline (smoothed) trajectory: the live poses are the tracker's own.
The clouds kept are the no-ground clouds of the last ``fill_span`` seconds in which some robot was not
measured; memory is bounded by that window, not by the recording's length.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from rptrack.config import TrackerConfig
from rptrack.tracking.partial import PartViews, cluster_shape_error
from rptrack.types import Cluster, RobotModel

__all__ = ["FilledMeasurement", "TrajectoryFill"]

_STEP_SLACK = 0.05  # m a box centre may move beyond fill_max_speed * dt (box noise, partial views)

FindFn = Callable[[np.ndarray, Cluster, float, RobotModel], "Cluster | None"]  # (cloud, last box, stamp, model)


@dataclass
class FilledMeasurement:
    frame: int  # frame index since the tracker's last reset
    stamp: float
    cluster: Cluster  # refined, as a tracked measurement
    track_id: int  # the track's id (for a filled one, that of the measurement it was found from)
    filled: bool = False


class TrajectoryFill:
    """Collects every robot's measurements and fills the frames around them (see the module docstring).

    ``find(points, last, stamp, model)`` re-finds a robot near its box ``last`` in a no-ground cloud and returns the
    refined cluster (with floor dims where the tracker matches them), or None.
    """

    def __init__(self, models: list[RobotModel], config: TrackerConfig, find: FindFn):
        self.models = {m.name: m for m in models}
        self.config = config
        self.span = float(config.tracking.fill_span or 0.0)
        self.find = find
        self.views: PartViews | None = None  # parts of a robot count with their part error (tracking.partial)
        self.measured: dict[str, dict[int, FilledMeasurement]] = {m.name: {} for m in models}
        self.filled: dict[str, int] = dict.fromkeys(self.models, 0)
        self._store: deque = deque()  # (frame, stamp, no-ground cloud) of frames some robot was not measured in
        # Point counts of each robot's latest tracked measurements: its usual count, as a track keeps it.
        self._points = {m.name: deque(maxlen=config.tracking.model_error_history) for m in models}

    def reset(self):
        views = self.views
        self.__init__(list(self.models.values()), self.config, self.find)
        self.views = views

    def measurements(self, robot: str) -> list[FilledMeasurement]:
        """All of ``robot``'s measurements, tracked and filled, in frame order."""
        got = self.measured[robot]
        return [got[k] for k in sorted(got)]

    def frame(self, k: int, stamp: float, no_ground: np.ndarray, tracked: dict[str, tuple[Cluster, int]]):
        """Frame ``k``'s tracked measurements (robot -> (refined cluster, track id)); fills around them."""
        for name, (cluster, track_id) in tracked.items():
            self.measured[name][k] = FilledMeasurement(k, stamp, cluster, int(track_id))
            self._points[name].append(int(cluster.n_points))
        # Forward: a robot measured in the previous frame and not in this one is looked for where it was.
        for name in self.models:
            if k in self.measured[name]:
                continue
            prev = self.measured[name].get(k - 1)
            if prev is not None:
                self._try(name, k, stamp, no_ground, prev)
        missing = any(k not in got for got in self.measured.values())
        # Backward: a robot measured now but not in the previous frame is looked for in the kept frames.
        for name in tracked:
            if k - 1 not in self.measured[name]:
                self._backward(name, k)
        if missing:
            self._store.append((k, stamp, no_ground))
        while self._store and self._store[0][1] < stamp - self.span:
            self._store.popleft()

    def _backward(self, name: str, k: int):
        last = self.measured[name][k]
        for j, stamp, cloud in reversed(self._store):
            if j >= k:
                continue
            if j in self.measured[name]:
                break  # met a measurement (a forward fill or the track's): the gap is closed
            if j != last.frame - 1:
                break  # a frame in which every robot was measured lies between: not this robot's gap
            found = self._try(name, j, stamp, cloud, last)
            if found is None:
                break
            last = found

    def _try(self, name: str, k: int, stamp: float, cloud: np.ndarray,
             last: FilledMeasurement) -> FilledMeasurement | None:
        cfg = self.config.tracking
        model = self.models[name]
        found = self.find(cloud, last.cluster, stamp, model)
        if found is None:
            return None
        if cluster_shape_error(found, model, cfg.min_box_dim, self.views) >= cfg.fill_max_shape_error:
            return None  # not shaped like the robot: a wall, a person, a merge
        share = cfg.robot_min_point_share
        if share is not None and found.n_points < share * float(np.median(self._points[name])):
            return None  # a few stray points where the robot was
        step = float(np.linalg.norm(np.asarray(found.center)[:2] - np.asarray(last.cluster.center)[:2]))
        if step > cfg.fill_max_speed * abs(stamp - last.stamp) + _STEP_SLACK:
            return None
        for other, got in self.measured.items():
            m = got.get(k)
            if other != name and m is not None and (m.cluster.contains(found.center)
                                                    or found.contains(m.cluster.center)):
                return None  # another robot, or a box holding it too (two robots merged: never blend them)
        out = FilledMeasurement(k, stamp, found, last.track_id, filled=True)
        self.measured[name][k] = out
        self.filled[name] += 1
        return out
