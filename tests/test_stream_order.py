"""Stamps and arrival order of a stream: scan integration, sensor merging and the tracker's restart rule.

A merged stamp that goes back makes the tracker start anew (background, tracks, filters, no offline
smoothing); a second sensor whose messages are pruned too early is silently missing from the merged clouds.
"""

from __future__ import annotations

import logging

import numpy as np
import pytest

from rptrack import RobotModel, Tracker, TrackerConfig
from rptrack.sensors.integration import ScanIntegrator
from rptrack.sensors.rig import SensorRig
from rptrack.sensors.transforms import apply, make_transform
from rptrack.sim import iter_frames, turtlebot_scenario

PTS = np.zeros((10, 3), np.float32)


def _stamps(integ: ScanIntegrator, stamps):
    out = []
    for s in stamps:
        merged = integ.push(PTS, s)
        out.append(None if merged is None else merged[1])
    return out


def test_merged_stamps_never_go_back_when_a_message_follows_closely():
    """10 Hz messages with one re-sent 5 ms after its predecessor: the period stays 0.1 s (a median, not a
    running mean) and the merged stamps stay in order. Hand-computed: with a 0.3 s window the message at
    0.4 s merges 0.2, 0.3, 0.4 and covers [0.2, 0.5]: stamp 0.35."""
    got = _stamps(ScanIntegrator(0.3), [0.0, 0.1, 0.2, 0.3, 0.4, 0.405, 0.5])
    assert got[0] is None  # held until the period is known
    assert got[4] == pytest.approx(0.35)
    # 0.405 merges 0.2 .. 0.405 with the period still 0.1: [0.2, 0.505] -> 0.3525, after 0.35.
    assert got[5] == pytest.approx(0.5 * (0.2 + 0.405 + 0.1))
    later = [g for g in got if g is not None]
    assert all(b >= a for a, b in zip(later, later[1:], strict=False))


def test_the_first_merged_cloud_is_stamped_mid_sweep():
    """Without per-point times the first message is held back until the second shows the period; it is then
    part of the second's cloud, stamped at the middle of [0.0, 0.2] (two 0.1 s sweeps). With a period given
    it goes out at once, stamped at the middle of its own sweep."""
    integ = ScanIntegrator(0.5)
    assert integ.push(np.full((4, 3), 1.0, np.float32), 0.0) is None
    merged, stamp = integ.push(np.full((4, 3), 2.0, np.float32), 0.1)
    assert len(merged) == 8 and stamp == pytest.approx(0.1)
    merged, stamp = ScanIntegrator(0.5, period=0.1).push(PTS, 3.0)
    assert stamp == pytest.approx(3.05)


def test_a_held_message_comes_out_at_the_end_of_a_one_message_stream():
    integ = ScanIntegrator(0.2)
    assert integ.push(PTS, 7.0) is None
    merged, stamp = integ.flush()
    assert len(merged) == len(PTS) and stamp == pytest.approx(7.0)
    assert integ.flush() is None


def test_a_window_shorter_than_anything_keeps_the_newest_message():
    integ = ScanIntegrator(1e-12, period=0.1)
    for s in (0.0, 0.1, 0.2):
        merged, stamp = integ.push(PTS, s)
        assert len(merged) == len(PTS) and stamp == pytest.approx(s + 0.05)
    with pytest.raises(ValueError, match="positive number of seconds"):
        ScanIntegrator(float("nan"))


def test_a_small_step_back_is_simultaneous_and_a_jump_back_restarts_the_integration():
    integ = ScanIntegrator(0.3)
    got = _stamps(integ, [0.0, 0.1, 0.2, 0.19, 0.3])
    assert got[3] >= got[2]
    # A jump back by more than restart_after (1 s): a new recording, held again until its period is seen.
    assert _stamps(integ, [-5.0, -4.9]) == [None, pytest.approx(0.5 * (-5.0 - 4.9 + 0.1))]


def _rig_run(delay: float, n: int = 30, tol: float = 0.05):
    """Main messages read ``delay`` s after their partners (arrival order); how many merged clouds lack the
    other sensor."""
    rig = SensorRig(["main", "other"], {"main": np.eye(4), "other": np.eye(4)}, tolerance=tol, refine=False)
    events = []
    for k in range(n):
        events.append((k * 0.1, 1, "other", k * 0.1))
        events.append((k * 0.1 + delay, 0, "main", k * 0.1))
    events.sort()
    out = []
    for _, _, topic, stamp in events:
        out += rig.push(topic, np.full((5, 3), stamp, np.float32), stamp)
    out += rig.flush()
    return out


@pytest.mark.parametrize("delay", [0.0, 0.09, 0.25, 0.5])
def test_the_second_sensor_is_merged_whatever_the_arrival_order(delay):
    out = _rig_run(delay)
    assert len(out) == 30
    for cloud, stamp in out:
        assert len(cloud) == 10  # both sensors
        np.testing.assert_allclose(cloud[:, 0], stamp, atol=1e-6)  # each with its own message of that stamp


def test_the_rig_keeps_a_bounded_backlog_while_the_main_sensor_is_silent():
    rig = SensorRig(["main", "other"], {}, tolerance=0.05, refine=False, max_lag=1.0)
    for k in range(500):
        rig.push("other", PTS, 0.1 * k)
    assert len(rig._recent["other"]) <= 12


def _square_frames(n: int):
    return list(iter_frames(turtlebot_scenario("square", duration=n * 0.2, seed=1)))


def test_the_tracker_restarts_only_on_a_real_jump_back(caplog):
    """A frame 20 ms before its predecessor is taken as simultaneous: no restart, one warning, the pose keeps
    the stamps in order and offline smoothing still has every pose. A jump back of 2 s restarts."""
    bot = RobotModel("turtlebot", 0.36, 0.354, 0.354)
    frames = _square_frames(40)
    tracker = Tracker([bot], TrackerConfig(tracking={"fill_span": None}))  # smoothed = exactly the live poses
    stamps = []
    with caplog.at_level(logging.WARNING, logger="rptrack"):
        for k, (points, stamp) in enumerate(frames):
            if k == 25:
                stamp = frames[24][1] - 0.02
            for pose in tracker.process(points, stamp):
                stamps.append(pose.stamp)
    assert tracker.stamps_back == 1 and tracker.restarts == 0
    assert sum("taken as simultaneous" in r.getMessage() for r in caplog.records) == 1
    assert stamps and all(b >= a for a, b in zip(stamps, stamps[1:], strict=False))
    assert len(tracker.smoothed("turtlebot")) == len(stamps)
    tracker.process(frames[0][0], frames[-1][1] - 2.0)
    assert tracker.restarts == 1


def test_apply_rounds_once_from_float64():
    """Against a float64 reference rounded to float32: every coordinate within one float32 step."""
    rng = np.random.default_rng(0)
    pts = (rng.random((1000, 3)) * 20 - 10).astype(np.float32)
    t = make_transform([12.3456789, -7.654321, 2.5], [0.1, 0.2, 0.3, 0.9])
    want = pts.astype(np.float64) @ t[:3, :3].T + t[:3, 3]
    got = apply(t, pts)
    assert got.dtype == np.float32
    np.testing.assert_array_less(np.abs(got - want), np.spacing(np.abs(want).astype(np.float32)) + 1e-12)
