"""The slow, obviously-correct NumPy references and the generated clouds the kernel tests (tests/test_kernel_*.py)
compare `rptrack._core` with.

The references reproduce the kernels' float32 arithmetic where a decision depends on it (voxel index
floor(p * (1/leaf)) in float32, squared distances ((dx*dx + dy*dy) + dz*dz) in float32, background
probabilities in float32), so that results can be compared exactly, not only approximately.
"""

import math

import numpy as np
from hypothesis import HealthCheck, settings
from hypothesis import strategies as st

F32 = np.float32
HALF_PI_F32 = float(np.float32(math.pi / 2))  # yaw is in (-pi/2, pi/2] before the cast to float32
SETTINGS = settings(max_examples=50, deadline=None, suppress_health_check=[HealthCheck.too_slow])


# ----------------------------------------------------------------------------------------------------------
# References and helpers
# ----------------------------------------------------------------------------------------------------------


def f32(a):
    return np.ascontiguousarray(a, dtype=np.float32).reshape(-1, 3)


def d2_to(q, pts):
    """Squared float32 distances from one point to many, in the kernels' order of operations."""
    d = np.asarray(pts, F32) - np.asarray(q, F32)[None, :]
    return (d[:, 0] * d[:, 0] + d[:, 1] * d[:, 1]) + d[:, 2] * d[:, 2]


def d2_matrix(a, b):
    """(len(a), len(b)) squared float32 distances."""
    d = np.asarray(a, F32)[:, None, :] - np.asarray(b, F32)[None, :, :]
    return (d[..., 0] * d[..., 0] + d[..., 1] * d[..., 1]) + d[..., 2] * d[..., 2]


def ref_voxel_slots(points, leaf):
    """Each point's voxel (np.floor of float32 p / leaf as the kernel computes it), numbered in the order voxels
    are first met (the kernel's order), and the number of voxels."""
    p = f32(points)
    if len(p) == 0:
        return np.zeros(0, np.int64), 0
    inv = F32(1.0) / F32(leaf)
    keys = np.floor(p * inv).astype(np.int64)
    _, first, inverse = np.unique(keys, axis=0, return_index=True, return_inverse=True)
    inverse = inverse.ravel()
    order = np.argsort(first, kind="stable")
    rank = np.empty_like(order)
    rank[order] = np.arange(len(order))
    return rank[inverse], len(first)


def ref_voxel(points, leaf, labels=None):
    """np.floor + np.unique voxel centroids, in the order voxels are first met (the kernel's order)."""
    p = f32(points)
    if len(p) == 0:
        return np.zeros((0, 3), F32), np.zeros(0, bool)
    slot, k = ref_voxel_slots(p, leaf)
    counts = np.bincount(slot, minlength=k)
    sums = np.stack([np.bincount(slot, weights=p[:, j].astype(np.float64), minlength=k) for j in range(3)], 1)
    cent = (sums / counts[:, None]).astype(F32)
    if labels is None:
        flags = np.zeros(k, bool)
    else:
        flags = np.bincount(slot, weights=np.asarray(labels, np.float64), minlength=k) > 0
    return cent, flags


def ref_components_bfs(points, seed, radius):
    """Indices connected to `seed` by chains of neighbours within `radius` (inclusive), ascending."""
    adj = d2_matrix(points, points) <= F32(radius) * F32(radius)
    taken = np.zeros(len(points), bool)
    taken[seed] = True
    queue = [seed]
    head = 0
    while head < len(queue):
        i = queue[head]
        head += 1
        for j in np.flatnonzero(adj[i] & ~taken):
            taken[j] = True
            queue.append(int(j))
    return np.flatnonzero(taken)


def wrap_half_turn(a):
    """Angle difference modulo pi, in [-pi/2, pi/2)."""
    return (a + math.pi / 2) % math.pi - math.pi / 2


def box_frame(points, center, yaw):
    """Points in a yaw box's frame (u along yaw, v across, z relative to centre), float64."""
    p = np.asarray(points, np.float64)
    c, s = math.cos(yaw), math.sin(yaw)
    dx = p[:, 0] - center[0]
    dy = p[:, 1] - center[1]
    return c * dx + s * dy, -s * dx + c * dy, p[:, 2] - center[2]


def area_at(points, yaw):
    p = np.asarray(points, np.float64)
    c, s = math.cos(yaw), math.sin(yaw)
    u = c * p[:, 0] + s * p[:, 1]
    v = -s * p[:, 0] + c * p[:, 1]
    return (u.max() - u.min()) * (v.max() - v.min())


def make_cloud(rng, n, kind, unit):
    """Random clouds of a few shapes; 'lattice' puts many points exactly on cell boundaries and repeats."""
    if kind == "uniform":
        p = rng.uniform(-2.0, 2.0, (n, 3))
    elif kind == "lattice":
        p = rng.integers(-6, 7, (n, 3)) * unit * rng.choice([0.5, 1.0])
    elif kind == "blobs":
        centers = rng.uniform(-2.0, 2.0, (max(1, n // 40 + 1), 3))
        p = centers[rng.integers(0, len(centers), n)] + rng.normal(0.0, 0.15, (n, 3))
    else:  # duplicates
        base = rng.uniform(-1.0, 1.0, (max(1, n // 3), 3))
        p = base[rng.integers(0, len(base), n)]
    return f32(p)


KINDS = st.sampled_from(["uniform", "lattice", "blobs", "duplicates"])
SEEDS = st.integers(0, 2**32 - 1)
