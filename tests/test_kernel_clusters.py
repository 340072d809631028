"""Region growing, yaw-only boxes and grow_near against slow references.

The references (tests/kernel_refs.py) reproduce the kernels' float32 arithmetic where a decision depends on it,
so results are compared exactly, not only approximately.
"""

import math

import numpy as np
import pytest
from hypothesis import assume, given
from hypothesis import strategies as st

from kernel_refs import (
    F32,
    HALF_PI_F32,
    KINDS,
    SEEDS,
    SETTINGS,
    area_at,
    box_frame,
    d2_matrix,
    d2_to,
    f32,
    make_cloud,
    ref_components_bfs,
    ref_voxel,
    wrap_half_turn,
)
from rptrack import _core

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
