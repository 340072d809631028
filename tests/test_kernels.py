"""Every `rptrack._core` kernel against a slow, obviously-correct NumPy reference written here.

The references reproduce the kernels' float32 arithmetic where a decision depends on it (voxel index
floor(p * (1/leaf)) in float32, squared distances ((dx*dx + dy*dy) + dz*dz) in float32, background
probabilities in float32), so that results can be compared exactly, not only approximately.
"""

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from rptrack import _core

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


def ref_voxel(points, leaf, labels=None):
    """np.floor + np.unique voxel centroids, in the order voxels are first met (the kernel's order)."""
    p = f32(points)
    n = len(p)
    if n == 0:
        return np.zeros((0, 3), F32), np.zeros(0, bool)
    inv = F32(1.0) / F32(leaf)
    keys = np.floor(p * inv).astype(np.int64)
    _, first, inverse = np.unique(keys, axis=0, return_index=True, return_inverse=True)
    inverse = inverse.ravel()
    order = np.argsort(first, kind="stable")
    rank = np.empty_like(order)
    rank[order] = np.arange(len(order))
    slot = rank[inverse]
    k = len(first)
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


# ----------------------------------------------------------------------------------------------------------
# Voxel downsampling
# ----------------------------------------------------------------------------------------------------------


@SETTINGS
@given(seed=SEEDS, n=st.integers(0, 300), kind=KINDS, leaf=st.floats(0.02, 1.0))
def test_voxel_downsample_matches_unique_centroids(seed, n, kind, leaf):
    rng = np.random.default_rng(seed)
    pts = make_cloud(rng, n, kind, leaf)
    got = _core.voxel_downsample(pts, leaf)
    want, _ = ref_voxel(pts, leaf)
    assert got.dtype == np.float32 and got.shape == want.shape
    # Same voxels in the same (first-seen) order.
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-5)
    # And as sorted sets, the form that does not rely on the order.
    np.testing.assert_allclose(np.unique(got, axis=0), np.unique(want, axis=0), rtol=0, atol=1e-5)


@SETTINGS
@given(seed=SEEDS, n=st.integers(0, 300), kind=KINDS, leaf=st.floats(0.02, 1.0), p_fg=st.floats(0, 1))
def test_voxel_downsample_labeled_matches_reference(seed, n, kind, leaf, p_fg):
    rng = np.random.default_rng(seed)
    pts = make_cloud(rng, n, kind, leaf)
    labels = rng.random(n) < p_fg
    cent, flags = _core.voxel_downsample_labeled(pts, labels, leaf)
    want_c, want_f = ref_voxel(pts, leaf, labels)
    np.testing.assert_allclose(cent, want_c, rtol=0, atol=1e-5)
    assert flags.dtype == bool
    np.testing.assert_array_equal(flags, want_f)
    np.testing.assert_array_equal(cent, _core.voxel_downsample(pts, leaf))


def test_voxel_negative_coordinates_and_boundaries():
    pts = f32([[-0.01, 0.0, 0.0], [0.0, 0.0, 0.0], [0.1, 0.0, 0.0], [-0.1, 0.0, 0.0], [0.099, 0.0, 0.0]])
    got = _core.voxel_downsample(pts, 0.1)
    want, _ = ref_voxel(pts, 0.1)
    np.testing.assert_allclose(got, want, atol=1e-6)
    assert len(got) == 3  # [-0.1, 0), [0, 0.1), [0.1, 0.2)


def test_far_apart_cells_are_not_merged():
    # Hashed cell tables once packed keys into 21 bits per axis: cells 2**21 apart (and cell -1 with cell
    # 2**21 - 1) collided, merging far voxels.
    for pts in (f32([[0.5, 0.5, 0.5], [2097152.5, 0.5, 0.5]]), f32([[-0.5, 0.5, 0.5], [2097151.5, 0.5, 0.5]])):
        np.testing.assert_array_equal(_core.voxel_downsample(pts, 1.0), pts)
        labels, valid, n_fg, n_total = _core.grow_clusters(pts, np.array([True, True]), 1.0, 0.5)
        np.testing.assert_array_equal(labels, [0, 1])
        off, ind = _core.PointGrid(pts, 1.0).within(pts, 1.0)
        np.testing.assert_array_equal(ind, [0, 1])


# ----------------------------------------------------------------------------------------------------------
# PointGrid
# ----------------------------------------------------------------------------------------------------------


def ref_nearest_within(points, queries, radius):
    r2 = F32(radius) * F32(radius)
    idx = np.full(len(queries), -1, np.int64)
    dist = np.full(len(queries), np.inf, F32)
    for k, q in enumerate(queries):
        if len(points) == 0:
            continue
        d2 = d2_to(q, points)
        ok = np.flatnonzero(d2 < r2)
        if ok.size:
            j = ok[np.argmin(d2[ok])]  # argmin: first of equal minima, i.e. the lowest index
            idx[k] = j
            dist[k] = np.sqrt(d2[j])
    return idx, dist


def ref_within(points, queries, radius):
    r2 = F32(radius) * F32(radius)
    offsets = [0]
    indices = []
    for q in queries:
        hits = np.flatnonzero(d2_to(q, points) <= r2) if len(points) else np.zeros(0, np.int64)
        indices.extend(hits.tolist())
        offsets.append(len(indices))
    return np.array(offsets, np.int64), np.array(indices, np.int64)


