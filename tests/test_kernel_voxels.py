"""Voxel grids and the point grid against brute-force references.

The references (tests/kernel_refs.py) reproduce the kernels' float32 arithmetic where a decision depends on it,
so results are compared exactly, not only approximately.
"""

import numpy as np
from hypothesis import assume, given
from hypothesis import strategies as st

from kernel_refs import F32, KINDS, SEEDS, SETTINGS, d2_to, f32, make_cloud, ref_voxel, ref_voxel_slots
from rptrack import _core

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


@SETTINGS
@given(seed=SEEDS, n=st.integers(0, 300), kind=KINDS, leaf=st.floats(0.02, 1.0))
def test_voxel_slots_name_each_points_voxel(seed, n, kind, leaf):
    rng = np.random.default_rng(seed)
    pts = make_cloud(rng, n, kind, leaf)
    cent, slots = _core.voxel_downsample_slots(pts, leaf)
    np.testing.assert_array_equal(cent, _core.voxel_downsample(pts, leaf))
    want, k = ref_voxel_slots(pts, leaf)
    assert slots.dtype == np.uint32 and len(cent) == k
    np.testing.assert_array_equal(slots, want)
    # Each centroid is the mean of the points its slot names.
    for v in range(k):
        np.testing.assert_allclose(pts[slots == v].astype(np.float64).mean(axis=0), cent[v], rtol=0, atol=1e-5)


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
