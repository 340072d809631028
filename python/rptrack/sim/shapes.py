"""Solid primitives that a simulated ray can hit, each intersected with many rays at once.

A simulated ToF frame is one ray per pixel cast against a handful of primitives, so every primitive answers
for all rays in a few numpy operations: ``intersect(origins, dirs)`` returns the distance along each ray to
the first surface it meets (``inf`` when it misses). Directions are unit vectors, so that distance is the
range a ToF sensor measures. A ray starting inside a solid meets its inside face; that keeps the maths
total and lets a camera sit anywhere without special cases.

Yawed boxes and cylinders are all the lab needs: floors, walls and furniture are boxes, a Turtlebot is a
vertical cylinder with caps. Spheres, vertical frusta, capsules (limbs at any angle) and compounds (one
object made of parts) build the humanoid, the quadrotors, a walking person and a chair.
"""

from __future__ import annotations

import os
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


# The native caster, found on first use: None until then, False when the extension lacks it or the
# environment sets RPTRACK_NATIVE_RAYCAST=0 (then every cast runs in NumPy).
_NATIVE = None


def _native_raycast():
    global _NATIVE
    if _NATIVE is None:
        _NATIVE = False
        if os.environ.get("RPTRACK_NATIVE_RAYCAST", "1") != "0":
            try:
                from rptrack import _core

                _NATIVE = getattr(_core, "raycast_nearest", False)
            except ImportError:
                pass
    return _NATIVE


def encode_shapes(shapes) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """``shapes`` as the native caster's ``(params (K,8) float64, kinds (K,) int32, ids (K,) int32)``, the
    parts of a compound sharing its index as id; None when some shape has no native form."""
    params, kinds, ids = [], [], []
    for i, shape in enumerate(shapes):
        rows = shape.raycast_rows()
        if rows is None:
            return None
        for kind, row in rows:
            kinds.append(kind)
            params.append(row)
            ids.append(i)
    return (np.asarray(params, dtype=np.float64).reshape(-1, 8), np.asarray(kinds, dtype=np.int32),
            np.asarray(ids, dtype=np.int32))


def nearest_hits(shapes, origins, dirs, backend: str = "auto") -> tuple[np.ndarray, np.ndarray]:
    """Ray casting with occlusion: for each ray the nearest hit over ``shapes`` and which shape it was.

    Returns ``(dist, ids)``: ``dist`` (N,) with ``inf`` for no hit, ``ids`` (N,) int32 indices into
    ``shapes`` with -1 for no hit. ``backend`` "auto" casts in the native core when every shape has a
    native form (:meth:`Shape.raycast_rows`) and in NumPy otherwise; "numpy" always uses NumPy, "rust"
    raises when the native path cannot be taken. Both give the same distances (float64, same formulas).
    """
    if backend not in ("auto", "numpy", "rust"):
        raise ValueError(f"backend must be 'auto', 'numpy' or 'rust', got {backend!r}")
    shapes = list(shapes)
    o, d = _as_rays(origins, dirs)
    if backend != "numpy":
        hits = native_nearest_hits(shapes, o, d)
        if hits is not None:
            return hits
        if backend == "rust":
            raise ValueError("the native ray caster cannot take these shapes or rays (or is not built)")
    return _nearest_hits_numpy(shapes, o, d)


def native_nearest_hits(shapes, origins, dirs) -> tuple[np.ndarray, np.ndarray] | None:
    """:func:`nearest_hits` in the native core, or None when it cannot be used (a shape without native
    form, rays of another layout, or an extension built without the caster): then cast in NumPy."""
    native = _native_raycast()
    if not native:
        return None
    o, d = _as_rays(origins, dirs)
    if d.ndim != 2 or not (o.ndim == 1 or o.shape in (d.shape, (1, 3))):
        return None
    encoded = encode_shapes(shapes)
    if encoded is None:
        return None
    return native(np.ascontiguousarray(o.reshape(-1, 3)), np.ascontiguousarray(d), *encoded)


