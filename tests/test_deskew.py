"""Motion compensation: the kernel against a slow reference, the per-point times through integration and
the sensor rig, and the whole pipeline on a swept LiDAR (tracking.deskew)."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

from rptrack import Tracker, TrackerConfig, _core
from rptrack.sensors.integration import Merged, ScanIntegrator
from rptrack.sensors.rig import SensorRig
from rptrack.types import RobotModel

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benches"))


def _reference(points, times, centers, velocities, radii):
    """Point by point: the nearest robot whose path at the point's own time passes within its radius."""
    out = points.astype(np.float64).copy()
    for i, (p, t) in enumerate(zip(points.astype(np.float64), times.astype(np.float64), strict=True)):
        best, best_d = None, np.inf
        for c, v, r in zip(centers, velocities, radii, strict=True):
            d = np.linalg.norm(p - (c + v * t))
            if d <= r and d < best_d:
                best, best_d = v, d
        if best is not None:
            out[i] = p - best * t
    return out.astype(np.float32)


def test_the_kernel_moves_exactly_the_points_on_each_path_as_the_slow_reference_does():
    rng = np.random.default_rng(3)
    pts = rng.uniform([-2, -2, 0], [2, 2, 2], (3000, 3)).astype(np.float32)
    times = rng.uniform(-0.5, 0.0, 3000).astype(np.float32)
    centers = np.array([[0.0, 0.0, 1.0], [1.0, 1.0, 0.5]])
    velocities = np.array([[1.0, 0.0, 0.0], [0.0, -0.5, 0.3]])
    radii = np.array([0.5, 0.4])
    out, moved = _core.deskew(pts, times, centers, velocities, radii)
    ref = _reference(pts, times, centers, velocities, radii)
    np.testing.assert_allclose(out, ref, atol=1e-6)
    assert moved == int(np.any(ref != pts, axis=1).sum()) > 50


def test_a_smeared_streak_collapses_onto_the_robot_at_the_stamp():
    # A 0.2 m cube moving at 1 m/s in x, measured over 0.5 s: 0.7 m long in the cloud, 0.2 m after.
    rng = np.random.default_rng(0)
    times = rng.uniform(-0.5, 0.0, 2000).astype(np.float32)
    body = rng.uniform(-0.1, 0.1, (2000, 3))
    pts = (body + np.c_[1.0 * times, np.zeros(2000), np.full(2000, 0.5)]).astype(np.float32)
    out, moved = _core.deskew(pts, times, np.array([[0.0, 0.0, 0.5]]), np.array([[1.0, 0.0, 0.0]]),
                              np.array([0.3]))
    assert moved == 2000
    assert np.ptp(pts[:, 0]) > 0.65 and np.ptp(out[:, 0]) < 0.2 + 1e-5


def test_the_kernel_refuses_bad_arguments_clearly():
    pts = np.zeros((3, 3), np.float32)
    one = (np.zeros((1, 3)), np.zeros((1, 3)), np.array([0.1]))
    with pytest.raises(ValueError, match="times has 2 entries for 3 points"):
        _core.deskew(pts, np.zeros(2, np.float32), *one)
    with pytest.raises(ValueError, match="times must be finite"):
        _core.deskew(pts, np.array([0, np.nan, 0], np.float32), *one)
    with pytest.raises(ValueError, match="one row per robot"):
        _core.deskew(pts, np.zeros(3, np.float32), np.zeros((2, 3)), np.zeros((1, 3)), np.array([0.1]))
    with pytest.raises(ValueError, match="radii not negative"):
        _core.deskew(pts, np.zeros(3, np.float32), np.zeros((1, 3)), np.zeros((1, 3)), np.array([-1.0]))


def test_merged_clouds_say_when_each_point_was_measured():
    pts = [np.full((4, 3), i, np.float32) for i in range(3)]
    integ = ScanIntegrator(0.2)
    for i, p in enumerate(pts):  # per-point times: each message sweeps the next 0.1 s
        merged = integ.push(p, 0.1 * i, 0.1 * i + np.array([0.0, 0.025, 0.05, 0.075]))
    assert isinstance(merged, Merged)
    cloud, stamp = merged  # unpacks as before
    expect = np.r_[0.1 + np.array([0.0, 0.025, 0.05, 0.075]), 0.2 + np.array([0.0, 0.025, 0.05, 0.075])] - stamp
    np.testing.assert_allclose(merged.times, expect, atol=1e-6)
    assert abs(float(np.mean(merged.times))) < 1e-6  # stamped at the points' mean time
    # Without per-point times each point counts at the middle of its message's sweep (period 0.1 s).
    integ = ScanIntegrator(0.2)
    assert integ.push(pts[0], 0.0) is None
    integ.push(pts[1], 0.1)
    merged = integ.push(pts[2], 0.2)
    np.testing.assert_allclose(merged.times, np.r_[np.full(4, 0.15), np.full(4, 0.25)] - merged.stamp, atol=1e-6)


def test_the_rig_keeps_each_sensors_times_relative_to_the_main_stamp():
    rig = SensorRig(["/a", "/b"], {"/a": np.eye(4), "/b": np.eye(4)}, refine=False)
    assert rig.push("/b", np.ones((2, 3), np.float32), 1.02) == []  # no times: its points count at 1.02
    (merged,) = rig.push("/a", np.zeros((3, 3), np.float32), 1.0, np.array([-0.01, 0.0, 0.01], np.float32))
    cloud, stamp = merged
    assert stamp == 1.0 and len(cloud) == 5
    np.testing.assert_allclose(merged.times, [-0.01, 0.0, 0.01, 0.02, 0.02], atol=1e-6)
    (plain,) = SensorRig(["/a"], {"/a": np.eye(4)}).push("/a", np.zeros((3, 3), np.float32), 2.0)
    assert plain.times is None


def test_the_tracker_checks_the_times_and_drops_them_with_non_finite_rows():
    tracker = Tracker([RobotModel("r", 0.3, 0.3, 0.3)], TrackerConfig())
    pts = np.zeros((4, 3), np.float32)
    with pytest.raises(ValueError, match="times has 3 entries for 4 points"):
        tracker.process(pts, 0.0, np.zeros(3, np.float32))
    pts[1] = np.nan
    tracker.process(pts, 0.1, np.array([0.0, 0.0, np.inf, 0.0], np.float32))  # rows 1 and 2 dropped, no error


def test_a_swept_lidar_tracks_a_moving_robot_without_its_smear():
    """A 32-beam LiDAR sweeps for 0.1 s: a Turtlebot driving past at 0.5-1 m/s is smeared by several
    centimetres along its path; moving its points by the filtered velocity removes most of that error."""
    from bench_accuracy import run
    from rptrack.sim.scenarios import make_scenario

    sc = make_scenario("spinning_turtlebot_circle", duration=30)
    on = run(sc, "default")[0][0]
    off = run(sc, "default", {"tracking": {"motion_compensation": False}})[0][0]
    assert on["tracked_offline"] >= off["tracked_offline"] - 0.01
    assert on["rmse_offline"] < 0.6 * off["rmse_offline"], (on["rmse_offline"], off["rmse_offline"])
    assert on["rmse_offline"] < 0.01 and on["rmse_live"] < 0.01
