"""Triangle meshes of the simulator's robots: what a robot's description package would ship.

A simulated robot is a union of primitives (:mod:`rptrack.sim.shapes`, :mod:`rptrack.sim.primitives`); its
mesh tessellates each of them
(``segments`` around every round part) and keeps them as separate closed shells, as a CAD export of an
assembly does. The tracker's mesh models (:meth:`rptrack.types.RobotModel.from_triangles`) then fit the
robot's own surface instead of the box that bounds it (benches/bench_accuracy's ``+mesh`` rows).
"""

from __future__ import annotations

import numpy as np

from rptrack.sim.primitives import Capsule, Compound, Frustum, Sphere
from rptrack.sim.shapes import Box, Cylinder, Shape

__all__ = ["box_mesh", "robot_mesh", "shape_mesh"]


def _ring(radius: float, z: float, n: int) -> np.ndarray:
    a = np.linspace(0.0, 2 * np.pi, n, endpoint=False)
    return np.column_stack([radius * np.cos(a), radius * np.sin(a), np.full(n, z)])


def _tube(r0: float, r1: float, z0: float, z1: float, n: int) -> tuple[np.ndarray, np.ndarray]:
    """A closed frustum about z (a cylinder where r0 == r1): two rings, their side and two caps, wound
    counter-clockwise seen from outside."""
    v = np.vstack([_ring(r0, z0, n), _ring(r1, z1, n), [[0, 0, z0], [0, 0, z1]]])
    k = np.arange(n)
    nxt = (k + 1) % n
    side = np.vstack([np.column_stack([k, nxt, n + nxt]), np.column_stack([k, n + nxt, n + k])])
    bottom = np.column_stack([np.full(n, 2 * n), nxt, k])
    top = np.column_stack([np.full(n, 2 * n + 1), n + k, n + nxt])
    return v, np.vstack([side, bottom, top])


def _sphere(radius: float, n: int) -> tuple[np.ndarray, np.ndarray]:
    """A UV sphere: ``n`` segments around, ``n // 2`` rings from pole to pole."""
    rings = max(n // 2, 2)
    lat = np.linspace(0, np.pi, rings + 1)[1:-1]
    v = [[0.0, 0.0, radius]]
    for t in lat:
        v.extend(_ring(radius * np.sin(t), radius * np.cos(t), n))
    v.append([0.0, 0.0, -radius])
    v = np.asarray(v)
    tris = []
    k = np.arange(n)
    nxt = (k + 1) % n
    tris.append(np.column_stack([np.zeros(n, int), 1 + k, 1 + nxt]))
    for r in range(len(lat) - 1):
        a, b = 1 + r * n, 1 + (r + 1) * n
        tris.append(np.column_stack([a + k, b + k, b + nxt]))
        tris.append(np.column_stack([a + k, b + nxt, a + nxt]))
    last = 1 + (len(lat) - 1) * n
    tris.append(np.column_stack([np.full(n, len(v) - 1), last + nxt, last + k]))
    return v, np.vstack(tris)


def box_mesh(size) -> tuple[np.ndarray, np.ndarray]:
    """A closed box of ``size`` centred on the origin: 8 corners, 12 triangles wound outward."""
    corners = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], float) * 0.5 * np.asarray(size)
    quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    return corners, np.array([t for a, b, c, d in quads for t in ((a, b, c), (a, c, d))])


def _frame(axis) -> np.ndarray:
    """A rotation whose third column is the unit ``axis``."""
    z = np.asarray(axis, float) / np.linalg.norm(axis)
    helper = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = np.cross(helper, z)
    x /= np.linalg.norm(x)
    return np.column_stack([x, np.cross(z, x), z])


def shape_mesh(shape: Shape, segments: int = 24) -> tuple[np.ndarray, np.ndarray]:
    """Vertices (V,3) and triangles (T,3) of one primitive (a compound's parts as separate shells)."""
    if isinstance(shape, Compound):
        parts = [shape_mesh(p, segments) for p in shape.parts]
        offsets = np.cumsum([0] + [len(v) for v, _ in parts[:-1]])
        return np.vstack([v for v, _ in parts]), np.vstack([t + o for (_, t), o in zip(parts, offsets, strict=True)])
    if isinstance(shape, Box):
        v, t = box_mesh(shape.size)
        c, s = np.cos(shape.yaw), np.sin(shape.yaw)
        return v @ np.array([[c, s, 0], [-s, c, 0], [0, 0, 1.0]]) + np.asarray(shape.center), t
    if isinstance(shape, Cylinder):
        v, t = _tube(shape.radius, shape.radius, -0.5 * shape.height, 0.5 * shape.height, segments)
        return v + np.asarray(shape.center), t
    if isinstance(shape, Frustum):
        v, t = _tube(shape.r_bottom, shape.r_top, -0.5 * shape.height, 0.5 * shape.height, segments)
        return v + np.asarray(shape.center), t
    if isinstance(shape, Sphere):
        v, t = _sphere(shape.radius, segments)
        return v + np.asarray(shape.center), t
    if isinstance(shape, Capsule):
        p0, p1 = np.asarray(shape.p0, float), np.asarray(shape.p1, float)
        length = float(np.linalg.norm(p1 - p0))
        ball, ball_tris = _sphere(shape.radius, segments)
        shells = [(ball + p0, ball_tris), (ball + p1, ball_tris)]
        if length > 0:
            v, t = _tube(shape.radius, shape.radius, 0.0, length, segments)
            shells.append((v @ _frame(p1 - p0).T + p0, t))
        offsets = np.cumsum([0] + [len(v) for v, _ in shells[:-1]])
        return np.vstack([v for v, _ in shells]), np.vstack([t + o for (_, t), o in zip(shells, offsets, strict=True)])
    raise TypeError(f"no mesh for a {type(shape).__name__}")


def robot_mesh(robot, segments: int = 24) -> tuple[np.ndarray, np.ndarray]:
    """The mesh of a simulated robot at the origin heading +x (the frame of its bounding box's centre)."""
    body = robot.body() if hasattr(robot, "body") else robot.posed(0.0, 0.0, 0.0, 0.0)
    return shape_mesh(body, segments)
