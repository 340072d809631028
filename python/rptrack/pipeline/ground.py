"""Ground removal (paper 3.2): a RANSAC plane fitted once to the low points, cut from every frame."""

from __future__ import annotations

import logging

import numpy as np

from rptrack import _core
from rptrack.config import GroundConfig

log = logging.getLogger(__name__)

_FLOOR_BIN = 0.02  # m, height histogram bin when the floor level has to be found
_FLOOR_WINDOW = 0.1  # m, band around the level whose spread measures the floor noise
_NOT_A_FLOOR = 0.5  # normal z below this (steeper than 60 degrees): a wall, not the floor of a z-up cloud
_FLOOR_SPAN = 100.0  # m: heights farther than this from the median are no room's (a driver's 1e30 placeholders)


def find_floor_height(points: np.ndarray) -> tuple[float, float] | None:
    """Height of the floor in a z-up cloud and the spread of its points: (level, robust sigma).

    See :func:`floor_level`, which this applies to the points' z.
    """
    return floor_level(points[:, 2])


def floor_level(heights: np.ndarray) -> tuple[float, float] | None:
    """The floor's level among heights measured along the up direction, and its spread: (level, sigma).

    Walls spread their points over all heights while the floor concentrates them in one band, so the floor
    is the lowest bin of the height histogram holding at least a fifth of the fullest bin's points (and 1%
    of all points); this skips a few noise points below the floor and does not depend on where the
    sensor's origin is. The spread (from the median absolute deviation around that level) tells how high
    floor noise reaches. The sensors' floor finder uses it along each candidate up direction too.

    Heights that are not finite or lie more than 100 m from the median are left out first: a few wild
    values (drivers write 1e30 for a missing return) would otherwise stretch the histogram over more bins
    than memory holds.
    """
    # Contiguous: NumPy's median and percentile of a strided column (a cloud's z) copy it element by
    # element first, six times slower (10 ms against 1.6 for a 135k-point frame).
    z = np.ascontiguousarray(heights)
    if len(z) < 30:
        return None
    with np.errstate(invalid="ignore", over="ignore"):
        sane = np.isfinite(z)
        if sane.all() and float(z.max()) - float(z.min()) <= _FLOOR_SPAN:
            pass  # every height within the span of the median, without taking it
        elif sane.all():
            mid = float(np.median(z))
            sane = np.abs(z - mid) <= _FLOOR_SPAN
        else:
            mid = float(np.median(z[sane])) if sane.any() else 0.0
            sane &= np.abs(np.where(sane, z, mid) - mid) <= _FLOOR_SPAN
    if not sane.all():
        z = z[sane]
        if len(z) < 30:
            return None
    lo, hi = np.percentile(z, [0.1, 99.9])
    if not hi > lo:
        return float(lo), 0.0
    edges = np.arange(lo, hi + _FLOOR_BIN, _FLOOR_BIN)
    counts, edges = np.histogram(z, bins=edges)
    need = max(0.2 * counts.max(), 0.01 * len(z))
    first = int(np.argmax(counts >= need))
    level = float(np.median(z[(z >= edges[first] - _FLOOR_BIN) & (z < edges[first + 1] + _FLOOR_BIN)]))
    for _ in range(2):
        band = z[np.abs(z - level) < _FLOOR_WINDOW]
        level = float(np.median(band))
    sigma = 1.4826 * float(np.median(np.abs(band - level)))
    return level, sigma


class GroundRemoval:
    """Fits the floor plane on the first usable frame and removes the floor from every frame.

    Floor candidates are the points below ``ground_height``; when it is not configured, the floor level is
    found from the first frame and the candidates are the points up to ``ransac_distance`` above it, or
    ``floor_sigmas`` floor-noise sigmas above it (at least 2 cm, at most ``ransac_distance``).

    A frame is usable when its plane is a floor at all: a plane steeper than 60 degrees (a frame of walls
    and furniture only, its floor out of view or occluded) is no ground to cut from every later frame, so
    it is passed over, with one warning, and the next frame is tried. A plane tilted less than that but
    more than ``min_normal_z`` allows is kept with a warning, as the reference does.
    """

    def __init__(self, config: GroundConfig):
        self.config = config
        self.plane: tuple[np.ndarray, float] | None = None
        self.ground_height: float | None = config.ground_height
        self.rejected = 0  # frames whose lowest plane was too steep to be the floor

    def fit(self, points: np.ndarray) -> bool:
        cfg = self.config
        height = self.ground_height
        if height is None:
            floor = find_floor_height(points)
            if floor is None:
                return False
            level, sigma = floor
            # High enough to take the floor's noise, low enough to leave the robot's lower part.
            if cfg.floor_sigmas is None:
                height = level + cfg.ransac_distance
            else:
                height = level + float(np.clip(cfg.floor_sigmas * sigma, 0.02, cfg.ransac_distance))
        low = np.ascontiguousarray(points[points[:, 2] < height])
        fit = _core.fit_plane_ransac(low, cfg.ransac_distance, cfg.ransac_iterations, cfg.seed)
        if fit is None:
            return False
        normal, offset, inliers = fit
        normal = np.asarray(normal)
        if abs(normal[2]) < _NOT_A_FLOOR:
            self.rejected += 1
            if self.rejected == 1:
                log.warning("no floor in the first frame (its lowest plane, normal %s, is steeper than 60 degrees); "
                            "the ground plane is fitted on the next frame that shows the floor", np.round(normal, 3))
            return False
        if normal[2] < cfg.min_normal_z:
            log.warning("ground plane normal %s is tilted (z %.3f < %.2f): is the cloud in a z-up frame?",
                        np.round(normal, 3), normal[2], cfg.min_normal_z)
        self.plane = (normal, float(offset))
        self.ground_height = float(height)
        log.debug("ground plane n=%s d=%.4f from %d of %d low points", normal, offset, inliers, len(low))
        return True

    def floor_z(self, x: float, y: float) -> float | None:
        """The floor's height under (x, y), or None without a fitted plane or where it is no floor (steeper
        than 60 degrees: the cloud is not z-up)."""
        if self.plane is None:
            return None
        normal, offset = self.plane
        if normal[2] < 0.5:
            return None
        return float(-(normal[0] * x + normal[1] * y + offset) / normal[2])

    def process(self, points: np.ndarray, times: np.ndarray | None = None):
        """The frame without its floor points (the frame unchanged until a plane could be fitted), and
        without isolated points when the outlier filter is on. With ``times`` (one per point), also the times
        of the points kept: ``(points, times)``."""
        if self.plane is None and not self.fit(points):
            return points if times is None else (points, times)
        normal, offset = self.plane
        if times is None:
            kept = _core.remove_ground(points, normal, offset, self.ground_height, self.config.removal_distance)
        else:
            keep = _core.ground_keep_mask(points, [float(v) for v in normal], float(offset), self.ground_height,
                                          self.config.removal_distance)
            kept, times = np.ascontiguousarray(points[keep]), times[keep]
        if self.config.outlier_radius:
            keep = _core.radius_outlier_mask(kept, self.config.outlier_radius, self.config.outlier_min_neighbors)
            kept = kept[keep]
            times = None if times is None else times[keep]
        return kept if times is None else (kept, times)
