"""A robot in the air placed across the view from its points' mean where its seen box misses much of the
model's width there (tracking.across.across_middle)."""

import math
import sys
from pathlib import Path

import numpy as np
import pytest

from rptrack import TrackerConfig
from rptrack.tracking import estimate
from rptrack.tracking.across import ACROSS_MEAN_SHARE, across_middle
from rptrack.tracking.estimate import RobotEstimator
from rptrack.types import Cluster, RobotModel

TELLO = np.array([0.18, 0.17, 0.04])  # extents along the box's axes (yaw, across, up)
VIEW = np.array([1.0, 0.0, 0.0])  # the sensors look along +x: across the view is y


def test_the_mean_counts_by_how_much_of_the_width_across_the_view_is_missing():
    placed, center, centroid = np.array([0.05, 0.0, 1.0]), np.array([0.0, 0.0, 1.0]), np.array([-0.02, 0.03, 0.9])
    # Seen 3.4 of 17 cm across: 80 % missing, more than ACROSS_MEAN_SHARE: the mean's y, and only its y.
    out = across_middle(placed, center, [0.05, 0.034, 0.04], 0.0, TELLO, VIEW, centroid)
    np.testing.assert_allclose(out, [0.05, 0.03, 1.0], atol=1e-12)
    # Seen 85 %: 15 % missing of the 30 % that count fully: half of it, by hand.
    assert ACROSS_MEAN_SHARE == pytest.approx(0.3)
    out = across_middle(placed, center, [0.05, 0.85 * 0.17, 0.04], 0.0, TELLO, VIEW, centroid)
    np.testing.assert_allclose(out, [0.05, 0.015, 1.0], atol=1e-12)
    # Seen whole (or wider, noise): the box's centre across the view stays.
    for width in (0.17, 0.2):
        out = across_middle(placed, center, [0.05, width, 0.04], 0.0, TELLO, VIEW, centroid)
        np.testing.assert_allclose(out, placed, atol=1e-12)


def test_widths_across_the_view_are_the_boxes_projected_normal_to_it():
    """A box yawed 90 degrees has its first axis across the view: its 0.034 there against the model's 0.18."""
    center, centroid = np.zeros(3), np.array([0.0, -0.02, 0.0])
    out = across_middle(center, center, [0.034, 0.17, 0.04], 0.5 * math.pi, TELLO, VIEW, centroid)
    np.testing.assert_allclose(out, [0.0, -0.02, 0.0], atol=1e-12)
    # Yawed 45 degrees, both axes count: (0.12 + 0.12) / sqrt(2) seen of (0.18 + 0.17) / sqrt(2): 69 % of it,
    # 31 % missing, more than 30 %: the whole offset.
    out = across_middle(center, center, [0.12, 0.12, 0.04], 0.25 * math.pi, TELLO, VIEW, centroid)
    np.testing.assert_allclose(out, [0.0, -0.02, 0.0], atol=1e-12)
    # Looking straight down nothing is across the view: nothing moves; nor without the points' mean.
    np.testing.assert_allclose(across_middle(center, center, [0.03, 0.03, 0.04], 0.0, TELLO,
                                              np.array([0.0, 0.0, -1.0]), centroid), center)
    np.testing.assert_allclose(across_middle(center, center, [0.03, 0.03, 0.04], 0.0, TELLO, VIEW, None), center)


def _on_floor(center, dims, model, cut=0.02, contact=0.1):
    return None if center[2] - 0.5 * dims[2] > cut + contact else 0.5 * model.height


def _sliver(center, points):
    pts = np.asarray(points, np.float32)
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    return Cluster(center=np.asarray(center, float), dims=(hi - lo).astype(float), yaw=0.0, n_points=len(pts),
                   points=pts)


def test_a_drone_sliver_is_placed_across_the_view_on_its_points_mean_and_a_ground_robot_is_not():
    """A Tello in the air seen from (-3, 0, 1.5) on a 4 cm strip across its near face (x = -0.09): 9 returns at
    y = -0.02 .. 0.02 (mean -0.0089: most returns lie at one end), its box 4 cm wide centred at 0, the view
    along x there. A ground robot's box with the same off-centre points keeps its box's centre: the rule is for
    robots in the air."""
    ys = [-0.02] * 5 + [-0.01, 0.0, 0.01, 0.02]
    pts = [[-0.09, y, 1.0 + 0.01 * (i % 3 - 1)] for i, y in enumerate(ys)]
    tello = RobotModel("tello", 0.18, 0.17, 0.04)
    est = RobotEstimator(tello, TrackerConfig(profile="default"))
    pose = est.measure(0.0, _sliver([-0.09, 0.0, 1.0], pts), 1, _on_floor, [np.array([-3.0, 0.0, 1.5])])
    assert est.flown
    assert pose.extra["raw_position"][1] == pytest.approx(-0.08 / 9, abs=1e-6)  # the points' mean: float32
    ground = RobotModel("bot", 0.18, 0.17, 0.1)
    low = [[x, y, z - 0.95] for x, y, z in pts]
    g = RobotEstimator(ground, TrackerConfig(profile="default"))
    gpose = g.measure(0.0, _sliver([-0.09, 0.0, 0.05], low), 1, _on_floor, [np.array([-3.0, 0.0, 1.5])])
    assert not g.flown
    assert gpose.extra["raw_position"][1] == pytest.approx(0.0, abs=1e-9)


