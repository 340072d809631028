"""Why a run gave a robot few or no poses, in a line or two a user can act on.

"0 poses, tracked in 0.0%" says nothing about what to change. The usual causes are few, and each shows in
what the tracker already produces every frame: the recording is shorter than a track must be followed to
become a robot (``tracking.validation_time``); nothing moved (the first cloud is the background model, so
a robot is only found once it moves); something moved but no cluster had the robot's shape (then the
closest one's dimensions against the model's tell whether the model is wrong, or the robot was merged
with something, or only partly seen); clusters like the robot never stayed long enough; or no floor was
found to cut away.

:class:`RunDiagnostics` is called like a live sink, ``diag(stamp, tracker, poses)``, after each frame. It
reads only per-frame outputs (the foreground mask's count, the clusters the tracks got, the tracks' ages,
the ground plane) and keeps running aggregates, never per-point or per-frame lists, so it costs a few
microseconds a frame and its memory stays flat in a live run of any length. :meth:`RunDiagnostics.reasons`
then explains one robot's run: the whole run when it has no pose, else its longest stretch without one.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from rptrack.tracking.errors import static_error
from rptrack.types import RobotModel

__all__ = ["RunDiagnostics", "plural"]

FEW_POSES = 0.5  # a robot tracked in fewer than this share of the frames gets an explanation
NOISE_POINTS = 30  # at most this many foreground points a frame, and never a cluster: only noise moved


@dataclass
class _Stretch:
    """What a run of frames showed for one robot (the whole run, or a stretch without its poses)."""

    start: float = math.nan
    end: float = math.nan
    frames: int = 0
    moving_frames: int = 0  # frames after the background's first with foreground points
    most_foreground: int = 0
    cluster_frames: int = 0  # frames with at least one cluster that started or continued a track
    best_error: float = math.inf  # the shape error of the cluster closest to the model's shape
    best_dims: np.ndarray | None = None
    best_floor: bool = False  # that error is of the cluster's box extended down to the floor
    best_stamp: float = math.nan
    fit_frames: int = 0  # frames with a cluster shaped like the model
    longest_fit: float = 0.0  # s: the longest a track whose cluster is shaped like the model was followed
    first_fit: float = math.nan  # stamp of the first frame with a cluster shaped like the model

    def add(self, stamp: float, foreground: int, first: bool, n_clusters: int, best, fit_age):
        if not self.frames:
            self.start = stamp
        self.end = stamp
        self.frames += 1
        if foreground and not first:
            self.moving_frames += 1
            self.most_foreground = max(self.most_foreground, foreground)
        if n_clusters:
            self.cluster_frames += 1
        if best is not None and best[0] < self.best_error:
            self.best_error, self.best_dims, self.best_floor = best
            self.best_stamp = stamp
        if fit_age is not None:
            if not self.fit_frames:
                self.first_fit = stamp
            self.fit_frames += 1
            self.longest_fit = max(self.longest_fit, fit_age)


def plural(n: int, word: str) -> str:
    """``1 frame``, ``2 frames``."""
    return f"{n} {word}{'' if n == 1 else 's'}"


def _dims(d) -> str:
    d = np.asarray(d, np.float64)
    return " x ".join(f"{v:.2f}" for v in d)


class RunDiagnostics:
    """Aggregates of a run, frame by frame, to explain a robot's missing poses (module docstring)."""

    def __init__(self, models, config):
        self.models: list[RobotModel] = list(models)
        self.config = config
        self.frames = 0
        self.first_stamp = math.nan
        self.last_stamp = math.nan
        self.floor: tuple[bool, float] | None = None  # (a plane was fitted, its normal's z), at the last frame
        self.whole = {m.name: _Stretch() for m in self.models}
        self.gap = {m.name: _Stretch() for m in self.models}  # the current stretch without a pose
        self.longest_gap = {m.name: _Stretch() for m in self.models}
        self.poses = {m.name: 0 for m in self.models}  # poses per robot so far
        self.steps = 0  # intervals between frames
        self.long_steps = 0  # of them longer than a track survives unseen (tracking.drop_after)
        self._restarts = 0  # the tracker's restarts seen so far

    def __call__(self, stamp: float, tracker, poses) -> None:
        cfg = self.config.tracking
        # The background model starts on this one: the first frame, or the first after a restart (stamps
        # jumped back by tracker.config.restart_after; a smaller step back is taken as simultaneous).
        restarts = getattr(tracker, "restarts", 0)
        first = self.frames == 0 or restarts != self._restarts
        self._restarts = restarts
        if not self.frames:
            self.first_stamp = stamp
        else:
            self.steps += 1
            self.long_steps += stamp - self.last_stamp > cfg.drop_after
        self.frames += 1
        self.last_stamp = stamp
        fg = tracker.last_foreground
        foreground = int(np.count_nonzero(fg)) if fg is not None else 0
        # The clusters of the frame are those that started or continued a track (sparse ones do neither).
        tracks = [t for t in tracker.tracks.tracks if t.updated and t.assigned is not None]
        plane = tracker.ground.plane
        self.floor = (plane is not None, float(plane[0][2]) if plane is not None else math.nan)
        seen = {p.robot for p in poses}
        for robot in seen:
            self.poses[robot] += 1
        n = len(tracks)
        if n:
            # Each cluster's box, then (where the pipeline made one) its box extended down to the floor.
            boxes = [t.assigned.dims for t in tracks]
            boxes += [t.assigned.floor_dims for t in tracks if t.assigned.floor_dims is not None]
            owner = list(range(n)) + [i for i, t in enumerate(tracks) if t.assigned.floor_dims is not None]
            boxes = np.asarray(boxes, np.float64)
            ages = np.array([stamp - t.first_seen for t in tracks])
        for m in self.models:
            best = fit_age = None
            if n:
                each = static_error(boxes, m.dims, cfg.min_box_dim)
                k = int(np.argmin(each))
                best = (float(each[k]), boxes[k].copy(), k >= n)
                err = np.full(n, np.inf)
                np.minimum.at(err, owner, each)
                fits = err < cfg.max_model_error
                if fits.any():
                    fit_age = float(ages[fits].max())
            args = (stamp, foreground, first, len(tracks), best, fit_age)
            self.whole[m.name].add(*args)
            if m.name in seen:
                self._end_gap(m.name)
            else:
                self.gap[m.name].add(*args)

    def _end_gap(self, robot: str):
        gap = self.gap[robot]
        if gap.frames > self.longest_gap[robot].frames:
            self.longest_gap[robot] = gap
        self.gap[robot] = _Stretch()

    def reasons(self, robot: str, n_poses: int) -> list[str]:
        """One or two lines on why ``robot`` got ``n_poses`` poses; none when it was tracked in most frames."""
        if not self.frames or n_poses >= FEW_POSES * self.frames:
            return []
        model = next(m for m in self.models if m.name == robot)
        lines = []
        floor = self._floor_line()
        if n_poses == 0:
            lines.append(self._why(self.whole[robot], model, whole=True))
        else:
            self._end_gap(robot)
            gap = self.longest_gap[robot]
            if gap.frames:
                when = f"+{gap.start - self.first_stamp:.1f} s to +{gap.end - self.first_stamp:.1f} s"
                what = "before the first pose" if gap.start == self.first_stamp else "longest stretch without a pose"
                lines.append(f"{what} ({when}, {plural(gap.frames, 'frame')}): " + self._why(gap, model, whole=False))
        if floor:
            lines.append(floor)
        return lines

    def _floor_line(self) -> str:
        if self.floor is None:
            return ""
        found, normal_z = self.floor
        if not found:
            return ("floor: no floor plane was found, so nothing was cut away as floor (is the cloud z-up? give "
                    "--extrinsics with the sensor's pose)")
        if normal_z < self.config.ground.min_normal_z:
            return (f"floor: the plane taken as the floor is tilted {math.degrees(math.acos(min(normal_z, 1.0))):.0f}"
                    " deg from horizontal: the frame is not z-up (give --extrinsics with the sensor's pose)")
        return ""

    def _why(self, s: _Stretch, model: RobotModel, whole: bool) -> str:
        cfg = self.config.tracking
        need = cfg.validation_time
        span = s.end - s.start
        frames = plural(s.frames, "frame")
        if whole and span < need:
            return (f"too short: the recording covers {span:.2f} s ({frames}), less than the {need:g} s a track "
                    "must be followed before it can be a robot (tracking.validation_time)")
        if whole and self.long_steps > 0.5 * self.steps:
            return (f"the frames are far apart: {self.long_steps} of {plural(self.steps, 'step')} between them are "
                    f"longer than the {cfg.drop_after:g} s after which an unseen track is dropped "
                    "(tracking.drop_after), so no track lasts the "
                    f"{need:g} s it needs; are these separate scans rather than a recording? (their stamps come "
                    "from times.txt or the file names)")
        if s.moving_frames == 0:
            first = " after the first cloud, which is the background model," if whole else ""
            return (f"nothing moved: no frame{first} had foreground points (a robot is found only once it moves; "
                    "a robot standing still from the start is part of the background)")
        if s.cluster_frames == 0:
            if s.most_foreground <= NOISE_POINTS:
                points = plural(s.most_foreground, "scattered foreground point")
                return (f"nothing moved but noise: at most {points} a frame "
                        "and never a cluster (a robot is found only once it moves)")
            return (f"foreground in {s.moving_frames} of {s.frames} frames (at most {s.most_foreground} points) but "
                    "never a cluster: too few points or too scattered (clusters.radius, clusters.min_fg_share)")
        model_dims = _dims(model.dims)
        if s.best_error >= cfg.max_model_error:
            extended = " with its box extended to the floor" if s.best_floor else ""
            at = f" at +{s.best_stamp - self.first_stamp:.1f} s"
            return (f"no cluster had the model's shape: the closest was {_dims(s.best_dims)} m{extended}{at} vs "
                    f"model {model_dims} m (shape error {s.best_error:.2f}, a robot's must stay below "
                    f"{cfg.max_model_error:g}; check --model)")
        if s.longest_fit < need:
            since = f"+{s.first_fit - self.first_stamp:.1f} s"
            return (f"clusters shaped like the model ({_dims(s.best_dims)} m vs {model_dims} m) in "
                    f"{plural(s.fit_frames, 'frame')} from {since} on, but a track becomes a robot only once "
                    f"followed for {need:g} s (tracking.validation_time; the longest was followed "
                    f"{s.longest_fit:.2f} s)")
        return (f"a track shaped like the model was followed ({plural(s.fit_frames, 'frame')}, closest "
                f"{_dims(s.best_dims)} m vs {model_dims} m) but not taken as the robot: its mean shape error over "
                f"the last frames stayed above {cfg.max_model_error:g}, or another robot's model took it")
