"""Poses between smoothed ones at frames that showed the robot only in part (tracking.interpolate)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rptrack.tracking.interpolate import between
from rptrack.types import Pose


def _pose(t, position, velocity=None, yaw=0.0):
    return Pose(stamp=t, robot="r", position=np.asarray(position, float), yaw=yaw, dims=np.ones(3),
                velocity=None if velocity is None else np.asarray(velocity, float))


def test_a_constant_acceleration_path_is_reproduced_exactly():
    # p(t) = p0 + v0 t + a t^2 / 2 is a cubic: the Hermite curve through the ends' positions and velocities is it.
    p0, v0, a = np.array([1.0, 2.0, 0.5]), np.array([0.3, -0.2, 0.8]), np.array([0.5, 0.1, -1.0])

    def at(t):
        return _pose(t, p0 + v0 * t + 0.5 * a * t * t, v0 + a * t)

    out = between([at(0.0), at(0.8)], [0.2, 0.5], max_gap=1.0)
    assert [p.stamp for p in out] == [0.0, 0.2, 0.5, 0.8]
    for p in out[1:3]:
        np.testing.assert_allclose(p.position, at(p.stamp).position, atol=1e-12)
        np.testing.assert_allclose(p.velocity, at(p.stamp).velocity, atol=1e-12)
        assert p.extra == {"interpolated": True} and p.n_points == 0


def test_nothing_is_extrapolated_nor_bridged_over_a_long_gap_and_measured_stamps_stay():
    poses = [_pose(1.0, [0, 0, 0], [0, 0, 0]), _pose(2.0, [1, 0, 0], [0, 0, 0]), _pose(5.0, [2, 0, 0], [0, 0, 0])]
    out = between(poses, [0.5, 1.0, 1.5, 3.0, 6.0], max_gap=2.0)
    assert [p.stamp for p in out] == [1.0, 1.5, 2.0, 5.0]  # 0.5 and 6.0 outside, 3.0 in a 3 s gap, 1.0 measured
    assert out[1].position[0] == pytest.approx(0.5)  # standing at both ends: halfway, as the smoothstep has it


def test_the_heading_takes_the_shorter_arc_and_stays_unknown_where_an_end_is():
    a, b = _pose(0.0, [0, 0, 0], yaw=math.radians(170)), _pose(1.0, [0, 0, 0], yaw=math.radians(-170))
    (mid,) = [p for p in between([a, b], [0.5], 2.0) if p.stamp == 0.5]
    assert abs(abs(mid.yaw) - math.pi) < 1e-9
    c = _pose(2.0, [0, 0, 0], yaw=float("nan"))
    (unknown,) = [p for p in between([b, c], [1.5], 2.0) if p.stamp == 1.5]
    assert math.isnan(unknown.yaw)
    # Without velocities (no motion filter), positions are interpolated linearly.
    d, e = _pose(0.0, [0, 0, 0]), _pose(1.0, [1, 2, 3])
    (lin,) = [p for p in between([d, e], [0.25], 2.0) if p.stamp == 0.25]
    np.testing.assert_allclose(lin.position, [0.25, 0.5, 0.75])
