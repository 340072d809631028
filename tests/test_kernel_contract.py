"""The kernels' argument checks, memory layouts and outputs.

The references (tests/kernel_refs.py) reproduce the kernels' float32 arithmetic where a decision depends on it,
so results are compared exactly, not only approximately.
"""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from kernel_refs import F32, f32, make_cloud
from rptrack import _core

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
