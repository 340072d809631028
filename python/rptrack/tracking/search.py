"""Finding a robot by its shape alone, for robots the foreground never shows.

The background model takes the first frame as background, so a robot standing in view when the recording
starts is found only once it drives away (2-5 s later), and one that never moves (or a drone that took off
smeared and then hovers) is never found. While a robot has no track, the whole no-ground cloud is clustered
(foreground or not) and each cluster compared with the robot's model by the error the tracks use (the
better of its box and its floor-extended box). A cluster becomes the robot's track when it is unambiguous:
it fits the model below ``search_max_error``, every other cluster fits at least ``search_margin`` worse,
and the same cluster (within ``_HOLD`` m) wins in ``search_frames`` frames in a row (past at most ``_MISSES``
frames in which nothing fits the model, never one in which another cluster fits about as well). A robot-sized box
standing beside a robot of the same size is never adopted while both stand: neither is clearly better.

Several robots of one model (a fleet) are looked for together: while ``k`` of them have no track, the
largest set of at most ``k`` clusters that fit the model below ``search_max_error`` and that every other
cluster fits at least ``search_margin`` worse are all winners, each held by the robot whose running
candidate it continues (three identical Turtlebots standing in view are each found; with ``k`` robot-sized
objects for ``k`` missing robots the search cannot tell a box from a robot either, as for one robot).

Clusters of fewer than ``sparse_points`` voxels are left out (a lone voxel's clamped box is a cube, which
matches any cube-like robot), and so is any cluster lying in a box that another robot's track holds.

Cost. The search's clustering (:func:`search_clusters`) is the cluster stage's own voxel grid (the same
voxels whatever the foreground) grouped into connected components, and only the components that could be
a missing robot are boxed with the configured method: not the sparse ones, and not those whose cheap box
shows them too large for every missing model (:func:`too_large_from`). A room's walls and furniture are
a few components of thousands of voxels, whose minimum-area boxes (convex hulls) were most of the box
stage. The winners are the same: a component left out fits every missing model at least
``search_max_error + search_margin`` badly, so it could neither win nor make a winner ambiguous.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from rptrack import _core
from rptrack.config import ClusterConfig, TrackingConfig
from rptrack.tracking.errors import DEFAULT_MIN_DIM
from rptrack.tracking.partial import PartViews
from rptrack.tracking.tracks import shape_error
from rptrack.types import Cluster, RobotModel

__all__ = ["ShapeSearch", "search_clusters", "too_large_from"]

_HOLD = 0.1  # m: how far the winning cluster's centre may move between frames and still count as the same
# Frames of a candidate's run in which no cluster fits the model below search_max_error (a stray point, a
# flying pixel of a second camera widening the robot's box) that do not end it; they do not count as wins.
# A frame in which another cluster fits about as well (ambiguous) always ends it.
_MISSES = 1


@dataclass
class _Candidate:
    center: np.ndarray
    frames: int
    stamp: float
    misses: int = 0  # frames in which nothing fitted the model (_MISSES)


class ShapeSearch:
    """Per robot without a track, the running candidate of the shape search (see the module docstring)."""

    def __init__(self, config: TrackingConfig):
        self.config = config
        self._candidates: dict[str, _Candidate] = {}
        self.views: PartViews | None = None  # parts of a robot count with their part error (tracking.partial)
        self.adopted = 0  # robots found by their shape over the run

    def reset(self):
        self._candidates = {}

    def step(self, clusters: list[Cluster], models: list[RobotModel], taken: list[Cluster],
             stamp: float) -> dict[str, Cluster]:
        """One frame's clusters of the whole no-ground cloud; returns the robots found this frame (model
        name -> cluster), those of ``models`` (the robots without a track) that held a clear winner for
        ``search_frames`` frames. ``taken``: the boxes other robots' tracks hold this frame."""
        cfg = self.config
        pool = [c for c in clusters if c.n_points >= cfg.sparse_points and not any(b.contains(c.center) for b in taken)]
        names = {m.name for m in models}
        for name in list(self._candidates):
            if name not in names:
                del self._candidates[name]  # it has a track now
        found: dict[str, Cluster] = {}
        if not pool:
            self._candidates = {}
            return found
        dims = np.stack([np.asarray(c.dims, dtype=np.float64) for c in pool])
        floor = np.stack([np.asarray(c.dims if c.floor_dims is None else c.floor_dims, dtype=np.float64)
                          for c in pool])
        used: set[int] = set()
        for group in _fleets(models):
            err = np.atleast_1d(shape_error(dims, floor, group[0].dims, cfg.min_box_dim)).astype(np.float64)
            if self.views is not None:
                err = np.minimum(err, self.views.error(group[0], floor, [c.center for c in pool],
                                                       [c.yaw for c in pool], cfg.min_box_dim))
            err[list(used)] = math.inf  # a cluster another robot was just found in
            winners = _clear_winners(err, len(group), cfg.search_max_error, cfg.search_margin)
            for model, wi in self._match(group, winners, pool):
                if wi is None:
                    prev = self._candidates.get(model.name)
                    if prev is not None and prev.misses < _MISSES and not np.any(err < cfg.search_max_error):
                        prev.misses += 1  # nothing like it this frame: the candidate waits
                    else:
                        self._candidates.pop(model.name, None)  # nothing like it again, or ambiguous
                    continue
                winner = pool[wi]
                center = np.asarray(winner.center, dtype=np.float64)
                prev = self._candidates.get(model.name)
                if prev is not None and np.linalg.norm(center[:2] - prev.center[:2]) <= _HOLD:
                    prev.center, prev.frames, prev.stamp = center, prev.frames + 1, stamp
                else:
                    prev = self._candidates[model.name] = _Candidate(center, 1, stamp)
                if prev.frames >= cfg.search_frames:
                    found[model.name] = winner
                    used.add(wi)
                    del self._candidates[model.name]
                    self.adopted += 1
        return found

    def _match(self, group: list[RobotModel], winners: list[int], pool: list[Cluster]):
        """(model, pool index or None) for each robot of a group of one model: a winner near the robot's running
        candidate stays its own; the others go to the robots left in the order of their positions (x, then y,
        as new tracks are numbered): robots of one model are named in the order the search first sees them,
        those seen together by position."""
        free = sorted(winners, key=lambda wi: tuple(np.asarray(pool[wi].center, np.float64)[:2]))
        out: dict[str, int | None] = {}
        for model in group:
            prev = self._candidates.get(model.name)
            if prev is None:
                continue
            near = [wi for wi in free if np.linalg.norm(np.asarray(pool[wi].center)[:2] - prev.center[:2]) <= _HOLD]
            if near:
                out[model.name] = near[0]
                free.remove(near[0])
        for model in group:
            if model.name not in out:
                out[model.name] = free.pop(0) if free else None
        return [(m, out[m.name]) for m in group]


