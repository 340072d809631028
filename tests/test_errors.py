"""Equations 2-5 (rptrack.tracking.errors) against hand-computed values and their properties."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rptrack.tracking.errors import (
    aspect_error,
    continuous_error,
    distance_error,
    sorted_dims,
    static_error,
    volume_error,
)

TURTLEBOT = (0.36, 0.354, 0.354)
BOX = (0.3, 0.3, 0.2)

# Hand arithmetic for TURTLEBOT (A) against BOX (B). Sorted: A = (0.36, 0.354, 0.354), B = (0.3, 0.3, 0.2).
A_RATIO = 0.354 / 0.36  # A2/A1 = A3/A1 = 0.98333...
B2_RATIO = 0.3 / 0.3  # 1
B3_RATIO = 0.2 / 0.3  # 0.6667
E_A = math.sqrt((A_RATIO - B2_RATIO) ** 2 + (A_RATIO - B3_RATIO) ** 2)  # sqrt(0.000278 + 0.100278) = 0.3171
V_A = 0.36 * 0.354 * 0.354  # 0.04511376
V_B = 0.3 * 0.3 * 0.2  # 0.018
E_V = abs(V_A / V_B - 1) / 3  # |2.50632 - 1| / 3 = 0.50211


def test_hand_values_constants_are_what_the_comments_say():
    assert E_A == pytest.approx(0.317105, abs=1e-6)
    assert E_V == pytest.approx(0.502107, abs=1e-6)


def test_aspect_error_hand_computed():
    assert aspect_error(TURTLEBOT, BOX) == pytest.approx(E_A, rel=1e-12)


def test_volume_error_hand_computed():
    assert volume_error(TURTLEBOT, BOX) == pytest.approx(E_V, rel=1e-12)
    # Other direction: |V_B/V_A - 1| / 3 = |0.39899 - 1| / 3 = 0.20034, not the same.
    assert volume_error(BOX, TURTLEBOT) == pytest.approx(abs(V_B / V_A - 1) / 3, rel=1e-12)
    assert volume_error(BOX, TURTLEBOT) == pytest.approx(0.200337, abs=1e-6)


def test_distance_error_hand_computed():
    # 3-4-12 -> 13
    assert distance_error([1.0, 2.0, 3.0], [4.0, 6.0, 15.0]) == pytest.approx(13.0)


def test_static_error_reference_weights():
    # (3 E_a + 1 * |V_A/V_B - 1|) / 4 with |V_A/V_B - 1| = 3 E_v  ->  3/4 (E_a + E_v)
    expected = (3 * E_A + abs(V_A / V_B - 1)) / 4
    assert static_error(TURTLEBOT, BOX) == pytest.approx(expected, rel=1e-12)
    assert static_error(TURTLEBOT, BOX) == pytest.approx(0.75 * (E_A + E_V), rel=1e-12)
    assert static_error(TURTLEBOT, BOX) == pytest.approx(0.614409, abs=1e-6)


def test_continuous_error_reference_weights():
    pa, pb = np.array([0.0, 0.0, 0.0]), np.array([0.3, 0.4, 0.0])  # E_d = 0.5
    expected = (3 * E_A + abs(V_A / V_B - 1) + 3 * 0.5) / 7
    assert continuous_error(TURTLEBOT, pa, BOX, pb) == pytest.approx(expected, rel=1e-12)
    assert continuous_error(TURTLEBOT, pa, BOX, pb) == pytest.approx(3 / 7 * (E_A + E_V + 0.5), rel=1e-12)


def test_sorted_dims_clamps_and_sorts():
    np.testing.assert_array_equal(sorted_dims([0.01, 0.5, 0.2]), [0.5, 0.2, 0.05])
    np.testing.assert_array_equal(sorted_dims([0.0, -1.0, 0.3], min_dim=0.1), [0.3, 0.1, 0.1])
    # Broadcasts over leading axes.
    out = sorted_dims(np.array([[1.0, 3.0, 2.0], [0.0, 0.0, 0.0]]))
    np.testing.assert_array_equal(out, [[3.0, 2.0, 1.0], [0.05, 0.05, 0.05]])


@pytest.mark.parametrize("min_dim", [0.0, -0.1, math.nan])
def test_sorted_dims_rejects_bad_min_dim(min_dim):
    with pytest.raises(ValueError):
        sorted_dims([1.0, 1.0, 1.0], min_dim=min_dim)


def test_sorted_dims_rejects_bad_shape():
    with pytest.raises(ValueError):
        sorted_dims([1.0, 1.0])


def test_clamping_applies_in_errors():
    # A flat box (zero height) is compared as if its height were min_dim = 0.05.
    flat = (0.4, 0.2, 0.0)
    clamped = (0.4, 0.2, 0.05)
    assert aspect_error(flat, BOX) == pytest.approx(aspect_error(clamped, BOX))
    # Volume 0.4*0.2*0.05 = 0.004 against 0.018: |0.2222 - 1| / 3 = 0.25926
    assert volume_error(flat, BOX) == pytest.approx(abs(0.004 / 0.018 - 1) / 3)
    assert np.isfinite(static_error(flat, (0.0, 0.0, 0.0)))


def test_dimension_order_does_not_matter():
    for perm in [(0, 1, 2), (2, 1, 0), (1, 2, 0), (1, 0, 2)]:
        a = tuple(TURTLEBOT[i] for i in perm)
        b = tuple(BOX[i] for i in reversed(perm))
        assert aspect_error(a, b) == pytest.approx(E_A, rel=1e-12)
        assert volume_error(a, b) == pytest.approx(E_V, rel=1e-12)


def test_identical_boxes_have_zero_error():
    p = np.array([1.0, -2.0, 0.5])
    assert aspect_error(TURTLEBOT, TURTLEBOT) == 0
    assert volume_error(TURTLEBOT, TURTLEBOT) == 0
    assert static_error(TURTLEBOT, TURTLEBOT) == 0
    assert continuous_error(TURTLEBOT, p, TURTLEBOT, p) == 0


def test_aspect_error_is_scale_invariant_volume_error_is_not():
    big = tuple(2 * d for d in BOX)
    assert aspect_error(big, BOX) == pytest.approx(0, abs=1e-12)
    assert volume_error(big, BOX) == pytest.approx(7 / 3)  # |8 - 1| / 3


def test_broadcast_matches_scalar_calls():
    rng = np.random.default_rng(0)
    a = rng.uniform(0.01, 2, size=(5, 1, 3))
    b = rng.uniform(0.01, 2, size=(1, 4, 3))
    pa = rng.normal(size=(5, 1, 3))
    pb = rng.normal(size=(1, 4, 3))
    m = continuous_error(a, pa, b, pb)
    assert m.shape == (5, 4)
    for i in range(5):
        for j in range(4):
            assert m[i, j] == pytest.approx(continuous_error(a[i, 0], pa[i, 0], b[0, j], pb[0, j]), rel=1e-12)


dim = st.floats(min_value=0.0, max_value=10.0, allow_nan=False)
dims3 = st.tuples(dim, dim, dim)
coord = st.floats(min_value=-100.0, max_value=100.0, allow_nan=False)
point = st.tuples(coord, coord, coord)


@settings(max_examples=200, deadline=None)
@given(dims3, dims3, point, point)
def test_errors_are_non_negative_and_finite(a, b, pa, pb):
    for value in (aspect_error(a, b), volume_error(a, b), distance_error(pa, pb), static_error(a, b),
                  continuous_error(a, pa, b, pb)):
        assert np.isfinite(value)
        assert value >= 0


@settings(max_examples=200, deadline=None)
@given(dims3, dims3, point, point)
def test_symmetry(a, b, pa, pb):
    # E_a compares each box's own ratios (X2/X1, X3/X1), so it is symmetric; E_d obviously is.
    assert aspect_error(a, b) == pytest.approx(aspect_error(b, a), abs=1e-12)
    assert distance_error(pa, pb) == pytest.approx(distance_error(pb, pa), abs=1e-12)


@settings(max_examples=200, deadline=None)
@given(dims3, dims3)
def test_aspect_error_bounded(a, b):
    # Both ratios lie in (0, 1], so each difference is below 1.
    assert aspect_error(a, b) < math.sqrt(2)


@settings(max_examples=200, deadline=None)
@given(dims3, st.permutations([0, 1, 2]), dims3)
def test_permutation_invariance(a, perm, b):
    ap = tuple(a[i] for i in perm)
    assert aspect_error(ap, b) == pytest.approx(aspect_error(a, b), abs=1e-12)
    assert volume_error(ap, b) == pytest.approx(volume_error(a, b), rel=1e-12)


def test_volume_error_is_not_symmetric():
    # Larger-than-reference is penalised without bound, smaller by at most 1/3.
    assert volume_error((1.0, 1.0, 1.0), (0.5, 0.5, 0.5)) == pytest.approx(7 / 3)
    assert volume_error((0.5, 0.5, 0.5), (1.0, 1.0, 1.0)) == pytest.approx(0.875 / 3)


positive = st.floats(min_value=1e-4, max_value=10.0, allow_nan=False)


@settings(max_examples=500, deadline=None)
@given(st.tuples(positive, positive, positive), st.tuples(positive, positive, positive), point, point,
       st.sampled_from(["array", "tuple", "float32"]))
def test_one_box_path_gives_the_array_paths_bits(a, b, pa, pb, kind):
    """One box against one box takes a plain-float path (the tracker makes dozens of such comparisons a frame);
    it must give exactly what the broadcasting path gives, whatever form the numbers come in."""
    conv = {"array": np.asarray, "tuple": tuple, "float32": lambda v: np.asarray(v, np.float32)}[kind]
    one_a, one_pa = conv(a), conv(pa)
    # The broadcasting path, forced with a leading axis of one box.
    wide_a, wide_pa = np.asarray(one_a, np.float64)[None], np.asarray(one_pa, np.float64)[None]
    assert static_error(one_a, b) == static_error(wide_a, b)[0]
    assert continuous_error(one_a, one_pa, b, pb) == continuous_error(wide_a, wide_pa, b, pb)[0]
    assert isinstance(static_error(one_a, b), np.float64)


def test_one_box_path_leaves_non_finite_boxes_to_the_array_path():
    assert np.isnan(static_error((np.nan, 0.3, 0.3), TURTLEBOT))
    assert static_error((np.inf, 0.3, 0.3), TURTLEBOT) == static_error(np.array([[np.inf, 0.3, 0.3]]), TURTLEBOT)[0]
    with pytest.raises(ValueError, match="min_dim"):
        static_error(BOX, TURTLEBOT, min_dim=0.0)


_SIDE = st.floats(0.0, 5.0)
_AT = st.floats(-10.0, 10.0)
_BOXES = st.lists(st.tuples(st.tuples(_SIDE, _SIDE, _SIDE), st.tuples(_AT, _AT, _AT)), min_size=1, max_size=6)


@settings(max_examples=300, deadline=None)
@given(_BOXES, _BOXES, st.sampled_from([0.05, 0.01, 0.3]))
def test_native_matrices_equal_the_broadcast_numpy_errors_bit_for_bit(a, b, min_dim):
    """``_core.box_errors`` (continuous_error_matrix / static_error_matrix) against the NumPy equations
    broadcast over every pair: the same bits, including clamped flat sides."""
    from rptrack.tracking.errors import continuous_error_matrix, static_error_matrix

    da, ca = np.array([x[0] for x in a]), np.array([x[1] for x in a])
    db, cb = np.array([x[0] for x in b]), np.array([x[1] for x in b])
    assert np.array_equal(continuous_error_matrix(da, ca, db, cb, min_dim),
                          continuous_error(da[:, None], ca[:, None], db[None], cb[None], min_dim))
    assert np.array_equal(static_error_matrix(da, db, min_dim), static_error(da[:, None], db[None], min_dim))


def test_native_matrices_fall_back_for_non_finite_boxes():
    from rptrack.tracking.errors import continuous_error_matrix

    da = np.array([[0.3, 0.2, 0.1], [np.nan, 0.2, 0.1]])
    got = continuous_error_matrix(da, np.zeros((2, 3)), np.array([[0.3, 0.2, 0.1]]), np.zeros((1, 3)))
    assert got[0, 0] == 0.0 and np.isnan(got[1, 0])
    with pytest.raises(ValueError, match="centres of both"):
        from rptrack import _core
        _core.box_errors(da[:1], da[:1], 0.05, np.zeros((1, 3)), None)
