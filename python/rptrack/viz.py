"""What the tracker saw, frame by frame: a rerun view (optional: ``pip install rptrack[view]``).

When a robot is not tracked, the reason is in what the pipeline made of each frame: was the floor cut, did
the robot show up as foreground, did its points form a cluster, did that cluster's box fit the model, was
its track followed long enough. :func:`frame_scene` gathers exactly that from a tracker after a frame, and
:class:`RerunView` logs it, the same for ``rptrack track --view/--rrd``, ``rptrack live --view`` and
``rptrack demo --view``:

- ``world/points/{ground,background,foreground}``: the frame's points by what the pipeline took them for;
- ``world/clusters``: every cluster's box, labelled with its track and its shape error against each robot
  model, coloured green where it is a robot's (accepted), yellow where its shape fits a model but its track
  is not (yet) a robot, red where it fits no model (rejected) or started no track;
- ``world/robots/NAME/{box,trajectory}``: each robot's model-sized box at its pose and its path so far;
- ``world/tracks``: every live track's centre with its id, age and whether it is valid;
- ``world/sensors/TOPIC``: the sensors' poses (axes), logged once;
- ``robots/NAME/...``: time series of the published shape error and the motion filter's innovation and
  measurement noise (any number the estimator puts in ``Pose.extra``), i.e. how well the fit did.

The tracker keeps only its last frame's input points and clusters (its memory stays flat in a live run), so
a :class:`Watcher` (``RerunView.attach``, ``FoxgloveSink.attach``) takes them after every frame; without it the
view shows the clusters that reached a track and no ground points. The Foxglove sink (:mod:`rptrack.live.sinks`)
sends the same scene's clusters.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from rptrack.io.tum import yaw_to_quaternion

GROUND, BACKGROUND, FOREGROUND = (120, 95, 70), (160, 160, 160), (255, 120, 40)
ACCEPTED, CANDIDATE, REJECTED = (60, 200, 90), (240, 200, 60), (230, 60, 50)
TRUTH = (80, 80, 255)
MAX_CONTEXT_POINTS = 30_000  # ground and background points shown per frame (every k-th beyond); all foreground


class ViewError(RuntimeError):
    """The view cannot be shown or written (a one-line message)."""


class ViewUnavailable(ViewError):
    """rerun-sdk is not installed."""


VIEW_MISSING = "the 3-D view needs rerun-sdk: pip install rerun-sdk"


@dataclass
class ClusterView:
    """One cluster of a frame as the view shows it."""

    center: np.ndarray
    dims: np.ndarray
    yaw: float
    n_points: int
    track: int | None  # the track it started or continued (None: it started none, e.g. too few points)
    errors: dict[str, float]  # shape error against each robot model (the better of its box and floor box)
    robot: str | None  # the robot whose pose it gave this frame
    status: str  # "accepted", "candidate" or "rejected"

    @property
    def label(self) -> str:
        who = f"track {self.track}" if self.track is not None else "no track"
        errs = ", ".join(f"{name} {err:.2f}" + (" accepted" if name == self.robot else "")
                         for name, err in self.errors.items())
        return f"{who} ({self.n_points} pts): {errs}"

    @property
    def color(self) -> tuple[int, int, int]:
        return {"accepted": ACCEPTED, "candidate": CANDIDATE}.get(self.status, REJECTED)


@dataclass
class FrameScene:
    """Everything the view draws for one frame (plain arrays; no rerun types)."""

    stamp: float
    ground: np.ndarray | None = None  # (N,3) points cut as floor (None: unknown)
    background: np.ndarray = field(default_factory=lambda: np.zeros((0, 3), np.float32))
    foreground: np.ndarray = field(default_factory=lambda: np.zeros((0, 3), np.float32))
    clusters: list[ClusterView] = field(default_factory=list)
    tracks: list[tuple[int, np.ndarray, str]] = field(default_factory=list)  # (id, centre, label)
    robots: dict = field(default_factory=dict)  # name -> (position, yaw, model dims, pose extras)


def frame_scene(stamp: float, tracker, poses, ground_input=None, clusters=None) -> FrameScene:
    """The scene of the frame ``tracker`` just processed, with its published ``poses``.

    ``ground_input``: the points the ground removal got (for the ground points); ``clusters``: every cluster
    the clustering made (else those that reached a track).
    """
    cfg = tracker.config.tracking
    scene = FrameScene(float(stamp))
    pts, fg = tracker.last_no_ground, tracker.last_foreground
    if pts is not None and fg is not None and len(pts) == len(fg):
        fg = np.asarray(fg, bool)
        scene.foreground, scene.background = pts[fg], pts[~fg]
    ground = tracker.ground
    if ground_input is not None and ground.plane is not None and ground.ground_height is not None:
        from rptrack import _core

        normal, offset = ground.plane
        keep = _core.ground_keep_mask(np.ascontiguousarray(ground_input, np.float32), [float(v) for v in normal],
                                      float(offset), float(ground.ground_height), float(ground.config.removal_distance))
        scene.ground = ground_input[~np.asarray(keep, bool)]
    robot_of_track = {p.track_id: p.robot for p in poses}
    updated = [t for t in tracker.tracks.tracks if t.updated and t.assigned is not None]
    track_of = {id(t.assigned): t for t in updated}
    frame = list(clusters) if clusters is not None else []
    seen = {id(c) for c in frame}
    frame += [t.assigned for t in updated if id(t.assigned) not in seen]  # re-found, or clusters not watched
    if frame:
        from rptrack.tracking.errors import static_error

        dims = np.array([c.dims for c in frame], np.float64)
        floor = np.array([c.dims if c.floor_dims is None else c.floor_dims for c in frame], np.float64)
        errors = {m.name: np.minimum(static_error(dims, m.dims, cfg.min_box_dim),
                                     static_error(floor, m.dims, cfg.min_box_dim)) for m in tracker.models}
        for i, c in enumerate(frame):
            track = track_of.get(id(c))
            robot = robot_of_track.get(track.id) if track is not None else None
            errs = {name: float(e[i]) for name, e in errors.items()}
            fits = min(errs.values()) < cfg.max_model_error
            status = "accepted" if robot is not None else "candidate" if track is not None and fits else "rejected"
            scene.clusters.append(ClusterView(np.asarray(c.center, np.float64), np.asarray(c.dims, np.float64),
                                              float(c.yaw), int(c.n_points), track.id if track else None, errs,
                                              robot, status))
    for t in tracker.tracks.tracks:
        if t.updated:
            state = "valid" if t.valid else "not yet valid"
            scene.tracks.append((t.id, np.asarray(t.center, np.float64),
                                 f"track {t.id}, {stamp - t.first_seen:.1f} s, {state}"))
    models = {m.name: m for m in tracker.models}
    for p in poses:
        scene.robots[p.robot] = (np.asarray(p.position, np.float64), float(p.yaw), models[p.robot].dims,
                                 dict(p.extra))
    return scene


class Watcher:
    """What a frame's scene needs that the tracker keeps only for its last frame: every cluster its clustering
    made (also those that start no track: ``last_clusters``) and the cloud the ground removal cut the ground
    points from (``last_cloud``). Both are the frame last finished, also when the next one was prepared ahead
    (pipeline.lookahead: the next frame's clusters are made while this one is finished).

    :meth:`take` hands a finished frame's clusters out once, so a frame never shows an older one's.
    """

    def __init__(self, tracker):
        self.tracker = tracker
        self._taken = None

    def take(self):
        """This frame's (ground input, clusters); the clusters are None where this frame's were taken already."""
        clusters = getattr(self.tracker, "last_clusters", None)
        if clusters is self._taken:
            clusters = None
        else:
            self._taken = clusters
        return getattr(self.tracker, "last_cloud", None), clusters


def scene_of(stamp: float, tracker, poses, watcher: Watcher | None = None) -> FrameScene:
    """:func:`frame_scene` with what ``watcher`` saw of this frame (without one: no ground points, and only
    the clusters that reached a track)."""
    ground_input, clusters = watcher.take() if watcher is not None else (None, None)
    return frame_scene(stamp, tracker, poses, ground_input, clusters)


def _thin(points: np.ndarray | None, limit: int = MAX_CONTEXT_POINTS):
    if points is None or len(points) <= limit:
        return points
    return points[:: math.ceil(len(points) / limit)]


def _quaternion(yaw: float):
    return yaw_to_quaternion(yaw if math.isfinite(yaw) else 0.0)


class RerunView:
    """Logs :func:`frame_scene` of every frame to a rerun viewer it spawns, or to an .rrd file (``save``).

    Callable as a sink, ``view(stamp, tracker, poses)``; :meth:`attach` it to the tracker first for the
    ground points and every cluster, give :meth:`sensors` the sensor poses, and :meth:`close` it at the end
    (the .rrd file is complete then).
    """

    def __init__(self, name: str = "rptrack", save: str | Path | None = None, spawn: bool = True):
        try:
            import rerun as rr
        except ImportError:
            raise ViewUnavailable(VIEW_MISSING) from None
        self.rr = rr
        # rerun's application ids are plain names; the recording's name says what it shows.
        self.rec = rr.RecordingStream("rptrack")
        send_name = getattr(self.rec, "send_recording_name", None)
        if send_name is not None:
            send_name(name)
        try:
            if save is not None:
                Path(save).parent.mkdir(parents=True, exist_ok=True)
                self.rec.save(str(save))
            elif spawn:
                self.rec.spawn()
        except (OSError, RuntimeError) as err:
            where = f"{save}: cannot write the view" if save is not None else "cannot start the rerun viewer"
            raise ViewError(f"{where} ({' '.join(str(err).split())})") from None
        self.rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        self.paths: dict[str, list] = {}
        self.truth: list = []
        self.watcher: Watcher | None = None
        self.frames = 0

    def attach(self, tracker):
        """Watch ``tracker``'s ground removal and clustering from now on (:class:`Watcher`)."""
        self.watcher = Watcher(tracker)
        return self

    def sensors(self, poses: dict, frame: str = ""):
        """The sensors' poses (4x4 in the tracking frame, by topic), as axes with their names."""
        rr = self.rr
        for topic, pose in poses.items():
            pose = np.asarray(pose, np.float64)
            path = "world/sensors/" + ("_".join(p for p in topic.strip("/").split("/") if p) or "sensor")
            self.rec.log(path, rr.Transform3D(translation=pose[:3, 3], mat3x3=pose[:3, :3]), static=True)
            axes = getattr(rr, "TransformAxes3D", None)  # rerun >= 0.24; before, Transform3D drew the axes
            if axes is not None:
                self.rec.log(path, axes(0.3), static=True)
            self.rec.log(path + "/name", rr.Points3D([[0.0, 0.0, 0.0]], labels=[topic], radii=0.02), static=True)

    def __call__(self, stamp, tracker, poses, truth=None):
        self.frame(stamp, tracker, poses, truth)

    def frame(self, stamp: float, tracker, poses, truth: np.ndarray | None = None):
        self.log_scene(scene_of(stamp, tracker, poses, self.watcher), truth)

    def log_scene(self, scene: FrameScene, truth: np.ndarray | None = None):
        rr, rec = self.rr, self.rec
        rec.set_time("time", duration=scene.stamp)
        self.frames += 1
        for name, pts, color in (("ground", _thin(scene.ground), GROUND),
                                 ("background", _thin(scene.background), BACKGROUND),
                                 ("foreground", scene.foreground, FOREGROUND)):
            if pts is not None:
                rec.log(f"world/points/{name}", rr.Points3D(pts, colors=[color], radii=0.008))
        if scene.clusters:
            cs = scene.clusters
            rec.log("world/clusters", rr.Boxes3D(
                centers=[c.center for c in cs], half_sizes=[c.dims / 2 for c in cs],
                quaternions=[rr.Quaternion(xyzw=_quaternion(c.yaw)) for c in cs],
                colors=[c.color for c in cs], labels=[c.label for c in cs]))
        else:
            rec.log("world/clusters", rr.Clear(recursive=False))
        if scene.tracks:
            rec.log("world/tracks", rr.Points3D([c for _, c, _ in scene.tracks], labels=[s for _, _, s in scene.tracks],
                                                radii=0.03, colors=[CANDIDATE]))
        else:
            rec.log("world/tracks", rr.Clear(recursive=False))
        for name, (position, yaw, dims, extra) in scene.robots.items():
            rec.log(f"world/robots/{name}/box", rr.Boxes3D(
                centers=[position], half_sizes=[dims / 2], quaternions=[rr.Quaternion(xyzw=_quaternion(yaw))],
                colors=[ACCEPTED], labels=[name]))
            path = self.paths.setdefault(name, [])
            path.append(position)
            rec.log(f"world/robots/{name}/trajectory", rr.LineStrips3D([np.array(path)], colors=[ACCEPTED]))
            errors = [c.errors[name] for c in scene.clusters if c.robot == name]
            if errors:
                rec.log(f"robots/{name}/shape_error", rr.Scalars(errors[0]))
            raw = extra.get("raw_position")
            if raw is not None:
                rec.log(f"robots/{name}/innovation_m", rr.Scalars(float(np.linalg.norm(np.asarray(raw) - position))))
            for key, value in extra.items():
                if isinstance(value, (int, float, np.floating, np.integer)) and not isinstance(value, bool):
                    rec.log(f"robots/{name}/{key}", rr.Scalars(float(value)))
        if truth is not None:
            self.truth.append(np.asarray(truth[:3], np.float64))
            rec.log("world/ground_truth", rr.LineStrips3D([np.array(self.truth)], colors=[TRUTH]))

    def close(self):
        """Flush everything logged (the .rrd file is complete once this returns)."""
        self.rec.flush()
        self.rec.disconnect()
