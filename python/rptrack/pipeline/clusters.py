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

    def process(self, points: np.ndarray, fg_mask: np.ndarray, stamp: float) -> list[Cluster]:
        cfg = self.config
        vox, is_fg = _core.voxel_downsample_labeled(points, fg_mask, cfg.voxel)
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