def _fleets(models: list[RobotModel]) -> list[list[RobotModel]]:
    """The models grouped by their dims (several robots of one model form one group), in model order."""
    groups: list[list[RobotModel]] = []
    for m in models:
        for g in groups:
            if np.allclose(np.sort(g[0].dims), np.sort(m.dims), atol=0.005):
                g.append(m)
                break
        else:
            groups.append([m])
    return groups


def _clear_winners(err: np.ndarray, k: int, max_error: float, margin: float) -> list[int]:
    """The clusters (indices into ``err``) that clearly fit a model of which ``k`` robots are missing: the
    largest set of at most ``k`` best ones, all below ``max_error``, that every other cluster fits at least
    ``margin`` worse. With ``k`` = 1 that is the single-robot rule."""
    order = np.argsort(err, kind="stable")
    for j in range(min(k, len(order)), 0, -1):
        worst = float(err[order[j - 1]])
        rest = float(err[order[j]]) if len(order) > j else math.inf
        if worst < max_error and rest - worst >= margin:
            return [int(i) for i in order[:j]]
    return []


@functools.lru_cache(maxsize=64)
def too_large_from(model_dims: tuple[float, float, float], threshold: float, min_dim: float = DEFAULT_MIN_DIM) -> float:
    """The longest box side (m) from which on every box has a model error (the tracks' static error, of the
    box or its floor-extended version) of at least ``threshold`` against ``model_dims``; inf where none is
    found up to 100 m.

    Why it holds. With sorted, clamped sides ``c1 >= c2 >= c3 >= min_dim`` (``c1 = S``) and the model's ``m1 >=
    m2 >= m3`` (volume ``Vm``, ratios ``q = (m2/m1, m3/m1)``), the error is ``(3 A + V) / 4`` with ``A`` the
    distance from ``r = (c2/c1, c3/c1)`` to ``q`` and ``V = |c1 c2 c3 / Vm - 1|``. Either ``V >= 4 threshold``
    (the error is at least ``threshold``), or ``r2 r3 < P = (1 + 4 threshold) Vm / S^3``, and since ``r2 >= r3
    >= min_dim / S``, ``r2 < P S / min_dim``. That region of ``r`` only shrinks as ``S`` grows, so once its
    distance from ``q`` is at least ``4 threshold / 3`` at some ``S``, every longer box has ``A`` at least that.
    The distance is bounded from below over a grid of ``r2`` intervals (on ``[a, b]``, ``r3 < P / a``). A
    floor-extended box is only taller: its longest side is at least ``S`` too.
    """
    m = np.sort(np.maximum(np.asarray(model_dims, np.float64), min_dim))[::-1]
    q2, q3, vm = m[1] / m[0], m[2] / m[0], float(np.prod(m))

    def far_enough(side: float) -> bool:
        p = (1.0 + 4.0 * threshold) * vm / side**3
        edges = np.linspace(0.0, min(1.0, p * side / min_dim), 4001)
        a, b = edges[:-1], edges[1:]
        with np.errstate(divide="ignore"):
            r3_max = np.where(a > 0, p / np.where(a > 0, a, 1.0), np.inf)
        gap2 = (q2 - np.clip(q2, a, b)) ** 2 + np.maximum(q3 - r3_max, 0.0) ** 2
        return 3.0 * math.sqrt(float(gap2.min())) / 4.0 >= threshold

    lo, hi = float(m[0]), 100.0
    if not far_enough(hi):
        return math.inf
    for _ in range(40):  # bisection to a millimetre or so; the answer is checked, so it is always safe
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if far_enough(mid) else (mid, hi)
    return hi


