"""Finding a robot by its shape alone, for robots the foreground never shows.

The background model takes the first frame as background, so a robot standing in view when the recording
starts is found only once it drives away (2-5 s later), and one that never moves (or a drone that took off
smeared and then hovers) is never found. While a robot has no track, the whole no-ground cloud is clustered
(foreground or not) and each cluster compared with the robot's model by the error the tracks use (the
better of its box and its floor-extended box). A cluster becomes the robot's track when it is unambiguous:
it fits the model below ``search_max_error``, every other cluster fits at least ``search_margin`` worse,
and the same cluster (within ``_HOLD`` m) wins in ``search_frames`` frames in a row. A robot-sized box
standing beside a robot of the same size is never adopted while both stand: neither is clearly better.

Several robots of one model (a fleet) are looked for together: while ``k`` of them have no track, the
largest set of at most ``k`` clusters that fit the model below ``search_max_error`` and that every other
cluster fits at least ``search_margin`` worse are all winners, each held by the robot whose running
candidate it continues (three identical Turtlebots standing in view are each found; with ``k`` robot-sized
objects for ``k`` missing robots the search cannot tell a box from a robot either, as for one robot).

Clusters of fewer than ``sparse_points`` voxels are left out (a lone voxel's clamped box is a cube, which
matches any cube-like robot), and so is any cluster lying in a box that another robot's track holds.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from rptrack.config import TrackingConfig
from rptrack.tracking.partial import PartViews
from rptrack.tracking.tracks import shape_error
from rptrack.types import Cluster, RobotModel

__all__ = ["ShapeSearch"]

_HOLD = 0.1  # m: how far the winning cluster's centre may move between frames and still count as the same


@dataclass
class _Candidate:
    center: np.ndarray
    frames: int
    stamp: float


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
                    self._candidates.pop(model.name, None)  # nothing like it, or ambiguous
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