def _across_rms(monkeypatch, rule: bool) -> float:
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benches"))
    from bench_accuracy import actors_of, replay
    from rptrack import Tracker
    from rptrack.sim import ground_truth
    from rptrack.sim.scenarios import make_scenario

    if not rule:
        monkeypatch.setattr(estimate, "_across_middle", lambda placed, *args: placed)
    sc = make_scenario("avia_tello_flight", duration=15)
    (_, model), = actors_of(sc)
    sensor = np.asarray(sc.cameras[0].position, np.float64)
    tracker = Tracker([model], TrackerConfig(profile="default", refine={"sensor": sc.cameras[0].kind}),
                      viewpoints=[sensor])
    replay(sc, tracker)
    poses = tracker.smoothed(model.name)
    at = np.array([p.stamp for p in poses])
    truth = ground_truth(sc, at)[:, 1:4]
    view = truth - sensor
    across = np.stack([-view[:, 1], view[:, 0]], axis=1) / np.hypot(view[:, 0], view[:, 1])[:, None]
    d = np.array([p.position for p in poses]) - truth
    return float(np.sqrt(np.mean(np.sum(d[:, :2] * across, axis=1) ** 2)))


def test_a_simulated_tello_is_nearer_its_truth_across_the_view_with_its_points_mean(monkeypatch):
    """15 s of the Tello flight under the Avia (its box model, placed: the noise hides its shape): across the
    view the smoothed path was 1.12 cm rms off its truth with the seen boxes' centres there, 0.93 cm with
    the points' mean where the boxes miss much of the width."""
    with_mean = _across_rms(monkeypatch, True)
    without = _across_rms(monkeypatch, False)
    assert with_mean < 0.0102, with_mean
    assert with_mean < without - 0.001, (with_mean, without)


def _across_variance(model, dims, centroid):
    est = RobotEstimator(model, TrackerConfig(profile="default"))
    cluster = Cluster(center=np.array([0.0, 0.0, 1.0]), dims=np.array(dims, float), yaw=0.0, n_points=40,
                      centroid=None if centroid is None else np.array(centroid, float))
    pose = est.measure(0.0, cluster, 1, _on_floor, [np.array([-3.0, 0.0, 1.5])])
    assert est.flown
    # The filter starts on its first measurement: its covariance is the measurement's noise.
    return float(est.filter.history[-1].covariance[1, 1]), float(np.asarray(pose.extra["std"])[1])


def test_a_drone_placed_on_its_points_mean_across_the_view_is_not_uncertain_there_by_the_width_its_box_misses():
    """Seen from (-3, 0, 1.5), a Tello 4 of 17 cm wide across the view (y), its 18 cm along it: across, its
    centre is its points' mean (it misses 76 %, past ACROSS_MEAN_SHARE), so y's variance holds the floor of two
    range-noise widths and not the 13 cm it misses; without its points' mean its box's centre is used, and
    those 13 cm count. An X500-sized drone (the noise does not hide its shape: its returns follow its arms and
    body, not its box) keeps what it misses (40 cm) with its points' mean too."""
    sigma = 0.005 * math.hypot(3.0, 0.5) + 0.005  # the default ToF noise at the drone
    floor = (2.0 * sigma) ** 2
    tello = RobotModel("tello", 0.18, 0.17, 0.04)
    var, std = _across_variance(tello, [0.18, 0.04, 0.04], [0.0, 0.01, 1.0])
    assert var == pytest.approx(std**2 + floor, rel=1e-9)
    var, std = _across_variance(tello, [0.18, 0.04, 0.04], None)
    assert var == pytest.approx(std**2 + 0.13**2 + floor, rel=1e-9)
    # Half the share (missing 15 % of the width: half of ACROSS_MEAN_SHARE): half the missing 2.55 cm counts.
    var, std = _across_variance(tello, [0.18, 0.85 * 0.17, 0.04], [0.0, 0.01, 1.0])
    assert var == pytest.approx(std**2 + (0.5 * 0.15 * 0.17) ** 2 + floor, rel=1e-9)
    x500 = RobotModel("x500", 0.5, 0.5, 0.3)
    var, std = _across_variance(x500, [0.5, 0.1, 0.3], [0.0, 0.01, 1.0])
    assert var == pytest.approx(std**2 + 0.4**2 + floor, rel=1e-9)