def _nearest_hits_numpy(shapes, o: np.ndarray, d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    n = d.shape[0]
    dist = np.full(n, np.inf)
    ids = np.full(n, -1, dtype=np.int32)
    for i, shape in enumerate(shapes):
        t = shape.intersect(o, d)
        closer = t < dist
        dist = np.where(closer, t, dist)
        ids[closer] = i
    return dist, ids


# --- primitives for robots and people --------------------------------------------------------------------
#
# Robots, people and chairs are built from primitives in their own body frame and posed per stamp:
# ``placed`` applies a yaw about z, then a translation. ``aabb`` gives world-axis bounds (a robot's
# geometric centre is the centre of its parts' bounds) and ``contains`` an inside test (used to check that
# hits lie on the surface of a union). Spheres, frusta and capsules are exact for rays from outside.


def _ball_hits(o: np.ndarray, d: np.ndarray, center: np.ndarray, radius: float) -> np.ndarray:
    """Distance to the first hit of each ray with a ball (``inf``: none)."""
    oc = o - center
    b = _dot3(d, oc)
    c = _dot3(oc, oc) - radius * radius
    disc = b * b - c
    root = np.sqrt(np.maximum(disc, 0.0))
    t_near, t_far = -b - root, -b + root
    t = np.where(t_near > EPS, t_near, t_far)
    return np.where((disc >= 0) & (t > EPS), t, np.inf)


@dataclass(frozen=True, eq=False)
class Sphere(Shape):
    """A ball of ``radius`` about ``center``: a head, a GPS puck."""

    center: tuple[float, float, float] = (0.0, 0.0, 0.0)
    radius: float = 0.5
    name: str = "sphere"

    def __post_init__(self):
        if not self.radius > 0:
            raise ValueError(f"sphere {self.name!r}: need radius > 0")

    def bounding_sphere(self) -> tuple[np.ndarray, float]:
        return np.asarray(self.center, dtype=np.float64), float(self.radius)

    def intersect(self, origins, dirs) -> np.ndarray:
        o, d = _as_rays(origins, dirs)
        return _ball_hits(o, d, np.asarray(self.center, dtype=np.float64), float(self.radius))

    def placed(self, x: float = 0.0, y: float = 0.0, z: float = 0.0, yaw: float = 0.0) -> Sphere:
        return Sphere(_place_point(self.center, x, y, z, yaw), self.radius, self.name)

    def raycast_rows(self):
        return _rows(self, Sphere, 3, (*self.center, self.radius, 0.0, 0.0, 0.0, 0.0))

    def aabb(self) -> tuple[np.ndarray, np.ndarray]:
        c = np.asarray(self.center, dtype=np.float64)
        return c - self.radius, c + self.radius

    def contains(self, points) -> np.ndarray:
        p = np.asarray(points, dtype=np.float64) - np.asarray(self.center)
        return np.linalg.norm(p, axis=-1) <= self.radius


@dataclass(frozen=True, eq=False)
class Frustum(Shape):
    """A vertical truncated cone with flat caps: radius ``r_bottom`` at its base and ``r_top`` at its top,
    ``height`` tall, centred on ``center`` (its middle). ``r_top = 0`` is a cone.

    The side is where the ray's distance from the axis equals the radius at the ray's height, a quadratic
    in the ray parameter as for a cylinder; the caps are discs.
    """

    center: tuple[float, float, float] = (0.0, 0.0, 0.0)
    r_bottom: float = 0.5
    r_top: float = 0.25
    height: float = 1.0
    name: str = "frustum"

    def __post_init__(self):
        if not (self.r_bottom >= 0 and self.r_top >= 0 and max(self.r_bottom, self.r_top) > 0 and self.height > 0):
            raise ValueError(f"frustum {self.name!r}: need non-negative radii (one positive) and height > 0")

    def bounding_sphere(self) -> tuple[np.ndarray, float]:
        return np.asarray(self.center, dtype=np.float64), float(np.hypot(max(self.r_bottom, self.r_top),
                                                                         self.height / 2))

    def radius_at(self, z_local) -> np.ndarray:
        """Radius at height ``z_local`` above the centre (linear from bottom to top)."""
        return self.r_bottom + (self.r_top - self.r_bottom) * (np.asarray(z_local) / self.height + 0.5)

    def intersect(self, origins, dirs) -> np.ndarray:
        o, d = _as_rays(origins, dirs)
        o_local = o - np.asarray(self.center, dtype=np.float64)
        ox, oy, oz = o_local[..., 0], o_local[..., 1], o_local[..., 2]
        dx, dy, dz = d[..., 0], d[..., 1], d[..., 2]
        h = self.height / 2
        k = (self.r_top - self.r_bottom) / self.height
        q = self.r_bottom + k * (oz + h)  # cone radius at the origin's height
        s = k * dz
        a = dx * dx + dy * dy - s * s
        b = ox * dx + oy * dy - q * s  # half of the usual b
        c = ox * ox + oy * oy - q * q
        disc = b * b - a * c
        h_tol = h + EDGE_TOL * max(h, self.r_bottom, self.r_top)
        best = np.full(np.broadcast_shapes(a.shape, c.shape), np.inf)
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            root = np.sqrt(np.maximum(disc, 0.0))
            linear = np.abs(a) < 1e-12
            cands = [(-b - root) / a, (-b + root) / a, np.where(linear, -c / (2 * b), np.nan)]
            for i, t in enumerate(cands):
                z = oz + t * dz
                ok = np.isfinite(t) & (t > EPS) & (np.abs(z) <= h_tol) & (q + s * t >= -EDGE_TOL)
                ok &= linear if i == 2 else (~linear & (disc >= 0))
                best = np.where(ok & (t < best), t, best)
            for cap, r in ((-h, self.r_bottom), (h, self.r_top)):
                if r <= 0:
                    continue
                t = (cap - oz) / dz
                x = ox + t * dx
                y = oy + t * dy
                ok = np.isfinite(t) & (t > EPS) & (x * x + y * y <= r * r * (1 + 2 * EDGE_TOL))
                best = np.where(ok & (t < best), t, best)
        return best

    def placed(self, x: float = 0.0, y: float = 0.0, z: float = 0.0, yaw: float = 0.0) -> Frustum:
        return Frustum(_place_point(self.center, x, y, z, yaw), self.r_bottom, self.r_top, self.height, self.name)

    def raycast_rows(self):
        return _rows(self, Frustum, 4, (*self.center, self.r_bottom, self.r_top, self.height, 0.0, 0.0))

    def aabb(self) -> tuple[np.ndarray, np.ndarray]:
        r = max(self.r_bottom, self.r_top)
        half = np.array([r, r, self.height / 2])
        c = np.asarray(self.center, dtype=np.float64)
        return c - half, c + half

    def contains(self, points) -> np.ndarray:
        p = np.asarray(points, dtype=np.float64) - np.asarray(self.center)
        inside_z = np.abs(p[..., 2]) <= self.height / 2
        return inside_z & (np.hypot(p[..., 0], p[..., 1]) <= self.radius_at(p[..., 2]))


@dataclass(frozen=True, eq=False)
class Capsule(Shape):
    """A segment from ``p0`` to ``p1`` swept by a ball of ``radius``, in any direction: limbs, struts.

    Candidates are the side's two roots (kept where they fall between the ends) and both roots of the two
    end balls; for a ray from outside the nearest of them is its entry into the capsule.
    """

    p0: tuple[float, float, float] = (0.0, 0.0, 0.0)
    p1: tuple[float, float, float] = (0.0, 0.0, 1.0)
    radius: float = 0.1
    name: str = "capsule"

    def __post_init__(self):
        if not self.radius > 0:
            raise ValueError(f"capsule {self.name!r}: need radius > 0")

    def bounding_sphere(self) -> tuple[np.ndarray, float]:
        a, b = np.asarray(self.p0, dtype=np.float64), np.asarray(self.p1, dtype=np.float64)
        return (a + b) / 2, float(np.linalg.norm(b - a) / 2 + self.radius)

    def intersect(self, origins, dirs) -> np.ndarray:
        o, d = _as_rays(origins, dirs)
        pa, pb = np.asarray(self.p0, dtype=np.float64), np.asarray(self.p1, dtype=np.float64)
        ba = pb - pa
        baba = float(_dot3(ba, ba))
        r2 = self.radius * self.radius
        best = np.minimum(_ball_hits(o, d, pa, self.radius), _ball_hits(o, d, pb, self.radius))
        if baba <= 0:
            return best
        oa = o - pa
        bard = _dot3(d, ba)
        baoa = _dot3(oa, ba)
        rdoa = _dot3(d, oa)
        oaoa = _dot3(oa, oa)
        a = baba - bard * bard
        b = baba * rdoa - baoa * bard
        c = baba * oaoa - baoa * baoa - r2 * baba
        disc = b * b - a * c
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            root = np.sqrt(np.maximum(disc, 0.0))
            for sign in (-1.0, 1.0):
                t = (-b + sign * root) / a
                y = baoa + t * bard
                ok = (disc >= 0) & (a > 1e-12 * baba) & (t > EPS) & (y >= 0) & (y <= baba)
                best = np.where(ok & (t < best), t, best)
        return best

    def placed(self, x: float = 0.0, y: float = 0.0, z: float = 0.0, yaw: float = 0.0) -> Capsule:
        return Capsule(_place_point(self.p0, x, y, z, yaw), _place_point(self.p1, x, y, z, yaw), self.radius,
                       self.name)

    def raycast_rows(self):
        return _rows(self, Capsule, 5, (*self.p0, *self.p1, self.radius, 0.0))

    def aabb(self) -> tuple[np.ndarray, np.ndarray]:
        a, b = np.asarray(self.p0, dtype=np.float64), np.asarray(self.p1, dtype=np.float64)
        return np.minimum(a, b) - self.radius, np.maximum(a, b) + self.radius

    def contains(self, points) -> np.ndarray:
        p = np.asarray(points, dtype=np.float64)
        a, b = np.asarray(self.p0, dtype=np.float64), np.asarray(self.p1, dtype=np.float64)
        ba = b - a
        denom = float(ba @ ba)
        s = np.clip(((p - a) @ ba) / denom, 0.0, 1.0) if denom > 0 else np.zeros(p.shape[:-1])
        return np.linalg.norm(p - (a + s[..., None] * ba), axis=-1) <= self.radius


def cone_candidates(origin, dirs, sphere) -> np.ndarray | None:
    """Indices of the rays from one ``origin`` that can reach a bounding ``sphere``; None: test all rays."""
    if sphere is None:
        return None
    center, radius = sphere
    to_center = np.asarray(center, dtype=np.float64) - np.asarray(origin, dtype=np.float64)
    dist = float(np.linalg.norm(to_center))
    if dist <= radius * 1.01:
        return None
    cos_cone = np.sqrt(1.0 - (radius / dist) ** 2) - 1e-9
    return np.flatnonzero(dirs @ (to_center / dist) >= cos_cone)


@dataclass(frozen=True, eq=False)
class Compound(Shape):
    """A union of primitives that a sensor sees as one object (one hit id): a robot, a person, a chair.

    A ray's hit is the nearest over the parts; with one origin and many rays each part only tests the
    rays inside its own bounding cone.
    """

    parts: tuple[Shape, ...] = ()
    name: str = "compound"

    def __post_init__(self):
        object.__setattr__(self, "parts", tuple(self.parts))
        if not self.parts:
            raise ValueError(f"compound {self.name!r}: needs at least one part")
        spheres = [p.bounding_sphere() for p in self.parts]
        if any(s is None for s in spheres):
            sphere, centers, radii = None, None, None
        else:
            centers = np.array([c for c, _ in spheres], dtype=np.float64).reshape(-1, 3)
            radii = np.array([r for _, r in spheres], dtype=np.float64)
            lo = np.min(centers - radii[:, None], axis=0)
            hi = np.max(centers + radii[:, None], axis=0)
            center = (lo + hi) / 2
            sphere = (center, float(np.max(np.linalg.norm(centers - center, axis=1) + radii)))
        object.__setattr__(self, "_sphere", sphere)
        object.__setattr__(self, "_centers", centers)
        object.__setattr__(self, "_radii", radii)

    def bounding_sphere(self):
        return self._sphere

    def intersect(self, origins, dirs) -> np.ndarray:
        o, d = _as_rays(origins, dirs)
        n = d.shape[0]
        best = np.full(np.broadcast_shapes(o.shape[:-1], (n,)), np.inf)
        inside = None
        if o.ndim == 1 and n > 16 and self._centers is not None:
            # Which rays can reach each part's bounding sphere, for all parts in one product.
            to_c = self._centers - o
            dist = np.linalg.norm(to_c, axis=1)
            far = dist > self._radii * 1.01
            cos = np.where(far, np.sqrt(np.maximum(1.0 - (self._radii / np.maximum(dist, 1e-300)) ** 2, 0.0)) - 1e-9,
                           -2.0)
            inside = (d @ (to_c / np.maximum(dist, 1e-300)[:, None]).T) >= cos
        for i, part in enumerate(self.parts):
            if inside is None:
                best = np.minimum(best, part.intersect(o, d))
                continue
            rows = np.flatnonzero(inside[:, i])
            if rows.size:
                best[rows] = np.minimum(best[rows], part.intersect(o, d[rows]))
        return best

    def placed(self, x: float = 0.0, y: float = 0.0, z: float = 0.0, yaw: float = 0.0) -> Compound:
        return Compound(tuple(p.placed(x, y, z, yaw) for p in self.parts), self.name)

    def raycast_rows(self):
        if type(self) is not Compound:
            return None
        rows = []
        for part in self.parts:
            part_rows = part.raycast_rows()
            if part_rows is None:
                return None
            rows.extend(part_rows)
        return rows

    def aabb(self) -> tuple[np.ndarray, np.ndarray]:
        bounds = [p.aabb() for p in self.parts]
        return np.min([b[0] for b in bounds], axis=0), np.max([b[1] for b in bounds], axis=0)

    def contains(self, points) -> np.ndarray:
        p = np.asarray(points, dtype=np.float64)
        inside = np.zeros(p.shape[:-1], dtype=bool)
        for part in self.parts:
            inside |= part.contains(p)
        return inside
