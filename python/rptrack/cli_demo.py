"""``rptrack demo``: a simulated Turtlebot in a ToF-camera lab, tracked and compared with its ground truth."""

from __future__ import annotations

import math
import time
from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer

if TYPE_CHECKING:
    import numpy as np

from rptrack import __version__
from rptrack.cli_common import (
    Quiet,
    Verbose,
    fail,
    note,
    result,
    set_output,
)

__all__ = ["demo"]


def demo(
    out: Annotated[Path, typer.Option(metavar="DIR", help="Folder for the trajectory, ground truth and "
                                      "plot.")] = Path("rptrack-demo"),
    profile: Annotated[str, typer.Option(metavar="NAME", help="Configuration profile: paper or default.")] = "default",
    duration: Annotated[float, typer.Option(metavar="S", help="Seconds of simulated recording.")] = 24.0,
    seed: Annotated[int, typer.Option(metavar="N", help="Random seed of the simulation.")] = 0,
    view: Annotated[bool, typer.Option("--view", help="Show what the tracker saw in a rerun viewer (needs "
                                       "rerun-sdk), as `track --view` does.")] = False,
    save_view: Annotated[Path | None, typer.Option("--save-view", "--rrd", metavar="FILE", show_default=False,
                                                   help="Write that view to an .rrd file instead [default: "
                                                        "none].")] = None,
    quiet: Quiet = False,
    verbose: Verbose = 0,
):
    """Simulate a Turtlebot in a ToF-camera lab, track it and compare with the ground truth."""
    import numpy as np  # here, not at import: `rptrack --help` starts without NumPy

    from rptrack import Tracker, TrackerConfig
    from rptrack.diagnostics import RunDiagnostics
    from rptrack.eval import evaluate
    from rptrack.io.tum import TumWriter, write_tum
    from rptrack.models import library
    from rptrack.offline import FORWARD_NOTE, write_smoothed
    from rptrack.plot import plot_trajectory
    from rptrack.sim import ground_truth, iter_frames, turtlebot_scenario

    set_output(quiet, verbose)
    if profile not in ("paper", "default"):
        fail(f"--profile must be 'paper' or 'default', got {profile!r}")
    if not (math.isfinite(duration) and duration > 0):
        fail(f"--duration must be a positive number of seconds, got {duration:g}")
    scenario = turtlebot_scenario("square", duration=duration, resolution=(352, 287), seed=seed)
    viewer = None
    if view or save_view is not None:
        from rptrack.viz import RerunView, ViewError

        try:
            viewer = RerunView("rptrack demo", save=save_view)
        except ViewError as e:
            fail(str(e))
    model = library()["turtlebot"]  # a round robot: the model fit places a cylinder
    cfg = TrackerConfig(profile=profile)
    tracker = Tracker([model], cfg, viewpoints=[c.position for c in scenario.cameras])
    if viewer is not None:
        viewer.attach(tracker)
        viewer.sensors({f"camera{i}": _pose_of(c) for i, c in enumerate(scenario.cameras)}, "world")
    diag = RunDiagnostics([model], cfg)
    note(f"rptrack {__version__} demo: a Turtlebot driving a square, seen by a 352x287 ToF camera at 5 Hz "
               f"for {duration:g} s (profile {profile})")
    times, n_points = [], []
    t_start = time.perf_counter()
    writer = TumWriter(out / "estimate.tum", title=f"rptrack {__version__} demo: robot turtlebot, frame world")
    try:
        for frame in iter_frames(scenario, info=True):
            points, stamp = frame.points, frame.stamp
            t0 = time.perf_counter()
            poses = tracker.process(points, stamp)
            times.append(time.perf_counter() - t0)
            n_points.append(len(points))
            diag(stamp, tracker, poses)
            if viewer is not None:
                viewer.frame(stamp, tracker, poses, truth=frame.pose)
            for pose in poses:
                writer.write(pose)
    except KeyboardInterrupt:
        kept = writer.close(note=f"interrupted (Ctrl-C): {FORWARD_NOTE} up to here")
        where = f"{writer.path} keeps the {writer.count} {FORWARD_NOTE}" if kept else "nothing written"
        typer.echo(f"rptrack: interrupted; {where}", err=True)
        raise typer.Exit(130) from None
    finally:
        if viewer is not None:
            viewer.close()
    note(f"frames: {len(times)} ({np.mean(n_points):.0f} points each), tracking {1000 * np.median(times):.1f} ms "
               f"per frame (median), {time.perf_counter() - t_start:.1f} s in all with the simulation")
    if not writer.count:
        writer.discard()
        result("accuracy: no pose to compare (nothing written)")
        for line in diag.reasons(model.name, 0):
            result(f"  why: {line}")
        return
    smoothed = tracker.smoothed(model.name)  # the forward filter's poses, smoothed (default profile)
    written = [writer.path]
    if cfg.motion.filter and cfg.motion.smooth:
        write_smoothed(writer, model.name, smoothed, out / "estimate.velocity.csv", "csv", "world")
        written.append(out / "estimate.velocity.csv")
    else:
        writer.close()
    est = np.array([[p.stamp, *p.position, p.yaw] for p in smoothed]).reshape(-1, 5)
    gt = ground_truth(scenario)
    write_tum(out / "ground_truth.tum", gt)
    acc = evaluate(est, gt, tolerance=1e-3)
    figures = f"RMSE {100 * acc.rmse:.2f} cm, tracked {100 * acc.tracked_fraction:.0f}%"
    plot_trajectory(est, gt, acc.stamps, acc.errors, out / "trajectory.png", title="rptrack demo: Turtlebot, square",
                    robot="turtlebot", summary=figures)
    written += [out / "ground_truth.tum", out / "trajectory.png"]
    result(f"accuracy: {acc.summary()}")
    if cfg.tracking.shape_search or cfg.tracking.fill_span:
        how = "a robot standing in view is found by its shape, and the smoothed file is filled back to its first frame"
    else:
        how = f"the robot must move, then be seen for {cfg.tracking.validation_time:g} s"
    note(f"first pose {est[0, 0] - gt[0, 0]:.1f} s into the recording ({how})")
    for line in diag.reasons(model.name, len(est)):
        result(f"  why: {line}")
    note(f"wrote {', '.join(map(str, written))}")


def _pose_of(sensor) -> np.ndarray:
    """A simulated sensor's pose as a 4x4 matrix (world from sensor)."""
    import numpy as np

    pose = np.eye(4)
    pose[:3, :3], pose[:3, 3] = sensor.rotation, sensor.position
    return pose
