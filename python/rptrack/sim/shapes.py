"""Solid primitives that a simulated ray can hit, each intersected with many rays at once.

A simulated ToF frame is one ray per pixel cast against a handful of primitives, so every primitive answers
for all rays in a few numpy operations: ``intersect(origins, dirs)`` returns the distance along each ray to
the first surface it meets (``inf`` when it misses). Directions are unit vectors, so that distance is the
range a ToF sensor measures. A ray starting inside a solid meets its inside face; that keeps the maths
total and lets a camera sit anywhere without special cases.

Yawed boxes and cylinders are all the lab needs: floors, walls and furniture are boxes, a Turtlebot is a
vertical cylinder with caps. Spheres, vertical frusta, capsules (limbs at any angle) and compounds (one
object made of parts) build the humanoid, the quadrotors, a walking person and a chair
(:mod:`rptrack.sim.primitives`); :mod:`rptrack.sim.raycasting` casts rays against a list of shapes.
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


def _dot3(a, b):
    """Dot products over the last axis, summed left to right without fused multiply-adds, so that the native
    ray caster (``rust/raycast.rs``) reproduces them bit for bit (BLAS products differ in the last bit)."""
    return a[..., 0] * b[..., 0] + a[..., 1] * b[..., 1] + a[..., 2] * b[..., 2]


def _yaw_inverse(v, c: float, s: float) -> np.ndarray:
    """World vectors ``v`` (..., 3) in the frame of a body yawed by the angle with cosine ``c``, sine ``s``."""
    return np.stack([v[..., 0] * c + v[..., 1] * s, -v[..., 0] * s + v[..., 1] * c, v[..., 2]], axis=-1)


def _place_point(p, x: float, y: float, z: float, yaw: float) -> tuple[float, float, float]:
    c, s = np.cos(yaw), np.sin(yaw)
    px, py, pz = (float(v) for v in p)
    return (float(c * px - s * py + x), float(s * px + c * py + y), float(pz + z))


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

    def raycast_rows(self) -> list[tuple[int, tuple[float, ...]]] | None:
        """This solid as rows for the native ray caster: ``(kind code, 8 parameters)`` per primitive (see
        ``rust/raycast_bindings.rs``), or None when it has no native form (then NumPy casts it)."""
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
        n = n / np.sqrt(_dot3(n, n))
        denom = _dot3(d, n)
        num = _dot3(np.asarray(self.point, dtype=np.float64) - o, n)
        with np.errstate(divide="ignore", invalid="ignore"):
            t = num / denom
        return np.where(np.isfinite(t) & (t > EPS), t, np.inf)

    def placed(self, x: float = 0.0, y: float = 0.0, z: float = 0.0, yaw: float = 0.0) -> Plane:
        return Plane(_place_point(self.point, x, y, z, yaw), _place_point(self.normal, 0.0, 0.0, 0.0, yaw), self.name)

    def raycast_rows(self):
        return _rows(self, Plane, 0, (*self.point, *self.normal, 0.0, 0.0))

    def contains(self, points) -> np.ndarray:
        """The half-space behind the plane (against its normal)."""
        p = np.asarray(points, dtype=np.float64) - np.asarray(self.point)
        return p @ np.asarray(self.normal, dtype=np.float64) <= 0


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
            o_local = _yaw_inverse(o_local, r[0, 0], r[1, 0])
            d = _yaw_inverse(d, r[0, 0], r[1, 0])
        half = np.asarray(self.size, dtype=np.float64) / 2
        t_near = t_far = None
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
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

    def placed(self, x: float = 0.0, y: float = 0.0, z: float = 0.0, yaw: float = 0.0) -> Box:
        """This box yawed by ``yaw`` about the z axis through the origin, then moved by (x, y, z)."""
        return Box(_place_point(self.center, x, y, z, yaw), self.size, float(self.yaw + yaw), self.name)

    def raycast_rows(self):
        r = self.rotation  # the very cosine and sine that intersect uses
        return _rows(self, Box, 1, (*self.center, *self.size, r[0, 0], r[1, 0]) if self.yaw != 0.0
                     else (*self.center, *self.size, 1.0, 0.0))

    def aabb(self) -> tuple[np.ndarray, np.ndarray]:
        """World-axis bounds (lowest, highest corner)."""
        c = self.corners()
        return c.min(axis=0), c.max(axis=0)

    def contains(self, points) -> np.ndarray:
        local = (np.asarray(points, dtype=np.float64) - np.asarray(self.center)) @ self.rotation
        return np.all(np.abs(local) <= np.asarray(self.size) / 2, axis=-1)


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

    def placed(self, x: float = 0.0, y: float = 0.0, z: float = 0.0, yaw: float = 0.0) -> Cylinder:
        """This cylinder moved as if yawed by ``yaw`` about the z axis through the origin, then by (x, y, z)."""
        return Cylinder(_place_point(self.center, x, y, z, yaw), self.radius, self.height, self.name)

    def raycast_rows(self):
        return _rows(self, Cylinder, 2, (*self.center, self.radius, self.height, 0.0, 0.0, 0.0))

    def aabb(self) -> tuple[np.ndarray, np.ndarray]:
        half = np.array([self.radius, self.radius, self.height / 2])
        c = np.asarray(self.center, dtype=np.float64)
        return c - half, c + half

    def contains(self, points) -> np.ndarray:
        p = np.asarray(points, dtype=np.float64) - np.asarray(self.center)
        return (np.hypot(p[..., 0], p[..., 1]) <= self.radius) & (np.abs(p[..., 2]) <= self.height / 2)


def _rows(shape, cls, kind: int, params) -> list[tuple[int, tuple[float, ...]]] | None:
    """One native row for ``shape``, unless it is a subclass of ``cls`` (which may intersect differently)."""
    if type(shape) is not cls:
        return None
    return [(kind, tuple(float(v) for v in params))]
