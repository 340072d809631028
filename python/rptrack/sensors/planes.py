"""The dominant planes of one cloud in its sensor's frame: what the floor finder chooses among.

Planes are fitted one after another (RANSAC in the native core), each on the points the earlier ones left,
on a cloud voxelised to 5 cm so that near and far surfaces weigh by area rather than by point density.
Every plane is oriented so that the sensor (the origin) lies on its positive side: its offset is then the
sensor's distance from it and its normal points from the surface toward the sensor. Near-duplicates (the
thick noisy band of a floor fitted twice, a few centimetres apart) are merged, so that one surface is one
plane.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rptrack import _core

VOXEL = 0.05  # m
DISTANCE = 0.05  # m, RANSAC inlier distance
MAX_PLANES = 8
ITERATIONS = 400
SEARCH_POINTS = 40_000
MIN_POINTS = 50  # voxels: fewer left, no further plane is sought
_SAME_ANGLE = np.cos(np.radians(10.0))  # normals this close (and offsets within _SAME_OFFSET) are one plane
_SAME_OFFSET = 0.15  # m
BEHIND_MARGIN = 0.15  # m: points farther than this beyond a plane lie behind it


@dataclass(frozen=True)
class Plane:
    """``normal . p + offset = 0``, ``normal`` a unit vector toward the sensor's side, ``offset`` >= 0 the
    sensor's distance from the plane; ``inliers``: voxels within the RANSAC distance; ``behind``: the share
    of the cloud's voxels more than ``BEHIND_MARGIN`` beyond it (a solid surface hides what is behind it)."""

    normal: np.ndarray
    offset: float
    inliers: int
    behind: float

    def heights(self, points: np.ndarray) -> np.ndarray:
        """Signed distances of ``points`` from the plane, positive on the sensor's side."""
        return points.astype(np.float64) @ self.normal + self.offset


def voxelised(points: np.ndarray) -> np.ndarray:
    return _core.voxel_downsample(np.ascontiguousarray(points, np.float32), VOXEL)


def oriented(normal, offset) -> tuple[np.ndarray, float]:
    """The plane with the origin on its positive side (offset >= 0)."""
    n = np.asarray(normal, np.float64)
    n = n / np.linalg.norm(n)
    d = float(offset)
    return (-n, -d) if d < 0 else (n, d)


def fit_plane(points: np.ndarray, distance: float = DISTANCE, seed: int = 0) -> tuple[np.ndarray, float, int] | None:
    """One RANSAC plane of ``points`` (least-squares refined on its inliers), oriented toward the origin."""
    if len(points) < 3:
        return None
    fit = _core.fit_plane_ransac(np.ascontiguousarray(points, np.float32), distance, ITERATIONS, seed)
    if fit is None:
        return None
    n, d = oriented(fit[0], fit[1])
    return n, d, int(fit[2])


def refine_plane(points: np.ndarray, normal: np.ndarray, offset: float, distance: float = DISTANCE,
                 rounds: int = 3) -> tuple[np.ndarray, float, int]:
    """A plane refitted by least squares on the points near it, the band narrowing to three robust sigmas
    of the residuals (at least 1 cm): the RANSAC band (5 cm) also takes the foot of the walls and whatever
    stands on the floor, which tilts a small floor patch by a degree or two. Oriented as given."""
    pts = points.astype(np.float64)
    n, d = np.asarray(normal, np.float64), float(offset)
    band = distance
    for _ in range(rounds):
        h = pts @ n + d
        near = pts[np.abs(h) <= band]
        if len(near) < 3:
            break
        centre = near.mean(axis=0)
        _, _, vt = np.linalg.svd(near - centre, full_matrices=False)
        m = vt[2] if vt[2] @ n >= 0 else -vt[2]
        n, d = m, float(-(m @ centre))
        r = near @ n + d
        band = float(np.clip(3 * 1.4826 * np.median(np.abs(r - np.median(r))), 0.01, distance))
    return n, d, int(np.sum(np.abs(pts @ n + d) <= distance))


def dominant_planes(points: np.ndarray, max_planes: int = MAX_PLANES, seed: int = 0) -> list[Plane]:
    """Up to ``max_planes`` largest planes of a cloud (already voxelised: :func:`voxelised`), largest first.

    Clouds of more than ``SEARCH_POINTS`` voxels (an outdoor scan) are searched on an even subset of them:
    the planes that matter hold thousands of voxels either way.
    """
    pts = np.ascontiguousarray(points[:: max(1, len(points) // SEARCH_POINTS)], np.float32)
    pts64 = pts.astype(np.float64)
    rest = pts
    found: list[list] = []  # [normal, offset, inliers]
    for k in range(max_planes):
        if len(rest) < MIN_POINTS:
            break
        fit = fit_plane(rest, DISTANCE, seed + k)
        if fit is None or fit[2] < MIN_POINTS // 2:
            break
        n, d, count = fit
        same = next((f for f in found if f[0] @ n > _SAME_ANGLE and abs(f[1] - d) < _SAME_OFFSET), None)
        if same is not None:
            same[2] += count
        else:
            found.append([n, d, count])
        rest = np.ascontiguousarray(rest[np.abs(rest.astype(np.float64) @ n + d) > DISTANCE])
    planes = [Plane(n, d, c, float(np.mean(pts64 @ n + d < -BEHIND_MARGIN))) for n, d, c in found]
    return sorted(planes, key=lambda p: -p.inliers)
