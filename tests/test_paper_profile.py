"""The paper profile stays the reference: its poses on two simulated recordings equal stored ones.

tests/data/paper_*.tum were written by the paper profile before the default profile's multi-robot, motion
and model-fit work (and checked equal to that older code's output), so any change that leaks into the
reference profile shows here. Regenerate them only for a deliberate change of the reference behaviour.

Deliberate changes so far: the background model matches in the reference code's order (issue 15, item 5:
the model at the frame's start first, no Eq. 1 for a frame's new points, the first frame matched too),
which moved 2 of the 50 poses of "person" (by 5 cm, and by 2.8 m where the old pose was on the person).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from rptrack import Tracker, TrackerConfig
from rptrack.io.tum import read_tum
from rptrack.sim import iter_frames, make_scenario, turtlebot_scenario

DATA = Path(__file__).parent / "data"

CASES = {
    "square": lambda: turtlebot_scenario("square", duration=14, seed=5),
    "person": lambda: make_scenario("tof_person_distractor", duration=14, resolution=(176, 144)),
}


@pytest.mark.parametrize("name", sorted(CASES))
def test_paper_profile_reproduces_its_stored_poses(name):
    sc = CASES[name]()
    tracker = Tracker([sc.robot.model], TrackerConfig(profile="paper"))
    got = []
    for points, stamp in iter_frames(sc):
        for pose in tracker.process(points, stamp):
            got.append([pose.stamp, *pose.position, pose.yaw])
    got = np.array(got)
    want = read_tum(DATA / f"paper_{name}.tum")
    assert got.shape == (len(want), 5)
    np.testing.assert_allclose(got[:, :4], want[:, :4], atol=2e-6)  # TUM keeps 6 decimals
    yaw = 2 * np.arctan2(want[:, 6], want[:, 7])
    assert np.abs(np.angle(np.exp(1j * (got[:, 4] - yaw)))).max() < 1e-6
