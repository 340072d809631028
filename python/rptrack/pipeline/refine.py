"""Position refinement and re-finding a robot that faded into the background (paper 3.5)."""

from __future__ import annotations

import numpy as np

from rptrack import _core
from rptrack.config import RefineConfig, TrackingConfig
from rptrack.types import Cluster


def _cluster(result, stamp: float, method: str) -> Cluster | None:
    if result is None:
        return None
    center, dims, yaw, n, *points = result
    return Cluster(center=np.asarray(center, np.float64), dims=np.asarray(dims, np.float64), yaw=float(yaw),
                   n_points=int(n), stamp=stamp, points=points[0] if points else None)


def refine(points: np.ndarray, cluster: Cluster, config: RefineConfig, method: str) -> Cluster:
    """The cluster grown again on the full-resolution no-ground cloud from the point nearest its centre.

    The downsampled cluster misses edge points; regrowing at full resolution recovers them. Growing is
    confined to the downsampled box inflated by ``crop_margin`` so that it cannot run into a wall. With
    ``centring="fit"`` the regrown cluster keeps its points, for the model fit.
    """
    if not config.enabled:
        return cluster
    res = _core.grow_near(points, cluster.center.astype(np.float32), cluster.dims.astype(np.float32),
                          cluster.yaw, config.crop_margin, config.radius, method=method,
                          with_points=config.centring == "fit")
    out = _cluster(res, cluster.stamp, method)
    return out if out is not None else cluster


def refind(points: np.ndarray, last: Cluster, tracking: TrackingConfig, radius: float, method: str,
           stamp: float) -> Cluster | None:
    """Looks for a robot that got no foreground cluster (it stopped and faded into the background).

    Its last box, inflated by ``refind_margin``, is cut from the no-ground cloud and voxelised; the point
    nearest the last centre seeds a cluster if it is close enough (the reference compares the squared
    distance with ``refind_max_dist``).
    """
    res = _core.grow_near(points, last.center.astype(np.float32), last.dims.astype(np.float32), last.yaw,
                          tracking.refind_margin, radius, voxel=tracking.refind_voxel,
                          max_seed_dist=tracking.refind_max_dist,
                          squared_distance=tracking.refind_squared_distance, method=method)
    return _cluster(res, stamp, method)
