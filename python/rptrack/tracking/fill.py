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

Scanning LiDARs (clouds whose points carry measurement times) differ in two ways. The robot's points are moved
by its velocity from the neighbouring measurements before it is looked for (:mod:`rptrack.tracking.deskew`):
a drone taking off is smeared over the window otherwise. And a window often shows a small robot only in part,
or misses it: the fill passes over such frames for up to ``fill_hold`` seconds from its last measurement (over
at most ``_UNSEEN`` seconds showing nothing there) and goes on beyond them; the frames that showed it in part
get a pose on the smoothed path (:mod:`rptrack.tracking.interpolate`).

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
from rptrack.median import median
from rptrack.tracking import deskew
from rptrack.tracking.partial import PartViews, cluster_shape_error
from rptrack.types import Cluster, RobotModel

__all__ = ["FilledMeasurement", "TrajectoryFill"]

_STEP_SLACK = 0.05  # m a box centre may move beyond fill_max_speed * dt (box noise, partial views)
_MIN_SEEN = 8  # points where the robot can be: a frame shows part of it (fill_hold)
_UNSEEN = 0.5  # s: the fill passes over at most this long of frames that show nothing of the robot
_SUB_WINDOW = 0.15  # s either side of a frame's stamp: the window a robot is looked for in where its own fails
_SUB_FRAMES = 3  # neighbouring frames whose kept clouds may lie in that window
_DESKEW_MARGIN = 0.15  # m beyond half the model's diagonal that a filled robot's points may lie from its path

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
        self.partial: dict[str, dict[int, float]] = {m.name: {} for m in models}  # frames passed over, in part
        # robot -> (measurement, frame passed over, stamp of the latest frame that showed it) (fill_hold)
        self._held: dict[str, tuple[FilledMeasurement, int, float]] = {}
        self._store: deque = deque()  # (frame, stamp, no-ground cloud, times) of frames a robot was not measured in
        # Point counts of each robot's latest tracked measurements: its usual count, as a track keeps it.
        self._points = {m.name: deque(maxlen=config.tracking.model_error_history) for m in models}

    def reset(self):
        views = self.views
        self.__init__(list(self.models.values()), self.config, self.find)
        self.views = views

    def seen_in_part(self, robot: str) -> list[float]:
        """The stamps of the frames the fill passed over because they showed ``robot`` only in part, and in
        which it has no measurement (:mod:`rptrack.tracking.interpolate` gives them a pose)."""
        return [t for k, t in sorted(self.partial[robot].items()) if k not in self.measured[robot]]

    def measurements(self, robot: str) -> list[FilledMeasurement]:
        """All of ``robot``'s measurements, tracked and filled, in frame order."""
        got = self.measured[robot]
        return [got[k] for k in sorted(got)]

    def frame(self, k: int, stamp: float, no_ground: np.ndarray, tracked: dict[str, tuple[Cluster, int]],
              times: np.ndarray | None = None):
        """Frame ``k``'s tracked measurements (robot -> (refined cluster, track id)); fills around them.

        ``times`` (one per no-ground point, relative to ``stamp``): a scanned cloud's measurement times; the
        robot's points are then moved by its velocity from the neighbouring measurements before it is looked
        for (:mod:`rptrack.tracking.deskew`), so that a robot which was not tracked live because it was
        smeared (a drone taking off) is found."""
        for name, (cluster, track_id) in tracked.items():
            self.measured[name][k] = FilledMeasurement(k, stamp, cluster, int(track_id))
            self._points[name].append(int(cluster.n_points))
        # Forward: a robot measured in the previous frame and not in this one is looked for where it was.
        for name in self.models:
            if k in self.measured[name]:
                self._held.pop(name, None)
                continue
            prev = self.measured[name].get(k - 1)
            held = self._held.pop(name, None)
            seen = prev.stamp if prev is not None else None
            if prev is None and held is not None and held[1] == k - 1:
                prev, seen = held[0], held[2]  # passed over frames that showed only part of it, or nothing
            if prev is not None and self._try(name, k, stamp, no_ground, prev, times) is None:
                seen = self._pass_over(name, k, stamp, no_ground, prev, seen, times)
                if seen is not None:
                    self._held[name] = (prev, k, seen)
        missing = any(k not in got for got in self.measured.values())
        # Backward: a robot measured now but not in the previous frame is looked for in the kept frames.
        for name in tracked:
            if k - 1 not in self.measured[name]:
                self._backward(name, k)
        if missing:
            self._store.append((k, stamp, no_ground, times))
        while self._store and self._store[0][1] < stamp - self.span:
            self._store.popleft()

    def _backward(self, name: str, k: int):
        last, expect = self.measured[name][k], k - 1
        seen = last.stamp
        for j, stamp, cloud, times in reversed(self._store):
            if j >= k:
                continue
            if j in self.measured[name]:
                break  # met a measurement (a forward fill or the track's): the gap is closed
            if j != expect:
                break  # a frame in which every robot was measured lies between: not this robot's gap
            found = self._try(name, j, stamp, cloud, last, times)
            if found is not None:
                last, seen = found, stamp
            else:
                seen = self._pass_over(name, j, stamp, cloud, last, seen, times)
                if seen is None:
                    break
            expect = j - 1

    def _pass_over(self, name: str, k: int, stamp: float, cloud: np.ndarray, last: FilledMeasurement,
                   seen: float, times) -> float | None:
        """Whether the fill may pass over frame ``k``, in which the robot was not found, and go on from ``last``
        (``fill_hold``): the stamp of the latest frame that showed it (this one when it shows part of it), or
        None. A sparse scanning LiDAR's window (a cloud with measurement times) often shows a small robot only
        in part, or misses it: within ``fill_hold`` seconds of ``last`` a frame that shows part of it is passed
        over, and one that shows nothing there too, as long as no more than ``_UNSEEN`` seconds show nothing:
        never a robot out of view. A camera's frame shows the whole scene at once: a robot seen there in part is
        hidden (a person walking past), and what the fill would find beyond is as likely the two merged."""
        cfg = self.config.tracking
        if not cfg.fill_hold or times is None or abs(stamp - last.stamp) > cfg.fill_hold:
            return None
        if self._seen_in_part(name, k, stamp, cloud, last):
            self.partial[name][k] = stamp
            return stamp
        return seen if abs(stamp - seen) <= _UNSEEN else None

    def _seen_in_part(self, name: str, k: int, stamp: float, cloud: np.ndarray, last: FilledMeasurement) -> bool:
        """Whether frame ``k`` shows part of the robot: at least a share of its usual points lie where it can be."""
        cfg = self.config.tracking
        if not len(cloud):
            return False
        velocity = self._velocity(name, last, k)
        center = np.asarray(last.cluster.center, np.float64)
        if velocity is not None:
            center = center + velocity * (stamp - last.stamp)
        reach = 0.5 * float(np.linalg.norm(self.models[name].dims)) + cfg.fill_margin
        near = int(np.count_nonzero(np.sum((cloud - center.astype(np.float32)) ** 2, axis=1) <= reach * reach))
        usual = median(self._points[name]) if self._points[name] else 0.0
        return near >= max(_MIN_SEEN, (cfg.robot_min_point_share or 0.0) * usual)

    def _velocity(self, name: str, last: FilledMeasurement, k: int) -> np.ndarray | None:
        """The robot's velocity at ``last`` from it and the measurement on its far side from frame ``k``."""
        step = 1 if last.frame > k else -1
        other = self.measured[name].get(last.frame + step)
        if other is None or other.stamp == last.stamp:
            return None
        return (np.asarray(other.cluster.center, np.float64) - np.asarray(last.cluster.center, np.float64)) / (
            other.stamp - last.stamp)

    def _acceptable(self, name: str, k: int, stamp: float, found: Cluster, last: FilledMeasurement) -> bool:
        """Whether a cluster found at frame ``k`` is the robot: shaped like it, with its usual points, near
        enough to ``last``, and on no other robot."""
        cfg = self.config.tracking
        model = self.models[name]
        if cluster_shape_error(found, model, cfg.min_box_dim, self.views) >= cfg.fill_max_shape_error:
            return False  # not shaped like the robot: a wall, a person, a merge
        share = cfg.robot_min_point_share
        if share is not None and found.n_points < share * median(self._points[name]):
            return False  # a few stray points where the robot was
        step = float(np.linalg.norm(np.asarray(found.center)[:2] - np.asarray(last.cluster.center)[:2]))
        if step > cfg.fill_max_speed * abs(stamp - last.stamp) + _STEP_SLACK:
            return False
        for other, got in self.measured.items():
            m = got.get(k)
            if other != name and m is not None and (m.cluster.contains(found.center)
                                                    or found.contains(m.cluster.center)):
                return False  # another robot, or a box holding it too (two robots merged: never blend them)
        return True

    def _compensated(self, name: str, k: int, stamp: float, cloud: np.ndarray, times, last: FilledMeasurement):
        """``cloud`` with the robot's points moved to ``stamp`` by its velocity next to ``last``, where the cloud
        has measurement times and the velocity is known (else as it is)."""
        if times is None or not len(cloud):
            return cloud
        velocity = self._velocity(name, last, k)
        if velocity is None:
            return cloud
        center = np.asarray(last.cluster.center, np.float64) + velocity * (stamp - last.stamp)
        radius = 0.5 * float(np.linalg.norm(self.models[name].dims)) + _DESKEW_MARGIN
        return deskew.move(cloud, times, center, velocity, radius)[0]

    def _own_compensated(self, name: str, cloud: np.ndarray, times, around: Cluster) -> np.ndarray | None:
        """``cloud`` with the points around ``around`` (the cluster found there, or the neighbouring box) moved by
        their own velocity (``tracking.own_motion``: the velocity from the neighbouring measurements is
        wrong where the robot accelerates, a drone taking off), or None where they show none."""
        cfg = self.config.tracking
        if times is None or not len(cloud) or not (cfg.own_motion and cfg.motion_compensation):
            return None
        centers, velocities, radii = deskew.own_movers(cloud, times, [around], [self.models[name].dims],
                                                       cfg.fill_max_speed)
        if not centers:
            return None
        return deskew.move(cloud, times, centers, velocities, radii)[0]

    def _rewindowed(self, k: int, stamp: float, cloud: np.ndarray, times) -> tuple[np.ndarray, np.ndarray] | None:
        """The points measured within ``_SUB_WINDOW`` seconds of ``stamp``, from frame ``k``'s cloud and the kept
        clouds of its neighbours, with their times relative to ``stamp``; None where that is frame ``k``'s
        cloud itself. A scanning LiDAR's window can be too short for a small robot (an Avia message covers a
        third of its view: a drone standing on the floor is one scan line in it) or too long (a drone taking
        off is smeared over half a second, its acceleration beyond what a velocity removes); the robot is then
        looked for in a window of the length that shows it whole."""
        if times is None:
            return None
        parts = [(cloud, times)] + [(c, t + np.float32(s - stamp)) for j, s, c, t in self._store
                                    if t is not None and j != k and abs(j - k) <= _SUB_FRAMES]
        picked = [(c[np.abs(t) <= _SUB_WINDOW], t[np.abs(t) <= _SUB_WINDOW]) for c, t in parts]
        if len(parts) == 1 and len(picked[0][0]) == len(cloud):
            return None
        return (np.ascontiguousarray(np.concatenate([c for c, _ in picked])),
                np.ascontiguousarray(np.concatenate([t for _, t in picked])))

    def _try(self, name: str, k: int, stamp: float, cloud: np.ndarray,
             last: FilledMeasurement, times: np.ndarray | None = None) -> FilledMeasurement | None:
        """Looks for ``name`` in frame ``k`` from ``last``: in its cloud as the neighbouring velocity compensates it,
        then as its own points' motion does; for a scanned cloud then the same in the window of
        :meth:`_rewindowed`. The first cluster found that is acceptable becomes a filled measurement."""
        model = self.models[name]
        found = None
        for c, t in [(cloud, times)] + [w for w in [self._rewindowed(k, stamp, cloud, times)] if w is not None]:
            found = self.find(self._compensated(name, k, stamp, c, t, last), last.cluster, stamp, model)
            if found is not None and self._acceptable(name, k, stamp, found, last):
                break
            own = self._own_compensated(name, c, t, found if found is not None else last.cluster)
            found = None if own is None else self.find(own, last.cluster, stamp, model)
            if found is not None and self._acceptable(name, k, stamp, found, last):
                break
            found = None
        if found is None:
            return None
        out = FilledMeasurement(k, stamp, found, last.track_id, filled=True)
        self.measured[name][k] = out
        self.filled[name] += 1
        return out