def search_clusters(voxels: np.ndarray, clusters: ClusterConfig, tracking: TrackingConfig,
                    models: list[RobotModel], stamp: float) -> list[Cluster]:
    """The whole no-ground cloud's clusters (every voxel foreground) that may be one of ``models`` (the robots
    without a track), as :meth:`ShapeSearch.step` takes them: ``voxels`` is the cluster stage's voxelised
    no-ground cloud (``ClusterFrame.points``). The components of ``sparse_points`` voxels or more that are not
    too large for every model (module docstring), in component order, boxed by ``clusters.box_method``.
    """
    if not len(voxels):
        return []
    labels, valid, _n_fg, _n = _core.grow_clusters(voxels, np.ones(len(voxels), bool), clusters.radius,
                                                   clusters.min_fg_share, validity=clusters.validity)
    keep = np.flatnonzero(valid)
    if not len(keep):
        return []
    # A first, cheap box (PCA: one pass) of every component. The minimum-area box's longest horizontal side
    # is at least the xy diameter over sqrt(2), and the PCA box's sides are extents along two directions,
    # which the diameter bounds; the height is every yaw box's.
    sel = _relabel(labels, keep, np.ones(len(keep), bool), len(valid))
    boxes = _core.cluster_boxes(voxels, sel, len(keep), "pca")
    dims, counts = np.asarray(boxes[1], np.float64), boxes[4]
    longest = np.maximum(dims[:, :2].max(axis=1) / math.sqrt(2.0), dims[:, 2])
    threshold = tracking.search_max_error + tracking.search_margin
    limit = max(too_large_from(tuple(map(float, m.dims)), threshold, tracking.min_box_dim) for m in models)
    wanted = (counts >= tracking.sparse_points) & (longest < 1.001 * limit)
    idx = np.flatnonzero(wanted)
    if clusters.box_method == "pca":
        boxes = tuple(np.asarray(b)[idx] for b in boxes)
    else:
        boxes = _core.cluster_boxes(voxels, _relabel(labels, keep, wanted, len(valid)), len(idx), clusters.box_method)
    centers, dims, yaw, centroids, counts = boxes
    return [Cluster(center=centers[i].astype(np.float64), dims=dims[i].astype(np.float64), yaw=float(yaw[i]),
                    n_points=int(counts[i]), centroid=centroids[i].astype(np.float64), stamp=stamp)
            for i in range(len(idx))]


def _relabel(labels: np.ndarray, keep: np.ndarray, wanted: np.ndarray, n: int) -> np.ndarray:
    """Per voxel the index among the ``wanted`` ones of ``keep`` (the valid ones of ``n`` components) of its
    component, -1 for the others."""
    remap = np.full(n, -1, dtype=np.int32)
    remap[keep[wanted]] = np.arange(int(wanted.sum()), dtype=np.int32)
    return np.where(labels >= 0, remap[np.maximum(labels, 0)], -1).astype(np.int32)