@st.composite
def grid_case(draw):
    seed = draw(SEEDS)
    rng = np.random.default_rng(seed)
    cell = draw(st.floats(0.05, 1.0))
    kind = draw(KINDS)
    pts = make_cloud(rng, draw(st.integers(0, 200)), kind, cell)
    nq = draw(st.integers(0, 40))
    queries = make_cloud(rng, nq, kind, cell)
    if len(pts) and nq:
        # Some queries on the points themselves (distance 0 and ties between duplicates).
        take = rng.integers(0, len(pts), nq // 3)
        queries[: len(take)] = pts[take]
    factor = draw(st.sampled_from([0.3, 0.999, 1.0]) | st.floats(0.1, 3.5))
    # Lattice points exactly one radius apart with radius == cell hit the boundary bug tested below.
    assume(not (kind == "lattice" and F32(cell * factor) == F32(cell)))
    return pts, queries, cell, F32(cell * factor)


@SETTINGS
@given(case=grid_case())
def test_point_grid_nearest_within_matches_brute_force(case):
    pts, queries, cell, radius = case
    g = _core.PointGrid(pts, cell)
    assert len(g) == len(pts)
    idx, dist = g.nearest_within(queries, radius)
    want_i, want_d = ref_nearest_within(pts, queries, radius)
    assert idx.dtype == np.int64 and dist.dtype == np.float32
    np.testing.assert_array_equal(idx, want_i)
    np.testing.assert_array_equal(dist, want_d)


@SETTINGS
@given(case=grid_case())
def test_point_grid_within_matches_brute_force(case):
    pts, queries, cell, radius = case
    g = _core.PointGrid(pts, cell)
    offsets, indices = g.within(queries, radius)
    want_o, want_i = ref_within(pts, queries, radius)
    assert offsets.dtype == np.int64 and indices.dtype == np.int64
    np.testing.assert_array_equal(offsets, want_o)
    np.testing.assert_array_equal(indices, want_i)


def test_point_grid_edge_cases():
    empty = _core.PointGrid(np.zeros((0, 3), F32), 0.1)
    assert len(empty) == 0
    idx, dist = empty.nearest_within(f32([[0, 0, 0], [1, 1, 1]]), 0.5)
    np.testing.assert_array_equal(idx, [-1, -1])
    assert np.all(np.isinf(dist))
    off, ind = empty.within(f32([[0, 0, 0]]), 0.5)
    np.testing.assert_array_equal(off, [0, 0])
    assert ind.size == 0

    g = _core.PointGrid(f32([[0, 0, 0], [0.1, 0, 0], [0.1, 0, 0], [-0.1, 0, 0]]), 0.2)
    idx, dist = g.nearest_within(np.zeros((0, 3), F32), 0.5)
    assert idx.size == 0 and dist.size == 0
    off, ind = g.within(np.zeros((0, 3), F32), 0.5)
    np.testing.assert_array_equal(off, [0])
    # Equidistant neighbours (up to float rounding): brute force decides, ties to the lowest index.
    gp = f32([[0, 0, 0], [0.1, 0, 0], [0.1, 0, 0], [-0.1, 0, 0]])
    q = f32([[0.05, 0, 0], [-0.05, 0, 0]])
    np.testing.assert_array_equal(g.nearest_within(q, 0.2)[0], ref_nearest_within(gp, q, 0.2)[0])
    # Duplicates: strictly the lower of the two identical points.
    idx, _ = g.nearest_within(f32([[0.11, 0, 0]]), 0.2)
    assert idx[0] == 1
    # Strictly closer than the radius for nearest, inclusive for within.
    h = _core.PointGrid(f32([[0.5, 0, 0]]), 0.5)
    idx, dist = h.nearest_within(f32([[0, 0, 0]]), 0.5)
    assert idx[0] == -1 and np.isinf(dist[0])
    off, ind = h.within(f32([[0, 0, 0]]), 0.5)
    np.testing.assert_array_equal(ind, [0])


def test_points_exactly_one_cell_apart_are_neighbours():
    p = f32([[0, -1.3125, 0], [0, -0.875, 0]])  # 0.4375 apart, exactly
    assert d2_to(p[0], p[1:])[0] == F32(0.4375) * F32(0.4375)
    off, ind = _core.PointGrid(p, 0.4375).within(p, 0.4375)
    labels, *_ = _core.grow_clusters(p, np.array([True, False]), 0.4375, 0.0)
    np.testing.assert_array_equal(ind, [0, 1, 0, 1])  # rounding puts them two cells apart
    np.testing.assert_array_equal(labels, [0, 0])


def test_point_grid_large_radius_and_spread_out_points():
    rng = np.random.default_rng(3)
    # Hashed cell table (points far apart relative to the cell) and radii of many cells.
    pts = f32(np.concatenate([rng.uniform(-1, 1, (200, 3)), rng.uniform(-1, 1, (50, 3)) + 5000.0]))
    queries = f32(np.concatenate([rng.uniform(-1, 1, (30, 3)), pts[200:210] + 0.01]))
    g = _core.PointGrid(pts, 0.05)
    for radius in (0.03, 0.05, 0.4, 1.0):
        np.testing.assert_array_equal(g.nearest_within(queries, radius)[0], ref_nearest_within(pts, queries, radius)[0])
        off, ind = g.within(queries, radius)
        wo, wi = ref_within(pts, queries, radius)
        np.testing.assert_array_equal(off, wo)
        np.testing.assert_array_equal(ind, wi)


# ----------------------------------------------------------------------------------------------------------
# Ground plane
# ----------------------------------------------------------------------------------------------------------


def planted_plane(rng, slope_x, slope_y, z0, n_plane, n_out, noise=0.005):
    xy = rng.uniform(-2.0, 2.0, (n_plane, 2))
    z = z0 + slope_x * xy[:, 0] + slope_y * xy[:, 1] + rng.normal(0.0, noise, n_plane)
    plane = np.column_stack([xy, z])
    oxy = rng.uniform(-2.0, 2.0, (n_out, 2))
    oz = z0 + slope_x * oxy[:, 0] + slope_y * oxy[:, 1] + rng.uniform(0.3, 2.0, n_out)
    out = np.column_stack([oxy, oz])
    pts = np.concatenate([plane, out])
    return f32(pts[rng.permutation(len(pts))])


def count_within(pts, normal, offset, distance):
    p = pts.astype(np.float64)
    d = normal[0] * p[:, 0] + normal[1] * p[:, 1] + normal[2] * p[:, 2] + offset
    return int(np.count_nonzero(np.abs(d) <= distance))


@SETTINGS
@given(
    seed=SEEDS,
    slope_x=st.floats(-0.3, 0.3),
    slope_y=st.floats(-0.3, 0.3),
    z0=st.floats(-1.0, 1.0),
    n_plane=st.integers(150, 500),
    out_share=st.floats(0.0, 1.2),
    ransac_seed=st.integers(0, 2**64 - 1),
)
def test_fit_plane_ransac_recovers_a_planted_plane(seed, slope_x, slope_y, z0, n_plane, out_share, ransac_seed):
    rng = np.random.default_rng(seed)
    n_out = int(out_share * n_plane)
    pts = planted_plane(rng, slope_x, slope_y, z0, n_plane, n_out)
    res = _core.fit_plane_ransac(pts, 0.05, 200, ransac_seed)
    assert res is not None
    normal, offset, inliers = res
    normal = np.array(normal)
    true_n = np.array([-slope_x, -slope_y, 1.0])
    true_n /= np.linalg.norm(true_n)
    true_d = -z0 * true_n[2]
    assert normal[2] >= 0.0
    assert np.linalg.norm(normal) == pytest.approx(1.0, abs=1e-9)
    assert normal @ true_n > 0.9995
    assert offset == pytest.approx(true_d, abs=0.01)
    assert inliers == count_within(pts, normal, offset, 0.05)
    assert inliers == n_plane  # noise 5 mm vs 5 cm, outliers at least 30 cm off
    # Seeded: the same call gives the same plane, bit for bit.
    assert _core.fit_plane_ransac(pts, 0.05, 200, ransac_seed) == res


def test_fit_plane_ransac_degenerate_inputs():
    assert _core.fit_plane_ransac(np.zeros((0, 3), F32), 0.1) is None
    assert _core.fit_plane_ransac(f32([[0, 0, 0]]), 0.1) is None
    assert _core.fit_plane_ransac(f32([[0, 0, 0], [1, 0, 0]]), 0.1) is None
    line = f32([[i, 0, 0] for i in range(10)])
    assert _core.fit_plane_ransac(line, 0.1, 50) is None
    assert _core.fit_plane_ransac(f32([[0, 0, 0], [1, 0, 0], [0, 1, 0]]), 0.1, 0) is None  # no hypotheses


def test_fit_plane_ransac_normal_points_up_for_walls_and_floors():
    rng = np.random.default_rng(5)
    wall = f32(np.column_stack([np.full(300, 1.5), rng.uniform(-1, 1, 300), rng.uniform(0, 2, 300)]))
    n, d, k = _core.fit_plane_ransac(wall, 0.02, 100, 3)
    assert abs(abs(n[0]) - 1.0) < 1e-6 and n[2] >= 0.0 and k == 300
    assert abs(n[0] * 1.5 + d) < 1e-6
    ceiling = f32(np.column_stack([rng.uniform(-1, 1, (300, 2)), np.full(300, 2.5)]))
    n, d, k = _core.fit_plane_ransac(ceiling, 0.02, 100, 3)
    assert n[2] == pytest.approx(1.0) and d == pytest.approx(-2.5, abs=1e-6) and k == 300


@SETTINGS
@given(
    seed=SEEDS,
    n=st.integers(0, 300),
    normal=st.tuples(st.floats(-1, 1), st.floats(-1, 1), st.floats(0.1, 1)),
    offset=st.floats(-1, 1),
    below_z=st.floats(-1, 2),
    distance=st.floats(0.001, 0.5),
)
def test_ground_keep_mask_matches_numpy(seed, n, normal, offset, below_z, distance):
    rng = np.random.default_rng(seed)
    pts = f32(rng.uniform(-2, 2, (n, 3)))
    nrm = np.array(normal) / np.linalg.norm(normal)
    got = _core.ground_keep_mask(pts, tuple(nrm), offset, below_z, distance)
    p = pts.astype(np.float64)
    sd = nrm[0] * p[:, 0] + nrm[1] * p[:, 1] + nrm[2] * p[:, 2] + offset
    want = (pts[:, 2] >= F32(below_z)) | (np.abs(sd) > np.float64(F32(distance)))
    assert got.dtype == bool
    np.testing.assert_array_equal(got, want)
    kept = _core.remove_ground(pts, tuple(nrm), offset, below_z, distance)
    assert kept.dtype == np.float32
    np.testing.assert_array_equal(kept, pts[want].reshape(-1, 3))


# ----------------------------------------------------------------------------------------------------------
# Background model (Algorithm 1, Equation 1)
# ----------------------------------------------------------------------------------------------------------


class RefBackground:
    """Algorithm 1 / Equation 1 with the semantics at the top of rust/background.rs, in plain NumPy, point by
    point: ``matching="reference"`` as the reference code's loop, ``"nearest"`` as Algorithm 1 reads."""

    def __init__(self, corr_dist, threshold, fade_in, fade_out, initial_probability, matching):
        self.corr_dist = F32(corr_dist)
        self.threshold = F32(threshold)
        self.fade_in = F32(fade_in)
        self.fade_out = F32(fade_out)
        self.initial = F32(initial_probability)
        self.reference = matching == "reference"
        self.points = np.zeros((0, 3), F32)
        self.prob = np.zeros(0, F32)
        self.last = None

    def process(self, cloud, stamp):
        cloud = f32(cloud)
        first = self.last is None or stamp < self.last
        if first:
            self.points, _ = ref_voxel(cloud, float(self.corr_dist))
            self.prob = np.full(len(self.points), self.initial, F32)
            self.last = stamp
            if not self.reference:
                return np.zeros(len(cloud), bool)
        dt = F32(stamp - self.last)
        r2 = self.corr_dist * self.corr_dist
        gain = self.fade_in * dt
        loss = self.fade_out * dt
        new_theta = self.initial if first else gain if self.reference else min(gain, F32(1.0))
        m0 = len(self.points)
        pts = np.concatenate([self.points, np.zeros((len(cloud), 3), F32)])
        prob = np.concatenate([self.prob, np.zeros(len(cloud), F32)])
        used = np.zeros(m0 + len(cloud), bool)
        m = m0
        fg = np.zeros(len(cloud), bool)
        for k, q in enumerate(cloud):
            best = -1
            # The reference looks at the old model first and takes what it finds there.
            n_look = m0 if self.reference else m
            if n_look:
                d2 = d2_to(q, pts[:n_look])
                ok = np.flatnonzero(d2 <= r2)
                if ok.size:
                    best = ok[np.argmin(d2[ok])]  # lowest index (insertion order) among equal distances
            if best >= 0:
                used[best] = True
                fg[k] = prob[best] <= self.threshold
                continue
            fg[k] = True
            if self.reference and m > m0 and np.any(d2_to(q, pts[m0:m]) <= r2):
                continue  # covered by a point added in this frame
            pts[m] = q
            prob[m] = new_theta
            m += 1
        pts, prob, used = pts[:m], prob[:m], used[:m]
        th = np.where(used, np.minimum(prob + gain, F32(1.0)), np.maximum(prob - loss, F32(0.0))).astype(F32)
        if self.reference:
            th[m0:] = prob[m0:]  # no Eq. 1 for the points added in this frame
        keep = th > 0
        self.points, self.prob = pts[keep], th[keep]
        self.last = stamp
        return fg


def scene_frame(rng, base, corr_dist, jitter, drop, n_new):
    keep = rng.random(len(base)) >= drop
    p = base[keep] + rng.normal(0.0, jitter * corr_dist, (int(keep.sum()), 3))
    new = rng.uniform(-0.5, 2.5, (n_new, 3))
    p = np.concatenate([p, new])
    return f32(p[rng.permutation(len(p))])


@SETTINGS
@given(
    seed=SEEDS,
    corr_dist=st.sampled_from([0.1, 0.2, 0.25]) | st.floats(0.05, 0.4),
    threshold=st.floats(0.0, 1.0),
    fade_in=st.sampled_from([0.0, 0.1, 0.2]) | st.floats(0.0, 1.0),
    fade_out=st.sampled_from([0.0, 0.1, 0.2]) | st.floats(0.0, 1.0),
    initial=st.sampled_from([0.6, 0.3]) | st.floats(0.01, 1.0),
    t0=st.floats(-10.0, 10.0),
    steps=st.lists(
        st.tuples(
            st.sampled_from([0.0, 0.1, 0.5, 1.0, 1.5, 3.0, 6.0, -0.5, -3.0]) | st.floats(-2.0, 6.0),
            st.floats(0.0, 1.0),  # jitter, in corr_dist
            st.floats(0.0, 0.6),  # share of the scene dropped
            st.integers(0, 30),  # new random points
        ),
        min_size=1,
        max_size=6,
    ),
    n_base=st.integers(0, 150),
    matching=st.sampled_from(["reference", "nearest"]),
)
def test_background_model_matches_reference(seed, corr_dist, threshold, fade_in, fade_out, initial, t0, steps, n_base,
                                            matching):
    rng = np.random.default_rng(seed)
    base = make_cloud(rng, n_base, "blobs", corr_dist) + F32(1.0)
    model = _core.BackgroundModel(corr_dist, threshold, fade_in, fade_out, initial, matching)
    ref = RefBackground(corr_dist, threshold, fade_in, fade_out, initial, matching)
    assert len(model) == 0 and model.last_stamp is None
    stamp = t0
    frames = [(stamp, scene_frame(rng, base, corr_dist, 0.2, 0.0, 0))]
    for dt, jitter, drop, n_new in steps:
        stamp = stamp + dt
        frames.append((stamp, scene_frame(rng, base, corr_dist, jitter, drop, n_new)))
    for stamp, cloud in frames:
        fg = model.process(cloud, stamp)
        want = ref.process(cloud, stamp)
        assert fg.dtype == bool and fg.shape == (len(cloud),)
        np.testing.assert_array_equal(fg, want)
        got_p, got_t = model.points(), model.probabilities()
        assert got_t.dtype == np.float32 and len(model) == len(ref.points)
        # Same stored points and probabilities, compared as sorted sets ...
        g = np.column_stack([got_p, got_t]).astype(np.float64)
        w = np.column_stack([ref.points, ref.prob]).astype(np.float64)
        np.testing.assert_allclose(np.unique(g, axis=0), np.unique(w, axis=0), rtol=0, atol=1e-5)
        # ... and even in the same (insertion) order.
        np.testing.assert_allclose(got_p, ref.points, rtol=0, atol=1e-6)
        np.testing.assert_allclose(got_t, ref.prob, rtol=0, atol=1e-6)
        # The reference code keeps a new point's fade_in·Δt as it is, above 1 after a long gap.
        assert np.all(got_t > 0) and (matching == "reference" or np.all(got_t <= 1))
        assert model.last_stamp == stamp


def test_background_model_hand_cases():
    m = _core.BackgroundModel(corr_dist=0.2, threshold=0.5, fade_in=0.2, fade_out=0.1, initial_probability=0.6,
                              matching="nearest")
    fg = m.process(f32([[0.05, 0.05, 0.05], [1.05, 0.05, 0.05]]), 0.0)
    assert not fg.any() and len(m) == 2
    # Matched (0.6 > 0.5: background), a new far point (foreground), a later point matching that new one.
    fg = m.process(f32([[0.06, 0.05, 0.05], [3.0, 0.0, 0.0], [3.1, 0.0, 0.0]]), 0.5)
    np.testing.assert_array_equal(fg, [False, True, True])
    order = np.argsort(m.points()[:, 0])
    np.testing.assert_allclose(m.points()[order, 0], [0.05, 1.05, 3.0], atol=1e-6)
    np.testing.assert_allclose(m.probabilities()[order], [0.7, 0.55, 0.2], atol=1e-6)
    # Faded to exactly 0: removed.  0.55 - 0.1*5.5 = 0, 0.7 - 0.55 = 0.15, 0.2 - 0.55 < 0.
    m.process(np.zeros((0, 3), F32), 6.0)
    assert len(m) == 1 and m.probabilities()[0] == pytest.approx(0.15, abs=1e-6)
    # Stamps going backwards reset the model from that frame, without foreground.
    fg = m.process(f32([[5, 5, 5], [5.01, 5, 5], [7, 7, 7]]), 1.0)
    assert not fg.any() and len(m) == 2 and m.last_stamp == 1.0
    m.reset()
    assert len(m) == 0 and m.last_stamp is None
    assert not m.process(f32([[0, 0, 0]]), 10.0).any()


def test_background_nearest_tie_goes_to_the_first_inserted_point():
    m = _core.BackgroundModel(corr_dist=0.5, threshold=0.5, fade_in=0.2, fade_out=0.1, initial_probability=0.4)
    m.process(f32([[0.125, 0.125, 0.125], [0.625, 0.125, 0.125]]), 0.0)  # two voxels, θ = 0.4 each
    # Exactly equidistant (0.25) from both stored points: the first stored one is used (gains), the other
    # loses.
    fg = m.process(f32([[0.375, 0.125, 0.125]]), 1.0)
    assert fg.tolist() == [True]
    np.testing.assert_allclose(m.probabilities(), [0.6, 0.3], atol=1e-6)


# ----------------------------------------------------------------------------------------------------------
# Region growing
# ----------------------------------------------------------------------------------------------------------


def ref_grow_clusters(points, is_fg, radius):
    """BFS region growing without early stop: seeds are foreground points in index order."""
    n = len(points)
    adj = d2_matrix(points, points) <= F32(radius) * F32(radius) if n else np.zeros((0, 0), bool)
    labels = np.full(n, -1, np.int32)
    n_fg, n_total = [], []
    for seed in range(n):
        if not is_fg[seed] or labels[seed] >= 0:
            continue
        k = len(n_fg)
        labels[seed] = k
        queue = [seed]
        head = 0
        while head < len(queue):
            i = queue[head]
            head += 1
            for j in np.flatnonzero(adj[i] & (labels < 0)):
                labels[j] = k
                queue.append(int(j))
        members = labels == k
        n_fg.append(int(np.count_nonzero(members & is_fg)))
        n_total.append(int(np.count_nonzero(members)))
    return labels, np.array(n_fg, np.int32), np.array(n_total, np.int32)


@st.composite
def cluster_case(draw):
    rng = np.random.default_rng(draw(SEEDS))
    radius = draw(st.floats(0.05, 0.6))
    kind = draw(KINDS)
    # The grid's cell is the radius: a lattice commensurate with it would put pairs exactly one radius apart
    # into cells two apart (the boundary bug tested below), so the lattice step is 0.7 radius.
    pts = make_cloud(rng, draw(st.integers(0, 250)), kind, 0.7 * radius)
    fg = rng.random(len(pts)) < draw(st.floats(0.0, 1.0))
    return pts, fg, radius


@SETTINGS
@given(case=cluster_case())
def test_grow_clusters_without_early_stop_matches_bfs(case):
    pts, fg, radius = case
    labels, valid, n_fg, n_total = _core.grow_clusters(pts, fg, radius, 0.0)
    want_l, want_fg, want_tot = ref_grow_clusters(pts, fg, radius)
    assert labels.dtype == np.int32
    np.testing.assert_array_equal(labels, want_l)
    np.testing.assert_array_equal(n_fg, want_fg)
    np.testing.assert_array_equal(n_total, want_tot)
    assert valid.dtype == bool and valid.all()


@SETTINGS
@given(case=cluster_case(), share=st.sampled_from([0.5, 1.0]) | st.floats(0.01, 1.0))
def test_grow_clusters_early_stop_properties(case, share):
    pts, fg, radius = case
    labels, valid, n_fg, n_total = _core.grow_clusters(pts, fg, radius, share)
    k = len(valid)
    assert len(n_fg) == len(n_total) == k
    adj = d2_matrix(pts, pts) <= F32(radius) * F32(radius) if len(pts) else np.zeros((0, 0), bool)
    assert labels.min(initial=-1) >= -1 and labels.max(initial=-1) < k
    # Unlabelled points are background; every foreground point is in some cluster.
    assert not np.any(fg & (labels < 0))
    seeds = []
    for c in range(k):
        members = np.flatnonzero(labels == c)
        assert n_total[c] == len(members) and n_fg[c] == np.count_nonzero(fg[members])
        # The share rule at stopping time (float32 arithmetic as in the kernel).
        below = F32(n_fg[c]) < F32(share) * F32(n_total[c])
        assert bool(below) == (not valid[c])
        # The seed is the cluster's lowest-index foreground point; seeds come in index order.
        seeds.append(members[fg[members]].min())
        # Each cluster is connected (grown from its seed).
        sub = pts[members]
        comp = ref_components_bfs(sub, int(np.searchsorted(members, seeds[-1])), radius)
        assert len(comp) == len(members)
        # A valid cluster was grown to completion: its members' neighbours are in it, or were taken by an
        # earlier, invalid (stopped) cluster.
        if valid[c]:
            nb = np.flatnonzero(adj[members].any(axis=0))
            other = labels[nb][labels[nb] != c]
            assert np.all(other >= 0) and np.all(other < c) and not np.any(valid[other])
    assert seeds == sorted(seeds)
    # With the same seeds, the partition without early stop contains no fewer points per first cluster.
    if k:
        full_labels, _, _, _ = _core.grow_clusters(pts, fg, radius, 0.0)
        assert np.count_nonzero(labels == 0) <= np.count_nonzero(full_labels == 0)


def test_grow_clusters_stray_point_on_a_wall_stops_early():
    wall = f32([[0.05 * (i % 20), 0.05 * (i // 20), 1.0] for i in range(400)] + [[5, 5, 5]])
    fg = np.zeros(401, bool)
    fg[210] = True
    labels, valid, n_fg, n_total = _core.grow_clusters(wall, fg, 0.06, 0.5)
    assert len(valid) == 1 and not valid[0] and n_total[0] < 20 and labels[400] == -1
    labels, valid, n_fg, n_total = _core.grow_clusters(wall, fg, 0.06, 0.0)
    assert valid[0] and n_total[0] == 400


# ----------------------------------------------------------------------------------------------------------
# Boxes
# ----------------------------------------------------------------------------------------------------------


def rectangle_points(rng, center, length, width, height, yaw, nu, nv):
    u = (np.arange(nu) / (nu - 1) - 0.5) * length
    v = (np.arange(nv) / (nv - 1) - 0.5) * width
    uu, vv = (a.ravel() for a in np.meshgrid(u, v, indexing="ij"))
    z = rng.uniform(-height / 2, height / 2, len(uu))
    z[0], z[-1] = -height / 2, height / 2
    c, s = math.cos(yaw), math.sin(yaw)
    pts = np.column_stack([center[0] + c * uu - s * vv, center[1] + s * uu + c * vv, center[2] + z])
    return f32(pts[rng.permutation(len(pts))])


@SETTINGS
@given(
    seed=SEEDS,
    center=st.tuples(st.floats(-5, 5), st.floats(-5, 5), st.floats(-1, 2)),
    length=st.floats(0.2, 2.0),
    ratio=st.floats(0.2, 0.8),
    height=st.floats(0.0, 1.0),
    yaw=st.floats(-math.pi, math.pi),
    nu=st.integers(6, 20),
    nv=st.integers(6, 20),
    method=st.sampled_from(["pca", "min_area"]),
)
def test_yaw_box_recovers_a_rotated_rectangle(seed, center, length, ratio, height, yaw, nu, nv, method):
    rng = np.random.default_rng(seed)
    width = length * ratio
    # PCA needs the long axis to have the larger variance (grids of few points shrink it).
    var_u = length**2 * (nu + 1) / (12 * (nu - 1))
    var_v = width**2 * (nv + 1) / (12 * (nv - 1))
    assume(method == "min_area" or var_u > 1.3 * var_v)
    pts = rectangle_points(rng, center, length, width, height, yaw, nu, nv)
    c, d, y = _core.yaw_box(pts, method)
    assert -HALF_PI_F32 <= y <= HALF_PI_F32
    if method == "min_area" and abs(wrap_half_turn(y - yaw - math.pi / 2)) < 1e-3:
        # The calipers plateau bug (test_min_area_yaw_of_an_axis_aligned_rectangle): exact rectangles whose
        # hull has an edge exactly perpendicular to the first one (axis-aligned, or by rounding, ~0.2% of
        # random yaws) get the same box with its axes swapped.
        d, y = [d[1], d[0], d[2]], y - math.pi / 2
    assert abs(wrap_half_turn(y - yaw)) < 1e-3
    np.testing.assert_allclose(d, [length, width, height], atol=2e-4)
    np.testing.assert_allclose(c, center, atol=2e-4)


@SETTINGS
@given(
    seed=SEEDS,
    n=st.integers(1, 60),
    aniso=st.floats(0.05, 1.0),
    rot=st.floats(-math.pi, math.pi),
    uniform=st.booleans(),
)
def test_min_area_box_is_minimal_and_both_boxes_contain_all_points(seed, n, aniso, rot, uniform):
    rng = np.random.default_rng(seed)
    xy = rng.uniform(-1, 1, (n, 2)) if uniform else rng.normal(0, 0.5, (n, 2))
    xy[:, 1] *= aniso
    c, s = math.cos(rot), math.sin(rot)
    xy = xy @ np.array([[c, s], [-s, c]]) + rng.uniform(-3, 3, 2)
    pts = f32(np.column_stack([xy, rng.uniform(0, 0.5, n)]))
    for method in ("pca", "min_area"):
        center, dims, yaw = _core.yaw_box(pts, method)
        assert -HALF_PI_F32 <= yaw <= HALF_PI_F32
        assert min(dims) >= 0
        u, v, z = box_frame(pts, center, yaw)
        tol = 1e-5
        assert np.all(np.abs(u) <= dims[0] / 2 + tol)
        assert np.all(np.abs(v) <= dims[1] / 2 + tol)
        assert np.all(np.abs(z) <= dims[2] / 2 + tol)
        # The box is tight: every side touches a point.
        assert np.isclose(u.max(), dims[0] / 2, atol=tol) and np.isclose(u.min(), -dims[0] / 2, atol=tol)
        assert np.isclose(v.max(), dims[1] / 2, atol=tol) and np.isclose(v.min(), -dims[1] / 2, atol=tol)
        if method == "min_area":
            brute = min(area_at(pts, a) for a in np.linspace(0, math.pi, 180, endpoint=False))
            area = float(dims[0]) * float(dims[1])
            assert area <= brute * (1 + 1e-5) + 1e-9
            assert area == pytest.approx(area_at(pts, float(yaw)), rel=1e-5, abs=1e-6)
            # The yaw is along the longer side of the minimal rectangle.
            assert dims[0] >= dims[1] - 1e-6


@SETTINGS
@given(seed=SEEDS, n=st.integers(5, 80), aniso=st.floats(0.05, 0.6), rot=st.floats(-math.pi, math.pi))
def test_pca_yaw_is_the_major_axis(seed, n, aniso, rot):
    rng = np.random.default_rng(seed)
    xy = rng.normal(0, 0.5, (n, 2))
    xy[:, 1] *= aniso
    c, s = math.cos(rot), math.sin(rot)
    xy = xy @ np.array([[c, s], [-s, c]])
    pts = f32(np.column_stack([xy, rng.uniform(0, 0.5, n)]))
    p = pts[:, :2].astype(np.float64)
    w, vec = np.linalg.eigh(np.cov(p.T, bias=True))
    assume(w[1] > 1.2 * w[0])
    major = math.atan2(vec[1, 1], vec[0, 1])
    _, _, yaw = _core.yaw_box(pts, "pca")
    assert abs(wrap_half_turn(yaw - major)) < 1e-4


@pytest.mark.parametrize("grid", [False, True])
def test_min_area_yaw_of_an_axis_aligned_rectangle(grid):
    if grid:
        pts = rectangle_points(np.random.default_rng(0), (0.0, 0.0, 0.0), 1.0, 0.5, 0.0, 0.0, 6, 6)
    else:
        pts = f32([[0, 0, 0], [1, 0, 0], [1, 0.5, 0], [0, 0.5, 0]]) - F32([0.5, 0.25, 0])
    _, d_pca, y_pca = _core.yaw_box(pts, "pca")
    assert abs(y_pca) < 1e-6 and d_pca[0] > d_pca[1]
    c, d, y = _core.yaw_box(pts, "min_area")  # got: yaw pi/2, dims (0.5, 1.0, 0)
    assert abs(wrap_half_turn(y)) < 1e-3, (y, d)
    np.testing.assert_allclose(d, [1.0, 0.5, 0.0], atol=1e-5)


def test_box_degenerate_sets():
    assert _core.yaw_box(np.zeros((0, 3), F32)) is None
    assert _core.yaw_box(np.zeros((0, 3), F32), "min_area") is None
    c, d, y = _core.yaw_box(f32([[1, 2, 3]]), "min_area")
    assert tuple(d) == (0, 0, 0) and tuple(c) == (1, 2, 3)
    line = f32([[0.1 * i, 0.1 * i, 0] for i in range(5)])
    for method in ("pca", "min_area"):
        c, d, y = _core.yaw_box(line, method)
        assert y == pytest.approx(math.pi / 4, abs=1e-4) and d[0] == pytest.approx(0.4 * math.sqrt(2), abs=1e-5)


@SETTINGS
@given(seed=SEEDS, n=st.integers(0, 200), k=st.integers(0, 6), method=st.sampled_from(["pca", "min_area"]))
def test_cluster_boxes_match_per_cluster_boxes(seed, n, k, method):
    rng = np.random.default_rng(seed)
    pts = make_cloud(rng, n, "blobs", 0.1)
    # Labels in -1..k-1 (no more clusters than points: tests/test_kernel_args.py); cluster k-1 may be empty
    # on purpose.
    k = min(k, n)
    labels = rng.integers(-1, k, n).astype(np.int32)
    if k >= 2:
        labels[labels == k - 1] = -1
    centers, dims, yaws, centroids, counts = _core.cluster_boxes(pts, labels, k, method)
    assert centers.shape == dims.shape == centroids.shape == (k, 3) and yaws.shape == (k,)
    assert counts.dtype == np.int64
    np.testing.assert_array_equal(counts, np.bincount(labels[(labels >= 0) & (labels < k)], minlength=k)[:k])
    for c in range(k):
        members = pts[labels == c]
        if len(members) == 0:
            assert counts[c] == 0
            assert np.all(np.isnan(centers[c])) and np.all(np.isnan(dims[c])) and np.isnan(yaws[c])
            assert np.all(np.isnan(centroids[c]))
            continue
        bc, bd, by = _core.yaw_box(members, method)
        np.testing.assert_array_equal(centers[c], bc)
        np.testing.assert_array_equal(dims[c], bd)
        assert yaws[c] == F32(by)
        np.testing.assert_allclose(centroids[c], members.astype(np.float64).mean(axis=0), atol=1e-5)
        # Axis-aligned extents in the box frame: the box contains the cluster.
        u, v, z = box_frame(members, bc, float(by))
        assert np.all(np.abs(u) <= bd[0] / 2 + 1e-5) and np.all(np.abs(v) <= bd[1] / 2 + 1e-5)


# ----------------------------------------------------------------------------------------------------------
# grow_near
# ----------------------------------------------------------------------------------------------------------


def small_scene(rng, robot_center, robot_yaw):
    g = np.arange(-1.0, 1.0, 0.05)
    fx, fy = (a.ravel() for a in np.meshgrid(g, g))
    floor = np.column_stack([fx, fy, rng.normal(0, 0.005, fx.size)])
    wy, wz = (a.ravel() for a in np.meshgrid(g, np.arange(0.0, 1.0, 0.05)))
    wall = np.column_stack([np.full(wy.size, 1.0) + rng.normal(0, 0.005, wy.size), wy, wz])
    robot = rectangle_points(rng, robot_center, 0.36, 0.25, 0.2, robot_yaw, 10, 8).astype(np.float64)
    pts = np.concatenate([floor, wall, robot, rng.uniform(-1, 1, (20, 3))])
    return f32(pts[rng.permutation(len(pts))])


def ref_grow_near(points, center, dims, yaw, margin, radius, voxel, max_seed_dist, squared, method):
    center = np.asarray(center, F32)
    dims = np.asarray(dims, F32)
    yaw, margin = F32(yaw), F32(margin)
    s, c = F32(math.sin(yaw)), F32(math.cos(yaw))
    h = (dims + F32(2.0) * margin) * F32(0.5)
    dx = points[:, 0] - center[0]
    dy = points[:, 1] - center[1]
    u = c * dx + s * dy
    v = -s * dx + c * dy
    inside = (np.abs(u) <= h[0]) & (np.abs(v) <= h[1]) & (np.abs(points[:, 2] - center[2]) <= h[2])
    crop = points[inside]
    if voxel is not None:
        crop, _ = ref_voxel(crop, voxel)
    if len(crop) == 0:
        return None
    d2 = d2_to(center, crop)
    seed = int(np.argmin(d2))
    d = d2[seed] if squared else np.sqrt(d2[seed])
    if not d < F32(max_seed_dist):
        return None
    members = ref_components_bfs(crop, seed, radius)
    bc, bd, by = _core.yaw_box(crop[members], method)
    return bc, bd, by, len(members)


@SETTINGS
@given(
    seed=SEEDS,
    rc=st.tuples(st.floats(-0.6, 0.6), st.floats(-0.6, 0.6)),
    ryaw=st.floats(-math.pi, math.pi),
    offset=st.tuples(st.floats(-0.3, 0.3), st.floats(-0.3, 0.3), st.floats(-0.3, 0.3)),
    dims=st.tuples(st.floats(0.0, 0.6), st.floats(0.0, 0.6), st.floats(0.0, 0.5)),
    yaw=st.floats(-math.pi, math.pi),
    margin=st.floats(0.0, 0.3),
    radius=st.floats(0.03, 0.2),
    voxel=st.none() | st.floats(0.02, 0.1),
    max_seed_dist=st.just(math.inf) | st.floats(0.01, 1.0),
    squared=st.booleans(),
    method=st.sampled_from(["pca", "min_area"]),
)
def test_grow_near_matches_reference(
    seed, rc, ryaw, offset, dims, yaw, margin, radius, voxel, max_seed_dist, squared, method
):
    rng = np.random.default_rng(seed)
    robot_center = (rc[0], rc[1], 0.2)
    pts = small_scene(rng, robot_center, ryaw)
    center = (rc[0] + offset[0], rc[1] + offset[1], 0.2 + offset[2])
    got = _core.grow_near(
        pts,
        center,
        dims,
        yaw,
        margin,
        radius,
        voxel=voxel,
        max_seed_dist=max_seed_dist,
        squared_distance=squared,
        method=method,
    )
    want = ref_grow_near(pts, center, dims, yaw, margin, radius, voxel, max_seed_dist, squared, method)
    if want is None:
        assert got is None
        return
    assert got is not None
    gc, gd, gy, gn = got
    wc, wd, wy, wn = want
    assert gn == wn
    np.testing.assert_allclose(gc, wc, atol=1e-5)
    np.testing.assert_allclose(gd, wd, atol=1e-5)
    assert abs(wrap_half_turn(gy - wy)) < 1e-4 or min(wd[:2]) < 1e-4


def test_grow_near_finds_the_robot_and_respects_max_seed_dist():
    rng = np.random.default_rng(11)
    pts = small_scene(rng, (0.2, -0.3, 0.2), 0.5)
    res = _core.grow_near(pts, (0.2, -0.3, 0.2), (0.36, 0.25, 0.2), 0.5, 0.02, 0.21)
    assert res is not None
    c, d, y, n = res
    assert n == 80  # the robot's 10 x 8 points; the floor (10 cm below its bottom) is outside the crop
    np.testing.assert_allclose(c, (0.2, -0.3, 0.2), atol=1e-4)
    assert abs(wrap_half_turn(y - 0.5)) < 1e-3
    # Seed 0.5 m away: accepted by its distance 0.5 < 0.3? no; by its squared distance 0.25 < 0.3: yes.
    lone = f32([[0.5, 0, 0], [0.55, 0, 0]])
    kw = dict(center=(0, 0, 0), dims=(2, 2, 2), yaw=0.0, margin=0.0, radius=0.1, max_seed_dist=0.3)
    assert _core.grow_near(lone, **kw) is None
    assert _core.grow_near(lone, **kw, squared_distance=True)[3] == 2
    assert _core.grow_near(lone, **{**kw, "max_seed_dist": 0.25}, squared_distance=True) is None  # strict
    assert _core.grow_near(np.zeros((0, 3), F32), **kw) is None
    assert _core.grow_near(lone, (5, 5, 5), (0.1, 0.1, 0.1), 0.0, 0.0, 0.1) is None  # empty crop


# ----------------------------------------------------------------------------------------------------------
# Error handling and memory layouts
# ----------------------------------------------------------------------------------------------------------

P = f32(np.random.default_rng(0).uniform(-1, 1, (20, 3)))
M = np.zeros(20, bool)
L = np.zeros(20, np.int32)

BAD_VALUES = {
    "voxel wrong width": lambda: _core.voxel_downsample(np.zeros((5, 2), F32), 0.1),
    "voxel zero leaf": lambda: _core.voxel_downsample(P, 0.0),
    "voxel negative leaf": lambda: _core.voxel_downsample(P, -0.1),
    "voxel nan leaf": lambda: _core.voxel_downsample(P, float("nan")),
    "voxel inf leaf": lambda: _core.voxel_downsample(P, float("inf")),
    "voxel labels length": lambda: _core.voxel_downsample_labeled(P, M[:-1], 0.1),
    "voxel labeled zero leaf": lambda: _core.voxel_downsample_labeled(P, M, 0.0),
    "ransac wrong width": lambda: _core.fit_plane_ransac(np.zeros((5, 4), F32), 0.1),
    "ransac zero distance": lambda: _core.fit_plane_ransac(P, 0.0),
    "keep mask zero distance": lambda: _core.ground_keep_mask(P, (0, 0, 1), 0.0, 0.3, 0.0),
    "keep mask wrong width": lambda: _core.ground_keep_mask(np.zeros((3, 2), F32), (0, 0, 1), 0.0, 0.3, 0.1),
    "keep mask normal length": lambda: _core.ground_keep_mask(P, (0, 1), 0.0, 0.3, 0.1),
    "remove ground zero distance": lambda: _core.remove_ground(P, (0, 0, 1), 0.0, 0.3, 0.0),
    "remove ground wrong width": lambda: _core.remove_ground(np.zeros((3, 2), F32), (0, 0, 1), 0.0, 0.3, 0.1),
    "grow mask length": lambda: _core.grow_clusters(P, M[:5], 0.1, 0.5),
    "grow zero radius": lambda: _core.grow_clusters(P, M, 0.0, 0.5),
    "grow wrong width": lambda: _core.grow_clusters(np.zeros((20, 2), F32), M, 0.1, 0.5),
    "boxes labels length": lambda: _core.cluster_boxes(P, L[:3], 2),
    "boxes method": lambda: _core.cluster_boxes(P, L, 2, "obb"),
    "yaw_box method": lambda: _core.yaw_box(P, "nope"),
    "yaw_box wrong width": lambda: _core.yaw_box(np.zeros((4, 1), F32)),
    "grow_near radius": lambda: _core.grow_near(P, (0, 0, 0), (1, 1, 1), 0.0, 0.1, 0.0),
    "grow_near voxel": lambda: _core.grow_near(P, (0, 0, 0), (1, 1, 1), 0.0, 0.1, 0.1, voxel=-1.0),
    "grow_near method": lambda: _core.grow_near(P, (0, 0, 0), (1, 1, 1), 0.0, 0.1, 0.1, method="x"),
    "grow_near center length": lambda: _core.grow_near(P, (0, 0), (1, 1, 1), 0.0, 0.1, 0.1),
    "grid zero cell": lambda: _core.PointGrid(P, 0.0),
    "grid nan cell": lambda: _core.PointGrid(P, float("nan")),
    "grid wrong width": lambda: _core.PointGrid(np.zeros((3, 2), F32), 0.1),
    "nearest zero radius": lambda: _core.PointGrid(P, 0.1).nearest_within(P, 0.0),
    "nearest wrong width": lambda: _core.PointGrid(P, 0.1).nearest_within(np.zeros((3, 4), F32), 0.1),
    "within negative radius": lambda: _core.PointGrid(P, 0.1).within(P, -1.0),
    "background corr_dist": lambda: _core.BackgroundModel(corr_dist=0.0),
    "background fade_in": lambda: _core.BackgroundModel(fade_in=-0.1),
    "background fade_out": lambda: _core.BackgroundModel(fade_out=float("nan")),
    "background stamp": lambda: _core.BackgroundModel().process(P, float("nan")),
    "background wrong width": lambda: _core.BackgroundModel().process(np.zeros((3, 2), F32), 0.0),
}


@pytest.mark.parametrize("name", sorted(BAD_VALUES))
def test_bad_arguments_raise_value_error(name):
    with pytest.raises(BaseException) as info:
        BAD_VALUES[name]()
    # A pyo3 PanicException derives from BaseException, not Exception: insist on a plain ValueError.
    assert info.type is ValueError, f"{name}: {info.type.__mro__}"


BAD_TYPES = {
    "float64 points": lambda: _core.voxel_downsample(np.zeros((5, 3)), 0.1),
    "1-d points": lambda: _core.voxel_downsample(np.zeros(6, F32), 0.1),
    "3-d points": lambda: _core.PointGrid(np.zeros((2, 3, 1), F32), 0.1),
    "list points": lambda: _core.yaw_box([[0.0, 0.0, 0.0]]),
    "string points": lambda: _core.voxel_downsample(np.array([["a", "b", "c"]]), 0.1),
    "int mask": lambda: _core.grow_clusters(P, np.zeros(20, np.int64), 0.1, 0.5),
    "int64 labels": lambda: _core.cluster_boxes(P, np.zeros(20, np.int64), 1),
    "string leaf": lambda: _core.voxel_downsample(P, "0.1"),
}


@pytest.mark.parametrize("name", sorted(BAD_TYPES))
def test_wrong_types_raise_ordinary_exceptions(name):
    # The kernels take float32 / bool / int32 arrays as they are and convert nothing (the Python layer
    # does): a wrong dtype or rank is rust-numpy's TypeError. What matters here is that it is an ordinary
    # exception, never a panic.
    with pytest.raises(BaseException) as info:
        BAD_TYPES[name]()
    assert info.type in (TypeError, ValueError), f"{name}: {info.type.__mro__}"


def _layouts(a, fortran=False):
    """The same (N,3) values in non-C-contiguous layouts (Fortran-ordered ones apart, see below)."""
    if fortran:
        yield "fortran", np.asfortranarray(a)
        yield "transposed", np.ascontiguousarray(a.T).T
        return
    yield "reversed columns", np.ascontiguousarray(a[:, ::-1])[:, ::-1]
    wide = np.zeros((len(a), 6), F32)
    wide[:, ::2] = a
    yield "strided columns", wide[:, ::2]
    tall = np.zeros((2 * len(a), 3), F32)
    tall[::2] = a
    yield "strided rows", tall[::2]
    yield "reversed rows", np.ascontiguousarray(a[::-1])[::-1]


def _same(x, y):
    if isinstance(x, tuple | list):
        assert type(y) is type(x) and len(x) == len(y)
        for a, b in zip(x, y, strict=True):
            _same(a, b)
    elif isinstance(x, np.ndarray):
        np.testing.assert_array_equal(x, y)
    else:
        assert x == y or (x != x and y != y)


def _layout_calls():
    rng = np.random.default_rng(7)
    a = make_cloud(rng, 300, "blobs", 0.1)
    fg = rng.random(300) < 0.3
    labels = rng.integers(-1, 4, 300).astype(np.int32)
    calls = {
        "voxel": lambda p: _core.voxel_downsample(p, 0.1),
        "voxel labeled": lambda p: _core.voxel_downsample_labeled(p, fg, 0.1),
        "ransac": lambda p: _core.fit_plane_ransac(p, 0.1, 50, 1),
        "keep mask": lambda p: _core.ground_keep_mask(p, (0.0, 0.0, 1.0), 0.1, 0.5, 0.2),
        "remove ground": lambda p: _core.remove_ground(p, (0.0, 0.0, 1.0), 0.1, 0.5, 0.2),
        "grow": lambda p: _core.grow_clusters(p, fg, 0.15, 0.5),
        "boxes": lambda p: _core.cluster_boxes(p, labels, 4, "min_area"),
        "yaw_box": lambda p: _core.yaw_box(p, "pca"),
        "grow_near": lambda p: _core.grow_near(p, tuple(a[0]), (0.5, 0.5, 0.5), 0.3, 0.1, 0.15),
        "nearest": lambda p: _core.PointGrid(p, 0.2).nearest_within(p[::-1], 0.2),
        "within": lambda p: _core.PointGrid(p, 0.2).within(p[:50], 0.3),
        "background": lambda p: [
            (m := _core.BackgroundModel()).process(p, 0.0),
            m.process(p + F32(0.05), 1.0),
            m.points(),
            m.probabilities(),
        ],
    }
    return a, fg, labels, calls


def test_non_contiguous_inputs_give_the_same_answers():
    a, fg, labels, calls = _layout_calls()
    for what, f in calls.items():
        want = f(a)
        for name, b in _layouts(a):
            np.testing.assert_array_equal(b, a)
            assert not b.flags["C_CONTIGUOUS"], name
            try:
                _same(f(b), want)
            except AssertionError as e:
                raise AssertionError(f"{what}, {name} layout: {e}") from None
    # Non-contiguous masks and labels too.
    wide_fg = np.zeros(600, bool)
    wide_fg[::2] = fg
    _same(_core.grow_clusters(a, wide_fg[::2], 0.15, 0.5), _core.grow_clusters(a, fg, 0.15, 0.5))
    _same(_core.voxel_downsample_labeled(a, wide_fg[::2], 0.1), _core.voxel_downsample_labeled(a, fg, 0.1))
    wide_l = np.zeros(600, np.int32)
    wide_l[::2] = labels
    _same(_core.cluster_boxes(a, wide_l[::2], 4), _core.cluster_boxes(a, labels, 4))


@pytest.mark.parametrize(
    "kernel",
    [
        "voxel",
        "voxel labeled",
        "ransac",
        "keep mask",
        "remove ground",
        "grow",
        "boxes",
        "yaw_box",
        "grow_near",
        "nearest",
        "within",
        "background",
    ],
)
def test_fortran_ordered_inputs_give_the_same_answers(kernel):
    # PyReadonlyArray2::as_slice() also succeeds for Fortran-contiguous arrays; borrowing that memory as
    # rows once read an (N,3) Fortran-ordered array (np.asfortranarray(a), b.T of a (3,N) b) column-major.
    a, _, _, calls = _layout_calls()
    want = calls[kernel](a)
    for name, b in _layouts(a, fortran=True):
        np.testing.assert_array_equal(b, a)
        assert b.flags["F_CONTIGUOUS"] and not b.flags["C_CONTIGUOUS"], name
        _same(calls[kernel](b), want)


def test_background_probabilities_stay_at_most_one():
    # "nearest": a new point starts at θ = min(fade_in·Δt, 1): after a gap Δt > 1/fade_in it once kept θ > 1.
    m = _core.BackgroundModel(corr_dist=0.1, threshold=0.5, fade_in=0.2, fade_out=0.0, initial_probability=0.6,
                              matching="nearest")
    m.process(f32([[0, 0, 0]]), 0.0)
    m.process(f32([[1, 1, 1]]), 6.0)  # a new point: θ = 0.2 * 6 = 1.2
    assert np.all(m.probabilities() <= 1.0), m.probabilities()
    # "reference" keeps 1.2 as the reference code does, until the point's first update caps it.
    m = _core.BackgroundModel(corr_dist=0.1, threshold=0.5, fade_in=0.2, fade_out=0.0, initial_probability=0.6)
    m.process(f32([[0, 0, 0]]), 0.0)
    m.process(f32([[1, 1, 1]]), 6.0)
    np.testing.assert_allclose(np.sort(m.probabilities()), [0.6, 1.2], atol=1e-6)
    m.process(f32([[1, 1, 1]]), 7.0)
    np.testing.assert_allclose(np.sort(m.probabilities()), [0.6, 1.0], atol=1e-6)


def test_outputs_are_fresh_writable_arrays():
    a = make_cloud(np.random.default_rng(1), 50, "blobs", 0.1)
    out = _core.voxel_downsample(a, 0.1)
    assert out.flags["C_CONTIGUOUS"] and out.flags["WRITEABLE"] and out.flags["OWNDATA"] in (True, False)
    out[:] = 0
    assert np.any(_core.voxel_downsample(a, 0.1) != 0)
    m = _core.BackgroundModel()
    m.process(a, 0.0)
    pts = m.points()
    pts[:] = 99
    assert not np.any(m.points() == 99)


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(0, 4), st.floats(0.02, 0.3))
def test_radius_outlier_mask_matches_neighbour_counts(seed, k, radius):
    rng = np.random.default_rng(seed)
    pts = rng.uniform(0, 1, (300, 3)).astype(np.float32)
    d2 = ((pts[:, None, :] - pts[None, :, :]) ** 2).sum(-1)
    neighbours = (d2 <= np.float32(radius) * np.float32(radius)).sum(1) - 1
    keep = _core.radius_outlier_mask(pts, radius, k)
    # Pairs at exactly the radius are measure-zero in random clouds; compare away from the boundary.
    near_edge = (np.abs(np.sqrt(d2) - radius) < 1e-5).any(1)
    np.testing.assert_array_equal(keep[~near_edge], (neighbours > k - 1)[~near_edge] if k else True)
