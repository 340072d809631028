"""Solid primitives that a simulated ray can hit, each intersected with many rays at once.

A simulated ToF frame is one ray per pixel cast against a handful of primitives, so every primitive answers
for all rays in a few numpy operations: ``intersect(origins, dirs)`` returns the distance along each ray to
the first surface it meets (``inf`` when it misses). Directions are unit vectors, so that distance is the
range a ToF sensor measures. A ray starting inside a solid meets its inside face; that keeps the maths
total and lets a camera sit anywhere without special cases.

Yawed boxes and the robots are all the lab needs: floors, walls and furniture are boxes, a Turtlebot is a
vertical cylinder with caps.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

# Hits closer than this are ignored, so a ray starting on a surface does not hit it again.
EPS = 1e-9
# Relative slack on edge tests, so a ray through an edge or rim is not lost to rounding on both faces.
EDGE_TOL = 1e-9


def _rot_z(yaw: float) -> np.ndarray:
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _as_rays(origins, dirs) -> tuple[np.ndarray, np.ndarray]:
    o = np.asarray(origins, dtype=np.float64)
    d = np.asarray(dirs, dtype=np.float64)
    if d.ndim == 1:
        d = d[None, :]
    if d.shape[-1] != 3 or o.shape[-1] != 3:
        raise ValueError(f"rays need 3-vectors, got origins {o.shape} and dirs {d.shape}")
    return o, d


class Shape:
    """A solid; subclasses implement :meth:`intersect` for many rays at once."""

    name: str = ""

    def intersect(self, origins, dirs) -> np.ndarray:
        """Distance along each ray to its first hit, ``inf`` where the ray misses.

        ``origins`` is (3,) (one sensor centre, broadcast) or (N,3); ``dirs`` is (N,3), unit length.
        """
        raise NotImplementedError

    def bounding_sphere(self) -> tuple[np.ndarray, float] | None:
        """(centre, radius) enclosing the solid, or None when unbounded; lets a camera skip the rays that
        cannot hit a small object (a robot covers a few hundred of 100k pixels)."""
        return None


@dataclass(frozen=True, eq=False)
class Plane(Shape):
    """An infinite, two-sided plane through ``point`` with ``normal``; a floor that never ends."""

    point: tuple[float, float, float] = (0.0, 0.0, 0.0)
    normal: tuple[float, float, float] = (0.0, 0.0, 1.0)
    name: str = "plane"

    def intersect(self, origins, dirs) -> np.ndarray:
        o, d = _as_rays(origins, dirs)
        n = np.asarray(self.normal, dtype=np.float64)
        n = n / np.linalg.norm(n)
        denom = d @ n
        num = (np.asarray(self.point, dtype=np.float64) - o) @ n
        with np.errstate(divide="ignore", invalid="ignore"):
            t = num / denom
        return np.where(np.isfinite(t) & (t > EPS), t, np.inf)


@dataclass(frozen=True, eq=False)
class Box(Shape):
    """A box of extents ``size`` (along its yaw direction, across it, vertical) about ``center``.

    Rays are rotated into the box frame and cut with the slab method: the ray is inside the box between
    its entry into the last slab and its exit from the first one.
    """

    center: tuple[float, float, float] = (0.0, 0.0, 0.0)
    size: tuple[float, float, float] = (1.0, 1.0, 1.0)
    yaw: float = 0.0
    name: str = "box"

    def __post_init__(self):
        if any(not (np.isfinite(s) and s >= 0) for s in self.size):
            raise ValueError(f"box {self.name!r}: sizes must be finite and non-negative, got {self.size}")

    @classmethod
    def from_bounds(cls, lo, hi, name: str = "box") -> Box:
        """An axis-aligned box from its lowest and highest corners."""
        lo = np.asarray(lo, dtype=np.float64)
        hi = np.asarray(hi, dtype=np.float64)
        if np.any(hi < lo):
            raise ValueError(f"box {name!r}: upper corner {hi} below lower corner {lo}")
        return cls(tuple((lo + hi) / 2), tuple(hi - lo), 0.0, name)

    def bounding_sphere(self) -> tuple[np.ndarray, float]:
        return np.asarray(self.center, dtype=np.float64), float(np.linalg.norm(self.size) / 2)

    @property
    def rotation(self) -> np.ndarray:
        """World-from-box rotation (a yaw about z)."""
        return _rot_z(self.yaw)

    def corners(self) -> np.ndarray:
        """The 8 corners in the world frame, (8,3)."""
        half = np.asarray(self.size) / 2
        signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], dtype=float)
        return (signs * half) @ self.rotation.T + np.asarray(self.center)

    def intersect(self, origins, dirs) -> np.ndarray:
        o, d = _as_rays(origins, dirs)
        o_local = o - np.asarray(self.center, dtype=np.float64)
        if self.yaw != 0.0:
            r = self.rotation  # world-from-box; row vectors map as v_box = v_world @ R
            o_local = o_local @ r
            d = d @ r
        half = np.asarray(self.size, dtype=np.float64) / 2
        t_near = t_far = None
        with np.errstate(divide="ignore", invalid="ignore"):
            for axis in range(3):
                inv = 1.0 / d[..., axis]
                t1 = (-half[axis] - o_local[..., axis]) * inv
                t2 = (half[axis] - o_local[..., axis]) * inv
                # A ray parallel to a slab gives +-inf (inside or outside it) or nan (exactly on its face);
                # fmin and fmax skip the nan, treating a ray grazing a face as inside that slab.
                lo, hi = np.fmin(t1, t2), np.fmax(t1, t2)
                t_near = lo if t_near is None else np.fmax(t_near, lo)
                t_far = hi if t_far is None else np.fmin(t_far, hi)
            hit = (t_near <= t_far + EDGE_TOL * np.abs(t_far)) & (t_far > EPS)
        t = np.where(t_near > EPS, t_near, t_far)
        return np.where(hit & np.isfinite(t), t, np.inf)


@dataclass(frozen=True, eq=False)
class Cylinder(Shape):
    """A vertical cylinder with flat caps, ``height`` tall, centred on ``center`` (its middle, not its base).

    The side is a quadratic in the ray parameter (the ray's distance from the axis in xy), the caps are
    two planes; the nearest valid candidate wins.
    """

    center: tuple[float, float, float] = (0.0, 0.0, 0.0)
    radius: float = 0.5
    height: float = 1.0
    name: str = "cylinder"

    def __post_init__(self):
        if not (self.radius > 0 and self.height >= 0):
            raise ValueError(f"cylinder {self.name!r}: need radius > 0 and height >= 0")

    def bounding_sphere(self) -> tuple[np.ndarray, float]:
        return np.asarray(self.center, dtype=np.float64), float(np.hypot(self.radius, self.height / 2))

    def intersect(self, origins, dirs) -> np.ndarray:
        o, d = _as_rays(origins, dirs)
        o_local = o - np.asarray(self.center, dtype=np.float64)
        ox, oy, oz = o_local[..., 0], o_local[..., 1], o_local[..., 2]
        dx, dy, dz = d[..., 0], d[..., 1], d[..., 2]
        h = self.height / 2
        r2 = self.radius * self.radius
        h_tol = h + EDGE_TOL * max(h, self.radius)
        r2_tol = r2 * (1 + 2 * EDGE_TOL)

        a = dx * dx + dy * dy
        b = ox * dx + oy * dy  # half of the usual b
        c = ox * ox + oy * oy - r2
        disc = b * b - a * c
        best = np.full(np.broadcast_shapes(a.shape, c.shape), np.inf)
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            root = np.sqrt(np.maximum(disc, 0.0))
            for sign in (-1.0, 1.0):
                t = (-b + sign * root) / a
                z = oz + t * dz
                ok = (disc >= 0) & (a > 0) & (t > EPS) & (np.abs(z) <= h_tol)
                best = np.where(ok & (t < best), t, best)
            for cap in (-h, h):
                t = (cap - oz) / dz
                x = ox + t * dx
                y = oy + t * dy
                ok = np.isfinite(t) & (t > EPS) & (x * x + y * y <= r2_tol)
                best = np.where(ok & (t < best), t, best)
        return best


def nearest_hits(shapes, origins, dirs) -> tuple[np.ndarray, np.ndarray]:
    """Ray casting with occlusion: for each ray the nearest hit over ``shapes`` and which shape it was.

    Returns ``(dist, ids)``: ``dist`` (N,) with ``inf`` for no hit, ``ids`` (N,) int32 indices into
    ``shapes`` with -1 for no hit.
    """
    o, d = _as_rays(origins, dirs)
    n = d.shape[0]
    dist = np.full(n, np.inf)
    ids = np.full(n, -1, dtype=np.int32)
    for i, shape in enumerate(shapes):
        t = shape.intersect(o, d)
        closer = t < dist
        dist = np.where(closer, t, dist)
        ids[closer] = i
    return dist, ids
