"""A robot's velocity from its own points' times (tracking.own_motion), the validation of a robot seen every other
window (tracking.validation_max_gap), and the fill's window of the neighbouring clouds, for a drone under a
rosette LiDAR (issue 10, items 1, 4 and 5)."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

from rptrack import _core
from rptrack.config import TrackingConfig
from rptrack.tracking.deskew import move, own_movers
from rptrack.tracking.tracks import TrackManager
from rptrack.types import Cluster, RobotModel

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benches"))

TELLO = RobotModel("tello", 0.176, 0.17, 0.043)


def _box_surface(rng, n, dims):
    """``n`` points on the faces of a box of ``dims`` centred at the origin."""
    d = np.asarray(dims, float)
    p = rng.uniform(-0.5, 0.5, (n, 3)) * d
    axis = rng.integers(0, 3, n)
    p[np.arange(n), axis] = np.sign(rng.uniform(-1, 1, n)) * 0.5 * d[axis]
    return p


def _streak(rng, velocity, window=0.2, n=150, at=(2.0, 3.0, 0.4)):
    """A Tello's surface measured at uniform times over ``window`` while it moves at ``velocity``: the points and
    their times relative to the window's middle (the stamp)."""
    t = rng.uniform(-0.5 * window, 0.5 * window, n)
    pts = np.asarray(at) + _box_surface(rng, n, TELLO.dims) + np.outer(t, velocity)
    return pts.astype(np.float32), t.astype(np.float32)


def _cluster_of(points):
    lo, hi = points.min(axis=0), points.max(axis=0)
    return Cluster(center=(0.5 * (lo + hi)).astype(np.float64), dims=(hi - lo).astype(np.float64), yaw=0.0,
                   n_points=len(points))


def test_region_motion_gives_the_least_squares_slope():
    # Points on x = 0.5 + 2 t, y = -t at t = -0.1, 0, 0.1, 0.2: slope (2, -1, 0), mean at t = 0.05.
    t = np.array([-0.1, 0.0, 0.1, 0.2], np.float32)
    pts = np.stack([0.5 + 2 * t, -t, np.zeros(4)], axis=1).astype(np.float32)
    n, t_mean, t_std, mean, v, v_std = _core.region_motion(pts, t, np.zeros((1, 3)), np.ones((1, 3)), np.zeros(1))
    assert n[0] == 4 and t_mean[0] == pytest.approx(0.05)
    assert t_std[0] == pytest.approx(np.std(t.astype(np.float64)), rel=1e-6)
    np.testing.assert_allclose(v[0], [2.0, -1.0, 0.0], atol=1e-6)
    np.testing.assert_allclose(mean[0], [0.6, -0.05, 0.0], atol=1e-6)
    assert np.all(v_std[0] < 1e-5)


def test_a_drone_smeared_by_its_take_off_is_moved_back_to_its_shape():
    rng = np.random.default_rng(0)
    pts, t = _streak(rng, (0.1, 0.0, 0.7))
    cluster = _cluster_of(pts)
    assert cluster.dims[2] > 0.15  # 14 cm of climb over the window on a 4 cm drone
    centers, velocities, radii = own_movers(pts, t, [cluster], [TELLO.dims], max_speed=3.0)
    assert len(centers) == 1
    np.testing.assert_allclose(velocities[0], [0.1, 0.0, 0.7], atol=0.08)
    np.testing.assert_allclose(centers[0], [2.0, 3.0, 0.4], atol=0.02)
    moved, n = move(pts, t, centers, velocities, radii)
    assert n == len(pts)
    assert np.ptp(moved[:, 2]) < TELLO.height + 0.03


