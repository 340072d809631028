"""Identical robots (a fleet of one model): identity from motion, and merged clusters split (issue 17).

Robots of one model have the same box, so the model errors cannot tell them apart: only motion can. All of
this applies only where two or more tracked models share their dims (:func:`fleet_names`, with the global
assignment of the default profile); other runs are unchanged.

* **Prediction.** Every track then keeps a constant-velocity Kalman filter of its box centre
  (:class:`TrackMotion`). For the track of a fleet robot, the assignment compares clusters with the
  position the filter predicts for this frame, not with the last box, and allows only clusters inside the
  prediction's Mahalanobis gate (:func:`mahalanobis2`): two robots meeting head-on are, for a frame or two,
  nearer to each other's last box than to their own.
* **Ambiguity.** A fleet track whose matched cluster has a rival in its gate that is about as likely
  (:data:`AMBIGUITY`) and that no other robot took is held on its prediction for the frame instead of
  taking either blob (:func:`ambiguous`).
* **Merged clusters.** Robots passing close form one cluster. A cluster that holds the predicted centres of
  two or more fleet robots and does not fit one robot is split among them (:func:`split_cluster`, k-means
  of its points seeded by the predictions, a box per part; the per-point work is the Rust kernel
  ``_core.split_cluster``), so that each robot keeps a measurement; such poses carry
  ``Pose.extra["split"] = True``. A robot re-found around its last box takes its own part in the same way
  (:func:`refound_part`).
* **Names.** Which of several identical robots is which comes from where they start (``starts``, the
  ``--start-at NAME=X,Y`` option) or, without it, from the order the tracker first sees them; a robot whose
  track was lost gets its own name back by where it was last seen (:func:`identity_cost`,
  :func:`nearest_identity`).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from rptrack import _core
from rptrack.tracking import motion
from rptrack.tracking.centre_filter import CentreFilter
from rptrack.tracking.errors import continuous_error_matrix, static_error
from rptrack.tracking.kalman import chi2_3dof_quantile
from rptrack.types import Cluster, RobotModel

__all__ = ["TrackMotion", "ambiguous", "check_starts", "fleet_names", "identity_cost", "mahalanobis2",
           "may_hold_two", "motion_columns", "nearest_identity", "parts_inside", "predictions", "refound_part",
           "split_cluster", "split_merged", "splitter"]

SAME_DIMS = 0.005  # m: models whose dims all agree this closely are one model (a fleet)
MEASUREMENT_STD = 0.04  # m: a box centre's noise (partial views shift it by a few centimetres)
ACCEL_STD = 1.0  # m/s^2: a robot's white-noise acceleration in the track's filter
GATE = 16.3  # squared Mahalanobis distance (chi-square, 3 dof, 0.999): a fleet track's gate
GATE_FLOOR = 0.12  # m: the gate is never narrower than this (a box's centre jumps with partial views)
AMBIGUITY = 2.0  # a rival this close in squared Mahalanobis distance makes a match ambiguous
SPLIT_MARGIN = 0.1  # m: a predicted centre this far outside a cluster's box still counts as inside it
IDENTITY_WEIGHT = 0.1  # model-error units per metre: how much a robot prefers the track nearest its own past
IDENTITY_CAP = 2.0  # m: beyond this the distance adds nothing more
NEAR_OWN = 0.5  # m: a robot found this near where one of a fleet was last seen (or starts) is that one
TIE_BREAK = 1e-6  # model-error units: orders the names of identical robots never seen before


def check_starts(starts, models: Sequence[RobotModel]) -> dict[str, tuple[float, float]]:
    """``starts`` (robot name -> (x, y) in metres, in the output frame) checked against ``models``: a
    ValueError for a name that is not a robot or a position that is not two finite numbers."""
    names = {m.name for m in models}
    out = {}
    for name, xy in dict(starts or {}).items():
        if name not in names:
            raise ValueError(f"a start is given for {name!r}, which is not a tracked robot "
                             f"({', '.join(sorted(names))})")
        try:
            v = np.asarray(xy, dtype=np.float64).reshape(-1)
        except (TypeError, ValueError):
            v = np.zeros(0)
        if v.shape != (2,) or not np.isfinite(v).all():
            raise ValueError(f"the start of {name} must be two finite numbers x, y in metres, got {xy!r}")
        out[name] = (float(v[0]), float(v[1]))
    return out


def fleet_names(models: Sequence[RobotModel]) -> set[str]:
    """Names of the models whose dims another model shares (within :data:`SAME_DIMS`)."""
    dims = [np.sort(np.asarray(m.dims, np.float64)) for m in models]
    out = set()
    for i, m in enumerate(models):
        if any(j != i and np.all(np.abs(dims[i] - dims[j]) <= SAME_DIMS) for j in range(len(models))):
            out.add(m.name)
    return out


class TrackMotion:
    """A track's box centre under a constant-velocity Kalman filter (:class:`~.centre_filter.CentreFilter`: the
    position filter's model with one noise on every axis, per axis): its prediction for the next frame and how
    sure it is."""

    def __init__(self):
        cfg = motion.MotionConfig(accel_std=ACCEL_STD, base_std=MEASUREMENT_STD, max_rejects=2, max_gap=1.0)
        self.filter = CentreFilter(cfg.accel_std, MEASUREMENT_STD, chi2_3dof_quantile(cfg.gate_probability),
                                   cfg.max_rejects, cfg.max_gap, cfg.init_velocity_std)
        self.stamp = -np.inf
        self._predicted: tuple | None = None  # (stamp, position, covariance) of the last predict

    def update(self, stamp: float, center) -> None:
        if stamp < self.stamp:
            return  # a frame taken as simultaneous with the previous one
        self.filter.update(stamp, center)
        self.stamp = stamp
        self._predicted = None

    def predict(self, stamp: float) -> tuple[np.ndarray, np.ndarray]:
        """(position (3,), covariance (3, 3)) at ``stamp``, the covariance with the measurement noise added.

        Asked again for the same stamp before the next update (a frame's split, assignment and re-find each
        ask), the same arrays answer: read them, do not change them."""
        if self._predicted is not None and self._predicted[0] == stamp:
            return self._predicted[1], self._predicted[2]
        pos, cov = self.filter.predict(max(stamp, self.stamp))
        cov = cov + MEASUREMENT_STD**2 * np.eye(3)
        self._predicted = (stamp, pos, cov)
        return pos, cov


def mahalanobis2(points, mean, cov) -> np.ndarray:
    """Squared Mahalanobis distances of ``points`` (n, 3) from ``mean`` under ``cov``, whose spread is at least
    :data:`GATE_FLOOR` over the gate (so a track that stood still does not lose a robot to box noise)."""
    floor = GATE_FLOOR**2 / GATE
    c = np.asarray(cov, np.float64) + floor * np.eye(3)
    d = np.asarray(points, np.float64).reshape(-1, 3) - np.asarray(mean, np.float64)
    var = np.diagonal(c)
    if not np.any(c - np.diag(var)):  # a track's filter keeps its axes apart: no solve needed
        return np.einsum("ij,ij->i", d, d / var)
    return np.einsum("ij,ij->i", d, np.linalg.solve(c, d.T).T)


def ambiguous(d2: np.ndarray, chosen: int, others_taken: set[int]) -> bool:
    """Whether a fleet track's match ``chosen`` (an index into ``d2``, the squared Mahalanobis distances of
    every candidate cluster from its prediction, inf outside the gate) is ambiguous: another candidate in
    the gate, not taken by another robot, is about as near (within :data:`AMBIGUITY`) or nearer."""
    if not np.isfinite(d2[chosen]):
        return False
    for ci in np.flatnonzero(d2 < GATE):
        if ci != chosen and ci not in others_taken and d2[ci] < d2[chosen] + AMBIGUITY:
            return True
    return False


def parts_inside(cluster: Cluster, centers: np.ndarray) -> list[int]:
    """Indices of the predicted ``centers`` (k, 3) whose x-y lies in ``cluster``'s box inflated by
    :data:`SPLIT_MARGIN`."""
    c, s = np.cos(cluster.yaw), np.sin(cluster.yaw)
    d = np.asarray(centers, np.float64).reshape(-1, 3)[:, :2] - np.asarray(cluster.center, np.float64)[:2]
    local = np.stack([c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1]], axis=1)
    half = 0.5 * np.asarray(cluster.dims, np.float64)[:2] + SPLIT_MARGIN
    return [int(i) for i in np.flatnonzero(np.all(np.abs(local) <= half, axis=1))]


def may_hold_two(cluster: Cluster, centers_xy: Sequence[tuple[float, float]]) -> bool:
    """Whether two or more of the predicted centres (x, y) may lie in ``cluster``'s box inflated by
    :data:`SPLIT_MARGIN`, as :func:`parts_inside` decides it: a centre inside lies within the inflated box's
    half diagonal of its centre (with a slack far above rounding). A few float operations per centre spare
    the array work of :func:`parts_inside` for the many clusters of a frame far from the robots."""
    hx = 0.5 * float(cluster.dims[0]) + SPLIT_MARGIN
    hy = 0.5 * float(cluster.dims[1]) + SPLIT_MARGIN
    reach2 = (hx * hx + hy * hy) * (1.0 + 1e-9) + 1e-12
    x0, y0 = float(cluster.center[0]), float(cluster.center[1])
    return sum((x - x0) ** 2 + (y - y0) ** 2 <= reach2 for x, y in centers_xy) >= 2


def split_cluster(points: np.ndarray, cluster: Cluster, seeds: np.ndarray, method: str, planar: bool = True,
                  min_points: int = 1) -> list[Cluster | None]:
    """``cluster`` split among ``seeds`` (k, 3), the positions predicted for the robots inside it: one box per
    part of its points in ``points`` (the cloud it was found in), with the part's points, in seed order, None
    for a part with fewer than ``min_points`` points."""
    seeds = np.ascontiguousarray(seeds, np.float32).reshape(-1, 3)
    pts = np.ascontiguousarray(points, np.float32)
    labels = _core.split_cluster(pts, np.asarray(cluster.center, np.float32), np.asarray(cluster.dims, np.float32),
                                 float(cluster.yaw), SPLIT_MARGIN, seeds, planar=planar)
    k = len(seeds)
    counts = np.bincount(labels[labels >= 0], minlength=k)
    if not len(pts) or counts.sum() == 0:
        return [None] * k
    centers, dims, yaw, centroids, n = _core.cluster_boxes(pts, labels, k, method)
    # Each part keeps its points, for the model fit (``refine.centring="fit"``) in place of the regrowth.
    return [Cluster(center=centers[i].astype(np.float64), dims=dims[i].astype(np.float64), yaw=float(yaw[i]),
                    n_points=int(n[i]), centroid=centroids[i].astype(np.float64), stamp=cluster.stamp,
                    points=np.ascontiguousarray(pts[labels == i]))
            if counts[i] >= max(min_points, 1) else None for i in range(k)]


def identity_cost(models: Sequence[RobotModel], tracks: Sequence, fleet: set[str], last_seen: dict,
                  starts: dict) -> np.ndarray:
    """Per (model, track): :data:`IDENTITY_WEIGHT` times the distance (capped at :data:`IDENTITY_CAP`) from
    where the fleet robot was last seen (or, before that, from its given start) to the track's box; 0 for
    models outside a fleet or with neither. Added to the model errors when robots are given tracks, it gives
    each of several identical robots the track that continues its own past."""
    out = np.zeros((len(models), len(tracks)))
    if not tracks:
        return out
    centers = np.stack([np.asarray(t.center, np.float64) for t in tracks])
    for mi, m in enumerate(models):
        if m.name not in fleet:
            continue
        ref = last_seen.get(m.name)
        if ref is None and m.name in starts:
            ref = np.asarray(starts[m.name], np.float64)
        if ref is None:
            # Never seen, no start: names go in model order to tracks in id order (the order first found).
            # Identical models have identical model errors, so which of them gets which track is a tie; this
            # term, far below any other, breaks it (the k-th name prefers the k-th track).
            out[mi] = TIE_BREAK * (mi - np.arange(len(tracks))) ** 2
            continue
        ref = np.asarray(ref, np.float64)
        d = np.linalg.norm(centers[:, :len(ref[:2])][:, :2] - ref[:2], axis=1)
        out[mi] = IDENTITY_WEIGHT * np.minimum(d, IDENTITY_CAP)
    return out


def splitter(seen, clusters: Sequence[Cluster], method: str, add_floor_dims=None):
    """The ``split`` callback of :meth:`~rptrack.tracking.tracks.TrackManager.update` for one frame: ``seen`` is
    the cluster detector's :class:`~rptrack.pipeline.clusters.ClusterFrame` and ``clusters`` the clusters it
    returned. A cluster is split over its own voxels only (not everything in its box: mixed pixels and the
    floor's edge would skew the parts' boxes), in x-y (robots' points spread over their height), with
    floor-extended dims added where the tracker matches them; a cluster the detector did not return is
    split over every voxel in its box (a robot re-found around its last box)."""
    index = {id(c): i for i, c in enumerate(clusters)}
    keep = np.flatnonzero(seen.valid) if seen is not None else None

    def split(cluster: Cluster, seeds: np.ndarray) -> list[Cluster | None]:
        if seen is None:
            return [None] * len(seeds)
        i = index.get(id(cluster))
        # A re-found cluster (not the detector's) is split over the voxels in its box.
        pts = seen.points if i is None else seen.points[seen.labels == keep[i]]
        parts = split_cluster(pts, cluster, seeds, method)
        if add_floor_dims is not None:
            add_floor_dims([p for p in parts if p is not None])
        return parts
    return split


def predictions(selected: dict, fleet: set[str], stamp: float) -> dict[int, tuple[str, np.ndarray, np.ndarray]]:
    """Track id -> (model name, predicted centre, covariance) of the fleet robots' tracks (``selected``: model
    name -> track)."""
    return {t.id: (name, *t.motion.predict(stamp)) for name, t in selected.items()
            if name in fleet and t.motion is not None and t.motion.filter.initialized}


def motion_columns(tracks: Sequence, preds: dict, err: np.ndarray, dims: np.ndarray, centers: np.ndarray,
                   min_dim: float) -> dict[int, np.ndarray]:
    """For each fleet robot's track (a column of the clusters x tracks ``err``): its continuous errors taken
    against the centre its filter predicts (``err`` is changed in place), and the clusters' squared
    Mahalanobis distances from that prediction (its gate). ``dims``/``centers``: the clusters' (n, 3)."""
    out = {}
    for ti, t in enumerate(tracks):
        if t.id in preds:
            _name, pos, cov = preds[t.id]
            err[:, ti] = continuous_error_matrix(dims, centers, t.dims, pos, min_dim)[:, 0]
            out[ti] = mahalanobis2(centers, pos, cov)
    return out


