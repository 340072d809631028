"""Primitives for robots, people and chairs: spheres, vertical frusta, capsules and compounds, on top of the
boxes and cylinders of :mod:`rptrack.sim.shapes`."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rptrack.sim.shapes import (
    EDGE_TOL,
    EPS,
    Shape,
    _as_rays,
    _dot3,
    _place_point,
    _rows,
)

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
