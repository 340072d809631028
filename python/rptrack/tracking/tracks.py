"""Continuous clusters (tracks) and robot selection (paper 3.5, Algorithm 2).

The tracks themselves are :class:`rptrack.tracking.track.Track`. One :meth:`TrackManager.update` call per frame
does, in this order:

1. **Assignment** of the frame's clusters to the tracks (Algorithm 2 with displacement, or globally).
2. **Bookkeeping**: missed frames of tracks still being validated, validation, dropping stale tracks.
3. **Robot selection**: per model, the valid track with the lowest mean model error below a maximum (or, with
   ``assignment="global"``, all robots to tracks at once by the largest summed margin below the maximum,
   keeping identities).
4. **Re-find** of a selected robot whose track got no cluster (it stopped and faded into the background).
5. The robots whose track was updated this frame are returned with the cluster used.

Assignment. Algorithm 2 lets each new cluster take its best continuous cluster and, if that one was already
updated this frame, revert that update and "rerun this algorithm for the reverted cluster". Taken literally
this need not terminate (the reverted cluster's best track is the one it just lost) and its result depends
on the order of the clusters. Here a cluster walks its tracks in increasing error (only those below
``max_continuous_error``) and takes the first that is free or whose current holder has a higher error;
a displaced holder continues its own walk after the track it lost. That is deferred acceptance
(Gale-Shapley with the clusters proposing): it terminates after at most clusters x tracks proposals, and,
with ties broken by content (never by input position), its result is the unique cluster-optimal stable
matching, whatever the input order. Nothing is applied during the walk, so "reverting" is free: the final
matching is applied once, with the errors all computed against the tracks' state at the start of the frame.

With ``assignment="global"`` (the ``default`` profile) the matching instead maximises the summed margin
(maximum minus error) of all pairs below the maximum (:mod:`.assignment`), and robots are assigned to
tracks the same way: the stable matching can give the robot's track to a closer wrong cluster when that
pushes the right one to a worse track, and the per-model greedy selection can give the first model the
track the second model needs.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from rptrack.config import TrackingConfig
from rptrack.tracking import fleet as fleet_mod
from rptrack.tracking.assignment import deferred_acceptance as _deferred_acceptance
from rptrack.tracking.assignment import min_cost_matching
from rptrack.tracking.errors import continuous_error, continuous_error_matrix
from rptrack.tracking.partial import PartViews, cluster_shape_error, shape_error
from rptrack.tracking.partial import floor_or_own as _floor_or_own
from rptrack.tracking.track import Track
from rptrack.types import Cluster, RobotModel

__all__ = ["Track", "TrackManager", "cluster_shape_error", "shape_error"]

RefindFn = Callable[["Track"], "Cluster | None"]
SplitFn = Callable[[Cluster, np.ndarray], "list[Cluster | None]"]  # (merged cluster, seeds (k, 3)) -> parts
UnseenFn = Callable[[list["Track"]], np.ndarray]  # tracks -> bool: the frame shows nothing where each lies


def _finite_cluster(c: Cluster) -> bool:
    center = np.asarray(c.center, dtype=np.float64)
    dims = np.asarray(c.dims, dtype=np.float64)
    if center.shape != (3,) or dims.shape != (3,):
        return False
    return bool(np.isfinite(center).all() and np.isfinite(dims).all())


def _distinct(models: Sequence[RobotModel]) -> tuple[list[RobotModel], list[int]]:
    """The models of distinct shape (dims and surface), first ones first, and for each model the index of its
    own among them. A track's model errors depend on the model's shape alone, and the robots of a fleet are
    alike: their rows of the selection's error matrix are one row computed once (half the selection's time
    with two identical robots)."""
    firsts: dict[tuple, int] = {}
    distinct: list[RobotModel] = []
    of = []
    for m in models:
        key = (float(m.length), float(m.width), float(m.height), m.shape, id(m.mesh))
        if key not in firsts:
            firsts[key] = len(distinct)
            distinct.append(m)
        of.append(firsts[key])
    return distinct, of


def _content_key(c: Cluster) -> tuple:
    """A total order of clusters by content, so tie-breaks never depend on the input order."""
    center = np.asarray(c.center, dtype=np.float64)
    dims = np.asarray(c.dims, dtype=np.float64)
    return (*map(float, center), *map(float, dims), float(c.yaw), int(c.n_points))


@dataclass
class TrackManager:
    """Keeps the continuous clusters and selects the robots among them, one :meth:`update` per frame."""

    config: TrackingConfig = field(default_factory=TrackingConfig)
    tracks: list[Track] = field(default_factory=list, init=False)
    # The robots of the last update, updated this frame or not.
    selected: dict[str, Track] = field(default_factory=dict, init=False)
    # Where robots of a fleet start (name -> (x, y)): which of several identical robots is which (--start).
    starts: dict[str, tuple[float, float]] = field(default_factory=dict)
    # What the sensors see of a robot where a cluster lies: parts of it count with their part error (.partial).
    views: PartViews | None = None
    _next_id: int = field(default=0, init=False, repr=False)
    _fleet: set[str] = field(default_factory=set, init=False, repr=False)  # models sharing their dims
    _fleet_key: tuple | None = field(default=None, init=False, repr=False)  # the models _fleet_set is of
    _fleet_set: set[str] = field(default_factory=set, init=False, repr=False)
    _last_seen: dict[str, np.ndarray] = field(default_factory=dict, init=False, repr=False)
    _split_ids: set[int] = field(default_factory=set, init=False, repr=False)  # this frame's split parts

    def reset(self):
        """Forget every track and selection (the pipeline calls this when stamps go backwards)."""
        self.tracks = []
        self.selected = {}
        self._next_id = 0
        self._last_seen = {}

    def _start(self, cluster: Cluster, stamp: float) -> Track:
        cfg = self.config
        track = Track.start(self._next_id, cluster, stamp, cfg.model_error_history, cfg.min_box_dim,
                            floor=cfg.floor_match,
                            points=cfg.robot_min_point_share is not None or cfg.point_weighted_error,
                            motion=bool(self._fleet))
        track.weighted = cfg.point_weighted_error
        self._next_id += 1
        return track

    def adopt(self, cluster: Cluster, stamp: float, model: RobotModel) -> Track:
        """A new valid track for ``cluster``, selected as ``model`` (a robot found by its shape alone, see
        :mod:`rptrack.tracking.search`). A track that held the cluster this frame gives it up."""
        self.tracks = [t for t in self.tracks if t.assigned is not cluster or t.valid]
        track = self._start(cluster, float(stamp))
        track.valid = True
        self.tracks.append(track)
        self.selected[model.name] = track
        return track

    def identity_for(self, cluster: Cluster, model: RobotModel, candidates: Sequence[RobotModel]) -> RobotModel:
        """Which robot of ``model``'s fleet among ``candidates`` a cluster found by its shape is (:mod:`.fleet`)."""
        return fleet_mod.nearest_identity(cluster, model, candidates, self._last_seen, self.starts)

    @property
    def selected_ids(self) -> set[int]:
        """Ids of the tracks selected as robots by the last update (the next frame's sparse rule)."""
        return {t.id for t in self.selected.values()}

    def update(self, clusters: Sequence[Cluster], stamp: float, models: Sequence[RobotModel],
               refind: RefindFn | None = None, split: SplitFn | None = None,
               unseen: UnseenFn | None = None) -> dict[str, tuple[Track, Cluster]]:
        """Process one frame's clusters; return ``{model name: (track, cluster used this frame)}``.

        Only robots whose track got a cluster this frame (by assignment or re-find) are in the result.
        ``split(cluster, seeds)`` divides a cluster among robots of a fleet predicted inside it (:mod:`.fleet`).
        ``unseen(tracks)``: which of the tracks lie where the frame has no point at all (a scanning LiDAR's
        window that did not look there); a track being validated does not count such a frame as missed.
        """
        names = [m.name for m in models]
        if len(set(names)) != len(names):
            raise ValueError(f"robot model names must be unique, got {names}")
        cfg = self.config
        stamp = float(stamp)
        for t in self.tracks:
            t._begin_frame()

        # Clusters with non-finite centre or dims cannot be compared; they are ignored.
        # The canonical order makes new-track ids and tie-breaks independent of the input order.
        frame = sorted((c for c in clusters if _finite_cluster(c)), key=_content_key)
        self._fleet = self._fleet_of(models) if cfg.assignment == "global" else set()
        self._split_ids = set()
        preds = fleet_mod.predictions(self.selected, self._fleet, stamp) if self._fleet else {}
        if split is not None and self._fleet:
            frame, self._split_ids = fleet_mod.split_merged(frame, preds, models, split, cfg.min_box_dim,
                                                            cfg.search_max_error)
            frame = sorted((c for c in frame if _finite_cluster(c)), key=_content_key)

        self._assign(frame, stamp, models)
        self._bookkeeping(stamp, models, unseen)
        self.selected = self._select(models)

        result: dict[str, tuple[Track, Cluster]] = {}
        for model in models:
            track = self.selected.get(model.name)
            if track is None:
                continue
            if not track.updated and not track.held and refind is not None:
                found = refind(track)
                part = False
                if found is not None and track.id in preds:  # a fleet robot: its own part of a merge, in its gate
                    found, part = fleet_mod.refound_part(found, track.id, preds, split)
                if found is not None and (self._too_few_points(found, track) or not self._fits_robot(found, model)):
                    found = None  # what the crop grew into is not the robot (a wall, a merge, stray points)
                if found is not None:
                    error = float(continuous_error(found.dims, found.center, track.dims, track.center,
                                                   cfg.min_box_dim))
                    if not self._claimed(found, track):
                        track.apply(found, stamp, error=error, refound=True)
                        track.split = part
            if track.updated:
                result[model.name] = (track, track.assigned)
                self._last_seen[model.name] = np.asarray(track.center, np.float64)
        return result

    def _fleet_of(self, models: Sequence[RobotModel]) -> set[str]:
        """:func:`~.fleet.fleet_names` of ``models``, worked out again only when the models change."""
        key = tuple((m.name, float(m.length), float(m.width), float(m.height)) for m in models)
        if self._fleet_key != key:
            self._fleet_key, self._fleet_set = key, fleet_mod.fleet_names(models)
        return self._fleet_set

    # --- 1. assignment -------------------------------------------------------------------------------

    def _assign(self, frame: list[Cluster], stamp: float, models: Sequence[RobotModel] = ()):
        cfg = self.config
        tracks = self.tracks
        robot_ids = self.selected_ids  # selection of the previous frame
        n_c, n_t = len(frame), len(tracks)
        holder: list[int | None] = [None] * n_t
        if n_c and n_t:
            c_dims = np.array([c.dims for c in frame], dtype=np.float64)
            c_cent = np.array([c.center for c in frame], dtype=np.float64)
            t_dims = np.array([t.dims for t in tracks], dtype=np.float64)
            t_cent = np.array([t.center for t in tracks], dtype=np.float64)
            err = continuous_error_matrix(c_dims, c_cent, t_dims, t_cent, cfg.min_box_dim)  # (clusters, tracks)
            preds = fleet_mod.predictions(self.selected, self._fleet, stamp)
            gated = fleet_mod.motion_columns(tracks, preds, err, c_dims, c_cent, cfg.min_box_dim)

            allowed = err < cfg.max_continuous_error
            for ti, d2 in gated.items():
                allowed[:, ti] &= d2 < fleet_mod.GATE
            for ci, c in enumerate(frame):
                if c.n_points < cfg.sparse_points:
                    allowed[ci] &= [t.id in robot_ids and self._sparse_near(c, t) for t in tracks]
            cost, limit = self._robot_shape_cost(err, allowed, frame, models)
            if cfg.assignment == "global":
                for ci, ti in min_cost_matching(cost, limit, allowed):
                    holder[ti] = ci
            else:
                holder = _deferred_acceptance(cost, allowed, [t.id for t in tracks])
            for ti, ci in enumerate(holder):
                if ci is None:
                    continue
                if tracks[ti].id in robot_ids and self._too_few_points(frame[ci], tracks[ti]):
                    tracks[ti].last_update = stamp  # kept alive where it is; re-finding looks for the robot
                    continue
                if ti in gated:
                    others = {holder[tj] for tj in gated if tj != ti and holder[tj] is not None}
                    if fleet_mod.ambiguous(np.where(allowed[:, ti], gated[ti], np.inf), ci, others):
                        tracks[ti].last_update = stamp  # held on its prediction until the ambiguity resolves
                        tracks[ti].held = True
                        continue
                tracks[ti].apply(frame[ci], stamp, error=float(err[ci, ti]))
                tracks[ti].split = id(frame[ci]) in self._split_ids

        taken = {ci for ci in holder if ci is not None}
        for ci, c in enumerate(frame):
            if ci in taken or c.n_points < cfg.sparse_points:
                continue  # sparse clusters never start a track
            self.tracks.append(self._start(c, stamp))

    def _robot_shape_cost(self, err: np.ndarray, allowed: np.ndarray, frame: list[Cluster],
                          models: Sequence[RobotModel]) -> tuple[np.ndarray, np.ndarray]:
        """``err`` plus, in the columns of tracks selected as robots, ``robot_shape_weight`` times each
        cluster's model error against that robot (the better of its box and its floor-extended box), and the
        per-pair limits of the global matching.

        A pair's margin is its limit minus its cost. In a robot's column it is ``max_continuous_error - err +
        w * (1 - shape)``: among the clusters near a robot's track, the one shaped like the robot wins (a
        robot and a person splitting after a pass: the track follows the robot). The same bonus must not
        make a cluster leave its own track for the robot's: a robot-sized object next to an occluded robot
        would then be published as the robot. So each cluster's margin on every other *valid* track is
        raised by the largest robot bonus it has: between a robot's track and an established object's, a
        cluster chooses by continuous error alone. Young tracks (a partial view of the robot that started
        one of its own a frame ago) get no raise, so the robot's track still wins the robot's clusters from
        them. (Which pairs may match at all stays ``allowed``: the raise widens no gate.)

        Clusters whose model error reaches ``robot_max_shape_error`` are not allowed for a robot's track at all
        (``allowed`` is changed in place): a merge with a person, or a wall that region growing ran into when
        the robot left through a door, must not carry the robot's track away; the robot is re-found instead.
        """
        cfg = self.config
        w, limit = cfg.robot_shape_weight, cfg.robot_max_shape_error
        limits = np.full(err.shape, cfg.max_continuous_error)
        if (w == 0 and limit is None) or not self.selected or not frame:
            return err, limits
        dims = np.stack([np.asarray(c.dims, dtype=np.float64) for c in frame])
        floor = np.stack([_floor_or_own(c) for c in frame])
        centers = np.stack([np.asarray(c.center, dtype=np.float64) for c in frame])
        yaws = np.array([float(c.yaw) for c in frame])
        cost = err.copy()
        column = {t.id: ti for ti, t in enumerate(self.tracks)}
        robot_cols: list[int] = []
        best_bonus = np.zeros(len(frame))
        _, of = _distinct(models)
        shapes: dict[int, np.ndarray] = {}  # per distinct model: the robots of a fleet share theirs
        for model, k in zip(models, of, strict=True):
            track = self.selected.get(model.name)
            if track is None or track.id not in column:
                continue
            shape = shapes.get(k)
            if shape is None:
                shape = shape_error(dims, floor, model.dims, cfg.min_box_dim)
                if self.views is not None:
                    shape = np.minimum(shape, self.views.error(model, floor, centers, yaws, cfg.min_box_dim))
                shapes[k] = shape
            ti = column[track.id]
            robot_cols.append(ti)
            cost[:, ti] += w * shape
            limits[:, ti] += w
            if limit is not None:
                allowed[:, ti] &= shape < limit
            best_bonus = np.maximum(best_bonus, np.where(allowed[:, ti], w * (1.0 - shape), 0.0))
        others = [ti for ti, t in enumerate(self.tracks) if t.valid and ti not in robot_cols]
        limits[:, others] += best_bonus[:, None]
        return cost, limits

    def _too_few_points(self, cluster: Cluster, track: Track) -> bool:
        """Whether ``cluster`` has too few points, for the robot ``track`` usually has, to be that robot: a few
        stray points near where a robot left the view (``robot_min_point_share`` of its usual count)."""
        share = self.config.robot_min_point_share
        return share is not None and cluster.n_points < share * track.usual_points

    def _claimed(self, cluster: Cluster, track: Track) -> bool:
        """Whether a re-found ``cluster`` is an object another valid track holds this frame (its centre inside
        that track's current box), with a shape weight (default profile): the crop around an occluded robot
        grew into a tracked object beside it, and that object must not become the robot. A crop that merged
        the robot with part of a person stays the robot's: its centre lies outside the person's box."""
        if self.config.robot_shape_weight == 0:
            return False  # reference: re-finding takes what the crop holds
        for other in self.tracks:
            if other is track or not other.valid or not other.updated or other.assigned is None:
                continue
            if other.assigned.contains(cluster.center):
                return True
        return False

    def _fits_robot(self, cluster: Cluster, model: RobotModel) -> bool:
        """Whether a re-found ``cluster`` is shaped enough like ``model`` to be the robot (always, without a
        limit)."""
        limit = self.config.robot_max_shape_error
        if limit is None:
            return True
        return cluster_shape_error(cluster, model, self.config.min_box_dim, self.views) < limit

    def _sparse_near(self, cluster: Cluster, track: Track) -> bool:
        """Whether a sparse cluster is close enough to the robot's track to update it (no limit: paper)."""
        gate = self.config.sparse_max_distance
        return gate is None or float(np.linalg.norm(np.asarray(cluster.center) - track.center)) <= gate

    # --- 2. bookkeeping ------------------------------------------------------------------------------

    def _bookkeeping(self, stamp: float, models: Sequence[RobotModel] = (), unseen: UnseenFn | None = None):
        """Misses, validation and dropping. A track being validated that has shown a robot's whole shape (it may
        be acquired: ``_acquirable``) and lies apart from the tracks updated this frame is kept through frames
        whose cloud has nothing where it lies (``unseen``) and, with ``validation_max_gap``, through missed
        frames up to that long; any other track is dropped after ``max_missed_frames`` missed frames, as the
        reference does."""
        cfg = self.config
        kept = []
        waiting = [t for t in self.tracks if not t.valid and not t.updated]
        robot_like = set()
        if waiting and models and (unseen is not None or cfg.validation_max_gap is not None):
            may = self._acquirable(models, waiting).any(axis=0) if cfg.acquire_max_error is not None else \
                np.zeros(len(waiting), bool)
            updated = [t for t in self.tracks if t.updated]
            robot_like = {t.id for t, m in zip(waiting, may, strict=True)
                          if m and not any(u.cluster.contains(t.center) or t.cluster.contains(u.center)
                                           for u in updated)}  # not a second track on what another one follows
        not_looked = set()
        looked_for = [t for t in waiting if t.id in robot_like]
        if unseen is not None and looked_for:
            not_looked = {t.id for t, u in zip(looked_for, unseen(looked_for), strict=True) if u}
        for t in self.tracks:
            if not t.valid:
                if not t.updated and t.id not in not_looked:
                    t.missed += 1
                    if cfg.validation_max_gap is not None and t.id in robot_like:
                        if stamp - t.last_update > cfg.validation_max_gap:
                            continue  # not seen for too long while being validated
                    elif t.missed > cfg.max_missed_frames:
                        continue  # not seen in (almost) every frame while being validated
                if stamp - t.first_seen >= cfg.validation_time:
                    t.valid = True
            if stamp - t.last_update > cfg.drop_after:
                continue
            kept.append(t)
        self.tracks = kept

    # --- 3. robot selection --------------------------------------------------------------------------

    def _select(self, models: Sequence[RobotModel]) -> dict[str, Track]:
        """Which valid track is which robot: greedily per model in list order (reference), or globally."""
        valid = [t for t in self.tracks if t.valid]
        if self.config.assignment == "global":
            return self._select_global(models, valid)
        chosen: dict[str, Track] = {}
        used: set[int] = set()
        for model in models:
            best, best_err = None, self.config.max_model_error
            for t in valid:  # tracks are in id order, so ties go to the oldest track
                if t.id in used:
                    continue
                e = t.mean_model_error(model, self.config.selection_history, self.views)
                if e < best_err and self._acquirable([model], [t])[0, 0]:
                    best, best_err = t, e
            if best is not None:
                chosen[model.name] = best
                used.add(best.id)
        return chosen

    def _acquirable(self, models: Sequence[RobotModel], tracks: list[Track]) -> np.ndarray:
        """(models, tracks) bool: which tracks may be which robot at all. With ``acquire_max_error`` a track must
        have shown the robot's whole shape at least once (a cluster below that error): the pieces a sparse
        LiDAR makes of a long static edge (a door frame in a rosette's windows) each fit a small robot's box
        loosely, on average better than the robot's own partial views, but never closely."""
        limit = self.config.acquire_max_error
        if limit is None:
            return np.ones((len(models), len(tracks)), bool)
        distinct, of = _distinct(models)
        rows = np.array([[t.best_model_error(m, self.views) <= limit for t in tracks] for m in distinct], bool)
        return rows.reshape(len(distinct), len(tracks))[of]

    def _select_global(self, models: Sequence[RobotModel], valid: list[Track]) -> dict[str, Track]:
        """Robots to valid tracks by the largest summed margin ``max_model_error - mean model error``.

        The track a robot had in the last frame has its error lowered by ``keep_bonus``: identities change
        only when another track fits the model clearly better, never on noise between two similar ones.
        """
        if not valid or not models:
            return {}
        cfg = self.config
        last = cfg.selection_history
        distinct, of = _distinct(models)
        cost = np.array([[t.mean_model_error(m, last, self.views) for t in valid] for m in distinct])[of]
        allowed = (cost < cfg.max_model_error) & self._acquirable(models, valid)
        for mi, m in enumerate(models):
            prev = self.selected.get(m.name)
            for ti, t in enumerate(valid):
                if prev is t:
                    cost[mi, ti] -= cfg.keep_bonus
        if self._fleet:
            cost += fleet_mod.identity_cost(models, valid, self._fleet, self._last_seen, self.starts)
        pairs = min_cost_matching(cost, cfg.max_model_error, allowed)
        return {models[mi].name: valid[ti] for mi, ti in pairs}
