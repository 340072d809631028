"""Cluster detection (paper 3.4): foreground-seeded region growing and yaw-only boxes."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rptrack import _core
from rptrack.config import ClusterConfig
from rptrack.types import Cluster


@dataclass
class ClusterFrame:
    """What the detector saw, kept for viewers and debugging."""

    points: np.ndarray  # voxelised no-ground cloud
    is_fg: np.ndarray  # per voxel
    labels: np.ndarray  # cluster index per voxel, -1 none
    valid: np.ndarray  # per cluster


class ClusterDetection:
    """Voxelises the no-ground cloud with its foreground flags, grows clusters from the foreground voxels
    over all voxels, and boxes the valid ones.

    Validity follows ``config.validity``: the reference's early stop (``paper``) or the share of the whole
    connected component (``default``), which does not depend on where the component was seeded.
    """

    def __init__(self, config: ClusterConfig):
        self.config = config
        self.last: ClusterFrame | None = None

    def process(self, points: np.ndarray, fg_mask: np.ndarray, stamp: float,
                voxels: tuple[np.ndarray, np.ndarray] | None = None) -> list[Cluster]:
        """The frame's valid clusters, boxed; :attr:`last` becomes its voxels and labels. ``voxels``: the
        voxels of ``points`` at ``config.voxel`` and their foreground flags where already made (the background
        model matched them), instead of voxelising ``points`` with ``fg_mask`` here."""
        cfg = self.config
        if voxels is None:
            vox, is_fg = _core.voxel_downsample_labeled(points, fg_mask, cfg.voxel)
        else:
            vox, is_fg = voxels
        labels, valid, _n_fg, n_total = _core.grow_clusters(vox, is_fg, cfg.radius, cfg.min_fg_share,
                                                            validity=cfg.validity)
        self.last = ClusterFrame(vox, is_fg, labels, valid)
        if not valid.any():
            return []
        # Box only the valid clusters: relabel the others to -1.
        keep = np.flatnonzero(valid)
        remap = np.full(len(valid), -1, dtype=np.int32)
        remap[keep] = np.arange(len(keep), dtype=np.int32)
        sel = np.where(labels >= 0, remap[np.maximum(labels, 0)], -1).astype(np.int32)
        centers, dims, yaw, centroids, counts = _core.cluster_boxes(vox, sel, len(keep), cfg.box_method)
        return [
            Cluster(center=centers[i].astype(np.float64), dims=dims[i].astype(np.float64), yaw=float(yaw[i]),
                    n_points=int(counts[i]), centroid=centroids[i].astype(np.float64), stamp=stamp)
            for i in range(len(keep))
        ]


def model_part(points: np.ndarray, box: Cluster, top: float, gap: float, radius: float, method: str,
               stamp: float) -> Cluster | None:
    """The part of a robot inside its model's box ``box`` (where its track predicts it), apart from what stands
    beside it: the cloud's points in the box below ``top`` (the model's top), less those within ``gap``
    (horizontally) of a point that rises above it (up to ``radius`` higher: a chair, a table leg the robot passes
    within the region-growing radius, which merge with it into one cluster), grown with ``radius`` from the
    point nearest the box centre. None when nothing is left, or when less than half of the points below ``top``
    are left (what rises above is then the robot itself: a drone taking off, its prediction lagging); the
    cluster keeps its points (for the model fit).
    """
    c = np.asarray(box.center, np.float64)
    d = np.asarray(box.dims, np.float64)
    lo = c[2] - 0.5 * d[2]
    if not (np.isfinite(top) and top > lo):
        raise ValueError(f"the model's top ({top!r}) must lie above the bottom of its box ({lo!r})")
    span = top + radius - lo
    crop = _core.grow_near(points, np.array([c[0], c[1], lo + 0.5 * span], np.float32),
                           np.array([d[0], d[1], span], np.float32), float(box.yaw), 0.0, float(max(d) + span),
                           with_points=True)
    if crop is None:
        return None
    pts = np.asarray(crop[4], np.float32)
    low, high = pts[pts[:, 2] <= top], pts[pts[:, 2] > top]
    if len(high) and len(low):
        near = (low[:, None, :2] - high[None, :, :2]) ** 2  # (low, high): a few hundred each
        kept = low[near.sum(axis=2).min(axis=1) > gap * gap]
        if 2 * len(kept) < len(low):
            return None  # most of it stands under what rises above: the robot itself rose (a drone taking off)
        low = kept
    if not len(low):
        return None
    res = _core.grow_near(np.ascontiguousarray(low), c.astype(np.float32), d.astype(np.float32), float(box.yaw),
                          0.0, radius, method=method, with_points=True)
    if res is None:
        return None
    center, dims, yaw, n, part = res
    return Cluster(center=np.asarray(center, np.float64), dims=np.asarray(dims, np.float64), yaw=float(yaw),
                   n_points=int(n), stamp=stamp, points=part)
