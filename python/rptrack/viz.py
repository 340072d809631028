"""A live 3-D view of the tracking with rerun (optional: ``pip install rerun-sdk``).

Each frame logs the no-ground cloud (foreground red, background grey), the boxes of the current tracks
(the robots' in green, with their names), each robot's track so far, and the ground truth when known.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from rptrack.io.tum import yaw_to_quaternion


class ViewUnavailable(RuntimeError):
    """rerun-sdk is not installed."""


class RerunView:
    def __init__(self, name: str = "rptrack", save: str | Path | None = None, spawn: bool = True):
        try:
            import rerun as rr
        except ImportError:
            raise ViewUnavailable("the 3-D view needs rerun-sdk: pip install rerun-sdk") from None
        self.rr = rr
        rr.init(name, spawn=spawn and save is None)
        if save is not None:
            rr.save(str(save))
        rr.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        self.tracks: dict[str, list] = {}
        self.truth: list = []

    def frame(self, stamp: float, tracker, poses, truth: np.ndarray | None = None):
        rr = self.rr
        rr.set_time("time", duration=float(stamp))
        pts, fg = tracker.last_no_ground, tracker.last_foreground
        if pts is not None and fg is not None and len(pts) == len(fg):
            colors = np.where(fg[:, None], np.array([[230, 60, 50]], np.uint8), np.array([[150, 150, 150]], np.uint8))
            rr.log("world/cloud", rr.Points3D(pts, colors=colors, radii=0.006))
        robots = {p.track_id: p.robot for p in poses}
        boxes = [t for t in tracker.tracks.tracks if t.updated]
        if boxes:
            rr.log("world/tracks", rr.Boxes3D(
                centers=[t.center for t in boxes],
                half_sizes=[np.asarray(t.dims) / 2 for t in boxes],
                quaternions=[rr.Quaternion(xyzw=yaw_to_quaternion(t.yaw)) for t in boxes],
                colors=[(60, 200, 90) if t.id in robots else (240, 200, 60) for t in boxes],
                labels=[robots.get(t.id, f"track {t.id}") for t in boxes],
            ))
        else:
            rr.log("world/tracks", rr.Clear(recursive=False))
        for p in poses:
            path = self.tracks.setdefault(p.robot, [])
            path.append(np.asarray(p.position, np.float64))
            rr.log(f"world/trajectory/{p.robot}", rr.LineStrips3D([np.array(path)], colors=[(60, 200, 90)]))
        if truth is not None:
            self.truth.append(np.asarray(truth[:3], np.float64))
            rr.log("world/ground_truth", rr.LineStrips3D([np.array(self.truth)], colors=[(80, 80, 255)]))
