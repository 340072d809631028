"""Model-aware centring and heading resolution, against hand-computed cases."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rptrack.pipeline.model_fit import HeadingEstimator, angle_diff, place_model, view_direction
from rptrack.types import RobotModel


def test_view_direction_is_the_mean_unit_ray_and_cancels_for_opposite_sensors():
    d = view_direction([2.0, 0.0, 0.0], [[0.0, 0.0, 0.0]])
    np.testing.assert_allclose(d, [1.0, 0.0, 0.0])
    d = view_direction([0.0, 0.0, 0.0], [[-3.0, 0.0, 0.0], [3.0, 0.0, 0.0]])
    np.testing.assert_allclose(d, [0.0, 0.0, 0.0], atol=1e-12)
    assert view_direction([0, 0, 0], None) is None
    assert view_direction([0, 0, 0], np.zeros((0, 3))) is None


def test_a_box_seen_from_one_side_is_completed_away_from_the_sensor():
    # Seen from -x: only the first 0.2 m of a 0.5 m long robot; its centre is 0.15 m further along +x.
    c = place_model([1.1, 0.0, 0.2], [0.2, 0.4, 0.4], 0.0, [0.5, 0.4, 0.4], [1.0, 0.0, 0.0])
    np.testing.assert_allclose(c, [1.25, 0.0, 0.2])
    # Seen from +x the missing part lies toward -x.
    c = place_model([1.1, 0.0, 0.2], [0.2, 0.4, 0.4], 0.0, [0.5, 0.4, 0.4], [-1.0, 0.0, 0.0])
    np.testing.assert_allclose(c, [0.95, 0.0, 0.2])


def test_seen_from_above_the_missing_bottom_moves_the_centre_down():
    d = np.array([1.0, 0.0, -1.0]) / math.sqrt(2)  # 45 degrees down
    c = place_model([0.0, 0.0, 1.0], [0.5, 0.5, 0.1], 0.0, [0.5, 0.5, 0.3], d)
    np.testing.assert_allclose(c, [0.0, 0.0, 0.9])


def test_complete_or_larger_boxes_and_perpendicular_views_do_not_move():
    for dims in ([0.5, 0.4, 0.4], [0.7, 0.5, 0.5]):
        np.testing.assert_allclose(place_model([1, 2, 0.2], dims, 0.3, [0.5, 0.4, 0.4], [1.0, 0, 0]), [1, 2, 0.2])
    np.testing.assert_allclose(place_model([1, 2, 0.2], [0.2, 0.4, 0.4], 0.0, [0.5, 0.4, 0.4], [0, 1.0, 0]),
                               [1, 2, 0.2])
    np.testing.assert_allclose(place_model([1, 2, 0.2], [0.2, 0.4, 0.4], 0.0, [0.5, 0.4, 0.4], None), [1, 2, 0.2])


def test_shift_follows_a_rotated_box_and_fades_toward_the_perpendicular():
    yaw = math.radians(30)
    u = np.array([math.cos(yaw), math.sin(yaw), 0.0])
    c = place_model([0, 0, 0], [0.2, 0.4, 0.4], yaw, [0.5, 0.4, 0.4], u)
    np.testing.assert_allclose(c, 0.15 * u, atol=1e-12)
    # 10 degrees off the perpendicular with full shift from 20: half the missing part's half.
    d = np.array([math.sin(math.radians(10)), math.cos(math.radians(10)), 0.0])
    c = place_model([0, 0, 0], [0.2, 0.4, 0.4], 0.0, [0.5, 0.4, 0.4], d, full_shift_angle=20.0)
    expected = 0.15 * math.sin(math.radians(10)) / math.sin(math.radians(20))
    np.testing.assert_allclose(c, [expected, 0, 0], atol=1e-12)


ROUND = RobotModel("round", 0.36, 0.354, 0.354)
LONG = RobotModel("long", 0.8, 0.4, 0.3)


def test_a_round_robot_takes_its_heading_from_motion_and_holds_it_when_still():
    rng = np.random.default_rng(0)
    est = HeadingEstimator(ROUND)
    assert est.update(rng.uniform(-3, 3), [0.36, 0.35, 0.35], None) is None  # nothing known yet
    for _ in range(20):
        h = est.update(rng.uniform(-3, 3), [0.36, 0.35, 0.35], [0.3, 0.0, 0.0])
        assert h == pytest.approx(0.0)
    assert not est.box_trusted  # random box yaws never agree with the motion
    assert est.update(1.0, [0.36, 0.35, 0.35], [0.0, 0.0, 0.0]) is None  # still: no measurement ...
    assert est.heading == pytest.approx(0.0)  # ... and the heading is kept for continuity
    # Driving backward (motion opposite the heading) keeps the heading; a 90-degree turn takes the new one.
    assert est.update(1.0, [0.36, 0.35, 0.35], [-0.3, 0.0, 0.0]) == pytest.approx(0.0)
    assert est.update(1.0, [0.36, 0.35, 0.35], [0.0, 0.3, 0.0]) == pytest.approx(math.pi / 2)


def test_a_rectangular_robot_resolves_90_degrees_by_its_model_and_180_by_motion():
    est = HeadingEstimator(LONG)
    heading = math.radians(40)
    v = [0.3 * math.cos(heading), 0.3 * math.sin(heading), 0.0]
    # The box's first axis is across the robot (its yaw is 90 degrees off, its dims swapped).
    for _ in range(10):
        h = est.update(heading + math.pi / 2, [0.4, 0.8, 0.3], v)
    assert est.box_trusted
    assert angle_diff(h, heading) == pytest.approx(0.0, abs=1e-9)
    # Standing still and turning in place by 20 degrees: the box alone follows it, continuity keeps the side.
    h = est.update(heading + math.radians(20) - math.pi / 2, [0.4, 0.8, 0.3], [0, 0, 0])
    assert angle_diff(h, heading + math.radians(20)) == pytest.approx(0.0, abs=1e-9)
    # The model's length lies along the box axis nearest the heading.
    np.testing.assert_allclose(est.model_extents(h), [0.8, 0.4, 0.3])
    np.testing.assert_allclose(est.model_extents(h + math.pi / 2), [0.4, 0.8, 0.3])


def test_a_partial_box_does_not_resolve_the_90_degree_ambiguity():
    est = HeadingEstimator(LONG)
    est._agree.extend([1.0] * 20)  # learned: the box's axes follow the robot
    est.heading = math.radians(85)
    # Only a 0.15 m sliver is seen: the box could be either side; continuity picks the axis nearest 85 deg.
    h = est.update(0.0, [0.6, 0.15, 0.3], None)
    assert h == pytest.approx(math.pi / 2)


def test_a_round_robot_backs_up_after_a_short_stop_and_turned_around_after_a_long_one():
    for pause, expected in ((1.0, 0.0), (3.0, math.pi)):
        est = HeadingEstimator(ROUND)
        t = 0.0
        for _ in range(10):
            t += 0.2
            est.update(0.3, [0.36, 0.35, 0.35], [0.3, 0.0, 0.0], stamp=t)
        t += pause
        h = est.update(0.3, [0.36, 0.35, 0.35], [-0.3, 0.0, 0.0], stamp=t)
        assert abs(angle_diff(h, expected)) < 1e-9, pause
