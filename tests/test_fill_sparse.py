"""The offline fill on a sparse scanning LiDAR (tracking.fill_hold, motion compensation of kept clouds): frames
that show a small robot only in part, or miss it briefly, are passed over; a robot out of view never is."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

from rptrack.config import TrackerConfig
from rptrack.tracking.fill import TrajectoryFill
from rptrack.types import Cluster, RobotModel

DRONE = RobotModel("tello", 0.176, 0.17, 0.043)
CENTER = np.array([2.5, 2.8, 0.02])


def _box(center=CENTER, dims=DRONE.dims, n=60):
    return Cluster(center=np.asarray(center, float), dims=np.asarray(dims, float), yaw=0.0, n_points=n)


def _cloud(n, rng, center=CENTER):
    return (center + rng.uniform(-0.05, 0.05, (n, 3))).astype(np.float32)


def _fill(kinds, hold=1.0, scanned=True, period=0.1):
    """Frames 0..len-1 of a standing drone, each 'whole' (found), 'part' (points, nothing shaped like it) or
    'none' (no points there), then measured by the track in the last frame; which frames were filled."""
    rng = np.random.default_rng(0)
    cfg = TrackerConfig(profile="default", tracking={"fill_hold": hold})
    clouds = {}

    def find(cloud, last, stamp, model):
        return _box() if clouds[round(stamp, 6)] == "whole" else None

    fill = TrajectoryFill([DRONE], cfg, find)
    n = len(kinds)
    for k, kind in enumerate(kinds):
        stamp = round(k * period, 6)
        clouds[stamp] = kind
        cloud = _cloud(40, rng) if kind in ("whole", "part") else np.zeros((0, 3), np.float32)
        times = np.zeros(len(cloud), np.float32) - 0.05 * (np.arange(len(cloud)) % 2) if scanned else None
        fill.frame(k, stamp, cloud, {}, times)
    fill.frame(n, n * period, _cloud(40, rng), {"tello": (_box(), 7)}, None)
    return sorted(m.frame for m in fill.measurements("tello") if m.filled)


def test_partial_windows_are_passed_over_back_to_the_first_whole_view():
    kinds = ["whole", "part", "whole", "part", "part", "whole", "part", "whole"]
    assert _fill(kinds) == [0, 2, 5, 7]  # every whole view; the partial ones get no pose


def test_a_short_miss_is_passed_over_but_not_half_a_second_of_nothing():
    assert _fill(["whole", "none", "none", "whole"]) == [0, 3]
    assert _fill(["whole"] + ["none"] * 6 + ["whole"]) == [7]  # 0.6 s with nothing there: out of view


def test_a_camera_frame_showing_part_of_the_robot_stops_the_fill():
    # Measured at once, a frame showing part of the robot shows it hidden: beyond it the fill stops.
    assert _fill(["whole", "part", "whole"], scanned=False) == [2]
    assert _fill(["whole", "part", "whole"], hold=0.0) == [2]


def test_the_hold_is_bounded_from_the_last_measurement():
    kinds = ["whole"] + ["part"] * 12 + ["whole"]  # 1.2 s of partial windows: beyond fill_hold
    assert _fill(kinds) == [13]


@pytest.fixture(scope="module")
def tello_run():
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benches"))
    from bench_accuracy import run
    from rptrack.sim.scenarios import make_scenario

    sc = make_scenario("avia_tello_flight", duration=9)
    return {profile: run(sc, "default", over)[0][0] for profile, over in (
        ("hold", None), ("no hold", {"tracking": {"fill_hold": 0.0}}))}


def test_a_drone_standing_under_a_rosette_is_tracked_from_its_first_visible_frame(tello_run):
    """The Tello stands on the floor for 3.5 s, then takes off: a 0.2 s Avia window shows it whole only now and
    then; the track starts as it climbs, and the fill goes back through the take-off (its points moved by the
    climb) and the standing windows to the first frame."""
    hold, plain = tello_run["hold"], tello_run["no hold"]
    assert hold["delay_offline"] <= 0.3 < plain["delay_offline"], (hold["delay_offline"], plain["delay_offline"])
    assert hold["tracked_offline"] >= plain["tracked_offline"] + 0.1
    assert hold["max_offline"] < 0.1 and hold["rmse_offline"] < 0.035
