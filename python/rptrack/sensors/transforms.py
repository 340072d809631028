"""Rigid transforms as 4x4 matrices, and the TF tree of a recording's /tf_static."""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np

# scipy.spatial is imported where a function needs it: importing it costs about 0.7 s of start-up (its
# docstring processing included), and reading a recording's /tf_static needs only quaternion_matrix.


def make_transform(translation, quaternion_xyzw=None, rotation=None) -> np.ndarray:
    """4x4 matrix from a translation and a quaternion (x, y, z, w) or a 3x3 rotation."""
    t = np.eye(4)
    if rotation is not None:
        t[:3, :3] = np.asarray(rotation, np.float64)
    elif quaternion_xyzw is not None:
        q = np.asarray(quaternion_xyzw, np.float64)
        if not np.isfinite(q).all() or np.linalg.norm(q) < 1e-9:
            raise ValueError(f"quaternion {list(q)} is not a rotation")
        t[:3, :3] = quaternion_matrix(q / np.linalg.norm(q))
    t[:3, 3] = np.asarray(translation, np.float64)
    return t


def quaternion_matrix(q) -> np.ndarray:
    """The 3x3 rotation of a unit quaternion (x, y, z, w), as scipy's ``Rotation.from_quat(q).as_matrix()``."""
    x, y, z, w = (float(v) for v in q)
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])


def quaternion_of(transform: np.ndarray) -> np.ndarray:
    """(x, y, z, w) of a 4x4 matrix's rotation."""
    from scipy.spatial.transform import Rotation

    return Rotation.from_matrix(transform[:3, :3]).as_quat()


def apply(transform: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Transforms (N,3) points; float32 out, the arithmetic in float64 and rounded once at the end.

    A float32 rotation and translation would add their own rounding to every point's: a sensor 10 m from the
    common frame's origin would scatter its points by up to a few micrometres more than the storage needs.
    """
    if transform is None or np.array_equal(transform, np.eye(4)):
        return points
    transform = np.asarray(transform, dtype=np.float64)
    pts = np.asarray(points)
    if pts.dtype == np.float32 and pts.ndim == 2 and pts.shape[1] == 3:
        from rptrack import _core

        return _core.transform_points(pts, transform)  # the same float64 arithmetic, one pass in Rust
    pts = pts.astype(np.float64, copy=False)
    return np.ascontiguousarray(pts @ transform[:3, :3].T + transform[:3, 3], dtype=np.float32)


def rotation_angle_deg(transform: np.ndarray) -> float:
    from scipy.spatial.transform import Rotation

    return float(np.degrees(np.linalg.norm(Rotation.from_matrix(transform[:3, :3]).as_rotvec())))


class TfTree:
    """Static transforms (parent -> child) and the pose of every frame in its tree's root frame."""

    def __init__(self, transforms: Iterable[tuple[str, str, np.ndarray, np.ndarray]] = ()):
        self.parent: dict[str, tuple[str, np.ndarray]] = {}
        for parent, child, translation, quaternion in transforms:
            self.add(parent, child, make_transform(translation, quaternion))

    def add(self, parent: str, child: str, transform: np.ndarray):
        parent, child = parent.lstrip("/"), child.lstrip("/")
        self.parent[child] = (parent, transform)

    def __contains__(self, frame: str) -> bool:
        frame = frame.lstrip("/")
        return frame in self.parent or any(p == frame for p, _ in self.parent.values())

    def root_of(self, frame: str) -> str:
        frame = frame.lstrip("/")
        seen = set()
        while frame in self.parent:
            if frame in seen:
                raise ValueError(f"/tf_static has a cycle through frame {frame!r}")
            seen.add(frame)
            frame = self.parent[frame][0]
        return frame

    def to_root(self, frame: str) -> np.ndarray:
        """The pose of ``frame`` in its root frame (root_T_frame)."""
        frame = frame.lstrip("/")
        t = np.eye(4)
        seen = set()
        while frame in self.parent:
            if frame in seen:
                raise ValueError(f"/tf_static has a cycle through frame {frame!r}")
            seen.add(frame)
            parent, p_t_f = self.parent[frame]
            t = p_t_f @ t
            frame = parent
        return t