def test_static_objects_and_robots_that_fit_as_they_are_are_left_alone():
    rng = np.random.default_rng(1)
    # A static drone-sized object over the same window: no velocity beyond its surface's noise.
    pts, t = _streak(rng, (0.0, 0.0, 0.0))
    tall = _cluster_of(pts)
    tall.dims = tall.dims + np.array([0.0, 0.0, 0.1])  # as if too tall to be the drone as it is
    assert own_movers(pts, t, [tall], [TELLO.dims], max_speed=3.0) == ([], [], [])
    # A robot whose box fits a model as it is is measured as it is, however its times run: a spinning LiDAR's
    # sweep starting on it sees its two halves a sweep apart.
    half = pts[:, 0] < 2.0
    seam = np.where(half, -0.05, 0.05).astype(np.float32)
    assert own_movers(pts, seam, [_cluster_of(pts)], [TELLO.dims], max_speed=3.0) == ([], [], [])
    # A cloud measured at once (no time spread) gives no motion.
    assert own_movers(pts, np.zeros(len(pts), np.float32), [tall], [TELLO.dims], max_speed=3.0) == ([], [], [])


def _drone(x, stamp):
    return Cluster(center=np.array([x, 0.0, 0.5]), dims=np.array(TELLO.dims), yaw=0.0, n_points=40, stamp=stamp)


def _every_other_window(cfg: TrackingConfig, looked: bool) -> bool:
    """Whether a drone seen in every other 0.1 s window is ever reported; ``looked``: the windows between have
    points where it lies (it is missed there) or none (they did not look there)."""
    m = TrackManager(cfg)
    chosen = []
    for k in range(12):
        stamp = 0.1 * k
        frame = [_drone(1.0 + 0.01 * k, stamp)] if k % 2 == 0 else []
        found = m.update(frame, stamp, [TELLO], unseen=lambda tracks: np.full(len(tracks), not looked))
        chosen.append("tello" in found)
    return any(chosen)


@pytest.mark.parametrize("gap, expect", [(None, False), (0.3, True)])
def test_a_drone_seen_every_other_window_is_validated_only_with_the_gap_rule(gap, expect):
    """A rosette's 0.1 s windows show a small drone every other frame: the reference's one missed frame drops
    its track before it is valid; the time rule keeps it (the frames between show points there, so they count
    as missed either way)."""
    cfg = TrackingConfig(validation_time=0.6, validation_max_gap=gap, acquire_max_error=0.2)
    assert _every_other_window(cfg, looked=True) == expect


def test_a_track_that_follows_what_another_follows_is_not_kept_by_the_gap_rule():
    """Two tracks on one drone (an old one and a new one that took its clusters in turn): the one not updated
    lies in the updated one's box and counts its misses as the reference does."""
    cfg = TrackingConfig(validation_time=5.0, validation_max_gap=0.5, acquire_max_error=0.2, max_missed_frames=1)
    m = TrackManager(cfg)
    m.update([_drone(1.0, 0.0), _drone(1.05, 0.0)], 0.0, [TELLO])
    assert len(m.tracks) == 2
    for k in range(1, 4):
        m.update([_drone(1.0 + 0.01 * k, 0.1 * k)], 0.1 * k, [TELLO])
    assert len(m.tracks) == 1


def test_frames_that_did_not_look_where_a_track_lies_are_not_misses():
    """With the reference's missed-frame count: a window with no point where the candidate lies is not a miss."""
    cfg = TrackingConfig(validation_time=0.6, acquire_max_error=0.2, max_missed_frames=1)
    assert _every_other_window(cfg, looked=False)


@pytest.mark.parametrize("scenario", ["avia_tello_flight_fast", "avia_tello_flight_dense"])
def test_a_drone_standing_before_take_off_is_tracked_from_the_first_frame_at_any_window(scenario):
    """The Tello standing on the floor, then taking off, under a rosette at --integrate 0.1 (one scan line on it
    per window) and 0.5 (smeared over its climb): offline it is tracked in at least 97% of its visible frames
    from the first one, live within 1 s of starting to move, with no pose on anything else."""
    from bench_accuracy import run
    from rptrack.sim.scenarios import make_scenario

    st = run(make_scenario(scenario, duration=12), "default")[0][0]
    assert st["tracked_offline"] >= 0.97, st["tracked_offline"]
    assert st["delay_offline"] <= 0.3
    assert st["motion_delay_live"] <= 1.0, st["motion_delay_live"]
    assert st["max_offline"] < 0.12 and st["invented_offline"] == 0