def _shape_error(c: Cluster, model: RobotModel, min_dim: float) -> float:
    """The better model error of a cluster's box and its floor-extended box (as the tracks compare them)."""
    err = static_error(c.dims, model.dims, min_dim)
    if c.floor_dims is not None:
        err = min(err, static_error(c.floor_dims, model.dims, min_dim))
    return float(err)


def split_merged(frame: list[Cluster], preds: dict, models: Sequence[RobotModel], split, min_dim: float,
                 max_error: float) -> tuple[list[Cluster], set[int]]:
    """``frame`` with every cluster that holds two or more fleet robots' predicted centres (``preds``, as
    :func:`predictions` gives them) and fits none of them alone (model error at least ``max_error``) replaced
    by its parts (``split(cluster, seeds)``), and the ids of those parts."""
    if len(preds) < 2:
        return frame, set()
    by_name = {m.name: m for m in models}
    names = [p[0] for p in preds.values()]
    centers = np.stack([p[1] for p in preds.values()])
    xy = [(float(p[0]), float(p[1])) for p in centers]
    out, ids = [], set()
    for c in frame:
        if not may_hold_two(c, xy):
            out.append(c)  # far from all but one robot: parts_inside would find fewer than two
            continue
        inside = parts_inside(c, centers)
        if len(inside) < 2 or _shape_error(c, by_name[names[inside[0]]], min_dim) < max_error:
            out.append(c)
            continue
        parts = [p for p in split(c, centers[inside]) if p is not None]
        out.extend(parts or [c])
        ids.update(id(p) for p in parts)
    return out, ids


