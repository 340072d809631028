"""RANSAC ground planes and the floor cut against NumPy.

The references (tests/kernel_refs.py) reproduce the kernels' float32 arithmetic where a decision depends on it,
so results are compared exactly, not only approximately.
"""

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from kernel_refs import F32, SEEDS, SETTINGS, f32
from rptrack import _core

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
