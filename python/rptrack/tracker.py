"""The per-frame pipeline: ground removal, background model, clusters, tracks, refinement, poses.

Stages are plain objects with their own configuration section; this class only wires them and keeps the
per-stage times of the last frame (``timings``), which the benchmarks and the CLI report. A frame is prepared
(input checks, ground, background: the per-point kernels) and then finished (clusters, tracks, poses), so that
an offline run can prepare the next frame while this one is finished (:mod:`rptrack.pipeline.lookahead`).
Where the background model matches voxels (``background.on_voxels``, the default profile) the voxel grid is made
in the background stage and its time counted there; the cluster stage then grows regions on it.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Sequence
from dataclasses import dataclass
from functools import partial

import numpy as np

from rptrack import _core
from rptrack.config import TrackerConfig
from rptrack.pipeline.background import BackgroundRemoval
from rptrack.pipeline.clusters import ClusterDetection
from rptrack.pipeline.ground import GroundRemoval
from rptrack.pipeline.refine import refind, refine
from rptrack.tracking import interpolate
from rptrack.tracking.deskew import compensate, move, own_movers
from rptrack.tracking.estimate import RobotEstimator
from rptrack.tracking.fill import TrajectoryFill
from rptrack.tracking.fleet import check_starts, splitter
from rptrack.tracking.partial import PartViews
from rptrack.tracking.parts import ModelParts
from rptrack.tracking.search import ShapeSearch, search_clusters
from rptrack.tracking.tracks import Track, TrackManager, cluster_shape_error
from rptrack.types import Cluster, Pose, RobotModel

STAGES = ("input", "ground", "background", "clusters", "tracking", "refine")

_LOOKED_MARGIN = 0.1  # m around a track's box in which a scanned cloud's points show that it looked there
_SCANNED = 1e-3  # s: a cloud whose point times spread wider than this was scanned over time (a LiDAR)

log = logging.getLogger("rptrack")


@dataclass(frozen=True)
class Prepared:
    """A frame after :meth:`Tracker.prepare`: its stamp (in order), cloud, no-ground cloud (and its points' times where
    the fill or own motion needs them), foreground mask, the tracked robots' paths it was compensated on, the
    seconds of the input, ground and background stages, and where the background model matched voxels
    (``background.on_voxels``) those voxels and their foreground flags, which the clusters are grown on."""

    stamp: float
    cloud: np.ndarray  # what the ground removal got (the viewer's ground points are those it cut)
    no_ground: np.ndarray
    times: np.ndarray | None
    foreground: np.ndarray
    paths: list
    seconds: tuple[float, float, float]
    voxels: tuple[np.ndarray, np.ndarray] | None = None


def _unseen(points: np.ndarray, times: np.ndarray, tracks) -> np.ndarray:
    """Which of ``tracks`` lie where the scanned cloud ``points`` has no point within their box (grown by
    ``_LOOKED_MARGIN``): a rosette's window covers a part of its view, and a small robot in the rest is not
    missed, it was not looked at (one count of the points in each box, ``_core.region_motion``)."""
    centers = np.array([t.center for t in tracks], np.float64).reshape(-1, 3)
    halves = np.array([0.5 * np.asarray(t.dims, np.float64) + _LOOKED_MARGIN for t in tracks]).reshape(-1, 3)
    yaws = np.array([t.yaw for t in tracks], np.float64)
    n = _core.region_motion(points, np.ascontiguousarray(times, np.float32), centers, halves, yaws)[0]
    return n == 0


def as_cloud(points, times=None) -> tuple[np.ndarray, np.ndarray | None]:
    """An (N,3) C-contiguous float32 view or copy of ``points`` without non-finite rows, and the ``times`` of
    the rows kept (float32; None stays None; a row whose time is not finite is dropped too).

    Extra columns (intensity, time) are ignored: the first three are x, y, z.
    """
    pts = np.asarray(points)
    if pts.ndim != 2 or pts.shape[1] < 3:
        raise ValueError(f"points must be an (N, 3) array of x, y, z, got shape {pts.shape}")
    if pts.shape[1] > 3:
        pts = pts[:, :3]
    pts = np.ascontiguousarray(pts, dtype=np.float32)
    if times is not None:
        times = np.asarray(times, np.float32).reshape(-1)
        if len(times) != len(pts):
            raise ValueError(f"times has {len(times)} entries for {len(pts)} points")
    finite = np.isfinite(pts).all() and (times is None or np.isfinite(times).all())
    if not finite:  # the flat check is ~10x faster than the per-row one
        keep = np.isfinite(pts).all(axis=1)
        if times is not None:
            keep &= np.isfinite(times)
            times = np.ascontiguousarray(times[keep])
        pts = np.ascontiguousarray(pts[keep])
    return pts, times


class Tracker:
    """Tracks the given robot models through a stream of point clouds.

    >>> tracker = Tracker([RobotModel("turtlebot", 0.36, 0.354, 0.354)], TrackerConfig(profile="paper"))
    >>> poses = tracker.process(points, stamp)   # doctest: +SKIP

    ``points`` are (N,3) in a z-up frame (the floor roughly horizontal); ``stamp`` in seconds. A stamp
    ``config.restart_after`` seconds or more earlier than the previous one starts the background model and
    the tracks anew (a replayed or looped recording; the floor plane is kept); a smaller step back is taken
    as simultaneous with the previous frame (its poses carry the previous stamp) and counted in
    ``stamps_back``.

    A robot that the foreground never shows (standing in view from the start, never moving) is found by
    its shape in the whole no-ground cloud where ``tracking.shape_search`` is on (:mod:`rptrack.tracking.search`).

    ``viewpoints`` are the sensors' positions in the same frame ((K,3), optional): with them the ``default``
    profile lays each robot's model against the faces the sensors see (:mod:`rptrack.pipeline.model_fit`).
    Offline, :meth:`smoothed` gives every robot's poses once more, smoothed forward and backward, with the
    frames around its track in which it was seen but not reported filled in where ``tracking.fill_span`` is
    set (:mod:`rptrack.tracking.fill`); a live run that never asks for it passes ``history=False``, so that
    memory stays flat however long it runs. ``starts`` (name -> (x, y)) tells several robots of one model
    apart by where they start (:mod:`rptrack.tracking.fleet`); without it they are named in the order found.
    """

    def __init__(self, models: Sequence[RobotModel], config: TrackerConfig | None = None, viewpoints=None,
                 history: bool = True, starts: dict | None = None):
        models = list(models)
        if not models:
            raise ValueError("give at least one robot model to track")
        names = [m.name for m in models]
        if len(set(names)) != len(names):
            raise ValueError(f"robot model names must be unique, got {names}")
        self.models = models
        self.config = config if config is not None else TrackerConfig()
        cfg = self.config
        # NumPy imports numpy.ma on the first np.percentile / np.unique (the floor level, 20 ms): here, before
        # a live stream's first frame, not in its latency.
        import numpy.ma  # noqa: F401
        self.ground = GroundRemoval(cfg.ground)
        self.background = BackgroundRemoval(cfg.background)
        self.clusters = ClusterDetection(cfg.clusters)
        self.tracks = TrackManager(cfg.tracking, starts=check_starts(starts, models))  # identical robots: who is who
        self.estimators = {m.name: RobotEstimator(m, cfg, history=history) for m in models}
        self.fill = TrajectoryFill(models, cfg, self._fill_find) if history and cfg.tracking.fill_span else None
        self._fill_tracking = cfg.tracking.model_copy(update={"refind_margin": cfg.tracking.fill_margin})
        self.search = ShapeSearch(cfg.tracking) if cfg.tracking.shape_search else None
        self.viewpoints = None if viewpoints is None else np.asarray(viewpoints, np.float64).reshape(-1, 3)
        self.views = PartViews(self.viewpoints, cfg.tracking.partial_tolerance) \
            if cfg.tracking.partial_views and self.viewpoints is not None and len(self.viewpoints) else None
        for stage in (self.tracks, self.search, self.fill):
            if stage is not None:
                stage.views = self.views  # partial views of the robots (rptrack.tracking.partial)
        self.parts = None if self.views is None else ModelParts(
            self.views, cfg, self.estimators, self._on_floor,
            self._add_floor_dims if cfg.tracking.floor_match else None)  # rptrack.tracking.parts
        self.last_stamp: float | None = None
        self.timings: dict[str, float] = dict.fromkeys(STAGES, 0.0)
        self.last_cloud: np.ndarray | None = None  # the last finished frame's cloud as the ground removal got it
        self.last_no_ground: np.ndarray | None = None
        self.last_foreground: np.ndarray | None = None
        self.last_clusters: list[Cluster] = []  # the clusters the last finished frame's tracks were given
        self.frames = 0
        self._frame = 0  # frames since the last reset
        self.stamps_back = 0  # frames stamped a little earlier than their predecessor (taken as simultaneous)
        self.restarts = 0  # times the stamps jumped back by restart_after or more and the tracker started anew

    def reset(self):
        """Forget the background and the tracks (the floor plane is kept)."""
        self.background.reset()
        self.tracks.reset()
        for e in self.estimators.values():
            e.reset()
        if self.fill is not None:
            self.fill.reset()
        if self.search is not None:
            self.search.reset()
        self.last_stamp = None
        self._frame = 0

    def smoothed(self, robot: str) -> list[Pose]:
        """Every pose of ``robot`` since the last reset, smoothed over the whole run (offline use), with the
        filled frames (see the class docstring) measured in order among the tracked ones, and, between two
        of them, a pose on the smoothed path at each frame that showed the robot only in part
        (:mod:`rptrack.tracking.interpolate`; ``extra["interpolated"]``)."""
        if self.fill is None or not self.fill.filled[robot]:
            poses = self.estimators[robot].smoothed()
        else:
            model = next(m for m in self.models if m.name == robot)
            estimator = RobotEstimator(model, self.config, history=True)
            for m in self.fill.measurements(robot):
                estimator.measure(m.stamp, m.cluster, m.track_id, self._on_floor, self.viewpoints)
            poses = estimator.smoothed()
        if self.fill is None or not self.config.motion.filter:
            return poses
        # Frames a scanning LiDAR showed the robot in only in part, between two measurements (tracking.interpolate).
        gap = min(2.0 * self.config.tracking.fill_hold, self.config.motion.max_gap)
        return interpolate.between(poses, self.fill.seen_in_part(robot), gap)

    def _shape_search(self, no_ground: np.ndarray, stamp: float) -> dict[str, tuple[Track, Cluster]]:
        """Robots without a track found by their shape in the whole no-ground cloud (tracking.search)."""
        missing = [m for m in self.models if m.name not in self.tracks.selected]
        if not missing or not len(no_ground):
            return {}
        clusters = search_clusters(self.clusters.last.points, self.config.clusters, self.config.tracking, missing,
                                   stamp)  # on the cluster stage's voxels
        if self.config.tracking.floor_match:
            self._add_floor_dims(clusters)
        taken = [t.cluster for t in self.tracks.selected.values()]
        out = {}
        for name, cluster in self.search.step(clusters, missing, taken, stamp).items():
            model = next(m for m in missing if m.name == name)
            model = self.tracks.identity_for(cluster, model, [m for m in missing if m.name not in out])  # fleets
            out[model.name] = (self.tracks.adopt(cluster, stamp, model), cluster)
        return out

    def _refined(self, no_ground: np.ndarray, cluster: Cluster, model: RobotModel) -> Cluster:
        """The robot's cluster regrown at full resolution (:func:`refine`), unless the regrowth ran into
        something beside the robot (another robot passing close, a wall): with ``robot_max_shape_error``
        set, a regrown box at or above it, where the cluster was below, keeps the cluster as it was."""
        cfg = self.config
        final = refine(no_ground, cluster, cfg.refine, cfg.clusters.box_method)
        limit = cfg.tracking.robot_max_shape_error
        if limit is None or final is cluster:
            return final
        if cfg.tracking.floor_match:
            self._add_floor_dims([final])
        before = cluster_shape_error(cluster, model, cfg.tracking.min_box_dim, self.views)
        after = cluster_shape_error(final, model, cfg.tracking.min_box_dim, self.views)
        return cluster if after >= limit > before else final

    def _fill_find(self, no_ground: np.ndarray, last: Cluster, stamp: float, model: RobotModel) -> Cluster | None:
        """A robot re-found near its box ``last`` and refined, as a tracked measurement is (for the fill).

        The crop around the last box is ``tracking.fill_margin`` wide, not the stationary re-find's
        ``refind_margin``: from one frame to the next the robot moves a few centimetres, and a wider crop
        reaches into whatever stands beside it (a robot waiting next to a cupboard at the start)."""
        cfg = self.config
        found = refind(no_ground, last, self._fill_tracking, cfg.clusters.radius, cfg.clusters.box_method, stamp)
        if found is None:
            return None
        if cfg.tracking.floor_match:
            self._add_floor_dims([found])
        final = self._refined(no_ground, found, model)
        return final if self.parts is None else self.parts.filled(no_ground, final, model, last, stamp)

    def _on_floor(self, center: np.ndarray, dims: np.ndarray, model: RobotModel) -> float | None:
        """The centre height of a robot standing on the floor (the floor under it plus half its height), or
        None when it does not stand on it (a drone in the air) or the option is off."""
        cut, contact = self.ground.ground_height, self.config.refine.floor_contact
        if cut is None or contact is None or center[2] - 0.5 * dims[2] > cut + contact:
            return None  # no floor cut yet, or the robot is in the air
        floor_z = self.ground.floor_z(center[0], center[1])
        return None if floor_z is None else floor_z + 0.5 * model.height

    def _own_motion(self, no_ground: np.ndarray, times: np.ndarray, fg: np.ndarray, clusters: list[Cluster],
                    stamp: float, paths) -> tuple[np.ndarray, list[Cluster]]:
        """The cloud and its clusters with each robot-sized cluster that moves by itself over the window moved to
        the stamp by its own velocity (``tracking.own_motion``, :func:`rptrack.tracking.deskew.own_movers`),
        clustered again where any moved; as they were otherwise."""
        # Only what no track compensated (``paths``): a track's filtered velocity is the better estimate.
        free = [c for c in clusters if not any(np.linalg.norm(np.asarray(c.center) - m) <= r for m, r in paths)]
        centers, velocities, radii = own_movers(no_ground, times, free, [m.dims for m in self.models],
                                                self.config.tracking.fill_max_speed)
        if not centers:
            return no_ground, clusters
        moved, n = move(no_ground, times, centers, velocities, radii)
        if not n:
            return no_ground, clusters
        clusters = self.clusters.process(moved, fg, stamp)
        if self.config.tracking.floor_match:
            self._add_floor_dims(clusters)
        return moved, clusters

    def _add_floor_dims(self, clusters):
        """Each cluster's dims with its box reaching down to the floor under it (see ``tracking.floor_match``)."""
        for c in clusters:
            floor_z = self.ground.floor_z(c.center[0], c.center[1])
            if floor_z is None:
                return
            top = c.center[2] + 0.5 * c.dims[2]
            c.floor_dims = np.array([c.dims[0], c.dims[1], max(top - floor_z, c.dims[2])])

    def process(self, points, stamp: float, times=None) -> list[Pose]:
        """Runs one frame; returns the poses of the robots found in it (possibly none).

        ``times`` (optional, one per point): each point's measurement time minus ``stamp`` (s), as an
        integrated or swept LiDAR cloud has them (:class:`rptrack.sensors.integration.Merged`); with
        ``tracking.motion_compensation`` the points on a moving robot's path are moved to ``stamp``
        (:mod:`rptrack.tracking.deskew`).

        The same as ``finish(prepare(points, stamp, times))``: :class:`rptrack.pipeline.lookahead.Lookahead`
        runs the next frame's preparation while this one is finished."""
        return self.finish(self.prepare(points, stamp, times))

    def can_prepare_ahead(self, stamp: float, times, after: float | None) -> bool:
        """Whether :meth:`prepare` of a frame stamped ``stamp`` may run before the frames before it (the latest
        stamped ``after``) are finished: it then reads and changes nothing that :meth:`finish` reads or changes.
        So the floor must be fitted already (a fit is never undone), the cloud measured at once or not
        compensated by the tracks, and its stamp not before ``after`` (no restart, no step back)."""
        compensated = times is not None and self.config.tracking.motion_compensation
        return (self.ground.plane is not None and not compensated and np.isfinite(stamp)
                and (after is None or stamp >= after))

    def prepare(self, points, stamp: float, times=None, threads: int | None = None) -> Prepared:
        """The first stages of :meth:`process`: input checks, the stamp's order, compensation by the tracks,
        ground removal and the background model (the per-point kernels of the frame).

        ``threads``: the kernels' threads here (None: ``config.threads``); the results do not depend on it."""
        stamp = float(stamp)
        if not np.isfinite(stamp):
            raise ValueError(f"stamp must be a finite number of seconds, got {stamp}")
        cfg = self.config
        t0 = time.perf_counter()
        # This thread's kernel calls (a per-thread setting: see rust/par.rs).
        _core.set_threads(cfg.threads if threads is None else threads)
        pts, times = as_cloud(points, times)
        if times is not None and (not len(times) or float(np.ptp(times)) <= _SCANNED):
            times = None  # measured at once (a camera's frame): nothing to compensate
        if cfg.ground.input_voxel:
            pts, times = _core.voxel_downsample(pts, cfg.ground.input_voxel), None
        if self.last_stamp is not None and stamp < self.last_stamp:
            if stamp <= self.last_stamp - cfg.restart_after:
                self.restarts += 1
                self.reset()
            else:
                self.stamps_back += 1
                if self.stamps_back == 1 or self.stamps_back % 100 == 0:
                    log.warning("frame stamped %.3f s before the previous one: taken as simultaneous with it "
                                "(%d such frame(s) so far)", self.last_stamp - stamp, self.stamps_back)
                stamp = self.last_stamp
        self.last_stamp = stamp
        self.frames += 1
        paths = []  # (centre, radius) of each tracked robot's path the cloud was compensated on
        if times is not None and cfg.tracking.motion_compensation:
            pts, _, paths = compensate(pts, times, self.estimators.values(), stamp, cfg.motion.max_gap)
        t1 = time.perf_counter()
        own = cfg.tracking.motion_compensation and cfg.tracking.own_motion
        if times is not None and cfg.tracking.motion_compensation and (self.fill is not None or own):
            # The fill compensates its kept clouds too; own_motion compensates the clusters no track does.
            no_ground, ng_times = self.ground.process(pts, times)
        else:
            no_ground, ng_times = self.ground.process(pts), None
        t2 = time.perf_counter()
        voxels = None
        if cfg.background.on_voxels:
            # The cluster stage's voxels, made here: the model matches each voxel's centroid, and every point
            # takes its voxel's answer (a ToF frame's 45k points are 16k voxels).
            vox, slot = _core.voxel_downsample_slots(no_ground, cfg.clusters.voxel)
            vox_fg = self.background.process(vox, stamp)
            fg, voxels = np.take(vox_fg, slot), (vox, vox_fg)  # take: a third of indexing's time with uint32
        else:
            fg = self.background.process(no_ground, stamp)
        t3 = time.perf_counter()
        return Prepared(stamp, pts, no_ground, ng_times, fg, paths, (t1 - t0, t2 - t1, t3 - t2), voxels)

    def finish(self, prepared: Prepared, threads: int | None = None) -> list[Pose]:
        """The rest of :meth:`process` on a frame :meth:`prepare` returned: clusters, tracks, refinement, poses.
        ``threads``: the kernels' threads here (None: ``config.threads``); the results do not depend on it.

        The clusters are made here, not ahead with the frame (they need only its no-ground cloud and foreground):
        made in the preparing thread, both threads slowed each other so much that frames took longer, 4.8 -> 7.5
        ms with one robot and 8.8 -> 9.5 ms with two (79k-point ToF frames, two cores; docs/speed.md)."""
        cfg = self.config
        t3 = time.perf_counter()
        _core.set_threads(cfg.threads if threads is None else threads)
        stamp, no_ground, ng_times, fg, paths = (prepared.stamp, prepared.no_ground, prepared.times,
                                                 prepared.foreground, prepared.paths)
        own = cfg.tracking.motion_compensation and cfg.tracking.own_motion
        clusters = self.clusters.process(no_ground, fg, stamp, voxels=prepared.voxels)
        if cfg.tracking.floor_match:
            self._add_floor_dims(clusters)
        kept = no_ground  # the fill's cloud, as the tracks compensated it (it compensates with its own velocities)
        if ng_times is not None and own:
            no_ground, clusters = self._own_motion(no_ground, ng_times, fg, clusters, stamp, paths)
        self.last_clusters = clusters  # every cluster the tracks were given (the viewer's)
        t4 = time.perf_counter()
        method = cfg.clusters.box_method

        def _refind(track: Track):
            found = refind(no_ground, track.cluster, cfg.tracking, cfg.clusters.radius, method, stamp)
            if found is not None and cfg.tracking.floor_match:
                self._add_floor_dims([found])
            name = next((n for n, t in self.tracks.selected.items() if t is track), None)
            if self.parts is None or name is None:
                return found
            model = next(m for m in self.models if m.name == name)
            return self.parts.refound(no_ground, found, model, track.yaw, stamp)  # merged with a neighbour?

        floor_dims = self._add_floor_dims if cfg.tracking.floor_match else None
        split = splitter(self.clusters.last, clusters, method, floor_dims)
        unseen = None if ng_times is None else partial(_unseen, no_ground, ng_times)
        found = self.tracks.update(clusters, stamp, self.models, refind=_refind, split=split, unseen=unseen)
        if self.search is not None:
            found.update(self._shape_search(no_ground, stamp))
        t5 = time.perf_counter()
        poses = []
        measured = {}
        for model in self.models:
            if model.name not in found:
                continue
            track, cluster = found[model.name]
            # A part of a merged cluster would regrow the merge; a model part is taken at full resolution already.
            final = cluster if track.split or cluster.points is not None else self._refined(no_ground, cluster, model)
            if self.parts is not None and not track.split:
                final = self.parts.measured(no_ground, final, model, track.yaw, stamp)  # merged with a neighbour?
            measured[model.name] = (final, track.id)
            poses.append(self.estimators[model.name].measure(stamp, final, track.id, self._on_floor, self.viewpoints))
            poses[-1].extra["split"] = track.split
        if self.fill is not None:
            self.fill.frame(self._frame, stamp, kept, measured, ng_times)
        self._frame += 1
        t6 = time.perf_counter()
        self.timings = dict(zip(STAGES, (*prepared.seconds, t4 - t3, t5 - t4, t6 - t5), strict=True))
        self.last_cloud, self.last_no_ground, self.last_foreground = prepared.cloud, no_ground, fg
        return poses