def nearest_identity(cluster: Cluster, model: RobotModel, candidates: Sequence[RobotModel], last_seen: dict,
                     starts: dict) -> RobotModel:
    """Which robot of ``model``'s fleet among ``candidates`` (robots without a track, in model order) a cluster
    found by its shape alone is: the one last seen (or, never seen, starting) within :data:`NEAR_OWN` of it,
    the nearest such; else ``model`` (the search's own choice: names in the order the search first saw the
    robots) if it has neither; else the first with neither; else the nearest."""
    fleet = [m for m in candidates if m is model or m.name in fleet_names([model, m])]
    if not fleet:
        return model
    where = np.asarray(cluster.center, np.float64)[:2]
    dist = {}
    for m in fleet:
        ref = last_seen.get(m.name, starts.get(m.name))
        if ref is not None:
            dist[m.name] = float(np.linalg.norm(where - np.asarray(ref, np.float64)[:2]))
    near = [m for m in fleet if dist.get(m.name, np.inf) <= NEAR_OWN]
    if near:
        return min(near, key=lambda m: dist[m.name])
    free = [m for m in fleet if m.name not in dist]
    if model in free:
        return model
    return free[0] if free else min(fleet, key=lambda m: dist[m.name])


def refound_part(found: Cluster, track_id: int, preds: dict, split) -> tuple[Cluster | None, bool]:
    """What a fleet robot's track takes of the cluster re-found around its last box (a robot that stood, or
    whose clusters were not foreground): nothing when the cluster lies outside the prediction's gate; its
    own part (and True) when the cluster holds other fleet robots' predicted centres too (the crop grew
    into a robot beside it); else the cluster."""
    ids = list(preds)
    centers = np.stack([preds[k][1] for k in ids])
    inside = parts_inside(found, centers)
    k = ids.index(track_id)
    if len(inside) >= 2 and k in inside and split is not None:
        parts = split(found, centers[inside])
        part = parts[inside.index(k)]
        return part, part is not None
    _name, pos, cov = preds[track_id]
    if mahalanobis2(np.asarray(found.center)[None], pos, cov)[0] >= GATE:
        return None, False
    return found, False
