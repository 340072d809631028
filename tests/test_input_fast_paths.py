"""The reader's fast paths (issue 12: the reader thread shares two cores with the tracker) keep every result.

``valid_points`` answers a cloud with exactly-zero coordinates but no row at the origin (a ToF camera's
centre column) with the cloud itself and no mask; ``RawFilter.mask`` takes the flat finiteness check and
skips subtracting a zero origin. Each is compared with the row-by-row definition.
"""

from __future__ import annotations

import numpy as np
import pytest

from rptrack.config import InputConfig
from rptrack.io.pointcloud2 import SkipFrame, valid_points
from rptrack.pipeline.flying_pixels import RawFilter


def _cloud(n=2000, seed=3):
    rng = np.random.default_rng(seed)
    pts = rng.uniform(-5, 5, (n, 3)).astype(np.float32)
    pts[::7, 0] = 0.0  # a centre column: x exactly 0
    pts[::11, 2] = -0.0
    return pts


def _by_row(pts):
    return np.array([bool(np.isfinite(p).all() and (p != 0).any()) for p in pts])


def test_zero_coordinates_without_origin_rows_are_the_cloud_itself():
    pts = _cloud()
    out, keep = valid_points(pts)
    assert out is pts and keep is None
    assert _by_row(pts).all()


@pytest.mark.parametrize("bad", ["origin", "nan", "inf", "both"])
def test_rows_at_the_origin_or_not_finite_are_dropped_as_row_by_row(bad):
    pts = _cloud()
    if bad in ("origin", "both"):
        pts[[5, 900]] = 0.0
    if bad in ("nan", "both"):
        pts[17, 1] = np.nan
    if bad == "inf":
        pts[33, 2] = np.inf
    out, keep = valid_points(pts)
    expected = _by_row(pts)
    assert not expected.all()
    np.testing.assert_array_equal(keep, expected)
    np.testing.assert_array_equal(out, pts[expected])
    assert out.flags["C_CONTIGUOUS"]
    with pytest.raises(SkipFrame):
        valid_points(np.zeros((4, 3), np.float32))


@pytest.mark.parametrize("origin", [(0.0, 0.0, 0.0), (1.0, -2.0, 0.5)])
@pytest.mark.parametrize("finite", [True, False])
def test_the_range_gate_is_the_row_by_row_one(origin, finite):
    pts = _cloud(seed=9) * 3.0
    if not finite:
        pts[[3, 40]] = np.nan
    raw = RawFilter(InputConfig(max_range=10.0, flying_pixels="off"))
    keep = raw.mask(pts, origin=origin)
    o = np.asarray(origin, np.float32)
    expected = np.array([bool(np.isfinite(p).all() and np.sum((p - o) ** 2, dtype=np.float32) <= 100.0)
                         for p in pts])
    assert 0 < expected.sum() < len(pts)
    np.testing.assert_array_equal(keep, expected)
    assert raw.stats.out_of_range == len(pts) - expected.sum()
