"""A floor-aligned frame for a sensor with no known pose: z up, origin on the floor below the sensor.

The floor is found in the sensor's own cloud: the few largest planes are fitted one after another
(RANSAC, native core), each oriented so that the sensor lies on its positive side, and the floor is the
one whose normal points most nearly "up" by the sensor's convention (z for REP-103 body frames, -y for
camera optical frames), among planes holding a fair share of the points. Walls are perpendicular to up
and the ceiling faces down, so neither wins even for a tilted camera.
"""

from __future__ import annotations

import numpy as np

from rptrack import _core

_VOXEL = 0.05
_PLANES = 4
_MIN_SHARE = 0.2  # of the largest plane's inliers
_ON_PLANE = 0.1  # m: an origin this close to a plane is taken to lie on it


def prior_up(frame_id: str) -> np.ndarray:
    """The up direction a sensor frame usually has: -y for optical frames (z forward, y down), else z."""
    return np.array([0.0, -1.0, 0.0]) if "optical" in frame_id.lower() else np.array([0.0, 0.0, 1.0])


def prior_forward(frame_id: str) -> np.ndarray:
    return np.array([0.0, 0.0, 1.0]) if "optical" in frame_id.lower() else np.array([1.0, 0.0, 0.0])


def find_floor(points: np.ndarray, frame_id: str = "", distance: float = 0.05, seed: int = 0):
    """(normal, offset, inliers) of the floor in sensor coordinates, normal toward the sensor; or None."""
    pts = _core.voxel_downsample(np.ascontiguousarray(points, np.float32), _VOXEL)
    up = prior_up(frame_id)
    planes = []
    rest = pts
    for k in range(_PLANES):
        if len(rest) < 50:
            break
        fit = _core.fit_plane_ransac(rest, distance, 300, seed + k)
        if fit is None:
            break
        n, d, count = np.asarray(fit[0]), float(fit[1]), int(fit[2])
        # Put the sensor (the origin) on the positive side; a cloud already in a floor frame has its
        # origin on the floor, and then the prior up decides.
        if d < -_ON_PLANE or (abs(d) <= _ON_PLANE and n @ up < 0):
            n, d = -n, -d
        planes.append((n, d, count))
        rest = np.ascontiguousarray(rest[np.abs(rest.astype(np.float64) @ n + d) > distance])
    if not planes:
        return None
    biggest = max(c for _, _, c in planes)
    # A floor (like a wall or the ceiling of a room) has next to nothing behind it.
    behind = [np.mean(pts.astype(np.float64) @ n + d < -3 * distance) for n, d, _ in planes]
    candidates = [p for p, b in zip(planes, behind, strict=True) if p[2] >= _MIN_SHARE * biggest and b < 0.05]
    if not candidates:
        return None
    return max(candidates, key=lambda p: p[0] @ up)


def floor_alignment(points: np.ndarray, frame_id: str = "") -> np.ndarray | None:
    """floor_T_sensor: z along the floor normal, origin on the floor below the sensor, x along the
    sensor's forward direction projected on the floor. None when no floor is found."""
    found = find_floor(points, frame_id)
    if found is None:
        return None
    n, d, _ = found
    d = max(d, 0.0)
    z = n / np.linalg.norm(n)
    fwd = prior_forward(frame_id)
    x = fwd - (fwd @ z) * z
    if np.linalg.norm(x) < 1e-3:  # looking straight down: use the sensor's "up" projected instead
        alt = prior_up(frame_id)
        x = alt - (alt @ z) * z
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    sensor_t_floor = np.eye(4)
    sensor_t_floor[:3, :3] = np.stack([x, y, z], axis=1)
    sensor_t_floor[:3, 3] = -d * z  # the foot of the sensor origin on the plane n.p + d = 0
    return np.linalg.inv(sensor_t_floor)
