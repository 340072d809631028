"""Why a robot got few or no poses: RunDiagnostics on hand-made frames (what the tracker reports per frame)."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from rptrack import TrackerConfig
from rptrack.diagnostics import RunDiagnostics
from rptrack.types import Cluster, Pose, RobotModel

BOT = RobotModel("bot", 0.36, 0.35, 0.35)
LEVEL = (np.array([0.0, 0.0, 1.0]), 0.0)


def frame(foreground=0, boxes=(), first_seen=0.0, plane=LEVEL):
    """What the diagnostics read of a tracker after a frame: the foreground mask, the tracks that got a
    cluster (with ``dims``), the floor plane."""
    tracks = [SimpleNamespace(updated=True, first_seen=first_seen,
                              assigned=Cluster(center=np.zeros(3), dims=np.array(d, float), yaw=0.0, n_points=50))
              for d in boxes]
    return SimpleNamespace(last_foreground=np.arange(foreground + 5) < foreground,
                           tracks=SimpleNamespace(tracks=tracks), ground=SimpleNamespace(plane=plane))


def pose(stamp):
    return [Pose(stamp=stamp, robot="bot", position=np.zeros(3), yaw=0.0, dims=np.ones(3))]


def diagnose(frames, poses=lambda k, t: [], dt=0.2):
    diag = RunDiagnostics([BOT], TrackerConfig())
    for k, f in enumerate(frames):
        diag(dt * k, f, poses(k, dt * k))
    return diag


def test_the_closest_cluster_is_named_against_the_model():
    diag = diagnose([frame()] + [frame(300, [(0.8, 0.6, 0.3), (2.0, 0.1, 1.5)])] * 20)
    (why,) = diag.reasons("bot", 0)
    assert why.startswith("no cluster had the model's shape: the closest was 0.80 x 0.60 x 0.30 m at +0.2 s vs "
                          "model 0.36 x 0.35 x 0.35 m")
    assert diag.poses == {"bot": 0}


def test_too_short_nothing_moved_and_separate_scans():
    assert diagnose([frame(), frame(50, [(0.36, 0.35, 0.35)])]).reasons("bot", 0) == [
        "too short: the recording covers 0.20 s (2 frames), less than the 0.6 s a track must be followed before "
        "it can be a robot (tracking.validation_time)"]
    (still,) = diagnose([frame()] * 30).reasons("bot", 0)
    assert still.startswith("nothing moved: no frame after the first cloud")
    (noise,) = diagnose([frame()] + [frame(3)] * 30).reasons("bot", 0)
    assert noise.startswith("nothing moved but noise: at most 3 scattered foreground points a frame")
    (scans,) = diagnose([frame(400, [(0.36, 0.35, 0.35)])] * 6, dt=3600.0).reasons("bot", 0)
    assert scans.startswith("the frames are far apart: 5 of 5 steps between them are longer than the 5 s")


def test_a_track_too_young_and_a_floor_that_is_not_level():
    young = [frame()] + [frame(400, [(0.36, 0.35, 0.35)], first_seen=0.2 * k) for k in range(1, 20)]
    (why,) = diagnose(young).reasons("bot", 0)
    assert "in 19 frames from +0.2 s on, but a track becomes a robot only once followed for 0.6 s" in why
    tilted = (np.array([0.0, np.sin(0.7), np.cos(0.7)]), 0.0)
    why = diagnose([frame(plane=tilted)] * 5 + [frame(400, [(0.36, 0.35, 0.35)], plane=tilted)] * 20).reasons("bot", 0)
    assert len(why) == 2 and why[1].startswith("floor: the plane taken as the floor is tilted 40 deg")
    assert diagnose([frame(plane=None)] * 10).reasons("bot", 0)[1].startswith("floor: no floor plane was found")


def test_a_partly_tracked_robot_gets_its_longest_stretch_without_poses():
    """Tracked in frames 0-7 and 32-39, lost in 8-31 where only a large merged cluster was seen."""
    robot, merged = frame(400, [(0.36, 0.35, 0.35)]), frame(900, [(0.9, 0.4, 1.7)])
    frames = [robot] * 8 + [merged] * 24 + [robot] * 8
    diag = diagnose(frames, poses=lambda k, t: pose(t) if k < 8 or k >= 32 else [])
    assert diag.poses == {"bot": 16}
    (why,) = diag.reasons("bot", 16)
    assert why.startswith("longest stretch without a pose (+1.6 s to +6.2 s, 24 frames): no cluster had the "
                          "model's shape: the closest was 0.90 x 0.40 x 1.70 m")
    assert diagnose(frames, poses=lambda k, t: pose(t)).reasons("bot", 40) == []  # tracked throughout
