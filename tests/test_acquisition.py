"""A track becomes a robot only once it has shown the robot's whole shape (tracking.acquire_max_error)."""

from __future__ import annotations

import numpy as np
import pytest

from rptrack.config import TrackingConfig
from rptrack.tracking.tracks import TrackManager, shape_error
from rptrack.types import Cluster, RobotModel

TELLO = RobotModel("tello", 0.176, 0.17, 0.043)
STAMPS = [0.1 * k for k in range(12)]
# Pieces of a door frame as a sparse rosette shows them: thin vertical bars of varying height, each fitting
# a small drone's box loosely (error about 0.3-0.45), never closely.
PIECES = [(0.10, 0.03, 0.19), (0.14, 0.04, 0.29), (0.09, 0.02, 0.17), (0.12, 0.03, 0.25)]
# The drone's own partial views: mostly loose too, and once whole.
DRONE = [(0.17, 0.09, 0.03), (0.17, 0.15, 0.04), (0.13, 0.09, 0.04), (0.16, 0.10, 0.03)]


def _cluster(x, dims):
    return Cluster(center=np.array([x, 0.0, 0.5]), dims=np.array(dims, float), yaw=0.0, n_points=30)


def _errors(views):
    d = np.array(views, float)
    return shape_error(d, d, TELLO.dims, 0.05)


def test_the_pieces_fit_loosely_on_average_better_than_the_drone_but_never_closely():
    pieces, drone = _errors(PIECES), _errors(DRONE)
    assert pieces.min() > 0.2 and drone.min() < 0.2  # the premise of the rule
    assert pieces.mean() < 0.5 and np.median(drone) > 0.2


def _run(limit, views):
    cfg = TrackingConfig(acquire_max_error=limit, validation_time=0.3)
    m = TrackManager(cfg)
    chosen = []
    for k, stamp in enumerate(STAMPS):
        found = m.update([_cluster(4.5, views[k % len(views)])], stamp, [TELLO])
        chosen.append("tello" in found)
    return chosen


@pytest.mark.parametrize("limit", [None, 0.2])
def test_pieces_of_a_static_edge_are_never_the_robot(limit):
    chosen = _run(limit, PIECES)
    if limit is None:
        assert any(chosen)  # the reference takes the loose fit for the robot
    else:
        assert not any(chosen)


def test_a_track_that_once_showed_the_whole_robot_is_the_robot_and_stays_it():
    chosen = _run(0.2, DRONE)
    first = chosen.index(True)
    assert all(chosen[first:])  # selected from its validation on, though most of its views are partial


def test_the_lowest_error_is_kept_over_the_whole_life_not_only_the_kept_history():
    cfg = TrackingConfig(acquire_max_error=0.2, validation_time=0.3, model_error_history=3)
    m = TrackManager(cfg)
    views = [DRONE[1]] + [DRONE[0]] * 11  # whole once, at the start, then only partial views
    for k, stamp in enumerate(STAMPS):
        m.update([_cluster(4.5, views[k])], stamp, [TELLO])
        (track,) = m.tracks
        assert track.best_model_error(TELLO) == pytest.approx(float(_errors([DRONE[1]])[0]))


def test_a_drone_under_a_sparse_rosette_is_never_reported_on_the_door_frame():
    """A Tello under a Livox Avia tracked one 0.1 s message at a time: the door frame's pieces fit its box
    loosely; without the rule its track went to them whenever the drone's own views were partial (3-4 m
    errors for a fifth of the run). No pose may lie off the drone."""
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benches"))
    from bench_accuracy import run
    from rptrack.sim.scenarios import make_scenario

    sc = make_scenario("avia_tello_flight_fast", duration=22)
    (r,), _, _ = run(sc, "default")
    # The door frame is 3-4 m away; the worst pose left is the smoother overshooting the take-off by ~12 cm.
    assert r["max_offline"] < 0.15 and r["max_live"] < 0.2, (r["max_offline"], r["max_live"])
    assert r["tracked_offline"] > 0.5
